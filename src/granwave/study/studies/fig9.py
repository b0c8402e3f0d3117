"""Fig. 9: steel-on-PTFE composite, 6.35 mm of steel on PTFE of 9.52 -> 152.4 mm (Sec. V.D).

As Fig. 8 with the upper 440C layer fixed at 6.35 mm and the lower PTFE layer swept. The text gives
only the end points; the heights used are the inch sizes 3/8" ... 6". Analytical: Eq. (12) (PSW,
independent of the lower layer) and Eq. (14) (SSW). The sweep itself is
:class:`granwave.study.studies._composite.StackStudy`, shared with Fig. 8.
"""

from __future__ import annotations

from collections.abc import Sequence

import xarray as xr

from granwave.study.studies import _common as C
from granwave.study.studies._composite import StackStudy

NAME = "fig9"
TITLE = "Fig. 9: 6.35 mm of steel on PTFE, lower height swept"
INCH = 25.4e-3
#: lower (PTFE) heights [m]: 3/8, 1/2, 3/4, 1, 1.5, 2, 3, 4, 6 inches
HEIGHTS = tuple(h * INCH for h in (0.375, 0.5, 0.75, 1, 1.5, 2, 3, 4, 6))
UPPER_HEIGHT = 6.35e-3
STUDY = StackStudy(NAME, TITLE, "lower", HEIGHTS, UPPER_HEIGHT,
                   "Fig. 9 (granwave): 6.35 mm steel on PTFE, lower height swept")
QUICK_HEIGHTS = STUDY.quick_heights
DIM = STUDY.dim


def run(
    heights: Sequence[float] | None = None,
    *,
    upper_height: float = UPPER_HEIGHT,
    radius: float = C.ROD_RADIUS,
    upper_material: str = "steel_440c",
    lower_material: str = "ptfe",
    setup: C.StudySetup | None = None,
    quick: bool = False,
    **keywords,
) -> xr.Dataset:
    """Sweep the height of the lower layer L_d.

    Parameters
    ----------
    heights : sequence of float, optional
        Lower-layer heights [m]; default :data:`HEIGHTS` (the two end points with ``quick``).
    upper_height, radius, upper_material, lower_material
        The rest of the composite (6.35 mm of 440C on PTFE, radius 9.525 mm).
    setup, **keywords
        As in :func:`granwave.study.studies.fig3.run`.

    Returns
    -------
    xarray.Dataset
        On dimension ``lower_height``: as :func:`granwave.study.studies.fig8.run`.
    """
    return STUDY.run(heights, fixed_height=upper_height, radius=radius,
                     upper_material=upper_material, lower_material=lower_material, setup=setup,
                     quick=quick, **keywords)


def metrics(ds: xr.Dataset) -> dict:
    """The quantities compared with the paper (keys of ``paper_values.toml``)."""
    return STUDY.metrics(ds)


def paper_points() -> dict:
    """The paper's ranges of Fig. 9, for :func:`plot`."""
    from granwave.study.studies.paper import paper_value as pv

    return {"psw_tof_s": [(None, pv("fig9.tof_range").range, "paper: range (text)")],
            "psw_ratio": [(None, pv("fig9.ratio_range").range, "paper: range (text)")]}


def plot(ds: xr.Dataset, paper: dict | None = None):
    """Fig. 9 (a)-(d) against L_d; ``paper`` as in :func:`granwave.study.studies._composite.plot_stack`
    (default :func:`paper_points`)."""
    return STUDY.plot(ds, paper_points() if paper is None else paper)
