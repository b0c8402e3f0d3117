"""``granwave fit --plot``: the corner plot of the posterior and the measured vs predicted features,
checked on the matplotlib objects (Agg backend) and on the PNG written by the command line."""

from __future__ import annotations

import dataclasses

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from typer.testing import CliRunner  # noqa: E402

import granwave as gw  # noqa: E402
from granwave import plotting  # noqa: E402
from granwave.metrics import dynamic_ratio  # noqa: E402
from granwave.metrics.waves import summary  # noqa: E402
from granwave.present.cli import app  # noqa: E402
from granwave.study.inverse import FitSpec, fit  # noqa: E402

E_TRUE = 1.5e9  # a PTFE-like polymer wall [Pa]
FEATURES = ("psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio")
NOISE = {"psw_tof_s": 2e-6, "psw_ratio": 0.004, "ssw_tof_s": 2e-6, "ssw_ratio": 0.004}
E_PRIOR = {"range": ["0.5GPa", "20GPa"], "prior": "log-uniform"}
DAMPING_PRIOR = {"range": [0.0, 60.0]}
runner = CliRunner()


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def strikes() -> list[dict]:
    """Six noisy AC-coupled 'strikes' of the features granwave predicts at E_TRUE on PTFE."""
    ds = gw.simulate(medium=gw.Wall("ptfe").with_contact_modulus(E_TRUE), t_end=1.2e-3)
    m = summary(ds)
    m = {**m, "psw_ratio": dynamic_ratio(m, "psw"), "ssw_ratio": dynamic_ratio(m, "ssw")}
    rng = np.random.default_rng(7)
    return [{f: m[f] + rng.normal(0.0, NOISE[f]) for f in FEATURES} for _ in range(6)]


def fit_dict(strikes, unknowns: dict) -> dict:
    return {"base": {"wall": "ptfe", "t_end": "1.2ms"}, "unknowns": unknowns, "data": {"strikes": strikes},
            "sampler": {"walkers": 12, "steps": 40, "seed": 3}}


@pytest.fixture(scope="module")
def two_unknowns(strikes):
    """A small fit of the wall modulus (log-uniform) and the wall damping."""
    return fit(FitSpec.from_dict(fit_dict(strikes, {"medium.youngs_modulus": E_PRIOR,
                                                    "medium.damping": DAMPING_PRIOR})))


def write_fit_file(tmp_path, strikes, unknowns: str):
    (tmp_path / "strikes.csv").write_text(
        ",".join(["strike", *FEATURES]) + "\n"
        + "".join(",".join([str(i), *(repr(s[f]) for f in FEATURES)]) + "\n" for i, s in enumerate(strikes)))
    path = tmp_path / "fit.toml"
    path.write_text(f"""
[base]
wall = "ptfe"
t_end = "1.2ms"
[unknowns]
{unknowns}
[data]
file = "strikes.csv"
[sampler]
walkers = 12
steps = 40
seed = 3
""")
    return path


@pytest.fixture
def spy(monkeypatch):
    """The figures plot_fit draws (the command line's included)."""
    figures = []
    original = plotting.fit_figure

    def capture(*args, **kwargs):
        figures.append(original(*args, **kwargs))
        return figures[-1]

    monkeypatch.setattr(plotting, "fit_figure", capture)
    return figures


def png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def drawn(sub) -> list:
    """The axes of a subfigure that show something (corner leaves those above the diagonal blank)."""
    return [ax for ax in sub.axes if ax.get_frame_on()]


def dashed_x(ax) -> list[float]:
    """x of the dashed vertical lines (corner's quantiles) of an axes."""
    return sorted(float(ln.get_xdata()[0]) for ln in ax.get_lines()
                  if ln.get_linestyle() == "--" and len(set(np.ravel(ln.get_xdata()))) == 1)


def test_cli_plot_one_unknown(strikes, tmp_path, spy):
    """One unknown: its histogram (log10 of E, the quantiles of the summary dashed) beside one panel
    per fitted feature; the PNG is written and said so."""
    fit_file = write_fit_file(tmp_path, strikes, '"medium.youngs_modulus" = { range = ["0.5GPa", "20GPa"], '
                                                 'prior = "log-uniform" }')
    png = tmp_path / "fit.png"
    res = runner.invoke(app, ["fit", str(fit_file), "--no-progress", "--plot", str(png)])
    assert res.exit_code == 0, res.output
    assert f"wrote {png}" in res.stdout
    assert png.stat().st_size > 30_000
    width, height = png_size(png)
    assert width > 1000 and height > 500
    (fig,) = spy
    corner_sub, feature_sub = fig.subfigs
    (hist,) = drawn(corner_sub)
    assert "[GPa]" in hist.get_xlabel() and "log scale" in hist.get_xlabel()  # (the unknown's unit)
    assert "GPa" in hist.get_title()  # the median and interval written readably
    e = FitSpec.from_toml(fit_file)  # (the same data: the features the fit used)
    assert len(drawn(feature_sub)) == len(e.data.features) == 4
    assert [ax.get_title().split("\n")[0] for ax in feature_sub.axes] == list(e.data.features)
    assert len(dashed_x(hist)) == 3


def test_cli_plot_two_unknowns(strikes, tmp_path, spy):
    fit_file = write_fit_file(tmp_path, strikes, '"medium.youngs_modulus" = { range = ["0.5GPa", "20GPa"], '
                                                 'prior = "log-uniform" }\n"medium.damping" = { range = [0, 60] }')
    png = tmp_path / "fit.png"
    res = runner.invoke(app, ["fit", str(fit_file), "--no-progress", "--json", "--plot", str(png)])
    assert res.exit_code == 0, res.output
    assert "wrote" not in res.stdout  # (stdout stays one JSON object)
    assert png.is_file() and png.stat().st_size > 30_000
    (fig,) = spy
    corner_sub, feature_sub = fig.subfigs
    assert len(corner_sub.axes) == 4 and len(drawn(corner_sub)) == 3  # two histograms and one pair
    assert len(drawn(feature_sub)) == 4


def test_figure_marks_the_summary(two_unknowns):
    """The quantiles on the histograms are the summary's 2.5/50/97.5 %, in log10 of GPa for the
    log-uniform modulus (its ticks labelled in GPa) and in kg/s for the damping; the best point and
    the feature values are those of the summary."""
    s = two_unknowns.summary
    fig = plotting.fit_figure(two_unknowns, predictive=16)
    corner_sub, feature_sub = fig.subfigs
    axes = np.array(corner_sub.axes).reshape(2, 2)
    e, g = s["unknowns"]["medium.youngs_modulus"], s["unknowns"]["medium.damping"]
    np.testing.assert_allclose(dashed_x(axes[0, 0]), np.log10(np.array([e["low"], e["median"], e["high"]]) / 1e9),
                               rtol=0, atol=1e-8)  # (log10 of the summary's quantiles, as before)
    np.testing.assert_allclose(dashed_x(axes[1, 1]), [g["low"], g["median"], g["high"]], rtol=1e-9)
    assert "[GPa]" in axes[1, 0].get_xlabel() and "log scale" in axes[1, 0].get_xlabel()
    fig.canvas.draw()
    ticks = [(t.get_position()[0], t.get_text()) for t in axes[1, 0].get_xticklabels() if t.get_text()]
    assert len(ticks) >= 2 and all(float(text) == pytest.approx(10 ** x, rel=1e-2) for x, text in ticks)
    assert "[kg/s]" in axes[1, 0].get_ylabel() and "[kg/s]" in axes[1, 1].get_xlabel()
    assert axes[0, 0].get_xscale() == "linear"  # (log10 of the value, not a log scale of it)
    marks = [ln for ln in axes[1, 0].get_lines() if ln.get_marker() == "x"]
    assert len(marks) == 1
    np.testing.assert_allclose(marks[0].get_xydata()[0], [np.log10(e["map"] / 1e9), g["map"]], rtol=1e-9)
    for ax, f in zip(feature_sub.axes, s["features"]["observed"], strict=True):
        pred = [ln for ln in ax.get_lines() if ln.get_marker() == "D"]
        scale = 1e6 if f.endswith("_s") else 1.0  # (times of flight in µs)
        assert len(pred) == 1 and pred[0].get_ydata()[0] == pytest.approx(s["features"]["predicted"][f] * scale)
        assert "µs" in ax.get_ylabel() if f.endswith("_s") else "[" not in ax.get_ylabel()
        strikes = [ln for ln in ax.get_lines() if ln.get_marker() == "o"]
        assert len(strikes) == 1 and len(strikes[0].get_xdata()) == 6
    text = " ".join(t.get_text() for t in feature_sub.legends[0].get_texts())
    assert "posterior draws" in text and "best point" in text and "strikes" in text


def test_more_sample_columns_than_unknowns(two_unknowns):
    """Extra columns (a shared set-up unknown, a discrepancy term) are plotted under the names of
    the summary's unknowns, in their order, with their units; the posterior predictive says why it
    is not drawn."""
    s = two_unknowns.summary
    rng = np.random.default_rng(0)
    extra = rng.normal(5e-6, 1e-6, two_unknowns.samples.shape[:2] + (1,))
    unknowns = {**s["unknowns"], "discrepancy.psw_tof_s.offset": {"median": 5e-6, "low": 3e-6, "high": 7e-6,
                                                                  "map": 5e-6, "unit": "s"}}
    result = dataclasses.replace(two_unknowns, samples=np.concatenate([two_unknowns.samples, extra], axis=-1),
                                 summary={**s, "unknowns": unknowns, "nuisances": ["discrepancy.psw_tof_s.offset"]})
    assert [c.path for c in plotting.fit_columns(result)] == list(unknowns)
    fig = plotting.fit_figure(result)
    corner_sub = fig.subfigs[0]
    assert len(corner_sub.axes) == 9 and len(drawn(corner_sub)) == 6
    axes = np.array(corner_sub.axes).reshape(3, 3)
    assert axes[2, 2].get_xlabel() == f"psw_tof_s offset [{plotting.MICRO}s]"
    notes = [t.get_text() for t in fig.subfigs[1].texts]
    assert any("posterior predictive not drawn" in t for t in notes)


@pytest.mark.parametrize(("name", "message"), [("folder", "is a directory"), ("fit.xyz", "give a name ending in .png")])
def test_bad_plot_path_refused_before_the_run(strikes, tmp_path, monkeypatch, name, message):
    fit_file = write_fit_file(tmp_path, strikes, '"medium.youngs_modulus" = { range = ["0.5GPa", "20GPa"] }')
    (tmp_path / "folder").mkdir()

    def no_run(*args, **kwargs):
        raise AssertionError("the fit ran")

    monkeypatch.setattr("granwave.study.inverse.fit", no_run)
    res = runner.invoke(app, ["fit", str(fit_file), "--no-progress", "--plot", str(tmp_path / name)])
    assert res.exit_code == 2 and message in res.output


def test_reference_data_sets_and_nuisances(strikes):
    """A fit with a reference data set, a shared set-up unknown and a discrepancy offset: every
    column is in the corner plot and every data set's features have panels, the posterior
    predictive drawn with the offset applied."""
    ds = gw.simulate(medium=gw.Wall("steel_440c"), t_end=1.2e-3)
    m = summary(ds)
    rng = np.random.default_rng(5)
    steel = [{"psw_tof_s": m["psw_tof_s"] + rng.normal(0.0, 2e-6),
              "psw_ratio": dynamic_ratio(m, "psw") + rng.normal(0.0, 0.004)} for _ in range(6)]
    d = fit_dict(strikes, {"medium.youngs_modulus": E_PRIOR, "striker.velocity": {"range": [0.40, 0.48]},
                           "discrepancy.psw_tof_s.offset": {"range": ["-10us", "10us"]}})
    d["reference"] = [{"wall": "steel_440c", "name": "steel wall", "strikes": steel}]
    result = fit(FitSpec.from_dict(d))
    fig = plotting.fit_figure(result, predictive=16)
    corner_sub, feature_sub = fig.subfigs
    assert len(corner_sub.axes) == 9 and len(drawn(corner_sub)) == 6
    labels = [ax.get_xlabel() for ax in np.array(corner_sub.axes).reshape(3, 3)[2]]
    assert labels[1] == "striker velocity [m/s]" and "psw_tof_s offset [" in labels[2]
    titles = [ax.get_title().split("\n")[0] for ax in feature_sub.axes]
    assert titles == [f"specimen: {f}" for f in FEATURES] + ["steel wall: psw_tof_s", "steel wall: psw_ratio"]
    assert not feature_sub.texts  # (no note: the posterior predictive was drawn, for every panel)
    for ax in feature_sub.axes:
        assert "model, 95 % of posterior draws" in [c.get_label() for c in ax.containers]


def test_the_fit_keeps_its_posterior_predictive(two_unknowns, tmp_path):
    """The fit draws its posterior predictive and writes it to its netCDF file, with units; the
    draws are samples of the kept chain."""
    import xarray as xr

    ppc = two_unknowns.predictive
    assert ppc.sizes["draw"] == 64 and list(ppc["data_set"].values) == ["specimen"]
    path = two_unknowns.to_netcdf(tmp_path / "fit.nc")
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert ds["predictive_psw_tof_s"].attrs["units"] == "s"
        assert ds["predictive_psw_ratio"].attrs["units"] == "1"
        assert ds["predictive_ssw_tof_s"].dims == ("data_set", "draw")
        np.testing.assert_array_equal(ds["draw_step"].values, ppc["draw_step"].values)
    lp = two_unknowns.log_prob[ppc["draw_step"].values, ppc["draw_walker"].values]
    assert np.all(np.isfinite(lp))
    tof = ppc["predictive_psw_tof_s"].values[0]
    assert np.isfinite(tof).all() and np.ptp(tof) > 0


def test_the_figure_runs_no_model(two_unknowns, monkeypatch):
    """The figure reads the fit's predictive; it runs nothing (a forward run would fail here), and
    a result without it says so."""
    import granwave.solver.batch as batch

    def no_run(*args, **kwargs):
        raise AssertionError("the plot ran a model")

    monkeypatch.setattr(batch, "run_batch", no_run)
    monkeypatch.setattr("granwave.study.inverse.mcmc.run_batch", no_run)
    fig = plotting.fit_figure(two_unknowns, predictive=16)
    assert not fig.subfigs[1].texts
    assert all("model, 95 % of posterior draws" in [c.get_label() for c in ax.containers]
               for ax in fig.subfigs[1].axes)
    old = dataclasses.replace(two_unknowns, predictive=None)
    fig = plotting.fit_figure(old)
    notes = [t.get_text() for t in fig.subfigs[1].texts]
    assert any("posterior predictive not drawn" in t and "has none" in t for t in notes)
