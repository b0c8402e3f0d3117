"""Contact laws: Hertz prefactors (Eq. 1) and pluggable dissipation laws."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from granwave._validate import non_negative, positive
from granwave.materials import Material


def effective_modulus(a: Material, b: Material) -> float:
    """Hertz effective modulus E* = [(1 - nu_a^2)/E_a + (1 - nu_b^2)/E_b]^-1 [Pa]."""
    return 1.0 / (1.0 / a.plane_strain_modulus + 1.0 / b.plane_strain_modulus)


def effective_radius(r_a: float, r_b: float = math.inf) -> float:
    """Effective radius R* = (1/R_a + 1/R_b)^-1 [m]; ``r_b = inf`` is a flat."""
    positive("radius", r_a, "m")
    if math.isinf(r_b):
        return r_a
    positive("radius", r_b, "m")
    return r_a * r_b / (r_a + r_b)


def hertz_stiffness(
    material_a: Material, radius_a: float, material_b: Material, radius_b: float = math.inf
) -> float:
    """Hertz prefactor A in F = A delta^(3/2) [N/m^(3/2)], A = (4/3) E* sqrt(R*).

    Reduces to Eq. (1)'s A|_c = E sqrt(2R) / (3 (1 - nu^2)) for two identical spheres and to
    A|_w = (4/3) sqrt(R) [(1-nu^2)/E + (1-nu_w^2)/E_w]^-1 for a sphere on a flat (``radius_b=inf``).
    """
    return 4.0 / 3.0 * effective_modulus(material_a, material_b) * math.sqrt(
        effective_radius(radius_a, radius_b)
    )


@dataclass(frozen=True)
class Dissipation:
    """Base of the contact dissipation laws: F_d = coefficient * delta^exponent * d(delta)/dt.

    The force acts only while the contact is closed. ``coefficient`` is a positive, dissipative
    magnitude (the paper prints its gamma values as negative numbers: that is the sign convention of
    its Eq. 1, where the dashpot term is written with the opposite sign).
    """

    coefficient: float = 0.0
    exponent: ClassVar[float] = 0.0
    law: ClassVar[str] = "none"

    def __post_init__(self) -> None:
        object.__setattr__(
            self,
            "coefficient",
            non_negative(f"{type(self).__name__}.coefficient", self.coefficient),
        )
        if self.law == "none" and self.coefficient != 0.0:
            raise ValueError("Dissipation is the no-damping law (coefficient 0); use LinearDashpot "
                             "or KuwabaraKono for a dashpot")

    @property
    def units(self) -> str:
        return "kg/s" if self.exponent == 0.0 else f"kg/(s m^{self.exponent:g})"

    def to_dict(self) -> dict:
        return {"law": self.law, "coefficient": self.coefficient, "units": self.units}


@dataclass(frozen=True)
class LinearDashpot(Dissipation):
    """Linear dashpot F_d = gamma * d(delta)/dt of Eq. (1), gamma in kg/s."""

    exponent: ClassVar[float] = 0.0
    law: ClassVar[str] = "linear"


@dataclass(frozen=True)
class KuwabaraKono(Dissipation):
    """Viscoelastic Hertz damping F_d = gamma * delta^(1/2) * d(delta)/dt (Kuwabara & Kono 1987).

    ``coefficient`` in kg/(s m^0.5). Unlike the linear dashpot, its force vanishes continuously as the
    contact closes.
    """

    exponent: ClassVar[float] = 0.5
    law: ClassVar[str] = "kuwabara_kono"


DISSIPATION_LAWS: dict[str, type[Dissipation]] = {
    "none": Dissipation,
    "linear": LinearDashpot,
    "kuwabara_kono": KuwabaraKono,
}


def dissipation_from_dict(d: dict) -> Dissipation:
    """Inverse of :meth:`Dissipation.to_dict`."""
    return DISSIPATION_LAWS[d["law"]](d["coefficient"])
