"""The detection rules, compiled once and used everywhere (datasets, batches, sweeps, studies).

1. **Incident wave**: the first local maximum of the sensor force whose dynamic height (force minus
   its value at t = 0, the preload) is at least half the record's largest dynamic force. A record
   whose dynamic force never exceeds ``min_dynamic`` (for a simulation: what gravity alone makes
   at the sensor, the weight of the beads above, five times that when the chain starts touching
   and settles, which overshoots it several times; 1e-3 of the force at t = 0 at least) carries no
   solitary wave from the impact (the wave has not arrived, or the impact is too weak): it is
   reported as such (status ``NO_WAVE``), never as numbers. Peak heights are total forces, the
   preload included, as the paper's sensor forces.
2. **Reflected waves**: later local maxima whose topographic prominence is at least
   max(``threshold`` x the incident peak, ``min_prominence``) (and, with a ``min_prominence``, the
   noise floor of measured data, whose height above the start is at least that) and that come at
   least
   max(``min_separation``, ``travel_ratio`` x the incident time) after the incident peak; the first
   is the PSW, the second the SSW. An SSW that does not pass is *absent*. ``travel_ratio`` is a
   physical lower bound for a record that starts at the impact: a reflection travels 2 (N - s)
   bead spacings after the incident wave's s, so it cannot come sooner than (N - s) / s x the
   incident time; half of that is used (granwave's simulations), which rejects the ripples of a
   dispersive tail (precompressed chains). Reflected waves are searched in the whole record: a
   record far longer than the round trip can pick up later re-impacts of the chain.
3. Peak times and heights are refined by a parabola through the sampled maximum and its neighbours.
4. **Wall contact**: the first dynamic pulse of the medium force: from where it first exceeds the
   static load by ``level`` (5 %) of its largest dynamic value to where it first falls back below
   that level (crossings interpolated linearly), or to the bottom of the first valley after which
   it rises again by more than ``VALLEY_RISE`` (1 %) of its dynamic peak (the next collision of the
   last bead begins there; a small fraction, so that the end does not jump between neighbouring
   configurations whose valleys differ a little).
5. **Displacements** from rest (the state at t = 0), positive toward the medium: the largest of any
   bead, the largest of the last bead, and the largest rebound (away from the medium).

The peak search follows ``scipy.signal.find_peaks`` (plateaus resolved to their middle, prominence
without a window); ``tests/test_measure.py`` checks it against SciPy on random signals. The
functions are Numba-compiled (``nogil``) so that sweep threads call them next to the kernel.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

DEFAULT_THRESHOLD = 0.05
DEFAULT_MIN_SEPARATION = 20e-6  # [s]
DEFAULT_CONTACT_LEVEL = 0.05
#: a record whose dynamic force stays below this fraction of its force at t = 0 has no wave
MIN_DYNAMIC_FRACTION = 1e-3
#: a valley of the medium force from which it rises again by this fraction of its dynamic peak
#: ends the first pulse
VALLEY_RISE = 0.01

#: status of :func:`find_pulses`
OK, NON_FINITE, NO_PULSE, NOT_PEAKED, NO_WAVE = 0, 1, 2, 3, 4
#: what each status means (completed with the sensor and the record by the callers)
STATUS_TEXT = {
    NON_FINITE: "the sensor force contains non-finite values",
    NO_PULSE: "no compressive pulse at the sensor",
    NOT_PEAKED: "the incident wave has not peaked at the sensor within the record: lengthen t_end",
    NO_WAVE: "no solitary wave from the impact at the sensor within the record (its dynamic force "
             "stays below what gravity alone makes there): lengthen t_end or raise the impact "
             "velocity",
}
#: slots of the ``out`` array of :func:`find_pulses`
INC_TIME, INC_PEAK, PSW_TIME, PSW_PEAK, SSW_TIME, SSW_PEAK = range(6)


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True, inline="always")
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


@njit(cache=True, nogil=True)
def find_pulses(t, f, threshold, min_separation, min_prominence, min_dynamic, travel_ratio, out):
    """Incident, PSW and SSW of ``f(t)`` into out[0:6] (NaN where absent); returns a status."""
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
    if fmax - f[0] <= max(min_dynamic, MIN_DYNAMIC_FRACTION * abs(f[0])):
        return NO_WAVE
    peaks = local_maxima(f)
    i_inc = -1
    for p in peaks:
        if f[p] - f[0] >= 0.5 * (fmax - f[0]):  # half the record's largest dynamic force
            i_inc = p
            break
    if i_inc < 0:
        return NOT_PEAKED
    _refine(t, f, i_inc, out, INC_TIME)
    p_min = max(threshold * out[INC_PEAK], min_prominence)
    t_min = out[INC_TIME] + max(min_separation, travel_ratio * out[INC_TIME])
    found = 0
    fmin = np.min(f)
    for p in peaks:
        # prominence <= f[p] - min(f): low ripples are rejected without their (long) scan
        if min_prominence > 0.0 and f[p] - f[0] < min_prominence:
            continue  # (a noise floor: a noise spike's prominence spans the noise's range)
        if t[p] >= t_min and f[p] - fmin >= p_min and prominence(f, p) >= p_min:
            _refine(t, f, p, out, PSW_TIME if found == 0 else SSW_TIME)
            found += 1
            if found == 2:
                break
    return OK


@njit(cache=True, nogil=True)
def first_pulse(t, f, static_load, level, out):
    """Start and end of the first dynamic pulse of a medium force ``f(t)`` into out[0:2].

    With ``d = f - static_load`` and ``D`` its largest value, the pulse starts where ``d`` first
    exceeds ``level * D`` and ends where it first falls back to that level, or at the bottom of the
    first valley after which ``d`` rises again by more than ``VALLEY_RISE * D`` (the next collision
    of the last bead with the medium begins there), whichever comes first. NaN, NaN if the force
    never rises above the static load; the end is NaN if the record ends inside the pulse (no
    contact time is reported for a pulse that has not ended).
    """
    n = f.shape[0]
    peak = 0.0
    for i in range(n):
        peak = max(peak, f[i] - static_load)
    if not peak > 0.0:
        out[0] = np.nan
        out[1] = np.nan
        return
    thr = level * peak
    rise = VALLEY_RISE * peak
    i0 = -1
    for i in range(n):
        if f[i] - static_load > thr:
            i0 = i
            break
    if i0 > 0:
        ya = f[i0 - 1] - static_load - thr
        yb = f[i0] - static_load - thr
        out[0] = t[i0 - 1] + (t[i0] - t[i0 - 1]) * ya / (ya - yb) if ya != yb else t[i0 - 1]
    else:
        out[0] = t[0]
    out[1] = np.nan  # (unless the pulse ends within the record)
    run_max = f[i0] - static_load
    valley = np.inf
    i_valley = -1
    for i in range(i0 + 1, n):
        d = f[i] - static_load
        if d <= thr:
            ya = f[i - 1] - static_load - thr
            yb = d - thr
            out[1] = t[i - 1] + (t[i] - t[i - 1]) * ya / (ya - yb) if ya != yb else t[i - 1]
            return
        if valley < np.inf and d - valley > rise and run_max - valley > rise:
            out[1] = t[i_valley]
            return
        if d >= run_max:
            run_max = d
            valley = np.inf
        elif d < valley:
            valley = d
            i_valley = i


@njit(cache=True, nogil=True)
def displacement_extremes(u, first_bead_col, last_bead_col, out):
    """Largest displacement toward the medium of any bead and of the last bead, and the largest
    rebound, from rest (columns ``first_bead_col..`` of ``u`` are beads) into out[0:3]."""
    toward = 0.0
    rebound = 0.0
    last = 0.0
    nt = u.shape[0]
    for c in range(first_bead_col, u.shape[1]):
        for k in range(nt):
            d = u[k, c] - u[0, c]
            toward = max(toward, d)
            rebound = max(rebound, -d)
            if c == last_bead_col:
                last = max(last, d)
    out[0] = toward
    out[1] = last
    out[2] = rebound


@njit(cache=True, nogil=True)
def largest_change(x):
    """max |x - x[0]| (the medium top's largest displacement from rest)."""
    m = 0.0
    for k in range(x.shape[0]):
        m = max(m, abs(x[k] - x[0]))
    return m


def restitution(t: np.ndarray, u: np.ndarray, v: np.ndarray, u_top: np.ndarray,
                impact_velocity: float, force: np.ndarray | None = None,
                initial_overlap: float = 0.0) -> float | None:
    """Rebound over impact velocity of a sphere on a medium (the single-ball test, Eq. 16).

    The rebound velocity is the sphere's velocity where its contact ends, the instant the contact
    force returns to zero for good (what a drop test measures, and the definition of
    :func:`granwave.model.restitution.restitution_coefficient`): the first sample after the largest
    overlap ``u - u_top + initial_overlap`` where either the overlap is no longer positive (an
    elastic contact, or the literal Eq. 16 whose dashpot pulls until then: the end is the overlap's
    zero crossing, interpolated) or the contact carries no ``force`` while still overlapping (a
    clipped dashpot whose force reached zero, Thornton's contact back at its dent delta_p: the end
    is where the force's last two samples extrapolate to zero). Past the end the sphere flies
    freely, so its velocity there is the first free sample's brought back along the free flight's
    own slope (that of the next sample): exact but for the end's time, off by at most a sample
    interval times gravity (1e-5 of 0.44 m/s at 0.5 us). An interpolation across the end would be
    off by the force's jump (the literal Eq. 16) or curvature over a sample (1e-4 on a 440C wall at
    0.5 us). None if the sphere has not separated within the record. Without ``force`` the contact
    ends at the undeformed surface.
    """
    d = u - u_top + initial_overlap
    k0 = int(np.argmax(d))
    if impact_velocity <= 0:
        return None
    over = d[k0:] <= 0.0
    if force is not None:
        over |= force[k0:] == 0.0
    out = np.flatnonzero(over)
    if out.size == 0 or k0 + int(out[0]) == 0:
        return None
    k = k0 + int(out[0])
    if d[k] <= 0.0:  # the overlap crosses zero between the samples k - 1 and k
        lam = d[k - 1] / (d[k - 1] - d[k])
    else:  # the force reaches zero: where its last two samples extrapolate to it
        f1 = force[k - 1]
        f2 = force[k - 2] if k - 2 >= k0 else f1
        lam = min(1.0, f1 / (f2 - f1) * (t[k - 1] - t[k - 2]) / (t[k] - t[k - 1])) \
            if f2 > f1 > 0.0 else 1.0
    t_sep = t[k - 1] + lam * (t[k] - t[k - 1])
    if k + 1 < t.size:  # the free flight's slope (gravity), from the samples past the end
        slope = (v[k + 1] - v[k]) / (t[k + 1] - t[k])
    else:
        slope = (v[k] - v[k - 1]) / (t[k] - t[k - 1])
    return float(-(v[k] - slope * (t[k] - t_sep)) / impact_velocity)


__all__ = ["DEFAULT_CONTACT_LEVEL", "DEFAULT_MIN_SEPARATION", "DEFAULT_THRESHOLD",
           "MIN_DYNAMIC_FRACTION", "VALLEY_RISE", "STATUS_TEXT", "displacement_extremes", "find_pulses",
           "first_pulse", "largest_change", "local_maxima", "prominence", "restitution"]
