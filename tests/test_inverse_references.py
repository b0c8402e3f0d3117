"""Reference specimens and nuisance unknowns in ``granwave fit`` (issue 11, section 4), the
Student-t likelihood against SciPy's densities, the speed-scatter floor, published means as data,
multi-modal posteriors, and the paper's own measurements inverted."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from granwave.config import build_run
from granwave.config.paths import apply
from granwave.core.errors import InputError
from granwave.metrics import dynamic_ratio
from granwave.solver.batch import run_batch
from granwave.study.inverse import FeatureLikelihood, FitSpec, fit
from granwave.study.inverse.mcmc import DataSetLikelihood, floor_fraction, modes
from granwave.study.inverse.spec import DataSet

E_TRUE = 1.5e9  # the specimen: a PTFE-like polymer wall [Pa]
E_BEADS_TRUE = 190e9  # the lab's beads are 5 % softer than the model's 200 GPa
T_END = "1.2ms"
NOISE = {"psw_tof_s": 1.5e-6, "psw_ratio": 0.003, "ssw_tof_s": 1.5e-6, "ssw_ratio": 0.003}


def _features(run_table: dict, n: int, seed: int, features=("psw_tof_s", "psw_ratio")) -> list[dict]:
    """``n`` strikes of the features of the run table with the lab's (softer) beads, AC-coupled."""
    run = apply(build_run(run_table), {"chain.youngs_modulus": E_BEADS_TRUE})
    (r,) = run_batch([run])
    m = dict(r.metrics)
    m["psw_ratio"], m["ssw_ratio"] = dynamic_ratio(m, "psw"), dynamic_ratio(m, "ssw")
    rng = np.random.default_rng(seed)
    return [{f: m[f] + rng.normal(0.0, NOISE[f]) for f in features} for _ in range(n)]


@pytest.fixture(scope="module")
def biased():
    """A specimen (PTFE-like wall, E_TRUE) and a steel reference block, both measured with the
    softer beads."""
    specimen = _features({"wall": "ptfe", "wall_modulus": E_TRUE, "t_end": T_END}, 8, 1)
    steel = _features({"wall": "steel_440c", "t_end": T_END}, 8, 3)
    return specimen, steel


def _fit_dict(specimen, unknowns=None, references=(), steps=80) -> dict:
    d = {"base": {"wall": "ptfe", "t_end": T_END},
         "unknowns": {"medium.youngs_modulus": {"range": ["0.5GPa", "5GPa"], "prior": "log-uniform"},
                      **(unknowns or {})},
         "data": {"strikes": specimen},
         "sampler": {"walkers": 16, "steps": steps, "seed": 5}}
    if references:
        d["reference"] = list(references)
    return d


def test_a_biased_set_up_misleads_without_a_reference(biased):
    specimen, _ = biased
    e = fit(FitSpec.from_dict(_fit_dict(specimen))).summary["unknowns"]["medium.youngs_modulus"]
    assert not e["low"] < E_TRUE < e["high"]  # the 5 % bead modulus bias is not in the error bars


def test_the_reference_calibrates_the_set_up_and_the_specimen_is_recovered(biased):
    specimen, steel = biased
    d = _fit_dict(specimen, {"chain.youngs_modulus": {"range": ["170GPa", "230GPa"]}},
                  [{"name": "steel block", "wall": "steel_440c", "strikes": steel}], steps=120)
    spec = FitSpec.from_dict(d)
    assert [u.role for u in spec.unknowns] == ["specimen", "set-up"]
    assert spec.datasets[1].run_table["wall"] == "steel_440c" and "wall_modulus" not in spec.datasets[1].run_table
    result = fit(spec).summary
    e = result["unknowns"]["medium.youngs_modulus"]
    beads = result["unknowns"]["chain.youngs_modulus"]
    assert e["low"] < E_TRUE < e["high"], e
    assert beads["low"] < E_BEADS_TRUE < beads["high"] and beads["role"] == "set-up"
    assert result["nuisances"] == ["chain.youngs_modulus"]
    (ref,) = result["references"]
    assert ref["name"] == "steel block" and set(ref["predicted"]) == {"psw_tof_s", "psw_ratio"}
    for f, obs in ref["observed"].items():  # the reference is reproduced by the shared set-up
        assert abs(ref["predicted"][f] - obs) < 3 * ref["sigma"][f]


def test_a_discrepancy_scale_learned_on_the_reference_is_carried(biased):
    """A TOF scale factor learned on the steel block (the softer beads make every TOF ~1.4-2 %
    long) moves the specimen's modulus toward the truth."""
    specimen, steel = biased
    plain = fit(FitSpec.from_dict(_fit_dict(specimen))).summary["unknowns"]["medium.youngs_modulus"]
    d = _fit_dict(specimen, {"discrepancy.psw_tof_s.scale": {"range": [0.95, 1.05]}},
                  [{"wall": "steel_440c", "strikes": steel}], steps=120)
    result = fit(FitSpec.from_dict(d)).summary
    scale = result["unknowns"]["discrepancy.psw_tof_s.scale"]
    assert scale["role"] == "discrepancy" and scale["unit"] == "1"
    assert 1.01 < scale["median"] < 1.03  # the steel TOF is ~2 % longer than the model's
    e = result["unknowns"]["medium.youngs_modulus"]
    assert abs(np.log(e["median"] / E_TRUE)) < abs(np.log(plain["median"] / E_TRUE))


# ------------------------------------------------------------------------------------------------
# the likelihood


def _dataset(strikes, **data) -> DataSet:
    spec = FitSpec.from_dict({"base": {"wall": "ptfe"},
                              "unknowns": {"medium.youngs_modulus": {"range": ["0.5GPa", "5GPa"]}},
                              "data": {"strikes": strikes, "speed_scatter": 0, **data}})
    return spec.datasets[0]


def test_one_feature_is_a_student_t_with_n_minus_1_degrees_of_freedom():
    x = np.array([6.40e-4, 6.43e-4, 6.38e-4, 6.45e-4, 6.41e-4])
    dl = DataSetLikelihood(_dataset([{"psw_tof_s": v} for v in x]))
    sem = x.std(ddof=1) / np.sqrt(x.size)
    m = np.linspace(6.3e-4, 6.5e-4, 7)
    ours = np.array([dl(np.array([v])) for v in m])
    ref = stats.t(df=x.size - 1, loc=x.mean(), scale=sem).logpdf(m)
    assert np.allclose(ours - ours[0], ref - ref[0], rtol=0, atol=1e-9)


def test_correlated_features_are_a_multivariate_t():
    rng = np.random.default_rng(4)
    v = rng.normal(0, 1, 9)  # a shared (speed-like) term correlates the two TOFs
    rows = [{"psw_tof_s": 6.4e-4 + 2e-6 * a + 0.5e-6 * rng.normal(),
             "ssw_tof_s": 7.5e-4 + 2.4e-6 * a + 0.5e-6 * rng.normal()} for a in v]
    ds = _dataset(rows)
    x = np.array([[r["psw_tof_s"], r["ssw_tof_s"]] for r in rows])
    n, p = x.shape
    pts = x.mean(0) + rng.normal(0, 2e-6, (6, 2))
    for d, nu in ((1, n - 2 * p + 1), (2, n - 1)):  # one unknown moves the two features; two do
        dl = DataSetLikelihood(ds, unknowns=d)
        assert dl.mode == "full" and dl.dof[0] == nu
        ref = stats.multivariate_t(loc=x.mean(0), shape=np.cov(x.T) / n * (n - 1) / nu, df=nu)
        ours = np.array([dl(q) for q in pts])
        theirs = ref.logpdf(pts)
        assert np.allclose(ours - ours[0], theirs - theirs[0], atol=1e-9)
    # ignoring the correlation gives a different likelihood
    diag = DataSetLikelihood(_dataset(rows, covariance="diagonal"), unknowns=1)
    assert diag.mode == "diagonal"
    assert not np.allclose(np.array([diag(q) for q in pts]) - diag(pts[0]), ours - ours[0], atol=1e-3)


def _coverage(p: int, n: int, d: int, reps: int, rng, told: int | None = None) -> np.ndarray:
    """The coverage of each unknown's 95 % interval (flat prior, a grid posterior) of a model linear
    in ``d`` unknowns, ``p`` correlated Gaussian features, ``n`` strikes, the truth at 0; the
    likelihood told ``told`` unknowns (default ``d``)."""
    a = rng.normal(0.0, 0.8, (p, d)) + np.eye(p, d)
    chol = np.linalg.cholesky(np.eye(p) + 0.5 * np.ones((p, p)))
    g = np.linspace(-6.0, 6.0, 241 if d == 1 else 121)
    grid = np.stack(np.meshgrid(*([g] * d), indexing="ij"), -1).reshape(-1, d)
    names = ["psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio"][:p]
    inside = np.zeros(d)
    for _ in range(reps):
        x = (chol @ rng.normal(size=(p, n))).T
        dl = DataSetLikelihood(_dataset([dict(zip(names, row, strict=True)) for row in x], speed_scatter=0),
                               unknowns=d if told is None else told)
        w = np.exp(dl.batch(grid @ a.T) - dl.batch(grid @ a.T).max()).reshape((g.size,) * d)
        for j in range(d):
            c = np.cumsum(w.sum(axis=tuple(k for k in range(d) if k != j)))
            lo, hi = np.interp([0.025, 0.975], c / c[-1], g)
            inside[j] += lo <= 0.0 <= hi
    return inside / reps


@pytest.mark.parametrize(("p", "n", "d"), [(4, 8, 1), (2, 8, 2), (4, 10, 2)])
def test_the_likelihood_gives_intervals_of_their_nominal_coverage(p, n, d):
    # the check SBC makes of a fit, on a linear model: 600 data sets give a binomial se of 0.9 %,
    # so 95 % +- 2.7 % (3 se) must hold
    cover = _coverage(p, n, d, 600, np.random.default_rng(100 * p + n + d))
    assert np.all(np.abs(cover - 0.95) < 0.027), cover


def test_a_likelihood_told_too_many_unknowns_is_overconfident():
    # what the test above would catch: the t of as many unknowns as features (nu = n - 1, scale
    # C / n), used where one unknown moves 4 features, leaves the lack-of-fit dimensions'
    # uncertainty of the covariance out (as the Jeffreys t of nu = n - p does: 84 %)
    cover = _coverage(4, 8, 1, 300, np.random.default_rng(7), told=4)
    assert cover[0] < 0.92, cover


def test_the_speed_scatter_sets_a_floor_under_a_suspiciously_small_scatter():
    rows = [{"psw_tof_s": 6.4e-4 + d} for d in (0.0, 1e-9, -1e-9, 2e-9)]
    ds = _dataset(rows, speed_scatter=0.0045)
    tight = DataSetLikelihood(ds)  # no model sensitivity given: the strikes' own scatter
    assert tight.sigma[0] == pytest.approx(ds.data.sem["psw_tof_s"], rel=1e-12)
    floored = DataSetLikelihood(ds, {"psw_tof_s": -1.3e-4})  # d TOF / d ln v of a PTFE wall
    # per strike 1.3e-4 s x 0.45 % of the speed, at the 5 % quantile of a variance of 3 degrees
    # of freedom (chi-square 0.3518 / 3), over sqrt(4) strikes
    q = stats.chi2.ppf(0.05, 3) / 3
    assert floored.sigma[0] == pytest.approx(1.3e-4 * 0.0045 * math.sqrt(q) / 2, rel=0.01)


def test_the_model_sensitivity_to_the_speed_enters_the_likelihood():
    rows = [{"psw_tof_s": 6.46e-4 + d, "psw_ratio": 0.349 + 1e-4 * k}
            for k, d in enumerate((0.0, 1e-9, -1e-9, 2e-9))]
    spec = FitSpec.from_dict({"base": {"wall": "ptfe", "wall_modulus": "1.5GPa", "t_end": T_END},
                              "unknowns": {"medium.youngs_modulus": {"range": ["0.5GPa", "5GPa"]}},
                              "data": {"strikes": rows}})
    like = FeatureLikelihood(spec)
    # a faster strike arrives sooner: TOF ~ v^(-1/5) for a solitary wave, ~ -0.2 x 0.65 ms
    sens_floor = like.sets[0].sigma[0] * np.sqrt(len(rows) / floor_fraction(len(rows) - 1)) / 0.0045
    assert 0.6e-4 < sens_floor < 2.5e-4


# ------------------------------------------------------------------------------------------------
# published means, the paper's measurements


def test_published_means_are_data():
    d = {"base": {"wall": "ptfe", "t_end": T_END},
         "unknowns": {"medium.youngs_modulus": {"range": ["0.3GPa", "20GPa"], "prior": "log-uniform"}},
         "data": {"mean": {"psw_tof_s": "0.616ms", "psw_ratio": 0.421},
                  "sem": {"psw_tof_s": "0.003ms", "psw_ratio": 0.01}, "strikes_count": 5}}
    spec = FitSpec.from_dict(d)
    assert spec.data.mean["psw_tof_s"] == pytest.approx(6.16e-4) and spec.data.n["psw_ratio"] == 5
    assert spec.data.strikes == ()
    dl = DataSetLikelihood(spec.datasets[0])
    assert list(dl.dof) == [4, 4] and dl.mode == "diagonal"


def test_the_paper_steel_tof_inverts_to_the_root_of_the_model_curve():
    """The measured steel TOF of Sec. V.A (0.483 ms) alone, inverted for the wall modulus: the
    fit's median equals the root of granwave's TOF(E) = 0.483 ms found by bisection on direct
    runs (a second method), far below the block's 200 GPa: the model's TOF is 4.5 % short on
    steel (docs/validation.md), which a reference specimen calibrates away."""
    base = {"wall": "steel_440c", "t_end": "1.5ms"}
    d = {"base": {**base, "wall_modulus": "60GPa"},
         "unknowns": {"medium.youngs_modulus": {"range": ["20GPa", "400GPa"], "prior": "log-uniform"}},
         "data": {"mean": {"psw_tof_s": "0.483ms"}, "sem": {"psw_tof_s": "0.001ms"}, "strikes_count": 5},
         "sampler": {"walkers": 12, "steps": 80, "seed": 1}}
    result = fit(FitSpec.from_dict(d)).summary["unknowns"]["medium.youngs_modulus"]
    run = build_run(base)

    def tof(e: float) -> float:
        (r,) = run_batch([apply(run, {"medium.youngs_modulus": e})])
        return r.metrics["psw_tof_s"]

    lo, hi = 20e9, 400e9
    for _ in range(30):
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if tof(mid) > 4.83e-4 else (lo, mid)
    assert result["low"] < np.sqrt(lo * hi) < result["high"]
    assert 30e9 < result["median"] < 80e9


# ------------------------------------------------------------------------------------------------
# multi-modality, bad input


def test_modes_of_a_bimodal_and_a_unimodal_sample():
    rng = np.random.default_rng(0)
    two = np.concatenate([rng.normal(0.3, 0.03, 2000), rng.normal(0.7, 0.03, 1500)])
    found = modes(two)
    assert len(found) == 2 and abs(found[0] - 0.3) < 0.03 and abs(found[1] - 0.7) < 0.03
    assert len(modes(rng.normal(0.5, 0.1, 3000))) == 1
    assert len(modes(rng.uniform(0, 1, 3000))) == 1  # a flat posterior is not multi-modal


def _bad(d):
    with pytest.raises(InputError) as e:
        FitSpec.from_dict(d)
    return str(e.value)


def test_reference_and_nuisance_errors_are_one_line(biased):
    specimen, steel = biased
    d = _fit_dict(specimen, {"discrepancy.psw_tof_s.scale": {"range": [0.9, 1.1]}})
    assert "learned from [[reference]]" in _bad(d)
    d = _fit_dict(specimen, references=[{"strikes": steel}])
    assert "reference[0]: name its known medium" in _bad(d)
    d = _fit_dict(specimen, {"discrepancy.ssw_ratio.offset": {"range": [-0.1, 0.1]}},
                  [{"wall": "steel_440c", "strikes": steel}])
    assert "ssw_ratio is not a fitted feature" in _bad(d)
    d = _fit_dict(specimen, {"discrepancy.psw_tof_s.gain": {"range": [0.9, 1.1]}})
    assert "discrepancy.FEATURE.KIND" in _bad(d)
    d = _fit_dict(specimen, {"discrepancy.psw_tof_s.scale": {"range": [-1, 1.1]}},
                  [{"wall": "steel_440c", "strikes": steel}])
    assert "give LO > 0" in _bad(d)
    d = _fit_dict(specimen, {"chain.youngs_modulus": {"range": ["150GPa", "190GPa"]}})
    msg = _bad(d)
    assert "excludes the value [base] starts from (200" in msg and "\n" not in msg
    d = _fit_dict(specimen)
    d["data"] = {"mean": {"psw_tof_s": 6e-4}, "strikes_count": 5}
    assert "mean" in _bad(d) and "sem" in _bad(d)
    d["data"] = {"mean": {"psw_tof_s": 6e-4}, "sem": {"psw_tof_s": 1e-6}, "strikes_count": 1}
    assert "strikes_count" in _bad(d)
    d["data"] = {"strikes": specimen, "speed_scatter": 2}
    assert "speed_scatter" in _bad(d)
    d = _fit_dict(specimen, references=[{"wall": "steel_440c", "strikes": steel, "colour": 1}])
    assert "reference[0]" in _bad(d) and "colour" in _bad(d)


def test_a_dask_cluster_gives_the_same_chain(biased):
    """The batches on a Dask cluster's worker processes: the same samples, bit for bit."""
    specimen, steel = biased
    d = _fit_dict(specimen, references=[{"wall": "steel_440c", "strikes": steel}], steps=6)
    d["sampler"] = {"walkers": 8, "steps": 6, "seed": 2, "start": "prior"}
    local = fit(FitSpec.from_dict(d))
    d["sampler"]["executor"] = "dask"
    spec = FitSpec.from_dict(d)
    remote = fit(spec, threads=2)
    assert remote.summary["sampler"]["executor"] == "dask"
    assert np.array_equal(local.samples, remote.samples)
    assert remote.summary["evaluations"] == local.summary["evaluations"]
    d["sampler"]["executor"] = "ssh:host"
    assert "sampler.executor" in _bad(d)
    d["sampler"]["executor"] = "cluster"
    assert "tcp://HOST:PORT" in _bad(d)


def test_the_shipped_fit_examples():
    """fit_wall.toml on strikes_ptfe.csv (simulated at E = 1.8 GPa, gamma_w = 16.51 kg/s) finds
    them (a short chain here); fit_paper_ptfe.toml parses with its steel reference."""
    from dataclasses import replace

    from granwave.core.examples import example_path
    from granwave.study.inverse import SamplerSettings

    spec = FitSpec.from_toml(example_path("fit_wall.toml"))
    assert spec.data.n["psw_tof_s"] == 8 and spec.data.covariance is not None
    result = fit(replace(spec, sampler=SamplerSettings(walkers=12, steps=80, burn=30, seed=1))).summary
    e, g = result["unknowns"]["medium.youngs_modulus"], result["unknowns"]["medium.damping"]
    assert e["low"] < 1.8e9 < e["high"] and g["low"] < 16.51 < g["high"]
    paper = FitSpec.from_toml(example_path("fit_paper_ptfe.toml"))
    assert [d.name for d in paper.datasets] == ["specimen", "steel block"]
    assert [u.role for u in paper.unknowns] == ["specimen", "discrepancy", "discrepancy"]
