"""Fourth-order kernel for chains on a wall: classical Runge-Kutta with located contact events.

Scope: bodies 0..nb-1 (striker and beads) joined by Hertz links (with any dissipation of
:mod:`granwave.contact`), the last one touching a semi-infinite wall (terminal Hertz link; the
kernel also runs a chain on nothing, which :func:`granwave.solver.assembly.assemble` never builds).
Media with internal degrees of freedom (rods, stacks, lumped media) use the Verlet kernel of
:mod:`granwave.solver.kernels`.

Scheme: classical RK4 on (u, v) with the set of closed contacts frozen over a step. After a trial
step (its end evaluation included), the first instant within it where a contact opens or closes,
or (clip) where a damped contact's unclipped force A d^1.5 + g d' changes sign (the clipped force
reaches zero: a kink), is located on the step's cubic Hermite interpolant (of the overlap, or of
that force with its rate) and the step is redone up to it, so the dashpot's force jump, the kink of
the clip and the onset of delta^(3/2) never sit inside a step. Dissipated energy is integrated with
the same RK weights. Outputs at the sample times come from cubic Hermite interpolants over the step
(positions from positions and velocities, velocities from velocities and accelerations; forces
from forces and their rates, or from the interpolated overlap where a step changes branch or
passes near zero overlap): no loss of order between steps.

Step: fixed (dt given), or, with step control (the automatic choice), each step sized so that
omega * h is constant, omega the angular frequency of the stiffest contact at that moment (or of
the impact a closing contact is heading for): long steps while the chain is quiet, short ones
while the wave is strongest, for the same accuracy in about 15 % fewer steps.

Why: the same accuracy as Verlet with about a ninth of the steps (four force evaluations each),
which is what sweeps need (``benchmarks/bench_sweep.py``; accuracy in ``benchmarks/bench_core.py``,
order and reference comparisons in ``tests/test_rk4.py``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from granwave.solver import _layout as L

# Constants are repeated here, not imported: numba's on-disk cache of this module would not notice
# a change in kernels.py (tests/test_rk4.py checks that they agree).
FASTMATH = False
GAP_EPS = 1e-15  # [m]
MAX_EVENTS_PER_STEP = 200
#: A clip kink within this fraction of a step from its start is left inside the step: the split
#: before it, aimed on the interpolant of A d^1.5 + g d', lands 1e-4..5e-3 of a step short, and
#: a second split would cost a whole step for an error ~1e-4 of an unlocated kink's. It is also
#: what stops splits from cascading at a kink (with 0 a run was seen to end in NaN).
CLIP_MIN_THETA = 1e-2
TERM_NONE = 0
TERM_WALL = 1



@njit(cache=True, inline="always", fastmath=FASTMATH)
def _hermite(th, h, y0, d0, y1, d1):
    """Cubic Hermite interpolant at th in [0, 1] of y with derivative d over a step h."""
    t2 = th * th
    t3 = t2 * th
    return ((2.0 * t3 - 3.0 * t2 + 1.0) * y0 + (t3 - 2.0 * t2 + th) * h * d0
            + (3.0 * t2 - 2.0 * t3) * y1 + (t3 - t2) * h * d1)


@njit(cache=True, fastmath=FASTMATH)
def _first_crossing(h, y0, d0, y1, d1, closing):
    """First th in (0, 1] where the Hermite overlap crosses zero (upwards if closing).

    Returns the bracket's upper end (the state there is past the crossing): a scan in eighths,
    then regula falsi with the Illinois rule down to a bracket of 1e-15.
    """
    sign = 1.0 if closing else -1.0  # sign * y > 0: past the crossing
    n = 8
    lo = 0.0
    hi = 1.0
    ylo = sign * y0
    yhi = sign * y1
    for k in range(1, n + 1):
        th = k / n
        y = sign * _hermite(th, h, y0, d0, y1, d1)
        if y > 0.0:
            hi = th
            yhi = y
            break
        lo = th
        ylo = y
    side = 0
    width = 2.0 * (hi - lo)
    for _ in range(100):  # (at least every other step halves the bracket: 1e-15 in < 100)
        if hi - lo < 1e-15:
            break
        mid = hi - yhi * (hi - lo) / (yhi - ylo) if yhi > ylo else 0.5 * (lo + hi)
        if not lo < mid < hi or hi - lo > 0.5 * width:  # (a bracket that stopped halving)
            mid = 0.5 * (lo + hi)
        width = hi - lo
        y = sign * _hermite(mid, h, y0, d0, y1, d1)
        if y > 0.0:
            hi = mid
            yhi = y
            if side == 1:
                ylo *= 0.5
            side = 1
        else:
            lo = mid
            ylo = y
            if side == -1:
                yhi *= 0.5
            side = -1
    return hi


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def integrate_rk4(mass, fext, u0, v0, lk, lgam, lalp, clip, term, tk, tgam, talp, dt, t_end,
                  t_out, rec_bodies, rec_links, full_record, energy_every, step_control):
    """Integrate from 0 to t_end; sample at the times t_out.

    Returns (u_out, v_out, f_out, top_out, e_out, e_steps, stats, max_overlap): displacements and
    velocities of the bodies rec_bodies, forces of the links rec_links, top_out[k] = (the wall's
    displacement, 0, and the wall force), the energies (kinetic, contact, gravity, 0, dissipated in the chain,
    at the wall) at the samples, and at the step ends every ``energy_every`` steps and at the last
    (e_steps); stats and max_overlap as :func:`granwave.solver.kernels.integrate`, and stats[8]
    the largest omega * h of the step control, stats[9] the largest step taken. Without
    ``full_record`` (what sweeps need) v_out and e_out have no rows. ``step_control`` 0: steps of
    dt; > 0: steps that follow the contacts (see below), at most dt.
    """
    nb = mass.shape[0]
    nout = t_out.shape[0]
    nrb = rec_bodies.shape[0]
    nrl = rec_links.shape[0]
    u_out = np.full((nout, nrb), np.nan)
    v_out = np.full((nout if full_record else 0, nrb), np.nan)
    f_out = np.full((nout, nrl), np.nan)
    top_out = np.full((nout, 2), np.nan)
    e_smp = np.full((nout if full_record else 0, 6), np.nan)
    adaptive = step_control > 0.0
    n_steps = int(math.ceil(t_end / dt - 1e-9))
    ne_cap = n_steps // max(energy_every, 1) + 4
    e_out = np.zeros((ne_cap, 6))
    stats = np.zeros(L.N_STATS)
    max_overlap = np.zeros(nb + 1)
    inv_mass = 1.0 / mass
    floor = 0.0 if clip else -np.inf
    lin = True
    for j in range(1, nb):
        lin = lin and lalp[j] == 0.0
    wall = term == TERM_WALL

    u = u0.copy()
    v = v0.copy()
    us = np.empty(nb)
    vs = np.empty(nb)
    un = np.empty(nb)
    vn = np.empty(nb)
    # accelerations and dissipated powers of the evaluations: 0 at the step start, 1..3 the RK
    # stages, 4 at the step end (rows of one array: no reference counting in the stage loop)
    ak = np.zeros((5, nb))
    pk = np.zeros((5, 2))
    # the unclipped force A d^1.5 + gamma d' of every link at each evaluation (rows 0 and 4, the
    # step ends, are used: its sign change is where a clipped contact force reaches zero, a kink
    # located like an opening)
    G = np.zeros((5, nb + 1))
    clip_events = clip
    F = np.zeros(nb + 1)
    P = np.zeros(nb + 1)
    # recorded links (and the wall, last column): force at the start, at the end, their rates;
    # by_rate: the output is the Hermite interpolant of force and rate (linear dashpots)
    frec = np.zeros((4, nrl + 1))
    by_rate = np.zeros(nrl, dtype=np.bool_)
    cubic = np.zeros(nrl + 1, dtype=np.bool_)
    Yf = np.zeros((nrl + 1, 4))
    Yu = np.zeros((nrb + 1, 4))
    c_wall = -1  # the wall's column of f_out (a copy of top_out[:, 1]) and the last bead's of u_out
    c_last = -1
    for c in range(nrl):
        j = rec_links[c]
        by_rate[c] = (lin and j < nb) or (j == nb and talp == 0.0)
        if j == nb:
            c_wall = c
    for c in range(nrb):
        if rec_bodies[c] == nb - 1:
            c_last = c
    closed = np.zeros(nb + 1, dtype=np.bool_)
    for j in range(1, nb + 1):
        if j < nb:
            d = u[j - 1] - u[j]
            dd = v[j - 1] - v[j]
        elif wall:
            d = u[nb - 1]
            dd = v[nb - 1]
        else:
            continue
        closed[j] = d > 0.0 or (d == 0.0 and dd > 0.0)
        max_overlap[j] = d

    diss_c = 0.0
    diss_w = 0.0
    # energies at t = 0 first: the balance must include the impact's first step
    _energy_row(u, v, nb, lk, term, tk, mass, fext, e_out[0])
    n_e = 1
    iout = 0
    t = 0.0
    events = 0
    status = L.STATUS_OK
    steps = 0
    refresh = True  # the accelerations at the current state are not known yet
    n4 = (nb - 1) // 4
    tiny = 1e-12 * dt
    # step control (step_control > 0): each step h = min(dt, step_control / omega), omega the
    # largest angular frequency (3/2 A sqrt(delta) / mu)^(1/2) over the contacts, at the larger of
    # the overlap delta and the peak overlap its closing rate would reach alone (0.4 A delta^(5/2)
    # = mu rate^2 / 2), so that the step shrinks before an impact, not after it. Per link:
    # omega^10 = w5 * max(delta^(5/2), c2 * rate^2) with w5 = (3 A / (2 mu))^5, c2 = 5 mu / (4 A).
    # A located event ends a step: the next one starts there (no step back to a grid).
    w5 = np.zeros(nb + 1)
    c2 = np.zeros(nb + 1)
    for j in range(1, nb + 1):
        if j < nb:
            mu = mass[j - 1] * mass[j] / (mass[j - 1] + mass[j])
            kj = lk[j]
        elif wall:
            mu = mass[nb - 1]
            kj = tk
        else:
            continue
        if kj > 0.0:
            w5[j] = (1.5 * kj / mu) ** 5
            c2[j] = 1.25 * mu / kj
    theta_max = 0.0
    h_prev = 0.0
    h_big = 0.0
    n_ev = 0
    t_ev0 = 0.0  # time of the first of the last n_ev events
    # a contact chatters when more events than this fall within one dt (a step of dt, or with
    # step control a window of dt, in which every contact may also open and close once)
    max_events = MAX_EVENTS_PER_STEP + (2 * nb if adaptive else 0)
    step = 0
    while (t < t_end - tiny) if adaptive else (step < n_steps):
        if adaptive:
            # the step follows the stiffest contact: omega * h = step_control, h <= dt
            for j in range(1, nb):
                d = u[j - 1] - u[j]
                max_overlap[j] = max(max_overlap[j], d)
                dp = max(d, 0.0)
                rp = max(v[j - 1] - v[j], 0.0)
                P[j] = w5[j] * max(dp * dp * math.sqrt(dp), c2[j] * rp * rp)
            q = _largest(P, 1, nb)
            if wall:
                dp = max(u[nb - 1], 0.0)
                rp = max(v[nb - 1], 0.0)
                q = max(q, w5[nb] * max(dp * dp * math.sqrt(dp), c2[nb] * rp * rp))
            omega = math.exp(0.1 * math.log(q)) if q > 0.0 else 0.0
            h_nom = dt if omega * dt <= step_control else step_control / omega
            if not h_nom > 0.0:  # a non-finite state
                status = L.STATUS_NON_FINITE
                break
            t_target = t + h_nom
            if t_end - t_target < 0.1 * h_nom:  # no sliver of a step before t_end
                t_target = t_end if t_end - t <= dt else t + 0.5 * (t_end - t)
            h_step = t_target - t
            theta_max = max(theta_max, omega * max(h_step, h_prev))
            h_prev = h_step
        else:
            t_target = t_end if step == n_steps - 1 else min((step + 1) * dt, t_end)
            n_ev = 0
        while t < t_target - tiny or refresh:
            h = t_target - t
            if h < tiny:  # only the evaluation at the end of the record is missing
                h = 0.0
            hh = 0.5 * h
            iev = -1
            ev_clip = False
            attempt = 0
            s = 0 if refresh else 1
            while s <= 4:
                if s == 0:
                    for i in range(nb):
                        us[i] = u[i]
                        vs[i] = v[i]
                elif s == 1:
                    for i in range(nb):
                        us[i] = u[i] + hh * v[i]
                        vs[i] = v[i] + hh * ak[0, i]
                elif s == 2:
                    for i in range(nb):
                        us[i] = u[i] + hh * v[i] + 0.25 * h * h * ak[0, i]
                        vs[i] = v[i] + hh * ak[1, i]
                elif s == 3:
                    for i in range(nb):
                        us[i] = u[i] + h * v[i] + hh * h * ak[1, i]
                        vs[i] = v[i] + h * ak[2, i]
                else:
                    for i in range(nb):
                        us[i] = un[i]
                        vs[i] = vn[i]
                # the forces at (us, vs): branch-free, the power kept per link so that the loop
                # vectorises (no reduction inside it). Two loops on purpose: one loop with the
                # dashpot's power law behind a branch ran the paper's case 1.9x slower (measured)
                if lin:
                    for j in range(1, nb):
                        d = us[j - 1] - us[j]
                        dp = max(d, 0.0)
                        fe = lk[j] * dp * math.sqrt(dp)
                        dd = vs[j - 1] - vs[j]
                        c = 1.0 if closed[j] else 0.0
                        g = fe + lgam[j] * dd
                        f = c * max(g, floor)
                        P[j] = (f - c * fe) * dd
                        F[j] = f
                        G[s, j] = g
                else:
                    for j in range(1, nb):
                        d = us[j - 1] - us[j]
                        dp = max(d, 0.0)
                        fe = lk[j] * dp * math.sqrt(dp)
                        dd = vs[j - 1] - vs[j]
                        c = 1.0 if closed[j] else 0.0
                        g = fe + lgam[j] * dp ** lalp[j] * dd
                        f = c * max(g, floor)
                        P[j] = (f - c * fe) * dd
                        F[j] = f
                        G[s, j] = g
                p0 = 0.0
                p1 = 0.0
                p2 = 0.0
                p3 = 0.0
                for q in range(n4):
                    j = 4 * q + 1
                    p0 += P[j]
                    p1 += P[j + 1]
                    p2 += P[j + 2]
                    p3 += P[j + 3]
                for j in range(4 * n4 + 1, nb):
                    p0 += P[j]
                pk[s, 0] = (p0 + p1) + (p2 + p3)
                F[nb] = 0.0
                pk[s, 1] = 0.0
                if wall and closed[nb]:
                    d = us[nb - 1]
                    dp = max(d, 0.0)
                    fe = tk * dp * math.sqrt(dp)
                    dd = vs[nb - 1]
                    g = tgam if talp == 0.0 else tgam * dp**talp
                    G[s, nb] = fe + g * dd
                    f = max(G[s, nb], floor)
                    pk[s, 1] = (f - fe) * dd
                    F[nb] = f
                for i in range(nb):
                    ak[s, i] = (F[i] - F[i + 1] + fext[i]) * inv_mass[i]
                if s == 0 or s == 4:
                    # force and force rate of the recorded links at a step end: the outputs are
                    # their cubic Hermite interpolants (linear dashpots; see below otherwise)
                    e = 0 if s == 0 else 1
                    for c in range(nrl + 1):
                        j = rec_links[c] if c < nrl else nb
                        if j < nb:
                            dj = us[j - 1] - us[j]
                            rj = vs[j - 1] - vs[j]
                            qj = ak[s, j - 1] - ak[s, j]
                            kj = lk[j]
                            gj = lgam[j]
                        else:
                            dj = us[nb - 1]
                            rj = vs[nb - 1]
                            qj = ak[s, nb - 1]
                            kj = tk
                            gj = tgam
                        frec[e, c] = F[j]
                        # the rate on this end's own branch (pushing or clipped); a step whose
                        # two ends are on different branches is interpolated otherwise (below)
                        pushing = closed[j] and (j < nb or wall) and G[s, j] > floor
                        frec[2 + e, c] = _force_rate(pushing, kj, gj, dj, rj, qj)
                if s == 0:
                    refresh = False
                    if h == 0.0:
                        break
                elif s == 4 and attempt == 0:
                    # a contact that opens or closes within h, or (clip) whose force reaches zero:
                    # locate the first such instant on the step's Hermite interpolants and redo
                    # the step up to it
                    attempt = 1
                    th_ev = 2.0
                    # branch-free screen first (it vectorises): any sign change at all?
                    nchg = 0
                    for j in range(1, nb):
                        d1 = un[j - 1] - un[j]
                        x = -d1 if closed[j] else d1
                        nchg += 1 if x > GAP_EPS else 0
                        if clip_events and closed[j] and lgam[j] > 0.0:
                            nchg += 1 if (G[0, j] > 0.0) != (G[4, j] > 0.0) else 0
                    if wall:
                        x = -un[nb - 1] if closed[nb] else un[nb - 1]
                        nchg += 1 if x > GAP_EPS else 0
                        if clip_events and closed[nb] and tgam > 0.0:
                            nchg += 1 if (G[0, nb] > 0.0) != (G[4, nb] > 0.0) else 0
                    for j in range(1, (nb + 1 if wall else nb) if nchg > 0 else 1):
                        if j < nb:
                            d0 = u[j - 1] - u[j]
                            d1 = un[j - 1] - un[j]
                            r0 = v[j - 1] - v[j]
                            r1 = vn[j - 1] - vn[j]
                            q0 = ak[0, j - 1] - ak[0, j]
                            q1 = ak[4, j - 1] - ak[4, j]
                            kj = lk[j]
                            gj = lgam[j]
                            aj = lalp[j]
                        else:
                            d0 = u[nb - 1]
                            d1 = un[nb - 1]
                            r0 = v[nb - 1]
                            r1 = vn[nb - 1]
                            q0 = ak[0, nb - 1]
                            q1 = ak[4, nb - 1]
                            kj = tk
                            gj = tgam
                            aj = talp
                        if (d1 < -GAP_EPS) if closed[j] else (d1 > GAP_EPS):
                            th = _first_crossing(h, d0, r0, d1, r1, not closed[j])
                            if th < th_ev:
                                th_ev = th
                                iev = j
                                ev_clip = False
                        # (without damping A d^1.5 >= 0 never crosses: no kink)
                        if (clip_events and gj > 0.0 and closed[j]
                                and (G[0, j] > 0.0) != (G[4, j] > 0.0)):
                            th = _first_crossing(h, G[0, j], _g_rate(kj, gj, aj, d0, r0, q0),
                                                 G[4, j], _g_rate(kj, gj, aj, d1, r1, q1),
                                                 G[0, j] <= 0.0)
                            # a kink the last split left just behind is not split again
                            if CLIP_MIN_THETA < th < th_ev:
                                th_ev = th
                                iev = j
                                ev_clip = True
                    if iev >= 0:
                        h = th_ev * h
                        hh = 0.5 * h
                        s = 1
                        continue
                elif s == 3:
                    h6 = h / 6.0
                    for i in range(nb):
                        un[i] = u[i] + h * v[i] + h6 * h * (ak[0, i] + ak[1, i] + ak[2, i])
                        vn[i] = v[i] + h6 * (ak[0, i] + 2.0 * (ak[1, i] + ak[2, i]) + ak[3, i])
                s += 1
            if h == 0.0:
                break
            tn = t + h
            if 0.0 < t_target - tn < tiny:  # (rounding) the record's last sample is reached
                tn = t_target
            h6 = h / 6.0
            diss_c0 = diss_c
            diss_w0 = diss_w
            diss_c += h6 * (pk[0, 0] + 2.0 * (pk[1, 0] + pk[2, 0]) + pk[3, 0])
            diss_w += h6 * (pk[0, 1] + 2.0 * (pk[1, 1] + pk[2, 1]) + pk[3, 1])
            # output samples in [t, tn]: the Hermite interpolants of the step (basis once per
            # sample; positions from (u, v), velocities from (v, a) at both ends). A recorded
            # force is the interpolant of its values and rates where both ends are on one branch
            # (pushing or clipped), else (a kink left inside the step, or a power-law dashpot)
            # the force of the interpolated overlap and overlap rate, clipped like the kernel's.
            # The overlap must not pass near zero either: right after a closing (or before an
            # opening) the force goes like (t - t0)^1.5, which a cubic in t does not follow.
            if iout < nout and t_out[iout] <= tn:
                # the Hermite node values (value and rate at both ends) of the outputs: link and
                # wall forces (rows 0..nrl-1 and nrl) and displacements; an output that is not a
                # cubic over this step is flagged and evaluated through its overlap per sample
                nonlin = False
                for c in range(nrl + 1):
                    j = rec_links[c] if c < nrl else nb
                    d0 = u[j - 1] - u[j] if j < nb else u[nb - 1]
                    d1 = un[j - 1] - un[j] if j < nb else un[nb - 1]
                    if j == nb and not (wall and closed[nb]):
                        cubic[c] = True
                        Yf[c, 0] = Yf[c, 1] = Yf[c, 2] = Yf[c, 3] = 0.0
                        continue
                    cubic[c] = ((by_rate[c] if c < nrl else talp == 0.0)
                                and (G[0, j] > floor) == (G[4, j] > floor)
                                and 4.0 * min(d0, d1) > max(d0, d1))
                    nonlin = nonlin or not cubic[c]
                    Yf[c, 0] = frec[0, c]
                    Yf[c, 1] = frec[2, c]
                    Yf[c, 2] = frec[1, c]
                    Yf[c, 3] = frec[3, c]
                for c in range(nrb + 1):
                    i = rec_bodies[c] if c < nrb else nb - 1
                    Yu[c, 0] = u[i]
                    Yu[c, 1] = v[i]
                    Yu[c, 2] = un[i]
                    Yu[c, 3] = vn[i]
                inv_h = 1.0 / h
            while iout < nout and t_out[iout] <= tn:
                th = (t_out[iout] - t) * inv_h
                t2 = th * th
                t3 = t2 * th
                c00 = 2.0 * t3 - 3.0 * t2 + 1.0
                c10 = (t3 - 2.0 * t2 + th) * h
                c01 = 3.0 * t2 - 2.0 * t3
                c11 = (t3 - t2) * h
                for c in range(nrl):
                    if c != c_wall:
                        f_out[iout, c] = (c00 * Yf[c, 0] + c10 * Yf[c, 1] + c01 * Yf[c, 2]
                                          + c11 * Yf[c, 3])
                top_out[iout, 1] = (c00 * Yf[nrl, 0] + c10 * Yf[nrl, 1] + c01 * Yf[nrl, 2]
                                    + c11 * Yf[nrl, 3])
                for c in range(nrb):
                    u_out[iout, c] = c00 * Yu[c, 0] + c10 * Yu[c, 1] + c01 * Yu[c, 2] + c11 * Yu[c, 3]
                if c_last >= 0:
                    u_last = u_out[iout, c_last]
                else:
                    u_last = (c00 * Yu[nrb, 0] + c10 * Yu[nrb, 1] + c01 * Yu[nrb, 2]
                              + c11 * Yu[nrb, 3])
                top_out[iout, 0] = 0.0  # the top of a wall does not move
                if nonlin:
                    for c in range(nrl + 1):
                        if cubic[c]:
                            continue
                        j = rec_links[c] if c < nrl else nb
                        if j < nb:
                            d = (c00 * (u[j - 1] - u[j]) + c10 * (v[j - 1] - v[j])
                                 + c01 * (un[j - 1] - un[j]) + c11 * (vn[j - 1] - vn[j]))
                            dd = (c00 * (v[j - 1] - v[j]) + c10 * (ak[0, j - 1] - ak[0, j])
                                  + c01 * (vn[j - 1] - vn[j]) + c11 * (ak[4, j - 1] - ak[4, j]))
                            fl = _link_force(closed[j], lk[j], lgam[j], lalp[j], floor, d, dd)
                        else:
                            lb = nb - 1
                            dd = (c00 * v[lb] + c10 * ak[0, lb] + c01 * vn[lb] + c11 * ak[4, lb])
                            fl = _link_force(True, tk, tgam, talp, floor, u_last, dd)
                        if c < nrl:
                            f_out[iout, c] = fl
                        else:
                            top_out[iout, 1] = fl
                if c_wall >= 0:
                    f_out[iout, c_wall] = top_out[iout, 1]
                if full_record:
                    for c in range(nrb):
                        i = rec_bodies[c]
                        v_out[iout, c] = c00 * v[i] + c10 * ak[0, i] + c01 * vn[i] + c11 * ak[4, i]
                    _sample_energy(th, h, u, v, ak, un, vn, nb, lk, term, tk, mass, fext,
                                   e_smp[iout])
                    e_smp[iout, 4] = c00 * diss_c0 + c10 * pk[0, 0] + c01 * diss_c + c11 * pk[4, 0]
                    e_smp[iout, 5] = c00 * diss_w0 + c10 * pk[0, 1] + c01 * diss_w + c11 * pk[4, 1]
                iout += 1
            for i in range(nb):
                u[i] = un[i]
                v[i] = vn[i]
                ak[0, i] = ak[4, i]
            pk[0, 0] = pk[4, 0]
            pk[0, 1] = pk[4, 1]
            for j in range(nb + 1):
                G[0, j] = G[4, j]
            for c in range(nrl + 1):
                frec[0, c] = frec[1, c]
                frec[2, c] = frec[3, c]
            t = tn
            if not adaptive:  # (the step control's loop does it at the next step's start)
                for j in range(1, nb):
                    d = u[j - 1] - u[j]
                    if d > max_overlap[j]:
                        max_overlap[j] = d
            if wall and u[nb - 1] > max_overlap[nb]:
                max_overlap[nb] = u[nb - 1]
            if not math.isfinite(u[0] + v[0] + u[nb - 1] + ak[0, nb - 1]):
                status = L.STATUS_NON_FINITE
                break
            h_big = max(h_big, h)
            if iev >= 0:
                if not ev_clip:  # a kink of the clipped force needs no new state
                    closed[iev] = not closed[iev]
                    refresh = True
                events += 1
                if adaptive and t - t_ev0 > dt:  # chatter: many events within one dt, as fixed
                    n_ev = 0
                if n_ev == 0:
                    t_ev0 = t
                n_ev += 1
                if n_ev > max_events:
                    stats[L.EVENT_OVERFLOW] = 1.0
                    status = L.STATUS_CHATTER
                    break
                if adaptive:  # the next step starts at the event
                    break
        if status != 0:
            break
        steps += 1
        step += 1
        if (step - 1) % energy_every == 0 or (t >= t_end - tiny if adaptive else step == n_steps):
            if n_e == e_out.shape[0]:
                grown = np.zeros((2 * n_e, 6))
                grown[:n_e] = e_out
                e_out = grown
            _energy_row(u, v, nb, lk, term, tk, mass, fext, e_out[n_e])
            e_out[n_e, 4] = diss_c
            e_out[n_e, 5] = diss_w
            n_e += 1
    for j in range(1, nb):  # the last state (the step control's loop saw the others)
        max_overlap[j] = max(max_overlap[j], u[j - 1] - u[j])
    stats[L.STEPS] = steps
    stats[L.EVENTS] = events
    stats[L.MAX_OMEGA_H] = theta_max
    stats[L.MAX_STEP] = h_big
    stats[L.STATUS] = status
    stats[L.T_STOP] = t
    return u_out, v_out, f_out, top_out, e_smp, e_out[:n_e], stats, max_overlap


@njit(cache=True, fastmath=FASTMATH)
def _largest(x, i0, i1):
    """max(x[i0:i1], 0) in four independent lanes (once per step: no latency chain)."""
    m0 = 0.0
    m1 = 0.0
    m2 = 0.0
    m3 = 0.0
    n4 = (i1 - i0) // 4
    for k in range(n4):
        j = i0 + 4 * k
        m0 = max(m0, x[j])
        m1 = max(m1, x[j + 1])
        m2 = max(m2, x[j + 2])
        m3 = max(m3, x[j + 3])
    for j in range(i0 + 4 * n4, i1):
        m0 = max(m0, x[j])
    return max(max(m0, m1), max(m2, m3))


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _g_rate(k, g, alp, d, dd, ddd):
    """d/dt of the unclipped force k d^1.5 + g d^alp d' (d clamped at a tiny positive overlap)."""
    dp = max(d, 1e-300)
    sq = math.sqrt(dp)
    if alp == 0.0:
        return 1.5 * k * sq * dd + g * ddd
    return 1.5 * k * sq * dd + g * (alp * dp ** (alp - 1.0) * dd * dd + dp**alp * ddd)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _force_rate(pushing, k, g, d, dd, ddd):
    """d/dt of a linear-dashpot Hertz force k d^1.5 + g dd (0 where open or clipped)."""
    if not pushing:
        return 0.0
    dp = d if d > 0.0 else 0.0
    return 1.5 * k * math.sqrt(dp) * dd + g * ddd


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _link_force(closed, k, g, alp, floor, d, dd):
    if not closed:
        return 0.0
    dp = d if d > 0.0 else 0.0
    gg = g if alp == 0.0 else g * dp**alp
    return max(k * dp * math.sqrt(dp) + gg * dd, floor)


@njit(cache=True, fastmath=FASTMATH)
def _sample_energy(th, h, u, v, ak, un, vn, nb, lk, term, tk, mass, fext, e):
    """Kinetic, contact and gravity energy of the Hermite-interpolated state, into e[0..3]."""
    kin = 0.0
    grav = 0.0
    pot = 0.0
    ui_prev = 0.0
    for i in range(nb):
        ui = _hermite(th, h, u[i], v[i], un[i], vn[i])
        vi = _hermite(th, h, v[i], ak[0, i], vn[i], ak[4, i])
        kin += 0.5 * mass[i] * vi * vi
        grav -= fext[i] * ui
        if i > 0:
            d = ui_prev - ui
            if d > 0.0:
                pot += 0.4 * lk[i] * d * d * math.sqrt(d)
        ui_prev = ui
    if term == TERM_WALL and ui_prev > 0.0:
        pot += 0.4 * tk * ui_prev * ui_prev * math.sqrt(ui_prev)
    e[0] = kin
    e[1] = pot
    e[2] = grav
    e[3] = 0.0


@njit(cache=True, fastmath=FASTMATH)
def _energy_row(u, v, nb, lk, term, tk, mass, fext, e):
    kin = 0.0
    grav = 0.0
    for i in range(nb):
        kin += 0.5 * mass[i] * v[i] * v[i]
        grav -= fext[i] * u[i]
    pot = 0.0
    for j in range(1, nb):
        d = u[j - 1] - u[j]
        if d > 0.0:
            pot += 0.4 * lk[j] * d * d * math.sqrt(d)
    if term == TERM_WALL and u[nb - 1] > 0.0:
        d = u[nb - 1]
        pot += 0.4 * tk * d * d * math.sqrt(d)
    e[0] = kin
    e[1] = pot
    e[2] = grav
    e[3] = 0.0


def supports(asm) -> bool:
    """Whether this kernel can integrate an assembly: Hertz links only, a wall or no medium."""
    # no lumped medium nodes: links 1..N are the chain's Hertz contacts
    return asm.term in (TERM_NONE, TERM_WALL) and asm.n_bodies == asm.n_beads + 1


def kernel_args(asm, dt: float, t_end: float, t_out, rec_bodies, rec_links,
                full_record: bool, energy_every: int = 10, step_control: float = 0.0) -> tuple:
    """The arguments of :func:`integrate_rk4` for an assembly."""
    return (asm.mass, asm.fext, asm.u0, asm.v0, asm.lk, asm.lgam, asm.lalp, bool(asm.clip),
            int(asm.term), float(asm.tk), float(asm.tgam), float(asm.talp), float(dt),
            float(t_end), t_out, rec_bodies, rec_links, bool(full_record), int(energy_every),
            float(step_control))


__all__ = ["integrate_rk4", "kernel_args", "supports"]
