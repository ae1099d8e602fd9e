"""``verify DIR``: an application check that leaves work running in the background.

The bearing's ``filter.json`` check starts its mode proof in worker processes and returns
a callable (``register_application``); ``verify`` asks for it after the other claim
files. Its problems must stay listed first (as when the check ran at once), a failure of
the late part is named like one of the early part, and an error in between stops it; the
same for ``synthesize``, whose validation runs while the mode proof is in its workers.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import liftedilc.scenario.claims as claims
from liftedilc.errors import CertificateError


class _Late:
    """A deferred check: ``background`` as the bearing's, ``cancel`` counted."""

    background = True

    def __init__(self, result):
        self.result, self.cancelled = result, 0

    def __call__(self):
        if isinstance(self.result, Exception):
            raise self.result
        return self.result

    def cancel(self):
        self.cancelled += 1


@pytest.fixture
def fake_app(monkeypatch):
    late = {}
    monkeypatch.setitem(claims.APPLICATIONS, "fake", lambda filt, where: late["check"])
    return late


def _run(monkeypatch, tmp_path, claim_files):
    def files(folder, filt, res, say):
        say("verifying robust.json: recomputed from filter.json's law")
        claim_files(res)
    monkeypatch.setattr(claims, "_verify_claim_files", files)
    res, said = claims.FolderVerification(Path(tmp_path)), []
    claims._verify_application(Path(tmp_path), {"application": "fake"}, {}, res, said.append)
    return res, said


def test_late_problems_keep_their_place_before_the_claim_files(fake_app, monkeypatch,
                                                                tmp_path):
    fake_app["check"] = _Late([("filter.json: figures.mode_band_proof", "mine", "stored")])
    res, said = _run(monkeypatch, tmp_path, lambda r: r.problems.append(
        ("robust.json", "upper 0.97", "upper 0.5")))
    assert [p[0] for p in res.problems] == ["filter.json: figures.mode_band_proof",
                                            "robust.json"]
    assert said == ["verifying filter.json: the fake design's claims recomputed (its "
                    "proofs too)", "verifying robust.json: recomputed from filter.json's law",
                    "verifying filter.json: waiting for its proofs (worker processes)"]


def test_a_late_failure_is_named_like_an_early_one(fake_app, monkeypatch, tmp_path):
    fake_app["check"] = _Late(ValueError("the proof's grid is refused"))
    res, _ = _run(monkeypatch, tmp_path, lambda r: r.problems.append(
        ("robust.json", "a", "b")))
    assert res.problems[0] == ("filter.json", "recomputable",
                               "cannot recompute: the proof's grid is refused")
    assert res.problems[1][0] == "robust.json" and not res.ok


def test_an_error_while_the_claim_files_are_checked_stops_the_late_work(fake_app,
                                                                       monkeypatch, tmp_path):
    fake_app["check"] = _Late([])

    def boom(res):
        raise CertificateError("disk gone")
    with pytest.raises(CertificateError, match="disk gone"):
        _run(monkeypatch, tmp_path, boom)
    assert fake_app["check"].cancelled == 1


def test_synthesize_stops_the_background_proof_when_its_validation_fails(monkeypatch,
                                                                       tmp_path):
    import types

    import liftedilc.apps.amb.synthesize as syn

    pending = _Late(None)
    sf = types.SimpleNamespace(scenario=None, synthesis=None)
    monkeypatch.setattr(syn, "_read", lambda path, out, force, progress: sf)
    monkeypatch.setattr(syn, "_robust_design",
                        lambda sf, progress: (None, None, None, 200, pending))

    def fails(*args):
        raise CertificateError("the noise limit is exceeded")
    monkeypatch.setattr(syn, "_validation", fails)
    with pytest.raises(CertificateError, match="noise limit"):
        syn.synthesize_scenario_file("s.toml", tmp_path / "out")
    assert pending.cancelled == 1
