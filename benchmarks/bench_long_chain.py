"""Long chains (issue 12, target 5): ns per bead-step of the Verlet kernels for 10^3..10^6 beads.

An undamped chain on an undamped steel wall, no gravity, touching start (the wave runs into beads
at rest), only bead 1 recorded (``record="sensors"``, the default output interval): what a
long-chain study asks. Per size, in a fresh process: the fused single-pass kernel that
``method="verlet"`` routes such a chain to (:mod:`granwave.solver.longchain`) and the event
kernel (:func:`granwave.solver.kernels.integrate`, forced with ``VERLET.integrate(prep,
fused=False)``), interleaved, ``--repeats`` times each, each run long enough for about
``--seconds`` of kernel time; the figure is the median kernel time / (bodies x steps). The peak
resident memory is read after the fused runs (before the event kernel's), so it is the fused
path's: 10^6 beads fit, the record holds what is asked, not every bead at every sample. A last
column runs the fused kernel with a sample every ~300 steps: the cost of the steps alone. With the
default output (a sample every ~2.9 steps) the passes of the steps next to a sample also sum the
chain's energies at their step end (vectorised, from the force's own sqrt) and a sample
interpolates them: close to the steps alone, and at or under the target's 2 ns per bead-step at
10^5 beads. The figures of a run on this 2-core machine are quoted in
``granwave.solver.longchain``'s docstring.

Run: ``python benchmarks/bench_long_chain.py [--seconds 1] [--repeats 3] [--sizes 1e3 1e4 1e5 1e6]
[--json]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

CHILD = r"""
import json, resource, statistics, sys, time, warnings
import granwave as gw
from granwave.solver.methods import VERLET
from granwave.solver.simulate import prepare_run
n, seconds, repeats = int(float(sys.argv[1])), float(sys.argv[2]), int(sys.argv[3])
warnings.simplefilter("ignore")
chain = gw.Chain.uniform(n, damping=gw.LinearDashpot(0.0))
wall = gw.Wall("steel_440c", damping=0.0)
kw = dict(gravity=False, initial="touching", record="sensors", sensors=(1,), method="verlet",
          output_interval=0.5e-6)  # (the default of a run longer than 0.1 ms)
VERLET.warm_up()
dt = prepare_run(chain, wall, t_end=1e-6, **kw).dt
bodies = n + 1

def run(steps, fused, sparse=False):
    extra = {"output_interval": min(5e-5, steps * dt / 3)} if sparse else {}
    prep = prepare_run(chain, wall, t_end=steps * dt, **{**kw, **extra})
    t0 = time.perf_counter()
    res = VERLET.integrate(prep, fused=fused)
    return time.perf_counter() - t0, res, prep

def calibrate(fused):  # ~seconds of kernel time per run
    s, _, _ = run(50, fused)
    return max(100, int(seconds / (s / 50)))

steps = {True: calibrate(True)}
ns = {True: [], False: []}
s, res, prep = run(steps[True], True)  # the first fused run: the peak RSS before the event kernel's
ns[True].append(1e9 * s / (bodies * res.stats.steps))
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
events_fused = res.stats.events
samples = len(prep.t_out)
steps[False] = calibrate(False)
for rep in range(repeats):
    for fused in (False, True) if rep < repeats - 1 else (False,):
        s, res, prep = run(steps[fused], fused)
        ns[fused].append(1e9 * s / (bodies * res.stats.steps))
        if not fused:
            events_old = res.stats.events
sparse = []  # the steps alone: a sample every ~300 steps
for rep in range(repeats):
    s, res, prep = run(steps[True], True, sparse=True)
    sparse.append(1e9 * s / (bodies * res.stats.steps))
print(json.dumps({"beads": n, "steps_fused": steps[True], "steps_events": steps[False],
                  "steps_per_sample": steps[True] / max(samples - 1, 1),
                  "ns_fused": statistics.median(ns[True]), "ns_events": statistics.median(ns[False]),
                  "ns_fused_all": ns[True], "ns_events_all": ns[False],
                  "ns_fused_sparse": statistics.median(sparse),
                  "events_fused": int(events_fused), "events_event_kernel": int(events_old),
                  "peak_rss_mb_fused": rss}))
"""


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=1.0, help="kernel time per run [s]")
    ap.add_argument("--repeats", type=int, default=3, help="runs per path and size (median)")
    ap.add_argument("--sizes", type=float, nargs="+", default=[1e3, 1e4, 1e5, 1e6])
    ap.add_argument("--json", action="store_true", help="print JSON")
    args = ap.parse_args(argv)
    rows = []
    load0 = os.getloadavg()
    for n in args.sizes:
        out = subprocess.run([sys.executable, "-c", CHILD, str(n), str(args.seconds),
                              str(args.repeats)], capture_output=True, text=True, check=True,
                             env={**os.environ, "NUMBA_NUM_THREADS": "1"})
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
    load = os.getloadavg()
    if args.json:
        print(json.dumps({"rows": rows, "load_average_before": load0, "load_average": load}))
        return
    print(f"long undamped chains, Verlet, 1 thread (load average {load0[0]:.2f} before, "
          f"{load[0]:.2f} after; median of {args.repeats}, interleaved)")
    print(f"  {'beads':>9} {'steps/sample':>12} {'fused ns/bead-step':>19} "
          f"{'event kernel':>13} {'speed-up':>9} {'fused, sparse output':>21} "
          f"{'peak RSS (fused)':>17}")
    for r in rows:
        print(f"  {r['beads']:>9,} {r['steps_per_sample']:>12.1f} {r['ns_fused']:>19.2f} "
              f"{r['ns_events']:>13.2f} {r['ns_events'] / r['ns_fused']:>8.1f}x "
              f"{r['ns_fused_sparse']:>21.2f} {r['peak_rss_mb_fused']:>14.0f} MB")
    print("  (sparse output: a sample every ~300 steps, the steps alone; the others sample every "
          "0.5 us, ~2.9 steps, the default output; target: <= 2 ns per bead-step at 10^5 beads)")


if __name__ == "__main__":
    main()
