"""Analysis of results and measurements: features of measured strikes
(:mod:`~granwave.analysis.features`), the theory of Sec. IV (:mod:`~granwave.analysis.theory`) and
the damping calibration of the Appendix (:mod:`~granwave.analysis.calibration`); the waves at a
sensor and the metrics of a run (:mod:`granwave.metrics.waves`) are read here too.

``granwave.analysis.summary`` and the other names of :mod:`granwave.metrics.waves` are loaded on
first use (PEP 562), so that ``granwave.analysis.theory`` does not pay for xarray.
"""

from importlib import import_module as _import_module

__all__ = ["DEFAULT_CONTACT_LEVEL", "DEFAULT_MIN_SEPARATION", "DEFAULT_THRESHOLD", "NoWaveError", "Pulse",
           "WaveDetection", "amplitude_ratio", "contact_interval", "detect_waves", "find_pulses",
           "find_waves", "max_bead_displacement", "max_last_bead_displacement", "max_medium_displacement",
           "max_wall_penetration", "restitution", "run_metrics", "summary", "time_of_flight",
           "wall_contact_interval", "wall_contact_time", "wave_metrics"]


def __getattr__(name: str) -> object:
    if name not in __all__:
        raise AttributeError(f"module 'granwave.analysis' has no attribute {name!r}")
    value = getattr(_import_module("granwave.metrics.waves"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
