"""Result datasets, netCDF round trip, analysis, command line and examples."""

import json
import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

import granwave as gw
from granwave.metrics.waves import detect_waves, summary
from granwave.present.cli import app

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


@pytest.fixture(scope="module")
def steel():
    return gw.simulate(record="all")


@pytest.fixture(scope="module")
def ptfe():
    return gw.simulate(medium=gw.Wall("ptfe"))


def test_dataset_has_units_long_names_and_provenance(steel):
    for name, var in {**steel.data_vars, **steel.coords}.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name
    assert steel.attrs["granwave_version"] == gw.__version__
    assert "Phys. Rev. E 83" in steel.attrs["citation"]
    cfg = json.loads(steel.attrs["config"])
    assert cfg["chain"]["materials"] == ["steel_440c"] * 20 and cfg["sensors"] == [7]
    assert steel.sizes["bead"] == 21 and steel.sizes["contact"] == 21


@pytest.mark.parametrize("record", ["sensors", "all"])
def test_fast_dataset_assembly_is_the_constructors(record, monkeypatch):
    """results.assemble_dataset hands xarray's internal assembly what its constructor would make:
    the same Dataset (variables, coordinates, indexes, attributes), both records."""
    import granwave.results as R

    fast = gw.simulate(t_end=2e-4, record=record)
    monkeypatch.setattr(R, "FAST_DATASET", False)
    slow = gw.simulate(t_end=2e-4, record=record)
    for ds in (fast, slow):
        ds.attrs.pop("wall_time_s")
    xr.testing.assert_identical(fast, slow)
    assert set(fast.xindexes) == set(slow.xindexes) == {"time", "bead", "contact", "sensor"}
    assert float(fast.sel(time=1e-4, method="nearest").time) == pytest.approx(1e-4)
    # runs share the cached index values, not the index objects: renaming one's leaves the next's
    fast.get_index("time").name = "renamed"
    again = gw.simulate(t_end=2e-4, record=record)
    assert again.get_index("time").name == "time"
    assert again.sel(time=slice(0, 1e-5)).sizes["time"] == 21
    with pytest.raises(ValueError, match="size"):
        R.assemble_dataset({"x": xr.Variable(("time",), np.zeros(3))},
                           {"time": xr.Variable(("time",), np.arange(4.0))}, {})


def test_default_record_is_the_sensors_the_last_bead_and_the_medium():
    """record="sensors" (default): striker, sensors and last bead, their contacts and the wall's,
    velocities; no energy histories (record="all"), the energy balance still checked; the same
    sensor force as the whole record to rounding."""
    ds = gw.simulate(sensors=(7, 12))
    assert list(ds.bead.values) == [0, 7, 12, 20]
    assert list(ds.contact.values) == [7, 8, 12, 13, 21]
    assert not any(v.startswith("energy_") for v in ds.data_vars)
    assert 0 < ds.attrs["energy_balance_error"] < 1e-4
    full = gw.simulate(sensors=(7, 12), record="all")
    np.testing.assert_allclose(ds.sensor_force.values, full.sensor_force.values, rtol=0,
                               atol=1e-12 * float(full.sensor_force.max()))
    np.testing.assert_allclose(ds.velocity.values, full.velocity.sel(bead=[0, 7, 12, 20]).values,
                               rtol=0, atol=1e-15)


@pytest.mark.parametrize("medium", ["steel_440c", "ptfe"])
def test_rk4_energies_on_the_grid_match_the_recorded_states(medium):
    """rk4 samples the energies as Hermite interpolants of their step-end values and rates (m v a,
    elastic force x overlap rate, -f v); at the samples they must equal the energies of the
    recorded (interpolated) displacements and velocities, which come from other interpolants:
    both within the scheme's error. At accuracy 1e-6 measured 5e-8..7e-7 of the impact energy
    (6e-6..3e-5 at 1e-4); a wrong or missing rate leaves an error of the order of h / (contact
    time) ~ 1e-2."""
    from granwave.solver.simulate import prepare_run

    kw = dict(medium=gw.Wall(medium), t_end=6e-4, accuracy=1e-6, method="rk4", record="all")
    ds = gw.simulate(**kw)
    asm = prepare_run(**kw).asm
    u, v = ds.displacement.values + asm.u0, ds.velocity.values  # (u from the touching state)
    kin = 0.5 * (asm.mass * v**2).sum(axis=1)
    d = np.maximum(u[:, :-1] - u[:, 1:], 0.0)
    pot = 0.4 * (asm.lk[1:-1] * d**2.5).sum(axis=1) + 0.4 * asm.tk * np.maximum(u[:, -1], 0) ** 2.5
    grav = -(asm.fext * u).sum(axis=1)
    scale = ds.attrs["impact_energy_J"]
    for name, mine in (("energy_kinetic", kin), ("energy_contact", pot), ("energy_gravity", grav)):
        err = np.max(np.abs(ds[name].values - mine)) / scale
        assert err < 5e-6, (name, err)


def test_netcdf_round_trip(steel, tmp_path):
    path = gw.save(steel, tmp_path / "run.nc")
    back = gw.open_result(path)
    xr.testing.assert_allclose(back, steel)
    assert back.attrs["config"] == steel.attrs["config"]


def test_sensor_force_is_mean_of_the_two_contacts(steel):
    f = steel.contact_force
    expected = 0.5 * (f.sel(contact=7) + f.sel(contact=8))
    np.testing.assert_allclose(steel.sensor_force.sel(sensor=7), expected)


def test_steel_wall_has_psw_and_no_ssw_ptfe_has_both(steel, ptfe):
    d = detect_waves(steel)
    assert d.psw is not None and d.ssw is None
    p = detect_waves(ptfe)
    assert p.psw is not None and p.ssw is not None
    # soft wall: later and weaker primary reflection (Sec. V.A)
    assert p.psw_time_of_flight > d.psw_time_of_flight
    assert p.psw_amplitude_ratio < d.psw_amplitude_ratio
    assert p.ssw.time > p.psw.time


def test_detection_on_synthetic_pulses():
    """Gaussian pulses of known times and heights are found; a 2 % ripple is not an SSW."""
    t = np.arange(0, 1.5e-3, 5e-7)

    def g(t0, a, w=12e-6):
        return a * np.exp(-0.5 * ((t - t0) / w) ** 2)

    f = g(1.2e-4, 40.0) + g(6.0e-4, 20.0) + g(7.5e-4, 0.8)
    ds = xr.Dataset({"sensor_force": (("time", "sensor"), f[:, None])},
                    coords={"time": t, "sensor": [7]})
    d = detect_waves(ds)
    assert d.incident.time == pytest.approx(1.2e-4, abs=1e-8)
    assert d.psw_time_of_flight == pytest.approx(4.8e-4, abs=1e-8)
    assert d.psw_amplitude_ratio == pytest.approx(0.5, rel=1e-3)
    assert d.ssw is None
    f2 = f + g(7.5e-4, 8.0)
    ds2 = ds.assign(sensor_force=(("time", "sensor"), f2[:, None]))
    assert detect_waves(ds2).ssw_amplitude_ratio == pytest.approx(8.8 / 40, rel=1e-2)


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ValueError, match="sensor 21 out of range"):
        gw.simulate(sensors=(21,))
    with pytest.raises(ValueError, match="t_end must be > 0"):
        gw.simulate(t_end=0.0)
    with pytest.raises(ValueError, match="chain.radius must be > 0 m"):
        gw.simulate(gw.Chain.uniform(3, radius=-1.0))
    with pytest.raises(ValueError, match="poisson_ratio"):
        gw.Material("x", 1000.0, 1e9, 0.6)
    with pytest.raises(gw.UnknownMaterialError, match="unknown material"):
        gw.simulate(medium=gw.Wall("unobtainium"))


def test_diverging_run_fails_loudly():
    with pytest.raises(gw.SimulationError, match="omega\\*dt|non-finite|overlap|energy balance"):
        gw.simulate(dt=2e-5, t_end=1e-3)


JSON_KEYS = {"incident_peak_N", "incident_time_s", "psw_tof_s", "psw_ratio", "ssw_tof_s",
             "ssw_ratio", "wall_contact_time_s", "max_wall_penetration_m",
             "max_bead_displacement_m", "max_medium_displacement_m", "energy_balance_error",
             "dt_s", "steps", "wall_time_s"}


def test_cli_simulate_json(tmp_path):
    out = tmp_path / "r.nc"
    res = runner.invoke(app, ["simulate", "--wall", "ptfe", "--t-end", "1.5ms", "--json",
                              "--out", str(out), "--plot", str(tmp_path / "f.png")])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert JSON_KEYS <= set(data)
    assert data["ssw_tof_s"] is not None and data["psw_ratio"] < 0.5
    assert out.exists() and (tmp_path / "f.png").stat().st_size > 10_000


def test_cli_layers_and_modulus_override():
    res = runner.invoke(app, ["simulate", "--layers", "steel_440c:6.35mm,ptfe:25.4e-3",
                              "--radius", "9.525mm", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["max_medium_displacement_m"] > 0
    soft = json.loads(runner.invoke(app, ["simulate", "--wall-modulus", "5e9", "--json"]).stdout)
    hard = json.loads(runner.invoke(app, ["simulate", "--json"]).stdout)
    assert soft["psw_tof_s"] > hard["psw_tof_s"]


@pytest.mark.parametrize(
    ("args", "message"),
    [(["--wall", "ptfee"], "unknown material"), (["--sensor", "0"], "sensor must be an integer >= 1"),
     (["--t-end", "-1"], "t_end must be > 0"), (["--rod", "steel_440c"], "--length"),
     (["--bead-radius", "-2mm"], "bead_radius must be > 0 m")],
)
def test_cli_errors_are_one_line_without_traceback(args, message):
    proc = subprocess.run([sys.executable, "-m", "granwave.present.cli", "simulate", *args],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in proc.stderr


def test_cli_materials_lists_all():
    res = runner.invoke(app, ["materials"])
    assert res.exit_code == 0
    for name in ("steel_440c", "copper", "brass_360", "aluminum_6061", "nylon", "acrylic",
                 "polycarbonate", "ptfe"):
        assert name in res.stdout


def test_summary_keys(steel):
    assert JSON_KEYS <= set(summary(steel))


def test_example_script_runs(tmp_path):
    mod = runpy.run_path(str(ROOT / "examples" / "paper_walls.py"))
    results = mod["main"](["--out", str(tmp_path)])
    assert results["ptfe"]["ssw_tof_s"] is not None
    assert (tmp_path / "steel_440c.png").exists() and (tmp_path / "ptfe.nc").exists()
