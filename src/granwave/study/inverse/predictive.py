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

import numpy as np
import xarray as xr

from granwave.metrics import METRICS

#: posterior draws of the predictive a fit keeps
PREDICTIVE_DRAWS = 64
#: the prefix of a feature's predictive variable
PREFIX = "predictive_"


def draw_predictive(like, values: np.ndarray, log_prob: np.ndarray, draws: int = PREDICTIVE_DRAWS,
                    seed: int | None = None) -> xr.Dataset:
    """The fitted features of ``like``'s model (a :class:`~granwave.study.inverse.FeatureLikelihood`)
    at ``draws`` samples of ``values`` (step, walker, unknown; SI) picked at random among those of
    a finite ``log_prob`` (step, walker), without replacement.

    Returns the Dataset of the module docstring (no draw when ``draws`` is 0 or no sample is finite).
    """
    finite = np.isfinite(log_prob) & np.all(np.isfinite(values), axis=-1)
    kept = np.argwhere(finite)  # (n, 2): step, walker
    n = min(max(int(draws), 0), len(kept))
    picked = kept[np.sort(np.random.default_rng(seed).choice(len(kept), size=n, replace=False))] if n else \
        np.zeros((0, 2), dtype=int)
    rows = values[picked[:, 0], picked[:, 1]] if n else np.zeros((0, values.shape[-1]))
    names = [ds.name for ds in like.datasets]
    features: list[str] = []
    for ds in like.datasets:
        features += [f for f in ds.data.features if f not in features]
    out = np.full((len(names), n, len(features)), np.nan)
    if n:
        for d, preds in enumerate(like.predict(rows)):
            for k, p in enumerate(preds):
                if p is None:
                    continue
                p = like.with_discrepancy(p, rows[k])
                for j, f in enumerate(features):
                    v = p.get(f)
                    if f in like.datasets[d].data.features and v is not None and np.isfinite(v):
                        out[d, k, j] = v
    ds = xr.Dataset(coords={"data_set": names, "draw": np.arange(n),
                            "draw_step": ("draw", picked[:, 0]), "draw_walker": ("draw", picked[:, 1])})
    for j, f in enumerate(features):
        metric = METRICS.get(f)
        ds[PREFIX + f] = (("data_set", "draw"), out[:, :, j],
                          {"units": metric.unit if metric else "1",
                           "long_name": f"the model's {f} at posterior draws (discrepancy terms applied)"})
    ds.attrs["predictive_draws"] = n
    return ds


__all__ = ["PREDICTIVE_DRAWS", "PREFIX", "draw_predictive"]
