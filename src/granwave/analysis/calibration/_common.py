"""Argument checks shared by the calibration modules (SI units): those of
:mod:`granwave.model.restitution`, re-exported."""

from __future__ import annotations

from granwave.model.restitution import _gravity, _speed

__all__ = ["_gravity", "_speed"]
