"""Fourth-order kernels: classical Runge-Kutta with located contact events, for every medium.

Scope: :func:`integrate_rk4`, bodies 0..nb-1 (striker and beads) joined by Hertz links (with any
dashpot law of :mod:`granwave.model.contact`), the last one touching a semi-infinite wall (terminal
Hertz link; the kernel also runs a chain on nothing, which :func:`granwave.solver.assembly.assemble`
never builds). :func:`integrate_rk4_media`, the same scheme for every assembly: lumped media are
more bodies (their Hertz contact with the last bead located like the chain's, springs to the
ground or a dashpot for an absorbing base), rods and layered stacks the d'Alembert delay model of
:mod:`granwave.solver.kernels` (Eqs. 3-5, any number of bonded layers) with a history of matching
order (below). Elastic-plastic contacts (:class:`granwave.model.contact.ElasticPlastic`) run in the
media kernel, walls included (:func:`wall_kernel` sends them there; :func:`integrate_rk4_media`
has the history delta* and the located peaks and returns to delta_p).

Scheme: classical RK4 on (u, v) with the set of closed contacts frozen over a step. After a trial
step (its end evaluation included), the first instant within it where a contact opens or closes,
or (clip) where a damped contact's unclipped force A d^1.5 + g d' changes sign (the clipped force
reaches zero: a kink), is located on the step's cubic Hermite interpolant (of the overlap, or of
that force with its rate) and the step is redone up to it, so the dashpot's force jump, the kink of
the clip and the onset of delta^(3/2) never sit inside a step. Dissipated energy is integrated with
the same RK weights. Outputs at the sample times come from cubic Hermite interpolants over the step
(positions from positions and velocities, velocities from velocities and accelerations; forces
from forces and their rates, or from the interpolated overlap where a step changes branch or
passes near zero overlap; the media kernel takes every force from the interpolated state): no loss
of order between steps.

Delay media. Each layer i carries a down-going wave a_i (at its top) and an up-going one b_i (at
its bottom), as velocities; the top moves with 2 b1 + P / Z_1 where b1 = b_0(t - tau_0), and
every interface and the base make their waves from those that arrive after the transit times
tau_i. The history holds, at every step end, a_i, b_i and their rates (the top's from the top
force's rate, the others through the interface relations), and the waves between records are
their cubic Hermite interpolants: fourth order like the steps. A step is at most the shortest
transit time, so that a stage reads only the known past. The top's displacement is integrated
with its history part exact (a running integral of b_0 in the records) and RK4 for P / Z_1.
Breakpoints (discontinuity tracking, as in DDE solvers): a wave that jumps at t (the dashpot at
the medium contact, or a reflection of an earlier jump; value or rate above a tolerance) reaches
the far end of its layer at t + tau_i, where the history gets a left and a right record. A jump
that reaches the top ends the step there when the contact is closed (the chain feels it); with the
top free, and for every jump that reaches an interface or the base, the step goes on and the two
records are written inside it (the top force there from the step's interpolant). A lookup at a
step end snaps to records within 1e-12 t_end (t_j + tau - tau misses t_j by a rounding error).

Step: fixed (dt given), or, with step control (the automatic choice), each step sized so that
omega * h is constant, omega the angular frequency of the stiffest contact at that moment (or of
the impact a closing contact is heading for): long steps while the chain is quiet, short ones
while the wave is strongest, for the same accuracy in about 15 % fewer steps.

Why: the same accuracy as Verlet with about a ninth of the steps (four force evaluations each),
which is what sweeps need (``benchmarks/bench_sweep.py``; accuracy in ``benchmarks/bench_core.py``,
order and reference comparisons in ``tests/test_rk4.py`` and ``tests/test_rk4_media.py``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from granwave.core import layout as L
from granwave.core.jit import tie_caches
from granwave.core.layout import (
    GAP_EPS,
    HERTZ,
    MAX_EVENTS_PER_STEP,
    N_ENERGY,
    TERM_DALEMBERT,
    TERM_DASHPOT,
    TERM_NONE,
    TERM_SPRING,
    TERM_WALL,
)
from granwave.solver import kernels as _kernels
from granwave.solver import records
from granwave.solver.kernels import (  # the elastic-plastic (Thornton) links, as Verlet's
    FASTMATH,
    _ep_curve,
    _ep_energy,  # noqa: F401 - (tests/test_contact_laws.py reads it here too)
    _ep_energy_fix,
    _ep_force,
    _ep_stiffness,
    _ep_table,
    _sum_links,
)
from granwave.solver.records import Outputs

#: A clip kink within this fraction of a step from its start is left inside the step: the split
#: before it, aimed on the interpolant of A d^1.5 + g d', lands 1e-4..5e-3 of a step short, and
#: a second split would cost a whole step for an error ~1e-4 of an unlocated kink's. It is also
#: what stops splits from cascading at a kink (with 0 a run was seen to end in NaN).
CLIP_MIN_THETA = 1e-2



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


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _buffers(nb, nout, nrb, nrl, outputs, n_steps, energy_every):
    """The outputs of both kernels (:class:`granwave.solver.records.Outputs`' fields, the samples
    NaN until reached): u, v (no rows for outputs 0), f, top, the energies at the samples (rows
    for outputs 2), the step-end energy rows (room for one every energy_every steps), stats and
    max_overlap."""
    u_out = np.full((nout, nrb), np.nan)
    v_out = np.full((nout if outputs > 0 else 0, nrb), np.nan)
    f_out = np.full((nout, nrl), np.nan)
    top_out = np.full((nout, 2), np.nan)
    e_smp = np.full((nout if outputs > 1 else 0, N_ENERGY), np.nan)
    ne_cap = n_steps // max(energy_every, 1) + 4
    e_out = np.zeros((ne_cap, N_ENERGY))
    return u_out, v_out, f_out, top_out, e_smp, e_out, np.zeros(L.N_STATS), np.zeros(nb + 1)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _ep_ends(j, nb, dal, u, v, un, vn, ak, ut, utn, vt, db1s, dptop, z1):
    """Overlap, its rate and acceleration of link j (nb: the terminal one) at both ends of a
    step: (d0, r0, q0, d1, r1, q1)."""
    if j < nb:
        return (u[j - 1] - u[j], v[j - 1] - v[j], ak[0, j - 1] - ak[0, j], un[j - 1] - un[j],
                vn[j - 1] - vn[j], ak[4, j - 1] - ak[4, j])
    last = nb - 1
    if dal:
        return (u[last] - ut, v[last] - vt[0], ak[0, last] - 2.0 * db1s[0] - dptop[0] / z1,
                un[last] - utn, vn[last] - vt[4], ak[4, last] - 2.0 * db1s[4] - dptop[4] / z1)
    return u[last], v[last], ak[0, last], un[last], vn[last], ak[4, last]


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def integrate_rk4(model, ground, u0, v0, controls):
    """Integrate from 0 to t_end; sample at the times t_out.

    The records are those of :mod:`granwave.solver.records` (of ``model`` the arrays mass, fext,
    lk, lgam, lalp and clip; of ``ground`` the terminal contact term, tk, tgam, talp; of
    ``controls`` dt, t_end, t_out, rec_bodies, rec_links, outputs, energy_every, step_control).
    Returns :class:`granwave.solver.records.Outputs` (u, v, f, top, e, e_steps, stats,
    max_overlap): displacements and
    velocities of the bodies rec_bodies, forces of the links rec_links, top_out[k] = (the wall's
    displacement, 0, and the wall force), the energies (kinetic, contact, gravity, 0, dissipated in the chain,
    at the wall) at the samples, and at the step ends every ``energy_every`` steps and at the last
    (e_steps); stats and max_overlap as :func:`granwave.solver.kernels.integrate`, and stats[8]
    the largest omega * h of the step control, stats[9] the largest step taken. ``outputs``
    (:data:`OUTPUTS`): 0 (what sweeps need) leaves v_out and e_out without rows, 1 records the
    velocities, 2 the velocities and the energies at the samples. ``step_control`` 0: steps of
    dt; > 0: steps that follow the contacts (see below), at most dt.
    """
    mass, fext, lk, lgam, lalp, clip = (model.mass, model.fext, model.lk, model.lgam,
                                         model.lalp, model.clip)
    term, tk, tgam, talp = ground.term, ground.tk, ground.tgam, ground.talp
    dt, t_end, t_out, rec_bodies, rec_links = (controls.dt, controls.t_end, controls.t_out,
                                               controls.rec_bodies, controls.rec_links)
    outputs, energy_every, step_control = (controls.outputs, controls.energy_every,
                                           controls.step_control)
    nb = mass.shape[0]
    nout = t_out.shape[0]
    nrb = rec_bodies.shape[0]
    nrl = rec_links.shape[0]
    adaptive = step_control > 0.0
    n_steps = int(math.ceil(t_end / dt - 1e-9))
    u_out, v_out, f_out, top_out, e_smp, e_out, stats, max_overlap = _buffers(
        nb, nout, nrb, nrl, outputs, n_steps, energy_every)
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
    # Hermite nodes of the outputs, one row per node (value and rate at both ends), so that the
    # per-sample loops over the recorded links and bodies run over contiguous columns
    Yf = np.zeros((4, nrl + 1))
    Yu = np.zeros((4, nrb + 1))
    Yv = np.zeros((4, nrb))
    # the energies (kinetic, contact, gravity) and their rates at the step's two ends: the
    # samples' energies are their Hermite interpolants (one pass over the chain per step with
    # samples, not one per sample); e_ok: row 0 holds the current step's start
    Ye = np.zeros((4, 3))
    e_ok = False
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
    # energies at t = 0 first: the balance must include the impact's first step (the rows
    # leave their rates, here in e_rate, unused)
    e_rate = np.zeros(3)
    _energy_rate(u, v, ak[0], nb, lk, term, tk, mass, fext, e_out[0], e_rate)
    n_e = 1
    iout = 0
    t = 0.0
    events = 0
    status = L.STATUS_OK
    steps = 0
    refresh = True  # the accelerations at the current state are not known yet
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
                pk[s, 0] = _sum_links(P, nb - 1)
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
            e_end = False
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
                        Yf[0, c] = Yf[1, c] = Yf[2, c] = Yf[3, c] = 0.0
                        continue
                    cubic[c] = ((by_rate[c] if c < nrl else talp == 0.0)
                                and (G[0, j] > floor) == (G[4, j] > floor)
                                and 4.0 * min(d0, d1) > max(d0, d1))
                    nonlin = nonlin or not cubic[c]
                    Yf[0, c] = frec[0, c]
                    Yf[1, c] = frec[2, c]
                    Yf[2, c] = frec[1, c]
                    Yf[3, c] = frec[3, c]
                for c in range(nrb + 1):
                    i = rec_bodies[c] if c < nrb else nb - 1
                    Yu[0, c] = u[i]
                    Yu[1, c] = v[i]
                    Yu[2, c] = un[i]
                    Yu[3, c] = vn[i]
                if outputs > 0:
                    for c in range(nrb):
                        i = rec_bodies[c]
                        Yv[0, c] = v[i]
                        Yv[1, c] = ak[0, i]
                        Yv[2, c] = vn[i]
                        Yv[3, c] = ak[4, i]
                if outputs > 1:
                    if not e_ok:
                        _energy_rate(u, v, ak[0], nb, lk, term, tk, mass, fext, Ye[0], Ye[1])
                    _energy_rate(un, vn, ak[4], nb, lk, term, tk, mass, fext, Ye[2], Ye[3])
                    e_end = True
                inv_h = 1.0 / h
            while iout < nout and t_out[iout] <= tn:
                th = (t_out[iout] - t) * inv_h
                t2 = th * th
                t3 = t2 * th
                c00 = 2.0 * t3 - 3.0 * t2 + 1.0
                c10 = (t3 - 2.0 * t2 + th) * h
                c01 = 3.0 * t2 - 2.0 * t3
                c11 = (t3 - t2) * h
                for c in range(nrl):  # (the wall's column is overwritten below)
                    f_out[iout, c] = c00 * Yf[0, c] + c10 * Yf[1, c] + c01 * Yf[2, c] + c11 * Yf[3, c]
                top_out[iout, 1] = (c00 * Yf[0, nrl] + c10 * Yf[1, nrl] + c01 * Yf[2, nrl]
                                    + c11 * Yf[3, nrl])
                for c in range(nrb):
                    u_out[iout, c] = c00 * Yu[0, c] + c10 * Yu[1, c] + c01 * Yu[2, c] + c11 * Yu[3, c]
                if c_last >= 0:
                    u_last = u_out[iout, c_last]
                else:
                    u_last = (c00 * Yu[0, nrb] + c10 * Yu[1, nrb] + c01 * Yu[2, nrb]
                              + c11 * Yu[3, nrb])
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
                if outputs > 0:
                    for c in range(nrb):
                        v_out[iout, c] = (c00 * Yv[0, c] + c10 * Yv[1, c] + c01 * Yv[2, c]
                                          + c11 * Yv[3, c])
                if outputs > 1:
                    for k in range(3):
                        e_smp[iout, k] = (c00 * Ye[0, k] + c10 * Ye[1, k] + c01 * Ye[2, k]
                                          + c11 * Ye[3, k])
                    e_smp[iout, 3] = 0.0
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
            e_ok = e_end  # (an event's refresh below changes the accelerations: not then)
            if e_end:
                for k in range(3):
                    Ye[0, k] = Ye[2, k]
                    Ye[1, k] = Ye[3, k]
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
                    e_ok = False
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
            _energy_rate(u, v, ak[0], nb, lk, term, tk, mass, fext, e_out[n_e], e_rate)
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
    return Outputs(u_out, v_out, f_out, top_out, e_smp, e_out[:n_e], stats, max_overlap)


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
def _energy_rate(u, v, a, nb, lk, term, tk, mass, fext, e, r):
    """Kinetic, contact and gravity energy of the state (u, v) into e[0..2], their time
    derivatives (m v a, the elastic force times the overlap rate, -fext v) into r[0..2]."""
    kin = 0.0
    grav = 0.0
    rkin = 0.0
    rgrav = 0.0
    for i in range(nb):
        kin += 0.5 * mass[i] * v[i] * v[i]
        grav -= fext[i] * u[i]
        rkin += mass[i] * v[i] * a[i]
        rgrav -= fext[i] * v[i]
    pot = 0.0
    rpot = 0.0
    for j in range(1, nb):
        d = u[j - 1] - u[j]
        dp = max(d, 0.0)
        fe = lk[j] * dp * math.sqrt(dp)
        pot += 0.4 * fe * dp
        rpot += fe * (v[j - 1] - v[j])
    if term == TERM_WALL and u[nb - 1] > 0.0:
        d = u[nb - 1]
        fe = tk * d * math.sqrt(d)
        pot += 0.4 * fe * d
        rpot += fe * v[nb - 1]
    e[0] = kin
    e[1] = pot
    e[2] = grav
    r[0] = rkin
    r[1] = rpot
    r[2] = rgrav


# ---------------------------------------------------------------------------------------------
# every medium: rods and layered stacks (d'Alembert delays), lumped media, walls


#: the wave history of a delay medium starts with room for this many records (it grows)
HIST_START = 1024
#: capacity of the breakpoint heap (a full heap drops further breakpoints and flags the run)
BP_CAP = 65536
# (the tracking tolerances JUMP_TOL and TOP_TOL: granwave.solver.records)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _locate(ht, n, q, right, p, eps):
    """The record interval [p, p + 1] of the history times ht[:n] that holds q, searched from p.

    right=False: the largest p with ht[p] < q - eps (the left limit at a record time), right=True:
    the largest p with ht[p] <= q + eps (the right limit). -1: before the first record; n - 1: at
    or past the last one. eps > 0 where q is a step end: a breakpoint there is t_j + tau_i in
    floating point, and t_b - tau_i may miss the records of t_j by a rounding error.
    """
    if p > n - 1:
        p = n - 1
    if p < -1:
        p = -1
    if right:
        while p + 1 < n and ht[p + 1] <= q + eps:
            p += 1
        while p >= 0 and ht[p] > q + eps:
            p -= 1
    else:
        while p + 1 < n and ht[p + 1] < q - eps:
            p += 1
        while p >= 0 and ht[p] >= q - eps:
            p -= 1
    return p


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _wave(ht, hw, n, p, q, col, static):
    """(value, rate) at q of the wave in column col of hw (its rate in col + 1): the cubic
    Hermite interpolant over the record interval p (:func:`_locate`); before the first record the
    static value, past the last one its tangent."""
    if p < 0:
        return static, 0.0
    if p >= n - 1:
        d = hw[p, col + 1]
        return hw[p, col] + d * (q - ht[p]), d
    t0 = ht[p]
    h = ht[p + 1] - t0
    th = (q - t0) / h
    y0 = hw[p, col]
    d0 = hw[p, col + 1]
    y1 = hw[p + 1, col]
    d1 = hw[p + 1, col + 1]
    t2 = th * th
    val = _hermite(th, h, y0, d0, y1, d1)
    der = (6.0 * t2 - 6.0 * th) * (y0 - y1) / h + (3.0 * t2 - 4.0 * th + 1.0) * d0 \
        + (3.0 * t2 - 2.0 * th) * d1
    return val, der


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _b0_integral(ht, hw, n, p, q, static):
    """The integral from 0 to q of the up-going wave at the bottom of the first layer (column 2,
    its running integral at the records in the last column; p: q's interval of :func:`_locate`,
    either limit: the integral is continuous), exact for the interpolant of :func:`_wave`."""
    ci = hw.shape[1] - 1
    if p < 0:
        return static * q
    x = q - ht[p]
    if p >= n - 1:
        return hw[p, ci] + x * (hw[p, 2] + 0.5 * x * hw[p, 3])
    hi = ht[p + 1] - ht[p]
    th = x / hi
    t2 = th * th
    t3 = t2 * th
    t4 = t3 * th
    return hw[p, ci] + hi * (hw[p, 2] * (0.5 * t4 - t3 + th)
                             + hi * hw[p, 3] * (0.25 * t4 - 2.0 * t3 / 3.0 + 0.5 * t2)
                             + hw[p + 1, 2] * (t3 - 0.5 * t4)
                             + hi * hw[p + 1, 3] * (0.25 * t4 - t3 / 3.0))


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _bp_push(bp, n, x):
    """Add x to the binary min-heap bp[:n]; returns the new size (n where it is full)."""
    if n >= bp.shape[0]:
        return n
    k = n
    bp[k] = x
    while k > 0:
        parent = (k - 1) // 2
        if bp[parent] <= bp[k]:
            break
        tmp = bp[parent]
        bp[parent] = bp[k]
        bp[k] = tmp
        k = parent
    return n + 1


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _bp_pop(bp, n):
    """Remove the smallest element of the heap bp[:n]; returns the new size."""
    n -= 1
    bp[0] = bp[n]
    k = 0
    while True:
        c = 2 * k + 1
        if c >= n:
            break
        if c + 1 < n and bp[c + 1] < bp[c]:
            c += 1
        if bp[k] <= bp[c]:
            break
        tmp = bp[c]
        bp[c] = bp[k]
        bp[k] = tmp
        k = c
    return n


@njit(cache=True, fastmath=FASTMATH)
def _energy_state(u, v, ut, nb, n_body_chain, lkind, lk, term, tk, mass, fext, e):
    """Kinetic (chain), contact, gravity and medium (lumped kinetic and spring) energies of the
    state (u, v, top displacement ut) into e[0..3]; the caller adds the work done on a delay
    medium or an absorbing base to e[3]."""
    kin = 0.0
    kin_med = 0.0
    grav = 0.0
    for i in range(nb):
        ke = 0.5 * mass[i] * v[i] * v[i]
        if i < n_body_chain:
            kin += ke
        else:
            kin_med += ke
        grav -= fext[i] * u[i]
    pot = 0.0
    pot_med = 0.0
    for j in range(1, nb):
        d = u[j - 1] - u[j]
        if lkind[j] == HERTZ:
            if d > 0.0:
                pot += 0.4 * lk[j] * d * d * math.sqrt(d)
        else:
            pot_med += 0.5 * lk[j] * d * d
    ul = u[nb - 1]
    if term == TERM_WALL or term == TERM_DALEMBERT:
        d = ul - (ut if term == TERM_DALEMBERT else 0.0)
        if d > 0.0:
            pot += 0.4 * tk * d * d * math.sqrt(d)
    elif term == TERM_SPRING:
        pot_med += 0.5 * tk * ul * ul
    e[0] = kin
    e[1] = pot
    e[2] = grav
    e[3] = kin_med + pot_med


# Two kernels, not one source: on a wall they are not the same numerics (the wall kernel's
# outputs come from forces and their rates, the media kernel's from the interpolated state: forces
# 7e-7..1.1e-6 of the peak apart, tests/test_rk4_media.py), and the media kernel run on the
# paper's wall takes 1.10-1.15x the wall kernel's time with the default record (1.01x with
# record="all"; median of 7, 2026-12-25, 2-core machine, load ~3.5), the case sweeps run most.
# Their common pieces are shared helpers (_buffers, kernels._sum_links, the kernels._ep_*
# helpers, _hermite, _first_crossing, _link_force, _largest); what they still share as text is in
# runs of at most 12 lines (``duplicates``).
@njit(cache=True, nogil=True, fastmath=FASTMATH)
def integrate_rk4_media(model, ground, u0, v0, controls):
    """:func:`integrate_rk4` for every medium (the records of :mod:`granwave.solver.records`, all
    their fields; returns what :func:`integrate_rk4` does).

    Elastic-plastic (Thornton) links (``lep``, as :func:`granwave.solver.kernels.integrate`'s):
    their history, the largest overlap delta*, is frozen over a step (a stage's force is that of
    max(delta*, its overlap)) and updated from the accepted step, at its end and at a maximum of
    the overlap's Hermite interpolant inside it; a step with such a maximum past yield is split
    there like an event (the force's second time derivative jumps there), so no step straddles
    the change from loading to unloading. Past yield such a contact opens and closes at its
    permanent overlap delta_p, located like an elastic contact's opening at 0.

    Bodies 0..nb-1 (striker, beads, lumped medium nodes), interior links Hertz (events located) or
    linear springs, the terminal link a wall, a d'Alembert medium, a spring or a dashpot to the
    ground (see the module docstring for the delay medium's history and breakpoints).
    """
    mass, fext, lkind, lk, lgam, lalp = (model.mass, model.fext, model.lkind, model.lk,
                                         model.lgam, model.lalp)
    lep, n_chain_links, n_body_chain, clip = (model.lep, model.n_chain_links, model.n_body_chain,
                                              model.clip)
    term, tk, tgam, talp, toff, imed = (ground.term, ground.tk, ground.tgam, ground.talp,
                                        ground.toff, ground.imed)
    zl, tau, a_st, b_st, utop0, fixed_base = (ground.zl, ground.tau, ground.a_st, ground.b_st,
                                              ground.utop0, ground.fixed_base)
    dt, t_end, t_out, rec_bodies, rec_links = (controls.dt, controls.t_end, controls.t_out,
                                               controls.rec_bodies, controls.rec_links)
    outputs, energy_every, step_control = (controls.outputs, controls.energy_every,
                                           controls.step_control)
    jump_tol, jump_tol_rate, top_tol, top_tol_rate = (controls.jump_tol, controls.jump_tol_rate,
                                                      controls.top_tol, controls.top_tol_rate)
    nb = mass.shape[0]
    nc = n_chain_links
    last = nb - 1
    dal = term == TERM_DALEMBERT
    wall = term == TERM_WALL
    nl = zl.shape[0] if dal else 0
    nout = t_out.shape[0]
    nrb = rec_bodies.shape[0]
    nrl = rec_links.shape[0]
    adaptive = step_control > 0.0
    n_steps = int(math.ceil(t_end / dt - 1e-9))
    u_out, v_out, f_out, top_out, e_smp, e_out, stats, max_overlap = _buffers(
        nb, nout, nrb, nrl, outputs, n_steps, energy_every)
    inv_mass = 1.0 / mass
    floor = 0.0 if clip else -np.inf
    lin = True
    for j in range(1, nc + 1):
        lin = lin and lalp[j] == 0.0
    is_hertz = np.zeros(nb + 1, dtype=np.bool_)
    hmask = np.zeros(nb + 1)  # 1.0 on the Hertz links, 0.0 on the springs
    for j in range(1, nb):
        is_hertz[j] = lkind[j] == HERTZ
        hmask[j] = 1.0 if is_hertz[j] else 0.0
    is_hertz[nb] = wall or dal
    epj, epc = _ep_table(lep, lk, tk, nb)
    nep = epj.shape[0]
    tep = epc[nb, 0] > 0.0
    dst = np.zeros(nb + 1)  # delta* of the elastic-plastic links
    # their permanent overlap delta_p (0 elsewhere): such a contact opens and closes there, an
    # event located like an elastic one's at 0
    dpl = np.zeros(nb + 1)

    u = u0.copy()
    v = v0.copy()
    ut = utop0  # the top of a d'Alembert medium
    us = np.empty(nb)
    vs = np.empty(nb)
    un = np.empty(nb)
    vn = np.empty(nb)
    ui = np.empty(nb)  # the interpolated state at a sample
    vi = np.empty(nb)
    utn = ut
    uts = ut
    jh = 0.0  # twice the history's integral of b1 over the step's first half and over all of it
    j1 = 0.0
    bh = dbh = be = dbe = 0.0  # b1 and its rate at t + h/2 and at t + h
    # per evaluation (0: step start, 1..3: the stages, 4: step end): accelerations, powers
    # (dissipated in the chain, at the medium contact, into the medium), the unclipped force of
    # every Hertz link, and for a d'Alembert medium the top's velocity, the up-going wave there
    # (b1) and its rate, the top force and its rate and the rate of the unclipped top force
    ak = np.zeros((5, nb))
    pk = np.zeros((5, 3))
    G = np.zeros((5, nb + 1))
    vt = np.zeros(5)
    b1s = np.zeros(5)
    db1s = np.zeros(5)
    ptop = np.zeros(5)
    dptop = np.zeros(5)
    grt = np.zeros(5)
    F = np.zeros(nb + 1)
    P = np.zeros(nb + 1)
    clip_events = clip

    # the wave history: at record k, time ht[k] and per layer i (a_i, a_i', b_i, b_i') in columns
    # 4 i .. 4 i + 3 (a_i: the down-going wave at the top of layer i, b_i: the up-going one at its
    # bottom, both as velocities)
    nw = 4 * max(nl, 1) + 1  # (and the running integral of b_0: the top's drift)
    ht = np.zeros(HIST_START if nl > 0 else 1)
    hw = np.zeros((ht.shape[0], nw))
    nrec = 0
    ptr = np.full(max(nl, 1), -1, dtype=np.int64)
    wv = np.zeros(nw)
    wv2 = np.zeros(nw)
    ps = -1  # the stage evaluations' place in the history
    po = -1  # the samples'
    z1 = zl[0] if nl > 0 else 1.0
    tau0 = tau[0] if nl > 0 else 0.0
    tau_max = 0.0
    for i in range(nl):
        tau_max = max(tau_max, tau[i])
    # the breakpoints: every tracked jump's arrival at the far end of its layer (bp: the history
    # gets its two records there), and among them the up-going jumps that reach the top of the
    # medium (bq: the chain feels them; a step ends there unless the top is free)
    bp = np.empty(BP_CAP if nl > 0 else 1)
    nbp = 0
    bq = np.empty(BP_CAP if nl > 0 else 1)
    nbq = 0
    nbp_hit = 0
    tol_bp = 1e-12 * t_end

    closed = np.zeros(nb + 1, dtype=np.bool_)
    for j in range(1, nb + 1):
        if not is_hertz[j]:
            continue
        if j < nb:
            d = u[j - 1] - u[j]
            dd = v[j - 1] - v[j]
        else:
            d = u[last] - (ut if dal else 0.0)
            dd = v[last]
        closed[j] = d > 0.0 or (d == 0.0 and dd > 0.0)
        max_overlap[j] = d
        dst[j] = max(d, 0.0)
    for qq in range(nep):  # (a static preload past yield: delta_p of the static overlap)
        j = epj[qq]
        if dst[j] > epc[j, 1]:
            dpl[j] = _ep_curve(dst[j], epc, j)[1]

    diss_c = 0.0
    diss_w = 0.0
    med_work = 0.0
    _energy_state(u, v, ut, nb, n_body_chain, lkind, lk, term, tk, mass, fext, e_out[0])
    if nep > 0:
        _ep_energy_fix(u, ut, nb, nc, term, epj, epc, dst, e_out[0])
    n_e = 1
    iout = 0
    t = 0.0
    events = 0
    status = L.STATUS_OK
    steps = 0
    refresh = True
    tiny = 1e-12 * dt
    # step control as integrate_rk4's, over every Hertz link (the terminal one with the last
    # body's mass: a wall, or the top of a delay medium)
    w5 = np.zeros(nb + 1)
    c2 = np.zeros(nb + 1)
    for j in range(1, nb + 1):
        if not is_hertz[j]:
            continue
        if j < nb:
            mu = mass[j - 1] * mass[j] / (mass[j - 1] + mass[j])
            kj = lk[j]
        else:
            mu = mass[last]
            kj = tk
        if kj > 0.0:
            w5[j] = (1.5 * kj / mu) ** 5
            c2[j] = 1.25 * mu / kj
    theta_max = 0.0
    h_prev = 0.0
    h_big = 0.0
    n_ev = 0
    t_ev0 = 0.0
    max_events = MAX_EVENTS_PER_STEP + (2 * nb if adaptive else 0)
    step = 0
    while (t < t_end - tiny) if adaptive else (step < n_steps):
        if adaptive:
            for j in range(1, nb):
                d = u[j - 1] - u[j]
                max_overlap[j] = max(max_overlap[j], d * hmask[j])
                dp = max(d, 0.0)
                rp = max(v[j - 1] - v[j], 0.0)
                P[j] = w5[j] * max(dp * dp * math.sqrt(dp), c2[j] * rp * rp)
            q = _largest(P, 1, nb)
            if is_hertz[nb]:
                dp = max(u[last] - (ut if dal else 0.0), 0.0)
                rp = max(v[last] - (vt[0] if dal else 0.0), 0.0)
                q = max(q, w5[nb] * max(dp * dp * math.sqrt(dp), c2[nb] * rp * rp))
            omega = math.exp(0.1 * math.log(q)) if q > 0.0 else 0.0
            h_nom = dt if omega * dt <= step_control else step_control / omega
            if not h_nom > 0.0:
                status = L.STATUS_NON_FINITE
                break
            t_target = t + h_nom
            if t_end - t_target < 0.1 * h_nom:
                t_target = t_end if t_end - t <= dt else t + 0.5 * (t_end - t)
            if nbq > 0 and closed[nb]:
                # a jump that reaches the top ends the step (one just behind its nominal end
                # too), unless the top is free: then the chain does not feel it
                tb = bq[0]
                if tb < t_target or (tb - t_target < 0.1 * h_nom and tb - t <= dt):
                    t_target = tb
            h_step = t_target - t
            theta_max = max(theta_max, omega * max(h_step, h_prev))
            h_prev = h_step
        else:
            t_target = t_end if step == n_steps - 1 else min((step + 1) * dt, t_end)
            n_ev = 0
        while t < t_target - tiny or refresh:
            h = t_target - t
            free_top = dal and not closed[nb]
            if nbq > 0 and bq[0] < t + h and not free_top:
                h = bq[0] - t
            if h < tiny:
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
                    uts = ut
                elif s == 1:
                    for i in range(nb):
                        us[i] = u[i] + hh * v[i]
                        vs[i] = v[i] + hh * ak[0, i]
                    if dal:
                        # u_top' = 2 b1 + P / Z: the history's part integrated exactly (across
                        # breakpoints a free top goes past), RK4 for the rest
                        # b1 at the stage times t + h/2 and t + h (the left limit there: a
                        # breakpoint at the step's end is ahead of it); the history does not
                        # depend on the stages' state
                        qd = t - tau0
                        pj = _locate(ht, nrec, qd, True, ps, 0.0)
                        c0 = _b0_integral(ht, hw, nrec, pj, qd, b_st[0])
                        qd = t + hh - tau0
                        pj = _locate(ht, nrec, qd, False, pj, 0.0)
                        bh, dbh = _wave(ht, hw, nrec, pj, qd, 2, b_st[0])
                        jh = 2.0 * (_b0_integral(ht, hw, nrec, pj, qd, b_st[0]) - c0)
                        qd = t + h - tau0
                        pj = _locate(ht, nrec, qd, False, pj, tol_bp)
                        be, dbe = _wave(ht, hw, nrec, pj, qd, 2, b_st[0])
                        j1 = 2.0 * (_b0_integral(ht, hw, nrec, pj, qd, b_st[0]) - c0)
                        ps = pj
                        uts = ut + jh + hh * ptop[0] / z1
                elif s == 2:
                    for i in range(nb):
                        us[i] = u[i] + hh * v[i] + 0.25 * h * h * ak[0, i]
                        vs[i] = v[i] + hh * ak[1, i]
                    uts = ut + jh + hh * ptop[1] / z1
                elif s == 3:
                    for i in range(nb):
                        us[i] = u[i] + h * v[i] + hh * h * ak[1, i]
                        vs[i] = v[i] + h * ak[2, i]
                    uts = ut + j1 + h * ptop[2] / z1
                else:
                    for i in range(nb):
                        us[i] = un[i]
                        vs[i] = vn[i]
                    uts = utn
                # the chain's Hertz links (branch-free, as integrate_rk4)
                if lin:
                    for j in range(1, nc + 1):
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
                    for j in range(1, nc + 1):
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
                for qq in range(nep):  # elastic-plastic chain links: no dashpot, no power
                    j = epj[qq]
                    if j <= nc:
                        f = (_ep_force(us[j - 1] - us[j], dst[j], epc, j) if closed[j]
                             else 0.0)
                        F[j] = f
                        G[s, j] = f
                        P[j] = 0.0
                pc = _sum_links(P, nc)
                pw_ = 0.0
                pm = 0.0
                # a lumped medium: its Hertz contact with the last bead, then springs
                for j in range(nc + 1, nb):
                    d = us[j - 1] - us[j]
                    dd = vs[j - 1] - vs[j]
                    if is_hertz[j]:
                        if closed[j]:
                            dp = max(d, 0.0)
                            fe = lk[j] * dp * math.sqrt(dp)
                            if epc[j, 0] > 0.0:
                                fe = _ep_force(d, dst[j], epc, j)
                            g = lgam[j] if lalp[j] == 0.0 else lgam[j] * dp ** lalp[j]
                            gg = fe + g * dd
                            G[s, j] = gg
                            f = max(gg, floor)
                            pw_ += (f - fe) * dd
                            F[j] = f
                        else:
                            F[j] = 0.0
                    else:
                        F[j] = lk[j] * d + lgam[j] * dd
                F[nb] = 0.0
                if wall:
                    if closed[nb]:
                        d = us[last]
                        dp = max(d, 0.0)
                        fe = tk * dp * math.sqrt(dp)
                        if tep:
                            fe = _ep_force(d, dst[nb], epc, nb)
                        dd = vs[last]
                        g = tgam if talp == 0.0 else tgam * dp**talp
                        G[s, nb] = fe + g * dd
                        f = max(G[s, nb], floor)
                        pw_ += (f - fe) * dd
                        F[nb] = f
                elif dal:
                    # the up-going wave at the top, from the history (the right limit at a step
                    # start: a breakpoint there is behind the step)
                    if s == 0:
                        qd = t - tau0
                        ps = _locate(ht, nrec, qd, True, ps, tol_bp)
                        b1, db1 = _wave(ht, hw, nrec, ps, qd, 2, b_st[0])
                    elif s <= 2:
                        b1 = bh
                        db1 = dbh
                    else:
                        b1 = be
                        db1 = dbe
                    b1s[s] = b1
                    db1s[s] = db1
                    vtop = 2.0 * b1
                    if closed[nb]:
                        d = us[last] - uts
                        dp = max(d, 0.0)
                        fe = tk * dp * math.sqrt(dp)
                        if tep:  # (no dashpot: the top force is the contact's)
                            fe = _ep_force(d, dst[nb], epc, nb)
                        g = tgam if talp == 0.0 else tgam * dp**talp
                        gg = fe + g * (vs[last] - 2.0 * b1)
                        G[s, nb] = gg
                        f = max(gg, floor) / (1.0 + g / z1)
                        vtop = 2.0 * b1 + f / z1
                        pw_ += (f - fe) * (vs[last] - vtop)
                        pm += f * vtop
                        F[nb] = f
                    vt[s] = vtop
                    ptop[s] = F[nb]
                elif term == TERM_SPRING:
                    F[nb] = tk * us[last] + tgam * vs[last]
                elif term == TERM_DASHPOT:
                    F[nb] = toff + tgam * vs[last]
                    pm += F[nb] * vs[last]
                for i in range(nb):
                    ak[s, i] = (F[i] - F[i + 1] + fext[i]) * inv_mass[i]
                pk[s, 0] = pc
                pk[s, 1] = pw_
                pk[s, 2] = pm
                if dal and (s == 0 or s == 4):
                    # at a step end: the rates of the unclipped top force (its kinks) and of the
                    # top force (the history's)
                    grt[s] = 0.0
                    dptop[s] = 0.0
                    if closed[nb]:
                        d = us[last] - uts
                        dp = max(d, 1e-300)
                        rd = vs[last] - vt[s]
                        g = tgam if talp == 0.0 else tgam * dp**talp
                        dg = 0.0 if talp == 0.0 else tgam * talp * dp ** (talp - 1.0) * rd
                        gr = (1.5 * tk * math.sqrt(dp) * rd + dg * (vs[last] - 2.0 * b1s[s])
                              + g * (ak[s, last] - 2.0 * db1s[s]))
                        if tep:
                            gr = _ep_stiffness(d, dst[nb], rd, epc, nb) * rd
                        grt[s] = gr
                        if G[s, nb] > floor:
                            dptop[s] = (gr - ptop[s] * dg / z1) / (1.0 + g / z1)
                if s == 0:
                    refresh = False
                    if nl > 0:
                        # the right limit at t: a new record, and the jumps from the record
                        # before it (the left limit, or the static state at t = 0) are tracked
                        if nrec == ht.shape[0]:
                            ht, hw, nrec, k0 = _make_room(ht, hw, nrec, t - tau_max, ptr, nl)
                            ps -= k0
                            po -= k0
                        _record(ht, hw, nrec, t, True, ptop[0], dptop[0], nl, zl, tau, a_st,
                                b_st, fixed_base, ptr, wv, tol_bp)
                        nrec += 1
                        nbp, nbq = _track_jumps(hw, nrec - 1, t, nl, tau, a_st, b_st, jump_tol,
                                                jump_tol_rate, top_tol, top_tol_rate, t_end, bp,
                                                nbp, bq, nbq, stats)
                    if h == 0.0:
                        break
                elif s == 4 and attempt == 0:
                    attempt = 1
                    th_ev = 2.0
                    nchg = 0
                    for j in range(1, nb):
                        d1 = un[j - 1] - un[j] - dpl[j]
                        x = -d1 if closed[j] else d1
                        nchg += 1 if (x > GAP_EPS and is_hertz[j]) else 0
                        if clip_events and closed[j] and lgam[j] > 0.0 and is_hertz[j]:
                            nchg += 1 if (G[0, j] > 0.0) != (G[4, j] > 0.0) else 0
                    if is_hertz[nb]:
                        d1 = un[last] - (utn if dal else 0.0) - dpl[nb]
                        x = -d1 if closed[nb] else d1
                        nchg += 1 if x > GAP_EPS else 0
                        if clip_events and closed[nb] and tgam > 0.0:
                            nchg += 1 if (G[0, nb] > 0.0) != (G[4, nb] > 0.0) else 0
                    for j in range(1, nb + 1 if nchg > 0 else 1):
                        if not is_hertz[j]:
                            continue
                        if j < nb:
                            d0 = u[j - 1] - u[j]
                            d1 = un[j - 1] - un[j]
                            r0 = v[j - 1] - v[j]
                            r1 = vn[j - 1] - vn[j]
                            gj = lgam[j]
                        else:
                            d0 = u[last] - (ut if dal else 0.0)
                            d1 = un[last] - (utn if dal else 0.0)
                            r0 = v[last] - (vt[0] if dal else 0.0)
                            r1 = vn[last] - (vt[4] if dal else 0.0)
                            gj = tgam
                        if (d1 - dpl[j] < -GAP_EPS) if closed[j] else (d1 - dpl[j] > GAP_EPS):
                            th = _first_crossing(h, d0 - dpl[j], r0, d1 - dpl[j], r1,
                                                 not closed[j])
                            if th < th_ev:
                                th_ev = th
                                iev = j
                                ev_clip = False
                        if (clip_events and gj > 0.0 and closed[j]
                                and (G[0, j] > 0.0) != (G[4, j] > 0.0)):
                            if j < nb:
                                g0 = _g_rate(lk[j], gj, lalp[j], d0, r0, ak[0, j - 1] - ak[0, j])
                                g1 = _g_rate(lk[j], gj, lalp[j], d1, r1, ak[4, j - 1] - ak[4, j])
                            elif wall:
                                g0 = _g_rate(tk, gj, talp, d0, r0, ak[0, last])
                                g1 = _g_rate(tk, gj, talp, d1, r1, ak[4, last])
                            else:
                                g0 = grt[0]
                                g1 = grt[4]
                            th = _first_crossing(h, G[0, j], g0, G[4, j], g1, G[0, j] <= 0.0)
                            if CLIP_MIN_THETA < th < th_ev:
                                th_ev = th
                                iev = j
                                ev_clip = True
                    for qq in range(nep):
                        # an elastic-plastic link whose overlap peaks past yield within the step:
                        # the step ends at the peak (no new state: as a clip kink)
                        j = epj[qq]
                        if not closed[j]:
                            continue
                        d0, r0, q0, d1, r1, q1 = _ep_ends(j, nb, dal, u, v, un, vn, ak, ut, utn,
                                                          vt, db1s, dptop, z1)
                        if r0 > 0.0 and r1 < 0.0:
                            th = _first_crossing(h, r0, q0, r1, q1, False)
                            dpk = _hermite(th, h, d0, r0, d1, r1)
                            if dpk > epc[j, 1] and dpk > dst[j] and CLIP_MIN_THETA < th < th_ev:
                                th_ev = th
                                iev = j
                                ev_clip = True
                    if iev == nb and free_top and nbq > 0 and bq[0] < t + h - tol_bp:
                        # the top's interpolant is not a cubic past a breakpoint: go up to the
                        # first one, and look for the closing again in that step
                        h = bq[0] - t
                        hh = 0.5 * h
                        iev = -1
                        attempt = 0
                        s = 1
                        continue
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
                    if dal:
                        utn = ut + j1 + h6 * (ptop[0] + 2.0 * (ptop[1] + ptop[2]) + ptop[3]) / z1
                s += 1
            if h == 0.0:
                break
            tn = t + h
            if 0.0 < t_target - tn < tiny:
                tn = t_target
            h6 = h / 6.0
            diss_c0 = diss_c
            diss_w0 = diss_w
            med_work0 = med_work
            diss_c += h6 * (pk[0, 0] + 2.0 * (pk[1, 0] + pk[2, 0]) + pk[3, 0])
            diss_w += h6 * (pk[0, 1] + 2.0 * (pk[1, 1] + pk[2, 1]) + pk[3, 1])
            med_work += h6 * (pk[0, 2] + 2.0 * (pk[1, 2] + pk[2, 2]) + pk[3, 2])
            # samples in [t, tn]: the step's Hermite interpolants of every body (and of the top
            # of a delay medium), the forces of the interpolated state
            inv_h = 1.0 / h
            while iout < nout and t_out[iout] <= tn:
                th = (t_out[iout] - t) * inv_h
                t2 = th * th
                t3 = t2 * th
                c00 = 2.0 * t3 - 3.0 * t2 + 1.0
                c10 = (t3 - 2.0 * t2 + th) * h
                c01 = 3.0 * t2 - 2.0 * t3
                c11 = (t3 - t2) * h
                for i in range(nb):
                    ui[i] = c00 * u[i] + c10 * v[i] + c01 * un[i] + c11 * vn[i]
                    vi[i] = c00 * v[i] + c10 * ak[0, i] + c01 * vn[i] + c11 * ak[4, i]
                uti = 0.0
                fterm = 0.0
                if wall and tep:
                    fterm = _ep_force(ui[last], dst[nb], epc, nb) if closed[nb] else 0.0
                elif wall:
                    fterm = _link_force(closed[nb], tk, tgam, talp, floor, ui[last], vi[last])
                elif dal:
                    if closed[nb]:
                        uti = c00 * ut + c10 * vt[0] + c01 * utn + c11 * vt[4]
                        qd = t_out[iout] - tau0
                        po = _locate(ht, nrec, qd, False, po, 0.0)
                        b1, _db = _wave(ht, hw, nrec, po, qd, 2, b_st[0])
                        dp = max(ui[last] - uti, 0.0)
                        g = tgam if talp == 0.0 else tgam * dp**talp
                        fterm = (max(tk * dp * math.sqrt(dp) + g * (vi[last] - 2.0 * b1), floor)
                                 / (1.0 + g / z1))
                        if tep:
                            fterm = _ep_force(ui[last] - uti, dst[nb], epc, nb)
                    else:
                        qd = t - tau0
                        pj = _locate(ht, nrec, qd, True, po, 0.0)
                        c0 = _b0_integral(ht, hw, nrec, pj, qd, b_st[0])
                        qd = t_out[iout] - tau0
                        po = _locate(ht, nrec, qd, True, pj, 0.0)
                        uti = ut + 2.0 * (_b0_integral(ht, hw, nrec, po, qd, b_st[0]) - c0)
                elif term == TERM_SPRING:
                    fterm = tk * ui[last] + tgam * vi[last]
                elif term == TERM_DASHPOT:
                    fterm = toff + tgam * vi[last]
                for c in range(nrb):
                    i = rec_bodies[c]
                    u_out[iout, c] = ui[i]
                    if outputs > 0:
                        v_out[iout, c] = vi[i]
                for c in range(nrl):
                    j = rec_links[c]
                    if j == nb:
                        f_out[iout, c] = fterm
                    elif epc[j, 0] > 0.0:
                        f_out[iout, c] = (_ep_force(ui[j - 1] - ui[j], dst[j], epc, j)
                                          if closed[j] else 0.0)
                    elif is_hertz[j]:
                        f_out[iout, c] = _link_force(closed[j], lk[j], lgam[j], lalp[j], floor,
                                                     ui[j - 1] - ui[j], vi[j - 1] - vi[j])
                    else:
                        f_out[iout, c] = lk[j] * (ui[j - 1] - ui[j]) + lgam[j] * (vi[j - 1] - vi[j])
                if dal:
                    top_out[iout, 0] = uti
                elif imed < nb:
                    top_out[iout, 0] = ui[imed]
                else:
                    top_out[iout, 0] = 0.0
                if imed == nb:
                    top_out[iout, 1] = fterm
                elif epc[imed, 0] > 0.0:
                    top_out[iout, 1] = (_ep_force(ui[imed - 1] - ui[imed], dst[imed], epc, imed)
                                        if closed[imed] else 0.0)
                elif is_hertz[imed]:
                    top_out[iout, 1] = _link_force(closed[imed], lk[imed], lgam[imed],
                                                   lalp[imed], floor, ui[imed - 1] - ui[imed],
                                                   vi[imed - 1] - vi[imed])
                else:
                    top_out[iout, 1] = lk[imed] * (ui[imed - 1] - ui[imed])
                if outputs > 1:
                    _energy_state(ui, vi, uti, nb, n_body_chain, lkind, lk, term, tk, mass, fext,
                                  e_smp[iout])
                    e_smp[iout, 3] += (c00 * med_work0 + c10 * pk[0, 2] + c01 * med_work
                                       + c11 * pk[4, 2])
                    e_smp[iout, 4] = c00 * diss_c0 + c10 * pk[0, 0] + c01 * diss_c + c11 * pk[4, 0]
                    e_smp[iout, 5] = c00 * diss_w0 + c10 * pk[0, 1] + c01 * diss_w + c11 * pk[4, 1]
                    if nep > 0:
                        _ep_energy_fix(ui, uti, nb, nc, term, epj, epc, dst, e_smp[iout])
                iout += 1
            if nl > 0:
                # breakpoints the step went past (the chain did not feel them) get their two
                # records (the top force there from the step's interpolant), then the left
                # limit at tn
                while nbq > 0 and bq[0] < tn - tol_bp:
                    nbq = _bp_pop(bq, nbq)
                while nbp > 0 and bp[0] < tn - tol_bp:
                    tb = bp[0]
                    while nbp > 0 and bp[0] <= tb + tol_bp:
                        nbp = _bp_pop(bp, nbp)
                    th = (tb - t) / h
                    t2 = th * th
                    pb = _hermite(th, h, ptop[0], dptop[0], ptop[4], dptop[4])
                    dpb = ((6.0 * t2 - 6.0 * th) * (ptop[0] - ptop[4]) / h
                           + (3.0 * t2 - 4.0 * th + 1.0) * dptop[0] + (3.0 * t2 - 2.0 * th) * dptop[4])
                    if nrec + 2 > ht.shape[0]:
                        ht, hw, nrec, k0 = _make_room(ht, hw, nrec, tb - tau_max, ptr, nl)
                        ps -= k0
                        po -= k0
                    _record_pair(ht, hw, nrec, tb, pb, dpb, nl, zl, tau, a_st, b_st, fixed_base,
                                 ptr, wv, wv2, tol_bp)
                    nrec += 2
                    nbp, nbq = _track_jumps(hw, nrec - 1, tb, nl, tau, a_st, b_st, jump_tol,
                                            jump_tol_rate, top_tol, top_tol_rate, t_end, bp, nbp,
                                            bq, nbq, stats)
                if nrec == ht.shape[0]:
                    ht, hw, nrec, k0 = _make_room(ht, hw, nrec, tn - tau_max, ptr, nl)
                    ps -= k0
                    po -= k0
                _record(ht, hw, nrec, tn, False, ptop[4], dptop[4], nl, zl, tau, a_st, b_st,
                        fixed_base, ptr, wv, tol_bp)
                nrec += 1
            for qq in range(nep):
                # delta* from the accepted step: its end, and a maximum of the overlap's
                # interpolant inside it (one too close to the step's start to be split off)
                j = epj[qq]
                d0, r0, q0, d1, r1, q1 = _ep_ends(j, nb, dal, u, v, un, vn, ak, ut, utn, vt, db1s,
                                                  dptop, z1)
                dnew = d1
                if r0 > 0.0 and r1 < 0.0:
                    th = _first_crossing(h, r0, q0, r1, q1, False)
                    dnew = max(dnew, _hermite(th, h, d0, r0, d1, r1))
                if dnew > dst[j]:
                    dst[j] = dnew
                    if dnew > epc[j, 1]:
                        dpl[j] = _ep_curve(dnew, epc, j)[1]
            for i in range(nb):
                u[i] = un[i]
                v[i] = vn[i]
                ak[0, i] = ak[4, i]
            ut = utn
            for c in range(3):
                pk[0, c] = pk[4, c]
            for j in range(nb + 1):
                G[0, j] = G[4, j]
            vt[0] = vt[4]
            b1s[0] = b1s[4]
            db1s[0] = db1s[4]
            ptop[0] = ptop[4]
            dptop[0] = dptop[4]
            grt[0] = grt[4]
            t = tn
            if not adaptive:
                for j in range(1, nb):
                    d = u[j - 1] - u[j]
                    if is_hertz[j] and d > max_overlap[j]:
                        max_overlap[j] = d
            if is_hertz[nb]:
                d = u[last] - (ut if dal else 0.0)
                if d > max_overlap[nb]:
                    max_overlap[nb] = d
            if not math.isfinite(u[0] + v[0] + u[last] + ak[0, last] + ut):
                status = L.STATUS_NON_FINITE
                break
            h_big = max(h_big, h)
            if (nbp > 0 and bp[0] <= t + tol_bp) or (nbq > 0 and bq[0] <= t + tol_bp):
                # a breakpoint reached: the right limit next
                while nbp > 0 and bp[0] <= t + tol_bp:
                    nbp = _bp_pop(bp, nbp)
                while nbq > 0 and bq[0] <= t + tol_bp:
                    nbq = _bp_pop(bq, nbq)
                nbp_hit += 1
                refresh = True
            if iev >= 0:
                if not ev_clip:
                    closed[iev] = not closed[iev]
                    refresh = True
                events += 1
                if adaptive and t - t_ev0 > dt:
                    n_ev = 0
                if n_ev == 0:
                    t_ev0 = t
                n_ev += 1
                if n_ev > max_events:
                    stats[L.EVENT_OVERFLOW] = 1.0
                    status = L.STATUS_CHATTER
                    break
                if adaptive:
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
            _energy_state(u, v, ut, nb, n_body_chain, lkind, lk, term, tk, mass, fext,
                          e_out[n_e])
            e_out[n_e, 3] += med_work
            e_out[n_e, 4] = diss_c
            e_out[n_e, 5] = diss_w
            if nep > 0:
                _ep_energy_fix(u, ut, nb, nc, term, epj, epc, dst, e_out[n_e])
            n_e += 1
    for j in range(1, nb):
        if is_hertz[j]:
            max_overlap[j] = max(max_overlap[j], u[j - 1] - u[j])
    stats[L.STEPS] = steps
    stats[L.EVENTS] = events
    stats[L.BREAKPOINTS] = nbp_hit
    stats[L.MAX_OMEGA_H] = theta_max
    stats[L.MAX_STEP] = h_big
    stats[L.STATUS] = status
    stats[L.T_STOP] = t
    return Outputs(u_out, v_out, f_out, top_out, e_smp, e_out[:n_e], stats, max_overlap)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _record(ht, hw, k, tq, right, p, dp, nl, zl, tau, a_st, b_st, fixed_base, ptr, wv, eps):
    """Write record k of the wave history at tq: the waves leaving the top (given the top force p
    and its rate dp), every interface and the base, from the waves arriving there (the history at
    tq - tau_i, its left or right limit; values and rates alike)."""
    for i in range(nl):
        q = tq - tau[i]
        pi = _locate(ht, k, q, right, ptr[i], eps)
        ptr[i] = pi
        _arrivals(ht, hw, k, pi, q, i, a_st, b_st, wv)
    ht[k] = tq
    _departures(hw, k, p, dp, nl, zl, b_st, fixed_base, wv)
    _accumulate(ht, hw, k)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _record_pair(ht, hw, k, tq, p, dp, nl, zl, tau, a_st, b_st, fixed_base, ptr, wv, wv2, eps):
    """Records k and k + 1 at tq: the left and the right limit (:func:`_record`); a layer whose
    history has no records at tq - tau_i is looked up once."""
    for i in range(nl):
        q = tq - tau[i]
        pl = _locate(ht, k, q, False, ptr[i], eps)
        pr = _locate(ht, k, q, True, pl, eps)
        ptr[i] = pr
        _arrivals(ht, hw, k, pl, q, i, a_st, b_st, wv)
        if pr == pl:
            for c in range(4 * i, 4 * i + 4):
                wv2[c] = wv[c]
        else:
            _arrivals(ht, hw, k, pr, q, i, a_st, b_st, wv2)
    ht[k] = tq
    ht[k + 1] = tq
    _departures(hw, k, p, dp, nl, zl, b_st, fixed_base, wv)
    _departures(hw, k + 1, p, dp, nl, zl, b_st, fixed_base, wv2)
    _accumulate(ht, hw, k)
    hw[k + 1, hw.shape[1] - 1] = hw[k, hw.shape[1] - 1]  # (no time between the two)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _arrivals(ht, hw, k, pi, q, i, a_st, b_st, wv):
    """The waves of layer i at q (interval pi of the first k records) into wv[4 i .. 4 i + 3]."""
    c4 = 4 * i
    x, dx = _wave(ht, hw, k, pi, q, c4, a_st[i])
    wv[c4] = x
    wv[c4 + 1] = dx
    x, dx = _wave(ht, hw, k, pi, q, c4 + 2, b_st[i])
    wv[c4 + 2] = x
    wv[c4 + 3] = dx


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _accumulate(ht, hw, k):
    """The running integral of b_0 (the last column) at record k from record k - 1 (the Hermite
    cubic's integral over the interval; 0 at the first record, t = 0)."""
    ci = hw.shape[1] - 1
    if k == 0:
        hw[0, ci] = 0.0
        return
    h = ht[k] - ht[k - 1]
    hw[k, ci] = hw[k - 1, ci] + h * (0.5 * (hw[k - 1, 2] + hw[k, 2])
                                     + h * (hw[k - 1, 3] - hw[k, 3]) / 12.0)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _departures(hw, k, p, dp, nl, zl, b_st, fixed_base, wv):
    """Row k of the history from the arriving waves wv: the top (force p, rate dp), the
    interfaces (transmitted and reflected: velocity and force continuous) and the base."""
    z1 = zl[0]
    hw[k, 0] = wv[2] + p / z1
    hw[k, 1] = wv[3] + dp / z1
    for i in range(nl - 1):
        c4 = 4 * i
        alpha = wv[c4]
        dalpha = wv[c4 + 1]
        beta = wv[c4 + 6]
        dbeta = wv[c4 + 7]
        zi = zl[i]
        zj = zl[i + 1]
        an = (2.0 * zi * alpha + (zj - zi) * beta) / (zi + zj)
        dan = (2.0 * zi * dalpha + (zj - zi) * dbeta) / (zi + zj)
        hw[k, c4 + 4] = an
        hw[k, c4 + 5] = dan
        hw[k, c4 + 2] = an + beta - alpha
        hw[k, c4 + 3] = dan + dbeta - dalpha
    c4 = 4 * (nl - 1)
    if fixed_base:
        hw[k, c4 + 2] = -wv[c4]
        hw[k, c4 + 3] = -wv[c4 + 1]
    else:
        hw[k, c4 + 2] = b_st[nl - 1]
        hw[k, c4 + 3] = 0.0


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _track_jumps(hw, k, t, nl, tau, a_st, b_st, jump_tol, jump_tol_rate, top_tol, top_tol_rate,
                 t_end, bp, nbp, bq, nbq, stats):
    """Breakpoints at t + tau_i for every layer i whose waves (or their rates) jump between the
    right limit at t (record k) and the record before it (the left limit; at t = 0 the static
    state): into bp above jump_tol (jump_tol_rate), and into bq too for an up-going jump of the
    first layer above top_tol (top_tol_rate), which reaches the top. Returns the heaps' sizes."""
    for i in range(nl):
        if t + tau[i] > t_end:
            continue
        c4 = 4 * i
        if k > 0:
            ja = abs(hw[k, c4] - hw[k - 1, c4])
            jb = abs(hw[k, c4 + 2] - hw[k - 1, c4 + 2])
            ra = abs(hw[k, c4 + 1] - hw[k - 1, c4 + 1])
            rb = abs(hw[k, c4 + 3] - hw[k - 1, c4 + 3])
        else:
            ja = abs(hw[k, c4] - a_st[i])
            jb = abs(hw[k, c4 + 2] - b_st[i])
            ra = abs(hw[k, c4 + 1])
            rb = abs(hw[k, c4 + 3])
        if max(ja, jb) > jump_tol or max(ra, rb) > jump_tol_rate:
            if nbp >= bp.shape[0]:
                stats[L.BREAKPOINTS_DROPPED] = 1.0
            nbp = _bp_push(bp, nbp, t + tau[i])
        if i == 0 and (jb > top_tol or rb > top_tol_rate):
            if nbq >= bq.shape[0]:
                stats[L.BREAKPOINTS_DROPPED] = 1.0
            nbq = _bp_push(bq, nbq, t + tau[0])
    return nbp, nbq


@njit(cache=True, fastmath=FASTMATH)
def _make_room(ht, hw, nrec, t_keep, ptr, nl):
    """Room for one more record of a full history: the records before t_keep (no lookup goes
    there any more; the last of them is kept as the left end of an interval) are dropped when that
    frees more than half of it, else it doubles. Returns (ht, hw, nrec, records dropped); the
    layers' places ptr move with the records (the caller moves its own)."""
    k0 = _locate(ht, nrec, t_keep, False, nrec - 1, 0.0)
    if k0 > ht.shape[0] // 2:
        for k in range(k0, nrec):
            ht[k - k0] = ht[k]
            hw[k - k0, :] = hw[k, :]
        for i in range(nl):
            ptr[i] -= k0
        return ht, hw, nrec - k0, k0
    ht2 = np.zeros(2 * ht.shape[0])
    hw2 = np.zeros((2 * ht.shape[0], hw.shape[1]))
    ht2[:nrec] = ht[:nrec]
    hw2[:nrec, :] = hw[:nrec, :]
    return ht2, hw2, nrec, 0


def wall_kernel(asm) -> bool:
    """Whether :func:`integrate_rk4` integrates an assembly (Hertz links only, a wall or no
    medium); every other one goes to :func:`integrate_rk4_media`."""
    # no lumped medium nodes: links 1..N are the chain's Hertz contacts
    # (elastic-plastic contacts: the media kernel, which integrates walls too)
    return (asm.term in (TERM_NONE, TERM_WALL) and asm.n_bodies == asm.n_beads + 1
            and not asm.plastic)


def supports(asm) -> bool:
    """Whether the fourth-order kernels integrate an assembly: every medium the assembler builds
    (a wall or none, a rod or layered stack, a lumped stack on a fixed or absorbing base)."""
    return asm.term in (TERM_NONE, TERM_WALL, TERM_DALEMBERT, TERM_SPRING, TERM_DASHPOT)


#: what the kernels record beside the displacements and forces (their ``outputs`` argument)
OUTPUTS = {0: "nothing more (sweeps)", 1: "the velocities", 2: "the velocities and the energies"}


def _outputs(outputs: int | bool) -> int:
    if isinstance(outputs, bool):
        return 2 if outputs else 0
    if outputs not in OUTPUTS:
        raise ValueError(f"outputs must be one of {sorted(OUTPUTS)}, got {outputs!r}")
    return int(outputs)


def kernel_args(asm, dt: float, t_end: float, t_out, rec_bodies, rec_links,
                outputs: int | bool, energy_every: int = 10, step_control: float = 0.0) -> tuple:
    """The arguments of :func:`integrate_rk4` (and :func:`integrate_rk4_media`) for an assembly
    (``outputs``: :data:`OUTPUTS`; True is 2, everything, False 0):
    :func:`granwave.solver.records.kernel_inputs`."""
    return records.kernel_inputs(asm, dt, t_end, t_out, rec_bodies, rec_links,
                                 outputs=_outputs(outputs), energy_every=energy_every,
                                 step_control=step_control)


#: the arguments of :func:`integrate_rk4_media` are those of :func:`integrate_rk4`
media_kernel_args = kernel_args


__all__ = ["integrate_rk4", "integrate_rk4_media", "kernel_args", "media_kernel_args", "supports",
           "wall_kernel"]


# the constants of granwave.core.layout, the records and the helpers of kernels are compiled in
tie_caches(globals(), L, records, _kernels)
