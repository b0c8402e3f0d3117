"""Fig. 9: steel-on-PTFE composite, 6.35 mm of steel on PTFE of 9.52 -> 152.4 mm (Sec. V.D).

As Fig. 8 with the upper 440C layer fixed at 6.35 mm and the lower PTFE layer swept. The text gives
only the end points; the heights used are the inch sizes 3/8" ... 6". Analytical: Eq. (12) (PSW,
independent of the lower layer) and Eq. (14) (SSW).

The study is one description, :data:`STUDY` (a
:class:`granwave.study.studies._composite.StackStudy`, shared with Fig. 8): ``run(heights=None, *,
upper_height=6.35 mm, radius, upper_material, lower_material, setup=None, quick=False, **keywords)``
sweeps the height of the lower layer L_d and returns, on dimension ``lower_height``, the variables
of :mod:`granwave.study.studies.fig8`; ``metrics`` and ``plot`` are the study's.
"""

from __future__ import annotations

from granwave.study.studies._composite import StackStudy
from granwave.study.studies.paper import paper_value as pv

NAME = "fig9"
TITLE = "Fig. 9: 6.35 mm of steel on PTFE, lower height swept"
INCH = 25.4e-3
#: lower (PTFE) heights [m]: 3/8, 1/2, 3/4, 1, 1.5, 2, 3, 4, 6 inches
HEIGHTS = tuple(h * INCH for h in (0.375, 0.5, 0.75, 1, 1.5, 2, 3, 4, 6))
UPPER_HEIGHT = 6.35e-3


def paper_points() -> dict:
    """The paper's ranges of Fig. 9, for :func:`plot`."""
    return {"psw_tof_s": [(None, pv("fig9.tof_range").range, "paper: range (text)")],
            "psw_ratio": [(None, pv("fig9.ratio_range").range, "paper: range (text)")]}


STUDY = StackStudy(NAME, TITLE, "lower", HEIGHTS, UPPER_HEIGHT,
                   "Fig. 9 (granwave): 6.35 mm steel on PTFE, lower height swept", paper_points)
QUICK_HEIGHTS = STUDY.quick_heights
DIM = STUDY.dim
#: ``run(heights=None, *, upper_height, radius, upper_material, lower_material, setup=None,
#: quick=False, **keywords)``: the sweep, on dimension ``lower_height``
#: (:meth:`granwave.study.studies._composite.StackStudy.run`)
run = STUDY.run
#: ``metrics(ds)``: the quantities compared with the paper (keys of ``paper_values.toml``)
metrics = STUDY.metrics
#: ``plot(ds, paper=None)``: the four panels, with :func:`paper_points` by default
plot = STUDY.plot

__all__ = ["DIM", "HEIGHTS", "NAME", "QUICK_HEIGHTS", "STUDY", "TITLE", "UPPER_HEIGHT", "metrics",
           "paper_points", "plot", "run"]
