"""The house: granwave's layers contract (pyproject.toml, import-linter) holds, and the old module
paths still import, as the same modules, with a deprecation warning."""

from __future__ import annotations

import importlib
import subprocess
import sys
import tomllib
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _lint_imports() -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("lint-imports")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "importlinter.cli"]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)


def test_layers_contract_is_kept():
    """Every import points down the layers and no package has an import cycle (lint-imports)."""
    got = _lint_imports()
    assert got.returncode == 0, got.stdout[-3000:] + got.stderr[-2000:]
    assert "2 kept, 0 broken" in got.stdout


def test_contract_covers_every_layer():
    """The layers contract is exhaustive: a new top-level module must be given a layer."""
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    layers = next(c for c in cfg["contracts"] if c["type"] == "layers")
    assert layers["exhaustive"] is True
    named = {m.strip() for layer in layers["layers"] for m in layer.split("|")}
    assert {"core", "model", "config", "results", "metrics", "solver", "analysis", "study",
            "present"} <= named


def test_contract_fails_on_an_upward_import(tmp_path):
    """The check can fail: a copy of the package with one upward import breaks the contract."""
    import shutil

    src = tmp_path / "src"
    shutil.copytree(ROOT / "src" / "granwave", src / "granwave",
                    ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    bad = src / "granwave" / "core" / "errors.py"
    bad.write_text(bad.read_text() + "\nfrom granwave.solver import simulate as _up  # noqa\n")
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    exe = Path(sys.executable).with_name("lint-imports")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "importlinter.cli"]
    got = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=120,
                         env={"PYTHONPATH": str(src), "PATH": ""})
    assert got.returncode != 0
    assert "granwave.core is not allowed to import granwave.solver" in got.stdout


@pytest.mark.parametrize("old", ["granwave.chain", "granwave.media.wall", "granwave.sensors",
                                 "granwave.inverse.mcmc", "granwave.parameters"])
def test_old_module_paths_still_import(old):
    from granwave._moved import new_name

    new = importlib.import_module(new_name(old))
    sys.modules.pop(old, None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = importlib.import_module(old)
    assert got is new
    assert any(issubclass(w.category, DeprecationWarning) and new.__name__ in str(w.message) for w in caught)


#: where an import inside a function needs no reason: the command line, explore and the plots
#: import their heavy dependencies when a command or a figure asks for them
_LAZY_FREE = ("present/", "plotting.py")


def function_level_imports(root: Path) -> list[tuple[str, int, str]]:
    """(file, line, text) of every import inside a function under ``root`` (a package folder),
    outside :data:`_LAZY_FREE`, whose statement carries no ``#`` comment on any of its lines."""
    import ast
    import io
    import tokenize

    found = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        if rel.startswith(_LAZY_FREE):
            continue
        text = path.read_text()
        commented = {tok.start[0] for tok in tokenize.generate_tokens(io.StringIO(text).readline)
                     if tok.type == tokenize.COMMENT}
        for fn in ast.walk(ast.parse(text)):
            if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            for node in ast.walk(fn):
                if isinstance(node, ast.Import | ast.ImportFrom) and \
                        not commented & set(range(node.lineno, node.end_lineno + 1)):
                    found.append((rel, node.lineno, text.splitlines()[node.lineno - 1].strip()))
    return sorted(set(found))


def test_function_level_imports_say_why():
    """An import inside a function (outside present/ and plotting.py) must buy start-up time or
    break a cycle, and say so in a trailing comment: ``# (lazy: scipy costs 0.2 s at import)``."""
    bare = function_level_imports(ROOT / "src" / "granwave")
    assert not bare, "function-level imports without a reason:\n" + "\n".join(
        f"  src/granwave/{f}:{n}: {t}" for f, n, t in bare)


def test_the_import_check_can_fail(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "present").mkdir(parents=True)
    (pkg / "a.py").write_text("def f():\n    import json\n    return json\n\n\n"
                              "def g():\n    import scipy  # (lazy: 0.1 s)\n    return scipy\n")
    (pkg / "present" / "b.py").write_text("def f():\n    import json\n    return json\n")
    assert function_level_imports(pkg) == [("a.py", 2, "import json")]
