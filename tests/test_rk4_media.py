"""rk4 on rods, layered stacks and lumped media (granwave.solver.rk4.integrate_rk4_media).

References: the Verlet kernel at fine steps (an independent scheme: second order, its own wave
history and breakpoints; dt = 2.5e-8 s is within ~2e-6 of the peak), rk4 itself at fine steps
(it agrees with that Verlet run to 6e-8 of the sensor-force peak), closed forms (the
semi-infinite rod) and conservation (energy, momentum).

Measured (this file's cases): at the default accuracy the paper's rods and composites (Figs. 7-9)
give every metric within 2.4e-5 of fine Verlet (Verlet at its default accuracy: up to 2.7e-4);
the energy balance closes to 1.1e-6..1.5e-6 of the impact energy at accuracy 1e-6 (lumped media
1e-10), and every energy term agrees with fine Verlet to 5e-6.

Order: on a rod and on a stack of thick layers the sensor force converges as dt^4 from dt = 3.2e-6
to 8e-7 s, as on a wall (tests/test_rk4.py: below that the delta^(3/2) onset at each closing
limits it to 2.5). The paper's thin steel layer (6.35 mm, transit 1.25 us) caps the step below
that range; there rk4 converges at order ~3 and is 250-1000x more accurate than Verlet at the
same step.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

import granwave as gw
from granwave.metrics.waves import summary
from granwave.model.contact import hertz_stiffness
from granwave.solver import rk4 as RK4
from granwave.solver.assembly import assemble
from granwave.solver.simulate import prepare_run

INCH = 25.4e-3
R = 9.525e-3  # the paper's rods and layers
STEEL = gw.get_material("steel_440c")
L = gw.Layer
#: Fig. 7's 6 in rod, Fig. 8's 2 in steel on 25.4 mm PTFE, and the paper's composite (6.35 mm steel on
#: 25.4 mm PTFE: Fig. 8's first point, Fig. 9's upper layer)
ROD = gw.Rod("steel_440c", 6 * INCH, R)
THICK = gw.LayeredStack((L("steel_440c", 2 * INCH, R), L("ptfe", 25.4e-3, R)))
PAPER = (L("steel_440c", 6.35e-3, R), L("ptfe", 25.4e-3, R))
STACK = gw.LayeredStack(PAPER)


def _rel(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


# ---------------------------------------------------------------------------------------------
# order


@pytest.mark.parametrize("medium", [ROD, THICK], ids=["rod", "two-layer stack"])
def test_fourth_order_on_a_rod_and_a_two_layer_stack(medium):
    """Slope of log(error) against log(dt) ~4 for dt = 3.2e-6, 1.6e-6, 8e-7 s (the automatic steps
    for accuracy ~1e-3 .. 5e-6), window 0.9 ms (incident wave, PSW). Measured errors 1.07e-3,
    6.2e-5, 6.2e-6 (rod: ratios 2^4.1, 2^3.3, slope 3.7) and 1.0e-3, 5.7e-5, 5.8e-6 (stack: the
    same), as on a wall; Verlet would give 2, an untracked wave jump 1."""
    kw = {"medium": medium, "output_interval": 1e-6, "record": "sensors", "t_end": 0.9e-3}
    ref = gw.simulate(method="rk4", dt=2e-8, **kw).sensor_force.values[:, 0]
    # the fine run is the solution: measured 6e-8 from Verlet at 5e-9 s (its own error ~6e-8)
    ver = gw.simulate(method="verlet", dt=5e-9, **kw).sensor_force.values[:, 0]
    assert _rel(ref, ver) < 3e-7
    dts = np.array([3.2e-6, 1.6e-6, 8e-7])
    err = [_rel(gw.simulate(method="rk4", dt=dt, **kw).sensor_force.values[:, 0], ref) for dt in dts]
    slope = np.polyfit(np.log(dts), np.log(err), 1)[0]
    assert 3.4 < slope < 5.0, (slope, err)
    assert err[-1] < 2e-5, err


def test_thin_layer_stack_converges_at_the_steps_its_transit_allows():
    """The paper's composite: a step is at most the 6.35 mm steel layer's transit (1.25 us), where
    the delta^(3/2) onsets of the closings (and their hundreds of reverberations in the steel
    layer, each a breakpoint) already limit the order. Measured: rk4 1.36e-5, 1.71e-6, 2.2e-7
    for dt = 1.2e-6, 6e-7, 3e-7 s (ratios 7.95, 7.7), Verlet 3.5e-3, 8.7e-4, 2.2e-4."""
    kw = {"medium": STACK, "output_interval": 1e-6, "record": "sensors", "t_end": 0.9e-3}
    ref = gw.simulate(method="rk4", dt=2e-8, **kw).sensor_force.values[:, 0]
    dts = (1.2e-6, 6e-7, 3e-7)
    err = np.array([_rel(gw.simulate(method="rk4", dt=dt, **kw).sensor_force.values[:, 0], ref)
                    for dt in dts])
    assert np.all(err[:-1] / err[1:] > 5.5), err  # better than order 2.5
    assert err[0] < 4e-5, err
    verlet = _rel(gw.simulate(method="verlet", dt=dts[-1], **kw).sensor_force.values[:, 0], ref)
    assert err[0] < 0.1 * verlet  # rk4 at 4x the step is still 16x closer (measured)


# ---------------------------------------------------------------------------------------------
# the paper's media: rk4 at the default accuracy against fine Verlet

PAPER_MEDIA = {
    "fig7 rod 0.25 in": gw.Rod("steel_440c", 0.25 * INCH, R),
    "fig7 rod 4 in": gw.Rod("steel_440c", 4 * INCH, R),
    "fig7 rod 24 in": gw.Rod("steel_440c", 24 * INCH, R),
    "fig8 L_u 0.25 in": STACK,
    "fig8 L_u 4 in": gw.LayeredStack((L("steel_440c", 4 * INCH, R), L("ptfe", 25.4e-3, R))),
    "fig9 L_d 0.375 in": gw.LayeredStack((L("steel_440c", 6.35e-3, R), L("ptfe", 0.375 * INCH, R))),
    "fig9 L_d 6 in": gw.LayeredStack((L("steel_440c", 6.35e-3, R), L("ptfe", 6 * INCH, R))),
}


@pytest.mark.parametrize("name", list(PAPER_MEDIA))
def test_default_accuracy_agrees_with_fine_verlet(name):
    """The metrics of the paper's figures at the default accuracy (1e-4): measured within 1.9e-5
    (times of flight <= 3.8e-6, ratios <= 2.4e-5, incident peak 1e-5, wall contact time 1.9e-5,
    the medium's largest displacement 2.3e-5); Verlet's own default run differs by up to 2.7e-4
    (the SSW ratio on Fig. 9's thin PTFE) from the same reference."""
    medium = PAPER_MEDIA[name]
    ds = gw.simulate(medium=medium, method="rk4", record="sensors")
    assert ds.attrs["method"] == "rk4"
    a = summary(ds)
    b = summary(gw.simulate(medium=medium, dt=2.5e-8, record="sensors"))
    assert a["psw_tof_s"] == pytest.approx(b["psw_tof_s"], rel=1e-4)
    assert a["psw_ratio"] == pytest.approx(b["psw_ratio"], rel=2e-4)
    assert a["incident_peak_N"] == pytest.approx(b["incident_peak_N"], rel=1e-4)
    assert (a["ssw_tof_s"] is None) == (b["ssw_tof_s"] is None)
    if b["ssw_tof_s"] is not None:
        assert a["ssw_tof_s"] == pytest.approx(b["ssw_tof_s"], rel=1e-4)
        assert a["ssw_ratio"] == pytest.approx(b["ssw_ratio"], rel=2e-4)
    assert a["wall_contact_time_s"] == pytest.approx(b["wall_contact_time_s"], rel=1e-4)
    assert a["max_medium_displacement_m"] == pytest.approx(b["max_medium_displacement_m"],
                                                           rel=2e-4)


def test_whole_record_on_the_thin_layer_stack():
    """The whole 1.5 ms on the paper's composite, its last bead bouncing on the stack five times:
    sensor force within 1.6e-5 of fine Verlet, medium force 4e-5 (Verlet at its default accuracy:
    1.3e-4, 1.7e-4), in 1443 steps of which 357 end at a breakpoint (Verlet: 8708 and 1234). A
    lookup at a breakpoint once missed the jump's records by a rounding error (t_j + tau - tau),
    which broke the jump's cascade: 6e-4 and 2.4e-4 then."""
    kw = {"medium": STACK, "record": "sensors"}
    ds = gw.simulate(method="rk4", **kw)
    ref = gw.simulate(method="verlet", dt=5e-9, **kw)
    assert _rel(ds.sensor_force.values, ref.sensor_force.values) < 5e-5
    assert _rel(ds.medium_force.values, ref.medium_force.values) < 1e-4
    assert ds.attrs["delay_breakpoints"] < 1000 and ds.attrs["steps"] < 3000


def test_thin_layers_keep_the_breakpoints_bounded():
    """Three 4 mm layers of steel, PTFE and brass reflect every wave jump back and forth: its
    arrivals multiply. With the jump tolerances of the kernel (not tied to the accuracy: at 1e-6
    that gave 465,521 breakpoints and 11 s) the whole record takes 2705 steps and 1166
    breakpoints; over 0.6 ms the sensor force is within 5.4e-6 (accuracy 1e-4) and 1.9e-6 (1e-6)
    of fine Verlet, the medium force 4.9e-5 and 4.5e-5 (Verlet's own: 1.6e-5 between 2.5e-8
    and 1e-8 s). (Verlet: the test below.)"""
    stack = gw.LayeredStack((L("steel_440c", 4e-3, R), L("ptfe", 4e-3, R), L("brass", 4e-3, R)))
    for acc in (1e-4, 1e-6):
        ds = gw.simulate(medium=stack, method="rk4", accuracy=acc, record="sensors")
        assert ds.attrs["steps"] < 10_000 and ds.attrs["delay_breakpoints"] < 5_000, acc
    kw = {"medium": stack, "record": "sensors", "t_end": 0.6e-3}
    ref = gw.simulate(method="verlet", dt=2.5e-8, **kw)
    for acc, tol in ((1e-4, 2e-5), (1e-6, 1e-5)):
        ds = gw.simulate(method="rk4", accuracy=acc, **kw)
        assert _rel(ds.sensor_force.values, ref.sensor_force.values) < tol, acc
        assert _rel(ds.medium_force.values, ref.medium_force.values) < 1e-4, acc


def test_verlet_on_thin_layers_tracks_the_jumps_in_bounded_time():
    """Verlet on the same three 4 mm layers, by 1 ms: with the wave-jump tolerance 1e-5 x the
    impact velocity (1e-6 gave 820,855 breakpoints, 55 s) it tracks ~161,000 breakpoints. Each
    used to end a step (161,520 at the default accuracy, 0.6 s of kernel); now only the 2063 up-
    going jumps that reach the top above 1e-4 x the impact velocity (rk4's TOP_TOL) do, and the
    others (the interfaces' and the base's arrivals, smaller ones at the top) are left and right
    records of the wave history inside a step (0.085 s). Against rk4 at 1e-8, at the default
    accuracy (before -> after): sensor force 9.4e-5 -> 1.18e-4, medium force 2.35e-4 -> 4.0e-4
    (the top jumps below the tolerance sit inside steps); at 1e-3 both unchanged (3.7e-4, 5.2e-4);
    at 3e-5 3.5e-5 and 1.25e-4 in 0.095 s. A lookup at a breakpoint (t_j + tau - tau) snaps to
    the jump's record, as rk4's does. (The records inside steps are not counted by the kernel's
    stats: that their cascade is still tracked shows in the forces.)"""
    stack = gw.LayeredStack((L("steel_440c", 4e-3, R), L("ptfe", 4e-3, R), L("brass", 4e-3, R)))
    kw = {"medium": stack, "record": "sensors", "t_end": 1e-3}
    ref = gw.simulate(method="rk4", accuracy=1e-8, **kw)
    for acc, n_bp, tol_s, tol_m in ((1e-4, 2063, 1.5e-4, 5e-4), (1e-3, 2074, 5e-4, 7e-4)):
        ds = gw.simulate(method="verlet", accuracy=acc, **kw)
        assert ds.attrs["method"] == "verlet"
        # steps that end at a breakpoint: the jumps that reach the top, as rk4's (797 here)
        assert 0.8 * n_bp < ds.attrs["delay_breakpoints"] < 1.2 * n_bp, ds.attrs["delay_breakpoints"]
        assert _rel(ds.sensor_force.values, ref.sensor_force.values) < tol_s, acc
        assert _rel(ds.medium_force.values, ref.medium_force.values) < tol_m, acc


# ---------------------------------------------------------------------------------------------
# energy and momentum

ENERGY_MEDIA = {
    "rod": ROD,
    "stack": STACK,
    "absorbing rod": gw.Rod("steel_440c", 0.05, R, base="absorbing"),
    "lumped": gw.LumpedStack(PAPER, 8),
    "lumped absorbing": gw.LumpedStack(PAPER, 8, base="absorbing"),
}


@pytest.mark.parametrize("name", list(ENERGY_MEDIA))
def test_energy_balance_closes_and_matches_verlet(name):
    """Kinetic + contact + gravity + medium (the work done on a delay medium, a lumped medium's
    own energy and what its absorbing base took) + dissipated = the start, to 1.1e-6..1.5e-6 of
    the impact energy at accuracy 1e-6 (2e-5..4e-5 at the default), lumped media to 1e-10; every
    term agrees with fine Verlet to 4.9e-6 (the stack's medium energy; lumped: 1.4e-9)."""
    medium = ENERGY_MEDIA[name]
    kw = dict(medium=medium, t_end=1.5e-3)
    ds = gw.simulate(method="rk4", accuracy=1e-6, **kw, record="all")
    e_in = ds.attrs["impact_energy_J"]
    e = ds.energy_total.values
    lumped = isinstance(medium, gw.LumpedStack)
    assert np.max(np.abs(e - e[0])) / e_in < (1e-8 if lumped else 5e-6)
    assert ds.attrs["energy_balance_error"] < (1e-8 if lumped else 5e-6)
    assert ds.energy_dissipated_chain.values[-1] > 0.3 * e_in
    assert ds.energy_dissipated_wall.values[-1] > 0.05 * e_in
    assert ds.energy_medium.values[-1] > 0.03 * e_in
    ver = gw.simulate(method="verlet", accuracy=1e-6, dt=None if lumped else 2.5e-8, **kw, record="all")
    for var in ("energy_total", "energy_kinetic", "energy_contact", "energy_medium",
                "energy_dissipated_chain", "energy_dissipated_wall"):
        assert np.max(np.abs(ds[var].values - ver[var].values)) / e_in < 1e-5, var
    default = gw.simulate(method="rk4", **kw, record="all")
    assert default.attrs["energy_balance_error"] < 1e-4  # measured 4.3e-5 at most


def test_undamped_rod_conserves_energy_and_momentum():
    """No dissipation anywhere: the chain's energy goes into the rod and back. Measured drift 8.8e-5
    (accuracy 1e-4), 3.7e-6 (1e-6); over the first 0.3 ms, before the late re-contacts whose event
    times set the maximum, 2.9e-5 and 3.3e-7 (fourth order: ~100x for 100^(1/4) in the step; the
    wall kernel gives the same there). Momentum: the chain's changes by the impulse the rod took."""
    chain = gw.Chain.uniform(20, damping=0.0)
    rod = gw.Rod("steel_440c", 6 * INCH, R, damping=0.0)
    kw = dict(gravity=False, initial="touching", t_end=1.5e-3, method="rk4")
    drift, early = [], []
    for acc in (1e-4, 1e-6):
        ds = gw.simulate(chain, rod, accuracy=acc, **kw, record="all")
        e = ds.energy_total.values
        d = np.abs(e - e[0]) / ds.attrs["impact_energy_J"]
        drift.append(d.max())
        early.append(d[ds.time.values <= 3e-4].max())
        assert ds.energy_dissipated_chain.values[-1] == 0.0
        assert ds.energy_dissipated_wall.values[-1] == 0.0
    assert drift[1] < 1e-5 and early[1] < 1e-6, (drift, early)
    assert early[0] / early[1] > 50, early
    # momentum, on 0.1 us samples (the trapezoid impulse of the steel rod's sharp pulses on the
    # default 0.5 us samples is 1e-4 off; on these measured 4e-6)
    ds = gw.simulate(chain, rod, accuracy=1e-6, output_interval=1e-7, **kw, record="all")
    m = ds.attrs["bead_mass_kg"]
    p = m * ds.velocity.sum("bead").values
    f = ds.medium_force.values
    impulse = np.concatenate([[0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(ds.time.values))])
    assert np.max(np.abs(p - (p[0] - impulse))) / abs(p[0]) < 1e-5
    assert p[-1] < 0  # the chain bounced


# ---------------------------------------------------------------------------------------------
# closed forms, the static state, the lumped twin


def test_semi_infinite_rod_limit_equals_hertz_contact_plus_impedance_dashpot():
    """A rod too long for its reflection to return acts as a dashpot of impedance rho c S on a
    massless top (the closed form of tests/test_physics.py): measured 2e-5 at the default accuracy,
    1.6e-7 at 1e-6 (the sample-spaced comparison's own level)."""
    rod = gw.Rod("ptfe", length=2.0, radius=4e-3, damping=0.0)
    striker = gw.Striker(velocity=0.4, material=STEEL, radius=4.76e-3)
    kw = dict(striker=striker, sensors=(), gravity=False, initial="touching", t_end=3e-4,
              output_interval=1e-6, method="rk4")
    lay = rod.layers[0]
    m = 4 / 3 * math.pi * 4.76e-3**3 * STEEL.density
    a = hertz_stiffness(STEEL, 4.76e-3, lay.material)

    def f(t, y):  # sphere x, v; massless rod top w moving with P / Z
        d = max(y[0] - y[2], 0.0)
        p = a * d**1.5
        return [y[1], -p / m, p / lay.impedance]

    for acc, tol in ((1e-4, 1e-4), (1e-6, 2e-6)):
        ds = gw.simulate(gw.Chain((), ()), rod, accuracy=acc, **kw)
        sol = solve_ivp(f, (0, 3e-4), [0.0, 0.4, 0.0], t_eval=ds.time.values, rtol=1e-12,
                        atol=1e-16, method="DOP853")
        p_ref = a * np.maximum(sol.y[0] - sol.y[2], 0) ** 1.5
        assert _rel(ds.medium_force.values, p_ref) < tol, acc
        assert _rel(ds.medium_displacement.values, sol.y[2]) < tol, acc


@pytest.mark.parametrize("medium", [ROD, STACK, gw.LumpedStack(PAPER, 10)],
                         ids=["rod", "stack", "lumped"])
def test_static_initial_state_is_an_equilibrium(medium):
    """As tests/test_physics.py's for Verlet: nothing moves when nothing hits the chain."""
    chain = gw.Chain.uniform(20, damping=0.0)
    ds = gw.simulate(chain, medium, striker=gw.Striker(velocity=1e-9, mass_kg=1e-10),
                     precompression=0.5, t_end=3e-4, sensors=(7,), method="rk4")
    u = ds.displacement.sel(bead=slice(1, None)).values
    assert np.abs(u - u[0]).max() < 1e-12
    top = ds.medium_displacement.values
    assert np.abs(top - top[0]).max() < 1e-12
    assert ds.medium_force.values[0] == pytest.approx(ds.attrs["static_medium_load_N"], rel=1e-9)


def test_lumped_stack_agrees_with_verlet_and_converges_to_the_delay_model():
    """A lumped stack is more bodies: rk4 at the default accuracy is within 1e-5 of Verlet's
    (measured 8e-6; Verlet takes 761,493 steps of the element period's rule, rk4 84,716). As the
    elements are refined the rk4 lumped twin approaches the rk4 delay model at second order in dx,
    as Verlet's does (tests/test_physics.py)."""
    kw = {"t_end": 1.0e-3, "record": "sensors", "output_interval": 1e-6}
    lumped = gw.LumpedStack(PAPER, 8)
    a = gw.simulate(medium=lumped, method="rk4", **kw)
    b = gw.simulate(medium=lumped, method="verlet", accuracy=1e-6, **kw)
    assert _rel(a.sensor_force.values, b.sensor_force.values) < 3e-5
    assert _rel(a.medium_force.values, b.medium_force.values) < 3e-5
    assert a.attrs["steps"] < 0.2 * gw.simulate(medium=lumped, method="verlet", **kw).attrs["steps"]
    exact = gw.simulate(medium=STACK, method="rk4", accuracy=1e-6, **kw)
    errs = []
    for n in (8, 16, 32):
        ds = gw.simulate(medium=gw.LumpedStack.from_medium(STACK, n), method="rk4", **kw)
        errs.append(max(_rel(ds.sensor_force.values, exact.sensor_force.values),
                        _rel(ds.medium_force.values, exact.medium_force.values)))
    assert errs[0] > errs[1] > errs[2]
    assert errs[1] / errs[2] > 2.5, errs
    assert errs[2] < 5e-3, errs


def test_media_kernel_on_a_wall_matches_the_wall_kernel():
    """The media kernel runs a wall too (the method sends walls to the wall kernel): the same steps
    and events, forces within 3e-6 of the peak (measured 7e-7 and 1.1e-6: its forces come from the
    interpolated state, the wall kernel's from forces and their rates), the same energy rows."""
    for wall in ("steel_440c", "ptfe"):
        prep = prepare_run(method="rk4", medium=gw.Wall(wall), record="sensors")
        args = (prep.asm, prep.dt, prep.t_end, prep.t_out, prep.rec_bodies, prep.rec_links, True)
        a = RK4.integrate_rk4(*RK4.kernel_args(*args, step_control=prep.step_control))
        b = RK4.integrate_rk4_media(*RK4.media_kernel_args(*args, step_control=prep.step_control))
        np.testing.assert_array_equal(a[6][:2], b[6][:2])  # steps, events
        assert _rel(b[2], a[2]) < 3e-6
        np.testing.assert_allclose(b[5], a[5], rtol=1e-12, atol=1e-18)


# ---------------------------------------------------------------------------------------------
# sweeps, the history's helpers


def test_sweeps_integrate_rk4_on_media_like_simulate():
    """run_batch sends rk4 runs on rods, stacks and lumped media to the media kernel (the packed
    rows are the wall kernel's), on its threads: the metrics of summary(simulate(...))."""
    from granwave.config import build_run
    from granwave.solver.batch import SCALAR_METRICS, run_batch

    specs = [{"rod": "steel_440c", "length": 0.1524, "radius": R},
             {"layers": "steel_440c:6.35mm,ptfe:25.4mm", "radius": R},
             {"wall": "ptfe"}]
    runs = [build_run({"method": "rk4", "t_end": 1e-3, **s}) for s in specs]
    wants = [(summary(ds), ds.sensor_force.isel(sensor=0).values)
             for ds in (gw.simulate(run, record="sensors") for run in runs)]
    for threads in (1, 2):
        results = run_batch(runs, threads=threads, histories=("sensor_force",))
        for res, (want, force) in zip(results, wants, strict=True):
            assert res.error is None and res.warnings == [], res.error
            for k in SCALAR_METRICS:
                if want.get(k) is None:
                    assert res.metrics[k] is None, k
                else:
                    assert res.metrics[k] == pytest.approx(want[k], rel=1e-12, abs=0), k
            np.testing.assert_allclose(res.histories["sensor_force"], force, rtol=1e-13)


def test_history_lookup_and_integral():
    """_locate's limits at a record pair (a jump) and its snap to records within eps; _wave is the
    Hermite cubic (exact for a cubic); _b0_integral's running integral is exact for the pieces
    (and continuous across a jump)."""
    ht = np.array([0.0, 1.0, 2.0, 2.0, 3.0])  # a jump at t = 2 (records 2 and 3)
    hw = np.zeros((5, 5))
    hw[:, 2] = [0.0, 1.0, 8.0, 5.0, 6.0]  # b_0: t^3 up to the jump, then 5 + (t - 2)
    hw[:, 3] = [0.0, 3.0, 12.0, 1.0, 1.0]
    for k in range(5):
        RK4._accumulate(ht, hw, k)
    assert RK4._locate(ht, 5, 2.0, False, -1, 0.0) == 1  # left limit: the interval [1, 2]
    assert RK4._locate(ht, 5, 2.0, True, -1, 0.0) == 3  # right limit: [2 (right), 3]
    q = 2.0 - 1e-15
    assert RK4._locate(ht, 5, q, True, -1, 0.0) == 1  # just before: the left side
    assert RK4._locate(ht, 5, q, True, -1, 1e-12) == 3  # snapped to the jump's right record
    for t in (0.3, 1.0, 1.7):
        p = RK4._locate(ht, 5, t, False, 0, 0.0)
        val, rate = RK4._wave(ht, hw, 5, p, t, 2, 0.0)
        assert val == pytest.approx(t**3, rel=1e-13) and rate == pytest.approx(3 * t**2, rel=1e-13)
    p = RK4._locate(ht, 5, 2.5, True, 0, 0.0)
    assert RK4._wave(ht, hw, 5, p, 2.5, 2, 0.0)[0] == pytest.approx(5.5, rel=1e-15)
    assert RK4._b0_integral(ht, hw, 5, -1, -2.0, 0.25) == -0.5  # the static state before t = 0

    def integral(t):
        return RK4._b0_integral(ht, hw, 5, RK4._locate(ht, 5, t, True, 0, 0.0), t, 0.25)

    assert integral(1.7) == pytest.approx(1.7**4 / 4, rel=1e-13)
    assert integral(2.5) == pytest.approx(4.0 + 5.0 * 0.5 + 0.5 * 0.25, rel=1e-13)
    assert integral(3.5) == pytest.approx(4.0 + 5.5 + 6.0 * 0.5 + 0.5 * 0.25, rel=1e-13)
    assert quad(lambda t: t**3, 0, 1.7)[0] == pytest.approx(integral(1.7), rel=1e-12)


def test_every_assembly_is_supported():
    striker = gw.Striker()
    for medium in (ROD, STACK, gw.LumpedStack(PAPER, 4), gw.LumpedStack(PAPER, 4, base="absorbing"),
                   gw.Rod("ptfe", 0.05, R, base="absorbing")):
        assert RK4.supports(assemble(gw.Chain.uniform(5), medium, striker))
