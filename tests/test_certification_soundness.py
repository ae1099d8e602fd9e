"""Random soundness campaign (issue 10): 0 bound violations, 0 wrong verdicts.

Maps with their largest singular value ``sigma`` and spectral radius ``rho`` known exactly
by construction, ``|sigma - 1|`` down to one ulp:

* dense (and behind a scipy ``LinearOperator``): a Sylvester-Hadamard block ``(s / 2^k)
  H_{4^k}`` (``H H^T = 4^k I`` exactly: every singular value ``|s|``, every eigenvalue
  ``+-|s|``) next to a diagonal of smaller entries, under a signed-permutation similarity;
* ``CausalToeplitz`` / ``Toeplitz``: ``s`` times a shift (``sigma = |s|``, ``rho = |s|``
  on the diagonal, else 0).

The larger campaign (1e5 cases) is ``benchmarks/bench_soundness.py``.
"""

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.linalg import hadamard
from scipy.sparse.linalg import aslinearoperator

from liftedilc import CausalToeplitz, Toeplitz
from liftedilc.certification import certify, verify_certificate

EPS = float(np.finfo(float).eps)

near_one = st.one_of(
    st.just(1.0),
    st.integers(1, 8).map(lambda k: 1.0 + k * EPS),
    st.integers(1, 8).map(lambda k: 1.0 - k * EPS / 2),
    st.floats(1.0, 15.5).map(lambda e: 1.0 + 10.0**-e),
    st.floats(1.0, 15.5).map(lambda e: 1.0 - 10.0**-e),
)


def _build(kind: str, N: int, s: float, seed: int):
    rng = np.random.default_rng(seed)
    if kind in ("dense", "linear_operator"):
        k = 1 if N < 16 else 2
        m = 4**k
        A = np.zeros((N, N))
        A[:m, :m] = (s / 2.0**k) * hadamard(m)
        A[m:, m:] = np.diag(np.round(rng.uniform(-0.9, 0.9, N - m) * abs(s), 6))
        p = rng.permutation(N)
        sg = rng.choice([-1.0, 1.0], N)
        A = (sg[:, None] * A[p][:, p]) * sg[None, :]
        return (aslinearoperator(A) if kind == "linear_operator" else A), abs(s), abs(s)
    o = int(rng.integers(0 if kind == "causal" else -(N - 1), N))
    if kind == "causal":
        col = np.zeros(N)
        col[o] = s
        return CausalToeplitz(col), abs(s), abs(s) if o == 0 else 0.0
    taps = np.zeros(abs(o) + 1)
    taps[0 if o < 0 else -1] = s
    return Toeplitz(taps, max(-o, 0), N), abs(s), abs(s) if o == 0 else 0.0


@settings(max_examples=400, deadline=None)
@given(kind=st.sampled_from(["dense", "linear_operator", "causal", "toeplitz"]),
       N=st.integers(4, 24), s=near_one, seed=st.integers(0, 2**16))
# Found by this campaign: a Fortran-ordered matrix, whose dense SVD rounds 1 ulp
# differently from the C-ordered copy that verification rebuilds.
@example(kind="dense", N=4, s=1.0 - 3 * EPS / 2, seed=1)
def test_no_bound_violation_and_no_wrong_verdict(kind, N, s, seed):
    op, sigma, rho = _build(kind, N, s, seed)
    cert = certify(op)
    assert cert.lower <= sigma <= cert.upper
    sr = cert.spectral_radius
    assert sr["lower"] is None or sr["lower"] <= rho
    assert sr["upper"] is None or rho <= sr["upper"]
    v = cert.verdict
    assert not (v == "monotonic" and sigma >= 1)
    assert not (v in ("not monotonic", "asymptotic only") and sigma <= 1)
    assert not (v == "asymptotic only" and rho >= 1)
    assert not (v == "divergent" and rho < 1)
    if sigma != 1.0 and kind != "linear_operator":
        # Away from exactly 1 the bracket decides (rounding allowances ~N eps).
        assert v != "inconclusive" or abs(sigma - 1) < 1e-12
        assert verify_certificate(cert.to_json()).ok


def test_rounding_level_numbers_in_texts_are_not_mismatches():
    # A certificate made elsewhere quotes its numbers in its texts with other last digits;
    # the words must be the same, the quoted numbers equal to VERIFY_RTOL (the numeric
    # fields themselves are compared on their own, bounds one-sidedly).
    from liftedilc.certification.certificate import content_hash

    cert = certify(CausalToeplitz(0.5 * 0.5 ** np.arange(30)))
    d = cert.to_dict()
    d["reason"] = d["reason"].replace(repr(cert.upper), repr(cert.upper * (1 + 1e-14)))
    d["certificate_sha256"] = content_hash(d)
    assert d["reason"] != cert.reason and verify_certificate(d).ok
    d["reason"] = d["reason"].replace("upper bound", "lower bound")
    d["certificate_sha256"] = content_hash(d)
    assert not verify_certificate(d).ok
