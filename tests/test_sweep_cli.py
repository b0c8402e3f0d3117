"""`granwave sweep` on the command line: a finished sweep says so, a changed one is refused with a
short diff, bad counts and paths are refused in one line (exit 2, no traceback)."""

from __future__ import annotations

import subprocess
import sys

import pytest
import xarray as xr

from granwave.study.sweep import open_sweep, run_sweep

SWEEP = """
outputs = ["psw_tof_s", "ssw_ratio"]
[base]
t_end = 2e-4
[axes]
"striker.velocity" = [0.3, 0.4, 0.5]
"""
#: the same sweep with a point that fails (a time step far too long)
FAILING = SWEEP + '"dt" = [1e-7, 2e-5]\n'


def _cli(*args, cwd):
    """The command line in a subprocess: (exit code, stdout, stderr)."""
    p = subprocess.run([sys.executable, "-m", "granwave.present.cli", *args], cwd=cwd, capture_output=True,
                       text=True, timeout=120)
    return p.returncode, p.stdout, p.stderr


def _refused(rc, out, err) -> str:
    """The one line of a refusal (exit 2, nothing on stdout, no traceback)."""
    assert rc == 2, (out, err)
    assert "Traceback" not in err and out == ""
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


@pytest.fixture
def runner():
    from typer.testing import CliRunner

    return CliRunner()


def _no_work(monkeypatch):
    """Make any computing (or forking of workers) fail the test."""
    from granwave.core import workers as _workers
    from granwave.study.sweep import run as R

    def forbidden(*a, **k):
        raise AssertionError("a finished sweep computed or started workers")

    monkeypatch.setattr(R, "_run_blocks", forbidden)
    monkeypatch.setattr(_workers, "process_pool", forbidden)


def test_finished_sweep_says_it_is_complete_and_computes_nothing(tmp_path, monkeypatch, runner):
    from granwave.present.cli import app

    f = tmp_path / "f.toml"
    f.write_text(FAILING)
    store = tmp_path / "s.zarr"
    ds = run_sweep(f, store, progress=False, workers=1).load()
    assert int(ds.failed.sum()) == 3
    _no_work(monkeypatch)
    res = runner.invoke(app, ["sweep", str(f), "--out", str(store), "--workers", "2",
                              "--no-progress", "--netcdf", str(tmp_path / "s.nc")])
    assert res.exit_code == 0, res.output
    assert res.stdout.splitlines() == [
        f"{store}: all 6 points are already done (nothing to compute); --retry-failed recomputes "
        "the 3 failed ones",
        f"wrote {tmp_path / 's.nc'}"]  # (what else was asked is still done)
    assert res.stderr == ""
    xr.testing.assert_identical(open_sweep(store).load(), ds)  # untouched


def test_finished_sweep_without_failures_and_retry(tmp_path, monkeypatch, runner):
    """No failure: no --retry-failed hint; --retry-failed with failures recomputes them."""
    from granwave.present.cli import app

    f = tmp_path / "f.toml"
    f.write_text(SWEEP)
    store = tmp_path / "s.zarr"
    run_sweep(f, store, progress=False, workers=1)
    with monkeypatch.context() as m:
        _no_work(m)
        for extra in ([], ["--retry-failed"]):
            res = runner.invoke(app, ["sweep", str(f), "--out", str(store), "--no-progress",
                                      *extra])
            assert res.exit_code == 0, res.output
            assert res.stdout == f"{store}: all 3 points are already done (nothing to compute)\n"
    g = tmp_path / "g.toml"
    g.write_text(FAILING)
    run_sweep(g, tmp_path / "g.zarr", progress=False, workers=1)
    res = runner.invoke(app, ["sweep", str(g), "--out", str(tmp_path / "g.zarr"), "--no-progress",
                              "--workers", "1", "--retry-failed"])
    assert res.exit_code == 0, res.output
    assert res.stdout.startswith(f"wrote {tmp_path / 'g.zarr'}: 6 points (3 failed)")


def test_changed_sweep_is_refused_with_a_short_diff(tmp_path):
    f = tmp_path / "f.toml"
    f.write_text(SWEEP)
    run_sweep(f, tmp_path / "s.zarr", progress=False, workers=1)
    before = open_sweep(tmp_path / "s.zarr").load()
    g = tmp_path / "g.toml"
    g.write_text(SWEEP.replace("t_end = 2e-4", "t_end = 1.5e-4")
                 .replace('"ssw_ratio"]', '"ssw_ratio", "psw_peak_N"]')
                 .replace("[0.3, 0.4, 0.5]", "{ linspace = [0.3, 0.6, 40] }"))
    line = _refused(*_cli("sweep", "g.toml", "--out", "s.zarr", "--no-progress", cwd=tmp_path))
    assert line == (
        "error: s.zarr holds another sweep; changed: base.t_end: 0.0002 -> 0.00015; "
        'axes."striker.velocity": 3 values [0.3 .. 0.5] -> 40 values [0.3 .. 0.6]; '
        "outputs: + psw_peak_N. Refusing to mix them: use --overwrite to start again, or another "
        "--out.")
    xr.testing.assert_identical(open_sweep(tmp_path / "s.zarr").load(), before)


@pytest.mark.parametrize("args, message", [
    (["--workers", "0"], "error: --workers must be an integer >= 1, got 0"),
    (["--workers", "-1"], "error: --workers must be an integer >= 1, got -1"),
    (["--batch-size", "0"], "error: --batch-size must be an integer >= 1, got 0"),
])
def test_bad_worker_and_batch_counts_are_refused(tmp_path, args, message):
    (tmp_path / "f.toml").write_text(SWEEP)
    res = _cli("sweep", "f.toml", "--out", "s.zarr", "--no-progress", *args, cwd=tmp_path)
    assert _refused(*res) == message
    assert not (tmp_path / "s.zarr").exists()


@pytest.mark.parametrize("sweep_file, out, message", [
    ("f.toml", "missing/s.zarr",
     "error: --out missing/s.zarr: the folder missing does not exist; create it first"),
    ("f.toml", "f.toml",
     "error: --out f.toml is a file; give a new folder name for the store (e.g. result.zarr)"),
    ("sub", "s.zarr", "error: sweep file 'sub' is a directory; give a TOML file"),
])
def test_bad_paths_are_refused(tmp_path, sweep_file, out, message):
    (tmp_path / "f.toml").write_text(SWEEP)
    (tmp_path / "sub").mkdir()
    res = _cli("sweep", sweep_file, "--out", out, "--no-progress", cwd=tmp_path)
    assert _refused(*res) == message
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.toml", "sub"]  # nothing written
    assert (tmp_path / "f.toml").read_text() == SWEEP
