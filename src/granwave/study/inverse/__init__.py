"""From measured wave features to the medium: Bayesian fits of a run's parameters (``granwave fit``).

:class:`FitSpec` reads a fit file (the known set-up, the unknowns and their priors, the measured
strikes); :func:`fit` samples the posterior with emcee, each half-step's walkers in one batch of the
compiled kernels, and returns a :class:`FitResult` (its ``summary`` is what ``granwave fit --json``
prints, :meth:`FitResult.to_netcdf` keeps the samples).

>>> spec = FitSpec.from_toml("fit.toml")         # doctest: +SKIP
>>> result = fit(spec, progress=True)            # doctest: +SKIP
>>> result.summary["unknowns"]["medium.youngs_modulus"]["median"]  # doctest: +SKIP

:func:`fit_each` fits every data set of an index (a scan map, a monitoring series) into one Zarr
store (:mod:`granwave.study.inverse.scan`, ``granwave fit --each``):

>>> ds = fit_each("fit.toml", "index.csv", "map.zarr")   # doctest: +SKIP
"""

from importlib import import_module as _import_module

from granwave.study.inverse.mcmc import FeatureLikelihood, FitResult, fit
from granwave.study.inverse.spec import FIT_FEATURES, PRIORS, FitSpec, ObservedFeatures, SamplerSettings, Unknown

#: the names of :mod:`granwave.study.inverse.scan`, imported on first use (PEP 562): it imports
#: xarray, Zarr's sweep store and the emulator, which one fit need not load
_SCAN = ("fit_each", "open_scan", "read_index")


def __getattr__(name: str) -> object:
    if name not in _SCAN:
        raise AttributeError(f"module 'granwave.study.inverse' has no attribute {name!r}")
    value = getattr(_import_module("granwave.study.inverse.scan"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


__all__ = ["FIT_FEATURES", "FeatureLikelihood", "FitResult", "FitSpec", "ObservedFeatures", "PRIORS",
           "SamplerSettings", "Unknown", "fit", "fit_each", "open_scan", "read_index"]
