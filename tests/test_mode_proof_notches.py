"""The flexible-mode proofs are of the law's own Q, notches included (apps/amb).

Found by a review: the proofs rebuilt Q from its order and cutoff only, so a notched design
would have had a proof of another filter. The proof engine is replaced by a recorder; the
reference is ``|Q|`` of the notched filter from scipy's frequency response of its forward
part, ``|F|^2`` (not the code that builds the proof's factor).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import scipy.signal as sig

import liftedilc.apps.amb.box as box
from liftedilc.synthesis.robust_design import zero_phase_butterworth


def test_the_nominal_mode_proof_gets_the_notched_q(monkeypatch):
    seen = {}

    def recorder(qf, L, band, zeta, part, **kw):
        seen["q"] = qf
        return SimpleNamespace(holds=True, upper=0.5, worst="", refused=[], seconds=0.0)

    monkeypatch.setattr(box, "mode_band_proof", recorder)
    notches = ((600.0, 300.0),)
    design = SimpleNamespace(q_order=4, q_cutoff_hz=1000.0, dt=1e-4, taps=np.ones(3),
                             lead=1, q_notches=notches)
    o = SimpleNamespace(mode_band_hz=(1100.0, 1300.0), mode_zeta=0.005,
                        mode_participation=0.1, ilc_delay=1)
    sc = SimpleNamespace(params=None, dt=1e-4, feedback=None)
    box.scenario_mode_proof(o, sc, design, lambda m: None)
    F, _ = zero_phase_butterworth(4, 1000.0, dt=1e-4, notches=notches)
    num, den = (np.ravel(a) for a in (F.num[0][0], F.den[0][0]))
    w = np.array([0.0, 2 * np.pi * 600.0 * 1e-4, 2 * np.pi * 900.0 * 1e-4])
    got = np.abs(seen["q"].values(1 << 16))
    idx = np.rint(w / (2 * np.pi) * (1 << 16)).astype(int)
    # On the grid point nearest each frequency (the grid's spacing is 0.15 Hz here).
    w_grid = 2 * np.pi * idx / (1 << 16)
    ref = np.abs(sig.freqz(num, den, worN=w_grid)[1]) ** 2
    np.testing.assert_allclose(got[idx], ref, rtol=1e-6, atol=1e-9)
    assert got[idx[1]] < 0.5 * got[idx[0]]        # the notch is in the proof's Q
