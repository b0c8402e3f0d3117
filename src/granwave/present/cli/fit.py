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
    hide_dask,
    run_guarded,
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
        help="write the samples, the observed features and the fit file to this netCDF file")] = None,
    plot: Annotated[Path | None, typer.Option(
        help="write the corner plot of the posterior and the measured vs predicted features to this image "
             "(the format from its suffix: .png, .pdf, .svg)")] = None,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="no progress bar")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help=QUIET_HELP)] = False,
    exact: Annotated[bool, typer.Option(
        "--exact", help="sample the exact model with emcee (every likelihood a forward run) instead of the "
                        "fast fit on the cached emulator")] = False,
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
    """

    def go():
        if _local(fit_file):  # (the command line's own process only, before xarray is imported: ~0.3-0.5 s)
            hide_dask()
            xarray_without_pint()
        from granwave.study.inverse import FitSpec
        from granwave.study.inverse import fit as run_fit

        check_distinct({"--out": out, "--plot": plot}, {"the fit file": fit_file})
        if out is not None or plot is not None:  # (nor onto the traces it reads: before any is)
            check_distinct({"--out": out, "--plot": plot}, {
                f"the fit's data file ({key})": p for key, p in FitSpec.data_files(fit_file).items()})
        if out is not None:
            check_output(out, "--out", suffixes=NETCDF_SUFFIXES)
        if plot is not None:
            check_output(plot, "--plot", suffixes=PLOT_SUFFIXES)
        spec = FitSpec.from_toml(fit_file)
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


def register(app: typer.Typer) -> None:
    app.command("fit")(fit)


__all__ = ["register"]

