"""Linear elastic media adjacent to the last bead of the chain."""

from granwave.media.base import Medium, resolve_contact_damping
from granwave.media.layered import Layer, LayeredStack, LumpedStack, Rod
from granwave.media.wall import Wall

__all__ = ["Layer", "LayeredStack", "LumpedStack", "Medium", "Rod", "Wall", "resolve_contact_damping"]
