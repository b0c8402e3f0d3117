"""Sensor kinds: velocity, m*a and base force against independent computations; detection, CLI,
run files, sweeps and measured traces of each kind."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

import granwave as gw
from granwave.core.errors import InputError
from granwave.metrics.waves import summary
from granwave.model.media import Layer
from granwave.present.cli import app
from granwave.results.sensors import base_force, dalembert_base_force, signal
from granwave.solver.simulate import prepare_run

runner = CliRunner()
R_ROD = 9.5e-3


@pytest.fixture(scope="module")
def walls():
    """The paper's chain on steel and on PTFE (1.5 ms: the PSW and SSW within the record)."""
    return {w: gw.simulate(medium=gw.Wall(w), t_end=1.5e-3, record="sensors")
            for w in ("steel_440c", "ptfe")}


@pytest.fixture(scope="module")
def rod():
    return gw.Rod("steel_440c", length=0.05, radius=R_ROD)


# ------------------------------------------------------------------------------------- signals


def test_acceleration_is_the_derivative_of_the_recorded_velocity():
    ds = gw.simulate(t_end=0.4e-3, output_interval=0.1e-6, sensors=(1, 7), precompression=2.0,
                     sensor_kind="acceleration")
    a = ds.sensor_signal.values
    assert ds.sensor_signal.attrs["units"] == "m/s^2" and ds.attrs["sensor_kind"] == "acceleration"
    t = ds.time.values
    for i, k in enumerate((1, 7)):
        m = 4.0 / 3.0 * np.pi * 4.76e-3**3 * gw.get_material("steel_440c").density
        assert ds.attrs["sensor_mass_kg"][i] == pytest.approx(m, rel=1e-12)
        fd = np.gradient(ds.velocity.sel(bead=k).values, t)
        peak = np.abs(a[:, i]).max()
        assert np.abs(fd - a[:, i]).max() < 2e-3 * peak, k
        # at rest under gravity and the precompression the net force is zero (exactly: its
        # round-off is dropped), but for the dashpot of the striker's contact on bead 1,
        # gamma_c v_impact at zero overlap
        want = gw.PAPER_CHAIN_DAMPING * ds.attrs["impact_velocity_m_per_s"] / m if k == 1 else 0.0
        assert abs(a[0, i] - want) < 1e-9 * peak, k
        if k == 7:
            assert a[0, i] == 0.0


def test_velocity_signal_is_the_recorded_bead_velocity(walls):
    ds = walls["steel_440c"]
    v = signal(ds, "velocity")
    assert v.attrs["units"] == "m/s"
    np.testing.assert_array_equal(v.sel(sensor=7).values, ds.velocity.sel(bead=7).values)
    np.testing.assert_array_equal(signal(ds, "force").values, ds.sensor_force.values)


def test_wall_base_force_is_the_contact_force_and_starts_at_the_chain_weight(walls):
    ds = walls["ptfe"]
    fb = signal(ds, "base-force")
    np.testing.assert_array_equal(fb.sel(sensor=7).values, ds.medium_force.values)
    m = 4.0 / 3.0 * np.pi * 4.76e-3**3 * gw.get_material("steel_440c").density
    assert fb.values[0, 0] == pytest.approx(20 * m * gw.STANDARD_GRAVITY, rel=1e-9)


def test_rod_base_force_matches_its_lumped_twin_and_the_static_load(rod):
    ds = gw.simulate(medium=rod, t_end=1e-3, record="sensors", sensor_kind="base-force")
    fb = ds.sensor_signal.sel(sensor=7).values
    p0 = ds.attrs["static_medium_load_N"]
    m = 4.0 / 3.0 * np.pi * 4.76e-3**3 * gw.get_material("steel_440c").density
    assert p0 == pytest.approx(20 * m * gw.STANDARD_GRAVITY, rel=1e-12)
    # d'Alembert with a fixed end: F_base(t) + F_base(t - 2 tau) = 2 P(t - tau) at all times
    t = ds.time.values
    p = ds.medium_force.values
    tau = 0.05 / gw.get_material("steel_440c").bar_wave_speed
    lhs = fb + np.interp(t - 2 * tau, t, fb, left=p0)
    rhs = 2 * np.interp(t - tau, t, p, left=p0)
    assert np.abs(lhs - rhs).max() < 1e-3 * np.abs(fb - p0).max()
    # and the static load (the chain's weight) until the top's first change has crossed the rod
    # (the top's deviation below 1e-9 p0 before ``first``: at most twice that at the base)
    first = t[np.argmax(np.abs(p - p0) > 1e-9 * p0)]
    assert np.abs(fb[t < first + tau - 1e-6] - p0).max() < 2.5e-9 * p0
    twin = gw.simulate(medium=gw.LumpedStack.from_medium(rod, 300), t_end=1e-3, record="sensors")
    fl = base_force(twin)
    assert np.abs(fl - fb).max() < 1e-3 * np.abs(fb - p0).max()


def test_lumped_base_force_is_the_kernels_last_spring_force(rod):
    lump = gw.LumpedStack.from_medium(rod, 60)
    prep = prepare_run(medium=lump, t_end=0.6e-3, record="sensors")
    last = prep.asm.n_bodies  # the terminal link: the last spring, to the base
    prep = dataclasses.replace(prep, rec_links=np.append(prep.rec_links, last))
    kernel = prep.method.integrate(prep).f[:, -1]
    ds = gw.simulate(medium=lump, t_end=0.6e-3, record="sensors")
    got = base_force(ds)
    assert kernel[0] == pytest.approx(got[0], rel=1e-12)
    assert np.abs(kernel - got).max() < 1e-3 * np.abs(kernel - kernel[0]).max()


@pytest.mark.parametrize("base", ["fixed", "absorbing"])
def test_layered_base_force_matches_the_lumped_twin(base):
    """The paper's composite (4 mm of steel, PTFE, brass): the lumped twin converges on the
    d'Alembert base force (second order in its element length)."""
    layers = (Layer("steel_440c", 4e-3, R_ROD), Layer("ptfe", 4e-3, R_ROD),
              Layer("brass", 4e-3, R_ROD))
    stack = gw.LayeredStack(layers, base=base)
    ds = gw.simulate(medium=stack, t_end=0.5e-3, record="sensors")
    fb = base_force(ds)
    scale = np.abs(fb - fb[0]).max()

    def error(ne):
        twin = gw.simulate(medium=gw.LumpedStack.from_medium(stack, ne), t_end=0.5e-3,
                           record="sensors")
        return np.abs(base_force(twin) - fb).max() / scale

    if base == "absorbing":
        assert error(40) < 1.5e-3
    else:
        coarse, fine = error(40), error(80)
        assert fine < 2.5e-3 and coarse > 1.6 * fine


def test_dalembert_base_force_of_a_step_is_the_textbook_square_wave():
    """A force step dP on a fixed rod: 2 dP at the base for tau < t < 3 tau, 0 until 5 tau...;
    on an absorbing base under a second layer the first arrival carries 2 Z2 / (Z1 + Z2) dP."""
    t = np.linspace(0.0, 100e-6, 2001)
    p0, dp, tau = 1.0, 10.0, 10.3e-6
    p = np.full(t.size, p0 + dp)
    p[0] = p0
    fb = dalembert_base_force(t, p, p0, [1e4], [tau], True)
    phase = ((t - tau) / (2 * tau)) % 2
    clear = (t > tau) & (np.abs(phase - np.round(phase)) > 0.05)  # away from the jumps
    want = np.where(phase < 1, p0 + 2 * dp, p0 - 0 * dp)
    np.testing.assert_allclose(fb[clear], want[clear], atol=1e-9 * dp)
    z1, z2, tau2 = 1e4, 3e3, 4.1e-6
    fb = dalembert_base_force(t, p, p0, [z1, z2], [tau, tau2], False)
    window = (t > tau + tau2 + 1e-6) & (t < 3 * tau + tau2 - 1e-6)
    np.testing.assert_allclose(fb[window], p0 + 2 * z2 / (z1 + z2) * dp, rtol=1e-9)


# ----------------------------------------------------------------------------------- detection


@pytest.mark.parametrize("wall", ["steel_440c", "ptfe"])
def test_velocity_time_of_flight_and_ratio_against_the_force(walls, wall):
    """The bead's velocity peaks with the mean force on it (both centred on the wave), so the
    TOFs agree; in a solitary wave v_max ~ F_max^(5/6) (Nesterenko), so the ratios do too."""
    ds = walls[wall]
    f, v = summary(ds, sensor_kind="force"), summary(ds, sensor_kind="velocity")
    assert v["sensor_kind"] == "velocity" and v["sensor_unit"] == "m/s"
    assert abs(v["psw_tof_s"] - f["psw_tof_s"]) < 1e-6
    assert v["psw_ratio"] == pytest.approx(f["psw_ratio"] ** (5 / 6), rel=0.03)
    assert v["psw_peak_m_per_s"] > 0 and "psw_peak_N" not in v  # (the speed toward the striker)
    vel = ds.velocity.sel(bead=7).values
    assert -vel.min() == pytest.approx(v["psw_peak_m_per_s"], rel=1e-3)
    if wall == "ptfe":  # the SSW too
        assert abs(v["ssw_tof_s"] - f["ssw_tof_s"]) < 1.5e-6
        assert v["ssw_ratio"] == pytest.approx(f["ssw_ratio"] ** (5 / 6), rel=0.05)
    a = summary(ds, sensor_kind="acceleration")  # (the fronts of the pulses, a few us earlier)
    assert abs(a["psw_tof_s"] - f["psw_tof_s"]) < 3e-6
    assert a["incident_time_s"] < f["incident_time_s"]


@pytest.mark.parametrize("kw", [{"precompression": 10.0}, {"initial": "touching"},
                                {"gravity": 0.0}], ids=["precompressed", "touching", "no-gravity"])
def test_velocity_and_acceleration_detection_is_robust(kw):
    """A precompressed chain's oscillating tail (amplified in m a), a settling chain, no gravity:
    the reflected wave is still the PSW of the force, a few us off at most."""
    ds = gw.simulate(medium=gw.Wall("ptfe"), t_end=1.5e-3, record="sensors", **kw)
    f = summary(ds, sensor_kind="force")["psw_tof_s"]
    assert abs(summary(ds, sensor_kind="velocity")["psw_tof_s"] - f) < 2.5e-6
    assert abs(summary(ds, sensor_kind="acceleration")["psw_tof_s"] - f) < 5e-6


def test_the_runs_kind_is_the_default_and_a_saved_result_keeps_it(tmp_path):
    ds = gw.simulate(medium=gw.Wall("ptfe"), t_end=1.2e-3, record="sensors", sensor_kind="velocity")
    assert ds.sensor_signal.attrs["sensor_kind"] == "velocity"
    assert summary(ds)["psw_tof_s"] == summary(ds, sensor_kind="velocity")["psw_tof_s"]
    back = gw.open_result(gw.save(ds, tmp_path / "v.nc"))
    assert back.attrs["sensor_kind"] == "velocity"
    assert summary(back)["psw_ratio"] == pytest.approx(summary(ds)["psw_ratio"], rel=1e-12)
    assert summary(ds, sensor_kind="force")["psw_ratio"] != summary(ds)["psw_ratio"]


def test_base_force_detection_reads_the_transmitted_pulses(walls):
    ds = walls["ptfe"]
    b = summary(ds, sensor_kind="base-force")
    f = ds.medium_force.values
    assert b["incident_peak_N"] == pytest.approx(f.max(), rel=1e-3)
    assert b["incident_time_s"] > summary(ds)["incident_time_s"]  # after passing the sensor
    assert b["psw_tof_s"] is not None and b["psw_ratio"] < 1


def test_bad_sensor_kind_names_the_field_and_the_allowed_values():
    for call in (lambda: gw.RunOptions(sensor_kind="laser"),
                 lambda: gw.simulate(t_end=1e-4, sensor_kind="laser")):
        with pytest.raises(InputError, match="sensor_kind must be one of force, velocity, "
                                             "acceleration, base-force, got 'laser'"):
            call()
    ds = gw.simulate(t_end=0.3e-3, record="sensors")
    with pytest.raises(InputError, match="sensor_kind must be one of"):
        summary(ds, sensor_kind="speed")


# --------------------------------------------------------------------- front ends and batches


def _json(args):
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.stdout + res.stderr
    return json.loads(res.stdout)


def test_cli_flag_and_run_file_key(tmp_path):
    got = _json(["simulate", "--wall", "ptfe", "--t-end", "1.2ms", "--sensor-kind", "velocity",
                 "--json"])
    want = summary(gw.simulate(medium=gw.Wall("ptfe"), t_end=1.2e-3, sensor_kind="velocity"))
    assert got["sensor_kind"] == "velocity" and got["psw_tof_s"] == pytest.approx(want["psw_tof_s"])
    f = tmp_path / "run.toml"
    f.write_text('wall = "ptfe"\nt_end = "1.2ms"\nsensor_kind = "base-force"\n')
    got = _json(["simulate", str(f), "--json"])
    assert got["sensor_kind"] == "base-force" and got["sensor_unit"] == "N"
    res = runner.invoke(app, ["simulate", "--sensor-kind", "laser"])
    assert res.exit_code != 0 and "sensor_kind must be one of force, velocity" in res.output


def test_sweep_points_of_another_kind_are_measured_on_it():
    from granwave.study.sweep import SweepSpec
    from granwave.study.sweep.run import compute_points

    outs = ["psw_tof_s", "psw_ratio", "incident_peak_m_per_s"]
    spec = SweepSpec.from_dict({"base": {"t_end": 1.2e-3, "wall": "ptfe", "sensor_kind": "velocity"},
                                "axes": {"striker.velocity": [0.3, 0.4]}, "outputs": outs})
    got = compute_points(spec.transport_json, [0, 1])
    for k in (0, 1):
        want = summary(gw.simulate(spec.run(k), record="sensors"))
        assert want["sensor_kind"] == "velocity"
        for name in outs:
            assert got[name][k] == pytest.approx(want[name], rel=1e-12), name
    assert got["incident_peak_m_per_s"][1] < 1.0  # a velocity [m/s], not a force


def test_measured_velocity_traces_give_the_simulations_features():
    from granwave.analysis.features import analyze_traces
    from granwave.study.inverse.synthetic import synthetic_strikes

    run = {"wall": "ptfe", "t_end": "1.2ms", "sensor_kind": "velocity"}
    traces = synthetic_strikes(run, 4, noise=0.002, speed_scatter=0.0, seed=3)
    got = analyze_traces(traces, sensor_kind="velocity")
    assert not got["rejected"] and got["sensor_kind"] == "velocity"
    from granwave.config import build_run

    want = summary(gw.simulate(build_run(run), record="sensors"))
    assert got["mean"]["psw_tof_s"] == pytest.approx(want["psw_tof_s"], abs=0.3e-6)
    assert got["mean"]["psw_ratio"] == pytest.approx(want["psw_ratio"], rel=0.01)
    # read as a force (reflected waves as compressive peaks) the velocity traces give other waves
    wrong = analyze_traces(traces)
    tof = wrong["mean"].get("psw_tof_s")
    assert tof is None or abs(tof - want["psw_tof_s"]) > 5e-6


def test_signal_dataarray_has_units_and_the_kind(walls):
    da = signal(walls["steel_440c"], "acceleration")
    assert isinstance(da, xr.DataArray) and da.dims == ("time", "sensor")
    assert da.attrs == {"units": "m/s^2", "long_name": da.attrs["long_name"], "sensor_kind": "acceleration"}


def test_a_fit_compares_features_of_the_runs_sensor_kind(tmp_path):
    """Velocity traces in a fit of sensor_kind velocity: the data are detected as velocity and
    the forward model's features are the velocity's (not the force's, whose ratio differs)."""
    from granwave.study.inverse.mcmc import batch_metrics, features_of
    from granwave.study.inverse.spec import FitSpec
    from granwave.study.inverse.synthetic import synthetic_strikes, write_strikes

    base = {"wall": "ptfe", "t_end": "1.2ms", "sensor_kind": "velocity"}
    write_strikes(synthetic_strikes(base, 4, noise=0.002, seed=4), tmp_path / "v.csv")
    spec = FitSpec.from_dict({"base": base, "data": {"file": "v.csv"},
                              "unknowns": {"medium.youngs_modulus": {"range": ["0.5GPa", "5GPa"]}}},
                             root=tmp_path)
    data = spec.datasets[0].data
    model = features_of(batch_metrics([spec.dataset_run(0)])[0], data)
    force = summary(gw.simulate(spec.dataset_run(0), record="sensors"), sensor_kind="force")
    assert data.mean["psw_ratio"] == pytest.approx(model["psw_ratio"], rel=0.01)
    assert abs(force["psw_ratio"] - model["psw_ratio"]) > 0.05
    assert data.mean["psw_tof_s"] == pytest.approx(model["psw_tof_s"], abs=1e-6)


def test_analyze_refuses_a_result_file_read_as_another_kind(tmp_path, walls):
    path = gw.save(walls["ptfe"], tmp_path / "r.nc")
    res = runner.invoke(app, ["analyze", str(path), "--sensor-kind", "velocity", "--json"])
    assert res.exit_code != 0 and "read as traces of its sensor_force" in res.output
    res = runner.invoke(app, ["analyze", str(path), "--sensor-kind", "laser"])
    assert res.exit_code != 0 and "--sensor-kind must be one of force, velocity" in res.output


def test_analyze_cli_reads_velocity_traces_and_compares_the_same_kind(tmp_path):
    from granwave.study.inverse.synthetic import synthetic_strikes, write_strikes

    run = {"wall": "ptfe", "t_end": "1.2ms", "sensor_kind": "velocity"}
    write_strikes(synthetic_strikes(run, 3, noise=0.002, speed_scatter=0.0, seed=5),
                  tmp_path / "v.csv")
    f = tmp_path / "run.toml"
    f.write_text('wall = "ptfe"\nt_end = "1.2ms"\n')  # (a force run: compared as velocity)
    got = _json(["analyze", str(tmp_path / "v.csv"), "--sensor-kind", "velocity", "--compare",
                 str(f), "--json"])
    assert got["sensor_kind"] == "velocity" and not got["rejected"]
    assert got["mean"]["psw_ratio"] == pytest.approx(got["simulation"]["psw_ratio"], rel=0.01)


def test_text_output_shows_velocity_peaks_in_m_per_s():
    """The keys carry the kind's unit (JSON and text alike); a force's keep their _N names."""
    from typer.testing import CliRunner

    from granwave.present.cli import app

    res = CliRunner().invoke(app, ["simulate", "--sensor-kind", "velocity", "--wall", "ptfe"])
    assert res.exit_code == 0, res.output
    line = next(ln for ln in res.stdout.splitlines() if ln.startswith("incident_peak"))
    assert line.split()[0] == "incident_peak_m_per_s" and line.endswith("m/s"), line
    force = CliRunner().invoke(app, ["simulate", "--wall", "ptfe"])
    line = next(ln for ln in force.stdout.splitlines() if ln.startswith("incident_peak"))
    assert line.split()[0] == "incident_peak_N" and line.endswith(" N"), line
