"""Drop test -> chain: contact laws calibrated on the single-ball drop predict the chain experiments.

The paper's model is calibrated on two experiments that are not the chain experiments: the wall
damping on the restitution of one 440C ball dropped on each wall (Table 2, Eq. 16) and the chain
damping on the attenuation of the incident wave along 28 beads (Eq. 15). This study does the same
for every contact law of :mod:`granwave.model.contact` and then *predicts*, with no further adjustment,
every number the paper measured on the chain (Secs. V.A-V.D): the PSW time of flight and amplitude
ratio on the steel and PTFE walls, over the steel rods and over the two composites.

What each law is calibrated on, and nothing else:

* **Wall contact**: the Table 2 restitution of the touched material (440C for the walls of steel,
  the rods and the composites' steel caps; PTFE for the PTFE wall), for a 440C ball of R = 4.76 mm.
  The paper does not state the drop test's impact speed, on which every law's calibration depends.
  The study takes two, neither from the chain data (:func:`default_drop_speeds`): a 1 cm drop,
  0.443 m/s (the paper's release height), and 0.657 m/s, the one speed at which Table 2's two
  columns agree with the printed Eq. (16) (to 0.0005 rms in e, the table2 study).
* **Chain contacts**: the paper's Eq. (15) fit. Its measured force histories are not published;
  what they determined is gamma_c = 4.582 kg/s for the linear dashpot over the incident waves of
  the Appendix's 28-bead chain. The stand-in for the measurement is therefore that model's force at
  the even beads 2..26 over the Eq. (15) window, and each law's chain coefficient is its own
  Eq. (15) fit to it (:func:`granwave.analysis.calibration.fit_chain_damping`).
* The paper's own model (``paper``: the linear dashpot with Table 2's printed gamma_w) stands
  beside them; ``linear`` is the same law recalibrated here on the restitution column.
* Thornton's elastic-plastic law has no viscous part: its variants keep the chain's linear dashpot
  and replace only the wall contact, either with p_y calibrated on the restitution
  (``thornton``) or with p_y = 1.6 Y of the softer material from the materials data, calibrated on
  nothing (``thornton_yield``).

The measured numbers and their sources are those of ``paper_values.toml`` (kind "experimental").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import xarray as xr

from granwave.analysis.calibration import consistent_impact_speed
from granwave.analysis.calibration.chain_damping import fit_chain_damping
from granwave.analysis.calibration.laws import calibrate_law, law_restitution
from granwave.analysis.calibration.restitution import restitution_coefficient
from granwave.model.chain import PAPER_CHAIN_DAMPING, Chain, Striker
from granwave.model.contact import (
    Dissipation,
    ElasticPlastic,
    LinearDashpot,
    dissipation_law,
    hertz_stiffness,
)
from granwave.model.materials import get_material
from granwave.model.media import Layer, LayeredStack, Rod, Wall
from granwave.solver.simulate import simulate
from granwave.study.studies import _common as C
from granwave.study.studies import fig7, fig8, fig9

NAME = "laws"
TITLE = "Drop test -> chain: contact laws calibrated on drop tests, predicting the chain"
#: the variants: (name, law of the wall contact, law of the chain contacts)
VARIANTS: tuple[tuple[str, str, str], ...] = (
    ("paper", "table2", "linear"),
    ("linear", "linear", "linear"),
    ("kuwabara_kono", "kuwabara_kono", "kuwabara_kono"),
    ("hunt_crossley", "hunt_crossley", "hunt_crossley"),
    ("thornton", "thornton", "linear"),
    ("thornton_yield", "thornton_yield", "linear"),
)
LABELS = {
    "paper": "paper (Table 2 gamma_w)",
    "linear": "linear dashpot (Eq. 1)",
    "kuwabara_kono": "Kuwabara-Kono",
    "hunt_crossley": "Hunt-Crossley",
    "thornton": "Thornton, p_y from e",
    "thornton_yield": "Thornton, p_y = 1.6 Y",
}
WALLS = ("steel_440c", "ptfe")
#: impact speeds of the restitution curves [m/s]
CURVE_SPEEDS = tuple(np.geomspace(0.05, 1.0, 20))
#: no entries in paper_values.toml: the measured numbers are compared here (:data:`CASES`)
COMPARES_WITH_PAPER = False
APPENDIX_BEADS = 28


@dataclass(frozen=True)
class Case:
    """One measured number of the paper."""

    id: str
    label: str
    medium: str  # steel_wall | ptfe_wall | rods | fig8_first | fig8_last | fig9
    metric: str  # psw_tof_s | psw_ratio | ssw_tof_s
    low: float
    high: float  # = low for a single value; a range over a sweep otherwise
    unit: str

    @property
    def value(self) -> float:
        return 0.5 * (self.low + self.high)


CASES: tuple[Case, ...] = (
    Case("fig6.steel_psw_tof", "steel wall, PSW TOF", "steel_wall", "psw_tof_s", 0.483e-3,
         0.483e-3, "s"),
    Case("fig6.steel_psw_ratio", "steel wall, PSW ratio", "steel_wall", "psw_ratio", 0.770, 0.770,
         "1"),
    Case("fig6.ptfe_psw_tof", "PTFE wall, PSW TOF", "ptfe_wall", "psw_tof_s", 0.616e-3, 0.616e-3,
         "s"),
    Case("fig6.ptfe_psw_ratio", "PTFE wall, PSW ratio", "ptfe_wall", "psw_ratio", 0.421, 0.421,
         "1"),
    Case("fig7.tof_range", "steel rods, PSW TOF (range)", "rods", "psw_tof_s", 0.44e-3, 0.45e-3,
         "s"),
    Case("fig7.ratio_range", "steel rods, PSW ratio (range)", "rods", "psw_ratio", 0.73, 0.78,
         "1"),
    Case("fig8.ratio_first", "L_u = 6.35 mm on PTFE, PSW ratio", "fig8_first", "psw_ratio", 0.428,
         0.428, "1"),
    Case("fig8.ratio_last", "L_u = 101.6 mm on PTFE, PSW ratio", "fig8_last", "psw_ratio", 0.769,
         0.769, "1"),
    Case("fig8.ssw_tof_first", "L_u = 6.35 mm on PTFE, SSW TOF", "fig8_first", "ssw_tof_s",
         0.619e-3, 0.619e-3, "s"),
    Case("fig8.ssw_tof_last", "L_u = 101.6 mm on PTFE, SSW TOF", "fig8_last", "ssw_tof_s",
         0.821e-3, 0.821e-3, "s"),
    Case("fig9.tof_range", "6.35 mm steel on L_d of PTFE, PSW TOF (range)", "fig9", "psw_tof_s",
         0.46e-3, 0.47e-3, "s"),
    Case("fig9.ratio_range", "6.35 mm steel on L_d of PTFE, PSW ratio (range)", "fig9",
         "psw_ratio", 0.40, 0.46, "1"),
)


def _media(quick: bool) -> dict[str, list]:
    """The chain experiments' media (by the cases' ``medium`` key): factories taking the
    wall-contact law, one per medium of the sweep."""
    r = C.ROD_RADIUS
    rods = fig7.QUICK_HEIGHTS if quick else fig7.HEIGHTS
    fig9_h = fig9.QUICK_HEIGHTS if quick else fig9.HEIGHTS

    def stack(upper, lower):
        return lambda law: LayeredStack((Layer("steel_440c", upper, r), Layer("ptfe", lower, r)),
                                        law)

    return {
        "steel_wall": [lambda law: Wall("steel_440c", law)],
        "ptfe_wall": [lambda law: Wall("ptfe", law)],
        "rods": [lambda law, h=h: Rod("steel_440c", h, r, law) for h in rods],
        "fig8_first": [stack(fig8.HEIGHTS[0], fig8.LOWER_HEIGHT)],
        "fig8_last": [stack(fig8.HEIGHTS[-1], fig8.LOWER_HEIGHT)],
        "fig9": [stack(fig9.UPPER_HEIGHT, h) for h in fig9_h],
    }


def _contact_material(medium_key: str) -> str:
    return "ptfe" if medium_key == "ptfe_wall" else "steel_440c"


def _wall_law(name: str, material: str, drop_speed: float) -> tuple[Dissipation, float]:
    """The wall-contact law of variant ``name`` calibrated on ``material``'s Table 2 restitution
    at ``drop_speed``: (law, the restitution it gives there)."""
    mat = get_material(material)
    if name in ("table2", "thornton_yield"):  # calibrated on nothing here
        law = LinearDashpot(mat.wall_damping) if name == "table2" else ElasticPlastic(None)
        return law, restitution_coefficient(mat, law, drop_speed)
    e = mat.restitution
    cal = calibrate_law(name, material, e, drop_speed)
    return cal.law, cal.fitted[0]


def _chain_proxy(striker: Striker, options: dict) -> tuple[xr.Dataset, tuple[int, ...]]:
    """The stand-in for the Appendix's measured histories: the paper's linear model (gamma_c =
    4.582 kg/s) on 28 beads, force at the even beads, sampled every 1 us."""
    chain = Chain.uniform(APPENDIX_BEADS, damping=LinearDashpot(PAPER_CHAIN_DAMPING))
    sensors = tuple(range(2, APPENDIX_BEADS, 2))
    ds = simulate(chain, Wall("steel_440c"), striker, sensors=sensors, record="sensors",
                  output_interval=1e-6, **options)
    return ds, sensors


def _chain_law(name: str, proxy, beads, striker: Striker, options: dict) -> Dissipation:
    """The chain law of ``name``, its coefficient the Eq. (15) fit to ``proxy``."""
    if name == "linear":
        return LinearDashpot(PAPER_CHAIN_DAMPING)
    # the coefficient of equal damping number at the chain's collisions sets the search scale
    bead = get_material("steel_440c")
    k = hertz_stiffness(bead, 4.76e-3, bead, 4.76e-3)
    m = 4.0 / 3.0 * math.pi * 4.76e-3**3 * bead.density
    v = striker.impact_velocity()
    u_m = (1.25 * 0.5 * m * v * v / k) ** 0.4
    trial = dissipation_law(name, 1.0)
    scale = PAPER_CHAIN_DAMPING / (trial.kernel_coefficient(k) * u_m**trial.exponent)
    chain = Chain.uniform(APPENDIX_BEADS, damping=trial)
    fit = fit_chain_damping(proxy, beads=beads, chain=chain, medium=Wall("steel_440c"),
                            striker=striker, bounds=(0.0, 4.0 * scale),
                            simulate_options=options)
    return dissipation_law(name, fit.gamma)


def default_drop_speeds() -> tuple[float, float]:
    """The two drop-test speeds the study assumes [m/s], neither taken from the chain data: a 1 cm
    drop (the paper's release height, 0.443 m/s) and the speed at which Table 2's two columns agree
    with the printed (literal) Eq. (16) to 0.0005 rms in e (about 0.657 m/s, the table2 study)."""
    return (Striker().impact_velocity(), consistent_impact_speed(clip=False).speed)


def run(
    variants: Sequence[str] | None = None,
    *,
    drop_speeds: Sequence[float] | None = None,
    setup: C.StudySetup | None = None, quick: bool = False, **keywords,  # (every study's: studies/__init__)
) -> xr.Dataset:
    """Calibrate each variant on the drop tests and the chain attenuation, then predict the chain.

    Parameters
    ----------
    variants : sequence of str, optional
        Names of :data:`VARIANTS` (default all).
    drop_speeds : sequence of float, optional
        Impact speeds assumed for the drop tests [m/s] (default :func:`default_drop_speeds`).
    setup, **keywords
        As in :func:`granwave.study.studies.fig3.run` (the chain of the predictions: 20 beads).

    Returns
    -------
    xarray.Dataset
        On (drop_speed, variant, case): ``prediction``, ``prediction_low``/``_high`` (range over
        a sweep), ``error`` (relative, against the middle of a measured range); on case:
        ``measured``, ``measured_low``/``_high``; on (drop_speed, variant, wall): the wall
        coefficient, the restitution it gives at the drop speed, its restitution curve (speed)
        and the last bead's largest speed on the walls; on variant: the chain coefficient; the
        coefficients' units per variant in the attributes.
    """
    setup = C.study_setup(setup, **keywords)
    chain0, striker = setup.models()
    sensor = setup.sensor
    opts = setup.run_options(sensors=(sensor,), record="sensors")
    names = [v[0] for v in VARIANTS] if variants is None else [str(v) for v in variants]
    table = {v[0]: v for v in VARIANTS}
    unknown = [n for n in names if n not in table]
    if unknown:
        raise ValueError(f"unknown variant(s) {', '.join(unknown)}; known: {', '.join(table)}")
    speeds = default_drop_speeds() if drop_speeds is None else tuple(float(v) for v in drop_speeds)
    media = _media(quick)
    sim_opts = {k: v for k, v in setup.options.items() if k not in ("output_interval",)}
    proxy, proxy_beads = _chain_proxy(striker, sim_opts)

    n_s, n_v, n_c, n_w = len(speeds), len(names), len(CASES), len(WALLS)
    pred = np.full((n_s, n_v, n_c, 3), np.nan)  # mean, low, high
    wall_coef = np.full((n_s, n_v, n_w), np.nan)
    wall_e = np.full((n_s, n_v, n_w), np.nan)
    curves = np.full((n_s, n_v, n_w, len(CURVE_SPEEDS)), np.nan)
    last_speed = np.full((n_s, n_v, n_w), np.nan)
    chain_coef = np.full(n_v, np.nan)
    chain_laws: dict[str, Dissipation] = {}
    units: dict[str, str] = {}
    steps = [(i, j) for i in range(n_s) for j in range(n_v)]
    for i_s, iv in setup.iterate(steps, "laws"):
        name = names[iv]
        _, wall_name, chain_name = table[name]
        walls = {}
        for iw, mat in enumerate(WALLS):
            law, wall_e[i_s, iv, iw] = _wall_law(wall_name, mat, speeds[i_s])
            walls[mat] = law
            wall_coef[i_s, iv, iw] = (law.yield_pressure(get_material("steel_440c"),
                                                         get_material(mat))
                                      if law.coefficient is None else law.coefficient)
            curves[i_s, iv, iw] = law_restitution(law, mat, CURVE_SPEEDS)
        if chain_name not in chain_laws:  # (the chain's fit does not depend on the drop test)
            chain_laws[chain_name] = _chain_law(chain_name, proxy, proxy_beads, striker, sim_opts)
        c_law = chain_laws[chain_name]
        chain_coef[iv] = c_law.coefficient
        units[f"wall_coefficient_unit_{name}"] = walls[WALLS[0]].units
        units[f"chain_coefficient_unit_{name}"] = c_law.units
        chain = replace(chain0, damping=c_law)
        values: dict[str, list[dict]] = {}
        for key, makers in media.items():
            law = walls[_contact_material(key)]
            values[key] = []
            for make in makers:
                ds = simulate(chain, make(law), striker, opts)
                values[key].append(C.wave_values(ds, sensor))
                if key in ("steel_wall", "ptfe_wall"):
                    last_speed[i_s, iv, 0 if key == "steel_wall" else 1] = float(
                        ds.velocity.isel(bead=-1).max())
        for ic, case in enumerate(CASES):
            xs = np.array([r[case.metric] for r in values[case.medium]], dtype=float)
            if not np.all(np.isnan(xs)):
                pred[i_s, iv, ic] = (np.nanmean(xs), np.nanmin(xs), np.nanmax(xs))
    measured = np.array([c.value for c in CASES])
    coords = {
        "drop_speed": ("drop_speed", np.array(speeds),
                       {"units": "m/s", "long_name": "impact speed assumed for the drop tests"}),
        "variant": ("variant", names, {"long_name": "contact laws (wall; chain)"}),
        "case": ("case", [c.id for c in CASES], {"long_name": "measured number of the paper"}),
        "wall": ("wall", list(WALLS), {"long_name": "wall material of the drop test"}),
        "speed": ("speed", np.array(CURVE_SPEEDS), {"units": "m/s", "long_name": "impact speed"}),
    }
    dsv = ("drop_speed", "variant")
    data = {
        "measured": C.var(("case",), measured, "", "measured (middle of a measured range)"),
        "measured_low": C.var(("case",), [c.low for c in CASES], "", "measured, low end"),
        "measured_high": C.var(("case",), [c.high for c in CASES], "", "measured, high end"),
        "case_unit": C.var(("case",), [c.unit for c in CASES], "", "unit of the measured number"),
        "case_label": C.var(("case",), [c.label for c in CASES], "", "the measured number"),
        "prediction": C.var((*dsv, "case"), pred[..., 0], "",
                            "predicted (mean over a sweep), in the case's unit"),
        "prediction_low": C.var((*dsv, "case"), pred[..., 1], "", "predicted, smallest"),
        "prediction_high": C.var((*dsv, "case"), pred[..., 2], "", "predicted, largest"),
        "error": C.var((*dsv, "case"), pred[..., 0] / measured - 1.0, "1",
                       "relative error of the prediction"),
        "wall_coefficient": C.var((*dsv, "wall"), wall_coef, "",
                                  "wall-contact coefficient (unit: wall_coefficient_unit_*)"),
        "wall_restitution": C.var((*dsv, "wall"), wall_e, "1",
                                  "restitution of the calibrated law at the drop speed"),
        "chain_coefficient": C.var(("variant",), chain_coef, "",
                                   "chain-contact coefficient (unit: chain_coefficient_unit_*)"),
        "restitution_curve": C.var((*dsv, "wall", "speed"), curves, "1",
                                   "restitution of the calibrated wall law vs impact speed"),
        "last_bead_speed": C.var((*dsv, "wall"), last_speed, "m/s",
                                 "largest speed of the last bead (20 beads, 1 cm drop)"),
    }
    config = C.base_config(setup, chain0, striker, opts, sensor=sensor,
                           drop_speeds_m_per_s=list(speeds), quick=quick)
    return C.study_dataset(NAME, TITLE, data, coords, config=config, attrs=units)


def metrics(ds: xr.Dataset) -> dict:
    """Per drop speed and variant (``"hunt_crossley@0.443"``), the mean absolute relative error
    over the measured amplitude ratios and over the times of flight (no paper values: the paper
    has no such study)."""
    out = {}
    ratio = [i for i, c in enumerate(CASES) if c.metric == "psw_ratio"]
    tof = [i for i, c in enumerate(CASES) if c.metric != "psw_ratio"]
    for i_s, v_d in enumerate(ds.drop_speed.values):
        for v in ds.variant.values:
            err = np.abs(ds.error.isel(drop_speed=i_s).sel(variant=v).values)
            key = f"{v}@{v_d:.3f}"
            out[f"{key}.ratio_mean_abs_error"] = float(np.nanmean(err[ratio]))
            out[f"{key}.tof_mean_abs_error"] = float(np.nanmean(err[tof]))
    return out


def _show(x: float, unit: str) -> str:
    if not math.isfinite(x):
        return "-"
    return f"{x * 1e3:.4g} ms" if unit == "s" else f"{x:.3f}"


def extra_table(ds: xr.Dataset) -> str:
    """Markdown: per drop speed, every measured number with each law's prediction and error; then
    the coefficients."""
    names = list(ds.variant.values)
    m = metrics(ds)
    lines = []
    for i_s, v_d in enumerate(ds.drop_speed.values):
        sub = ds.isel(drop_speed=i_s)
        lines += [f"**Drop tests at {v_d:.3f} m/s.** Predictions with no adjustment to the chain "
                  "data; each cell: prediction (error):\n",
                  "| measured number | measured | " + " | ".join(LABELS.get(n, n) for n in names)
                  + " |", "|---|---|" + "---|" * len(names)]
        for ic, cid in enumerate(ds.case.values):
            unit = str(ds.case_unit.values[ic])
            lo, hi = float(ds.measured_low.values[ic]), float(ds.measured_high.values[ic])
            paper = _show(lo, unit) if lo == hi else f"{_show(lo, unit)} - {_show(hi, unit)}"
            cells = []
            for n in names:
                r = sub.sel(variant=n, case=cid)
                p, pl, ph = (float(r.prediction), float(r.prediction_low),
                             float(r.prediction_high))
                shown = _show(p, unit) if lo == hi or not math.isfinite(p) else \
                    f"{_show(pl, unit)} - {_show(ph, unit)}"
                err = float(r.error)
                cells.append(shown + (f" ({100 * err:+.1f} %)" if math.isfinite(err) else ""))
            lines.append(f"| {ds.case_label.values[ic]} | {paper} | " + " | ".join(cells) + " |")
        lines.append("| mean abs. error, ratios / TOFs | | " + " | ".join(
            f"{100 * m[f'{n}@{v_d:.3f}.ratio_mean_abs_error']:.1f} % / "
            f"{100 * m[f'{n}@{v_d:.3f}.tof_mean_abs_error']:.1f} %" for n in names) + " |")
        lines += ["", f"Coefficients (drop tests at {v_d:.3f} m/s; wall: on the Table 2 "
                  "restitution; chain: Eq. 15):\n",
                  "| variant | wall 440C | wall PTFE | e 440C / PTFE at the drop speed | chain |",
                  "|---|---|---|---|---|"]
        for n in names:
            r = sub.sel(variant=n)
            wu = ds.attrs[f"wall_coefficient_unit_{n}"]
            cu = ds.attrs[f"chain_coefficient_unit_{n}"]
            wc = [float(x) for x in r.wall_coefficient.values]
            we = [float(x) for x in r.wall_restitution.values]
            lines.append(f"| {LABELS.get(n, n)} | {wc[0]:.4g} {wu} | {wc[1]:.4g} {wu} | "
                         f"{we[0]:.3f} / {we[1]:.3f} | {float(r.chain_coefficient):.4g} {cu} |")
        lines.append("")
    return "\n".join(lines)


def plot(ds: xr.Dataset, paper: dict | None = None):
    """Top: the calibrated wall laws' restitution vs impact speed on 440C and PTFE (first drop
    speed; the drop speed and the last bead's speed in the chain marked). Below, one panel per drop
    speed: predicted / measured for every measured number, one bar per law."""
    del paper
    plt = C.plt()
    n_s = ds.drop_speed.size
    fig = plt.figure(figsize=(10.0, 3.4 + 3.0 * n_s), constrained_layout=True)
    grid = fig.add_gridspec(1 + n_s, 2, height_ratios=(1.0,) + (1.1,) * n_s)
    names = list(ds.variant.values)
    colors = {n: f"C{i}" for i, n in enumerate(names)}
    first = ds.isel(drop_speed=0)
    v_drop = float(ds.drop_speed.values[0])
    for iw, mat in enumerate(ds.wall.values):
        ax = fig.add_subplot(grid[0, iw])
        for n in names:
            ax.plot(ds.speed.values, first.restitution_curve.sel(variant=n, wall=mat).values,
                    color=colors[n], label=LABELS.get(n, n))
        ax.axvline(v_drop, color="k", ls="--", lw=0.8, label="drop test")
        v_last = float(first.last_bead_speed.sel(wall=mat).max())
        ax.axvline(v_last, color="k", ls=":", lw=0.8, label="last bead in the chain")
        ax.set_xscale("log")
        ax.set_xlabel("impact speed [m/s]")
        ax.set_ylabel("restitution e")
        ax.set_title(f"{mat}: laws calibrated at {v_drop:.3f} m/s", fontsize=10)
        if iw == 0:
            ax.legend(fontsize=7)
    x = np.arange(ds.case.size)
    width = 0.8 / max(len(names), 1)
    for i_s, v_d in enumerate(ds.drop_speed.values):
        ax = fig.add_subplot(grid[1 + i_s, :])
        sub = ds.isel(drop_speed=i_s)
        for i, n in enumerate(names):
            ratio = sub.prediction.sel(variant=n).values / ds.measured.values
            ax.bar(x - 0.4 + (i + 0.5) * width, ratio - 1.0, width, bottom=1.0,
                   color=colors[n], label=LABELS.get(n, n))
        ax.axhline(1.0, color="k", lw=0.8)
        ax.axhspan(0.9, 1.1, color="0.9", zorder=0)
        ax.set_xticks(x, [str(c) for c in ds.case.values] if i_s == n_s - 1 else [],
                      rotation=35, ha="right", fontsize=8)
        ax.set_ylabel("predicted / measured")
        ax.set_title(f"the chain experiments predicted from drop tests at {v_d:.3f} m/s "
                     "(grey: +/- 10 %)", fontsize=10)
    return fig


__all__ = ["CASES", "LABELS", "NAME", "TITLE", "VARIANTS", "default_drop_speeds", "extra_table",
           "metrics", "plot", "run"]
