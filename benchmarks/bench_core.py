"""Core benchmark: accuracy and speed of granwave against tuned SciPy peers on the paper's case.

Run ``python benchmarks/bench_core.py`` (a minute or two, most of it the cold compile of (ii)) or
``--quick`` (fewer bisections, a shorter large-chain run); ``--json FILE`` also writes the figures
as JSON (``-``: to stdout after the text). Everything is measured in this one run, side by side:

(i)   a converged reference: sensor-7 force of granwave at dt = 2e-9 s (Verlet), cross-checked
      against DOP853 at rtol = 1e-11 on the peers' own NumPy right-hand side (benchmarks/_peers.py:
      the same model written independently; its arrays and static start are compared with
      granwave's assembly, its RHS with granwave's solver/reference.py);
(ii)  granwave, Verlet and RK4: the automatic dt for accuracy 1e-4 and its sensor-force error
      against the reference (relative to the reference's maximum, over the whole record), the
      largest dt within 1e-4, compile time (cold on-disk cache, fresh interpreter), time of a
      first call that loads the cache; RK4 with its step control, what ``simulate()`` does by
      default on a wall;
(iii) the peers: scipy.integrate.solve_ivp with LSODA, DOP853 and Radau (analytic Jacobian), and
      LSODA through scipy.integrate.odeint, on the vectorised NumPy RHS, with per-component atol
      (1e-6 rtol m for positions, 0.1 rtol m/s for velocities) and rtol tightened by quarter
      decades (then bisected, without --quick) until the whole-record error is <= 1e-4;
(iv)  the timings: granwave's ``simulate()`` with its default options (``method="auto"``, which
      is rk4 with step control here; ``record="sensors"``: the sensor, the last bead, their
      contacts and the wall), the same with ``record="all"`` (every bead and contact and the
      energies at every sample, what a peer's call returns), ``method="rk4"`` at a fixed dt,
      ``method="verlet"``, and
      each tuned peer, interleaved in this process, medians of ``--rounds`` (5) rounds, each
      round a burst of calls in a row per contestant (~20 ms of it, at most 50; the burst's
      median: the steady state of repeated runs; the burst's first, cold, call reported too); the
      integration time (granwave: ``ds.attrs["wall_time_s"]``, the kernel and its sampling; a
      peer: the time in solve_ivp / odeint, sampling at the output times included) and the whole
      call (granwave: ``simulate()``, with validation, checks, energies and the xarray Dataset; a
      peer: building its RHS, integrating and the forces of every link at every sample); ratios
      against the tuned solve_ivp LSODA and against the fastest peer;
(v)   throughput (bead-steps per second) on an undamped chain of 10^5 beads.

Radau is given the analytic Jacobian: with finite differences (``jac=None``, or ``jac_sparsity``
on the tridiagonal pattern) it returns garbage on this case (error ~1 of the peak and more; (iii)
prints it), and so does granwave's solver/reference.py with Radau. The cause is the static start:
the striker touches bead 1 exactly (delta = 0) while closing, where the clipped dashpot force jumps
by gamma_c v0 = 2 N, and the first Jacobian is a difference quotient across that jump; moved
1e-13 m apart, the same finite-difference runs reach 5e-5. LSODA never switches to its stiff mode
here, so a Jacobian changes nothing for it.
"""

from __future__ import annotations

import argparse
import gc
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
from granwave.solver.methods import choose_time_step
from granwave.solver.reference import rhs as reference_rhs
from granwave.solver.simulate import prepare_run

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _peers  # noqa: E402  (the peers' model, next to this file)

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


def rhs_check(model: _peers.Model, u: np.ndarray, v: np.ndarray) -> float:
    """Largest relative difference of the peers' RHS from granwave's solver/reference.py RHS."""
    asm = prepare_run().asm
    f = _peers.RHS(model)
    worst = 0.0
    for y in np.concatenate((u, v), axis=1):
        a, b = f.fun(0.0, y), reference_rhs(0.0, y, asm)
        worst = max(worst, float(np.max(np.abs(a - b)) / np.max(np.abs(b))))
    return worst


def tune_peer(model: _peers.Model, name: str, ref: np.ndarray, quick: bool) -> dict:
    """The loosest rtol (quarter decades from 1e-3, then bisected) with error <= TARGET."""
    method, jac = _peers.PEERS[name]
    tried: dict[float, float] = {}

    def err(rtol: float) -> float:
        if rtol not in tried:
            tried[rtol] = rel_err(_peers.solve(model, method, rtol, jac)["sensor"], ref)
        return tried[rtol]

    bad = None
    for k in range(0, 33):
        rtol = 10.0 ** (-3.0 - 0.25 * k)
        if err(rtol) <= TARGET:
            break
        bad = rtol
    else:
        raise RuntimeError(f"{name}: accuracy {TARGET} not reached; tried {tried}")
    good = rtol
    if bad is not None:
        for _ in range(0 if quick else 2):
            mid = math.sqrt(good * bad)
            if err(mid) <= TARGET:
                good = mid
            else:
                bad = mid
    return {"peer": name, "method": method, "jac": jac, "rtol": good, "err": tried[good],
            "tried": sorted(tried.items(), reverse=True)}


def run_gw(kw: dict) -> dict:
    """One timed ``granwave.simulate(**kw)`` call (the paper case, default options otherwise)."""
    t0 = time.perf_counter()
    ds = granwave.simulate(**kw)
    t_call = time.perf_counter() - t0
    return {"sensor": sensor(ds), "t_int": ds.attrs["wall_time_s"], "t_call": t_call,
            "attrs": ds.attrs}


def median(xs) -> float:
    return float(statistics.median(xs))


def main(argv=None) -> None:
    """Run the benchmark; granwave's warnings are collected and summarised at the end."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _main(argv)
    seen: dict[str, list] = {}
    for w in caught:
        seen.setdefault(w.category.__name__, [0, str(w.message)])[0] += 1
    for cat, (count, msg) in seen.items():
        print(f"  warnings: {count} x {cat}, the first: {msg}")


def _main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="fewer bisections (dt and rtol) and a shorter big run")
    ap.add_argument("--rounds", type=int, default=5,
                    help="interleaved timing rounds; the medians are reported (default 5)")
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON ('-': stdout)")
    args = ap.parse_args(argv)
    quick = args.quick
    rounds = max(1, args.rounds)
    out: dict = {"quick": quick, "rounds": rounds, "target": TARGET, "t_end": T_END,
                 "sensor": SENSOR, "load_before": os.getloadavg()}

    print("granwave core benchmark" + (" (--quick)" if quick else ""))
    print(f"  {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs; python {platform.python_version()}, numpy {np.__version__}, "
          f"scipy {scipy.__version__}, numba {numba.__version__}, granwave {granwave.__version__}")
    print("  load average (1, 5, 15 min) at the start: "
          + ", ".join(f"{x:.2f}" for x in out["load_before"]))
    print(f"  case: granwave.simulate() defaults (20 steel_440c beads, steel wall, gravity, "
          f"damping, static start), t_end = {T_END * 1e3:g} ms, sensor {SENSOR}, "
          f"target {TARGET:g} of max|F|")

    # (i) converged reference, and the peers' model against granwave's
    granwave.solver.simulate.warm_up()
    granwave.solver.simulate.warm_up("verlet")
    ref, t_ref, _ = run_granwave(DT_REF)
    ref_half, _, _ = run_granwave(2 * DT_REF)
    model = _peers.paper_model(t_end=T_END, sensor=SENSOR)
    d_arrays = _peers.check_against_granwave(model)
    tight = _peers.solve(model, "DOP853", 1e-11)
    d_rhs = rhs_check(model, tight["u"][::10], tight["v"][::10])
    e_tight = rel_err(tight["sensor"], ref)
    print("\n(i) reference")
    print(f"  granwave dt = {DT_REF:g} s (Verlet): max sensor force {np.max(ref):.4f} N "
          f"({t_ref:.2f} s); vs dt = {2 * DT_REF:g} s: {rel_err(ref_half, ref):.1e}; "
          f"vs DOP853 rtol 1e-11 on the peers' NumPy RHS: {e_tight:.1e} "
          f"({tight['t_int']:.2f} s)")
    print(f"  peers' model vs granwave's assembly (masses, stiffnesses, dashpots, static start, "
          f"output times): {d_arrays:.1e}; its RHS vs solver/reference.py at "
          f"{len(tight['u'][::10])} states of the record: {d_rhs:.1e}")
    if e_tight > 1e-6 or d_arrays > 1e-12 or d_rhs > 1e-12:
        raise RuntimeError("the peers' model does not match granwave's")
    out["reference"] = {"dt": DT_REF, "peak_N": float(np.max(ref)), "time_s": t_ref,
                        "vs_dt_x2": rel_err(ref_half, ref), "vs_dop853_1e-11": e_tight,
                        "model_arrays_diff": d_arrays, "rhs_diff": d_rhs}

    # (ii) granwave at the largest dt reaching the target, both integrators
    asm = assemble(granwave.Chain.uniform(), granwave.Wall("steel_440c"), granwave.Striker())
    dts = {}
    print("\n(ii) granwave")
    for method in ("verlet", "rk4"):
        granwave.solver.simulate.warm_up(method)
        dt_auto = choose_time_step(asm, TARGET, method)
        err_auto = rel_err(run_granwave(dt_auto, method)[0], ref)
        dt_m, err_m, n_tried = largest_dt(ref, dt_auto, quick, method)
        dts[method] = dt_auto
        print(f"  {method}: automatic dt {dt_auto:.4g} s "
              f"({int(math.ceil(T_END / dt_auto - 1e-9))} steps) gives error {err_auto:.2e}; "
              f"largest dt with error <= {TARGET:g}: {dt_m:.4g} s (error {err_m:.2e}; "
              f"{n_tried} dt tried)")
        out[f"largest_dt_{method}"] = {"dt_auto": dt_auto, "err_auto": err_auto,
                                       "dt_largest": dt_m, "err_largest": err_m}
    cold, warm = first_call_times(dts["verlet"])
    print(f"  fresh interpreter, empty numba cache: import {cold['import_s']:.2f} s, compile "
          f"{cold['compile_s']:.2f} s, first call {cold['first_call_s']:.2f} s")
    print(f"  fresh interpreter, cache hit:         import {warm['import_s']:.2f} s, cache load "
          f"{warm['compile_s']:.2f} s, first call {warm['first_call_s']:.2f} s")
    out["first_call"] = {"cold": cold, "cache_hit": warm}

    # (iii) the peers, each tuned to the target
    print("\n(iii) peers: NumPy RHS (benchmarks/_peers.py), atol 1e-6 rtol m / 0.1 rtol m/s; "
          "rtol -> error")
    tuned = {}
    for name in _peers.PEERS:
        r = tune_peer(model, name, ref, quick)
        tuned[name] = r
        path = ", ".join(f"{rt:.2e}: {e:.1e}" for rt, e in r["tried"])
        print(f"  {name}: {path}")
        print(f"  {'':{len(name)}}  -> rtol = {r['rtol']:.3g} (error {r['err']:.2e})")
    rad = tuned["Radau"]
    for jac in ("sparsity", None):
        e = rel_err(_peers.solve(model, "Radau", rad["rtol"], jac)["sensor"], ref)
        print(f"  Radau at rtol {rad['rtol']:.3g} with "
              f"{'jac_sparsity (tridiagonal)' if jac else 'a dense finite-difference'} Jacobian "
              f"instead of the analytic one: error {e:.2e}")
        out[f"radau_fd_{jac or 'dense'}_err"] = e
    out["peers_tuning"] = {name: {"rtol": r["rtol"], "err": r["err"], "tried": r["tried"]}
                           for name, r in tuned.items()}

    # (iv) the timings, interleaved: every round runs every contestant once, in a rotated order
    contestants = {
        "granwave simulate() (default)": ("gw", {}),
        "granwave record='all'": ("gw", {"record": "all"}),
        "granwave rk4": ("gw", {"method": "rk4"}),
        "granwave rk4, fixed dt": ("gw", {"method": "rk4", "dt": dts["rk4"]}),
        "granwave verlet": ("gw", {"method": "verlet"}),
    }
    for name, r in tuned.items():
        contestants[f"SciPy {name}"] = ("peer", r)

    def run_one(kind, arg) -> dict:
        if kind == "gw":
            return run_gw(arg)
        return _peers.solve(model, arg["method"], arg["rtol"], arg["jac"])

    burst = {}
    for c, (kind, arg) in contestants.items():  # warm every path; bursts of >= ~20 ms each
        t0 = time.perf_counter()
        run_one(kind, arg)
        burst[c] = max(1, min(50, round(0.02 / (time.perf_counter() - t0))))
    times: dict[str, dict[str, list]] = {c: {"t_int": [], "t_call": [], "t_cold": []}
                                         for c in contestants}
    first: dict[str, dict] = {}
    names = list(contestants)
    for k in range(rounds):
        for c in names[k % len(names):] + names[:k % len(names)]:
            gc.collect()  # (outside the timing: no contestant pays for another's garbage)
            # a burst of calls in a row, its median: the steady state of repeated runs (a study,
            # a sweep); the burst's first call follows another contestant's (cold caches)
            ti, tc = [], []
            for _ in range(burst[c]):
                res = run_one(*contestants[c])
                ti.append(res["t_int"])
                tc.append(res["t_call"])
                first.setdefault(c, res)
            times[c]["t_int"].append(median(ti))
            times[c]["t_call"].append(median(tc))
            times[c]["t_cold"].append(tc[0])
    rows = []
    for c, (kind, arg) in contestants.items():
        res = first[c]
        row = {"name": c, "err": rel_err(res["sensor"], ref),
               "t_int": median(times[c]["t_int"]), "t_call": median(times[c]["t_call"]),
               "t_int_all": times[c]["t_int"], "t_call_all": times[c]["t_call"]}
        if kind == "gw":
            at = res["attrs"]
            ctrl = at["step_control"]
            row["setting"] = (f"{at['method']}, h <= {at['dt_s']:.3g} s" if ctrl else
                              f"{at['method']}, dt = {at['dt_s']:.3g} s")
            row["work"] = f"{at['steps']} steps, {at['contact_events']} events"
            row.update(method=at["method"], dt=at["dt_s"], step_control=ctrl, steps=at["steps"])
        else:
            row["setting"] = f"rtol = {arg['rtol']:.3g}"
            row["work"] = (f"{res['nfev']} RHS evals"
                           + (f", {res['njev']} Jacobians, {res['nlu']} LU" if res["njev"] else ""))
            row.update(rtol=arg["rtol"], jac=arg["jac"], nfev=res["nfev"], njev=res["njev"])
        rows.append(row)
    peers = [r for r in rows if r["name"].startswith("SciPy")]
    lsoda = next(r for r in peers if r["name"] == "SciPy LSODA")
    best = min(peers, key=lambda r: r["t_int"])
    best_call = min(peers, key=lambda r: r["t_call"])

    print(f"\n(iv) timings: medians of {rounds} interleaved rounds, each round a burst of calls "
          "in a row per contestant (its median; granwave " + ", ".join(
              f"{burst[c]}" for c in names if not c.startswith("SciPy")) + " calls, the peers "
          + ", ".join(f"{burst[c]}" for c in names if c.startswith("SciPy")) + ")")
    hdr = (f"  {'':<30} {'setting':<28} {'error':>8} {'integrate':>10} {'call':>9}"
           f" {'vs LSODA int/call':>18} {'vs best int/call':>17}  work")
    print(hdr)
    for r in rows:
        ok = "" if r["err"] <= TARGET else " (!)"
        print(f"  {r['name']:<30} {r['setting']:<28} {r['err']:>8.2e}"
              f" {r['t_int'] * 1e3:>7.2f} ms {r['t_call'] * 1e3:>6.2f} ms"
              f" {lsoda['t_int'] / r['t_int']:>8.1f}x/{lsoda['t_call'] / r['t_call']:>6.1f}x"
              f" {best['t_int'] / r['t_int']:>8.1f}x/{best_call['t_call'] / r['t_call']:>6.1f}x"
              f"  {r['work']}{ok}")
    print(f"  error: max |F7 - ref| / max |ref| over the whole record (target {TARGET:g}; (!) "
          "misses it); 'vs': the peer's median time over this row's (>1: this row is faster);")
    print(f"  best peer: {best['name']} (integration), {best_call['name']} (whole call); "
          "granwave's 'integrate' is ds.attrs['wall_time_s'] (kernel and sampling), a peer's the "
          "time in solve_ivp/odeint")
    print("  every round (ms), and the fastest of them (a loaded machine preempts short runs):")
    for c in names:
        ti, tc = times[c]["t_int"], times[c]["t_call"]
        print(f"    {c:<30} integrate " + " ".join(f"{t * 1e3:.2f}" for t in ti)
              + f" (min {min(ti) * 1e3:.2f}); call " + " ".join(f"{t * 1e3:.2f}" for t in tc)
              + f" (min {min(tc) * 1e3:.2f})")
    gw_rows = [r for r in rows if not r["name"].startswith("SciPy")]
    lo = {r["name"]: (min(r["t_int_all"]), min(r["t_call_all"])) for r in rows}
    best_lo = min((lo[r["name"]][0], r["name"]) for r in peers)[1]
    best_lo_call = min((lo[r["name"]][1], r["name"]) for r in peers)[1]
    print(f"  the same ratios from the fastest rounds (best peer {best_lo}, {best_lo_call} for "
          "the call):")
    for r in gw_rows:
        mi, mc = lo[r["name"]]
        print(f"    {r['name']:<30} vs LSODA {lo['SciPy LSODA'][0] / mi:.1f}x/"
              f"{lo['SciPy LSODA'][1] / mc:.1f}x, vs best {lo[best_lo][0] / mi:.1f}x/"
              f"{lo[best_lo_call][1] / mc:.1f}x")
    print("  a burst's first call (after another contestant's, cold caches), median over the "
          "rounds:")
    for r in gw_rows:
        cold_call = median(times[r["name"]]["t_cold"])
        r["t_call_cold"] = cold_call
        print(f"    {r['name']:<30} call {cold_call * 1e3:.2f} ms: vs LSODA "
              f"{median(times['SciPy LSODA']['t_cold']) / cold_call:.1f}x")
    miss = [r["name"] for r in gw_rows if r["err"] > TARGET]
    print("  granwave within the target 1e-4 of the peak: "
          + ("all rows" if not miss else "NOT " + ", ".join(miss)))
    gv = next(r for r in gw_rows if r["name"] == "granwave verlet")
    gd = gw_rows[0]
    print(f"  default (rk4, step control) vs verlet: {gv['t_int'] / gd['t_int']:.2f}x "
          f"(integration), {gv['t_call'] / gd['t_call']:.2f}x (call)")
    out["timings"] = rows
    out["best_peer_integration"] = best["name"]
    out["best_peer_call"] = best_call["name"]

    # (v) big chain
    big = big_chain(quick)
    print("\n(v) undamped chain of 10^5 beads (no gravity, touching start, Wall damping 0)")
    print(f"  {big['n_bodies']} bodies, dt = {big['dt']:.3g} s, {big['steps']} steps "
          f"(t_end = {big['t_end'] * 1e6:.1f} us, {big['events']} contact events): "
          f"{big['wall']:.2f} s -> {big['rate']:.3g} bead-steps/s "
          f"({1e9 / big['rate']:.2f} ns per bead-step)")
    out["big_chain"] = big
    out["load_after"] = os.getloadavg()
    print("\n  load average (1, 5, 15 min) at the end: "
          + ", ".join(f"{x:.2f}" for x in out["load_after"]))
    if args.json:
        text = json.dumps(out, indent=1, default=float)
        if args.json == "-":
            print(text)
        else:
            with open(args.json, "w") as fh:
                fh.write(text + "\n")


if __name__ == "__main__":
    main()
