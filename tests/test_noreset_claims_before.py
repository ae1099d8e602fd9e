"""No-reset claim files written before the converged error included the reference and
before the window route of composite maps verify unchanged.

Both files were written by liftedilc 9c337f1 (``liftedilc certify``): the bearing's
unbalance scenario (``examples/unbalance.toml``) and a lightly damped plant (1/(s^2 + 0.628
s + 987), filtered PD loop, dt = 5e-4 s) with a Q-filtered law, a 1 mm harmonic reference at
10 Hz and a 15 Hz disturbance. Their converged error was 60 trials from rest with the
disturbance alone; their reset map's bound (a structured Q-filtered map on the second) was
computed by the "taps" route. Verification must recompute them that way: the current
route and the current converged error give other numbers (shown below, so the test can
fail).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from liftedilc.certification._operator import composite_route
from liftedilc.scenario import noreset as nr

DATA = Path(__file__).parent / "data"
FILES = ("noreset_certificate_before_unbalance.json",
         "noreset_certificate_before_harmonic.json")


@pytest.mark.parametrize("name", FILES)
def test_claims_written_before_verify(tmp_path, name):
    path = tmp_path / "noreset-certificate.json"
    path.write_text((DATA / name).read_text())
    doc = json.loads(path.read_text())
    assert "start" not in doc["disturbance"] and "composite_route" not in doc["reset"]
    assert nr.verify_noreset_claim(path) == []


def test_the_old_routes_are_what_makes_them_verify(tmp_path, monkeypatch):
    """Recomputed by today's converged error, the disturbance's numbers differ; by the
    window route, the reset map's bound rises above the stored one (a one-sided check)."""
    path = tmp_path / "noreset-certificate.json"
    path.write_text((DATA / FILES[1]).read_text())
    orig = nr._noreset_record
    monkeypatch.setattr(nr, "_noreset_record",
                        lambda *a, legacy=False, **k: orig(*a, legacy=False, **k))
    names = [p[0] for p in nr.verify_noreset_claim(path)]
    assert any(n.endswith("disturbance.converged_rms") for n in names), names
    monkeypatch.setattr(nr, "_noreset_record", orig)
    import liftedilc.certification._operator as ops  # what verification imports

    monkeypatch.setattr(ops, "composite_route", lambda route: composite_route("window"))
    names = [p[0] for p in nr.verify_noreset_claim(path)]
    assert names == ["noreset-certificate.json: reset.upper"], names
