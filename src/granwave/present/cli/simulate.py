"""``granwave simulate``, ``granwave theory``, ``granwave materials`` and ``granwave warmup``.

The options of ``simulate`` and ``theory`` are generated from the vocabulary
(:func:`granwave.vocabulary.quantities`: the model's quantities and the :class:`granwave.RunOptions`
fields): a flag, default, unit or help text exists in one place only.
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Annotated, Any

import typer

from granwave.core.errors import InputError
from granwave.core.files import NETCDF_SUFFIXES, PLOT_SUFFIXES
from granwave.present.cli._common import (
    QUIET_HELP,
    check_distinct,
    check_output,
    echo_mapping,
    fail,
    hide_dask,
    print_version,
    run_guarded,
    skip_teardown,
    warn,
    xarray_without_pint,
)
from granwave.vocabulary import quantities

_UNITS_NOTE = "; unit suffixes work"


def _help(text: str, unit: str, default: Any) -> str:
    out = text
    if unit not in ("", "1"):
        out += f" [{unit}{_UNITS_NOTE}]"
    if default not in (None, False, ()) and not isinstance(default, bool):
        d = list(default) if isinstance(default, tuple) else default
        out += f" (default {d})"
    return out


def _metavar(kind: str, unit: str) -> str:
    if kind == "material":
        return "MATERIAL"
    if kind == "int":
        return "N"
    if kind == "str":
        return "TEXT"
    return "VALUE" if unit in ("", "1") else "QUANTITY"


def _option_help(o) -> str:
    """The --help text of a quantity's option: its help, unit, default and choices."""
    h = _help(o.help, o.unit, o.default)
    return h + f" ({' | '.join(o.choices)})" if o.choices else h


def _model_params() -> list[inspect.Parameter]:
    params = []
    for o in (q for q in quantities() if q.group == "model"):
        flag, h = o.flag, _option_help(o)
        if o.kind == "bool":
            ann = Annotated[bool, typer.Option(flag, help=h)]
            default = False
        else:  # numbers are parsed (units, integers) and checked by granwave.config
            ann = Annotated[str | None, typer.Option(flag, help=h, metavar=_metavar(o.kind,
                                                                                    o.unit))]
            default = None
        params.append(inspect.Parameter(o.key, inspect.Parameter.KEYWORD_ONLY, default=default,
                                        annotation=ann))
    return params


def _run_params() -> list[inspect.Parameter]:
    params = []
    for o in (q for q in quantities() if q.group == "run"):
        flag, h = o.flag, _option_help(o)
        if o.kind == "sensors":
            ann = Annotated[list[int] | None, typer.Option(flag, help=h + "; repeatable",
                                                           metavar="BEAD")]
        elif o.kind == "bool":
            ann = Annotated[bool | None, typer.Option(f"{flag}/--no-{flag[2:]}", help=h + " (default "
                                                                                        f"{flag})")]
        elif o.kind == "gravity":
            ann = Annotated[str | None, typer.Option(flag, help=h)]
        else:
            ann = Annotated[str | None, typer.Option(
                flag, help=h, metavar="CHOICE" if o.choices else _metavar("float", o.unit))]
        params.append(inspect.Parameter(o.key, inspect.Parameter.KEYWORD_ONLY, default=None,
                                        annotation=ann))
        if o.key == "gravity":
            params.append(inspect.Parameter(
                "no_gravity", inspect.Parameter.KEYWORD_ONLY, default=False,
                annotation=Annotated[bool, typer.Option("--no-gravity", help="gravity = 0")]))
    return params


def collect_options(kwargs: dict) -> dict:
    """The run table of the given command-line options (those not given are left out)."""
    if kwargs.pop("no_gravity", False):
        if kwargs.get("gravity") is not None:
            raise ValueError("--gravity contradicts --no-gravity: give one")
        kwargs["gravity"] = 0.0
    out = {}
    for k, v in kwargs.items():
        if v is None or (k == "no_damping" and v is False) or (k == "sensor" and not v):
            continue
        out[k] = v
    return out


def _with_signature(fn, extra: list[inspect.Parameter], front: list[inspect.Parameter] = ()):
    params = [*front, *_model_params(), *_run_params(), *extra]
    fn.__signature__ = inspect.Signature(params, return_annotation=None)
    fn.__annotations__ = {p.name: p.annotation for p in params} | {"return": None}
    return fn


_MEDIUM_KINDS = ("wall", "rod", "layers")
#: the command-line keys of the RunOptions fields
_RUN_KEYS = tuple(q.key for q in quantities() if q.group == "run")


def _load(run_file: Path | None, given: dict) -> tuple[dict, dict]:
    """(run table, user materials) of a run file overridden by the command-line options."""
    from granwave.config import read_run_file

    if run_file is None:
        return given, {}
    table, materials = read_run_file(run_file)
    # a medium, an impact, a damping or a chain on the command line replaces the file's
    for trigger, group in (
            (_MEDIUM_KINDS, _MEDIUM_KINDS + ("length", "radius", "lumped_elements", "base",
                                            "wall_modulus")),
            (("velocity", "drop_height"), ("velocity", "drop_height")),
            (("no_damping",), ("chain_damping", "wall_damping")),
            (("chain_damping", "wall_damping"), ("no_damping",)),
            (("beads",), ("sensor",) if str(given.get("beads")) == "0" else ()),
            (("dt",), ("accuracy",)), (("accuracy",), ("dt",))):
        if any(k in given for k in trigger):
            for k in group:
                table.pop(k, None)
    return {**table, **given}, materials


def _metrics(ds) -> dict:
    from granwave.metrics.waves import summary

    recorded = list(ds.sensor.values) if "sensor" in ds.dims else []
    return summary(ds, all_sensors=len(recorded) > 1)


def simulate(**kwargs) -> None:
    """Simulate a striker impact on a granular chain resting on a linear elastic medium.

    Options override those of RUN_FILE (a TOML run file, the schema of a sweep's [base]; see
    --dump-config). Numbers are SI; a unit suffix is accepted (6.35mm, 1.5ms, 200GPa, 0.44m/s).
    """
    run_file = kwargs.pop("run_file")
    out, plot, as_json, dump, quiet, progress = (kwargs.pop(k) for k in (
        "out", "plot", "as_json", "dump_config", "quiet", "progress"))
    kwargs.pop("version")

    def go():
        from granwave.config import build_run, dump_run, large_radius_warning

        hide_dask()  # (the command line's own process only: ~0.4 s of imports by xarray, pint)
        if dump:
            given = [f for f, p in (("--out", out), ("--plot", plot), ("--json", as_json)) if p]
            if given:
                raise InputError(f"{' and '.join(given)} with --dump-config: it prints the run "
                                 "file and runs nothing; drop one")
        check_distinct({"--out": out, "--plot": plot}, {"the run file": run_file})
        options, materials = _load(run_file, collect_options(kwargs))
        run = build_run(options, materials)
        if dump:
            typer.echo(dump_run(options, materials), nl=False)
            return
        for path, name, suffixes in ((out, "--out", NETCDF_SUFFIXES),
                                     (plot, "--plot", PLOT_SUFFIXES)):
            if path is not None:
                check_output(path, name, suffixes=suffixes)
        warning = large_radius_warning(run)
        if warning:
            warn(warning)
        compiling = not quiet and _announce_compile(run)
        xarray_without_pint()  # (the command line's own process only: ~0.1 s)
        from granwave.solver.simulate import simulate as run_simulation

        ds = run_simulation(run, progress=progress)  # (a long run shows its estimate and elapsed time)
        if compiling:
            typer.echo(f"kernels compiled in {ds.attrs['compile_time_s']:.0f} s (loaded from the "
                       "disk cache from now on)", err=True)
        if out is not None:  # (written first: a run whose waves cannot be found is kept)
            from granwave.results import save

            save(ds, out)
        try:
            metrics = _metrics(ds)
        except ValueError as e:
            raise ValueError(f"{e} ({out} was written)" if out is not None else str(e)) from None
        if plot is not None:
            from granwave.plotting import plot_run

            plot_run(ds, plot)
        if as_json:  # (every contact's yield check: granwave.model.yielding)
            from granwave.model.yielding import yield_report

            report = yield_report(ds.attrs)
            if report is not None:
                metrics["yield"] = report
        echo_mapping(metrics, as_json)
        if not as_json:
            for path in (out, plot):
                if path is not None:
                    typer.echo(f"wrote {path}")
        skip_teardown()  # (everything is written; the command line's own process only: ~0.25 s)

    run_guarded(go, quiet=quiet)


def _announce_compile(run) -> bool:
    """Say so (on stderr) when the kernels are compiled now rather than loaded from the cache."""
    from granwave.solver.methods import kernels_cached

    if kernels_cached():
        return False
    typer.echo("compiling kernels (once per machine, ~20 s each; `granwave warmup` does it "
               "ahead) ...", err=True)
    return True


_with_signature(simulate, [
    inspect.Parameter("out", inspect.Parameter.KEYWORD_ONLY, default=None, annotation=Annotated[
        Path | None, typer.Option(help="write the result to netCDF")]),
    inspect.Parameter("plot", inspect.Parameter.KEYWORD_ONLY, default=None, annotation=Annotated[
        Path | None, typer.Option(help="write the standard figure (PNG/PDF)")]),
    inspect.Parameter("as_json", inspect.Parameter.KEYWORD_ONLY, default=False,
                      annotation=Annotated[bool, typer.Option(
                          "--json", help="print the metrics as JSON (SI units)")]),
    inspect.Parameter("dump_config", inspect.Parameter.KEYWORD_ONLY, default=False,
                      annotation=Annotated[bool, typer.Option(
                          "--dump-config", help="print the complete run file (TOML) of this run "
                                                "and exit; feed it back as RUN_FILE")]),
    inspect.Parameter("quiet", inspect.Parameter.KEYWORD_ONLY, default=False,
                      annotation=Annotated[bool, typer.Option(
                          "--quiet", "-q", help=QUIET_HELP + "; no note that the kernels compile")]),
    inspect.Parameter("version", inspect.Parameter.KEYWORD_ONLY, default=False,
                      annotation=Annotated[bool, typer.Option(
                          "--version", callback=print_version, is_eager=True, expose_value=True,
                          help="print granwave's version and exit")]),
    inspect.Parameter("progress", inspect.Parameter.KEYWORD_ONLY, default=True,
                      annotation=Annotated[bool, typer.Option(
                          "--progress/--no-progress", help="for a run estimated longer than a few "
                          "seconds, show the estimate (time, memory) and the elapsed time on stderr")]),
], [inspect.Parameter("run_file", inspect.Parameter.POSITIONAL_OR_KEYWORD, default=None,
                      annotation=Annotated[Path | None, typer.Argument(
                          help="run file (TOML): options at the top level or in [base], "
                               "[materials.NAME] tables", show_default=False)])])


def theory(**kwargs) -> None:
    """Closed-form estimates (Sec IV of the paper, Eqs 2 and 7-14) for a configuration.

    Same model options as `granwave simulate`. Prints the stiffnesses, the critical modulus, the
    contact and transit times, the PSW (Eq. 10 or 12) and SSW (Eq. 14) times of flight and the
    characteristic rod length.
    """
    as_json, quiet = kwargs.pop("as_json"), kwargs.pop("quiet")
    run_file = kwargs.pop("run_file")

    def go():
        from granwave.analysis.theory import predict
        from granwave.config import build_run

        given = collect_options(kwargs)
        options, materials = _load(run_file, given)
        run = build_run(options, materials)
        sensors = run.options.sensors
        if not run.chain.n_beads or not sensors:
            raise ValueError("theory needs a chain of at least one bead and a sensor (--beads, "
                             "--sensor)")
        if sensors[0] > run.chain.n_beads:
            raise ValueError(f"--sensor {sensors[0]} out of range: the chain has beads "
                             f"1..{run.chain.n_beads}")
        # (gravity and the precompression load the contacts: the onset of plasticity uses them)
        ignored = [k for k in given if k in _RUN_KEYS and k not in ("sensor", "gravity", "precompression")]
        if ignored:
            warn(f"theory's closed forms do not depend on {', '.join(ignored)} (ignored)")
        if len(sensors) > 1:
            warn(f"theory uses the first sensor, bead {sensors[0]}")
        pred = predict(run.chain, run.medium, run.striker, sensor=sensors[0], gravity=run.options.gravity,
                       precompression=run.options.precompression)
        echo_mapping(dict(pred), as_json)

    run_guarded(go, quiet=quiet)


_with_signature(theory, [
    inspect.Parameter("as_json", inspect.Parameter.KEYWORD_ONLY, default=False,
                      annotation=Annotated[bool, typer.Option(
                          "--json", help="print the predictions as JSON (SI)")]),
    inspect.Parameter("quiet", inspect.Parameter.KEYWORD_ONLY, default=False,
                      annotation=Annotated[bool, typer.Option("--quiet", "-q", help="no warnings on stderr")]),
], [inspect.Parameter("run_file", inspect.Parameter.POSITIONAL_OR_KEYWORD, default=None,
                      annotation=Annotated[Path | None, typer.Argument(
                          help="run file (TOML), as for simulate", show_default=False)])])


def materials(
    file: Annotated[Path | None, typer.Option(
        help="also list the [materials.NAME] tables of this run / sweep file")] = None,
    as_json: Annotated[bool, typer.Option("--json")] = False,
) -> None:
    """List the built-in materials (Table 1 and Table 2 of the paper) and a file's own."""
    import json

    def go():
        from granwave.config import read_toml, user_materials
        from granwave.model.materials import builtin_aliases, builtin_materials

        rows = builtin_materials()
        builtin = {id(m) for m in rows}
        if file is not None:
            rows = rows + list(user_materials(read_toml(file, "file").get("materials")).values())
        if as_json:
            typer.echo(json.dumps([{
                "name": m.name, "aliases": builtin_aliases(m.name) if id(m) in builtin else [],
                "density_kg_per_m3": m.density,
                "youngs_modulus_pa": m.youngs_modulus, "poisson_ratio": m.poisson_ratio,
                "restitution": m.restitution, "wall_damping_kg_per_s": m.wall_damping,
                "yield_strength_pa": m.yield_strength, "source": m.source} for m in rows]))
            return
        head = (f"{'name':15s} {'rho [kg/m3]':>11s} {'E [GPa]':>8s} {'nu':>5s} {'e':>6s} "
                f"{'gamma_w [kg/s]':>14s} {'Y [MPa]':>8s}  description (other names)")
        typer.echo(head)
        typer.echo("-" * len(head))
        for m in rows:
            e = "" if m.restitution is None else f"{m.restitution:.3f}"
            g = "" if m.wall_damping is None else f"{m.wall_damping:.3f}"
            y = "" if m.yield_strength is None else f"{m.yield_strength / 1e6:.0f}"
            aliases = builtin_aliases(m.name) if id(m) in builtin else []
            also = f" (also: {', '.join(aliases)})" if aliases else ""
            typer.echo(f"{m.name:15s} {m.density:11.0f} {m.youngs_modulus / 1e9:8.2f} "
                       f"{m.poisson_ratio:5.2f} {e:>6s} {g:>14s} {y:>8s}  {m.long_name or m.source}{also}")
        typer.echo("names are case-insensitive; Y: the yield strength of the plasticity check "
                   "(p0 = 1.6 Y; sources: --json)")

    run_guarded(go)


def warmup() -> None:
    """Compile the kernels now (once per machine; later runs load them from the disk cache)."""

    def go():
        from tqdm.auto import tqdm

        from granwave.solver.batch import warm_up as warm_batch
        from granwave.solver.methods import METHODS

        steps = [(f"{name} kernel", m.warm_up) for name, m in METHODS.items()]
        steps.append(("batch kernels (sweeps)", warm_batch))
        total = 0.0
        import time

        for label, step in tqdm(steps, desc="compiling", unit="kernel"):
            t0 = time.perf_counter()
            step()
            total += time.perf_counter() - t0
            tqdm.write(f"{label}: {time.perf_counter() - t0:.1f} s")
        typer.echo(f"kernels ready ({total:.1f} s)")

    run_guarded(go)


def examples(
    path: Annotated[str | None, typer.Option(help="print the path of this example only")] = None,
    copy: Annotated[Path | None, typer.Option(help="copy the examples into this folder")] = None,
) -> None:
    """The example files shipped with granwave (usable from any directory)."""

    def go():
        from granwave.core.examples import EXAMPLES, copy_examples, example_path

        if path is not None:
            typer.echo(str(example_path(path)))
            return
        if copy is not None:
            for p in copy_examples(copy):
                typer.echo(f"wrote {p}")
            return
        for name, what in EXAMPLES.items():
            typer.echo(f"{name:20s} {what}\n{'':20s} {example_path(name)}")

    run_guarded(go)


def register(app: typer.Typer) -> None:
    app.command("simulate")(simulate)
    app.command("examples")(examples)
    app.command("theory")(theory)
    app.command("materials")(materials)
    app.command("warmup")(warmup)


__all__ = ["collect_options", "fail", "register"]
