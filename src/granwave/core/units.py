"""Physical quantities as options are written: ``"6.35mm"``, ``"1.5 ms"``, ``"200GPa"`` -> SI floats, and back.

:func:`parse_quantity` reads an option value (a number already in SI, or text with an optional unit)
and returns it in the SI unit the option is expressed in, checking the dimension: ``"1.5mm"`` is
refused for a time. :func:`format_quantity` writes an SI value for people (``"155.0 µs"``);
:func:`dimension_name` names what a unit measures (``"m/s"`` -> ``"velocity"``).

The unit part is read by `pint <https://pint.readthedocs.io>`_, so prefixes and compound units
(``"mm/s"``, ``"g/cm^3"``, ``"N/m"``) work without a table of suffixes here. Unit symbols are
case-sensitive, as in SI: ``"1MN"`` is a meganewton, ``"1mN"`` a millinewton, and ``"1.5MS"``
(megasiemens) is not a time. Micro is ``µ`` (U+00B5), ``μ`` (U+03BC) or ``u``: ``"10um"`` works.

Cost. pint is imported, and its registry built, only when a string carries a unit; numbers and
plain numeric strings never import it. One registry is kept per process. Measured here (Python 3.11,
pint 0.25.3, a shared 2-core machine, best of 5): ``import pint`` takes 0.28 s on its own
(0.08 s when numpy and dask are already loaded, as they are once granwave is imported); building
the registry from pint's definition files takes 0.16-0.23 s, and 0.05 s with pint's disk cache
(``cache_folder=":auto:"``, ~220 kB under the user's cache folder; the first, cache-filling build
0.21 s). The cache is used, and if it cannot be set up the registry is built without it. Within
granwave the first value with a unit thus costs ~0.15 s; later ones ~250 us for a new unit text and
~4 us for one seen before (conversion factors are cached per unit text and option unit).

Refused although pint knows them: the year and its multiples (``a``, so the lowercase ``"pa"`` is a
picoyear, not a pascal). Other pint units are accepted when their dimension fits (``"2in"`` for a
length, ``"70%"`` for a dimensionless option). No option is a temperature, so units with an offset
(``degC``) never fit.
"""

from __future__ import annotations

import difflib
import functools
import math
import numbers
import re
import threading
from decimal import Decimal
from typing import Any

from granwave.core.errors import InputError

#: Standard gravity [m/s^2].
STANDARD_GRAVITY = 9.80665

#: SI unit of an option -> what it measures
_DIMENSIONS: dict[str, str] = {
    "1": "dimensionless",
    "m": "length",
    "s": "time",
    "kg": "mass",
    "Pa": "pressure",
    "N": "force",
    "J": "energy",
    "Hz": "frequency",
    "m/s": "velocity",
    "m/s^2": "acceleration",
    "kg/s": "damping coefficient",
    "kg/(s m^0.5)": "Kuwabara-Kono damping coefficient",
    "s/m": "Hunt-Crossley damping coefficient",
    "kg/m^3": "density",
    "N/m": "stiffness",
    "V/N": "sensitivity",
}

#: units that take an SI prefix when formatted; all others are written as they are
_PREFIXABLE = frozenset({"m", "s", "Pa", "N", "J", "Hz"})

#: engineering exponent -> SI prefix symbol (micro is U+00B5, the micro sign)
_PREFIXES: dict[int, str] = {
    -15: "f", -12: "p", -9: "n", -6: "\u00b5", -3: "m", 0: "", 3: "k", 6: "M", 9: "G", 12: "T", 15: "P",
}

#: an example of a number with a unit suffix, per SI unit, for error messages
_EXAMPLES: dict[str, str] = {
    "m": "6.35mm", "s": "1.5ms", "kg": "45g", "Pa": "200GPa", "N": "1.2kN", "J": "3mJ", "Hz": "20kHz",
    "m/s": "0.443m/s", "m/s^2": "9.81m/s^2", "kg/s": "4.582kg/s", "s/m": "0.3s/m", "kg/m^3": "7.8g/cm^3", "1": "70%",
}

#: pint base units refused although pint defines them: typo traps for this domain
_REFUSED_BASES = frozenset({"year"})

_NUMBER_PREFIX = re.compile(r"([-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?)(.*)", re.DOTALL)

_registry_lock = threading.Lock()
_REGISTRY: Any = None  # pint.UnitRegistry, built on first need (see _registry)
_DIMENSION_NAMES: dict[Any, str] = {}  # pint dimensionality -> name, filled with the registry


def dimension_name(unit: str) -> str:
    """What an SI unit measures.

    Parameters
    ----------
    unit
        One of the SI units options are expressed in: ``"m"``, ``"s"``, ``"Pa"``, ``"m/s"``,
        ``"kg/s"``, ``"N"``, ``"kg"``, ``"kg/m^3"``, ``"1"``, ``"V/N"``, ``"Hz"``, ``"m/s^2"``,
        ``"J"`` (or ``"N/m"``).

    Returns
    -------
    str
        ``"length"``, ``"time"``, ``"pressure"``, ``"velocity"``, ``"damping coefficient"``
        (mass per time), ``"force"``, ``"mass"``, ``"density"``, ``"dimensionless"``,
        ``"sensitivity"`` (voltage per force), ``"frequency"``, ``"acceleration"``, ``"energy"``,
        ``"stiffness"``.

    Raises
    ------
    ValueError
        For any other unit.
    """
    try:
        return _DIMENSIONS[unit]
    except KeyError:
        raise InputError(f"unknown SI unit {unit!r}; known: {', '.join(_DIMENSIONS)}") from None


def parse_quantity(value: object, unit: str, name: str) -> float:
    """An option value as a float in the SI unit `unit`.

    Parameters
    ----------
    value
        A number, taken as already in `unit`; or text: a plain number (``"4.76e-3"``, also in
        `unit`) or a number with a unit (``"6.35mm"``, ``"1.5 ms"``, ``"200GPa"``, ``"0.443m/s"``,
        ``"7.8g/cm^3"``). Unit symbols are case-sensitive (``"MN"`` is mega-, ``"mN"`` milli-).
    unit
        The SI unit the option is expressed in (see :func:`dimension_name`).
    name
        The option's name, the start of every error message.

    Returns
    -------
    float
        The value in `unit`. A number with a power-of-ten prefix is scaled exactly
        (``"6.35mm"`` gives the float ``6.35e-3``).

    Raises
    ------
    ValueError
        One line starting with ``name:``, for a bool or other non-number, text that is not a
        number, a non-finite value, an unknown or malformed unit, or a unit of another dimension
        (``"t_end: '1.5mm' is a length [m], expected a time [s]"``).
    """
    _describe(unit, name)  # checks `unit` even where the value is a number
    if isinstance(value, bool) or (type(value).__module__ == "numpy" and type(value).__name__ in ("bool", "bool_")):
        raise InputError(f"{name}: expected a number or text, got the bool {value}")
    if isinstance(value, numbers.Real):
        return _finite(float(value), name, value)
    if not isinstance(value, str):
        raise InputError(f"{name}: expected a number or text, got {type(value).__name__}")
    text = value.strip()
    try:
        number = float(text)  # a plain number: no pint
    except ValueError:
        pass
    else:
        return _finite(number, name, value)
    m = _NUMBER_PREFIX.fullmatch(text)
    if m is None:
        example = _EXAMPLES.get(unit, "6.35mm")
        raise InputError(f"{name}: cannot read {value!r} as a number (SI [{unit}], or with a unit suffix "
                         f"such as {example})")
    number_text, unit_text = m.group(1), m.group(2).strip()
    return _finite(_convert(number_text, unit_text, unit, name, value), name, value)


def format_quantity(value: float | None, unit: str, digits: int = 4) -> str:
    """An SI value as text for people, with an engineering prefix and `digits` significant digits.

    Parameters
    ----------
    value
        The value in `unit`; None for an absent value.
    unit
        Its SI unit. ``m``, ``s``, ``Pa``, ``N``, ``J`` and ``Hz`` take a prefix from p to P
        (micro as ``µ``, U+00B5); other units (``kg``, ``kg/s``, ``m/s``, ...) are written as
        they are, and ``"1"`` (dimensionless) is not written.
    digits
        Significant digits, at least 1.

    Returns
    -------
    str
        ``"1.234 ms"``, ``"155.0 µs"``, ``"200.0 GPa"``, ``"4.582 kg/s"``, ``"0.7012"``; ``"0 s"``
        for zero; ``"—"`` (an em dash) for None; ``"nan"``, ``"inf"``, ``"-inf"`` for non-finite
        values. Values outside the prefixes' range, and values without a prefix below 1e-3 or from
        1e5 on, are written in exponent form (``"1.200e-07 kg/s"``).
    """
    if digits < 1:
        raise InputError(f"digits: expected at least 1, got {digits}")
    if value is None:
        return "\u2014"
    x = float(value)
    if not math.isfinite(x):
        return repr(x)
    suffix = "" if unit == "1" else " " + unit
    if x == 0.0:
        return "0" + suffix
    x = float(f"{x:.{digits - 1}e}")  # round first, so that 999.96 µs becomes 1.000 ms
    exponent = math.floor(math.log10(abs(x)))
    if unit in _PREFIXABLE:
        eng = 3 * (exponent // 3)
        if eng in _PREFIXES:
            mantissa = x / 10.0**eng
            return f"{mantissa:.{max(0, digits - 1 - (exponent - eng))}f} {_PREFIXES[eng]}{unit}"
    elif -3 <= exponent < 5:
        return f"{x:.{max(0, digits - 1 - exponent)}f}{suffix}"
    return f"{x:.{digits - 1}e}{suffix}"


# ---------------------------------------------------------------------------------------------- helpers


def _describe(unit: str, name: str) -> str:
    """``"a time [s]"`` for an option's SI unit; a one-line ValueError for an unknown one."""
    try:
        dim = _DIMENSIONS[unit]
    except KeyError:
        raise InputError(f"{name}: unknown SI unit {unit!r} for the option; known: "
                         f"{', '.join(_DIMENSIONS)}") from None
    return f"{_article(dim)} [{unit}]"


def _article(dim: str) -> str:
    if dim == "dimensionless":
        return dim
    return ("an " if dim[0] in "aeiou" else "a ") + dim


def _finite(number: float, name: str, given: object) -> float:
    if not math.isfinite(number):
        raise InputError(f"{name}: {_show(given)} is not a finite number")
    return number


def _show(given: object) -> str:
    """The value as the user gave it, on one line, without numpy reprs."""
    if isinstance(given, str):
        return repr(given)
    try:
        return repr(float(given))  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return type(given).__name__


def _registry() -> Any:
    """The process's pint UnitRegistry, imported and built on first use (disk-cached definitions)."""
    global _REGISTRY
    if _REGISTRY is None:
        with _registry_lock:
            if _REGISTRY is None:
                import pint  # (lazy: pint costs ~0.4 s at import; the first quantity with a unit loads it)

                try:
                    reg = pint.UnitRegistry(cache_folder=":auto:")
                except Exception:  # an unwritable cache folder, a stale cache: build without it
                    reg = pint.UnitRegistry()
                for unit, dim in _DIMENSIONS.items():
                    _DIMENSION_NAMES.setdefault(reg.parse_units(unit).dimensionality, dim)
                _REGISTRY = reg
    return _REGISTRY


class _BadUnit(Exception):
    """A unit text that cannot serve an option; ``message(given)`` is the error after ``name: ``."""

    def __init__(self, template: str) -> None:
        super().__init__(template)
        self.template = template  # with {given} for the option's text, which is not cached

    def message(self, given: str) -> str:
        return self.template.replace("\0given\0", repr(given))


def _convert(number_text: str, unit_text: str, unit: str, name: str, given: str) -> float:
    """``number_text`` ``unit_text`` converted to `unit` (pint), with one-line errors."""
    try:
        factor, power = _factor(unit_text, unit)
    except _BadUnit as exc:
        raise InputError(f"{name}: {exc.message(given)}") from None
    if power is not None:
        return float(Decimal(number_text).scaleb(power))  # exact: "6.35mm" -> 6.35e-3
    return float(number_text) * factor


#: SI prefixes read without pint, with their power of ten (micro as u, U+00B5 and U+03BC)
_PLAIN_PREFIXES = {"p": -12, "n": -9, "u": -6, "\u00b5": -6, "\u03bc": -6, "m": -3, "c": -2, "": 0, "k": 3,
                   "M": 6, "G": 9, "T": 12}
#: (unit text, option unit) -> power of ten, for a prefix and the option's own unit ("6.35mm" for a
#: length, "200GPa" for a pressure, "45g" for a mass): what pint gives them (tests/test_units.py
#: checks every entry against pint), without importing pint (~0.2-0.4 s) for the common case
_PLAIN: dict[tuple[str, str], int] = {
    **{(p + u, u): e for u in _PREFIXABLE for p, e in _PLAIN_PREFIXES.items()},
    **{(p + "g", "kg"): e - 3 for p, e in _PLAIN_PREFIXES.items() if e <= 3},
}


@functools.lru_cache(maxsize=512)
def _factor(unit_text: str, unit: str) -> tuple[float, int | None]:
    """The factor from `unit_text` to `unit`, and its power of ten where it is one; _BadUnit if none.

    A prefix and `unit` itself (:data:`_PLAIN`) are read without pint; other texts by pint.
    Cached: a pint parse and conversion take ~250 us, a cached look-up ~1 us (sweeps parse many values).
    """
    power = _PLAIN.get((unit_text, unit))
    if power is not None:
        return 10.0**power, power
    return _pint_factor(unit_text, unit)


def _pint_factor(unit_text: str, unit: str) -> tuple[float, int | None]:
    """:func:`_factor` by pint."""
    given = "\0given\0"  # placeholder, filled by _BadUnit.message
    reg = _registry()
    target = reg.parse_units(unit)
    try:
        parsed = reg.parse_units(unit_text)
    except Exception as exc:  # pint raises UndefinedUnitError, syntax errors, even AssertionError
        unknown = getattr(exc, "unit_names", None)
        if unknown:
            bad = unknown if isinstance(unknown, str) else unknown[0]
            raise _BadUnit(f"unknown unit {bad!r} in {given}{_hint(unit_text, unit)}") from None
        raise _BadUnit(f"cannot read the unit {unit_text!r} in {given}{_hint(unit_text, unit)}") from None
    for unit_name in parsed._units:
        for _prefix, base, _suffix in reg.parse_unit_name(unit_name):
            if base in _REFUSED_BASES:
                raise _BadUnit(f"unit {unit_text!r} in {given} means {unit_name}, which is not "
                               f"accepted{_hint(unit_text, unit)}")
    if parsed.dimensionality != target.dimensionality:
        found = _DIMENSION_NAMES.get(parsed.dimensionality)
        if found is not None:
            si = next(u for u, d in _DIMENSIONS.items() if d == found)
            what = f"{_article(found)} [{si}]"
        else:
            what = f"of dimension {parsed.dimensionality} ({unit_text!r} = {parsed})"
        raise _BadUnit(f"{given} is {what}, expected {_describe(unit, '')}{_hint(unit_text, unit)}")
    factor = float(reg.Quantity(1.0, parsed).to(target).magnitude)
    if factor > 0:
        power = round(math.log10(factor))
        if math.isclose(factor, 10.0**power, rel_tol=1e-12):
            return 10.0**power, power
    return factor, None


def _hint(unit_text: str, unit: str) -> str:
    """``"; did you mean 'GPa'?"`` when a spelling of `unit` is close to `unit_text`, else ``""``."""
    if unit in _PREFIXABLE or unit == "kg":
        base = "g" if unit == "kg" else unit
        candidates = [p + base for e, p in sorted(_PREFIXES.items(), key=lambda item: abs(item[0]))]
        candidates += [c.replace("\u00b5", "u") for c in candidates if "\u00b5" in c]
    else:
        candidates = [unit]
    same_letters = [c for c in candidates if c.lower() == unit_text.lower() and c != unit_text]
    same_letters.sort(key=lambda c: -sum(a == b for a, b in zip(c, unit_text, strict=True)))  # "MPA": MPa first
    if same_letters:
        return f"; did you mean {' or '.join(map(repr, same_letters[:2]))}? (unit symbols are case-sensitive)"
    close = difflib.get_close_matches(unit_text, candidates, n=1, cutoff=0.75)
    return f"; did you mean {close[0]!r}?" if close and close[0] != unit_text else ""
