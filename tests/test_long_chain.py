"""The fused long-chain Verlet kernel (granwave.solver.longchain) against the event kernel.

Same scheme, same fixed dt: where no contact opens or closes the two agree to the last bit in
the trajectory, the forces, the overlaps and the dissipated energies (the same arithmetic per
element); where contacts open and close the event kernel splits those steps and the two differ by
the truncation error (measured on 2,000 beads at the automatic dt: 7.2e-7 of the peak force,
2.8e-6 of the largest displacement; 4.2x and 6.4x less at dt/2).

The kinetic, contact and gravity energies of a sample differ by design: the fused kernel
interpolates the step ends' energies linearly (summed in the step's own pass, vectorised), the
event kernel sums the energies of the linearly interpolated state. Both are the energy at a time
between the step ends to O(dt^2): they differ by O(dt^2) (measured 1.8e-5 of the largest kinetic
energy at the automatic dt, 4.0x less at dt/2, within Verlet's own energy error there, 2.9e-5),
plus the round-off of another summation order.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
import pytest

import granwave as gw
from granwave.core import layout as L
from granwave.core.errors import SimulationError
from granwave.solver import longchain as LC
from granwave.solver.methods import (
    AUTO_FUSED_MIN_ACCURACY,
    AUTO_FUSED_MIN_BODIES,
    VERLET,
    resolve_method,
)
from granwave.solver.simulate import check_run, prepare_run

UNDAMPED = gw.LinearDashpot(0.0)
STEEL = "steel_440c"


def _both(chain, medium, striker=None, **kw):
    """The event kernel's and the fused kernel's results of one prepared Verlet run."""
    prep = prepare_run(chain, medium, striker or gw.Striker(), method="verlet", **kw)
    assert LC.qualifies(prep.asm)
    return prep, VERLET.integrate(prep, fused=False), VERLET.integrate(prep, fused=True)


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(a)), 1e-300))


#: the energies of the two kernels (see the module docstring): O(dt^2) of the kinetic energy's
#: scale (bound 1e-4 of the largest kinetic energy; measured <= 1.8e-5 at the automatic dt) and
#: the round-off of another summation order (1e-12 of the column's largest value)
ENERGY_DT2 = 1e-4
ENERGY_ROUND = 1e-12


def _energy_gap(e0, e1):
    """The largest difference of the kinetic, contact and gravity energies over the bound."""
    scale = ENERGY_DT2 * np.max(np.abs(e0[:, 0])) + ENERGY_ROUND * np.max(np.abs(e0[:, :3]), axis=0)
    return float(np.max(np.abs(e0[:, :3] - e1[:, :3]) / scale))


def _assert_same(r0, r1):
    for name in ("u", "v", "f", "top", "max_overlap"):
        np.testing.assert_array_equal(getattr(r0, name), getattr(r1, name), err_msg=name)
    # the medium's and the dissipated energies to the bit, the others to the bound
    np.testing.assert_array_equal(r0.energies[:, 3:], r1.energies[:, 3:])
    assert _energy_gap(r0.energies, r1.energies) <= 1.0
    assert r0.stats.steps == r1.stats.steps
    assert r0.stats.events == 0 and r1.stats.status == L.STATUS_OK


def test_undamped_wall_chain_agrees_with_the_event_kernel():
    """(a) 2,000 undamped beads on an undamped wall, touching start: the wave closes the
    contacts one after another (events in the event kernel, none in the fused one)."""
    chain = gw.Chain.uniform(2000, damping=UNDAMPED)
    wall = gw.Wall(STEEL, damping=0.0)
    kw = dict(gravity=False, initial="touching", t_end=2e-4, record="sensors", sensors=(1, 50))
    prep, r0, r1 = _both(chain, wall, **kw)
    assert r0.stats.events > 0 and r1.stats.events == 0
    assert r0.stats.steps == r1.stats.steps
    d1 = _rel(r0.f, r1.f)  # measured 7.2e-7 of the peak force (displacements: 2.8e-6)
    assert d1 < 1e-5 and _rel(r0.u, r1.u) < 1e-5
    # the difference is the event splits' truncation error: it falls as dt^2 (measured 4.2x)
    _, s0, s1 = _both(chain, wall, dt=prep.dt / 2, **kw)
    d2 = _rel(s0.f, s1.f)
    assert 2.5 < d1 / d2 < 6.5, (d1, d2)


@pytest.mark.parametrize("n, gravity, dense", [(1200, True, False), (20_000, True, False),
                                               (1200, True, True), (1200, False, False),
                                               (20_000, False, True)])
def test_static_start_is_bit_identical(n, gravity, dense):
    """(c) gravity (or none: the uniform passes), static start, precompression: no contact
    opens, the same arithmetic; a sample every few steps or several in one step (``dense``)."""
    chain = gw.Chain.uniform(n, damping=UNDAMPED)
    wall = gw.Wall(STEEL, damping=0.0)
    kw = dict(dt=3e-8, output_interval=1e-8, t_end=1e-6) if dense else dict(
        output_interval=1e-6, t_end=6e-5 if n < 5000 else 1e-5)
    _, r0, r1 = _both(chain, wall, gw.Striker(velocity=1e-3), gravity=gravity, initial="static",
                      precompression=50.0, record="all", **kw)
    _assert_same(r0, r1)
    if gravity:
        assert r1.energies[:, 2].min() != 0.0  # the external forces' energy is in the rows


def test_sample_energies_are_second_order():
    """A wave through a precompressed chain (no contact opens: the same trajectory to the bit):
    the fused kernel's interpolated step-end energies and the event kernel's energies of the
    interpolated state differ by O(dt^2) (4x less at dt/2), and the fused kernel's energy
    balance is no worse (measured 9.6e-6 against 2.9e-5 of the largest kinetic energy: the
    interpolated energies lie between the step ends' values)."""
    chain = gw.Chain.uniform(1200, damping=UNDAMPED)
    wall = gw.Wall(STEEL, damping=0.0)
    kw = dict(gravity=True, initial="static", precompression=50.0, record="sensors",
              sensors=(1, 100), t_end=1e-4)
    prep = prepare_run(chain, wall, gw.Striker(velocity=0.01), method="verlet", **kw)
    gaps = []
    for h in (prep.dt, prep.dt / 2):
        _, r0, r1 = _both(chain, wall, gw.Striker(velocity=0.01), dt=h, **kw)
        _assert_same(r0, r1)
        e0, e1 = r0.energies, r1.energies
        kmax = np.max(e0[:, 0])
        gap = np.max(np.abs(e0[:, :2] - e1[:, :2])) / kmax  # measured 1.8e-5 at prep.dt
        assert 1e-7 < gap < 5e-5, gap  # (not round-off: the two are different estimates)
        gaps.append(gap)
        t0, t1 = e0[:, :3].sum(axis=1), e1[:, :3].sum(axis=1)
        assert np.max(np.abs(t1 - t1[0])) <= np.max(np.abs(t0 - t0[0]))
    assert 3.5 < gaps[0] / gaps[1] < 4.5, gaps


@pytest.mark.parametrize("gravity", [True, False])
def test_energy_pass_is_the_plain_pass(gravity):
    """The passes that sum the energies (compiled with reassociation) leave the state of the
    plain passes to the bit, and their sums are the energies of the step's end (to round-off);
    without gravity the uniform pass."""
    rng = np.random.default_rng(2)
    nb = 1003
    u = -np.cumsum(rng.uniform(-1e-7, 2e-7, nb))
    v = rng.normal(0.0, 0.1, nb)
    a = rng.normal(0.0, 100.0, nb)
    mass = np.full(nb, 3.5e-3)
    mass[0] = 5e-3
    inv_mass = 1.0 / mass
    lk = np.full(nb, 1.1e10)
    lk[1] = 0.9e10
    fext = -9.81 * mass if gravity else np.zeros(nb)
    s, tk = 1e-8, 2e10
    u[-1] = 3e-7  # into the wall
    st = [(u.copy(), v.copy(), a.copy(), np.zeros(nb + 1)) for _ in range(2)]
    e = np.full(3, np.nan)
    if gravity:
        f0 = LC._pass_elastic(*st[0][:3], inv_mass, fext, lk, st[0][3], nb, s, 1, tk)
        f1 = LC._pass_elastic_e(*st[1][:3], inv_mass, mass, fext, lk, st[1][3], nb, s, 1, tk, e)
    else:
        f0 = LC._pass_uniform(*st[0][:3], inv_mass[0], inv_mass[1], lk[1], lk[2], st[0][3], nb,
                              s, 1, tk)
        f1 = LC._pass_uniform_e(*st[1][:3], inv_mass[0], inv_mass[1], lk[1], lk[2], st[1][3],
                                nb, s, 1, tk, mass[0], mass[1], e)
    assert f0 == f1 > 0.0
    for x, y in zip(st[0], st[1], strict=True):
        np.testing.assert_array_equal(x, y)
    un, vn = st[0][0], st[0][1]
    d = np.maximum(np.append(un[:-1] - un[1:], un[-1]), 0.0)
    want = (0.5 * np.sum(mass * vn * vn), 0.4 * np.sum(np.append(lk[1:], tk) * d**2.5),
            -np.sum(fext * un))
    np.testing.assert_allclose(e, want, rtol=1e-12, atol=0.0)


def test_hunt_crossley_and_kuwabara_kono_chain():
    """(b) Hunt-Crossley chain on a Kuwabara-Kono wall: the predicted velocities in the dashpot
    forces and the dissipated energies as the event kernel has them (bit-identical without
    events); with an impact that opens contacts, close to it."""
    chain = gw.Chain.uniform(1000, damping=gw.HuntCrossley(0.2))
    wall = gw.Wall(STEEL, damping=gw.KuwabaraKono(50.0))
    _, r0, r1 = _both(chain, wall, gw.Striker(velocity=2e-3), gravity=True, initial="static",
                      precompression=50.0, t_end=6e-5, record="all")
    _assert_same(r0, r1)
    assert r1.energies[-1, 4] > 0.0  # dissipated in the chain (the wave is not at the wall yet)
    # an impact that opens and closes contacts (touching start, no gravity)
    _, r0, r1 = _both(chain, wall, gravity=False, initial="touching", t_end=1e-4,
                      record="sensors", sensors=(1, 20))
    assert r0.stats.events > 0
    assert _rel(r0.f, r1.f) < 1e-3 and _rel(r0.energies, r1.energies) < 1e-3


def test_undamped_energy_drift_is_second_order():
    chain = gw.Chain.uniform(1500, damping=UNDAMPED)
    wall = gw.Wall(STEEL, damping=0.0)
    kw = dict(gravity=False, initial="touching", t_end=2e-4, record="sensors", sensors=(1,),
              method="verlet")
    dt = prepare_run(chain, wall, **kw).dt
    errs = []
    for h in (2 * dt, dt):
        ds = gw.simulate(chain, wall, dt=h, **kw)
        assert ds.attrs["contact_events"] == 0  # the fused kernel ran
        errs.append(ds.attrs["energy_balance_error"])
    assert 3.0 < errs[0] / errs[1] < 5.5, errs


def test_recorded_outputs_equal_through_simulate(monkeypatch):
    """simulate() builds the same Dataset from either kernel (no events: to the bit)."""
    chain = gw.Chain.uniform(1000, damping=gw.KuwabaraKono(1.0))
    wall = gw.Wall(STEEL, damping=0.0)
    kw = dict(striker=gw.Striker(velocity=1e-3), gravity=True, initial="static",
              precompression=20.0, t_end=5e-5, sensors=(3, 700), method="verlet",
              record="all")  # (the energy variables in the Dataset)
    fused = gw.simulate(chain, wall, **kw)
    monkeypatch.setattr(LC, "MIN_BODIES", 10**9)
    events = gw.simulate(chain, wall, **kw)
    assert set(fused.data_vars) == set(events.data_vars)
    kmax = float(events["energy_kinetic"].max())
    for name in fused.data_vars:
        x, y = fused[name].values, events[name].values
        if name in ("energy_kinetic", "energy_contact", "energy_gravity", "energy_total"):
            bound = ENERGY_DT2 * kmax + ENERGY_ROUND * np.max(np.abs(y))
            assert np.max(np.abs(x - y)) <= bound, name  # (see _assert_same)
        else:
            np.testing.assert_array_equal(x, y, err_msg=name)
    for key in ("max_omega_dt", "max_medium_overlap_m", "steps"):
        assert fused.attrs[key] == events.attrs[key], key
    assert 0.0 < fused.attrs["energy_balance_error"] <= events.attrs["energy_balance_error"]


def test_routing_rule():
    wall0 = gw.Wall(STEEL, damping=0.0)

    def asm(chain, medium=wall0):
        return prepare_run(chain, medium, gw.Striker(), method="verlet", t_end=1e-6).asm

    long_undamped = gw.Chain.uniform(LC.MIN_BODIES - 1, damping=UNDAMPED)  # + the striker
    assert LC.routed(asm(long_undamped))
    assert not LC.routed(asm(gw.Chain.uniform(LC.MIN_BODIES - 2, damping=UNDAMPED)))
    assert LC.routed(asm(gw.Chain.uniform(1500, damping=gw.HuntCrossley(0.1)),
                         gw.Wall(STEEL, damping=gw.KuwabaraKono(1.0))))
    # a linear dashpot can jump: not routed, in the chain or at the wall
    assert not LC.qualifies(asm(gw.Chain.uniform(1500)))
    assert not LC.qualifies(asm(long_undamped, gw.Wall(STEEL)))
    # rods (delay media), lumped stacks and elastic-plastic contacts are not routed
    assert not LC.qualifies(asm(long_undamped, gw.Rod(STEEL, 0.01, 0.01)))
    assert not LC.qualifies(asm(long_undamped,
                                gw.LumpedStack.from_medium(gw.Rod(STEEL, 0.01, 0.01), 8)))
    assert not LC.qualifies(asm(gw.Chain.uniform(1500, damping=gw.ElasticPlastic(1e9))))
    prep = prepare_run(gw.Chain.uniform(1500), wall0, method="verlet", t_end=1e-6)
    with pytest.raises(gw.InputError):
        VERLET.integrate(prep, fused=True)
    # "auto": the fused Verlet for a routed chain of AUTO_FUSED_MIN_BODIES or more down to
    # accuracy 1e-5, else rk4 on a wall
    assert resolve_method("auto", asm(long_undamped), accuracy=1e-4).name == "rk4"
    long_undamped = gw.Chain.uniform(AUTO_FUSED_MIN_BODIES - 1, damping=UNDAMPED)
    assert resolve_method("auto", asm(gw.Chain.uniform(AUTO_FUSED_MIN_BODIES - 2,
                                                       damping=UNDAMPED)), accuracy=1e-4).name == "rk4"
    a = asm(long_undamped)
    assert resolve_method("auto", a, accuracy=1e-4) is VERLET
    assert resolve_method("auto", a, accuracy=AUTO_FUSED_MIN_ACCURACY / 2).name == "rk4"
    assert resolve_method("auto", a).name == "rk4"  # accuracy unknown
    assert resolve_method("auto", asm(gw.Chain.uniform(1500)), accuracy=1e-4).name == "rk4"
    short = asm(gw.Chain.uniform(20, damping=UNDAMPED))
    assert resolve_method("auto", short, accuracy=1e-4).name == "rk4"
    kw = dict(gravity=False, initial="touching", t_end=2e-6, sensors=(1,))
    assert gw.simulate(long_undamped, wall0, **kw).attrs["method"] == "verlet"
    assert gw.simulate(long_undamped, wall0, accuracy=1e-6, **kw).attrs["method"] == "rk4"


def test_non_finite_state_fails_loudly():
    chain = gw.Chain.uniform(1200, damping=UNDAMPED)
    prep = prepare_run(chain, gw.Wall(STEEL, damping=0.0), method="verlet", gravity=False,
                       initial="touching", t_end=5e-5, output_interval=2e-5, sensors=(1,))
    args = list(LC.kernel_args(prep.asm, prep.dt, prep.t_end, prep.t_out, prep.rec_bodies,
                               prep.rec_links))
    u0 = args[2].copy()
    u0[600] = np.nan  # in the middle: the step-end check does not see it, the energies do
    args[2] = u0
    *_, e, stats, _mo = LC.integrate_fused(*args)
    assert stats[L.STATUS] == L.STATUS_NON_FINITE
    assert np.isnan(e[-1]).all()
    # through the method and the checks: a SimulationError
    res = VERLET.integrate(prep, fused=True)
    assert res.stats.status == L.STATUS_OK
    bad = res.stats.__class__(**{**res.stats.__dict__, "status": L.STATUS_NON_FINITE})
    with pytest.raises(SimulationError, match="non-finite"):
        check_run(prep, bad, res.max_overlap, res.f, res.energies)


def test_hundred_thousand_beads():
    chain = gw.Chain.uniform(100_000, damping=UNDAMPED)
    wall = gw.Wall(STEEL, damping=0.0)
    kw = dict(gravity=False, initial="touching", record="sensors", sensors=(1, 99_999),
              method="verlet")
    dt = prepare_run(chain, wall, t_end=1e-6, **kw).dt
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = gw.simulate(chain, wall, t_end=200 * dt, **kw)
    assert time.perf_counter() - t0 < 20.0
    assert ds.attrs["steps"] == 200 and ds.attrs["contact_events"] == 0
    assert ds["sensor_force"].sel(sensor=1).max() > 0.0
    assert ds.attrs["energy_balance_error"] < 1e-3
    # the kernel's energies at every sample (what the balance check reads)
    prep = prepare_run(chain, wall, t_end=200 * dt, **kw)
    res = VERLET.integrate(prep, fused=True)
    assert np.isfinite(res.energies).all() and res.energies[-1, 0] > 0.0


def test_uniform_pass_is_the_general_pass():
    """The pass of a uniform chain without external forces (scalar mass and stiffness) takes
    the general pass's arithmetic: the same state to the bit."""
    rng = np.random.default_rng(1)
    nb = 1001
    u = -np.cumsum(rng.uniform(-1e-7, 1e-7, nb))
    v = rng.normal(0.0, 0.1, nb)
    a = rng.normal(0.0, 100.0, nb)
    inv_mass = np.full(nb, 1 / 3.5e-3)
    inv_mass[0] = 1 / 5e-3
    lk = np.full(nb, 1.1e10)
    lk[1] = 0.9e10
    fext = np.zeros(nb)
    st = [(u.copy(), v.copy(), a.copy(), np.zeros(nb + 1)) for _ in range(2)]
    f0 = LC._pass_elastic(*st[0][:3], inv_mass, fext, lk, st[0][3], nb, 1e-8, 1, 2e10)
    f1 = LC._pass_uniform(*st[1][:3], inv_mass[0], inv_mass[1], lk[1], lk[2], st[1][3], nb,
                          1e-8, 1, 2e10)
    assert f0 == f1
    for x, y in zip(st[0], st[1], strict=True):
        np.testing.assert_array_equal(x, y)


def test_sweeps_take_the_fused_kernel_too():
    """run_batch sends a routed long chain through the method's integrate (the fused kernel), as
    simulate() does: the same metrics to round-off."""
    from granwave.config import build_run
    from granwave.metrics.waves import summary
    from granwave.solver import longchain
    from granwave.solver.batch import prepare, run_batch

    # a touching start: contacts open behind the wave, where the event kernel splits steps and so
    # differs from the fused one at truncation level (7.6e-4 N of ~50 N): the check can tell
    run = build_run({"beads": 600, "no_damping": True, "t_end": "0.2ms", "sensor": [5],
                     "initial": "touching", "gravity": 0})
    assert longchain.routed(prepare(run).asm)
    (res,) = run_batch([run])
    want = summary(gw.simulate(run, record="sensors"))
    for key in ("incident_peak_N", "incident_time_s"):
        assert res.metrics[key] == pytest.approx(want[key], rel=1e-12), key
