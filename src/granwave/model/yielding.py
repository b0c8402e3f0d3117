"""The onset of plasticity at the Hertz contacts of a run.

Hertz theory holds while both bodies stay elastic. Under a sphere pressed on a sphere or a flat,
yield first starts below the surface when the peak contact pressure ``p0 = 3 F / (2 pi a^2)``
reaches 1.6 times the yield strength ``Y`` of the softer material (von Mises; Johnson, *Contact
Mechanics*, 1985, Sec. 6.2, for Poisson's ratio 0.3). With ``F = k delta^(3/2)`` and
``a = sqrt(R* delta)``, ``p0 = 3 k sqrt(delta) / (2 pi R*)``, so the largest overlap of every
contact, which the kernels keep, gives its largest pressure.

For a Hertzian impact the overlap scales as ``v^(4/5)``, the force as ``v^(6/5)`` and the
pressure as ``v^(2/5)``, in a chain as in a single collision (the undamped, gravity-free equations
are invariant under that scaling). A contact that also carries a static load ``F_s`` (the weight of
the beads above it, the precompression) keeps it at any impact speed: its peak force is ``F_s +
F_d`` with the dynamic part ``F_d ~ v^(6/5)``. Since ``p0 ~ F^(1/3)`` on a given contact, with
``r = p0 / limit`` at the impact speed ``v`` and ``s = p_s / limit`` of the static load alone, the
impact speed at which the contact reaches the limit is (:func:`onset_speed`)

    v_y = v ((1 - s^3) / (r^3 - s^3))^(5/6)          (s = 0: v r^(-5/2))

and ``v_y = 0`` where ``s >= 1``: the static load alone yields the contact, whatever the drop
height. The drop height is ``v_y^2 / (2 g)``. The same function serves the simulation (``r`` from
the largest overlap of the run) and the closed form of :func:`granwave.analysis.theory.yield_onset`
(``r`` from two free Hertz impacts). The dashpots break the scaling (they lower the peak the
more the slower the impact): the height is an estimate, stated as such (docs/model.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from granwave.core.units import STANDARD_GRAVITY, format_quantity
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
    #: the Hertz pressure of the contact's static load alone (the weight above it, the precompression)
    static_pressure_pa: float = 0.0

    @property
    def ratio(self) -> float:
        """peak pressure / yield onset (> 1: the contact yields)."""
        return self.peak_pressure_pa / self.limit_pa

    @property
    def static_ratio(self) -> float:
        """static pressure / yield onset (>= 1: the static load alone yields the contact)."""
        return self.static_pressure_pa / self.limit_pa

    def onset_velocity(self, impact_velocity: float) -> float:
        """Impact speed at which this contact would start to yield [m/s] (:func:`onset_speed`)."""
        return onset_speed(impact_velocity, self.ratio, self.static_ratio)


def onset_speed(impact_velocity: float, ratio: float, static_ratio: float = 0.0) -> float:
    """The impact speed at which a contact reaches its yield onset [m/s] (module docstring).

    Parameters
    ----------
    impact_velocity
        The impact speed at which the peak pressure was found [m/s].
    ratio
        Peak pressure / yield onset at that speed (static load included).
    static_ratio
        Pressure of the static load alone / yield onset.

    Returns
    -------
    float
        ``v ((1 - s^3) / (r^3 - s^3))^(5/6)``; 0 where the static load alone reaches the onset
        (``s >= 1``), ``inf`` where the impact adds no pressure.
    """
    s3 = static_ratio**3
    if s3 >= 1.0:
        return 0.0
    dynamic = ratio**3 - s3
    if not dynamic > 0.0:
        return math.inf
    return impact_velocity * ((1.0 - s3) / dynamic) ** (5.0 / 6.0)


def hertz_peak_pressure(stiffness, effective_radius, overlap):
    """p0 = 3 F / (2 pi a^2) of a Hertz contact F = k delta^(3/2) at the overlap ``delta`` [Pa]
    (numbers or arrays)."""
    return 3.0 * stiffness * np.sqrt(np.maximum(overlap, 0.0)) / (2.0 * math.pi * effective_radius)


def hertz_load_pressure(stiffness, effective_radius, load):
    """p0 of a Hertz contact under the force ``load`` [N]: the pressure at the overlap
    ``(F / k)^(2/3)`` [Pa] (numbers or arrays)."""
    overlap = (np.maximum(load, 0.0) / stiffness) ** (2.0 / 3.0)
    return hertz_peak_pressure(stiffness, effective_radius, overlap)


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
    contact's true peak pressure stays near p_y) and from its static load (the external forces,
    gravity and the precompression, on the beads above it: :attr:`ContactYield.static_pressure_pa`)."""
    table = _yield_table(prep)
    if not table:
        return []
    links, stiffness, r_eff = (np.array(col) for col in zip(*[(r[0], r[5], r[6]) for r in table],
                                                            strict=True))
    p0 = hertz_peak_pressure(stiffness, r_eff, max_overlap[links])
    # (link j carries the external forces of beads 1..j-1; the striker's is its own)
    above = np.concatenate([[0.0], np.cumsum(prep.asm.fext[1:prep.asm.n_beads + 1])])
    p_s = hertz_load_pressure(stiffness, r_eff, above[links - 1])
    return [ContactYield(j, name, softer, float(p), limit, plastic, float(ps))
            for (j, name, softer, limit, plastic, _, _), p, ps in zip(table, p0, p_s, strict=True)]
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


#: the most characters of the one-line warning (:func:`yield_line`)
LINE_LIMIT = 200
#: where the warning sends the reader
DOCS_PAGE = "docs/model.md#plasticity"


def onset_velocities(yields: list[ContactYield], impact_velocity: float) -> list[float]:
    """Each contact's impact speed of yield onset [m/s] (:meth:`ContactYield.onset_velocity`)."""
    return [y.onset_velocity(impact_velocity) for y in yields]


def yield_summary(yields: list[ContactYield], impact_velocity: float, *,
                  elastic: bool = False, onsets: list[float] | None = None) -> dict | None:
    """The worst contact of a run against its yield onset, as plain data (None without a contact
    that can yield): ``contact``, ``softer`` (the material that yields first), ``ratio``,
    ``static_ratio``, ``peak_pressure_pa``, ``onset_pressure_pa``, ``plastic``; where yield
    starts first (the lowest onset speed of all contacts: with static loads not always the worst
    contact's): ``onset_velocity_m_s``, ``onset_drop_height_m``, ``onset_contact``; and
    ``others``, how many more elastic contacts pass their onset. ``elastic``: of the elastic
    contacts only (elastic-plastic ones simulate their yield). ``onsets``: the contacts' onset
    speeds where already computed (:func:`onset_velocities`)."""
    pool = [y for y in yields if not y.plastic] if elastic else yields
    if not pool:
        return None
    w = max(pool, key=lambda y: y.ratio)
    onsets = onset_velocities(yields, impact_velocity) if onsets is None else onsets
    chosen = {id(y) for y in pool}
    v_y, first = min((v, y.name) for y, v in zip(yields, onsets, strict=True) if id(y) in chosen)
    past = [y for y in yields if y.ratio > 1.0 and not y.plastic and y is not w]
    return {"contact": w.name, "softer": w.softer, "ratio": w.ratio, "static_ratio": w.static_ratio,
            "peak_pressure_pa": w.peak_pressure_pa, "onset_pressure_pa": w.limit_pa,
            "onset_velocity_m_s": v_y, "onset_drop_height_m": drop_height(v_y), "onset_contact": first,
            "plastic": w.plastic, "others": len(past)}


def yield_attributes(yields: list[ContactYield], impact_velocity: float,
                     onsets: list[float] | None = None) -> dict:
    """The result attributes of the yield check (empty without a contact that can yield).

    The worst contact (:func:`yield_summary`): ``max_contact_pressure_pa``,
    ``max_contact_pressure_contact``, ``yield_onset_ratio``, ``yield_onset_static_ratio``,
    ``yield_onset_material``; where yield starts first: ``yield_onset_velocity_m_s``,
    ``yield_onset_drop_height_m``, ``yield_onset_contact``; every
    contact that can yield, one list entry each: ``yield_contacts`` (names), ``yield_ratios``,
    ``yield_static_ratios``, ``yield_peak_pressures_pa``, ``yield_onset_pressures_pa`` (1.6 Y or
    p_y), ``yield_onset_velocities_m_s``, ``yield_onset_drop_heights_m``, ``yield_plastic``
    (1: the contact follows the elastic-plastic law and simulates its yield).
    """
    v = onset_velocities(yields, impact_velocity) if onsets is None else onsets
    w = yield_summary(yields, impact_velocity, onsets=v)
    if w is None:
        return {}
    return {
        "max_contact_pressure_pa": w["peak_pressure_pa"], "max_contact_pressure_contact": w["contact"],
        "yield_onset_ratio": w["ratio"], "yield_onset_static_ratio": w["static_ratio"],
        "yield_onset_material": w["softer"], "yield_onset_velocity_m_s": w["onset_velocity_m_s"],
        "yield_onset_drop_height_m": w["onset_drop_height_m"], "yield_onset_contact": w["onset_contact"],
        "yield_contacts": [y.name for y in yields],
        "yield_ratios": [y.ratio for y in yields],
        "yield_static_ratios": [y.static_ratio for y in yields],
        "yield_peak_pressures_pa": [y.peak_pressure_pa for y in yields],
        "yield_onset_pressures_pa": [y.limit_pa for y in yields],
        "yield_onset_velocities_m_s": v,
        "yield_onset_drop_heights_m": [drop_height(x) for x in v],
        "yield_plastic": [int(y.plastic) for y in yields],
    }


def yield_report(attrs) -> dict | None:
    """The yield check of a result's attributes (:func:`yield_attributes`) as plain data for
    ``--json``: the worst contact's figures and ``contacts``, one mapping per contact; None
    when the run has no contact that can yield."""
    if "yield_contacts" not in attrs:
        return None

    def listed(key):  # (a one-entry list comes back from netCDF as a scalar)
        return list(np.atleast_1d(attrs[key]).tolist())

    keys = {"contact": "yield_contacts", "ratio": "yield_ratios", "static_ratio": "yield_static_ratios",
            "peak_pressure_pa": "yield_peak_pressures_pa", "onset_pressure_pa": "yield_onset_pressures_pa",
            "onset_velocity_m_s": "yield_onset_velocities_m_s",
            "onset_drop_height_m": "yield_onset_drop_heights_m", "plastic": "yield_plastic"}
    columns = {k: listed(a) for k, a in keys.items()}
    contacts = [dict(zip(columns, row, strict=True)) for row in zip(*columns.values(), strict=True)]
    for c in contacts:
        c["plastic"] = bool(c["plastic"])
    worst = {k: attrs[a] for k, a in (
        ("contact", "max_contact_pressure_contact"), ("softer", "yield_onset_material"),
        ("ratio", "yield_onset_ratio"), ("static_ratio", "yield_onset_static_ratio"),
        ("onset_velocity_m_s", "yield_onset_velocity_m_s"),
        ("onset_drop_height_m", "yield_onset_drop_height_m"), ("onset_contact", "yield_onset_contact"))
        if a in attrs}
    return {**worst, "yields": bool(any(c["ratio"] > 1.0 and not c["plastic"] for c in contacts)),
            "contacts": contacts}


def yield_line(summary: dict, runs: int = 1, limit: int = LINE_LIMIT) -> str:
    """The one-line warning (at most ``limit`` characters) of a :func:`yield_summary`: the worst
    contact's ratio to its onset, where yield starts, the docs page. ``runs`` > 1: the worst of
    that many runs past their onset (a command's one line for all its runs)."""
    r, s = summary["ratio"], summary["static_ratio"]
    others = summary.get("others", 0)
    where = f"{summary['softer']} at {summary['contact']}"
    also = f" (and {others} other contact{'s' if others > 1 else ''})" if others else ""
    runs_text = f" (the worst of {runs} runs)" if runs > 1 else ""
    first = summary.get("onset_contact", summary["contact"])
    if s >= 1.0:
        onset = f"its static load alone is {s:.2f} x (yield at any drop height)"
    elif summary["onset_velocity_m_s"] == 0.0:
        onset = f"{first} yields under its static load alone (at any drop height)"
    else:
        onset = f"yield starts near a {format_quantity(summary['onset_drop_height_m'], 'm', 2)} drop"
        if first != summary["contact"]:
            onset += f" (at {first})"
    head = f"peak contact pressure {r:.2f} x the yield onset (1.6 Y) of {where}"
    docs = f"; see {DOCS_PAGE}"
    for text in (head + also + runs_text + f"; {onset}" + docs, head + runs_text + f"; {onset}" + docs,
                 head + runs_text + f"; {onset}", head + f"; {onset}"):
        if len(text) <= limit:
            return text
    return text[:limit - 3] + "..."


def yield_message(yields: list[ContactYield], impact_velocity: float,
                  summary: dict | None = None) -> str | None:
    """The one-line warning for the contacts that yield (the worst named: :func:`yield_line`), or
    None; elastic-plastic contacts (``plastic``) simulate their yield and are left out.
    ``summary``: their :func:`yield_summary` (``elastic=True``) where already computed."""
    summary = yield_summary(yields, impact_velocity, elastic=True) if summary is None else summary
    if summary is None or not summary["ratio"] > 1.0:
        return None
    return yield_line(summary)


__all__ = ["ContactYield", "DOCS_PAGE", "LINE_LIMIT", "YIELD_ONSET", "contact_yields", "drop_height",
           "hertz_load_pressure", "hertz_peak_pressure", "onset_speed", "onset_velocities", "yield_attributes",
           "yield_limit", "yield_line", "yield_message", "yield_report", "yield_summary"]
