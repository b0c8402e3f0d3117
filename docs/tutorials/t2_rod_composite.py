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
# # 2. A rod and a composite (Figs. 7-9)
#
# A wall is rigid bulk; real specimens have a size. Here the chain strikes finite media: slender
# steel rods of growing height (Fig. 7 of the paper), then a steel cap bonded on PTFE (Figs. 8 and 9),
# a two-layer composite whose hidden layer shows in the reflected waves. Rods and stacks are solved
# exactly as 1D elastic columns with time delays (the d'Alembert model of Eqs. 3-5; see
# [Media](../../media/)), and checked against the independent lumped-mass model at the end.

# %%
import warnings

import matplotlib.pyplot as plt
import numpy as np

import granwave as gw
from granwave.analysis import theory
from granwave.metrics.waves import detect_waves
from granwave.core.errors import PlasticityWarning

warnings.simplefilter("ignore", PlasticityWarning)  # the paper's 1 cm drop is past the onset of yield: tutorial 1

chain = gw.Chain.uniform(20)     # the paper's chain: 20 beads of 440C, R = 4.76 mm, sensor bead 7
radius = 9.525e-3                # m, the specimens' radius
inch = 25.4e-3


def reflected(medium):
    """PSW and SSW at bead 7 for the chain on ``medium`` (only the sensors recorded: faster)."""
    ds = gw.simulate(chain, medium, t_end=1.5e-3, record="sensors")
    return ds, detect_waves(ds, sensor=7)


# %% [markdown]
# ## Rods: when does the height matter?
#
# A rod behaves like a wall while the compression wave the impact sends down it has not come back
# within the contact: the characteristic length is c T_c / 2 (bar speed c, Eq. (7) contact time
# T_c). Longer rods lose that part of the wave, and the reflected solitary wave is a little weaker.

# %%
heights = np.array([0.25, 0.5, 1, 2, 3, 4, 6, 8, 12, 24]) * inch
rods = [reflected(gw.Rod("steel_440c", length=h, radius=radius))[1] for h in heights]
L_c = theory.predict(chain, gw.Rod("steel_440c", length=heights[0], radius=radius))["characteristic_length_m"]

tof = np.array([w.psw_time_of_flight for w in rods])
ratio = np.array([w.psw_amplitude_ratio for w in rods])

fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.4))
a1.semilogx(heights * 1e3, tof * 1e3, "o-")
a1.set_ylabel("PSW time of flight [ms]")
a2.semilogx(heights * 1e3, ratio, "o-")
a2.set_ylabel("PSW amplitude ratio")
for ax in (a1, a2):
    ax.axvline(L_c * 1e3, color="grey", ls="--", label=f"c T_c / 2 = {L_c * 1e3:.0f} mm")
    ax.set_xlabel("rod height [mm]")
a2.legend()
fig.tight_layout()
print(f"characteristic length {L_c * 1e3:.1f} mm (the paper: 101 mm)")
print(f"PSW ratio: {ratio[0]:.3f} on the shortest rod, {ratio[-1]:.3f} on the longest "
      f"({(1 - ratio[-1] / ratio[0]) * 100:.1f} % lower; the paper: ~5 %)")

# %%
assert abs(L_c / 0.101 - 1) < 0.01                      # Eq. (7): c T_c / 2 = 101 mm
assert all(w.ssw is None for w in rods)                 # no SSW on any steel rod (Sec. V.B)
assert 0.03 < 1 - ratio[-1] / ratio[0] < 0.08           # the ~5 % drop of the ratio ...
drop_at = heights[np.argmax(ratio < (ratio[0] + ratio[-1]) / 2)]
assert 0.5 * L_c < drop_at < 2 * L_c                    # ... around the characteristic length
assert np.ptp(tof) / tof.mean() < 0.01                  # the TOF hardly moves

# %% [markdown]
# ## A steel cap on PTFE
#
# Now a 440C cylinder bonded on 25.4 mm of PTFE, on a fixed base. The PSW comes from the cap, the
# SSW from the soft layer underneath: the composite writes both into the sensor's record.
# `gw.LayeredStack` takes the layers top first.

# %%
def stack(upper, lower):
    return gw.LayeredStack((gw.Layer("steel_440c", upper, radius), gw.Layer("ptfe", lower, radius)))


ds, w = reflected(stack(6.35e-3, 25.4e-3))
f = ds.sensor_force.sel(sensor=7)
fig, ax = plt.subplots(figsize=(7, 3.2))
ax.plot(ds.time * 1e3, f, "k", lw=1)
for label, pulse, colour in (("incident", w.incident, "C0"), ("PSW", w.psw, "C3"), ("SSW", w.ssw, "C2")):
    ax.plot(pulse.time * 1e3, pulse.peak, "o", color=colour, label=label)
ax.set(xlabel="time [ms]", ylabel="force at bead 7 [N]", title="6.35 mm of 440C on 25.4 mm of PTFE")
ax.legend()
fig.tight_layout()

# %% [markdown]
# ### The upper layer swept (Fig. 8) and the lower one (Fig. 9)
#
# A thicker cap makes the chain see more of the steel: the PSW comes sooner and stronger, while the
# SSW, which has to cross the cap twice, comes later and fades. A thicker PTFE base leaves the PSW
# alone and delays the SSW. The closed forms are Eq. (12) for the PSW and Eq. (14) for the SSW.

# %%
uppers = np.array([0.25, 0.5, 0.75, 1, 1.5, 2, 3, 4]) * inch
lowers = np.array([0.375, 0.5, 0.75, 1, 1.5, 2, 3, 4, 6]) * inch
fig8 = [reflected(stack(u, 25.4e-3))[1] for u in uppers]
fig9 = [reflected(stack(6.35e-3, lo))[1] for lo in lowers]


def tofs(waves, which):
    return np.array([np.nan if getattr(w, which) is None else getattr(w, f"{which}_time_of_flight")
                     for w in waves])


fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
for ax, x, waves, media, label in ((axes[0], uppers, fig8, [stack(u, 25.4e-3) for u in uppers],
                                    "upper (440C) height [mm], on 25.4 mm PTFE"),
                                   (axes[1], lowers, fig9, [stack(6.35e-3, lo) for lo in lowers],
                                    "lower (PTFE) height [mm], under 6.35 mm 440C")):
    th = [theory.predict(chain, m) for m in media]
    ax.plot(x * 1e3, tofs(waves, "psw") * 1e3, "o", color="C3", label="PSW (granwave)")
    ax.plot(x * 1e3, tofs(waves, "ssw") * 1e3, "s", color="C2", label="SSW (granwave)")
    ax.plot(x * 1e3, [t["psw_tof_s"] * 1e3 for t in th], "-", color="C3", label="Eq. (12)")
    ax.plot(x * 1e3, [t["ssw_tof_s"] * 1e3 for t in th], "-", color="C2", label="Eq. (14)")
    ax.set_xlabel(label)
axes[0].set_ylabel("time of flight [ms]")
axes[0].legend()
fig.tight_layout()

# %%
psw8, ssw8 = tofs(fig8, "psw"), tofs(fig8, "ssw")
ratio8 = np.array([w.psw_amplitude_ratio for w in fig8])
assert np.all(np.diff(psw8) < 0)                        # Fig. 8(a): the PSW comes sooner ...
assert np.all(np.diff(ratio8) > 0)                      # Fig. 8(b): ... and stronger
seen = ~np.isnan(ssw8)
assert seen[0] and np.all(np.diff(ssw8[seen]) > 0)      # Fig. 8(c): the SSW comes later, then fades
psw9, ssw9 = tofs(fig9, "psw"), tofs(fig9, "ssw")
assert np.ptp(psw9) / psw9.mean() < 0.025               # Fig. 9(a): PSW spread below 2.5 %
assert np.all(np.diff(ssw9) > 0)                        # Fig. 9(c): a thicker PTFE base delays the SSW

# %% [markdown]
# ## The same composite, solved another way
#
# `gw.LumpedStack` discretises the same column into masses and springs (finite differences), an
# independent check of the delay model. Its difference from the exact solution falls by a factor
# of three to four per halving of the element size: about second order.

# %%
exact, _ = reflected(stack(6.35e-3, 25.4e-3))
f_exact = exact.sensor_force.sel(sensor=7).values
errors = {}
for n in (10, 20, 40):
    lumped = gw.simulate(chain, gw.LumpedStack.from_medium(stack(6.35e-3, 25.4e-3), n),
                         t_end=1.5e-3, record="sensors")
    errors[n] = np.max(np.abs(lumped.sensor_force.sel(sensor=7).values - f_exact)) / f_exact.max()
    print(f"{n:3d} elements per layer: largest difference {errors[n]:.2e} of the peak")
print(f"ratios per halving: {errors[10] / errors[20]:.1f}, {errors[20] / errors[40]:.1f}")
assert errors[40] < 2e-3
assert errors[20] / errors[40] > 2.5                    # converging at about second order
