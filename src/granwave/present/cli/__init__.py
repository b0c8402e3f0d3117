"""Command line: a thin shell over the public API (``granwave --help``).

One module per group of commands: :mod:`.simulate` (simulate, theory, materials, warmup),
:mod:`.sweep` (sweep, sweep-export), :mod:`.reproduce` (reproduce, calibrate), :mod:`.analyze`
(measured strikes), :mod:`.fit` (the Bayesian fit of the medium), :mod:`.design` (set-ups ranked
by expected information); :mod:`._common`
holds the error handling they share. Errors are one line on stderr with a non-zero exit code.
"""

from __future__ import annotations

from typing import Annotated

import typer

from granwave.present.cli._common import print_version

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="granwave: highly nonlinear solitary waves in granular chains meeting linear elastic "
         "media (Yang et al., Phys. Rev. E 83, 046606, 2011). SI units; unit suffixes work.",
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)


@app.callback()
def _main(
    version: Annotated[bool, typer.Option(
        "--version", callback=print_version, is_eager=True, help="print the version and exit")] = False,
) -> None:
    """granwave: solitary waves in granular chains meeting linear elastic media."""


def _register() -> None:
    from granwave.present.cli import analyze, design, explore, fit, reproduce, simulate, sweep

    simulate.register(app)
    sweep.register(app)
    reproduce.register(app)
    analyze.register(app)
    fit.register(app)
    design.register(app)
    explore.register(app)


_register()


def main() -> None:
    """The ``granwave`` command: this process runs one command and exits."""
    import atexit

    from granwave.present.cli import _common

    _common.STANDALONE = True
    atexit.register(_common.end_process)  # (the first exit handler runs last)
    try:
        app()
    except SystemExit as e:
        _common.EXIT_STATUS = e.code
        raise
    _common.EXIT_STATUS = 0


__all__ = ["app", "main"]
