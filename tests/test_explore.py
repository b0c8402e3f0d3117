"""granwave explore without a browser: the app's numbers, uploads, exports and safety rules.

The page itself is driven in Chromium by tests/test_explore_browser.py.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from granwave.config import build_run, read_run_file
from granwave.core.examples import example_path
from granwave.present.explore import state as S
from granwave.present.explore.server import is_loopback, origins, url_host
from granwave.solver.simulate import simulate


def test_sizes_and_si_values():
    assert S.parse_size("20MB") == 20 * 1024 ** 2
    assert S.parse_size("500KB") == 500 * 1024
    assert S.parse_size("1.5 MiB") == int(1.5 * 1024 ** 2)
    assert S.parse_size(1000) == 1000
    for bad in ("lots", "-3MB", "0"):
        with pytest.raises(ValueError, match="max_upload"):
            S.parse_size(bad)
    assert S.show_size(20 * 1024 ** 2) == "20 MB"
    assert S.si(4.76, -3) == 0.00476 and S.si(20.0, 9) == 2e10 and S.si(6.35, -3) == 6.35e-3


def test_loopback_rules():
    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1")
    assert is_loopback("127.0.0.2")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.10") and not is_loopback("example.org")
    assert origins("127.0.0.1", 5006) == ["127.0.0.1:5006"]  # exactly the served host:port
    assert origins("::1", 5006) == ["[::1]:5006"]
    assert url_host("::1") == "[::1]"


def test_cli_does_not_import_panel():
    """The command module imports Panel inside the command only (granwave --help stays fast)."""
    code = ("import sys; import granwave.present.cli; "
            "print(json.dumps([m for m in ('panel', 'bokeh', 'granwave.present.explore.page') if m in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", "import json; " + code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == []


def test_explore_help():
    from typer.testing import CliRunner

    from granwave.present.cli import app

    r = CliRunner().invoke(app, ["explore", "--help"])
    assert r.exit_code == 0
    for word in ("--port", "--host", "--no-browser", "--max-upload", "127.0.0.1"):
        assert word in r.output


def test_non_loopback_host_is_said(tmp_path):
    """A host other than the loopback address is announced before anything is bound (TEST-NET-3:
    not an address of this machine, so binding fails and no server starts)."""
    from typer.testing import CliRunner

    from granwave.present.cli import app

    r = CliRunner().invoke(app, ["explore", "--no-browser", "--host", "203.0.113.7"])
    assert r.exit_code == 2
    assert "not the loopback address" in r.output and "cannot bind" in r.output


def test_bad_run_file_is_one_line(tmp_path):
    from typer.testing import CliRunner

    from granwave.present.cli import app

    bad = tmp_path / "bad.toml"
    bad.write_text('wall = "unobtainium"\n')
    r = CliRunner().invoke(app, ["explore", str(bad), "--no-browser"])
    assert r.exit_code == 2 and "unknown material 'unobtainium'" in r.output


@pytest.fixture(scope="module")
def explorer():
    from granwave.present.explore.page import Explorer

    e = Explorer()
    yield e
    e.scratch.cleanup()


def test_start_is_the_paper_case(explorer):
    """The page starts from build_run({}): its table simulates to the paper's numbers."""
    ref = simulate(build_run({}))
    from granwave.metrics.waves import summary

    m = summary(ref)
    assert explorer.current.metrics["psw_tof_s"] == m["psw_tof_s"]
    assert explorer.current.metrics["psw_ratio"] == m["psw_ratio"]
    assert f"data-si='{m['psw_tof_s']!r}'" in explorer.readout.object
    assert S.fmt_tof(m["psw_tof_s"]) in explorer.readout.object


def test_modulus_change_and_export_round_trip(explorer, tmp_path):
    from granwave.metrics.waves import summary

    explorer.w_modulus.value = 20.0
    t = explorer.table()
    assert t["wall_modulus"] == 2e10 and t["wall"] == "steel_440c"
    tof = explorer.current.metrics["psw_tof_s"]
    assert tof == summary(simulate(build_run({"wall_modulus": "20GPa"})))["psw_tof_s"]
    path = tmp_path / "run.toml"
    path.write_bytes(explorer._toml_bytes().getvalue())
    table, materials = read_run_file(path)
    assert summary(simulate(build_run(table, materials)))["psw_tof_s"] == tof
    # a new wall material takes its own E unless the page set one; "material's own E" forgets it
    explorer.w_medium_material.value = "ptfe"
    assert explorer.table()["wall_modulus"] == 2e10
    explorer._reset_modulus()
    assert "wall_modulus" not in explorer.table()
    from granwave.model.materials import get_material

    assert explorer.w_modulus.value == pytest.approx(get_material("ptfe").youngs_modulus / 1e9)
    explorer.w_medium_material.value = "steel_440c"
    assert explorer.w_modulus.value == pytest.approx(200.0)


def test_every_input_reaches_the_table(explorer):
    e = explorer
    e.w_kind.value = "rod"
    e.w_length.value = 152.4
    e.w_strike_by.value = "velocity"
    e.w_velocity.value = 0.3
    e.w_sensor.value = 9
    e.w_t_end.value = 1.2
    e.w_method.value = "verlet"
    e.w_clip.value = False
    t = e.table()
    try:
        assert t["rod"] == "steel_440c" and t["length"] == 0.1524 and t["radius"] == 9.525e-3
        assert t["velocity"] == 0.3 and "drop_height" not in t and t["sensor"] == [9]
        assert t["t_end"] == 1.2e-3 and t["method"] == "verlet" and t["clip"] is False
        assert e.current.sensor == 9 and e.current.ds.attrs["method"] == "verlet"
        assert "id='gw-error'" not in e.status.object
        e.w_kind.value = "layers"
        assert e.table()["layers"] == "steel_440c:6.35mm,ptfe:25.4mm" and e.current.table.get("layers")
        e.w_layers.value = "steel_440c:6.35mm,unobtainium:2mm"  # an error is shown, the last good run kept
        assert "id='gw-error'" in e.status.object and "unobtainium" in e.status.object
        assert e.current.table["layers"] == "steel_440c:6.35mm,ptfe:25.4mm"
    finally:
        for w, v in ((e.w_layers, "steel_440c:6.35mm,ptfe:25.4mm"), (e.w_kind, "wall"), (e.w_strike_by, "drop height"),
                     (e.w_sensor, 7), (e.w_t_end, 1.5), (e.w_method, "auto"), (e.w_clip, True)):
            w.value = v


def test_user_material(explorer):
    e = explorer
    e.w_mat_name.value = "my_polymer"
    e.w_mat_density.value, e.w_mat_modulus.value, e.w_mat_poisson.value = 1300.0, 3.0, 0.36
    e.w_mat_damping.value = 12.0
    e._add_material()
    assert "my_polymer" in e.w_medium_material.options and "my_polymer" in e.materials
    e.w_medium_material.value = "my_polymer"
    try:
        text = S.export_toml(e.current.table, e.current.materials)
        assert "[materials.my_polymer]" in text and 'wall = "my_polymer"' in text
        assert e.current.metrics["psw_tof_s"] > 5e-4  # a soft wall: a late PSW
    finally:
        e.w_medium_material.value = "steel_440c"
    e.w_mat_name.value = "no spaces please"
    e._add_material()
    assert "not added" in e.mat_list.object


def test_sweep_panel(explorer):
    e = explorer
    e.w_points.value = 8
    e._run_sweep()
    sw = e.last_sweep
    assert sw.axis.path == "medium.youngs_modulus" and len(sw.values) == 8 and not sw.errors
    tof = sw.metrics["psw_tof_s"]
    assert np.all(np.diff(tof) < 0)  # a stiffer wall returns the PSW sooner (Fig. 4)
    assert "8 runs through run_batch" in e.sweep_status.object
    # the batch path gives what simulate gives at a point of the sweep
    from granwave.metrics.waves import summary

    one = summary(simulate(build_run({"wall_modulus": S.si(sw.values[3], 9)})))
    assert tof[3] == pytest.approx(one["psw_tof_s"], rel=1e-12)
    e.w_axis.value = "striker.drop_height"
    assert (e.w_low.value, e.w_high.value) == (1.0, 50.0)
    assert "from [mm]" in (e.w_low.name, getattr(e.w_low, "label", ""))
    e.w_axis.value = "medium.youngs_modulus"


class _Event(SimpleNamespace):
    pass


def _upload(widget, name: str, data: bytes, chunk: int = 64 * 1024) -> None:
    """Feed ``data`` to a FileDropper the way the page does: in chunks of upload events."""
    n = max(1, -(-len(data) // chunk))
    for k in range(n):
        widget._process_event(_Event(event_name="upload_event", data={
            "name": name, "chunk": k + 1, "total_chunks": n, "data": data[k * chunk:(k + 1) * chunk],
            "type": "text/csv"}))


def test_upload_of_traces_overlays_aligned(explorer):
    e = explorer
    data = Path(example_path("strikes_ptfe.csv")).read_bytes()
    e.w_medium_material.value = "ptfe"
    try:
        _upload(e.w_traces, "strikes_ptfe.csv", data)
        assert e.measured is not None and len(e.measured.times) == 8
        d = e.current.detection
        for s, t, f in zip(e.measured.features["strikes"], e.measured.times, e.measured.forces, strict=True):
            k = int(np.argmin(np.abs(t - d.incident.time)))
            assert abs(t[k] - d.incident.time) < 1e-6  # aligned on the simulated incident peak
            assert f.max() == pytest.approx(d.incident.peak, rel=0.05)  # volts: scaled to its height
            assert s["psw_tof_s"] > 0
        assert "data-strikes='8'" in e.traces_status.object
        assert len(e.src_measured.data["t"]) == 8
        assert not list(e.scratch.path.iterdir())  # the upload's file is gone once read
        e._clear_traces()
        assert e.measured is None and len(e.src_measured.data["t"]) == 0
    finally:
        e.w_medium_material.value = "steel_440c"


def test_upload_over_the_limit_is_refused_on_the_server(explorer):
    e = explorer
    w = e.w_traces
    old = w.max_bytes
    w.max_bytes = 100_000
    try:
        _upload(w, "big.csv", b"0,1\n" * 40_000)  # 160 kB in chunks: refused when the total passes the limit
        assert w.refused == "big.csv" and not w.value and not w._file_buffer
        assert "refused big.csv" in e.traces_status.object
        assert e.measured is None
    finally:
        w.max_bytes = old


def make_fit(folder: Path) -> Path:
    """A small real fit.nc (8 walkers x 30 steps of the shipped wall example, ~1 s)."""
    from granwave.core.examples import copy_examples
    from granwave.study.inverse.mcmc import fit
    from granwave.study.inverse.spec import FitSpec

    copy_examples(folder)
    path = folder / "fit_wall.toml"
    path.write_text(path.read_text().replace("seed = 1", "seed = 1\nwalkers = 8\nsteps = 30"))
    out = folder / "fit.nc"
    fit(FitSpec.from_toml(path)).to_netcdf(out)
    return out


def test_fit_file_posterior_and_prediction(explorer, tmp_path):
    e = explorer
    nc = make_fit(tmp_path)
    _upload(e.w_fit, "fit.nc", nc.read_bytes())
    fv = e.fit
    assert fv is not None and set(fv.samples) == {"medium.youngs_modulus", "medium.damping"}
    assert fv.predicted is not None and fv.predicted_error is None
    assert 1.5e9 < fv.best["medium.youngs_modulus"] < 2.2e9  # the example's truth: 1.8 GPa
    assert len(e.fit_plots.objects) == 2 and len(e.src_fit.data["t"]) > 100
    assert "data-unknowns='2'" in e.fit_status.object
    # not a fit file: one line, nothing else changes
    _upload(e.w_fit, "run.nc", S.netcdf_bytes(e.current.ds, e.scratch))
    assert "not a granwave fit file" in e.fit_status.object and e.fit is fv


def test_downloads_are_built_in_memory(explorer):
    from granwave.metrics.waves import summary

    png = explorer._png_bytes().getvalue()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    nc = explorer._nc_bytes().getvalue()
    p = explorer.scratch.file(".nc")
    p.write_bytes(nc)
    from granwave.results import open_result

    assert summary(open_result(p))["psw_tof_s"] == explorer.current.metrics["psw_tof_s"]
    p.unlink()


def test_app_from_a_run_file(tmp_path):
    from granwave.present.explore import app

    f = tmp_path / "run.toml"
    f.write_text('[materials.soft]\ndensity = 1200\nyoungs_modulus = "2GPa"\npoisson_ratio = 0.4\n'
                 'wall_damping = 10\n\n[base]\nwall = "soft"\nvelocity = "0.3m/s"\nt_end = "1.2ms"\n')
    layout = app(f)
    assert layout is not None
    from granwave.present.explore.page import Explorer

    e = Explorer(f)
    try:
        assert e.w_medium_material.value == "soft" and e.w_strike_by.value == "velocity"
        assert e.w_velocity.value == 0.3 and e.w_t_end.value == 1.2 and e.w_modulus.value == 2.0
        assert "wall_modulus" not in e.table()  # the material's own E, not an override
        table, mats = read_run_file(f)
        from granwave.metrics.waves import summary

        assert e.current.metrics["psw_tof_s"] == summary(simulate(build_run(table, mats)))["psw_tof_s"]
    finally:
        e.scratch.cleanup()


def test_port_in_use_is_one_line():
    import socket

    from typer.testing import CliRunner

    from granwave.present.cli import app

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        r = CliRunner().invoke(app, ["explore", "--no-browser", "--port", str(port)])
    assert r.exit_code == 2 and f"cannot listen on 127.0.0.1:{port}" in r.output


def test_wildcard_host_accepts_its_printed_url():
    assert "127.0.0.1:5006" in origins("0.0.0.0", 5006)


def test_run_options_without_an_input_are_kept(tmp_path):
    """A run file's options that the page has no input for (sensor_kind, dt, record, ...: every
    one the vocabulary gives no widget) reach the page's table, its run and its export unchanged
    (issue 22, family 2: nothing silently dropped)."""
    from granwave.present.explore.page import Explorer, _run_keys_without_input

    assert "sensor_kind" in _run_keys_without_input()
    f = tmp_path / "run.toml"
    f.write_text('wall = "ptfe"\nt_end = "1.2ms"\nsensor_kind = "velocity"\noutput_interval = "1us"\n')
    e = Explorer(f)
    try:
        t = e.table()
        assert t["sensor_kind"] == "velocity" and t["output_interval"] == "1us"
        assert e.current.ds.sensor_signal.attrs["units"] == "m/s"
        # the readout and the axis in the kind's unit, the markers on the drawn curve
        assert "m/s" in e._readout_html(e.current) and " N<" not in e._readout_html(e.current)
        assert e.fig_force.yaxis.axis_label.startswith("velocity at bead")
        t_drawn, y_drawn = np.asarray(e.src_force.data["t"]), np.asarray(e.src_force.data["f"])
        for t_mark, y in zip(e.src_marks.data["t"], e.src_marks.data["f"], strict=True):
            near = y_drawn[np.argmin(np.abs(t_drawn - t_mark))]
            assert abs(near - y) <= 0.05 * np.abs(y_drawn).max(), (t_mark, y, near)
        from granwave.present.explore.state import export_toml

        assert 'sensor_kind = "velocity"' in export_toml(t)
    finally:
        e.scratch.cleanup()
