"""Features of noisy measured strikes: the noise floor of the detection and honest uncertainties.

The uncertainties are checked against Monte Carlo over noise realisations (an independent
computation), the detection against the noise-free truth.
"""

from __future__ import annotations

import numpy as np
import pytest

import granwave as gw
from granwave.analysis.features import strike_features, summarize
from granwave.metrics.waves import NoWaveError, detect_waves, find_pulses


@pytest.fixture(scope="module")
def ptfe():
    ds = gw.simulate(medium=gw.Wall("ptfe"), record="sensors", output_interval=0.5e-6)
    return ds.time.values, ds.sensor_force.sel(sensor=7).values, detect_waves(ds)


def test_noise_floor_keeps_noise_from_being_the_psw(ptfe):
    """1.5 % of the peak of white noise: 5 % of the incident peak is only 3.3 sigma, so without a
    noise floor the detector takes a noise spike after the incident wave for the PSW; with the
    5-sigma floor it finds the true one, within its stated uncertainty."""
    t, f, truth = ptfe
    rng = np.random.default_rng(7)
    sigma = 0.015 * f.max()
    fooled = 0
    for _ in range(20):
        noisy = f + rng.normal(0, sigma, f.size)
        got = strike_features(t, noisy, noise_sigma=sigma)
        assert abs(got.values["psw_tof_s"] - truth.psw_time_of_flight) < 5 * got.errors["psw_tof_s"]
        assert abs(got.values["psw_ratio"] - truth.psw_amplitude_ratio) < 5 * got.errors["psw_ratio"]
        _, naive, _ = find_pulses(t, noisy)
        fooled += naive is not None and abs(naive.time - truth.psw.time) > 2e-5
    assert fooled >= 5  # the naive detector is fooled by the noise often


def test_feature_errors_equal_the_scatter_over_noise(ptfe):
    t, f, _ = ptfe
    rng = np.random.default_rng(11)
    sigma = 0.002 * f.max()
    runs = [strike_features(t, f + rng.normal(0, sigma, f.size), noise_sigma=sigma)
            for _ in range(300)]
    for k in ("psw_tof_s", "psw_ratio", "incident_time_s"):
        scatter = np.std([r.values[k] for r in runs])
        reported = np.median([r.errors[k] for r in runs])
        assert reported == pytest.approx(scatter, rel=0.35), k
    summary = summarize(runs)
    assert summary["sem"]["psw_tof_s"] == pytest.approx(summary["std"]["psw_tof_s"] / np.sqrt(300))


def test_a_strike_without_waves_is_refused_with_the_reason(ptfe):
    t, f, _ = ptfe
    rng = np.random.default_rng(3)
    with pytest.raises(NoWaveError, match="no reflected wave"):
        strike_features(t[:400], f[:400] + rng.normal(0, 0.01, 400), noise_sigma=0.01)
    with pytest.raises(NoWaveError):
        strike_features(t, rng.normal(0, 0.1, t.size), noise_sigma=0.1)


def test_analyze_command_on_a_csv_of_strikes(ptfe, tmp_path):
    """Four strikes of the PTFE case in volts (22.5 mV/N, an AC offset, 0.4 % noise, 12-bit
    quantisation, 100 us of pre-trigger) and one strike of noise alone: the features of the four
    equal the noise-free truth within their uncertainty, the fifth is rejected with its reason."""
    import json

    from typer.testing import CliRunner

    from granwave.present.cli import app

    t, f, truth = ptfe
    rng = np.random.default_rng(2011)
    pre = 200
    dyn = np.concatenate([np.zeros(pre), f - f[0]])
    cols = [0.0225 * dyn + 0.3 + rng.normal(0, 0.004 * 0.0225 * f.max(), dyn.size)
            for _ in range(4)]
    cols.append(0.3 + rng.normal(0, 0.004 * 0.0225 * f.max(), dyn.size))
    cols = [np.round(c / (4 / 4096)) * (4 / 4096) for c in cols]
    tt = (np.arange(dyn.size) - pre) * 0.5e-6
    path = tmp_path / "strikes.csv"
    np.savetxt(path, np.column_stack([tt * 1e3, *cols]), delimiter=",", comments="",
               header="time_ms,a,b,c,d,noise")
    res = CliRunner().invoke(app, ["analyze", str(path), "--json", "--plot",
                                   str(tmp_path / "s.png")])
    assert res.exit_code == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["n_strikes"] == 5 and [r["strike"] for r in out["rejected"]] == [5]  # (numbered from 1)
    assert (tmp_path / "s.png").is_file()
    for s in out["strikes"]:
        assert abs(s["psw_tof_s"] - truth.psw_time_of_flight) < 5 * s["psw_tof_s_err"] + 0.5e-6
        assert abs(s["ssw_tof_s"] - truth.ssw_time_of_flight) < 5 * s["ssw_tof_s_err"] + 0.5e-6
        # the ratio of dynamic forces (the piezo is AC-coupled: the preload is not seen)
        want = (truth.psw.peak - f[0]) / (truth.incident.peak - f[0])
        assert abs(s["psw_ratio"] - want) < 5 * s["psw_ratio_err"] + 2e-3
    assert out["sem"]["psw_tof_s"] is not None and out["mean"]["ssw_ratio"] > 0.2
    # --compare a run file: it is simulated, overlaid, and its (AC-coupled) features printed
    run = tmp_path / "run.toml"
    run.write_text('wall = "ptfe"\n')
    res = CliRunner().invoke(app, ["analyze", str(path), "--json", "--compare", str(run), "--plot",
                                   str(tmp_path / "c.png")])
    assert res.exit_code == 0, res.stderr
    sim = json.loads(res.stdout)["simulation"]
    assert sim["psw_tof_s"] == pytest.approx(truth.psw_time_of_flight, rel=1e-9)
    assert sim["psw_ratio"] == pytest.approx((truth.psw.peak - f[0]) / (truth.incident.peak - f[0]), rel=1e-9)
    assert abs(sim["psw_ratio"] - out["mean"]["psw_ratio"]) < 5 * out["sem"]["psw_ratio"] + 2e-3
    assert (tmp_path / "c.png").stat().st_size > 10_000
    res = CliRunner().invoke(app, ["analyze", str(path), "--compare", str(tmp_path / "none.toml")])
    assert res.exit_code != 0 and "--compare" in res.stderr
