"""Local workers: the operating-system plumbing of parallel work (no science here).

* :func:`default_threads`: the cores this process may use (its CPU affinity).
* :func:`processes_available`: whether workers can be forked processes (Linux); elsewhere the
  callers use threads.
* :func:`process_pool`: the kept pool of forked worker processes (one: a new size replaces it),
  started on first use and reused by the next callers; :func:`stop_process_pools` stops it.
* :func:`kernel_pool`: the process-wide pools of threads for GIL-free compiled calls (one per
  size), and :func:`shorten_switch_interval` / :func:`restore_switch_interval`, which keep the
  interpreter's switch interval short while such threads run (counted: the last user restores it).

A worker ignores Ctrl-C (it is for this process) and ends with this process even when that is
killed (Linux's parent-death signal, ``PR_SET_PDEATHSIG``). That signal follows the *thread* that
forked the worker, so all workers are forked by one thread that lives as long as the process
(``granwave-fork``), not by the thread that asked for the pool. The pool is stopped when this
process exits, and forgotten in a child forked from it (which owns neither its workers nor its
threads).

The kernel threads are forgotten in a forked child too (it inherits the pools but not their
threads; its switch interval is restored), so that a child gets fresh pools instead of dead ones.

This process may run other threads when the workers are forked (Zarr's event loop, a progress
bar, a notebook's): a forked worker has only the forking thread, which is safe as long as the work
sent to it touches none of their state (Python 3.12+ warns of such forks; the warning is silenced).
"""

from __future__ import annotations

import atexit
import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import warnings
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

from granwave.core.errors import InputError

_PR_SET_PDEATHSIG = 1  # <sys/prctl.h>

#: the worker pool kept for the next user of this process (one: a new size replaces it)
_PROCESS_POOLS: dict[int, ProcessPoolExecutor] = {}
_POOL_LOCK = threading.Lock()
#: the one thread that forks the workers: their parent-death signal follows the thread that
#: forked them, so it must live as long as the process (not the thread that asked for the pool)
_FORKER: list[ThreadPoolExecutor] = []


#: the kernel thread pools of this process, by number of threads
_KERNEL_POOLS: dict[int, ThreadPoolExecutor] = {}
_KERNEL_LOCK = threading.Lock()
#: users of the short switch interval, and the interval they replaced
_SWITCH = {"users": 0, "saved": 0.0}
#: the switch interval while kernel threads run (their return must not wait 5 ms for the GIL)
_SWITCH_TARGET = 5e-4


def default_threads() -> int:
    """Cores this process may use (CPU affinity where the OS tells it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _worker_start(parent: int) -> None:
    """In a worker process: Ctrl-C is for the parent process, and the worker ends with it even
    when that process is killed (Linux's parent-death signal)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # (not a handler the parent may have set)
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass
    if os.getppid() != parent:  # (the parent died before the signal was armed)
        os._exit(0)


def processes_available() -> bool:
    """Whether local workers are processes: forked ones (Linux), which share the loaded kernel and
    need no ``if __name__ == "__main__"`` guard; elsewhere local workers are threads."""
    return (sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()
            and not multiprocessing.current_process().daemon)  # (daemons may have no children)


def _fork_pool(workers: int) -> ProcessPoolExecutor:
    with warnings.catch_warnings():  # (3.12+ warns of fork next to threads: module docstring)
        warnings.simplefilter("ignore", DeprecationWarning)
        pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork"),
                                   initializer=_worker_start, initargs=(os.getpid(),))
        pool.submit(int).result()  # fork all the workers now, from this thread
    return pool


def process_pool(workers: int, before_fork: Callable[[], object] | None = None) -> ProcessPoolExecutor:
    """The kept pool of ``workers`` forked worker processes (started now if there is none, or if
    the kept one is broken or of another size, which is stopped first).

    ``before_fork`` is called before a new pool is forked (e.g. to load what the workers should
    inherit), not when the kept pool is returned.
    """
    with _POOL_LOCK:
        pool = _PROCESS_POOLS.get(workers)
        if pool is not None and not getattr(pool, "_broken", False):
            return pool
        _stop_process_pools_locked()  # (a broken pool, or one of another size)
        if before_fork is not None:
            before_fork()
        if not _FORKER:
            _FORKER.append(ThreadPoolExecutor(1, thread_name_prefix="granwave-fork"))
        pool = _PROCESS_POOLS[workers] = _FORKER[0].submit(_fork_pool, workers).result()
        return pool


def stop_process_pools() -> None:
    """Stop the kept worker processes now (they are also stopped when this process exits)."""
    with _POOL_LOCK:
        _stop_process_pools_locked()


def _stop_process_pools_locked() -> None:
    while _PROCESS_POOLS:
        _, pool = _PROCESS_POOLS.popitem()
        for proc in list((getattr(pool, "_processes", None) or {}).values()):
            proc.terminate()
        pool.shutdown(wait=True, cancel_futures=True)


def _forget_process_pools_in_child() -> None:
    global _POOL_LOCK
    _PROCESS_POOLS.clear()  # (a forked child does not own its parent's workers, nor its threads)
    _FORKER.clear()
    _POOL_LOCK = threading.Lock()


def kernel_pool(threads: int) -> ThreadPoolExecutor:
    """A process-wide pool of ``threads`` threads for the GIL-free compiled calls."""
    with _KERNEL_LOCK:
        pool = _KERNEL_POOLS.get(threads)
        if pool is None:
            pool = _KERNEL_POOLS[threads] = ThreadPoolExecutor(
                threads, thread_name_prefix="granwave-kernel")
        return pool


def shorten_switch_interval() -> None:
    """Keep the interpreter's switch interval at most 0.5 ms until the matching
    :func:`restore_switch_interval` (so that a kernel thread returning from a compiled call is
    not kept waiting for the GIL for the default 5 ms). Calls nest: the first saves the interval,
    the last restore puts it back."""
    with _KERNEL_LOCK:
        if _SWITCH["users"] == 0:
            _SWITCH["saved"] = sys.getswitchinterval()
            sys.setswitchinterval(min(_SWITCH["saved"], _SWITCH_TARGET))
        _SWITCH["users"] += 1


def restore_switch_interval() -> None:
    """End one :func:`shorten_switch_interval` (the last one restores the saved interval)."""
    with _KERNEL_LOCK:
        _SWITCH["users"] -= 1
        if _SWITCH["users"] == 0:
            sys.setswitchinterval(_SWITCH["saved"])


def _forget_kernel_threads_in_child() -> None:
    """A forked child inherits the kernel pools but not their threads: start afresh there."""
    global _KERNEL_LOCK
    _KERNEL_LOCK = threading.Lock()
    _KERNEL_POOLS.clear()
    if _SWITCH["users"]:
        sys.setswitchinterval(_SWITCH["saved"])
    _SWITCH["users"] = 0


atexit.register(stop_process_pools)
if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_process_pools_in_child)
    os.register_at_fork(after_in_child=_forget_kernel_threads_in_child)


#: glibc's malloc settings of the workers of an embedded cluster. Dask's default trim threshold
#: (64 kB) fixes glibc's mmap threshold at 128 kB, so every NumPy temporary above it is a fresh
#: mmap, zeroed page by page: the fast fit's emulator ran 1.7x slower in a worker, a 4 MB
#: temporary 8x (benchmarks/bench_scan.py). These keep temporaries up to 32 MiB on the heap and
#: return memory to the system above 128 MiB free at its top.
WORKER_MALLOC = {"MALLOC_TRIM_THRESHOLD_": 128 * 2 ** 20, "MALLOC_MMAP_THRESHOLD_": 32 * 2 ** 20}


def dask_client(executor: str, workers: int | None = None):
    """(client, owned) for ``executor``: ``"dask"`` starts an embedded ``LocalCluster`` (one
    single-threaded worker process per core, or ``workers``); ``"tcp://HOST:PORT"`` connects to a
    running scheduler. ``owned``: what the caller must close when done."""
    from distributed import Client  # (lazy: distributed costs ~1 s at import; only a Dask executor needs it)

    if executor == "dask":
        import dask  # (lazy: as above)
        from distributed import LocalCluster  # (lazy: as above)

        with dask.config.set({f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in WORKER_MALLOC.items()}):
            cluster = LocalCluster(n_workers=workers or default_threads(), threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=40)
        client = Client(cluster)
        return client, (client, cluster)
    try:
        client = Client(executor, timeout="20s")
    except OSError as e:
        raise InputError(f"scheduler {executor}: cannot connect ({e})") from None
    return client, (client,)

