"""Long chains: a fused single-pass velocity-Verlet kernel for assemblies without force jumps.

:func:`integrate_fused` integrates the same scheme as :func:`granwave.solver.kernels.integrate`
(velocity Verlet, the predicted velocity ``v + dt a`` in the velocity-dependent forces) for the
assemblies where no contact force can jump (:func:`qualifies`): every link Hertz with no dashpot,
or with a dashpot whose force vanishes with the overlap (Kuwabara-Kono, Hunt-Crossley: exponent >
0); a wall or a free end; no elastic-plastic link; gravity and external forces allowed. There the
elastic kink of delta^(3/2) at zero overlap is C1 and needs no event, so one pass over the bodies
per step does the position update, the contact force, the acceleration and the velocity update
in place, and keeps the running maxima of the overlaps (``max_overlap``, read by
:mod:`granwave.yielding`). The energies are summed only at the output samples (on the state
interpolated between the step ends, as the event kernel does), and the forces only of the
recorded links, so the results have the form of :class:`granwave.solver.methods.KernelResult`.

A step with no contact event takes the same arithmetic as the event kernel: a run where no
contact opens or closes is reproduced to the last bit (``tests/test_long_chain.py``); where
contacts open and close, the event kernel splits the step at each of them and the two differ by
the scheme's truncation error (they converge to each other as dt^2).

Measured (``benchmarks/bench_long_chain.py``, 1 thread, undamped chain on a wall, touching start,
this 2-core machine at load 0.2-0.5; median of 3, interleaved), ns per bead-step with a sample
every 0.5 us (2.9 steps; each sample sums the energies over the chain) / the event kernel / the
fused kernel with a sample every ~300 steps (the steps alone): 10^3 beads 1.98 / 3.93 / 1.04,
10^4 1.78 / 3.85 / 0.77, 10^5 2.62 / 10.16 / 1.19, 10^6 4.69 / 23.06 / 1.93 (peak RSS 598 MB);
see ``docs/performance.md``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from granwave.solver import _layout as L
from granwave.solver import kernels as K

FASTMATH = False
#: the Verlet method takes the fused kernel from this many bodies on: undamped chains on a wall,
#: kernel time of the event kernel / the fused one (median of 5, interleaved): 0.5 (21 bodies),
#: 0.8 (101), 1.3 (301), 1.7 (601), 1.9 (1,001), 2.0 (2,001); below it the fused kernel's
#: per-step costs (its calls, the recorded links' forces) outweigh the event kernel's passes
MIN_BODIES = 500
#: up to this many bodies a sample step sums the energies in its own loops, on data in cache
#: (L2: 2 MiB here); above it the state at the step's start is copied, the plain pass runs and
#: one loop sums the energies (fewer sweeps over memory: 2.5 against 2.7 ns per bead-step at
#: 10^5 beads, 2.7 against 3.0 at 3 x 10^5; 1.8-2.0 against 1.74 at 10^4)
CACHE_BODIES = 16384


def qualifies(asm) -> bool:
    """Whether no contact force of ``asm`` can jump, so that the fused kernel integrates it
    without events (see the module docstring).

    Parameters
    ----------
    asm : granwave.solver.assembly.Assembly
        The assembled run.

    Returns
    -------
    bool
        True for a chain of Hertz contacts on a wall or with a free end, every link without a
        dashpot or with one of exponent > 0, no elastic-plastic link.
    """
    if asm.term not in (K.TERM_WALL, K.TERM_NONE) or asm.n_layers or asm.plastic:
        return False
    nb = asm.n_bodies
    if nb != asm.n_beads + 1 or nb < 2:
        return False
    lkind, lgam, lalp = asm.lkind[1:nb], asm.lgam[1:nb], asm.lalp[1:nb]
    if np.any(lkind != K.HERTZ) or np.any((lgam != 0.0) & ~(lalp > 0.0)):
        return False
    if asm.term == K.TERM_WALL and asm.tgam != 0.0 and not asm.talp > 0.0:
        return False
    return True


def routed(asm) -> bool:
    """Whether the Verlet method integrates ``asm`` with :func:`integrate_fused`: it qualifies
    and has at least :data:`MIN_BODIES` bodies."""
    return asm.n_bodies >= MIN_BODIES and qualifies(asm)


@njit(cache=True, fastmath=FASTMATH)
def _pass_elastic(u, v, a, inv_mass, fext, lk, mo, nb, s, term, tk):  # pragma: no cover - numba
    """One Verlet step of the undamped chain in place; returns the terminal force."""
    h = 0.5 * s
    ui = u[0] + s * (v[0] + h * a[0])
    u[0] = ui
    fprev = 0.0
    for i in range(nb - 1):
        j = i + 1
        uj = u[j] + s * (v[j] + h * a[j])
        u[j] = uj
        d = ui - uj
        mo[j] = max(mo[j], d)
        dp = max(d, 0.0)
        f = lk[j] * dp * math.sqrt(dp)
        an = (fprev - f + fext[i]) * inv_mass[i]
        v[i] = v[i] + h * (a[i] + an)
        a[i] = an
        fprev = f
        ui = uj
    last = nb - 1
    fl = 0.0
    if term == K.TERM_WALL:
        if ui > mo[nb]:
            mo[nb] = ui
        dp = max(ui, 0.0)
        fl = tk * dp * math.sqrt(dp)
    an = (fprev - fl + fext[last]) * inv_mass[last]
    v[last] = v[last] + h * (a[last] + an)
    a[last] = an
    return fl


@njit(cache=True, fastmath=FASTMATH)
def _pass_uniform(u, v, a, m0, m1, k1, kc, mo, nb, s, term, tk):  # pragma: no cover - numba
    """:func:`_pass_elastic` (the same arithmetic) for a uniform chain without external forces:
    1/mass m0 of the striker and m1 of every bead, Hertz prefactor k1 of the striker's contact and
    kc of every other (fewer arrays to stream: memory bound from ~10^5 beads)."""
    h = 0.5 * s
    ui = u[0] + s * (v[0] + h * a[0])
    u[0] = ui
    # the striker and its contact
    uj = u[1] + s * (v[1] + h * a[1])
    u[1] = uj
    d = ui - uj
    mo[1] = max(mo[1], d)
    dp = max(d, 0.0)
    f = k1 * dp * math.sqrt(dp)
    an = (0.0 - f + 0.0) * m0
    v[0] = v[0] + h * (a[0] + an)
    a[0] = an
    fprev = f
    ui = uj
    for i in range(1, nb - 1):
        j = i + 1
        uj = u[j] + s * (v[j] + h * a[j])
        u[j] = uj
        d = ui - uj
        mo[j] = max(mo[j], d)
        dp = max(d, 0.0)
        f = kc * dp * math.sqrt(dp)
        an = (fprev - f + 0.0) * m1
        v[i] = v[i] + h * (a[i] + an)
        a[i] = an
        fprev = f
        ui = uj
    last = nb - 1
    fl = 0.0
    if term == K.TERM_WALL:
        if ui > mo[nb]:
            mo[nb] = ui
        dp = max(ui, 0.0)
        fl = tk * dp * math.sqrt(dp)
    an = (fprev - fl + 0.0) * m1
    v[last] = v[last] + h * (a[last] + an)
    a[last] = an
    return fl


@njit(cache=True, fastmath=FASTMATH)
def _pass_damped(u, v, a, inv_mass, fext, lk, lgam, lalp, clip, mo, nb, s, term, tk, tgam, talp,
                 pw):  # pragma: no cover - numba
    """One Verlet step in place with dashpots of exponent > 0 (or none) on the predicted
    velocities; pw[0], pw[1] get the dashpot power of the chain and of the wall contact; returns
    the terminal force."""
    h = 0.5 * s
    ui = u[0] + s * (v[0] + h * a[0])
    vpi = v[0] + s * a[0]
    u[0] = ui
    fprev = 0.0
    p_chain = 0.0
    for i in range(nb - 1):
        j = i + 1
        uj = u[j] + s * (v[j] + h * a[j])
        vpj = v[j] + s * a[j]
        u[j] = uj
        d = ui - uj
        mo[j] = max(mo[j], d)
        dd = vpi - vpj
        f, fe = K._hertz(lk[j], lgam[j], lalp[j], clip, d, dd)
        p_chain += (f - fe) * dd
        an = (fprev - f + fext[i]) * inv_mass[i]
        v[i] = v[i] + h * (a[i] + an)
        a[i] = an
        fprev = f
        ui = uj
        vpi = vpj
    last = nb - 1
    fl = 0.0
    p_wall = 0.0
    if term == K.TERM_WALL:
        if ui > mo[nb]:
            mo[nb] = ui
        fl, fe = K._hertz(tk, tgam, talp, clip, ui, vpi)
        p_wall += (fl - fe) * vpi
    an = (fprev - fl + fext[last]) * inv_mass[last]
    v[last] = v[last] + h * (a[last] + an)
    a[last] = an
    pw[0] = p_chain
    pw[1] = p_wall
    pw[2] = 0.0
    return fl


@njit(cache=True, fastmath=FASTMATH)
def _pass_sample(u, v, a, inv_mass, mass, fext, lk, lgam, lalp, clip, mo, nb, s, term, tk, tgam,
                 talp, pw, w, lanes):  # pragma: no cover - numba
    """:func:`_pass_damped` (the same arithmetic) that also sums the energies of the state at
    weight w between the step ends: kinetic, gravity and contact terms into lanes[0..2, i % 4]
    (the event kernel's four partial sums, in its order: four rotating accumulators, element i
    added to the first, then the four rotated), the wall's contact energy returned with the
    terminal force."""
    h = 0.5 * s
    w0 = 1.0 - w
    k0 = k1 = k2 = k3 = 0.0  # kinetic, lane of the current body first
    g0 = g1 = g2 = g3 = 0.0  # gravity
    q0 = q1 = q2 = q3 = 0.0  # contact, lane of the current link (j = i + 1) first
    uoi = u[0]
    voi = v[0]
    ui = uoi + s * (voi + h * a[0])
    vpi = voi + s * a[0]
    u[0] = ui
    fprev = 0.0
    p_chain = 0.0
    for i in range(nb - 1):
        j = i + 1
        uoj = u[j]
        voj = v[j]
        uj = uoj + s * (voj + h * a[j])
        vpj = voj + s * a[j]
        u[j] = uj
        d = ui - uj
        mo[j] = max(mo[j], d)
        dd = vpi - vpj
        f, fe = K._hertz(lk[j], lgam[j], lalp[j], clip, d, dd)
        p_chain += (f - fe) * dd
        an = (fprev - f + fext[i]) * inv_mass[i]
        vn = voi + h * (a[i] + an)
        v[i] = vn
        a[i] = an
        vw = w0 * voi + w * vn
        k0, k1, k2, k3 = k1, k2, k3, k0 + 0.5 * mass[i] * vw * vw
        g0, g1, g2, g3 = g1, g2, g3, g0 + fext[i] * (w0 * uoi + w * ui)
        dw = w0 * (uoi - uoj) + w * (ui - uj)
        dpw = max(dw, 0.0)
        q0, q1, q2, q3 = q1, q2, q3, q0 + 0.4 * lk[j] * dpw * dpw * math.sqrt(dpw)
        fprev = f
        ui = uj
        uoi = uoj
        voi = voj
        vpi = vpj
    last = nb - 1
    fl = 0.0
    p_wall = 0.0
    e_wall = 0.0
    if term == K.TERM_WALL:
        if ui > mo[nb]:
            mo[nb] = ui
        fl, fe = K._hertz(tk, tgam, talp, clip, ui, vpi)
        p_wall += (fl - fe) * vpi
        dw = w0 * uoi + w * ui
        if dw > 0.0:
            e_wall = 0.4 * tk * dw * dw * math.sqrt(dw)
    an = (fprev - fl + fext[last]) * inv_mass[last]
    vn = voi + h * (a[last] + an)
    v[last] = vn
    a[last] = an
    vw = w0 * voi + w * vn
    k0, k1, k2, k3 = k1, k2, k3, k0 + 0.5 * mass[last] * vw * vw
    g0, g1, g2, g3 = g1, g2, g3, g0 + fext[last] * (w0 * uoi + w * ui)
    # un-rotate: after nb bodies, accumulator p holds lane (nb + p) % 4; after the links
    # 1..nb-1 (the contact lanes started at link 1), lane (nb + p) % 4 as well
    for p in range(4):
        r = (nb + p) & 3
        lanes[0, r] = k0 if p == 0 else (k1 if p == 1 else (k2 if p == 2 else k3))
        lanes[1, r] = g0 if p == 0 else (g1 if p == 1 else (g2 if p == 2 else g3))
        lanes[2, r] = q0 if p == 0 else (q1 if p == 1 else (q2 if p == 2 else q3))
    pw[0] = p_chain
    pw[1] = p_wall
    pw[2] = 0.0
    return fl, e_wall


@njit(cache=True, fastmath=FASTMATH)
def _pass_sample_elastic(u, v, a, inv_mass, mass, fext, lk, mo, nb, s, term, tk, w, esc, un,
                         fn):  # pragma: no cover - numba
    """:func:`_pass_elastic` (the same arithmetic per element) that also writes the energy
    terms of the state at weight w between the step ends into esc (kinetic, gravity, contact:
    the event kernel's scratch rows, summed by :func:`_sum_lanes`), as three loops without
    loop-carried values (they vectorise; un, fn: scratch); returns the terminal force and the
    wall's contact energy."""
    h = 0.5 * s
    w0 = 1.0 - w
    for i in range(nb):
        un[i] = u[i] + s * (v[i] + h * a[i])
    fn[0] = 0.0
    for j in range(1, nb):
        d = un[j - 1] - un[j]
        mo[j] = max(mo[j], d)
        dp = max(d, 0.0)
        fn[j] = lk[j] * dp * math.sqrt(dp)
    e2 = esc[2]
    for j in range(1, nb):
        dw = w0 * (u[j - 1] - u[j]) + w * (un[j - 1] - un[j])
        dpw = max(dw, 0.0)
        e2[j] = 0.4 * lk[j] * dpw * dpw * math.sqrt(dpw)
    last = nb - 1
    fl = 0.0
    e_wall = 0.0
    ul = un[last]
    if term == K.TERM_WALL:
        if ul > mo[nb]:
            mo[nb] = ul
        dp = max(ul, 0.0)
        fl = tk * dp * math.sqrt(dp)
        dw = w0 * u[last] + w * ul
        if dw > 0.0:
            e_wall = 0.4 * tk * dw * dw * math.sqrt(dw)
    fn[nb] = fl
    e0 = esc[0]
    e1 = esc[1]
    for i in range(nb):
        e1[i] = fext[i] * (w0 * u[i] + w * un[i])
        u[i] = un[i]
    for i in range(nb):
        an = (fn[i] - fn[i + 1] + fext[i]) * inv_mass[i]
        fn[i] = v[i] + h * (a[i] + an)  # (the new velocity; fn[i] is not read again)
        a[i] = an
    for i in range(nb):
        vw = w0 * v[i] + w * fn[i]
        e0[i] = 0.5 * mass[i] * vw * vw
        v[i] = fn[i]
    return fl, e_wall


@njit(cache=True, fastmath=FASTMATH)
def _energies_between(uo, vo, u, v, mass, fext, lk, nb, w, term, tk,
                      lanes):  # pragma: no cover - numba
    """The energy terms of the state at weight w between the step ends (uo, vo) and (u, v),
    summed in the event kernel's four partial sums (element i in lane i % 4, in order) into
    lanes[0..2] (kinetic, gravity, contact of the links 1..nb-1) in one loop over chunks of
    four; returns the wall's contact energy."""
    w0 = 1.0 - w
    k0 = k1 = k2 = k3 = 0.0
    g0 = g1 = g2 = g3 = 0.0
    q0 = q1 = q2 = q3 = 0.0
    n4 = nb // 4
    for c in range(n4):
        i = 4 * c
        im = i - 1 if i > 0 else 0  # (link 0 does not exist: its term is 0, as in the kernel)
        x0 = w0 * vo[i] + w * v[i]
        x1 = w0 * vo[i + 1] + w * v[i + 1]
        x2 = w0 * vo[i + 2] + w * v[i + 2]
        x3 = w0 * vo[i + 3] + w * v[i + 3]
        k0 += 0.5 * mass[i] * x0 * x0
        k1 += 0.5 * mass[i + 1] * x1 * x1
        k2 += 0.5 * mass[i + 2] * x2 * x2
        k3 += 0.5 * mass[i + 3] * x3 * x3
        y0 = w0 * uo[i] + w * u[i]
        y1 = w0 * uo[i + 1] + w * u[i + 1]
        y2 = w0 * uo[i + 2] + w * u[i + 2]
        y3 = w0 * uo[i + 3] + w * u[i + 3]
        g0 += fext[i] * y0
        g1 += fext[i + 1] * y1
        g2 += fext[i + 2] * y2
        g3 += fext[i + 3] * y3
        d0 = w0 * (uo[im] - uo[i]) + w * (u[im] - u[i])
        d0 = max(d0, 0.0)
        q0 += 0.4 * lk[i] * d0 * d0 * math.sqrt(d0)
        d1 = w0 * (uo[i] - uo[i + 1]) + w * (u[i] - u[i + 1])
        d2 = w0 * (uo[i + 1] - uo[i + 2]) + w * (u[i + 1] - u[i + 2])
        d3 = w0 * (uo[i + 2] - uo[i + 3]) + w * (u[i + 2] - u[i + 3])
        d1 = max(d1, 0.0)
        d2 = max(d2, 0.0)
        d3 = max(d3, 0.0)
        q1 += 0.4 * lk[i + 1] * d1 * d1 * math.sqrt(d1)
        q2 += 0.4 * lk[i + 2] * d2 * d2 * math.sqrt(d2)
        q3 += 0.4 * lk[i + 3] * d3 * d3 * math.sqrt(d3)
    for i in range(4 * n4, nb):  # the last partial chunk (the kernel's zero padding adds 0)
        x = w0 * vo[i] + w * v[i]
        y = w0 * uo[i] + w * u[i]
        ke = 0.5 * mass[i] * x * x
        ge = fext[i] * y
        pe = 0.0
        if i > 0:
            d = w0 * (uo[i - 1] - uo[i]) + w * (u[i - 1] - u[i])
            d = max(d, 0.0)
            pe = 0.4 * lk[i] * d * d * math.sqrt(d)
        r = i & 3
        if r == 0:
            k0 += ke
            g0 += ge
            q0 += pe
        elif r == 1:
            k1 += ke
            g1 += ge
            q1 += pe
        elif r == 2:
            k2 += ke
            g2 += ge
            q2 += pe
        else:
            k3 += ke
            g3 += ge
            q3 += pe
    lanes[0, 0] = k0
    lanes[0, 1] = k1
    lanes[0, 2] = k2
    lanes[0, 3] = k3
    lanes[1, 0] = g0
    lanes[1, 1] = g1
    lanes[1, 2] = g2
    lanes[1, 3] = g3
    lanes[2, 0] = q0
    lanes[2, 1] = q1
    lanes[2, 2] = q2
    lanes[2, 3] = q3
    e_wall = 0.0
    if term == K.TERM_WALL:
        d = w0 * uo[nb - 1] + w * u[nb - 1]
        if d > 0.0:
            e_wall = 0.4 * tk * d * d * math.sqrt(d)
    return e_wall


@njit(cache=True, fastmath=FASTMATH)
def _sum_lanes(esc, lanes):  # pragma: no cover - numba
    """The event kernel's four partial sums of the scratch rows esc (zero padded) into lanes."""
    k0 = k1 = k2 = k3 = 0.0
    g0 = g1 = g2 = g3 = 0.0
    q0 = q1 = q2 = q3 = 0.0
    for i in range(0, esc.shape[1], 4):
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
    lanes[0, 0] = k0
    lanes[0, 1] = k1
    lanes[0, 2] = k2
    lanes[0, 3] = k3
    lanes[1, 0] = g0
    lanes[1, 1] = g1
    lanes[1, 2] = g2
    lanes[1, 3] = g3
    lanes[2, 0] = q0
    lanes[2, 1] = q1
    lanes[2, 2] = q2
    lanes[2, 3] = q3


@njit(cache=True, fastmath=FASTMATH)
def _sample_lanes(iout, w, ruo, rvo, u, v, fo, fn, rec_bodies, nrl, lanes, e_wall, term,
                  diss_c0, diss_c, diss_w0, diss_w, u_out, v_out, f_out, top_out,
                  e_out):  # pragma: no cover - numba
    """Output sample ``iout`` from :func:`_pass_sample` (ruo, rvo: the recorded bodies at the
    step's start). Returns whether the energies are finite."""
    w0 = 1.0 - w
    for c in range(rec_bodies.shape[0]):
        i = rec_bodies[c]
        u_out[iout, c] = w0 * ruo[c] + w * u[i]
        v_out[iout, c] = w0 * rvo[c] + w * v[i]
    for c in range(nrl):
        f_out[iout, c] = w0 * fo[c] + w * fn[c]
    cm = fo.shape[0] - 1
    top_out[iout, 0] = 0.0
    top_out[iout, 1] = w0 * fo[cm] + w * fn[cm]
    kin = (lanes[0, 0] + lanes[0, 1]) + (lanes[0, 2] + lanes[0, 3])
    grav = -((lanes[1, 0] + lanes[1, 1]) + (lanes[1, 2] + lanes[1, 3]))
    pot = (lanes[2, 0] + lanes[2, 1]) + (lanes[2, 2] + lanes[2, 3])
    if term == K.TERM_WALL and e_wall > 0.0:
        pot += e_wall
    e_out[iout, 0] = kin
    e_out[iout, 1] = pot
    e_out[iout, 2] = grav
    e_out[iout, 3] = 0.0
    e_out[iout, 4] = diss_c0 + w * (diss_c - diss_c0) + 0.0
    e_out[iout, 5] = diss_w0 + w * (diss_w - diss_w0) + 0.0
    return math.isfinite(kin + pot + grav + e_out[iout, 4] + e_out[iout, 5])


@njit(cache=True, fastmath=FASTMATH)
def _tracked_forces(u, v, a, s, tlink, dd, nb, lk, lgam, lalp, clip, term, tk, tgam, talp,
                    out, before):  # pragma: no cover - numba
    """The forces of the tracked links: ``before`` the pass, their predicted velocity
    differences into dd; after it, their forces (the pass's own arithmetic) into out."""
    for c in range(tlink.shape[0]):
        j = tlink[c]
        if before:
            if j < nb:
                dd[c] = (v[j - 1] + s * a[j - 1]) - (v[j] + s * a[j])
            else:
                dd[c] = v[nb - 1] + s * a[nb - 1]
        elif j < nb:
            out[c] = K._hertz(lk[j], lgam[j], lalp[j], clip, u[j - 1] - u[j], dd[c])[0]
        elif term == K.TERM_WALL:
            out[c] = K._hertz(tk, tgam, talp, clip, u[nb - 1], dd[c])[0]
        else:
            out[c] = 0.0


@njit(cache=True, fastmath=FASTMATH)
def integrate_fused(mass, fext, u0, v0, lkind, lk, lgam, lalp, clip, term, tk, tgam, talp, dt,
                    t_end, t_out, rec_bodies, rec_links):  # pragma: no cover - numba
    """Integrate from t = 0 to t_end with one fused pass per step; sample at the times t_out.

    The arguments are those of :func:`granwave.solver.kernels.integrate` of the same name (see
    :func:`qualifies` for the assemblies it takes). Returns (u_out, v_out, f_out, top_out, e_out,
    stats, max_overlap) as that kernel does (no events: stats' event count is 0). A non-finite
    state stops the run with status :data:`granwave.solver._layout.STATUS_NON_FINITE` (checked at
    every step end and in the energies of every sample); samples not reached stay NaN.
    """
    nb = mass.shape[0]
    nout = t_out.shape[0]
    nrb = rec_bodies.shape[0]
    nrl = rec_links.shape[0]
    u_out = np.zeros((nout, nrb))
    v_out = np.zeros((nout, nrb))
    f_out = np.zeros((nout, nrl))
    top_out = np.zeros((nout, 2))
    e_out = np.zeros((nout, K.N_ENERGY))
    stats = np.zeros(L.N_STATS)
    max_overlap = np.zeros(nb + 1)
    inv_mass = 1.0 / mass
    # the tracked links: the recorded ones, then the terminal one (the medium force)
    tlink = np.empty(nrl + 1, dtype=np.int64)
    for c in range(nrl):
        tlink[c] = rec_links[c]
    tlink[nrl] = nb
    ntl = nrl + 1
    f_old = np.zeros(ntl)
    f_new = np.zeros(ntl)
    dd = np.zeros(ntl)

    u = u0.copy()
    v = v0.copy()
    a = np.zeros(nb)
    uo = np.empty(nb)
    vo = np.empty(nb)
    ruo = np.empty(nrb)
    rvo = np.empty(nrb)
    lanes = np.zeros((3, 4))
    F = np.zeros(nb + 1)
    pw = np.zeros(3)
    damped = tgam != 0.0
    for j in range(1, nb):
        damped = damped or lgam[j] != 0.0
    # a uniform chain (beads and their contacts alike; the striker's own) without external
    # forces streams fewer arrays
    uniform = nb >= 3
    for i in range(nb):
        uniform = uniform and fext[i] == 0.0 and (i < 2 or inv_mass[i] == inv_mass[1])
    for j in range(2, nb):
        uniform = uniform and lk[j] == lk[nb - 1]
    # the initial state as the event kernel makes it (its contact states and _forces)
    closed = np.zeros(nb + 1, dtype=np.bool_)
    for j in range(1, nb):
        d = u[j - 1] - u[j]
        dd0 = v[j - 1] - v[j]
        closed[j] = d > 0.0 or (d == 0.0 and dd0 > 0.0)
    if term == K.TERM_WALL:
        closed[nb] = u[nb - 1] > 0.0 or (u[nb - 1] == 0.0 and v[nb - 1] > 0.0)
    epj = np.zeros(0, dtype=np.int64)
    epc = np.zeros((nb + 1, 6))
    zl1 = 1.0
    K._forces(u, v, closed, nb, nb - 1, lkind, lk, lgam, lalp, clip, term, tk, tgam, talp, 0.0,
              0.0, 0.0, zl1, inv_mass, fext, F, a, pw, max_overlap, epj, epc)
    for c in range(ntl):
        f_old[c] = F[tlink[c]]
    pw_old0 = pw[0]
    pw_old1 = pw[1]
    nesc = 4 * ((nb + 3) // 4)
    esc = np.zeros((3, nesc))
    diss_c = 0.0
    diss_w = 0.0
    status = L.STATUS_OK
    iout = 0
    while iout < nout and t_out[iout] <= 0.0:  # (the event kernel's own sums)
        K._record(iout, 0.0, u, v, F, 0.0, u, v, F, 0.0, rec_bodies, rec_links, nb, nb, term,
                  u_out, v_out, f_out, top_out)
        K._energies(0.0, u, v, 0.0, u, v, 0.0, nb, nb, lkind, lk, term, tk, mass, fext,
                    e_out[iout])
        if not math.isfinite(e_out[iout, 0] + e_out[iout, 1] + e_out[iout, 2]):
            status = L.STATUS_NON_FINITE
        iout += 1

    t = 0.0
    steps = 0
    n_steps = int(math.ceil(t_end / dt - 1e-9))
    if status != L.STATUS_OK:
        n_steps = 0
    for step in range(n_steps):
        t_target = t_end if step == n_steps - 1 else min((step + 1) * dt, t_end)
        s = t_target - t
        if s <= 1e-12 * dt:  # (the event kernel takes no step shorter than this either)
            t = t_target
            steps += 1
            continue
        nsamp = 0
        while iout + nsamp < nout and t_out[iout + nsamp] <= t_target:
            nsamp += 1
        sample = nsamp > 0
        if step + 1 >= n_steps:
            t_next = t_end
        elif step + 1 == n_steps - 1:
            t_next = t_end
        else:
            t_next = min((step + 2) * dt, t_end)
        track = iout < nout and t_out[iout] <= t_next
        in_pass = nsamp == 1 and (damped or nb <= CACHE_BODIES)
        if sample:
            for c in range(nrb):
                ruo[c] = u[rec_bodies[c]]
                rvo[c] = v[rec_bodies[c]]
        if sample and not in_pass:  # the state at the step's start, for the energies
            for i in range(nb):
                uo[i] = u[i]
                vo[i] = v[i]
        if track or sample:
            _tracked_forces(u, v, a, s, tlink, dd, nb, lk, lgam, lalp, clip, term, tk, tgam,
                            talp, f_new, True)
        e_wall = 0.0
        w1 = 0.0
        if in_pass and not damped:  # the energies summed in the step's own loops
            w1 = (t_out[iout] - t) / (t_target - t)
            fl, e_wall = _pass_sample_elastic(u, v, a, inv_mass, mass, fext, lk, max_overlap,
                                              nb, s, term, tk, w1, esc, uo, F)
            _sum_lanes(esc, lanes)
        elif in_pass:
            w1 = (t_out[iout] - t) / (t_target - t)
            fl, e_wall = _pass_sample(u, v, a, inv_mass, mass, fext, lk, lgam, lalp, clip,
                                      max_overlap, nb, s, term, tk, tgam, talp, pw, w1, lanes)
        elif damped:
            fl = _pass_damped(u, v, a, inv_mass, fext, lk, lgam, lalp, clip, max_overlap, nb, s,
                              term, tk, tgam, talp, pw)
        elif uniform:
            fl = _pass_uniform(u, v, a, inv_mass[0], inv_mass[1], lk[1], lk[nb - 1],
                               max_overlap, nb, s, term, tk)
        else:
            fl = _pass_elastic(u, v, a, inv_mass, fext, lk, max_overlap, nb, s, term, tk)
        if not damped:
            pw[0] = 0.0
            pw[1] = 0.0
        dc_old = diss_c
        dw_old = diss_w
        if damped:
            diss_c += 0.5 * s * (pw_old0 + pw[0])
            diss_w += 0.5 * s * (pw_old1 + pw[1])
        pw_old0 = pw[0]
        pw_old1 = pw[1]
        if track or sample:
            _tracked_forces(u, v, a, s, tlink, dd, nb, lk, lgam, lalp, clip, term, tk, tgam,
                            talp, f_new, False)
        while sample and iout < nout and t_out[iout] <= t_target:
            if not in_pass:
                w1 = (t_out[iout] - t) / (t_target - t)
                e_wall = _energies_between(uo, vo, u, v, mass, fext, lk, nb, w1, term, tk,
                                           lanes)
            if not _sample_lanes(iout, w1, ruo, rvo, u, v, f_old, f_new, rec_bodies, nrl, lanes,
                                 e_wall, term, dc_old, diss_c, dw_old, diss_w, u_out, v_out,
                                 f_out, top_out, e_out):
                status = L.STATUS_NON_FINITE
            iout += 1
        if track or sample:
            for c in range(ntl):
                f_old[c] = f_new[c]
        t = t_target
        steps += 1
        if status != L.STATUS_OK or not math.isfinite(fl + u[nb - 1] + v[0] + a[nb - 1] + a[0]):
            status = L.STATUS_NON_FINITE
            break
    for k in range(iout, nout):
        for c in range(nrb):
            u_out[k, c] = np.nan
            v_out[k, c] = np.nan
        for c in range(nrl):
            f_out[k, c] = np.nan
        top_out[k, 0] = np.nan
        top_out[k, 1] = np.nan
        for c in range(K.N_ENERGY):
            e_out[k, c] = np.nan
    stats[L.STEPS] = steps
    stats[L.STATUS] = status
    stats[L.T_STOP] = t
    return u_out, v_out, f_out, top_out, e_out, stats, max_overlap


def kernel_args(asm, dt: float, t_end: float, t_out, rec_bodies, rec_links) -> tuple:
    """The positional arguments of :func:`integrate_fused` for an assembly that
    :func:`qualifies`."""
    return (asm.mass, asm.fext, asm.u0, asm.v0, asm.lkind, asm.lk, asm.lgam, asm.lalp,
            bool(asm.clip), int(asm.term), float(asm.tk), float(asm.tgam), float(asm.talp),
            float(dt), float(t_end), t_out, rec_bodies, rec_links)


__all__ = ["MIN_BODIES", "integrate_fused", "kernel_args", "qualifies", "routed"]
