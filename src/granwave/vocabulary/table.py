"""The table: every quantity of a run once, and the aliases of its older spellings.

Rows in the order of the command line and the run files (what is simulated, then how it is
integrated: the :class:`granwave.RunOptions` fields, whose unit, default, help and choices are
their field's metadata, :mod:`granwave.model.options`, and are filled in here).
"""

from __future__ import annotations

import functools
import re
from dataclasses import replace

from granwave.model.chain import PAPER_CHAIN_DAMPING
from granwave.model.options import option_info
from granwave.vocabulary import setters as S
from granwave.vocabulary.quantity import Quantity, Widget

#: the contact laws a run table can name (granwave.model.contact.DISSIPATION_LAWS, less "none")
CONTACT_LAWS = ("linear", "kuwabara_kono", "hunt_crossley", "thornton")
_LAW_HELP = ("; with another {k}_law its coefficient, in that law's unit")

#: what is simulated: the chain, the striker, the medium, the damping (defaults: the paper's set-up)
_MODEL: tuple[Quantity, ...] = (
    Quantity("wall", "wall", "", "material", "semi-infinite wall of MATERIAL (default steel_440c "
             "when no rod or layers are given)", "material of the wall",
             setter=S.set_medium_kind("wall"), order=0),
    Quantity("rod", "rod", "", "material", "finite rod of MATERIAL on a base (needs --length)",
             "material of the rod", setter=S.set_medium_kind("rod"), order=0),
    Quantity("medium.length", "length", "m", "float", "rod length", "rod length (rods only)",
             low=0.0, setter=S.set_medium_length, getter=S.get_medium_length,
             widget=Widget("slider", "rod length [mm]", 1.0, 500.0, 0.1, -3)),
    Quantity("medium.radius", "radius", "m", "float", "rod / layer radius", "rod / layer radius",
             9.525e-3, low=0.0, setter=S.set_medium_radius, getter=S.get_medium_radius,
             widget=Widget("slider", "rod / layer radius [mm]", 1.0, 50.0, 0.005, -3)),
    Quantity("layers", "layers", "", "str", 'bonded layers, top first: '
             '"steel_440c:6.35mm,ptfe:25.4mm"', "the layers, MATERIAL:LENGTH,...",
             setter=S.set_layers_text, order=0,
             widget=Widget("text", "layers, top first (MATERIAL:THICKNESS, ...)")),
    Quantity("medium.lumped_elements", "lumped_elements", "1", "int", "solve the rod / layers as "
             "lumped masses with this many elements per layer", "elements per layer (lumped)",
             low=1.0, low_open=False, setter=S.set_lumped,
             widget=Widget("int", "lumped elements per layer (0: exact waves)", 0, 2000,
                           attr="lumped")),
    Quantity("medium.base", "base", "", "str", "base of a rod / stack",
             "base of a rod / stack: fixed | absorbing", "fixed", ("fixed", "absorbing"),
             setter=S.set_medium_base,
             widget=Widget("select", "base of the rod / stack")),
    Quantity("medium.youngs_modulus", "wall_modulus", "Pa", "float", "Young's modulus of the "
             "material the last bead touches (wall, rod or top layer), replacing the material's",
             "E of the material the last bead touches (wall / rod / top layer)", low=0.0,
             setter=S.set_medium_modulus, getter=S.get_medium_modulus, order=2,
             widget=Widget("slider", "E of the medium [GPa]", 0.1, 400.0, 0.1, 9, "modulus",
                           {"format": "0[.]000", "css_classes": ["gw-modulus"], "width": 330})),
    Quantity("chain.beads", "beads", "1", "int", "number of beads (0: the single-ball test)",
             "number of beads N", 20, low=0.0, low_open=False, setter=S.set_beads, order=0,
             widget=Widget("int", "beads", 1, 500)),
    Quantity("chain.material", "bead_material", "", "material", "bead (and striker) material",
             "bead material (striker too)", "steel_440c", setter=S.set_bead_material, order=0,
             widget=Widget("select", "bead (and striker) material")),
    Quantity("chain.radius", "bead_radius", "m", "float", "bead (and striker) radius",
             "bead radius R (striker too)", 4.76e-3, low=0.0, setter=S.set_bead_radius,
             getter=S.get_chain_radius, order=0,
             widget=Widget("slider", "bead radius [mm]", 0.5, 20.0, 0.01, -3)),
    Quantity("striker.drop_height", "drop_height", "m", "float", "striker drop height (default "
             "1 cm; or give --velocity)", "drop height (replaces velocity)", low=0.0,
             setter=S.set_striker(drop_height=..., velocity=None), getter=S.get_drop_height,
             widget=Widget("slider", "drop height [mm]", 0.1, 100.0, 0.1, -3, "drop",
                           {"css_classes": ["gw-drop"]})),
    Quantity("striker.velocity", "velocity", "m/s", "float", "striker impact velocity (instead "
             "of --drop-height)", "impact velocity (replaces drop_height)", low=0.0,
             setter=S.set_striker(velocity=..., drop_height=None), getter=S.get_velocity,
             widget=Widget("slider", "impact velocity [m/s]", 0.01, 3.0, 0.001)),
    Quantity("chain.damping", "chain_damping", "kg/s", "float", "gamma_c of the chain's dashpots "
             "(Eq. 15; >= 0)" + _LAW_HELP.format(k="chain"), "chain dissipation gamma_c",
             PAPER_CHAIN_DAMPING, low=0.0, low_open=False, setter=S.set_chain_damping,
             getter=S.get_chain_damping,
             widget=Widget("float", "gamma_c of the chain [kg/s]", 0.0, step=0.1)),
    Quantity("medium.damping", "wall_damping", "kg/s", "float", "gamma_w at the medium (default: "
             "Table 2 value of the touched material; >= 0)" + _LAW_HELP.format(k="wall"),
             "wall dissipation gamma_w", low=0.0, low_open=False, setter=S.set_medium_damping,
             getter=S.get_medium_damping,
             widget=Widget("float", "gamma_w at the medium [kg/s] (empty: Table 2 value)", 0.0,
                           options={"placeholder": "Table 2 value"})),
    Quantity("no_damping", "no_damping", "", "bool", "gamma_c = gamma_w = 0", "no damping", False,
             widget=Widget("checkbox", "no damping (gamma_c = gamma_w = 0)")),
    Quantity("chain_law", "chain_law", "", "str", "contact law of the chain's contacts; "
             "chain_damping is its coefficient in the law's SI unit (linear kg/s, kuwabara_kono "
             "kg/(s m^0.5), hunt_crossley s/m, thornton p_y Pa)", "contact law of the chain",
             "linear", CONTACT_LAWS),
    Quantity("wall_law", "wall_law", "", "str", "contact law at the medium; wall_damping is its "
             "coefficient in the law's SI unit (thornton without one: p_y = 1.6 Y of the softer "
             "material)", "contact law at the medium", "linear", CONTACT_LAWS),
)

#: quantities with a path only (sweep axes and fit unknowns; no run-file key of their own)
_PATHS_ONLY: tuple[Quantity, ...] = (
    Quantity("chain.youngs_modulus", unit="Pa", label="E of the beads (striker too)", low=0.0,
             setter=S.set_bead_modulus, getter=S.get_chain_modulus, order=2),
    Quantity("medium.material", kind="material",
             label="material of the wall or rod (top layer of a stack)",
             setter=S.set_medium_material, order=0),
    Quantity("medium.poisson_ratio", unit="1", label="Poisson ratio of the material the last bead "
             "touches (wall / rod / top layer)", low=-1.0, high=0.5,
             setter=S.set_medium_poisson, getter=S.get_medium_poisson, order=2),
)

#: what the table adds to a RunOptions field (all optional: a field without a row here is a
#: quantity too, its kind taken from its default): kind, range, run-config key, widget
_RUN_EXTRA: dict[str, dict] = {
    "t_end": dict(low=0.0, attr="t_end_s",
                  widget=Widget("slider", "t_end [ms]", 0.1, 10.0, 0.05, -3)),
    "dt": dict(low=0.0, attr="dt_s"),
    "accuracy": dict(low=0.0, high=0.1,
                     widget=Widget("float", "accuracy (relative error of the sensor force)", 1e-8,
                                   0.1, options={"format": "0.[000000]"})),
    "output_interval": dict(low=0.0, attr="output_interval_s"),
    "sensors": dict(kind="sensors", low=1.0, low_open=False,
                    widget=Widget("int", "sensor bead (1 = struck end)", 1, 500)),
    "gravity": dict(kind="gravity", low=0.0, low_open=False, attr="gravity_m_per_s2",
                    widget=Widget("float", "gravity [m/s^2] (0: none)", 0.0)),
    "initial": dict(widget=Widget("select", "initial state")),
    "precompression": dict(low=0.0, low_open=False, attr="precompression_N",
                           widget=Widget("float", "precompression on bead 1 [N]", 0.0)),
    "clip": dict(widget=Widget("checkbox", "clip: a dashpot never pulls")),
    "method": dict(widget=Widget("select", "integrator")),
}


def _kind_of(default, choices: tuple) -> str:
    """The kind of a run option from its default: str | bool | int | float."""
    if choices or isinstance(default, str):
        return "str"
    return "bool" if isinstance(default, bool) else ("int" if isinstance(default, int) else "float")


def _run_rows() -> tuple[Quantity, ...]:
    rows = []
    for o in option_info():
        extra = dict(_RUN_EXTRA.get(o.name, {}))
        kind = extra.pop("kind", None) or _kind_of(o.default, o.choices)
        rows.append(Quantity(f"options.{o.name}", o.key, o.unit, kind, o.help, o.help, o.default,
                             o.choices, setter=S.set_run_option(o.name),
                             getter=S.run_option_getter(o.name), field=o.name, **extra))
    return tuple(rows)


#: medium.layers[i].FIELD: the quantities of layer i (``i`` in their path)
LAYER_FIELDS: dict[str, Quantity] = {
    "length": Quantity("medium.layers[i].length", unit="m", label="thickness of layer i (top "
                       "layer first)", low=0.0),
    "material": Quantity("medium.layers[i].material", kind="material",
                         label="material of layer i", order=0),
    "youngs_modulus": Quantity("medium.layers[i].youngs_modulus", unit="Pa", label="E of layer i",
                               low=0.0, order=2),
}
LAYER_RE = re.compile(r"medium\.layers\[(\d+)\]\.(\w+)")


def layer_quantity(i: int, field: str) -> Quantity:
    """The quantity ``medium.layers[i].FIELD`` (FIELD in :data:`LAYER_FIELDS`)."""
    q = LAYER_FIELDS[field]
    getter = S.get_layer(i, field) if field != "material" else None
    return replace(q, path=f"medium.layers[{i}].{field}", label=q.label.replace(" i", f" {i}"),
                   setter=S.set_layer(i, field), getter=getter)


@functools.cache
def quantities() -> tuple[Quantity, ...]:
    """Every quantity: the model's, the paths', the run options' (built once)."""
    return _MODEL + _PATHS_ONLY + _run_rows()


@functools.cache
def by_path() -> dict[str, Quantity]:
    """The quantities by their dotted path."""
    return {q.path: q for q in quantities()}


@functools.cache
def by_key() -> dict[str, Quantity]:
    """The quantities by their run-file key."""
    return {q.key: q for q in quantities() if q.key}


@functools.cache
def aliases() -> dict[str, str]:
    """Older spellings -> the dotted path: every run-file key whose path differs from it."""
    return {q.key: q.path for q in quantities() if q.key and q.key != q.path}


#: feature names written before the feature names were the metric names
#: (:data:`granwave.analysis.features.FEATURES` = :data:`granwave.metrics.METRICS` names)
FEATURE_ALIASES: dict[str, str] = {"incident_peak": "incident_peak_N",
                                   "incident_peak_err": "incident_peak_N_err"}


def canonical_feature(name: str) -> str:
    """The metric name of a feature written under an older name (unchanged otherwise)."""
    return FEATURE_ALIASES.get(name, name)


__all__ = ["CONTACT_LAWS", "FEATURE_ALIASES", "LAYER_FIELDS", "LAYER_RE", "aliases", "by_key", "by_path",
           "canonical_feature", "layer_quantity", "quantities"]
