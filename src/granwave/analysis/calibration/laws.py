"""Calibrate any contact law of :mod:`granwave.model.contact` on drop tests (Eq. 16 generalised), SI units.

A single sphere dropped on a wall gives its restitution ``e`` at the impact speed ``v``. Each law
has one coefficient (linear dashpot gamma [kg/s], Kuwabara-Kono gamma [kg/(s m^0.5)], Hunt-Crossley
alpha [s/m], Thornton's limiting pressure p_y [Pa]); :func:`calibrate_law` finds the one that gives
the measured restitution: by root finding on one speed, by least squares in ``e`` over several.
The laws differ in how ``e`` depends on ``v``, which is what the drop -> chain study tests.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from granwave.analysis.calibration._common import _speed
from granwave.analysis.calibration.restitution import (
    SPHERE_MATERIAL,
    SPHERE_RADIUS,
    _sphere,
    restitution_coefficient,
)
from granwave.core.errors import InputError
from granwave.model.contact import Dissipation, dissipation_law
from granwave.model.materials import Material, get_material

#: the laws with a coefficient to calibrate
CALIBRATED_LAWS = ("linear", "kuwabara_kono", "hunt_crossley", "thornton")


@dataclass(frozen=True)
class LawCalibration:
    """A law's coefficient calibrated on drop tests."""

    law: Dissipation
    speeds: tuple[float, ...]  # impact speeds [m/s]
    restitution: tuple[float, ...]  # measured
    fitted: tuple[float, ...]  # the law's restitution at those speeds

    @property
    def coefficient(self) -> float:
        return float(self.law.coefficient)

    @property
    def unit(self) -> str:
        return self.law.units

    @property
    def rms_error(self) -> float:
        """Root mean square of fitted - measured restitution."""
        d = np.subtract(self.fitted, self.restitution)
        return float(np.sqrt(np.mean(d * d)))

    def to_dict(self) -> dict:
        return {"law": self.law.law, "coefficient": self.coefficient, "unit": self.unit,
                "speeds_m_per_s": list(self.speeds), "restitution": list(self.restitution),
                "restitution_fitted": list(self.fitted), "rms_error": self.rms_error}


def _law_name(law: str) -> str:
    name = str(law).strip().lower().replace("-", "_")
    if name not in CALIBRATED_LAWS:
        raise InputError(f"law must be one of {', '.join(CALIBRATED_LAWS)}, got {law!r}")
    return name


def _pairs(restitution, speed) -> tuple[tuple[float, ...], tuple[float, ...]]:
    e = np.atleast_1d(np.asarray(restitution, dtype=float)).tolist()
    v = [_speed(x) for x in np.atleast_1d(np.asarray(speed, dtype=float)).tolist()]
    if len(e) == 1 and len(v) > 1:
        e = e * len(v)
    if len(e) != len(v):
        raise InputError(f"restitution: give one value, or one per speed ({len(v)} speeds), "
                         f"got {len(e)}")
    for x in e:
        if not (math.isfinite(x) and 0.0 < x < 1.0):
            raise InputError(f"restitution must lie in (0, 1) for a dissipative contact, got {x!r}")
    return tuple(e), tuple(v)


def _scale(name: str, wall: Material, s_mat, r, m, a_w, v: float) -> float:
    """A coefficient of the law that gives a moderate damping at ``v`` (bracket start)."""
    u_m = (1.25 * m * v**2 / a_w) ** 0.4
    if name == "linear":
        return 0.25 * m * v / u_m
    if name == "kuwabara_kono":
        return 0.25 * m * v / u_m**1.5
    if name == "hunt_crossley":
        return 0.2 / v
    return _elastic_pressure(r, m, a_w, v)  # thornton: yield starts at v


def _elastic_pressure(r: float, m: float, a_w: float, v: float) -> float:
    """Peak Hertz pressure of an elastic impact at ``v`` [Pa]: Thornton's limiting pressure p_y at
    which yield starts at ``v`` (a larger p_y leaves the impact elastic, e = 1)."""
    u_m = (1.25 * m * v**2 / a_w) ** 0.4
    e_star = 0.75 * a_w / math.sqrt(r)
    return 2.0 * e_star / math.pi * math.sqrt(u_m / r)


#: Thornton's p_y is sought between this fraction of the elastic pressure at the slowest speed
#: (e ~ 0.004 there: (V_y / v)^(1/4) with V_y / v = 1e-10) and, above the elastic pressure at the
#: fastest speed, a margin for gravity's extra overlap (~1e-3): every impact elastic beyond it
THORNTON_LOW, THORNTON_HIGH = 1e-4, 1.01
#: points of the grid in ln p_y over those bounds that the least squares over several speeds
#: starts from (~0.2 apart in ln p_y)
THORNTON_GRID = 48


def _listed(xs) -> str:
    return ", ".join(f"{x:g}" for x in xs)


def law_restitution(law: Dissipation, material: str | Material, speed: float | Sequence[float],
                    **kw) -> np.ndarray:
    """Restitution of ``law`` on ``material`` at each impact ``speed`` (:func:`restitution_coefficient`)."""
    v = np.atleast_1d(np.asarray(speed, dtype=float))
    return np.array([restitution_coefficient(material, law, x, **kw) for x in v])


def calibrate_law(
    law: str,
    material: str | Material,
    restitution: float | Sequence[float],
    speed: float | Sequence[float],
    *,
    sphere_material: str | Material = SPHERE_MATERIAL,
    sphere_radius: float = SPHERE_RADIUS,
    gravity: bool | float = True,
    clip: bool = True,
) -> LawCalibration:
    """The coefficient of ``law`` that gives the measured ``restitution`` at ``speed``.

    Parameters
    ----------
    law : {"linear", "kuwabara_kono", "hunt_crossley", "thornton"}
    material : wall material
    restitution, speed : float or sequences of equal length (one restitution for several speeds
        is taken at each); several speeds: least squares in the restitution.

    Raises
    ------
    ValueError
        Unknown law, a restitution outside (0, 1), or one the law cannot reach.
    """
    name = _law_name(law)
    e_t, v_t = _pairs(restitution, speed)
    wall = get_material(material)
    _, s_mat, r, m, a_w, _ = _sphere(wall, 0.0, sphere_material, sphere_radius)
    kw = {"sphere_material": sphere_material, "sphere_radius": sphere_radius, "gravity": gravity,
          "clip": clip}

    def e_of(c: float, v: float) -> float:
        return restitution_coefficient(wall, dissipation_law(name, c), v, **kw)

    # e falls monotonically as the coefficient grows (a smaller p_y for Thornton): work in
    # x = ln(coefficient), with x -> -x for Thornton so that e falls with x for every law
    sign = -1.0 if name == "thornton" else 1.0
    x0 = sign * math.log(_scale(name, wall, s_mat, r, m, a_w, float(np.median(v_t))))
    # Thornton's e is 1 (flat: no root, no minimum) for p_y above the elastic pressure of the
    # fastest impact: the search stays between physical bounds
    bounds = None
    if name == "thornton":
        bounds = (-math.log(THORNTON_HIGH * _elastic_pressure(r, m, a_w, max(v_t))),
                  -math.log(THORNTON_LOW * _elastic_pressure(r, m, a_w, min(v_t))))

    def coef(x: float) -> float:
        return math.exp(sign * x)

    if len(v_t) == 1:
        v, e = v_t[0], e_t[0]

        def f(x):
            return e_of(coef(x), v) - e

        if bounds is not None:
            lo, hi = bounds
        else:
            lo, hi = x0 - 1.0, x0 + 1.0
            for _ in range(60):
                if f(lo) > 0.0:
                    break
                lo -= 2.0
            for _ in range(60):
                if f(hi) < 0.0:
                    break
                hi += 2.0
        if not (f(lo) > 0.0 > f(hi)):
            raise InputError(f"restitution {e:g} at {v:g} m/s is unreachable by the {name} law on "
                             f"{wall.name} (its e spans {f(hi) + e:.4g}..{f(lo) + e:.4g})")
        x = brentq(f, lo, hi, xtol=1e-12, rtol=1e-12)
    else:
        def cost(x):
            return sum((e_of(coef(x), v) - e) ** 2 for v, e in zip(v_t, e_t, strict=True))

        if bounds is None:
            res = minimize_scalar(cost, bracket=(x0 - 2.0, x0 + 2.0), tol=1e-10)
        else:  # Thornton: a kink at each speed's elastic edge, so possibly several minima: the
            # best of a grid over the bounds, then Brent between its neighbours
            grid = np.linspace(bounds[0], bounds[1], THORNTON_GRID)
            k = int(np.argmin([cost(xg) for xg in grid]))
            res = minimize_scalar(cost, bounds=(grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]),
                                  method="bounded", options={"xatol": 1e-10})
        x = float(res.x)
        if bounds is not None and bounds[1] - x < 1e-6:
            raise InputError(
                f"restitutions {_listed(e_t)} at {_listed(v_t)} m/s are unreachable by the "
                f"thornton law on {wall.name}: even p_y = {coef(x):.4g} Pa gives "
                f"{_listed(round(e_of(coef(x), v), 4) for v in v_t)}")
    fitted_law = dissipation_law(name, coef(x))
    fitted = tuple(e_of(fitted_law.coefficient, v) for v in v_t)
    return LawCalibration(fitted_law, v_t, e_t, fitted)


__all__ = ["CALIBRATED_LAWS", "LawCalibration", "calibrate_law", "law_restitution"]
