"""Self-contained HTML reports: text, tables and figures embedded as base64 PNG.

A :class:`Report` collects blocks in order and writes, through
:class:`~liftedilc.outputs.OutputFolder` (the folder appears complete or not at all, no
silent overwrite), ``report.html`` plus every figure as a PNG file and any extra files
(e.g. ``certificate.json``).

A report is meant to be forwarded: a summary paragraph on top (:meth:`Report.summary`),
messages graded from a note to an alarm (:meth:`Report.message`), preformatted text that
wraps instead of being cut, and no ``nan`` anywhere -- a number that was not computed says
so (:func:`number`).
"""

from __future__ import annotations

import base64
import html
import io
import math
import os
import re
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from liftedilc.errors import InvalidChoiceError
from liftedilc.outputs import OutputFolder

_CSS = """
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 2em auto; color: #222;
       line-height: 1.45; padding: 0 1em; }
h1 { border-bottom: 2px solid #345; } h2 { border-bottom: 1px solid #aaa; margin-top: 2em; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.92em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: left; }
th { background: #eef; } td.n { text-align: right; }
th, td { overflow-wrap: break-word; hyphens: manual; }
pre { background: #f6f6f6; padding: 0.7em; font-size: 0.88em;
      white-space: pre-wrap; overflow-wrap: break-word; }
figure { margin: 1em 0; } figcaption { font-size: 0.9em; color: #444; }
img { max-width: 100%; border: 1px solid #ddd; }
.verdict-ok { color: #161; font-weight: bold; } .verdict-bad { color: #a11; font-weight: bold; }
.note { color: #555; font-size: 0.9em; }
.grade-ok { color: #161; } .grade-note { color: #345; }
.grade-ok, .grade-note, .grade-warning, .grade-alarm { padding: 0.35em 0.7em;
      border-left: 4px solid; background: #fafafa; }
.grade-warning { color: #7a4b00; border-color: #d89b00; background: #fff8e6; }
.grade-alarm { color: #a11; border-color: #a11; background: #fdeeee; font-weight: bold; }
.summary { border: 1px solid #9ab; background: #f3f7fa; padding: 0.6em 1em; }
"""

#: Message grades of :meth:`Report.message`, from informative to alarming.
GRADES = ("ok", "note", "warning", "alarm")
_GRADE_LABEL = {"ok": "", "note": "Note: ", "warning": "Warning: ", "alarm": "ALARM: "}

# A lone nan (as Python, numpy or printf spell it), not the start of "nanometre".
_NAN = re.compile(r"(?<![\w.])[-+]?nan(?![\w])", re.IGNORECASE)


def not_computed(text: str) -> str:
    """``text`` with every lone ``nan`` replaced by ``not computed``.

    Parameters
    ----------
    text : str
        Any text (a number, a message, a table cell).

    Returns
    -------
    str
        ``text`` with ``nan``, ``NaN``, ``-nan`` standing alone replaced; words that start
        with ``nan`` are kept.

    Examples
    --------
    >>> from liftedilc.reporting.html import not_computed
    >>> not_computed("rho = nan, 5 nanometres")
    'rho = not computed, 5 nanometres'
    """
    return _NAN.sub("not computed", text)


def rounded(x: float, digits: int = 6) -> str:
    """``x`` to ``digits`` significant digits, more when fewer would cross 1.

    A bound of 0.9999996 printed as ``1`` (or 1.0000004 as ``1``) would state the opposite
    of what it proves: digits are added until the printed number is on the same side of 1
    as ``x`` (at most 17, the exact float).

    Parameters
    ----------
    x : float
        The number (finite; a NaN prints as ``nan``, see :func:`number`).
    digits : int
        Significant digits at least.

    Returns
    -------
    str
        The shortest ``%g`` text with at least ``digits`` digits on the same side of 1.

    Raises
    ------
    TypeError, ValueError
        If ``x`` is not convertible to float.

    Examples
    --------
    >>> from liftedilc.reporting.html import rounded
    >>> rounded(0.9999996), rounded(1.0000004), rounded(0.123456789), rounded(1.0)
    ('0.9999996', '1.0000004', '0.123457', '1')
    """
    x = float(x)
    for d in range(digits, 18):
        text = f"{x:.{d}g}"
        y = float(text)
        if (y < 1) == (x < 1) and (y > 1) == (x > 1):
            return text
    return repr(x)


def number(value, spec: str = ".6g", *, why: str = "", unit: str = "") -> str:
    """``value`` formatted with ``spec``, or ``not computed (why)`` when it is NaN or None.

    Infinity is a value (no finite bound), written ``inf``; ``unit`` follows the number.
    A significant-digits ``spec`` (``".6g"``) never rounds onto the other side of 1
    (:func:`rounded`).

    Parameters
    ----------
    value : float, int, None or object
        The number; something that is not a number is returned as ``str(value)``.
    spec : str
        A format specification (``".6g"``, ``".3e"``).
    why : str
        Why a missing value was not computed (shown in parentheses).
    unit : str
        Unit appended after a space (e.g. ``"m"``, ``"s"``).

    Returns
    -------
    str
        The formatted number, or ``not computed`` [``(why)``].

    Raises
    ------
    ValueError
        If ``spec`` is not a valid format for a float.

    Examples
    --------
    >>> from liftedilc.reporting.html import number
    >>> number(0.000123456, ".3g", unit="m"), number(float("nan"), why="no realization")
    ('0.000123 m', 'not computed (no realization)')
    """
    if value is None or (isinstance(value, float | int) and math.isnan(value)):
        return "not computed" + (f" ({why})" if why else "")
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    if math.isnan(v):
        return "not computed" + (f" ({why})" if why else "")
    text = f"{v:{spec}}"
    if math.isfinite(v) and spec.endswith("g") and spec[1:-1].isdigit():
        # A significant-digits format never rounds a number onto the other side of 1.
        text = rounded(v, int(spec[1:-1]))
    return text + (f" {unit}" if unit else "")


_NUMERIC = re.compile(r"^\s*(<=|>=|<|>)?\s*[-+]?(\d|\.\d|inf)")


def _td(text: str) -> str:
    """A cell: numbers right-aligned (digits line up), text left-aligned (reads)."""
    cls = ' class="n"' if _NUMERIC.match(text) else ""
    return f"<td{cls}>{html.escape(text)}</td>"


def _cell(c: object) -> str:
    if isinstance(c, float) and not math.isfinite(c):
        return number(c) if math.isnan(c) else str(c)
    if isinstance(c, float | np.floating) and not isinstance(c, bool):
        # Tables show 6 significant digits (the JSON files keep every digit).
        return rounded(float(c))
    return not_computed(str(c))



@dataclass
class Report:
    """An HTML report built from blocks in order.

    Add blocks with :meth:`heading`, :meth:`text`, :meth:`summary`, :meth:`message`,
    :meth:`preformatted`, :meth:`table`, :meth:`figure`; render with :meth:`to_html` or
    write the folder with :meth:`write` (which raises
    :class:`~liftedilc.errors.OutputExistsError` rather than overwrite).

    Parameters
    ----------
    title : str
        The page title and top heading.

    Raises
    ------
    InvalidChoiceError
        From :meth:`message` for a grade not in :data:`GRADES`.

    Examples
    --------
    >>> from liftedilc.reporting.html import Report
    >>> r = Report("demo")
    >>> r.heading("Numbers")
    >>> r.table(["k", "|e_k|"], [[1, "1.0e-3"], [2, "5.0e-4"]])
    >>> "<table>" in r.to_html()
    True
    >>> import tempfile
    >>> [p.name for p in r.write(tempfile.mkdtemp())]
    ['report.html']
    """

    title: str
    _blocks: list[str] = field(default_factory=list)
    _figures: dict[str, bytes] = field(default_factory=dict)
    _summary: list[str] = field(default_factory=list)

    def heading(self, text: str) -> None:
        """A section heading."""
        self._blocks.append(f"<h2>{html.escape(not_computed(text))}</h2>")

    def text(self, text: str, *, css_class: str | None = None) -> None:
        """Paragraphs (split at blank lines), HTML-escaped; ``css_class`` e.g. ``"note"``."""
        cls = f' class="{css_class}"' if css_class else ""
        for para in text.strip().split("\n\n"):
            self._blocks.append(f"<p{cls}>{html.escape(not_computed(para))}</p>")

    def message(self, text: str, grade: str = "note") -> None:
        """A graded message: ``"ok"``, ``"note"`` (checked, nothing to do), ``"warning"``
        (read it before relying on the result) or ``"alarm"`` (the result is not usable).

        Raises
        ------
        InvalidChoiceError
            For a grade not in :data:`GRADES`.
        """
        if grade not in GRADES:
            raise InvalidChoiceError(f"grade must be one of {GRADES}, got {grade!r}")
        self._blocks.append(f'<p class="grade-{grade}">'
                            f"{html.escape(_GRADE_LABEL[grade] + not_computed(text))}</p>")

    def summary(self, text: str) -> None:
        """A summary paragraph shown on top, under the title (in the order given)."""
        self._summary.append(f"<p>{html.escape(not_computed(text))}</p>")

    def preformatted(self, text: str) -> None:
        """Text shown as is (monospace, long lines wrapped), HTML-escaped."""
        self._blocks.append(f"<pre>{html.escape(not_computed(text))}</pre>")

    def table(self, header: list[str], rows: list[list[object]]) -> None:
        """A table; every cell is converted with ``str`` and HTML-escaped (NaN: "not
        computed")."""
        head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
        body = "".join(
            "<tr>" + "".join(_td(_cell(c)) for c in row) + "</tr>"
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
        cap = (f"<figcaption>{html.escape(not_computed(caption))}</figcaption>" if caption
               else "")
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
            f"<title>{html.escape(not_computed(self.title))}</title><style>{_CSS}</style>"
            f"</head><body><h1>{html.escape(not_computed(self.title))}</h1>"
            f"<p class='note'>liftedilc {__version__}, generated {stamp}.</p>"
            + (f"<div class='summary'>{''.join(self._summary)}</div>" if self._summary else "")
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


__all__ = ["Report", "GRADES", "number", "rounded", "not_computed"]
