"""The module paths before the layered layout: they still import, with a warning.

``import granwave.chain`` gives :mod:`granwave.model.chain` itself (the same module object, so
``isinstance`` and monkeypatching agree) and a :class:`DeprecationWarning` naming the new path.
The table is the whole deprecation path; docs/architecture.md lists it for readers.
"""

from __future__ import annotations

import importlib
import sys
import warnings
from importlib.machinery import ModuleSpec

#: old module path -> new module path (a package's submodules follow it)
MOVED: dict[str, str] = {
    "granwave.errors": "granwave.core.errors",
    "granwave.units": "granwave.core.units",
    "granwave._validate": "granwave.core.validation",
    "granwave._workers": "granwave.core.workers",
    "granwave.examples": "granwave.core.examples",
    "granwave.materials": "granwave.model.materials",
    "granwave.contact": "granwave.model.contact",
    "granwave.yielding": "granwave.model.yielding",
    "granwave.chain": "granwave.model.chain",
    "granwave.options": "granwave.model.options",
    "granwave.media": "granwave.model.media",
    "granwave.sensors": "granwave.results.sensors",
    "granwave.parameters": "granwave.config.paths",
    "granwave.solver.measure": "granwave.metrics.measure",
    "granwave.solver._layout": "granwave.core.layout",
    "granwave.features": "granwave.analysis.features",
    "granwave.theory": "granwave.analysis.theory",
    "granwave.calibration": "granwave.analysis.calibration",
    "granwave.studies": "granwave.study.studies",
    "granwave.sweep": "granwave.study.sweep",
    "granwave.inverse": "granwave.study.inverse",
    "granwave.cli": "granwave.present.cli",
    "granwave.explore": "granwave.present.explore",
}


def new_name(name: str) -> str | None:
    """The current path of an old module path ``name`` (None: not moved)."""
    for old, new in MOVED.items():
        if name == old or name.startswith(old + "."):
            return new + name[len(old):]
    return None


class _Alias:
    """A meta path finder and loader of the old paths (no importlib.abc: it costs 40 ms at import)."""

    def find_spec(self, name, path=None, target=None):
        new = new_name(name) if name.startswith("granwave.") else None
        return None if new is None else ModuleSpec(name, self, origin=new)

    def create_module(self, spec):
        return None

    def exec_module(self, module) -> None:
        new = module.__spec__.origin
        warnings.warn(f"{module.__name__} is now {new}; the old path will be removed", DeprecationWarning,
                      stacklevel=2)
        # the import system returns what sys.modules holds under the old name: the module itself
        sys.modules[module.__name__] = importlib.import_module(new)


def install() -> None:
    """Put the old paths' finder first on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _Alias) for f in sys.meta_path):
        sys.meta_path.insert(0, _Alias())


install()
