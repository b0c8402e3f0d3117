"""Transducer design by expected information: which set-up measures a specimen best (``granwave design``).

A design file (TOML) holds

- ``[materials.NAME]`` and ``[base]``: as in a fit file (the known part of the set-up);
- ``[unknowns]``: the specimen prior, as a fit file's (``"medium.youngs_modulus" = { range =
  ["1GPa", "10GPa"], prior = "log-uniform" }``);
- ``[candidates]``: axes of set-ups, ``KEY = [VALUE, ...]`` with KEY any run-table key
  (``bead_radius``, ``bead_material``, ``beads``, ``sensor``, ``drop_height``, ``velocity``,
  ``sensor_kind``, ...) or ``strikes`` (integers >= 2); the candidates are every combination;
- ``[noise]`` (optional): the per-strike noise of the features, as the fit's likelihood sees it:
  ``speed_scatter`` (0.0045: the relative sd of the impact velocity, which moves every feature
  together), and the detection error of a strike, either ``detection = { FEATURE = SD }`` or
  estimated from synthetic strikes of each set-up at the prior's centre
  (:func:`granwave.study.inverse.synthetic.synthetic_strikes`: ``noise`` 0.004 of the incident
  peak, ``rate`` "2MHz", ``bits`` 12, ``strikes_for_noise`` 12, ``seed``; then the scatter of
  the features :func:`granwave.analysis.features.analyze_traces` finds in them);
- ``[design]`` (optional): ``features`` (default: all four that a set-up's model shows),
  ``coupling`` ("ac"), ``strikes`` (8: where ``[candidates]`` has none), ``prior_points`` (3 per
  unknown), ``step`` (0.02 of the prior box: the finite-difference step), ``resolve = { PATH =
  0.05 }`` (a relative change to resolve: the fewest strikes for it), ``rank_by`` (a PATH).

The expected sd. For each candidate and each prior point (Gauss-Legendre in the sampling
coordinate ``z`` of the fit, weighted by the prior), the feature Jacobian ``J = df/dz`` by central
differences and the speed sensitivity ``g = df/d ln v`` (all candidates' runs in one
:func:`granwave.solver.batch.run_batch` call). A strike's features scatter with covariance
``S = s^2 g g^T + diag(e^2)`` (``s`` the speed scatter, ``e`` the detection sd); the fit's
likelihood is a Student-t in the mean of ``n`` strikes whose scale is ``S / n x (n - 1) / nu``
(``p`` features, ``d`` unknowns, ``nu = n - 2 p + 2 d - 1`` degrees of freedom, or per feature
with ``n - 1`` and ``S``'s diagonal where there are too few strikes, as
:class:`granwave.study.inverse.mcmc.DataSetLikelihood`). Its posterior is wider than a
known-noise Gaussian's: the information of the mean is ``F = n / c J^T S^-1 J`` with ``c = k (n -
2) / ((k - 1) (k - 2))``, ``k = n - p + d - 1`` (``(n - 1) / (n - 3)`` per feature;
:func:`small_sample_factor`),
plus the prior's own information (``1 / prior variance`` in ``z``). The posterior covariance is
``F^-1``; its sd, in the unknown's unit, averaged over the prior points, is the expected sd.
``fisher_sd`` is the same without the small-sample factor ``c`` (known noise): it falls as
``1 / sqrt(n)`` wherever the data outweigh the prior.

Every error is one line naming the key.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from granwave.config import MaterialTable, Run, build_run, read_toml
from granwave.config.paths import apply
from granwave.core.errors import InputError, show
from granwave.core.units import format_quantity, parse_quantity
from granwave.metrics import dynamic_ratio
from granwave.model.materials import Material
from granwave.solver.batch import run_batch
from granwave.study.inverse.spec import (
    FIT_FEATURES,
    PAPER_SPEED_SCATTER,
    Unknown,
    _check_applies,
    _unknowns,
    read_setup,
)

_TOP_KEYS = ("materials", "base", "unknowns", "candidates", "noise", "design", "title", "description")
_NOISE_KEYS = ("speed_scatter", "detection", "noise", "rate", "bits", "strikes_for_noise", "seed")
_DESIGN_KEYS = ("features", "coupling", "strikes", "prior_points", "step", "resolve", "rank_by")
#: relative step in the impact velocity for the speed sensitivity (as the fit's)
SPEED_STEP = 0.01
#: two specimens differing by ``resolve`` are told apart at 95 %: the change >= 1.96 sqrt(2) sd
RESOLVE_Z = 1.96 * math.sqrt(2.0)
MAX_STRIKES = 100_000


@dataclass(frozen=True)
class NoiseModel:
    """The per-strike noise of the features (see the module docstring)."""

    speed_scatter: float = PAPER_SPEED_SCATTER
    detection: dict[str, float] | None = None
    noise: float = 0.004
    rate: float = 2e6
    bits: int = 12
    strikes_for_noise: int = 12
    seed: int = 0


@dataclass(frozen=True)
class Candidate:
    """One set-up: its run-table overrides of ``[base]``, its number of strikes and its run."""

    overrides: dict
    strikes: int
    run: Run

    @property
    def setup(self) -> dict:
        """The candidate as the JSON shows it: its overrides and its strikes."""
        return {**self.overrides, "strikes": self.strikes}


@dataclass(frozen=True)
class DesignSpec:
    """A parsed design file."""

    base: dict
    materials: dict[str, Material]
    unknowns: tuple[Unknown, ...]
    candidates: tuple[Candidate, ...]
    noise: NoiseModel = NoiseModel()
    features: tuple[str, ...] | None = None
    coupling: str = "ac"
    prior_points: int = 3
    step: float = 0.02
    resolve: dict[str, float] = field(default_factory=dict)
    rank_by: str | None = None
    title: str = ""

    @classmethod
    def from_toml(cls, path: str | Path) -> DesignSpec:
        """Read a design file."""
        return cls.from_dict(read_toml(Path(path), "design file"))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> DesignSpec:
        """Parse a design file's tables (see the module docstring)."""
        materials, base, base_run = read_setup(d, "design file", "[base], [unknowns], [candidates]", _TOP_KEYS)
        unknowns = _unknowns(d.get("unknowns"))
        for u in unknowns:
            if u.role == "discrepancy":
                raise InputError(f"unknowns.{u.path}: a design's unknowns are the specimen's and the set-up's "
                                 "(a discrepancy term needs reference data)")
        table = MaterialTable(materials)
        for u in unknowns:
            _check_applies(u, base_run, table, "[base]")
        opts = _table(d.get("design"), "design", _DESIGN_KEYS)
        strikes_default = _integer(opts.get("strikes", 8), "design.strikes", 2, MAX_STRIKES)
        candidates = _candidates(d.get("candidates"), base, materials, unknowns, strikes_default)
        noise = _noise(_table(d.get("noise"), "noise", _NOISE_KEYS))
        features = opts.get("features")
        if features is not None:
            if isinstance(features, str):
                features = [features]
            if not isinstance(features, list) or not features:
                raise InputError(f"design.features: expected a list of {', '.join(FIT_FEATURES)}")
            for f in features:
                if f not in FIT_FEATURES:
                    raise InputError(f"design.features: unknown feature {show(f)}; known: {', '.join(FIT_FEATURES)}")
            features = tuple(features)
        coupling = opts.get("coupling", "ac")
        if coupling not in ("ac", "dc"):
            raise InputError(f"design.coupling: must be ac (dynamic forces) or dc (total forces), got {show(coupling)}")
        points = _integer(opts.get("prior_points", 3), "design.prior_points", 1, 9)
        step = opts.get("step", 0.02)
        if isinstance(step, bool) or not isinstance(step, (int, float)) or not 0 < step <= 0.1:
            raise InputError(f"design.step: the finite-difference step as a fraction of the prior box, "
                             f"0 < step <= 0.1, got {show(step)}")
        paths = [u.path for u in unknowns]
        resolve = opts.get("resolve", {}) or {}
        if not isinstance(resolve, Mapping):
            raise InputError("design.resolve: expected a table PATH = RELATIVE_CHANGE, e.g. "
                             '{ "medium.youngs_modulus" = 0.05 }')
        res: dict[str, float] = {}
        for p, v in resolve.items():
            if p not in paths:
                raise InputError(f"design.resolve.{p}: not an unknown ({', '.join(paths)})")
            if isinstance(v, str) and v.strip().endswith("%"):
                try:
                    v = float(v.strip()[:-1]) / 100.0
                except ValueError:
                    raise InputError(f"design.resolve.{p}: expected a fraction (0.05) or a percentage "
                                     f"('5%'), got {show(v)}") from None
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < 1:
                raise InputError(f"design.resolve.{p}: a relative change 0 < value < 1 (0.05: 5 %), got {show(v)}")
            res[p] = float(v)
        rank_by = opts.get("rank_by")
        if rank_by is not None and rank_by not in paths:
            raise InputError(f"design.rank_by: not an unknown, got {show(rank_by)}; unknowns: {', '.join(paths)}")
        return cls(base, materials, unknowns, candidates, noise, features, coupling, points, float(step), res,
                   rank_by, str(d.get("title", "")))


def _table(t, name: str, allowed) -> dict:
    if t is None:
        return {}
    if not isinstance(t, Mapping):
        raise InputError(f"{name}: expected a table ({', '.join(allowed)})")
    bad = sorted(set(t) - set(allowed))
    if bad:
        raise InputError(f"{name}: unknown key(s) {', '.join(bad)}; known: {', '.join(allowed)}")
    return dict(t)


def _integer(v, name: str, low: int, high: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
        raise InputError(f"{name}: must be an integer in [{low}, {high}], got {show(v)}")
    return v


def _candidates(table, base: dict, materials, unknowns, strikes_default: int) -> tuple[Candidate, ...]:
    if table is None:
        table = {}
    if not isinstance(table, Mapping):
        raise InputError("candidates: expected a table of axes KEY = [VALUE, ...] (run-table keys or strikes)")
    axes: dict[str, list] = {}
    for k, v in table.items():
        values = list(v) if isinstance(v, list) else [v]
        if not values:
            raise InputError(f"candidates.{k}: an empty list; give at least one value")
        axes[k] = values
    strikes = axes.pop("strikes", [strikes_default])
    for n in strikes:
        _integer(n, "candidates.strikes", 2, MAX_STRIKES)
    mtable = MaterialTable(materials)
    out = []
    runs: dict[tuple, Run] = {}
    for combo in itertools.product(*axes.values()):
        over = dict(zip(axes, combo, strict=True))
        key = tuple(map(repr, combo))
        if key not in runs:
            for k, v in over.items():
                try:
                    run = build_run({**base, k: v}, materials)
                except InputError as e:
                    raise InputError(f"candidates.{k} = {show(v)}: {e}") from None
            try:
                run = build_run({**base, **over}, materials)
            except InputError as e:
                raise InputError(f"candidates ({_label(over)}): {e}") from None
            for u in unknowns:
                _check_applies(u, run, mtable, f"candidates ({_label(over)})")
            runs[key] = run
        for n in strikes:
            out.append(Candidate(over, int(n), runs[key]))
    if len(out) > 500:
        raise InputError(f"candidates: {len(out)} combinations; at most 500 (fewer values per axis)")
    return tuple(out)


def _label(over: Mapping) -> str:
    return ", ".join(f"{k} = {v}" for k, v in over.items()) or "the base set-up"


def _noise(t: dict) -> NoiseModel:
    speed = t.get("speed_scatter", PAPER_SPEED_SCATTER)
    if isinstance(speed, bool) or not isinstance(speed, (int, float)) or not 0 <= speed < 0.5:
        raise InputError(f"noise.speed_scatter: the relative sd of the impact velocity, 0 <= value < 0.5, "
                         f"got {show(speed)}")
    det = t.get("detection")
    if det is not None:
        if not isinstance(det, Mapping) or not det:
            raise InputError("noise.detection: expected a table FEATURE = SD (per strike), e.g. "
                             '{ psw_tof_s = "50ns", psw_ratio = 0.002 }')
        out = {}
        for f, v in det.items():
            if f not in FIT_FEATURES:
                raise InputError(f"noise.detection.{f}: unknown feature; known: {', '.join(FIT_FEATURES)}")
            x = parse_quantity(v, FIT_FEATURES[f], f"noise.detection.{f}")
            if not (x >= 0 and math.isfinite(x)):
                raise InputError(f"noise.detection.{f}: must be a finite value >= 0, got {show(v)}")
            out[f] = float(x)
        det = out
    noise = t.get("noise", 0.004)
    if isinstance(noise, bool) or not isinstance(noise, (int, float)) or not 0 < noise <= 0.5:
        raise InputError(f"noise.noise: white noise as a fraction of the incident peak, 0 < value <= 0.5, "
                         f"got {show(noise)}")
    rate = parse_quantity(t.get("rate", "2MHz"), "Hz", "noise.rate")
    if not 2e4 <= rate <= 1e9:
        raise InputError(f"noise.rate: the sampling rate, 20 kHz to 1 GHz, got {show(t.get('rate'))}")
    bits = _integer(t.get("bits", 12), "noise.bits", 4, 24)
    k = _integer(t.get("strikes_for_noise", 12), "noise.strikes_for_noise", 3, 256)
    seed = _integer(t.get("seed", 0), "noise.seed", 0, 2**31)
    return NoiseModel(float(speed), det, float(noise), float(rate), bits, k, seed)


# ------------------------------------------------------------------------------------------------
# the computation


def prior_points(unknowns, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre points in the sampling coordinates ``z`` (tensor grid, ``k`` per unknown) and
    their weights (the Gauss weight times the prior density, summing to 1)."""
    x, w = np.polynomial.legendre.leggauss(k)
    z1, w1 = (x + 1.0) / 2.0, w / 2.0
    grid = np.array(list(itertools.product(z1, repeat=len(unknowns))))
    wts = np.array([math.prod(c) for c in itertools.product(w1, repeat=len(unknowns))])
    lp = sum(u.log_prior(grid[:, j]) for j, u in enumerate(unknowns))
    wts = wts * np.exp(lp - np.max(lp))
    return grid, wts / wts.sum()


def features_of(metrics: Mapping, coupling: str) -> dict[str, float | None]:
    """The four fit features of a run's metrics (ratios of dynamic forces for ``coupling`` "ac")."""
    out = {f: metrics.get(f) for f in FIT_FEATURES}
    if coupling == "ac":
        for f in FIT_FEATURES:
            if f.endswith("_ratio"):
                out[f] = dynamic_ratio(metrics, f.split("_")[0])
    return out


def small_sample_factor(n: int, p: int, d: int = 1) -> tuple[float, str]:
    """The factor ``c`` by which the fit's Student-t widens the posterior variance of ``d``
    unknowns from a mean of ``n`` strikes of ``p`` features over the known-noise Gaussian's, and
    the likelihood's mode (:class:`granwave.study.inverse.mcmc.DataSetLikelihood`).

    Full mode (``n >= p + 2`` and ``nu = n - 2 p + 2 d - 1 >= 1``, ``d`` capped at ``p``): for
    unknowns the features depend on linearly, each unknown's posterior is a t of ``k = n - p + d -
    1`` degrees of freedom and squared scale ``W (n - 1 + T) / (n k)``, ``W`` the generalised
    least squares variance in the strikes' sample covariance (expected ``(n - 1 - p + d) / (n - 1)``
    of the known-noise one) and ``T`` the lack-of-fit's Hotelling form (expected ``(p - d) (n - 1)
    / (n - p + d - 2)``): so ``c = k (n - 2) / ((k - 1) (k - 2))``, ``(n - 1) / (n - 3)`` where
    ``d = p``. Diagonal mode: each feature's t of ``n - 1`` degrees of freedom, ``c = (n - 1) /
    (n - 3)``. Infinite where the t has no finite variance.
    """
    d = min(d, p)
    if n >= p + 2 and n - 2 * p + 2 * d - 1 >= 1:
        k = n - p + d - 1.0
        return (k * (n - 2.0) / ((k - 1.0) * (k - 2.0)) if k > 2 else math.inf), "full"
    return ((n - 1.0) / (n - 3.0) if n > 3 else math.inf), "diagonal"


def posterior_cov(jac: np.ndarray, strike_cov: np.ndarray, n: int, prior_info: np.ndarray,
                  small_sample: bool = True, bias: np.ndarray | None = None) -> np.ndarray:
    """The posterior covariance in ``z`` of a mean of ``n`` strikes: ``(n / c J^T S^-1 J + P)^-1``.

    ``jac`` (p features x d unknowns) is ``df/dz``, ``strike_cov`` (p x p) the per-strike
    covariance ``S``, ``prior_info`` (d) the prior's information in ``z``. Where the t of ``n``
    strikes has no finite variance the data's information is taken as 0 (the prior alone) when
    ``small_sample``. ``bias`` (p): the detected features' offset from the model's (a DAQ that
    under-samples a pulse): the part ``r`` no unknown can explain adds ``T_b = h n r^T S^-1 r`` to
    the lack-of-fit form ``T`` (``h = (n - 1) / (n - p + d - 2)``: a form in the sample covariance
    of the strikes), widening the posterior by ``(n - 1 + T + T_b) / (n - 1 + T)`` (full mode;
    diagonal: ``(nu + Q + Q_b) / (nu + Q)`` in each feature's t of ``nu = n - 1``).
    """
    p, d = jac.shape
    c, mode = small_sample_factor(n, p, d) if small_sample else (1.0, "full")
    s = np.diag(np.diag(strike_cov)) if mode == "diagonal" else strike_cov
    jitter = 1e-12 * max(float(np.trace(s)), 1e-300) * np.eye(p)
    sinv_j = np.linalg.solve(s + jitter, jac)
    if small_sample and bias is not None and math.isfinite(c) and p > d:
        b = np.asarray(bias, dtype=float)
        fj = jac.T @ sinv_j
        r = b - jac @ np.linalg.lstsq(fj, sinv_j.T @ b, rcond=None)[0]
        # (the fit's form is in the strikes' sample covariance: the residual's p - d dimensions
        # weigh a fixed offset (n - 1) / (n - p + d - 2) times more on average: Hotelling's T^2)
        hotelling = (n - 1.0) / (n - p + d - 2.0) if n - p + d - 2 > 0 else 1.0
        rb = n * float(r @ np.linalg.solve(s + jitter, r))
        if mode == "full":
            t0, tb = (p - d) * hotelling, hotelling * rb
            c *= (n - 1.0 + t0 + tb) / (n - 1.0 + t0)
        else:
            nu, q0 = n - 1.0, float(p - d)
            c *= (nu + q0 + hotelling * rb) / (nu + q0)
    info = np.diag(prior_info).astype(float)
    if math.isfinite(c):
        info = info + n / c * jac.T @ sinv_j
    return np.linalg.inv(info)


def expected_bias(jac: np.ndarray, strike_cov: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """The shift in ``z`` of a fit's best point that a feature ``bias`` causes (generalised least
    squares: ``(J^T S^-1 J)^-1 J^T S^-1 b``)."""
    sinv_j = np.linalg.solve(strike_cov + 1e-12 * max(float(np.trace(strike_cov)), 1e-300) * np.eye(len(bias)), jac)
    return np.linalg.lstsq(jac.T @ sinv_j, sinv_j.T @ np.asarray(bias, dtype=float), rcond=None)[0]


@dataclass
class _Point:
    """A candidate's run at one prior point: the features' Jacobian and speed sensitivity."""

    features: tuple[str, ...]
    jac: np.ndarray  # (p, d) in z
    speed: np.ndarray  # (p,) d f / d ln v
    values: np.ndarray  # (d,) SI
    dxdz: np.ndarray  # (d,)


def _stencil(spec: DesignSpec, run: Run, z: np.ndarray) -> list[Run | Exception]:
    """The runs of one prior point: each unknown at z -+ h, then the impact velocity -+ 1 %."""
    table = MaterialTable(spec.materials)
    h = spec.step
    out: list[Run | Exception] = []
    for j in range(len(spec.unknowns)):
        for sgn in (-1.0, 1.0):
            zz = z.copy()
            zz[j] = zz[j] + sgn * h
            out.append(_at(spec, run, zz, table))
    at = _at(spec, run, z, table)
    for sgn in (-1.0, 1.0):
        if isinstance(at, Exception):
            out.append(at)
            continue
        v = at.striker.impact_velocity()
        try:
            out.append(apply(at, {"striker.velocity": v * (1.0 + sgn * SPEED_STEP)}, table))
        except InputError as e:
            out.append(e)
    return out


def _at(spec: DesignSpec, run: Run, z: np.ndarray, table) -> Run | Exception:
    try:
        return apply(run, {u.path: float(u.to_value(z[j])) for j, u in enumerate(spec.unknowns)}, table)
    except (InputError, ValueError) as e:
        return e


def _point(spec: DesignSpec, z: np.ndarray, results) -> _Point:
    d = len(spec.unknowns)
    feats = [features_of(r.metrics, spec.coupling) if r.metrics is not None else None for r in results]
    wanted = spec.features or tuple(FIT_FEATURES)
    have = tuple(f for f in wanted if all(m is not None and m.get(f) is not None
                                          and math.isfinite(m[f]) for m in feats))
    jac = np.zeros((len(have), d))
    for j in range(d):
        lo, hi = feats[2 * j], feats[2 * j + 1]
        for i, f in enumerate(have):
            jac[i, j] = (hi[f] - lo[f]) / (2.0 * spec.step)
    vlo, vhi = feats[2 * d], feats[2 * d + 1]
    speed = np.array([(vhi[f] - vlo[f]) / (2.0 * SPEED_STEP) for f in have])
    values = np.array([float(u.to_value(z[j])) for j, u in enumerate(spec.unknowns)])
    dxdz = np.array([(v * (math.log(u.high) - math.log(u.low))) if u.log else (u.high - u.low)
                     for v, u in zip(values, spec.unknowns, strict=True)])
    return _Point(have, jac, speed, values, dxdz)


def detection_sd(spec: DesignSpec, run: Run, threads: int | None = None) -> tuple[dict[str, float], dict[str, float]]:
    """The per-strike detection sd of each feature and its bias: the design file's sd (bias 0), or
    the scatter of the features that :func:`granwave.analysis.features.analyze_traces` finds in
    synthetic strikes of ``run`` at the prior's centre (the noise model of ``[noise]``, no speed
    scatter; at least their stated standard errors: the sampling phase, the ADC's steps and the
    noise, as a lab's DAQ records them) and their mean's offset from the model's features there
    (a DAQ too slow for the pulses reads their peaks low). 0 for a feature absent from some
    strike there."""
    if spec.noise.detection is not None:
        return {f: spec.noise.detection.get(f, 0.0) for f in FIT_FEATURES}, {f: 0.0 for f in FIT_FEATURES}
    from granwave.analysis.features import analyze_traces  # (lazy: only without [noise] detection)
    from granwave.study.inverse.synthetic import synthetic_strikes  # (lazy: simulate and xarray, only here)

    centre = {u.path: float(u.to_value(0.5)) for u in spec.unknowns}
    nm = spec.noise
    ds = synthetic_strikes(run, nm.strikes_for_noise, values=centre, materials=spec.materials, noise=nm.noise,
                           bits=nm.bits, rate=nm.rate, speed_scatter=0.0, seed=nm.seed)
    res = analyze_traces(ds, sensor_kind=run.options.sensor_kind)
    model = run_batch([apply(run, centre, MaterialTable(spec.materials))], threads=threads)[0].metrics
    model = features_of(model, spec.coupling) if model is not None else {}
    sd, bias = {}, {}
    for f in FIT_FEATURES:
        x = np.array([s[f] for s in res["strikes"] if s.get(f) is not None])
        e = [s.get(f"{f}_err") for s in res["strikes"] if s.get(f"{f}_err") is not None]
        if x.size < max(2, len(res["strikes"])) or model.get(f) is None:
            sd[f], bias[f] = 0.0, 0.0  # (absent in some strike: not a feature of this set-up at the centre)
            continue
        # the strikes' own scatter, never below their stated errors
        sd[f] = float(math.sqrt(max(float(np.var(x, ddof=1)), float(np.mean(np.square(e))) if e else 0.0)))
        # (the mean of m strikes carries noise of variance sd^2 / m: only what stands above it is a bias)
        b = float(x.mean() - model[f])
        bias[f] = math.copysign(math.sqrt(max(b * b - sd[f] ** 2 / x.size, 0.0)), b)
    return sd, bias


def _unit_text(x: float, unit: str) -> str:
    return format_quantity(x, unit) if unit not in ("", "1") else f"{x:.4g}"


def evaluate(spec: DesignSpec, threads: int | None = None) -> dict:
    """The expected posterior sd of every unknown for every candidate, ranked (best first).

    Returns ``{"setups": [{"setup", "expected_sd", "fisher_sd", "expected_relative_sd",
    "features_used", "detection_sd", "score", "strikes_needed"}, ...], "best", "unknowns",
    "noise", "runs", "wall_time_s", "warnings"}`` (SI).
    """
    t0 = time.perf_counter()
    z, w = prior_points(spec.unknowns, spec.prior_points)
    z = np.clip(z, spec.step, 1.0 - spec.step)
    distinct: dict[int, Run] = {}
    for c in spec.candidates:
        distinct.setdefault(id(c.run), c.run)
    keys = list(distinct)
    runs: list[Run | Exception] = []
    for k in keys:
        for zi in z:
            runs.extend(_stencil(spec, distinct[k], zi))
    ok = [r for r in runs if not isinstance(r, Exception)]
    res_ok = iter(run_batch(ok, threads=threads))
    results = [_Failed(r) if isinstance(r, Exception) else next(res_ok) for r in runs]
    per = 2 * len(spec.unknowns) + 2
    points: dict[int, list[_Point]] = {}
    k0 = 0
    for k in keys:
        points[k] = []
        for zi in z:
            points[k].append(_point(spec, zi, results[k0:k0 + per]))
            k0 += per
    det = {k: detection_sd(spec, distinct[k]) for k in keys}
    prior_sd = np.array([u.prior_std_unit() for u in spec.unknowns])
    prior_info = 1.0 / prior_sd ** 2
    warnings: list[str] = []
    rows = []
    for c in spec.candidates:
        pts = points[id(c.run)]
        ds, bias = det[id(c.run)]
        sd, fsd, rel, shift = (np.zeros(len(spec.unknowns)) for _ in range(4))
        used = set(FIT_FEATURES)
        some: set[str] = set()
        pts = [_known(pt, ds, spec.noise.detection is not None) for pt in pts]
        for pt, wt in zip(pts, w, strict=True):
            used &= set(pt.features)
            some |= set(pt.features)
            cov = _strike_cov(pt, ds, spec.noise.speed_scatter)
            b = np.array([bias.get(f, 0.0) for f in pt.features])
            if pt.features:
                shift += wt * expected_bias(pt.jac, cov, b) * np.abs(pt.dxdz)
            for small, acc in ((True, sd), (False, fsd)):
                post = posterior_cov(pt.jac, cov, c.strikes, prior_info, small, b) if pt.features else np.diag(
                    1.0 / prior_info)
                s = np.sqrt(np.diag(post)) * np.abs(pt.dxdz)
                acc += wt * s
                if small:
                    rel += wt * s / np.abs(pt.values)
        p = len(used) or 1
        if not math.isfinite(small_sample_factor(c.strikes, p, len(spec.unknowns))[0]):
            warnings.append(f"{_label(c.setup)}: with {c.strikes} strikes of {p} features the fit's Student-t has "
                            "no finite variance; its expected sd is the prior's")
        row = {"setup": c.setup,
               "expected_sd": {u.path: float(x) for u, x in zip(spec.unknowns, sd, strict=True)},
               "fisher_sd": {u.path: float(x) for u, x in zip(spec.unknowns, fsd, strict=True)},
               "expected_relative_sd": {u.path: float(x) for u, x in zip(spec.unknowns, rel, strict=True)},
               "prior_sd": {u.path: float(s * _mean_dxdz(pts, j, w)) for j, (u, s)
                            in enumerate(zip(spec.unknowns, prior_sd, strict=True))},
               "features_used": [f for f in FIT_FEATURES if f in used],
               "features_at_some_points": [f for f in FIT_FEATURES if f in some - used],
               "detection_sd": {f: ds[f] for f in FIT_FEATURES if f in some},
               "detection_bias": {f: bias[f] for f in FIT_FEATURES if f in some},
               "expected_bias": {u.path: float(x) for u, x in zip(spec.unknowns, shift, strict=True)}}
        for j, u in enumerate(spec.unknowns):
            if abs(shift[j]) > sd[j]:
                warnings.append(f"{_label(c.setup)}: the DAQ's detected features differ from the model's (a pulse "
                                f"under-sampled?): a fit would be biased by {_unit_text(float(shift[j]), u.unit)} in "
                                f"{u.path}, more than its sd {_unit_text(float(sd[j]), u.unit)} (noise.rate)")
        if spec.resolve:
            row["strikes_needed"] = {path: _strikes_needed(spec, pts, w, ds, bias, prior_info, j, change)
                                     for j, u in enumerate(spec.unknowns) if (path := u.path) in spec.resolve
                                     for change in [spec.resolve[path]]}
        ratios = [row["expected_sd"][u.path] / row["prior_sd"][u.path] for u in spec.unknowns
                  if spec.rank_by in (None, u.path)]
        row["score"] = float(math.exp(np.mean(np.log(np.maximum(ratios, 1e-300)))))
        if not used:
            warnings.append(f"{_label(c.setup)}: no feature at every prior point")
        rows.append(row)
    rows.sort(key=lambda r: r["score"])
    for i, r in enumerate(rows):
        r["rank"] = i + 1
    nm = spec.noise
    return {"title": spec.title,
            "unknowns": {u.path: {"unit": u.unit, "low": u.low, "high": u.high, "prior": u.prior}
                         for u in spec.unknowns},
            "setups": rows, "best": rows[0]["setup"] if rows else None,
            "rank_by": spec.rank_by or "geometric mean of expected_sd / prior_sd over the unknowns",
            "resolve": dict(spec.resolve),
            "noise": {"speed_scatter": nm.speed_scatter,
                      "detection": "given" if nm.detection is not None else
                      f"synthetic strikes: noise {nm.noise:g} of the incident peak, {nm.rate:g} Hz, {nm.bits} bits"},
            "prior_points": int(len(z)), "runs": len(runs),
            "wall_time_s": time.perf_counter() - t0, "warnings": warnings}


class _Failed:
    def __init__(self, e):
        self.metrics = None
        self.error = e


def _known(pt: _Point, det: Mapping[str, float], given: bool) -> _Point:
    """``pt`` without the features whose detection error is unknown: estimated (not given) and
    absent from the synthetic strikes at the prior's centre (an SSW that appears elsewhere)."""
    if given:
        return pt
    keep = [i for i, f in enumerate(pt.features) if det.get(f, 0.0) > 0]
    return _Point(tuple(pt.features[i] for i in keep), pt.jac[keep], pt.speed[keep], pt.values, pt.dxdz)


def _mean_dxdz(pts, j: int, w) -> float:
    return float(sum(wt * abs(pt.dxdz[j]) for pt, wt in zip(pts, w, strict=True)))


def _strike_cov(pt: _Point, det: Mapping[str, float], speed_scatter: float) -> np.ndarray:
    g = pt.speed * speed_scatter
    d2 = np.array([det.get(f, 0.0) ** 2 for f in pt.features])
    return np.outer(g, g) + np.diag(d2)


def _strikes_needed(spec, pts, w, det, bias, prior_info, j: int, change: float) -> int | None:
    """The fewest strikes whose expected relative sd of unknown ``j`` resolves ``change`` at 95 %
    (two specimens ``change`` apart: ``change >= 1.96 sqrt(2) sd``); None beyond MAX_STRIKES."""
    target = change / RESOLVE_Z

    def rel(n: int) -> float:
        out = 0.0
        for pt, wt in zip(pts, w, strict=True):
            if not pt.features:
                return math.inf
            post = posterior_cov(pt.jac, _strike_cov(pt, det, spec.noise.speed_scatter), n, prior_info, True,
                                 np.array([bias.get(f, 0.0) for f in pt.features]))
            out += wt * math.sqrt(post[j, j]) * abs(pt.dxdz[j]) / abs(pt.values[j])
        return out

    for n in range(2, 257):  # (linear first: the fit's likelihood changes mode at p + 2 strikes)
        if rel(n) <= target:
            return n
    lo, hi = 256, 512
    while rel(hi) > target:
        lo, hi = hi, hi * 2
        if hi > MAX_STRIKES:
            return None
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if rel(mid) > target:
            lo = mid
        else:
            hi = mid
    return hi


def sd_at(spec: DesignSpec, values: Mapping[str, float], threads: int | None = None,
          prior: bool = True, small_sample: bool = True) -> list[dict]:
    """The expected sd of every candidate at one point of the prior (``values``: path -> SI), not
    averaged: what a fit of strikes made there should give (the validation's prediction).
    ``prior`` False: without the prior's information; ``small_sample`` False: known noise (the
    Gaussian Fisher sd, without the Student-t's widening)."""
    z = np.array([[float(u.to_unit(values[u.path])) for u in spec.unknowns]])
    out = []
    runs = [r for c in spec.candidates for r in _stencil(spec, c.run, z[0])]
    ok = [r for r in runs if not isinstance(r, Exception)]
    it = iter(run_batch(ok, threads=threads))
    results = [_Failed(r) if isinstance(r, Exception) else next(it) for r in runs]
    per = 2 * len(spec.unknowns) + 2
    prior_info = (1.0 / np.array([u.prior_std_unit() for u in spec.unknowns]) ** 2) if prior else \
        np.zeros(len(spec.unknowns))
    for i, c in enumerate(spec.candidates):
        det, bias = detection_sd(spec, c.run)
        pt = _known(_point(spec, z[0], results[i * per:(i + 1) * per]), det, spec.noise.detection is not None)
        post = posterior_cov(pt.jac, _strike_cov(pt, det, spec.noise.speed_scatter), c.strikes, prior_info,
                             small_sample, np.array([bias.get(f, 0.0) for f in pt.features]))
        sd = np.sqrt(np.diag(post)) * np.abs(pt.dxdz)
        out.append({"setup": c.setup, "expected_sd": {u.path: float(s) for u, s in zip(spec.unknowns, sd,
                                                                                        strict=True)},
                    "features_used": list(pt.features), "detection_sd": det, "detection_bias": bias})
    return out


def summary_lines(summary: dict) -> list[str]:
    """The ranking as text, each sd in its unit."""
    lines = []
    if summary.get("title"):
        lines.append(summary["title"])
    units = {p: row["unit"] for p, row in summary["unknowns"].items()}
    for r in summary["setups"]:
        setup = ", ".join(f"{k} = {v}" for k, v in r["setup"].items())
        lines.append(f"{r['rank']:3d}. {setup}")
        for p, s in r["expected_sd"].items():
            rel = r["expected_relative_sd"][p]
            extra = ""
            if "strikes_needed" in r and p in r["strikes_needed"]:
                n = r["strikes_needed"][p]
                extra = (f"; resolves {100 * summary['resolve'][p]:g} % with "
                         f"{n if n is not None else '> ' + str(MAX_STRIKES)} strikes")
            lines.append(f"       {p:28s} sd {_unit_text(s, units[p])} ({100 * rel:.2f} %), "
                         f"prior sd {_unit_text(r['prior_sd'][p], units[p])}{extra}")
        lines.append(f"       features: {', '.join(r['features_used']) or 'none'}")
    lines.append(f"best: {', '.join(f'{k} = {v}' for k, v in (summary['best'] or {}).items())}")
    lines.append(f"runs {summary['runs']}, wall time {summary['wall_time_s']:.1f} s")
    return lines


def plot_design(summary: dict, path: str | Path) -> Path:
    """A bar chart of the expected sd (relative to the value, %) per candidate, one panel per
    unknown, in the order of the ranking."""
    import matplotlib  # (lazy: matplotlib only for the figure)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # (lazy: matplotlib only for the figure)

    rows = summary["setups"]
    paths = list(summary["unknowns"])
    labels = [", ".join(f"{k}={v}" for k, v in r["setup"].items()) for r in rows]
    fig, axes = plt.subplots(1, len(paths), figsize=(4 + 3 * len(paths), 0.9 + 0.32 * len(rows)), squeeze=False,
                             sharey=True)
    y = np.arange(len(rows))
    for ax, p in zip(axes[0], paths, strict=True):
        ax.barh(y, [100 * r["expected_relative_sd"][p] for r in rows], color="C0", label="expected (fit's t)")
        ax.plot([100 * r["fisher_sd"][p] * r["expected_relative_sd"][p] / max(r["expected_sd"][p], 1e-300)
                 for r in rows], y, "k|", ms=10, label="known noise (Fisher)")
        if p in summary.get("resolve", {}):
            ax.axvline(100 * summary["resolve"][p] / RESOLVE_Z, color="C3", ls="--",
                       label=f"resolves {100 * summary['resolve'][p]:g} % at 95 %")
        ax.set_xlabel(f"expected posterior sd of {p} [% of the value]")
        ax.grid(axis="x", alpha=0.3)
    axes[0][0].set_yticks(y, labels, fontsize=8)
    axes[0][0].invert_yaxis()
    axes[0][-1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


__all__ = ["Candidate", "DesignSpec", "NoiseModel", "evaluate", "plot_design", "posterior_cov", "prior_points",
           "sd_at", "small_sample_factor", "summary_lines"]
