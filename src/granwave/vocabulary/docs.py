"""The docs' tables of the vocabulary, generated (Markdown).

A page holds a generated table between ``<!-- vocabulary:NAME -->`` and ``<!-- /vocabulary -->``;
the docs hook (``docs/_hooks/granwave_docs.py``) fills those blocks at every build with
:func:`update`, so the docs cannot drift from the code and a new quantity touches no page (the
committed blocks stay empty, as the command-line reference is not committed either;
``python -m granwave.vocabulary.docs PAGE.md`` prints a page filled in). Names: ``paths`` (the
sweep and fit paths), ``aliases`` (the older spellings), ``run-keys`` (the run-file keys and
command-line flags), ``feature-aliases``.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from granwave.vocabulary.table import FEATURE_ALIASES, LAYER_FIELDS, aliases, quantities

_BLOCK = re.compile(r"(<!-- vocabulary:(?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- /vocabulary -->)",
                    re.S)


def _unit(unit: str) -> str:
    return unit if unit not in ("", "1") else ""


def _rows(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _paths() -> str:
    rows = []
    for q in (*quantities(), *LAYER_FIELDS.values()):
        if q.setter is None and "[i]" not in q.path:
            continue
        if "." not in q.path:  # (wall, rod, layers: structural options, listed with the keys)
            continue
        key = f"`{q.key}`" if q.key and q.key != q.path else ""
        rows.append([f"`{q.path}`", q.label, _unit(q.unit), q.range_text, key])
    return _rows(["path", "sets", "unit", "range", "run-file key (alias)"], rows)


def _aliases() -> str:
    rows = [[f"`{old}`", f"`{new}`"] for old, new in aliases().items()]
    return _rows(["older spelling (run-file key)", "path"], rows)


def _run_keys() -> str:
    rows = []
    for q in quantities():
        if not q.key:
            continue
        d = list(q.default) if isinstance(q.default, tuple) else q.default
        default = "" if d is None or d == [] else f"`{d!r}`"
        path = f"`{q.path}`" if q.path != q.key else ""
        rows.append([f"`{q.key}`", f"`{q.flag}`", path, _unit(q.unit), default, q.help])
    return _rows(["run-file key", "flag", "path", "unit", "default", "meaning"], rows)


def _feature_aliases() -> str:
    return _rows(["older feature name", "metric name"],
                 [[f"`{old}`", f"`{new}`"] for old, new in FEATURE_ALIASES.items()])


TABLES = {"paths": _paths, "aliases": _aliases, "run-keys": _run_keys,
          "feature-aliases": _feature_aliases}


def table(name: str) -> str:
    """The Markdown table called ``name`` (one of :data:`TABLES`)."""
    return TABLES[name]()


def blocks(text: str) -> list[tuple[str, str]]:
    """The (name, body) of every generated block of a page."""
    return [(m["name"], m["body"]) for m in _BLOCK.finditer(text)]


def update(text: str) -> str:
    """``text`` with every generated block rewritten from the table."""
    return _BLOCK.sub(lambda m: m.group(1) + table(m["name"]) + m.group(4), text)


def main(paths: list[str]) -> None:
    """Print the given pages with their generated blocks filled in."""
    for p in map(Path, paths):
        print(update(p.read_text("utf-8")), end="")


if __name__ == "__main__":
    main(sys.argv[1:])

__all__ = ["TABLES", "blocks", "main", "table", "update"]
