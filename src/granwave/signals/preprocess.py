"""Pre-processing of measured strikes: baseline, low-pass, segmentation into strikes, alignment.

Every function takes and returns the (strike, time) Dataset of :func:`~granwave.signals.read_traces`
(``force`` [N] or ``signal`` [V]), leaves its input unchanged, and appends what it did to
``attrs["notes"]``. A usual order: ``split_strikes`` (one long record) or ``read_traces``, then
``low_pass``, then ``remove_baseline`` (its noise sigma is then that of the filtered signal;
``low_pass`` after it re-estimates the sigma on the same pre-trigger samples).
"""

from __future__ import annotations

import numpy as np

from granwave.core.errors import InputError
from granwave.core.lazy import lazy_module
from granwave.core.units import format_quantity, parse_quantity
from granwave.signals.readers import MIN_SAMPLES, check_time

xr = lazy_module("xarray")  # (lazy: xarray with pandas costs ~0.4 s at import; a fit may build no Dataset)

__all__ = ["align", "check_strike", "low_pass", "pre_trigger_samples", "remove_baseline", "split_strikes"]

#: the pre-trigger ends where the signal first departs from the baseline by this fraction of its peak,
ONSET_LEVEL = 0.1
#: less a margin of this many times its rise from ONSET_LEVEL to half the peak (the wave's foot)
ONSET_MARGIN = 2.0
#: the fewest pre-trigger samples a baseline is taken from
MIN_PRE_SAMPLES = 10


def _var(ds: xr.Dataset) -> str:
    if not isinstance(ds, xr.Dataset) or "time" not in ds.dims or "strike" not in ds.dims:
        raise InputError("expected the (strike, time) Dataset of granwave.signals.read_traces or split_strikes")
    for name in ("force", "signal"):
        if name in ds:
            return name
    raise InputError("the Dataset has neither a 'force' nor a 'signal' variable")


def _notes(attrs: dict) -> list[str]:
    """The notes of a Dataset as a list (a netCDF file read back gives one note as a string)."""
    return [str(n) for n in np.atleast_1d(attrs.get("notes", []))]


def _with(ds: xr.Dataset, name: str, y: np.ndarray, note: str, **attrs) -> xr.Dataset:
    out = ds.copy()
    out[name] = (("strike", "time"), y, ds[name].attrs)
    out.attrs.update(attrs)
    out.attrs["notes"] = [*_notes(ds.attrs), note]
    return out


# -------------------------------------------------------------------------------------------- baseline

#: the largest magnitude a sample may have: its square (a variance, a residual) stays finite
MAX_MAGNITUDE = 1e150
#: a strike holds a wave when its range stands this many noise sigmas above the range noise alone
#: spans (2 sqrt(2 ln n) sigma for n samples; the noise from the sample-to-sample differences: a
#: wave's rise is slow next to it)
MIN_WAVE_SIGMAS = 4.0


def _strike_name(ds: xr.Dataset, k: int) -> str:
    """The strike as the file names it (its label), else ``strike k+1`` (counted from 1)."""
    if "label" in ds.coords and ds["label"].size > k:
        return str(ds["label"].values[k])
    return f"strike {k + 1}"


def check_strike(t: np.ndarray, y: np.ndarray, name: str = "strike") -> None:
    """Raise an :class:`~granwave.core.errors.InputError` with the reason true for measured data
    when the strike ``y(t)`` cannot hold a wave to analyse: non-finite samples, too few samples
    for a baseline and a wave, values too large to square, or nothing but noise."""
    y = np.asarray(y, dtype=float)
    bad = ~np.isfinite(y)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"{name}: {int(bad.sum())} sample(s) are NaN or infinite, the first at "
                         f"t = {format_quantity(float(t[i]), 's')}; drop or fill them in the file")
    if y.size < 2 * MIN_PRE_SAMPLES:
        raise InputError(f"{name}: {y.size} samples; a strike needs at least "
                         f"{2 * MIN_PRE_SAMPLES}: {MIN_PRE_SAMPLES} before the wave (the baseline) "
                         "and the wave itself")
    big = float(np.max(np.abs(y)))
    if big > MAX_MAGNITUDE:
        raise InputError(f"{name}: values up to {big:.3g} are too large to analyse (beyond "
                         f"{MAX_MAGNITUDE:g}): a wrong unit or scale in the file?")
    noise = float(np.median(np.abs(np.diff(y)))) / (0.6745 * np.sqrt(2.0))
    spread = float(y.max() - y.min())
    need = 2.0 * np.sqrt(2.0 * np.log(y.size)) + MIN_WAVE_SIGMAS
    if spread == 0.0 or spread < need * noise:
        raise InputError(f"{name}: no wave, only noise: the signal spans {spread:.3g}, "
                         f"{spread / noise if noise else 0:.1f} times its noise sigma {noise:.3g} "
                         f"(noise alone spans about {need - MIN_WAVE_SIGMAS:.1f}); is the sensor "
                         "connected, the trigger right?")



def pre_trigger_samples(y: np.ndarray) -> int:
    """How many leading samples of one strike ``y`` are pre-trigger (before the wave).

    A first baseline is the median of the first 5 % of the record; the wave starts where the signal
    first departs from it by :data:`ONSET_LEVEL` (10 %) of its largest departure, and the
    pre-trigger ends :data:`ONSET_MARGIN` (2) times the rise from there to half the peak earlier
    (at least 3 samples), so that the wave's foot stays out. The same is repeated once from the
    mean of that pre-trigger. Either polarity.
    """
    n = y.size
    base = float(np.median(y[: max(n // 20, 3)]))
    end = 0
    for _ in range(2):
        d = np.abs(y - base)
        peak = float(d.max())
        if peak == 0.0:
            return n
        i10 = int(np.argmax(d >= ONSET_LEVEL * peak))
        i50 = int(np.argmax(d >= 0.5 * peak))
        end = i10 - max(3, int(round(ONSET_MARGIN * (i50 - i10))))
        if end < MIN_PRE_SAMPLES:
            return max(end, 0)
        base = float(np.mean(y[:end]))
    return end


def remove_baseline(ds: xr.Dataset, pre_trigger: str | float | None = None) -> xr.Dataset:
    """Subtract each strike's baseline, the mean of its pre-trigger samples (AC-coupled sensors).

    Parameters
    ----------
    ds
        The (strike, time) Dataset of :func:`~granwave.signals.read_traces`.
    pre_trigger
        The pre-trigger duration from each strike's start (``"200us"``, or seconds); None: detected
        per strike (:func:`pre_trigger_samples`: the samples before the signal first departs from
        its baseline by 10 % of its peak, less a margin of twice its rise to half the peak).

    Returns
    -------
    xarray.Dataset
        The data less the baseline, with ``baseline(strike)`` (the mean removed; added to a
        baseline removed before), ``noise_sigma(strike)`` (the standard deviation of the
        pre-trigger samples, the noise floor) and ``pre_trigger_s(strike)`` (the duration used),
        in the data's units.

    Raises
    ------
    InputError
        Fewer than 10 pre-trigger samples (the record starts with the wave: give ``pre_trigger``
        or record a longer pre-trigger).
    """
    name = _var(ds)
    y = np.asarray(ds[name].values, dtype=float)
    t = ds["time"].values
    dt = float(ds.attrs.get("dt_s", t[1] - t[0]))
    if pre_trigger is not None:
        duration = parse_quantity(pre_trigger, "s", "pre_trigger")
        n_pre = np.full(y.shape[0], min(int(round(duration / dt)), y.shape[1]))
        how = f"the first {format_quantity(duration, 's')} (pre_trigger=)"
    else:
        for k, row in enumerate(y):  # (the true reason first: not "0 pre-trigger samples")
            check_strike(t, row, _strike_name(ds, k))
        n_pre = np.array([pre_trigger_samples(row) for row in y])
        how = (f"detected: before the signal first departs from the baseline by {ONSET_LEVEL:.0%} of its peak, "
               f"less {ONSET_MARGIN:g}x its rise to half the peak")
    for k, m in enumerate(n_pre):
        if m < MIN_PRE_SAMPLES:
            raise InputError(f"pre_trigger: {_strike_name(ds, k)} has {m} pre-trigger sample(s) (at least "
                             f"{MIN_PRE_SAMPLES}: the record starts with the wave); give pre_trigger= or record a "
                             "longer pre-trigger")
    base = np.array([row[:m].mean() for row, m in zip(y, n_pre, strict=True)])
    sigma = np.array([row[:m].std(ddof=1) for row, m in zip(y, n_pre, strict=True)])
    out = _with(ds, name, y - base[:, None], f"baseline: mean of the pre-trigger, {how}")
    unit = ds[name].attrs.get("units", "")
    previous = ds["baseline"].values if "baseline" in ds else 0.0
    out["baseline"] = ("strike", base + previous, {"units": unit, "long_name": "baseline removed"})
    out["noise_sigma"] = ("strike", sigma, {"units": unit, "long_name": "noise sigma of the pre-trigger"})
    out["pre_trigger_s"] = ("strike", n_pre * dt, {"units": "s", "long_name": "pre-trigger duration used"})
    return out


# ------------------------------------------------------------------------------------------- low-pass


def low_pass(ds: xr.Dataset, cutoff: str | float, *, order: int = 4) -> xr.Dataset:
    """Zero-phase Butterworth low-pass of every strike (``scipy.signal.butter`` SOS + ``sosfiltfilt``).

    Parameters
    ----------
    ds
        The (strike, time) Dataset of :func:`~granwave.signals.read_traces`.
    cutoff
        The cut-off frequency (``"200kHz"``, or Hz), below the Nyquist frequency 1 / (2 dt).
    order
        The Butterworth order (4). Run forward and backward, the filter has no phase shift (peak
        times stay put) and twice that order: its gain at the cut-off is 1/2 (-6 dB).

    Returns
    -------
    xarray.Dataset
        The filtered data; ``attrs["lowpass_cutoff_Hz"]`` and ``attrs["lowpass_order"]``. A
        ``noise_sigma`` of :func:`remove_baseline` is re-estimated on the filtered pre-trigger.
    """
    from scipy.signal import (  # (lazy: scipy.signal costs ~2 s at import; only this function needs it)
        butter,
        sosfiltfilt,
    )

    name = _var(ds)
    fc = parse_quantity(cutoff, "Hz", "cutoff")
    if not fc > 0:
        raise InputError(f"cutoff: expected a positive frequency, got {cutoff!r}")
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or not 1 <= order <= 20:
        raise InputError(f"order: expected an integer from 1 to 20, got {order!r}")
    fs = 1.0 / float(ds.attrs.get("dt_s", ds["time"].values[1] - ds["time"].values[0]))
    if fc >= fs / 2:
        raise InputError(f"cutoff: {format_quantity(fc, 'Hz')} is at or above the Nyquist frequency "
                         f"{format_quantity(fs / 2, 'Hz')} of the {format_quantity(fs, 'Hz')} sampling; give a "
                         "lower cut-off")
    sos = butter(order, fc, btype="low", fs=fs, output="sos")
    y = np.asarray(ds[name].values, dtype=float)
    padlen = 3 * (2 * len(sos) + 1)  # sosfiltfilt's default
    if y.shape[1] <= padlen:
        raise InputError(f"cutoff: strikes of {y.shape[1]} samples are too short for an order-{order} filter "
                         f"(more than {padlen} needed)")
    y = sosfiltfilt(sos, y, axis=-1)
    out = _with(ds, name, y, f"low-pass: Butterworth order {order}, zero-phase (sosfiltfilt), cut-off "
                f"{format_quantity(fc, 'Hz')} (-6 dB)", lowpass_cutoff_Hz=fc, lowpass_order=order)
    if "noise_sigma" in ds and "pre_trigger_s" in ds:
        n_pre = np.rint(ds["pre_trigger_s"].values * fs).astype(int)
        out["noise_sigma"] = ("strike", np.array([row[:m].std(ddof=1) for row, m in zip(y, n_pre, strict=True)]),
                              ds["noise_sigma"].attrs)
    return out


# ---------------------------------------------------------------------------------------------- strikes


def _record(record, units: str) -> tuple[np.ndarray, np.ndarray, str, dict, dict]:
    """(t, y, variable name, its attrs, Dataset attrs) of one long record."""
    if isinstance(record, xr.Dataset):
        name = _var(record) if "strike" in record.dims else next(
            (n for n in ("force", "signal") if n in record), None)
        if name is None:
            raise InputError("split_strikes: the Dataset has neither a 'force' nor a 'signal' variable")
        da = record[name]
        if "strike" in da.dims:
            if record.sizes["strike"] != 1:
                raise InputError(f"split_strikes: expected one long record, got {record.sizes['strike']} strikes")
            da = da.isel(strike=0)
        return da["time"].values, np.asarray(da.values, float), name, dict(da.attrs), dict(record.attrs)
    if isinstance(record, xr.DataArray):
        if record.dims != ("time",):
            raise InputError(f"split_strikes: expected a DataArray over 'time', got dims {record.dims}")
        name = "force" if units == "N" else "signal"
        return record["time"].values, np.asarray(record.values, float), name, {"units": units}, {}
    try:
        t, y = (np.asarray(a, dtype=float) for a in record)
    except (TypeError, ValueError):
        raise InputError("split_strikes: expected a Dataset, a DataArray over time, or (t, y) arrays") from None
    if units not in ("N", "V"):
        raise InputError(f"units: expected 'N' or 'V', got {units!r}")
    if t.ndim != 1 or t.shape != y.shape:
        raise InputError(f"split_strikes: t and y must be 1-D of one length, got {t.shape} and {y.shape}")
    name = "force" if units == "N" else "signal"
    return t, y, name, {"units": units}, {"units": units, "quantity": name}


def split_strikes(
    record,
    *,
    level: float,
    hold_off: str | float,
    pre: str | float = "200us",
    length: str | float | None = None,
    units: str = "V",
) -> xr.Dataset:
    """Cut one long record into strikes, as a scope's trigger does: a level crossing and a hold-off.

    Parameters
    ----------
    record
        One record: a Dataset of :func:`~granwave.signals.read_traces` with one strike, a
        DataArray over ``time``, or ``(t, y)`` arrays (time [s]).
    level
        The trigger level, in the record's units: a strike starts where the signal rises through
        it (a negative level: falls through it, for a sensor of negative polarity). Give it above
        the noise and the baseline (a few sigma) and below the incident peak.
    hold_off
        After a trigger, crossings within this duration (``"5ms"``, or seconds) are ignored: the
        reflected waves of the same strike. Longer than a strike's waves, shorter than the time
        between strikes.
    pre
        How much of the record before each trigger a strike keeps (its pre-trigger, for the
        baseline): ``"200us"`` by default.
    length
        Each strike's duration; None: the shortest time between consecutive strikes (or to the
        end of the record for a single one). A first strike with less than ``pre`` before it, or a
        last one shorter than ``length``, is dropped (noted).
    units
        The unit of ``(t, y)`` arrays or a DataArray: ``"V"`` (a signal) or ``"N"`` (a force).

    Returns
    -------
    xarray.Dataset
        The (strike, time) Dataset of :func:`~granwave.signals.read_traces`, time from each
        strike's start, ``trigger_time(strike)`` (the interpolated crossing, about ``pre``) and
        ``record_time(strike)`` (the trigger in the long record) [s]; attrs ``trigger_level``,
        ``hold_off_s``, ``pre_s``.
    """
    t, y, name, var_attrs, attrs = _record(record, units)
    dt = check_time(t, "split_strikes")
    try:
        level = float(level)
    except (TypeError, ValueError):
        raise InputError(f"level: expected a number in the record's units, got {level!r}") from None
    if not np.isfinite(level) or level == 0:
        raise InputError(f"level: expected a finite, non-zero trigger level, got {level!r}")
    hold = parse_quantity(hold_off, "s", "hold_off")
    before = parse_quantity(pre, "s", "pre")
    for what, value in (("hold_off", hold), ("pre", before)):
        if value < 0:
            raise InputError(f"{what}: expected a duration >= 0, got {value!r}")
    above = y >= level if level > 0 else y <= level
    crossings = np.flatnonzero(above[1:] & ~above[:-1]) + 1
    triggers: list[int] = []
    for i in crossings:
        if not triggers or t[i] - t[triggers[-1]] >= hold:
            triggers.append(int(i))
    if not triggers:
        raise InputError(f"level: the record never crosses {level:g} {var_attrs.get('units', '')} "
                         f"(it spans {y.min():.4g} to {y.max():.4g})".replace("  ", " "))
    n_pre = int(round(before / dt))
    starts = [i - n_pre for i in triggers]
    notes = [f"split at {level:g} {var_attrs.get('units', '')} crossings, hold-off {format_quantity(hold, 's')}, "
             f"{format_quantity(before, 's')} kept before each trigger: {len(triggers)} trigger(s)"]
    if starts[0] < 0:
        notes.append(f"the trigger at {format_quantity(t[triggers[0]], 's')} has less than pre before it: dropped")
        triggers, starts = triggers[1:], starts[1:]
    if length is not None:
        n = int(round(parse_quantity(length, "s", "length") / dt))
    elif len(starts) > 1:
        n = int(np.min(np.diff(starts)))
    else:
        n = t.size - starts[0] if starts else 0
    if starts and starts[-1] + n > t.size:
        notes.append(f"the last strike (trigger at {format_quantity(t[triggers[-1]], 's')}) ends after the "
                     "record: dropped")
        triggers, starts = triggers[:-1], starts[:-1]
    if not starts:
        raise InputError("split_strikes: no complete strike (each needs pre before its trigger and length after)")
    if n < MIN_SAMPLES:
        raise InputError(f"length: {n} sample(s) per strike; at least {MIN_SAMPLES} are needed")
    segments = np.stack([y[s:s + n] for s in starts])
    crossing = []
    for i in triggers:  # linear interpolation between the samples either side of the level
        a, b = y[i - 1], y[i]
        crossing.append(float(t[i - 1] + (t[i] - t[i - 1]) * (level - a) / (b - a)) if b != a else float(t[i]))
    out_attrs = {**attrs, "dt_s": dt, "trigger_level": level, "hold_off_s": hold, "pre_s": before,
                 "notes": [*_notes(attrs), *notes]}
    return xr.Dataset(
        {name: (("strike", "time"), segments, var_attrs),
         "trigger_time": ("strike", np.array(crossing) - t[starts],
                          {"units": "s", "long_name": "trigger from the strike's start"}),
         "record_time": ("strike", np.array(crossing), {"units": "s", "long_name": "trigger in the long record"})},
        coords={"strike": np.arange(len(starts)),
                "time": ("time", np.arange(n) * dt, {"units": "s", "long_name": "time from the strike's start"}),
                "label": ("strike", np.array([f"strike {k + 1}" for k in range(len(starts))]))},
        attrs=out_attrs,
    )


def align(ds: xr.Dataset, trigger=None, *, level: float | None = None) -> xr.Dataset:
    """Make times relative to each strike's trigger: shift the strikes so that their triggers coincide.

    Parameters
    ----------
    ds
        The (strike, time) Dataset of :func:`~granwave.signals.read_traces` or :func:`split_strikes`.
    trigger
        Each strike's trigger from its start [s] (one value for all, or one per strike); None: the
        Dataset's ``trigger_time`` (the file's t = 0, or the crossing found by
        :func:`split_strikes`), unless ``level`` is given.
    level
        Find the trigger instead: the first crossing of this level by each strike (rising for a
        positive level, falling for a negative one), interpolated between samples.

    Returns
    -------
    xarray.Dataset
        The strikes shifted by whole samples (no interpolation of the data) and trimmed to their
        common part; ``time`` [s] from the trigger (negative before it), ``trigger_time`` 0,
        ``trigger_shift_s(strike)`` (the trigger's sample, from the strike's start, now at time 0) and
        ``trigger_residual_s(strike)`` (the part of each trigger below one sample).
    """
    name = _var(ds)
    y = np.asarray(ds[name].values, dtype=float)
    dt = float(ds.attrs.get("dt_s", ds["time"].values[1] - ds["time"].values[0]))
    t = ds["time"].values - ds["time"].values[0]
    if level is not None:
        trig = []
        for k, row in enumerate(y):
            above = row >= level if level > 0 else row <= level
            idx = np.flatnonzero(above[1:] & ~above[:-1]) + 1
            if idx.size == 0:
                raise InputError(f"level: {_strike_name(ds, k)} never crosses {level:g}")
            i = int(idx[0])
            a, b = row[i - 1], row[i]
            trig.append(t[i - 1] + dt * (level - a) / (b - a))
        trig = np.array(trig)
        how = f"the first crossing of {level:g}"
    elif trigger is not None:
        trig = np.broadcast_to(np.asarray(trigger, dtype=float), (y.shape[0],)).copy()
        how = "given triggers"
    elif "trigger_time" in ds:
        trig = np.asarray(ds["trigger_time"].values, dtype=float)
        how = "the Dataset's trigger_time"
    else:
        raise InputError("align: no trigger_time in the Dataset; give trigger= or level=")
    k = np.rint(trig / dt).astype(int)
    if np.any(k < 0) or np.any(k >= y.shape[1]):
        bad = int(np.flatnonzero((k < 0) | (k >= y.shape[1]))[0])
        raise InputError(f"align: {_strike_name(ds, bad)}'s trigger at {format_quantity(trig[bad], 's')} is "
                         f"outside its record (0 to {format_quantity(t[-1], 's')})")
    before, after = int(k.min()), int((y.shape[1] - k).min())
    if before + after < MIN_SAMPLES:
        raise InputError(f"align: the strikes share only {before + after} sample(s) around their triggers")
    shifted = np.stack([row[i - before:i + after] for row, i in zip(y, k, strict=True)])
    out = ds.isel(time=slice(0, before + after)).copy()
    out = out.assign_coords(time=("time", (np.arange(before + after) - before) * dt,
                                  {"units": "s", "long_name": "time from the strike's trigger"}))
    out[name] = (("strike", "time"), shifted, ds[name].attrs)
    out["trigger_time"] = ("strike", np.zeros(y.shape[0]), {"units": "s", "long_name": "trigger (time 0)"})
    if "pre_trigger_s" in ds:  # the pre-trigger lost its first k - before samples
        out["pre_trigger_s"] = ("strike", np.maximum(ds["pre_trigger_s"].values - (k - before) * dt, 0.0),
                                ds["pre_trigger_s"].attrs)
    out["trigger_shift_s"] = ("strike", k * dt, {"units": "s", "long_name": "the whole-sample shift applied"})
    out["trigger_residual_s"] = ("strike", trig - k * dt, {"units": "s", "long_name": "trigger less the shift"})
    out.attrs["notes"] = [*_notes(ds.attrs),
                          f"aligned on {how}: shifted by whole samples, trimmed to {before + after} common samples"]
    return out
