"""The semi-infinite wall: an immovable Hertzian half-space."""

from __future__ import annotations

from dataclasses import dataclass

from granwave.model.contact import Dissipation
from granwave.model.materials import Material, get_material
from granwave.model.media.base import replace_material_modulus, resolve_contact_damping


@dataclass(frozen=True)
class Wall:
    """An immovable elastic half-space (Sec. III: the 76.2 mm x 19.1 mm cylinders).

    Parameters
    ----------
    material : Material or str
        Wall material (E_w, nu_w enter A|_w of Eq. 1).
    damping : Dissipation, float or None
        gamma_w; None takes the material's Table 2 value.
    """

    material: Material
    damping: Dissipation | float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "material", get_material(self.material))

    @property
    def contact_material(self) -> Material:
        return self.material

    def with_contact_modulus(self, youngs_modulus: float) -> Wall:
        return replace_material_modulus(self, "material", youngs_modulus)

    def to_dict(self) -> dict:
        return {
            "kind": "wall",
            "material": _material_dict(self.material),
            "damping": resolve_contact_damping(self).to_dict(),
        }


def _material_dict(m: Material) -> dict:
    return {
        "name": m.name,
        "density": m.density,
        "youngs_modulus": m.youngs_modulus,
        "poisson_ratio": m.poisson_ratio,
    }
