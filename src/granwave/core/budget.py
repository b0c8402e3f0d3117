"""The memory of a run, known before it starts: its figures and the one check against the machine.

A run holds its **state** (the chain's model, its assembly, the kernel's arrays, the post-run
checks' tables: :data:`BYTES_PER_BODY` a body) and its **record** (8 bytes a value, samples x
columns, :data:`RECORD_COPIES` times at its peak: the kernel's outputs and the Dataset made of
them). :func:`granwave.solver.estimate.estimate_run` adds the two (with the run's wall time) before
a run starts; :func:`check_memory` refuses what this machine cannot hold, and
:func:`granwave.model.chain.Chain.uniform` asks it about the state alone before it builds a chain
of many beads (a chain of 3e8 beads would take minutes to build and then fail).

Measured (``benchmarks/bench_big_runs.py``: the peak resident memory of ``simulate`` over that of
the process before it, one fresh process per run): see :data:`BYTES_PER_BODY`.
"""

from __future__ import annotations

import os

from granwave.core.errors import InputError

#: the peak memory of a run's state per body [bytes]: the chain (two tuples), the assembly (its
#: Python lists of floats, kept for the sweeps that reuse them, and its arrays), the kernel's
#: arrays and the post-run checks' tables; measured with the default record: 1,155 at 10^5
#: beads, 913-978 at 10^6 (``benchmarks/bench_big_runs.py``, every kernel), rounded up
BYTES_PER_BODY = 1200
#: the record is held this many times at its peak (the kernel's outputs, which the Dataset wraps,
#: and the sensor signals); 1.05 measured with record="all" on 20,000 beads, rounded up
RECORD_COPIES = 1.25
#: a record larger than this is refused whatever the machine: it would not be saved, plotted or
#: analysed in reasonable time [bytes]
MAX_RECORD_BYTES = 2 * 1024**3
#: a run estimated below this is not checked against the machine (reading the free memory costs
#: ~20 us, and a sweep prepares thousands of runs) [bytes]
CHECK_ABOVE_BYTES = 256 * 1024**2


def available_memory() -> int | None:
    """The memory this machine can give a run now [bytes]: Linux's ``MemAvailable`` (free and
    reclaimable), else the physical memory; None where neither is known."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return None


def size(n_bytes: float) -> str:
    """``n_bytes`` for a message: ``"3.2 GiB"``, ``"512 MiB"``."""
    if n_bytes >= 1024**3:
        return f"{n_bytes / 1024**3:.1f} GiB"
    return f"{n_bytes / 1024**2:.0f} MiB"


def state_bytes(n_bodies: int) -> float:
    """The memory of a run's state (not its record) of ``n_bodies`` bodies [bytes]."""
    return float(BYTES_PER_BODY) * n_bodies


def memory_short(need: float) -> int | None:
    """The memory this machine has available [bytes] when ``need`` bytes exceed it; None when they
    fit, are below :data:`CHECK_ABOVE_BYTES` or the machine's memory is unknown."""
    if need < CHECK_ABOVE_BYTES:
        return None
    free = available_memory()
    return free if free is not None and need > free else None


def check_memory(need: float, what: str, change: str) -> None:
    """Raise :class:`InputError` when ``need`` bytes exceed the memory this machine has available.

    ``what``: the run or part of it that needs them (``"a run of 300,000,000 beads"``); ``change``:
    what to change, naming the arguments (``"use fewer beads (chain.beads)"``).
    """
    free = memory_short(need)
    if free is not None:
        raise InputError(memory_message(need, free, what, change))


def memory_message(need: float, free: float, what: str, change: str) -> str:
    """The one-line reason of :func:`check_memory`."""
    return (f"{what} would take about {size(need)} of memory, more than the {size(free)} this "
            f"machine has available: {change}")


__all__ = ["BYTES_PER_BODY", "CHECK_ABOVE_BYTES", "MAX_RECORD_BYTES", "RECORD_COPIES", "available_memory",
           "check_memory", "memory_message", "memory_short", "size", "state_bytes"]
