"""Fig. 8: steel-on-PTFE composite, upper steel height 6.35 -> 101.6 mm on 25.4 mm of PTFE (Sec. V.C).

A 440C cylinder bonded on a PTFE cylinder (both radius 9.525 mm) on a fixed base
(:class:`granwave.LayeredStack`, exact d'Alembert waves in each layer), Table 2 steel dashpot at
the contact. The text gives only the end points of the sweep; the heights used are the inch sizes
1/4" ... 4". Analytical: Eq. (12) (PSW) and Eq. (14) (SSW = PSW + T_l). The sweep itself is
:class:`granwave.study.studies._composite.StackStudy`, shared with Fig. 9.
"""

from __future__ import annotations

from collections.abc import Sequence

import xarray as xr

from granwave.study.studies import _common as C
from granwave.study.studies._composite import StackStudy

NAME = "fig8"
TITLE = "Fig. 8: steel on 25.4 mm of PTFE, upper height swept"
INCH = 25.4e-3
#: upper (steel) heights [m]: 1/4, 1/2, 3/4, 1, 1.5, 2, 3, 4 inches
HEIGHTS = tuple(h * INCH for h in (0.25, 0.5, 0.75, 1, 1.5, 2, 3, 4))
LOWER_HEIGHT = 25.4e-3
STUDY = StackStudy(NAME, TITLE, "upper", HEIGHTS, LOWER_HEIGHT,
                   "Fig. 8 (granwave): steel on 25.4 mm PTFE, upper height swept")
QUICK_HEIGHTS = STUDY.quick_heights
DIM = STUDY.dim


def run(
    heights: Sequence[float] | None = None,
    *,
    lower_height: float = LOWER_HEIGHT,
    radius: float = C.ROD_RADIUS,
    upper_material: str = "steel_440c",
    lower_material: str = "ptfe",
    setup: C.StudySetup | None = None,
    quick: bool = False,
    **keywords,
) -> xr.Dataset:
    """Sweep the height of the upper layer L_u.

    Parameters
    ----------
    heights : sequence of float, optional
        Upper-layer heights [m]; default :data:`HEIGHTS` (the two end points with ``quick``).
    lower_height, radius, upper_material, lower_material
        The rest of the composite (25.4 mm of PTFE, radius 9.525 mm, 440C on top).
    setup, **keywords
        As in :func:`granwave.study.studies.fig3.run`.

    Returns
    -------
    xarray.Dataset
        On dimension ``upper_height``: wave metrics, ``psw_tof_eq12_s``, ``ssw_tof_eq14_s``,
        ``lower_layer_delay_s``, ``upper_layer_mass_kg``.
    """
    return STUDY.run(heights, fixed_height=lower_height, radius=radius,
                     upper_material=upper_material, lower_material=lower_material, setup=setup,
                     quick=quick, **keywords)


def metrics(ds: xr.Dataset) -> dict:
    """The quantities compared with the paper (keys of ``paper_values.toml``)."""
    return STUDY.metrics(ds)


def paper_points() -> dict:
    """The paper's end points of Fig. 8, for :func:`plot`."""
    from granwave.study.studies.paper import paper_value as pv

    h0, h1 = HEIGHTS[0], HEIGHTS[-1]
    return {
        "psw_tof_s": [(h0, pv("fig8.psw_tof_first").value, "paper (numerical, text)"),
                      (h1, pv("fig8.psw_tof_last").value, "paper (numerical, text)")],
        "psw_ratio": [(h0, pv("fig8.ratio_first").value, "paper (experiment, text)"),
                      (h1, pv("fig8.ratio_last").value, "paper (experiment, text)")],
        "ssw_tof_s": [(h0, pv("fig8.ssw_tof_first").value, "paper (experiment, text)"),
                      (h1, pv("fig8.ssw_tof_last").value, "paper (experiment, text)")],
    }


def plot(ds: xr.Dataset, paper: dict | None = None):
    """Fig. 8 (a)-(d) against L_u; ``paper`` as in :func:`granwave.study.studies._composite.plot_stack`
    (default :func:`paper_points`)."""
    return STUDY.plot(ds, paper_points() if paper is None else paper)
