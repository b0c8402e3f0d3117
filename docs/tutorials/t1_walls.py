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
# # 1. A chain on steel and on PTFE (Fig. 3)
#
# The paper's first experiment: the same chain of 20 stainless-steel beads (440C, R = 4.76 mm), the
# same striker dropped from 1 cm, once on a stainless-steel wall and once on a PTFE wall. The sensor
# in bead 7 sees the incident solitary wave on its way down, then what the wall sends back: a single
# strong primary reflected wave (PSW) from the hard steel, and from the soft PTFE a delayed, weaker
# PSW followed by a secondary one (SSW). This is Fig. 3 of Yang et al. (2011).
#
# This notebook is a plain Python file (jupytext percent format) in `docs/tutorials/`; it was run
# when this page was built, and the test suite runs it too (`tests/test_docs.py`): the `assert`
# lines are its checks.

# %%
import warnings

import matplotlib.pyplot as plt

import granwave as gw
from granwave.analysis import theory
from granwave.metrics.waves import detect_waves, summary
from granwave.core.errors import PlasticityWarning

chain = gw.Chain.uniform(20, "steel_440c", radius="4.76mm")  # beads 1..20 from the struck end
striker = gw.Striker(drop_height="1cm")                        # identical to the beads: 0.443 m/s
walls = {"steel_440c": gw.Wall("steel_440c"), "ptfe": gw.Wall("ptfe")}  # gamma_w from Table 2

runs = {name: gw.simulate(chain, wall, striker, t_end="1.5ms", sensors=(7,))
        for name, wall in walls.items()}

# %% [markdown]
# granwave warns here, and rightly: at the paper's 1 cm drop the peak Hertz pressure of the
# striker's contact passes the onset of yield of the hardened 440C beads, and on PTFE the last
# bead's contact passes PTFE's by several times: the chain's weight alone is 1.75 x it
# (`granwave.model.yielding` and the model page's "onset of plasticity"; each result keeps every
# contact's figures in its attributes). The elastic Hertz law of Eq. (1), the paper's model, is at
# the edge of its validity there. We keep the paper's set-up and silence that warning (a
# `GranwaveWarning`) for the rest of the notebook:

# %%
for name, ds in runs.items():
    print(f"{name:>11}: peak contact pressure {ds.attrs['max_contact_pressure_pa'] / 1e6:7.1f} MPa, "
          f"{ds.attrs['yield_onset_ratio']:.2f} x the onset of yield ({ds.attrs['max_contact_pressure_contact']}; "
          f"static load alone {ds.attrs['yield_onset_static_ratio']:.2f} x)")
warnings.simplefilter("ignore", PlasticityWarning)

print(runs["ptfe"].sensor_force)

# %% [markdown]
# Each run is an `xarray.Dataset`: the force at the sensor is `sensor_force` (time, sensor) in
# newtons, the time in seconds. `detect_waves` finds the incident wave, the PSW and the SSW with the
# rules of `granwave.metrics.rules` (the same ones sweeps, fits and the command line use).

# %%
waves = {name: detect_waves(ds, sensor=7) for name, ds in runs.items()}

fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
for ax, (name, ds) in zip(axes, runs.items(), strict=True):
    f = ds.sensor_force.sel(sensor=7)
    ax.plot(ds.time * 1e3, f, color="k", lw=1)
    w = waves[name]
    for label, pulse, colour in (("incident", w.incident, "C0"), ("PSW", w.psw, "C3"), ("SSW", w.ssw, "C2")):
        if pulse is not None:
            ax.plot(pulse.time * 1e3, pulse.peak, "o", color=colour, label=label)
    ax.set_title(f"{name} wall")
    ax.set_xlabel("time [ms]")
    ax.legend()
axes[0].set_ylabel("force at bead 7 [N]")
fig.tight_layout()

# %% [markdown]
# ## Time of flight and amplitude ratio
#
# The time of flight (TOF) is the reflected peak's time minus the incident peak's; the amplitude
# ratio is the reflected peak over the incident one. Beside them: the closed form of the paper's
# Eq. (10) (`granwave.analysis.theory`, for the same model objects) and the paper's measured means (Sec. V.A).

# %%
paper_tof = {"steel_440c": 0.483e-3, "ptfe": 0.616e-3}      # s, the experiments (Sec. V.A, Fig. 6a)
paper_ratio = {"steel_440c": 0.770, "ptfe": 0.421}          # the experiments (Sec. V.A, Fig. 6b)

print(f"{'wall':>11} {'PSW TOF':>9} {'Eq. 10':>9} {'paper':>9} {'ratio':>7} {'paper':>7} {'SSW TOF':>9}")
for name, w in waves.items():
    eq10 = theory.predict(chain, walls[name])["psw_tof_s"]
    ssw = "absent" if w.ssw is None else f"{w.ssw_time_of_flight * 1e3:.3f} ms"
    print(f"{name:>11} {w.psw_time_of_flight * 1e3:6.3f} ms {eq10 * 1e3:6.3f} ms {paper_tof[name] * 1e3:6.3f} ms"
          f" {w.psw_amplitude_ratio:7.3f} {paper_ratio[name]:7.3f} {ssw:>9}")

# %% [markdown]
# The soft wall delays the PSW and weakens it, and only the soft wall gives an SSW: the last bead
# sinks into the PTFE slowly enough that the beads above it collide with it again. granwave's TOFs
# lie within 5 % of the measured ones; its PTFE ratio is lower than the measured one (a known
# disagreement, discussed on the [validation page](../../validation/#fig6)).

# %%
steel, ptfe = waves["steel_440c"], waves["ptfe"]
assert ptfe.psw_time_of_flight > steel.psw_time_of_flight            # the soft wall delays the PSW
assert ptfe.psw_amplitude_ratio < steel.psw_amplitude_ratio          # ... and weakens it
assert ptfe.ssw is not None and steel.ssw is None                    # only the soft wall makes an SSW
for name, w in waves.items():
    assert abs(w.psw_time_of_flight / paper_tof[name] - 1) < 0.05, name  # within 5 % of the experiment
    eq10 = theory.predict(chain, walls[name])["psw_tof_s"]
    assert abs(w.psw_time_of_flight / eq10 - 1) < 0.05, name            # and of Eq. (10)

# %% [markdown]
# ## The wall's side of the story
#
# The same runs hold the force on the wall and the displacement of every bead. The PTFE wall is
# touched more than twice as long, and the last bead sinks about four times deeper into it:

# %%
fig, ax = plt.subplots(figsize=(6, 3.2))
for name, ds in runs.items():
    ax.plot(ds.time * 1e3, ds.medium_force, label=name)
ax.set_xlabel("time [ms]")
ax.set_ylabel("force on the wall [N]")
ax.set_xlim(0, 1.0)
ax.legend()
fig.tight_layout()

metrics = {name: summary(ds) for name, ds in runs.items()}
for name, m in metrics.items():
    print(f"{name:>11}: wall contact {m['wall_contact_time_s'] * 1e6:6.1f} µs, "
          f"last bead down {m['max_last_bead_displacement_m'] * 1e6:5.2f} µm")
assert metrics["ptfe"]["wall_contact_time_s"] > 2 * metrics["steel_440c"]["wall_contact_time_s"]
assert metrics["ptfe"]["max_last_bead_displacement_m"] > 3 * metrics["steel_440c"]["max_last_bead_displacement_m"]
