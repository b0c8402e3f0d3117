"""Edge cases found in review: each once returned garbage, an unclear error, or nothing at all."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

import granwave as gw
from granwave.present.cli import app

runner = CliRunner()


@pytest.mark.parametrize(("t_end", "dt"), [(1e-5, 1e-6), (1.5e-3, 3e-8), (3e-4, 1e-7)])
def test_round_user_steps_reach_t_end(t_end, dt):
    ds = gw.simulate(t_end=t_end, dt=dt, record="sensors")
    assert ds.time.values[-1] == t_end
    assert np.all(np.isfinite(ds.sensor_force.values))


def test_record_always_ends_at_t_end():
    ds = gw.simulate(t_end=1e-4, output_interval=3e-5)
    np.testing.assert_allclose(ds.time.values, [0, 3e-5, 6e-5, 9e-5, 1e-4])


def test_three_layer_stack_runs_and_matches_its_lumped_twin():
    layers = (gw.Layer("steel_440c", 6.35e-3, 9.525e-3), gw.Layer("ptfe", 25.4e-3, 9.525e-3),
              gw.Layer("steel_440c", 3e-3, 9.525e-3))
    kw = {"t_end": 8e-4, "record": "sensors", "dt": 1e-8}
    exact = gw.simulate(medium=gw.LayeredStack(layers), **kw)
    lumped = gw.simulate(medium=gw.LumpedStack(layers, 40), **{**kw, "dt": 5e-9})
    f, g = exact.sensor_force.values, lumped.sensor_force.values
    assert np.max(np.abs(f - g)) / f.max() < 2e-3


def test_strong_dashpots_get_a_step_that_resolves_them():
    ds = gw.simulate(gw.Chain.uniform(20, damping=1e4), t_end=5e-4)
    assert ds.attrs["energy_balance_error"] < 1e-3
    with pytest.raises(ValueError, match="dashpot time"):
        gw.simulate(gw.Chain.uniform(20, damping=1e4), dt=2e-7)


def test_single_ball_from_the_command_line_reports_restitution():
    res = runner.invoke(app, ["simulate", "--beads", "0", "--wall", "steel_440c", "--no-gravity",
                              "--no-damping", "--t-end", "2e-4", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["restitution"] == pytest.approx(1.0, abs=1e-3)


def test_record_too_short_for_the_incident_wave_is_an_error():
    ds = gw.simulate(t_end=1e-4)
    with pytest.raises(ValueError, match="lengthen t_end"):
        gw.analysis.detect_waves(ds)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"gravity": -9.8}, "gravity must be"), ({"sensors": (7.5,)}, "integers"),
     ({"precompression": "x"}, "precompression"),
     ({"chain": gw.Chain((), ()), "sensors": (), "precompression": 1.0,
       "striker": gw.Striker(material="steel_440c", radius=4.76e-3)}, "at least one bead")],
)
def test_invalid_options_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gw.simulate(**kwargs)


def test_numpy_bool_gravity_is_standard_gravity():
    ds = gw.simulate(gravity=np.bool_(True), t_end=1e-5)
    assert json.loads(ds.attrs["config"])["gravity_m_per_s2"] == pytest.approx(gw.STANDARD_GRAVITY)


def test_options_that_do_not_apply_are_refused():
    res = runner.invoke(app, ["simulate", "--length", "1m"])
    assert res.exit_code != 0 and "only for a rod or layers" in res.output
    with pytest.raises(ValueError, match="no-damping law"):
        gw.Dissipation(50.0)
