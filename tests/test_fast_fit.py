"""The fast fit (issue 21, section 1): the emulator of the feature map, its cache, its refusals,
and its posterior against the exact one.

- The piecewise Chebyshev interpolant reproduces a polynomial of its degree exactly, and marks
  the cells where a quantity vanishes.
- On the shipped wall fit, the emulator reproduces fresh exact runs (points it never saw) within
  a small multiple of its stated bound, far below the data's noise.
- The cache key ignores the data and changes with the prior box; a second fit reuses the file.
- A data set outside what the emulator holds is refused (and the exact fit runs instead, saying
  so); a posterior where the SSW vanishes is refused.
- On a one-unknown wall, the fast posterior agrees with a dense-grid posterior of the exact model
  (medians within 0.1 sd, 95 % widths within 10 %).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from granwave.analysis.features import analyze_traces
from granwave.config import build_run, user_materials
from granwave.config.paths import apply
from granwave.core.examples import example_path
from granwave.present.cli import app
from granwave.solver.batch import run_batch
from granwave.study.inverse import FeatureLikelihood, FitSpec
from granwave.study.inverse.emulator import (
    ABSENT,
    PARTIAL,
    PRESENT,
    QUANTITIES,
    Emulator,
    FeatureMap,
    NotEmulable,
    _node_points,
    cache_key,
    emulator_for,
    fast_fit,
    grid_posterior,
    quantities_of,
)
from granwave.study.inverse.mcmc import degeneracy_warnings
from granwave.study.inverse.synthetic import synthetic_strikes

LAB = {"noise": 0.004, "bits": 12, "rate": "2MHz", "speed_scatter": 0.0045, "pre_trigger": "100us"}
PTFE = {"wall": "ptfe", "t_end": "1.0ms"}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("emulators")


@pytest.fixture(scope="module")
def wall_spec():
    return FitSpec.from_toml(example_path("fit_wall.toml"))


@pytest.fixture(scope="module")
def wall_emulator(wall_spec, cache):
    return emulator_for(wall_spec, cache)


@pytest.fixture(scope="module")
def ptfe_strikes():
    ds = synthetic_strikes(PTFE, 8, values={"medium.youngs_modulus": 1.5e9}, seed=2, **LAB)
    return analyze_traces(ds)["strikes"]


def _one_unknown(strikes, low="1GPa", high="3GPa", prior="log-uniform") -> FitSpec:
    return FitSpec.from_dict({"base": PTFE, "data": {"strikes": strikes},
                              "unknowns": {"medium.youngs_modulus": {"range": [low, high], "prior": prior}},
                              "sampler": {"seed": 1, "walkers": 8, "steps": 30}})


def test_the_interpolant_is_exact_on_polynomials_and_marks_where_a_quantity_vanishes():
    cells, nodes = 2, 6
    z = _node_points(2, cells, nodes)  # (cell, node, 2)
    values = np.full(z.shape[:2] + (len(QUANTITIES),), np.nan)
    values[..., 0] = 1.0 + z[..., 0] ** 3 - 2.0 * z[..., 0] * z[..., 1] ** 2  # degree 3 per dimension
    values[..., 1] = values[..., 0]
    values[3, 0, 1] = np.nan  # one node of the last cell lacks quantity 1
    m = FeatureMap.from_nodes((0, 1), cells, nodes, values, np.zeros(len(QUANTITIES)))
    assert list(m.state[0]) == [PRESENT] * 4
    assert list(m.state[1]) == [PRESENT, PRESENT, PRESENT, PARTIAL]
    assert list(m.state[2]) == [ABSENT] * 4
    x = np.random.default_rng(0).uniform(0, 1, (200, 2))
    got = m(x, [0, 1])
    truth = 1.0 + x[:, 0] ** 3 - 2.0 * x[:, 0] * x[:, 1] ** 2
    np.testing.assert_allclose(got[:, 0], truth, rtol=0, atol=1e-12)
    in_last = (x[:, 0] >= 0.5) & (x[:, 1] >= 0.5)
    assert np.isnan(got[in_last, 1]).all() and np.allclose(got[~in_last, 1], truth[~in_last], atol=1e-12)
    assert not m.usable(x[in_last], [1]).any() and m.usable(x[in_last], [0]).all()


def test_the_emulator_reproduces_fresh_exact_runs_within_its_bound(wall_spec, wall_emulator):
    m = wall_emulator.maps[0]
    z = np.random.default_rng(12345).uniform(0, 1, (24, 2))
    values = np.column_stack([u.to_value(z[:, j]) for j, u in enumerate(wall_spec.unknowns)])
    exact = np.array([quantities_of(r.metrics) for r in run_batch(wall_spec.runs(values))])
    emulated = m(z, list(range(len(QUANTITIES))))
    sigma = {"psw_tof_s": 2.8e-7, "ssw_tof_s": 3.3e-7}  # the example's noise (its likelihood's sigma)
    for q, name in enumerate(QUANTITIES):
        inside = m.usable(z, [q])
        assert inside.sum() >= 12, name  # the SSW lacks only in the soft quarter of the box
        assert np.isfinite(exact[inside, q]).all(), name  # present where the emulator says so
        err = np.abs(emulated[inside, q] - exact[inside, q])
        assert err.max() <= 2.0 * m.error_max[q], (name, err.max(), m.error_max[q])
        assert math.sqrt(np.mean(err ** 2)) <= 2.0 * m.error_rms[q], (name, err, m.error_rms[q])
        if name in sigma:
            assert m.error_max[q] < 0.1 * sigma[name], name


def test_the_cache_key_ignores_the_data_and_changes_with_the_priors(ptfe_strikes, cache):
    a = _one_unknown(ptfe_strikes)
    b = _one_unknown([dict(s, psw_tof_s=s["psw_tof_s"] * 1.01) for s in ptfe_strikes[:5]])
    assert cache_key(a) == cache_key(b)
    assert cache_key(_one_unknown(ptfe_strikes, high="3.5GPa")) != cache_key(a)
    assert cache_key(_one_unknown(ptfe_strikes, prior="uniform")) != cache_key(a)
    first = emulator_for(a, cache)
    again = emulator_for(b, cache)  # another data set of the same set-up: the file is reused
    assert first.built_now and not again.built_now and again.path == first.path
    np.testing.assert_array_equal(again.maps[0].coef, first.maps[0].coef)


def test_a_data_set_outside_the_emulated_range_falls_back_to_the_exact_fit(ptfe_strikes, cache):
    far = [dict(s, psw_tof_s=s["psw_tof_s"] * 1.5, ssw_tof_s=s["ssw_tof_s"] * 1.5) for s in ptfe_strikes]
    spec = _one_unknown(far)
    with pytest.raises(NotEmulable, match="outside the emulated range"):
        fast_fit(spec, cache=cache, fallback=False)
    result = fast_fit(spec, cache=cache, predictive=0)
    assert result.summary["method"] == "exact"
    assert result.summary["warnings"][0].startswith("the fast fit was not used (the observed psw_tof_s")
    assert result.summary["sampler"]["name"] == "emcee.EnsembleSampler"


def test_a_posterior_where_the_ssw_vanishes_is_refused(wall_spec, wall_emulator, cache):
    """In the soft quarter of the example's box (E < 1.26 GPa) some nodes have no SSW: data from
    there, with an SSW, cannot be answered by the emulator."""
    m = wall_emulator.maps[0]
    ssw = QUANTITIES.index("ssw_tof_s")
    for e in (1.2e9, 1.1e9, 1.0e9, 0.9e9, 0.8e9):
        z = np.array([[wall_spec.unknowns[0].to_unit(e), wall_spec.unknowns[1].to_unit(16.5)]])
        run = wall_spec.runs(np.array([[e, 16.5]]))[0]
        metrics = run_batch([run])[0].metrics
        if not m.usable(z, [ssw])[0] and metrics.get("ssw_tof_s") is not None:
            break
    else:
        pytest.skip("no point of the soft quarter has an SSW")
    rng = np.random.default_rng(0)
    truth = {f: v for f, v in zip(("psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio"),
                                  quantities_of(metrics)[[0, 4, 2, 5]], strict=True)}
    scatter = {"psw_tof_s": 1e-3, "ssw_tof_s": 1e-3, "psw_ratio": 1e-2, "ssw_ratio": 1e-2}  # a lab's
    strikes = [{f: v * (1 + scatter[f] * rng.normal()) for f, v in truth.items()} for _ in range(8)]
    spec = FitSpec.from_dict({**wall_spec.raw, "data": {"strikes": strikes}})
    assert cache_key(spec) == wall_emulator.key
    with pytest.raises(NotEmulable, match="appears, vanishes or jumps"):
        fast_fit(spec, cache=cache, fallback=False)
    # the same strikes fitted by their PSW alone: the emulator answers, and holds the truth
    psw = FitSpec.from_dict({**wall_spec.raw, "data": {"strikes": strikes, "features": ["psw_tof_s", "psw_ratio"]}})
    row = fast_fit(psw, cache=cache, fallback=False).summary["unknowns"]["medium.youngs_modulus"]
    assert row["low"] < e < row["high"]


def test_the_fast_posterior_agrees_with_the_exact_grid_posterior(ptfe_strikes, cache):
    spec = _one_unknown(ptfe_strikes)
    fast = fast_fit(spec, cache=cache, fallback=False)
    assert fast.summary["method"] == "emulator"
    u = spec.unknowns[0]
    row = fast.summary["unknowns"][u.path]
    lo, hi = float(u.to_unit(row["low"])), float(u.to_unit(row["high"]))
    z = np.linspace(lo - 1.5 * (hi - lo), hi + 1.5 * (hi - lo), 241)
    lp = FeatureLikelihood(spec)(z[:, None])  # the exact model at every grid point
    w = np.exp(lp - lp.max())
    assert max(w[0], w[-1]) < 1e-3  # the grid holds the exact posterior
    cdf = np.concatenate([[0.0], np.cumsum((w[1:] + w[:-1]) / 2 * np.diff(z))])
    cdf /= cdf[-1]
    e_lo, e_med, e_hi = np.interp([0.025, 0.5, 0.975], cdf, z)
    mean = np.trapezoid(w * z, z) / np.trapezoid(w, z)
    sd = math.sqrt(np.trapezoid(w * (z - mean) ** 2, z) / np.trapezoid(w, z))
    f_med = float(u.to_unit(row["median"]))
    assert abs(f_med - e_med) < 0.1 * sd, (f_med, e_med, sd)
    assert abs((hi - lo) / (e_hi - e_lo) - 1.0) < 0.10, (hi - lo, e_hi - e_lo)
    assert fast.predictive is not None and fast.predictive.sizes["draw"] == 64
    assert fast.summary["emulator"]["check_max_sigma"][0]["psw_tof_s"] < 0.25


def test_the_command_uses_the_emulator_and_exact_keeps_the_mcmc(ptfe_strikes, tmp_path, monkeypatch):
    monkeypatch.setenv("GRANWAVE_CACHE_DIR", str(tmp_path / "cache"))
    f = tmp_path / "fit.toml"
    rows = "\n".join(f"[[data.strikes]]\npsw_tof_s = {s['psw_tof_s']!r}\npsw_ratio = {s['psw_ratio']!r}"
                     for s in ptfe_strikes)
    f.write_text('[base]\nwall = "ptfe"\nt_end = "1.0ms"\n[unknowns]\n"medium.youngs_modulus" = '
                 '{ range = ["1GPa", "3GPa"], prior = "log-uniform" }\n[sampler]\nseed = 1\nwalkers = 8\n'
                 f'steps = 30\n{rows}\n')
    runner = CliRunner()
    res = runner.invoke(app, ["fit", str(f), "--json", "--no-progress"])
    assert res.exit_code == 0, res.output
    fast = json.loads(res.stdout)
    assert fast["method"] == "emulator" and fast["emulator"]["built_now"]
    assert (tmp_path / "cache" / "emulators" / f"{fast['emulator']['key']}.npz").is_file()
    res = runner.invoke(app, ["fit", str(f), "--json", "--no-progress", "--exact"])
    assert res.exit_code == 0, res.output
    exact = json.loads(res.stdout)
    assert "method" not in exact and exact["sampler"]["name"] == "emcee.EnsembleSampler"
    e, g = exact["unknowns"]["medium.youngs_modulus"], fast["unknowns"]["medium.youngs_modulus"]
    assert e["low"] < g["median"] < e["high"]


def test_more_unknowns_than_the_emulator_serves_are_refused(ptfe_strikes, cache):
    spec = FitSpec.from_dict({"base": PTFE, "data": {"strikes": ptfe_strikes},
                              "unknowns": {"medium.youngs_modulus": {"range": ["1GPa", "3GPa"]},
                                           "medium.damping": {"range": [0, 60]},
                                           "striker.velocity": {"range": [0.3, 0.6]},
                                           "chain.damping": {"range": [0, 10]}}})
    with pytest.raises(NotEmulable, match="4 unknowns"):
        fast_fit(spec, cache=cache, fallback=False)


def test_an_emulator_survives_its_file(wall_emulator, tmp_path):
    path = wall_emulator.save(tmp_path / "e.npz")
    back = Emulator.load(path)
    assert back.key == wall_emulator.key
    for a, b in zip(back.maps, wall_emulator.maps, strict=True):
        np.testing.assert_array_equal(a.coef, b.coef)
        np.testing.assert_array_equal(a.state, b.state)
        np.testing.assert_array_equal(a.error_max, b.error_max)


def test_a_wall_fixes_its_effective_modulus_and_the_summary_says_so(wall_spec, cache):
    """Two walls of the same E / (1 - nu^2) and different nu give the same features (the claim the
    summary's effective modulus rests on); a different E* does not."""
    def features(e, nu):
        mats = user_materials({"block": {"density": 2151, "youngs_modulus": e, "poisson_ratio": nu,
                                         "wall_damping": 16.5}})
        return quantities_of(run_batch([build_run({"wall": "block", "t_end": "1.0ms"}, mats)])[0].metrics)

    a = features(1.8e9, 0.46)
    b = features(1.8e9 * (1 - 0.30 ** 2) / (1 - 0.46 ** 2), 0.30)
    c = features(1.8e9 * 1.01, 0.46)
    np.testing.assert_allclose(b[:4], a[:4], rtol=1e-9)
    assert abs(c[0] - a[0]) > 1e3 * abs(b[0] - a[0]) + 1e-12
    summary = fast_fit(wall_spec, cache=cache, fallback=False).summary
    e, eff = summary["unknowns"]["medium.youngs_modulus"], summary["derived"]["medium.effective_modulus"]
    assert eff["poisson_ratio"] == 0.46
    for k in ("low", "median", "high"):
        assert eff[k] == pytest.approx(e[k] / (1 - 0.46 ** 2), rel=1e-12)


def test_degenerate_unknowns_are_named():
    spec = FitSpec.from_dict({"base": PTFE, "data": {"strikes": [{"psw_tof_s": 6.3e-4}, {"psw_tof_s": 6.31e-4}]},
                              "unknowns": {"medium.youngs_modulus": {"range": ["1GPa", "3GPa"]},
                                           "medium.damping": {"range": [0, 60]}}})
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 1, 2000)
    tied = np.column_stack([x, 0.5 * x + 0.01 * rng.normal(size=x.size)])
    free = np.column_stack([x, rng.uniform(0, 1, x.size)])
    (w,) = degeneracy_warnings(spec, tied)
    assert "medium.youngs_modulus and medium.damping are nearly degenerate" in w
    assert degeneracy_warnings(spec, free) == []


class _TwoSharpModes:
    """A stand-in for the emulated posterior: two modes far narrower than the grid's cells."""

    evaluations = 0

    def __call__(self, z):
        lp = np.logaddexp(-0.5 * ((z[:, 0] - 0.2) / 1e-5) ** 2, -0.5 * ((z[:, 0] - 0.8) / 1e-5) ** 2)
        return lp, np.zeros(len(z), dtype=bool)

    def unresolved_best(self):
        return -np.inf


class _OneMode(_TwoSharpModes):
    def __call__(self, z):
        return -0.5 * ((z[:, 0] - 0.3) / 0.01) ** 2, np.zeros(len(z), dtype=bool)


def test_the_grid_refuses_modes_it_does_not_resolve():
    with pytest.raises(NotEmulable, match="too coarsely"):
        grid_posterior(_TwoSharpModes(), 1)
    g = grid_posterior(_OneMode(), 1)  # a resolved mode: the grid's quantiles are the Gaussian's
    np.testing.assert_allclose(g.quantiles(0, [0.025, 0.5, 0.975]), 0.3 + 0.01 * np.array([-1.96, 0, 1.96]),
                               atol=2e-4)


def test_a_wall_fit_with_e_and_nu_unknown_names_the_degeneracy_and_fixes_the_effective_modulus(
        ptfe_strikes, cache):
    """medium.poisson_ratio as an unknown: a wall's features fix E / (1 - nu^2), not E and nu."""
    spec = FitSpec.from_dict({"base": PTFE, "data": {"strikes": ptfe_strikes}, "sampler": {"seed": 1},
                              "unknowns": {"medium.youngs_modulus": {"range": ["1GPa", "3GPa"], "prior": "log-uniform"},
                                           "medium.poisson_ratio": {"range": [0.3, 0.49]}}})
    run = spec.dataset_run(0)
    nu0 = run.medium.material.poisson_ratio
    assert apply(run, {"medium.poisson_ratio": 0.3}).medium.material.poisson_ratio == 0.3
    s = fast_fit(spec, cache=cache, fallback=False).summary
    assert s["method"] == "emulator"
    assert any("medium.youngs_modulus and medium.poisson_ratio are nearly degenerate" in w for w in s["warnings"])
    e, nu, eff = (s["unknowns"]["medium.youngs_modulus"], s["unknowns"]["medium.poisson_ratio"],
                  s["derived"]["medium.effective_modulus"])
    truth = 1.5e9 / (1 - nu0 ** 2)
    assert eff["low"] < truth < eff["high"] and eff["poisson_ratio"] is None
    width = (eff["high"] - eff["low"]) / eff["median"]
    assert width < 0.25 * (e["high"] - e["low"]) / e["median"]  # E* is fixed, E only along nu
    assert nu["high"] - nu["low"] > 0.5 * (0.49 - 0.3)  # nu itself hardly constrained
    # the same combination from the draws, computed here independently
    x = np.asarray(fast_fit(spec, cache=cache, fallback=False, predictive=0).samples)[:, 0, :]
    np.testing.assert_allclose(np.quantile(x[:, 0] / (1 - x[:, 1] ** 2), 0.5), eff["median"], rtol=2e-3)


def test_the_fit_repeats_the_plasticity_warning_of_its_forward_runs_once(ptfe_strikes, cache):
    import warnings

    from granwave.core.errors import PlasticityWarning
    from granwave.solver.simulate import simulate

    spec = _one_unknown(ptfe_strikes)
    s = fast_fit(spec, cache=cache, fallback=False).summary
    said = [w for w in s["warnings"] if "yield onset" in w]
    assert len(said) == 1 and said[0].startswith("the model at the best fit warns: peak contact pressure"), said
    run = spec.runs(np.array([[s["unknowns"]["medium.youngs_modulus"]["map"]]]), spec.dataset_run(0), 0)[0]
    with warnings.catch_warnings(record=True) as caught:  # (the same run, simulated here)
        warnings.simplefilter("always")
        simulate(run, record="sensors")
    (w,) = [w for w in caught if issubclass(w.category, PlasticityWarning)]
    assert said[0].endswith(str(w.message))


def test_the_exact_fit_suggests_fewer_steps_when_the_chain_is_many_autocorrelation_times(ptfe_strikes,
                                                                                         monkeypatch):
    from granwave.study.inverse import mcmc

    assert mcmc.shorter_run(1000, 250, 5.0) == 400  # 50 x 5 / 0.75 = 333 -> 400
    assert mcmc.shorter_run(1000, 250, 10.0) == 700  # the shipped fit's tau of 9-10 steps
    assert mcmc.shorter_run(1000, 250, 12.0) is None  # 800: saves less than a quarter
    assert mcmc.shorter_run(1000, 250, float("nan")) is None
    spec = _one_unknown(ptfe_strikes)  # 8 walkers x 30 steps: tau is never measured that short
    monkeypatch.setattr(mcmc, "MIN_TAU_MULTIPLE", 1)
    monkeypatch.setattr(mcmc, "_autocorr", lambda sampler, burn: np.array([1.5]))
    s = mcmc.fit(spec, predictive=0).summary
    assert not [w for w in s["warnings"] if "autocorrelation times long" in w]  # 30 steps: 100 is not fewer
    spec = FitSpec.from_dict({**spec.raw, "sampler": {"seed": 1, "walkers": 8, "steps": 400}})
    s = mcmc.fit(spec, predictive=0).summary
    (line,) = [w for w in s["warnings"] if "autocorrelation times long" in w]
    assert "[sampler] steps = 100 would give" in line, line
    assert sum("yield onset" in w for w in s["warnings"]) == 1


def test_the_fit_command_does_not_import_dask_unless_its_sampler_asks(tmp_path):
    """In its own process the command hides dask from xarray (~0.3-0.5 s of imports) where the
    exact fit would run on local cores; a Dask executor keeps it."""
    import os
    import subprocess
    import sys

    from granwave.present.cli.fit import _local

    probe = ("import sys\nsys.argv = ['granwave', 'fit', sys.argv[1], '--json']\n"
             "from granwave.present.cli import main\ntry:\n    main()\nexcept SystemExit as e:\n"
             "    assert e.code in (None, 0), e.code\nprint('DASK', 'dask.base' in sys.modules)\n")
    env = dict(os.environ, GRANWAVE_CACHE_DIR=str(tmp_path))
    proc = subprocess.run([sys.executable, "-c", probe, str(example_path("fit_wall.toml"))], env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.rstrip().endswith("DASK False")
    summary = json.loads(proc.stdout.rstrip().rpartition("\nDASK")[0])
    assert summary["method"] == "emulator"
    assert _local(example_path("fit_wall.toml"))
    f = tmp_path / "dask.toml"
    f.write_text('[sampler]\nexecutor = "dask"\n')
    assert not _local(f)
    f.write_text('[sampler]\nexecutor = "local"\n')
    assert _local(f)


def test_the_warm_command_imports_no_xarray_and_reads_the_traces_once(tmp_path):
    """A second ``granwave fit fit_wall.toml --json`` (the emulator and the traces' features cached)
    imports neither xarray, pandas nor pint, nor scipy.linalg for numba's BLAS probe, and prints
    what the first printed."""
    import os
    import subprocess
    import sys

    probe = ("import sys\nsys.argv = ['granwave', 'fit', sys.argv[1], '--json']\n"
             "from granwave.present.cli import main\ntry:\n    main()\nexcept SystemExit as e:\n"
             "    assert e.code in (None, 0), e.code\n"
             "print('HEAVY', sorted(m for m in ('xarray', 'pandas', 'pint', 'dask', 'scipy.linalg')\n"
             "                      if sys.modules.get(m)))\n")
    env = dict(os.environ, GRANWAVE_CACHE_DIR=str(tmp_path))
    out = []
    for _ in range(2):
        proc = subprocess.run([sys.executable, "-c", probe, str(example_path("fit_wall.toml"))], env=env,
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-2000:]
        text, _, heavy = proc.stdout.rstrip().rpartition("\nHEAVY ")
        out.append((json.loads(text), heavy))
    (first, heavy_first), (second, heavy_second) = out
    assert "xarray" in heavy_first  # (the traces were read: the check can fail)
    assert heavy_second == "[]", heavy_second
    assert len(list((tmp_path / "emulators").glob("features-*.json"))) == 1
    assert first["method"] == second["method"] == "emulator" and not second["emulator"]["built_now"]
    for key in ("unknowns", "features", "derived", "warnings", "n_strikes", "evaluations"):
        assert first[key] == second[key], key


def test_the_features_of_a_traces_file_are_kept_by_its_bytes_and_read_options(tmp_path):
    import shutil

    from granwave.study.inverse.cache import features_key

    shutil.copy(example_path("strikes_ptfe.csv"), tmp_path / "strikes.csv")
    fit_file = tmp_path / "fit.toml"
    fit_file.write_text(example_path("fit_wall.toml").read_text().replace("strikes_ptfe.csv", "strikes.csv"))
    cache = tmp_path / "cache"
    plain = FitSpec.from_toml(fit_file).data
    first = FitSpec.from_toml(fit_file, features_cache=cache).data
    (kept,) = cache.glob("features-*.json")
    second = FitSpec.from_toml(fit_file, features_cache=cache).data
    for d in (first, second):
        assert d.strikes == plain.strikes and d.mean == plain.mean and d.sem == plain.sem
    opts = {"file": "strikes.csv"}  # (the [data] table: its name is not in the key, its bytes are)
    key = features_key(tmp_path / "strikes.csv", opts, "force")
    assert kept.name == f"features-{key}.json"
    assert features_key(tmp_path / "strikes.csv", {**opts, "k_sigma": 6.0}, "force") != key
    assert features_key(tmp_path / "strikes.csv", opts, "velocity") != key
    with open(tmp_path / "strikes.csv", "a") as fh:
        fh.write("\n")
    assert features_key(tmp_path / "strikes.csv", opts, "force") != key
    kept.write_text("{not json")  # (a damaged file: read again, and kept anew)
    (tmp_path / "strikes.csv").write_bytes(example_path("strikes_ptfe.csv").read_bytes())
    assert FitSpec.from_toml(fit_file, features_cache=cache).data.strikes == plain.strikes
    assert json.loads(kept.read_text())["key"] == key
    blocked = tmp_path / "a_file"
    blocked.write_text("")
    assert FitSpec.from_toml(fit_file, features_cache=blocked).data.strikes == plain.strikes  # (not kept)


def test_numba_loads_without_its_blas_probe_and_scipy_linalg_stays_importable():
    """The command's own process skips numba's probe of SciPy's BLAS; afterwards scipy.linalg
    imports and numba's np.dot (which needs BLAS) compiles and agrees with NumPy's."""
    import subprocess
    import sys

    code = ("import sys\nfrom granwave.present.cli import _common\n_common.STANDALONE = True\n"
            "_common.numba_without_blas_probe()\nprint('linalg' , 'scipy.linalg' in sys.modules)\n"
            "import numba.np.arraymath as am\nprint('blas', am._HAVE_BLAS)\n"
            "import numpy as np, numba, scipy.linalg\n"
            "f = numba.njit(lambda a, b: np.dot(a, b))\na = np.arange(6.0).reshape(2, 3)\n"
            "print('dot', bool(np.allclose(f(a, a.T), a @ a.T)), scipy.linalg.norm(a) > 0)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split("\n")[:3] == ["linalg False", "blas False", "dot True True"], out.stdout
