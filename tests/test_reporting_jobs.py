"""The generic job pieces: progress, refusing outputs, certificate files and figures."""

import io
import json

import numpy as np
import pytest

from liftedilc import CausalToeplitz
from liftedilc.certification import certify
from liftedilc.errors import OutputExistsError
from liftedilc.reporting.html import Report
from liftedilc.reporting.jobs import (
    Progress,
    add_certificate_figures,
    certificate_files,
    refuse_existing,
    report_from_certificate,
)


def test_progress_prints_unless_quiet():
    buf = io.StringIO()
    Progress(stream=buf)("step one")
    Progress(quiet=True, stream=buf)("hidden")
    assert "step one" in buf.getvalue() and "hidden" not in buf.getvalue()


def test_refuse_existing_names_the_clash_and_writes_nothing(tmp_path):
    refuse_existing(tmp_path, ["a.json"], force=False)    # nothing there: no error
    (tmp_path / "a.json").write_text("{}")
    with pytest.raises(OutputExistsError, match="a.json; nothing was written"):
        refuse_existing(tmp_path, ["a.json", "b.html"], force=False)
    refuse_existing(tmp_path, ["a.json"], force=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]


def test_certificate_files_write_a_shared_certificate_once():
    T = CausalToeplitz(0.5 ** np.arange(1, 9))
    shared, other = certify(T, label="shared"), certify(2.0 * np.eye(8), label="other")
    files = certificate_files({"classical": shared, "composite": shared, "third": other},
                              "certificate")
    assert sorted(files) == ["certificate-third.json", "certificate.json"]
    assert json.loads(files["certificate.json"])["label"] == "shared"
    assert json.loads(files["certificate-third.json"])["verdict"] == "divergent"


def test_certificate_figures_by_capability():
    T = CausalToeplitz(0.5 ** np.arange(1, 9))
    rep = Report("t")
    add_certificate_figures(rep, T, certify(T), prefix="x_")
    assert sorted(rep.figure_files) == ["x_frequency_response.png", "x_singular_values.png"]
    rep = Report("t")
    add_certificate_figures(rep, T.to_dense(), None)  # dense: no frequency response
    assert sorted(rep.figure_files) == ["singular_values.png"]


def test_report_from_certificate_shows_the_verdict(tmp_path):
    # ||T||_2 of this causal Toeplitz map is below sum |c_k| = 1 - 2^-8 < 1: monotonic.
    T = CausalToeplitz(0.5 ** np.arange(1, 9))
    assert np.linalg.norm(T.to_dense(), 2) < 1
    path = certify(T).save(tmp_path / "c.json")
    files = report_from_certificate(path, tmp_path / "r")
    assert sorted(p.name for p in files) == ["frequency_response.png", "report.html",
                                             "singular_values.png"]
    page = (tmp_path / "r" / "report.html").read_text()
    assert "verdict: monotonic" in page and "Re-checked by liftedilc verify" in page


def test_progress_heartbeat_repeats_a_long_step():
    """A step running longer than the heartbeat is reported again with its elapsed time."""
    import io
    import time

    from liftedilc.reporting.jobs import Progress

    buf = io.StringIO()
    p = Progress(stream=buf, heartbeat=0.3)
    p("solving the SOCP")
    time.sleep(1.1)
    p.close()
    lines = buf.getvalue().splitlines()
    assert lines[0].endswith("] solving the SOCP")
    still = [ln for ln in lines if "... still solving the SOCP" in ln]
    assert len(still) >= 2
    # No line is more than ~one heartbeat (+ the 1/5 polling) after the previous one.
    stamps = [float(ln[1:ln.index(" s]")]) for ln in lines]
    assert max(b - a for a, b in zip(stamps, stamps[1:], strict=False)) <= 0.3 + 0.2
    n = len(buf.getvalue())
    time.sleep(0.5)
    assert len(buf.getvalue()) == n           # closed: silent
    quiet = Progress(quiet=True, stream=buf, heartbeat=0.1)
    quiet("hidden")
    quiet.close()
    assert len(buf.getvalue()) == n


def test_proven_text_of_a_q_filtered_map_claims_the_input_not_the_error():
    """A Q-filtered law contracts ``u_k - u_inf`` (its map is T_u on the N + lead input
    samples), not the error (its recursion does not close when Q is not 1): the paragraph
    says so, and the bound it quotes brackets the dense norm (numpy)."""
    import control as ct

    from liftedilc import lift
    from liftedilc.laws.q_filtered import q_filtered_map
    from liftedilc.reporting.jobs import proven_text

    N, lead = 120, 2
    g = lift(ct.c2d(ct.tf([1.0], [0.01, 1.0]), 1e-3), N + lead).column
    F = ct.c2d(ct.tf([1.0], [0.002, 1.0]), 1e-3)        # Q = F^T F
    taps = np.zeros(lead + 1)
    taps[lead] = 0.9
    T = q_filtered_map(taps, lead, F, g, N)
    cert = certify(T)
    s = float(np.linalg.norm(T.to_dense(), 2))           # 0.738
    assert cert.verdict == "monotonic" and cert.lower <= s <= cert.upper < 1
    text = proven_text(cert)
    assert "the input's distance to its converged value shrinks" in text
    assert "error's 2-norm shrinks" not in text and f"N = {N + lead} input samples" in text
    assert "error's 2-norm shrinks" in proven_text(cert, signal="error")
    with pytest.raises(ValueError, match="signal must be 'error' or 'input', got 'x'"):
        proven_text(cert, signal="x")


def test_progress_heartbeat_is_on_time():
    """The repeat comes at the heartbeat, not on the next poll after it: a step begun
    between two polls (here 0.27 s after the start, polls every 0.5 s) is repeated 2.5 s
    later, where waking only on the polls would print it 2.73 s later."""
    import io
    import time

    from liftedilc.reporting.jobs import Progress

    buf = io.StringIO()
    p = Progress(stream=buf, heartbeat=2.5)
    time.sleep(0.27)
    p("a long step")
    time.sleep(3.0)
    p.close()
    lines = buf.getvalue().splitlines()
    stamps = [float(ln[1:ln.index(" s]")]) for ln in lines]
    assert "... still a long step" in lines[1]
    # The stamps are rounded to 0.1 s: 2.5 s apart shows as at most 2.6.
    assert stamps[1] - stamps[0] <= 2.6


def test_proven_text_of_an_input_map_that_fails_names_the_input():
    """A refuted input map: what grows is the input's distance to u_inf, not 'some error'."""
    import control as ct

    from liftedilc import lift
    from liftedilc.laws.q_filtered import q_filtered_map
    from liftedilc.reporting.jobs import proven_text

    N, lead = 120, 2
    g = lift(ct.c2d(ct.tf([1.0], [0.01, 1.0]), 1e-3), N + lead).column
    F = ct.c2d(ct.tf([1.0], [0.002, 1.0]), 1e-3)
    taps = np.zeros(lead + 1)
    taps[0] = 40.0                                   # far too much learning
    T = q_filtered_map(taps, lead, F, g, N)
    cert = certify(T)
    assert np.linalg.norm(T.to_dense(), 2) > 1 and cert.verdict != "monotonic"
    text = proven_text(cert)
    assert "input's distance to its converged value" in text and "some error" not in text


def test_progress_heartbeat_polls_before_the_first_step(monkeypatch):
    """No step yet: the heartbeat thread polls (every heartbeat/5, at most 1 s), it does
    not spin on the 5 ms floor of its deadline wait."""
    import io
    import threading
    import time

    from liftedilc.reporting.jobs import Progress

    waits = []
    real = threading.Event.wait

    def counted(self, timeout=None):
        waits.append(timeout)
        return real(self, timeout)
    monkeypatch.setattr(threading.Event, "wait", counted)
    p = Progress(stream=io.StringIO(), heartbeat=0.25)
    time.sleep(0.6)
    p.close()
    timed = [w for w in waits if w is not None]        # the thread's start waits untimed
    assert len(timed) <= 0.6 / 0.05 + 3 and min(timed) >= 0.05 - 1e-9
