"""Runs described by name: the options of the command line, the run files and the sweep ``[base]``.

One flat table of options describes a run: the *model* options of :data:`MODEL_OPTIONS` (what is
simulated: chain, striker, medium, damping) and the fields of :class:`granwave.RunOptions` (how it
is integrated and recorded). :func:`build_run` turns such a table into the model objects and the
run options of :func:`granwave.simulate`. The command line, the run files (``granwave simulate
RUN.toml``) and the sweep files all go through here, so every option means the same thing
everywhere; errors name the offending option and what is allowed. Quantities are SI floats or
strings with a unit (``"6.35mm"``), checked for their dimension (:mod:`granwave.core.units`).
The keys, units, kinds, defaults, help texts and ranges are the vocabulary's
(:mod:`granwave.vocabulary`). Reading a file never runs a simulation: :class:`Run` is a record
(:mod:`granwave.model.run`, run by ``granwave.simulate(run)``), and a material given by its
restitution is calibrated by the model's physics (:mod:`granwave.model.restitution`).

User materials (``[materials.NAME]`` in a file, or a ``materials`` mapping) can be used wherever a
built-in material name is.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from granwave.core.errors import InputError, show
from granwave.core.units import parse_quantity
from granwave.model.chain import Chain, Striker
from granwave.model.contact import LinearDashpot, dissipation_law
from granwave.model.materials import Material, MaterialTable
from granwave.model.media import Layer, LayeredStack, LumpedStack, Rod, Wall
from granwave.model.media.layered import parse_layers
from granwave.model.options import OptionInfo, RunOptions, check_sensor_list, option_info
from granwave.model.run import Run
from granwave.vocabulary import CONTACT_LAWS, by_key, quantities


@dataclass(frozen=True)
class ModelOption:
    """One option of what is simulated: name, default, SI unit, help, kind and choices."""

    name: str
    default: Any
    unit: str  # "" for non-quantities
    help: str
    kind: str = "float"  # float | int | str | bool | material
    choices: tuple[str, ...] = ()


#: the options that build the chain, the striker and the medium (defaults: the paper's set-up),
#: generated from the vocabulary (:mod:`granwave.vocabulary`: each quantity once)
MODEL_OPTIONS: tuple[ModelOption, ...] = tuple(
    ModelOption(q.key, q.default, q.unit, q.help, q.kind, q.choices)
    for q in quantities() if q.group == "model")
#: the run options by their file / command-line key (``sensor`` for the field ``sensors``)
_RUN: dict[str, OptionInfo] = {o.key: o for o in option_info()}
#: every option of a run table -> its default
DEFAULTS: dict[str, Any] = {**{o.name: o.default for o in MODEL_OPTIONS},
                            **{k: (list(o.default) if isinstance(o.default, tuple) else o.default)
                               for k, o in _RUN.items()}}
#: a bead radius above this [m] is almost certainly a unit slip (mm given as m)
LARGE_BEAD_RADIUS = 0.1


def option_unit(name: str) -> str:
    """SI unit of the option ``name`` ("" for non-quantities)."""
    q = by_key().get(name)
    return q.unit if q is not None else ""


def option_kind(name: str) -> str:
    """float | int | str | bool | material | sensors | gravity of an option."""
    q = by_key().get(name)
    return q.kind if q is not None else "float"


def _unknown(keys, where: str) -> None:
    bad = sorted(set(keys) - set(DEFAULTS))
    if not bad:
        return
    hints = []
    for b in bad:
        close = difflib.get_close_matches(b, list(DEFAULTS), n=1)
        hints.append(f"{b} (did you mean {close[0]}?)" if close else b)
    raise InputError(f"{where}unknown option(s) {', '.join(hints)}; known: {', '.join(DEFAULTS)}")


def _quantity(name: str, value) -> float:
    return parse_quantity(value, option_unit(name), name)


def _integer(name: str, value, low: int) -> int:
    if getattr(value, "ndim", None) == 0:  # a NumPy scalar
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise InputError(f"{name} must be an integer >= {low}, got {show(value)}")
    try:
        x = float(value)
    except ValueError:
        raise InputError(f"{name} must be an integer >= {low}, got {value!r}") from None
    if not math.isfinite(x) or int(x) != x or x < low:
        raise InputError(f"{name} must be an integer >= {low}, got {show(value)}")
    return int(x)


def _bool(name: str, value) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, str) and value.lower() in ("true", "false"):
        return value.lower() == "true"
    raise InputError(f"{name} must be true or false, got {show(value)}")


def _choice(name: str, value, choices) -> str:
    if value not in choices:
        raise InputError(f"{name} must be one of {', '.join(choices)}, got {show(value)}")
    return value


def user_materials(table: Mapping[str, Any] | None, where: str = "materials") -> dict[str, Material]:
    """``[materials.NAME]`` tables -> materials: density, youngs_modulus, poisson_ratio and
    ``wall_damping`` [kg/s] or ``restitution`` with ``restitution_speed`` [m/s] (the impact speed it
    was measured at, a 440C sphere of the paper's size, Eq. 16 inverted)."""
    if not table:
        return {}
    if not isinstance(table, Mapping):
        raise InputError(f"{where}: expected tables [materials.NAME]")
    out = {}
    required = ("density", "youngs_modulus", "poisson_ratio")
    allowed = (*required, "wall_damping", "restitution", "restitution_speed", "yield_strength", "description")
    units = {"density": "kg/m^3", "youngs_modulus": "Pa", "poisson_ratio": "1",
             "wall_damping": "kg/s", "restitution": "1", "restitution_speed": "m/s", "yield_strength": "Pa"}
    for name, row in table.items():
        w = f"{where}.{name}"
        if not isinstance(row, Mapping):
            raise InputError(f"{w}: expected a table with {', '.join(required)}")
        bad = sorted(set(row) - set(allowed))
        if bad:
            raise InputError(f"{w}: unknown key(s) {', '.join(bad)}; known: {', '.join(allowed)}")
        missing = [k for k in required if k not in row]
        if missing:
            raise InputError(f"{w}: missing {', '.join(missing)}")
        v = {k: parse_quantity(row[k], units[k], f"{w}.{k}") for k in units if k in row}
        if "wall_damping" in v and "restitution" in v:
            raise InputError(f"{w}: give wall_damping or restitution (+ restitution_speed), "
                             "not both")
        if "restitution" in v and "restitution_speed" not in v:
            raise InputError(f"{w}.restitution_speed: the impact speed [m/s] the restitution was "
                             "measured at is needed to calibrate gamma_w (Eq. 16)")
        if "restitution_speed" in v and "restitution" not in v:
            raise InputError(f"{w}.restitution_speed: only with restitution")
        try:
            mat = Material(str(name), v["density"], v["youngs_modulus"], v["poisson_ratio"],
                           restitution=v.get("restitution"), wall_damping=v.get("wall_damping"),
                           source="user-defined", long_name=str(row.get("description", "")),
                           yield_strength=v.get("yield_strength"))
        except ValueError as e:
            raise InputError(f"{w}: {e}") from None
        if mat.restitution is not None:
            from granwave.model.restitution import wall_damping_from_restitution  # (lazy: SciPy on first use)

            gamma = wall_damping_from_restitution(mat, restitution=mat.restitution,
                                                  speed=v["restitution_speed"])
            mat = replace(mat, wall_damping=float(gamma),
                          source=f"user-defined; gamma_w from e = {mat.restitution:g} at "
                                 f"{v['restitution_speed']:g} m/s (Eq. 16)")
        out[str(name)] = mat
    return out


def run_options_from(options: Mapping[str, Any]) -> RunOptions:
    """The :class:`RunOptions` of a run table (keys as in files; missing ones at their defaults)."""
    kw: dict[str, Any] = {}
    for key, info in _RUN.items():
        if options.get(key) is None:
            continue
        value = options[key]
        kind = by_key()[key].kind  # (the vocabulary's: sensors | gravity | bool | str | float)
        if kind == "sensors":
            value = [value] if isinstance(value, (int, str)) and not isinstance(value, bool) \
                else value
            if not isinstance(value, (list, tuple)):
                raise InputError(f"sensor: expected bead numbers, got {show(value)}")
            value = tuple(_integer("sensor", s, 1) for s in value)
        elif kind == "gravity":
            if isinstance(value, bool):
                pass
            elif isinstance(value, str) and value.lower() in ("true", "false"):
                value = value.lower() == "true"
            else:
                value = parse_quantity(value, "m/s^2", "gravity")
        elif kind == "bool":
            value = _bool(key, value)
        elif kind == "float":  # (a quantity of the option's unit; "1": a plain number)
            value = parse_quantity(value, info.unit or "1", key)
        kw[info.name] = value
    return RunOptions(**kw)


def build_run(options: Mapping[str, Any], materials: Mapping[str, Material] | None = None) -> Run:
    """Turn a run table (see :data:`DEFAULTS`) into models and run options.

    Keys with the value None are taken as not given. ``materials``: user materials by name.
    """
    _unknown(options, "")
    given = {k: v for k, v in options.items() if v is not None}
    o = {**DEFAULTS, **given}
    table = MaterialTable(materials)
    q = {k: (_quantity(k, o[k]) if o[k] is not None else None)
         for k in ("length", "radius", "wall_modulus", "bead_radius", "drop_height", "velocity")}
    laws = {k: _choice(f"{k}_law", o[f"{k}_law"], CONTACT_LAWS) for k in ("chain", "wall")}
    for k in ("chain", "wall"):
        name, key = laws[k], f"{k}_damping"
        unit = dissipation_law(name, None).units
        if name == "linear":
            q[key] = None if o[key] is None else parse_quantity(o[key], unit, key)
        elif key in given:
            q[key] = parse_quantity(o[key], unit, key)
        elif name == "thornton":
            q[key] = None  # p_y = 1.6 Y of the softer material
        elif not _bool("no_damping", o["no_damping"]):
            raise InputError(f"{k}_law = {name} needs {key}, its coefficient in {unit} (calibrate "
                             f"one on a drop test: granwave calibrate damping --law {name} ...)")
    for k in ("length", "radius", "bead_radius", "drop_height", "velocity", "wall_modulus"):
        if q[k] is not None:
            by_key()[k].check(q[k])  # (the vocabulary's range: "> 0 m")
    no_damp = _bool("no_damping", o["no_damping"])
    if no_damp:
        both = [k for k in ("chain_damping", "wall_damping") if k in given]
        if both:
            raise InputError(f"no_damping contradicts {' and '.join(both)}: give one or the other")
    for k in ("chain_damping", "wall_damping"):
        law = laws[k.split("_")[0]]
        if q[k] is not None and (q[k] < 0 or (law == "thornton" and q[k] == 0)):
            unit = dissipation_law(law, None).units
            raise InputError(f"{k} must be {'> 0' if law == 'thornton' else '>= 0'} {unit}, got "
                             f"{q[k]!r} (the paper prints gamma as a negative number, Eq. 1's "
                             "sign convention: give its magnitude)")
    if no_damp:
        plastic = [f"{k}_law" for k in ("chain", "wall") if laws[k] == "thornton"]
        if plastic:
            raise InputError(f"no_damping contradicts {' and '.join(plastic)} = thornton (an "
                             "elastic-plastic contact dissipates): give one or the other")
        laws = {"chain": "linear", "wall": "linear"}
    chain_law = dissipation_law(laws["chain"], 0.0 if no_damp else q["chain_damping"])
    wall_damping = 0.0 if no_damp else q["wall_damping"]
    beads = _integer("beads", o["beads"], 0)
    bead_material = table.get(o["bead_material"], "bead_material")
    # (a chain of 0 beads keeps its damping law: a sweep may give it beads again)
    chain = Chain.uniform(beads, bead_material, q["bead_radius"], chain_law) \
        if beads > 0 else Chain((), (), chain_law)
    if laws["wall"] == "linear":
        damping = None if wall_damping is None else LinearDashpot(wall_damping)
    else:
        damping = dissipation_law(laws["wall"], wall_damping)
    kinds = [k for k in ("wall", "rod", "layers") if k in given]
    if len(kinds) > 1:
        raise InputError(f"give only one medium: wall, rod or layers (got {', '.join(kinds)})")
    base = _choice("base", o["base"], ("fixed", "absorbing"))
    if "rod" not in given and "layers" not in given:
        stray = [k for k in ("length", "lumped_elements", "radius") if k in given]
        if given.get("base", "fixed") != "fixed":
            stray.append("base")
        if stray:
            raise InputError(f"{', '.join(stray)}: only for a rod or layers (--rod, --layers), "
                             "not for a wall")
    if "layers" in given and "length" in given:
        raise InputError("length: layers carry their own lengths (MATERIAL:LENGTH,...)")
    if "rod" in given:
        if q["length"] is None:
            raise InputError("rod: --length is required for a rod (e.g. --length 152.4mm)")
        layers = (Layer(table.get(o["rod"], "rod"), q["length"], q["radius"]),)
    elif "layers" in given:
        layers = parse_layers(o["layers"], q["radius"], table)
    else:
        layers = None
    if layers is None:
        medium = Wall(table.get("steel_440c" if o["wall"] is None else o["wall"], "wall"), damping)
    elif "lumped_elements" in given:
        medium = LumpedStack(layers, _integer("lumped_elements", o["lumped_elements"], 1),
                             damping, base)
    elif "rod" in given:
        medium = Rod(layers[0].material, layers[0].length, layers[0].radius, damping, base)
    else:
        medium = LayeredStack(layers, damping, base)
    if q["wall_modulus"] is not None:
        medium = medium.with_contact_modulus(q["wall_modulus"])
    if beads == 0:  # the single-ball test: the striker is a sphere of the bead options
        striker = Striker(velocity=q["velocity"], drop_height=q["drop_height"],
                          material=bead_material, radius=q["bead_radius"])
    else:
        striker = Striker(velocity=q["velocity"], drop_height=q["drop_height"])
    if beads == 0 and "sensor" in given and given["sensor"] not in ([], ()):
        raise InputError("sensor: a chain of 0 beads (the single-ball test) has no sensor")
    if given.get("dt") is not None and given.get("accuracy") is not None:
        raise InputError("accuracy has no effect with dt (a fixed time step sets the error): "
                         "give one of them")
    opts = run_options_from(o)  # (a chain of 0 beads ignores its sensors: simulate drops them)
    check_sensor_list(opts.sensors, beads, opts.record, key="sensor")  # (simulate's own check)
    used = tuple(m for m in table.user.values())
    return Run(chain, medium, striker, opts, used)


def large_radius_warning(run: Run) -> str | None:
    """A warning text when a bead radius looks like millimetres given as metres."""
    radii = run.chain.radii or ((run.striker.radius,) if run.striker.radius else ())
    r = max(radii, default=0.0)
    if r > LARGE_BEAD_RADIUS:
        return (f"bead_radius = {r:g} m is unusually large for a granular chain; numbers are SI "
                f"(metres): did you mean {r:g}mm?")
    return None


# ------------------------------------------------------------------------------------------------
# run files


def read_run_file(path: str | Path) -> tuple[dict, dict[str, Material]]:
    """A run file -> (run table, user materials). The options are top-level keys or a ``[base]``
    table (a sweep file's ``[base]`` is a run file); ``[materials.NAME]`` tables are materials."""
    d = read_toml(path, "run file")
    for key, value in d.items():  # (a table other than [materials.NAME] and [base]: a typo)
        if isinstance(value, dict) and key not in ("materials", "base"):
            close = difflib.get_close_matches(key, ["materials", "base"], n=1, cutoff=0.6)
            sub = next(iter(value), "NAME")
            hint = f" (did you mean [{close[0]}{'.' + sub if close[0] == 'materials' else ''}]?)" \
                if close else ""
            raise InputError(f"{Path(path).name}: [{key}] is not a table of a run file{hint}; "
                             "its tables are [materials.NAME] and [base]")
    materials = user_materials(d.pop("materials", None))
    if isinstance(d.get("base"), dict):  # ([base] as in a sweep; base = "fixed" is an option)
        base = d.pop("base")
        other = sorted(k for k in d if k not in ("title", "description"))
        if other:
            raise InputError(f"{', '.join(other)}: put the options in [base] or at the top level, "
                             "not both")
        d = base
    else:
        d.pop("title", None)
        d.pop("description", None)
    _unknown(d, f"{Path(path).name}: ")
    return d, materials


def read_toml(path: str | Path, what: str) -> dict:
    """A TOML file as a dict, with one-line errors naming the file."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{what} {str(path)!r} is a directory; give a TOML file")
    try:
        text = path.read_text("utf-8")
    except FileNotFoundError:
        raise InputError(f"{what} {str(path)!r} not found") from None
    except UnicodeDecodeError:
        raise InputError(f"{what} {str(path)!r} is not a text (TOML) file") from None
    except OSError as e:
        raise InputError(f"{what} {str(path)!r}: {e.strerror}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{path.name}: not valid TOML: {e}") from None


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'


def dump_run(options: Mapping[str, Any], materials: Mapping[str, Material] | None = None) -> str:
    """The complete TOML of a run: every option spelled out (defaults included), the user
    materials, and the unset ones as comments. Read back by :func:`read_run_file`."""
    given = {k: v for k, v in options.items() if v is not None}
    o = {**DEFAULTS, **given}
    if not any(k in given for k in ("wall", "rod", "layers")):
        o["wall"] = "steel_440c"
    if "velocity" not in given and "drop_height" not in given:
        o["drop_height"] = 0.01  # the striker's default drop
    is_wall = "rod" not in given and "layers" not in given
    no_damp = given.get("no_damping") in (True, "true")
    if str(o.get("beads")) == "0":
        o["sensor"] = []  # the single-ball test has no sensor
    lines = ["# granwave run file: `granwave simulate THIS.toml` runs it (SI units; a string may",
             '# carry a unit, e.g. "6.35mm"). Options that are comments do not apply or are unset',
             "# (their default applies).", ""]
    for name, value in o.items():
        unit = option_unit(name)
        help_text = by_key()[name].help
        note = f"  # [{unit}] {help_text}" if unit not in ("", "1") else f"  # {help_text}"
        if no_damp and name in ("chain_damping", "wall_damping"):
            lines.append(f"# {name} = (no_damping){note}")
        elif is_wall and name in ("radius", "length", "lumped_elements", "base"):
            lines.append(f"# {name} = {_toml_value(value) if value is not None else '(unset)'}"
                         f"  # rods and layers only")
        elif value is None:
            lines.append(f"# {name} = (unset){note}")
        else:
            lines.append(f"{name} = {_toml_value(value)}{note}")
    for name, m in (materials or {}).items():
        lines += ["", f"[materials.{name}]", f"density = {m.density!r}",
                  f"youngs_modulus = {m.youngs_modulus!r}", f"poisson_ratio = {m.poisson_ratio!r}"]
        if m.wall_damping is not None:
            lines.append(f"wall_damping = {m.wall_damping!r}")
    return "\n".join(lines) + "\n"


__all__ = ["DEFAULTS", "MODEL_OPTIONS", "MaterialTable", "ModelOption", "Run", "build_run",
           "dump_run", "large_radius_warning", "option_kind", "option_unit", "parse_layers",
           "read_run_file", "read_toml", "run_options_from", "user_materials"]
