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
from dataclasses import dataclass

import numpy as np
import xarray as xr

from granwave.errors import InputError
from granwave.metrics import rules as R
from granwave.metrics.rules import DEFAULT_CONTACT_LEVEL, DEFAULT_MIN_SEPARATION, DEFAULT_THRESHOLD

__all__ = ["DEFAULT_CONTACT_LEVEL", "DEFAULT_MIN_SEPARATION", "DEFAULT_THRESHOLD", "Pulse",
           "WaveDetection", "amplitude_ratio", "contact_interval", "detect_waves", "find_pulses",
           "find_waves",
           "max_bead_displacement", "max_last_bead_displacement", "max_medium_displacement",
           "max_wall_penetration", "restitution", "run_metrics", "summary", "time_of_flight",
           "wall_contact_interval", "wall_contact_time", "wave_metrics"]


#: for an acceleration signal a reflected peak must also reach this fraction of the prominence
#: of the largest reflected candidate (the ripples of a dispersive tail do not)
ACCELERATION_RELATIVE = 0.25


class NoWaveError(InputError):
    """No solitary wave could be detected at a sensor (the reason is the message)."""


@dataclass(frozen=True)
class Pulse:
    """A force pulse at a sensor: peak time [s] and peak force [N]."""

    time: float
    peak: float


@dataclass(frozen=True)
class WaveDetection:
    """Incident and reflected pulses at one sensor."""

    sensor: int
    incident: Pulse
    psw: Pulse | None
    ssw: Pulse | None
    #: the signal at t = 0 (for a force: the static preload [N])
    preload: float = 0.0
    #: the signal's sensor kind (:mod:`granwave.sensors`); for velocity and acceleration the
    #: reflected peaks are heights of -signal (magnitudes toward the striker)
    sensor_kind: str = "force"

    @property
    def psw_time_of_flight(self) -> float | None:
        return None if self.psw is None else self.psw.time - self.incident.time

    @property
    def ssw_time_of_flight(self) -> float | None:
        return None if self.ssw is None else self.ssw.time - self.incident.time

    @property
    def psw_amplitude_ratio(self) -> float | None:
        return None if self.psw is None else self.psw.peak / self.incident.peak

    @property
    def ssw_amplitude_ratio(self) -> float | None:
        return None if self.ssw is None else self.ssw.peak / self.incident.peak

    def metrics(self) -> dict[str, float | None]:
        """The wave metrics (:data:`granwave.metrics.WAVE_METRICS`), None where absent."""
        def get(p: Pulse | None, attr: str):
            return None if p is None else getattr(p, attr)

        return {
            "incident_peak_N": self.incident.peak, "incident_time_s": self.incident.time,
            "psw_peak_N": get(self.psw, "peak"), "psw_time_s": get(self.psw, "time"),
            "psw_tof_s": self.psw_time_of_flight, "psw_ratio": self.psw_amplitude_ratio,
            "ssw_peak_N": get(self.ssw, "peak"), "ssw_time_s": get(self.ssw, "time"),
            "ssw_tof_s": self.ssw_time_of_flight, "ssw_ratio": self.ssw_amplitude_ratio,
            "sensor_preload_N": self.preload,
        }


def find_pulses(
    t: np.ndarray,
    f: np.ndarray,
    *,
    threshold: float = DEFAULT_THRESHOLD,
    min_separation: float = DEFAULT_MIN_SEPARATION,
    min_prominence: float = 0.0,
    min_dynamic: float = 0.0,
    travel_ratio: float = 0.0,
) -> tuple[Pulse, Pulse | None, Pulse | None]:
    """(incident, PSW, SSW) in a force history ``f(t)`` (rules 1-3 of :mod:`granwave.metrics.rules`).

    ``min_dynamic`` [N]: the dynamic force an incident wave must exceed; ``travel_ratio``: the
    earliest reflection over the incident time (0: none; only for a record starting at the impact).
    Raises :class:`NoWaveError` (a ValueError) saying why when there is no incident wave.
    """
    out = np.empty(6)
    status = R.find_pulses(np.ascontiguousarray(t, dtype=float),
                           np.ascontiguousarray(f, dtype=float), float(threshold),
                           float(min_separation), float(min_prominence), float(min_dynamic),
                           float(travel_ratio), out)
    if status != R.OK:
        raise NoWaveError(R.STATUS_TEXT[status])

    def pulse(k: int) -> Pulse | None:
        return None if math.isnan(out[k]) else Pulse(float(out[k]), float(out[k + 1]))

    return pulse(R.INC_TIME), pulse(R.PSW_TIME), pulse(R.SSW_TIME)  # type: ignore[return-value]


def _refined(t: np.ndarray, g: np.ndarray, i: int) -> Pulse:
    out = np.empty(2)
    R._refine(t, g, i, out, 0)
    return Pulse(float(out[0]), float(out[1]))


def find_waves(
    t: np.ndarray,
    s: np.ndarray,
    kind: str = "force",
    *,
    threshold: float = DEFAULT_THRESHOLD,
    min_separation: float = DEFAULT_MIN_SEPARATION,
    min_prominence: float = 0.0,
    min_dynamic: float = 0.0,
    travel_ratio: float = 0.0,
) -> tuple[Pulse, Pulse | None, Pulse | None]:
    """(incident, PSW, SSW) in the signal ``s(t)`` of a sensor of ``kind`` (:mod:`granwave.sensors`).

    ``force`` and ``base-force``: :func:`find_pulses`. ``velocity`` and ``acceleration``: the
    incident wave as there (rule 1 on ``s``); the reflected waves, which move the bead toward the
    striker, are the peaks of ``-s`` (rules 2-3 on ``-s``: prominence, height above ``-s[0]``
    and earliest time as for a force), reported with their heights in ``-s`` (magnitudes when
    ``s[0] = 0``). For ``acceleration`` they are searched after the incident wave's own
    deceleration lobe (from where ``s`` first falls below ``s[0]`` to where it comes back), and
    their prominence must also be ``ACCELERATION_RELATIVE`` of the largest such peak's.
    """
    from granwave.sensors import SIGNED_KINDS, check_kind

    check_kind(kind)
    kw = {"min_prominence": min_prominence, "min_dynamic": min_dynamic,
          "travel_ratio": travel_ratio}
    if kind not in SIGNED_KINDS:
        return find_pulses(t, s, threshold=threshold, min_separation=min_separation, **kw)
    t = np.ascontiguousarray(t, dtype=float)
    s = np.ascontiguousarray(s, dtype=float)
    inc, _, _ = find_pulses(t, s, threshold=math.inf, min_separation=min_separation, **kw)
    t_min = inc.time + max(min_separation, travel_ratio * inc.time)
    if kind == "acceleration":
        i = int(np.searchsorted(t, inc.time))
        below = np.flatnonzero(s[i:] < s[0])
        if below.size:
            j = i + int(below[0])
            back = np.flatnonzero(s[j:] >= s[0])
            t_min = max(t_min, float(t[j + int(back[0])]) if back.size else math.inf)
    g = -s
    p_min = max(threshold * abs(inc.peak - s[0]), min_prominence)
    cand = [(int(p), R.prominence(g, p)) for p in R.local_maxima(g)
            if t[p] >= t_min and g[p] - g[0] >= p_min]
    cand = [(p, q) for p, q in cand if q >= p_min]
    if kind == "acceleration" and cand:  # (a derivative: a dispersive tail's ripples are
        # amplified; the fronts of the reflected waves stand well above them)
        top = max(q for _, q in cand)
        cand = [(p, q) for p, q in cand if q >= ACCELERATION_RELATIVE * top]
    found: list[Pulse | None] = [_refined(t, g, p) for p, _ in cand[:2]]
    found += [None] * (2 - len(found))
    return inc, found[0], found[1]


def _sensor(result: xr.Dataset, sensor: int | None) -> int:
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
        The signal to read (:mod:`granwave.sensors`; default the run's ``sensor_kind``, else
        ``force``); peaks are in its unit and detected as :func:`find_waves` says.
    """
    from granwave import sensors as S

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


def contact_interval(t: np.ndarray, f: np.ndarray, static_load: float,
                     level: float = DEFAULT_CONTACT_LEVEL) -> tuple[float, float]:
    """Start and end [s] of the first dynamic pulse of a medium force history ``f(t)``.

    From where the force first exceeds the static load by ``level`` times its largest dynamic
    value to where it first falls back to that level (rule 4 of :mod:`granwave.metrics.rules`).
    """
    out = np.empty(2)
    R.first_pulse(np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(f, dtype=float),
                  float(static_load), float(level), out)
    return float(out[0]), float(out[1])


def wall_contact_interval(result: xr.Dataset, level: float = DEFAULT_CONTACT_LEVEL) -> tuple[float, float]:
    """Start and end [s] of the first dynamic contact of the last bead on the medium.

    Under gravity the last bead never leaves the medium (the chain's weight keeps it pressed), so
    the contact of Fig. 5 is the first dynamic pulse of the medium force above the static load
    (:func:`contact_interval`).
    """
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
    return float(result.attrs["max_medium_overlap_m"])


def _every_bead(result: xr.Dataset) -> bool:
    beads = result.bead.values
    return beads.size == int(beads.max()) + 1


def _bead_extremes(result: xr.Dataset) -> tuple[float | None, float, float | None]:
    """(any bead toward the medium, the last bead, any bead away), None where not every bead was
    recorded (``record="sensors"``: the largest of a few beads is not the chain's)."""
    u = result.displacement.values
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
    return float(R.largest_change(np.ascontiguousarray(result.medium_displacement.values)))


def restitution(result: xr.Dataset) -> float | None:
    """Separation over impact velocity of the striker (the single-ball test, 0 beads).

    None if the sphere has not left the medium within the record.
    """
    return R.restitution(result.time.values, result.displacement.sel(bead=0).values,
                         result.velocity.sel(bead=0).values, result.medium_displacement.values,
                         float(result.attrs["impact_velocity_m_per_s"]))


def run_metrics(result: xr.Dataset) -> dict:
    """The metrics of a run that do not depend on a sensor (:data:`granwave.metrics.RUN_METRICS`)."""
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
    (default the run's; for velocity the ``*_peak_N`` values are in m/s)."""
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
    the run's, :mod:`granwave.sensors`; the keys keep their names, ``sensor_kind`` and
    ``sensor_unit`` say what the peaks are).
    """
    if not isinstance(result, xr.Dataset) or "bead" not in result.coords:
        raise InputError("summary needs a granwave result (a Dataset from granwave.simulate or "
                         "granwave.open_result)")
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
    from granwave.sensors import SIGNALS, check_kind, run_kind

    kind = check_kind(run_kind(result) if sensor_kind is None else sensor_kind)
    s = _sensor(result, sensor)
    out = {"sensor": s, **wave_metrics(result, s, sensor_kind=kind), **run_metrics(result),
           **_stats(result)}
    if kind != "force":  # (a force's summary keeps its keys of old)
        out.update(sensor_kind=kind, sensor_unit=SIGNALS[kind][0])
    if all_sensors:
        out["sensors"] = {str(k): wave_metrics(result, k, sensor_kind=kind) for k in recorded}
    return out
