"""The studies of Sec. V of the paper, one module per figure or table.

Each module (``fig3`` ... ``fig10``, ``table2``) has

* ``run(<grid>, *, <its own parameters>, setup=None, quick=False, **keywords) -> xarray.Dataset``:
  the study on the paper's set-up by default or on your own: a :class:`StudySetup` (chain,
  striker, sensor, t_end, :class:`granwave.RunOptions` overrides, progress), or its fields and
  RunOptions fields as keywords (``chain=``, ``t_end=``, ``gravity=0``, ...); ``quick=True`` is a
  reduced grid;
* ``metrics(ds) -> dict``: the quantities compared with the paper's published numbers;
* ``plot(ds) -> matplotlib.figure.Figure``: the figure.

The measured quantities carry the names, units and definitions of :mod:`granwave.metrics`
(computed by :mod:`granwave.analysis`), like every other output of granwave. The published numbers
live in ``paper_values.toml`` (:mod:`granwave.study.studies.paper`);
:func:`granwave.study.studies.reproduce.reproduce` runs studies, writes figures, data and a report, and
``granwave reproduce`` is its command line.

Example
-------
>>> from granwave.study import studies
>>> setup = studies.StudySetup(options={"gravity": 0})
>>> ds = studies.fig7.run(heights=[0.01, 0.1, 1.0], setup=setup)      # doctest: +SKIP
>>> studies.fig7.metrics(ds)["characteristic_length_m"]                # doctest: +SKIP
"""

from __future__ import annotations

from types import ModuleType

from granwave.study.studies import fig3, fig4, fig5, fig6, fig7, fig8, fig9, fig10, laws, table2
from granwave.study.studies._common import StudySetup

#: study name -> module, in the order of the paper
STUDIES: dict[str, ModuleType] = {
    "fig3": fig3, "fig4": fig4, "fig5": fig5, "fig6": fig6, "fig7": fig7, "fig8": fig8,
    "fig9": fig9, "fig10": fig10, "table2": table2, "laws": laws,
}


def get_study(name: str) -> ModuleType:
    """The module of study ``name`` (``"fig3"`` ... ``"fig10"``, ``"table2"``)."""
    key = str(name).strip().lower().replace("fig.", "fig").replace("figure", "fig")
    if key not in STUDIES:
        raise ValueError(f"unknown study {name!r}; studies: {', '.join(STUDIES)} or all")
    return STUDIES[key]


__all__ = ["STUDIES", "StudySetup", "fig3", "fig4", "fig5", "fig6", "fig7", "fig8", "fig9", "fig10",
           "get_study", "laws", "table2"]
