"""Small validation helpers shared by the model dataclasses."""

from __future__ import annotations

import math

from granwave.core.errors import InputError, show
from granwave.core.units import parse_quantity

#: the largest magnitude of an input in SI units: far beyond any physical value here, and small
#: enough that its cube (a bead's volume) and its square stay finite
MAX_MAGNITUDE = 1e100


def finite(field: str, value: float, unit: str = "") -> float:
    """Return ``value`` as a float, raising if it is not a finite number (a bool is not one;
    ``unit``: a string may carry a unit of that dimension, ``"5 kg/s"``)."""
    value = _quantity(field, value, unit)
    if type(value).__name__ in ("bool", "bool_"):  # (True is 1 to float(): 1 m beads)
        raise InputError(f"{field} must be a number, got {show(value)}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{field} must be a number, got {show(value)}") from None
    if not math.isfinite(x):
        raise InputError(f"{field} must be finite, got {show(value)}")
    if abs(x) > MAX_MAGNITUDE:
        raise InputError(f"{field} = {x:g} is beyond any physical value (at most {MAX_MAGNITUDE:g} "
                         "in SI units): a unit or an exponent slipped?")
    return x


def _quantity(field: str, value, unit: str):
    """A string with a unit (``"4.76mm"``) in the SI unit ``unit``; other values unchanged."""
    if isinstance(value, str) and unit:
        return parse_quantity(value, unit, field)
    return value


def positive(field: str, value: float, unit: str = "") -> float:
    """Return ``value`` as a float, raising unless it is finite and > 0 (``unit``: a string may
    carry a unit of that dimension)."""
    x = finite(field, value, unit)
    if x <= 0.0:
        u = f" {unit}" if unit else ""
        raise InputError(f"{field} must be > 0{u}, got {show(value)}")
    return x


def non_negative(field: str, value: float, unit: str = "") -> float:
    """Return ``value`` as a float, raising unless it is finite and >= 0."""
    x = finite(field, value, unit)
    if x < 0.0:
        u = f" {unit}" if unit else ""
        raise InputError(f"{field} must be >= 0{u}, got {show(value)}")
    return x


def in_range(field: str, value: float, lo: float, hi: float) -> float:
    """Return ``value`` as a float, raising unless lo < value < hi (open interval)."""
    x = finite(field, value)
    if not lo < x < hi:
        raise InputError(f"{field} must lie in ({lo}, {hi}), got {show(value)}")
    return x
