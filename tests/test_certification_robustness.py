"""Extreme scales and operators without an adjoint (issue 10, robustness)."""

import math

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.sparse.linalg import LinearOperator

from liftedilc import CausalToeplitz
from liftedilc.certification import certify, norm_dense, spectral_radius, verify_certificate


@pytest.mark.parametrize("scale", [1e200, 1e-200, 2.0**1000, 1e300])
def test_huge_and_tiny_dense_maps(scale):
    # Certified against the unscaled problem: the verdict and the bounds scale exactly.
    A = scale * np.eye(3)
    cert = certify(A)
    assert cert.verdict == ("divergent" if scale > 1 else "monotonic")
    assert cert.lower <= scale <= cert.upper
    assert (cert.upper - cert.lower) <= 1e-12 * scale
    assert verify_certificate(cert.to_json()).ok


def test_huge_nonsymmetric_map_is_not_monotonic():
    rng = np.random.default_rng(0)
    B = rng.standard_normal((5, 5))
    sigma = float(sla.svdvals(B)[0])          # reference on the unscaled matrix
    cert = certify(1e200 * B)
    assert math.isfinite(cert.lower)
    assert cert.lower <= 1e200 * sigma * (1 + 1e-13) and cert.upper >= 1e200 * sigma
    assert cert.verdict in ("not monotonic", "divergent")
    assert verify_certificate(cert.to_dict()).ok
    d = norm_dense(1e-250 * B)
    assert d.value == pytest.approx(1e-250 * sigma, rel=1e-13)


def test_huge_toeplitz_taps():
    c = 1e200 * 0.5 ** np.arange(40)
    cert = certify(CausalToeplitz(c), dense=False)
    sigma = 1e200 * float(sla.svdvals(CausalToeplitz(c / 1e200).to_dense())[0])
    assert cert.lower <= sigma <= cert.upper and cert.verdict == "divergent"   # t0 = 1e200


def test_tiny_rotation_has_its_true_spectral_radius():
    # Eigenvalues +-1e-300 j: rho = 1e-300. The Frobenius norm used to underflow to 0 and
    # the matrix was taken for symmetric, with the enclosure [0, 0].
    r = spectral_radius(1e-300 * np.array([[0.0, 1.0], [-1.0, 0.0]]))
    assert r.value == pytest.approx(1e-300, rel=1e-12)
    assert r.lower is None or r.lower <= 1e-300 <= r.upper
    r = spectral_radius(1e300 * np.array([[0.0, 1.0], [1.0, 0.0]]))    # symmetric, huge
    assert r.lower <= 1e300 <= r.upper


def test_linear_operator_without_adjoint():
    # N > DENSE_AUTO_MAX_N and no rmatvec: Lanczos on T^T T is impossible; the witness
    # comes from power iterations of T, which need no adjoint.
    N = 1500
    d = np.r_[2.0, np.full(N - 1, 0.5)]
    op = LinearOperator((N, N), matvec=lambda x: d * np.ravel(x), dtype=float)
    cert = certify(op)
    assert cert.lower > 1.9 and cert.lower <= 2.0
    assert cert.verdict in ("not monotonic", "divergent")
    assert any("no adjoint" in n for n in cert.notes)
    assert verify_certificate(cert.to_dict(), operator=op).ok
