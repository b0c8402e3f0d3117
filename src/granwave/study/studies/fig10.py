"""Fig. 10: a 28-bead chain on a steel wall, force at every even bead (Appendix, Eq. 15 set-up).

The Appendix fits the chain damping gamma_c to force histories measured at beads 2, 4, ..., 28 of a
28-bead chain on a steel wall (Eq. 15: least squares over the incident waves only). granwave has no
access to the measurements, so besides the simulated profiles this study runs the Eq. (15) fit of
:func:`granwave.analysis.calibration.fit_chain_damping` on granwave's own profiles with seeded Gaussian noise
(a round trip: it checks the fitting pipeline recovers the gamma_c the data were made with, and
shows the size of the statistical error; it is no fit to the paper's experiment).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import xarray as xr

from granwave.analysis import calibration
from granwave.model.media import Wall
from granwave.solver.simulate import simulate
from granwave.study.studies import _common as C

NAME = "fig10"
TITLE = "Fig. 10: 28-bead chain on a steel wall, force at every even bead"
N_BEADS = 28
#: noise added to the profiles for the Eq. (15) round trip [N] (about 1 % of the incident peak)
FIT_NOISE_N = 0.5
FIT_SEED = 20110406
OUTPUT_INTERVAL = 1e-6


def run(
    sensors: Sequence[int] | None = None,
    *,
    wall: str = "steel_440c",
    fit: bool = True,
    noise: float = FIT_NOISE_N,
    setup: C.StudySetup | None = None, quick: bool = False, **keywords,  # (every study's: studies/__init__)
) -> xr.Dataset:
    """Simulate the Appendix chain and, optionally, refit gamma_c to its noisy profiles.

    Parameters
    ----------
    sensors : sequence of int, optional
        Instrumented beads; default every even bead 2 ... N.
    wall : str
        Wall material (Table 2 damping).
    fit : bool
        Run the Eq. (15) round trip (fit over the even beads except the last, whose force includes
        the wall contact).
    noise : float
        Standard deviation of the Gaussian noise added before fitting [N].
    setup, **keywords
        As in :func:`granwave.study.studies.fig3.run`, except that the chain defaults to 28 beads of
        440C, R = 4.76 mm, gamma_c = 4.582 kg/s, the set-up's sensor is unused (``sensors``) and
        the outputs are sampled every 1 us unless the options say otherwise; ``quick`` is unused.

    Returns
    -------
    xarray.Dataset
        ``sensor_force(time, sensor)``, per sensor ``incident_peak_N``, ``incident_time_s`` and
        ``max_force_N``; attributes ``chain_damping_true`` and, with ``fit``,
        ``chain_damping_fit``, ``chain_damping_stderr``, ``fit_t_final_s``.
    """
    del quick
    setup = C.study_setup(setup, **keywords)
    chain, striker = setup.models(N_BEADS)
    if sensors is None:
        sensors = tuple(range(2, chain.n_beads + 1, 2))
    sensors = tuple(int(s) for s in sensors)
    opts = setup.run_options(sensors=sensors, record="sensors", output_interval=OUTPUT_INTERVAL)
    medium = Wall(wall)
    steps = ["simulate"] + (["fit"] if fit else [])
    attrs: dict = {"chain_damping_true": chain.damping.coefficient, "n_beads": chain.n_beads}
    ds = None
    for step in setup.iterate(steps, "fig10"):
        if step == "simulate":
            ds = simulate(chain, medium, striker, opts)
            continue
        fit_beads = tuple(s for s in sensors if s < chain.n_beads)
        rng = np.random.default_rng(FIT_SEED)
        noisy = ds[["sensor_force"]].copy(deep=True)
        noisy["sensor_force"] = noisy.sensor_force + rng.normal(0.0, noise,
                                                                noisy.sensor_force.shape)
        sim_opts = {k: v for k, v in setup.options.items() if k != "output_interval"}
        res = calibration.fit_chain_damping(noisy, beads=fit_beads, chain=chain, medium=medium,
                                            striker=striker, simulate_options=sim_opts)
        attrs.update({"chain_damping_fit": res.gamma, "chain_damping_stderr": res.stderr,
                      "fit_t_final_s": res.t_final, "fit_noise_N": noise,
                      "fit_beads": list(res.beads)})
    rows = [C.wave_values(ds, s) for s in sensors]
    data = {
        "sensor_force": C.var(("time", "sensor"), ds.sensor_force.values, "N",
                              "force at the instrumented bead (mean of its two contacts)"),
        **C.metric_vars(("sensor",), rows, ("incident_peak_N", "incident_time_s")),
        "max_force_N": C.var(("sensor",), ds.sensor_force.max("time").values, "N",
                             "largest force of the record"),
    }
    coords = {"time": ("time", ds.time.values,
                       {"units": "s", "long_name": "time since the striker impact"}),
              "sensor": ("sensor", np.array(sensors),
                         {"units": "1", "long_name": "instrumented bead"})}
    config = C.base_config(setup, chain, striker, opts, sensor=list(sensors),
                           wall=medium.to_dict(), fit=fit, noise_N=noise, seed=FIT_SEED)
    return C.study_dataset(NAME, TITLE, data, coords, config=config, attrs=attrs)


def metrics(ds: xr.Dataset) -> dict:
    """The quantities compared with the paper (keys of ``paper_values.toml``)."""
    sensors = ds.sensor.values
    n = int(ds.attrs["n_beads"])
    peaks = ds.incident_peak_N.values
    inner = sensors < n
    out = {
        "end_spike_largest": bool(n in sensors and float(ds.max_force_N.sel(sensor=n))
                                  > float(np.max(ds.max_force_N.values[inner]))),
        "incident_attenuates": C.monotonic(peaks[inner], increasing=False),
        "incident_attenuation": float(1.0 - peaks[inner][-1] / peaks[inner][0]),
    }
    if "chain_damping_fit" in ds.attrs:
        out["chain_damping_fit"] = float(ds.attrs["chain_damping_fit"])
        out["chain_damping_stderr"] = float(ds.attrs["chain_damping_stderr"])
    return out


def plot(ds: xr.Dataset):
    """Fig. 10: every even bead's force on one time axis (incident, end spike, reflected)."""
    plt = C.plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10.5, 4.3), constrained_layout=True,
                               gridspec_kw={"width_ratios": [2.4, 1]})
    t_ms = ds.time.values * 1e3
    cmap = plt.get_cmap("viridis")
    sensors = ds.sensor.values
    n = int(ds.attrs["n_beads"])
    for k, s in enumerate(sensors):
        color = "tab:red" if s == n else cmap(k / max(len(sensors) - 1, 1))
        a.plot(t_ms, ds.sensor_force.sel(sensor=s).values, color=color,
               lw=1.4 if s == n else 0.9, label=f"bead {s}" if s in (sensors[0], n) else None)
    a.set_xlabel("time since impact [ms]")
    a.set_ylabel("force [N]")
    a.set_title("(a) force profiles at beads 2, 4, ..., 28 (red: last bead)", fontsize=10,
                loc="left")
    a.legend(fontsize=8)
    inner = sensors < n
    b.plot(sensors[inner], ds.incident_peak_N.values[inner], "bo-", ms=4,
           label="incident peak")
    b.set_xlabel("bead")
    b.set_ylabel("incident peak force [N]")
    b.set_title("(b) attenuation of the incident wave", fontsize=10, loc="left")
    if "chain_damping_fit" in ds.attrs:
        b.text(0.03, 0.05, "Eq. (15) round trip on noisy profiles:\n"
               f"gamma_c = {ds.attrs['chain_damping_fit']:.3f} +/- "
               f"{ds.attrs['chain_damping_stderr']:.3f} kg/s\n"
               f"(simulated with {ds.attrs['chain_damping_true']:.3f} kg/s)",
               transform=b.transAxes, fontsize=8)
    b.legend(fontsize=8)
    fig.suptitle("Fig. 10 (granwave): 28-bead chain on a steel wall", fontsize=11)
    return fig
