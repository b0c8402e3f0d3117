"""Wave detection on arrays: the incident wave, the PSW and the SSW of a sensor's signal.

The rules of :mod:`granwave.metrics.rules` applied to one signal ``s(t)``, for every sensor kind;
:mod:`granwave.analysis` applies them to results, the batch path of sweeps to raw arrays, so both
give the same numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from granwave.core.errors import InputError
from granwave.metrics import kind_metric
from granwave.metrics import rules as R
from granwave.metrics.rules import DEFAULT_CONTACT_LEVEL, DEFAULT_MIN_SEPARATION, DEFAULT_THRESHOLD
from granwave.model.sensors import SIGNED_KINDS, check_kind

__all__ = ["ACCELERATION_RELATIVE", "NoWaveError", "Pulse", "WaveDetection", "contact_interval",
           "find_pulses", "find_waves"]


#: for an acceleration signal a reflected peak must also reach this fraction of the prominence
#: of the largest reflected candidate (the ripples of a dispersive tail do not)
ACCELERATION_RELATIVE = 0.25


class NoWaveError(InputError):
    """No solitary wave could be detected at a sensor (the reason is the message)."""


@dataclass(frozen=True)
class Pulse:
    """A pulse at a sensor: peak time [s] and peak height (in the unit of the sensor's signal)."""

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
    #: the signal's sensor kind (:mod:`granwave.results.sensors`); for velocity and acceleration the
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
        """The wave metrics (:data:`granwave.metrics.WAVE_METRICS`, the peaks and the preload named
        in the unit of the sensor's kind: :func:`granwave.metrics.kind_metric`), None where absent."""
        def get(p: Pulse | None, attr: str):
            return None if p is None else getattr(p, attr)

        k = self.sensor_kind
        return {
            kind_metric("incident_peak_N", k): self.incident.peak, "incident_time_s": self.incident.time,
            kind_metric("psw_peak_N", k): get(self.psw, "peak"), "psw_time_s": get(self.psw, "time"),
            "psw_tof_s": self.psw_time_of_flight, "psw_ratio": self.psw_amplitude_ratio,
            kind_metric("ssw_peak_N", k): get(self.ssw, "peak"), "ssw_time_s": get(self.ssw, "time"),
            "ssw_tof_s": self.ssw_time_of_flight, "ssw_ratio": self.ssw_amplitude_ratio,
            kind_metric("sensor_preload_N", k): self.preload,
        }


def find_pulses(
    t: np.ndarray,
    f: np.ndarray,
    *,
    threshold: float = DEFAULT_THRESHOLD, min_separation: float = DEFAULT_MIN_SEPARATION,
    min_prominence: float = 0.0, min_dynamic: float = 0.0, travel_ratio: float = 0.0,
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
    threshold: float = DEFAULT_THRESHOLD, min_separation: float = DEFAULT_MIN_SEPARATION,
    min_prominence: float = 0.0, min_dynamic: float = 0.0, travel_ratio: float = 0.0,
) -> tuple[Pulse, Pulse | None, Pulse | None]:
    """(incident, PSW, SSW) in the signal ``s(t)`` of a sensor of ``kind`` (:mod:`granwave.results.sensors`).

    ``force`` and ``base-force``: :func:`find_pulses`. ``velocity`` and ``acceleration``: the
    incident wave as there (rule 1 on ``s``); the reflected waves, which move the bead toward the
    striker, are the peaks of ``-s`` (rules 2-3 on ``-s``: prominence, height above ``-s[0]``
    and earliest time as for a force), reported with their heights in ``-s`` (magnitudes when
    ``s[0] = 0``). For ``acceleration`` they are searched after the incident wave's own
    deceleration lobe (from where ``s`` first falls below ``s[0]`` to where it comes back), and
    their prominence must also be ``ACCELERATION_RELATIVE`` of the largest such peak's.
    """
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
