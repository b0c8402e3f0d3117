"""Scan maps (issue 21, section 2): N data sets of a two-unknown wall fit, and Dask's scaling.

Run ``python benchmarks/bench_scan.py`` (defaults: ``--n 1000`` data sets on ``--workers 2``
local worker processes, then ``--scaling-n 256`` data sets (a 16 x 16 map) on a Dask LocalCluster of 1 and of 2
workers). ``--json`` prints one JSON object. Everything is measured in this run with an emulator
cache of its own (a temporary folder), so the scan's time includes the emulator's build.

The data: ``--distinct 40`` features tables simulated as a lab records them (8 strikes each,
:func:`granwave.study.inverse.synthetic.synthetic_strikes`, E drawn log-uniformly in
[1.5, 3] GPa, the set-up and priors of the shipped ``scan_plate.toml``), listed cyclically at the
N points of a square grid (their making is not timed).

Figures:
  scan_s          : ``fit_each`` of the N points into a new store on local cores, the emulator's
                    build included (target: 1,000 in at most 300 s on 2 cores).
  build_s         : the emulator's build within it.
  per_point_s     : (scan_s - build_s) / N, wall time per data set.
  methods         : how many points the fast fit answered and how many fell back to the exact fit.
  dask_1_s, dask_2_s : ``fit_each`` of ``--scaling-n`` points on a LocalCluster of 1 and 2 workers
                    (the cluster's start and each worker's import of granwave and of the kernels
                    excluded: measured as dask_start_*_s), the emulator cached.
  efficiency      : dask_1_s / (2 dask_2_s) (goal >= 0.9); efficiency_rounds: each interleaved
                    round's (this machine's timings scatter by +-15 % per process).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import platform
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np


def make_data(folder: Path, n: int, distinct: int, seed: int = 7) -> Path:
    """``distinct`` features tables and an index of ``n`` grid points cycling through them."""
    from granwave.analysis.features import analyze_traces
    from granwave.study.inverse.spec import FIT_FEATURES
    from granwave.study.inverse.synthetic import synthetic_strikes

    material = {"density": 2151, "youngs_modulus": "3GPa", "poisson_ratio": 0.46, "wall_damping": 20}
    cols = [c for f in FIT_FEATURES for c in (f, f"{f}_err")]
    rng = np.random.default_rng(seed)
    (folder / "sets").mkdir(parents=True, exist_ok=True)
    for k in range(distinct):
        e = float(np.exp(rng.uniform(math.log(1.5e9), math.log(3e9))))
        ds = synthetic_strikes({"wall": "specimen", "t_end": "1.0ms"}, 8, materials={"specimen": material},
                               values={"medium.youngs_modulus": e}, seed=1000 + k)
        with (folder / f"sets/s{k:03d}.csv").open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for s in analyze_traces(ds)["strikes"]:
                w.writerow(["" if s.get(c) is None else s[c] for c in cols])
    side = math.ceil(math.sqrt(n))
    index = folder / f"index_{n}.csv"
    with index.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["file", "x", "y"])
        for p in range(n):
            w.writerow([f"sets/s{p % distinct:03d}.csv", f"{p % side}mm", f"{p // side}mm"])
    return index


def _warm() -> None:
    import granwave.study.inverse.scan  # noqa: F401
    from granwave.solver.batch import warm_up

    warm_up()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scaling-n", type=int, default=256)
    ap.add_argument("--distinct", type=int, default=40)
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds of the Dask pair (best kept)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    warnings.simplefilter("ignore")  # (the paper's drop is just past the yield onset: every run says it)
    tmp = Path(tempfile.mkdtemp(prefix="granwave-bench-scan-"))
    os.environ["GRANWAVE_CACHE_DIR"] = str(tmp / "cache")
    from granwave.core.examples import example_path
    from granwave.solver.batch import warm_up
    from granwave.study.inverse.scan import fit_each

    warm_up()
    fit_file = example_path("scan_plate.toml")
    index = make_data(tmp, args.n, args.distinct)
    out = {"machine": f"{platform.machine()} {os.cpu_count()} cores", "load_average": os.getloadavg()[0]}
    if args.n > 0:
        t0 = time.perf_counter()
        ds = fit_each(fit_file, index, tmp / "scan.zarr", workers=args.workers, progress=False)
        t_scan = time.perf_counter() - t0
        methods = {str(m): int((ds.method.values == m).sum()) for m in np.unique(ds.method.values)}
        out.update({"n": args.n, "workers": args.workers, "scan_s": t_scan, "methods": methods,
                    "failed": int(ds.failed.values.sum()), "median_fit_s": float(np.nanmedian(ds.wall_time_s.values)),
                    "build_s": float(ds.attrs["emulator_build_s"])})
        out["per_point_s"] = (t_scan - out["build_s"]) / args.n
    if not args.no_dask:
        from granwave.core.workers import dask_client

        small = make_data(tmp / "small", args.scaling_n, args.distinct)
        clients = {}
        for w in (1, 2):
            t = time.perf_counter()
            clients[w] = dask_client("dask", w)
            clients[w][0].wait_for_workers(w)
            clients[w][0].run(_warm)  # (each worker imports granwave and loads the kernels: not the map's cost)
            out[f"dask_start_{w}_s"] = time.perf_counter() - t
        if args.n == 0:  # (the emulator, built once before the timed runs)
            fit_each(fit_file, small, tmp / "warm.zarr", workers=1, progress=False)
        rounds: dict[int, list[float]] = {1: [], 2: []}
        for r in range(args.rounds):  # (interleaved: the machine's other load moves between them)
            for w in (1, 2):
                t = time.perf_counter()
                fit_each(fit_file, small, tmp / f"dask{w}_{r}.zarr", scheduler=clients[w][0], progress=False)
                rounds[w].append(time.perf_counter() - t)
        for w in (1, 2):
            out[f"dask_{w}_s"] = min(rounds[w])
            out[f"dask_{w}_rounds_s"] = [round(x, 2) for x in rounds[w]]
            for obj in clients[w][1]:
                obj.close()
        out["efficiency"] = out["dask_1_s"] / (2.0 * out["dask_2_s"])
        out["efficiency_rounds"] = [round(a / (2 * b), 3) for a, b in zip(rounds[1], rounds[2], strict=True)]
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"{k:18s} {v:.3f}" if isinstance(v, float) else f"{k:18s} {v}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
