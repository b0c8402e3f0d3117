"""The posterior of a fit: a Student-t likelihood in the wave features, sampled by emcee.

Likelihood. Each data set (the specimen and every reference) contributes one term. Its observed
value of a feature is the mean over the strikes; the strikes' scatter estimates the uncertainty
of that mean. With the scatter estimated from few strikes, a Gaussian with the sample's standard
error is overconfident, and so is the Student-t of the Jeffreys prior when the unknowns are fewer
than the features (its 95 % intervals of one unknown from 8 strikes of 4 features cover 84 %). For
``n`` strikes of ``p`` features, all present in every strike, and ``d`` unknowns that move the data
set's features (at most ``p``), the likelihood is the multivariate t of ``nu = n - 2 p + 2 d - 1``
degrees of freedom and scale matrix ``C / n x (n - 1) / nu`` (``C`` the per-strike sample
covariance: the speed scatter of a drop moves every TOF together): for a model linear in its
unknowns, the posterior of each unknown is then the t of ``n - p + d - 1`` degrees of freedom that
the exact sampling distribution of its generalised-least-squares estimate with an estimated
covariance gives (Grizzle & Allen 1969; Kollo & von Rosen 2005, ch. 4), so its intervals hold their
nominal coverage (:func:`calibrated_dof`; tests/test_inverse_references.py checks 95 % by Monte
Carlo). Where ``nu < 1`` or ``n < p + 2`` (too few strikes for the correlations),
``covariance = "diagonal"``, missing features or published means: one t per feature with
``n_f - 1`` degrees of freedom and scale ``sem_f``. Under the per-strike variance a floor: the
detection error of a strike and the speed scatter (0.45 %, times the model's d feature / d ln v at
the start), so that strikes that happen to agree too well do not make the posterior
overconfident. An optional discrepancy (``[data] discrepancy``) adds in quadrature. A model point
that fails, or lacks a fitted feature (no SSW where the data have one), has ``log L = -inf``.
Discrepancy unknowns shift (``offset``) or scale (``scale``) the model's feature in every data set
before the comparison.

Sampler. emcee's ensemble sampler with ``vectorize=True``: the walkers it moves at once (half the
ensemble: it updates the two halves in turn), for every data set, are one
:func:`granwave.solver.batch.run_batch` call, on all kernel threads (or split over a
Dask cluster's workers). An ensemble sampler needs no gradient (the forward model has none) and
no tuning, and its steps are batches, which the compiled kernels run at their best. The moves are
differential evolution with its snooker update (``moves = "de"``, the default): on the wall fit
of the shipped example its autocorrelation time is 10 steps against the stretch move's 22, at the
same cost per step (``moves = "stretch"`` keeps emcee's default). The walkers move in the unit
interval of each unknown (linear, or in the logarithm for a log-uniform prior), started around
the best point of a zooming scan.
"""

from __future__ import annotations

import json
import math
import re
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from granwave.config.paths import apply
from granwave.core.errors import GranwaveWarning
from granwave.core.lazy import lazy_module
from granwave.core.serialize import jsonable
from granwave.core.units import format_quantity
from granwave.core.workers import dask_client
from granwave.metrics import dynamic_ratio
from granwave.model.media import Wall
from granwave.solver.batch import run_batch  # (the compiled batch; other sensor kinds simulated)
from granwave.solver.simulate import run_warnings
from granwave.study.inverse.predictive import PREDICTIVE_DRAWS, PredictiveDraws, draw_predictive
from granwave.study.inverse.spec import FIT_FEATURES, DataSet, FitSpec, ObservedFeatures
from granwave.vocabulary import aliases

xr = lazy_module("xarray")  # (lazy: xarray with pandas costs ~0.4 s at import; a fit may build no Dataset)

#: the credible level of the reported interval
LEVEL = 0.95
#: a chain shorter than this many autocorrelation times is flagged
MIN_TAU_MULTIPLE = 50
#: a posterior whose std exceeds this fraction of its prior's is flagged as nearly its prior
PRIOR_LIKE = 0.8
#: the best model further than this many sigma from an observed feature is flagged
FAR_SIGMA = 3.0
#: relative step in the impact velocity for the model's sensitivity to it
SENSITIVITY_STEP = 0.01


#: the 5 % quantile of chi-square over its degrees of freedom, 1 to 10 (scipy.stats.chi2.ppf)
_CHI2_05 = (0.003932, 0.051293, 0.117282, 0.177681, 0.229095, 0.272564, 0.309621, 0.34158, 0.369457,
            0.39403)


def floor_fraction(k):
    """The 5 % quantile of chi-square with ``k`` degrees of freedom over ``k``: the fraction of the
    true variance below which a sample variance of ``k`` degrees of freedom falls 5 % of the time
    (tabulated to k = 10; Wilson-Hilferty above, within 0.2 %)."""
    k = np.maximum(np.rint(np.asarray(k, dtype=float)), 1.0)
    z = -1.6448536269514722  # (the standard normal's 5 % quantile)
    wh = np.maximum(1.0 - 2.0 / (9.0 * k) + z * np.sqrt(2.0 / (9.0 * k)), 0.0) ** 3
    table = np.asarray(_CHI2_05)[np.clip(k.astype(int), 1, 10) - 1]
    return np.where(k <= 10, table, wh)


def calibrated_dof(n: int, p: int, d: float) -> float:
    """The degrees of freedom ``nu = n - 2 p + 2 d - 1`` of the full likelihood of a mean of ``n``
    strikes of ``p`` features moved by ``d`` unknowns (``d`` capped at ``p``; module docstring).

    Its scale matrix is ``C / n x (n - 1) / nu``; ``nu = n - 1`` with as many unknowns as features,
    ``n - 2 p + 1`` with one. Below 1 the full likelihood is not used (too few strikes)."""
    return n - 2 * p + 2 * min(d, p) - 1


class DataSetLikelihood:
    """The likelihood of one data set's features (a Student-t, see the module docstring).

    ``sensitivity``: d(feature)/d(ln v) of the model, for the floor of the per-strike scatter that
    the speed scatter sets. ``extra_variance``: a variance per feature added to that of the mean,
    as the discrepancy is (an emulator's error: :mod:`granwave.study.inverse.emulator`).
    ``unknowns``: how many unknowns move this data set's features (:meth:`FitSpec.unknowns_moving`;
    None: as many as its features). ``sigma``: the standard deviation the likelihood gives each
    feature's mean; ``dof``: its degrees of freedom; ``mode``: "full" (correlated features) or
    "diagonal".
    """

    def __init__(self, dataset: DataSet, sensitivity: dict[str, float] | None = None,
                 extra_variance: dict[str, float] | None = None, unknowns: int | None = None):
        data = dataset.data
        self.name = dataset.name
        self.data = data
        self.features = data.features
        self.observed = np.array([data.mean[f] for f in self.features])
        sens = sensitivity or {}
        det = np.array([data.detection[f] * math.sqrt(data.n[f]) for f in self.features])
        speed = np.array([sens.get(f, 0.0) * data.speed_scatter for f in self.features])
        n = np.array([data.n[f] for f in self.features], dtype=float)
        # the per-strike variance the detection and the drop alone give, at its 5 % quantile for a
        # sample of n strikes (a scatter that small is suspicious; one just below the true is not)
        floor = (det ** 2 + speed ** 2) * floor_fraction(n - 1.0)
        extra = extra_variance or {}
        disc2 = np.array([data.discrepancy[f] ** 2 + extra.get(f, 0.0) for f in self.features])
        p = len(self.features)
        self.unknowns = float(p) if unknowns is None else float(unknowns)
        self.mode = "diagonal"
        nu = calibrated_dof(int(n[0]), p, self.unknowns) if p else 0
        if data.covariance is not None and nu >= 1:
            s = np.array(data.covariance, dtype=float)
            var = np.diag(s).copy()
            zero = var <= 0
            var_floored = np.maximum(var, floor)
            scale = np.sqrt(np.divide(var_floored, var, out=np.ones_like(var), where=~zero))
            s = s * scale[:, None] * scale[None, :]
            s[zero, :] = 0.0
            s[:, zero] = 0.0
            s[np.diag_indices(p)] = var_floored
            m = n[0]
            cov = s / m * (m - 1.0) / nu + np.diag(disc2)
            try:
                self._chol = np.linalg.cholesky(cov)
                self.mode = "full"
                self.dof = np.full(p, float(nu))
                self.sigma = np.sqrt(np.diag(cov))
            except np.linalg.LinAlgError:
                pass
        if self.mode == "diagonal":
            sem2 = np.array([data.sem[f] ** 2 for f in self.features])
            self.dof = n - 1.0
            self.sigma = np.sqrt(np.maximum(sem2, floor / n) + disc2)

    def __call__(self, model: np.ndarray) -> float:
        """log L of the model's features (in the order of ``features``), up to a constant."""
        r = np.asarray(model, dtype=float) - self.observed
        if self.mode == "full":
            y = np.linalg.solve(self._chol, r)  # (lower-triangular: small p)
            nu, p = self.dof[0], len(r)
            return float(-0.5 * (nu + p) * np.log1p(float(y @ y) / nu))
        t2 = (r / self.sigma) ** 2
        return float(np.sum(-0.5 * (self.dof + 1.0) * np.log1p(t2 / self.dof)))

    def batch(self, models: np.ndarray) -> np.ndarray:
        """log L of many models' features (rows; columns in the order of ``features``), as
        :meth:`__call__` row by row."""
        r = np.atleast_2d(np.asarray(models, dtype=float)) - self.observed
        if self.mode == "full":
            if not hasattr(self, "_chol_inv"):
                self._chol_inv = np.linalg.inv(self._chol)
            y = np.einsum("ij,nj->in", self._chol_inv, r)  # (not BLAS: no thread start-up for a p x p)
            nu, p = self.dof[0], r.shape[1]
            return -0.5 * (nu + p) * np.log1p(np.sum(y * y, axis=0) / nu)
        t2 = (r / self.sigma) ** 2
        return np.sum(-0.5 * (self.dof + 1.0) * np.log1p(t2 / self.dof), axis=1)


def batch_metrics(runs: list, threads: int | None = None) -> list[dict | None]:
    """The metrics of each run (None where it failed): one batch of the compiled kernels (this is
    what a Dask worker runs for a fit)."""
    return [r.metrics for r in run_batch(runs, threads=threads)]


def speed_sensitivity(spec: FitSpec, index: int, threads: int | None = None,
                      step: float = SENSITIVITY_STEP) -> dict[str, float]:
    """d(feature)/d(ln v) of data set ``index``'s model at its start (central difference in the
    impact velocity, ``step`` relative); features the model lacks there get 0."""
    ds = spec.datasets[index]
    run = spec.dataset_run(index)
    v = run.striker.impact_velocity()
    runs = [apply(run, {"striker.velocity": v * (1.0 + k * step)}) for k in (-1.0, 1.0)]
    res = run_batch(runs, threads=threads)
    if any(r.metrics is None for r in res):
        return {}
    lo, hi = (features_of(r.metrics, ds.data) for r in res)
    return {f: (0.0 if lo[f] is None or hi[f] is None else (hi[f] - lo[f]) / (2.0 * step))
            for f in ds.data.features}


def features_of(metrics: dict, data: ObservedFeatures) -> dict:
    """The fitted features of one run, the ratios of dynamic forces for AC-coupled data."""
    out = {f: metrics.get(f) for f in data.features}
    if data.coupling == "ac":
        for f in data.features:
            if f.endswith("_ratio"):
                out[f] = dynamic_ratio(metrics, f.split("_")[0])
    return out


_NUMBER = re.compile(r"[-+]?\d+(?:\.\d*)?(?:e[-+]?\d+)?")


def _count_warning(table: dict[str, list], message: str) -> None:
    key = _NUMBER.sub("#", message)
    if key in table:
        table[key][1] += 1
    else:
        table[key] = [message, 1]


def forward_warnings(spec: FitSpec, best: np.ndarray | None, like: FeatureLikelihood | None = None) -> list[str]:
    """The warnings of the fit's forward runs, each once: those of the model at the best point
    ``best`` (values; each data set's run with the checks of :func:`granwave.simulate`, by
    :func:`granwave.solver.simulate.run_warnings`: they include the plasticity onset,
    :mod:`granwave.model.yielding`) and those the likelihood's batches gave
    (``like.run_warnings``, with how many runs gave them)."""
    out: list[str] = []
    seen: set[str] = set()
    if best is not None:
        for i, ds in enumerate(spec.datasets):
            runs = spec.runs(np.atleast_2d(best), spec.dataset_run(i), i)
            if not runs or isinstance(runs[0], BaseException):
                continue
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                try:  # (simulate's warnings, without building its result)
                    said = run_warnings(runs[0], record="sensors")
                except Exception:  # (a failed run is the likelihood's business: -inf there)
                    continue
            where = f" ({ds.name})" if len(spec.datasets) > 1 else ""
            for message in [w.message for w in caught] + said:
                if not isinstance(message, GranwaveWarning):
                    continue
                key = _NUMBER.sub("#", str(message))
                if key not in seen:
                    seen.add(key)
                    out.append(f"the model at the best fit{where} warns: {message}")
    if like is not None:
        for key, (message, n) in like.run_warnings.items():
            if key not in seen:
                seen.add(key)
                out.append(f"{n} of the fit's {like.evaluations} forward runs warned: {message}")
    return out


def shorter_run(steps: int, burn: int, tau: float) -> int | None:
    """The steps (rounded up to 100) that hold :data:`MIN_TAU_MULTIPLE` autocorrelation times
    ``tau`` after the same fraction of burn-in, where that saves at least a quarter of ``steps``;
    else None."""
    if not (math.isfinite(tau) and tau > 0) or steps <= 0:
        return None
    kept_fraction = (steps - burn) / steps
    need = int(math.ceil(MIN_TAU_MULTIPLE * tau / kept_fraction / 100.0)) * 100
    return need if need <= 0.75 * steps else None


class FeatureLikelihood:
    """The log posterior of a fit in the sampling coordinates, vectorised over walkers.

    Every walker is one run per data set (the specimen and each reference), all in one batch (a
    call holds the walkers emcee moves at once: half the ensemble).
    Keeps the number of forward runs (``evaluations``), the best point evaluated (its value, log
    posterior and predicted features per data set) and the range of each feature over every
    point evaluated, discrepancy terms applied (``feature_range``: what the model produces in the
    prior box).
    """

    def __init__(self, spec: FitSpec, threads: int | None = None, client=None):
        self.spec = spec
        self.threads = threads if threads is not None else spec.sampler.threads
        #: a ``distributed.Client`` that runs the batches on its workers (None: this process)
        self.client = client
        self.datasets = spec.datasets
        self.base_runs = [spec.dataset_run(i) for i in range(len(self.datasets))]
        self.sets = [DataSetLikelihood(ds, speed_sensitivity(spec, i, self.threads)
                                       if ds.data.speed_scatter > 0 else None, unknowns=spec.unknowns_moving(i))
                     for i, ds in enumerate(self.datasets)]
        self.discrepancy = [(j, u) for j, u in enumerate(spec.unknowns) if u.role == "discrepancy"]
        self.evaluations = 0
        self.failures = 0
        self.best_logp = -np.inf
        self.best_z: np.ndarray | None = None
        self.best_sets: list[dict] = [{} for _ in self.datasets]
        self.feature_range: list[dict[str, list[float]]] = [{} for _ in self.datasets]
        #: the warnings of the forward runs (this process's batches): a shape of the message (its
        #: numbers blanked) -> [the first message, how many runs gave it]
        self.run_warnings: dict[str, list] = {}

    @property
    def best_features(self) -> dict[str, float | None]:
        """The specimen's features at the best point evaluated."""
        return self.best_sets[0]

    def values(self, z: np.ndarray) -> np.ndarray:
        """Sampling coordinates (walkers, unknowns) -> values (SI)."""
        z = np.atleast_2d(z)
        return np.column_stack([u.to_value(z[:, j]) for j, u in enumerate(self.spec.unknowns)])

    def predict(self, values: np.ndarray) -> list[list[dict | None]]:
        """The fitted features of each data set's model at each row of ``values`` (None for a
        failed run), before the discrepancy terms: [data set][row]."""
        runs = [self.spec.runs(values, self.base_runs[i], i) for i in range(len(self.datasets))]
        flat = [r for rs in runs for r in rs]
        metrics = self._metrics(flat)
        self.evaluations += sum(1 for r in flat if not isinstance(r, Exception))
        out, k = [], 0
        for i in range(len(self.datasets)):
            rows = metrics[k:k + len(values)]
            k += len(values)
            out.append([None if m is None else self.features_of(m, i) for m in rows])
        return out

    def _metrics(self, runs: list) -> list[dict | None]:
        if self.client is None:
            res = run_batch(runs, threads=self.threads)
            for r in res:
                for w in r.warnings:
                    _count_warning(self.run_warnings, w)
            return [r.metrics for r in res]
        n = len(self.client.scheduler_info().get("workers", {})) or 1
        chunks = [c for c in (runs[i::n] for i in range(n)) if c]
        parts = self.client.gather(self.client.map(batch_metrics, chunks, pure=False))
        out: list[dict | None] = [None] * len(runs)
        for i, part in enumerate(parts):
            out[i::n] = part
        return out

    def features_of(self, metrics: dict, dataset: int = 0) -> dict:
        """The fitted features of one run of data set ``dataset``."""
        return features_of(metrics, self.datasets[dataset].data)

    def with_discrepancy(self, predicted: dict, row) -> dict:
        """``predicted`` with the discrepancy terms of the values ``row`` applied."""
        out = dict(predicted)
        for j, u in self.discrepancy:
            if out.get(u.feature) is not None:
                out[u.feature] = out[u.feature] + row[j] if u.kind == "offset" else out[u.feature] * row[j]
        return out

    def log_likelihood(self, predicted: dict | None, dataset: int = 0) -> float:
        """log-likelihood of one model prediction for data set ``dataset`` (-inf if it failed or
        lacks a feature)."""
        feats = self.datasets[dataset].data.features
        if predicted is None or any(predicted.get(f) is None for f in feats):
            return -np.inf
        m = np.array([predicted[f] for f in feats], dtype=float)
        if not np.all(np.isfinite(m)):
            return -np.inf
        return self.sets[dataset](m)

    def _track(self, i: int, predicted: dict | None) -> None:
        if predicted is None:
            return
        rng = self.feature_range[i]
        for f, v in predicted.items():
            if v is not None and math.isfinite(v):
                lo_hi = rng.setdefault(f, [v, v])
                lo_hi[0], lo_hi[1] = min(lo_hi[0], v), max(lo_hi[1], v)

    def __call__(self, z: np.ndarray) -> np.ndarray:
        z = np.atleast_2d(np.asarray(z, dtype=float))
        lp = np.zeros(z.shape[0])
        for j, u in enumerate(self.spec.unknowns):
            lp += u.log_prior(z[:, j])
        ok = np.flatnonzero(np.isfinite(lp))
        out = np.full(z.shape[0], -np.inf)
        if ok.size:
            values = self.values(z[ok])
            preds = self.predict(values)
            for k, i in enumerate(ok):
                total, sets = lp[i], []
                for d in range(len(self.datasets)):
                    p = preds[d][k]
                    p = None if p is None else self.with_discrepancy(p, values[k])
                    self._track(d, p)
                    sets.append(p)
                    total += self.log_likelihood(p, d)
                out[i] = total
                if not np.isfinite(total):
                    self.failures += 1
                if out[i] > self.best_logp:
                    self.best_logp, self.best_z = float(out[i]), z[i].copy()
                    self.best_sets = [dict(p) if p is not None else {} for p in sets]
        return out


class _DatasetOnRead:
    """The field ``predictive`` of :class:`FitResult`: given a
    :class:`~granwave.study.inverse.predictive.PredictiveDraws`, it is turned into its Dataset on
    the first read (the fast fit's summary needs none, and xarray's import is ~0.4 s of it)."""

    def __set_name__(self, owner, name: str) -> None:
        self.slot = "_" + name

    def __get__(self, obj, owner=None):
        if obj is None:
            return None  # (the dataclass field's default)
        value = obj.__dict__.get(self.slot)
        if isinstance(value, PredictiveDraws):
            value = obj.__dict__[self.slot] = value.to_dataset()
        return value

    def __set__(self, obj, value) -> None:
        obj.__dict__[self.slot] = value


@dataclass
class FitResult:
    """The outcome of :func:`fit`: the summary (what ``granwave fit --json`` prints) and the chain.

    ``samples``: values (SI) over (step, walker, unknown) after the burn-in; ``log_prob`` the log
    posterior over (step, walker); ``first_step`` the index of the first kept step;
    ``predictive`` the model's features at posterior draws
    (:func:`granwave.study.inverse.predictive.draw_predictive`; None: not drawn; given as
    :class:`~granwave.study.inverse.predictive.PredictiveDraws`, the Dataset is built when read).
    """

    spec: FitSpec
    summary: dict
    samples: np.ndarray
    log_prob: np.ndarray
    first_step: int
    acceptance: np.ndarray = field(default_factory=lambda: np.zeros(0))
    predictive: xr.Dataset | None = _DatasetOnRead()  # type: ignore[assignment]

    def to_dataset(self):
        """The samples as an xarray Dataset: one variable per unknown over (step, walker), with its
        unit; the log posterior; the observed features per strike; the posterior predictive
        (``predictive_<feature>`` over (data_set, draw), with its unit); the fit file and the
        summary as JSON in the attributes."""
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
                                           for s in data.strikes], dtype=float).reshape(-1, len(data.features)))
        ds.attrs.update(fit_file=json.dumps(jsonable(self.spec.raw)),
                        summary=json.dumps(jsonable(self.summary)),
                        data_source=data.source, burn=int(self.first_step),
                        sampler=self._sampler_name())
        if self.predictive is not None:
            ds = ds.merge(self.predictive, combine_attrs="no_conflicts")
        return ds

    def _sampler_name(self) -> str:
        """What sampled the posterior: emcee with the moves that ran, or the emulator's grid."""
        sampler = self.summary.get("sampler", {})
        if sampler.get("name", "emcee.EnsembleSampler") != "emcee.EnsembleSampler":
            return str(sampler["name"])
        return f"emcee EnsembleSampler ({MOVES[self.spec.sampler.moves]}, vectorised)"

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


#: the moves of each ``sampler.moves`` as the fit's netCDF names them (``sampler`` attribute)
MOVES = {"de": "differential evolution: DEMove 80 %, DESnookerMove 20 %",
         "stretch": "affine-invariant stretch move"}


def _moves(name: str):
    """emcee's moves (:data:`MOVES`): "de", differential evolution (80 %) with its snooker update
    (20 %), or "stretch", the affine-invariant stretch move (emcee's default)."""
    import emcee  # (lazy: emcee (with scipy.stats) costs ~2 s at import; a fit file is read and checked without it)

    if name == "stretch":
        return None
    return [(emcee.moves.DEMove(), 0.8), (emcee.moves.DESnookerMove(), 0.2)]


def _show(x: float, unit: str) -> str:
    return format_quantity(x, unit) if unit not in ("", "1") else f"{x:.4g}"


def data_set_summary(ds, dl, predicted: dict) -> dict:
    """One data set's entry of a fit's summary: its name, source, strikes, likelihood mode and
    degrees of freedom, observed features, their sigma and ``predicted`` (the model's at the best
    point); ``ds`` a fit file's data set, ``dl`` its :class:`DataSetLikelihood`."""
    sigma = {f: float(x) for f, x in zip(ds.data.features, dl.sigma, strict=True)}
    return {"name": ds.name, "source": ds.data.source, "n_strikes": max(ds.data.n.values()),
            "likelihood": {"covariance": dl.mode, "dof": [float(x) for x in dl.dof]},
            "observed": dict(ds.data.mean), "sigma": sigma, "predicted": predicted}


def _reach_warnings(ds: DataSet, sigma: dict, predicted: dict, reach: dict, named: bool) -> list[str]:
    """Warnings for the observed features the model does not reach: outside the range the model
    produced over every point evaluated (the prior box), or the best model far from them."""
    out = []
    where = f" of {ds.name}" if named else ""
    for f in ds.data.features:
        obs, unit = ds.data.mean[f], FIT_FEATURES[f]
        lo_hi = reach.get(f)
        if lo_hi is not None and not lo_hi[0] <= obs <= lo_hi[1]:
            gap = lo_hi[0] - obs if obs < lo_hi[0] else obs - lo_hi[1]
            out.append(f"the observed {f}{where} ({_show(obs, unit)}) lies outside what the model produces in the "
                       f"prior box ({_show(lo_hi[0], unit)} to {_show(lo_hi[1], unit)}), by {_show(gap, unit)} = "
                       f"{gap / sigma[f]:.1f} sigma: widen the box, add a set-up unknown, or the model is biased")
            continue
        p = predicted.get(f)
        if p is None:
            continue
        k = abs(p - obs) / sigma[f]
        if k > FAR_SIGMA:
            out.append(f"the best model is {k:.1f} sigma from the observed {f}{where} (observed {_show(obs, unit)}, "
                       f"best {_show(p, unit)}): the model cannot reproduce it together with the other "
                       "features inside the prior box, or the set-up is biased")
    return out


#: two unknowns whose posterior correlation (in the sampling coordinates) exceeds this are named
DEGENERATE = 0.95


def degeneracy_warnings(spec: FitSpec, z: np.ndarray) -> list[str]:
    """Warnings naming the pairs of unknowns the data hardly tell apart: ``z`` (samples, unknowns)
    in the sampling coordinates, a pair correlated beyond :data:`DEGENERATE`."""
    z = np.asarray(z, dtype=float)
    if z.ndim != 2 or z.shape[1] < 2 or len(z) < 10:
        return []
    out = []
    sd = z.std(axis=0)
    for i in range(z.shape[1]):
        for j in range(i + 1, z.shape[1]):
            if sd[i] <= 0 or sd[j] <= 0:
                continue
            rho = float(np.mean((z[:, i] - z[:, i].mean()) * (z[:, j] - z[:, j].mean())) / (sd[i] * sd[j]))
            if abs(rho) > DEGENERATE:
                a, b = spec.unknowns[i].path, spec.unknowns[j].path
                out.append(f"{a} and {b} are nearly degenerate (posterior correlation {rho:+.2f}): the data fix a "
                           "combination of them rather than each; their marginal intervals stretch along it")
    return out


def derived_paths(spec: FitSpec) -> list[str]:
    """The derived quantities :func:`derived_quantities` reports for ``spec`` (their names), before
    any fit: ``medium.effective_modulus`` for a wall whose modulus or Poisson ratio is unknown."""
    if not isinstance(spec.base_run.medium, Wall):
        return []
    paths = {aliases().get(u.path, u.path) for u in spec.unknowns if u.role == "specimen"}
    return ["medium.effective_modulus"] if paths & {"medium.youngs_modulus", "medium.poisson_ratio"} else []


def derived_quantities(spec: FitSpec, unknowns: dict[str, dict], samples: np.ndarray | None = None,
                       best: np.ndarray | None = None) -> dict[str, dict]:
    """The combinations of the unknowns that the data fix, beside the marginals (``unknowns``: the
    summary's rows; ``samples``: the posterior draws, (draw, unknown) in values; ``best``: the MAP).

    A wall's features depend on its modulus only through the effective modulus E / (1 - nu^2)
    (the Hertzian contact of the last bead and the wall's compliance). With ``medium.youngs_modulus``
    an unknown of a wall specimen and nu known, its median and interval are E's divided by
    1 - nu^2, nu the wall material's Poisson ratio, and E's own interval holds only for that nu.
    With ``medium.poisson_ratio`` an unknown too (or alone), they are the quantiles of
    E / (1 - nu^2) over ``samples``: the combination the data fix, however loose E and nu are.
    """
    out: dict[str, dict] = {}
    if not derived_paths(spec):
        return out
    medium = spec.base_run.medium
    e_path = next((u.path for u in spec.unknowns if aliases().get(u.path, u.path) == "medium.youngs_modulus"), None)
    nu_path = next((u.path for u in spec.unknowns if aliases().get(u.path, u.path) == "medium.poisson_ratio"), None)
    if nu_path is None:
        nu = float(medium.material.poisson_ratio)
        f = 1.0 / (1.0 - nu * nu)
        row = unknowns[e_path]
        out["medium.effective_modulus"] = {
            **{k: (None if row.get(k) is None else float(row[k]) * f) for k in ("median", "low", "high", "map")},
            "unit": "Pa", "poisson_ratio": nu,
            "note": f"a wall's features fix E / (1 - nu^2); {e_path}'s interval assumes nu = {nu:g}"}
        return out
    if samples is None:
        return out
    cols = [u.path for u in spec.unknowns]
    x = np.asarray(samples, dtype=float).reshape(-1, len(cols))

    def effective(v: np.ndarray) -> np.ndarray:
        e = v[..., cols.index(e_path)] if e_path is not None else float(medium.material.youngs_modulus)
        nu = v[..., cols.index(nu_path)]
        return e / (1.0 - nu * nu)

    eff = effective(x)
    eff = eff[np.isfinite(eff)]
    if eff.size == 0:
        return out
    q = (1.0 - LEVEL) / 2.0
    lo, med, hi = (float(v) for v in np.quantile(eff, [q, 0.5, 1.0 - q]))
    out["medium.effective_modulus"] = {
        "median": med, "low": lo, "high": hi,
        "map": None if best is None else float(effective(np.asarray(best, dtype=float))),
        "unit": "Pa", "poisson_ratio": None,
        "note": "a wall's features fix E / (1 - nu^2): its interval is over the posterior of E and nu "
                f"({nu_path} unknown); their marginals are as wide as the degeneracy lets them be"}
    return out


#: a mode of a marginal counts when its density is at least this fraction of the highest
MODE_HEIGHT = 0.1
#: two modes are separate when the density between them falls below this fraction of the lower
MODE_DIP = 0.5


def modes(z: np.ndarray, grid: int = 256) -> list[float]:
    """The modes of a 1-D sample (a Gaussian kernel density, Scott's bandwidth): the maxima of at
    least ``MODE_HEIGHT`` of the highest, separated by a dip below ``MODE_DIP`` of the lower."""
    z = np.asarray(z, dtype=float)
    if z.size < 20 or np.ptp(z) == 0:
        return [float(np.median(z))] if z.size else []
    from scipy.stats import gaussian_kde  # (lazy: scipy.stats costs ~2 s at import; only this function needs it)

    x = np.linspace(z.min(), z.max(), grid)
    return density_modes(x, gaussian_kde(z)(x))


def density_modes(x: np.ndarray, d: np.ndarray) -> list[float]:
    """The modes of a density ``d`` tabulated at ``x`` (the rule of :func:`modes`)."""
    grid = len(x)
    if grid < 3:
        return [float(x[int(np.argmax(d))])] if grid else []
    peaks = [i for i in range(1, grid - 1) if d[i] >= d[i - 1] and d[i] > d[i + 1]]
    peaks = [i for i in ([0] if d[0] > d[1] else []) + peaks + ([grid - 1] if d[-1] > d[-2] else [])
             if d[i] >= MODE_HEIGHT * d.max()]
    kept = [peaks[0]] if peaks else [int(np.argmax(d))]
    for i in peaks[1:]:
        j = kept[-1]
        if d[j:i + 1].min() < MODE_DIP * min(d[i], d[j]):
            kept.append(i)
        elif d[i] > d[j]:
            kept[-1] = i
    return [float(x[i]) for i in kept]


def fit(spec: FitSpec, *, progress: bool = False, threads: int | None = None, executor=None,
        predictive: int = PREDICTIVE_DRAWS) -> FitResult:
    """Sample the posterior of ``spec``'s unknowns given its observed features.

    Parameters
    ----------
    spec : FitSpec
        The parsed fit file.
    progress : bool
        Show emcee's progress bar (tqdm, on stderr) over the steps.
    threads : int, optional
        Kernel threads of each batch (default: the file's ``[sampler] threads``, else all cores).
    executor : "local", "dask", "tcp://HOST:PORT" or a ``distributed.Client``, optional
        Where the batches run (default: the file's ``[sampler] executor``, else ``"local"``: this
        process's kernel threads). ``"dask"`` starts a local cluster (``threads`` worker
        processes); an address or a client uses a running cluster, each step's runs split over
        its workers. Worth it where one step's runs take longer than shipping them (layered or
        lumped media, long chains, many references), not for a 1 ms wall run.
    predictive : int
        Posterior draws of the posterior predictive kept in the result (one more batch of
        forward runs after the sampler, not counted in ``evaluations``; 0: none).

    Returns
    -------
    FitResult
        ``.summary`` holds per unknown the posterior median, the 2.5 / 97.5 % quantiles
        (``low``, ``high``), the best sample (``map``) and the unit; the observed and predicted
        (at the MAP) features; the number of forward runs; the wall time; the integrated
        autocorrelation time and effective sample size per unknown; and the warnings.
    """
    import emcee  # (lazy: emcee (with scipy.stats) costs ~2 s at import; a fit file is read and checked without it)

    s = spec.sampler
    ndim = len(spec.unknowns)
    t0 = time.perf_counter()
    executor = s.executor if executor is None else executor
    client, owned = None, ()
    if hasattr(executor, "submit") and hasattr(executor, "scheduler"):  # a distributed.Client
        client = executor
    elif executor not in (None, "local"):
        client, owned = dask_client(executor, threads or s.threads)
    try:
        like = FeatureLikelihood(spec, threads, client)
        rng = np.random.default_rng(s.seed)
        z0 = _start(like, rng, s.walkers) if s.start == "scan" else \
            np.column_stack([u.sample_prior(rng, s.walkers) for u in spec.unknowns])
        sampler = emcee.EnsembleSampler(s.walkers, ndim, like, vectorize=True, moves=_moves(s.moves))
        if s.seed is not None:
            sampler.random_state = np.random.RandomState(s.seed).get_state()
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):  # (-inf - -inf in a proposal)
            sampler.run_mcmc(z0, s.steps, progress=progress)
        wall = time.perf_counter() - t0
        evaluations = int(like.evaluations)
        chain_z = sampler.get_chain(discard=s.burn)  # (step, walker, dim)
        logp = sampler.get_log_prob(discard=s.burn)
        values = np.stack([u.to_value(chain_z[:, :, j]) for j, u in enumerate(spec.unknowns)], axis=-1)
        ppc = draw_predictive(like, values, logp, predictive, s.seed) if predictive > 0 else None
    finally:
        for obj in owned:
            obj.close()
    flat = chain_z.reshape(-1, ndim)
    finite = np.isfinite(logp.reshape(-1))
    tau = _autocorr(sampler, s.burn)
    kept = s.steps - s.burn
    warnings: list[str] = list(spec.data.notes) + [f"{r.name}: {n}" for r in spec.references for n in r.data.notes]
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
                            "map": None if best is None else float(best[j]), "unit": u.unit, "role": u.role}
        peaks = modes(flat[finite, j])
        if len(peaks) > 1:
            shown = ", ".join(_show(float(u.to_value(m)), u.unit) for m in peaks)
            warnings.append(f"{u.path}: the posterior is multi-modal (modes near {shown}): the data admit "
                            "several values; the interval spans them; a longer chain or more features may "
                            "separate them")
        post_std = float(np.std(flat[finite, j]))
        prior_std = u.prior_std_unit()
        if post_std > PRIOR_LIKE * prior_std:
            warnings.append(f"{u.path}: the posterior is nearly its prior (std {post_std / prior_std:.2f} of the "
                            "prior's): the data hardly constrain it")
    warnings.extend(degeneracy_warnings(spec, flat[finite]))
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
    else:
        fewer = shorter_run(s.steps, s.burn, tau_max)
        if fewer is not None:
            warnings.append(f"the chain is {kept / tau_max:.0f} autocorrelation times long (tau = {tau_max:.1f} "
                            f"steps; {MIN_TAU_MULTIPLE} suffice): [sampler] steps = {fewer} would give the same "
                            f"intervals in about {fewer / s.steps:.0%} of the time")
    warnings.extend(forward_warnings(spec, best, like))
    sets = []
    for i, (ds, dl) in enumerate(zip(like.datasets, like.sets, strict=True)):
        predicted = {f: (None if like.best_sets[i].get(f) is None else float(like.best_sets[i][f]))
                     for f in ds.data.features}
        sets.append(data_set_summary(ds, dl, predicted))
        warnings.extend(_reach_warnings(ds, sets[-1]["sigma"], predicted, like.feature_range[i],
                                        len(like.datasets) > 1))
    acc = np.asarray(sampler.acceptance_fraction, dtype=float)
    summary = {
        "unknowns": unknowns,
        "nuisances": [u.path for u in spec.unknowns if u.role != "specimen"],
        "level": LEVEL,
        "features": {k: sets[0][k] for k in ("observed", "sigma", "predicted", "likelihood")},
        "references": sets[1:],
        "evaluations": evaluations,
        "wall_time_s": float(wall),
        "autocorr_time": autocorr,
        "effective_samples": ess,
        "acceptance_fraction": float(acc.mean()),
        "sampler": {"name": "emcee.EnsembleSampler", "moves": s.moves, "walkers": s.walkers, "steps": s.steps,
                    "burn": s.burn, "seed": s.seed, "start": s.start,
                    "executor": executor if isinstance(executor, str) or executor is None else "client"},
        "derived": derived_quantities(spec, unknowns, values.reshape(-1, ndim)[finite], best),
        "n_strikes": sets[0]["n_strikes"],
        "warnings": warnings,
    }
    return FitResult(spec, summary, values, logp, s.burn, acc, ppc)


__all__ = ["DEGENERATE", "DataSetLikelihood", "FAR_SIGMA", "FeatureLikelihood", "FitResult", "LEVEL",
           "MIN_TAU_MULTIPLE", "PRIOR_LIKE", "calibrated_dof", "degeneracy_warnings", "density_modes",
           "derived_paths", "derived_quantities", "features_of", "fit", "floor_fraction", "forward_warnings",
           "modes", "shorter_run", "speed_sensitivity"]
