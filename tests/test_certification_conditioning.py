"""The "every N" bound on ill-conditioned realizations (issue 21).

A discrete plant given directly as a realization with two poles 1e-8 apart and residues of
opposite sign ~1e7..1e8 (they cancel at the output): the trial map ``T = I - kp G`` of a
P-type law is derived from it in float64 (relative degree 2: ``C <- C A``, ``D <- C B``), and
before the construction allowance its N-independent bound fell up to 1.6e-10 *below* the
exact supremum of the model's symbol (5 of 30 random cases). The reference is independent
of the realization arithmetic: ``G(z) = r (p1 - p2) / ((z - p1)(z - p2))`` with ``p1 - p2``
exact in floating point (Sterbenz), evaluated on a fine grid.
"""

import numpy as np
import pytest

from liftedilc.certification.conditioning import KAPPA_THRESHOLD, internal_gain
from liftedilc.scenario.build import build_model, certify_model
from liftedilc.scenario.schema import parse_generic


def _scenario(p, r, kp, N=100):
    return parse_generic({"plant": {"A": [[p, 0.0], [0.0, p + 1e-8]], "B": [[1.0], [1.0]],
                                    "C": [[r, -r]], "D": [[0.0]], "dt": 1e-3},
                          "law": {"type": "p", "kp": kp}, "trial": {"N": N, "dt": 1e-3}})


def _exact_sup(p, r, kp, shift):
    p2 = p + 1e-8
    w = np.linspace(0.0, np.pi, 400001)
    z = np.exp(1j * w)
    G = r * (p - p2) / ((z - p) * (z - p2))       # p - p2 exact: no cancellation left
    return float(np.max(np.abs(1.0 - kp * G * z ** shift)))


CASES = [(0.021, 1.6e7, 0.273), (0.089, 1.3e8, 0.138), (-0.306, 2.8e7, 0.0681),
         (0.451, 5.3e7, 0.0888), (0.254, 7.8e7, 0.0475), (-0.407, 9.3e7, 0.077),
         (0.5, 1e8, 0.05), (0.9, 1e8, 0.001)]


@pytest.mark.parametrize("p, r, kp", CASES)
def test_every_n_bound_covers_the_models_symbol(p, r, kp):
    model = build_model(_scenario(p, r, kp))
    cert = certify_model(model)
    exact = _exact_sup(p, r, kp, model.shift)
    sup = cert.sup_bound
    if sup is None:                       # withdrawn: then no claim, and a note says why
        assert any("every N" in n for n in cert.notes)
        return
    assert sup["all_N"]
    assert sup["upper"] >= exact, (sup["upper"], exact)
    # Not vacuous: the allowance is small against the bound.
    assert sup["upper"] - exact < 1e-6 * exact


def test_internal_gain_separates_the_class():
    """Well-conditioned plants sit far below the threshold, the cancelling ones above."""
    import control as ct

    from liftedilc import lift

    w = 2 * np.pi * 50
    for dt in (1e-3, 1e-4):
        G = lift(ct.tf([w * w], [1, 2 * 0.01 * w, w * w]), 2000, dt=dt)
        inside, outside = internal_gain(G.realization, 2000)
        assert inside < 0.1 * KAPPA_THRESHOLD * outside
    for p, r, kp in CASES:
        T = build_model(_scenario(p, r, kp)).T
        inside, outside = internal_gain(T.realization, 100)
        assert inside > KAPPA_THRESHOLD * outside
