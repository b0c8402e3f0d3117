"""Fig. 8: steel-on-PTFE composite, upper steel height 6.35 -> 101.6 mm on 25.4 mm of PTFE (Sec. V.C).

A 440C cylinder bonded on a PTFE cylinder (both radius 9.525 mm) on a fixed base
(:class:`granwave.LayeredStack`, exact d'Alembert waves in each layer), Table 2 steel dashpot at
the contact. The text gives only the end points of the sweep; the heights used are the inch sizes
1/4" ... 4". Analytical: Eq. (12) (PSW) and Eq. (14) (SSW = PSW + T_l).

The study is one description, :data:`STUDY` (a
:class:`granwave.study.studies._composite.StackStudy`, shared with Fig. 9): ``run(heights=None, *,
lower_height=25.4 mm, radius, upper_material, lower_material, setup=None, quick=False, **keywords)``
sweeps the height of the upper layer L_u and returns, on dimension ``upper_height``, the wave
metrics, ``psw_tof_eq12_s``, ``ssw_tof_eq14_s``, ``lower_layer_delay_s`` and
``upper_layer_mass_kg``; ``metrics`` and ``plot`` are the study's.
"""

from __future__ import annotations

from granwave.study.studies._composite import StackStudy
from granwave.study.studies.paper import paper_value as pv

NAME = "fig8"
TITLE = "Fig. 8: steel on 25.4 mm of PTFE, upper height swept"
INCH = 25.4e-3
#: upper (steel) heights [m]: 1/4, 1/2, 3/4, 1, 1.5, 2, 3, 4 inches
HEIGHTS = tuple(h * INCH for h in (0.25, 0.5, 0.75, 1, 1.5, 2, 3, 4))
LOWER_HEIGHT = 25.4e-3


def paper_points() -> dict:
    """The paper's end points of Fig. 8, for :func:`plot`."""
    h0, h1 = HEIGHTS[0], HEIGHTS[-1]
    return {
        "psw_tof_s": [(h0, pv("fig8.psw_tof_first").value, "paper (numerical, text)"),
                      (h1, pv("fig8.psw_tof_last").value, "paper (numerical, text)")],
        "psw_ratio": [(h0, pv("fig8.ratio_first").value, "paper (experiment, text)"),
                      (h1, pv("fig8.ratio_last").value, "paper (experiment, text)")],
        "ssw_tof_s": [(h0, pv("fig8.ssw_tof_first").value, "paper (experiment, text)"),
                      (h1, pv("fig8.ssw_tof_last").value, "paper (experiment, text)")],
    }


STUDY = StackStudy(NAME, TITLE, "upper", HEIGHTS, LOWER_HEIGHT,
                   "Fig. 8 (granwave): steel on 25.4 mm PTFE, upper height swept", paper_points)
QUICK_HEIGHTS = STUDY.quick_heights
DIM = STUDY.dim
#: ``run(heights=None, *, lower_height, radius, upper_material, lower_material, setup=None,
#: quick=False, **keywords)``: the sweep, on dimension ``upper_height``
#: (:meth:`granwave.study.studies._composite.StackStudy.run`)
run = STUDY.run
#: ``metrics(ds)``: the quantities compared with the paper (keys of ``paper_values.toml``)
metrics = STUDY.metrics
#: ``plot(ds, paper=None)``: the four panels, with :func:`paper_points` by default
plot = STUDY.plot

__all__ = ["DIM", "HEIGHTS", "LOWER_HEIGHT", "NAME", "QUICK_HEIGHTS", "STUDY", "TITLE", "metrics",
           "paper_points", "plot", "run"]
