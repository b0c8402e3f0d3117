"""Shared pieces of the studies: the paper's set-up, one simulated point, wave metrics, datasets.

Every study runs :func:`granwave.simulate` on the paper's chain (20 beads of 440C steel, R = 4.76 mm,
gamma_c = 4.582 kg/s, striker identical to the beads dropped from 1 cm, sensor on bead 7) unless the
caller passes its own ``chain``, ``striker`` or simulation options, and returns an
:class:`xarray.Dataset` whose attributes hold the full configuration as JSON.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator, Mapping
from typing import Any

import numpy as np
import xarray as xr

from granwave._version import __version__
from granwave.analysis import detect_waves, wall_contact_interval
from granwave.chain import Chain, Striker
from granwave.results import CITATION
from granwave.solver.simulate import simulate

#: simulated time of every 20-bead study [s] (Fig. 3: the record ends at 1.5 ms)
T_END = 1.5e-3
#: the instrumented bead of Sec. II / Fig. 3
SENSOR = 7
#: radius of the slender rods and of the composite layers (Sec. II) [m]
ROD_RADIUS = 9.525e-3
#: keyword arguments of :func:`granwave.simulate` a study accepts through ``**options``
SIMULATE_OPTIONS = ("dt", "accuracy", "output_interval", "gravity", "initial", "precompression",
                    "clip")
#: a contact is "open" when the overlap is below this [m] (0.1 nm: numerically exact zero is
#: ~1e-13 m; a real gap opening is tens of nm or more)
GAP_TOLERANCE = 1e-10


def paper_chain(n_beads: int = 20) -> Chain:
    """The chain of Sec. II: ``n_beads`` 440C spheres, R = 4.76 mm, gamma_c = 4.582 kg/s (Eq. 15)."""
    return Chain.uniform(n_beads, "steel_440c", 4.76e-3)


def check_options(options: Mapping[str, Any]) -> dict[str, Any]:
    """Validate the extra :func:`granwave.simulate` options a study passes through."""
    bad = sorted(set(options) - set(SIMULATE_OPTIONS))
    if bad:
        raise ValueError(f"unknown simulation option(s) {', '.join(bad)}; a study accepts "
                         f"{', '.join(SIMULATE_OPTIONS)}")
    return dict(options)


def progress_iter(items: Iterable, desc: str, enabled: bool, total: int | None = None) -> Iterator:
    """``items``, wrapped in a tqdm progress bar (on stderr) when ``enabled``."""
    if not enabled:
        yield from items
        return
    from tqdm.auto import tqdm

    yield from tqdm(items, desc=desc, total=total, leave=False, unit="run")


def run_point(chain: Chain, medium, striker: Striker, *, sensors=(SENSOR,), t_end: float = T_END,
              record: str = "all", **options) -> xr.Dataset:
    """One simulation of the study grid (thin wrapper of :func:`granwave.simulate`)."""
    return simulate(chain, medium, striker=striker, t_end=t_end, sensors=tuple(sensors),
                    record=record, **options)


def nan_if_none(x: float | None) -> float:
    return math.nan if x is None else float(x)


WAVE_KEYS = ("incident_time_s", "incident_peak_N", "psw_time_s", "psw_peak_N", "psw_tof_s",
             "psw_ratio", "ssw_time_s", "ssw_peak_N", "ssw_tof_s", "ssw_ratio")

WAVE_ATTRS = {
    "incident_time_s": ("s", "incident peak time at the sensor"),
    "incident_peak_N": ("N", "incident peak force at the sensor"),
    "psw_time_s": ("s", "primary reflected wave (PSW) peak time"),
    "psw_peak_N": ("N", "PSW peak force"),
    "psw_tof_s": ("s", "PSW time of flight (PSW - incident peak time)"),
    "psw_ratio": ("1", "PSW amplitude ratio (PSW / incident peak)"),
    "ssw_time_s": ("s", "secondary reflected wave (SSW) peak time (NaN: no SSW)"),
    "ssw_peak_N": ("N", "SSW peak force (NaN: no SSW)"),
    "ssw_tof_s": ("s", "SSW time of flight (NaN: no SSW)"),
    "ssw_ratio": ("1", "SSW amplitude ratio (NaN: no SSW)"),
}


def wave_metrics(ds: xr.Dataset, sensor: int = SENSOR) -> dict[str, float]:
    """Incident / PSW / SSW of :func:`granwave.analysis.detect_waves` as floats (NaN if absent)."""
    d = detect_waves(ds, sensor)
    return {
        "incident_time_s": d.incident.time,
        "incident_peak_N": d.incident.peak,
        "psw_time_s": nan_if_none(None if d.psw is None else d.psw.time),
        "psw_peak_N": nan_if_none(None if d.psw is None else d.psw.peak),
        "psw_tof_s": nan_if_none(d.psw_time_of_flight),
        "psw_ratio": nan_if_none(d.psw_amplitude_ratio),
        "ssw_time_s": nan_if_none(None if d.ssw is None else d.ssw.time),
        "ssw_peak_N": nan_if_none(None if d.ssw is None else d.ssw.peak),
        "ssw_tof_s": nan_if_none(d.ssw_time_of_flight),
        "ssw_ratio": nan_if_none(d.ssw_amplitude_ratio),
    }


def last_contact_overlap(ds: xr.Dataset) -> np.ndarray:
    """Overlap of the last bead-bead contact N (beads N-1 and N) [m] over time.

    Displacements are measured from the touching state, so the overlap is ``u_{N-1} - u_N`` (> 0:
    compressed, < 0: a gap).
    """
    beads = ds.bead.values
    n = int(beads.max())
    if n < 2 or (n - 1) not in beads:
        raise ValueError("the last contact needs beads N-1 and N recorded (record='all')")
    u = ds.displacement
    return (u.sel(bead=n - 1) - u.sel(bead=n)).values


def crossings(t: np.ndarray, y: np.ndarray, *, rising: bool, after: float = -math.inf,
              level: float = 0.0) -> list[float]:
    """Times [s] where ``y`` crosses ``level`` upwards (``rising``) or downwards, after ``after``."""
    above = y > level
    idx = np.nonzero(above[1:] != above[:-1])[0]
    out = []
    for i in idx:
        if bool(above[i + 1]) != rising:
            continue
        ya, yb = y[i] - level, y[i + 1] - level
        tc = t[i] + (t[i + 1] - t[i]) * ya / (ya - yb) if ya != yb else t[i]
        if tc > after:
            out.append(float(tc))
    return out


def collisions(ds: xr.Dataset) -> tuple[list[float], list[float], float]:
    """Collisions of the last bead with its neighbour after the wall impact (Fig. 5).

    Returns ``(closings, openings, start)``: the times at which contact N (beads N-1 and N) closes
    again and opens after the start of the first dynamic wall contact ``start``
    (:func:`granwave.analysis.wall_contact_interval`). A hard wall gives no opening at all (a single
    strong collision, Sec. V.A); a soft one a sequence of openings and closings, the first and
    second closings being the first and second collisions of Fig. 5(b).
    """
    start, _ = wall_contact_interval(ds)
    t = ds.time.values
    delta = last_contact_overlap(ds)
    level = -GAP_TOLERANCE
    openings = crossings(t, delta, rising=False, after=start, level=level)
    closings = [c for c in crossings(t, delta, rising=True, after=start, level=level)
                if openings and c > openings[0]]
    return closings, openings, start


def var(dims, data, units: str, long_name: str) -> xr.Variable:
    return xr.Variable(dims, np.asarray(data), attrs={"units": units, "long_name": long_name})


def study_dataset(name: str, title: str, data_vars: dict, coords: dict, *, config: dict,
                  attrs: Mapping[str, Any] | None = None) -> xr.Dataset:
    """A study result: variables with units and long names, provenance in the attributes."""
    ds = xr.Dataset(data_vars, coords=coords)
    ds.attrs = {
        "title": f"granwave reproduction of {title}",
        "study": name,
        "granwave_version": __version__,
        "citation": CITATION,
        "config": json.dumps(config, sort_keys=True, default=str),
    }
    for k, v in (attrs or {}).items():
        ds.attrs[k] = (int(v) if isinstance(v, (bool, np.bool_))
                       else float("nan") if v is None else v)
    return ds


def base_config(chain: Chain, striker: Striker, *, sensor: int | None, t_end: float,
                options: Mapping[str, Any], **extra) -> dict:
    """The part of a study's configuration every study shares."""
    return {
        "chain": chain.to_dict(),
        "striker": striker.to_dict(chain),
        "sensor": sensor,
        "t_end_s": t_end,
        "simulate_options": dict(options),
        **extra,
    }


def plt():
    """matplotlib.pyplot with a non-interactive backend (imported lazily)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as pyplot

    return pyplot


def finite(x) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    return a[np.isfinite(a)]


def monotonic(values, *, increasing: bool) -> bool:
    """True when the finite ``values`` (in grid order) are strictly monotonic."""
    v = finite(values)
    if v.size < 2:
        return False
    d = np.diff(v)
    return bool(np.all(d > 0) if increasing else np.all(d < 0))


def value_range(values) -> list[float]:
    """[min, max] of the finite values (NaN, NaN if none)."""
    v = finite(values)
    return [float(v.min()), float(v.max())] if v.size else [math.nan, math.nan]


def sel_value(ds: xr.Dataset, name: str, **where) -> float:
    """A scalar of ``ds[name]`` at the coordinate values ``where`` (nearest for floats)."""
    da = ds[name]
    for dim, value in where.items():
        if np.issubdtype(da[dim].dtype, np.floating):
            da = da.sel({dim: value}, method="nearest")
        else:
            da = da.sel({dim: value})
    return float(da)
