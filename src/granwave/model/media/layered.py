"""Finite rods and layered stacks on a fixed base.

Two models of the same 1D elastic column: :class:`LayeredStack` (and its one-layer case :class:`Rod`)
is solved exactly by d'Alembert waves with time delays (Eqs. 3-5, generalised to n bonded layers);
:class:`LumpedStack` discretises the same column into lumped masses and springs and serves as an
independent second method.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from granwave.core.errors import InputError, show
from granwave.core.units import parse_quantity
from granwave.core.validation import positive
from granwave.model.contact import Dissipation
from granwave.model.materials import Material, MaterialTable, get_material
from granwave.model.media.base import resolve_contact_damping
from granwave.model.media.wall import _material_dict

BASES = ("fixed", "absorbing")


@dataclass(frozen=True)
class Layer:
    """One bonded layer: a uniform cylinder of ``material``, ``length`` [m] and ``radius`` [m]."""

    material: Material
    length: float
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "material", get_material(self.material))
        object.__setattr__(self, "length", positive("layer.length", self.length, "m"))
        object.__setattr__(self, "radius", positive("layer.radius", self.radius, "m"))

    @property
    def area(self) -> float:
        """Cross-section S = pi r^2 [m^2]."""
        return math.pi * self.radius**2

    @property
    def wave_speed(self) -> float:
        """c = sqrt(E / rho) [m/s]."""
        return self.material.bar_wave_speed

    @property
    def impedance(self) -> float:
        """Mechanical impedance Z = rho c S [kg/s]."""
        return self.material.density * self.wave_speed * self.area

    @property
    def transit_time(self) -> float:
        """One-way travel time L / c [s]."""
        return self.length / self.wave_speed

    @property
    def mass(self) -> float:
        return self.material.density * self.area * self.length

    @property
    def axial_stiffness(self) -> float:
        """E S / L [N/m]."""
        return self.material.youngs_modulus * self.area / self.length

    def to_dict(self) -> dict:
        return {"material": _material_dict(self.material), "length_m": self.length,
                "radius_m": self.radius}


def _check_layers(layers, base: str, owner: str) -> tuple[Layer, ...]:
    if isinstance(layers, Layer):
        raise InputError(f"{owner}.layers must be a sequence of Layer, got one Layer: write "
                         f"{owner}((layer,)) or {owner}([layer])")
    try:
        layers = tuple(layers)
    except TypeError:
        raise InputError(f"{owner}.layers must be a sequence of Layer, got "
                         f"{type(layers).__name__}") from None
    if not layers:
        raise InputError(f"{owner}.layers must hold at least one layer")
    for i, lay in enumerate(layers):
        if not isinstance(lay, Layer):
            raise InputError(f"{owner}.layers[{i}] must be a Layer, got {type(lay).__name__}")
    if base not in BASES:
        raise InputError(f"{owner}.base must be one of {', '.join(BASES)}, got {base!r}")
    return layers


def _column_dict(medium, kind: str) -> dict:
    """The ``to_dict`` of a layered column (``medium.layers``, ``medium.base``) of ``kind``."""
    return {
        "kind": kind,
        "layers": [lay.to_dict() for lay in medium.layers],
        "base": medium.base,
        "damping": resolve_contact_damping(medium).to_dict(),
    }


@dataclass(frozen=True)
class LayeredStack:
    """Bonded layers, top (touched by the last bead) first, on a base; exact d'Alembert solution.

    ``base="fixed"`` is the paper's clamped bottom (Eq. 5); ``"absorbing"`` makes the bottom layer
    semi-infinite (no reflection from below).
    """

    layers: tuple[Layer, ...]
    damping: Dissipation | float | None = None
    base: str = "fixed"

    def __post_init__(self) -> None:
        object.__setattr__(self, "layers", _check_layers(self.layers, self.base, "LayeredStack"))

    @property
    def contact_material(self) -> Material:
        return self.layers[0].material

    def with_contact_modulus(self, youngs_modulus: float):
        top = replace(self.layers[0], material=self.layers[0].material.with_modulus(youngs_modulus))
        return replace(self, layers=(top, *self.layers[1:]))

    def with_layer(self, index: int, **changes) -> LayeredStack:
        """A copy with layer ``index`` changed (e.g. ``length=...``)."""
        layers = list(self.layers)
        layers[index] = replace(layers[index], **changes)
        return replace(self, layers=tuple(layers))

    def to_dict(self) -> dict:
        return _column_dict(self, "layered")


@dataclass(frozen=True)
class Rod:
    """A uniform finite rod on a fixed base (Sec. V.B), solved by the d'Alembert delay model."""

    material: Material
    length: float
    radius: float
    damping: Dissipation | float | None = None
    base: str = "fixed"

    def __post_init__(self) -> None:
        lay = Layer(self.material, self.length, self.radius)
        object.__setattr__(self, "material", lay.material)
        object.__setattr__(self, "length", lay.length)
        object.__setattr__(self, "radius", lay.radius)
        _check_layers([lay], self.base, "Rod")

    @property
    def layers(self) -> tuple[Layer, ...]:
        return (Layer(self.material, self.length, self.radius),)

    @property
    def contact_material(self) -> Material:
        return self.material

    def with_contact_modulus(self, youngs_modulus: float) -> Rod:
        return replace(self, material=self.material.with_modulus(youngs_modulus))

    def to_dict(self) -> dict:
        return _column_dict(self, "rod")


@dataclass(frozen=True)
class LumpedStack:
    """The same layered column as lumped masses and linear springs (finite differences).

    Each layer is split into ``elements_per_layer`` equal elements; the node masses are half of each
    adjacent element, the springs E S / dx. Second order in dx; used to validate the d'Alembert media
    and as the base for viscoelastic media.
    """

    layers: tuple[Layer, ...]
    elements_per_layer: int | tuple[int, ...] = 50
    damping: Dissipation | float | None = None
    base: str = "fixed"

    def __post_init__(self) -> None:
        layers = _check_layers(self.layers, self.base, "LumpedStack")
        object.__setattr__(self, "elements_per_layer", _element_counts(self.elements_per_layer,
                                                                       len(layers)))
        object.__setattr__(self, "layers", layers)

    @classmethod
    def from_medium(cls, medium, elements_per_layer: int | tuple[int, ...] = 50) -> LumpedStack:
        """The lumped twin of a :class:`Rod` or :class:`LayeredStack`."""
        return cls(tuple(medium.layers), elements_per_layer, medium.damping, medium.base)

    @property
    def contact_material(self) -> Material:
        return self.layers[0].material

    def with_contact_modulus(self, youngs_modulus: float) -> LumpedStack:
        top = replace(self.layers[0], material=self.layers[0].material.with_modulus(youngs_modulus))
        return replace(self, layers=(top, *self.layers[1:]))

    def to_dict(self) -> dict:
        return {
            "kind": "lumped",
            "layers": [lay.to_dict() for lay in self.layers],
            "elements_per_layer": list(self.elements_per_layer),
            "base": self.base,
            "damping": resolve_contact_damping(self).to_dict(),
        }


def _element_counts(n, n_layers: int) -> tuple[int, ...]:
    """``elements_per_layer`` as one integer >= 1 per layer (one integer: the same for all)."""
    def count(k, where: str) -> int:
        k = k.item() if hasattr(k, "item") and getattr(k, "ndim", None) == 0 else k
        if isinstance(k, bool) or not isinstance(k, (int, float)) or k != int(k) or k < 1:
            raise InputError(f"LumpedStack.{where} must be an integer >= 1, got {show(k)}")
        return int(k)

    if isinstance(n, (str, bytes)) or not hasattr(n, "__iter__"):
        return (count(n, "elements_per_layer"),) * n_layers
    n = tuple(n)
    if len(n) != n_layers:
        raise InputError(f"LumpedStack.elements_per_layer: {len(n)} counts for {n_layers} "
                         f"layer(s); give one integer, or one per layer")
    return tuple(count(k, f"elements_per_layer[{i}]") for i, k in enumerate(n))


def parse_layers(text: str, radius: float, materials: MaterialTable | None = None) -> tuple[Layer, ...]:
    """``"steel_440c:6.35e-3,ptfe:25.4mm"`` (top layer first) -> layers of the given radius."""
    materials = materials or MaterialTable()
    if not isinstance(text, str):
        raise InputError(f"layers: expected \"MATERIAL:LENGTH,...\", got {show(text)}")
    out = []
    for i, item in enumerate(s for s in text.split(",") if s.strip()):
        if ":" not in item:
            raise InputError(f"layers[{i}]: expected MATERIAL:LENGTH, got {item.strip()!r}")
        name, length = item.split(":", 1)
        out.append(Layer(materials.get(name, f"layers[{i}].material"),
                         parse_quantity(length.strip(), "m", f"layers[{i}].length"), radius))
    if not out:
        raise InputError("layers: give at least one MATERIAL:LENGTH")
    return tuple(out)
