"""A run's cost before it starts: its memory and wall time, the refusal of what cannot fit, and
the progress display of a long run.

:func:`estimate_run` is the one estimate (:func:`granwave.solver.simulate.prepare_run` makes it
for every run, a sweep's points included): from the bodies, the kernel the run takes, its steps
and its record (samples x columns),

* **memory** = the state (:data:`granwave.core.budget.BYTES_PER_BODY` a body) + the record (8
  bytes a value, held :data:`granwave.core.budget.RECORD_COPIES` times at its peak);
* **wall time** = the preparation and the post-run checks (:data:`PREPARE_NS_PER_BODY`,
  :data:`CHECK_NS_PER_BODY` a body) + the steps (:data:`STEP_NS` + :data:`NS_PER_BODY_STEP` of
  the kernel a body, per step) + the record (:data:`NS_PER_RECORDED_VALUE` a value); with rk4's
  step control the steps are :data:`RK4_CONTROL_STEPS` x t_end / its fixed automatic step.

:func:`check_fits` refuses a record over :data:`granwave.core.budget.MAX_RECORD_BYTES` and a run
the machine cannot hold, naming the arguments to change; :class:`RunProgress` shows, for a run
estimated longer than :data:`PROGRESS_MIN_SECONDS`, the estimate and the elapsed time.

The kernels integrate from 0 to t_end in one compiled call that cannot be resumed, and report
nothing while they run: the display is therefore a spinner with the estimate and the elapsed time
(a thread redraws it while the kernel, which releases the GIL, runs), not a count of steps.

The figures are measured on the 2-core development machine (``benchmarks/bench_big_runs.py``,
one fresh process per run) and rounded up: an estimate is meant to be conservative and within
~3x of the run (10^6 beads: 23 s estimated, 22 s taken; 10^7: ~3 min, 2.5 min). Below ~10^5
bodies a process's first run also pays ~0.5 s of first calls (10^4 beads: 0.5 s estimated, 0.7-0.9
s taken), under the display's threshold all the same.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from typing import NamedTuple

from granwave.core import budget
from granwave.core.errors import InputError
from granwave.solver.methods import RK4_MEDIA, RK4_WALL, SCIPY, VERLET_EVENTS, VERLET_FUSED

#: the kernel time per body and step [ns]: (a chain whose state stays in the cache, below
#: :data:`MEMORY_BOUND_BODIES` bodies; a longer one, memory bound), with the default record
#: (``benchmarks/bench_big_runs.py`` and the kernel times of runs of 20, 2,000 and 20,000 beads,
#: 2026-12-25, 2-core machine at load 3-5 (the other engineers' jobs), rounded up; measured:
#: rk4's wall kernel 18-45 (20,000 beads) / 16-63 (10^5-10^6), its media kernel 30-40 / 18-74,
#: Verlet's event kernel 5-8 / 14-17, its fused kernel 1.4-1.9 / 1.0-2.0; a quieter machine
#: takes about half: docs/performance.md)
NS_PER_BODY_STEP = {
    VERLET_FUSED: (2.0, 2.5),
    VERLET_EVENTS: (10.0, 25.0),
    RK4_WALL: (25.0, 50.0),
    RK4_MEDIA: (35.0, 60.0),
    SCIPY: (2000.0, 2000.0),
}
#: from this many bodies on a run's state no longer fits in the cache (docs/performance.md, long
#: chains: memory bound from ~10^5 beads)
MEMORY_BOUND_BODIES = 100_000
#: the kernel time per step whatever the bodies (its events, samples and step logic) [ns]
STEP_NS = 100.0
#: rk4's steps that follow the contacts, over t_end / dt_auto (its fixed automatic step): 0.72-1.47
#: measured (the paper's chain on steel, PTFE, a rod, a stack; at 0.05-2 m/s, accuracy 1e-6;
#: 2,000 beads from rest or precompressed; 10^5 and 10^6 beads from touching)
RK4_CONTROL_STEPS = 1.5
#: the Python time per body outside the kernel [ns]: preparing the run (the chain, its assembly;
#: 1.7-3.9 us measured at 10^6 beads) and after the kernel (the post-run checks, the yield check,
#: the Dataset; 10-18 us)
PREPARE_NS_PER_BODY = 4000.0
CHECK_NS_PER_BODY = 15000.0
#: the time per recorded value (the kernel's writes into fresh memory, the Dataset, the sensor
#: signals; ~20 ns measured with record="all" on 20,000 beads) [ns]
NS_PER_RECORDED_VALUE = 25.0
#: what every run costs beside (validation, the Dataset's assembly, the checks) [s]
RUN_S = 0.002
#: a run estimated longer than this shows its progress (the command line; progress=True) [s]
PROGRESS_MIN_SECONDS = 3.0


class RunEstimate(NamedTuple):
    """What a run will take (see the module docstring): memory [bytes] and wall time [s]."""

    n_bodies: int
    kernel: str
    steps: int
    n_samples: int
    columns: int
    state_bytes: float
    record_bytes: float
    seconds: float

    @property
    def peak_bytes(self) -> float:
        """The state and the record's copies at their peak [bytes]."""
        return self.state_bytes + budget.RECORD_COPIES * self.record_bytes

    def text(self) -> str:
        """One line for people: ``~2 min, ~4.1 GiB for 10,000,001 bodies x ~31,000 steps of rk4-wall``."""
        return (f"~{duration(self.seconds)}, ~{budget.size(self.peak_bytes)} for {self.n_bodies:,} bodies x "
                f"~{_round(self.steps):,} steps of {self.kernel}")


def duration(seconds: float) -> str:
    """``seconds`` for people: ``40 s``, ``2.5 min``, ``25 min``, ``2.5 h``."""
    if seconds < 90:
        return f"{max(seconds, 1):.0f} s"
    if seconds < 10 * 60:
        return f"{seconds / 60:.1f} min"
    if seconds < 90 * 60:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _round(x: float) -> int:
    """``x`` to two significant digits (an estimate's steps)."""
    if x < 100:
        return int(math.ceil(x))
    p = 10 ** (int(math.log10(x)) - 1)
    return int(round(x / p) * p)


def estimate_run(n_bodies: int, kernel: str, t_end: float, dt: float, dt_auto: float,
                 step_control: float, n_samples: int, columns: int) -> RunEstimate:
    """The memory and wall time of a run (see the module docstring).

    Parameters
    ----------
    n_bodies : int
        The striker, the beads and a lumped medium's nodes.
    kernel : str
        The kernel the run takes (a name of :data:`granwave.solver.methods.KERNELS`).
    t_end, dt, dt_auto : float
        The record's end, the (largest) step and the method's fixed automatic step [s].
    step_control : float
        rk4's step control target (0: fixed steps of dt).
    n_samples, columns : int
        The record's samples and its values per sample.
    """
    steps = t_end / dt
    if step_control:  # (dt is the largest step; the steps follow the contacts, ~dt_auto)
        steps = max(steps, RK4_CONTROL_STEPS * t_end / dt_auto)
    values = float(n_samples) * columns
    in_cache, memory_bound = NS_PER_BODY_STEP.get(kernel, NS_PER_BODY_STEP[SCIPY])
    per_body_step = in_cache if n_bodies < MEMORY_BOUND_BODIES else memory_bound
    ns = (n_bodies * (PREPARE_NS_PER_BODY + CHECK_NS_PER_BODY) + steps * (STEP_NS + n_bodies * per_body_step)
          + values * NS_PER_RECORDED_VALUE)
    return RunEstimate(n_bodies, kernel, math.ceil(steps - 1e-9), n_samples, columns,
                       budget.state_bytes(n_bodies), 8.0 * values, RUN_S + 1e-9 * ns)


def check_fits(est: RunEstimate, *, output_interval: float, record: str) -> None:
    """Refuse a run whose record is over :data:`granwave.core.budget.MAX_RECORD_BYTES` or which
    this machine cannot hold, naming the arguments to change."""
    if est.record_bytes > budget.MAX_RECORD_BYTES:
        # (the sensors' record does not grow with the beads)
        shrink = ", shorten t_end, record='sensors' or use fewer beads" if record == "all" else " or shorten t_end"
        raise InputError(
            f"the outputs would take {budget.size(est.record_bytes)} ({est.n_samples:,} samples x "
            f"{est.columns:,} columns; limit {budget.MAX_RECORD_BYTES / 1024**3:.0f} GiB): raise "
            f"output_interval (now {output_interval:.3g} s){shrink}")
    free = budget.memory_short(est.peak_bytes)
    if free is not None:
        raise InputError(budget.memory_message(
            est.peak_bytes, free,
            f"the run ({est.n_bodies:,} bodies: {budget.size(est.state_bytes)} of state, "
            f"{budget.size(budget.RECORD_COPIES * est.record_bytes)} for a record of {est.n_samples:,} "
            f"samples x {est.columns:,} columns)",
            f"use fewer beads, raise output_interval (now {output_interval:.3g} s), shorten t_end"
            + (" or record='sensors'" if record == "all" else "")))


class RunProgress:
    """The progress display of one run on stderr (a context manager; see the module docstring).

    ``enabled`` False shows nothing. :meth:`preparing` starts it before a chain so long that its
    preparation alone is estimated longer than :data:`PROGRESS_MIN_SECONDS`; :meth:`estimated`
    starts it (or adds the estimate) once the run is estimated longer than that. The line is
    redrawn twice a second on a terminal, every 30 s into a file, and ends with the time the block
    took (or where it stopped, on an error).
    """

    def __init__(self, enabled: bool = True, file=None) -> None:
        self.enabled = enabled
        self.file = file
        self.text = ""
        self._bar = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0 = time.perf_counter()

    def preparing(self, n_bodies: int) -> None:
        """Show the display now if preparing ``n_bodies`` bodies is estimated long."""
        seconds = 1e-9 * n_bodies * PREPARE_NS_PER_BODY
        if self.enabled and seconds > PROGRESS_MIN_SECONDS:
            self._show(f"preparing {n_bodies:,} bodies (~{duration(seconds)})")

    def estimated(self, est: RunEstimate | None) -> None:
        """Show the run's estimate (and the display, if the run is estimated long)."""
        if self.enabled and est is not None and (self._bar is not None
                                                 or est.seconds > PROGRESS_MIN_SECONDS):
            self._show(f"estimated {est.text()}")

    def _show(self, text: str) -> None:
        self.text = text
        if self._bar is None:
            from tqdm.auto import tqdm  # (lazy: only a long run shows it)

            self._bar = tqdm(total=None, file=sys.stderr if self.file is None else self.file,
                             desc="simulating", bar_format="{desc}: {elapsed} elapsed{postfix}",
                             dynamic_ncols=True)
            self._thread = threading.Thread(target=self._redraw, name="granwave-progress", daemon=True)
            self._thread.start()
        self._bar.set_postfix_str(f"{_SPIN[0]} {text}", refresh=True)

    def _redraw(self) -> None:  # (the kernels release the GIL: this thread runs meanwhile)
        k = 0
        file = sys.stderr if self.file is None else self.file
        tty = getattr(file, "isatty", lambda: False)()
        while not self._stop.wait(0.5 if tty else 30.0):  # (a log file: a line every 30 s)
            k += 1
            self._bar.set_postfix_str(f"{_SPIN[k % len(_SPIN)]} {self.text}", refresh=True)

    def __enter__(self) -> RunProgress:
        self._t0 = time.perf_counter()
        return self

    def __exit__(self, kind, value, traceback) -> None:
        if self._bar is None:
            return
        self._stop.set()
        self._thread.join()
        ended = "done in" if kind is None else "stopped after"
        self._bar.set_postfix_str(f"{ended} {duration(time.perf_counter() - self._t0)}; {self.text}",
                                  refresh=True)
        self._bar.close()


_SPIN = "|/-\\"


__all__ = ["NS_PER_BODY_STEP", "PROGRESS_MIN_SECONDS", "RK4_CONTROL_STEPS", "RunEstimate", "RunProgress",
           "check_fits", "duration", "estimate_run"]
