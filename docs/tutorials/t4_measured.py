# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 4. Measured strikes, analysed and fitted
#
# The point of an HNSW transducer: strike the chain on an unknown specimen, record the sensor bead,
# infer the specimen. granwave ships a record to practise on, `strikes_ptfe.csv`: eight strikes of the
# paper's chain on a polymer wall as a 12-bit DAQ at 2 MHz records a piezo's volts, with noise,
# random trigger delays, a 0.45 % scatter of the impact speed and a sensitivity nobody told us. (They
# were simulated with `granwave.study.inverse.synthetic` for E = 1.8 GPa and PTFE's damping, 16.51 kg/s,
# so we can check the answer.) The whole story, with the validation of the method:
# [Measured data and fitting](../../inverse/).

# %%
import dataclasses
import warnings

import matplotlib.pyplot as plt
import numpy as np

import granwave as gw
from granwave.metrics.waves import detect_waves
from granwave.core.errors import PlasticityWarning
from granwave.core.examples import example_path
from granwave.analysis.features import analyze_traces
from granwave.study.inverse import FitSpec, SamplerSettings, fit
from granwave.plotting import fit_figure
from granwave.signals import read_traces

warnings.simplefilter("ignore", PlasticityWarning)  # the paper's 1 cm drop is past the onset of yield: tutorial 1

traces = read_traces(example_path("strikes_ptfe.csv"))   # CSV, TXT, npz, netCDF or TDMS
print(traces)

# %% [markdown]
# `read_traces` detects the delimiter, header and time unit and notes each decision in the
# Dataset's attributes. The data stay in volts (no sensitivity given): times of flight are relative
# and ratios are of one trace, so the features do not need one.
#
# ## Features with their uncertainties
#
# `analyze_traces` removes each strike's pre-trigger baseline (whose scatter is the noise sigma),
# detects the incident wave, PSW and SSW with the simulation's rules plus a noise floor, and refines
# each peak by least squares over its top, which gives each feature a standard error.

# %%
features = analyze_traces(traces)
print(f"{features['n_strikes']} strikes, {len(features['rejected'])} rejected")
for name in ("psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio"):
    scale, unit = (1e6, "µs") if name.endswith("_s") else (1, "")
    print(f"{name:10s} mean {features['mean'][name] * scale:9.4f} {unit:2s}  "
          f"std {features['std'][name] * scale:.4f}  sem {features['sem'][name] * scale:.4f}")

t = traces.time.values
fig, ax = plt.subplots(figsize=(8, 3.6))
for s in features["strikes"]:
    y = traces.signal.isel(strike=s["strike"] - 1).values  # (strikes are numbered from 1, as in the file)
    ax.plot((t - s["incident_time_s"]) * 1e3, y / s["incident_peak_N"], lw=0.7)
    for wave, marker in (("psw", "o"), ("ssw", "s")):
        ax.plot(s[f"{wave}_tof_s"] * 1e3, s[f"{wave}_ratio"], marker, color="k", ms=4)
ax.set(xlabel="time after the incident peak [ms]", ylabel="signal / incident peak",
       title="eight strikes, aligned on their incident peak (PSW o, SSW s)")
fig.tight_layout()

assert not features["rejected"] and features["n_strikes"] == 8
assert features["mean"]["ssw_tof_s"] > features["mean"]["psw_tof_s"] > 0

# %% [markdown]
# ## The fit
#
# `fit_wall.toml` states what is known (the chain, the specimen's density and Poisson ratio, 1 ms of
# record) and what is not: the wall's modulus (log-uniform prior, 0.5-20 GPa) and its contact damping
# gamma_w (uniform, 0-60 kg/s). Its `[data]` points at the traces. The likelihood is a Student-t in
# the strikes' mean features; emcee's ensemble explores the posterior, each half-step's walkers one
# batch of the compiled kernels.
#
# The file asks for 24 walkers x 1000 steps (about 20 s on two cores). For this page we override the
# sampler with a short chain, 12 walkers x 100 steps: rough intervals (the fit says so in its
# warnings), but the answer is already there.

# %%
spec = FitSpec.from_toml(example_path("fit_wall.toml"))
print([(u.path, u.prior, u.low, u.high) for u in spec.unknowns])
spec = dataclasses.replace(spec, sampler=SamplerSettings(walkers=12, steps=100, burn=25, seed=1))
result = fit(spec)

for path, u in result.summary["unknowns"].items():
    print(f"{path:22s} median {u['median']:.4g} {u['unit']}, 95 % [{u['low']:.4g}, {u['high']:.4g}], "
          f"best {u['map']:.4g}")
print(f"{result.summary['evaluations']} forward runs in {result.summary['wall_time_s']:.1f} s")
for w in result.summary["warnings"]:
    print("warning:", w)

# %% [markdown]
# The corner plot of the posterior, beside the measured features of every strike, their mean and what
# the model predicts at the best point and over posterior draws (`granwave fit --plot` draws the same):

# %%
fig = fit_figure(result)
fig

# %% [markdown]
# The strikes were made with E = 1.8 GPa and gamma_w = 16.51 kg/s: both lie inside the 95 % intervals,
# and the modulus is pinned to about 1 %.

# %%
E, gamma = result.summary["unknowns"]["medium.youngs_modulus"], result.summary["unknowns"]["medium.damping"]
assert E["low"] < 1.8e9 < E["high"]
assert gamma["low"] < 16.51 < gamma["high"]
assert (E["high"] - E["low"]) / E["median"] < 0.05
assert np.isfinite(result.samples).all() and result.samples.shape[-1] == 2

# %% [markdown]
# The same from the command line, with the file's own sampler:
#
# ```
# granwave examples --copy ex && cd ex
# granwave analyze strikes_ptfe.csv --json --plot strikes.png
# granwave fit fit_wall.toml --plot fit.png --out fit.nc
# ```
#
# To check a fitted specimen by simulating it, the best point goes straight back into `gw.simulate`:

# %%
specimen = gw.Material("specimen", density=2151, youngs_modulus=E["map"], poisson_ratio=0.46,
                       wall_damping=gamma["map"])
check = gw.simulate(gw.Chain.uniform(20), gw.Wall(specimen), t_end=1e-3)
w = detect_waves(check, sensor=7)
print(f"simulated at the best point: PSW TOF {w.psw_time_of_flight * 1e6:.2f} µs "
      f"(measured {features['mean']['psw_tof_s'] * 1e6:.2f} µs), ratio {w.psw_amplitude_ratio:.4f} "
      f"(measured {features['mean']['psw_ratio']:.4f})")
assert abs(w.psw_time_of_flight / features["mean"]["psw_tof_s"] - 1) < 0.01
