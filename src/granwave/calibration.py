"""Calibration of the dissipation coefficients (Appendix of the paper), SI units.

Two parts:

* **Wall damping gamma_w from restitution (Eq. 16).** A sphere dropped on a wall obeys
  ``m u'' = -A_w u^(3/2) - gamma_w u' + m g`` while in contact (``u`` the approach, > 0 in
  contact). :func:`restitution_coefficient` integrates it and returns rebound / impact speed;
  :func:`wall_damping_from_restitution` inverts it by root finding. :func:`table2_consistency`
  reproduces Table 2 both ways and :func:`consistent_impact_speed` finds the impact speed at which
  the two columns of Table 2 agree best.

  The restitution of a linear dashpot on a Hertz contact is **not** a material constant: in the
  units of the undamped impact (max approach ``u_m = (5 m V^2 / (4 A))^(2/5)``, time ``u_m / V``)
  Eq. (16) reads ``x'' = -(5/4) x^(3/2) - zeta x' + G`` with the damping number
  ``zeta = gamma u_m / (m V) = (5/4)^(2/5) gamma m^(-3/5) A^(-2/5) V^(-1/5)`` (see
  :func:`damping_number`) and the gravity number ``G = g u_m / V^2``. The restitution is a function
  of ``zeta`` (and weakly of ``G``), so it depends on the impact speed as ``V^(-1/5)``: slower
  impacts lose relatively more. Every function here therefore takes the impact ``speed``.

* **Chain damping gamma_c from force histories (Eq. 15).** :func:`fit_chain_damping` minimises
  ``R^2(gamma) = sum_i int_0^t_f (f_i^exp - f_i^sim(gamma))^2 dt`` over the instrumented beads, with
  ``f^sim`` from :func:`granwave.simulate`, and reports the estimate with its standard error.
  :func:`read_force_csv` reads measured histories.

Sign convention: the paper prints gamma as negative numbers (its Eq. 1 sign convention); granwave
uses the positive dissipative magnitude throughout (Table 2 steel: 34.05 kg/s).
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import xarray as xr
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize_scalar

from granwave.chain import PAPER_CHAIN_DAMPING, STANDARD_GRAVITY, Chain, Striker
from granwave.contact import Dissipation, LinearDashpot, hertz_stiffness
from granwave.materials import Material, builtin_materials, get_material
from granwave.media import Wall
from granwave.solver.simulate import simulate
from granwave.theory import contact_time, contact_time_constant, transit_time

__all__ = [
    "ChainDampingFit",
    "ImpactSpeedFit",
    "chain_damping_residual",
    "consistent_impact_speed",
    "damping_number",
    "fit_chain_damping",
    "read_force_csv",
    "restitution_coefficient",
    "single_sphere_chain",
    "table2_consistency",
    "wall_damping_from_restitution",
]

#: The sphere of the paper's drop tests (Appendix): 440C steel, R = 4.76 mm.
SPHERE_MATERIAL = "steel_440c"
SPHERE_RADIUS = 4.76e-3

# ------------------------------------------------------------------------------------------------
# Eq. (16): single sphere on a wall
# ------------------------------------------------------------------------------------------------


def _gravity(gravity: bool | float) -> float:
    g = STANDARD_GRAVITY if gravity is True else 0.0 if gravity is False else float(gravity)
    if not math.isfinite(g):
        raise ValueError(f"gravity must be finite, got {gravity!r}")
    return g


def _law(damping: Dissipation | float) -> Dissipation:
    if isinstance(damping, Dissipation):
        return damping
    return LinearDashpot(float(damping))


def _sphere(material, damping, sphere_material, sphere_radius):
    wall_mat = get_material(material)
    s_mat = get_material(sphere_material)
    r = float(sphere_radius)
    if not (math.isfinite(r) and r > 0):
        raise ValueError(f"sphere_radius must be > 0 m, got {sphere_radius!r}")
    m = 4.0 / 3.0 * math.pi * r**3 * s_mat.density
    a_w = hertz_stiffness(s_mat, r, wall_mat)
    return wall_mat, s_mat, r, m, a_w, _law(damping)


def single_sphere_chain() -> Chain:
    """A chain of 0 beads (``Chain((), ())``): with a ``Striker(material=..., radius=...)`` it is
    the single-sphere impact of Eq. (16) in :func:`granwave.simulate`."""
    return Chain((), (), LinearDashpot(0.0))


def damping_number(
    material: str | Material,
    damping: Dissipation | float,
    speed: float,
    *,
    sphere_material: str | Material = SPHERE_MATERIAL,
    sphere_radius: float = SPHERE_RADIUS,
) -> float:
    """Dimensionless damping of Eq. (16), ``zeta = gamma u_m^alpha u_m / (m V)`` (alpha: the law's
    exponent, 0 for the linear dashpot, giving ``(5/4)^(2/5) gamma m^(-3/5) A_w^(-2/5) V^(-1/5)``).

    The restitution coefficient is a function of ``zeta`` (and, weakly, of gravity): equal ``zeta``
    means equal restitution.
    """
    _, _, _, m, a_w, law = _sphere(material, damping, sphere_material, sphere_radius)
    v = _speed(speed)
    u_m = (1.25 * m * v**2 / a_w) ** 0.4
    return law.coefficient * u_m**law.exponent * u_m / (m * v)


def _speed(speed: float) -> float:
    v = float(speed)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"speed must be a finite impact speed > 0 m/s, got {speed!r}")
    return v


def _restitution_ode(zeta: float, alpha: float, grav: float, clip: bool) -> float:
    """Rebound/impact speed of x'' = -(5/4) x^1.5 - zeta x^alpha x' + G, x(0)=0, x'(0)=1."""

    def rhs(_s, y):
        x = y[0] if y[0] > 0.0 else 0.0
        return (y[1], -1.25 * x * math.sqrt(x) - zeta * x**alpha * y[1] + grav)

    def leaves(_s, y):  # the sphere is back at the undeformed surface
        return y[0]

    leaves.terminal = True
    leaves.direction = -1

    def detaches(_s, y):  # the clipped contact force reaches zero while unloading
        x = y[0] if y[0] > 0.0 else 0.0
        return 1.25 * x * math.sqrt(x) + zeta * x**alpha * y[1]

    detaches.terminal = True
    detaches.direction = -1

    def captured(_s, y):  # mechanical energy left (0 at rest on the surface): <= 0, never back
        x = y[0] if y[0] > 0.0 else 0.0
        return 0.5 * y[1] ** 2 + 0.5 * x * x * math.sqrt(x) - grav * x

    captured.terminal = True
    captured.direction = -1

    events = [leaves, detaches if clip and zeta > 0.0 else leaves, captured]
    # LSODA: strongly over-damped impacts (zeta >> 1) are stiff
    sol = solve_ivp(rhs, (0.0, 50.0 * (1.0 + zeta)), [0.0, 1.0], method="LSODA", events=events,
                    rtol=1e-11, atol=1e-13)
    if sol.status != 1 or sol.t_events[2].size:  # captured, or creeping back forever
        return 0.0
    if sol.t_events[0].size:  # left through x = 0
        return float(-sol.y_events[0][0][1])
    x_d, w_d = sol.y_events[1][0]
    w2 = w_d * w_d - 2.0 * grav * max(x_d, 0.0)  # free flight back to x = 0 under gravity
    return math.sqrt(w2) if w2 > 0.0 and w_d < 0.0 else 0.0


def _restitution_sim(wall_mat, s_mat, r, law, v, g, clip) -> float:
    striker = Striker(velocity=v, material=s_mat, radius=r)
    m = 4.0 / 3.0 * math.pi * r**3 * s_mat.density
    a_w = hertz_stiffness(s_mat, r, wall_mat)
    t_c = contact_time_constant() * m**0.4 * v**-0.2 * a_w**-0.4
    u_m = (1.25 * m * v**2 / a_w) ** 0.4
    zeta = law.coefficient * u_m**law.exponent * u_m / (m * v)
    t_end = 3.0 * t_c * (1.0 + zeta)
    ds = simulate(single_sphere_chain(), Wall(wall_mat, damping=law), striker=striker,
                  t_end=t_end, output_interval=t_c / 4000.0, sensors=(), gravity=g, clip=clip)
    u = ds["displacement"].values[:, 0] - ds["medium_displacement"].values
    w = ds["velocity"].values[:, 0]
    k0 = int(np.argmax(u))
    out = np.nonzero(u[k0:] < 0.0)[0]
    if out.size == 0:
        return 0.0
    k = k0 + int(out[0])
    lam = u[k - 1] / (u[k - 1] - u[k])  # linear interpolation to the crossing u = 0
    return float(-(w[k - 1] + lam * (w[k] - w[k - 1])) / v)


def restitution_coefficient(
    material: str | Material,
    damping: Dissipation | float,
    speed: float,
    *,
    sphere_material: str | Material = SPHERE_MATERIAL,
    sphere_radius: float = SPHERE_RADIUS,
    gravity: bool | float = True,
    clip: bool = True,
    method: str = "ode",
) -> float:
    """Restitution coefficient of a sphere dropped on a wall with dashpot ``damping`` (Eq. 16).

    Integrates ``m u'' = -A_w u^(3/2) - gamma_w u' + m g`` from first touch (``u = 0``,
    ``u' = speed``) and returns the speed with which the sphere is back at the undeformed surface
    divided by ``speed``. The dashpot acts only during contact.

    Parameters
    ----------
    material : str or Material
        Wall material (E_w, nu_w enter A_w of Eq. 1).
    damping : float or Dissipation
        gamma_w [kg/s], positive magnitude (a number is a linear dashpot; a
        :class:`~granwave.KuwabaraKono` law is accepted too).
    speed : float
        Impact speed [m/s] (a 1 cm drop: 0.443 m/s). The result depends on it (module docstring).
    sphere_material, sphere_radius
        The dropped sphere (default: the paper's 440C sphere, R = 4.76 mm).
    gravity : bool or float
        Gravity during the contact (True: 9.80665 m/s^2). It is a small effect (~1e-3).
    clip : bool
        True (default, as :func:`granwave.simulate`): the contact force never pulls, so the sphere
        separates when ``A u^1.5 + gamma u'`` reaches zero and flies freely back to ``u = 0``.
        False: the literal Eq. (16), whose dashpot pulls until ``u = 0``.
    method : {"ode", "simulate"}
        "ode": a dimensionless solve_ivp (DOP853, rtol 1e-11) with contact events (fast, used by the
        inverse); "simulate": :func:`granwave.simulate` on a 0-bead chain (the production kernel).

    Returns
    -------
    float
        e = rebound speed / impact speed, in [0, 1] up to the integration error (~1e-9); 0 if the
        sphere does not come back (captured by gravity, or creeping back forever).
    """
    wall_mat, s_mat, r, m, a_w, law = _sphere(material, damping, sphere_material, sphere_radius)
    v = _speed(speed)
    g = _gravity(gravity)
    if method == "simulate":
        return _restitution_sim(wall_mat, s_mat, r, law, v, g, clip)
    if method != "ode":
        raise ValueError(f"method must be 'ode' or 'simulate', got {method!r}")
    u_m = (1.25 * m * v**2 / a_w) ** 0.4
    zeta = law.coefficient * u_m**law.exponent * u_m / (m * v)
    return _restitution_ode(zeta, law.exponent, g * u_m / v**2, clip)


def wall_damping_from_restitution(
    material: str | Material,
    restitution: float,
    speed: float,
    *,
    sphere_material: str | Material = SPHERE_MATERIAL,
    sphere_radius: float = SPHERE_RADIUS,
    gravity: bool | float = True,
    clip: bool = True,
    max_damping: float = 1e6,
) -> float:
    """Inverse of :func:`restitution_coefficient`: the linear gamma_w [kg/s] giving ``restitution``.

    Root finding (``scipy.optimize.brentq``) on ``e(gamma) - restitution`` for gamma in
    ``[0, max_damping]``; ``e(0) = 1`` exactly (the undamped impact is conservative, with or
    without gravity), and ``e`` decreases monotonically with gamma.

    Raises
    ------
    ValueError
        If ``restitution`` is not in (0, 1), or no gamma up to ``max_damping`` reaches it (e.g. with
        ``clip=False`` the sphere is captured beyond a critical damping, so small restitutions are
        unreachable).
    """
    e_t = float(restitution)
    if not (math.isfinite(e_t) and 0.0 < e_t < 1.0):
        raise ValueError(
            f"restitution must lie in (0, 1) for a dissipative wall, got {restitution!r}"
        )
    kw = {"sphere_material": sphere_material, "sphere_radius": sphere_radius, "gravity": gravity,
          "clip": clip}

    def f(gam: float) -> float:
        return restitution_coefficient(material, gam, speed, **kw) - e_t

    _, _, _, m, a_w, _ = _sphere(material, 0.0, sphere_material, sphere_radius)
    v = _speed(speed)
    u_m = (1.25 * m * v**2 / a_w) ** 0.4
    lo, hi = 0.0, 0.25 * m * v / u_m  # zeta = 0.25
    f_hi = f(hi)
    while f_hi > 0.0:
        lo, hi = hi, 2.0 * hi
        if hi > max_damping:
            e_min = f(max_damping) + e_t
            raise ValueError(
                f"restitution {e_t:g} is unreachable on {get_material(material).name} at "
                f"{v:g} m/s: even gamma_w = {max_damping:g} kg/s gives e = {e_min:.4g}"
            )
        f_hi = f(hi)
    if f_hi == 0.0:
        return hi
    return float(brentq(f, lo, hi, xtol=1e-12, rtol=1e-10))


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
        raise ValueError(f"bounds must satisfy 0 < lo < hi, got {bounds!r}")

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


# ------------------------------------------------------------------------------------------------
# Eq. (15): chain damping from force histories
# ------------------------------------------------------------------------------------------------

_BEAD_COLUMN = re.compile(r"^\s*(?:bead|sensor|particle|b)?[\s_#\-]*(\d+)\b", re.IGNORECASE)


def read_force_csv(path: str | Path) -> xr.Dataset:
    """Read measured force histories.

    The first column is the time [s] since the striker impact; every other column is the force [N]
    on one instrumented bead, its header naming the bead (1-based from the struck end): ``bead_2``,
    ``bead 4``, ``sensor_6``, or a plain integer ``8``. Comma, semicolon, tab or whitespace
    separated; lines starting with ``#`` are comments; empty cells are NaN.

    Returns
    -------
    xarray.Dataset
        ``sensor_force(time, sensor)`` [N] with the bead indices as the ``sensor`` coordinate, in
        the layout of :func:`granwave.simulate`.
    """
    path = Path(path)
    lines = [ln for ln in path.read_text("utf-8").splitlines()
             if ln.strip() and not ln.lstrip().startswith("#")]
    if len(lines) < 3:
        raise ValueError(f"{path}: needs a header row and at least two rows of data")
    try:
        dialect = csv.Sniffer().sniff(lines[0], delimiters=",;\t ")
        delim = dialect.delimiter
    except csv.Error:
        delim = ","
    rows = list(csv.reader(lines, delimiter=delim, skipinitialspace=True))
    if delim == " ":
        rows = [[c for c in row if c != ""] for row in rows]
    header, body = rows[0], rows[1:]
    if len(header) < 2:
        raise ValueError(f"{path}: needs a time column and at least one bead column")
    beads = []
    for name in header[1:]:
        mt = _BEAD_COLUMN.match(name)
        if not mt:
            raise ValueError(
                f"{path}: cannot read a bead index from column header {name!r} "
                "(use names like 'bead_2' or '2')"
            )
        beads.append(int(mt.group(1)))
    if len(set(beads)) != len(beads):
        raise ValueError(f"{path}: duplicate bead columns {beads}")
    try:
        data = np.array([[float(c) if c.strip() else np.nan for c in row] for row in body])
    except ValueError as exc:
        raise ValueError(f"{path}: non-numeric data ({exc})") from None
    if data.ndim != 2 or data.shape[1] != len(header):
        raise ValueError(f"{path}: every row must have {len(header)} columns")
    t = data[:, 0]
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError(f"{path}: the time column must be finite and strictly increasing")
    return xr.Dataset(
        {"sensor_force": (("time", "sensor"), data[:, 1:],
                          {"units": "N", "long_name": "measured sensor force"})},
        coords={"time": ("time", t, {"units": "s"}),
                "sensor": ("sensor", np.array(beads, dtype=np.int64))},
        attrs={"source": str(path.name)},
    )


def _force_data(data, beads) -> tuple[np.ndarray, tuple[int, ...], np.ndarray]:
    if isinstance(data, (str, Path)):
        data = read_force_csv(data)
    if isinstance(data, xr.Dataset):
        if "sensor_force" not in data:
            raise ValueError("data has no 'sensor_force' variable")
        da = data["sensor_force"]
    elif isinstance(data, xr.DataArray):
        da = data
    else:
        raise TypeError("data must be an xarray Dataset/DataArray with sensor_force(time, sensor) "
                        f"or the path of a CSV file, got {type(data).__name__}")
    if set(da.dims) != {"time", "sensor"}:
        raise ValueError(f"sensor_force must have dims (time, sensor), got {da.dims}")
    available = [int(s) for s in da["sensor"].values]
    beads = tuple(available) if beads is None else tuple(int(b) for b in beads)
    missing = [b for b in beads if b not in available]
    if missing:
        raise ValueError(f"beads {missing} are not in the data (it has {available})")
    if not beads:
        raise ValueError("no beads to fit")
    da = da.sel(sensor=list(beads)).transpose("time", "sensor")
    return np.asarray(da["time"].values, float), beads, np.asarray(da.values, float)


@dataclass(frozen=True)
class ChainDampingFit:
    """Result of :func:`fit_chain_damping` (gamma in kg/s, positive dissipative magnitude)."""

    gamma: float  #: least-squares estimate of gamma_c [kg/s]
    stderr: float  #: its standard error [kg/s] (nan if the curvature is not positive)
    residual: float  #: R^2(gamma) at the minimum [N^2 s]
    sigma: float  #: residual standard deviation per sample [N]
    n_samples: int  #: number of (time, bead) samples in the window
    t_final: float  #: t_f [s], end of the fitted window
    beads: tuple[int, ...]  #: the beads fitted
    curvature: float  #: d^2 R^2 / d gamma^2 at the minimum [N^2 s^3 / kg^2]
    at_bound: bool  #: the estimate sits on a bound of the search interval
    per_bead_residual: dict[int, float] = field(default_factory=dict)  #: R_i^2 at the minimum
    evaluations: tuple[tuple[float, float], ...] = ()  #: every (gamma, R^2) evaluated

    def __str__(self) -> str:
        flag = " (at a bound of the search interval)" if self.at_bound else ""
        return (f"gamma_c = {self.gamma:.4g} +/- {self.stderr:.2g} kg/s{flag}; "
                f"t_f = {self.t_final * 1e3:.4g} ms, {len(self.beads)} beads, "
                f"{self.n_samples} samples, residual sd {self.sigma:.3g} N")


def _appendix_setup(chain, medium, striker):
    chain = Chain.uniform(28) if chain is None else chain
    medium = Wall("steel_440c") if medium is None else medium
    striker = Striker() if striker is None else striker
    return chain, medium, striker


def _with_gamma(chain: Chain, gamma: float) -> Chain:
    return replace(chain, damping=type(chain.damping)(float(gamma)))


def _estimate_t_final(chain, medium, striker, gamma, options) -> float:
    """Time of the first maximum of the force on the medium: the incident wave is at the end."""
    t_arrive = 0.5 * transit_time(chain, striker, sensor=1) if chain.n_beads > 1 else 0.0
    t_end = 2.0 * t_arrive + 5.0 * contact_time(chain, medium, striker)
    ds = simulate(_with_gamma(chain, gamma), medium, striker=striker, t_end=t_end,
                  sensors=(chain.n_beads,), record="sensors", output_interval=0.1e-6, **options)
    return float(ds["time"].values[int(np.argmax(ds["medium_force"].values))])


def _problem(data, beads, t_final, chain, medium, striker, gamma_ref, simulate_options):
    t, beads, f_exp = _force_data(data, beads)
    chain, medium, striker = _appendix_setup(chain, medium, striker)
    bad = [b for b in beads if not 1 <= b <= chain.n_beads]
    if bad:
        raise ValueError(f"beads {bad} are not in the chain of {chain.n_beads} beads")
    options = dict(simulate_options or {})
    for key in ("sensors", "t_end", "striker", "record", "output_interval"):
        if key in options:
            raise ValueError(f"simulate_options may not set {key!r}")
    if t_final is None:
        t_final = _estimate_t_final(chain, medium, striker, gamma_ref, options)
    t_final = min(float(t_final), float(t[-1]))
    win = (t >= 0.0) & (t <= t_final)
    if win.sum() < 3:
        raise ValueError(f"fewer than 3 samples in the window [0, {t_final:.4g}] s")
    tw, fw = t[win], f_exp[win]
    dts = np.diff(tw)
    uniform = np.allclose(dts, dts[0], rtol=1e-6, atol=0.0)
    aligned = uniform and abs(tw[0] / dts[0] - round(tw[0] / dts[0])) < 1e-6
    out_dt = float(dts[0]) if aligned else min(float(np.min(dts)), 0.25e-6)
    t_end = float(tw[-1]) + out_dt
    finite = np.isfinite(fw)

    def simulated(gamma: float) -> np.ndarray:
        ds = simulate(_with_gamma(chain, gamma), medium, striker=striker, t_end=t_end,
                      sensors=beads, record="sensors", output_interval=out_dt, **options)
        ts = ds["time"].values
        fs = ds["sensor_force"].values
        return np.stack([np.interp(tw, ts, fs[:, i]) for i in range(len(beads))], axis=1)

    def per_bead(gamma: float) -> np.ndarray:
        sq = (fw - simulated(gamma)) ** 2
        out = np.empty(len(beads))
        for i in range(len(beads)):
            ok = finite[:, i]
            out[i] = np.trapezoid(sq[ok, i], tw[ok]) if ok.sum() > 1 else 0.0
        return out

    return beads, t_final, tw, int(finite.sum()), per_bead


def chain_damping_residual(
    data,
    gammas: float | Sequence[float],
    *,
    beads: Sequence[int] | None = None,
    t_final: float | None = None,
    chain: Chain | None = None,
    medium=None,
    striker: Striker | None = None,
    simulate_options: Mapping | None = None,
) -> np.ndarray:
    """``R^2(gamma)`` of Eq. (15) [N^2 s] for each gamma in ``gammas`` (same inputs as
    :func:`fit_chain_damping`)."""
    g = np.atleast_1d(np.asarray(gammas, float))
    _, _, _, _, per_bead = _problem(data, beads, t_final, chain, medium, striker,
                                    PAPER_CHAIN_DAMPING, simulate_options)
    return np.array([per_bead(x).sum() for x in g])


def fit_chain_damping(
    data,
    *,
    beads: Sequence[int] | None = None,
    t_final: float | None = None,
    chain: Chain | None = None,
    medium=None,
    striker: Striker | None = None,
    bounds: tuple[float, float] = (0.0, 20.0),
    simulate_options: Mapping | None = None,
) -> ChainDampingFit:
    """Least-squares fit of the chain damping gamma_c to measured force histories (Eq. 15).

    Minimises ``R^2(gamma) = sum_i int_0^t_f [f_i^exp(t) - f_i^sim(t, gamma)]^2 dt`` over the
    instrumented beads ``i``, where ``f^sim`` is the sensor force of :func:`granwave.simulate` for
    ``chain`` with its dissipation coefficient set to gamma (same law), on ``medium``, hit by
    ``striker``. The integral is the trapezoid rule on the measured samples (the simulation is
    sampled on the same grid when the data are uniformly sampled from t = 0, else interpolated).

    Parameters
    ----------
    data : xarray.Dataset, xarray.DataArray, str or Path
        ``sensor_force(time, sensor)`` (a :func:`granwave.simulate` result or
        :func:`read_force_csv` output) or the path of such a CSV. Time 0 is the striker impact.
    beads : sequence of int, optional
        Beads to fit (1-based from the struck end); default: every bead in the data.
    t_final : float, optional
        t_f [s]. Default: the time at which the incident wave reaches the end of the chain,
        estimated as the first maximum of the force on the medium in a simulation at the paper's
        gamma_c (clipped to ``bounds``), so the window holds the incident waves only: the wall
        reflection has not yet come back to any sensor, and the restitutional loss at the wall
        (gamma_w) is excluded, as in the Appendix.
    chain, medium, striker
        The set-up; default the Appendix's: 28 beads of 440C (R = 4.76 mm) on a 440C steel wall
        with its Table 2 damping, 1 cm drop.
    bounds : (float, float)
        Search interval for gamma [kg/s] (bounded Brent after a coarse grid).
    simulate_options : mapping, optional
        Extra keywords for :func:`granwave.simulate` (``gravity``, ``initial``, ``clip``,
        ``accuracy``, ...), as used to acquire or simulate the data.

    Returns
    -------
    ChainDampingFit
        The estimate and its standard error from the usual nonlinear least-squares formulas:
        ``sigma^2 = R^2_min / (n_samples - 1)`` and
        ``var(gamma) = 2 sigma^2 / (d^2 R^2/d gamma^2)``, the curvature by central finite
        differences at the minimum. Exact for white measurement
        noise; correlated noise (e.g. averaged, filtered signals) makes it optimistic.
    """
    lo, hi = (float(b) for b in bounds)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
        raise ValueError(f"bounds must satisfy 0 <= lo < hi (finite, kg/s), got {bounds!r}")
    gamma_ref = min(max(PAPER_CHAIN_DAMPING, lo), hi)
    beads, t_final, tw, n_samples, per_bead = _problem(
        data, beads, t_final, chain, medium, striker, gamma_ref, simulate_options)

    history: dict[float, float] = {}

    def r2(gamma: float) -> float:
        gamma = float(gamma)
        if gamma not in history:
            history[gamma] = float(per_bead(gamma).sum())
        return history[gamma]

    grid = np.linspace(lo, hi, 11)
    costs = [r2(x) for x in grid]
    k = int(np.argmin(costs))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    res = minimize_scalar(r2, bounds=(a, b), method="bounded",
                          options={"xatol": 1e-6 * max(1.0, hi - lo)})
    gamma = float(res.x) if r2(res.x) <= costs[k] else float(grid[k])
    r_min = r2(gamma)

    h = 0.05 * max(abs(gamma), 1.0)
    h = min(h, 0.25 * (hi - lo))
    if gamma - h >= lo and gamma + h <= hi:
        curv = (r2(gamma + h) - 2.0 * r_min + r2(gamma - h)) / h**2
    elif gamma - h < lo:
        curv = (r2(gamma + 2 * h) - 2.0 * r2(gamma + h) + r_min) / h**2
    else:
        curv = (r_min - 2.0 * r2(gamma - h) + r2(gamma - 2 * h)) / h**2
    sigma2 = r_min / max(n_samples - 1, 1)
    stderr = math.sqrt(2.0 * sigma2 / curv) if curv > 0 else math.nan
    tol = 1e-3 * max(1.0, hi - lo)
    return ChainDampingFit(
        gamma=gamma,
        stderr=stderr,
        residual=r_min,
        sigma=math.sqrt(sigma2 / float(np.mean(np.diff(tw)))),
        n_samples=n_samples,
        t_final=t_final,
        beads=beads,
        curvature=float(curv),
        at_bound=bool(gamma - lo < tol or hi - gamma < tol),
        per_bead_residual={bd: float(x) for bd, x in zip(beads, per_bead(gamma), strict=True)},
        evaluations=tuple(sorted(history.items())),
    )
