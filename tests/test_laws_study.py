"""The drop -> chain study (granwave.study.studies.laws): calibrated only on the drop tests and the
chain attenuation, then predicting the chain; checked against the other studies and the inputs."""

from __future__ import annotations

import numpy as np
import pytest

from granwave.analysis.calibration.restitution import restitution_coefficient
from granwave.model.materials import get_material
from granwave.study.studies import fig6, laws


@pytest.fixture(scope="module")
def quick():
    return laws.run(["paper", "linear", "hunt_crossley"], drop_speeds=[0.4428690551393267, 0.6],
                    quick=True)


def test_the_paper_variant_is_the_fig6_study(quick):
    """The 'paper' variant is the paper's model as fig6 runs it: the same wall numbers."""
    f6 = fig6.run(materials=["steel_440c", "ptfe"])
    for mat, key in (("steel_440c", "fig6.steel_psw_ratio"), ("ptfe", "fig6.ptfe_psw_ratio")):
        got = float(quick.prediction.isel(drop_speed=1).sel(variant="paper", case=key))
        assert got == pytest.approx(float(f6.psw_ratio.sel(material=mat)), rel=1e-9)


def test_wall_laws_reproduce_the_table2_restitution(quick):
    for v in ("linear", "hunt_crossley"):
        for mat in laws.WALLS:
            for e in quick.wall_restitution.sel(variant=v, wall=mat).values:
                assert e == pytest.approx(get_material(mat).restitution, abs=1e-9)
    # the calibration depends on the drop speed assumed (the laws' e(v) differ)
    hc = quick.wall_coefficient.sel(variant="hunt_crossley", wall="ptfe").values
    assert hc[1] < hc[0]
    # the 'paper' variant uses Table 2's printed damping, which at 0.443 m/s gives a slightly
    # different restitution (the table2 study): stated, not hidden
    e = float(quick.wall_restitution.isel(drop_speed=0).sel(variant="paper", wall="ptfe"))
    assert e == pytest.approx(restitution_coefficient("ptfe", 16.51, 0.4428690551393267),
                              abs=1e-9)


def test_chain_coefficients_reproduce_the_attenuation(quick):
    """Each law's chain coefficient is its Eq. (15) fit to the linear model's histories: the
    incident peak at the far beads matches that model to a fraction of the attenuation."""
    from granwave.metrics.waves import detect_waves
    from granwave.model.chain import Chain, Striker
    from granwave.model.contact import dissipation_law
    from granwave.model.media import Wall
    from granwave.solver.simulate import simulate

    def peak(law, bead=24):
        ds = simulate(Chain.uniform(28, damping=law), Wall("steel_440c"), Striker(),
                      sensors=(2, bead), record="sensors")
        return [detect_waves(ds, b).incident.peak for b in (2, bead)]

    ref = peak(dissipation_law("linear", 4.582))
    hc = peak(dissipation_law("hunt_crossley",
                              float(quick.chain_coefficient.sel(variant="hunt_crossley"))))
    atten = ref[0] - ref[1]
    assert atten > 0
    assert abs((hc[0] - hc[1]) - atten) < 0.2 * atten


def test_table_and_metrics(quick):
    table = laws.extra_table(quick)
    for c in laws.CASES:
        assert c.label in table
    assert "Hunt-Crossley" in table and "s/m" in table
    m = laws.metrics(quick)
    assert set(m) == {f"{v}@{s:.3f}.{k}" for v in quick.variant.values
                      for s in quick.drop_speed.values
                      for k in ("ratio_mean_abs_error", "tof_mean_abs_error")}
    # errors are relative to the measured numbers, by definition of the table
    err = quick.error.sel(variant="linear").values
    want = quick.prediction.sel(variant="linear").values / quick.measured.values - 1.0
    # the paper's model does not depend on the drop speed assumed
    p = quick.prediction.sel(variant="paper").values
    assert np.allclose(p[0], p[1], equal_nan=True)
    assert np.allclose(err, want, equal_nan=True)


def test_unknown_variant_is_named():
    with pytest.raises(ValueError, match="unknown variant"):
        laws.run(["hertz_mindlin"], quick=True)
