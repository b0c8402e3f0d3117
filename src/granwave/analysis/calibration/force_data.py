"""Measured force histories for the Eq. (15) fit: the CSV reader and the data the fit accepts.

:func:`read_force_csv` reads a CSV record (time [s], then one force column [N] per bead);
:func:`load_force_data` takes what :func:`~granwave.analysis.calibration.fit_chain_damping` accepts: a
Dataset or DataArray ``sensor_force(time, sensor)``, the path of such a CSV, or the path of a
granwave netCDF result (:func:`granwave.save`, read with :func:`granwave.open_result`).
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import xarray as xr

from granwave.core.errors import InputError
from granwave.core.files import input_file
from granwave.results import open_result

_BEAD_COLUMN = re.compile(r"^\s*(?:bead|sensor|particle|b)?[\s_#\-]*(\d+)\b", re.IGNORECASE)

#: what a force file must hold (the error messages say it)
_EXPECTED = "a CSV with a time column [s] and one force column [N] per bead (headers bead_2, bead_4, ...)"
#: the signature that opens an HDF5 file: netCDF-4, as :func:`granwave.save` writes results
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
#: a time column beyond these is not in seconds: the Appendix's records last about a
#: millisecond, sampled every 0.1 to 10 us (the solitary wave passes a bead in ~0.1 ms); the same
#: record in ms spans ~1 and is sampled every 1e-4 to 1e-2
_MAX_TIME_SPAN = 1.0  # s
_MAX_TIME_STEP = 50e-6  # s


def _is_hdf5(path: Path) -> bool:
    try:
        with path.open("rb") as fh:
            return fh.read(len(_HDF5_SIGNATURE)) == _HDF5_SIGNATURE
    except OSError:  # (missing or unreadable: the reader says so)
        return False


def read_force_csv(path: str | Path) -> xr.Dataset:
    """Read measured force histories.

    The first column is the time [s] since the striker impact; every other column is the force [N]
    on one instrumented bead, its header naming the bead (1-based from the struck end): ``bead_2``,
    ``bead 4``, ``sensor_6``, or a plain integer ``8``. Comma, semicolon, tab or whitespace
    separated; lines starting with ``#`` are comments; empty cells are NaN.

    A binary file (e.g. a netCDF result: :func:`granwave.open_result` reads those) is refused
    with a one-line error, and so is a time column that cannot be in seconds: one spanning more
    than 1 s, or sampled less often than every 50 us (median interval), since the Appendix's
    records last about a millisecond, sampled every few microseconds (a record in ms or us).

    Returns
    -------
    xarray.Dataset
        ``sensor_force(time, sensor)`` [N] with the bead indices as the ``sensor`` coordinate, in
        the layout of :func:`granwave.simulate`.
    """
    path = input_file(path, "force data")
    if _is_hdf5(path):
        raise InputError(f"{path}: a netCDF/HDF5 file, not a CSV: expected {_EXPECTED} (a granwave "
                         "result opens with granwave.open_result; fit_chain_damping takes its path)")
    try:
        text = path.read_text("utf-8")
    except UnicodeDecodeError:
        text = "\x00"
    if "\x00" in text:  # (binary data, or text in another encoding)
        raise InputError(f"{path}: not a UTF-8 text file: expected {_EXPECTED}")
    lines = [ln for ln in text.splitlines()
             if ln.strip() and not ln.lstrip().startswith("#")]
    if len(lines) < 3:
        raise InputError(f"{path}: needs a header row and at least two rows of data")
    try:
        dialect = csv.Sniffer().sniff(lines[0], delimiters=",;\t ")
        delim = dialect.delimiter
    except csv.Error:
        delim = ","
    rows = list(csv.reader(lines, delimiter=delim, skipinitialspace=True))
    if delim == " ":
        rows = [[c for c in row if c != ""] for row in rows]
    header, body = rows[0], rows[1:]
    if len(header) < 2:
        raise InputError(f"{path}: needs a time column and at least one bead column")
    beads = []
    for name in header[1:]:
        mt = _BEAD_COLUMN.match(name)
        if not mt:
            raise InputError(
                f"{path}: cannot read a bead index from column header {name!r} "
                "(use names like 'bead_2' or '2')"
            )
        beads.append(int(mt.group(1)))
    if len(set(beads)) != len(beads):
        raise InputError(f"{path}: duplicate bead columns {beads}")
    try:
        data = np.array([[float(c) if c.strip() else np.nan for c in row] for row in body])
    except ValueError as exc:
        raise InputError(f"{path}: non-numeric data ({exc})") from None
    if data.ndim != 2 or data.shape[1] != len(header):
        raise InputError(f"{path}: every row must have {len(header)} columns")
    t = data[:, 0]
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InputError(f"{path}: the time column must be finite and strictly increasing")
    span, step = float(t[-1] - t[0]), float(np.median(np.diff(t)))
    if span > _MAX_TIME_SPAN or step > _MAX_TIME_STEP:
        raise InputError(
            f"{path}: time column {header[0]!r} spans {span:.4g} s, sampled every {step:.3g} s "
            "(an impact record lasts about a millisecond, sampled every few microseconds): "
            "times must be in seconds (SI); convert ms or us to s")
    return xr.Dataset(
        {"sensor_force": (("time", "sensor"), data[:, 1:],
                          {"units": "N", "long_name": "measured sensor force"})},
        coords={"time": ("time", t, {"units": "s"}),
                "sensor": ("sensor", np.array(beads, dtype=np.int64))},
        attrs={"source": str(path.name)},
    )


def _read_result(path: Path) -> xr.Dataset:
    """A granwave netCDF result given as force data: its ``sensor_force``."""
    try:
        ds = open_result(path)
    except Exception as e:  # (an HDF5 file that is no netCDF, or a damaged one)
        raise InputError(f"{path}: cannot read it as a granwave netCDF result ({e}); expected a "
                         f"result of granwave.save or {_EXPECTED}") from None
    if "sensor_force" not in ds:
        raise InputError(f"{path}: a netCDF file without 'sensor_force': expected a result of "
                         f"granwave.save or {_EXPECTED}")
    if ds["sensor_force"].sizes.get("sensor", 0) == 0:
        raise InputError(f"{path}: the result records no sensor forces (simulate it with sensors)")
    return ds


def load_force_data(data, beads) -> tuple[np.ndarray, tuple[int, ...], np.ndarray]:
    """``(time, beads, forces[time, bead])`` of the force data ``data`` for the beads ``beads``
    (None: all in the data): a Dataset with ``sensor_force(time, sensor)``, that DataArray, the
    path of a CSV (:func:`read_force_csv`), or the path of a granwave netCDF result."""
    if isinstance(data, (str, Path)):
        data = input_file(data, "force data")
        data = _read_result(data) if _is_hdf5(data) else read_force_csv(data)
    if isinstance(data, xr.Dataset):
        if "sensor_force" not in data:
            raise InputError("data has no 'sensor_force' variable")
        da = data["sensor_force"]
    elif isinstance(data, xr.DataArray):
        da = data
    else:
        raise InputError("data must be an xarray Dataset/DataArray with sensor_force(time, sensor) "
                        "or the path of a CSV file or granwave netCDF result, got "
                        f"{type(data).__name__}")
    if set(da.dims) != {"time", "sensor"}:
        raise InputError(f"sensor_force must have dims (time, sensor), got {da.dims}")
    available = [int(s) for s in da["sensor"].values]
    beads = tuple(available) if beads is None else tuple(int(b) for b in beads)
    missing = [b for b in beads if b not in available]
    if missing:
        raise InputError(f"beads {missing} are not in the data (it has {available})")
    if not beads:
        raise InputError("no beads to fit")
    da = da.sel(sensor=list(beads)).transpose("time", "sensor")
    return np.asarray(da["time"].values, float), beads, np.asarray(da.values, float)
