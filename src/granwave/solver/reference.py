"""A plain NumPy/SciPy reference for the compiled kernel: the same equations of motion, no Numba.

:func:`rhs` is the right-hand side of the very ODE that
:func:`granwave.solver.kernels.integrate` integrates (Eq. 1 of the paper, generalised to the flat
:class:`~granwave.solver.assembly.Assembly`), written as vectorised NumPy so that it can be read
side by side with the kernel.
:func:`simulate_reference` hands it to :func:`scipy.integrate.solve_ivp` and returns a Dataset of
the same layout as :func:`granwave.simulate`. It exists to validate the kernel (an independent
integrator of the same model) and to benchmark it; it is much slower.

State vector ``y = [u (nb), v (nb), e_dc, e_dw, w_med]``: displacements and velocities of all bodies
(striker, beads, lumped medium nodes), then three accumulated energies integrated as extra ODE
states: the work dissipated by the chain dashpots, by the dashpot at the medium contact, and the
work done on a dashpot (absorbing) base. :func:`rhs` also accepts the bare ``y = [u, v]``.

Contact state: a Hertz link is closed while its overlap ``delta > 0`` (or ``delta == 0`` and
closing), exactly the state the kernel tracks with its contact events. Only then do the elastic
force ``A delta^1.5`` and the dashpot ``gamma delta^alpha d(delta)/dt`` act; with ``clip`` their sum
never pulls. The right-hand side is therefore discontinuous where a linear-dashpot contact closes
(or opens with ``clip=False``); the adaptive step control of ``solve_ivp`` resolves these points to
its tolerance by itself, so no event handling is needed for a reference solution.

Elastic-plastic contacts (:class:`~granwave.model.contact.ElasticPlastic`, Thornton 1997): the force
depends on the largest overlap so far, delta*, which joins the state as one more ODE variable per
such link (after the others): d(delta*)/dt = max(d(delta)/dt, 0) while delta >= delta*, else 0,
and the force is that of max(delta*, delta) (computed with the pure-Python laws of
:mod:`granwave.model.contact`). Integrated by ``solve_ivp`` to its tolerance, delta* follows the
running maximum: a lag below delta changes nothing (the force takes the larger), and it stops
where the overlap peaks. Their stored energy is that of the unloading curve of delta*, their
plastic work is added to the dissipated energies (chain, or medium contact).

The d'Alembert delay media (:class:`~granwave.model.media.Rod`, :class:`~granwave.model.media.LayeredStack`)
make the model a neutral delay differential equation, which ``solve_ivp`` cannot integrate: use
their :class:`~granwave.model.media.LumpedStack` twin here.

:class:`Reference` is this solver as a method among the others (registered as ``"scipy"`` in
:data:`granwave.solver.methods.REGISTRY` when this module is imported; its limits are those
above). It is not a ``RunOptions.method``: its tolerances replace the accuracy target and the
step, so :func:`simulate_reference` is its front door.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import xarray as xr
from scipy.integrate import solve_ivp

from granwave.core import layout as L
from granwave.model.chain import Chain, Striker
from granwave.model.contact import ElasticPlastic
from granwave.results import build_dataset
from granwave.solver.assembly import Assembly
from granwave.solver.methods import SCIPY, KernelResult, Method, RunStats
from granwave.solver.simulate import SimulationError, describe_assembly, describe_run, prepare_run
from granwave.solver.timestep import time_scales

#: extra ODE states after [u, v]: dissipated in the chain, dissipated at the medium, work on medium
N_EXTRA = 3


def _supported(asm: Assembly) -> bool:
    """Whether ``solve_ivp`` can integrate the assembly (no d'Alembert delay medium)."""
    return asm.term in (L.TERM_NONE, L.TERM_WALL, L.TERM_SPRING, L.TERM_DASHPOT) \
        and not asm.n_layers


def _check_supported(asm: Assembly) -> None:
    if asm.term == L.TERM_DALEMBERT or asm.n_layers:
        raise NotImplementedError(
            "the d'Alembert media (Rod, LayeredStack) turn Eq. (1) into a delay differential "
            "equation that scipy.integrate.solve_ivp cannot solve; the reference supports Wall and "
            "LumpedStack media (use LumpedStack.from_medium(medium) for the same column)"
        )
    if asm.term not in (L.TERM_NONE, L.TERM_WALL, L.TERM_SPRING, L.TERM_DASHPOT):
        raise ValueError(f"unknown terminal link kind {asm.term!r}")


def _hertz(k, gam, alp, clip, d, dd):
    """Hertz contact with dashpot, elementwise: (force, elastic part, closed).

    Zero force on open links; ``closed`` is the contact state (overlap, or touching and closing).
    """
    closed = (d > 0.0) | ((d == 0.0) & (dd > 0.0))
    dp = np.maximum(d, 0.0)
    fe = k * dp * np.sqrt(dp)
    g = np.where(alp == 0.0, gam, gam * dp**alp)
    f = fe + g * dd
    if clip:
        f = np.maximum(f, 0.0)
    return np.where(closed, f, 0.0), np.where(closed, fe, 0.0), closed


def plastic_links(asm: Assembly) -> np.ndarray:
    """Indices of the elastic-plastic (Thornton) links (link nb: the terminal one)."""
    if asm.lep is None:
        return np.zeros(0, dtype=int)
    return np.flatnonzero(asm.lep[:, 0] > 0.0)


def _overlap(j: int, u: np.ndarray, asm: Assembly) -> float:
    nb = asm.n_bodies
    return float(u[j - 1] - u[j]) if j < nb else float(u[-1])


def _thornton(j: int, d: float, dstar: float, asm: Assembly) -> tuple[float, float, float]:
    """(force, stored elastic energy, plastic work) of Thornton link j at the overlap d, with
    the largest overlap max(dstar, d), from :class:`granwave.model.contact.ElasticPlastic`."""
    p_y, r = asm.lep[j]
    k = asm.tk if j == asm.n_bodies else asm.lk[j]
    dm = max(dstar, d)
    d_y = ElasticPlastic.yield_overlap(k, r, p_y)
    k_p, d_p = ElasticPlastic.unloading(dm, k, r, p_y)
    if d <= 0.0:
        f = 0.0
    elif d >= dm:  # loading
        f = ElasticPlastic.loading_force(d, k, r, p_y)
    else:
        f = k_p * max(d - d_p, 0.0) ** 1.5
    stored = 0.4 * k_p * max(d - d_p, 0.0) ** 2.5
    if dm <= d_y:
        return f, stored, 0.0
    f_y = k * d_y**1.5
    f_max = ElasticPlastic.loading_force(dm, k, r, p_y)
    w_load = 0.4 * f_y * d_y + f_y * (dm - d_y) + 0.5 * math.pi * p_y * r * (dm - d_y) ** 2
    return f, stored, w_load - 0.4 * f_max * (dm - d_p)


def link_forces(u: np.ndarray, v: np.ndarray, asm: Assembly,
                dstar: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Link forces ``F[0..nb]`` (compression > 0; ``F[0] = 0``) and the powers ``pw[0..2]``.

    Link j (1 <= j < nb) joins bodies j-1 and j, link nb joins the last body to the ground.
    ``pw``: dashpot power in the chain links, in the link(s) to the medium, and into a dashpot base.
    ``dstar``: the largest overlaps delta* of the elastic-plastic links (:func:`plastic_links`
    order; default 0: first loading).
    """
    _check_supported(asm)
    nb = asm.n_bodies
    F = np.zeros(nb + 1)
    pw = np.zeros(N_EXTRA)

    # interior links 1..nb-1
    d = u[:-1] - u[1:]
    dd = v[:-1] - v[1:]
    k, gam, alp = asm.lk[1:nb], asm.lgam[1:nb], asm.lalp[1:nb]
    hertz = asm.lkind[1:nb] == L.HERTZ
    fh, feh, _ = _hertz(k, gam, alp, asm.clip, d, dd)
    F[1:nb] = np.where(hertz, fh, k * d + gam * dd)
    p_dash = np.where(hertz, (fh - feh) * dd, 0.0)
    n_c = asm.n_chain_links  # links 1..n_c are chain contacts
    pw[0] = p_dash[:n_c].sum()
    pw[1] = p_dash[n_c:].sum()

    # terminal link nb: last body against the ground
    ul, vl = u[-1], v[-1]
    if asm.term == L.TERM_WALL:
        f, fe, _ = _hertz(asm.tk, asm.tgam, asm.talp, asm.clip, np.array(ul), np.array(vl))
        F[nb] = f
        pw[1] += (f - fe) * vl
    elif asm.term == L.TERM_SPRING:
        F[nb] = asm.tk * ul + asm.tgam * vl
    elif asm.term == L.TERM_DASHPOT:
        F[nb] = asm.toff + asm.tgam * vl
        pw[2] = F[nb] * vl
    d_all = np.append(d, ul)
    dd_all = np.append(dd, vl)
    for q, j in enumerate(plastic_links(asm)):  # (no dashpot: no power)
        dj = d_all[j - 1]
        closed = dj > 0.0 or (dj == 0.0 and dd_all[j - 1] > 0.0)
        F[j] = _thornton(j, dj, 0.0 if dstar is None else dstar[q], asm)[0] if closed else 0.0
    return F, pw


def accelerations(F: np.ndarray, asm: Assembly) -> np.ndarray:
    """Newton's law of every body: the link above pushes down (+x), the link below pushes up."""
    return (F[:-1] - F[1:] + asm.fext) / asm.mass


def rhs(t: float, y: np.ndarray, asm: Assembly) -> np.ndarray:
    """dy/dt for ``y = [u, v]`` (length 2 nb) or ``y = [u, v, e_dc, e_dw, w_med]`` (2 nb + 3),
    each followed by delta* of the elastic-plastic links (:func:`plastic_links`), if any."""
    nb = asm.n_bodies
    links = plastic_links(asm)
    nh = links.shape[0]
    u = y[:nb]
    v = y[nb:2 * nb]
    dstar = y[y.shape[0] - nh:] if nh else None
    F, pw = link_forces(u, v, asm, dstar)
    a = accelerations(F, asm)
    hist = []
    if nh:
        d_all = np.append(u[:-1] - u[1:], u[-1])
        r_all = np.append(v[:-1] - v[1:], v[-1])
        hist = [np.where((d_all[links - 1] >= dstar) & (r_all[links - 1] > 0.0),
                         r_all[links - 1], 0.0)]
    if y.shape[0] == 2 * nb + nh:
        return np.concatenate((v, a, *hist))
    if y.shape[0] == 2 * nb + N_EXTRA + nh:
        return np.concatenate((v, a, pw, *hist))
    raise ValueError(f"state of length {y.shape[0]}; expected {2 * nb + nh} or "
                     f"{2 * nb + N_EXTRA + nh}")


def energies(u: np.ndarray, v: np.ndarray, extra: np.ndarray, asm: Assembly,
             dstar: np.ndarray | None = None) -> np.ndarray:
    """Energy components (the columns of :data:`granwave.results.ENERGY_NAMES`) per sample.

    ``u``, ``v``: (n_samples, nb); ``extra``: (n_samples, 3), the integrated extra states;
    ``dstar``: (n_samples, n) delta* of the elastic-plastic links (default 0).
    """
    _check_supported(asm)
    nb = asm.n_bodies
    n_chain = asm.n_beads + 1  # striker and beads; the rest are medium nodes
    ke = 0.5 * asm.mass * v**2
    d = u[:, :-1] - u[:, 1:]
    hertz = asm.lkind[1:nb] == L.HERTZ
    k = asm.lk[1:nb]
    dp = np.maximum(d, 0.0)
    pot_hertz = np.where(hertz, 0.4 * k * dp**2 * np.sqrt(dp), 0.0).sum(axis=1)
    pot_spring = np.where(hertz, 0.0, 0.5 * k * d**2).sum(axis=1)
    ul = u[:, -1]
    if asm.term == L.TERM_WALL:
        dl = np.maximum(ul, 0.0)
        pot_hertz = pot_hertz + 0.4 * asm.tk * dl**2 * np.sqrt(dl)
    elif asm.term == L.TERM_SPRING:
        pot_spring = pot_spring + 0.5 * asm.tk * ul**2
    e = np.empty((u.shape[0], L.N_ENERGY))
    e[:, 0] = ke[:, :n_chain].sum(axis=1)
    e[:, 1] = pot_hertz
    e[:, 2] = -(u @ asm.fext)
    e[:, 3] = ke[:, n_chain:].sum(axis=1) + pot_spring + extra[:, 2]
    e[:, 4] = extra[:, 0]
    e[:, 5] = extra[:, 1]
    for q, j in enumerate(plastic_links(asm)):  # stored energy for Hertz's, plastic work
        for i in range(u.shape[0]):
            dj = _overlap(j, u[i], asm)
            _f, stored, work = _thornton(j, dj, 0.0 if dstar is None else dstar[i, q], asm)
            k = asm.tk if j == nb else asm.lk[j]
            e[i, 1] += stored - 0.4 * k * max(dj, 0.0) ** 2.5
            e[i, 4 if j <= asm.n_chain_links else 5] += work
    return e


def default_atol(asm: Assembly, rtol: float) -> np.ndarray:
    """Absolute tolerances per state: rtol times a length, a velocity and an energy scale."""
    nb = asm.n_bodies
    v_scale = max(asm.impact_velocity, 1e-3)
    length = v_scale * time_scales(asm)["contact_time"]  # of the order of the peak overlap
    energy = 0.5 * asm.mass[0] * v_scale**2
    return rtol * np.concatenate(
        (np.full(nb, length), np.full(nb, v_scale), np.full(N_EXTRA, energy),
         np.full(plastic_links(asm).shape[0], length))
    )


def simulate_reference(
    chain: Chain | None = None,
    medium=None,
    *,
    striker: Striker | None = None,
    t_end: float = 1.5e-3,
    method: str = "DOP853",
    rtol: float = 1e-10,
    atol: float | np.ndarray | None = None,
    output_interval: float | None = None,
    sensors: Sequence[int] = (7,),
    gravity: bool | float = True,
    initial: str = "static",
    precompression: float = 0.0,
    clip: bool = True,
    record: str = "all",
    max_step: float = np.inf,
) -> xr.Dataset:
    """Solve the same problem as :func:`granwave.simulate` with ``scipy.integrate.solve_ivp``.

    The arguments mean the same as there (``dt`` and ``accuracy`` are replaced by the tolerances of
    ``solve_ivp``: ``method``, ``rtol``, ``atol`` (default :func:`default_atol`) and ``max_step``).
    Outputs are sampled at the same times ``arange(n_out) * output_interval`` from the solver's
    dense output; forces and energies are evaluated from the sampled state. The attributes add
    ``method``, ``rtol``, ``rhs_evaluations`` and ``wall_time_s`` (the time in
    ``solve_ivp``).
    """
    prep = prepare_run(chain, medium, striker=striker, t_end=t_end, output_interval=output_interval,
                       sensors=sensors, gravity=gravity, initial=initial,
                       precompression=precompression, clip=clip, record=record)
    run = _solve(prep, method, rtol, atol, max_step)
    return _dataset(prep, run)


class _Solved(NamedTuple):
    """A reference solution at the sample times: all bodies, all links, and the solver's figures."""

    U: np.ndarray
    V: np.ndarray
    F: np.ndarray  # (time, link 0..nb)
    e: np.ndarray
    top: np.ndarray
    balance: float
    method: str
    rtol: float
    atol: np.ndarray | float
    n_rhs: int
    njev: int
    nlu: int
    wall_s: float


def _solve(prep, method: str = "DOP853", rtol: float = 1e-10,
           atol: float | np.ndarray | None = None, max_step: float = np.inf) -> _Solved:
    """Integrate a prepared run with ``solve_ivp`` (see :func:`simulate_reference`)."""
    asm, t_out, t_end = prep.asm, prep.t_out, prep.t_end
    _check_supported(asm)
    n_out = t_out.shape[0]
    if atol is None:
        atol = default_atol(asm, rtol)

    nb = asm.n_bodies
    n_rhs = 0

    def fun(t, y):
        nonlocal n_rhs
        n_rhs += 1
        return rhs(t, y, asm)

    links = plastic_links(asm)
    d0 = np.append(asm.u0[:-1] - asm.u0[1:], asm.u0[-1])
    y0 = np.concatenate((asm.u0, asm.v0, np.zeros(N_EXTRA), np.maximum(d0[links - 1], 0.0)))
    t0 = time.perf_counter()
    sol = solve_ivp(fun, (0.0, max(t_end, float(t_out[-1]))), y0, method=method, t_eval=t_out,
                    rtol=rtol, atol=atol, max_step=max_step)
    wall_s = time.perf_counter() - t0
    if sol.status != 0:
        raise SimulationError(f"solve_ivp ({method}) failed: {sol.message}")

    Y = sol.y.T  # (n_out, 2 nb + 3 + the elastic-plastic links' delta*)
    U, V = Y[:, :nb], Y[:, nb:2 * nb]
    extra, dstar = Y[:, 2 * nb:2 * nb + N_EXTRA], Y[:, 2 * nb + N_EXTRA:]
    Fall = np.array([link_forces(U[i], V[i], asm, dstar[i])[0] for i in range(n_out)])
    e = energies(U, V, extra, asm, dstar)

    imed = asm.medium_link
    top = np.zeros((n_out, 2))
    if imed < nb:  # lumped medium: its first node is the top
        top[:, 0] = U[:, imed]
    top[:, 1] = Fall[:, imed]

    e_in = 0.5 * asm.mass[0] * asm.impact_velocity**2
    etot = e.sum(axis=1)
    balance = float(np.max(np.abs(etot - etot[0])) / e_in) if e_in > 0 else 0.0
    return _Solved(U, V, Fall, e, top, balance, method, rtol, atol, int(n_rhs), int(sol.njev),
                   int(sol.nlu), wall_s)


def _dataset(prep, run: _Solved) -> xr.Dataset:
    """The Dataset of :func:`simulate_reference` from a solution."""
    rec_bodies, rec_links = prep.rec_bodies, prep.rec_links
    config = {**describe_run(prep), "solver": "scipy.integrate.solve_ivp", "method": run.method,
              "rtol": run.rtol}
    run_attrs = {
        "solver": "reference (scipy.integrate.solve_ivp)",
        "method": run.method,
        "rtol": run.rtol,
        "atol_max": float(np.max(run.atol)),
        "rhs_evaluations": run.n_rhs,
        "jacobian_evaluations": run.njev,
        "lu_decompositions": run.nlu,
        "wall_time_s": run.wall_s,
        "energy_balance_error": run.balance,
        **describe_assembly(prep),
    }
    return build_dataset(
        t=prep.t_out, bodies=rec_bodies, u=run.U[:, rec_bodies], v=run.V[:, rec_bodies],
        contacts=rec_links, f=run.F[:, rec_links], sensors=prep.sensors, top=run.top,
        energies=run.e, config=config, run_attrs=run_attrs, u_rest=prep.asm.u0[rec_bodies],
        top_rest=prep.asm.top_rest, initial_overlap=prep.asm.initial_overlaps()[rec_links],
    )


class Reference(Method):
    """SciPy's ``solve_ivp`` on the NumPy right-hand side (:func:`rhs`): the independent
    integrator the kernels are checked against, as a method (registered as ``"scipy"``).

    Limits: a wall, no medium or a lumped stack (no d'Alembert delay medium: a neutral delay
    equation); no fixed-step stability limit (the step adapts to ``rtol``). Routing: its one
    kernel, ``solve_ivp``. No retry: a failed ``solve_ivp`` raises
    :class:`~granwave.core.errors.SimulationError`. Not a ``RunOptions.method``: its tolerances
    replace the accuracy target, so it has no step plan; :func:`simulate_reference` is its
    front door.
    """

    name = SCIPY
    order = 8  # (DOP853, the default)
    selectable = False
    omega_dt_warn = omega_dt_fail = omega_dt_stable = math.inf

    def supports(self, asm) -> bool:
        return _supported(asm)

    def kernel(self, asm) -> str:
        return SCIPY

    def step_plan(self, asm, accuracy, ts, dt=None):
        raise NotImplementedError("the reference's step follows its tolerances (rtol, atol): "
                                  "use granwave.solver.reference.simulate_reference")

    def integrate(self, prep, *, method: str = "DOP853", rtol: float = 1e-10,
                  atol: float | np.ndarray | None = None,
                  max_step: float = np.inf) -> KernelResult:
        """Solve a prepared run (arguments of :func:`simulate_reference`); the largest overlaps
        and the energies are those at the sample times; ``stats.steps`` counts the evaluations
        of the right-hand side."""
        run = _solve(prep, method, rtol, atol, max_step)
        U, rec_bodies, rec_links = run.U, prep.rec_bodies, prep.rec_links
        d = np.column_stack((U[:, :-1] - U[:, 1:], U[:, -1]))  # links 1..nb (as _overlap)
        max_overlap = np.concatenate(([0.0], np.maximum(d, 0.0).max(axis=0)))
        stats = np.zeros(L.N_STATS)
        stats[L.STEPS] = run.n_rhs
        stats[L.T_STOP] = prep.t_end
        stats[L.STATUS] = L.STATUS_OK
        return KernelResult(U[:, rec_bodies], run.V[:, rec_bodies], run.F[:, rec_links], run.top,
                            run.e, run.e, RunStats.from_array(stats), max_overlap, SCIPY)

    def warm_up(self) -> float:
        return 0.0  # (nothing to compile)


__all__ = ["N_EXTRA", "Reference", "accelerations", "default_atol", "energies", "link_forces", "plastic_links",
           "rhs", "simulate_reference"]
