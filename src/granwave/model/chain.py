"""The granular chain and its striker: immutable, validated, SI units."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

from granwave.core.budget import check_memory, state_bytes
from granwave.core.errors import InputError, show
from granwave.core.units import STANDARD_GRAVITY
from granwave.core.validation import non_negative, positive
from granwave.model.contact import Dissipation, LinearDashpot, hertz_stiffness
from granwave.model.materials import Material, get_material

#: Chain dissipation gamma_c of the paper's Appendix (Eq. 15 fit, printed as -4.582 kg/s).
PAPER_CHAIN_DAMPING = 4.582


@dataclass(frozen=True)
class Chain:
    """A vertical chain of spheres, numbered 1..N from the struck end.

    Parameters
    ----------
    materials : tuple of Material
        Material of each bead (length N).
    radii : tuple of float
        Radius of each bead [m] (length N).
    damping : Dissipation
        Dissipation law of every bead-bead contact (and of the striker-bead contact), gamma_c.

    Notes
    -----
    A chain of 0 beads leaves the striker alone on the medium: the single-sphere impact of the
    Appendix (Eq. 16). Use :meth:`uniform` for a monodisperse chain; tapered, dimer or mass-defect chains are built by
    passing per-bead tuples or with :meth:`from_beads`.
    """

    materials: tuple[Material, ...]
    radii: tuple[float, ...]
    damping: Dissipation = field(default_factory=lambda: LinearDashpot(PAPER_CHAIN_DAMPING))

    def __post_init__(self) -> None:
        mats = tuple(get_material(m) for m in self.materials)
        radii = tuple(positive(f"chain.radii[{i}]", r, "m") for i, r in enumerate(self.radii))
        if len(mats) != len(radii):
            raise InputError(
                f"chain.materials has {len(mats)} entries but chain.radii has {len(radii)}"
            )
        if not isinstance(self.damping, Dissipation):
            raise InputError("chain.damping must be a Dissipation law (e.g. LinearDashpot(4.582))")
        object.__setattr__(self, "materials", mats)
        object.__setattr__(self, "radii", radii)

    @classmethod
    def uniform(
        cls,
        n_beads: int = 20,
        material: str | Material = "steel_440c",
        radius: float = 4.76e-3,
        damping: Dissipation | float | None = None,
    ) -> Chain:
        """A monodisperse chain (the paper's default: 20 beads of 440C, R = 4.76 mm, gamma_c)."""
        if isinstance(n_beads, bool) or not isinstance(n_beads, (int, float)) \
                or int(n_beads) != n_beads or n_beads < 0:
            raise InputError(f"chain.beads must be an integer >= 0, got {show(n_beads)}")
        mat = get_material(material)
        radius = positive("chain.radius", radius, "m")
        # (before the chain is built: 3e8 beads would take minutes, then fail; the run's own
        # estimate, granwave.solver.estimate, adds its record and its time)
        check_memory(state_bytes(int(n_beads) + 1), f"a run of {int(n_beads):,} beads",
                     "use fewer beads (chain.beads)")
        if cls is Chain:  # immutable: sweeps build the same chain for every point
            return _uniform_chain(int(n_beads), mat, radius, _as_law(damping))
        return cls((mat,) * int(n_beads), (radius,) * int(n_beads), _as_law(damping))

    @classmethod
    def from_beads(
        cls,
        beads: Sequence[tuple[str | Material, float]],
        damping: Dissipation | float | None = None,
    ) -> Chain:
        """A heterogeneous chain from ``[(material, radius), ...]`` listed from the struck end."""
        if isinstance(beads, (str, bytes)) or not hasattr(beads, "__iter__"):
            raise InputError(f"Chain.from_beads: beads must be a sequence of (material, radius) "
                             f"pairs, got {type(beads).__name__}")
        beads = list(beads)
        for i, b in enumerate(beads):
            if isinstance(b, (str, bytes)) or not hasattr(b, "__len__") or len(b) != 2:
                raise InputError(f"Chain.from_beads: beads[{i}] must be a (material, radius) pair, "
                                 f"got {show(b)}")
        return cls(tuple(m for m, _ in beads), tuple(r for _, r in beads), _as_law(damping))

    @property
    def n_beads(self) -> int:
        return len(self.radii)

    @property
    def masses(self) -> tuple[float, ...]:
        """Bead masses m = (4/3) pi R^3 rho [kg]."""
        return tuple(
            4.0 / 3.0 * math.pi * r**3 * m.density
            for m, r in zip(self.materials, self.radii, strict=True)
        )

    def contact_stiffness(self, i: int) -> float:
        """Hertz prefactor between beads i and i+1 (1-based) [N/m^1.5]."""
        return hertz_stiffness(
            self.materials[i - 1], self.radii[i - 1], self.materials[i], self.radii[i]
        )

    def to_dict(self) -> dict:
        return {
            "materials": [m.name for m in self.materials],
            "radii_m": list(self.radii),
            "damping": self.damping.to_dict(),
        }


@lru_cache(maxsize=256)
def _uniform_chain(n: int, material: Material, radius: float, damping: Dissipation) -> Chain:
    # (material, radius and damping are validated: the per-bead checks of __post_init__ would
    # take ~1.4 s a million beads before a long run could say what it will take)
    chain = object.__new__(Chain)
    for name, value in (("materials", (material,) * n), ("radii", (radius,) * n), ("damping", damping)):
        object.__setattr__(chain, name, value)
    return chain


def _as_law(damping: Dissipation | float | None) -> Dissipation:
    if damping is None:
        return LinearDashpot(PAPER_CHAIN_DAMPING)
    if isinstance(damping, Dissipation):
        return damping
    return LinearDashpot(non_negative("chain.damping", damping, "kg/s"))


@dataclass(frozen=True)
class Striker:
    """The impacting sphere (body 0).

    By default it is identical to the first bead of the chain and is dropped from 1 cm, as in the
    paper. Give either ``velocity`` [m/s] or ``drop_height`` [m] (v = sqrt(2 g h)), not both.
    ``material`` and ``radius`` set its contact with bead 1; ``mass`` [kg], if given, replaces the
    mass of that sphere (e.g. a heavy striker of the same contact geometry).
    """

    velocity: float | None = None
    drop_height: float | None = None
    material: Material | None = None
    radius: float | None = None
    mass_kg: float | None = None

    def __post_init__(self) -> None:
        if self.velocity is not None and self.drop_height is not None:
            raise InputError("striker: give either velocity or drop_height, not both")
        if self.velocity is not None:
            object.__setattr__(self, "velocity", positive("striker.velocity", self.velocity, "m/s"))
        if self.drop_height is not None:
            object.__setattr__(
                self, "drop_height", positive("striker.drop_height", self.drop_height, "m")
            )
        if self.radius is not None:
            object.__setattr__(self, "radius", positive("striker.radius", self.radius, "m"))
        if self.material is not None:
            object.__setattr__(self, "material", get_material(self.material))
        if self.mass_kg is not None:
            object.__setattr__(self, "mass_kg", positive("striker.mass_kg", self.mass_kg, "kg"))

    def impact_velocity(self) -> float:
        """Speed at impact [m/s]: ``velocity``, else sqrt(2 g h) with h = drop_height (1 cm)."""
        if self.velocity is not None:
            return self.velocity
        h = 0.01 if self.drop_height is None else self.drop_height
        return math.sqrt(2.0 * STANDARD_GRAVITY * h)

    def resolved(self, chain: Chain) -> tuple[Material, float]:
        """(material, radius) of the striker, defaulting to the first bead's."""
        return (
            self.material or chain.materials[0],
            self.radius if self.radius is not None else chain.radii[0],
        )

    def mass(self, chain: Chain) -> float:
        """Striker mass [kg]: ``mass_kg`` or that of its sphere."""
        if self.mass_kg is not None:
            return self.mass_kg
        mat, r = self.resolved(chain)
        return 4.0 / 3.0 * math.pi * r**3 * mat.density

    def to_dict(self, chain: Chain) -> dict:
        mat, r = self.resolved(chain)
        return {
            "velocity_m_per_s": self.impact_velocity(),
            "drop_height_m": self.drop_height,
            "material": mat.name,
            "mass_kg": self.mass(chain),
            "radius_m": r,
        }

