"""Standard figures (matplotlib is imported lazily, only when a plot is drawn).

Units on the figures: time axes in ms, durations (times of flight, contact) in µs, displacements in
µm (the micro sign, U+00B5).
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from granwave.core.units import _PREFIXABLE, _PREFIXES, format_quantity
from granwave.metrics import METRICS
from granwave.metrics.waves import NoWaveError, detect_waves, wall_contact_interval
from granwave.model.sensors import QUANTITIES, SIGNALS
from granwave.results.sensors import SIGNED_KINDS, run_kind
from granwave.results.sensors import signal as sensor_signal

#: the micro sign of "µm", "µs" (U+00B5)
MICRO = "\u00b5"
#: the sign convention of ``displacement`` and ``medium_displacement`` (see results.build_dataset)
DISPLACEMENT_CONVENTION = "from rest, + toward the medium"


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _us(seconds: float) -> str:
    """A duration in µs: '644 µs' (one decimal below 100 µs)."""
    v = seconds * 1e6
    return f"{v:.1f} {MICRO}s" if abs(v) < 100 else f"{v:.0f} {MICRO}s"


#: the colours of the incident wave, the PSW and the SSW; the marker of each sensor in turn
_WAVE_COLOURS = {"incident": "tab:blue", "PSW": "tab:red", "SSW": "tab:green"}
_SENSOR_MARKERS = ("o", "s", "D", "^", "v", "P")
_SENSOR_LINES = ("k", "0.45", "tab:brown", "tab:purple", "tab:olive", "tab:cyan")


def signal_label(kind: str, where: str = "") -> str:
    """The axis label of a sensor signal: ``"force at bead 7 [N]"``, ``"velocity [m/s]"``."""
    unit = SIGNALS[kind][0]
    return f"{QUANTITIES[kind]}{' ' + where if where else ''} [{unit}]"


def plot_sensor_signal(result: xr.Dataset, ax, sensor: int | None = None) -> None:
    """The signal of the run's sensor kind at every sensor (or at ``sensor``), its incident wave,
    PSW and SSW marked on the curve, TOF and ratios annotated (Fig. 3).

    The y axis is in the kind's quantity and unit (force [N], velocity [m/s], acceleration
    [m/s^2]); the reflected waves of a velocity or an acceleration are negative pulses, marked
    there (their heights are magnitudes). The time axis is in ms, the times of flight in µs.
    """
    kind = run_kind(result)
    unit = SIGNALS[kind][0]
    recorded = [int(s) for s in result.sensor.values]
    if sensor is not None and int(sensor) not in recorded:
        detect_waves(result, sensor)  # (its error: the sensors that were recorded)
    shown = recorded if sensor is None else [int(sensor)]
    sig = sensor_signal(result, kind)
    t_ms = result.time.values * 1e3
    several = len(shown) > 1
    text, arrows = [], []
    for n, s in enumerate(shown):
        who = f"bead {s}: " if several else ""
        line = _SENSOR_LINES[n % len(_SENSOR_LINES)]
        ax.plot(t_ms, sig.sel(sensor=s).values, color=line, lw=1.0,
                label=f"bead {s}" if several else None)
        try:
            d = detect_waves(result, s)
        except NoWaveError as e:
            text.append(f"{who}no wave detected ({e})"[:90])
            continue
        reflected = -1.0 if kind in SIGNED_KINDS else 1.0  # (where the reflected pulses lie)
        marker = _SENSOR_MARKERS[n % len(_SENSOR_MARKERS)]
        for label, p, sign in (("incident", d.incident, 1.0), ("PSW", d.psw, reflected),
                               ("SSW", d.ssw, reflected)):
            if p is not None:
                ax.plot(p.time * 1e3, sign * p.peak, marker, color=_WAVE_COLOURS[label], ms=6,
                        zorder=4, label=f"{who}{label}: {format_quantity(sign * p.peak, unit)}")
        if d.psw is not None:
            text.append(f"{who}PSW: TOF = {_us(d.psw_time_of_flight)}, "
                        f"ratio = {d.psw_amplitude_ratio:.3f}")
            y = reflected * d.psw.peak * (1.08 + 0.08 * n)
            arrows.append(y)
            ax.annotate("", xy=(d.psw.time * 1e3, y), xytext=(d.incident.time * 1e3, y),
                        arrowprops={"arrowstyle": "<->", "color": line})
        text.append(f"{who}SSW: " + ("absent" if d.ssw is None else
                                     f"TOF = {_us(d.ssw_time_of_flight)}, "
                                     f"ratio = {d.ssw_amplitude_ratio:.3f}"))
    if arrows:  # (the TOF arrows inside the panel)
        lo, hi = ax.get_ylim()
        pad = 0.04 * (hi - lo)
        ax.set_ylim(min(lo, min(arrows) - pad), max(hi, max(arrows) + pad))
    ax.text(0.98, 0.95, "\n".join(text), transform=ax.transAxes, ha="right", va="top", fontsize=8)
    ax.set_xlabel("time since impact [ms]")
    ax.set_ylabel(signal_label(kind, "" if several else f"at bead {shown[0]}"))
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0.0)


def plot_sensor_force(result: xr.Dataset, ax, sensor: int | None = None) -> None:
    """:func:`plot_sensor_signal` (the name of old: the signal is the run's sensor kind's)."""
    plot_sensor_signal(result, ax, sensor)


def _moving_medium(result: xr.Dataset) -> bool:
    """Whether the medium top moves (a rod or a stack; a rigid semi-infinite wall stays at 0)."""
    if result.attrs.get("medium_kind") == "wall" or "medium_displacement" not in result:
        return False
    u = np.asarray(result.medium_displacement.values)
    return bool(np.any(np.isfinite(u) & (u != 0)))


def plot_displacements(result: xr.Dataset, ax, n_last: int = 3) -> None:
    """Displacement histories near the medium (Fig. 5): the sensor bead(s) and the ``n_last``
    beads nearest the medium labelled (the last one bold red), the other beads thin grey.

    The y range is that of the labelled beads (and the medium top): the striker's and the first
    beads' rebound may run off the panel. The medium top is drawn only when it moves (not for a
    wall). Displacements are measured from rest (t = 0), positive toward the medium.
    """
    t_ms = result.time.values * 1e3
    beads = [int(b) for b in result.bead.values]
    last = max(beads)
    sensors = {int(s) for s in result.sensor.values} & set(beads) if "sensor" in result.coords else set()
    near = {b for b in beads if b > max(0, last - n_last)}
    labelled = sorted((sensors | near) - {0})
    u = result.displacement * 1e6

    def y(b):
        return u.sel(bead=b).values

    others = [b for b in beads if b not in labelled and b != 0]
    for k, b in enumerate(others):
        ax.plot(t_ms, y(b), color="0.72", lw=0.6, zorder=1,
                label=("other beads" if len(others) > 1 else f"bead {b}") if k == 0 else None)
    if 0 in beads:
        ax.plot(t_ms, y(0), color="0.35", lw=0.8, ls=":", zorder=1, label="striker (bead 0)")
    palette = iter(["tab:blue", "tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink",
                    "tab:olive", "tab:cyan"])
    for b in labelled:
        what = []
        if b in sensors:
            what.append("sensor")
        if b == last:
            what.append("last, on the medium")
        label = f"bead {b}" + (f" ({', '.join(what)})" if what else "")
        if b == last:
            ax.plot(t_ms, y(b), color="tab:red", lw=2.0, zorder=4, label=label)
        else:
            ax.plot(t_ms, y(b), color=next(palette, None), lw=1.2, zorder=3, label=label)
    scale = [y(b) for b in labelled]
    if _moving_medium(result):
        top = result.medium_displacement.values * 1e6
        ax.plot(t_ms, top, "k--", lw=1.0, zorder=3, label="medium top")
        scale.append(top)
    if scale:
        vals = np.concatenate(scale)
        vals = vals[np.isfinite(vals)]
        if vals.size:
            lo, hi = float(vals.min()), float(vals.max())
            pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.1
            ax.set_ylim(lo - pad, hi + pad)
    a, b = wall_contact_interval(result)
    what = "wall contact" if result.attrs.get("medium_kind") == "wall" else "contact with the medium"
    if np.isfinite(a):
        ended = np.isfinite(b)
        b = b if ended else float(result.time.values[-1])
        ax.axvspan(a * 1e3, b * 1e3, color="tab:red", alpha=0.1, zorder=0,
                   label=f"{what} {_us(b - a)}" if ended else f"{what} (not ended in the record)")
    ax.set_xlim(t_ms[0], t_ms[-1])
    ax.set_xlabel("time since impact [ms]")
    ax.set_ylabel(f"displacement [{MICRO}m]\n({DISPLACEMENT_CONVENTION})", fontsize=9)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0.0)


def plot_with_gaps(ax, x, y, fmt: str = "o-", *, missing: str | None = None, **kwargs):
    """``ax.plot(x, y, fmt)`` with absent values (NaN) left as gaps in the line, never drawn as 0.

    ``missing`` (e.g. ``"no SSW"``): where ``y`` is NaN, :func:`mark_missing` marks the x of the
    absent points at the bottom of the axes, with a legend entry saying so. Returns the line.
    """
    x = np.asarray(x)
    y = np.asarray(y, dtype=float)
    (line,) = ax.plot(x, y, fmt, **kwargs)
    if missing:
        mark_missing(ax, x, ~np.isfinite(y), missing, color=line.get_color())
    return line


def mark_missing(ax, x, absent, missing: str = "missing", color="0.3") -> None:
    """Crosses at the bottom edge of ``ax`` at the ``x[absent]`` (points with no value), labelled
    ``missing`` in the legend ("no SSW (4 of 8)") and once over each run of consecutive ones."""
    x = np.asarray(x)
    absent = np.asarray(absent, dtype=bool)
    if not absent.any():
        return
    trans = ax.get_xaxis_transform()
    ax.plot(x[absent], np.full(int(absent.sum()), 0.03), "x", color=color, ms=7, mew=1.5,
            transform=trans, clip_on=False, zorder=5,
            label=f"{missing} ({int(absent.sum())} of {absent.size})")
    order = np.argsort(x, kind="stable")
    gone = absent[order]
    starts = np.flatnonzero(gone & ~np.r_[False, gone[:-1]])
    ends = np.flatnonzero(gone & ~np.r_[gone[1:], False])
    for i0, i1 in zip(starts, ends, strict=True):
        xs = x[order][i0:i1 + 1].astype(float)
        xc = float(np.exp(np.log(xs).mean())) if np.all(xs > 0) else float(xs.mean())
        ax.text(xc, 0.06, missing, transform=trans, ha="center", va="bottom", fontsize=7,
                color=color)
    ax.margins(y=0.12)  # (room for the marks below the data)


def label_positions(ax, x, names, fontsize: float = 7, pad: float = 0.015):
    """Name discrete positions ``x`` (materials on a modulus axis, say) inside the top of ``ax``.

    Each name is centred on its x (log axes included) and drawn with a faint vertical guide line
    through the panel; a name that would overlap one already placed goes one row lower (rows
    measured on the drawn figure), and the y range is extended upward so that the rows stay above
    the data. Call it once the axes' content, scales and limits are set. Returns the texts.
    """
    fig = ax.figure
    pts = sorted((float(a), str(n)) for a, n in zip(x, names, strict=True) if np.isfinite(a))
    trans = ax.get_xaxis_transform()
    ax.vlines([a for a, _ in pts], 0, 1, transform=trans, colors="0.85", lw=0.6, zorder=0)
    texts = [ax.text(a, 1 - pad, n, transform=trans, ha="center", va="top", fontsize=fontsize,
                     zorder=6, bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none",
                                     "alpha": 0.8})
             for a, n in pts if n]  # (an empty name: the guide line only)
    if not texts:
        return texts
    lo0, hi0 = ax.get_ylim()
    log = ax.get_yscale() == "log"
    for _ in range(3):  # (the layout moves the axes a little once the rows are known)
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        row_h = max(t.get_window_extent(renderer).height for t in texts) / ax.bbox.height * 1.15
        placed, rows = [], 0
        for t in texts:
            for row in range(len(texts)):
                t.set_y(1 - pad - row * row_h)
                box = t.get_window_extent(renderer).expanded(1.1, 1.0)
                if not any(box.overlaps(o) for o in placed):
                    break
            placed.append(box)
            rows = max(rows, row + 1)
        frac = min(0.6, 2 * pad + rows * row_h)  # the top fraction of the axes kept for the names
        if log:
            lo, hi = np.log10(lo0), np.log10(hi0)
            ax.set_ylim(lo0, 10 ** (lo + (hi - lo) / (1 - frac)))
        else:
            ax.set_ylim(lo0, lo0 + (hi0 - lo0) / (1 - frac))
    return texts

def _describe_medium(result: xr.Dataset) -> str:
    """'a ptfe wall', 'a steel_440c rod', 'steel_440c / ptfe layers' from the run's config."""
    try:
        med = json.loads(result.attrs["config"])["medium"]
    except (KeyError, ValueError):
        return "a medium"
    if med["kind"] == "wall":
        return f"a {med['material']['name']} wall"
    names = " / ".join(lay["material"]["name"] for lay in med["layers"])
    return f"a {names} rod" if med["kind"] == "rod" else f"{names} layers ({med['kind']})"


def plot_run(result: xr.Dataset, path: str | Path, sensor: int | None = None) -> Path:
    """Write the standard figure of one run (:func:`run_figure`) to ``path``."""
    plt = _plt()
    fig = run_figure(result, sensor)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def run_figure(result: xr.Dataset, sensor: int | None = None):
    """The standard two-panel figure of one run: the sensors' signal (every sensor, or
    ``sensor``; :func:`plot_sensor_signal`) and the displacements near the medium."""
    plt = _plt()
    if "sensor" not in result.dims or not result.sizes["sensor"]:  # no sensor: displacements
        fig, ax = plt.subplots(1, 1, figsize=(9.5, 4), constrained_layout=True)
        plot_displacements(result, ax)
        n_beads = int(result.bead.values.max())
        what = f"{n_beads} beads" if n_beads else "a single sphere"
        fig.suptitle(f"granwave: {what} on {_describe_medium(result)}")
        return fig
    fig, axes = plt.subplots(2, 1, figsize=(9.5, 7), constrained_layout=True, sharex=True)
    plot_sensor_signal(result, axes[0], sensor)
    plot_displacements(result, axes[1])
    axes[0].set_xlabel("")
    n_beads = int(result.bead.values.max())  # (bead 0 is the striker; "sensors" records a few)
    fig.suptitle(f"granwave: {n_beads} beads on {_describe_medium(result)}")
    return fig


def plot_strikes(traces: xr.Dataset, result: dict, path: str | Path,
                 compare: xr.Dataset | None = None) -> Path:
    """Measured strikes normalised by their incident peak, against the time from the incident
    peak, with the detected PSW and SSW marked (``result``: :func:`granwave.analysis.features.
    analyze_traces`); ``compare``: a granwave result overlaid the same way (its first sensor)."""
    plt = _plt()
    var = "force" if "force" in traces else "signal"
    kind = result.get("sensor_kind", "force")
    sign = -1.0 if kind in SIGNED_KINDS else 1.0  # (reflected waves: negative pulses)
    fig, ax = plt.subplots(figsize=(9, 4.8), constrained_layout=True)
    t = traces.time.values
    by_strike = {s["strike"]: s for s in result["strikes"]}  # (numbered from 1, as in the file)
    labels = traces["label"].values if "label" in traces.coords else None
    for k in range(traces.sizes["strike"]):
        y = traces[var].isel(strike=k).values
        s = by_strike.get(k + 1)
        if s is None:  # rejected: drawn faint, against its own maximum
            ax.plot((t - t[np.argmax(y)]) * 1e3, y / max(np.max(y), 1e-300), color="0.8", lw=0.7)
            continue
        t0, a = s["incident_time_s"], s["incident_peak_N"]
        called = str(labels[k]) if labels is not None else f"strike {k + 1}"
        line, = ax.plot((t - t0) * 1e3, y / a, lw=0.8, alpha=0.8, label=called)
        for name, marker in (("psw", "o"), ("ssw", "s")):
            if s[f"{name}_tof_s"] is not None:
                ax.plot(s[f"{name}_tof_s"] * 1e3, sign * s[f"{name}_ratio"], marker,
                        color=line.get_color(), ms=5)
    if compare is not None:
        # (drawn as the strikes are: its preload removed, AC-coupled)
        d = detect_waves(compare, sensor_kind=kind)
        f = sensor_signal(compare, kind).sel(sensor=d.sensor).values - d.preload
        ax.plot((compare.time.values - d.incident.time) * 1e3, f / (d.incident.peak - d.preload), "k--",
                lw=1.2, label=f"granwave (bead {d.sensor})")
    mean = result["mean"]
    text = [f"{len(by_strike)} of {result['n_strikes']} strikes"]
    for name in ("psw", "ssw"):
        if mean.get(f"{name}_tof_s") is not None:
            sem = result["sem"].get(f"{name}_tof_s")
            text.append(f"{name.upper()}: TOF {_us(mean[f'{name}_tof_s'])}"
                        + (f" ± {_us(sem)}" if sem is not None else "")
                        + f", ratio {mean[f'{name}_ratio']:.3f}")
    ax.text(0.98, 0.95, "\n".join(text), transform=ax.transAxes, ha="right", va="top", fontsize=8)
    ax.set_xlabel("time from the incident peak [ms]")
    ax.set_ylabel("signal / incident peak")
    ax.legend(loc="center right", fontsize=7)
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


# --- granwave fit --plot ------------------------------------------------------------------------

#: readable names of the usual unknowns on the corner plot's axes (any other column: its path)
FIT_NAMES = {
    "medium.youngs_modulus": "E of the medium",
    "wall_modulus": "E of the medium",
    "medium.damping": r"$\gamma_w$ (medium damping)",
    "wall_damping": r"$\gamma_w$ (medium damping)",
    "striker.velocity": "striker velocity",
    "velocity": "striker velocity",
    "striker.drop_height": "drop height",
    "chain.damping": r"$\gamma_c$ (chain damping)",
    "chain.radius": "bead radius",
    "medium.radius": "medium radius",
    "medium.length": "rod length",
}
_LAYER_PATH = re.compile(r"medium\.layers\[(\d+)\]\.(\w+)")
_DISCREPANCY_PATH = re.compile(r"discrepancy\.(\w+?)\.(\w+)")
#: the 2.5 / 50 / 97.5 % quantiles marked on the corner plot (the summary's 95 % interval)
FIT_QUANTILES = (0.025, 0.5, 0.975)
#: short names of the fitted features on their panels
_FEATURE_NAMES = {"psw_tof_s": "PSW time of flight", "psw_ratio": "PSW amplitude ratio",
                  "ssw_tof_s": "SSW time of flight", "ssw_ratio": "SSW amplitude ratio"}


@dataclass(frozen=True)
class FitColumn:
    """One column of a fit's samples as the corner plot shows it: its path, SI unit, and whether
    it is drawn on a log scale (a log-uniform prior)."""

    path: str
    unit: str
    log: bool = False

    @property
    def name(self) -> str:
        """A readable name: 'E of the medium', 'layer 0 thickness', the vocabulary's label of the
        path, the path itself otherwise."""
        if self.path in FIT_NAMES:
            return FIT_NAMES[self.path]
        m = _LAYER_PATH.fullmatch(self.path)
        if m:
            what = {"length": "thickness", "youngs_modulus": "E"}.get(m.group(2), m.group(2))
            return f"layer {m.group(1)} {what}"
        m = _DISCREPANCY_PATH.fullmatch(self.path)
        if m:
            return f"{m.group(1)} {m.group(2)}"
        from granwave.vocabulary import quantity

        try:  # (the vocabulary's label of any other quantity: "E of the beads (striker too)")
            return quantity(self.path).label or self.path
        except KeyError:
            return self.path


def _summary_rows(summary: Mapping) -> dict[str, dict]:
    """The per-unknown rows of a fit summary: ``unknowns`` (and ``nuisances``, where it is a table)."""
    rows: dict[str, dict] = {}
    for key in ("unknowns", "nuisances"):
        block = summary.get(key)
        if isinstance(block, Mapping):
            for name, row in block.items():
                rows.setdefault(str(name), dict(row) if isinstance(row, Mapping) else {})
    return rows


def fit_columns(result) -> list[FitColumn]:
    """The columns of ``result.samples`` (its last axis), named and with their units.

    The order is that of ``result.spec.unknowns`` when they match the samples' columns; a
    sample array with more columns is named by the keys of ``summary["unknowns"]`` in their order
    (then the names in ``summary["nuisances"]``, a table or a list, and "column k" for any left
    over). The unit and the prior come from the unknown of that path, or from the summary's row
    (``unit``, ``prior``).
    """
    spec_unknowns = list(getattr(result.spec, "unknowns", ()) or ())
    k = int(np.shape(result.samples)[-1])
    rows = _summary_rows(result.summary)
    if len(spec_unknowns) == k:
        names = [u.path for u in spec_unknowns]
    else:
        unknowns = result.summary.get("unknowns")
        names = [str(n) for n in unknowns] if isinstance(unknowns, Mapping) else []
        nuisances = result.summary.get("nuisances")
        if isinstance(nuisances, (Mapping, list, tuple)):
            names += [str(n) for n in nuisances if isinstance(n, str) and str(n) not in names]
        names += [u.path for u in spec_unknowns if u.path not in names]
        names = (names + [f"column {j}" for j in range(len(names), k)])[:k]
    by_path = {u.path: u for u in spec_unknowns}
    cols = []
    for name in names:
        u, row = by_path.get(name), rows.get(name, {})
        unit = (u.unit if u is not None else row.get("unit")) or "1"
        prior = u.prior if u is not None else row.get("prior", "uniform")
        cols.append(FitColumn(name, str(unit), prior == "log-uniform"))
    return cols


def _prefixed(unit: str, typical: float) -> tuple[float, str]:
    """(factor, unit text) for showing values near ``typical`` (SI) with an engineering prefix:
    value / factor in the returned unit ('GPa', 'mm', 'µs'); units without prefixes as they are."""
    if unit in ("", "1"):
        return 1.0, ""
    if unit not in _PREFIXABLE or not (np.isfinite(typical) and typical != 0):
        return 1.0, unit
    eng = int(np.clip(3 * (np.floor(np.log10(abs(typical))) // 3), min(_PREFIXES), max(_PREFIXES)))
    return 10.0 ** eng, f"{_PREFIXES[eng]}{unit}"


def _display_unit(path: str, unit: str, typical: float) -> tuple[float, str]:
    """(factor, unit text) in which the column ``path`` is shown: the vocabulary's display unit of
    the quantity (its widget's: GPa for a modulus, mm for a length), else an engineering prefix
    for values near ``typical`` (:func:`_prefixed`)."""
    from granwave.vocabulary import quantity

    try:
        widget = quantity(path).widget
    except KeyError:
        widget = None
    if widget is not None and widget.exponent in _PREFIXES and unit in _PREFIXABLE:
        return 10.0 ** widget.exponent, f"{_PREFIXES[widget.exponent]}{unit}"
    return _prefixed(unit, typical)


def _log_ticks(lo: float, hi: float) -> list[float]:
    """Round values between ``lo`` and ``hi`` (> 0; the ends kept clear by 4 % of the range in
    log10) for an axis in log10 of the value: 1, 2, 5 x 10^k over a decade or more, else the
    round values a linear axis would take; two to four of them."""
    from matplotlib.ticker import MaxNLocator

    span = np.log10(hi) - np.log10(lo)
    a, b = 10.0 ** (np.log10(lo) + 0.04 * span), 10.0 ** (np.log10(hi) - 0.04 * span)
    ticks: list[float] = []
    if b / a >= 10.0:
        for steps in ((1.0,), (1.0, 3.0), (1.0, 2.0, 5.0)):
            got = [m * 10.0 ** k for k in range(int(np.floor(np.log10(a))), int(np.ceil(np.log10(b))) + 1)
                   for m in steps if a <= m * 10.0 ** k <= b]
            if len(got) >= 2:
                ticks = got
                break
    if not ticks:
        ticks = [float(v) for v in MaxNLocator(3, steps=[1, 2, 2.5, 5, 10]).tick_values(a, b) if a <= v <= b]
    if len(ticks) > 4:
        ticks = ticks[:: -(-len(ticks) // 4)]
    return ticks


def _tick_text(v: float) -> str:
    return f"{v:.3g}"


def _best_row(result, cols: list[FitColumn]) -> np.ndarray:
    """The best point (the summary's MAP per column; else the sample of the highest log
    posterior), SI, NaN where unknown."""
    rows = _summary_rows(result.summary)
    best = np.array([rows.get(c.path, {}).get("map") for c in cols], dtype=float)
    if np.isnan(best).any():
        lp = np.asarray(result.log_prob, dtype=float)
        samples = np.asarray(result.samples, dtype=float)
        if lp.shape == samples.shape[:-1] and np.isfinite(lp).any():
            i = np.unravel_index(int(np.argmax(np.where(np.isfinite(lp), lp, -np.inf))), lp.shape)
            best = np.where(np.isnan(best), samples[i], best)
    return best


def _kept_samples(result) -> np.ndarray:
    """The samples as (n, columns), those of a finite log posterior only."""
    samples = np.asarray(result.samples, dtype=float)
    flat = samples.reshape(-1, samples.shape[-1])
    lp = np.asarray(result.log_prob, dtype=float)
    keep = np.all(np.isfinite(flat), axis=1)
    if lp.shape == samples.shape[:-1]:
        keep &= np.isfinite(lp.reshape(-1))
    return flat[keep]


@dataclass(frozen=True)
class FeatureSet:
    """The features of one data set of a fit as the figure shows them: the observed means, their
    sigmas, the model at the best point (from the summary) and the per-strike values."""

    name: str
    observed: dict
    sigma: dict
    predicted: dict
    strikes: tuple = ()


def feature_sets(result) -> list[FeatureSet]:
    """The specimen's features (``summary["features"]``) and those of any reference data sets
    (``summary["references"]``), with their strikes from the spec (none for published means)."""
    s, spec = result.summary, result.spec

    def strikes_of(data) -> tuple:
        if data is None or getattr(data, "source", "") == "published means":
            return ()
        return tuple(getattr(data, "strikes", ()) or ())

    feats = s.get("features") or {}
    sets = [FeatureSet("specimen", dict(feats.get("observed") or {}), dict(feats.get("sigma") or {}),
                       dict(feats.get("predicted") or {}), strikes_of(getattr(spec, "data", None)))]
    spec_refs = list(getattr(spec, "references", ()) or ())
    for i, r in enumerate(s.get("references") or []):
        if not isinstance(r, Mapping):
            continue
        data = getattr(spec_refs[i], "data", None) if i < len(spec_refs) else None
        sets.append(FeatureSet(str(r.get("name") or f"reference {i + 1}"), dict(r.get("observed") or {}),
                               dict(r.get("sigma") or {}), dict(r.get("predicted") or {}), strikes_of(data)))
    return sets


#: the prefix of a feature's variable in a fit's posterior predictive (granwave.study.inverse.predictive)
_PREDICTIVE = "predictive_"


def posterior_predictive(result, draws: int = 64) -> tuple[list[dict], str | None]:
    """The 2.5 / 50 / 97.5 % quantiles of the model's fitted features over the first ``draws``
    posterior draws the fit kept (``result.predictive``: the fit ran them; nothing is run here):
    per data set (the specimen first) ``{feature: (2.5 %, 50 %, 97.5 %)}``; and a note when they
    are not drawn."""
    if draws <= 0 or not len(_kept_samples(result)):
        return [], None
    if np.shape(result.samples)[-1] != len(getattr(result.spec, "unknowns", ()) or ()):
        return [], "posterior predictive not drawn: the samples have columns the fit's unknowns do not name"
    ppc = getattr(result, "predictive", None)
    if ppc is None:
        return [], ("posterior predictive not drawn: this fit result has none (fit with predictive=0, or "
                    "made before fits kept it): run the fit again to draw it")
    if not ppc.sizes.get("draw", 0):
        return [], "posterior predictive not drawn: the fit kept no draw (no sample of a finite posterior)"
    shown = ppc.isel(draw=slice(0, draws))
    out = []
    for d in range(shown.sizes["data_set"]):
        qs = {}
        for name, da in shown.data_vars.items():
            v = np.asarray(da.isel(data_set=d), dtype=float)
            v = v[np.isfinite(v)]
            if str(name).startswith(_PREDICTIVE) and v.size:
                qs[str(name)[len(_PREDICTIVE):]] = tuple(float(x) for x in np.quantile(v, FIT_QUANTILES))
        out.append(qs)
    return out, None


def _corner_panels(result, sub, cols: list[FitColumn], flat: np.ndarray, size: tuple[float, float],
                   top_in: float) -> None:
    """The corner plot of ``flat`` (n, columns) into the subfigure ``sub`` of ``size`` inches, its
    panels ``top_in`` inches below the top."""
    import corner

    k = len(cols)
    shown, labels, factors, logs = [], [], [], []
    for j, c in enumerate(cols):
        x = flat[:, j]
        log = c.log and bool(np.all(x > 0))
        factor, unit = _display_unit(c.path, c.unit, float(np.max(np.abs(np.quantile(x, [0.025, 0.975])))))
        shown.append(np.log10(x / factor) if log else x / factor)
        labels.append((f"{c.name} [{unit}]" if unit else c.name) + (" (log scale)" if log else ""))
        factors.append(factor)
        logs.append(log)
    ranges = []
    for y in shown:
        lo, hi = float(np.min(y)), float(np.max(y))
        if not hi > lo:  # (a column that never moved: a small range around it)
            pad = 1e-6 * abs(lo) if lo else 1e-6
            lo, hi = lo - pad, hi + pad
        ranges.append((lo, hi))
    corner.corner(np.column_stack(shown), fig=sub, labels=labels, range=ranges, bins=20,
                  quantiles=list(FIT_QUANTILES), show_titles=False, max_n_ticks=4,
                  label_kwargs={"fontsize": 9}, plot_datapoints=True, data_kwargs={"alpha": 0.15, "ms": 1.5},
                  hist_kwargs={"color": "k"})
    axes = np.array(sub.axes).reshape(k, k)
    _corner_ticks(axes, ranges, logs)
    w, h = size
    panel = 2.0 * k + 0.1 * (k - 1)
    sub.subplots_adjust(left=1.15 / w, right=1.0 - 0.25 / w, top=1.0 - top_in / h,
                        bottom=1.0 - (top_in + panel) / h, wspace=0.05, hspace=0.05)
    best = _best_row(result, cols)
    best_shown = [np.log10(b / f) if lg else b / f for b, f, lg in zip(best, factors, logs, strict=True)]
    q = np.quantile(flat, FIT_QUANTILES, axis=0)
    for i, c in enumerate(cols):
        ax = axes[i, i]
        ax.set_title(f"{c.name}\n{format_quantity(q[1, i], c.unit)}\n[{format_quantity(q[0, i], c.unit)}, "
                     f"{format_quantity(q[2, i], c.unit)}]", fontsize=8)
        if np.isfinite(best_shown[i]):
            ax.plot([best_shown[i]], [0.0], "^", color="tab:red", ms=7, clip_on=False, zorder=6,
                    transform=ax.get_xaxis_transform())
        for j in range(i):
            if np.isfinite(best_shown[i]) and np.isfinite(best_shown[j]):
                axes[i, j].plot([best_shown[j]], [best_shown[i]], "x", color="tab:red", ms=8, mew=2, zorder=6)
    for ax in axes.flat:
        ax.tick_params(labelsize=8)
    _fit_labels(sub, axes)
    sub.text(0.5, 1.0 - (top_in + panel + 1.0) / h, "dashed: the 2.5, 50 and 97.5 % quantiles;\nred: the best "
             "point (MAP)", ha="center", va="top", fontsize=8, color="0.25")


def _corner_ticks(axes: np.ndarray, ranges: list[tuple[float, float]], logs: list[bool]) -> None:
    """The corner plot's ticks: a log column's at round values of its unit (its axis holds log10 of
    them), a linear column's at most three inside its range; labelled upright on the bottom row and
    the left column only (as corner does)."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, MaxNLocator, NullFormatter, ScalarFormatter

    k = len(logs)
    for j in range(k):
        lo, hi = ranges[j]
        if logs[j]:
            ticks = [float(np.log10(v)) for v in _log_ticks(10.0 ** lo, 10.0 ** hi)]

            def locator(ticks=ticks):
                return FixedLocator(ticks)

            def formatter():
                return FuncFormatter(lambda p, _: _tick_text(10.0 ** p))
        else:
            def locator():
                return MaxNLocator(3, prune="both")

            def formatter():
                return ScalarFormatter(useOffset=False)
        for i in range(j, k):  # (column j: the x axes of rows j..k-1, the y axes of row j)
            axes[i, j].xaxis.set_major_locator(locator())
            axes[i, j].xaxis.set_major_formatter(formatter() if i == k - 1 else NullFormatter())
        for i in range(j):
            axes[j, i].yaxis.set_major_locator(locator())
            axes[j, i].yaxis.set_major_formatter(formatter() if i == 0 else NullFormatter())
    for ax in axes.flat:
        ax.tick_params(axis="x", labelrotation=0)
        ax.tick_params(axis="y", labelrotation=0)


def _fit_labels(sub, axes: np.ndarray) -> None:
    """Axis labels that would run into their neighbours' put their unit on a second line."""
    k = axes.shape[0]
    sub.figure.canvas.draw()
    renderer = sub.figure.canvas.get_renderer()
    for j in range(k):
        for ax, which in ((axes[k - 1, j], "x"), (axes[j, 0], "y") if j else (None, "y")):
            if ax is None:
                continue
            label = ax.xaxis.label if which == "x" else ax.yaxis.label
            size = ax.get_window_extent(renderer)
            box = label.get_window_extent(renderer)
            room = size.width if which == "x" else size.height
            if (box.width if which == "x" else box.height) > 0.95 * room and " [" in label.get_text():
                label.set_text(label.get_text().replace(" [", "\n[", 1))


def _feature_panel(ax, fs: FeatureSet, f: str, ppc: dict, named: bool) -> None:
    """One fitted feature of one data set: its strikes, their mean with its sigma, the model."""
    obs, sig, pred = fs.observed[f], fs.sigma.get(f), fs.predicted.get(f)
    metric = METRICS.get(f)
    factor, unit = _prefixed(metric.unit if metric else "1", obs)
    y = np.array([np.nan if s.get(f) is None else s[f] for s in fs.strikes], dtype=float) / factor
    err = np.array([np.nan if s.get(f"{f}_err") is None else s[f"{f}_err"] for s in fs.strikes],
                   dtype=float) / factor
    n = y.size
    ok = np.isfinite(y)
    if ok.any():
        yerr = np.where(np.isfinite(err[ok]), err[ok], 0.0) if np.isfinite(err[ok]).any() else None
        ax.errorbar(np.arange(n)[ok], y[ok], yerr=yerr, fmt="o", color="0.5", ms=3.5, lw=0.8, label="strikes")
    xm, xp = n + 0.8, n + 1.8
    if sig is not None:
        ax.axhspan((obs - sig) / factor, (obs + sig) / factor, color="0.88", zorder=0)
        ax.errorbar([xm], [obs / factor], yerr=[sig / factor], fmt="s", color="k", capsize=4, ms=5,
                    label=r"observed mean $\pm\,\sigma$")
    ax.axhline(obs / factor, color="0.45", lw=0.8, zorder=1)
    if f in ppc:
        lo, med, hi = (v / factor for v in ppc[f])
        ax.errorbar([xp], [med], yerr=[[max(med - lo, 0.0)], [max(hi - med, 0.0)]], fmt="none",
                    ecolor="tab:red", capsize=4, alpha=0.6, lw=2, label="model, 95 % of posterior draws")
    title = f"{fs.name}: {f}" if named else f
    if pred is not None:
        ax.plot([xp], [pred / factor], "D", color="tab:red", ms=6, label="model at the best point")
        if sig:
            title += f"\nbest model {(pred - obs) / sig:+.2f} $\\sigma$ from the mean"
    else:
        title += "\nthe best model has none"
    ax.set_title(title, fontsize=9)
    ticks, names = ([(n - 1) / 2], [f"{n} strikes"]) if n else ([], [])
    ax.set_xticks([*ticks, xm, xp])
    ax.set_xticklabels([*names, "mean", "model"], fontsize=8)
    ax.set_xlim(-0.8, xp + 0.8)
    ax.tick_params(axis="y", labelsize=8)
    name = _FEATURE_NAMES.get(f, f)
    ax.set_ylabel(f"{name} [{unit}]" if unit else name, fontsize=9)


def fit_figure(result, *, predictive: int = 64):
    """The figure of a fit (:class:`granwave.study.inverse.FitResult`): the corner plot of the samples
    (left subfigure) and the measured vs predicted features (right subfigure).

    Corner plot: every column of ``result.samples`` (:func:`fit_columns`) in the unknown's unit,
    the vocabulary's display unit where it has one ('GPa' for a modulus, 'mm' for a length), else
    SI with an engineering prefix; a log-uniform unknown on a log scale (its axis holds log10 of
    the value in that unit, its ticks labelled in the unit); the 2.5, 50 and 97.5 % quantiles
    dashed on each histogram (and written above it), the best point (MAP) in red; one unknown
    gives one histogram. An axis label wider than its panel puts its unit on a second line. Feature panels: per fitted
    feature of each data set (:func:`feature_sets`) the per-strike values (with their detection
    errors when known), the observed mean with the likelihood's sigma, the model at the best point
    and, with ``predictive`` > 0, the 95 % range of the model over at most that many of the
    posterior draws the fit kept (:func:`posterior_predictive`; the figure runs no model).

    ``fig.subfigs[0]`` holds the corner axes (columns x columns, those above the diagonal
    empty), ``fig.subfigs[1]`` one axes per feature and data set.
    """
    plt = _plt()
    cols = fit_columns(result)
    flat = _kept_samples(result)
    if not len(flat):
        raise ValueError("fit plot: no sample of a finite posterior to draw (every run failed or lacked a "
                         "feature)")
    sets = feature_sets(result)
    panels = [(i, f) for i, fs in enumerate(sets) for f in fs.observed]
    k, nf = len(cols), len(panels)
    ncols = 1 if nf <= 2 else (2 if nf <= 8 else 3)  # (the feature panels)
    nrows = -(-nf // ncols)
    top, head, foot = 0.85, 0.55, 1.0  # inches: the diagonal's titles, the figure's title, the legend
    w_corner = 1.15 + 2.0 * k + 0.1 * (k - 1) + 0.25
    h_corner = top + 2.0 * k + 0.1 * (k - 1) + 1.5
    w_feat = 4.4 * ncols + 0.3
    h = max(h_corner, 2.5 * nrows + 0.35 + foot)
    fig = plt.figure(figsize=(w_corner + w_feat, h + head))
    sub_c, sub_f = fig.subfigures(1, 2, width_ratios=[w_corner, w_feat])
    _corner_panels(result, sub_c, cols, flat, (w_corner, h + head), top + head)
    ppc, note = posterior_predictive(result, predictive) if predictive else ([], None)
    axes = list(sub_f.subplots(nrows, ncols, squeeze=False).flat) if nf else []
    for ax in axes[nf:]:  # (an odd number of panels: the last cells stay empty)
        ax.remove()
    axes = axes[:nf]
    if nf:
        sub_f.subplots_adjust(left=0.85 / w_feat, right=1.0 - 0.15 / w_feat, top=1.0 - (head + 0.45) / (h + head),
                              bottom=(foot + 0.3) / (h + head), hspace=0.75, wspace=0.45)
    for ax, (i, f) in zip(axes, panels, strict=True):
        _feature_panel(ax, sets[i], f, ppc[i] if i < len(ppc) else {}, len(sets) > 1)
    if axes:
        seen: dict[str, object] = {}
        for ax in axes:
            for hd, lab in zip(*ax.get_legend_handles_labels(), strict=True):
                seen.setdefault(lab, hd)
        sub_f.legend(list(seen.values()), list(seen), loc="lower center", ncols=2, fontsize=8, frameon=False,
                     bbox_to_anchor=(0.5, 0.25 / (h + head)))
    if note:
        sub_f.text(0.5, 0.02 / (h + head), note, ha="center", va="bottom", fontsize=7, color="0.35")
    s = result.summary
    smp = s.get("sampler", {})
    n_strikes = s.get("n_strikes", len(sets[0].strikes))
    walkers = smp.get("walkers", np.shape(result.samples)[1])
    refs = f" and {len(sets) - 1} reference data set{'s' if len(sets) > 2 else ''}" if len(sets) > 1 else ""
    fig.suptitle(f"granwave fit: {k} unknown{'s' if k != 1 else ''} from {n_strikes} strikes{refs} ({walkers} "
                 f"walkers x {smp.get('steps', '?')} steps, {s.get('evaluations', '?')} forward runs)", fontsize=11)
    return fig


def plot_fit(result, path: str | Path, *, predictive: int = 64, dpi: int = 120) -> Path:
    """Write :func:`fit_figure` of a fit (:class:`granwave.study.inverse.FitResult`) to ``path`` (the
    format from its suffix: PNG, PDF, SVG...)."""
    plt = _plt()
    fig = fit_figure(result, predictive=predictive)
    path = Path(path)
    try:
        fig.savefig(path, dpi=dpi)
    finally:
        plt.close(fig)
    return path


__all__ = ["FIT_NAMES", "FIT_QUANTILES", "MICRO", "FeatureSet", "FitColumn", "feature_sets", "fit_columns",
           "fit_figure", "label_positions", "mark_missing", "plot_displacements", "plot_fit", "plot_run",
           "plot_sensor_force", "plot_sensor_signal", "plot_strikes", "plot_with_gaps", "posterior_predictive",
           "run_figure", "signal_label"]
