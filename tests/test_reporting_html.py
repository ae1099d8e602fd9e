"""Reports an engineer forwards (issue 12, item 5): units, summary, grades, no nan, report()."""

import re

import numpy as np
import pytest

from liftedilc import CausalToeplitz
from liftedilc.certification import certify
from liftedilc.errors import CertificateError, InvalidChoiceError
from liftedilc.reporting import plots, report
from liftedilc.reporting.html import Report, number
from liftedilc.reporting.jobs import proven_text


def _page(r: Report) -> str:
    return re.sub(r"data:image/png;base64,[^\"]*", "", r.to_html())


def test_no_nan_reaches_the_page_and_nanometres_survive():
    r = Report("t")
    r.text("rho = nan; the error is 5 nanometres")
    r.table(["x"], [[float("nan")], ["nan"], [float("inf")]])
    r.preformatted("spectral radius = NaN")
    page = _page(r)
    assert not re.search(r"\bnan\b", page, re.IGNORECASE)
    assert page.count("not computed") == 4 and "nanometres" in page
    assert '<td class="n">inf</td>' in page
    assert number(float("nan"), why="no realization") == "not computed (no realization)"
    assert number(None) == "not computed" and number(2.5, ".2f", unit="m") == "2.50 m"


def test_summary_goes_on_top_and_messages_are_graded():
    r = Report("t")
    r.heading("Section")
    r.message("solver status optimal_inaccurate; bounds recomputed from the taps", "note")
    r.message("the model is wrong", "alarm")
    r.summary("Proven: this. Not proven: that.")
    page = _page(r)
    assert page.index("Proven: this") < page.index("Section")
    assert 'class="grade-note">Note: solver status' in page
    assert 'class="grade-alarm">ALARM: the model' in page
    with pytest.raises(InvalidChoiceError, match="grade"):
        r.message("x", "red")


def test_preformatted_text_wraps_instead_of_scrolling():
    css = Report("t").to_html().split("<style>")[1].split("</style>")[0]
    pre = css[css.index("pre {"):]
    pre = pre[:pre.index("}")]
    assert "white-space: pre-wrap" in pre and "overflow-x" not in pre


def test_axes_carry_units():
    fig = plots.plot_error_norms([1e-3, 5e-4], unit="m")
    assert fig.axes[0].get_ylabel() == "||e_k||_2 [m]"
    fig = plots.plot_bode({"K": [1.0, 0.5]}, units="V/m", dt=1e-3)
    assert fig.axes[0].get_ylabel() == "magnitude [dB re 1 V/m]"
    assert fig.axes[1].get_xlabel() == "frequency [Hz]"
    fig = plots.plot_bode({"K": [1.0], "T_f": [2.0]}, units={"K": "V/m", "T_f": "V/N"})
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["K [dB re 1 V/m]", "T_f [dB re 1 V/N]"]
    assert "unitless" in plots.plot_singular_values(np.array([1.0, 0.5])).axes[0].get_ylabel()


def test_singular_values_near_one_are_readable():
    s = np.array([1.00028, 1.0, 0.9997])
    ax = plots.plot_singular_values(s).axes[0]
    assert ax.get_yscale() == "linear"         # a log axis shows 1.0003 x 10^0 ticks
    assert "max 1.00028" in ax.get_title()
    ax = plots.plot_singular_values(np.array([1.0 + 2e-15, 0.5])).axes[0]
    assert "max 1.000000000000002" in ax.get_title()   # never rounded onto the threshold


def test_error_norms_within_a_few_percent_on_a_linear_axis():
    assert plots.plot_error_norms([1.58e-2, 1.57e-2]).axes[0].get_yscale() == "linear"
    assert plots.plot_error_norms([1.0, 1e-3]).axes[0].get_yscale() == "log"


def test_proven_text_against_the_numbers():
    # ||diag(0.5, 0.25)||_2 = 0.5 exactly: monotonic, proven for this N.
    c = certify(np.diag([0.5, 0.25]))
    text = proven_text(c)
    assert text.startswith("Proven (N = 2): ||T||_2 <= 0.5") and "Not covered" in text
    # A causal Toeplitz map with |t0| = 0.5 < 1 but ||T||_2 >= 2 (taps 0.5, 2): asymptotic.
    T = CausalToeplitz(np.r_[0.5, 2.0, np.zeros(30)])
    assert np.linalg.norm(T.to_dense(), 2) > 1
    c = certify(T)
    assert c.verdict == "asymptotic only"
    assert "converges as the trials go on" in proven_text(c)


def test_python_report_of_a_certificate(tmp_path):
    T = CausalToeplitz(0.5 ** np.arange(1, 9))          # sum |t_k| < 1: monotonic
    cert = certify(T, label="stage, 2 kHz")
    files = report(cert, tmp_path / "r", dt=1e-3)
    assert sorted(p.name for p in files) == ["frequency_response.png", "report.html",
                                             "singular_values.png"]
    page = (tmp_path / "r" / "report.html").read_text()
    assert "<title>stage, 2 kHz: certificate report (monotonic)</title>" in page
    assert "Re-checked by liftedilc verify" in page and "Proven (N = 8)" in page
    assert not re.search(r"\bnan\b", re.sub(r"base64,[^\"]*", "", page), re.IGNORECASE)
    # A forged certificate is refused before anything is written.
    path = cert.save(tmp_path / "c.json")
    path.write_text(path.read_text().replace('"verdict": "monotonic"', '"verdict": "divergent"'))
    with pytest.raises(CertificateError):
        report(path, tmp_path / "forged")
    assert not (tmp_path / "forged").exists()
