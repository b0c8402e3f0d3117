"""``granwave explore``: an interactive page over a run set-up (Panel; issue 14).

:func:`app` returns the Panel layout: display it in a notebook cell (after
``import panel as pn; pn.extension("filedropper")`` in an earlier cell) or
serve it (``granwave explore [RUN.toml]``, :func:`granwave.present.explore.server.serve`). The set-up's
inputs (medium, chain, striker, sensor, run options, user materials) drive live views: the sensor
force with the incident wave, PSW and SSW marked and their times of flight and ratios, the
space-time map of the contact forces, the force on the medium, and a one-parameter sweep through
:func:`granwave.solver.batch.run_batch`. Measured traces and a ``fit.nc`` can be uploaded and
overlaid; the set-up (run TOML), the figure (PNG) and the run (netCDF) are downloads.

The computations live in :mod:`granwave.present.explore.state` (no Panel), the page in
:mod:`granwave.present.explore.page`; Panel is imported only when the page is built.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


def app(run: str | Path | dict[str, Any] | None = None, materials: dict | None = None, *,
        max_upload: int | str = "20MB"):
    """The explorer's Panel layout over ``run``: a run file (TOML), a run table (the options of
    :func:`granwave.config.build_run`) or None for the paper's set-up; ``materials``: user
    materials of a table (a run file brings its own); ``max_upload``: the largest upload taken."""
    from granwave.present.explore.page import Explorer

    return Explorer(run, materials, max_upload=max_upload).layout


__all__ = ["app"]
