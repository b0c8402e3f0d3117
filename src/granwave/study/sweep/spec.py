"""Sweep descriptions: a base run, axes over any model parameter, how they combine, what to keep.

A sweep is a TOML file (or the same dictionary in Python)::

    combine = "product"            # or "zip"
    outputs = ["psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio"]
    [base]                         # any `granwave simulate` option, long name with underscores
    wall = "ptfe"
    t_end = 1.5e-3
    [axes]
    "medium.youngs_modulus" = { logspace = [9.0, 11.5, 12] }
    "striker.velocity" = [0.3, 0.443, 0.6]

Each axis names a parameter by a dotted path (:data:`PATHS`, ``medium.layers[i].*``) or by a plain
option name of :data:`granwave.config.DEFAULTS`. Errors are ``ValueError`` naming the key path.
"""

from __future__ import annotations

import difflib
import functools
import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from granwave.config import DEFAULTS, MaterialTable, Run, build_run, read_toml, user_materials
from granwave.config import paths as P
from granwave.core.errors import InputError
from granwave.core.units import parse_quantity
from granwave.metrics import HISTORY_OUTPUTS, check_kind_metric, scalar_metrics
from granwave.model.sensors import SENSOR_KINDS
from granwave.solver import batch as _batch
from granwave.vocabulary import aliases

COMBINES = ("product", "zip")
DEFAULT_OUTPUTS = ("psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio", "wall_contact_time_s")
TOP_LEVEL_KEYS = ("combine", "outputs", "base", "axes", "sensor", "batch_size", "title",
                  "description", "materials")
#: axes that replace the material the last bead touches (and so its modulus)
_CONTACT_MATERIAL_PATHS = ("medium.material", "wall", "rod", "layers", "medium.layers[0].material")
#: the most values one axis may have (a larger one is almost certainly a typo)
MAX_AXIS_VALUES = 1_000_000


def _q(path: str) -> str:
    return f'axes."{path}"'


def dim_name(path: str) -> str:
    """Dimension name of an axis: the path with every non-alphanumeric run turned into ``_``."""
    return re.sub(r"[^0-9A-Za-z]+", "_", path).strip("_")


@dataclass(frozen=True)
class Axis:
    """One swept parameter: its path, dimension name, values, kind and unit."""

    path: str
    values: tuple
    spacing: str = "list"  # list | linspace | logspace | range

    @property
    def name(self) -> str:
        return dim_name(self.path)

    @property
    def parameter(self) -> P.Parameter:
        return P.parameter(self.path)

    @property
    def kind(self) -> str:
        return self.parameter.kind

    @property
    def unit(self) -> str:
        return self.parameter.unit

    @property
    def description(self) -> str:
        return self.parameter.description

    def __len__(self) -> int:
        return len(self.values)


def _param(path: str) -> P.Parameter:
    try:
        return P.parameter(path)
    except InputError as e:
        raise InputError(f"axes.{e}") from None


def _sensor_kinds(base: dict, axes) -> tuple[str, ...]:
    """The sensor kinds the points of a sweep measure: the base's and those of a sensor_kind axis."""
    kinds = [str(base.get("sensor_kind", "force"))]
    for a in axes:
        if aliases().get(a.path, a.path) == "options.sensor_kind":
            kinds = [str(v) for v in a.values]
    return tuple(k for k in dict.fromkeys(kinds) if k in SENSOR_KINDS)


def _expand(path: str, raw, kind: str, unit: str = "") -> tuple[tuple, str]:
    """Axis values from a list or a {linspace|logspace|range = [...]} table."""
    where = _q(path)
    if isinstance(raw, dict):
        if len(raw) != 1:
            raise ValueError(f"{where}: give one of linspace, logspace, range or values, got "
                             f"{sorted(raw)}")
        (how, spec), = raw.items()
        if how == "values":
            return _expand(path, spec, kind, unit)
        if how not in ("linspace", "logspace", "range"):
            raise ValueError(f"{where}: unknown value generator {how!r}; use linspace = [a, b, n], "
                             "logspace = [a, b, n] (10^a..10^b), range = [start, stop, step] "
                             "or a list")
        if kind not in ("float", "int"):
            raise ValueError(f"{where}: {how} needs a numeric parameter; give a list")
        if not isinstance(spec, (list, tuple)) or len(spec) not in ((3,) if how != "range"
                                                                    else (2, 3)):
            raise ValueError(f"{where}.{how}: expected [start, stop, n]"
                             if how != "range" else f"{where}.range: expected [start, stop, step]")
        if how == "range":
            if not all(isinstance(x, int) and not isinstance(x, bool) for x in spec):
                raise ValueError(f"{where}.range: expected integers [start, stop, step], got "
                                 f"{list(spec)}")
            if len(spec) == 3 and spec[2] == 0:
                raise ValueError(f"{where}.range[2]: the step must not be 0")
            r = range(*spec)
            if len(r) > MAX_AXIS_VALUES:
                raise ValueError(f"{where}.range: {len(r):,} values (limit {MAX_AXIS_VALUES:,})")
            vals = tuple(r)
            if not vals:
                raise ValueError(f"{where}.range = {list(spec)}: empty axis")
            return vals, "range"
        bound_unit = unit if how == "linspace" else "1"  # logspace bounds are exponents
        a = parse_quantity(spec[0], bound_unit or "1", f"{where}.{how}[0]")
        b = parse_quantity(spec[1], bound_unit or "1", f"{where}.{how}[1]")
        n = spec[2]
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            raise ValueError(f"{where}.{how}[2]: the number of points must be an integer >= 1, "
                             f"got {n!r}")
        if n > MAX_AXIS_VALUES:
            raise ValueError(f"{where}.{how}[2]: {n:,} points (limit {MAX_AXIS_VALUES:,}); the "
                             "third number is the count of points, e.g. [0.1, 1, 10]")
        if not (math.isfinite(a) and math.isfinite(b)):
            raise ValueError(f"{where}.{how}: bounds must be finite, got {a!r}, {b!r}")
        arr = np.linspace(a, b, n) if how == "linspace" else np.logspace(a, b, n)
        vals = tuple(float(x) for x in arr)
        if kind == "int":
            vals = tuple(int(round(x)) for x in vals)
        if len(set(vals)) != len(vals):
            raise ValueError(f"{where}.{how} = {list(spec)}: repeated values "
                             f"{sorted(x for x in set(vals) if vals.count(x) > 1)} (an integer "
                             "parameter rounds them); use range = [start, stop, step] or fewer "
                             "points")
        return vals, how
    if isinstance(raw, (str, int, float, bool)):
        raw = [raw]
    if isinstance(raw, np.ndarray):
        raw = raw.tolist()
    if not isinstance(raw, (list, tuple)):
        raise ValueError(f"{where}: expected a list of values or a table "
                         f"{{ linspace = [a, b, n] }}, got {type(raw).__name__}")
    if not raw:
        raise ValueError(f"{where}: empty axis (give at least one value)")
    out = []
    for k, v in enumerate(raw):
        w = f"{where}[{k}]"
        if kind == "float":
            if isinstance(v, bool):
                raise ValueError(f"{w}: expected a number, got {v!r}")
            out.append(parse_quantity(v, unit or "1", w))
        elif kind == "int":
            if isinstance(v, bool) or not isinstance(v, (int, float)) or int(v) != v:
                raise ValueError(f"{w}: expected an integer, got {v!r}")
            out.append(int(v))
        elif kind == "bool":
            if not isinstance(v, bool):
                raise ValueError(f"{w}: expected true or false, got {v!r}")
            out.append(v)
        else:
            if not isinstance(v, str):
                raise ValueError(f"{w}: expected a string, got {v!r}")
            out.append(v)
    if len(set(out)) != len(out):
        raise ValueError(f"{where}: repeated values {sorted(x for x in set(out) if out.count(x) > 1)}")
    return tuple(out), "list"


def apply_point(base: dict, assignment: dict[str, object],
                materials: dict | None = None) -> Run:
    """The :class:`Run` of ``base`` options with ``{path: value}`` applied (errors name the path)."""
    table = MaterialTable(materials)
    run = build_run(base, table.user)
    return P.apply(run, assignment, table)


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: base options, axes, combination, outputs (see the module docstring).

    Immutable (its canonical JSON and config hash are computed once): change a sweep with
    :func:`dataclasses.replace` or build a new one, do not edit ``base`` in place.
    """

    base: dict
    axes: tuple[Axis, ...]
    combine: str = "product"
    outputs: tuple[str, ...] = DEFAULT_OUTPUTS
    histories: tuple[str, ...] = ()
    sensor: int | None = None
    batch_size: int | None = None
    title: str = ""
    #: user materials, as their [materials.NAME] tables
    materials: dict = field(default_factory=dict)

    # -- construction ----------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, d: dict, *, validate: bool = True) -> SweepSpec:
        """From the TOML structure (a dict); all checks run and errors name the key path."""
        if not isinstance(d, dict):
            raise ValueError("sweep: expected a table")
        unknown = sorted(set(d) - set(TOP_LEVEL_KEYS))
        if unknown:
            raise ValueError(f"unknown top-level key(s) {', '.join(unknown)}; known: "
                             f"{', '.join(TOP_LEVEL_KEYS)}")
        combine = d.get("combine", "product")
        if combine not in COMBINES:
            raise ValueError(f"combine must be one of {', '.join(COMBINES)}, got {combine!r}")
        base = d.get("base", {}) or {}
        if not isinstance(base, dict):
            raise ValueError("base: expected a table of run options")
        bad = sorted(set(base) - set(DEFAULTS))
        if bad:
            close = {b: difflib.get_close_matches(b, list(DEFAULTS), n=1) for b in bad}
            hint = "".join(f" (base.{b}: did you mean {c[0]}?)" for b, c in close.items() if c)
            raise ValueError(f"base: unknown option(s) {', '.join(bad)}{hint}; known: "
                             f"{', '.join(DEFAULTS)}")
        for key, value in base.items():  # (the spec travels as JSON to its workers)
            if not isinstance(value, (str, int, float, bool, list, type(None))):
                kind = type(value).__name__
                hint = (": give its name, and define your own in [materials.NAME]"
                        if kind == "Material" else ": give a number, text or list")
                raise ValueError(f"base.{key}: a {kind} cannot be written in a sweep file{hint}")
        raw_axes = d.get("axes")
        if not raw_axes or not isinstance(raw_axes, dict):
            raise ValueError("axes: give at least one axis, e.g. "
                             '"striker.velocity" = [0.3, 0.6]')
        axes = []
        seen: dict[str, str] = {}
        for path, raw in raw_axes.items():
            path = str(path).strip()
            param = _param(path)
            key = aliases().get(path, path)  # (t_end and options.t_end: one parameter)
            if key in seen or dim_name(path) in {dim_name(p) for p in seen.values()}:
                raise ValueError(f"{_q(path)}: the same parameter as {_q(seen.get(key, path))}")
            seen[key] = path
            vals, how = _expand(path, raw, param.kind, param.unit)
            axes.append(Axis(path, vals, how))
        if base.get("wall_modulus") is not None:
            changes = [a.path for a in axes if a.path in _CONTACT_MATERIAL_PATHS]
            if changes:
                raise ValueError(f"base.wall_modulus overrides the modulus of the material that "
                                 f'{_q(changes[0])} changes: remove one of them (or sweep '
                                 '"medium.youngs_modulus" too)')
        if combine == "zip":
            lens = {a.path: len(a) for a in axes}
            if len(set(lens.values())) > 1:
                raise ValueError('axes: combine = "zip" needs axes of equal length; got '
                                 + ", ".join(f'"{p}" ({n})' for p, n in lens.items()))
        outs = d.get("outputs", list(DEFAULT_OUTPUTS))
        if isinstance(outs, str):
            outs = [outs]
        if not outs:
            raise ValueError("outputs: give at least one output")
        scalars, hists = [], []
        kinds = _sensor_kinds(base, axes)
        known = tuple(dict.fromkeys(n for kind in kinds for n in scalar_metrics(kind)))
        every = {n for kind in SENSOR_KINDS for n in scalar_metrics(kind)}
        for k, o in enumerate(outs):
            if o in every:  # (a peak in another kind's unit: said so, with the name to give)
                scalars.append(check_kind_metric(o, kinds, f"outputs[{k}]"))
            elif o in HISTORY_OUTPUTS:
                hists.append(o)
            else:
                raise ValueError(f"outputs[{k}]: unknown output {o!r}; known: "
                                 f"{', '.join(known + HISTORY_OUTPUTS)}")
        if len(set(outs)) != len(outs):
            raise ValueError("outputs: repeated names")
        if hists:
            for a in axes:
                if a.path in ("t_end", "output_interval"):
                    raise ValueError(f"{_q(a.path)}: histories ({', '.join(hists)}) need one time "
                                     "axis for every point; do not sweep t_end or output_interval")
        sensor = d.get("sensor")
        if sensor is not None and (not isinstance(sensor, int) or sensor < 1):
            raise ValueError(f"sensor must be a bead number >= 1, got {sensor!r}")
        bs = d.get("batch_size")
        if bs is not None and (not isinstance(bs, int) or isinstance(bs, bool) or bs < 1):
            raise ValueError(f"batch_size must be an integer >= 1, got {bs!r}")
        materials = d.get("materials") or {}
        user_materials(materials)  # checked here, built again where the runs are
        spec = cls(dict(base), tuple(axes), combine, tuple(scalars), tuple(hists), sensor, bs,
                   str(d.get("title", "")), dict(materials))
        if validate:
            spec.validate()
        return spec

    @classmethod
    def from_toml(cls, path: str | Path) -> SweepSpec:
        """Read a sweep file."""
        return cls.from_dict(read_toml(path, "sweep file"))

    def to_dict(self) -> dict:
        """The canonical form (what the store records and what the config hash is taken of)."""
        return {
            "combine": self.combine,
            "base": {k: self.base[k] for k in sorted(self.base)},
            "axes": {a.path: list(a.values) for a in self.axes},
            "outputs": list(self.outputs) + list(self.histories),
            "sensor": self.sensor,
            **({"materials": self.materials} if self.materials else {}),
        }

    def to_json(self) -> str:
        return self._canonical_json

    @functools.cached_property
    def _canonical_json(self) -> str:  # (once: a 10,000-value axis takes ~7 ms to encode)
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))

    @functools.cached_property
    def transport_json(self) -> str:
        """The spec as workers rebuild it (:func:`granwave.study.sweep.run.compute_points`): the
        canonical form with the axes in their order (the hash's sorted keys would reorder them,
        and a product sweep's flat point index depends on that order)."""
        return json.dumps(self.to_dict(), separators=(",", ":"))

    @functools.cached_property
    def config_hash(self) -> str:
        """SHA-256 of the canonical form (batch size and title excluded: they change no result)."""
        return hashlib.sha256(self.to_json().encode()).hexdigest()

    # -- the grid --------------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, ...]:
        return (len(self.axes[0]),) if self.combine == "zip" else tuple(len(a) for a in self.axes)

    @property
    def dims(self) -> tuple[str, ...]:
        return ("point",) if self.combine == "zip" else tuple(a.name for a in self.axes)

    @property
    def n_points(self) -> int:
        return int(np.prod(self.shape))

    def assignment(self, flat: int) -> dict[str, object]:
        """{path: value} of point ``flat`` (C order over the axes; zip: the index)."""
        if self.combine == "zip":
            return {a.path: a.values[flat] for a in self.axes}
        idx = np.unravel_index(flat, self.shape)
        return {a.path: a.values[int(i)] for a, i in zip(self.axes, idx, strict=True)}

    @functools.cached_property
    def material_table(self) -> MaterialTable:
        """The built-in and the sweep's own materials."""
        return MaterialTable(user_materials(self.materials))

    @functools.cached_property
    def base_run(self) -> Run:
        """The base run, built once (each point sets its parameters on it)."""
        return build_run(self.base, self.material_table.user)

    def run(self, flat: int) -> Run:
        """The :class:`Run` of point ``flat``."""
        return P.apply(self.base_run, self.assignment(flat), self.material_table)

    # -- validation ------------------------------------------------------------------------------
    def validate(self) -> None:
        """Build the base and the axis values (others at their first value); nothing is run.

        Every value of a short or non-numeric axis is built; of a long numeric axis (more than
        VALIDATE_ALL values) the first, last, smallest and largest, where range limits bite (the
        others are built when they run; a failing point is recorded, not fatal). A failure raises
        ValueError naming ``base`` or ``axes."PATH"[k]``. Combinations beyond one varied axis are
        checked when they run.
        """
        def check(assign: dict) -> str | None:
            try:
                _batch.prepare(P.apply(self.base_run, assign, self.material_table))
            except (ValueError, KeyError, TypeError) as e:
                return str(e.args[0]) if isinstance(e, KeyError) and e.args else str(e)
            return None

        first = {a.path: a.values[0] for a in self.axes}
        if check(first) is not None:
            for a in self.axes:
                msg = check({a.path: a.values[0]})
                if msg is not None and check({}) is None:
                    raise ValueError(f"{_q(a.path)}[0] = {a.values[0]!r}: "
                                     f"{_own(msg, a.path, a.values[0])}")
            msg = check({}) or check(first)
            raise ValueError(f"base: {msg}")
        for a in self.axes:
            for k in _values_to_check(a.values):
                v = a.values[k]
                msg = check({**first, a.path: v})
                if msg is not None:
                    raise ValueError(f"{_q(a.path)}[{k}] = {v!r}: {_own(msg, a.path, v)}")
        if self.sensor is not None:
            sensors = self.run(0).options.sensors
            if self.sensor not in sensors:
                raise ValueError(f"sensor = {self.sensor}: not among base.sensor {list(sensors)}")


def _own(msg: str, path: str, value) -> str:
    """A parameter's error without the path and value its caller states already."""
    for prefix in (f'"{path}" = {value!r}: ', f'"{path}": '):
        msg = msg.removeprefix(prefix)
    return msg


#: numeric axes longer than this are validated at their ends and extremes only
VALIDATE_ALL = 16


def _values_to_check(values: tuple) -> list[int]:
    """Indices (after the first) of the axis values :meth:`SweepSpec.validate` builds."""
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    if len(values) <= VALIDATE_ALL or not numeric:
        return list(range(1, len(values)))
    arr = np.asarray(values, dtype=float)
    picks = {len(values) - 1, int(np.argmin(arr)), int(np.argmax(arr))} - {0}
    return sorted(picks)


def load_spec(spec) -> SweepSpec:
    """A :class:`SweepSpec` from a spec, a dict (TOML structure) or a path to a TOML file."""
    if isinstance(spec, SweepSpec):
        return spec
    if isinstance(spec, dict):
        return SweepSpec.from_dict(spec)
    return SweepSpec.from_toml(spec)
