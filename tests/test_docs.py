"""The documentation site's executable parts (issue 14, section 1).

Every tutorial (docs/tutorials/*.py, jupytext percent format) and snippet (docs/snippets/*.py) runs
as a script, with its own asserts, as `make docs` executes them; every ``python`` code block of the
hand-written pages runs too; and the generated references (docs/_hooks/granwave_docs.py) cover
the whole command line and every public module. Each script runs in a fresh interpreter in a
scratch folder, with under-resolved runs turned into errors as in the rest of the suite.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parent.parent / "docs"
TUTORIALS = sorted((DOCS / "tutorials").glob("*.py"))
SNIPPETS = sorted((DOCS / "snippets").glob("*.py"))
# hand-written pages whose python blocks are examples to run (the others show fragments)
PAGES = ["getting-started.md", "model.md", "media.md", "numerics.md"]


def run_script(path: Path, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg")
    res = subprocess.run([sys.executable, "-W", "error::granwave.core.errors.UnderResolvedWarning", str(path)],
                         cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert res.returncode == 0, f"{path.name} failed:\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    return res


def test_the_four_tutorials_exist():
    names = {p.stem for p in TUTORIALS}
    assert {"t1_walls", "t2_rod_composite", "t3_sweep", "t4_measured"} <= names
    for p in TUTORIALS:
        text = p.read_text()
        assert "# %% [markdown]" in text, f"{p.name}: not a jupytext percent notebook"
        assert re.search(r"^assert ", text, re.M), f"{p.name}: a tutorial checks its result"


@pytest.mark.parametrize("path", TUTORIALS, ids=[p.stem for p in TUTORIALS])
def test_tutorial_runs_as_a_script(path, tmp_path):
    run_script(path, tmp_path)


@pytest.mark.parametrize("path", SNIPPETS, ids=[p.stem for p in SNIPPETS])
def test_snippet_runs(path, tmp_path):
    run_script(path, tmp_path)


def python_blocks(page: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", (DOCS / page).read_text(), re.M | re.S)


@pytest.mark.parametrize("page", PAGES)
def test_python_blocks_of_the_pages_run(page, tmp_path):
    blocks = python_blocks(page)
    assert blocks, f"{page} has no python example"
    script = tmp_path / "blocks.py"
    script.write_text("\n\n".join(blocks))
    run_script(script, tmp_path)


def test_every_page_of_the_nav_exists():
    nav_text = (DOCS.parent / "mkdocs.yml").read_text().split("\nnav:\n", 1)[1]
    nav = re.findall(r":\s*([\w/.-]+\.(?:md|py))\s*$|^\s*-\s*([\w/.-]+\.(?:md|py))\s*$", nav_text, re.M)
    pages = [a or b for a, b in nav]
    assert "validation.md" in pages and "sweeps.md" in pages and "inverse.md" in pages
    generated = {"reference/cli.md", "reference/api/index.md"}
    for page in pages:
        assert page in generated or (DOCS / page).exists(), page
    assert not (DOCS / "reference").exists(), "the references are generated at build time, not committed"


# ---------------------------------------------------------------------------- the generated parts

@pytest.fixture(scope="module")
def hook():
    pytest.importorskip("mkdocs", reason="the docs extra (pip install -e '.[docs]')")
    spec = importlib.util.spec_from_file_location("granwave_docs_hook", DOCS / "_hooks" / "granwave_docs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_cli_reference_has_every_command_and_option(hook):
    import typer

    from granwave.present.cli import app

    text = hook._cli_markdown()
    root = typer.main.get_command(app)
    seen = 0

    def walk(cmd, ctx):
        nonlocal seen
        assert f"`{ctx.command_path}`" in text, ctx.command_path
        for p in cmd.get_params(ctx):
            for opt in getattr(p, "opts", []):
                if opt.startswith("-"):
                    assert re.search(rf"`[^`]*{re.escape(opt)}\b[^`]*`", text), (ctx.command_path, opt)
                    seen += 1
        if hasattr(cmd, "list_commands"):
            for name in cmd.list_commands(ctx):
                sub = cmd.get_command(ctx, name)
                walk(sub, sub.context_class(sub, info_name=name, parent=ctx))

    walk(root, root.context_class(root, info_name="granwave"))
    assert seen > 50
    # units in their own column, from the options' help
    assert re.search(r"\| `--t-end QUANTITY` \| option \| s \(unit suffixes work\) \|", text)
    assert re.search(r"\| `--wall-modulus QUANTITY` \| option \| Pa \(unit suffixes work\) \|", text)
    assert re.search(r"\| `--gravity [^`]*` \| option \| m/s\^2", text)


def test_api_reference_has_every_public_module(hook):
    import importlib
    import pkgutil

    import granwave

    modules = hook._public_modules()
    for info in pkgutil.iter_modules(granwave.__path__, "granwave."):
        if info.name.rsplit(".", 1)[1].startswith("_"):
            continue
        if info.name in hook.LAYERS:  # a layer package: each of its modules has its page
            for sub in pkgutil.iter_modules(importlib.import_module(info.name).__path__, info.name + "."):
                if not sub.name.rsplit(".", 1)[1].startswith("_") and sub.name != "granwave.present.cli":
                    assert sub.name in modules, sub.name
        else:
            assert info.name in modules, info.name
    pkg = hook._griffe_package()
    page = hook._api_page(pkg, "granwave")
    assert "::: granwave" in page and "granwave.solver.simulate.simulate" in page
    assert "## `granwave.study.sweep.run`" in hook._api_page(pkg, "granwave.study.sweep")


def test_benchmark_include(hook, tmp_path, monkeypatch):
    note = hook._bench_include("no_such_benchmark")
    assert "Not measured yet" in note
    if (DOCS / "benchmarks" / "bench_fit.json").exists():
        table = hook._bench_include("bench_fit")
        assert "| case |" in table and "PTFE wall" in table
    assert "| `a` | 1 |" in hook._generic_table({"a": 1, "rows": [{"x": 1.5}]})
