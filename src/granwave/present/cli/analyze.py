"""``granwave analyze``: measured strikes in, wave features with their uncertainties out."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from granwave.core.errors import InputError, as_flags
from granwave.core.files import PLOT_SUFFIXES
from granwave.present.cli._common import (
    QUIET_HELP,
    check_distinct,
    check_output,
    echo_mapping,
    run_guarded,
    unit_of,
)


def analyze(
    traces: Annotated[list[str], typer.Argument(
        help="traces: CSV/TXT, .npz, netCDF or TDMS files (or a glob), one strike per column or "
             "file", show_default=False)],
    time_unit: Annotated[str | None, typer.Option(
        help="unit of the time column (s, ms, us, ns; default: from the header or the sampling)")]
    = None,
    channel: Annotated[str | None, typer.Option(help="TDMS Group/Channel, npz array or netCDF "
                                                      "variable to read")] = None,
    units: Annotated[str | None, typer.Option(
        help="unit of the recorded values: N (kN, mN) or V (mV, uV) (default: a '# units: N' line of "
             "the file, its column headers or metadata, else volts)", metavar="UNIT")] = None,
    sensitivity: Annotated[str | None, typer.Option(
        help="sensor sensitivity for volt records, e.g. 22.5mV/N (default: stay in volts; the "
             "features are relative)")] = None,
    low_pass: Annotated[str | None, typer.Option(
        help="zero-phase low-pass cut-off before detection, e.g. 200kHz")] = None,
    split_level: Annotated[float | None, typer.Option(
        help="cut one long record into strikes where it crosses this level (with --hold-off)")]
    = None,
    hold_off: Annotated[str | None, typer.Option(
        help="dead time after a trigger when splitting (with --split-level; default 5ms)")] = None,
    k_sigma: Annotated[float, typer.Option(
        help="noise floor: a reflected peak stands this many noise sigmas out")] = 5.0,
    sensor_kind: Annotated[str, typer.Option(
        help="what the traces measure: force | velocity | acceleration | base-force (velocity "
             "and acceleration: reflected waves are negative pulses; see granwave.results.sensors); "
             "--compare's simulation is analysed as the same kind", metavar="CHOICE")] = "force",
    as_json: Annotated[bool, typer.Option("--json", help="print the features as JSON (SI)")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help=QUIET_HELP)] = False,
    plot: Annotated[Path | None, typer.Option(help="overlay the strikes with their peaks")] = None,
    compare: Annotated[Path | None, typer.Option(
        help="a granwave result (netCDF) or a run file (TOML, the simulate options: it is run) to "
             "overlay on the plot, aligned on the incident peak, and whose features are printed beside "
             "the measured ones")] = None,
) -> None:
    """Detect the incident wave, PSW and SSW in measured strikes, with per-strike uncertainties.

    Each strike's baseline (pre-trigger mean) is removed and its noise sigma measured there; a
    reflected peak must stand K_SIGMA sigma out of the noise and 5 % of the incident peak. A strike
    without an incident wave or a PSW is listed under "rejected" with the reason.
    """

    def go():
        from granwave import signals
        from granwave.analysis.features import analyze_traces
        from granwave.core.units import format_quantity
        from granwave.results.sensors import check_kind

        check_kind(sensor_kind, "--sensor-kind")
        if hold_off is not None and split_level is None:
            raise InputError("--hold-off is used only with --split-level (cutting one long record "
                             "into strikes): give --split-level, or drop --hold-off")
        check_distinct({"--plot": plot}, {"--compare": compare, **{f"the trace file {p}": p for p in traces}})
        if plot is not None:
            check_output(plot, "--plot", suffixes=PLOT_SUFFIXES)
        flags = {"cutoff": "--low-pass", "hold_off": "--hold-off", "level": "--split-level",
                 "time_unit": "--time-unit", "sensitivity": "--sensitivity", "channel": "--channel",
                 "units": "--units"}
        with as_flags(flags):
            ds = signals.read_traces(traces, time_unit=time_unit, channel=channel,
                                     sensitivity=sensitivity, units=units)
            reading = _reading(ds)
            if split_level is not None:
                ds = signals.split_strikes(ds, level=split_level, hold_off=hold_off or "5ms")
            if low_pass is not None:
                ds = signals.low_pass(ds, low_pass)
        sim = None if compare is None else _comparison(compare)
        result = analyze_traces(ds, k_sigma=k_sigma, sensor_kind=sensor_kind)
        if sim is not None:
            result["simulation"] = _simulated_features(sim, sensor_kind)
        if plot is not None:
            from granwave.plotting import plot_strikes

            try:  # (the strikes drawn as analysed: their baselines removed)
                shown = signals.remove_baseline(ds)
            except ValueError:  # a strike without a pre-trigger (rejected): the others' view
                shown = ds - ds.isel(time=slice(0, max(ds.sizes["time"] // 20, 1))).median("time")
            plot_strikes(shown, result, plot, compare=sim)
        if as_json:
            echo_mapping({**result, "read": reading}, True)
        else:
            typer.echo(f"read {reading['source']} ({reading['format']}, {ds.sizes['strike']} strike(s), "
                       f"sampled every {format_quantity(reading['dt_s'], 's')}, values in {reading['units']}):")
            for note in reading["notes"]:
                typer.echo(f"  {_in_flags(note)}")
            value_unit = ds.attrs.get("units", "N")

            def shown(k, v):  # (a value with its unit; a peak in the unit of the record)
                if v is None or isinstance(v, bool) or not isinstance(v, (int, float)):
                    return v
                unit = value_unit if unit_of(k) == "N" else unit_of(k)
                return format_quantity(float(v), unit) if unit != "1" else f"{v:.4g}"

            echo_mapping({"n_strikes": result["n_strikes"], "rejected": len(result["rejected"]),
                          **{f"mean {k}": shown(k, v) for k, v in result["mean"].items()},
                          **{f"sem {k}": shown(k, v) for k, v in result["sem"].items()},
                          **{f"simulated {k}": shown(k, v) for k, v in result.get("simulation", {}).items()}},
                         False)
            for r in result["rejected"]:
                typer.echo(f"rejected strike {r['strike']}: {r['reason']}", err=True)
            if plot is not None:
                typer.echo(f"wrote {plot}")

    run_guarded(go, quiet=quiet)


#: the reader's words for its arguments -> this command's flags
_FLAG_WORDS = (("(units=)", "(--units)"), ("units='N'", "--units N"), ("(time_unit=)", "(--time-unit)"),
               ("time_unit=", "--time-unit"), ("sensitivity=", "--sensitivity"), ("channel=", "--channel"))


def _in_flags(note: str) -> str:
    """A note of the reader in the command line's words (``--units N``, not ``units='N'``)."""
    for api, flag in _FLAG_WORDS:
        note = note.replace(api, flag)
    return note


def _reading(ds) -> dict:
    """How the traces were read: the reader's attributes and ``notes`` (delimiter, header, time and
    value units, which array or channel)."""
    a = ds.attrs
    notes = a.get("notes", [])
    return {"source": a.get("source", ""), "format": a.get("format", ""), "dt_s": float(a["dt_s"]),
            "units": a.get("units", ""), "time_unit": a.get("time_unit", ""),
            "notes": [notes] if isinstance(notes, str) else list(notes)}


def _comparison(path: Path):
    """The simulation to compare with: a result file, or a run file simulated now."""
    if not path.is_file():
        raise InputError(f"--compare: {str(path)!r} not found")
    if path.suffix.lower() == ".toml":
        from dataclasses import replace

        from granwave import simulate
        from granwave.config import build_run, read_run_file

        table, materials = read_run_file(path)
        run = build_run(table, materials)
        options = replace(run.options, record="sensors") if run.options.record == "all" else run.options
        return simulate(run.chain, run.medium, run.striker, options)
    from granwave.results import open_result

    return open_result(path)


def _simulated_features(ds, sensor_kind: str = "force") -> dict:
    """The simulation's features as a baseline-corrected (AC-coupled) sensor of ``sensor_kind``
    measures them."""
    from granwave.metrics import dynamic_ratio
    from granwave.metrics.waves import summary

    m = summary(ds, sensor_kind=sensor_kind)
    return {"psw_tof_s": m.get("psw_tof_s"), "psw_ratio": dynamic_ratio(m, "psw"),
            "ssw_tof_s": m.get("ssw_tof_s"), "ssw_ratio": dynamic_ratio(m, "ssw")}


def register(app: typer.Typer) -> None:
    app.command("analyze")(analyze)


__all__ = ["register"]
