"""The studies of Sec. V: structure on reduced grids, regression against paper_values.toml, CLI.

The regression tests hold granwave to the documented state of ``paper_values.toml``: every entry
without ``known_disagreement`` must agree within its tolerance, and every entry with one must
still disagree (if it starts to agree, the data file and docs/validation.md are out of date).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

import granwave as gw
from granwave.analysis import theory
from granwave.present.cli import app
from granwave.study.studies import STUDIES, StudySetup, fig3, fig4, fig7, get_study
from granwave.study.studies import paper as P
from granwave.study.studies.reproduce import run_study, write_csv

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()

#: studies cheap enough to run on their full paper grid in the regression tests (< 1 s each)
CHEAP = ("fig3", "fig5", "fig6", "fig7", "fig8", "fig9", "fig10")
#: the rest (fig4: 64 moduli; table2: Eq. 16 root finding and speed scans), marked slow
SLOW = ("fig4", "table2")

# ------------------------------------------------------------------------------------------------
# the data file
# ------------------------------------------------------------------------------------------------


def test_paper_values_are_complete_and_justified():
    values = P.paper_values()
    assert len(values) >= 60
    assert len({v.id for v in values}) == len(values)
    for v in values:
        assert v.study in STUDIES, v.id
        assert v.source and v.quote and v.quantity, v.id
        assert all(k in P.KINDS for k in v.kind.split("+")), v.id
        if v.expected is None:
            assert v.tolerance_reason, f"{v.id}: a tolerance needs its justification"
            assert (v.rel_tol or 0) >= 0 and (v.abs_tol or 0) >= 0
        if v.known_disagreement is not None:
            assert len(v.known_disagreement) > 40, f"{v.id}: say why it disagrees"
    for name in STUDIES:
        notes = P.study_notes(name)
        assert notes.get("title") and notes.get("discussion"), name
        # (a study beyond the paper, e.g. "laws", compares with the measured numbers itself)
        assert P.paper_values(name) or not get_study(name).COMPARES_WITH_PAPER, \
            f"{name} has no paper values"
    kinds = {k for v in values for k in v.kind.split("+")}
    assert kinds == set(P.KINDS)


def test_paper_values_cover_the_numbers_of_the_text():
    """The headline numbers of Sec. V and the Appendix are all in the file."""
    numbers = {v.value for v in P.paper_values() if v.value is not None}
    numbers |= {x for v in P.paper_values() if v.range is not None for x in v.range}
    for x in (0.483e-3, 0.616e-3, 0.770, 0.421, 57.0, 0.101, 0.470e-3, 0.455e-3, 0.428, 0.769,
              0.619e-3, 0.821e-3, 0.46e-3, 0.47e-3, 0.40, 0.46, 0.44e-3, 0.45e-3, 0.73, 0.78,
              0.28e-6, 8.2e-6, 120e-6, 100e9, 4.39e-6, 16.66e-6, 85e-6, 241e-6, 450e-6, 561e-6,
              4.582, 3.218, 2.361, 0.817, 34.05, 0.602, 16.51):
        assert any(math.isclose(x, n, rel_tol=1e-9) for n in numbers), x


def test_evaluate_kinds_of_reference():
    base = {"id": "t", "study": "fig3", "metric": "m", "quantity": "q", "kind": "numerical",
            "source": "s", "quote": "q", "unit": "ms", "rel_tol": 0.05, "tolerance_reason": "r"}
    val = P.PaperValue(value=1.0e-3, **base)
    assert P.evaluate(val, 1.04e-3).within and not P.evaluate(val, 1.06e-3).within
    assert not P.evaluate(val, float("nan")).within
    assert not P.evaluate(val, None).within and P.evaluate(val, None).status == "not computed"
    rng = P.PaperValue(range=(1e-3, 2e-3), **base)
    assert P.evaluate(rng, [0.96e-3, 2.05e-3]).within
    assert not P.evaluate(rng, [0.9e-3, 1.5e-3]).within
    up = P.PaperValue(value=1e-3, bound="upper", **base)
    assert P.evaluate(up, 0.2e-3).within and not P.evaluate(up, 1.2e-3).within
    claim = P.PaperValue(**{**base, "expected": True})
    assert P.evaluate(claim, True).within and not P.evaluate(claim, False).within
    known = P.PaperValue(value=1.0e-3, known_disagreement="x" * 50, **base)
    c = P.evaluate(known, 2e-3)
    assert c.status == "no (known)" and c.as_documented
    assert P.evaluate(known, 1e-3).status.startswith("yes (listed")


# ------------------------------------------------------------------------------------------------
# every study on a reduced grid: structure
# ------------------------------------------------------------------------------------------------

DIMS = {"fig3": "wall", "fig4": "modulus", "fig5": "wall", "fig6": "material", "fig7": "height",
        "fig8": "upper_height", "fig9": "lower_height", "fig10": "sensor", "table2": "material",
        "laws": "variant"}


@pytest.mark.parametrize("name", list(STUDIES))
def test_study_runs_on_a_reduced_grid(name):
    import matplotlib.pyplot as plt

    mod = get_study(name)
    ds = mod.run(moduli=[5e9, 50e9, 200e9]) if name == "fig4" else mod.run(quick=True)
    assert isinstance(ds, xr.Dataset)
    assert ds.attrs["study"] == name and ds.attrs["granwave_version"] == gw.__version__
    json.loads(ds.attrs["config"])
    assert DIMS[name] in ds.dims
    for var in ds.data_vars.values():
        assert "units" in var.attrs and "long_name" in var.attrs
    metrics = mod.metrics(ds)
    assert metrics and all(isinstance(k, str) for k in metrics)
    comps = P.compare(name, metrics, strict=False)
    assert len(comps) == len(P.paper_values(name))
    fig = mod.plot(ds)
    assert fig.axes
    plt.close(fig)


def test_default_grids_are_those_of_the_issue():
    e = fig4.default_moduli()
    assert e.size >= 60 and e[0] == pytest.approx(1e9) and e[-1] == pytest.approx(300e9)
    assert np.allclose(np.diff(np.log(e)), np.log(e[1] / e[0]))
    assert len(fig7.HEIGHTS) == 14
    assert fig7.HEIGHTS[0] == pytest.approx(6.35e-3) and fig7.HEIGHTS[-1] == pytest.approx(0.6096)
    assert get_study("fig8").HEIGHTS[0] == pytest.approx(6.35e-3)
    assert get_study("fig8").HEIGHTS[-1] == pytest.approx(101.6e-3)
    assert get_study("fig9").HEIGHTS[0] == pytest.approx(9.525e-3)
    assert get_study("fig9").HEIGHTS[-1] == pytest.approx(152.4e-3)


def test_studies_accept_a_user_set_up():
    """Own chain, striker and simulation options; the configuration is recorded."""
    chain = gw.Chain.uniform(12, radius=3e-3)
    ds = get_study("fig3").run(["aluminum_6061"], chain=chain, sensor=4,
                               striker=gw.Striker(velocity=0.3), gravity=False, t_end=1.0e-3)
    cfg = json.loads(ds.attrs["config"])
    assert cfg["chain"]["radii_m"] == [3e-3] * 12 and cfg["simulate_options"] == {"gravity": 0.0}
    assert cfg["run_options"]["sensors"] == [4] and cfg["run_options"]["t_end"] == 1.0e-3
    assert float(ds.psw_tof_eq10_s.values[0]) == pytest.approx(theory.psw_time_of_flight(
        chain, gw.Wall("aluminum_6061"), gw.Striker(velocity=0.3), 4))
    with pytest.raises(ValueError, match="unknown run option.*gravitee"):
        get_study("fig7").run(quick=True, gravitee=False)


def test_study_setup_object_is_the_keywords():
    """One set-up object; the keywords are a thin layer over it and override its fields."""
    chain = gw.Chain.uniform(12, radius=3e-3)
    striker = gw.Striker(velocity=0.3)
    setup = StudySetup(chain=chain, striker=striker, sensor=4, t_end=1.0e-3,
                       options={"gravity": 0})
    a = fig3.run(["aluminum_6061"], setup=setup)
    b = fig3.run(["aluminum_6061"], chain=chain, striker=striker, sensor=4, t_end=1.0e-3,
                 gravity=False)
    xr.testing.assert_identical(a, b)
    c = fig3.run(["aluminum_6061"], setup=setup, sensor=5, clip=False)
    cfg = json.loads(c.attrs["config"])
    assert c.attrs["sensor"] == 5 and cfg["simulate_options"] == {"gravity": 0.0, "clip": False}
    assert StudySetup(options=gw.RunOptions(method="verlet")).options == {"method": "verlet"}
    assert setup.replace(t_end=2e-3).t_end == 2e-3 and setup.t_end == 1e-3


@pytest.mark.parametrize(
    ("make", "message"),
    [(lambda: StudySetup(options={"gravitee": 0}), "unknown run option"),
     (lambda: StudySetup(options={"gravity": -1.0}), "gravity must be"),
     (lambda: StudySetup(options={"method": "euler"}), "method must be one of"),
     (lambda: StudySetup(options={"t_end": 1e-3}), "set by the study"),
     (lambda: StudySetup(sensor=0), "sensor must be"),
     (lambda: StudySetup(t_end=-1.0), "t_end must be"),
     (lambda: StudySetup(chain="steel"), "chain must be"),
     (lambda: StudySetup().replace(sensors=(3,)), "unknown study set-up field"),
     (lambda: fig7.run(quick=True, sensors=(3,)), "set by the study"),
     (lambda: get_study("table2").run(quick=True, chain=gw.Chain.uniform(3)), "uses only")],
)
def test_study_setup_errors_name_the_option(make, message):
    with pytest.raises(gw.InputError, match=message):
        make()


def test_study_numbers_are_the_metrics_module_s():
    """Every study number is computed by granwave.analysis and described by granwave.metrics."""
    from granwave.metrics import METRICS, RUN_METRICS, WAVE_METRICS

    rod = gw.Rod("steel_440c", 0.1, 9.525e-3)
    ds = fig7.run([0.1])
    direct = gw.simulate(medium=rod, sensors=(7,), record="all")
    expected = {**gw.analysis.detect_waves(direct, 7).metrics(), **gw.analysis.run_metrics(direct)}
    for name in WAVE_METRICS + RUN_METRICS:
        assert ds[name].attrs == METRICS[name].attrs, name
        want = math.nan if expected[name] is None else expected[name]
        assert float(ds[name].values[0]) == pytest.approx(want, nan_ok=True), name
    assert fig7.metrics(ds)["max_bead_displacement_m"] == gw.analysis.max_bead_displacement(direct)
    assert fig7.metrics(ds)["max_medium_displacement_m"] == \
        gw.analysis.max_medium_displacement(direct)
    walls = get_study("fig5").run(["steel_440c"])
    steel = gw.simulate(medium=gw.Wall("steel_440c"), sensors=(), record="all")
    assert float(walls.max_last_bead_displacement_m[0]) == \
        gw.analysis.max_last_bead_displacement(steel)
    assert (float(walls.wall_contact_start_s[0]), float(walls.wall_contact_end_s[0])) == \
        gw.analysis.wall_contact_interval(steel)


def test_fig8_and_fig9_are_one_composite_sweep():
    """The same stack reached from either sweep gives the same numbers."""
    fig8, fig9 = get_study("fig8"), get_study("fig9")
    assert fig8.STUDY.varied == "upper" and fig9.STUDY.varied == "lower"
    a = fig8.run([6.35e-3], lower_height=25.4e-3)
    b = fig9.run([25.4e-3], upper_height=6.35e-3)
    for name in ("psw_tof_s", "psw_ratio", "ssw_tof_s", "psw_tof_eq12_s", "ssw_tof_eq14_s"):
        assert float(a[name].values[0]) == float(b[name].values[0]), name
    assert json.loads(a.attrs["config"])["lower_height_m"] == 25.4e-3
    assert json.loads(b.attrs["config"])["upper_height_m"] == 6.35e-3


def test_study_netcdf_and_csv_round_trip(tmp_path):
    ds = get_study("fig6").run(quick=True)
    back = gw.open_result(gw.save(ds, tmp_path / "fig6.nc"))
    xr.testing.assert_allclose(back, ds)
    assert get_study("fig6").metrics(back) == pytest.approx(get_study("fig6").metrics(ds),
                                                           nan_ok=True)
    paths = write_csv(ds, tmp_path / "fig6")
    assert (tmp_path / "fig6.csv") in paths
    assert "psw_tof_s" in (tmp_path / "fig6.csv").read_text().splitlines()[0]


# ------------------------------------------------------------------------------------------------
# regression against the paper (documented state)
# ------------------------------------------------------------------------------------------------

_RUNS: dict[str, list[P.Comparison]] = {}


def _comparisons(name: str) -> dict[str, P.Comparison]:
    if name not in _RUNS:
        _RUNS[name] = run_study(name).comparisons
    return {c.ref.id: c for c in _RUNS[name]}


def _ids(names):
    return [v.id for n in names for v in P.paper_values(n)]


def _check(value_id: str) -> None:
    c = _comparisons(P.paper_value(value_id).study)[value_id]
    ref = c.ref
    detail = (f"{ref.quantity}: paper {ref.paper_text()}, granwave {c.granwave_text()}, "
              f"{c.difference}, tolerance {ref.tolerance_text()}")
    if ref.known_disagreement is None:
        assert c.within, f"disagrees with the paper: {detail}"
    else:
        assert not c.within, (f"documented as a disagreement but now agrees (update "
                              f"paper_values.toml and regenerate docs/validation.md): {detail}")


@pytest.mark.parametrize("value_id", _ids(CHEAP))
def test_paper_value(value_id):
    _check(value_id)


@pytest.mark.slow
@pytest.mark.parametrize("value_id", _ids(SLOW))
def test_paper_value_slow(value_id):
    _check(value_id)


def test_steel_and_ptfe_walls_against_the_paper_directly():
    """A few headline numbers, independently of the study machinery."""
    steel = gw.simulate(medium=gw.Wall("steel_440c"))
    ptfe = gw.simulate(medium=gw.Wall("ptfe"))
    s, p = gw.analysis.summary(steel), gw.analysis.summary(ptfe)
    assert s["psw_tof_s"] == pytest.approx(0.483e-3, rel=0.05)
    assert p["psw_tof_s"] == pytest.approx(0.616e-3, rel=0.05)
    assert s["ssw_tof_s"] is None and p["ssw_tof_s"] is not None
    u = steel.displacement.sel(bead=20)
    assert float((u - u[0]).max()) == pytest.approx(4.39e-6, rel=0.05)


# ------------------------------------------------------------------------------------------------
# command line
# ------------------------------------------------------------------------------------------------


def test_cli_reproduce_fig3_writes_figure_data_and_report(tmp_path):
    out = tmp_path / "rep"
    res = runner.invoke(app, ["reproduce", "fig3", "--out", str(out), "--no-progress"])
    assert res.exit_code == 0, res.output
    for name in ("fig3.png", "fig3.pdf", "fig3.nc", "fig3.csv", "report.md"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "fig3.png").stat().st_size > 10_000
    assert gw.open_result(out / "fig3.nc").sensor_force.dims == ("wall", "time")
    report = (out / "report.md").read_text()
    assert "| quantity | kind | source | paper | granwave | difference | tolerance | within? |" \
        in report
    assert "NO (unexpected)" not in report
    assert str(tmp_path) not in report


def test_cli_reproduce_writes_the_validation_document(tmp_path):
    doc = tmp_path / "docs" / "validation.md"
    doc.parent.mkdir()  # the command line checks its output paths first (no folder is made)
    res = runner.invoke(app, ["reproduce", "fig7", "table2", "--quick", "--out",
                              str(tmp_path / "out"), "--doc", str(doc), "--no-progress"])
    assert res.exit_code == 0, res.output
    text = doc.read_text()
    assert (tmp_path / "docs" / "validation" / "fig7.png").exists()
    assert "](validation/fig7.png)" in text and "## Tolerances" in text
    assert P.study_notes("fig7")["discussion"][:60] in text
    assert str(tmp_path) not in text


def test_validation_document_is_generated_and_current():
    """docs/validation.md exists, is generated, and lists every entry of the data file."""
    doc = ROOT / "docs" / "validation.md"
    text = doc.read_text("utf-8")
    assert "GENERATED by `granwave reproduce" in text
    missing = [v.id for v in P.paper_values() if f"`{v.id}`" not in text]
    assert not missing, f"regenerate docs/validation.md (missing {missing[:5]})"
    assert "NO (unexpected)" not in text
    figures = ROOT / "docs" / "validation"
    total = sum(p.stat().st_size for p in figures.glob("*.png"))
    assert {p.stem for p in figures.glob("*.png")} >= set(STUDIES)
    assert total < 3_000_000


THEORY_KEYS = {"chain_stiffness", "wall_stiffness", "critical_modulus_pa", "contact_time_s",
               "transit_time_s", "psw_tof_s", "ssw_tof_s", "characteristic_length_m"}


def test_cli_theory_json():
    res = runner.invoke(app, ["theory", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert THEORY_KEYS <= set(data)
    pred = theory.predict(gw.Chain.uniform(20), gw.Wall("steel_440c"), gw.Striker(), 7)
    assert data["psw_tof_s"] == pytest.approx(pred["psw_tof_s"])
    assert data["ssw_tof_s"] is None
    res = runner.invoke(app, ["theory", "--layers", "steel_440c:6.35mm,ptfe:25.4mm", "--json"])
    layered = json.loads(res.stdout)
    assert layered["ssw_tof_s"] > layered["psw_tof_s"] > 0
    rod = json.loads(runner.invoke(app, ["theory", "--rod", "steel_440c", "--length", "0.3",
                                         "--json"]).stdout)
    assert rod["characteristic_length_m"] == pytest.approx(0.101, rel=0.01)
    soft = json.loads(runner.invoke(app, ["theory", "--wall-modulus", "5GPa", "--velocity",
                                          "0.6", "--json"]).stdout)
    assert soft["contact_time_s"] > data["contact_time_s"]


def test_cli_calibrate_round_trip():
    res = runner.invoke(app, ["calibrate", "restitution", "--material", "ptfe", "--damping",
                              "16.51", "--speed", "0.443", "--json"])
    assert res.exit_code == 0, res.output
    e = json.loads(res.stdout)["restitution"]
    assert 0.5 < e < 0.7
    res = runner.invoke(app, ["calibrate", "damping", "--material", "ptfe", "--restitution",
                              repr(e), "--speed", "0.443", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["damping_kg_per_s"] == pytest.approx(16.51, rel=1e-6)


def test_cli_calibrate_chain_damping_recovers_gamma(tmp_path):
    sensors = tuple(range(2, 27, 2))
    ds = gw.simulate(gw.Chain.uniform(28), gw.Wall("steel_440c"), t_end=0.6e-3, sensors=sensors,
                     output_interval=1e-6, record="sensors")
    f = ds.sensor_force.values
    path = tmp_path / "profiles.csv"
    lines = ["time_s," + ",".join(f"bead_{s}" for s in sensors)]
    lines += [f"{t:.9g}," + ",".join(f"{x:.6g}" for x in row)
              for t, row in zip(ds.time.values, f, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    res = runner.invoke(app, ["calibrate", "chain-damping", str(path), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["chain_damping_kg_per_s"] == pytest.approx(gw.PAPER_CHAIN_DAMPING, rel=1e-3)
    assert out["standard_error_kg_per_s"] >= 0 and out["beads"] == list(sensors)


@pytest.mark.parametrize(
    ("args", "message"),
    [(["reproduce", "fig99", "--out", "unused"], "unknown study"),
     (["theory", "--sensor", "30"], "--sensor 30 out of range"),
     (["theory", "--wall", "unobtainium"], "unknown material"),
     (["calibrate", "restitution", "--material", "ptfe", "--damping", "-1"], "damping"),
     (["calibrate", "damping", "--material", "steel", "--restitution", "1.5"], "restitution"),
     (["calibrate", "chain-damping", "no_such_file.csv"], "no such file")],
)
def test_cli_errors_are_one_line(args, message, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "granwave.present.cli", *args], capture_output=True,
                          text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in proc.stderr
