"""The flexible-mode proof started when a candidate is accepted (apps/amb/mode_box.py).

``synthesize`` starts the proof with the box for each candidate that passes the robust
check, before its finite-window certificates; a candidate the certificates reject must
have its workers stopped, and the proof used must be of the design finally returned. The
starter is replaced by a recorder here: what is tested is which proofs run and which stop.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import liftedilc.apps.amb.mode_box as mode_box
from liftedilc._forking import Pending


def _law(taps, cutoff=1000.0):
    return SimpleNamespace(q_order=4, q_cutoff_hz=cutoff, dt=1e-5, lead=5,
                           taps=np.asarray(taps, float))


@pytest.fixture
def recorder(monkeypatch):
    log = {"started": [], "cancelled": []}

    def start(o, sc, design, progress):
        name = (design.q_cutoff_hz, tuple(design.taps))
        log["started"].append(name)
        return Pending(lambda: name, lambda: log["cancelled"].append(name))

    monkeypatch.setattr(mode_box, "start_scenario_mode_proofs", start)
    return log


def test_the_accepted_law_keeps_its_running_proof(recorder):
    modes = mode_box.ModeProofsOnAccept(None, None, print)
    a = _law([0.1, 0.2])
    modes(a)
    # The design returned is a new object with the same law: its proof is the one running.
    assert modes.of(_law([0.1, 0.2]))() == (1000.0, (0.1, 0.2))
    assert recorder == {"started": [(1000.0, (0.1, 0.2))], "cancelled": []}


def test_a_rejected_candidate_has_its_proof_stopped(recorder):
    modes = mode_box.ModeProofsOnAccept(None, None, print)
    modes(_law([0.1], 1000.0))          # passes the robust check, then the window rejects it
    modes(_law([0.3], 900.0))           # the next candidate
    assert recorder["cancelled"] == [(1000.0, (0.1,))]
    assert modes.of(_law([0.3], 900.0))() == (900.0, (0.3,))
    assert recorder["started"] == [(1000.0, (0.1,)), (900.0, (0.3,))]


def test_another_law_than_the_last_accepted_is_proven_anew(recorder):
    modes = mode_box.ModeProofsOnAccept(None, None, print)
    modes(_law([0.1, 0.2]))
    assert modes.of(_law([0.1, 0.2000001]))() == (1000.0, (0.1, 0.2000001))
    assert recorder["cancelled"] == [(1000.0, (0.1, 0.2))]
    assert modes.of(_law([0.5]))() == (1000.0, (0.5,))       # nothing started: started now


def test_an_error_in_the_synthesis_stops_every_proof(recorder):
    modes = mode_box.ModeProofsOnAccept(None, None, print)
    modes(_law([0.1]))
    modes.cancel()
    modes.cancel()                                            # twice: nothing left
    assert recorder["cancelled"] == [(1000.0, (0.1,))]
