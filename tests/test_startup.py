"""Start-up: what ``import granwave``, the command line's ``--help`` and ``simulate`` import.

The contract that keeps start-up fast (issue 12; timed by benchmarks/bench_startup.py, not here):
``import granwave``, ``import granwave.present.cli`` and every ``--help`` import none of the heavy
libraries below; the public API is loaded on first use and stays whole; ``granwave simulate``
does not import dask (nor Distributed, Zarr, Matplotlib) and prints what it prints in-process.
Each check runs in a fresh interpreter (this one has imported everything long ago).
"""

import json
import subprocess
import sys

import pytest
from typer.testing import CliRunner

import granwave
from granwave.present.cli import app

HEAVY = ("numba", "llvmlite", "xarray", "pandas", "dask", "distributed", "scipy", "matplotlib",
         "pint", "zarr", "emcee", "panel", "bokeh", "holoviews")

#: run CODE (or the command line with ARGV, as the ``granwave`` script does), then print the
#: top-level packages it imported (a name hidden from the process, None in sys.modules, is not)
_PROBE = """
import json, sys
argv = {argv!r}
try:
    if argv is None:
        exec({code!r})
    else:
        sys.argv = ["granwave", *argv]
        from granwave.present.cli import main
        main()
except SystemExit as e:
    assert e.code in (None, 0), e.code
sys.stdout.flush()
print("\\nIMPORTED " + json.dumps(sorted({{m.split(".")[0] for m, v in sys.modules.items()
                                            if v is not None}})))
"""


def imported(code: str | None = None, argv: list[str] | None = None) -> tuple[set[str], str]:
    """(top-level packages imported, stdout) of a fresh interpreter running CODE or ``granwave ARGV``."""
    proc = subprocess.run([sys.executable, "-c", _PROBE.format(code=code, argv=argv)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out, _, last = proc.stdout.rpartition("\nIMPORTED ")
    return set(json.loads(last)), out


def _commands() -> list[list[str]]:
    """Every command and command group of the typer app, and every command of each group."""
    out = [[c.name] for c in app.registered_commands]
    for group in app.registered_groups:
        out.append([group.name])
        out += [[group.name, c.name] for c in group.typer_instance.registered_commands]
    assert len(out) > 10 and all(all(part for part in c) for c in out)
    return out


@pytest.mark.parametrize("code", ["import granwave", "import granwave.present.cli",
                                  "import granwave as gw; gw.__version__; gw.InputError; dir(gw)"])
def test_import_is_light(code):
    mods, _ = imported(code=code)
    assert not mods & set(HEAVY), sorted(mods & set(HEAVY))


@pytest.mark.parametrize("argv", [["--help"], ["--version"], ["-h"]])
def test_top_level_help_is_light(argv):
    mods, out = imported(argv=argv)
    assert not mods & set(HEAVY), sorted(mods & set(HEAVY))
    assert "granwave" in out


@pytest.mark.parametrize("command", _commands(), ids=" ".join)
def test_every_command_help_is_light(command):
    mods, out = imported(argv=[*command, "--help"])
    assert not mods & set(HEAVY), sorted(mods & set(HEAVY))
    assert "Usage:" in out and command[-1] in out


def test_the_script_prints_help():
    """The installed entry point (``python -m granwave``), help on stdout, exit code 0."""
    proc = subprocess.run([sys.executable, "-m", "granwave", "--help"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0 and "simulate" in proc.stdout and not proc.stderr


def test_lazy_api_is_whole():
    """Every public name resolves, to the object its module defines, in a fresh interpreter."""
    code = """
import granwave as gw
names = set(dir(gw))
assert set(gw.__all__) <= names, set(gw.__all__) - names
from granwave import Wall, simulate, analysis, RK4
from granwave.model.media import Wall as W2
from granwave.solver.simulate import simulate as s2
assert Wall is W2 and simulate is s2 and gw.Wall is W2 and analysis.summary
assert RK4 is __import__("granwave.solver.methods", fromlist=["RK4"]).RK4
for name in gw.__all__:
    assert getattr(gw, name) is not None, name
assert "Phys. Rev. E 83" in gw.citation()
try:
    gw.no_such_name
except AttributeError as e:
    assert "no_such_name" in str(e)
else:
    raise AssertionError("no AttributeError")
"""
    imported(code=code)
    assert set(granwave.__all__) <= set(dir(granwave))


def test_simulate_does_not_import_dask_and_prints_the_same():
    """``granwave simulate --json`` (own process: dask hidden from xarray) = the in-process run."""
    mods, out = imported(argv=["simulate", "--json"])
    assert "numba" in mods and "xarray" in mods  # (the kernels and the result)
    assert not mods & {"dask", "distributed", "zarr", "matplotlib", "pint", "emcee"}, sorted(mods)
    standalone = json.loads(out.strip().splitlines()[-1])
    res = CliRunner().invoke(app, ["simulate", "--json"])
    assert res.exit_code == 0, res.output
    inprocess = json.loads(res.stdout.strip().splitlines()[-1])
    standalone.pop("wall_time_s"), inprocess.pop("wall_time_s")
    assert standalone == inprocess


def test_simulate_writes_results_without_dask(tmp_path):
    """--out (netCDF) and unit strings (pint) still work in the command line's own process."""
    nc = tmp_path / "run.nc"
    mods, out = imported(argv=["simulate", "--json", "--t-end", "0.8ms", "--velocity", "0.3m/s",
                               "--out", str(nc)])
    assert "dask" not in mods and "distributed" not in mods
    assert nc.is_file() and json.loads(out.strip().splitlines()[-1])["steps"] > 0
    reread = granwave.open_result(nc)
    assert reread.sizes["time"] > 10 and float(reread.time[-1]) == pytest.approx(0.8e-3, rel=1e-6)


def test_simulate_ends_without_teardown_and_its_files_are_whole(tmp_path):
    """The script's simulate skips the interpreter's teardown (os._exit after the exit handlers):
    exit status 0, stdout complete through a pipe, the netCDF file and the figure whole; a bad
    input still exits 2 with its one line."""
    nc, png = tmp_path / "run.nc", tmp_path / "run.png"
    proc = subprocess.run([sys.executable, "-m", "granwave", "simulate", "--t-end", "0.8ms",
                           "--out", str(nc), "--plot", str(png)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.strip().splitlines()
    assert lines[0].startswith("sensor") and lines[-1] == f"wrote {png}"
    assert granwave.open_result(nc).sizes["time"] > 10
    data = png.read_bytes()
    assert data.startswith(b"\x89PNG") and data.endswith(b"IEND\xaeB`\x82")
    bad = subprocess.run([sys.executable, "-m", "granwave", "simulate", "--wall", "ptfee"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "unknown material" in bad.stderr
