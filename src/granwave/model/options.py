"""How a run is integrated and recorded, written once: :class:`RunOptions`.

Every field carries its unit, default and help text (:func:`option_info`). The command line
(``granwave simulate --t-end ...``), the run and sweep files (``t_end = "1.5ms"``) and the sweep
axes (``"t_end" = [...]``) are derived from these fields, so a default exists in one place only.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
from dataclasses import dataclass, field
from typing import Any

from granwave.core.errors import InputError, show
from granwave.core.units import STANDARD_GRAVITY, parse_quantity

#: the integrators a run can name; "auto" picks the fastest one that supports the medium
METHOD_NAMES = ("auto", "verlet", "rk4")
#: what a sensor measures (:mod:`granwave.results.sensors`)
SENSOR_KINDS = ("force", "velocity", "acceleration", "base-force")


@dataclass(frozen=True)
class OptionInfo:
    """What the front ends need to know of an option: unit, help, allowed choices."""

    name: str
    default: Any
    unit: str  # SI unit ("1": dimensionless, "": not a quantity)
    help: str
    choices: tuple[str, ...] = ()
    #: the command-line flag and file key where it differs from the field name
    flag: str = ""

    @property
    def key(self) -> str:
        """The name in run files and on the command line (with ``-`` for ``_`` there)."""
        return self.flag or self.name


def _opt(default, unit: str, help: str, choices: tuple[str, ...] = (), flag: str = ""):
    return field(default=default, metadata={"unit": unit, "help": help, "choices": choices,
                                            "flag": flag})


def _scalar(value):
    """A NumPy scalar as the Python number it holds (anything else unchanged)."""
    return value.item() if getattr(value, "ndim", None) == 0 and hasattr(value, "item") else value


def _number(name: str, value, unit: str, *, allow_zero: bool = False,
            upper: float | None = None) -> float:
    if isinstance(value, str):  # "1.5ms": a unit of the option's dimension
        value = parse_quantity(value, unit or "1", name)
    value = _scalar(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{name} must be a number in {unit or 'SI'}, got {show(value)}")
    x = float(value)
    low = ">= 0" if allow_zero else "> 0"
    if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        rng = f"{low} {unit}".strip() if upper is None else f"in ({0}, {upper:g}]"
        raise InputError(f"{name} must be {rng}, got {x!r}")
    if upper is not None and x > upper:
        raise InputError(f"{name} must be <= {upper:g}, got {x!r}")
    return x


@dataclass(frozen=True)
class RunOptions:
    """Options of one run of :func:`granwave.simulate` (SI units; validated on construction).

    Examples
    --------
    >>> RunOptions(t_end=1e-3).replace(method="verlet").t_end
    0.001
    """

    t_end: float = _opt(1.5e-3, "s", "simulated time after the impact")
    dt: float | None = _opt(None, "s", "fixed time step (default: automatic, from accuracy)")
    accuracy: float = _opt(1e-4, "1", "target error of the sensor force relative to its peak, "
                                      "for the automatic step (0 < accuracy <= 0.1)")
    output_interval: float | None = _opt(None, "s", "sampling interval of the outputs "
                                                    "(default 0.5 µs, or t_end / 200 if smaller)")
    sensors: tuple[int, ...] = _opt((7,), "", "instrumented beads, 1-based from the struck end "
                                               "(striker not counted)", flag="sensor")
    gravity: float = _opt(STANDARD_GRAVITY, "m/s^2", "gravity along the chain, toward the "
                                                     "medium (0: none)")
    initial: str = _opt("static", "", "initial state: beads settled under gravity and "
                                      "precompression, or every contact at zero overlap",
                        ("static", "touching"))
    precompression: float = _opt(0.0, "N", "static force on bead 1")
    clip: bool = _opt(True, "", "a dashpot never pulls (F = max(A d^1.5 + gamma d', 0)); "
                                "false: the literal Eq. (1)")
    record: str = _opt("sensors", "", "record the sensors, the last bead, their contacts and the "
                                      "medium, or every bead and contact and the energies",
                       ("sensors", "all"))
    method: str = _opt("auto", "", "integrator: auto (the fastest that supports the medium), "
                                   "verlet (2nd order, every medium) or rk4 (4th order)",
                       METHOD_NAMES)
    sensor_kind: str = _opt("force", "", "what the sensors measure: the mean contact force on the "
                                         "bead [N], its velocity [m/s], its acceleration [m/s^2] "
                                         "or the force under the medium [N]", SENSOR_KINDS)

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "t_end", _number("t_end", self.t_end, "s"))
        if self.dt is not None:
            s(self, "dt", _number("dt", self.dt, "s"))
        s(self, "accuracy", _number("accuracy", self.accuracy, "", upper=0.1))
        if self.output_interval is not None:
            s(self, "output_interval", _number("output_interval", self.output_interval, "s"))
        s(self, "sensors", _sensors(self.sensors))
        g = self.gravity
        if type(g).__name__ in ("bool", "bool_"):  # Python or NumPy bool
            g = STANDARD_GRAVITY if g else 0.0
        s(self, "gravity", _number("gravity", g, "m/s^2", allow_zero=True))
        s(self, "precompression", _number("precompression", self.precompression, "N",
                                          allow_zero=True))
        if not isinstance(self.clip, bool):
            raise InputError(f"clip must be true or false, got {self.clip!r}")
        for name, f in _FIELDS.items():  # (every field with choices: initial, record, method, ...)
            choices = f.metadata["choices"]
            value = getattr(self, name)
            if choices and value not in choices:
                raise InputError(f"{name} must be one of {', '.join(choices)}, got {show(value)}")

    def replace(self, **changes) -> RunOptions:
        """A copy with some fields changed (unknown names are an error naming them)."""
        if changes.keys() - _FIELDS.keys():
            raise _unknown_options(changes)
        try:  # (sweeps ask the same change of the same options for every point; the key has
            # the types: True, 1 and 1.0 are equal but mean different things here)
            return _replaced(self, tuple(sorted((k, type(v), v) for k, v in changes.items())))
        except TypeError:  # an unhashable value (a list): validated afresh
            return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (lists for tuples), the form of the run files."""
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in dataclasses.asdict(self).items()}


def _sensors(value) -> tuple[int, ...]:
    value = _scalar(value)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = (value,)
    try:
        items = [_scalar(s) for s in value]
    except TypeError:
        raise InputError(f"sensors must be bead numbers, got {show(value)}") from None
    out = []
    for s in items:
        if isinstance(s, bool) or not isinstance(s, (int, float)) or int(s) != s:
            raise InputError(f"sensors must be bead numbers (integers), got {show(s)}")
        out.append(int(s))
    repeated = sorted({s for s in out if out.count(s) > 1})
    if repeated:
        raise InputError(f"sensors: bead {', '.join(map(str, repeated))} given more than once")
    return tuple(out)


_FIELDS = {f.name: f for f in dataclasses.fields(RunOptions)}


def check_sensor_list(sensors: tuple[int, ...], n_beads: int, record: str = "sensors", *,
                      key: str = "sensors") -> None:
    """Refuse an empty sensor list on a chain of beads, where the run would record no sensor and
    give no wave metric (a run file's ``sensor = []``, the API's ``sensors=()``: one check).

    With ``record="all"`` every bead and contact is recorded and no sensor is a choice (the
    paper's Fig. 5 study takes it); a chain of 0 beads has no sensor. ``key``: the name as the user
    typed it (``sensor`` in a run file, ``sensors`` in the API).
    """
    if n_beads > 0 and not sensors and record != "all":
        raise InputError(f"{key}: an empty list records no sensor (no wave metrics); give bead "
                         f"numbers 1..{n_beads}, leave {key} out (bead 7), or record='all' to "
                         "record every bead and contact without sensors")


def _unknown_options(names) -> InputError:
    unknown = sorted(set(names) - set(_FIELDS))
    close = {u: difflib.get_close_matches(u, list(_FIELDS), n=1, cutoff=0.6) for u in unknown}
    hint = "".join(f" (did you mean {c[0]}?)" for c in close.values() if c)
    return InputError(f"unknown run option(s) {', '.join(unknown)}{hint}; known: {', '.join(_FIELDS)}")


def _checked_init(init):
    """The dataclass ``__init__`` of RunOptions, an unknown keyword an InputError naming it."""
    @functools.wraps(init)
    def __init__(self, *args, **kwargs):
        try:
            init(self, *args, **kwargs)
        except TypeError as e:  # (only the call itself: __post_init__ raises InputError)
            if kwargs.keys() - _FIELDS.keys():
                raise _unknown_options(kwargs) from None
            raise InputError(f"RunOptions: {e}") from None

    return __init__


RunOptions.__init__ = _checked_init(RunOptions.__init__)  # type: ignore[method-assign]


def _document(cls) -> None:
    """Append the fields (unit, default, help: the metadata) to the class docstring."""
    lines = ["", "    Attributes", "    ----------"]
    for f in dataclasses.fields(cls):
        unit = f.metadata["unit"]
        unit = f" [{unit}]" if unit not in ("", "1") else ""
        choices = f" ({' | '.join(f.metadata['choices'])})" if f.metadata["choices"] else ""
        lines += [f"    {f.name}{unit}", f"        {f.metadata['help']}{choices}; default "
                                          f"{f.default!r}."]
    cls.__doc__ = (cls.__doc__ or "").rstrip() + "\n" + "\n".join(lines) + "\n"


_document(RunOptions)


@functools.lru_cache(maxsize=512)
def _replaced(options: RunOptions, changes: tuple) -> RunOptions:
    return dataclasses.replace(options, **{k: v for k, _, v in changes})


def option_info() -> tuple[OptionInfo, ...]:
    """Unit, default, help and choices of every :class:`RunOptions` field, in order."""
    return tuple(OptionInfo(f.name, f.default, f.metadata["unit"], f.metadata["help"],
                            f.metadata["choices"], f.metadata["flag"])
                 for f in dataclasses.fields(RunOptions))


def split_overrides(overrides: dict) -> tuple[dict, dict]:
    """(the RunOptions fields, the rest) of a keyword dictionary."""
    mine = {k: v for k, v in overrides.items() if k in _FIELDS}
    return mine, {k: v for k, v in overrides.items() if k not in _FIELDS}


__all__ = ["METHOD_NAMES", "OptionInfo", "SENSOR_KINDS", "RunOptions", "STANDARD_GRAVITY", "check_sensor_list",
           "option_info", "split_overrides"]
