"""A library imported on its first use: ``xr = lazy_module("xarray")`` at a module's top.

xarray (with pandas) costs ~0.3-0.5 s at import. The modules of a run, a measured trace and a fit
name it at their top, but a command that never builds a Dataset (``granwave fit --json`` on a
cached emulator and cached trace features) need not pay for it. :class:`LazyModule` stands for
the library and imports it (:func:`importlib.import_module`, so the one module object of
``sys.modules``) on the first attribute read, ``xr.Dataset``; later reads cost a dictionary look-up.
Nothing is put in ``sys.modules`` before that, so ``"xarray" in sys.modules`` keeps its meaning.
"""

from __future__ import annotations

import importlib
from typing import Any


class LazyModule:
    """The module ``name``, imported on the first attribute read."""

    __slots__ = ("_name",)

    def __init__(self, name: str) -> None:
        self._name = name

    def __getattr__(self, attr: str) -> Any:
        return getattr(importlib.import_module(self._name), attr)

    def __repr__(self) -> str:
        return f"<lazy module {self._name!r}>"


def lazy_module(name: str) -> Any:
    """A :class:`LazyModule` of ``name`` (typed ``Any``: it reads as the module)."""
    return LazyModule(name)


__all__ = ["LazyModule", "lazy_module"]
