"""Figs. 8 and 9: a steel layer bonded on a PTFE layer, the height of one of the two swept.

Both figures are one :class:`StackStudy` each: which layer is swept and over which heights, the
height of the other one, the names and the figure's title. The sweep, its metrics and its four
panels are written here once; ``fig8.py`` and ``fig9.py`` hold only what differs (the layer, the
grid, the paper's numbers and the text).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import xarray as xr

from granwave.analysis import theory
from granwave.core.errors import InputError
from granwave.model.media import Layer, LayeredStack
from granwave.plotting import plot_with_gaps
from granwave.solver.simulate import simulate
from granwave.study.studies import _common as C

#: the symbol of each layer's height in the paper
SYMBOL = {"upper": "L_u", "lower": "L_d"}


@dataclass(frozen=True)
class StackStudy:
    """One of Figs. 8 and 9: the swept layer (``"upper"`` or ``"lower"``), its default heights [m]
    (the end points with ``quick``), the default height of the other layer [m], the study's name
    and title, the figure's title and the paper's points drawn on it (a function giving
    :func:`plot_stack`'s ``paper``).

    Its :meth:`run`, :meth:`metrics` and :meth:`plot` are the study module's ``run``, ``metrics``
    and ``plot``.
    """

    name: str
    title: str
    varied: str
    heights: tuple[float, ...]
    fixed_height: float
    figure_title: str
    paper: Callable[[], dict] | None = None

    def __post_init__(self) -> None:
        if self.varied not in SYMBOL:
            raise ValueError(f"varied must be 'upper' or 'lower', got {self.varied!r}")

    @property
    def dim(self) -> str:
        """The dimension of the sweep: ``upper_height`` or ``lower_height``."""
        return f"{self.varied}_height"

    @property
    def fixed(self) -> str:
        """The layer whose height is held: ``"lower"`` or ``"upper"``."""
        return "lower" if self.varied == "upper" else "upper"

    @property
    def quick_heights(self) -> tuple[float, float]:
        return (self.heights[0], self.heights[-1])

    @property
    def xlabel(self) -> str:
        return f"{self.varied} layer height {SYMBOL[self.varied]} [mm]"

    def layers(self, h: float, fixed_height: float, radius: float, upper_material: str,
               lower_material: str) -> tuple[Layer, Layer]:
        """The two layers with the swept one ``h`` high and the other ``fixed_height``."""
        upper, lower = (h, fixed_height) if self.varied == "upper" else (fixed_height, h)
        return (Layer(upper_material, upper, radius), Layer(lower_material, lower, radius))

    def run(
        self,
        heights: Sequence[float] | None = None,
        *,
        fixed_height: float | None = None,
        radius: float = C.ROD_RADIUS,
        upper_material: str = "steel_440c",
        lower_material: str = "ptfe",
        setup: C.StudySetup | None = None,
        quick: bool = False,
        **keywords,
    ) -> xr.Dataset:
        """Simulate the chain on ``LayeredStack(self.layers(h, ...))`` for each ``h`` of ``heights``
        (default :attr:`heights`, the two end points with ``quick``).

        The held layer's height is ``fixed_height``, or given by its own name: ``lower_height``
        for Fig. 8 (the upper layer swept), ``upper_height`` for Fig. 9 (default
        :attr:`fixed_height`). ``radius``, ``upper_material`` and ``lower_material``: the rest of
        the composite (radius 9.525 mm, 440C on PTFE). ``setup`` and ``**keywords`` as in
        :func:`granwave.study.studies.fig3.run`.

        Returns per height the wave metrics and the analytical ``psw_tof_eq12_s`` (Eq. 12, NaN
        where M_u <= m), ``ssw_tof_eq14_s`` (Eq. 14), ``lower_layer_delay_s`` (T_l),
        ``upper_layer_mass_kg``.
        """
        named = keywords.pop(f"{self.fixed}_height", None)
        if named is not None and fixed_height is not None:
            raise InputError(f"give the {self.fixed} layer's height once: {self.fixed}_height or fixed_height")
        fixed_height = named if fixed_height is None else fixed_height
        setup = C.study_setup(setup, **keywords)
        chain, striker = setup.models()
        sensor = setup.sensor
        opts = setup.run_options(sensors=(sensor,), record="sensors")
        if heights is None:
            heights = self.quick_heights if quick else self.heights
        fixed_height = self.fixed_height if fixed_height is None else float(fixed_height)
        heights = np.sort(np.asarray(heights, dtype=float))
        rows, th = [], []
        for h in setup.iterate(heights, f"{self.name} stacks"):
            medium = LayeredStack(self.layers(float(h), fixed_height, radius, upper_material,
                                              lower_material))
            ds = simulate(chain, medium, striker, opts)
            rows.append(C.wave_values(ds, sensor))
            p = theory.predict(chain, medium, striker, sensor)
            th.append({k: C.nan_if_none(p[k]) for k in
                       ("psw_tof_s", "ssw_tof_s", "lower_layer_delay_s", "upper_layer_mass_kg")})
        dim = (self.dim,)
        data = {
            "psw_tof_eq12_s": C.var(dim, [r["psw_tof_s"] for r in th], "s",
                                    "PSW time of flight of Eq. (12)"),
            "ssw_tof_eq14_s": C.var(dim, [r["ssw_tof_s"] for r in th], "s",
                                    "SSW time of flight of Eq. (14)"),
            "lower_layer_delay_s": C.var(dim, [r["lower_layer_delay_s"] for r in th], "s",
                                         "T_l = pi sqrt(M_u / k_d) (Eq. 13)"),
            "upper_layer_mass_kg": C.var(dim, [r["upper_layer_mass_kg"] for r in th], "kg",
                                         "mass of the upper layer M_u"),
            **C.metric_vars(dim, rows),
        }
        material = upper_material if self.varied == "upper" else lower_material
        long_name = f"height of the {self.varied} ({material}) layer {SYMBOL[self.varied]}"
        coords = {self.dim: (self.dim, heights, {"units": "m", "long_name": long_name})}
        config = C.base_config(setup, chain, striker, opts, sensor=sensor,
                               heights_m=heights.tolist(),
                               **{f"{self.fixed}_height_m": fixed_height}, radius_m=radius,
                               upper_material=upper_material, lower_material=lower_material)
        return C.study_dataset(self.name, self.title, data, coords, config=config,
                               attrs={"sensor": sensor})

    def metrics(self, ds: xr.Dataset) -> dict:
        """The quantities compared with the paper (keys of ``paper_values.toml``)."""
        return stack_metrics(ds, self.dim)

    def plot(self, ds: xr.Dataset, paper: dict | None = None):
        """The four panels (:func:`plot_stack`) against the swept height, with ``paper``'s points
        (default :attr:`paper`'s)."""
        if paper is None and self.paper is not None:
            paper = self.paper()
        return plot_stack(ds, self.dim, self.xlabel, self.figure_title, paper)


def stack_metrics(ds: xr.Dataset, dim: str) -> dict:
    """Metrics shared by Figs. 8 and 9 (end points, ranges, trends)."""
    h = ds[dim].values
    tof = ds.psw_tof_s.values
    ratio = ds.psw_ratio.values
    ssw = ds.ssw_tof_s.values
    eq12 = ds.psw_tof_eq12_s.values
    has = np.isfinite(ssw)
    return {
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


def plot_stack(ds: xr.Dataset, dim: str, xlabel: str, figname: str, paper: dict | None = None):
    """Four panels of Figs. 8 and 9: PSW TOF, PSW ratio, SSW TOF, SSW ratio vs the swept height.

    ``paper`` maps a panel key (``psw_tof_s``, ``psw_ratio``, ``ssw_tof_s``, ``ssw_ratio``) to a list
    of ``(height_m or None, value or (lo, hi), label)``: a point, or a band over all heights. Where
    a wave is absent the value is NaN: a gap in the line, with a cross at the bottom of the panel
    ("no SSW"), never a 0 joined to its neighbours.
    """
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
