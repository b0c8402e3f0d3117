"""The fit file of ``granwave fit``: the known set-up, the unknowns with their priors, the data.

A fit file (TOML) holds

- ``[materials.NAME]``: user materials, as in a run file (:func:`granwave.config.user_materials`);
- ``[base]``: a run table (any ``granwave simulate`` option): the known part of the set-up;
- ``[unknowns]``: ``"PATH" = { range = [LO, HI], prior = "uniform" | "log-uniform" | "normal" }``,
  PATH any sweep path (:func:`granwave.config.paths.parameter`), LO and HI numbers in the path's SI
  unit or strings with a unit (``"0.5GPa"``); a normal prior takes ``mean`` and ``std`` (its
  range defaults to mean +- 5 std and truncates it);
- ``[data]``: ``file`` (measured traces, read by :func:`granwave.signals.read_traces` and
  :func:`granwave.analysis.features.analyze_traces`, or a features table: CSV with a header, TOML with
  ``[[strikes]]``, JSON as ``granwave analyze --json`` prints it, one row per strike with the
  analyze keys) or inline ``strikes = [{...}, ...]``; ``features`` (default: those of
  :data:`FIT_FEATURES` present in at least two strikes); ``discrepancy = { FEATURE = VALUE }``,
  an absolute model-discrepancy standard deviation per feature (default 0); ``coupling`` ("ac",
  the default: the measured ratios are of dynamic forces, as an AC-coupled piezo and
  baseline-corrected traces give them, and the model's are taken the same way, peaks minus the
  sensor preload; "dc": total forces, the paper's convention for its numerical values);
  measured traces are detected as the ``sensor_kind`` of ``[base]`` (or of the reference's run)
  says, and the model's features are of that kind too (:mod:`granwave.results.sensors`);
  Instead of strikes, published summaries: ``mean = { FEATURE = VALUE }``, ``sem = { FEATURE =
  VALUE }`` (standard errors of the means) and ``strikes_count`` (how many strikes averaged).
  ``speed_scatter`` (0.0045: the paper's 0.45 % standard deviation of the impact velocity, Sec.
  II) and the per-strike detection errors set a floor under the per-strike scatter;
  ``covariance`` ("full", the default where every strike has every feature and there are at least
  features + 2 strikes: the features' correlations from the strikes; "diagonal");
- ``[[reference]]`` (any number): data sets on known media, measured with the same set-up. Each
  holds the keys of ``[data]`` and run options naming its medium (``wall = "steel_440c"``; the
  medium options of ``[base]`` are dropped for it, the others kept), and an optional ``name``;
- ``[sampler]``: ``walkers`` (24), ``steps`` (1000), ``burn`` (a quarter of the steps), ``seed``,
  ``threads`` (default: all cores), ``start`` (``"scan"``: around the best point of a zooming
  scan of the prior box; ``"prior"``: prior draws), ``executor`` (``"local"``, ``"dask"`` or
  ``"tcp://HOST:PORT"``: where the batches run, see :func:`granwave.study.inverse.fit`), ``moves``
  (``"de"``: differential evolution with snooker updates; ``"stretch"``).

Unknowns have a role. ``medium.*`` paths (and their run-option aliases ``wall_modulus``...) are
the specimen's: they apply to ``[base]`` only. Every other path (``striker.velocity``,
``chain.damping``, ``chain.youngs_modulus``...) is a set-up nuisance shared by the specimen and
every reference. ``discrepancy.FEATURE.offset`` (in the feature's unit; the model's feature plus
it) and ``discrepancy.FEATURE.scale`` (a factor; the model's feature times it) are model-
discrepancy terms shared by all data sets: learned from the references, carried to the specimen.

Every error is one line naming the key.
"""

from __future__ import annotations

import csv
import json
import math
import tomllib
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from granwave import signals
from granwave.analysis.features import analyze_traces
from granwave.config import MaterialTable, Run, build_run, read_toml, user_materials
from granwave.config.paths import Parameter, apply, current_value, parameter
from granwave.core.errors import InputError, show
from granwave.core.units import format_quantity, parse_quantity
from granwave.metrics import METRICS
from granwave.model.materials import Material
from granwave.study.inverse.cache import features_key, keep_features, read_features
from granwave.vocabulary import aliases, canonical_feature

#: the features a fit can use, and their SI units
FIT_FEATURES: dict[str, str] = {f: METRICS[f].unit for f in ("psw_tof_s", "psw_ratio", "ssw_tof_s",
                                                               "ssw_ratio")}
#: the priors an unknown may have
PRIORS = ("uniform", "log-uniform", "normal")
#: the sampler's defaults
DEFAULT_WALKERS, DEFAULT_STEPS = 24, 1000
#: a normal prior without a range is truncated at this many standard deviations
NORMAL_SPAN = 5.0
_TOP_KEYS = ("materials", "base", "unknowns", "data", "reference", "sampler", "title", "description")
#: the relative standard deviation of the impact velocity (Sec. II: 0.45 %)
PAPER_SPEED_SCATTER = 0.0045
#: the roles of the unknowns (see the module docstring)
ROLES = ("specimen", "set-up", "discrepancy")
DISCREPANCY_KINDS = ("offset", "scale")
#: the run options that belong to the medium (dropped from [base] for a reference)
MEDIUM_OPTIONS = ("wall", "rod", "layers", "length", "radius", "lumped_elements", "base", "wall_modulus",
                  "wall_damping")


@dataclass(frozen=True)
class Unknown:
    """One unknown of a fit: its path, unit, prior and prior box ``[low, high]`` (SI).

    The sampler works in the unit interval ``z``: linear in the value for a uniform or normal
    prior, linear in its logarithm for a log-uniform one.
    """

    path: str
    unit: str
    low: float
    high: float
    prior: str = "uniform"
    mean: float | None = None
    std: float | None = None
    #: "specimen" (a medium path: [base] only), "set-up" (shared by every data set) or
    #: "discrepancy" (a model-discrepancy term of ``feature``: ``kind`` "offset" or "scale")
    role: str = "specimen"
    feature: str | None = None
    kind: str | None = None

    @property
    def log(self) -> bool:
        """Whether the sampling coordinate is the logarithm of the value."""
        return self.prior == "log-uniform"

    def to_value(self, z):
        """The value (SI) at the sampling coordinate ``z`` (0 at ``low``, 1 at ``high``)."""
        z = np.asarray(z, dtype=float)
        if self.log:
            return np.exp(math.log(self.low) + z * (math.log(self.high) - math.log(self.low)))
        return self.low + z * (self.high - self.low)

    def to_unit(self, x):
        """The sampling coordinate of the value ``x`` (inverse of :meth:`to_value`)."""
        x = np.asarray(x, dtype=float)
        if self.log:
            return (np.log(x) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (x - self.low) / (self.high - self.low)

    def log_prior(self, z):
        """Log prior density in ``z`` (up to a constant; -inf outside [0, 1])."""
        z = np.asarray(z, dtype=float)
        inside = (z >= 0.0) & (z <= 1.0)
        if self.prior == "normal":
            x = self.to_value(np.clip(z, 0.0, 1.0))
            lp = -0.5 * ((x - self.mean) / self.std) ** 2
        else:
            lp = np.zeros_like(z)
        return np.where(inside, lp, -np.inf)

    def prior_std_unit(self) -> float:
        """Standard deviation of the prior in the sampling coordinate ``z``."""
        if self.prior != "normal":
            return 1.0 / math.sqrt(12.0)
        from scipy.stats import truncnorm  # (lazy: scipy.stats costs ~2 s at import; only this function needs it)

        a, b = (self.low - self.mean) / self.std, (self.high - self.mean) / self.std
        return float(truncnorm(a, b).std() * self.std / (self.high - self.low))

    def sample_prior(self, rng, n: int):
        """``n`` draws of ``z`` from the prior."""
        if self.prior != "normal":
            return rng.uniform(0.0, 1.0, n)
        from scipy.stats import truncnorm  # (lazy: scipy.stats costs ~2 s at import; only this function needs it)

        a, b = (self.low - self.mean) / self.std, (self.high - self.mean) / self.std
        x = truncnorm(a, b, loc=self.mean, scale=self.std).rvs(n, random_state=rng)
        return np.clip(self.to_unit(x), 0.0, 1.0)


@dataclass(frozen=True)
class ObservedFeatures:
    """The data of a fit: per-strike features and what the likelihood takes from them.

    ``mean``, ``sem`` (standard error of the mean over the strikes), ``detection`` (the mean
    per-strike detection standard error divided by sqrt(n)), ``discrepancy`` and ``sigma``
    (sqrt(max(sem, detection)^2 + discrepancy^2): the data's part, before the likelihood's floor
    from the speed scatter) per feature; ``n`` the strikes that have each feature;
    ``covariance`` the per-strike sample covariance of the features (rows and columns in the order
    of ``features``) where every strike has every feature, else None.
    """

    features: tuple[str, ...]
    strikes: tuple[dict, ...]
    mean: dict[str, float]
    sem: dict[str, float]
    detection: dict[str, float]
    discrepancy: dict[str, float]
    sigma: dict[str, float]
    n: dict[str, int]
    source: str = ""
    notes: tuple[str, ...] = ()
    #: "ac": the ratios are of dynamic forces (an AC-coupled piezo, or baseline-corrected traces:
    #: the model's are taken the same way, peaks minus the sensor preload); "dc": total forces
    coupling: str = "ac"
    covariance: tuple[tuple[float, ...], ...] | None = None
    #: relative standard deviation of the impact velocity from strike to strike
    speed_scatter: float = PAPER_SPEED_SCATTER


@dataclass(frozen=True)
class DataSet:
    """One measured data set: its name, its run table (the set-up and the medium) and its data."""

    name: str
    run_table: dict
    data: ObservedFeatures
    reference: bool = False


@dataclass(frozen=True)
class SamplerSettings:
    """emcee's ensemble: walkers, steps, burn-in steps, seed and kernel threads."""

    walkers: int = DEFAULT_WALKERS
    steps: int = DEFAULT_STEPS
    burn: int = DEFAULT_STEPS // 4
    seed: int | None = None
    threads: int | None = None
    #: "scan": walkers start around the best of a zooming prior scan; "prior": prior draws
    start: str = "scan"
    #: where the batches run: "local" (this process), "dask" (a local cluster) or "tcp://HOST:PORT"
    executor: str = "local"
    #: emcee's moves: "de" (differential evolution + snooker) or "stretch"
    moves: str = "de"


def read_setup(d: Any, what: str, expected: str, top_keys: tuple[str, ...]) -> tuple[dict, dict, Run]:
    """The ``[materials]`` and ``[base]`` of a fit or design file ``d`` (``what``: its name in
    errors; ``expected``: the tables it needs, ``top_keys``: those it allows), checked: (its user
    materials, the ``[base]`` table, the run it builds)."""
    if not isinstance(d, Mapping):
        raise InputError(f"{what}: expected tables {expected}")
    bad = sorted(set(d) - set(top_keys))
    if bad:
        raise InputError(f"{what}: unknown table(s) {', '.join(bad)}; known: {', '.join(top_keys)}")
    materials = user_materials(d.get("materials"))
    base = d.get("base", {})
    if not isinstance(base, Mapping):
        raise InputError("base: expected a table of run options ([base])")
    base = dict(base)
    try:
        base_run = build_run(base, materials)
    except InputError as e:
        raise InputError(f"base: {e}") from None
    return materials, base, base_run


@dataclass(frozen=True)
class FitSpec:
    """A parsed fit file: the base run, the unknowns, the observed features (of the specimen and
    of the references), the sampler."""

    base: dict
    materials: dict[str, Material]
    unknowns: tuple[Unknown, ...]
    data: ObservedFeatures
    sampler: SamplerSettings = SamplerSettings()
    raw: dict = field(default_factory=dict)
    references: tuple[DataSet, ...] = ()

    @property
    def base_run(self) -> Run:
        """The :class:`granwave.config.Run` of ``[base]``."""
        return build_run(self.base, self.materials)

    @property
    def datasets(self) -> tuple[DataSet, ...]:
        """The specimen's data set (``[base]``, ``[data]``) first, then the references."""
        return (DataSet("specimen", self.base, self.data), *self.references)

    def dataset_run(self, index: int) -> Run:
        """The run of data set ``index`` (0: the specimen) with the unknowns at their start."""
        return build_run(self.datasets[index].run_table, self.materials)

    def model_unknowns(self, index: int = 0) -> list[tuple[int, Unknown]]:
        """(column, unknown) of the unknowns that change data set ``index``'s run: all but the
        discrepancy terms for the specimen, the set-up ones for a reference."""
        roles = ("specimen", "set-up") if index == 0 else ("set-up",)
        return [(j, u) for j, u in enumerate(self.unknowns) if u.role in roles]

    def unknowns_moving(self, index: int = 0) -> float:
        """How many unknowns data set ``index``'s features fix: those of its run
        (:meth:`model_unknowns`) and the discrepancy terms of its features, each shared one
        counted as its share (1 / the number of data sets it moves)."""
        n_sets = len(self.datasets)
        feats = self.datasets[index].data.features
        own = sum(1.0 if u.role == "specimen" else 1.0 / n_sets for _, u in self.model_unknowns(index))
        shared = [sum(u.feature in ds.data.features for ds in self.datasets)
                  for u in self.unknowns if u.role == "discrepancy" and u.feature in feats]
        return own + sum(1.0 / k for k in shared)

    def material_table(self) -> MaterialTable:
        """The user materials as the table the parameter setters look names up in."""
        return MaterialTable(self.materials)

    def runs(self, values, base: Run | None = None, dataset: int = 0) -> list[Run | Exception]:
        """One run per row of ``values`` (SI, one column per unknown) for data set ``dataset``
        (0: the specimen) on ``base`` (default: that data set's run); an exception for a row that
        cannot be built."""
        base = self.dataset_run(dataset) if base is None else base
        table = self.material_table()
        model = self.model_unknowns(dataset)
        out: list[Run | Exception] = []
        for row in values:
            try:
                out.append(apply(base, {u.path: float(row[j]) for j, u in model}, table))
            except (InputError, ValueError) as e:
                out.append(e)
        return out

    @classmethod
    def from_toml(cls, path: str | Path, *, features_cache: str | Path | None = None) -> FitSpec:
        """Read a fit file; ``[data] file`` is relative to the fit file's folder. ``features_cache``:
        a folder where the features of traces files are kept and read back
        (:mod:`granwave.study.inverse.cache`; ``granwave fit`` gives its cache folder)."""
        path = Path(path)
        return cls.from_dict(read_toml(path, "fit file"), root=path.parent, features_cache=features_cache)

    @staticmethod
    def data_files(path: str | Path) -> dict[str, Path]:
        """The data files a fit file reads, by the key that names them (``data.file``,
        ``reference[0].file``, ...), resolved as :meth:`from_toml` resolves them (relative to the
        fit file's folder); read from the file's tables alone, before any trace is. Inline data
        and tables of the wrong form are left out (:meth:`from_toml` reports them)."""
        path = Path(path)
        d = read_toml(path, "fit file")
        tables = [("data.file", d.get("data"))]
        refs = d.get("reference")
        if isinstance(refs, list):
            tables += [(f"reference[{i}].file", r) for i, r in enumerate(refs)]
        out: dict[str, Path] = {}
        for key, table in tables:
            if isinstance(table, Mapping) and isinstance(table.get("file"), str):
                p = Path(table["file"])
                out[key] = p if p.is_absolute() else path.parent / p
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], root: str | Path = ".", *,
                  features_cache: str | Path | None = None) -> FitSpec:
        """Parse a fit file's tables (see the module docstring); ``root``: the folder that a
        relative ``[data] file`` is in; ``features_cache`` as for :meth:`from_toml`."""
        materials, base, base_run = read_setup(d, "fit file", "[base], [unknowns], [data]", _TOP_KEYS)
        unknowns = _unknowns(d.get("unknowns"))
        table = MaterialTable(materials)
        for u in unknowns:
            if u.role != "discrepancy":
                _check_applies(u, base_run, table, "[base]")
        data = _data(d.get("data"), Path(root), sensor_kind=base_run.options.sensor_kind, cache=features_cache)
        refs = d.get("reference", [])
        if isinstance(refs, Mapping):
            refs = [refs]
        if not isinstance(refs, list) or not all(isinstance(r, Mapping) for r in refs):
            raise InputError("reference: expected [[reference]] tables (file and the known medium)")
        references = tuple(_reference(i, r, base, materials, Path(root), unknowns, data, features_cache)
                           for i, r in enumerate(refs))
        if not references and any(u.role == "discrepancy" for u in unknowns):
            disc = next(u.path for u in unknowns if u.role == "discrepancy")
            raise InputError(f"unknowns.{disc}: a discrepancy term is learned from [[reference]] data sets; "
                             "give at least one (without, it is not identifiable from the specimen)")
        fitted = set(data.features).union(*(r.data.features for r in references))
        for u in unknowns:
            if u.role == "discrepancy" and u.feature not in fitted:
                raise InputError(f"unknowns.{u.path}: {u.feature} is not a fitted feature of any data set "
                                 f"({', '.join(sorted(fitted))})")
        sampler = _sampler(d.get("sampler"), len(unknowns))
        return cls(base, materials, unknowns, data, sampler, dict(d), references)


def _check_applies(u: Unknown, run: Run, table: MaterialTable, where: str) -> None:
    """The path must apply to ``run`` (no layer path on a wall), and the prior box must hold the
    value the run starts from."""
    try:
        apply(run, {u.path: float(u.to_value(0.5))}, table)
    except InputError as e:
        raise InputError(f"unknowns.{u.path}: {e} (in {where})") from None
    start = current_value(run, u.path)
    if u.path in ("striker.velocity", "velocity") and start is None:
        start = run.striker.impact_velocity()
    if start is not None and not u.low <= start <= u.high:
        def q(x: float) -> str:
            return format_quantity(x, u.unit) if u.unit not in ("", "1") else f"{x:g}"

        raise InputError(f"unknowns.{u.path}.range: the prior [{q(u.low)}, {q(u.high)}] excludes the value "
                         f"{where} starts from ({q(start)}); widen the range or change the start")


# ------------------------------------------------------------------------------------------------
# [unknowns]


def _unknowns(table) -> tuple[Unknown, ...]:
    if not table:
        raise InputError('unknowns: give at least one, e.g. "medium.youngs_modulus" = '
                         '{ range = ["0.5GPa", "20GPa"], prior = "log-uniform" }')
    if not isinstance(table, Mapping):
        raise InputError("unknowns: expected a table of PATH = { range = [LO, HI] }")
    return tuple(_unknown(str(p), row) for p, row in table.items())


def _role(path: str) -> tuple[str, str, str | None, str | None]:
    """(role, unit, feature, kind) of an unknown's path."""
    w = f"unknowns.{path}"
    if path.startswith("discrepancy."):
        parts = path.split(".")
        if len(parts) != 3 or parts[1] not in FIT_FEATURES or parts[2] not in DISCREPANCY_KINDS:
            raise InputError(f"{w}: a discrepancy term is discrepancy.FEATURE.KIND with FEATURE one of "
                             f"{', '.join(FIT_FEATURES)} and KIND offset or scale")
        unit = FIT_FEATURES[parts[1]] if parts[2] == "offset" else "1"
        return "discrepancy", unit, parts[1], parts[2]
    try:
        par: Parameter = parameter(path)
    except InputError as e:
        raise InputError(f"{w}: {e}") from None
    if par.kind != "float":
        raise InputError(f"{w}: not a continuous parameter ({par.kind}); an unknown is a number")
    canonical = aliases().get(path, path)
    return ("specimen" if canonical.startswith("medium.") else "set-up"), par.unit or "1", None, None


def _unknown(path: str, row) -> Unknown:
    w = f"unknowns.{path}"
    role, unit, feature, kind = _role(path)
    if not isinstance(row, Mapping):
        raise InputError(f"{w}: expected {{ range = [LO, HI], prior = ... }}, got {show(row)}")
    allowed = ("range", "prior", "mean", "std")
    bad = sorted(set(row) - set(allowed))
    if bad:
        raise InputError(f"{w}: unknown key(s) {', '.join(bad)}; known: {', '.join(allowed)}")
    prior = row.get("prior", "uniform")
    if prior not in PRIORS:
        raise InputError(f"{w}.prior: must be one of {', '.join(PRIORS)}, got {show(prior)}")
    mean = std = None
    if prior == "normal":
        missing = [k for k in ("mean", "std") if k not in row]
        if missing:
            raise InputError(f"{w}: a normal prior needs {' and '.join(missing)}")
        mean = parse_quantity(row["mean"], unit, f"{w}.mean")
        std = parse_quantity(row["std"], unit, f"{w}.std")
        if not (std > 0 and math.isfinite(std) and math.isfinite(mean)):
            raise InputError(f"{w}.std: must be a finite value > 0, got {show(row['std'])}")
    else:
        extra = [k for k in ("mean", "std") if k in row]
        if extra:
            raise InputError(f"{w}: {', '.join(extra)} only for prior = \"normal\"")
    if "range" not in row:
        if prior != "normal":
            raise InputError(f"{w}.range: missing; give range = [LO, HI]")
        low, high = mean - NORMAL_SPAN * std, mean + NORMAL_SPAN * std
    else:
        rng = row["range"]
        if not isinstance(rng, (list, tuple)) or len(rng) != 2:
            raise InputError(f"{w}.range: expected [LO, HI], got {show(rng)}")
        low = parse_quantity(rng[0], unit, f"{w}.range[0]")
        high = parse_quantity(rng[1], unit, f"{w}.range[1]")
    if not (math.isfinite(low) and math.isfinite(high)):
        raise InputError(f"{w}.range: must be finite, got [{low!r}, {high!r}]")
    if high == low:
        raise InputError(f"{w}.range: empty range [{low:g}, {high:g}] {unit}; give LO < HI")
    if high < low:
        raise InputError(f"{w}.range: inverted range [{low:g}, {high:g}] {unit}; give LO < HI")
    if prior == "log-uniform" and not low > 0:
        raise InputError(f"{w}.range: a log-uniform prior needs LO > 0, got {low:g}")
    if prior == "normal" and not low <= mean <= high:
        raise InputError(f"{w}.mean: {mean:g} lies outside the range [{low:g}, {high:g}]")
    if role == "discrepancy" and kind == "scale" and not low > 0:
        raise InputError(f"{w}.range: a scale multiplies the model's {feature}: give LO > 0 (e.g. [0.9, 1.1])")
    return Unknown(path, unit, float(low), float(high), prior, mean, std, role, feature, kind)


# ------------------------------------------------------------------------------------------------
# [data]


def _number(v, where: str) -> float | None:
    if v is None or (isinstance(v, str) and v.strip().lower() in ("", "null", "none", "nan", "na")):
        return None
    if isinstance(v, bool):
        raise InputError(f"{where}: expected a number, got {show(v)}")
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise InputError(f"{where}: expected a number, got {show(v)}") from None
    return x if math.isfinite(x) else None


def _rows_from_table(path: Path) -> list[dict]:
    suffix = path.suffix.lower()
    name = path.name
    if suffix == ".json":
        try:
            d = json.loads(path.read_text("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise InputError(f"data.file {name}: not valid JSON: {e}") from None
        rows = d.get("strikes") if isinstance(d, Mapping) else d
    elif suffix == ".toml":
        try:
            d = tomllib.loads(path.read_text("utf-8"))
        except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
            raise InputError(f"data.file {name}: not valid TOML: {e}") from None
        rows = d.get("strikes")
    else:
        with path.open(newline="", encoding="utf-8") as fh:
            lines = [ln for ln in fh if ln.strip() and not ln.lstrip().startswith(("#", "%", "//"))]
        try:
            dialect = csv.Sniffer().sniff(lines[0], delimiters=",;\t ")
        except (csv.Error, IndexError):
            dialect = csv.excel
        reader = csv.DictReader(lines, dialect=dialect)
        rows = [{(k or "").strip(): v for k, v in r.items()} for r in reader]
    if not isinstance(rows, list) or not all(isinstance(r, Mapping) for r in rows):
        raise InputError(f"data.file {name}: expected one row (table) per strike with the keys of "
                         "granwave analyze (psw_tof_s, psw_ratio, ...)")
    return [dict(r) for r in rows]


def is_features_table(path: Path) -> bool:
    """Whether ``path`` is a features table (JSON, TOML, or text whose first line names a feature)
    rather than traces."""
    suffix = path.suffix.lower()
    if suffix in (".json", ".toml"):
        return True
    if suffix in (".npz", ".nc", ".nc4", ".h5", ".tdms"):
        return False
    try:
        with path.open(encoding="utf-8") as fh:
            for line in fh:
                if line.strip() and not line.lstrip().startswith(("#", "%", "//")):
                    return any(f in line for f in FIT_FEATURES)
    except UnicodeDecodeError:
        return False
    return False


def _rows_from_traces(path: Path, opts: Mapping[str, Any], sensor_kind: str = "force",
                      cache: str | Path | None = None) -> tuple[list[dict], list[str]]:
    """The features of measured traces, detected as for a sensor of ``sensor_kind`` (the run's:
    the model's features are of the same kind); kept in and read from the folder ``cache``
    where one is given (:mod:`granwave.study.inverse.cache`)."""
    if cache is None:
        return _analyse_traces(path, opts, sensor_kind)
    key = features_key(path, opts, sensor_kind)
    kept = read_features(cache, key)
    if kept is not None:
        return kept
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        strikes, notes = _analyse_traces(path, opts, sensor_kind)
    for w in caught:  # (said again; a read that warned is not kept, so it warns the next time too)
        warnings.warn(w.message, stacklevel=2)
    if not caught:
        keep_features(cache, key, strikes, notes)
    return strikes, notes


def _analyse_traces(path: Path, opts: Mapping[str, Any], sensor_kind: str) -> tuple[list[dict], list[str]]:
    ds = signals.read_traces(str(path), time_unit=opts.get("time_unit"), channel=opts.get("channel"),
                             sensitivity=opts.get("sensitivity"))
    if opts.get("low_pass") is not None:
        ds = signals.low_pass(ds, opts["low_pass"])
    result = analyze_traces(ds, k_sigma=float(opts.get("k_sigma", 5.0)), sensor_kind=sensor_kind)
    notes = [f"strike {r['strike']} rejected: {r['reason']}" for r in result["rejected"]]
    if not result["strikes"]:
        reasons = "; ".join(notes) or "no strike"
        raise InputError(f"data.file {path.name}: no incident wave and PSW found in any strike ({reasons})")
    return result["strikes"], notes


_DATA_KEYS = ("file", "strikes", "mean", "sem", "strikes_count", "features", "discrepancy", "time_unit",
              "channel", "sensitivity", "low_pass", "k_sigma", "coupling", "speed_scatter", "covariance")


def _summary_rows(table, where: str) -> tuple[list[dict], dict[str, float], int]:
    """Published means: ``mean``, ``sem`` and ``strikes_count`` -> (no strikes, sem, n)."""
    mean, sem = table.get("mean"), table.get("sem")
    if not isinstance(mean, Mapping) or not isinstance(sem, Mapping):
        raise InputError(f"{where}: give mean = {{ FEATURE = VALUE }} and sem = {{ FEATURE = VALUE }} "
                         "(standard errors) together")
    n = table.get("strikes_count")
    if isinstance(n, bool) or not isinstance(n, int) or n < 2:
        raise InputError(f"{where}.strikes_count: the number of strikes averaged, an integer >= 2, got {show(n)}")
    for k in (*mean, *sem):
        if k not in FIT_FEATURES:
            raise InputError(f"{where}: unknown feature {show(k)}; known: {', '.join(FIT_FEATURES)}")
    missing = sorted(set(mean) ^ set(sem))
    if missing:
        raise InputError(f"{where}: {', '.join(missing)} needs both a mean and a sem")
    row = {f: parse_quantity(mean[f], FIT_FEATURES[f], f"{where}.mean.{f}") for f in mean}
    err = {f: parse_quantity(sem[f], FIT_FEATURES[f], f"{where}.sem.{f}") for f in sem}
    for f, e in err.items():
        if not (e > 0 and math.isfinite(e)):
            raise InputError(f"{where}.sem.{f}: must be a finite value > 0, got {show(sem[f])}")
    return [row], err, n


def _data(table, root: Path, where: str = "data", sensor_kind: str = "force",
          cache: str | Path | None = None) -> ObservedFeatures:
    if not isinstance(table, Mapping) or not table:
        raise InputError(f'{where}: missing; give [data] file = "strikes.csv" (traces or a features table)')
    bad = sorted(set(table) - set(_DATA_KEYS))
    if bad:
        raise InputError(f"{where}: unknown key(s) {', '.join(bad)}; known: {', '.join(_DATA_KEYS)}")
    given = [k for k in ("file", "strikes", "mean") if k in table]
    if len(given) != 1:
        raise InputError(f"{where}: give one of file (traces or a features table), strikes (inline rows) or "
                         f"mean + sem + strikes_count (published means){'; got ' + ', '.join(given) if given else ''}")
    notes: list[str] = []
    summary_sem: dict[str, float] | None = None
    n_summary = 0
    if "file" in table:
        path = Path(str(table["file"]))
        path = path if path.is_absolute() else root / path
        if not path.is_file():
            raise InputError(f"{where}.file: {str(path)!r} not found")
        source = str(path)
        if is_features_table(path):
            rows = _rows_from_table(path)
        else:
            rows, notes = _rows_from_traces(path, table, sensor_kind, cache)
    elif "strikes" in table:
        rows, source = table["strikes"], "inline"
        if not isinstance(rows, list) or not all(isinstance(r, Mapping) for r in rows):
            raise InputError(f"{where}.strikes: expected a list of tables, one per strike")
    else:
        rows, summary_sem, n_summary = _summary_rows(table, where)
        source = "published means"
    strikes = []
    for i, r in enumerate(rows):
        r = {canonical_feature(str(k)): v for k, v in r.items()}  # (older feature names)
        strikes.append({k: _number(r.get(k), f"{where} strike {i}.{k}")
                        for k in (*FIT_FEATURES, *(f"{f}_err" for f in FIT_FEATURES)) if k in r})
    if not strikes:
        raise InputError(f"{where}: {source} has no strike")
    counts = {f: sum(1 for s in strikes if s.get(f) is not None) for f in FIT_FEATURES}
    if summary_sem is not None:
        counts = {f: (n_summary if c else 0) for f, c in counts.items()}
    if all(c == 0 for c in counts.values()):
        raise InputError(f"{where}: no incident wave or PSW in {source} (no strike has {', '.join(FIT_FEATURES)})")
    features = table.get("features")
    if features is None:
        features = [f for f in FIT_FEATURES if counts[f] >= 2]
        if not features:
            raise InputError(f"{where}: fewer than 2 strikes with a feature in {source}: the scatter "
                             "(standard error) needs at least 2")
    if isinstance(features, str):
        features = [features]
    if not isinstance(features, list) or not features:
        raise InputError(f"{where}.features: expected a list of {', '.join(FIT_FEATURES)}")
    for f in features:
        if f not in FIT_FEATURES:
            raise InputError(f"{where}.features: unknown feature {show(f)}; known: {', '.join(FIT_FEATURES)}")
        if counts[f] == 0:
            raise InputError(f"{where}.features: the data lack {f} ({source}: no strike has it)")
        if counts[f] < 2:
            raise InputError(f"{where}.features: {f} in only {counts[f]} strike of {source}: the scatter "
                             "(standard error) needs at least 2 strikes")
    disc_in = table.get("discrepancy", {}) or {}
    if not isinstance(disc_in, Mapping):
        raise InputError(f"{where}.discrepancy: expected a table FEATURE = VALUE")
    for k in disc_in:
        if k not in features:
            raise InputError(f"{where}.discrepancy.{k}: not a fitted feature ({', '.join(features)})")
    mean, sem, det, disc, sigma, n = {}, {}, {}, {}, {}, {}

    for f in features:
        x = np.array([s[f] for s in strikes if s.get(f) is not None])
        errs = [s.get(f"{f}_err") for s in strikes if s.get(f) is not None]
        e = np.array([v for v in errs if v is not None])
        n[f] = int(x.size) if summary_sem is None else n_summary
        mean[f] = float(x.mean())
        sem[f] = float(x.std(ddof=1) / math.sqrt(x.size)) if summary_sem is None else summary_sem[f]
        det[f] = float(e.mean() / math.sqrt(n[f])) if e.size else 0.0
        disc[f] = parse_quantity(disc_in.get(f, 0.0), FIT_FEATURES[f], f"{where}.discrepancy.{f}")
        if disc[f] < 0:
            raise InputError(f"{where}.discrepancy.{f}: must be >= 0, got {disc[f]!r}")
        sigma[f] = math.sqrt(max(sem[f], det[f]) ** 2 + disc[f] ** 2)
        if not sigma[f] > 0:
            raise InputError(f"{where}: {f} has no scatter and no detection error in {source}; give "
                             f"{where}.discrepancy.{f} > 0")
        if summary_sem is None and n[f] < len(strikes):
            notes.append(f"{f}: in {n[f]} of {len(strikes)} strikes")
    coupling = table.get("coupling", "ac")
    if coupling not in ("ac", "dc"):
        raise InputError(f"{where}.coupling must be ac (dynamic forces: a piezo, baseline-corrected "
                         f"traces) or dc (total forces, the preload included), got {show(coupling)}")
    speed = table.get("speed_scatter", PAPER_SPEED_SCATTER)
    if isinstance(speed, bool) or not isinstance(speed, (int, float)) or not 0 <= speed < 0.5:
        raise InputError(f"{where}.speed_scatter: the relative standard deviation of the impact velocity, "
                         f"0 <= value < 0.5 (the paper's is 0.0045), got {show(speed)}")
    mode = table.get("covariance", "full")
    if mode not in ("full", "diagonal"):
        raise InputError(f"{where}.covariance must be full (the features' correlations from the strikes) or "
                         f"diagonal, got {show(mode)}")
    cov = None
    complete = all(s.get(f) is not None for s in strikes for f in features)
    if mode == "full" and summary_sem is None and complete and len(strikes) >= len(features) + 2:
        x = np.array([[s[f] for f in features] for s in strikes])
        cov = tuple(tuple(float(v) for v in r) for r in np.atleast_2d(np.cov(x, rowvar=False, ddof=1)))
    return ObservedFeatures(tuple(features), tuple(strikes) if summary_sem is None else (), mean, sem, det,
                            disc, sigma, n, source, tuple(notes), coupling, cov, float(speed))


def _reference(i: int, table: Mapping, base: Mapping, materials, root: Path, unknowns, specimen,
               cache: str | Path | None = None) -> DataSet:
    """A ``[[reference]]``: its data (the keys of ``[data]``) and its run (``[base]`` without the
    medium options, with its own)."""
    where = f"reference[{i}]"
    run_part = {k: v for k, v in table.items() if k not in _DATA_KEYS and k != "name"}
    data_part = {k: v for k, v in table.items() if k in _DATA_KEYS}
    data_part.setdefault("coupling", specimen.coupling)
    data_part.setdefault("speed_scatter", specimen.speed_scatter)
    if not any(k in run_part for k in ("wall", "rod", "layers")):
        raise InputError(f"{where}: name its known medium (wall, rod or layers = ...), e.g. wall = \"steel_440c\"")
    run_table = {k: v for k, v in base.items() if k not in MEDIUM_OPTIONS} | run_part
    try:
        run = build_run(run_table, materials)
    except InputError as e:
        raise InputError(f"{where}: {e}") from None
    table_ = MaterialTable(materials)
    for u in unknowns:
        if u.role == "set-up":
            _check_applies(u, run, table_, where)
    data = _data(data_part, root, where, sensor_kind=run.options.sensor_kind, cache=cache)
    name = table.get("name") or Path(str(table.get("file", f"reference {i}"))).stem
    return DataSet(str(name), run_table, data, True)


# ------------------------------------------------------------------------------------------------
# [sampler]


def _sampler(table, ndim: int) -> SamplerSettings:
    table = table or {}
    if not isinstance(table, Mapping):
        raise InputError("sampler: expected a table (walkers, steps, burn, seed, threads, start, executor, moves)")
    allowed = ("walkers", "steps", "burn", "seed", "threads", "start", "executor", "moves")
    bad = sorted(set(table) - set(allowed))
    if bad:
        raise InputError(f"sampler: unknown key(s) {', '.join(bad)}; known: {', '.join(allowed)}")

    def integer(key: str, default, low: int):
        v = table.get(key, default)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            raise InputError(f"sampler.{key}: must be an integer >= {low}, got {show(v)}")
        return v

    walkers = integer("walkers", max(DEFAULT_WALKERS, 2 * ndim + 2), 2)
    if walkers < 2 * ndim:
        raise InputError(f"sampler.walkers: emcee's ensemble needs at least 2 x {ndim} unknowns = "
                         f"{2 * ndim} walkers, got {walkers}")
    steps = integer("steps", DEFAULT_STEPS, 2)
    burn = integer("burn", steps // 4, 0)
    if burn >= steps:
        raise InputError(f"sampler.burn: must be < steps = {steps}, got {burn}")
    start = table.get("start", "scan")
    if start not in ("scan", "prior"):
        raise InputError(f"sampler.start: must be scan or prior, got {show(start)}")
    executor = table.get("executor", "local")
    if not isinstance(executor, str) or not (executor in ("local", "dask") or "://" in executor):
        raise InputError(f"sampler.executor: must be local, dask or a scheduler address tcp://HOST:PORT, got "
                         f"{show(executor)}")
    moves = table.get("moves", "de")
    if moves not in ("de", "stretch"):
        raise InputError(f"sampler.moves: must be de (differential evolution) or stretch, got {show(moves)}")
    return SamplerSettings(walkers, steps, burn, integer("seed", None, 0), integer("threads", None, 1), start,
                           executor, moves)


__all__ = ["DataSet", "FIT_FEATURES", "FitSpec", "ObservedFeatures", "PAPER_SPEED_SCATTER", "PRIORS", "ROLES",
           "SamplerSettings", "Unknown", "is_features_table"]
