"""Simulation-based calibration (SBC) of a fit: rank statistics and interval coverage.

For truths drawn from the prior and data simulated from each, a calibrated posterior puts the truth
at a uniformly distributed rank among its draws (Talts et al. 2018, arXiv:1804.06788) and inside
its 95 % interval 95 % of the time. :func:`sbc_rank` is the rank of one truth, :func:`rank_test`
the chi-square test of a rank histogram's uniformity, :func:`coverage` the fraction of intervals
holding their truths with its binomial uncertainty. ``benchmarks/sbc_fast_fit.py`` runs the
calibration of the fast fit.
"""

from __future__ import annotations

import math

import numpy as np


def sbc_rank(draws: np.ndarray, truth: float) -> int:
    """The number of posterior ``draws`` below ``truth`` (0 to ``len(draws)``)."""
    return int(np.sum(np.asarray(draws, dtype=float) < truth))


def rank_test(ranks, n_draws: int, bins: int = 20) -> dict:
    """The histogram of SBC ``ranks`` (each in 0..``n_draws``) over ``bins`` equal bins and the
    chi-square test of its uniformity (``bins - 1`` degrees of freedom).

    Returns ``{"counts", "expected", "chi2", "dof", "p_value"}``; ``n_draws + 1`` should be a
    multiple of ``bins`` (else the bins hold unequal numbers of ranks, and the test is biased).
    """
    from scipy.stats import chi2 as chi2_dist  # (lazy: scipy.stats costs ~2 s at import; only here)

    ranks = np.asarray(ranks, dtype=int)
    if ranks.size == 0:
        raise ValueError("ranks: none given")
    if np.any((ranks < 0) | (ranks > n_draws)):
        raise ValueError(f"ranks: must lie in 0..{n_draws}")
    counts = np.bincount(ranks * bins // (n_draws + 1), minlength=bins)
    expected = ranks.size / bins
    chi2 = float(np.sum((counts - expected) ** 2) / expected)
    return {"counts": counts.tolist(), "expected": expected, "chi2": chi2, "dof": bins - 1,
            "p_value": float(chi2_dist.sf(chi2, bins - 1))}


def coverage(inside, level: float = 0.95) -> dict:
    """The fraction of intervals holding their truth (``inside``: booleans), the binomial standard
    error at the nominal ``level`` (sqrt(level (1 - level) / n)) and the exact (Clopper-Pearson)
    95 % interval of the observed fraction."""
    from scipy.stats import binomtest  # (lazy: as in rank_test)

    inside = np.asarray(inside, dtype=bool)
    n, k = int(inside.size), int(inside.sum())
    ci = binomtest(k, n).proportion_ci(0.95)
    return {"n": n, "covered": k, "fraction": k / n, "nominal": level,
            "nominal_se": math.sqrt(level * (1.0 - level) / n), "ci95": [float(ci.low), float(ci.high)]}


__all__ = ["coverage", "rank_test", "sbc_rank"]
