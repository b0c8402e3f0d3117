"""Serving the explorer: ``granwave explore [RUN.toml] [--port N] [--host H] [--no-browser]``.

The page is served by Panel's Bokeh server on the loopback address (127.0.0.1) at a free port
unless ``--host``/``--port`` say otherwise. Its safety rules:

* it binds the address given, 127.0.0.1 by default; any other address is said on stderr;
* the websocket (all the page's traffic) accepts only the origin the page is served from,
  ``HOST:PORT`` exactly (Bokeh's ``allow_websocket_origin``): a page of another site in the same
  browser cannot drive it;
* an upload larger than ``--max-upload`` is refused in the page and again on the server (whose
  uploads come in chunks of at most 1 MB, the websocket refusing any message over 4 MB);
* it never reads or writes a path named in the page: uploads go to a temporary folder of its own
  under names it makes, exports are downloads built in memory.
"""

from __future__ import annotations

import ipaddress
import socket
import sys
import time
from pathlib import Path

from granwave.present.explore.state import DEFAULT_MAX_UPLOAD, load_start, parse_size

#: the size of an upload's chunks over the websocket, and the largest message it accepts
UPLOAD_CHUNK = 1024 ** 2
MAX_MESSAGE = 4 * 1024 ** 2


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an address or ``localhost``) is only reachable from this machine."""
    if host.lower() in ("localhost", "localhost.localdomain"):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def free_port(host: str) -> int:
    """A port that is free on ``host`` now."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.bind((host.strip("[]"), 0))
        return int(s.getsockname()[1])


def url_host(host: str) -> str:
    """``host`` as it stands in a URL (IPv6 in brackets)."""
    h = host.strip("[]")
    return f"[{h}]" if ":" in h else h


def origins(host: str, port: int) -> list[str]:
    """The websocket origins accepted: the served ``host:port`` exactly; for a wildcard address
    (0.0.0.0, ::) this machine's names and addresses at that port."""
    h = host.strip("[]")
    if h not in ("0.0.0.0", "::", ""):
        return [f"{url_host(h)}:{port}"]
    names = {socket.gethostname(), socket.getfqdn()}
    try:
        names |= {ai[4][0] for ai in socket.getaddrinfo(socket.gethostname(), None)}
    except OSError:  # pragma: no cover - no resolver
        pass
    names.add("127.0.0.1")  # (the URL it prints)
    return sorted(f"{url_host(n)}:{port}" for n in names if n)


def serve(run_file: str | Path | None = None, *, port: int = 0, host: str = "127.0.0.1",
          open_browser: bool = True, max_upload: int | str = DEFAULT_MAX_UPLOAD, stop_after: float | None = None):
    """Serve the explorer until interrupted; prints its URL (``granwave explore: http://...``).

    ``stop_after``: stop after that many seconds (tests)."""
    import typer

    limit = parse_size(max_upload)
    table, materials = load_start(run_file)  # (a bad run file: one line, before any server)
    if not 0 <= int(port) <= 65535:
        raise ValueError(f"--port must be 0..65535, got {port}")
    loop = is_loopback(host)
    if not loop:
        typer.echo(f"warning: serving on {host}, not the loopback address: anyone who can reach this "
                   "machine at that address can use the page (and run simulations on it)", err=True)
    _warm(table, materials)
    import panel as pn

    from granwave.present.explore.page import Explorer

    try:
        port = int(port) or free_port(host)
    except OSError as e:
        raise ValueError(f"--host {host}: cannot bind it ({e.strerror or e})") from None
    allowed = origins(host, port)

    def page():
        return Explorer(table, materials, max_upload=limit, upload_chunk=UPLOAD_CHUNK).layout

    try:
        server = pn.serve({"/": page}, port=port, address=host.strip("[]"), websocket_origin=allowed,
                          show=False, start=False, title="granwave explore", verbose=False,
                          websocket_max_message_size=MAX_MESSAGE, admin=False)
    except OSError as e:
        raise ValueError(f"--port {port}: cannot listen on {host}:{port} ({e.strerror or e})") from None
    shown = "127.0.0.1" if host.strip("[]") in ("0.0.0.0", "::") else url_host(host)
    url = f"http://{shown}:{port}/"
    typer.echo(f"granwave explore: {url}  (Ctrl-C stops it)")
    if not loop:
        typer.echo(f"accepting pages from: {', '.join(allowed)}", err=True)
    sys.stdout.flush()
    if open_browser:
        import webbrowser

        server.io_loop.add_callback(lambda: webbrowser.open(url))
    if stop_after is not None:
        server.io_loop.call_later(stop_after, server.io_loop.stop)
    server.start()
    try:
        server.io_loop.start()
    except KeyboardInterrupt:  # pragma: no cover - interactive
        typer.echo("stopped")
    finally:
        server.stop()


def _warm(table: dict, materials: dict) -> None:
    """Load (or compile, once per machine) the kernels before the page is offered."""
    import typer

    from granwave.solver.methods import kernels_cached

    cached = kernels_cached()
    if not cached:
        typer.echo("compiling kernels (once per machine, ~20 s each; `granwave warmup` does it ahead) ...",
                   err=True)
    t0 = time.perf_counter()
    from granwave.present.explore.state import AXES, compute, sweep

    try:
        compute(table, materials)
        sweep(table, materials, AXES["striker.drop_height"], [5.0, 10.0])
    except Exception:  # (the page shows the error itself)
        pass
    if not cached:
        typer.echo(f"kernels ready ({time.perf_counter() - t0:.0f} s)", err=True)


__all__ = ["MAX_MESSAGE", "UPLOAD_CHUNK", "free_port", "is_loopback", "origins", "serve"]
