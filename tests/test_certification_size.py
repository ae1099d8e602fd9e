"""Certificates of dense Toeplitz maps store their generator, not the matrix (issue 10)."""

import json

import numpy as np
import pytest

from liftedilc import CausalToeplitz, Toeplitz
from liftedilc.certification import certify, verify_certificate
from liftedilc.certification.certificate import _decode, _encode, content_hash


@pytest.mark.slow
def test_dense_toeplitz_certificate_is_small_and_verifies():
    N = 1000
    for T in (CausalToeplitz(0.5 * 0.9 ** np.arange(N)),
              Toeplitz(np.r_[0.1, -0.2, 0.6, 0.3, 0.05], lead=2, N=N)):
        A = T.to_dense()
        cert = certify(A)
        text = cert.to_json()
        assert len(text) < 200_000                   # the matrix alone is 10.7 MB in base64
        ver = verify_certificate(text)
        assert ver.ok and ver.recomputed.upper == cert.upper
        # The stored taps regenerate the matrix: a changed tap is caught by the hash of the
        # dense data, even with the certificate hash recomputed.
        d = json.loads(text)
        assert "matrix" not in d["operator"]["data"]
        taps = _decode(d["operator"]["data"]["toeplitz_taps"])
        taps[0] += 1e-3
        d["operator"]["data"]["toeplitz_taps"] = _encode(taps)
        d["certificate_sha256"] = content_hash(d)
        assert not verify_certificate(d).ok


def test_unstructured_dense_matrix_is_stored_as_before():
    A = np.random.default_rng(0).standard_normal((30, 30)) / 10
    cert = certify(A)
    assert "matrix" in cert.operator["data"]
    assert verify_certificate(cert.to_json()).ok
