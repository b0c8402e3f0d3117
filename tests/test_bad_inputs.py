"""A corpus of bad inputs, as a new user types them: each must give one clear line, never a traceback.

Every case asserts the exit code (2: bad input), that stderr is one line starting with ``error:``,
that it names the option (or file key) and says what to change, and that nothing was printed as
a result. The cases are those found by trying granwave as a new user would (the front-door issue),
grouped as there: tracebacks, units, silent garbage, ignored or contradictory options, unclear
messages, and the Python API.
"""

from __future__ import annotations

import os
import re

import numpy as np
import pytest
from typer.testing import CliRunner

import granwave as gw
from granwave.analysis.features import analyze_traces
from granwave.model.media.base import resolve_contact_damping
from granwave.present.cli import app

runner = CliRunner()


def _one_line_error(args, *, contains, code=2, cwd=None, warnings=0):
    old = os.getcwd()
    if cwd is not None:
        os.chdir(cwd)
    try:
        res = runner.invoke(app, args)
    finally:
        os.chdir(old)
    assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
    # (the onset-of-plasticity warning of a run is physics, not about the input: not counted)
    lines = [ln for ln in res.stderr.strip().splitlines() if "the yield onset" not in ln]
    assert res.exit_code == code, (res.exit_code, res.stderr, res.stdout)
    assert len(lines) == 1 + warnings, res.stderr
    assert all(w.startswith("warning: ") for w in lines[:warnings])
    lines = lines[warnings:]
    assert lines[0].startswith("error: "), lines[0]
    assert "Traceback" not in res.stderr and "np." not in lines[0]
    for text in [contains] if isinstance(contains, str) else contains:
        assert re.search(text, lines[0]), (text, lines[0])
    assert res.stdout.strip() == ""
    return lines[0]


SIMULATE_CASES = {
    # tracebacks before
    "out is a directory": (["--out", "{tmp}"], [r"--out .* is a directory", "file name"]),
    "out under a missing folder": (["--out", "{tmp}/no/such/run.nc"], [r"does not exist"]),
    "plot under a missing folder": (["--plot", "{tmp}/no/f.png"], [r"--plot", "does not exist"]),
    "beads 200000 (memory)": (["--beads", "200000", "--record", "all"], [r"GiB", "output_interval|fewer beads"]),
    "output interval 1e-10 (memory)": (["--output-interval", "1e-10"], [r"GiB", "output_interval"]),
    # units
    "t_end in mm": (["--t-end", "1.5mm"], [r"t_end: '1.5mm' is a length \[m\], expected a time"]),
    "modulus in mm": (["--wall-modulus", "200mm"], [r"wall_modulus: .* length .* pressure \[Pa\]"]),
    "MS is not ms": (["--t-end", "1.5MS"], [r"t_end", "case-sensitive"]),
    "unknown unit": (["--velocity", "3furlongs"], [r"velocity"]),
    "velocity in seconds": (["--velocity", "2s"], [r"velocity: '2s' is a time"]),
    "not a number": (["--bead-radius", "abc"], [r"bead_radius: cannot read 'abc'"]),
    # silent garbage before
    "radius in mm given as m": (["--bead-radius", "4.76"], [r"no solitary wave"], 1),
    "record too short": (["--t-end", "1e-6"], [r"no solitary wave", "lengthen t_end"]),
    "impact too slow": (["--velocity", "1e-9"], [r"no solitary wave", "impact velocity"]),
    # ignored or contradictory options
    "radius with a wall": (["--radius", "5mm"], [r"radius: only for a rod or layers"]),
    "no damping and chain damping": (["--no-damping", "--chain-damping", "10"],
                                     [r"no_damping contradicts chain_damping"]),
    "no damping and wall damping": (["--no-damping", "--wall-damping", "10"],
                                    [r"no_damping contradicts wall_damping"]),
    "gravity and no gravity": (["--gravity", "9.81", "--no-gravity"], [r"--gravity contradicts"]),
    "two media": (["--wall", "ptfe", "--rod", "steel_440c"], [r"only one medium"]),
    "length with layers": (["--layers", "ptfe:1cm", "--length", "1cm"], [r"layers carry"]),
    "rod without length": (["--rod", "steel_440c"], [r"--length is required"]),
    # unclear before
    "output interval longer than the record": (["--output-interval", "1"],
                                                [r"output_interval = 1 s .* fewer than 3 samples"]),
    "sensor twice": (["--sensor", "7", "--sensor", "7"], [r"sensors: bead 7 given more than once"]),
    "sensor out of range": (["--sensor", "21"], [r"sensor 21 out of range.* 1..20"]),
    "sensor 0": (["--sensor", "0"], [r"sensor must be an integer >= 1"]),
    "negative damping": (["--chain-damping", "-4.582"], [r"chain_damping must be >= 0",
                                                         "sign convention"]),
    "negative wall damping": (["--wall-damping", "-16"], [r"wall_damping must be >= 0"]),
    "beads not an integer": (["--beads", "2.5"], [r"beads must be an integer >= 0"]),
    "beads negative": (["--beads", "-1"], [r"beads must be an integer >= 0"]),
    "unknown material": (["--wall", "ptfee"], [r"unknown material 'ptfee' \(did you mean ptfe\?\)"]),
    "unknown method": (["--method", "euler"], [r"method must be one of auto, verlet, rk4"]),
    "bad initial": (["--initial", "settled"], [r"initial must be one of static, touching"]),
    "accuracy too loose": (["--accuracy", "0.5"], [r"accuracy must be <= 0.1"]),
    "layer without length": (["--layers", "steel_440c:6.35mm,ptfe"], [r"layers\[1\]: expected"]),
    "negative t_end": (["--t-end", "-1"], [r"t_end must be > 0"]),
    "zero velocity": (["--velocity", "0"], [r"velocity must be > 0 m/s"]),
    "bad base": (["--rod", "ptfe", "--length", "1cm", "--base", "floating"],
                 [r"base must be one of fixed, absorbing"]),
    "missing run file": (["{tmp}/none.toml"], [r"run file .* not found"]),
    "run file is a directory": (["{tmp}"], [r"is a directory"]),
}


@pytest.mark.parametrize("case", sorted(SIMULATE_CASES))
def test_simulate_bad_input_is_one_clear_line(case, tmp_path):
    args, contains, *warn = SIMULATE_CASES[case]
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    _one_line_error(["simulate", *args], contains=contains, warnings=warn[0] if warn else 0)


def test_unwritable_output_is_refused_before_the_run(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):  # root writes anywhere: nothing to refuse
            pytest.skip("running as a user who may write into a read-only folder")
        _one_line_error(["simulate", "--out", str(locked / "r.nc")], contains=["no permission"])
    finally:
        locked.chmod(0o700)


RUN_FILE_CASES = {
    "unknown key": ('wal = "ptfe"\n', [r"unknown option\(s\) wal \(did you mean wall\?\)"]),
    "not TOML": ("wall = \n", [r"not valid TOML"]),
    "unit of the wrong dimension": ('t_end = "2 m"\n', [r"t_end: '2 m' is a length"]),
    "material without modulus": ('wall = "mine"\n[materials.mine]\ndensity = 1000\n'
                                 'poisson_ratio = 0.3\n', [r"materials.mine: missing youngs_modulus"]),
    "restitution without its speed": ('wall = "mine"\n[materials.mine]\ndensity = 1000\n'
                                      'youngs_modulus = "3GPa"\npoisson_ratio = 0.3\n'
                                      'restitution = 0.6\n', [r"restitution_speed"]),
    "material unknown key": ('[materials.mine]\ndensity = 1000\nyoungs_modulus = 3e9\n'
                             'poisson_ratio = 0.3\ncolour = "red"\n', [r"unknown key\(s\) colour"]),
    "options in base and at the top": ('wall = "ptfe"\n[base]\nbeads = 10\n', [r"not both"]),
}


@pytest.mark.parametrize("case", sorted(RUN_FILE_CASES))
def test_bad_run_file_is_one_clear_line(case, tmp_path):
    text, contains = RUN_FILE_CASES[case]
    f = tmp_path / "run.toml"
    f.write_text(text)
    _one_line_error(["simulate", str(f)], contains=contains)


SWEEP_CASES = {
    "range with step 0": ('"chain.beads" = { range = [10, 20, 0] }', [r'axes\."chain\.beads"\.range\[2\]']),
    "huge linspace count": ('"striker.velocity" = { linspace = [0.1, 1, 100000000] }',
                           [r"linspace\[2\]: 100,000,000 points"]),
    "float count": ('"striker.velocity" = { linspace = [0.1, 1, 1e9] }',
                    [r"number of points must be an integer"]),
    "unit of the wrong dimension": ('"striker.velocity" = ["1mm"]', [r"is a length"]),
    "quotes kept in messages": ('"medium.material" = ["ptfee"]', [r"unknown material 'ptfee'"]),
}


@pytest.mark.parametrize("case", sorted(SWEEP_CASES))
def test_bad_sweep_file_is_one_clear_line(case, tmp_path):
    axis, contains = SWEEP_CASES[case]
    f = tmp_path / "s.toml"
    f.write_text(f'[base]\nt_end = 2e-4\n[axes]\n{axis}\n')
    _one_line_error(["sweep", str(f), "--out", str(tmp_path / "s.zarr"), "--no-progress"],
                    contains=contains)


def test_sweep_file_that_is_a_directory(tmp_path):
    _one_line_error(["sweep", str(tmp_path), "--out", str(tmp_path / "s.zarr")],
                    contains=[r"is a directory"])


@pytest.mark.parametrize(("args", "contains"), [
    (["--workers", "0"], r"--workers must be an integer >= 1"),
    (["--workers", "-1"], r"--workers must be an integer >= 1"),
    (["--batch-size", "0"], r"--batch-size must be an integer >= 1"),
])
def test_sweep_counts_must_be_positive(args, contains, tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[base]\nt_end = 2e-4\n[axes]\n"striker.velocity" = [0.3]\n')
    _one_line_error(["sweep", str(f), "--out", str(tmp_path / "s.zarr"), *args],
                    contains=contains)


def test_reproduce_out_under_a_file(tmp_path):
    (tmp_path / "file").write_text("")
    _one_line_error(["reproduce", "fig3", "--quick", "--out", str(tmp_path / "file" / "x")],
                    contains=[r"--out .* is a file, not a folder"])


def test_calibrate_chain_damping_on_a_binary_file(tmp_path):
    f = tmp_path / "data.bin"
    f.write_bytes(bytes(range(256)) * 4)
    _one_line_error(["calibrate", "chain-damping", str(f)], contains=[r"expected a CSV"])


# ------------------------------------------------------------------------------------------------
# the Python API: granwave's own errors, naming the argument


API_CASES = {
    "a material name as the chain": (lambda: gw.simulate("steel"), r"chain must be a granwave.Chain"),
    "a number as the striker": (lambda: gw.simulate(striker=0.44), r"striker must be a granwave.Striker"),
    "swapped arguments": (lambda: gw.simulate(gw.Wall("ptfe"), gw.Chain.uniform()),
                          r"chain must be a granwave.Chain, got Wall \(arguments swapped"),
    "a name as the medium": (lambda: gw.simulate(medium="ptfe"), r"medium must be a Wall.*granwave.Wall"),
    "one layer for a stack": (lambda: gw.LayeredStack(gw.Layer("ptfe", 0.01, 0.01)),
                              r"LayeredStack.layers must be a sequence of Layer"),
    "t_end with a length unit": (lambda: gw.simulate(t_end="1.5mm"), r"t_end: '1.5mm' is a length"),
    "repeated sensors": (lambda: gw.simulate(sensors=(7, 7)), r"sensors: bead 7 given more than once"),
    "NumPy sensor out of range": (lambda: gw.simulate(sensors=(np.int64(7), np.int64(99))),
                                  r"^sensor 99 out of range"),
    "unknown option": (lambda: gw.simulate(t_ned=1e-3), r"unknown run option\(s\) t_ned"),
    "detect waves without sensors": (
        lambda: gw.analysis.detect_waves(gw.simulate(t_end=1e-4, sensors=(), record="all")), r"has no sensor"),
    "unknown material": (lambda: gw.get_material("unobtainium"), r"unknown material 'unobtainium'"),
    "bad gravity": (lambda: gw.RunOptions(gravity=-1), r"gravity must be >= 0"),
}


@pytest.mark.parametrize("case", sorted(API_CASES))
def test_api_errors_are_granwave_errors_naming_the_argument(case):
    call, pattern = API_CASES[case]
    with pytest.raises(gw.GranwaveError) as e:
        call()
    msg = str(e.value)
    assert re.search(pattern, msg), msg
    assert "\n" not in msg and "np.int64" not in msg and "np.float64" not in msg


def test_api_accepts_unit_strings_as_the_command_line_does():
    chain = gw.Chain.uniform(20, radius="4.76mm")
    assert chain.radii[0] == pytest.approx(4.76e-3, rel=1e-15)
    rod = gw.Rod("steel_440c", "152.4mm", "9.525mm")
    assert (rod.length, rod.radius) == pytest.approx((0.1524, 9.525e-3), rel=1e-15)
    assert gw.Striker(velocity="0.443m/s").velocity == 0.443
    assert gw.RunOptions(t_end="1.5ms").t_end == pytest.approx(1.5e-3, rel=1e-15)


# ------------------------------------------------------------------------------------------------
# issue 22, family 1: the API raises granwave's own errors (InputError), naming the argument


def _granwave_files(tmp_path):
    import xarray as xr

    (tmp_path / "a.csv").write_text("t,f\n0,1\n1e-6,2\n")
    (tmp_path / "garbage.nc").write_bytes(bytes(range(256)) * 2)
    xr.Dataset({"a": ("x", [1, 2])}).to_netcdf(tmp_path / "other.nc", engine="h5netcdf")
    (tmp_path / "empty.csv").write_text("")
    (tmp_path / "words.csv").write_text("hello world\nfoo bar\n")
    return tmp_path


_M = {"name": "m", "density": 1000, "youngs_modulus": 1e9, "poisson_ratio": 0.3}
_L = (gw.Layer("ptfe", 0.01, 0.01),)

API_ERRORS = {
    "0 beads without a striker material": (lambda p: gw.simulate(gw.Chain.uniform(0)),
                                            r"a chain of 0 beads needs a striker with its own material"),
    "from_beads with a short tuple": (lambda p: gw.Chain.from_beads([("steel_440c",)]),
                                      r"beads\[0\] must be a \(material, radius\) pair"),
    "restitution above 1": (lambda p: gw.Material(**_M, restitution=1.5), r"restitution must lie in \(0, 1\]"),
    "restitution below 0": (lambda p: gw.Material(**_M, restitution=-0.1), r"restitution must lie in \(0, 1\]"),
    "negative wall damping": (lambda p: gw.Material(**_M, wall_damping=-3), r"wall_damping must be >= 0"),
    "wall damping in s/m": (lambda p: gw.Material(**_M, wall_damping="5s/m"), r"wall_damping"),
    "0 lumped elements": (lambda p: gw.LumpedStack(_L, 0), r"elements_per_layer must be an integer >= 1"),
    "negative lumped elements": (lambda p: gw.LumpedStack(_L, -1), r"elements_per_layer must be an integer >= 1"),
    "lumped elements per layer miscounted": (lambda p: gw.LumpedStack(_L, (3, 4)), r"2 counts for 1 layer"),
    "unknown RunOptions field": (lambda p: gw.RunOptions(t_ned=1), r"unknown run option\(s\) t_ned \(did you mean"),
    "detect_waves of None": (lambda p: gw.analysis.detect_waves(None), r"needs a granwave result.*got NoneType"),
    "analyze_traces of None": (lambda p: analyze_traces(None), r"analyze needs a traces Dataset"),
    "run_metrics of a string": (lambda p: gw.analysis.run_metrics("x"), r"run_metrics needs a granwave result"),
    "save of an array": (lambda p: gw.save(np.zeros(3), p / "y.nc"), r"save: ds must be an xarray Dataset"),
    "save onto a directory": (lambda p: gw.save(_tiny(), p), r"save: path .* is a directory"),
    "open_result of a missing file": (lambda p: gw.open_result(p / "none.nc"),
                                      r"open_result .*none.nc: file not found"),
    "open_result of a CSV": (lambda p: gw.open_result(p / "a.csv"), r"a.csv: a text file, not a granwave result"),
    "open_result of garbage": (lambda p: gw.open_result(p / "garbage.nc"), r"not a netCDF-4/HDF5 file"),
    "open_result of a foreign netCDF": (lambda p: gw.open_result(p / "other.nc"), r"granwave did not write"),
    "theory with a sensor past the chain": (
        lambda p: gw.theory.predict(gw.Chain.uniform(), gw.Wall("ptfe"), sensor=30),
        r"sensor 30 out of range: the chain's beads are 1..20"),
    "theory with a medium as a string": (lambda p: gw.theory.predict(gw.Chain.uniform(), "ptfe"),
                                         r"medium must be a Wall.*got str \(write granwave.Wall\('ptfe'\)\)"),
    "theory contact time with a string": (lambda p: gw.theory.contact_time(gw.Chain.uniform(), "ptfe"),
                                          r"medium must be a Wall"),
    "calibrate at speed 0": (lambda p: gw.calibration.wall_damping_from_restitution("ptfe", 0.6, 0),
                             r"speed must be a finite impact speed > 0"),
    "calibrate at a negative speed": (lambda p: gw.calibration.wall_damping_from_restitution("ptfe", 0.6, -1),
                                      r"speed must be"),
    "calibrate e = 0": (lambda p: gw.calibration.wall_damping_from_restitution("ptfe", 0, 0.44), r"restitution"),
    "calibrate e > 1": (lambda p: gw.calibration.wall_damping_from_restitution("ptfe", 1.2, 0.44), r"restitution"),
    "calibrate an empty record": (lambda p: gw.calibration.fit_chain_damping(p / "empty.csv"), r"empty.csv"),
    "calibrate a garbage record": (lambda p: gw.calibration.fit_chain_damping(p / "words.csv"), r"words.csv"),
    "calibrate a missing record": (lambda p: gw.calibration.read_force_csv(p / "none.csv"),
                                   r"none.csv: file not found"),
}


def _tiny():
    import xarray as xr

    return xr.Dataset({"a": ("x", [1.0])}, attrs={"granwave_version": gw.__version__})


@pytest.mark.parametrize("case", sorted(API_ERRORS))
def test_api_raises_granwave_errors_naming_the_argument(case, tmp_path):
    call, pattern = API_ERRORS[case]
    with pytest.raises(gw.InputError) as e:
        call(_granwave_files(tmp_path))
    msg = str(e.value)
    assert re.search(pattern, msg), msg
    assert "\n" not in msg


# ------------------------------------------------------------------------------------------------
# family 2: nothing silently wrong (an output never destroys an input; no option ignored; wrong
# values refused; what is written is what is said)

SILENT_CASES = {
    "--out onto the run file": (["simulate", "{tmp}/run.toml", "--out", "{tmp}/run.toml"],
                                [r"--out .*run.toml is the same file as the run file"]),
    "--plot onto the run file": (["simulate", "{tmp}/run.toml", "--plot", "{tmp}/run.toml"],
                                 [r"--plot .*is the same file as the run file"]),
    "--netcdf onto the sweep file": (["sweep", "{tmp}/spec.toml", "--out", "{tmp}/s.zarr", "--netcdf",
                                      "{tmp}/spec.toml", "--no-progress"], [r"--netcdf .*the sweep file"]),
    "fit --out onto the fit file": (["fit", "{tmp}/run.toml", "--out", "{tmp}/run.toml"],
                                    [r"--out .*the same file as the fit file"]),
    "--accuracy under --dt": (["simulate", "--dt", "1e-8", "--accuracy", "1e-5"],
                              [r"accuracy has no effect with dt"]),
    "--out with --dump-config": (["simulate", "--dump-config", "--out", "{tmp}/x.nc"],
                                 [r"--out with --dump-config"]),
    "--hold-off without --split-level": (["analyze", "{tmp}/run.toml", "--hold-off", "2ms"],
                                         [r"--hold-off is used only with --split-level"]),
    "an empty wall name": (["simulate", "--wall", ""], [r"wall: a material name is needed"]),
    "sensor = []": (["simulate", "{tmp}/nosensor.toml"], [r"sensor: an empty list records no sensor"]),
    "a netCDF named .csv": (["simulate", "--out", "{tmp}/result.csv"], [r"--out .*'.csv'.* netCDF"]),
    "a figure without an extension": (["simulate", "--plot", "{tmp}/fig"], [r"--plot .*no extension"]),
}


@pytest.mark.parametrize("case", sorted(SILENT_CASES))
def test_nothing_silently_wrong_on_the_command_line(case, tmp_path):
    (tmp_path / "run.toml").write_text('t_end = "2e-4"\n')
    (tmp_path / "nosensor.toml").write_text('t_end = "2e-4"\nsensor = []\n')
    (tmp_path / "spec.toml").write_text('[base]\nt_end = 2e-4\n[axes]\n"striker.velocity" = [0.3]\n')
    args, contains = SILENT_CASES[case]
    before = (tmp_path / "run.toml").read_text()
    _one_line_error([a.replace("{tmp}", str(tmp_path)) for a in args], contains=contains)
    assert (tmp_path / "run.toml").read_text() == before
    assert not (tmp_path / "result.csv").exists() and not (tmp_path / "fig.png").exists()


def _force_record(path, *, nan_at=None):
    t = np.arange(400) * 1e-6
    f = np.exp(-((t - 1e-4) / 2e-5) ** 2)
    if nan_at is not None:
        f[nan_at] = np.nan
    np.savetxt(path, np.column_stack([t, f]), delimiter=",", header="time_s,bead_7", comments="")
    return path


SILENT_API = {
    "radius=True": (lambda p: gw.Chain.uniform(radius=True), r"chain.radius must be a number, got True"),
    "a number as the material name": (lambda p: gw.Material(5, 1000, 1e9, 0.3), r"Material.name must be"),
    "restitution and wall_damping": (lambda p: gw.Material(**_M, restitution=0.5, wall_damping=3),
                                     r"give wall_damping or restitution, not both"),
    "a restitution the run cannot use": (
        lambda p: resolve_contact_damping(gw.Wall(gw.Material(**_M, restitution=0.5))),
        r"a restitution but no wall_damping"),
    "a header of 9 names for 8 columns": (lambda p: gw_signals().read_traces(_hdr(p)),
                                          r"header \(line 1\) names 9 columns but the data have 8"),
    "a NaN in a chain-damping record": (
        lambda p: gw.calibration.fit_chain_damping(_force_record(p / "f.csv", nan_at=50)),
        r"bead 7 has 1 missing or non-finite force value.* t = 5e-05 s"),
    "save as .csv": (lambda p: gw.save(_tiny(), p / "result.csv"), r"'.csv'; the file is written as netCDF"),
}


def gw_signals():
    from granwave import signals

    return signals


def _hdr(p):
    f = p / "h.csv"
    rows = "\n".join(",".join(str(i * 1e-6 + k) for k in range(8)) for i in range(50))
    f.write_text(",".join(["t", *[f"s{k}" for k in range(8)]]) + "\n" + rows + "\n")
    return f


@pytest.mark.parametrize("case", sorted(SILENT_API))
def test_nothing_silently_wrong_in_the_api(case, tmp_path):
    call, pattern = SILENT_API[case]
    with pytest.raises(gw.InputError) as e:
        call(tmp_path)
    assert re.search(pattern, str(e.value)), str(e.value)
    assert not (tmp_path / "result.csv").exists()


# ------------------------------------------------------------------------------------------------
# family 3: errors that say what is wrong, for measured data and in the user's own words


def _strikes(path, *, transform=lambda t, f: f, fmt="%.8g", quote=False):
    rng = np.random.default_rng(1)
    t = np.arange(2000) * 1e-6
    cols = []
    for _ in range(2):
        f = np.exp(-((t - 4e-4) / 2e-5) ** 2) + 0.5 * np.exp(-((t - 9e-4) / 2e-5) ** 2)
        cols.append(transform(t, f + 0.005 * rng.standard_normal(t.size)))
    lines = ["time_s,strike1,strike2"]
    for i in range(t.size):
        cells = [fmt % t[i], *(fmt % c[i] for c in cols)]
        lines.append(",".join(f'"{c}"' if quote else c for c in cells))
    path.write_text("\n".join(lines) + "\n")
    return path


def _nan_at_500(t, f):
    f = f.copy()
    f[500] = np.nan
    return f


MEASURED_CASES = {
    "a strike with a NaN": (dict(transform=_nan_at_500), r"strike\d: 1 sample\(s\) are NaN or infinite"),
    "a record of noise only": (dict(transform=lambda t, f: 0.01 * np.random.default_rng(2).standard_normal(t.size)),
                               r"no wave, only noise"),
    "a negative-polarity trace": (dict(transform=lambda t, f: -f), r"the largest pulse is negative.*polarity"),
    "huge values": (dict(transform=lambda t, f: f * 1e200), r"too large to analyse.*unit or scale"),
}


@pytest.mark.parametrize("case", sorted(MEASURED_CASES))
def test_measured_strikes_rejected_for_the_reason_of_measured_data(case, tmp_path):
    import json

    kwargs, pattern = MEASURED_CASES[case]
    path = _strikes(tmp_path / "s.csv", **kwargs)
    res = runner.invoke(app, ["analyze", str(path), "--json"])
    assert res.exit_code == 0, res.output
    reasons = [r["reason"] for r in json.loads(res.stdout)["rejected"]]
    assert reasons and all("pre-trigger" not in r and "t_end" not in r for r in reasons), reasons
    assert any(re.search(pattern, r) for r in reasons), reasons


def test_a_three_sample_strike_says_it_is_too_short(tmp_path):
    from granwave.signals import remove_baseline

    f = tmp_path / "three.csv"
    f.write_text("time_s,f\n0,0\n1e-6,1\n2e-6,0\n")
    with pytest.raises(gw.InputError, match=r"3 samples; a strike needs at least 20"):
        remove_baseline(gw_signals().read_traces(f))


def test_quoted_numbers_are_read_as_numbers(tmp_path):
    plain = gw_signals().read_traces(_strikes(tmp_path / "p.csv"))
    quoted = gw_signals().read_traces(_strikes(tmp_path / "q.csv", quote=True))
    np.testing.assert_array_equal(quoted["signal"].values, plain["signal"].values)


@pytest.mark.parametrize(("value", "contains"), [
    ("0", r"^error: --low-pass: expected a positive frequency"),
    ("-1", r"^error: --low-pass: expected a positive frequency"),
    ("5s", r"^error: --low-pass: '5s' is a time"),
])
def test_low_pass_errors_name_the_flag(value, contains, tmp_path):
    _one_line_error(["analyze", str(_strikes(tmp_path / "s.csv")), f"--low-pass={value}"], contains=[contains])


USER_WORDS = {
    "--plot onto a TOML name": (["simulate", "--plot", "{tmp}/x.toml"], [r"--plot .*'.toml'"]),
    "[material.x] for [materials.x]": (["simulate", "{tmp}/mt.toml"], [r"\[material\] is not a table",
                                                                       r"did you mean \[materials.mine\]"]),
    "a negative chain damping axis": (["sweep", "{tmp}/sd.toml", "--out", "{tmp}/sd.zarr", "--no-progress"],
                                      [r'axes."chain.damping"\[0\] = -4.582: chain damping must be >= 0',
                                       "sign convention"]),
    "a value beyond any physical one": (["simulate", "--bead-radius", "1e200"],
                                        [r"bead_radius = 1e\+200 is beyond any physical value"]),
}


@pytest.mark.parametrize("case", sorted(USER_WORDS))
def test_errors_in_the_users_words(case, tmp_path):
    (tmp_path / "mt.toml").write_text('wall = "mine"\n[material.mine]\ndensity = 1000\n')
    (tmp_path / "sd.toml").write_text('[base]\nt_end = 2e-4\n[axes]\n"chain.damping" = [-4.582]\n')
    args, contains = USER_WORDS[case]
    _one_line_error([a.replace("{tmp}", str(tmp_path)) for a in args], contains=contains)


def test_negative_dashpot_says_the_sign_convention():
    with pytest.raises(gw.InputError, match=r"LinearDashpot.coefficient must be >= 0 kg/s.*sign convention"):
        gw.LinearDashpot(-4.582)
    with pytest.raises(gw.InputError, match=r"chain.damping must be >= 0 kg/s"):
        gw.Chain.uniform(damping=-4.582)


# ------------------------------------------------------------------------------------------------
# family 5: a quiet, honest default (the plasticity warning: one line once per command, its figures
# in the result and the JSON, --quiet; units in every text output; the small gaps)


def _stderr_lines(res) -> list[str]:
    return [ln for ln in res.stderr.strip().splitlines() if ln.strip()]


def test_a_default_simulate_prints_one_short_stderr_line():
    import json

    gw.simulate(t_end="0.3ms")  # (the kernels compiled in this process: no compile note below)
    res = runner.invoke(app, ["simulate", "--json"])
    assert res.exit_code == 0, res.output
    (line,) = _stderr_lines(res)
    assert line.startswith("warning: peak contact pressure ") and len(line) <= 200, line
    report = json.loads(res.stdout)["yield"]
    # the line's number is the JSON's worst ratio; every contact is in the JSON (20 + the wall)
    assert f"{report['ratio']:.2f} x the yield onset (1.6 Y) of steel_440c at striker / bead 1" in line
    assert len(report["contacts"]) == 21 and report["yields"] is True
    worst = max(report["contacts"], key=lambda c: c["ratio"])
    assert worst["contact"] == report["contact"] == "striker / bead 1"
    assert worst["onset_drop_height_m"] == pytest.approx(report["onset_drop_height_m"], rel=1e-12)
    assert "docs/model.md" in line
    quiet = runner.invoke(app, ["simulate", "--quiet"])
    assert quiet.exit_code == 0 and quiet.stderr == "" and "psw_tof_s" in quiet.stdout


def test_a_command_of_many_runs_warns_once_with_the_worst(capsys):
    from granwave.present.cli._common import run_guarded

    def three_runs():
        return [gw.simulate(medium=gw.Wall(w), t_end="0.8ms") for w in ("steel_440c", "ptfe", "aluminum_6061")]

    runs = run_guarded(three_runs)
    (line,) = capsys.readouterr().err.strip().splitlines()
    worst = max(runs, key=lambda ds: ds.attrs["yield_onset_ratio"])
    assert f"{worst.attrs['yield_onset_ratio']:.2f} x" in line and "ptfe" in line
    assert "(the worst of 3 runs)" in line and len(line) <= 200
    run_guarded(three_runs, quiet=True)
    assert capsys.readouterr().err == ""


def test_reproduce_fig4_warns_at_most_once(tmp_path):
    res = runner.invoke(app, ["reproduce", "fig4", "--quick", "--out", str(tmp_path), "--no-progress"])
    assert res.exit_code == 0, res.output
    assert sum("yield onset" in ln for ln in _stderr_lines(res)) == 1, res.stderr  # (its runs yield: once)


def test_the_api_warning_is_a_granwave_warning_the_user_can_filter(tmp_path):
    import warnings

    from granwave.model.yielding import yield_report

    assert issubclass(gw.PlasticityWarning, gw.GranwaveWarning)
    assert issubclass(gw.UnderResolvedWarning, gw.GranwaveWarning)
    with pytest.warns(gw.PlasticityWarning) as caught:
        ds = gw.simulate(medium=gw.Wall("ptfe"), t_end="0.8ms")
    (w,) = [c.message for c in caught if isinstance(c.message, gw.PlasticityWarning)]
    assert len(str(w)) <= 200 and "\n" not in str(w)
    assert w.summary["ratio"] == pytest.approx(ds.attrs["yield_onset_ratio"], rel=1e-12)
    # every contact's figures in the attributes (the kernels keep each one's largest overlap), and
    # after a netCDF round trip
    assert len(ds.attrs["yield_contacts"]) == len(ds.attrs["yield_ratios"]) == 21
    back = gw.open_result(gw.save(ds, tmp_path / "r.nc"))
    assert yield_report(back.attrs) == yield_report(ds.attrs)
    assert yield_report(back.attrs)["contacts"][-1]["contact"] == "bead 20 / wall (ptfe)"
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        warnings.simplefilter("ignore", gw.GranwaveWarning)
        gw.simulate(medium=gw.Wall("ptfe"), t_end="0.8ms")
    assert not [c for c in seen if issubclass(c.category, gw.GranwaveWarning)]


def _ptfe_static_ratio(n_beads: int = 20) -> float:
    """p0 of the chain's weight on a PTFE wall over 1.6 Y, from Hertz's contact radius
    a = (3 F R / (4 E*))^(1/3) (Johnson, Eq. 4.22), not from the code's stiffness."""
    s, p = gw.get_material("steel_440c"), gw.get_material("ptfe")
    r = 4.76e-3
    force = n_beads * 4 / 3 * np.pi * r**3 * s.density * 9.80665
    e_star = 1 / ((1 - s.poisson_ratio**2) / s.youngs_modulus + (1 - p.poisson_ratio**2) / p.youngs_modulus)
    a = (3 * force * r / (4 * e_star)) ** (1 / 3)
    return 3 * force / (2 * np.pi * a * a) / (1.6 * p.yield_strength)


def test_one_onset_computation_for_the_warning_and_theory():
    """On PTFE the chain's weight alone passes 1.6 Y (1.75 x): yield at any drop height, in the
    simulation and in the closed form alike (before: 2.7 um and 1.2 um, both from a v^(2/5) scaling
    that dropped the static load)."""
    import warnings

    from granwave.analysis import theory

    chain, wall = gw.Chain.uniform(20), gw.Wall("ptfe")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", gw.PlasticityWarning)
        ds = gw.simulate(chain, wall, t_end="0.8ms")
    est = theory.yield_onset(chain, wall)
    static = _ptfe_static_ratio()
    assert static == pytest.approx(1.75, abs=0.01)
    assert ds.attrs["yield_onset_static_ratio"] == pytest.approx(static, rel=1e-9)
    assert est["yield_onset_static_ratio"] == pytest.approx(static, rel=1e-9)
    assert ds.attrs["yield_onset_drop_height_m"] == est["yield_onset_drop_height_m"] == 0.0
    free = theory.yield_onset(chain, wall, gravity=0.0)  # (no static load: a finite height)
    assert free["yield_onset_static_ratio"] == 0.0 and 0 < free["yield_onset_drop_height_m"] < 1e-5


def test_the_onset_speed_is_where_the_simulated_pressure_reaches_the_limit():
    """Run again at the onset speed that a first run predicts: the peak pressure is then the limit.
    Undamped and gravity-free the chain is scale-invariant (exact); under gravity the static load
    stays and the impact's part scales as v^(6/5) (an estimate, within 2 %)."""
    import warnings

    undamped = dict(chain=gw.Chain.uniform(20, damping=gw.LinearDashpot(0.0)), t_end="1.5ms")
    for medium, kw, tol in ((gw.Wall("ptfe", damping=0.0), dict(gravity=False, initial="touching"), 2e-3),
                            (gw.Wall("nylon"), {}, 0.02)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", gw.PlasticityWarning)
            first = gw.simulate(medium=medium, **undamped, **kw)
            v_y = first.attrs["yield_onset_velocity_m_s"]
            again = gw.simulate(medium=medium, striker=gw.Striker(velocity=v_y), **undamped, **kw)
        assert again.attrs["yield_onset_ratio"] == pytest.approx(1.0, abs=tol), (medium, v_y)


def test_theory_prints_every_number_with_its_unit():
    res = runner.invoke(app, ["theory", "--wall", "ptfe"])
    assert res.exit_code == 0, res.output
    rows = dict(ln.split(None, 1) for ln in res.stdout.strip().splitlines())
    # a prefixed SI unit where the key names one, the key's own unit for the stiffnesses
    want = {"contact_time_s": r" [µm]?s$", "critical_modulus_pa": r" [kMG]?Pa$", "psw_tof_s": r" [µm]?s$",
            "impact_velocity_m_s": r" m/s$", "sensor_wall_distance_m": r" [µm]?m$",
            "last_bead_mass_kg": r" kg$", "chain_stiffness": r" N/m\^1\.5$", "wall_stiffness": r" N/m\^1\.5$",
            "yield_onset_drop_height_m": r"^0 m$"}
    for key, pattern in want.items():
        assert re.search(pattern, rows[key]), (key, rows[key])
    assert re.fullmatch(r"\d+", rows["beads_between"]) and re.fullmatch(r"\d+\.\d+", rows["yield_onset_ratio"])


def _units_strikes(path, header="time_s,a,b", units_line=None, scale=1.0):
    t = np.arange(1500) * 1e-6
    f = scale * (np.exp(-((t - 4e-4) / 2e-5) ** 2) + 0.4 * np.exp(-((t - 9e-4) / 2e-5) ** 2))
    noise = 0.002 * scale * np.random.default_rng(3).standard_normal((2, t.size))
    lines = ([units_line] if units_line else []) + [header]
    lines += [f"{t[i]:.8g},{f[i] + noise[0, i]:.8g},{f[i] + noise[1, i]:.8g}" for i in range(t.size)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_analyze_says_how_it_read_the_file_and_prints_units(tmp_path):
    res = runner.invoke(app, ["analyze", str(_units_strikes(tmp_path / "s.csv"))])
    assert res.exit_code == 0, res.output
    out = res.stdout
    assert re.search(r"^read s\.csv \(csv, 2 strike\(s\), sampled every 1\.000 µs, values in V\):", out, re.M)
    for note in ("comma-separated", "1 header line(s)", "time unit s: from the time column header",
                 "values in V: not stated in the file"):
        assert f"  {note}" in out, (note, out)
    assert re.search(r"^mean psw_tof_s\s+500\.\d µs$", out, re.M), out
    assert re.search(r"^mean incident_peak_N\s+\d\.\d+ V$", out, re.M), out  # (the record is in volts)
    assert re.search(r"^mean psw_ratio\s+0\.\d+$", out, re.M), out


@pytest.mark.parametrize(("units_line", "args", "want"), [
    ("# units: N", [], "N"), ("% Units = mV", [], "V"), ("# units: us, N", [], "N"),
    (None, ["--units", "N"], "N"), ("# units: V", ["--units", "N"], "N"), (None, [], "V"),
])
def test_analyze_honours_a_units_line_and_the_units_flag(units_line, args, want, tmp_path):
    import json

    header = "t,a,b" if units_line == "# units: us, N" else "time_s,a,b"
    path = _units_strikes(tmp_path / "s.csv", header=header, units_line=units_line)
    if units_line == "# units: us, N":  # (the time column in microseconds, as the line says)
        text = path.read_text().splitlines()
        path.write_text("\n".join(text[:2] + [f"{i}," + ln.split(",", 1)[1] for i, ln in enumerate(text[2:])]) + "\n")
    res = runner.invoke(app, ["analyze", str(path), "--json", *args])
    assert res.exit_code == 0, res.output
    read = json.loads(res.stdout)["read"]
    assert read["units"] == want and read["dt_s"] == pytest.approx(1e-6, rel=1e-9)
    if units_line and not args:
        assert any(f"line 1 {units_line!r}" in n for n in read["notes"]), read["notes"]
    if units_line == "% Units = mV":  # (millivolts, converted to volts)
        assert json.loads(res.stdout)["mean"]["incident_peak_N"] == pytest.approx(1e-3, rel=0.02)


def test_a_units_line_without_a_unit_is_one_line_naming_it(tmp_path):
    path = _units_strikes(tmp_path / "s.csv", units_line="# units: furlongs")
    _one_line_error(["analyze", str(path)], contains=[r"line 1 '# units: furlongs'", "force or voltage unit"])
    _one_line_error(["analyze", str(_units_strikes(tmp_path / "t.csv")), "--units", "Pa"],
                    contains=[r"^error: --units: expected a force or voltage unit"])


def test_the_small_gaps(tmp_path):
    from granwave.model.materials import get_material
    from granwave.present.cli.reproduce import STUDY_NAMES
    from granwave.study.studies import STUDIES

    for args in (["--version"], ["simulate", "--version"]):
        res = runner.invoke(app, args)
        assert res.exit_code == 0 and res.stdout.strip() == f"granwave {gw.__version__}", (args, res.output)
    assert STUDY_NAMES == tuple(STUDIES)
    help_text = " ".join(runner.invoke(app, ["reproduce", "--help"]).stdout.split())
    assert all(re.search(rf"\b{name}\b", help_text) for name in STUDIES), help_text
    listed = runner.invoke(app, ["materials"]).stdout
    for alias, key, y_mpa in (("teflon", "ptfe", 10), ("brass", "brass_360", 310), ("aluminium", "aluminum_6061", 276),
                              ("steel", "steel_440c", 1900)):
        row = next(ln for ln in listed.splitlines() if ln.startswith(key + " "))
        assert re.search(rf"\b{alias}\b", row) and re.search(rf"\s{y_mpa}\s", row), row
        assert get_material(alias).name == key
        assert get_material(key).yield_strength == pytest.approx(y_mpa * 1e6)
    import json

    rows = {r["name"]: r for r in json.loads(runner.invoke(app, ["materials", "--json"]).stdout)}
    for key, row in rows.items():  # every alias listed works, and names its material
        assert row["yield_strength_pa"] > 0 and all(get_material(a).name == key for a in row["aliases"])


# ------------------------------------------------------------------------------------------------
# family 6: the physics audit
# ------------------------------------------------------------------------------------------------


def _cli_json(args):
    import json

    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def test_thornton_over_several_speeds_is_the_least_squares_minimum():
    """Thornton's p_y fitted to drop tests at two speeds on 440C is the least-squares minimum over
    every p_y (before, the search ran into the p_y where every impact stays elastic and e is flat:
    p_y = 6.2e10 Pa, e = 1 fitted at both speeds, or a RuntimeError)."""
    from granwave.analysis.calibration.laws import calibrate_law, law_restitution

    e, v = np.array([0.95, 0.8]), (0.443, 0.657)
    cal = calibrate_law("thornton", "steel_440c", e, v)
    assert max(cal.fitted) < 0.99
    scan = [np.sum((law_restitution(gw.ElasticPlastic(p), "steel_440c", v) - e) ** 2)
            for p in np.geomspace(1e6, 1e17, 300)]
    assert np.sum((np.array(cal.fitted) - e) ** 2) <= min(scan) + 1e-12
    out = _cli_json(["calibrate", "damping", "--law", "thornton", "--material", "steel_440c",
                     "--restitution", "0.95", "--restitution", "0.8", "--speed", "0.443",
                     "--speed", "0.657", "--json"])
    assert out["coefficient"] == pytest.approx(cal.coefficient, rel=1e-9)
    # a restitution no p_y reaches: one line, naming it
    _one_line_error(["calibrate", "damping", "--law", "thornton", "--material", "steel_440c",
                     "--restitution", "0.001", "--speed", "0.443"],
                    contains=[r"restitution 0.001 at 0.443 m/s is unreachable by the thornton law"])
    _one_line_error(["calibrate", "damping", "--law", "thornton", "--material", "steel_440c",
                     "--restitution", "0.001", "--restitution", "0.001", "--speed", "0.443",
                     "--speed", "0.657"],
                    contains=[r"restitutions 0.001, 0.001 at 0.443, 0.657 m/s are unreachable",
                              r"even p_y = .* Pa gives"])


@pytest.mark.parametrize(("law", "unit"), [("linear", "kg/s"), ("hunt_crossley", "s/m"),
                                           ("thornton", "Pa")])
@pytest.mark.parametrize(("material", "e"), [("ptfe", 0.602), ("steel_440c", 0.817)])
def test_calibrated_coefficient_gives_its_restitution_back_in_simulate(law, unit, material, e):
    """calibrate damping -> simulate --beads 0 gives the restitution back (before: 0.6002 for
    Thornton's 0.602 on PTFE, the closed form's e at the dent against simulate's at the undeformed
    surface; now both at the end of contact, docs/contact-laws.md#restitution). Within 1e-4: the
    run's own error at the default accuracy (~1e-5 in a velocity) and the end of contact placed
    within a 0.5 us sample (gravity x 0.5 us / 0.443 m/s = 1.1e-5); measured <= 1.6e-5.
    (Kuwabara-Kono is left out: rk4 integrates its sqrt(delta) onset to only ~6e-4 of e at the
    default accuracy, an integration error, not the definition.)"""
    cal = _cli_json(["calibrate", "damping", "--law", law, "--material", material,
                     "--restitution", str(e), "--speed", "0.443", "--json"])
    run = _cli_json(["simulate", "--beads", "0", "--wall", material, "--wall-law", law,
                     "--wall-damping", f"{cal['coefficient']!r}{unit}", "--velocity", "0.443",
                     "--json"])
    assert run["restitution"] == pytest.approx(e, rel=1e-4)


def test_displacements_are_from_rest_as_the_paper_plots():
    """ds.displacement is from rest (the paper's u_n of Eq. 1, what Fig. 5 plots): every bead at 0
    at t = 0 (before: from the touching state, PTFE's last bead at 2.48 um), and initial_overlap
    gives the overlaps back: the undamped wall force is A_w (u_N + delta0)^1.5 over the record, and
    the static load at t = 0."""
    from granwave.analysis import theory

    chain, wall = gw.Chain.uniform(20, damping=0.0), gw.Wall("ptfe", damping=0.0)
    ds = gw.simulate(chain, wall, record="all", t_end=4e-4)
    assert np.all(ds.displacement.isel(time=0).values == 0.0)
    assert "from rest" in ds.displacement.attrs["long_name"]
    d0 = float(ds.initial_overlap.sel(contact=21))
    assert d0 == pytest.approx(2.48e-6, rel=0.01)
    a_w = theory.wall_stiffness(chain, wall)
    f = ds.medium_force.values
    assert f[0] == pytest.approx(a_w * d0**1.5, rel=1e-9)
    assert f[0] == pytest.approx(ds.attrs["static_medium_load_N"], rel=1e-9)
    overlap = ds.displacement.sel(bead=20).values - ds.medium_displacement.values + d0
    np.testing.assert_allclose(f, a_w * np.maximum(overlap, 0.0) ** 1.5, atol=1e-5 * f.max())
    touching = gw.simulate(chain, wall, t_end=1e-4, initial="touching")
    assert np.all(touching.initial_overlap.values == 0.0)
    assert np.all(touching.displacement.isel(time=0).values == 0.0)


# ------------------------------------------------------------------------------------------------
# family 4: big runs (estimated first, then refused or shown with their estimate)


def _memory(monkeypatch, gib):
    from granwave.core import budget

    monkeypatch.setattr(budget, "available_memory", lambda: int(gib * 1024**3))


def test_beads_3e8_is_refused_within_seconds(monkeypatch):
    import time

    _memory(monkeypatch, 64)
    t0 = time.perf_counter()
    line = _one_line_error(["simulate", "--beads", "3e8"], contains=[r"300,000,000 beads", r"GiB of memory",
                                                                   r"64.0 GiB", r"fewer beads"])
    assert time.perf_counter() - t0 < 5, line
    t0 = time.perf_counter()
    with pytest.raises(gw.InputError, match=r"more than the 64.0 GiB .* fewer beads \(chain.beads\)"):
        gw.Chain.uniform(3 * 10**8)
    assert time.perf_counter() - t0 < 1


def test_a_record_that_cannot_fit_names_what_to_change(monkeypatch):
    """The state fits, the record (every bead and contact of 20,000 beads) does not: one estimate,
    one line naming the record and the arguments that shrink it."""
    _memory(monkeypatch, 0.5)
    with pytest.raises(gw.InputError) as e:
        gw.simulate(gw.Chain.uniform(20_000), record="all")
    msg = str(e.value)
    for part in (r"20,001 bodies", r"record of 3,002 samples x 60,0\d\d columns", r"more than the 512 MiB",
                 r"raise output_interval \(now 5e-07 s\)", r"record='sensors'"):
        assert re.search(part, msg), (part, msg)
    # the same outputs over the fixed limit on any machine: the limit's message
    _memory(monkeypatch, 1024)
    with pytest.raises(gw.InputError, match=r"outputs would take .* GiB .*limit 2 GiB"):
        gw.simulate(gw.Chain.uniform(100_000), record="all")


def test_the_estimate_is_conservative_in_steps_and_memory():
    """The estimate's steps bound the kernel's from above, within 3x (rk4's step follows the
    contacts: RK4_CONTROL_STEPS x t_end / dt), and its record is the kernel's outputs."""
    from granwave.solver.simulate import prepare_run

    for chain, kw in ((gw.Chain.uniform(), {}), (gw.Chain.uniform(600, damping=0.0),
                                                 dict(initial="touching", gravity=0.0, t_end=2e-4)),
                      (gw.Chain.uniform(50), dict(method="verlet", t_end=3e-4))):
        prep = prepare_run(chain, **kw)
        ds = gw.simulate(chain, **kw)
        est = prep.estimate
        assert est.kernel == ds.attrs["kernel"] and est.n_bodies == chain.n_beads + 1
        assert ds.attrs["steps"] <= est.steps <= 3 * ds.attrs["steps"], (est, ds.attrs["steps"])
        recorded = sum(ds[v].size for v in ("displacement", "velocity", "contact_force"))
        assert recorded < est.record_bytes / 8 < 2 * recorded + 50 * ds.time.size


def test_a_long_run_shows_its_estimate_and_elapsed_time(monkeypatch, capsys):
    from granwave.solver import estimate

    monkeypatch.setattr(estimate, "PROGRESS_MIN_SECONDS", 0.0)
    res = runner.invoke(app, ["simulate", "--t-end", "2e-4", "--json"])
    assert res.exit_code == 0, res.stderr
    assert re.search(r"simulating: .*elapsed.*done in \d+ s; estimated ~\d+ s, ~0 MiB for 21 bodies x ~\d+ "
                     r"steps of rk4-wall", res.stderr), res.stderr
    assert res.stdout.startswith("{")  # (the JSON alone on stdout)
    res = runner.invoke(app, ["simulate", "--t-end", "2e-4", "--json", "--no-progress"])
    assert res.exit_code == 0 and "simulating" not in res.stderr, res.stderr
    gw.simulate(t_end=2e-4, progress=True)
    assert "estimated" in capsys.readouterr().err
    gw.simulate(t_end=2e-4)  # (the API is quiet unless asked)
    assert "estimated" not in capsys.readouterr().err
    with pytest.raises(gw.InputError, match=r"progress must be True or False"):
        gw.simulate(t_end=2e-4, progress="yes")


def test_a_chain_crushed_by_its_own_load_is_refused_before_the_run():
    """A static start already past the overlap a run is refused for after it (10^7 steel beads
    under gravity: 28 %; here 1 MN of precompression on the paper's chain), refused at once."""
    with pytest.raises(gw.InputError, match=r"at rest, .* presses (contact [\d,]+|its contact with the medium) to "
                                            r"\d+% of a bead radius.*fewer beads \(chain.beads\), less gravity or "
                                            r"precompression"):
        gw.simulate(precompression=1e6)


def test_a_short_run_shows_nothing(capsys):
    gw.simulate(t_end=2e-4, progress=True)
    assert capsys.readouterr().err == ""


# ------------------------------------------------------------------------------------------------
# leftovers of families 1-3: sensors=() in the API as sensor = [] in a run file; fit outputs
# onto its data files


def test_an_empty_sensor_list_is_refused_in_the_api_as_in_a_run_file():
    for call in (lambda: gw.simulate(t_end=1e-4, sensors=()),
                 lambda: gw.simulate(gw.Chain.uniform(5), options=gw.RunOptions(t_end=1e-4, sensors=[]))):
        with pytest.raises(gw.InputError, match=r"^sensors: an empty list records no sensor \(no wave metrics\); "
                                                r"give bead numbers 1\.\.(20|5), leave sensors out"):
            call()
    # recording every bead, no sensor is a choice (the paper's Fig. 5 study), and 0 beads have none
    assert gw.simulate(t_end=1e-4, sensors=(), record="all").sizes["sensor"] == 0
    steel = gw.get_material("steel_440c")
    gw.simulate(gw.Chain((), ()), striker=gw.Striker(material=steel, radius=4.76e-3), t_end=1e-4, sensors=())


@pytest.mark.parametrize("flag", ["--out", "--plot"])
def test_fit_outputs_onto_its_data_files_are_refused_before_any_work(flag, tmp_path):
    strikes = _strikes(tmp_path / "strikes.csv")
    before = strikes.read_text()
    (tmp_path / "ref.nc").write_text("not read")
    (tmp_path / "fit.toml").write_text('[base]\nwall = "ptfe"\n[unknowns]\n"medium.modulus" = { range = '
                                       '["0.5GPa", "3GPa"] }\n[data]\nfile = "strikes.csv"\n'
                                       '[[reference]]\nwall = "steel_440c"\nfile = "ref.nc"\n')
    line = _one_line_error(["fit", str(tmp_path / "fit.toml"), flag, str(strikes)],
                           contains=[rf"{flag} .*strikes.csv is the same file as the fit's data file \(data.file\)",
                                     r"overwritten"])
    assert str(strikes.resolve()) in line
    assert strikes.read_text() == before
    _one_line_error(["fit", str(tmp_path / "fit.toml"), flag, str(tmp_path / "ref.nc")],
                    contains=[r"the fit's data file \(reference\[0\].file\)"])


# ------------------------------------------------------------------------------------------------
# family 5: sensor kinds and plots (keys and axes in the kind's quantity and unit, the markers on
# the drawn curve, every sensor drawn; the fit figure in the unknowns' units without overlapping
# labels; the explorer's cards titled; strikes numbered from 1, as in the file)


def _cli_json_flag(args):
    import json

    res = runner.invoke(app, [*args, "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


@pytest.fixture(scope="module")
def two_velocity_sensors():
    return gw.simulate(medium=gw.Wall("ptfe"), t_end=1.2e-3, sensors=(7, 14), sensor_kind="velocity")


def test_velocity_keys_are_named_in_m_per_s_and_hold_the_beads_velocity(two_velocity_sensors):
    got = _cli_json_flag(["simulate", "--wall", "ptfe", "--t-end", "1.2ms", "--sensor-kind", "velocity"])
    assert not [k for k in got if k.endswith("_N")], got  # (no velocity under a force's name)
    v = two_velocity_sensors.velocity.sel(bead=7).values  # (the recorded bead velocity: independent of detection)
    assert got["incident_peak_m_per_s"] == pytest.approx(v.max(), rel=2e-3)
    assert got["psw_peak_m_per_s"] == pytest.approx(-v.min(), rel=2e-3)
    assert got["sensor_preload_m_per_s"] == 0.0 and got["sensor_unit"] == "m/s"
    force = _cli_json_flag(["simulate", "--wall", "ptfe", "--t-end", "1.2ms"])  # (a force's names as they were)
    assert {"incident_peak_N", "psw_peak_N", "ssw_peak_N", "sensor_preload_N"} <= set(force)


def test_acceleration_is_in_m_per_s2_and_at_rest_is_zero():
    res = runner.invoke(app, ["simulate", "--wall", "ptfe", "--t-end", "1.2ms", "--sensor-kind", "acceleration"])
    assert res.exit_code == 0, res.output
    lines = dict(ln.split(None, 1) for ln in res.stdout.splitlines() if ln and not ln.startswith(" ") and " " in ln)
    assert lines["sensor_preload_m_per_s2"].strip() == "0 m/s^2", lines  # (not 2.914e-16 N)
    assert lines["incident_peak_m_per_s2"].strip().endswith("m/s^2")
    ds = gw.simulate(medium=gw.Wall("ptfe"), t_end=1.2e-3, sensor_kind="acceleration")
    a = np.gradient(ds.velocity.sel(bead=7).values, ds.time.values)  # (the derivative of the recorded velocity)
    peak = float(lines["incident_peak_m_per_s2"].split()[0])
    assert peak == pytest.approx(a.max(), rel=5e-3)


SWEEP_KIND_CASES = {
    "a force's peak of a velocity sensor": ('sensor_kind = "velocity"', '"striker.velocity" = [0.3, 0.4]',
                                           '["psw_tof_s", "psw_peak_N"]',
                                           r"outputs\[1\]: psw_peak_N is in N, but sensor_kind 'velocity' "
                                           r"measures velocity \[m/s\]: give psw_peak_m_per_s"),
    "a velocity's peak of a force sensor": ("", '"striker.velocity" = [0.3, 0.4]', '["psw_peak_m_per_s"]',
                                            r"outputs\[0\]: psw_peak_m_per_s is in m/s, but sensor_kind "
                                            r"'force' measures force \[N\]: give psw_peak_N"),
    "a peak over a sensor_kind axis": ("", 'sensor_kind = ["force", "acceleration"]', '["sensor_preload_N"]',
                                       r"sensor_kind 'acceleration' measures acceleration \[m/s\^2\]: give "
                                       r"sensor_preload_m_per_s2"),
}


@pytest.mark.parametrize("case", sorted(SWEEP_KIND_CASES))
def test_a_sweep_asking_another_kinds_metric_is_refused(case, tmp_path):
    base, axis, outputs, message = SWEEP_KIND_CASES[case]
    spec = tmp_path / "s.toml"
    spec.write_text(f'outputs = {outputs}\n[base]\nt_end = "1.2ms"\n{base}\n[axes]\n{axis}\n')
    _one_line_error(["sweep", str(spec), "--out", str(tmp_path / "s.zarr"), "--no-progress"], contains=[message])
    assert not (tmp_path / "s.zarr").exists()


def test_a_fit_of_a_peak_is_refused_naming_the_features():
    from granwave.study.inverse.spec import FitSpec

    strikes = [{"psw_tof_s": 6.4e-4, "psw_ratio": 0.43}] * 3
    with pytest.raises(gw.InputError, match=r"data.features: unknown feature 'psw_peak_m_per_s'; known: psw_tof_s"):
        FitSpec.from_dict({"base": {"wall": "ptfe", "sensor_kind": "velocity"},
                           "data": {"strikes": strikes, "features": ["psw_peak_m_per_s"]},
                           "unknowns": {"medium.youngs_modulus": {"range": ["0.5GPa", "5GPa"]}}})


def _plotted(ax):
    """(the curves, the markers) of a sensor panel: lines of many points, and single points."""
    lines = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 2]
    marks = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 1]
    return lines, marks


def test_the_sensor_panel_draws_every_sensor_with_markers_on_its_curve(two_velocity_sensors):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from granwave import plotting

    ds = two_velocity_sensors
    fig = plotting.run_figure(ds)
    ax = fig.axes[0]
    assert ax.get_ylabel() == "velocity [m/s]"
    lines, marks = _plotted(ax)
    assert len(lines) == 2  # beads 7 and 14
    for line, bead in zip(lines, (7, 14), strict=True):
        np.testing.assert_array_equal(line.get_ydata(), ds.velocity.sel(bead=bead).values)
    assert len(marks) == 6  # incident, PSW and SSW of each
    peak = float(np.max(np.abs(ds.velocity.sel(bead=[7, 14]).values)))
    for m in marks:  # each marker sits on one of the drawn curves (at the refined peak time)
        x, y = float(m.get_xdata()[0]), float(m.get_ydata()[0])
        assert min(abs(np.interp(x, ln.get_xdata(), ln.get_ydata()) - y) for ln in lines) < 0.01 * peak, (x, y)
    reflected = [m for m in marks if "PSW" in m.get_label() or "SSW" in m.get_label()]
    assert len(reflected) == 4 and all(m.get_ydata()[0] < 0 for m in reflected)  # (negative pulses)
    assert not any(t.get_text().endswith(" N") for t in ax.get_legend().get_texts())
    plt.close(fig)
    one = plotting.run_figure(gw.simulate(medium=gw.Wall("ptfe"), t_end=1.2e-3, sensor_kind="acceleration"))
    assert one.axes[0].get_ylabel() == "acceleration at bead 7 [m/s^2]"
    plt.close(one)


def _fake_fit(paths_units_logs, rng):
    """A fit result of the shape the figure reads (samples, summary, spec), drawn here: no model run."""
    from types import SimpleNamespace

    from granwave.study.inverse.spec import Unknown

    centres = {"Pa": 1.5e9, "kg/s": 17.0, "m": 2.5e-2}
    cols, unknowns = [], []
    for path, unit, log in paths_units_logs:
        c = centres[unit]
        x = np.exp(rng.normal(np.log(c), 0.06, (40, 12))) if log else rng.normal(c, 0.05 * c, (40, 12))
        cols.append(x)
        unknowns.append(Unknown(path, unit, c / 3, c * 3, "log-uniform" if log else "uniform"))
    samples = np.stack(cols, axis=-1)
    summary = {"unknowns": {u.path: {"map": float(np.median(samples[..., j]))} for j, u in enumerate(unknowns)},
               "features": {"observed": {"psw_tof_s": 6.4e-4}, "sigma": {"psw_tof_s": 1e-6},
                            "predicted": {"psw_tof_s": 6.41e-4}},
               "sampler": {"walkers": 12, "steps": 40}, "n_strikes": 0, "evaluations": 480}
    return SimpleNamespace(samples=samples, log_prob=np.zeros((40, 12)), summary=summary, predictive=None,
                           spec=SimpleNamespace(unknowns=unknowns, data=None, references=()))


def test_the_fit_figure_is_in_the_unknowns_units_with_no_label_over_another():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from granwave import plotting

    result = _fake_fit([("medium.youngs_modulus", "Pa", True), ("chain.youngs_modulus", "Pa", True),
                        ("chain.damping", "kg/s", False), ("medium.layers[1].length", "m", True)],
                       np.random.default_rng(3))
    fig = plotting.fit_figure(result, predictive=0)
    sub = fig.subfigs[0]
    axes = np.array(sub.axes).reshape(4, 4)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    e_label = axes[3, 0].get_xlabel()
    assert "[GPa]" in e_label and "log scale" in e_label and "log10" not in e_label
    ticks = [(t.get_position()[0], t.get_text()) for t in axes[3, 0].get_xticklabels() if t.get_text()]
    assert len(ticks) >= 2  # labelled in GPa at their place on the log10 axis
    assert all(float(text) == pytest.approx(10 ** x, rel=1e-2) for x, text in ticks), ticks
    assert "[mm]" in axes[3, 3].get_xlabel()  # (the vocabulary's display unit of a length)
    texts = [t for ax in sub.axes for t in (ax.title, ax.xaxis.label, ax.yaxis.label,
                                            *ax.get_xticklabels(), *ax.get_yticklabels())
             if t.get_visible() and t.get_text().strip()] + [t for t in sub.texts if t.get_text().strip()]
    boxes = [t.get_window_extent(renderer) for t in texts]
    for i in range(len(boxes)):
        for j in range(i):
            assert not boxes[i].overlaps(boxes[j]), (texts[i].get_text(), texts[j].get_text())
    frames = [ax.get_window_extent(renderer) for ax in sub.axes if ax.get_frame_on()]
    for t, box in zip(texts, boxes, strict=True):  # no label over another panel's data (its own frame aside)
        own = t.axes.get_window_extent(renderer) if t.axes is not None else None
        hits = [f for f in frames if box.overlaps(f) and (own is None or f.bounds != own.bounds)]
        assert not hits, t.get_text()
    plt.close(fig)


def test_the_explorers_cards_are_titled():
    """Each collapsible card of the left column has its title, in the header the page sends (the
    HTML of its header pane, a plain check without a browser)."""
    pn = pytest.importorskip("panel")
    from granwave.present.explore.page import CARD_TITLES, Explorer

    e = Explorer()
    try:
        cards = [c for c in e.layout[0] if isinstance(c, pn.Card)]
        assert [c.title for c in cards] == list(CARD_TITLES)
        for card in cards:
            (header,) = card._header_layout.objects
            assert header.object == f"<h3>{card.title}</h3>"
        model = e.layout.get_root()
        sent = [m.text for m in model.select({"type": pn.models.markup.HTML})]
        assert all(any(f"&lt;h3&gt;{t}&lt;/h3&gt;" in s for s in sent) for t in CARD_TITLES)
    finally:
        e.scratch.cleanup()


def test_strikes_are_numbered_from_1_as_in_the_file(tmp_path, monkeypatch):
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from granwave.plotting import plot_strikes
    from granwave.signals import read_traces, remove_baseline

    path = _strikes(tmp_path / "s.csv")
    text = path.read_text().splitlines()
    rows = [text[0]] + [",".join(r.split(",")[:2] + ["nan" if i == 500 else r.split(",")[2]])
                        for i, r in enumerate(text[1:])]
    path.write_text("\n".join(rows) + "\n")  # (the second strike, column "strike2", has a NaN)
    res = runner.invoke(app, ["analyze", str(path), "--json"])
    assert res.exit_code == 0, res.output
    got = json.loads(res.stdout)
    assert [s["strike"] for s in got["strikes"]] == [1]
    assert [r["strike"] for r in got["rejected"]] == [2] and got["rejected"][0]["reason"].startswith("strike2:")
    ds = read_traces(path).drop_vars("label")  # (no names in the file: the strikes' numbers, from 1)
    out = analyze_traces(ds)
    assert out["rejected"][0]["reason"].startswith("strike 2:"), out["rejected"]
    good = read_traces(_strikes(tmp_path / "good.csv")).drop_vars("label")
    monkeypatch.setattr(plt, "close", lambda *a: None)  # (keep the figure to read its legend)
    plot_strikes(remove_baseline(good), analyze_traces(good), tmp_path / "s.png")
    legend = [t.get_text() for t in plt.gcf().axes[0].get_legend().get_texts()]
    assert legend == ["strike 1", "strike 2"], legend
    monkeypatch.undo()
    plt.close("all")


# ------------------------------------------------------------------------------------------------
# issue 21, section 3: granwave design (bad design files: one line naming the key)

_DESIGN = """[materials.specimen]
density = 1140
youngs_modulus = "3GPa"
poisson_ratio = 0.4
[base]
wall = "specimen"
[unknowns]
"medium.youngs_modulus" = { range = ["1GPa", "10GPa"], prior = "log-uniform" }
[noise]
detection = { psw_tof_s = "300ns", psw_ratio = 0.001 }
"""


@pytest.mark.parametrize(("extra", "key"), [
    ('[candidates]\nbead_radius = ["-1mm"]\n', r"candidates\.bead_radius"),
    ("[candidates]\nstrikes = [1, 8]\n", r"candidates\.strikes"),
    ('[candidates]\nbeadradius = ["4mm"]\n', r"candidates\.beadradius"),
    ('[design]\nresolve = { "medium.damping" = 0.05 }\n', r"design\.resolve\.medium\.damping"),
    ("[design]\nprior_points = 0\n", r"design\.prior_points"),
    ('[candidate]\nbead_radius = ["4mm"]\n', r"unknown table\(s\) candidate"),
])
def test_design_bad_files_name_the_key(tmp_path, extra, key):
    f = tmp_path / "design.toml"
    f.write_text(_DESIGN + extra)
    _one_line_error(["design", str(f)], contains=key)


# ---- issue 21 section 1 (sbc helper): medium.poisson_ratio as a fit unknown -------------------


def test_a_poisson_ratio_outside_its_range_names_the_path_and_the_range():
    from granwave.config import build_run
    from granwave.config.paths import apply
    from granwave.study.inverse import FitSpec

    run = build_run({"wall": "ptfe"})
    with pytest.raises(gw.InputError,
                       match=r'"medium.poisson_ratio" = 0.7: .*poisson_ratio must lie in \(-1.0, 0.5\)'):
        apply(run, {"medium.poisson_ratio": 0.7})
    with pytest.raises(gw.InputError, match=r"unknowns.medium.poisson_ratio.range: the prior \[0.1, 0.2\] excludes"):
        FitSpec.from_dict({"base": {"wall": "ptfe"},
                           "data": {"strikes": [{"psw_tof_s": 6.3e-4}, {"psw_tof_s": 6.4e-4}]},
                           "unknowns": {"medium.poisson_ratio": {"range": [0.1, 0.2]}}})


# issue 21 section 2: granwave fit --each (scan maps and monitoring series)


def test_fit_each_bad_index_and_options_are_refused_in_one_line(tmp_path):
    from granwave.core.errors import InputError
    from granwave.core.examples import example_path
    from granwave.study.inverse.scan import read_index

    (tmp_path / "a.csv").write_text("psw_tof_s\n1e-4\n")
    index = tmp_path / "index.csv"
    index.write_text("file,x,y\na.csv,0,0\na.csv,3 kg,0\n")
    with pytest.raises(InputError, match=r"^index.csv row 2 \(line 3\), column x: .*mass"):
        read_index(index)
    index.write_text("file,time\na.csv,0\nnope.csv,1h\n")
    with pytest.raises(InputError, match=r"^index.csv row 2 \(line 3\), column file: 'nope.csv' not found"):
        read_index(index)
    runner = CliRunner()
    fit_file = str(example_path("scan_plate.toml"))
    for args, text in ((["--each", str(index)], "--each needs --out"),
                       (["--scheduler", "dask"], "--scheduler goes with --each"),
                       (["--each", str(index), "--out", str(tmp_path / "m.zarr"), "--scheduler", "slurm"],
                        "--scheduler must be local, dask or"),
                       (["--each", str(index), "--out", str(tmp_path / "m.zarr")], "row 2 (line 3), column file")):
        res = runner.invoke(app, ["fit", fit_file, *args])
        assert res.exit_code != 0, (args, res.output)
        assert text in res.output and len(res.output.strip().splitlines()) == 1, (args, res.output)
