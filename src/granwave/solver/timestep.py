"""Automatic time step from the physical time scales of an assembly."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from granwave.solver.assembly import Assembly

#: dt = STEP_CONSTANT * sqrt(accuracy) * (shortest time scale). Calibrated so that the default
#: accuracy 1e-4 gives a sensor-force error of about 1e-4 of the incident peak on the paper's
#: steel-wall case (see benchmarks/bench_core.py, which measures it).
STEP_CONSTANT = 0.5
#: The same for the fourth-order kernel (:mod:`granwave.solver.rk4`): dt = STEP_CONSTANT_RK4 *
#: accuracy**(1/4) * (shortest time scale); also calibrated on the paper's case by bench_core.py.
STEP_CONSTANT_RK4 = 0.45
#: The automatic RK4 step follows the contacts (:mod:`granwave.solver.rk4`): omega * h =
#: STEP_CONTROL_RK4 * accuracy**(1/4) for the stiffest contact at each step, calibrated like
#: STEP_CONSTANT_RK4 (sensor-force error <= 1e-4 of the peak at accuracy 1e-4 on the paper's case
#: and on softer walls, other speeds, 40 beads, no or twice the wall damping: bench_core.py and
#: tests/test_rk4.py), and h at most RK4_MAX_STEP_FACTOR times the fixed automatic step.
STEP_CONTROL_RK4 = 1.65
RK4_MAX_STEP_FACTOR = 4.0
#: RK4 is stable for omega * dt < 2.83 (imaginary axis); the same margins as for Verlet.
OMEGA_DT_WARN_RK4 = 0.9
OMEGA_DT_FAIL_RK4 = 2.7
#: Verlet is stable for omega * dt < 2; warn above this fraction of a contact period.
OMEGA_DT_WARN = 0.5
OMEGA_DT_FAIL = 1.9
#: The highest modes of a lumped medium are discretisation artefacts: warn only near instability.
OMEGA_DT_WARN_SPRINGS = 1.5

def time_scales(asm: Assembly) -> dict[str, float]:
    """The shortest contact time, linear contact period and element period of an assembly [s].

    Contact time: Eq. (7) for each Hertz contact with its reduced mass at the impact velocity.
    Linear period: 2 pi / omega of each contact linearised about its initial (static) overlap.
    """
    out: dict[str, float] = {}
    t_contact, t_lin, t_dash = _contact_scales(
        asm.mass, asm.lkind, asm.lk, asm.lgam, asm.lalp, asm.u0, int(asm.term), float(asm.tk),
        float(asm.tgam), float(asm.talp), float(asm.utop0), max(asm.impact_velocity, 1e-3))
    out["contact_time"] = t_contact
    out["linear_contact_period"] = t_lin
    if t_dash < math.inf:
        out["dashpot_time"] = t_dash
    if asm.lumped_dx.size:
        out["element_period"] = float(np.min(math.pi * asm.lumped_dx / asm.lumped_c))
        out["element_transit"] = float(np.min(asm.lumped_dx / asm.lumped_c))
    if asm.tau.size:
        out["layer_transit"] = float(np.min(asm.tau))
    return out


@njit(cache=True)
def _contact_scales(mass, lkind, lk, lgam, lalp, u0, term, tk, tgam, talp, utop0, v):
    """(shortest contact time, linear period, dashpot time mu/gamma) over the Hertz contacts."""
    nb = mass.shape[0]
    t_contact = math.inf
    t_lin = math.inf
    t_dash = math.inf
    for j in range(1, nb + 1):
        if j < nb:
            if lkind[j] != 0:
                continue
            mu = mass[j - 1] * mass[j] / (mass[j - 1] + mass[j])
            k, g, alp = lk[j], lgam[j], lalp[j]
            d0 = u0[j - 1] - u0[j]
        elif term == 1 or term == 2:  # the Hertz contact with a wall or a d'Alembert medium
            mu = mass[nb - 1]
            k, g, alp = tk, tgam, talp
            d0 = u0[nb - 1] - utop0
        else:
            continue
        t_contact = min(t_contact, 3.218 * mu**0.4 * v**-0.2 * k**-0.4)
        if d0 > 0.0:
            t_lin = min(t_lin, 2.0 * math.pi / math.sqrt(1.5 * k * math.sqrt(d0) / mu))
        if alp == 0.0 and g > 0.0:  # linear dashpots (explicit in the schemes)
            t_dash = min(t_dash, mu / g)
    return t_contact, t_lin, t_dash


def shortest_scale(ts: dict) -> float:
    """The time scale the step follows: the shortest contact time, linear contact period or
    element period of :func:`time_scales`."""
    return min(ts["contact_time"], ts["linear_contact_period"], ts.get("element_period", math.inf))


def max_omega_dt(asm: Assembly, max_overlap: np.ndarray, dt: float) -> tuple[float, float]:
    """Largest omega * dt over a run: (Hertz contacts at their largest overlaps, lumped springs).

    A contact's omega^2 = (3/2) A sqrt(delta) (1/m_a + 1/m_b) grows with the overlap, so its
    maximum follows from the largest overlap. For the springs of a lumped medium the Gershgorin
    bound omega^2 <= max_i 2 (k_above + k_below) / m_i is used (exact for a uniform spring chain).
    """
    # (over the links at once: a long chain's Python loop took ~5 us a link, the same arithmetic)
    m = asm.mass
    nb = asm.n_bodies
    d = np.maximum(max_overlap[1:nb + 1], 0.0)
    hertz = asm.lkind[1:nb] == 0
    k_link = np.zeros(nb + 1)  # linearised stiffness of every link
    k_link[1:nb] = np.where(hertz, 1.5 * asm.lk[1:nb] * np.sqrt(d[:nb - 1]), asm.lk[1:nb])
    w2_links = (k_link[1:nb] * (1 / m[:nb - 1] + 1 / m[1:nb]))[hertz]
    if asm.term in (1, 2):
        k_link[nb] = 1.5 * asm.tk * math.sqrt(d[nb - 1])
        w2_links = np.append(w2_links, k_link[nb] / m[nb - 1])
    elif asm.term == 3:
        k_link[nb] = asm.tk
    # (fmax: a NaN is passed over, as the loop's max(w2, x) did)
    w2 = float(np.fmax.reduce(w2_links, initial=0.0))
    i = np.arange(asm.n_beads + 1, nb)  # lumped medium nodes
    w2s = float(np.fmax.reduce(2.0 * (k_link[i] + k_link[i + 1]) / m[i], initial=0.0))
    return math.sqrt(w2) * dt, math.sqrt(w2s) * dt
