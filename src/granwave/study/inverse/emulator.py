"""The fast fit: an emulator of the feature map over the prior box, and the posterior on a grid.

Emulator. For each data set (the specimen, every reference) the fitted features are functions of
the unknowns its run depends on (all but the discrepancy terms for the specimen, the set-up ones
for a reference). In the sampling coordinates ``z`` of those unknowns (the unit box: linear in the
value, or in its logarithm for a log-uniform prior) the box is cut into ``cells`` per dimension,
and each cell holds a tensor Chebyshev interpolant (:mod:`numpy.polynomial.chebyshev`) through
``nodes`` Chebyshev points of the first kind per dimension: a spectral element. The exact runs at
the nodes, at :data:`VALIDATION_POINTS` random points and the two runs of the speed-scatter floor
go through one :func:`granwave.solver.batch.run_batch` call. The emulated quantities are the four
fitted features with the ratios both of total and of dynamic forces (:data:`QUANTITIES`), so that
one emulator serves any data of the set-up.

A feature that vanishes somewhere in the box (an SSW that does not stand out) is emulated only in
the cells where every node has it (``state`` 1); a cell where no node has it is ``absent`` (-1),
one where some do is ``partial`` (0). A validation point where the exact run lacks a feature that
its cell claims demotes the cell to partial, and so does an interpolant that does not converge
(its highest coefficients above :data:`UNRESOLVED_TAIL` of the feature's range: a jump, where the
detected PSW changes from one wave to another). The fit treats a point whose cell does not emulate a
fitted feature as the exact likelihood treats a run without it (``log L = -inf``), and refuses
(falls back to the exact fit) when the posterior comes near such a cell: where a feature appears,
only the exact model can say.

Error bound. At the validation points (fresh exact runs, not nodes) the worst and the RMS error of
every quantity are stored; the worst is added in quadrature to the variance of the likelihood's
mean, like a model discrepancy. It is an estimate over :data:`VALIDATION_POINTS` points, not a
proof: the fit therefore checks the emulator again against exact runs at its MAP, its median and
the posterior-predictive draws.

Cache. ``$XDG_CACHE_HOME/granwave/emulators/KEY.npz`` (``~/.cache/granwave/...`` without the
variable; ``$GRANWAVE_CACHE_DIR/emulators`` where that is set), KEY a hash of the granwave
version, the user materials, every data set's run table, the emulated unknowns with their ranges
and priors, and the emulator's layout: not of the data, so a new data set of the same set-up
reuses it (:func:`cache_key`).

Posterior. With at most :data:`MAX_UNKNOWNS` unknowns the posterior is evaluated on a dense grid of
the unit box, zoomed onto the box of the points that hold all but :data:`GRID_TAIL` of the mass
until it stops shrinking; its quantiles are those of the grid's marginals (no Monte Carlo
error), and independent draws from the grid (uniform within a cell) stand in for the chain. emcee on the emulator would
add sampling noise and cost for nothing at this dimension.

Refusals (:class:`NotEmulable`; :func:`fast_fit` then runs the exact fit, with a warning): more
than :data:`MAX_UNKNOWNS` unknowns; an observed feature outside the emulated range; the emulator's
error above :data:`MAX_ERROR_SIGMA` of a feature's noise; the posterior near a cell that does not
emulate a fitted feature, or such a cell whose nodes (exact runs) fit within
:data:`LACKING_MARGIN` of the emulator's best log posterior; a final grid with a cell holding
more than :data:`MAX_CELL_MASS` of a marginal; the exact check off by more than
:data:`CHECK_SIGMA` sigma or lacking a feature. An unknown at the edge of its box is warned
about, not refused: the emulator covers the box up to its edges (the nodes cluster there), and
the exact fit shares the box.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.polynomial import chebyshev

from granwave._version import __version__
from granwave.config.paths import apply
from granwave.core.serialize import jsonable
from granwave.metrics import dynamic_ratio
from granwave.solver.batch import run_batch  # (the one batch entrance: the nodes' exact runs)
from granwave.study.inverse.cache import cache_dir
from granwave.study.inverse.mcmc import (
    LEVEL,
    PRIOR_LIKE,
    SENSITIVITY_STEP,
    DataSetLikelihood,
    FeatureLikelihood,
    FitResult,
    _reach_warnings,
    _show,
    data_set_summary,
    degeneracy_warnings,
    density_modes,
    derived_quantities,
    fit,
    forward_warnings,
)
from granwave.study.inverse.predictive import PREDICTIVE_DRAWS, pick_draws, predictive_of
from granwave.study.inverse.spec import FIT_FEATURES, FitSpec

#: what the emulator holds per data set: the features, the ratios also of dynamic forces (":ac")
QUANTITIES = ("psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio", "psw_ratio:ac", "ssw_ratio:ac")
#: (cells per dimension, Chebyshev nodes per cell and dimension) by the number of emulated unknowns
LAYOUT = {0: (1, 1), 1: (8, 12), 2: (4, 8), 3: (2, 8)}
#: a cell whose Chebyshev coefficients of the two highest degrees sum to more than this fraction of
#: the quantity's range over the box does not resolve it (measured: <= 1e-3 where smooth, ~0.1
#: across the jump of a layered cap's PSW TOF where the PSW and SSW merge)
UNRESOLVED_TAIL = 1e-2
#: fresh exact runs (random points of the box) that measure the emulator's error
VALIDATION_POINTS = 32
#: the fast fit serves at most this many unknowns (discrepancy terms included)
MAX_UNKNOWNS = 3
#: refuse when the emulator's worst error exceeds this fraction of a feature's noise (sigma):
#: added in quadrature it would widen the posterior by more than 8 %
MAX_ERROR_SIGMA = 0.4
#: refuse when the exact check at the posterior differs from the emulator by more than this (sigma)
CHECK_SIGMA = 0.25
#: the grid zooms onto the box of the points that hold all but this fraction of the mass (the
#: Student-t likelihood has heavy tails: a drop in log posterior would zoom too little)
GRID_TAIL = 1e-5
#: refuse when, at the nodes of the cells that do not emulate a fitted feature, the exact log
#: posterior comes within this of the emulator's best (the exact model might fit better there)
LACKING_MARGIN = 10.0
#: grid points per dimension, by the number of unknowns
GRID_POINTS = {1: 2001, 2: 201, 3: 41}
#: refuse when one cell of the final grid holds more than this of a marginal's mass (a mode the
#: grid does not resolve: a Gaussian with 1 cell per standard deviation puts 38 % in its top cell;
#: the three-unknown paper fit has 1.75 cells per sd, and its quantiles agree with emcee's)
MAX_CELL_MASS = 0.4
#: draws from the grid posterior kept as the "chain"
DRAWS = 4000
#: a MAP closer than this (in z) to an edge of the box is warned about
EDGE = 0.005
#: the version of the cache file's layout
FORMAT = 2
PRESENT, PARTIAL, ABSENT = 1, 0, -1
#: the arrays of a :class:`FeatureMap` kept in the cache file
FIELDS = ("coef", "state", "low", "high", "error_max", "error_rms", "sensitivity", "node_values")


class NotEmulable(Exception):
    """The fast fit cannot answer this fit honestly; the message says why (one line)."""


def quantity(feature: str, coupling: str) -> str:
    """The emulated quantity of a fitted feature under the data's coupling."""
    return f"{feature}:ac" if coupling == "ac" and feature.endswith("_ratio") else feature


def quantities_of(metrics: dict | None) -> np.ndarray:
    """The :data:`QUANTITIES` of one run's metrics (NaN where absent or failed)."""
    out = np.full(len(QUANTITIES), np.nan)
    if metrics is None:
        return out
    for k, q in enumerate(QUANTITIES):
        v = dynamic_ratio(metrics, q.split("_")[0]) if q.endswith(":ac") else metrics.get(q)
        if v is not None and math.isfinite(v):
            out[k] = v
    return out


def _emulated(spec: FitSpec) -> list[int]:
    return [j for j, u in enumerate(spec.unknowns) if u.role != "discrepancy"]


def key_fields(spec: FitSpec) -> dict:
    """What the emulator depends on: the version, the materials, every data set's run table, the
    emulated unknowns with their priors, the layout. Not the data."""
    return {"format": FORMAT, "granwave": __version__, "materials": spec.raw.get("materials", {}),
            "runs": [ds.run_table for ds in spec.datasets],
            "unknowns": [{"path": u.path, "range": [u.low, u.high], "prior": u.prior, "mean": u.mean, "std": u.std}
                         for u in (spec.unknowns[j] for j in _emulated(spec))],
            "layout": {str(k): v for k, v in LAYOUT.items()}, "validation": VALIDATION_POINTS,
            "speed_step": SENSITIVITY_STEP}


def cache_key(spec: FitSpec) -> str:
    """The hash of :func:`key_fields` that names the emulator's cache file."""
    text = json.dumps(jsonable(key_fields(spec)), sort_keys=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:24]


# ------------------------------------------------------------------------------------------------
# one data set's feature map: piecewise tensor Chebyshev


def _node_points(d: int, cells: int, nodes: int) -> np.ndarray:
    """The nodes in z, shape (cells**d, nodes**d, d), cells and nodes in C order."""
    u = (chebyshev.chebpts1(nodes) + 1.0) / 2.0
    c = np.indices((cells,) * d).reshape(d, -1).T
    k = np.indices((nodes,) * d).reshape(d, -1).T
    return (c[:, None, :] + u[k][None, :, :]) / cells


@dataclass
class FeatureMap:
    """The emulated quantities of one data set over the unit box of its unknowns ``dims``.

    ``coef`` (quantity, cell, coefficient; NaN where the cell does not emulate the quantity),
    ``state`` (quantity, cell: :data:`PRESENT`, :data:`PARTIAL`, :data:`ABSENT`), ``low`` /
    ``high`` the range over the present nodes, ``error_max`` / ``error_rms`` at the validation
    points (NaN: none fell in a present cell), ``sensitivity`` d quantity / d ln v at the start.
    """

    dims: tuple[int, ...]
    cells: int
    nodes: int
    coef: np.ndarray
    state: np.ndarray
    low: np.ndarray
    high: np.ndarray
    error_max: np.ndarray
    error_rms: np.ndarray
    sensitivity: np.ndarray
    #: the exact quantities at the nodes (cell, node, quantity), NaN where absent
    node_values: np.ndarray

    @classmethod
    def from_nodes(cls, dims, cells: int, nodes: int, values: np.ndarray, sensitivity: np.ndarray) -> FeatureMap:
        """The interpolants through ``values`` (cell, node, quantity) at :func:`_node_points`."""
        d = len(dims)
        vinv = np.linalg.inv(chebyshev.chebvander(chebyshev.chebpts1(nodes), nodes - 1))
        f = values.reshape((cells ** d,) + (nodes,) * d + (len(QUANTITIES),))
        for axis in range(1, d + 1):
            f = np.moveaxis(np.tensordot(vinv, f, axes=([1], [axis])), 0, axis)
        coef = np.moveaxis(f.reshape(cells ** d, nodes ** d, -1), -1, 0)
        finite = np.isfinite(values)  # (cell, node, quantity)
        state = np.where(finite.all(axis=1), PRESENT, np.where(finite.any(axis=1), PARTIAL, ABSENT)).T
        present = np.where((state.T == PRESENT)[:, None, :], values, np.nan)
        have = ~np.isnan(present)
        low = np.where(have.any(axis=(0, 1)), np.where(have, present, np.inf).min(axis=(0, 1)), np.nan)
        high = np.where(have.any(axis=(0, 1)), np.where(have, present, -np.inf).max(axis=(0, 1)), np.nan)
        if d:  # a cell whose interpolant does not converge (a jump: the PSW taken for another wave)
            top = np.indices((nodes,) * d).reshape(d, -1).max(axis=0) >= nodes - 2
            tail = np.abs(np.where(np.isnan(coef), 0.0, coef)[:, :, top]).sum(axis=2)
            scale = np.where(np.isfinite(high - low) & (high > low), high - low, np.inf)[:, None]
            state = np.where((state == PRESENT) & (tail > UNRESOLVED_TAIL * scale), PARTIAL, state)
        coef = np.where((state == PRESENT)[:, :, None], coef, np.nan)
        nan = np.full(len(QUANTITIES), np.nan)
        return cls(tuple(dims), cells, nodes, coef, state.astype(np.int8), low, high, nan, nan.copy(),
                   np.asarray(sensitivity, dtype=float), np.asarray(values, dtype=float))

    def locate(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(flat cell index, local coordinate in [-1, 1]) of points ``z`` (N, unknowns)."""
        zi = np.clip(np.asarray(z, dtype=float)[:, list(self.dims)], 0.0, 1.0) * self.cells
        c = np.minimum(np.floor(zi), self.cells - 1).astype(int)
        flat = np.ravel_multi_index(c.T, (self.cells,) * len(self.dims)) if self.dims else \
            np.zeros(len(zi), dtype=int)
        return flat, 2.0 * (zi - c) - 1.0

    def __call__(self, z: np.ndarray, which: list[int], chunk: int = 8192) -> np.ndarray:
        """The quantities ``which`` (indices in :data:`QUANTITIES`) at ``z`` (N, unknowns):
        (N, len(which)), NaN where the cell does not emulate one."""
        z = np.atleast_2d(z)
        out = np.empty((len(z), len(which)))
        coef = self.coef[which]  # (quantity, cell, coefficient)
        for s in range(0, len(z), chunk):
            cell, t = self.locate(z[s:s + chunk])
            basis = np.ones((len(cell), 1))
            for k in range(len(self.dims)):
                v = chebyshev.chebvander(t[:, k], self.nodes - 1)
                basis = (basis[:, :, None] * v[:, None, :]).reshape(len(cell), -1)
            # the points cell by cell: each cell's coefficients once, not copied per point (3x faster)
            order = np.argsort(cell, kind="stable")
            by_cell = cell[order]
            starts = np.flatnonzero(np.r_[True, by_cell[1:] != by_cell[:-1]])
            block = out[s:s + chunk]
            for a, b in zip(starts, np.r_[starts[1:], len(order)], strict=True):
                idx = order[a:b]  # (einsum, not BLAS: small products, no thread start-up)
                block[idx] = np.einsum("nk,qk->nq", basis[idx], coef[:, by_cell[a]])
        return out

    def usable(self, z: np.ndarray, which: list[int]) -> np.ndarray:
        """Whether the cell of each point emulates every quantity ``which``."""
        cell, _ = self.locate(np.atleast_2d(z))
        return np.all(self.state[which][:, cell] == PRESENT, axis=0)

    def validate(self, z: np.ndarray, exact: np.ndarray) -> None:
        """Compare with exact ``exact`` (N, quantity) at ``z``: the error per quantity over the
        points of present cells; a present cell whose exact run lacks the quantity turns partial."""
        cell, _ = self.locate(z)
        emulated = self(z, list(range(len(QUANTITIES))))
        for q in range(len(QUANTITIES)):
            inside = self.state[q][cell] == PRESENT
            lost = inside & ~np.isfinite(exact[:, q])
            self.state[q][cell[lost]] = PARTIAL
            self.coef[q][cell[lost]] = np.nan
            ok = inside & np.isfinite(exact[:, q])
            if not self.dims:
                self.error_max[q] = self.error_rms[q] = 0.0 if np.isfinite(self.low[q]) else np.nan
            elif ok.any():
                err = np.abs(emulated[ok, q] - exact[ok, q])
                self.error_max[q], self.error_rms[q] = float(err.max()), float(np.sqrt(np.mean(err ** 2)))


# ------------------------------------------------------------------------------------------------
# the emulator of a fit: one map per data set, built once, cached


@dataclass
class Emulator:
    """The feature maps of a fit's data sets (see the module docstring)."""

    key: str
    maps: list[FeatureMap]
    build_time_s: float
    runs: int
    path: Path | None = None
    built_now: bool = False

    @classmethod
    def build(cls, spec: FitSpec, threads: int | None = None) -> Emulator:
        """Run the nodes, the validation points and the speed floor's runs (one batch) and fit."""
        t0 = time.perf_counter()
        ndim = len(spec.unknowns)
        key = cache_key(spec)
        rng = np.random.default_rng(int(key[:8], 16))
        z_check = rng.uniform(0.0, 1.0, (VALIDATION_POINTS, ndim))
        plans, runs = [], []
        for i in range(len(spec.datasets)):
            dims = tuple(j for j, _ in spec.model_unknowns(i))
            cells, nodes = LAYOUT[len(dims)]
            z = np.full((cells ** len(dims) * nodes ** len(dims), ndim), 0.5)
            if dims:
                z[:, list(dims)] = _node_points(len(dims), cells, nodes).reshape(-1, len(dims))
            checks = z_check if dims else z_check[:0]
            base = spec.dataset_run(i)
            v = base.striker.impact_velocity()
            speed = [apply(base, {"striker.velocity": v * (1.0 + k * SENSITIVITY_STEP)}) for k in (-1.0, 1.0)]
            first = len(runs)
            runs += spec.runs(_values(spec, z), base, i) + spec.runs(_values(spec, checks), base, i) + speed
            plans.append((dims, cells, nodes, first, len(z), checks))
        q = np.array([quantities_of(r.metrics) for r in run_batch(runs, threads=threads)])
        maps = []
        for dims, cells, nodes, first, n, checks in plans:
            lo, hi = q[first + n + len(checks)], q[first + n + len(checks) + 1]
            if np.isnan(lo).all() or np.isnan(hi).all():
                sens = np.full(len(QUANTITIES), np.nan)  # (a failed run: no floor, as speed_sensitivity)
            else:
                sens = np.where(np.isfinite(lo) & np.isfinite(hi), (hi - lo) / (2.0 * SENSITIVITY_STEP), 0.0)
            m = FeatureMap.from_nodes(dims, cells, nodes, q[first:first + n].reshape(cells ** len(dims), -1,
                                                                                       len(QUANTITIES)), sens)
            m.validate(checks, q[first + n:first + n + len(checks)])
            maps.append(m)
        return cls(key, maps, time.perf_counter() - t0, len(runs), built_now=True)

    def save(self, path: str | Path) -> Path:
        """Write the emulator to ``path`` (npz; written aside, then moved into place)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {"meta": np.array(json.dumps({"key": self.key, "format": FORMAT, "granwave": __version__,
                                               "build_time_s": self.build_time_s, "runs": self.runs,
                                               "quantities": QUANTITIES,
                                               "maps": [{"dims": m.dims, "cells": m.cells, "nodes": m.nodes}
                                                        for m in self.maps]}))}
        for i, m in enumerate(self.maps):
            for name in FIELDS:
                arrays[f"{name}_{i}"] = getattr(m, name)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
        self.path = path
        return path

    @classmethod
    def load(cls, path: str | Path) -> Emulator:
        """Read an emulator written by :meth:`save`."""
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            if meta.get("format") != FORMAT or tuple(meta.get("quantities", ())) != QUANTITIES:
                raise ValueError(f"{path}: an emulator of another format")
            maps = [FeatureMap(tuple(m["dims"]), m["cells"], m["nodes"],
                               *(z[f"{name}_{i}"] for name in FIELDS))
                    for i, m in enumerate(meta["maps"])]
        return cls(meta["key"], maps, float(meta["build_time_s"]), int(meta["runs"]), Path(path))


def emulator_for(spec: FitSpec, directory: str | Path | None = None, threads: int | None = None,
                 log: Callable[[str], None] | None = None) -> Emulator:
    """The cached emulator of ``spec``'s set-up and prior box, built (and cached) if there is none."""
    path = Path(directory or cache_dir()) / f"{cache_key(spec)}.npz"
    if path.is_file():
        try:
            return Emulator.load(path)
        except (OSError, ValueError, KeyError):  # (a damaged or foreign file: rebuilt below)
            pass
    if log is not None:
        log(f"building the emulator of this set-up and prior box (once; kept in {path})")
    emu = Emulator.build(spec, threads)
    try:
        emu.save(path)
    except OSError as e:  # (a read-only cache: the fit goes on with the emulator in memory)
        if log is not None:
            log(f"could not keep the emulator in {path}: {e}")
    return emu


def _values(spec: FitSpec, z: np.ndarray) -> np.ndarray:
    z = np.atleast_2d(z)
    return np.column_stack([u.to_value(z[:, j]) for j, u in enumerate(spec.unknowns)]) if len(z) else \
        np.zeros((0, len(spec.unknowns)))


# ------------------------------------------------------------------------------------------------
# the posterior on the emulator


class EmulatedPosterior:
    """The fit's log posterior in z with the emulator in place of the runs, vectorised.

    Per data set a :class:`~granwave.study.inverse.mcmc.DataSetLikelihood` whose variance holds
    the emulator's worst error (in quadrature); refuses (:class:`NotEmulable`) what the emulator
    cannot answer (module docstring).
    """

    def __init__(self, spec: FitSpec, emulator: Emulator):
        self.spec, self.emulator = spec, emulator
        self.which: list[list[int]] = []
        self.sets: list[DataSetLikelihood] = []
        self.discrepancy = [(j, u) for j, u in enumerate(spec.unknowns) if u.role == "discrepancy"]
        self.error: list[dict[str, float]] = []
        #: the likelihood's sigma of each feature without the emulator's error
        self.noise: list[dict[str, float]] = []
        named = len(spec.datasets) > 1
        for i, (ds, m) in enumerate(zip(spec.datasets, emulator.maps, strict=True)):
            data, where = ds.data, (f" of {ds.name}" if named else "")
            which = [QUANTITIES.index(quantity(f, data.coupling)) for f in data.features]
            sens = {} if np.isnan(m.sensitivity).all() else \
                {f: float(m.sensitivity[q]) for f, q in zip(data.features, which, strict=True)}
            moving = spec.unknowns_moving(i)
            plain = DataSetLikelihood(ds, sens, unknowns=moving)
            err = {}
            for f, q, sigma in zip(data.features, which, plain.sigma, strict=True):
                if not (m.state[q] == PRESENT).any():
                    raise NotEmulable(f"the model has no {f} anywhere in the prior box")
                lo, hi = self.reach(m, q, f)
                if not lo <= data.mean[f] <= hi:
                    raise NotEmulable(f"the observed {f}{where} ({_show(data.mean[f], _unit(f))}) lies outside the "
                                      f"emulated range ({_show(lo, _unit(f))} to {_show(hi, _unit(f))})")
                e = float(m.error_max[q])
                if not math.isfinite(e):
                    raise NotEmulable(f"the emulator's error in {f} is unmeasured (no validation point where it "
                                      "is present)")
                if e > MAX_ERROR_SIGMA * sigma:
                    raise NotEmulable(f"the emulator's error in {f} ({_show(e, _unit(f))}) exceeds "
                                      f"{MAX_ERROR_SIGMA:g} of the noise{where} ({_show(float(sigma), _unit(f))})")
                err[f] = e
            self.which.append(which)
            self.error.append(err)
            self.noise.append({f: float(x) for f, x in zip(data.features, plain.sigma, strict=True)})
            self.sets.append(DataSetLikelihood(ds, sens, {f: e ** 2 for f, e in err.items()}, moving))
        self.evaluations = 0

    def reach(self, m: FeatureMap, q: int, feature: str) -> tuple[float, float]:
        """The range of feature ``feature`` (quantity ``q`` of map ``m``) over the box, the
        discrepancy terms' boxes applied."""
        lo, hi = float(m.low[q]), float(m.high[q])
        for _, u in self.discrepancy:
            if u.feature == feature:
                if u.kind == "offset":
                    lo, hi = lo + u.low, hi + u.high
                else:
                    ends = [lo * u.low, lo * u.high, hi * u.low, hi * u.high]
                    lo, hi = min(ends), max(ends)
        return lo, hi

    def predict(self, z: np.ndarray, dataset: int) -> np.ndarray:
        """The emulated fitted features (N, features) of data set ``dataset``, discrepancy applied."""
        z = np.atleast_2d(z)
        out = self.emulator.maps[dataset](z, self.which[dataset])
        feats = self.spec.datasets[dataset].data.features
        for j, u in self.discrepancy:
            if u.feature in feats:
                k, x = feats.index(u.feature), u.to_value(z[:, j])
                out[:, k] = out[:, k] + x if u.kind == "offset" else out[:, k] * x
        return out

    def __call__(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(log posterior, whether an emulator cell lacks a fitted feature) at ``z`` (N, unknowns)."""
        z = np.atleast_2d(z)
        self.evaluations += len(z)
        lp = self.log_prior(z)
        lacking = np.zeros(len(z), dtype=bool)
        for d, dl in enumerate(self.sets):
            ok = self.emulator.maps[d].usable(z, self.which[d])
            lacking |= ~ok
            ll = np.full(len(z), -np.inf)
            if ok.any():
                ll[ok] = dl.batch(self.predict(z[ok], d))
            lp += ll
        return lp, lacking

    def log_prior(self, z: np.ndarray) -> np.ndarray:
        lp = np.zeros(len(z))
        for j, u in enumerate(self.spec.unknowns):
            lp += u.log_prior(z[:, j])
        return lp

    def unresolved_best(self) -> float:
        """An upper bound of the exact log posterior at the nodes of the cells that do not emulate
        a fitted feature (the exact runs there; -inf where a run lacks a fitted feature): each data
        set alone, the discrepancy terms at their best, the prior and the other data sets left out
        (each term is <= 0)."""
        best = -np.inf
        for d, (m, dl) in enumerate(zip(self.emulator.maps, self.sets, strict=True)):
            bad = ~np.all(m.state[self.which[d]] == PRESENT, axis=0)
            if not bad.any() or not m.dims:
                continue
            exact = m.node_values[bad].reshape(-1, len(QUANTITIES))[:, self.which[d]]
            finite = np.all(np.isfinite(exact), axis=1)
            if finite.any():
                best = max(best, float(np.max(self._best_over_discrepancy(exact[finite], d, dl))))
        return best

    def _best_over_discrepancy(self, exact: np.ndarray, d: int, dl: DataSetLikelihood) -> np.ndarray:
        """log L of data set ``d`` at the features ``exact`` (rows), the discrepancy terms at their
        best on a scan of their boxes (21 points each)."""
        feats = self.spec.datasets[d].data.features
        disc = [(j, u) for j, u in self.discrepancy if u.feature in feats]
        if not disc:
            return dl.batch(exact)
        axes = [np.linspace(0.0, 1.0, 21)] * len(disc)
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(disc))
        best = np.full(len(exact), -np.inf)
        for g in grid:
            x = exact.copy()
            for (_, u), t in zip(disc, g, strict=True):
                k, v = feats.index(u.feature), float(u.to_value(t))
                x[:, k] = x[:, k] + v if u.kind == "offset" else x[:, k] * v
            best = np.maximum(best, dl.batch(x))
        return best


@dataclass
class GridPosterior:
    """The posterior on the final grid: ``lo`` / ``width`` of its box, ``n`` points per
    dimension (cell centres), ``log_prob`` over the grid (C order), the points evaluated."""

    lo: np.ndarray
    width: np.ndarray
    n: int
    log_prob: np.ndarray
    evaluated: int

    def axis(self, j: int) -> np.ndarray:
        return self.lo[j] + (np.arange(self.n) + 0.5) * self.width[j] / self.n

    def points(self) -> np.ndarray:
        axes = [self.axis(j) for j in range(len(self.lo))]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(self.lo))

    def weights(self) -> np.ndarray:
        w = np.exp(self.log_prob - self.log_prob.max())
        return w / w.sum()

    def marginal(self, j: int) -> np.ndarray:
        """The mass of each grid column of unknown ``j`` (sums to 1)."""
        w = self.weights().reshape((self.n,) * len(self.lo))
        return w.sum(axis=tuple(k for k in range(len(self.lo)) if k != j))

    def resolution(self, j: int) -> float:
        """The marginal standard deviation of unknown ``j`` in grid cells."""
        x, w = self.axis(j), self.marginal(j)
        mean = float(np.sum(w * x))
        return float(np.sqrt(np.sum(w * (x - mean) ** 2) + (self.width[j] / self.n) ** 2 / 12.0)
                     / (self.width[j] / self.n))

    def quantiles(self, j: int, q) -> np.ndarray:
        """Quantiles of the marginal of unknown ``j`` in z (the mass of a cell spread over it)."""
        marginal = self.marginal(j)
        edges = self.lo[j] + np.arange(self.n + 1) * self.width[j] / self.n
        return np.interp(q, np.concatenate([[0.0], np.cumsum(marginal)]), edges)

    def draws(self, rng, n: int) -> np.ndarray:
        """``n`` independent draws (z): a grid cell by its mass, uniform within it."""
        cells = rng.choice(self.log_prob.size, size=n, p=self.weights())
        h = self.width / self.n
        return self.points()[cells] + (rng.uniform(size=(n, len(self.lo))) - 0.5) * h


def grid_posterior(post: EmulatedPosterior, ndim: int, stages: int = 8, points: int | None = None) -> GridPosterior:
    """The posterior on a grid of the unit box, zoomed (see the module docstring); ``points`` per
    dimension (default :data:`GRID_POINTS`). ``post`` may be any callable of z returning (log
    posterior, lacking) with an ``unresolved_best()``."""
    n = points or GRID_POINTS[ndim]
    lo, width = np.zeros(ndim), np.ones(ndim)
    evaluated = 0
    for stage in range(stages):
        g = GridPosterior(lo, width, n, np.zeros(0), 0)
        lp, lacking = post(g.points())
        evaluated += lp.size
        top = lp.max()
        if not np.isfinite(top):
            raise NotEmulable("no point of the prior box reproduces the fitted features on the emulator")
        if stage == 0 and post.unresolved_best() > top - LACKING_MARGIN:
            raise NotEmulable("a fit as good as the best may lie where the emulator does not resolve a fitted "
                              "feature (it appears, vanishes or jumps there)")
        h = width / n
        pts = g.points()
        w = np.exp(lp - top)
        order = np.argsort(-w)
        mass = np.cumsum(w[order]) / w.sum()
        hi_pts = pts[order[:int(np.searchsorted(mass, 1.0 - GRID_TAIL)) + 1]]
        a, b = hi_pts.min(axis=0) - 1.5 * h, hi_pts.max(axis=0) + 1.5 * h
        near = np.all((pts >= a) & (pts <= b), axis=1)
        if (lacking & near).any():
            raise NotEmulable("the posterior reaches a part of the box that the emulator does not resolve (a "
                              "fitted feature appears, vanishes or jumps there)")
        a, b = np.clip(a, 0.0, 1.0), np.clip(b, 0.0, 1.0)
        if stage == stages - 1 or np.all(b - a >= 0.7 * width):
            g = GridPosterior(lo, width, n, lp, evaluated)
            top_cell = max(float(g.marginal(j).max()) for j in range(ndim))
            if top_cell > MAX_CELL_MASS:
                raise NotEmulable(f"the grid resolves the posterior too coarsely (one cell holds "
                                  f"{100 * top_cell:.0f} % of a marginal: separate sharp modes?)")
            return g
        lo, width = a, np.maximum(b - a, 1e-12)
    raise AssertionError("unreachable")  # pragma: no cover


def _unit(feature: str) -> str:
    return FIT_FEATURES[feature]


def _fast(spec: FitSpec, directory, threads, log, predictive: int) -> FitResult:
    t0 = time.perf_counter()
    ndim = len(spec.unknowns)
    if ndim > MAX_UNKNOWNS:
        raise NotEmulable(f"{ndim} unknowns: the emulator serves 1 to {MAX_UNKNOWNS}")
    emu = emulator_for(spec, directory, threads, log)
    post = EmulatedPosterior(spec, emu)
    grid = grid_posterior(post, ndim)
    q = (1.0 - LEVEL) / 2.0
    rng = np.random.default_rng(spec.sampler.seed)
    z = grid.draws(rng, DRAWS)
    lp = post(z)[0]
    z_map = grid.points()[int(np.argmax(grid.log_prob))]
    z_median = np.array([float(grid.quantiles(j, 0.5)) for j in range(ndim)])
    values = _values(spec, z)[:, None, :]  # (draw, 1 "walker", unknown)
    # the check: exact runs at the MAP, the median and the posterior-predictive draws
    like = FeatureLikelihood(spec, threads)
    check_z = np.vstack([z_map, z_median])
    check_v = _values(spec, check_z)
    picked, rows = pick_draws(values, lp[:, None], predictive, spec.sampler.seed) if predictive > 0 else \
        (np.zeros((0, 2), dtype=int), np.zeros((0, ndim)))
    predicted = like.predict(np.vstack([check_v, rows]))  # (one batch: the check's runs and the draws')
    exact = [[None if p is None else like.with_discrepancy(p, row) for p, row in zip(preds[:2], check_v, strict=True)]
             for preds in predicted]
    ppc = predictive_of(like, picked, rows, [preds[2:] for preds in predicted]) if predictive > 0 else None
    drawn = z[picked[:, 0]]
    deviation: list[dict[str, float]] = []
    for d, ds in enumerate(spec.datasets):
        emulated = post.predict(np.vstack([check_z, drawn]), d)
        worst = {}
        for k, f in enumerate(ds.data.features):
            got = [np.nan if p is None or p.get(f) is None else p[f] for p in exact[d]]
            if ppc is not None:
                got += list(ppc.feature(f)[d])
            got = np.asarray(got, dtype=float)
            if not np.all(np.isfinite(got)):
                raise NotEmulable(f"the exact model lacks {f} at {int(np.sum(~np.isfinite(got)))} of "
                                  f"{len(got)} posterior points")
            sigma = post.noise[d][f]
            worst[f] = float(np.max(np.abs(got - emulated[:, k])) / sigma) if sigma > 0 else 0.0
            if worst[f] > CHECK_SIGMA:
                raise NotEmulable(f"at the posterior the emulator's {f} is off the exact model by "
                                  f"{worst[f]:.2f} sigma (more than {CHECK_SIGMA:g})")
        deviation.append(worst)
    warnings: list[str] = list(spec.data.notes) + [f"{r.name}: {n}" for r in spec.references for n in r.data.notes]
    unknowns: dict[str, dict] = {}
    best = _values(spec, z_map)[0]
    for j, u in enumerate(spec.unknowns):
        lo_, med, hi_ = (float(u.to_value(x)) for x in grid.quantiles(j, [q, 0.5, 1.0 - q]))
        unknowns[u.path] = {"median": med, "low": lo_, "high": hi_, "map": float(best[j]), "unit": u.unit,
                            "role": u.role}
        peaks = density_modes(grid.axis(j), grid.marginal(j))
        if len(peaks) > 1:
            shown = ", ".join(_show(float(u.to_value(m)), u.unit) for m in peaks)
            warnings.append(f"{u.path}: the posterior is multi-modal (modes near {shown}): the data admit "
                            "several values; the interval spans them")
        spread = float(np.std(z[:, j])) / u.prior_std_unit()
        if spread > PRIOR_LIKE:
            warnings.append(f"{u.path}: the posterior is nearly its prior (std {spread:.2f} of the prior's): the "
                            "data hardly constrain it")
        if min(z_map[j], 1.0 - z_map[j]) < EDGE:
            warnings.append(f"{u.path}: the best point lies at the edge of the prior box "
                            f"({_show(float(best[j]), u.unit)}): the truth may lie outside; widen the range")
    warnings.extend(degeneracy_warnings(spec, z))
    warnings.extend(forward_warnings(spec, best, like))
    sets = []
    for i, (ds, dl) in enumerate(zip(spec.datasets, like.sets, strict=True)):
        predicted = {f: (None if exact[i][0] is None or exact[i][0].get(f) is None else float(exact[i][0][f]))
                     for f in ds.data.features}
        m = emu.maps[i]
        reach = {f: list(post.reach(m, qq, f)) for f, qq in zip(ds.data.features, post.which[i], strict=True)}
        sets.append(data_set_summary(ds, dl, predicted))
        warnings.extend(_reach_warnings(ds, sets[-1]["sigma"], predicted, reach, len(spec.datasets) > 1))
    wall = time.perf_counter() - t0  # (the emulator read, the grid, the check runs, the summary)
    summary = {
        "unknowns": unknowns,
        "nuisances": [u.path for u in spec.unknowns if u.role != "specimen"],
        "level": LEVEL,
        "features": {k: sets[0][k] for k in ("observed", "sigma", "predicted", "likelihood")},
        "references": sets[1:],
        "evaluations": int(like.evaluations),
        "wall_time_s": float(wall),
        "autocorr_time": {u.path: 1.0 for u in spec.unknowns},
        "effective_samples": {u.path: float(DRAWS) for u in spec.unknowns},
        "acceptance_fraction": 1.0,
        "method": "emulator",
        "sampler": {"name": "grid posterior on the emulator", "grid_points": grid.n, "evaluated": grid.evaluated,
                    "cells_per_sd": {u.path: grid.resolution(j) for j, u in enumerate(spec.unknowns)},
                    "draws": DRAWS, "seed": spec.sampler.seed},
        "emulator": {"file": None if emu.path is None else str(emu.path), "key": emu.key, "built_now": emu.built_now,
                     "build_time_s": emu.build_time_s, "build_runs": emu.runs,
                     "error_max": [dict(e) for e in post.error],
                     "check_max_sigma": deviation},
        "derived": derived_quantities(spec, unknowns, values[:, 0, :], best),
        "n_strikes": sets[0]["n_strikes"],
        "warnings": warnings,
    }
    return FitResult(spec, summary, values, lp[:, None], 0, np.ones(1), ppc)


def fast_fit(spec: FitSpec, *, cache: str | Path | None = None, threads: int | None = None,
             log: Callable[[str], None] | None = None, fallback: bool = True, progress: bool = False,
             predictive: int = PREDICTIVE_DRAWS) -> FitResult:
    """The posterior of ``spec`` on its emulator (built and cached on first use), checked by exact runs.

    Parameters
    ----------
    spec : FitSpec
        The parsed fit file.
    cache : path, optional
        The emulators' folder (default :func:`cache_dir`).
    threads : int, optional
        Kernel threads of the exact runs.
    log : callable, optional
        Called with a line when the emulator is built (it takes seconds, once).
    fallback : bool
        Where the emulator cannot answer (:class:`NotEmulable`), run the exact fit
        (:func:`granwave.study.inverse.fit`) with a warning saying why; False: raise.
    progress : bool
        The exact fit's progress bar, if it runs.
    predictive : int
        Posterior-predictive draws (exact runs; they also check the emulator).

    Returns
    -------
    FitResult
        As :func:`granwave.study.inverse.fit`'s, ``summary["method"]`` "emulator" (with
        ``summary["emulator"]``: its file, build time, errors and the check) or "exact".
    """
    try:
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            return _fast(spec, cache, threads, log, predictive)
    except NotEmulable as e:
        if not fallback:
            raise
        result = fit(spec, progress=progress, threads=threads, predictive=predictive)
        result.summary["warnings"].insert(0, f"the fast fit was not used ({e}): the exact fit ran instead")
        result.summary["method"] = "exact"
        return result


__all__ = ["CHECK_SIGMA", "Emulator", "EmulatedPosterior", "FeatureMap", "GridPosterior", "LAYOUT", "MAX_ERROR_SIGMA",
           "MAX_UNKNOWNS", "NotEmulable", "QUANTITIES", "VALIDATION_POINTS", "cache_dir", "cache_key",
           "emulator_for", "fast_fit", "grid_posterior", "key_fields", "quantities_of", "quantity"]
