"""Paths the user names: an input that must be a readable file, an output that must be writable.

One place for the reasons (not found, a directory, no permission, a wrong extension), so that the
API (:func:`granwave.save`, :func:`granwave.open_result`, the readers) and the command line give
the same one-line :class:`~granwave.core.errors.InputError`, naming the path and the argument.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path

from granwave.core.errors import InputError

#: the extensions of a netCDF file (:func:`granwave.save` writes netCDF-4, an HDF5 file)
NETCDF_SUFFIXES = (".nc", ".nc4", ".netcdf", ".h5", ".hdf5")
#: the extensions of a figure (the formats matplotlib writes; the extension picks the format)
PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".svgz", ".eps", ".ps", ".jpg", ".jpeg", ".tif", ".tiff",
                 ".webp", ".pgf", ".raw", ".rgba")


def input_file(path, what: str) -> Path:
    """``path`` as a Path, raising unless it names an existing, readable file.

    ``what`` names the argument or flag in the message (``"open_result"``, ``"--data"``).
    """
    if not isinstance(path, (str, os.PathLike)):
        raise InputError(f"{what}: expected a file path, got {type(path).__name__}")
    p = Path(path)
    if not p.exists():
        raise InputError(f"{what} {p}: file not found")
    if p.is_dir():
        raise InputError(f"{what} {p}: is a directory, not a file")
    if not os.access(p, os.R_OK):
        raise InputError(f"{what} {p}: no permission to read it")
    return p


def output_file(path, what: str, *, suffixes: Iterable[str] = (), example: str = "run.nc") -> Path:
    """``path`` as a Path, raising unless a file can be written there (before any work is done).

    ``suffixes``: the extensions allowed (lower case, with the dot), empty for any; the message of
    a wrong one lists them, so that what is written is what the name says.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise InputError(f"{what}: expected a file path, got {type(path).__name__}")
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{what} {p} is a directory; give a file name (e.g. {p / example})")
    suffixes = tuple(suffixes)
    if suffixes and p.suffix.lower() not in suffixes:
        got = f"'{p.suffix}'" if p.suffix else "no extension"
        raise InputError(f"{what} {p}: {got}; the file is written as {_kind(suffixes)}: give a "
                         f"name ending in {_listed(suffixes)}")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.exists():
        raise InputError(f"{what} {p}: the folder {parent} does not exist; create it first")
    if not parent.is_dir():
        raise InputError(f"{what} {p}: {parent} is not a folder")
    target = p if p.exists() else parent
    if not os.access(target, os.W_OK):
        raise InputError(f"{what} {p}: no permission to write in {target}")
    return p


def _listed(suffixes: tuple[str, ...]) -> str:
    if len(suffixes) <= 3:
        return " or ".join(suffixes)
    return f"{', '.join(suffixes[:3])} (or {', '.join(suffixes[3:])})"


def _kind(suffixes: tuple[str, ...]) -> str:
    if ".nc" in suffixes:
        return "netCDF"
    if ".png" in suffixes:
        return "a figure (its format from the extension)"
    return "/".join(s.lstrip(".") for s in suffixes)


def distinct_outputs(outputs: Mapping[str, object], inputs: Mapping[str, object]) -> None:
    """Refuse an output that would overwrite an input (or another output), naming both.

    ``outputs`` and ``inputs`` map the flag or argument (``"--out"``, ``"run file"``) to its path
    (None: not given).
    """
    seen: dict[Path, str] = {}
    for name, path in inputs.items():
        if path is not None:
            seen.setdefault(_resolved(path), name)
    for name, path in outputs.items():
        if path is None:
            continue
        key = _resolved(path)
        if key in seen:
            raise InputError(f"{name} {path} is the same file as {seen[key]} ({key}): it would be "
                             "overwritten; give another path")
        seen[key] = name


def _resolved(path) -> Path:
    try:
        return Path(path).expanduser().resolve()
    except OSError:
        return Path(os.path.abspath(path))


__all__ = ["NETCDF_SUFFIXES", "PLOT_SUFFIXES", "distinct_outputs", "input_file", "output_file"]
