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
from granwave.model.sensors import QUANTITIES, SENSOR_KINDS, SIGNALS, SIGNED_KINDS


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

#: the wave metrics in the unit of the sensor's signal: (the force name, the long name of another
#: kind's, "{q}" its quantity, "{m}" / "{s}" the note of a kind whose reflected waves are negative
#: pulses)
_SIGNAL_TABLE = (
    ("incident_peak_N", "incident wave peak {q} at the sensor"),
    ("psw_peak_N", "primary reflected solitary wave (PSW) peak {q}{m}"),
    ("ssw_peak_N", "secondary reflected solitary wave (SSW) peak {q} ({s}absent: no SSW)"),
    ("sensor_preload_N", "sensor {q} at t = 0 (0 from rest; peaks minus it are the dynamic "
                         "amplitudes)"),
)
_SIGNED_NOTE = "its magnitude: the reflected waves move the bead toward the striker"


def unit_suffix(unit: str) -> str:
    """The suffix a metric name carries for ``unit``: ``N``, ``m_per_s``, ``m_per_s2``."""
    return unit.replace("/", "_per_").replace("^", "")


def _kind_name(force_name: str, kind: str) -> str:
    return f"{force_name.removesuffix('_N')}_{unit_suffix(SIGNALS[kind][0])}"


#: the metrics of each sensor kind whose signal is not in N, derived from the force's rows
_KIND_ROWS = {(force, kind): Metric(_kind_name(force, kind), SIGNALS[kind][0],
                                    text.format(q=QUANTITIES[kind],
                                                m=f" ({_SIGNED_NOTE})" if kind in SIGNED_KINDS else "",
                                                s=f"{_SIGNED_NOTE}; " if kind in SIGNED_KINDS else ""))
              for kind in SENSOR_KINDS if SIGNALS[kind][0] != "N" for force, text in _SIGNAL_TABLE}

#: every metric by name
METRICS: dict[str, Metric] = {
    **{n: Metric(n, u, d) for n, u, d in _TABLE},
    **{m.name: m for m in _KIND_ROWS.values()},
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
#: the metrics in the unit of the sensor's signal, by their force names
SIGNAL_METRICS = tuple(n for n, _ in _SIGNAL_TABLE)
#: the force name of each such metric of any kind
_FORCE_NAMES = {**{n: n for n in SIGNAL_METRICS},
                **{m.name: force for (force, _), m in _KIND_ROWS.items()}}


def kind_metric(name: str, kind: str) -> str:
    """The name of the metric ``name`` (a force name, ``psw_peak_N``) for a sensor of ``kind``:
    the same name where its signal is in N (force, base-force), else the name in the kind's unit
    (``psw_peak_m_per_s`` for velocity); a metric that is no peak keeps its name."""
    return _KIND_ROWS[name, kind].name if (name, kind) in _KIND_ROWS else name


def kind_metrics(names, kind: str) -> tuple[str, ...]:
    """``names`` (force names) as a sensor of ``kind`` gives them (:func:`kind_metric`)."""
    return tuple(kind_metric(n, kind) for n in names)


def scalar_metrics(kind: str = "force") -> tuple[str, ...]:
    """What a batch or a sweep stores per point of runs whose sensors are of ``kind``
    (:data:`SCALAR_METRICS` with the peaks and the preload in the kind's unit)."""
    return kind_metrics(SCALAR_METRICS, kind)


def metric_kinds(name: str) -> tuple[str, ...]:
    """The sensor kinds whose runs have the metric ``name`` (every kind for one that is no peak
    or preload)."""
    force = _FORCE_NAMES.get(name)
    return tuple(k for k in SENSOR_KINDS if force is None or kind_metric(force, k) == name)


def check_kind_metric(name: str, kinds, where: str) -> str:
    """``name`` if runs of every sensor kind in ``kinds`` have it, else an :class:`InputError`
    naming ``where`` (``outputs[0]``), the kind that lacks it and the name it has there."""
    for kind in kinds:
        if kind not in metric_kinds(name):
            raise InputError(f"{where}: {name} is in {METRICS[name].unit}, but sensor_kind "
                             f"{kind!r} measures {QUANTITIES[kind]} [{SIGNALS[kind][0]}]: give "
                             f"{kind_metric(_FORCE_NAMES[name], kind)}")
    return name


def dynamic_ratio(metrics: dict, wave: str = "psw") -> float | None:
    """The amplitude ratio of dynamic signals (peaks minus the sensor preload), as an AC-coupled
    sensor measures it, from a metrics dict (of any sensor kind); None where the wave is absent."""
    kind = next((k for k in SENSOR_KINDS if kind_metric("incident_peak_N", k) in metrics), "force")
    peak = metrics.get(kind_metric(f"{wave}_peak_N", kind))
    inc = metrics.get(kind_metric("incident_peak_N", kind))
    pre = metrics.get(kind_metric("sensor_preload_N", kind)) or 0.0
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


__all__ = ["ALL_BEAD_METRICS", "HISTORY_OUTPUTS", "METRICS", "Metric", "RUN_METRICS", "SCALAR_METRICS",
           "SIGNAL_METRICS", "STAT_METRICS", "WAVE_METRICS", "check_kind_metric", "dynamic_ratio", "kind_metric",
           "kind_metrics", "metric", "metric_kinds", "scalar_metrics", "unit_suffix"]
