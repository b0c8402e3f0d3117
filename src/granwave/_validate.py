"""Small validation helpers shared by the model dataclasses."""

from __future__ import annotations

import math


def finite(field: str, value: float) -> float:
    """Return ``value`` as a float, raising if it is not a finite number."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{field} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{field} must be finite, got {value!r}")
    return x


def positive(field: str, value: float, unit: str = "") -> float:
    """Return ``value`` as a float, raising unless it is finite and > 0."""
    x = finite(field, value)
    if x <= 0.0:
        u = f" {unit}" if unit else ""
        raise ValueError(f"{field} must be > 0{u}, got {value!r}")
    return x


def non_negative(field: str, value: float, unit: str = "") -> float:
    """Return ``value`` as a float, raising unless it is finite and >= 0."""
    x = finite(field, value)
    if x < 0.0:
        u = f" {unit}" if unit else ""
        raise ValueError(f"{field} must be >= 0{u}, got {value!r}")
    return x


def in_range(field: str, value: float, lo: float, hi: float) -> float:
    """Return ``value`` as a float, raising unless lo < value < hi (open interval)."""
    x = finite(field, value)
    if not lo < x < hi:
        raise ValueError(f"{field} must lie in ({lo}, {hi}), got {value!r}")
    return x
