"""Measured traces in: CSV/TXT, NumPy ``.npz``, netCDF and LabVIEW TDMS -> a (strike, time) Dataset.

:func:`read_traces` reads one file, a list of files or a glob (one file per strike) and returns
``force(strike, time)`` [N], or ``signal(strike, time)`` [V] where the record is in volts and no
sensitivity is given. Every automatic decision (format, delimiter, header, decimal comma, time unit,
value unit, which array or channel) is written to ``attrs["notes"]``.

Time unit rule (when ``time_unit`` is not given), first that applies:

1. the file says it: a comment line ``# units: us, N`` of a text file, a time-column header with a
   unit (``time_ms``, ``t [us]``, ``Time (s)``, a units row under the header as scopes write,
   ``X`` over ``ms``), the ``units`` attribute of a netCDF time coordinate, or a TDMS channel's
   ``wf_xunit_string`` (NI's default: seconds);
2. otherwise the sampling interval: an HNSW record lasts 0.1-10 ms, sampled every 0.1-10 us, so
   the unit is the one that puts the median step nearest 1 us (the geometric centre of that
   range): a step below 10^-4.5 is in s, below 10^-1.5 in ms, below 10^1.5 in us, else in ns.

A record sampled more coarsely than every 50 us cannot resolve a solitary wave (it passes a bead in
about 0.1 ms) and is refused, which also catches a wrong time unit.
"""

from __future__ import annotations

import glob
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from granwave.core.errors import InputError
from granwave.core.lazy import lazy_module
from granwave.core.units import format_quantity, parse_quantity

xr = lazy_module("xarray")  # (lazy: xarray with pandas costs ~0.4 s at import; a fit may build no Dataset)

__all__ = ["MAX_DT_S", "MIN_SAMPLES", "check_time", "read_traces", "step_time_unit"]

#: the coarsest sampling interval accepted [s]: a solitary wave passes a bead in ~0.1 ms
MAX_DT_S = 50e-6
#: the fewest samples a strike may have
MIN_SAMPLES = 3

PathSpec = str | os.PathLike | Sequence[str | os.PathLike]

#: time unit -> seconds
_TIME_FACTORS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
#: how time units are spelled in headers and metadata (lower case)
_TIME_WORDS = {
    "s": "s", "sec": "s", "secs": "s", "second": "s", "seconds": "s",
    "ms": "ms", "msec": "ms", "millisecond": "ms", "milliseconds": "ms",
    "us": "us", "\u00b5s": "us", "\u03bcs": "us", "usec": "us", "microsecond": "us", "microseconds": "us",
    "ns": "ns", "nsec": "ns", "nanosecond": "ns", "nanoseconds": "ns",
}
#: value unit -> (quantity, factor to N or V); symbols are case-sensitive, words are not
_VALUE_UNITS = {
    "N": ("force", 1.0), "kN": ("force", 1e3), "mN": ("force", 1e-3),
    "V": ("signal", 1.0), "mV": ("signal", 1e-3), "uV": ("signal", 1e-6), "\u00b5V": ("signal", 1e-6),
    "\u03bcV": ("signal", 1e-6),
}
_VALUE_WORDS = {"newton": "N", "newtons": "N", "volt": "V", "volts": "V"}
#: magic bytes -> format
_MAGIC = ((b"\x89HDF\r\n\x1a\n", "netcdf"), (b"CDF\x01", "netcdf"), (b"CDF\x02", "netcdf"),
          (b"TDSm", "tdms"), (b"PK\x03\x04", "npz"))
_SUPPORTED = ("CSV/TXT (a time column and one column per strike), NumPy .npz, netCDF, LabVIEW .tdms; "
              "export oscilloscope binaries (.wfm, .trc, .isf, .bin) as CSV first")
#: names of a time array, column or channel
_TIME_NAMES = ("t", "time", "x")
#: npz array names of the data, and the quantity each implies
_NPZ_DATA = {"force": "N", "f": "N", "signal": "V", "v": "V"}


@dataclass
class _Traces:
    """What a format reader found, before units and checks: raw times and values per strike."""

    source: str
    format: str
    times: list[np.ndarray]  # per strike, in the file's time unit
    values: list[np.ndarray]  # per strike, in the file's value unit
    labels: list[str]
    time_unit: str | None = None  # from the file (header, metadata), None: infer
    time_unit_from: str = ""
    value_unit: str | None = None  # from the file, None: unknown
    value_unit_from: str = ""
    notes: list[str] = field(default_factory=list)


# ------------------------------------------------------------------------------------------- front door


def read_traces(
    path: PathSpec,
    *,
    time_unit: str | None = None,
    channel: str | int | None = None,
    sensitivity: str | float | None = None,
    units: str | None = None,
) -> xr.Dataset:
    """Read measured sensor traces, one strike per column, file, array row or TDMS channel.

    Parameters
    ----------
    path
        A file, a list of files, or a glob pattern (``"run3/strike_*.csv"``, files in natural
        order: ``strike_2`` before ``strike_10``). The format is told by the file's first bytes
        (HDF5/netCDF, TDMS, zip for ``.npz``), else it is read as text. Text: a time column, then
        one column per strike; comma, semicolon, tab or whitespace separated (the separator that
        splits the last 20 lines into numbers wins; ``;``, tab and whitespace files may use a
        decimal comma); leading lines that are not all numbers are the header; lines starting with
        ``#``, ``%`` or ``//`` are comments. ``.npz``: a time array ``t``/``time`` (or a scalar
        ``dt``) and the data ``force``/``f`` [N] or ``signal``/``v`` [V], 1-D (one strike) or 2-D
        (strike, time) or (time, strike). netCDF: a granwave result (its ``sensor_force`` of one
        sensor) or any Dataset with a ``time``/``t`` coordinate and one data variable over it.
        TDMS: every channel with data is a strike, timed by its ``wf_increment`` and
        ``wf_start_offset`` properties (or a ``Time`` channel of its group).
    time_unit
        ``"s"``, ``"ms"``, ``"us"`` (``"µs"``) or ``"ns"``: the unit of the file's times. None:
        inferred (module docstring), the rule used written to the notes.
    channel
        Which data to read: a TDMS ``"Group/Channel"``, a group name (all its channels) or a
        channel name (that channel of every group: one group per strike); an ``.npz`` array or a
        netCDF variable name; for a granwave result, the sensor (bead number; default its first).
    sensitivity
        The sensor's sensitivity [V/N] (``"22.5mV/N"``, ``0.0225``): the record is in volts and is
        converted to force. Without it a record in volts stays ``signal`` [V]: the wave features
        (times of flight, amplitude ratios) are relative and need no calibration.
    units
        The unit of the recorded values (``"N"``, ``"kN"``, ``"mN"``, ``"V"``, ``"mV"``,
        ``"uV"``); None: from the file (a text file's comment line ``# units: N``, which may
        name the time unit too, ``# units: us, N``; a header like ``force [N]``, a netCDF
        ``units`` attribute, a TDMS ``unit_string``, the ``.npz`` array name), else volts.

    Returns
    -------
    xarray.Dataset
        ``force(strike, time)`` [N] or ``signal(strike, time)`` [V]; ``time`` [s] from each
        strike's first sample, sampled every ``attrs["dt_s"]``; ``label(strike)`` (column, file,
        array or channel name); ``trigger_time(strike)`` [s], the instant the file calls t = 0
        (a scope's or DAQ's trigger; 0 for a record that starts at 0). Attributes: ``source``,
        ``format``, ``dt_s``, ``units``, ``quantity`` (``"force"`` or ``"signal"``),
        ``sensitivity_V_per_N`` (if given), ``time_unit`` and ``time_unit_rule``, ``notes``.
        Strikes of different lengths are trimmed to the shortest (noted).

    Raises
    ------
    InputError
        One line naming the file or option: a missing file, an unreadable format, no numeric data,
        a single column, ragged columns, a time that does not increase, a channel not in the file
        (the available ones listed), sampling coarser than 50 us, fewer than 3 samples.
    """
    if time_unit is not None:
        key = _TIME_WORDS.get(str(time_unit).strip().lower()) if isinstance(time_unit, str) else None
        if key is None:
            raise InputError(f"time_unit: expected one of s, ms, us, ns, got {time_unit!r}")
        time_unit = key
    value = _value_unit(units, "units") if units is not None else None
    sens = _sensitivity(sensitivity)
    parts = [_read_one(p, channel) for p in _paths(path)]
    return _assemble(parts, time_unit, value, sens)


# ------------------------------------------------------------------------------------------- the files


def _natural(p: str) -> list:
    return [int(s) if s.isdigit() else s for s in re.split(r"(\d+)", p)]


def _paths(path: PathSpec) -> list[Path]:
    if isinstance(path, (str, os.PathLike)):
        text = os.fspath(path)
        if glob.has_magic(text) and not Path(text).exists():
            matches = sorted(glob.glob(text), key=_natural)
            if not matches:
                raise InputError(f"{text}: no file matches the pattern")
            items: Sequence = matches
        else:
            items = [text]
    elif isinstance(path, Sequence) and path:
        items = list(path)
    else:
        raise InputError(f"path: expected a file, a list of files or a glob pattern, got {path!r}")
    out = []
    for item in items:
        p = Path(item)
        if not p.exists():
            raise InputError(f"{p}: no such file")
        if p.is_dir():
            raise InputError(f"{p}: a directory, not a file (give a glob such as '{p}/*.csv')")
        out.append(p)
    return out


def _read_one(path: Path, channel: str | int | None) -> _Traces:
    with path.open("rb") as fh:
        head = fh.read(8)
    fmt = next((f for magic, f in _MAGIC if head.startswith(magic)), "text")
    reader = {"netcdf": _read_netcdf, "tdms": _read_tdms, "npz": _read_npz, "text": _read_text}[fmt]
    if fmt == "text" and channel is not None:
        raise InputError(f"{path}: channel= selects a TDMS channel, an npz array or a netCDF variable; "
                         "a text file's strikes are its columns")
    return reader(path, channel) if fmt != "text" else reader(path)


# ----------------------------------------------------------------------------------------- text (CSV)


def _number(cell: str, decimal_comma: bool) -> float:
    return float(cell.replace(",", ".") if decimal_comma else cell)


def _split(line: str, delim: str | None) -> list[str]:
    """The cells of a line; surrounding blanks are left for float() and NumPy, which ignore them;
    a cell in quotes (``"1.5e-6"``, as spreadsheets write) is read without them."""
    cells = [_unquoted(c) for c in line.strip().split(delim)]
    if len(cells) > 1 and cells[-1] == "":  # a trailing separator
        cells.pop()
    return cells


def _unquoted(cell: str) -> str:
    c = cell.strip()
    if len(c) >= 2 and c[0] == c[-1] and c[0] in "\"'":
        return c[1:-1]
    return cell


def _numeric(cells: list[str], decimal_comma: bool) -> bool:
    try:
        for c in cells:
            _number(c, decimal_comma)
    except ValueError:
        return False
    return True


def _delimiter(sample: list[str]) -> tuple[str | None, str, bool]:
    """(delimiter or None for whitespace, its name, decimal comma) splitting most sample lines into numbers."""
    best = None
    for rank, (delim, name) in enumerate(((",", "comma"), (";", "semicolon"), ("\t", "tab"), (None, "whitespace"))):
        for decimal_comma in ((False,) if delim == "," else (False, True)):
            rows = [_split(ln, delim) for ln in sample]
            numeric = sum(_numeric(r, decimal_comma) for r in rows)
            width = int(np.median([len(r) for r in rows]))
            score = (numeric, width, -rank, not decimal_comma)
            if best is None or score > best[0]:
                best = (score, delim, name, decimal_comma)
    assert best is not None
    return best[1], best[2], best[3]


def _read_text(path: Path) -> _Traces:
    raw = path.read_bytes()
    notes = []
    if b"\x00" in raw[:65536]:
        raise InputError(f"{path}: unreadable format (binary, not one of: {_SUPPORTED})")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
        notes.append("text decoded as Latin-1 (not UTF-8)")
    all_lines = list(enumerate(text.splitlines(), 1))
    lines = [(no, ln) for no, ln in all_lines if ln.strip() and not ln.lstrip().startswith(_COMMENTS)]
    stated = _units_line(path, all_lines)
    if not lines:
        raise InputError(f"{path}: no numeric data (the file is empty or all comments)")
    delim, delim_name, decimal_comma = _delimiter([ln for _, ln in lines[-20:]])
    if decimal_comma:
        lines = [(no, ln.replace(",", ".")) for no, ln in lines]
    rows = [(no, _split(ln, delim)) for no, ln in lines]
    n_header = next((i for i, (_, r) in enumerate(rows) if _numeric(r, False)), len(rows))
    header, body = [(no, [c.strip() for c in r]) for no, r in rows[:n_header]], rows[n_header:]
    if not body:
        raise InputError(f"{path}: no numeric data ({len(rows)} lines, none of them all numbers)")
    width = len(body[0][1])
    for no, r in body:
        if len(r) != width:
            raise InputError(f"{path}: ragged columns: line {no} has {len(r)} values, line {body[0][0]} "
                             f"has {width}")
    if width == 1:
        raise InputError(f"{path}: a single column: expected a time column and one column per strike")
    try:
        data = np.array([r for _, r in body]).astype(float)  # NumPy parses the text
    except ValueError:
        no, r = next((no, r) for no, r in body if not _numeric(r, False))
        bad = next(c for c in r if not _numeric([c], False))
        raise InputError(f"{path}: line {no}: cannot read {bad!r} as a number") from None
    notes.append(f"{delim_name}-separated" + (", decimal comma" if decimal_comma else ""))
    if header and len(header[-1][1]) > 1 and len(header[-1][1]) != width \
            and not any(len(r) == width for _, r in header) \
            and not any(_numeric([c], False) for _, r in header for c in r):
        # (names only, none per column: not a scope's layout, whose extra cells hold numbers)
        no, r = header[-1]
        raise InputError(f"{path}: the header (line {no}) names {len(r)} columns but the data have "
                         f"{width} (line {body[0][0]}): give one name per column, the time first")
    names = next((r for _, r in reversed(header) if len(r) == width), None)
    notes.append(f"{n_header} header line(s)" + (f", column names {names}" if names else "") if header
                 else "no header: column 1 is the time, the others strikes")
    tr = _Traces(str(path), "csv", [data[:, 0]] * (width - 1), list(data[:, 1:].T),
                 [names[k] if names else f"{path.stem}:{k}" for k in range(1, width)], notes=notes)
    time_cells = [r[0] for _, r in header if r]
    unit = next((u for c in time_cells if (u := _time_unit_in(c))), None)
    if unit:
        tr.time_unit, tr.time_unit_from = unit, f"the time column header {' / '.join(time_cells)!r}"
    found = {u for _, r in header for c in r[1:width] if (u := _value_unit_in(c))}
    if len(found) == 1:
        tr.value_unit = found.pop()
        tr.value_unit_from = "the column headers"
    if stated is not None:  # (a '# units:' line says it in so many words: it wins)
        no, line, time_u, value_u = stated
        if time_u is not None:
            tr.time_unit, tr.time_unit_from = time_u, f"line {no} {line!r}"
        if value_u is not None:
            tr.value_unit, tr.value_unit_from = value_u, f"line {no} {line!r}"
    return tr


#: how a comment line of a text trace starts
_COMMENTS = ("#", "%", "//")
_UNITS_LINE = re.compile(r"^\s*(?:#|%|//)\s*units?\s*[:=]\s*(.*?)\s*$", re.IGNORECASE)


def _units_line(path: Path, lines: list[tuple[int, str]]) -> tuple[int, str, str | None, str | None] | None:
    """(line number, line, time unit, value unit) of the first comment ``# units: N`` (or ``V``,
    ``mV``, ...; a time unit may come with it: ``# units: us, N``), or None without one."""
    for no, ln in lines:
        m = _UNITS_LINE.match(ln)
        if m is None:
            continue
        time_u = value_u = None
        for word in (w for w in re.split(r"[\s,;/]+", m.group(1)) if w):
            if word.lower() in _TIME_WORDS:
                time_u = _TIME_WORDS[word.lower()]
            else:
                value_u = _value_unit(word, f"{path}: line {no} {ln.strip()!r}")
        if time_u is None and value_u is None:
            raise InputError(f"{path}: line {no} {ln.strip()!r} names no unit: write e.g. '# units: N' "
                             f"or '# units: V' (value units: {', '.join(_VALUE_UNITS)})")
        return no, ln.strip(), time_u, value_u
    return None


def _time_unit_in(text: str) -> str | None:
    """The time unit a header or a units attribute names (``time_ms``, ``t [us]``, ``seconds since``)."""
    for word in re.findall(r"[A-Za-z\u00b5\u03bc]+", text):
        unit = _TIME_WORDS.get(word.lower())
        if unit:
            return unit
    return None


def _value_unit_in(text: str) -> str | None:
    for word in re.findall(r"[A-Za-z\u00b5\u03bc]+", text):
        if word in _VALUE_UNITS:
            return word
        if word.lower() in _VALUE_WORDS:
            return _VALUE_WORDS[word.lower()]
    return None


# ------------------------------------------------------------------------------------------- npz


def _read_npz(path: Path, channel: str | int | None) -> _Traces:
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:
        raise InputError(f"{path}: unreadable format (a zip but not a NumPy .npz: {exc})") from None
    tr = _Traces(str(path), "npz", [], [], [])
    t_key = next((k for k in arrays if k.lower() in ("t", "time")), None)
    if channel is not None:
        key = str(channel)
        if key not in arrays:
            raise InputError(f"{path}: channel {key!r} is not in the file; its arrays: {', '.join(arrays)}")
    else:
        found = [k for k in arrays if k.lower() in _NPZ_DATA]
        others = [k for k, a in arrays.items() if k != t_key and a.ndim in (1, 2) and a.size > 1
                  and np.issubdtype(a.dtype, np.number)]
        if found:
            key = found[0]
            if len(found) > 1:
                tr.notes.append(f"data from array {key!r} (also present: {found[1:]}; channel= picks another)")
        elif len(others) == 1:
            key = others[0]
            tr.notes.append(f"data from the only other array, {key!r}")
        else:
            raise InputError(f"{path}: no data array (force, f, signal or v); its arrays: {', '.join(arrays)}; "
                             "give channel=")
    y = np.asarray(arrays[key])
    if not np.issubdtype(y.dtype, np.number) or y.ndim not in (1, 2):
        raise InputError(f"{path}: array {key!r} is not 1-D or 2-D numeric data (shape {y.shape}, {y.dtype})")
    if t_key is not None:
        t = np.asarray(arrays[t_key], dtype=float).ravel()
    elif "dt" in arrays and np.size(arrays["dt"]) == 1:
        t = np.arange(y.shape[-1]) * float(arrays["dt"])
        tr.notes.append("times from the scalar 'dt', starting at 0")
    else:
        raise InputError(f"{path}: no time array (t or time) nor a scalar dt; its arrays: {', '.join(arrays)}")
    if y.ndim == 1:
        y = y[None, :]
    elif y.shape[1] != t.size and y.shape[0] == t.size:
        y = y.T
        tr.notes.append(f"array {key!r} read as (time, strike)")
    elif y.shape[0] == y.shape[1]:
        tr.notes.append(f"array {key!r} is square: read as (strike, time)")
    if y.shape[1] != t.size:
        raise InputError(f"{path}: array {key!r} of shape {y.shape} does not match the {t.size} times")
    tr.times = [t] * y.shape[0]
    tr.values = list(np.asarray(y, dtype=float))
    tr.labels = [f"{key}[{k}]" for k in range(y.shape[0])]
    if key.lower() in _NPZ_DATA:
        tr.value_unit, tr.value_unit_from = _NPZ_DATA[key.lower()], f"the array name {key!r}"
    return tr


# ----------------------------------------------------------------------------------------------- netCDF


def _read_netcdf(path: Path, channel: str | int | None) -> _Traces:
    try:
        with xr.open_dataset(path, decode_times=False, decode_timedelta=False) as ds:
            ds = ds.load()
    except Exception as exc:
        raise InputError(f"{path}: unreadable format (an HDF5/netCDF file xarray cannot open: "
                         f"{type(exc).__name__})") from None
    tr = _Traces(str(path), "netcdf", [], [], [])
    if "sensor_force" in ds and "sensor" in ds.dims:  # a granwave result
        sensors = [int(s) for s in ds["sensor"].values]
        if not sensors:
            raise InputError(f"{path}: a granwave result with no sensor")
        if channel is None:
            sensor = sensors[0]
            if len(sensors) > 1:
                tr.notes.append(f"sensor {sensor} of the result's sensors {sensors} (channel= picks another)")
        else:
            try:
                sensor = int(channel)
            except ValueError:
                sensor = None
            if sensor not in sensors:
                raise InputError(f"{path}: channel {channel!r} is not a sensor of the result; its sensors: "
                                 f"{sensors}")
        da = ds["sensor_force"].sel(sensor=sensor)
        t_name = "time"
        tr.format, tr.labels = "netcdf (granwave result)", [f"sensor {sensor}"]
    else:
        t_name = next((n for n in ds.variables if n.lower() in ("time", "t") and ds[n].ndim == 1), None)
        if t_name is None:
            raise InputError(f"{path}: no time coordinate ('time' or 't') in the netCDF file")
        t_dim = ds[t_name].dims[0]
        candidates = [n for n in ds.data_vars if t_dim in ds[n].dims and ds[n].ndim in (1, 2)
                      and np.issubdtype(ds[n].dtype, np.number) and n != t_name]
        if channel is not None:
            if str(channel) not in candidates:
                raise InputError(f"{path}: channel {channel!r} is not a data variable over {t_dim!r}; "
                                 f"available: {', '.join(candidates) or 'none'}")
            name = str(channel)
        else:
            preferred = [n for n in ("force", "signal") if n in candidates]
            if preferred:
                name = preferred[0]
            elif len(candidates) == 1:
                name = candidates[0]
            else:
                raise InputError(f"{path}: {len(candidates)} data variables over {t_dim!r} "
                                 f"({', '.join(candidates) or 'none'}); give channel=")
        da = ds[name]
        if da.ndim == 2:
            other = next(d for d in da.dims if d != t_dim)
            da = da.transpose(other, t_dim)
            labels = ([str(v) for v in da[other].values] if other in da.coords
                      else [f"{other} {k + 1}" for k in range(da.shape[0])])  # (counted from 1)
            tr.labels = labels
        else:
            tr.labels = [name]
        tr.notes.append(f"data from variable {name!r}")
        if "label" in ds and ds["label"].dims == (da.dims[0],):
            tr.labels = [str(v) for v in ds["label"].values]
    t_da = ds[t_name]
    t = np.asarray(t_da.values, dtype=float)
    y = np.atleast_2d(np.asarray(da.values, dtype=float))
    tr.times, tr.values = [t] * y.shape[0], list(y)
    unit = _time_unit_in(str(t_da.attrs.get("units", "")))
    if unit:
        tr.time_unit, tr.time_unit_from = unit, f"the time coordinate's units {t_da.attrs['units']!r}"
    vu = _value_unit_in(str(da.attrs.get("units", "")))
    if vu:
        tr.value_unit, tr.value_unit_from = vu, f"the variable's units {da.attrs['units']!r}"
    return tr


# ------------------------------------------------------------------------------------------------ TDMS


def _read_tdms(path: Path, channel: str | int | None) -> _Traces:
    from nptdms import TdmsFile  # (lazy: only a .tdms file needs npTDMS)

    try:
        f = TdmsFile.read(path)
    except Exception as exc:
        raise InputError(f"{path}: unreadable format (a TDMS file npTDMS cannot read: {exc})") from None
    every = [(g, c) for g in f.groups() for c in g.channels()]
    names = [f"{g.name}/{c.name}" for g, c in every]
    data = [(g, c) for g, c in every if len(c) > 0 and c.name.lower() not in _TIME_NAMES]
    if channel is None:
        chosen = data
    else:
        spec = str(channel)
        chosen = [(g, c) for g, c in every if spec in (f"{g.name}/{c.name}", g.name, c.name)]
        chosen = [(g, c) for g, c in chosen if c.name.lower() not in _TIME_NAMES or spec.count("/")]
        if not chosen:
            raise InputError(f"{path}: channel {spec!r} is not in the TDMS file; available: "
                             f"{', '.join(names) or 'none'}")
    if not chosen:
        raise InputError(f"{path}: no numeric data (no TDMS channel holds values; channels: {', '.join(names)})")
    tr = _Traces(str(path), "tdms", [], [], [])
    units_seen = set()
    for g, c in chosen:
        label = f"{g.name}/{c.name}"
        y = np.asarray(c[:])
        if not np.issubdtype(y.dtype, np.number):
            raise InputError(f"{path}: channel {label!r} holds {y.dtype} values, not numbers")
        props = c.properties
        if "wf_increment" in props:
            t = float(props.get("wf_start_offset", 0.0)) + np.arange(y.size) * float(props["wf_increment"])
            unit = _time_unit_in(str(props.get("wf_xunit_string", "s"))) or "s"
            source = f"{label}'s wf_increment" + (f" (wf_xunit_string {props['wf_xunit_string']!r})"
                                                  if "wf_xunit_string" in props else " (NI: seconds)")
        else:
            tc = next((x for x in g.channels() if x.name.lower() in _TIME_NAMES), None)
            if tc is None:
                raise InputError(f"{path}: channel {label!r} has no wf_increment property and its group no "
                                 "'Time' channel: its sampling is unknown")
            t = np.asarray(tc[:], dtype=float)
            unit = _time_unit_in(str(tc.properties.get("unit_string", "")))
            source = f"the unit_string of {g.name}/{tc.name}"
            if t.size != y.size:
                raise InputError(f"{path}: channel {label!r} has {y.size} values but {g.name}/{tc.name} "
                                 f"{t.size} times")
        if unit and tr.time_unit is None:
            tr.time_unit, tr.time_unit_from = unit, source
        tr.times.append(t)
        tr.values.append(y.astype(float))
        tr.labels.append(label)
        units_seen.add(_value_unit_in(str(props.get("unit_string", ""))))
    if channel is None and len(chosen) > 1:
        tr.notes.append(f"every TDMS channel with data is a strike: {', '.join(tr.labels)}")
    if len(units_seen) == 1 and None not in units_seen:
        tr.value_unit, tr.value_unit_from = units_seen.pop(), "the channels' unit_string"
    return tr


# --------------------------------------------------------------------------------------- units, checks


def _value_unit(text: str, name: str) -> str:
    key = text.strip() if isinstance(text, str) else None
    if key in _VALUE_WORDS or (key and key.lower() in _VALUE_WORDS):
        key = _VALUE_WORDS[key.lower()]
    if key not in _VALUE_UNITS:
        raise InputError(f"{name}: expected a force or voltage unit ({', '.join(_VALUE_UNITS)}), got {text!r}")
    return key


def _sensitivity(value: str | float | None) -> float | None:
    if value is None:
        return None
    s = parse_quantity(value, "V/N", "sensitivity")
    if not s > 0:
        raise InputError(f"sensitivity: expected a positive value in V/N (such as '22.5mV/N'), got {value!r}")
    return s


def step_time_unit(step: float) -> str:
    """The time unit of a record by its median sampling interval ``step`` (rule 2 of the module).

    The unit that puts the step nearest 1 us: below 10^-4.5 s, below 10^-1.5 ms, below 10^1.5 us,
    else ns.
    """
    for unit, bound in (("s", 10**-4.5), ("ms", 10**-1.5), ("us", 10**1.5)):
        if step < bound:
            return unit
    return "ns"


def check_time(t: np.ndarray, where: str) -> float:
    """The sampling interval [s] of the times ``t`` [s], checked; an InputError naming ``where``.

    The time must have at least :data:`MIN_SAMPLES` finite, strictly increasing values, uniformly
    spaced (each within half a step of the straight line through the first and last), at most
    :data:`MAX_DT_S` apart. Returns the mean step, which is robust to times printed with few digits.
    """
    t = np.asarray(t, dtype=float)
    if t.size < MIN_SAMPLES:
        raise InputError(f"{where}: {t.size} sample(s) per strike; at least {MIN_SAMPLES} are needed")
    if not np.all(np.isfinite(t)):
        raise InputError(f"{where}: the time holds non-finite values")
    steps = np.diff(t)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0))
        raise InputError(f"{where}: the time is not strictly increasing (sample {i + 1}: {t[i]:.6g}, then "
                         f"{t[i + 1]:.6g})")
    dt = float(t[-1] - t[0]) / (t.size - 1)
    if np.max(np.abs(t - (t[0] + dt * np.arange(t.size)))) > 0.5 * dt:
        raise InputError(f"{where}: not uniformly sampled (steps from {steps.min():.4g} to {steps.max():.4g} s); "
                         "resample it first")
    if dt > MAX_DT_S:
        raise InputError(f"{where}: sampling too coarse for a solitary wave: every {format_quantity(dt, 's')} "
                         f"(at most {format_quantity(MAX_DT_S, 's')}; a wave passes a bead in ~0.1 ms): is the "
                         "time unit right? give time_unit=")
    return dt


def _assemble(parts: list[_Traces], time_unit: str | None, value_unit: str | None,
              sensitivity: float | None) -> xr.Dataset:
    notes: list[str] = []
    dts, values, labels, t0s = [], [], [], []
    rules, value_units = set(), set()
    for tr in parts:
        notes += [n if len(parts) == 1 else f"{Path(tr.source).name}: {n}" for n in tr.notes]
        for t in tr.times:
            if t.size < MIN_SAMPLES:
                raise InputError(f"{tr.source}: {t.size} sample(s) per strike; at least {MIN_SAMPLES} are needed")
        if time_unit is not None:
            unit, rule = time_unit, "given (time_unit=)"
        elif tr.time_unit is not None:
            unit, rule = tr.time_unit, f"from {tr.time_unit_from}"
        else:
            step = float(np.median(np.diff(tr.times[0])))
            unit = step_time_unit(step)
            rule = (f"inferred from the median step {step:.4g}: the unit that puts it nearest 1 us "
                    "(HNSW sampling 0.1-10 us)")
        rules.add((unit, rule))
        factor = _TIME_FACTORS[unit]
        for k, (t, y) in enumerate(zip(tr.times, tr.values, strict=True)):
            t_s = np.asarray(t, dtype=float) * factor
            dts.append(check_time(t_s, tr.source if len(tr.times) == 1 else f"{tr.source} ({tr.labels[k]})"))
            t0s.append(float(t_s[0]))
            if y.size != t.size:
                raise InputError(f"{tr.source}: {tr.labels[k]!r} has {y.size} values but {t.size} times")
            values.append(y)
        labels += tr.labels
        value_units.add((tr.value_unit, tr.value_unit_from))
    dt = dts[0]
    for d, label in zip(dts, labels, strict=True):
        if abs(d - dt) > 1e-3 * dt:
            raise InputError(f"{parts[0].source}: strikes sampled differently: {label!r} every "
                             f"{format_quantity(d, 's')}, {labels[0]!r} every {format_quantity(dt, 's')}")
    n = min(y.size for y in values)
    if any(y.size != n for y in values):
        notes.append(f"strikes of {min(y.size for y in values)}-{max(y.size for y in values)} samples "
                     f"trimmed to the shortest, {n}")
    y = np.stack([v[:n] for v in values])
    for unit, rule in sorted(rules):
        notes.append(f"time unit {unit}: {rule}")
    if value_unit is not None:
        vu, vu_note = value_unit, "given (units=)"
    elif len(value_units) == 1 and None not in {u for u, _ in value_units}:
        vu, source = value_units.pop()
        vu_note = f"from {source}"
    else:
        vu, vu_note = ("V", "not stated in the file: taken as volts (give units='N' for forces)")
    quantity, factor = _VALUE_UNITS[vu]
    notes.append(f"values in {vu}: {vu_note}")
    attrs = {}
    if sensitivity is not None:
        if quantity == "force":
            raise InputError(f"sensitivity: the record is a force [{vu}] already; a sensitivity converts volts")
        y = y * (factor / sensitivity)
        quantity, unit_out = "force", "N"
        attrs["sensitivity_V_per_N"] = sensitivity
        notes.append(f"force = volts / {format_quantity(sensitivity, 'V/N')}")
    else:
        y = y * factor
        unit_out = "N" if quantity == "force" else "V"
        if quantity == "signal":
            notes.append("volts without a sensitivity: the wave features (times, amplitude ratios) are "
                         "relative; absolute forces need sensitivity=")
    names = sorted({Path(tr.source).name for tr in parts}, key=_natural)
    long_name = "sensor force" if quantity == "force" else "sensor signal"
    return xr.Dataset(
        {quantity: (("strike", "time"), y, {"units": unit_out, "long_name": long_name}),
         "trigger_time": ("strike", -np.asarray(t0s),
                          {"units": "s", "long_name": "the file's t = 0 (its trigger) from the strike's start"})},
        coords={"strike": np.arange(y.shape[0]), "time": ("time", np.arange(n) * dt,
                                                           {"units": "s", "long_name": "time from the strike's start"}),
                "label": ("strike", np.asarray(labels, dtype=str))},
        attrs={"source": ", ".join(names) if len(names) <= 5 else f"{names[0]}, ... {names[-1]} ({len(names)} files)",
               "format": "+".join(sorted({tr.format for tr in parts})), "dt_s": dt, "units": unit_out,
               "quantity": quantity, **attrs, "time_unit": ", ".join(sorted(u for u, _ in rules)),
               "time_unit_rule": "; ".join(r for _, r in sorted(rules)), "notes": notes},
    )
