"""``granwave fit``: recovery of a synthetic wall modulus, agreement with a brute-force grid
posterior of the same likelihood, the command line, and one-line errors for bad fit files."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

import granwave as gw
from granwave.core.errors import InputError
from granwave.metrics import dynamic_ratio
from granwave.metrics.waves import summary
from granwave.present.cli import app
from granwave.solver.batch import run_batch
from granwave.study.inverse import FeatureLikelihood, FitSpec, fit

E_TRUE = 1.5e9  # a PTFE-like polymer wall [Pa]
T_END = "1.2ms"
FEATURES = ("psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio")
#: per-strike scatter: 0.3 % in the TOF, about 1 % in the ratios (a realistic drop)
NOISE = {"psw_tof_s": 2e-6, "psw_ratio": 0.004, "ssw_tof_s": 2e-6, "ssw_ratio": 0.004}
runner = CliRunner()


@pytest.fixture(scope="module")
def strikes() -> list[dict]:
    """Eight noisy "strikes" of the features granwave predicts at E_TRUE, as an AC-coupled sensor
    measures them (ratios of dynamic forces: the fit's default coupling)."""
    ds = gw.simulate(medium=gw.Wall("ptfe").with_contact_modulus(E_TRUE), t_end=1.2e-3)
    m = summary(ds)
    m = {**m, "psw_ratio": dynamic_ratio(m, "psw"), "ssw_ratio": dynamic_ratio(m, "ssw")}
    assert m["psw_ratio"] < summary(ds)["psw_ratio"]  # (the preload is out of the dynamic ratio)
    rng = np.random.default_rng(7)
    return [{f: m[f] + rng.normal(0.0, NOISE[f]) for f in FEATURES} for _ in range(8)]


def test_dc_coupling_compares_total_forces(strikes):
    """The same strikes taken as total-force ratios (coupling = "dc") miss the truth: the
    coupling matters at the level of the fit's precision."""
    d_ac, d_dc = fit_dict(strikes), fit_dict(strikes)
    d_ac["data"] = {**d_ac["data"], "features": ["psw_ratio"]}
    d_dc["data"] = {**d_dc["data"], "coupling": "dc", "features": ["psw_ratio"]}
    ac = fit(FitSpec.from_dict(d_ac))
    dc = fit(FitSpec.from_dict(d_dc))
    assert dc.summary["unknowns"]["medium.youngs_modulus"]["median"] != pytest.approx(
        ac.summary["unknowns"]["medium.youngs_modulus"]["median"], rel=1e-3)


def fit_dict(strikes, **sampler) -> dict:
    return {"base": {"wall": "ptfe", "t_end": T_END},
            "unknowns": {"medium.youngs_modulus": {"range": ["0.5GPa", "20GPa"], "prior": "log-uniform"}},
            "data": {"strikes": strikes},
            "sampler": {"walkers": 12, "steps": 60, "seed": 3, **sampler}}


@pytest.fixture(scope="module")
def long_fit(strikes):
    """A longer chain (24 walkers x 200 steps) for the grid comparison."""
    spec = FitSpec.from_dict(fit_dict(strikes, walkers=24, steps=200, burn=50))
    return spec, fit(spec)


def test_recovers_the_wall_modulus(strikes):
    result = fit(FitSpec.from_dict(fit_dict(strikes))).summary
    e = result["unknowns"]["medium.youngs_modulus"]
    assert e["low"] < E_TRUE < e["high"]
    assert e["low"] < e["median"] < e["high"] and e["unit"] == "Pa"
    assert e["high"] / e["low"] < 1.1  # the features pin the modulus to a few per cent
    assert result["level"] == 0.95 and result["evaluations"] > 12 * 60
    for f in FEATURES:  # the best model reproduces the observed features
        assert abs(result["features"]["predicted"][f] - result["features"]["observed"][f]) \
            < 3 * result["features"]["sigma"][f]
    assert result["autocorr_time"]["medium.youngs_modulus"] > 0


def test_posterior_equals_a_grid_posterior(long_fit):
    spec, result = long_fit
    e = result.summary["unknowns"]["medium.youngs_modulus"]
    half = (np.log(e["high"]) - np.log(e["low"])) / 2
    # the grid: 81 values of log E over +-6 interval half-widths around the MCMC median (the
    # Student-t likelihood has heavy tails), with the same likelihood and prior (uniform in log E)
    log_e = np.log(e["median"]) + np.linspace(-6 * half, 6 * half, 81)
    like = FeatureLikelihood(spec)
    runs = spec.runs(np.exp(log_e)[:, None])
    preds = [like.features_of(r.metrics) for r in run_batch(runs)]
    ll = np.array([like.log_likelihood(p) for p in preds])
    post = np.exp(ll - ll.max())
    assert post[0] < 1e-4 and post[-1] < 1e-4  # the grid holds the whole posterior
    cdf = np.concatenate([[0.0], np.cumsum((post[1:] + post[:-1]) / 2 * np.diff(log_e))])
    cdf /= cdf[-1]
    lo, med, hi = np.exp(np.interp([0.025, 0.5, 0.975], cdf, log_e))
    width = np.log(hi) - np.log(lo)
    assert abs(np.log(e["median"] / med)) < 0.12 * width
    assert abs(np.log(e["low"] / lo)) < 0.2 * width
    assert abs(np.log(e["high"] / hi)) < 0.2 * width


def test_cli_prints_the_result_and_writes_the_samples(strikes, tmp_path):
    table = tmp_path / "strikes.csv"
    table.write_text(",".join(["strike", *FEATURES]) + "\n"
                     + "".join(",".join([str(i), *(repr(s[f]) for f in FEATURES)]) + "\n"
                               for i, s in enumerate(strikes)))
    fit_file = tmp_path / "fit.toml"
    fit_file.write_text("""
[materials.specimen]
density = 2151
youngs_modulus = "3GPa"
poisson_ratio = 0.46
wall_damping = 16.51
[base]
wall = "specimen"
t_end = "1.2ms"
[unknowns]
"medium.youngs_modulus" = { range = ["0.5GPa", "20GPa"], prior = "log-uniform" }
[data]
file = "strikes.csv"
features = ["psw_tof_s", "psw_ratio"]
discrepancy = { psw_tof_s = "1us" }
[sampler]
walkers = 8
steps = 30
seed = 1
""")
    out = tmp_path / "fit.nc"
    res = runner.invoke(app, ["fit", str(fit_file), "--json", "--no-progress", "--exact", "--out", str(out)])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert set(d) >= {"unknowns", "level", "features", "evaluations", "wall_time_s", "autocorr_time", "warnings"}
    assert set(d["unknowns"]["medium.youngs_modulus"]) >= {"median", "low", "high", "map", "unit"}
    assert set(d["features"]["observed"]) == {"psw_tof_s", "psw_ratio"}
    assert any("autocorrelation" in w for w in d["warnings"])  # 15 kept steps: too short
    ds = xr.open_dataset(out)
    assert ds["medium.youngs_modulus"].dims == ("step", "walker")
    assert ds["medium.youngs_modulus"].attrs["units"] == "Pa"
    assert json.loads(ds.attrs["fit_file"])["data"]["file"] == "strikes.csv"
    # the moves that ran (the default, "de"), not emcee's default stretch move (issue 22)
    assert "differential evolution" in ds.attrs["sampler"] and "stretch" not in ds.attrs["sampler"]
    ds.close()
    text = runner.invoke(app, ["fit", str(fit_file), "--no-progress", "--exact"])
    assert text.exit_code == 0 and "medium.youngs_modulus" in text.stdout and "GPa" in text.stdout


def test_warnings_name_what_the_data_cannot_tell(strikes):
    """A prior box without the truth: the best model is far from the observed feature. An unknown
    the features do not depend on (t_end beyond the waves): its posterior is its prior."""
    d = fit_dict(strikes, walkers=8, steps=40)
    d["base"] = {**d["base"], "wall_modulus": "10GPa"}  # (a start inside the box)
    d["unknowns"] = {"medium.youngs_modulus": {"range": ["5GPa", "20GPa"], "prior": "log-uniform"}}
    d["data"] = {**d["data"], "features": ["psw_tof_s"]}
    result = fit(FitSpec.from_dict(d)).summary
    text = " ".join(result["warnings"])
    assert "the observed psw_tof_s" in text and "outside what the model produces in the prior box" in text
    assert result["unknowns"]["medium.youngs_modulus"]["low"] < 5.5e9  # piled at the box's edge
    # the model reaches the TOF, but not with the ratio: the best model is far from it
    d["unknowns"] = {"medium.youngs_modulus": {"range": ["0.5GPa", "20GPa"], "prior": "log-uniform"}}
    d["data"] = {**d["data"], "features": ["psw_tof_s", "psw_ratio"],
                 "strikes": [{**s, "psw_ratio": s["psw_ratio"] * 1.3} for s in strikes]}
    text = " ".join(fit(FitSpec.from_dict(d)).summary["warnings"])
    assert "sigma from the observed psw_" in text, text
    d["data"] = {**d["data"], "strikes": strikes}
    d["unknowns"] = {"medium.youngs_modulus": {"range": ["0.5GPa", "20GPa"], "prior": "log-uniform"},
                     "t_end": {"range": ["1.2ms", "1.4ms"]}}
    text = " ".join(fit(FitSpec.from_dict(d)).summary["warnings"])
    assert "t_end: the posterior is nearly its prior" in text
    assert "medium.youngs_modulus: the posterior is nearly" not in text
    assert "sigma from the observed" not in text


def test_fit_from_measured_traces(tmp_path):
    """Traces (section 1's CSV) are read and analysed: their features become the data."""
    rng = np.random.default_rng(2)
    cols, t = [], None
    for v in (0.44, 0.443, 0.446):
        ds = gw.simulate(medium=gw.Wall("ptfe"), striker=gw.Striker(velocity=v), t_end=1.2e-3,
                         record="sensors", output_interval=0.5e-6)
        t = ds.time.values + 50e-6
        f = ds.sensor_force.sel(sensor=7).values
        cols.append(np.concatenate([np.zeros(100), f]) + rng.normal(0, 0.004 * f.max(), f.size + 100))
    t = np.concatenate([t[0] - 0.5e-6 * np.arange(100, 0, -1), t])
    np.savetxt(tmp_path / "traces.csv", np.column_stack([t, *cols]), delimiter=",",
               header="time [s],s1,s2,s3", comments="")
    spec = FitSpec.from_dict({"base": {"wall": "ptfe", "t_end": T_END},
                              "unknowns": {"medium.youngs_modulus": {"range": ["0.5GPa", "20GPa"]}},
                              "data": {"file": "traces.csv"}}, root=tmp_path)
    assert len(spec.data.strikes) == 3
    assert "psw_tof_s" in spec.data.features and spec.data.detection["psw_tof_s"] > 0
    assert spec.sampler.walkers == 24 and spec.sampler.steps == 1000 and spec.sampler.burn == 250


@pytest.mark.parametrize(("change", "message"), [
    (lambda d: d["unknowns"].update({"medium.youngs_modulu": {"range": [1e9, 2e9]}}),
     "unknowns.medium.youngs_modulu: .*unknown parameter"),
    (lambda d: d["unknowns"].update({"medium.youngs_modulus": {"range": ["20GPa", "0.5GPa"]}}),
     "unknowns.medium.youngs_modulus.range: inverted range"),
    (lambda d: d["unknowns"].update({"medium.youngs_modulus": {"range": ["2GPa", "2GPa"]}}),
     "unknowns.medium.youngs_modulus.range: empty range"),
    (lambda d: d["unknowns"].update({"medium.length": {"range": [0.1, 0.2]}}),
     "unknowns.medium.length: .*rod"),
    (lambda d: d["unknowns"].update({"medium.damping": {"range": [0, 60], "prior": "normal"}}),
     "unknowns.medium.damping: a normal prior needs mean and std"),
    (lambda d: d["data"].update({"features": ["psw_tof_s", "ssw_tof_s"],
                                 "strikes": [{"psw_tof_s": 6.4e-4}, {"psw_tof_s": 6.5e-4}]}),
     "data.features: the data lack ssw_tof_s"),
    (lambda d: d["data"].update({"strikes": [{"psw_tof_s": 6.4e-4, "psw_ratio": 0.35}]}),
     "fewer than 2 strikes"),
    (lambda d: d["data"].update({"strikes": [{"incident_peak": 40.0}, {"incident_peak": 41.0}]}),
     "no incident wave or PSW"),
    (lambda d: d["sampler"].update({"walkers": 1}), "sampler.walkers"),
    (lambda d: d["data"].update({"discrepancy": {"ssw_ratio": 0.01}, "features": ["psw_tof_s"]}),
     "data.discrepancy.ssw_ratio"),
])
def test_bad_fit_files_are_one_line_errors(strikes, change, message):
    d = fit_dict(strikes)
    d["unknowns"] = dict(d["unknowns"])
    d["data"] = dict(d["data"])
    change(d)
    with pytest.raises(InputError, match=message) as e:
        FitSpec.from_dict(d)
    assert "\n" not in str(e.value)


def test_cli_bad_fit_file_exits_2(tmp_path):
    f = tmp_path / "fit.toml"
    f.write_text('[base]\nwall = "ptfe"\n[unknowns]\n"medium.youngs_modulus" = { range = [2e10, 5e8] }\n'
                 '[data]\nstrikes = [{psw_tof_s = 6.4e-4}, {psw_tof_s = 6.5e-4}]\n')
    res = runner.invoke(app, ["fit", str(f), "--json", "--no-progress"])
    assert res.exit_code == 2
    assert "inverted range" in res.output and len(res.output.strip().splitlines()) == 1


def test_traces_without_an_incident_wave_are_refused(tmp_path):
    rng = np.random.default_rng(0)
    t = np.arange(3000) * 0.5e-6
    np.savetxt(tmp_path / "noise.csv", np.column_stack([t, rng.normal(0, 0.01, (3000, 2))]), delimiter=",",
               header="time [s],a,b", comments="")
    d = {"base": {"wall": "ptfe"}, "unknowns": {"medium.youngs_modulus": {"range": ["1GPa", "2GPa"]}},
         "data": {"file": "noise.csv"}}
    with pytest.raises(InputError, match="data.file noise.csv: no incident wave") as e:
        FitSpec.from_dict(d, root=tmp_path)
    assert "\n" not in str(e.value)
