"""Automatic time step from the physical time scales of an assembly."""

from __future__ import annotations

import math

import numpy as np

from granwave.solver.assembly import Assembly

#: dt = STEP_CONSTANT * sqrt(accuracy) * (shortest time scale). Calibrated so that the default
#: accuracy 1e-4 gives a sensor-force error of about 1e-4 of the incident peak on the paper's
#: steel-wall case (see benchmarks/bench_core.py, which measures it).
STEP_CONSTANT = 0.5
#: Verlet is stable for omega * dt < 2; warn above this fraction of a contact period.
OMEGA_DT_WARN = 0.5
OMEGA_DT_FAIL = 1.9


def time_scales(asm: Assembly) -> dict[str, float]:
    """The shortest contact time, linear contact period and element period of an assembly [s]."""
    out: dict[str, float] = {}
    v = max(asm.impact_velocity, 1e-3)
    m = asm.mass
    nb = asm.n_bodies
    t_contact = math.inf
    t_lin = math.inf
    for j in range(1, nb + 1):
        if j < nb:
            if asm.lkind[j] != 0:
                continue
            mu = m[j - 1] * m[j] / (m[j - 1] + m[j])
            k = asm.lk[j]
        elif asm.term in (1, 2):
            mu = m[nb - 1]
            k = asm.tk
        else:
            continue
        t_contact = min(t_contact, 3.218 * mu**0.4 * v**-0.2 * k**-0.4)
        load = asm.static_load if j == asm.medium_link else 0.0
        if load > 0:
            delta0 = (load / k) ** (2.0 / 3.0)
            t_lin = min(t_lin, 2 * math.pi / math.sqrt(1.5 * k * math.sqrt(delta0) / mu))
    out["contact_time"] = t_contact
    out["linear_contact_period"] = t_lin
    if asm.lumped_dx.size:
        out["element_period"] = float(np.min(math.pi * asm.lumped_dx / asm.lumped_c))
        out["element_transit"] = float(np.min(asm.lumped_dx / asm.lumped_c))
    if asm.tau.size:
        out["layer_transit"] = float(np.min(asm.tau))
    return out


def choose_time_step(asm: Assembly, accuracy: float = 1e-4) -> float:
    """dt for a target relative accuracy of the sensor force (second-order scheme)."""
    ts = time_scales(asm)
    scale = min(ts["contact_time"], ts["linear_contact_period"], ts.get("element_period", math.inf))
    dt = STEP_CONSTANT * math.sqrt(accuracy) * scale
    if "element_transit" in ts:
        dt = min(dt, 0.5 * ts["element_transit"])
    if "layer_transit" in ts:
        dt = min(dt, 0.5 * ts["layer_transit"])
    return dt


def max_omega_dt(asm: Assembly, max_overlap: np.ndarray, dt: float) -> float:
    """Largest omega * dt of the Hertz contacts over a run, from their largest overlaps.

    omega^2 = (3/2) A sqrt(delta) (1/m_a + 1/m_b) grows with the overlap, so its maximum over the
    run follows from the maximum overlap of each contact.
    """
    m = asm.mass
    nb = asm.n_bodies
    w2 = 0.0
    for j in range(1, nb + 1):
        d = max(float(max_overlap[j]), 0.0)
        if j < nb and asm.lkind[j] == 0:
            w2 = max(w2, 1.5 * asm.lk[j] * math.sqrt(d) * (1 / m[j - 1] + 1 / m[j]))
        elif j == nb and asm.term in (1, 2):
            w2 = max(w2, 1.5 * asm.tk * math.sqrt(d) / m[nb - 1])
    return math.sqrt(w2) * dt
