"""Fig. 3: force at the 7th bead against a stainless steel and a PTFE wall (Sec. V.A).

The striker launches the same incident solitary wave in both cases; the soft PTFE wall delays the
primary reflected wave (PSW) and gives a secondary one (SSW), the hard steel wall a single strong
PSW. The time of flight (TOF) is the delay between the incident and the reflected peak at the
sensor, the amplitude ratio A_ref / A_in their force ratio.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import xarray as xr

from granwave.analysis import theory
from granwave.metrics import WAVE_METRICS
from granwave.model.materials import get_material
from granwave.model.media import Wall
from granwave.solver.simulate import simulate
from granwave.study.studies import _common as C

NAME = "fig3"
TITLE = "Fig. 3: sensor-7 force histories against steel and PTFE walls"
WALLS = ("steel_440c", "ptfe")


def run(
    walls: Sequence[str] = WALLS,
    *,
    setup: C.StudySetup | None = None, quick: bool = False, **keywords,  # (every study's: studies/__init__)
) -> xr.Dataset:
    """Simulate the chain on each wall and detect the incident, PSW and SSW at the sensor.

    Parameters
    ----------
    walls : sequence of str
        Wall materials (semi-infinite walls with their Table 2 damping); default steel and PTFE.
    setup : StudySetup, optional
        Chain, striker, sensor, t_end, run options, progress (default: the paper's 20-bead 440C
        chain, 1 cm drop, sensor 7, 1.5 ms; :class:`granwave.study.studies.StudySetup`).
    quick : bool
        Unused (the study is two runs already); accepted for a uniform interface.
    **keywords
        Set-up fields replacing those of ``setup`` (``chain=``, ``striker=``, ``sensor=``,
        ``t_end=``, ``progress=``) and :class:`granwave.RunOptions` fields (``gravity=0``,
        ``clip=False``, ``method="verlet"``, ...) added to its options.

    Returns
    -------
    xarray.Dataset
        ``sensor_force(wall, time)`` and per wall the wave metrics of
        :data:`granwave.metrics.WAVE_METRICS` plus ``psw_tof_eq10_s`` (Eq. 10).
    """
    del quick
    setup = C.study_setup(setup, **keywords)
    chain, striker = setup.models()
    sensor = setup.sensor
    opts = setup.run_options(sensors=(sensor,), record="sensors")
    walls = tuple(get_material(w).name for w in walls)
    forces, rows, eq10 = [], [], []
    time = None
    for w in setup.iterate(walls, "fig3 walls"):
        medium = Wall(w)
        ds = simulate(chain, medium, striker, opts)
        time = ds.time.values
        forces.append(ds.sensor_force.sel(sensor=sensor).values)
        rows.append(C.wave_values(ds, sensor))
        eq10.append(theory.psw_time_of_flight(chain, medium, striker, sensor))
    data = {
        "sensor_force": C.var(("wall", "time"), np.array(forces), "N",
                              f"force at bead {sensor} (mean of its two contacts)"),
        "psw_tof_eq10_s": C.var(("wall",), eq10, "s", "PSW time of flight of Eq. (10)"),
        **C.metric_vars(("wall",), rows),
    }
    coords = {"wall": ("wall", list(walls)),
              "time": ("time", time, {"units": "s", "long_name": "time since the striker impact"})}
    config = C.base_config(setup, chain, striker, opts, sensor=sensor, walls=list(walls))
    return C.study_dataset(NAME, TITLE, data, coords, config=config, attrs={"sensor": sensor})


def metrics(ds: xr.Dataset) -> dict:
    """The quantities compared with the paper (keys of ``paper_values.toml``)."""
    out: dict = {}
    for w in ds.wall.values:
        for key in WAVE_METRICS:
            out[f"{w}.{key}"] = C.sel_value(ds, key, wall=w)
        out[f"{w}.has_ssw"] = bool(np.isfinite(C.sel_value(ds, "ssw_tof_s", wall=w)))
    walls = set(ds.wall.values)
    if {"steel_440c", "ptfe"} <= walls:
        s = {k: C.sel_value(ds, k, wall="steel_440c") for k in ("psw_tof_s", "incident_peak_N")}
        p = {k: C.sel_value(ds, k, wall="ptfe") for k in ("psw_tof_s", "incident_peak_N")}
        out["ptfe_psw_later"] = bool(p["psw_tof_s"] > s["psw_tof_s"])
        out["tof_ratio_ptfe_steel"] = p["psw_tof_s"] / s["psw_tof_s"]
        out["incident_identical"] = bool(
            abs(p["incident_peak_N"] / s["incident_peak_N"] - 1.0) < 1e-3)
    return out


def plot(ds: xr.Dataset):
    """Fig. 3: one panel per wall, incident / PSW / SSW marked, TOF and ratio annotated."""
    plt = C.plt()
    walls = list(ds.wall.values)
    fig, axes = plt.subplots(len(walls), 1, figsize=(7.5, 2.9 * len(walls)), sharex=True,
                             constrained_layout=True, squeeze=False)
    t_ms = ds.time.values * 1e3
    sensor = int(ds.attrs.get("sensor", C.SENSOR))
    for ax, w, letter in zip(axes[:, 0], walls, "abcdefgh", strict=False):
        f = ds.sensor_force.sel(wall=w).values
        ax.plot(t_ms, f, color="k", lw=1.0)
        m = {k: C.sel_value(ds, k, wall=w) for k in WAVE_METRICS}
        for label, tk, pk, color in (("incident", "incident_time_s", "incident_peak_N", "tab:blue"),
                                     ("PSW", "psw_time_s", "psw_peak_N", "tab:red"),
                                     ("SSW", "ssw_time_s", "ssw_peak_N", "tab:green")):
            if np.isfinite(m[tk]):
                ax.plot(m[tk] * 1e3, m[pk], "o", color=color, label=f"{label}: {m[pk]:.1f} N")
        text = []
        if np.isfinite(m["psw_tof_s"]):
            y = m["psw_peak_N"] * 1.12
            ax.annotate("", xy=(m["psw_time_s"] * 1e3, y), xytext=(m["incident_time_s"] * 1e3, y),
                        arrowprops={"arrowstyle": "<->", "color": "tab:red"})
            text.append(f"PSW: TOF = {m['psw_tof_s'] * 1e3:.3f} ms, "
                        f"A_ref/A_in = {m['psw_ratio']:.3f}")
        text.append("SSW: absent" if not np.isfinite(m["ssw_tof_s"]) else
                    f"SSW: TOF = {m['ssw_tof_s'] * 1e3:.3f} ms, "
                    f"A_ref/A_in = {m['ssw_ratio']:.3f}")
        ax.text(0.98, 0.93, "\n".join(text), transform=ax.transAxes, ha="right", va="top",
                fontsize=8)
        ax.set_title(f"({letter}) {w} wall", fontsize=10, loc="left")
        ax.set_ylabel(f"force at bead {sensor} [N]")
        ax.legend(loc="center right", fontsize=8)
        ax.set_ylim(bottom=min(0.0, float(np.min(f))) - 1.0, top=1.3 * float(np.max(f)))
    axes[-1, 0].set_xlabel("time since impact [ms]")
    fig.suptitle("Fig. 3 (granwave): solitary wave at bead 7, steel vs PTFE wall", fontsize=11)
    return fig
