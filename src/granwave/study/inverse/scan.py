"""Scan maps and monitoring series: one fit per data set of an index, into one Zarr store.

An index (CSV) lists one data set per row: a ``file`` column (traces or a features table, relative
to the index's folder) and either position columns ``x`` (and ``y``), in m or with a unit
(``"12mm"``), or a ``time`` column, in s (or with a unit, ``"2h"``) or as ISO date-times
(``2026-03-01T08:00``). :func:`fit_each` fits every data set with the fit file's set-up and
priors (the fast fit by default: the emulator is built once, by the first data set, and reused by
every other, its cache key ignoring the data) and writes one xarray Dataset (Zarr) over ``(y, x)``
(a complete grid), ``x`` (a line), ``point`` (scattered positions, ``x`` and ``y`` as
coordinates) or ``time``: per unknown its posterior median (the variable named by its path), the
95 % interval (``PATH_low``, ``PATH_high``) and best point (``PATH_map``), and per data set the
diagnostics (``method``: emulator or exact, ``failed``, ``error``, ``warning``, ``n_strikes``,
``wall_time_s``, ``file``).

The store is the sweep's (:mod:`granwave.study.sweep.store`): created whole up front, a ``done``
flag per point written after its values, a hash of the fit file, the index and the data files'
bytes in its attributes (another scan's store is refused). A rerun computes only the points not
done: an interrupted scan resumes where it stopped. Finished points are written in groups (at
most :data:`FLUSH_POINTS` or :data:`FLUSH_SECONDS`), and always before an interrupt propagates.

A task is a whole data set (coarse grain): on local worker processes (forked, as the sweep's) or
on a Dask cluster (``scheduler="dask"`` or ``"tcp://HOST:PORT"``); only this process writes.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import shutil
import sys
import time
import warnings
from collections.abc import Callable, Mapping
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import xarray as xr
from tqdm.auto import tqdm

from granwave._version import __version__
from granwave.config import read_toml
from granwave.core import workers as _workers
from granwave.core.errors import InputError, show
from granwave.core.units import parse_quantity
from granwave.solver.batch import warm_up
from granwave.study.inverse.emulator import MAX_UNKNOWNS, cache_dir, emulator_for, fast_fit
from granwave.study.inverse.mcmc import derived_paths, fit
from granwave.study.inverse.spec import FitSpec
from granwave.study.sweep import store as S

#: the columns an index may have
INDEX_COLUMNS = ("file", "x", "y", "time")
#: the [data] keys that name the data (replaced by the index's file); the others are kept
_DATA_SOURCE_KEYS = ("file", "strikes", "mean", "sem", "strikes_count")
#: finished points are written at least every this many points ...
FLUSH_POINTS = 64
#: ... or seconds
FLUSH_SECONDS = 5.0
#: the store's attributes: the scan's hash and description
ATTR_HASH = "granwave_scan_hash"
ATTR_SCAN = "granwave_scan"
#: the string diagnostics (fixed-width unicode in the store)
_STRINGS = ("method", "error", "warning", "file")


@dataclass(frozen=True)
class ScanIndex:
    """A parsed index: the data files (absolute), the layout and the coordinates.

    ``kind`` is "grid" (dims ``y``, ``x``), "line" (``x``), "points" (``point``; ``x``, ``y`` as
    coordinates) or "time"; ``cell[p]`` is the store index of row ``p``; ``origin`` the ISO
    date-time that ``time`` counts from (None: times in s).
    """

    path: Path
    files: tuple[Path, ...]
    kind: str
    dims: tuple[str, ...]
    shape: tuple[int, ...]
    coords: dict
    cell: tuple[tuple[int, ...], ...]
    origin: str | None = None

    @property
    def n(self) -> int:
        return len(self.files)


def _rows(path: Path) -> tuple[list[str], list[tuple[int, dict]]]:
    """(header, [(line number, row)]) of a CSV index; comment lines (#) and blank lines skipped."""
    name = path.name
    if not path.is_file():
        raise InputError(f"--each: index {str(path)!r} not found")
    try:
        text = path.read_text("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{name}: not a text (UTF-8) CSV file") from None
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"{name}: empty; give a header (file,x,y or file,time) and one row per data set")
    try:
        dialect = csv.Sniffer().sniff(lines[0][1], delimiters=",;\t")
    except csv.Error:
        dialect = csv.excel
    parsed = list(csv.reader([ln for _, ln in lines], dialect=dialect))
    header = [h.strip().lower() for h in parsed[0]]
    rows = []
    for (lineno, _), cells in zip(lines[1:], parsed[1:], strict=True):
        if len(cells) != len(header):
            raise InputError(f"{name} line {lineno}: {len(cells)} columns, the header has {len(header)}")
        rows.append((lineno, {h: c.strip() for h, c in zip(header, cells, strict=True)}))
    return header, rows


def _iso(text: str) -> datetime | None:
    try:
        t = datetime.fromisoformat(text)
    except ValueError:
        return None
    return t if t.tzinfo is not None else t.replace(tzinfo=UTC)


def read_index(path: str | Path) -> ScanIndex:
    """Read a scan or series index (module docstring); every error is one line naming the row
    (its line in the file) and the column."""
    path = Path(path)
    name = path.name
    header, rows = _rows(path)
    bad = [h for h in header if h not in INDEX_COLUMNS]
    if bad:
        raise InputError(f"{name}: unknown column(s) {', '.join(map(repr, bad))}; known: {', '.join(INDEX_COLUMNS)}")
    if len(set(header)) != len(header):
        raise InputError(f"{name}: a column is named twice ({', '.join(header)})")
    if "file" not in header:
        raise InputError(f"{name}: no file column (the data set of each row: traces or a features table)")
    has_xy, has_t = "x" in header, "time" in header
    if has_xy == has_t:
        raise InputError(f"{name}: give position columns x (and y), or a time column, not "
                         f"{'both' if has_xy else 'neither'}")
    if "y" in header and not has_xy:
        raise InputError(f"{name}: a y column needs an x column")
    if not rows:
        raise InputError(f"{name}: no data set (only a header)")
    files, xs, ys, ts = [], [], [], []
    iso: bool | None = None
    for k, (lineno, r) in enumerate(rows):
        where = f"{name} row {k + 1} (line {lineno})"
        f = r["file"]
        if not f:
            raise InputError(f"{where}, column file: empty; name the data set's file")
        p = Path(f)
        p = p if p.is_absolute() else path.parent / p
        if not p.is_file():
            raise InputError(f"{where}, column file: {f!r} not found (relative to the index's folder)")
        files.append(p.resolve())
        if has_xy:
            for col, out in (("x", xs), ("y", ys)):
                if col in r:
                    out.append(_position(r[col], f"{where}, column {col}"))
        else:
            v = r["time"]
            t = _iso(v) if not _is_number(v) else None
            if iso is None:
                iso = t is not None
            if iso != (t is not None):
                raise InputError(f"{where}, column time: {v!r}; give every time as an ISO date-time or every "
                                 "time in s (or with a unit), not a mixture")
            ts.append(t if iso else _quantity(v, "s", f"{where}, column time"))
    return _layout(path, files, xs, ys, ts, bool(iso))


def _is_number(v: str) -> bool:
    try:
        float(v)
    except ValueError:
        return False
    return True


def _quantity(v: str, unit: str, where: str) -> float:
    if not v:
        raise InputError(f"{where}: empty; give a value in {unit} (or with a unit)")
    try:
        x = parse_quantity(v, unit, where)
    except InputError as e:
        raise InputError(str(e).splitlines()[0]) from None
    if not math.isfinite(x):
        raise InputError(f"{where}: must be finite, got {show(v)}")
    return float(x)


def _position(v: str, where: str) -> float:
    return _quantity(v, "m", where)


def _layout(path: Path, files, xs, ys, ts, iso: bool) -> ScanIndex:
    name = path.name
    n = len(files)
    if ts:
        origin = None
        if iso:
            t0 = min(ts)
            origin = t0.isoformat()
            ts = [(t - t0).total_seconds() for t in ts]
        t = np.asarray(ts, dtype=float)
        _unique(name, [(v,) for v in t], "time")
        attrs = {"long_name": "time", "units": f"seconds since {origin}" if iso else "s"}
        return ScanIndex(path, tuple(files), "time", ("time",), (n,), {"time": (("time",), t, attrs)},
                         tuple((p,) for p in range(n)), origin)
    x = np.asarray(xs, dtype=float)
    xattrs = {"long_name": "x position", "units": "m"}
    yattrs = {"long_name": "y position", "units": "m"}
    if not ys:
        _unique(name, [(v,) for v in x], "x")
        return ScanIndex(path, tuple(files), "line", ("x",), (n,), {"x": (("x",), x, xattrs)},
                         tuple((p,) for p in range(n)))
    y = np.asarray(ys, dtype=float)
    _unique(name, list(zip(x, y, strict=True)), "x, y")
    ux, uy = np.unique(x), np.unique(y)
    if ux.size * uy.size == n:  # (every (x, y) of the grid once: a map)
        cell = tuple((int(np.searchsorted(uy, b)), int(np.searchsorted(ux, a))) for a, b in zip(x, y, strict=True))
        return ScanIndex(path, tuple(files), "grid", ("y", "x"), (uy.size, ux.size),
                         {"x": (("x",), ux, xattrs), "y": (("y",), uy, yattrs)}, cell)
    return ScanIndex(path, tuple(files), "points", ("point",), (n,),
                     {"x": (("point",), x, xattrs), "y": (("point",), y, yattrs),
                      "point": (("point",), np.arange(n), {"long_name": "row of the index"})},
                     tuple((p,) for p in range(n)))


def _unique(name: str, keys: list[tuple], what: str) -> None:
    seen: dict = {}
    for k, key in enumerate(keys):
        if key in seen:
            raise InputError(f"{name} row {k + 1}, column {what}: the same position as row {seen[key] + 1}")
        seen[key] = k


# ------------------------------------------------------------------------------------------------
# one data set


def _row_table(fit_table: Mapping, file: Path) -> dict:
    """The fit file's tables with ``[data]`` reading ``file`` (its other keys kept)."""
    d = dict(fit_table)
    data = {k: v for k, v in dict(d.get("data") or {}).items() if k not in _DATA_SOURCE_KEYS}
    d["data"] = {**data, "file": str(file)}
    return d


def fit_one(fit_json: str, root: str, file: str, exact: bool = False, cache: str | None = None,
            predictive: int | None = None) -> dict:
    """Fit one data set: the fit file's tables (JSON) with ``[data] file`` = ``file``.

    Returns plain values (what a worker sends back): ``summary`` (the fit's, None if it failed),
    ``error`` (one line, "" if none), ``wall_time_s``. Never raises for a bad data set.
    """
    t0 = time.perf_counter()
    try:
        spec = FitSpec.from_dict(_row_table(json.loads(fit_json), Path(file)), root=root)
        kw = {} if predictive is None else {"predictive": predictive}
        if exact:
            result = fit(spec, progress=False, threads=1, **kw)
            result.summary["method"] = "exact"
        else:
            result = fast_fit(spec, cache=cache, threads=1, **kw)
        summary, error = result.summary, ""
    except Exception as e:  # (a bad data set is recorded as failed, the scan goes on)
        summary, error = None, (str(e).splitlines() or [type(e).__name__])[0] or type(e).__name__
    return {"summary": summary, "error": error, "wall_time_s": time.perf_counter() - t0}


# ------------------------------------------------------------------------------------------------
# the store


def _hash_scan(fit_table: Mapping, index: ScanIndex, exact: bool, predictive: int | None) -> tuple[str, str]:
    """(hash, description) of a scan: the fit file, the index's layout, the data files' bytes."""
    h = hashlib.sha256()
    for f in index.files:
        h.update(hashlib.sha256(f.read_bytes()).digest())
    desc = {"granwave": __version__, "fit": fit_table, "exact": exact, "predictive": predictive,
            "kind": index.kind, "files": [f.name for f in index.files],
            "coords": {k: np.asarray(v[1]).tolist() for k, v in index.coords.items()}, "origin": index.origin}
    text = json.dumps(desc, sort_keys=True, default=str)
    return hashlib.sha256(text.encode() + h.digest()).hexdigest(), text


def _variables(spec: FitSpec) -> list[tuple[str, str, dict]]:
    """(name, dtype, attrs) of the store's variables for the unknowns of ``spec``."""
    out = []
    for u in spec.unknowns:
        unit = {} if u.unit in ("", "1") else {"units": u.unit}
        out += [(u.path, "float64", {"long_name": f"posterior median of {u.path}", **unit, "path": u.path}),
                (f"{u.path}_low", "float64", {"long_name": f"{u.path}: low end of the 95 % interval", **unit}),
                (f"{u.path}_high", "float64", {"long_name": f"{u.path}: high end of the 95 % interval", **unit}),
                (f"{u.path}_map", "float64", {"long_name": f"{u.path}: best point (MAP)", **unit})]
    for d in derived_paths(spec):  # (the combinations the data fix: the summary's "derived")
        out += [(d, "float64", {"long_name": f"posterior median of {d} (derived)", "units": "Pa", "path": d}),
                (f"{d}_low", "float64", {"long_name": f"{d}: low end of the 95 % interval", "units": "Pa"}),
                (f"{d}_high", "float64", {"long_name": f"{d}: high end of the 95 % interval", "units": "Pa"}),
                (f"{d}_map", "float64", {"long_name": f"{d}: at the best point (MAP)", "units": "Pa"})]
    return out


def _create(path: Path, index: ScanIndex, spec: FitSpec, scan_hash: str, desc: str, title: str) -> None:
    import zarr  # (lazy: zarr costs ~0.5 s at import; only a store on disk needs it)

    attrs = {"title": title, "granwave_version": __version__, "kind": index.kind, ATTR_SCAN: desc,
             "unknowns": json.dumps([u.path for u in spec.unknowns]), "level": 0.95}
    if index.origin is not None:
        attrs["time_origin"] = index.origin
    group = zarr.open_group(str(path), mode="w-", zarr_format=3, attributes=attrs)
    chunks = S.chunk_shape(index.shape, FLUSH_POINTS)
    others = " ".join(sorted(n for n, v in index.coords.items() if v[0] != (n,)))

    def array(name, dims, shape, chunk, dtype, fill, var_attrs, data=None):
        var_attrs = dict(var_attrs)
        if data is None and others:
            var_attrs["coordinates"] = others
        if np.dtype(dtype).kind == "f":
            var_attrs["_FillValue"] = S._NAN_FILL
        with warnings.catch_warnings():  # (Zarr: fixed-width unicode has no v3 spec yet)
            warnings.simplefilter("ignore")
            arr = group.create_array(name, shape=shape, dtype=dtype, chunks=chunk, fill_value=fill,
                                     attributes=var_attrs, dimension_names=dims)
        if data is not None:
            arr[...] = data

    dims, shape = index.dims, index.shape
    for name, dtype, var_attrs in _variables(spec):
        array(name, dims, shape, chunks, dtype, np.nan, var_attrs)
    array("n_strikes", dims, shape, chunks, "int32", 0, {"long_name": "strikes of the data set"})
    array("wall_time_s", dims, shape, chunks, "float64", np.nan, {"long_name": "the data set's fit time",
                                                                   "units": "s"})
    array("method", dims, shape, chunks, "<U8", "", {"long_name": "the fit that answered: emulator or exact "
                                                                  "(empty where it failed)"})
    array("failed", dims, shape, chunks, "bool", False, {"long_name": "the data set's fit failed (see error)"})
    array("error", dims, shape, chunks, str, "", {"long_name": "why the fit failed (empty if it did not)"})
    array("warning", dims, shape, chunks, str, "", {"long_name": "the fit's warnings, joined by ' | '"})
    array("file", dims, shape, chunks, str, "", {"long_name": "the data set's file (relative to the index)"})
    array("done", dims, shape, chunks, "bool", False, {"long_name": "the data set has been fitted"})
    for name, (cdims, values, cattrs) in index.coords.items():
        values = np.asarray(values)
        array(name, cdims, values.shape, values.shape, values.dtype, np.nan if values.dtype.kind == "f" else 0,
              cattrs, data=values)
    group.attrs.update({ATTR_HASH: scan_hash})  # (last: an interrupted creation has none, and is refused)
    S.consolidate(path)


def _open(path: Path, scan_hash: str):
    import zarr  # (lazy: zarr costs ~0.5 s at import; only a store on disk needs it)

    try:
        group = zarr.open_group(str(path), mode="r+")
    except Exception as e:
        raise InputError(f"--out {path} exists but is not a readable Zarr store ({e})") from None
    stored = dict(group.attrs).get(ATTR_HASH)
    if stored is None:
        raise InputError(f"--out {path} exists and is not a granwave scan store (or its creation was "
                         "interrupted): choose another --out, or --overwrite to start again")
    if stored != scan_hash:
        raise InputError(f"--out {path} holds another scan (the fit file, the index or a data file changed): "
                         "use --overwrite to start again, or another --out")
    return group


class _Writer:
    """Writes finished points (values first, ``done`` last), in groups."""

    def __init__(self, group, spec: FitSpec, index: ScanIndex):
        self.group, self.spec, self.index = group, spec, index
        self.names = [n for n, _, _ in _variables(spec)]
        self.pending: list[tuple[int, dict]] = []
        self.last = time.monotonic()

    def add(self, p: int, res: dict) -> None:
        self.pending.append((p, res))
        if len(self.pending) >= FLUSH_POINTS or time.monotonic() - self.last > FLUSH_SECONDS:
            self.flush()

    def flush(self) -> None:
        if not self.pending:
            return
        cells = [self.index.cell[p] for p, _ in self.pending]
        sel = tuple(np.array([c[k] for c in cells]) for k in range(len(self.index.dims)))
        values: dict[str, list] = {n: [] for n in (*self.names, "n_strikes", "wall_time_s", "method",
                                                   "failed", "error", "warning", "file")}
        for p, res in self.pending:
            s = res["summary"]
            rows = [(u.path, (s or {}).get("unknowns", {}).get(u.path)) for u in self.spec.unknowns]
            rows += [(d, (s or {}).get("derived", {}).get(d)) for d in derived_paths(self.spec)]
            for name, row in rows:
                for suffix, key in (("", "median"), ("_low", "low"), ("_high", "high"), ("_map", "map")):
                    v = (row or {}).get(key)
                    values[name + suffix].append(math.nan if v is None else float(v))
            values["n_strikes"].append(int((s or {}).get("n_strikes") or 0))
            values["wall_time_s"].append(float(res["wall_time_s"]))
            values["method"].append("" if s is None else str(s.get("method", "exact")))
            values["failed"].append(s is None)
            values["error"].append(res["error"])
            values["warning"].append(" | ".join((s or {}).get("warnings", [])))
            f = self.index.files[p]
            try:
                values["file"].append(str(f.relative_to(self.index.path.parent.resolve())))
            except ValueError:
                values["file"].append(str(f))
        for name, vals in values.items():
            arr = np.array(vals, dtype=object) if name in _STRINGS else np.asarray(vals)
            self.group[name].vindex[sel] = arr
        self.group["done"].vindex[sel] = np.ones(len(cells), bool)
        self.pending = []
        self.last = time.monotonic()

    def done(self) -> np.ndarray:
        d = np.asarray(self.group["done"][...], dtype=bool)
        return np.array([bool(d[c]) for c in self.index.cell])


def open_scan(path: str | Path) -> xr.Dataset:
    """Open a scan store (written by :func:`fit_each`) as an xarray Dataset (lazily)."""
    return S.open_sweep(path)


# ------------------------------------------------------------------------------------------------
# running it


def _dask_task(fit_json, root, file, exact, cache, predictive) -> dict:
    return fit_one(fit_json, root, file, exact, cache, predictive)


def _submitter(scheduler, workers: int | None):
    """(submit(fn, *args) -> future, as_completed(futures), close(cancel))."""
    if scheduler in (None, "local"):
        n = workers or _workers.default_threads()
        if n == 1 or not _workers.processes_available():
            return None
        pool = _workers.process_pool(n, before_fork=warm_up)  # (the kernel is loaded before the fork)

        def as_completed(futs):
            pending = set(futs)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                yield from done

        def close(cancel):
            if cancel:
                for f in submitted:
                    f.cancel()

        submitted: list = []

        def submit(*args):
            f = pool.submit(fit_one, *args)
            submitted.append(f)
            return f

        return submit, as_completed, close
    if hasattr(scheduler, "submit") and hasattr(scheduler, "scheduler"):  # a distributed.Client
        client, owned = scheduler, ()
    elif scheduler == "dask" or (isinstance(scheduler, str) and "://" in scheduler):
        client, owned = _workers.dask_client(scheduler, workers)
    else:
        raise InputError(f"--scheduler must be local, dask or a scheduler address tcp://HOST:PORT, got "
                         f"{show(scheduler)}")
    from distributed import as_completed  # (lazy: distributed costs ~1 s at import; only Dask needs it)

    def submit(*args):
        return client.submit(_dask_task, *args, pure=False, retries=1)

    def close(cancel):
        for obj in owned:
            try:
                obj.close()
            except Exception:  # pragma: no cover - shutting down anyway
                pass

    return submit, as_completed, close


def _first_spec(table: Mapping, idx: ScanIndex, root: Path) -> FitSpec:
    """The fit of the first data set that parses (its set-up and priors are every row's); the
    first row's error where none does (a bad fit file)."""
    first = None
    for f in idx.files:
        try:
            return FitSpec.from_dict(_row_table(table, f), root=root)
        except InputError as e:
            first = first or e
    raise InputError(f"{idx.path.name} row 1: {first}")


def fit_each(
    fit_file: str | Path | Mapping,
    index: str | Path,
    out: str | Path,
    *,
    exact: bool = False,
    scheduler="local",
    workers: int | None = None,
    cache: str | Path | None = None,
    predictive: int | None = None,
    progress: bool = True,
    overwrite: bool = False,
    log: Callable[[str], None] | None = None,
    on_point: Callable[[int, int], None] | None = None,
) -> xr.Dataset:
    """Fit every data set of ``index`` with the set-up and priors of ``fit_file`` into the Zarr
    store ``out`` (or resume it); returns the opened Dataset.

    Parameters
    ----------
    fit_file : path or mapping
        The fit file (its ``[data]`` keys other than the data's source are kept for every data
        set), or its tables (relative paths then from the index's folder).
    index : path
        The index CSV (:func:`read_index`).
    out : path
        The Zarr store. An existing store of the same scan is resumed (only the points not done
        are fitted); one of another scan is refused (InputError) unless ``overwrite``.
    exact : bool
        emcee on the exact model for every data set instead of the fast fit.
    scheduler : "local", "dask", "tcp://HOST:PORT" or a ``distributed.Client``
        Where the data sets are fitted (a task is a whole data set).
    workers : int, optional
        Local worker processes or LocalCluster workers (default: all cores).
    cache : path, optional
        The emulators' folder (default :func:`granwave.study.inverse.emulator.cache_dir`).
    predictive : int, optional
        Posterior-predictive draws per data set (exact runs that also check the emulator);
        default the fit's.
    progress : bool
        A progress bar (stderr).
    overwrite : bool
        Delete an existing store first.
    log : callable, optional
        Called with a line when the emulator is built.
    on_point : callable, optional
        Called as ``on_point(points_done, points_total)`` after each fitted data set.
    """
    if isinstance(workers, bool) or (workers is not None and (not isinstance(workers, int) or workers < 1)):
        raise InputError(f"--workers must be an integer >= 1, got {show(workers)}")
    if isinstance(scheduler, str) and not (scheduler in ("local", "dask") or "://" in scheduler):
        raise InputError(f"--scheduler must be local, dask or a scheduler address tcp://HOST:PORT, got "
                         f"{show(scheduler)}")
    idx = read_index(index)
    if isinstance(fit_file, Mapping):
        table, root = dict(fit_file), idx.path.parent
    else:
        table, root = read_toml(Path(fit_file), "fit file"), Path(fit_file).parent
    spec = _first_spec(table, idx, root)
    fit_json = json.dumps(table, default=str)
    scan_hash, desc = _hash_scan(table, idx, exact, predictive)
    out = Path(out)
    if overwrite and out.exists():
        shutil.rmtree(out)
    if out.exists():
        group = _open(out, scan_hash)
    else:
        import zarr  # (lazy: zarr costs ~0.5 s at import; only a store on disk needs it)

        _create(out, idx, spec, scan_hash, desc, str(table.get("title") or "granwave scan"))
        group = zarr.open_group(str(out), mode="r+")
    writer = _Writer(group, spec, idx)
    done = writer.done()
    todo = [p for p in range(idx.n) if not done[p]]
    cache_s = str(cache or cache_dir())
    n_done = idx.n - len(todo)
    bar = tqdm(total=idx.n, initial=n_done, unit="fit", disable=not progress, smoothing=0.1,
               dynamic_ncols=True, file=sys.stderr, desc="fit --each")

    def record(p: int, res: dict) -> None:
        nonlocal n_done
        writer.add(p, res)
        n_done += 1
        bar.update(1)
        if on_point is not None:
            on_point(n_done, idx.n)

    def args(p: int) -> tuple:
        return fit_json, str(root), str(idx.files[p]), exact, cache_s, predictive

    ok = False
    build_s = 0.0
    close = None
    futures: dict = {}
    try:
        if todo and not exact and len(spec.unknowns) <= MAX_UNKNOWNS:
            # the emulator, built here once on every core (its key ignores the data), then read
            # from its cache by every data set's fit
            emu = emulator_for(spec, cache_s, log=log)
            build_s = emu.build_time_s if emu.built_now else 0.0
        runner = _submitter(scheduler, workers) if len(todo) > 1 else None
        if runner is None:
            for p in todo:
                record(p, fit_one(*args(p)))
        else:
            submit, as_completed, close = runner
            futures = {submit(*args(p)): p for p in todo}
            for fut in as_completed(list(futures)):
                p = futures.pop(fut)
                record(p, fut.result())
        ok = True
    finally:
        bar.close()
        writer.flush()  # (finished points are kept, whatever stopped the scan)
        for fut in futures:
            fut.cancel()
        if close is not None:
            close(not ok)
    ds = open_scan(out)
    ds.attrs["emulator_build_s"] = build_s  # (this call's build, 0 if cached; not kept in the store)
    return ds


def scan_summary(ds: xr.Dataset) -> dict:
    """A short summary of a scan store: points, failed, methods, the unknowns' ranges of medians."""
    unknowns = json.loads(ds.attrs.get("unknowns", "[]"))
    failed = ds["failed"].values.astype(bool) & ds["done"].values.astype(bool)
    methods = {str(m): int(np.sum(ds["method"].values == m)) for m in np.unique(ds["method"].values) if str(m)}
    out = {"points": int(ds["done"].size), "done": int(ds["done"].values.sum()), "failed": int(failed.sum()),
           "methods": methods, "dims": {k: int(v) for k, v in ds.sizes.items()},
           "wall_time_s": float(np.nansum(ds["wall_time_s"].values)), "unknowns": {}}
    for path in unknowns:
        med = ds[path].values
        width = ds[f"{path}_high"].values - ds[f"{path}_low"].values
        fin = np.isfinite(med)
        out["unknowns"][path] = {
            "unit": ds[path].attrs.get("units", ""),
            "median_min": float(np.nanmin(med)) if fin.any() else None,
            "median_max": float(np.nanmax(med)) if fin.any() else None,
            "width_median": float(np.nanmedian(width)) if fin.any() else None}
    if failed.any():
        out["first_error"] = str(ds["error"].values[failed].ravel()[0])
    return out


__all__ = ["FLUSH_POINTS", "INDEX_COLUMNS", "ScanIndex", "fit_each", "fit_one", "open_scan", "read_index",
           "scan_summary"]
