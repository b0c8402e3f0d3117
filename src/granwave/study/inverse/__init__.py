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

from granwave.study.inverse.mcmc import FeatureLikelihood, FitResult, fit
from granwave.study.inverse.scan import fit_each, open_scan, read_index
from granwave.study.inverse.spec import FIT_FEATURES, PRIORS, FitSpec, ObservedFeatures, SamplerSettings, Unknown

__all__ = ["FIT_FEATURES", "FeatureLikelihood", "FitResult", "FitSpec", "ObservedFeatures", "PRIORS",
           "SamplerSettings", "Unknown", "fit", "fit_each", "open_scan", "read_index"]
