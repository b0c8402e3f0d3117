"""Numba's on-disk cache made aware of the modules a compiled function reads beside its own.

Numba checks only the source file of a cached function: a kernel that reads the constants of
:mod:`granwave.core.layout`, or inlines a helper of another module, would otherwise be loaded
stale after an edit of that module. :func:`tie_caches` adds a digest of those files to the
cache's source stamp (internal numba API; if it moves, the cache keeps numba's default
behaviour). ``methods.kernels_cached`` reads only whether a cache index exists, which this does
not change.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from types import ModuleType


def tie_cache_to(func, *modules: ModuleType) -> None:
    """Make numba's on-disk cache of ``func`` (a dispatcher) depend on the source of ``modules``."""
    try:
        digest = hashlib.sha1(b"".join(Path(m.__file__).read_bytes() for m in modules)).hexdigest()
        cache_file = func._cache._cache_file
        cache_file._source_stamp = (cache_file._source_stamp, digest)
    except Exception:  # pragma: no cover - numba internals changed, or no cache
        pass


def tie_caches(namespace: dict, *modules: ModuleType) -> None:
    """:func:`tie_cache_to` for every cached compiled function defined in a module's
    ``namespace`` (its ``globals()``, called at the module's end)."""
    name = namespace["__name__"]
    for obj in list(namespace.values()):
        py_func = getattr(obj, "py_func", None)
        if py_func is not None and py_func.__module__ == name and hasattr(obj, "_cache"):
            tie_cache_to(obj, *modules)
