"""The posterior of a fit: a Gaussian likelihood in the wave features, sampled by emcee.

Likelihood. For each fitted feature ``f`` the observed value is the mean over the strikes and its
variance ``sigma_f^2 = sem_f^2 + (mean detection error_f / sqrt(n_f))^2 + discrepancy_f^2``: the
strike-to-strike scatter (which holds the drop's velocity scatter), the peak-detection uncertainty
of the mean, and an optional model discrepancy. ``log L = -1/2 sum_f ((model_f - observed_f) /
sigma_f)^2``. A model point that fails, or lacks a fitted feature (no SSW where the data have one),
has ``log L = -inf``.

Sampler. emcee's affine-invariant ensemble (stretch move) with ``vectorize=True``: all walkers of a
step are one :func:`granwave.solver.batch.run_batch` call, on all kernel threads. It needs no
tuning and no gradient (the forward model has none), and the batch kernel evaluates a whole step at
once. The walkers move in the unit interval of each unknown (linear, or in the logarithm for a
log-uniform prior), started from prior draws.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from granwave.inverse.spec import FIT_FEATURES, FitSpec
from granwave.metrics import dynamic_ratio
from granwave.solver.batch import run_batch

#: the credible level of the reported interval
LEVEL = 0.95
#: a chain shorter than this many autocorrelation times is flagged
MIN_TAU_MULTIPLE = 50
#: a posterior whose std exceeds this fraction of its prior's is flagged as nearly its prior
PRIOR_LIKE = 0.8
#: the best model further than this many sigma from an observed feature is flagged
FAR_SIGMA = 3.0


class FeatureLikelihood:
    """The log posterior of a fit in the sampling coordinates, vectorised over walkers.

    Keeps the number of forward runs (``evaluations``) and the best point evaluated (its value,
    log posterior and predicted features).
    """

    def __init__(self, spec: FitSpec, threads: int | None = None):
        self.spec = spec
        self.base = spec.base_run
        self.threads = threads if threads is not None else spec.sampler.threads
        self.features = spec.data.features
        self.observed = np.array([spec.data.mean[f] for f in self.features])
        self.sigma = np.array([spec.data.sigma[f] for f in self.features])
        self.evaluations = 0
        self.failures = 0
        self.best_logp = -np.inf
        self.best_z: np.ndarray | None = None
        self.best_features: dict[str, float | None] = {}

    def values(self, z: np.ndarray) -> np.ndarray:
        """Sampling coordinates (walkers, unknowns) -> values (SI)."""
        z = np.atleast_2d(z)
        return np.column_stack([u.to_value(z[:, j]) for j, u in enumerate(self.spec.unknowns)])

    def predict(self, values: np.ndarray) -> list[dict | None]:
        """The fitted features of the model at each row of ``values`` (None for a failed run)."""
        runs = self.spec.runs(values, self.base)
        results = run_batch(runs, threads=self.threads)
        self.evaluations += sum(1 for r in runs if not isinstance(r, Exception))
        return [None if r.metrics is None else self.features_of(r.metrics) for r in results]

    def features_of(self, metrics: dict) -> dict:
        """The fitted features of one run, the ratios of dynamic forces for AC-coupled data."""
        out = {f: metrics.get(f) for f in self.features}
        if self.spec.data.coupling == "ac":
            for f in self.features:
                if f.endswith("_ratio"):
                    out[f] = dynamic_ratio(metrics, f.split("_")[0])
        return out

    def log_likelihood(self, predicted: dict | None) -> float:
        """Gaussian log-likelihood of one model prediction (-inf if it failed or lacks a feature)."""
        if predicted is None or any(predicted.get(f) is None for f in self.features):
            return -np.inf
        m = np.array([predicted[f] for f in self.features], dtype=float)
        if not np.all(np.isfinite(m)):
            return -np.inf
        return float(-0.5 * np.sum(((m - self.observed) / self.sigma) ** 2))

    def __call__(self, z: np.ndarray) -> np.ndarray:
        z = np.atleast_2d(np.asarray(z, dtype=float))
        lp = np.zeros(z.shape[0])
        for j, u in enumerate(self.spec.unknowns):
            lp += u.log_prior(z[:, j])
        ok = np.flatnonzero(np.isfinite(lp))
        out = np.full(z.shape[0], -np.inf)
        if ok.size:
            preds = self.predict(self.values(z[ok]))
            for i, p in zip(ok, preds, strict=True):
                ll = self.log_likelihood(p)
                out[i] = lp[i] + ll
                if not np.isfinite(ll):
                    self.failures += 1
                if out[i] > self.best_logp:
                    self.best_logp, self.best_z, self.best_features = float(out[i]), z[i].copy(), dict(p)
        return out



@dataclass
class FitResult:
    """The outcome of :func:`fit`: the summary (what ``granwave fit --json`` prints) and the chain.

    ``samples``: values (SI) over (step, walker, unknown) after the burn-in; ``log_prob`` the log
    posterior over (step, walker); ``first_step`` the index of the first kept step.
    """

    spec: FitSpec
    summary: dict
    samples: np.ndarray
    log_prob: np.ndarray
    first_step: int
    acceptance: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def to_dataset(self):
        """The samples as an xarray Dataset: one variable per unknown over (step, walker), with its
        unit; the log posterior; the observed features per strike; the fit file and the summary as
        JSON in the attributes."""
        import xarray as xr

        from granwave.cli._common import jsonable

        steps = np.arange(self.first_step, self.first_step + self.samples.shape[0])
        data = self.spec.data
        ds = xr.Dataset(coords={"step": steps, "walker": np.arange(self.samples.shape[1]),
                                "feature": list(data.features), "strike": np.arange(len(data.strikes))})
        for j, u in enumerate(self.spec.unknowns):
            ds[u.path] = (("step", "walker"), self.samples[:, :, j],
                          {"units": u.unit or "1", "prior": u.prior, "range": [u.low, u.high]})
        ds["log_prob"] = (("step", "walker"), self.log_prob, {"units": "1", "long_name": "log posterior"})
        ds["observed_mean"] = ("feature", [data.mean[f] for f in data.features])
        ds["observed_sigma"] = ("feature", [data.sigma[f] for f in data.features])
        ds["strike_features"] = (("strike", "feature"),
                                 np.array([[np.nan if s.get(f) is None else s[f] for f in data.features]
                                           for s in data.strikes], dtype=float))
        ds.attrs.update(fit_file=json.dumps(jsonable(self.spec.raw)),
                        summary=json.dumps(jsonable(self.summary)),
                        data_source=data.source, burn=int(self.first_step),
                        sampler="emcee EnsembleSampler (stretch move, vectorised)")
        return ds

    def to_netcdf(self, path: str | Path) -> Path:
        """Write :meth:`to_dataset` to a netCDF file (h5netcdf)."""
        path = Path(path)
        self.to_dataset().to_netcdf(path, engine="h5netcdf")
        return path


def _autocorr(sampler, burn: int) -> np.ndarray:
    try:  # (tol=0: no exception and no log line; the chain length is judged below)
        return np.asarray(sampler.get_autocorr_time(discard=burn, quiet=True, tol=0), dtype=float)
    except Exception:  # pragma: no cover - a chain too short for any estimate
        return np.full(sampler.ndim, np.nan)


#: the scan that starts the walkers: points per stage (x walkers, at least SCAN_MIN), zoom stages
SCAN_PER_WALKER, SCAN_MIN, SCAN_STAGES, SCAN_ZOOM = 4, 32, 3, 0.25
#: the walkers start where the log posterior is within this of the scan's best
SCAN_DROP = 3.0


def _start(like: FeatureLikelihood, rng, walkers: int) -> np.ndarray:
    """Starting walkers from a scan of the prior box.

    A prior sample (one batch), then ``SCAN_STAGES`` boxes, each ``SCAN_ZOOM`` of the last,
    around the best point so far; then one batch of lines through the best point along each
    unknown (its whole range and the last box): along unknown j the walkers start uniformly over
    the points of those lines within ``SCAN_DROP`` of the best log posterior (at least an eighth
    of the last box). A sharp posterior then loses no walkers far behind, and an unknown the data
    hardly constrain starts over its whole range. Without any finite point the walkers start from
    prior draws.
    """
    spec = like.spec
    ndim = len(spec.unknowns)
    n = max(SCAN_PER_WALKER * walkers, SCAN_MIN)
    z = np.column_stack([u.sample_prior(rng, n) for u in spec.unknowns])
    lp = like(z)
    if not np.isfinite(lp).any():
        return np.column_stack([u.sample_prior(rng, walkers) for u in spec.unknowns])
    width = 1.0
    for _ in range(SCAN_STAGES):
        width *= SCAN_ZOOM
        lo = np.clip(like.best_z - width / 2, 0.0, 1.0 - width)
        like(lo + width * rng.uniform(0.0, 1.0, (n, ndim)))
    best, best_lp = like.best_z.copy(), like.best_logp
    m = n // 2
    whole, local = np.linspace(0.0, 1.0, m), np.linspace(-1.0, 1.0, m)
    lines = []
    for j in range(ndim):
        pts = np.repeat(best[None, :], 2 * m, axis=0)
        pts[:, j] = np.concatenate([whole, np.clip(best[j] + width * local, 0.0, 1.0)])
        lines.append(pts)
    pts = np.concatenate(lines)
    lp = like(pts)
    z0 = np.empty((walkers, ndim))
    for j in range(ndim):
        rows = slice(2 * m * j, 2 * m * (j + 1))
        good = pts[rows][lp[rows] >= best_lp - SCAN_DROP, j]
        a = min(good.min(initial=best[j]), best[j] - width / 16)
        b = max(good.max(initial=best[j]), best[j] + width / 16)
        z0[:, j] = rng.uniform(max(a, 0.0), min(b, 1.0), walkers)
    return z0


def fit(spec: FitSpec, *, progress: bool = False, threads: int | None = None) -> FitResult:
    """Sample the posterior of ``spec``'s unknowns given its observed features.

    Parameters
    ----------
    spec : FitSpec
        The parsed fit file.
    progress : bool
        Show emcee's progress bar (tqdm, on stderr) over the steps.
    threads : int, optional
        Kernel threads of each batch (default: the file's ``[sampler] threads``, else all cores).

    Returns
    -------
    FitResult
        ``.summary`` holds per unknown the posterior median, the 2.5 / 97.5 % quantiles
        (``low``, ``high``), the best sample (``map``) and the unit; the observed and predicted
        (at the MAP) features; the number of forward runs; the wall time; the integrated
        autocorrelation time and effective sample size per unknown; and the warnings.
    """
    import emcee

    s = spec.sampler
    ndim = len(spec.unknowns)
    like = FeatureLikelihood(spec, threads)
    rng = np.random.default_rng(s.seed)
    z0 = _start(like, rng, s.walkers) if s.start == "scan" else \
        np.column_stack([u.sample_prior(rng, s.walkers) for u in spec.unknowns])
    sampler = emcee.EnsembleSampler(s.walkers, ndim, like, vectorize=True)
    if s.seed is not None:
        sampler.random_state = np.random.RandomState(s.seed).get_state()
    t0 = time.perf_counter()
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):  # (-inf - -inf in a proposal)
        sampler.run_mcmc(z0, s.steps, progress=progress)
    wall = time.perf_counter() - t0
    chain_z = sampler.get_chain(discard=s.burn)  # (step, walker, dim)
    logp = sampler.get_log_prob(discard=s.burn)
    flat = chain_z.reshape(-1, ndim)
    finite = np.isfinite(logp.reshape(-1))
    values = np.stack([u.to_value(chain_z[:, :, j]) for j, u in enumerate(spec.unknowns)], axis=-1)
    tau = _autocorr(sampler, s.burn)
    kept = s.steps - s.burn
    warnings: list[str] = list(spec.data.notes)
    unknowns: dict[str, dict] = {}
    q = (1.0 - LEVEL) / 2.0
    best = like.values(like.best_z)[0] if like.best_z is not None else None
    for j, u in enumerate(spec.unknowns):
        x = values[:, :, j].reshape(-1)[finite]
        if x.size == 0:
            unknowns[u.path] = {"median": None, "low": None, "high": None, "map": None, "unit": u.unit}
            continue
        lo, med, hi = np.quantile(x, [q, 0.5, 1.0 - q])
        unknowns[u.path] = {"median": float(med), "low": float(lo), "high": float(hi),
                            "map": None if best is None else float(best[j]), "unit": u.unit}
        post_std = float(np.std(flat[finite, j]))
        prior_std = u.prior_std_unit()
        if post_std > PRIOR_LIKE * prior_std:
            warnings.append(f"{u.path}: the posterior is nearly its prior (std {post_std / prior_std:.2f} of the "
                            "prior's): the data hardly constrain it")
    if not finite.any():
        warnings.append("no model point in the prior box reproduced the fitted features (every run failed or "
                        "lacked a feature)")
    autocorr = {u.path: (None if not math.isfinite(tau[j]) else float(tau[j])) for j, u in enumerate(spec.unknowns)}
    ess = {u.path: (None if not math.isfinite(tau[j]) or tau[j] <= 0 else float(kept * s.walkers / tau[j]))
           for j, u in enumerate(spec.unknowns)}
    tau_max = float(np.nanmax(tau)) if np.any(np.isfinite(tau)) else math.nan
    if not math.isfinite(tau_max) or kept < MIN_TAU_MULTIPLE * tau_max:
        shown = f"{tau_max:.1f}" if math.isfinite(tau_max) else "unknown"
        warnings.append(f"the chain ({kept} steps after burn-in) is shorter than {MIN_TAU_MULTIPLE} "
                        f"autocorrelation times (tau = {shown} steps): the intervals are rough; give more "
                        "[sampler] steps")
    predicted = {f: like.best_features.get(f) for f in spec.data.features}
    for f in spec.data.features:
        p = predicted.get(f)
        if p is None:
            continue
        k = abs(p - spec.data.mean[f]) / spec.data.sigma[f]
        if k > FAR_SIGMA:
            warnings.append(f"the best model is {k:.1f} sigma from the observed {f} (observed "
                            f"{spec.data.mean[f]:.6g}, best {p:.6g} {FIT_FEATURES[f]}): the model cannot "
                            "reproduce it inside the prior box, or the set-up is biased")
    acc = np.asarray(sampler.acceptance_fraction, dtype=float)
    summary = {
        "unknowns": unknowns,
        "level": LEVEL,
        "features": {"observed": dict(spec.data.mean), "sigma": dict(spec.data.sigma), "predicted": predicted},
        "evaluations": int(like.evaluations),
        "wall_time_s": float(wall),
        "autocorr_time": autocorr,
        "effective_samples": ess,
        "acceptance_fraction": float(acc.mean()),
        "sampler": {"name": "emcee.EnsembleSampler", "walkers": s.walkers, "steps": s.steps, "burn": s.burn,
                    "seed": s.seed, "start": s.start},
        "n_strikes": len(spec.data.strikes),
        "warnings": warnings,
    }
    return FitResult(spec, summary, values, logp, s.burn, acc)


__all__ = ["FAR_SIGMA", "FeatureLikelihood", "FitResult", "LEVEL", "MIN_TAU_MULTIPLE", "PRIOR_LIKE", "fit"]
