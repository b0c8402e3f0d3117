"""The sweep's Zarr store: created whole up front, filled batch by batch, resumable.

Layout: one dimension per axis (``combine = "zip"``: one dimension ``point``), every output as a
variable over them (NaN where a metric is absent or the point failed), ``done`` / ``failed``
booleans, ``error`` and ``warning`` strings, and the histories over an extra ``time`` dimension.
The store's chunks are the batches: a batch is one chunk-aligned block, so no two writers ever touch
the same chunk, and a batch is written data first and ``done`` last (each chunk file is replaced
atomically by Zarr), so a killed process leaves at worst a batch that is recomputed. The canonical
sweep description and its SHA-256 are in the attributes; a different sweep is refused.
"""

from __future__ import annotations

import base64
import itertools
import json
import math
import warnings
from pathlib import Path

import numpy as np
import xarray as xr

from granwave._version import __version__
from granwave.core.errors import InputError
from granwave.metrics import METRICS
from granwave.results import CITATION
from granwave.study.sweep.spec import SweepSpec

ATTR_HASH = "granwave_sweep_hash"
ATTR_SPEC = "granwave_sweep"


def chunk_shape(shape: tuple[int, ...], batch: int) -> tuple[int, ...]:
    """Chunks of about ``batch`` points, whole along the trailing axes (so a block is contiguous
    in the flat C-order point index)."""
    chunks = [1] * len(shape)
    prod = 1
    for k in range(len(shape) - 1, -1, -1):
        if prod * shape[k] <= batch:
            chunks[k] = shape[k]
            prod *= shape[k]
        else:
            chunks[k] = max(1, batch // prod)
            break
    return tuple(chunks)


def blocks(shape: tuple[int, ...], chunks: tuple[int, ...]) -> list[tuple[slice, ...]]:
    """The chunk-aligned regions of the grid, in C order."""
    ranges = [range(0, n, c) for n, c in zip(shape, chunks, strict=True)]
    return [tuple(slice(s, min(s + c, n)) for s, c, n in zip(starts, chunks, shape, strict=True))
            for starts in itertools.product(*ranges)]


def region_points(shape: tuple[int, ...], region: tuple[slice, ...]) -> np.ndarray:
    """Flat (C order) indices of the points of ``region``."""
    grids = np.meshgrid(*[np.arange(r.start, r.stop) for r in region], indexing="ij")
    return np.ravel_multi_index(tuple(g.ravel() for g in grids), shape)


def _coords(spec: SweepSpec) -> dict:
    coords = {}
    for a in spec.axes:
        vals = np.array(a.values, dtype=object if a.kind == "str" else None)
        if a.kind == "str":
            vals = vals.astype(str)
        attrs = {"path": a.path, "long_name": a.description, "spacing": a.spacing}
        if a.unit:
            attrs["units"] = a.unit
        if spec.combine == "zip":
            coords[a.name] = xr.Variable(("point",), vals, attrs=attrs)
        else:
            coords[a.name] = xr.Variable((a.name,), vals, attrs=attrs)
    if spec.combine == "zip":
        coords["point"] = xr.Variable(("point",), np.arange(spec.n_points),
                                      attrs={"long_name": "sweep point (zipped axes)"})
    return coords


#: the xarray attribute of a float variable's fill value (NaN, base64 of its 8 little-endian
#: bytes), as xarray writes it: so that xarray masks it the same way
_NAN_FILL = base64.standard_b64encode(np.array(np.nan, "<f8").tobytes()).decode()


def create(path: Path, spec: SweepSpec, chunks: tuple[int, ...], t: np.ndarray | None,
           sensor: int) -> None:
    """Write the empty store: coordinates, metadata and fill values only (no data chunks).

    Written with Zarr directly, in the layout ``xarray.Dataset.to_zarr`` writes (dimension names,
    ``_FillValue``), which :func:`open_sweep` reads; through xarray and Dask it took ~90 ms.
    """
    import zarr  # (lazy: zarr costs ~0.5 s at import; opening a sweep's metadata does not need it)

    dims, shape = spec.dims, spec.shape
    attrs = {
        "title": spec.title or "granwave parameter sweep",
        "granwave_version": __version__,
        "citation": CITATION,
        "combine": spec.combine,
        "axes": json.dumps([a.path for a in spec.axes]),
        "sensor": int(sensor),
        ATTR_SPEC: spec.to_json(),
    }  # (the hash comes last: a store whose creation was interrupted has none, and is refused)
    group = zarr.open_group(str(path), mode="w-", zarr_format=3, attributes=attrs)
    coords = _coords(spec)
    if spec.histories:
        coords["time"] = xr.Variable(("time",), t, attrs={"units": "s",
                                                          "long_name": "time since the impact"})
    # (zip: the axes are coordinates along "point", which xarray names in each variable)
    others = " ".join(sorted(n for n, v in coords.items() if v.dims != (n,)))

    def array(name, var_dims, var_shape, var_chunks, dtype, fill, var_attrs, data=None):
        var_attrs = dict(var_attrs)
        if data is None and others:
            var_attrs["coordinates"] = others
        if np.dtype(dtype).kind == "f":
            var_attrs["_FillValue"] = _NAN_FILL
        with warnings.catch_warnings():  # (Zarr: fixed-width unicode has no v3 spec yet)
            warnings.simplefilter("ignore")
            arr = group.create_array(name, shape=var_shape, dtype=dtype, chunks=var_chunks,
                                     fill_value=fill, attributes=var_attrs,
                                     dimension_names=var_dims)
        if data is not None:
            arr[...] = data

    for name in spec.outputs:  # (units and long names: the one vocabulary, granwave.metrics)
        array(name, dims, shape, chunks, "float64", np.nan, METRICS[name].attrs)
    for name in spec.histories:
        array(name, (*dims, "time"), (*shape, t.size), (*chunks, t.size), "float64", np.nan,
              METRICS[name].attrs)
    array("failed", dims, shape, chunks, "bool", False,
          {"long_name": "the point's run failed (see error)"})
    array("error", dims, shape, chunks, str, "",
          {"long_name": "why the point failed (empty if it did not)"})
    array("warning", dims, shape, chunks, str, "", {"long_name": "warnings of the point's run"})
    array("done", dims, shape, chunks, "bool", False, {"long_name": "the point has been computed"})
    for name, var in coords.items():
        vals = np.asarray(var.values)  # (str values: fixed-width unicode, as xarray writes them)
        fill = {"U": "", "f": np.nan}.get(vals.dtype.kind, 0)
        array(name, var.dims, vals.shape, vals.shape, vals.dtype, fill, var.attrs, data=vals)
    group.attrs.update({ATTR_HASH: spec.config_hash})
    consolidate(path)


def consolidate(path: Path) -> None:
    """Write the store's consolidated metadata (all array metadata in the root ``zarr.json``), so
    that xarray opens it without listing the arrays (and without its "Failed to open Zarr store
    with consolidated metadata" warning). Done once the metadata is complete: the later writes
    change only data chunks, never metadata, so it stays valid."""
    import zarr  # (lazy: zarr costs ~0.5 s at import; opening a sweep's metadata does not need it)

    with warnings.catch_warnings():  # (Zarr: consolidated metadata and fixed-width unicode
        # coordinates are not in the v3 spec yet; xarray writes both the same way)
        warnings.filterwarnings("ignore", message="Consolidated metadata is currently not part")
        warnings.filterwarnings("ignore", message="The data type .* does not have a Zarr V3")
        zarr.consolidate_metadata(str(path))


#: lines of a changed sweep's diff shown in the refusal (the rest are counted)
DIFF_LINES = 8


def _show(value) -> str:
    """A setting's value for a diff line: JSON, ``unset`` for None, a long list summarised."""
    if value is None:
        return "unset"
    text = json.dumps(value)
    return _values(value) if isinstance(value, list) and len(text) > 40 else text


def _values(values: list) -> str:
    """An axis's values in short: ``3 values [0.3 .. 0.6]`` (up to two values: all of them)."""
    n = len(values)
    word = "value" if n == 1 else "values"
    if n <= 2:
        return f"{n} {word} [{', '.join(json.dumps(v) for v in values)}]"
    return f"{n} {word} [{json.dumps(values[0])} .. {json.dumps(values[-1])}]"


def _axis_diff(key: str, old: list, new: list) -> str:
    a, b = _values(old), _values(new)
    if a != b:
        return f"{key}: {a} -> {b}"
    changed = [k for k, (u, v) in enumerate(zip(old, new, strict=True)) if u != v]
    k = changed[0]
    more = f" (and {len(changed) - 1} more)" if len(changed) > 1 else ""
    return f"{key}: {a}, [{k}] {json.dumps(old[k])} -> {json.dumps(new[k])}{more}"


def _table_diff(prefix: str, old: dict, new: dict, by_name: bool = False) -> list[str]:
    """Changed keys of two tables (nested tables key by key). ``by_name``: a key added or removed
    is named (``materials: + mine``) rather than shown as ``unset -> value``."""
    out = []
    for k in sorted(set(old) | set(new), key=str):
        key = f"{prefix}.{k}"
        if by_name and k not in old:
            out.append(f"{prefix}: + {k}")
        elif by_name and k not in new:
            out.append(f"{prefix}: - {k}")
        elif isinstance(old.get(k), dict) and isinstance(new.get(k), dict):
            out += _table_diff(key, old[k], new[k])
        elif old.get(k) != new.get(k):
            out.append(f"{key}: {_show(old.get(k))} -> {_show(new.get(k))}")
    return out


def spec_diff(old: dict, new: dict) -> list[str]:
    """What changed between two canonical sweep descriptions (:meth:`SweepSpec.to_dict`), one
    short line per change: ``base.t_end: 0.0015 -> 0.001``,
    ``axes."striker.velocity": 3 values [0.3 .. 0.6] -> 4 values [0.3 .. 0.7]``,
    ``axes."chain.beads": + 3 values [10 .. 14]``, ``outputs: + psw_peak_N, - ssw_ratio``,
    ``materials: + mine``, ``materials.mine.density: 7800 -> 7900``; axis values are summarised
    (count and ends, or the first value that differs), never listed whole."""
    out = []
    for key in [*new, *(k for k in old if k not in new)]:  # (in the canonical order)
        a, b = old.get(key), new.get(key)
        if a == b:
            continue
        if key == "axes":
            a, b = a or {}, b or {}
            for path in sorted(set(a) | set(b)):
                name = f'axes."{path}"'
                if path not in a:
                    out.append(f"{name}: + {_values(b[path])}")
                elif path not in b:
                    out.append(f"{name}: - {_values(a[path])}")
                elif a[path] != b[path]:
                    out.append(_axis_diff(name, a[path], b[path]))
        elif key == "outputs":
            a, b = a or [], b or []
            changes = [f"+ {o}" for o in b if o not in a] + [f"- {o}" for o in a if o not in b]
            out.append("outputs: " + (", ".join(changes) if changes else
                                      f"the same, another order ({', '.join(a)} -> "
                                      f"{', '.join(b)})"))
        elif isinstance(a, dict) or isinstance(b, dict):
            out += _table_diff(key, a or {}, b or {}, by_name=key == "materials")
        else:
            out.append(f"{key}: {_show(a)} -> {_show(b)}")
    return out


def _refuse_other_sweep(path: Path, changes: list[str]) -> None:
    shown = changes[:DIFF_LINES]
    if len(changes) > DIFF_LINES:
        shown.append(f"and {len(changes) - DIFF_LINES} more")
    raise InputError(f"{path} holds another sweep; changed: {'; '.join(shown)}. Refusing to mix "
                     "them: use --overwrite to start again, or another --out.")


def open_existing(path: Path, spec: SweepSpec):
    """The zarr group of an existing store of the same sweep; ValueError if it is another (the
    message lists what changed, see :func:`spec_diff`)."""
    import zarr  # (lazy: zarr costs ~0.5 s at import; opening a sweep's metadata does not need it)

    try:
        group = zarr.open_group(str(path), mode="r+")
    except Exception as e:
        raise InputError(f"{path} exists but is not a readable Zarr store ({e})") from None
    attrs = dict(group.attrs)
    if ATTR_HASH not in attrs:
        raise InputError(f"{path} exists and is not a granwave sweep store (or its creation was "
                         "interrupted): choose another --out, or --overwrite to start again")
    if attrs[ATTR_HASH] != spec.config_hash:
        changes = spec_diff(json.loads(attrs[ATTR_SPEC]), spec.to_dict())
        _refuse_other_sweep(path, changes or [
            f"nothing in the settings, but the config hash ({attrs[ATTR_HASH][:12]} in the store, "
            f"{spec.config_hash[:12]} now: another granwave version?)"])
    stored_axes = json.loads(attrs.get("axes", "[]"))
    axes = [a.path for a in spec.axes]
    if spec.combine == "product" and stored_axes and stored_axes != axes:
        # (the config hash does not see the order of the axes, the grid's dimensions do)
        _refuse_other_sweep(path, ["axes: order " + ", ".join(f'"{p}"' for p in stored_axes)
                                   + " -> " + ", ".join(f'"{p}"' for p in axes)])
    if group.metadata.consolidated_metadata is None:  # (made before stores were consolidated)
        consolidate(path)
        group = zarr.open_group(str(path), mode="r+")
    return group


def store_chunks(group) -> tuple[int, ...]:
    return tuple(group["done"].chunks)


class Writer:
    """Writes finished batches into their regions (data first, ``done`` last)."""

    def __init__(self, group, spec: SweepSpec):
        self.group = group
        self.spec = spec
        self.arrays = {n: group[n] for n in (*spec.outputs, *spec.histories, "failed", "error",
                                             "warning", "done")}

    def write(self, region: tuple[slice, ...], res: dict, fresh: bool = False) -> None:
        """Write a finished batch. ``fresh``: no point of the region was ever written (done or
        failed), so arrays that would only get their fill value (no failure, no error, no warning)
        are skipped: a chunk write costs about a millisecond whatever its size. (A batch killed
        mid-write leaves at worst the same deterministic values the rerun writes.)"""
        bshape = tuple(r.stop - r.start for r in region)
        for name in (*self.spec.outputs, "failed", "error", "warning"):
            val = res[name]
            if name in ("error", "warning"):
                if fresh and not any(val):
                    continue
                val = np.array(val, dtype=object)
            elif name == "failed" and fresh and not np.any(val):
                continue
            self.arrays[name][region] = np.asarray(val).reshape(bshape)
        for name in self.spec.histories:
            h = res[name]
            self.arrays[name][(*region, slice(None))] = h.reshape((*bshape, h.shape[-1]))
        self.arrays["done"][region] = np.ones(bshape, bool)

    def done(self) -> np.ndarray:
        return np.asarray(self.arrays["done"][...], dtype=bool)

    def failed(self) -> np.ndarray:
        return np.asarray(self.arrays["failed"][...], dtype=bool)


def open_sweep(path: str | Path) -> xr.Dataset:
    """Open a sweep store as an xarray Dataset (lazily), from its consolidated metadata (a store
    without any, written before they were, is read array by array, silently)."""
    try:
        return xr.open_zarr(str(path), consolidated=True)
    except (KeyError, ValueError):
        return xr.open_zarr(str(path), consolidated=False)


def to_netcdf(store: str | Path, path: str | Path) -> Path:
    """Export a sweep store to netCDF (h5netcdf); strings become variable-length strings."""
    ds = open_sweep(store).load()
    for name, var in list(ds.variables.items()):
        if var.dtype.kind in ("T", "U", "O"):
            ds[name] = var.copy(data=np.asarray(var.values, dtype=object))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ds.to_netcdf(path, engine="h5netcdf")
    return path


def _nan(x):
    return math.nan if x is None else float(x)
