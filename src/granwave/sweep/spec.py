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
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from granwave.config import DEFAULTS, Run, build_run, parse_quantity
from granwave.solver.batch import HISTORY_OUTPUTS, SCALAR_METRICS

COMBINES = ("product", "zip")
DEFAULT_OUTPUTS = ("psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio", "wall_contact_time_s")
TOP_LEVEL_KEYS = ("combine", "outputs", "base", "axes", "sensor", "batch_size", "title",
                  "description")

#: dotted path -> (run option it sets, kind, unit, description)
PATHS: dict[str, tuple[str, str, str, str]] = {
    "chain.beads": ("beads", "int", "1", "number of beads N"),
    "chain.damping": ("chain_damping", "float", "kg/s", "chain dissipation gamma_c"),
    "chain.radius": ("bead_radius", "float", "m", "bead radius R (striker too)"),
    "chain.material": ("bead_material", "str", "", "bead material (striker too)"),
    "striker.velocity": ("velocity", "float", "m/s", "impact velocity (replaces drop_height)"),
    "striker.drop_height": ("drop_height", "float", "m", "drop height (replaces velocity)"),
    "medium.youngs_modulus": ("wall_modulus", "float", "Pa",
                              "E of the material the last bead touches (wall / rod / top layer)"),
    "medium.damping": ("wall_damping", "float", "kg/s", "wall dissipation gamma_w"),
    "medium.material": ("", "str", "", "material of the wall or rod (top layer of a stack)"),
    "medium.length": ("length", "float", "m", "rod length (rods only)"),
    "medium.radius": ("radius", "float", "m", "rod / layer radius"),
    "medium.base": ("base", "str", "", "base of a rod / stack: fixed | absorbing"),
    "medium.lumped_elements": ("lumped_elements", "int", "1", "elements per layer (lumped)"),
}
#: medium.layers[i].<field> (stacks; a rod has layer 0): field -> (kind, unit, description)
LAYER_FIELDS: dict[str, tuple[str, str, str]] = {
    "length": ("float", "m", "thickness of layer i (top layer first)"),
    "material": ("str", "", "material of layer i"),
    "youngs_modulus": ("float", "Pa", "E of layer i"),
}
_LAYER_RE = re.compile(r"medium\.layers\[(\d+)\]\.(\w+)")
#: plain option name -> kind (for the coordinates); unit where it has one
_OPTION_KIND = {
    "wall": "str", "rod": "str", "layers": "str", "base": "str", "bead_material": "str",
    "initial": "str", "beads": "int", "lumped_elements": "int", "sensor": "int",
    "no_damping": "bool", "gravity": "bool", "clip": "bool",
}
_OPTION_UNIT = {
    "length": "m", "radius": "m", "wall_modulus": "Pa", "bead_radius": "m", "drop_height": "m",
    "velocity": "m/s", "t_end": "s", "dt": "s", "output_interval": "s", "chain_damping": "kg/s",
    "wall_damping": "kg/s", "precompression": "N",
}
_EXCLUSIVE = {"velocity": "drop_height", "drop_height": "velocity"}


def _q(path: str) -> str:
    return f'axes."{path}"'


def dim_name(path: str) -> str:
    """Dimension name of an axis: the path with every non-alphanumeric run turned into ``_``."""
    return re.sub(r"[^0-9A-Za-z]+", "_", path).strip("_")


def known_paths() -> list[str]:
    """Every accepted axis path (layer paths shown for layer i)."""
    return [*PATHS, *(f"medium.layers[i].{f}" for f in LAYER_FIELDS), *DEFAULTS]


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
    def kind(self) -> str:
        return _path_info(self.path)[1]

    @property
    def unit(self) -> str:
        return _path_info(self.path)[2]

    @property
    def description(self) -> str:
        return _path_info(self.path)[3]

    def __len__(self) -> int:
        return len(self.values)


def _path_info(path: str) -> tuple[str, str, str, str]:
    """(option, kind, unit, description) of a path, or ValueError naming it."""
    if path in PATHS:
        return PATHS[path]
    m = _LAYER_RE.fullmatch(path)
    if m:
        fld = m.group(2)
        if fld not in LAYER_FIELDS:
            raise ValueError(f"{_q(path)}: unknown layer field {fld!r}; known: "
                             f"{', '.join(LAYER_FIELDS)}")
        kind, unit, desc = LAYER_FIELDS[fld]
        return "", kind, unit, desc.replace(" i", f" {m.group(1)}")
    if path in DEFAULTS:
        return path, _OPTION_KIND.get(path, "float"), _OPTION_UNIT.get(path, ""), f"option {path}"
    close = difflib.get_close_matches(path, known_paths(), n=3, cutoff=0.5)
    hint = f" (did you mean {', '.join(close)}?)" if close else ""
    raise ValueError(f"{_q(path)}: unknown parameter{hint}; known: {', '.join(known_paths())}")


def _expand(path: str, raw, kind: str) -> tuple[tuple, str]:
    """Axis values from a list or a {linspace|logspace|range = [...]} table."""
    where = _q(path)
    if isinstance(raw, dict):
        if len(raw) != 1:
            raise ValueError(f"{where}: give one of linspace, logspace, range or values, got "
                             f"{sorted(raw)}")
        (how, spec), = raw.items()
        if how == "values":
            return _expand(path, spec, kind)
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
            vals = tuple(range(*(int(x) for x in spec)))
            if not vals:
                raise ValueError(f"{where}.range = {list(spec)}: empty axis")
            return vals, "range"
        a = parse_quantity(spec[0], f"{where}.{how}[0]")
        b = parse_quantity(spec[1], f"{where}.{how}[1]")
        n = spec[2]
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            raise ValueError(f"{where}.{how}[2]: the number of points must be an integer >= 1, "
                             f"got {n!r}")
        if not (math.isfinite(a) and math.isfinite(b)):
            raise ValueError(f"{where}.{how}: bounds must be finite, got {a!r}, {b!r}")
        arr = np.linspace(a, b, n) if how == "linspace" else np.logspace(a, b, n)
        vals = tuple(float(x) for x in arr)
        if kind == "int":
            vals = tuple(int(round(x)) for x in vals)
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
            out.append(parse_quantity(v, w))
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


def _split_layers(text: str) -> list[list[str]]:
    items = [s.strip() for s in str(text).split(",") if s.strip()]
    out = []
    for i, item in enumerate(items):
        if ":" not in item:
            raise ValueError(f"base.layers[{i}]: expected MATERIAL:LENGTH, got {item!r}")
        out.append([p.strip() for p in item.split(":", 1)])
    return out


def _medium_kind(options: dict) -> str:
    for k in ("rod", "layers"):
        if options.get(k) is not None:
            return k
    return "wall"


def apply_point(base: dict, assignment: dict[str, object]) -> Run:
    """The :class:`Run` of ``base`` options with ``{path: value}`` applied (errors name the path)."""
    options = dict(base)
    layer_moduli: list[tuple[str, int, float]] = []
    for path, value in assignment.items():
        opt, kind, _, _ = _path_info(path)
        kind_m = _medium_kind(options)
        m = _LAYER_RE.fullmatch(path)
        if m:
            i, fld = int(m.group(1)), m.group(2)
            if kind_m == "rod":
                if i != 0:
                    raise ValueError(f"{_q(path)}: a rod has one layer, layers[0]")
                if fld == "length":
                    options["length"] = value
                elif fld == "material":
                    options["rod"] = value
                else:
                    options["wall_modulus"] = value
                continue
            if kind_m != "layers":
                raise ValueError(f"{_q(path)}: needs a layered medium (base.layers = "
                                 "\"MATERIAL:LENGTH,...\") or a rod")
            parts = _split_layers(options["layers"])
            if i >= len(parts):
                raise ValueError(f"{_q(path)}: base.layers has {len(parts)} layer(s), "
                                 f"indices 0..{len(parts) - 1}")
            if fld == "length":
                parts[i][1] = repr(float(value))
            elif fld == "material":
                parts[i][0] = str(value)
            elif i == 0:
                options["wall_modulus"] = value
            else:
                layer_moduli.append((path, i, value))
            options["layers"] = ",".join(f"{a}:{b}" for a, b in parts)
            continue
        if path == "medium.material":
            if kind_m == "layers":
                parts = _split_layers(options["layers"])
                parts[0][0] = str(value)
                options["layers"] = ",".join(f"{a}:{b}" for a, b in parts)
            else:
                options[kind_m] = value
            continue
        if path == "medium.length" and kind_m != "rod":
            raise ValueError(f"{_q(path)}: applies to a rod (base.rod = MATERIAL); for a stack "
                             "use medium.layers[i].length")
        options[opt] = [value] if opt == "sensor" else value
        if opt in _EXCLUSIVE:
            options.pop(_EXCLUSIVE[opt], None)
    run = build_run(options)
    if layer_moduli:
        medium = run.medium
        layers = list(medium.layers)
        for path, i, e in layer_moduli:
            if not (isinstance(e, (int, float)) and math.isfinite(e) and e > 0):
                raise ValueError(f"{_q(path)} must be > 0 Pa, got {e!r}")
            layers[i] = replace(layers[i], material=layers[i].material.with_modulus(float(e)))
        run = replace(run, medium=replace(medium, layers=tuple(layers)))
    return run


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
        raw_axes = d.get("axes")
        if not raw_axes or not isinstance(raw_axes, dict):
            raise ValueError("axes: give at least one axis, e.g. "
                             '"striker.velocity" = [0.3, 0.6]')
        axes = []
        seen: dict[str, str] = {}
        for path, raw in raw_axes.items():
            path = str(path).strip()
            opt, kind, _, _ = _path_info(path)
            key = opt or path
            if path == "medium.material":
                key = "medium.material"
            if key in seen or dim_name(path) in {dim_name(p) for p in seen.values()}:
                raise ValueError(f"{_q(path)}: the same parameter as {_q(seen.get(key, path))}")
            seen[key] = path
            vals, how = _expand(path, raw, kind)
            axes.append(Axis(path, vals, how))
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
        for k, o in enumerate(outs):
            if o in SCALAR_METRICS:
                scalars.append(o)
            elif o in HISTORY_OUTPUTS:
                hists.append(o)
            else:
                raise ValueError(f"outputs[{k}]: unknown output {o!r}; known: "
                                 f"{', '.join(SCALAR_METRICS + HISTORY_OUTPUTS)}")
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
        spec = cls(dict(base), tuple(axes), combine, tuple(scalars), tuple(hists), sensor, bs,
                   str(d.get("title", "")))
        if validate:
            spec.validate()
        return spec

    @classmethod
    def from_toml(cls, path: str | Path) -> SweepSpec:
        """Read a sweep file."""
        path = Path(path)
        try:
            text = path.read_text("utf-8")
        except FileNotFoundError:
            raise ValueError(f"sweep file {str(path)!r} not found") from None
        try:
            d = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ValueError(f"{path.name}: not valid TOML: {e}") from None
        return cls.from_dict(d)

    def to_dict(self) -> dict:
        """The canonical form (what the store records and what the config hash is taken of)."""
        return {
            "combine": self.combine,
            "base": {k: self.base[k] for k in sorted(self.base)},
            "axes": {a.path: list(a.values) for a in self.axes},
            "outputs": list(self.outputs) + list(self.histories),
            "sensor": self.sensor,
        }

    def to_json(self) -> str:
        return self._canonical_json

    @functools.cached_property
    def _canonical_json(self) -> str:  # (once: a 10,000-value axis takes ~7 ms to encode)
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))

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

    def run(self, flat: int) -> Run:
        """The :class:`Run` of point ``flat``."""
        return apply_point(self.base, self.assignment(flat))

    # -- validation ------------------------------------------------------------------------------
    def validate(self) -> None:
        """Build the base and the axis values (others at their first value); nothing is run.

        Every value of a short or non-numeric axis is built; of a long numeric axis (more than
        VALIDATE_ALL values) the first, last, smallest and largest, where range limits bite (the
        others are built when they run; a failing point is recorded, not fatal). A failure raises
        ValueError naming ``base`` or ``axes."PATH"[k]``. Combinations beyond one varied axis are
        checked when they run.
        """
        from granwave.solver.batch import prepare

        def check(assign: dict) -> str | None:
            try:
                prepare(apply_point(self.base, assign))
            except (ValueError, KeyError, TypeError) as e:
                return str(e).strip("'\"")
            return None

        first = {a.path: a.values[0] for a in self.axes}
        if check(first) is not None:
            for a in self.axes:
                msg = check({a.path: a.values[0]})
                if msg is not None and check({}) is None:
                    raise ValueError(f"{_q(a.path)}[0] = {a.values[0]!r}: {msg}")
            msg = check({}) or check(first)
            raise ValueError(f"base: {msg}")
        for a in self.axes:
            for k in _values_to_check(a.values):
                v = a.values[k]
                msg = check({**first, a.path: v})
                if msg is not None:
                    raise ValueError(f"{_q(a.path)}[{k}] = {v!r}: {msg}")
        if self.sensor is not None:
            sensors = apply_point(self.base, first).kwargs["sensors"]
            if self.sensor not in sensors:
                raise ValueError(f"sensor = {self.sensor}: not among base.sensor {list(sensors)}")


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
