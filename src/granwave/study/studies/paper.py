"""The paper's published numbers (``paper_values.toml``) and their comparison with granwave.

Every entry of the data file is a :class:`PaperValue`: a number (or range, bound, or yes/no claim)
stated in the paper's text or captions, tagged numerical / experimental / analytical, with its
source, the study metric it is compared with and the tolerance we hold ourselves to.
:func:`compare` evaluates one study's metrics against all entries of that study.

Kinds of reference
------------------
* ``value`` with ``bound = "equal"`` (default): ``|granwave - value| <= tol``.
* ``value`` with ``bound = "upper"``: a "less than" statement, ``granwave <= value + tol``.
* ``range = [lo, hi]``: every granwave value of the set (a ``[min, max]`` metric) lies in
  ``[lo - tol_lo, hi + tol_hi]``.
* ``expected = true/false``: a qualitative claim; granwave's yes/no must match.

``tol`` is ``abs_tol`` (SI) if given, else ``rel_tol`` times the reference, both taken from the
entry or from its named ``tolerance`` class.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Any

#: display unit -> factor from SI
UNITS: dict[str, float] = {
    "ms": 1e3, "us": 1e6, "um": 1e6, "mm": 1e3, "m": 1.0, "s": 1.0, "GPa": 1e-9, "Pa": 1.0,
    "kg/s": 1.0, "m/s": 1.0, "1": 1.0, "%": 100.0, "": 1.0,
}
KINDS = ("numerical", "experimental", "analytical")


@dataclass(frozen=True)
class PaperValue:
    """One published number of the paper and how granwave is held to it."""

    id: str
    study: str
    metric: str
    quantity: str
    kind: str
    source: str
    quote: str
    unit: str
    value: float | None = None
    range: tuple[float, float] | None = None
    expected: bool | None = None
    bound: str = "equal"
    rel_tol: float | None = None
    abs_tol: float | None = None
    tolerance_reason: str = ""
    known_disagreement: str | None = None
    note: str | None = None

    @property
    def scale(self) -> float:
        return UNITS[self.unit]

    @property
    def shown_unit(self) -> str:
        """The unit as printed after a number ("" for dimensionless)."""
        return "" if self.unit == "1" else self.unit

    def tolerance_for(self, ref: float) -> float:
        """Absolute tolerance [SI] around the reference number ``ref``."""
        if self.abs_tol is not None:
            return float(self.abs_tol)
        return float(self.rel_tol or 0.0) * abs(ref)

    def paper_text(self) -> str:
        """The reference as the report prints it."""
        if self.expected is not None:
            return "yes" if self.expected else "no"
        if self.range is not None:
            lo, hi = self.range
            return f"{_fmt(lo * self.scale)} - {_fmt(hi * self.scale)} {self.shown_unit}".rstrip()
        prefix = "< " if self.bound == "upper" else ""
        return f"{prefix}{_fmt(self.value * self.scale)} {self.shown_unit}".rstrip()

    def tolerance_text(self) -> str:
        if self.expected is not None:
            return "same claim"
        if self.abs_tol == 0:
            return "exact"
        if self.abs_tol is not None:
            unit = "pp" if self.unit == "%" else self.shown_unit
            return f"+/- {_fmt(self.abs_tol * self.scale)} {unit}".rstrip()
        return f"+/- {_fmt(100 * (self.rel_tol or 0.0))} %"


@dataclass(frozen=True)
class Comparison:
    """A :class:`PaperValue` against granwave's number."""

    ref: PaperValue
    granwave: Any
    within: bool
    difference: str

    @property
    def status(self) -> str:
        if self.granwave is None:
            return "not computed"
        known = self.ref.known_disagreement is not None
        if self.within and not known:
            return "yes"
        if not self.within and known:
            return "no (known)"
        if self.within:
            return "yes (listed as a disagreement)"
        return "NO (unexpected)"

    @property
    def as_documented(self) -> bool:
        """True when the outcome is the documented one: agreement, or a known disagreement."""
        if self.granwave is None:
            return False
        return self.within != (self.ref.known_disagreement is not None)

    def granwave_text(self) -> str:
        g, s, u = self.granwave, self.ref.scale, self.ref.shown_unit
        if g is None:
            return "not computed"
        if isinstance(g, bool):
            return "yes" if g else "no"
        if isinstance(g, (list, tuple)):
            lo, hi = g
            if not (_ok(lo) and _ok(hi)):
                return "absent"
            return f"{_fmt(lo * s)} - {_fmt(hi * s)} {u}".rstrip()
        if not _ok(g):
            return "absent"
        return f"{_fmt(g * s)} {u}".rstrip()


def _ok(x) -> bool:
    return x is not None and not isinstance(x, bool) and math.isfinite(float(x))


def _fmt(x: float) -> str:
    if x == 0:
        return "0"
    ax = abs(x)
    if ax >= 1e4 or ax < 1e-3:
        return f"{x:.3e}"
    return f"{x:.4g}"


def _parse(text: str) -> tuple[dict, list[PaperValue], dict]:
    data = tomllib.loads(text)
    classes = data.get("tolerance", {})
    values = []
    seen = set()
    for row in data.get("value", []):
        row = dict(row)
        rid = row.get("id", "?")
        if rid in seen:
            raise ValueError(f"paper_values.toml: duplicate id {rid!r}")
        seen.add(rid)
        cls = row.pop("tolerance", None)
        if cls is not None:
            if cls not in classes:
                raise ValueError(f"paper_values.toml: {rid}: unknown tolerance class {cls!r}")
            c = classes[cls]
            row.setdefault("rel_tol", c.get("rel"))
            row.setdefault("abs_tol", c.get("abs"))
            row.setdefault("tolerance_reason", c.get("reason", ""))
        if "range" in row:
            row["range"] = tuple(float(x) for x in row["range"])
        kinds = [k.strip() for k in row.get("kind", "").split("+")]
        if not kinds or any(k not in KINDS for k in kinds):
            raise ValueError(f"paper_values.toml: {rid}: kind must be one of {KINDS} "
                             f"(or joined by '+'), got {row.get('kind')!r}")
        refs = [k for k in ("value", "range", "expected") if k in row]
        if len(refs) != 1:
            raise ValueError(f"paper_values.toml: {rid}: give exactly one of value, range, "
                             f"expected (got {refs})")
        if "expected" not in row and row.get("rel_tol") is None and row.get("abs_tol") is None:
            raise ValueError(f"paper_values.toml: {rid}: no tolerance")
        if row.get("unit", "") not in UNITS:
            raise ValueError(f"paper_values.toml: {rid}: unknown unit {row.get('unit')!r}")
        try:
            values.append(PaperValue(**row))
        except TypeError as exc:
            raise ValueError(f"paper_values.toml: {rid}: {exc}") from None
    return data.get("studies", {}), values, classes


@lru_cache(maxsize=1)
def _load() -> tuple[dict, tuple[PaperValue, ...], dict]:
    text = resources.files("granwave.study.studies").joinpath("paper_values.toml").read_text("utf-8")
    studies, values, classes = _parse(text)
    return studies, tuple(values), classes


def paper_values(study: str | None = None) -> list[PaperValue]:
    """The entries of ``paper_values.toml`` (of one study, or all), in file order."""
    return [v for v in _load()[1] if study is None or v.study == study]


def paper_value(value_id: str) -> PaperValue:
    """One entry by id."""
    for v in _load()[1]:
        if v.id == value_id:
            return v
    raise KeyError(f"no paper value {value_id!r}")


def study_notes(study: str) -> dict:
    """The ``[studies.<name>]`` table of the data file: title, description, discussion."""
    return dict(_load()[0].get(study, {}))


def tolerance_classes() -> dict:
    """The named tolerance classes of the data file, with their justification."""
    return dict(_load()[2])


def evaluate(ref: PaperValue, g: Any) -> Comparison:
    """Compare granwave's ``g`` (number, [min, max], bool or None) with one reference."""
    if ref.expected is not None:
        if g is None:
            return Comparison(ref, g, False, "not computed")
        return Comparison(ref, bool(g), bool(g) == ref.expected, "")
    if g is None:
        return Comparison(ref, g, False, "not computed")
    s = ref.scale
    u = "pp" if ref.unit == "%" else ref.shown_unit  # differences of percentages: points
    if isinstance(g, (list, tuple)):
        lo_g, hi_g = (float(x) for x in g)
    else:
        lo_g = hi_g = float(g)
    if not (math.isfinite(lo_g) and math.isfinite(hi_g)):
        return Comparison(ref, g, False, "absent in granwave")
    def delta(x: float, ref_x: float) -> str:
        sign = "+" if x >= ref_x else ""
        rel = f" ({100 * (x / ref_x - 1):+.1f} %)" if ref_x != 0 else ""
        return f"{sign}{_fmt((x - ref_x) * s)} {u}".rstrip() + rel

    if ref.range is not None:
        lo, hi = ref.range
        lo_ok = lo_g >= lo - ref.tolerance_for(lo)
        hi_ok = hi_g <= hi + ref.tolerance_for(hi)
        parts = []
        if lo_g < lo:
            parts.append(f"{delta(lo_g, lo)} below")
        if hi_g > hi:
            parts.append(f"{delta(hi_g, hi)} above")
        return Comparison(ref, g, lo_ok and hi_ok, "; ".join(parts) or "inside the range")
    v = float(ref.value)
    diff = delta(hi_g, v)
    if ref.bound == "upper":
        return Comparison(ref, g, hi_g <= v + ref.tolerance_for(v),
                          diff if hi_g > v else "below the bound")
    if lo_g != hi_g:
        raise ValueError(f"{ref.id}: a single value cannot be compared with a range metric")
    return Comparison(ref, g, abs(hi_g - v) <= ref.tolerance_for(v), diff)


def compare(study: str, metrics: dict, *, strict: bool = True) -> list[Comparison]:
    """All comparisons of one study: its ``metrics(ds)`` against its paper values.

    Parameters
    ----------
    study : str
        Study name (``"fig3"``, ..., ``"table2"``).
    metrics : dict
        The study's ``metrics(ds)``.
    strict : bool
        If True, an entry naming a metric the study did not compute is an error (a typo in the
        data file); if False (a reduced grid), it is reported as "not computed".

    Raises
    ------
    KeyError
        With ``strict``, for a metric the study does not compute.
    """
    out = []
    for ref in paper_values(study):
        if ref.metric not in metrics:
            if strict:
                raise KeyError(f"paper value {ref.id}: study {study} has no metric "
                               f"{ref.metric!r}")
            out.append(Comparison(ref, None, False, "not computed (reduced grid)"))
            continue
        out.append(evaluate(ref, metrics[ref.metric]))
    return out
