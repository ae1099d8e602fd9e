"""Self-contained HTML reports: text, tables and figures embedded as base64 PNG.

A :class:`Report` collects blocks in order and writes, through
:class:`~liftedilc.outputs.OutputFolder` (atomic, no silent overwrite), ``report.html``
plus every figure as a PNG file and any extra files (e.g. ``certificate.json``).
"""

from __future__ import annotations

import base64
import html
import io
import os
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from liftedilc.outputs import OutputFolder

_CSS = """
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 2em auto; color: #222;
       line-height: 1.45; padding: 0 1em; }
h1 { border-bottom: 2px solid #345; } h2 { border-bottom: 1px solid #aaa; margin-top: 2em; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.92em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: right; }
th { background: #eef; } td:first-child, th:first-child { text-align: left; }
pre { background: #f6f6f6; padding: 0.7em; overflow-x: auto; font-size: 0.88em; }
figure { margin: 1em 0; } figcaption { font-size: 0.9em; color: #444; }
img { max-width: 100%; border: 1px solid #ddd; }
.verdict-ok { color: #161; font-weight: bold; } .verdict-bad { color: #a11; font-weight: bold; }
.note { color: #555; font-size: 0.9em; }
"""


@dataclass
class Report:
    """An HTML report built from blocks in order.

    Examples
    --------
    >>> from liftedilc.reporting.html import Report
    >>> r = Report("demo")
    >>> r.heading("Numbers")
    >>> r.table(["k", "|e_k|"], [[1, "1.0e-3"], [2, "5.0e-4"]])
    >>> "<table>" in r.to_html()
    True
    """

    title: str
    _blocks: list[str] = field(default_factory=list)
    _figures: dict[str, bytes] = field(default_factory=dict)

    def heading(self, text: str) -> None:
        """A section heading."""
        self._blocks.append(f"<h2>{html.escape(text)}</h2>")

    def text(self, text: str, *, css_class: str | None = None) -> None:
        """Paragraphs (split at blank lines), HTML-escaped; ``css_class`` e.g. ``"note"``."""
        cls = f' class="{css_class}"' if css_class else ""
        for para in text.strip().split("\n\n"):
            self._blocks.append(f"<p{cls}>{html.escape(para)}</p>")

    def preformatted(self, text: str) -> None:
        """Text shown as is (monospace), HTML-escaped."""
        self._blocks.append(f"<pre>{html.escape(text)}</pre>")

    def table(self, header: list[str], rows: list[list[object]]) -> None:
        """A table; every cell is converted with ``str`` and HTML-escaped."""
        head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
        body = "".join(
            "<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>"
            for row in rows)
        self._blocks.append(f"<table><tr>{head}</tr>{body}</table>")

    def figure(self, name: str, fig, caption: str = "") -> None:
        """Embed a matplotlib figure (also written as ``name``.png); the figure is closed."""
        import matplotlib.pyplot as plt

        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
        plt.close(fig)
        png = buf.getvalue()
        fname = f"{name}.png"
        self._figures[fname] = png
        b64 = base64.b64encode(png).decode("ascii")
        cap = f"<figcaption>{html.escape(caption)}</figcaption>" if caption else ""
        self._blocks.append(
            f'<figure><img alt="{html.escape(name)}" src="data:image/png;base64,{b64}"/>'
            f"{cap}</figure>")

    @property
    def figure_files(self) -> dict[str, bytes]:
        """PNG bytes of every figure by file name (a copy)."""
        return dict(self._figures)

    def to_html(self) -> str:
        """The self-contained page (figures embedded as base64 PNG)."""
        from liftedilc._version import __version__

        stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
        return (
            "<!DOCTYPE html><html><head><meta charset='utf-8'>"
            f"<title>{html.escape(self.title)}</title><style>{_CSS}</style></head><body>"
            f"<h1>{html.escape(self.title)}</h1>"
            f"<p class='note'>liftedilc {__version__}, generated {stamp}.</p>"
            + "\n".join(self._blocks) + "</body></html>")

    def write(self, folder: str | os.PathLike, *, force: bool = False,
              extra_files: dict[str, bytes | str] | None = None) -> list[Path]:
        """Write ``report.html``, the PNG figures and ``extra_files`` into ``folder``."""
        out = OutputFolder(folder, force=force)
        for name, data in (extra_files or {}).items():
            out.add(name, data)
        for name, data in self._figures.items():
            out.add(name, data)
        out.add("report.html", self.to_html())
        return out.write()
