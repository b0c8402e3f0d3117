"""The fit file of ``granwave fit``: the known set-up, the unknowns with their priors, the data.

A fit file (TOML) holds

- ``[materials.NAME]``: user materials, as in a run file (:func:`granwave.config.user_materials`);
- ``[base]``: a run table (any ``granwave simulate`` option): the known part of the set-up;
- ``[unknowns]``: ``"PATH" = { range = [LO, HI], prior = "uniform" | "log-uniform" | "normal" }``,
  PATH any sweep path (:func:`granwave.parameters.parameter`), LO and HI numbers in the path's SI
  unit or strings with a unit (``"0.5GPa"``); a normal prior takes ``mean`` and ``std`` (its
  range defaults to mean +- 5 std and truncates it);
- ``[data]``: ``file`` (measured traces, read by :func:`granwave.signals.read_traces` and
  :func:`granwave.features.analyze_traces`, or a features table: CSV with a header, TOML with
  ``[[strikes]]``, JSON as ``granwave analyze --json`` prints it, one row per strike with the
  analyze keys) or inline ``strikes = [{...}, ...]``; ``features`` (default: those of
  :data:`FIT_FEATURES` present in at least two strikes); ``discrepancy = { FEATURE = VALUE }``,
  an absolute model-discrepancy standard deviation per feature (default 0); ``coupling`` ("ac",
  the default: the measured ratios are of dynamic forces, as an AC-coupled piezo and
  baseline-corrected traces give them, and the model's are taken the same way, peaks minus the
  sensor preload; "dc": total forces, the paper's convention for its numerical values);
- ``[sampler]``: ``walkers`` (24), ``steps`` (300), ``burn`` (half the steps), ``seed``,
  ``threads`` (default: all cores), ``start`` (``"scan"``: around the best point of a zooming
  scan of the prior box; ``"prior"``: prior draws).

Every error is one line naming the key.
"""

from __future__ import annotations

import csv
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from granwave.config import MaterialTable, Run, build_run, read_toml, user_materials
from granwave.errors import InputError, show
from granwave.materials import Material
from granwave.metrics import METRICS
from granwave.parameters import Parameter, apply, parameter
from granwave.units import parse_quantity

#: the features a fit can use, and their SI units
FIT_FEATURES: dict[str, str] = {f: METRICS[f].unit for f in ("psw_tof_s", "psw_ratio", "ssw_tof_s",
                                                               "ssw_ratio")}
#: the priors an unknown may have
PRIORS = ("uniform", "log-uniform", "normal")
#: the sampler's defaults
DEFAULT_WALKERS, DEFAULT_STEPS = 24, 300
#: a normal prior without a range is truncated at this many standard deviations
NORMAL_SPAN = 5.0
_TOP_KEYS = ("materials", "base", "unknowns", "data", "sampler", "title", "description")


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

    @property
    def log(self) -> bool:
        """Whether the sampling coordinate is the logarithm of the value."""
        return self.prior == "log-uniform"

    def to_value(self, z):
        """The value (SI) at the sampling coordinate ``z`` (0 at ``low``, 1 at ``high``)."""
        import numpy as np

        z = np.asarray(z, dtype=float)
        if self.log:
            return np.exp(math.log(self.low) + z * (math.log(self.high) - math.log(self.low)))
        return self.low + z * (self.high - self.low)

    def to_unit(self, x):
        """The sampling coordinate of the value ``x`` (inverse of :meth:`to_value`)."""
        import numpy as np

        x = np.asarray(x, dtype=float)
        if self.log:
            return (np.log(x) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (x - self.low) / (self.high - self.low)

    def log_prior(self, z):
        """Log prior density in ``z`` (up to a constant; -inf outside [0, 1])."""
        import numpy as np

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
        from scipy.stats import truncnorm

        a, b = (self.low - self.mean) / self.std, (self.high - self.mean) / self.std
        return float(truncnorm(a, b).std() * self.std / (self.high - self.low))

    def sample_prior(self, rng, n: int):
        """``n`` draws of ``z`` from the prior."""
        import numpy as np

        if self.prior != "normal":
            return rng.uniform(0.0, 1.0, n)
        from scipy.stats import truncnorm

        a, b = (self.low - self.mean) / self.std, (self.high - self.mean) / self.std
        x = truncnorm(a, b, loc=self.mean, scale=self.std).rvs(n, random_state=rng)
        return np.clip(self.to_unit(x), 0.0, 1.0)


@dataclass(frozen=True)
class ObservedFeatures:
    """The data of a fit: per-strike features and what the likelihood takes from them.

    ``mean``, ``sem`` (standard error of the mean over the strikes), ``detection`` (the mean
    per-strike detection standard error divided by sqrt(n)), ``discrepancy`` and ``sigma``
    (their quadrature sum) per feature; ``n`` the strikes that have each feature.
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


@dataclass(frozen=True)
class SamplerSettings:
    """emcee's ensemble: walkers, steps, burn-in steps, seed and kernel threads."""

    walkers: int = DEFAULT_WALKERS
    steps: int = DEFAULT_STEPS
    burn: int = DEFAULT_STEPS // 2
    seed: int | None = None
    threads: int | None = None
    #: "scan": walkers start around the best of a zooming prior scan; "prior": prior draws
    start: str = "scan"


@dataclass(frozen=True)
class FitSpec:
    """A parsed fit file: the base run, the unknowns, the observed features, the sampler."""

    base: dict
    materials: dict[str, Material]
    unknowns: tuple[Unknown, ...]
    data: ObservedFeatures
    sampler: SamplerSettings = SamplerSettings()
    raw: dict = field(default_factory=dict)

    @property
    def base_run(self) -> Run:
        """The :class:`granwave.config.Run` of ``[base]``."""
        return build_run(self.base, self.materials)

    def material_table(self) -> MaterialTable:
        """The user materials as the table the parameter setters look names up in."""
        return MaterialTable(self.materials)

    def runs(self, values, base: Run | None = None) -> list[Run | Exception]:
        """One run per row of ``values`` (SI, one column per unknown) on ``base`` (default
        :attr:`base_run`); an exception for a row that cannot be built."""
        base = self.base_run if base is None else base
        table = self.material_table()
        out: list[Run | Exception] = []
        for row in values:
            try:
                out.append(apply(base, {u.path: float(x) for u, x in zip(self.unknowns, row, strict=True)},
                                 table))
            except (InputError, ValueError) as e:
                out.append(e)
        return out

    @classmethod
    def from_toml(cls, path: str | Path) -> FitSpec:
        """Read a fit file; ``[data] file`` is relative to the fit file's folder."""
        path = Path(path)
        return cls.from_dict(read_toml(path, "fit file"), root=path.parent)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], root: str | Path = ".") -> FitSpec:
        """Parse a fit file's tables (see the module docstring); ``root``: the folder that a
        relative ``[data] file`` is in."""
        if not isinstance(d, Mapping):
            raise InputError("fit file: expected tables [base], [unknowns], [data]")
        bad = sorted(set(d) - set(_TOP_KEYS))
        if bad:
            raise InputError(f"fit file: unknown table(s) {', '.join(bad)}; known: {', '.join(_TOP_KEYS)}")
        materials = user_materials(d.get("materials"))
        base = d.get("base", {})
        if not isinstance(base, Mapping):
            raise InputError("base: expected a table of run options ([base])")
        base = dict(base)
        try:
            base_run = build_run(base, materials)
        except InputError as e:
            raise InputError(f"base: {e}") from None
        unknowns = _unknowns(d.get("unknowns"))
        table = MaterialTable(materials)
        for u in unknowns:  # the path must apply to this base (e.g. no layer path on a wall)
            try:
                apply(base_run, {u.path: float(u.to_value(0.5))}, table)
            except InputError as e:
                raise InputError(f"unknowns.{u.path}: {e}") from None
        data = _data(d.get("data"), Path(root))
        sampler = _sampler(d.get("sampler"), len(unknowns))
        return cls(base, materials, unknowns, data, sampler, dict(d))


# ------------------------------------------------------------------------------------------------
# [unknowns]


def _unknowns(table) -> tuple[Unknown, ...]:
    if not table:
        raise InputError('unknowns: give at least one, e.g. "medium.youngs_modulus" = '
                         '{ range = ["0.5GPa", "20GPa"], prior = "log-uniform" }')
    if not isinstance(table, Mapping):
        raise InputError("unknowns: expected a table of PATH = { range = [LO, HI] }")
    return tuple(_unknown(str(p), row) for p, row in table.items())


def _unknown(path: str, row) -> Unknown:
    w = f"unknowns.{path}"
    try:
        par: Parameter = parameter(path)
    except InputError as e:
        raise InputError(f"{w}: {e}") from None
    if par.kind != "float":
        raise InputError(f"{w}: not a continuous parameter ({par.kind}); an unknown is a number")
    if not isinstance(row, Mapping):
        raise InputError(f"{w}: expected {{ range = [LO, HI], prior = ... }}, got {show(row)}")
    allowed = ("range", "prior", "mean", "std")
    bad = sorted(set(row) - set(allowed))
    if bad:
        raise InputError(f"{w}: unknown key(s) {', '.join(bad)}; known: {', '.join(allowed)}")
    unit = par.unit or "1"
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
    return Unknown(path, par.unit, float(low), float(high), prior, mean, std)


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


def _rows_from_traces(path: Path, opts: Mapping[str, Any]) -> tuple[list[dict], list[str]]:
    from granwave import signals
    from granwave.features import analyze_traces

    ds = signals.read_traces(str(path), time_unit=opts.get("time_unit"), channel=opts.get("channel"),
                             sensitivity=opts.get("sensitivity"))
    if opts.get("low_pass") is not None:
        ds = signals.low_pass(ds, opts["low_pass"])
    result = analyze_traces(ds, k_sigma=float(opts.get("k_sigma", 5.0)))
    notes = [f"strike {r['strike']} rejected: {r['reason']}" for r in result["rejected"]]
    if not result["strikes"]:
        reasons = "; ".join(notes) or "no strike"
        raise InputError(f"data.file {path.name}: no incident wave and PSW found in any strike ({reasons})")
    return result["strikes"], notes


_DATA_KEYS = ("file", "strikes", "features", "discrepancy", "time_unit", "channel", "sensitivity",
              "low_pass", "k_sigma", "coupling")


def _data(table, root: Path) -> ObservedFeatures:
    if not isinstance(table, Mapping) or not table:
        raise InputError('data: missing; give [data] file = "strikes.csv" (traces or a features table)')
    bad = sorted(set(table) - set(_DATA_KEYS))
    if bad:
        raise InputError(f"data: unknown key(s) {', '.join(bad)}; known: {', '.join(_DATA_KEYS)}")
    if ("file" in table) == ("strikes" in table):
        raise InputError("data: give file (traces or a features table) or strikes (inline rows), one of them")
    notes: list[str] = []
    if "file" in table:
        path = Path(str(table["file"]))
        path = path if path.is_absolute() else root / path
        if not path.is_file():
            raise InputError(f"data.file: {str(path)!r} not found")
        source = str(path)
        if is_features_table(path):
            rows = _rows_from_table(path)
        else:
            rows, notes = _rows_from_traces(path, table)
    else:
        rows, source = table["strikes"], "inline"
        if not isinstance(rows, list) or not all(isinstance(r, Mapping) for r in rows):
            raise InputError("data.strikes: expected a list of tables, one per strike")
    strikes = []
    for i, r in enumerate(rows):
        strikes.append({k: _number(r.get(k), f"data strike {i}.{k}")
                        for k in (*FIT_FEATURES, *(f"{f}_err" for f in FIT_FEATURES)) if k in r})
    if not strikes:
        raise InputError(f"data: {source} has no strike")
    counts = {f: sum(1 for s in strikes if s.get(f) is not None) for f in FIT_FEATURES}
    if all(c == 0 for c in counts.values()):
        raise InputError(f"data: no incident wave or PSW in {source} (no strike has {', '.join(FIT_FEATURES)})")
    features = table.get("features")
    if features is None:
        features = [f for f in FIT_FEATURES if counts[f] >= 2]
        if not features:
            raise InputError(f"data: fewer than 2 strikes with a feature in {source}: the scatter "
                             "(standard error) needs at least 2")
    if isinstance(features, str):
        features = [features]
    if not isinstance(features, list) or not features:
        raise InputError(f"data.features: expected a list of {', '.join(FIT_FEATURES)}")
    for f in features:
        if f not in FIT_FEATURES:
            raise InputError(f"data.features: unknown feature {show(f)}; known: {', '.join(FIT_FEATURES)}")
        if counts[f] == 0:
            raise InputError(f"data.features: the data lack {f} ({source}: no strike has it)")
        if counts[f] < 2:
            raise InputError(f"data.features: {f} in only {counts[f]} strike of {source}: the scatter "
                             "(standard error) needs at least 2 strikes")
    disc_in = table.get("discrepancy", {}) or {}
    if not isinstance(disc_in, Mapping):
        raise InputError("data.discrepancy: expected a table FEATURE = VALUE")
    for k in disc_in:
        if k not in features:
            raise InputError(f"data.discrepancy.{k}: not a fitted feature ({', '.join(features)})")
    mean, sem, det, disc, sigma, n = {}, {}, {}, {}, {}, {}
    import numpy as np

    for f in features:
        x = np.array([s[f] for s in strikes if s.get(f) is not None])
        errs = [s.get(f"{f}_err") for s in strikes if s.get(f) is not None]
        e = np.array([v for v in errs if v is not None])
        n[f] = int(x.size)
        mean[f] = float(x.mean())
        sem[f] = float(x.std(ddof=1) / math.sqrt(x.size))
        det[f] = float(e.mean() / math.sqrt(x.size)) if e.size else 0.0
        disc[f] = parse_quantity(disc_in.get(f, 0.0), FIT_FEATURES[f], f"data.discrepancy.{f}")
        if disc[f] < 0:
            raise InputError(f"data.discrepancy.{f}: must be >= 0, got {disc[f]!r}")
        sigma[f] = math.sqrt(sem[f] ** 2 + det[f] ** 2 + disc[f] ** 2)
        if not sigma[f] > 0:
            raise InputError(f"data: {f} has no scatter and no detection error in {source}; give "
                             f"data.discrepancy.{f} > 0")
        if n[f] < len(strikes):
            notes.append(f"{f}: in {n[f]} of {len(strikes)} strikes")
    coupling = table.get("coupling", "ac")
    if coupling not in ("ac", "dc"):
        raise InputError(f"data.coupling must be ac (dynamic forces: a piezo, baseline-corrected "
                         f"traces) or dc (total forces, the preload included), got {show(coupling)}")
    return ObservedFeatures(tuple(features), tuple(strikes), mean, sem, det, disc, sigma, n, source,
                            tuple(notes), coupling)


# ------------------------------------------------------------------------------------------------
# [sampler]


def _sampler(table, ndim: int) -> SamplerSettings:
    table = table or {}
    if not isinstance(table, Mapping):
        raise InputError("sampler: expected a table (walkers, steps, burn, seed, threads, start)")
    allowed = ("walkers", "steps", "burn", "seed", "threads", "start")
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
    burn = integer("burn", steps // 2, 0)
    if burn >= steps:
        raise InputError(f"sampler.burn: must be < steps = {steps}, got {burn}")
    start = table.get("start", "scan")
    if start not in ("scan", "prior"):
        raise InputError(f"sampler.start: must be scan or prior, got {show(start)}")
    return SamplerSettings(walkers, steps, burn, integer("seed", None, 0), integer("threads", None, 1), start)


__all__ = ["FIT_FEATURES", "FitSpec", "ObservedFeatures", "PRIORS", "SamplerSettings", "Unknown",
           "is_features_table"]
