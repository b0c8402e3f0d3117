"""The integrators as objects: :data:`VERLET` and :data:`RK4` behind one interface.

A method knows its name and order, which media it supports, how it chooses its step for an
accuracy target (:meth:`Method.step_plan`), the stability margins of its checks, the arguments of
its compiled kernel and how to call it (:meth:`Method.integrate`, returning a :class:`KernelResult`
whose ``stats`` are read through :class:`RunStats`). Names are looked up only at the edges
(:func:`get_method`, :func:`resolve_method` for ``"auto"``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from granwave.core.errors import InputError
from granwave.solver import _layout as L
from granwave.solver import kernels as K
from granwave.solver import longchain as _lc
from granwave.solver import rk4 as _rk4
from granwave.solver import timestep as T
from granwave.solver.assembly import Assembly


@dataclass(frozen=True)
class RunStats:
    """The kernel's run statistics by name (:mod:`granwave.solver._layout` slots)."""

    steps: int
    events: int
    breakpoints: int
    breakpoints_dropped: bool
    status: int
    t_stop: float
    history_overflow: bool
    event_overflow: bool
    max_omega_h: float
    max_step: float

    @classmethod
    def from_array(cls, a) -> RunStats:
        return cls(int(a[L.STEPS]), int(a[L.EVENTS]), int(a[L.BREAKPOINTS]),
                   bool(a[L.BREAKPOINTS_DROPPED]), int(a[L.STATUS]), float(a[L.T_STOP]),
                   bool(a[L.HISTORY_OVERFLOW]), bool(a[L.EVENT_OVERFLOW]),
                   float(a[L.MAX_OMEGA_H]), float(a[L.MAX_STEP]))


class KernelResult(NamedTuple):
    """What a kernel returns: the sampled outputs and the run statistics."""

    u: np.ndarray  # (time, recorded body) displacements [m]
    v: np.ndarray  # (time, recorded body) velocities [m/s]
    f: np.ndarray  # (time, recorded link) forces [N]
    top: np.ndarray  # (time, 2): medium top displacement [m] and force on the medium [N]
    energies: np.ndarray  # (time, N_ENERGY) at the samples [J]
    energies_steps: np.ndarray  # (k, N_ENERGY) at step ends, for the energy balance [J]
    stats: RunStats
    max_overlap: np.ndarray  # (link,) largest overlap of every link [m]


@dataclass(frozen=True)
class StepPlan:
    """The step of a run: ``dt`` (fixed, or the largest step), the automatic ``dt_auto`` and the
    ``control`` target omega * h of a step that follows the contacts (0: fixed steps)."""

    dt: float
    dt_auto: float
    control: float = 0.0


class Method:
    """An integrator of the chain and its medium (see the module docstring)."""

    name: str = ""
    order: int = 0
    #: the largest contact omega * dt: warn above, fail above, and the scheme's stability limit
    omega_dt_warn: float = 0.0
    omega_dt_fail: float = 0.0
    omega_dt_stable: float = 0.0

    def supports(self, asm) -> bool:
        """Whether this method can integrate the assembly ``asm``."""
        raise NotImplementedError

    def step_plan(self, asm, accuracy: float, ts: dict, dt: float | None = None) -> StepPlan:
        """The step for ``accuracy`` (``ts``: :func:`granwave.solver.timestep.time_scales`)."""
        raise NotImplementedError

    def kernel_args(self, prep, full_record: bool = True) -> tuple:
        """The positional arguments of the compiled kernel for a prepared run."""
        raise NotImplementedError

    def integrate(self, prep) -> KernelResult:
        """Run the compiled kernel on a :class:`granwave.solver.simulate.PreparedRun`."""
        raise NotImplementedError

    def warm_up(self) -> float:
        """Compile the kernel (or load it from numba's disk cache); seconds it took."""
        if self.name in _WARM:
            return 0.0
        from granwave.model.chain import Chain, Striker  # (buys nothing: to the top, solver branch)
        from granwave.solver.assembly import assemble  # (buys nothing: to the top, solver branch)

        t0 = time.perf_counter()
        self._warm(Chain.uniform(2), Striker(velocity=0.1), assemble)
        _WARM.add(self.name)
        return time.perf_counter() - t0

    def _warm(self, chain, striker, assemble) -> None:
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<granwave method {self.name!r} (order {self.order})>"


_WARM: set[str] = set()


class Verlet(Method):
    """Velocity Verlet (second order) with contact events and delay breakpoints; every medium.

    A chain where no contact force can jump (no dashpot, or one of exponent > 0; a wall or a
    free end; no elastic-plastic link) of at least :data:`granwave.solver.longchain.MIN_BODIES`
    bodies is integrated by the fused single-pass kernel of :mod:`granwave.solver.longchain`
    (the same scheme, no events needed: 2-4x faster per bead-step).
    """

    name = "verlet"
    order = 2
    omega_dt_warn = T.OMEGA_DT_WARN
    omega_dt_fail = T.OMEGA_DT_FAIL
    omega_dt_stable = 2.0

    def supports(self, asm) -> bool:
        return True

    def step_plan(self, asm, accuracy, ts, dt=None):
        """dt = STEP_CONSTANT sqrt(accuracy) x the shortest time scale, and below half the layer
        and element transit times and 1/20 of the dashpot time mass/gamma."""
        dt_auto = T.STEP_CONSTANT * math.sqrt(accuracy) * T.shortest_scale(ts)
        if "element_transit" in ts:
            dt_auto = min(dt_auto, 0.5 * ts["element_transit"])
        if "layer_transit" in ts:
            dt_auto = min(dt_auto, 0.5 * ts["layer_transit"])
        if "dashpot_time" in ts:
            dt_auto = min(dt_auto, 0.05 * ts["dashpot_time"])
        return StepPlan(dt_auto if dt is None else dt, dt_auto)

    def kernel_args(self, prep, full_record=True, cap_factor: int = 1) -> tuple:
        asm, dt = prep.asm, prep.dt
        tau_max = float(asm.tau.max()) if asm.tau.size else 0.0
        cap = cap_factor * (int(2 * tau_max / dt) + 8192) if asm.n_layers else 1
        # [m/s] smaller wave jumps are not tracked. 1e-5 x the impact velocity, as rk4's records
        # (measured when every tracked jump still ended a step: at 1e-6 the cascade through
        # three 4 mm layers of steel, PTFE and brass grew to 2.2 million breakpoints by 1 ms,
        # 126,000 at 1e-5; the paper's composite is as accurate at 1e-5 as at 1e-6). Only jumps
        # that reach the top above 10x this end a step now (kernels.TOP_JUMP_FACTOR)
        jump_tol = 1e-5 * max(asm.impact_velocity, 1e-3)
        return (
            asm.mass, asm.fext, asm.u0, asm.v0, asm.lkind, asm.lk, asm.lgam, asm.lalp,
            asm.n_chain_links, asm.medium_link, asm.clip, asm.term, asm.tk, asm.tgam, asm.talp,
            asm.toff, asm.n_layers, asm.zl, asm.tau, asm.a_st, asm.b_st, asm.utop0,
            asm.fixed_base, cap, jump_tol, dt, prep.t_end, prep.t_out, prep.rec_bodies,
            prep.rec_links, asm.n_beads + 1, asm.plastic_table(),
        )

    def integrate(self, prep, fused: bool | None = None) -> KernelResult:
        """Run the kernel; ``fused``: None picks it (:func:`granwave.solver.longchain.routed`),
        False forces the event kernel, True the fused one (for an assembly that qualifies)."""
        if fused is None:
            fused = _lc.routed(prep.asm)
        if fused:
            if not _lc.qualifies(prep.asm):
                raise InputError("the fused Verlet kernel needs a chain without force jumps "
                                 "(granwave.solver.longchain.qualifies)")
            u, v, f, top, e, stats, max_overlap = _lc.integrate_fused(*_lc.kernel_args(
                prep.asm, prep.dt, prep.t_end, prep.t_out, prep.rec_bodies, prep.rec_links))
            return KernelResult(u, v, f, top, e, e, RunStats.from_array(stats), max_overlap)
        for cap_factor in (1, 8, 64):  # many tracked wave jumps (layered stacks) need more history
            u, v, f, top, e, stats, max_overlap = K.integrate(*self.kernel_args(prep, True,
                                                                                 cap_factor))
            if not stats[L.HISTORY_OVERFLOW]:
                break
        return KernelResult(u, v, f, top, e, e, RunStats.from_array(stats), max_overlap)

    def _warm(self, chain, striker, assemble) -> None:
        from granwave.model.media import Rod, Wall  # (buys nothing: to the top, solver branch)

        asm = assemble(chain, Rod("steel_440c", 0.01, 0.01), striker)
        t_out = np.linspace(0, 1e-6, 3)
        K.integrate(*self.kernel_args(_Probe(asm, 1e-7, 1e-6, t_out)))
        asm = assemble(chain, Wall("steel_440c"), striker)
        _lc.integrate_fused(*_lc.kernel_args(asm, 1e-7, 1e-6, t_out, np.arange(3),
                                             np.arange(1, 4)))


#: the largest RK4 step over the shortest layer transit time of a delay medium: the stages then
#: read the wave history only where it is known (the past), and no stage straddles a breakpoint
RK4_TRANSIT_FRACTION = 1.0


class RungeKutta4(Method):
    """Classical fourth-order Runge-Kutta with located contact events and a step that follows the
    stiffest contact (:mod:`granwave.solver.rk4`); every medium (a wall or none, rods and layered
    stacks through their wave history and breakpoints, lumped stacks as more bodies)."""

    name = "rk4"
    order = 4
    omega_dt_warn = T.OMEGA_DT_WARN_RK4
    omega_dt_fail = T.OMEGA_DT_FAIL_RK4
    omega_dt_stable = 2.83

    def supports(self, asm) -> bool:
        return _rk4.supports(asm)

    def step_plan(self, asm, accuracy, ts, dt=None):
        """Fixed steps: dt = STEP_CONSTANT_RK4 accuracy^(1/4) x the shortest time scale (RK4 is
        stable for dt < 2.78 mass/gamma: at most a quarter of that). Automatic: omega h =
        STEP_CONTROL_RK4 accuracy^(1/4) for the stiffest contact, h at most RK4_MAX_STEP_FACTOR
        times the fixed step of the contacts, and never longer than the fixed step of a lumped
        medium's elements (their period does not change: the step cannot follow them) nor
        RK4_TRANSIT_FRACTION of the shortest layer transit time."""
        c = T.STEP_CONSTANT_RK4 * accuracy**0.25
        raw = c * T.shortest_scale(ts)
        h_max = T.RK4_MAX_STEP_FACTOR * c * min(ts["contact_time"], ts["linear_contact_period"])
        if "element_period" in ts:
            h_max = min(h_max, c * ts["element_period"])
        if "dashpot_time" in ts:
            raw = min(raw, 0.25 * ts["dashpot_time"])
            h_max = min(h_max, 0.25 * ts["dashpot_time"])
        if "layer_transit" in ts:
            raw = min(raw, RK4_TRANSIT_FRACTION * ts["layer_transit"])
            h_max = min(h_max, RK4_TRANSIT_FRACTION * ts["layer_transit"])
        if dt is not None:
            return StepPlan(dt, raw)
        return StepPlan(h_max, raw, T.STEP_CONTROL_RK4 * accuracy**0.25)

    def kernel_args(self, prep, full_record=True) -> tuple:
        # (the energies at the samples only where the run records the whole chain)
        outputs = (2 if prep.options.record == "all" else 1) if full_record else 0
        if _rk4.wall_kernel(prep.asm):
            return _rk4.kernel_args(prep.asm, prep.dt, prep.t_end, prep.t_out, prep.rec_bodies,
                                    prep.rec_links, outputs, step_control=prep.step_control)
        return _rk4.media_kernel_args(prep.asm, prep.dt, prep.t_end, prep.t_out, prep.rec_bodies,
                                      prep.rec_links, outputs, step_control=prep.step_control)

    def integrate(self, prep) -> KernelResult:
        kernel = _rk4.integrate_rk4 if _rk4.wall_kernel(prep.asm) else _rk4.integrate_rk4_media
        u, v, f, top, e, e_steps, stats, max_overlap = kernel(*self.kernel_args(prep))
        return KernelResult(u, v, f, top, e, e_steps, RunStats.from_array(stats), max_overlap)

    def _warm(self, chain, striker, assemble) -> None:
        from granwave.model.media import Rod, Wall  # (buys nothing: to the top, solver branch)

        t_out = np.linspace(0, 1e-6, 3)
        asm = assemble(chain, Wall("steel_440c"), striker)
        _rk4.integrate_rk4(*_rk4.kernel_args(asm, 1e-7, 1e-6, t_out, np.arange(3),
                                             np.arange(1, 4), True))
        asm = assemble(chain, Rod("steel_440c", 0.01, 0.01), striker)
        _rk4.integrate_rk4_media(*_rk4.media_kernel_args(asm, 1e-7, 1e-6, t_out, np.arange(3),
                                                         np.arange(1, 4), True))


class _Probe(NamedTuple):
    """The few fields of a prepared run that :meth:`Verlet.kernel_args` reads (for warm-up)."""

    asm: object
    dt: float
    t_end: float
    t_out: np.ndarray
    rec_bodies: np.ndarray = np.arange(3)
    rec_links: np.ndarray = np.arange(1, 4)


VERLET = Verlet()
RK4 = RungeKutta4()
#: every method by name; "auto" is resolved per run by :func:`resolve_method`
METHODS: dict[str, Method] = {m.name: m for m in (VERLET, RK4)}

#: "auto" takes the fused Verlet kernel for a long chain without force jumps down to this accuracy
AUTO_FUSED_MIN_ACCURACY = 1e-5
#: ... of at least this many bodies (its comparison with rk4 was measured from 2,000 beads on;
#: method="verlet" takes the fused kernel from granwave.solver.longchain.MIN_BODIES on)
AUTO_FUSED_MIN_BODIES = 500


#: at this accuracy target or finer, "auto" takes rk4 on every medium (see :func:`_auto`)
AUTO_RK4_MEDIA_MAX_ACCURACY = 1e-4


def _auto(asm, accuracy: float | None = None) -> Method:
    """The method "auto" takes for an assembly and an ``accuracy`` target (None: the default).

    * A long chain without force jumps (:func:`granwave.solver.longchain.routed`) at an accuracy
      of at least :data:`AUTO_FUSED_MIN_ACCURACY`: Verlet, its fused single-pass kernel. Long
      undamped chains on a wall (2,000 and 20,000 beads, touching start, 1 ms, the sensor force
      of beads 10 and 30 against rk4 at 1e-8; kernel time, median of 3): rk4's error is 1.2x its
      accuracy target, the fused Verlet's 1.9x; at equal error the fused Verlet is 1.9-2.4x
      faster at 2e-4 (accuracy 1e-4), 1.15-2x at 2e-5, and rk4 1.2-1.8x faster at 2e-6.
    * A chain on a wall or alone: rk4.
    * Rods, layered and lumped stacks: rk4 at an accuracy of
      :data:`AUTO_RK4_MEDIA_MAX_ACCURACY` or finer (the default included), Verlet at a looser one.
      ``benchmarks/bench_media_methods.py --repeats 3`` (the paper's chain over 1.5 ms, kernel
      time, median of 3 interleaved, 2-core machine, 2026-12-18, load ~2.2), rk4 over Verlet at
      1e-4: rods of 6.35-610 mm 1.69-1.93x, a PTFE rod 1.63x, the paper's composites 1.08-1.90x,
      lumped stacks 1.38x; Verlet faster on thin layers: 2 mm steel on PTFE 0.90x, three 4 mm
      layers of steel, PTFE and brass 0.96x, three 2 mm layers 0.60x (rk4's step capped by the
      2 mm transit). rk4 is also ~10x closer to the solution at the same accuracy target
      (tests/test_rk4_media.py), so it stays the default there. At 1e-5 rk4 is 1.2-4x faster
      everywhere but the three 4 mm layers (0.97x). At 1e-3 Verlet's step grows as
      accuracy^(1/2), rk4's as accuracy^(1/4): rk4 0.55-0.96x on every layered and lumped stack,
      0.69-1.08x on rods, so auto takes Verlet. (Until Verlet stopped ending steps at the wave
      jumps that do not reach the chain, its worst case, three 4 mm layers, took 1.2 s against
      rk4's 0.16 s, and auto kept rk4 on layered stacks; now 146 against 154 ms.)
    """
    if (accuracy is not None and accuracy >= AUTO_FUSED_MIN_ACCURACY
            and asm.n_bodies >= AUTO_FUSED_MIN_BODIES and _lc.routed(asm)):
        return VERLET
    if _rk4.wall_kernel(asm):
        return RK4
    if accuracy is None or accuracy <= AUTO_RK4_MEDIA_MAX_ACCURACY:
        return RK4
    return VERLET


def get_method(name: str | Method) -> Method:
    """The method called ``name`` (an error lists the known ones)."""
    if isinstance(name, Method):
        return name
    try:
        return METHODS[name]
    except (KeyError, TypeError):
        raise InputError(f"method must be one of auto, {', '.join(METHODS)}, got {name!r}") from None


def resolve_method(name: str | Method, asm, medium=None, accuracy: float | None = None) -> Method:
    """The method a run uses: ``"auto"`` is the fastest for the medium and the ``accuracy``
    target (:func:`_auto`)."""
    if name == "auto":
        return _auto(asm, accuracy)
    method = get_method(name)
    if not method.supports(asm):
        kind = type(medium).__name__ if medium is not None else "this medium"
        ok = [m.name for m in METHODS.values() if m.supports(asm)]
        raise InputError(f"method {method.name!r} does not support a {kind}; use "
                         f"{' or '.join(ok)} or auto")
    return method


def kernels_cached() -> bool:
    """Whether the kernels are in numba's disk cache (loaded in ~0.01 s, not compiled for ~20 s)."""
    import os  # (buys nothing: to the top, solver branch)

    try:
        return all(os.path.exists(f._cache._index_path)
                   for f in (K.integrate, _rk4.integrate_rk4, _rk4.integrate_rk4_media,
                             _lc.integrate_fused))
    except AttributeError:  # pragma: no cover - numba internals changed
        return True


def warm_up(method: str = "auto") -> float:
    """Compile (or load from the disk cache) the kernel of ``method`` ("auto": all of them)."""
    chosen = METHODS.values() if method == "auto" else (get_method(method),)
    return math.fsum(m.warm_up() for m in chosen)


def choose_time_step(asm: Assembly, accuracy: float = 1e-4, method: str = "verlet",
                     ts: dict | None = None) -> float:
    """The automatic fixed dt of ``method`` (by name) for a target relative accuracy.

    The rules live in the method objects (:meth:`Method.step_plan`).
    """
    ts = T.time_scales(asm) if ts is None else ts
    return get_method(method).step_plan(asm, accuracy, ts).dt_auto


__all__ = ["METHODS", "RK4", "VERLET", "KernelResult", "Method", "RunStats", "StepPlan",
           "choose_time_step", "get_method", "kernels_cached", "resolve_method", "warm_up"]
