"""Wave features of measured strikes, with their uncertainties (the detection rules of
:mod:`granwave.metrics.rules`, plus a noise floor).

A reflected peak of a measured trace must stand out of the noise: its prominence must be at least
max(``threshold`` x the incident peak, ``k_sigma`` x the noise sigma of the pre-trigger), and its
height ``k_sigma`` sigma above the baseline; the incident wave must rise ``k_sigma`` sigma above
the baseline. Each detected peak is refined by least-squares polynomials over its top
(:func:`refine_peak`: a cubic for its time, a quartic for its height), whose covariance, from the
noise sigma, gives the standard errors of its time and height (white noise assumed; after a
low-pass filter the samples are correlated and the errors are lower bounds). A strike whose
incident wave or PSW cannot be found is reported with the reason, never dropped silently. Times
are relative (a trigger offset does not matter) and the ratio is calibration-free (an unknown
sensor sensitivity does not matter either).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from granwave.core.errors import InputError
from granwave.core.lazy import lazy_module
from granwave.metrics.rules import DEFAULT_MIN_SEPARATION, DEFAULT_THRESHOLD
from granwave.metrics.waves import NoWaveError, Pulse, find_waves
from granwave.model.sensors import SIGNED_KINDS, check_kind
from granwave.signals import remove_baseline

xr = lazy_module("xarray")  # (lazy: xarray with pandas costs ~0.4 s at import; a fit may build no Dataset)

#: the noise floor of a reflected peak's prominence, in noise sigmas
DEFAULT_K_SIGMA = 5.0
#: the features of a strike (their standard errors carry the suffix _err): metric names
#: (:data:`granwave.metrics.METRICS`); older names read as aliases (:data:`granwave.vocabulary.FEATURE_ALIASES`)
FEATURES = ("incident_time_s", "incident_peak_N", "psw_tof_s", "psw_ratio", "ssw_tof_s",
            "ssw_ratio")


#: a peak of a noisy trace is refined over at least this many samples
MIN_TOP_SAMPLES = 5
#: a detected noise maximum climbs to its hill's top through windows of this half-width [s]
CLIMB_WINDOW_S = 2e-6


def hill(t: np.ndarray, f: np.ndarray, time: float, sigma: float) -> tuple[int, int, int]:
    """(top, first, last) sample of the hill of a detected peak of a noisy trace: a noise maximum
    on its flank climbs to its top (through windows of ``CLIMB_WINDOW_S``), and the hill extends
    down to half its height or to the valley where the next pulse begins (a rise of 6 sigma)."""
    i = int(np.argmin(np.abs(t - time)))
    dt = float(np.median(np.diff(t)))
    m = max(2, int(round(CLIMB_WINDOW_S / dt)))
    while True:
        lo, hi = max(i - m, 0), min(i + m, len(f) - 1)
        j = lo + int(np.argmax(f[lo : hi + 1]))
        if j == i:
            break
        i = j
    rise = 6.0 * sigma
    a, low = i, f[i]
    while a > 0 and f[a - 1] > 0.5 * f[i] and f[a - 1] <= low + rise:
        a -= 1
        low = min(low, f[a])
    b, low = i, f[i]
    while b < len(f) - 1 and f[b + 1] > 0.5 * f[i] and f[b + 1] <= low + rise:
        b += 1
        low = min(low, f[b])
    return i, a, b


def refine_peak(t: np.ndarray, f: np.ndarray, time: float, sigma: float) -> tuple[Pulse, float,
                                                                                 float]:
    """A detected peak of a noisy trace refined by least-squares polynomials over its top (the
    middle half of the pulse's width at half height around its highest sample, at least
    ``MIN_TOP_SAMPLES``), with the standard errors (time [s], height) of its maximum from white
    noise ``sigma`` (linearised in the coefficients).

    The time is the maximum of a cubic, the height a quartic's value there: a parabola's vertex
    is biased on the asymmetric pulses of a chain (by 20-90 ns of TOF and 1e-4 of ratio on a PTFE
    wall at 2 MHz, against the model's own peak rule), the cubic's and the quartic's leave 3-13 ns
    and 5e-6. (The quartic's own maximum is not used for the time: its curvature, and so the
    time, is unstable on a noisy top.) Three samples (the rule of noise-free records) leave a
    noisy top to chance; the fit over the top averages the noise out and its covariance is the
    uncertainty.
    """
    i, a, b = hill(t, f, time, sigma)
    # the top: the middle half of the hill's width, centred on its highest sample (a polynomial
    # fits a pulse there; a level's crossings would break on noise dips)
    half = max((b - a) // 4, (MIN_TOP_SAMPLES - 1) // 2)
    a, b = max(i - half, 0), min(i + half, len(f) - 1)
    dt = float(np.median(np.diff(t)))
    if b - a >= 4:  # centred again on a parabola's vertex: the highest sample is the noise's choice
        c2, c1, _ = np.polyfit(t[a : b + 1] - t[i], f[a : b + 1], 2)
        if c2 < 0:
            i = int(np.clip(np.searchsorted(t, t[i] - c1 / (2.0 * c2)), a, b))
            a, b = max(i - half, 0), min(i + half, len(f) - 1)
    x = t[a : b + 1] - t[i]
    scale = max(float(np.abs(x).max()), dt)
    u, y = x / scale, f[a : b + 1]

    def lsq(deg: int):
        design = np.vander(u, deg + 1)  # columns u^deg ... u, 1
        coef, *_ = np.linalg.lstsq(design, y, rcond=None)
        return coef, sigma**2 * np.linalg.inv(design.T @ design), np.arange(deg, -1, -1)

    deg = 3 if u.size >= 5 else 2
    coef, cov, powers = lsq(deg)
    d1, d2 = np.polyder(coef), np.polyder(coef, 2)
    roots = np.roots(d1)
    roots = roots[np.abs(roots.imag) < 1e-9].real
    roots = roots[(roots >= u.min()) & (roots <= u.max()) & (np.polyval(d2, roots) < 0)]
    if roots.size == 0:  # no maximum in the window: the sample, to within a sampling interval
        return Pulse(float(t[i]), float(f[i])), dt / math.sqrt(12.0), sigma
    uv = float(roots[np.argmin(np.abs(roots))])
    dbasis = np.where(powers > 0, powers * uv ** np.maximum(powers - 1, 0), 0.0)
    gx = -dbasis / float(np.polyval(d2, uv))  # d(uv)/d(coef) from p'(uv) = 0
    time_err = float(scale * math.sqrt(gx @ cov @ gx))
    if u.size >= 6:
        coef, cov, powers = lsq(4)
    basis = uv ** powers  # d(height)/d(coef); the time's error adds p'(uv)^2 var(uv) ~ 0
    return (Pulse(float(t[i] + uv * scale), float(np.polyval(coef, uv))), time_err,
            float(math.sqrt(basis @ cov @ basis)))


@dataclass
class StrikeFeatures:
    """The features of one strike (None where absent) and their standard errors; ``strike``: its
    number in the file, counted from 1."""

    strike: int
    values: dict[str, float | None] = field(default_factory=dict)
    errors: dict[str, float | None] = field(default_factory=dict)

    def as_dict(self) -> dict:
        out: dict = {"strike": self.strike}
        for k in FEATURES:
            out[k] = self.values.get(k)
            out[f"{k}_err"] = self.errors.get(k)
        return out


def _check_polarity(t: np.ndarray, f: np.ndarray, floor: float, flip: bool, kind: str) -> None:
    """A force trace whose largest pulse is negative: a sensor of negative polarity (or wired the
    other way round), said so rather than "no wave"."""
    low, high = float(f.min()), float(f.max())
    if not flip and -low > max(2.0 * high, floor):
        i = int(np.argmin(f))
        raise NoWaveError(f"the largest pulse is negative ({low:.4g} at t = {t[i]:.6g} s): a "
                          f"{kind} sensor reads compression as positive; the sensor's polarity is "
                          "reversed: invert the sign of the record")


def _no_incident(t: np.ndarray, f: np.ndarray, floor: float, k_sigma: float) -> str:
    """Why a measured strike has no incident wave, in terms of the record."""
    i = int(np.argmax(f))
    if float(f[i]) < floor:
        return (f"no incident wave: the strike never rises {k_sigma:g} noise sigmas ({floor:.3g}) "
                f"above its baseline (its largest value is {float(f[i]):.3g})")
    if i >= f.size - 3:
        return (f"the incident wave has not peaked when the record ends (t = {t[-1]:.6g} s): "
                "record longer after the trigger")
    return (f"no incident wave: no peak standing {k_sigma:g} noise sigmas ({floor:.3g}) out of "
            "the baseline and the noise")


def strike_features(t: np.ndarray, f: np.ndarray, *, noise_sigma: float, strike: int = 0,
                    k_sigma: float = DEFAULT_K_SIGMA, threshold: float = DEFAULT_THRESHOLD,
                    min_separation: float = DEFAULT_MIN_SEPARATION,
                    sensor_kind: str = "force") -> StrikeFeatures:
    """Incident, PSW and SSW of one baseline-corrected strike ``f(t)`` with their uncertainties.

    ``sensor_kind``: what the trace measures (:mod:`granwave.results.sensors`); for ``velocity`` and
    ``acceleration`` the reflected waves are the peaks of ``-f`` (:func:`granwave.analysis.find_waves`)
    and their ratios are magnitudes over the incident's.
    Raises :class:`granwave.analysis.NoWaveError` (a ValueError) with the reason when the incident
    wave or the PSW cannot be found.
    """
    check_kind(sensor_kind)
    flip = sensor_kind in SIGNED_KINDS
    t = np.asarray(t, dtype=float)
    f = np.asarray(f, dtype=float)
    if t.shape != f.shape or t.ndim != 1 or t.size < 3:
        raise InputError("a strike needs matching 1-D time and signal arrays of >= 3 samples")
    if not (noise_sigma >= 0.0 and math.isfinite(noise_sigma)):
        raise InputError(f"noise_sigma must be a finite value >= 0, got {noise_sigma!r}")
    if not k_sigma > 0:
        raise InputError(f"k_sigma must be > 0, got {k_sigma!r}")
    floor = k_sigma * noise_sigma
    # (baseline-corrected data: the incident must rise k sigma above 0, whatever f[0]'s noise)
    def detect(separation: float):
        return find_waves(t, f, sensor_kind, threshold=threshold, min_separation=separation,
                          min_prominence=floor, min_dynamic=floor - float(f[0]))

    # the reflected waves' signal: -f where they are negative pulses
    g = -f if flip else f
    _check_polarity(t, f, floor, flip, sensor_kind)
    try:
        inc, psw, ssw = detect(min_separation)
    except NoWaveError:  # (the detector's reason speaks of a simulation: t_end, the impact)
        raise NoWaveError(_no_incident(t, f, floor, k_sigma)) from None
    # quantised noise makes equal maxima on one hill, each with the hill's whole prominence: a
    # reflected wave on the hill of the wave before it is searched again beyond that hill
    for _ in range(4):
        tops = [hill(t, f if k == 0 else g, p.time, noise_sigma)
                for k, p in enumerate((inc, psw, ssw)) if p is not None]
        dup = next((k for k in range(1, len(tops)) if tops[k][0] <= tops[k - 1][2]), None)
        if dup is None:
            break
        beyond = t[tops[dup - 1][2]] - inc.time
        _, nxt, nxt2 = detect(max(min_separation, beyond))
        if dup == 1:
            psw, ssw = nxt, nxt2
        else:
            ssw = nxt
    if psw is None:
        raise NoWaveError(f"no reflected wave (PSW) with a prominence of max({threshold:g} x the "
                          f"incident peak, {k_sigma:g} sigma = {floor:.3g}) after the incident "
                          f"wave at {inc.time:.6g} s")
    out = StrikeFeatures(strike)
    inc, ti, hi = refine_peak(t, f, inc.time, noise_sigma)
    out.values.update(incident_time_s=inc.time, incident_peak_N=inc.peak)
    out.errors.update(incident_time_s=ti, incident_peak_N=hi)
    for name, p in (("psw", psw), ("ssw", ssw)):
        if p is None:
            out.values.update({f"{name}_tof_s": None, f"{name}_ratio": None})
            out.errors.update({f"{name}_tof_s": None, f"{name}_ratio": None})
            continue
        p, tp, hp = refine_peak(t, g, p.time, noise_sigma)
        ratio = p.peak / inc.peak
        out.values.update({f"{name}_tof_s": p.time - inc.time, f"{name}_ratio": ratio})
        out.errors.update({f"{name}_tof_s": math.hypot(ti, tp),
                           f"{name}_ratio": abs(ratio) * math.hypot(hp / p.peak, hi / inc.peak)})
    return out


def summarize(features: list[StrikeFeatures]) -> dict[str, dict[str, float | None]]:
    """Mean, standard deviation and standard error of the mean of every feature over the strikes
    where it is present (std and sem need two strikes; None otherwise)."""
    mean, std, sem = {}, {}, {}
    for k in FEATURES:
        x = np.array([s.values[k] for s in features if s.values.get(k) is not None], dtype=float)
        mean[k] = float(x.mean()) if x.size else None
        std[k] = float(x.std(ddof=1)) if x.size > 1 else None
        sem[k] = float(x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1 else None
    return {"mean": mean, "std": std, "sem": sem}


def analyze_traces(ds, *, k_sigma: float = DEFAULT_K_SIGMA, threshold: float = DEFAULT_THRESHOLD,
                   min_separation: float = DEFAULT_MIN_SEPARATION,
                   sensor_kind: str = "force") -> dict:
    """The features of every strike of a traces Dataset (:func:`granwave.signals.read_traces`,
    each strike baseline-corrected by :func:`granwave.signals.remove_baseline` here if it was not;
    a strike whose baseline or waves cannot be found is rejected with the reason), their
    mean, standard deviation and standard error, and the strikes rejected with their reasons.

    ``sensor_kind`` says what the traces measure (:mod:`granwave.results.sensors`: ``force``,
    ``velocity``, ``acceleration`` or ``base-force``; the same detection as simulations of that
    kind). Returns the structure ``granwave analyze --json`` prints (SI; None for an absent SSW;
    strikes, kept and rejected, numbered from 1 as in the file).
    """
    var = "force" if isinstance(ds, xr.Dataset) and "force" in ds else "signal"
    if not isinstance(ds, xr.Dataset) or var not in ds or "strike" not in ds[var].dims:
        raise InputError("analyze needs a traces Dataset with force or signal over (strike, time)")
    if sensor_kind != "force" and "granwave result" in str(ds.attrs.get("format", "")):
        raise InputError(f"sensor_kind {sensor_kind}: a granwave result is read as traces of its "
                         "sensor_force (a force); analyze it as force, or give the result to "
                         "--compare (it is analysed as the same kind there)")
    t = ds.time.values
    if "label" not in ds.coords:  # (each strike's messages name it as the file numbers it: from 1)
        ds = ds.assign_coords(label=("strike", [f"strike {k + 1}" for k in range(ds.sizes["strike"])]))
    found, rejected, sigmas = [], [], []
    for k in range(ds.sizes["strike"]):
        one = ds.isel(strike=[k])
        try:
            if "noise_sigma" not in one:  # each strike's own baseline and noise
                one = remove_baseline(one)
            sigma = float(one.noise_sigma.values[0])
            sigmas.append(sigma)
            found.append(strike_features(t, one[var].values[0], noise_sigma=sigma, strike=k + 1,
                                         k_sigma=k_sigma, threshold=threshold,
                                         min_separation=min_separation,
                                         sensor_kind=sensor_kind))
        except (NoWaveError, InputError) as e:
            rejected.append({"strike": k + 1, "reason": str(e)})
    out = {"n_strikes": int(ds.sizes["strike"]), "strikes": [f.as_dict() for f in found],
           **(summarize(found) if found else {"mean": {}, "std": {}, "sem": {}}),
           "rejected": rejected, "k_sigma": k_sigma, "threshold": threshold,
           "sensor_kind": sensor_kind,
           "units": ds[var].attrs.get("units", ""),
           "noise_sigma": sigmas}
    return out


__all__ = ["DEFAULT_K_SIGMA", "analyze_traces", "FEATURES", "StrikeFeatures", "hill", "refine_peak",
           "strike_features", "summarize"]
