"""Analysis of a run: incident, primary (PSW) and secondary (SSW) reflected waves, contact times.

The rules are those of :mod:`granwave.metrics.rules` (one implementation, also used by sweeps):
the incident wave is the first peak whose height above the preload is at least half the record's
largest (and above what gravity alone makes at the sensor); reflected waves are later peaks with a
prominence of at least 5 % of the incident peak, no sooner than the wave's round trip allows, the
first the PSW and the second the SSW; peak times are refined by a parabola; an SSW below the
threshold is absent (``None``).
Time of flight = reflected peak time - incident peak time (Fig. 3); amplitude ratio = reflected
peak / incident peak. Names and units of every metric: :data:`granwave.metrics.METRICS`.
"""

from __future__ import annotations

import math

import numpy as np

from granwave.core.errors import InputError
from granwave.core.lazy import lazy_module
from granwave.metrics import rules as R
from granwave.metrics.pulses import (
    NoWaveError,
    Pulse,
    WaveDetection,
    contact_interval,
    find_pulses,
    find_waves,
)
from granwave.metrics.rules import DEFAULT_CONTACT_LEVEL, DEFAULT_MIN_SEPARATION, DEFAULT_THRESHOLD
from granwave.results import check_result
from granwave.results import sensors as S
from granwave.results.sensors import SIGNALS, check_kind, run_kind

xr = lazy_module("xarray")  # (lazy: xarray with pandas costs ~0.4 s at import; a fit may build no Dataset)

__all__ = ["DEFAULT_CONTACT_LEVEL", "DEFAULT_MIN_SEPARATION", "DEFAULT_THRESHOLD", "NoWaveError", "Pulse",
           "WaveDetection", "amplitude_ratio", "contact_interval", "detect_waves", "find_pulses",
           "find_waves",
           "max_bead_displacement", "max_last_bead_displacement", "max_medium_displacement",
           "max_wall_penetration", "restitution", "run_metrics", "summary", "time_of_flight",
           "wall_contact_interval", "wall_contact_time", "wave_metrics"]


def _sensor(result: xr.Dataset, sensor: int | None) -> int:
    if not isinstance(result, xr.Dataset) or "sensor_force" not in result:
        check_result(result, "the wave analysis")  # (the message: what it needs, what it got)
    recorded = [int(s) for s in result.sensor.values] if "sensor" in result.dims else []
    if not recorded:
        raise InputError("the run has no sensor (sensors=() or a chain of 0 beads): no wave "
                         "metrics; give sensors=(7,) to simulate")
    if sensor is None:
        return recorded[0]
    if int(sensor) not in recorded:
        raise InputError(f"sensor {int(sensor)} was not recorded; recorded sensors: {recorded}")
    return int(sensor)


def detect_waves(
    result: xr.Dataset,
    sensor: int | None = None,
    *,
    threshold: float = DEFAULT_THRESHOLD,
    min_separation: float = DEFAULT_MIN_SEPARATION,
    sensor_kind: str | None = None,
) -> WaveDetection:
    """Find the incident wave, PSW and SSW in the signal of ``sensor``.

    Parameters
    ----------
    result : xarray.Dataset
        A granwave result (or any Dataset with ``sensor_force(time, sensor)``).
    sensor : int, optional
        Bead number; default the first sensor of the run.
    threshold : float
        Minimum prominence of a reflected wave, as a fraction of the incident peak.
    min_separation : float
        Reflected peaks closer than this to the incident peak are ignored [s].
    sensor_kind : str, optional
        The signal to read (:mod:`granwave.results.sensors`; default the run's ``sensor_kind``, else
        ``force``); peaks are in its unit and detected as :func:`find_waves` says.
    """
    sensor = _sensor(result, sensor)
    kind = S.check_kind(S.run_kind(result) if sensor_kind is None else sensor_kind,
                        "sensor_kind")
    k = [int(s) for s in result.sensor.values].index(sensor)
    if kind == "force":
        f = result.sensor_force.sel(sensor=sensor).values
    else:
        f = S.signal(result, kind).isel(sensor=k).values
    floors = S.detection_floors(result, kind, k)
    try:
        incident, psw, ssw = find_waves(result.time.values, f, kind, threshold=threshold,
                                        min_separation=min_separation, **floors)
    except NoWaveError as e:
        t_end = float(result.time.values[-1])
        what = "" if kind == "force" else f" ({kind} signal)"
        raise NoWaveError(f"sensor {sensor}{what} (record of {t_end:.4g} s): {e}") from None
    return WaveDetection(sensor, incident, psw, ssw, float(f[0]), kind)


def time_of_flight(result: xr.Dataset, sensor: int | None = None, wave: str = "psw", *,
                   sensor_kind: str | None = None) -> float | None:
    """Reflected (``"psw"`` or ``"ssw"``) minus incident peak time at ``sensor`` [s]."""
    d = detect_waves(result, sensor, sensor_kind=sensor_kind)
    return d.psw_time_of_flight if wave == "psw" else d.ssw_time_of_flight


def amplitude_ratio(result: xr.Dataset, sensor: int | None = None, wave: str = "psw", *,
                    sensor_kind: str | None = None) -> float | None:
    """Reflected peak / incident peak at ``sensor`` (A_ref / A_in of Fig. 3)."""
    d = detect_waves(result, sensor, sensor_kind=sensor_kind)
    return d.psw_amplitude_ratio if wave == "psw" else d.ssw_amplitude_ratio


def wall_contact_interval(result: xr.Dataset, level: float = DEFAULT_CONTACT_LEVEL) -> tuple[float, float]:
    """Start and end [s] of the first dynamic contact of the last bead on the medium.

    Under gravity the last bead never leaves the medium (the chain's weight keeps it pressed), so
    the contact of Fig. 5 is the first dynamic pulse of the medium force above the static load
    (:func:`contact_interval`).
    """
    check_result(result, "wall_contact_interval")
    f = result.medium_force.values
    f_static = float(result.attrs.get("static_medium_load_N", f[0]))
    return contact_interval(result.time.values, f, f_static, level)


def wall_contact_time(result: xr.Dataset) -> float:
    """Duration of the first dynamic contact between the last bead and the medium [s] (Fig. 5);
    NaN if the record ends inside it."""
    a, b = wall_contact_interval(result)
    return b - a


def max_wall_penetration(result: xr.Dataset) -> float:
    """Largest overlap of the last bead and the medium top [m], static part included."""
    return float(check_result(result, "max_wall_penetration").attrs["max_medium_overlap_m"])


def _every_bead(result: xr.Dataset) -> bool:
    beads = result.bead.values
    return beads.size == int(beads.max()) + 1


def _bead_extremes(result: xr.Dataset) -> tuple[float | None, float, float | None]:
    """(any bead toward the medium, the last bead, any bead away), None where not every bead was
    recorded (``record="sensors"``: the largest of a few beads is not the chain's)."""
    u = check_result(result, "the bead displacements").displacement.values
    first = int(np.searchsorted(result.bead.values, 1))
    out = np.zeros(3)
    R.displacement_extremes(np.ascontiguousarray(u), first, u.shape[1] - 1, out)
    if not _every_bead(result):
        return None, float(out[1]), None
    return float(out[0]), float(out[1]), float(out[2])


def max_bead_displacement(result: xr.Dataset) -> float | None:
    """Largest displacement of any bead toward the medium from rest [m] (striker excluded; None
    for a run that did not record every bead)."""
    return _bead_extremes(result)[0]


def max_last_bead_displacement(result: xr.Dataset) -> float:
    """Largest displacement of the last bead toward the medium from rest [m] (Fig. 5)."""
    return _bead_extremes(result)[1]


def max_medium_displacement(result: xr.Dataset) -> float:
    """Largest displacement of the medium top from its initial (static) position [m]."""
    check_result(result, "max_medium_displacement")
    return float(R.largest_change(np.ascontiguousarray(result.medium_displacement.values)))


def restitution(result: xr.Dataset) -> float | None:
    """Rebound over impact velocity of the striker (the single-ball test, 0 beads): its velocity
    where the contact force returns to zero for good (:func:`granwave.metrics.rules.restitution`).

    None if the sphere has not left the medium within the record.
    """
    check_result(result, "restitution")
    d0 = result.get("initial_overlap")  # (absent from older files: 0, a 0-bead run starts touching)
    return R.restitution(result.time.values, result.displacement.sel(bead=0).values,
                         result.velocity.sel(bead=0).values, result.medium_displacement.values,
                         float(result.attrs["impact_velocity_m_per_s"]),
                         result.medium_force.values,
                         0.0 if d0 is None else float(d0.values[-1]))


def run_metrics(result: xr.Dataset) -> dict:
    """The metrics of a run that do not depend on a sensor (:data:`granwave.metrics.RUN_METRICS`)."""
    check_result(result, "run_metrics")
    a, b = wall_contact_interval(result)
    toward, last, rebound = _bead_extremes(result)
    return {
        "wall_contact_time_s": None if math.isnan(b - a) else b - a,  # (a pulse not ended)
        "max_wall_penetration_m": max_wall_penetration(result),
        "max_last_bead_displacement_m": last,
        "max_bead_displacement_m": toward,
        "max_bead_rebound_m": rebound,
        "max_medium_displacement_m": max_medium_displacement(result),
    }


def _stats(result: xr.Dataset) -> dict:
    return {
        "energy_balance_error": float(result.attrs["energy_balance_error"]),
        "dt_s": float(result.attrs["dt_s"]),
        "steps": int(result.attrs["steps"]),
        "wall_time_s": float(result.attrs["wall_time_s"]),
    }


def wave_metrics(result: xr.Dataset, sensor: int | None = None, *,
                 sensor_kind: str | None = None) -> dict:
    """The wave metrics of one sensor (None where absent), on the signal of ``sensor_kind``
    (default the run's; its peaks and preload named in its unit: ``psw_peak_m_per_s`` for
    velocity, :func:`granwave.metrics.kind_metric`)."""
    return detect_waves(result, sensor, sensor_kind=sensor_kind).metrics()


def summary(result: xr.Dataset, sensor: int | None = None, *, all_sensors: bool = False,
            sensor_kind: str | None = None) -> dict:
    """The standard metrics of a run as plain Python numbers (None where absent).

    The wave metrics are those of ``sensor`` (default: the first); with ``all_sensors`` a key
    ``"sensors"`` maps every recorded sensor (as a string) to its own wave metrics. A run with no
    bead (the single-ball test) gives the ``restitution`` and the contact metrics instead, a run
    without sensors its contact and displacement metrics.
    ``max_bead_displacement_m`` and ``max_bead_rebound_m`` need every bead recorded (None with
    ``record="sensors"``). The wave metrics are those of the signal of ``sensor_kind`` (default
    the run's, :mod:`granwave.results.sensors`): the peaks and the preload are named in the
    kind's unit (``incident_peak_N`` for a force, ``incident_peak_m_per_s`` for velocity,
    ``incident_peak_m_per_s2`` for acceleration), and ``sensor_kind`` and ``sensor_unit`` say
    which for any kind but force.
    """
    check_result(result, "summary")
    return _summary(result, sensor, all_sensors, sensor_kind)


def _summary(result: xr.Dataset, sensor: int | None, all_sensors: bool,
             sensor_kind: str | None = None) -> dict:
    recorded = [int(s) for s in result.sensor.values] if "sensor" in result.dims else []
    if not recorded and int(result.bead.values.max()) == 0:
        out = {"restitution": restitution(result), **run_metrics(result), **_stats(result)}
        for k in ("max_last_bead_displacement_m", "max_bead_displacement_m",
                  "max_bead_rebound_m"):
            out.pop(k)
        return out
    if not recorded:  # (sensors=(): the run's own metrics, no wave metrics)
        return {**run_metrics(result), **_stats(result)}

    kind = check_kind(run_kind(result) if sensor_kind is None else sensor_kind)
    s = _sensor(result, sensor)
    out = {"sensor": s, **wave_metrics(result, s, sensor_kind=kind), **run_metrics(result),
           **_stats(result)}
    if kind != "force":  # (a force's summary keeps its keys of old)
        out.update(sensor_kind=kind, sensor_unit=SIGNALS[kind][0])
    if all_sensors:
        out["sensors"] = {str(k): wave_metrics(result, k, sensor_kind=kind) for k in recorded}
    return out
