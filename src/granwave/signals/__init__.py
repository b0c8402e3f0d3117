"""Measured traces in: read the strikes an experimentalist records, and prepare them for detection.

An NDE measurement strikes the chain on a specimen several times and records the sensor bead's
piezo (AC-coupled, in volts) with a DAQ or an oscilloscope. :func:`read_traces` reads CSV/TXT,
NumPy ``.npz``, netCDF and LabVIEW TDMS into one (strike, time) Dataset, ``force`` [N] (volts and a
sensitivity, or a force record) or ``signal`` [V] (no sensitivity: the wave features are relative).
Then, as needed:

- :func:`split_strikes`: one long record cut into strikes by a trigger level and a hold-off;
- :func:`low_pass`: a zero-phase Butterworth low-pass (cut-off in the attributes);
- :func:`remove_baseline`: each strike's pre-trigger mean removed, its noise sigma recorded;
- :func:`align`: times relative to each strike's trigger.

>>> ds = read_traces("strikes.csv", sensitivity="22.5mV/N")   # doctest: +SKIP
>>> ds = remove_baseline(low_pass(ds, "200kHz"))               # doctest: +SKIP

Every automatic decision (delimiter, header, time unit, value unit, pre-trigger) is listed in
``ds.attrs["notes"]``.
"""

from granwave.signals.preprocess import align, low_pass, pre_trigger_samples, remove_baseline, split_strikes
from granwave.signals.readers import MAX_DT_S, MIN_SAMPLES, check_time, read_traces, step_time_unit

__all__ = ["MAX_DT_S", "MIN_SAMPLES", "align", "check_time", "low_pass", "pre_trigger_samples", "read_traces",
           "remove_baseline", "split_strikes", "step_time_unit"]
