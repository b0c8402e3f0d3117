"""The one public entry point: :func:`simulate`."""

from __future__ import annotations

import functools
import math
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import xarray as xr

from granwave._validate import positive
from granwave.chain import Chain, Striker
from granwave.media import Rod, Wall
from granwave.results import build_dataset
from granwave.solver import kernels as K
from granwave.solver import rk4 as RK4
from granwave.solver.assembly import Assembly, assemble
from granwave.solver.timestep import (
    METHODS,
    OMEGA_DT_FAIL,
    OMEGA_DT_LIMITS,
    OMEGA_DT_WARN_SPRINGS,
    choose_time_step,
    max_omega_dt,
    step_control,
    time_scales,
)

#: overlap / radius above which Hertz theory is out of its range (warning) or the run is garbage
OVERLAP_WARN = 0.02
OVERLAP_FAIL = 0.2
ENERGY_WARN = 1e-2
ENERGY_FAIL = 0.1
#: a run needing more steps than this is refused before it starts (it would look like a hang)
MAX_STEPS = 2e8


class SimulationError(RuntimeError):
    """A run that diverged or cannot be trusted."""


class UnderResolvedWarning(UserWarning):
    """A run whose time step or physics is near the limit of validity."""


_WARM: set[str] = set()


def _kernel_args(asm: Assembly, dt: float, t_end: float, t_out, rec_bodies, rec_links,
                 cap_factor: int = 1):
    tau_max = float(asm.tau.max()) if asm.tau.size else 0.0
    cap = cap_factor * (int(2 * tau_max / dt) + 8192) if asm.n_layers else 1
    jump_tol = 1e-6 * max(asm.impact_velocity, 1e-3)  # [m/s] smaller wave jumps are not tracked
    return (
        asm.mass, asm.fext, asm.u0, asm.v0, asm.lkind, asm.lk, asm.lgam, asm.lalp,
        asm.n_chain_links, asm.medium_link, asm.clip, asm.term, asm.tk, asm.tgam, asm.talp,
        asm.toff, asm.n_layers, asm.zl, asm.tau, asm.a_st, asm.b_st, asm.utop0, asm.fixed_base,
        cap, jump_tol, dt, t_end, t_out, rec_bodies, rec_links, asm.n_beads + 1,
    )


def warm_up(method: str = "verlet") -> float:
    """Compile (or load from the on-disk cache) a kernel; returns the seconds it took."""
    if method in _WARM:
        return 0.0
    t0 = time.perf_counter()
    t_out = np.linspace(0, 1e-6, 3)
    if method == "rk4":
        asm = assemble(Chain.uniform(2), Wall("steel_440c"), Striker(velocity=0.1))
        RK4.integrate_rk4(*RK4.kernel_args(asm, 1e-7, 1e-6, t_out, np.arange(3), np.arange(1, 4),
                                           True))
    else:
        asm = assemble(Chain.uniform(2), Rod("steel_440c", 0.01, 0.01), Striker(velocity=0.1))
        K.integrate(*_kernel_args(asm, 1e-7, 1e-6, t_out, np.arange(3), np.arange(1, 4)))
    _WARM.add(method)
    return time.perf_counter() - t0


@dataclass(frozen=True)
class PreparedRun:
    """A validated run made ready for the kernel (everything before the integration)."""

    chain: Chain
    medium: object
    striker: Striker
    asm: Assembly
    dt: float
    dt_auto: float
    accuracy: float
    t_end: float
    output_interval: float
    t_out: np.ndarray
    sensors: tuple[int, ...]
    rec_bodies: np.ndarray
    rec_links: np.ndarray
    options: dict
    method: str = "verlet"
    #: omega * h of the RK4 step control (0: fixed steps of dt; else dt is the largest step)
    step_control: float = 0.0

    @property
    def kernel_args(self) -> tuple:
        return self.kernel_args_with()

    def rk4_args(self, full_record: bool = True) -> tuple:
        """Arguments of :func:`granwave.solver.rk4.integrate_rk4` (``method="rk4"``)."""
        return RK4.kernel_args(self.asm, self.dt, self.t_end, self.t_out, self.rec_bodies,
                               self.rec_links, full_record, step_control=self.step_control)

    def kernel_args_with(self, cap_factor: int = 1) -> tuple:
        """Kernel arguments; ``cap_factor`` enlarges the wave-history buffer of delay media."""
        return _kernel_args(self.asm, self.dt, self.t_end, self.t_out, self.rec_bodies,
                            self.rec_links, cap_factor)


@dataclass(frozen=True)
class RunCheck:
    """What the post-run checks found: energy balance, stability margins and warnings."""

    energy_balance_error: float
    omega_dt: float
    omega_dt_medium: float
    warnings: tuple[str, ...]


@functools.lru_cache(maxsize=64)
def _sample_times(t_end: float, output_interval: float) -> np.ndarray:
    """The output times: every output_interval from 0, and always t_end last."""
    n_out = int(math.floor(t_end / output_interval + 1e-9)) + 1
    t_out = np.minimum(np.arange(n_out) * output_interval, t_end)
    if t_out[-1] < t_end * (1 - 1e-12):  # the record always ends at t_end
        t_out = np.append(t_out, t_end)
    return t_out


def prepare_run(
    chain: Chain | None = None,
    medium=None,
    *,
    striker: Striker | None = None,
    t_end: float = 1.5e-3,
    dt: float | None = None,
    accuracy: float = 1e-4,
    output_interval: float | None = None,
    sensors: Sequence[int] = (7,),
    gravity: bool | float = True,
    initial: str = "static",
    precompression: float = 0.0,
    clip: bool = True,
    record: str = "all",
    method: str = "verlet",
) -> PreparedRun:
    """Validate the options of :func:`simulate` and assemble the run (no integration)."""
    chain = Chain.uniform() if chain is None else chain
    medium = Wall("steel_440c") if medium is None else medium
    striker = Striker() if striker is None else striker
    t_end = positive("t_end", t_end, "s")
    if dt is not None:
        dt = positive("dt", dt, "s")
    accuracy = positive("accuracy", accuracy)
    if accuracy > 0.1:
        raise ValueError(f"accuracy must be <= 0.1, got {accuracy!r}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if record not in ("all", "sensors"):
        raise ValueError(f"record must be 'all' or 'sensors', got {record!r}")
    if any(int(s) != s for s in sensors):
        raise ValueError(f"sensors must be bead numbers (integers), got {tuple(sensors)!r}")
    sensors = tuple(int(s) for s in sensors)
    for s in sensors:
        if not 1 <= s <= chain.n_beads:
            raise ValueError(
                f"sensor index {s} out of range: sensors are beads 1..{chain.n_beads} "
                "(1-based from the struck end, striker not counted)"
            )
    asm = assemble(chain, medium, striker, gravity=gravity, initial=initial,
                   precompression=precompression, clip=clip)
    if method == "rk4" and not RK4.supports(asm):
        raise ValueError(
            f"method 'rk4' integrates a chain on a wall; this medium "
            f"({type(medium).__name__}) needs method 'verlet'")
    ts = time_scales(asm)
    dt_auto = choose_time_step(asm, accuracy, method, ts)
    control = 0.0
    if dt is None:
        dt = dt_auto
        if method == "rk4":  # the step follows the contacts, at most h_max
            control, dt = step_control(ts, accuracy, method)
    if "layer_transit" in ts and dt > ts["layer_transit"]:
        raise ValueError(
            f"dt = {dt:.3g} s exceeds the shortest layer transit time {ts['layer_transit']:.3g} s; "
            f"use dt <= {0.5 * ts['layer_transit']:.3g} s"
        )
    if "element_transit" in ts and dt > ts["element_transit"]:
        raise ValueError(
            f"dt = {dt:.3g} s exceeds the lumped element transit time "
            f"{ts['element_transit']:.3g} s (unstable); "
            f"use dt <= {0.5 * ts['element_transit']:.3g} s"
        )
    if "dashpot_time" in ts and dt > ts["dashpot_time"]:
        raise ValueError(
            f"dt = {dt:.3g} s exceeds the dashpot time mass/gamma = {ts['dashpot_time']:.3g} s "
            f"(the explicit dashpot is unstable); use dt <= {0.05 * ts['dashpot_time']:.3g} s"
        )
    if t_end / dt > MAX_STEPS:
        limiting = min((k for k in ts if ts[k] < math.inf), key=lambda k: ts[k])
        raise ValueError(
            f"dt = {dt:.3g} s would take {t_end / dt:.3g} steps (limit {MAX_STEPS:.0e}): the "
            f"shortest time scale is the {limiting.replace('_', ' ')} ({ts[limiting]:.3g} s); "
            "check the masses, stiffnesses and damping, or shorten t_end"
        )
    if output_interval is None:
        output_interval = min(0.5e-6, t_end / 200)
    output_interval = positive("output_interval", output_interval, "s")
    t_out = _sample_times(t_end, output_interval).copy()
    n = chain.n_beads
    if record == "all":
        rec_bodies = np.arange(n + 1)
        rec_links = np.arange(1, n + 2)
    else:
        keep = sorted({0, n, *sensors})
        rec_bodies = np.array(keep, dtype=np.int64)
        rec_links = np.array(sorted({n + 1, *sensors, *(s + 1 for s in sensors)}), dtype=np.int64)
    options = {"gravity": gravity, "initial": initial, "precompression": precompression,
               "clip": bool(clip), "record": record}
    return PreparedRun(chain, medium, striker, asm, dt, dt_auto, accuracy, t_end,
                       output_interval, t_out, sensors, rec_bodies, rec_links, options, method,
                       control)


def check_run(prep: PreparedRun, stats, max_overlap, f, e) -> RunCheck:
    """The post-run checks: raise :class:`SimulationError` for garbage, collect the warnings."""
    asm = prep.asm
    _raise_for_status(prep, stats)
    omega_dt, omega_dt_springs = max_omega_dt(asm, max_overlap, prep.dt)
    if prep.step_control:  # the step followed the contacts: the kernel's own largest omega * h
        omega_dt = float(stats[8])
    finite = bool(np.all(np.isfinite(f)) and np.all(np.isfinite(e)))
    # overlap / the smaller radius of the two bodies (a wall or medium top counts as infinite)
    r_below = np.append(asm.radii[1:], math.inf)
    ratio = float(np.max(max_overlap[1:] / np.minimum(asm.radii, r_below)))
    # relative to the impact energy, or to the largest mechanical energy of the chain when gravity
    # does more work than the impact (a very gentle striker)
    scale = max(0.5 * asm.mass[0] * asm.impact_velocity**2, float(np.max(e[:, 0] + e[:, 1])))
    etot = e.sum(axis=1)
    balance = float(np.max(np.abs(etot - etot[0])) / scale) if scale > 0 else 0.0
    return judge_run(prep, stats, omega_dt, omega_dt_springs, finite, ratio, balance)


def step_taken(prep: PreparedRun, stats) -> float:
    """The time step of a run: dt, or the largest step where the step followed the contacts."""
    return float(stats[9]) if prep.step_control else float(prep.dt)


def _raise_for_status(prep: PreparedRun, stats) -> None:
    """Raise for a run the kernel stopped (chattering contact, non-finite state)."""
    status, t_stop = stats[4], stats[5]
    dt, dt_auto = prep.dt, prep.dt_auto
    if status == 2:
        within = ("in one step" if not prep.step_control else
                  f"plus two per contact within {dt:.3g} s (the largest step)")
        raise SimulationError(
            f"a contact chattered (more than 200 openings/closings {within}) at t = "
            f"{t_stop:.6g} s: the dashpot is too strong for this dt or the contact is grazing. "
            f"Use a smaller dt (automatic choice: {dt_auto:.3g} s) or less damping."
        )
    if status != 0:
        raise SimulationError(
            f"non-finite state at t = {t_stop:.6g} s (dt = {dt:.3g} s): the run diverged. "
            f"Use a smaller dt (automatic choice: {dt_auto:.3g} s) or check the inputs."
        )


def judge_run(prep: PreparedRun, stats, omega_dt: float, omega_dt_springs: float, finite: bool,
              ratio: float, balance: float) -> RunCheck:
    """The verdicts of :func:`check_run` from its numbers (also used by the compiled batch path).

    ``ratio``: largest overlap / smaller radius; ``balance``: energy balance error.
    """
    dt, dt_auto = prep.dt, prep.dt_auto
    bp_dropped, t_stop, hist_over, ev_over = stats[3], stats[5], stats[6], stats[7]
    warn: list[str] = []
    _raise_for_status(prep, stats)  # (again, for callers that come here directly)
    if omega_dt_springs > OMEGA_DT_FAIL:
        raise SimulationError(
            f"time step too large for the lumped medium: omega*dt reached {omega_dt_springs:.3g} "
            f"(unstable above 2); use dt <= {dt * 0.5 / omega_dt_springs:.3g} s")
    if omega_dt_springs > OMEGA_DT_WARN_SPRINGS:
        warn.append(f"lumped medium near its stability limit: omega*dt = {omega_dt_springs:.3g}")
    if not finite:
        raise SimulationError(
            f"non-finite outputs although the run reached t = {t_stop:.6g} s; please report this")
    if hist_over:
        raise SimulationError("wave history buffer overflow (too many tracked wave jumps within one "
                              "transit time); please report this configuration")
    if bp_dropped:
        warn.append("more wave jumps than the breakpoint table holds: some were not tracked and "
                    "the delay media are only first order near them")
    omega_warn, omega_fail, omega_limit = OMEGA_DT_LIMITS[prep.method]
    if omega_dt > omega_fail:
        raise SimulationError(
            f"time step too large for the contact stiffness: omega*dt reached {omega_dt:.3g} "
            f"({prep.method} is unstable above {omega_limit:g}). Use dt <= "
            f"{dt * omega_warn / omega_dt:.3g} s for stability; the automatic step for accuracy "
            f"{prep.accuracy:g} is {dt_auto:.3g} s."
        )
    if omega_dt > omega_warn:
        warn.append(f"under-resolved contacts: omega*dt reached {omega_dt:.3g}; results are "
                    f"inaccurate. Use dt <= {dt * 0.1 / omega_dt:.3g} s.")
    if ev_over:
        warn.append("more than 200 contact events in one step (chattering contact); results "
                    "near that time are approximate")
    if ratio > OVERLAP_FAIL:
        raise SimulationError(
            f"overlap reached {ratio:.2%} of a bead radius: far outside Hertz contact; the "
            "impact is too strong or the medium too soft for this model"
        )
    if ratio > OVERLAP_WARN:
        warn.append(f"overlap reached {ratio:.2%} of a bead radius: beyond the small-strain range "
                    "of Hertz theory")
    if balance > ENERGY_FAIL:
        raise SimulationError(
            f"energy balance error {balance:.2e} of the impact energy: the run is garbage. Use a "
            f"smaller dt (automatic choice: {dt_auto:.3g} s) or a smaller accuracy target."
        )
    if balance > ENERGY_WARN:
        warn.append(f"energy balance error {balance:.2e} of the impact energy: under-resolved "
                    "run; lower dt or accuracy")
    return RunCheck(balance, omega_dt, omega_dt_springs, tuple(warn))


def describe_run(prep: PreparedRun) -> dict:
    """The configuration of a run, as plain JSON-able data (the ``config`` attribute)."""
    chain, striker, asm = prep.chain, prep.striker, prep.asm
    return {
        "chain": chain.to_dict(),
        "striker": striker.to_dict(chain) if chain.n_beads else {
            "velocity_m_per_s": striker.impact_velocity(),
            "material": striker.material.name, "radius_m": striker.radius},
        "medium": prep.medium.to_dict(),
        "t_end_s": prep.t_end,
        "output_interval_s": prep.output_interval,
        "sensors": list(prep.sensors),
        "gravity_m_per_s2": float(asm.fext[0] / asm.mass[0]),
        "initial": prep.options["initial"],
        "precompression_N": prep.options["precompression"],
        "clip": prep.options["clip"],
        "record": prep.options["record"],
        "method": prep.method,
    }


def describe_assembly(prep: PreparedRun) -> dict:
    """Run attributes that follow from the model alone (impact, static load, masses)."""
    asm = prep.asm
    return {
        "impact_velocity_m_per_s": asm.impact_velocity,
        "impact_energy_J": 0.5 * asm.mass[0] * asm.impact_velocity**2,
        "static_medium_load_N": asm.static_load,
        "medium_kind": prep.medium.to_dict()["kind"],
        "striker_mass_kg": float(asm.mass[0]),
        "bead_mass_kg": float(asm.mass[1]) if prep.chain.n_beads else float(asm.mass[0]),
    }


def simulate(
    chain: Chain | None = None,
    medium=None,
    *,
    striker: Striker | None = None,
    t_end: float = 1.5e-3,
    dt: float | None = None,
    accuracy: float = 1e-4,
    output_interval: float | None = None,
    sensors: Sequence[int] = (7,),
    gravity: bool | float = True,
    initial: str = "static",
    precompression: float = 0.0,
    clip: bool = True,
    record: str = "all",
    method: str = "verlet",
) -> xr.Dataset:
    """Simulate a striker impact on a granular chain resting on a linear elastic medium (Eq. 1).

    Parameters
    ----------
    chain : Chain, optional
        Default: the paper's 20 beads of 440C steel, R = 4.76 mm, gamma_c = 4.582 kg/s.
    medium : Wall, Rod, LayeredStack or LumpedStack, optional
        Default: a 440C steel wall with its Table 2 damping.
    striker : Striker, optional
        Default: identical to bead 1, dropped from 1 cm.
    t_end : float
        Simulated time after the impact [s].
    dt : float, optional
        Time step [s], fixed; by default chosen from the contact time scales for ``accuracy``
        (``method="rk4"``: the step then follows the stiffest contact, see
        :mod:`granwave.solver.rk4`; the ``dt_s`` attribute is the largest step taken).
    accuracy : float
        Target relative error of the sensor force (of its peak, over the record) when ``dt`` is
        automatic. Calibrated on damped chains; with no damping at all the paper's case comes out
        at 1.4x (rk4) to 1.9x (Verlet) the target: ask for half of it there.
    output_interval : float, optional
        Sampling interval of the outputs [s] (default 0.5 us, or t_end / 200 if that is smaller).
    sensors : sequence of int
        Instrumented beads, 1-based from the struck end (striker not counted).
    gravity : bool or float
        Gravity along the chain (True: 9.80665 m/s^2; a number sets g).
    initial : {"static", "touching"}
        "static": beads in static equilibrium under gravity and precompression (the default, since
        a vertical chain has settled before the impact); "touching": all contacts at zero overlap.
    precompression : float
        Static force on bead 1 [N].
    clip : bool
        If True (default) a contact force never pulls: F = max(A delta^1.5 + gamma d(delta)/dt, 0).
        False is the literal Eq. (1), whose dashpot pulls while a contact opens.
    record : {"all", "sensors"}
        Record every bead and contact, or only the sensors, the last bead and their contacts.
    method : {"verlet", "rk4"}
        "verlet" (default): second-order velocity Verlet, every medium. "rk4": fourth-order
        Runge-Kutta (:mod:`granwave.solver.rk4`) for a chain on a wall: the same
        accuracy with far fewer force evaluations (what sweeps use).

    Returns
    -------
    xarray.Dataset
        Variables ``displacement``, ``velocity`` (time, bead), ``contact_force`` (time, contact),
        ``sensor_force`` (time, sensor), ``medium_displacement``, ``medium_force``, the energies and
        ``energy_total``; run statistics and the full configuration in the attributes.
    """
    prep = prepare_run(
        chain, medium, striker=striker, t_end=t_end, dt=dt, accuracy=accuracy,
        output_interval=output_interval, sensors=sensors, gravity=gravity, initial=initial,
        precompression=precompression, clip=clip, record=record, method=method,
    )
    compile_s = warm_up(method)
    t0 = time.perf_counter()
    if method == "rk4":
        u, v, f, top, e, e_steps, stats, max_overlap = RK4.integrate_rk4(*prep.rk4_args())
    else:
        for cap_factor in (1, 8, 64):  # many tracked wave jumps (layered stacks) need more history
            u, v, f, top, e, stats, max_overlap = K.integrate(*prep.kernel_args_with(cap_factor))
            if not stats[6]:
                break
        e_steps = e
    wall_s = time.perf_counter() - t0
    check = check_run(prep, stats, max_overlap, f, e_steps)
    for message in check.warnings:
        warnings.warn(message, UnderResolvedWarning, stacklevel=2)

    asm = prep.asm
    config = {**describe_run(prep), "dt_s": prep.dt, "step_control": prep.step_control,
              "accuracy": prep.accuracy}
    steps, events, n_bp = stats[0], stats[1], stats[2]
    run_attrs = {
        "method": prep.method,
        "dt_s": step_taken(prep, stats),
        "step_control": prep.step_control,
        "steps": int(steps),
        "contact_events": int(events),
        "delay_breakpoints": int(n_bp),
        "max_omega_dt": float(check.omega_dt),
        "max_omega_dt_medium": float(check.omega_dt_medium),
        "wall_time_s": wall_s,
        "compile_time_s": compile_s,
        "energy_balance_error": check.energy_balance_error,
        "max_medium_overlap_m": float(max_overlap[asm.medium_link]),
        **describe_assembly(prep),
    }
    return build_dataset(
        t=prep.t_out, bodies=prep.rec_bodies, u=u, v=v, contacts=prep.rec_links, f=f,
        sensors=prep.sensors, top=top, energies=e, config=config, run_attrs=run_attrs,
    )


__all__ = ["PreparedRun", "RunCheck", "SimulationError", "UnderResolvedWarning", "check_run",
           "judge_run",
           "prepare_run", "simulate", "warm_up"]
