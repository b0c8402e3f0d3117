"""Fig. 9: steel-on-PTFE composite, 6.35 mm of steel on PTFE of 9.52 -> 152.4 mm (Sec. V.D).

As Fig. 8 with the upper 440C layer fixed at 6.35 mm and the lower PTFE layer swept. The text gives
only the end points; the heights used are the inch sizes 3/8" ... 6". Analytical: Eq. (12) (PSW,
independent of the lower layer) and Eq. (14) (SSW).
"""

from __future__ import annotations

from collections.abc import Sequence

import xarray as xr

from granwave.chain import Chain, Striker
from granwave.studies import _common as C
from granwave.studies import _composite

NAME = "fig9"
TITLE = "Fig. 9: 6.35 mm of steel on PTFE, lower height swept"
INCH = 25.4e-3
#: lower (PTFE) heights [m]: 3/8, 1/2, 3/4, 1, 1.5, 2, 3, 4, 6 inches
HEIGHTS = tuple(h * INCH for h in (0.375, 0.5, 0.75, 1, 1.5, 2, 3, 4, 6))
QUICK_HEIGHTS = (HEIGHTS[0], HEIGHTS[-1])
UPPER_HEIGHT = 6.35e-3
DIM = "lower_height"


def run(
    heights: Sequence[float] | None = None,
    *,
    upper_height: float = UPPER_HEIGHT,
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
    """Sweep the height of the lower layer L_d.

    Parameters
    ----------
    heights : sequence of float, optional
        Lower-layer heights [m]; default :data:`HEIGHTS` (the two end points with ``quick``).
    upper_height, radius, upper_material, lower_material
        The rest of the composite (6.35 mm of 440C on PTFE, radius 9.525 mm).
    chain, striker, sensor, t_end, progress, **options
        As in :func:`granwave.studies.fig3.run`.

    Returns
    -------
    xarray.Dataset
        On dimension ``lower_height``: as :func:`granwave.studies.fig8.run`.
    """
    if heights is None:
        heights = QUICK_HEIGHTS if quick else HEIGHTS
    return _composite.run_stack_sweep(
        NAME, TITLE, DIM, "height of the lower (PTFE) layer L_d", heights,
        lambda h: _composite.layers(upper_height, h, radius, upper_material, lower_material),
        chain=chain, striker=striker, sensor=sensor, t_end=t_end, progress=progress,
        options=options, config_extra={"upper_height_m": upper_height, "radius_m": radius,
                                       "upper_material": upper_material,
                                       "lower_material": lower_material})


def metrics(ds: xr.Dataset) -> dict:
    """The quantities compared with the paper (keys of ``paper_values.toml``)."""
    return _composite.stack_metrics(ds, DIM)


def plot(ds: xr.Dataset, paper: dict | None = None):
    """Fig. 9 (a)-(d) against L_d; ``paper`` as in :func:`granwave.studies.fig8.plot_stack`."""
    from granwave.studies.fig8 import plot_stack

    if paper is None:
        from granwave.studies.paper import paper_value as pv

        paper = {"psw_tof_s": [(None, pv("fig9.tof_range").range, "paper: range (text)")],
                 "psw_ratio": [(None, pv("fig9.ratio_range").range, "paper: range (text)")]}
    return plot_stack(ds, DIM, "lower layer height L_d [mm]",
                      "Fig. 9 (granwave): 6.35 mm steel on PTFE, lower height swept", paper)
