"""Plain JSON data from granwave's values (the CLI's ``--json``, the fit's stored summaries)."""

from __future__ import annotations

import math

__all__ = ["jsonable"]


def jsonable(obj):
    """Plain JSON data: non-finite floats as null, tuples as lists, NumPy scalars as numbers."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    item = getattr(obj, "item", None)
    if item is not None and getattr(obj, "ndim", None) == 0:
        obj = item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
