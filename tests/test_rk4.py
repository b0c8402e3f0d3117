"""The fourth-order kernel (granwave.solver.rk4, ``simulate(method="rk4")``) against independent solutions.

References. ``simulate_reference`` (SciPy DOP853 at rtol 1e-10 on the NumPy right-hand side, no event
handling) agrees with rtol 1e-11 to ~2e-8 of the sensor-force peak (tests/test_reference.py), far
below the RK4 errors tested here. The Verlet kernel at dt = 2.5e-8 s is second order with
e ~ 2.6e9 s^-2 dt^2 ~ 2e-6 of the peak.

Measured (this file's cases): at accuracy 1e-6 (dt = 5.4e-7 s) the sensor force is within 1.4e-6
(paper's case) and 6.6e-7 (undamped) of the reference; at dt = 1e-7 s within 5e-8 and 2e-8.

Order. On the damped problems the sensor-force error falls as dt^4 from dt = 3.2e-6 s (accuracy
~1e-3) to 8e-7 s (accuracy ~5e-6), the range the automatic step covers. Below that the Hertz law
limits it: a contact closes with F ~ (t - t0)^(3/2), whose second derivative is singular, so the first
step after each closing (and the last before each opening) makes an O(dt^2.5) error; measured
ratios tend to 2^2.5 = 5.66 per halving (clip=False). With the default clip=True the kink where the
clipped force reaches zero (a contact still overlapping but no longer pushing) is located as an
event too (test_clipped_contacts_converge_like_unclipped_ones).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from scipy.integrate import quad
from typer.testing import CliRunner

import granwave as gw
from granwave.metrics.waves import summary
from granwave.model.contact import hertz_stiffness
from granwave.solver import kernels as K
from granwave.solver import rk4 as RK4
from granwave.solver.methods import choose_time_step
from granwave.solver.reference import simulate_reference
from granwave.solver.simulate import prepare_run

RTOL = 1e-10
STEEL = gw.get_material("steel_440c")
R = 4.76e-3


def _rel(a, b) -> float:
    a = np.asarray(a)
    b = np.asarray(b)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


CASES = {
    # (a) the paper's damped chain on a steel wall, gravity on, static start
    "paper_steel_wall": dict(chain=gw.Chain.uniform(20), medium=gw.Wall("steel_440c")),
    # (b) undamped chain on an undamped PTFE wall, no gravity, all contacts touching at t = 0
    "undamped_no_gravity": dict(chain=gw.Chain.uniform(20, damping=0.0),
                                medium=gw.Wall("ptfe", damping=0.0), gravity=False,
                                initial="touching"),
}
T_SHORT = 6e-4  # holds the incident wave and the PSW at bead 7 (steel wall); ~0.6 s per reference


@pytest.fixture(scope="module")
def refs():
    return {name: simulate_reference(rtol=RTOL, t_end=T_SHORT, **kw) for name, kw in CASES.items()}


# ---------------------------------------------------------------------------------------------
# convergence to the SciPy reference


@pytest.mark.parametrize("name", list(CASES))
def test_converges_to_the_reference(refs, name):
    ref = refs[name]
    kw = {"t_end": T_SHORT, **CASES[name]}
    ds = gw.simulate(method="rk4", accuracy=1e-6, **kw, record="all")
    assert ds.attrs["method"] == "rk4"
    np.testing.assert_allclose(ds.time.values, ref.time.values, rtol=0, atol=1e-15)
    # accuracy 1e-6: measured 1.4e-6 (a) and 6.6e-7 (b); 1e-5 leaves a margin of 7x and is still
    # 36x below the change a 0.1 % change of the chain damping makes (tests/test_reference.py)
    err = _rel(ds.sensor_force.values, ref.sensor_force.values)
    assert 1e-10 < err < 1e-5, err  # and not suspiciously exact: two independent methods
    # medium force (measured 5.6e-7, 4.1e-7) and velocities (3.6e-6, 2.1e-6)
    assert _rel(ds.medium_force.values, ref.medium_force.values) < 1e-5
    assert _rel(ds.velocity.values, ref.velocity.values) < 1e-5
    # a given step: dt = 1e-7 s gives 5e-8 and 2.2e-8 (the reference's own level): < 2e-7
    fine = gw.simulate(method="rk4", dt=1e-7, **kw, record="all")
    assert _rel(fine.sensor_force.values, ref.sensor_force.values) < 2e-7
    # every contact force at dt = 1e-7 s (measured 4.5e-8, 3.6e-7 near openings, see the docstring)
    assert _rel(fine.contact_force.values, ref.contact_force.values) < 2e-6


def test_comparison_detects_a_small_model_change(refs):
    """The 1e-5 tolerance above sees a 0.1 % change of the chain damping (moves the force 3.6e-4)."""
    kw = {"t_end": T_SHORT, **CASES["paper_steel_wall"]}
    kw["chain"] = gw.Chain.uniform(20, damping=gw.PAPER_CHAIN_DAMPING * 1.001)
    ds = gw.simulate(method="rk4", accuracy=1e-6, **kw)
    assert _rel(ds.sensor_force.values, refs["paper_steel_wall"].sensor_force.values) > 1e-4


@pytest.mark.parametrize(("wall", "clip"), [("ptfe", True), ("ptfe", False), ("steel_440c", True)])
def test_fourth_order_at_the_steps_the_automatic_choice_uses(wall, clip):
    """Slope of log(error) against log(dt) is about 4 for dt = 3.2e-6, 1.6e-6, 8e-7 s.

    Those are the automatic steps for accuracy ~1e-3, 7e-5 and 5e-6. Damped chain (dashpots at every
    contact, events at every closing), window 0.9 ms (incident wave, PSW, SSW: later gentle
    re-contacts make event-time jitter, see tests/test_physics.py). Measured slopes 3.90, 4.02, 4.27
    (consecutive ratios 2^4.2 then 2^3.6 on PTFE). A missed event would give order 1, Verlet 2.
    For smaller steps see the module docstring and the tests below.
    """
    kw = {"medium": gw.Wall(wall), "clip": clip, "output_interval": 1e-6, "record": "sensors",
          "t_end": 0.9e-3}
    ref = simulate_reference(rtol=RTOL, **kw).sensor_force.values[:, 0]
    dts = np.array([3.2e-6, 1.6e-6, 8e-7])
    err = [_rel(gw.simulate(method="rk4", dt=dt, **kw).sensor_force.values[:, 0], ref) for dt in dts]
    slope = np.polyfit(np.log(dts), np.log(err), 1)[0]
    assert 3.5 < slope < 5.0, (slope, err)
    assert err[-1] < 3e-5  # measured 1.2e-5, 5.4e-6, 3.2e-6


STRIKER = gw.Striker(velocity=0.5, material=STEEL, radius=R)
#: a steel sphere alone on a damped PTFE wall, no gravity: one closing (t = 0), one opening
SPHERE = dict(chain=gw.Chain((), ()), medium=gw.Wall("ptfe"), striker=STRIKER, sensors=(),
              gravity=False, initial="touching", t_end=2e-4)
SPHERE_DTS = np.array([2e-7, 1.41e-7, 1e-7, 7.1e-8, 5e-8])


def _rebound_errors(clip: bool) -> np.ndarray:
    """|v_out - v_out,ref| / v_in of the sphere for SPHERE_DTS (reference at rtol 1e-13: 1e-11 exact)."""
    kw = {**SPHERE, "clip": clip}
    v_ref = simulate_reference(rtol=1e-13, **kw).velocity.values[-1, 0]
    return np.array([abs(gw.simulate(method="rk4", dt=dt, **kw).velocity.values[-1, 0] - v_ref) / 0.5
                     for dt in SPHERE_DTS])


def test_events_keep_the_order_the_hertz_law_allows():
    """Literal Eq. (1) (clip=False): every force jump is located, so the only non-smoothness left is
    delta^(3/2) at the closing and the opening: order 2.5 asymptotically (measured 2.50 .. 2.54 per
    step of SPHERE_DTS). An unlocated dashpot jump would make it 1."""
    err = _rebound_errors(clip=False)
    slope = np.polyfit(np.log(SPHERE_DTS), np.log(err), 1)[0]
    assert slope > 2.3, (slope, err)
    assert err.max() < 1e-8  # measured <= 8.8e-10


def test_clipped_contacts_converge_like_unclipped_ones():
    """With clip=True (the default) the error is of the size clip=False gives: the instant where the
    clipped force max(A d^1.5 + g d', 0) reaches 0 is located as an event (a kink, like an opening).
    Without it the kink sat inside a step: rebound error / clip=False error was 77..309 for
    dt = 2e-7..5e-8 s and not even monotone in dt."""
    ratio = _rebound_errors(clip=True) / _rebound_errors(clip=False)
    assert ratio.max() < 5.0, ratio


# ---------------------------------------------------------------------------------------------
# energy


def test_undamped_energy_is_conserved_and_converges_at_fourth_order():
    chain = gw.Chain.uniform(20, damping=gw.LinearDashpot(0.0))
    kw = dict(medium=gw.Wall("ptfe", damping=0.0), gravity=False, initial="touching", t_end=1.5e-3,
              method="rk4")
    errs = []
    for acc in (1e-4, 1e-6):
        ds = gw.simulate(chain, accuracy=acc, **kw, record="all")
        e = ds.energy_total.values
        errs.append(np.max(np.abs(e - e[0])) / ds.attrs["impact_energy_J"])
        assert ds.energy_dissipated_chain.values[-1] == 0.0
        assert ds.energy_dissipated_wall.values[-1] == 0.0
    # measured 1.2e-4 (accuracy 1e-4, dt = 1.7e-6 s) and 1.1e-6 (accuracy 1e-6, dt = 5.4e-7 s)
    assert errs[1] < 5e-6, errs
    # dt shrinks by 100^(1/4) = 3.16: fourth order divides the error by ~100 (measured 107)
    assert errs[0] / errs[1] > 40, errs
    # momentum: the wall's impulse is the only external one, p(t) = p(0) - J(t) (trapezoid J at
    # 5e-7 s samples: measured 5.5e-6)
    m = ds.attrs["bead_mass_kg"]
    p = m * ds.velocity.sum("bead").values
    f = ds.medium_force.values
    impulse = np.concatenate([[0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(ds.time.values))])
    assert np.max(np.abs(p - (p[0] - impulse))) / abs(p[0]) < 2e-5
    assert p[-1] < 0  # the chain bounced


def test_damped_energy_balance_closes_and_matches_verlet():
    kw = dict(medium=gw.Wall("ptfe"), t_end=1.5e-3)
    ds = gw.simulate(method="rk4", accuracy=1e-6, **kw, record="all")
    ver = gw.simulate(dt=2.5e-8, **kw, record="all")
    e_in = ds.attrs["impact_energy_J"]
    e = ds.energy_total.values
    # measured 1.5e-6 (most of it in the first step, the impact)
    assert np.max(np.abs(e - e[0])) / e_in < 5e-6
    assert ds.energy_dissipated_chain.values[-1] > 0.1 * e_in
    assert ds.energy_dissipated_wall.values[-1] > 0.1 * e_in
    # the two kernels agree on the energy bookkeeping along the record: the total (measured 2.4e-6
    # of E_in) and the dissipated energies (2.6e-6 and 4.8e-7; Verlet's own error ~2e-6; before
    # the clipping kinks were located they differed by 1e-5)
    assert np.max(np.abs(e - ver.energy_total.values)) / e_in < 1e-5
    for var in ("energy_dissipated_chain", "energy_dissipated_wall"):
        assert np.max(np.abs(ds[var].values - ver[var].values)) / e_in < 1e-5, var
    # and on the gravity term (measured 1e-7)
    assert np.max(np.abs(ds.energy_gravity.values - ver.energy_gravity.values)) / e_in < 1e-6


def test_energy_balance_error_includes_the_first_step():
    """The energy rows start at t = 0, so the change over the first step (the impact) counts (it once
    did not: PTFE wall, accuracy 1e-6, first step 1.4e-6 E_in, reported 2.3e-7)."""
    prep = prepare_run(medium=gw.Wall("ptfe"), method="rk4", accuracy=1e-6, t_end=6e-4, record="all")
    # samples at every step end: Hermite at theta = 1 is the step's end state
    ds = gw.simulate(medium=gw.Wall("ptfe"), method="rk4", accuracy=1e-6, t_end=6e-4,
                     output_interval=prep.dt, record="all")
    e = ds.energy_total.values
    scale = max(ds.attrs["impact_energy_J"],
                float(np.max(ds.energy_kinetic.values + ds.energy_contact.values)))
    drift = np.max(np.abs(e - e[0])) / scale
    # the balance may be evaluated every few steps, but it must see the drift from t = 0
    assert ds.attrs["energy_balance_error"] > 0.5 * drift, (ds.attrs["energy_balance_error"], drift)


def test_kuwabara_kono_dissipation_works_and_balances():
    chain = gw.Chain.uniform(10, damping=gw.KuwabaraKono(300.0))
    kw = dict(chain=chain, medium=gw.Wall("ptfe", damping=gw.KuwabaraKono(300.0)), sensors=(3,),
              t_end=1e-3)
    ds = gw.simulate(method="rk4", accuracy=1e-6, **kw, record="all")
    e = ds.energy_total.values
    e_in = ds.attrs["impact_energy_J"]
    assert np.max(np.abs(e - e[0])) / e_in < 1e-5  # measured 2.2e-6
    assert ds.energy_dissipated_chain.values[-1] > 0 and ds.energy_dissipated_wall.values[-1] > 0
    # at the impact the Kuwabara-Kono force starts from zero with the overlap (no jump)
    assert ds.contact_force.sel(contact=1).values[0] == 0.0
    ref = simulate_reference(rtol=RTOL, **kw)
    # measured 9.6e-7 (Verlet at dt = 5e-8 s: 2.1e-5)
    assert _rel(ds.sensor_force.values, ref.sensor_force.values) < 1e-5
    for var in ("energy_dissipated_chain", "energy_dissipated_wall"):  # measured 3.8e-6, 7e-9
        assert np.max(np.abs(ds[var].values - ref[var].values)) / e_in < 1e-5, var


# ---------------------------------------------------------------------------------------------
# against Verlet, the single sphere, the options


@pytest.mark.parametrize("wall", ["steel_440c", "ptfe", "brass"])
def test_default_accuracy_agrees_with_fine_verlet(wall):
    a = summary(gw.simulate(medium=gw.Wall(wall), method="rk4", record="sensors"))
    b = summary(gw.simulate(medium=gw.Wall(wall), dt=2.5e-8, record="sensors"))
    # default accuracy 1e-4: sensor-force error ~6e-5 of the incident peak. Measured: times of
    # flight 3e-6 .. 1e-5 relative, amplitude ratios 2e-5 .. 7e-5 (PTFE's PSW is 0.35 of the peak,
    # so the same force error weighs 3x more), incident peak 8.6e-6, wall contact time 3.1e-5;
    # Verlet's own error at 2.5e-8 s is ~2e-6
    assert a["psw_tof_s"] == pytest.approx(b["psw_tof_s"], rel=1e-4)
    assert a["psw_ratio"] == pytest.approx(b["psw_ratio"], rel=2e-4)
    assert a["incident_peak_N"] == pytest.approx(b["incident_peak_N"], rel=1e-4)
    assert (a["ssw_tof_s"] is None) == (b["ssw_tof_s"] is None)
    if b["ssw_tof_s"] is not None:
        assert a["ssw_tof_s"] == pytest.approx(b["ssw_tof_s"], rel=1e-4)
        assert a["ssw_ratio"] == pytest.approx(b["ssw_ratio"], rel=2e-4)
    assert a["wall_contact_time_s"] == pytest.approx(b["wall_contact_time_s"], rel=1e-4)


def test_single_sphere_contact_time_matches_eq7_and_restitution_is_one():
    """Eq. (7) is exact for an undamped sphere on an immovable wall without gravity."""
    v = 0.5
    ds = gw.simulate(gw.Chain((), ()), gw.Wall("ptfe", damping=0.0), striker=STRIKER, sensors=(),
                     gravity=False, initial="touching", t_end=4e-4, output_interval=1e-7,
                     method="rk4")
    m = 4 / 3 * math.pi * R**3 * STEEL.density
    a_w = hertz_stiffness(STEEL, R, gw.get_material("ptfe"))
    const = 2 * quad(lambda x: 1 / math.sqrt(1 - x**2.5), 0, 1)[0] * 1.25**0.4
    t_c = const * m**0.4 * v**-0.2 * a_w**-0.4
    t = ds.time.values
    on = t[ds.medium_force.values > 0]
    # contact from t = 0; the sample spacing 1e-7 s bounds the measured end (measured -5e-8 s)
    assert on[-1] == pytest.approx(t_c, abs=2e-7)
    # default accuracy (dt = 9.7e-6 s: ~11 steps per contact): measured 6e-6
    assert -ds.velocity.sel(bead=0).values[-1] / v == pytest.approx(1.0, abs=1e-4)
    assert ds.attrs["energy_balance_error"] < 1e-4


@pytest.mark.parametrize("medium", [
    gw.Rod("steel_440c", 0.1, 9.525e-3),
    gw.LayeredStack((gw.Layer("steel_440c", 6.35e-3, 9.525e-3), gw.Layer("ptfe", 25.4e-3, 9.525e-3))),
    gw.LumpedStack((gw.Layer("steel_440c", 6.35e-3, 9.525e-3),), 4),
], ids=["rod", "stack", "lumped"])
def test_media_with_internal_dynamics_run_on_rk4(medium):
    """Rods, stacks and lumped media have their own kernel (tests/test_rk4_media.py)."""
    ds = gw.simulate(medium=medium, method="rk4", t_end=1e-4)
    assert ds.attrs["method"] == "rk4"
    assert all(np.all(np.isfinite(ds[v].values)) for v in ds.data_vars)


def test_bad_method_name_lists_the_methods():
    with pytest.raises(ValueError, match=r"method must be one of auto, verlet, rk4, got 'euler'"):
        gw.simulate(method="euler", t_end=1e-4)


def test_constants_equal_those_of_kernels():
    for name in ("GAP_EPS", "MAX_EVENTS_PER_STEP", "TERM_NONE", "TERM_WALL", "TERM_DALEMBERT",
                 "TERM_SPRING", "TERM_DASHPOT", "HERTZ", "FASTMATH"):
        assert getattr(RK4, name) == getattr(K, name), name
        assert type(getattr(RK4, name)) is type(getattr(K, name)), name


def test_supports_every_medium_and_keeps_the_wall_kernel_for_walls():
    from granwave.solver.assembly import assemble

    striker = gw.Striker()
    wall = assemble(gw.Chain.uniform(5), gw.Wall("ptfe"), striker)
    alone = assemble(gw.Chain((), ()), gw.Wall("ptfe"), STRIKER)
    rod = assemble(gw.Chain.uniform(5), gw.Rod("steel_440c", 0.1, 0.01), striker)
    lumped = assemble(gw.Chain.uniform(5), gw.LumpedStack((gw.Layer("steel_440c", 6.35e-3,
                                                                    9.525e-3),), 4), striker)
    for asm in (wall, alone, rod, lumped):
        assert RK4.supports(asm)
    # the wall kernel (and the sweeps' packed rows) for a wall or no medium, the media kernel else
    assert RK4.wall_kernel(wall) and RK4.wall_kernel(alone)
    assert not RK4.wall_kernel(rod) and not RK4.wall_kernel(lumped)


def test_dataset_has_the_verlet_layout():
    a = gw.simulate(method="rk4", t_end=2e-4, record="all")
    b = gw.simulate(t_end=2e-4, method="verlet", record="all")
    assert set(a.data_vars) == set(b.data_vars)
    assert set(a.coords) == set(b.coords)
    assert dict(a.sizes) == dict(b.sizes)
    for var in a.data_vars:
        assert a[var].dims == b[var].dims, var
        assert a[var].attrs == b[var].attrs, var
        assert np.all(np.isfinite(a[var].values)), var
    assert set(a.attrs) == set(b.attrs)
    assert a.attrs["method"] == "rk4" and b.attrs["method"] == "verlet"
    assert json.loads(a.attrs["config"])["method"] == "rk4"
    np.testing.assert_array_equal(a.time.values, b.time.values)
    # record="sensors" (the default) keeps the same variables with fewer beads and contacts, and
    # no energies (whole-chain quantities: record="all"); the energy balance is still checked
    s = gw.simulate(method="rk4", t_end=2e-4)
    energies = {v for v in a.data_vars if v.startswith("energy_")}
    assert len(energies) == 7
    assert set(s.data_vars) == set(a.data_vars) - energies
    assert 0 < s.attrs["energy_balance_error"] < 1e-4
    assert s.sizes["bead"] < a.sizes["bead"]
    np.testing.assert_array_equal(s.sensor_force.values, a.sensor_force.values)


@pytest.mark.parametrize("kw", [{}, {"medium": gw.Wall("ptfe")}, {"gravity": False},
                                {"medium": gw.Wall("ptfe"), "gravity": False, "initial": "touching"}])
def test_clipped_forces_never_pull_and_contact_forces_match_verlet(kw):
    """clip=True: no recorded force is negative (a kink left inside a step, or an overlap near zero,
    is interpolated through the overlap, not through the force), and every contact force at the
    automatic step is as close to a fine Verlet run as Verlet's own automatic step (measured rk4
    1.2e-4, 6.8e-4, 2.5e-4 vs Verlet 3.1e-4, 2.5e-3, 3.6e-4; the cubic in t through the force
    once dipped to -0.1 N, 1.8e-3 off)."""
    ds = gw.simulate(method="rk4", **kw)
    assert ds.contact_force.values.min() >= 0.0
    assert ds.medium_force.values.min() >= 0.0
    fine = gw.simulate(dt=2.5e-8, **kw).contact_force.values
    auto = gw.simulate(**kw).contact_force.values
    assert _rel(ds.contact_force.values, fine) < max(1.5 * _rel(auto, fine), 3e-4)


def test_automatic_step_is_fourth_root_of_the_accuracy():
    """The fixed automatic step dt = C accuracy^(1/4) t_c, t_c the bead-bead contact time of
    Eq. (7) (paper's case), C = 0.45; the automatic run lets the step follow the contacts with
    omega * h = 1.65 accuracy^(1/4) (both calibrated: sensor-force error <= 1e-4 at accuracy 1e-4
    on steel, brass and PTFE walls, 0.2..0.8 m/s, 20 and 40 beads, gamma_w 0..68 kg/s; measured
    4.8e-5..8.4e-5 with the step control), never longer than 4 dt."""
    for acc in (1e-4, 1e-6):
        prep = prepare_run(method="rk4", accuracy=acc, t_end=1e-4, record="sensors")
        mu = 0.5 * 4 / 3 * math.pi * R**3 * STEEL.density
        k = hertz_stiffness(STEEL, R, STEEL, R)
        const = 2 * quad(lambda x: 1 / math.sqrt(1 - x**2.5), 0, 1)[0] * 1.25**0.4  # 3.2180...
        t_c = const * mu**0.4 * prep.asm.impact_velocity ** -0.2 * k**-0.4
        # 3.218 is rounded in timestep.py: rel 1e-4
        assert prep.dt_auto == pytest.approx(0.45 * acc**0.25 * t_c, rel=1e-4)
        assert choose_time_step(prep.asm, acc, "rk4") == prep.dt_auto
        assert prep.step_control == pytest.approx(1.65 * acc**0.25, rel=1e-12)
        assert prep.dt == pytest.approx(4 * prep.dt_auto, rel=1e-12)  # the largest step
        # Verlet's 0.5 sqrt(accuracy) law from the same time scale
        verlet = prepare_run(method="verlet", accuracy=acc)
        assert verlet.step_control == 0.0
        assert prep.dt_auto / verlet.dt == pytest.approx(0.9 * acc**-0.25, rel=1e-12)
        ds = gw.simulate(method="rk4", accuracy=acc, t_end=1e-4, record="sensors")
        # the stiffest contact sets the step: omega * h reaches the target, never much above it
        # (omega is taken at the step start; it grows within a step by a few per cent at most)
        assert prep.step_control <= ds.attrs["max_omega_dt"] < 1.1 * prep.step_control
        assert ds.attrs["step_control"] == prep.step_control
        assert ds.attrs["dt_s"] <= prep.dt
    # a given dt is a fixed step
    ds = gw.simulate(method="rk4", dt=1e-6, t_end=1e-4, record="sensors")
    assert ds.attrs["dt_s"] == 1e-6 and ds.attrs["step_control"] == 0.0 and ds.attrs["steps"] == 100


def test_step_control_takes_fewer_steps_for_the_same_accuracy():
    """Against fixed steps at the automatic dt, the controlled step is as accurate on the paper's
    case (sensor force against a fine Verlet run; measured 5.9e-5 vs 6.1e-5) in fewer steps
    (measured 792 vs 968: the chain is quiet after 0.8 ms, its contacts soft)."""
    ref = gw.simulate(dt=2e-9, record="sensors").sensor_force.values
    auto = gw.simulate(method="rk4", record="sensors")
    fixed = gw.simulate(method="rk4", record="sensors", dt=prepare_run(method="rk4").dt_auto)
    err_auto = _rel(auto.sensor_force.values, ref)
    err_fixed = _rel(fixed.sensor_force.values, ref)
    assert err_auto < 1e-4 and err_fixed < 1e-4
    assert err_auto < 1.2 * err_fixed
    assert auto.attrs["steps"] < 0.9 * fixed.attrs["steps"]


def test_many_legitimate_events_are_not_taken_for_chatter():
    """1,000 beads with gaps of 3 um and random velocities of up to 1 m/s: ~200 contacts close
    within the first few microseconds. Under step control every event ends a step; the chatter
    guard counts events within a window of the largest step (allowing every contact one opening
    and one closing there), so this runs to the end like fixed steps of the automatic dt (found by
    review: the guard first counted consecutive event-ended steps, and stopped at 4.3 us)."""
    prep = prepare_run(gw.Chain.uniform(1000, damping=0.0), gw.Wall("steel_440c", damping=0.0),
                       method="rk4", record="sensors", gravity=False, initial="touching",
                       t_end=1e-4)
    nb = prep.asm.n_bodies

    # every contact open by 3 um, random velocities
    asm = dataclasses.replace(prep.asm, u0=3e-6 * (nb - np.arange(nb)).astype(float),
                              v0=np.random.default_rng(1).uniform(-1.0, 1.0, nb))

    def run(control, dt):
        p = dataclasses.replace(prep, asm=asm, dt=dt, step_control=control)
        return gw.RK4.integrate(p).stats

    fixed = run(0.0, prep.dt_auto)
    controlled = run(prep.step_control, prep.dt)
    assert fixed.status == 0 and controlled.status == 0  # finished
    assert controlled.t_stop == prep.t_end
    assert controlled.events == pytest.approx(fixed.events, rel=0.02)  # the same events, about
    assert controlled.events > 1000


def test_controlled_steps_never_exceed_the_largest_step_and_end_at_t_end():
    """A quiet chain (no impact, no gravity) takes steps of the largest step h_max; a record of
    10.05 or 10.09 h_max must not end with a step longer than h_max (found by review: the last
    step was stretched to 1.09 h_max), and every sample, t_end included, is finite."""
    quiet = gw.Striker(velocity=1e-12)
    prep = prepare_run(striker=quiet, method="rk4", record="all", gravity=False,
                       initial="touching")
    for frac in (10.05, 10.09, 3.5):
        t_end = frac * prep.dt
        p = dataclasses.replace(prep, options=prep.options.replace(t_end=t_end),
                                t_out=np.linspace(0.0, t_end, 11))
        res = gw.RK4.integrate(p)
        assert res.stats.status == 0 and res.stats.t_stop == t_end
        assert res.stats.max_step <= prep.dt * (1 + 1e-12)
        assert np.isfinite(res.u).all() and np.isfinite(res.f).all()
        assert np.isfinite(res.top).all()


def test_config_and_command_line_select_rk4():
    from granwave.config import build_run
    from granwave.present.cli import app

    run = build_run({"method": "rk4", "wall": "ptfe", "t_end": "0.8ms"})
    assert run.options.method == "rk4"
    want = summary(gw.simulate(run, record="sensors"))
    runner = CliRunner()
    res = runner.invoke(app, ["simulate", "--method", "rk4", "--wall", "ptfe", "--t-end", "0.8ms",
                              "--json"])
    assert res.exit_code == 0, res.output
    got = json.loads(res.stdout)
    assert got["dt_s"] == want["dt_s"]
    assert got["psw_tof_s"] == pytest.approx(want["psw_tof_s"], rel=1e-12)
    # a rod too (the media kernel)
    res = runner.invoke(app, ["simulate", "--method", "rk4", "--rod", "steel_440c", "--length", "0.1",
                              "--t-end", "0.8ms", "--json"])
    assert res.exit_code == 0, res.output
    got = json.loads(res.stdout)
    want = summary(gw.simulate(build_run({"method": "rk4", "rod": "steel_440c", "length": 0.1,
                              "t_end": "0.8ms"}), record="sensors"))
    assert got["steps"] == want["steps"]
    assert got["psw_tof_s"] == pytest.approx(want["psw_tof_s"], rel=1e-12)
