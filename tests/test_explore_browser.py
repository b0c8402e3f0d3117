"""granwave explore in a real browser (issue 14, section 3).

``granwave explore --no-browser --port <free>`` runs as a subprocess; Playwright drives Debian's
Chromium (``/usr/bin/chromium``, or ``$GRANWAVE_CHROMIUM``) headless against it. Where Playwright
or Chromium is missing the tests skip with the reason, unless ``GRANWAVE_BROWSER_TESTS=required``
(.ci/run sets it, after installing Chromium), where they fail instead.

The page's latency (key press to the new readout in the page's DOM, timed in the page) is printed and
written with the screenshot under the test's temporary folder.
"""

from __future__ import annotations

import http.client
import json
import os
import queue
import re
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from granwave.core.examples import example_path

CHROMIUM = os.environ.get("GRANWAVE_CHROMIUM", "/usr/bin/chromium")
REQUIRED = os.environ.get("GRANWAVE_BROWSER_TESTS", "").lower() == "required"
GRANWAVE = [sys.executable, "-m", "granwave.present.cli"]
#: the server's upload limit in these tests: the shipped strikes (202 kB) pass, 400 kB does not
MAX_UPLOAD_KB = 300


def _unavailable(reason: str):
    if REQUIRED:
        pytest.fail(f"browser tests required (GRANWAVE_BROWSER_TESTS=required) but {reason}")
    pytest.skip(reason)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cli_json(*args: str) -> dict:
    out = subprocess.run([*GRANWAVE, "simulate", *args, "--json"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@pytest.fixture(scope="module")
def artifacts(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("explore_browser")


@pytest.fixture(scope="module")
def server(artifacts):
    port = _free_port()
    log = open(artifacts / "server.log", "w")  # noqa: SIM115 - closed below
    proc = subprocess.Popen([*GRANWAVE, "explore", "--no-browser", "--port", str(port), "--max-upload",
                             f"{MAX_UPLOAD_KB}KB"], stdout=subprocess.PIPE, stderr=log, text=True)
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x) for x in proc.stdout], daemon=True).start()
    try:
        line = lines.get(timeout=600)  # (kernels compiled on a machine that has none yet: minutes)
    except queue.Empty:
        proc.kill()
        pytest.fail("granwave explore printed no URL in 600 s")
    m = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
    assert m and int(m.group(1)) == port, line
    yield {"url": f"http://127.0.0.1:{port}/", "port": port, "proc": proc}
    proc.terminate()
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:  # pragma: no cover
        proc.kill()
    log.close()


@pytest.fixture(scope="module")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("playwright is not installed (pip install -e '.[test]')")
    if not os.path.exists(CHROMIUM):
        _unavailable(f"no Chromium at {CHROMIUM} (apt-get install chromium chromium-driver)")
    pw = sync_playwright().start()
    try:
        b = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
    except Exception as e:  # pragma: no cover - a broken install
        pw.stop()
        _unavailable(f"Chromium at {CHROMIUM} cannot start: {str(e).splitlines()[0]}")
    yield b
    b.close()
    pw.stop()


@pytest.fixture(scope="module")
def page(browser, server, artifacts):
    context = browser.new_context(viewport={"width": 1500, "height": 1300}, accept_downloads=True)
    p = context.new_page()
    errors: list[str] = []
    p.on("pageerror", lambda e: errors.append(str(e)))
    p.goto(server["url"])
    p.wait_for_selector("#gw-psw-tof-s", timeout=60_000)
    p.evaluate(_WATCH_JS)
    p.errors = errors
    yield p
    time.sleep(1.0)  # (the last plots drawn)
    p.screenshot(path=str(artifacts / "explore.png"), full_page=True)
    context.close()


#: timing in the page: the Enter key's time, and the animation frame when the readout changed
_WATCH_JS = """() => {
  window.__gwDeep = (id) => { const find = (root) => { const e = root.querySelector('#' + id); if (e) return e;
      for (const el of root.querySelectorAll('*')) {
          if (el.shadowRoot) { const f = find(el.shadowRoot); if (f) return f; } }
      return null; }; return find(document); };
  document.addEventListener('keydown', (e) => { if (e.key === 'Enter') window.__gwT0 = performance.now(); }, true);
  window.__gwWatch = (before) => { window.__gwT1 = undefined;
      const tick = () => { const el = window.__gwDeep('gw-psw-tof-s');
          if (el && el.textContent !== before) { window.__gwT1 = performance.now(); return; }
          requestAnimationFrame(tick); };
      requestAnimationFrame(tick); };
}"""


def _set_and_time(page, css: str, value: str) -> float:
    """Type ``value`` into the input of the widget with class ``css``, press Enter and return the
    milliseconds until the PSW readout shows a new value."""
    before = page.inner_text("#gw-psw-tof-s")
    box = page.locator(f".{css} input").first
    box.fill(value)
    page.evaluate("(b) => window.__gwWatch(b)", before)
    box.press("Enter")
    page.wait_for_function("() => window.__gwT1 !== undefined", timeout=20_000)
    return float(page.evaluate("() => window.__gwT1 - window.__gwT0"))


def _readout(page) -> dict:
    out = {}
    for key in ("psw-tof-s", "psw-ratio"):
        el = page.locator(f"#gw-{key}")
        out[key] = (el.inner_text().strip(), el.get_attribute("data-si"))
    return out


def _source_length(page, name: str) -> int:
    return int(page.evaluate(
        "(n) => { const m = window.Bokeh.documents[0].get_model_by_name(n); return m ? m.data.t.length : -1 }", name))


# ------------------------------------------------------------------------------------------------


def _listening(port: int) -> list[str]:
    """The local addresses listening on ``port`` (Linux /proc/net/tcp and tcp6)."""
    addrs = []
    for table, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        try:
            rows = Path(table).read_text().splitlines()[1:]
        except OSError:  # pragma: no cover - no IPv6
            continue
        for row in rows:
            local, _, state = row.split()[1:4]
            addr, p = local.split(":")
            if int(p, 16) == port and state == "0A":  # LISTEN
                addrs.append(socket.inet_ntop(socket.AF_INET, bytes.fromhex(addr)[::-1]) if width == 8 else addr)
    return addrs


def test_binds_the_loopback_address_only(server):
    assert _listening(server["port"]) == ["127.0.0.1"]


def _handshake(port: int, origin: str, token: str) -> int:
    """The status of a websocket upgrade of the page's session from a page of ``origin``."""
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    c.request("GET", "/ws", headers={
        "Host": f"127.0.0.1:{port}", "Origin": origin, "Upgrade": "websocket", "Connection": "Upgrade",
        "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==", "Sec-WebSocket-Version": "13",
        "Sec-WebSocket-Protocol": f"bokeh, {token}"})
    status = c.getresponse().status
    c.close()
    return status


def test_websocket_only_from_its_own_origin(server):
    port = server["port"]
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    c.request("GET", "/")
    body = c.getresponse().read().decode("utf-8", "replace")
    c.close()
    token = re.search(r'"token":\s*"([^"]+)"', body).group(1)
    assert _handshake(port, "http://evil.example", token) == 403
    assert _handshake(port, f"http://localhost:{port}", token) == 403  # not the served host:port
    assert _handshake(port, f"http://127.0.0.1:{port + 1}", token) == 403
    assert _handshake(port, f"http://127.0.0.1:{port}", token) == 101


def test_modulus_and_drop_height_readout_equals_simulate_json(page, artifacts):
    """The wall modulus typed in the page gives the TOF that `granwave simulate --json` prints."""
    runs = {"E": ("--wall-modulus", "20GPa"), "Eh": ("--wall-modulus", "20GPa", "--drop-height", "5mm"), "paper": ()}
    jobs = {k: subprocess.Popen([*GRANWAVE, "simulate", *a, "--json"], stdout=subprocess.PIPE, text=True)
            for k, a in runs.items()}
    cli = {k: json.loads(p.communicate(timeout=600)[0]) for k, p in jobs.items()}
    start = _readout(page)
    assert start["psw-tof-s"][0] == f"{cli['paper']['psw_tof_s'] * 1e6:.2f} \u00b5s"
    latencies = [_set_and_time(page, "gw-modulus", "20")]
    got = _readout(page)
    assert got["psw-tof-s"][0] == f"{cli['E']['psw_tof_s'] * 1e6:.2f} \u00b5s"
    assert float(got["psw-tof-s"][1]) == cli["E"]["psw_tof_s"]  # the same run, to the last bit
    assert got["psw-ratio"][0] == f"{cli['E']['psw_ratio']:.4f}"
    latencies.append(_set_and_time(page, "gw-drop", "5"))
    got = _readout(page)
    assert got["psw-tof-s"][0] == f"{cli['Eh']['psw_tof_s'] * 1e6:.2f} \u00b5s"
    assert float(got["psw-tof-s"][1]) == cli["Eh"]["psw_tof_s"]
    for v in ("10", "50", "100", "30"):  # more changes, for the latency figures
        latencies.append(_set_and_time(page, "gw-modulus", v))
    latencies.append(_set_and_time(page, "gw-modulus", "20"))
    assert _readout(page)["psw-tof-s"] == got["psw-tof-s"]
    median = statistics.median(latencies)
    (artifacts / "latency.json").write_text(json.dumps({"latencies_ms": latencies, "median_ms": median}))
    print(f"\nexplore latency, key press -> new readout in the page: median {median:.0f} ms, "
          f"all {', '.join(f'{x:.0f}' for x in latencies)} ms ({artifacts / 'latency.json'})")
    assert median < 1000, latencies  # (the 200 ms is the figure reported; a busy CI box gets slack)
    assert not page.errors


#: the text of each card header of the page, read through the shadow roots it is drawn in
_CARD_HEADERS_JS = """() => { const out = [];
  const text = (root) => { let t = ''; for (const el of root.querySelectorAll('*')) {
      if (el.tagName === 'H3') t += el.textContent; if (el.shadowRoot) t += text(el.shadowRoot); } return t; };
  const walk = (root) => { for (const el of root.querySelectorAll('*')) {
      if (el.classList && el.classList.contains('card-header')) out.push(text(el));
      if (el.shadowRoot) walk(el.shadowRoot); } };
  walk(document); return out; }"""


def test_every_card_header_shows_its_title(page):
    """The collapsible cards of the left column: each header drawn with its title, and the collapse
    button named by it (issue 22)."""
    from granwave.present.explore.page import CARD_TITLES

    assert page.evaluate(_CARD_HEADERS_JS) == list(CARD_TITLES)
    for title in CARD_TITLES:
        assert page.get_by_role("button", name=title, exact=True).count() == 1, title


def test_export_toml_reruns_to_the_same_numbers(page, tmp_path):
    shown = _readout(page)
    with page.expect_download(timeout=30_000) as d:
        page.locator("button:has-text('run file (TOML)')").click()
    path = tmp_path / "run.toml"
    d.value.save_as(path)
    text = path.read_text()
    assert "granwave explore" in text and "wall_modulus" in text
    cli = _cli_json(str(path))
    assert float(shown["psw-tof-s"][1]) == cli["psw_tof_s"]
    assert shown["psw-tof-s"][0] == f"{cli['psw_tof_s'] * 1e6:.2f} \u00b5s"
    assert shown["psw-ratio"][0] == f"{cli['psw_ratio']:.4f}"
    with page.expect_download(timeout=60_000) as d:
        page.locator("button:has-text('figure (PNG)')").click()
    png = tmp_path / "fig.png"
    d.value.save_as(png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with page.expect_download(timeout=60_000) as d:
        page.locator("button:has-text('run (netCDF)')").click()
    nc = tmp_path / "run.nc"
    d.value.save_as(nc)
    from granwave.metrics.waves import summary
    from granwave.results import open_result

    assert summary(open_result(nc))["psw_tof_s"] == cli["psw_tof_s"]


def test_upload_traces_overlay(page, artifacts):
    page.locator("text=Measured traces").first.click()
    page.locator(".gw-traces input[type=file]").set_input_files(str(example_path("strikes_ptfe.csv")))
    page.wait_for_selector("#gw-measured", timeout=60_000)
    assert page.locator("#gw-measured").get_attribute("data-strikes") == "8"
    assert _source_length(page, "gw-measured") == 8  # eight strikes drawn over the sensor force
    page.screenshot(path=str(artifacts / "explore_overlay.png"), full_page=True)


def test_upload_over_the_limit_is_refused(page, tmp_path):
    big = tmp_path / "big.csv"
    big.write_text("t,f\n" + "".join(f"{k * 1e-6:.6e},{(k % 97) * 1e-3:.6e}\n" for k in range(16_000)))
    assert big.stat().st_size > MAX_UPLOAD_KB * 1024
    before = _source_length(page, "gw-measured")
    page.locator("text=Measured traces").first.click()
    page.locator(".gw-traces input[type=file]").set_input_files(str(big))
    page.wait_for_selector("text=File is too large", timeout=20_000)  # the page refuses it (FilePond)
    time.sleep(0.5)
    assert _source_length(page, "gw-measured") == before  # and nothing reached the overlay


def _make_fit(folder: Path) -> Path:
    """A small real fit.nc (8 walkers x 30 steps of the shipped wall example, ~1 s)."""
    from granwave.core.examples import copy_examples
    from granwave.study.inverse.mcmc import fit
    from granwave.study.inverse.spec import FitSpec

    copy_examples(folder)
    path = folder / "fit_wall.toml"
    path.write_text(path.read_text().replace("seed = 1", "seed = 1\nwalkers = 8\nsteps = 30"))
    return fit(FitSpec.from_toml(path)).to_netcdf(folder / "fit.nc")


def test_fit_file_posterior(page, tmp_path):
    nc = _make_fit(tmp_path)
    page.locator("text=Fit (fit.nc)").first.click()
    page.locator(".gw-fitfile input[type=file]").set_input_files(str(nc))
    page.wait_for_selector("#gw-fit", timeout=60_000)
    assert page.locator("#gw-fit").get_attribute("data-unknowns") == "2"
    assert _source_length(page, "gw-fit") > 100  # the best point's trace drawn on the sensor force
