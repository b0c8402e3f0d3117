"""The setters and getters of the vocabulary's quantities on a :class:`granwave.config.Run`.

Models are immutable: a setter returns a new run with one quantity changed (``setter(run, value,
materials)``; ``materials`` looks a material up by name, :class:`granwave.model.materials.MaterialTable`),
a getter the value a run holds (None where it holds none: a striker given by its drop height has no
velocity). :data:`granwave.vocabulary.QUANTITIES` names them per quantity.
"""

from __future__ import annotations

from dataclasses import replace

from granwave.core.errors import InputError
from granwave.model.chain import Chain
from granwave.model.contact import Dissipation, LinearDashpot
from granwave.model.media import Layer, LayeredStack, LumpedStack, Rod, Wall
from granwave.model.media.base import resolve_contact_damping
from granwave.model.media.layered import parse_layers
from granwave.model.run import Run
from granwave.vocabulary.quantity import Getter, Setter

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


def set_beads(run, v, _):
    return _chain(run, n=int(v))


def set_bead_material(run, v, m):
    return _chain(run, material=m.get(v, "chain.material"))


def set_bead_radius(run, v, _):
    return _chain(run, radius=float(v))


def set_bead_modulus(run, v, _):
    c = _uniform(run)
    mat = c.materials[0] if c.n_beads else run.striker.material
    if mat is None:
        raise InputError('"chain.youngs_modulus": the chain has no beads and the striker no material')
    return _chain(run, material=mat.with_modulus(float(v)))


def _damping(name: str, v) -> float:
    """A damping coefficient of an axis or a widget, >= 0 (the paper's sign said)."""
    x = float(v)
    if not x >= 0:
        raise InputError(f"{name} must be >= 0, got {x!r} (the paper prints gamma as a negative "
                         "number, Eq. 1's sign convention: give its magnitude)")
    return x


def set_chain_damping(run, v, _):
    v = _damping("chain damping", v)
    law = run.chain.damping
    new = replace(law, coefficient=float(v)) if hasattr(law, "coefficient") else \
        LinearDashpot(float(v))
    return _chain(run, damping=new)


def set_striker(**changes) -> Setter:
    def set_(run, v, _):
        ch = {k: (float(v) if val is ... else val) for k, val in changes.items()}
        return replace(run, striker=replace(run.striker, **ch))
    return set_


def set_medium_damping(run, v, _):
    v = _damping("wall damping", v)
    law = run.medium.damping  # an explicit law keeps its kind; a number or None: Eq. 1's dashpot
    new = replace(law, coefficient=float(v)) if isinstance(law, Dissipation) and \
        law.law != "none" else LinearDashpot(float(v))
    return replace(run, medium=replace(run.medium, damping=new))


def set_medium_modulus(run, v, _):
    return replace(run, medium=run.medium.with_contact_modulus(float(v)))


def set_medium_poisson(run, v, _):
    """The Poisson ratio of the material the last bead touches (wall, rod or top layer)."""
    med = run.medium
    if isinstance(med, (Wall, Rod)):
        return replace(run, medium=replace(med, material=replace(med.material, poisson_ratio=float(v))))
    layers = list(med.layers)
    layers[0] = replace(layers[0], material=replace(layers[0].material, poisson_ratio=float(v)))
    return replace(run, medium=replace(med, layers=tuple(layers)))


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


def set_medium_material(run, v, m):
    mat = m.get(v, "medium.material")
    med = run.medium
    if isinstance(med, Wall):
        return replace(run, medium=replace(med, material=mat))
    layers = list(_layers_of(run, "medium.material"))
    layers[0] = replace(layers[0], material=mat)
    return _with_layers(run, tuple(layers))


def set_medium_length(run, v, _):
    if not isinstance(run.medium, Rod):
        raise InputError('"medium.length": applies to a rod (base.rod = MATERIAL); for a stack use '
                         "medium.layers[i].length")
    return replace(run, medium=replace(run.medium, length=float(v)))


def set_medium_radius(run, v, _):
    layers = _layers_of(run, "medium.radius")
    return _with_layers(run, tuple(replace(lay, radius=float(v)) for lay in layers))


def set_medium_base(run, v, _):
    if isinstance(run.medium, Wall):
        raise InputError('"medium.base": a wall has no base (rods and layers have)')
    if v not in ("fixed", "absorbing"):
        raise InputError(f"base must be fixed or absorbing, got {v!r}")
    return replace(run, medium=replace(run.medium, base=v))


def set_lumped(run, v, _):
    med = run.medium
    if isinstance(med, Wall):
        raise InputError('"medium.lumped_elements": needs a rod or layers')
    base = LumpedStack(tuple(med.layers), int(v), med.damping, med.base)
    return replace(run, medium=base)


def set_layer(i: int, field: str) -> Setter:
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


def set_medium_kind(key: str) -> Setter:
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


def set_layers_text(run, v, m):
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


def set_run_option(field: str) -> Setter:
    def set_(run, v, _):
        value = (v,) if field == "sensors" else v
        return replace(run, options=run.options.replace(**{field: value}))
    return set_


# ------------------------------------------------------------------------------------------------
# getters


def _bead(run: Run):
    c = run.chain
    return c.materials[0] if c.n_beads else run.striker.material


def get_chain_damping(run: Run):
    return getattr(run.chain.damping, "coefficient", None)


def get_chain_radius(run: Run):
    return run.chain.radii[0] if run.chain.n_beads else run.striker.radius


def get_chain_modulus(run: Run):
    return _bead(run).youngs_modulus


def get_velocity(run: Run):
    return run.striker.velocity


def get_drop_height(run: Run):
    return run.striker.drop_height


def get_medium_modulus(run: Run):
    return run.medium.contact_material.youngs_modulus


def get_medium_poisson(run: Run):
    return run.medium.contact_material.poisson_ratio


def get_medium_damping(run: Run):
    return getattr(resolve_contact_damping(run.medium), "coefficient", None)


def get_medium_length(run: Run):
    return run.medium.length


def get_medium_radius(run: Run):
    return run.medium.layers[0].radius


def get_layer(i: int, field: str) -> Getter:
    """The getter of ``medium.layers[i].FIELD`` (length or youngs_modulus)."""
    def get(run: Run):
        lay = run.medium.layers[i]
        return lay.length if field == "length" else lay.material.youngs_modulus
    return get


def run_option_getter(field: str) -> Getter:
    """The getter of the :class:`granwave.RunOptions` field ``field``."""
    def get(run: Run):
        return getattr(run.options, field)
    return get

