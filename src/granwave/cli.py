"""Command line: a thin shell over the public API (``granwave --help``)."""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path
from typing import Annotated

import typer

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="granwave: highly nonlinear solitary waves in granular chains meeting linear elastic media.",
    pretty_exceptions_enable=False,
)

USER_ERRORS = (ValueError, KeyError, TypeError)


def _fail(message: str, code: int = 2) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def _warn_line(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"warning: {message}", file=sys.stderr)


def run_guarded(fn):
    """Run ``fn()``; user errors and failed simulations become one line on stderr."""
    from granwave.solver.simulate import SimulationError

    warnings.showwarning = _warn_line
    try:
        return fn()
    except SimulationError as e:
        _fail(str(e), 3)
    except KeyError as e:  # str() of a KeyError quotes its message
        _fail(str(e.args[0]) if e.args else str(e), 2)
    except USER_ERRORS as e:
        _fail(str(e), 2)


Q = Annotated[str | None, typer.Option()]  # a quantity: SI float, unit suffix allowed


@app.command()
def simulate(
    wall: Annotated[str | None, typer.Option(help="semi-infinite wall of MATERIAL")] = None,
    rod: Annotated[str | None, typer.Option(help="finite rod of MATERIAL on a fixed base")] = None,
    length: Annotated[str | None, typer.Option(help="rod length [m]")] = None,
    radius: Annotated[str, typer.Option(help="rod / layer radius [m]")] = "9.525e-3",
    layers: Annotated[str | None, typer.Option(
        help='bonded layers, top first: "steel_440c:6.35e-3,ptfe:25.4e-3"')] = None,
    lumped_elements: Annotated[int | None, typer.Option(
        help="solve the rod/layers as lumped masses with this many elements per layer")] = None,
    base: Annotated[str, typer.Option(help="base of a rod/stack: fixed | absorbing")] = "fixed",
    wall_modulus: Annotated[str | None, typer.Option(
        help="override E of the wall or top layer [Pa]")] = None,
    beads: Annotated[int, typer.Option(help="number of beads")] = 20,
    bead_material: Annotated[str, typer.Option()] = "steel_440c",
    bead_radius: Annotated[str, typer.Option(help="[m]")] = "4.76e-3",
    drop_height: Annotated[str | None, typer.Option(help="striker drop height [m] (1 cm)")] = None,
    velocity: Annotated[str | None, typer.Option(help="striker impact velocity [m/s]")] = None,
    sensor: Annotated[list[int] | None, typer.Option(
        help="instrumented bead, 1-based from the struck end (repeatable)")] = None,
    t_end: Annotated[str, typer.Option(help="simulated time [s]")] = "1.5e-3",
    dt: Annotated[str | None, typer.Option(help="time step [s] (default: automatic)")] = None,
    accuracy: Annotated[float, typer.Option(help="target accuracy of the automatic step")] = 1e-4,
    method: Annotated[str, typer.Option(
        help="integrator: verlet (any medium) | rk4 (4th order; a wall only, faster)")] = "verlet",
    output_interval: Annotated[str | None, typer.Option(help="sampling interval [s]")] = None,
    chain_damping: Annotated[float, typer.Option(help="gamma_c [kg/s]")] = 4.582,
    wall_damping: Annotated[float | None, typer.Option(
        help="gamma_w [kg/s] (default: Table 2 value of the touched material)")] = None,
    no_damping: Annotated[bool, typer.Option("--no-damping", help="gamma_c = gamma_w = 0")] = False,
    gravity: Annotated[bool, typer.Option("--gravity/--no-gravity")] = True,
    initial: Annotated[str, typer.Option(help="static | touching")] = "static",
    precompression: Annotated[str, typer.Option(help="static force on bead 1 [N]")] = "0",
    clip: Annotated[bool, typer.Option(
        "--clip/--no-clip", help="dashpot never pulls (default) / literal Eq. (1)")] = True,
    out: Annotated[Path | None, typer.Option(help="write the result to netCDF")] = None,
    plot: Annotated[Path | None, typer.Option(help="write the standard figure (PNG/PDF)")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the metrics as JSON")] = False,
) -> None:
    """Simulate a striker impact on a granular chain resting on a linear elastic medium."""
    options = {
        "wall": wall, "rod": rod, "length": length, "radius": radius, "layers": layers,
        "lumped_elements": lumped_elements, "base": base, "wall_modulus": wall_modulus,
        "beads": beads, "bead_material": bead_material, "bead_radius": bead_radius,
        "drop_height": drop_height, "velocity": velocity, "sensor": sensor or [7],
        "t_end": t_end, "dt": dt, "accuracy": accuracy, "method": method,
        "output_interval": output_interval,
        "chain_damping": chain_damping, "wall_damping": wall_damping, "no_damping": no_damping,
        "gravity": gravity, "initial": initial, "precompression": precompression, "clip": clip,
    }

    def go():
        from granwave.analysis import summary
        from granwave.config import build_run
        from granwave.results import save
        from granwave.solver.simulate import simulate as _simulate

        run = build_run(options)
        ds = _simulate(run.chain, run.medium, striker=run.striker, **run.kwargs)
        if run.kwargs["sensors"]:
            metrics = summary(ds)
        else:  # the single-ball test (0 beads): rebound of the striker
            from granwave.analysis import max_wall_penetration, wall_contact_time

            v = ds.velocity.sel(bead=0).values
            metrics = {"restitution": float(-v[-1] / v[0]),
                       "wall_contact_time_s": wall_contact_time(ds),
                       "max_wall_penetration_m": max_wall_penetration(ds),
                       "energy_balance_error": float(ds.attrs["energy_balance_error"]),
                       "dt_s": float(ds.attrs["dt_s"]), "steps": int(ds.attrs["steps"]),
                       "wall_time_s": float(ds.attrs["wall_time_s"])}
        if out is not None:
            save(ds, out)
        if plot is not None:
            from granwave.plotting import plot_run

            plot_run(ds, plot)
        if as_json:
            typer.echo(json.dumps(metrics))
        else:
            for k, v in metrics.items():
                typer.echo(f"{k:28s} {v}")
            if out is not None:
                typer.echo(f"wrote {out}")
            if plot is not None:
                typer.echo(f"wrote {plot}")

    run_guarded(go)


@app.command()
def materials(as_json: Annotated[bool, typer.Option("--json")] = False) -> None:
    """List the built-in materials (Table 1 and Table 2 of the paper)."""
    from granwave.materials import builtin_materials

    rows = builtin_materials()
    if as_json:
        typer.echo(json.dumps([{
            "name": m.name, "density_kg_per_m3": m.density, "youngs_modulus_pa": m.youngs_modulus,
            "poisson_ratio": m.poisson_ratio, "restitution": m.restitution,
            "wall_damping_kg_per_s": m.wall_damping, "source": m.source} for m in rows]))
        return
    head = f"{'name':15s} {'rho [kg/m3]':>11s} {'E [GPa]':>8s} {'nu':>5s} {'e':>6s} " \
           f"{'gamma_w [kg/s]':>14s}  description"
    typer.echo(head)
    typer.echo("-" * len(head))
    for m in rows:
        typer.echo(f"{m.name:15s} {m.density:11.0f} {m.youngs_modulus / 1e9:8.2f} "
                   f"{m.poisson_ratio:5.2f} {m.restitution or float('nan'):6.3f} "
                   f"{m.wall_damping or float('nan'):14.3f}  {m.long_name}")


def _register_commands() -> None:
    """Add the commands that live in their own modules (sweeps, paper reproduction)."""
    from granwave import cli_reproduce, cli_sweep

    cli_sweep.register(app)
    cli_reproduce.register(app)


_register_commands()


def main() -> None:
    app()


if __name__ == "__main__":
    main()
