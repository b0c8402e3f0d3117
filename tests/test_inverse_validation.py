"""Validation of ``granwave fit`` on realistic synthetic measured data (issue 11, section 5).

The data are what a lab records (:func:`granwave.study.inverse.synthetic.synthetic_strikes`): 8 strikes
with the paper's 0.45 % impact-velocity scatter, AC-coupled, 0.4 % white noise, sampled at 2 MHz
after a pre-trigger, a random trigger delay, a residual offset voltage, a 12-bit ADC, and volts
converted back with a sensitivity that is not the sensor's. They go through the measured-data path
(:func:`granwave.analysis.features.analyze_traces`, or a CSV file that ``[data] file`` reads) into
:func:`granwave.study.inverse.fit`.

- Recovery: a polymer wall, a metal wall and the thickness of a steel cap on PTFE: the truth lies
  inside the 95 % interval, and the interval is narrow.
- Coverage: over 100 data sets of a one-unknown problem, the 95 % credible interval (of the grid
  posterior, which ``tests/test_inverse.py`` shows equal to the MCMC posterior) holds the truth
  90-99 % of the time.
"""

from __future__ import annotations

import numpy as np
import pytest

from granwave.analysis.features import analyze_traces
from granwave.core.errors import InputError
from granwave.signals import read_traces, remove_baseline
from granwave.solver.batch import run_batch
from granwave.study.inverse import FeatureLikelihood, FitSpec, fit
from granwave.study.inverse.synthetic import synthetic_strikes, write_strikes

#: the lab: 0.4 % noise, 12 bits, 2 MHz, 0.45 % speed scatter, up to 20 us of trigger delay, a
#: 31.7 mV/N sensor read as if it were 22.5 mV/N
LAB = {"noise": 0.004, "bits": 12, "rate": "2MHz", "speed_scatter": 0.0045, "trigger_offset": "20us",
       "sensitivity": "31.7mV/N", "assumed_sensitivity": "22.5mV/N", "pre_trigger": "100us"}
STRIKES = 8
PTFE = {"wall": "ptfe", "t_end": "1.0ms"}  # the SSW peaks at 0.88 ms
SAMPLER = {"walkers": 12, "steps": 60, "seed": 3}


@pytest.fixture(scope="module")
def ptfe_strikes():
    return synthetic_strikes(PTFE, STRIKES, values={"medium.youngs_modulus": 1.5e9}, seed=1, **LAB)


# ------------------------------------------------------------------------------------------------
# the synthetic record


def test_synthetic_strikes_are_what_read_traces_gives(ptfe_strikes, tmp_path):
    """The layout of read_traces (variables, coordinates, attributes), a CSV and an npz that read
    back to the same numbers, and the record's properties as stated: the ADC's steps, the noise
    sigma of the pre-trigger, the velocity scatter, the trigger delays."""
    ds = ptfe_strikes
    for suffix, kwargs in ((".csv", {}), (".npz", {"units": "N"})):
        path = write_strikes(ds, tmp_path / f"strikes{suffix}")
        back = read_traces(path, **kwargs)
        assert set(back.data_vars) == set(ds.data_vars) == {"force", "trigger_time"}
        assert set(back.coords) == set(ds.coords)
        assert set(back.attrs) - {"sensitivity_V_per_N"} <= set(ds.attrs)
        assert back["force"].dims == ds["force"].dims and back.attrs["units"] == ds.attrs["units"] == "N"
        np.testing.assert_allclose(back["force"].values, ds["force"].values, rtol=1e-12, atol=0)
        np.testing.assert_allclose(back["time"].values, ds["time"].values, rtol=0, atol=1e-12)
        np.testing.assert_allclose(back["trigger_time"].values, 100e-6, rtol=1e-9)
        assert back.attrs["dt_s"] == pytest.approx(0.5e-6, rel=1e-9)
    # volts through the assumed (wrong) sensitivity: the ADC's 12-bit steps are the force's times it
    volts = ds["force"].values * 22.5e-3
    lsb = 2 * ds.attrs["synthetic_full_scale_V"] / 2**12
    np.testing.assert_allclose(volts / lsb, np.round(volts / lsb), atol=1e-6)
    assert ds.attrs["synthetic_sensitivity_V_per_N"] == pytest.approx(31.7e-3)
    # the pre-trigger's noise is the stated sigma (0.4 % of the incident peak, in the force units
    # of the wrong sensitivity), and the incident peak is the dynamic one
    sigma = remove_baseline(ds).noise_sigma.values
    stated = ds.attrs["synthetic_noise_sigma_V"] / 22.5e-3
    assert np.median(sigma) == pytest.approx(stated, rel=0.15)
    peak = analyze_traces(ds)["mean"]["incident_peak_N"] * 22.5e-3 / 31.7e-3
    assert peak == pytest.approx(ds.attrs["synthetic_incident_peak_N"], rel=0.01)
    v = np.array(ds.attrs["synthetic_velocity_m_per_s"])
    assert 0.0005 < np.std(v) / np.mean(v) < 0.012  # 0.45 % drawn 8 times
    delays = np.array(ds.attrs["synthetic_impact_time_s"]) - 100e-6
    assert np.all((delays >= 0) & (delays <= 20e-6)) and np.ptp(delays) > 1e-6


def test_synthetic_strikes_in_volts_and_their_features():
    """Without an assumed sensitivity the record is volts (``signal``), as read_traces gives a
    record without one; the features do not depend on the sensitivity or the trigger delay."""
    kw = {**LAB, "assumed_sensitivity": None}
    a = synthetic_strikes(PTFE, 3, seed=5, **kw)
    b = synthetic_strikes(PTFE, 3, seed=5, **{**kw, "sensitivity": "10mV/N", "trigger_offset": 0.0})
    assert "signal" in a and a.attrs["units"] == "V" and "sensitivity_V_per_N" not in a.attrs
    fa, fb = analyze_traces(a), analyze_traces(b)
    for f in ("psw_tof_s", "psw_ratio"):
        err = np.hypot(fa["sem"][f], fb["sem"][f])
        assert abs(fa["mean"][f] - fb["mean"][f]) < 5 * err
    assert fa["mean"]["incident_peak_N"] / fb["mean"]["incident_peak_N"] == pytest.approx(3.17, rel=0.02)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"n_strikes": 0}, r"n_strikes: must be an integer in \[1, 10000\]"),
    ({"noise": -0.01}, r"noise: must be in \[0, 0.5\]"),
    ({"bits": 3}, r"bits: must be an integer in \[4, 24\]"),
    ({"rate": "10kHz"}, r"rate: must be in \[20000, 1e\+09\]"),
    ({"rate": "2ms"}, "rate: .*frequency"),
    ({"speed_scatter": 0.5}, r"speed_scatter: must be in \[0, 0.2\]"),
    ({"pre_trigger": "2us"}, r"pre_trigger: must be in \[5e-06, 0.01\]"),
    ({"trigger_offset": "0.8ms"}, r"trigger_offset: must be in \[0, 0.0005\]"),
    ({"sensitivity": 0}, r"sensitivity: must be in \(0, 100\]"),
    ({"offset": "1mm"}, "offset: expected a voltage"),
    ({"full_scale": "50mV"}, "full_scale: the strikes reach .* V"),
    ({"oversample": 0}, r"oversample: must be an integer in \[1, 64\]"),
    ({"sensor": 30}, r"sensor: must be an integer in \[1, 20\]"),
    ({"values": {"medium.youngs_modulu": 1e9}}, "values: .*unknown parameter"),
    ({"run": {"wall": "unobtainium"}}, "run: wall: unknown material"),
])
def test_bad_inputs_are_one_line_errors(kwargs, message):
    args = {"run": {"wall": "ptfe", "t_end": "1ms"}, "n_strikes": 2, "seed": 0, **kwargs}
    with pytest.raises(InputError, match=message) as e:
        synthetic_strikes(args.pop("run"), args.pop("n_strikes"), **args)
    assert "\n" not in str(e.value)


# ------------------------------------------------------------------------------------------------
# recovery


def _fit_dict(base: dict, unknowns: dict, data: dict) -> dict:
    return {"base": base, "unknowns": unknowns, "data": data, "sampler": SAMPLER}


def _check(result, path: str, truth: float, max_ratio: float) -> dict:
    e = result.summary["unknowns"][path]
    assert e["low"] < truth < e["high"], (path, truth, e)
    assert e["high"] / e["low"] < max_ratio, (path, e)
    obs, pred, sig = (result.summary["features"][k] for k in ("observed", "predicted", "sigma"))
    for f in obs:  # the best model reproduces the observed features
        assert abs(pred[f] - obs[f]) < 4 * sig[f], (f, pred[f], obs[f], sig[f])
    return e


def test_recovers_a_polymer_wall_from_a_traces_file(ptfe_strikes, tmp_path):
    """PTFE-like wall, E = 1.5 GPa (the base starts from PTFE's 1.53 GPa): the traces as a CSV in
    volts, read by the fit with the analyst's (wrong) sensitivity."""
    path = write_strikes(ptfe_strikes.assign(force=ptfe_strikes.force * 22.5e-3).rename(force="signal"),
                         tmp_path / "ptfe.csv")
    d = _fit_dict(PTFE, {"medium.youngs_modulus": {"range": ["0.5GPa", "20GPa"], "prior": "log-uniform"}},
                  {"file": path.name, "sensitivity": "22.5mV/N"})
    spec = FitSpec.from_dict(d, root=tmp_path)
    assert len(spec.data.strikes) == STRIKES and set(spec.data.features) == {
        "psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio"}
    _check(fit(spec), "medium.youngs_modulus", 1.5e9, 1.05)


def test_recovers_a_metal_wall():
    """A brass-like wall, E = 95 GPa (the base starts from brass 360's 103 GPa): only the PSW
    stands out of the noise; the interval is wider than a polymer's (a stiff wall reflects
    nearly the same wave whatever its modulus) but still a few per cent."""
    base = {"wall": "brass_360", "t_end": "0.9ms"}
    ds = synthetic_strikes(base, STRIKES, values={"medium.youngs_modulus": 95e9}, seed=1, **LAB)
    found = analyze_traces(ds)
    assert not found["rejected"]
    d = _fit_dict(base, {"medium.youngs_modulus": {"range": ["10GPa", "400GPa"], "prior": "log-uniform"}},
                  {"strikes": found["strikes"], "features": ["psw_tof_s", "psw_ratio"]})
    _check(fit(FitSpec.from_dict(d)), "medium.youngs_modulus", 95e9, 1.15)


def test_recovers_the_thickness_of_a_steel_cap_on_ptfe():
    """A 440C steel cap of unknown thickness (truth 5 mm; the base starts from 6.35 mm) bonded on
    25.4 mm of PTFE: medium.layers[0].length, from all four features."""
    base = {"layers": "steel_440c:6.35mm,ptfe:25.4mm", "radius": "9.525mm", "t_end": "0.9ms"}
    ds = synthetic_strikes(base, STRIKES, values={"medium.layers[0].length": 5e-3}, seed=1, **LAB)
    found = analyze_traces(ds)
    assert not found["rejected"] and found["mean"]["ssw_ratio"] is not None
    d = _fit_dict(base, {"medium.layers[0].length": {"range": ["2mm", "12mm"]}},
                  {"strikes": found["strikes"]})
    e = _check(fit(FitSpec.from_dict(d)), "medium.layers[0].length", 5e-3, 1.05)
    assert e["unit"] == "m"


# ------------------------------------------------------------------------------------------------
# coverage

E_TRUE = 1.5e9
#: the prior of the coverage problem: log-uniform over +-7 % of the truth (every posterior of the
#: 100 data sets lies well inside, checked; a wider box only costs grid points)
COVERAGE_UNKNOWNS = {"medium.youngs_modulus": {"range": ["1.4GPa", "1.6GPa"], "prior": "log-uniform"}}
DATA_SETS = 100
GRID = 241


def _grid_interval(spec: FitSpec, preds: list[dict], log_x: np.ndarray, log_prior: np.ndarray):
    """(2.5 %, 97.5 %) quantiles of the grid posterior, and its largest value at the grid's ends."""
    like = FeatureLikelihood(spec)
    ll = np.array([like.log_likelihood(p) for p in preds]) + log_prior
    post = np.exp(ll - ll.max())
    cdf = np.concatenate([[0.0], np.cumsum((post[1:] + post[:-1]) / 2 * np.diff(log_x))])
    cdf /= cdf[-1]
    lo, hi = np.exp(np.interp([0.025, 0.975], cdf, log_x))
    return lo, hi, max(post[0], post[-1])


def test_coverage_of_the_95_percent_interval():
    """100 data sets of 8 strikes each (seeds 0-99) of a PTFE-like wall at E = 1.5 GPa, fitted by
    psw_tof_s and psw_ratio, and by all four features: the 95 % credible interval holds the truth
    90-99 % of the time.

    The model's features on a grid of E do not depend on the data: they are computed once (one
    batch), and each data set's spec (its means, scatter, likelihood) weighs them."""
    rows = []
    for seed in range(DATA_SETS):
        ds = synthetic_strikes(PTFE, STRIKES, values={"medium.youngs_modulus": E_TRUE}, seed=seed, **LAB)
        found = analyze_traces(remove_baseline(ds))  # (each strike's own baseline, once for all)
        assert not found["rejected"], (seed, found["rejected"])
        rows.append(found["strikes"])
    results = {}
    for features in (["psw_tof_s", "psw_ratio"], ["psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio"]):
        specs = [FitSpec.from_dict({"base": PTFE, "unknowns": COVERAGE_UNKNOWNS,
                                    "data": {"strikes": r, "features": features}}) for r in rows]
        u = specs[0].unknowns[0]
        z = np.linspace(0.0, 1.0, GRID)
        x = u.to_value(z)
        like = FeatureLikelihood(specs[0])
        preds = [like.features_of(r.metrics) for r in run_batch(specs[0].runs(x[:, None]))]
        assert all(p is not None and all(v is not None for v in p.values()) for p in preds)
        intervals = [_grid_interval(s, preds, np.log(x), u.log_prior(z)) for s in specs]
        edge = max(e for _, _, e in intervals)
        assert edge < 1e-3, f"{features}: a posterior reaches the grid's end ({edge:.2g})"
        hits = sum(lo <= E_TRUE <= hi for lo, hi, _ in intervals)
        width = float(np.median([hi / lo - 1.0 for lo, hi, _ in intervals]))
        results[tuple(features)] = (hits / DATA_SETS, width)
    text = "; ".join(f"{', '.join(f)}: {c:.0%} (median width {w:.2%})" for f, (c, w) in results.items())
    print(f"coverage of the 95 % interval over {DATA_SETS} data sets of {STRIKES} strikes: {text}")
    for coverage, width in results.values():  # (the four features: 85 % with a parabola's peak times)
        assert 0.90 <= coverage <= 0.99, text
        assert width < 0.05, text  # and not by intervals too wide to mean anything
