"""What a sensor measures: the signals of the sensor kinds of :class:`granwave.RunOptions`.

``sensor_kind`` names the transducer whose signal the wave detection reads:

``force``
    The mean of the two contact forces on the sensor bead [N] (the paper's piezo inside a bead;
    ``sensor_force``).
``velocity``
    The sensor bead's velocity [m/s], positive toward the medium (a laser Doppler vibrometer; a
    coil around the bead measures a voltage proportional to it).
``acceleration``
    The sensor bead's acceleration [m/s^2], positive toward the medium (an accelerometer in the
    bead): the net force on it over its mass, the contact force above minus the one below plus
    its weight (and the precompression on bead 1). At rest the forces cancel: what is left of the
    difference below the round-off of its terms is 0.
``base-force``
    The force under the medium [N] (a load cell under the wall or under the rod's base); the
    same for every sensor, whose index plays no role. A :class:`~granwave.Wall` is rigid and
    massless below its contact: it passes the bead's force to its support unchanged, so the base
    force is ``medium_force``. For a :class:`~granwave.Rod` or :class:`~granwave.LayeredStack`
    the top force drives the d'Alembert waves of the column (Eqs. 3-5), propagated here through
    the layers' transit times and the interface transmissions on a grid of 1/8 of the output
    interval or of the shortest transit time (cubic interpolation of the delays, the top force
    linear between the output samples); the base force is
    2 Z a (a: the down-going wave arriving at a fixed base) or, for an absorbing base, the force
    in its matched dashpot. For a :class:`~granwave.LumpedStack` the column's linear equations
    are integrated exactly for a force varying linearly between the output samples (a matrix
    exponential); the base force is the last spring's (fixed base) or the dashpot's (absorbing).
    The medium carries no weight of its own in granwave's models: the static base force is the
    chain's static load.

Wave detection on each kind (:func:`granwave.analysis.detect_waves`): for ``force`` and
``base-force`` the reflected waves are later compressive peaks, as for the paper's sensor. A
velocity or acceleration signal changes sign with the direction of travel: the incident wave is a
positive pulse (the bead moves, or is first pushed, toward the medium) and a reflected wave a
negative one (the bead moves toward the striker), so the reflected waves are the peaks of
``-signal``, their heights reported as magnitudes (``psw_peak`` = the largest speed toward the
striker); the amplitude ratio is reflected over incident magnitude. For acceleration the
deceleration lobe of the incident wave itself is skipped before the reflections are searched.
"""

from __future__ import annotations

import json
import math

import numpy as np
from numba import njit

from granwave.core.errors import InputError
from granwave.core.lazy import lazy_module
from granwave.model.sensors import SENSOR_KINDS, SIGNALS, SIGNED_KINDS, check_kind

xr = lazy_module("xarray")  # (lazy: xarray with pandas costs ~0.4 s at import; a fit may build no Dataset)

#: the delay grid of a d'Alembert column: this fraction of the output interval or of the
#: shortest transit time, whichever is smaller
GRID_PER_TRANSIT = 0.125


def run_kind(result: xr.Dataset) -> str:
    """The sensor kind a result was simulated with (``force`` for older results)."""
    return str(result.attrs.get("sensor_kind", "force"))


def _sensors(result: xr.Dataset) -> list[int]:
    return [int(s) for s in result.sensor.values] if "sensor" in result.dims else []


def velocity(result: xr.Dataset) -> np.ndarray:
    """Velocity of each sensor bead [m/s], (time, sensor)."""
    sensors = _sensors(result)
    return np.stack([result.velocity.sel(bead=k).values for k in sensors], axis=1) \
        if sensors else np.zeros((result.sizes["time"], 0))


#: a net force below this many round-offs of its terms (|above| + |below| + |external|) is 0
ROUNDOFF_TERMS = 64.0


def acceleration(result: xr.Dataset) -> np.ndarray:
    """Acceleration of each sensor bead [m/s^2], (time, sensor): the contact force above it minus
    the one below plus its external force (weight; precompression on bead 1), over its mass; 0
    where that difference is within the round-off of its terms (a bead at rest)."""
    sensors = _sensors(result)
    if not sensors:
        return np.zeros((result.sizes["time"], 0))
    ext, mass = result.attrs.get("sensor_external_force_N"), result.attrs.get("sensor_mass_kg")
    if ext is None or mass is None:
        raise InputError("the result lacks sensor_external_force_N or sensor_mass_kg (made by an "
                         "older granwave): simulate it again for the acceleration signal")
    ext = np.atleast_1d(np.asarray(ext, dtype=float))
    mass = np.atleast_1d(np.asarray(mass, dtype=float))
    f = result.contact_force
    out = []
    for i, k in enumerate(sensors):
        above, below = f.sel(contact=k).values, f.sel(contact=k + 1).values
        net = above - below + ext[i]
        noise = ROUNDOFF_TERMS * np.finfo(float).eps * (np.abs(above) + np.abs(below) + abs(ext[i]))
        out.append(np.where(np.abs(net) <= noise, 0.0, net) / mass[i])
    return np.stack(out, axis=1)


def base_force(result: xr.Dataset) -> np.ndarray:
    """The force under the medium [N] over time (see the module docstring for each medium)."""
    medium = json.loads(result.attrs["config"])["medium"]
    t = result.time.values
    p = result.medium_force.values
    p0 = float(result.attrs.get("static_medium_load_N", p[0]))
    kind = medium["kind"]
    if kind == "wall":
        return p.copy()
    layers = [_layer(d) for d in medium["layers"]]
    fixed = medium.get("base", "fixed") == "fixed"
    if kind in ("rod", "layered"):
        return dalembert_base_force(t, p, p0, [z for z, _ in layers], [tau for _, tau in layers],
                                    fixed)
    if kind == "lumped":
        return lumped_base_force(t, p, p0, medium["layers"], medium["elements_per_layer"], fixed)
    raise InputError(f"base-force: unknown medium kind {kind!r}")


def _layer(d: dict) -> tuple[float, float]:
    """(impedance rho c S [kg/s], transit time L / c [s]) of a layer's dictionary."""
    m = d["material"]
    c = math.sqrt(m["youngs_modulus"] / m["density"])
    area = math.pi * d["radius_m"] ** 2
    return m["density"] * c * area, d["length_m"] / c


@njit(cache=True)
def _column(p, h, zl, tau, p0, fixed):  # pragma: no cover - compiled
    """Base force of a d'Alembert column driven by the top force ``p`` on a grid of step ``h``.

    a[n, i]: down-going velocity wave leaving the top of layer i at step n; b[n, i]: up-going wave
    leaving its bottom. Before t = 0 every layer is in the static state (a, b) = (p0, -p0) / 2Z.
    """
    n = p.shape[0]
    nl = zl.shape[0]
    a = np.empty((n, nl))
    b = np.empty((n, nl))
    out = np.empty(n)
    arr_a = np.empty(nl)
    arr_b = np.empty(nl)
    for k in range(n):
        for i in range(nl):
            q = k - tau[i] / h  # (tau >= 3 h: the delayed samples are already known)
            if q < 0.0:
                arr_a[i] = p0 / (2.0 * zl[i])
                arr_b[i] = -p0 / (2.0 * zl[i])
            else:  # cubic Lagrange through samples j - 1 .. j + 2 (clamped to 0 .. k - 1)
                j = int(q)
                w = q - j
                j0 = max(j - 1, 0)
                j2 = min(j + 1, k - 1)
                j3 = min(j + 2, k - 1)
                c0 = -w * (w - 1.0) * (w - 2.0) / 6.0
                c1 = (w + 1.0) * (w - 1.0) * (w - 2.0) / 2.0
                c2 = -(w + 1.0) * w * (w - 2.0) / 2.0
                c3 = (w + 1.0) * w * (w - 1.0) / 6.0
                arr_a[i] = c0 * a[j0, i] + c1 * a[j, i] + c2 * a[j2, i] + c3 * a[j3, i]
                arr_b[i] = c0 * b[j0, i] + c1 * b[j, i] + c2 * b[j2, i] + c3 * b[j3, i]
        a[k, 0] = arr_b[0] + p[k] / zl[0]
        for i in range(nl - 1):
            alpha = arr_a[i]
            beta = arr_b[i + 1]
            zi = zl[i]
            zj = zl[i + 1]
            an = (2.0 * zi * alpha + (zj - zi) * beta) / (zi + zj)
            a[k, i + 1] = an
            b[k, i] = an + beta - alpha
        last = nl - 1
        if fixed:
            b[k, last] = -arr_a[last]
        else:
            b[k, last] = -p0 / (2.0 * zl[last])
        out[k] = zl[last] * (arr_a[last] - b[k, last])
    return out


def dalembert_base_force(t: np.ndarray, p: np.ndarray, p0: float, impedances, transits,
                         fixed: bool = True, grid: float | None = None) -> np.ndarray:
    """The force at the base of a d'Alembert column under the top force ``p(t)`` [N].

    Parameters
    ----------
    t, p : numpy.ndarray
        Output times [s] (from 0) and the top force there [N] (linear in between).
    p0 : float
        The static load [N] (the state before t = 0).
    impedances, transits : sequence of float
        Z = rho c S [kg/s] and L / c [s] of each layer, top first.
    fixed : bool
        A fixed base (else an absorbing one: the force in its matched dashpot).
    grid : float, optional
        Step of the delay grid [s] (default: ``GRID_PER_TRANSIT`` x the output step or the
        shortest transit time, whichever is smaller; at most a third of the latter).
    """
    zl = np.asarray(impedances, dtype=float)
    tau = np.asarray(transits, dtype=float)
    dt_out = float(np.median(np.diff(t)))
    h = GRID_PER_TRANSIT * min(dt_out, float(tau.min())) if grid is None else float(grid)
    if 3.0 * h > float(tau.min()):
        raise InputError(f"grid {h:.3g} s exceeds a third of the shortest transit time "
                         f"{tau.min():.3g} s")
    n = int(math.ceil(t[-1] / h - 1e-9)) + 1
    tg = np.arange(n) * h
    pg = np.interp(tg, t, p)
    return np.interp(t, tg, _column(pg, h, zl, tau, float(p0), bool(fixed)))


def lumped_base_force(t: np.ndarray, p: np.ndarray, p0: float, layers: list[dict],
                      elements_per_layer, fixed: bool = True) -> np.ndarray:
    """The force under a lumped column (the last spring's, or the absorbing dashpot's) [N].

    The column of :class:`granwave.LumpedStack` (node masses, springs E S / dx; ``layers`` as in
    its ``to_dict``) is linear: its deviation from the static state under the top force
    ``p(t) - p0``, linear between the output times, is integrated exactly (matrix exponential).
    """
    from scipy.linalg import expm  # (lazy: scipy.linalg costs ~0.4 s at import; only this function needs it)

    springs, elem_m = [], []
    for d, ne in zip(layers, elements_per_layer, strict=True):
        m = d["material"]
        area = math.pi * d["radius_m"] ** 2
        dx = d["length_m"] / int(ne)
        springs += [m["youngs_modulus"] * area / dx] * int(ne)
        elem_m += [m["density"] * area * dx] * int(ne)
    ne = len(springs)
    mass = [0.5 * elem_m[0]] + [0.5 * (elem_m[i - 1] + elem_m[i]) for i in range(1, ne)]
    z_bottom = 0.0
    if not fixed:  # a bottom node on a dashpot of the bottom layer's impedance
        mass.append(0.5 * elem_m[-1])
        d = layers[-1]
        z_bottom = _layer(d)[0]
    nn = len(mass)
    stiff = np.zeros((nn, nn))
    for i, k in enumerate(springs):  # spring i: node i to node i + 1 (or to the base)
        stiff[i, i] += k
        if i + 1 < nn:
            stiff[i + 1, i + 1] += k
            stiff[i, i + 1] -= k
            stiff[i + 1, i] -= k
    damp = np.zeros((nn, nn))
    damp[-1, -1] = z_bottom
    inv_m = 1.0 / np.array(mass)
    ns = 2 * nn
    big = np.zeros((ns + 2, ns + 2))  # [x, v, w, w'] with w the top force's deviation
    big[:nn, nn:ns] = np.eye(nn)
    big[nn:ns, :nn] = -inv_m[:, None] * stiff
    big[nn:ns, nn:ns] = -inv_m[:, None] * damp
    big[nn, ns] = inv_m[0]
    big[ns, ns + 1] = 1.0
    w = np.asarray(p, dtype=float) - float(p0)
    y = np.zeros(ns)
    out = np.empty(t.size)
    cache: dict[float, tuple] = {}

    def base(y):
        return p0 + (springs[-1] * y[nn - 1] if fixed else z_bottom * y[ns - 1])

    out[0] = base(y)
    for k in range(t.size - 1):
        h = float(t[k + 1] - t[k])
        key = round(h, 15)
        if key not in cache:
            e = expm(big * h)
            cache[key] = (e[:ns, :ns], e[:ns, ns], e[:ns, ns + 1])
        phi, g0, g1 = cache[key]
        y = phi @ y + g0 * w[k] + g1 * (w[k + 1] - w[k]) / h
        out[k + 1] = base(y)
    return out


def signal(result: xr.Dataset, kind: str | None = None) -> xr.DataArray:
    """The signal of ``kind`` (default: the run's ``sensor_kind``) at every sensor, (time, sensor),
    with its unit and ``sensor_kind`` in the attributes."""
    kind = check_kind(run_kind(result) if kind is None else kind)
    if "sensor_signal" in result and result.sensor_signal.attrs.get("sensor_kind") == kind:
        return result.sensor_signal
    if kind == "force":
        data = result.sensor_force.values
    elif kind == "velocity":
        data = velocity(result)
    elif kind == "acceleration":
        data = acceleration(result)
    else:
        fb = base_force(result)
        data = np.repeat(fb[:, None], len(_sensors(result)), axis=1)
    unit, long_name = SIGNALS[kind]
    coords = {"time": result.time, "sensor": result.sensor} if "sensor" in result.coords \
        else {"time": result.time}
    return xr.DataArray(data, dims=("time", "sensor"), coords=coords, name="sensor_signal",
                        attrs={"units": unit, "long_name": long_name, "sensor_kind": kind})


def attach(result: xr.Dataset) -> xr.Dataset:
    """``result`` with ``sensor_signal(time, sensor)``, the signal of its run's sensor kind."""
    if "sensor" not in result.dims:
        return result.drop_vars("sensor_signal", errors="ignore")
    kind = check_kind(run_kind(result))
    if "sensor_signal" in result and result.sensor_signal.attrs.get("sensor_kind") == kind:
        return result  # (build_dataset gives the force kind's)
    result["sensor_signal"] = signal(result, kind).variable
    return result


def detection_floors(result: xr.Dataset, kind: str, index: int) -> dict:
    """The detection floors (``min_dynamic``, ``travel_ratio``) of sensor number ``index`` (its
    position in the result) for a signal of ``kind`` (:mod:`granwave.metrics.rules`).

    ``force``: what gravity alone makes at the sensor, and the earliest reflection's time ratio;
    ``acceleration``: the same force floor over the bead's mass; ``velocity``: 1 % of the impact
    velocity;
    ``base-force``: the static load (five times it for a chain starting touching), no travel
    ratio (the pulses at the base are transmitted, not reflected).
    """
    a = result.attrs
    out = {}

    def per_sensor(name):
        return float(np.atleast_1d(a[name])[index]) if name in a else None

    travel = per_sensor("sensor_travel_ratio")
    force_floor = per_sensor("sensor_min_dynamic_force_N")
    if kind in ("force", "acceleration", "velocity") and travel is not None:
        out["travel_ratio"] = travel
    if kind == "force" and force_floor is not None:
        out["min_dynamic"] = force_floor
    elif kind == "acceleration" and force_floor is not None and per_sensor("sensor_mass_kg"):
        out["min_dynamic"] = force_floor / per_sensor("sensor_mass_kg")
    elif kind == "velocity" and "impact_velocity_m_per_s" in a:
        out["min_dynamic"] = 0.01 * float(a["impact_velocity_m_per_s"])
    elif kind == "base-force" and "static_medium_load_N" in a:
        touching = json.loads(a["config"]).get("initial") == "touching" if "config" in a else False
        out["min_dynamic"] = float(a["static_medium_load_N"]) * (5.0 if touching else 1.0)
    return out


__all__ = ["GRID_PER_TRANSIT", "ROUNDOFF_TERMS", "SENSOR_KINDS", "SIGNALS", "SIGNED_KINDS", "acceleration", "attach",
           "base_force", "check_kind", "dalembert_base_force", "detection_floors",
           "lumped_base_force", "run_kind", "signal", "velocity"]
