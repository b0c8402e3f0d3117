"""Running a sweep: batches of points on local worker processes or a Dask cluster, written as they finish.

Executors (same results, bit for bit):

* ``"local"`` (default): one worker process per core, each preparing and integrating pieces of
  the batches on its one thread; this process writes each finished batch into the store. The
  workers are forked (Linux; they share the loaded kernel) by the first sweep that needs them and
  kept for the next ones. With one worker (``workers=1``) everything runs in this process; where
  fork is unavailable the workers are threads.
* ``"dask"``: an embedded ``dask.distributed.LocalCluster`` (one single-threaded worker process
  per core).
* ``"tcp://HOST:PORT"`` (or a ``distributed.Client``): an existing Dask cluster, e.g. started by
  dask-jobqueue on SLURM. Workers need granwave installed; they compute, the client writes.

A worker that dies mid-batch loses nothing: the scheduler reruns its task elsewhere and only the
client writes the store, region by region, so a point is never duplicated. A point whose run fails
is recorded (``failed``, ``error``) and the sweep goes on.
"""

from __future__ import annotations

import functools
import json
import math
import shutil
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from granwave.core import workers as _workers
from granwave.core.errors import InputError
from granwave.solver.batch import prepare, run_batch, warm_up
from granwave.study.sweep import store as S
from granwave.study.sweep.spec import SweepSpec, load_spec

#: points per batch (= per chunk of the store): about four batches per worker, but at least
#: MIN_BATCH (a chunk write costs about a millisecond whatever its size) unless that would leave a
#: worker idle, and at most MAX_BATCH (a killed sweep loses at most one batch per worker)
MIN_BATCH = 256
MAX_BATCH = 2048


def batch_points(n_points: int, workers: int) -> int:
    """The default number of points per batch (see MIN_BATCH, MAX_BATCH)."""
    per_worker = math.ceil(n_points / workers)
    return max(1, min(MAX_BATCH, max(math.ceil(n_points / (4 * workers)),
                                     min(MIN_BATCH, per_worker))))


@functools.lru_cache(maxsize=8)
def _spec_from_json(text: str) -> SweepSpec:
    d = json.loads(text)
    d["outputs"] = d.get("outputs")
    return SweepSpec.from_dict(d, validate=False)


def compute_points(spec_json: str, points, threads: int = 1) -> dict:
    """Run the sweep points ``points`` (flat indices) of the sweep ``spec_json``.

    Returns plain arrays (what a Dask worker sends back): one float array per scalar output (NaN
    where absent or failed), ``failed`` (bool), ``error`` and ``warning`` (lists of str), and one
    (n, time) array per history. Never raises for a failing point.
    """
    spec = _spec_from_json(spec_json)
    runs = []
    for p in points:
        try:
            runs.append(spec.run(int(p)))
        except Exception as e:  # a bad combination of parameters: recorded as failed
            runs.append(e)
    # (granwave.results.sensors.run_batch: the compiled batch, or a simulation for another sensor kind)
    res = run_batch(runs, histories=spec.histories, threads=threads, sensor=spec.sensor)
    n = len(points)
    out: dict = {name: np.full(n, np.nan) for name in spec.outputs}
    out["failed"] = np.zeros(n, bool)
    out["error"] = [""] * n
    out["warning"] = [""] * n
    nt = None
    for k, r in enumerate(res):
        if r.metrics is None:
            out["failed"][k] = True
            out["error"][k] = r.error or "failed"
            continue
        for name in spec.outputs:
            v = r.metrics[name]
            out[name][k] = math.nan if v is None else float(v)
        out["warning"][k] = "; ".join(r.warnings)
        if r.t is not None:
            nt = r.t.size
    for name in spec.histories:
        if nt is None:
            nt = _time_axis(spec).size
        h = np.full((n, nt), np.nan)
        for k, r in enumerate(res):
            if r.metrics is not None:
                h[k] = r.histories[name]
        out[name] = h
    return out


def _time_axis(spec: SweepSpec) -> np.ndarray:
    return prepare(spec.run(0)).t_out


def _dask_task(spec_json: str, points) -> dict:
    """The task a Dask worker runs: one batch on one thread (the worker's slot)."""
    return compute_points(spec_json, points, threads=1)


def _as_completed(futures):
    pending = set(futures)
    while pending:
        done, pending = wait(pending, return_when=FIRST_COMPLETED)
        yield from done


class _InProcess:
    """One worker: batches prepared and integrated one after another on one thread of this
    process (no start-up cost; what a sweep of a few points or ``--workers 1`` wants)."""

    def __init__(self):
        self.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="granwave-sweep")

    def submit(self, spec_json, points, key):
        return self.pool.submit(compute_points, spec_json, points, 1)

    as_completed = staticmethod(_as_completed)

    def close(self, cancel: bool = False):
        self.pool.shutdown(wait=not cancel, cancel_futures=cancel)


class _ThreadPool:
    """Where workers cannot be forked: batches prepared by two Python threads and integrated on
    ``workers`` GIL-free kernel threads (:func:`granwave.solver.batch.run_batch`)."""

    def __init__(self, workers: int):
        self.workers = workers
        self.pool = ThreadPoolExecutor(max_workers=2, thread_name_prefix="granwave-sweep")

    def submit(self, spec_json, points, key):
        return self.pool.submit(compute_points, spec_json, points, self.workers)

    as_completed = staticmethod(_as_completed)
    close = _InProcess.close


#: points per task of the local worker processes (a store batch is split into such pieces)
PIECE_POINTS = 64


def _merge(parts: list[dict]) -> dict:
    """One :func:`compute_points` result from those of consecutive pieces of its points."""
    return {k: (sum((p[k] for p in parts), []) if isinstance(v, list)
                else np.concatenate([p[k] for p in parts]))
            for k, v in parts[0].items()}


class _LocalPool:
    """Batches on ``workers`` worker processes, each batch prepared and integrated by one of them.

    Processes, not threads: the preparation of a run is Python (it holds the GIL); on two cores
    the thread executor was 1.19x slower (median of five interleaved 2,000-point sweeps).

    This process may run other threads when the workers are forked (Zarr's event loop, a
    progress bar, a notebook's): a forked worker has only the forking thread and touches none of
    their state (it computes batches and sends arrays back). Sweeps of several threads may share
    the pool (kept by :mod:`granwave.core.workers`); stopping one sweep cancels only its own pieces.
    """

    def __init__(self, workers: int):
        # (the kernel is loaded before a fork: the workers have it)
        self.pool = _workers.process_pool(workers, before_fork=warm_up)
        self.pieces: list = []

    def submit(self, spec_json, points, key):
        """The batch's result, computed in pieces of at most PIECE_POINTS points (so that no
        worker idles for long at the end of the sweep), merged when the last piece is done."""
        futs = [self.pool.submit(compute_points, spec_json, points[i:i + PIECE_POINTS], 1)
                for i in range(0, len(points), PIECE_POINTS)]
        self.pieces += futs
        if len(futs) == 1:
            return futs[0]
        whole: Future = Future()
        whole.set_running_or_notify_cancel()  # (cancelled through its pieces only)
        left = [len(futs)]
        lock = threading.Lock()

        def piece_done(_):
            with lock:
                left[0] -= 1
                if left[0]:
                    return
            try:
                whole.set_result(_merge([f.result() for f in futs]))
            except BaseException as e:  # (a worker died, or the sweep was stopped)
                whole.set_exception(e)

        for f in futs:
            f.add_done_callback(piece_done)
        return whole

    as_completed = staticmethod(_as_completed)

    def close(self, cancel: bool = False):
        if cancel:  # the pieces not started yet (a running piece ends within ~30 ms)
            for f in self.pieces:
                f.cancel()


class _DaskPool:
    def __init__(self, client, owned=()):
        self.client = client
        self.owned = owned  # (client, cluster) we started and must close

    def submit(self, spec_json, points, key):
        return self.client.submit(_dask_task, spec_json, points, key=key, pure=False, retries=2)

    def as_completed(self, futures):
        from distributed import (
            as_completed,  # (lazy: distributed costs ~1 s at import; only a Dask executor needs it)
        )

        yield from as_completed(futures)

    def close(self, cancel: bool = False):
        for obj in self.owned:
            try:
                obj.close()
            except Exception:  # pragma: no cover - shutting down anyway
                pass


def _executor(executor, workers):
    if hasattr(executor, "submit") and hasattr(executor, "scheduler"):  # a distributed.Client
        return _DaskPool(executor)
    if executor in (None, "local"):
        n = workers or _workers.default_threads()
        if n == 1:
            return _InProcess()
        return _LocalPool(n) if _workers.processes_available() else _ThreadPool(n)
    if executor == "dask" or (isinstance(executor, str) and "://" in executor):
        client, owned = _workers.dask_client(executor, workers)
        return _DaskPool(client, owned=owned)
    raise InputError(f"executor must be 'local', 'dask', a scheduler address tcp://HOST:PORT or a "
                     f"distributed.Client, got {executor!r}")


def _check_count(name: str, value, default: str) -> None:
    """Refuse a worker or batch count that is not a whole number >= 1 (None: ``default``)."""
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise InputError(f"{name} must be an integer >= 1 (or None: {default}), got {value!r}")


def sweep_progress(spec, out: str | Path) -> tuple[int, int] | None:
    """``(points done, failed points among them)`` of the store ``out`` of the sweep ``spec``, or
    None where there is no store yet. A store of another sweep is refused as by :func:`run_sweep`
    (InputError listing what changed)."""
    spec = load_spec(spec)
    out = Path(out)
    if not out.exists():
        return None
    writer = S.Writer(S.open_existing(out, spec), spec)
    done, failed = writer.done(), writer.failed()
    return int(done.sum()), int((done & failed).sum())


def run_sweep(
    spec,
    out: str | Path,
    *,
    executor="local",
    workers: int | None = None,
    batch_size: int | None = None,
    progress: bool = True,
    overwrite: bool = False,
    retry_failed: bool = False,
    on_batch: Callable[[int, int], None] | None = None,
):
    """Run (or resume) a sweep into the Zarr store ``out``; returns the opened Dataset.

    Parameters
    ----------
    spec : SweepSpec, dict or path of a TOML file
        The sweep.
    out : str or Path
        The Zarr store. If it exists and holds the same sweep, only the missing points are
        computed; if it holds another sweep, ValueError (unless ``overwrite``).
    executor : "local", "dask", "tcp://HOST:PORT" or a ``distributed.Client``
        Where the batches run.
    workers : int, optional
        Local worker processes or LocalCluster workers (default: all cores).
    batch_size : int, optional
        Points per batch (= per store chunk); fixed when the store is created.
    progress : bool
        Show a progress bar.
    overwrite : bool
        Delete an existing store first.
    retry_failed : bool
        Also recompute the points recorded as failed.
    on_batch : callable, optional
        Called as ``on_batch(points_done, points_total)`` after each written batch.

    Notes
    -----
    A ``workers`` or ``batch_size`` below 1 is refused (InputError, a ValueError) before anything
    is written. :func:`sweep_progress` tells whether an existing store is complete.
    """
    _check_count("workers", workers, "one per core")
    _check_count("batch_size", batch_size, "about four batches per worker, "
                 f"{MIN_BATCH}..{MAX_BATCH} points")
    spec = load_spec(spec)
    out = Path(out)
    if overwrite and out.exists():
        shutil.rmtree(out)
    if out.exists():
        group = S.open_existing(out, spec)
    else:
        pool_size = workers or _workers.default_threads()
        target = batch_size or spec.batch_size or batch_points(spec.n_points, pool_size)
        chunks = S.chunk_shape(spec.shape, target)
        first = spec.run(0)

        t = prepare(first).t_out if spec.histories else None
        sensors = first.options.sensors if first.chain.n_beads else ()
        sensor = spec.sensor or (sensors[0] if sensors else 0)  # 0: no sensor (a single ball)
        S.create(out, spec, chunks, t, sensor)
        import zarr  # (lazy: zarr costs ~0.5 s at import; only a store on disk needs it)

        group = zarr.open_group(str(out), mode="r+")
    writer = S.Writer(group, spec)
    chunks = S.store_chunks(group)
    stored_done = writer.done()
    stored_failed = writer.failed()
    done = stored_done & ~stored_failed if retry_failed else stored_done
    # a region none of whose points was ever written (done or failed) gets only the arrays that
    # differ from their fill values (see Writer.write); any other region is rewritten whole
    touched = stored_done | stored_failed
    todo = []
    for b, region in enumerate(S.blocks(spec.shape, chunks)):
        if not done[region].all():
            todo.append((b, region, not touched[region].any()))
    total = spec.n_points
    n_done = int(done.sum())
    if todo:
        _run_blocks(spec, todo, writer, executor, workers, progress, n_done, total, on_batch)
    return S.open_sweep(out)


def _size(region) -> int:
    """Number of points of a region of the grid."""
    return math.prod(r.stop - r.start for r in region)


def _run_blocks(spec, todo, writer, executor, workers, progress, n_done, total, on_batch):
    if executor in (None, "local"):
        warm_up()  # compile / load the kernel once, before the workers start
        n_todo = sum(_size(region) for _, region, _ in todo)
        workers = min(workers or _workers.default_threads(), n_todo)  # (no idle workers forked)
    pool = _executor(executor, workers)
    spec_json = spec.transport_json  # (axes in their order: the workers' flat indices)
    bar = tqdm(total=total, initial=n_done, unit="sim", disable=not progress, smoothing=0.1,
               dynamic_ncols=True, file=sys.stderr, desc="sweep")
    futures = {}
    ok = False
    try:
        for b, region, fresh in todo:
            pts = S.region_points(spec.shape, region)
            key = f"granwave-sweep-{spec.config_hash[:12]}-{b}-{time.monotonic_ns()}"
            futures[pool.submit(spec_json, pts.tolist(), key)] = (region, fresh)
        for fut in pool.as_completed(list(futures)):
            region, fresh = futures.pop(fut)
            res = fut.result()
            writer.write(region, res, fresh=fresh)
            n_done += _size(region)
            bar.update(_size(region))
            if on_batch is not None:
                on_batch(n_done, total)
        ok = True
    except BrokenProcessPool as e:
        raise RuntimeError(f"a local worker process died ({e}); the finished batches are in the "
                           "store: run the same sweep again to compute the rest") from None
    finally:
        bar.close()
        for fut in futures:
            fut.cancel()
        pool.close(cancel=not ok)
