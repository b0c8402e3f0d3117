"""Command line of sweeps: ``granwave sweep`` and ``granwave sweep-export`` (see docs/sweeps.md)."""

from __future__ import annotations

import signal
import sys
from pathlib import Path
from typing import Annotated

import typer


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def sweep(
    spec: Annotated[Path, typer.Argument(help="sweep file (TOML), see docs/sweeps.md")],
    out: Annotated[Path, typer.Option(help="Zarr store to write (resumed if it exists)")],
    netcdf: Annotated[Path | None, typer.Option(help="also export the result to netCDF")] = None,
    plot: Annotated[Path | None, typer.Option(help="draw the sweep's figure (PNG/PDF)")] = None,
    dask: Annotated[bool, typer.Option("--dask", help="run on an embedded Dask LocalCluster")] = False,
    scheduler: Annotated[str | None, typer.Option(
        help="run on an existing Dask cluster, e.g. tcp://HOST:8786")] = None,
    workers: Annotated[int | None, typer.Option(
        help="local worker processes or LocalCluster workers (default: all cores)")] = None,
    batch_size: Annotated[int | None, typer.Option(
        help="points per batch / store chunk (default: ~4 per worker, 256..2048)")] = None,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="delete an existing store")] = False,
    retry_failed: Annotated[bool, typer.Option(
        "--retry-failed", help="recompute the points recorded as failed")] = False,
    progress: Annotated[bool, typer.Option("--progress/--no-progress")] = True,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="no warnings on stderr (the store keeps each "
                                                              "point's warnings)")] = False,
) -> None:
    """Run a parameter sweep (resumable: run the same command again to finish it)."""
    from granwave.core.files import NETCDF_SUFFIXES, PLOT_SUFFIXES
    from granwave.present.cli._common import check_distinct, check_output, fail, run_guarded

    if dask and scheduler:
        fail("give --dask or --scheduler, not both")
    for name, value in (("--workers", workers), ("--batch-size", batch_size)):
        if value is not None and value < 1:
            fail(f"{name} must be an integer >= 1, got {value}")
    executor = scheduler or ("dask" if dask else "local")

    def go():
        from granwave.study.sweep import load_spec, open_sweep, to_netcdf
        from granwave.study.sweep.run import sweep_progress

        check_output(out, "--out", store=True)
        check_distinct({"--out": out, "--netcdf": netcdf, "--plot": plot}, {"the sweep file": spec})
        for name, path, suffixes in (("--netcdf", netcdf, NETCDF_SUFFIXES), ("--plot", plot, PLOT_SUFFIXES)):
            if path is not None:
                check_output(path, name, suffixes=suffixes)
        s = load_spec(spec)
        state = None if overwrite else sweep_progress(s, out)  # (another sweep: refused here)
        if state is not None and state[0] == s.n_points and not (retry_failed and state[1]):
            _say_complete(out, s.n_points, 0 if retry_failed else state[1])
            ds = open_sweep(out)
        else:
            ds = _run_interruptible(s, out, executor=executor, workers=workers,
                                    batch_size=batch_size, progress=progress,
                                    overwrite=overwrite, retry_failed=retry_failed)
            n_failed = int(ds.failed.sum())
            typer.echo(f"wrote {out}: {s.n_points} points ({n_failed} failed), dims "
                       + ", ".join(f"{d}={n}" for d, n in ds.sizes.items()))
            if n_failed:
                first = next(e for e in ds.error.values.ravel() if str(e))
                typer.echo(f"first failure: {first}", err=True)
        if netcdf is not None:
            to_netcdf(out, netcdf)
            typer.echo(f"wrote {netcdf}")
        if plot is not None:
            from granwave.study.sweep.plot import plot_sweep

            plot_sweep(ds, plot)
            typer.echo(f"wrote {plot}")

    run_guarded(go, quiet=quiet)


def _say_complete(out: Path, n_points: int, n_failed: int) -> None:
    """The message of a rerun of a finished sweep (nothing computed, no worker started)."""
    msg = f"{out}: all {n_points} points are already done (nothing to compute)"
    if n_failed:
        msg += (f"; --retry-failed recomputes the {n_failed} failed "
                + ("one" if n_failed == 1 else "ones"))
    typer.echo(msg)


def _run_interruptible(s, out: Path, **kw):
    """``run_sweep``; Ctrl-C or SIGTERM (e.g. a batch system's time limit) stops it, keeps the
    finished batches, says how many points are done and exits 130."""
    from granwave.study.sweep import open_sweep, run_sweep

    signal.signal(signal.SIGTERM, _interrupt)
    try:
        return run_sweep(s, out, **kw)
    except KeyboardInterrupt:
        # no second interrupt while we report; say it before anything else can fail
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        sys.stderr.write(f"interrupted: finished points are kept in {out}; run the same "
                         "command again to compute the rest\n")
        sys.stderr.flush()
        try:
            n = int(open_sweep(out).done.sum())
            sys.stderr.write(f"{n} of {s.n_points} points are done\n")
            sys.stderr.flush()
        except Exception:
            pass
        raise typer.Exit(130) from None


def sweep_export(
    store: Annotated[Path, typer.Argument(help="sweep Zarr store")],
    netcdf: Annotated[Path | None, typer.Argument(help="netCDF file to write")] = None,
    plot: Annotated[Path | None, typer.Option(help="draw the sweep's figure (PNG/PDF)")] = None,
) -> None:
    """Export a sweep store to netCDF and/or draw its figure."""
    from granwave.core.files import NETCDF_SUFFIXES, PLOT_SUFFIXES
    from granwave.present.cli._common import check_distinct, check_output, fail, run_guarded

    if netcdf is None and plot is None:
        fail("give a netCDF path and/or --plot")
    if not store.exists():
        fail(f"{store}: no such store")

    def go():
        from granwave.study.sweep import open_sweep, to_netcdf

        check_distinct({"NETCDF": netcdf, "--plot": plot}, {"the store": store})
        for name, path, suffixes in (("NETCDF", netcdf, NETCDF_SUFFIXES), ("--plot", plot, PLOT_SUFFIXES)):
            if path is not None:
                check_output(path, name, suffixes=suffixes)
        if not store.is_dir() or not (store / "zarr.json").exists() and not (
                store / ".zgroup").exists():
            raise ValueError(f"{store} is not a sweep store (a Zarr folder written by granwave "
                             "sweep --out)")

        if netcdf is not None:
            to_netcdf(store, netcdf)
            typer.echo(f"wrote {netcdf}")
        if plot is not None:
            from granwave.study.sweep.plot import plot_sweep

            plot_sweep(open_sweep(store), plot)
            typer.echo(f"wrote {plot}")

    run_guarded(go)


def register(app: typer.Typer) -> None:
    """Add ``sweep`` and ``sweep-export`` to the granwave command line."""
    app.command("sweep")(sweep)
    app.command("sweep-export")(sweep_export)
