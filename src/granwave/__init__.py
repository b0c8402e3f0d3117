"""granwave: highly nonlinear solitary waves in granular chains and the linear media they touch.

``import granwave`` is cheap: the public names below are loaded from their modules on first use
(PEP 562), so that the command line's ``--help`` and a script that only builds models do not pay
for NumPy, numba, xarray or SciPy. ``gw.simulate``, ``from granwave import Wall`` and
``dir(granwave)`` work as if everything had been imported here.
"""

from importlib import import_module as _import_module
from typing import TYPE_CHECKING

from granwave._version import __version__
from granwave.errors import GranwaveError, InputError, PlasticityWarning, SimulationError, UnderResolvedWarning

if TYPE_CHECKING:  # what the lazy names below resolve to, for type checkers and IDEs
    from granwave import analysis, calibration, theory
    from granwave.chain import PAPER_CHAIN_DAMPING, STANDARD_GRAVITY, Chain, Striker
    from granwave.contact import (
        Dissipation,
        ElasticPlastic,
        HuntCrossley,
        KuwabaraKono,
        LinearDashpot,
        hertz_stiffness,
    )
    from granwave.materials import Material, UnknownMaterialError, builtin_materials, get_material
    from granwave.media import Layer, LayeredStack, LumpedStack, Rod, Wall
    from granwave.options import RunOptions
    from granwave.results import CITATION, open_result, save
    from granwave.solver.methods import RK4, VERLET
    from granwave.solver.simulate import simulate

#: public name -> the module that defines it (imported on first access)
_LAZY: dict[str, str] = {
    "PAPER_CHAIN_DAMPING": "granwave.chain", "STANDARD_GRAVITY": "granwave.chain",
    "Chain": "granwave.chain", "Striker": "granwave.chain",
    "Dissipation": "granwave.contact", "KuwabaraKono": "granwave.contact",
    "HuntCrossley": "granwave.contact", "ElasticPlastic": "granwave.contact",
    "LinearDashpot": "granwave.contact", "hertz_stiffness": "granwave.contact",
    "Material": "granwave.materials", "UnknownMaterialError": "granwave.materials",
    "builtin_materials": "granwave.materials", "get_material": "granwave.materials",
    "Layer": "granwave.media", "LayeredStack": "granwave.media", "LumpedStack": "granwave.media",
    "Rod": "granwave.media", "Wall": "granwave.media",
    "RunOptions": "granwave.options",
    "CITATION": "granwave.results", "open_result": "granwave.results", "save": "granwave.results",
    "RK4": "granwave.solver.methods", "VERLET": "granwave.solver.methods",
    "simulate": "granwave.solver.simulate",
}
#: public submodules (``gw.analysis.summary``), imported on first access
_SUBMODULES = ("analysis", "calibration", "theory")


def __getattr__(name: str) -> object:
    if name in _LAZY:
        value = getattr(_import_module(_LAZY[name]), name)
    elif name in _SUBMODULES:
        value = _import_module(f"granwave.{name}")
    else:
        raise AttributeError(f"module 'granwave' has no attribute {name!r}")
    globals()[name] = value  # (once: later look-ups do not come here)
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


def citation() -> str:
    """The paper granwave implements; cite it with granwave."""
    from granwave.results import CITATION

    return CITATION


__all__ = [
    "CITATION", "GranwaveError", "InputError", "PlasticityWarning", "RK4", "RunOptions", "VERLET",
    "PAPER_CHAIN_DAMPING", "STANDARD_GRAVITY", "Chain", "Dissipation", "ElasticPlastic", "HuntCrossley", "KuwabaraKono",
    "Layer", "LayeredStack", "LinearDashpot", "LumpedStack", "Material", "Rod", "SimulationError",
    "Striker", "UnderResolvedWarning", "UnknownMaterialError", "Wall", "__version__",
    "builtin_materials", "citation", "get_material", "hertz_stiffness", "open_result", "save",
    "simulate", "analysis", "calibration", "theory",
]
