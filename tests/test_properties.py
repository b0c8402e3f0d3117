"""Property-based checks (hypothesis) on random heterogeneous chains and contacts."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import granwave as gw
from granwave.model.contact import hertz_stiffness

MATERIALS = [m.name for m in gw.builtin_materials()]
radius = st.floats(2e-3, 6e-3)
material = st.sampled_from(MATERIALS)


@given(material, radius, material, radius)
def test_hertz_prefactor_is_symmetric_and_grows_with_size(ma, ra, mb, rb):
    a, b = gw.get_material(ma), gw.get_material(mb)
    k = hertz_stiffness(a, ra, b, rb)
    assert k > 0
    assert np.isclose(k, hertz_stiffness(b, rb, a, ra), rtol=1e-12)
    # a flat is the limit of an ever larger sphere, and stiffer than any finite one
    assert hertz_stiffness(a, ra, b) > k
    assert np.isclose(hertz_stiffness(a, ra, b, 1e9 * rb), hertz_stiffness(a, ra, b), rtol=1e-6)


@pytest.mark.filterwarnings("ignore:overlap reached:granwave.UnderResolvedWarning")
@settings(max_examples=12, deadline=None)
@given(st.lists(st.tuples(material, radius), min_size=2, max_size=6), material,
       st.floats(0.1, 1.0))
def test_random_undamped_chains_conserve_energy_and_account_for_momentum(beads, wall, v0):
    """Any heterogeneous chain, undamped and without gravity: energy is conserved and the only
    external impulse is the wall's. (Soft beads at 1 m/s go beyond the small-strain range of
    Hertz theory, which the run rightly warns about; conservation must hold all the same.)"""
    chain = gw.Chain.from_beads(beads, damping=gw.LinearDashpot(0.0))
    ds = gw.simulate(chain, gw.Wall(wall, damping=0.0), striker=gw.Striker(velocity=v0),
                     gravity=False, initial="touching", t_end=4e-4, accuracy=1e-5,
                     sensors=(1,), output_interval=2e-7, record="all")
    e = ds.energy_total.values
    assert np.max(np.abs(e - e[0])) / ds.attrs["impact_energy_J"] < 1e-4
    masses = np.array([ds.attrs["striker_mass_kg"], *chain.masses])
    p = ds.velocity.values @ masses
    fw = ds.medium_force.values
    impulse = np.concatenate([[0.0], np.cumsum(0.5 * (fw[1:] + fw[:-1]) * np.diff(ds.time.values))])
    assert np.max(np.abs(p - (p[0] - impulse))) < 2e-3 * abs(p[0])
