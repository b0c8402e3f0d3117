"""One batch path: a run and the same run in a batch take the same method, kernel and retry and
give the same metrics.

Set-ups are drawn from a seeded generator (walls, rods, layered and lumped stacks, chains of 0 to
20 beads and long ones of 500 or more; every contact law: linear dashpot, Kuwabara-Kono,
Hunt-Crossley, elastic-plastic; every sensor kind; methods "verlet", "rk4" and "auto"), plus
fixed cases that make sure every kernel is taken and a layered stack whose Verlet wave history
overflows on the first try (so both paths retry). For each, ``summary(simulate(...))`` is
compared with ``run_batch([...])`` (alone, and all the draws in one batch on two threads).

Tolerance: the metrics of Verlet and of rk4's media kernel are computed from bitwise equal
arrays by the same rules: equal to 1e-12 (relative; they come out identical). rk4's wall kernel
runs in the batch in packed rows that compute their metrics in the compiled measure
(:mod:`granwave.metrics.measure`) from the same kernel outputs, with the energy balance summed
over its step-end rows in another order: 1e-12 again, the energy balance error 1e-9 (the
tolerances of ``tests/test_measure.py``'s rk4 batch test). A run that fails fails in both, for
the same reason.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import granwave as gw
from granwave.core.errors import UnderResolvedWarning
from granwave.metrics import scalar_metrics
from granwave.metrics.waves import summary
from granwave.model.media.layered import Layer
from granwave.model.run import Run
from granwave.solver import methods as MT
from granwave.solver.batch import BATCH_PATHS, route, run_batch
from granwave.solver.simulate import prepare_run, simulate

R = 9.525e-3  # the paper's rods and layers [m]
MATERIALS = ("steel_440c", "brass", "ptfe")
SENSOR_KINDS = ("force", "velocity", "acceleration", "base-force")


def _law(rng, name: str):
    return {
        "linear": lambda: gw.LinearDashpot(float(rng.uniform(1.0, 8.0))),
        "kuwabara_kono": lambda: gw.KuwabaraKono(float(rng.uniform(50.0, 400.0))),
        "hunt_crossley": lambda: gw.HuntCrossley(float(rng.uniform(0.05, 0.3))),
        "thornton": lambda: gw.ElasticPlastic(),
    }[name]()


def _medium(rng, kind: str, smooth: bool):
    mat = str(rng.choice(MATERIALS))
    wall_damping = gw.KuwabaraKono(50.0) if smooth else None  # (None: its Table 2 dashpot)
    if kind == "wall":
        return gw.Wall(mat, damping=wall_damping)
    rod = gw.Rod(mat, float(rng.uniform(0.01, 0.1)), R)
    stack = gw.LayeredStack((Layer("steel_440c", float(rng.uniform(4e-3, 8e-3)), R),
                             Layer(mat, float(rng.uniform(0.01, 0.05)), R)))
    if kind == "rod":
        return rod
    if kind == "layered":
        return stack
    return gw.LumpedStack.from_medium(rod if rng.random() < 0.5 else stack, 8)


def _draw(rng) -> Run:
    """One random set-up (short: the incident wave passes the sensor, little more)."""
    long = rng.random() < 0.2
    law = str(rng.choice(["linear", "kuwabara_kono", "hunt_crossley", "thornton"]))
    if long:  # a long chain (the fused Verlet where no force can jump)
        n, medium_kind = int(rng.integers(500, 700)), "wall"
        law = str(rng.choice(["kuwabara_kono", "hunt_crossley", "linear"]))
    else:
        n = int(rng.choice([2, 5, 10, 20]))
        medium_kind = str(rng.choice(["wall", "rod", "layered", "lumped"]))
    chain = gw.Chain.uniform(n, str(rng.choice(MATERIALS[:2])), damping=_law(rng, law))
    medium = _medium(rng, medium_kind, smooth=long or rng.random() < 0.3)
    striker = gw.Striker(velocity=float(rng.uniform(0.1, 0.6)))
    sensor = min(n, int(rng.integers(2, 6)))
    options = gw.RunOptions(
        t_end=1.2e-4 if long else 2.5e-4, sensors=(sensor,), record="sensors",
        method=str(rng.choice(["auto", "verlet", "rk4"])),
        accuracy=float(rng.choice([1e-3, 1e-4, 1e-5])),
        # (mostly the force: the compiled batch; the other kinds are simulated in it too)
        sensor_kind=str(rng.choice(SENSOR_KINDS, p=[0.55, 0.15, 0.15, 0.15])),
        gravity=bool(rng.random() < 0.7))
    return Run(chain, medium, striker, options)


def _thin_stack_on_a_long_rod() -> Run:
    """Three 4 mm layers of steel, PTFE and brass on 0.5 m of steel, Verlet: the thin layers'
    cascade of tracked wave jumps fills the history of the long layer's delay (99 us), which
    overflows on the first try (factor 1 of HISTORY_CAP_FACTORS) and fits on the second."""
    stack = gw.LayeredStack((Layer("steel_440c", 4e-3, R), Layer("ptfe", 4e-3, R),
                             Layer("brass", 4e-3, R), Layer("steel_440c", 0.5, R)))
    return Run(gw.Chain.uniform(), stack, gw.Striker(),
               gw.RunOptions(t_end=1e-3, method="verlet", record="sensors"))


def _fixed() -> list[Run]:
    """Cases that take every kernel and path, whatever the draws."""
    wall = gw.Wall("steel_440c", damping=gw.KuwabaraKono(50.0))
    long = gw.Chain.uniform(600, damping=gw.HuntCrossley(0.1))
    opts = gw.RunOptions(t_end=2.5e-4, record="sensors", sensors=(5,))
    return [
        Run(gw.Chain.uniform(), gw.Wall("steel_440c"), gw.Striker(), opts.replace(method="rk4")),
        Run(gw.Chain.uniform(), gw.Wall("steel_440c"), gw.Striker(), opts.replace(method="verlet")),
        Run(gw.Chain.uniform(), gw.Rod("brass", 0.05, R), gw.Striker(), opts.replace(method="rk4")),
        Run(long, wall, gw.Striker(), opts.replace(method="verlet", t_end=1.2e-4)),
        Run(long, wall, gw.Striker(), opts.replace(method="auto", t_end=1.2e-4)),
        Run(gw.Chain.uniform(10, damping=gw.ElasticPlastic()), gw.Wall("brass"),
            gw.Striker(velocity=0.6), opts.replace(method="rk4", sensors=(3,))),
        Run(gw.Chain.uniform(0), gw.Wall("steel_440c"), gw.Striker(),
            gw.RunOptions(t_end=1e-4, sensors=(), method="verlet")),
        _thin_stack_on_a_long_rod(),
    ]


def _alone(run: Run) -> tuple[dict | None, str | None, list[str], str | None, str | None]:
    """summary(simulate(run)): metrics, error text, the run checks' warnings, method, kernel."""
    record = "all" if run.chain.n_beads == 0 else "sensors"
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ds = simulate(run, record=record)
    except Exception as e:
        return None, f"{type(e).__name__}: {e}", [], None, None
    warned = [str(w.message) for w in caught if issubclass(w.category, UnderResolvedWarning)]
    method, kernel = ds.attrs["method"], ds.attrs["kernel"]
    try:
        got = summary(ds)
    except Exception as e:
        return None, f"{type(e).__name__}: {e}", warned, method, kernel
    return {k: got.get(k) for k in scalar_metrics(run.options.sensor_kind)}, None, warned, method, kernel


def _assert_same(run: Run, alone, point) -> None:
    want, error, warned, method, kernel = alone
    label = f"{run.chain.n_beads} beads, {type(run.medium).__name__}, {run.options}"
    assert point.method == method and point.kernel == kernel, label
    if error is not None or point.error is not None:
        # the same reason (the batch's wave-metric errors give the rule's text alone, a
        # ValueError, where summary's NoWaveError adds the sensor and record: both fixed by
        # tests/test_measure.py)
        assert error is not None and point.error is not None, (error, point.error, label)
        assert point.error.split(": ", 1)[1] in error, (error, point.error, label)
        return
    if run.chain.n_beads:  # (the single ball's batch point keeps every warning)
        assert point.warnings == warned, label
    names = scalar_metrics(run.options.sensor_kind)  # (the peaks in the unit of the run's sensor kind)
    assert set(point.metrics) == set(names)
    for k in names:
        if want[k] is None:
            assert point.metrics[k] is None, (k, label)
        else:
            rel = 1e-9 if k == "energy_balance_error" else 1e-12
            assert point.metrics[k] == pytest.approx(want[k], rel=rel, abs=0), (k, label)


def _check(runs: list[Run]) -> set[str]:
    alone = [_alone(r) for r in runs]
    together = run_batch(runs, threads=2)
    for run, a, point in zip(runs, alone, together, strict=True):
        _assert_same(run, a, point)
        (single,) = run_batch([run], threads=1)
        _assert_same(run, a, single)
    return {a[4] for a in alone if a[4] is not None}


def test_fixed_cases_take_every_kernel_and_agree():
    kernels = _check(_fixed())
    assert kernels == {MT.VERLET_EVENTS, MT.VERLET_FUSED, MT.RK4_WALL, MT.RK4_MEDIA}


def test_random_set_ups_agree():
    rng = np.random.default_rng(20)
    _check([_draw(rng) for _ in range(24)])


@pytest.mark.slow
def test_many_random_set_ups_agree():
    rng = np.random.default_rng(2020)
    _check([_draw(rng) for _ in range(80)])


def test_a_layered_run_that_overflows_its_history_is_retried_in_both_paths():
    run = _thin_stack_on_a_long_rod()
    prep = prepare_run(run.chain, run.medium, run.striker, run.options)
    assert prep.method is MT.VERLET and route(prep) == (MT.VERLET_EVENTS,
                                                        BATCH_PATHS[MT.VERLET_EVENTS])
    assert MT.VERLET.attempt(prep).stats.history_overflow  # the first try overflows
    assert not MT.VERLET.integrate(prep).stats.history_overflow  # the retry fits
    ds = simulate(run)
    (point,) = run_batch([run])
    assert point.error is None, point.error
    assert point.metrics["incident_peak_N"] == summary(ds)["incident_peak_N"]
    np.testing.assert_array_equal(
        run_batch([run], histories=("sensor_force",))[0].histories["sensor_force"],
        ds.sensor_force.isel(sensor=0).values)


def test_registry_and_routing():
    from granwave.solver.reference import Reference

    assert MT.get_method("verlet") is MT.VERLET and MT.get_method("rk4") is MT.RK4
    assert MT.get_method("verlet-fused") is MT.FUSED_VERLET
    assert isinstance(MT.get_method("scipy"), Reference)
    assert set(MT.METHODS) == {"verlet", "rk4"}  # what RunOptions.method names
    assert all(m.selectable == (name in MT.METHODS) for name, m in MT.REGISTRY.items())
    with pytest.raises(gw.InputError, match="method must be one of auto, verlet, rk4"):
        MT.get_method("euler")
    with pytest.raises(TypeError, match="registered already"):
        type("Again", (MT.Method,), {"name": "rk4"})
    rod = prepare_run(medium=gw.Rod("brass", 0.05, R), t_end=1e-4).asm
    lumped = prepare_run(medium=gw.LumpedStack.from_medium(gw.Rod("brass", 0.05, R), 8),
                         t_end=1e-4).asm
    assert not MT.get_method("scipy").supports(rod) and MT.get_method("scipy").supports(lumped)
    assert MT.RK4.kernel(rod) == MT.RK4_MEDIA and MT.VERLET.kernel(rod) == MT.VERLET_EVENTS
    # auto follows the methods' own routing
    long = prepare_run(gw.Chain.uniform(600, damping=gw.HuntCrossley(0.1)),
                       gw.Wall("steel_440c", damping=0.0), t_end=1e-4)
    assert long.method is MT.VERLET and MT.VERLET.kernel(long.asm) == MT.VERLET_FUSED
    assert MT.auto_method(long.asm, 1e-6) is MT.RK4


def test_reference_method_equals_simulate_reference():
    from granwave.solver.reference import simulate_reference

    prep = prepare_run(t_end=1e-4, record="all")
    res = MT.get_method("scipy").integrate(prep, rtol=1e-8)
    ds = simulate_reference(t_end=1e-4, rtol=1e-8)
    assert res.kernel == MT.SCIPY
    np.testing.assert_array_equal(res.f, ds.contact_force.values)
    # (the Dataset's displacements are from rest, the kernels' from the touching state)
    np.testing.assert_array_equal(res.u - prep.asm.u0[prep.rec_bodies], ds.displacement.values)
