"""The natural figure of a sweep: lines for one axis (or for two, when the second is short), maps for
two, a Fig.-4 surface for histories.

Labels come from the store's attributes: ``long_name`` and ``units`` of each output and axis (values
shown in a convenient SI prefix: µs, µm, GPa), the sweep's ``title`` as the figure title. Missing
values (NaN: a wave absent at that point, or a failed point) are gaps in the lines and blank cells
in the maps, never zeros.
"""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import xarray as xr

from granwave.plotting import MICRO, _plt, mark_missing, plot_with_gaps
from granwave.vocabulary import label

#: a second axis with at most this many values is drawn as one line per value, not as a map
MAX_LINES = 8
#: units shown with an SI prefix chosen from the magnitude of the values
_PREFIXED = ("s", "m", "Pa", "J")
_PREFIXES = ((1e-9, "n"), (1e-6, MICRO), (1e-3, "m"), (1.0, ""), (1e3, "k"), (1e6, "M"),
             (1e9, "G"))


def _scale(units: str, values) -> tuple[float, str]:
    """(factor, unit) to show ``values`` of ``units`` with: seconds of ~1e-4 become µs, etc."""
    if units in ("", "1"):
        return 1.0, ""
    if units not in _PREFIXED:
        return 1.0, units
    v = np.abs(np.asarray(values, dtype=float))
    v = v[np.isfinite(v) & (v > 0)]
    if not v.size:
        return 1.0, units
    top = float(v.max())
    p, prefix = 1.0, ""
    for p_, prefix_ in _PREFIXES:
        if top >= p_:
            p, prefix = p_, prefix_
    return 1.0 / p, prefix + units


def _unit_suffix(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def _var_label(da: xr.DataArray, unit: str, width: int = 72) -> str:
    """'time of flight of the primary reflected solitary wave [µs]' (wrapped)."""
    text = str(da.attrs.get("long_name", da.name)) + _unit_suffix(unit)
    return "\n".join(textwrap.wrap(text, width)) or str(da.name)


def _axis_label(ds: xr.Dataset, name: str, unit: str, width: int = 80) -> str:
    """'medium.youngs_modulus [GPa]' with the axis' description below it (wrapped)."""
    c = ds[name]
    path = c.attrs.get("path", name)
    head = f"{path}{_unit_suffix(unit)}"
    desc = c.attrs.get("long_name") or label(path)  # (an older store: the vocabulary's label)
    desc = None if desc == path else desc
    if desc and desc != head:
        head += "\n" + "\n".join(textwrap.wrap(f"({desc})", width))
    return head


def _is_log(ds, name) -> bool:
    c = ds[name]
    if c.attrs.get("spacing") == "logspace":
        return True
    v = np.asarray(c.values)
    return v.dtype.kind in "fiu" and v.size > 2 and np.all(v > 0) and v.max() / v.min() > 50


def _numeric(v) -> bool:
    return np.asarray(v).dtype.kind in "fiu"


def _fmt(v, unit: str = "") -> str:
    tail = f" {unit}" if unit and unit != "1" else ""
    if isinstance(v, float | np.floating):
        return f"{float(v):.4g}" + tail
    return str(v) + tail


def _missing_label(name: str) -> str:
    return {"ssw": "no SSW", "psw": "no PSW"}.get(name[:3], "missing")


def _edges(v: np.ndarray, log: bool) -> np.ndarray:
    """Cell edges around the centres ``v`` (geometric midpoints on a log axis)."""
    v = np.asarray(v, dtype=float)
    if v.size == 1:
        return np.array([v[0] / 1.5, v[0] * 1.5]) if log else np.array([v[0] - 0.5, v[0] + 0.5])
    w = np.log(v) if log else v
    mid = 0.5 * (w[1:] + w[:-1])
    e = np.concatenate([[2 * w[0] - mid[0]], mid, [2 * w[-1] - mid[-1]]])
    return np.exp(e) if log else e


def _coord(ds, name):
    """(values to plot at, factor, unit, tick labels or None) of an axis coordinate."""
    v = np.asarray(ds[name].values)
    if not _numeric(v):
        return np.arange(v.size, dtype=float), 1.0, "", [str(x) for x in v]
    f, u = _scale(ds[name].attrs.get("units", ""), v)
    return v * f, f, u, None


def _lines(ax, ds, sub, name, x, line_dim=None, note: str | None = None):
    """``name`` against axis ``x``: one line, or one per value of ``line_dim`` (with a legend);
    ``note`` goes under the x label."""
    da = sub[name].load()
    f, unit = _scale(da.attrs.get("units", ""), da.values)
    xv, _, xunit, xticks = _coord(ds, x)
    missing = _missing_label(name)
    # (discrete values, materials say, are markers: no line joins them)
    fmt, ms = ("o-", 3) if xticks is None else ("o", 5)
    if line_dim is None:
        plot_with_gaps(ax, xv, da.values * f, fmt, ms=ms, missing=missing)
    else:
        lv = np.asarray(ds[line_dim].values)
        lf, lunit = _scale(ds[line_dim].attrs.get("units", ""), lv) if _numeric(lv) else (1, "")
        cmap = _plt().get_cmap("viridis")
        n = lv.size
        for k in range(n):
            y = da.isel({line_dim: k}).transpose(x).values * f
            color = cmap(0.85 * k / max(n - 1, 1))
            val = lv[k] * lf if _numeric(lv) else lv[k]
            plot_with_gaps(ax, xv, y, fmt, ms=ms, color=color, label=_fmt(val), missing=None)
        # (a cross at each x where some line has no value)
        mark_missing(ax, xv, ~np.isfinite(da.transpose(x, line_dim).values).all(axis=1), missing)
        c = ds[line_dim]
        title = f"{c.attrs.get('path', line_dim)}{_unit_suffix(lunit)}"
        ax.legend(title=title, fontsize=7, title_fontsize=7, ncol=2 if n > 4 else 1)
    if line_dim is None and ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    if not np.isfinite(da.values).any():
        ax.text(0.5, 0.5, f"{missing}: no value at any point", transform=ax.transAxes,
                ha="center", va="center", color="0.3")
        ax.set_yticks([])
    xlabel = _axis_label(ds, x, xunit)
    if note:
        xlabel += "\n" + note
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel(f"{name}{_unit_suffix(unit)}")
    if xticks is not None:
        ax.set_xticks(xv, xticks, rotation=30 if max(map(len, xticks)) > 6 else 0)
        ax.set_xlim(-0.5, len(xticks) - 0.5)
    elif _is_log(ds, x):
        ax.set_xscale("log")
    elif ds[x].dtype.kind in "iu":
        from matplotlib.ticker import MaxNLocator  # (lazy: matplotlib loads when a figure is drawn)

        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.grid(alpha=0.3)
    ax.set_title(_var_label(da, unit), fontsize=9)


def _map(fig, ax, ds, sub, name, x, y):
    """``name`` as a colour map over axes ``x`` (horizontal) and ``y``; NaN cells blank."""
    da = sub[name].load()
    f, unit = _scale(da.attrs.get("units", ""), da.values)
    z = np.ma.masked_invalid(da.transpose(y, x).values * f)
    xv, _, xunit, xticks = _coord(ds, x)
    yv, _, yunit, yticks = _coord(ds, y)
    xlog = xticks is None and _is_log(ds, x)
    ylog = yticks is None and _is_log(ds, y)
    m = ax.pcolormesh(_edges(xv, xlog), _edges(yv, ylog), z, shading="flat", cmap="viridis")
    fig.colorbar(m, ax=ax, label=f"{name}{_unit_suffix(unit)}")
    ax.set_xlabel(_axis_label(ds, x, xunit), fontsize=8)
    ax.set_ylabel(_axis_label(ds, y, yunit, width=40), fontsize=8)
    if xlog:
        ax.set_xscale("log")
    if ylog:
        ax.set_yscale("log")
    if xticks is not None:
        ax.set_xticks(xv, xticks)
    if yticks is not None:
        ax.set_yticks(yv, yticks)
    title = _var_label(da, unit)
    if np.ma.count_masked(z):
        title += "\n(blank: " + ("no value" if _missing_label(name) == "missing"
                                 else _missing_label(name)) + ")"
    ax.set_title(title, fontsize=9)


def plot_sweep(ds: xr.Dataset, path: str | Path) -> Path:
    """Draw the sweep of ``ds`` (:func:`sweep_figure`) to ``path``."""
    plt = _plt()
    fig = sweep_figure(ds)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def sweep_figure(ds: xr.Dataset):
    """The figure of the sweep of ``ds`` (a matplotlib Figure; :func:`plot_sweep` saves it).

    One axis: each scalar output against it (lines). Two axes of which one has at most
    :data:`MAX_LINES` values: each output against the longer axis, one line per value of the short
    one (legend). Otherwise a colour map per output over the first two axes (others at their first
    value). With a ``sensor_force`` history: additionally the Fig.-4-style surface, force over time
    and the first axis (others at their first value). The sweep's title heads the figure; missing
    values are gaps (lines) or blank cells (maps).
    """
    plt = _plt()
    try:
        order = json.loads(ds.attrs["granwave_sweep"])["outputs"]
    except (KeyError, ValueError):
        order = sorted(ds.data_vars)
    hist = "sensor_force" if "sensor_force" in ds else None
    note = None
    if "point" in ds.dims:  # zip: one line over the point index, against the first axis
        zipped = [c for c in ds.coords if c != "point" and ds[c].dims == ("point",)]
        try:
            first = json.loads(ds.attrs["axes"])[0]
        except (KeyError, ValueError, IndexError):
            first = None
        zipped.sort(key=lambda c: ds[c].attrs.get("path") != first)  # (the sweep's first axis)
        xname = zipped[0] if zipped else "point"
        if zipped[1:]:
            note = "zipped with " + ", ".join(ds[c].attrs.get("path", c) for c in zipped[1:])
        if xname != "point":
            ds = ds.swap_dims({"point": xname})
        dims = [xname]
    else:  # (the axes in the order of the sweep: the dimensions of its "done" array)
        dims = list(ds["done"].dims) if "done" in ds else [d for d in ds.dims if d != "time"]
    scalars = [v for v in order if v in ds.data_vars and set(ds[v].dims) == set(dims)
               and ds[v].dtype.kind == "f"]
    sel = {d: 0 for d in dims[2:]}
    sub = ds.isel(sel)
    line_dim = x_dim = None
    if len(dims) == 1:
        x_dim = dims[0]
    else:
        a, b = dims[0], dims[1]
        short = min((b, a), key=lambda d: ds.sizes[d])  # (a tie: lines over the second axis)
        if ds.sizes[short] <= MAX_LINES:
            line_dim = short
            x_dim = a if short == b else b
    n = len(scalars) + (1 if hist else 0)
    ncol = min(2, max(n, 1))
    nrow = int(np.ceil(max(n, 1) / ncol))
    fig, axs = plt.subplots(nrow, ncol, figsize=(6.5 * ncol, 4.4 * nrow + 0.4), squeeze=False,
                            constrained_layout=True)
    flat = list(axs.ravel())
    for ax, name in zip(flat, scalars, strict=False):
        if x_dim is not None:
            _lines(ax, ds, sub, name, x_dim, line_dim, note)
        else:
            _map(fig, ax, ds, sub, name, dims[1], dims[0])
    if hist:
        ax = flat[len(scalars)]
        h = sub[hist]
        other = {d: 0 for d in dims[1:] if d in h.dims}
        h = h.isel(other).load()
        y = dims[0]
        yv, _, yunit, yticks = _coord(ds, y)
        ylog = yticks is None and _is_log(ds, y)
        t_ms = h.time.values * 1e3
        m = ax.pcolormesh(_edges(t_ms, False), _edges(yv, ylog),
                          np.ma.masked_invalid(h.transpose(y, "time").values), shading="flat",
                          cmap="jet")
        fig.colorbar(m, ax=ax, label=f"{h.attrs.get('long_name', hist)} [N]")
        ax.set_xlabel("time since impact [ms]")
        ax.set_ylabel(_axis_label(ds, y, yunit, width=40), fontsize=8)
        if ylog:
            ax.set_yscale("log")
        if yticks is not None:
            ax.set_yticks(yv, yticks)
        at = ", ".join(f"{ds[d].attrs.get('path', d)} = {_fmt(ds[d].values[0])}" for d in other)
        ax.set_title(f"{hist} (Fig. 4)" + (f"\nat {at}" if at else ""), fontsize=9)
    for ax in flat[n:]:
        ax.set_visible(False)
    title = str(ds.attrs.get("title") or "granwave parameter sweep")
    if sel:
        title += "\n" + ", ".join(
            f"{ds[d].attrs.get('path', d)} = {_fmt(ds[d].values[0], ds[d].attrs.get('units', ''))}"
            for d in sel) + " (first value of each further axis)"
    fig.suptitle(title, fontsize=11)
    return fig


__all__ = ["MAX_LINES", "plot_sweep", "sweep_figure"]
