"""Coverage of the fit's 95 % intervals on a linear model: the Jeffreys t against granwave's t.

Run ``python benchmarks/likelihood_coverage.py`` (about a minute; ``--reps`` data sets per row,
3000 by default). Each row: ``n`` strikes of ``p`` correlated Gaussian features (covariance
``I + 0.5``), their means moved linearly by ``d`` unknowns (a random design, the same for both
likelihoods), a flat prior and the posterior on a grid; printed: the fraction of the 95 %
intervals of each unknown that hold the truth (binomial se 0.4 % at 3000). The Jeffreys t has
``n - p`` degrees of freedom and scale ``C / n x (n - 1) / (n - p)``; granwave's
(:class:`granwave.study.inverse.mcmc.DataSetLikelihood`) ``nu = n - 2 p + 2 d - 1`` and
``C / n x (n - 1) / nu``.
"""

from __future__ import annotations

import argparse

import numpy as np

from granwave.study.inverse import FitSpec
from granwave.study.inverse.mcmc import DataSetLikelihood

NAMES = ("psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio")
ROWS = ((8, 4, 1), (8, 2, 1), (8, 2, 2), (8, 4, 2), (10, 4, 2), (12, 3, 1), (16, 4, 1))


def _jeffreys(x: np.ndarray, models: np.ndarray) -> np.ndarray:
    n, p = x.shape
    nu = n - p
    cov = np.cov(x.T) / n * (n - 1) / nu
    r = models - x.mean(0)
    return -0.5 * (nu + p) * np.log1p(np.einsum("ni,ij,nj->n", r, np.linalg.inv(cov), r) / nu)


def _granwave(x: np.ndarray, models: np.ndarray, d: int) -> np.ndarray:
    p = x.shape[1]
    spec = FitSpec.from_dict({"base": {"wall": "ptfe"},
                              "unknowns": {"medium.youngs_modulus": {"range": ["0.5GPa", "5GPa"]}},
                              "data": {"strikes": [dict(zip(NAMES[:p], r, strict=True)) for r in x],
                                       "speed_scatter": 0}})
    return DataSetLikelihood(spec.datasets[0], unknowns=d).batch(models)


def coverage(n: int, p: int, d: int, reps: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    a = rng.normal(0.0, 0.8, (p, d)) + np.eye(p, d)
    chol = np.linalg.cholesky(np.eye(p) + 0.5 * np.ones((p, p)))
    g = np.linspace(-6.0, 6.0, 241 if d == 1 else 121)
    grid = np.stack(np.meshgrid(*([g] * d), indexing="ij"), -1).reshape(-1, d)
    models = grid @ a.T
    hits = np.zeros((2, d))
    for _ in range(reps):
        x = (chol @ rng.normal(size=(p, n))).T
        for i, lp in enumerate((_jeffreys(x, models), _granwave(x, models, d))):
            w = np.exp(lp - lp.max()).reshape((g.size,) * d)
            for j in range(d):
                c = np.cumsum(w.sum(axis=tuple(k for k in range(d) if k != j)))
                lo, hi = np.interp([0.025, 0.975], c / c[-1], g)
                hits[i, j] += lo <= 0.0 <= hi
    return hits[0] / reps, hits[1] / reps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3000)
    args = ap.parse_args()
    print(f"95 % coverage, {args.reps} data sets per row (binomial se {100 * (0.95 * 0.05 / args.reps) ** 0.5:.1f} %)")
    print("strikes n, features p, unknowns d | Jeffreys t | granwave's t")
    for n, p, d in ROWS:
        jeff, ours = coverage(n, p, d, args.reps, 1000 * n + 10 * p + d)
        show = lambda c: " / ".join(f"{100 * v:.1f} %" for v in c)  # noqa: E731
        print(f"{n}, {p}, {d} | {show(jeff)} | {show(ours)}", flush=True)


if __name__ == "__main__":
    main()
