"""MkDocs hook: render the pages' TeX to MathML at build time (no network, no JavaScript).

``pymdownx.arithmatex`` (generic mode) wraps inline math as
``<span class="arithmatex">\\(...\\)</span>`` and display math as
``<div class="arithmatex">\\[...\\]</div>``; this hook replaces each with MathML from
``latex2mathml``, which browsers render natively (MathML Core). A formula that cannot be
converted fails the build with its page and source, so no raw TeX reaches a reader.
"""

from __future__ import annotations

import html
import re

from latex2mathml.converter import convert

_MATH = re.compile(
    r'<(span|div) class="arithmatex">\s*(\\\(|\\\[)(.*?)(\\\)|\\\])\s*</\1>', re.S)

# latex2mathml does not know these; each is rewritten to an equivalent it knows.
_REWRITES = (
    (re.compile(r"\\operatorname\{([^}]*)\}"), r"\\mathrm{\1}"),
    (re.compile(r"\\texttt\{([^}]*)\}"), r"\\mathtt{\1}"),
    (re.compile(r"\\boxed\{"), r"{"),
    (re.compile(r"\\xrightarrow\{([^}]*)\}"), r"\\overset{\1}{\\rightarrow}"),
    (re.compile(r"\\pmod\{([^}]*)\}"), r"\\;(\\mathrm{mod}\\ \1)"),
)


def tex_to_mathml(tex: str, *, display: bool) -> str:
    """MathML of one formula (``display`` for a block)."""
    tex = html.unescape(tex)
    for pattern, repl in _REWRITES:
        tex = pattern.sub(repl, tex)
    return convert(tex, display="block" if display else "inline")


def on_page_content(content: str, page, **kwargs) -> str:
    def render(m: re.Match) -> str:
        try:
            return tex_to_mathml(m.group(3), display=m.group(2) == "\\[")
        except Exception as exc:  # noqa: BLE001 - any converter failure is a build error
            raise ValueError(f"{page.file.src_path}: cannot render math {m.group(3)!r}: "
                             f"{exc}") from exc
    return _MATH.sub(render, content)


_VERBATIM = re.compile(r"(<(code|pre|script|style)\b.*?</\2>)", re.S)
_INLINE = re.compile(r"\\\((.+?)\\\)", re.S)


def on_post_page(output: str, page, **kwargs) -> str:
    """Headings' math copied into the navigation and table of contents (as plain text)."""
    # split() with two groups gives [text, verbatim, tag, text, verbatim, tag, ..., text].
    parts = _VERBATIM.split(output)
    out = []
    for k in range(0, len(parts), 3):
        out.append(_INLINE.sub(lambda m: tex_to_mathml(m.group(1), display=False), parts[k]))
        if k + 1 < len(parts):
            out.append(parts[k + 1])
    return "".join(out)
