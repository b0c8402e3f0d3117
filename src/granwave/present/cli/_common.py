"""What every command shares: one-line errors, warnings on stderr, output paths checked first."""

from __future__ import annotations

import functools
import json
import os
import sys
import warnings
from pathlib import Path

import typer

from granwave.core.files import distinct_outputs, output_file
from granwave.core.serialize import jsonable  # noqa: F401  (the CLI's JSON output)

#: exit codes: 2 bad input, 3 a run that failed its checks
EXIT_INPUT, EXIT_SIMULATION = 2, 3

#: True in the command line's own process (set by :func:`granwave.present.cli.main`, which runs one
#: command and exits), False where the typer app runs inside another program (a test's CliRunner):
#: only the former may hide installed modules from itself (:func:`hide_dask`)
STANDALONE = False


def hide_dask() -> None:
    """Make dask absent for the rest of this command, which works on NumPy arrays only.

    xarray imports every installed duck-array library the first time it builds a variable, to
    learn that the data are not theirs, and asks again at every operation whether dask is
    installed (importing ``dask.base``); ``to_netcdf`` imports ``dask.distributed`` and pint
    imports ``dask.base`` when dask is installed. That is ~0.4-0.5 s (dask.array brings
    scipy.fft and scipy.sparse) of a ~1.4 s ``granwave simulate``. In the command line's own
    process (:data:`STANDALONE`), and when dask is not imported yet, ``sys.modules["dask"] =
    None`` makes it absent (xarray and pint without dask are supported set-ups); elsewhere
    nothing is done.
    """
    if STANDALONE and "dask" not in sys.modules:
        sys.modules["dask"] = None  # type: ignore[assignment]


def xarray_without_pint() -> None:
    """Let xarray probe its duck-array libraries now, pint absent for that moment (~0.1 s).

    xarray caches the answer (pint arrays cannot occur in a run: the data are NumPy arrays);
    pint stays importable for granwave's unit strings. Only in the command line's own process
    and when pint is not imported yet (a unit string parsed before); elsewhere nothing is done.
    """
    if not STANDALONE or "pint" in sys.modules:
        return
    sys.modules["pint"] = None  # type: ignore[assignment]
    try:
        import numpy as np
        import xarray as xr

        # a variable and an index: xarray probes (and caches) each duck-array library here
        xr.DataArray(np.zeros(1), dims="x", coords={"x": [0.0]}).to_numpy()
    finally:
        if sys.modules.get("pint", 0) is None:
            del sys.modules["pint"]


def numba_without_blas_probe() -> None:
    """Load numba's array functions without its probe of SciPy's BLAS (~0.15-0.25 s).

    numba's first compile or cache load imports ``numba.np.arraymath``, which imports
    ``scipy.linalg.cython_blas`` to learn whether ``np.correlate`` / ``np.convolve`` may use BLAS
    for their inner products: ``scipy.linalg`` then clones NumPy for its array-API layer (loading
    ``numpy.f2py``, ``numpy.ma``, ...). granwave's kernels call neither. In the command line's own
    process (:data:`STANDALONE`), and when neither is imported yet, ``numba.np.arraymath`` is
    imported with that module hidden (numba then uses its own loop for those inner products);
    it is visible again right after, so ``scipy.linalg`` and numba's ``np.dot`` work as ever.
    """
    if not STANDALONE or "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return
    sys.modules["scipy.linalg.cython_blas"] = None  # type: ignore[assignment]
    try:
        import numba.np.arraymath  # noqa: F401
    finally:
        if sys.modules.get("scipy.linalg.cython_blas", 0) is None:
            del sys.modules["scipy.linalg.cython_blas"]


#: the exit status of the command (recorded by :func:`granwave.present.cli.main`)
EXIT_STATUS: object = None
#: set by :func:`skip_teardown` once a command has written all it writes
_SKIP_TEARDOWN = False


def skip_teardown() -> None:
    """End this process without tearing the interpreter down, once it exits with status 0.

    Freeing ~1,300 modules (numba's and LLVM's objects among them) takes ~0.25 s of a ~1.3 s
    ``granwave simulate``. A command calls this after its last output; :func:`end_process` (the
    process's first exit handler, so the last to run: every other exit handler has run, every
    non-daemon thread has been joined) flushes stdout and stderr and calls ``os._exit(0)``. Only
    in the command line's own process (:data:`STANDALONE`); elsewhere nothing is done.
    """
    global _SKIP_TEARDOWN
    _SKIP_TEARDOWN = STANDALONE


def end_process() -> None:
    """Exit handler of :func:`granwave.present.cli.main`: see :func:`skip_teardown`."""
    if not _SKIP_TEARDOWN or EXIT_STATUS not in (None, 0):
        return
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):  # (a closed pipe: the ordinary shutdown reports it)
        return
    os._exit(0)


def fail(message: str, code: int = EXIT_INPUT) -> None:
    """Print ``error: MESSAGE`` (one line) on stderr and exit with ``code``."""
    typer.echo(f"error: {' '.join(str(message).split())}", err=True)
    raise typer.Exit(code)


def print_version(value: bool) -> None:
    """The callback of ``--version`` (of ``granwave`` and of ``granwave simulate``)."""
    if value:
        from granwave._version import __version__

        typer.echo(f"granwave {__version__}")
        raise typer.Exit()


#: ``--quiet`` of the running command: no warnings on stderr (results and JSON keep their figures)
QUIET = False


def warn(text: str) -> None:
    """Print ``warning: TEXT`` (one line) on stderr, unless the command runs ``--quiet``."""
    if not QUIET:
        typer.echo(f"warning: {' '.join(str(text).split())}", err=True)


def _show_warning(plasticity: list, message, category, filename, lineno, file=None, line=None) -> None:
    """``warnings.showwarning`` of a command: one line each; the plasticity warnings of its runs
    are kept for one line at the end (:func:`_say_plasticity`)."""
    from granwave.core.errors import PlasticityWarning

    if issubclass(category, PlasticityWarning):
        plasticity.append(message)
    else:
        warn(str(message))


def _say_plasticity(plasticity: list) -> None:
    """One line for every plasticity warning of the command: the worst run's, with their count."""
    if not plasticity or QUIET:
        return
    from granwave.model.yielding import LINE_LIMIT, yield_line

    with_summary = [w for w in plasticity if getattr(w, "summary", None)]
    if not with_summary:
        warn(str(plasticity[0]))
        return
    worst = max(with_summary, key=lambda w: w.summary["ratio"])
    warn(yield_line(worst.summary, runs=len(plasticity), limit=LINE_LIMIT - len("warning: ")))


def run_guarded(fn, *, quiet: bool = False):
    """Run ``fn()``; bad inputs and failed simulations become one line on stderr.

    Warnings are one line each on stderr (none with ``quiet``, the command's ``--quiet``); the
    plasticity warnings of all the command's runs are one line at its end, the worst run's
    (:func:`granwave.model.yielding.yield_line`).
    """
    from granwave.core.errors import GranwaveError, PlasticityWarning, SimulationError

    global QUIET
    QUIET = bool(quiet)
    plasticity: list = []
    with warnings.catch_warnings():
        warnings.showwarning = functools.partial(_show_warning, plasticity)
        warnings.simplefilter("always", PlasticityWarning)  # (every run counts; one line says it)
        try:
            try:
                return fn()
            finally:
                _say_plasticity(plasticity)
        except SimulationError as e:
            fail(str(e), EXIT_SIMULATION)
        except KeyError as e:  # str() of a KeyError quotes its message
            fail(str(e.args[0]) if e.args else str(e))
        except (GranwaveError, ValueError, TypeError) as e:
            fail(str(e))
        except MemoryError:
            fail("out of memory: reduce the problem (fewer beads, a longer output interval, a "
                 "shorter t_end or fewer sweep points)")
        except OSError as e:
            where = f" {e.filename}" if getattr(e, "filename", None) else ""
            fail(f"cannot write or read{where}: {e.strerror or e}")


#: the --quiet option of every command that can warn
QUIET_HELP = ("no warnings on stderr (the result's attributes and --json keep the figures, e.g. the "
              "yield check's)")


def check_output(path: Path, option: str, *, store: bool = False, suffixes: tuple[str, ...] = ()) -> None:
    """Refuse an output path that cannot be written, before any work is done.

    ``store``: the path is a folder store (Zarr): an existing folder must be one. ``suffixes``:
    the extensions allowed (what is written is what the name says).
    """
    path = Path(path)
    if store:
        if path.exists() and not path.is_dir():
            raise ValueError(f"{option} {path} is a file; give a new folder name for the store "
                             "(e.g. result.zarr)")
        if path.is_dir():
            return
    example = {"--plot": "fig.png", "--doc": "validation.md"}.get(option, "run.nc")
    output_file(path, option, suffixes=suffixes, example=example)


def check_distinct(outputs: dict, inputs: dict) -> None:
    """Refuse an output path that is an input's (or another output's), before any work is done."""
    distinct_outputs(outputs, inputs)


def check_folder(path: Path, option: str) -> None:
    """Refuse an output folder (created with its parents) that cannot be made or written."""
    path = Path(path)
    probe = path
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise ValueError(f"{option} {path}: {probe} is a file, not a folder; give another path")
    if not os.access(probe, os.W_OK):
        raise ValueError(f"{option} {path}: no permission to write in {probe}")


def readable(name: str, value) -> str:
    """A metric value for people: 4 significant digits with a unit prefix (``--json`` stays SI)."""
    from granwave.core.units import format_quantity
    from granwave.metrics import ALL_BEAD_METRICS, METRICS

    if value is None:  # (a chain-wide extreme needs every bead: not in the default record)
        return "not recorded (--record all)" if name in ALL_BEAD_METRICS else "absent"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    base = name.split()[-1] if name.split() else name  # ("mean psw_tof_s": psw_tof_s's unit)
    m = METRICS.get(base)
    if base in ("steps", "sensor") or isinstance(value, int):
        return f"{value:,}" if isinstance(value, int) else str(value)
    unit = m.unit if m is not None else unit_of(base)
    if unit not in ("", "1"):
        return format_quantity(float(value), unit)
    return f"{value:.4g}"


#: the units of keys that do not end in theirs
_KEY_UNITS = {"chain_stiffness": "N/m^1.5", "wall_stiffness": "N/m^1.5"}
#: a key's unit from its suffix (granwave's keys end in their SI unit), the longer suffixes first
_SUFFIX_UNITS = (("_kg_per_m3", "kg/m^3"), ("_kg_per_s", "kg/s"), ("_m_per_s", "m/s"), ("_m_s", "m/s"),
                 ("_N2_s", "N^2 s"), ("_pa", "Pa"), ("_Pa", "Pa"), ("_kg", "kg"), ("_N", "N"), ("_V", "V"),
                 ("_J", "J"), ("_Hz", "Hz"), ("_hz", "Hz"), ("_s", "s"), ("_m", "m"))


def unit_of(name: str) -> str:
    """The SI unit a key names (``psw_tof_s``: s, ``critical_modulus_pa``: Pa; ``"1"``: none)."""
    if name in _KEY_UNITS:
        return _KEY_UNITS[name]
    return next((unit for suffix, unit in _SUFFIX_UNITS if name.endswith(suffix)), "1")


def echo_mapping(data: dict, as_json: bool) -> None:
    """Print a mapping as JSON (SI) or as readable ``name value`` lines (each metric in its unit,
    :data:`granwave.metrics.METRICS`: a velocity sensor's ``psw_peak_m_per_s`` in m/s)."""
    if as_json:
        typer.echo(json.dumps(jsonable(data)))
        return

    def line(k, v, width):
        return f"{k:{width}s} {readable(k, v)}"

    for k, v in data.items():
        if isinstance(v, dict):
            typer.echo(f"{k}:")
            for k2, v2 in v.items():
                if isinstance(v2, dict):
                    typer.echo(f"  {k2}:")
                    for k3, v3 in v2.items():
                        typer.echo(f"    {line(k3, v3, 24)}")
                else:
                    typer.echo(f"  {line(k2, v2, 26)}")
            continue
        typer.echo(line(k, v, 28))


__all__ = ["EXIT_INPUT", "EXIT_SIMULATION", "QUIET", "QUIET_HELP", "STANDALONE", "check_distinct", "check_folder",
           "check_output", "echo_mapping", "end_process", "fail", "hide_dask", "jsonable", "numba_without_blas_probe",
           "print_version", "readable", "run_guarded", "skip_teardown", "unit_of", "warn", "xarray_without_pint"]
