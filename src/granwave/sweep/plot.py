"""The natural figure of a sweep: lines for one axis, maps for two, a Fig.-4 surface for histories."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import xarray as xr

from granwave.plotting import _plt

_SCALE = {"s": (1e6, "us"), "N": (1.0, "N"), "m": (1e6, "um"), "1": (1.0, "")}


def _label(da: xr.DataArray) -> tuple[float, str]:
    units = da.attrs.get("units", "")
    f, u = _SCALE.get(units, (1.0, units))
    return f, f"{da.name} [{u}]" if u else str(da.name)


def _axis_label(ds: xr.Dataset, name: str) -> str:
    c = ds[name]
    u = c.attrs.get("units", "")
    return f"{c.attrs.get('path', name)}" + (f" [{u}]" if u else "")


def _is_log(ds, name) -> bool:
    c = ds[name]
    if c.attrs.get("spacing") == "logspace":
        return True
    v = np.asarray(c.values)
    return v.dtype.kind == "f" and v.size > 2 and np.all(v > 0) and v.max() / v.min() > 50


def plot_sweep(ds: xr.Dataset, path: str | Path) -> Path:
    """Draw the sweep of ``ds`` to ``path``.

    One axis: each scalar output against it (lines). Two or more axes: a colour map per output over
    the first two (others at their first value). With a ``sensor_force`` history: additionally the
    Fig.-4-style surface, force over time and the first axis (others at their first value).
    """
    plt = _plt()
    dims = [d for d in ds.dims if d != "time"]
    try:
        order = json.loads(ds.attrs["granwave_sweep"])["outputs"]
    except (KeyError, ValueError):
        order = sorted(ds.data_vars)
    scalars = [v for v in order if v in ds.data_vars and ds[v].dims == tuple(dims)
               and ds[v].dtype.kind == "f"]
    hist = "sensor_force" if "sensor_force" in ds else None
    if "point" in ds.dims:  # zip: one line over the point index, against the first axis
        xname = next((c for c in ds.coords if c != "point" and ds[c].dims == ("point",)), "point")
        ds = ds.swap_dims({"point": xname}) if xname != "point" else ds
        dims = [xname]
    else:
        dims = [d for d in dims if d in ds.dims]
    sel = {d: 0 for d in dims[2:]}
    sub = ds.isel(sel)
    n = len(scalars) + (1 if hist else 0)
    ncol = min(2, max(n, 1))
    nrow = int(np.ceil(max(n, 1) / ncol))
    fig, axs = plt.subplots(nrow, ncol, figsize=(6 * ncol, 4.2 * nrow), squeeze=False,
                            constrained_layout=True)
    flat = list(axs.ravel())
    for ax, name in zip(flat, scalars, strict=False):
        da = sub[name].load()
        f, lab = _label(da)
        if len(dims) == 1:
            x = sub[dims[0]].values
            ax.plot(x, da.values * f, "o-", ms=3)
            ax.set_xlabel(_axis_label(ds, dims[0]))
            ax.set_ylabel(lab)
            if _is_log(ds, dims[0]):
                ax.set_xscale("log")
            ax.grid(alpha=0.3)
        else:
            x, y = dims[1], dims[0]
            z = np.ma.masked_invalid(da.transpose(y, x).values * f)
            xv, yv = sub[x].values, sub[y].values
            if xv.dtype.kind not in "fiu":
                xv = np.arange(xv.size)
            if yv.dtype.kind not in "fiu":
                yv = np.arange(yv.size)
            m = ax.pcolormesh(xv, yv, z, shading="nearest", cmap="viridis")
            fig.colorbar(m, ax=ax, label=lab)
            ax.set_xlabel(_axis_label(ds, x))
            ax.set_ylabel(_axis_label(ds, y))
            if _is_log(ds, x):
                ax.set_xscale("log")
            if _is_log(ds, y):
                ax.set_yscale("log")
        ax.set_title(name)
    if hist:
        ax = flat[len(scalars)]
        h = sub[hist]
        other = {d: 0 for d in dims[1:] if d in h.dims}
        h = h.isel(other).load()
        y = dims[0]
        yv = h[y].values if h[y].dtype.kind in "fiu" else np.arange(h.sizes[y])
        m = ax.pcolormesh(h.time.values * 1e3, yv, h.transpose(y, "time").values,
                          shading="nearest", cmap="jet")
        fig.colorbar(m, ax=ax, label="force [N]")
        ax.set_xlabel("time [ms]")
        ax.set_ylabel(_axis_label(ds, y))
        if _is_log(ds, y):
            ax.set_yscale("log")
        ax.set_title(f"{hist} (Fig. 4)")
    for ax in flat[n:]:
        ax.set_visible(False)
    if sel:
        fig.suptitle(", ".join(f"{d} = {ds[d].values[0]}" for d in sel), fontsize=9)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
