"""``granwave explore``: the interactive page (a local Panel server) over a run set-up.

Panel, Bokeh and the app itself are imported inside the command only (``granwave --help`` stays
fast).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from granwave.present.cli._common import run_guarded


def explore(
    run_file: Annotated[Path | None, typer.Argument(
        help="run file (TOML) to start from, as for simulate (default: the paper's set-up)",
        show_default=False)] = None,
    port: Annotated[int, typer.Option(help="port to serve on (default 0: a free port)")] = 0,
    host: Annotated[str, typer.Option(
        help="address to bind; anything but the loopback address exposes the page to the network")]
    = "127.0.0.1",
    no_browser: Annotated[bool, typer.Option("--no-browser", help="do not open a browser")] = False,
    max_upload: Annotated[str, typer.Option(help="largest file the page accepts for upload")] = "20MB",
) -> None:
    """Explore a set-up interactively in the browser: live sensor force, space-time map, wall force,
    one-parameter sweeps, measured traces and fits overlaid, exports (run TOML, PNG, netCDF).

    Serves on 127.0.0.1 at a free port and prints its URL; only pages from that address may connect.
    """

    def go():
        from granwave.present.explore.server import serve

        serve(run_file, port=port, host=host, open_browser=not no_browser, max_upload=max_upload)

    run_guarded(go)


def register(app: typer.Typer) -> None:
    app.command("explore")(explore)


__all__ = ["register"]
