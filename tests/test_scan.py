"""``granwave fit --each``: scan maps and monitoring series (granwave.study.inverse.scan).

A 3 x 3 map of a known modulus field (strikes simulated as a lab records them, their features
detected) must hold the truth inside its 95 % intervals; an interrupted scan resumed must fit only
the points not done and end with the same store as a scan never interrupted; bad index rows are
refused naming the row and the column.
"""

from __future__ import annotations

import csv
import json

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from typer.testing import CliRunner  # noqa: E402

from granwave.analysis.features import analyze_traces  # noqa: E402
from granwave.core.errors import InputError  # noqa: E402
from granwave.core.workers import WORKER_MALLOC, dask_client  # noqa: E402
from granwave.present.cli import app  # noqa: E402
from granwave.study.inverse.scan import fit_each, open_scan, read_index  # noqa: E402
from granwave.study.inverse.synthetic import synthetic_strikes  # noqa: E402

PTFE = {"density": 2151, "youngs_modulus": "2GPa", "poisson_ratio": 0.46, "wall_damping": 16.5}
#: the known field: E [Pa] over x (columns) at the 3 x 3 points, a softer middle
FIELD = np.array([[1.6e9, 1.6e9, 1.6e9], [1.6e9, 1.1e9, 1.6e9], [1.6e9, 1.6e9, 2.2e9]])
FIT = {"materials": {"specimen": PTFE}, "base": {"wall": "specimen", "t_end": "1.0ms"},
       "unknowns": {"medium.youngs_modulus": {"range": ["0.8GPa", "4GPa"], "prior": "log-uniform"}},
       "data": {"features": ["psw_tof_s", "psw_ratio"]}, "sampler": {"seed": 3}}
FIT_TOML = """[materials.specimen]
density = 2151
youngs_modulus = "2GPa"
poisson_ratio = 0.46
wall_damping = 16.5

[base]
wall = "specimen"
t_end = "1.0ms"

[unknowns]
"medium.youngs_modulus" = { range = ["0.8GPa", "4GPa"], prior = "log-uniform" }

[data]
features = ["psw_tof_s", "psw_ratio"]

[sampler]
seed = 3
"""
runner = CliRunner()


def _features(path, modulus: float, seed: int) -> None:
    ds = synthetic_strikes({"wall": "specimen", "t_end": "1.0ms"}, 6, materials={"specimen": PTFE},
                           values={"medium.youngs_modulus": modulus}, seed=seed)
    cols = ["psw_tof_s", "psw_tof_s_err", "psw_ratio", "psw_ratio_err"]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for s in analyze_traces(ds)["strikes"]:
            w.writerow([s[c] for c in cols])


@pytest.fixture(scope="module")
def scan(tmp_path_factory):
    """(folder, fit file, index, emulator cache) of the 3 x 3 scan."""
    root = tmp_path_factory.mktemp("scan")
    (root / "pts").mkdir()
    rows = []
    for j in range(3):
        for i in range(3):
            name = f"pts/p{j}{i}.csv"
            _features(root / name, float(FIELD[j, i]), seed=10 * j + i)
            rows.append(f"{name},{5 * i}mm,{0.005 * j}")
    (root / "index.csv").write_text("# a 3 x 3 scan\nfile,x,y\n" + "\n".join(rows[::-1]) + "\n")  # (any order)
    (root / "fit.toml").write_text(FIT_TOML)
    return root, root / "fit.toml", root / "index.csv", root / "cache"


def test_map_recovers_the_field_within_its_intervals(scan):
    root, fit_file, index, cache = scan
    ds = fit_each(fit_file, index, root / "map.zarr", cache=cache, workers=1, progress=False).load()
    assert ds.attrs["kind"] == "grid" and dict(ds.sizes) == {"y": 3, "x": 3}
    assert np.allclose(ds.x.values, [0.0, 0.005, 0.010]) and np.allclose(ds.y.values, [0.0, 0.005, 0.010])
    assert ds.done.values.all() and not ds.failed.values.any(), ds.error.values
    assert set(ds.method.values.ravel()) == {"emulator"}
    med, lo, hi = (ds[f"medium.youngs_modulus{s}"].values for s in ("", "_low", "_high"))
    assert np.all((lo <= FIELD) & (FIELD <= hi)), (lo, FIELD, hi)
    assert np.all(np.abs(med / FIELD - 1.0) < 0.05), med / FIELD
    # the softer point is the map's minimum, the stiffer its maximum
    assert np.unravel_index(np.argmin(med), med.shape) == (1, 1)
    assert np.unravel_index(np.argmax(med), med.shape) == (2, 2)
    assert ds["medium.youngs_modulus"].attrs["units"] == "Pa"
    assert ds.file.values[1, 1] == "pts/p11.csv"
    # the combination a wall's features fix, per point: E / (1 - nu^2), nu = 0.46 known
    eff = ds["medium.effective_modulus"]
    assert eff.attrs["units"] == "Pa"
    for s in ("", "_low", "_high", "_map"):
        assert np.allclose(ds[f"medium.effective_modulus{s}"].values,
                           ds[f"medium.youngs_modulus{s}"].values / (1.0 - 0.46 ** 2), rtol=1e-12)


def test_resume_fits_only_the_points_not_done(scan):
    root, fit_file, index, cache = scan
    whole = fit_each(fit_file, index, root / "whole.zarr", cache=cache, workers=1, progress=False).load()
    calls = []

    def stop_after_four(done, total):
        calls.append(done)
        if done == 4:
            raise KeyboardInterrupt

    out = root / "cut.zarr"
    with pytest.raises(KeyboardInterrupt):
        fit_each(fit_file, index, out, cache=cache, workers=1, progress=False, on_point=stop_after_four)
    assert int(open_scan(out).done.sum()) == 4  # (the finished points were written before it stopped)
    calls.clear()
    again = fit_each(fit_file, index, out, cache=cache, workers=1, progress=False,
                     on_point=lambda d, t: calls.append(d)).load()
    assert calls == [5, 6, 7, 8, 9]  # (only the five not done)
    for name in ("medium.youngs_modulus", "medium.youngs_modulus_low", "medium.youngs_modulus_high",
                 "done", "failed", "method"):
        assert np.array_equal(again[name].values, whole[name].values), name
    calls.clear()
    fit_each(fit_file, index, out, cache=cache, workers=1, progress=False, on_point=lambda d, t: calls.append(d))
    assert calls == []  # (complete: nothing fitted again)


def test_another_scan_in_the_store_is_refused(scan, tmp_path):
    root, fit_file, index, cache = scan
    fit_each(fit_file, index, root / "map.zarr", cache=cache, workers=1, progress=False)  # (done: no fit)
    changed = dict(FIT, data={"features": ["psw_tof_s"]})
    with pytest.raises(InputError, match="holds another scan"):
        fit_each(changed, index, root / "map.zarr", cache=cache, workers=1, progress=False)


def test_bad_data_set_is_recorded_failed_and_the_scan_goes_on(scan, tmp_path):
    root, fit_file, index, cache = scan
    (tmp_path / "empty.csv").write_text("psw_tof_s,psw_ratio\n")
    rows = index.read_text().splitlines()
    (tmp_path / "index.csv").write_text("\n".join(
        ["file,time"] + [f"{root / r.split(',')[0]},{k}h" for k, r in enumerate(rows[2:5])]
        + ["empty.csv,5h"]) + "\n")
    ds = fit_each(fit_file, tmp_path / "index.csv", tmp_path / "s.zarr", cache=cache, workers=1,
                  progress=False).load()
    assert ds.attrs["kind"] == "time" and np.allclose(ds.time.values, [0, 3600, 7200, 18000])
    assert ds.failed.values.tolist() == [False, False, False, True]
    assert "no strike" in str(ds.error.values[3]), ds.error.values
    assert np.isnan(ds["medium.youngs_modulus"].values[3]) and np.isfinite(ds["medium.youngs_modulus"].values[:3]).all()


def test_cli_each_json_and_plots(scan, tmp_path):
    root, fit_file, index, cache = scan
    import os

    os.environ["GRANWAVE_CACHE_DIR"] = str(cache.parent / "cli-cache")
    try:
        res = runner.invoke(app, ["fit", str(fit_file), "--each", str(index), "--out", str(tmp_path / "m.zarr"),
                                  "--json", "--workers", "1", "--no-progress", "--plot", str(tmp_path / "m.png")])
    finally:
        del os.environ["GRANWAVE_CACHE_DIR"]
    assert res.exit_code == 0, res.output
    got = json.loads(res.stdout)
    assert got["points"] == 9 and got["failed"] == 0 and got["dims"] == {"y": 3, "x": 3}
    assert (tmp_path / "m.png").stat().st_size > 10_000
    res = runner.invoke(app, ["fit", str(fit_file), "--each", str(index), "--out", str(tmp_path / "m.nc")])
    assert res.exit_code != 0 and "zarr" in res.output
    res = runner.invoke(app, ["fit", str(fit_file), "--workers", "2"])
    assert res.exit_code != 0 and "--each" in res.output


def _index(tmp_path, text: str):
    (tmp_path / "a.csv").write_text("psw_tof_s\n1e-4\n")
    p = tmp_path / "index.csv"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, match", [
    ("file,x,y\na.csv,0,0\nmissing.csv,1mm,0\n", r"index.csv row 2 \(line 3\), column file: 'missing.csv' not found"),
    ("file,x,y\na.csv,0,0\na.csv,12 kg,0\n", r"index.csv row 2 \(line 3\), column x"),
    ("file,x,y\na.csv,0,0\na.csv,1mm,\n", r"index.csv row 2 \(line 3\), column y: empty"),
    ("file,time\na.csv,2026-03-01T08:00\na.csv,3600\n", r"row 2 \(line 3\), column time: '3600'.*not a mixture"),
    ("file,x,y\na.csv,0,0\na.csv,0mm,0\n", r"row 2, column x, y: the same position as row 1"),
    ("file,x,y,note\na.csv,0,0,hi\n", r"unknown column\(s\) 'note'"),
    ("file,x,time\na.csv,0,0\n", r"not both"),
    ("x,y\n0,0\n", r"no file column"),
    ("file,x,y\na.csv,0\n", r"line 2: 2 columns, the header has 3"),
    ("file,x,y\n,0,0\n", r"row 1 \(line 2\), column file: empty"),
])
def test_bad_index_rows_are_refused_naming_row_and_column(tmp_path, text, match):
    with pytest.raises(InputError, match=match):
        read_index(_index(tmp_path, text))


def test_index_layouts(tmp_path):
    idx = read_index(_index(tmp_path, "file,x,y\na.csv,0,0\na.csv,2mm,1mm\na.csv,5mm,3mm\n"))
    assert idx.kind == "points" and idx.dims == ("point",)
    idx = read_index(_index(tmp_path, "file,x\na.csv,0\na.csv,1cm\n"))
    assert idx.kind == "line" and np.allclose(idx.coords["x"][1], [0.0, 0.01])
    idx = read_index(_index(tmp_path, "file,time\na.csv,2026-03-01T08:00\na.csv,2026-03-01T10:30\n"))
    assert idx.kind == "time" and np.allclose(idx.coords["time"][1], [0.0, 9000.0])
    assert idx.origin.startswith("2026-03-01T08:00")


def test_dask_gives_the_local_map(scan):
    pytest.importorskip("distributed")
    root, fit_file, index, cache = scan
    local = fit_each(fit_file, index, root / "map.zarr", cache=cache, workers=1, progress=False).load()
    ds = fit_each(fit_file, index, root / "dask.zarr", cache=cache, scheduler="dask", workers=1,
                  progress=False).load()
    assert ds.done.values.all() and not ds.failed.values.any(), ds.error.values
    for name in ("medium.youngs_modulus", "medium.youngs_modulus_low", "medium.youngs_modulus_high", "method"):
        assert np.array_equal(ds[name].values, local[name].values), name


def _malloc_env() -> dict:
    import os

    return {k: os.environ.get(k) for k in WORKER_MALLOC}


def test_the_embedded_cluster_keeps_numpy_temporaries_on_the_heap():
    # (Dask's own 64 kB trim threshold made the fast fit 1.7x slower in a worker: measured by
    # benchmarks/bench_scan.py, not here)
    pytest.importorskip("distributed")
    client, owned = dask_client("dask", 1)
    try:
        env = client.submit(_malloc_env, pure=False).result()
    finally:
        for obj in owned:
            obj.close()
    assert env == {k: str(v) for k, v in WORKER_MALLOC.items()}


def test_local_worker_processes_give_the_in_process_map(scan):
    root, fit_file, index, cache = scan
    one = fit_each(fit_file, index, root / "map.zarr", cache=cache, workers=1, progress=False).load()
    two = fit_each(fit_file, index, root / "two.zarr", cache=cache, workers=2, progress=False).load()
    for name in ("medium.youngs_modulus", "medium.youngs_modulus_low", "medium.youngs_modulus_high", "done"):
        assert np.array_equal(two[name].values, one[name].values), name


def test_a_row_may_name_traces(scan, tmp_path):
    from granwave.study.inverse.synthetic import write_strikes

    root, fit_file, index, cache = scan
    traces = synthetic_strikes({"wall": "specimen", "t_end": "1.0ms"}, 6, materials={"specimen": PTFE},
                               values={"medium.youngs_modulus": 1.6e9}, seed=0)
    write_strikes(traces, tmp_path / "strikes.csv")
    (tmp_path / "index.csv").write_text(f"file,x\nstrikes.csv,0\n{root / 'pts/p00.csv'},10mm\n")
    ds = fit_each(fit_file, tmp_path / "index.csv", tmp_path / "line.zarr", cache=cache, workers=1,
                  progress=False).load()
    assert ds.attrs["kind"] == "line" and not ds.failed.values.any(), ds.error.values
    lo, hi = ds["medium.youngs_modulus_low"].values, ds["medium.youngs_modulus_high"].values
    assert np.all((lo <= 1.6e9) & (1.6e9 <= hi)), (lo, hi)
    assert ds.n_strikes.values.tolist() == [6, 6]
