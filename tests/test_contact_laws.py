"""Contact laws beyond the linear dashpot: restitution curves against closed forms, calibration on
drop tests (one or several speeds), and the laws in run tables and on the command line."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.special import beta
from typer.testing import CliRunner

import granwave as gw
from granwave.analysis.calibration.laws import calibrate_law, law_restitution
from granwave.analysis.calibration.restitution import _sphere, restitution_coefficient
from granwave.config import build_run
from granwave.core.errors import InputError
from granwave.model.contact import (
    ElasticPlastic,
    HuntCrossley,
    KuwabaraKono,
    LinearDashpot,
    dissipation_from_dict,
    dissipation_law,
    hunt_crossley_restitution,
)
from granwave.present.cli import app

runner = CliRunner()
_, _, R, M, A_STEEL, _ = _sphere("steel_440c", 0.0, "steel_440c", 4.76e-3)


@pytest.mark.parametrize("alpha_v", [0.005, 0.05, 0.3, 1.0])
def test_hunt_crossley_restitution_is_the_exact_first_integral(alpha_v):
    """m x'' = -A x^1.5 (1 + alpha x') has the first integral alpha v (1 + e) =
    ln[(1 + alpha v)/(1 - alpha e v)] (Hunt & Crossley 1975); the ODE integration (rtol 1e-11) and
    the production kernel must both give its root."""
    v = 0.5
    law = HuntCrossley(alpha_v / v)
    exact = hunt_crossley_restitution(alpha_v)
    assert exact < 1.0
    assert restitution_coefficient("steel_440c", law, v, gravity=False) == pytest.approx(
        exact, abs=1e-8)
    # simulate: the rebound read from the output grid (t_c / 4000) by linear interpolation
    assert restitution_coefficient("steel_440c", law, v, gravity=False, method="simulate") == \
        pytest.approx(exact, abs=2e-5)
    # and its known low-speed slope: e = 1 - (2/3) alpha v + O((alpha v)^2)
    if alpha_v <= 0.005:
        assert (1.0 - exact) / alpha_v == pytest.approx(2.0 / 3.0, rel=5e-3)


@pytest.mark.parametrize("law", [LinearDashpot(0.05), KuwabaraKono(5.0), HuntCrossley(0.002)])
def test_first_order_energy_loss_is_the_beta_integral(law):
    """To first order in the damping number zeta, 1 - e = (4/5) B((2p + 2)/5, 3/2) zeta for a law
    F_d = gamma delta^p delta' (the dissipated work on the undamped Hertz trajectory,
    x'^2 = 1 - x^(5/2)); literal Eq. 16 (no clipping) so that the correction is O(zeta^2)."""
    v = 0.4
    u_m = (1.25 * M * v**2 / A_STEEL) ** 0.4
    zeta = law.kernel_coefficient(A_STEEL) * u_m**law.exponent * u_m / (M * v)
    assert 1e-5 < zeta < 3e-3
    e = restitution_coefficient("steel_440c", law, v, gravity=False, clip=False)
    want = 0.8 * beta((2.0 * law.exponent + 2.0) / 5.0, 1.5)
    assert (1.0 - e) / zeta == pytest.approx(want, rel=3.0 * zeta + 1e-4)


def test_restitution_trends_with_speed():
    """The linear dashpot loses relatively more at low speed (1 - e ~ v^(-1/5)); Kuwabara-Kono
    (~ v^(1/5)), Hunt-Crossley (~ v) and Thornton (above V_y) lose more at high speed, like real
    spheres: the point of the drop -> chain study."""
    v = np.array([0.1, 0.3, 0.9])
    loss = {}
    for law in (LinearDashpot(20.0), KuwabaraKono(5000.0), HuntCrossley(0.5),
                ElasticPlastic(2.0e8)):
        loss[law.law] = 1.0 - law_restitution(law, "steel_440c", v, gravity=False)
    assert np.all(np.diff(loss["linear"]) < 0)
    for name in ("kuwabara_kono", "hunt_crossley", "thornton"):
        assert np.all(np.diff(loss[name]) > 0), name
    # exponents of the power laws at small damping
    slope = np.diff(np.log(loss["linear"])) / np.diff(np.log(v))
    assert slope == pytest.approx([-0.2, -0.2], abs=0.03)
    slope = np.diff(np.log(loss["kuwabara_kono"])) / np.diff(np.log(v))
    assert slope == pytest.approx([0.2, 0.2], abs=0.04)


@pytest.mark.parametrize("ratio", [1.5, 3.0, 10.0])
def test_thornton_restitution_closed_form(ratio):
    """Thornton (1997) Eq. for e(V_i / V_y) against granwave's own energy bookkeeping of the
    same law (loading work, the unloading curve's stored energy) without gravity."""
    p_y = 1.6 * 1.9e9
    law = ElasticPlastic(p_y)
    v_y = ElasticPlastic.yield_velocity(A_STEEL, R, p_y, M)
    v = ratio * v_y
    want = law.restitution_curve(v, stiffness=A_STEEL, mass=M, radius=R)[0]
    assert want < 1.0
    assert restitution_coefficient("steel_440c", law, v, gravity=False) == pytest.approx(
        want, abs=1e-6)
    # below V_y the contact stays elastic
    assert restitution_coefficient("steel_440c", law, 0.9 * v_y, gravity=False) == \
        pytest.approx(1.0, abs=1e-9)


def test_thornton_unloading_is_continuous_at_the_largest_overlap():
    p_y = 3.0e9
    d_y = ElasticPlastic.yield_overlap(A_STEEL, R, p_y)
    for d_max in (0.5 * d_y, d_y, 2.0 * d_y, 30.0 * d_y):
        k_p, d_p = ElasticPlastic.unloading(d_max, A_STEEL, R, p_y)
        f_load = ElasticPlastic.loading_force(d_max, A_STEEL, R, p_y)
        assert k_p * (d_max - d_p) ** 1.5 == pytest.approx(f_load, rel=1e-12)
        assert (d_p == 0.0) == (d_max <= d_y)
    # the Hertz peak pressure at delta_y is p_y (Sec. 4's criterion, the same formula)
    e_star = 0.75 * A_STEEL / math.sqrt(R)
    assert 2.0 * e_star / math.pi * math.sqrt(d_y / R) == pytest.approx(p_y, rel=1e-12)


def test_elastic_plastic_default_yield_pressure_from_the_materials():
    law = ElasticPlastic()
    steel, ptfe = gw.get_material("steel_440c"), gw.get_material("ptfe")
    assert law.yield_pressure(steel, ptfe) == pytest.approx(1.6 * ptfe.yield_strength)
    with pytest.raises(ValueError, match="yield pressure"):
        law.yield_pressure(gw.Material("x", 1000.0, 1e9, 0.3))


@pytest.mark.parametrize("name", ["linear", "kuwabara_kono", "hunt_crossley", "thornton"])
def test_calibration_round_trip_one_speed(name):
    cal = calibrate_law(name, "ptfe", 0.42, 0.66)
    assert cal.fitted[0] == pytest.approx(0.42, abs=1e-9)
    assert restitution_coefficient("ptfe", cal.law, 0.66) == pytest.approx(0.42, abs=1e-9)
    assert cal.law.law == name and cal.unit == dissipation_law(name, None).units


@pytest.mark.parametrize("law", [KuwabaraKono(8000.0), HuntCrossley(2.0), ElasticPlastic(3e7)])
def test_least_squares_over_speeds_recovers_the_law(law):
    """Drop tests generated by a law at three speeds: the fit over the speeds gives it back."""
    v = [0.3, 0.5, 0.8]
    e = law_restitution(law, "ptfe", v)
    cal = calibrate_law(law.law, "ptfe", e, v)
    assert cal.coefficient == pytest.approx(law.coefficient, rel=1e-4)
    assert cal.rms_error < 1e-6


def test_calibration_errors_name_the_field():
    with pytest.raises(ValueError, match="law must be one of"):
        calibrate_law("bogus", "ptfe", 0.4, 0.6)
    with pytest.raises(ValueError, match=r"restitution must lie in \(0, 1\)"):
        calibrate_law("linear", "ptfe", 1.2, 0.6)
    with pytest.raises(ValueError, match="one per speed"):
        calibrate_law("linear", "ptfe", [0.4, 0.5], [0.4, 0.5, 0.6])


def test_laws_round_trip_through_their_dict():
    for law in (LinearDashpot(3.0), KuwabaraKono(1e4), HuntCrossley(0.2), ElasticPlastic(1e8),
                ElasticPlastic()):
        assert dissipation_from_dict(law.to_dict()) == law
    assert HuntCrossley(0.2).kernel_coefficient(1e9) == pytest.approx(2e8)


def _json(args):
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def test_cli_calibrate_with_a_law_and_several_speeds():
    out = _json(["calibrate", "damping", "--material", "ptfe", "--law", "hunt_crossley",
                 "--restitution", "0.45", "--restitution", "0.40", "--speed", "0.44",
                 "--speed", "0.66", "--json"])
    assert out["law"] == "hunt_crossley" and out["unit"] == "s/m"
    assert len(out["restitution_fitted"]) == 2 and out["rms_error"] > 0
    back = _json(["calibrate", "restitution", "--material", "ptfe", "--law", "hunt_crossley",
                  "--damping", f"{out['coefficient']!r}s/m", "--speed", "0.44", "--speed",
                  "0.66", "--json"])
    assert back["restitution"] == pytest.approx(out["restitution_fitted"], abs=1e-9)
    # the linear law keeps its historical key
    lin = _json(["calibrate", "damping", "--material", "ptfe", "--restitution", "0.5", "--json"])
    assert lin["damping_kg_per_s"] == lin["coefficient"] and lin["unit"] == "kg/s"
    res = runner.invoke(app, ["calibrate", "restitution", "--material", "ptfe", "--law",
                              "kuwabara_kono", "--damping", "9000kg/s"])
    assert res.exit_code != 0 and "kg/(s m^0.5)" in res.output


def test_run_tables_choose_the_law_per_contact_kind():
    run = build_run({"chain_law": "hunt_crossley", "chain_damping": "0.1 s/m", "wall": "ptfe",
                     "wall_law": "thornton"})
    assert run.chain.damping == HuntCrossley(0.1)
    assert run.medium.damping == ElasticPlastic(None)
    run = build_run({"wall_law": "kuwabara_kono", "wall_damping": 1e4})
    assert run.medium.damping == KuwabaraKono(1e4)
    with pytest.raises(InputError, match="wall_law = hunt_crossley needs wall_damping"):
        build_run({"wall_law": "hunt_crossley"})
    with pytest.raises(InputError, match="chain_law must be one of"):
        build_run({"chain_law": "dashpot"})
    with pytest.raises(InputError, match="no_damping contradicts wall_law"):
        build_run({"wall_law": "thornton", "no_damping": True})


def test_hunt_crossley_wall_in_a_chain_matches_its_kernel_form():
    """A Hunt-Crossley wall is Kuwabara-Kono's kernel form with exponent 3/2 and gamma = alpha A:
    the same run either way."""
    from granwave.solver.assembly import assemble

    run = build_run({"wall": "ptfe", "wall_law": "hunt_crossley", "wall_damping": 2.0})
    asm = assemble(run.chain, run.medium, run.striker)
    assert asm.talp == 1.5 and asm.tgam == pytest.approx(2.0 * asm.tk)
    ds = gw.simulate(run)
    assert float(ds.attrs["energy_balance_error"]) < 1e-3


# --- Hunt-Crossley in the kernels: every medium, both integrators, order, the NumPy reference ---

HC_CHAIN = gw.Chain.uniform(10, damping=HuntCrossley(0.3))


def _hc_media():
    from granwave.model.media import Layer

    r = 9.525e-3
    return {
        "wall": gw.Wall("ptfe", damping=HuntCrossley(2.0)),
        "rod": gw.Rod("steel_440c", 50e-3, r, damping=HuntCrossley(0.8)),
        "stack": gw.LayeredStack((Layer("steel_440c", 6.35e-3, r), Layer("ptfe", 25.4e-3, r)),
                                 damping=HuntCrossley(0.8)),
        "lumped": gw.LumpedStack((Layer("steel_440c", 6.35e-3, r), Layer("ptfe", 25.4e-3, r)),
                                 (4, 16), damping=HuntCrossley(0.8)),
    }


@pytest.mark.parametrize("medium", ["wall", "rod", "stack", "lumped"])
def test_hunt_crossley_on_every_medium_both_integrators(medium):
    """Energy balance of both integrators (their own check, and the dissipated terms positive) and
    Verlet against rk4 on the whole sensor record: each holds its default accuracy 1e-4 of the
    peak, so they agree to a few 1e-4 (measured: energy 1e-5..6e-5, Verlet-rk4 1.6e-4..1.8e-4 on the
    wall, rod and stack; the lumped stack's short elements force a small step: 2e-7)."""
    kw = dict(chain=HC_CHAIN, medium=_hc_media()[medium], sensors=(3,), t_end=8e-4)
    out = {m: gw.simulate(method=m, **kw, record="all") for m in ("verlet", "rk4")}
    for m, ds in out.items():
        assert ds.attrs["method"] == m
        assert float(ds.attrs["energy_balance_error"]) < 2e-4, (m, ds.attrs["energy_balance_error"])
        assert ds.energy_dissipated_chain.values[-1] > 0
        assert ds.energy_dissipated_wall.values[-1] > 0
        # the Hunt-Crossley force starts from zero with the overlap: no jump at the impact
        assert ds.contact_force.sel(contact=1).values[0] == 0.0
    a = out["verlet"].sensor_force.values[:, 0]
    b = out["rk4"].sensor_force.values[:, 0]
    assert np.max(np.abs(a - b)) / np.max(np.abs(b)) < 5e-4


def test_hunt_crossley_against_the_numpy_reference_and_orders():
    """solve_ivp (DOP853, rtol 1e-10) on the reference right-hand side of the same model: rk4's error
    falls at order ~4 with its fixed step, Verlet's at order ~2 (the force is smooth at closing,
    so no event limits the order). Measured: rk4 5.2e-4, 3.8e-5, 3.8e-6 (slope 3.6, the first step
    still pre-asymptotic); Verlet 9.9e-5, 2.5e-5, 5.9e-6 (slope 2.04)."""
    from granwave.solver.reference import simulate_reference

    kw = dict(chain=HC_CHAIN, medium=gw.Wall("brass", damping=HuntCrossley(1.0)), sensors=(3,),
              t_end=6e-4, output_interval=1e-6, record="sensors")
    ref = simulate_reference(rtol=1e-10, **kw).sensor_force.values[:, 0]

    def err(method, dt):
        f = gw.simulate(method=method, dt=dt, **kw).sensor_force.values[:, 0]
        return float(np.max(np.abs(f - ref)) / np.max(np.abs(ref)))

    dts = np.array([3.2e-6, 1.6e-6, 8e-7])
    e4 = [err("rk4", dt) for dt in dts]
    slope4 = np.polyfit(np.log(dts), np.log(e4), 1)[0]
    assert 3.3 < slope4 < 5.0, (slope4, e4)
    dts2 = np.array([2e-7, 1e-7, 5e-8])
    e2 = [err("verlet", dt) for dt in dts2]
    slope2 = np.polyfit(np.log(dts2), np.log(e2), 1)[0]
    assert 1.7 < slope2 < 2.4, (slope2, e2)
    assert min(e4[-1], e2[-1]) < 1e-5


def test_the_kernels_copies_of_the_elastic_plastic_helpers_agree():
    """rk4.py repeats kernels.py's elastic-plastic helpers (numba's disk cache of one module does
    not see a change in another's); the copies must stay the same code."""
    import inspect
    import re

    from granwave.solver import kernels, rk4

    def body(f):
        src = inspect.getsource(f.py_func)
        src = re.sub(r'""".*?"""', "", src, flags=re.S)  # (docstrings may differ)
        return [ln for ln in src.splitlines() if ln.strip()]

    for name in ("_ep_table", "_ep_curve", "_ep_force", "_ep_energy", "_ep_stiffness",
                 "_ep_energy_fix"):
        assert body(getattr(kernels, name)) == body(getattr(rk4, name)), name
