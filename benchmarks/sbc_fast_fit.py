"""Simulation-based calibration (SBC) of the fast fit (issue 21, section 1).

Run ``python benchmarks/sbc_fast_fit.py`` (a few minutes on two cores; ``--n 200`` data sets per
case by default, ``--case wall`` or ``--case layer`` for one, ``--noise`` another white noise than
0.4 % of the incident peak, ``--exact-grid`` also the exact model's posterior of each one-unknown
data set on a grid of exact runs (the same ranks and coverage without the emulator: about a
minute more), ``--json`` for one JSON object).

Cases (``--case``, or ``all``):
  wall           the shipped ``fit_wall.toml`` set-up: a PTFE-like block, E (log-uniform, 0.5-20
                 GPa) and its damping gamma_w (uniform, 0-60 kg/s) unknown.
  layer          a 440C cap of unknown thickness (uniform, 2-12 mm) on PTFE (as
                 benchmarks/bench_fast_fit.py).
  layer_modulus  the same 6.35 mm cap on a substrate of unknown modulus (log-uniform, 0.5-5 GPa).
  reference      a polymer block (E log-uniform, 1.5-6 GPa) and a 440C steel reference block
                 measured with the same chain, whose bead modulus is a shared nuisance (uniform,
                 170-230 GPa): 8 strikes on each block per data set.

For each case: ``--n`` truths drawn from the prior; 8 strikes each, simulated as a lab records them
(:func:`granwave.study.inverse.synthetic.synthetic_strike_sets`: speed scatter 0.45 %, a random
trigger delay, noise 0.4 % of the incident peak, a 12-bit ADC; all drops of the case in one
``run_batch``), analysed as a measured file is; each inverted by ``fast_fit`` (no fallback, no
posterior-predictive draws: its check runs at the MAP and median stay); a data set it refuses is
inverted by the exact model on a zooming grid of exact runs (the posterior the exact emcee fallback
samples, without its Monte Carlo error: ``--no-fallback`` leaves them out). Reported per unknown: the
SBC rank of the truth among the fit's 3999 independent grid draws, histogrammed in ``--bins``
equal bins with the chi-square test of uniformity (p-value), and the coverage of the 95 %
interval with its binomial standard error (sqrt(0.95 x 0.05 / n)) and the exact 95 % interval of
the observed fraction, over all data sets and over the fast fit's own.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import tomllib
import warnings
from pathlib import Path

import numpy as np

import granwave
from granwave.analysis.features import analyze_traces
from granwave.study.inverse import FeatureLikelihood, FitSpec
from granwave.study.inverse.calibration import coverage, rank_test, sbc_rank
from granwave.study.inverse.emulator import NotEmulable, fast_fit, grid_posterior
from granwave.study.inverse.synthetic import synthetic_strike_sets

EXAMPLES = Path(granwave.__file__).parent / "data" / "examples"
LAB = {"noise": 0.004, "bits": 12, "rate": "2MHz", "speed_scatter": 0.0045, "trigger_offset": "20us",
       "sensitivity": "31.7mV/N", "assumed_sensitivity": "22.5mV/N", "pre_trigger": "100us"}
LAYER = {"layers": "steel_440c:6.35mm,ptfe:25.4mm", "radius": "9.525mm", "t_end": "0.9ms"}
#: the draws a rank is counted among: 3999, so that the 4000 possible ranks fill 10 or 20 bins evenly
RANK_DRAWS = 3999


def case_table(name: str) -> dict:
    """The fit file's tables of a case, without its data."""
    if name == "wall":
        table = tomllib.loads((EXAMPLES / "fit_wall.toml").read_text())
        table.pop("data")
        table.pop("title", None)
        return table
    if name == "layer":
        return {"base": LAYER, "sampler": {"seed": 1},
                "unknowns": {"medium.layers[0].length": {"range": ["2mm", "12mm"]}}}
    if name == "layer_modulus":
        return {"base": LAYER, "sampler": {"seed": 1},
                "unknowns": {"medium.layers[1].youngs_modulus": {"range": ["0.5GPa", "5GPa"], "prior": "log-uniform"}}}
    if name == "reference":
        return {"base": {"wall": "ptfe", "t_end": "1.2ms"}, "sampler": {"seed": 1},
                "unknowns": {"medium.youngs_modulus": {"range": ["1.5GPa", "6GPa"], "prior": "log-uniform"},
                             "chain.youngs_modulus": {"range": ["170GPa", "230GPa"]}},
                "reference": [{"name": "steel block", "wall": "steel_440c"}]}
    raise SystemExit(f"--case: {', '.join(CASES)} or all, got {name!r}")


CASES = ("wall", "layer", "layer_modulus", "reference")
#: exact-grid fallback: points per dimension and zoom stages
EXACT_GRID = {1: 401, 2: 61, 3: 21}


class _Exact:
    """The exact model's log posterior in z, as the fast fit's grid asks it (nothing unresolved)."""

    def __init__(self, spec: FitSpec):
        self.like = FeatureLikelihood(spec)

    def __call__(self, z: np.ndarray):
        return self.like(z), np.zeros(len(z), dtype=bool)

    def unresolved_best(self) -> float:
        return -np.inf


def _exact_posterior(spec: FitSpec, seed: int):
    """The exact model's posterior on the fast fit's zoomed grid (:func:`grid_posterior`, exact
    runs, ``EXACT_GRID`` points per dimension): its draws and (low, median, high) per unknown."""
    d = len(spec.unknowns)
    g = grid_posterior(_Exact(spec), d, points=EXACT_GRID[d])
    draws = g.draws(np.random.default_rng(seed), RANK_DRAWS)
    values = np.column_stack([u.to_value(draws[:, j]) for j, u in enumerate(spec.unknowns)])
    rows = {u.path: [float(u.to_value(x)) for x in g.quantiles(j, [0.025, 0.5, 0.975])]
            for j, u in enumerate(spec.unknowns)}
    return values, rows


def _exact_grid(spec: FitSpec, row: dict, truth: float) -> tuple[int, bool]:
    """(SBC rank, whether the 95 % interval holds ``truth``) of the exact model's posterior of one
    unknown on a grid of 161 runs over 8 fast-fit interval widths either side of its median."""
    u = spec.unknowns[0]
    lo, med, hi = (float(u.to_unit(row[k])) for k in ("low", "median", "high"))
    z = np.linspace(med - 8.0 * (hi - lo), med + 8.0 * (hi - lo), 161)
    lp = FeatureLikelihood(spec)(z[:, None])
    w = np.exp(lp - np.max(lp))
    cdf = np.concatenate([[0.0], np.cumsum((w[1:] + w[:-1]) / 2 * np.diff(z))])
    cdf /= cdf[-1]
    t = float(u.to_unit(truth))
    at = float(np.interp(t, z, cdf, left=0.0, right=1.0))
    a, b = np.interp([0.025, 0.975], cdf, z)
    return min(int(at * (RANK_DRAWS + 1)), RANK_DRAWS), bool(a <= t <= b)


def _reference_tables(table: dict) -> list[dict]:
    """The run table of each reference: ``[base]`` without its medium, the reference's own keys."""
    medium = {"wall", "wall_modulus", "layers", "rod", "medium"}
    base = {k: v for k, v in table["base"].items() if k not in medium}
    return [{**base, **{k: v for k, v in ref.items() if k != "name"}} for ref in table.get("reference", [])]


def _simulate(table: dict, truths: list[dict], probe: FitSpec, seed: int, lab: dict) -> list:
    """Per truth: (specimen strikes, [reference strikes...]) as a lab records them, or None."""
    sets = synthetic_strike_sets(table["base"], truths, 8, materials=table.get("materials"), seed=seed, **lab)
    setup = [u.path for u in probe.unknowns if u.role == "set-up"]
    refs = [synthetic_strike_sets(rt, [{p: t[p] for p in setup} for t in truths], 8, materials=table.get("materials"),
                                  seed=seed + 1000 * (i + 1), **lab)
            for i, rt in enumerate(_reference_tables(table))]
    return [None if ds is None or any(r[k] is None for r in refs) else (ds, [r[k] for r in refs])
            for k, ds in enumerate(sets)]


def _fit_table(table: dict, ds, refs) -> dict:
    d = {**table, "data": {"strikes": analyze_traces(ds)["strikes"]}}
    if refs:
        d["reference"] = [{**ref, "strikes": analyze_traces(r)["strikes"]}
                          for ref, r in zip(table["reference"], refs, strict=True)]
    return d


def _tests(ranks: dict, inside: dict, bins: int) -> dict:
    return {p: {"ranks": rank_test(ranks[p], RANK_DRAWS, bins), "coverage": coverage(inside[p])}
            for p in ranks if ranks[p]}


def run_case(name: str, n: int, seed: int, bins: int, cache: str, log, noise: float | None = None,
             exact: bool = False, fallback: bool = True) -> dict:
    table = case_table(name)
    t0 = time.perf_counter()
    # the prior's truths: the unknowns of a spec read with stand-in data
    stand_in = {"strikes": [{"psw_tof_s": 1e-3}, {"psw_tof_s": 1.01e-3}]}
    probe = FitSpec.from_dict({**table, "data": stand_in,
                               **({"reference": [{**r, **stand_in} for r in table["reference"]]}
                                  if "reference" in table else {})})
    rng = np.random.default_rng(seed)
    z = np.column_stack([u.sample_prior(rng, n) for u in probe.unknowns])
    truths = [{u.path: float(u.to_value(z[k, j])) for j, u in enumerate(probe.unknowns)} for k in range(n)]
    with warnings.catch_warnings():  # (plasticity onset of the cap, warned once per drop)
        warnings.simplefilter("ignore")
        lab = LAB if noise is None else {**LAB, "noise": noise}
        sets = _simulate(table, truths, probe, seed, lab)
    simulated_s = time.perf_counter() - t0
    log(f"{name}: {n} data sets x 8 strikes simulated in {simulated_s:.1f} s")
    paths = [u.path for u in probe.unknowns]
    ranks: dict[str, list[int]] = {p: [] for p in paths}
    inside: dict[str, list[bool]] = {p: [] for p in paths}
    fast_ranks: dict[str, list[int]] = {p: [] for p in paths}
    fast_inside: dict[str, list[bool]] = {p: [] for p in paths}
    refused: list[str] = []
    refused_truths: list[dict] = []
    fit_s, exact_s = [], []
    records = []
    exact_ranks: list[int] = []
    exact_inside: list[bool] = []
    for k, (truth, pair) in enumerate(zip(truths, sets, strict=True)):
        if pair is None:
            refused.append("a drop failed")
            continue
        t1 = time.perf_counter()
        method = "emulator"
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                spec = FitSpec.from_dict(_fit_table(table, *pair))
                result = fast_fit(spec, cache=cache, fallback=False, predictive=0)
            draws = result.samples[:RANK_DRAWS, 0, :]
            rows = {p: [r["low"], r["median"], r["high"]] for p, r in result.summary["unknowns"].items()}
            fit_s.append(time.perf_counter() - t1)
        except (NotEmulable, ValueError) as e:  # (ValueError: an InputError of data lacking every feature)
            refused.append(f"{type(e).__name__}: {e}")
            refused_truths.append(truth)
            if not fallback or isinstance(e, ValueError) and not isinstance(e, NotEmulable):
                continue
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    draws, rows = _exact_posterior(spec, seed + k)
            except NotEmulable as e2:  # (a grid that does not resolve the exact posterior either: not counted)
                refused[-1] += f"; the exact grid too: {e2}"
                continue
            exact_s.append(time.perf_counter() - t1)
            method = "exact grid"
        for j, path in enumerate(paths):
            r, ok = sbc_rank(draws[:, j], truth[path]), rows[path][0] <= truth[path] <= rows[path][2]
            ranks[path].append(r)
            inside[path].append(ok)
            if method == "emulator":
                fast_ranks[path].append(r)
                fast_inside[path].append(ok)
        if exact and len(paths) == 1 and method == "emulator":
            (path,) = truth
            row = result.summary["unknowns"][path]
            r, ok = _exact_grid(spec, row, truth[path])
            exact_ranks.append(r)
            exact_inside.append(ok)
        records.append({"truth": truth, "method": method, "fit": rows})
        if (k + 1) % 20 == 0 or k + 1 == n:
            log(f"{name}: {k + 1}/{n} inverted ({len(refused)} refused by the emulator), "
                f"{np.mean(fit_s) if fit_s else float('nan'):.3f} s per fast fit")
    out = {"n": n, "inverted": len(records), "fast": n - len(refused), "refused": len(refused),
           "refusals": {r: sum(x.split(" (")[0] == r for x in refused)
                        for r in sorted({x.split(" (")[0] for x in refused})},
           "refused_truths": refused_truths, "records": records,
           "simulate_s": simulated_s, "fit_s_mean": float(np.mean(fit_s)) if fit_s else None,
           "exact_grid_s_mean": float(np.mean(exact_s)) if exact_s else None,
           "wall_s": time.perf_counter() - t0,
           "unknowns": _tests(ranks, inside, bins), "fast_only": _tests(fast_ranks, fast_inside, bins)}
    if exact_ranks:
        out["exact_grid"] = {"ranks": rank_test(exact_ranks, RANK_DRAWS, bins), "coverage": coverage(exact_inside)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--case", choices=(*CASES, "all"), default="all")
    ap.add_argument("--bins", type=int, default=20)
    ap.add_argument("--seed", type=int, default=21)
    ap.add_argument("--noise", type=float, default=None,
                    help="white noise as a fraction of the incident peak (default 0.004)")
    ap.add_argument("--exact-grid", action="store_true",
                    help="also the exact model's grid posterior of each data set (one unknown: the layer)")
    ap.add_argument("--no-fallback", action="store_true",
                    help="leave out the data sets the fast fit refuses (default: the exact model's grid posterior)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    def log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)
    out = {"machine": {"cpus": os.cpu_count(), "granwave": granwave.__version__}, "seed": args.seed,
           "bins": args.bins, "rank_draws": RANK_DRAWS, "cases": {}}
    with tempfile.TemporaryDirectory() as cache:
        for name in (CASES if args.case == "all" else (args.case,)):
            out["cases"][name] = run_case(name, args.n, args.seed, args.bins, cache, log, args.noise, args.exact_grid,
                                          not args.no_fallback)
    if args.json:
        print(json.dumps(out, indent=1))
        return
    for name, c in out["cases"].items():
        why = "; ".join(f"{v} x {r}" for r, v in c["refusals"].items())
        exact = f", {c['exact_grid_s_mean']:.1f} s per exact grid" if c["exact_grid_s_mean"] else ""
        print(f"{name}: {c['fast']} of {c['n']} data sets inverted by the fast fit ({c['refused']} refused"
              f"{': ' + why if why else ''}), {c['inverted']} in all; {c['fit_s_mean']:.3f} s per fast fit{exact}, "
              f"{c['wall_s']:.0f} s in all")
        print(" every data set inverted (the refused by the exact model's grid posterior):")
        for path, u in c["unknowns"].items():
            _print_test(path, u, args.bins)
        if c["refused"]:
            print(" the fast fit's own:")
            for path, u in c["fast_only"].items():
                _print_test(path, u, args.bins)
        if "exact_grid" in c:
            _print_test("the exact model's grid posterior, same data sets", c["exact_grid"], args.bins)


def _print_test(path: str, u: dict, bins: int) -> None:
    r, cov = u["ranks"], u["coverage"]
    print(f"  {path}: rank histogram ({bins} bins, {r['expected']:.1f} expected each) {r['counts']}")
    print(f"    chi-square {r['chi2']:.1f} on {r['dof']} dof, p = {r['p_value']:.3f};  95 % coverage "
          f"{100 * cov['fraction']:.1f} % ({cov['covered']}/{cov['n']}; binomial se "
          f"{100 * cov['nominal_se']:.1f} %, exact 95 % CI {100 * cov['ci95'][0]:.1f}-"
          f"{100 * cov['ci95'][1]:.1f} %)")


if __name__ == "__main__":
    main()
