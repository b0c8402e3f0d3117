"""Fig. 8: steel-on-PTFE composite, upper steel height 6.35 -> 101.6 mm on 25.4 mm of PTFE (Sec. V.C).

A 440C cylinder bonded on a PTFE cylinder (both radius 9.525 mm) on a fixed base
(:class:`granwave.LayeredStack`, exact d'Alembert waves in each layer), Table 2 steel dashpot at
the contact. The text gives only the end points of the sweep; the heights used are the inch sizes
1/4" ... 4". Analytical: Eq. (12) (PSW) and Eq. (14) (SSW = PSW + T_l).
"""

from __future__ import annotations

from collections.abc import Sequence

import xarray as xr

from granwave.chain import Chain, Striker
from granwave.studies import _common as C
from granwave.studies import _composite

NAME = "fig8"
TITLE = "Fig. 8: steel on 25.4 mm of PTFE, upper height swept"
INCH = 25.4e-3
#: upper (steel) heights [m]: 1/4, 1/2, 3/4, 1, 1.5, 2, 3, 4 inches
HEIGHTS = tuple(h * INCH for h in (0.25, 0.5, 0.75, 1, 1.5, 2, 3, 4))
QUICK_HEIGHTS = (HEIGHTS[0], HEIGHTS[-1])
LOWER_HEIGHT = 25.4e-3
DIM = "upper_height"


def run(
    heights: Sequence[float] | None = None,
    *,
    lower_height: float = LOWER_HEIGHT,
    radius: float = C.ROD_RADIUS,
    upper_material: str = "steel_440c",
    lower_material: str = "ptfe",
    chain: Chain | None = None,
    striker: Striker | None = None,
    sensor: int = C.SENSOR,
    t_end: float = C.T_END,
    quick: bool = False,
    progress: bool = False,
    **options,
) -> xr.Dataset:
    """Sweep the height of the upper layer L_u.

    Parameters
    ----------
    heights : sequence of float, optional
        Upper-layer heights [m]; default :data:`HEIGHTS` (the two end points with ``quick``).
    lower_height, radius, upper_material, lower_material
        The rest of the composite (25.4 mm of PTFE, radius 9.525 mm, 440C on top).
    chain, striker, sensor, t_end, progress, **options
        As in :func:`granwave.studies.fig3.run`.

    Returns
    -------
    xarray.Dataset
        On dimension ``upper_height``: wave metrics, ``psw_tof_eq12_s``, ``ssw_tof_eq14_s``,
        ``lower_layer_delay_s``, ``upper_layer_mass_kg``.
    """
    if heights is None:
        heights = QUICK_HEIGHTS if quick else HEIGHTS
    return _composite.run_stack_sweep(
        NAME, TITLE, DIM, "height of the upper (steel) layer L_u", heights,
        lambda h: _composite.layers(h, lower_height, radius, upper_material, lower_material),
        chain=chain, striker=striker, sensor=sensor, t_end=t_end, progress=progress,
        options=options, config_extra={"lower_height_m": lower_height, "radius_m": radius,
                                       "upper_material": upper_material,
                                       "lower_material": lower_material})


def metrics(ds: xr.Dataset) -> dict:
    """The quantities compared with the paper (keys of ``paper_values.toml``)."""
    return _composite.stack_metrics(ds, DIM)


def plot_stack(ds: xr.Dataset, dim: str, xlabel: str, figname: str, paper: dict | None = None):
    """Four panels of Figs. 8 and 9: PSW TOF, PSW ratio, SSW TOF, SSW ratio vs the swept height.

    ``paper`` maps a panel key (``psw_tof_s``, ``psw_ratio``, ``ssw_tof_s``, ``ssw_ratio``) to a list
    of ``(height_m or None, value or (lo, hi), label)``: a point, or a band over all heights. Where
    a wave is absent the value is NaN: a gap in the line, with a cross at the bottom of the panel
    ("no SSW"), never a 0 joined to its neighbours.
    """
    import numpy as np

    from granwave.plotting import plot_with_gaps

    plt = C.plt()
    paper = paper or {}
    fig, axes = plt.subplots(2, 2, figsize=(9.5, 7), constrained_layout=True, sharex=True)
    h_mm = ds[dim].values * 1e3
    (a, b), (c, d) = axes
    num = {"ms": 5, "color": "b", "label": "granwave (numerical)"}
    plot_with_gaps(a, h_mm, ds.psw_tof_s.values * 1e3, "--o", missing="no PSW", **num)
    a.plot(h_mm, ds.psw_tof_eq12_s.values * 1e3, "r-", label="Eq. (12)")
    plot_with_gaps(b, h_mm, ds.psw_ratio.values, "--o", missing="no PSW", **num)
    plot_with_gaps(c, h_mm, ds.ssw_tof_s.values * 1e3, "--o", missing="no SSW", **num)
    c.plot(h_mm, ds.ssw_tof_eq14_s.values * 1e3, "r-", label="Eq. (14)")
    plot_with_gaps(d, h_mm, ds.ssw_ratio.values, "--o", missing="no SSW", **num)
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
                              (b, "(b) PSW amplitude ratio", r"$A_\mathrm{PSW}\,/\,A_\mathrm{in}$"),
                              (c, "(c) SSW time of flight", "TOF [ms]"),
                              (d, "(d) SSW amplitude ratio", r"$A_\mathrm{SSW}\,/\,A_\mathrm{in}$")):
        ax.set_title(title, fontsize=10, loc="left")
        ax.set_ylabel(ylabel)
        if np.all(h_mm > 0):
            ax.set_xscale("log")
        ax.legend(fontsize=7)
    for ax in (c, d):
        ax.set_xlabel(xlabel)
    fig.suptitle(figname, fontsize=11)
    return fig


def plot(ds: xr.Dataset, paper: dict | None = None):
    """Fig. 8 (a)-(d) against L_u; ``paper`` as in :func:`plot_stack`."""
    if paper is None:
        from granwave.studies.paper import paper_value as pv

        h0, h1 = HEIGHTS[0], HEIGHTS[-1]
        paper = {
            "psw_tof_s": [(h0, pv("fig8.psw_tof_first").value, "paper (numerical, text)"),
                          (h1, pv("fig8.psw_tof_last").value, "paper (numerical, text)")],
            "psw_ratio": [(h0, pv("fig8.ratio_first").value, "paper (experiment, text)"),
                          (h1, pv("fig8.ratio_last").value, "paper (experiment, text)")],
            "ssw_tof_s": [(h0, pv("fig8.ssw_tof_first").value, "paper (experiment, text)"),
                          (h1, pv("fig8.ssw_tof_last").value, "paper (experiment, text)")],
        }
    return plot_stack(ds, DIM, "upper layer height L_u [mm]",
                      "Fig. 8 (granwave): steel on 25.4 mm PTFE, upper height swept", paper)
