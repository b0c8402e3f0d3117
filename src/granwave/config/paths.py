"""Named parameters of a run, each with its unit and a setter on the model objects.

A sweep axis (and an unknown of a fit) names a parameter by a dotted path,
``medium.youngs_modulus`` or ``medium.layers[1].length``, or by a run-file key (``t_end``,
``velocity``...: the documented aliases of the paths, :func:`granwave.vocabulary.aliases`).
:func:`parameter` returns its :class:`Parameter`; :meth:`Parameter.apply` sets a typed value on a
:class:`granwave.config.Run` (a new one: models are immutable), so the base run is built once and
each point only replaces what it changes. Paths, units, descriptions, setters and getters are the
rows of the vocabulary (:mod:`granwave.vocabulary`).
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass

from granwave.config import DEFAULTS, MaterialTable, Run
from granwave.core.errors import InputError
from granwave.vocabulary import Quantity, aliases, by_key, by_path, layer_quantity, quantities
from granwave.vocabulary.table import LAYER_FIELDS as _LAYER_QUANTITIES
from granwave.vocabulary.table import LAYER_RE as _LAYER_RE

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


def _kind(q: Quantity) -> str:
    """The kind of a parameter: float | int | str | bool (a material is named by a string)."""
    return {"material": "str", "sensors": "int", "gravity": "float"}.get(q.kind, q.kind)


def _parameter(q: Quantity, path: str | None = None) -> Parameter:
    return Parameter(path or q.path, _kind(q), q.unit, q.label or q.help, q.setter, q.order)


# ------------------------------------------------------------------------------------------------
# the table (generated from the vocabulary)

#: the parameters of the models by their dotted path (the run options' are ``options.FIELD``,
#: reached by their run-file keys too)
PATHS: dict[str, Parameter] = {q.path: _parameter(q) for q in quantities()
                               if q.setter is not None and "." in q.path
                               and not q.path.startswith("options.")}
#: medium.layers[i].<field>: field -> (kind, unit, description)
LAYER_FIELDS: dict[str, tuple[str, str, str]] = {
    f: (_kind(q), q.unit, q.label) for f, q in _LAYER_QUANTITIES.items()}
#: run-table option names that are the same as a path (the documented aliases of the models'
#: paths; :func:`granwave.vocabulary.aliases` has the run options' too)
ALIASES: dict[str, str] = {k: p for k, p in aliases().items() if p in PATHS}


def known_paths() -> list[str]:
    """Every accepted path (layer paths shown for layer i)."""
    return [*PATHS, *(f"medium.layers[i].{f}" for f in LAYER_FIELDS), *DEFAULTS]


def parameter(path: str) -> Parameter:
    """The :class:`Parameter` named ``path`` (an error with close matches otherwise)."""
    if path in PATHS:
        return PATHS[path]
    m = _LAYER_RE.fullmatch(path)
    if m:
        i, fld = int(m.group(1)), m.group(2)
        if fld not in LAYER_FIELDS:
            raise InputError(f'"{path}": unknown layer field {fld!r}; known: '
                             f"{', '.join(LAYER_FIELDS)}")
        return _parameter(layer_quantity(i, fld))
    if path == "no_damping":
        raise InputError('"no_damping": not a sweep axis (it cannot give back the damping it '
                         "removes); sweep chain.damping and medium.damping instead")
    q = by_key().get(path) or by_path().get(path)
    if q is not None and q.setter is not None:
        return _parameter(q, path)
    close = difflib.get_close_matches(path, known_paths(), n=3, cutoff=0.5)
    hint = f" (did you mean {', '.join(close)}?)" if close else ""
    raise InputError(f'"{path}": unknown parameter{hint}; known: {", ".join(known_paths())}')


def current_value(run: Run, path: str) -> float | None:
    """The value of the continuous parameter ``path`` in ``run`` (SI), or None where the run does
    not hold one (a striker given by its drop height has no ``striker.velocity``)."""
    p = parameter(path).path
    m = _LAYER_RE.fullmatch(p)
    q = layer_quantity(int(m.group(1)), m.group(2)) if m else (by_key().get(p) or by_path()[p])
    if q.getter is None:
        return None
    try:
        v = q.getter(run)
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
