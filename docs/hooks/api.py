"""mkdocs hook: the API reference lists every public module of the package, generated.

``api.md`` contains the marker ``<!-- api-modules -->``; this hook replaces it with one
mkdocstrings directive per public module (no leading underscore in any part of its dotted
name; package ``__init__`` files only re-export), in the order of the data walk
(``docs/architecture.md``), so a new module cannot be missing from the reference.
"""

from __future__ import annotations

from pathlib import Path

MARKER = "<!-- api-modules -->"
PACKAGE = Path(__file__).resolve().parents[2] / "liftedilc"

#: Top-level units in the order of the data walk; a unit not listed comes last.
ORDER = ("operators", "lifting", "laws", "uncertainty", "loops", "observers", "trialmap",
         "simulate", "noise", "noreset", "certification", "robust", "synthesis", "reporting",
         "scenario", "apps", "outputs", "jsonio", "errors", "cli")


def modules() -> list[str]:
    """Dotted names of the public modules, in data-walk order."""
    found = []
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE).with_suffix("")
        if path.name == "__init__.py" or any(p.startswith("_") for p in rel.parts):
            continue
        found.append(rel.parts)

    def key(parts):
        unit = parts[0]
        return (ORDER.index(unit) if unit in ORDER else len(ORDER), parts)
    return [".".join(("liftedilc", *parts)) for parts in sorted(found, key=key)]


def on_page_markdown(markdown: str, page, config, files) -> str:
    if MARKER in markdown:
        return markdown.replace(MARKER, "\n\n".join(f"::: {m}" for m in modules()))
    return markdown
