"""Table 2 of the paper reproduced both ways through Eq. (16), SI units.

:func:`table2_consistency` gives, per material, the restitution the tabulated gamma_w gives and
the gamma_w the tabulated restitution needs; :func:`consistent_impact_speed` finds the impact speed
at which the two columns of Table 2 agree best (:class:`ImpactSpeedFit`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import xarray as xr
from scipy.optimize import minimize_scalar

from granwave.analysis.calibration._common import _gravity, _speed
from granwave.analysis.calibration.restitution import (
    SPHERE_MATERIAL,
    SPHERE_RADIUS,
    restitution_coefficient,
    wall_damping_from_restitution,
)
from granwave.core.errors import InputError
from granwave.model.chain import STANDARD_GRAVITY, Striker
from granwave.model.materials import Material, builtin_materials, get_material


def _table2_materials(materials) -> list[Material]:
    if materials is None:
        return [m for m in builtin_materials() if m.restitution is not None
                and m.wall_damping is not None]
    return [get_material(m) for m in materials]


def _default_speed() -> float:
    return Striker().impact_velocity()


def table2_consistency(
    speed: float | None = None,
    *,
    materials: Sequence[str | Material] | None = None,
    sphere_material: str | Material = SPHERE_MATERIAL,
    sphere_radius: float = SPHERE_RADIUS,
    gravity: bool | float = True,
    clip: bool = True,
) -> xr.Dataset:
    """Reproduce Table 2 both ways at one impact speed.

    For every material with a tabulated restitution and wall damping (by default all built-in ones,
    i.e. Table 2): the restitution the tabulated gamma_w gives (Eq. 16), and the gamma_w that the
    tabulated restitution needs.

    Parameters
    ----------
    speed : float, optional
        Impact speed [m/s]; default the paper's 1 cm drop (0.443 m/s).

    Returns
    -------
    xarray.Dataset
        Dimension ``material``; variables ``restitution_table``, ``wall_damping_table`` [kg/s],
        ``restitution_model`` (from the tabulated damping), ``wall_damping_model`` [kg/s] (from the
        tabulated restitution; NaN if unreachable), ``restitution_error`` (model - table) and
        ``wall_damping_relative_error``; attribute ``speed_m_per_s``.
    """
    v = _default_speed() if speed is None else _speed(speed)
    mats = _table2_materials(materials)
    kw = {"sphere_material": sphere_material, "sphere_radius": sphere_radius, "gravity": gravity,
          "clip": clip}
    e_tab = np.array([m.restitution for m in mats], dtype=float)
    g_tab = np.array([m.wall_damping for m in mats], dtype=float)
    e_mod = np.array([restitution_coefficient(m, g, v, **kw)
                      for m, g in zip(mats, g_tab, strict=True)])
    g_mod = np.empty(len(mats))
    for i, (m, e) in enumerate(zip(mats, e_tab, strict=True)):
        try:
            g_mod[i] = wall_damping_from_restitution(m, e, v, **kw)
        except ValueError:
            g_mod[i] = np.nan
    dims = ("material",)
    return xr.Dataset(
        {
            "restitution_table": (dims, e_tab, {"units": "1", "long_name": "Table 2 restitution"}),
            "wall_damping_table": (dims, g_tab, {"units": "kg/s",
                                                  "long_name": "Table 2 wall damping"}),
            "restitution_model": (dims, e_mod, {"units": "1", "long_name":
                                                "restitution of Eq. 16 with the Table 2 damping"}),
            "wall_damping_model": (dims, g_mod, {
                "units": "kg/s",
                "long_name": "damping of Eq. 16 giving the Table 2 restitution"}),
            "restitution_error": (dims, e_mod - e_tab, {"units": "1"}),
            "wall_damping_relative_error": (dims, g_mod / g_tab - 1.0, {"units": "1"}),
        },
        coords={"material": [m.name for m in mats]},
        attrs={"speed_m_per_s": v, "gravity": str(gravity), "clip": int(bool(clip)),
               "sphere_material": get_material(sphere_material).name,
               "sphere_radius_m": float(sphere_radius)},
    )


@dataclass(frozen=True)
class ImpactSpeedFit:
    """Result of :func:`consistent_impact_speed`."""

    speed: float  #: impact speed making Table 2 most self-consistent [m/s]
    drop_height: float  #: the equivalent free-fall drop height v^2 / (2 g) [m]
    residuals: dict[str, float]  #: e(gamma_table, speed) - e_table per material
    rms: float  #: root-mean-square of the residuals
    rms_at_paper_speed: float  #: the same at the paper's 1 cm drop
    at_bound: bool  #: the optimum sits on a search bound (the true optimum may lie beyond)

    def __str__(self) -> str:
        lines = [f"consistent impact speed {self.speed:.4g} m/s (drop {self.drop_height:.4g} m), "
                 f"rms {self.rms:.3g} (at 1 cm drop: {self.rms_at_paper_speed:.3g})"]
        lines += [f"  {k:16s} {v:+.4f}" for k, v in self.residuals.items()]
        return "\n".join(lines)


def consistent_impact_speed(
    *,
    bounds: tuple[float, float] = (0.01, 20.0),
    materials: Sequence[str | Material] | None = None,
    sphere_material: str | Material = SPHERE_MATERIAL,
    sphere_radius: float = SPHERE_RADIUS,
    gravity: bool | float = True,
    clip: bool = True,
) -> ImpactSpeedFit:
    """The impact speed at which the two columns of Table 2 agree best.

    Minimises ``sum_materials [e(gamma_table, v) - e_table]^2`` over ``v`` in ``bounds`` (a
    logarithmic grid, then bounded Brent in log v around the best grid point).
    """
    mats = _table2_materials(materials)
    kw = {"sphere_material": sphere_material, "sphere_radius": sphere_radius, "gravity": gravity,
          "clip": clip}
    lo, hi = (float(b) for b in bounds)
    if not 0.0 < lo < hi:
        raise InputError(f"bounds must satisfy 0 < lo < hi, got {bounds!r}")

    def residuals(v: float) -> np.ndarray:
        return np.array([restitution_coefficient(m, m.wall_damping, v, **kw) - m.restitution
                         for m in mats])

    def cost(logv: float) -> float:
        return float(np.sum(residuals(math.exp(logv)) ** 2))

    grid = np.linspace(math.log(lo), math.log(hi), 25)
    costs = [cost(x) for x in grid]
    k = int(np.argmin(costs))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    res = minimize_scalar(cost, bounds=(a, b), method="bounded", options={"xatol": 1e-6})
    x_best = float(res.x) if res.fun <= costs[k] else float(grid[k])
    v = math.exp(x_best)
    r = residuals(v)
    step = grid[1] - grid[0]
    at_bound = (x_best - grid[0] < 0.5 * step) or (grid[-1] - x_best < 0.5 * step)
    g = _gravity(gravity) or STANDARD_GRAVITY
    return ImpactSpeedFit(
        speed=v,
        drop_height=v * v / (2.0 * g),
        residuals={m.name: float(x) for m, x in zip(mats, r, strict=True)},
        rms=float(np.sqrt(np.mean(r**2))),
        rms_at_paper_speed=float(np.sqrt(np.mean(residuals(_default_speed()) ** 2))),
        at_bound=bool(at_bound),
    )
