"""The compiled detection rules (granwave.metrics.rules) and batch metrics (granwave.metrics.measure)
against independent implementations: SciPy's find_peaks / peak_prominences, a plain NumPy/SciPy
version of the wave detection and of the wall-contact rule written here, and check_run.

Both sides do the same floating-point operations in the same order, so the peak indices and
prominences are compared exactly and the refined times and peaks to rtol 1e-13 (a few ulps: room for
a harmless reordering of one sum, far below anything physical). The energy balance is a sum of six
energies: NumPy sums them pairwise, the kernel in sequence, so it may differ in the last bits
(rel 1e-9).
"""

from __future__ import annotations

import inspect
import math
import re
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import find_peaks, peak_prominences

import granwave as gw
from granwave import analysis as A
from granwave.config import build_run
from granwave.metrics import SCALAR_METRICS
from granwave.metrics import measure as M
from granwave.metrics import rules as R
from granwave.solver.batch import run_batch
from granwave.solver.simulate import SimulationError, check_run, prepare_run, simulate
from granwave.solver.timestep import max_omega_dt

#: find_pulses status -> the message analysis.find_pulses raises
STATUS_MESSAGE = R.STATUS_TEXT


def _peaks_equal_scipy(x) -> None:
    x = np.asarray(x, dtype=np.float64)
    want, _ = find_peaks(x)
    got = R.local_maxima(x)
    np.testing.assert_array_equal(got, want)
    if want.size:
        prom = np.array([R.prominence(x, int(p)) for p in want])
        np.testing.assert_array_equal(prom, peak_prominences(x, want)[0])


# ---------------------------------------------------------------------------------------------
# local maxima and prominence against scipy.signal

levels = st.integers(-3, 3)
signals = st.one_of(
    # few levels: ties, plateaus (also at the edges), flat signals
    st.lists(levels, max_size=80).map(lambda v: np.array(v, dtype=np.float64)),
    # runs of equal values: long plateaus and plateau peaks
    st.lists(st.tuples(levels, st.integers(1, 6)), max_size=20).map(
        lambda r: np.repeat([float(a) for a, _ in r], [n for _, n in r])),
    # quantised random walks: plateaus on slopes, shoulders
    st.lists(st.integers(-2, 2), max_size=80).map(lambda s: np.cumsum(np.array(s, dtype=np.float64))),
    # any finite floats
    st.lists(st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False), max_size=80).map(
        lambda v: np.array(v, dtype=np.float64)),
)


@settings(max_examples=400, deadline=None)
@given(signals)
def test_local_maxima_and_prominence_equal_scipy(x):
    _peaks_equal_scipy(x)


def test_local_maxima_and_prominence_on_seeded_plateau_signals():
    rng = np.random.default_rng(20110406)
    for _ in range(3000):
        n = int(rng.integers(0, 120))
        kind = rng.integers(0, 4)
        if kind == 0:  # rounded random walk
            x = np.round(np.cumsum(rng.normal(size=n)) * rng.uniform(0.2, 2))
        elif kind == 1:  # noise with constant segments pasted in
            x = rng.normal(size=n)
            for _ in range(int(rng.integers(0, 4))):
                a = int(rng.integers(0, max(n, 1)))
                x[a:a + int(rng.integers(1, 10))] = rng.normal()
        elif kind == 2:  # smooth pulses quantised to a few levels (plateau tops and shoulders)
            t = np.linspace(0, 1, n)
            x = np.round(4 * np.sin(rng.uniform(2, 30) * t) * np.exp(-rng.uniform(0, 3) * t))
        else:  # edge peaks: the largest values at the ends
            x = rng.integers(0, 4, size=n).astype(float)
            if n:
                x[0] = x[-1] = 5.0
        _peaks_equal_scipy(x)


@pytest.mark.parametrize(("x", "peaks"), [
    ([0, 1, 1, 0], [1]),          # a plateau of two: its left middle, as SciPy
    ([0, 1, 1, 1, 0], [2]),
    ([0, 2, 1, 1, 3, 0], [1, 4]),
    ([0, 1, 1], []),              # plateau at the edge is no peak
    ([3, 1, 2, 0], [2]),          # edge maximum is no peak
    ([1, 1, 1, 1], []),
    ([], []), ([1.0], []), ([0, 1], []),
])
def test_plateaus_and_edges(x, peaks):
    x = np.array(x, dtype=np.float64)
    np.testing.assert_array_equal(R.local_maxima(x), peaks)
    _peaks_equal_scipy(x)


# ---------------------------------------------------------------------------------------------
# find_pulses and the wall contact against independent NumPy / SciPy versions of the rules


def _measure_pulses(t, f, threshold=A.DEFAULT_THRESHOLD, min_separation=A.DEFAULT_MIN_SEPARATION,
                    min_dynamic=0.0, travel_ratio=0.0):
    out = np.zeros(6)
    status = R.find_pulses(t, np.ascontiguousarray(f, dtype=np.float64), threshold, min_separation,
                           0.0, min_dynamic, travel_ratio, out)
    return int(status), out


def _refine(t, f, i):
    """The parabola through a sampled maximum and its neighbours (rule 3)."""
    if 0 < i < len(f) - 1:
        y0, y1, y2 = f[i - 1], f[i], f[i + 1]
        den = y0 - 2 * y1 + y2
        if den < 0:
            x = 0.5 * (y0 - y2) / den
            return [t[i] + x * (t[i + 1] - t[i]), y1 - 0.25 * (y0 - y2) * x]
    return [t[i], f[i]]


def _scipy_pulses(t, f, threshold=A.DEFAULT_THRESHOLD, min_separation=A.DEFAULT_MIN_SEPARATION,
                  min_dynamic=0.0, travel_ratio=0.0):
    """The detection rules written with scipy.signal.find_peaks: (status, pulses)."""
    nan2 = [math.nan, math.nan]
    if not np.all(np.isfinite(f)):
        return R.NON_FINITE, None
    fmax = float(f.max())
    if fmax <= 0:
        return R.NO_PULSE, None
    if fmax - f[0] <= max(min_dynamic, R.MIN_DYNAMIC_FRACTION * abs(f[0])):
        return R.NO_WAVE, None
    peaks, _ = find_peaks(f)
    peaks = [p for p in peaks if f[p] - f[0] >= 0.5 * (fmax - f[0])]  # half the dynamic maximum
    if not len(peaks):
        return R.NOT_PEAKED, None
    inc = _refine(t, f, int(peaks[0]))
    cand, _ = find_peaks(f, prominence=threshold * inc[1])
    later = [int(i) for i in cand if t[i] >= inc[0] + max(min_separation, travel_ratio * inc[0])]
    psw = _refine(t, f, later[0]) if later else nan2
    ssw = _refine(t, f, later[1]) if len(later) > 1 else nan2
    return R.OK, np.array([*inc, *psw, *ssw])


def _assert_same_pulses(t, f, **kw) -> np.ndarray:
    """rules.find_pulses == the SciPy version, errors included (and analysis raises the status's
    message); returns the pulses (or None)."""
    status, out = _measure_pulses(t, f, **kw)
    want_status, want = _scipy_pulses(t, f, **kw)
    assert status == want_status
    if want is None:
        assert np.all(np.isnan(out))
        with pytest.raises(ValueError) as e:
            A.find_pulses(t, f, **kw)
        assert str(e.value) == STATUS_MESSAGE[status]
        return None
    assert status == R.OK
    np.testing.assert_array_equal(np.isnan(out), np.isnan(want))
    np.testing.assert_allclose(out, want, rtol=1e-13, atol=0)
    return out


RUNS = {
    # (wall, striker velocity [m/s], method): stiff, soft and intermediate walls (PSW only, PSW and
    # SSW), slow and fast impacts, both kernels
    "steel": ("steel_440c", None, "rk4"),
    "steel_fast": ("steel_440c", 0.8, "verlet"),
    "ptfe": ("ptfe", None, "rk4"),
    "ptfe_slow": ("ptfe", 0.2, "rk4"),
    "brass": ("brass", 0.3, "rk4"),
    "aluminum": ("aluminum_6061", None, "verlet"),
    "nylon": ("nylon", 0.6, "rk4"),
}


@pytest.fixture(scope="module")
def histories():
    out = {}
    for name, (wall, v, method) in RUNS.items():
        striker = gw.Striker() if v is None else gw.Striker(velocity=v)
        out[name] = simulate(medium=gw.Wall(wall), striker=striker, sensors=(3, 7, 16),
                             record="sensors", method=method)
    return out


def test_find_pulses_equals_analysis_on_simulated_sensor_forces(histories):
    seen = {"psw": 0, "ssw": 0, "no_ssw": 0}
    for name, ds in histories.items():
        t = ds.time.values
        for s in ds.sensor.values:
            f = ds.sensor_force.sel(sensor=s).values
            for kw in ({}, {"threshold": 0.02}, {"threshold": 0.3},
                       {"min_separation": 1e-4}, {"threshold": 0.01, "min_separation": 5e-6}):
                out = _assert_same_pulses(t, f, **kw)
                assert out is not None, (name, s, kw)
                seen["psw"] += not np.isnan(out[R.PSW_TIME])
                seen["ssw" if not np.isnan(out[R.SSW_TIME]) else "no_ssw"] += 1
    # the histories exercise every branch: a PSW, an SSW, no SSW
    assert min(seen.values()) > 5, seen


def test_find_pulses_equals_analysis_on_sums_of_gaussian_pulses():
    rng = np.random.default_rng(83)
    statuses = set()
    for _ in range(400):
        n = int(rng.integers(3, 800))
        dt = rng.choice([1e-7, 5e-7, 1e-6])
        t = np.arange(n) * dt
        f = np.zeros(n)
        for _ in range(int(rng.integers(1, 6))):
            amp = rng.choice([-1, 1]) * rng.uniform(0.05, 50)
            width = rng.uniform(1, 60) * dt
            f += amp * np.exp(-(((t - rng.uniform(-0.1, 1.1) * t[-1]) / width) ** 2))
        f += rng.choice([0, 1e-3, 1e-1]) * rng.normal(size=n)
        if rng.random() < 0.3:  # quantised, as a digitiser would: plateau peaks
            f = np.round(f * 4) / 4
        kw = {"threshold": rng.choice([0.01, 0.05, 0.2]),
              "min_separation": rng.choice([0.0, 5 * dt, 50 * dt])}
        status, _ = _measure_pulses(t, f, **kw)
        statuses.add(status)
        _assert_same_pulses(t, f, **kw)
    assert {R.OK, R.NO_PULSE, R.NOT_PEAKED} <= statuses  # every outcome was met


@settings(max_examples=300, deadline=None)
@given(st.lists(st.integers(0, 8), min_size=3, max_size=60), st.sampled_from([0.125, 0.25, 0.5]),
       st.sampled_from([0.0, 2e-6, 5e-6]))
def test_find_pulses_equals_analysis_at_the_threshold(v, threshold, min_separation):
    """Integer signals and thresholds of 1/8, 1/4, 1/2: prominences equal to threshold * peak and
    peak times equal to incident time + min_separation happen often; both sides keep them (>=)."""
    f = np.array(v, dtype=np.float64)
    t = np.arange(f.size) * 1e-6
    _assert_same_pulses(t, f, threshold=threshold, min_separation=min_separation)


@pytest.mark.parametrize(("f", "psw"), [
    ([0, 8, 0, 2, 0], 2.0),    # prominence 2 = 0.25 * 8: a PSW
    ([0, 8, 0, 1.5, 0], None),  # 1.5 < 2: none
    ([1, 8, 1, 3, 1, 0], 3.0),  # prominence 3 - 1 = 2 again
])
def test_reflected_wave_exactly_at_the_threshold(f, psw):
    f = np.array(f, dtype=np.float64)
    t = np.arange(f.size) * 1e-6
    out = _assert_same_pulses(t, f, threshold=0.25, min_separation=1e-6)
    assert out[R.INC_PEAK] == 8.0
    assert (np.isnan(out[R.PSW_PEAK]) if psw is None else out[R.PSW_PEAK] == psw)


@pytest.mark.parametrize(("f", "status"), [
    (np.full(50, np.nan), R.NON_FINITE),
    (np.where(np.arange(50) == 20, np.nan, np.sin(np.arange(50) / 5.0)), R.NON_FINITE),
    (np.where(np.arange(50) == 49, np.inf, np.sin(np.arange(50) / 5.0)), R.NON_FINITE),
    (np.zeros(50), R.NO_PULSE),
    (-1.0 - np.sin(np.arange(50) / 5.0) ** 2, R.NO_PULSE),
    (np.linspace(0, 10, 50), R.NOT_PEAKED),                                  # still rising
    (np.linspace(0, 10, 50) + 2 * np.exp(-((np.arange(50) - 5.0) / 2) ** 2), R.NOT_PEAKED),  # small bump
    # a static preload with a ripple far below it: no solitary wave (the wave has not arrived)
    (0.24 + 1e-9 * np.sin(np.arange(50) / 3.0), R.NO_WAVE),
])
def test_status_codes_are_the_errors_of_analysis(f, status):
    t = np.arange(f.size) * 1e-6
    got, out = _measure_pulses(t, f)
    assert got == status
    assert np.all(np.isnan(out))
    with pytest.raises(ValueError) as e:
        A.find_pulses(t, f)
    assert str(e.value) == STATUS_MESSAGE[status]


def test_a_wave_below_what_gravity_makes_is_no_wave():
    t = np.arange(50) * 1e-6
    f = 0.24 + 0.2 * np.exp(-((np.arange(50) - 20.0) / 4) ** 2)
    assert _measure_pulses(t, f)[0] == R.OK
    assert _measure_pulses(t, f, min_dynamic=0.24)[0] == R.NO_WAVE
    assert _scipy_pulses(t, f, min_dynamic=0.24)[0] == R.NO_WAVE
    # and a reflection cannot come before the incident wave's own travel time allows
    t = np.arange(50) * 1e-5
    g = f + 0.1 * np.exp(-((np.arange(50) - 30.0) / 2) ** 2)  # incident at 200 us, a bump at 300
    assert _measure_pulses(t, g)[1][R.PSW_TIME] == pytest.approx(3e-4, rel=1e-3)
    assert np.isnan(_measure_pulses(t, g, travel_ratio=0.6)[1][R.PSW_TIME])  # not before 320 us
    assert _measure_pulses(t, g, travel_ratio=0.4)[1][R.PSW_TIME] == pytest.approx(3e-4, rel=1e-3)


def _reference_interval(t, f, static, level):
    """Rule 4 written plainly: first crossing up, then the first crossing down or the bottom of the
    first valley followed by a rise of more than VALLEY_RISE of the peak (the next collision)."""
    d = np.asarray(f, dtype=float) - static
    peak = d.max()
    if not peak > 0:
        return (math.nan, math.nan)
    thr = level * peak
    rise = R.VALLEY_RISE * peak
    above = np.flatnonzero(d > thr)
    i0 = int(above[0])

    def cross(a, b):
        ya, yb = d[a] - thr, d[b] - thr
        return t[a] + (t[b] - t[a]) * ya / (ya - yb) if ya != yb else t[a]

    start = cross(i0 - 1, i0) if i0 > 0 else t[0]
    top, bottom, k_bottom = d[i0], math.inf, -1
    for i in range(i0 + 1, len(d)):
        if d[i] <= thr:
            return (start, cross(i - 1, i))
        if bottom < math.inf and d[i] - bottom > rise and top - bottom > rise:
            return (start, t[k_bottom])
        if d[i] >= top:
            top, bottom = d[i], math.inf
        elif d[i] < bottom:
            bottom, k_bottom = d[i], i
    return (start, math.nan)  # the record ends inside the pulse: no end


def _assert_same_interval(t, f, static, level):
    out = np.zeros(2)
    R.first_pulse(t, np.ascontiguousarray(f), float(static), float(level), out)
    np.testing.assert_allclose(out, _reference_interval(t, f, static, level), rtol=1e-13, atol=0)
    np.testing.assert_allclose(out, A.contact_interval(t, f, static, level), rtol=0, atol=0)


@pytest.mark.parametrize(("f", "level", "interval"), [
    ([0, 1, 2, 4, 2, 1, 0], 0.25, (1.0, 5.0)),  # samples exactly at the level end the pulse
    ([0, 1, 2, 4, 2, 1, 0], 0.2, (0.8, 5.2)),
    ([1, 1, 4, 1, 1], 0.25, (1.0, 3.0)),        # flat at the level on both sides
    ([4, 2, 0], 0.5, (0.0, 1.0)),               # the pulse starts with the record
    ([0, 2, 4], 0.5, (1.0, math.nan)),          # and ends with it: no end
    ([0, 4, 8, 5, 4, 5, 1, 0], 0.25, (0.5, 4.0)),  # a second collision from a valley above the
    ([0, 4, 8, 5, 4, 4.05, 1, 0], 0.25, (0.5, 5 + 2.05 / 3.05)),  # level ends the first; a ripple
    # (a rise below VALLEY_RISE of the peak) does not
])
def test_contact_interval_at_the_level(f, level, interval):
    t = np.arange(len(f), dtype=np.float64)
    f = np.array(f, dtype=np.float64)
    _assert_same_interval(t, f, 0.0, level)
    assert A.contact_interval(t, f, 0.0, level) == pytest.approx(interval, abs=1e-12, nan_ok=True)


def test_contact_interval_equals_analysis_on_simulated_medium_forces(histories):
    extra = {
        "no_gravity": simulate(medium=gw.Wall("ptfe"), gravity=False, record="sensors", method="rk4"),
        "precompressed": simulate(medium=gw.Wall("brass"), precompression=2.0, record="sensors",
                                  method="rk4"),
        "touching": simulate(medium=gw.Wall("steel_440c"), initial="touching", record="sensors",
                             method="rk4", t_end=3e-4),  # the record ends inside the contact
    }
    for ds in [*histories.values(), *extra.values()]:
        t, f = ds.time.values, ds.medium_force.values
        static = ds.attrs["static_medium_load_N"]
        for level in (0.01, 0.05, 0.3, 0.9):
            _assert_same_interval(t, f, static, level)
        _assert_same_interval(t, f, 0.0, 0.05)
        _assert_same_interval(t, f, float(f.max()) * 2, 0.05)  # no dynamic pulse at all


def test_contact_interval_equals_analysis_on_synthetic_pulses():
    rng = np.random.default_rng(5)
    for _ in range(300):
        n = int(rng.integers(2, 300))
        t = np.sort(rng.uniform(0, 1e-3, n)) if rng.random() < 0.3 else np.arange(n) * 1e-6
        f = rng.uniform(0, 1) + np.exp(-((np.arange(n) - rng.uniform(-20, n + 20)) / rng.uniform(1, 40)) ** 2)
        if rng.random() < 0.3:
            f = np.round(f * 8) / 8  # flat tops and flat crossings (ya == yb)
        _assert_same_interval(t, f, rng.uniform(0, 1), rng.choice([0.05, 0.5]))


# ---------------------------------------------------------------------------------------------
# measure(): the numbers of check_run


def _call_by_name(kernel, **values):
    """Call a Numba function with its arguments looked up by parameter name (tests/test_reference.py)."""
    names = inspect.signature(kernel.py_func).parameters
    missing = [n for n in names if n not in values]
    assert not missing, f"{kernel.py_func.__name__}: unknown parameters {missing}"
    return kernel(*(values[n] for n in names))


def _measure_run(prep, f=None):
    res = gw.RK4.integrate(prep)
    u, f_k, top, e_steps, stats, overlap = (res.u, res.f, res.top, res.energies_steps, res.stats,
                                            res.max_overlap)
    f = f_k if f is None else f
    s = prep.sensors[0]
    cols = list(prep.rec_links)
    asm = prep.asm
    x, sf = _call_by_name(
        M.measure, t=prep.t_out, f=f, top=top, u=u, e_steps=e_steps, max_overlap=overlap,
        detection=M.Detection(
            col_a=cols.index(s), col_b=cols.index(s + 1),
            first_bead_col=int(np.searchsorted(prep.rec_bodies, 1)), static_load=asm.static_load,
            threshold=A.DEFAULT_THRESHOLD, min_separation=A.DEFAULT_MIN_SEPARATION,
            min_dynamic=prep.min_dynamic_force(s), travel_ratio=prep.travel_ratio(s),
            level=A.DEFAULT_CONTACT_LEVEL),
        checks=M.Checks(mass=asm.mass, lk=asm.lk, tk=asm.tk, has_wall=True, radii=asm.radii,
                        impact_energy=0.5 * asm.mass[0] * asm.impact_velocity**2, dt=prep.dt))
    return x, sf, (f_k, top, e_steps, stats, overlap)


TAPERED = gw.Chain(("steel_440c",) * 12, tuple(np.linspace(4.76e-3, 2.5e-3, 12)))


@pytest.mark.parametrize("kw", [
    {},
    {"medium": gw.Wall("ptfe"), "striker": gw.Striker(velocity=0.3), "t_end": 1.2e-3},
    {"chain": TAPERED, "medium": gw.Wall("brass"), "sensors": (5,), "t_end": 8e-4},
], ids=["paper", "ptfe", "tapered"])
def test_measure_scalars_equal_check_run_and_analysis(kw):
    kw = {"t_end": 8e-4, **kw, "record": "sensors", "method": "rk4"}
    prep = prepare_run(**kw)
    x, sf, (f, top, e_steps, stats, overlap) = _measure_run(prep)
    ds = simulate(**kw)
    check = check_run(prep, stats, overlap, f, e_steps)
    assert x[M.STATUS] == M.OK and x[M.FINITE] == 1.0
    np.testing.assert_array_equal(sf, ds.sensor_force.isel(sensor=0).values)
    assert x[M.ENERGY_BALANCE] == pytest.approx(check.energy_balance_error, rel=1e-9)
    assert x[M.ENERGY_BALANCE] == pytest.approx(ds.attrs["energy_balance_error"], rel=1e-9)
    assert x[M.OMEGA_DT] == pytest.approx(max_omega_dt(prep.asm, overlap, prep.dt)[0], rel=1e-12)
    # with the step control (the automatic step) the run reports the kernel's own omega * h
    assert prep.step_control > 0 and ds.attrs["max_omega_dt"] == stats.max_omega_h
    # overlap / the smaller radius of the two bodies (the wall counts as infinite), as check_run
    radii = prep.asm.radii
    r_min = np.minimum(radii, np.append(radii[1:], np.inf))
    assert x[M.OVERLAP_RATIO] == pytest.approx(np.max(overlap[1:] / r_min), rel=1e-12)
    s = prep.sensors[0]
    _, want = _scipy_pulses(ds.time.values, ds.sensor_force.isel(sensor=0).values,
                            min_dynamic=prep.min_dynamic_force(s),
                            travel_ratio=prep.travel_ratio(s))
    np.testing.assert_allclose(x[:6], want, rtol=1e-13, atol=0)
    start, end = _reference_interval(ds.time.values, ds.medium_force.values,
                                     ds.attrs["static_medium_load_N"], A.DEFAULT_CONTACT_LEVEL)
    assert (x[M.CONTACT_START], x[M.CONTACT_END]) == pytest.approx((start, end), rel=1e-13)
    u = ds.displacement.sel(bead=ds.bead > 0).values
    assert x[M.MAX_BEAD_DISP] == pytest.approx(float((u - u[0]).max()), rel=1e-13)
    assert x[M.MAX_BEAD_REBOUND] == pytest.approx(float((u[0] - u).max()), rel=1e-13)
    assert x[M.MAX_LAST_BEAD_DISP] == pytest.approx(float((u[:, -1] - u[0, -1]).max()), rel=1e-13)
    assert x[M.MAX_MEDIUM_DISP] == 0.0  # a wall


def test_measure_flags_non_finite_forces():
    prep = prepare_run(t_end=8e-4, record="sensors", method="rk4")
    f = gw.RK4.integrate(prep).f.copy()
    f[100, :] = np.nan
    x, _, _ = _measure_run(prep, f)
    assert x[M.FINITE] == 0.0 and x[M.STATUS] == R.NON_FINITE
    assert np.all(np.isnan(x[:6]))


# ---------------------------------------------------------------------------------------------
# run_batch with method rk4 against summary(simulate(...))

T = 0.8e-3
BATCH_OPTIONS = [
    {"t_end": T},
    {"t_end": 1.2e-3, "wall": "ptfe", "velocity": 0.3},  # SSW present
    {"t_end": T, "wall": "brass", "sensor": [5, 7], "accuracy": 1e-6},
    {"t_end": T, "beads": 10, "sensor": [3], "no_damping": True, "gravity": False},
    {"t_end": T, "wall": "ptfe", "clip": False, "precompression": 2.0, "initial": "touching"},
    {"t_end": T, "wall_modulus": 20e9, "velocity": 0.6, "dt": 1e-6, "output_interval": 1e-6},
]


@pytest.mark.parametrize("options", BATCH_OPTIONS)
def test_batch_rk4_metrics_equal_summary_of_simulate(options):
    run = build_run({**options, "method": "rk4"})
    ds = simulate(run, record="sensors")
    assert ds.attrs["method"] == "rk4"
    want = A.summary(ds)
    (got,) = run_batch([run], histories=("sensor_force", "medium_force"))
    assert got.error is None and got.warnings == []
    assert set(got.metrics) == set(SCALAR_METRICS)
    for k in SCALAR_METRICS:
        if want.get(k) is None:  # (absent, or not a metric of a chain: the restitution)
            assert got.metrics[k] is None, k
        else:
            rel = 1e-9 if k == "energy_balance_error" else 1e-12
            assert got.metrics[k] == pytest.approx(want[k], rel=rel, abs=0), k
    np.testing.assert_array_equal(got.histories["sensor_force"], ds.sensor_force.isel(sensor=0).values)
    np.testing.assert_array_equal(got.histories["medium_force"], ds.medium_force.values)
    np.testing.assert_array_equal(got.t, ds.time.values)


def test_batch_rk4_other_sensor_and_threads():
    run = build_run({"t_end": T, "method": "rk4", "sensor": [3, 7]})
    ds = simulate(run, record="sensors")
    (got,) = run_batch([run], sensor=7)
    assert got.metrics["psw_tof_s"] == pytest.approx(A.summary(ds, sensor=7)["psw_tof_s"], rel=1e-12)
    assert got.metrics["psw_tof_s"] != run_batch([run])[0].metrics["psw_tof_s"]  # sensor 3 by default
    verlet = build_run({"t_end": T, "sensor": [3, 7], "method": "verlet"})
    assert run_batch([run], sensor=5)[0].error == run_batch([verlet], sensor=5)[0].error \
        == "ValueError: sensor 5 was not recorded; recorded sensors: [3, 7]"
    runs = [build_run({"t_end": T, "velocity": v, "method": "rk4"}) for v in (0.2, 0.3, 0.4, 0.5)]
    a = run_batch(runs, threads=1)
    b = run_batch(runs, threads=2)
    assert [r.metrics for r in a] == [r.metrics for r in b]
    # mixed batches keep their order
    mixed = run_batch([runs[0], build_run({"t_end": T, "velocity": 0.2, "method": "verlet"})])
    assert mixed[0].metrics == a[0].metrics and mixed[1].metrics["dt_s"] != a[0].metrics["dt_s"]


def test_chunked_batches_of_two_shapes_keep_order_and_equal_one_by_one():
    """More runs than a chunk holds, two shapes (other sensors: other recorded links) interleaved,
    a failing point among them: on two kernel threads every result is the one a batch of that run
    alone gives, in the order asked."""
    T2 = 3e-4
    runs = []
    for k in range(19):
        opts = {"t_end": T2, "velocity": 0.2 + 0.02 * k, "method": "rk4"}
        if k % 3 == 0:
            opts["sensor"] = [5]
        runs.append(build_run(opts))
    runs[10] = ValueError("bad combination")
    got = run_batch(runs, threads=2)
    assert len(got) == len(runs)
    assert got[10].error == "ValueError: bad combination"
    for k in (0, 1, 3, 9, 17, 18):  # both shapes, first and last chunks
        (alone,) = run_batch([runs[k]], threads=1)
        assert got[k].metrics == alone.metrics and got[k].metrics is not None
    assert got[0].metrics["incident_time_s"] < got[1].metrics["incident_time_s"]  # sensor 5 vs 7


@pytest.mark.parametrize("options", [
    {"t_end": T, "dt": 8e-6},                                     # omega*dt and energy warnings
    {"t_end": T, "wall": "ptfe", "velocity": 3.0},               # beyond the Hertz range
])
def test_batch_rk4_warnings_equal_simulate(options):
    run = build_run({**options, "method": "rk4"})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", gw.UnderResolvedWarning)
        ds = simulate(run, record="sensors")
    messages = [str(w.message) for w in caught if issubclass(w.category, gw.UnderResolvedWarning)]
    assert messages
    (got,) = run_batch([run])
    assert got.error is None and got.warnings == messages
    assert got.metrics["psw_tof_s"] == pytest.approx(A.summary(ds)["psw_tof_s"], rel=1e-12)


def test_batch_rk4_failures_carry_the_message_of_simulate():
    run = build_run({"t_end": T, "dt": 2e-5, "method": "rk4"})
    with pytest.raises(SimulationError) as e:
        simulate(run, record="sensors")
    good = build_run({"t_end": T, "method": "rk4"})
    got = run_batch([run, good, ValueError("bad combination")])
    assert got[0].metrics is None and got[0].error == f"SimulationError: {e.value}"
    assert got[1].error is None and got[1].metrics is not None
    assert got[2].error == "ValueError: bad combination"
    # runs too short for the wave metrics: the errors analysis raises (no gravity: the sensor force
    # is exactly 0 before the wave arrives at 1e-4 s, still rising at 2e-4 s)
    for t_end, message in ((1e-4, R.STATUS_TEXT[R.NO_PULSE]), (2e-4, R.STATUS_TEXT[R.NOT_PEAKED])):
        short = build_run({"t_end": t_end, "method": "rk4", "sensor": [16], "gravity": False})
        ds = simulate(short, record="sensors")
        with pytest.raises(ValueError, match=re.escape(message)):
            A.summary(ds)
        assert run_batch([short])[0].error == f"ValueError: {message}"


def test_batch_single_ball_gives_its_restitution():
    """A 0-bead point of a batch (the Appendix's single-ball test, as a sweep over its speed would
    have it) gives the restitution and contact metrics of summary(simulate()), whatever the
    method, next to chain points (it once raised IndexError for the whole batch, then failed)."""
    for method in ("verlet", "rk4"):
        run = build_run({"t_end": 2e-3, "beads": 0, "method": method})
        want = A.summary(simulate(run))
        got = run_batch([run, build_run({"t_end": T, "method": method})])
        assert got[0].error is None and got[1].error is None
        assert got[0].metrics["restitution"] == pytest.approx(want["restitution"], rel=1e-12)
        assert got[0].metrics["restitution"] == pytest.approx(0.8195, abs=2e-4)
        assert got[0].metrics["wall_contact_time_s"] == want["wall_contact_time_s"]
        assert got[0].metrics["psw_tof_s"] is None and got[1].metrics["restitution"] is None


def test_kernel_threads_work_in_a_forked_child():
    """The kernel threads are a process-wide pool; a child forked after the parent used them
    (multiprocessing's default start on Linux) gets a fresh pool instead of a dead one (found by
    review: the child hung)."""
    import multiprocessing as mp

    if "fork" not in mp.get_all_start_methods():
        pytest.skip("no fork on this platform")
    runs = [build_run({"t_end": 3e-4, "velocity": 0.2 + 0.01 * k, "method": "rk4"}) for k in range(20)]
    want = [r.metrics for r in run_batch(runs, threads=2)]  # creates the pool here
    ctx = mp.get_context("fork")
    with ctx.Pool(1) as pool:
        got = pool.apply_async(_metrics_on_two_threads, (runs,)).get(timeout=60)
    assert got == want


def _metrics_on_two_threads(runs):
    return [r.metrics for r in run_batch(runs, threads=2)]
