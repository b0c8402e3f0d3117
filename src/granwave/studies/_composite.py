"""Shared by Figs. 8 and 9: a steel layer bonded on a PTFE layer, one of the two heights swept."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import xarray as xr

from granwave import theory
from granwave.chain import Chain, Striker
from granwave.media import Layer, LayeredStack
from granwave.studies import _common as C


def run_stack_sweep(
    name: str,
    title: str,
    dim: str,
    long_name: str,
    heights: Sequence[float],
    make_layers,
    *,
    chain: Chain | None,
    striker: Striker | None,
    sensor: int,
    t_end: float,
    progress: bool,
    options: dict,
    config_extra: dict,
) -> xr.Dataset:
    """Simulate the chain on ``LayeredStack(make_layers(h))`` for each ``h`` of ``heights``.

    Returns per height the wave metrics and the analytical ``psw_tof_eq12_s`` (Eq. 12, NaN where
    M_u <= m), ``ssw_tof_eq14_s`` (Eq. 14), ``lower_layer_delay_s`` (T_l), ``upper_layer_mass_kg``.
    """
    options = C.check_options(options)
    chain = C.paper_chain() if chain is None else chain
    striker = Striker() if striker is None else striker
    heights = np.sort(np.asarray(heights, dtype=float))
    rows, th = [], []
    for h in C.progress_iter(heights, f"{name} stacks", progress):
        medium = LayeredStack(make_layers(float(h)))
        ds = C.run_point(chain, medium, striker, sensors=(sensor,), t_end=t_end,
                         record="sensors", **options)
        rows.append(C.wave_metrics(ds, sensor))
        p = theory.predict(chain, medium, striker, sensor)
        th.append({"psw_tof_eq12_s": C.nan_if_none(p["psw_tof_s"]),
                   "ssw_tof_eq14_s": C.nan_if_none(p["ssw_tof_s"]),
                   "lower_layer_delay_s": C.nan_if_none(p["lower_layer_delay_s"]),
                   "upper_layer_mass_kg": C.nan_if_none(p["upper_layer_mass_kg"])})
    data = {
        "psw_tof_eq12_s": C.var((dim,), [r["psw_tof_eq12_s"] for r in th], "s",
                                "PSW time of flight of Eq. (12)"),
        "ssw_tof_eq14_s": C.var((dim,), [r["ssw_tof_eq14_s"] for r in th], "s",
                                "SSW time of flight of Eq. (14)"),
        "lower_layer_delay_s": C.var((dim,), [r["lower_layer_delay_s"] for r in th], "s",
                                     "T_l = pi sqrt(M_u / k_d) (Eq. 13)"),
        "upper_layer_mass_kg": C.var((dim,), [r["upper_layer_mass_kg"] for r in th], "kg",
                                     "mass of the upper layer M_u"),
    }
    for key in C.WAVE_KEYS:
        units, ln = C.WAVE_ATTRS[key]
        data[key] = C.var((dim,), [r[key] for r in rows], units, ln)
    coords = {dim: (dim, heights, {"units": "m", "long_name": long_name})}
    config = C.base_config(chain, striker, sensor=sensor, t_end=t_end, options=options,
                           heights_m=heights.tolist(), **config_extra)
    return C.study_dataset(name, title, data, coords, config=config, attrs={"sensor": sensor})


def layers(upper: float, lower: float, radius: float, upper_material: str,
           lower_material: str) -> tuple[Layer, Layer]:
    return (Layer(upper_material, upper, radius), Layer(lower_material, lower, radius))


def stack_metrics(ds: xr.Dataset, dim: str) -> dict:
    """Metrics shared by Figs. 8 and 9 (end points, ranges, trends)."""
    h = ds[dim].values
    tof = ds.psw_tof_s.values
    ratio = ds.psw_ratio.values
    ssw = ds.ssw_tof_s.values
    eq12 = ds.psw_tof_eq12_s.values
    has = np.isfinite(ssw)
    out = {
        "first.psw_tof_s": float(tof[0]), "last.psw_tof_s": float(tof[-1]),
        "first.psw_ratio": float(ratio[0]), "last.psw_ratio": float(ratio[-1]),
        "first.ssw_tof_s": float(ssw[0]), "last.ssw_tof_s": float(ssw[-1]),
        "first.ssw_tof_eq14_s": float(ds.ssw_tof_eq14_s.values[0]),
        "last.ssw_tof_eq14_s": float(ds.ssw_tof_eq14_s.values[-1]),
        "psw_tof_range_s": C.value_range(tof),
        "psw_ratio_range": C.value_range(ratio),
        "psw_tof_fluctuation": float((np.nanmax(tof) - np.nanmin(tof)) / np.nanmean(tof)),
        "eq12_below_numerical": bool(np.all(eq12[np.isfinite(eq12)] < tof[np.isfinite(eq12)])),
        "psw_tof_decreases": C.monotonic(tof, increasing=False),
        "psw_ratio_increases": C.monotonic(ratio, increasing=True),
        "ssw_tof_increases": C.monotonic(ssw[has], increasing=True),
        "largest_height_with_ssw_m": float(h[has].max()) if has.any() else float("nan"),
    }
    return out


def plot_stack(ds: xr.Dataset, dim: str, xlabel: str, figname: str, paper: dict | None = None):
    """Four panels: PSW TOF, PSW ratio, SSW TOF, SSW ratio vs the swept height.

    ``paper`` maps a panel key (``psw_tof_s``, ``psw_ratio``, ``ssw_tof_s``, ``ssw_ratio``) to a list
    of ``(height_m or None, value or (lo, hi), label)``: a point, or a band over all heights.
    """
    plt = C.plt()
    paper = paper or {}
    fig, axes = plt.subplots(2, 2, figsize=(9.5, 7), constrained_layout=True, sharex=True)
    h_mm = ds[dim].values * 1e3
    (a, b), (c, d) = axes
    a.plot(h_mm, ds.psw_tof_s.values * 1e3, "b--o", ms=5, label="granwave (numerical)")
    a.plot(h_mm, ds.psw_tof_eq12_s.values * 1e3, "r-", label="Eq. (12)")
    b.plot(h_mm, ds.psw_ratio.values, "b--o", ms=5, label="granwave (numerical)")
    c.plot(h_mm, ds.ssw_tof_s.values * 1e3, "b--o", ms=5, label="granwave (numerical)")
    c.plot(h_mm, ds.ssw_tof_eq14_s.values * 1e3, "r-", label="Eq. (14)")
    d.plot(h_mm, np.nan_to_num(ds.ssw_ratio.values, nan=0.0), "b--o", ms=5,
           label="granwave (0: no SSW)")
    panels = {"psw_tof_s": a, "psw_ratio": b, "ssw_tof_s": c, "ssw_ratio": d}
    for key, items in paper.items():
        ax = panels[key]
        scale = 1e3 if key.endswith("_s") else 1.0
        for k, (hh, val, label) in enumerate(items):
            if hh is None:
                lo, hi = val
                ax.axhspan(lo * scale, hi * scale, color="0.8", alpha=0.6,
                           label=label if k == 0 else None)
            else:
                ax.plot(hh * 1e3, val * scale, "ks", mfc="none", ms=8,
                        label=label if k == 0 or label != items[k - 1][2] else None)
    for ax, title, ylabel in ((a, "(a) PSW time of flight", "TOF [ms]"),
                              (b, "(b) PSW amplitude ratio", "A_PSW / A_in"),
                              (c, "(c) SSW time of flight", "TOF [ms]"),
                              (d, "(d) SSW amplitude ratio", "A_SSW / A_in")):
        ax.set_title(title, fontsize=10, loc="left")
        ax.set_ylabel(ylabel)
        ax.set_xscale("log")
        ax.legend(fontsize=7)
    for ax in (c, d):
        ax.set_xlabel(xlabel)
    fig.suptitle(figname, fontsize=11)
    return fig
