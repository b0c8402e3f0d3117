"""What ``granwave explore`` computes, without Panel: runs, sweeps, uploads, fits and exports.

Everything here takes and returns plain data (run tables, Datasets, bytes), so the page
(:mod:`granwave.present.explore.page`) only moves values between widgets and plots, and the tests can check
the numbers without a browser. A set-up is a *run table* (the options of
:func:`granwave.config.build_run`, SI floats) and its user materials: the exported run TOML is
:func:`granwave.config.dump_run` of exactly the table that was simulated, so ``granwave simulate
RUN.toml`` reproduces the page's numbers.
"""

from __future__ import annotations

import io
import math
import re
import shutil
import tempfile
import time
import warnings
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from granwave.config import DEFAULTS, build_run, dump_run, read_run_file, user_materials
from granwave.core.errors import InputError
from granwave.model.materials import Material
from granwave.model.sensors import SIGNED_KINDS

#: formats an uploaded traces file may have (read_traces tells them by their first bytes)
TRACE_SUFFIXES = (".csv", ".txt", ".dat", ".npz", ".nc", ".nc4", ".h5", ".tdms")
#: the page's upload limit unless told otherwise
DEFAULT_MAX_UPLOAD = 20 * 1024 ** 2
_SIZE_RE = re.compile(r"^\s*([0-9]*\.?[0-9]+)\s*([kKmMgG]?)(i?)[bB]?\s*$")


def parse_size(value: int | float | str) -> int:
    """Bytes of ``20MB``, ``500KB``, ``1.5MiB`` or a number of bytes (KB = 1024 bytes)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        n = float(value)
    else:
        m = _SIZE_RE.match(str(value))
        if m is None:
            raise InputError(f"max_upload: expected a size such as 20MB or 500KB, got {value!r}")
        n = float(m.group(1)) * 1024 ** " KMG".index(m.group(2).upper() or " ")
    if not math.isfinite(n) or n < 1:
        raise InputError(f"max_upload: must be at least 1 byte, got {value!r}")
    return int(n)


def show_size(n: int) -> str:
    """``20 MB``, ``512 KB``, ``100 bytes`` (1 KB = 1024 bytes)."""
    for unit, f in (("GB", 1024 ** 3), ("MB", 1024 ** 2), ("KB", 1024)):
        if n >= f:
            v = n / f
            return f"{v:.0f} {unit}" if v == round(v) else f"{v:.1f} {unit}"
    return f"{n} bytes"


def si(value: float, exponent: int) -> float:
    """``value`` x 10^exponent without binary noise (4.76 mm -> 0.00476, not 0.0047599999...)."""
    return float(f"{float(value)!r}e{exponent}")


def load_start(run: str | Path | Mapping[str, Any] | None,
               materials: Mapping[str, Material] | None = None) -> tuple[dict, dict[str, Material]]:
    """The (run table, user materials) the page starts from: a run file, a table or the paper's
    set-up (``build_run({})``); checked by building it (a one-line InputError otherwise)."""
    if run is None:
        table, mats = {}, dict(materials or {})
    elif isinstance(run, Mapping):
        table, mats = dict(run), dict(materials or {})
        if "materials" in table:
            mats.update(user_materials(table.pop("materials")))
    else:
        table, mats = read_run_file(run)
        mats.update(materials or {})
    build_run(table, mats)
    return {k: v for k, v in table.items() if v is not None}, mats


# ------------------------------------------------------------------------------------------------
# one run


@dataclass
class Computed:
    """A simulated set-up: its table, the result (every bead recorded), the summary metrics (of
    ``sensor``), the detection, the wall-clock time of simulate + summary, the warnings."""

    table: dict
    materials: dict
    ds: Any
    metrics: dict
    detection: Any
    seconds: float
    warnings: list[str] = field(default_factory=list)

    @property
    def sensor(self) -> int:
        return int(self.detection.sensor)


#: what a sensor of each kind measures, for axis labels
QUANTITY = {"force": "force", "velocity": "velocity", "acceleration": "acceleration",
            "base-force": "base force"}


def signal_kind(ds) -> tuple[str, str]:
    """(sensor kind, unit) of a result's ``sensor_signal`` (what its sensors measure)."""
    attrs = ds.sensor_signal.attrs
    return attrs.get("sensor_kind", "force"), attrs.get("units", "N")


def compute(table: Mapping[str, Any], materials: Mapping[str, Material] | None = None) -> Computed:
    """Simulate ``table`` as ``granwave simulate --record all`` does (every bead and contact, for the
    space-time map) and detect its waves at its first sensor."""
    from granwave.metrics.waves import detect_waves, summary
    from granwave.solver.simulate import simulate  # (the solver on first use: a light page)

    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = build_run(table, materials)
        ds = simulate(run, record="all")
        metrics = summary(ds)
        detection = detect_waves(ds)
    seconds = time.perf_counter() - t0
    return Computed(dict(table), dict(materials or {}), ds, metrics, detection, seconds,
                    [str(w.message) for w in caught])


def space_time(ds, columns: int = 600) -> tuple[np.ndarray, float, float]:
    """The contact forces as an image (contact, time) of at most ``columns`` time columns (each the
    largest force of its bin, so the peaks survive), with its first and last time [s]."""
    f = np.asarray(ds.contact_force.values, dtype=float)  # (time, contact)
    t = ds.time.values
    n = f.shape[0]
    step = max(1, math.ceil(n / columns))
    m = (n // step) * step
    img = f[:m].reshape(-1, step, f.shape[1]).max(axis=1) if step > 1 else f[:m]
    return np.ascontiguousarray(img.T), float(t[0]), float(t[m - 1]) if m else float(t[-1])


def export_toml(table: Mapping[str, Any], materials: Mapping[str, Material] | None = None) -> str:
    """The run file of a set-up (every option spelled out): ``granwave simulate THIS.toml``."""
    head = "# exported by granwave explore\n"
    return head + dump_run(dict(table), materials)


class Scratch:
    """A temporary folder of the app's own, removed when the app goes (or the process ends).

    Uploads are written here under names the app makes (``upload-1.csv``), never under a name or
    path from the page."""

    def __init__(self):
        self.path = Path(tempfile.mkdtemp(prefix="granwave-explore-"))
        self._n = 0
        self._finalizer = weakref.finalize(self, shutil.rmtree, str(self.path), True)

    def file(self, suffix: str) -> Path:
        self._n += 1
        return self.path / f"upload-{self._n}{suffix}"

    def write(self, data: bytes, client_name: str = "", allowed: Sequence[str] = TRACE_SUFFIXES) -> Path:
        """Write ``data`` to a new file of this folder; its suffix is the client's only if it is one of
        ``allowed`` (the reader tells the format from the first bytes anyway)."""
        suffix = Path(str(client_name)).suffix.lower()
        path = self.file(suffix if suffix in allowed else ".dat")
        path.write_bytes(data if isinstance(data, bytes) else str(data).encode("utf-8"))
        return path

    def cleanup(self) -> None:
        self._finalizer()


def netcdf_bytes(ds, scratch: Scratch) -> bytes:
    """The run as a netCDF file (:func:`granwave.results.save`), as bytes."""
    from granwave.results import save

    path = scratch.file(".nc")
    try:
        save(ds, path)
        return path.read_bytes()
    finally:
        path.unlink(missing_ok=True)


# ------------------------------------------------------------------------------------------------
# measured traces


@dataclass
class Measured:
    """Uploaded strikes aligned on the simulation's incident peak: each strike's time [s] and force
    [N] on the simulation's axes, the features (:func:`granwave.analysis.features.analyze_traces`) and how
    the strikes were scaled."""

    name: str
    times: list[np.ndarray]
    forces: list[np.ndarray]
    features: dict
    scaled: bool
    notes: list[str] = field(default_factory=list)


def read_measured(path: Path, sensitivity: str | None = None, name: str = "") -> tuple[Any, dict]:
    """(baseline-corrected traces, features) of a traces file."""
    from granwave.analysis.features import analyze_traces
    from granwave.signals import read_traces, remove_baseline

    ds = read_traces(path, sensitivity=sensitivity or None)
    try:
        ds = remove_baseline(ds)
    except ValueError:  # a strike without pre-trigger: analyze_traces rejects it with its reason
        pass
    result = analyze_traces(ds)
    if not result["strikes"]:
        reasons = "; ".join(r["reason"] for r in result["rejected"][:3])
        raise InputError(f"{name or path.name}: no strike with an incident wave ({reasons})")
    return ds, result


def align_measured(ds, result: dict, computed: Computed, name: str = "") -> Measured:
    """The strikes drawn on the simulation's sensor-force axes, each shifted so that its incident peak
    falls on the simulation's; a record in volts (or with ``scale``) is scaled so that its incident
    peak has the simulated dynamic height (the simulation's preload added back)."""
    var = "force" if "force" in ds else "signal"
    d = computed.detection
    scaled = var != "force"
    t = ds.time.values
    times, forces = [], []
    for s in result["strikes"]:
        y = ds[var].isel(strike=int(s["strike"]) - 1).values  # (strikes are numbered from 1)
        dy = (d.incident.peak - d.preload) / s["incident_peak_N"] if scaled else 1.0
        times.append(t - s["incident_time_s"] + d.incident.time)
        forces.append(d.preload + y * dy)
    notes = [f"{len(result['strikes'])} of {result['n_strikes']} strikes, aligned on the incident peak"]
    if scaled:
        notes.append("in volts: scaled to the simulated incident peak")
    notes += [f"strike {r['strike']} rejected: {r['reason']}" for r in result["rejected"]]
    return Measured(name, times, forces, result, scaled, notes)


# ------------------------------------------------------------------------------------------------
# a fit


@dataclass
class FitView:
    """A ``fit.nc`` (:meth:`granwave.study.inverse.mcmc.FitResult.to_netcdf`): the samples of each unknown
    (flattened over step and walker, finite log posterior only), the summary, the fit file, and the
    prediction at the best point (or why there is none)."""

    samples: dict[str, np.ndarray]
    units: dict[str, str]
    summary: dict
    fit_file: dict
    predicted: Any = None
    predicted_error: str | None = None
    best: dict = field(default_factory=dict)


def load_fit(path: Path) -> FitView:
    """Read a fit file written by ``granwave fit --out`` and simulate its best point."""
    import json

    import xarray as xr

    try:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            ds = ds.load()
    except Exception as e:
        raise InputError(f"not a netCDF fit file (granwave fit --out): {type(e).__name__}") from None
    if "summary" not in ds.attrs or "fit_file" not in ds.attrs:
        raise InputError("not a granwave fit file: no summary / fit_file attributes (write one with "
                         "granwave fit FIT.toml --out fit.nc)")
    summary = json.loads(ds.attrs["summary"])
    raw = json.loads(ds.attrs["fit_file"])
    keep = np.isfinite(ds.log_prob.values.reshape(-1)) if "log_prob" in ds else None
    samples, units = {}, {}
    for name, var in ds.data_vars.items():
        if name == "log_prob" or var.dims != ("step", "walker"):
            continue
        x = var.values.reshape(-1)
        x = x[keep] if keep is not None else x
        samples[str(name)] = x[np.isfinite(x)]
        units[str(name)] = str(var.attrs.get("units", "1"))
    if not samples:
        raise InputError("the fit file holds no samples (variables over step and walker)")
    rows = summary.get("unknowns") or {}
    best = {p: rows.get(p, {}).get("map", rows.get(p, {}).get("median")) for p in samples}
    view = FitView(samples, units, summary, raw, best={k: v for k, v in best.items() if v is not None})
    try:
        view.predicted = predict_fit(raw, rows, view.best)
    except Exception as e:  # (the posterior is shown all the same)
        view.predicted_error = f"no predicted trace: {e}"
    return view


def predict_fit(raw: Mapping, rows: Mapping, best: Mapping[str, float]):
    """The specimen's run of a fit file at the best point (its set-up and specimen unknowns)."""
    from granwave.config import MaterialTable
    from granwave.config.paths import apply
    from granwave.solver.simulate import simulate

    materials = user_materials(raw.get("materials"))
    run = build_run(dict(raw.get("base") or {}), materials)
    model = {p: float(v) for p, v in best.items()
             if rows.get(p, {}).get("role", "specimen") in ("specimen", "set-up")
             and not p.startswith("discrepancy.")}
    run = apply(run, model, MaterialTable(materials))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate(run, record="sensors")


# ------------------------------------------------------------------------------------------------
# one parameter varied


@dataclass(frozen=True)
class Axis:
    """A parameter the sweep panel can vary: its path, label, display unit and its factor to SI, and
    a default range (display units) around a value."""

    path: str
    label: str
    unit: str
    exponent: int  # display value x 10^exponent = SI
    low: float
    high: float
    log: bool = True
    integer: bool = False


SWEEP_AXES: tuple[Axis, ...] = (
    Axis("medium.youngs_modulus", "E of the medium", "GPa", 9, 1.0, 300.0),
    Axis("striker.drop_height", "drop height", "mm", -3, 1.0, 50.0),
    Axis("striker.velocity", "impact velocity", "m/s", 0, 0.05, 1.5),
    Axis("medium.damping", "gamma_w (medium damping)", "kg/s", 0, 0.0, 40.0, log=False),
    Axis("chain.damping", "gamma_c (chain damping)", "kg/s", 0, 0.0, 10.0, log=False),
    Axis("chain.radius", "bead radius", "mm", -3, 2.0, 10.0),
    Axis("chain.beads", "beads", "", 0, 10, 40, log=False, integer=True),
    Axis("medium.length", "rod length", "mm", -3, 10.0, 300.0),
    Axis("medium.layers[0].length", "top layer thickness", "mm", -3, 0.5, 20.0),
)
AXES = {a.path: a for a in SWEEP_AXES}


def axis_values(axis: Axis, low: float, high: float, points: int, log: bool | None = None) -> np.ndarray:
    """The sweep's values in display units (integers for a count)."""
    points = int(points)
    if not 2 <= points <= 200:
        raise InputError(f"points must be 2..200, got {points}")
    if not (math.isfinite(low) and math.isfinite(high)) or high <= low:
        raise InputError(f"{axis.label}: the range must rise (from {low} to {high})")
    log = axis.log if log is None else log
    if log and low <= 0:
        raise InputError(f"{axis.label}: a log range needs values > 0")
    v = np.geomspace(low, high, points) if log else np.linspace(low, high, points)
    if axis.integer:
        v = np.unique(np.round(v).astype(int))
    return v


@dataclass
class Sweep:
    """TOF and ratio of the PSW and SSW (NaN where absent or failed) over one parameter."""

    axis: Axis
    values: np.ndarray  # display units
    metrics: dict[str, np.ndarray]
    errors: list[str]
    seconds: float


def sweep(table: Mapping[str, Any], materials: Mapping[str, Material] | None, axis: Axis,
          values: Sequence[float], threads: int | None = None) -> Sweep:
    """Run the set-up at each value of ``axis`` through :func:`granwave.solver.batch.run_batch`."""
    from granwave.config import MaterialTable
    from granwave.config.paths import apply
    from granwave.solver.batch import run_batch  # (the compiled batch; other sensor kinds simulated)

    t0 = time.perf_counter()
    base = build_run(table, materials)
    mt = MaterialTable(materials)
    runs: list = []
    for v in values:
        x = int(v) if axis.integer else si(v, axis.exponent)
        try:
            runs.append(apply(base, {axis.path: x}, mt))
        except (InputError, ValueError) as e:
            runs.append(e)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        results = run_batch(runs, threads=threads)
    keys = ("psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio")
    out = {k: np.full(len(results), np.nan) for k in keys}
    errors = []
    for i, r in enumerate(results):
        if r.metrics is None:
            errors.append(f"{values[i]:g} {axis.unit}: {r.error}")
            continue
        for k in keys:
            v = r.metrics.get(k)
            out[k][i] = np.nan if v is None else float(v)
    return Sweep(axis, np.asarray(values, dtype=float), out, errors, time.perf_counter() - t0)


# ------------------------------------------------------------------------------------------------
# the figure as PNG


def figure_png(c: Computed, measured: Measured | None = None, fit: FitView | None = None,
               dpi: int = 110) -> bytes:
    """The page's three views (sensor force with its marks and overlays, space-time map, force on
    the medium) as one PNG."""
    from granwave.plotting import _plt

    plt = _plt()
    d = c.detection
    ds = c.ds
    fig, axes = plt.subplots(3, 1, figsize=(9, 10), constrained_layout=True,
                             gridspec_kw={"height_ratios": [1.2, 1, 0.8]})
    ax = axes[0]
    t_ms = ds.time.values * 1e3
    if measured is not None:
        for k, (t, y) in enumerate(zip(measured.times, measured.forces, strict=True)):
            ax.plot(t * 1e3, y, color="tab:orange", lw=0.7, alpha=0.6,
                    label=f"measured ({measured.name})" if k == 0 else None)
    if fit is not None and fit.predicted is not None:
        p = fit.predicted
        ax.plot(p.time.values * 1e3, p.sensor_force.isel(sensor=0).values, color="tab:purple", lw=1,
                ls="--", label="fit: best point")
    kind, unit = signal_kind(ds)
    ax.plot(t_ms, ds.sensor_signal.sel(sensor=d.sensor).values, color="k", lw=1.0, label="granwave")
    for label, p, color in (("incident", d.incident, "tab:blue"), ("PSW", d.psw, "tab:red"),
                            ("SSW", d.ssw, "tab:green")):
        if p is not None:
            y = -p.peak if kind in SIGNED_KINDS and label != "incident" else p.peak  # (below zero)
            ax.plot(p.time * 1e3, y, "o", color=color, label=f"{label}: {y:.4g} {unit}")
    ax.text(0.98, 0.95, readout_text(c.metrics), transform=ax.transAxes, ha="right", va="top", fontsize=8)
    ax.set_xlabel("time since impact [ms]")
    ax.set_ylabel(f"{QUANTITY[kind]} at bead {d.sensor} [{unit}]")
    ax.set_title(describe(c.table))
    ax.legend(loc="center right", fontsize=7)
    img, t0, t1 = space_time(ds)
    n = img.shape[0]
    im = axes[1].imshow(img, origin="lower", aspect="auto", cmap="viridis",
                        extent=(t0 * 1e3, t1 * 1e3, 0.5, n + 0.5))
    fig.colorbar(im, ax=axes[1], label="contact force [N]")
    axes[1].set_xlabel("time since impact [ms]")
    axes[1].set_ylabel(f"contact (k above bead k; {n}: the medium)")
    axes[2].plot(t_ms, ds.medium_force.values, color="tab:brown", lw=1)
    axes[2].set_xlabel("time since impact [ms]")
    axes[2].set_ylabel("force on the medium [N]")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return buf.getvalue()


# ------------------------------------------------------------------------------------------------
# readouts


def fmt_tof(seconds: float | None) -> str:
    """A time of flight as the page prints it: µs with two decimals (``461.37 µs``)."""
    return "absent" if seconds is None else f"{seconds * 1e6:.2f} \u00b5s"


def fmt_ratio(r: float | None) -> str:
    """An amplitude ratio as the page prints it: four decimals."""
    return "absent" if r is None else f"{r:.4f}"


def readout_text(m: Mapping[str, Any]) -> str:
    return (f"PSW: TOF {fmt_tof(m.get('psw_tof_s'))}, ratio {fmt_ratio(m.get('psw_ratio'))}\n"
            f"SSW: TOF {fmt_tof(m.get('ssw_tof_s'))}, ratio {fmt_ratio(m.get('ssw_ratio'))}")


def describe(table: Mapping[str, Any]) -> str:
    """One line naming the set-up (medium, chain, striker)."""
    o = {**DEFAULTS, **{k: v for k, v in table.items() if v is not None}}
    if table.get("layers"):
        medium = f"layers {table['layers']}"
    elif table.get("rod"):
        medium = f"rod of {table['rod']}, {float(o['length']) * 1e3:g} mm"
    else:
        medium = f"wall of {table.get('wall') or 'steel_440c'}"
    if table.get("wall_modulus") is not None:
        medium += f" (E = {float(table['wall_modulus']) / 1e9:g} GPa)"
    strike = (f"v = {float(table['velocity']):g} m/s" if table.get("velocity") is not None else
              f"dropped from {float(table.get('drop_height') or 0.01) * 1e3:g} mm")
    return f"{o['beads']} beads of {o['bead_material']} on a {medium}; striker {strike}"


__all__ = ["AXES", "Axis", "Computed", "DEFAULT_MAX_UPLOAD", "FitView", "Measured", "SWEEP_AXES", "Scratch",
           "Sweep", "align_measured", "axis_values", "compute", "describe", "export_toml", "figure_png",
           "fmt_ratio", "fmt_tof", "load_fit", "load_start", "netcdf_bytes", "parse_size", "predict_fit",
           "read_measured", "readout_text", "show_size", "si", "space_time", "sweep"]
