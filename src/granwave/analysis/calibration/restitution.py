"""Wall damping gamma_w from restitution (Eq. 16 of the Appendix), SI units.

The physics of the single impact lives in :mod:`granwave.model.restitution` (no solver: a run
file's material given by its restitution is calibrated there); it is re-exported here under the
same names. This module adds ``method="simulate"`` to :func:`restitution_coefficient`: the same
impact run by :func:`granwave.simulate` on a 0-bead chain (the production kernel).
"""

from __future__ import annotations

import math

from granwave.analysis.theory import contact_time_constant
from granwave.core.errors import InputError
from granwave.metrics.waves import restitution as _rebound
from granwave.model import restitution as _model
from granwave.model.chain import Striker
from granwave.model.contact import Dissipation, hertz_stiffness
from granwave.model.materials import Material
from granwave.model.media import Wall
from granwave.model.restitution import (  # (re-exported: the calibration modules use them)
    SPHERE_MATERIAL,
    SPHERE_RADIUS,
    _gravity,
    _speed,
    _sphere,
    damping_number,
    single_sphere_chain,
    wall_damping_from_restitution,
)
from granwave.solver.simulate import simulate


def _restitution_sim(wall_mat, s_mat, r, law, v, g, clip) -> float:
    striker = Striker(velocity=v, material=s_mat, radius=r)
    m = 4.0 / 3.0 * math.pi * r**3 * s_mat.density
    a_w = hertz_stiffness(s_mat, r, wall_mat)
    t_c = contact_time_constant() * m**0.4 * v**-0.2 * a_w**-0.4
    u_m = (1.25 * m * v**2 / a_w) ** 0.4
    zeta = law.kernel_coefficient(a_w) * u_m**law.exponent * u_m / (m * v)
    t_end = 3.0 * t_c * (1.0 + zeta)
    ds = simulate(single_sphere_chain(), Wall(wall_mat, damping=law), striker=striker,
                  t_end=t_end, output_interval=t_c / 4000.0, sensors=(), gravity=g, clip=clip)
    e = _rebound(ds)  # (the velocity where the contact force returns to zero, as the "ode")
    return 0.0 if e is None else e


def restitution_coefficient(
    material: str | Material, damping: Dissipation | float, speed: float,
    *,
    sphere_material: str | Material = SPHERE_MATERIAL, sphere_radius: float = SPHERE_RADIUS,
    gravity: bool | float = True, clip: bool = True,
    method: str = "ode",
) -> float:
    """Restitution coefficient of a sphere dropped on a wall with dashpot ``damping`` (Eq. 16).

    :func:`granwave.model.restitution.restitution_coefficient` (its parameters and result), with
    ``method``: "ode" (default) a dimensionless solve_ivp (DOP853, rtol 1e-11) with contact events
    (fast, used by the inverse); "simulate": :func:`granwave.simulate` on a 0-bead chain (the
    production kernel).
    """
    if method not in ("ode", "simulate"):
        raise InputError(f"method must be 'ode' or 'simulate', got {method!r}")
    if method == "ode":
        return _model.restitution_coefficient(
            material, damping, speed, sphere_material=sphere_material, sphere_radius=sphere_radius,
            gravity=gravity, clip=clip)
    wall_mat, s_mat, r, _, _, law = _sphere(material, damping, sphere_material, sphere_radius)
    return _restitution_sim(wall_mat, s_mat, r, law, _speed(speed), _gravity(gravity), clip)


__all__ = ["SPHERE_MATERIAL", "SPHERE_RADIUS", "damping_number", "restitution_coefficient",
           "single_sphere_chain", "wall_damping_from_restitution"]
