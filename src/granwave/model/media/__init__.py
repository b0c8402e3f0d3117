"""Linear elastic media adjacent to the last bead of the chain."""

from granwave.model.media.base import Medium, resolve_contact_damping
from granwave.model.media.layered import Layer, LayeredStack, LumpedStack, Rod
from granwave.model.media.wall import Wall

__all__ = ["Layer", "LayeredStack", "LumpedStack", "Medium", "Rod", "Wall", "resolve_contact_damping"]
