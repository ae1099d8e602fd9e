"""The "every N" bound: ill-conditioned realizations and realizations that only nearly
match their column (issue 10).

References by construction: ``H(z) = R/(z - p1) - R/(z - p2) = R (p1 - p2) / ((z - p1)(z -
p2))`` peaks at ``z = 1`` for ``0 < p1, p2 < 1``: ``sup |H| = R |p1 - p2| / ((1 - p1)(1 -
p2))``, evaluated from the stored floats with relative error ~1e-15 (``p2 - p1`` and ``1 -
p`` are exact in floating point by Sterbenz's lemma). Dense norms by ``scipy.linalg.svdvals``.
"""

import numpy as np
import pytest

from liftedilc import CausalToeplitz
from liftedilc.certification import certify, consistency_problems, sup_bound, verify_certificate
from liftedilc.operators.statespace import Realization, realization


def _near_pole_cancellation(R: float, d: float) -> tuple[Realization, float]:
    p1 = 0.9
    p2 = p1 + d
    real = Realization(np.diag([p1, p2]), np.ones((2, 1)), np.array([[R, -R]]), 0.0)
    return real, R * abs(p2 - p1) / ((1 - p1) * (1 - p2))


@pytest.mark.parametrize("R", [1e6, 1e8, 1e9, 1e10])
def test_every_n_bound_covers_an_ill_conditioned_realization(R):
    # float64 Markov parameters of this realization are wrong by up to 3e-7 (relative);
    # the supremum claimed for every N must still be above the model's exact one.
    real, exact_sup = _near_pole_cancellation(R, 1.0 / R)
    b = sup_bound(real)
    assert b.all_N and b.upper >= exact_sup
    assert b.upper <= exact_sup * (1 + 1e-5)


def test_realization_that_only_nearly_matches_the_column():
    # Within the construction tolerance (1e-8 relative per sample) the l1 mismatch over a
    # long trial (4.5e-5 here) exceeds the gap sup - ||T_N||: it enters the bound.
    # Reference: ||T v|| / ||v|| of a sine-windowed constant, by numpy convolution.
    N = 5000
    real = realization(0.5, 1.0, 0.5, 1.0)           # 1 + 0.5 z^-1 / (1 - 0.5 z^-1)
    col = real.markov(N)
    col[10:] += 0.9e-8 * np.max(np.abs(col))
    T = CausalToeplitz(col, realization=real)
    t = np.arange(N)
    v = np.sin(np.pi * (t + 1) / (N + 1))
    ratio = np.linalg.norm(np.convolve(col, v)[:N]) / np.linalg.norm(v)
    assert ratio > sup_bound(real).upper            # the realization's own sup is too low
    cert = certify(T)
    assert cert.sup is not None and cert.lower <= cert.sup and ratio <= cert.sup
    assert not consistency_problems(cert)
    assert verify_certificate(cert.to_dict()).ok
    # Beyond the tolerance (a changed tap): the realization does not describe the column.
    col = col.copy()
    col[7] += 1e-3
    cert = certify(CausalToeplitz(col, realization=real))
    assert cert.sup is None and any("does not describe" in n for n in cert.notes)


def test_a_sup_below_the_witness_is_refused():
    # The consistency check includes lower <= every-N supremum; verify rejects the forgery.
    cert = certify(CausalToeplitz(0.5 * 0.5 ** np.arange(40),
                                  realization=realization(0.5, 1.0, 0.25, 0.5)), sup=True)
    assert cert.sup is not None
    d = cert.to_dict()
    d["sup_bound"]["upper"] = cert.lower / 2
    from liftedilc.certification.certificate import Certificate, content_hash

    d["certificate_sha256"] = content_hash(d)
    assert any("sup_bound" in p for p in consistency_problems(Certificate.from_dict(d)))
    assert not verify_certificate(d).ok
