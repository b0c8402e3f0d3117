"""Closed-form estimates of Sec. IV of the paper (Eqs. 2 and 6-14), SI units throughout.

Every function takes the same model objects as :func:`granwave.simulate`: a
:class:`~granwave.Chain`, a :class:`~granwave.Striker` and a medium (:class:`~granwave.Wall`,
:class:`~granwave.Rod`, :class:`~granwave.LayeredStack`; a :class:`~granwave.LumpedStack` is read
through its layers like a layered stack). :func:`predict` collects them in one dictionary.

Conventions
-----------
* Beads are numbered 1..n from the struck end, as in the simulator; the sensor is one of them.
* ``N`` ("the number of beads between the sensor and the wall", Eq. 9) is ambiguous in the paper
  (Sec. V.A says the 7th bead of 20 is "14th particle away from the interface", which is 13 or 14
  depending on how one counts). Here it is fixed by the geometry of Sec. IV, ``d = N * 2R`` with
  ``d`` the distance between the centres of the sensor bead and the last bead: ``N = n - sensor``,
  i.e. 13 for sensor 7 of 20. For beads of unequal radii ``d`` is the sum
  ``R_s + 2 R_{s+1} + ... + 2 R_{n-1} + R_n``.
* ``m`` in Eqs. 7 and 10-14 is the mass of the *last* bead (the one that hits the medium).
* ``V_s`` is :meth:`Striker.impact_velocity` (1 cm drop: 0.443 m/s).
* The energy balance of Eq. (6) is written with the striker's kinetic energy, ``(1/2) m_s V_s^2``;
  for the paper's striker (identical to the beads) ``m_s = m`` and Eq. (7) is recovered exactly.
"""

from __future__ import annotations

import math
from functools import lru_cache

from scipy.special import beta as _beta

from granwave.core.errors import InputError
from granwave.core.units import STANDARD_GRAVITY
from granwave.model.chain import Chain, Striker
from granwave.model.contact import hertz_stiffness
from granwave.model.materials import Material
from granwave.model.media import LayeredStack, LumpedStack, Rod, Wall
from granwave.model.yielding import drop_height, hertz_load_pressure, hertz_peak_pressure, onset_speed, yield_limit

#: Chatterjee's ratio of the maximum bead velocity in a solitary wave to the striker velocity,
#: for a striker of the same mass as the beads (Sec. IV, ref. [31]).
CHATTERJEE_VELOCITY_RATIO = 0.682
#: Prefactor of Eq. (8): V_i = (16/25)^(1/5) * 2R * (v A^2/m^2)^(1/5) ~= 1.829 R (...)^(1/5).
NESTERENKO_SPEED_CONSTANT = 2.0 * (16.0 / 25.0) ** 0.2

__all__ = [
    "yield_onset",
    "CHATTERJEE_VELOCITY_RATIO",
    "NESTERENKO_SPEED_CONSTANT",
    "beads_between",
    "bead_velocity",
    "chain_stiffness",
    "characteristic_rod_length",
    "composite_psw_time_of_flight",
    "contact_time",
    "contact_time_constant",
    "critical_wall_modulus",
    "lower_layer_contact_delay",
    "lower_layer_stiffness",
    "predict",
    "psw_time_of_flight",
    "sensor_wall_distance",
    "solitary_wave_speed",
    "ssw_time_of_flight",
    "transit_time",
    "transit_time_constant",
    "upper_layer_mass",
    "wall_stiffness",
]


# --------------------------------------------------------------------------------------------
# constants
# --------------------------------------------------------------------------------------------


@lru_cache(maxsize=1)
def contact_time_constant() -> float:
    """The constant 3.218 of Eq. (7), derived from Eq. (6).

    Integrating Eq. (6), ``(1/2) m V^2 = (1/2) m u'^2 + (2/5) A u^(5/2)``, over the loading and
    unloading half of the contact gives ``T_c = 2 (u_m / V) I`` with the maximum approach
    ``u_m = (5 m V^2 / (4 A))^(2/5)`` and ``I = int_0^1 dx / sqrt(1 - x^(5/2)) = (2/5) B(2/5, 1/2)
    = 1.4716``. Hence ``T_c = C m^(2/5) V^(-1/5) A^(-2/5)`` with

        C = 2 * (5/4)^(2/5) * (2/5) * B(2/5, 1/2) = 3.2181...

    Returns
    -------
    float
        The dimensionless constant C (the paper prints 3.218).
    """
    integral = 0.4 * float(_beta(0.4, 0.5))
    return 2.0 * 1.25**0.4 * integral


def transit_time_constant(velocity_ratio: float = CHATTERJEE_VELOCITY_RATIO) -> float:
    """The constant 2.361 of Eq. (9): ``4 / NESTERENKO_SPEED_CONSTANT * velocity_ratio^(-1/5)``.

    From ``T_t = 4 N R / V_i`` with ``V_i`` of Eq. (8) and ``v = velocity_ratio * V_s``.
    """
    return 4.0 / NESTERENKO_SPEED_CONSTANT * velocity_ratio**-0.2


# --------------------------------------------------------------------------------------------
# helpers on the model objects
# --------------------------------------------------------------------------------------------


def _striker(striker: Striker | None) -> Striker:
    if striker is not None and not isinstance(striker, Striker):
        raise InputError(f"striker must be a granwave.Striker (or None: the paper's 1 cm drop), "
                         f"got {type(striker).__name__}")
    return Striker() if striker is None else striker


def _medium(medium):
    """``medium`` if it is one of granwave's media, else an InputError naming the argument."""
    if not isinstance(medium, (Wall, Rod, LayeredStack, LumpedStack)):
        hint = f" (write granwave.Wall({medium!r}))" if isinstance(medium, str) else ""
        raise InputError(f"medium must be a Wall, Rod, LayeredStack or LumpedStack, got "
                         f"{type(medium).__name__}{hint}")
    return medium


def _chain(chain) -> Chain:
    if not isinstance(chain, Chain):
        raise InputError(f"chain must be a granwave.Chain, got {type(chain).__name__}")
    return chain


def _last_bead(chain: Chain, striker: Striker) -> tuple[Material, float, float]:
    """(material, radius, mass) of the body that presses on the medium.

    For a chain of 0 beads that body is the striker itself (single-sphere impact, Eq. 16).
    """
    if _chain(chain).n_beads == 0:
        if striker.material is None or striker.radius is None:
            raise InputError("striker: a chain of 0 beads needs the striker's own material and "
                             "radius, e.g. Striker(material='steel_440c', radius=4.76e-3)")
        mat, r = striker.material, striker.radius
    else:
        mat, r = chain.materials[-1], chain.radii[-1]
    return mat, r, 4.0 / 3.0 * math.pi * r**3 * mat.density


def _striker_mass(chain: Chain, striker: Striker) -> float:
    if chain.n_beads == 0:
        return _last_bead(chain, striker)[2]
    return striker.mass(chain)


def _layers(medium):
    if isinstance(_medium(medium), Wall):
        return ()
    return tuple(medium.layers)


def beads_between(chain: Chain, sensor: int = 7) -> int:
    """N of Eqs. (9)-(14): number of bead spacings between the sensor bead and the last bead.

    Defined from the geometry ``d = N * 2R`` (``d``: distance between the centres of the sensor and
    the last bead), so ``N = n_beads - sensor`` (13 for sensor 7 of 20 beads).

    Parameters
    ----------
    chain : Chain
    sensor : int
        Instrumented bead, 1-based from the struck end.
    """
    if isinstance(sensor, bool) or not isinstance(getattr(sensor, "item", lambda: sensor)(), (int, float)) \
            or int(sensor) != sensor:
        raise InputError(f"sensor must be a bead number (an integer), got {sensor!r}")
    sensor = int(sensor)
    if not 1 <= sensor <= _chain(chain).n_beads:
        raise InputError(f"sensor {sensor} out of range: the chain's beads are 1..{chain.n_beads}"
                         if chain.n_beads else "sensor: a chain of 0 beads has no sensor")
    return chain.n_beads - sensor


def sensor_wall_distance(chain: Chain, sensor: int = 7) -> float:
    """d of Sec. IV: distance between the centres of the sensor bead and the last bead [m].

    ``d = sum_{j=sensor}^{n-1} (R_j + R_{j+1})`` (= ``2 R N`` for a uniform chain).
    """
    beads_between(chain, sensor)
    r = chain.radii
    return float(sum(r[j] + r[j + 1] for j in range(sensor - 1, chain.n_beads - 1)))


# --------------------------------------------------------------------------------------------
# stiffnesses and critical modulus (Eqs. 1-2)
# --------------------------------------------------------------------------------------------


def chain_stiffness(chain: Chain, contact: int | None = None) -> float:
    """A|_c of Eq. (1), ``E sqrt(2R) / (3 (1 - nu^2))`` for identical beads [N/m^1.5].

    Parameters
    ----------
    chain : Chain
    contact : int, optional
        Bead-bead contact ``j`` (between beads j and j+1, 1-based). Default: the last one (beads n-1
        and n), the contact nearest the medium. A one-bead chain uses the bead against an identical
        bead, i.e. the Eq. (1) value.

    Returns
    -------
    float
        Hertz prefactor in ``F = A delta^(3/2)``.
    """
    n = chain.n_beads
    if n == 0:
        raise InputError("a chain of 0 beads has no bead-bead contact")
    if n == 1:
        mat, r = chain.materials[0], chain.radii[0]
        return hertz_stiffness(mat, r, mat, r)
    j = n - 1 if contact is None else int(contact)
    if not 1 <= j <= n - 1:
        raise InputError(f"contact index {j} out of range 1..{n - 1}")
    return chain.contact_stiffness(j)


def wall_stiffness(chain: Chain, medium, striker: Striker | None = None) -> float:
    """A|_w of Eq. (1): ``(4/3) sqrt(R) [(1-nu^2)/E + (1-nu_w^2)/E_w]^-1`` [N/m^1.5].

    Sphere (the last bead, or the striker of a 0-bead chain) on the flat top of ``medium``; for a
    rod or a layered stack the material of the top layer.
    """
    mat, r, _ = _last_bead(chain, _striker(striker))
    return hertz_stiffness(mat, r, _medium(medium).contact_material)


def critical_wall_modulus(chain: Chain, medium) -> float:
    """Eq. (2): the wall modulus at which A|_w equals A|_c [Pa].

    General form: with ``R`` the radius and ``E, nu`` the material of the last bead and ``A_c`` the
    last bead-bead contact, ``A_w = A_c`` gives

        (1 - nu_w^2) / E_w = (4/3) sqrt(R) / A_c - (1 - nu^2) / E,

    which for identical beads reduces to Eq. (2),
    ``E_w = E / (2 sqrt(2) - 1) * (1 - nu_w^2) / (1 - nu^2)`` (about 55 % of E when nu_w ~= nu).
    The wall's Poisson ratio is that of ``medium.contact_material``.

    Returns
    -------
    float
        E_w|critical [Pa]; ``inf`` if no finite wall modulus is stiff enough (a very stiff chain).
    """
    if chain.n_beads == 0:
        raise InputError("the critical modulus needs a chain of at least one bead")
    mat, r, _ = _last_bead(chain, Striker())
    nu_w = _medium(medium).contact_material.poisson_ratio
    rhs = 4.0 / 3.0 * math.sqrt(r) / chain_stiffness(chain) - 1.0 / mat.plane_strain_modulus
    if rhs <= 0.0:
        return math.inf
    return (1.0 - nu_w**2) / rhs


# --------------------------------------------------------------------------------------------
# contact time, wave speed, transit time (Eqs. 6-9)
# --------------------------------------------------------------------------------------------


def contact_time(chain: Chain, medium, striker: Striker | None = None) -> float:
    """Eq. (7): contact time of the last bead on the medium [s].

    ``T_c = 3.218 m^(2/5) V^(-1/5) A_w^(-2/5)`` (constant: :func:`contact_time_constant`).

    This is the exact Hertz contact time of a free sphere of mass ``m`` hitting an immovable flat at
    speed ``V`` (Eq. 6: all of the striker's energy ends up in the last bead). ``m`` is the mass of
    the last bead; ``V`` is the speed that gives the last bead the striker's kinetic energy,
    ``V = V_s sqrt(m_s / m)`` (``= V_s`` for the paper's striker). For a chain of 0 beads this is
    the striker's own contact time on the medium (Eq. 16 without damping or gravity).

    Parameters
    ----------
    chain, medium, striker
        Model objects; ``striker=None`` is the default 1 cm drop of a bead-like sphere.

    Returns
    -------
    float
        T_c [s].
    """
    striker = _striker(striker)
    _, _, m = _last_bead(chain, striker)
    v = striker.impact_velocity() * math.sqrt(_striker_mass(chain, striker) / m)
    a_w = wall_stiffness(chain, medium, striker)
    return contact_time_constant() * m**0.4 * v**-0.2 * a_w**-0.4


def bead_velocity(striker: Striker | None = None) -> float:
    """Maximum bead velocity in the solitary wave, ``v ~= 0.682 V_s`` (Chatterjee, Sec. IV) [m/s].

    Valid for a striker of the same mass as the beads.
    """
    return CHATTERJEE_VELOCITY_RATIO * _striker(striker).impact_velocity()


def solitary_wave_speed(
    chain: Chain, striker: Striker | None = None, *, contact: int | None = None
) -> float:
    """Eq. (8): Nesterenko's solitary wave speed [m/s].

    ``V_i = (16/25)^(1/5) 2R (v A_c^2/m^2)^(1/5) ~= 1.829 R (v A_c^2/m^2)^(1/5)``.

    ``v = 0.682 V_s`` (:func:`bead_velocity`). Evaluated with the stiffness of bead-bead ``contact``
    (default: the last one), the mean radius and the mean mass of the two beads it joins; for a
    monodisperse chain this is exactly Eq. (8).
    """
    n = chain.n_beads
    if n == 0:
        raise InputError("a chain of 0 beads carries no solitary wave")
    j = (n - 1 if contact is None else int(contact)) if n > 1 else 1
    lo, hi = (j - 1, j) if n > 1 else (0, 0)
    masses = chain.masses
    m = 0.5 * (masses[lo] + masses[hi])
    r = 0.5 * (chain.radii[lo] + chain.radii[hi])
    a_c = chain_stiffness(chain, j if n > 1 else None)
    return NESTERENKO_SPEED_CONSTANT * r * (bead_velocity(striker) * a_c**2 / m**2) ** 0.2


def transit_time(chain: Chain, striker: Striker | None = None, sensor: int = 7) -> float:
    """Eq. (9): double transit time sensor -> last bead -> sensor, ``T_t = 2 d / V_i`` [s].

    For a monodisperse chain ``T_t = 4 N R / V_i = 2.361 N m^(2/5) V_s^(-1/5) A_c^(-2/5)`` with
    ``N = n - sensor`` (:func:`beads_between`).

    Note on the exponent: Eq. (9) as printed has ``A_c^(+2/5)`` while Eq. (10) has ``A_c^(-2/5)``.
    Dimensions settle it: ``T_t`` is a time and ``m^(2/5) V^(-1/5) A^(-2/5)`` with ``A`` in
    N/m^(3/2) = kg m^(-1/2) s^(-2) is ``kg^(2/5) m^(-1/5) s^(1/5) kg^(-2/5) m^(1/5) s^(4/5) = s``,
    while ``A^(+2/5)`` would not be; also ``T_t = 4NR/V_i`` with ``V_i ~ A^(2/5)`` from Eq. (8)
    gives ``A^(-2/5)``. The printed ``+2/5`` is a typo; this function uses ``-2/5``.

    For beads of unequal size the two passes are summed spacing by spacing,
    ``T_t = 2 sum_j (R_j + R_{j+1}) / V_i,j`` with the local speed of Eq. (8) (an extension beyond
    the paper that reduces to Eq. 9 for identical beads).
    """
    n_between = beads_between(chain, sensor)
    total = 0.0
    for j in range(sensor, sensor + n_between):  # contacts j = sensor .. n-1
        spacing = chain.radii[j - 1] + chain.radii[j]
        total += spacing / solitary_wave_speed(chain, striker, contact=j)
    return 2.0 * total


# --------------------------------------------------------------------------------------------
# times of flight (Eqs. 10-14)
# --------------------------------------------------------------------------------------------


def psw_time_of_flight(
    chain: Chain, medium, striker: Striker | None = None, sensor: int = 7
) -> float:
    """Eq. (10): time of flight of the primary reflected wave seen at ``sensor``, ``T_c + T_t`` [s].

    ``TOF = (3.218 A_w^(-2/5) + 2.361 N A_c^(-2/5)) (m^2 / V_s)^(1/5)`` for the paper's chain: the
    time between the incident and the reflected pulse at the sensor, for a semi-infinite wall. A
    rod behaves as a wall here (Sec. V.B: its compression is negligible), so this is also the
    estimate for a :class:`~granwave.Rod` and for a one-layer stack.
    """
    return contact_time(chain, medium, striker) + transit_time(chain, striker, sensor)


def upper_layer_mass(medium) -> float:
    """M_u of Eqs. (11)-(14): mass of the top layer of a layered medium [kg]."""
    layers = _layers(medium)
    if not layers:
        raise InputError("a wall has no upper layer (M_u is infinite)")
    return layers[0].mass


def composite_psw_time_of_flight(
    chain: Chain, medium, striker: Striker | None = None, sensor: int = 7
) -> float:
    """Eqs. (11)-(12): primary-wave time of flight on a double-layered medium [s].

    ``TOF = T_c + (T_t / 2) [1 + ((M_u - m)/(M_u + m))^(-1/5)]``: the reflected wave is slower than
    the incident one by ``(v_r/v_i)^(1/5)``, with ``v_r/v_i = (M_u - m)/(M_u + m)`` from an elastic
    collision of the last bead (mass ``m``) with the upper layer (mass ``M_u``, top layer of
    ``medium``). Tends to Eq. (10) as ``M_u -> inf``.

    Raises
    ------
    ValueError
        If ``M_u <= m``: the last bead does not rebound in this model.
    """
    striker = _striker(striker)
    _, _, m = _last_bead(chain, striker)
    m_u = upper_layer_mass(medium)
    if m_u <= m:
        raise InputError(
            f"upper layer mass {m_u:.4g} kg <= last bead mass {m:.4g} kg: the bead does not "
            "rebound in the elastic collision model of Eq. (11)"
        )
    ratio = (m_u - m) / (m_u + m)
    return contact_time(chain, medium, striker) + 0.5 * transit_time(chain, striker, sensor) * (
        1.0 + ratio**-0.2
    )


def lower_layer_stiffness(medium) -> float:
    """k_d of Eq. (13): ``E_d S / L_d`` of the lower layer [N/m].

    For more than two layers the layers below the top one act as springs in series,
    ``1/k_d = sum L_i / (E_i S_i)`` (an extension of the paper's double layer).

    Raises
    ------
    ValueError
        For a medium with fewer than two layers, or an absorbing base (semi-infinite lower layer).
    """
    layers = _layers(medium)
    if len(layers) < 2:
        raise InputError("k_d needs a layered medium with at least two layers")
    if getattr(medium, "base", "fixed") != "fixed":
        raise InputError("k_d is undefined on an absorbing base (semi-infinite lower layer)")
    return 1.0 / sum(1.0 / lay.axial_stiffness for lay in layers[1:])


def lower_layer_contact_delay(medium) -> float:
    """Eq. (13): ``T_l = pi sqrt(M_u / k_d)``, half period of the upper layer on the lower [s]."""
    return math.pi * math.sqrt(upper_layer_mass(medium) / lower_layer_stiffness(medium))


def ssw_time_of_flight(
    chain: Chain, medium, striker: Striker | None = None, sensor: int = 7
) -> float:
    """Eq. (14): secondary-wave time of flight, ``TOF|_SSW = TOF|_PSW (Eq. 12) + T_l`` [s]."""
    return composite_psw_time_of_flight(chain, medium, striker, sensor) + lower_layer_contact_delay(
        medium
    )


def characteristic_rod_length(chain: Chain, medium, striker: Striker | None = None) -> float:
    """Sec. V.B: ``L* = c T_c / 2``, c = sqrt(E/rho) of the rod, T_c from Eq. (7) [m].

    A rod longer than ``L*`` does not return its compression wave to the contact within the
    contact time (the energy it takes leaks away); a shorter one gives it back to the chain.
    """
    layers = _layers(medium)
    if len(layers) != 1:
        raise InputError("the characteristic length is defined for a single uniform rod")
    return 0.5 * layers[0].wave_speed * contact_time(chain, medium, striker)


# --------------------------------------------------------------------------------------------
# everything at once
# --------------------------------------------------------------------------------------------


def _impact_pressure(stiffness: float, effective_radius: float, mass: float, velocity: float) -> float:
    """Peak Hertz pressure of a free two-body impact: ``delta_m = (5 m v^2 / (4 A))^(2/5)``
    (Hertz's impact, Johnson 1985, Sec. 11.4), ``p0 = 3 A sqrt(delta_m) / (2 pi R*)`` [Pa]."""
    delta = (1.25 * mass * velocity**2 / stiffness) ** 0.4
    return hertz_peak_pressure(stiffness, effective_radius, delta)


def yield_onset(chain: Chain, medium, striker: Striker | None = None, *,
                gravity: float = STANDARD_GRAVITY, precompression: float = 0.0) -> dict:
    """The drop height at which the first contact starts to yield (p0 = 1.6 Y of the softer
    material, :mod:`granwave.model.yielding`), from two free Hertz impacts: the striker on bead 1
    (its impact speed, the reduced mass) and the last bead on the medium (the speed and mass of
    :func:`contact_time`), each on top of the contact's static load (the last contact carries the
    weight of the chain, ``gravity`` [m/s^2], and the ``precompression`` [N]; forces add, ``p0^3 =
    p_static^3 + p_impact^3``). The onset speed is :func:`granwave.model.yielding.onset_speed`, the
    computation ``simulate`` uses on its simulated pressures: 0 where the static load alone
    reaches the onset. An estimate: damping is left out (undamped and gravity-free, the free impacts
    give the simulated pressures of the paper's chain to 0.6 %; with Table 2's dashpots the
    simulated wall pressures are 10-20 % lower: docs/model.md).

    Returns
    -------
    dict
        ``yield_onset_drop_height_m`` (None when no material of a contact has a yield strength),
        ``yield_onset_contact`` ("striker / bead 1" or "bead N / medium": the one that yields
        first), ``yield_onset_ratio`` (p0 / 1.6 Y of that contact at the given impact),
        ``yield_onset_static_ratio`` (that of its static load alone), ``yield_onset_velocity_m_s``.
    """
    striker = _striker(striker)
    v = striker.impact_velocity()
    candidates = []
    mat_n, r_n, m_n = _last_bead(chain, striker)
    if chain.n_beads:
        s_mat, s_r = striker.resolved(chain)
        b_mat, b_r = chain.materials[0], chain.radii[0]
        m_s = _striker_mass(chain, striker)
        m_b = chain.masses[0]
        mu = m_s * m_b / (m_s + m_b)
        lim = yield_limit(s_mat, b_mat)
        if lim is not None:  # (the striker's contact carries no static load)
            p0 = _impact_pressure(hertz_stiffness(s_mat, s_r, b_mat, b_r), s_r * b_r / (s_r + b_r), mu, v)
            candidates.append(("striker / bead 1", p0 / lim[0], 0.0))
        v_last = v * math.sqrt(m_s / m_n)
        load = precompression + gravity * float(sum(chain.masses))
    else:
        v_last = v
        load = gravity * m_n
    lim = yield_limit(mat_n, _medium(medium).contact_material)
    if lim is not None:
        k = wall_stiffness(chain, medium, striker)
        p0 = _impact_pressure(k, r_n, m_n, v_last)
        s_ratio = float(hertz_load_pressure(k, r_n, load)) / lim[0]
        name = f"bead {chain.n_beads} / medium" if chain.n_beads else "striker / medium"
        candidates.append((name, ((p0 / lim[0]) ** 3 + s_ratio**3) ** (1.0 / 3.0), s_ratio))
    if not candidates:
        return {"yield_onset_drop_height_m": None, "yield_onset_contact": None, "yield_onset_ratio": None,
                "yield_onset_static_ratio": None, "yield_onset_velocity_m_s": None}
    # (the contact that yields first: the lowest onset speed, the larger ratio among equals)
    v_y, _, name, ratio, s_ratio = min((onset_speed(v, r, s), -r, n, r, s) for n, r, s in candidates)
    return {"yield_onset_drop_height_m": drop_height(v_y), "yield_onset_contact": name,
            "yield_onset_ratio": ratio, "yield_onset_static_ratio": s_ratio, "yield_onset_velocity_m_s": v_y}


def predict(chain: Chain, medium, striker: Striker | None = None, sensor: int = 7, *,
            gravity: float = STANDARD_GRAVITY, precompression: float = 0.0) -> dict:
    """All Sec. IV estimates for one configuration (``gravity`` [m/s^2] and ``precompression``
    [N] enter the onset of plasticity only: the static load of the last contact).

    Returns
    -------
    dict
        ``chain_stiffness`` A_c [N/m^1.5] (last contact), ``wall_stiffness`` A_w [N/m^1.5],
        ``critical_modulus_pa`` (Eq. 2), ``contact_time_s`` (Eq. 7), ``solitary_wave_speed_m_s``
        (Eq. 8), ``transit_time_s`` (Eq. 9), ``psw_tof_s`` (Eq. 10 for a wall, a rod or a one-layer
        stack; Eq. 12 for a stack of two or more layers; ``None`` where Eq. 12 does not apply,
        M_u <= m), ``psw_equation`` ("10" or "12"), ``ssw_tof_s`` (Eq. 14 for a layered medium,
        else ``None``), ``lower_layer_delay_s`` (T_l), ``characteristic_length_m`` (c T_c / 2 for a
        single rod, else ``None``), and the inputs used: ``beads_between`` (N),
        ``sensor_wall_distance_m``, ``impact_velocity_m_s``, ``bead_velocity_m_s``,
        ``last_bead_mass_kg``, ``upper_layer_mass_kg``; the onset of plasticity
        (:func:`yield_onset`): ``yield_onset_drop_height_m``, ``yield_onset_contact``,
        ``yield_onset_ratio``, ``yield_onset_static_ratio``, ``yield_onset_velocity_m_s``.
    """
    striker = _striker(striker)
    layers = _layers(medium)
    _, _, m = _last_bead(chain, striker)
    out: dict = {
        "beads_between": beads_between(chain, sensor),
        "sensor_wall_distance_m": sensor_wall_distance(chain, sensor),
        "impact_velocity_m_s": striker.impact_velocity(),
        "bead_velocity_m_s": bead_velocity(striker),
        "last_bead_mass_kg": m,
        "chain_stiffness": chain_stiffness(chain),
        "wall_stiffness": wall_stiffness(chain, medium, striker),
        "critical_modulus_pa": critical_wall_modulus(chain, medium),
        "contact_time_s": contact_time(chain, medium, striker),
        "solitary_wave_speed_m_s": solitary_wave_speed(chain, striker),
        "transit_time_s": transit_time(chain, striker, sensor),
        "upper_layer_mass_kg": None,
        "lower_layer_delay_s": None,
        "ssw_tof_s": None,
        "characteristic_length_m": None,
        **yield_onset(chain, medium, striker, gravity=gravity, precompression=precompression),
    }
    if len(layers) > 1:
        out["psw_equation"] = "12"
        out["upper_layer_mass_kg"] = upper_layer_mass(medium)
        try:
            out["psw_tof_s"] = composite_psw_time_of_flight(chain, medium, striker, sensor)
        except ValueError:
            out["psw_tof_s"] = None
        try:
            out["lower_layer_delay_s"] = lower_layer_contact_delay(medium)
        except ValueError:
            pass
        if out["psw_tof_s"] is not None and out["lower_layer_delay_s"] is not None:
            out["ssw_tof_s"] = out["psw_tof_s"] + out["lower_layer_delay_s"]
    else:
        out["psw_equation"] = "10"
        out["psw_tof_s"] = psw_time_of_flight(chain, medium, striker, sensor)
        if len(layers) == 1:
            out["characteristic_length_m"] = characteristic_rod_length(chain, medium, striker)
    return out
