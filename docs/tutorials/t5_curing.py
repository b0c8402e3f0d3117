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
# # 5. A monitoring series: an epoxy block curing
#
# One fit is one strike set; a lab follows a specimen for hours. granwave ships a series to practise
# on, `curing/`: an epoxy block struck eight times every 2 h for 24 h, its modulus rising as
# E(t) = 0.8 + 2.7 (1 - exp(-t / 6 h)) GPa (simulated by `examples/make_scan_examples.py`, so we can
# check the answer). The index lists one features table per strike set with its ISO date-time;
# `fit_each` (the command `granwave fit curing.toml --each curing/index.csv --out curing.zarr`) fits
# them all with one emulator, built once, into one Zarr store. The whole story:
# [Scan maps and monitoring series](../../scans/).

# %%
import warnings

import numpy as np

from granwave.core.errors import PlasticityWarning
from granwave.core.examples import example_path
from granwave.study.inverse.scan import fit_each, read_index
from granwave.study.inverse.scan_plot import scan_figure

warnings.simplefilter("ignore", PlasticityWarning)  # the paper's 1 cm drop is past the onset of yield: tutorial 1

index = example_path("curing") / "index.csv"
print(index.read_text().splitlines()[2:5])
print(read_index(index).kind, read_index(index).n, "strike sets")

# %% [markdown]
# Fit every data set. The first builds the emulator of the set-up and prior box (seconds, once,
# cached); the others read it. A store that exists is resumed: run the cell again and nothing is
# fitted twice.

# %%
ds = fit_each(example_path("curing.toml"), index, "curing.zarr", progress=False).load()
E = ds["medium.youngs_modulus"]
print(ds.method.values)  # the fast fit, or the exact one where the emulator declined
print((E.to_series() / 1e9).round(3))

# %% [markdown]
# The truth at each time lies inside the 95 % interval, and the rise is recovered within 1 %.

# %%
hours = (ds.time.values - ds.time.values[0]) / np.timedelta64(1, "h")
truth = 0.8e9 + 2.7e9 * (1.0 - np.exp(-hours / 6.0))
low, high = ds["medium.youngs_modulus_low"].values, ds["medium.youngs_modulus_high"].values
print(np.round(E.values / truth - 1.0, 4))
assert not ds.failed.values.any()
assert np.all((low <= truth) & (truth <= high))
assert np.all(np.abs(E.values / truth - 1.0) < 0.01)

# %% [markdown]
# The figure of a series: each unknown's median with its 95 % band (`--plot curing.png` draws the
# same). The damping is flat: the simulated curing changes only the modulus.

# %%
fig = scan_figure(ds)
