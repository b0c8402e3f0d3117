"""Analysis of a run: incident, primary (PSW) and secondary (SSW) reflected waves, contact times.

Detection rule (documented in the README):

1. The *incident* wave is the first peak of the sensor force whose height is at least half the
   largest force of the record.
2. Later peaks count as *reflected solitary waves* when their topographic prominence is at least
   ``threshold`` (default 5 %) of the incident peak and they come at least ``min_separation`` after
   the incident peak. The first is the PSW, the second the SSW.
3. Peak times are refined by a parabola through the sampled maximum and its two neighbours.
4. An SSW that does not pass the threshold is *absent* (``None``), never a noise ripple.

Time of flight = reflected peak time - incident peak time (Fig. 3); amplitude ratio = reflected
peak / incident peak.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr
from scipy.signal import find_peaks

DEFAULT_THRESHOLD = 0.05
DEFAULT_MIN_SEPARATION = 20e-6  # [s]
DEFAULT_CONTACT_LEVEL = 0.05
#: the errors of :func:`find_pulses` (shared with the compiled batch metrics)
NON_FINITE_FORCE = "sensor force contains non-finite values"
NO_PULSE = "no compressive pulse at the sensor"
NOT_PEAKED = "the incident wave has not peaked at the sensor within the record: lengthen t_end"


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


def _refine(t: np.ndarray, f: np.ndarray, i: int) -> Pulse:
    if 0 < i < len(f) - 1:
        y0, y1, y2 = f[i - 1], f[i], f[i + 1]
        den = y0 - 2 * y1 + y2
        if den < 0:
            x = 0.5 * (y0 - y2) / den
            h = t[i + 1] - t[i]
            return Pulse(float(t[i] + x * h), float(y1 - 0.25 * (y0 - y2) * x))
    return Pulse(float(t[i]), float(f[i]))


def find_pulses(
    t: np.ndarray,
    f: np.ndarray,
    *,
    threshold: float = DEFAULT_THRESHOLD,
    min_separation: float = DEFAULT_MIN_SEPARATION,
) -> tuple[Pulse, Pulse | None, Pulse | None]:
    """(incident, PSW, SSW) in a force history ``f(t)`` by the rule of this module's docstring."""
    if not np.all(np.isfinite(f)):
        raise ValueError(NON_FINITE_FORCE)
    fmax = float(f.max())
    if fmax <= 0:
        raise ValueError(NO_PULSE)
    peaks, _ = find_peaks(f, height=0.5 * fmax)
    if not len(peaks):
        raise ValueError(NOT_PEAKED)
    i_inc = int(peaks[0])
    incident = _refine(t, f, i_inc)
    cand, _ = find_peaks(f, prominence=threshold * incident.peak)
    later = [int(i) for i in cand if t[i] >= incident.time + min_separation]
    psw = _refine(t, f, later[0]) if later else None
    ssw = _refine(t, f, later[1]) if len(later) > 1 else None
    return incident, psw, ssw


def detect_waves(
    result: xr.Dataset,
    sensor: int | None = None,
    *,
    threshold: float = DEFAULT_THRESHOLD,
    min_separation: float = DEFAULT_MIN_SEPARATION,
) -> WaveDetection:
    """Find the incident wave, PSW and SSW in the force history of ``sensor``.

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
    """
    if sensor is None:
        sensor = int(result.sensor.values[0])
    if sensor not in result.sensor.values:
        raise ValueError(
            f"sensor {sensor} was not recorded; recorded sensors: {list(result.sensor.values)}"
        )
    f = result.sensor_force.sel(sensor=sensor).values
    incident, psw, ssw = find_pulses(result.time.values, f, threshold=threshold,
                                     min_separation=min_separation)
    return WaveDetection(sensor, incident, psw, ssw)


def time_of_flight(result: xr.Dataset, sensor: int | None = None, wave: str = "psw") -> float | None:
    """Reflected (``"psw"`` or ``"ssw"``) minus incident peak time at ``sensor`` [s]."""
    d = detect_waves(result, sensor)
    return d.psw_time_of_flight if wave == "psw" else d.ssw_time_of_flight


def amplitude_ratio(result: xr.Dataset, sensor: int | None = None, wave: str = "psw") -> float | None:
    """Reflected peak / incident peak at ``sensor`` (A_ref / A_in of Fig. 3)."""
    d = detect_waves(result, sensor)
    return d.psw_amplitude_ratio if wave == "psw" else d.ssw_amplitude_ratio


def contact_interval(t: np.ndarray, f: np.ndarray, static_load: float,
                     level: float = DEFAULT_CONTACT_LEVEL) -> tuple[float, float]:
    """Start and end [s] of the main dynamic pulse of a medium force history ``f(t)``.

    The pulse is the interval around the largest force during which the force exceeds the static
    load by more than ``level`` times the pulse's dynamic peak (also without gravity: the solitary
    wave's precursor, nanonewtons long before the impact, is not contact). Crossings are
    interpolated linearly between samples.
    """
    dyn = f - static_load
    ipk = int(np.argmax(dyn))
    thr = level * dyn[ipk]
    below = np.flatnonzero(dyn <= thr)
    before = below[below < ipk]
    after = below[below > ipk]
    i0 = int(before[-1]) + 1 if before.size else 0  # first sample of the pulse
    i1 = int(after[0]) - 1 if after.size else len(f) - 1  # last sample of the pulse

    def cross(a: int, b: int) -> float:
        ya, yb = dyn[a] - thr, dyn[b] - thr
        return float(t[a] + (t[b] - t[a]) * ya / (ya - yb)) if ya != yb else float(t[a])

    start = cross(i0 - 1, i0) if i0 > 0 else float(t[0])
    end = cross(i1, i1 + 1) if i1 < len(f) - 1 else float(t[-1])
    return start, end


def wall_contact_interval(result: xr.Dataset, level: float = DEFAULT_CONTACT_LEVEL) -> tuple[float, float]:
    """Start and end [s] of the first dynamic contact of the last bead on the medium.

    Under gravity the last bead never leaves the medium (the chain's weight keeps it pressed), so
    the "contact" of Fig. 5 is the main dynamic pulse of the medium force, measured where it exceeds
    the static load by ``level`` (5 %) of its dynamic peak; the weak tail that follows (the chain
    settling, a few % of the peak) is excluded. See :func:`contact_interval`.
    """
    f = result.medium_force.values
    f_static = float(result.attrs.get("static_medium_load_N", f[0]))
    return contact_interval(result.time.values, f, f_static, level)


def wall_contact_time(result: xr.Dataset) -> float:
    """Duration of the first contact between the last bead and the medium [s] (Fig. 5)."""
    a, b = wall_contact_interval(result)
    return b - a


def max_wall_penetration(result: xr.Dataset) -> float:
    """Largest overlap of the last bead and the medium top [m] (tracked at every step)."""
    return float(result.attrs["max_medium_overlap_m"])


def max_bead_displacement(result: xr.Dataset) -> float:
    """Largest displacement of any recorded bead (striker excluded) from its initial position [m]."""
    u = result.displacement.sel(bead=result.bead > 0)
    return float(np.abs(u - u.isel(time=0)).max()) if u.sizes["bead"] else 0.0


def max_medium_displacement(result: xr.Dataset) -> float:
    """Largest displacement of the medium top from its initial (static) position [m]."""
    m = result.medium_displacement.values
    return float(np.max(np.abs(m - m[0])))


def summary(result: xr.Dataset, sensor: int | None = None) -> dict:
    """The standard scalar metrics of a run, as plain Python numbers (None where absent)."""
    d = detect_waves(result, sensor)
    return {
        "sensor": d.sensor,
        "incident_peak_N": d.incident.peak,
        "incident_time_s": d.incident.time,
        "psw_peak_N": None if d.psw is None else d.psw.peak,
        "psw_tof_s": d.psw_time_of_flight,
        "psw_ratio": d.psw_amplitude_ratio,
        "ssw_peak_N": None if d.ssw is None else d.ssw.peak,
        "ssw_tof_s": d.ssw_time_of_flight,
        "ssw_ratio": d.ssw_amplitude_ratio,
        "wall_contact_time_s": wall_contact_time(result),
        "max_wall_penetration_m": max_wall_penetration(result),
        "max_bead_displacement_m": max_bead_displacement(result),
        "max_medium_displacement_m": max_medium_displacement(result),
        "energy_balance_error": float(result.attrs["energy_balance_error"]),
        "dt_s": float(result.attrs["dt_s"]),
        "steps": int(result.attrs["steps"]),
        "wall_time_s": float(result.attrs["wall_time_s"]),
    }
