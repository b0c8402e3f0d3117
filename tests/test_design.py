"""``granwave design``: the Fisher sd against exact posteriors, the ranking, 1/sqrt(n), bad files, the JSON.

The feature map here is a toy (``run_batch`` replaced by linear functions of the wall modulus, the
bead radius and ln v), so the tests are fast and the exact answer is known by a second method: a
grid over the unknown of the Gaussian posterior of the strikes' mean.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from granwave.config.paths import current_value
from granwave.core.errors import InputError
from granwave.present.cli import app
from granwave.study import design as D

E0 = 3.0e9  # [Pa] the toy's reference modulus


class _Point:
    def __init__(self, metrics):
        self.metrics = metrics


def _toy_batch(runs, threads=None):
    """Linear features: the PSW TOF and ratio in E (slopes times the bead radius over 4.76 mm) and ln v."""
    out = []
    for run in runs:
        e = current_value(run, "medium.youngs_modulus")
        k = run.chain.radii[0] / 4.76e-3
        lnv = math.log(run.striker.impact_velocity())
        out.append(_Point({"psw_tof_s": 6e-4 - k * 2e-14 * (e - E0) - 1e-4 * lnv,
                           "psw_ratio": 0.35 + k * 3e-11 * (e - E0) + 0.02 * lnv,
                           "ssw_tof_s": None, "ssw_ratio": None}))
    return out


@pytest.fixture
def toy(monkeypatch):
    monkeypatch.setattr(D, "run_batch", _toy_batch)


DETECTION = {"psw_tof_s": 3e-7, "psw_ratio": 1e-3}


def _table(**over) -> dict:
    d = {"materials": {"specimen": {"density": 1140, "youngs_modulus": "3GPa", "poisson_ratio": 0.4}},
         "base": {"wall": "specimen"},
         "unknowns": {"medium.youngs_modulus": {"range": ["1GPa", "5GPa"], "prior": "normal", "mean": "3GPa",
                                                "std": "0.4GPa"}},
         "candidates": {"strikes": [8]},
         "noise": {"speed_scatter": 0.0045, "detection": dict(DETECTION)},
         "design": {"coupling": "dc", "features": ["psw_tof_s", "psw_ratio"], "prior_points": 1}}
    for k, v in over.items():
        d[k] = v
    return d


def _exact_sd(n: int, slope: np.ndarray, cov: np.ndarray, prior_sd: float) -> float:
    """The posterior sd of E on a grid: Gaussian prior times the Gaussian likelihood of the mean of
    ``n`` strikes (covariance ``cov / n``) of the linear map ``slope x (E - E0)``; data at the map
    of E0 (the sd of a linear-Gaussian posterior does not depend on the data)."""
    e = np.linspace(E0 - 6 * prior_sd, E0 + 6 * prior_sd, 200_001)
    r = np.outer(e - E0, slope)
    q = np.einsum("ij,jk,ik->i", r, np.linalg.inv(cov / n), r)
    logp = -0.5 * q - 0.5 * ((e - E0) / prior_sd) ** 2
    p = np.exp(logp - logp.max())
    p /= p.sum()
    mean = float((p * e).sum())
    return math.sqrt(float((p * (e - mean) ** 2).sum()))


def test_fisher_sd_of_a_linear_map_is_the_exact_gaussian_posterior_sd(toy):
    spec = D.DesignSpec.from_dict(_table())
    got = D.sd_at(spec, {"medium.youngs_modulus": E0}, small_sample=False)[0]["expected_sd"]["medium.youngs_modulus"]
    slope = np.array([-2e-14, 3e-11])
    g = np.array([-1e-4, 0.02]) * 0.0045  # the speed scatter moves both features together
    cov = np.outer(g, g) + np.diag([DETECTION["psw_tof_s"] ** 2, DETECTION["psw_ratio"] ** 2])
    prior_sd = spec.unknowns[0].prior_std_unit() * (spec.unknowns[0].high - spec.unknowns[0].low)
    exact = _exact_sd(8, slope, cov, prior_sd)
    assert got == pytest.approx(exact, rel=2e-3)
    # and the data matter: the prior alone is far wider
    assert got < 0.2 * prior_sd


def test_ranking_orders_the_clearly_better_setup_first(toy):
    spec = D.DesignSpec.from_dict(_table(candidates={"bead_radius": ["2.38mm", "9.525mm"], "strikes": [5, 32]}))
    out = D.evaluate(spec)
    rows = out["setups"]
    assert [r["rank"] for r in rows] == [1, 2, 3, 4]
    # the toy's slopes grow with the bead radius: the big beads with many strikes are best
    assert out["best"] == {"bead_radius": "9.525mm", "strikes": 32}
    assert rows[-1]["setup"] == {"bead_radius": "2.38mm", "strikes": 5}
    sds = [r["expected_sd"]["medium.youngs_modulus"] for r in rows]
    assert sds == sorted(sds)


def test_more_strikes_shrink_the_sd_as_one_over_sqrt_n(toy):
    wide = {"medium.youngs_modulus": {"range": ["1GPa", "5GPa"]}}  # (uniform: the data outweigh it)
    spec = D.DesignSpec.from_dict(_table(unknowns=wide, candidates={"strikes": [10, 40, 160]}))
    rows = {r["setup"]["strikes"]: r for r in D.evaluate(spec)["setups"]}
    f = {n: rows[n]["fisher_sd"]["medium.youngs_modulus"] for n in rows}
    assert f[10] / f[40] == pytest.approx(2.0, rel=2e-3)
    assert f[40] / f[160] == pytest.approx(2.0, rel=2e-3)
    # the fit's Student-t widens small samples more: expected / fisher is sqrt(c(n)) and falls to 1
    for n in (10, 40, 160):
        c = D.small_sample_factor(n, 2, 1)[0]
        assert rows[n]["expected_sd"]["medium.youngs_modulus"] / f[n] == pytest.approx(math.sqrt(c), rel=2e-3)


def test_resolve_gives_the_fewest_strikes(toy):
    spec = D.DesignSpec.from_dict(_table(design={"coupling": "dc", "features": ["psw_tof_s", "psw_ratio"],
                                                 "prior_points": 1, "resolve": {"medium.youngs_modulus": "1%"}},
                                         unknowns={"medium.youngs_modulus": {"range": ["1GPa", "5GPa"]}}))
    row = D.evaluate(spec)["setups"][0]
    n = row["strikes_needed"]["medium.youngs_modulus"]
    rel = {}
    for m in (n - 1, n):  # (n is the first that resolves 1 % at 95 %; n - 1 does not)
        s = D.DesignSpec.from_dict(_table(candidates={"strikes": [m]},
                                          unknowns={"medium.youngs_modulus": {"range": ["1GPa", "5GPa"]}}))
        rel[m] = D.evaluate(s)["setups"][0]["expected_relative_sd"]["medium.youngs_modulus"]
    assert rel[n] <= 0.01 / D.RESOLVE_Z < rel[n - 1]


@pytest.mark.parametrize(("change", "key"), [
    ({"candidates": {"bead_radius": ["-1mm"]}}, r"candidates\.bead_radius"),
    ({"candidates": {"strikes": [1]}}, r"candidates\.strikes"),
    ({"candidates": {"beadradius": ["1mm"]}}, r"candidates\.beadradius"),
    ({"noise": {"speed_scatter": 2}}, r"noise\.speed_scatter"),
    ({"noise": {"detection": {"psw_tofs": 1e-7}}}, r"noise\.detection\.psw_tofs"),
    ({"design": {"prior_points": 0}}, r"design\.prior_points"),
    ({"design": {"resolve": {"medium.damping": 0.05}}}, r"design\.resolve\.medium\.damping"),
    ({"design": {"strike": 8}}, r"design: unknown key\(s\) strike"),
    ({"unknowns": {"medium.youngs_modulus": {"range": ["5GPa", "1GPa"]}}}, r"unknowns\.medium\.youngs_modulus"),
    ({"unknowns": {"medium.youngs_modulus": {"range": ["10GPa", "20GPa"]}}}, r"excludes"),
    ({"candidate": {}}, r"unknown table\(s\) candidate"),
])
def test_bad_design_files_are_refused_naming_the_key(change, key):
    d = _table()
    for k, v in change.items():
        d[k] = v
    with pytest.raises(InputError, match=key) as e:
        D.DesignSpec.from_dict(d)
    assert "\n" not in str(e.value)


def _write(path, d: dict) -> None:
    lines = []

    def val(v):
        return json.dumps(v) if not isinstance(v, dict) else "{ " + ", ".join(
            f'"{k}" = {val(x)}' for k, x in v.items()) + " }"

    for table, body in d.items():
        if table == "materials":
            for name, m in body.items():
                lines.append(f"[materials.{name}]")
                lines += [f"{k} = {val(v)}" for k, v in m.items()]
            continue
        lines.append(f"[{table}]")
        lines += [f'"{k}" = {val(v)}' for k, v in body.items()]
    path.write_text("\n".join(lines) + "\n")


def test_cli_json_shape_and_plot(toy, tmp_path):
    f = tmp_path / "design.toml"
    _write(f, _table(candidates={"bead_radius": ["4.76mm", "6.35mm"], "strikes": [8]}))
    png = tmp_path / "d.png"
    res = CliRunner().invoke(app, ["design", str(f), "--json", "--plot", str(png)])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert set(out) >= {"setups", "best"}
    assert len(out["setups"]) == 2
    for row in out["setups"]:
        assert set(row) >= {"setup", "expected_sd", "features_used"}
        assert set(row["expected_sd"]) == {"medium.youngs_modulus"}
        assert row["features_used"] == ["psw_tof_s", "psw_ratio"]
    assert out["best"] == out["setups"][0]["setup"]
    assert png.stat().st_size > 1000
    text = CliRunner().invoke(app, ["design", str(f)])
    assert text.exit_code == 0 and "MPa" in text.stdout and "best: bead_radius = 6.35mm" in text.stdout


def test_cli_bad_file_is_one_line(tmp_path):
    f = tmp_path / "design.toml"
    _write(f, _table(candidates={"strikes": [1]}))
    res = CliRunner().invoke(app, ["design", str(f)])
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "candidates.strikes" in lines[0]
