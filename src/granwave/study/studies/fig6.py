"""Fig. 6: PSW and SSW time of flight and amplitude ratio against the wall modulus (Sec. V.A).

One semi-infinite wall per material of Table 1, each with its own Poisson ratio and Table 2
dashpot (the numerical points; the dashed line joins them in order of modulus), and the analytical
PSW time of flight of Eq. (10): at each material and as a continuous curve over 1-300 GPa for a
wall of Poisson ratio 0.35 (the median of Table 1; nu_w enters A|_w only weakly).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import xarray as xr

from granwave.analysis import theory
from granwave.model.materials import Material, builtin_materials, get_material
from granwave.model.media import Wall
from granwave.plotting import label_positions, plot_with_gaps
from granwave.solver.simulate import simulate
from granwave.study.studies import _common as C
from granwave.study.studies.paper import paper_value as pv

NAME = "fig6"
TITLE = "Fig. 6: reflected waves against the wall modulus, 8 materials of Table 1"
#: Poisson ratio of the continuous Eq. (10) curve
CURVE_POISSON = 0.35
QUICK_MATERIALS = ("steel_440c", "aluminum_6061", "ptfe")
METALS = ("steel_440c", "copper", "brass_360", "aluminum_6061")


def table1_materials() -> list[str]:
    """The eight materials of Table 1 (every built-in material with a Table 2 damping)."""
    return [m.name for m in builtin_materials() if m.wall_damping is not None]


def run(
    materials: Sequence[str] | None = None,
    *,
    n_curve: int = 120,
    setup: C.StudySetup | None = None, quick: bool = False, **keywords,  # (every study's: studies/__init__)
) -> xr.Dataset:
    """Simulate the chain on a wall of each material; Eq. (10) at each and as a curve.

    Parameters
    ----------
    materials : sequence of str, optional
        Wall materials; default the 8 of Table 1 (3 with ``quick``).
    n_curve : int
        Points of the continuous Eq. (10) curve.
    setup, **keywords
        As in :func:`granwave.study.studies.fig3.run`.

    Returns
    -------
    xarray.Dataset
        Per material (sorted by modulus): ``youngs_modulus``, ``wall_damping``, the wave metrics and
        ``psw_tof_eq10_s``; on dimension ``curve_modulus``: ``curve_psw_tof_eq10_s``.
    """
    setup = C.study_setup(setup, **keywords)
    chain, striker = setup.models()
    sensor = setup.sensor
    opts = setup.run_options(sensors=(sensor,), record="sensors")
    if materials is None:
        materials = QUICK_MATERIALS if quick else table1_materials()
    mats = sorted((get_material(m) for m in materials), key=lambda m: m.youngs_modulus)
    rows, eq10, damping = [], [], []
    for m in setup.iterate(mats, "fig6 materials"):
        medium = Wall(m)
        ds = simulate(chain, medium, striker, opts)
        rows.append(C.wave_values(ds, sensor))
        eq10.append(theory.psw_time_of_flight(chain, medium, striker, sensor))
        damping.append(np.nan if m.wall_damping is None else m.wall_damping)
    e_curve = np.logspace(9, np.log10(300e9), int(n_curve))
    generic = Material("generic wall", 1000.0, 1e9, CURVE_POISSON)
    curve = [theory.psw_time_of_flight(chain, Wall(generic.with_modulus(e)), striker, sensor)
             for e in e_curve]
    data = {
        "youngs_modulus": C.var(("material",), [m.youngs_modulus for m in mats], "Pa",
                                "wall Young's modulus (Table 1)"),
        "poisson_ratio": C.var(("material",), [m.poisson_ratio for m in mats], "1",
                               "wall Poisson ratio (Table 1)"),
        "wall_damping": C.var(("material",), damping, "kg/s", "gamma_w (Table 2, magnitude)"),
        "psw_tof_eq10_s": C.var(("material",), eq10, "s", "PSW time of flight of Eq. (10)"),
        "curve_psw_tof_eq10_s": C.var(("curve_modulus",), curve, "s",
                                      f"Eq. (10) for a wall of Poisson ratio {CURVE_POISSON}"),
        **C.metric_vars(("material",), rows),
    }
    coords = {"material": ("material", [m.name for m in mats]),
              "curve_modulus": ("curve_modulus", e_curve,
                                {"units": "Pa", "long_name": "wall modulus of the Eq. (10) curve"})}
    config = C.base_config(setup, chain, striker, opts, sensor=sensor,
                           materials=[m.name for m in mats], curve_poisson_ratio=CURVE_POISSON)
    return C.study_dataset(NAME, TITLE, data, coords, config=config, attrs={"sensor": sensor})


def metrics(ds: xr.Dataset) -> dict:
    """The quantities compared with the paper (keys of ``paper_values.toml``)."""
    out: dict = {}
    names = [str(m) for m in ds.material.values]
    for m in names:
        for key in ("psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio", "psw_tof_eq10_s"):
            out[f"{m}.{key}"] = C.sel_value(ds, key, material=m)
    metals = [m for m in names if m in METALS]
    polymers = [m for m in names if m not in METALS]
    ssw = np.nan_to_num(ds.ssw_ratio.values, nan=0.0)
    by = dict(zip(names, ssw, strict=True))
    delay = (ds.ssw_tof_s - ds.psw_tof_s).values
    out["ssw_delay_s"] = float(np.nanmean(delay)) if np.isfinite(delay).any() else float("nan")
    if metals and polymers:
        out["soft_ssw_larger"] = bool(min(by[m] for m in polymers) > max(by[m] for m in metals))
        tof = dict(zip(names, ds.psw_tof_s.values, strict=True))
        ratio = dict(zip(names, ds.psw_ratio.values, strict=True))
        out["polymer_tof_longer"] = bool(min(tof[m] for m in polymers)
                                         > max(tof[m] for m in metals))
        out["stiff_ratio_larger"] = bool(max(ratio[m] for m in polymers)
                                         < min(ratio[m] for m in metals))
    out["eq7_constant"] = theory.contact_time_constant()
    out["eq9_constant"] = theory.transit_time_constant()
    out["eq8_constant"] = theory.NESTERENKO_SPEED_CONSTANT
    return out


def plot(ds: xr.Dataset, paper: dict | None = None):
    """Fig. 6 (a)-(d); ``paper`` maps material -> {"psw_tof_s", "psw_ratio"} experimental points.

    The materials are discrete points on the modulus axis: each is marked by a faint vertical line
    in every panel and named at the top of (a) and (b), the names never overlapping. Where a wave
    is absent the value is NaN: a gap in the line, with a cross at the bottom of the panel
    ("no SSW"), never a 0 joined to its neighbours.
    """
    plt = C.plt()
    if paper is None:
        paper = {m: {"psw_tof_s": pv(f"fig6.{k}_psw_tof").value,
                     "psw_ratio": pv(f"fig6.{k}_psw_ratio").value}
                 for m, k in (("steel_440c", "steel"), ("ptfe", "ptfe"))}
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5), constrained_layout=True, sharex=True)
    e = ds.youngs_modulus.values / 1e9
    names = [str(m) for m in ds.material.values]
    short = [m.split("_")[0].replace("ptfe", "PTFE") for m in names]
    (a, b), (c, d) = axes
    num = {"ms": 5, "color": "b", "label": "granwave (numerical)"}
    a.plot(ds.curve_modulus.values / 1e9, ds.curve_psw_tof_eq10_s.values * 1e3, "r-",
           label=rf"Eq. (10), $\nu_w$ = {CURVE_POISSON}")
    plot_with_gaps(a, e, ds.psw_tof_s.values * 1e3, "--o", missing="no PSW", **num)
    a.plot(e, ds.psw_tof_eq10_s.values * 1e3, "rx", ms=6, label="Eq. (10) at each material")
    plot_with_gaps(b, e, ds.psw_ratio.values, "--o", missing="no PSW", **num)
    plot_with_gaps(c, e, ds.ssw_tof_s.values * 1e3, "--o", missing="no SSW", **num)
    plot_with_gaps(d, e, ds.ssw_ratio.values, "--o", missing="no SSW", **num)
    for m, vals in paper.items():
        if m not in names:
            continue
        em = float(ds.youngs_modulus.sel(material=m)) / 1e9
        a.plot(em, vals["psw_tof_s"] * 1e3, "ks", mfc="none", ms=8,
               label="paper (experiment, text)" if m == "steel_440c" else None)
        b.plot(em, vals["psw_ratio"], "ks", mfc="none", ms=8,
               label="paper (experiment, text)" if m == "steel_440c" else None)
    for ax, title, ylabel in ((a, "(a) PSW time of flight", "TOF [ms]"),
                              (b, "(b) PSW amplitude ratio", r"$A_\mathrm{PSW}\,/\,A_\mathrm{in}$"),
                              (c, "(c) SSW time of flight", "TOF [ms]"),
                              (d, "(d) SSW amplitude ratio", r"$A_\mathrm{SSW}\,/\,A_\mathrm{in}$")):
        ax.set_xscale("log")
        ax.set_title(title, fontsize=10, loc="left")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=7)
    for ax in (c, d):
        ax.set_xlabel("wall Young's modulus [GPa]")
    fig.suptitle("Fig. 6 (granwave): reflected waves vs. wall modulus (Table 1 materials)",
                 fontsize=11)
    for ax in (a, b, c, d):  # (names in the top panels, guide lines through all)
        label_positions(ax, e, short if ax in (a, b) else [""] * len(short))
    return fig
