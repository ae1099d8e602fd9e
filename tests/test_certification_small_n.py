"""certify at small N: the dense bound decides (``evidence="decisive"``, the default).

At ``N <= DENSE_AUTO_MAX_N`` the certificate rests on the dense bound: the top eigenvalue
of the Gram matrix ``T^T T`` with its rounding allowance (the SVD when that does not
decide), and nothing else once the dense bracket decides. References, independent of the
code under test: numpy's 2-norm of the dense matrix (``numpy.linalg.norm(D, 2)``, another
SVD path), matrices whose norm is exact by construction (Sylvester-Hadamard blocks,
``H H^T = n I`` exactly), the map assembled from dense numpy pieces, and the ILC error
recursion run in the time domain with ``scipy.signal.dlsim``. Plants: a first-order lag,
a lightly damped resonance, and an open-loop unstable plant under a stabilizing loop.
"""

import json
import math
from pathlib import Path

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as sig
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.linalg import hadamard

from liftedilc import CausalToeplitz, certify, lift
from liftedilc.certification import norm_dense, verify_certificate
from liftedilc.certification.norms import _gram_bound
from liftedilc.certification.tolerances import DENSE_SVD_FACTOR, EPS
from liftedilc.laws import FIRLaw
from liftedilc.laws.q_filtered import QFilteredLaw
from liftedilc.operators import CausalBlockToeplitz
from liftedilc.operators.blockstatespace import BlockRealization

DT = 1e-4


def _lag():
    return ct.c2d(ct.tf([1.0], [1e-3, 1.0]), DT)


def _resonance(zeta=0.02):
    w = 2 * np.pi * 300.0
    return ct.c2d(ct.tf([w * w], [1.0, 2 * zeta * w, w * w]), DT)


def _unstable_stabilized():
    """``1 / (s - 20)`` (open-loop unstable) under the stabilizing gain 200."""
    return ct.feedback(200.0 * ct.c2d(ct.tf([1.0], [1.0, -20.0]), DT), 1)


PLANTS = {"lag": _lag(), "resonance zeta 0.02": _resonance(),
          "unstable, stabilized": _unstable_stabilized()}


def _p_type(P, N: int, gain: float):
    """P-type ILC ``T = I - (gain / P(1)) G`` (learning gain normalized by the DC gain):
    monotonic for a lag up to a gain near 2, never for the resonance (its phase passes
    -90 degrees)."""
    G = lift(P, N)
    return CausalToeplitz.identity(N) - G * (gain / float(ct.dcgain(P))), G


def _time_domain(P, G, gain: float, e: np.ndarray) -> np.ndarray:
    """``e - (gain / P(1)) (plant response to e, advanced by the relative degree)`` by
    ``scipy.signal.dlsim``: one trial of the error recursion, sample by sample."""
    num, den = (np.ravel(v) for v in ct.tfdata(ct.tf(P))[:2])
    N, r = e.shape[0], int(G.shift)
    _, y = sig.dlsim((num, den, DT), np.r_[e, np.zeros(r)])
    return e - gain / float(ct.dcgain(P)) * np.ravel(y)[r:r + N]


def _numpy_norm(T) -> float:
    return float(np.linalg.norm(np.asarray(T.to_dense() if hasattr(T, "to_dense") else T), 2))


# -- the dense bound itself ---------------------------------------------------------------
def _hadamard_map(N: int, s: float, seed: int) -> np.ndarray:
    """``(s / 2^k) H`` in a signed permutation next to smaller diagonal entries:
    ``||A||_2 = |s|`` exactly."""
    rng = np.random.default_rng(seed)
    m = 4 if N < 64 else 64
    A = np.zeros((N, N))
    A[:m, :m] = (s / np.sqrt(m)) * hadamard(m)
    A[m:, m:] = np.diag(np.round(rng.uniform(-0.9, 0.9, N - m) * abs(s), 6))
    p, sg = rng.permutation(N), rng.choice([-1.0, 1.0], N)
    return (sg[:, None] * A[p][:, p]) * sg[None, :]


@settings(max_examples=60, deadline=None)
@given(N=st.integers(4, 160), s=st.floats(1e-3, 1e3), seed=st.integers(0, 2**16))
def test_gram_bound_encloses_an_exact_norm(N, s, seed):
    A = _hadamard_map(N, s, seed)
    d = norm_dense(A, engine="gram")
    assert d.engine == "gram"
    assert d.upper >= s
    # Not vacuous: the allowance is a few N eps (|A| is a few times A in norm here).
    assert d.upper - s <= 10 * DENSE_SVD_FACTOR * N * EPS * s
    # The witness vector reaches s to rounding.
    assert np.linalg.norm(A @ d.vector) >= s * (1 - 1e-12)


@settings(max_examples=30, deadline=None)
@given(N=st.integers(2, 200), scale=st.floats(-250, 250), seed=st.integers(0, 2**16))
def test_gram_bound_is_above_numpys_norm_of_random_matrices(N, scale, seed):
    # Power-of-two scales out to 1e+-75: the Gram matrix is formed after exact scaling.
    A = np.random.default_rng(seed).standard_normal((N, N)) * 2.0**scale
    s = float(np.linalg.norm(A, 2))
    d = norm_dense(A, engine="gram")
    assert d.upper >= s * (1 + 2 * EPS)
    assert abs(d.value - s) <= 1e-12 * s
    # Only s_1 is recorded (the Gram eigenvalues do not resolve the small ones).
    assert d.singular_values.shape == (1,)
    assert np.linalg.norm(A @ d.vector) >= s * (1 - 1e-12)


def test_the_svd_decides_where_the_gram_bound_does_not():
    """``|A|`` 16 times ``A`` in norm (a Hadamard matrix): the Gram allowance (~4e-12) is
    above ``1 - ||A||``, the SVD's (~6e-13) below: the SVD is computed and decides."""
    s = 1.0 - 1e-12
    A = _hadamard_map(256, s, 0)
    assert norm_dense(A, engine="gram").upper >= 1.0 > norm_dense(A).upper
    cert = certify(A)
    assert cert.verdict == "monotonic" and cert.lower <= s <= cert.upper < 1.0
    assert cert.norm["dense"]["engine"] == "svd"
    assert any("dense SVD was computed instead" in n for n in cert.notes)
    assert verify_certificate(cert.to_json()).ok


# -- verdicts at small N against numpy and the time domain --------------------------------
@settings(max_examples=16, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(sorted(PLANTS)), N=st.integers(200, 260),
       gain=st.floats(0.05, 2.5))
def test_verdicts_agree_with_numpy_on_stable_and_stabilized_plants(name, N, gain):
    P = PLANTS[name]
    T, G = _p_type(P, N, gain)
    s = _numpy_norm(T)
    assume(abs(s - 1.0) > 1e-9)
    cert = certify(T)
    assert cert.norm["dense"]["engine"] == "gram"
    assert cert.lower <= s * (1 + 1e-12) and s <= cert.upper
    if s < 1.0:
        assert cert.verdict == "monotonic"
        # The error of the time-domain trial loop shrinks by the certified factor.
        e = np.random.default_rng(N).standard_normal(N)
        for _ in range(3):
            e_next = _time_domain(P, G, gain, e)
            assert np.linalg.norm(e_next) <= cert.upper * np.linalg.norm(e) * (1 + 1e-12)
            e = e_next
    else:
        assert cert.verdict in ("not monotonic", "asymptotic only", "divergent")
        # The witness grows in the time domain by at least its lower bound.
        v = np.asarray(cert.witness["vector"])
        ratio = np.linalg.norm(_time_domain(P, G, gain, v)) / np.linalg.norm(v)
        assert ratio >= cert.lower * (1 - 1e-12) > 1.0
    assert cert.verdict == certify(T, evidence="all").verdict
    assert verify_certificate(cert.to_json()).ok


def test_a_norm_above_one_is_not_called_monotonic():
    # Exactly 1 + 1e-6 (a Hadamard block), and a causal map with too much learning gain.
    A = _hadamard_map(200, 1.0 + 1e-6, 3)
    cert = certify(A)
    assert cert.verdict != "monotonic" and cert.lower > 1.0 and not cert.monotonic
    P = PLANTS["lag"]
    T, _ = _p_type(P, 240, 2.2)
    s = _numpy_norm(T)
    assert s > 1.01
    cert = certify(T)
    assert cert.verdict in ("not monotonic", "asymptotic only") and cert.lower > 1.0
    assert cert.lower <= s <= cert.upper


# -- block and Q-filtered maps ------------------------------------------------------------
def _block_map(N: int, gain: float):
    """``I - gain G W^-1`` on two lags (1, 2 ms) with inputs mixed by ``W``, the static gain
    carrying an empty realization (so ``T`` has one)."""
    W = np.array([[1.0, 0.3], [0.2, 1.0]])
    S = ct.append(ct.ss(ct.tf([1.0], [1e-3, 1.0])), ct.ss(ct.tf([1.0], [2e-3, 1.0])))
    G = lift(ct.c2d(ct.ss(S.A, S.B @ W, S.C, S.D @ W), DT), N).as_block()
    L0 = gain * np.linalg.inv(W) @ np.linalg.inv(np.asarray(G.markov[0]) @ np.linalg.inv(W))
    static = BlockRealization(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), L0)
    L = CausalBlockToeplitz(np.concatenate([L0[None], np.zeros((N - 1, 2, 2))]),
                            realization=static)
    return CausalBlockToeplitz.identity(N, 2) - G @ L


@pytest.mark.parametrize("gain", [0.3, 1.0, 2.6])
def test_block_map_against_numpy(gain):
    T = _block_map(150, gain)                         # 300 rows: the dense bound decides
    s = _numpy_norm(T)
    cert = certify(T)
    assert cert.lower <= s * (1 + 1e-12) and s <= cert.upper
    assert cert.monotonic == (s < 1.0)
    assert cert.sup is None and cert.frequency_bound is None
    assert verify_certificate(cert.to_json()).ok


def _q_dense(P, Q, taps, lead, N):
    """The zero-phase Q-filtered input map ``F^T F (I - L P G)`` from dense numpy pieces."""
    n = N + lead
    Ge = lift(P, n).to_dense()[lead:]
    F = lift(Q, n, shift=0).to_dense()
    return F.T @ F @ (np.eye(n) - FIRLaw(taps, lead, N).to_dense() @ Ge)


@pytest.mark.parametrize("name", sorted(PLANTS))
@pytest.mark.parametrize("gain", [0.05, 0.5])
def test_q_filtered_map_against_numpy(name, gain):
    P = PLANTS[name]
    b, a = sig.butter(2, 150.0, fs=1 / DT)
    Q, lead, N = ct.tf(b, a, DT), 3, 200
    G1 = float(lift(P, 4).column[0])
    taps = np.zeros(lead + 2)
    taps[lead - 1], taps[-1] = gain / G1, 0.1 * gain / G1
    law = QFilteredLaw(taps, lead, N, Q=Q, zero_phase=True)
    T = law.trial_maps(lift(P, N + lead)).input
    s = float(np.linalg.norm(_q_dense(P, Q, taps, lead, N), 2))
    cert = certify(T)
    assert cert.norm["dense"] is not None
    assert cert.lower <= s * (1 + 1e-9) and s * (1 - 1e-9) <= cert.upper
    if abs(s - 1.0) > 1e-6:
        assert cert.monotonic == (s < 1.0)
    assert verify_certificate(cert).ok


# -- explicit choices still do what they say ---------------------------------------------
def test_explicit_choices_at_small_n():
    T, _ = _p_type(PLANTS["lag"], 200, 0.5)
    fast = certify(T)
    assert fast.options["evidence"] == "decisive" and fast.sup is None
    assert fast.frequency_bound is None
    assert any("dense bound decides" in n for n in fast.notes)
    with_sup = certify(T, sup=True)
    assert with_sup.sup_bound["all_N"] and with_sup.sup >= _numpy_norm(T)
    everything = certify(T, evidence="all")
    assert "evidence" not in everything.options               # the fields of before
    assert "engine" not in everything.norm["dense"]
    assert everything.norm["upper_method"].startswith("dense SVD")
    assert everything.sup is not None and everything.frequency_bound is not None
    no_dense = certify(T, dense=False)
    assert no_dense.norm["dense"] is None and no_dense.frequency_bound is not None
    for cert in (fast, with_sup, everything, no_dense):
        assert cert.verdict == "monotonic"
        assert verify_certificate(cert.to_json()).ok
    with pytest.raises(ValueError, match="evidence must be one of"):
        certify(T, evidence="some")
    with pytest.raises(ValueError, match="engine must be one of"):
        norm_dense(T, engine="qr")


# -- the dense Gram route: the numbers of before, and nothing else once it decides --------
DATA = Path(__file__).parent / "data"


@pytest.mark.parametrize("name", ["qfiltered", "causal", "block"])
def test_gram_certificates_written_before_the_tridiagonal_route_verify(name):
    """Written by liftedilc 89b804b (``scipy.linalg.eigvalsh`` of the Gram matrix, the
    witness by an LU of it): a Q-filtered map at N = 200 (its fresh ``tap_scale`` was then
    computed by the sequential recursions), a causal and a block map. Verification re-checks
    the dense tolerance to ``VERIFY_RTOL``; the recomputed value, bound and tolerance are
    the stored ones bit for bit, the tolerance to rounding (its structured part scales
    with ``tap_scale``: they record no ``composite_route``, and verification takes the
    ``"taps"`` scale of before for them; the window scale would move the Q-filtered
    map's tolerance by a factor of about 2)."""
    path = DATA / f"certificate_gram_{name}.json"
    v = verify_certificate(path)
    assert v.ok, v.mismatches
    stored = json.loads(path.read_text())["norm"]["dense"]
    dense = v.recomputed.norm["dense"]
    assert stored["engine"] == dense["engine"] == "gram"
    for key in ("value", "upper"):
        assert float(stored[key]) == dense[key]
    assert dense["tolerance"] == pytest.approx(float(stored["tolerance"]), rel=1e-12)


def test_the_shipped_bearing_certificate_of_before_verifies():
    """``certificate.json`` of ``liftedilc synthesize examples/scenario.toml`` written by
    89b804b (the structured bound of the nominal T_u at N = 1000, lead 5; the bearing's
    loop needs its plant taps extended). A ``tap_scale`` by doubled Markov parameters
    refused the extension there and moved the witness's allowance by 5.6e-6 relative:
    this folder stopped verifying. Every stored number must recompute."""
    v = verify_certificate(DATA / "certificate_bearing_v03.json")
    assert v.ok, v.mismatches


@settings(max_examples=40, deadline=None)
@given(N=st.integers(2, 260), scale=st.integers(-200, 200), seed=st.integers(0, 2**16),
       kind=st.sampled_from(["random", "rank one", "clustered", "row-reversed"]))
def test_gram_value_is_eigvalsh_of_the_gram_matrix_bit_for_bit(N, scale, seed, kind):
    """The tridiagonal route's value is ``sqrt(eigvalsh(A^T A)[-1])`` of scipy bit for bit
    (what certificates before it store), and its witness reaches it to rounding. A
    row-reversed view (what the Q-filtered map's ``to_dense`` returns) makes numpy form a
    general product, not symmetric in the last bits."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((N, N))
    if kind == "rank one":
        A = np.outer(A[0], A[1])
    elif kind == "clustered":
        A = hadamard(1 << (N - 1).bit_length())[:N, :N] + 1e-13 * A
    A = np.ldexp(A, scale)
    if kind == "row-reversed":
        # (norm_dense takes a dense array in C order: the map's own layout goes to the
        # Gram route directly.)
        A = A[::-1]
        value, upper, vector = _gram_bound(A, DENSE_SVD_FACTOR)
        value = float(value[0])
    else:
        d = norm_dense(A, engine="gram")
        value, upper, vector = d.value, d.upper, d.vector
    top = max(float(sla.eigvalsh(A.T @ A, check_finite=False)[-1]), 0.0)
    assert value == math.sqrt(top)
    assert upper >= float(np.linalg.norm(A, 2))
    assert np.linalg.norm(A @ vector) >= value * (1 - 1e-12)


def _fresh_q_map(N: int, gain: float):
    P = _resonance(0.05)
    b, a = sig.butter(2, 100.0, fs=1 / DT)
    taps = np.zeros(5)
    taps[2], taps[-1] = gain, 0.05 * gain / 0.6
    law = QFilteredLaw(taps, 3, N, Q=ct.tf(b, a, DT), zero_phase=True)
    return law.trial_maps(lift(P, N + 3)).input


@pytest.mark.parametrize("gain", [0.6, 0.03])
def test_a_deciding_dense_bracket_computes_nothing_structured(monkeypatch, gain):
    """At N = 200 the dense Gram bracket decides a fresh Q-filtered map: no structured or
    frequency bound, none of the map's symbol work (its symbol taps, edge range, symbol
    error), no LU for the witness (the tridiagonal reduction gives it) and no
    ``tap_scale``: the allowances take the window scale (``window_scale``, recorded as
    ``composite_route``). Counted by wrapping each entry point."""
    import scipy.linalg

    import liftedilc.certification.verdict as verdict
    import liftedilc.laws._qmap_block as qb
    import liftedilc.operators.statespace as ss

    T = _fresh_q_map(200, gain)
    ref = float(np.linalg.norm(T.to_dense(), 2))
    T = _fresh_q_map(200, gain)
    calls: list[str] = []

    def counted(owner, name):
        orig = getattr(owner, name)

        def wrapper(*args, **kwargs):
            calls.append(name)
            return orig(*args, **kwargs)
        monkeypatch.setattr(owner, name, wrapper)

    for name in ("section_bound", "frequency_bound", "sup_bound", "block_frequency_bound",
                 "block_sup_bound", "sinusoid_witness", "norm_lanczos"):
        counted(verdict, name)
    for name in ("symbol_taps", "symbol_laurent", "edge_range", "plant_taps",
                 "_filter_taps", "symbol_error"):
        counted(qb.BlockQFilteredMap, name)
    counted(ss, "block_markov_parameters")
    counted(qb, "block_markov_parameters")
    counted(scipy.linalg, "lu_factor")           # norms.py calls it as sla.lu_factor
    cert = certify(T)
    # The allowance's scale is the window's (its taps' l1 norms): not even the filter's
    # closed-form taps or the plant's extension (tap_scale's work) are computed.
    assert calls == []
    assert cert.tolerances["composite_route"] == "window"
    assert cert.verdict == "monotonic" and cert.norm["dense"]["engine"] == "gram"
    assert cert.lower <= ref * (1 + 1e-12) and ref <= cert.upper
    assert cert.frequency_bound is None and cert.sup_bound is None


def test_the_composite_route_is_recorded_and_verification_takes_the_recorded_one():
    """A new certificate of a Q-filtered map records ``composite_route = "window"`` and
    verifies. The same certificate with the field removed and its hash recomputed claims
    the scale of before (``tap_scale``): verification recomputes with that scale and the
    dense tolerance disagrees (so verification does read the field). A value that is no
    scale is one clear error."""
    from liftedilc.certification.certificate import content_hash
    from liftedilc.errors import CertificateError

    T = _fresh_q_map(200, 0.6)
    cert = certify(T)
    assert cert.tolerances["composite_route"] == "window"
    assert verify_certificate(cert).ok
    d = cert.to_dict()
    del d["tolerances"]["composite_route"]
    d["certificate_sha256"] = content_hash(d)
    names = [m[0] for m in verify_certificate(d).mismatches]
    assert "norm.dense.tolerance" in names
    d = cert.to_dict()
    d["tolerances"]["composite_route"] = "fast"
    d["certificate_sha256"] = content_hash(d)
    with pytest.raises(CertificateError, match="composite_route = 'fast': certificates "
                                               "record 'window' or nothing"):
        verify_certificate(d)
    # The route before the field is its absence: written out, it is refused the same way.
    d["tolerances"]["composite_route"] = "taps"
    d["certificate_sha256"] = content_hash(d)
    with pytest.raises(CertificateError, match="composite_route = 'taps'"):
        verify_certificate(d)
    # A map without a composite matvec records nothing (its certificates are unchanged).
    assert "composite_route" not in certify(np.eye(3)).tolerances


def test_an_exact_inverse_certificate_of_before_verifies():
    """``T = Q (I - L P G) = 0`` exactly (plant 0.5/(z - 0.5), taps [2, -1], lead 0, a
    causal Q; written by liftedilc 9c337f1): its witness ratio ``||T v|| / ||v||`` is
    rounding (4.2e-17) and its recomputation another rounding (5.6e-17), both far inside
    the witness's allowance (1.2e-12): the same number. A ratio edited beyond the
    allowance is still a mismatch."""
    from liftedilc.certification.certificate import content_hash

    path = DATA / "certificate_exact_inverse_before.json"
    d = json.loads(path.read_text())
    assert d["witness"]["ratio"] < d["witness"]["allowance"]
    v = verify_certificate(path)
    assert v.ok, v.mismatches
    # The rule is used: the stored vector replayed gives another rounding-level ratio.
    from liftedilc.certification.certificate import Certificate, operator_from_record
    from liftedilc.certification.witness import rebuild_witness

    cert = Certificate.from_dict(d)
    rw = rebuild_witness(operator_from_record(cert.operator), dict(d["witness"]["generator"]),
                         cert.witness["vector"])
    assert rw.ratio != d["witness"]["ratio"] and rw.ratio < rw.allowance
    d["witness"]["ratio"] = 10 * d["witness"]["allowance"]
    d["certificate_sha256"] = content_hash(d)
    names = [m[0] for m in verify_certificate(d).mismatches]
    assert "witness.ratio" in names
