"""The compiled hot loop: velocity Verlet with contact events and d'Alembert delay media.

Bodies 0..nb-1 (striker, beads, lumped medium nodes) sit on a line, x pointing from the struck end
towards the medium. Link j (1 <= j < nb) joins bodies j-1 and j; the terminal link nb joins the last
body to the ground or to a d'Alembert medium. A link force is positive in compression.

Scheme: velocity Verlet with a predicted velocity in the (velocity dependent) dashpot force, which
keeps second order for a(x, v). A Hertz contact whose state (open/closed) would change within a step
is found from the Verlet position predictor, and the step is split exactly there, so the force jump
of the dashpot and the kink of delta^(3/2) never sit inside a step. In the delay media, every jump
of a wave (the dashpot's jump at the medium contact, then its reflections and transmissions) is
tracked: a wave that jumps at t is read by layer i at t + L_i/c_i, a breakpoint (discontinuity
tracking, as in DDE solvers) where the history gets a left and a right record. Only a jump that
reaches the top above TOP_JUMP_FACTOR x the tracking tolerance (1e-4 x the impact velocity, rk4's
TOP_TOL) ends a step there (the chain feels it); an arrival at an interface or the base, or a
smaller one at the top, gets its two records inside the step (the top force there from the step's
linear interpolant), so its cascade stays tracked without shortening the chain's step.

Elastic-plastic contacts (:class:`granwave.model.contact.ElasticPlastic`, Thornton 1997; the links of
``lep``): the force follows the loading curve while the overlap is at its running maximum
(max_overlap, kept at the step ends) and the unloading curve of that maximum below it; their
stored energy replaces Hertz's in the energy rows and their plastic work joins the dissipated
energies. The elastic paths are those of before (no plastic link: bit-identical results).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from granwave.core import layout as L
from granwave.core.jit import tie_caches
from granwave.core.layout import (  # noqa: F401 - SPRING, TERM_NONE: kernels' vocabulary too
    GAP_EPS,
    HERTZ,
    MAX_EVENTS_PER_STEP,
    N_ENERGY,
    SPRING,
    TERM_DALEMBERT,
    TERM_DASHPOT,
    TERM_NONE,
    TERM_SPRING,
    TERM_WALL,
)
from granwave.solver import records
from granwave.solver.records import Outputs

#: no fast-math: results are bit-identical whichever compiled copy of a helper runs them
FASTMATH = False
#: capacity of each breakpoint queue (a full one drops further breakpoints and flags the run)
BP_CAP = 65536
#: a wave jump that reaches the top ends a step only above this many times the tracking tolerance
#: jump_tol (1e-5 x the impact velocity from the caller: 1e-4 x it, rk4's TOP_TOL); the smaller
#: ones, and every arrival at an interface or the base, are records inside a step
TOP_JUMP_FACTOR = 10.0


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _hertz(k, gam, alp, clip, d, dd):
    """Closed Hertz contact with dashpot: returns (force, elastic part)."""
    dp = d if d > 0.0 else 0.0
    fe = k * dp * math.sqrt(dp)
    g = gam if alp == 0.0 else gam * dp**alp
    f = fe + g * dd
    if clip and f < 0.0:
        f = 0.0
    return f, fe


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _dalembert_top(d, v_last, k, gam, alp, clip, b1, z1):
    """Closed contact on a d'Alembert medium: (top velocity, force).

    The top moves with v_top = 2 b1 + P / Z1 (b1: up-going wave at the top), and the dashpot acts on
    v_last - v_top, so P = (A d^1.5 + g (v_last - 2 b1)) / (1 + g / Z1).
    """
    dp = d if d > 0.0 else 0.0
    fe = k * dp * math.sqrt(dp)
    g = gam if alp == 0.0 else gam * dp**alp
    f = (fe + g * (v_last - 2.0 * b1)) / (1.0 + g / z1)
    if clip and f < 0.0:
        f = 0.0
    return 2.0 * b1 + f / z1, f


@njit(cache=True, fastmath=FASTMATH)
def _ep_table(lep, lk, tk, nb):
    """The elastic-plastic (Thornton) links of an assembly: their indices, and per link j a row
    (A, delta_y, F_y, pi p_y R*, E*, 2 pi p_y) (zeros for an elastic link). ``lep[j]`` is
    (p_y, R*) (:attr:`granwave.solver.assembly.Assembly.lep`), link nb the terminal one."""
    n = 0
    for j in range(1, nb + 1):
        if lep[j, 0] > 0.0:
            n += 1
    idx = np.zeros(n, dtype=np.int64)
    c = np.zeros((nb + 1, 6))
    m = 0
    for j in range(1, nb + 1):
        py = lep[j, 0]
        if py > 0.0:
            r = lep[j, 1]
            k = tk if j == nb else lk[j]
            es = 0.75 * k / math.sqrt(r)
            x = math.pi * py / (2.0 * es)
            dy = r * x * x
            c[j, 0] = k
            c[j, 1] = dy
            c[j, 2] = k * dy * math.sqrt(dy)
            c[j, 3] = math.pi * py * r
            c[j, 4] = es
            c[j, 5] = 2.0 * math.pi * py
            idx[m] = j
            m += 1
    return idx, c


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _ep_curve(dm, c, j):
    """Thornton's unloading curve from the largest overlap dm > delta_y: (k_p, delta_p, F*)."""
    fy = c[j, 2]
    es = c[j, 4]
    fm = fy + c[j, 3] * (dm - c[j, 1])
    x = (2.0 * fm + fy) / c[j, 5]
    kp = 4.0 / 3.0 * es * math.sqrt(4.0 * es / (3.0 * fm) * x * math.sqrt(x))
    return kp, dm - (fm / kp) ** (2.0 / 3.0), fm


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _ep_force(d, dm, c, j):
    """Force of Thornton link j at the overlap d, dm the largest overlap before (loading where
    d >= dm: Hertz, then linear past delta_y; below it the unloading curve of dm)."""
    if d <= 0.0:
        return 0.0
    dy = c[j, 1]
    if d >= dm:
        if d <= dy:
            return c[j, 0] * d * math.sqrt(d)
        return c[j, 2] + c[j, 3] * (d - dy)
    if dm <= dy:
        return c[j, 0] * d * math.sqrt(d)
    kp, dp, _fm = _ep_curve(dm, c, j)
    x = d - dp
    return kp * x * math.sqrt(x) if x > 0.0 else 0.0


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _ep_energy(d, dm, c, j):
    """(elastic energy stored, Hertz energy 0.4 A d^2.5 the energy rows hold for it, plastic
    work dissipated) of Thornton link j at the overlap d, dm the largest overlap before."""
    dp0 = d if d > 0.0 else 0.0
    hz = 0.4 * c[j, 0] * dp0 * dp0 * math.sqrt(dp0)
    if d > dm:
        dm = d
    dy = c[j, 1]
    if dm <= dy:
        return hz, hz, 0.0
    kp, dp, fm = _ep_curve(dm, c, j)
    x = d - dp
    st = 0.4 * kp * x * x * math.sqrt(x) if x > 0.0 else 0.0
    fy = c[j, 2]
    e = dm - dy
    wl = 0.4 * fy * dy + fy * e + 0.5 * c[j, 3] * e * e
    return st, hz, wl - 0.4 * fm * (dm - dp)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _ep_stiffness(d, dm, rate, c, j):
    """dF/d(delta) of Thornton link j on the branch it follows at the overlap rate ``rate``."""
    if d <= 0.0:
        return 0.0
    dy = c[j, 1]
    if d >= dm and rate >= 0.0:
        return 1.5 * c[j, 0] * math.sqrt(d) if d <= dy else c[j, 3]
    if d > dm:
        dm = d
    if dm <= dy:
        return 1.5 * c[j, 0] * math.sqrt(d)
    kp, dp, _fm = _ep_curve(dm, c, j)
    x = d - dp
    return 1.5 * kp * math.sqrt(x) if x > 0.0 else 0.0


@njit(cache=True, fastmath=FASTMATH)
def _ep_energy_fix(u, utop, nb, nc, term, epj, epc, mo, e):
    """Energy row e of the state u (top displacement utop): the Thornton links' stored energy in
    e[1] instead of their Hertz energy, their plastic work added to e[4] (chain) or e[5] (the
    medium contact)."""
    for q in range(epj.shape[0]):
        j = epj[q]
        if j < nb:
            d = u[j - 1] - u[j]
        else:
            d = u[nb - 1] - (utop if term == TERM_DALEMBERT else 0.0)
        st, hz, wp = _ep_energy(d, mo[j], epc, j)
        e[1] += st - hz
        if j <= nc:
            e[4] += wp
        else:
            e[5] += wp


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _delayed(hist_t, hist_a, hist_b, cap, count, ptr, tq, right, nl, tau, a_st, b_st, A, B,
             snap):
    """Fill A[i] = a_i(tq - tau_i) and B[i] = bbot_i(tq - tau_i) by linear interpolation.

    ``right``: the limit from the right (a record at the query time counts), else from the left.
    A record within ``snap`` of the query time counts as at it: at a breakpoint t_j + tau_i,
    (t_j + tau_i) - tau_i rounds to either side of t_j, and a lookup that missed the jump's record
    would take its wave on the wrong side of the jump and break the tracking of its cascade.
    """
    for i in range(nl):
        q = tq - tau[i]
        if q < 0.0 or count == 0:
            A[i] = a_st[i]
            B[i] = b_st[i]
            continue
        p = ptr[i]
        if p < count - cap:
            return False
        if right:
            while p + 1 < count and hist_t[(p + 1) & (cap - 1)] <= q + snap:
                p += 1
        else:
            while p + 1 < count and hist_t[(p + 1) & (cap - 1)] < q - snap:
                p += 1
        ptr[i] = p
        j0 = p & (cap - 1)
        if p + 1 >= count:
            A[i] = hist_a[j0, i]
            B[i] = hist_b[j0, i]
            continue
        j1 = (p + 1) & (cap - 1)
        t0 = hist_t[j0]
        t1 = hist_t[j1]
        w = 0.0 if t1 <= t0 else (q - t0) / (t1 - t0)
        if w < 0.0:
            w = 0.0
        elif w > 1.0:
            w = 1.0
        A[i] = hist_a[j0, i] + w * (hist_a[j1, i] - hist_a[j0, i])
        B[i] = hist_b[j0, i] + w * (hist_b[j1, i] - hist_b[j0, i])
    return True


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _forces(u, v, closed, nb, n_chain_links, lkind, lk, lgam, lalp, clip, term, tk, tgam, talp,
            toff, utop, b1, z1, inv_mass, fext, F, acc, pw, mo, epj, epc):
    """Link forces F[1..nb], accelerations, powers and the largest overlaps.

    Used for the initial state and after each event. The step loop of :func:`integrate` carries a
    written-out copy of this body (a call with 15 array arguments costs an atomic incref/decref per
    array, a third of the step): change both together. Both paths are checked against the NumPy
    reference (``tests/test_reference.py``: this function pointwise, the step loop through whole
    runs).

    pw[0]: dashpot power in the chain links, pw[1]: at the medium contact, pw[2]: power into the
    medium through a d'Alembert top or an absorbing base. mo[j] keeps the largest overlap of link j,
    which is also the history of the elastic-plastic links epj (coefficients epc: :func:`_ep_table`;
    no dashpot, so their power terms are 0). Returns the top velocity of a d'Alembert medium (0
    otherwise).
    """
    p_chain = 0.0
    p_wall = 0.0
    p_med = 0.0
    F[0] = 0.0
    floor = 0.0 if clip else -np.inf
    nc = n_chain_links
    if lalp[1 if nc >= 1 else 0] == 0.0:
        # chain contacts, linear dashpots: branch-free so that the loop vectorises
        for j in range(1, nc + 1):
            d = u[j - 1] - u[j]
            mo[j] = max(mo[j], d)
            dp = max(d, 0.0)
            fe = lk[j] * dp * math.sqrt(dp)
            dd = v[j - 1] - v[j]
            c = 1.0 if closed[j] else 0.0
            f = c * max(fe + lgam[j] * dd, floor)
            p_chain += (f - c * fe) * dd
            F[j] = f
    else:
        for j in range(1, nc + 1):
            d = u[j - 1] - u[j]
            mo[j] = max(mo[j], d)
            if closed[j]:
                dd = v[j - 1] - v[j]
                f, fe = _hertz(lk[j], lgam[j], lalp[j], clip, d, dd)
                p_chain += (f - fe) * dd
                F[j] = f
            else:
                F[j] = 0.0
    for j in range(nc + 1, nb):
        d = u[j - 1] - u[j]
        if lkind[j] == HERTZ:  # the contact with a lumped medium
            mo[j] = max(mo[j], d)
            if closed[j]:
                dd = v[j - 1] - v[j]
                f, fe = _hertz(lk[j], lgam[j], lalp[j], clip, d, dd)
                p_wall += (f - fe) * dd
                F[j] = f
            else:
                F[j] = 0.0
        else:
            F[j] = lk[j] * d + lgam[j] * (v[j - 1] - v[j])
    for q in range(epj.shape[0]):  # elastic-plastic links: the force from the overlap's history
        j = epj[q]
        if j < nb and closed[j]:
            F[j] = _ep_force(u[j - 1] - u[j], mo[j], epc, j)
    last = nb - 1
    vtop = 0.0
    F[nb] = 0.0
    if term == TERM_WALL:
        d = u[last]
        if d > mo[nb]:
            mo[nb] = d
        if closed[nb]:
            if epc[nb, 0] > 0.0:
                f = _ep_force(d, mo[nb], epc, nb)
                fe = f
            else:
                f, fe = _hertz(tk, tgam, talp, clip, d, v[last])
            p_wall += (f - fe) * v[last]
            F[nb] = f
    elif term == TERM_DALEMBERT:
        vtop = 2.0 * b1
        d = u[last] - utop
        if d > mo[nb]:
            mo[nb] = d
        if closed[nb] and epc[nb, 0] > 0.0:  # no dashpot: the top force is the contact's
            f = _ep_force(d, mo[nb], epc, nb)
            vtop = 2.0 * b1 + f / z1
            p_med += f * vtop
            F[nb] = f
        elif closed[nb]:
            vtop, f = _dalembert_top(d, v[last], tk, tgam, talp, clip, b1, z1)
            dp = d if d > 0.0 else 0.0
            fe = tk * dp * math.sqrt(dp)
            p_wall += (f - fe) * (v[last] - vtop)
            p_med += f * vtop
            F[nb] = f
    elif term == TERM_SPRING:
        F[nb] = tk * u[last] + tgam * v[last]
    elif term == TERM_DASHPOT:
        F[nb] = toff + tgam * v[last]
        p_med += F[nb] * v[last]
    for i in range(nb):
        acc[i] = (F[i] - F[i + 1] + fext[i]) * inv_mass[i]
    pw[0] = p_chain
    pw[1] = p_wall
    pw[2] = p_med
    return vtop


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _energies(w, u0, v0, top0, u1, v1, top1, nb, n_body_chain, lkind, lk, term, tk, mass, fext,
              e):
    """Energies of the state interpolated at weight w between two step ends, into e[0..3].

    e[3] gets the lumped medium's kinetic and spring energy only; the caller adds the work done on
    a d'Alembert medium or an absorbing base, and the dissipated energies e[4], e[5].
    """
    w0 = 1.0 - w
    kin = 0.0
    kin_med = 0.0
    grav = 0.0
    for i in range(nb):
        vi = w0 * v0[i] + w * v1[i]
        ke = 0.5 * mass[i] * vi * vi
        if i < n_body_chain:
            kin += ke
        else:
            kin_med += ke
        grav -= fext[i] * (w0 * u0[i] + w * u1[i])
    pot = 0.0
    pot_med = 0.0
    for j in range(1, nb):
        d = w0 * (u0[j - 1] - u0[j]) + w * (u1[j - 1] - u1[j])
        if lkind[j] == HERTZ:
            if d > 0.0:
                pot += 0.4 * lk[j] * d * d * math.sqrt(d)
        else:
            pot_med += 0.5 * lk[j] * d * d
    last = nb - 1
    ul = w0 * u0[last] + w * u1[last]
    if term == TERM_WALL or term == TERM_DALEMBERT:
        d = ul - (w0 * top0 + w * top1 if term == TERM_DALEMBERT else 0.0)
        if d > 0.0:
            pot += 0.4 * tk * d * d * math.sqrt(d)
    elif term == TERM_SPRING:
        pot_med += 0.5 * tk * ul * ul
    e[0] = kin
    e[1] = pot
    e[2] = grav
    e[3] = kin_med + pot_med


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _sum_links(x, n):
    """x[1] + ... + x[n] in four partial sums, ((p0 + p1) + (p2 + p3)): one sum is a chain of
    dependent additions, and it keeps the force loop before it from vectorising (rk4's kernels
    sum their dashpot powers with it too)."""
    n4 = n // 4
    p0 = 0.0
    p1 = 0.0
    p2 = 0.0
    p3 = 0.0
    for q in range(n4):
        j = 4 * q + 1
        p0 += x[j]
        p1 += x[j + 1]
        p2 += x[j + 2]
        p3 += x[j + 3]
    for j in range(4 * n4 + 1, n + 1):
        p0 += x[j]
    return (p0 + p1) + (p2 + p3)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _first_root(c0, c1, c2, h):
    """Smallest s in [0, h] with c0 + c1 s + c2 s^2 = 0, given a sign change over [0, h]."""
    best = h
    if c2 == 0.0:
        if c1 != 0.0:
            r = -c0 / c1
            if 0.0 <= r <= h:
                best = r
        return best
    disc = c1 * c1 - 4.0 * c2 * c0
    found = False
    if disc >= 0.0:
        sq = math.sqrt(disc)
        qq = -0.5 * (c1 + (sq if c1 >= 0.0 else -sq))
        if qq != 0.0:
            for r in (qq / c2, c0 / qq):
                if 0.0 <= r <= h and (not found or r < best):
                    best = r
                    found = True
    if not found:  # rounding: bisect the quadratic
        lo, hi = 0.0, h
        s0 = c0 > 0.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if (c0 + mid * (c1 + mid * c2) > 0.0) == s0:
                lo = mid
            else:
                hi = mid
        best = hi
    return best


@njit(cache=True, nogil=True, fastmath=FASTMATH)  # (nogil: a long run's progress display redraws meanwhile)
def integrate(model, ground, u0, v0, controls):
    """Integrate from t = 0 to t_end; sample at the times t_out.

    The records are those of :mod:`granwave.solver.records` (``controls``: dt, t_end, t_out,
    rec_bodies, rec_links, hist_cap, jump_tol). ``model.lep`` (nb + 1, 2): (p_y, R*) of the
    elastic-plastic (Thornton) links, p_y = 0 elsewhere; their history is the largest overlap
    (max_overlap, updated at the accepted step ends: the peak is then missed by O(dt^2), within
    the scheme's order), their plastic work is added to the dissipated energies.

    Returns :class:`granwave.solver.records.Outputs` (e_steps is e_out); its stats are the
    :mod:`granwave.core.layout` slots (status STATUS_OK, STATUS_NON_FINITE, STATUS_CHATTER).
    """
    mass, fext, lkind, lk, lgam, lalp = (model.mass, model.fext, model.lkind, model.lk,
                                         model.lgam, model.lalp)
    lep, n_chain_links, n_body_chain, clip = (model.lep, model.n_chain_links, model.n_body_chain,
                                              model.clip)
    term, tk, tgam, talp, toff, imed = (ground.term, ground.tk, ground.tgam, ground.talp,
                                        ground.toff, ground.imed)
    zl, tau, a_st, b_st, utop0, fixed_base = (ground.zl, ground.tau, ground.a_st, ground.b_st,
                                              ground.utop0, ground.fixed_base)
    nl = zl.shape[0]
    dt, t_end, t_out, rec_bodies, rec_links = (controls.dt, controls.t_end, controls.t_out,
                                               controls.rec_bodies, controls.rec_links)
    hist_cap, jump_tol = controls.hist_cap, controls.jump_tol
    nb = mass.shape[0]
    nout = t_out.shape[0]
    u_out = np.zeros((nout, rec_bodies.shape[0]))
    v_out = np.zeros((nout, rec_bodies.shape[0]))
    f_out = np.zeros((nout, rec_links.shape[0]))
    top_out = np.zeros((nout, 2))  # medium top displacement, medium contact force
    e_out = np.zeros((nout, N_ENERGY))
    stats = np.zeros(L.N_STATS)
    max_overlap = np.zeros(nb + 1)
    inv_mass = 1.0 / mass
    epj, epc = _ep_table(lep, lk, tk, nb)
    nep = epj.shape[0]
    tep = epc[nb, 0] > 0.0  # an elastic-plastic terminal contact

    u = u0.copy()
    v = v0.copy()
    un = np.empty(nb)
    vn = np.empty(nb)
    vp = np.empty(nb)
    a = np.zeros(nb)
    an = np.zeros(nb)
    F = np.zeros(nb + 1)
    Fn = np.zeros(nb + 1)
    pw = np.zeros(3)
    pwn = np.zeros(3)
    closed = np.zeros(nb + 1, dtype=np.bool_)
    is_hertz = np.zeros(nb + 1, dtype=np.bool_)
    for j in range(1, nb):
        is_hertz[j] = lkind[j] == HERTZ
    is_hertz[nb] = term == TERM_WALL or term == TERM_DALEMBERT

    # d'Alembert medium state and wave histories (ring buffers)
    utop = utop0
    vtop = 0.0
    atop = 0.0
    cap = 1  # the ring's size: a power of two (indices by a mask, not a division)
    while nl > 0 and cap < hist_cap:
        cap *= 2
    hist_t = np.zeros(cap)
    hist_a = np.zeros((cap, max(nl, 1)))
    hist_b = np.zeros((cap, max(nl, 1)))
    count = 0
    ptr = np.zeros(max(nl, 1), dtype=np.int64)
    A = np.zeros(max(nl, 1))
    B = np.zeros(max(nl, 1))
    z1 = zl[0] if nl > 0 else 1.0
    # breakpoints: queue i < nl the arrivals t + tau_i of layer i's jumps (records in the
    # history), queue nl those that reach the top above top_tol (they end a step: the chain feels
    # them). Jumps are found in time order, so each queue is sorted as it is filled (FIFO rings);
    # bp_next and bq_next are their earliest entries
    bpq = np.empty((max(nl, 1) + 1, BP_CAP))
    qh = np.zeros(max(nl, 1) + 1, dtype=np.int64)  # heads and tails (counts: index % BP_CAP)
    qt = np.zeros(max(nl, 1) + 1, dtype=np.int64)
    bp_next = np.inf
    bq_next = np.inf
    top_tol = TOP_JUMP_FACTOR * jump_tol
    snap = 1e-12 * t_end  # [s] records this close to a query time are at it; breakpoints too

    def_ok = True

    # initial contact states: closed if compressed, or touching and approaching
    for j in range(1, nb + 1):
        if not is_hertz[j]:
            continue
        if j < nb:
            d = u[j - 1] - u[j]
            dd = v[j - 1] - v[j]
        else:
            d = u[nb - 1] - (utop if term == TERM_DALEMBERT else 0.0)
            dd = v[nb - 1]
        closed[j] = d > 0.0 or (d == 0.0 and dd > 0.0)

    b1 = 0.0
    if nl > 0:
        def_ok = _delayed(hist_t, hist_a, hist_b, cap, count, ptr, 0.0, False, nl, tau, a_st,
                          b_st, A, B, snap)
        b1 = B[0]
    vtop = _forces(u, v, closed, nb, n_chain_links, lkind, lk, lgam, lalp, clip, term, tk,
                   tgam, talp, toff, utop, b1, z1, inv_mass, fext, F, a, pw, max_overlap, epj,
                   epc)
    if nl > 0:
        count = _push(hist_t, hist_a, hist_b, cap, count, 0.0, F[nb], b1, z1, A, B, nl, zl,
                      fixed_base, b_st)
    med_work = 0.0
    diss_c = 0.0
    diss_w = 0.0
    iout = 0
    while iout < nout and t_out[iout] <= 0.0:
        _record(iout, 0.0, u, v, F, utop, u, v, F, utop, rec_bodies, rec_links, imed, nb, term,
                u_out, v_out, f_out, top_out)
        _energies(0.0, u, v, utop, u, v, utop, nb, n_body_chain, lkind, lk, term, tk, mass, fext,
                  e_out[iout])
        if nep > 0:
            _ep_energy_fix(u, utop, nb, n_chain_links, term, epj, epc, max_overlap, e_out[iout])
        iout += 1

    t = 0.0
    steps = 0
    events = 0
    nbp_hit = 0
    n_steps = int(math.ceil(t_end / dt - 1e-9))
    nc = n_chain_links
    last = nb - 1
    floor = 0.0 if clip else -np.inf
    lin_chain = lalp[1 if nc >= 1 else 0] == 0.0
    plk = np.zeros(nb + 4)  # scratch: dashpot power of each chain link
    nbc = min(n_body_chain, nb)
    # record="all": bodies 0, 1, ... and links 1, 2, ... (plain copies, no gathers)
    nrb = rec_bodies.shape[0]
    nrl = rec_links.shape[0]
    rec_all = nrb <= nb and nrl <= nb
    for cc in range(nrb):
        rec_all = rec_all and rec_bodies[cc] == cc
    for cc in range(nrl):
        rec_all = rec_all and rec_links[cc] == cc + 1
    nesc = 4 * ((max(nbc, nc + 1) + 3) // 4)
    esc = np.zeros((3, nesc))  # scratch: kinetic, gravity and contact energy terms (0 padded)
    status = L.STATUS_OK
    tiny = 1e-12 * dt
    for step in range(n_steps):
        t_target = t_end if step == n_steps - 1 else min((step + 1) * dt, t_end)
        n_ev = 0
        while t < t_target:
            hs = t_target - t
            at_bp = False
            tb = np.inf
            if nl > 0:
                if bp_next <= t + snap:  # (a record's breakpoint at a step's end)
                    at_bp = True
                    hs = 0.0
                elif bq_next < np.inf:
                    tb = bq_next
                    if tb <= t + tiny:
                        at_bp = True
                        hs = 0.0
                    elif tb < t + hs:
                        hs = tb - t
                        at_bp = True
            # Verlet position predictor; look for contact state changes within hs
            s = hs
            iev = -1
            if hs > 0.0:
                for i in range(nb):
                    un[i] = u[i] + hs * (v[i] + 0.5 * hs * a[i])
                    vp[i] = v[i] + hs * a[i]
                utop_n = utop + hs * (vtop + 0.5 * hs * atop)
                # branch-free screen: does any contact change its state within hs?
                nchg = 0
                for j in range(1, nb):
                    dn = un[j - 1] - un[j]
                    x = -dn if closed[j] else dn
                    if is_hertz[j] and x > GAP_EPS:
                        nchg += 1
                if is_hertz[nb]:
                    dn = un[nb - 1] - (utop_n if term == TERM_DALEMBERT else 0.0)
                    x = -dn if closed[nb] else dn
                    if x > GAP_EPS:
                        nchg += 1
                for j in range(1, nb + 1 if nchg > 0 else 1):
                    if not is_hertz[j]:
                        continue
                    if j < nb:
                        dn = un[j - 1] - un[j]
                    else:
                        dn = un[nb - 1] - (utop_n if term == TERM_DALEMBERT else 0.0)
                    if (dn > GAP_EPS) if not closed[j] else (dn < -GAP_EPS):
                        if j < nb:
                            c0 = u[j - 1] - u[j]
                            c1 = v[j - 1] - v[j]
                            c2 = 0.5 * (a[j - 1] - a[j])
                        elif term == TERM_DALEMBERT:
                            c0 = u[nb - 1] - utop
                            c1 = v[nb - 1] - vtop
                            c2 = 0.5 * (a[nb - 1] - atop)
                        else:
                            c0 = u[nb - 1]
                            c1 = v[nb - 1]
                            c2 = 0.5 * a[nb - 1]
                        if (c0 > 0.0) != closed[j] and c0 != 0.0:
                            r = 0.0
                        else:
                            r = _first_root(c0, c1, c2, s)
                        if r < s or iev < 0:
                            s = r
                            iev = j
            if iev >= 0:
                at_bp = False
            if s > tiny:
                if iev < 0 and not at_bp:
                    tn = t_target
                elif iev < 0:
                    tn = tb
                else:
                    tn = t + s
                    for i in range(nb):
                        un[i] = u[i] + s * (v[i] + 0.5 * s * a[i])
                        vp[i] = v[i] + s * a[i]
                    utop_n = utop + s * (vtop + 0.5 * s * atop)
                b1 = 0.0
                k_in = count  # the records of breakpoints inside the step: count - k_in of them
                if nl > 0:
                    while bp_next < tn - snap:
                        # a jump that does not reach the chain (an interface's or the base's
                        # arrival, or one at the top below top_tol) does not end the step: its
                        # left and right records (the top force there: below) are written inside
                        tbi = bp_next
                        bp_next, bq_next = _q_pop(bpq, qh, qt, nl, tbi + snap)
                        for right in (False, True):
                            if not _delayed(hist_t, hist_a, hist_b, cap, count, ptr, tbi, right,
                                            nl, tau, a_st, b_st, A, B, snap):
                                stats[L.HISTORY_OVERFLOW] = 1.0
                            count = _push(hist_t, hist_a, hist_b, cap, count, tbi, 0.0, B[0], z1,
                                          A, B, nl, zl, fixed_base, b_st)
                        bp_next, bq_next = _track(hist_a, hist_b, cap, count, tbi, nl, tau,
                                                  jump_tol, top_tol, t_end, bpq, qh, qt, bp_next,
                                                  bq_next, stats)
                    if not _delayed(hist_t, hist_a, hist_b, cap, count, ptr, tn, False, nl, tau,
                                    a_st, b_st, A, B, snap):
                        stats[L.HISTORY_OVERFLOW] = 1.0
                    b1 = B[0]
                # _forces(un, vp, ...) written out: an inlined call with array arguments costs
                # an atomic incref and decref per array and call (measured with its 15 arrays:
                # a third of the step; see _forces). Kept as the one justified copy in solver/
                p_chain = 0.0
                p_wall = 0.0
                p_med = 0.0
                Fn[0] = 0.0
                if lin_chain:
                    for j in range(1, nc + 1):
                        dj = un[j - 1] - un[j]
                        max_overlap[j] = max(max_overlap[j], dj)
                        dpj = max(dj, 0.0)
                        fej = lk[j] * dpj * math.sqrt(dpj)
                        ddj = vp[j - 1] - vp[j]
                        cj = 1.0 if closed[j] else 0.0
                        fj = cj * max(fej + lgam[j] * ddj, floor)
                        plk[j] = (fj - cj * fej) * ddj
                        Fn[j] = fj
                    p_chain = _sum_links(plk, nc)
                else:
                    for j in range(1, nc + 1):
                        dj = un[j - 1] - un[j]
                        max_overlap[j] = max(max_overlap[j], dj)
                        if closed[j]:
                            ddj = vp[j - 1] - vp[j]
                            fj, fej = _hertz(lk[j], lgam[j], lalp[j], clip, dj, ddj)
                            p_chain += (fj - fej) * ddj
                            Fn[j] = fj
                        else:
                            Fn[j] = 0.0
                for j in range(nc + 1, nb):
                    dj = un[j - 1] - un[j]
                    if lkind[j] == HERTZ:
                        max_overlap[j] = max(max_overlap[j], dj)
                        if closed[j]:
                            ddj = vp[j - 1] - vp[j]
                            fj, fej = _hertz(lk[j], lgam[j], lalp[j], clip, dj, ddj)
                            p_wall += (fj - fej) * ddj
                            Fn[j] = fj
                        else:
                            Fn[j] = 0.0
                    else:
                        Fn[j] = lk[j] * dj + lgam[j] * (vp[j - 1] - vp[j])
                for q in range(nep):  # elastic-plastic links (no dashpot: no power)
                    j = epj[q]
                    if j < nb and closed[j]:
                        Fn[j] = _ep_force(un[j - 1] - un[j], max_overlap[j], epc, j)
                vtop_n = 0.0
                Fn[nb] = 0.0
                if term == TERM_WALL:
                    dj = un[last]
                    if dj > max_overlap[nb]:
                        max_overlap[nb] = dj
                    if closed[nb] and tep:
                        Fn[nb] = _ep_force(dj, max_overlap[nb], epc, nb)
                    elif closed[nb]:
                        fj, fej = _hertz(tk, tgam, talp, clip, dj, vp[last])
                        p_wall += (fj - fej) * vp[last]
                        Fn[nb] = fj
                elif term == TERM_DALEMBERT:
                    vtop_n = 2.0 * b1
                    dj = un[last] - utop_n
                    if dj > max_overlap[nb]:
                        max_overlap[nb] = dj
                    if closed[nb] and tep:
                        fj = _ep_force(dj, max_overlap[nb], epc, nb)
                        vtop_n = 2.0 * b1 + fj / z1
                        p_med += fj * vtop_n
                        Fn[nb] = fj
                    elif closed[nb]:
                        vtop_n, fj = _dalembert_top(dj, vp[last], tk, tgam, talp, clip, b1, z1)
                        dpj = dj if dj > 0.0 else 0.0
                        fej = tk * dpj * math.sqrt(dpj)
                        p_wall += (fj - fej) * (vp[last] - vtop_n)
                        p_med += fj * vtop_n
                        Fn[nb] = fj
                elif term == TERM_SPRING:
                    Fn[nb] = tk * un[last] + tgam * vp[last]
                elif term == TERM_DASHPOT:
                    Fn[nb] = toff + tgam * vp[last]
                    p_med += Fn[nb] * vp[last]
                for i in range(nb):
                    an[i] = (Fn[i] - Fn[i + 1] + fext[i]) * inv_mass[i]
                pwn[0] = p_chain
                pwn[1] = p_wall
                pwn[2] = p_med
                vn_last = v[nb - 1] + 0.5 * s * (a[nb - 1] + an[nb - 1])
                if term == TERM_DALEMBERT and closed[nb] and not tep:
                    # the medium top's force with the corrected velocity, so that the wave
                    # history is the same whether or not the state is re-evaluated at tn
                    vtop_n, p_top = _dalembert_top(un[nb - 1] - utop_n, vn_last, tk, tgam,
                                                   talp, clip, b1, z1)
                    Fn[nb] = p_top
                utop_c = utop + 0.5 * s * (vtop + vtop_n)
                if term == TERM_DALEMBERT and s > 1e-6 * dt:
                    atop = (vtop_n - vtop) / s
                mw_old = med_work
                dc_old = diss_c
                dw_old = diss_w
                med_work += 0.5 * s * (pw[2] + pwn[2])
                diss_c += 0.5 * s * (pw[0] + pwn[0])
                diss_w += 0.5 * s * (pw[1] + pwn[1])
                if nl > 0:
                    for k in range(k_in, count):
                        # the top force at the inner records: the step's linear interpolant
                        jk = k & (cap - 1)
                        w = (hist_t[jk] - t) / (tn - t)
                        hist_a[jk, 0] += (F[nb] + w * (Fn[nb] - F[nb])) / z1
                    count = _push(hist_t, hist_a, hist_b, cap, count, tn, Fn[nb], b1, z1, A, B,
                                  nl, zl, fixed_base, b_st)
                if iout < nout and t_out[iout] <= tn:
                    # output samples in (t, tn]: linear interpolation between the step ends
                    for i in range(nb):
                        vn[i] = v[i] + 0.5 * s * (a[i] + an[i])
                    while iout < nout and t_out[iout] <= tn:
                        w = (t_out[iout] - t) / (tn - t)
                        # _record and _energies written out (see _forces above)
                        w0 = 1.0 - w
                        if rec_all:
                            for i in range(nrb):
                                u_out[iout, i] = w0 * u[i] + w * un[i]
                                v_out[iout, i] = w0 * v[i] + w * vn[i]
                            for cc in range(nrl):
                                f_out[iout, cc] = w0 * F[cc + 1] + w * Fn[cc + 1]
                        else:
                            for cc in range(nrb):
                                i = rec_bodies[cc]
                                u_out[iout, cc] = w0 * u[i] + w * un[i]
                                v_out[iout, cc] = w0 * v[i] + w * vn[i]
                            for cc in range(nrl):
                                j = rec_links[cc]
                                f_out[iout, cc] = w0 * F[j] + w * Fn[j]
                        if term == TERM_DALEMBERT:
                            top_out[iout, 0] = w0 * utop + w * utop_c
                        elif imed < nb:
                            top_out[iout, 0] = w0 * u[imed] + w * un[imed]
                        top_out[iout, 1] = w0 * F[imed] + w * Fn[imed]
                        # the chain's terms into scratch rows (vectorised loops), then summed
                        # with four partial sums each
                        for i in range(nbc):
                            vi = w0 * v[i] + w * vn[i]
                            esc[0, i] = 0.5 * mass[i] * vi * vi
                            esc[1, i] = fext[i] * (w0 * u[i] + w * un[i])
                        for j in range(1, nc + 1):  # Hertz; 0.0 for an open contact
                            dj = w0 * (u[j - 1] - u[j]) + w * (un[j - 1] - un[j])
                            dpj = max(dj, 0.0)
                            esc[2, j] = 0.4 * lk[j] * dpj * dpj * math.sqrt(dpj)
                        k0 = 0.0
                        k1 = 0.0
                        k2 = 0.0
                        k3 = 0.0
                        g0 = 0.0
                        g1 = 0.0
                        g2 = 0.0
                        g3 = 0.0
                        q0 = 0.0
                        q1 = 0.0
                        q2 = 0.0
                        q3 = 0.0
                        for i in range(0, nesc, 4):
                            k0 += esc[0, i]
                            k1 += esc[0, i + 1]
                            k2 += esc[0, i + 2]
                            k3 += esc[0, i + 3]
                            g0 += esc[1, i]
                            g1 += esc[1, i + 1]
                            g2 += esc[1, i + 2]
                            g3 += esc[1, i + 3]
                            q0 += esc[2, i]
                            q1 += esc[2, i + 1]
                            q2 += esc[2, i + 2]
                            q3 += esc[2, i + 3]
                        kin = (k0 + k1) + (k2 + k3)
                        grav = -((g0 + g1) + (g2 + g3))
                        pot = (q0 + q1) + (q2 + q3)
                        kin_med = 0.0
                        for i in range(nbc, nb):
                            vi = w0 * v[i] + w * vn[i]
                            kin_med += 0.5 * mass[i] * vi * vi
                            grav -= fext[i] * (w0 * u[i] + w * un[i])
                        pot_med = 0.0
                        for j in range(nc + 1, nb):
                            dj = w0 * (u[j - 1] - u[j]) + w * (un[j - 1] - un[j])
                            if lkind[j] == HERTZ:
                                if dj > 0.0:
                                    pot += 0.4 * lk[j] * dj * dj * math.sqrt(dj)
                            else:
                                pot_med += 0.5 * lk[j] * dj * dj
                        ul = w0 * u[last] + w * un[last]
                        if term == TERM_WALL or term == TERM_DALEMBERT:
                            dj = ul - (w0 * utop + w * utop_c if term == TERM_DALEMBERT else 0.0)
                            if dj > 0.0:
                                pot += 0.4 * tk * dj * dj * math.sqrt(dj)
                        elif term == TERM_SPRING:
                            pot_med += 0.5 * tk * ul * ul
                        wp_c = 0.0
                        wp_w = 0.0
                        for q in range(nep):
                            # elastic-plastic links: stored energy for Hertz's, plastic work (the
                            # history at the step's end: the balance keeps its O(dt^2))
                            j = epj[q]
                            if j < nb:
                                dj = w0 * (u[j - 1] - u[j]) + w * (un[j - 1] - un[j])
                            else:
                                dj = ul - (w0 * utop + w * utop_c if term == TERM_DALEMBERT
                                           else 0.0)
                            stj, hzj, wpj = _ep_energy(dj, max_overlap[j], epc, j)
                            pot += stj - hzj
                            if j <= nc:
                                wp_c += wpj
                            else:
                                wp_w += wpj
                        e_out[iout, 0] = kin
                        e_out[iout, 1] = pot
                        e_out[iout, 2] = grav
                        e_out[iout, 3] = kin_med + pot_med
                        e_out[iout, 3] += mw_old + w * (med_work - mw_old)
                        e_out[iout, 4] = dc_old + w * (diss_c - dc_old) + wp_c
                        e_out[iout, 5] = dw_old + w * (diss_w - dw_old) + wp_w
                        iout += 1
                    for i in range(nb):
                        u[i] = un[i]
                        v[i] = vn[i]
                        a[i] = an[i]
                else:
                    # accept (copies, not swaps: swapping arrays costs reference counting)
                    for i in range(nb):
                        u[i] = un[i]
                        v[i] = v[i] + 0.5 * s * (a[i] + an[i])
                        a[i] = an[i]
                for j in range(nb + 1):
                    F[j] = Fn[j]
                pw[0] = pwn[0]
                pw[1] = pwn[1]
                pw[2] = pwn[2]
                utop = utop_c
                vtop = vtop_n
                t = tn
                if not math.isfinite(F[nb] + u[nb - 1] + v[0] + a[nb - 1] + a[0]):
                    status = L.STATUS_NON_FINITE
                    break
            elif iev < 0 and not at_bp:
                t = t_target
            refresh = False
            if iev >= 0:
                closed[iev] = not closed[iev]
                events += 1
                n_ev += 1
                refresh = True
            elif at_bp:
                nbp_hit += 1
                refresh = True
            if refresh:
                b1 = 0.0
                if nl > 0:
                    # the right limit at t is recorded next: every breakpoint at t is met
                    if min(bp_next, bq_next) <= t + snap:
                        bp_next, bq_next = _q_pop(bpq, qh, qt, nl, t + snap)
                    _delayed(hist_t, hist_a, hist_b, cap, count, ptr, t, True, nl, tau, a_st,
                             b_st, A, B, snap)
                    b1 = B[0]
                vtop = _forces(u, v, closed, nb, n_chain_links, lkind, lk, lgam, lalp, clip,
                               term, tk, tgam, talp, toff, utop, b1, z1, inv_mass, fext, F, a, pw,
                               max_overlap, epj, epc)
                if nl > 0:
                    count = _push(hist_t, hist_a, hist_b, cap, count, t, F[nb], b1, z1, A, B, nl,
                                  zl, fixed_base, b_st)
                    # discontinuity tracking: a wave that jumped at t is looked up by layer i at
                    # t + tau_i, where it gets records again (and splits the step at the top)
                    bp_next, bq_next = _track(hist_a, hist_b, cap, count, t, nl, tau, jump_tol,
                                              top_tol, t_end, bpq, qh, qt, bp_next, bq_next,
                                              stats)
            if n_ev > MAX_EVENTS_PER_STEP:  # a chattering contact: fail rather than skip time
                stats[L.EVENT_OVERFLOW] = 1.0
                status = L.STATUS_CHATTER
                break
        if status != 0:
            break
        steps += 1
    # samples not reached (failure) stay NaN
    for k in range(iout, nout):
        for c in range(u_out.shape[1]):
            u_out[k, c] = np.nan
            v_out[k, c] = np.nan
        for c in range(f_out.shape[1]):
            f_out[k, c] = np.nan
        top_out[k, 0] = np.nan
        top_out[k, 1] = np.nan
        for c in range(N_ENERGY):
            e_out[k, c] = np.nan
    stats[L.STEPS] = steps
    stats[L.EVENTS] = events
    stats[L.BREAKPOINTS] = nbp_hit
    stats[L.STATUS] = status
    stats[L.T_STOP] = t
    if not def_ok:
        stats[L.HISTORY_OVERFLOW] = 1.0
    return Outputs(u_out, v_out, f_out, top_out, e_out, e_out, stats, max_overlap)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _q_pop(bpq, qh, qt, nl, x):
    """Drop the breakpoints up to x from every queue; returns the earliest left in the layers'
    queues and in the top's (inf: none)."""
    bp_next = np.inf
    for i in range(nl + 1):
        h = qh[i]
        n = qt[i]
        while h < n and bpq[i, h % BP_CAP] <= x:
            h += 1
        qh[i] = h
        y = bpq[i, h % BP_CAP] if h < n else np.inf
        if i < nl:
            bp_next = min(bp_next, y)
        else:
            return bp_next, y
    return bp_next, np.inf


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _q_add(bpq, qh, qt, i, tb, tol, stats):
    """Append breakpoint tb (not before the queue's last) to queue i unless it is within tol of
    the last; a full queue drops it and sets stats' flag (the jump is then not tracked)."""
    n = qt[i]
    if n > qh[i] and bpq[i, (n - 1) % BP_CAP] >= tb - tol:
        return
    if n - qh[i] >= BP_CAP:
        stats[L.BREAKPOINTS_DROPPED] = 1.0
        return
    bpq[i, n % BP_CAP] = tb
    qt[i] = n + 1


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _track(hist_a, hist_b, cap, count, t, nl, tau, jump_tol, top_tol, t_end, bpq, qh, qt,
           bp_next, bq_next, stats):
    """Breakpoints t + tau_i for every layer i whose waves jump between the last two records (the
    right and the left limit at t): into queue i above jump_tol, and into the top's (queue nl)
    too for an up-going jump of the first layer above top_tol (it reaches the top). t does not
    decrease from call to call (the records' order), so the queues stay sorted. Returns the
    updated (bp_next, bq_next)."""
    j1 = (count - 1) & (cap - 1)
    j0 = (count - 2) & (cap - 1)
    tol = 1e-12 * t_end
    for i in range(nl):
        tb = t + tau[i]
        if tb > t_end:
            continue
        jb = abs(hist_b[j1, i] - hist_b[j0, i])
        if max(abs(hist_a[j1, i] - hist_a[j0, i]), jb) > jump_tol:
            _q_add(bpq, qh, qt, i, tb, tol, stats)
            bp_next = min(bp_next, tb)
            if i == 0 and jb > top_tol:
                _q_add(bpq, qh, qt, nl, tb, tol, stats)
                bq_next = min(bq_next, tb)
    return bp_next, bq_next


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _push(hist_t, hist_a, hist_b, cap, count, tq, p, b1, z1, A, B, nl, zl, fixed_base, b_st):
    """Append the wave state at tq (given the top force p and the delayed values A, B); cap, the
    ring's size, is a power of two."""
    j = count & (cap - 1)
    hist_t[j] = tq
    hist_a[j, 0] = b1 + p / z1
    for i in range(nl - 1):
        alpha = A[i]
        beta = B[i + 1]
        zi = zl[i]
        zj = zl[i + 1]
        an = (2.0 * zi * alpha + (zj - zi) * beta) / (zi + zj)
        hist_a[j, i + 1] = an
        hist_b[j, i] = an + beta - alpha
    if fixed_base:
        hist_b[j, nl - 1] = -A[nl - 1]
    else:
        hist_b[j, nl - 1] = b_st[nl - 1]
    return count + 1


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _record(k, w, u0, v0, f0, top0, u1, v1, f1, top1, rec_bodies, rec_links, imed, nb, term,
            u_out, v_out, f_out, top_out):
    w0 = 1.0 - w
    for c in range(rec_bodies.shape[0]):
        i = rec_bodies[c]
        u_out[k, c] = w0 * u0[i] + w * u1[i]
        v_out[k, c] = w0 * v0[i] + w * v1[i]
    for c in range(rec_links.shape[0]):
        j = rec_links[c]
        f_out[k, c] = w0 * f0[j] + w * f1[j]
    if term == TERM_DALEMBERT:
        top_out[k, 0] = w0 * top0 + w * top1
    elif imed < nb:
        top_out[k, 0] = w0 * u0[imed] + w * u1[imed]
    top_out[k, 1] = w0 * f0[imed] + w * f1[imed]


# the constants of granwave.core.layout and the records are compiled in: a change there recompiles
tie_caches(globals(), L, records)
