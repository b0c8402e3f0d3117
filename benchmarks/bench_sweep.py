"""Sweep throughput: local threads (1, 2 workers), a Dask LocalCluster (2 workers), SciPy loop.

Run ``python benchmarks/bench_sweep.py`` (a 1,000-point sweep per column, a few minutes on two
cores) or ``--quick`` (200 points, fewer SciPy runs, one repeat). Everything is measured in this
one run, side by side, on the paper's problem: 20 beads of 440C on a 440C wall, 1.5 ms, accuracy
1e-4 (automatic dt), sensor on bead 7, record "sensors", outputs PSW/SSW time of flight and ratio
and wall contact time. The sweep axis is the wall dashpot gamma_w from 0 to twice its Table 2
value (so every point is a different run of the same cost); a second sweep varies the striker
velocity (0.2..0.8 m/s: shorter steps at higher speed).

The integrator is RK4 (``method = "rk4"``, fourth order, automatic step control); its
sensor-force error is measured first against a converged Verlet run (dt = 2e-9 s) on the paper's
point.

Columns. The main ones (local 1 and 2, dask 2, verlet, striker velocity) run round-robin,
``--repeats`` rounds of one sweep each, so that a drift of this shared machine hits them alike;
each reports its median (and its fastest round), and the ratios (2 workers over 1, Dask over
local) are medians of the ratios within a round:
  local 1 / local 2 : ``run_sweep(executor="local", workers=1|2)``, store writes included, kernel
                      loaded beforehand (compile excluded; it is cached on disk once per machine).
                      One worker runs in this process; two are forked worker processes, started
                      once per process by the first sweep (that start is shown apart).
  dask 2            : ``run_sweep(executor=client)`` on a ``LocalCluster(n_workers=2,
                      threads_per_worker=1)``, workers warmed up first; cluster start shown apart.
  verlet            : the same sweep with ``method = "verlet"`` (second order), 2 local workers.
  python loop       : ``for point: summary(granwave.simulate(...))``: the naive loop.
  scipy loop        : for each point ``simulate_reference(...)`` (solve_ivp DOP853 on the NumPy
                      RHS of ``granwave.solver.reference``), then detect_waves and
                      wall_contact_time; timed on a few points and scaled to the sweep size (said
                      so in the output).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import shutil
import statistics
import tempfile
import time
import warnings

import numba
import numpy as np

import granwave
from granwave.metrics.waves import detect_waves, summary, wall_contact_time
from granwave.solver.batch import warm_up
from granwave.study.sweep import SweepSpec, run_sweep

OUTPUTS = ["psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio", "wall_contact_time_s"]


GAMMA_W = 34.05  # Table 2, 440C wall [kg/s]


def make_spec(n: int, method: str = "rk4", axis: str = "medium.damping") -> SweepSpec:
    values = {"medium.damping": [0.0, 2 * GAMMA_W, n], "striker.velocity": [0.2, 0.8, n]}[axis]
    return SweepSpec.from_dict({
        "base": {"wall": "steel_440c", "t_end": 1.5e-3, "accuracy": 1e-4, "method": method},
        "axes": {axis: {"linspace": values}},
        "outputs": OUTPUTS,
    })


def timed_sweep(spec, tmp, name, repeats: int = 1, **kw) -> float:
    best = float("inf")
    for _ in range(repeats):
        path = os.path.join(tmp, name)
        shutil.rmtree(path, ignore_errors=True)
        t0 = time.perf_counter()
        ds = run_sweep(spec, path, progress=False, **kw)
        best = min(best, time.perf_counter() - t0)
        assert bool(ds.done.all()) and not bool(ds.failed.any()), name
    return best


def rk4_accuracy() -> tuple[float, float, float]:
    """(sensor-force error of rk4 at the automatic dt, that dt, the reference dt) on the paper's
    point, against a Verlet run at dt = 2e-9 s (max |difference| / max |reference|)."""
    ref = granwave.simulate(dt=2e-9, record="sensors").sensor_force.values[:, 0]
    ds = granwave.simulate(record="sensors", method="rk4")
    f = ds.sensor_force.values[:, 0]
    return float(np.max(np.abs(f - ref)) / np.max(np.abs(ref))), ds.attrs["dt_s"], 2e-9


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="200 points, 3 SciPy runs")
    ap.add_argument("--points", type=int, default=None, help="sweep size (default 1000)")
    ap.add_argument("--scipy-points", type=int, default=None,
                    help="points actually run by the SciPy loop (default 10, quick 3)")
    ap.add_argument("--scipy-rtol", type=float, default=1e-8)
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--repeats", type=int, default=None, help="interleaved rounds of the main "
                    "columns (default 5, quick 1); medians are reported")
    args = ap.parse_args()
    n = args.points or (200 if args.quick else 1000)
    n_sp = args.scipy_points or (3 if args.quick else 10)
    rep = args.repeats or (1 if args.quick else 5)
    spec = make_spec(n)

    print(f"granwave {granwave.__version__}, numba {numba.__version__}, "
          f"python {platform.python_version()}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f}")
    print(f"problem: 20-bead 440C chain on a 440C wall, 1.5 ms, accuracy 1e-4; {n} points, "
          f"gamma_w 0..{2 * GAMMA_W:g} kg/s; {rep} interleaved rounds")
    t0 = time.perf_counter()
    warm_up()
    print(f"kernel load (numba cache) {time.perf_counter() - t0:.2f} s")
    err, dt_rk4, dt_ref = rk4_accuracy()
    print(f"rk4 with its automatic step control (largest step {dt_rk4:.3g} s): sensor-force error "
          f"{err:.2e} of the peak over the record (reference: verlet at dt {dt_ref:g} s)")

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        # a short untimed sweep first: imports, zarr, the worker processes (kept for the others)
        t0 = time.perf_counter()
        timed_sweep(make_spec(8), tmp, "warm.zarr", workers=2)
        print(f"first sweep of this process (forks the 2 local workers): "
              f"{time.perf_counter() - t0:.2f} s, not in the sweep times")
        timed_sweep(make_spec(8, "verlet"), tmp, "warmv.zarr", workers=2)
        # the main columns run round-robin, one sweep of each per round, so that a drift of this
        # shared machine hits all of them alike; ratios are taken within a round
        cols = {"local, 1 worker": (spec, {"workers": 1}),
                "local, 2 workers": (spec, {"workers": 2})}
        with contextlib.ExitStack() as stack:
            start = None
            if not args.no_dask:
                from distributed import Client, LocalCluster

                t0 = time.perf_counter()
                cluster = stack.enter_context(LocalCluster(
                    n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                    silence_logs=40))
                client = stack.enter_context(Client(cluster))
                client.wait_for_workers(2)
                client.run(warm_up)
                start = time.perf_counter() - t0
                timed_sweep(make_spec(8), tmp, "dwarm.zarr", executor=client)
                cols["dask LocalCluster, 2 workers"] = (spec, {"executor": client})
            cols["local, 2 workers, method verlet"] = (make_spec(n, "verlet"), {"workers": 2})
            cols["local, 2 workers, striker velocity 0.2..0.8 m/s"] = (
                make_spec(n, axis="striker.velocity"), {"workers": 2})
            times: dict[str, list[float]] = {k: [] for k in cols}
            for _ in range(rep):
                for k, (sp, kw) in cols.items():
                    times[k].append(timed_sweep(sp, tmp, "col.zarr", 1, **kw))
        med = {k: statistics.median(v) for k, v in times.items()}
        for k in cols:
            rows.append((k, med[k], min(times[k])))
        w2 = med["local, 2 workers"]
        wd = med.get("dask LocalCluster, 2 workers")
        wv = med["local, 2 workers, method verlet"]
        speedups = [a / b for a, b in zip(times["local, 1 worker"], times["local, 2 workers"],
                                          strict=True)]
        if not args.quick:  # the per-sweep fixed cost (store creation, opening) amortised
            big = 10 * n
            wb = timed_sweep(make_spec(big), tmp, "big.zarr", 1, workers=2) * n / big
            rows.append((f"local, 2 workers, {big} points (scaled to {n})", wb, wb))
        # the naive loop over simulate()
        m = min(n, 50 if args.quick else 200)
        t0 = time.perf_counter()
        for i in range(m):
            run = spec.run(i * (n // m))
            summary(granwave.simulate(run, record="sensors"))
        wl = (time.perf_counter() - t0) * n / m
        rows.append((f"python loop over simulate() ({m} run, scaled)", wl, wl))
        try:
            from granwave.solver.reference import simulate_reference
        except ImportError:
            simulate_reference = None
        if simulate_reference is None:
            print("scipy column skipped: granwave.solver.reference is not available")
        else:
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                for i in range(n_sp):
                    run = spec.run(i * (n // n_sp))
                    o = run.options
                    ds = simulate_reference(run.chain, run.medium, striker=run.striker,
                                            method="DOP853", rtol=args.scipy_rtol,
                                            record="sensors", t_end=o.t_end,
                                            output_interval=o.output_interval,
                                            sensors=o.sensors, gravity=o.gravity,
                                            initial=o.initial, precompression=o.precompression,
                                            clip=o.clip)
                    detect_waves(ds)  # the same outputs as the sweep
                    wall_contact_time(ds)
            ws = (time.perf_counter() - t0) * n / n_sp
            rows.append((f"scipy solve_ivp DOP853 rtol {args.scipy_rtol:g} loop "
                         f"({n_sp} run, scaled)", ws, ws))

    print()
    print(f"{'executor':58s} {'wall [s]':>9s} {'sims/s':>9s} {'ms/sim':>8s} {'best sims/s':>12s}")
    for name, w, wbest in rows:
        print(f"{name:58s} {w:9.2f} {n / w:9.1f} {1e3 * w / n:8.3f} {n / wbest:12.1f}")
    print(f"(main columns: median of {rep} interleaved rounds; 'best' = fastest round)")
    print()
    sp = statistics.median(speedups)
    print(f"efficiency of 2 local workers over 1: {sp / 2:.0%} (speed-up {sp:.2f}x, median of "
          f"the rounds' ratios: {', '.join(f'{x:.2f}' for x in speedups)})")
    if wd is not None:
        over = [(d - b) / n for d, b in zip(times["dask LocalCluster, 2 workers"],
                                             times["local, 2 workers"], strict=True)]
        print(f"dask overhead per point against local (2 workers each): "
              f"{1e3 * statistics.median(over):+.3f} ms ({wd / w2 - 1:+.0%}); cluster start "
              f"{start:.1f} s (not in the sweep time)")
    best = min(w for _, w, _ in rows[:3])
    fastest = min(wb for _, _, wb in rows[:3])
    print(f"rk4 vs verlet (2 local workers): {wv / w2:.1f}x")
    print(f"best sweep vs python loop over simulate(): {wl / best:.1f}x")
    if simulate_reference is not None:
        print(f"best sweep vs scipy loop: {ws / best:.0f}x")
    print(f"target of the issue: 5000 sims/s on 2 cores; best here {n / best:.0f} sims/s (median), "
          f"{n / fastest:.0f} sims/s (fastest round)")


if __name__ == "__main__":
    main()
