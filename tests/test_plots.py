"""The figures: what they draw, checked on the matplotlib objects (Agg backend, no image comparison)."""

from __future__ import annotations

import json
import re
import warnings

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.collections import QuadMesh  # noqa: E402
from matplotlib.text import Text  # noqa: E402

import granwave as gw  # noqa: E402
from granwave import plotting  # noqa: E402
from granwave.study.studies import fig6, fig8, fig9  # noqa: E402
from granwave.study.sweep import SweepSpec, open_sweep  # noqa: E402
from granwave.study.sweep import plot as sweep_plot  # noqa: E402
from granwave.study.sweep import store as S  # noqa: E402

MICRO = "\u00b5"  # the micro sign


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def wall_run():
    """The paper's chain on a steel wall up to 0.9 ms: the PSW is back at the sensor and the
    striker has rebounded (to about -40 µm)."""
    return gw.simulate(t_end=0.9e-3, record="all")


def _all_text(fig) -> list[str]:
    return [t.get_text() for t in fig.findobj(Text) if t.get_text()]


def _legend_labels(ax) -> list[str]:
    leg = ax.get_legend()
    return [t.get_text() for t in leg.get_texts()] if leg else []


def _ascii_micro(texts) -> list[str]:
    """Texts that write micrometres / microseconds as 'um' / 'us'."""
    return [t for t in texts if re.search(r"(\[|\d |\b)u[ms]\b", t)]


# --- granwave simulate --plot -------------------------------------------------------------------

def test_displacement_scale_excludes_the_striker(wall_run):
    striker_min = float(wall_run.displacement.sel(bead=0).min()) * 1e6
    assert striker_min < -20.0  # (the run is long enough for the rebound)
    ax = plotting.run_figure(wall_run).axes[1]
    lo, hi = ax.get_ylim()
    assert lo > striker_min
    y = wall_run.displacement.sel(bead=int(wall_run.bead.values.max())).values * 1e6
    assert lo <= y.min() and y.max() <= hi


def test_displacement_scale_is_that_of_the_labelled_beads_not_the_striker(wall_run):
    ds = wall_run.copy(deep=True)
    u = ds.displacement.values.copy()
    u[:, 0] = np.linspace(u[0, 0], -200e-6, u.shape[0])  # the striker's rebound (-200 µm)
    u[:, 1] = np.linspace(u[0, 1], -40e-6, u.shape[0])  # and the first bead's
    ds["displacement"] = ds.displacement.copy(data=u)
    fig = plotting.run_figure(ds)
    ax = fig.axes[1]
    lo, hi = ax.get_ylim()
    assert lo > -40.0, "the striker / first beads' rebound sets the scale"
    chosen = [int(ds.sensor.values[0]), int(ds.bead.values.max())]
    for b in chosen:  # the beads that matter are on scale
        y = ds.displacement.sel(bead=b).values * 1e6
        assert lo <= y.min() and y.max() <= hi
    span = hi - lo
    top = ds.displacement.sel(bead=chosen).values * 1e6
    assert span < 2 * (top.max() - top.min()) + 1.0  # not squashed


def test_displacement_panel_labels_the_beads_that_matter_and_no_wall_line(wall_run):
    fig = plotting.run_figure(wall_run)
    ax = fig.axes[1]
    labels = _legend_labels(ax)
    sensor = int(wall_run.sensor.values[0])
    last = int(wall_run.bead.values.max())
    assert any(lab.startswith(f"bead {sensor} ") and "sensor" in lab for lab in labels)
    assert any(lab.startswith(f"bead {last} ") and "last" in lab for lab in labels)
    assert len([lab for lab in labels if lab.startswith("bead ")]) <= 6  # not 20 unlabelled
    assert wall_run.attrs["medium_kind"] == "wall"
    assert not any("medium top" in (line.get_label() or "") for line in ax.get_lines())
    assert not any("medium top" in lab for lab in labels)
    ylabel = ax.get_ylabel()
    assert f"[{MICRO}m]" in ylabel and "toward the medium" in ylabel and "from rest" in ylabel
    assert any(f"{MICRO}s" in lab for lab in labels)  # the contact duration
    texts = _all_text(fig)
    assert not _ascii_micro(texts), _ascii_micro(texts)
    assert any("TOF = " in t and f"{MICRO}s" in t for t in texts)


def test_the_sign_convention_matches_the_data(wall_run):
    # the striker moves toward the medium at the impact: positive velocity, growing displacement
    assert float(wall_run.velocity.sel(bead=0).isel(time=0)) > 0
    last = wall_run.displacement.sel(bead=int(wall_run.bead.values.max())).values
    assert last.max() > last[0]  # the last bead is pushed into the wall: positive


def test_a_moving_medium_top_is_drawn():
    ds = gw.simulate(medium=gw.Rod("steel_440c", 0.05, 9.525e-3), t_end=0.4e-3)
    fig = plotting.run_figure(ds)
    lines = [ln for ln in fig.axes[1].get_lines() if ln.get_label() == "medium top"]
    assert len(lines) == 1
    np.testing.assert_allclose(lines[0].get_ydata(), ds.medium_displacement.values * 1e6)


def test_plot_run_writes_the_figure(wall_run, tmp_path):
    out = plotting.plot_run(wall_run, tmp_path / "sub" / "run.png")
    assert out.exists() and out.stat().st_size > 10_000


# --- studies: missing SSW are gaps, discrete materials labelled -------------------------------------

def _fig6_dataset() -> xr.Dataset:
    names = ["ptfe", "polycarbonate", "acrylic", "nylon", "aluminum_6061", "brass_360", "copper",
             "steel_440c"]
    e = np.array([1.53, 3.75, 4.75, 6.52, 68.9, 103.0, 115.0, 200.0]) * 1e9
    tof = np.array([0.644, 0.58, 0.571, 0.553, 0.474, 0.468, 0.466, 0.461]) * 1e-3
    ssw = np.array([0.22, 0.26, 0.22, 0.21, np.nan, np.nan, np.nan, np.nan])
    curve = np.logspace(9, np.log10(300e9), 20)
    m = ("material",)
    return xr.Dataset(
        {"youngs_modulus": (m, e), "psw_tof_s": (m, tof), "psw_tof_eq10_s": (m, tof * 1.01),
         "psw_ratio": (m, np.linspace(0.35, 0.7, 8)), "ssw_tof_s": (m, tof + np.where(
             np.isnan(ssw), np.nan, 0.1e-3)), "ssw_ratio": (m, ssw),
         "curve_psw_tof_eq10_s": (("curve_modulus",), np.linspace(0.68, 0.47, 20) * 1e-3)},
        coords={"material": (m, names), "curve_modulus": ("curve_modulus", curve)})


def _numerical(ax):
    (line,) = [ln for ln in ax.get_lines() if ln.get_label() == "granwave (numerical)"]
    return line


def test_fig6_missing_ssw_is_a_gap_with_a_no_ssw_note():
    ds = _fig6_dataset()
    fig = fig6.plot(ds, paper={})
    a, b, c, d = fig.axes[:4]
    for ax, key in ((c, "ssw_tof_s"), (d, "ssw_ratio")):
        y = np.asarray(_numerical(ax).get_ydata(), dtype=float)
        absent = np.isnan(ds[key].values)
        assert np.isnan(y[absent]).all(), "absent SSW drawn as a value (0?)"
        assert not np.any(y[~absent] == 0)
        assert np.isfinite(y[~absent]).all()
        assert any(lab.startswith("no SSW") for lab in _legend_labels(ax))


def test_fig6_material_names_do_not_overlap():
    ds = _fig6_dataset()
    fig = fig6.plot(ds, paper={})
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    short = {m.split("_")[0].lower() for m in ds.material.values}
    for ax in fig.axes[:2]:
        texts = [t for t in ax.texts if t.get_text().lower() in short]
        assert len(texts) == ds.sizes["material"]
        boxes = [t.get_window_extent(renderer) for t in texts]
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                assert not boxes[i].overlaps(boxes[j]), (texts[i].get_text(), texts[j].get_text())
        for t, e in zip(sorted(texts, key=lambda t: t.get_position()[0]),
                        np.sort(ds.youngs_modulus.values / 1e9), strict=True):
            assert t.get_position()[0] == pytest.approx(e)  # each name at its material


def _stack_dataset(dim: str) -> xr.Dataset:
    h = np.array([6.35, 12.7, 25.4, 50.8, 76.2, 101.6]) * 1e-3
    tof = np.linspace(0.48, 0.463, 6) * 1e-3
    ssw = np.array([0.39, 0.25, 0.1, 0.05, np.nan, np.nan])
    d = (dim,)
    return xr.Dataset(
        {"psw_tof_s": (d, tof), "psw_tof_eq12_s": (d, tof * 1.02),
         "psw_ratio": (d, np.linspace(0.35, 0.65, 6)),
         "ssw_tof_s": (d, np.where(np.isnan(ssw), np.nan, tof + 0.2e-3)),
         "ssw_tof_eq14_s": (d, tof + 0.15e-3), "ssw_ratio": (d, ssw)},
        coords={dim: (d, h)})


@pytest.mark.parametrize("study", [fig8, fig9])
def test_fig8_fig9_missing_ssw_is_a_gap(study):
    ds = _stack_dataset(study.DIM)
    fig = study.plot(ds, paper={})
    for ax in fig.axes[2:4]:  # (c) SSW time of flight, (d) SSW ratio
        y = np.asarray(_numerical(ax).get_ydata(), dtype=float)
        assert np.isnan(y[4:]).all() and np.isfinite(y[:4]).all()
        assert any(lab.startswith("no SSW") for lab in _legend_labels(ax))


def test_plot_with_gaps_keeps_nan():
    fig, ax = plt.subplots()
    line = plotting.plot_with_gaps(ax, [1, 2, 3, 4], [1.0, np.nan, 3.0, np.nan], missing="no SSW")
    assert np.isnan(line.get_ydata()[[1, 3]]).all()
    assert "no SSW (2 of 4)" in [ln.get_label() for ln in ax.get_lines()]


# --- sweep plots -------------------------------------------------------------------------------

def _sweep_dataset(n_e=6, velocities=(0.3, 0.443, 0.6)) -> xr.Dataset:
    e = np.logspace(9, 11.5, n_e)
    v = np.array(velocities)
    dims = ("medium_youngs_modulus", "striker_velocity")
    tof = 4.5e-4 + 2e-4 / (1 + np.log10(e / 1e9))[:, None] - 1e-4 * v[None, :]
    ssw = np.where(e[:, None] < 3e10, 0.2 + 0.05 * v[None, :], np.nan)
    title = "reflected solitary waves vs wall modulus and striker velocity"
    spec = {"outputs": ["psw_tof_s", "ssw_ratio"], "combine": "product"}
    return xr.Dataset(
        {"psw_tof_s": (dims, tof, {"units": "s", "long_name": "time of flight of the PSW"}),
         "ssw_ratio": (dims, ssw * np.ones_like(tof), {"units": "1", "long_name": "SSW ratio"}),
         "done": (dims, np.ones(tof.shape, bool))},
        coords={"medium_youngs_modulus": (dims[:1], e, {
                    "units": "Pa", "path": "medium.youngs_modulus", "spacing": "logspace",
                    "long_name": "E of the material the last bead touches"}),
                "striker_velocity": (dims[1:], v, {"units": "m/s", "path": "striker.velocity",
                                                   "spacing": "list", "long_name": "velocity"})},
        attrs={"title": title, "granwave_sweep": json.dumps(spec),
               "axes": json.dumps(["medium.youngs_modulus", "striker.velocity"])})


def test_sweep_plot_of_a_short_second_axis_draws_one_line_per_value():
    ds = _sweep_dataset()
    fig = sweep_plot.sweep_figure(ds)
    assert ds.attrs["title"] in fig.get_suptitle()
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == 2
    for ax, name in zip(axes, ["psw_tof_s", "ssw_ratio"], strict=True):
        leg = ax.get_legend()
        assert leg is not None and "striker.velocity" in leg.get_title().get_text()
        assert "m/s" in leg.get_title().get_text()
        lines = [ln for ln in ax.get_lines() if ln.get_label() in ("0.3", "0.443", "0.6")]
        assert len(lines) == 3
        assert ax.get_xscale() == "log" and "GPa" in ax.get_xlabel()
        assert not [c for c in ax.collections if isinstance(c, QuadMesh)]
        for line, k in zip(lines, range(3), strict=True):
            want = ds[name].isel(striker_velocity=k).values
            got = np.asarray(line.get_ydata(), dtype=float)
            assert np.array_equal(np.isnan(got), np.isnan(want))  # missing = gaps, not 0
    assert f"[{MICRO}s]" in axes[0].get_title() and "time of flight" in axes[0].get_title()
    assert any(lab.startswith("no SSW") for lab in _legend_labels(axes[1]))


def test_sweep_plot_of_two_long_axes_is_a_map_with_the_title(tmp_path):
    ds = _sweep_dataset(n_e=10, velocities=np.linspace(0.2, 0.7, 10))
    fig = sweep_plot.sweep_figure(ds)
    assert ds.attrs["title"] in fig.get_suptitle()
    maps = [c for ax in fig.axes[:2] for c in ax.collections if isinstance(c, QuadMesh)]
    assert len(maps) == 2 and maps[0].get_array().shape == (10, 10)  # (then the colour bars)
    assert np.ma.count_masked(maps[1].get_array()) > 0  # NaN cells blank
    out = sweep_plot.plot_sweep(ds, tmp_path / "m.png")
    assert out.exists()


# --- the sweep store: consolidated metadata ------------------------------------------------------

def _spec():
    return SweepSpec.from_dict({"base": {"t_end": 2e-4}, "outputs": ["psw_tof_s"],
                                "axes": {"striker.velocity": [0.3, 0.5]}})


def test_sweep_store_opens_without_the_consolidated_metadata_warning(tmp_path):
    spec = _spec()
    path = tmp_path / "s.zarr"
    S.create(path, spec, S.chunk_shape(spec.shape, 2), None, 7)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ds = xr.open_zarr(path)
        assert set(ds.data_vars) >= {"psw_tof_s", "done"}
        assert ds.attrs[S.ATTR_HASH] == spec.config_hash
        assert open_sweep(path).sizes["striker_velocity"] == 2


def test_a_store_made_before_consolidation_opens_and_is_consolidated_on_resume(tmp_path):
    spec = _spec()
    path = tmp_path / "old.zarr"
    S.create(path, spec, S.chunk_shape(spec.shape, 2), None, 7)
    meta = json.loads((path / "zarr.json").read_text())
    meta.pop("consolidated_metadata", None)
    (path / "zarr.json").write_text(json.dumps(meta))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert not bool(open_sweep(path).done.any())  # silently, array by array
        group = S.open_existing(path, spec)  # (a resume)
        assert group.metadata.consolidated_metadata is not None
        xr.open_zarr(path)
