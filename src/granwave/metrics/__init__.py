"""The names, units and meanings of every quantity granwave measures, and the rules that detect them.

One vocabulary for the API, the command line's JSON, the sweep stores, the studies and the plots:
:data:`METRICS` maps a name to its :class:`Metric` (unit, long name, scalar or history). The
detection rules (incident wave, PSW, SSW, the first dynamic wall contact, displacements) live in
:mod:`granwave.metrics.rules`, compiled once and used by :mod:`granwave.analysis` on datasets and by
the batch path of sweeps on raw arrays, so that both give the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

from granwave.core.errors import InputError


@dataclass(frozen=True)
class Metric:
    """One measured quantity: name (with its unit suffix), SI unit, long name, kind."""

    name: str
    unit: str
    long_name: str
    kind: str = "scalar"  # "scalar" | "history"

    @property
    def attrs(self) -> dict[str, str]:
        """CF-style attributes of a variable holding this metric."""
        return {"units": self.unit, "long_name": self.long_name}


_TABLE = (
    ("incident_peak_N", "N", "incident wave peak force at the sensor"),
    ("incident_time_s", "s", "incident wave peak time at the sensor"),
    ("psw_peak_N", "N", "primary reflected solitary wave (PSW) peak force"),
    ("psw_time_s", "s", "PSW peak time"),
    ("psw_tof_s", "s", "PSW time of flight (PSW minus incident peak time, Fig. 3)"),
    ("psw_ratio", "1", "PSW amplitude ratio (PSW / incident peak)"),
    ("ssw_peak_N", "N", "secondary reflected solitary wave (SSW) peak force (absent: no SSW)"),
    ("ssw_time_s", "s", "SSW peak time (absent: no SSW)"),
    ("ssw_tof_s", "s", "SSW time of flight (absent: no SSW)"),
    ("ssw_ratio", "1", "SSW amplitude ratio (absent: no SSW)"),
    ("sensor_preload_N", "N", "sensor force at t = 0: the static preload, which an AC-coupled "
                              "sensor does not see (peaks minus it are the dynamic amplitudes)"),
    ("wall_contact_time_s", "s", "duration of the first dynamic pulse of the medium force"),
    ("max_wall_penetration_m", "m", "largest overlap of the last bead and the medium "
                                    "(static part included)"),
    ("max_last_bead_displacement_m", "m", "largest displacement of the last bead toward the "
                                          "medium from rest (Fig. 5)"),
    ("max_bead_displacement_m", "m", "largest displacement of any bead toward the medium from "
                                     "rest"),
    ("max_bead_rebound_m", "m", "largest displacement of any bead away from the medium from rest"),
    ("max_medium_displacement_m", "m", "largest displacement of the medium top from rest"),
    ("restitution", "1", "separation over impact velocity of a single sphere (0 beads)"),
    ("energy_balance_error", "1", "energy balance error / impact energy"),
    ("dt_s", "s", "time step (the largest, where the step follows the contacts)"),
    ("steps", "1", "number of time steps"),
    ("wall_time_s", "s", "integration time (compilation excluded)"),
)
_HISTORIES = (
    ("sensor_force", "N", "sensor force history"),
    ("medium_force", "N", "force of the last bead on the medium"),
)

#: every metric by name
METRICS: dict[str, Metric] = {
    **{n: Metric(n, u, d) for n, u, d in _TABLE},
    **{n: Metric(n, u, d, "history") for n, u, d in _HISTORIES},
}
#: the wave metrics of one sensor (incident, PSW, SSW)
WAVE_METRICS = ("incident_peak_N", "incident_time_s", "psw_peak_N", "psw_time_s", "psw_tof_s",
                "psw_ratio", "ssw_peak_N", "ssw_time_s", "ssw_tof_s", "ssw_ratio",
                "sensor_preload_N")
#: the scalars of a run that does not depend on a sensor
RUN_METRICS = ("wall_contact_time_s", "max_wall_penetration_m", "max_last_bead_displacement_m",
               "max_bead_displacement_m", "max_bead_rebound_m", "max_medium_displacement_m")
#: statistics of the integration
STAT_METRICS = ("energy_balance_error", "dt_s", "steps")
#: metrics over every bead: not in sweeps, which record only the sensors and the last bead
ALL_BEAD_METRICS = ("max_bead_displacement_m", "max_bead_rebound_m")
#: what a batch or a sweep can store per point (scalars, NaN where absent)
SCALAR_METRICS = WAVE_METRICS + tuple(m for m in RUN_METRICS if m not in ALL_BEAD_METRICS) \
    + STAT_METRICS + ("restitution",)
#: arrays over time a sweep can store
HISTORY_OUTPUTS = tuple(n for n, _, _ in _HISTORIES)


def dynamic_ratio(metrics: dict, wave: str = "psw") -> float | None:
    """The amplitude ratio of dynamic forces (peaks minus the sensor preload), as an AC-coupled
    piezo measures it, from a metrics dict; None where the wave is absent."""
    peak, inc = metrics.get(f"{wave}_peak_N"), metrics.get("incident_peak_N")
    pre = metrics.get("sensor_preload_N") or 0.0
    if peak is None or inc is None or inc == pre:
        return None
    return (peak - pre) / (inc - pre)


def metric(name: str) -> Metric:
    """The :class:`Metric` called ``name`` (an error lists the known ones)."""
    try:
        return METRICS[name]
    except KeyError:
        import difflib  # (only for the message of an unknown name)

        close = difflib.get_close_matches(name, list(METRICS), n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise InputError(f"unknown metric {name!r}{hint}; known: {', '.join(METRICS)}") from None


__all__ = ["ALL_BEAD_METRICS", "HISTORY_OUTPUTS", "dynamic_ratio", "METRICS", "Metric", "RUN_METRICS", "SCALAR_METRICS",
           "STAT_METRICS", "WAVE_METRICS", "metric"]
