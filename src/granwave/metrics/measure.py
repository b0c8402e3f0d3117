"""The scalar metrics of a run, compiled: what sweeps compute next to the kernel, without the GIL.

:func:`measure` applies the detection rules of :mod:`granwave.metrics.rules` (the same compiled
functions :mod:`granwave.analysis` uses on datasets) and the numeric checks of
:func:`granwave.solver.simulate.check_run` (energy balance, largest omega*dt, largest overlap) to
the raw arrays of one run, so that a sweep thread computes them right after the kernel with the
GIL released. ``tests/test_measure.py`` checks them against :mod:`granwave.analysis` on real runs.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from granwave.core import layout as L
from granwave.core.jit import tie_caches
from granwave.core.layout import (  # noqa: F401 - the slots of measure's result, by name here too
    CONTACT_END,
    CONTACT_START,
    ENERGY_BALANCE,
    FINITE,
    INC_PEAK,
    INC_TIME,
    MAX_BEAD_DISP,
    MAX_BEAD_REBOUND,
    MAX_LAST_BEAD_DISP,
    MAX_MEDIUM_DISP,
    N_MEASURES,
    OMEGA_DT,
    OVERLAP_RATIO,
    PSW_PEAK,
    PSW_TIME,
    SENSOR_PRELOAD,
    SSW_PEAK,
    SSW_TIME,
)
from granwave.core.layout import MEASURE_STATUS as STATUS
from granwave.metrics import rules as R

#: STATUS codes: those of granwave.metrics.rules.find_pulses
OK = R.OK


class Detection(NamedTuple):
    """The sensor of a run and the rules that find its pulses (:mod:`granwave.metrics.rules`)."""

    col_a: int  # the sensor force is the mean of the recorded links col_a and col_b
    col_b: int
    first_bead_col: int  # recorded bodies from this column on are beads
    static_load: float  # the static force on the medium [N]
    threshold: float
    min_separation: float
    min_dynamic: float  # granwave.solver.simulate.PreparedRun.min_dynamic_force
    travel_ratio: float  # granwave.solver.simulate.PreparedRun.travel_ratio
    level: float  # the contact level of the medium force


class Checks(NamedTuple):
    """What the numeric checks of a run read (:func:`granwave.solver.simulate.check_run`)."""

    mass: np.ndarray  # (nb,) body masses [kg]
    lk: np.ndarray  # (nb + 1,) Hertz constants of the links
    tk: float  # the terminal contact's
    has_wall: bool  # the terminal link is a Hertz contact with a wall
    radii: np.ndarray  # (nb,) body radii [m]
    impact_energy: float  # [J]
    dt: float  # the (largest) step [s]


@njit(cache=True, nogil=True)
def measure(t, f, top, u, e_steps, max_overlap, detection, checks):
    """All the scalars of one run of a chain on a wall (the :mod:`granwave.core.layout` slots).

    The sensor force is the mean of the link forces f[:, col_a] and f[:, col_b] (``detection``:
    :class:`Detection`); top holds the medium displacement and force, u the recorded bodies
    (beads from column first_bead_col on). ``e_steps`` rows (kinetic, contact, gravity, medium,
    dissipated chain, dissipated wall) give the energy balance as
    :func:`granwave.solver.simulate.check_run` does; omega*dt and the overlap ratio (``checks``:
    :class:`Checks`, ``max_overlap`` of the kernel) are those of its stability and Hertz-range
    checks. Returns (the scalars, the sensor force).
    """
    col_a, col_b, first_bead_col, static_load = (detection.col_a, detection.col_b,
                                                 detection.first_bead_col, detection.static_load)
    threshold, min_separation, min_dynamic = (detection.threshold, detection.min_separation,
                                              detection.min_dynamic)
    travel_ratio, level = detection.travel_ratio, detection.level
    mass, lk, tk, has_wall, radii = checks.mass, checks.lk, checks.tk, checks.has_wall, checks.radii
    impact_energy, dt = checks.impact_energy, checks.dt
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


# the slots of granwave.core.layout and the rules are compiled in: a change there recompiles
tie_caches(globals(), L, R)
