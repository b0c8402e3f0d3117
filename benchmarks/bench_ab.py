"""A/B: the project's benchmarks run on two checkouts side by side, on this machine, interleaved.

Each checkout runs its own copy of each benchmark script with its own interpreter (by default
``CHECKOUT/.venv/bin/python``: two virtual environments, so that the old code is really the old
code), in rounds A B, B A, A B, ... so that drifts of the machine's load hit both alike. For each
figure the median over the rounds is printed for A and B, and the speed of B relative to A
(> 1: B is faster; a time's ratio is A/B, a rate's B/A) with the range of the per-round ratios.

    python benchmarks/bench_ab.py --a ../base --b . --rounds 3
    python benchmarks/bench_ab.py --a ../base --b . --only core sweep

The benchmarks and the figures read from each (all at their quick settings):

``core``       bench_core.py --quick: integration and whole-call time of each granwave row, and
               ns per bead-step of the 10^5-bead run;
``long_chain`` bench_long_chain.py at 10^3 and 10^4 beads: ns per bead-step, fused and event
               kernels, and the fused kernel with sparse output;
``sweep``      bench_sweep.py --quick --no-dask: sims/s of each executor;
``fit``        bench_fit.py --quick --case wall: forward runs/s inside the fit, run_batch points/s;
``startup``    bench_startup.py --quick: median time of each start-up case.
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _core(out: str, jfile: Path) -> dict[str, tuple[float, str]]:
    d = json.loads(jfile.read_text())
    got = {}
    for r in d["timings"]:
        if r["name"].startswith("granwave"):
            got[f"{r['name']}: integrate [ms]"] = (1e3 * r["t_int"], "time")
            got[f"{r['name']}: call [ms]"] = (1e3 * r["t_call"], "time")
    big = d.get("big_chain")
    if big:
        got[f"{big['n_bodies']:,} bodies: ns per body-step"] = (1e9 / big["rate"], "time")
    return got


def _long_chain(out: str, jfile: Path) -> dict[str, tuple[float, str]]:
    d = json.loads(out.strip().splitlines()[-1])
    got = {}
    for r in d["rows"]:
        for key, label in (("ns_fused", "fused"), ("ns_events", "event kernel"),
                           ("ns_fused_sparse", "fused, sparse output")):
            if key in r:
                got[f"{r['beads']:,} beads, {label}: ns per bead-step"] = (r[key], "time")
    return got


_SWEEP_ROW = re.compile(r"^(?P<name>\S.{0,57}?)\s+(?P<wall>[\d.]+)\s+(?P<rate>[\d.]+)\s+[\d.]+\s+[\d.]+\s*$")


def _sweep(out: str, jfile: Path) -> dict[str, tuple[float, str]]:
    got = {}
    for line in out.splitlines():
        m = _SWEEP_ROW.match(line)
        if m and "scipy" not in m["name"]:
            got[f"{m['name'].strip()}: sims/s"] = (float(m["rate"]), "rate")
    return got


def _fit(out: str, jfile: Path) -> dict[str, tuple[float, str]]:
    d = json.loads(out[out.index("{"):])
    got = {}
    for c in d["cases"]:
        got[f"{c['case']} fit: forward runs/s"] = (c["fit_evals_per_s"], "rate")
        got[f"{c['case']} fit: run_batch points/s"] = (c["batch_pts_per_s"], "rate")
    return got


def _startup(out: str, jfile: Path) -> dict[str, tuple[float, str]]:
    d = json.loads(out.strip().splitlines()[-1])
    return {f"{c['case']} [s]": (c["median_s"], "time") for c in d["cases"]}


#: name -> (script, arguments, reader); "{json}" in the arguments is a file for the JSON figures
BENCHMARKS = {
    "core": ("bench_core.py", ["--quick", "--json", "{json}"], _core),
    "long_chain": ("bench_long_chain.py", ["--sizes", "1000", "10000", "--seconds", "0.3", "--repeats", "3",
                                           "--json"], _long_chain),
    "sweep": ("bench_sweep.py", ["--quick", "--no-dask", "--repeats", "3"], _sweep),
    "fit": ("bench_fit.py", ["--quick", "--case", "wall", "--json"], _fit),
    "startup": ("bench_startup.py", ["--quick", "--json"], _startup),
}


def _run(checkout: Path, python: str, name: str) -> dict[str, tuple[float, str]]:
    script, args, reader = BENCHMARKS[name]
    with tempfile.TemporaryDirectory() as tmp:
        jfile = Path(tmp) / "figures.json"
        cmd = [python, str(checkout / "benchmarks" / script), *[a.replace("{json}", str(jfile)) for a in args]]
        res = subprocess.run(cmd, cwd=checkout, capture_output=True, text=True)
        if res.returncode != 0:
            raise SystemExit(f"{name} failed in {checkout} (rc {res.returncode}):\n{res.stderr[-3000:]}")
        return reader(res.stdout, jfile)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--a", type=Path, required=True, help="checkout A (the baseline)")
    ap.add_argument("--b", type=Path, required=True, help="checkout B (the change)")
    ap.add_argument("--a-python", help="interpreter of A (default A/.venv/bin/python)")
    ap.add_argument("--b-python", help="interpreter of B (default B/.venv/bin/python)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--only", nargs="+", choices=sorted(BENCHMARKS), default=list(BENCHMARKS))
    ap.add_argument("--json", action="store_true", help="also print the figures as one JSON object")
    a = ap.parse_args(argv)
    sides = {"A": (a.a.resolve(), a.a_python or str(a.a.resolve() / ".venv/bin/python")),
             "B": (a.b.resolve(), a.b_python or str(a.b.resolve() / ".venv/bin/python"))}
    for side, (path, py) in sides.items():
        print(f"{side}: {path} ({py})")
    with open("/proc/loadavg") as f:
        print(f"load average at the start: {' '.join(f.read().split()[:3])}")
    report = {}
    for name in a.only:
        runs = {"A": [], "B": []}
        for k in range(a.rounds):
            for side in ("AB" if k % 2 == 0 else "BA"):
                runs[side].append(_run(*sides[side], name))
        print(f"\n{name} ({BENCHMARKS[name][0]} {' '.join(BENCHMARKS[name][1])}), {a.rounds} rounds")
        print(f"  {'figure':<62} {'A':>10} {'B':>10} {'B speed':>8}  per-round range")
        for key in runs["A"][0]:
            if not all(key in r for r in runs["A"] + runs["B"]):
                continue
            kind = runs["A"][0][key][1]
            va = [r[key][0] for r in runs["A"]]
            vb = [r[key][0] for r in runs["B"]]
            per = [(x / y if kind == "time" else y / x) for x, y in zip(va, vb, strict=True)]
            speed = (statistics.median(va) / statistics.median(vb) if kind == "time"
                     else statistics.median(vb) / statistics.median(va))
            print(f"  {key[:62]:<62} {statistics.median(va):>10.4g} {statistics.median(vb):>10.4g}"
                  f" {speed:>7.3f}x  {min(per):.3f}-{max(per):.3f}")
            report[f"{name}: {key}"] = {"A": va, "B": vb, "kind": kind, "speed_B_over_A": speed}
    with open("/proc/loadavg") as f:
        print(f"\nload average at the end: {' '.join(f.read().split()[:3])}")
    if a.json:
        print(json.dumps(report))


if __name__ == "__main__":
    sys.exit(main())
