"""Materials: an immutable, validated record and the built-in table (Table 1 and 2 of the paper)."""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import cache, lru_cache
from importlib import resources

from granwave.core.errors import InputError, show
from granwave.core.validation import finite, in_range, positive


class UnknownMaterialError(InputError, KeyError):
    """Raised for a material name that is not in the built-in table."""

    def __str__(self) -> str:
        return str(self.args[0])


@dataclass(frozen=True)
class Material:
    """An isotropic linear elastic material, SI units.

    Parameters
    ----------
    name : str
        Identifier (built-in entries use lower-case keys such as ``"steel_440c"``).
    density : float
        Mass density rho [kg/m^3], > 0.
    youngs_modulus : float
        Young's modulus E [Pa], > 0.
    poisson_ratio : float
        Poisson's ratio nu, -1 < nu < 0.5.
    restitution : float, optional
        Measured restitution coefficient of a 440C sphere on this material (Table 2).
    wall_damping : float, optional
        Wall dashpot coefficient gamma_w [kg/s] as a positive dissipative magnitude (Table 2).
    source : str
        Where the numbers come from.
    yield_strength : float, optional
        Uniaxial (0.2 %) yield strength Y [Pa], for the onset of plasticity at a Hertz contact
        (p0 = 1.6 Y, :mod:`granwave.model.yielding`).
    """

    name: str
    density: float
    youngs_modulus: float
    poisson_ratio: float
    restitution: float | None = None
    wall_damping: float | None = None
    source: str = "user-defined"
    long_name: str = ""
    yield_strength: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise InputError(f"Material.name must be a non-empty string (the first argument), got "
                             f"{show(self.name)}: Material(name, density, youngs_modulus, "
                             "poisson_ratio, ...)")
        n = f"material {self.name!r}"
        if self.restitution is not None and self.wall_damping is not None \
                and self.source == "user-defined":
            raise InputError(f"{n}: give wall_damping or restitution, not both (as in a run "
                             "file); a restitution becomes gamma_w with "
                             "granwave.calibration.wall_damping_from_restitution(material, "
                             "restitution, speed)")
        object.__setattr__(self, "density", positive(f"{n}: density", self.density, "kg/m^3"))
        object.__setattr__(
            self, "youngs_modulus", positive(f"{n}: youngs_modulus", self.youngs_modulus, "Pa")
        )
        object.__setattr__(
            self, "poisson_ratio", in_range(f"{n}: poisson_ratio", self.poisson_ratio, -1.0, 0.5)
        )
        if self.restitution is not None:
            e = finite(f"{n}: restitution", self.restitution, "1")
            if not 0.0 < e <= 1.0:
                raise InputError(f"{n}: restitution must lie in (0, 1], got {self.restitution!r}")
            object.__setattr__(self, "restitution", e)
        if self.wall_damping is not None:
            g = finite(f"{n}: wall_damping", self.wall_damping, "kg/s")
            if g < 0:
                raise InputError(
                    f"{n}: wall_damping must be >= 0 kg/s (granwave takes the magnitude of the "
                    f"paper's negative coefficients), got {self.wall_damping!r}"
                )
            object.__setattr__(self, "wall_damping", g)
        if self.yield_strength is not None:
            object.__setattr__(
                self, "yield_strength", positive(f"{n}: yield_strength", self.yield_strength, "Pa")
            )

    @property
    def plane_strain_modulus(self) -> float:
        """E / (1 - nu^2) [Pa], the modulus that enters Hertz contact."""
        return self.youngs_modulus / (1.0 - self.poisson_ratio**2)

    @property
    def bar_wave_speed(self) -> float:
        """Longitudinal wave speed of a thin rod, c = sqrt(E / rho) [m/s]."""
        return math.sqrt(self.youngs_modulus / self.density)

    def with_modulus(self, youngs_modulus: float) -> Material:
        """A copy with another Young's modulus (as Fig. 4 sweeps it); other data kept."""
        return replace(self, youngs_modulus=youngs_modulus, source=self.source + " (E overridden)")


@lru_cache(maxsize=1)
def _table() -> dict[str, dict]:
    text = resources.files("granwave").joinpath("data/materials.toml").read_text("utf-8")
    return tomllib.loads(text)


@lru_cache(maxsize=1)
def _aliases() -> dict[str, str]:
    out = {}
    for key, row in _table().items():
        out[key] = key
        for a in row.get("aliases", []):
            out[a.lower()] = key
    return out


def builtin_aliases(name: str) -> list[str]:
    """The other names that :func:`get_material` takes for the built-in material ``name`` (its
    key or an alias; ``[]`` for another name), as the materials data lists them."""
    key = _aliases().get(str(name).strip().lower().replace("-", "_").replace(" ", "_"))
    return [] if key is None else list(_table()[key].get("aliases", []))


def builtin_names() -> list[str]:
    """The keys of the built-in materials, in table order."""
    return list(_table())


def get_material(name: str | Material) -> Material:
    """Look a built-in material up by name (case-insensitive; aliases accepted).

    A :class:`Material` passes through unchanged. An unknown name raises :class:`UnknownMaterialError` listing close
    matches and every valid name.
    """
    if isinstance(name, Material):
        return name
    key = str(name).strip().lower().replace("-", "_").replace(" ", "_")
    aliases = _aliases()
    if key not in aliases:
        close = difflib.get_close_matches(key, list(aliases), n=3, cutoff=0.5)
        hint = f" Did you mean {', '.join(close)}?" if close else ""
        raise UnknownMaterialError(
            f"unknown material {name!r}.{hint} Built-in materials: {', '.join(builtin_names())}"
        )
    return _builtin(aliases[key])


@cache
def _builtin(key: str) -> Material:
    """The built-in material ``key`` (built once: materials are immutable)."""
    row = _table()[key]
    return Material(
        name=key,
        density=row["density"],
        youngs_modulus=row["youngs_modulus"],
        poisson_ratio=row["poisson_ratio"],
        restitution=row.get("restitution"),
        wall_damping=row.get("wall_damping"),
        source=row.get("source", "") + (f"; Y: {row['yield_source']}" if "yield_source" in row else ""),
        long_name=row.get("name", key),
        yield_strength=row.get("yield_strength"),
    )


def builtin_materials() -> list[Material]:
    """Every built-in material, in table order."""
    return [get_material(k) for k in builtin_names()]


class MaterialTable:
    """Built-in materials plus the user's (by name), for the lookups of :func:`build_run`."""

    def __init__(self, user: Mapping[str, Material] | None = None):
        self.user = dict(user or {})

    def get(self, name, where: str) -> Material:
        if isinstance(name, Material):
            return name
        if not isinstance(name, str):
            raise InputError(f"{where}: expected a material name, got {show(name)}")
        key = name.strip()
        if not key:
            raise InputError(f"{where}: a material name is needed, got {show(name)}; built-in: "
                             f"{', '.join(builtin_names())}")
        if key in self.user:
            return self.user[key]
        try:
            return get_material(key)
        except UnknownMaterialError:
            known = [*self.user, *builtin_names()]
            close = difflib.get_close_matches(key.lower(), known, n=2, cutoff=0.5)
            hint = f" (did you mean {' or '.join(close)}?)" if close else ""
            raise InputError(f"{where}: unknown material {key!r}{hint}; built-in: "
                             f"{', '.join(builtin_names())}"
                             + (f"; yours: {', '.join(self.user)}" if self.user else "")
                             + " (define one in [materials.NAME])") from None
