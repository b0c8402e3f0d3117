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
# # 3. A sweep with a plot
#
# How do the reflected waves depend on the wall's stiffness, and on how hard the chain is struck?
# A sweep runs one base configuration over a grid of parameter values, in batches of the compiled
# kernels on every core, and writes each finished batch to a Zarr store, so that an interrupted
# sweep resumes where it stopped. This is Fig. 4/6 of the paper as a sweep: the PSW and SSW against
# the wall modulus, for three striker velocities. The file format, every parameter path and running
# on a cluster: [Sweeps](../../sweeps/).

# %%
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

import granwave as gw
from granwave.metrics.waves import detect_waves
from granwave.core.errors import PlasticityWarning
from granwave.core.examples import example_path
from granwave.study.sweep import SweepSpec, open_sweep, run_sweep
from granwave.study.sweep.plot import sweep_figure

warnings.simplefilter("ignore", PlasticityWarning)  # the paper's 1 cm drop is past the onset of yield: tutorial 1

work = Path(tempfile.mkdtemp(prefix="granwave-sweep-"))   # the stores go to a scratch folder

spec = SweepSpec.from_dict({
    "title": "reflected waves vs wall modulus and striker velocity",
    "base": {"wall": "ptfe", "t_end": 1.5e-3},               # any `granwave simulate` option
    "axes": {"medium.youngs_modulus": {"logspace": [9.0, 11.5, 21]},   # 1 .. 316 GPa
             "striker.velocity": [0.3, 0.443, 0.6]},                     # m/s
    "outputs": ["psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio"],
})
print(spec.n_points, "points")

# %% [markdown]
# `medium.youngs_modulus` replaces the modulus of the material the last bead touches (here the PTFE
# wall, whose density and Poisson ratio stay); `striker.velocity` the impact velocity. With
# `combine = "product"` (the default) every combination runs.

# %%
ds = run_sweep(spec, work / "modulus.zarr", progress=False)
print(ds)

# %% [markdown]
# The result is an `xarray.Dataset` with one dimension per axis (named after its path) and every
# output as a variable with its unit: NaN where a metric is absent, as the SSW on stiff walls.

# %%
E = ds.medium_youngs_modulus
fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
for v in ds.striker_velocity.values:
    sel = ds.sel(striker_velocity=v)
    line, = a1.semilogx(E / 1e9, sel.psw_tof_s * 1e3, "o-", ms=3, label=f"PSW, v = {v} m/s")
    a1.semilogx(E / 1e9, sel.ssw_tof_s * 1e3, "s--", ms=3, color=line.get_color())
    a2.semilogx(E / 1e9, sel.psw_ratio, "o-", ms=3, color=line.get_color(), label=f"v = {v} m/s")
a1.set(xlabel="wall modulus [GPa]", ylabel="time of flight [ms]", title="PSW (solid) and SSW (dashed)")
a2.set(xlabel="wall modulus [GPa]", ylabel="PSW amplitude ratio")
a1.legend(fontsize=8)
a2.legend(fontsize=8)
fig.tight_layout()

# %% [markdown]
# A stiffer wall returns the wave sooner and stronger; a harder strike makes a faster (and
# narrower) solitary wave, so every time of flight shrinks with the velocity; and the SSW exists only
# on soft walls.

# %%
tof = ds.psw_tof_s.transpose("medium_youngs_modulus", "striker_velocity").values
assert np.all(np.diff(tof, axis=0) < 0)                 # stiffer wall: earlier PSW, at every velocity
assert np.all(np.diff(tof, axis=1) < 0)                 # harder strike: earlier PSW, at every modulus
ratio = ds.psw_ratio.transpose("medium_youngs_modulus", "striker_velocity").values
assert np.all(ratio[-1] > ratio[0])                     # the stiff wall reflects more
has_ssw = ds.ssw_tof_s.notnull().all("striker_velocity").values
assert has_ssw[0] and not has_ssw[-1]                   # an SSW on soft walls only
E_last_ssw = float(E[has_ssw][-1])
print(f"the SSW disappears above {E_last_ssw / 1e9:.0f} GPa")

# %% [markdown]
# ## Resuming, and the same sweep from the command line
#
# Running the same sweep on the same store again computes nothing (an interrupted sweep would
# compute only its missing batches), and gives the same Dataset:

# %%
again = run_sweep(spec, work / "modulus.zarr", progress=False)
xr.testing.assert_identical(again.compute(), ds.compute())

# %% [markdown]
# The command line runs sweep files: the shipped example `sweep_modulus.toml` is this sweep on a
# coarser grid (12 moduli). `--plot` draws the sweep's natural figure, the function
# `granwave.study.sweep.plot.sweep_figure` draws the same in Python. Every point is exactly the run
# `gw.simulate` makes for those values:

# %%
result = subprocess.run(
    [sys.executable, "-m", "granwave", "sweep", str(example_path("sweep_modulus.toml")),
     "--out", str(work / "example.zarr"), "--no-progress"],
    capture_output=True, text=True, check=True)
print(result.stdout)
example = open_sweep(work / "example.zarr")
fig = sweep_figure(example)
fig

# %%
E3, v1 = float(example.medium_youngs_modulus[3]), float(example.striker_velocity[1])
single = gw.simulate(gw.Chain.uniform(20), gw.Wall("ptfe").with_contact_modulus(E3),
                     gw.Striker(velocity=v1), t_end=1.5e-3)
direct = detect_waves(single, sensor=7).psw_time_of_flight
swept = float(example.psw_tof_s.sel(medium_youngs_modulus=E3, striker_velocity=v1))
print(f"E = {E3 / 1e9:.3g} GPa, v = {v1} m/s: PSW TOF {swept * 1e3:.4f} ms in the sweep, "
      f"{direct * 1e3:.4f} ms from gw.simulate")
assert swept == direct

# %%
shutil.rmtree(work)   # the scratch stores
