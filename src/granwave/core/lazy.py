"""A library imported on its first use: ``xr = lazy_module("xarray")`` at a module's top.

xarray (with pandas) costs ~0.3-0.5 s at import. The modules of a run, a measured trace and a fit
name it at their top, but a command that never builds a Dataset (``granwave fit --json`` on a
cached emulator and cached trace features) need not pay for it. :class:`LazyModule` stands for
the library and imports it (``importlib.import_module``, so the one module object of
``sys.modules``) on the first attribute read, ``xr.Dataset``; later reads cost a dictionary look-up.
Nothing is put in ``sys.modules`` before that, so ``"xarray" in sys.modules`` keeps its meaning.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from typing import Any

#: library -> what to call once before a :class:`LazyModule` first imports it
_BEFORE: dict[str, list[Callable[[], None]]] = {}


def before_first_import(name: str, fn: Callable[[], None]) -> None:
    """Call ``fn()`` once, before a :class:`LazyModule` imports ``name`` (if it ever does; not
    where ``name`` is imported otherwise): the command line's way of setting up a library it
    may not need (:func:`granwave.present.cli._common.xarray_without_pint`)."""
    _BEFORE.setdefault(name, []).append(fn)


class LazyModule:
    """The module ``name``, imported on the first attribute read."""

    __slots__ = ("_name",)

    def __init__(self, name: str) -> None:
        self._name = name

    def __getattr__(self, attr: str) -> Any:
        module = sys.modules.get(self._name)
        if module is None:
            for fn in _BEFORE.pop(self._name, []):
                fn()
            module = importlib.import_module(self._name)
        return getattr(module, attr)

    def __repr__(self) -> str:
        return f"<lazy module {self._name!r}>"


def lazy_module(name: str) -> Any:
    """A :class:`LazyModule` of ``name`` (typed ``Any``: it reads as the module)."""
    return LazyModule(name)


__all__ = ["LazyModule", "before_first_import", "lazy_module"]
