"""Simulation-based calibration (issue 21, section 1): the rank statistic, the batch of synthetic
strike sets, and a small SBC of the fast fit (the full one: benchmarks/sbc_fast_fit.py)."""

from __future__ import annotations

import importlib.util
import warnings
from pathlib import Path

import numpy as np
import pytest

from granwave.study.inverse.calibration import coverage, rank_test, sbc_rank
from granwave.study.inverse.synthetic import synthetic_strike_sets, synthetic_strikes

LAB = {"noise": 0.004, "bits": 12, "rate": "2MHz", "speed_scatter": 0.0045, "pre_trigger": "100us"}
PTFE = {"wall": "ptfe", "t_end": "1.0ms"}
SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "sbc_fast_fit.py"


def _conjugate_sbc(n: int, draws: int, shrink: float, seed: int = 0):
    """SBC of the normal model theta ~ N(0, 1), y ~ N(theta, 1): the exact posterior is
    N(y / 2, 1 / 2); ``shrink`` < 1 narrows the posterior (a miscalibrated one)."""
    rng = np.random.default_rng(seed)
    theta = rng.standard_normal(n)
    y = theta + rng.standard_normal(n)
    sd = shrink * np.sqrt(0.5)
    post = y[:, None] / 2 + sd * rng.standard_normal((n, draws))
    ranks = [sbc_rank(p, t) for p, t in zip(post, theta, strict=True)]
    inside = np.abs(theta - y / 2) <= 1.959964 * sd
    return ranks, inside


def test_the_rank_test_passes_an_exact_posterior_and_fails_a_narrow_one():
    ranks, inside = _conjugate_sbc(2000, 199, 1.0)
    r = rank_test(ranks, 199, bins=20)
    assert sum(r["counts"]) == 2000 and r["dof"] == 19 and r["expected"] == 100
    assert r["p_value"] > 1e-3
    c = coverage(inside)
    assert c["ci95"][0] < 0.95 < c["ci95"][1]
    assert c["nominal_se"] == pytest.approx(np.sqrt(0.95 * 0.05 / 2000))
    ranks, inside = _conjugate_sbc(2000, 199, 0.7)  # overconfident: the truths pile up at the ends
    r = rank_test(ranks, 199, bins=20)
    assert r["p_value"] < 1e-6
    assert r["counts"][0] > 2 * r["expected"] and r["counts"][-1] > 2 * r["expected"]
    assert coverage(inside)["ci95"][1] < 0.93


def test_every_rank_once_fills_the_bins_evenly():
    r = rank_test(np.arange(4000), 3999, bins=20)
    assert r["counts"] == [200] * 20 and r["chi2"] == 0.0 and r["p_value"] == pytest.approx(1.0)
    assert sbc_rank([1.0, 2.0, 3.0], 0.5) == 0 and sbc_rank([1.0, 2.0, 3.0], 2.5) == 2
    with pytest.raises(ValueError, match="ranks"):
        rank_test([5], 4)


def test_a_batch_of_strike_sets_is_synthetic_strikes_bit_for_bit():
    values = [{"medium.youngs_modulus": 1.5e9}, {"medium.youngs_modulus": 3e9}]
    sets = synthetic_strike_sets(PTFE, values, 4, seed=3, **LAB)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # (PTFE's plasticity onset)
        for k, (v, got) in enumerate(zip(values, sets, strict=True)):
            one = synthetic_strikes(PTFE, 4, values=v, seed=np.random.default_rng([3, k]), **LAB)
            np.testing.assert_array_equal(got.signal.values, one.signal.values)
            assert got.attrs["synthetic_velocity_m_per_s"] == one.attrs["synthetic_velocity_m_per_s"]
    assert not np.array_equal(sets[0].signal.values, sets[1].signal.values)


def test_a_small_sbc_of_the_fast_fit_is_not_absurd(tmp_path):
    """20 layer-thickness data sets: most inverted, coverage not absurd (the 200-set figures are in
    docs/inverse.md)."""
    spec = importlib.util.spec_from_file_location("sbc_fast_fit", SCRIPT)
    sbc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(sbc)
    out = sbc.run_case("layer", 20, 5, 10, str(tmp_path), lambda line: None)
    assert out["inverted"] >= 12
    (u,) = out["unknowns"].values()
    assert sum(u["ranks"]["counts"]) == out["inverted"]
    assert u["coverage"]["fraction"] >= 0.7
    assert u["ranks"]["p_value"] > 1e-4
