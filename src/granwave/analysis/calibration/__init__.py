"""Calibration of the dissipation coefficients (Appendix of the paper), SI units.

Two parts:

* **Wall damping gamma_w from restitution (Eq. 16).** A sphere dropped on a wall obeys
  ``m u'' = -A_w u^(3/2) - gamma_w u' + m g`` while in contact (``u`` the approach, > 0 in
  contact). :func:`restitution_coefficient` integrates it and returns rebound / impact speed;
  :func:`wall_damping_from_restitution` inverts it by root finding. :func:`table2_consistency`
  reproduces Table 2 both ways and :func:`consistent_impact_speed` finds the impact speed at which
  the two columns of Table 2 agree best.

  The restitution of a linear dashpot on a Hertz contact is **not** a material constant: in the
  units of the undamped impact (max approach ``u_m = (5 m V^2 / (4 A))^(2/5)``, time ``u_m / V``)
  Eq. (16) reads ``x'' = -(5/4) x^(3/2) - zeta x' + G`` with the damping number
  ``zeta = gamma u_m / (m V) = (5/4)^(2/5) gamma m^(-3/5) A^(-2/5) V^(-1/5)`` (see
  :func:`damping_number`) and the gravity number ``G = g u_m / V^2``. The restitution is a function
  of ``zeta`` (and weakly of ``G``), so it depends on the impact speed as ``V^(-1/5)``: slower
  impacts lose relatively more. Every function here therefore takes the impact ``speed``.

* **Chain damping gamma_c from force histories (Eq. 15).** :func:`fit_chain_damping` minimises
  ``R^2(gamma) = sum_i int_0^t_f (f_i^exp - f_i^sim(gamma))^2 dt`` over the instrumented beads, with
  ``f^sim`` from :func:`granwave.simulate`, and reports the estimate with its standard error.
  :func:`read_force_csv` reads measured histories.

Sign convention: the paper prints gamma as negative numbers (its Eq. 1 sign convention); granwave
uses the positive dissipative magnitude throughout (Table 2 steel: 34.05 kg/s).
"""

from __future__ import annotations

from granwave.analysis.calibration import restitution
from granwave.analysis.calibration.chain_damping import (
    ChainDampingFit,
    chain_damping_residual,
    fit_chain_damping,
)
from granwave.analysis.calibration.force_data import read_force_csv
from granwave.analysis.calibration.restitution import (
    damping_number,
    restitution_coefficient,
    single_sphere_chain,
    wall_damping_from_restitution,
)
from granwave.analysis.calibration.table2 import ImpactSpeedFit, consistent_impact_speed, table2_consistency

#: the paper's drop-test sphere (public as before, outside ``__all__``)
SPHERE_MATERIAL = restitution.SPHERE_MATERIAL
SPHERE_RADIUS = restitution.SPHERE_RADIUS

__all__ = [
    "ChainDampingFit",
    "ImpactSpeedFit",
    "chain_damping_residual",
    "consistent_impact_speed",
    "damping_number",
    "fit_chain_damping",
    "read_force_csv",
    "restitution_coefficient",
    "single_sphere_chain",
    "table2_consistency",
    "wall_damping_from_restitution",
]
