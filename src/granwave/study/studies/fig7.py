"""Fig. 7: slender stainless steel rods of 14 heights, 6.35 mm to 610 mm (Sec. V.B).

Rods of 440C, radius 9.525 mm, on a fixed base, solved by the d'Alembert delay model
(:class:`granwave.Rod`, Eqs. 3-5), with the Table 2 steel dashpot at the contact. The text gives
only the range of heights; the 14 used here are the inch sizes 1/4" ... 24" (6.35 ... 609.6 mm), the
usual stock lengths. The characteristic length ``c T_c / 2`` (Eq. 7 contact time, bar speed c)
separates rods whose compression wave returns to the contact within the contact time from rods in
which it leaks away.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import xarray as xr

from granwave.analysis import theory
from granwave.metrics import RUN_METRICS, WAVE_METRICS
from granwave.model.media import Rod
from granwave.solver.simulate import simulate
from granwave.study.studies import _common as C
from granwave.study.studies.paper import paper_value as pv

NAME = "fig7"
TITLE = "Fig. 7: steel slender rods of 14 heights"
INCH = 25.4e-3
#: the 14 heights [m]: 1/4, 1/2, 3/4, 1, 1.5, 2, 3, 4, 6, 8, 10, 12, 18, 24 inches
HEIGHTS = tuple(h * INCH for h in (0.25, 0.5, 0.75, 1, 1.5, 2, 3, 4, 6, 8, 10, 12, 18, 24))
QUICK_HEIGHTS = (HEIGHTS[0], HEIGHTS[7], HEIGHTS[-1])


def run(
    heights: Sequence[float] | None = None,
    *,
    material: str = "steel_440c",
    radius: float = C.ROD_RADIUS,
    setup: C.StudySetup | None = None, quick: bool = False, **keywords,  # (every study's: studies/__init__)
) -> xr.Dataset:
    """Simulate the chain on rods of each height.

    Parameters
    ----------
    heights : sequence of float, optional
        Rod lengths [m]; default the 14 of :data:`HEIGHTS` (3 with ``quick``).
    material, radius
        Rod material and radius [m] (440C, 9.525 mm).
    setup, **keywords
        As in :func:`granwave.study.studies.fig3.run`.

    Returns
    -------
    xarray.Dataset
        Per height: the wave metrics, the run metrics of :data:`granwave.metrics.RUN_METRICS`
        (``max_medium_displacement_m``: the rod top's, ``max_bead_displacement_m``: any bead's
        toward the rod, ...) and ``psw_tof_eq10_s``; attribute ``characteristic_length_m``
        (c T_c / 2).
    """
    setup = C.study_setup(setup, **keywords)
    chain, striker = setup.models()
    sensor = setup.sensor
    opts = setup.run_options(sensors=(sensor,), record="all")
    if heights is None:
        heights = QUICK_HEIGHTS if quick else HEIGHTS
    heights = np.sort(np.asarray(heights, dtype=float))
    rows, eq10 = [], []
    for h in setup.iterate(heights, "fig7 rods"):
        medium = Rod(material, float(h), radius)
        ds = simulate(chain, medium, striker, opts)
        rows.append({**C.wave_values(ds, sensor), **C.run_values(ds)})
        eq10.append(theory.psw_time_of_flight(chain, medium, striker, sensor))
    ref = Rod(material, float(heights[0]), radius)
    l_star = theory.characteristic_rod_length(chain, ref, striker)
    data = {
        "psw_tof_eq10_s": C.var(("height",), eq10, "s", "PSW time of flight of Eq. (10)"),
        **C.metric_vars(("height",), rows, WAVE_METRICS + RUN_METRICS),
    }
    coords = {"height": ("height", heights, {"units": "m", "long_name": "rod height"})}
    attrs = {"sensor": sensor, "characteristic_length_m": l_star,
             "contact_time_eq7_s": theory.contact_time(chain, ref, striker),
             "rod_wave_speed_m_per_s": ref.layers[0].wave_speed, "rod_radius_m": radius}
    config = C.base_config(setup, chain, striker, opts, sensor=sensor, rod_material=material,
                           rod_radius_m=radius, heights_m=heights.tolist())
    return C.study_dataset(NAME, TITLE, data, coords, config=config, attrs=attrs)


def _transition_height(h: np.ndarray, ratio: np.ndarray) -> float:
    """Height where the ratio falls through the midpoint of its short-rod and long-rod values."""
    ok = np.isfinite(ratio)
    h, ratio = h[ok], ratio[ok]
    if h.size < 3:
        return math.nan
    mid = 0.5 * (ratio[0] + ratio[-1])
    for i in range(h.size - 1):
        if (ratio[i] - mid) * (ratio[i + 1] - mid) <= 0 and ratio[i] != ratio[i + 1]:
            x = (mid - ratio[i]) / (ratio[i + 1] - ratio[i])
            return float(math.exp(math.log(h[i]) + x * (math.log(h[i + 1]) - math.log(h[i]))))
    return math.nan


def metrics(ds: xr.Dataset) -> dict:
    """The quantities compared with the paper (keys of ``paper_values.toml``)."""
    h = ds.height.values
    ratio = ds.psw_ratio.values
    short = float(np.nanmax(ratio[h <= 0.5 * ds.attrs["characteristic_length_m"]])) if np.any(
        h <= 0.5 * ds.attrs["characteristic_length_m"]) else float(ratio[0])
    return {
        "psw_tof_range_s": C.value_range(ds.psw_tof_s.values),
        "psw_ratio_range": C.value_range(ratio),
        "tof_above_experiment": bool(np.nanmin(ds.psw_tof_s.values) > 0.45e-3),
        "ratio_reduction": float(1.0 - ratio[-1] / short),
        "ratio_transition_height_m": _transition_height(h, ratio),
        "characteristic_length_m": float(ds.attrs["characteristic_length_m"]),
        "any_ssw": bool(np.isfinite(ds.ssw_tof_s.values).any()),
        "max_medium_displacement_m": float(np.max(ds.max_medium_displacement_m.values)),
        "max_bead_displacement_m": float(np.max(ds.max_bead_displacement_m.values)),
    }


def plot(ds: xr.Dataset, paper: dict | None = None):
    """Fig. 7 (a) TOF and (b) amplitude ratio vs rod height; c T_c / 2 marked.

    ``paper`` may give the experimental ranges ``{"psw_tof_s": (lo, hi), "psw_ratio": (lo, hi)}``.
    """
    plt = C.plt()
    if paper is None:
        paper = {"psw_tof_s": pv("fig7.tof_range").range,
                 "psw_ratio": pv("fig7.ratio_range").range}
    fig, (a, b) = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True, constrained_layout=True)
    h_mm = ds.height.values * 1e3
    a.plot(h_mm, ds.psw_tof_s.values * 1e3, "b--o", ms=5, label="granwave (numerical)")
    a.plot(h_mm, ds.psw_tof_eq10_s.values * 1e3, "r-", label="Eq. (10)")
    b.plot(h_mm, ds.psw_ratio.values, "b--o", ms=5, label="granwave (numerical)")
    for ax, key in ((a, "psw_tof_s"), (b, "psw_ratio")):
        if key in paper:
            lo, hi = paper[key]
            scale = 1e3 if key.endswith("_s") else 1.0
            ax.axhspan(lo * scale, hi * scale, color="0.8", alpha=0.6,
                       label="paper: experimental range (text)")
        ax.axvline(ds.attrs["characteristic_length_m"] * 1e3, color="tab:green", ls=":",
                   label=f"c T_c / 2 = {ds.attrs['characteristic_length_m'] * 1e3:.0f} mm")
        ax.set_xscale("log")
        ax.legend(fontsize=8)
    a.set_ylabel("PSW TOF [ms]")
    b.set_ylabel("PSW amplitude ratio")
    b.set_xlabel("rod height [mm]")
    a.set_title("(a) time of flight of the PSW", fontsize=10, loc="left")
    b.set_title("(b) amplitude ratio of the PSW", fontsize=10, loc="left")
    fig.suptitle("Fig. 7 (granwave): 440C rods, radius 9.525 mm", fontsize=11)
    return fig
