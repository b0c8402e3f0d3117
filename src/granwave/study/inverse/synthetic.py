"""Synthetic measured strikes: what a lab records, made from granwave simulations (issue 11, Sec. 5).

:func:`synthetic_strikes` simulates ``n_strikes`` drops of a known set-up and turns each sensor-bead
force history into the record an NDE experiment gives, in this order:

1. the striker's impact velocity is drawn with a relative standard deviation ``speed_scatter``
   (0.45 % in the paper, Sec. II) around the run's own (its ``velocity``, or sqrt(2 g h) of its
   drop height) and the run is simulated (:func:`granwave.simulate`, sensor force only, sampled
   ``oversample`` times finer than the DAQ);
2. AC coupling: the sensor's force at t = 0 (the static preload) is subtracted, leaving the dynamic
   force, which is 0 before the impact;
3. the DAQ samples it at ``rate`` after a pre-trigger baseline of ``pre_trigger``; each strike's
   impact comes a random delay in [0, ``trigger_offset``] after the nominal trigger, which also
   puts the sampling instants at a random phase of the waves (linear interpolation of the fine
   history);
4. volts: the dynamic force times the sensor's ``sensitivity`` [V/N], plus a residual offset
   voltage per strike (normal, std ``offset``) and white noise of ``noise`` x the incident peak
   (the median over the strikes of the dynamic incident peak, one sigma for the whole set: the
   noise is the instrument's) added at the sampling rate, so every sample has that sigma;
5. a ``bits``-bit ADC over +-``full_scale`` volts: rounded to its least significant bit.

The result has exactly the layout of :func:`granwave.signals.read_traces` (``signal`` [V], or
``force`` [N] when ``assumed_sensitivity`` converts the volts back as an analyst would, with a
sensitivity that need not be the sensor's), so :func:`granwave.analysis.features.analyze_traces` takes it as
it is, and :func:`write_strikes` writes a CSV or ``.npz`` file that ``read_traces`` reads back.
What the record does not show (the strikes' velocities, impact instants, the noise sigma, the true
sensitivity, the simulated configuration) is kept in ``attrs`` under ``synthetic_*`` keys.

>>> ds = synthetic_strikes({"wall": "ptfe"}, 8, values={"medium.youngs_modulus": 1.5e9},
...                        seed=1)                                  # doctest: +SKIP
>>> analyze_traces(ds)["mean"]["psw_tof_s"]                         # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from granwave.config import MaterialTable, Run, build_run, user_materials
from granwave.config.paths import apply
from granwave.core.errors import InputError, show
from granwave.core.serialize import jsonable
from granwave.core.units import format_quantity, parse_quantity
from granwave.metrics.waves import detect_waves
from granwave.signals.readers import MAX_DT_S
from granwave.solver.batch import run_batch
from granwave.solver.simulate import simulate

#: the fewest pre-trigger samples (granwave.signals.remove_baseline needs 10)
MIN_PRE_SAMPLES = 10
#: the full-scale ranges (V, half-range) an automatic range is chosen from: 1-2-5 steps
_RANGES = tuple(m * 10.0**e for e in range(-3, 3) for m in (1.0, 2.0, 5.0))
#: an automatic range holds the largest |volts| of the strikes with this headroom
HEADROOM = 1.25


def _real(value, name: str, low: float, high: float, *, low_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{name}: expected a number in [{low:g}, {high:g}], got {show(value)}")
    x = float(value)
    bad_low = x <= low if low_open else x < low
    if not math.isfinite(x) or bad_low or x > high:
        left = "(" if low_open else "["
        raise InputError(f"{name}: must be in {left}{low:g}, {high:g}], got {show(value)}")
    return x


def _integer(value, name: str, low: int, high: int) -> int:
    if getattr(value, "ndim", None) == 0 and hasattr(value, "item"):
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputError(f"{name}: expected an integer in [{low}, {high}], got {show(value)}")
    if not low <= int(value) <= high:
        raise InputError(f"{name}: must be an integer in [{low}, {high}], got {show(value)}")
    return int(value)


def _quantity(value, unit: str, name: str, low: float, high: float, *, low_open: bool = False) -> float:
    return _real(parse_quantity(value, unit, name), name, low, high, low_open=low_open)


def _volts(value, name: str, low: float, high: float, *, low_open: bool = False) -> float:
    """A voltage: a number [V] or text with a unit (``"10mV"``; granwave's unit table has no V)."""
    if isinstance(value, str):
        text = value.strip()
        try:
            x = float(text)
        except ValueError:
            try:
                x = parse_quantity(f"{text}/N", "V/N", name)
            except InputError:
                raise InputError(f"{name}: expected a voltage (a number in V, or text such as '10mV'), "
                                 f"got {value!r}") from None
        value = x
    return _real(value, name, low, high, low_open=low_open)


def _base_run(run, values, materials) -> Run:
    """The set-up: a Run, or a run table (``[base]`` of a fit file), with ``values`` applied."""
    if isinstance(materials, Mapping) and materials and not all(
            hasattr(m, "youngs_modulus") for m in materials.values()):
        materials = user_materials(materials)  # [materials.NAME] tables
    if run is None:
        run = {}
    if isinstance(run, Mapping):
        try:
            run = build_run(dict(run), materials)
        except InputError as e:
            raise InputError(f"run: {e}") from None
    elif not isinstance(run, Run):
        raise InputError(f"run: expected a granwave.config.Run or a run table (dict of simulate "
                         f"options), got {type(run).__name__}")
    if values:
        if not isinstance(values, Mapping):
            raise InputError(f"values: expected a table PATH = VALUE, got {show(values)}")
        try:
            run = apply(run, dict(values), MaterialTable(materials))
        except InputError as e:
            raise InputError(f"values: {e}") from None
    return run


def synthetic_strikes(
    run: Run | Mapping[str, Any] | None = None,
    n_strikes: int = 8,
    *,
    values: Mapping[str, Any] | None = None,
    materials: Mapping[str, Any] | None = None,
    noise: float = 0.004,
    bits: int = 12,
    rate: str | float = "2MHz",
    speed_scatter: float = 0.0045,
    trigger_offset: str | float = "20us",
    sensitivity: str | float = "22.5mV/N",
    assumed_sensitivity: str | float | None = None,
    pre_trigger: str | float = "100us",
    offset: str | float = "10mV",
    full_scale: str | float | None = None,
    sensor: int | None = None,
    oversample: int = 4,
    seed: int | np.random.Generator | None = None,
) -> xr.Dataset:
    """Strikes of a known set-up as a lab records them (see the module docstring for the steps).

    Parameters
    ----------
    run
        The set-up: a :class:`granwave.config.Run`, or a run table (the options of
        ``granwave simulate`` / a fit file's ``[base]``, e.g. ``{"wall": "ptfe"}``); None: the
        paper's defaults. Its ``t_end`` is each strike's simulated time.
    n_strikes
        Drops to simulate, 1 to 10000.
    values
        Sweep paths set on ``run`` (:func:`granwave.config.paths.parameter`), e.g. the truth of a
        fit: ``{"medium.youngs_modulus": 1.5e9}`` or ``{"medium.layers[0].length": 5e-3}``.
    materials
        User materials by name (:class:`granwave.Material` objects or ``[materials.NAME]``
        tables), for a run table and ``values``.
    noise
        White-noise standard deviation as a fraction of the incident peak, in [0, 0.5].
    bits
        ADC resolution, 4 to 24 bits.
    rate
        Sampling rate (``"2MHz"`` or Hz), from 1 / 50 us to 1 GHz.
    speed_scatter
        Relative standard deviation of the impact velocity, in [0, 0.2].
    trigger_offset
        Each strike's impact comes uniformly within [0, trigger_offset] after the nominal trigger
        (``"20us"`` or s), from 0 to half of ``t_end``.
    sensitivity
        The sensor's sensitivity (``"22.5mV/N"`` or V/N), > 0 and <= 100 V/N: volts = force x it.
    assumed_sensitivity
        None: the record stays volts (``signal`` [V], as ``read_traces`` without a sensitivity).
        A value [V/N]: the volts are converted to ``force`` [N] with it, as ``read_traces(...,
        sensitivity=)`` does (it may differ from ``sensitivity``: the wave features are relative).
    pre_trigger
        Baseline recorded before the nominal trigger (``"100us"`` or s), at least 10 samples and
        at most 10 ms.
    offset
        Standard deviation of each strike's residual offset voltage (``"10mV"`` or V), 0 to 10 V.
    full_scale
        The ADC's half-range [V] (it records -full_scale to +full_scale); None: the smallest of
        1, 2, 5 x 10^k V holding the strikes with 25 % headroom. A range the strikes exceed is an
        error (a clipped record is no use for a fit).
    sensor
        The bead recorded (default: the run's first sensor); it is simulated if the run lacks it.
    oversample
        The simulation's output interval is the sampling interval / oversample (1 to 64).
    seed
        Seed (or NumPy Generator) of the velocities, delays, offsets and noise.

    Returns
    -------
    xarray.Dataset
        ``signal(strike, time)`` [V] (or ``force`` [N]), ``trigger_time(strike)`` [s] (=
        ``pre_trigger``), coordinates ``strike``, ``time`` (from each strike's start) and
        ``label``; the attributes of ``read_traces`` (``source``, ``format``, ``dt_s``,
        ``units``, ``quantity``, ``time_unit``, ``time_unit_rule``, ``notes``, and
        ``sensitivity_V_per_N`` with ``assumed_sensitivity``), plus the hidden truth:
        ``synthetic_velocity_m_per_s``, ``synthetic_impact_time_s`` (in the record),
        ``synthetic_noise_sigma``, ``synthetic_noise_sigma_V``, ``synthetic_incident_peak_N``,
        ``synthetic_sensitivity_V_per_N``, ``synthetic_full_scale_V``, ``synthetic_bits``,
        ``synthetic_sensor``, ``synthetic_values`` and ``synthetic_config`` (JSON).

    Raises
    ------
    InputError
        One line naming the argument and its allowed range.
    """
    n_strikes = _integer(n_strikes, "n_strikes", 1, 10000)
    lab = _lab(noise=noise, bits=bits, rate=rate, speed_scatter=speed_scatter, trigger_offset=trigger_offset,
               sensitivity=sensitivity, assumed_sensitivity=assumed_sensitivity, pre_trigger=pre_trigger,
               offset=offset, full_scale=full_scale, oversample=oversample)
    base = _base_run(run, values, materials)
    sensor, options, delay = _recording(base, sensor, lab)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)

    # 1. the drops
    speeds = _speeds(base, n_strikes, lab["speed_scatter"], rng)
    dynamic, peaks, preloads, t_sim, config = [], [], [], None, ""
    for v in speeds:
        striker = dataclasses.replace(base.striker, velocity=float(v), drop_height=None)
        ds = simulate(base.chain, base.medium, striker, options)
        f = ds.sensor_signal.sel(sensor=sensor).values  # (the run's sensor_kind; force: the same)
        t_sim = ds.time.values
        waves = detect_waves(ds, sensor)
        dynamic.append(f - f[0])  # 2. AC coupling: the preload is not seen
        peaks.append(waves.incident.peak - waves.preload)
        preloads.append(float(f[0]))
        config = str(ds.attrs.get("config", ""))
    return _record(base, sensor, lab, delay, rng, speeds, dynamic, peaks, preloads, t_sim, values, config)


def _lab(**kw) -> dict:
    """The recording chain's arguments of :func:`synthetic_strikes`, checked (SI units)."""
    lab = {"noise": _real(kw["noise"], "noise", 0.0, 0.5), "bits": _integer(kw["bits"], "bits", 4, 24),
           "speed_scatter": _real(kw["speed_scatter"], "speed_scatter", 0.0, 0.2),
           "oversample": _integer(kw["oversample"], "oversample", 1, 64),
           "offset": _volts(kw["offset"], "offset", 0.0, 10.0),
           "trigger_offset": kw["trigger_offset"]}
    lab["rate"] = _quantity(kw["rate"], "Hz", "rate", 1.0 / MAX_DT_S, 1e9)
    lab["sensitivity"] = _quantity(kw["sensitivity"], "V/N", "sensitivity", 0.0, 100.0, low_open=True)
    lab["assumed"] = None if kw["assumed_sensitivity"] is None else _quantity(
        kw["assumed_sensitivity"], "V/N", "assumed_sensitivity", 0.0, 100.0, low_open=True)
    lab["pre_trigger"] = _quantity(kw["pre_trigger"], "s", "pre_trigger", MIN_PRE_SAMPLES / lab["rate"], 1e-2)
    lab["full_scale"] = None if kw["full_scale"] is None else _volts(kw["full_scale"], "full_scale", 0.0, 1e3,
                                                                       low_open=True)
    return lab


def _recording(base: Run, sensor, lab: dict):
    """(sensor bead, the runs' options, the trigger delay [s]) of a set-up under ``lab``."""
    delay = _quantity(lab["trigger_offset"], "s", "trigger_offset", 0.0, 0.5 * base.options.t_end)
    if sensor is None:
        if not base.options.sensors:
            raise InputError("sensor: the run records no sensor; give sensor= (a bead number, 1-based)")
        sensor = base.options.sensors[0]
    sensor = _integer(sensor, "sensor", 1, max(base.chain.n_beads, 1))
    options = base.options.replace(record="sensors", sensors=(sensor,),
                                   output_interval=1.0 / (lab["rate"] * lab["oversample"]))
    return sensor, options, delay


def _speeds(base: Run, n_strikes: int, speed_scatter: float, rng) -> np.ndarray:
    v0 = base.striker.impact_velocity()
    speeds = v0 * (1.0 + speed_scatter * rng.standard_normal(n_strikes))
    if np.any(speeds <= 0):
        raise InputError(f"speed_scatter: {speed_scatter:g} drew a velocity <= 0; give a smaller one")
    return speeds


def _record(base: Run, sensor: int, lab: dict, delay: float, rng, speeds, dynamic, peaks, preloads, t_sim,
            values, config: str) -> xr.Dataset:
    """Steps 3-5 of the module docstring on the drops' dynamic forces ``dynamic`` at ``t_sim``."""
    n_strikes, t_end, v0 = len(speeds), base.options.t_end, base.striker.impact_velocity()
    rate, pre, sens, assumed = lab["rate"], lab["pre_trigger"], lab["sensitivity"], lab["assumed"]
    noise, bits, fs, offset_v, speed_scatter = (lab["noise"], lab["bits"], lab["full_scale"], lab["offset"],
                                                lab["speed_scatter"])
    incident = float(np.median(peaks))
    # 3. sampling after a pre-trigger, each impact at a random delay
    dt = 1.0 / rate
    n = int(math.floor((pre + t_end - delay) * rate)) + 1
    t_rec = np.arange(n) * dt
    impacts = pre + rng.uniform(0.0, delay, n_strikes)
    force = np.stack([np.interp(t_rec - tau, t_sim, f, left=0.0, right=f[-1])
                      for f, tau in zip(dynamic, impacts, strict=True)])
    # 4. volts, offsets, noise
    sigma_v = noise * incident * sens
    volts = sens * force + offset_v * rng.standard_normal(n_strikes)[:, None] \
        + sigma_v * rng.standard_normal(force.shape)
    # 5. the ADC
    top = float(np.max(np.abs(volts)))
    if fs is None:
        fs = next((r for r in _RANGES if r >= HEADROOM * top), None)
        if fs is None:
            raise InputError(f"sensitivity: the strikes reach {top:.4g} V, beyond the largest automatic "
                             f"range {_RANGES[-1]:g} V; give a smaller sensitivity or full_scale")
        range_note = f"the smallest 1-2-5 range holding {HEADROOM:g} x the largest |signal|"
    else:
        range_note = "given (full_scale=)"
    lsb = 2.0 * fs / 2**bits
    if top > fs - lsb:
        raise InputError(f"full_scale: the strikes reach {top:.4g} V, the ADC records +-{fs:g} V: give "
                         f"full_scale > {top + lsb:.4g} V (or None: chosen)")
    volts = np.round(volts / lsb) * lsb

    notes = [f"synthetic: {n_strikes} strike(s) simulated by granwave (sensor bead {sensor}), "
             f"AC-coupled (the preload, {float(np.mean(preloads)):.4g} N, removed: dynamic force)",
             f"sampled at {format_quantity(rate, 'Hz')} after a pre-trigger of {format_quantity(pre, 's')}; "
             f"impacts delayed by U(0, {format_quantity(delay, 's')})",
             f"velocity scatter {speed_scatter:.3%} around {v0:.6g} m/s; noise {noise:.3%} of the incident "
             f"peak ({sigma_v:.4g} V); offsets N(0, {offset_v:g} V)",
             f"{bits}-bit ADC over +-{fs:g} V ({range_note}); sensor sensitivity "
             f"{format_quantity(sens, 'V/N')}"]
    attrs: dict[str, Any] = {}
    if assumed is None:
        name, unit, y, long_name = "signal", "V", volts, "sensor signal"
        notes.append("volts without a sensitivity: the wave features (times, amplitude ratios) are relative; "
                     "absolute forces need sensitivity=")
    else:
        name, unit, y, long_name = "force", "N", volts / assumed, "sensor force"
        attrs["sensitivity_V_per_N"] = assumed
        notes.append(f"force = volts / {format_quantity(assumed, 'V/N')}")

    truth = {
        "synthetic_velocity_m_per_s": speeds.tolist(),
        "synthetic_impact_time_s": impacts.tolist(),
        "synthetic_incident_peak_N": incident,
        "synthetic_noise_sigma": noise,
        "synthetic_noise_sigma_V": sigma_v,
        "synthetic_sensitivity_V_per_N": sens,
        "synthetic_full_scale_V": fs,
        "synthetic_bits": bits,
        "synthetic_sensor": sensor,
        "synthetic_values": json.dumps(jsonable(dict(values or {}))),
        "synthetic_config": config,
    }
    return xr.Dataset(
        {name: (("strike", "time"), y, {"units": unit, "long_name": long_name}),
         "trigger_time": ("strike", np.full(n_strikes, pre),
                          {"units": "s", "long_name": "the file's t = 0 (its trigger) from the strike's start"})},
        coords={"strike": np.arange(n_strikes),
                "time": ("time", t_rec, {"units": "s", "long_name": "time from the strike's start"}),
                "label": ("strike", np.asarray([f"strike_{k + 1}" for k in range(n_strikes)], dtype=str))},
        attrs={"source": "synthetic", "format": "synthetic", "dt_s": dt, "units": unit, "quantity": name,
               **attrs, "time_unit": "s", "time_unit_rule": "synthetic (seconds)", "notes": notes, **truth},
    )


def synthetic_strike_sets(
    run: Run | Mapping[str, Any] | None,
    truths: list[Mapping[str, Any]],
    n_strikes: int = 8,
    *,
    materials: Mapping[str, Any] | None = None,
    seed: int | None = None,
    threads: int | None = None,
    noise: float = 0.004,
    bits: int = 12,
    rate: str | float = "2MHz",
    speed_scatter: float = 0.0045,
    trigger_offset: str | float = "20us",
    sensitivity: str | float = "22.5mV/N",
    assumed_sensitivity: str | float | None = None,
    pre_trigger: str | float = "100us",
    offset: str | float = "10mV",
    full_scale: str | float | None = None,
    sensor: int | None = None,
    oversample: int = 4,
) -> list[xr.Dataset | None]:
    """:func:`synthetic_strikes` of many truths of one set-up, the drops of all of them simulated in
    one :func:`granwave.solver.batch.run_batch` call (the sensor force histories).

    ``truths``: one table of sweep paths per data set (``values`` of :func:`synthetic_strikes`);
    the other arguments are its. Data set ``k`` draws from ``numpy.random.default_rng([seed, k])``.
    Returns one Dataset per truth, None where a drop failed (its error is the batch's). The
    sensor is a force sensor (``sensor_kind = "force"``; another kind: :func:`synthetic_strikes`).
    ``synthetic_config`` is empty (the batch makes no simulate Dataset); ``synthetic_values`` holds the truth.
    """
    n_strikes = _integer(n_strikes, "n_strikes", 1, 10000)
    lab = _lab(noise=noise, bits=bits, rate=rate, speed_scatter=speed_scatter, trigger_offset=trigger_offset,
               sensitivity=sensitivity, assumed_sensitivity=assumed_sensitivity, pre_trigger=pre_trigger,
               offset=offset, full_scale=full_scale, oversample=oversample)
    plans, runs = [], []
    for k, values in enumerate(truths):
        base = _base_run(run, values, materials)
        if base.options.sensor_kind != "force":  # (the batch's history is the force)
            raise InputError(f"run: sensor_kind {base.options.sensor_kind!r}: synthetic_strike_sets records the "
                             "force only; use synthetic_strikes")
        sensor_k, options, delay = _recording(base, sensor, lab)
        rng = np.random.default_rng([0 if seed is None else int(seed), k])
        speeds = _speeds(base, n_strikes, lab["speed_scatter"], rng)
        plans.append((base, sensor_k, delay, rng, speeds, values))
        for v in speeds:
            striker = dataclasses.replace(base.striker, velocity=float(v), drop_height=None)
            runs.append(dataclasses.replace(base, striker=striker, options=options))
    results = run_batch(runs, histories=("sensor_force",), threads=threads, sensor=plans[0][1] if plans else None)
    out: list[xr.Dataset | None] = []
    for k, (base, sensor_k, delay, rng, speeds, values) in enumerate(plans):
        got = results[k * n_strikes:(k + 1) * n_strikes]
        if any(r.metrics is None for r in got):
            out.append(None)
            continue
        dynamic = [r.histories["sensor_force"] - r.histories["sensor_force"][0] for r in got]
        peaks = [r.metrics["incident_peak_N"] - r.metrics["sensor_preload_N"] for r in got]
        preloads = [float(r.histories["sensor_force"][0]) for r in got]
        out.append(_record(base, sensor_k, lab, delay, rng, speeds, dynamic, peaks, preloads, got[0].t, values,
                           ""))  # (no simulate Dataset: no config attribute)
    return out


def write_strikes(ds: xr.Dataset, path: str | Path) -> Path:
    """Write a traces Dataset (:func:`synthetic_strikes`, or ``read_traces``) as a file that
    :func:`granwave.signals.read_traces` reads back to the same data.

    Parameters
    ----------
    ds
        ``signal`` [V] or ``force`` [N] over (strike, time), with ``trigger_time(strike)``.
    path
        ``.csv`` / ``.txt`` (a ``time [s]`` column relative to the trigger, then one column per
        strike, headed ``LABEL [V]`` or ``LABEL [N]``, full precision) or ``.npz`` (arrays ``t``
        [s] relative to the trigger and ``signal`` or ``force`` over (strike, time)).

    Returns
    -------
    pathlib.Path
        The file written. A force read back from it needs no sensitivity; volts read back with
        ``sensitivity=`` become forces.
    """
    name = next((v for v in ("force", "signal") if v in ds), None)
    if name is None or ds[name].dims != ("strike", "time"):
        raise InputError("ds: expected the (strike, time) Dataset of synthetic_strikes or read_traces "
                         "(force or signal)")
    path = Path(path)
    suffix = path.suffix.lower()
    trigger = ds["trigger_time"].values if "trigger_time" in ds else np.zeros(ds.sizes["strike"])
    if np.ptp(trigger) > 0:
        raise InputError("ds: the strikes have different trigger times; one file holds one time column")
    t = ds["time"].values - float(trigger[0])
    y = np.asarray(ds[name].values, dtype=float)
    unit = "N" if name == "force" else "V"
    if suffix == ".npz":
        np.savez(path, t=t, **{name: y})
    elif suffix in (".csv", ".txt"):
        labels = [str(s) for s in ds["label"].values] if "label" in ds.coords else \
            [f"strike_{k + 1}" for k in range(y.shape[0])]
        header = ",".join(["time [s]", *(f"{lab} [{unit}]" for lab in labels)])
        np.savetxt(path, np.column_stack([t, y.T]), delimiter=",", header=header, comments="",
                   fmt="%.17g")
    else:
        raise InputError(f"path: {path.name}: write .csv, .txt or .npz (read_traces reads them back)")
    return path


__all__ = ["HEADROOM", "MIN_PRE_SAMPLES", "synthetic_strike_sets", "synthetic_strikes", "write_strikes"]
