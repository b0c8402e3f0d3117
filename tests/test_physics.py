"""Physics of the simulator against exact solutions and conservation laws."""

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

import granwave as gw
from granwave.model.contact import hertz_stiffness

STEEL = gw.get_material("steel_440c")
R = 4.76e-3


def single_sphere(medium, velocity=0.5, **kw):
    striker = gw.Striker(velocity=velocity, material=STEEL, radius=R)
    return gw.simulate(gw.Chain((), ()), medium, striker=striker, sensors=(), gravity=False,
                       initial="touching", **kw)


def test_single_sphere_contact_time_matches_eq7_and_restitution_is_one():
    """Eq. (7) is exact for an undamped sphere on an immovable wall without gravity."""
    v = 0.5
    ds = single_sphere(gw.Wall("ptfe", damping=0.0), v, t_end=4e-4, output_interval=1e-7)
    m = 4 / 3 * math.pi * R**3 * STEEL.density
    a_w = hertz_stiffness(STEEL, R, gw.get_material("ptfe"))
    # the constant 3.218 from its integral, independently of granwave
    const = 2 * quad(lambda x: 1 / math.sqrt(1 - x**2.5), 0, 1)[0] * 1.25**0.4
    t_c = const * m**0.4 * v**-0.2 * a_w**-0.4
    f = ds.medium_force.values
    t = ds.time.values
    on = t[f > 0]
    # contact starts at t = 0; sample spacing 1e-7 s bounds the measured end
    assert on[-1] == pytest.approx(t_c, abs=2e-7)
    v_out = ds.velocity.sel(bead=0).values[-1]
    assert -v_out / v == pytest.approx(1.0, abs=1e-4)


def test_undamped_chain_conserves_energy_and_momentum_accounts_for_wall_impulse():
    chain = gw.Chain.uniform(20, damping=gw.LinearDashpot(0.0))
    ds = gw.simulate(chain, gw.Wall("ptfe", damping=0.0), gravity=False, initial="touching",
                     t_end=1.5e-3, dt=5e-8, record="all")
    e = ds.energy_total.values
    e_in = ds.attrs["impact_energy_J"]
    # second-order scheme at dt = 5e-8 s: relative energy error ~1e-6 measured; allow 1e-5
    assert np.max(np.abs(e - e[0])) / e_in < 1e-5
    assert ds.energy_dissipated_chain.values[-1] == 0.0
    m = ds.attrs["bead_mass_kg"]
    p = m * ds.velocity.sum("bead").values
    t = ds.time.values
    impulse = np.concatenate([[0], np.cumsum(0.5 * (ds.medium_force.values[1:]
                                                     + ds.medium_force.values[:-1]) * np.diff(t))])
    # the wall's impulse is the only external one: p(t) = p(0) - J(t)
    assert np.max(np.abs(p - (p[0] - impulse))) / abs(p[0]) < 1e-4
    # the chain bounces: final momentum points away from the wall
    assert p[-1] < 0


def test_damped_energy_balance_closes():
    ds = gw.simulate(medium=gw.Wall("ptfe"), dt=5e-8, record="all")
    e = ds.energy_total.values
    assert np.max(np.abs(e - e[0])) / ds.attrs["impact_energy_J"] < 1e-5
    assert ds.energy_dissipated_chain.values[-1] > 0
    assert ds.energy_dissipated_wall.values[-1] > 0


@pytest.mark.parametrize(("wall", "clip"), [("ptfe", True), ("ptfe", False), ("steel_440c", True)])
def test_convergence_order_on_damped_problem(wall, clip):
    """Slope of log(error) vs log(dt) is the scheme's order 2 with dashpots at every contact.

    The window (0.9 ms) holds the incident wave, the PSW and the SSW. Later, gentle re-contacts
    close with a dashpot jump of ~1e-4 of the peak; when the event time moves across a sample
    between two runs that jump shows in a max-norm difference, which is not integration error.
    """
    kw = {"medium": gw.Wall(wall), "clip": clip, "output_interval": 1e-6, "record": "sensors",
          "t_end": 0.9e-3, "method": "verlet"}
    ref = gw.simulate(dt=2.5e-8, **kw).sensor_force.sel(sensor=7).values
    dts = np.array([1.6e-6, 8e-7, 4e-7, 2e-7])
    err = []
    for dt in dts:
        f = gw.simulate(dt=dt, **kw).sensor_force.sel(sensor=7).values
        err.append(np.max(np.abs(f - ref)) / np.max(np.abs(ref)))
    slope = np.polyfit(np.log(dts), np.log(err), 1)[0]
    assert 1.9 < slope < 2.15, (slope, err)


def test_semi_infinite_rod_limit_equals_hertz_contact_plus_impedance_dashpot():
    """A rod too long for its reflection to return acts as a dashpot of impedance rho c S."""
    steel = gw.get_material("steel_440c")
    rod = gw.Rod("ptfe", length=2.0, radius=4e-3, damping=0.0)
    v = 0.4
    ds = single_sphere(rod, v, t_end=3e-4, dt=2e-9, output_interval=1e-6)
    lay = rod.layers[0]
    assert 2 * lay.transit_time > 3e-4
    z = lay.impedance
    m = 4 / 3 * math.pi * R**3 * steel.density
    a = hertz_stiffness(steel, R, lay.material)

    def f(t, y):  # sphere x, v; massless rod top w moves with P / Z
        d = max(y[0] - y[2], 0.0)
        p = a * d**1.5
        return [y[1], -p / m, p / z]

    sol = solve_ivp(f, (0, 3e-4), [0.0, v, 0.0], t_eval=ds.time.values, rtol=1e-11, atol=1e-15,
                    method="DOP853")
    p_ref = a * np.maximum(sol.y[0] - sol.y[2], 0) ** 1.5
    p = ds.medium_force.values
    assert np.max(np.abs(p - p_ref)) / p_ref.max() < 1e-4
    np.testing.assert_allclose(ds.medium_displacement.values, sol.y[2], atol=1e-4 * sol.y[2].max())


@pytest.mark.parametrize(
    "medium",
    [gw.Rod("steel_440c", length=0.1524, radius=9.525e-3),
     gw.LayeredStack((gw.Layer("steel_440c", 6.35e-3, 9.525e-3),
                      gw.Layer("ptfe", 25.4e-3, 9.525e-3))),
     gw.Rod("steel_440c", length=0.05, radius=9.525e-3, base="absorbing")],
    ids=["rod", "steel-on-ptfe", "absorbing-rod"],
)
def test_dalembert_media_agree_with_lumped_mass_media_as_elements_are_refined(medium):
    kw = {"t_end": 1.0e-3, "record": "sensors", "output_interval": 1e-6}
    exact = gw.simulate(medium=medium, dt=2e-8, **kw)
    errs = []
    for n in (8, 16, 32):
        lumped = gw.simulate(medium=gw.LumpedStack.from_medium(medium, n), dt=2e-8, **kw)
        d_f = np.max(np.abs(lumped.sensor_force.values - exact.sensor_force.values))
        d_m = np.max(np.abs(lumped.medium_force.values - exact.medium_force.values))
        errs.append(max(d_f / exact.sensor_force.max().item(), d_m / exact.medium_force.max().item()))
    # second order in dx: each halving of dx cuts the difference about fourfold
    assert errs[0] > errs[1] > errs[2]
    assert errs[1] / errs[2] > 2.5, errs
    assert errs[2] < 5e-3, errs


@pytest.mark.parametrize(
    "medium",
    [gw.Rod("steel_440c", length=0.1524, radius=9.525e-3),
     gw.LayeredStack((gw.Layer("steel_440c", 6.35e-3, 9.525e-3),
                      gw.Layer("ptfe", 25.4e-3, 9.525e-3)))],
    ids=["rod", "steel-on-ptfe"],
)
def test_delay_media_keep_second_order(medium):
    """Verlet: delays that are no whole number of steps (2L/c / dt is irrational here) keep
    order 2.

    RMS over the record: the max-norm's location jumps between pulses as dt shrinks.
    """
    kw = {"medium": medium, "output_interval": 1e-6, "record": "sensors", "t_end": 0.9e-3,
          "method": "verlet"}
    ref = gw.simulate(dt=6.25e-9, **kw).sensor_force.values[:, 0]
    dts = np.array([4e-7, 2e-7, 1e-7, 5e-8])
    err = [np.sqrt(np.mean((gw.simulate(dt=dt, **kw).sensor_force.values[:, 0] - ref) ** 2))
           / ref.max() for dt in dts]
    slope = np.polyfit(np.log(dts), np.log(err), 1)[0]
    assert 1.8 < slope < 2.2, (slope, err)


@pytest.mark.parametrize(
    "medium",
    [gw.Wall("ptfe"), gw.Rod("steel_440c", 0.1, 9.525e-3),
     gw.LayeredStack((gw.Layer("steel_440c", 6.35e-3, 9.525e-3), gw.Layer("ptfe", 25.4e-3, 9.525e-3))),
     gw.LumpedStack((gw.Layer("steel_440c", 6.35e-3, 9.525e-3), gw.Layer("ptfe", 25.4e-3, 9.525e-3)), 10)],
    ids=["wall", "rod", "stack", "lumped"],
)
def test_static_initial_state_is_an_equilibrium(medium):
    """Under gravity and a precompression, the 'static' start does not move when nothing hits it
    (a 0.1 ug, all but motionless striker): the static overlaps are ~30 nm, the drift must be
    far below them."""
    chain = gw.Chain.uniform(20, damping=0.0)  # a dashpot on a 1e-10 kg striker needs dt ~ 1e-12 s
    ds = gw.simulate(chain, medium, striker=gw.Striker(velocity=1e-9, mass_kg=1e-10),
                     precompression=0.5, t_end=3e-4, sensors=(7,))
    u = ds.displacement.sel(bead=slice(1, None)).values
    assert np.abs(u - u[0]).max() < 1e-12
    top = ds.medium_displacement.values
    assert np.abs(top - top[0]).max() < 1e-12
    assert ds.medium_force.values[0] == pytest.approx(ds.attrs["static_medium_load_N"], rel=1e-9)


def test_kuwabara_kono_damping_dissipates_and_balances():
    chain = gw.Chain.uniform(10, damping=gw.KuwabaraKono(300.0))
    ds = gw.simulate(chain, gw.Wall("ptfe", damping=gw.KuwabaraKono(300.0)), dt=5e-8, sensors=(3,),
                     t_end=1e-3, record="all")
    e = ds.energy_total.values
    assert np.max(np.abs(e - e[0])) / ds.attrs["impact_energy_J"] < 1e-5
    assert ds.energy_dissipated_chain.values[-1] > 0 and ds.energy_dissipated_wall.values[-1] > 0
    # at the impact (t = 0, zero overlap, closing at V) the linear dashpot jumps to gamma V at once,
    # the Kuwabara-Kono force starts from zero with the overlap
    assert ds.contact_force.sel(contact=1).values[0] == 0.0
    lin = gw.simulate(gw.Chain.uniform(10), gw.Wall("ptfe"), sensors=(3,), t_end=1e-5, record="all")
    v = gw.Striker().impact_velocity()
    assert lin.contact_force.sel(contact=1).values[0] == pytest.approx(gw.PAPER_CHAIN_DAMPING * v)


# ------------------------------------------------------------------------------------------------
# issue 22, family 6 (the physics audit): contacts that close late in the record
# ------------------------------------------------------------------------------------------------

def _switches(ds, contact):
    """Times [s] where a contact's force switches between zero and nonzero (closing, opening)."""
    f = ds.contact_force.sel(contact=contact).values
    on = f != 0.0
    return ds.time.values[np.flatnonzero(on[1:] != on[:-1]) + 1]


def test_a_late_closing_is_where_the_run_s_own_gap_closes():
    """The paper's chain on steel from a touching start, literal Eq. 1: bead 7's lower contact
    (contact 8) re-closes at 1,145.12 us (rk4 at accuracy 1e-7, Verlet at dt = 0.5 ns and
    solve_ivp at rtol 1e-11 agree within 1 ns); the default rk4 run closes it 90 ns later, Verlet
    at its default step 322 ns earlier. Each closes where its own gap crosses zero (the first
    sample of the 2 ns grid with a force is the first with a positive gap), and its time error is
    its gap's error before the closing over the closing rate (5 mm/s): the trajectory's error at
    the accuracy target (5e-10 m of gap), not the event's location, which no location within a
    step can improve (docs/numerics.md, "Force jumps")."""
    kw = {"initial": "touching", "clip": False, "t_end": 1.15e-3, "output_interval": 2e-9,
          "sensors": (7, 8)}

    def gap(ds):
        return (ds.displacement.sel(bead=7).values - ds.displacement.sel(bead=8).values
                + float(ds.initial_overlap.sel(contact=8)))

    ref = gw.simulate(accuracy=1e-7, **kw)
    t = ref.time.values
    late = t > 1.1e-3
    f_ref = ref.contact_force.sel(contact=8).values
    k_ref = int(np.flatnonzero(late & (f_ref != 0.0))[0])
    assert t[k_ref] == pytest.approx(1145.12e-6, abs=5e-9)
    i = int(np.searchsorted(t, 1.14e-3))
    rate = (gap(ref)[i + 1] - gap(ref)[i - 1]) / (t[i + 1] - t[i - 1])
    for method in ("rk4", "verlet"):
        ds = gw.simulate(method=method, **kw)
        f = ds.contact_force.sel(contact=8).values
        k = int(np.flatnonzero(late & (f != 0.0))[0])
        k_gap = int(np.flatnonzero(late & (gap(ds) > 0.0))[0])
        assert abs(k - k_gap) <= 1, (method, t[k], t[k_gap])
        predicted = -(gap(ds)[i] - gap(ref)[i]) / rate
        assert t[k] - t[k_ref] == pytest.approx(predicted, abs=4e-9), method


@pytest.mark.parametrize("setup", [{}, {"initial": "touching", "clip": False}],
                         ids=["default", "touching-literal"])
def test_accuracy_contract_on_a_fine_grid_away_from_the_force_jumps(setup):
    """The sensor force of the default run against accuracy 1e-7 on a 5 ns grid: within the 1e-4
    contract (measured 5.9e-5, 4.9e-5) at every sample but those between a closing or opening of
    the sensor's contacts (7, 8) in the run and in the reference, where it differs by the dashpot's
    jump there (up to 3.3e-4 of the peak from a touching start)."""
    a = gw.simulate(output_interval=5e-9, **setup)
    b = gw.simulate(accuracy=1e-7, output_interval=5e-9, **setup)
    t = a.time.values
    fa, fb = a.sensor_force.values[:, 0], b.sensor_force.values[:, 0]
    err = np.abs(fa - fb) / fb.max()
    window = np.zeros(t.size, dtype=bool)
    jump = 0.0
    for c in (7, 8):
        ta, tb = _switches(a, c), _switches(b, c)
        assert ta.size == tb.size, (c, ta, tb)
        fc = b.contact_force.sel(contact=c).values
        for x, y in zip(ta, tb, strict=True):
            window |= (t >= min(x, y) - 5e-9) & (t <= max(x, y) + 5e-9)
            k = int(np.searchsorted(t, y))
            jump = max(jump, 0.5 * abs(fc[k] - fc[k - 1]) / fb.max())
    assert window.sum() < 500  # (a few us of 1.5 ms)
    assert err[~window].max() < 1e-4
    assert err[window].max() < jump + 1e-4
