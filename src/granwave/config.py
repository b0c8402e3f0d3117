"""Run options by name (as the command line and sweep files spell them) -> model objects.

One flat dictionary of options describes a run; :func:`build_run` turns it into the chain, striker,
medium and keyword arguments of :func:`granwave.simulate`. The command line and sweep files both go
through here, so every option means the same thing everywhere. Errors name the offending option.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from granwave.chain import PAPER_CHAIN_DAMPING, Chain, Striker
from granwave.contact import LinearDashpot
from granwave.materials import get_material
from granwave.media import Layer, LayeredStack, LumpedStack, Rod, Wall

#: option -> default; the defaults reproduce the paper's set-up
DEFAULTS: dict[str, object] = {
    "wall": None,  # material of a semi-infinite wall (default steel_440c if no other medium)
    "rod": None,  # material of a finite rod on a fixed base
    "length": None,  # rod length [m]
    "radius": 9.525e-3,  # rod / layer radius [m]
    "layers": None,  # "material:length,material:length" top layer first
    "lumped_elements": None,  # use the lumped-mass model with this many elements per layer
    "base": "fixed",
    "wall_modulus": None,  # overrides E of the wall / top layer [Pa]
    "beads": 20,
    "bead_material": "steel_440c",
    "bead_radius": 4.76e-3,
    "drop_height": None,
    "velocity": None,
    "sensor": [7],
    "t_end": 1.5e-3,
    "dt": None,
    "accuracy": 1e-4,
    "method": "verlet",  # integrator: verlet (every medium) | rk4 (a wall or no medium; faster)
    "output_interval": None,
    "chain_damping": PAPER_CHAIN_DAMPING,
    "wall_damping": None,  # default: Table 2 value of the material the last bead touches
    "no_damping": False,
    "gravity": True,
    "initial": "static",
    "precompression": 0.0,
    "clip": True,
}

_SUFFIX = {
    "nm": 1e-9, "um": 1e-6, "µm": 1e-6, "mm": 1e-3, "cm": 1e-2, "m": 1.0, "km": 1e3,
    "ns": 1e-9, "us": 1e-6, "µs": 1e-6, "ms": 1e-3, "s": 1.0,
    "pa": 1.0, "kpa": 1e3, "mpa": 1e6, "gpa": 1e9,
    "n": 1.0, "mn": 1e-3,
}


def parse_quantity(text: str | float, field_name: str = "value") -> float:
    """A float in SI, optionally with a unit suffix: ``6.35mm``, ``1.5ms``, ``200GPa``."""
    if isinstance(text, (int, float)):
        return float(text)
    m = re.fullmatch(r"\s*([-+]?[0-9.]+(?:[eE][-+]?[0-9]+)?)\s*([a-zA-Zµ/]*)\s*", str(text))
    if not m:
        raise ValueError(f"{field_name}: cannot read {text!r} as a number (SI, e.g. 6.35e-3 or 6.35mm)")
    value, unit = float(m.group(1)), m.group(2).lower()
    if unit and unit not in _SUFFIX:
        raise ValueError(f"{field_name}: unknown unit {m.group(2)!r} in {text!r}")
    return value * _SUFFIX.get(unit, 1.0)


def parse_layers(text: str, radius: float) -> tuple[Layer, ...]:
    """``"steel_440c:6.35e-3,ptfe:25.4mm"`` (top layer first) -> layers of the given radius."""
    out = []
    for i, item in enumerate(s for s in text.split(",") if s.strip()):
        if ":" not in item:
            raise ValueError(f"layers[{i}]: expected MATERIAL:LENGTH, got {item.strip()!r}")
        name, length = item.split(":", 1)
        out.append(Layer(get_material(name.strip()), parse_quantity(length, f"layers[{i}].length"),
                         radius))
    if not out:
        raise ValueError("layers: give at least one MATERIAL:LENGTH")
    return tuple(out)


@dataclass(frozen=True)
class Run:
    """A fully specified run: the models and the keyword arguments of :func:`granwave.simulate`."""

    chain: Chain
    medium: object
    striker: Striker
    kwargs: dict = field(default_factory=dict)


def build_run(options: dict) -> Run:
    """Turn run options (see :data:`DEFAULTS`) into models. Unknown option names are errors."""
    unknown = sorted(set(options) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"unknown option(s) {', '.join(unknown)}; known: {', '.join(DEFAULTS)}")
    o = {**DEFAULTS, **{k: v for k, v in options.items() if v is not None}}
    q = {k: (parse_quantity(o[k], k) if o[k] is not None else None)
         for k in ("length", "radius", "wall_modulus", "bead_radius", "drop_height", "velocity",
                   "t_end", "dt", "output_interval", "precompression")}
    no_damp = bool(o["no_damping"])
    chain_damping = 0.0 if no_damp else float(o["chain_damping"])
    if chain_damping < 0:
        raise ValueError(f"chain_damping must be >= 0 kg/s, got {chain_damping!r}")
    wall_damping = 0.0 if no_damp else o["wall_damping"]
    if wall_damping is not None:
        wall_damping = float(wall_damping)
        if wall_damping < 0 or not math.isfinite(wall_damping):
            raise ValueError(f"wall_damping must be >= 0 kg/s, got {wall_damping!r}")
    beads = o["beads"]
    if int(beads) != beads or int(beads) < 0:
        raise ValueError(f"beads must be an integer >= 0, got {beads!r}")
    chain = Chain.uniform(int(beads), o["bead_material"], q["bead_radius"],
                          LinearDashpot(chain_damping)) if int(beads) > 0 else Chain((), ())
    damping = None if wall_damping is None else LinearDashpot(wall_damping)
    kinds = [k for k in ("wall", "rod", "layers") if options.get(k) is not None]
    if len(kinds) > 1:
        raise ValueError(f"give only one medium: --wall, --rod or --layers (got {', '.join(kinds)})")
    if o["rod"] is None and o["layers"] is None:
        stray = [k for k in ("length", "lumped_elements") if options.get(k) is not None]
        if options.get("base") not in (None, "fixed"):
            stray.append("base")
        if stray:
            raise ValueError(f"{', '.join(stray)}: only for a rod or layers (--rod, --layers), "
                             "not for a wall")
    if o["layers"] is not None and options.get("length") is not None:
        raise ValueError("length: layers carry their own lengths (MATERIAL:LENGTH,...)")
    if o["rod"] is not None:
        if q["length"] is None:
            raise ValueError("rod: --length is required for a rod")
        layers = (Layer(get_material(o["rod"]), q["length"], q["radius"]),)
    elif o["layers"] is not None:
        layers = parse_layers(str(o["layers"]), q["radius"])
    else:
        layers = None
    if layers is None:
        medium = Wall(get_material(o["wall"] or "steel_440c"), damping)
    elif o["lumped_elements"] is not None:
        medium = LumpedStack(layers, int(o["lumped_elements"]), damping, o["base"])
    elif o["rod"] is not None:
        medium = Rod(layers[0].material, layers[0].length, layers[0].radius, damping, o["base"])
    else:
        medium = LayeredStack(layers, damping, o["base"])
    if q["wall_modulus"] is not None:
        medium = medium.with_contact_modulus(q["wall_modulus"])
    if int(beads) == 0:  # the single-ball test: the striker is a sphere of the bead options
        striker = Striker(velocity=q["velocity"], drop_height=q["drop_height"],
                          material=get_material(o["bead_material"]), radius=q["bead_radius"])
    else:
        striker = Striker(velocity=q["velocity"], drop_height=q["drop_height"])
    sensors = o["sensor"]
    sensors = [sensors] if isinstance(sensors, int) else list(sensors)
    if int(beads) == 0:
        sensors = []
    kwargs = {
        "t_end": q["t_end"],
        "dt": q["dt"],
        "accuracy": float(o["accuracy"]),
        "method": str(o["method"]),
        "output_interval": q["output_interval"],
        "sensors": tuple(int(s) for s in sensors),
        "gravity": o["gravity"],
        "initial": o["initial"],
        "precompression": q["precompression"],
        "clip": bool(o["clip"]),
    }
    return Run(chain, medium, striker, kwargs)
