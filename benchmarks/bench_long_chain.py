"""Long chains (issue 12, target 5): ns per bead-step of the Verlet kernel for 10^3..10^6 beads.

An undamped chain on an undamped steel wall, no gravity, touching start (the wave runs into beads
at rest), only bead 1 recorded (``record="sensors"``): what a long-chain study asks. Each size runs
long enough for about ``--seconds`` of kernel time after a calibration run; the figure is kernel
time / (bodies x steps). The peak resident memory of each size (a fresh process per size) shows
that 10^6 beads fit: the record holds what is asked, not every bead at every sample.

Run: ``python benchmarks/bench_long_chain.py [--seconds 2] [--sizes 1e3 1e4 1e5 1e6] [--json]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

CHILD = r"""
import json, resource, sys, warnings
import granwave as gw
from granwave.solver.assembly import assemble
from granwave.solver.timestep import choose_time_step
n, seconds = int(float(sys.argv[1])), float(sys.argv[2])
warnings.simplefilter("ignore")
chain = gw.Chain.uniform(n, damping=gw.LinearDashpot(0.0))
wall = gw.Wall("steel_440c", damping=0.0)
kw = dict(gravity=False, initial="touching", record="sensors", sensors=(1,), method="verlet")
dt = choose_time_step(assemble(chain, wall, gw.Striker(), gravity=False, initial="touching"))
probe = gw.simulate(chain, wall, t_end=50 * dt, **kw)
per_step = probe.attrs["wall_time_s"] / probe.attrs["steps"]
steps = max(100, int(seconds / per_step))
ds = gw.simulate(chain, wall, t_end=steps * dt, **kw)
bodies = n + 1
print(json.dumps({"beads": n, "steps": int(ds.attrs["steps"]), "kernel_s": ds.attrs["wall_time_s"],
                  "ns_per_bead_step": 1e9 * ds.attrs["wall_time_s"] / (bodies * ds.attrs["steps"]),
                  "contact_events": int(ds.attrs["contact_events"]),
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="kernel time per size [s]")
    ap.add_argument("--sizes", type=float, nargs="+", default=[1e3, 1e4, 1e5, 1e6])
    ap.add_argument("--json", action="store_true", help="print JSON")
    args = ap.parse_args(argv)
    rows = []
    for n in args.sizes:
        out = subprocess.run([sys.executable, "-c", CHILD, str(n), str(args.seconds)], capture_output=True,
                             text=True, check=True, env={**os.environ, "NUMBA_NUM_THREADS": "1"})
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
    load = os.getloadavg()
    if args.json:
        print(json.dumps({"rows": rows, "load_average": load}))
        return
    print(f"long undamped chains, Verlet, 1 thread (load average {load[0]:.2f})")
    print(f"  {'beads':>9} {'steps':>8} {'kernel':>9} {'ns/bead-step':>13} {'events':>7} {'peak RSS':>10}")
    for r in rows:
        print(f"  {r['beads']:>9,} {r['steps']:>8,} {r['kernel_s']:>7.2f} s {r['ns_per_bead_step']:>13.2f} "
              f"{r['contact_events']:>7} {r['peak_rss_mb']:>7.0f} MB")


if __name__ == "__main__":
    main()
