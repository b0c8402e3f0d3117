"""One vocabulary from the API to the command line to files: RunOptions, methods, metrics, run files.

Each metric defect the front-door issue lists is checked against an independent computation: the
restitution against the ODE of the single-ball impact (granwave.analysis.calibration, a second method), the
displacements against NumPy on the dataset, the first wall pulse against the record's own minima.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

import granwave as gw
from granwave.analysis import calibration, summary
from granwave.config import DEFAULTS, build_run, read_run_file
from granwave.metrics import METRICS, SCALAR_METRICS
from granwave.present.cli import app
from granwave.solver.simulate import prepare_run

runner = CliRunner()
T = 8e-4


def _json(args) -> dict:
    res = runner.invoke(app, [*args, "--json"])
    assert res.exit_code == 0, res.stderr
    return json.loads(res.stdout)


# ------------------------------------------------------------------------------------------------
# RunOptions: one place for every default


def test_defaults_exist_once():
    opts = gw.RunOptions()
    assert DEFAULTS["accuracy"] == opts.accuracy == 1e-4
    assert DEFAULTS["t_end"] == opts.t_end and DEFAULTS["method"] == opts.method == "auto"
    assert DEFAULTS["sensor"] == list(opts.sensors)
    help_text = runner.invoke(app, ["simulate", "--help"]).stdout
    assert "(default 0.0001)" in help_text and "[s; unit suffixes work]" in help_text


def test_simulate_takes_options_and_overrides():
    opts = gw.RunOptions(t_end=T, record="sensors")
    a = gw.simulate(options=opts, method="verlet")
    b = gw.simulate(t_end=T, record="sensors", method="verlet")
    np.testing.assert_array_equal(a.sensor_force.values, b.sensor_force.values)
    assert opts.replace(t_end=1e-3).t_end == 1e-3 and opts.t_end == T  # immutable
    with pytest.raises(gw.InputError, match="unknown run option"):
        opts.replace(tend=1.0)


def test_gravity_is_a_value():
    ds = gw.simulate(t_end=T, gravity=9.81, record="sensors")
    assert json.loads(ds.attrs["config"])["gravity_m_per_s2"] == pytest.approx(9.81, rel=1e-12)
    assert gw.RunOptions(gravity=True).gravity == gw.STANDARD_GRAVITY
    assert gw.RunOptions(gravity=False).gravity == 0.0
    g = _json(["simulate", "--gravity", "9.81", "--t-end", "0.8ms"])
    std = _json(["simulate", "--t-end", "0.8ms"])
    no = _json(["simulate", "--no-gravity", "--t-end", "0.8ms"])
    # the static preload scales with g: 0.02 % of the incident force for this change of g
    assert g["incident_peak_N"] != std["incident_peak_N"] != no["incident_peak_N"]
    assert abs(g["incident_peak_N"] / std["incident_peak_N"] - 1) < 1e-3


# ------------------------------------------------------------------------------------------------
# methods as objects, "auto" by default


def test_auto_is_rk4_at_the_default_accuracy_and_verlet_on_rods_when_loose():
    """methods._auto: rk4 on every medium at accuracy <= 1e-4 (measured faster on the paper's
    rods and composites); at 1e-3 Verlet on every medium but a wall."""
    from granwave.model.media import Layer

    assert prepare_run(t_end=T).method is gw.RK4
    rod = gw.Rod("steel_440c", 0.1, 9.525e-3)
    assert prepare_run(medium=rod, t_end=T).method is gw.RK4
    assert prepare_run(medium=rod, t_end=T, accuracy=1e-3).method is gw.VERLET
    stack = gw.LayeredStack((Layer("steel_440c", 6.35e-3, 9.525e-3),
                             Layer("ptfe", 25.4e-3, 9.525e-3)))
    assert prepare_run(medium=stack, t_end=T).method is gw.RK4
    assert prepare_run(medium=stack, t_end=T, accuracy=1e-3).method is gw.VERLET
    assert prepare_run(t_end=T, accuracy=1e-3).method is gw.RK4  # (a wall)
    assert prepare_run(medium=gw.LumpedStack.from_medium(stack, 4), t_end=T,
                       accuracy=1e-3).method is gw.VERLET
    assert gw.RK4.order == 4 and gw.VERLET.order == 2
    assert gw.simulate(t_end=T).attrs["method"] == "rk4"
    assert json.loads(gw.simulate(t_end=T).attrs["config"])["method_requested"] == "auto"
    # the sweep default too
    assert build_run({}).options.method == "auto"


def test_both_methods_agree_at_the_default_accuracy():
    a = summary(gw.simulate(method="rk4", record="all"))
    b = summary(gw.simulate(method="verlet", record="all"))
    for key in ("incident_peak_N", "psw_tof_s", "psw_ratio", "wall_contact_time_s",
                "max_bead_displacement_m", "max_last_bead_displacement_m"):
        assert a[key] == pytest.approx(b[key], rel=2e-4), key


# ------------------------------------------------------------------------------------------------
# metrics with the paper's definitions


def test_metric_vocabulary_is_one_table():
    for name in SCALAR_METRICS:
        assert METRICS[name].unit and METRICS[name].long_name
    keys = set(summary(gw.simulate(t_end=T, record="sensors")))
    assert set(SCALAR_METRICS) - {"restitution"} <= keys  # (the restitution: single balls)


@pytest.mark.parametrize("t_end", [1.5e-3, 20e-3, 50e-3])
def test_restitution_is_the_separation_velocity_and_independent_of_t_end(t_end):
    """The single-ball test (0 beads): separation over impact velocity, the same whatever the
    record's length (before: -v[-1]/v[0], 0.787 / 0.378 / -0.287 at these t_end); against the
    ODE of the same impact (a second method), within 1e-4."""
    steel = gw.get_material("steel_440c")
    ds = gw.simulate(gw.Chain((), ()), gw.Wall(steel), gw.Striker(material=steel, radius=4.76e-3),
                     t_end=t_end, sensors=())
    e = summary(ds)["restitution"]
    want = calibration.restitution_coefficient(steel, steel.wall_damping,
                                               ds.attrs["impact_velocity_m_per_s"])
    assert e == pytest.approx(want, abs=1e-4)
    assert e == pytest.approx(0.8195, abs=2e-4)


def test_restitution_on_the_command_line_equals_calibrate():
    got = _json(["simulate", "--beads", "0", "--t-end", "20ms"])
    want = _json(["calibrate", "restitution", "--material", "steel_440c", "--damping",
                  str(gw.get_material("steel_440c").wall_damping)])
    assert got["restitution"] == pytest.approx(want["restitution"], abs=1e-4)


def test_bead_displacement_is_toward_the_medium():
    """Figs. 5 and 7 mean the largest displacement toward the medium (8.34 um on the steel wall),
    not bead 1's rebound (28.9 um, now max_bead_rebound_m)."""
    ds = gw.simulate(record="all")
    s = summary(ds)
    u = ds.displacement.sel(bead=ds.bead > 0).values
    assert s["max_bead_displacement_m"] == pytest.approx(float((u - u[0]).max()), rel=1e-12)
    assert s["max_bead_rebound_m"] == pytest.approx(float((u[0] - u).max()), rel=1e-12)
    assert s["max_last_bead_displacement_m"] == pytest.approx(float((u[:, -1] - u[0, -1]).max()),
                                                              rel=1e-12)
    assert s["max_bead_displacement_m"] == pytest.approx(8.34e-6, rel=0.01)
    assert s["max_bead_rebound_m"] > 2 * s["max_bead_displacement_m"]


def test_penetration_and_last_bead_displacement_are_separate_metrics():
    s = summary(gw.simulate(medium=gw.Wall("ptfe")))
    # overlap with its static part (21.7 um) and Fig. 5's displacement from rest (19.2 um)
    assert s["max_wall_penetration_m"] == pytest.approx(21.7e-6, rel=0.01)
    assert s["max_last_bead_displacement_m"] == pytest.approx(19.2e-6, rel=0.01)


@pytest.mark.parametrize("initial", ["static", "touching"])
def test_wall_contact_time_is_the_first_pulse(initial):
    """On PTFE the wall force has a first pulse (~155 us) and later collisions; the contact time
    is the first pulse only (before: 418 us static, 1,112 us touching), independent of t_end."""
    ds = gw.simulate(medium=gw.Wall("ptfe"), initial=initial)
    s = summary(ds)
    short = summary(gw.simulate(medium=gw.Wall("ptfe"), initial=initial, t_end=6e-4))
    assert s["wall_contact_time_s"] == pytest.approx(short["wall_contact_time_s"], rel=1e-9)
    assert 130e-6 < s["wall_contact_time_s"] < 190e-6
    # independent check: the pulse ends at the first valley after the largest force, from which
    # the force rises again (the next collision)
    t, f = ds.time.values, ds.medium_force.values
    a, b = gw.analysis.wall_contact_interval(ds)
    k = np.searchsorted(t, b)
    assert f[k] <= f[k - 3 : k + 4].min() + 1e-9 and f[k + 40] > f[k]


def test_medium_displacement_does_not_depend_on_the_method():
    a = summary(gw.simulate(medium=gw.Wall("ptfe"), method="rk4"))
    b = summary(gw.simulate(medium=gw.Wall("ptfe"), method="verlet"))
    assert a["max_medium_displacement_m"] == b["max_medium_displacement_m"] == 0.0
    assert gw.simulate(method="rk4", t_end=T).medium_displacement.values.max() == 0.0


def test_every_sensor_gets_its_metrics():
    got = _json(["simulate", "--sensor", "7", "--sensor", "16", "--t-end", "1ms"])
    assert got["sensor"] == 7 and set(got["sensors"]) == {"7", "16"}
    ds = gw.simulate(sensors=(7, 16), t_end=1e-3)
    for k in ("7", "16"):
        want = gw.analysis.wave_metrics(ds, int(k))
        assert got["sensors"][k]["psw_tof_s"] == pytest.approx(want["psw_tof_s"], rel=1e-9)
    assert got["sensors"]["16"]["incident_time_s"] > got["sensors"]["7"]["incident_time_s"]


# ------------------------------------------------------------------------------------------------
# run files, --dump-config, user materials


def test_dump_config_fed_back_gives_the_same_run(tmp_path):
    args = ["--wall", "ptfe", "--velocity", "0.3m/s", "--t-end", "0.9ms", "--sensor", "5"]
    res = runner.invoke(app, ["simulate", *args, "--dump-config"])
    assert res.exit_code == 0, res.stderr
    text = res.stdout
    for key in DEFAULTS:  # every option spelled out (unset ones as comments)
        assert f"{key} = " in text, key
    f = tmp_path / "run.toml"
    f.write_text(text)
    a, b = _json(["simulate", *args]), _json(["simulate", str(f)])
    for key in a:
        if key != "wall_time_s":
            assert a[key] == b[key], key
    # command-line options override the file's (an impact or a medium replaces the file's)
    c = _json(["simulate", str(f), "--velocity", "0.4"])
    assert c["incident_peak_N"] > a["incident_peak_N"]
    f.write_text(runner.invoke(app, ["simulate", "--dump-config"]).stdout)  # drop_height = 0.01
    d = _json(["simulate", str(f), "--velocity", "0.3", "--wall", "ptfe", "--t-end", "0.9ms",
               "--sensor", "5"])
    assert d["psw_tof_s"] == a["psw_tof_s"]


def test_run_file_with_a_base_table_and_user_material(tmp_path):
    f = tmp_path / "run.toml"
    f.write_text('[materials.my_polymer]\ndensity = 1300\nyoungs_modulus = "3GPa"\n'
                 'poisson_ratio = 0.36\nwall_damping = 10.0\n'
                 '[base]\nwall = "my_polymer"\nt_end = "0.9ms"\n')
    table, materials = read_run_file(f)
    run = build_run(table, materials)
    assert run.medium.material.youngs_modulus == 3e9 and run.medium.damping is None
    got = _json(["simulate", str(f)])
    mat = gw.Material("my_polymer", 1300, 3e9, 0.36, wall_damping=10.0)
    want = summary(gw.simulate(medium=gw.Wall(mat), t_end=0.9e-3))
    assert got["psw_tof_s"] == pytest.approx(want["psw_tof_s"], rel=1e-12)
    listed = runner.invoke(app, ["materials", "--file", str(f)]).stdout
    assert "my_polymer" in listed and "ptfe" in listed


def test_user_material_from_restitution_is_calibrated_by_eq16(tmp_path):
    f = tmp_path / "run.toml"
    f.write_text('wall = "mine"\n[materials.mine]\ndensity = 2151\nyoungs_modulus = 1.53e9\n'
                 'poisson_ratio = 0.46\nrestitution = 0.602\nrestitution_speed = 0.443\n')
    table, materials = read_run_file(f)
    gamma = materials["mine"].wall_damping
    want = calibration.wall_damping_from_restitution("ptfe", restitution=0.602, speed=0.443)
    assert gamma == pytest.approx(want, rel=1e-9)


def test_user_materials_in_a_sweep_file(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[materials.soft]\ndensity = 1200\nyoungs_modulus = "2GPa"\npoisson_ratio = 0.4\n'
                 '[base]\nt_end = "0.9ms"\n[axes]\n"medium.material" = ["steel_440c", "soft"]\n')
    out = tmp_path / "s.zarr"
    res = runner.invoke(app, ["sweep", str(f), "--out", str(out), "--no-progress", "--workers", "1"])
    assert res.exit_code == 0, res.stderr
    from granwave.study.sweep import open_sweep

    ds = open_sweep(out)
    assert not ds.failed.any()
    soft = gw.Material("soft", 1200, 2e9, 0.4)
    want = summary(gw.simulate(medium=gw.Wall(soft), t_end=0.9e-3, record="sensors"))
    assert float(ds.psw_tof_s.sel(medium_material="soft")) == pytest.approx(want["psw_tof_s"],
                                                                            rel=1e-9)


# ------------------------------------------------------------------------------------------------
# typed sweep parameters


def test_sweep_parameters_set_typed_values_on_the_models():
    from granwave.config import paths as P

    base = build_run({"layers": "steel_440c:6.35mm,ptfe:25.4mm", "t_end": T})
    run = P.apply(base, {"medium.layers[1].length": 0.0127, "medium.youngs_modulus": 5e9,
                         "striker.velocity": 0.3, "t_end": 1e-3})
    assert run.medium.layers[1].length == 0.0127
    assert run.medium.layers[0].material.youngs_modulus == 5e9
    assert run.striker.velocity == 0.3 and run.options.t_end == 1e-3
    assert base.medium.layers[1].length == 0.0254  # the base run is untouched
    p = P.parameter("medium.layers[1].length")
    assert (p.unit, p.kind) == ("m", "float")
    zero = P.apply(build_run({}), {"chain.beads": 0})
    assert zero.chain.n_beads == 0 and prepare_run(zero.chain, zero.medium, zero.striker,
                                                   zero.options).sensors == ()


# ------------------------------------------------------------------------------------------------
# command-line habits


def test_version_and_short_help():
    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0 and res.stdout.startswith("granwave ")
    for cmd in (["-h"], ["simulate", "-h"], ["sweep", "-h"], ["calibrate", "damping", "-h"]):
        res = runner.invoke(app, cmd)
        assert res.exit_code == 0 and "Usage" in res.stdout, cmd
    text = runner.invoke(app, ["simulate", "-h"]).stdout
    assert "--bead-radius" in text and "[m; unit suffixes work]" in text  # units survive


def test_text_output_is_readable():
    res = runner.invoke(app, ["simulate", "--t-end", "1ms"])
    assert res.exit_code == 0
    lines = dict(line.split(None, 1) for line in res.stdout.strip().splitlines())
    assert lines["psw_tof_s"].endswith(" µs") and lines["incident_peak_N"].endswith(" N")
    assert lines["ssw_ratio"] == "absent"
    # the default record has the sensors and the last bead: a chain-wide extreme says how to get it
    assert lines["max_bead_displacement_m"] == "not recorded (--record all)"
    assert lines["max_last_bead_displacement_m"].endswith(" µm")
    res = runner.invoke(app, ["simulate", "--t-end", "1ms", "--record", "all"])
    lines = dict(line.split(None, 1) for line in res.stdout.strip().splitlines())
    assert lines["max_bead_displacement_m"].endswith(" µm")


def test_shipped_examples_work_from_any_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = runner.invoke(app, ["examples", "--path", "forces.csv"]).stdout.strip()
    got = _json(["calibrate", "chain-damping", path])
    assert got["chain_damping_kg_per_s"] == pytest.approx(gw.PAPER_CHAIN_DAMPING, rel=0.01)
    from granwave.core.examples import example_path
    from granwave.study.sweep import load_spec

    spec = load_spec(example_path("sweep_modulus.toml"))
    assert spec.n_points == 36 and spec.title
    res = runner.invoke(app, ["examples", "--copy", "mine"])
    assert res.exit_code == 0 and (tmp_path / "mine" / "sweep_modulus.toml").is_file()


# ------------------------------------------------------------------------------------------------
# found by review: each once misbehaved


def test_chain_beads_axis_through_zero_keeps_sensors_and_damping(tmp_path):
    from granwave.config import paths as P

    base = build_run({"beads": 0, "chain_damping": 1.0, "t_end": T})
    grown = P.apply(base, {"chain.beads": 20})
    direct = build_run({"beads": 20, "chain_damping": 1.0, "t_end": T})
    assert grown.options.sensors == direct.options.sensors == (7,)
    assert grown.chain == direct.chain and grown.striker == direct.striker
    f = tmp_path / "s.toml"
    f.write_text('outputs = ["psw_tof_s", "restitution", "wall_contact_time_s"]\n'
                 '[base]\nt_end = "2ms"\n[axes]\n"chain.beads" = [0, 20]\n')
    res = runner.invoke(app, ["sweep", str(f), "--out", str(tmp_path / "s.zarr"), "--workers",
                              "1", "--no-progress"])
    assert res.exit_code == 0, res.stderr
    from granwave.study.sweep import open_sweep

    ds = open_sweep(tmp_path / "s.zarr")
    assert not ds.failed.any()
    assert float(ds.restitution.sel(chain_beads=0)) == pytest.approx(0.8195, abs=2e-4)
    assert np.isnan(float(ds.restitution.sel(chain_beads=20)))
    assert float(ds.psw_tof_s.sel(chain_beads=20)) > 0


def test_all_bead_metrics_need_every_bead():
    s = summary(gw.simulate(record="sensors"))
    assert s["max_bead_displacement_m"] is None and s["max_bead_rebound_m"] is None
    assert s["max_last_bead_displacement_m"] == pytest.approx(
        summary(gw.simulate())["max_last_bead_displacement_m"], rel=1e-12)
    assert "max_bead_displacement_m" not in SCALAR_METRICS  # sweeps record the sensors only


@pytest.mark.parametrize("args", [["--initial", "touching", "--velocity", "1e-9"],
                                  ["--velocity", "1e-9"], ["--t-end", "1e-6"]])
def test_no_wave_from_gravity_alone(args):
    res = runner.invoke(app, ["simulate", *args, "--json"])
    assert res.exit_code == 2 and "no solitary wave" in res.stderr


@pytest.mark.parametrize("force", [20.0, 100.0])
def test_precompressed_chains_keep_their_waves(force):
    """A precompression larger than the wave is no reason to refuse it; the PSW is the reflection,
    not a ripple of the dispersive tail (which comes before a reflection can)."""
    ds = gw.simulate(precompression=force)
    s = summary(ds)
    f = ds.sensor_force.sel(sensor=7).values
    t = ds.time.values
    k = np.searchsorted(t, s["psw_time_s"])
    assert f[k - 5 : k + 6].max() == pytest.approx(s["psw_peak_N"], rel=1e-3)
    # the reflection comes after the wave's round trip to the wall: ~ (2 x 13 / 7) x t_incident
    assert s["psw_tof_s"] > (13 / 7) * s["incident_time_s"]
    assert s["incident_peak_N"] > force + 10


def test_wall_contact_time_is_continuous_in_the_modulus():
    w = gw.Wall("ptfe")
    times = [summary(gw.simulate(medium=w.with_contact_modulus(e), record="sensors"))
             ["wall_contact_time_s"] for e in (2.0e9, 2.25e9, 2.5e9, 2.75e9)]
    assert max(abs(a - b) / a for a, b in zip(times, times[1:], strict=False)) < 0.05, times


def test_dump_config_round_trips_no_damping_and_a_single_ball(tmp_path):
    for args in (["--no-damping"], ["--beads", "0", "--t-end", "2ms"]):
        text = runner.invoke(app, ["simulate", *args, "--dump-config"]).stdout
        f = tmp_path / "d.toml"
        f.write_text(text)
        a, b = _json(["simulate", *args]), _json(["simulate", str(f)])
        assert {k: v for k, v in a.items() if k != "wall_time_s"} == \
            {k: v for k, v in b.items() if k != "wall_time_s"}, args


def test_command_line_overrides_a_dumped_file(tmp_path):
    f = tmp_path / "rod.toml"
    f.write_text(runner.invoke(app, ["simulate", "--rod", "steel_440c", "--length", "0.1",
                                     "--dump-config"]).stdout)
    d = tmp_path / "default.toml"
    d.write_text(runner.invoke(app, ["simulate", "--dump-config"]).stdout)
    for args in ([str(d), "--no-damping"], [str(d), "--beads", "0"], [str(f), "--wall", "ptfe"],
                 [str(f), "--layers", "ptfe:1cm"]):
        res = runner.invoke(app, ["simulate", *args, "--t-end", "1ms", "--json"])
        assert res.exit_code == 0, (args, res.stderr)


def test_sweep_refuses_a_base_modulus_with_a_material_axis():
    from granwave.study.sweep import SweepSpec

    with pytest.raises(ValueError, match="base.wall_modulus overrides the modulus"):
        SweepSpec.from_dict({"base": {"wall": "ptfe", "wall_modulus": "2GPa"},
                             "axes": {"wall": ["ptfe", "nylon"]}})
    with pytest.raises(ValueError, match="no_damping.: not a sweep axis"):
        SweepSpec.from_dict({"base": {}, "axes": {"no_damping": [True, False]}})


def test_layers_axis_on_a_lumped_base():
    from granwave.config import paths as P

    base = build_run({"layers": "steel_440c:6.35mm,ptfe:25.4mm", "lumped_elements": 10})
    run = P.apply(base, {"layers": "ptfe:5mm"})
    assert run.medium.layers[0].length == 5e-3 and len(run.medium.layers) == 1


def test_a_run_without_waves_is_still_written(tmp_path):
    out = tmp_path / "short.nc"
    res = runner.invoke(app, ["simulate", "--t-end", "0.05ms", "--out", str(out)])
    assert res.exit_code == 2 and out.is_file() and "was written" in res.stderr
    assert gw.open_result(out).sizes["time"] > 10


def test_text_output_of_several_sensors_is_readable():
    res = runner.invoke(app, ["simulate", "--sensor", "7", "--sensor", "16", "--t-end", "1ms"])
    assert res.exit_code == 0
    block = res.stdout.split("sensors:")[1]
    assert "psw_tof_s" in block and " µs" in block and "{" not in block


def test_api_takes_a_single_ball_without_sensors():
    ds = gw.simulate(gw.Chain((), ()), gw.Wall("steel_440c"),
                     gw.Striker(material="steel_440c", radius=4.76e-3), t_end=2e-3)
    assert ds.sizes["sensor"] == 0 and summary(ds)["restitution"] > 0.8
    assert gw.RunOptions(sensors=np.int64(7)).sensors == (7,)
    with pytest.raises(gw.InputError, match="summary needs a granwave result"):
        summary(__import__("xarray").Dataset())


@pytest.mark.parametrize("workers", ["1", "2"])
def test_product_sweep_with_axes_out_of_alphabetical_order(tmp_path, workers):
    """Found by review: the workers rebuilt the spec from its sorted JSON, reordering the axes, so
    a product sweep whose axes were not in alphabetical order stored points under the wrong
    coordinates. Every point must equal its own direct run."""
    f = tmp_path / "s.toml"
    f.write_text('outputs = ["incident_peak_N", "psw_tof_s"]\n[base]\nt_end = "0.9ms"\n'
                 '[axes]\n"striker.velocity" = [0.3, 0.443]\n'
                 '"medium.youngs_modulus" = { logspace = [9, 10, 3] }\n')
    out = tmp_path / "s.zarr"
    res = runner.invoke(app, ["sweep", str(f), "--out", str(out), "--no-progress", "--workers",
                              workers])
    assert res.exit_code == 0, res.stderr
    from granwave.study.sweep import open_sweep

    ds = open_sweep(out)
    for v in (0.3, 0.443):
        for e in (1e9, 10**9.5, 1e10):
            want = summary(gw.simulate(medium=gw.Wall("steel_440c").with_contact_modulus(e),
                                       striker=gw.Striker(velocity=v), t_end=0.9e-3,
                                       record="sensors"))
            got = ds.sel(striker_velocity=v).sel(medium_youngs_modulus=e, method="nearest")
            assert float(got.incident_peak_N) == pytest.approx(want["incident_peak_N"], rel=1e-9)
            if want["psw_tof_s"] is None:
                assert np.isnan(float(got.psw_tof_s))
            else:
                assert float(got.psw_tof_s) == pytest.approx(want["psw_tof_s"], rel=1e-9)


def test_integer_linspace_with_repeated_values_is_refused_up_front():
    from granwave.study.sweep import SweepSpec

    with pytest.raises(ValueError, match=r'axes."chain.beads".linspace = \[8, 10, 5\]: repeated'):
        SweepSpec.from_dict({"base": {}, "axes": {"chain.beads": {"linspace": [8, 10, 5]}}})


def test_review_two_findings(tmp_path):
    o = gw.RunOptions()
    assert o.replace(gravity=True).gravity == gw.STANDARD_GRAVITY
    assert o.replace(gravity=1).gravity == 1.0  # (not the cached True)
    with pytest.raises(gw.InputError):
        o.replace(clip=True), o.replace(clip=1)
    # a record that ends inside the wall pulse has no contact time
    assert summary(gw.simulate(t_end=0.32e-3))["wall_contact_time_s"] is None
    # a run without sensors (recording every bead: sensors=() alone is refused): its own metrics
    s = summary(gw.simulate(medium=gw.Rod("steel_440c", 0.1, 9.525e-3), sensors=(), record="all"))
    assert s["wall_contact_time_s"] > 0 and "psw_tof_s" not in s
    # sweep-export: one-line errors
    res = runner.invoke(app, ["sweep-export", str(tmp_path), str(tmp_path / "x.nc")])
    assert res.exit_code == 2 and "not a sweep store" in res.stderr
    # theory says what it ignores (gravity and the precompression load the contacts: the onset of
    # plasticity uses them, issue 22)
    res = runner.invoke(app, ["theory", "--t-end", "2ms", "--json"])
    assert res.exit_code == 0 and "t_end (ignored)" in res.stderr
    loaded = runner.invoke(app, ["theory", "--wall", "ptfe", "--precompression", "5N", "--json"])
    assert loaded.exit_code == 0 and loaded.stderr == ""
    plain = _json(["theory", "--wall", "ptfe"])
    assert json.loads(loaded.stdout)["yield_onset_static_ratio"] > plain["yield_onset_static_ratio"] > 1
    # calibrate takes units like simulate
    a = _json(["calibrate", "restitution", "--material", "ptfe", "--damping", "16.51kg/s"])
    b = _json(["calibrate", "restitution", "--material", "ptfe", "--damping", "16.51"])
    assert a["restitution"] == b["restitution"]
    c = _json(["calibrate", "restitution", "--material", "ptfe", "--damping", "16.51",
               "--no-gravity"])
    assert c["restitution"] != a["restitution"]
