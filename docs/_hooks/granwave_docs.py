"""MkDocs hook of granwave's documentation site (``hooks:`` in mkdocs.yml).

At every build it generates, from the code itself (nothing here is written by hand):

* ``reference/cli.md``: every command, argument and option of the command-line app
  (``granwave.present.cli:app``, through ``typer.main.get_command``), as ``granwave CMD --help`` prints them,
  with the unit of each quantity in a column of its own;
* ``reference/api/*.md``: one page per public module or package of granwave (every module whose
  name does not start with ``_``, the command line excepted), each rendered by mkdocstrings from
  the docstrings, its re-exported names linked to where they are defined; the pages are added to
  the ``API reference`` section of the navigation;
* the vocabulary's tables (sweep and fit paths, aliases, run-file keys, feature aliases): a
  ``<!-- vocabulary:NAME -->`` ... ``<!-- /vocabulary -->`` block is filled with
  :func:`granwave.vocabulary.docs.table` of NAME;
* the benchmark includes of ``performance.md``: a ``<!-- granwave-docs:bench NAME -->`` line is
  replaced by the table of ``docs/benchmarks/NAME.json`` (or the text of ``NAME.txt``) when that
  file exists, and by a note saying how to make it when it does not.
"""

from __future__ import annotations

import json
import pkgutil
import re
from pathlib import Path

from mkdocs.structure.files import File, Files

DOCS = Path(__file__).resolve().parent.parent
ROOT = DOCS.parent
API_DIR = "reference/api"
CLI_PAGE = "reference/cli.md"

# The API pages in reading order (models, running, results, analysis, then the rest); modules found
# by walking the package but not named here follow alphabetically, so a new module gets its page.
API_ORDER = [
    "granwave", "granwave.model.chain", "granwave.model.materials", "granwave.model.contact",
    "granwave.model.media", "granwave.model.options", "granwave.solver", "granwave.results",
    "granwave.analysis", "granwave.metrics", "granwave.analysis.theory", "granwave.analysis.calibration",
    "granwave.config", "granwave.config.paths", "granwave.vocabulary", "granwave.study.sweep", "granwave.signals",
    "granwave.analysis.features", "granwave.study.inverse", "granwave.plotting", "granwave.study.studies",
    "granwave.core.examples", "granwave.core.units", "granwave.core.errors",
]
SKIP_TOP = {"granwave.present.cli"}  # the command line has its own, generated, page
#: packages that only group a layer's modules: each of their modules gets a page of its own
LAYERS = {"granwave.core", "granwave.model", "granwave.study", "granwave.present"}


# ----------------------------------------------------------------------------------------- helpers

def _md(text: str) -> str:
    """Escape the characters Markdown would read as markup in free text."""
    return re.sub(r"([\\`*_\[\]<>|#])", r"\\\1", text)


def _paragraphs(text: str) -> list[str]:
    """A click help text as paragraphs (its single newlines are soft wraps, as click rewraps)."""
    out = []
    for block in re.split(r"\n\s*\n", text.strip()):
        block = block.replace("\b\n", "")
        out.append(" ".join(line.strip() for line in block.splitlines()))
    return [p for p in out if p]


_UNIT_TOKENS = {"m", "s", "kg", "N", "Pa", "Hz", "V", "J", "W", "K", "1", "2", "3", "mV"}
_UNIT_RE = re.compile(r"\s*\[(?P<unit>[^\[\]]+?)(?P<suffix>; unit suffixes work)?\]")


def _split_unit(help_text: str) -> tuple[str, str]:
    """Take the unit ``[m; unit suffixes work]`` / ``[kg/s]`` out of an option's help text."""
    for m in _UNIT_RE.finditer(help_text):
        unit = m["unit"].strip()
        if all(tok in _UNIT_TOKENS for tok in re.split(r"[/^*·]", unit) if tok):
            note = " (unit suffixes work)" if m["suffix"] else ""
            return unit + note, (help_text[:m.start()] + help_text[m.end():]).strip()
    return "", help_text


_UREG = None
_PREFERRED_UNITS = ["s", "Hz", "m", "m/s", "m/s^2", "Pa", "N", "kg/s", "kg", "V/N", "V"]
_EXAMPLE_RE = re.compile(r"(?:\[default: |e\.g\. )(?P<q>[-+0-9.eE]+ ?[A-Za-zµ/^0-9]+)")


def _unit_from_example(help_text: str) -> str:
    """The unit of an option that states it only by its default or an example (``[default: 5ms]``,
    ``e.g. 22.5mV/N``), read with pint; empty where there is none."""
    global _UREG
    for m in _EXAMPLE_RE.finditer(help_text):
        q = m["q"].replace(" ", "")
        if re.fullmatch(r"[0-9.]+[kMG]?B", q):
            return "bytes (as in the example)"
        try:
            import pint

            _UREG = _UREG or pint.UnitRegistry()
            dim = _UREG.Quantity(q).dimensionality
        except Exception:
            continue
        for unit in _PREFERRED_UNITS:
            if dim and _UREG.Quantity(1, unit.replace("^", "**")).dimensionality == dim:
                return f"{unit} (unit suffixes work)"
    return ""


# ------------------------------------------------------------------------------------ CLI reference

def _cli_markdown() -> str:
    import typer

    from granwave._version import __version__
    from granwave.present.cli import app

    root = typer.main.get_command(app)
    lines = [
        "# Command-line reference",
        "",
        "<!-- GENERATED at build time by docs/_hooks/granwave_docs.py from granwave.present.cli:app: "
        "do not edit; change the command's help text in src/granwave/present/cli/ instead. -->",
        "",
        f"Generated from the command-line app of granwave {__version__} itself (`granwave.present.cli:app`, "
        "the typer app behind the `granwave` command) when this site was built: every command, "
        "argument and option, with its help text exactly as `granwave COMMAND --help` prints it. "
        "Quantities are SI; where an option takes one, its unit stands in the *unit* column, and "
        "*unit suffixes work* means that `6.35mm`, `1.5ms` or `200GPa` are accepted and checked "
        "for their dimension. Errors are one line on stderr, exit code 2 for bad input, 3 for a run "
        "that failed its checks.",
        "",
    ]
    toc: list[str] = []
    body: list[str] = []

    def walk(cmd, ctx, depth: int) -> None:
        path = ctx.command_path
        anchor = re.sub(r"[^a-z0-9]+", "-", path.lower()).strip("-")
        toc.append(f"{'    ' * max(depth - 1, 0)}- [`{path}`](#{anchor})"
                   + (f": {_md(_paragraphs(cmd.help or '')[0])}" if cmd.help and depth else ""))
        body.append(f"{'#' * min(depth + 2, 4)} `{path}` {{#{anchor}}}")
        body.append("")
        body.append("```")
        body.append(cmd.get_usage(ctx))
        body.append("```")
        body.append("")
        for para in _paragraphs(cmd.help or ""):
            body.append(_md(para))
            body.append("")
        rows = []
        for p in cmd.get_params(ctx):
            rec = p.get_help_record(ctx)
            if rec is None:
                continue
            names, help_text = rec
            if names.endswith("<path>"):  # a file: brackets in its help describe its columns
                unit = "file"
            else:
                unit, help_text = _split_unit(help_text)
                unit = unit or _unit_from_example(help_text)
            if not unit and getattr(p, "is_flag", False):
                unit = "flag"
            elif not unit and re.search(r"\sBEAD$", names):
                unit = "bead index"
            elif not unit and re.search(r"\s(N|<int>)$", names):
                unit = "integer"
            kind = "argument" if getattr(p, "param_type_name", "") == "argument" else "option"
            rows.append(f"| `{names}` | {kind} | {_md(unit) or '—'} | {_md(help_text)} |")
        if rows:
            body.extend(["| name | kind | unit | description |", "|---|---|---|---|", *rows, ""])
        if hasattr(cmd, "list_commands"):
            subs = cmd.list_commands(ctx)
            if subs and depth:
                body.append("Commands: " + ", ".join(f"`{s}`" for s in subs) + ".")
                body.append("")
            for name in subs:
                sub = cmd.get_command(ctx, name)
                if sub is None or getattr(sub, "hidden", False):
                    continue
                walk(sub, sub.context_class(sub, info_name=name, parent=ctx), depth + 1)

    walk(root, root.context_class(root, info_name="granwave"), 0)
    return "\n".join(lines + ["## Commands", "", *toc[1:], "", *body]) + "\n"


# ------------------------------------------------------------------------------------ API reference

def _public_modules() -> list[str]:
    """granwave and its public modules: the top-level ones, and those of the layer packages
    (:data:`LAYERS`) and of :data:`API_ORDER` one level down (names without a leading _)."""
    import importlib

    import granwave

    def public(path, prefix):
        return {i.name for i in pkgutil.iter_modules(path, prefix)
                if not i.name.rsplit(".", 1)[1].startswith("_") and i.name not in SKIP_TOP}

    found = {"granwave"}
    for name in public(granwave.__path__, "granwave."):
        found |= public(importlib.import_module(name).__path__, name + ".") if name in LAYERS else {name}
    found |= {m for m in API_ORDER if m.rsplit(".", 1)[0] in found}
    order = [m for m in API_ORDER if m in found]
    return order + sorted(found - set(order))


def _submodules(name: str) -> list[str]:
    """The public modules of package ``name`` shown on its page (not those with pages of their own)."""
    import importlib

    mod = importlib.import_module(name)
    if not hasattr(mod, "__path__") or name == "granwave":
        return []
    own = set(_public_modules())
    return [i.name for i in pkgutil.iter_modules(mod.__path__, name + ".")
            if not i.name.rsplit(".", 1)[1].startswith("_") and i.name not in own]


def _griffe_package():
    import griffe

    return griffe.load("granwave", search_paths=[str(ROOT / "src")], resolve_aliases=True,
                       resolve_external=False)


_ROLE_RE = re.compile(r":(?:py:)?[a-z]+:`~?(?P<name>[^`]+)`")


def _first_line(doc) -> str:
    """A docstring's first paragraph as Markdown for a table cell (roles and ``x`` as code)."""
    if doc is None or not doc.value.strip():
        return ""
    text = doc.value.strip().split("\n\n")[0].replace("\n", " ")
    text = _ROLE_RE.sub(lambda m: f"`{m['name']}`", text).replace("``", "`")
    parts = text.split("`")
    if len(parts) % 2 == 0:  # an unbalanced backtick: all plain text
        return _md(text)
    return "`".join(_md(p) if i % 2 == 0 else p.replace("|", "\\|") for i, p in enumerate(parts))


def _exports(pkg, name: str) -> tuple[list[str], list[tuple[str, str, str]]]:
    """A module's public names split into those it defines and those it re-exports."""
    obj = pkg if name == "granwave" else pkg[name.removeprefix("granwave.")]
    names = list(obj.exports) if obj.exports is not None else None
    if names is None:
        return [], []
    local, reexported = [], []
    for n in names:
        n = str(n) if not hasattr(n, "name") else n.name
        member = obj.members.get(n)
        if member is None:
            continue
        if member.is_alias:
            try:
                target = member.final_target
            except Exception:  # an alias outside granwave (e.g. a re-exported NumPy name)
                reexported.append((n, member.target_path, ""))
                continue
            summary = _first_line(target.docstring)
            if target.is_attribute and target.value is not None:
                summary = f"`= {target.value}`" + (f" {summary}" if summary else "")
            reexported.append((n, target.path, summary))
        else:
            local.append(n)
    return local, reexported


def _api_page(pkg, name: str) -> str:
    local, reexported = _exports(pkg, name)
    has_all = (pkg if name == "granwave" else pkg[name.removeprefix("granwave.")]).exports is not None
    lines = [
        f"# `{name}`",
        "",
        "<!-- GENERATED at build time by docs/_hooks/granwave_docs.py: the text comes from the "
        "docstrings in src/. -->",
        "",
    ]
    opts = ["    options:", "      show_root_heading: false", "      show_root_toc_entry: false"]
    if has_all:
        if local:
            opts += ["      members:", *[f"        - {n}" for n in local]]
        else:
            opts += ["      members: false"]
    lines += [f"::: {name}", *opts, ""]
    if reexported:
        lines += ["**Names available here** (defined in the modules linked; "
                  f"`from {name} import NAME` works for each):", "",
                  "| name | defined as | summary |", "|---|---|---|"]
        for n, target, summary in reexported:
            # autorefs links the identifier to the page where the object is documented; an object
            # that has no entry of its own (a constant without a docstring) stays plain code
            ref = f'<autoref identifier="{target}" optional><code>{target}</code></autoref>'
            lines.append(f"| `{n}` | {ref} | {summary} |")
        lines.append("")
    for sub in _submodules(name):
        sub_local, sub_reexported = _exports(pkg, sub)
        sub_opts = ["    options:", "      show_root_heading: false", "      show_root_toc_entry: false",
                    "      heading_level: 3"]
        if pkg[sub.removeprefix("granwave.")].exports is not None:  # its __all__, less what it imports
            sub_opts += (["      members:", *[f"        - {n}" for n in sub_local]] if sub_local
                         else ["      members: false"])
        lines += [f"## `{sub}`", "", f"::: {sub}", *sub_opts, ""]
        if sub_reexported:
            lines += ["Also importable from here: " + ", ".join(
                f'<autoref identifier="{t}" optional><code>{n}</code></autoref>' for n, t, _ in sub_reexported)
                + ".", ""]
    return "\n".join(lines)


def _api_index(modules: list[str], pkg) -> str:
    lines = [
        "# API reference",
        "",
        "Generated from the docstrings of granwave's public modules when this site is built "
        "(mkdocstrings, NumPy-style docstrings; SI units throughout). The command line has its own "
        "[reference](../cli.md). One page per module or package:",
        "",
        "| module | what it holds |",
        "|---|---|",
    ]
    for m in modules:
        obj = pkg if m == "granwave" else pkg[m.removeprefix("granwave.")]
        lines.append(f"| [`{m}`]({m}.md) | {_first_line(obj.docstring)} |")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- benchmark includes

_BENCH_RE = re.compile(r"^<!-- granwave-docs:bench (?P<name>[\w.-]+) -->$", re.M)


def _bench_fit_table(data: dict) -> str:
    head = (f"granwave {data.get('granwave')}, numba {data.get('numba')}, Python {data.get('python')}, "
            f"{data.get('cpus')} CPUs, load average {data.get('load_average', ['?'])[0]:.2f} at the start"
            + (" (`--quick`: 12 walkers x 40 steps, a smoke run)" if data.get("quick") else ""))
    rows = ["| case | walkers x steps | fit wall [s] | target [s] | evaluations | fit evals/s "
            "| batch pts/s | truths in 95 % |", "|---|---|---|---|---|---|---|---|"]
    for c in data.get("cases", []):
        inside = sum(bool(u.get("in_interval")) for u in c["unknowns"].values())
        rows.append(f"| {_md(c['title'])} | {c['walkers']} x {c['steps']} | {c['fit_wall_s']:.2f} | "
                    f"{c['target_s']:.0f} | {c['evaluations']:,} | {c['fit_evals_per_s']:.0f} | "
                    f"{c['batch_pts_per_s']:.0f} | {inside} of {len(c['unknowns'])} |")
    return head + "\n\n" + "\n".join(rows)


def _generic_table(data) -> str:
    """Any benchmark JSON: a list of flat rows as a table, anything else as key-value pairs."""
    def flat(d, prefix=""):
        for k, v in d.items():
            if isinstance(v, dict):
                yield from flat(v, f"{prefix}{k}.")
            else:
                yield f"{prefix}{k}", v

    def show(v):
        return f"{v:.4g}" if isinstance(v, float) else _md(json.dumps(v) if isinstance(v, list) else str(v))

    rows_source = data if isinstance(data, list) else next(
        (v for v in data.values() if isinstance(v, list) and v and all(isinstance(r, dict) for r in v)), None)
    parts = []
    if isinstance(data, dict):
        scalars = [(k, v) for k, v in flat(data) if not (isinstance(v, list) and v and isinstance(v[0], dict))]
        if scalars:
            parts.append("| key | value |\n|---|---|\n" + "\n".join(f"| `{k}` | {show(v)} |" for k, v in scalars))
    if rows_source:
        rows = [dict(flat(r)) for r in rows_source]
        keys = list(dict.fromkeys(k for r in rows for k in r))
        parts.append("| " + " | ".join(f"`{k}`" for k in keys) + " |\n|" + "---|" * len(keys) + "\n"
                     + "\n".join("| " + " | ".join(show(r.get(k, "")) for k in keys) + " |" for r in rows))
    return "\n\n".join(parts)


def _bench_core_table(data: dict) -> str:
    """bench_core.py --json: the timings table (falls back to the generic one on another layout)."""
    try:
        rows = ["| integrator | setting | error / peak | integration [ms] | whole call [ms] | work |",
                "|---|---|---|---|---|---|"]
        for r in data["timings"]:
            rows.append(f"| {_md(r['name'])} | {_md(r['setting'])} | {r['err']:.2e} | {r['t_int'] * 1e3:.2f} | "
                        f"{r['t_call'] * 1e3:.2f} | {_md(r['work'])} |")
        ref, big = data["reference"], data.get("big_chain", {})
        cold, hit = data["first_call"]["cold"], data["first_call"]["cache_hit"]
        notes = [
            f"Paper's case, {data['t_end'] * 1e3:g} ms, sensor {data['sensor']}; error: the largest "
            f"|F - F_ref| over the record relative to the peak, target {data['target']:g}, against "
            f"granwave at dt = {ref['dt']:g} s (itself within {ref['vs_dop853_1e-11']:.1e} of DOP853 at "
            f"rtol 1e-11); medians of {data['rounds']} interleaved rounds, each the median of a "
            f"burst of calls in a row"
            + (" (`--quick`)" if data.get("quick") else "") + f"; load average {data['load_before'][0]:.2f}.",
            f"Kernel compile, cold cache: {cold['compile_s']:.1f} s; a later process loads it in "
            f"{hit['compile_s'] * 1e3:.0f} ms.",
        ]
        if big:
            notes.append(f"Undamped chain of {big['n_bodies'] - 1:,} beads: {big['rate']:.3g} bead-steps/s "
                         f"({1e9 / big['rate']:.1f} ns per bead-step, Verlet).")
        return "\n".join(rows) + "\n\n" + "\n".join(f"- {n}" for n in notes)
    except (KeyError, TypeError, IndexError):
        return _generic_table(data)


RENDERERS = {"bench_fit": _bench_fit_table, "bench_core": _bench_core_table}


def _bench_include(name: str) -> str:
    stem = DOCS / "benchmarks" / name
    js, txt = stem.with_suffix(".json"), stem.with_suffix(".txt")
    script = name.split(".")[0]
    if js.exists():
        data = json.loads(js.read_text())
        table = RENDERERS.get(script, _generic_table)(data)
        return (f"*Included from `docs/benchmarks/{js.name}` (the output of `benchmarks/{script}.py`, "
                f"written by a run of it; regenerate it to update this section).*\n\n{table}\n")
    if txt.exists():
        return (f"*Included from `docs/benchmarks/{txt.name}` (the output of `benchmarks/{script}.py`, "
                f"as it printed it; regenerate it to update this section).*\n\n```\n{txt.read_text().rstrip()}\n```\n")
    return (f"!!! note \"Not measured yet\"\n    No `docs/benchmarks/{name}.json` or `.txt` exists: this section "
            f"fills itself in from the output of `benchmarks/{script}.py` once one is written there "
            f"(`python benchmarks/{script}.py --json docs/benchmarks/{name}.json`).\n")


# ------------------------------------------------------------------- tables and runs from the code

def _run_options_table() -> str:
    """The fields of granwave.RunOptions: name, unit, default, help (granwave.model.options.option_info)."""
    from granwave.model.options import option_info

    rows = ["| option (`RunOptions` field / file key) | unit | default | meaning |", "|---|---|---|---|"]
    for o in option_info():
        key = o.name if o.key == o.name else f"{o.name} / {o.key}"
        choices = " (" + " \\| ".join(o.choices) + ")" if o.choices else ""
        unit = {"1": "1 (relative)", "": "—"}.get(o.unit, o.unit)
        rows.append(f"| `{key}` | {_md(unit)} | `{o.default!r}` | {_md(o.help)}{choices} |")
    return "\n".join(rows) + "\n"


def _metrics_table() -> str:
    """The metrics (granwave.metrics.METRICS): name, unit, meaning, and whether a sweep stores it."""
    from granwave.metrics import HISTORY_OUTPUTS, METRICS, SCALAR_METRICS, metric_kinds, scalar_metrics
    from granwave.model.sensors import SENSOR_KINDS

    rows = ["| metric | unit | meaning | sweep output |", "|---|---|---|---|"]
    for m in METRICS.values():
        kinds = [k for k in metric_kinds(m.name) if m.name in scalar_metrics(k)]
        where = "history" if m.name in HISTORY_OUTPUTS else (
            "yes" if m.name in SCALAR_METRICS and len(kinds) == len(SENSOR_KINDS) else
            f"yes (sensor_kind {' / '.join(kinds)})" if kinds else "—")
        unit = {"1": "1", "": "—"}.get(m.unit, m.unit)
        rows.append(f"| `{m.name}` | {_md(unit)} | {_md(m.long_name)} | {where} |")
    return "\n".join(rows) + "\n"


def _materials_table() -> str:
    """The built-in materials (granwave.builtin_materials()), SI."""
    import granwave as gw

    rows = ["| name | material | density [kg/m^3] | E [GPa] | Poisson ratio | restitution e "
            "(on 440C) | gamma_w [kg/s] |", "|---|---|---|---|---|---|---|"]
    for m in gw.builtin_materials():
        def num(v, scale=1.0, fmt="{:.4g}"):
            return "—" if v is None else fmt.format(v * scale)
        rows.append(f"| `{m.name}` | {_md(m.long_name or '')} | {num(m.density)} | "
                    f"{num(m.youngs_modulus, 1e-9)} | {num(m.poisson_ratio)} | "
                    f"{num(getattr(m, 'restitution', None))} | {num(getattr(m, 'wall_damping', None))} |")
    return "\n".join(rows) + "\n"


def _shell(command: str) -> str:
    """Run a documented command (the venv's granwave first on PATH) in a scratch folder and show
    what it prints; a failing command fails the build."""
    import os
    import subprocess
    import sys
    import tempfile

    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
               COLUMNS="100", NO_COLOR="1")
    with tempfile.TemporaryDirectory(prefix="granwave-docs-") as tmp:
        res = subprocess.run(command, shell=True, cwd=tmp, env=env, capture_output=True, text=True,
                             timeout=300)
    if res.returncode != 0:
        raise RuntimeError(f"documented command failed ({res.returncode}): {command}\n{res.stderr}")
    out = (res.stdout + res.stderr).rstrip().replace(tmp, "DIR")
    return f"```console\n$ {command}\n{out}\n```\n"


def _python(path: str) -> str:
    """Show a snippet (docs/snippets/NAME.py) and what it prints when run, at build time; the test
    suite runs the same files (tests/test_docs.py). A failing snippet (an assert) fails the build."""
    import os
    import subprocess
    import sys
    import tempfile

    src = DOCS / path
    env = dict(os.environ, MPLBACKEND="Agg")
    with tempfile.TemporaryDirectory(prefix="granwave-docs-") as tmp:
        res = subprocess.run([sys.executable, str(src)], cwd=tmp, env=env, capture_output=True,
                             text=True, timeout=300)
    if res.returncode != 0:
        raise RuntimeError(f"documented snippet failed ({res.returncode}): {path}\n{res.stderr}")
    text = f"```python\n{src.read_text().rstrip()}\n```\n\nOutput (run when this page was built):\n\n"
    text += f"```text\n{res.stdout.rstrip()}\n```\n"
    if res.stderr.strip():
        text += f"\nOn stderr (warnings):\n\n```text\n{res.stderr.rstrip()}\n```\n"
    return text


_MARKER_RE = re.compile(r"^<!-- granwave-docs:(?P<kind>run-options|materials|metrics|shell|python) ?(?P<arg>.*?) -->$",
                        re.M)


def _expand(m: re.Match) -> str:
    kind, arg = m["kind"], m["arg"].strip()
    if kind == "run-options":
        return _run_options_table()
    if kind == "materials":
        return _materials_table()
    if kind == "metrics":
        return _metrics_table()
    if kind == "python":
        return _python(arg)
    return _shell(arg)


# ---------------------------------------------------------------------------------------- hooks

_generated: dict[str, str] = {}


def on_config(config, **kwargs):
    """Generate the pages and hang the API pages under the ``API reference`` nav entry."""
    _generated.clear()
    _generated[CLI_PAGE] = _cli_markdown()
    pkg = _griffe_package()
    modules = _public_modules()
    _generated[f"{API_DIR}/index.md"] = _api_index(modules, pkg)
    for m in modules:
        _generated[f"{API_DIR}/{m}.md"] = _api_page(pkg, m)

    api_nav = [{"Overview": f"{API_DIR}/index.md"}] + [{m: f"{API_DIR}/{m}.md"} for m in modules]

    def expand(items):
        for i, item in enumerate(items):
            if isinstance(item, dict):
                for k, v in item.items():
                    if v == f"{API_DIR}/index.md":
                        items[i] = {k: api_nav}
                    elif isinstance(v, list):
                        expand(v)

    if config.get("nav"):
        expand(config["nav"])
    return config


def on_files(files: Files, config, **kwargs) -> Files:
    for uri, content in _generated.items():
        existing = files.get_file_from_path(uri)
        if existing is not None:
            files.remove(existing)
        files.append(File.generated(config, uri, content=content))
    return files


def on_page_markdown(markdown: str, page, config, files, **kwargs) -> str:
    from granwave.vocabulary import docs as vocabulary_docs

    markdown = vocabulary_docs.update(markdown)  # (the vocabulary's tables: paths, aliases, keys)
    markdown = _BENCH_RE.sub(lambda m: _bench_include(m["name"]), markdown)
    return _MARKER_RE.sub(_expand, markdown)
