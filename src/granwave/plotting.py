"""Standard figures (matplotlib is imported lazily, only when a plot is drawn)."""

from __future__ import annotations

import json
from pathlib import Path

import xarray as xr

from granwave.analysis import detect_waves, wall_contact_interval


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def plot_sensor_force(result: xr.Dataset, ax, sensor: int | None = None) -> None:
    """Sensor force history with incident / PSW / SSW marked, TOF and ratios annotated (Fig. 3)."""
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
        text.append(f"PSW: TOF = {d.psw_time_of_flight * 1e3:.3f} ms, "
                    f"ratio = {d.psw_amplitude_ratio:.3f}")
        ax.annotate("", xy=(d.psw.time * 1e3, d.psw.peak * 1.08),
                    xytext=(d.incident.time * 1e3, d.psw.peak * 1.08),
                    arrowprops={"arrowstyle": "<->", "color": "tab:red"})
    text.append("SSW: " + ("absent" if d.ssw is None else
                           f"TOF = {d.ssw_time_of_flight * 1e3:.3f} ms, "
                           f"ratio = {d.ssw_amplitude_ratio:.3f}"))
    ax.text(0.98, 0.95, "\n".join(text), transform=ax.transAxes, ha="right", va="top", fontsize=8)
    ax.set_xlabel("time [ms]")
    ax.set_ylabel(f"force at bead {d.sensor} [N]")
    ax.legend(loc="center right", fontsize=8)


def plot_displacements(result: xr.Dataset, ax, n_last: int | None = None) -> None:
    """Displacement histories of the striker and beads (Fig. 5), the last bead in bold."""
    t_ms = result.time.values * 1e3
    beads = result.bead.values
    chosen = beads if n_last is None else beads[-n_last:]
    last = beads[-1]
    for b in chosen:
        u = result.displacement.sel(bead=b).values * 1e6
        ax.plot(t_ms, u, lw=2.0 if b == last else 0.8,
                color="tab:red" if b == last else None,
                label=f"bead {b} (last)" if b == last else None)
    ax.plot(t_ms, result.medium_displacement.values * 1e6, "k--", lw=1.0, label="medium top")
    a, b = wall_contact_interval(result)
    ax.axvspan(a * 1e3, b * 1e3, color="tab:red", alpha=0.1,
               label=f"wall contact {1e6 * (b - a):.0f} us")
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("displacement [um]")
    ax.legend(loc="upper left", fontsize=8)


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
    """The standard two-panel figure of one run: sensor force and displacements near the medium."""
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(8, 7), constrained_layout=True)
    plot_sensor_force(result, axes[0], sensor)
    plot_displacements(result, axes[1])
    fig.suptitle(f"granwave: {result.sizes['bead'] - 1} beads on {_describe_medium(result)}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


__all__ = ["plot_displacements", "plot_run", "plot_sensor_force"]
