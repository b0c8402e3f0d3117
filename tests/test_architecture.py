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
