"""Result datasets: units and long names in the attributes, provenance, netCDF round trip."""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np

from granwave._version import __version__
from granwave.core.errors import InputError
from granwave.core.files import NETCDF_SUFFIXES, input_file, output_file
from granwave.core.lazy import lazy_module

xr = lazy_module("xarray")  # (lazy: xarray with pandas costs ~0.4 s at import; a fit may build no Dataset)

CITATION = (
    "J. Yang, C. Silvestro, D. Khatri, L. De Nardo and C. Daraio, Interaction of highly nonlinear "
    "solitary waves with linear elastic media, Phys. Rev. E 83, 046606 (2011)"
)

ENERGY_NAMES = (
    ("energy_kinetic", "kinetic energy of the striker and beads"),
    ("energy_contact", "Hertz potential energy of all contacts"),
    ("energy_gravity", "potential energy of gravity and the precompression force"),
    ("energy_medium", "energy in the medium (work done on it)"),
    ("energy_dissipated_chain", "energy dissipated by the chain dashpots"),
    ("energy_dissipated_wall", "energy dissipated by the dashpot at the medium"),
)


def _var(dims, data, units: str, long_name: str) -> xr.Variable:
    return xr.Variable(dims, data, attrs={"units": units, "long_name": long_name})


def build_dataset(
    *,
    t: np.ndarray,
    bodies: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    contacts: np.ndarray,
    f: np.ndarray,
    sensors: tuple[int, ...],
    top: np.ndarray,
    energies: np.ndarray | None,
    config: dict,
    run_attrs: dict,
    u_rest: np.ndarray | None = None,
    top_rest: float = 0.0,
    initial_overlap: np.ndarray | None = None,
) -> xr.Dataset:
    """Assemble the Dataset of one run (see :func:`granwave.simulate` for the variables; no
    energy variables where ``energies`` is None: a run that records only its sensors).

    ``u`` and ``top`` are the kernels' coordinates (from the touching state: every contact at
    zero overlap, the medium unloaded); ``u_rest`` (per recorded body) and ``top_rest`` are their
    values at t = 0, which the Dataset's displacements are measured from (the rest position of
    Eq. 1, what the paper's Fig. 5 plots), and ``initial_overlap`` (per recorded contact) the
    overlaps at t = 0 that make the overlap ``u_(k-1) - u_k + initial_overlap`` again.
    """
    if u_rest is not None:
        # (column by column: 2x faster than a broadcast over a few columns, 7 against 14 us)
        shifted = np.empty(u.shape)
        for c, x in enumerate(np.asarray(u_rest, dtype=float).tolist()):
            np.subtract(u[:, c], x, out=shifted[:, c])
        u = shifted
    if top_rest:
        top = top.copy()
        top[:, 0] -= top_rest
    d0 = np.zeros(len(contacts)) if initial_overlap is None else np.asarray(initial_overlap,
                                                                            dtype=float)
    cidx = {int(c): i for i, c in enumerate(contacts)}
    sensor_force = np.stack(
        [0.5 * (f[:, cidx[k]] + f[:, cidx[k + 1]]) for k in sensors], axis=1
    ) if sensors else np.zeros((t.size, 0))
    data = {
        "displacement": _var(("time", "bead"), u, "m",
                             "bead displacement from rest (its position at t = 0), + toward the "
                             "medium (down)"),
        "velocity": _var(("time", "bead"), v, "m/s", "bead velocity"),
        "contact_force": _var(
            ("time", "contact"), f, "N", "contact force (compression > 0); contact k is above bead k"
        ),
        "sensor_force": _var(
            ("time", "sensor"), sensor_force, "N",
            "sensor force: mean of the two contact forces on the bead",
        ),
        # the force kind's sensor_signal is sensor_force itself (granwave.results.sensors.attach replaces
        # it for other kinds); given here, it costs no merge of a Dataset after the fact
        "sensor_signal": xr.Variable(
            ("time", "sensor"), sensor_force.copy(),
            attrs={"units": "N", "long_name": "sensor force: mean of the two contact forces on "
                                              "the bead", "sensor_kind": "force"}),
        "medium_displacement": _var(("time",), top[:, 0], "m",
                                    "displacement of the medium top from rest (t = 0), + down "
                                    "as the beads'"),
        "medium_force": _var(("time",), top[:, 1], "N", "force of the last bead on the medium"),
        "initial_overlap": _var(("contact",), d0, "m",
                                "overlap of the contact at t = 0 (the static overlap of a settled "
                                "chain; 0 from a touching start): overlap = u_(k-1) - u_k + this"),
    }
    if energies is not None:
        for (name, long_name), col in zip(ENERGY_NAMES, energies.T, strict=True):
            data[name] = _var(("time",), col, "J", long_name)
        data["energy_total"] = _var(
            ("time",), energies.sum(axis=1), "J", "sum of all energies (conserved)"
        )
    coords = {
        "time": _var(("time",), t, "s", "time since the striker impact"),
        "bead": _var(("bead",), bodies, "1", "bead index (0 = striker, 1 = struck end)"),
        "contact": _var(("contact",), contacts, "1", "contact index (k: between beads k-1 and k)"),
        "sensor": _var(("sensor",), np.array(sensors, dtype=np.int64), "1", "instrumented bead"),
    }
    attrs = {
        "title": "granwave discrete particle simulation",
        "granwave_version": __version__,
        "citation": CITATION,
        "config": json.dumps(config, sort_keys=True),
        "Conventions": "CF-1.8",
    }
    attrs.update(run_attrs)
    return assemble_dataset(data, coords, attrs)


def assemble_dataset(data: dict[str, xr.Variable], coords: dict[str, xr.Variable],
                     attrs: dict) -> xr.Dataset:
    """``xr.Dataset(data, coords, attrs)`` for variables already consistent: every coordinate
    1-D along the dimension of its name, every variable's dimensions among them, sizes agreeing.

    xarray's constructor infers, checks and aligns what is given (0.5 ms for a paper-sized run,
    a quarter of a whole :func:`granwave.simulate` call); here the coordinates' indexes and
    variables are made as that constructor makes them and handed to ``Dataset._construct_direct``,
    its own internal assembly (60 us). ``tests/test_results_cli.py`` checks that the two agree
    (``xr.testing.assert_identical``); an xarray without that method gets the constructor.
    """
    indexes = {k: _own_index(k, v.values) for k, v in coords.items()}
    construct = getattr(xr.Dataset, "_construct_direct", None)
    if construct is None or not FAST_DATASET:
        return xr.Dataset(data, coords=xr.Coordinates(coords, indexes=indexes), attrs=attrs)
    variables: dict = {}
    for k, v in coords.items():
        variables.update(indexes[k].create_variables({k: v}))
    dims = {k: v.size for k, v in coords.items()}
    for k, v in data.items():
        for d, n in zip(v.dims, v.shape, strict=True):
            if dims.setdefault(d, n) != n:
                raise ValueError(f"{k}: dimension {d} has size {n}, elsewhere {dims[d]}")
        variables[k] = v
    return construct(variables, set(coords), dims=dims, attrs=attrs, indexes=indexes)


#: coordinates up to this many values get their pandas index from :func:`_index`'s cache
CACHED_INDEX_SIZE = 100_000


def _own_index(name: str, values: np.ndarray):
    """A dataset's own index of a coordinate: a new pandas index object (its own name and
    attributes) over the cached, read-only values of :func:`_index` (runs of a study share their
    time and bead axes: making the pandas index is most of its cost), 10 us instead of 25."""
    if values.size > CACHED_INDEX_SIZE:
        return xr.indexes.PandasIndex(values, name)
    shared = _index(name, values.dtype.str, values.tobytes())
    return xr.indexes.PandasIndex(shared.index.copy(deep=False), name)


@functools.lru_cache(maxsize=64)
def _index(name: str, dtype: str, data: bytes):
    return xr.indexes.PandasIndex(np.frombuffer(data, dtype=dtype), name)


#: build result datasets through xarray's internal assembly (:func:`assemble_dataset`); False:
#: through its public constructor (the tests compare the two)
FAST_DATASET = True


def run_config(ds: xr.Dataset) -> dict:
    """The full configuration a result was made with."""
    return json.loads(ds.attrs["config"])


#: the first bytes of an HDF5 file: netCDF-4, as :func:`save` writes results
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def check_result(result, where: str) -> xr.Dataset:
    """``result`` if it is a granwave result (a Dataset with a ``bead`` coordinate), else an
    :class:`~granwave.core.errors.InputError` naming ``where`` (the function or argument)."""
    if not isinstance(result, xr.Dataset) or "bead" not in result.coords:
        got = (type(result).__name__ if not isinstance(result, xr.Dataset)
               else "a Dataset without a bead coordinate")
        raise InputError(f"{where} needs a granwave result (a Dataset from granwave.simulate or "
                         f"granwave.open_result), got {got}")
    return result


def save(ds: xr.Dataset, path: str | Path) -> Path:
    """Write a result to netCDF (h5netcdf engine); ``path`` must end in ``.nc`` (or ``.nc4``,
    ``.h5``): the file is netCDF whatever its name, so the name must say so."""
    if not isinstance(ds, xr.Dataset):
        raise InputError(f"save: ds must be an xarray Dataset (a granwave result), got "
                         f"{type(ds).__name__}")
    if isinstance(path, (str, Path)) and not Path(path).parent.exists():
        try:  # (as before: the folders of a new path are made)
            Path(path).parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise InputError(f"save: cannot create the folder {Path(path).parent} "
                             f"({e.strerror or e})") from None
    path = output_file(path, "save: path", suffixes=NETCDF_SUFFIXES)
    clean = ds.copy()
    clean.attrs = {k: (int(v) if isinstance(v, (bool, np.bool_)) else v) for k, v in ds.attrs.items()}
    try:
        clean.to_netcdf(path, engine="h5netcdf")
    except OSError as e:
        raise InputError(f"save: cannot write {path} ({e.strerror or e})") from None
    return path


def open_result(path: str | Path) -> xr.Dataset:
    """Read a result written by :func:`save` (loaded into memory, file closed).

    A missing file, a directory, a file that is not netCDF (a CSV, garbage) and a netCDF file
    that granwave did not write are refused with an :class:`~granwave.core.errors.InputError`
    naming the path and the reason.
    """
    path = input_file(path, "open_result")
    with path.open("rb") as fh:
        head = fh.read(len(_HDF5_SIGNATURE))
    if head != _HDF5_SIGNATURE:
        kind = "a text file" if _is_text(head) else "not a netCDF-4/HDF5 file"
        raise InputError(f"open_result {path}: {kind}, not a granwave result (written by "
                         "granwave.save or simulate --out); a measured CSV opens with "
                         "granwave analyze or calibration.read_force_csv")
    try:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            ds = ds.load()
    except (OSError, ValueError) as e:
        raise InputError(f"open_result {path}: cannot read it as netCDF "
                         f"({' '.join(str(e).split())})") from None
    if "granwave_version" not in ds.attrs:
        raise InputError(f"open_result {path}: a netCDF file that granwave did not write (no "
                         "granwave_version attribute); expected a result of "
                         "granwave.save or simulate --out")
    return ds


def _is_text(head: bytes) -> bool:
    try:
        head.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return b"\x00" not in head
