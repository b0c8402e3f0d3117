"""The onset of plasticity at the Hertz contacts of a run.

Hertz theory holds while both bodies stay elastic. Under a sphere pressed on a sphere or a flat,
yield first starts below the surface when the peak contact pressure ``p0 = 3 F / (2 pi a^2)``
reaches 1.6 times the yield strength ``Y`` of the softer material (von Mises; Johnson, *Contact
Mechanics*, 1985, Sec. 6.2, for Poisson's ratio 0.3). With ``F = k delta^(3/2)`` and
``a = sqrt(R* delta)``, ``p0 = 3 k sqrt(delta) / (2 pi R*)``, so the largest overlap of every
contact, which the kernels keep, gives its largest pressure.

For a Hertzian impact the overlap scales as ``v^(4/5)`` and the pressure as ``v^(2/5)``, in a
chain as in a single collision (the undamped, gravity-free equations are invariant under that
scaling): the impact speed at which a contact reaches the limit is ``v (limit / p0)^(5/2)``, and the
drop height ``v^2 / (2 g)``. Gravity, the static preload and the dashpots break the scaling
slightly; the height is an estimate, stated as such.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from granwave.core.units import STANDARD_GRAVITY
from granwave.model.materials import Material

#: first yield of a Hertz contact: p0 = YIELD_ONSET x the yield strength of the softer body
YIELD_ONSET = 1.6


@dataclass(frozen=True)
class ContactYield:
    """The largest Hertz pressure of one contact against its yield onset."""

    link: int  # contact index (k: between bodies k-1 and k; the last: the medium)
    name: str  # e.g. "bead 20 / wall (ptfe)"
    softer: str  # the material that yields first
    peak_pressure_pa: float
    limit_pa: float  # YIELD_ONSET x Y of the softer material (an elastic-plastic contact: its p_y)
    #: the contact follows :class:`granwave.model.contact.ElasticPlastic`: yield is simulated, no warning
    plastic: bool = False

    @property
    def ratio(self) -> float:
        """peak pressure / yield onset (> 1: the contact yields)."""
        return self.peak_pressure_pa / self.limit_pa

    def onset_velocity(self, impact_velocity: float) -> float:
        """Impact speed at which this contact would start to yield (Hertz scaling) [m/s]."""
        return impact_velocity * self.ratio ** -2.5


def hertz_peak_pressure(stiffness, effective_radius, overlap):
    """p0 = 3 F / (2 pi a^2) of a Hertz contact F = k delta^(3/2) at the overlap ``delta`` [Pa]
    (numbers or arrays)."""
    return 3.0 * stiffness * np.sqrt(np.maximum(overlap, 0.0)) / (2.0 * math.pi * effective_radius)


def yield_limit(a: Material, b: Material | None) -> tuple[float, str] | None:
    """(1.6 Y, name) of the softer of two materials with a yield strength (None if neither has)."""
    known = [m for m in (a, b) if m is not None and m.yield_strength is not None]
    if not known:
        return None
    m = min(known, key=lambda x: x.yield_strength)
    return YIELD_ONSET * m.yield_strength, m.name


def contact_yields(prep, max_overlap: np.ndarray) -> list[ContactYield]:
    """Every Hertz contact of the prepared run ``prep`` whose materials have a yield strength
    (or that follows :class:`granwave.model.contact.ElasticPlastic`, against its p_y), from the largest
    overlap of each link (the Hertz pressure of that overlap: past yield an elastic-plastic
    contact's true peak pressure stays near p_y)."""
    table = _yield_table(prep)
    if not table:
        return []
    links, stiffness, r_eff = (np.array(col) for col in zip(*[(r[0], r[5], r[6]) for r in table],
                                                            strict=True))
    p0 = hertz_peak_pressure(stiffness, r_eff, max_overlap[links])
    return [ContactYield(j, name, softer, float(p), limit, plastic)
            for (j, name, softer, limit, plastic, _, _), p in zip(table, p0, strict=True)]


#: :func:`_yield_table` by the models (frozen, hashable; the assembly's arrays follow from them)
_TABLES: dict = {}


def _yield_table(prep) -> list[tuple]:
    key = (prep.chain, prep.medium, prep.striker)
    try:
        return _TABLES[key]
    except TypeError:  # (an unhashable model: no cache)
        return _build_yield_table(prep.chain, prep.medium, prep.striker, prep.asm)
    except KeyError:
        pass
    if len(_TABLES) > 256:
        _TABLES.clear()
    table = _TABLES[key] = _build_yield_table(prep.chain, prep.medium, prep.striker, prep.asm)
    return table


def _build_yield_table(chain, medium, striker, asm) -> list[tuple]:
    """(link, name, softer material, limit [Pa], plastic, stiffness, effective radius) of every
    contact that can yield: what does not depend on the run's overlaps."""
    lep = asm.lep

    def limit(j, a, b):
        lim = yield_limit(a, b)
        if lep is not None and j < len(lep) and lep[j, 0] > 0.0:
            return lep[j, 0], (lim[1] if lim is not None else "the contact"), True
        return (None, None, False) if lim is None else (*lim, False)

    s_mat, _ = striker.resolved(chain) if chain.n_beads else (striker.material, None)
    mats = [s_mat, *chain.materials]
    medium_mat = medium.contact_material
    out: list[tuple] = []
    n = chain.n_beads
    for j in range(1, n + 1):  # the striker on bead 1, bead j-1 on bead j
        ra, rb = asm.radii[j - 1], asm.radii[j]
        lim = limit(j, mats[j - 1], mats[j])
        if lim[0] is None or not asm.lk[j] > 0:
            continue
        r_eff = ra * rb / (ra + rb)
        name = "striker / bead 1" if j == 1 else f"bead {j - 1} / bead {j}"
        out.append((j, name, lim[1], float(lim[0]), lim[2], float(asm.lk[j]), float(r_eff)))
    link = asm.medium_link
    k = asm.lk[link] if link < asm.n_bodies else asm.tk
    lim = limit(link, mats[n], medium_mat)
    if lim[0] is not None and k > 0 and link < asm.n_bodies + 1:
        kind = {"Wall": "wall", "Rod": "rod"}.get(type(medium).__name__, "stack")
        out.append((link, f"bead {n} / {kind} ({medium_mat.name})", lim[1], float(lim[0]), lim[2],
                    float(k), float(asm.radii[n])))
    return out


def drop_height(velocity: float) -> float:
    """Drop height [m] of a free fall to ``velocity`` (standard gravity, as drop heights are
    converted elsewhere)."""
    return velocity * velocity / (2.0 * STANDARD_GRAVITY)


def yield_message(yields: list[ContactYield], impact_velocity: float) -> str | None:
    """One warning for the contacts that yield (the worst named), or None; elastic-plastic contacts
    (``plastic``) simulate their yield and are left out."""
    bad = sorted((y for y in yields if y.ratio > 1.0 and not y.plastic), key=lambda y: -y.ratio)
    if not bad:
        return None
    w = bad[0]
    v_y = w.onset_velocity(impact_velocity)
    others = f" (and {len(bad) - 1} other contact{'s' if len(bad) > 2 else ''})" if len(bad) > 1 else ""
    return (f"contact {w.name}{others}: the peak Hertz pressure {w.peak_pressure_pa / 1e6:.4g} MPa exceeds "
            f"the onset of yield of {w.softer}, 1.6 Y = {w.limit_pa / 1e6:.4g} MPa ({w.ratio:.2f} x): yield "
            "begins below the surface and the elastic (Hertz) model no longer holds exactly. By Hertz "
            f"scaling (p0 ~ v^2/5) yield starts at an impact of about {v_y:.3g} m/s, a drop height of "
            f"{drop_height(v_y) * 1e3:.3g} mm")


__all__ = ["ContactYield", "YIELD_ONSET", "contact_yields", "drop_height", "hertz_peak_pressure",
           "yield_limit", "yield_message"]
