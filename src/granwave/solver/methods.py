"""The integrators as registered objects: :data:`VERLET`, :data:`FUSED_VERLET`, :data:`RK4` (and the
SciPy reference, :class:`granwave.solver.reference.Reference`, once its module is imported).

Every subclass of :class:`Method` that sets a ``name`` registers one instance of itself under that
name (``__init_subclass__``, as py-pde's solvers do); :func:`get_method` looks it up. A method owns

* its **limits**: which assemblies it integrates (:meth:`Method.supports`) and the stability
  margins of its checks (``omega_dt_*``);
* its **step** for an accuracy target (:meth:`Method.step_plan`);
* its **routing**: the one kernel that integrates an assembly (:meth:`Method.kernel`, a name of
  :data:`KERNELS`), read by :func:`granwave.simulate` and the batch
  (:mod:`granwave.solver.batch`) alike, so that a run and the same run in a batch take the
  same kernel;
* its **retry**: what it does when a first attempt of the kernel ran out of room
  (:meth:`Method.retry`; Verlet's event kernel regrows its wave-history buffer), again the same
  for a single run and a batch.

:meth:`Method.integrate` runs the kernel and returns a :class:`KernelResult` whose ``stats`` are
read through :class:`RunStats`. Names are looked up only at the edges (:func:`get_method`,
:func:`resolve_method`; ``"auto"`` is :func:`auto_method`, the one rule with its measured figures).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from granwave.core import layout as L
from granwave.core.errors import InputError
from granwave.model.chain import Chain, Striker
from granwave.model.media import Rod, Wall
from granwave.solver import kernels as K
from granwave.solver import longchain as _lc
from granwave.solver import records as _records
from granwave.solver import rk4 as _rk4
from granwave.solver import timestep as T
from granwave.solver.assembly import Assembly, assemble


@dataclass(frozen=True)
class RunStats:
    """The kernel's run statistics by name (:mod:`granwave.core.layout` slots)."""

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
    kernel: str = ""  # the kernel that computed it (a name of KERNELS)

    @classmethod
    def of(cls, out: _records.Outputs, kernel: str = "") -> KernelResult:
        """The result of a kernel's :class:`granwave.solver.records.Outputs` (``kernel``: its
        name, one of :data:`KERNELS`)."""
        return cls(out.u, out.v, out.f, out.top, out.e, out.e_steps, RunStats.from_array(out.stats),
                   out.max_overlap, kernel)


#: the kernels the methods route to (:meth:`Method.kernel`): Verlet's event kernel
#: (:func:`granwave.solver.kernels.integrate`) and its fused single-pass kernel
#: (:func:`granwave.solver.longchain.integrate_fused`), rk4's wall and media kernels
#: (:mod:`granwave.solver.rk4`) and SciPy's ``solve_ivp`` (:mod:`granwave.solver.reference`)
VERLET_EVENTS = "verlet-events"
VERLET_FUSED = "verlet-fused"
RK4_WALL = "rk4-wall"
RK4_MEDIA = "rk4-media"
SCIPY = "scipy"
KERNELS = (VERLET_EVENTS, VERLET_FUSED, RK4_WALL, RK4_MEDIA, SCIPY)


@dataclass(frozen=True)
class StepPlan:
    """The step of a run: ``dt`` (fixed, or the largest step), the automatic ``dt_auto`` and the
    ``control`` target omega * h of a step that follows the contacts (0: fixed steps)."""

    dt: float
    dt_auto: float
    control: float = 0.0


#: every registered method by name (:meth:`Method.__init_subclass__`), those ``RunOptions.method``
#: names and the others (the fused Verlet, a kernel of "verlet"; the SciPy reference)
REGISTRY: dict[str, Method] = {}


class Method:
    """An integrator of the chain and its medium (see the module docstring).

    A subclass that sets ``name`` is registered (one instance, :data:`REGISTRY`); ``selectable``
    says whether ``RunOptions.method`` may name it.
    """

    name: str = ""
    order: int = 0
    #: whether RunOptions.method may name it ("verlet" and "rk4"; not the fused kernel of
    #: "verlet" nor the reference, reached through simulate_reference)
    selectable: bool = True
    #: the largest contact omega * dt: warn above, fail above, and the scheme's stability limit
    omega_dt_warn: float = 0.0
    omega_dt_fail: float = 0.0
    omega_dt_stable: float = 0.0

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if cls.__dict__.get("name"):
            if cls.name in REGISTRY:
                raise TypeError(f"a method called {cls.name!r} is registered already")
            REGISTRY[cls.name] = cls()

    def supports(self, asm) -> bool:
        """Whether this method can integrate the assembly ``asm`` (its limits)."""
        raise NotImplementedError

    def kernel(self, asm) -> str:
        """The kernel that integrates ``asm`` (a name of :data:`KERNELS`): the routing of
        :meth:`integrate`, of :func:`granwave.simulate` and of the batch."""
        raise NotImplementedError

    def retry(self, prep, result: KernelResult) -> KernelResult:
        """The result after this method's retries of a first attempt ``result`` of its kernel
        (by default none: ``result`` itself)."""
        return result

    def step_plan(self, asm, accuracy: float, ts: dict, dt: float | None = None) -> StepPlan:
        """The step for ``accuracy`` (``ts``: :func:`granwave.solver.timestep.time_scales`)."""
        raise NotImplementedError

    def kernel_args(self, prep, full_record: bool = True) -> tuple:
        """The arguments of the compiled kernel for a prepared run
        (:func:`granwave.solver.records.kernel_inputs`)."""
        raise NotImplementedError

    def integrate(self, prep) -> KernelResult:
        """Run the compiled kernel on a :class:`granwave.solver.simulate.PreparedRun`."""
        raise NotImplementedError

    def warm_up(self) -> float:
        """Compile the kernel (or load it from numba's disk cache); seconds it took."""
        if self.name in _WARM:
            return 0.0
        t0 = time.perf_counter()
        self._warm(Chain.uniform(2), Striker(velocity=0.1), assemble)
        _WARM.add(self.name)
        return time.perf_counter() - t0

    def _warm(self, chain, striker, assemble) -> None:
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<granwave method {self.name!r} (order {self.order})>"


_WARM: set[str] = set()


#: the wave-history capacities of Verlet's event kernel, tried in turn while it overflows: this
#: factor x (twice the longest layer delay / dt + 8192) entries (many tracked wave jumps, as in
#: layered stacks, need more history)
HISTORY_CAP_FACTORS = (1, 8, 64)


class Verlet(Method):
    """Velocity Verlet (second order) with contact events and delay breakpoints; every medium.

    Routing: a chain where no contact force can jump (no dashpot, or one of exponent > 0; a wall
    or a free end; no elastic-plastic link) of at least
    :data:`granwave.solver.longchain.MIN_BODIES` bodies goes to :data:`FUSED_VERLET`, the fused
    single-pass kernel of :mod:`granwave.solver.longchain` (the same scheme, no events needed:
    2-4x faster per bead-step); every other one to the event kernel. Retry: the event kernel's
    wave-history buffer grows by :data:`HISTORY_CAP_FACTORS` while it overflows.
    """

    name = "verlet"
    order = 2
    omega_dt_warn = T.OMEGA_DT_WARN
    omega_dt_fail = T.OMEGA_DT_FAIL
    omega_dt_stable = 2.0

    def supports(self, asm) -> bool:
        return True

    def kernel(self, asm) -> str:
        return VERLET_FUSED if _lc.routed(asm) else VERLET_EVENTS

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
        # (the jump tolerance, as rk4's: granwave.solver.records.JUMP_TOL)
        return _records.kernel_inputs(asm, dt, prep.t_end, prep.t_out, prep.rec_bodies,
                                      prep.rec_links, hist_cap=cap)

    def integrate(self, prep, fused: bool | None = None) -> KernelResult:
        """Run the kernel; ``fused``: None routes the run (:meth:`kernel`), False forces the
        event kernel, True the fused one (for an assembly that qualifies)."""
        if fused is None:
            fused = self.kernel(prep.asm) == VERLET_FUSED
        if fused:
            return FUSED_VERLET.integrate(prep)
        return self.retry(prep, self.attempt(prep))

    def attempt(self, prep, cap_factor: int = HISTORY_CAP_FACTORS[0]) -> KernelResult:
        """One call of the event kernel with ``cap_factor`` x the first wave-history capacity."""
        return KernelResult.of(K.integrate(*self.kernel_args(prep, True, cap_factor)),
                               VERLET_EVENTS)

    def retry(self, prep, result: KernelResult) -> KernelResult:
        """The event kernel again with the next larger wave history while ``result`` overflowed
        it (:data:`HISTORY_CAP_FACTORS`; ``result`` is the attempt with the first)."""
        for cap_factor in HISTORY_CAP_FACTORS[1:]:
            if not result.stats.history_overflow:
                break
            result = self.attempt(prep, cap_factor)
        return result

    def warm_up(self) -> float:
        """Compile (or load) the event kernel and the fused one it routes long chains to."""
        return super().warm_up() + FUSED_VERLET.warm_up()

    def _warm(self, chain, striker, assemble) -> None:
        asm = assemble(chain, Rod("steel_440c", 0.01, 0.01), striker)
        t_out = np.linspace(0, 1e-6, 3)
        K.integrate(*self.kernel_args(_Probe(asm, 1e-7, 1e-6, t_out)))


class FusedVerlet(Verlet):
    """Velocity Verlet in one fused pass per step (:mod:`granwave.solver.longchain`): the kernel
    :data:`VERLET` routes a long chain without force jumps to, and "auto" from
    :data:`AUTO_FUSED_MIN_BODIES` bodies at an accuracy of :data:`AUTO_FUSED_MIN_ACCURACY` or
    looser (:func:`auto_method`).

    Limits: a wall or a free end, no contact whose force can jump (a linear dashpot), no
    elastic-plastic link (:func:`granwave.solver.longchain.qualifies`). No retry: it keeps no
    wave history. Its runs report the method "verlet" (the scheme is the same).
    """

    name = VERLET_FUSED
    selectable = False

    def supports(self, asm) -> bool:
        return _lc.qualifies(asm)

    def kernel(self, asm) -> str:
        return VERLET_FUSED

    def integrate(self, prep, fused: bool | None = None) -> KernelResult:
        if not _lc.qualifies(prep.asm):
            raise InputError("the fused Verlet kernel needs a chain without force jumps "
                             "(granwave.solver.longchain.qualifies)")
        return KernelResult.of(_lc.integrate_fused(*_lc.kernel_args(
            prep.asm, prep.dt, prep.t_end, prep.t_out, prep.rec_bodies, prep.rec_links)), VERLET_FUSED)

    def retry(self, prep, result: KernelResult) -> KernelResult:
        return result

    def warm_up(self) -> float:
        return Method.warm_up(self)

    def _warm(self, chain, striker, assemble) -> None:
        asm = assemble(chain, Wall("steel_440c"), striker)
        _lc.integrate_fused(*_lc.kernel_args(asm, 1e-7, 1e-6, np.linspace(0, 1e-6, 3),
                                             np.arange(3), np.arange(1, 4)))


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

    def kernel(self, asm) -> str:
        """The wall kernel for Hertz links on a wall or none, the media kernel for the rest."""
        return RK4_WALL if _rk4.wall_kernel(asm) else RK4_MEDIA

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
        if self.kernel(prep.asm) == RK4_WALL:
            return _rk4.kernel_args(prep.asm, prep.dt, prep.t_end, prep.t_out, prep.rec_bodies,
                                    prep.rec_links, outputs, step_control=prep.step_control)
        return _rk4.media_kernel_args(prep.asm, prep.dt, prep.t_end, prep.t_out, prep.rec_bodies,
                                      prep.rec_links, outputs, step_control=prep.step_control)

    def integrate(self, prep) -> KernelResult:
        """Run the routed kernel (:meth:`kernel`). No retry: the media kernel's wave history
        grows as it needs."""
        name = self.kernel(prep.asm)
        kernel = _rk4.integrate_rk4 if name == RK4_WALL else _rk4.integrate_rk4_media
        return KernelResult.of(kernel(*self.kernel_args(prep)), name)

    def _warm(self, chain, striker, assemble) -> None:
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


VERLET: Verlet = REGISTRY["verlet"]  # type: ignore[assignment]
FUSED_VERLET: FusedVerlet = REGISTRY[VERLET_FUSED]  # type: ignore[assignment]
RK4: RungeKutta4 = REGISTRY["rk4"]  # type: ignore[assignment]
#: the methods RunOptions.method names, by name; "auto" is resolved per run by :func:`auto_method`
METHODS: dict[str, Method] = {m.name: m for m in (VERLET, RK4)}

#: "auto" takes the fused Verlet kernel for a long chain without force jumps down to this accuracy
AUTO_FUSED_MIN_ACCURACY = 1e-5
#: ... of at least this many bodies (its comparison with rk4 was measured from 2,000 beads on;
#: method="verlet" takes the fused kernel from granwave.solver.longchain.MIN_BODIES on)
AUTO_FUSED_MIN_BODIES = 500


#: at this accuracy target or finer, "auto" takes rk4 on every medium (see :func:`auto_method`)
AUTO_RK4_MEDIA_MAX_ACCURACY = 1e-4


def auto_method(asm, accuracy: float | None = None) -> Method:
    """The method "auto" takes for an assembly and an ``accuracy`` target (None: the default).

    * A long chain without force jumps (routed to :data:`FUSED_VERLET`) at an accuracy
      of at least :data:`AUTO_FUSED_MIN_ACCURACY`: Verlet, its fused single-pass kernel. Long
      undamped chains on a wall (2,000 and 20,000 beads, touching start, 1 ms, the sensor force
      of beads 10 and 30 against rk4 at 1e-8; kernel time, median of 3): rk4's error is 1.2x its
      accuracy target, the fused Verlet's 1.9x; at equal error the fused Verlet is 1.9-2.4x
      faster at 2e-4 (accuracy 1e-4), 1.15-2x at 2e-5, and rk4 1.2-1.8x faster at 2e-6.
    * A chain on a wall or alone (rk4's wall kernel): rk4.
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
    # (the rule is in terms of the methods' own routing, Method.kernel: auto cannot disagree
    # with the kernel a run then takes)
    if (accuracy is not None and accuracy >= AUTO_FUSED_MIN_ACCURACY
            and asm.n_bodies >= AUTO_FUSED_MIN_BODIES and VERLET.kernel(asm) == VERLET_FUSED):
        return VERLET
    if RK4.kernel(asm) == RK4_WALL:
        return RK4
    if accuracy is None or accuracy <= AUTO_RK4_MEDIA_MAX_ACCURACY:
        return RK4
    return VERLET


#: the old name of :func:`auto_method` (docs and notes cite it)
_auto = auto_method


def get_method(name: str | Method) -> Method:
    """The registered method called ``name`` (:data:`REGISTRY`; an error lists those
    ``RunOptions.method`` names)."""
    if isinstance(name, Method):
        return name
    try:
        return REGISTRY[name]
    except (KeyError, TypeError):
        raise InputError(f"method must be one of auto, {', '.join(METHODS)}, got {name!r}") from None


def resolve_method(name: str | Method, asm, medium=None, accuracy: float | None = None) -> Method:
    """The method a run uses: ``"auto"`` is the fastest for the medium and the ``accuracy``
    target (:func:`auto_method`)."""
    if name == "auto":
        return auto_method(asm, accuracy)
    method = get_method(name)
    if not method.supports(asm):
        kind = type(medium).__name__ if medium is not None else "this medium"
        ok = [m.name for m in METHODS.values() if m.supports(asm)]
        raise InputError(f"method {method.name!r} does not support a {kind}; use "
                         f"{' or '.join(ok)} or auto")
    return method


def kernels_cached() -> bool:
    """Whether the kernels are in numba's disk cache (loaded in ~0.01 s, not compiled for ~20 s)."""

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


__all__ = ["FUSED_VERLET", "HISTORY_CAP_FACTORS", "KERNELS", "METHODS", "REGISTRY", "RK4", "VERLET",
           "FusedVerlet", "KernelResult", "Method", "RunStats", "RungeKutta4", "StepPlan", "Verlet",
           "auto_method", "choose_time_step", "get_method", "kernels_cached", "resolve_method",
           "warm_up"]
