"""Standard figures (matplotlib is imported lazily, only when a plot is drawn).

Units on the figures: time axes in ms, durations (times of flight, contact) in µs, displacements in
µm (the micro sign, U+00B5).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import xarray as xr

from granwave.analysis import detect_waves, wall_contact_interval

#: the micro sign of "µm", "µs" (U+00B5)
MICRO = "\u00b5"
#: the sign convention of ``displacement`` and ``medium_displacement`` (see results.build_dataset)
DISPLACEMENT_CONVENTION = "from the touching state, + toward the medium"


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _us(seconds: float) -> str:
    """A duration in µs: '644 µs' (one decimal below 100 µs)."""
    v = seconds * 1e6
    return f"{v:.1f} {MICRO}s" if abs(v) < 100 else f"{v:.0f} {MICRO}s"


def plot_sensor_force(result: xr.Dataset, ax, sensor: int | None = None) -> None:
    """Sensor force history with incident / PSW / SSW marked, TOF and ratios annotated (Fig. 3).

    The time axis is in ms, the times of flight in µs.
    """
    d = detect_waves(result, sensor)
    t_ms = result.time.values * 1e3
    ax.plot(t_ms, result.sensor_force.sel(sensor=d.sensor).values, color="k", lw=1.0)
    marks = [("incident", d.incident, "tab:blue"), ("PSW", d.psw, "tab:red"),
             ("SSW", d.ssw, "tab:green")]
    for label, p, color in marks:
        if p is None:
            continue
        ax.plot(p.time * 1e3, p.peak, "o", color=color, label=f"{label}: {p.peak:.1f} N")
    text = []
    if d.psw is not None:
        text.append(f"PSW: TOF = {_us(d.psw_time_of_flight)}, "
                    f"ratio = {d.psw_amplitude_ratio:.3f}")
        ax.annotate("", xy=(d.psw.time * 1e3, d.psw.peak * 1.08),
                    xytext=(d.incident.time * 1e3, d.psw.peak * 1.08),
                    arrowprops={"arrowstyle": "<->", "color": "tab:red"})
    text.append("SSW: " + ("absent" if d.ssw is None else
                           f"TOF = {_us(d.ssw_time_of_flight)}, "
                           f"ratio = {d.ssw_amplitude_ratio:.3f}"))
    ax.text(0.98, 0.95, "\n".join(text), transform=ax.transAxes, ha="right", va="top", fontsize=8)
    ax.set_xlabel("time since impact [ms]")
    ax.set_ylabel(f"force at bead {d.sensor} [N]")
    ax.legend(loc="center right", fontsize=8)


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
    wall). Displacements are measured from the touching state, positive toward the medium.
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
    """The standard two-panel figure of one run: sensor force and displacements near the medium."""
    plt = _plt()
    if "sensor" not in result.dims or not result.sizes["sensor"]:  # no sensor: displacements
        fig, ax = plt.subplots(1, 1, figsize=(9.5, 4), constrained_layout=True)
        plot_displacements(result, ax)
        n_beads = int(result.bead.values.max())
        what = f"{n_beads} beads" if n_beads else "a single sphere"
        fig.suptitle(f"granwave: {what} on {_describe_medium(result)}")
        return fig
    fig, axes = plt.subplots(2, 1, figsize=(9.5, 7), constrained_layout=True, sharex=True)
    plot_sensor_force(result, axes[0], sensor)
    plot_displacements(result, axes[1])
    axes[0].set_xlabel("")
    n_beads = int(result.bead.values.max())  # (bead 0 is the striker; "sensors" records a few)
    fig.suptitle(f"granwave: {n_beads} beads on {_describe_medium(result)}")
    return fig


def plot_strikes(traces: xr.Dataset, result: dict, path: str | Path,
                 compare: xr.Dataset | None = None) -> Path:
    """Measured strikes normalised by their incident peak, against the time from the incident
    peak, with the detected PSW and SSW marked (``result``: :func:`granwave.features.
    analyze_traces`); ``compare``: a granwave result overlaid the same way (its first sensor)."""
    plt = _plt()
    var = "force" if "force" in traces else "signal"
    fig, ax = plt.subplots(figsize=(9, 4.8), constrained_layout=True)
    t = traces.time.values
    by_strike = {s["strike"]: s for s in result["strikes"]}
    for k in range(traces.sizes["strike"]):
        y = traces[var].isel(strike=k).values
        s = by_strike.get(k)
        if s is None:  # rejected: drawn faint, against its own maximum
            ax.plot((t - t[np.argmax(y)]) * 1e3, y / max(np.max(y), 1e-300), color="0.8", lw=0.7)
            continue
        t0, a = s["incident_time_s"], s["incident_peak"]
        line, = ax.plot((t - t0) * 1e3, y / a, lw=0.8, alpha=0.8, label=f"strike {k}")
        for name, marker in (("psw", "o"), ("ssw", "s")):
            if s[f"{name}_tof_s"] is not None:
                ax.plot(s[f"{name}_tof_s"] * 1e3, s[f"{name}_ratio"], marker, color=line.get_color(),
                        ms=5)
    if compare is not None:
        d = detect_waves(compare)
        f = compare.sensor_force.sel(sensor=d.sensor).values
        ax.plot((compare.time.values - d.incident.time) * 1e3, f / d.incident.peak, "k--", lw=1.2,
                label=f"granwave (bead {d.sensor})")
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


__all__ = ["MICRO", "label_positions", "mark_missing", "plot_displacements", "plot_run",
           "plot_sensor_force", "plot_strikes", "plot_with_gaps", "run_figure"]
