"""``granwave fit``: the posterior of a medium's (and the set-up's) unknowns from measured strikes."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from granwave.core.files import NETCDF_SUFFIXES, PLOT_SUFFIXES
from granwave.present.cli._common import (
    QUIET_HELP,
    check_distinct,
    check_output,
    echo_mapping,
    fail,
    hide_dask,
    numba_without_blas_probe,
    run_guarded,
    skip_teardown,
    warn,
    xarray_without_pint,
)


def _interval_line(path: str, row: dict, level: float) -> str:
    from granwave.core.units import format_quantity

    def q(v) -> str:
        if v is None:
            return "absent"
        return format_quantity(float(v), row["unit"]) if row["unit"] not in ("", "1") else f"{v:.4g}"

    return (f"{path:28s} {q(row['median'])}  [{q(row['low'])}, {q(row['high'])}] "
            f"({100 * level:g} %), best {q(row['map'])}")


def fit(
    fit_file: Annotated[Path, typer.Argument(
        help="fit file (TOML): [base] the known set-up, [unknowns] PATH = { range, prior }, [data] file "
             "(traces or a features table), optional [materials.NAME] and [sampler]", show_default=False)],
    as_json: Annotated[bool, typer.Option("--json", help="print the result as JSON (SI)")] = False,
    out: Annotated[Path | None, typer.Option(
        help="write the samples, the observed features and the fit file to this netCDF file; with --each "
             "the Zarr store of the map or series (e.g. map.zarr)")] = None,
    plot: Annotated[Path | None, typer.Option(
        help="write the corner plot of the posterior and the measured vs predicted features to this image "
             "(the format from its suffix: .png, .pdf, .svg)")] = None,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="no progress bar")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help=QUIET_HELP)] = False,
    exact: Annotated[bool, typer.Option(
        "--exact", help="sample the exact model with emcee (every likelihood a forward run) instead of the "
                        "fast fit on the cached emulator")] = False,
    each: Annotated[Path | None, typer.Option(
        "--each", help="fit every data set of this index (CSV: a file column, relative to the index, and "
                       "position columns x, y (m, or \"12mm\") or a time column (s, or ISO date-times)) into "
                       "the --out Zarr store: a scan map or a monitoring series; resumable",
        show_default=False)] = None,
    scheduler: Annotated[str | None, typer.Option(
        help="with --each: where the data sets are fitted, one task each: local (worker processes, the "
             "default), dask (a local Dask cluster) or a scheduler address tcp://HOST:PORT")] = None,
    workers: Annotated[int | None, typer.Option(
        help="with --each: local worker processes or LocalCluster workers (default: all cores)")] = None,
    overwrite: Annotated[bool, typer.Option(
        "--overwrite", help="with --each: delete an existing --out store first (else it is resumed)")] = False,
) -> None:
    """Infer the unknowns of a run from measured wave features.

    By default (1-3 unknowns) the fast fit: the posterior on a grid of an emulator of the features
    over the prior box (built once per set-up and prior box, seconds, and cached; its error added
    to the likelihood), checked by exact runs at the posterior; where the emulator cannot answer
    honestly the exact fit runs instead, with a warning saying why. --exact: emcee's ensemble MCMC
    on the exact model.

    The likelihood is in the features (mean over the strikes; their standard error, the detection
    error and an optional discrepancy as the uncertainty; see granwave.study.inverse.mcmc); each half of
    a step's walkers (emcee updates the ensemble in halves) runs as one batch of the compiled
    kernels. Prints the posterior median, the 95 % interval and the best point of every unknown,
    the observed and predicted features, the autocorrelation time and the warnings (a chain too
    short, a posterior like its prior, features the model cannot reach).
    --plot draws the pairwise posterior (corner plot) beside the features of every strike, their
    mean and the model's.

    --each INDEX.csv --out MAP.zarr: one fit per data set of the index (the emulator built once and
    reused by all), their medians, 95 % intervals and diagnostics written to one Zarr store over
    (y, x) or time; a rerun resumes an interrupted one. --plot then draws the map of the median
    beside the map of the interval width (failed points marked), or the series with its band.
    """
    if each is None:
        for name, given in (("--scheduler", scheduler is not None), ("--workers", workers is not None),
                            ("--overwrite", overwrite)):
            if given:
                fail(f"{name} goes with --each INDEX.csv (a scan or a series)")
    else:
        if out is None:
            fail("--each needs --out MAP.zarr (the store of the map or series)")
        if workers is not None and workers < 1:
            fail(f"--workers must be an integer >= 1, got {workers}")
        _each(fit_file, each, out, plot, as_json, no_progress, quiet, exact, scheduler, workers, overwrite)
        return

    def go():
        if _local(fit_file):  # (the command line's own process only, before xarray is imported: ~0.3-0.5 s)
            hide_dask()
            if exact or out is not None or plot is not None:
                xarray_without_pint()
            else:  # (xarray may not be imported at all: only where a traces file is read)
                from granwave.core.lazy import before_first_import

                before_first_import("xarray", xarray_without_pint)
        numba_without_blas_probe()  # (the command line's own process only: ~0.15-0.25 s)
        from granwave.study.inverse import FitSpec
        from granwave.study.inverse import fit as run_fit
        from granwave.study.inverse.cache import cache_dir

        check_distinct({"--out": out, "--plot": plot}, {"the fit file": fit_file})
        if out is not None or plot is not None:  # (nor onto the traces it reads: before any is)
            check_distinct({"--out": out, "--plot": plot}, {
                f"the fit's data file ({key})": p for key, p in FitSpec.data_files(fit_file).items()})
        if out is not None:
            check_output(out, "--out", suffixes=NETCDF_SUFFIXES)
        if plot is not None:
            check_output(plot, "--plot", suffixes=PLOT_SUFFIXES)
        spec = FitSpec.from_toml(fit_file, features_cache=cache_dir())  # (a traces file read once)
        if exact:
            result = run_fit(spec, progress=not no_progress)
        else:
            from granwave.study.inverse.emulator import fast_fit

            result = fast_fit(spec, progress=not no_progress, log=lambda line: typer.echo(line, err=True))
        summary = result.summary
        if out is not None:
            result.to_netcdf(out)
        if as_json:
            echo_mapping(summary, True)
        else:
            for path, row in summary["unknowns"].items():
                role = "" if row.get("role", "specimen") == "specimen" else f"  ({row['role']})"
                typer.echo(_interval_line(path, row, summary["level"]) + role)
            for path, row in summary.get("derived", {}).items():
                nu = "nu unknown" if row.get("poisson_ratio") is None else f"nu = {row['poisson_ratio']:g}"
                typer.echo(_interval_line(path, row, summary["level"]) + f"  (E / (1 - nu^2), {nu})")
            sets = {"observed": summary["features"]["observed"],
                    "predicted": summary["features"]["predicted"]}
            for ref in summary.get("references", []):
                sets[f"{ref['name']} (reference) observed"] = ref["observed"]
                sets[f"{ref['name']} (reference) predicted"] = ref["predicted"]
            echo_mapping({**sets,
                          "autocorr_time": summary["autocorr_time"],
                          "effective_samples": summary["effective_samples"],
                          "evaluations": summary["evaluations"], "wall_time_s": summary["wall_time_s"]}, False)
            if out is not None:
                typer.echo(f"wrote {out}")
        for w in summary["warnings"]:  # (kept in the summary, --json and --out)
            warn(w)
        if plot is not None:  # (last: the result is printed and kept even if the plot failed)
            from granwave.plotting import plot_fit

            plot_fit(result, plot)
            if not as_json:
                typer.echo(f"wrote {plot}")
        skip_teardown()  # (everything is written; the command line's own process only: ~0.25 s)

    run_guarded(go, quiet=quiet)


def _local(fit_file: Path) -> bool:
    """Whether the fit file's exact fit (``--exact``, or the fast fit's fallback) runs on this
    process's cores (``[sampler] executor`` absent or "local"): then dask is not needed."""
    import tomllib

    try:
        sampler = tomllib.loads(Path(fit_file).read_text(encoding="utf-8")).get("sampler", {})
    except Exception:  # (FitSpec.from_toml reports a bad file, in its words)
        return False
    return not isinstance(sampler, dict) or sampler.get("executor", "local") in (None, "local")


def _each(fit_file: Path, index: Path, out: Path, plot: Path | None, as_json: bool, no_progress: bool, quiet: bool,
          exact: bool, scheduler: str | None, workers: int | None, overwrite: bool) -> None:
    """``granwave fit FIT.toml --each INDEX.csv --out MAP.zarr``."""

    def go():
        import signal
        import sys

        from granwave.study.inverse.scan import fit_each, scan_summary

        check_output(out, "--out", store=True)
        if out.suffix.lower() != ".zarr":
            raise ValueError(f"--out {out}: with --each the output is a Zarr store; name it *.zarr (e.g. map.zarr)")
        check_distinct({"--out": out, "--plot": plot}, {"the fit file": fit_file, "the index": index})
        if plot is not None:
            check_output(plot, "--plot", suffixes=PLOT_SUFFIXES)

        def stop(signum, frame):
            raise KeyboardInterrupt

        signal.signal(signal.SIGTERM, stop)
        try:
            ds = fit_each(fit_file, index, out, exact=exact, scheduler=scheduler or "local", workers=workers,
                          progress=not no_progress, overwrite=overwrite,
                          log=lambda line: typer.echo(line, err=True))
        except KeyboardInterrupt:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            sys.stderr.write(f"interrupted: the finished data sets are kept in {out}; run the same command "
                             "again to fit the rest\n")
            raise typer.Exit(130) from None
        summary = scan_summary(ds)
        if as_json:
            echo_mapping({**summary, "store": str(out)}, True)
        else:
            typer.echo(f"wrote {out}: {summary['points']} data sets ({summary['failed']} failed; "
                       + ", ".join(f"{m}: {n}" for m, n in summary["methods"].items()) + "), dims "
                       + ", ".join(f"{d}={n}" for d, n in summary["dims"].items()))
        if summary["failed"]:
            warn(f"{summary['failed']} data set(s) failed; first: {summary['first_error']}")
        if plot is not None:
            from granwave.study.inverse.scan_plot import plot_scan

            plot_scan(ds, plot)
            if not as_json:
                typer.echo(f"wrote {plot}")

    run_guarded(go, quiet=quiet)


def register(app: typer.Typer) -> None:
    app.command("fit")(fit)


__all__ = ["register"]

