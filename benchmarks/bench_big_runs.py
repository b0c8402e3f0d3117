"""Big runs (issue 22): what a long chain costs, phase by phase, against the estimate made before it.

Per case, in a fresh process: the chain's construction, ``prepare_run`` (the assembly and the
estimate), the kernel (ns per body and step), the whole ``simulate`` call, and the peak resident
memory over the process's before the run, per body; then the estimate
(:func:`granwave.solver.estimate.estimate_run`) over what was measured, for the time and the
memory. The figures of :mod:`granwave.solver.estimate` and :mod:`granwave.core.budget` are these,
rounded up.

Cases (``--cases``): ``rk4`` the default damped chain on a steel wall (rk4's wall kernel, step
control), ``fused`` an undamped chain on an undamped wall (Verlet's fused kernel), ``events`` the
damped chain with ``method="verlet"`` (the event kernel), ``rod`` the damped chain on a 10 cm
steel rod (rk4's media kernel), ``all`` the default chain with ``record="all"``. Gravity off and
a touching start (a long chain's own weight would crush its lowest contact).

Run: ``python benchmarks/bench_big_runs.py [--sizes 1e5 1e6] [--cases rk4 fused events rod all]
[--steps 200] [--json]``
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

CHILD = r"""
import json, resource, sys, time, warnings
warnings.simplefilter("ignore")
import granwave as gw
from granwave.solver.simulate import prepare_run, simulate
n, case, steps = int(float(sys.argv[1])), sys.argv[2], int(sys.argv[3])
def rss():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
kw = dict(gravity=0.0, initial="touching")
medium = gw.Wall("steel_440c")
damping = None
if case == "fused":
    damping, medium = 0.0, gw.Wall("steel_440c", damping=0.0)
elif case == "events":
    kw["method"] = "verlet"
elif case == "rod":
    medium = gw.Rod("steel_440c", 0.1, 9.525e-3)
elif case == "all":
    kw["record"] = "all"
from granwave.solver.methods import warm_up; warm_up()
dt = prepare_run(gw.Chain.uniform(20, damping=damping), medium, None, None, **kw, t_end=1e-6).dt
kw["t_end"] = steps * dt
r0 = rss()
t0 = time.perf_counter()
chain = gw.Chain.uniform(n, damping=damping)
t_chain = time.perf_counter() - t0
t0 = time.perf_counter()
prep = prepare_run(chain, medium, None, None, **kw)
t_prep = time.perf_counter() - t0
est = prep.estimate
t0 = time.perf_counter()
res = prep.method.integrate(prep)
t_kernel = time.perf_counter() - t0
del res
t0 = time.perf_counter()
ds = simulate(chain, medium, None, None, **kw)
t_sim = time.perf_counter() - t0
peak = rss() - r0
bodies = n + 1
total = t_chain + t_prep + t_kernel + (t_sim - ds.attrs["wall_time_s"])  # (its preparation: the first one)
print(json.dumps({"beads": n, "case": case, "kernel": ds.attrs["kernel"], "steps": ds.attrs["steps"],
                  "steps_estimated": est.steps, "samples": ds.time.size,
                  "chain_s": t_chain, "prepare_s": t_prep, "kernel_s": t_kernel,
                  "simulate_s": t_sim, "outside_kernel_s": t_sim - ds.attrs["wall_time_s"],
                  "ns_per_body_step": 1e9 * t_kernel / (bodies * ds.attrs["steps"]),
                  "setup_ns_per_body": 1e9 * (total - t_kernel) / bodies,
                  "peak_bytes": peak, "bytes_per_body": peak / bodies,
                  "time_estimated_s": est.seconds, "time_measured_s": total,
                  "time_ratio": est.seconds / total, "memory_estimated": est.peak_bytes,
                  "memory_ratio": est.peak_bytes / peak}))
"""


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", nargs="+", type=float, default=[1e5, 1e6])
    p.add_argument("--cases", nargs="+", default=["rk4", "fused", "events", "rod", "all"])
    p.add_argument("--steps", type=int, default=200, help="steps of dt (rk4: of its largest step)")
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    rows = []
    for case in a.cases:
        for n in a.sizes:
            if case == "all" and n > 2e4:
                n = 2e4  # (every bead at every sample: the record's cost, not the chain's)
            out = subprocess.run([sys.executable, "-c", CHILD, str(int(n)), case, str(a.steps)],
                                 capture_output=True, text=True, check=False)
            if out.returncode:
                print(out.stderr, file=sys.stderr)
                continue
            row = json.loads(out.stdout.strip().splitlines()[-1])
            rows.append(row)
            if not a.json:
                print(f"{row['case']:7s} {row['beads']:>9,} {row['kernel']:14s} steps {row['steps']:>6,} "
                      f"(est. {row['steps_estimated']:>8,.0f})  {row['ns_per_body_step']:6.2f} ns/body-step  "
                      f"set-up+checks {row['setup_ns_per_body']:7.0f} ns/body  {row['bytes_per_body']:6.0f} B/body  "
                      f"time est/meas {row['time_ratio']:.2f} ({row['time_measured_s']:.1f} s)  "
                      f"memory est/meas {row['memory_ratio']:.2f}", flush=True)
    if a.json:
        print(json.dumps(rows))


if __name__ == "__main__":
    main()
