"""The scalar metrics of a run, compiled: what sweeps compute next to the kernel, without the GIL.

:func:`measure` applies the detection rules of :mod:`granwave.metrics.rules` (the same compiled
functions :mod:`granwave.analysis` uses on datasets) and the numeric checks of
:func:`granwave.solver.simulate.check_run` (energy balance, largest omega*dt, largest overlap) to
the raw arrays of one run, so that a sweep thread computes them right after the kernel with the
GIL released. ``tests/test_measure.py`` checks them against :mod:`granwave.analysis` on real runs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from granwave.metrics import rules as R

#: indices into the array returned by :func:`measure`
INC_TIME, INC_PEAK, PSW_TIME, PSW_PEAK, SSW_TIME, SSW_PEAK = range(6)
CONTACT_START, CONTACT_END, MAX_BEAD_DISP, MAX_MEDIUM_DISP = range(6, 10)
ENERGY_BALANCE, OMEGA_DT, OVERLAP_RATIO, STATUS, FINITE = range(10, 15)
MAX_LAST_BEAD_DISP, MAX_BEAD_REBOUND, SENSOR_PRELOAD = range(15, 18)
N_MEASURES = 18
#: STATUS codes: those of granwave.metrics.rules.find_pulses
OK = R.OK


@njit(cache=True, nogil=True)
def measure(t, f, col_a, col_b, top, u, first_bead_col, static_load, threshold, min_separation,
            min_dynamic, travel_ratio, level, mass, lk, tk, has_wall, max_overlap, radii, e_steps,
            impact_energy, dt):
    """All the scalars of one run of a chain on a wall (see the index constants).

    The sensor force is the mean of the link forces f[:, col_a] and f[:, col_b]; top holds the
    medium displacement and force, u the recorded bodies (beads from column first_bead_col on).
    ``e_steps`` rows (kinetic, contact, gravity, medium, dissipated chain, dissipated wall) give
    the energy balance as :func:`granwave.solver.simulate.check_run` does; omega*dt and the
    overlap ratio are those of its stability and Hertz-range checks. Returns (the scalars, the
    sensor force).
    """
    out = np.full(N_MEASURES, np.nan)
    nt = t.shape[0]
    sensor_force = np.empty(nt)
    finite = True
    for k in range(nt):
        sensor_force[k] = 0.5 * (f[k, col_a] + f[k, col_b])
        finite = finite and math.isfinite(sensor_force[k] + top[k, 0] + top[k, 1])
    for x in e_steps.ravel():
        finite = finite and math.isfinite(x)
    out[FINITE] = 1.0 if finite else 0.0  # the outputs the metrics use (and the energies)
    out[SENSOR_PRELOAD] = sensor_force[0]
    medium_force = top[:, 1]
    medium_disp = top[:, 0]
    status = R.find_pulses(t, sensor_force, threshold, min_separation, 0.0, min_dynamic,
                           travel_ratio, out)
    out[STATUS] = status
    tmp = np.zeros(3)
    R.first_pulse(t, medium_force, static_load, level, tmp)
    out[CONTACT_START] = tmp[0]
    out[CONTACT_END] = tmp[1]
    R.displacement_extremes(u, first_bead_col, u.shape[1] - 1, tmp)
    out[MAX_BEAD_DISP] = tmp[0]
    out[MAX_LAST_BEAD_DISP] = tmp[1]
    out[MAX_BEAD_REBOUND] = tmp[2]
    out[MAX_MEDIUM_DISP] = R.largest_change(medium_disp)
    # energy balance, relative to the impact energy or the largest mechanical energy
    scale = impact_energy
    for k in range(e_steps.shape[0]):
        scale = max(scale, e_steps[k, 0] + e_steps[k, 1])
    e0 = 0.0
    for c in range(e_steps.shape[1]):
        e0 += e_steps[0, c]
    worst = 0.0
    for k in range(e_steps.shape[0]):
        ek = 0.0
        for c in range(e_steps.shape[1]):
            ek += e_steps[k, c]
        worst = max(worst, abs(ek - e0))
    out[ENERGY_BALANCE] = worst / scale if scale > 0.0 else 0.0
    # largest omega * dt of the Hertz contacts, and overlap / smaller radius
    nb = mass.shape[0]
    w2 = 0.0
    ratio = 0.0
    for j in range(1, nb + 1):
        d = max(max_overlap[j], 0.0)
        if j < nb:
            w2 = max(w2, 1.5 * lk[j] * math.sqrt(d) * (1.0 / mass[j - 1] + 1.0 / mass[j]))
            ratio = max(ratio, max_overlap[j] / min(radii[j - 1], radii[j]))
        elif has_wall:
            w2 = max(w2, 1.5 * tk * math.sqrt(d) / mass[nb - 1])
            ratio = max(ratio, max_overlap[j] / radii[nb - 1])
    out[OMEGA_DT] = math.sqrt(w2) * dt
    out[OVERLAP_RATIO] = ratio
    return out, sensor_force
