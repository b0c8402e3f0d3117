"""One row of the vocabulary: :class:`Quantity` (and the :class:`Widget` that edits it)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from granwave.core.errors import InputError
from granwave.core.validation import finite

#: ``setter(run, value, materials) -> run``: a new :class:`granwave.config.Run` with the value set
Setter = Callable[[Any, object, Any], Any]
#: ``getter(run) -> value``: the value a run holds (None where it holds none)
Getter = Callable[[Any], Any]


@dataclass(frozen=True)
class Widget:
    """How the explore page edits a quantity: a widget kind, its label and its range.

    ``kind``: slider | int | float | select | checkbox | text. ``exponent``: the page shows the SI
    value times 10^-exponent (-3: mm or ms, 9: GPa). ``attr``: the page's attribute name
    ``w_ATTR`` (default the run-file key).
    """

    kind: str
    label: str
    start: float | None = None
    end: float | None = None
    step: float | None = None
    exponent: int = 0
    attr: str = ""
    options: dict | None = None  # other keyword arguments of the Panel widget

    def to_page(self, si_value: float) -> float:
        """The value shown for ``si_value`` (rounded to 12 digits: no binary noise)."""
        return float(f"{float(si_value) / 10.0 ** self.exponent:.12g}")

    def to_si(self, shown: float) -> float:
        """The SI value of a shown value, without binary noise (4.76 mm -> 0.00476)."""
        return float(f"{float(shown)!r}e{self.exponent}")


@dataclass(frozen=True)
class Quantity:
    """One quantity of a run, spelled once.

    ``path``: its dotted path on the models (sweep axes, fit unknowns: ``medium.youngs_modulus``;
    a structural option keeps its key as path: ``wall``, ``layers``); ``key``: its run-file key
    and command-line name (``wall_modulus``; ``--wall-modulus``), "" for a path only; ``unit``: SI
    ("1" dimensionless, "" none); ``kind``: float | int | str | bool | material | sensors |
    gravity; ``help``: the command line's and the run file's text; ``label``: the short text of
    plots, sweep coordinates and tables; ``low`` / ``high``: the allowed range (``low_open``:
    ``> low`` rather than ``>= low``); ``setter`` / ``getter`` on a :class:`granwave.config.Run`;
    ``order`` of the setters (0: structure, 1: values, 2: moduli, applied last); ``field``: the
    :class:`granwave.RunOptions` field of a run option; ``attr``: the key of the run's ``config``
    attribute (JSON) where it differs from ``key``.
    """

    path: str
    key: str = ""
    unit: str = ""
    kind: str = "float"
    help: str = ""
    label: str = ""
    default: Any = None
    choices: tuple[str, ...] = ()
    low: float | None = None
    high: float | None = None
    low_open: bool = True
    setter: Setter | None = None
    getter: Getter | None = None
    order: int = 1
    field: str = ""
    attr: str = ""
    widget: Widget | None = None

    @property
    def flag(self) -> str:
        """The command-line flag (``--wall-modulus``); "" for a path only."""
        return "--" + self.key.replace("_", "-") if self.key else ""

    @property
    def json_key(self) -> str:
        """The key of this quantity in a result's ``config`` attribute (JSON) and the CLI's JSON."""
        return self.attr or self.field or self.key or self.path

    @property
    def group(self) -> str:
        """model (what is simulated) | run (a :class:`granwave.RunOptions` field) | path."""
        return "run" if self.field else ("model" if self.key else "path")

    @property
    def range_text(self) -> str:
        """The allowed range in words: ``> 0``, ``>= 0``, ``in (0, 0.1]``; "" where unbounded."""
        if self.low is None and self.high is None:
            return ""
        if self.high is None:
            return f"{'>' if self.low_open else '>='} {self.low:g}"
        if self.low is None:
            return f"<= {self.high:g}"
        return f"in {'(' if self.low_open else '['}{self.low:g}, {self.high:g}]"

    def check(self, value: float, name: str | None = None) -> float:
        """``value`` if it lies in the range, else an :class:`InputError` naming ``name``."""
        x = float(value)
        low_bad = self.low is not None and (x <= self.low if self.low_open else x < self.low)
        high_bad = self.high is not None and x > self.high
        if math.isnan(x) or low_bad or high_bad:
            unit = f" {self.unit}" if self.unit not in ("", "1") else ""
            raise InputError(f"{name or self.key or self.path} must be {self.range_text}{unit}, "
                             f"got {value!r}")
        finite(name or self.key or self.path, x)  # (beyond any physical value: a unit slip)
        return value


__all__ = ["Getter", "Quantity", "Setter", "Widget"]
