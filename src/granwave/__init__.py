"""granwave: highly nonlinear solitary waves in granular chains and the linear media they touch."""

from granwave import analysis, calibration, theory
from granwave._version import __version__
from granwave.chain import PAPER_CHAIN_DAMPING, STANDARD_GRAVITY, Chain, Striker
from granwave.contact import Dissipation, KuwabaraKono, LinearDashpot, hertz_stiffness
from granwave.errors import GranwaveError, InputError, SimulationError, UnderResolvedWarning
from granwave.materials import Material, UnknownMaterialError, builtin_materials, get_material
from granwave.media import Layer, LayeredStack, LumpedStack, Rod, Wall
from granwave.options import RunOptions
from granwave.results import CITATION, open_result, save
from granwave.solver.methods import RK4, VERLET
from granwave.solver.simulate import simulate


def citation() -> str:
    """The paper granwave implements; cite it with granwave."""
    return CITATION


__all__ = [
    "CITATION", "GranwaveError", "InputError", "RK4", "RunOptions", "VERLET",
    "PAPER_CHAIN_DAMPING", "STANDARD_GRAVITY", "Chain", "Dissipation", "KuwabaraKono",
    "Layer", "LayeredStack", "LinearDashpot", "LumpedStack", "Material", "Rod", "SimulationError",
    "Striker", "UnderResolvedWarning", "UnknownMaterialError", "Wall", "__version__",
    "builtin_materials", "citation", "get_material", "hertz_stiffness", "open_result", "save",
    "simulate", "analysis", "calibration", "theory",
]
