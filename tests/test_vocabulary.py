"""The vocabulary (granwave.vocabulary): one table of quantities, and what is generated from it.

Every run-file key and sweep path is a row; the run files, the sweep and fit paths, the command
line and the docs' tables agree with it; old spellings are aliases; feature names are metric names;
reading a run file never imports the solver or the analysis.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from granwave.config import DEFAULTS, MODEL_OPTIONS, build_run
from granwave.config import paths as P
from granwave.core.errors import InputError
from granwave.model.options import RunOptions, option_info
from granwave.vocabulary import (
    FEATURE_ALIASES,
    aliases,
    by_key,
    by_path,
    canonical_feature,
    label,
    quantities,
    quantity,
)
from granwave.vocabulary import docs as D

DOCS = Path(__file__).resolve().parent.parent / "docs"


def test_every_run_file_key_is_one_row():
    keys = [q.key for q in quantities() if q.key]
    assert len(keys) == len(set(keys))
    assert set(keys) == set(DEFAULTS)
    paths = [q.path for q in quantities()]
    assert len(paths) == len(set(paths))
    assert [o.name for o in MODEL_OPTIONS] == [q.key for q in quantities() if q.group == "model"]
    assert [q.field for q in quantities() if q.group == "run"] == [o.name for o in option_info()]


def test_rows_carry_what_the_front_ends_need():
    for q in quantities():
        assert q.kind in ("float", "int", "str", "bool", "material", "sensors", "gravity"), q
        assert q.label or q.help, q
        if q.key:
            assert q.flag == "--" + q.key.replace("_", "-")
        if q.widget is not None:
            assert q.widget.kind in ("slider", "int", "float", "select", "checkbox", "text"), q


def test_aliases_are_the_old_spellings_and_resolve_to_the_same_parameter():
    al = aliases()
    for old in ("wall_modulus", "beads", "velocity", "drop_height", "bead_radius", "t_end"):
        assert old in al
    assert al["wall_modulus"] == "medium.youngs_modulus"
    assert P.ALIASES == {k: v for k, v in al.items() if v in P.PATHS}  # (the models' aliases)
    for old, path in al.items():
        a, b = P.parameter(old), P.parameter(path)
        assert (a.kind, a.unit, a.description, a.order) == (b.kind, b.unit, b.description, b.order)
        assert a.path == old and b.path == path
    run = build_run({"wall_modulus": "20GPa", "velocity": 0.3})
    for old, path in al.items():
        assert P.current_value(run, old) == P.current_value(run, path)
    assert P.current_value(run, "options.t_end") == 1.5e-3
    assert P.apply(run, {"options.t_end": 1e-3}).options.t_end == 1e-3


def test_the_range_is_what_the_run_file_and_run_options_refuse():
    for key in ("length", "radius", "bead_radius", "drop_height", "velocity", "wall_modulus"):
        q = by_key()[key]
        assert q.range_text == "> 0"
        table = {"rod": "steel_440c", "length": 0.1} if key in ("length", "radius") else {}
        with pytest.raises(InputError, match=f"{key} must be > 0 {q.unit}"):
            build_run({**table, key: -1.0})
    for q in quantities():
        if q.group != "run" or q.low is None or q.kind == "sensors":
            continue
        bad = q.low if q.low_open else q.low - 1.0
        with pytest.raises(InputError):
            RunOptions(**{q.field: bad})
        if q.high is not None:
            with pytest.raises(InputError):
                RunOptions(**{q.field: 2 * q.high})
    assert by_key()["accuracy"].range_text == "in (0, 0.1]"
    with pytest.raises(InputError, match="accuracy must be in"):
        by_key()["accuracy"].check(0.5)


def test_labels_of_sweep_and_fit_quantities():
    assert label("medium.youngs_modulus", "GPa") == \
        "E of the material the last bead touches (wall / rod / top layer) [GPa]"
    assert label("wall_modulus") == label("medium.youngs_modulus")
    assert label("medium.layers[1].length", "mm") == "thickness of layer 1 (top layer first) [mm]"
    assert label("chain.beads") == "number of beads N"
    assert label("not.a.path", "m") == "not.a.path [m]"
    assert quantity("medium.layers[2].youngs_modulus").unit == "Pa"
    with pytest.raises(KeyError):
        quantity("medium.layers[2].colour")


@pytest.mark.parametrize("page", ["sweeps.md", "inverse.md", "getting-started.md"])
def test_docs_tables_are_the_generated_ones(page):
    """The docs hook fills each block with the vocabulary's table; the pages commit none by hand."""
    text = (DOCS / page).read_text("utf-8")
    found = D.blocks(text)
    assert found, f"{page} has no generated vocabulary table"
    assert all(body == "" for _, body in found), f"docs/{page}: a generated table was written by hand"
    filled = D.blocks(D.update(text))
    assert [n for n, _ in filled] == [n for n, _ in found]
    for name, body in filled:
        assert body == D.table(name) and body.count("\n") > 3


def test_sweep_paths_table_lists_every_path():
    text = D.table("paths")
    for path, q in by_path().items():
        if q.setter is not None and "." in path:
            assert f"`{path}`" in text


def test_feature_names_are_metric_names():
    from granwave.analysis.features import FEATURES
    from granwave.metrics import METRICS

    assert all(f in METRICS for f in FEATURES)
    assert canonical_feature("incident_peak") == "incident_peak_N"
    for new in FEATURE_ALIASES.values():
        assert new.removesuffix("_err") in FEATURES


def test_a_fit_file_with_old_feature_names_reads():
    from granwave.study.inverse.spec import _data

    old = _data({"strikes": [{"psw_tof_s": 6.4e-4, "incident_peak": 40.0},
                             {"psw_tof_s": 6.5e-4, "incident_peak": 41.0}]}, Path("."))
    assert old.features == ("psw_tof_s",)


def test_simulate_takes_a_run_and_refuses_a_second_model():
    import granwave as gw
    from granwave.solver.simulate import prepare_run

    run = build_run({"beads": 5, "t_end": "0.2ms", "sensor": 3})
    prep = prepare_run(run, t_end=1e-4)
    assert prep.chain.n_beads == 5 and prep.options.t_end == 1e-4 and prep.sensors == (3,)
    with pytest.raises(InputError, match="a Run carries"):
        gw.simulate(run, gw.Wall("ptfe"))
    assert not hasattr(run, "simulate")


def test_reading_a_run_file_runs_no_simulation(tmp_path):
    """A restitution material is calibrated by the model's physics: config imports neither the
    solver nor the analysis."""
    f = tmp_path / "run.toml"
    f.write_text('wall = "soft"\n[materials.soft]\ndensity = 1200\nyoungs_modulus = "3GPa"\n'
                 'poisson_ratio = 0.35\nrestitution = 0.8\nrestitution_speed = 0.44\n')
    code = ("import sys; from granwave.config import build_run, read_run_file; "
            f"t, m = read_run_file({str(f)!r}); r = build_run(t, m); "
            "print(r.medium.material.wall_damping > 0, "
            "sorted(k for k in sys.modules if k.startswith(('granwave.solver', 'granwave.analysis'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["True", "[]"]


def test_the_docs_hook_fills_the_tables():
    import importlib.util

    pytest.importorskip("mkdocs", reason="the docs extra (pip install -e '.[docs]')")
    spec = importlib.util.spec_from_file_location("granwave_docs_hook", DOCS / "_hooks" / "granwave_docs.py")
    hook = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hook)
    out = hook.on_page_markdown((DOCS / "sweeps.md").read_text("utf-8"), None, None, None)
    assert D.table("paths") in out and D.table("aliases") in out


def test_the_config_attribute_uses_the_vocabulary_json_keys():
    """The run options' keys in a result's ``config`` attribute (``t_end_s``, ``gravity_m_per_s2``...)
    are the vocabulary's ``json_key``: the three spellings of a quantity are one row."""
    from granwave.solver.simulate import describe_run, prepare_run

    prep = prepare_run(build_run({"beads": 5, "sensor": 3, "t_end": "0.2ms"}))
    config = {**describe_run(prep), "dt_s": prep.dt, "accuracy": prep.accuracy}
    for q in quantities():
        if q.group == "run":
            assert q.json_key in config, q.json_key
    assert config[by_key()["t_end"].json_key] == 2e-4
    assert config[by_key()["precompression"].json_key] == 0.0


def test_the_docs_hook_lists_every_metric():
    import importlib.util

    pytest.importorskip("mkdocs", reason="the docs extra (pip install -e '.[docs]')")
    from granwave.metrics import METRICS

    spec = importlib.util.spec_from_file_location("granwave_docs_hook", DOCS / "_hooks" / "granwave_docs.py")
    hook = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hook)
    out = hook.on_page_markdown((DOCS / "sweeps.md").read_text("utf-8"), None, None, None)
    assert "granwave-docs:metrics" not in out
    for name in METRICS:
        assert f"| `{name}` |" in out, name
