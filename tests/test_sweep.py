"""Sweeps: spec parsing and parameter paths, batch kernel against simulate, store, resume, Dask."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from granwave.metrics.waves import summary
from granwave.solver.batch import SCALAR_METRICS, run_batch
from granwave.solver.simulate import simulate
from granwave.study.sweep import SweepSpec, apply_point, open_sweep, run_sweep

T = 0.8e-3  # short records keep the file fast
OUTS = ["psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio", "wall_contact_time_s"]


def spec_dict(**axes):
    return {"base": {"t_end": T}, "axes": axes, "outputs": OUTS}


# ---------------------------------------------------------------------------------------------
# parameter paths


def test_dotted_paths_reach_the_models():
    base = {"t_end": T}
    assert apply_point(base, {"chain.beads": 12}).chain.n_beads == 12
    assert apply_point(base, {"chain.damping": 1.5}).chain.damping.coefficient == 1.5
    assert apply_point(base, {"medium.damping": 3.0}).medium.damping.coefficient == 3.0
    assert apply_point(base, {"bead_radius": 3e-3}).chain.radii[0] == 3e-3
    w = apply_point({"wall": "ptfe"}, {"medium.youngs_modulus": 5e9}).medium
    assert w.material.youngs_modulus == 5e9 and w.material.density == pytest.approx(2150, rel=0.1)
    rod = apply_point({"rod": "steel_440c", "length": 0.1}, {"medium.length": 0.2}).medium
    assert rod.length == 0.2
    stack = apply_point({"layers": "steel_440c:6.35e-3,ptfe:25.4e-3"},
                        {"medium.layers[1].length": 0.05,
                         "medium.layers[1].youngs_modulus": 2e9}).medium
    assert stack.layers[1].length == 0.05 and stack.layers[0].length == 6.35e-3
    assert stack.layers[1].material.youngs_modulus == 2e9
    s = apply_point({"drop_height": 0.02}, {"striker.velocity": 0.5}).striker
    assert s.velocity == 0.5 and s.drop_height is None  # an axis replaces the base's other one
    assert apply_point({}, {"striker.drop_height": 0.02}).striker.drop_height == 0.02
    assert apply_point({"wall": "ptfe"}, {"medium.material": "steel_440c"}).medium.material.name \
        == "steel_440c"


def test_value_generators():
    spec = SweepSpec.from_dict(spec_dict(**{"medium.youngs_modulus": {"logspace": [9, 11, 3]},
                                            "striker.velocity": {"linspace": [0.3, 0.5, 2]}}))
    assert spec.axes[0].values == (1e9, 1e10, 1e11)
    assert spec.axes[1].values == (0.3, 0.5)
    assert spec.shape == (3, 2) and spec.n_points == 6
    assert spec.assignment(5) == {"medium.youngs_modulus": 1e11, "striker.velocity": 0.5}
    z = SweepSpec.from_dict({**spec_dict(**{"chain.beads": [10, 15],
                                            "striker.velocity": ["0.3", 0.4]}),
                             "combine": "zip"})
    assert z.shape == (2,) and z.dims == ("point",)
    assert z.assignment(1) == {"chain.beads": 15, "striker.velocity": 0.4}


@pytest.mark.parametrize("axes, extra, match", [
    ({"medium.youngs_moduls": [1e9]}, {}, r'axes\."medium\.youngs_moduls".*did you mean'),
    ({"striker.velocity": []}, {}, r'axes\."striker\.velocity": empty axis'),
    ({"medium.youngs_modulus": [1e9, -2e9]}, {},
     r'axes\."medium\.youngs_modulus"\[1\] = -2000000000\.0: .*youngs_modulus must be > 0'),
    ({"striker.velocity": [0.3, 0.4], "chain.beads": [10, 12, 14]}, {"combine": "zip"},
     r'combine = "zip" needs axes of equal length.*"striker\.velocity" \(2\).*"chain\.beads" \(3\)'),
    ({"striker.velocity": {"linspace": [0.3, 0.5, 0]}}, {},
     r'axes\."striker\.velocity"\.linspace\[2\]'),
    ({"medium.length": [0.1]}, {}, r'axes\."medium\.length"\[0\] = 0\.1: applies to a rod'),
    ({"medium.layers[3].length": [0.1]}, {"base": {"layers": "steel_440c:6.35e-3"}},
     r'axes\."medium\.layers\[3\]\.length"\[0\] = 0\.1: the medium has 1 layer'),
    ({"chain.beads": [20, 2.5]}, {}, r'axes\."chain\.beads"\[1\]: expected an integer'),
    ({"striker.velocity": [0.3]}, {"outputs": ["psw_tof"]}, r"outputs\[0\]: unknown output"),
    ({"striker.velocity": [0.3]}, {"base": {"wal": "ptfe"}}, r"base: unknown option.*wall"),
    ({"striker.velocity": [0.3]}, {"combine": "outer"}, r"combine must be one of"),
])
def test_bad_sweep_files_name_the_key(tmp_path, axes, extra, match):
    d = {**spec_dict(**axes), **extra}
    if "base" in extra:
        d["base"] = {"t_end": T, **extra["base"]}
    with pytest.raises(ValueError, match=match):
        SweepSpec.from_dict(d)


def test_long_numeric_axes_are_validated_at_their_ends_and_extremes(monkeypatch):
    """A long numeric axis (> VALIDATE_ALL values) is built up front at its first, last, smallest
    and largest value only (where range limits bite; a bad extreme names its index), so that
    validating a 1,000-value axis does not prepare 1,000 runs."""
    from granwave.solver import batch
    from granwave.study.sweep.spec import VALIDATE_ALL

    n = VALIDATE_ALL + 4
    values = list(np.linspace(1e9, 2e9, n))
    values[7] = -values[7]  # the smallest
    with pytest.raises(ValueError, match=r'axes\."medium\.youngs_modulus"\[7\] = -'):
        SweepSpec.from_dict(spec_dict(**{"medium.youngs_modulus": values}))
    beads = list(range(20, 20 + n))
    beads[6] = 3  # sensor 7 lies beyond a 3-bead chain; 3 is the smallest
    with pytest.raises(ValueError, match=r'axes\."chain\.beads"\[6\] = 3'):
        SweepSpec.from_dict(spec_dict(**{"chain.beads": beads}))
    calls = []
    real = batch.prepare
    monkeypatch.setattr(batch, "prepare", lambda run: calls.append(run) or real(run))
    spec = SweepSpec.from_dict(spec_dict(**{"striker.velocity": {"linspace": [0.2, 0.8, 1000]}}))
    assert spec.n_points == 1000 and len(calls) <= 4
    calls.clear()  # a short axis: every value
    SweepSpec.from_dict(spec_dict(**{"striker.velocity": list(np.linspace(0.2, 0.8, VALIDATE_ALL))}))
    assert len(calls) == VALIDATE_ALL


def test_bad_sweep_file_on_the_command_line_writes_nothing(tmp_path):
    from typer.testing import CliRunner

    from granwave.present.cli import app

    f = tmp_path / "bad.toml"
    f.write_text('[axes]\n"medium.youngs_modulus" = [1e9, -1e9]\n')
    out = tmp_path / "r.zarr"
    res = CliRunner().invoke(app, ["sweep", str(f), "--out", str(out), "--no-progress"])
    assert res.exit_code == 2
    assert 'axes."medium.youngs_modulus"[1]' in res.output and "must be > 0" in res.output
    assert not out.exists()


# ---------------------------------------------------------------------------------------------
# the batch kernel


@pytest.mark.parametrize("options", [
    {"t_end": T},
    {"t_end": 1.2e-3, "wall": "ptfe", "velocity": 0.3},  # SSW present
    {"t_end": T, "rod": "steel_440c", "length": 0.05},
    {"t_end": T, "layers": "steel_440c:6.35e-3,ptfe:25.4e-3", "sensor": [5, 7]},
    {"t_end": T, "beads": 10, "sensor": [3], "no_damping": True, "gravity": False},
])
def test_batch_metrics_equal_summary_of_simulate(options):
    from granwave.config import build_run

    run = build_run(options)
    ds = simulate(run, record="sensors")
    want = summary(ds)
    (got,) = run_batch([run], histories=("sensor_force",))
    assert got.error is None and got.warnings == []
    for k in SCALAR_METRICS:
        if want.get(k) is None:  # (absent, or not a metric of a chain: the restitution)
            assert got.metrics[k] is None, k
        else:
            assert got.metrics[k] == pytest.approx(want[k], rel=1e-12, abs=0), k
    np.testing.assert_allclose(got.histories["sensor_force"],
                               ds.sensor_force.isel(sensor=0).values, rtol=1e-13)


def test_batch_failures_carry_the_message_of_simulate():
    from granwave.config import build_run
    from granwave.solver.simulate import SimulationError

    run = build_run({"t_end": T, "dt": 2e-5})
    with pytest.raises(SimulationError) as e:
        simulate(run, record="sensors")
    (got,) = run_batch([run, ValueError("bad combination")])[:1]
    assert got.metrics is None and got.error == f"SimulationError: {e.value}"
    assert run_batch([ValueError("bad combination")])[0].error == "ValueError: bad combination"


def test_batch_threads_give_identical_results():
    from granwave.config import build_run

    runs = [build_run({"t_end": T, "velocity": v}) for v in (0.2, 0.3, 0.4, 0.5)]
    a = run_batch(runs, threads=1)
    b = run_batch(runs, threads=2)
    assert [r.metrics for r in a] == [r.metrics for r in b]


def test_kernel_threads_keep_the_switch_interval_short_while_they_run(monkeypatch):
    """The kernel thread pools are kept per size (granwave.core.workers); the switch interval is
    shortened by the first batch that uses them and restored by the last (nested batches)."""
    import granwave.core.workers as W
    from granwave.config import build_run

    before = sys.getswitchinterval()
    assert W.kernel_pool(2) is W.kernel_pool(2)
    W.shorten_switch_interval()
    W.shorten_switch_interval()
    assert sys.getswitchinterval() == min(before, 5e-4)
    W.restore_switch_interval()
    assert sys.getswitchinterval() == min(before, 5e-4)
    W.restore_switch_interval()
    assert sys.getswitchinterval() == before
    seen = []  # the interval while the batch ran (just before it is restored)
    real = W.restore_switch_interval
    monkeypatch.setattr(W, "restore_switch_interval",
                        lambda: seen.append(sys.getswitchinterval()) or real())
    run_batch([build_run({"t_end": 2e-4, "method": "rk4"})] * 2, threads=2)
    assert seen == [min(before, 5e-4)]
    assert sys.getswitchinterval() == before and W._SWITCH["users"] == 0


# ---------------------------------------------------------------------------------------------
# sweeps, the store, failures


def _sweep(tmp_path, name="r.zarr", **kw):
    spec = {"base": {"t_end": T, "wall": "ptfe"}, "outputs": OUTS + ["sensor_force"],
            "axes": {"medium.youngs_modulus": {"logspace": [9, 11, 4]},
                     "striker.velocity": [0.3, 0.45, 0.6]}}
    return spec, run_sweep(spec, tmp_path / name, progress=False, **kw).load()


def test_local_sweep_matches_single_runs(tmp_path):
    spec, ds = _sweep(tmp_path, batch_size=4)
    assert ds.sizes == {"medium_youngs_modulus": 4, "striker_velocity": 3, "time": 1601}
    assert ds.done.all() and not ds.failed.any()
    assert ds.medium_youngs_modulus.attrs["path"] == "medium.youngs_modulus"
    s = SweepSpec.from_dict(spec)
    run = s.run(7)  # (2, 1)
    want = summary(simulate(run, record="sensors"))
    pt = ds.isel(medium_youngs_modulus=2, striker_velocity=1)
    assert float(pt.psw_tof_s) == pytest.approx(want["psw_tof_s"], rel=1e-12)
    assert np.isnan(pt.ssw_tof_s) == (want["ssw_tof_s"] is None)
    # the store's chunks are the batches
    assert open_sweep(tmp_path / "r.zarr").psw_tof_s.data.chunksize == (1, 3)


def test_local_executors_give_identical_stores(tmp_path, monkeypatch):
    """Forked worker processes (the default on Linux), one in-process thread, and the thread
    executor used where processes are not available, write the same store."""
    from granwave.core import workers as W
    from granwave.study.sweep import run as R

    assert W.processes_available()
    W.stop_process_pools()
    _, procs = _sweep(tmp_path, "procs.zarr", batch_size=2, workers=2)
    assert set(W._PROCESS_POOLS) == {2}
    pids = {p.pid for p in W._PROCESS_POOLS[2]._processes.values()}
    assert len(pids) == 2 and os.getpid() not in pids
    monkeypatch.setattr(R, "PIECE_POINTS", 2)  # batches of 5 points in pieces of 2, 2, 1
    _, again = _sweep(tmp_path, "again.zarr", batch_size=5, workers=2)  # the kept workers
    assert {p.pid for p in W._PROCESS_POOLS[2]._processes.values()} == pids
    _, one = _sweep(tmp_path, "one.zarr", batch_size=2, workers=1)
    monkeypatch.setattr(W, "processes_available", lambda: False)
    _, threads = _sweep(tmp_path, "threads.zarr", batch_size=2, workers=2)
    for other in (again, one, threads):
        xr.testing.assert_identical(procs, other)
    W.stop_process_pools()
    assert not W._PROCESS_POOLS


@pytest.mark.parametrize("d", [
    {"axes": {"striker.velocity": [0.3, 0.5], "medium.material": ["steel_440c", "ptfe"]},
     "outputs": ["psw_tof_s", "sensor_force"]},
    {"combine": "zip", "axes": {"striker.velocity": [0.3, 0.5], "chain.beads": [8, 9]},
     "outputs": ["psw_tof_s", "ssw_ratio"]}])
@pytest.mark.filterwarnings("ignore:The data type .* does not have a Zarr V3 specification")
def test_new_store_has_the_layout_xarray_writes(tmp_path, d):
    """The store is created with Zarr directly; xarray writing the same Dataset writes the same
    metadata (dimension names, fill values, dtypes, chunks, coordinates) and reads it back alike."""
    import json

    from granwave.solver.batch import prepare
    from granwave.study.sweep import store as S

    spec = SweepSpec.from_dict({"base": {"t_end": 2e-4}, **d})
    t = prepare(spec.run(0)).t_out if spec.histories else None
    S.create(tmp_path / "a.zarr", spec, S.chunk_shape(spec.shape, 2), t, 3)
    ds = open_sweep(tmp_path / "a.zarr").load()
    assert np.isnan(ds.psw_tof_s).all() and not ds.done.any() and (ds.error == "").all()
    assert set(ds.data_vars) == {*spec.outputs, *spec.histories, "failed", "error", "warning",
                                 "done"}
    assert {a.name for a in spec.axes} <= set(ds.coords)
    ds.to_zarr(tmp_path / "b.zarr", consolidated=False)
    xr.testing.assert_identical(open_sweep(tmp_path / "b.zarr").load(), ds)
    for name in ds.variables:
        a, b = (json.loads((tmp_path / f"{s}.zarr" / name / "zarr.json").read_text())
                for s in "ab")
        assert a == b, name


def test_store_units_and_long_names_are_those_of_granwave_metrics(tmp_path):
    """Every output a sweep may store (each scalar metric and history) gets the unit and long name
    of granwave.metrics.METRICS, the one vocabulary (no second table in the store)."""
    from granwave.metrics import HISTORY_OUTPUTS, METRICS
    from granwave.solver.batch import prepare
    from granwave.study.sweep import store as S

    spec = SweepSpec.from_dict({"base": {"t_end": 2e-4}, "axes": {"striker.velocity": [0.3]},
                                "outputs": [*SCALAR_METRICS, *HISTORY_OUTPUTS]})
    S.create(tmp_path / "a.zarr", spec, (1,), prepare(spec.run(0)).t_out, 3)
    ds = open_sweep(tmp_path / "a.zarr")
    for name in (*SCALAR_METRICS, *HISTORY_OUTPUTS):
        assert {k: ds[name].attrs[k] for k in ("units", "long_name")} == METRICS[name].attrs, name


def _small(n=12):
    return {"base": {"t_end": 2e-4}, "outputs": ["psw_tof_s", "sensor_force"],
            "axes": {"striker.velocity": {"linspace": [0.2, 0.6, n]}}}


def _pids():
    """The kept worker processes."""
    from granwave.core import workers as W

    return {p.pid for pool in W._PROCESS_POOLS.values() for p in pool._processes.values()}


def test_stopped_sweep_cancels_only_its_pieces_and_the_workers_stay(tmp_path, monkeypatch, caplog):
    """A sweep stopped mid-way (here: on_batch raises) cancels its own pieces, logs no callback
    errors, and leaves the kept workers to a sweep of another thread, which completes."""
    import threading

    from granwave.study.sweep import run as R

    monkeypatch.setattr(R, "PIECE_POINTS", 2)
    want = run_sweep(_small(), tmp_path / "want.zarr", progress=False, workers=1).load()
    many = run_sweep(_small(200), tmp_path / "many.zarr", progress=False, workers=1).load()
    run_sweep(_small(4), tmp_path / "first.zarr", progress=False, workers=2)
    pids = _pids()

    def stop(done, total):
        raise KeyboardInterrupt

    other = {}

    def in_thread():
        other["ds"] = run_sweep(_small(), tmp_path / "other.zarr", progress=False, workers=2,
                                batch_size=6).load()

    th = threading.Thread(target=in_thread)
    th.start()
    with pytest.raises(KeyboardInterrupt):  # (pieces of later batches are still queued)
        run_sweep(_small(200), tmp_path / "stopped.zarr", progress=False, workers=2,
                  batch_size=50, on_batch=stop)
    th.join(60)
    assert "exception calling callback" not in caplog.text
    xr.testing.assert_identical(other["ds"], want)
    assert _pids() == pids  # the same workers, not a new pool
    assert 50 <= int(open_sweep(tmp_path / "stopped.zarr").done.sum()) < 200
    got = run_sweep(_small(200), tmp_path / "stopped.zarr", progress=False, workers=2,
                    batch_size=50).load()
    xr.testing.assert_identical(got, many)


def test_workers_forked_by_a_thread_outlive_it(tmp_path):
    """Workers are forked by a thread that lives as long as the process: their parent-death
    signal does not fire when the thread that ran the first sweep ends."""
    import threading

    from granwave.core import workers as W

    W.stop_process_pools()
    th = threading.Thread(target=run_sweep, args=(_small(4), tmp_path / "a.zarr"),
                          kwargs={"progress": False, "workers": 2})
    th.start()
    th.join(60)
    pids = _pids()
    assert len(pids) == 2
    time.sleep(1.0)
    assert all(Path(f"/proc/{p}").exists() for p in pids)
    run_sweep(_small(4), tmp_path / "b.zarr", progress=False, workers=2)
    assert _pids() == pids
    run_sweep(_small(6), tmp_path / "c.zarr", progress=False, workers=3)  # another size
    assert len(W._PROCESS_POOLS) == 1 and len(_pids()) == 3
    assert _gone(pids)
    W.stop_process_pools()


@pytest.mark.parametrize("kw, match", [
    ({"workers": 0}, r"workers must be an integer >= 1 \(or None: one per core\), got 0"),
    ({"workers": -1}, r"workers must be an integer >= 1 .*got -1"),
    ({"workers": 1.5}, r"workers must be an integer >= 1 .*got 1\.5"),
    ({"batch_size": 0}, r"batch_size must be an integer >= 1 \(or None: about four batches per "
                        r"worker, 256\.\.2048 points\), got 0"),
])
def test_run_sweep_refuses_bad_worker_and_batch_counts(tmp_path, kw, match):
    from granwave.core.errors import InputError

    with pytest.raises(InputError, match=match):
        run_sweep(_small(4), tmp_path / "s.zarr", progress=False, **kw)
    assert not (tmp_path / "s.zarr").exists()


def test_store_whose_creation_was_interrupted_is_refused_then_overwritten(tmp_path, monkeypatch):
    import zarr

    def interrupted(self, *a, **k):
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(zarr.core.attributes.Attributes, "update", interrupted)
        with pytest.raises(KeyboardInterrupt):
            run_sweep(_small(4), tmp_path / "s.zarr", progress=False, workers=1)
    assert (tmp_path / "s.zarr").exists()
    with pytest.raises(ValueError, match="creation was interrupted.*--overwrite"):
        run_sweep(_small(4), tmp_path / "s.zarr", progress=False, workers=1)
    ds = run_sweep(_small(4), tmp_path / "s.zarr", progress=False, workers=1, overwrite=True)
    assert bool(ds.done.all())


def test_failed_points_are_recorded_and_the_sweep_goes_on(tmp_path):
    spec = {"base": {"t_end": T}, "outputs": ["psw_tof_s"],
            "axes": {"dt": [1e-7, 2e-5, 1.5e-7]}}
    ds = run_sweep(spec, tmp_path / "f.zarr", progress=False).load()
    assert ds.done.all()
    assert ds.failed.values.tolist() == [False, True, False]
    assert "SimulationError" in str(ds.error.values[1]) and str(ds.error.values[0]) == ""
    assert np.isnan(ds.psw_tof_s.values[1]) and np.isfinite(ds.psw_tof_s.values[[0, 2]]).all()


def test_retry_clears_the_failures_it_fixes(tmp_path):
    """A retried point that now succeeds leaves no stale ``failed``/``error``, also in a chunk whose
    points had all failed (such a chunk looks unwritten once its failures are masked)."""
    import zarr

    spec = {"base": {"t_end": T, "method": "rk4"}, "outputs": ["psw_tof_s"], "batch_size": 2,
            "axes": {"striker.velocity": [0.3, 0.4, 0.5, 0.6]}}
    path = tmp_path / "retry.zarr"
    clean = run_sweep(spec, path, progress=False).load()
    g = zarr.open_group(str(path), mode="r+")  # as if chunk 0 and point 2 had failed before
    g["failed"][0:3] = np.array([True, True, True])
    g["error"][0:3] = np.array(["MemoryError: stale"] * 3, dtype=object)
    ds = run_sweep(spec, path, progress=False, retry_failed=True).load()
    assert not ds.failed.values.any()
    assert [str(e) for e in ds.error.values] == ["", "", "", ""]
    xr.testing.assert_identical(ds, clean)


def test_changed_config_is_refused(tmp_path):
    spec, ds = _sweep(tmp_path, batch_size=6)
    spec["base"]["wall"] = "steel_440c"
    with pytest.raises(ValueError, match=r"another sweep; changed: base\.wall: \"ptfe\" -> "
                                         r"\"steel_440c\"\. Refusing to mix.*--overwrite"):
        run_sweep(spec, tmp_path / "r.zarr", progress=False)
    xr.testing.assert_identical(open_sweep(tmp_path / "r.zarr").load(), ds)  # untouched
    # the same sweep again: nothing to compute, same result
    spec["base"]["wall"] = "ptfe"
    xr.testing.assert_identical(run_sweep(spec, tmp_path / "r.zarr", progress=False).load(), ds)


def test_spec_diff_is_short():
    """The refusal of a changed sweep lists what changed, one short line each: base options,
    axes (count and ends, or the first differing value; never every value), outputs, materials."""
    from granwave.study.sweep.store import spec_diff

    old = SweepSpec.from_dict({
        "base": {"t_end": 1.5e-3, "wall": "ptfe"}, "outputs": ["psw_tof_s", "ssw_ratio"],
        "axes": {"striker.velocity": [0.3, 0.45, 0.6], "chain.beads": [10, 12, 14]},
        "materials": {"mine": {"youngs_modulus": 2e11, "density": 7800, "poisson_ratio": 0.3},
                      "gone": {"youngs_modulus": 1e9, "density": 1000, "poisson_ratio": 0.3}}},
        validate=False).to_dict()
    new = SweepSpec.from_dict({
        "base": {"t_end": 1e-3, "gravity": False}, "outputs": ["psw_tof_s", "psw_peak_N"],
        "axes": {"striker.velocity": {"linspace": [0.3, 0.7, 5]}, "chain.beads": [10, 13, 14],
                 "medium.youngs_modulus": {"logspace": [9, 11, 200]}},
        "materials": {"mine": {"youngs_modulus": 2e11, "density": 7900, "poisson_ratio": 0.3},
                      "added": {"youngs_modulus": 1e9, "density": 1000, "poisson_ratio": 0.3}}},
        validate=False).to_dict()
    assert spec_diff(old, new) == [
        "base.gravity: unset -> false",
        "base.t_end: 0.0015 -> 0.001",
        'base.wall: "ptfe" -> unset',
        'axes."chain.beads": 3 values [10 .. 14], [1] 12 -> 13',
        'axes."medium.youngs_modulus": + 200 values [1000000000.0 .. 100000000000.0]',
        'axes."striker.velocity": 3 values [0.3 .. 0.6] -> 5 values [0.3 .. 0.7]',
        "outputs: + psw_peak_N, - ssw_ratio",
        "materials: + added",
        "materials: - gone",
        "materials.mine.density: 7800 -> 7900",
    ]
    assert spec_diff(old, old) == []
    assert spec_diff({"combine": "product", "sensor": None}, {"combine": "zip", "sensor": 7}) == [
        'combine: "product" -> "zip"', "sensor: unset -> 7"]
    assert spec_diff({"outputs": ["a", "b"]}, {"outputs": ["b", "a"]}) == [
        "outputs: the same, another order (a, b -> b, a)"]


def test_swapped_axes_are_refused(tmp_path):
    """The order of the axes is the order of the store's dimensions (the config hash does not see
    it): a product sweep with its axes swapped is another grid, refused, not resumed."""
    a = {"base": {"t_end": 2e-4}, "outputs": ["psw_tof_s"],
         "axes": {"striker.velocity": [0.3, 0.4, 0.5], "chain.beads": [10, 12]}}
    b = {**a, "axes": {"chain.beads": [10, 12], "striker.velocity": [0.3, 0.4, 0.5]}}
    ds = run_sweep(a, tmp_path / "s.zarr", progress=False, workers=1).load()
    with pytest.raises(ValueError, match=r'changed: axes: order "striker\.velocity", '
                                         r'"chain\.beads" -> "chain\.beads", "striker\.velocity"'):
        run_sweep(b, tmp_path / "s.zarr", progress=False, workers=1)
    xr.testing.assert_identical(open_sweep(tmp_path / "s.zarr").load(), ds)


def test_netcdf_export_and_plots(tmp_path):
    from granwave.study.sweep import to_netcdf
    from granwave.study.sweep.plot import plot_sweep

    spec, ds = _sweep(tmp_path, batch_size=6)
    nc = to_netcdf(tmp_path / "r.zarr", tmp_path / "r.nc")
    back = xr.open_dataset(nc, engine="h5netcdf").load()
    np.testing.assert_array_equal(back.psw_tof_s.values, ds.psw_tof_s.values)
    assert plot_sweep(open_sweep(tmp_path / "r.zarr"), tmp_path / "map.png").stat().st_size > 0
    one = run_sweep({"base": {"t_end": T}, "outputs": ["psw_tof_s"],
                     "axes": {"chain.beads": [12, 16]}}, tmp_path / "one.zarr", progress=False)
    assert plot_sweep(one, tmp_path / "line.png").stat().st_size > 0


# ---------------------------------------------------------------------------------------------
# Dask


def test_dask_cluster_equals_local(tmp_path):
    from distributed import Client, LocalCluster

    _, local = _sweep(tmp_path, "local.zarr", batch_size=3)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=None, protocol="tcp", host="127.0.0.1") as cluster, \
            Client(cluster) as c:
        _, remote = _sweep(tmp_path, "dask.zarr", batch_size=3, executor=c)
    xr.testing.assert_identical(local, remote)


@pytest.mark.slow
def test_killed_worker_loses_and_duplicates_nothing(tmp_path):
    from distributed import Client, LocalCluster

    spec = {"base": {"t_end": T, "accuracy": 2e-6}, "outputs": OUTS,
            "axes": {"striker.velocity": {"linspace": [0.2, 0.6, 16]}}}
    want = run_sweep(spec, tmp_path / "local.zarr", progress=False, batch_size=2).load()
    killed = []
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None, protocol="tcp", host="127.0.0.1") as cluster, \
            Client(cluster) as c:
        c.wait_for_workers(2)
        pids = c.run(os.getpid)

        def kill_one(done, total):
            if not killed:
                victim = sorted(pids.values())[0]
                os.kill(victim, signal.SIGKILL)
                killed.append(victim)

        got = run_sweep(spec, tmp_path / "dask.zarr", progress=False, batch_size=2, executor=c,
                        on_batch=kill_one).load()
        assert killed and killed[0] not in c.run(os.getpid).values()
    assert got.done.all() and int(got.done.sum()) == 16
    xr.testing.assert_identical(want, got)


# ---------------------------------------------------------------------------------------------
# interrupt and resume (the command line in a subprocess)

SWEEP_TOML = """
combine = "product"
outputs = ["psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio", "sensor_force"]
[base]
wall = "ptfe"
t_end = 0.8e-3
accuracy = 4e-6
method = "verlet"                # slow points, so that an interrupt arrives mid-sweep
[axes]
"medium.youngs_modulus" = { logspace = [9.0, 11.0, 8] }
"striker.velocity" = [0.3, 0.6]
"""


def _cli(args, **kw):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([sys.executable, "-m", "granwave.present.cli", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _done(store: Path) -> int:
    import zarr

    try:
        return int(np.asarray(zarr.open_group(str(store), mode="r")["done"][...]).sum())
    except Exception:
        return 0


def _interrupt_when(proc, store, n, sig):
    t0 = time.monotonic()
    while _done(store) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < 60
        time.sleep(0.02)
    proc.send_signal(sig)
    return proc.wait(30)


def _children(pid: int) -> set[int]:
    out = set()
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.add(int(d.name))
            except (OSError, IndexError, ValueError):
                pass
    return out


def _gone(pids, timeout=15.0) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        alive = {p for p in pids if Path(f"/proc/{p}").exists()
                 and (Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z")}
        if not alive:
            return True
        time.sleep(0.1)
    return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forked workers: Linux")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_interrupted_sweep_stops_its_worker_processes(tmp_path, sig):
    """Ctrl-C or a kill of a sweep on two worker processes leaves no worker running; the rerun
    finishes the store."""
    f = tmp_path / "s.toml"
    f.write_text(SWEEP_TOML)
    store = tmp_path / "r.zarr"
    args = ["sweep", str(f), "--out", str(store), "--workers", "2", "--batch-size", "1",
            "--no-progress"]
    p = _cli(args)
    t0 = time.monotonic()
    while _done(store) < 2:
        assert p.poll() is None, p.communicate()
        assert time.monotonic() - t0 < 60
        time.sleep(0.02)
    workers = _children(p.pid)
    assert len(workers) >= 2  # the workers (and a resource tracker, maybe)
    p.send_signal(sig)
    rc = p.wait(30)
    assert rc == (130 if sig == signal.SIGINT else -signal.SIGKILL), p.communicate()
    assert _gone(workers), f"workers still running after {sig!r}: {workers}"
    n = _done(store)
    assert 2 <= n < 16
    p = _cli(args)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    assert int(open_sweep(store).done.sum()) == 16


def test_interrupt_and_resume_gives_the_uninterrupted_result(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(SWEEP_TOML)
    store = tmp_path / "r.zarr"
    args = ["sweep", str(f), "--out", str(store), "--workers", "1", "--batch-size", "1",
            "--no-progress"]
    rc = _interrupt_when(_cli(args), store, 3, signal.SIGKILL)
    assert rc == -signal.SIGKILL
    n1 = _done(store)
    assert 3 <= n1 < 16
    p = _cli(args)
    rc = _interrupt_when(p, store, n1 + 2, signal.SIGINT)
    assert rc == 130, p.communicate()
    assert "run the same command again" in p.stderr.read()
    n2 = _done(store)
    assert n1 < n2 < 16
    p = _cli(args)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    assert "wrote" in out
    ref = run_sweep(SweepSpec.from_toml(f), tmp_path / "ref.zarr", progress=False, batch_size=1)
    xr.testing.assert_identical(open_sweep(store).load(), ref.load())
