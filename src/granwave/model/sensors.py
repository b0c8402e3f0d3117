"""The sensor kinds: what each transducer measures, its unit, and how its reflected waves show.

The signals themselves are computed from results by :mod:`granwave.results.sensors`; the meaning
of each kind is told there and in docs/sensors.md.
"""

from __future__ import annotations

from granwave.core.errors import InputError
from granwave.model.options import SENSOR_KINDS

__all__ = ["QUANTITIES", "SENSOR_KINDS", "SIGNALS", "SIGNED_KINDS", "check_kind"]

#: unit and long name of each kind's signal
SIGNALS = {
    "force": ("N", "sensor force: mean of the two contact forces on the bead"),
    "velocity": ("m/s", "velocity of the sensor bead (toward the medium > 0)"),
    "acceleration": ("m/s^2", "acceleration of the sensor bead (toward the medium > 0): the net "
                              "force on it over its mass"),
    "base-force": ("N", "force under the medium (a load cell under the wall or base)"),
}
#: the quantity each kind's signal is, in words (axis labels, metric long names)
QUANTITIES = {"force": "force", "velocity": "velocity", "acceleration": "acceleration",
              "base-force": "base force"}
#: the kinds whose reflected waves are negative pulses (detected on -signal)
SIGNED_KINDS = ("velocity", "acceleration")


def check_kind(kind: str, where: str = "sensor_kind") -> str:
    """``kind`` if it is a sensor kind, else an :class:`InputError` naming the allowed ones."""
    if kind not in SENSOR_KINDS:
        raise InputError(f"{where} must be one of {', '.join(SENSOR_KINDS)}, got {kind!r}")
    return kind
