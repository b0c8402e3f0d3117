"""Automatic time step from the physical time scales of an assembly."""

from __future__ import annotations

import math

import numpy as np

from granwave.solver.assembly import Assembly

#: dt = STEP_CONSTANT * sqrt(accuracy) * (shortest time scale). Calibrated so that the default
#: accuracy 1e-4 gives a sensor-force error of about 1e-4 of the incident peak on the paper's
#: steel-wall case (see benchmarks/bench_core.py, which measures it).
STEP_CONSTANT = 0.5
#: The same for the fourth-order kernel (:mod:`granwave.solver.rk4`): dt = STEP_CONSTANT_RK4 *
#: accuracy**(1/4) * (shortest time scale); also calibrated on the paper's case by bench_core.py.
STEP_CONSTANT_RK4 = 0.5
#: RK4 is stable for omega * dt < 2.83 (imaginary axis); the same margins as for Verlet.
OMEGA_DT_WARN_RK4 = 0.9
OMEGA_DT_FAIL_RK4 = 2.7
METHODS = ("verlet", "rk4")
#: Verlet is stable for omega * dt < 2; warn above this fraction of a contact period.
OMEGA_DT_WARN = 0.5
OMEGA_DT_FAIL = 1.9
#: The highest modes of a lumped medium are discretisation artefacts: warn only near instability.
OMEGA_DT_WARN_SPRINGS = 1.5
#: method -> (warn, fail) limits of the largest contact omega * dt, and the stability limit
OMEGA_DT_LIMITS = {"verlet": (OMEGA_DT_WARN, OMEGA_DT_FAIL, 2.0),
                   "rk4": (OMEGA_DT_WARN_RK4, OMEGA_DT_FAIL_RK4, 2.83)}


def time_scales(asm: Assembly) -> dict[str, float]:
    """The shortest contact time, linear contact period and element period of an assembly [s].

    Contact time: Eq. (7) for each Hertz contact with its reduced mass at the impact velocity.
    Linear period: 2 pi / omega of each contact linearised about its initial (static) overlap.
    """
    out: dict[str, float] = {}
    v = max(asm.impact_velocity, 1e-3)
    m = asm.mass
    nb = asm.n_bodies
    j = np.flatnonzero(asm.lkind[1:nb] == 0) + 1  # interior Hertz links
    mu = m[j - 1] * m[j] / (m[j - 1] + m[j])
    k = asm.lk[j]
    d0 = asm.u0[j - 1] - asm.u0[j]
    if asm.term in (1, 2):  # the Hertz contact with a wall or a d'Alembert medium
        mu = np.append(mu, m[nb - 1])
        k = np.append(k, asm.tk)
        d0 = np.append(d0, asm.u0[nb - 1] - asm.utop0)
    t_contact = float(np.min(3.218 * mu**0.4 * v**-0.2 * k**-0.4)) if k.size else math.inf
    loaded = d0 > 0
    t_lin = math.inf
    if np.any(loaded):
        w = np.sqrt(1.5 * k[loaded] * np.sqrt(d0[loaded]) / mu[loaded])
        t_lin = float(np.min(2 * math.pi / w))
    out["contact_time"] = t_contact
    out["linear_contact_period"] = t_lin
    # dashpot relaxation time mu / gamma of the linear dashpots (explicit in the scheme)
    g = asm.lgam[j][asm.lalp[j] == 0.0]
    mu_g = (mu[: j.size])[asm.lalp[j] == 0.0]
    if asm.term in (1, 2) and asm.talp == 0.0:
        g = np.append(g, asm.tgam)
        mu_g = np.append(mu_g, m[nb - 1])
    if np.any(g > 0):
        out["dashpot_time"] = float(np.min(mu_g[g > 0] / g[g > 0]))
    if asm.lumped_dx.size:
        out["element_period"] = float(np.min(math.pi * asm.lumped_dx / asm.lumped_c))
        out["element_transit"] = float(np.min(asm.lumped_dx / asm.lumped_c))
    if asm.tau.size:
        out["layer_transit"] = float(np.min(asm.tau))
    return out


def choose_time_step(asm: Assembly, accuracy: float = 1e-4, method: str = "verlet",
                     ts: dict | None = None) -> float:
    """dt for a target relative accuracy of the sensor force.

    ``method`` "verlet" (second order) or "rk4" (fourth order); ``ts`` the :func:`time_scales` of
    ``asm`` if already known.
    """
    ts = time_scales(asm) if ts is None else ts
    scale = min(ts["contact_time"], ts["linear_contact_period"], ts.get("element_period", math.inf))
    if method == "rk4":
        dt = STEP_CONSTANT_RK4 * accuracy**0.25 * scale
        if "dashpot_time" in ts:  # stable for dt < 2.78 mass/gamma; well inside for accuracy
            dt = min(dt, 0.25 * ts["dashpot_time"])
        return dt
    dt = STEP_CONSTANT * math.sqrt(accuracy) * scale
    if "element_transit" in ts:
        dt = min(dt, 0.5 * ts["element_transit"])
    if "layer_transit" in ts:
        dt = min(dt, 0.5 * ts["layer_transit"])
    if "dashpot_time" in ts:
        dt = min(dt, 0.05 * ts["dashpot_time"])
    return dt


def max_omega_dt(asm: Assembly, max_overlap: np.ndarray, dt: float) -> tuple[float, float]:
    """Largest omega * dt over a run: (Hertz contacts at their largest overlaps, lumped springs).

    A contact's omega^2 = (3/2) A sqrt(delta) (1/m_a + 1/m_b) grows with the overlap, so its
    maximum follows from the largest overlap. For the springs of a lumped medium the Gershgorin
    bound omega^2 <= max_i 2 (k_above + k_below) / m_i is used (exact for a uniform spring chain).
    """
    m = asm.mass
    nb = asm.n_bodies
    w2 = 0.0
    k_link = np.zeros(nb + 1)  # linearised stiffness of every link
    for j in range(1, nb + 1):
        d = max(float(max_overlap[j]), 0.0)
        if j < nb and asm.lkind[j] == 0:
            k_link[j] = 1.5 * asm.lk[j] * math.sqrt(d)
            w2 = max(w2, k_link[j] * (1 / m[j - 1] + 1 / m[j]))
        elif j < nb:
            k_link[j] = asm.lk[j]
        elif asm.term in (1, 2):
            k_link[j] = 1.5 * asm.tk * math.sqrt(d)
            w2 = max(w2, k_link[j] / m[nb - 1])
        elif asm.term == 3:
            k_link[j] = asm.tk
    w2s = 0.0
    for i in range(asm.n_beads + 1, nb):  # lumped medium nodes
        w2s = max(w2s, 2.0 * (k_link[i] + k_link[i + 1]) / m[i])
    return math.sqrt(w2) * dt, math.sqrt(w2s) * dt
