"""Long chains: a fused single-pass velocity-Verlet kernel for assemblies without force jumps.

:func:`integrate_fused` integrates the same scheme as :func:`granwave.solver.kernels.integrate`
(velocity Verlet, the predicted velocity ``v + dt a`` in the velocity-dependent forces) for the
assemblies where no contact force can jump (:func:`qualifies`): every link Hertz with no dashpot,
or with a dashpot whose force vanishes with the overlap (Kuwabara-Kono, Hunt-Crossley: exponent >
0); a wall or a free end; no elastic-plastic link; gravity and external forces allowed. There the
elastic kink of delta^(3/2) at zero overlap is C1 and needs no event, so one pass over the bodies
per step does the position update, the contact force, the acceleration and the velocity update
in place, and keeps the running maxima of the overlaps (``max_overlap``, read by
:mod:`granwave.model.yielding`). The forces are computed only of the recorded links, so the results
have the form of :class:`granwave.solver.methods.KernelResult`.

The energies (kinetic, contact, gravity) are summed at the step ends, in the pass itself, for the
steps next to an output sample: the contact energy 0.4 f dp from the force's own sqrt, the sums
vectorised (:data:`ENERGY_FASTMATH`). A sample takes them interpolated linearly between the step
ends at its weight w, as its positions, velocities, forces and dissipated energies are. The event
kernel instead sums the energies of the interpolated state (a second sqrt per contact, a sweep
over the chain per sample); both are the energy at the sample's time to O(dt^2) and differ by that
much (``tests/test_long_chain.py``: 1.8e-5 of the largest kinetic energy on a wave through a
precompressed chain at the automatic dt, 4x less at dt/2, within Verlet's own energy error there;
the balance is no worse: an interpolated total lies between the step ends' totals).

A step with no contact event takes the same arithmetic as the event kernel: a run where no
contact opens or closes is reproduced to the last bit in the trajectory, the forces, the overlaps
and the dissipated energies (``tests/test_long_chain.py``); where contacts open and close, the
event kernel splits the step at each of them and the two differ by the scheme's truncation error
(they converge to each other as dt^2).

Measured (``benchmarks/bench_long_chain.py``, 1 thread, undamped chain on a wall, touching start,
this 2-core machine at load 2.1, another engineer's jobs on it; median of 3, interleaved), ns per
bead-step with a sample every 0.5 us (2.9 steps; the default output) / the event kernel / the
fused kernel with a sample every ~300 steps (the steps alone): 10^3 beads 1.03 / 3.92 / 1.03,
10^4 0.83 / 4.00 / 0.75, 10^5 1.16 / 10.88 / 1.10, 10^6 1.48 / 23.32 / 1.63 (peak RSS 597 MB; the
steps alone slower than with samples there: noise of the memory-bound run); see
``docs/performance.md``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from granwave.core import layout as L
from granwave.core.jit import tie_caches
from granwave.solver import kernels as K
from granwave.solver import records
from granwave.solver.records import Outputs

FASTMATH = False
#: the Verlet method takes the fused kernel from this many bodies on: undamped chains on a wall,
#: touching start, default output, kernel time of the event kernel / the fused one
#: (``bench_long_chain.py --sizes 50 100 200 300 500 1000 --seconds 0.3``, median of 3,
#: interleaved, load 0.6): 1.2x (50 beads), 1.5x (100), 2.0x (200), 2.4x (300), 2.9x (500),
#: 3.5x (1,000). (Before the energies moved into the step's pass: 0.5x at 21 bodies, 0.8x at 101.)
MIN_BODIES = 100
#: the passes that also sum the energies of the step's end may reassociate (only that: no
#: contraction into fma, no finite-math assumptions), so that their sums vectorise (without it
#: the sums are sequential and the pass takes ~3x as long); the per-element arithmetic is that of
#: the plain passes all the same (``tests/test_long_chain.py`` checks the state to the bit)
ENERGY_FASTMATH = {"reassoc"}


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
    if asm.term not in (L.TERM_WALL, L.TERM_NONE) or asm.n_layers or asm.plastic:
        return False
    nb = asm.n_bodies
    if nb != asm.n_beads + 1 or nb < 2:
        return False
    lkind, lgam, lalp = asm.lkind[1:nb], asm.lgam[1:nb], asm.lalp[1:nb]
    if np.any(lkind != L.HERTZ) or np.any((lgam != 0.0) & ~(lalp > 0.0)):
        return False
    if asm.term == L.TERM_WALL and asm.tgam != 0.0 and not asm.talp > 0.0:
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
    if term == L.TERM_WALL:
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
    if term == L.TERM_WALL:
        if ui > mo[nb]:
            mo[nb] = ui
        dp = max(ui, 0.0)
        fl = tk * dp * math.sqrt(dp)
    an = (fprev - fl + 0.0) * m1
    v[last] = v[last] + h * (a[last] + an)
    a[last] = an
    return fl


@njit(cache=True, fastmath=ENERGY_FASTMATH)
def _pass_elastic_e(u, v, a, inv_mass, mass, fext, lk, mo, nb, s, term, tk,
                    e):  # pragma: no cover - numba
    """:func:`_pass_elastic` (the same arithmetic per element: ``tests/test_long_chain.py``) that
    also sums the energies of the step's end into e: e[0] kinetic, e[1] contact (0.4 f dp: the
    force's own sqrt), e[2] gravity (-sum fext u). Compiled with reassociation allowed
    (:data:`ENERGY_FASTMATH`) so that the sums vectorise; returns the terminal force."""
    h = 0.5 * s
    ui = u[0] + s * (v[0] + h * a[0])
    u[0] = ui
    fprev = 0.0
    kin = 0.0
    pot = 0.0
    grav = 0.0
    for i in range(nb - 1):
        j = i + 1
        uj = u[j] + s * (v[j] + h * a[j])
        u[j] = uj
        d = ui - uj
        mo[j] = max(mo[j], d)
        dp = max(d, 0.0)
        f = lk[j] * dp * math.sqrt(dp)
        an = (fprev - f + fext[i]) * inv_mass[i]
        vn = v[i] + h * (a[i] + an)
        v[i] = vn
        a[i] = an
        kin += mass[i] * (vn * vn)
        pot += f * dp
        grav += fext[i] * ui
        fprev = f
        ui = uj
    last = nb - 1
    fl = 0.0
    if term == L.TERM_WALL:
        if ui > mo[nb]:
            mo[nb] = ui
        dp = max(ui, 0.0)
        fl = tk * dp * math.sqrt(dp)
        pot += fl * dp
    an = (fprev - fl + fext[last]) * inv_mass[last]
    vn = v[last] + h * (a[last] + an)
    v[last] = vn
    a[last] = an
    kin += mass[last] * (vn * vn)
    grav += fext[last] * ui
    e[0] = 0.5 * kin
    e[1] = 0.4 * pot
    e[2] = -grav
    return fl


@njit(cache=True, fastmath=ENERGY_FASTMATH)
def _pass_uniform_e(u, v, a, m0, m1, k1, kc, mo, nb, s, term, tk, mass0, mass1,
                    e):  # pragma: no cover - numba
    """:func:`_pass_uniform` (the same arithmetic per element) that also sums the energies of
    the step's end into e as :func:`_pass_elastic_e` does (mass0, mass1: the striker's and every
    bead's mass; no external forces, e[2] = 0)."""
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
    vn = v[0] + h * (a[0] + an)
    v[0] = vn
    a[0] = an
    kin0 = mass0 * (vn * vn)
    pot = f * dp
    fprev = f
    ui = uj
    kin = 0.0
    for i in range(1, nb - 1):
        j = i + 1
        uj = u[j] + s * (v[j] + h * a[j])
        u[j] = uj
        d = ui - uj
        mo[j] = max(mo[j], d)
        dp = max(d, 0.0)
        f = kc * dp * math.sqrt(dp)
        an = (fprev - f + 0.0) * m1
        vn = v[i] + h * (a[i] + an)
        v[i] = vn
        a[i] = an
        kin += vn * vn
        pot += f * dp
        fprev = f
        ui = uj
    last = nb - 1
    fl = 0.0
    if term == L.TERM_WALL:
        if ui > mo[nb]:
            mo[nb] = ui
        dp = max(ui, 0.0)
        fl = tk * dp * math.sqrt(dp)
        pot += fl * dp
    an = (fprev - fl + 0.0) * m1
    vn = v[last] + h * (a[last] + an)
    v[last] = vn
    a[last] = an
    kin += vn * vn
    e[0] = 0.5 * (kin0 + mass1 * kin)
    e[1] = 0.4 * pot
    e[2] = 0.0
    return fl


@njit(cache=True, fastmath=FASTMATH)
def _pass_damped(u, v, a, inv_mass, mass, fext, lk, lgam, lalp, clip, mo, nb, s, term, tk,
                 tgam, talp, pw, energies, e):  # pragma: no cover - numba
    """One Verlet step in place with dashpots of exponent > 0 (or none) on the predicted
    velocities; pw[0], pw[1] get the dashpot power of the chain and of the wall contact and, if
    ``energies``, e the energies of the step's end (as :func:`_pass_elastic_e`, from the elastic
    force; sequential sums: this loop is scalar anyway, its dashpot power summed in the event
    kernel's order); returns the terminal force."""
    h = 0.5 * s
    ui = u[0] + s * (v[0] + h * a[0])
    vpi = v[0] + s * a[0]
    u[0] = ui
    fprev = 0.0
    p_chain = 0.0
    kin = 0.0
    pot = 0.0
    grav = 0.0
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
        vn = v[i] + h * (a[i] + an)
        v[i] = vn
        a[i] = an
        if energies:
            kin += mass[i] * (vn * vn)
            pot += fe * max(d, 0.0)
            grav += fext[i] * ui
        fprev = f
        ui = uj
        vpi = vpj
    last = nb - 1
    fl = 0.0
    p_wall = 0.0
    if term == L.TERM_WALL:
        if ui > mo[nb]:
            mo[nb] = ui
        fl, fe = K._hertz(tk, tgam, talp, clip, ui, vpi)
        p_wall += (fl - fe) * vpi
        pot += fe * max(ui, 0.0)
    an = (fprev - fl + fext[last]) * inv_mass[last]
    vn = v[last] + h * (a[last] + an)
    v[last] = vn
    a[last] = an
    kin += mass[last] * (vn * vn)
    grav += fext[last] * ui
    pw[0] = p_chain
    pw[1] = p_wall
    pw[2] = 0.0
    e[0] = 0.5 * kin
    e[1] = 0.4 * pot
    e[2] = -grav
    return fl


@njit(cache=True, fastmath=FASTMATH)
def _sample(iout, w, ruo, rvo, u, v, fo, fn, rec_bodies, nrl, eo, en, diss_c0, diss_c, diss_w0,
            diss_w, u_out, v_out, f_out, top_out, e_out):  # pragma: no cover - numba
    """Output sample ``iout`` at weight w between the step ends: the recorded bodies (ruo, rvo:
    at the step's start), the tracked forces (fo, fn) and the energies (eo, en: kinetic, contact,
    gravity at the two ends) interpolated linearly. Returns whether the energies are finite."""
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
    for c in range(3):
        e_out[iout, c] = w0 * eo[c] + w * en[c]
    e_out[iout, 3] = 0.0
    e_out[iout, 4] = diss_c0 + w * (diss_c - diss_c0) + 0.0
    e_out[iout, 5] = diss_w0 + w * (diss_w - diss_w0) + 0.0
    return math.isfinite(e_out[iout, 0] + e_out[iout, 1] + e_out[iout, 2] + e_out[iout, 4]
                         + e_out[iout, 5])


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
        elif term == L.TERM_WALL:
            out[c] = K._hertz(tk, tgam, talp, clip, u[nb - 1], dd[c])[0]
        else:
            out[c] = 0.0


@njit(cache=True, nogil=True, fastmath=FASTMATH)  # (nogil: a long run's progress display redraws meanwhile)
def integrate_fused(model, ground, u0, v0, controls):  # pragma: no cover - numba
    """Integrate from t = 0 to t_end with one fused pass per step; sample at the times t_out.

    The records are those of :func:`granwave.solver.kernels.integrate` (see :func:`qualifies`
    for the assemblies it takes). Returns :class:`granwave.solver.records.Outputs` as that kernel
    does (no events: stats' event count is 0). A non-finite state stops the run with status
    :data:`granwave.core.layout.STATUS_NON_FINITE` (checked at every step end and in the energies
    of every sample); samples not reached stay NaN.
    """
    mass, fext, lkind, lk, lgam, lalp, clip = (model.mass, model.fext, model.lkind, model.lk,
                                               model.lgam, model.lalp, model.clip)
    term, tk, tgam, talp = ground.term, ground.tk, ground.tgam, ground.talp
    dt, t_end, t_out, rec_bodies, rec_links = (controls.dt, controls.t_end, controls.t_out,
                                               controls.rec_bodies, controls.rec_links)
    nb = mass.shape[0]
    nout = t_out.shape[0]
    nrb = rec_bodies.shape[0]
    nrl = rec_links.shape[0]
    u_out = np.zeros((nout, nrb))
    v_out = np.zeros((nout, nrb))
    f_out = np.zeros((nout, nrl))
    top_out = np.zeros((nout, 2))
    e_out = np.zeros((nout, L.N_ENERGY))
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
    ruo = np.empty(nrb)
    rvo = np.empty(nrb)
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
    if term == L.TERM_WALL:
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
    # the energies (kinetic, contact, gravity) at the step's start (e_old: valid while e_ok) and
    # its end (e_new, summed by the pass when a sample falls in this step or the next)
    e_old = np.zeros(L.N_ENERGY)
    e_new = np.zeros(L.N_ENERGY)
    K._energies(0.0, u, v, 0.0, u, v, 0.0, nb, nb, lkind, lk, term, tk, mass, fext, e_old)
    e_ok = True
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
        sample = iout < nout and t_out[iout] <= t_target
        if step + 1 >= n_steps:
            t_next = t_end
        elif step + 1 == n_steps - 1:
            t_next = t_end
        else:
            t_next = min((step + 2) * dt, t_end)
        track = iout < nout and t_out[iout] <= t_next
        if sample and not e_ok:  # (not reached: the step before summed them)
            K._energies(0.0, u, v, 0.0, u, v, 0.0, nb, nb, lkind, lk, term, tk, mass, fext,
                        e_old)
        if sample:
            for c in range(nrb):
                ruo[c] = u[rec_bodies[c]]
                rvo[c] = v[rec_bodies[c]]
        if track:
            _tracked_forces(u, v, a, s, tlink, dd, nb, lk, lgam, lalp, clip, term, tk, tgam,
                            talp, f_new, True)
        if damped:
            fl = _pass_damped(u, v, a, inv_mass, mass, fext, lk, lgam, lalp, clip, max_overlap,
                              nb, s, term, tk, tgam, talp, pw, track, e_new)
        elif track and uniform:
            fl = _pass_uniform_e(u, v, a, inv_mass[0], inv_mass[1], lk[1], lk[nb - 1],
                                 max_overlap, nb, s, term, tk, mass[0], mass[1], e_new)
        elif track:
            fl = _pass_elastic_e(u, v, a, inv_mass, mass, fext, lk, max_overlap, nb, s, term, tk,
                                 e_new)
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
        if track:
            _tracked_forces(u, v, a, s, tlink, dd, nb, lk, lgam, lalp, clip, term, tk, tgam,
                            talp, f_new, False)
        while sample and iout < nout and t_out[iout] <= t_target:
            w1 = (t_out[iout] - t) / (t_target - t)
            if not _sample(iout, w1, ruo, rvo, u, v, f_old, f_new, rec_bodies, nrl, e_old,
                           e_new, dc_old, diss_c, dw_old, diss_w, u_out, v_out, f_out, top_out,
                           e_out):
                status = L.STATUS_NON_FINITE
            iout += 1
        if track:
            for c in range(ntl):
                f_old[c] = f_new[c]
        e_ok = track
        if e_ok:
            for c in range(3):
                e_old[c] = e_new[c]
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
        for c in range(L.N_ENERGY):
            e_out[k, c] = np.nan
    stats[L.STEPS] = steps
    stats[L.STATUS] = status
    stats[L.T_STOP] = t
    return Outputs(u_out, v_out, f_out, top_out, e_out, e_out, stats, max_overlap)


def kernel_args(asm, dt: float, t_end: float, t_out, rec_bodies, rec_links) -> tuple:
    """The arguments of :func:`integrate_fused` for an assembly that :func:`qualifies`
    (:func:`granwave.solver.records.kernel_inputs`)."""
    return records.kernel_inputs(asm, dt, t_end, t_out, rec_bodies, rec_links)


__all__ = ["MIN_BODIES", "integrate_fused", "kernel_args", "qualifies", "routed"]


# the constants of granwave.core.layout, the records and the helpers of kernels are compiled in
tie_caches(globals(), L, records, K)
