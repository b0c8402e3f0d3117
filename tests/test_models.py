"""Model objects: validation, material table, Hertz prefactors."""

import math

import pytest

import granwave as gw
from granwave.model.contact import hertz_stiffness


def test_table1_has_all_eight_materials_with_table2_data():
    names = [m.name for m in gw.builtin_materials()]
    assert names == ["steel_440c", "copper", "brass_360", "aluminum_6061", "nylon", "acrylic",
                     "polycarbonate", "ptfe"]
    steel = gw.get_material("STEEL_440C")
    assert (steel.density, steel.youngs_modulus, steel.poisson_ratio) == (7800, 200e9, 0.28)
    assert steel.restitution == 0.817 and steel.wall_damping == 34.05
    assert all(m.source for m in gw.builtin_materials())


def test_unknown_material_lists_close_matches():
    with pytest.raises(gw.UnknownMaterialError, match="Did you mean.*ptfe"):
        gw.get_material("ptfee")


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"youngs_modulus": -1}, "youngs_modulus"), ({"poisson_ratio": 0.6}, "poisson_ratio"),
     ({"density": 0}, "density"), ({"youngs_modulus": math.nan}, "youngs_modulus")],
)
def test_material_validation_names_the_field(kwargs, field):
    base = {"name": "x", "density": 1000.0, "youngs_modulus": 1e9, "poisson_ratio": 0.3}
    with pytest.raises(ValueError, match=field):
        gw.Material(**{**base, **kwargs})


def test_hertz_prefactors_reduce_to_eq1():
    steel = gw.get_material("steel_440c")
    ptfe = gw.get_material("ptfe")
    r = 4.76e-3
    a_c = steel.youngs_modulus * math.sqrt(2 * r) / (3 * (1 - steel.poisson_ratio**2))
    assert hertz_stiffness(steel, r, steel, r) == pytest.approx(a_c, rel=1e-12)
    inv = (1 - 0.28**2) / 200e9 + (1 - 0.46**2) / 1.53e9
    a_w = 4 * math.sqrt(r) / 3 / inv
    assert hertz_stiffness(steel, r, ptfe) == pytest.approx(a_w, rel=1e-12)


def test_chain_and_media_validation():
    with pytest.raises(ValueError, match="chain.radius must be > 0 m"):
        gw.Chain.uniform(5, radius=-1e-3)
    with pytest.raises(ValueError, match=r"chain.radii\[1\] must be > 0 m"):
        gw.Chain(("steel_440c",) * 2, (1e-3, -1e-3))
    with pytest.raises(ValueError, match="length"):
        gw.Rod("steel_440c", length=0.0, radius=0.01)
    with pytest.raises(ValueError, match="base"):
        gw.Rod("steel_440c", length=0.1, radius=0.01, base="floating")
    with pytest.raises(ValueError, match="velocity or drop_height"):
        gw.Striker(velocity=1.0, drop_height=0.01)


def test_heterogeneous_chains_are_expressible():
    dimer = gw.Chain.from_beads([("steel_440c", 4.76e-3), ("ptfe", 4.76e-3)] * 5)
    assert dimer.n_beads == 10 and dimer.materials[1].name == "ptfe"
    tapered = gw.Chain(("steel_440c",) * 4, (5e-3, 4.5e-3, 4e-3, 3.5e-3))
    assert tapered.masses[0] > tapered.masses[-1]


def test_drop_height_velocity():
    assert gw.Striker(drop_height=0.01).impact_velocity() == pytest.approx(
        math.sqrt(2 * 9.80665 * 0.01))
    assert gw.Striker().impact_velocity() == pytest.approx(0.4429, abs=1e-4)


def test_striker_mass_override():
    m = gw.Chain.uniform().masses[0]
    same = gw.simulate(striker=gw.Striker(mass_kg=m), t_end=3e-4)
    default = gw.simulate(t_end=3e-4)
    assert same.attrs["striker_mass_kg"] == pytest.approx(m)
    assert float(abs(same.sensor_force - default.sensor_force).max()) < 1e-9
    heavy = gw.simulate(striker=gw.Striker(mass_kg=4 * m), t_end=3e-4)
    assert heavy.attrs["impact_energy_J"] == pytest.approx(4 * default.attrs["impact_energy_J"])
    assert float(heavy.sensor_force.max()) > 1.5 * float(default.sensor_force.max())
    with pytest.raises(ValueError, match="striker.mass_kg"):
        gw.Striker(mass_kg=-1.0)


def test_assemblies_do_not_share_arrays():
    """Wall assemblies reuse cached arrays internally, but each Assembly owns copies: writing into
    one (a user's experiment) does not change the next (found by review)."""
    from granwave.solver.assembly import assemble

    chain, striker = gw.Chain.uniform(), gw.Striker()
    a = assemble(chain, gw.Wall("steel_440c"), striker)
    a.v0[0] = 99.0
    a.u0[:] = 0.0
    b = assemble(chain, gw.Wall("steel_440c", damping=1.0), striker)
    assert b.v0[0] == striker.impact_velocity() and b.u0[1] > 0.0
