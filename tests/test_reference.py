"""The compiled kernel against the plain NumPy/SciPy reference (granwave.solver.reference).

Two independent methods for the same equations of motion: the Numba velocity-Verlet kernel with
contact events (second order, fixed dt) and scipy's adaptive DOP853 on a vectorised NumPy
right-hand side, resolving the contact discontinuities by step-size control alone.

Tolerances. The kernel's sensor-force error is second order, e = C dt^2, with C measured on the
paper's case (a): e = 1.09e-4 at dt = 2e-7 s, 6.4e-6 at 5e-8 s (C ~ 2.6e9 s^-2); cases (b) and (c)
give 6.1e-6 and 5.2e-6 at 5e-8 s. The reference at rtol = 1e-10 agrees with rtol = 1e-11 to
~2e-8, so it is exact at this level. At dt = 5e-8 s we require max|diff| / max|ref| < 2e-5, about
3x the measured error. That is tight: a 0.1 % change of the chain damping (or of the impact
velocity) already moves the sensor force by 3.6e-4 of its peak (checked below), 18x the tolerance.
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest

import granwave
from granwave.results import ENERGY_NAMES
from granwave.solver import kernels as K
from granwave.solver.assembly import assemble
from granwave.solver.reference import (
    accelerations,
    energies,
    link_forces,
    rhs,
    simulate_reference,
)

DT = 5e-8
RTOL = 1e-10
T_END = 1.0e-3
#: sensor force: max |kernel - reference| / max |reference| at DT (measured ~6e-6, see above)
TOL_SENSOR = 2e-5
#: energies: max |kernel - reference| / impact energy at DT (measured <= 1.5e-5)
TOL_ENERGY = 5e-5


def _lumped(base: str = "fixed") -> granwave.LumpedStack:
    r = 9.525e-3
    layers = (granwave.Layer("steel_440c", 6.35e-3, r), granwave.Layer("ptfe", 25.4e-3, r))
    return granwave.LumpedStack(layers, 10, base=base)


CASES = {
    # (a) the paper's default: 20 steel beads on a steel wall, damping and gravity on, static start
    "steel_wall": dict(chain=granwave.Chain.uniform(20), medium=granwave.Wall("steel_440c")),
    # (b) a soft wall with the literal Eq. (1): the dashpot pulls while a contact opens
    "ptfe_wall_noclip": dict(chain=granwave.Chain.uniform(20), medium=granwave.Wall("ptfe"),
                             clip=False),
    # (c) a short chain on a lumped steel + PTFE column (springs and a fixed-base spring)
    "lumped_stack": dict(chain=granwave.Chain.uniform(5), medium=_lumped(), sensors=(3,),
                         t_end=0.5e-3),
}


def _rel(a, b) -> float:
    a = np.asarray(a)
    b = np.asarray(b)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.fixture(scope="module")
def runs():
    """Reference and kernel result of every case, computed once (~5 s for all three)."""
    out = {}
    for name, kw in CASES.items():
        kw = {"t_end": T_END, **kw}
        ref = simulate_reference(rtol=RTOL, **kw)
        ker = granwave.simulate(dt=DT, **kw, record="all")
        out[name] = (ref, ker, kw)
    return out


@pytest.mark.parametrize("name", list(CASES))
def test_sensor_force_matches_reference(runs, name):
    ref, ker, _ = runs[name]
    np.testing.assert_allclose(ker.time.values, ref.time.values, rtol=0, atol=1e-15)
    assert ref.sensor_force.shape == ker.sensor_force.shape
    assert np.all(np.isfinite(ref.sensor_force.values))
    err = _rel(ker.sensor_force.values, ref.sensor_force.values)
    assert err < TOL_SENSOR, f"{name}: sensor force error {err:.3g} >= {TOL_SENSOR:g}"
    # and not suspiciously exact: the two methods really are independent
    assert err > 1e-9


@pytest.mark.parametrize("name", ["steel_wall", "ptfe_wall_noclip"])
def test_all_contacts_and_states_match(runs, name):
    ref, ker, _ = runs[name]
    # every contact force, relative to the largest contact force anywhere (measured 2.5e-5)
    assert _rel(ker.contact_force.values, ref.contact_force.values) < 1e-4
    assert _rel(ker.medium_force.values, ref.medium_force.values) < 5e-5
    assert _rel(ker.displacement.values, ref.displacement.values) < 5e-5
    assert _rel(ker.velocity.values, ref.velocity.values) < 1e-4


def test_lumped_medium_force_matches(runs):
    # The lumped column has modes up to omega = 2 c / dx = 1.6e7 rad/s; Verlet's frequency error
    # (omega dt)^2 / 24 dephases that ringing in the medium force, whose error is therefore not yet
    # second order at DT (measured 1.5e-4; second order from dt ~ 3e-9 s on). The displacement of
    # the medium top is smoother (measured 3e-5).
    ref, ker, _ = runs["lumped_stack"]
    assert _rel(ker.medium_force.values, ref.medium_force.values) < 5e-4
    assert _rel(ker.medium_displacement.values, ref.medium_displacement.values) < 1e-4
    assert np.max(ref.medium_force.values) > 10.0  # the wave did reach the medium


@pytest.mark.parametrize("name", list(CASES))
def test_energies_match_and_balance(runs, name):
    ref, ker, _ = runs[name]
    e_in = ref.attrs["impact_energy_J"]
    for var, _ in ENERGY_NAMES:
        err = float(np.max(np.abs(ker[var].values - ref[var].values))) / e_in
        assert err < TOL_ENERGY, f"{name}: {var} differs by {err:.3g} of the impact energy"
    # the reference integrates the dissipated energies as ODE states: its balance closes
    assert ref.attrs["energy_balance_error"] < 1e-5
    assert ref.energy_dissipated_chain.values[-1] > 0.0


def test_kernel_is_second_order():
    """Halving dt divides the error by ~4 (paper case, short run, Verlet)."""
    kw = dict(t_end=0.4e-3)
    ref = simulate_reference(rtol=RTOL, **kw).sensor_force.values
    e1 = _rel(granwave.simulate(dt=2e-7, method="verlet", **kw).sensor_force.values, ref)
    e2 = _rel(granwave.simulate(dt=1e-7, method="verlet", **kw).sensor_force.values, ref)
    assert 3.0 < e1 / e2 < 5.0, (e1, e2)


def test_comparison_detects_a_small_model_change(runs):
    """The tolerance is tight enough to see a 0.1 % change of the chain damping."""
    ref, ker, kw = runs["steel_wall"]
    chain = granwave.Chain.uniform(20, damping=granwave.PAPER_CHAIN_DAMPING * 1.001)
    other = simulate_reference(rtol=RTOL, **{**kw, "chain": chain})
    assert _rel(ker.sensor_force.values, other.sensor_force.values) > 10 * TOL_SENSOR


# --- pointwise: the reference right-hand side is the kernel's, at random states -----------------

RHS_CASES = {
    "wall_clip": (granwave.Chain.uniform(8), granwave.Wall("steel_440c"), True),
    "wall_noclip": (granwave.Chain.uniform(8), granwave.Wall("ptfe"), False),
    "kuwabara_kono": (granwave.Chain.uniform(8, damping=granwave.KuwabaraKono(300.0)),
                      granwave.Wall("brass", damping=granwave.KuwabaraKono(200.0)), True),
    "lumped_fixed": (granwave.Chain.uniform(4), _lumped("fixed"), True),
    "lumped_absorbing": (granwave.Chain.uniform(4), _lumped("absorbing"), False),
}


def _call_by_name(kernel, **values):
    """Call a Numba kernel helper with its arguments looked up by parameter name.

    Keeps this pointwise check independent of the helpers' argument order; a parameter it does not
    know makes the test fail loudly (the check must then learn it).
    """
    names = inspect.signature(kernel.py_func).parameters
    missing = [n for n in names if n not in values]
    assert not missing, f"{kernel.py_func.__name__}: unknown parameters {missing}"
    return kernel(*(values[n] for n in names))


@pytest.mark.parametrize("name", list(RHS_CASES))
def test_rhs_equals_kernel_forces(name):
    chain, medium, clip = RHS_CASES[name]
    asm = assemble(chain, medium, granwave.Striker(), clip=clip)
    nb = asm.n_bodies
    rng = np.random.default_rng(7)
    for _ in range(20):
        u = asm.u0 + rng.normal(0.0, 2e-6, nb)  # some contacts open, some closed
        v = rng.normal(0.0, 0.3, nb)
        closed = np.zeros(nb + 1, dtype=np.bool_)
        d = np.append(u[:-1] - u[1:], u[-1])
        closed[1:] = d > 0.0
        F = np.zeros(nb + 1)
        acc = np.zeros(nb)
        pw = np.zeros(3)
        common = dict(u=u, v=v, nb=nb, lkind=asm.lkind, lk=asm.lk, term=asm.term, tk=asm.tk,
                      utop=0.0, mass=asm.mass, fext=asm.fext)
        _call_by_name(K._forces, **common, closed=closed, n_chain_links=asm.n_chain_links,
                      lgam=asm.lgam, lalp=asm.lalp, clip=asm.clip, tgam=asm.tgam, talp=asm.talp,
                      toff=asm.toff, b1=0.0, z1=1.0, inv_mass=1.0 / asm.mass, F=F, acc=acc,
                      pw=pw, mo=np.zeros(nb + 1), max_overlap=np.zeros(nb + 1),
                      epj=np.zeros(0, dtype=np.int64), epc=np.zeros((nb + 1, 6)))
        F_ref, pw_ref = link_forces(u, v, asm)
        scale = np.max(np.abs(F))
        np.testing.assert_allclose(F_ref, F, rtol=1e-12, atol=1e-12 * scale)
        np.testing.assert_allclose(accelerations(F_ref, asm), acc, rtol=1e-12,
                                   atol=1e-12 * np.max(np.abs(acc)))
        np.testing.assert_allclose(pw_ref, pw, rtol=1e-12, atol=1e-12 * scale * 0.3)
        y = np.concatenate((u, v, np.zeros(3)))
        np.testing.assert_allclose(rhs(0.0, y, asm)[nb:2 * nb], acc, rtol=1e-12,
                                   atol=1e-12 * np.max(np.abs(acc)))
        np.testing.assert_array_equal(rhs(0.0, y[:2 * nb], asm)[:nb], v)
        # energies: same formulas as the kernel's
        e = np.zeros(K.N_ENERGY)
        _call_by_name(K._energies, **common, n_body_chain=asm.n_beads + 1, e=e, w=0.0, u0=u, v0=v,
                      top0=0.0, u1=u, v1=v, top1=0.0)
        e_ref = energies(u[None], v[None], np.zeros((1, 3)), asm)[0]
        np.testing.assert_allclose(e_ref[:4], e[:4], rtol=1e-12, atol=1e-18)


def test_dalembert_media_not_supported():
    rod = granwave.Rod("steel_440c", 0.05, 0.01)
    with pytest.raises(NotImplementedError, match="delay"):
        simulate_reference(medium=rod, t_end=1e-5)


def test_reference_attrs(runs):
    ref, _, _ = runs["steel_wall"]
    assert ref.attrs["rhs_evaluations"] > 1000
    assert ref.attrs["wall_time_s"] > 0.0
    assert ref.attrs["method"] == "DOP853"
    for var in ("sensor_force", "contact_force", "displacement", "velocity", "medium_force"):
        assert var in ref
        assert np.all(np.isfinite(ref[var].values))


def test_single_sphere_on_a_wall():
    """Chain of 0 beads: the striker alone on a PTFE wall (the Appendix's restitution test)."""
    kw = dict(chain=granwave.Chain.uniform(0),
              striker=granwave.Striker(material="steel_440c", radius=4.76e-3),
              medium=granwave.Wall("ptfe"), sensors=(), t_end=0.2e-3, gravity=False)
    ref = simulate_reference(rtol=RTOL, **kw)
    ker = granwave.simulate(dt=DT, **kw)
    assert _rel(ker.medium_force.values, ref.medium_force.values) < TOL_SENSOR
    # it bounced: the striker leaves with the wall's restitution, a velocity of the other sign
    assert ref.velocity.values[-1, 0] < 0.0 < ref.velocity.values[0, 0]
    np.testing.assert_allclose(ker.velocity.values[-1, 0], ref.velocity.values[-1, 0], rtol=1e-5)
