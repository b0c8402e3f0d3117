"""The single impact of a sphere on a wall with a dashpot contact (Eq. 16 of the Appendix), SI.

A sphere dropped on a wall obeys ``m u'' = -A_w u^(3/2) - gamma_w u' + m g`` while in contact
(``u`` the approach, > 0 in contact). :func:`restitution_coefficient` integrates it in its
dimensionless form (a solve_ivp with contact events; Thornton's elastic-plastic contact in closed
form) and returns rebound / impact speed; :func:`wall_damping_from_restitution` inverts it by root
finding. :func:`damping_number` is the dimensionless damping the restitution is a function of, and
:func:`single_sphere_chain` the 0-bead chain that runs the same impact in :func:`granwave.simulate`.

This is model physics, no solver: a run file's material given by its restitution
(:func:`granwave.config.user_materials`) is calibrated here. :mod:`granwave.analysis.calibration`
re-exports these names and adds ``method="simulate"`` (the production kernel) to
:func:`restitution_coefficient`.
"""

from __future__ import annotations

import math

from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from granwave.core.errors import InputError
from granwave.model.chain import STANDARD_GRAVITY, Chain
from granwave.model.contact import Dissipation, ElasticPlastic, LinearDashpot, hertz_stiffness
from granwave.model.materials import Material, get_material

#: The sphere of the paper's drop tests (Appendix): 440C steel, R = 4.76 mm.
SPHERE_MATERIAL = "steel_440c"
SPHERE_RADIUS = 4.76e-3


def _gravity(gravity: bool | float) -> float:
    g = STANDARD_GRAVITY if gravity is True else 0.0 if gravity is False else float(gravity)
    if not math.isfinite(g):
        raise InputError(f"gravity must be finite, got {gravity!r}")
    return g


def _speed(speed: float) -> float:
    v = float(speed)
    if not (math.isfinite(v) and v > 0):
        raise InputError(f"speed must be a finite impact speed > 0 m/s, got {speed!r}")
    return v


def _law(damping: Dissipation | float) -> Dissipation:
    if isinstance(damping, Dissipation):
        return damping
    return LinearDashpot(float(damping))


def _sphere(material, damping, sphere_material, sphere_radius):
    wall_mat = get_material(material)
    s_mat = get_material(sphere_material)
    r = float(sphere_radius)
    if not (math.isfinite(r) and r > 0):
        raise InputError(f"sphere_radius must be > 0 m, got {sphere_radius!r}")
    m = 4.0 / 3.0 * math.pi * r**3 * s_mat.density
    a_w = hertz_stiffness(s_mat, r, wall_mat)
    return wall_mat, s_mat, r, m, a_w, _law(damping)


def single_sphere_chain() -> Chain:
    """A chain of 0 beads (``Chain((), ())``): with a ``Striker(material=..., radius=...)`` it is
    the single-sphere impact of Eq. (16) in :func:`granwave.simulate`."""
    return Chain((), (), LinearDashpot(0.0))


def damping_number(
    material: str | Material, damping: Dissipation | float, speed: float,
    *,
    sphere_material: str | Material = SPHERE_MATERIAL, sphere_radius: float = SPHERE_RADIUS,
) -> float:
    """Dimensionless damping of Eq. (16), ``zeta = gamma u_m^alpha u_m / (m V)`` (alpha: the law's
    exponent, 0 for the linear dashpot, giving ``(5/4)^(2/5) gamma m^(-3/5) A_w^(-2/5) V^(-1/5)``).

    The restitution coefficient is a function of ``zeta`` (and, weakly, of gravity): equal ``zeta``
    means equal restitution.
    """
    _, _, _, m, a_w, law = _sphere(material, damping, sphere_material, sphere_radius)
    v = _speed(speed)
    u_m = (1.25 * m * v**2 / a_w) ** 0.4
    return law.kernel_coefficient(a_w) * u_m**law.exponent * u_m / (m * v)


def _restitution_ode(zeta: float, alpha: float, grav: float, clip: bool) -> float:
    """Rebound/impact speed of x'' = -(5/4) x^1.5 - zeta x^alpha x' + G, x(0)=0, x'(0)=1."""

    def rhs(_s, y):
        x = y[0] if y[0] > 0.0 else 0.0
        return (y[1], -1.25 * x * math.sqrt(x) - zeta * x**alpha * y[1] + grav)

    def leaves(_s, y):  # the sphere is back at the undeformed surface
        return y[0]

    leaves.terminal = True
    leaves.direction = -1

    def detaches(_s, y):  # the clipped contact force reaches zero while unloading
        x = y[0] if y[0] > 0.0 else 0.0
        return 1.25 * x * math.sqrt(x) + zeta * x**alpha * y[1]

    detaches.terminal = True
    detaches.direction = -1

    def captured(_s, y):  # mechanical energy left (0 at rest on the surface): <= 0, never back
        x = y[0] if y[0] > 0.0 else 0.0
        return 0.5 * y[1] ** 2 + 0.5 * x * x * math.sqrt(x) - grav * x

    captured.terminal = True
    captured.direction = -1

    events = [leaves, detaches if clip and zeta > 0.0 else leaves, captured]
    # LSODA: strongly over-damped impacts (zeta >> 1) are stiff
    sol = solve_ivp(rhs, (0.0, 50.0 * (1.0 + zeta)), [0.0, 1.0], method="LSODA", events=events,
                    rtol=1e-11, atol=1e-13)
    if sol.status != 1 or sol.t_events[2].size:  # captured, or creeping back forever
        return 0.0
    if sol.t_events[0].size:  # left through x = 0
        return float(-sol.y_events[0][0][1])
    w_d = sol.y_events[1][0][1]  # the clipped force is back at zero: the contact ends there
    return float(-w_d) if w_d < 0.0 else 0.0


def _restitution_plastic(law: ElasticPlastic, wall_mat, s_mat, r, m, a_w, v, g) -> float:
    """Restitution of Thornton's elastic-plastic impact with gravity, in closed form.

    Loading: (1/2) m v^2 + m g delta* = W_load(delta*) fixes the largest overlap; unloading along
    F = k_p (delta - delta_p)^1.5 returns (2/5) F* (delta* - delta_p) - m g (delta* - delta_p) as
    kinetic energy at separation (delta = delta_p, where the contact force is back at zero: the
    rebound speed of :func:`restitution_coefficient`; the surface keeps its dent).
    """
    p_y = law.yield_pressure(s_mat, wall_mat)
    d_y = ElasticPlastic.yield_overlap(a_w, r, p_y)

    def excess(d):  # work of the contact force minus what the impact brings, at overlap d
        if d <= d_y:
            w = 0.4 * a_w * d**2.5
        else:
            f_y = a_w * d_y**1.5
            w = 0.4 * f_y * d_y + f_y * (d - d_y) + 0.5 * math.pi * p_y * r * (d - d_y) ** 2
        return w - 0.5 * m * v * v - m * g * d

    # an impact that stays elastic gives e = 1 with or without gravity (and a bracket of up to
    # d_y, ~1e11 m at a huge p_y, on which the root finding below fails to converge)
    if excess(d_y) >= 0.0:
        return 1.0
    hi = max(d_y, 1e-12)
    while excess(hi) < 0.0:
        hi *= 2.0
    d_max = brentq(excess, 0.0, hi, xtol=1e-18, rtol=1e-14)
    k_p, d_p = ElasticPlastic.unloading(d_max, a_w, r, p_y)
    f_max = k_p * (d_max - d_p) ** 1.5
    w2 = (0.8 * f_max * (d_max - d_p) - 2.0 * m * g * (d_max - d_p)) / m
    return math.sqrt(w2) / v if w2 > 0.0 else 0.0


def restitution_coefficient(
    material: str | Material, damping: Dissipation | float, speed: float,
    *,
    sphere_material: str | Material = SPHERE_MATERIAL, sphere_radius: float = SPHERE_RADIUS,
    gravity: bool | float = True, clip: bool = True,
) -> float:
    """Restitution coefficient of a sphere dropped on a wall with dashpot ``damping`` (Eq. 16).

    Integrates ``m u'' = -A_w u^(3/2) - gamma_w u' + m g`` from first touch (``u = 0``,
    ``u' = speed``) and returns the sphere's speed where the contact ends, the instant its contact
    force returns to zero for good (what a drop test measures), divided by ``speed``: with
    ``clip`` where the force ``A u^1.5 + gamma u'`` reaches zero while unloading; for Thornton's
    contact where the overlap is back at its dent delta_p; for the literal Eq. (16) at ``u = 0``,
    its dashpot pulling until then. The flight back to the undeformed surface is not counted
    (``simulate`` on a 0-bead chain measures the same: :func:`granwave.metrics.waves.restitution`).
    The dashpot acts only during contact.

    Parameters
    ----------
    material : str or Material
        Wall material (E_w, nu_w enter A_w of Eq. 1).
    damping : float or Dissipation
        gamma_w [kg/s], positive magnitude (a number is a linear dashpot), or any law of
        :mod:`granwave.model.contact` (Kuwabara-Kono, Hunt-Crossley, Thornton's elastic-plastic
        contact, in closed form).
    speed : float
        Impact speed [m/s] (a 1 cm drop: 0.443 m/s). The result depends on it (module docstring).
    sphere_material, sphere_radius
        The dropped sphere (default: the paper's 440C sphere, R = 4.76 mm).
    gravity : bool or float
        Gravity during the contact (True: 9.80665 m/s^2). It is a small effect (~1e-3).
    clip : bool
        True (default, as :func:`granwave.simulate`): the contact force never pulls, so the sphere
        separates when ``A u^1.5 + gamma u'`` reaches zero. False: the literal Eq. (16), whose
        dashpot pulls until ``u = 0``.

    Returns
    -------
    float
        e = rebound speed / impact speed, in [0, 1] up to the integration error (~1e-9); 0 if the
        sphere does not come back (captured by gravity, or creeping back forever).
    """
    wall_mat, s_mat, r, m, a_w, law = _sphere(material, damping, sphere_material, sphere_radius)
    v = _speed(speed)
    g = _gravity(gravity)
    if isinstance(law, ElasticPlastic):
        return _restitution_plastic(law, wall_mat, s_mat, r, m, a_w, v, g)
    u_m = (1.25 * m * v**2 / a_w) ** 0.4
    zeta = law.kernel_coefficient(a_w) * u_m**law.exponent * u_m / (m * v)
    return _restitution_ode(zeta, law.exponent, g * u_m / v**2, clip)


def wall_damping_from_restitution(
    material: str | Material,
    restitution: float,
    speed: float,
    *,
    sphere_material: str | Material = SPHERE_MATERIAL, sphere_radius: float = SPHERE_RADIUS,
    gravity: bool | float = True, clip: bool = True,
    max_damping: float = 1e6,
) -> float:
    """Inverse of :func:`restitution_coefficient`: the linear gamma_w [kg/s] giving ``restitution``.

    Root finding (``scipy.optimize.brentq``) on ``e(gamma) - restitution`` for gamma in
    ``[0, max_damping]``; ``e(0) = 1`` exactly (the undamped impact is conservative, with or
    without gravity), and ``e`` decreases monotonically with gamma.

    Raises
    ------
    ValueError
        If ``restitution`` is not in (0, 1), or no gamma up to ``max_damping`` reaches it (e.g. with
        ``clip=False`` the sphere is captured beyond a critical damping, so small restitutions are
        unreachable).
    """
    e_t = float(restitution)
    if not (math.isfinite(e_t) and 0.0 < e_t < 1.0):
        raise InputError(
            f"restitution must lie in (0, 1) for a dissipative wall, got {restitution!r}"
        )
    kw = {"sphere_material": sphere_material, "sphere_radius": sphere_radius, "gravity": gravity,
          "clip": clip}

    def f(gam: float) -> float:
        return restitution_coefficient(material, gam, speed, **kw) - e_t

    _, _, _, m, a_w, _ = _sphere(material, 0.0, sphere_material, sphere_radius)
    v = _speed(speed)
    u_m = (1.25 * m * v**2 / a_w) ** 0.4
    lo, hi = 0.0, 0.25 * m * v / u_m  # zeta = 0.25
    f_hi = f(hi)
    while f_hi > 0.0:
        lo, hi = hi, 2.0 * hi
        if hi > max_damping:
            e_min = f(max_damping) + e_t
            raise InputError(
                f"restitution {e_t:g} is unreachable on {get_material(material).name} at "
                f"{v:g} m/s: even gamma_w = {max_damping:g} kg/s gives e = {e_min:.4g}"
            )
        f_hi = f(hi)
    if f_hi == 0.0:
        return hi
    return float(brentq(f, lo, hi, xtol=1e-12, rtol=1e-10))


__all__ = ["SPHERE_MATERIAL", "SPHERE_RADIUS", "damping_number", "restitution_coefficient",
           "single_sphere_chain", "wall_damping_from_restitution"]
