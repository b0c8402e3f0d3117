"""The onset of plasticity at the Hertz contacts (issue 13, section 4): the peak pressure against
Hertz's closed form, a SciPy integration of a single impact and the v^(2/5) scaling; the warning
and the drop height at which yield starts."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import granwave as gw
from granwave.analysis import theory
from granwave.config import build_run, user_materials
from granwave.core.errors import InputError, PlasticityWarning
from granwave.model.contact import hertz_stiffness
from granwave.model.materials import builtin_materials, get_material
from granwave.model.yielding import YIELD_ONSET, hertz_peak_pressure

R = 4.76e-3


def _runs(**kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ds = gw.simulate(**kw)
    return ds, [str(w.message) for w in caught if issubclass(w.category, PlasticityWarning)]


def test_peak_pressure_is_hertz_closed_form():
    """p0 = 3F/(2 pi a^2) with a = (3 F R* / (4 E*))^(1/3) (Hertz), for a steel ball on PTFE."""
    s, p = get_material("steel_440c"), get_material("ptfe")
    k = hertz_stiffness(s, R, p)
    e_star = 1.0 / ((1 - s.poisson_ratio**2) / s.youngs_modulus + (1 - p.poisson_ratio**2) / p.youngs_modulus)
    for force in (1.0, 18.5, 100.0):
        delta = (force / k) ** (2 / 3)
        a = (3 * force * R / (4 * e_star)) ** (1 / 3)
        assert hertz_peak_pressure(k, R, delta) == pytest.approx(3 * force / (2 * math.pi * a * a), rel=1e-12)


def test_free_impact_pressure_against_a_scipy_integration():
    """Hertz's impact formula for the largest overlap against solve_ivp of mu x'' = -k x^(3/2)."""
    s = get_material("steel_440c")
    k = hertz_stiffness(s, R, s, R)
    mu, v = 0.5 * 4 / 3 * math.pi * R**3 * s.density, 0.443
    sol = solve_ivp(lambda t, y: [y[1], -k * max(y[0], 0) ** 1.5 / mu], (0, 2e-5), [0.0, v],
                    rtol=1e-11, atol=1e-15, max_step=1e-8)
    p_ode = hertz_peak_pressure(k, R / 2, sol.y[0].max())
    assert theory._impact_pressure(k, R / 2, mu, v) == pytest.approx(p_ode, rel=1e-6)


def test_pressure_scales_as_the_two_fifths_power_of_the_speed():
    """The undamped, gravity-free Hertz chain from a touching start is invariant under the impact
    scaling: p0 ~ v^(2/5) at every contact, so the onset speed is v (limit / p0)^(5/2)."""
    kw = dict(chain=gw.Chain.uniform(20, damping=gw.LinearDashpot(0.0)),
              medium=gw.Wall("aluminum_6061", damping=0.0), gravity=False, initial="touching")
    lo, _ = _runs(striker=gw.Striker(velocity=0.2), **kw)
    hi, _ = _runs(striker=gw.Striker(velocity=0.6), **kw)
    assert hi.attrs["max_contact_pressure_pa"] / lo.attrs["max_contact_pressure_pa"] == pytest.approx(3**0.4, rel=2e-3)
    assert hi.attrs["yield_onset_drop_height_m"] == pytest.approx(lo.attrs["yield_onset_drop_height_m"], rel=1e-2)


def test_a_warning_names_the_contact_and_the_drop_height():
    ds, msgs = _runs(medium=gw.Wall("ptfe"))
    (msg,) = msgs  # (one line: the worst contact, its ratio; on PTFE the chain's weight alone yields it)
    assert "\n" not in msg and len(msg) <= 200
    assert "ptfe at bead 20 / wall (ptfe)" in msg and "1.6 Y" in msg and "(yield at any drop height)" in msg
    h_y = ds.attrs["yield_onset_drop_height_m"]
    assert ds.attrs["yield_onset_ratio"] > 1 and h_y == 0.0 and ds.attrs["yield_onset_static_ratio"] > 1
    below, msgs = _runs(medium=gw.Wall("steel_440c"), striker=gw.Striker(drop_height=0.004))
    assert not msgs and below.attrs["yield_onset_ratio"] < 1  # hardened 440C beads: elastic at 4 mm
    at, msgs = _runs(medium=gw.Wall("steel_440c"), striker=gw.Striker(drop_height=0.02))
    assert msgs and "steel_440c at striker / bead 1" in msgs[0] and "yield starts near a" in msgs[0]
    # the estimated onset height brackets the actual onset: half of it elastic, twice yields
    h = at.attrs["yield_onset_drop_height_m"]
    assert not _runs(medium=gw.Wall("steel_440c"), striker=gw.Striker(drop_height=0.5 * h))[1]
    assert _runs(medium=gw.Wall("steel_440c"), striker=gw.Striker(drop_height=2.0 * h))[1]


def test_theory_estimates_the_onset_near_the_simulation():
    """The closed-form estimate (two free impacts) against the simulated pressures: the same
    contact and the ratio within 20 % (the chain shares the load)."""
    for wall in ("steel_440c", "aluminum_6061", "ptfe"):
        chain, medium = gw.Chain.uniform(20), gw.Wall(wall)
        est = theory.yield_onset(chain, medium)
        ds, _ = _runs(chain=chain, medium=medium)
        assert est["yield_onset_ratio"] == pytest.approx(ds.attrs["yield_onset_ratio"], rel=0.2)
        assert est["yield_onset_contact"].split(" /")[0] == ds.attrs["max_contact_pressure_contact"].split(" /")[0]
    assert "yield_onset_drop_height_m" in theory.predict(gw.Chain.uniform(20), gw.Wall("ptfe"))


def test_yield_strengths_in_the_materials_data():
    for m in builtin_materials():
        assert m.yield_strength is not None and m.yield_strength > 0 and "Y:" in m.source
    steel, ptfe = get_material("steel_440c"), get_material("ptfe")
    assert YIELD_ONSET * ptfe.yield_strength < YIELD_ONSET * steel.yield_strength
    mats = user_materials({"soft": {"density": 1000, "youngs_modulus": "1GPa", "poisson_ratio": 0.4,
                                    "wall_damping": 1, "yield_strength": "5MPa"}})
    assert mats["soft"].yield_strength == pytest.approx(5e6)
    run = build_run({"wall": "soft"}, mats)
    assert run.medium.contact_material.yield_strength == pytest.approx(5e6)
    with pytest.raises(InputError, match="yield_strength"):
        user_materials({"bad": {"density": 1000, "youngs_modulus": "1GPa", "poisson_ratio": 0.4,
                                "yield_strength": "-5MPa"}})
    no_y = gw.Material("plain", 7800, 200e9, 0.28)  # no yield strength: nothing to check
    ds, msgs = _runs(chain=gw.Chain.uniform(20, no_y), medium=gw.Wall(no_y.with_modulus(200e9)))
    assert not msgs and "yield_onset_ratio" not in ds.attrs
    assert np.isfinite(ds.attrs["energy_balance_error"])
