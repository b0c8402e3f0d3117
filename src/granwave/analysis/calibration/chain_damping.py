"""Chain damping gamma_c from force histories (Eq. 15 of the Appendix), SI units.

:func:`fit_chain_damping` minimises ``R^2(gamma) = sum_i int_0^t_f (f_i^exp - f_i^sim(gamma))^2 dt``
over the instrumented beads, with ``f^sim`` from :func:`granwave.simulate`, and reports the
estimate with its standard error (:class:`ChainDampingFit`); :func:`chain_damping_residual`
evaluates ``R^2`` itself.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import minimize_scalar

from granwave.analysis.calibration.force_data import load_force_data
from granwave.analysis.theory import contact_time, transit_time
from granwave.core.errors import InputError
from granwave.core.validation import positive
from granwave.model.chain import PAPER_CHAIN_DAMPING, Chain, Striker
from granwave.model.media import Wall
from granwave.solver.simulate import simulate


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


def _time(name: str, value) -> float:
    return positive(name, value, "s")


def _problem(data, beads, t_final, chain, medium, striker, gamma_ref, simulate_options):
    t, beads, f_exp = load_force_data(data, beads)
    chain, medium, striker = _appendix_setup(chain, medium, striker)
    bad = [b for b in beads if not 1 <= b <= chain.n_beads]
    if bad:
        raise InputError(f"beads {bad} are not in the chain of {chain.n_beads} beads")
    options = dict(simulate_options or {})
    for key in ("sensors", "t_end", "striker", "record", "output_interval"):
        if key in options:
            raise InputError(f"simulate_options may not set {key!r}")
    if t_final is None:
        t_final = _estimate_t_final(chain, medium, striker, gamma_ref, options)
    t_final = min(_time("t_final", t_final), float(t[-1]))
    win = (t >= 0.0) & (t <= t_final)
    if win.sum() < 3:
        raise InputError(f"fewer than 3 samples in the window [0, {t_final:.4g}] s: the data hold "
                         f"{t.size} samples from {t[0]:.4g} to {t[-1]:.4g} s (times must be in "
                         "seconds since the impact)")
    tw, fw = t[win], f_exp[win]
    holes = ~np.isfinite(fw)
    if holes.any():  # (a gap would be bridged by the integral: R^2 and gamma_c silently off)
        i, k = np.argwhere(holes)[0]
        raise InputError(f"data: bead {beads[k]} has {int(holes[:, k].sum())} missing or "
                         f"non-finite force value(s) in the fit window [0, {t_final:.4g}] s, the "
                         f"first at t = {tw[i]:.6g} s; fill them or cut the window (t_final)")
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
        :func:`read_force_csv` output), the path of such a CSV, or the path of a granwave netCDF
        result (:func:`granwave.save`; its ``sensor_force`` is used). Time 0 is the striker impact,
        in seconds.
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
        raise InputError(f"bounds must satisfy 0 <= lo < hi (finite, kg/s), got {bounds!r}")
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
