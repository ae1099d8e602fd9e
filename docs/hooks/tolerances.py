"""mkdocs hook: the table of named tolerances and limits, generated from the code.

Every module of liftedilc documents its tolerances as module constants preceded by ``#:``
comments. The page ``tolerances.md`` contains the marker ``<!-- tolerances-table -->``;
this hook replaces it with a table of every numeric constant that has such a comment, with
its value read from the imported module, so the page cannot drift from the code.
"""

from __future__ import annotations

import importlib
import numbers
import re
from pathlib import Path

MARKER = "<!-- tolerances-table -->"
PACKAGE = Path(__file__).resolve().parents[2] / "liftedilc"
_CONST = re.compile(r"^([A-Z][A-Z0-9_]+)\s*(?::[^=]+)?=")


def _plain(text: str) -> str:
    """reST roles and literals -> markdown code spans; escape table pipes."""
    text = re.sub(r":\w+:`~?([\w.]+)`", lambda m: f"`{m.group(1).split('.')[-1]}`", text)
    text = text.replace("``", "`")
    # Pipes inside code spans are kept (the table extension ignores them there); outside
    # they would split the cell.
    parts = text.split("`")
    return "`".join(p if i % 2 else p.replace("|", "\\|") for i, p in enumerate(parts))


def _rows():
    # Every module of every subpackage (operators, certification, synthesis, ...); private
    # modules and package __init__ files re-export, they define nothing new.
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("")
        if any(part.startswith("_") for part in rel.parts):
            continue
        dotted = ".".join(rel.parts)
        lines = path.read_text(encoding="utf-8").splitlines()
        module = None
        for i, line in enumerate(lines):
            m = _CONST.match(line)
            if not m:
                continue
            comment = []
            j = i - 1
            while j >= 0 and lines[j].startswith("#:"):
                comment.insert(0, lines[j][2:].strip())
                j -= 1
            if not comment:
                continue
            if module is None:
                module = importlib.import_module(f"liftedilc.{dotted}")
            value = getattr(module, m.group(1), None)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                continue
            yield dotted, m.group(1), value, _plain(" ".join(comment))


def table() -> str:
    out = ["| constant | module | value | meaning |", "|---|---|---|---|"]
    for module, name, value, meaning in _rows():
        out.append(f"| `{name}` | `liftedilc.{module}` | `{value!r}` | {meaning} |")
    return "\n".join(out)


def on_page_markdown(markdown: str, page, config, files) -> str:
    if MARKER in markdown:
        return markdown.replace(MARKER, table())
    return markdown
