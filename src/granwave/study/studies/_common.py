"""Shared pieces of the studies: the study set-up, one simulated point, metrics, datasets.

Every study runs :func:`granwave.simulate` on the paper's chain (20 beads of 440C steel, R = 4.76 mm,
gamma_c = 4.582 kg/s, striker identical to the beads dropped from 1 cm, sensor on bead 7) unless its
:class:`StudySetup` says otherwise, and returns an :class:`xarray.Dataset` whose attributes hold the
full configuration as JSON. The measured quantities are those of :mod:`granwave.metrics` (names,
units, long names), computed by :mod:`granwave.analysis` (one definition of each number).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr
from tqdm.auto import tqdm

from granwave._version import __version__
from granwave.core.errors import InputError, show
from granwave.metrics import METRICS, WAVE_METRICS
from granwave.metrics.waves import detect_waves, run_metrics, wall_contact_interval
from granwave.model.chain import Chain, Striker
from granwave.model.options import RunOptions
from granwave.results import CITATION

#: simulated time of every 20-bead study [s] (Fig. 3: the record ends at 1.5 ms)
T_END = 1.5e-3
#: the instrumented bead of Sec. II / Fig. 3
SENSOR = 7
#: radius of the slender rods and of the composite layers (Sec. II) [m]
ROD_RADIUS = 9.525e-3
#: :class:`granwave.RunOptions` fields a study sets itself: ``t_end`` and ``sensors`` from its
#: set-up (``StudySetup.t_end``, ``StudySetup.sensor``), ``record`` from what it measures
STUDY_RUN_FIELDS = ("t_end", "sensors", "record")
#: a contact is "open" when the overlap is below this [m] (0.1 nm: numerically exact zero is
#: ~1e-13 m; a real gap opening is tens of nm or more)
GAP_TOLERANCE = 1e-10


def paper_chain(n_beads: int = 20) -> Chain:
    """The chain of Sec. II: ``n_beads`` 440C spheres, R = 4.76 mm, gamma_c = 4.582 kg/s (Eq. 15)."""
    return Chain.uniform(n_beads, "steel_440c", 4.76e-3)


def _overrides(options) -> dict[str, Any]:
    """``options`` (a mapping of :class:`RunOptions` fields, or a RunOptions: the fields it changes
    from the defaults), validated by RunOptions and in its normalised form (e.g. gravity=False ->
    0.0)."""
    if options is None:
        return {}
    if isinstance(options, RunOptions):
        default = RunOptions()
        options = {f.name: getattr(options, f.name) for f in dataclasses.fields(RunOptions)
                   if getattr(options, f.name) != getattr(default, f.name)}
    elif not isinstance(options, Mapping):
        raise InputError(f"study options must be a granwave.RunOptions or a mapping of its "
                         f"fields, got {type(options).__name__}")
    reserved = [k for k in STUDY_RUN_FIELDS if k in options]
    if reserved:
        raise InputError(f"{', '.join(reserved)}: set by the study itself (give t_end and sensor "
                         f"to the StudySetup; the study chooses what it records)")
    ref = RunOptions().replace(**options)  # unknown names and bad values are named here
    return {k: getattr(ref, k) for k in options}


@dataclass(frozen=True)
class StudySetup:
    """What every study runs on: the chain, the striker, the sensor, the record length, the run
    options and whether to show progress.

    ``chain`` and ``striker`` default to the paper's (:func:`paper_chain`, a 1 cm drop);
    ``options`` are :class:`granwave.RunOptions` fields replacing the defaults of every run of the
    study (``{"gravity": 0}``, ``{"method": "verlet"}``, ...), given as a mapping or as a
    RunOptions (the fields it changes); ``t_end``, ``sensors`` and ``record`` are set by the
    study. Everything is validated on construction.

    Examples
    --------
    >>> setup = StudySetup(sensor=4, options={"gravity": 0})
    >>> setup.replace(t_end=1e-3).t_end
    0.001
    """

    chain: Chain | None = None
    striker: Striker | None = None
    sensor: int = SENSOR
    t_end: float = T_END
    options: Mapping[str, Any] = field(default_factory=dict)
    progress: bool = False

    def __post_init__(self) -> None:
        s = object.__setattr__
        if self.chain is not None and not isinstance(self.chain, Chain):
            raise InputError(f"chain must be a granwave.Chain, got {type(self.chain).__name__}")
        if self.striker is not None and not isinstance(self.striker, Striker):
            raise InputError(f"striker must be a granwave.Striker, got "
                             f"{type(self.striker).__name__}")
        try:
            (sensor,) = RunOptions(sensors=(self.sensor,)).sensors
        except InputError:
            sensor = 0
        if sensor < 1:
            raise InputError(f"sensor must be one bead number >= 1, got {show(self.sensor)}")
        s(self, "sensor", sensor)
        s(self, "t_end", RunOptions(t_end=self.t_end).t_end)
        if not isinstance(self.progress, (bool, np.bool_)):
            raise InputError(f"progress must be true or false, got {show(self.progress)}")
        s(self, "progress", bool(self.progress))
        s(self, "options", dict(_overrides(self.options)))  # (a dict: picklable, for workers)

    def replace(self, **changes) -> StudySetup:
        """A copy with some fields changed (``options`` replaces the options as a whole)."""
        unknown = sorted(set(changes) - set(SETUP_FIELDS))
        if unknown:
            raise InputError(f"unknown study set-up field(s) {', '.join(unknown)}; known: "
                             f"{', '.join(SETUP_FIELDS)}")
        return dataclasses.replace(self, **changes)

    def models(self, n_beads: int = 20) -> tuple[Chain, Striker]:
        """The chain (default :func:`paper_chain` of ``n_beads``) and the striker (default: 1 cm
        drop)."""
        return (paper_chain(n_beads) if self.chain is None else self.chain,
                Striker() if self.striker is None else self.striker)

    def run_options(self, *, sensors: Sequence[int] = (), record: str = "sensors",
                    **defaults) -> RunOptions:
        """The options of the study's runs: the set-up's ``t_end``, the study's ``sensors`` and
        ``record``, the study's own ``defaults`` replaced by :attr:`options`."""
        return RunOptions(t_end=self.t_end, sensors=tuple(sensors), record=record).replace(
            **{**defaults, **self.options})

    def iterate(self, items: Iterable, desc: str, total: int | None = None) -> Iterator:
        """``items``, with a progress bar when :attr:`progress`."""
        return progress_iter(items, desc, self.progress, total)


#: the fields of :class:`StudySetup`
SETUP_FIELDS = tuple(f.name for f in dataclasses.fields(StudySetup))


def study_setup(setup: StudySetup | None = None, **keywords) -> StudySetup:
    """The set-up of a study call: ``setup`` (default :class:`StudySetup`) with ``keywords``
    applied, the thin keyword layer of every ``run()``.

    A keyword that names a set-up field (``chain``, ``striker``, ``sensor``, ``t_end``,
    ``progress``, ``options``) replaces it (None: keep the set-up's); any other is a
    :class:`granwave.RunOptions` field added to the set-up's options (``gravity=0``), validated
    by RunOptions.
    """
    if setup is None:
        setup = StudySetup()
    elif not isinstance(setup, StudySetup):
        raise InputError(f"setup must be a granwave.study.studies.StudySetup, got "
                         f"{type(setup).__name__}")
    own = {k: v for k, v in keywords.items() if k in SETUP_FIELDS and v is not None}
    extra = {k: v for k, v in keywords.items() if k not in SETUP_FIELDS}
    if not own and not extra:
        return setup
    if extra:
        try:
            _overrides(extra)
        except InputError as e:
            if "unknown run option" not in str(e):
                raise
            raise InputError(f"{e} (or a study set-up field: {', '.join(SETUP_FIELDS)})") from None
        own["options"] = {**own.get("options", setup.options), **extra}
    return setup.replace(**own)


def progress_iter(items: Iterable, desc: str, enabled: bool, total: int | None = None) -> Iterator:
    """``items``, wrapped in a tqdm progress bar (on stderr) when ``enabled``."""
    if not enabled:
        yield from items
        return
    yield from tqdm(items, desc=desc, total=total, leave=False, unit="run")


def nan_if_none(x: float | None) -> float:
    return math.nan if x is None else float(x)


def metric_var(dims, data, name: str) -> xr.Variable:
    """A variable holding the metric ``name`` of :data:`granwave.metrics.METRICS` (its unit and
    long name)."""
    return xr.Variable(dims, np.asarray(data, dtype=float), attrs=METRICS[name].attrs)


def wave_values(ds: xr.Dataset, sensor: int = SENSOR) -> dict[str, float]:
    """The wave metrics of ``sensor`` (:meth:`granwave.analysis.WaveDetection.metrics`), NaN where
    absent."""
    return {k: nan_if_none(v) for k, v in detect_waves(ds, sensor).metrics().items()}


def run_values(ds: xr.Dataset) -> dict[str, float]:
    """The run metrics (:func:`granwave.analysis.run_metrics`), NaN where absent."""
    return {k: nan_if_none(v) for k, v in run_metrics(ds).items()}


def metric_vars(dims, rows: Sequence[Mapping[str, float]],
                names: Sequence[str] = WAVE_METRICS) -> dict[str, xr.Variable]:
    """One variable per metric of ``names`` over the rows of ``dims`` (one row per point)."""
    return {n: metric_var(dims, [r[n] for r in rows], n) for n in names}


def last_contact_overlap(ds: xr.Dataset) -> np.ndarray:
    """Overlap of the last bead-bead contact N (beads N-1 and N) [m] over time.

    Displacements are measured from rest, so the overlap is ``u_{N-1} - u_N`` plus the contact's
    overlap at t = 0 (> 0: compressed, < 0: a gap).
    """
    beads = ds.bead.values
    n = int(beads.max())
    if n < 2 or (n - 1) not in beads:
        raise ValueError("the last contact needs beads N-1 and N recorded (record='all')")
    u = ds.displacement
    d0 = float(ds.initial_overlap.sel(contact=n)) if "initial_overlap" in ds else 0.0
    return (u.sel(bead=n - 1) - u.sel(bead=n)).values + d0


def crossings(t: np.ndarray, y: np.ndarray, *, rising: bool, after: float = -math.inf,
              level: float = 0.0) -> list[float]:
    """Times [s] where ``y`` crosses ``level`` upwards (``rising``) or downwards, after ``after``."""
    above = y > level
    idx = np.nonzero(above[1:] != above[:-1])[0]
    out = []
    for i in idx:
        if bool(above[i + 1]) != rising:
            continue
        ya, yb = y[i] - level, y[i + 1] - level
        tc = t[i] + (t[i + 1] - t[i]) * ya / (ya - yb) if ya != yb else t[i]
        if tc > after:
            out.append(float(tc))
    return out


def collisions(ds: xr.Dataset) -> tuple[list[float], list[float], float]:
    """Collisions of the last bead with its neighbour after the wall impact (Fig. 5).

    Returns ``(closings, openings, start)``: the times at which contact N (beads N-1 and N) closes
    again and opens after the start of the first dynamic wall contact ``start``
    (:func:`granwave.analysis.wall_contact_interval`). A hard wall gives no opening at all (a single
    strong collision, Sec. V.A); a soft one a sequence of openings and closings, the first and
    second closings being the first and second collisions of Fig. 5(b).
    """
    start, _ = wall_contact_interval(ds)
    t = ds.time.values
    delta = last_contact_overlap(ds)
    level = -GAP_TOLERANCE
    openings = crossings(t, delta, rising=False, after=start, level=level)
    closings = [c for c in crossings(t, delta, rising=True, after=start, level=level)
                if openings and c > openings[0]]
    return closings, openings, start


def var(dims, data, units: str, long_name: str) -> xr.Variable:
    return xr.Variable(dims, np.asarray(data), attrs={"units": units, "long_name": long_name})


def study_dataset(name: str, title: str, data_vars: dict, coords: dict, *, config: dict,
                  attrs: Mapping[str, Any] | None = None) -> xr.Dataset:
    """A study result: variables with units and long names, provenance in the attributes."""
    ds = xr.Dataset(data_vars, coords=coords)
    ds.attrs = {
        "title": f"granwave reproduction of {title}",
        "study": name,
        "granwave_version": __version__,
        "citation": CITATION,
        "config": json.dumps(config, sort_keys=True, default=str),
    }
    for k, v in (attrs or {}).items():
        ds.attrs[k] = (int(v) if isinstance(v, (bool, np.bool_))
                       else float("nan") if v is None else v)
    return ds


def base_config(setup: StudySetup, chain: Chain, striker: Striker, run: RunOptions, *,
                sensor: int | list[int] | None, **extra) -> dict:
    """The part of a study's configuration every study shares: the models, the set-up's option
    overrides (``simulate_options``) and the full options of its runs (``run_options``)."""
    return {
        "chain": chain.to_dict(),
        "striker": striker.to_dict(chain),
        "sensor": sensor,
        "t_end_s": run.t_end,
        "simulate_options": dict(setup.options),
        "run_options": run.to_dict(),
        **extra,
    }


def plt():
    """matplotlib.pyplot with a non-interactive backend (imported lazily)."""
    import matplotlib  # (lazy: matplotlib loads when a figure is drawn)

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as pyplot  # (lazy: matplotlib loads when a figure is drawn)

    return pyplot


def finite(x) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    return a[np.isfinite(a)]


def monotonic(values, *, increasing: bool) -> bool:
    """True when the finite ``values`` (in grid order) are strictly monotonic."""
    v = finite(values)
    if v.size < 2:
        return False
    d = np.diff(v)
    return bool(np.all(d > 0) if increasing else np.all(d < 0))


def value_range(values) -> list[float]:
    """[min, max] of the finite values (NaN, NaN if none)."""
    v = finite(values)
    return [float(v.min()), float(v.max())] if v.size else [math.nan, math.nan]


def sel_value(ds: xr.Dataset, name: str, **where) -> float:
    """A scalar of ``ds[name]`` at the coordinate values ``where`` (nearest for floats)."""
    da = ds[name]
    for dim, value in where.items():
        if np.issubdtype(da[dim].dtype, np.floating):
            da = da.sel({dim: value}, method="nearest")
        else:
            da = da.sel({dim: value})
    return float(da)
