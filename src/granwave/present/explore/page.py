"""The explorer's page (Panel + Bokeh): inputs, live views, sweep, uploads, exports.

:class:`Explorer` builds one page (one per browser session when served); its ``layout`` is a
Panel object, shown in a notebook cell or served by :mod:`granwave.present.explore.server`. The numbers
come from :mod:`granwave.present.explore.state`.

Live updates: every input change is folded into one update that runs ``DEBOUNCE_MS`` after the
first change of a burst (a slider dragged sends many); the update simulates the set-up (every bead
recorded, ~3-5 ms for the paper's), detects the waves and replaces the plots' data in one message.
The sweep follows in a separate callback, so the live views never wait for it.
"""

from __future__ import annotations

import html
import io
import time
from typing import Any

import numpy as np
import panel as pn
import param
from bokeh.models import (
    ColorBar,
    ColumnDataSource,
    Div,
    InlineStyleSheet,
    LabelSet,
    Legend,
    LegendItem,
    LinearColorMapper,
    Span,
)
from bokeh.palettes import Viridis256
from bokeh.plotting import figure

from granwave.config import DEFAULTS, build_run, user_materials
from granwave.core.errors import GranwaveError
from granwave.metrics import kind_metric
from granwave.model.materials import builtin_names
from granwave.model.sensors import SIGNED_KINDS
from granwave.present.explore import state as S
from granwave.vocabulary import Quantity, by_key, quantities

#: changes within this many milliseconds of the first one are simulated together
DEBOUNCE_MS = 0
#: the sweep that follows a change starts this long after the live views went out
SWEEP_DELAY_MS = 40
_RUN_ERRORS = (GranwaveError, ValueError, TypeError, KeyError, ArithmeticError)

_CSS = """
.gw-readout table {border-collapse: collapse; font-size: 14px;}
.gw-readout td, .gw-readout th {padding: 2px 10px; text-align: right;}
.gw-readout th {color: #555; font-weight: 600;}
.gw-readout td:first-child {text-align: left; font-weight: 600;}
.gw-status {font-size: 12px; color: #555;}
.gw-error {color: #b00020; font-weight: 600;}
.gw-warn {color: #8a5a00;}
"""


class LimitedFileDropper(pn.widgets.FileDropper):
    """A FileDropper that refuses, on the server, a file past ``max_bytes`` while its chunks arrive
    (the page's own check is FilePond's ``max_file_size``; this one holds for any client)."""

    max_bytes = param.Integer(default=S.DEFAULT_MAX_UPLOAD, bounds=(1, None))
    refused = param.String(default="", doc="the last file refused (its name as the page gave it)")

    _rename = {**pn.widgets.FileDropper._rename, "max_bytes": None, "refused": None}

    def __init__(self, **params):
        super().__init__(**params)
        self._received: dict[str, int] = {}
        self._refusing: set[str] = set()

    def _process_event(self, event):
        if event.event_name == "upload_event":
            data = event.data
            name = str(data.get("name", ""))
            first, last = data.get("chunk") == 1, data.get("chunk") == data.get("total_chunks")
            if first:
                self._refusing.discard(name)
            if name in self._refusing:  # (the rest of a refused file: dropped as it comes)
                if last:
                    self._refusing.discard(name)
                return
            got = (0 if first else self._received.get(name, 0)) + len(data.get("data") or b"")
            if got > self.max_bytes:
                self._file_buffer.pop(name, None)
                self._received.pop(name, None)
                if not last:
                    self._refusing.add(name)
                self.refused = ""  # (a refusal of the same name again is news too)
                self.refused = name
                return
            self._received[name] = got
            if last:
                self._received.pop(name, None)
        super()._process_event(event)


class HtmlBox:
    """A piece of HTML the page rewrites often: a Bokeh ``Div`` whose ``text`` alone changes (a Panel
    HTML pane re-sends its style sheets with each new text, which makes Bokeh re-walk the whole
    document: ~75 ms a change on this page), shown by ``.pane``."""

    def __init__(self, text: str = "", **kw):
        self.div = Div(text=text, stylesheets=[InlineStyleSheet(css=_CSS)], sizing_mode="stretch_width", **kw)
        self.pane = pn.pane.Bokeh(self.div, sizing_mode="stretch_width")

    @property
    def object(self) -> str:
        return self.div.text

    @object.setter
    def object(self, text: str) -> None:
        if text != self.div.text:
            self.div.text = text


#: Panel 1.9 names a widget's label ``label`` and a button's colour ``color`` (``name`` and
#: ``button_type`` before)
_LABEL = "label" if "label" in pn.widgets.TextInput.param else "name"
_COLOR = "color" if "color" in pn.widgets.Button.param else "button_type"


def _w(cls, label: str, **kw):
    """A widget of ``cls`` labelled ``label``, in the spelling of the Panel installed."""
    kw["label" if cls is pn.widgets.FileDownload else _LABEL] = label
    if "button_type" in kw:
        kw[_COLOR] = kw.pop("button_type")
    if "button_style" in kw and "variant" in cls.param:
        kw["variant"] = kw.pop("button_style")
    return cls(**kw)


def _materials_options(user: dict) -> list[str]:
    return [*user, *(n for n in builtin_names() if n not in user)]


class Explorer:
    """One page of ``granwave explore`` over a start set-up (see :func:`granwave.present.explore.app`)."""

    def __init__(self, run=None, materials=None, *, max_upload: int | str = S.DEFAULT_MAX_UPLOAD,
                 upload_chunk: int = 1024 ** 2):
        pn.extension("filedropper", raw_css=[_CSS], notifications=False)
        table, mats = S.load_start(run, materials)
        self.materials: dict = dict(mats)
        self.max_upload = S.parse_size(max_upload)
        self.upload_chunk = int(upload_chunk)
        self.scratch = S.Scratch()
        self.current: S.Computed | None = None
        self.measured_raw: tuple | None = None  # (traces, features, name)
        self.measured: S.Measured | None = None
        self.fit: S.FitView | None = None
        self.last_sweep: S.Sweep | None = None
        self._pending = False
        self._sweep_pending = False
        self._first_change: float | None = None
        self._quiet = False  # (set while the page itself changes widgets)
        self._override_modulus = table.get("wall_modulus") is not None
        # (the run options the page has no input for, e.g. sensor_kind, dt, record: kept as given)
        self._extra = {k: table[k] for k in _run_keys_without_input() if table.get(k) is not None}
        self._build_inputs(table)
        self._build_views()
        self._build_sweep()
        self._build_uploads()
        self._build_exports()
        self.layout = self._assemble()
        self._sync_visibility()
        self._update()

    # -------------------------------------------------------------------------------------------
    # inputs

    def _build_inputs(self, table: dict) -> None:
        o = {**DEFAULTS, **table}
        run = build_run(table, self.materials)
        W = pn.widgets
        kind = "layers" if table.get("layers") else "rod" if table.get("rod") else "wall"
        mat_opts = _materials_options(self.materials)
        self.w_kind = _w(W.RadioButtonGroup, "medium", options=["wall", "rod", "layers"], value=kind,
                                         button_type="primary", button_style="outline")
        self.w_medium_material = _w(W.Select, "material (wall / rod)", options=mat_opts,
                                          value=str(table.get("rod") or table.get("wall") or "steel_440c"))
        e = run.medium.contact_material.youngs_modulus
        si = {"layers": str(table.get("layers") or "steel_440c:6.35mm,ptfe:25.4mm"),
              "length": o.get("length") or 0.1524, "radius": o["radius"], "base": str(o["base"]),
              "lumped_elements": int(o.get("lumped_elements") or 0), "wall_modulus": e,
              "wall_damping": _num(table.get("wall_damping")), "beads": max(int(o["beads"]), 1),
              "bead_material": str(o["bead_material"]), "bead_radius": o["bead_radius"],
              "chain_damping": float(S.si(_num(o["chain_damping"]) or 0.0, 0)),
              "no_damping": bool(o["no_damping"]), "drop_height": run.striker.drop_height or 0.01,
              "velocity": float(f"{run.striker.impact_velocity():.4g}"),
              **{q.key: _option_value(q, run.options) for q in _run_inputs()}}
        choices = {"bead_material": mat_opts}
        # the inputs of the vocabulary's quantities (granwave.vocabulary: label, range, display unit)
        for key, value in si.items():
            q = by_key()[key]
            setattr(self, f"w_{q.widget.attr or key}", _input(q, value, choices.get(key)))
        self.w_modulus_reset = _w(W.Button, "material's own E", button_type="light", width=140,
                                        description="E of the material the last bead touches (wall, rod or top "
                                                    "layer); the slider replaces it")
        by = "velocity" if table.get("velocity") is not None else "drop height"
        self.w_strike_by = _w(W.RadioButtonGroup, "striker", options=["drop height", "velocity"], value=by,
                                              button_type="primary", button_style="outline")
        # user materials
        self.w_mat_name = _w(W.TextInput, "name", placeholder="my_polymer")
        self.w_mat_density = _w(W.FloatInput, "density [kg/m^3]", start=1.0, value=1300.0)
        self.w_mat_modulus = _w(W.FloatInput, "Young's modulus [GPa]", start=1e-6, value=3.0)
        self.w_mat_poisson = _w(W.FloatInput, "Poisson ratio", start=-1.0, end=0.5, value=0.35)
        self.w_mat_damping = _w(W.FloatInput, "gamma_w against the chain [kg/s] (optional)", start=0.0, value=None)
        self.w_mat_add = _w(W.Button, "add material", button_type="primary")
        self.w_mat_add.on_click(self._add_material)
        self.mat_list = HtmlBox(self._materials_html())
        self.inputs = [self.w_kind, self.w_medium_material, self.w_layers, self.w_length, self.w_radius,
                       self.w_base, self.w_lumped, self.w_modulus, self.w_wall_damping, self.w_beads,
                       self.w_bead_material, self.w_bead_radius, self.w_chain_damping, self.w_no_damping,
                       self.w_strike_by, self.w_drop, self.w_velocity, *self._run_widgets()]
        for w in self.inputs:
            w.param.watch(self._changed, "value")
        self.w_modulus_reset.on_click(self._reset_modulus)

    def table(self) -> dict:
        """The run table of the inputs (SI): what is simulated and exported."""
        t: dict[str, Any] = dict(self._extra)
        kind = self.w_kind.value
        if kind == "wall":
            t["wall"] = self.w_medium_material.value
        else:
            if kind == "rod":
                t["rod"] = self.w_medium_material.value
                t["length"] = _si("length", self.w_length.value)
            else:
                t["layers"] = self.w_layers.value.strip()
            t["radius"] = _si("radius", self.w_radius.value)
            t["base"] = self.w_base.value
            if self.w_lumped.value:
                t["lumped_elements"] = int(self.w_lumped.value)
        if self._override_modulus:
            t["wall_modulus"] = _si("wall_modulus", self.w_modulus.value)
        t["beads"] = int(self.w_beads.value)
        t["bead_material"] = self.w_bead_material.value
        t["bead_radius"] = _si("bead_radius", self.w_bead_radius.value)
        if self.w_strike_by.value == "velocity":
            t["velocity"] = float(self.w_velocity.value)
        else:
            t["drop_height"] = _si("drop_height", self.w_drop.value)
        if self.w_no_damping.value:
            t["no_damping"] = True
        else:
            t["chain_damping"] = float(self.w_chain_damping.value if self.w_chain_damping.value is not None else 0.0)
            if self.w_wall_damping.value is not None:
                t["wall_damping"] = float(self.w_wall_damping.value)
        for q in _run_inputs():  # the run options (granwave.RunOptions) the page edits
            t[q.key] = _option_entry(q, getattr(self, f"w_{q.widget.attr or q.key}").value)
        return t

    def _run_widgets(self) -> list:
        """The inputs of the run options, in the vocabulary's order."""
        return [getattr(self, f"w_{q.widget.attr or q.key}") for q in _run_inputs()]

    def _sync_visibility(self) -> None:
        kind = self.w_kind.value
        self.w_medium_material.visible = kind != "layers"
        self.w_layers.visible = kind == "layers"
        self.w_length.visible = kind == "rod"
        for w in (self.w_radius, self.w_base, self.w_lumped):
            w.visible = kind != "wall"
        self.w_drop.disabled = self.w_strike_by.value != "drop height"
        self.w_velocity.disabled = self.w_strike_by.value != "velocity"
        for w in (self.w_chain_damping, self.w_wall_damping):
            w.disabled = bool(self.w_no_damping.value)

    def _touched_modulus(self) -> float | None:
        """E of the material the last bead touches, without the page's override [Pa]."""
        t = self.table()
        t.pop("wall_modulus", None)
        try:
            return float(build_run(t, self.materials).medium.contact_material.youngs_modulus)
        except _RUN_ERRORS:
            return None

    def _set_quietly(self, widget, value) -> None:
        self._quiet = True
        try:
            widget.value = value
        finally:
            self._quiet = False

    def _medium_changed(self) -> None:
        """A new medium: the modulus input shows its touched material's E (unless the page set one)."""
        if self._override_modulus:
            return
        e = self._touched_modulus()
        if e is not None:
            self._set_quietly(self.w_modulus, _disp(e, 9))

    def _reset_modulus(self, _event=None) -> None:
        self._override_modulus = False
        e = self._touched_modulus()
        if e is not None:
            self._set_quietly(self.w_modulus, _disp(e, 9))
        self._changed()

    def _add_material(self, _event=None) -> None:
        name = (self.w_mat_name.value or "").strip()
        try:
            if not name.isidentifier():
                raise ValueError("a material's name is letters, digits and _ (e.g. my_polymer)")
            row = {"density": self.w_mat_density.value, "youngs_modulus": S.si(self.w_mat_modulus.value, 9),
                   "poisson_ratio": self.w_mat_poisson.value}
            if self.w_mat_damping.value is not None:
                row["wall_damping"] = self.w_mat_damping.value
            if any(v is None for v in row.values()):
                raise ValueError("give the density, Young's modulus and Poisson ratio")
            mat = user_materials({name: row})[name]
        except _RUN_ERRORS as e:
            self.mat_list.object = self._materials_html(f"not added: {e}")
            return
        self.materials[name] = mat
        opts = _materials_options(self.materials)
        for w in (self.w_medium_material, self.w_bead_material):
            keep = w.value
            self._quiet = True
            try:
                w.options = opts
                w.value = keep
            finally:
                self._quiet = False
        self.mat_list.object = self._materials_html(f"added {name}: pick it as a wall, rod, layer or bead material")

    def _materials_html(self, note: str = "") -> str:
        rows = "".join(
            f"<tr><td>{html.escape(n)}</td><td>{m.density:g}</td><td>{m.youngs_modulus / 1e9:.4g}</td>"
            f"<td>{m.poisson_ratio:g}</td><td>{'' if m.wall_damping is None else f'{m.wall_damping:.4g}'}</td></tr>"
            for n, m in self.materials.items())
        table = ("<table><tr><th>name</th><th>rho [kg/m^3]</th><th>E [GPa]</th><th>nu</th>"
                 f"<th>gamma_w [kg/s]</th></tr>{rows}</table>") if rows else "<i>no user materials</i>"
        return table + (f"<div class='gw-status'>{html.escape(note)}</div>" if note else "")

    # -------------------------------------------------------------------------------------------
    # the live update

    def _changed(self, event=None) -> None:
        if self._quiet:
            return
        obj = getattr(event, "obj", None)
        if obj is self.w_modulus:
            self._override_modulus = True
        elif obj in (self.w_kind, self.w_medium_material, self.w_layers):
            self._medium_changed()
        if obj in (self.w_kind, self.w_strike_by, self.w_no_damping):
            self._sync_visibility()
        if self._first_change is None:
            self._first_change = time.perf_counter()
        doc = pn.state.curdoc
        if doc is None or doc.session_context is None:  # a notebook: at once
            self._update()
            return
        if not self._pending:
            self._pending = True
            if DEBOUNCE_MS:
                doc.add_timeout_callback(self._update, DEBOUNCE_MS)
            else:  # (the changes already queued are taken first: one update for them all)
                doc.add_next_tick_callback(self._update)

    def _update(self) -> None:
        self._pending = False
        started = self._first_change or time.perf_counter()
        self._first_change = None
        try:
            table = self.table()
            c = S.compute(table, self.materials)
        except _RUN_ERRORS as e:
            msg = str(e.args[0]) if isinstance(e, KeyError) and e.args else str(e)
            self.status.object = f"<span class='gw-error' id='gw-error'>{html.escape(msg)}</span>"
            self.title.object = self._title_html(None)
            return
        self.current = c
        if self.measured_raw is not None:
            ds, res, name = self.measured_raw
            self.measured = S.align_measured(ds, res, c, name)
        with pn.io.hold():
            self._draw(c)
        took = time.perf_counter() - started
        warn = "".join(f"<div class='gw-warn'>warning: {html.escape(w)}</div>" for w in c.warnings[:3])
        self.status.object = (f"<span class='gw-status' id='gw-timing' data-compute-ms='{c.seconds * 1e3:.1f}' "
                              f"data-update-ms='{took * 1e3:.1f}'>simulated and analysed in "
                              f"{c.seconds * 1e3:.1f} ms; page updated {took * 1e3:.0f} ms after the change"
                              f"</span>{warn}")
        if self.w_follow.value:
            self._schedule_sweep()

    def _title_html(self, c: S.Computed | None) -> str:
        what = "the set-up has an error (below): the views show the last good one" if c is None else \
            html.escape(S.describe(c.table))
        return f"<h2 style='margin:4px 0'>granwave explore</h2><div class='gw-status'>{what}</div>"

    def _draw(self, c: S.Computed) -> None:
        d = c.detection
        ds = c.ds
        t_ms = (ds.time.values * 1e3).astype(np.float32)
        kind, unit = S.signal_kind(ds)
        _set_xy(self.src_force, t_ms, ds.sensor_signal.sel(sensor=d.sensor).values)
        _set_xy(self.src_wall, t_ms, ds.medium_force.values)
        marks = [(n, p) for n, p in (("incident", d.incident), ("PSW", d.psw), ("SSW", d.ssw)) if p is not None]
        # (a velocity's or an acceleration's reflected pulses lie below zero: mark them there)
        sign = {n: -1.0 if kind in SIGNED_KINDS and n != "incident" else 1.0 for n, _ in marks}
        self.src_marks.data = {"t": [p.time * 1e3 for _, p in marks], "f": [sign[n] * p.peak for n, p in marks],
                               "label": [f"{n} {sign[n] * p.peak:.4g} {unit}" for n, p in marks],
                               "color": [{"incident": "#1f77b4", "PSW": "#d62728", "SSW": "#2ca02c"}[n]
                                         for n, _ in marks]}
        self.fig_force.yaxis.axis_label = f"{S.QUANTITY[kind]} at bead {d.sensor} [{unit}]"
        self.fig_force.title.text = f"sensor {S.QUANTITY[kind]}"
        if self.measured is not None:
            self.src_measured.data = {"t": [t * 1e3 for t in self.measured.times], "f": self.measured.forces}
        img, t0, t1 = S.space_time(ds)
        self.map_mapper.high = float(max(img.max(), 1e-9))
        self.src_map.data = {"image": [img.astype(np.float32)], "x": [t0 * 1e3], "y": [0.5], "dw": [(t1 - t0) * 1e3],
                             "dh": [img.shape[0]]}
        self.fig_map.y_range.start, self.fig_map.y_range.end = 0.5, img.shape[0] + 0.5
        self.fig_map.yaxis.axis_label = f"contact (k above bead k; {img.shape[0]}: medium)"
        self.readout.object = self._readout_html(c)
        self.title.object = self._title_html(c)
        self._mark_sweep_current()

    def _legend(self) -> None:
        """The sensor plot's legend: the overlays that are drawn."""
        items = [LegendItem(label="granwave", renderers=[self.r_force])]
        if self.measured is not None:
            items.append(LegendItem(label=f"measured: {self.measured.name} (aligned)", renderers=[self.r_measured]))
        if self.fit is not None and self.fit.predicted is not None:
            items.append(LegendItem(label="fit: best point (its set-up)", renderers=[self.r_fit]))
        self.fig_force.legend[0].items = items

    def _readout_html(self, c: S.Computed) -> str:
        m = c.metrics
        kind, unit = S.signal_kind(c.ds)

        def peak_of(name):  # (a peak in the sensor kind's unit: psw_peak_m_per_s for velocity)
            return m.get(kind_metric(name, kind))

        def cell(key, text):
            v = m.get(key)
            si = "" if v is None else f" data-si='{float(v)!r}'"
            return f"<td id='gw-{key.replace('_', '-')}'{si}>{html.escape(text)}</td>"

        rows = [f"<tr><td>incident</td><td>t = {m['incident_time_s'] * 1e6:.2f} \u00b5s</td><td></td>"
                f"<td>{peak_of('incident_peak_N'):.4g} {unit}</td></tr>"]
        for w in ("psw", "ssw"):
            peak = peak_of(f"{w}_peak_N")
            rows.append(f"<tr><td>{w.upper()}</td>{cell(f'{w}_tof_s', S.fmt_tof(m.get(f'{w}_tof_s')))}"
                        f"{cell(f'{w}_ratio', S.fmt_ratio(m.get(f'{w}_ratio')))}"
                        f"<td>{'' if peak is None else f'{peak:.4g} {unit}'}</td></tr>")
        contact = m.get("wall_contact_time_s")
        extra = "" if contact is None else (f"<div class='gw-status'>wall contact {contact * 1e6:.2f} \u00b5s; "
                                            f"sensor preload {peak_of('sensor_preload_N') or 0:.4g} {unit}</div>")
        return ("<div class='gw-readout'><table><tr><th></th><th>time of flight</th><th>ratio</th>"
                f"<th>peak</th></tr>{''.join(rows)}</table>{extra}</div>")

    # -------------------------------------------------------------------------------------------
    # views

    def _build_views(self) -> None:
        tools = "pan,wheel_zoom,box_zoom,reset,save"
        self.src_force = ColumnDataSource({"t": [], "f": []}, name="gw-force")
        self.src_marks = ColumnDataSource({"t": [], "f": [], "label": [], "color": []})
        self.src_measured = ColumnDataSource({"t": [], "f": []}, name="gw-measured")
        self.src_fit = ColumnDataSource({"t": [], "f": []}, name="gw-fit")
        f = figure(height=330, sizing_mode="stretch_width", tools=tools, title="sensor force",
                   x_axis_label="time since impact [ms]", y_axis_label="force at the sensor [N]")
        f.y_range.range_padding = 0.12
        self.r_measured = f.multi_line("t", "f", source=self.src_measured, color="#ff7f0e", alpha=0.55,
                                       line_width=1)
        self.r_fit = f.line("t", "f", source=self.src_fit, color="#9467bd", line_dash="dashed", line_width=1.5)
        self.r_force = f.line("t", "f", source=self.src_force, color="black", line_width=1.5)
        f.scatter("t", "f", source=self.src_marks, color="color", size=9)
        f.add_layout(LabelSet(x="t", y="f", text="label", source=self.src_marks, x_offset=6, y_offset=4,
                              text_font_size="11px"))
        f.add_layout(Legend(items=[LegendItem(label="granwave", renderers=[self.r_force])], location="top_right",
                            click_policy="hide"))
        self.fig_force = f
        self.src_map = ColumnDataSource({"image": [], "x": [], "y": [], "dw": [], "dh": []}, name="gw-map")
        self.map_mapper = LinearColorMapper(palette=Viridis256, low=0.0, high=1.0)
        m = figure(height=300, sizing_mode="stretch_width", tools=tools, title="contact forces along the chain",
                   x_axis_label="time since impact [ms]", y_axis_label="contact", x_range=self.fig_force.x_range)
        m.image(image="image", x="x", y="y", dw="dw", dh="dh", source=self.src_map, color_mapper=self.map_mapper)
        m.add_layout(ColorBar(color_mapper=self.map_mapper, title="N", width=10), "right")
        self.fig_map = m
        self.src_wall = ColumnDataSource({"t": [], "f": []}, name="gw-wall")
        w = figure(height=300, sizing_mode="stretch_width", tools=tools, title="force on the medium",
                   x_axis_label="time since impact [ms]", y_axis_label="force [N]", x_range=self.fig_force.x_range)
        w.line("t", "f", source=self.src_wall, color="#8c564b", line_width=1.5)
        self.fig_wall = w
        # (fixed heights: a new text then re-lays out nothing but the box itself)
        self.title = HtmlBox(self._title_html(None), height=58)
        self.readout = HtmlBox("", height=112)
        self.status = HtmlBox("", height=62)

    # -------------------------------------------------------------------------------------------
    # vary one parameter

    def _build_sweep(self) -> None:
        W = pn.widgets
        self.w_axis = _w(W.Select, "parameter", width=330, value=S.SWEEP_AXES[0].path,
                               options={f"{a.label} ({a.path})": a.path for a in S.SWEEP_AXES})
        a = S.SWEEP_AXES[0]
        self.w_low = _w(W.FloatInput, f"from [{a.unit}]", value=a.low, width=130)
        self.w_high = _w(W.FloatInput, f"to [{a.unit}]", value=a.high, width=130)
        self.w_points = _w(W.IntInput, "points", start=2, end=200, value=30, width=100)
        self.w_log = _w(W.Checkbox, "log spacing", value=a.log)
        self.w_follow = _w(W.Checkbox, "re-run when the set-up changes", value=True)
        self.w_run_sweep = _w(W.Button, "run the sweep", button_type="primary")
        self.sweep_status = HtmlBox("", height=24)
        self.w_axis.param.watch(self._axis_changed, "value")
        for w in (self.w_low, self.w_high, self.w_points, self.w_log):
            w.param.watch(lambda _e: self._schedule_sweep(), "value")
        self.w_run_sweep.on_click(lambda _e: self._run_sweep())
        self.src_sweep = ColumnDataSource({"x": [], "psw_tof": [], "ssw_tof": [], "psw_ratio": [], "ssw_ratio": []},
                                          name="gw-sweep")
        tools = "pan,wheel_zoom,box_zoom,reset,save,hover"
        ft = figure(height=260, sizing_mode="stretch_width", tools=tools, title="time of flight",
                    x_axis_label=f"{a.label} [{a.unit}]", y_axis_label="TOF [\u00b5s]")
        ft.line("x", "psw_tof", source=self.src_sweep, color="#d62728", legend_label="PSW")
        ft.scatter("x", "psw_tof", source=self.src_sweep, color="#d62728", size=5)
        ft.line("x", "ssw_tof", source=self.src_sweep, color="#2ca02c", legend_label="SSW")
        ft.scatter("x", "ssw_tof", source=self.src_sweep, color="#2ca02c", size=5)
        fr = figure(height=260, sizing_mode="stretch_width", tools=tools, title="amplitude ratio",
                    x_axis_label=f"{a.label} [{a.unit}]", y_axis_label="reflected / incident peak",
                    x_range=ft.x_range)
        fr.line("x", "psw_ratio", source=self.src_sweep, color="#d62728", legend_label="PSW")
        fr.scatter("x", "psw_ratio", source=self.src_sweep, color="#d62728", size=5)
        fr.line("x", "ssw_ratio", source=self.src_sweep, color="#2ca02c", legend_label="SSW")
        fr.scatter("x", "ssw_ratio", source=self.src_sweep, color="#2ca02c", size=5)
        self.sweep_spans = []
        for fig in (ft, fr):
            fig.legend.location = "top_right"
            span = Span(location=0, dimension="height", line_color="#555", line_dash="dotted", visible=False)
            fig.add_layout(span)
            self.sweep_spans.append(span)
        self.fig_sweep_tof, self.fig_sweep_ratio = ft, fr

    def _axis(self) -> S.Axis:
        return S.AXES[self.w_axis.value]

    def _axis_changed(self, _event) -> None:
        a = self._axis()
        self._quiet = True
        try:
            setattr(self.w_low, _LABEL, f"from [{a.unit}]")
            setattr(self.w_high, _LABEL, f"to [{a.unit}]")
            self.w_low.value, self.w_high.value, self.w_log.value = a.low, a.high, a.log
        finally:
            self._quiet = False
        for fig in (self.fig_sweep_tof, self.fig_sweep_ratio):
            fig.xaxis.axis_label = f"{a.label} [{a.unit}]" if a.unit else a.label
        self._schedule_sweep()

    def _schedule_sweep(self) -> None:
        if self._quiet:
            return
        doc = pn.state.curdoc
        if doc is None or doc.session_context is None:
            self._run_sweep()
            return
        if not self._sweep_pending:
            self._sweep_pending = True
            doc.add_timeout_callback(self._run_sweep, SWEEP_DELAY_MS)

    def _run_sweep(self) -> None:
        self._sweep_pending = False
        a = self._axis()
        try:
            values = S.axis_values(a, float(self.w_low.value), float(self.w_high.value), int(self.w_points.value),
                                   bool(self.w_log.value))
            sw = S.sweep(self.table(), self.materials, a, values)
        except (*_RUN_ERRORS, TypeError) as e:
            self.sweep_status.object = f"<span class='gw-error'>{html.escape(str(e))}</span>"
            return
        self.last_sweep = sw
        m = sw.metrics
        with pn.io.hold():
            self.src_sweep.data = {"x": sw.values, "psw_tof": m["psw_tof_s"] * 1e6, "ssw_tof": m["ssw_tof_s"] * 1e6,
                                   "psw_ratio": m["psw_ratio"], "ssw_ratio": m["ssw_ratio"]}
            self._mark_sweep_current()
        failed = (f"; {len(sw.errors)} failed, e.g. {html.escape(sw.errors[0])}" if sw.errors else "")
        self.sweep_status.object = (f"<span class='gw-status' id='gw-sweep-status' data-points='{len(sw.values)}'>"
                                    f"{len(sw.values)} runs through run_batch in {sw.seconds * 1e3:.0f} ms"
                                    f"{failed}</span>")

    def _mark_sweep_current(self) -> None:
        if self.current is None or not self.sweep_spans:
            return
        from granwave.config.paths import current_value

        a = self._axis()
        try:
            v = current_value(build_run(self.current.table, self.materials), a.path)
        except _RUN_ERRORS:
            v = None
        for span in self.sweep_spans:
            span.visible = v is not None
            if v is not None:
                span.location = float(v) / 10.0 ** a.exponent

    # -------------------------------------------------------------------------------------------
    # uploads

    def _build_uploads(self) -> None:
        W = pn.widgets
        limit_kb = max(1, self.max_upload // 1024)
        common = {"multiple": False, "max_file_size": f"{limit_kb}KB", "chunk_size": self.upload_chunk,
                  "max_bytes": self.max_upload, "previews": [], "sizing_mode": "stretch_width"}
        # (no accepted_filetypes: FilePond checks MIME types, which browsers do not know for .nc, .npz or
        # .tdms; the readers tell a file's format from its bytes and refuse what they cannot read)
        self.w_traces = LimitedFileDropper(css_classes=["gw-traces"], **common)
        self.w_sensitivity = _w(W.TextInput, "sensitivity of a volt record (optional, e.g. 22.5mV/N)", value="")
        self.w_clear_traces = _w(W.Button, "remove the overlay", button_type="light")
        self.traces_status = HtmlBox(f"<span class='gw-status'>CSV/TXT, .npz, netCDF or TDMS, up to "
                                     f"{S.show_size(self.max_upload)}</span>")
        self.w_traces.param.watch(self._traces_uploaded, "value")
        self.w_traces.param.watch(lambda e: self._refused(e, self.traces_status), "refused")
        self.w_clear_traces.on_click(self._clear_traces)
        self.w_fit = LimitedFileDropper(css_classes=["gw-fitfile"], **common)
        self.fit_status = HtmlBox(f"<span class='gw-status'>a fit.nc of granwave fit --out, up to "
                                  f"{S.show_size(self.max_upload)}</span>")
        self.fit_plots = pn.Row(sizing_mode="stretch_width")
        self.w_fit.param.watch(self._fit_uploaded, "value")
        self.w_fit.param.watch(lambda e: self._refused(e, self.fit_status), "refused")

    def _refused(self, event, pane) -> None:
        if event.new:
            pane.object = (f"<span class='gw-error' id='gw-refused'>refused {html.escape(event.new)}: larger than "
                           f"the page's limit of {S.show_size(self.max_upload)}</span>")

    @staticmethod
    def _take(widget) -> tuple[str, bytes] | None:
        if not widget.value:
            return None
        name, data = next(iter(widget.value.items()))
        widget.value.clear()  # (kept by the app in its own scratch folder, not in the widget)
        return str(name), data if isinstance(data, bytes) else str(data).encode("utf-8")

    def _traces_uploaded(self, _event) -> None:
        got = self._take(self.w_traces)
        if got is None:
            return
        name, data = got
        if len(data) > self.max_upload:  # (the chunks were checked; this is the whole file)
            self.traces_status.object = f"<span class='gw-error' id='gw-refused'>refused {html.escape(name)}</span>"
            return
        path = self.scratch.write(data, name)
        try:
            ds, res = S.read_measured(path, self.w_sensitivity.value.strip() or None, name)
        except _RUN_ERRORS as e:
            self.traces_status.object = f"<span class='gw-error'>{html.escape(name)}: {html.escape(str(e))}</span>"
            return
        finally:
            path.unlink(missing_ok=True)
        self.measured_raw = (ds, res, name)
        if self.current is not None:
            self.measured = S.align_measured(ds, res, self.current, name)
            self.src_measured.data = {"t": [t * 1e3 for t in self.measured.times], "f": self.measured.forces}
        self._legend()
        mean = res["mean"]
        sim = self.current.metrics if self.current is not None else {}
        rows = "".join(
            f"<tr><td>{w.upper()}</td><td>{S.fmt_tof(mean.get(f'{w}_tof_s'))}</td>"
            f"<td>{S.fmt_ratio(mean.get(f'{w}_ratio'))}</td><td>{S.fmt_tof(sim.get(f'{w}_tof_s'))}</td>"
            f"<td>{S.fmt_ratio(sim.get(f'{w}_ratio'))}</td></tr>" for w in ("psw", "ssw"))
        notes = "".join(f"<div class='gw-status'>{html.escape(n)}</div>" for n in self.measured.notes[:6])
        self.traces_status.object = (
            f"<div id='gw-measured' data-strikes='{len(res['strikes'])}'><b>{html.escape(name)}</b>{notes}"
            "<div class='gw-readout'><table><tr><th></th><th>measured TOF</th><th>ratio</th><th>simulated TOF</th>"
            f"<th>ratio</th></tr>{rows}</table></div><div class='gw-status'>(measured: mean of the strikes; "
            "the ratio of a measured strike is of its dynamic, baseline-removed peaks)</div></div>")

    def _clear_traces(self, _event=None) -> None:
        self.measured_raw = self.measured = None
        self.src_measured.data = {"t": [], "f": []}
        self._legend()
        self.traces_status.object = "<span class='gw-status'>overlay removed</span>"

    def _fit_uploaded(self, _event) -> None:
        got = self._take(self.w_fit)
        if got is None:
            return
        name, data = got
        path = self.scratch.write(data, name, allowed=(".nc", ".nc4", ".h5"))
        try:
            fv = S.load_fit(path)
        except _RUN_ERRORS as e:
            self.fit_status.object = f"<span class='gw-error'>{html.escape(name)}: {html.escape(str(e))}</span>"
            return
        finally:
            path.unlink(missing_ok=True)
        self.fit = fv
        self._show_fit(name, fv)

    def _show_fit(self, name: str, fv: S.FitView) -> None:
        from granwave.plotting import _prefixed

        rows = fv.summary.get("unknowns") or {}
        figs = []
        lines = []
        for path, x in fv.samples.items():
            unit = fv.units.get(path, "1")
            r = rows.get(path, {})
            factor, shown = _prefixed(unit, float(np.median(x)) if x.size else 1.0)
            hist, edges = np.histogram(x / factor, bins=30)
            p = figure(height=220, width=300, title=path, tools="pan,wheel_zoom,reset,save",
                       x_axis_label=f"{path} [{shown}]" if shown else path, y_axis_label="samples")
            p.quad(top=hist, bottom=0, left=edges[:-1], right=edges[1:], fill_color="#9467bd", line_color="white",
                   alpha=0.8)
            for key, dash in (("low", "dashed"), ("median", "solid"), ("high", "dashed")):
                if r.get(key) is not None:
                    p.add_layout(Span(location=float(r[key]) / factor, dimension="height", line_color="#333",
                                      line_dash=dash))
            if r.get("map") is not None:
                p.add_layout(Span(location=float(r["map"]) / factor, dimension="height", line_color="#d62728"))
            figs.append(pn.pane.Bokeh(p, width=320, height=240))
            if r.get("median") is not None:
                q = {k: float(r[k]) / factor if r.get(k) is not None else float("nan")
                     for k in ("median", "low", "high", "map")}
                lines.append(f"<tr><td>{html.escape(path)}</td><td>{q['median']:.4g}</td>"
                             f"<td>[{q['low']:.4g}, {q['high']:.4g}]</td><td>{q['map']:.4g}</td>"
                             f"<td>{html.escape(shown)}</td></tr>")
        self.fit_plots.objects = figs
        if fv.predicted is not None:
            p = fv.predicted
            self.src_fit.data = {"t": p.time.values * 1e3, "f": p.sensor_force.isel(sensor=0).values}
        else:
            self.src_fit.data = {"t": [], "f": []}
        self._legend()
        feats = fv.summary.get("features") or {}
        obs, pred = feats.get("observed") or {}, feats.get("predicted") or {}
        frows = "".join(f"<tr><td>{html.escape(k)}</td><td>{_feature(k, obs.get(k))}</td>"
                        f"<td>{_feature(k, pred.get(k))}</td></tr>" for k in obs)
        level = fv.summary.get("level", 0.95)
        note = "" if fv.predicted_error is None else f"<div class='gw-warn'>{html.escape(fv.predicted_error)}</div>"
        self.fit_status.object = (
            f"<div id='gw-fit' data-unknowns='{len(fv.samples)}'><b>{html.escape(name)}</b>: "
            f"{sum(x.size for x in fv.samples.values()) // max(len(fv.samples), 1)} samples per unknown; "
            "the histograms mark the median (solid), the "
            f"{level * 100:.0f} % interval (dashed) and the best point (red); its trace is drawn dashed on the "
            f"sensor force (the fit's own set-up){note}"
            f"<div class='gw-readout'><table><tr><th>unknown</th><th>median</th><th>{level * 100:.0f} %</th>"
            f"<th>best</th><th>unit</th></tr>{''.join(lines)}</table></div>"
            f"<div class='gw-readout'><table><tr><th>feature</th><th>observed</th><th>predicted</th></tr>{frows}"
            "</table></div></div>")

    # -------------------------------------------------------------------------------------------
    # exports (downloads built in memory: nothing is written where the page says)

    def _build_exports(self) -> None:
        W = pn.widgets
        dl = {"button_type": "success", "embed": False}
        self.dl_toml = _w(W.FileDownload, "run file (TOML)", callback=self._toml_bytes, filename="run.toml", **dl)
        self.dl_png = _w(W.FileDownload, "figure (PNG)", callback=self._png_bytes, filename="granwave.png", **dl)
        self.dl_nc = _w(W.FileDownload, "run (netCDF)", callback=self._nc_bytes, filename="run.nc", **dl)

    def _need_current(self) -> S.Computed:
        if self.current is None:
            raise ValueError("no successful run to export yet")
        return self.current

    def _toml_bytes(self):
        c = self._need_current()
        return io.BytesIO(S.export_toml(c.table, c.materials).encode("utf-8"))

    def _png_bytes(self):
        return io.BytesIO(S.figure_png(self._need_current(), self.measured, self.fit))

    def _nc_bytes(self):
        return io.BytesIO(S.netcdf_bytes(self._need_current().ds, self.scratch))

    # -------------------------------------------------------------------------------------------

    def _assemble(self):
        medium = _card("Medium", self.w_kind, self.w_medium_material, self.w_layers, self.w_length, self.w_radius,
                       self.w_base, self.w_lumped, self.w_modulus, self.w_modulus_reset, self.w_wall_damping)
        chain = _card("Chain", self.w_beads, self.w_bead_material, self.w_bead_radius, self.w_chain_damping,
                      self.w_no_damping)
        striker = _card("Striker and sensor", self.w_strike_by, self.w_drop, self.w_velocity, self.w_sensor)
        run = _card("Run and contact", *(w for w in self._run_widgets() if w is not self.w_sensor), collapsed=True)
        mats = _card("User materials", self.mat_list.pane, self.w_mat_name, self.w_mat_density, self.w_mat_modulus,
                     self.w_mat_poisson, self.w_mat_damping, self.w_mat_add, collapsed=True)
        sidebar = pn.Column(medium, chain, striker, run, mats, width=370)
        exports = pn.Row(pn.pane.HTML("<b>download:</b>", margin=(12, 4)), self.dl_toml, self.dl_png, self.dl_nc)
        sweep = pn.Column(pn.Row(self.w_axis, self.w_low, self.w_high, self.w_points),
                          pn.Row(self.w_log, self.w_follow, self.w_run_sweep), self.sweep_status.pane,
                          pn.Row(pn.pane.Bokeh(self.fig_sweep_tof, sizing_mode="stretch_width"),
                                 pn.pane.Bokeh(self.fig_sweep_ratio, sizing_mode="stretch_width"),
                                 sizing_mode="stretch_width"),
                          sizing_mode="stretch_width")
        measured = pn.Column(self.w_sensitivity, self.w_traces, self.w_clear_traces, self.traces_status.pane,
                             sizing_mode="stretch_width")
        fit = pn.Column(self.w_fit, self.fit_status.pane, self.fit_plots, sizing_mode="stretch_width")
        tabs = pn.Tabs(("Vary one parameter", sweep), ("Measured traces", measured), ("Fit (fit.nc)", fit),
                       sizing_mode="stretch_width", dynamic=False)
        main = pn.Column(self.title.pane, exports, self.readout.pane, self.status.pane,
                         pn.pane.Bokeh(self.fig_force, sizing_mode="stretch_width"),
                         pn.Row(pn.pane.Bokeh(self.fig_map, sizing_mode="stretch_width"),
                                pn.pane.Bokeh(self.fig_wall, sizing_mode="stretch_width"),
                                sizing_mode="stretch_width"),
                         tabs, sizing_mode="stretch_width")
        return pn.Row(sidebar, main, sizing_mode="stretch_width")


#: the titles of the collapsible cards of the page's left column, top to bottom
CARD_TITLES = ("Medium", "Chain", "Striker and sensor", "Run and contact", "User materials")


def _card(title: str, *objects, collapsed: bool = False):
    """A collapsible card of the left column headed by ``title`` (its header's text, which a
    collapsed card shows alone; the collapse button is named by it)."""
    if title not in CARD_TITLES:
        raise ValueError(f"card title {title!r}: not one of {CARD_TITLES}")
    return pn.Card(*objects, title=title, collapsed=collapsed, sizing_mode="stretch_width", margin=(4, 4))


def _set_xy(source: ColumnDataSource, t, f) -> None:
    """Replace a line's data, sending only the force column when the times are the same (float32:
    the page draws them, the readouts come from the float64 results)."""
    f = np.asarray(f, dtype=np.float32)
    old = source.data.get("t")
    if old is not None and len(old) == len(t) and len(t) and old[0] == t[0] and old[-1] == t[-1]:
        source.data["f"] = f
    else:
        source.data = {"t": t, "f": f}


_WIDGETS = {"slider": "EditableFloatSlider", "int": "IntInput", "float": "FloatInput",
            "select": "Select", "checkbox": "Checkbox", "text": "TextInput"}


def _input(q: Quantity, si_value, options: list | None = None):
    """The page's input of the vocabulary's quantity ``q`` showing ``si_value`` (its
    :class:`granwave.vocabulary.Widget`: kind, label, range and display unit)."""
    w = q.widget
    kw = dict(w.options or {})
    for name in ("start", "end", "step"):
        if getattr(w, name) is not None:
            kw[name] = getattr(w, name)
    if w.kind == "select":
        kw["options"] = list(options if options is not None else q.choices)
    value = _disp(si_value, w.exponent) if w.exponent and si_value is not None else si_value
    return _w(getattr(pn.widgets, _WIDGETS[w.kind]), w.label, value=value, **kw)


def _run_inputs() -> tuple[Quantity, ...]:
    """The run options with an input on the page (those with a widget in the vocabulary)."""
    return tuple(q for q in quantities() if q.group == "run" and q.widget is not None)


def _run_keys_without_input() -> tuple[str, ...]:
    """The run-file keys of the run options without an input on the page (the vocabulary's)."""
    return tuple(q.key for q in quantities() if q.group == "run" and q.widget is None)


def _option_value(q: Quantity, options) -> Any:
    """What the input of the run option ``q`` starts from (SI): the run's value."""
    v = getattr(options, q.field)
    if q.kind == "sensors":  # (the page shows one sensor: the first, or the default's)
        return int((list(v) or list(q.default))[0])
    return float(v) if q.kind in ("float", "gravity") else v


def _option_entry(q: Quantity, shown) -> Any:
    """The run-table entry of the input of the run option ``q`` (an empty number: 0 where 0 is
    allowed, else the default)."""
    if q.kind == "sensors":
        return [int(shown)]
    if q.kind == "bool":
        return bool(shown)
    if q.kind not in ("float", "gravity"):
        return shown
    if shown is None:
        shown = 0.0 if q.low == 0.0 and not q.low_open else q.default
    return _si(q.key, shown) if q.widget.exponent else float(shown)


def _si(key: str, shown) -> float:
    """The SI value of the input of ``key`` (its display unit undone)."""
    return by_key()[key].widget.to_si(shown)


def _disp(si_value, exponent: int) -> float:
    """An SI value in display units (10^exponent), rounded to 12 digits (no binary noise)."""
    return float(f"{float(si_value) / 10.0 ** exponent:.12g}")


def _num(v):
    if v is None:
        return None
    from granwave.core.units import parse_quantity

    return float(parse_quantity(v, "kg/s", "damping")) if isinstance(v, str) else float(v)


def _feature(key: str, v) -> str:
    if v is None:
        return "absent"
    return S.fmt_tof(v) if key.endswith("_tof_s") else S.fmt_ratio(v)


__all__ = ["CARD_TITLES", "DEBOUNCE_MS", "Explorer", "LimitedFileDropper"]
