"""The fast fit (issue 21, section 1): build time, inversion time, agreement with the exact fit.

Run ``python benchmarks/bench_fast_fit.py`` (about a minute on two cores: the exact fit is most of
it), ``--fit FILE`` for another fit file (default: the shipped ``fit_wall.toml``), ``--repeat N``
builds and commands of each kind (default 5; this machine's timings are bimodal per process, so
best and median are given), ``--no-exact`` to skip the exact fit, ``--json`` for one JSON object.
More cases, in this process: ``layer`` (always; a 440C cap of unknown thickness on PTFE,
synthetic strikes at 5 mm, against a dense-grid posterior of the exact model: 241 runs),
``layer_modulus`` (always; the same cap on a PTFE-like substrate of unknown modulus, log-uniform
0.5-5 GPa, strikes at 1.5 GPa, against the same) and, with
``--paper``, the shipped ``fit_paper_ptfe.toml`` (a reference block, two discrepancy scales: three
unknowns) against its exact emcee fit (about a minute more).
Everything is measured in this run, on this machine, with an emulator cache of its own (a
temporary ``GRANWAVE_CACHE_DIR``).

Figures:
  build_s            : ``Emulator.build`` in this process (the kernels loaded beforehand; best
                       and median of ``--repeat``): the exact runs at the nodes, the validation
                       points and the speed floor, and the fit of the interpolants.
  cold_command_s     : ``granwave fit FILE --json`` with an empty cache (start-up, the build, the
                       inversion).
  command_s          : the same with the cache warm (the emulator and the traces' features; best
                       and median of ``--repeat``): the whole command, Python's start-up and the
                       imports included. Target 2 s.
  new_data_command_s : the same with the emulator cached but the traces' features not (a new data
                       set of the same set-up: the traces read and analysed). Target 2 s.
  inversion_s        : the summary's ``wall_time_s`` of the warm commands: the emulator read, the
                       grid posterior, the exact check runs (the kernels loaded: numba's start-up
                       is in it) and the summary. Target 1 s.
  read_s             : ``FitSpec.from_toml`` in this process (the traces read and analysed).
  agreement          : per unknown, |median fast - median exact| in posterior sd (of the exact
                       chain; target <= 0.1) and the fast 95 % interval's width over the exact
                       one's, minus 1 (target within +-10 %). The exact fit is the default
                       sampler's (24 walkers x 1000 steps): its own Monte Carlo error is about
                       0.03 sd in a median and a few per cent in a 95 % width.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import granwave
from granwave.analysis.features import analyze_traces
from granwave.solver.batch import warm_up
from granwave.study.inverse import FeatureLikelihood, FitSpec, fit
from granwave.study.inverse.emulator import Emulator, fast_fit
from granwave.study.inverse.synthetic import synthetic_strikes

EXAMPLES = Path(granwave.__file__).parent / "data" / "examples"
SHIPPED = EXAMPLES / "fit_wall.toml"
#: the layered case: a steel cap of unknown thickness on PTFE (as tests/test_inverse_validation.py)
LAYER = {"layers": "steel_440c:6.35mm,ptfe:25.4mm", "radius": "9.525mm", "t_end": "0.9ms"}
LAB = {"noise": 0.004, "bits": 12, "rate": "2MHz", "speed_scatter": 0.0045, "trigger_offset": "20us",
       "sensitivity": "31.7mV/N", "assumed_sensitivity": "22.5mV/N", "pre_trigger": "100us"}


def _against_samples(spec: FitSpec, fast: dict, samples: np.ndarray, exact: dict) -> dict:
    out = {}
    for j, u in enumerate(spec.unknowns):
        e, f = exact["unknowns"][u.path], fast["unknowns"][u.path]
        sd = float(np.std(samples[..., j]))
        out[u.path] = {"median_shift_sd": abs(f["median"] - e["median"]) / sd,
                       "width_ratio_minus_1": (f["high"] - f["low"]) / (e["high"] - e["low"]) - 1.0,
                       "fast": [f["low"], f["median"], f["high"]], "exact": [e["low"], e["median"], e["high"]],
                       "unit": u.unit}
    return out


#: the one-unknown layered cases: (unknown path, its prior, the truth)
LAYER_CASES = {"thickness": ("medium.layers[0].length", {"range": ["2mm", "12mm"]}, 5e-3),
               "substrate modulus": ("medium.layers[1].youngs_modulus",
                                     {"range": ["0.5GPa", "5GPa"], "prior": "log-uniform"}, 1.5e9)}


def _layer_case(name: str = "thickness") -> dict:
    """Build, invert and compare with the exact model's grid posterior (one unknown)."""
    import warnings

    path, prior, truth = LAYER_CASES[name]
    with warnings.catch_warnings():  # (the synthetic strikes warn of the cap's plasticity onset)
        warnings.simplefilter("ignore")
        found = analyze_traces(synthetic_strikes(LAYER, 8, values={path: truth}, seed=1, **LAB))
    spec = FitSpec.from_dict({"base": LAYER, "data": {"strikes": found["strikes"]}, "sampler": {"seed": 1},
                              "unknowns": {path: prior}})
    with tempfile.TemporaryDirectory() as cache:
        first = fast_fit(spec, cache=cache, fallback=False).summary
        t0 = time.perf_counter()
        fast = fast_fit(spec, cache=cache, fallback=False).summary
        warm = time.perf_counter() - t0
    u = spec.unknowns[0]
    row = fast["unknowns"][u.path]
    lo, hi = float(u.to_unit(row["low"])), float(u.to_unit(row["high"]))
    z = np.linspace(lo - 1.5 * (hi - lo), hi + 1.5 * (hi - lo), 241)
    t0 = time.perf_counter()
    lp = FeatureLikelihood(spec)(z[:, None])
    exact_s = time.perf_counter() - t0
    w = np.exp(lp - lp.max())
    cdf = np.concatenate([[0.0], np.cumsum((w[1:] + w[:-1]) / 2 * np.diff(z))])
    cdf /= cdf[-1]
    e = np.interp([0.025, 0.5, 0.975], cdf, z)
    mean = np.trapezoid(w * z, z) / np.trapezoid(w, z)
    sd = float(np.sqrt(np.trapezoid(w * (z - mean) ** 2, z) / np.trapezoid(w, z)))
    return {"build_s": first["emulator"]["build_time_s"], "build_runs": first["emulator"]["build_runs"],
            "inversion_s": warm, "exact_grid_s": exact_s, "method": fast["method"],
            "agreement": {u.path: {"median_shift_sd": abs(float(u.to_unit(row["median"])) - e[1]) / sd,
                                   "width_ratio_minus_1": (hi - lo) / (e[2] - e[0]) - 1.0,
                                   "fast": [row["low"], row["median"], row["high"]],
                                   "exact": [float(x) for x in u.to_value(e)], "unit": u.unit}}}


def _paper_case(repeat: int) -> dict:
    path = EXAMPLES / "fit_paper_ptfe.toml"
    spec = FitSpec.from_toml(path)
    with tempfile.TemporaryDirectory() as cache:
        first = _command(path, cache)[1]
        runs = [_command(path, cache) for _ in range(repeat)]
    fast = runs[-1][1]
    t0 = time.perf_counter()
    exact = fit(spec)
    return {"method": fast.get("method"), "build_s": first["emulator"]["build_time_s"],
            "build_runs": first["emulator"]["build_runs"], "command_s": _spread(t for t, _ in runs),
            "inversion_s": _spread(s["wall_time_s"] for _, s in runs), "exact_s": time.perf_counter() - t0,
            "agreement": _against_samples(spec, fast, exact.samples, exact.summary)}


def _spread(values) -> dict:
    values = list(values)
    return {"best": min(values), "median": statistics.median(values)}


def _command(fit_file: Path, cache: str, new_data: bool = False) -> tuple[float, dict]:
    """The wall time and the JSON of ``granwave fit FIT --json`` on the emulators of ``cache``;
    ``new_data``: the traces' features not kept from an earlier call (a new data set)."""
    if new_data:
        for f in (Path(cache) / "emulators").glob("features-*.json"):
            f.unlink()
    env = dict(os.environ, GRANWAVE_CACHE_DIR=cache)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "granwave", "fit", str(fit_file), "--json"], env=env,
                         capture_output=True, text=True, check=True)
    return time.perf_counter() - t0, json.loads(out.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fit", type=Path, default=SHIPPED)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-exact", action="store_true")
    ap.add_argument("--paper", action="store_true", help="also the reference-block case (fit_paper_ptfe.toml)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    warm_up()
    out: dict = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                             "granwave": granwave.__version__, "load_average": os.getloadavg()[0]},
                 "fit_file": str(args.fit)}
    t0 = time.perf_counter()
    spec = FitSpec.from_toml(args.fit)
    out["read_s"] = time.perf_counter() - t0
    builds = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        emu = Emulator.build(spec)
        builds.append(time.perf_counter() - t0)
    out["build_s"] = _spread(builds)
    out["build_runs"] = emu.runs
    with tempfile.TemporaryDirectory() as cache:
        out["cold_command_s"], cold = _command(args.fit, cache)
        new = [_command(args.fit, cache, new_data=True)[0] for _ in range(args.repeat)]
        runs = [_command(args.fit, cache) for _ in range(args.repeat)]
    fast = runs[-1][1]
    out["method"] = fast.get("method")
    out["command_s"] = _spread(t for t, _ in runs)
    out["new_data_command_s"] = _spread(new)
    out["inversion_s"] = _spread(s["wall_time_s"] for _, s in runs)
    out["emulator_error_max"] = fast.get("emulator", {}).get("error_max")
    out["check_max_sigma"] = fast.get("emulator", {}).get("check_max_sigma")
    out["warnings"] = fast["warnings"]
    if not args.no_exact:
        t0 = time.perf_counter()
        exact = fit(spec)
        out["exact_s"] = time.perf_counter() - t0
        out["agreement"] = _against_samples(spec, fast, exact.samples, exact.summary)
    out["layer"] = _layer_case("thickness")
    out["layer_modulus"] = _layer_case("substrate modulus")
    if args.paper:
        out["paper"] = _paper_case(args.repeat)
    if args.json:
        print(json.dumps(out, indent=1))
        return
    print(f"fit file             {out['fit_file']}  (method {out['method']})")
    print(f"machine              {out['machine']['cpus']} cores, load average {out['machine']['load_average']:.1f}")
    n = f"of {args.repeat}"
    print(f"build                {out['build_s']['best']:.2f} s best, {out['build_s']['median']:.2f} s median {n} "
          f"({out['build_runs']} exact runs)   target 60 s")
    print(f"cold command         {out['cold_command_s']:.2f} s (start-up, build, inversion)")
    print(f"warm command         {out['command_s']['best']:.2f} s best, {out['command_s']['median']:.2f} s median {n}"
          "   target 2 s")
    print(f"new data set command {out['new_data_command_s']['best']:.2f} s best, "
          f"{out['new_data_command_s']['median']:.2f} s median {n}   target 2 s")
    print(f"inversion            {out['inversion_s']['best']:.3f} s best, {out['inversion_s']['median']:.3f} s median"
          f" {n}   target 1 s")
    print(f"read the data        {out['read_s']:.2f} s (FitSpec.from_toml: in a new data set's command)")
    for path, a in out.get("agreement", {}).items():
        print(f"{path:28s} median shift {a['median_shift_sd']:.3f} sd (<= 0.1), 95 % width "
              f"{100 * a['width_ratio_minus_1']:+.1f} % (within 10 %)")
    if "exact_s" in out:
        print(f"exact fit            {out['exact_s']:.1f} s")
    for w in out["warnings"]:
        print(f"warning: {w}")
    cases = [("layer thickness (1 unknown, exact grid)", out["layer"]),
             ("layer modulus (1 unknown, exact grid)", out["layer_modulus"])]
    if "paper" in out:
        cases.append(("paper (3 unknowns, reference)", out["paper"]))
    for name, case in cases:
        extra = f", build {case['build_s']:.2f} s ({case['build_runs']} runs)" if "build_s" in case else ""
        inv = case["inversion_s"]
        inv = f"{inv:.3f} s" if isinstance(inv, float) else f"{inv['best']:.3f} s best, {inv['median']:.3f} s median"
        cmd = case.get("command_s")
        cmd = f", warm command {cmd['best']:.2f} s best, {cmd['median']:.2f} s median" if cmd else ""
        print(f"{name}: method {case['method']}, inversion {inv}{cmd}{extra}")
        for path, a in case["agreement"].items():
            print(f"  {path:28s} median shift {a['median_shift_sd']:.3f} sd, 95 % width "
                  f"{100 * a['width_ratio_minus_1']:+.1f} %")


if __name__ == "__main__":
    main()
