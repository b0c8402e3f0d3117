"""granwave.core.units: option text with units -> SI floats (dimension-checked), and SI floats -> text."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from granwave.core import units
from granwave.core.units import dimension_name, format_quantity, parse_quantity


@pytest.mark.parametrize(
    ("text", "unit", "expected"),
    [
        ("6.35mm", "m", 6.35e-3),
        ("25.4 mm", "m", 25.4e-3),
        ("10 um", "m", 10e-6),
        ("10um", "m", 10e-6),
        ("10µm", "m", 10e-6),  # U+00B5 micro sign
        ("10\u03bcm", "m", 10e-6),  # U+03BC Greek mu
        ("2.5 cm", "m", 2.5e-2),
        ("1.5 ms", "s", 1.5e-3),
        ("1.5ms", "s", 1.5e-3),
        ("155us", "s", 155e-6),
        ("155 µs", "s", 155e-6),
        ("40ns", "s", 40e-9),
        ("1e-3 s", "s", 1e-3),
        ("200GPa", "Pa", 200e9),
        ("3GPa", "Pa", 3e9),
        ("1.5 MPa", "Pa", 1.5e6),
        ("101.3kPa", "Pa", 101.3e3),
        ("2kN", "N", 2e3),
        ("1mN", "N", 1e-3),
        ("1MN", "N", 1e6),
        ("0.443m/s", "m/s", 0.443),
        ("443 mm/s", "m/s", 0.443),
        ("4.582 kg/s", "kg/s", 4.582),
        ("4582 g/s", "kg/s", 4.582),
        ("7.8g/cm^3", "kg/m^3", 7800.0),
        ("7800 kg/m^3", "kg/m^3", 7800.0),
        ("10 N/mm", "N/m", 1e4),
        ("9.81 m/s^2", "m/s^2", 9.81),
        ("45 g", "kg", 0.045),
        ("20 kHz", "Hz", 2e4),
        ("3 mJ", "J", 3e-3),
        ("5 mV/N", "V/N", 5e-3),
        ("70%", "1", 0.7),
        ("-3mm", "m", -3e-3),
        ("  6.35 mm  ", "m", 6.35e-3),
    ],
)
def test_conversions(text: str, unit: str, expected: float) -> None:
    assert parse_quantity(text, unit, "opt") == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(("text", "expected"), [("6.35mm", 6.35e-3), ("1.5 ms", 1.5e-3), ("4.76 mm", 4.76e-3),
                                                ("7.8g/cm^3", 7800.0), ("155us", 155e-6)])
def test_power_of_ten_prefixes_scale_exactly(text: str, expected: float) -> None:
    """ "6.35mm" is the same float as 6.35e-3 (run descriptions and their hashes do not depend on spelling)."""
    unit = "kg/m^3" if "g/" in text else ("s" if "s" in text else "m")
    assert parse_quantity(text, unit, "opt") == expected


@pytest.mark.parametrize(
    ("name", "text", "unit", "found", "wanted"),
    [
        ("t_end", "1.5mm", "s", "a length [m]", "a time [s]"),
        ("bead_radius", "1.5 ms", "m", "a time [s]", "a length [m]"),
        ("wall_modulus", "200 N", "Pa", "a force [N]", "a pressure [Pa]"),
        ("velocity", "0.443 kg/s", "m/s", "a damping coefficient [kg/s]", "a velocity [m/s]"),
        ("wall_damping", "4.582 m/s", "kg/s", "a velocity [m/s]", "a damping coefficient [kg/s]"),
        ("force", "3 GPa", "N", "a pressure [Pa]", "a force [N]"),
        ("restitution", "3 mm", "1", "a length [m]", "dimensionless [1]"),
        ("density", "7.8 g", "kg/m^3", "a mass [kg]", "a density [kg/m^3]"),
        ("t_end", "1.5 Hz", "s", "a frequency [Hz]", "a time [s]"),
    ],
)
def test_dimension_errors_name_option_and_both_dimensions(name: str, text: str, unit: str, found: str,
                                                           wanted: str) -> None:
    with pytest.raises(ValueError) as info:
        parse_quantity(text, unit, name)
    message = str(info.value)
    assert message.startswith(f"{name}: {text!r} is {found}, expected {wanted}")


def test_dimension_error_message_exact() -> None:
    with pytest.raises(ValueError, match=r"^t_end: '1\.5mm' is a length \[m\], expected a time \[s\]$"):
        parse_quantity("1.5mm", "s", "t_end")


@pytest.mark.parametrize(("text", "expected"), [("1MN", 1e6), ("1mN", 1e-3), ("1 MN", 1e6), ("1 mN", 1e-3)])
def test_prefixes_are_case_sensitive(text: str, expected: float) -> None:
    assert parse_quantity(text, "N", "force") == expected


@pytest.mark.parametrize("text", ["1.5MS", "1.5 MS"])
def test_megasiemens_is_not_a_time(text: str) -> None:
    with pytest.raises(ValueError) as info:
        parse_quantity(text, "s", "t_end")
    message = str(info.value)
    assert message.startswith(f"t_end: {text!r} is ")
    assert "megasiemens" in message and "expected a time [s]" in message
    assert "'ms'" in message  # the case hint


@pytest.mark.parametrize(
    ("text", "unit", "hint"),
    [("200gpa", "Pa", "'GPa'"), ("200pa", "Pa", "'Pa'"), ("2 kn", "N", "'kN'"), ("3 MPA", "Pa", "'MPa'"),
     ("5 KG/S", "kg/s", "'kg/s'")],
)
def test_wrong_case_gets_a_hint(text: str, unit: str, hint: str) -> None:
    with pytest.raises(ValueError, match="case-sensitive") as info:
        parse_quantity(text, unit, "opt")
    assert f"did you mean {hint}" in str(info.value)


@pytest.mark.parametrize("text", ["1.5pa", "2 a", "3Ma"])
def test_years_are_refused(text: str) -> None:
    """pint reads the lowercase "pa" as a picoyear; a typo of Pa must not become a time."""
    with pytest.raises(ValueError, match=r"^t_end: unit .* means \w*year, which is not accepted"):
        parse_quantity(text, "s", "t_end")


@pytest.mark.parametrize(
    ("value", "unit", "expected"),
    [(4.76e-3, "m", 4.76e-3), (20, "1", 20.0), (0, "s", 0.0), (-1.5, "N", -1.5), (2e11, "Pa", 2e11),
     ("4.76e-3", "m", 4.76e-3), ("1e-3", "s", 1e-3), ("200e9", "Pa", 200e9), (" 20 ", "1", 20.0), ("-0.5", "N", -0.5),
     (np.float64(1.5e-3), "s", 1.5e-3), (np.int64(7), "1", 7.0), ("1e-3", "kg/s", 1e-3)],
)
def test_plain_numbers_are_si_unchanged(value: object, unit: str, expected: float) -> None:
    out = parse_quantity(value, unit, "opt")
    assert out == expected
    assert type(out) is float


@pytest.mark.parametrize("value", [True, False, np.bool_(True)])
def test_bool_refused(value: object) -> None:
    with pytest.raises(ValueError, match=r"^opt: expected a number or text, got the bool"):
        parse_quantity(value, "m", "opt")


@pytest.mark.parametrize("value", [None, [1.0], b"6.35mm"])
def test_other_types_refused(value: object) -> None:
    with pytest.raises(ValueError, match=r"^opt: expected a number or text, got "):
        parse_quantity(value, "m", "opt")


@pytest.mark.parametrize("text", ["abc", "", "   ", "mm", "e3", "one mm", "--3"])
def test_garbage_text_refused(text: str) -> None:
    with pytest.raises(ValueError) as info:
        parse_quantity(text, "m", "bead_radius")
    assert str(info.value) == (f"bead_radius: cannot read {text!r} as a number (SI [m], or with a unit suffix "
                               f"such as 6.35mm)")


def test_unknown_unit() -> None:
    with pytest.raises(ValueError, match=r"^wall_modulus: unknown unit 'xyz' in '3xyz'$"):
        parse_quantity("3xyz", "Pa", "wall_modulus")


@pytest.mark.parametrize("text", ["3m/", "3 m * 2", "3 /s", "3 m**"])
def test_malformed_unit(text: str) -> None:
    with pytest.raises(ValueError, match=r"^opt: cannot read the unit "):
        parse_quantity(text, "m", "opt")


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e400", "1e400mm", math.nan, math.inf, np.float64("nan")])
def test_non_finite_refused(value: object) -> None:
    with pytest.raises(ValueError, match=r"^opt: .* is not a finite number$") as info:
        parse_quantity(value, "m", "opt")
    assert "np." not in str(info.value)


def test_unknown_target_unit_is_refused_even_for_numbers() -> None:
    with pytest.raises(ValueError, match=r"^opt: unknown SI unit 'mm' for the option"):
        parse_quantity(1.0, "mm", "opt")


@pytest.mark.parametrize(
    ("value", "unit"),
    [("1.5mm", "s"), ("1.5MS", "s"), ("3xyz", "Pa"), ("abc", "m"), (True, "m"), ("3m/", "m"), ("200pa", "Pa"),
     ("1 'a\nb'", "m"), ("1 m\nm", "m"), ("abc\ndef", "m"), (np.float64("nan"), "s"), ("5 kg/S", "kg/s"),
     ("1 degC", "1"), (None, "s"), ("1.5pa", "s"), (1.0, "zz")],
)
def test_errors_are_one_line_starting_with_the_name(value: object, unit: str) -> None:
    with pytest.raises(ValueError) as info:
        parse_quantity(value, unit, "opt")
    message = str(info.value)
    assert message.startswith("opt: ")
    assert "\n" not in message and "\r" not in message
    assert "np.float64" not in message and "numpy" not in message


def test_cached_unit_errors_carry_each_call_s_own_name_and_text() -> None:
    for name, text in [("t_end", "1.5mm"), ("dt", "2.5mm"), ("t_end", "1.5mm")]:
        with pytest.raises(ValueError) as info:
            parse_quantity(text, "s", name)
        assert str(info.value) == f"{name}: {text!r} is a length [m], expected a time [s]"


def test_one_registry_per_process() -> None:
    parse_quantity("1 in", "m", "opt")
    first = units._REGISTRY
    assert first is not None
    parse_quantity("1 min", "s", "opt")
    assert units._REGISTRY is first


def test_plain_number_does_not_import_pint() -> None:
    code = ("import granwave.core.units as u, sys; u.parse_quantity('1e-3','s','t'); u.parse_quantity(2.0,'m','x'); "
            "u.format_quantity(1e-3, 's'); u.dimension_name('m'); print('pint' in sys.modules); "
            "u.parse_quantity('1 ms','s','t'); u.parse_quantity('200GPa','Pa','E'); u.parse_quantity('45g','kg','m'); "
            "print('pint' in sys.modules); u.parse_quantity('1 min','s','t'); print('pint' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    # a prefix and the option's own unit are read without pint; another unit imports it (the check works)
    assert out.stdout.split() == ["False", "False", "True"]


@pytest.mark.parametrize(("text", "unit"), sorted(units._PLAIN))
def test_units_read_without_pint_are_read_as_pint_reads_them(text, unit) -> None:
    power = units._PLAIN[(text, unit)]
    assert units._pint_factor(text, unit) == (10.0**power, power)
    assert parse_quantity(f"1.25{text}", unit, "x") == float(f"1.25e{power}")


@pytest.mark.parametrize(
    ("value", "unit", "text"),
    [
        (1.234e-3, "s", "1.234 ms"),
        (1.55e-4, "s", "155.0 µs"),
        (8.34e-6, "m", "8.340 µm"),
        (123.4, "N", "123.4 N"),
        (0.7012, "1", "0.7012"),
        (2e11, "Pa", "200.0 GPa"),
        (4.582, "kg/s", "4.582 kg/s"),
        (0.4429, "m/s", "0.4429 m/s"),
        (6.35e-3, "m", "6.350 mm"),
        (1.5e-3, "s", "1.500 ms"),
        (9.99996e-4, "s", "1.000 ms"),  # rounding carries into the next prefix
        (999.95, "N", "1.000 kN"),
        (-3.2e-9, "m", "-3.200 nm"),
        (20, "1", "20.00"),
        (7800.0, "kg/m^3", "7800 kg/m^3"),
        (0.045, "kg", "0.04500 kg"),
        (1.2e-7, "kg/s", "1.200e-07 kg/s"),
        (123456.0, "1", "1.235e+05"),
        (1e-20, "m", "1.000e-20 m"),
        (0.0, "s", "0 s"),
        (0.0, "1", "0"),
        (None, "s", "\u2014"),
        (math.nan, "s", "nan"),
        (np.float64("nan"), "m", "nan"),
        (math.inf, "s", "inf"),
        (np.float64(1.55e-4), "s", "155.0 µs"),
    ],
)
def test_format_quantity(value: float | None, unit: str, text: str) -> None:
    assert format_quantity(value, unit) == text


@pytest.mark.parametrize(("digits", "text"), [(1, "1 ms"), (2, "1.2 ms"), (6, "1.23457 ms")])
def test_format_quantity_digits(digits: int, text: str) -> None:
    assert format_quantity(1.234567e-3, "s", digits) == text


def test_format_quantity_digits_must_be_positive() -> None:
    with pytest.raises(ValueError, match="digits"):
        format_quantity(1.0, "s", 0)


@pytest.mark.parametrize(
    ("value", "unit"),
    [(1.234e-3, "s"), (1.55e-4, "s"), (8.34e-6, "m"), (2e11, "Pa"), (4.582, "kg/s"), (0.4429, "m/s"), (123.4, "N"),
     (7.5e-12, "s"), (3.3e4, "Hz"), (0.7012, "1"), (1.2e-7, "kg/s")],
)
def test_format_then_parse_round_trips(value: float, unit: str) -> None:
    assert parse_quantity(format_quantity(value, unit), unit, "opt") == pytest.approx(value, rel=1e-12)


@pytest.mark.parametrize(
    ("unit", "name"),
    [("m", "length"), ("s", "time"), ("Pa", "pressure"), ("m/s", "velocity"), ("kg/s", "damping coefficient"),
     ("N", "force"), ("kg", "mass"), ("1", "dimensionless"), ("kg/m^3", "density"), ("Hz", "frequency"),
     ("m/s^2", "acceleration"), ("J", "energy"), ("V/N", "sensitivity"), ("N/m", "stiffness")],
)
def test_dimension_name(unit: str, name: str) -> None:
    assert dimension_name(unit) == name


def test_dimension_name_unknown_unit() -> None:
    with pytest.raises(ValueError, match="unknown SI unit 'furlong'"):
        dimension_name("furlong")


@pytest.mark.parametrize("unit", ["m", "s", "Pa", "m/s", "kg/s", "N", "kg", "kg/m^3", "1", "V/N", "Hz", "m/s^2", "J"])
def test_every_option_unit_parses_its_own_spelling(unit: str) -> None:
    text = "2" if unit == "1" else f"2 {unit}"
    assert parse_quantity(text, unit, "opt") == 2.0
