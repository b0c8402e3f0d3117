"""The scalar metrics of a run, compiled: what sweeps compute next to the kernel, without the GIL.

These are the rules of :mod:`granwave.analysis` (incident wave, PSW, SSW by topographic
prominence, parabolic peak refinement, the medium's contact interval) and the numeric checks of
:func:`granwave.solver.simulate.check_run` (energy balance, largest omega*dt, largest overlap),
written as Numba functions so that a sweep thread computes them right after the kernel with the
GIL released. The peak search follows ``scipy.signal.find_peaks`` (local maxima with plateaus
resolved to their middle, ``height`` and ``prominence`` filters with no window), which cannot run
inside a GIL-free thread. ``tests/test_measure.py`` checks both against SciPy and
:mod:`granwave.analysis` on real runs and on random signals.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: indices into the array returned by :func:`measure`
INC_TIME, INC_PEAK, PSW_TIME, PSW_PEAK, SSW_TIME, SSW_PEAK = range(6)
CONTACT_START, CONTACT_END, MAX_BEAD_DISP, MAX_MEDIUM_DISP = range(6, 10)
ENERGY_BALANCE, OMEGA_DT, OVERLAP_RATIO, STATUS, FINITE = range(10, 15)
N_MEASURES = 15
#: STATUS codes: 0 ok; the others are the errors of analysis.find_pulses
OK, NON_FINITE, NO_PULSE, NOT_PEAKED = 0, 1, 2, 3


@njit(cache=True)
def local_maxima(x):
    """Indices of the local maxima of x, plateaus resolved to their middle (as SciPy does)."""
    n = x.shape[0]
    out = np.empty(max(n // 2, 1), dtype=np.int64)
    m = 0
    i = 1
    i_max = n - 1
    while i < i_max:
        if x[i - 1] < x[i]:
            i_ahead = i + 1
            while i_ahead < i_max and x[i_ahead] == x[i]:
                i_ahead += 1
            if x[i_ahead] < x[i]:
                out[m] = (i + i_ahead - 1) // 2
                m += 1
                i = i_ahead
        i += 1
    return out[:m]


@njit(cache=True)
def prominence(x, peak):
    """Topographic prominence of the peak at index ``peak`` (no window), as SciPy computes it."""
    n = x.shape[0]
    xp = x[peak]
    left_min = xp
    i = peak
    while i >= 0 and x[i] <= xp:
        if x[i] < left_min:
            left_min = x[i]
        i -= 1
    right_min = xp
    i = peak
    while i <= n - 1 and x[i] <= xp:
        if x[i] < right_min:
            right_min = x[i]
        i += 1
    return xp - max(left_min, right_min)


@njit(cache=True, inline="always")
def _refine(t, f, i, out, k):
    """Parabola through the sampled maximum and its neighbours: time into out[k], peak out[k+1]."""
    if 0 < i < f.shape[0] - 1:
        y0 = f[i - 1]
        y1 = f[i]
        y2 = f[i + 1]
        den = y0 - 2.0 * y1 + y2
        if den < 0.0:
            x = 0.5 * (y0 - y2) / den
            out[k] = t[i] + x * (t[i + 1] - t[i])
            out[k + 1] = y1 - 0.25 * (y0 - y2) * x
            return
    out[k] = t[i]
    out[k + 1] = f[i]


@njit(cache=True)
def find_pulses(t, f, threshold, min_separation, out):
    """Incident, PSW and SSW of ``f(t)`` into out[0:6] (NaN where absent); returns a STATUS."""
    for k in range(6):
        out[k] = np.nan
    n = f.shape[0]
    fmax = -np.inf
    for i in range(n):
        if not math.isfinite(f[i]):
            return NON_FINITE
        if f[i] > fmax:
            fmax = f[i]
    if fmax <= 0.0:
        return NO_PULSE
    peaks = local_maxima(f)
    i_inc = -1
    for p in peaks:
        if f[p] >= 0.5 * fmax:
            i_inc = p
            break
    if i_inc < 0:
        return NOT_PEAKED
    _refine(t, f, i_inc, out, INC_TIME)
    p_min = threshold * out[INC_PEAK]
    t_min = out[INC_TIME] + min_separation
    found = 0
    fmin = np.min(f)
    for p in peaks:
        # prominence <= f[p] - min(f): low ripples are rejected without their (long) scan
        if t[p] >= t_min and f[p] - fmin >= p_min and prominence(f, p) >= p_min:
            _refine(t, f, p, out, PSW_TIME if found == 0 else SSW_TIME)
            found += 1
            if found == 2:
                break
    return OK


@njit(cache=True)
def contact_interval(t, f, static_load, level, out):
    """Start and end of the main dynamic pulse of the medium force, into out[0:2].

    The rule of :func:`granwave.analysis.contact_interval`.
    """
    n = f.shape[0]
    ipk = 0
    for i in range(n):
        if f[i] - static_load > f[ipk] - static_load:
            ipk = i
    thr = level * (f[ipk] - static_load)
    i0 = 0
    for i in range(ipk - 1, -1, -1):
        if f[i] - static_load <= thr:
            i0 = i + 1
            break
    i1 = n - 1
    for i in range(ipk + 1, n):
        if f[i] - static_load <= thr:
            i1 = i - 1
            break
    if i0 > 0:
        ya = f[i0 - 1] - static_load - thr
        yb = f[i0] - static_load - thr
        out[0] = t[i0 - 1] + (t[i0] - t[i0 - 1]) * ya / (ya - yb) if ya != yb else t[i0 - 1]
    else:
        out[0] = t[0]
    if i1 < n - 1:
        ya = f[i1] - static_load - thr
        yb = f[i1 + 1] - static_load - thr
        out[1] = t[i1] + (t[i1 + 1] - t[i1]) * ya / (ya - yb) if ya != yb else t[i1]
    else:
        out[1] = t[n - 1]


@njit(cache=True, nogil=True)
def measure(t, f, col_a, col_b, top, u, first_bead_col, static_load, threshold, min_separation,
            level, mass, lk, tk, has_wall, max_overlap, radii, e_steps, impact_energy, dt):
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
    medium_force = top[:, 1]
    medium_disp = top[:, 0]
    status = find_pulses(t, sensor_force, threshold, min_separation, out)
    out[STATUS] = status
    tmp = np.zeros(2)
    contact_interval(t, medium_force, static_load, level, tmp)
    out[CONTACT_START] = tmp[0]
    out[CONTACT_END] = tmp[1]
    mbd = 0.0
    for c in range(first_bead_col, u.shape[1]):
        for k in range(nt):
            mbd = max(mbd, abs(u[k, c] - u[0, c]))
    out[MAX_BEAD_DISP] = mbd
    mmd = 0.0
    for k in range(medium_disp.shape[0]):
        mmd = max(mmd, abs(medium_disp[k] - medium_disp[0]))
    out[MAX_MEDIUM_DISP] = mmd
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
