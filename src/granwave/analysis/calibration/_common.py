"""Argument checks shared by the calibration modules (SI units)."""

from __future__ import annotations

import math

from granwave.model.chain import STANDARD_GRAVITY


def _gravity(gravity: bool | float) -> float:
    g = STANDARD_GRAVITY if gravity is True else 0.0 if gravity is False else float(gravity)
    if not math.isfinite(g):
        raise ValueError(f"gravity must be finite, got {gravity!r}")
    return g


def _speed(speed: float) -> float:
    v = float(speed)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"speed must be a finite impact speed > 0 m/s, got {speed!r}")
    return v
