"""granwave: highly nonlinear solitary waves in granular chains and the linear media they touch.

``import granwave`` is cheap: the public names below are loaded from their modules on first use
(PEP 562), so that the command line's ``--help`` and a script that only builds models do not pay
for NumPy, numba, xarray or SciPy. ``gw.simulate``, ``from granwave import Wall`` and
``dir(granwave)`` work as if everything had been imported here.
"""

from importlib import import_module as _import_module
from typing import TYPE_CHECKING

from granwave import _moved  # (the old module paths still import)
from granwave._version import __version__
from granwave.core.errors import (
    GranwaveError,
    GranwaveWarning,
    InputError,
    PlasticityWarning,
    SimulationError,
    UnderResolvedWarning,
)

if TYPE_CHECKING:  # what the lazy names below resolve to, for type checkers and IDEs
    from granwave import analysis
    from granwave.analysis import calibration, theory
    from granwave.model.chain import PAPER_CHAIN_DAMPING, STANDARD_GRAVITY, Chain, Striker
    from granwave.model.contact import (
        Dissipation,
        ElasticPlastic,
        HuntCrossley,
        KuwabaraKono,
        LinearDashpot,
        hertz_stiffness,
    )
    from granwave.model.materials import Material, UnknownMaterialError, builtin_materials, get_material
    from granwave.model.media import Layer, LayeredStack, LumpedStack, Rod, Wall
    from granwave.model.options import RunOptions
    from granwave.results import CITATION, open_result, save
    from granwave.solver.methods import RK4, VERLET
    from granwave.solver.simulate import simulate

#: public name -> the module that defines it (imported on first access)
_LAZY: dict[str, str] = {
    "PAPER_CHAIN_DAMPING": "granwave.model.chain", "STANDARD_GRAVITY": "granwave.model.chain",
    "Chain": "granwave.model.chain", "Striker": "granwave.model.chain",
    "Dissipation": "granwave.model.contact", "KuwabaraKono": "granwave.model.contact",
    "HuntCrossley": "granwave.model.contact", "ElasticPlastic": "granwave.model.contact",
    "LinearDashpot": "granwave.model.contact", "hertz_stiffness": "granwave.model.contact",
    "Material": "granwave.model.materials", "UnknownMaterialError": "granwave.model.materials",
    "builtin_materials": "granwave.model.materials", "get_material": "granwave.model.materials",
    "Layer": "granwave.model.media", "LayeredStack": "granwave.model.media", "LumpedStack": "granwave.model.media",
    "Rod": "granwave.model.media", "Wall": "granwave.model.media",
    "RunOptions": "granwave.model.options",
    "CITATION": "granwave.results", "open_result": "granwave.results", "save": "granwave.results",
    "RK4": "granwave.solver.methods", "VERLET": "granwave.solver.methods",
    "simulate": "granwave.solver.simulate",
}
#: public submodules (``gw.analysis.summary``) -> their modules, imported on first access
_SUBMODULES = {"analysis": "granwave.analysis", "calibration": "granwave.analysis.calibration",
               "theory": "granwave.analysis.theory"}


def __getattr__(name: str) -> object:
    if name in _LAZY:
        value = getattr(_import_module(_LAZY[name]), name)
    elif name in _SUBMODULES:
        value = _import_module(_SUBMODULES[name])
    elif f"granwave.{name}" in _moved.MOVED:  # (an old module path: gw.chain; with its warning)
        value = _import_module(f"granwave.{name}")
    else:
        raise AttributeError(f"module 'granwave' has no attribute {name!r}")
    globals()[name] = value  # (once: later look-ups do not come here)
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


def citation() -> str:
    """The paper granwave implements; cite it with granwave."""
    from granwave.results import CITATION  # (lazy: results imports xarray; `import granwave` stays light)

    return CITATION


__all__ = [
    "CITATION", "GranwaveError", "GranwaveWarning", "InputError", "PlasticityWarning", "RK4", "RunOptions", "VERLET",
    "PAPER_CHAIN_DAMPING", "STANDARD_GRAVITY", "Chain", "Dissipation", "ElasticPlastic", "HuntCrossley", "KuwabaraKono",
    "Layer", "LayeredStack", "LinearDashpot", "LumpedStack", "Material", "Rod", "SimulationError",
    "Striker", "UnderResolvedWarning", "UnknownMaterialError", "Wall", "__version__",
    "builtin_materials", "citation", "get_material", "hertz_stiffness", "open_result", "save",
    "simulate", "analysis", "calibration", "theory",
]
