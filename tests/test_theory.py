"""Closed forms of Sec. IV (granwave.analysis.theory) vs quadrature, the simulator and the paper's text."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

import granwave as gw
from granwave.analysis import theory as th
from granwave.analysis.calibration import single_sphere_chain
from granwave.model.contact import hertz_stiffness

STEEL = gw.get_material("steel_440c")
R = 4.76e-3


def _paper_chain(n=20, damping=None):
    return gw.Chain.uniform(n, damping=damping)


# ---------------------------------------------------------------------------------------------
# the constant of Eq. (7)
# ---------------------------------------------------------------------------------------------


def test_contact_time_constant_matches_quadrature_and_paper():
    # I = int_0^1 dx / sqrt(1 - x^(5/2)), by adaptive quadrature with the (1-x)^(-1/2) singularity
    # as an algebraic weight -- independent of the Beta-function expression used in the module
    integral, err = quad(lambda x: math.sqrt((1.0 - x) / (1.0 - x**2.5)) if x < 1 else 0.4**0.5,
                         0.0, 1.0, weight="alg", wvar=(0.0, -0.5))
    assert err < 1e-7
    assert integral == pytest.approx(1.4716, abs=5e-5)  # the 1.4716 of the derivation
    c = th.contact_time_constant()
    assert c == pytest.approx(2.0 * integral * 1.25**0.4, rel=1e-10)
    assert round(c, 3) == 3.218  # Eq. (7) as printed, to 4 digits


def test_contact_time_constant_matches_ode_contact_duration():
    # dimensionless Eq. (6) dynamics x'' = -(5/4) x^1.5, x(0) = 0, x'(0) = 1: contact lasts s_c, and
    # C = s_c (5/4)^(2/5) (time unit u_m / V with u_m = (5 m V^2 / 4 A)^(2/5))
    def leave(_s, y):
        return y[0]

    leave.terminal, leave.direction = True, -1
    sol = solve_ivp(lambda _s, y: (y[1], -1.25 * max(y[0], 0.0) ** 1.5), (0, 10), [0.0, 1.0],
                    events=leave, rtol=1e-12, atol=1e-14, method="DOP853")
    assert sol.t_events[0][0] * 1.25**0.4 == pytest.approx(th.contact_time_constant(), rel=1e-8)


def test_transit_constant_is_2361():
    assert th.NESTERENKO_SPEED_CONSTANT == pytest.approx(1.829, abs=5e-4)
    assert th.transit_time_constant() == pytest.approx(2.361, abs=5e-4)


# ---------------------------------------------------------------------------------------------
# Eq. (7) against a direct integration with the simulator
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("wall", ["steel_440c", "ptfe"])
def test_contact_time_matches_simulated_single_sphere(wall):
    striker = gw.Striker(velocity=0.443, material=STEEL, radius=R)
    chain = single_sphere_chain()
    medium = gw.Wall(wall, damping=0.0)
    t_c = th.contact_time(chain, medium, striker)
    ds = gw.simulate(chain, medium, striker=striker, t_end=1.5 * t_c, output_interval=t_c / 4000,
                     sensors=(), gravity=False)
    u = ds["displacement"].values[:, 0]
    t = ds["time"].values
    k0 = int(np.argmax(u))
    k = k0 + int(np.nonzero(u[k0:] < 0)[0][0])
    t_out = t[k - 1] + (t[k] - t[k - 1]) * u[k - 1] / (u[k - 1] - u[k])
    # the simulator's Verlet step gives ~1e-5 relative error; Eq. (7) is exact for this problem
    assert t_out == pytest.approx(t_c, rel=1e-3)
    assert ds["velocity"].values[-1, 0] == pytest.approx(-0.443, rel=1e-4)  # elastic rebound


def test_contact_time_uses_last_bead_and_striker_energy():
    chain = _paper_chain()
    wall = gw.Wall("steel_440c")
    m = chain.masses[-1]
    a_w = hertz_stiffness(STEEL, R, STEEL)
    v = gw.Striker().impact_velocity()
    assert v == pytest.approx(0.443, abs=5e-4)
    assert th.contact_time(chain, wall) == pytest.approx(3.218 * m**0.4 * v**-0.2 * a_w**-0.4,
                                                         rel=1e-4)
    # a striker 4x heavier carries 4x the energy: same as the bead hit at 2x the speed
    heavy = gw.Striker(material=STEEL, radius=R * 4 ** (1 / 3))
    assert th.contact_time(chain, wall, heavy) == pytest.approx(
        th.contact_time(chain, wall, gw.Striker(velocity=2 * v)), rel=1e-12)


# ---------------------------------------------------------------------------------------------
# stiffnesses, critical modulus
# ---------------------------------------------------------------------------------------------


def test_wall_stiffness_ratio_steel_ptfe_is_57():
    chain = _paper_chain()
    ratio = th.wall_stiffness(chain, gw.Wall("steel_440c")) / th.wall_stiffness(chain,
                                                                              gw.Wall("ptfe"))
    # Sec. V.A: "A|_w for the stainless steel wall is 57 times larger than that of the PTFE wall".
    # Table 1 gives 56.4; a 2 % tolerance covers the paper's rounding of the inputs.
    assert ratio == pytest.approx(57.0, rel=0.02)


def test_chain_stiffness_is_eq1():
    a_c = th.chain_stiffness(_paper_chain())
    assert a_c == pytest.approx(STEEL.youngs_modulus * math.sqrt(2 * R) / (3 * (1 - 0.28**2)),
                                rel=1e-12)


@pytest.mark.parametrize("wall", ["steel_440c", "ptfe", "nylon", "aluminum_6061"])
def test_critical_modulus_makes_wall_and_chain_stiffness_equal(wall):
    chain = _paper_chain()
    medium = gw.Wall(wall)
    e_crit = th.critical_wall_modulus(chain, medium)
    critical = gw.Wall(medium.material.with_modulus(e_crit))
    assert th.wall_stiffness(chain, critical) == pytest.approx(th.chain_stiffness(chain), rel=1e-12)
    # Eq. (2) as printed
    nu, nu_w = STEEL.poisson_ratio, medium.material.poisson_ratio
    printed = STEEL.youngs_modulus / (2 * math.sqrt(2) - 1) * (1 - nu_w**2) / (1 - nu**2)
    assert e_crit == pytest.approx(printed, rel=1e-12)


def test_critical_modulus_is_55_percent_for_equal_poisson_ratios():
    ratio = th.critical_wall_modulus(_paper_chain(), gw.Wall("steel_440c")) / STEEL.youngs_modulus
    assert ratio == pytest.approx(0.55, abs=0.005)  # 1/(2 sqrt 2 - 1) = 0.5469


# ---------------------------------------------------------------------------------------------
# Eqs. (8)-(10)
# ---------------------------------------------------------------------------------------------


def test_beads_between_sensor_and_wall():
    chain = _paper_chain()
    assert th.beads_between(chain, 7) == 13
    assert th.sensor_wall_distance(chain, 7) == pytest.approx(13 * 2 * R)
    with pytest.raises(ValueError, match="out of range"):
        th.beads_between(chain, 21)


def test_solitary_wave_speed_and_bead_velocity_match_simulation():
    # undamped, no gravity: the sensor peaks travel at the Eq. (8) speed and the bead velocity is
    # Chatterjee's 0.682 V_s (Nesterenko's continuum speed is ~1 % above the discrete chain's)
    chain = _paper_chain(damping=0.0)
    ds = gw.simulate(chain, gw.Wall("steel_440c", damping=0.0), t_end=0.4e-3, sensors=(6, 14),
                     gravity=False, output_interval=0.05e-6, record="all")
    t = ds["time"].values
    f = ds["sensor_force"].values
    dt = t[np.argmax(f[:, 1])] - t[np.argmax(f[:, 0])]
    v_sim = 8 * 2 * R / dt
    assert v_sim == pytest.approx(th.solitary_wave_speed(chain), rel=0.03)
    v_bead = float(ds["velocity"].sel(bead=10).max())
    assert v_bead == pytest.approx(th.bead_velocity(gw.Striker()), rel=0.01)


def _scaled(chain, striker, medium, k_rho=1.0, k_e=1.0):
    def mat(m):
        return replace(m, density=m.density * k_rho, youngs_modulus=m.youngs_modulus * k_e)

    s_mat, s_rad = striker.resolved(chain)
    striker = replace(striker, material=mat(s_mat), radius=s_rad)
    chain = gw.Chain(tuple(mat(m) for m in chain.materials), chain.radii, chain.damping)
    return chain, striker, replace(medium, material=mat(medium.material))


@pytest.mark.parametrize("fn", ["transit_time", "psw_time_of_flight"])
def test_times_scale_as_m_2_5_v_minus_1_5_a_minus_2_5(fn):
    # dimensional check of Eqs. (9)-(10): T ~ m^(2/5) V^(-1/5) A^(-2/5) -- in particular A^(-2/5),
    # not the A^(+2/5) printed in Eq. (9)
    chain, striker, wall = _paper_chain(), gw.Striker(velocity=0.443), gw.Wall("steel_440c")

    def tof(c, s, w):
        return th.transit_time(c, s, 7) if fn == "transit_time" else th.psw_time_of_flight(c, w,
                                                                                           s, 7)

    base = tof(chain, striker, wall)
    k = 3.7
    assert tof(*_scaled(chain, striker, wall, k_rho=k)) == pytest.approx(base * k**0.4, rel=1e-12)
    assert tof(*_scaled(chain, striker, wall, k_e=k)) == pytest.approx(base * k**-0.4, rel=1e-12)
    fast = gw.Striker(velocity=0.443 * k)
    assert tof(chain, fast, wall) == pytest.approx(base * k**-0.2, rel=1e-12)


def test_transit_time_is_eq9_with_minus_two_fifths():
    chain = _paper_chain()
    m, a_c, v = chain.masses[-1], th.chain_stiffness(chain), gw.Striker().impact_velocity()
    expected = 2.361 * 13 * m**0.4 * v**-0.2 * a_c**-0.4
    assert th.transit_time(chain, None, 7) == pytest.approx(expected, rel=2e-4)
    assert th.transit_time(chain, None, 20) == 0.0


def test_psw_tof_is_sum_of_eq7_and_eq9():
    chain, wall = _paper_chain(), gw.Wall("ptfe")
    m, v = chain.masses[-1], gw.Striker().impact_velocity()
    a_w, a_c = th.wall_stiffness(chain, wall), th.chain_stiffness(chain)
    eq10 = (3.218 * a_w**-0.4 + 2.361 * 13 * a_c**-0.4) * (m**2 / v) ** 0.2
    assert th.psw_time_of_flight(chain, wall) == pytest.approx(eq10, rel=2e-4)
    # soft wall: longer TOF (Sec. V.A: PTFE 0.616 ms vs steel 0.483 ms measured)
    assert th.psw_time_of_flight(chain, wall) > th.psw_time_of_flight(chain, gw.Wall("steel"))


# ---------------------------------------------------------------------------------------------
# composite media, Eqs. (11)-(14)
# ---------------------------------------------------------------------------------------------


def _stack(l_up, l_down=25.4e-3):
    r = 9.525e-3
    return gw.LayeredStack((gw.Layer("steel_440c", l_up, r), gw.Layer("ptfe", l_down, r)))


def test_eq12_tends_to_eq10_for_heavy_upper_layer():
    chain = _paper_chain()
    eq10 = th.psw_time_of_flight(chain, gw.Wall("steel_440c"))
    tofs = [th.composite_psw_time_of_flight(chain, _stack(h)) for h in (6.35e-3, 0.1, 10.0, 1e4)]
    assert all(a > b for a, b in zip(tofs, tofs[1:], strict=False))  # heavier: shorter TOF
    assert tofs[-1] == pytest.approx(eq10, rel=1e-6)
    assert tofs[0] > eq10


def test_eq12_needs_upper_layer_heavier_than_bead():
    chain = _paper_chain()
    light = _stack(1e-4)  # 0.22 g of steel, lighter than a 3.5 g bead
    with pytest.raises(ValueError, match="does not"):
        th.composite_psw_time_of_flight(chain, light)
    assert th.predict(chain, light)["psw_tof_s"] is None


def test_lower_layer_delay_and_ssw():
    chain, stack = _paper_chain(), _stack(6.35e-3)
    up, down = stack.layers
    k_d = down.material.youngs_modulus * down.area / down.length
    assert th.lower_layer_stiffness(stack) == pytest.approx(k_d, rel=1e-12)
    t_l = math.pi * math.sqrt(up.mass / k_d)
    assert th.lower_layer_contact_delay(stack) == pytest.approx(t_l, rel=1e-12)
    assert th.ssw_time_of_flight(chain, stack) == pytest.approx(
        th.composite_psw_time_of_flight(chain, stack) + t_l, rel=1e-12)
    # a longer (softer) lower layer delays the SSW (Sec. V.D)
    assert th.ssw_time_of_flight(chain, _stack(6.35e-3, 0.15)) > th.ssw_time_of_flight(chain,
                                                                                      stack)


# ---------------------------------------------------------------------------------------------
# Sec. V.B and predict()
# ---------------------------------------------------------------------------------------------


def test_characteristic_length_of_steel_rod_is_about_101_mm():
    rod = gw.Rod("steel_440c", 0.3, 9.525e-3)
    length = th.characteristic_rod_length(_paper_chain(), rod)
    # paper: c T_c / 2 = 101 mm; Table 1 data give 100.2 mm. 2 % covers the paper's rounding.
    assert length == pytest.approx(0.101, rel=0.02)


def test_predict_keys_and_equation_choice():
    chain = _paper_chain()
    wall = th.predict(chain, gw.Wall("steel_440c"))
    rod = th.predict(chain, gw.Rod("steel_440c", 0.1, 9.525e-3))
    stack = th.predict(chain, _stack(6.35e-3))
    for p in (wall, rod, stack):
        for key in ("chain_stiffness", "wall_stiffness", "critical_modulus_pa", "contact_time_s",
                    "transit_time_s", "psw_tof_s", "ssw_tof_s", "characteristic_length_m"):
            assert key in p
    assert wall["psw_equation"] == rod["psw_equation"] == "10"
    assert wall["psw_tof_s"] == pytest.approx(rod["psw_tof_s"])  # a rod behaves as a wall
    assert wall["ssw_tof_s"] is None and wall["characteristic_length_m"] is None
    assert rod["characteristic_length_m"] == pytest.approx(0.1002, rel=1e-3)
    assert stack["psw_equation"] == "12" and stack["ssw_tof_s"] > stack["psw_tof_s"]
    assert wall["beads_between"] == 13
    assert wall["psw_tof_s"] == pytest.approx(wall["contact_time_s"] + wall["transit_time_s"])
