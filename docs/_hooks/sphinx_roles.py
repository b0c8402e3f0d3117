"""Griffe extension: granwave's docstrings use Sphinx roles (:func:`simulate`, :class:`~x.Y`).

mkdocstrings renders Markdown, where those would show as literal text; this turns each into an
optional cross-reference of mkdocs-autorefs: a link to the object's API entry where it is
documented, plain code where it is not (never a warning). Relative names are looked up from the
object whose docstring holds them: its own members, its module, its package, then granwave.
"""

from __future__ import annotations

import re

import griffe

_ROLE = re.compile(r":(?:py:)?(?:mod|func|class|data|attr|meth|exc|obj|const):`(?P<tilde>~?)(?P<name>[^`]+)`")


def _markdown_safe(text: str) -> str:
    """Plain-text habits that Markdown misreads: ``>>>`` examples (fenced as pycon) and ``[a][b]``
    (a reference link to Markdown; escaped outside code)."""
    out, block, fenced = [], [], False
    lines = text.split("\n")
    for n, line in enumerate(lines):
        if line.strip() in ("Examples", "Example") and n + 1 < len(lines) and set(lines[n + 1].strip()) == {"-"}:
            fenced = None  # a NumPy Examples section: griffe's parser reads its doctests itself
        if fenced is None:
            out.append(line)
            continue
        if line.lstrip().startswith("```"):
            fenced = not fenced
        if not fenced and (line.startswith(">>>") or (block and line.startswith("..."))):
            block.append(line)
            continue
        if block:
            out += ["```pycon", *block, "```"]
            block = []
        if not fenced:
            parts = line.split("`")
            line = "`".join(p.replace("][", "]\\[") if i % 2 == 0 else p for i, p in enumerate(parts))
        out.append(line)
    if block:
        out += ["```pycon", *block, "```"]
    return "\n".join(out)


class SphinxRoles(griffe.Extension):
    def on_package(self, *, pkg, loader, **kwargs) -> None:
        if pkg.path != "granwave":
            return
        self._walk(pkg, loader)

    def _walk(self, obj, loader, seen=None) -> None:
        seen = set() if seen is None else seen
        if obj.path in seen:
            return
        seen.add(obj.path)
        if obj.docstring is not None:
            text = _ROLE.sub(lambda m: self._ref(m, obj, loader), obj.docstring.value)
            obj.docstring.value = _markdown_safe(text)
        for member in list(obj.members.values()):
            if member.is_alias:
                continue
            self._walk(member, loader, seen)

    def _resolve(self, name: str, obj, loader) -> str | None:
        name = name.strip().rstrip("()")
        scopes = []
        if name.startswith("."):
            package = obj.module.path if obj.module.is_package else obj.module.path.rpartition(".")[0]
            stripped = name.lstrip(".")
            up = len(name) - len(stripped) - 1
            for _ in range(up):
                package = package.rpartition(".")[0]
            candidates = [f"{package}.{stripped}"]
        else:
            cur = obj
            while cur is not None:
                scopes.append(cur.path)
                cur = cur.parent
            candidates = [name] + [f"{s}.{name}" for s in scopes] + [f"granwave.{name}"]
        for c in candidates:
            try:
                target = loader.modules_collection[c]
            except (KeyError, ValueError, AttributeError):
                continue
            try:
                return target.final_target.path if target.is_alias else target.path
            except Exception:
                return c
        return None

    def _ref(self, m: re.Match, obj, loader) -> str:
        name = m["name"]
        shown = name.rpartition(".")[2] if m["tilde"] else name
        target = self._resolve(name, obj, loader)
        if target is None:
            return f"`{shown}`"
        return f'<autoref identifier="{target}" optional><code>{shown}</code></autoref>'
