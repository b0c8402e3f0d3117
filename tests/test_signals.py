"""granwave.signals: measured traces in (CSV, npz, netCDF, TDMS), baseline, low-pass, split, align.

The strikes are a granwave simulation's sensor force as a lab records it: AC-coupled (the preload
gone), a per-strike trigger offset and offset voltage, in volts through a 22.5 mV/N sensitivity,
with Gaussian noise of 0.4 % of the peak, quantised to 12 bits over +-2 V, sampled at 2 MHz.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import granwave as gw
from granwave.core.errors import InputError
from granwave.signals import align, low_pass, read_traces, remove_baseline, split_strikes, step_time_unit

SENS = 22.5e-3  # V/N
LSB = 4.0 / 2**12  # 12 bits over +-2 V
PRE = (300, 420, 360)  # pre-trigger samples of the three strikes (150, 210, 180 us)
OFFSET = (0.013, -0.021, 0.004)  # V, AC coupling's residual offset per strike
N = 3600  # samples per strike
T_START = -100e-6  # the file's first time: the trigger (t = 0) is 100 us into each record


@pytest.fixture(scope="module")
def sim():
    return gw.simulate(t_end=1.5e-3, record="sensors")


@pytest.fixture(scope="module")
def strikes(sim):
    """(t [s], true forces (3, N) [N], recorded volts (3, N), noise sigma [V])."""
    f = sim.sensor_force.isel(sensor=0).values
    dyn = f - f[0]
    dt = float(sim.time.values[1] - sim.time.values[0])
    sigma = 0.004 * dyn.max() * SENS
    rng = np.random.default_rng(11)
    forces, volts = [], []
    for pre, offset in zip(PRE, OFFSET, strict=True):
        true = np.concatenate([np.zeros(pre), dyn])[:N]
        true = np.pad(true, (0, N - true.size))
        v = SENS * true + offset + rng.normal(0.0, sigma, N)
        forces.append(true)
        volts.append(np.round(v / LSB) * LSB)
    t = T_START + np.arange(N) * dt
    return t, np.array(forces), np.array(volts), sigma


def _tolerance(sigma: float) -> float:
    return (5 * sigma + LSB) / SENS  # N


def _check_force(ds, strikes, *, offsets=True):
    t, forces, _, sigma = strikes
    assert ds["force"].dims == ("strike", "time")
    assert ds.sizes["strike"] == 3 and ds.sizes["time"] == N
    assert ds.attrs["dt_s"] == pytest.approx(5e-7, rel=1e-9)
    assert ds.attrs["units"] == "N" and ds.attrs["sensitivity_V_per_N"] == pytest.approx(SENS)
    shift = np.array(OFFSET)[:, None] / SENS if offsets else 0.0
    assert np.max(np.abs(ds["force"].values - shift - forces)) < _tolerance(sigma)
    np.testing.assert_allclose(ds["time"].values, np.arange(N) * 5e-7, atol=1e-12)
    np.testing.assert_allclose(ds["trigger_time"].values, -T_START, atol=1e-9)


# --------------------------------------------------------------------------------------------- CSV


def _write_csv(path, columns, fmt, delimiter, header=None, decimal_comma=False):
    lines = [] if header is None else [header]
    for row in np.column_stack(columns):
        line = delimiter.join(fmt % x for x in row)
        lines.append(line.replace(".", ",") if decimal_comma else line)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


CSV_CASES = {
    # name: (delimiter, header, time scale, time format, expected delimiter note, time unit, rule word)
    "comma_header_ms": (",", "time_ms,strike_1,strike_2,strike_3", 1e3, "%.6f", "comma", "ms", "header"),
    "semicolon_no_header_us": (";", None, 1e6, "%.4f", "semicolon", "us", "median step"),
    "whitespace_header_s": ("  ", "time_s v1 v2 v3", 1.0, "%.10e", "whitespace", "s", "header"),
    "tab_no_header_ms": ("\t", None, 1e3, "%.7f", "tab", "ms", "median step"),
    "bracket_unit_header": (",", "t [us],a,b,c", 1e6, "%.4f", "comma", "us", "header"),
}


@pytest.mark.parametrize("case", CSV_CASES)
def test_csv_round_trip_and_time_unit(tmp_path, strikes, case):
    delim, header, scale, tfmt, delim_name, unit, rule = CSV_CASES[case]
    t, _, volts, _ = strikes
    path = tmp_path / f"{case}.csv"
    lines = [] if header is None else [header]
    for k in range(N):
        lines.append(delim.join([tfmt % (t[k] * scale)] + [f"{v:.6f}" for v in volts[:, k]]))
    path.write_text("\n".join(lines) + "\n")
    ds = read_traces(path, sensitivity="22.5mV/N")
    _check_force(ds, strikes)
    assert ds.attrs["time_unit"] == unit
    assert rule in ds.attrs["time_unit_rule"]
    notes = " | ".join(ds.attrs["notes"])
    assert f"{delim_name}-separated" in notes
    assert ("no header" in notes) == (header is None)
    if header and delim == ",":
        assert list(ds["label"].values) == header.split(",")[1:]


def test_csv_decimal_comma_and_volts_without_sensitivity(tmp_path, strikes):
    t, _, volts, sigma = strikes
    path = _write_csv(tmp_path / "eu.csv", [t * 1e3, *volts], "%.7f", ";", "Zeit [ms];Kanal 1 [V];Kanal 2 [V];"
                      "Kanal 3 [V]", decimal_comma=True)
    ds = read_traces(path)
    assert "force" not in ds and ds.attrs["quantity"] == "signal" and ds.attrs["units"] == "V"
    assert "sensitivity_V_per_N" not in ds.attrs
    assert np.max(np.abs(ds["signal"].values - volts)) < 1e-6
    notes = " | ".join(ds.attrs["notes"])
    assert "decimal comma" in notes and "relative" in notes and "from the column headers" in notes


def test_csv_scope_units_row(tmp_path, strikes):
    # a scope's export: names, then a units row (RigolWFM's layout: 'X,CH1,Start,Increment' over 'ms,mV,start,step')
    t, _, volts, _ = strikes
    header = "X,CH1,Start,Increment\nms,mV,-0.1,0.0005"
    path = _write_csv(tmp_path / "scope.csv", [t * 1e3, volts[0] * 1e3], "%.6f", ",", header)
    ds = read_traces(path)
    assert ds.attrs["time_unit"] == "ms" and ds.attrs["units"] == "V"
    assert np.max(np.abs(ds["signal"].values[0] - volts[0])) < 1e-8


def test_csv_forces_in_newton(tmp_path, strikes):
    t, forces, _, _ = strikes
    path = _write_csv(tmp_path / "f.csv", [t, *forces], "%.10e", ",", "time_s,force_N_1,force_N_2,force_N_3")
    ds = read_traces(path)
    assert ds.attrs["quantity"] == "force" and ds.attrs["units"] == "N"
    np.testing.assert_allclose(ds["force"].values, forces, rtol=1e-9, atol=1e-12)
    ds = read_traces(_write_csv(tmp_path / "g.csv", [t, *forces * 1e3], "%.10e", ","), units="mN")
    np.testing.assert_allclose(ds["force"].values, forces, rtol=1e-9, atol=1e-12)


def test_one_file_per_strike_list_and_glob(tmp_path, strikes):
    t, _, volts, _ = strikes
    paths = [_write_csv(tmp_path / f"strike_{k}.txt", [t, volts[j]], "%.10e", ",", "time,ch")
             for j, k in enumerate((2, 10, 3))]
    by_list = read_traces(paths, sensitivity=SENS)
    assert [str(x) for x in by_list["label"].values] == ["ch"] * 3
    by_glob = read_traces(tmp_path / "strike_*.txt", sensitivity=SENS)
    assert by_glob.attrs["source"] == "strike_2.txt, strike_3.txt, strike_10.txt"  # natural order
    np.testing.assert_array_equal(by_glob["force"].values[[0, 2, 1]], by_list["force"].values)
    _check_force(by_list, strikes)


def test_files_of_different_lengths_are_trimmed(tmp_path, strikes):
    t, _, volts, _ = strikes
    a = _write_csv(tmp_path / "a.csv", [t, volts[0]], "%.10e", ",")
    b = _write_csv(tmp_path / "b.csv", [t[:-100], volts[1][:-100]], "%.10e", ",")
    ds = read_traces([a, b])
    assert ds.sizes["time"] == N - 100
    assert any("trimmed to the shortest" in n for n in ds.attrs["notes"])


@pytest.mark.parametrize(("step", "unit"), [(1e-8, "s"), (5e-7, "s"), (2e-5, "s"), (1e-4, "ms"), (5e-4, "ms"),
                                            (1e-2, "ms"), (0.1, "us"), (10.0, "us"), (100.0, "ns")])
def test_step_rule(step, unit):
    assert step_time_unit(step) == unit


# --------------------------------------------------------------------------------------- npz, netCDF


@pytest.mark.parametrize("layout", ["strike_time", "time_strike"])
def test_npz(tmp_path, strikes, layout):
    t, forces, volts, _ = strikes
    data = volts if layout == "strike_time" else volts.T
    np.savez(tmp_path / "s.npz", t=t, signal=data)
    ds = read_traces(tmp_path / "s.npz", sensitivity="22.5 mV/N")
    _check_force(ds, strikes)
    assert ds.attrs["format"] == "npz"
    np.savez(tmp_path / "f.npz", time=t, f=forces[1])
    ds = read_traces(tmp_path / "f.npz")
    assert ds.attrs["quantity"] == "force" and ds.sizes["strike"] == 1
    np.testing.assert_array_equal(ds["force"].values[0], forces[1])


def test_npz_scope_export(tmp_path, strikes):
    # RigolWFM's .npz export: 'time', scalars 'start' and 'increment', one array per channel
    t, _, volts, _ = strikes
    np.savez(tmp_path / "w.npz", time=t, start=np.array([t[0]]), increment=np.array([5e-7]), CH1=volts[0])
    ds = read_traces(tmp_path / "w.npz")
    np.testing.assert_array_equal(ds["signal"].values[0], volts[0])
    assert "data from the only other array, 'CH1'" in ds.attrs["notes"]
    np.savez(tmp_path / "w2.npz", time=t, CH1=volts[0], CH2=volts[1])
    np.testing.assert_array_equal(read_traces(tmp_path / "w2.npz", channel="CH2")["signal"].values[0], volts[1])
    with pytest.raises(InputError, match="no data array .* its arrays: time, CH1, CH2; give channel="):
        read_traces(tmp_path / "w2.npz")


def test_netcdf_granwave_result(tmp_path, sim):
    path = tmp_path / "run.nc"
    gw.save(sim, path)
    ds = read_traces(path)
    assert ds.attrs["format"] == "netcdf (granwave result)" and ds.attrs["units"] == "N"
    np.testing.assert_array_equal(ds["force"].values[0], sim.sensor_force.isel(sensor=0).values)
    np.testing.assert_allclose(ds["time"].values, sim.time.values, atol=1e-15)
    with pytest.raises(InputError, match=r"channel 3 is not a sensor of the result; its sensors: \[7\]"):
        read_traces(path, channel=3)


def test_netcdf_any_dataset_and_own_output(tmp_path, strikes):
    t, _, volts, _ = strikes
    xr.Dataset({"v": (("time", "shot"), volts.T, {"units": "V"})},
               coords={"time": ("time", t * 1e3, {"units": "ms"}), "shot": [1, 2, 3]}).to_netcdf(tmp_path / "g.nc")
    ds = read_traces(tmp_path / "g.nc", sensitivity=SENS)
    assert ds.attrs["time_unit"] == "ms" and "units 'ms'" in ds.attrs["time_unit_rule"]
    assert list(ds["label"].values) == ["1", "2", "3"]
    _check_force(ds, strikes)
    ds.to_netcdf(tmp_path / "own.nc")  # read_traces' output, saved, reads back
    again = read_traces(tmp_path / "own.nc")
    np.testing.assert_allclose(again["force"].values, ds["force"].values)
    assert again.attrs["units"] == "N"


# ------------------------------------------------------------------------------------------------ TDMS


def _write_tdms(path, t, volts, *, time_channel=False):
    from nptdms import ChannelObject, TdmsWriter

    dt = float(t[1] - t[0])
    objects = []
    for k, v in enumerate(volts):
        group = f"Strike {k + 1}"
        props = {"unit_string": "Volts"}
        if time_channel:
            objects.append(ChannelObject(group, "Time", t, properties={"unit_string": "s"}))
        else:
            props.update(wf_increment=dt, wf_start_offset=float(t[0]), wf_samples=len(v))
        objects.append(ChannelObject(group, "Sensor", v, properties=props))
    with TdmsWriter(path) as writer:
        writer.write_segment(objects)
    return path


def test_tdms_channels(tmp_path, strikes):
    t, _, volts, _ = strikes
    path = _write_tdms(tmp_path / "daq.tdms", t, volts)
    for channel in (None, "Sensor"):
        ds = read_traces(path, channel=channel, sensitivity="22.5mV/N")
        _check_force(ds, strikes)
        assert ds.attrs["format"] == "tdms" and "wf_increment" in ds.attrs["time_unit_rule"]
        assert list(ds["label"].values) == ["Strike 1/Sensor", "Strike 2/Sensor", "Strike 3/Sensor"]
    one = read_traces(path, channel="Strike 2/Sensor")
    assert one.attrs["units"] == "V"  # unit_string 'Volts'
    np.testing.assert_array_equal(one["signal"].values[0], volts[1])
    group = read_traces(path, channel="Strike 3")
    np.testing.assert_array_equal(group["signal"].values[0], volts[2])


def test_tdms_time_channel(tmp_path, strikes):
    t, _, volts, _ = strikes
    ds = read_traces(_write_tdms(tmp_path / "t.tdms", t, volts, time_channel=True), sensitivity=SENS)
    _check_force(ds, strikes)


# ------------------------------------------------------------------------------------- pre-processing


def test_baseline_and_noise_sigma(tmp_path, strikes):
    t, forces, volts, sigma = strikes
    np.savez(tmp_path / "s.npz", t=t, v=volts)
    ds = remove_baseline(read_traces(tmp_path / "s.npz", sensitivity=SENS))
    n_pre = ds["pre_trigger_s"].values / 5e-7
    quiet = np.argmax(forces >= 1e-3 * forces.max(), axis=1)  # where the wave's foot reaches 0.1 % of its peak
    assert np.all(n_pre <= quiet) and np.all(n_pre > 0.8 * quiet)  # detected: the quiet part, the foot left out
    for k in range(3):
        se = sigma / SENS / np.sqrt(n_pre[k])
        assert ds["baseline"].values[k] == pytest.approx(OFFSET[k] / SENS, abs=4 * se)
        assert ds["noise_sigma"].values[k] == pytest.approx(np.hypot(sigma, LSB / 12**0.5) / SENS, rel=0.15)
    assert ds["noise_sigma"].attrs["units"] == "N"
    _check_force(ds, strikes, offsets=False)
    given = remove_baseline(read_traces(tmp_path / "s.npz", sensitivity=SENS), pre_trigger="100us")
    np.testing.assert_allclose(given["pre_trigger_s"].values, 100e-6)
    np.testing.assert_allclose(given["baseline"].values, np.array(OFFSET) / SENS, atol=5 * sigma / SENS / 14)


def _sines(tmp_path, freqs, fs=2e6, n=4000):
    t = np.arange(n) / fs
    parts = [np.sin(2 * np.pi * f * t) for f in freqs]
    np.savez(tmp_path / "sine.npz", t=t, f=np.sum(parts, axis=0))
    return read_traces(tmp_path / "sine.npz"), parts


def test_low_pass_passes_below_and_stops_above(tmp_path):
    ds, (low, high) = _sines(tmp_path, (20e3, 400e3))
    out = low_pass(ds, "100kHz")
    y = out["force"].values[0]
    mid = slice(1000, 3000)
    assert np.max(np.abs(y[mid] - low[mid])) < 1e-3  # 20 kHz kept, in phase (zero-phase)
    assert np.max(np.abs(y[mid])) == pytest.approx(1.0, abs=1e-3)
    stopped = low_pass(_sines(tmp_path, (400e3,))[0], 100e3)
    assert np.max(np.abs(stopped["force"].values[0][mid])) < 1e-3  # 400 kHz gone (|H|^2 = 1.5e-5)
    assert out.attrs["lowpass_cutoff_Hz"] == 100e3 and out.attrs["lowpass_order"] == 4
    assert any("Butterworth order 4, zero-phase" in n for n in out.attrs["notes"])
    assert np.array_equal(ds["force"].values[0], low + high)  # the input is left alone


def test_low_pass_refreshes_the_noise_sigma(tmp_path, strikes):
    t, _, volts, sigma = strikes
    np.savez(tmp_path / "s.npz", t=t, v=volts)
    ds = remove_baseline(read_traces(tmp_path / "s.npz"))
    filtered = low_pass(ds, "100kHz")  # a tenth of the 1 MHz Nyquist band: white noise sigma / ~3
    ratio = filtered["noise_sigma"].values / ds["noise_sigma"].values
    assert np.all((ratio > 0.2) & (ratio < 0.5))


def test_split_long_record_into_four_strikes(strikes):
    t, forces, volts, sigma = strikes
    dt = 5e-7
    rng = np.random.default_rng(4)
    gaps = (1000, 2300, 1700, 2900, 2500)  # quiet samples before, between and after the strikes
    pieces, true_trigger, start = [], [], 0
    level = 0.3
    for k in range(4):
        quiet = OFFSET[0] + rng.normal(0, sigma, gaps[k])
        wave = SENS * forces[k % 3] + OFFSET[0]
        i = int(np.argmax(wave >= level))  # noiseless crossing
        true_trigger.append((start + gaps[k] + i - 1 + (level - wave[i - 1]) / (wave[i] - wave[i - 1])) * dt)
        pieces += [quiet, wave + rng.normal(0, sigma, N)]
        start += gaps[k] + N
    pieces.append(OFFSET[0] + rng.normal(0, sigma, gaps[4]))
    y = np.concatenate(pieces)
    tt = np.arange(y.size) * dt
    ds = split_strikes((tt, y), level=level, hold_off="1.5ms", pre="100us")
    assert ds.sizes["strike"] == 4
    np.testing.assert_allclose(ds["record_time"].values, true_trigger, atol=2 * dt)
    np.testing.assert_allclose(ds["trigger_time"].values, 100e-6, atol=dt)
    n = ds.sizes["time"]
    assert n == int(np.min(np.diff(np.rint(ds["record_time"].values / dt))))  # shortest spacing (+- 1)
    for k in range(4):
        i0 = int(round(ds["record_time"].values[k] / dt)) - 200
        assert np.max(np.abs(ds["signal"].values[k] - y[i0:i0 + n])) < 1e-12 or \
            np.max(np.abs(ds["signal"].values[k] - y[i0 + 1:i0 + 1 + n])) < 1e-12
    # a record that stops inside the last strike loses it; a given length keeps it
    cut = (tt[:-3000], y[:-3000])
    short = split_strikes(cut, level=level, hold_off="1.5ms", pre="100us")
    assert short.sizes["strike"] == 3 and any("ends after the record: dropped" in n for n in short.attrs["notes"])
    assert split_strikes(cut, level=level, hold_off="1.5ms", pre="100us", length="1ms").sizes["strike"] == 4
    # the reflected wave (0.7 of the incident) re-triggers when the hold-off is shorter than the round trip
    assert split_strikes((tt, y), level=level, hold_off="0.2ms", pre="100us").sizes["strike"] > 4
    # and the split record goes on through the pipeline
    base = remove_baseline(ds)  # the 100 us kept before each trigger, less the wave's foot (~25 us)
    assert np.all(base["pre_trigger_s"].values > 60e-6)
    np.testing.assert_allclose(base["baseline"].values, OFFSET[0], atol=5 * sigma / np.sqrt(120))
    np.testing.assert_allclose(base["noise_sigma"].values, sigma, rtol=0.2)


def test_align_on_trigger_level(tmp_path, strikes):
    t, _, volts, _ = strikes
    np.savez(tmp_path / "s.npz", t=t, v=volts)
    ds = remove_baseline(read_traces(tmp_path / "s.npz", sensitivity=SENS))
    out = align(ds, level=10.0)  # 10 N on the incident wave's rise
    shift = np.rint(out["trigger_shift_s"].values / 5e-7) - np.array(PRE)
    assert np.ptp(shift) <= 1  # the known trigger offsets are undone, to a sample
    assert np.all(np.abs(out["trigger_residual_s"].values) <= 2.5e-7 + 1e-15)
    assert out["time"].values[0] < 0 and np.all(out["trigger_time"].values == 0)
    assert out.sizes["time"] == N - (max(PRE) - min(PRE))
    default = align(ds)  # the file's t = 0
    assert default["time"].values[0] == pytest.approx(T_START)
    assert "baseline" in out and "noise_sigma" in out
    lost = (np.array(PRE) - min(PRE)) * 5e-7  # the strikes with a longer pre-trigger lose its start
    np.testing.assert_allclose(out["pre_trigger_s"].values, ds["pre_trigger_s"].values - lost, atol=6e-7)


# ----------------------------------------------------------------------------------------------- errors


def _file(tmp_path, name, content):
    p = tmp_path / name
    (p.write_bytes if isinstance(content, bytes) else p.write_text)(content)
    return p


ERRORS = {
    "missing": (lambda p: read_traces(p / "nope.csv"), "nope.csv: no such file"),
    "no match": (lambda p: read_traces(p / "strike_*.csv"), "no file matches the pattern"),
    "binary": (lambda p: read_traces(_file(p, "scope.wfm", b"\x01\x00\xa5binary\x00")), "unreadable format"),
    "bad zip": (lambda p: read_traces(_file(p, "x.npz", b"PK\x03\x04garbage")), "unreadable format"),
    "no numbers": (lambda p: read_traces(_file(p, "a.csv", "time,a\nfoo,bar\n")), "no numeric data"),
    "empty": (lambda p: read_traces(_file(p, "e.csv", "# only a comment\n")), "no numeric data"),
    "single column": (lambda p: read_traces(_file(p, "one.csv", "t\n0\n1e-6\n2e-6\n")), "a single column"),
    "ragged": (lambda p: read_traces(_file(p, "r.csv", "0,1,2\n1e-6,1,2\n2e-6,1\n")),
               "ragged columns: line 3 has 2 values, line 1 has 3"),
    "text in data": (lambda p: read_traces(_file(p, "x.csv", "0,1\n1e-6,oops\n2e-6,3\n")), "line 2: cannot read"),
    "non-monotonic": (lambda p: read_traces(_file(p, "m.csv", "0,1\n2e-6,1\n1e-6,1\n3e-6,1\n")),
                      "the time is not strictly increasing (sample 2"),
    "too coarse": (lambda p: read_traces(_file(p, "c.csv", "time_s,v\n0,1\n1e-4,2\n2e-4,3\n")),
                   "sampling too coarse for a solitary wave: every 100.0 µs"),
    "too coarse given": (lambda p: read_traces(_file(p, "c2.csv", "0,1\n1e-4,2\n2e-4,3\n"), time_unit="s"),
                         "sampling too coarse"),
    "two samples": (lambda p: read_traces(_file(p, "s.csv", "0,1\n1e-6,2\n")), "2 sample(s) per strike"),
    "non-uniform": (lambda p: read_traces(_file(p, "u.csv", "0,1\n1e-6,1\n5e-6,1\n6e-6,1\n")),
                    "not uniformly sampled"),
    "tdms channel": (lambda p: read_traces(_write_tdms(p / "d.tdms", np.arange(10) * 1e-6, np.ones((2, 10))),
                                           channel="Strike 9/Sensor"),
                     "channel 'Strike 9/Sensor' is not in the TDMS file; available: Strike 1/Sensor, "
                     "Strike 2/Sensor"),
    "npz no data": (lambda p: read_traces(_npz(p, t=np.arange(5) * 1e-6, a=np.ones(5), b=np.ones(5))),
                    "no data array (force, f, signal or v); its arrays: t, a, b"),
    "npz channel": (lambda p: read_traces(_npz(p, t=np.arange(5) * 1e-6, v=np.ones(5)), channel="w"),
                    "channel 'w' is not in the file; its arrays: t, v"),
    "channel on text": (lambda p: read_traces(_file(p, "a.csv", "0,1\n1e-6,2\n2e-6,3\n"), channel="x"),
                        "channel= selects"),
    "sensitivity unit": (lambda p: read_traces(_file(p, "a.csv", "0,1\n1e-6,2\n2e-6,3\n"), sensitivity="22.5mV"),
                         "sensitivity:"),
    "sensitivity of forces": (lambda p: read_traces(_file(p, "a.csv", "0,1\n1e-6,2\n2e-6,3\n"), units="N",
                                                    sensitivity=0.02), "the record is a force"),
    "units": (lambda p: read_traces(_file(p, "a.csv", "0,1\n1e-6,2\n2e-6,3\n"), units="Pa"),
              "units: expected a force or voltage unit"),
    "time unit": (lambda p: read_traces(_file(p, "a.csv", "0,1\n1e-6,2\n2e-6,3\n"), time_unit="min"),
                  "time_unit: expected one of s, ms, us, ns"),
}


def _npz(p, **arrays):
    np.savez(p / "x.npz", **arrays)
    return p / "x.npz"


@pytest.mark.parametrize("case", ERRORS)
def test_read_errors(tmp_path, case):
    call, message = ERRORS[case]
    with pytest.raises(InputError) as info:
        call(tmp_path)
    text = str(info.value)
    assert message in text and "\n" not in text


def test_preprocess_errors(tmp_path):
    ds, _ = _sines(tmp_path, (20e3,))
    with pytest.raises(InputError, match="cutoff: 1.200 MHz is at or above the Nyquist frequency 1.000 MHz of the "
                                         "2.000 MHz sampling"):
        low_pass(ds, "1.2MHz")
    with pytest.raises(InputError, match="cutoff: expected a positive frequency"):
        low_pass(ds, 0)
    with pytest.raises(InputError, match=r"f\[0\] has 0 pre-trigger sample"):
        remove_baseline(ds)  # a sine has no quiet start
    with pytest.raises(InputError, match="the record never crosses 5"):
        split_strikes((ds.time.values, ds.force.values[0]), level=5.0, hold_off="1ms")
    with pytest.raises(InputError, match=r"f\[0\]'s trigger at 1.000 s is outside its record"):
        align(ds, trigger=1.0)
    with pytest.raises(InputError, match="expected one long record, got 2 strikes"):
        split_strikes(xr.concat([ds, ds], "strike"), level=0.5, hold_off="1ms")
