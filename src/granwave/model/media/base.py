"""What every medium shares: the material the last bead touches and the dashpot at that contact."""

from __future__ import annotations

from dataclasses import replace
from typing import Protocol

from granwave.core.errors import InputError
from granwave.model.contact import Dissipation, LinearDashpot
from granwave.model.materials import Material


class Medium(Protocol):
    """Anything the last bead can press on."""

    damping: Dissipation | float | None

    @property
    def contact_material(self) -> Material: ...

    def with_contact_modulus(self, youngs_modulus: float) -> Medium: ...

    def to_dict(self) -> dict: ...


def resolve_contact_damping(medium: Medium) -> Dissipation:
    """gamma_w of the bead-medium contact.

    An explicit law (or number, taken as a linear dashpot in kg/s) wins; otherwise the Table 2 value of
    the material the last bead touches; a material without one gets no wall damping.
    """
    d = medium.damping
    if isinstance(d, Dissipation):
        return d
    if d is not None:
        return LinearDashpot(float(d))
    mat = medium.contact_material
    g = mat.wall_damping
    if g is None and mat.restitution is not None:  # (a measurement the run cannot use as such)
        raise InputError(f"material {mat.name!r}: a restitution but no wall_damping; give "
                         "wall_damping (granwave.calibration.wall_damping_from_restitution("
                         "material, restitution, speed) computes it) or the medium's damping=")
    return LinearDashpot(0.0 if g is None else g)


def replace_material_modulus(obj, field: str, youngs_modulus: float):
    """Copy of a frozen dataclass with ``obj.<field>`` given a new Young's modulus."""
    mat: Material = getattr(obj, field)
    return replace(obj, **{field: mat.with_modulus(youngs_modulus)})
