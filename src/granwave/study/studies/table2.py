"""Table 2: restitution coefficients and wall damping coefficients (Appendix, Eq. 16).

Both columns reproduced with :mod:`granwave.analysis.calibration`: the restitution Eq. (16) gives with the
tabulated gamma_w, and the gamma_w it needs for the tabulated restitution, at the paper's 1 cm drop
(0.443 m/s). A linear dashpot on a Hertz contact has a speed-dependent restitution, so the study
also finds the impact speed at which the two columns agree best
(:func:`granwave.analysis.calibration.consistent_impact_speed`) and scans the mismatch over speed. Each is
done for granwave's default contact (``clip=True``: the dashpot never pulls) and for the literal
Eq. (16) (``clip=False``: it pulls until the sphere leaves the surface).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import xarray as xr

from granwave.analysis import calibration
from granwave.core.errors import InputError
from granwave.model.chain import Striker
from granwave.study.studies import _common as C

NAME = "table2"
TITLE = "Table 2: restitution and wall damping coefficients (Eq. 16)"
QUICK_MATERIALS = ("steel_440c", "ptfe")
SPEED_BOUNDS = (0.1, 3.0)


def run(
    materials: Sequence[str] | None = None,
    *,
    speed: float | None = None,
    n_speeds: int = 41,
    setup: C.StudySetup | None = None, quick: bool = False, **keywords,  # (every study's: studies/__init__)
) -> xr.Dataset:
    """Reproduce Table 2 both ways, for the clipped and the literal dashpot.

    Parameters
    ----------
    materials : sequence of str, optional
        Materials with a tabulated restitution and damping; default all 8 of Table 2 (2 with
        ``quick``).
    speed : float, optional
        Impact speed of the drop test [m/s]; default the 1 cm drop of Sec. II (0.443 m/s).
    n_speeds : int
        Log-spaced points of the mismatch-vs-speed scan, 0.1-3 m/s (5 with ``quick``); the
        consistent speeds and the 1 cm drop speed are added to them.
    setup, **keywords
        As in :func:`granwave.study.studies.fig3.run`; the drop test of one 440C sphere uses only the
        ``gravity`` option (Eq. 16's F; default on) and ``progress`` (a chain, striker, sensor,
        t_end or other option is an error). The study sets ``clip`` itself.
    quick : bool
        Reduced grid.

    Returns
    -------
    xarray.Dataset
        Per ``material`` and ``variant`` ("clipped", "literal"): ``restitution_model``,
        ``wall_damping_model`` at ``speed``, ``restitution_consistent``, ``wall_damping_consistent``
        at the consistent speed; per ``material`` the table values; ``rms_residual(variant, speed)``
        the rms of e(gamma_table) - e_table over the materials; per variant
        ``consistent_speed_m_per_s``, ``consistent_drop_height_m`` and ``consistent_rms``.
    """
    setup = C.study_setup(setup, **keywords)
    default = C.StudySetup()
    unused = [f for f in ("chain", "striker") if getattr(setup, f) is not None]
    unused += [f for f in ("sensor", "t_end") if getattr(setup, f) != getattr(default, f)]
    unused += [k for k in setup.options if k != "gravity"]
    if unused:
        raise InputError(f"table2 is the drop test of one 440C sphere (Eq. 16): of the study "
                         f"set-up it uses only gravity and progress, not {', '.join(unused)}")
    gravity = setup.options.get("gravity", True)
    if materials is None:
        materials = QUICK_MATERIALS if quick else None
    v0 = Striker().impact_velocity() if speed is None else float(speed)
    speeds = np.geomspace(*SPEED_BOUNDS, 5 if quick else int(n_speeds))
    variants = ("clipped", "literal")
    steps = [(v, s) for v in variants for s in ("paper", "consistent")]
    steps += [(v, "scan") for v in variants]
    res: dict = {v: {} for v in variants}
    speeds_scan = speeds
    for variant, step in setup.iterate(steps, "table2"):
        clip = variant == "clipped"
        r = res[variant]
        if step == "paper":
            r["paper"] = calibration.table2_consistency(v0, materials=materials, gravity=gravity,
                                                        clip=clip)
        elif step == "consistent":
            fit = calibration.consistent_impact_speed(materials=materials, gravity=gravity,
                                                      clip=clip)
            r["fit"] = fit
            r["consistent"] = calibration.table2_consistency(
                fit.speed, materials=materials, gravity=gravity, clip=clip)
        else:
            if "grid" not in res:  # the scan includes both consistent speeds (sharp minima)
                fits = [res[v]["fit"].speed for v in variants]
                res["grid"] = np.unique(np.concatenate([speeds, fits, [v0]]))
            speeds_scan = res["grid"]
            tab = r["paper"]
            mats = [str(m) for m in tab.material.values]
            e_tab = tab.restitution_table.values
            g_tab = tab.wall_damping_table.values
            rms = []
            for v in speeds_scan:
                e = np.array([calibration.restitution_coefficient(m, g, float(v), gravity=gravity,
                                                                  clip=clip)
                              for m, g in zip(mats, g_tab, strict=True)])
                rms.append(float(np.sqrt(np.mean((e - e_tab) ** 2))))
            r["rms"] = rms
    tab = res["clipped"]["paper"]
    dims = ("variant", "material")

    def stack(which: str, name: str) -> np.ndarray:
        return np.array([res[v][which][name].values for v in variants])

    data = {
        "restitution_table": C.var(("material",), tab.restitution_table.values, "1",
                                   "Table 2 restitution coefficient (measured)"),
        "wall_damping_table": C.var(("material",), tab.wall_damping_table.values, "kg/s",
                                    "Table 2 damping coefficient (magnitude)"),
        "restitution_model": C.var(dims, stack("paper", "restitution_model"), "1",
                                   "restitution of Eq. (16) with the Table 2 damping"),
        "wall_damping_model": C.var(dims, stack("paper", "wall_damping_model"), "kg/s",
                                    "damping of Eq. (16) giving the Table 2 restitution"),
        "restitution_consistent": C.var(dims, stack("consistent", "restitution_model"), "1",
                                        "as restitution_model, at the consistent impact speed"),
        "wall_damping_consistent": C.var(dims, stack("consistent", "wall_damping_model"), "kg/s",
                                         "as wall_damping_model, at the consistent impact speed"),
        "rms_residual": C.var(("variant", "speed"), np.array([res[v]["rms"] for v in variants]),
                              "1", "rms over the materials of e(gamma_table, speed) - e_table"),
        "consistent_speed_m_per_s": C.var(("variant",), [res[v]["fit"].speed for v in variants],
                                          "m/s", "impact speed making Table 2 most consistent"),
        "consistent_drop_height_m": C.var(("variant",),
                                          [res[v]["fit"].drop_height for v in variants], "m",
                                          "free-fall drop height of that speed"),
        "consistent_rms": C.var(("variant",), [res[v]["fit"].rms for v in variants], "1",
                                "rms restitution residual at the consistent speed"),
        "paper_speed_rms": C.var(("variant",),
                                 [res[v]["fit"].rms_at_paper_speed for v in variants], "1",
                                 "rms restitution residual at the 1 cm drop"),
    }
    coords = {"material": ("material", [str(m) for m in tab.material.values]),
              "variant": ("variant", list(variants)),
              "speed": ("speed", res.get("grid", speeds),
                        {"units": "m/s", "long_name": "impact speed"})}
    config = {"materials": [str(m) for m in tab.material.values], "speed_m_per_s": v0,
              "gravity": gravity, "sphere": {"material": calibration.SPHERE_MATERIAL,
                                             "radius_m": calibration.SPHERE_RADIUS}}
    return C.study_dataset(NAME, TITLE, data, coords, config=config,
                           attrs={"speed_m_per_s": v0})


def metrics(ds: xr.Dataset) -> dict:
    """The quantities compared with the paper (keys of ``paper_values.toml``)."""
    out: dict = {}
    for m in ds.material.values:
        for key in ("restitution_model", "wall_damping_model"):
            out[f"{m}.{key}"] = float(ds[key].sel(material=m, variant="clipped"))
            out[f"{m}.{key}_literal"] = float(ds[key].sel(material=m, variant="literal"))
    for v in ds.variant.values:
        out[f"consistent_speed.{v}"] = float(ds.consistent_speed_m_per_s.sel(variant=v))
        out[f"consistent_rms.{v}"] = float(ds.consistent_rms.sel(variant=v))
    return out


def plot(ds: xr.Dataset):
    """Table 2 as a figure: (a) restitution, (b) damping, table vs Eq. (16); (c) mismatch vs speed."""
    plt = C.plt()
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(13, 4.2), constrained_layout=True)
    mats = [str(m) for m in ds.material.values]
    x = np.arange(len(mats))
    a.plot(x, ds.restitution_table.values, "ks", mfc="none", ms=8, label="Table 2 (measured)")
    b.plot(x, ds.wall_damping_table.values, "ks", mfc="none", ms=8, label="Table 2")
    v0 = float(ds.attrs["speed_m_per_s"])
    styles = {"clipped": ("tab:blue", "o"), "literal": ("tab:orange", "^")}
    for v in ds.variant.values:
        color, marker = styles.get(str(v), ("k", "x"))
        vs = float(ds.consistent_speed_m_per_s.sel(variant=v))
        a.plot(x - 0.12, ds.restitution_model.sel(variant=v).values, marker, color=color,
               label=f"Eq. (16) {v}, {v0:.3f} m/s")
        a.plot(x + 0.12, ds.restitution_consistent.sel(variant=v).values, marker, color=color,
               mfc="none", label=f"Eq. (16) {v}, {vs:.3f} m/s (consistent)")
        b.plot(x - 0.12, ds.wall_damping_model.sel(variant=v).values, marker, color=color,
               label=f"{v}, {v0:.3f} m/s")
        b.plot(x + 0.12, ds.wall_damping_consistent.sel(variant=v).values, marker, color=color,
               mfc="none", label=f"{v}, {vs:.3f} m/s")
        c.plot(ds.speed.values, ds.rms_residual.sel(variant=v).values, "-", color=color,
               label=f"{v}: best {vs:.3f} m/s")
        c.plot(vs, float(ds.consistent_rms.sel(variant=v)), marker, color=color)
    c.axvline(v0, color="k", ls=":", label=f"1 cm drop ({v0:.3f} m/s)")
    for ax in (a, b):
        ax.set_xticks(x)
        ax.set_xticklabels([m.split("_")[0] for m in mats], rotation=40, ha="right", fontsize=8)
        ax.legend(fontsize=6)
    a.set_ylabel("restitution coefficient")
    b.set_ylabel("wall damping gamma_w [kg/s]")
    c.set_xscale("log")
    c.set_yscale("log")
    c.set_xlabel("impact speed [m/s]")
    c.set_ylabel("rms of e(gamma_table) - e_table")
    c.legend(fontsize=7)
    a.set_title("(a) restitution", fontsize=10, loc="left")
    b.set_title("(b) wall damping", fontsize=10, loc="left")
    c.set_title("(c) mismatch of the two columns", fontsize=10, loc="left")
    fig.suptitle("Table 2 (granwave): Eq. (16), a 440C sphere (R = 4.76 mm) on each material",
                 fontsize=11)
    return fig
