"""Contact laws: Hertz prefactors (Eq. 1) and pluggable dissipation laws."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from granwave.core.errors import InputError, show
from granwave.core.validation import finite, positive
from granwave.model.materials import Material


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
        name = f"{type(self).__name__}.coefficient"
        c = finite(name, self.coefficient, self.units)
        if c < 0:  # (the paper's sign: said, as the run files say it)
            raise InputError(f"{name} must be >= 0 {self.units}, got {show(self.coefficient)} (the "
                             "paper prints gamma as a negative number, Eq. 1's sign convention: "
                             "give its magnitude)")
        object.__setattr__(self, "coefficient", c)
        if self.law == "none" and self.coefficient != 0.0:
            raise InputError("Dissipation is the no-damping law (coefficient 0); use LinearDashpot "
                             "or KuwabaraKono for a dashpot")

    @property
    def units(self) -> str:
        return "kg/s" if self.exponent == 0.0 else f"kg/(s m^{self.exponent:g})"

    def to_dict(self) -> dict:
        return {"law": self.law, "coefficient": self.coefficient, "units": self.units}

    def kernel_coefficient(self, stiffness: float) -> float:
        """gamma of the kernels' form F_d = gamma delta^exponent d(delta)/dt at a contact of Hertz
        prefactor ``stiffness`` A [N/m^1.5] (the coefficient itself, except for Hunt-Crossley)."""
        return self.coefficient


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


@dataclass(frozen=True)
class HuntCrossley(Dissipation):
    """Hunt-Crossley damping F = A delta^(3/2) (1 + alpha d(delta)/dt) (Hunt & Crossley 1975).

    ``coefficient`` is alpha in s/m, the same for every contact of a kind whatever its stiffness;
    in the kernels' form it is gamma = alpha A with the exponent 3/2. Its restitution falls
    linearly at low speed, e = 1 - (2/3) alpha v + ..., exactly
    ``alpha v (1 + e) = ln[(1 + alpha v) / (1 - alpha e v)]`` for a free impact
    (:func:`hunt_crossley_restitution`).
    """

    exponent: ClassVar[float] = 1.5
    law: ClassVar[str] = "hunt_crossley"

    @property
    def units(self) -> str:
        return "s/m"

    def kernel_coefficient(self, stiffness: float) -> float:
        return self.coefficient * stiffness


@dataclass(frozen=True)
class ElasticPlastic(Dissipation):
    """Thornton's elastic-perfectly plastic sphere contact (Thornton 1997, J. Appl. Mech. 64, 383).

    Hertz up to the yield overlap delta_y, where the peak pressure reaches the limiting pressure
    ``coefficient`` = p_y [Pa]; beyond it the force grows linearly, F = F_y + pi p_y R* (delta -
    delta_y); unloading (and reloading up to the largest overlap) follows a Hertz curve of a larger
    radius R_p from a permanent overlap delta_p (:meth:`unloading`). ``coefficient=None``: p_y =
    1.6 Y of the softer material (:mod:`granwave.model.yielding`), the onset the plasticity check uses.
    It has no viscous part: below yield the contact is elastic (e = 1).
    """

    coefficient: float | None = None
    exponent: ClassVar[float] = 0.0
    law: ClassVar[str] = "thornton"

    def __post_init__(self) -> None:
        if self.coefficient is not None:
            object.__setattr__(self, "coefficient",
                               positive("ElasticPlastic.coefficient (yield pressure p_y)",
                                        self.coefficient, "Pa"))

    @property
    def units(self) -> str:
        return "Pa"

    def kernel_coefficient(self, stiffness: float) -> float:
        return 0.0  # no dashpot

    def yield_pressure(self, a: Material, b: Material | None = None) -> float:
        """p_y [Pa]: the coefficient, or 1.6 Y of the softer of ``a`` and ``b``."""
        if self.coefficient is not None:
            return self.coefficient
        from granwave.model.yielding import (
            yield_limit,  # (lazy: yielding imports numpy, which `granwave --help` does not load)
        )

        lim = yield_limit(a, b)
        if lim is None:
            names = " and ".join(m.name for m in (a, b) if m is not None)
            raise InputError(f"ElasticPlastic: no yield_strength for {names}; give the yield "
                             "pressure p_y (ElasticPlastic(coefficient=...), in Pa)")
        return lim[0]

    @staticmethod
    def yield_overlap(stiffness: float, radius: float, yield_pressure: float) -> float:
        """delta_y = R* (pi p_y / (2 E*))^2 [m], E* = 3 A / (4 sqrt(R*))."""
        e_star = 0.75 * stiffness / math.sqrt(radius)
        return radius * (math.pi * yield_pressure / (2.0 * e_star)) ** 2

    @staticmethod
    def loading_force(delta: float, stiffness: float, radius: float, yield_pressure: float
                      ) -> float:
        """Force on first loading at the overlap ``delta`` [N]."""
        d_y = ElasticPlastic.yield_overlap(stiffness, radius, yield_pressure)
        if delta <= d_y:
            return stiffness * max(delta, 0.0) ** 1.5
        return stiffness * d_y**1.5 + math.pi * yield_pressure * radius * (delta - d_y)

    @staticmethod
    def unloading(max_overlap: float, stiffness: float, radius: float, yield_pressure: float
                  ) -> tuple[float, float]:
        """(k_p, delta_p): the unloading curve F = k_p (delta - delta_p)^(3/2) from the largest
        overlap ``max_overlap``; (stiffness, 0) while it stayed elastic."""
        d_y = ElasticPlastic.yield_overlap(stiffness, radius, yield_pressure)
        if max_overlap <= d_y:
            return stiffness, 0.0
        e_star = 0.75 * stiffness / math.sqrt(radius)
        f_y = stiffness * d_y**1.5
        f_max = f_y + math.pi * yield_pressure * radius * (max_overlap - d_y)
        r_p = 4.0 * e_star / (3.0 * f_max) * ((2.0 * f_max + f_y)
                                               / (2.0 * math.pi * yield_pressure)) ** 1.5
        k_p = 4.0 / 3.0 * e_star * math.sqrt(r_p)
        return k_p, max_overlap - (f_max / k_p) ** (2.0 / 3.0)

    @staticmethod
    def yield_velocity(stiffness: float, radius: float, yield_pressure: float, mass: float
                       ) -> float:
        """Impact speed at which a sphere of (reduced) ``mass`` starts to yield [m/s]:
        (1/2) m V_y^2 = (2/5) A delta_y^(5/2)."""
        d_y = ElasticPlastic.yield_overlap(stiffness, radius, yield_pressure)
        return math.sqrt(0.8 * stiffness * d_y**2.5 / mass)

    def restitution_curve(self, speeds, *, stiffness: float, mass: float, radius: float,
                          yield_pressure: float | None = None):
        """Thornton's closed form of e(v) for a free impact (his Eq. 25), with
        V_y from :meth:`yield_velocity`; e = 1 below V_y."""
        import numpy as np  # (lazy: numpy is not imported by `granwave --help`, which loads this module)

        p_y = self.coefficient if yield_pressure is None else yield_pressure
        if p_y is None:
            raise InputError("restitution_curve needs the yield pressure")
        v_y = self.yield_velocity(stiffness, radius, p_y, mass)
        x = v_y / np.maximum(np.atleast_1d(np.asarray(speeds, dtype=float)), 1e-300)
        xe = np.minimum(x, 1.0)
        e = (np.sqrt(6.0 * math.sqrt(3.0) / 5.0) * np.sqrt(1.0 - xe**2 / 6.0)
             * (xe / (xe + 2.0 * np.sqrt(1.2 - 0.2 * xe**2))) ** 0.25)
        return np.where(x >= 1.0, 1.0, e)


DISSIPATION_LAWS: dict[str, type[Dissipation]] = {
    "none": Dissipation,
    "linear": LinearDashpot,
    "kuwabara_kono": KuwabaraKono,
    "hunt_crossley": HuntCrossley,
    "thornton": ElasticPlastic,
}


def dissipation_law(name: str, coefficient: float | None) -> Dissipation:
    """The law ``name`` (a key of :data:`DISSIPATION_LAWS`) with its coefficient in SI."""
    if name not in DISSIPATION_LAWS:
        raise InputError(f"unknown contact law {name!r}; known: {', '.join(DISSIPATION_LAWS)}")
    cls = DISSIPATION_LAWS[name]
    if cls is ElasticPlastic:
        return cls(coefficient)
    return cls(0.0 if coefficient is None else coefficient)


def hunt_crossley_restitution(alpha_v: float) -> float:
    """Exact restitution of a free Hunt-Crossley impact at alpha v (no gravity): the root of
    alpha v (1 + e) = ln[(1 + alpha v) / (1 - alpha e v)] in (0, 1]."""
    from scipy.optimize import brentq  # (lazy: scipy.optimize costs ~0.5 s at import; only this function needs it)

    x = float(alpha_v)
    if x <= 0.0:
        return 1.0

    def f(e):
        return x * (1.0 + e) - math.log((1.0 + x) / (1.0 - x * e))

    hi = min(1.0, (1.0 - 1e-15) / x)
    return float(brentq(f, 1e-300, hi, xtol=1e-15)) if f(hi) < 0 else hi


def dissipation_from_dict(d: dict) -> Dissipation:
    """Inverse of :meth:`Dissipation.to_dict`."""
    return dissipation_law(d["law"], d["coefficient"])
