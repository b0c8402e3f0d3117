"""Named parameters of a run, each with its unit and a setter on the model objects.

A sweep axis (and later an unknown of a fit) names a parameter by a dotted path,
``medium.youngs_modulus`` or ``medium.layers[1].length``, or by a run option (``t_end``,
``velocity``...). :func:`parameter` returns its :class:`Parameter`; :meth:`Parameter.apply` sets a
typed value on a :class:`granwave.config.Run` (a new one: models are immutable), so the base run is
built once and each point only replaces what it changes.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Callable
from dataclasses import dataclass, replace

from granwave.config import DEFAULTS, MaterialTable, Run, option_kind, option_unit, parse_layers
from granwave.core.errors import InputError
from granwave.model.chain import Chain
from granwave.model.contact import Dissipation, LinearDashpot
from granwave.model.media import Layer, LayeredStack, LumpedStack, Rod, Wall
from granwave.model.media.base import resolve_contact_damping
from granwave.model.options import option_info

Setter = Callable[[Run, object, MaterialTable], Run]


@dataclass(frozen=True)
class Parameter:
    """A settable quantity of a run: path, kind (float | int | str | bool), SI unit, meaning."""

    path: str
    kind: str
    unit: str
    description: str
    setter: Setter
    #: 0: changes the structure (applied first), 1: changes a value of it
    order: int = 1

    def apply(self, run: Run, value, materials: MaterialTable | None = None) -> Run:
        """``run`` with this parameter set to ``value`` (errors name the path)."""
        try:
            return self.setter(run, value, materials or MaterialTable())
        except (InputError, ValueError) as e:
            msg = str(e)
            if not msg.startswith(f'"{self.path}"'):
                msg = f'"{self.path}" = {value!r}: {msg}'
            raise InputError(msg) from None


# ------------------------------------------------------------------------------------------------
# setters


def _uniform(run: Run) -> tuple:
    c = run.chain
    if c.n_beads and (len(set(c.materials)) > 1 or len(set(c.radii)) > 1):
        raise InputError("the chain is not uniform: set its beads one by one in the API")
    return c


def _chain(run: Run, n=None, material=None, radius=None, damping=None) -> Run:
    c = _uniform(run)
    s = run.striker
    mat = material or (c.materials[0] if c.n_beads else s.material)
    r = radius if radius is not None else (c.radii[0] if c.n_beads else s.radius)
    n = c.n_beads if n is None else n
    law = c.damping if damping is None else damping
    if n == 0:  # (the sensors and the damping law are kept for a chain that grows again)
        striker = replace(s, material=mat, radius=r)
        return replace(run, chain=Chain((), (), law), striker=striker)
    if c.n_beads == 0:  # from the single-ball test to a chain: the striker is a bead again
        s = replace(s, material=None, radius=None)
    return replace(run, chain=Chain.uniform(n, mat, r, law), striker=s)


def _beads(run, v, _):
    return _chain(run, n=int(v))


def _bead_material(run, v, m):
    return _chain(run, material=m.get(v, "chain.material"))


def _bead_radius(run, v, _):
    return _chain(run, radius=float(v))


def _bead_modulus(run, v, _):
    c = _uniform(run)
    mat = c.materials[0] if c.n_beads else run.striker.material
    if mat is None:
        raise InputError('"chain.youngs_modulus": the chain has no beads and the striker no material')
    return _chain(run, material=mat.with_modulus(float(v)))


def _chain_damping(run, v, _):
    law = run.chain.damping
    new = replace(law, coefficient=float(v)) if hasattr(law, "coefficient") else \
        LinearDashpot(float(v))
    return _chain(run, damping=new)


def _striker(**changes) -> Setter:
    def set_(run, v, _):
        ch = {k: (float(v) if val is ... else val) for k, val in changes.items()}
        return replace(run, striker=replace(run.striker, **ch))
    return set_


def _medium_damping(run, v, _):
    law = run.medium.damping  # an explicit law keeps its kind; a number or None: Eq. 1's dashpot
    new = replace(law, coefficient=float(v)) if isinstance(law, Dissipation) and \
        law.law != "none" else LinearDashpot(float(v))
    return replace(run, medium=replace(run.medium, damping=new))


def _modulus(run, v, _):
    return replace(run, medium=run.medium.with_contact_modulus(float(v)))


def _layers_of(run: Run, path: str) -> tuple[Layer, ...]:
    med = run.medium
    if isinstance(med, Wall):
        raise InputError(f'"{path}": needs a rod or layers (base.rod or base.layers), the medium '
                         "is a wall")
    return tuple(med.layers)


def _with_layers(run: Run, layers: tuple[Layer, ...]) -> Run:
    med = run.medium
    if isinstance(med, Rod):
        (lay,) = layers
        return replace(run, medium=replace(med, material=lay.material, length=lay.length,
                                           radius=lay.radius))
    return replace(run, medium=replace(med, layers=layers))


def _medium_material(run, v, m):
    mat = m.get(v, "medium.material")
    med = run.medium
    if isinstance(med, Wall):
        return replace(run, medium=replace(med, material=mat))
    layers = list(_layers_of(run, "medium.material"))
    layers[0] = replace(layers[0], material=mat)
    return _with_layers(run, tuple(layers))


def _medium_length(run, v, _):
    if not isinstance(run.medium, Rod):
        raise InputError('"medium.length": applies to a rod (base.rod = MATERIAL); for a stack use '
                         "medium.layers[i].length")
    return replace(run, medium=replace(run.medium, length=float(v)))


def _medium_radius(run, v, _):
    layers = _layers_of(run, "medium.radius")
    return _with_layers(run, tuple(replace(lay, radius=float(v)) for lay in layers))


def _medium_base(run, v, _):
    if isinstance(run.medium, Wall):
        raise InputError('"medium.base": a wall has no base (rods and layers have)')
    if v not in ("fixed", "absorbing"):
        raise InputError(f"base must be fixed or absorbing, got {v!r}")
    return replace(run, medium=replace(run.medium, base=v))


def _lumped(run, v, _):
    med = run.medium
    if isinstance(med, Wall):
        raise InputError('"medium.lumped_elements": needs a rod or layers')
    base = LumpedStack(tuple(med.layers), int(v), med.damping, med.base)
    return replace(run, medium=base)


def _layer(i: int, field: str) -> Setter:
    def set_(run, v, m):
        path = f"medium.layers[{i}].{field}"
        layers = list(_layers_of(run, path))
        if i >= len(layers):
            raise InputError(f'"{path}": the medium has {len(layers)} layer(s), indices '
                             f"0..{len(layers) - 1}")
        lay = layers[i]
        if field == "length":
            layers[i] = replace(lay, length=float(v))
        elif field == "material":
            layers[i] = replace(lay, material=m.get(v, path))
        else:
            layers[i] = replace(lay, material=lay.material.with_modulus(float(v)))
        return _with_layers(run, tuple(layers))
    return set_


def _medium_kind(key: str) -> Setter:
    def set_(run, v, m):
        mat = m.get(v, key)
        med = run.medium
        if key == "wall":
            if not isinstance(med, Wall):
                raise InputError('"wall": the base medium is not a wall')
            return replace(run, medium=replace(med, material=mat))
        if not isinstance(med, Rod):
            raise InputError('"rod": the base medium is not a rod')
        return replace(run, medium=replace(med, material=mat))
    return set_


def _layers_text(run, v, m):
    med = run.medium
    if isinstance(med, Wall):
        raise InputError('"layers": the base medium is a wall; give base.layers')
    layers = parse_layers(str(v), med.layers[0].radius, m)
    if isinstance(med, LumpedStack):
        per = med.elements_per_layer
        if not isinstance(per, int):  # one count per layer: the new layers take the first's
            if len(set(per)) > 1:
                raise InputError('"layers": the base has a different element count per layer; '
                                 "give one count (lumped_elements) to sweep the layers")
            per = per[0]
        return replace(run, medium=LumpedStack(layers, per, med.damping, med.base))
    return replace(run, medium=LayeredStack(layers, med.damping, med.base))


def _run_option(field: str) -> Setter:
    def set_(run, v, _):
        value = (v,) if field == "sensors" else v
        return replace(run, options=run.options.replace(**{field: value}))
    return set_


# ------------------------------------------------------------------------------------------------
# the table

PATHS: dict[str, Parameter] = {p.path: p for p in (
    Parameter("chain.beads", "int", "1", "number of beads N", _beads, 0),
    Parameter("chain.damping", "float", "kg/s", "chain dissipation gamma_c", _chain_damping),
    Parameter("chain.radius", "float", "m", "bead radius R (striker too)", _bead_radius, 0),
    Parameter("chain.material", "str", "", "bead material (striker too)", _bead_material, 0),
    Parameter("chain.youngs_modulus", "float", "Pa", "E of the beads (striker too)", _bead_modulus, 2),
    Parameter("striker.velocity", "float", "m/s", "impact velocity (replaces drop_height)",
              _striker(velocity=..., drop_height=None)),
    Parameter("striker.drop_height", "float", "m", "drop height (replaces velocity)",
              _striker(drop_height=..., velocity=None)),
    Parameter("medium.youngs_modulus", "float", "Pa",
              "E of the material the last bead touches (wall / rod / top layer)", _modulus, 2),
    Parameter("medium.damping", "float", "kg/s", "wall dissipation gamma_w", _medium_damping),
    Parameter("medium.material", "str", "", "material of the wall or rod (top layer of a stack)",
              _medium_material, 0),
    Parameter("medium.length", "float", "m", "rod length (rods only)", _medium_length),
    Parameter("medium.radius", "float", "m", "rod / layer radius", _medium_radius),
    Parameter("medium.base", "str", "", "base of a rod / stack: fixed | absorbing", _medium_base),
    Parameter("medium.lumped_elements", "int", "1", "elements per layer (lumped)", _lumped, 1),
)}
#: medium.layers[i].<field>: field -> (kind, unit, description)
LAYER_FIELDS: dict[str, tuple[str, str, str]] = {
    "length": ("float", "m", "thickness of layer i (top layer first)"),
    "material": ("str", "", "material of layer i"),
    "youngs_modulus": ("float", "Pa", "E of layer i"),
}
_LAYER_RE = re.compile(r"medium\.layers\[(\d+)\]\.(\w+)")
#: run-table option names that are the same as a path
ALIASES = {
    "beads": "chain.beads", "chain_damping": "chain.damping", "bead_radius": "chain.radius",
    "bead_material": "chain.material", "velocity": "striker.velocity",
    "drop_height": "striker.drop_height", "wall_modulus": "medium.youngs_modulus",
    "wall_damping": "medium.damping", "length": "medium.length", "radius": "medium.radius",
    "base": "medium.base", "lumped_elements": "medium.lumped_elements",
}
_RUN_FIELDS = {o.key: o for o in option_info()}


def known_paths() -> list[str]:
    """Every accepted path (layer paths shown for layer i)."""
    return [*PATHS, *(f"medium.layers[i].{f}" for f in LAYER_FIELDS), *DEFAULTS]


def parameter(path: str) -> Parameter:
    """The :class:`Parameter` named ``path`` (an error with close matches otherwise)."""
    if path in PATHS:
        return PATHS[path]
    if path in ALIASES:
        p = PATHS[ALIASES[path]]
        return replace(p, path=path)
    m = _LAYER_RE.fullmatch(path)
    if m:
        i, fld = int(m.group(1)), m.group(2)
        if fld not in LAYER_FIELDS:
            raise InputError(f'"{path}": unknown layer field {fld!r}; known: '
                             f"{', '.join(LAYER_FIELDS)}")
        kind, unit, desc = LAYER_FIELDS[fld]
        return Parameter(path, kind, unit, desc.replace(" i", f" {i}"), _layer(i, fld),
                         0 if fld == "material" else (2 if fld == "youngs_modulus" else 1))
    if path in ("wall", "rod"):
        return Parameter(path, "str", "", f"material of the {path}", _medium_kind(path), 0)
    if path == "layers":
        return Parameter(path, "str", "", "the layers, MATERIAL:LENGTH,...", _layers_text, 0)
    if path == "no_damping":
        raise InputError('"no_damping": not a sweep axis (it cannot give back the damping it '
                         "removes); sweep chain.damping and medium.damping instead")
    if path in _RUN_FIELDS:
        info = _RUN_FIELDS[path]
        kind = option_kind(path)
        kind = {"sensors": "int", "gravity": "float"}.get(kind, kind)
        return Parameter(path, kind, option_unit(path), info.help, _run_option(info.name))
    close = difflib.get_close_matches(path, known_paths(), n=3, cutoff=0.5)
    hint = f" (did you mean {', '.join(close)}?)" if close else ""
    raise InputError(f'"{path}": unknown parameter{hint}; known: {", ".join(known_paths())}')


def current_value(run: Run, path: str) -> float | None:
    """The value of the continuous parameter ``path`` in ``run`` (SI), or None where the run does
    not hold one (a striker given by its drop height has no ``striker.velocity``)."""
    p = parameter(path).path
    p = ALIASES.get(p, p)
    c, med, s = run.chain, run.medium, run.striker
    m = _LAYER_RE.fullmatch(p)
    try:
        if m:
            lay = med.layers[int(m.group(1))]
            return float(lay.length if m.group(2) == "length" else lay.material.youngs_modulus)
        value = {
            "chain.damping": lambda: getattr(c.damping, "coefficient", None),
            "chain.radius": lambda: c.radii[0] if c.n_beads else s.radius,
            "chain.youngs_modulus": lambda: (c.materials[0] if c.n_beads else s.material).youngs_modulus,
            "striker.velocity": lambda: s.velocity,
            "striker.drop_height": lambda: s.drop_height,
            "medium.youngs_modulus": lambda: med.contact_material.youngs_modulus,
            "medium.damping": lambda: getattr(resolve_contact_damping(med), "coefficient", None),
            "medium.length": lambda: med.length,
            "medium.radius": lambda: med.layers[0].radius,
        }.get(p)
        if value is None:
            value = lambda: getattr(run.options, _RUN_FIELDS[p].name)  # noqa: E731
        v = value()
    except (AttributeError, IndexError, KeyError, TypeError):
        return None
    return None if v is None or isinstance(v, (bool, str, tuple)) else float(v)


def apply(run: Run, assignment: dict[str, object], materials: MaterialTable | None = None) -> Run:
    """``run`` with ``{path: value}`` set (structure first, then values, then moduli)."""
    params = sorted(((parameter(p), v) for p, v in assignment.items()), key=lambda pv: pv[0].order)
    for p, v in params:
        run = p.apply(run, v, materials)
    return run


__all__ = ["ALIASES", "LAYER_FIELDS", "PATHS", "Parameter", "apply", "current_value", "known_paths", "parameter"]
