"""Start-up time of the command line and of ``import granwave`` (issue 12, target 3).

Run ``python benchmarks/bench_startup.py`` (about a minute on two cores) or ``--runs 3`` for a
quicker look; ``--json`` prints one JSON object instead of the table. Every case is a fresh
subprocess of this interpreter, timed from the outside (wall clock, start-up and exit included),
``--runs`` times after one untimed run that warms the OS file cache (and, for ``simulate``,
checks that numba's disk cache is compiled: a cold compile is refused, not timed). The table
gives the fastest and the median wall time and the median CPU time (user + system of the child:
steadier than the wall clock when others load the machine); the cases run round-robin so that a
drift of this shared machine hits them alike.

The heavy modules each case imports come from a second run of the same case inside a Python that
prints ``sys.modules`` at exit (top-level packages among :data:`HEAVY`; a module the command hid
from itself, None in ``sys.modules``, is not imported): the contract that keeps
start-up fast is that ``import granwave``, ``import granwave.present.cli`` and every ``--help`` import
none of them (tests/test_startup.py checks it); ``simulate --json`` needs numba (the kernels) and
xarray (the result is a Dataset), and whatever those pull in.

Targets: ``granwave --help`` <= 0.5 s, a warm ``granwave simulate --json`` (the paper's case,
default options) <= 1.5 s.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time

#: third-party packages that are slow to import; none may be loaded by ``--help``
HEAVY = ("numba", "llvmlite", "xarray", "pandas", "dask", "distributed", "scipy", "matplotlib",
         "pint", "zarr", "netCDF4", "h5netcdf", "emcee", "tqdm", "panel", "bokeh", "holoviews")

#: (label, what to run): ``python -c CODE`` or the granwave command line with these arguments
CASES: list[tuple[str, tuple[str, ...] | str]] = [
    ("python -c pass", "pass"),
    ("import granwave", "import granwave"),
    ("import granwave.present.cli", "import granwave.present.cli"),
    ("granwave --help", ("--help",)),
    ("granwave --version", ("--version",)),
    ("granwave simulate --help", ("simulate", "--help")),
    ("granwave sweep --help", ("sweep", "--help")),
    ("granwave fit --help", ("fit", "--help")),
    ("granwave analyze --help", ("analyze", "--help")),
    ("granwave reproduce --help", ("reproduce", "--help")),
    ("granwave calibrate --help", ("calibrate", "--help")),
    ("granwave theory --help", ("theory", "--help")),
    ("granwave explore --help", ("explore", "--help")),
    ("granwave materials", ("materials",)),
    ("granwave simulate --json", ("simulate", "--json")),
]
QUICK = ("python -c pass", "import granwave", "import granwave.present.cli", "granwave --help",
         "granwave simulate --help", "granwave simulate --json")

TARGETS = {"granwave --help": 0.5, "granwave simulate --json": 1.5}

#: run the command line in-process, then print the heavy top-level modules it imported
_PROBE = """
import sys
heavy = {heavy!r}
argv = {argv!r}
try:
    if argv is None:
        exec({code!r})
    else:
        sys.argv = ["granwave", *argv]
        from granwave.present.cli import main
        main()
except SystemExit:
    pass
finally:
    loaded = sorted({{m.split(".")[0] for m, v in sys.modules.items() if v is not None}} & set(heavy))
    sys.stderr.write("\\nHEAVY " + ",".join(loaded) + "\\n")
"""


def _entry_point() -> list[str]:
    """The installed ``granwave`` script next to this interpreter, else ``python -m granwave``."""
    script = os.path.join(os.path.dirname(sys.executable), "granwave")
    return [script] if os.path.exists(script) else [sys.executable, "-m", "granwave"]


def command(what) -> list[str]:
    if isinstance(what, str):
        return [sys.executable, "-c", what]
    return [*_entry_point(), *what]


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_once(cmd: list[str]) -> tuple[float, float, subprocess.CompletedProcess]:
    """(wall time, CPU time user + system, the finished process) of one run of ``cmd``."""
    c0, t0 = _children_cpu(), time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    return time.perf_counter() - t0, _children_cpu() - c0, proc


def heavy_modules(what) -> list[str]:
    """The modules of :data:`HEAVY` that the case imports (run once more, in-process)."""
    code = what if isinstance(what, str) else None
    argv = list(what) if not isinstance(what, str) else None
    probe = _PROBE.format(heavy=HEAVY, argv=argv, code=code)
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    for line in reversed(proc.stderr.splitlines()):
        if line.startswith("HEAVY "):
            return [m for m in line[6:].split(",") if m]
    raise RuntimeError(f"probe failed: {proc.stderr[-2000:]}")


def check_warm() -> None:
    """``simulate --json`` once (untimed): it must succeed and load the kernels from the cache."""
    _, _, proc = run_once(command(("simulate", "--json")))
    if proc.returncode != 0:
        raise SystemExit(f"granwave simulate --json failed: {proc.stderr.strip()}")
    if "compiling kernels" in proc.stderr:
        raise SystemExit("the kernels were not cached: this run compiled them; run the benchmark "
                         "again (or `granwave warmup` first)")
    json.loads(proc.stdout)


def load_average() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (OSError, AttributeError):
        return None


def measure(cases, runs: int) -> list[dict]:
    for _, what in cases:  # warm the file cache; a failing case stops the benchmark here
        _, _, proc = run_once(command(what))
        if proc.returncode != 0:
            raise SystemExit(f"{' '.join(command(what))} failed ({proc.returncode}): "
                             f"{proc.stderr.strip()[-500:]}")
    times: dict[str, list[float]] = {label: [] for label, _ in cases}
    cpu: dict[str, list[float]] = {label: [] for label, _ in cases}
    for _ in range(runs):  # round-robin
        for label, what in cases:
            dt, dc, _ = run_once(command(what))
            times[label].append(dt)
            cpu[label].append(dc)
    rows = []
    for label, what in cases:
        t = times[label]
        rows.append({"case": label, "best_s": min(t), "median_s": statistics.median(t),
                     "cpu_median_s": statistics.median(cpu[label]),
                     "runs": len(t), "target_s": TARGETS.get(label),
                     "heavy_modules": heavy_modules(what)})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="timed runs per case (default 5)")
    ap.add_argument("--quick", action="store_true", help=f"only {', '.join(QUICK)}")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()
    if args.runs < 1:
        ap.error("--runs must be >= 1")
    cases = [c for c in CASES if not args.quick or c[0] in QUICK]
    check_warm()
    load_before = load_average()
    rows = measure(cases, args.runs)
    out = {"python": platform.python_version(), "machine": platform.machine(),
           "cpus": os.cpu_count(), "load_average_before": load_before,
           "load_average_after": load_average(), "runs": args.runs, "cases": rows}
    if args.json:
        print(json.dumps(out))
        return
    print(f"Python {out['python']} on {out['cpus']} CPUs; load average {load_before} before, "
          f"{out['load_average_after']} after; {args.runs} runs per case (wall clock, s)")
    print(f"{'case':28s} {'best':>7s} {'median':>7s} {'cpu':>7s} {'target':>10s}  heavy modules imported")
    for r in rows:
        target = "" if r["target_s"] is None else f"{r['target_s']:.2f}"
        if target and r["median_s"] > r["target_s"]:
            target = "over " + target
        print(f"{r['case']:28s} {r['best_s']:7.3f} {r['median_s']:7.3f} {r['cpu_median_s']:7.3f} {target:>10s}  "
              f"{', '.join(r['heavy_modules']) or '-'}")


if __name__ == "__main__":
    main()
