"""Command line: ``granwave reproduce``, ``granwave theory``, ``granwave calibrate``.

:func:`register` adds the commands to the typer app of :mod:`granwave.present.cli` (one line at the end of
that module). Like the rest of the command line they are thin shells over the public API:
:func:`granwave.study.studies.reproduce.reproduce`, :func:`granwave.analysis.theory.predict` and
:mod:`granwave.analysis.calibration`. Errors are one line on stderr with a non-zero exit code
(:func:`granwave.present.cli.run_guarded`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from granwave.present.cli._common import QUIET_HELP as _QUIET_HELP
from granwave.present.cli._common import echo_mapping as _echo_mapping
from granwave.present.cli._common import run_guarded as _run_guarded
from granwave.present.cli._common import warn as _warn

#: the studies of ``granwave.study.studies.STUDIES``, named here so that ``--help`` imports none of
#: them (tests/test_bad_inputs.py checks that the two agree)
STUDY_NAMES = ("fig3", "fig4", "fig5", "fig6", "fig7", "fig8", "fig9", "fig10", "table2", "laws")

# ------------------------------------------------------------------------------------------------
# granwave reproduce
# ------------------------------------------------------------------------------------------------


def reproduce(
    studies: Annotated[list[str] | None, typer.Argument(
        help=f"{' '.join(STUDY_NAMES)} (laws: every contact law, calibrated on the drop test, "
             "predicting the chain), or all (default)")] = None,
    out: Annotated[Path, typer.Option(help="output folder")] = Path("out/reproduce"),
    doc: Annotated[Path | None, typer.Option(
        help="also write the validation document here (figures in the folder of its stem), "
             "e.g. docs/validation.md")] = None,
    quick: Annotated[bool, typer.Option("--quick", help="reduced grids (a smoke test)")] = False,
    dpi: Annotated[int, typer.Option(help="PNG resolution in OUT")] = 150,
    doc_dpi: Annotated[int, typer.Option(help="PNG resolution of the document's figures")] = 80,
    progress: Annotated[bool, typer.Option("--progress/--no-progress")] = True,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help=_QUIET_HELP)] = False,
) -> None:
    """Regenerate the paper's studies: figures (PNG, PDF), data (netCDF, CSV) and report.md."""

    def go():
        from granwave.present.cli._common import check_folder, check_output
        from granwave.study.studies.reproduce import reproduce as _reproduce
        from granwave.study.studies.reproduce import resolve_names

        check_folder(out, "--out")
        if doc is not None:
            check_output(doc, "--doc")
        names = resolve_names(studies)
        if dpi < 10 or doc_dpi < 10:
            raise ValueError("dpi must be >= 10")
        label = " ".join(studies) if studies else "all"
        command = f"granwave reproduce {label} --out DIR" + (" --quick" if quick else "")
        if doc is not None:
            command += f" --doc {doc.as_posix() if not doc.is_absolute() else 'DOC.md'}"
        res = _reproduce(names, out, doc=doc, quick=quick, progress=progress, dpi=dpi,
                         doc_dpi=doc_dpi, command=command)
        for o in res.outputs:
            c = o.counts
            typer.echo(f"{o.name:7s} {o.seconds:6.2f} s  {c['agree']:3d} agree, {c['known']:2d} "
                       f"known disagreements, {c['unexpected']} unexpected"
                       + (f", {c['not computed']} not computed" if c["not computed"] else ""))
        typer.echo(f"wrote {res.report} ({len(res.outputs)} studies in {res.seconds:.1f} s)")
        if res.doc is not None:
            typer.echo(f"wrote {res.doc}")
        if res.unexpected and not quick:
            ids = ", ".join(c.ref.id for c in res.unexpected)
            _warn(f"outcome differs from paper_values.toml for {ids}")

    _run_guarded(go, quiet=quiet)


# ------------------------------------------------------------------------------------------------
# granwave calibrate
# ------------------------------------------------------------------------------------------------

calibrate_app = typer.Typer(
    no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
    rich_markup_mode=None, context_settings={"help_option_names": ["-h", "--help"]},
    help="Dissipation coefficients of the Appendix: restitution <-> wall damping (Eq 16) and "
         "the chain damping fit (Eq 15).")

Speed = Annotated[list[str] | None, typer.Option(
    help="impact speed [m/s] (unit suffix allowed; default: a 1 cm drop, 0.443 m/s); repeat it "
         "for drop tests at several speeds")]
Law = Annotated[str, typer.Option(
    help="contact law: linear (Eq. 1's dashpot, kg/s), kuwabara_kono (kg/(s m^0.5)), "
         "hunt_crossley (alpha, s/m) or thornton (elastic-plastic; limiting pressure p_y, Pa)")]
Clip = Annotated[bool, typer.Option(
    "--clip/--no-clip", help="dashpot never pulls (granwave's contact) / literal Eq. (16)")]
Gravity = Annotated[str | None, typer.Option(
    metavar="QUANTITY", help="gravity [m/s^2; unit suffixes work] (default 9.80665)")]
NoGravity = Annotated[bool, typer.Option("--no-gravity", help="gravity = 0")]


def _gravity(gravity: str | None, no_gravity: bool) -> float | bool:
    from granwave.core.units import parse_quantity

    if no_gravity:
        if gravity is not None:
            raise ValueError("--gravity contradicts --no-gravity: give one")
        return 0.0
    return True if gravity is None else parse_quantity(gravity, "m/s^2", "--gravity")


def _value(text: str, unit: str, name: str) -> float:
    from granwave.core.units import parse_quantity

    return parse_quantity(text, unit, name)


def _speeds(speed: list[str] | None) -> list[float]:
    from granwave.core.units import parse_quantity
    from granwave.model.chain import Striker

    if not speed:
        return [Striker().impact_velocity()]
    return [parse_quantity(x, "m/s", "--speed") for x in speed]


def _one(values: list):
    return values[0] if len(values) == 1 else values


@calibrate_app.command("restitution")
def calibrate_restitution(
    material: Annotated[str, typer.Option(help="wall material")],
    damping: Annotated[str, typer.Option(
        metavar="QUANTITY", help="the law's coefficient (magnitude): gamma_w [kg/s] for the "
                                 "linear dashpot, else in the --law's unit")],
    law: Law = "linear", speed: Speed = None, clip: Clip = True,
    gravity: Gravity = None, no_gravity: NoGravity = False,
    as_json: Annotated[bool, typer.Option("--json")] = False,
) -> None:
    """Restitution of a 440C sphere (R = 4.76 mm) on MATERIAL with the contact law --law and its
    coefficient DAMPING (Eq. 16 for the linear dashpot)."""

    def go():
        from granwave.analysis.calibration.laws import _law_name, law_restitution
        from granwave.model.contact import dissipation_law

        name = _law_name(law)
        unit = dissipation_law(name, None).units
        c = _value(damping, unit, "--damping")
        bound = "> 0" if name == "thornton" else ">= 0"  # (a yield pressure cannot be 0)
        if not (c > 0 if name == "thornton" else c >= 0):
            raise ValueError(f"--damping must be a magnitude {bound} {unit} (the paper prints "
                             f"gamma negative), got {c!r}")
        vs = _speeds(speed)
        model = dissipation_law(name, c)
        e = law_restitution(model, material, vs, clip=clip, gravity=_gravity(gravity, no_gravity))
        out = {"restitution": _one([float(x) for x in e]), "material": material,
               "law": model.law, "coefficient": c, "unit": model.units}
        if model.law == "linear":
            out["damping_kg_per_s"] = c
        out.update({"speed_m_per_s": _one(vs), "clip": clip})
        _echo_mapping(out, as_json)

    _run_guarded(go)


@calibrate_app.command("damping")
def calibrate_damping(
    material: Annotated[str, typer.Option(help="wall material")],
    restitution: Annotated[list[str], typer.Option(
        metavar="VALUE", help="measured restitution coefficient (repeat it, one per --speed, for "
                              "drop tests at several speeds)")],
    law: Law = "linear", speed: Speed = None, clip: Clip = True,
    gravity: Gravity = None, no_gravity: NoGravity = False,
    as_json: Annotated[bool, typer.Option("--json")] = False,
) -> None:
    """The coefficient of --law giving RESTITUTION on MATERIAL (Eq. 16 inverted; several speeds:
    least squares in the restitution)."""

    def go():
        from granwave.analysis.calibration.laws import calibrate_law

        vs = _speeds(speed)
        es = [_value(x, "1", "--restitution") for x in restitution]
        cal = calibrate_law(law, material, es, vs, clip=clip,
                            gravity=_gravity(gravity, no_gravity))
        out = {"law": cal.law.law, "coefficient": cal.coefficient, "unit": cal.unit}
        if cal.law.law == "linear":
            out["damping_kg_per_s"] = cal.coefficient
        out.update({"material": material, "restitution": _one(list(cal.restitution)),
                    "speed_m_per_s": _one(list(cal.speeds)), "clip": clip})
        if len(cal.speeds) > 1:
            out.update({"restitution_fitted": list(cal.fitted), "rms_error": cal.rms_error})
        _echo_mapping(out, as_json)

    _run_guarded(go)


@calibrate_app.command("chain-damping")
def calibrate_chain_damping(
    data: Annotated[Path, typer.Argument(
        help="CSV: time [s] then one force column [N] per bead (headers bead_2, bead_4, ...)")],
    beads: Annotated[int, typer.Option(help="number of beads of the chain")] = 28,
    wall: Annotated[str, typer.Option(help="wall material")] = "steel_440c",
    fit_bead: Annotated[list[int] | None, typer.Option(
        help="bead to fit (repeatable; default every bead in the file)")] = None,
    t_final: Annotated[str | None, typer.Option(
        help="end of the fitted window t_f [s] (default: the incident wave reaches the wall)")]
    = None,
    drop_height: Annotated[str | None, typer.Option(help="striker drop height [m]")] = None,
    velocity: Annotated[str | None, typer.Option(help="striker impact velocity [m/s]")] = None,
    gravity: Gravity = None,
    no_gravity: NoGravity = False,
    as_json: Annotated[bool, typer.Option("--json")] = False,
) -> None:
    """Fit the chain damping gamma_c to measured force histories (Eq. 15, Appendix set-up)."""

    def go():
        from granwave.analysis.calibration import fit_chain_damping
        from granwave.core.units import parse_quantity
        from granwave.model.chain import Chain, Striker
        from granwave.model.media import Wall

        if not data.is_file():
            raise ValueError(f"no such file: {data}")
        striker = Striker(
            velocity=None if velocity is None else parse_quantity(velocity, "m/s", "--velocity"),
            drop_height=None if drop_height is None else parse_quantity(drop_height, "m",
                                                                        "--drop-height"))
        fit = fit_chain_damping(
            data, beads=fit_bead or None, chain=Chain.uniform(beads), medium=Wall(wall),
            striker=striker,
            t_final=None if t_final is None else parse_quantity(t_final, "s", "--t-final"),
            simulate_options={"gravity": _gravity(gravity, no_gravity)})
        _echo_mapping({
            "chain_damping_kg_per_s": fit.gamma, "standard_error_kg_per_s": fit.stderr,
            "residual_N2_s": fit.residual, "residual_sd_N": fit.sigma,
            "t_final_s": fit.t_final, "beads": list(fit.beads), "n_samples": fit.n_samples,
            "at_bound": fit.at_bound}, as_json)

    _run_guarded(go)


def register(app: typer.Typer) -> None:
    """Add ``reproduce``, ``theory`` and ``calibrate`` to the granwave typer ``app``."""
    app.command("reproduce")(reproduce)
    app.add_typer(calibrate_app, name="calibrate")


__all__ = ["calibrate_app", "register", "reproduce"]
