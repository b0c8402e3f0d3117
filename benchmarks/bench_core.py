"""Core benchmark: accuracy and speed of the compiled kernel against SciPy on the paper's case.

Run ``python benchmarks/bench_core.py`` (about a minute or two) or ``--quick`` (fewer repeats,
smaller searches, a shorter large-chain run). Everything is measured in this one run, side by side:

(i)   a converged reference: sensor-7 force of granwave at dt = 2e-9 s (cross-checked against the
      SciPy reference at rtol = 1e-11);
(ii)  granwave, Verlet and RK4 (``method="rk4"``): the automatic dt for accuracy 1e-4 and its
      sensor-force error against the reference (relative to the reference's maximum, over the whole
      record), the largest dt within 1e-4, compile time (cold on-disk cache, fresh interpreter),
      time of a first call that loads the cache, steady-state time at the automatic dt; and RK4
      as users get it without a dt: the step control (the step follows the stiffest contact);
(iii) scipy.integrate.solve_ivp (LSODA, DOP853) on the NumPy reference right-hand side, with rtol
      tightened until the same accuracy is reached;
(iv)  the speed-up of granwave over the faster SciPy method;
(v)   throughput (bead-steps per second) on an undamped chain of 10^5 beads.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import warnings

import numba
import numpy as np
import scipy

import granwave
from granwave.solver.assembly import assemble
from granwave.solver.reference import simulate_reference
from granwave.solver.timestep import choose_time_step

TARGET = 1e-4  # relative sensor-force accuracy
T_END = 1.5e-3  # the paper's default record
DT_REF = 2e-9  # converged granwave reference
SENSOR = 7

_FIRST_CALL = r"""
import json, sys, time
t0 = time.perf_counter()
import granwave
t1 = time.perf_counter()
ds = granwave.simulate(dt=float(sys.argv[1]), record="sensors", method="verlet")
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "first_call_s": t2 - t1,
                  "compile_s": ds.attrs["compile_time_s"], "integrate_s": ds.attrs["wall_time_s"]}))
"""


def rel_err(f, ref) -> float:
    """max |f - ref| / max |ref| over the whole record."""
    return float(np.max(np.abs(f - ref)) / np.max(np.abs(ref)))


def sensor(ds) -> np.ndarray:
    return ds.sensor_force.sel(sensor=SENSOR).values


def run_granwave(dt: float, method: str = "verlet") -> tuple[np.ndarray, float, float]:
    """(sensor force, integration time, whole-call time) of the paper case at ``dt``."""
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", granwave.UnderResolvedWarning)
        ds = granwave.simulate(t_end=T_END, dt=dt, record="sensors", method=method)
    total = time.perf_counter() - t0
    return sensor(ds), ds.attrs["wall_time_s"], total


def run_controlled() -> tuple[np.ndarray, float, float, dict]:
    """run_granwave for RK4 with its automatic step control (dt not given); and the attributes."""
    t0 = time.perf_counter()
    ds = granwave.simulate(t_end=T_END, record="sensors", method="rk4")
    total = time.perf_counter() - t0
    return sensor(ds), ds.attrs["wall_time_s"], total, dict(ds.attrs)


def largest_dt(ref: np.ndarray, dt0: float, quick: bool, method: str = "verlet"
               ) -> tuple[float, float, int]:
    """Largest dt with error <= TARGET: geometric scan from dt0, then bisection (in log dt)."""
    cache: dict[float, float] = {}

    def err(dt: float) -> float:
        if dt not in cache:
            try:
                cache[dt] = rel_err(run_granwave(dt, method)[0], ref)
            except granwave.SimulationError:
                cache[dt] = math.inf
        return cache[dt]

    factor = 1.25
    if err(dt0) <= TARGET:
        good = dt0
        bad = dt0 * factor
        while err(bad) <= TARGET:
            good, bad = bad, bad * factor
    else:
        bad = dt0
        good = dt0 / factor
        while err(good) > TARGET:
            bad, good = good, good / factor
    for _ in range(3 if quick else 6):
        mid = math.sqrt(good * bad)
        if err(mid) <= TARGET:
            good = mid
        else:
            bad = mid
    return good, err(good), len(cache)


def first_call_times(dt: float) -> tuple[dict, dict]:
    """Fresh interpreters on an empty numba cache: the first compiles, the second loads it."""
    out = []
    with tempfile.TemporaryDirectory() as cache_dir:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
        for _ in range(2):
            res = subprocess.run([sys.executable, "-c", _FIRST_CALL, repr(dt)], env=env,
                                 capture_output=True, text=True, check=True)
            out.append(json.loads(res.stdout.strip().splitlines()[-1]))
    return out[0], out[1]


def run_scipy(method: str, ref: np.ndarray, quick: bool) -> dict:
    """Tighten rtol by half decades from 1e-4 until the sensor force is within TARGET."""
    tried = []
    for k in range(0, 15):
        rtol = 10.0 ** (-4.0 - 0.5 * k)
        ds = simulate_reference(t_end=T_END, method=method, rtol=rtol, record="sensors")
        err = rel_err(sensor(ds), ref)
        tried.append((rtol, err))
        if err <= TARGET:
            times = [ds.attrs["wall_time_s"]]
            for _ in range(0 if quick else 2):
                again = simulate_reference(t_end=T_END, method=method, rtol=rtol,
                                           record="sensors")
                times.append(again.attrs["wall_time_s"])
            return {"method": method, "rtol": rtol, "err": err, "time": statistics.median(times),
                    "nfev": ds.attrs["rhs_evaluations"], "tried": tried}
    raise RuntimeError(f"{method}: accuracy {TARGET} not reached; tried {tried}")


def big_chain(quick: bool) -> dict:
    """Bead-steps per second of an undamped 10^5-bead chain (only the kernel time counts)."""
    chain = granwave.Chain.uniform(100_000, damping=granwave.LinearDashpot(0.0))
    wall = granwave.Wall("steel_440c", damping=0.0)
    kw = dict(gravity=False, initial="touching", record="sensors", sensors=(1,), method="verlet")
    asm = assemble(chain, wall, granwave.Striker(), gravity=False, initial="touching")
    dt = choose_time_step(asm)
    # calibrate: seconds per step on a short run, then aim at a few seconds
    probe = granwave.simulate(chain, wall, t_end=100 * dt, **kw)
    per_step = probe.attrs["wall_time_s"] / probe.attrs["steps"]
    target_s = 1.0 if quick else 4.0
    n_steps = max(100, int(target_s / per_step))
    ds = granwave.simulate(chain, wall, t_end=n_steps * dt, **kw)
    nb = asm.n_bodies
    steps = ds.attrs["steps"]
    return {"n_bodies": nb, "dt": dt, "steps": steps, "t_end": n_steps * dt,
            "wall": ds.attrs["wall_time_s"],
            "rate": nb * steps / ds.attrs["wall_time_s"],
            "events": ds.attrs["contact_events"]}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and a shorter big run")
    args = ap.parse_args(argv)
    quick = args.quick
    repeats = 5 if quick else 21

    print("granwave core benchmark" + (" (--quick)" if quick else ""))
    print(f"  {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs; python {platform.python_version()}, numpy {np.__version__}, "
          f"scipy {scipy.__version__}, numba {numba.__version__}, granwave {granwave.__version__}")
    print(f"  case: granwave.simulate() defaults (20 steel_440c beads, steel wall, gravity, "
          f"damping, static start), t_end = {T_END * 1e3:g} ms, sensor {SENSOR}, "
          f"target {TARGET:g} of max|F|")

    # (i) converged reference
    granwave.solver.simulate.warm_up()
    ref, t_ref, _ = run_granwave(DT_REF)
    ref_half, _, _ = run_granwave(2 * DT_REF)
    sp_ref = simulate_reference(t_end=T_END, rtol=1e-11, record="sensors")
    print("\n(i) reference")
    print(f"  granwave dt = {DT_REF:g} s: max sensor force {np.max(ref):.4f} N "
          f"({t_ref:.2f} s); vs dt = {2 * DT_REF:g} s: {rel_err(ref_half, ref):.1e}; "
          f"vs SciPy DOP853 rtol 1e-11: {rel_err(sensor(sp_ref), ref):.1e}")

    # (ii) granwave at the largest dt reaching the target, both integrators
    asm = assemble(granwave.Chain.uniform(), granwave.Wall("steel_440c"), granwave.Striker())
    gw = {}
    print("\n(ii) granwave")
    for method in ("verlet", "rk4"):
        granwave.solver.simulate.warm_up(method)
        dt_auto = choose_time_step(asm, TARGET, method)
        err_auto = rel_err(run_granwave(dt_auto, method)[0], ref)
        dt_m, err_m, n_tried = largest_dt(ref, dt_auto, quick, method)
        # timed at the automatic dt (what users get), interleaved with nothing else
        runs = [run_granwave(dt_auto, method) for _ in range(repeats)]
        steps = int(math.ceil(T_END / dt_auto - 1e-9))
        gw[method] = {"dt": dt_auto, "err": err_auto, "steps": steps,
                      "t_int": statistics.median(r[1] for r in runs),
                      "t_call": statistics.median(r[2] for r in runs)}
        print(f"  {method}: automatic dt {dt_auto:.4g} s ({steps} steps) gives error "
              f"{err_auto:.2e}; largest dt with error <= {TARGET:g}: {dt_m:.4g} s (error "
              f"{err_m:.2e}; {n_tried} dt tried)")
    # what users get from method="rk4" without a dt: the step follows the contacts
    ctrl = [run_controlled() for _ in range(repeats)]
    attrs = ctrl[0][3]
    gw["rk4 step control"] = {"dt": attrs["dt_s"], "err": rel_err(ctrl[0][0], ref),
                              "steps": attrs["steps"],
                              "t_int": statistics.median(r[1] for r in ctrl),
                              "t_call": statistics.median(r[2] for r in ctrl)}
    g = gw["rk4 step control"]
    print(f"  rk4, automatic step control (omega*h = {attrs['step_control']:.3g}): {g['steps']} "
          f"steps (largest {g['dt']:.4g} s, events included) give error {g['err']:.2e}")
    dt_gw = gw["verlet"]["dt"]
    cold, warm = first_call_times(dt_gw)
    print(f"  fresh interpreter, empty numba cache: import {cold['import_s']:.2f} s, compile "
          f"{cold['compile_s']:.2f} s, first call {cold['first_call_s']:.2f} s")
    print(f"  fresh interpreter, cache hit:         import {warm['import_s']:.2f} s, cache load "
          f"{warm['compile_s']:.2f} s, first call {warm['first_call_s']:.2f} s")

    # (iii) SciPy on the NumPy reference RHS
    print("\n(iii) SciPy solve_ivp on the NumPy right-hand side")
    sp = [run_scipy(m, ref, quick) for m in ("LSODA", "DOP853")]
    for r in sp:
        path = ", ".join(f"{rt:.0e}: {e:.1e}" for rt, e in r["tried"])
        print(f"  {r['method']}: rtol -> error  {path}")

    # the table
    label = {"verlet": "Verlet", "rk4": "RK4, fixed dt", "rk4 step control": "RK4, step control"}
    rows = [(f"granwave ({label[m]})", f"{'dt =' if m != 'rk4 step control' else 'h <='} "
             f"{g['dt']:.3g} s", g["err"], g["t_int"], g["t_call"], f"{g['steps']} steps")
            for m, g in gw.items()]
    for r in sp:
        rows.append((f"SciPy {r['method']} (NumPy RHS)", f"rtol = {r['rtol']:.1e}", r["err"],
                     r["time"], r["time"], f"{r['nfev']} RHS evals"))
    print(f"\n  {'method':<28} {'setting':<18} {'error':>9} {'integrate':>11} {'call':>10}  work")
    for name, setting, err, ti, tc, work in rows:
        print(f"  {name:<28} {setting:<18} {err:>9.2e} {ti * 1e3:>9.2f} ms {tc * 1e3:>7.1f} ms"
              f"  {work}")
    print(f"  (granwave: median of {repeats} runs; 'integrate' = ds.attrs['wall_time_s'], "
          "'call' = whole simulate() call; SciPy: time in solve_ivp, median of "
          f"{1 if quick else 3})")

    # (iv) speed-up
    best = min(sp, key=lambda r: r["time"])
    for m, g in gw.items():
        print(f"\n(iv) speed-up of {m} vs the faster SciPy method ({best['method']}): "
              f"{best['time'] / g['t_int']:.0f}x (integration), "
              f"{best['time'] / g['t_call']:.0f}x (whole call)", end="")
    print(f"\n     rk4 vs verlet (integration, same accuracy target): "
          f"{gw['verlet']['t_int'] / gw['rk4']['t_int']:.1f}x (fixed dt), "
          f"{gw['verlet']['t_int'] / gw['rk4 step control']['t_int']:.1f}x (step control)")

    # (v) big chain
    big = big_chain(quick)
    print("\n(v) undamped chain of 10^5 beads (no gravity, touching start, Wall damping 0)")
    print(f"  {big['n_bodies']} bodies, dt = {big['dt']:.3g} s, {big['steps']} steps "
          f"(t_end = {big['t_end'] * 1e6:.1f} us, {big['events']} contact events): "
          f"{big['wall']:.2f} s -> {big['rate']:.3g} bead-steps/s "
          f"({1e9 / big['rate']:.2f} ns per bead-step)")


if __name__ == "__main__":
    main()
