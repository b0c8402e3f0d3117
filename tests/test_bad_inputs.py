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
    lines = [ln for ln in res.stderr.strip().splitlines() if "onset of yield" not in ln]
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
        lambda: gw.analysis.detect_waves(gw.simulate(t_end=1e-4, sensors=())), r"has no sensor"),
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
