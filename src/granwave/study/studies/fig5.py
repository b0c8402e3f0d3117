"""Fig. 5: displacement of the striker and of every bead against a steel and a PTFE wall (Sec. V.A).

Marked per wall: the last bead's largest displacement into the wall (its "penetration"; the wall
is immovable, so this is the dynamic part of the bead-wall overlap), the wall contact time
(:func:`granwave.analysis.wall_contact_time`) and the collisions of the last bead with its
neighbour after the wall impact, i.e. the closings of contact N (beads N-1 and N) after it has
opened (:func:`granwave.study.studies._common.collisions`). On steel the contact never opens (one strong
collision); on PTFE the first and second collisions launch the PSW and the SSW.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import xarray as xr

from granwave.analysis import theory, wall_contact_interval
from granwave.metrics import RUN_METRICS
from granwave.model.materials import get_material
from granwave.model.media import Wall
from granwave.solver.simulate import simulate
from granwave.study.studies import _common as C

NAME = "fig5"
TITLE = "Fig. 5: displacement histories of the striker and the beads, steel and PTFE walls"
WALLS = ("steel_440c", "ptfe")
MAX_COLLISIONS = 6


def run(
    walls: Sequence[str] = WALLS,
    *,
    setup: C.StudySetup | None = None, quick: bool = False, **keywords,  # (every study's: studies/__init__)
) -> xr.Dataset:
    """Simulate the chain on each wall and extract penetration, contact time and collisions.

    Parameters
    ----------
    walls : sequence of str
        Wall materials (Table 2 damping); default steel and PTFE.
    setup, **keywords
        As in :func:`granwave.study.studies.fig3.run` (the sensor is unused: no sensor is recorded).

    Returns
    -------
    xarray.Dataset
        ``displacement(wall, time, bead)`` (bead 0: striker), ``medium_displacement(wall, time)``,
        ``last_contact_overlap(wall, time)``, per wall the run metrics of
        :data:`granwave.metrics.RUN_METRICS` (``max_last_bead_displacement_m``: the penetration of
        Fig. 5, ``max_wall_penetration_m``: overlap incl. the static part,
        ``wall_contact_time_s``, ...), ``wall_contact_start_s``, ``wall_contact_end_s``,
        ``n_collisions``, ``n_openings``, ``collision_time_s(wall, collision)`` (NaN-padded),
        ``wall_stiffness`` (A|_w, Eq. 1) and ``contact_time_eq7_s``.
    """
    del quick
    setup = C.study_setup(setup, **keywords)
    chain, striker = setup.models()
    if chain.n_beads < 2:
        raise ValueError("fig5 needs a chain of at least 2 beads")
    opts = setup.run_options(sensors=(), record="all")
    walls = tuple(get_material(w).name for w in walls)
    disp, top, overlap, rows = [], [], [], []
    time = beads = None
    for w in setup.iterate(walls, "fig5 walls"):
        medium = Wall(w)
        ds = simulate(chain, medium, striker, opts)
        time, beads = ds.time.values, ds.bead.values
        disp.append(ds.displacement.values)
        top.append(ds.medium_displacement.values)
        overlap.append(C.last_contact_overlap(ds))
        closings, openings, _ = C.collisions(ds)
        a, b = wall_contact_interval(ds)
        times = np.full(MAX_COLLISIONS, np.nan)
        times[: min(len(closings), MAX_COLLISIONS)] = closings[:MAX_COLLISIONS]
        rows.append({
            **C.run_values(ds),
            "wall_contact_start_s": a, "wall_contact_end_s": b,
            "n_collisions": len(closings), "n_openings": len(openings),
            "collision_time_s": times,
            "wall_stiffness": theory.wall_stiffness(chain, medium, striker),
            "contact_time_eq7_s": theory.contact_time(chain, medium, striker),
        })
    specs = {
        "wall_contact_start_s": ("s", "start of the first dynamic wall contact"),
        "wall_contact_end_s": ("s", "end of the first dynamic wall contact"),
        "n_collisions": ("1", "closings of contact N after the wall impact"),
        "n_openings": ("1", "openings of contact N after the wall impact"),
        "wall_stiffness": ("N/m^1.5", "A|_w of Eq. (1)"),
        "contact_time_eq7_s": ("s", "contact time of Eq. (7)"),
    }
    data = {
        "displacement": C.var(("wall", "time", "bead"), np.array(disp), "m",
                              "bead displacement from rest (bead 0: striker)"),
        "medium_displacement": C.var(("wall", "time"), np.array(top), "m",
                                     "displacement of the wall surface (0: immovable)"),
        "last_contact_overlap": C.var(("wall", "time"), np.array(overlap), "m",
                                      "overlap of contact N (beads N-1 and N); < 0 is a gap"),
        "collision_time_s": C.var(("wall", "collision"), np.array([r["collision_time_s"]
                                                                   for r in rows]), "s",
                                  "times at which contact N closes again after the wall impact"),
        **C.metric_vars(("wall",), rows, RUN_METRICS),
    }
    for key, (units, long_name) in specs.items():
        data[key] = C.var(("wall",), [r[key] for r in rows], units, long_name)
    coords = {
        "wall": ("wall", list(walls)),
        "time": ("time", time, {"units": "s", "long_name": "time since the striker impact"}),
        "bead": ("bead", beads, {"units": "1", "long_name": "bead index (0 = striker)"}),
        "collision": ("collision", np.arange(1, MAX_COLLISIONS + 1),
                      {"units": "1", "long_name": "collision number"}),
    }
    config = C.base_config(setup, chain, striker, opts, sensor=None, walls=list(walls))
    return C.study_dataset(NAME, TITLE, data, coords, config=config)


def metrics(ds: xr.Dataset) -> dict:
    """The quantities compared with the paper (keys of ``paper_values.toml``)."""
    out: dict = {}
    for w in ds.wall.values:
        for key in ("max_last_bead_displacement_m", "max_wall_penetration_m", "wall_contact_time_s",
                    "wall_stiffness"):
            out[f"{w}.{key}"] = C.sel_value(ds, key, wall=w)
        n = int(ds.n_collisions.sel(wall=w))
        out[f"{w}.n_collisions"] = n
        out[f"{w}.gap_opens"] = bool(int(ds.n_openings.sel(wall=w)) > 0)
        out[f"{w}.multiple_collisions"] = bool(n >= 2)
        c = ds.collision_time_s.sel(wall=w).values
        out[f"{w}.first_collision_s"] = float(c[0])
        out[f"{w}.second_collision_s"] = float(c[1])
        out[f"{w}.collision_delay_s"] = float(c[1] - c[0])
    if {"steel_440c", "ptfe"} <= set(ds.wall.values):
        out["penetration_ratio_ptfe_steel"] = (out["ptfe.max_last_bead_displacement_m"]
                                               / out["steel_440c.max_last_bead_displacement_m"])
        out["stiffness_ratio_steel_ptfe"] = (out["steel_440c.wall_stiffness"]
                                             / out["ptfe.wall_stiffness"])
    return out


def plot(ds: xr.Dataset, t_max: float = 1.0e-3):
    """Fig. 5: one panel per wall, displacements from the initial (static) state up to ``t_max``.

    The last bead is bold red; the wall contact span, the penetration and the first and second
    collisions (circle, square) are marked. The y range is that of the chain: the striker's rebound
    runs off the bottom of the panel.
    """
    plt = C.plt()
    walls = list(ds.wall.values)
    fig, axes = plt.subplots(len(walls), 1, figsize=(7.5, 3.6 * len(walls)), sharex=True,
                             constrained_layout=True, squeeze=False)
    t = ds.time.values
    t_ms = t * 1e3
    beads = ds.bead.values
    last = int(beads.max())
    win = t <= t_max
    for ax, w, letter in zip(axes[:, 0], walls, "abcdefgh", strict=False):
        u = ds.displacement.sel(wall=w)
        u = (u - u.isel(time=0)) * 1e6
        for b in beads:
            y = u.sel(bead=b).values
            if b == last:
                ax.plot(t_ms, y, color="tab:red", lw=2.2, label=f"bead {b} (last)", zorder=3)
            else:
                ax.plot(t_ms, y, color="0.55" if b else "k", lw=0.7,
                        label="striker" if b == 0 else ("beads 1-19" if b == 1 else None))
        chain = u.sel(bead=beads[beads > 0]).values[win]
        hi, lo = float(chain.max()), float(chain.min())
        ax.set_ylim(min(lo, -0.25 * hi) - 0.1 * hi, 1.45 * hi)
        a = float(ds.wall_contact_start_s.sel(wall=w))
        b_ = float(ds.wall_contact_end_s.sel(wall=w))
        ax.axvspan(a * 1e3, b_ * 1e3, color="tab:red", alpha=0.08,
                   label=f"wall contact {1e6 * (b_ - a):.0f} us")
        pen = float(ds.max_last_bead_displacement_m.sel(wall=w))
        u_last = u.sel(bead=last).values
        k = int(np.argmax(u_last))
        ax.annotate(f"penetration {pen * 1e6:.2f} um", xy=(t_ms[k], u_last[k]),
                    xytext=(t_ms[k] + 0.08, u_last[k] + 0.12 * hi), fontsize=8,
                    arrowprops={"arrowstyle": "->", "color": "tab:red"})
        c = ds.collision_time_s.sel(wall=w).values
        for tc, marker, label in ((c[0], "o", "1st collision"), (c[1], "s", "2nd collision")):
            if np.isfinite(tc):
                yc = np.interp(tc, t, u_last)
                ax.plot(tc * 1e3, yc, marker, mfc="none", mec="k", ms=9, mew=1.5,
                        label=f"{label} {tc * 1e6:.0f} us", zorder=4)
        if not np.isfinite(c[0]):
            ax.text(0.98, 0.04, "contact N never opens: a single collision", fontsize=8,
                    ha="right", transform=ax.transAxes)
        ax.set_ylabel("displacement from rest [um]")
        ax.set_title(f"({letter}) {w} wall", fontsize=10, loc="left")
        ax.legend(loc="lower left", fontsize=7, ncol=3)
    axes[-1, 0].set_xlim(0, t_max * 1e3)
    axes[-1, 0].set_xlabel("time since impact [ms]")
    fig.suptitle("Fig. 5 (granwave): displacements of the striker and the 20 beads", fontsize=11)
    return fig
