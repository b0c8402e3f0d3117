"""Fig. 4: sensor-7 force over time and wall Young's modulus; the onset of the SSW (Sec. V.A).

The wall is a semi-infinite half-space whose Young's modulus is swept (log-spaced, 1 to 300 GPa by
default) while its Poisson ratio and dashpot stay those of the chosen material (440C steel, Table 2
gamma_w = 34.05 kg/s: the paper does not say which damping its sweep used). The figure marks the
critical modulus of Eq. (2), where A|_w = A|_c, below which the paper expects the last bead to lose
contact with the chain and a secondary solitary wave (SSW) to form.

Two onsets are measured: ``ssw_onset_modulus_pa``, the largest modulus at which the standard
detection rule (:func:`granwave.analysis.detect_waves`, prominence >= 5 % of the incident peak)
finds an SSW, and ``gap_onset_modulus_pa``, the largest modulus at which the last contact (beads N-1
and N) opens during the dynamic wall contact (the mechanism the paper proposes). Each is the
geometric mean of the last modulus with and the first without, scanning from soft to hard.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import xarray as xr

from granwave.analysis import theory, wall_contact_interval
from granwave.model.media import Wall
from granwave.solver.simulate import simulate
from granwave.study.studies import _common as C

NAME = "fig4"
TITLE = "Fig. 4: sensor-7 force surface over time and wall modulus"
N_MODULI = 64
E_MIN, E_MAX = 1e9, 300e9


def default_moduli(n: int = N_MODULI) -> np.ndarray:
    """``n`` log-spaced Young's moduli from 1 GPa to 300 GPa [Pa]."""
    return np.logspace(math.log10(E_MIN), math.log10(E_MAX), int(n))


def run(
    moduli: Sequence[float] | None = None,
    *,
    wall: str = "steel_440c",
    wall_damping: float | None = None,
    setup: C.StudySetup | None = None, quick: bool = False, **keywords,  # (every study's: studies/__init__)
) -> xr.Dataset:
    """Sweep the wall modulus and record the sensor force and the reflected waves.

    Parameters
    ----------
    moduli : sequence of float, optional
        Wall Young's moduli [Pa]; default 64 log-spaced from 1 to 300 GPa (7 with ``quick``).
    wall : str
        Material giving the wall's Poisson ratio and, unless ``wall_damping`` is set, gamma_w.
    wall_damping : float, optional
        gamma_w [kg/s] at every modulus (default: Table 2 value of ``wall``).
    setup, **keywords
        As in :func:`granwave.study.studies.fig3.run`.

    Returns
    -------
    xarray.Dataset
        ``sensor_force(modulus, time)``, per modulus the wave metrics, ``gap_opens`` (1 if the last
        contact opens during the wall contact) and ``min_last_overlap_m``; attributes
        ``critical_modulus_pa`` (Eq. 2), ``ssw_onset_modulus_pa``, ``gap_onset_modulus_pa``.
    """
    setup = C.study_setup(setup, **keywords)
    chain, striker = setup.models()
    sensor = setup.sensor
    opts = setup.run_options(sensors=(sensor,), record="all")
    if moduli is None:
        moduli = default_moduli(7 if quick else N_MODULI)
    moduli = np.sort(np.asarray(moduli, dtype=float))
    base = Wall(wall, damping=wall_damping)
    forces, rows, gaps, min_overlap = [], [], [], []
    time = None
    for e in setup.iterate(moduli, "fig4 moduli"):
        ds = simulate(chain, base.with_contact_modulus(float(e)), striker, opts)
        time = ds.time.values
        forces.append(ds.sensor_force.sel(sensor=sensor).values.astype(np.float32))
        rows.append(C.wave_values(ds, sensor))
        a, b = wall_contact_interval(ds)
        t = ds.time.values
        win = (t >= a) & (t <= (b if np.isfinite(b) else t[-1]))  # (a pulse the record ends in)
        d_min = float(C.last_contact_overlap(ds)[win].min())
        min_overlap.append(d_min)
        gaps.append(int(d_min < -C.GAP_TOLERANCE))
    e_crit = theory.critical_wall_modulus(chain, base)
    data = {
        "sensor_force": C.var(("modulus", "time"), np.array(forces), "N",
                              f"force at bead {sensor}"),
        "gap_opens": C.var(("modulus",), np.array(gaps, dtype=np.int8), "1",
                           "1 if contact N (beads N-1, N) opens during the dynamic wall contact"),
        "min_last_overlap_m": C.var(("modulus",), min_overlap, "m",
                                    "smallest overlap of contact N during the wall contact"),
        "psw_tof_eq10_s": C.var(("modulus",), [
            theory.psw_time_of_flight(chain, base.with_contact_modulus(float(e)), striker, sensor)
            for e in moduli], "s", "PSW time of flight of Eq. (10)"),
        **C.metric_vars(("modulus",), rows),
    }
    coords = {"modulus": ("modulus", moduli, {"units": "Pa", "long_name": "wall Young's modulus"}),
              "time": ("time", time, {"units": "s", "long_name": "time since the striker impact"})}
    has_ssw = np.isfinite(data["ssw_tof_s"].values)
    attrs = {
        "sensor": sensor,
        "wall_material": base.material.name,
        "critical_modulus_pa": e_crit,
        "bead_modulus_pa": chain.materials[-1].youngs_modulus,
        "ssw_onset_modulus_pa": _onset(moduli, has_ssw),
        "gap_onset_modulus_pa": _onset(moduli, np.array(gaps, dtype=bool)),
    }
    config = C.base_config(setup, chain, striker, opts, sensor=sensor, wall=base.to_dict(),
                           moduli_pa=moduli.tolist())
    return C.study_dataset(NAME, TITLE, data, coords, config=config, attrs=attrs)


def _onset(moduli: np.ndarray, flag: np.ndarray) -> float:
    """Geometric mean of the largest modulus with ``flag`` and the next larger one (NaN if none)."""
    idx = np.nonzero(flag)[0]
    if idx.size == 0:
        return math.nan
    i = int(idx.max())
    if i == moduli.size - 1:
        return float(moduli[i])
    return float(math.sqrt(moduli[i] * moduli[i + 1]))


def metrics(ds: xr.Dataset) -> dict:
    """The quantities compared with the paper (keys of ``paper_values.toml``)."""
    e = ds.modulus.values
    return {
        "incident_time_s": float(np.median(ds.incident_time_s.values)),
        "ssw_onset_modulus_pa": float(ds.attrs["ssw_onset_modulus_pa"]),
        "gap_onset_modulus_pa": float(ds.attrs["gap_onset_modulus_pa"]),
        "critical_modulus_pa": float(ds.attrs["critical_modulus_pa"]),
        "critical_fraction": float(ds.attrs["critical_modulus_pa"]) / float(
            ds.attrs["bead_modulus_pa"]),
        "psw_tof_decreases_with_modulus": C.monotonic(ds.psw_tof_s.values[np.argsort(e)],
                                                      increasing=False),
    }


def plot(ds: xr.Dataset):
    """Fig. 4: the force surface (time x log modulus) with Eq. (2) and the detected onsets."""
    plt = C.plt()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 4.8), constrained_layout=True,
                                  gridspec_kw={"width_ratios": [3, 1.2]}, sharey=True)
    t_ms = ds.time.values * 1e3
    e_gpa = ds.modulus.values / 1e9
    f = ds.sensor_force.values
    mesh = ax.pcolormesh(t_ms, e_gpa, f, shading="nearest", cmap="viridis", rasterized=True)
    fig.colorbar(mesh, ax=ax, label="force at bead 7 [N]", pad=0.01)
    ax.set_yscale("log")
    ax.set_xlabel("time since impact [ms]")
    ax.set_ylabel("wall Young's modulus [GPa]")
    e_crit = float(ds.attrs["critical_modulus_pa"]) / 1e9
    onset = float(ds.attrs["ssw_onset_modulus_pa"]) / 1e9
    gap = float(ds.attrs["gap_onset_modulus_pa"]) / 1e9
    for a in (ax, ax2):
        a.axhline(e_crit, color="w" if a is ax else "k", ls="--", lw=1.2)
    ax.text(t_ms[-1] * 0.98, e_crit * 1.06, f"Eq. (2) critical modulus {e_crit:.0f} GPa",
            color="w", ha="right", va="bottom", fontsize=8)
    if math.isfinite(onset):
        ax.axhline(onset, color="tab:orange", ls=":", lw=1.5)
        ax.text(t_ms[-1] * 0.98, onset * 1.06, f"SSW detected below {onset:.0f} GPa",
                color="tab:orange", ha="right", va="bottom", fontsize=8)
    ax.plot(ds.psw_time_s.values * 1e3, e_gpa, "r.", ms=2, label="PSW peak")
    ax.plot(ds.ssw_time_s.values * 1e3, e_gpa, ".", color="tab:orange", ms=2, label="SSW peak")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("(a) force at bead 7", fontsize=10, loc="left")
    ax2.plot(ds.psw_ratio.values, e_gpa, "r-", label="PSW")
    ax2.plot(ds.ssw_ratio.values, e_gpa, "-", color="tab:orange", label="SSW")
    if math.isfinite(gap):
        ax2.axhline(gap, color="tab:purple", ls="-.", lw=1.0)
        ax2.text(0.02, gap * 1.06, f"contact N opens\nbelow {gap:.0f} GPa", color="tab:purple",
                 fontsize=7, va="bottom")
    ax2.set_xlabel("amplitude ratio")
    ax2.set_title("(b) reflected / incident", fontsize=10, loc="left")
    ax2.legend(loc="lower right", fontsize=8)
    ax2.set_xlim(0, 1)
    fig.suptitle("Fig. 4 (granwave): formation of primary and secondary reflected waves",
                 fontsize=11)
    return fig
