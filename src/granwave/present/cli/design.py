"""``granwave design``: rank candidate set-ups by the expected posterior sd of a specimen's unknowns."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from granwave.core.files import PLOT_SUFFIXES
from granwave.present.cli._common import QUIET_HELP, check_distinct, check_output, echo_mapping, run_guarded, warn


def design(
    design_file: Annotated[Path, typer.Argument(
        help="design file (TOML): [base] the known set-up, [unknowns] the specimen prior (as a fit file's), "
             "[candidates] axes KEY = [VALUE, ...] (run-table keys, strikes), optional [noise], [design], "
             "[materials.NAME]", show_default=False)],
    as_json: Annotated[bool, typer.Option("--json", help="print the result as JSON (SI)")] = False,
    plot: Annotated[Path | None, typer.Option(
        help="write a bar chart of the expected sd per candidate to this image (the format from its suffix)")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help=QUIET_HELP)] = False,
) -> None:
    """Rank candidate set-ups (beads, chain, sensor, striker, strikes) by what they would tell.

    For each candidate, the expected posterior sd of every unknown: the Fisher information of the
    fit's features (their Jacobian by central differences, all candidates' runs in one batch), the
    per-strike noise the fit's likelihood sees (speed scatter and detection error, over the number
    of strikes, widened as the fit's Student-t widens it), plus the prior's own information,
    averaged over Gauss-Legendre points of the prior. Best first.
    """

    def go():
        from granwave.study.design import DesignSpec, evaluate, plot_design, summary_lines

        if plot is not None:
            check_distinct({"--plot": plot}, {"the design file": design_file})
            check_output(plot, "--plot", suffixes=PLOT_SUFFIXES)
        spec = DesignSpec.from_toml(design_file)
        summary = evaluate(spec)
        if as_json:
            echo_mapping(summary, True)
        else:
            for line in summary_lines(summary):
                typer.echo(line)
        for w in summary["warnings"]:
            warn(w)
        if plot is not None:
            plot_design(summary, plot)
            if not as_json:
                typer.echo(f"wrote {plot}")

    run_guarded(go, quiet=quiet)


def register(app: typer.Typer) -> None:
    app.command("design")(design)


__all__ = ["register"]
