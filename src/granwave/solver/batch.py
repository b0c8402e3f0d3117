"""Many runs at once: the compiled kernels over a batch of configurations, on GIL-free threads.

:func:`run_batch` takes a list of :class:`granwave.config.Run` and returns, for each, either the
scalar metrics of :func:`granwave.metrics.waves.summary` (and optionally the sensor force history) or
the error that made it fail. It is the one entrance for many runs (sweeps, explore, the fit).

Each run is prepared in Python by :func:`granwave.solver.simulate.prepare_run`, the preparation
of :func:`granwave.simulate` (validation, assembly and the method, ~0.04 ms, holding the GIL), and
routed by its method (:meth:`granwave.solver.methods.Method.kernel`), as :func:`granwave.simulate`
routes it: only how the runs of one kernel are handed to it differs (:data:`BATCH_PATHS`). Runs of
rk4's wall kernel are packed, up to ``CHUNK_POINTS`` of one shape at a time, into rows of 2-D
arrays and handed to the process-wide pool of kernel threads
(:func:`granwave.core.workers.kernel_pool`), where :func:`_rk4_rows` integrates them and computes
their metrics without the GIL while the caller prepares the next ones; runs of Verlet's event
kernel are integrated together afterwards by :func:`_integrate_many`, and those that overflowed its
wave history are retried by their method (:meth:`~granwave.solver.methods.Method.retry`, as in
:func:`granwave.simulate`); every other kernel (rk4's media kernel, the fused Verlet) runs one run
per call of :meth:`~granwave.solver.methods.Method.integrate` on the threads. One process, as many
threads as asked, no pickling and no recompilation per batch (the kernels are compiled once per
machine and then loaded from numba's on-disk cache). Runs measured on another sensor kind than
the force, and runs of 0 beads, are simulated (:func:`granwave.simulate`) and measured by
:func:`granwave.metrics.waves.summary`.

The checks are those of :func:`granwave.solver.simulate.simulate` (same thresholds, same messages):
a run that :func:`simulate` would reject fails here with the same message; its warnings are kept
as text. The metrics are computed on the raw arrays (no Dataset) by the same rules as
:mod:`granwave.analysis`; ``tests/test_sweep.py`` checks that they equal ``summary(simulate(...))``.
"""

from __future__ import annotations

import itertools
import math
import threading
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit
from numba.typed import List as TypedList

from granwave.config import build_run
from granwave.core import layout as L
from granwave.core import workers as _workers
from granwave.core.errors import UnderResolvedWarning
from granwave.core.jit import tie_cache_to
from granwave.metrics import HISTORY_OUTPUTS, SCALAR_METRICS, scalar_metrics
from granwave.metrics import measure as M
from granwave.metrics import rules as R
from granwave.metrics.pulses import Pulse, contact_interval, find_pulses
from granwave.metrics.rules import DEFAULT_CONTACT_LEVEL, DEFAULT_MIN_SEPARATION, DEFAULT_THRESHOLD
from granwave.metrics.waves import summary
from granwave.solver import kernels as K
from granwave.solver import records
from granwave.solver import rk4 as RK4
from granwave.solver.methods import RK4_WALL, VERLET, VERLET_EVENTS, KernelResult, RunStats
from granwave.solver.records import Controls, Ground, Model
from granwave.solver.simulate import PreparedRun, check_run, judge_run, prepare_run, simulate, step_taken

# ----------------------------------------------------------------------------------------------
# the compiled batch loop


@njit(nogil=True, cache=True)
def _integrate_one(args, outs, i):  # pragma: no cover - compiled
    """Integrate configuration ``args[i]`` into the buffers ``outs[i]`` (releases the GIL)."""
    out = K.integrate(*args[i])
    ou, of, otop, oe, ostats, oovl = outs[i]
    ou[:, :] = out.u
    of[:, :] = out.f
    otop[:, :] = out.top
    oe[:, :] = out.e
    ostats[:] = out.stats
    oovl[:] = out.max_overlap
    return 0


_KERNEL_LOADED = False


def _load_kernel_first() -> None:
    """Load ``kernels.integrate`` itself before :func:`_integrate_one` is first called.

    The compiled batch function binds its call to ``integrate`` to the copy already loaded in the
    process, if there is one. Loading it first, always, makes every process (and
    :func:`granwave.simulate`) run the same machine code, so that results are bitwise equal
    whichever process computes a point (with ``fastmath`` contraction, two compilations of the
    same kernel may differ in the last bit).
    """
    global _KERNEL_LOADED
    if not _KERNEL_LOADED:
        VERLET.warm_up()
        _KERNEL_LOADED = True


def _integrate_many(args, outs, threads: int) -> None:
    """Integrate every configuration of ``args`` on ``threads`` GIL-free threads.

    (A ``prange`` loop over a typed list of tuples silently writes into copies in numba 0.6x, so
    the threads are plain Python threads, each calling the ``nogil`` kernel on the next index.)
    """
    _load_kernel_first()

    def chunk(i0, i1):
        for i in range(i0, i1):
            _integrate_one(args, outs, i)

    _on_threads(chunk, len(args), threads, 1)


def _on_threads(chunk, n: int, threads: int, step: int) -> None:
    """Call ``chunk(i0, i1)`` over 0..n in pieces of ``step`` on ``threads`` Python threads.

    The chunks are GIL-free compiled calls, so the threads run on all cores; an exception in one
    is raised here after all have stopped.
    """
    if threads <= 1 or n <= 1:
        chunk(0, n)
        return
    counter = itertools.count(0, step)
    errors: list[BaseException] = []

    def work():
        try:
            while (i := next(counter)) < n:
                chunk(i, min(i + step, n))
        except BaseException as e:  # pragma: no cover - kernel crash
            errors.append(e)

    pool = [threading.Thread(target=work, daemon=True) for _ in range(min(threads, n))]
    for t in pool:
        t.start()
    for t in pool:
        t.join()
    if errors:
        raise errors[0]


def _finish_rk4(p: PreparedRun, stats, x, medium_overlap, hist_rows, histories,
                missing_sensor) -> PointResult:
    """A :class:`PointResult` from a row of :func:`_rk4_rows` (the rules and messages of _finish)."""
    stats = RunStats.from_array(stats)
    try:  # in the order of _finish: the run's checks, then the sensor, then the pulses
        omega_dt = stats.max_omega_h if p.step_control else float(x[L.OMEGA_DT])
        check = judge_run(p, stats, omega_dt, 0.0, bool(x[L.FINITE]),
                          float(x[L.OVERLAP_RATIO]), float(x[L.ENERGY_BALANCE]))
        if not p.sensors:
            raise ValueError("the run has no sensor (a chain of 0 beads): no wave metrics")
        if missing_sensor is not None:
            raise ValueError(f"sensor {missing_sensor} was not recorded; recorded sensors: "
                             f"{list(p.sensors)}")
        status = int(x[L.MEASURE_STATUS])
        if status != R.OK:
            raise ValueError(R.STATUS_TEXT[status])
    except Exception as e:
        return PointResult(None, _error_text(e))

    def pulse(k):  # a Pulse from its (time, peak) slots, None where absent (NaN)
        return None if math.isnan(x[k]) else Pulse(float(x[k]), float(x[k + 1]))

    metrics = _metrics_dict(pulse(L.INC_TIME), pulse(L.PSW_TIME), pulse(L.SSW_TIME),
                            x[L.CONTACT_END] - x[L.CONTACT_START], medium_overlap,
                            x[L.MAX_LAST_BEAD_DISP],
                            x[L.MAX_MEDIUM_DISP], check.energy_balance_error,
                            step_taken(p, stats), stats.steps, x[L.SENSOR_PRELOAD])
    hist = {}
    if "sensor_force" in histories:
        hist["sensor_force"] = hist_rows[0]
    if "medium_force" in histories:
        hist["medium_force"] = hist_rows[1]
    return PointResult(metrics, None, list(check.warnings), hist, p.t_out)


class _Rows(NamedTuple):
    """What differs between the packed runs of :func:`_rk4_rows`: row i is run i's."""

    mass: np.ndarray
    fext: np.ndarray
    u0: np.ndarray
    v0: np.ndarray
    lk: np.ndarray
    lgam: np.ndarray
    lalp: np.ndarray
    radii: np.ndarray
    clip: np.ndarray
    term: np.ndarray
    tk: np.ndarray
    tgam: np.ndarray
    talp: np.ndarray
    dt: np.ndarray
    control: np.ndarray  # the step control's omega * h (0: fixed steps)
    col_a: np.ndarray  # the sensor's two recorded links
    col_b: np.ndarray
    static_load: np.ndarray
    impact_energy: np.ndarray
    min_dynamic: np.ndarray
    travel_ratio: np.ndarray


class _Shared(NamedTuple):
    """What the packed runs of :func:`_rk4_rows` share (one shape, one output grid)."""

    lkind: np.ndarray  # every interior link a Hertz contact (the wall kernel's assemblies)
    lep: np.ndarray  # no elastic-plastic link (the wall kernel's assemblies)
    empty: np.ndarray  # no d'Alembert medium
    n_chain_links: int
    medium_link: int
    t_end: float
    t_out: np.ndarray
    rec_bodies: np.ndarray
    rec_links: np.ndarray
    first_bead_col: int
    threshold: float
    min_separation: float
    level: float
    keep_histories: bool


class _RowOutputs(NamedTuple):
    """The buffers :func:`_rk4_rows` fills, one row per run."""

    meas: np.ndarray  # (run, N_MEASURES) granwave.core.layout measure slots
    stats: np.ndarray  # (run, N_STATS)
    medium_overlap: np.ndarray  # (run,)
    sensor_hist: np.ndarray  # (run or 0, time)
    medium_hist: np.ndarray  # (run or 0, time)


@njit(nogil=True, cache=True)
def _rk4_rows(i0, i1, rows, shared, outs):  # pragma: no cover
    """Kernel and metrics of the packed runs i0..i1-1 (one row each), without the GIL.

    ``rows`` (:class:`_Rows`) and ``shared`` (:class:`_Shared`) are the runs' assemblies and
    controls; the outputs (:class:`_RowOutputs`) are rows of ``meas``
    (:mod:`granwave.core.layout` measure slots), ``stats``, the largest medium overlap and, if
    ``keep_histories``, the sensor and medium force histories.
    """
    r = rows
    s = shared
    for i in range(i0, i1):
        model = Model(r.mass[i], r.fext[i], s.lkind, r.lk[i], r.lgam[i], r.lalp[i], s.lep,
                      s.n_chain_links, s.n_chain_links + 1, r.clip[i])
        ground = Ground(r.term[i], r.tk[i], r.tgam[i], r.talp[i], 0.0, s.medium_link, s.empty,
                        s.empty, s.empty, s.empty, 0.0, False)
        controls = Controls(r.dt[i], s.t_end, s.t_out, s.rec_bodies, s.rec_links, 0, 10,
                            r.control[i], 1, 0.0, 0.0, 0.0, 0.0)
        out = RK4.integrate_rk4(model, ground, r.u0[i], r.v0[i], controls)
        detection = M.Detection(r.col_a[i], r.col_b[i], s.first_bead_col, r.static_load[i],
                                s.threshold, s.min_separation, r.min_dynamic[i],
                                r.travel_ratio[i], s.level)
        checks = M.Checks(r.mass[i], r.lk[i], r.tk[i], r.term[i] == L.TERM_WALL, r.radii[i],
                          r.impact_energy[i], r.dt[i])
        m, sf = M.measure(s.t_out, out.f, out.top, out.u, out.e_steps, out.max_overlap,
                          detection, checks)
        outs.meas[i, :] = m
        outs.stats[i, :] = out.stats
        outs.medium_overlap[i] = out.max_overlap[s.medium_link]
        if s.keep_histories:
            outs.sensor_hist[i, :] = sf
            outs.medium_hist[i, :] = out.top[:, L.TOP_FORCE]
    return 0


def _pack_rk4(preps: list[PreparedRun], sensor, histories):
    """The packed inputs and output buffers of :func:`_rk4_rows` for runs of one shape:
    (rows, shared, outputs, the sensors not recorded)."""
    p0 = preps[0]
    n = len(preps)
    nout = p0.t_out.shape[0]

    def stack(name):
        return np.stack([getattr(p.asm, name) for p in preps])

    def col(name, dtype=float):
        return np.array([getattr(p.asm, name) for p in preps], dtype=dtype)

    cols = p0.rec_links.tolist()
    sens = [(p.sensors[0] if p.sensors else -1) if sensor is None else int(sensor)
            for p in preps]
    ok = [bool(p.sensors) and s in p.sensors for p, s in zip(preps, sens, strict=True)]
    mass = stack("mass")
    rows = _Rows(
        mass, stack("fext"), stack("u0"), stack("v0"), stack("lk"), stack("lgam"),
        stack("lalp"), stack("radii"), col("clip", bool), col("term", np.int64), col("tk"),
        col("tgam"), col("talp"), np.array([p.dt for p in preps]),
        np.array([p.step_control for p in preps]),
        np.array([cols.index(s) if o else 0 for s, o in zip(sens, ok, strict=True)]),
        np.array([cols.index(s + 1) if o else 0 for s, o in zip(sens, ok, strict=True)]),
        col("static_load"), 0.5 * mass[:, 0] * col("impact_velocity") ** 2,
        np.array([p.min_dynamic_force(s) if o else 0.0
                  for p, s, o in zip(preps, sens, ok, strict=True)]),
        np.array([p.travel_ratio(s) if o else 0.0
                  for p, s, o in zip(preps, sens, ok, strict=True)]))
    nb = p0.asm.n_bodies
    shared = _Shared(
        np.full(nb + 1, L.HERTZ, dtype=np.int64), np.zeros((nb + 1, 2)), np.zeros(0),
        int(p0.asm.n_chain_links), int(p0.asm.medium_link), float(p0.t_end), p0.t_out,
        p0.rec_bodies, p0.rec_links, int(np.searchsorted(p0.rec_bodies, 1)), DEFAULT_THRESHOLD,
        DEFAULT_MIN_SEPARATION, DEFAULT_CONTACT_LEVEL, bool(histories))
    nh = n if histories else 0
    outs = _RowOutputs(np.zeros((n, L.N_MEASURES)), np.zeros((n, L.N_STATS)), np.zeros(n),
                       np.zeros((nh, nout)), np.zeros((nh, nout)))
    missing = [None if o else s for s, o in zip(sens, ok, strict=True)]
    return rows, shared, outs, missing


#: points per compiled call of the pipeline (fewer for small batches, so that every thread works)
CHUNK_POINTS = 64


class _Rk4Pipeline:
    """Runs of method rk4 packed into chunks and integrated on the kernel threads while the
    caller goes on preparing the next runs (the preparation holds the GIL, the kernel does not).

    While a pipeline is open the interpreter's switch interval is short
    (:func:`granwave.core.workers.shorten_switch_interval`), so that a kernel thread returning from a
    chunk is not kept waiting for the GIL for the default 5 ms.
    """

    def __init__(self, sensor, histories, threads: int, n_runs: int):
        self.sensor = sensor
        self.histories = histories
        self.threads = threads
        self.chunk = max(8, min(CHUNK_POINTS, math.ceil(n_runs / (4 * threads))))
        self.pool = _workers.kernel_pool(threads) if threads > 1 else None
        self.pending: dict[tuple, list[tuple[int, PreparedRun]]] = {}
        self.jobs: list = []
        if self.pool is not None:
            _workers.shorten_switch_interval()

    def add(self, i: int, p: PreparedRun) -> None:
        key = (p.asm.n_bodies, p.t_end, p.t_out.shape[0], p.output_interval,
               tuple(p.rec_bodies.tolist()), tuple(p.rec_links.tolist()))
        members = self.pending.setdefault(key, [])
        members.append((i, p))
        if len(members) >= self.chunk:
            self._submit(self.pending.pop(key))

    def _submit(self, members) -> None:
        rows, shared, outs, missing = _pack_rk4([p for _, p in members], self.sensor,
                                                self.histories)
        n = len(members)
        if self.pool is None:
            _rk4_rows(0, n, rows, shared, outs)
            fut = None
        else:
            fut = self.pool.submit(_rk4_rows, 0, n, rows, shared, outs)
        self.jobs.append((members, outs, missing, fut))

    def results(self):
        """(index, PointResult) of every run added, once all chunks are done."""
        try:
            for members in self.pending.values():
                self._submit(members)
            self.pending = {}
            for members, outs, missing, fut in self.jobs:
                if fut is not None:
                    fut.result()
                meas, stats, overlap, sensor_hist, medium_hist = outs
                for k, (i, p) in enumerate(members):
                    hist = (sensor_hist[k], medium_hist[k]) if self.histories else None
                    yield i, _finish_rk4(p, stats[k], meas[k], overlap[k], hist, self.histories,
                                         missing[k])
        finally:
            self.close()

    def close(self) -> None:
        if self.pool is not None:
            self.pool = None
            _workers.restore_switch_interval()


# the compiled batch functions inline the kernels and the metrics: their edits recompile them
tie_cache_to(_integrate_one, K, L, records)
tie_cache_to(_rk4_rows, RK4, K, M, R, L, records)


def _normalise(x):
    if isinstance(x, np.ndarray):
        return np.ascontiguousarray(x)
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    return float(x)


# ----------------------------------------------------------------------------------------------
# the routing: the method's kernel (as in simulate), and how the batch hands runs to it

PACKED = "packed rows"
LISTED = "typed list"
ONE_BY_ONE = "one per call"
#: how the batch integrates the runs of a kernel (:meth:`granwave.solver.methods.Method.kernel`):
#: rk4's wall kernel in packed rows with their metrics (:class:`_Rk4Pipeline`), Verlet's event
#: kernel over a typed list of its arguments (:func:`_integrate_many`, then the method's retry),
#: any other kernel one run per call of its method's ``integrate`` (retry included)
BATCH_PATHS = {RK4_WALL: PACKED, VERLET_EVENTS: LISTED}


def route(p: PreparedRun) -> tuple[str, str]:
    """The kernel of a prepared run (its method's routing, the same as :func:`granwave.simulate`'s)
    and the batch path that feeds it (:data:`BATCH_PATHS`)."""
    kernel = p.method.kernel(p.asm)
    return kernel, BATCH_PATHS.get(kernel, ONE_BY_ONE)


# ----------------------------------------------------------------------------------------------
# one configuration: preparation (the checks of simulate) and the post-processing


def prepare(run, record: str = "sensors") -> PreparedRun:
    """The validation and set-up of :func:`granwave.simulate` for one :class:`Run` (no kernel)."""
    return prepare_run(run.chain, run.medium, run.striker, run.options, record=record)


def metrics(t, sensor_force, medium_force, medium_disp, u_beads, static_load, max_med_overlap,
            balance, dt, steps, min_dynamic=0.0, travel_ratio=0.0) -> dict:
    """The scalar metrics of :func:`granwave.metrics.waves.summary` from raw arrays (same rules).

    ``u_beads``: displacements of the recorded beads, the last bead last; ``min_dynamic`` and
    ``travel_ratio``: the detection floors of the sensor (:mod:`granwave.metrics.rules`).
    """
    inc, psw, ssw = find_pulses(t, sensor_force, min_dynamic=min_dynamic,
                                travel_ratio=travel_ratio)
    start, end = contact_interval(t, medium_force, static_load)
    ext = np.zeros(3)
    R.displacement_extremes(np.ascontiguousarray(u_beads), 0, u_beads.shape[1] - 1, ext)
    mmd = R.largest_change(np.ascontiguousarray(medium_disp))
    return _metrics_dict(inc, psw, ssw, end - start, max_med_overlap, ext[1], mmd, balance,
                         dt, steps, float(sensor_force[0]))


def _metrics_dict(inc: Pulse, psw: Pulse | None, ssw: Pulse | None, contact_time, max_med_overlap,
                  last_bead, mmd, balance, dt, steps, preload) -> dict:
    """The metrics of :data:`granwave.metrics.SCALAR_METRICS` from the detected pulses and scalars
    (those over every bead are not recorded in batches; ``last_bead``: the last bead's largest
    displacement toward the medium)."""
    def get(p: Pulse | None, attr: str):
        return None if p is None else getattr(p, attr)

    return {
        "incident_peak_N": inc.peak,
        "incident_time_s": inc.time,
        "psw_peak_N": get(psw, "peak"),
        "psw_time_s": get(psw, "time"),
        "psw_tof_s": None if psw is None else psw.time - inc.time,
        "psw_ratio": None if psw is None else psw.peak / inc.peak,
        "ssw_peak_N": get(ssw, "peak"),
        "ssw_time_s": get(ssw, "time"),
        "ssw_tof_s": None if ssw is None else ssw.time - inc.time,
        "ssw_ratio": None if ssw is None else ssw.peak / inc.peak,
        "sensor_preload_N": float(preload),
        "wall_contact_time_s": None if math.isnan(contact_time) else float(contact_time),
        "max_wall_penetration_m": float(max_med_overlap),
        "max_last_bead_displacement_m": float(last_bead),
        "max_medium_displacement_m": float(mmd),
        "energy_balance_error": balance,
        "dt_s": float(dt),
        "steps": int(steps),
        "restitution": None,
    }


# ----------------------------------------------------------------------------------------------
# the batch


@dataclass
class PointResult:
    """Outcome of one run of a batch: metrics (or None if it failed), error, warnings, histories,
    and the method and kernel that integrated it (the ``method`` and ``kernel`` attributes of
    :func:`granwave.simulate`'s Dataset; None where the run failed before its kernel)."""

    metrics: dict | None
    error: str | None = None
    warnings: list[str] = field(default_factory=list)
    histories: dict[str, np.ndarray] = field(default_factory=dict)
    t: np.ndarray | None = None
    method: str | None = None
    kernel: str | None = None


def _error_text(e: BaseException) -> str:
    msg = str(e.args[0]) if isinstance(e, KeyError) and e.args else str(e)
    return f"{type(e).__name__}: {msg}"


def _run_compiled(
    runs: Sequence,
    *,
    histories: Sequence[str] = (),
    threads: int | None = None,
    sensor: int | None = None,
) -> list[PointResult]:
    """Integrate ``runs`` (``granwave.config.Run`` objects or exceptions) together.

    An element that is an exception (a point whose options could not be built) comes back as a
    failed :class:`PointResult` carrying its message, as does a run that fails a check.

    Parameters
    ----------
    histories : sequence of {"sensor_force", "medium_force"}
        Histories to return on top of the metrics (``sensor_force`` of the metrics sensor).
    threads : int, optional
        Numba threads for the batch (default: all of numba's, i.e. all cores).
    sensor : int, optional
        Sensor the wave metrics use (default: each run's first sensor).
    """
    for h in histories:
        if h not in HISTORY_OUTPUTS:
            raise ValueError(f"histories: unknown history {h!r}; known: {', '.join(HISTORY_OUTPUTS)}")
    out: list[PointResult | None] = [None] * len(runs)
    n_threads = _workers.default_threads() if threads is None else max(1, int(threads))
    # runs of rk4's wall kernel go to the kernel threads in chunks as soon as they are prepared;
    # the others are integrated afterwards (BATCH_PATHS)
    pipe = _Rk4Pipeline(sensor, histories, n_threads, len(runs))
    preps: list[tuple[int, PreparedRun]] = []  # Verlet's event kernel
    single: list[tuple[int, PreparedRun]] = []  # the other kernels, one run per call
    kernels: dict[int, tuple[str, str]] = {}  # (method, kernel) of each run prepared
    try:
        for i, run in enumerate(runs):
            if isinstance(run, BaseException):
                out[i] = PointResult(None, _error_text(run))
                continue
            if run.chain.n_beads == 0:  # the single-ball test: its restitution, in Python
                out[i] = _single_ball(run, histories)
                continue
            try:
                p = prepare(run)
            except Exception as e:  # a bad parameter combination: record it, go on
                out[i] = PointResult(None, _error_text(e))
                continue
            kernel, path = route(p)
            kernels[i] = (p.method.name, kernel)
            if path == PACKED:
                pipe.add(i, p)
            elif path == LISTED:
                preps.append((i, p))
            else:
                single.append((i, p))
        for i, r in pipe.results():
            out[i] = r
    finally:
        pipe.close()
    if single:  # one run per call of its method on the threads (the kernels release the GIL)
        done: list = [None] * len(single)

        def chunk(i0, i1):
            for k in range(i0, i1):
                done[k] = single[k][1].method.integrate(single[k][1])

        _on_threads(chunk, len(single), n_threads, 1)
        for (i, p), r in zip(single, done, strict=True):
            kernels[i] = (p.method.name, r.kernel)
            out[i] = _finish(p, (r.u, r.f, r.top, r.energies_steps, r.stats, r.max_overlap),
                             histories, sensor)
    if preps:
        args = TypedList()
        outs = TypedList()
        for _, p in preps:
            nout = p.t_out.shape[0]
            nb = p.asm.n_bodies
            model, ground, u0, v0, controls = p.kernel_args()
            args.append((Model(*(_normalise(x) for x in model)),
                         Ground(*(_normalise(x) for x in ground)), _normalise(u0),
                         _normalise(v0), Controls(*(_normalise(x) for x in controls))))
            outs.append((np.zeros((nout, p.rec_bodies.shape[0])),
                         np.zeros((nout, p.rec_links.shape[0])), np.zeros((nout, 2)),
                         np.zeros((nout, K.N_ENERGY)), np.zeros(L.N_STATS), np.zeros(nb + 1)))
        _integrate_many(args, outs, n_threads)
        for (i, p), buf in zip(preps, outs, strict=True):
            out[i] = _finish(p, _retried(p, buf), histories, sensor)
    for i, (method, kernel) in kernels.items():
        out[i].method, out[i].kernel = method, kernel  # type: ignore[union-attr]
    return out  # type: ignore[return-value]


def _retried(p: PreparedRun, buf):
    """The buffers of a run of the typed-list path, after its method's retry where the first
    attempt overflowed the kernel's wave history (as :meth:`Method.integrate` does for
    :func:`granwave.simulate`)."""
    u, f, top, e, stats, max_overlap = buf
    if not stats[L.HISTORY_OVERFLOW]:
        return buf
    first = KernelResult(u, None, f, top, e, e, RunStats.from_array(stats), max_overlap,
                         VERLET_EVENTS)
    r = p.method.retry(p, first)
    return r.u, r.f, r.top, r.energies_steps, r.stats, r.max_overlap


def _finish(p: PreparedRun, buf, histories, sensor) -> PointResult:
    u, f, top, e, stats, max_overlap = buf
    stats = stats if isinstance(stats, RunStats) else RunStats.from_array(stats)
    try:
        check = check_run(p, stats, max_overlap, f, e)
        balance, warn = check.energy_balance_error, list(check.warnings)
        if not p.sensors:
            raise ValueError("the run has no sensor (a chain of 0 beads): no wave metrics")
        s = p.sensors[0] if sensor is None else int(sensor)
        if s not in p.sensors:
            raise ValueError(f"sensor {s} was not recorded; recorded sensors: {list(p.sensors)}")
        links = {int(c): k for k, c in enumerate(p.rec_links)}
        sf = 0.5 * (f[:, links[s]] + f[:, links[s + 1]])
        beads = p.rec_bodies > 0
        m = metrics(p.t_out, sf, top[:, 1], top[:, 0], u[:, beads], p.asm.static_load,
                    max_overlap[p.asm.medium_link], balance, step_taken(p, stats), stats.steps,
                    p.min_dynamic_force(s), p.travel_ratio(s))
    except Exception as e:
        return PointResult(None, _error_text(e))
    hist = {}
    if "sensor_force" in histories:
        hist["sensor_force"] = sf
    if "medium_force" in histories:
        hist["medium_force"] = top[:, 1].copy()
    return PointResult(m, None, warn, hist, p.t_out)


def _single_ball(run, histories) -> PointResult:
    """A run of 0 beads (the Appendix's single-ball test): the metrics of
    :func:`granwave.metrics.waves.summary` (restitution, contact), no wave metrics."""
    ds = None
    try:
        if "sensor_force" in histories:
            raise ValueError("sensor_force: a chain of 0 beads has no sensor")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ds = simulate(run, record="all")
        got = summary(ds)
    except Exception as e:
        return PointResult(None, _error_text(e), **_method_of(ds))
    metrics = {k: got.get(k) for k in scalar_metrics(run.options.sensor_kind)}
    hist = {"medium_force": ds.medium_force.values} if "medium_force" in histories else {}
    return PointResult(metrics, None, [str(w.message) for w in caught], hist, ds.time.values,
                       **_method_of(ds))


def _method_of(ds) -> dict:
    """The method and kernel of a simulated run (none if it did not run)."""
    return {} if ds is None else {"method": ds.attrs["method"], "kernel": ds.attrs["kernel"]}


def run_batch(runs, *, histories=(), threads: int | None = None, sensor: int | None = None) -> list:
    """Many runs at once: a :class:`PointResult` (metrics, error, warnings, histories) per run.

    Runs measured on the sensor force go to the compiled batch (:func:`_run_compiled`); runs whose
    ``options.sensor_kind`` is another kind are simulated one by one (``record="sensors"``) and measured by
    :func:`granwave.metrics.waves.summary` on their own kind (the peaks named in its unit:
    :func:`granwave.metrics.scalar_metrics`), the rest go to the batch; the results come back in the
    order of ``runs``. The ``sensor_force`` history is the force in either case.
    """
    runs = list(runs)
    other = [i for i, r in enumerate(runs)
             if not isinstance(r, BaseException) and r.options.sensor_kind != "force"]
    if not other:
        return _run_compiled(runs, histories=histories, threads=threads, sensor=sensor)
    rest = [i for i in range(len(runs)) if i not in set(other)]
    out: list = [None] * len(runs)
    if rest:
        for i, r in zip(rest, _run_compiled([runs[i] for i in rest], histories=histories,
                                    threads=threads, sensor=sensor), strict=True):
            out[i] = r
    for i in other:
        out[i] = _simulated_point(runs[i], histories, sensor)
    return out


def _simulated_point(run, histories, sensor):
    """The :class:`~granwave.solver.batch.PointResult` of one run measured on its sensor kind."""
    for h in histories:
        if h not in HISTORY_OUTPUTS:
            raise ValueError(f"histories: unknown history {h!r}; known: {', '.join(HISTORY_OUTPUTS)}")
    ds = None
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ds = simulate(run, record="sensors")
        got = summary(ds, sensor)
        s = got.get("sensor")
        hist = {}
        if "sensor_force" in histories:
            if s is None:
                raise ValueError("sensor_force: the run has no sensor")
            hist["sensor_force"] = ds.sensor_force.sel(sensor=s).values
        if "medium_force" in histories:
            hist["medium_force"] = ds.medium_force.values
    except Exception as e:
        return PointResult(None, _error_text(e), **_method_of(ds))
    metrics = {k: got.get(k) for k in scalar_metrics(run.options.sensor_kind)}
    # (the warnings of the batch's points: the run checks', not the yield onset's)
    warned = [str(w.message) for w in caught if issubclass(w.category, UnderResolvedWarning)]
    return PointResult(metrics, None, warned, hist, ds.time.values, **_method_of(ds))


def warm_up() -> None:
    """Compile (or load from numba's cache) the batch kernel."""

    run_batch([build_run({"beads": 2, "t_end": 2e-5, "sensor": [1], "method": m})
               for m in ("verlet", "rk4")], threads=1)


__all__ = ["BATCH_PATHS", "HISTORY_OUTPUTS", "SCALAR_METRICS", "PointResult", "metrics", "prepare",
           "route", "run_batch", "warm_up"]
