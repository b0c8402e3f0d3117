"""The vocabulary: every quantity of a run spelled once, and what is generated from it.

One :class:`Quantity` per quantity (:func:`quantities`): its dotted path on the models
(``medium.youngs_modulus``: sweep axes, fit unknowns), its run-file key and command-line flag
(``wall_modulus``, ``--wall-modulus``), SI unit, kind, allowed range, label (plots, sweep
coordinates, tables), help text, default, choices, its setter and getter on a
:class:`granwave.config.Run`, and the explore page's widget. Generated from it: the run-file keys
and their checks (:mod:`granwave.config`), the sweep and fit paths (:mod:`granwave.config.paths`),
the command-line options (:mod:`granwave.present.cli.simulate`), the explore page's inputs
(:mod:`granwave.present.explore.page`), the axis labels of sweep and fit quantities
(:func:`label`) and the tables of the docs (:mod:`granwave.vocabulary.docs`, checked by the tests).
Older spellings keep working as documented aliases: every run-file key is an alias of its path
(:func:`aliases`: ``wall_modulus`` = ``medium.youngs_modulus``, ``t_end`` = ``options.t_end``),
and :data:`FEATURE_ALIASES` reads the feature names written before they were the metric names
(``incident_peak`` = ``incident_peak_N``).

The table is Python data (:mod:`granwave.vocabulary.table`) rather than a TOML file beside
``data/materials.toml``: each row names its setter and getter (code, :mod:`.setters`), which a
data file could only name by strings resolved through a second registry; a row is checked by the
type checker and the linter where it is written; and the table is read by every ``--help`` (the
command line's options are generated from it) at no parsing cost. The :class:`granwave.RunOptions`
fields keep their unit, default, help and choices in their field's metadata (the model layer,
below this one, validates them); their rows here add the path, range, widget and config key.

Layer: between :mod:`granwave.model` (which it describes) and :mod:`granwave.config` (which reads
files with it); it imports no NumPy, so ``granwave --help`` stays light.
"""

from __future__ import annotations

from granwave.vocabulary.quantity import Quantity, Widget
from granwave.vocabulary.table import (
    CONTACT_LAWS,
    FEATURE_ALIASES,
    LAYER_FIELDS,
    LAYER_RE,
    aliases,
    by_key,
    by_path,
    canonical_feature,
    layer_quantity,
    quantities,
)


def quantity(name: str) -> Quantity:
    """The quantity of a dotted path, a run-file key or a layer path (KeyError otherwise)."""
    if name in by_path():
        return by_path()[name]
    if name in by_key():
        return by_key()[name]
    m = LAYER_RE.fullmatch(name)
    if m and m.group(2) in LAYER_FIELDS:
        return layer_quantity(int(m.group(1)), m.group(2))
    raise KeyError(name)


def label(name: str, unit: str | None = None) -> str:
    """The axis label of a quantity: ``"E of the beads (striker too) [GPa]"``-style text.

    ``name``: a path, run-file key or layer path; ``unit`` the unit shown (default the quantity's
    SI unit). A name the vocabulary does not know is shown as it is (with ``unit``).
    """
    try:
        q = quantity(name)
        text, si = q.label or q.help or name, q.unit
    except KeyError:
        text, si = name, ""
    shown = si if unit is None else unit
    return f"{text} [{shown}]" if shown not in ("", "1") else text


__all__ = ["CONTACT_LAWS", "FEATURE_ALIASES", "LAYER_FIELDS", "Quantity", "Widget", "aliases", "by_key", "by_path",
           "canonical_feature", "label", "layer_quantity", "quantities", "quantity"]
