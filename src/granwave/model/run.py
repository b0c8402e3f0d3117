"""A fully specified run as a plain record: the models and the run options.

:class:`Run` is what :func:`granwave.config.build_run` builds from a run table and what a sweep
point or a fit evaluation changes (:mod:`granwave.config.paths`); it holds data only.
:func:`granwave.simulate` runs one: ``gw.simulate(run, record="all")``.
"""

from __future__ import annotations

from dataclasses import dataclass

from granwave.model.chain import Chain, Striker
from granwave.model.materials import Material
from granwave.model.options import RunOptions


@dataclass(frozen=True)
class Run:
    """A fully specified run: the models and the run options of :func:`granwave.simulate`.

    ``materials``: the user materials the run was built with (for writing it back to a file).
    """

    chain: Chain
    medium: object
    striker: Striker
    options: RunOptions = RunOptions()
    materials: tuple[Material, ...] = ()


__all__ = ["Run"]
