"""The figures of a scan store (:func:`granwave.study.inverse.scan.fit_each`).

A map (``y``, ``x``, or scattered points): per unknown, the posterior median beside the width of
its 95 % interval, the failed points marked with a cross. A series (``time``) or a line scan
(``x``): per unknown the median with its 95 % band, the failed points marked at the bottom edge.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import xarray as xr

from granwave.plotting import _plt, mark_missing
from granwave.study.sweep.plot import _scale


def _unknowns(ds: xr.Dataset) -> list[str]:
    return json.loads(ds.attrs.get("unknowns", "[]"))


def _failed(ds: xr.Dataset) -> np.ndarray:
    return np.asarray(ds["failed"].values, dtype=bool) | ~np.asarray(ds["done"].values, dtype=bool)


def scan_figure(ds: xr.Dataset):
    """The figure of a scan store: maps (median | interval width) or a series with its band."""
    plt = _plt()
    paths = _unknowns(ds)
    kind = ds.attrs.get("kind", "grid")
    title = str(ds.attrs.get("title", "granwave scan"))
    failed = _failed(ds)
    if kind in ("grid", "points"):
        fig, axes = plt.subplots(len(paths), 2, figsize=(10.5, 4.2 * len(paths)), squeeze=False,
                                 layout="constrained")
        x, y = np.asarray(ds["x"].values) * 1e3, np.asarray(ds["y"].values) * 1e3
        for row, path in zip(axes, paths, strict=True):
            unit = ds[path].attrs.get("units", "")
            med = np.asarray(ds[path].values, dtype=float)
            width = np.asarray(ds[f"{path}_high"].values, dtype=float) - np.asarray(ds[f"{path}_low"].values,
                                                                                     dtype=float)
            for ax, values, what, cmap in ((row[0], med, "posterior median", "viridis"),
                                           (row[1], width, "width of the 95 % interval", "magma")):
                f, shown = _scale(unit, values)
                if kind == "grid":
                    im = ax.pcolormesh(_edges(x), _edges(y), np.ma.masked_invalid(values * f), cmap=cmap,
                                       shading="flat")
                    yy, xx = np.meshgrid(y, x, indexing="ij")
                    bad = failed
                else:
                    ok = np.isfinite(values)
                    im = ax.scatter(x[ok], y[ok], c=values[ok] * f, cmap=cmap, s=60, marker="s")
                    xx, yy, bad = x, y, failed
                exact = np.asarray(ds["method"].values) == "exact"
                if exact.any():
                    ax.plot(xx[exact], yy[exact], "o", mfc="none", mec="white", ms=5, mew=1,
                            label=f"exact fit ({int(exact.sum())}: the emulator declined)")
                if bad.any():
                    ax.plot(xx[bad], yy[bad], "x", color="red", ms=9, mew=2,
                            label=f"failed ({int(bad.sum())} of {bad.size})")
                if bad.any() or exact.any():
                    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize=8, framealpha=0.8)
                fig.colorbar(im, ax=ax, label=f"{_short(path)} [{shown}]" if shown else _short(path))
                ax.set_title(f"{path}: {what}", fontsize=10)
                ax.set_xlabel("x [mm]")
                ax.set_ylabel("y [mm]")
                ax.set_aspect("equal")
    else:
        dim = "time" if kind == "time" else "x"
        fig, axes = plt.subplots(len(paths), 1, figsize=(8.5, 3.6 * len(paths)), squeeze=False,
                                 layout="constrained", sharex=True)
        t = ds[dim].values
        if kind == "time" and np.issubdtype(np.asarray(t).dtype, np.datetime64):
            xs, xlabel = t, "time"
        elif kind == "time":
            top = float(np.nanmax(np.abs(np.asarray(t, dtype=float)))) if len(t) else 0.0
            div, u = (3600.0, "h") if top >= 7200 else (60.0, "min") if top >= 120 else (1.0, "s")
            xs, xlabel = np.asarray(t, dtype=float) / div, f"time [{u}]"
        else:
            xs, xlabel = np.asarray(t, dtype=float) * 1e3, "x [mm]"
        for ax, path in zip(axes[:, 0], paths, strict=True):
            unit = ds[path].attrs.get("units", "")
            med = np.asarray(ds[path].values, dtype=float)
            f, shown = _scale(unit, med)
            lo = np.asarray(ds[f"{path}_low"].values, dtype=float) * f
            hi = np.asarray(ds[f"{path}_high"].values, dtype=float) * f
            ax.fill_between(xs, lo, hi, color="C0", alpha=0.25, label="95 % interval", step=None)
            ax.plot(xs, med * f, "o-", color="C0", ms=4, label="posterior median")
            exact = np.asarray(ds["method"].values) == "exact"
            if exact.any():
                ax.plot(np.asarray(xs)[exact], (med * f)[exact], "o", mfc="white", mec="C0", ms=7,
                        label=f"exact fit ({int(exact.sum())}: the emulator declined)")
            if failed.any():
                mark_missing(ax, xs, failed, "failed")
            ax.set_ylabel(f"{_short(path)} [{shown}]" if shown else _short(path))
            ax.legend(loc="best", fontsize=8)
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel(xlabel)
        if kind == "time" and np.issubdtype(np.asarray(t).dtype, np.datetime64):
            fig.autofmt_xdate()
    fig.suptitle(title)
    return fig


def _short(path: str) -> str:
    """The last part of a path: ``youngs_modulus`` of ``medium.youngs_modulus``."""
    return path.rsplit(".", 1)[-1]


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges around sorted centres ``v`` (halfway between neighbours)."""
    v = np.asarray(v, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = (v[1:] + v[:-1]) / 2.0
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def plot_scan(ds: xr.Dataset, path: str | Path) -> Path:
    """Draw :func:`scan_figure` of ``ds`` to ``path`` (the format from its suffix)."""
    plt = _plt()
    fig = scan_figure(ds)
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


__all__ = ["plot_scan", "scan_figure"]
