"""Fit speed (issue 11, section 6): ``granwave fit`` on synthetic features, against the sweep throughput.

Run ``python benchmarks/bench_fit.py`` (the fit's default sampler, ``granwave.study.inverse.spec``'s
DEFAULT_WALKERS x DEFAULT_STEPS, on both cases: minutes on two cores), ``--walkers N --steps N``
for another one (``--steps 300``: the issue's 24 x 300), or ``--quick`` (12 walkers x 40 steps, a
smoke run); ``--json`` prints one JSON object instead of the table. Everything is measured in this
one run, on this machine.

Cases (synthetic data: the features granwave predicts at the truth, as an AC-coupled sensor
measures them, plus a per-strike scatter of 2 µs in the times of flight and 0.004 in the ratios,
``--strikes`` strikes):
  wall  : the paper's chain on a PTFE wall; unknowns the wall modulus (log-uniform, 0.5..20 GPa;
          truth 1.5 GPa) and the wall dashpot gamma_w (uniform, 0..60 kg/s; truth Table 2's
          16.51 kg/s); 1.2 ms. Target of the issue: at most 60 s on two cores.
  layer : a 440C cap of unknown thickness on 25.4 mm of PTFE (a two-layer stack, radius
          9.525 mm, fixed base, as in the README); unknown ``medium.layers[0].length`` (uniform,
          3..10 mm; truth 6.35 mm); 1.5 ms. Target: at most 5 minutes.

Columns per case:
  fit wall       : wall time of ``granwave.study.inverse.fit`` (the likelihood's set-up, the start
                   scan, the sampler, the summary; the kernels loaded beforehand).
  sampling       : the summary's ``wall_time_s``.
  evaluations    : forward runs of the fit (the summary's ``evaluations``).
  fit evals/s    : forward runs / fit wall: the forward model's throughput inside the fit (the
                   runs of the posterior predictive, drawn after the sampler, counted too).
  batch pts/s    : ``run_batch`` on runs at parameter values drawn from the fit's own chain,
                   all in one batch (a sweep's throughput), and in batches of half the walkers
                   (what emcee's stretch and DE moves hand the kernels per call: they update the
                   ensemble in two halves; the snooker move in quarters), measured right after
                   the fit; and the time to build those
                   runs (``FitSpec.runs``), which the fit pays too and run_batch does not.
  in 95 %        : whether each truth lies inside the summary's 95 % interval.
  tau            : the integrated autocorrelation time per unknown (steps), and the kept steps
                   over the largest tau (the fit warns below 50).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numba
import numpy as np

import granwave
from granwave.config import build_run
from granwave.config.paths import apply
from granwave.metrics import dynamic_ratio
from granwave.solver.batch import run_batch, warm_up
from granwave.study.inverse import FitSpec, fit

FEATURES = ("psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio")
#: per-strike scatter of the synthetic strikes (a realistic drop: 0.3 % in the TOF, ~1 % in the ratios)
NOISE = {"psw_tof_s": 2e-6, "psw_ratio": 0.004, "ssw_tof_s": 2e-6, "ssw_ratio": 0.004}

CASES = {
    "wall": {
        "title": "PTFE wall: E (log-uniform) + gamma_w",
        "base": {"wall": "ptfe", "t_end": "1.2ms"},
        "unknowns": {"medium.youngs_modulus": {"range": ["0.5GPa", "20GPa"], "prior": "log-uniform"},
                     "medium.damping": {"range": [0.0, 60.0]}},
        "truth": {"medium.youngs_modulus": 1.5e9, "medium.damping": 16.51},
        "target_s": 60.0,
        "batch_points": 960,
    },
    "layer": {
        "title": "440C cap on 25.4 mm PTFE: cap thickness",
        "base": {"layers": "steel_440c:6.35mm,ptfe:25.4mm", "radius": "9.525mm", "t_end": "1.5ms"},
        "unknowns": {"medium.layers[0].length": {"range": ["3mm", "10mm"]}},
        "truth": {"medium.layers[0].length": 6.35e-3},
        "target_s": 300.0,
        "batch_points": 240,
    },
}


def synthetic_strikes(base: dict, truth: dict, n: int, seed: int) -> list[dict]:
    """``n`` noisy strikes of the features at ``truth`` (ratios of dynamic forces: AC coupling)."""
    run = apply(build_run(base), truth)
    (res,) = run_batch([run])
    m = dict(res.metrics)
    m["psw_ratio"], m["ssw_ratio"] = dynamic_ratio(m, "psw"), dynamic_ratio(m, "ssw")
    missing = [f for f in FEATURES if m.get(f) is None]
    if missing:
        raise SystemExit(f"the truth lacks {', '.join(missing)}: not a benchmark case")
    rng = np.random.default_rng(seed)
    return [{f: m[f] + rng.normal(0.0, NOISE[f]) for f in FEATURES} for _ in range(n)]


def batch_throughput(spec: FitSpec, values: np.ndarray, chunk: int) -> tuple[float, float, float]:
    """(ms per point to build the runs at ``values`` (spec.runs), points per second of run_batch on
    them in one batch, and in batches of ``chunk``)."""
    t0 = time.perf_counter()
    runs = spec.runs(values)
    build = (time.perf_counter() - t0) / len(runs) * 1e3
    t0 = time.perf_counter()
    res = run_batch(runs)
    one = len(runs) / (time.perf_counter() - t0)
    assert all(r.metrics is not None for r in res), "a run of the chain failed"
    t0 = time.perf_counter()
    for i in range(0, len(runs), chunk):
        run_batch(runs[i:i + chunk])
    chunked = len(runs) / (time.perf_counter() - t0)
    return build, one, chunked


def bench_case(name: str, case: dict, sampler: dict, n_strikes: int, batch_points: int, seed: int) -> dict:
    strikes = synthetic_strikes(case["base"], case["truth"], n_strikes, seed)
    spec = FitSpec.from_dict({"base": case["base"], "unknowns": case["unknowns"], "data": {"strikes": strikes},
                              "sampler": {**sampler, "seed": seed}})
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    result = fit(spec)
    wall = time.perf_counter() - t0
    s = result.summary
    # (the posterior predictive's runs: one batch after the sampler, not in the summary's evaluations)
    ppc = getattr(result, "predictive", None)
    predictive_runs = int(ppc.attrs.get("predictive_draws", 0)) * len(spec.datasets) if ppc is not None else 0
    flat = result.samples.reshape(-1, result.samples.shape[-1])
    rng = np.random.default_rng(seed)
    values = flat[rng.choice(len(flat), size=min(batch_points, len(flat)), replace=False)]
    half = max(1, spec.sampler.walkers // 2)  # (emcee's stretch move: one half of the walkers per batch)
    build, one, chunked = batch_throughput(spec, values, half)
    kept = spec.sampler.steps - spec.sampler.burn
    unknowns = {}
    for path, truth in case["truth"].items():
        row = s["unknowns"][path]
        tau = s["autocorr_time"].get(path)
        unknowns[path] = {"truth": truth, "median": row["median"], "low": row["low"], "high": row["high"],
                          "unit": row["unit"], "in_interval": bool(row["low"] <= truth <= row["high"]),
                          "autocorr_time": tau}
    taus = [u["autocorr_time"] for u in unknowns.values() if u["autocorr_time"] is not None]
    return {
        "case": name, "title": case["title"], "target_s": case["target_s"],
        "walkers": spec.sampler.walkers, "steps": spec.sampler.steps, "burn": spec.sampler.burn,
        "moves": s.get("sampler", {}).get("moves", "stretch"),
        "strikes": n_strikes, "fit_wall_s": wall, "sampling_wall_s": s["wall_time_s"],
        "evaluations": s["evaluations"], "fit_evals_per_s": (s["evaluations"] + predictive_runs) / wall,
        "batch_points": len(values), "batch_pts_per_s": one, "batch_size_per_step": half,
        "batch_pts_per_s_step_chunks": chunked, "build_ms_per_point": build,
        "acceptance_fraction": s["acceptance_fraction"],
        "kept_over_tau": (kept / max(taus)) if taus else None,
        "unknowns": unknowns, "warnings": s["warnings"], "load_average_at_start": load0,
    }


def fmt_value(x: float, unit: str) -> str:
    from granwave.core.units import format_quantity

    return format_quantity(x, unit) if unit not in ("", "1") else f"{x:.4g}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="12 walkers x 40 steps (a smoke run)")
    ap.add_argument("--walkers", type=int, default=None, help="walkers (default: the fit's default)")
    ap.add_argument("--steps", type=int, default=None, help="steps (default: the fit's default; burn: the "
                    "fit's rule)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--case", choices=[*CASES, "all"], default="all")
    ap.add_argument("--strikes", type=int, default=8, help="synthetic strikes per case (default 8)")
    ap.add_argument("--batch-points", type=int, default=None,
                    help="points of the run_batch comparison (default: the case's, 960 on the wall and "
                         "240 on the layers; quick 48)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    sampler = {"walkers": 12, "steps": 40} if args.quick else {}  # (else the fit's defaults)
    sampler.update({k: v for k, v in (("walkers", args.walkers), ("steps", args.steps)) if v is not None})
    names = list(CASES) if args.case == "all" else [args.case]

    header = {"granwave": granwave.__version__, "numba": numba.__version__, "python": platform.python_version(),
              "cpus": os.cpu_count(), "numba_threads": numba.config.NUMBA_NUM_THREADS,
              "load_average": os.getloadavg(), "quick": args.quick}
    t0 = time.perf_counter()
    warm_up()
    header["kernel_load_s"] = time.perf_counter() - t0
    if not args.json:
        print(f"granwave {header['granwave']}, numba {header['numba']}, python {header['python']}, "
              f"{header['cpus']} CPUs ({header['numba_threads']} kernel threads), load average "
              f"{' '.join(f'{x:.2f}' for x in header['load_average'])}")
        from granwave.study.inverse.spec import DEFAULT_STEPS, DEFAULT_WALKERS

        print(f"kernel load (numba cache) {header['kernel_load_s']:.2f} s; sampler "
              f"{sampler.get('walkers', DEFAULT_WALKERS)} walkers x {sampler.get('steps', DEFAULT_STEPS)} steps "
              f"(the fit's default: {DEFAULT_WALKERS} x {DEFAULT_STEPS})")
    rows = []
    for name in names:
        case = CASES[name]
        points = args.batch_points or (48 if args.quick else case["batch_points"])
        row = bench_case(name, case, sampler, args.strikes, points, args.seed)
        rows.append(row)
        if args.json:
            continue
        print()
        print(f"{name}: {row['title']} ({row['walkers']} walkers x {row['steps']} steps, burn {row['burn']}, "
              f"moves {row['moves']}, {row['strikes']} strikes; load average {row['load_average_at_start']:.2f} at "
              "its start)")
        print(f"  fit wall          {row['fit_wall_s']:8.1f} s   (target {row['target_s']:.0f} s: "
              f"{'met' if row['fit_wall_s'] <= row['target_s'] else 'missed'}); sampling alone "
              f"{row['sampling_wall_s']:.1f} s")
        print(f"  evaluations       {row['evaluations']:8d}     fit evals/s {row['fit_evals_per_s']:8.1f}")
        print(f"  run_batch pts/s   {row['batch_pts_per_s']:8.1f}     (one batch of {row['batch_points']} points "
              f"of the chain); {row['batch_pts_per_s_step_chunks']:.1f} in batches of {row['batch_size_per_step']} "
              "(half the walkers: emcee's batch)")
        print(f"  fit / one batch   {row['fit_evals_per_s'] / row['batch_pts_per_s']:8.2f}     "
              f"fit / batches of {row['batch_size_per_step']}: "
              f"{row['fit_evals_per_s'] / row['batch_pts_per_s_step_chunks']:.2f}; building a run "
              f"(spec.runs) {row['build_ms_per_point']:.3f} ms/point")
        print(f"  acceptance        {row['acceptance_fraction']:8.2f}")
        for path, u in row["unknowns"].items():
            tau = "n/a" if u["autocorr_time"] is None else f"{u['autocorr_time']:.1f} steps"
            print(f"  {path:26s} truth {fmt_value(u['truth'], u['unit'])}, median {fmt_value(u['median'], u['unit'])} "
                  f"[{fmt_value(u['low'], u['unit'])}, {fmt_value(u['high'], u['unit'])}]: truth "
                  f"{'inside' if u['in_interval'] else 'OUTSIDE'} the 95 % interval; tau {tau}")
        if row["kept_over_tau"] is not None:
            print(f"  kept steps / tau  {row['kept_over_tau']:8.1f}     (the fit warns below 50)")
        for w in row["warnings"]:
            print(f"  warning: {w}")
    header["load_average_end"] = os.getloadavg()
    if args.json:
        print(json.dumps({**header, "cases": rows}, indent=1))
    else:
        print()
        print(f"load average at the end {' '.join(f'{x:.2f}' for x in header['load_average_end'])} "
              "(a shared machine: the times are upper bounds)")


if __name__ == "__main__":
    main()
