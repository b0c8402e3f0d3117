"""Thornton's elastic-plastic contact (granwave.model.contact.ElasticPlastic) in the kernels.

The law's math (loading, unloading curve, closed-form restitution) is that of granwave.model.contact;
these tests check that Verlet, both rk4 paths (the media kernel takes every plastic assembly) and
the NumPy reference integrate it, against Thornton's closed form, an independent solve_ivp of the
single impact, each other and the energy balance.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import granwave as gw
from granwave.core.errors import PlasticityWarning
from granwave.model.chain import Chain, Striker
from granwave.model.contact import Dissipation, ElasticPlastic, hertz_stiffness
from granwave.model.materials import get_material
from granwave.model.media import Layer, LayeredStack, LumpedStack, Rod, Wall
from granwave.solver import rk4 as RK4
from granwave.solver.assembly import assemble
from granwave.solver.reference import simulate_reference
from granwave.solver.simulate import prepare_run

MAT = get_material("steel_440c")
R = 4.76e-3
P_Y = 1.0e9  # [Pa] below 1.6 Y of 440C: the law's own limit, not the material's
A = hertz_stiffness(MAT, R, MAT)  # sphere on a flat of the same steel
M = 4.0 / 3.0 * math.pi * R**3 * MAT.density
LAW = ElasticPlastic(P_Y)
V_Y = ElasticPlastic.yield_velocity(A, R, P_Y, M)


def _contact_time(v: float) -> float:
    """Hertz contact time of the sphere on the flat at the speed v (an upper bound past yield)."""
    return 2.94 * (M**2 / (A**2 * v)) ** 0.2


def _impact(v: float, method: str, **kw):
    """A single sphere on a plastic wall, no gravity: (restitution, Dataset). After the contact
    the sphere flies off at a constant speed: e is its last velocity over v."""
    t_c = _contact_time(v)
    ds = gw.simulate(Chain((), ()), Wall(MAT, damping=LAW), striker=Striker(velocity=v, material=MAT, radius=R),
                     t_end=3.0 * t_c, output_interval=t_c / 400.0, sensors=(), gravity=False,
                     method=method, **kw)
    return -float(ds["velocity"].values[-1, 0]) / v, ds


def _impact_ode(v: float) -> tuple[float, float, float]:
    """The same impact by solve_ivp, the law's branches as two phases: loading (Hertz, then linear
    past delta_y) up to the peak overlap (event: zero rate), then the unloading curve of that peak
    down to delta_p (event). Returns (e, peak overlap, delta_p)."""

    def load(t, y):
        return [y[1], -ElasticPlastic.loading_force(y[0], A, R, P_Y) / M]

    def peak(t, y):
        return y[1]

    peak.terminal = True
    peak.direction = -1
    t_c = _contact_time(v)
    s1 = solve_ivp(load, (0.0, 2 * t_c), [0.0, v], method="DOP853", rtol=1e-12, atol=[1e-18, 1e-14],
                   events=peak)
    d_max = float(s1.y_events[0][0][0])
    k_p, d_p = ElasticPlastic.unloading(d_max, A, R, P_Y)

    def unload(t, y):
        return [y[1], -k_p * max(y[0] - d_p, 0.0) ** 1.5 / M]

    def leave(t, y):
        return y[0] - d_p

    leave.terminal = True
    leave.direction = -1
    s2 = solve_ivp(unload, (0.0, 2 * t_c), [d_max, 0.0], method="DOP853", rtol=1e-12,
                   atol=[1e-18, 1e-14], events=leave)
    return -float(s2.y_events[0][0][1]) / v, d_max, d_p


RATIOS = (0.5, 1.0, 1.5, 3.0, 8.0, 20.0)


def test_independent_impact_ode_matches_thorntons_closed_form():
    """solve_ivp of the two phases gives Thornton's e(v) to 1e-9 (its tolerance 1e-12, the event
    location): granwave.model.contact's closed form is that of its own loading and unloading curves."""
    for x in RATIOS:
        e_ode = _impact_ode(x * V_Y)[0]
        e_cf = LAW.restitution_curve([x * V_Y], stiffness=A, mass=M, radius=R)[0]
        assert abs(e_ode - e_cf) < 1e-9, (x, e_ode, e_cf)


@pytest.mark.parametrize("method, accuracy", [("rk4", 1e-8), ("verlet", 1e-7)])
def test_restitution_of_a_single_sphere_is_thorntons(method, accuracy):
    """e(v) from 0.5 to 20 V_y within 1e-6 of Thornton's closed form and of solve_ivp, e = 1 below
    V_y. Why 1e-6: e^2 is the rebound over the impact energy, so e is as good as the run's energy
    balance, ~1e-7 at these accuracies (measured |e - closed form| <= 1.7e-7 rk4, 7e-9 Verlet)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", PlasticityWarning)  # the law simulates yield: no warning
        for x in RATIOS:
            e, ds = _impact(x * V_Y, method, accuracy=accuracy)
            e_cf = LAW.restitution_curve([x * V_Y], stiffness=A, mass=M, radius=R)[0]
            assert abs(e - e_cf) < 1e-6, (x, e, e_cf)
            assert abs(e - _impact_ode(x * V_Y)[0]) < 1e-6
            assert ds.attrs["energy_balance_error"] < 1e-6
            if x <= 1.0:
                assert abs(e - 1.0) < 1e-6
    # the pressures are still reported (the Hertz pressure of the largest overlap, against p_y)
    assert ds.attrs["yield_onset_ratio"] > 1.0
    assert ds.attrs["max_contact_pressure_pa"] > P_Y


@pytest.mark.parametrize("method", ["rk4", "verlet"])
def test_permanent_overlap_is_delta_p_of_the_largest_overlap(method):
    """The wall force vanishes where the overlap comes back down to delta_p of Thornton's
    unloading curve from the run's largest overlap (the crossing lies between the last sample with
    a force and the first without), and the force there follows that curve."""
    v = 8.0 * V_Y
    _e, ds = _impact(v, method, accuracy=1e-8)
    d_max = ds.attrs["max_medium_overlap_m"]
    k_p, d_p = ElasticPlastic.unloading(d_max, A, R, P_Y)
    assert 0.3 * d_max < d_p < d_max
    u = ds["displacement"].values[:, 0]
    f = ds["medium_force"].values
    k0 = int(np.argmax(u))
    k = k0 + int(np.nonzero(f[k0:] <= 0.0)[0][0])  # first sample without force
    tol = 1e-9 * d_max
    assert u[k] - tol <= d_p <= u[k - 1] + tol, (u[k], d_p, u[k - 1])
    # on the way down: F = k_p (delta - delta_p)^1.5 (Verlet's samples interpolate the force and
    # the displacement linearly between steps: 3e-8 of the peak near delta_p)
    sel = slice(k0 + 5, k)
    np.testing.assert_allclose(f[sel], k_p * np.maximum(u[sel] - d_p, 0.0) ** 1.5,
                               rtol=1e-6, atol=1e-7 * f.max())
    d_max_ode, d_p_ode = _impact_ode(v)[1:]
    assert abs(d_max - d_max_ode) < 1e-6 * d_max_ode
    assert abs(d_p - d_p_ode) < 1e-5 * d_max_ode


def _media():
    layers = (Layer(MAT, 0.004, 0.01), Layer(get_material("brass"), 0.004, 0.01))
    law = ElasticPlastic(1.5e9)
    return {
        "wall": Wall(MAT, damping=law),
        "rod": Rod(MAT, 0.02, 0.01, damping=law),
        "layered": LayeredStack(layers, damping=law),
        "lumped": LumpedStack(layers, elements_per_layer=8, damping=law),
    }


@pytest.mark.parametrize("method", ["verlet", "rk4"])
@pytest.mark.parametrize("medium", ["wall", "rod", "layered", "lumped"])
def test_energy_balance_with_plastic_chain_and_medium_contacts(method, medium):
    """20 beads at 1 m/s, p_y = 1.5 GPa on every contact (about 15 V_y): the plastic work goes
    into the dissipated energies (chain and medium contact) and the energy terms add up to the
    impact energy within 1e-4 of it at the default accuracy (measured 5.3e-5 Verlet, 3.4e-5 rk4
    over the samples, like the elastic chain's 6.3e-5 and 6.0e-5, and falling with the accuracy
    as theirs), while the plastic work is 93 % of it: left out, the balance would be off by that."""
    chain = Chain.uniform(20, damping=ElasticPlastic(1.5e9))
    striker = Striker(velocity=1.0)
    ds = gw.simulate(chain, _media()[medium], striker=striker, method=method, t_end=5e-4,
                     sensors=(10,), record="all")
    e_in = 0.5 * float(assemble(chain, _media()[medium], striker).mass[0]) * 1.0**2
    total = ds["energy_total"].values
    assert np.max(np.abs(total - total[0])) < 1e-4 * e_in
    assert ds.attrs["energy_balance_error"] < 1e-4
    w_chain = float(ds["energy_dissipated_chain"].values[-1])
    w_med = float(ds["energy_dissipated_wall"].values[-1])
    assert w_chain > 0.5 * e_in
    assert w_med > 0.0
    assert np.all(np.diff(ds["energy_dissipated_chain"].values) >= -1e-12 * e_in)


def _plastic_chain_case():
    law = ElasticPlastic(P_Y)
    return Chain.uniform(5, damping=law), Wall(MAT, damping=law), Striker(velocity=0.5)


def _errors(method, dts, ref_dt, law=None):
    chain, wall, striker = _plastic_chain_case()
    if law is not None:
        chain, wall = Chain.uniform(5, damping=law), Wall(MAT, damping=law)

    def run(dt):
        ds = gw.simulate(chain, wall, striker=striker, method=method, dt=dt, t_end=1.2e-4,
                         output_interval=2e-7, sensors=(3,), gravity=False)
        return ds["sensor_force"].values.ravel()

    ref = run(ref_dt)
    return np.array([np.max(np.abs(run(dt) - ref)) / np.max(np.abs(ref)) for dt in dts])


def _order(dts, errs):
    return float(np.polyfit(np.log(dts), np.log(errs), 1)[0])


def test_convergence_orders_on_a_plastic_chain():
    """Sensor force over the whole record against a run at 1/32 of the coarsest step: Verlet is
    second order (measured 1.90, 2.05 per halving, fit 1.97); rk4 measured 3.44, 2.73 per halving
    (fit 3.08), the elastic chain 5.2, 2.9 (fit 4.0), its errors larger at every step (4.4e-7,
    1.2e-8, 1.7e-9 against 7.3e-8, 6.7e-9, 1.0e-9): every contact that closes starts a force
    ~ (t - t0)^1.5 inside a step, plastic or not, which keeps rk4 near third order on impacts; the
    peak past yield and the return to delta_p are located as events like the openings."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PlasticityWarning)
        h = 1e-7 * np.array([1.0, 0.5, 0.25])
        assert 1.8 < _order(h, _errors("verlet", h, 1e-7 / 32)) < 2.3
        h = 4e-7 * np.array([1.0, 0.5, 0.25])
        errs = _errors("rk4", h, 4e-7 / 32)
        assert _order(h, errs) > 2.7, errs
        elastic = _errors("rk4", h, 4e-7 / 32, Dissipation())
        assert np.all(errs < 1.5 * elastic), (errs, elastic)


@pytest.mark.parametrize("medium", ["wall", "lumped"])
def test_verlet_rk4_and_the_numpy_reference_agree(medium):
    """A plastic chain (chain and medium contacts past yield) by the three integrators: the sensor
    force over the whole record agrees within 1e-5 of its peak (accuracy 1e-6 for the kernels,
    rtol 1e-10 for solve_ivp; measured 2.5e-7 Verlet and 1.7e-6 rk4 on the wall, 3e-7 both on the
    lumped stack), the plastic work in the chain within 1e-5 (measured 1.2e-6)."""
    law = ElasticPlastic(P_Y)
    chain = Chain.uniform(5, damping=law)
    med = (Wall(MAT, damping=law) if medium == "wall"
           else LumpedStack((Layer(MAT, 0.004, 0.01),), elements_per_layer=6, damping=law))
    striker = Striker(velocity=2.0)
    kw = dict(striker=striker, t_end=1.5e-4, sensors=(3,))
    with warnings.catch_warnings():
        warnings.simplefilter("error", PlasticityWarning)
        ref = simulate_reference(chain, med, rtol=1e-10, **kw)
        f_ref = ref["sensor_force"].values.ravel()
        peak = np.max(np.abs(f_ref))
        for method in ("verlet", "rk4"):
            ds = gw.simulate(chain, med, method=method, accuracy=1e-6, **kw, record="all")
            f = ds["sensor_force"].values.ravel()
            assert np.max(np.abs(f - f_ref)) < 1e-5 * peak, method
            np.testing.assert_allclose(ds["energy_dissipated_chain"].values[-1],
                                       ref["energy_dissipated_chain"].values[-1], rtol=1e-5)
    assert ref.attrs["energy_balance_error"] < 1e-7
    assert float(ref["energy_dissipated_chain"].values[-1]) > 0.0


def test_a_plastic_law_that_never_yields_is_hertz():
    """p_y so large that nothing yields: the elastic result to round-off, Verlet through simulate,
    rk4's media kernel (where plastic assemblies go) on the elastic assembly; simulate's rk4 (the
    wall kernel for the elastic wall) within its accuracy 1e-4 (measured 3e-5 of the peak)."""
    big = ElasticPlastic(1e15)
    elastic = (Chain.uniform(10, damping=Dissipation()), Wall(MAT, damping=Dissipation()))
    plastic = (Chain.uniform(10, damping=big), Wall(MAT, damping=big))
    assert assemble(*elastic, Striker()).lep is None
    asm = assemble(*plastic, Striker())
    assert asm.plastic and not RK4.wall_kernel(asm)
    for method, tol in (("verlet", 1e-13), ("rk4", 1e-4)):
        a = gw.simulate(*elastic, method=method, t_end=4e-4, record="all")
        b = gw.simulate(*plastic, method=method, t_end=4e-4, record="all")
        fa = a["contact_force"].values
        assert np.max(np.abs(b["contact_force"].values - fa)) <= tol * np.max(fa), method
        assert float(b["energy_dissipated_chain"].values[-1]) == 0.0
        np.testing.assert_allclose(b["energy_total"].values, a["energy_total"].values,
                                   rtol=tol)
    runs = []
    for model in (elastic, plastic):
        prep = prepare_run(*model, method="rk4", t_end=4e-4, record="all")
        runs.append(RK4.integrate_rk4_media(*RK4.media_kernel_args(
            prep.asm, prep.dt, prep.t_end, prep.t_out, prep.rec_bodies, prep.rec_links, True,
            step_control=prep.step_control)))
    for x, y in zip(*runs, strict=True):
        np.testing.assert_allclose(y, x, rtol=1e-13, atol=1e-13 * np.max(np.abs(x)))


def test_batch_runs_take_the_law():
    """Sweeps (run_batch) integrate plastic runs like simulate, Verlet and rk4 (the metrics equal
    summary(simulate)), and differ from the elastic runs."""
    from granwave.config import build_run
    from granwave.metrics.waves import summary
    from granwave.solver.batch import run_batch

    base = {"beads": 10, "t_end": 3e-4, "sensor": [5], "velocity": 1.0}
    plastic = {"chain_law": "thornton", "chain_damping": 1.5e9, "wall_law": "thornton",
               "wall_damping": 1.5e9}
    runs = [build_run({**base, **plastic, "method": m}) for m in ("verlet", "rk4")]
    runs.append(build_run({**base, "method": "rk4"}))
    res = run_batch(runs, threads=1)
    for r, run in zip(res[:2], runs[:2], strict=True):
        assert r.error is None and not r.warnings
        s = summary(gw.simulate(run, record="sensors"))
        for k in ("incident_peak_N", "psw_peak_N", "psw_ratio"):
            assert r.metrics[k] == pytest.approx(s[k], rel=1e-12)
    assert abs(res[1].metrics["psw_ratio"] - res[2].metrics["psw_ratio"]) > 1e-3


@pytest.mark.parametrize("method", ["verlet", "rk4"])
def test_a_static_preload_past_yield_starts_in_equilibrium(method):
    """20 N of precompression, far past F_y of p_y = 1 GPa (2.5 N bead on bead, 9.9 N on the
    wall): the static overlaps are those of the loading curve, so the chain stays at rest (forces
    within 1e-9 N of the load; with Hertz's overlaps they would start at 13.7 N and ring by as
    much)."""
    law = ElasticPlastic(P_Y)
    chain, wall = Chain.uniform(5, damping=law), Wall(MAT, damping=law)
    ds = gw.simulate(chain, wall, striker=Striker(velocity=1e-9), precompression=20.0,
                     method=method, t_end=2e-4, sensors=(3,), gravity=False)
    f = ds["contact_force"].values[:, 1:]
    assert np.max(np.abs(f - 20.0)) < 1e-8


@pytest.mark.parametrize("medium", ["rod", "layered"])
def test_verlet_and_rk4_agree_on_a_plastic_delay_medium(medium):
    """The d'Alembert media (no NumPy reference): a plastic chain on a plastic rod or layered
    stack contact, Verlet at accuracy 1e-7 against rk4 at 1e-9: sensor and medium forces within
    5e-6 of their peaks (measured 7e-8 and 1.2e-7), the plastic work at the medium contact within
    1e-6 (measured 7e-8)."""
    chain = Chain.uniform(10, damping=ElasticPlastic(1.5e9))
    kw = dict(striker=Striker(velocity=1.0), t_end=4e-4, sensors=(5,))
    a = gw.simulate(chain, _media()[medium], method="verlet", accuracy=1e-7, **kw, record="all")
    b = gw.simulate(chain, _media()[medium], method="rk4", accuracy=1e-9, **kw, record="all")
    for name in ("sensor_force", "medium_force"):
        fa, fb = a[name].values.ravel(), b[name].values.ravel()
        assert np.max(np.abs(fa - fb)) < 5e-6 * np.max(np.abs(fb)), name
    w_a = float(a["energy_dissipated_wall"].values[-1])
    w_b = float(b["energy_dissipated_wall"].values[-1])
    assert w_b > 0.0 and abs(w_a - w_b) < 1e-6 * w_b
