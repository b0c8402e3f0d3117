"""Appendix calibration (granwave.analysis.calibration): Eq. (16) restitution and the Eq. (15) fit."""

from __future__ import annotations

import numpy as np
import pytest

import granwave as gw
from granwave.analysis import calibration as cal

V_1CM = gw.Striker().impact_velocity()  # 1 cm drop, 0.443 m/s
BEADS = tuple(range(2, 29, 2))  # the Appendix: sensors at the even beads of a 28-bead chain


# ---------------------------------------------------------------------------------------------
# Eq. (16)
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["ode", "simulate"])
@pytest.mark.parametrize("wall", ["steel_440c", "ptfe"])
def test_restitution_is_one_without_damping_and_gravity(method, wall):
    # Undamped Hertz contact is conservative: the sphere leaves with its impact speed. Any
    # departure from 1 is integration error only (ode: rtol 1e-11; simulate: Verlet with contact
    # events, ~1e-7), far below the 1e-3 asserted here.
    e = cal.restitution_coefficient(wall, 0.0, V_1CM, gravity=False, method=method)
    assert e == pytest.approx(1.0, abs=1e-3)


def test_restitution_decreases_monotonically_with_damping():
    gammas = [0.0, 1.0, 5.0, 10.0, 20.0, 34.05, 60.0, 100.0, 300.0, 1000.0]
    for clip in (True, False):
        e = [cal.restitution_coefficient("steel_440c", g, V_1CM, clip=clip) for g in gammas]
        assert all(a > b or (a == b == 0.0) for a, b in zip(e, e[1:], strict=False)), e
        assert e[0] == pytest.approx(1.0, abs=1e-8)  # gravity alone dissipates nothing


def test_restitution_ode_matches_simulator_kernel():
    # two independent integrations of Eq. (16): scipy DOP853/LSODA vs granwave's Verlet kernel
    for wall, gamma in (("steel_440c", 34.05), ("ptfe", 16.51)):
        for clip in (True, False):
            a = cal.restitution_coefficient(wall, gamma, V_1CM, clip=clip)
            b = cal.restitution_coefficient(wall, gamma, V_1CM, clip=clip, method="simulate")
            assert a == pytest.approx(b, abs=2e-4)


def test_restitution_speed_dependence_is_through_damping_number():
    # e depends on (gamma, V) only through zeta ~ gamma V^(-1/5) (no gravity): scaling V by k and
    # gamma by k^(1/5) leaves it unchanged; a faster impact at fixed gamma loses less
    e1 = cal.restitution_coefficient("nylon", 23.89, 0.3, gravity=False)
    k = 5.0
    e2 = cal.restitution_coefficient("nylon", 23.89 * k**0.2, 0.3 * k, gravity=False)
    assert e1 == pytest.approx(e2, abs=1e-9)
    assert cal.damping_number("nylon", 23.89, 0.3) == pytest.approx(
        cal.damping_number("nylon", 23.89 * k**0.2, 0.3 * k), rel=1e-12)
    assert cal.restitution_coefficient("nylon", 23.89, 1.5) > cal.restitution_coefficient(
        "nylon", 23.89, 0.3)


@pytest.mark.parametrize("wall,gamma", [("steel_440c", 34.05), ("ptfe", 16.51),
                                        ("polycarbonate", 5.761), ("copper", 250.0)])
def test_damping_restitution_round_trip(wall, gamma):
    e = cal.restitution_coefficient(wall, gamma, V_1CM)
    assert cal.wall_damping_from_restitution(wall, e, V_1CM) == pytest.approx(gamma, rel=1e-6)


def test_unreachable_restitution_raises():
    with pytest.raises(ValueError, match="unreachable"):
        cal.wall_damping_from_restitution("steel_440c", 0.05, V_1CM, max_damping=50.0)
    for bad in (1.0, 1.2, 0.0, -0.1, float("nan")):
        with pytest.raises(ValueError, match=r"\(0, 1\)"):
            cal.wall_damping_from_restitution("steel_440c", bad, V_1CM)


def test_table2_steel_row_at_one_cm_drop():
    ds = cal.table2_consistency()
    assert ds.attrs["speed_m_per_s"] == pytest.approx(0.443, abs=5e-4)
    steel = ds.sel(material="steel_440c")
    # Computed (clip=True, gravity, as granwave.simulate runs): e = 0.8195 from gamma_w = 34.05
    # kg/s, vs 0.817 in Table 2 -- 0.0025 (0.3 %) too high; the inverse gives 34.59 kg/s (1.6 %
    # high). The tolerance (0.005) was chosen after computing. With the literal, unclipped
    # Eq. (16) the same row gives 0.804 (1.5 % low), see the next test.
    assert float(steel.restitution_model) == pytest.approx(0.817, abs=0.005)
    assert float(steel.wall_damping_model) == pytest.approx(34.05, rel=0.03)
    # every Table 2 material: the two columns agree to within 0.03 in e at the 1 cm drop
    # (worst: PTFE +0.028, nylon +0.019, acrylic +0.014 -- the polymers)
    assert np.all(np.abs(ds.restitution_error.values) < 0.03)


def test_table2_is_self_consistent_with_unclipped_eq16_near_0p66_m_per_s():
    # Finding: with the literal Eq. (16) (dashpot pulling until u = 0) the two columns of Table 2
    # agree to their printed 3 digits (rms 5e-4) at a single impact speed of ~0.657 m/s (a 2.2 cm
    # drop), not at the 1 cm drop of the text; with the clipped contact of the simulator the best
    # agreement is only rms 8e-3 (at ~0.33 m/s).
    fit = cal.consistent_impact_speed(clip=False)
    assert not fit.at_bound
    assert fit.rms < 1e-3
    assert fit.speed == pytest.approx(0.657, rel=0.05)
    assert fit.rms_at_paper_speed > 5 * fit.rms
    assert set(fit.residuals) == {m.name for m in gw.builtin_materials()}


# ---------------------------------------------------------------------------------------------
# Eq. (15)
# ---------------------------------------------------------------------------------------------


def _synthetic(gamma=4.582, t_end=0.6e-3):
    return gw.simulate(gw.Chain.uniform(28, damping=gamma), gw.Wall("steel_440c"), t_end=t_end,
                       sensors=BEADS, record="sensors")


def _write_csv(path, t, f, beads, names=None):
    names = names or [f"bead_{b}" for b in beads]
    np.savetxt(path, np.column_stack([t, f]), delimiter=",", comments="",
               header=",".join(["time_s", *names]))


def test_fit_recovers_chain_damping_from_noisy_csv(tmp_path):
    ds = _synthetic()
    f = ds["sensor_force"].values
    t = ds["time"].values
    rng = np.random.default_rng(20110406)
    noise = 0.02 * f.max()  # 2 % of the peak (the end-bead spike, 62 N)
    path = tmp_path / "forces.csv"
    _write_csv(path, t, f + rng.normal(0.0, noise, f.shape), BEADS)
    fit = cal.fit_chain_damping(path, beads=BEADS)
    assert abs(fit.gamma - 4.582) < 3 * fit.stderr
    assert fit.gamma == pytest.approx(4.582, rel=0.10)
    assert 0 < fit.stderr < 0.5
    assert fit.sigma == pytest.approx(noise, rel=0.05)  # the residual is the noise
    assert not fit.at_bound
    assert fit.beads == BEADS
    # default t_f: incident wave at the end of the chain (wall force peak, ~0.49 ms), after the
    # incident peak passed bead 26 (0.446 ms) and before its reflection is back there (~0.52 ms)
    assert 0.45e-3 < fit.t_final < 0.52e-3


def test_fit_noise_free_dataset_is_exact_and_subset_of_beads():
    ds = _synthetic(gamma=2.0)
    fit = cal.fit_chain_damping(ds, beads=(4, 10, 16), bounds=(0.0, 20.0))
    assert fit.gamma == pytest.approx(2.0, abs=1e-4)
    assert fit.beads == (4, 10, 16)


def test_residual_is_minimal_at_the_true_gamma():
    ds = _synthetic()
    r2 = cal.chain_damping_residual(ds, [3.5, 4.582, 6.0], beads=BEADS, t_final=0.49e-3)
    assert r2[1] < 1e-6 * min(r2[0], r2[2])


def test_read_force_csv_headers(tmp_path):
    t = np.linspace(0, 1e-4, 5)
    f = np.arange(10.0).reshape(5, 2)
    path = tmp_path / "plain.csv"
    _write_csv(path, t, f, (2, 4), names=["2", "4"])
    ds = cal.read_force_csv(path)
    assert list(ds.sensor.values) == [2, 4]
    np.testing.assert_allclose(ds.sensor_force.values, f)
    np.testing.assert_allclose(ds.time.values, t)
    path2 = tmp_path / "ws.txt"
    path2.write_text("# measured\ntime bead_6 bead_8\n0 1 2\n1e-6 3 4\n2e-6 5 6\n")
    assert list(cal.read_force_csv(path2).sensor.values) == [6, 8]
    bad = tmp_path / "bad.csv"
    bad.write_text("time,force\n0,1\n1e-6,2\n2e-6,3\n")
    with pytest.raises(ValueError, match="bead index"):
        cal.read_force_csv(bad)


def test_fit_rejects_beads_missing_from_data():
    ds = _synthetic(t_end=0.1e-3)
    with pytest.raises(ValueError, match="not in the data"):
        cal.fit_chain_damping(ds, beads=(3,))


# ---------------------------------------------------------------------------------------------
# Bad force files: one-line errors that say what is expected
# ---------------------------------------------------------------------------------------------


def test_read_force_csv_refuses_binary_files(tmp_path):
    nc = gw.save(_synthetic(t_end=0.05e-3), tmp_path / "run.nc")
    with pytest.raises(ValueError, match=r"run\.nc: a netCDF/HDF5 file, not a CSV: expected a CSV "
                                         r"with a time column \[s\] and one force column \[N\] per bead"):
        cal.read_force_csv(nc)
    blob = tmp_path / "scope.bin"
    blob.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(ValueError, match=r"scope\.bin: not a UTF-8 text file: expected a CSV with a "
                                         r"time column \[s\] and one force column \[N\] per bead"):
        cal.read_force_csv(blob)
    nul = tmp_path / "nul.csv"
    nul.write_bytes(b"time,bead_2\x00\n0,1\n1e-6,2\n")
    with pytest.raises(ValueError, match=r"nul\.csv: not a UTF-8 text file"):
        cal.read_force_csv(nul)


def test_fit_takes_a_granwave_netcdf_result(tmp_path):
    ds = _synthetic(t_end=0.3e-3)
    nc = gw.save(ds, tmp_path / "run.nc")
    want = cal.chain_damping_residual(ds, [3.0, 6.0], beads=(2, 4), t_final=0.25e-3)
    got = cal.chain_damping_residual(nc, [3.0, 6.0], beads=(2, 4), t_final=0.25e-3)
    np.testing.assert_array_equal(got, want)
    none = gw.save(gw.simulate(gw.Chain.uniform(4), gw.Wall("steel_440c"), t_end=0.02e-3,
                               sensors=(), record="all"), tmp_path / "none.nc")
    with pytest.raises(ValueError, match=r"none\.nc: the result records no sensor forces"):
        cal.fit_chain_damping(none)


@pytest.mark.parametrize(("t_end", "n", "spans"), [
    (0.6e-3, 1201, "0.6 s, sampled every 0.0005 s"),  # 0.5 us (granwave's default) in ms
    (0.6e-3, 6001, "0.6 s, sampled every 0.0001 s"),  # 10 MHz in ms
    (1.5e-3, 75001, "1.5 s, sampled every 2e-05 s"),  # 50 MHz in ms: only the span is wrong
    (0.6e-3, 61, "600 s, sampled every 10 s")])  # us
def test_read_force_csv_refuses_times_not_in_seconds(tmp_path, t_end, n, spans):
    """A record of about a millisecond written in ms or us: the span or the sampling interval
    gives it away."""
    t = np.linspace(0.0, t_end, n) * (1e6 if n == 61 else 1e3)
    path = tmp_path / "ms.csv"
    _write_csv(path, t, np.ones((n, 1)), (2,), names=["bead_2"])
    path.write_text(path.read_text().replace("time_s", "time_ms"))
    with pytest.raises(ValueError, match=rf"ms\.csv: time column 'time_ms' spans {spans} .*: times "
                                         r"must be in seconds \(SI\); convert ms or us to s"):
        cal.read_force_csv(path)


def test_fit_window_without_samples_names_the_time_span():
    ds = _synthetic(t_end=0.1e-3)
    ms = ds.assign_coords(time=ds.time * 1e3)  # times in ms: one sample in [0, t_f]
    with pytest.raises(ValueError, match=r"fewer than 3 samples in the window \[0, 0.0001\] s: the "
                                         r"data hold \d+ samples from 0 to 0.1 s \(times must be in "
                                         r"seconds since the impact\)"):
        cal.chain_damping_residual(ms, [4.0], t_final=0.1e-3)


def test_cli_chain_damping_bad_files_are_one_line(tmp_path):
    from typer.testing import CliRunner

    from granwave.present.cli import app

    blob = tmp_path / "run.bin"
    blob.write_bytes(b"CDF\x01" + bytes(range(256)))  # (a netCDF-3 file, say)
    ms = tmp_path / "ms.csv"
    ms.write_text("t_ms,bead_2\n0,1\n0.001,2\n0.002,3\n")
    runner = CliRunner()
    for path, message in [(blob, "run.bin: not a UTF-8 text file: expected a CSV with a time column"),
                          (ms, "time column 't_ms' spans 0.002 s, sampled every 0.001 s")]:
        res = runner.invoke(app, ["calibrate", "chain-damping", str(path)])
        assert res.exit_code == 2, res.output
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and message in lines[0], res.stderr
