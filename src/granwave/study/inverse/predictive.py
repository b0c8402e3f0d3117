"""The posterior predictive of a fit: the model's fitted features at random posterior draws.

:func:`fit` draws it once, after the sampler (one batch of forward runs for every data set, the
discrepancy terms applied), and keeps it in its :class:`~granwave.study.inverse.FitResult`
(``predictive``, written to the fit's netCDF file with the samples); the fit's figure
(:func:`granwave.plotting.fit_figure`) reads it from there and runs nothing.

The Dataset: dimensions ``data_set`` (the specimen first, then each reference by name) and
``draw``; per fitted feature a variable ``predictive_<feature>`` (data_set, draw) in its SI unit
(NaN where the run failed or the data set does not fit that feature); the coordinates
``draw_step`` and ``draw_walker`` say which sample of the kept chain each draw is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granwave.core.lazy import lazy_module
from granwave.metrics import METRICS

xr = lazy_module("xarray")  # (lazy: xarray with pandas costs ~0.4 s at import; a fit may build no Dataset)

#: posterior draws of the predictive a fit keeps
PREDICTIVE_DRAWS = 64
#: the prefix of a feature's predictive variable
PREFIX = "predictive_"


@dataclass
class PredictiveDraws:
    """The posterior predictive as NumPy arrays: the model's ``features`` (data set, draw,
    feature; SI, NaN where the run failed or the data set does not fit the feature) of the data
    sets ``names`` at the samples ``picked`` (draw, [step, walker]). :meth:`to_dataset` is the
    Dataset of the module docstring (a fit on the emulator that prints its summary builds none)."""

    names: list[str]
    features: list[str]
    picked: np.ndarray
    values: np.ndarray

    @property
    def draws(self) -> int:
        return len(self.picked)

    def feature(self, name: str) -> np.ndarray:
        """The predictive of feature ``name`` over (data set, draw)."""
        return self.values[:, :, self.features.index(name)]

    def to_dataset(self) -> xr.Dataset:
        n = self.draws
        ds = xr.Dataset(coords={"data_set": self.names, "draw": np.arange(n),
                                "draw_step": ("draw", self.picked[:, 0]),
                                "draw_walker": ("draw", self.picked[:, 1])})
        for j, f in enumerate(self.features):
            metric = METRICS.get(f)
            ds[PREFIX + f] = (("data_set", "draw"), self.values[:, :, j],
                              {"units": metric.unit if metric else "1",
                               "long_name": f"the model's {f} at posterior draws (discrepancy terms applied)"})
        ds.attrs["predictive_draws"] = n
        return ds


def pick_draws(values: np.ndarray, log_prob: np.ndarray, draws: int = PREDICTIVE_DRAWS,
               seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``draws`` samples of ``values`` (step, walker, unknown; SI) picked at random among those of
    a finite ``log_prob`` (step, walker), without replacement: (their [step, walker], their values)."""
    finite = np.isfinite(log_prob) & np.all(np.isfinite(values), axis=-1)
    kept = np.argwhere(finite)  # (n, 2): step, walker
    n = min(max(int(draws), 0), len(kept))
    picked = kept[np.sort(np.random.default_rng(seed).choice(len(kept), size=n, replace=False))] if n else \
        np.zeros((0, 2), dtype=int)
    rows = values[picked[:, 0], picked[:, 1]] if n else np.zeros((0, values.shape[-1]))
    return picked, rows


def predictive_of(like, picked: np.ndarray, rows: np.ndarray, predicted: list[list[dict | None]]) -> PredictiveDraws:
    """The :class:`PredictiveDraws` of the samples ``picked`` (values ``rows``) from ``like``'s
    predictions there (``like.predict(rows)``: [data set][row]; the discrepancy terms applied here)."""
    names = [ds.name for ds in like.datasets]
    features: list[str] = []
    for ds in like.datasets:
        features += [f for f in ds.data.features if f not in features]
    out = np.full((len(names), len(rows), len(features)), np.nan)
    for d, preds in enumerate(predicted if len(rows) else []):
        for k, p in enumerate(preds):
            if p is None:
                continue
            p = like.with_discrepancy(p, rows[k])
            for j, f in enumerate(features):
                v = p.get(f)
                if f in like.datasets[d].data.features and v is not None and np.isfinite(v):
                    out[d, k, j] = v
    return PredictiveDraws(names, features, picked, out)


def predictive_draws(like, values: np.ndarray, log_prob: np.ndarray, draws: int = PREDICTIVE_DRAWS,
                     seed: int | None = None) -> PredictiveDraws:
    """The fitted features of ``like``'s model (a :class:`~granwave.study.inverse.FeatureLikelihood`)
    at ``draws`` samples of ``values`` (:func:`pick_draws`): one batch of runs. No draw when
    ``draws`` is 0 or no sample is finite."""
    picked, rows = pick_draws(values, log_prob, draws, seed)
    return predictive_of(like, picked, rows, like.predict(rows) if len(rows) else [])


def draw_predictive(like, values: np.ndarray, log_prob: np.ndarray, draws: int = PREDICTIVE_DRAWS,
                    seed: int | None = None) -> xr.Dataset:
    """:func:`predictive_draws` as the Dataset of the module docstring."""
    return predictive_draws(like, values, log_prob, draws, seed).to_dataset()


__all__ = ["PREDICTIVE_DRAWS", "PREFIX", "PredictiveDraws", "draw_predictive", "pick_draws", "predictive_draws",
           "predictive_of"]
