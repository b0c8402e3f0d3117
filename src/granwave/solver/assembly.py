"""Turn model objects into the flat arrays the kernels integrate (bodies, links, medium)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from granwave.core import layout as L
from granwave.core.errors import InputError
from granwave.model.chain import STANDARD_GRAVITY, Chain, Striker
from granwave.model.contact import Dissipation, ElasticPlastic, effective_radius, hertz_stiffness
from granwave.model.media import LayeredStack, LumpedStack, Rod, Wall, resolve_contact_damping

INITIAL_STATES = ("static", "touching")


@dataclass
class Assembly:
    """Everything the integrator needs, as arrays (SI units)."""

    mass: np.ndarray
    fext: np.ndarray
    u0: np.ndarray
    v0: np.ndarray
    lkind: np.ndarray
    lk: np.ndarray
    lgam: np.ndarray
    lalp: np.ndarray
    n_beads: int
    clip: bool
    term: int
    tk: float
    tgam: float
    talp: float
    toff: float
    zl: np.ndarray
    tau: np.ndarray
    a_st: np.ndarray
    b_st: np.ndarray
    utop0: float
    fixed_base: bool
    radii: np.ndarray  # body radii (inf for medium nodes), for overlap checks
    lumped_dx: np.ndarray  # element lengths of a lumped medium (empty otherwise)
    lumped_c: np.ndarray  # wave speeds of those elements
    static_load: float  # static force on the medium [N]
    impact_velocity: float
    #: per link j (0..nb, nb the terminal link): (p_y [Pa], R* [m]) of an elastic-plastic
    #: (Thornton) contact, p_y = 0 for an elastic one; None: no plastic link
    lep: np.ndarray | None = None

    @property
    def plastic(self) -> bool:
        """Whether any contact follows :class:`granwave.model.contact.ElasticPlastic`."""
        return self.lep is not None and bool(np.any(self.lep[:, 0] > 0.0))

    def plastic_table(self) -> np.ndarray:
        """``lep``, or zeros of shape (nb + 1, 2) for an elastic assembly (the kernels' input)."""
        if self.lep is not None:
            return self.lep
        return np.zeros((self.n_bodies + 1, 2))

    @property
    def n_bodies(self) -> int:
        return self.mass.shape[0]

    @property
    def n_layers(self) -> int:
        return self.zl.shape[0]

    @property
    def medium_link(self) -> int:
        """Index of the link between the last bead and the medium."""
        return self.n_beads + 1

    @property
    def n_chain_links(self) -> int:
        """Links 1..N are chain contacts (striker-bead 1, bead-bead)."""
        return self.n_beads

    @property
    def top_rest(self) -> float:
        """The medium top's displacement at t = 0 from the unloaded medium [m] (the static
        compression of a rod or stack; 0 for a wall)."""
        if self.term == L.TERM_DALEMBERT:
            return self.utop0
        if self.term in (L.TERM_SPRING, L.TERM_DASHPOT):  # a lumped stack: its top node
            return float(self.u0[self.n_beads + 1])
        return 0.0

    def initial_overlaps(self) -> np.ndarray:
        """Overlap of every link j = 1..nb at t = 0 [m] (index 0 unused): the static overlaps of a
        settled chain, zeros from a touching start."""
        d0 = np.zeros(self.n_bodies + 1)
        d0[1:-1] = self.u0[:-1] - self.u0[1:]
        if self.term in (L.TERM_WALL, L.TERM_DALEMBERT):
            d0[-1] = self.u0[-1] - self.top_rest
        return d0


@dataclass(frozen=True)
class _ChainPart:
    """What the chain and the striker's geometry alone fix (shared by every point of a sweep
    that varies the medium, the impact velocity or the damping)."""

    mats: tuple
    radii: tuple
    masses: tuple
    lkind: tuple
    lk: tuple
    lgam: tuple
    lalp: tuple
    fext: tuple
    load: tuple  # static load on link j (j = 2..N+1)
    delta: tuple  # static overlap of the bead-bead links j = 2..N (the last one: per medium)
    ep: tuple = ()  # (p_y, R*) of the links 1..N when the chain's law is ElasticPlastic


_CHAIN_PARTS: dict[tuple, tuple[object, _ChainPart]] = {}
#: the body and link arrays of a chain on a wall, by (chain part, wall stiffness, impact
#: velocity): a sweep over wall damping or material reuses them (the kernels never write to them)
_WALL_ARRAYS: dict[tuple, tuple[object, dict]] = {}
_EMPTY = np.zeros(0)
_STIFFNESS: dict[tuple, tuple[object, object, float]] = {}


def _stiffness(mat_a, r_a, mat_b, r_b) -> float:
    """:func:`hertz_stiffness`, remembered by the identity of the (immutable) materials."""
    key = (id(mat_a), r_a, id(mat_b), r_b)
    hit = _STIFFNESS.get(key)
    if hit is not None and hit[0] is mat_a and hit[1] is mat_b:
        return hit[2]
    k = hertz_stiffness(mat_a, r_a, mat_b, r_b)
    if len(_STIFFNESS) > 4096:
        _STIFFNESS.clear()
    _STIFFNESS[key] = (mat_a, mat_b, k)
    return k


def _chain_part(chain: Chain, s_mat, s_rad, s_mass, g, precompression, initial) -> _ChainPart:
    """The chain's arrays, remembered by the identity of the (immutable) chain."""
    key = (id(chain), id(s_mat), s_rad, s_mass, g, precompression, initial)
    hit = _CHAIN_PARTS.get(key)
    if hit is not None and hit[0] is chain and hit[1].mats[0] is s_mat:
        return hit[1]
    n = chain.n_beads
    mats = (s_mat, *chain.materials)
    radii = (s_rad, *chain.radii)
    masses = [4.0 / 3.0 * math.pi * r**3 * m.density for m, r in zip(mats, radii, strict=True)]
    if s_mass is not None:
        masses[0] = s_mass
    law_c: Dissipation = chain.damping
    lk = [0.0] + [_stiffness(mats[j - 1], radii[j - 1], mats[j], radii[j]) for j in range(1, n + 1)]
    fext = [mi * g for mi in masses]
    if n >= 1:
        fext[1] += precompression
    # static loads carried by the contacts below each bead (striker excluded)
    load = [0.0] * (n + 2)
    acc = precompression
    for j in range(2, n + 2):
        acc += masses[j - 1] * g
        load[j] = acc
    if initial == "touching":
        load = [0.0] * (n + 2)
    ep: tuple = ()
    if isinstance(law_c, ElasticPlastic):
        ep = tuple((law_c.yield_pressure(mats[j - 1], mats[j]),
                    effective_radius(radii[j - 1], radii[j])) for j in range(1, n + 1))
    delta = [0.0] * (n + 2)
    for j in range(2, n + 1):
        delta[j] = _static_overlap(load[j], lk[j], ep[j - 1] if ep else None)
    part = _ChainPart(mats, radii, tuple(masses), (L.HERTZ,) * (n + 1), tuple(lk),
                      (0.0,) + tuple(law_c.kernel_coefficient(k) for k in lk[1:]),
                      (0.0,) + (law_c.exponent,) * n,
                      tuple(fext), tuple(load), tuple(delta), ep)
    if len(_CHAIN_PARTS) > 256:
        _CHAIN_PARTS.clear()
    _CHAIN_PARTS[key] = (chain, part)
    return part


def assemble(
    chain: Chain,
    medium,
    striker: Striker,
    *,
    gravity: bool | float = True,
    initial: str = "static",
    precompression: float = 0.0,
    clip: bool = True,
) -> Assembly:
    """Build the arrays for ``chain`` + ``striker`` pressing on ``medium``.

    Bodies: 0 striker, 1..N beads, then lumped medium nodes. ``initial="static"`` starts the beads
    in static equilibrium under gravity and the precompression force (applied to bead 1); the
    striker touches bead 1 with its impact velocity.
    """
    if initial not in INITIAL_STATES:
        raise InputError(f"initial must be one of {INITIAL_STATES}, got {initial!r}")
    try:
        precompression = float(precompression)
    except (TypeError, ValueError):
        raise InputError(f"precompression must be a force in N, got {precompression!r}") from None
    if not math.isfinite(precompression) or precompression < 0:
        raise InputError(f"precompression must be a finite force >= 0 N, got {precompression!r}")
    if isinstance(gravity, (bool, np.bool_)):
        g = STANDARD_GRAVITY if gravity else 0.0
    else:
        try:
            g = float(gravity)
        except (TypeError, ValueError):
            raise InputError(f"gravity must be True, False or g in m/s^2, got {gravity!r}") from None
    if not math.isfinite(g) or g < 0:
        raise InputError(f"gravity must be a finite g >= 0 m/s^2 (along the chain, towards the "
                         f"medium), got {gravity!r}")
    if chain.n_beads == 0 and precompression > 0:
        raise InputError("precompression needs at least one bead (it acts on bead 1)")
    if chain.n_beads == 0 and (striker.material is None or striker.radius is None):
        raise InputError("a chain of 0 beads needs a striker with its own material and radius "
                         "(striker=Striker(material=..., radius=...))")

    if not isinstance(medium, (Wall, Rod, LayeredStack, LumpedStack)):
        raise InputError(
            f"medium must be a Wall, Rod, LayeredStack or LumpedStack, got {type(medium).__name__}"
        )
    n = chain.n_beads
    s_mat, s_rad = (striker.material, striker.radius) if n == 0 else striker.resolved(chain)
    cp = _chain_part(chain, s_mat, s_rad, striker.mass_kg, g, precompression, initial)
    law_w: Dissipation = resolve_contact_damping(medium)
    # (p_y, R*) of an elastic-plastic contact of the last bead with the medium
    ep_med = ((law_w.yield_pressure(cp.mats[-1], medium.contact_material), cp.radii[-1])
              if isinstance(law_w, ElasticPlastic) else None)
    k_med = _stiffness(cp.mats[-1], cp.radii[-1], medium.contact_material, math.inf)
    v_imp = striker.impact_velocity()
    if isinstance(medium, Wall):
        key = (id(cp), k_med, v_imp, ep_med)
        hit = _WALL_ARRAYS.get(key)
        if hit is not None and hit[0] is cp:
            arrays = hit[1]
        else:
            arrays = _body_arrays(cp, n, k_med, v_imp, 0.0, [], [], list(cp.lkind), list(cp.lk),
                                  list(cp.lgam), list(cp.lalp), ep_med)
            if len(_WALL_ARRAYS) > 256:
                _WALL_ARRAYS.clear()
            _WALL_ARRAYS[key] = (cp, arrays)
        arrays = {k: a.copy() for k, a in arrays.items()}  # (an Assembly's arrays are its own)
        lep = _plastic_table(cp, n, n + 1, ep_med)
        return Assembly(**arrays, lep=lep, n_beads=n, clip=bool(clip), term=L.TERM_WALL, tk=float(k_med),
                        tgam=float(law_w.kernel_coefficient(k_med)), talp=float(law_w.exponent), toff=0.0,
                        zl=_EMPTY, tau=_EMPTY, a_st=_EMPTY, b_st=_EMPTY, utop0=0.0,
                        fixed_base=True, lumped_dx=_EMPTY, lumped_c=_EMPTY,
                        static_load=float(cp.load[n + 1]) if n >= 1 else 0.0,
                        impact_velocity=v_imp)
    load = cp.load
    lkind = list(cp.lkind)
    lk = list(cp.lk)
    lgam = list(cp.lgam)
    lalp = list(cp.lalp)
    p0 = float(load[n + 1]) if n >= 1 else 0.0

    zl = tau = a_st = b_st = lumped_dx = lumped_c = _EMPTY
    utop0 = 0.0
    fixed_base = True
    toff = 0.0
    node_u: list = []
    node_m: list[float] = []
    if isinstance(medium, (Rod, LayeredStack)):
        layers = medium.layers
        zl = np.array([lay.impedance for lay in layers])
        tau = np.array([lay.transit_time for lay in layers])
        a_st = p0 / (2.0 * zl)
        b_st = -p0 / (2.0 * zl)
        fixed_base = medium.base == "fixed"
        # static compression of the column (for an absorbing base: of the finite layers above it,
        # the same reference as the lumped twin's)
        utop0 = p0 * sum(1.0 / lay.axial_stiffness for lay in layers)
        term, tk, talp = L.TERM_DALEMBERT, k_med, law_w.exponent
        tgam = law_w.kernel_coefficient(k_med)
    elif isinstance(medium, LumpedStack):
        # nodes at the top of every element; springs between nodes and to the base
        springs: list[float] = []
        dxs: list[float] = []
        cs: list[float] = []
        elem_m: list[float] = []
        for lay, ne in zip(medium.layers, medium.elements_per_layer, strict=True):
            dx = lay.length / ne
            for _ in range(ne):
                springs.append(lay.material.youngs_modulus * lay.area / dx)
                elem_m.append(lay.material.density * lay.area * dx)
                dxs.append(dx)
                cs.append(lay.wave_speed)
        ne_tot = len(springs)
        node_m = [0.5 * elem_m[0]] + [0.5 * (elem_m[i - 1] + elem_m[i]) for i in range(1, ne_tot)]
        fixed_base = medium.base == "fixed"
        if fixed_base:
            # node i sits above springs i..ne-1
            comp = np.cumsum([p0 / k for k in springs[::-1]])[::-1]
            node_u = list(comp)
            term, tk, tgam = L.TERM_SPRING, springs[-1], 0.0
        else:
            # the last spring ends on a bottom node (half of the last element's mass) that a
            # dashpot of the bottom layer's impedance rho c S ties to the ground: a non-reflecting
            # end, second order like the fixed one
            comp = np.cumsum([p0 / k for k in springs[::-1]])[::-1]
            node_u = [*comp, 0.0]
            node_m.append(0.5 * elem_m[-1])
            term, tk, tgam = L.TERM_DASHPOT, 0.0, medium.layers[-1].impedance
            toff = p0
        talp = 0.0
        lkind.append(L.HERTZ)
        lk.append(k_med)
        lgam.append(law_w.kernel_coefficient(k_med))
        lalp.append(law_w.exponent)
        for i in range(1, ne_tot + (0 if fixed_base else 1)):
            lkind.append(L.SPRING)
            lk.append(springs[i - 1])
            lgam.append(0.0)
            lalp.append(0.0)
        lumped_dx = np.array(dxs)
        lumped_c = np.array(cs)

    top = node_u[0] if node_u else utop0
    arrays = _body_arrays(cp, n, k_med, v_imp, top, node_u, node_m, lkind, lk, lgam, lalp, ep_med)
    return Assembly(
        **arrays,
        n_beads=n,
        clip=bool(clip),
        term=term,
        tk=float(tk),
        tgam=float(tgam),
        talp=float(talp),
        toff=float(toff),
        zl=zl,
        tau=tau,
        a_st=a_st,
        b_st=b_st,
        utop0=float(utop0),
        fixed_base=fixed_base,
        lumped_dx=lumped_dx,
        lumped_c=lumped_c,
        static_load=p0,
        impact_velocity=v_imp,
        lep=_plastic_table(cp, n, len(arrays["mass"]), ep_med),
    )


def _static_overlap(load: float, k: float, ep: tuple | None = None) -> float:
    """Static overlap of a contact of Hertz prefactor ``k`` under ``load``; ``ep`` = (p_y, R*) of an
    elastic-plastic one (past F_y, on its linear loading branch)."""
    if not load > 0:
        return 0.0
    d = (load / k) ** (2.0 / 3.0)
    if ep is None:
        return d
    p_y, r = ep
    d_y = ElasticPlastic.yield_overlap(k, r, p_y)
    if d <= d_y:
        return d
    return d_y + (load - k * d_y**1.5) / (math.pi * p_y * r)


def _plastic_table(cp: _ChainPart, n: int, nb: int, ep_med: tuple | None):
    """The (p_y, R*) rows of :attr:`Assembly.lep` (None when every contact is elastic): the
    chain's law on links 1..N, the medium's on link N + 1 (the last bead on the medium: the terminal
    link of a wall or delay medium, the Hertz link to a lumped medium's top node)."""
    if not cp.ep and ep_med is None:
        return None
    lep = np.zeros((nb + 1, 2))
    for j, row in enumerate(cp.ep, start=1):
        lep[j] = row
    if ep_med is not None:
        lep[n + 1] = ep_med
    return lep


def _body_arrays(cp: _ChainPart, n: int, k_med: float, v_imp: float, top: float, node_u: list,
                 node_m: list, lkind: list, lk: list, lgam: list, lalp: list,
                 ep_med: tuple | None = None) -> dict:
    """The body and link arrays: the chain's static positions above the medium top ``top``."""
    load = cp.load
    delta = list(cp.delta)
    if n >= 1:
        delta[n + 1] = _static_overlap(load[n + 1], k_med, ep_med)
    u = [0.0] * (n + 1)
    if n >= 1:
        u[n] = top + delta[n + 1]
        for i in range(n - 1, 0, -1):
            u[i] = u[i + 1] + delta[i + 1]
        u[0] = u[1]
    else:
        u[0] = top
    v = [0.0] * (n + 1 + len(node_m))
    v[0] = v_imp
    # terminal slot (unused: the terminal link is described by term/tk/...)
    return {
        "mass": np.array(list(cp.masses) + node_m),
        "fext": np.array(list(cp.fext) + [0.0] * len(node_m)),
        "u0": np.array(u + node_u),
        "v0": np.array(v),
        "lkind": np.array([*lkind, 0], dtype=np.int64),
        "lk": np.array([*lk, 0.0]),
        "lgam": np.array([*lgam, 0.0]),
        "lalp": np.array([*lalp, 0.0]),
        "radii": np.array([*cp.radii, *([math.inf] * len(node_m))]),
    }
