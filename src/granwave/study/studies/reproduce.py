"""Run studies end to end: data (netCDF, CSV), figures (PNG, PDF), comparison report (Markdown).

:func:`reproduce` is what ``granwave reproduce`` calls. For every study it runs ``run()``, writes
``DIR/<study>.nc``, ``DIR/<study>.csv`` (plus one CSV per further group of variables),
``DIR/<study>.png`` and ``.pdf``, compares ``metrics()`` with ``paper_values.toml`` and finally
writes ``DIR/report.md`` with every comparison table. With ``doc=PATH`` it also writes the
validation document (figures as modest-resolution PNGs in the folder ``PATH`` without its suffix,
e.g. ``docs/validation/``), with the per-study discussion kept in the data file so that
regenerating the document keeps it.
"""

from __future__ import annotations

import math
import os
import platform
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import xarray as xr
from tqdm.auto import tqdm

from granwave._version import __version__
from granwave.results import CITATION, save
from granwave.study.studies import STUDIES, get_study
from granwave.study.studies._common import plt as _plt
from granwave.study.studies.paper import Comparison, compare, study_notes, tolerance_classes


@dataclass
class StudyOutput:
    """One study of a reproduce run."""

    name: str
    title: str
    dataset: xr.Dataset
    comparisons: list[Comparison]
    seconds: float
    files: list[Path] = field(default_factory=list)

    @property
    def counts(self) -> dict[str, int]:
        c = {"total": len(self.comparisons), "agree": 0, "known": 0, "unexpected": 0,
             "not computed": 0}
        for x in self.comparisons:
            if x.granwave is None:
                c["not computed"] += 1
            elif x.as_documented:
                c["agree" if x.within else "known"] += 1
            else:
                c["unexpected"] += 1
        return c


@dataclass
class ReproduceResult:
    """Everything a reproduce run produced."""

    outputs: list[StudyOutput]
    out_dir: Path
    report: Path
    seconds: float
    doc: Path | None = None
    quick: bool = False

    @property
    def comparisons(self) -> list[Comparison]:
        return [c for o in self.outputs for c in o.comparisons]

    @property
    def unexpected(self) -> list[Comparison]:
        """Comparisons whose outcome is not the documented one."""
        return [c for c in self.comparisons if c.granwave is not None and not c.as_documented]


def resolve_names(names: Sequence[str] | str | None) -> list[str]:
    """Study names in paper order; ``None``, ``"all"`` or an empty list mean every study."""
    if names is None or names == "all":
        return list(STUDIES)
    if isinstance(names, str):
        names = [names]
    names = [n for n in names if n]
    if not names or "all" in [n.lower() for n in names]:
        return list(STUDIES)
    mods = [get_study(n) for n in names]
    wanted = {m.NAME for m in mods}
    return [n for n in STUDIES if n in wanted]


def run_study(name: str, *, quick: bool = False, progress: bool = False) -> StudyOutput:
    """Run one study and compare it with the paper (no files written)."""
    mod = get_study(name)
    t0 = time.perf_counter()
    ds = mod.run(quick=quick, progress=progress)
    comps = compare(mod.NAME, mod.metrics(ds), strict=not quick)
    return StudyOutput(mod.NAME, mod.TITLE, ds, comps, time.perf_counter() - t0)


def write_csv(ds: xr.Dataset, stem: Path) -> list[Path]:
    """Write the variables of ``ds``, one CSV per set of dimensions.

    The largest group without a time dimension goes to ``<stem>.csv``; every other group to
    ``<stem>__<dims>.csv`` (e.g. ``fig3__wall-time.csv``).
    """
    groups: dict[tuple[str, ...], list[str]] = {}
    for name, da in ds.data_vars.items():
        groups.setdefault(tuple(da.dims), []).append(str(name))
    main = max((d for d in groups if "time" not in d), key=lambda d: len(groups[d]), default=None)
    paths = []
    for dims, names in groups.items():
        path = stem.with_suffix(".csv") if dims == main else stem.parent / (
            f"{stem.name}__{'-'.join(dims) or 'scalar'}.csv")
        if dims:
            df = ds[names].to_dataframe()
        else:
            df = ds[names].expand_dims("row").to_dataframe()
        df.to_csv(path, float_format="%.8g")
        paths.append(path)
    return paths


def _save_figure(fig, paths_dpi: Sequence[tuple[Path, int]]) -> None:
    for path, dpi in paths_dpi:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=dpi)


def reproduce(
    names: Sequence[str] | str | None = None,
    out: str | Path = "out/reproduce",
    *,
    doc: str | Path | None = None,
    quick: bool = False,
    progress: bool = True,
    dpi: int = 150,
    doc_dpi: int = 80,
    command: str | None = None,
) -> ReproduceResult:
    """Run ``names`` (default all), write figures, data and ``report.md`` under ``out``.

    Parameters
    ----------
    names : sequence of str or "all"
        Studies: ``fig3`` ... ``fig10``, ``table2``.
    out : path
        Output folder (created).
    doc : path, optional
        Also write the validation document there, its figures in the sibling folder of the same
        stem (``docs/validation.md`` -> ``docs/validation/``).
    quick : bool
        Reduced grids (a smoke test; the report says so).
    progress : bool
        tqdm progress bars on stderr.
    dpi, doc_dpi : int
        Resolution of the PNGs in ``out`` and in the document's folder.
    command : str, optional
        The command line to quote in the report (default: a reconstruction).
    """
    names = resolve_names(names)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    doc_path = None if doc is None else Path(doc)
    fig_dir = None if doc_path is None else doc_path.with_suffix("")
    t0 = time.perf_counter()
    outputs = []
    iterator = names
    if progress:
        iterator = tqdm(names, desc="reproduce", unit="study")
    for name in iterator:
        if progress:
            iterator.set_postfix_str(name)
        res = run_study(name, quick=quick, progress=progress)
        mod = get_study(name)
        stem = out / name
        res.files.append(save(res.dataset, stem.with_suffix(".nc")))
        res.files.extend(write_csv(res.dataset, stem))
        fig = mod.plot(res.dataset)
        targets = [(stem.with_suffix(".png"), dpi), (stem.with_suffix(".pdf"), dpi)]
        if fig_dir is not None:
            targets.append((fig_dir / f"{name}.png", doc_dpi))
        _save_figure(fig, targets)
        _plt().close(fig)
        res.files.extend(p for p, _ in targets[:2])
        outputs.append(res)
    seconds = time.perf_counter() - t0
    if command is None:
        command = "granwave reproduce " + (" ".join(names) if len(names) < len(STUDIES)
                                           else "all") + " --out DIR" + (" --quick" if quick
                                                                         else "")
    report = out / "report.md"
    report.write_text(render(outputs, seconds=seconds, quick=quick, command=command,
                             figure_prefix="", doc=False), "utf-8")
    result = ReproduceResult(outputs, out, report, seconds, quick=quick)
    if doc_path is not None:
        doc_path.parent.mkdir(parents=True, exist_ok=True)
        doc_path.write_text(render(outputs, seconds=seconds, quick=quick, command=command,
                                   figure_prefix=f"{fig_dir.name}/", doc=True), "utf-8")
        result.doc = doc_path
    return result


# ------------------------------------------------------------------------------------------------
# Markdown
# ------------------------------------------------------------------------------------------------


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def comparison_table(comps: Sequence[Comparison]) -> str:
    """The Markdown table: quantity | kind | source | paper | granwave | difference | tolerance |
    within?"""
    head = ("| quantity | kind | source | paper | granwave | difference | tolerance | within? |\n"
            "|---|---|---|---|---|---|---|---|\n")
    rows = []
    for c in comps:
        r = c.ref
        status = c.status
        if status.startswith("NO"):
            status = f"**{status}**"
        rows.append("| " + " | ".join(_cell(x) for x in (
            r.quantity, r.kind, r.source, r.paper_text(), c.granwave_text(), c.difference or "-",
            r.tolerance_text(), status)) + " |")
    return head + "\n".join(rows) + "\n"


def _footnotes(comps: Sequence[Comparison]) -> str:
    lines = []
    known = [c for c in comps if c.ref.known_disagreement]
    if known:
        lines.append("**Known disagreements** (granwave is not tuned to remove them):\n")
        for c in known:
            flag = "" if not c.within else " *(now within tolerance: update the data file)*"
            lines.append(f"- `{c.ref.id}` ({c.ref.quantity}){flag}: {c.ref.known_disagreement}")
        lines.append("")
    notes = [c for c in comps if c.ref.note]
    if notes:
        lines.append("**Notes:**\n")
        for c in notes:
            lines.append(f"- `{c.ref.id}`: {c.ref.note}")
        lines.append("")
    unexpected = [c for c in comps if c.granwave is not None and not c.as_documented
                  and c.ref.known_disagreement is None]
    if unexpected:
        lines.append("**Unexpected disagreements** (not documented in `paper_values.toml`):\n")
        for c in unexpected:
            lines.append(f"- `{c.ref.id}`: paper {c.ref.paper_text()}, granwave "
                         f"{c.granwave_text()} ({c.difference})")
        lines.append("")
    return "\n".join(lines)


def _quotes(comps: Sequence[Comparison]) -> str:
    lines = ["<details><summary>Where each number comes from (the paper's words)</summary>\n"]
    for c in comps:
        lines.append(f"- `{c.ref.id}` ({c.ref.source}): \"{c.ref.quote}\"")
    lines.append("\n</details>\n")
    return "\n".join(lines)


def _summary(outputs: Sequence[StudyOutput]) -> str:
    lines = ["| study | comparisons | within tolerance | known disagreements | unexpected | "
             "compute [s] |", "|---|---|---|---|---|---|"]
    tot = {"total": 0, "agree": 0, "known": 0, "unexpected": 0}
    for o in outputs:
        c = o.counts
        for k in tot:
            tot[k] += c[k]
        lines.append(f"| [{o.name}](#{o.name}) | {c['total']} | {c['agree']} | {c['known']} | "
                     f"{c['unexpected']} | {o.seconds:.2f} |")
    lines.append(f"| **all** | {tot['total']} | {tot['agree']} | {tot['known']} | "
                 f"{tot['unexpected']} | {sum(o.seconds for o in outputs):.2f} |")
    return "\n".join(lines) + "\n"


def _policy() -> str:
    lines = ["| class | tolerance | why |", "|---|---|---|"]
    for name, c in tolerance_classes().items():
        if "abs" in c:
            tol = "exact" if c["abs"] == 0 else f"+/- {c['abs']:g} (absolute)"
        else:
            tol = f"+/- {100 * c['rel']:g} %"
        lines.append(f"| `{name}` | {tol} | {_cell(c.get('reason', ''))} |")
    return "\n".join(lines) + "\n"


def render(outputs: Sequence[StudyOutput], *, seconds: float, quick: bool, command: str,
           figure_prefix: str, doc: bool) -> str:
    """The Markdown of ``report.md`` (``doc=False``) or of the validation document."""
    parts = []
    if doc:
        parts.append("# Validation against the paper\n")
        parts.append("<!-- GENERATED by `granwave reproduce ... --doc`: do not edit by hand. "
                     "Edit src/granwave/study/studies/paper_values.toml (numbers, tolerances, "
                     "discussion) and regenerate. -->\n")
        parts.append(
            f"Every number that {CITATION} states in its text, captions and Table 2, set against "
            "granwave. The numbers, their sources, the tolerance granwave is held to and, where "
            "granwave disagrees, the most likely reason live in "
            "`src/granwave/study/studies/paper_values.toml`; this page is generated from a run of "
            "`granwave reproduce` and `tests/test_studies.py` checks the same comparisons "
            "(every agreement stays an agreement, every documented disagreement stays "
            "documented).\n")
        parts.append("Regenerate (under a minute on 2 cores; the last run's time is stated below):\n\n"
                     "```\ngranwave reproduce all --out out/reproduce --doc docs/validation.md\n"
                     "```\n")
        parts.append("granwave is **not tuned** to the paper: every simulation uses the paper's "
                     "set-up and Table 1/Table 2 data as published (20 beads of 440C, R = 4.76 mm, "
                     "striker dropped from 1 cm, gamma_c = 4.582 kg/s, gamma_w from Table 2, "
                     "gravity, the static initial state, sensor force = mean of the bead's two "
                     "contacts). Where the paper leaves a choice open (the exact rod and layer "
                     "heights, the damping of the Fig. 4 sweep, the definition of a contact time) "
                     "the study module says what granwave takes.\n")
    else:
        parts.append("# granwave reproduce: comparison with the paper\n")
        parts.append(f"{CITATION}.\n")
    env = (f"granwave {__version__}, Python {platform.python_version()}, "
           f"{os.cpu_count()} CPU cores; command `{command}`; total run time {seconds:.1f} s.")
    parts.append(env + "\n")
    if quick:
        parts.append("**Reduced grids (`--quick`)**: a smoke test; ranges and onsets are "
                     "computed on fewer points and are no validation.\n")
    parts.append("## Summary\n")
    parts.append(_summary(outputs))
    parts.append("'Within tolerance' counts the agreements; 'known disagreements' are documented "
                 "in the data file with their likely cause; 'unexpected' would be a regression "
                 "(or an improvement) to look at.\n")
    if doc:
        parts.append("## Tolerances\n")
        parts.append("Each comparison is held to the tolerance of its class (or its own, "
                     "justified in the data file):\n")
        parts.append(_policy())
        parts.append("Kinds: *numerical* = the paper's simulations, *experimental* = its "
                     "measurements, *analytical* = its closed forms (Sec. IV). 'numerical+"
                     "experimental' means the text states the value for both.\n")
    for o in outputs:
        notes = study_notes(o.name)
        parts.append(f'<a id="{o.name}"></a>\n')
        parts.append(f"## {notes.get('title', o.title)}\n")
        if doc and notes.get("description"):
            parts.append(notes["description"] + "\n")
        parts.append(f"![{o.name}]({figure_prefix}{o.name}.png)\n")
        if o.comparisons:  # (a study beyond the paper has its own table: _extra_tables)
            parts.append(comparison_table(o.comparisons))
        if doc and notes.get("discussion"):
            parts.append("**Discussion.** " + notes["discussion"] + "\n")
        if o.comparisons:
            parts.append(_footnotes(o.comparisons))
            if doc:
                parts.append(_quotes(o.comparisons))
        extra = _extra_tables(o)
        if extra:
            parts.append(extra)
    return "\n".join(parts)


def _fmt(x: float, scale: float = 1.0, digits: int = 4) -> str:
    return "-" if not math.isfinite(x) else f"{x * scale:.{digits}g}"


def _extra_tables(o: StudyOutput) -> str:
    """A compact table of the study's own numbers (beyond the paper comparison)."""
    ds = o.dataset
    own = getattr(get_study(o.name), "extra_table", None)
    if own is not None:
        return own(ds)
    if o.name == "table2":
        lines = ["Table 2 both ways (clipped = granwave's contact; literal = the printed Eq. 16):"
                 "\n", "| material | e table | e clipped | e literal | gamma_w table [kg/s] | "
                 "gamma_w clipped | gamma_w literal | gamma_w literal, consistent speed |",
                 "|---|---|---|---|---|---|---|---|"]
        for m in ds.material.values:
            r = ds.sel(material=m)
            lines.append(
                f"| {m} | {_fmt(float(r.restitution_table))} | "
                f"{_fmt(float(r.restitution_model.sel(variant='clipped')))} | "
                f"{_fmt(float(r.restitution_model.sel(variant='literal')))} | "
                f"{_fmt(float(r.wall_damping_table))} | "
                f"{_fmt(float(r.wall_damping_model.sel(variant='clipped')))} | "
                f"{_fmt(float(r.wall_damping_model.sel(variant='literal')))} | "
                f"{_fmt(float(r.wall_damping_consistent.sel(variant='literal')))} |")
        lines.append("")
        for v in ds.variant.values:
            lines.append(f"- {v}: consistent impact speed "
                         f"{float(ds.consistent_speed_m_per_s.sel(variant=v)):.4g} m/s (drop "
                         f"{1e3 * float(ds.consistent_drop_height_m.sel(variant=v)):.3g} mm), "
                         f"rms residual in e {float(ds.consistent_rms.sel(variant=v)):.2g} "
                         f"(at the 1 cm drop: {float(ds.paper_speed_rms.sel(variant=v)):.2g})")
        return "\n".join(lines) + "\n"
    dims = {"fig6": "material", "fig7": "height", "fig8": "upper_height",
            "fig9": "lower_height"}
    if o.name not in dims:
        return ""
    dim = dims[o.name]
    cols = [("psw_tof_s", "PSW TOF [ms]", 1e3), ("psw_ratio", "PSW ratio", 1.0),
            ("ssw_tof_s", "SSW TOF [ms]", 1e3), ("ssw_ratio", "SSW ratio", 1.0)]
    for name, label, scale in (("psw_tof_eq10_s", "Eq. (10) [ms]", 1e3),
                               ("psw_tof_eq12_s", "Eq. (12) [ms]", 1e3),
                               ("ssw_tof_eq14_s", "Eq. (14) [ms]", 1e3)):
        if name in ds:
            cols.append((name, label, scale))
    coord = ds[dim]
    is_len = dim != "material"
    head = f"| {dim.replace('_', ' ')}{' [mm]' if is_len else ''} | " + " | ".join(
        c[1] for c in cols) + " |"
    lines = ["granwave's numbers (numerical, and granwave.analysis.theory for the equations):\n", head,
             "|" + "---|" * (len(cols) + 1)]
    for i, x in enumerate(coord.values):
        key = f"{x * 1e3:.4g}" if is_len else str(x)
        lines.append(f"| {key} | " + " | ".join(
            _fmt(float(ds[n].values[i]), s) for n, _, s in cols) + " |")
    return "\n".join(lines) + "\n"
