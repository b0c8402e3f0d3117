"""The one public entry point: :func:`simulate`."""

from __future__ import annotations

import functools
import math
import time
import warnings
from dataclasses import dataclass

import numpy as np

from granwave.core import layout as L
from granwave.core.budget import MAX_RECORD_BYTES, check_memory, state_bytes
from granwave.core.errors import InputError, PlasticityWarning, SimulationError, UnderResolvedWarning
from granwave.core.lazy import lazy_module
from granwave.model.chain import Chain, Striker
from granwave.model.media import LayeredStack, LumpedStack, Rod, Wall
from granwave.model.options import RunOptions, check_sensor_list
from granwave.model.run import Run
from granwave.model.yielding import (
    contact_yields,
    onset_velocities,
    yield_attributes,
    yield_message,
    yield_summary,
)
from granwave.results import build_dataset
from granwave.results.sensors import attach
from granwave.solver.assembly import Assembly, assemble
from granwave.solver.estimate import RunEstimate, RunProgress, check_fits, estimate_run
from granwave.solver.methods import Method, RunStats, resolve_method
from granwave.solver.methods import warm_up as _warm_up
from granwave.solver.timestep import OMEGA_DT_FAIL, OMEGA_DT_WARN_SPRINGS, max_omega_dt, time_scales

xr = lazy_module("xarray")  # (lazy: xarray with pandas costs ~0.4 s at import; a fit may build no Dataset)

#: overlap / radius above which Hertz theory is out of its range (warning) or the run is garbage
OVERLAP_WARN = 0.02
OVERLAP_FAIL = 0.2
ENERGY_WARN = 1e-2
ENERGY_FAIL = 0.1
#: a run needing more steps than this is refused before it starts (it would look like a hang)
MAX_STEPS = 2e8
#: a run whose outputs would take more memory than this is refused before it starts [bytes]
#: (and one that this machine cannot hold: :mod:`granwave.solver.estimate`)
MAX_OUTPUT_BYTES = MAX_RECORD_BYTES


def warm_up(method: str = "auto") -> float:
    """Compile (or load from the on-disk cache) the kernels; returns the seconds it took."""
    return _warm_up(method)


@dataclass(frozen=True)
class PreparedRun:
    """A validated run made ready for the kernel (everything before the integration)."""

    chain: Chain
    medium: object
    striker: Striker
    asm: Assembly
    options: RunOptions
    method: Method
    dt: float
    dt_auto: float
    output_interval: float
    t_out: np.ndarray
    rec_bodies: np.ndarray
    rec_links: np.ndarray
    #: omega * h of the RK4 step control (0: fixed steps of dt; else dt is the largest step)
    step_control: float = 0.0
    #: its memory and wall time, estimated before it runs (:mod:`granwave.solver.estimate`)
    estimate: RunEstimate | None = None

    @property
    def t_end(self) -> float:
        return self.options.t_end

    @property
    def accuracy(self) -> float:
        return self.options.accuracy

    @property
    def sensors(self) -> tuple[int, ...]:
        return self.options.sensors

    def kernel_args(self, full_record: bool = True) -> tuple:
        """The arguments of this run's compiled kernel."""
        return self.method.kernel_args(self, full_record)

    def min_dynamic_force(self, sensor: int) -> float:
        """What gravity alone makes at bead ``sensor`` [N] (the mean of its two contacts carries
        the weight of the beads above); five times that when the chain starts touching (its
        settling under its weight overshoots the static force several times). The impact's
        dynamic force must exceed it (rule 1 of :mod:`granwave.metrics.rules`)."""
        asm = self.asm
        g = float(asm.fext[0] / asm.mass[0])
        beads = asm.mass[1 : sensor + 1]
        preload = g * (float(beads[:-1].sum()) + float(beads.sum())) / 2.0
        return preload * (5.0 if self.options.initial == "touching" else 1.0)

    def travel_ratio(self, sensor: int) -> float:
        """The earliest reflection over the incident time at ``sensor`` (rule 2 of
        :mod:`granwave.metrics.rules`): half of (N - s) / s."""
        return 0.5 * (self.chain.n_beads - sensor) / sensor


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


def _model(name: str, value, kind: type, hint: str):
    if not isinstance(value, kind):
        swapped = " (arguments swapped? the order is chain, medium, striker, options)" \
            if type(value).__name__ in ("Wall", "Rod", "LayeredStack", "LumpedStack", "Chain",
                                        "Striker") else ""
        raise InputError(f"{name} must be a {hint}, got {type(value).__name__}{swapped}")
    return value


def _medium(medium):
    kinds = (Wall, Rod, LayeredStack, LumpedStack)
    if not isinstance(medium, kinds):
        hint = " (a material name? use granwave.Wall(name))" if isinstance(medium, str) else ""
        raise InputError(f"medium must be a Wall, Rod, LayeredStack or LumpedStack, got "
                         f"{type(medium).__name__}{hint}")
    return medium


def run_options(options: RunOptions | None = None, **overrides) -> RunOptions:
    """``options`` (default :class:`RunOptions`) with ``overrides`` applied."""
    if options is None:
        options = RunOptions()
    elif not isinstance(options, RunOptions):
        raise InputError(f"options must be a granwave.RunOptions, got {type(options).__name__}")
    if "sensors" in overrides and isinstance(overrides["sensors"], (int, float)):
        overrides["sensors"] = (overrides["sensors"],)
    return options.replace(**overrides) if overrides else options


def _refuse_crushed(asm: Assembly) -> None:
    """Refuse a static start whose own weight and precompression already press a contact past
    :data:`OVERLAP_FAIL` of a bead radius: the run would be refused after it (a long chain under
    gravity: 10^7 steel beads of 4.76 mm, 28 % at the lowest contact)."""
    n = asm.n_beads
    if n < 1:
        return
    u0, r = asm.u0, asm.radii
    # contacts 2..N and the medium's (the top of a lumped medium is its first node)
    overlap = u0[1:n + 1].copy()
    overlap[:-1] -= u0[2:n + 1]
    overlap[-1] -= u0[n + 1] if asm.n_bodies > n + 1 else asm.utop0
    radius = r[1:n + 1].copy()
    np.minimum(radius[:-1], r[2:n + 1], out=radius[:-1])
    ratio = np.divide(overlap, radius, out=overlap)
    if ratio.max() > OVERLAP_FAIL:
        k = int(np.argmax(ratio))
        where = "its contact with the medium" if k == n - 1 else f"contact {k + 2:,}"
        raise InputError(
            f"at rest, the chain's own weight (and any precompression) presses {where} to "
            f"{ratio[k]:.0%} of a bead radius, far outside Hertz contact (at most {OVERLAP_FAIL:.0%}: "
            "the run would be refused after it): use fewer beads (chain.beads), less gravity or "
            "precompression")


def prepare_run(
    chain: Chain | Run | None = None,
    medium=None,
    striker: Striker | None = None,
    options: RunOptions | None = None,
    **overrides,
) -> PreparedRun:
    """Validate the inputs of :func:`simulate` and assemble the run (no integration)."""
    if isinstance(chain, Run):  # simulate(run, **overrides): the record's models and options
        if medium is not None or striker is not None or options is not None:
            raise InputError("simulate(run, ...): a Run carries its medium, striker and options; "
                             "give the other changes as keyword overrides")
        chain, medium, striker, options = chain.chain, chain.medium, chain.striker, chain.options
    chain = Chain.uniform() if chain is None else _model("chain", chain, Chain, "granwave.Chain")
    medium = Wall("steel_440c") if medium is None else _medium(medium)
    striker = Striker() if striker is None else _model(
        "striker", striker, Striker, "granwave.Striker (e.g. Striker(velocity=0.44))")
    opts = run_options(options, **overrides)
    if chain.n_beads == 0 and opts.sensors:  # the single-ball test has no sensor
        opts = opts.replace(sensors=())
    check_sensor_list(opts.sensors, chain.n_beads, opts.record)  # (a run file's own check)
    # (a chain not made by Chain.uniform: its state alone, before it is assembled)
    check_memory(state_bytes(chain.n_beads + 1), f"a run of {chain.n_beads:,} beads",
                 "use fewer beads")
    for s in opts.sensors:
        if not 1 <= s <= chain.n_beads:
            raise InputError(
                f"sensor {s} out of range: sensors are beads 1..{chain.n_beads} "
                "(1-based from the struck end, striker not counted)" if chain.n_beads else
                f"sensor {s}: a chain of 0 beads has no sensor (give sensors=())")
    asm = assemble(chain, medium, striker, gravity=opts.gravity, initial=opts.initial,
                   precompression=opts.precompression, clip=opts.clip)
    _refuse_crushed(asm)
    method = resolve_method(opts.method, asm, medium, opts.accuracy)
    ts = time_scales(asm)
    plan = method.step_plan(asm, opts.accuracy, ts, opts.dt)
    dt = plan.dt
    if "layer_transit" in ts and dt > ts["layer_transit"]:
        raise InputError(
            f"dt = {dt:.3g} s exceeds the shortest layer transit time {ts['layer_transit']:.3g} s; "
            f"use dt <= {0.5 * ts['layer_transit']:.3g} s"
        )
    if "element_transit" in ts and dt > ts["element_transit"]:
        raise InputError(
            f"dt = {dt:.3g} s exceeds the lumped element transit time "
            f"{ts['element_transit']:.3g} s (unstable); "
            f"use dt <= {0.5 * ts['element_transit']:.3g} s"
        )
    if "dashpot_time" in ts and dt > ts["dashpot_time"]:
        raise InputError(
            f"dt = {dt:.3g} s exceeds the dashpot time mass/gamma = {ts['dashpot_time']:.3g} s "
            f"(the explicit dashpot is unstable); use dt <= {0.05 * ts['dashpot_time']:.3g} s"
        )
    t_end = opts.t_end
    if t_end / dt > MAX_STEPS:
        limiting = min((k for k in ts if ts[k] < math.inf), key=lambda k: ts[k])
        raise InputError(
            f"dt = {dt:.3g} s would take {t_end / dt:.3g} steps (limit {MAX_STEPS:.0e}): the "
            f"shortest time scale is the {limiting.replace('_', ' ')} ({ts[limiting]:.3g} s); "
            "check the masses, stiffnesses and damping (radii in m?), or shorten t_end"
        )
    output_interval = opts.output_interval
    if output_interval is None:
        output_interval = min(0.5e-6, t_end / 200)
    if output_interval > t_end / 2:
        raise InputError(
            f"output_interval = {output_interval:.3g} s gives fewer than 3 samples in t_end = "
            f"{t_end:.3g} s; use output_interval <= {t_end / 2:.3g} s (default 0.5 µs)")
    n = chain.n_beads
    if opts.record == "all":
        rec_bodies = np.arange(n + 1)
        rec_links = np.arange(1, n + 2)
    else:
        keep = sorted({0, n, *opts.sensors})
        rec_bodies = np.array(keep, dtype=np.int64)
        rec_links = np.array(sorted({n + 1, *opts.sensors, *(s + 1 for s in opts.sensors)}),
                             dtype=np.int64)
    n_samples = math.floor(t_end / output_interval + 1e-9) + 2
    columns = 2 * rec_bodies.size + rec_links.size + len(opts.sensors) + 2 + 2 * L.N_ENERGY
    # (the one estimate of a run's memory and time: refused here, shown by simulate(progress=True))
    est = estimate_run(asm.n_bodies, method.kernel(asm), t_end, dt, plan.dt_auto, plan.control, n_samples,
                       columns)
    check_fits(est, output_interval=output_interval, record=opts.record)
    t_out = _sample_times(t_end, output_interval).copy()
    return PreparedRun(chain, medium, striker, asm, opts, method, dt, plan.dt_auto,
                       output_interval, t_out, rec_bodies, rec_links, plan.control, est)


def check_run(prep: PreparedRun, stats: RunStats, max_overlap, f, e) -> RunCheck:
    """The post-run checks: raise :class:`SimulationError` for garbage, collect the warnings."""
    asm = prep.asm
    _raise_for_status(prep, stats)
    omega_dt, omega_dt_springs = max_omega_dt(asm, max_overlap, prep.dt)
    if prep.step_control:  # the step followed the contacts: the kernel's own largest omega * h
        omega_dt = stats.max_omega_h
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
    return stats.max_step if prep.step_control else float(prep.dt)


def _raise_for_status(prep: PreparedRun, stats) -> None:
    """Raise for a run the kernel stopped (chattering contact, non-finite state)."""
    status, t_stop = stats.status, stats.t_stop
    dt, dt_auto = prep.dt, prep.dt_auto
    if status == L.STATUS_CHATTER:
        within = ("in one step" if not prep.step_control else
                  f"plus two per contact within {dt:.3g} s (the largest step)")
        raise SimulationError(
            f"a contact chattered (more than 200 openings/closings {within}) at t = "
            f"{t_stop:.6g} s: the dashpot is too strong for this dt or the contact is grazing. "
            f"Use a smaller dt (automatic choice: {dt_auto:.3g} s) or less damping."
        )
    if status != L.STATUS_OK:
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
    bp_dropped, t_stop = stats.breakpoints_dropped, stats.t_stop
    hist_over, ev_over = stats.history_overflow, stats.event_overflow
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
    m = prep.method
    omega_warn, omega_fail, omega_limit = m.omega_dt_warn, m.omega_dt_fail, m.omega_dt_stable
    if omega_dt > omega_fail:
        raise SimulationError(
            f"time step too large for the contact stiffness: omega*dt reached {omega_dt:.3g} "
            f"({m.name} is unstable above {omega_limit:g}). Use dt <= "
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
        "initial": prep.options.initial,
        "precompression_N": prep.options.precompression,
        "clip": prep.options.clip,
        "record": prep.options.record,
        "method": prep.method.name,
        "method_requested": prep.options.method,
        "sensor_kind": prep.options.sensor_kind,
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


def _checks_said(prep: PreparedRun, check: RunCheck, yields) -> tuple[list[Warning], dict]:
    """The warnings of a run's checks (under-resolution) and of its plasticity onset (one line;
    every contact's figures go to the attributes), and the contacts' onset speeds."""
    found: list[Warning] = [UnderResolvedWarning(message) for message in check.warnings]
    onsets = onset_velocities(yields, prep.asm.impact_velocity)  # (once: the summary, the attributes)
    summary = yield_summary(yields, prep.asm.impact_velocity, elastic=True, onsets=onsets)
    message = yield_message(yields, prep.asm.impact_velocity, summary)
    if message is not None:
        found.append(PlasticityWarning(message, summary))
    return found, onsets


def run_warnings(run: Run, **overrides) -> list[Warning]:
    """The warnings :func:`simulate` gives of ``run`` (its checks', the plasticity onset's), from
    the same integration, without building the result: a fit's check of its best point. Raises
    as :func:`simulate` does (:class:`SimulationError` for a run that fails its checks)."""
    prep = prepare_run(run, **overrides)
    res = prep.method.integrate(prep)  # (its kernel loaded as it runs; warm_up would load its siblings too)
    check = check_run(prep, res.stats, res.max_overlap, res.f, res.energies_steps)
    return _checks_said(prep, check, contact_yields(prep, res.max_overlap))[0]


def simulate(
    chain: Chain | Run | None = None,
    medium=None,
    striker: Striker | None = None,
    options: RunOptions | None = None,
    *,
    progress: bool = False,
    **overrides,
) -> xr.Dataset:
    """Simulate a striker impact on a granular chain resting on a linear elastic medium (Eq. 1).

    Parameters
    ----------
    chain : Chain or Run, optional
        Default: the paper's 20 beads of 440C steel, R = 4.76 mm, gamma_c = 4.582 kg/s. A
        :class:`granwave.config.Run` (a run file's models and options, ``build_run``) instead runs
        that record: ``simulate(run, record="all")`` (``medium``, ``striker`` and ``options`` are
        then not given; ``overrides`` still apply).
    medium : Wall, Rod, LayeredStack or LumpedStack, optional
        Default: a 440C steel wall with its Table 2 damping.
    striker : Striker, optional
        Default: identical to bead 1, dropped from 1 cm.
    options : RunOptions, optional
        How the run is integrated and recorded (default :class:`granwave.RunOptions`).
    **overrides
        Fields of :class:`granwave.RunOptions` that replace those of ``options``: ``t_end`` [s],
        ``dt`` [s] (fixed step; default automatic for ``accuracy``, the relative error of the
        sensor force: with no damping at all the paper's case comes out at 1.4x (rk4) to 1.9x
        (Verlet) the target, ask for half of it there), ``output_interval`` [s], ``sensors``
        (beads, 1-based from the struck end), ``gravity`` [m/s^2] (True: 9.80665, False: 0),
        ``initial`` ("static" | "touching"), ``precompression`` [N], ``clip`` (a dashpot never
        pulls; False: the literal Eq. 1), ``record`` ("sensors": the sensors, the last bead,
        their contacts and the medium; "all": every bead and contact and the energies) and
        ``method``
        ("auto": rk4 on a wall and at accuracy <= 1e-4 on every medium, at a looser one Verlet
        on rods and stacks, and Verlet for a long chain without force jumps at accuracy >= 1e-5:
        :func:`granwave.solver.methods.auto_method`; "verlet"; "rk4") and
        ``sensor_kind`` ("force" | "velocity" | "acceleration" | "base-force":
        :mod:`granwave.results.sensors`).
        A drop height converts to the impact velocity with standard gravity, whatever
        ``gravity`` (give ``Striker(velocity=...)`` to set it directly).
    progress : bool, optional
        Show on stderr, for a run estimated longer than a few seconds, its estimated wall time
        and memory and the elapsed time while it runs (:mod:`granwave.solver.estimate`; the
        command line does by default). Whatever this, a run that cannot fit in memory is refused
        before it starts, naming what to change.

    Returns
    -------
    xarray.Dataset
        Variables ``displacement``, ``velocity`` (time, bead), ``contact_force`` (time, contact),
        ``sensor_force`` (time, sensor), ``sensor_signal`` (time, sensor: what a sensor of
        ``sensor_kind`` measures, :mod:`granwave.results.sensors`), ``medium_displacement``,
        ``medium_force``, and with ``record="all"`` the energies and ``energy_total``; run
        statistics (the energy balance error always) and the full configuration in the
        attributes.
    """
    if not isinstance(progress, bool):
        raise InputError(f"progress must be True or False, got {type(progress).__name__}")
    with RunProgress(progress) as shown:
        given = chain.chain if isinstance(chain, Run) else chain
        shown.preparing((given.n_beads if isinstance(given, Chain) else 20) + 1)
        prep = prepare_run(chain, medium, striker, options, **overrides)
        shown.estimated(prep.estimate)
        compile_s = prep.method.warm_up()
        t0 = time.perf_counter()
        # (the method's routing and retry: the same as a batch's, granwave.solver.batch.run_batch)
        res = prep.method.integrate(prep)
        wall_s = time.perf_counter() - t0
        stats = res.stats
        check = check_run(prep, stats, res.max_overlap, res.f, res.energies_steps)
        yields = contact_yields(prep, res.max_overlap)
    found, onsets = _checks_said(prep, check, yields)
    for w in found:
        warnings.warn(w, stacklevel=2)

    asm = prep.asm
    config = {**describe_run(prep), "dt_s": prep.dt, "step_control": prep.step_control,
              "accuracy": prep.accuracy}
    run_attrs = {
        "method": prep.method.name,
        "kernel": res.kernel,
        "record": prep.options.record,
        "dt_s": step_taken(prep, stats),
        "step_control": prep.step_control,
        "steps": stats.steps,
        "contact_events": stats.events,
        "delay_breakpoints": stats.breakpoints,
        "max_omega_dt": float(check.omega_dt),
        "max_omega_dt_medium": float(check.omega_dt_medium),
        "wall_time_s": wall_s,
        "compile_time_s": compile_s,
        "energy_balance_error": check.energy_balance_error,
        "max_medium_overlap_m": float(res.max_overlap[asm.medium_link]),
        **describe_assembly(prep),
    }
    # the contact nearest to yield and every contact's figures (granwave.model.yielding)
    run_attrs.update(yield_attributes(yields, asm.impact_velocity, onsets))
    if prep.sensors:  # the detection floors of each sensor (granwave.metrics.rules)
        run_attrs["sensor_min_dynamic_force_N"] = [prep.min_dynamic_force(k) for k in prep.sensors]
        run_attrs["sensor_travel_ratio"] = [prep.travel_ratio(k) for k in prep.sensors]
        # (for the acceleration signal, granwave.results.sensors: m a = f above - f below + this)
        run_attrs["sensor_mass_kg"] = [float(asm.mass[k]) for k in prep.sensors]
        run_attrs["sensor_external_force_N"] = [float(asm.fext[k]) for k in prep.sensors]
    run_attrs["sensor_kind"] = prep.options.sensor_kind

    return attach(build_dataset(
        t=prep.t_out, bodies=prep.rec_bodies, u=res.u, v=res.v, contacts=prep.rec_links, f=res.f,
        sensors=prep.sensors, top=res.top,
        energies=res.energies if prep.options.record == "all" else None, config=config,
        run_attrs=run_attrs, u_rest=asm.u0[prep.rec_bodies], top_rest=asm.top_rest,
        initial_overlap=asm.initial_overlaps()[prep.rec_links],
    ))


__all__ = ["PreparedRun", "RunCheck", "SimulationError", "UnderResolvedWarning", "check_run",
           "judge_run", "prepare_run", "run_options", "run_warnings", "simulate", "warm_up"]
