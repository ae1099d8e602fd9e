"""Structured Q-filtered maps and their certificate without a dense SVD.

References, independent of the structured code: the law's map assembled from dense
pieces (numpy), dense SVDs (numpy), and the law run trial by trial with
scipy.signal.lfilter (plant, forward filter, then the backward pass on the reversed
signal) and numpy convolution for L.
"""

import control as ct
import numpy as np
import pytest
import scipy.signal as sig
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from liftedilc import Toeplitz, certify, lift
from liftedilc.certification.sections import section_bound
from liftedilc.laws import FIRLaw
from liftedilc.laws.q_filtered import QFilteredLaw

DT = 1e-4


def _resonant(zeta: float, f_hz: float = 300.0):
    w = 2 * np.pi * f_hz
    return ct.c2d(ct.tf([w * w], [1, 2 * zeta * w, w * w]), DT)


def _unstable_closed_loop():
    """1/(s - 20) (open-loop unstable) under the stabilizing gain 200: the loop is stable."""
    P = ct.c2d(ct.tf([1.0], [1.0, -20.0]), DT)
    return ct.feedback(200.0 * P, 1)


def _q(order: int, cutoff: float):
    b, a = sig.butter(order, cutoff, fs=1 / DT)
    return ct.tf(b, a, DT)


def _dense_map(P, Q, taps, lead, N, zero_phase):
    n = N + lead
    Ge = lift(P, n).to_dense()[lead:]
    F = lift(Q, n, shift=0).to_dense()
    Qd = F.T @ F if zero_phase else F
    return Qd @ (np.eye(n) - FIRLaw(taps, lead, N).to_dense() @ Ge)


def _law_map(P, Q, taps, lead, N, zero_phase):
    law = QFilteredLaw(taps, lead, N, Q=Q, zero_phase=zero_phase)
    return law, law.trial_maps(lift(P, N + lead)).input


PLANTS = {"resonant zeta 0.05": _resonant(0.05), "resonant zeta 0.001": _resonant(0.001),
          "unstable, stabilized": _unstable_closed_loop()}


@pytest.mark.parametrize("taps", [[0.1, 0.6, 0.2, 0.05], [1.0], [0.5, 0.2]])
@pytest.mark.parametrize("zero_phase", [True, False])
@pytest.mark.parametrize("name", list(PLANTS))
def test_structured_map_is_the_dense_law_map(name, zero_phase, taps):
    """Also a pure advance (one tap, lead 2 > taps - 1): its transpose is a delay."""
    P, Q, taps, lead, N = PLANTS[name], _q(2, 200.0), np.asarray(taps), 2, 120
    _, T = _law_map(P, Q, taps, lead, N, zero_phase)
    assert T.kind == "q_filtered_map"
    D = _dense_map(P, Q, taps, lead, N, zero_phase)
    X = np.random.default_rng(3).standard_normal((N + lead, 4))
    assert_allclose(T.matvec(X), D @ X, rtol=0, atol=1e-12 * np.abs(D).max() * 10)
    assert_allclose(T.rmatvec(X), D.T @ X, rtol=0, atol=1e-12 * np.abs(D).max() * 10)
    assert_allclose(T.to_dense(), D, rtol=0, atol=1e-11 * np.abs(D).max())


@pytest.mark.parametrize("zero_phase", [True, False])
def test_structured_map_matches_the_law_run_in_the_time_domain(zero_phase):
    P, Q = PLANTS["resonant zeta 0.05"], _q(2, 200.0)
    taps, lead, N = np.array([0.1, 0.6, 0.2, 0.05]), 2, 150
    n = N + lead
    law, T = _law_map(P, Q, taps, lead, N, zero_phase)
    pn, pd = (np.ravel(v) for v in ct.tfdata(ct.tf(P))[:2])
    qn, qd = (np.ravel(v) for v in ct.tfdata(ct.tf(Q))[:2])
    u = np.random.default_rng(5).standard_normal(n)
    # One trial from u with zero reference: e = -y(1..) on the error window (shift 1).
    _, y = sig.dlsim((pn, pd, DT), np.concatenate([u, [0.0]]))
    e = -np.ravel(y)[1 + lead: 1 + n]
    v = u + np.convolve(taps, e)[:n]
    v = sig.lfilter(qn, qd, v)
    if zero_phase:
        v = sig.lfilter(qn, qd, v[::-1])[::-1]
    assert_allclose(T.matvec(u), v, rtol=0, atol=1e-11 * np.abs(v).max())
    assert_allclose(law.update(u, e), v, rtol=0, atol=1e-11 * np.abs(v).max())


@pytest.mark.parametrize("zero_phase", [True, False])
@pytest.mark.parametrize("lead", [0, 3])
def test_edge_terms_lie_in_the_edge_range(zero_phase, lead):
    """T_u - T_n(s), on the columns j >= lead, is in the span of edge_range() (dense)."""
    P, Q, N = PLANTS["resonant zeta 0.001"], _q(2, 300.0), 200
    taps = np.zeros(lead + 2)
    taps[max(lead - 1, 0)], taps[-1] = 0.6, 0.05
    _, T = _law_map(P, Q, taps, lead, N, zero_phase)
    n = N + lead
    E = T.to_dense() - Toeplitz(T.symbol_taps(), n - 1, n).to_dense()
    V = T.edge_range()
    R = E[:, lead:] - V @ (V.T @ E[:, lead:])
    assert np.abs(R).max() <= 1e-12 * max(np.abs(E).max(), 1.0)
    assert V.shape[1] <= (2 if zero_phase else 0) + lead


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(plant=st.sampled_from(list(PLANTS)), order=st.integers(1, 3),
       cutoff=st.floats(30.0, 1500.0), lead=st.integers(0, 4),
       gain=st.floats(0.05, 2.0), tail=st.floats(-0.3, 0.3), zero_phase=st.booleans(),
       N=st.integers(40, 260))
def test_section_bound_is_above_the_dense_norm(plant, order, cutoff, lead, gain, tail,
                                               zero_phase, N):
    taps = np.zeros(lead + 3)
    taps[max(lead - 1, 0)] = gain
    taps[-1] = tail * gain
    P, Q = PLANTS[plant], _q(order, cutoff)
    _, T = _law_map(P, Q, taps, lead, N, zero_phase)
    dense = np.linalg.norm(_dense_map(P, Q, taps, lead, N, zero_phase), 2)
    assume(np.isfinite(dense))
    b = section_bound(T)
    assert b.upper >= dense * (1 - 1e-12)
    # The complement bound on its own (not only the smallest of the bounds) is sound.
    assert b.complement >= dense * (1 - 1e-12)


@pytest.mark.parametrize("name", ["resonant zeta 0.05", "unstable, stabilized"])
def test_section_bound_is_tight_on_well_damped_designs(name):
    """Looseness (upper - dense norm) on designs whose edges add no gain: below 1e-2."""
    P, Q, lead, N = PLANTS[name], _q(2, 100.0), 3, 1500
    taps = np.zeros(lead + 2)
    taps[lead - 1], taps[-1] = 0.6, 0.05
    if name == "unstable, stabilized":
        taps *= 0.02
    _, T = _law_map(P, Q, taps, lead, N, True)
    dense = np.linalg.norm(T.to_dense(), 2)
    b = section_bound(T)
    assert dense <= b.upper <= dense + 1e-2


def test_certify_proves_a_q_filtered_map_at_N_1e4_without_a_dense_svd():
    P, Q, lead, N = PLANTS["resonant zeta 0.05"], _q(2, 100.0), 3, 10_000
    taps = np.zeros(lead + 2)
    taps[lead - 1], taps[-1] = 0.6, 0.05
    _, T = _law_map(P, Q, taps, lead, N, True)
    cert = certify(T)
    assert cert.verdict == "monotonic"
    assert cert.norm["dense"] is None
    assert "structured bound" in cert.norm["upper_method"]
    assert cert.lower <= cert.upper < 0.36


def _power_witness(T, steps=40):
    """``||T x|| / ||x||`` after power steps on ``T^T T``: a lower bound on ``||T||_2``
    from matvecs alone (independent of the bound's construction)."""
    x = np.random.default_rng(7).standard_normal(T.shape[0])
    for _ in range(steps):
        x = T.rmatvec(T.matvec(x))
        x /= np.linalg.norm(x)
    return float(np.linalg.norm(T.matvec(x)))


def _slow_design(N, zeta=0.001, gain=0.03, lead=3):
    """The slow design of the performance page (zero-phase 100 Hz Q, lead 3)."""
    taps = np.zeros(lead + 2)
    taps[lead - 1], taps[-1] = gain, 0.05 * gain / 0.6
    return _law_map(_resonant(zeta), _q(2, 100.0), taps, lead, N, True)[1]


def test_the_complement_bound_decides_a_lightly_damped_long_window():
    """zeta = 0.001 at N = 5000 (plant memory 1 / (zeta w Ts) ~ 5300 samples): the 2 x 2
    compression and the factor bound gave 1.021 here ("inconclusive", measured before this
    bound); the complement bound is below 1, above a power-iteration witness, and the
    dense norm decides the same design at N = 600 (dense SVD) the same way."""
    T = _slow_design(600)
    dense = np.linalg.norm(T.to_dense(), 2)
    b = section_bound(T)
    assert dense <= b.complement < 1.0 and dense <= b.upper
    T = _slow_design(5000)
    cert = certify(T)
    assert cert.verdict == "monotonic" and cert.norm["dense"] is None
    assert "complement bound" in cert.norm["upper_method"]
    lower = _power_witness(T)
    assert lower <= cert.upper < 0.98
    assert cert.upper - lower < 1e-2


def test_the_complement_bound_never_proves_a_map_above_one():
    """A design whose true norm exceeds 1 (gain 1.9: |1 - l g| > 1 past the resonance) is
    not called monotonic, and every bound is above a power-iteration witness (> 1)."""
    T = _slow_design(3000, zeta=0.001, gain=1.9)
    lower = _power_witness(T)
    assert lower > 1.0
    b = section_bound(T)
    assert b.upper >= lower and b.complement >= lower
    assert certify(T).verdict != "monotonic"


@pytest.mark.parametrize("delay", [0, 2])
def test_q_filtered_map_from_numbers_is_the_synthesis_window_map(delay):
    """The public constructor for finite-window acceptance equals the dense window map of
    the robust synthesis (built there from dense Toeplitz products)."""
    from liftedilc.laws.q_filtered import q_filtered_map
    from liftedilc.synthesis.robust_design import window_map
    P, Q, N, lead = PLANTS["resonant zeta 0.05"], _q(2, 200.0), 150, 2
    taps = np.array([0.1, 0.6, 0.2, 0.05])
    g = lift(P, N + lead).column
    T = q_filtered_map(taps, lead, Q, g, N, delay=delay)
    assert_allclose(T.to_dense(), window_map(taps, lead, Q, g, N, delay), rtol=0,
                    atol=1e-12)
    assert section_bound(T).upper >= np.linalg.norm(T.to_dense(), 2)


@pytest.mark.parametrize("order, cutoff", [(4, 15.0), (3, 4000.0)])
def test_ill_conditioned_filters_give_a_sound_bound_or_none(order, cutoff):
    """Q with poles at 0.9906 (4th order, 15 Hz at 10 kHz: an ill-conditioned Gramian) or
    near -1 (4 kHz): the bound is above the dense norm, or withdrawn with the reason, and
    certify's verdict agrees with the dense SVD's."""
    from liftedilc.errors import NumericalError
    P, N, lead = PLANTS["unstable, stabilized"], 400, 2
    taps = np.array([0.0, 0.02, 0.01, 0.0])
    Q = _q(order, cutoff)
    _, T = _law_map(P, Q, taps, lead, N, True)
    dense = np.linalg.norm(T.to_dense(), 2)
    try:
        b = section_bound(T)
        assert b.upper >= dense * (1 - 1e-12) and b.complement >= dense * (1 - 1e-12)
    except NumericalError as exc:
        assert "edge decomposition" in str(exc) or "realization" in str(exc)
    cert = certify(T, dense=False)
    assert cert.lower <= dense * (1 + 1e-9) and cert.upper >= dense * (1 - 1e-12)


# -- time-weighted maps (the no-reset certificate's D T D^-1) -------------------------------
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(plant=st.sampled_from(list(PLANTS)), order=st.integers(1, 3),
       cutoff=st.floats(30.0, 1500.0), lead=st.integers(0, 4),
       gain=st.floats(0.05, 2.0), zero_phase=st.booleans(), N=st.integers(40, 260),
       beta=st.sampled_from([1.0, 1.001, 1.003, 1.01, 1.02]))
def test_time_weighted_bound_is_above_the_dense_norm(plant, order, cutoff, lead, gain,
                                                     zero_phase, N, beta):
    """``D T D^-1`` (entries ``beta^(i - j) T_ij``, from the dense law map) is bounded by
    section_bound of :class:`TimeWeighted`; its matvecs are the dense ones."""
    from liftedilc.certification.sections import TimeWeighted
    taps = np.zeros(lead + 3)
    taps[max(lead - 1, 0)], taps[-1] = gain, 0.1 * gain
    P, Q = PLANTS[plant], _q(order, cutoff)
    _, T = _law_map(P, Q, taps, lead, N, zero_phase)
    n = N + lead
    i = np.arange(n)
    D = _dense_map(P, Q, taps, lead, N, zero_phase) * np.power(beta, i[:, None] - i[None, :])
    dense = np.linalg.norm(D, 2)
    assume(np.isfinite(dense))
    TD = TimeWeighted(T, beta)
    x = np.random.default_rng(1).standard_normal((n, 2))
    scale = np.abs(D).max() * n
    assert_allclose(TD.matvec(x), D @ x, rtol=0, atol=1e-11 * scale)
    assert_allclose(TD.rmatvec(x), D.T @ x, rtol=0, atol=1e-11 * scale)
    assert section_bound(TD).upper >= dense * (1 - 1e-12)


# -- certificates of structured maps are re-checkable -------------------------------------
def _saved_q_certificate(tmp_path, N=3000):
    P, Q, lead = PLANTS["unstable, stabilized"], _q(2, 200.0), 2
    taps = np.array([0.0, 0.02, 0.01, 0.0])
    _, T = _law_map(P, Q, taps, lead, N, True)
    cert = certify(T)
    return T, cert, cert.save(tmp_path / "q.json")


def test_a_q_filtered_certificate_verifies_without_the_operator(tmp_path):
    """N = 3000: no dense matrix stored (O(N) numbers), the map rebuilt bit for bit."""
    import json

    from liftedilc.certification import operator_from_record, verify_certificate
    T, cert, path = _saved_q_certificate(tmp_path)
    assert cert.verdict == "monotonic" and cert.operator["stored"]
    assert path.stat().st_size < 100_000                     # the dense map: 72 MB
    assert "column" not in cert.operator["data"]             # = the realization's response
    rebuilt = operator_from_record(cert.operator)
    x = np.random.default_rng(0).standard_normal(T.shape[0])
    assert np.array_equal(rebuilt.matvec(x), T.matvec(x))
    assert np.array_equal(rebuilt.rmatvec(x), T.rmatvec(x))
    v = verify_certificate(path)
    assert v.ok, v.report()
    # Tamper with one learning tap (hashes left stale, then recomputed): never verifies.
    from liftedilc.certification.certificate import (
        _decode,
        _encode,
        _operator_hash,
        content_hash,
    )
    enc = json.loads(path.read_text())
    data = _decode(enc["operator"]["data"])
    data["taps"] = data["taps"].copy()
    data["taps"][1] *= 1.5
    enc["operator"]["data"] = _encode(data)
    path.write_text(json.dumps(enc))
    assert not verify_certificate(path).ok
    enc["operator"]["sha256"] = _operator_hash("q_filtered_map", enc["N"], data)
    enc["certificate_sha256"] = content_hash(enc)
    path.write_text(json.dumps(enc))
    assert not verify_certificate(path).ok


def test_a_corrupted_q_filtered_record_is_refused():
    from liftedilc.certification import operator_from_record
    from liftedilc.errors import CertificateError
    P, Q = PLANTS["resonant zeta 0.05"], _q(1, 200.0)
    _, T = _law_map(P, Q, np.array([0.1, 0.5]), 1, 60, False)
    rec = {"kind": "q_filtered_map", "N": 61, "data": T.record_data()}
    assert np.array_equal(operator_from_record(rec).to_dense(), T.to_dense())
    # A delayed plant's column is not its realization's response: stored, and rebuilt.
    from liftedilc.laws.q_filtered import q_filtered_map
    Td = q_filtered_map([0.1, 0.5], 1, Q, lift(P, 61).column, 60, delay=2)
    rd = {"kind": "q_filtered_map", "N": 61, "data": Td.record_data()}
    assert "column" in rd["data"]
    assert np.array_equal(operator_from_record(rd).to_dense(), Td.to_dense())
    for key, bad in (("zero_phase", "yes"), ("column", [1.0, 2.0]),
                     ("filter_column", np.ones(5))):
        with pytest.raises(CertificateError, match="corrupted operator section"):
            operator_from_record({**rec, "data": {**rec["data"], key: bad}})


def test_scenario_certificates_use_certify_s_choice_and_say_what_decides():
    """certify_model: a Q-filtered scenario map is certified as the structured map (at
    N <= DENSE_AUTO_MAX_N also by the dense SVD, certify's own choice), not densified; a
    map without an upper bound gets a note naming the dense check that would decide."""
    import dataclasses

    from scipy.sparse.linalg import LinearOperator

    from liftedilc.scenario.build import build_model, certify_model
    from liftedilc.scenario.schema import parse_generic
    sc = parse_generic({
        "plant": {"num": [64.0], "den": [1.0, 8.0, 64.0]},
        "law": {"type": "q-filtered", "taps": [0.0, 0.1, 0.3, 0.3, 0.1], "lead": 2,
                "q_cutoff": 5.0, "q_order": 1, "zero_phase": True},
        "trial": {"N": 300, "dt": 0.01}, "reference": {"type": "step", "amplitude": 1.0}},
        source="test.toml")
    model = build_model(sc)
    cert = certify_model(model)
    assert cert.kind == "q_filtered_map" and cert.operator["stored"]
    assert cert.norm["dense"] is not None                       # N + lead = 302 <= 1000
    dense = np.linalg.norm(model.T.to_dense(), 2)
    assert cert.lower <= dense <= cert.upper
    # A matrix-free map with no structure above the auto limit: no upper bound of its own,
    # so the dense SVD decides it up to DENSE_DECIDE_MAX_N (||0.5 I|| = 0.5), and above
    # that a note names the dense check that would.
    from liftedilc.certification.tolerances import DENSE_DECIDE_MAX_N

    def half(n):
        return LinearOperator((n, n), matvec=lambda x: 0.5 * np.ravel(x),
                              rmatvec=lambda x: 0.5 * np.ravel(x), dtype=float)
    decided = certify_model(dataclasses.replace(model, T=half(1200)))
    assert decided.verdict == "monotonic" and decided.lower <= 0.5 <= decided.upper
    assert any("the dense SVD was computed (N = 1200" in n for n in decided.notes)
    n = DENSE_DECIDE_MAX_N + 1
    odd = certify_model(dataclasses.replace(model, T=half(n)))
    assert odd.verdict == "inconclusive"
    assert f"decisive: the dense SVD of the {n} x {n} map" in odd.notes[-1]


# -- block (MIMO) Q-filtered maps ---------------------------------------------------------
MIX = np.array([[1.0, 0.3], [0.2, 1.0]])


def _two_channel(P1, P2):
    """``diag(P1, P2) @ MIX``: two coupled channels (inputs mixed)."""
    S = ct.append(ct.ss(P1), ct.ss(P2))
    return ct.ss(S.A, S.B @ MIX, S.C, S.D @ MIX, DT)


MIMO_PLANTS = {
    "first order, coupled": lambda: _two_channel(ct.c2d(ct.tf([1.0], [1e-3, 1.0]), DT),
                                                 ct.c2d(ct.tf([1.0], [2e-3, 1.0]), DT)),
    "resonant zeta 0.05, coupled": lambda: _two_channel(_resonant(0.05),
                                                        ct.c2d(ct.tf([1.0], [1e-3, 1.0]), DT)),
    "unstable, stabilized, coupled": lambda: _two_channel(_unstable_closed_loop(),
                                                          _unstable_closed_loop()),
}


def _mimo_taps(lead, gain):
    taps = np.zeros((lead + 3, 2, 2))
    taps[max(lead - 1, 0)] = gain * np.linalg.inv(MIX)
    taps[-1] = 0.1 * gain * np.eye(2)
    return taps


def _dense_mimo_map(P, Fq, taps, lead, N, zero_phase):
    """``Q (I - L P G)`` from dense numpy pieces (time-major, 2 channels)."""
    n = N + lead
    G = lift(P, n).to_dense()
    F1 = lift(Fq, n, shift=0).to_dense()
    F = np.kron(F1, np.eye(2))                     # diag filter, time-major
    Qd = F.T @ F if zero_phase else F
    Lband = np.zeros((2 * n, 2 * n))
    for t in range(n):
        for s in range(n):
            j = t - s + lead
            if 0 <= j < taps.shape[0]:
                Lband[2 * t:2 * t + 2, 2 * s:2 * s + 2] = taps[j]
    PG = G.copy()
    PG[:2 * lead] = 0.0
    return Qd @ (np.eye(2 * n) - Lband @ PG)


def _mimo_law_map(P, Fq, taps, lead, N, zero_phase):
    law = QFilteredLaw(taps, lead, N, Q=ct.append(ct.ss(Fq), ct.ss(Fq)), zero_phase=zero_phase)
    return law, law.trial_maps(lift(P, N + lead)).input


@pytest.mark.parametrize("zero_phase", [True, False])
@pytest.mark.parametrize("name", list(MIMO_PLANTS))
def test_block_map_is_the_dense_law_map_and_the_time_domain_run(name, zero_phase):
    from liftedilc.laws._qmap_block import BlockQFilteredMap
    P, Fq, lead, N = MIMO_PLANTS[name](), _q(2, 300.0), 2, 60
    taps = _mimo_taps(lead, 0.5)
    law, T = _mimo_law_map(P, Fq, taps, lead, N, zero_phase)
    assert isinstance(T, BlockQFilteredMap) and T.blocks == (2, 2)
    D = _dense_mimo_map(P, Fq, taps, lead, N, zero_phase)
    X = np.random.default_rng(3).standard_normal((D.shape[0], 3))
    atol = 1e-12 * np.abs(D).max() * 10
    assert_allclose(T.matvec(X), D @ X, rtol=0, atol=atol)
    assert_allclose(T.rmatvec(X), D.T @ X, rtol=0, atol=atol)
    # The law run sample by sample: state-space plant, per-channel lfilter for Q.
    n = N + lead
    u = np.random.default_rng(5).standard_normal((n, 2))
    A, B, C, Dm = (np.asarray(M, float) for M in (P.A, P.B, P.C, P.D))
    x, y = np.zeros(A.shape[0]), np.zeros((n + 1, 2))
    for t in range(n + 1):
        ut = u[t] if t < n else np.zeros(2)
        y[t] = C @ x + Dm @ ut
        x = A @ x + B @ ut
    e = -y[1 + lead:1 + n]                               # error window (shift 1)
    v = u.copy()
    for t in range(n):
        for j in range(taps.shape[0]):
            if 0 <= t - j < N:
                v[t] += taps[j] @ e[t - j]
    qn, qd = (np.ravel(a) for a in ct.tfdata(ct.tf(Fq))[:2])
    v = sig.lfilter(qn, qd, v, axis=0)
    if zero_phase:
        v = sig.lfilter(qn, qd, v[::-1], axis=0)[::-1]
    assert_allclose(T.matvec(u.ravel()), v.ravel(), rtol=0, atol=1e-11 * np.abs(v).max())


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(plant=st.sampled_from(list(MIMO_PLANTS)), order=st.integers(1, 3),
       cutoff=st.floats(30.0, 1500.0), lead=st.integers(0, 4), gain=st.floats(0.05, 1.5),
       zero_phase=st.booleans(), N=st.integers(20, 120))
def test_block_section_bound_is_above_the_dense_norm(plant, order, cutoff, lead, gain,
                                                     zero_phase, N):
    P, Fq = MIMO_PLANTS[plant](), _q(order, cutoff)
    taps = _mimo_taps(lead, gain)
    _, T = _mimo_law_map(P, Fq, taps, lead, N, zero_phase)
    dense = np.linalg.norm(_dense_mimo_map(P, Fq, taps, lead, N, zero_phase), 2)
    assume(np.isfinite(dense))
    b = section_bound(T)
    assert b.upper >= dense * (1 - 1e-12) and b.complement >= dense * (1 - 1e-12)


def test_certify_proves_a_block_q_filtered_map_at_N_4000_without_a_dense_svd():
    P, Fq, lead = MIMO_PLANTS["first order, coupled"](), _q(2, 300.0), 1
    taps = _mimo_taps(lead, 0.5)
    _, T = _mimo_law_map(P, Fq, taps, lead, 400, True)
    dense = np.linalg.norm(T.to_dense(), 2)
    b = section_bound(T)
    assert dense <= b.upper <= dense + 0.05                      # N = 400: dense check
    _, T = _mimo_law_map(P, Fq, taps, lead, 4000, True)
    cert = certify(T)                                          # 8002 x 8002
    assert cert.verdict == "monotonic" and cert.norm["dense"] is None
    assert "structured bound" in cert.norm["upper_method"]
    assert cert.lower <= cert.upper < 1.0


def test_a_block_q_filtered_certificate_verifies_without_the_operator(tmp_path):
    import json

    from liftedilc.certification import verify_certificate
    from liftedilc.certification.certificate import _decode, _encode
    P, Fq, lead = MIMO_PLANTS["unstable, stabilized, coupled"](), _q(2, 300.0), 1
    _, T = _mimo_law_map(P, Fq, 0.1 * _mimo_taps(lead, 0.5), lead, 1500, True)
    cert = certify(T)
    assert cert.verdict == "monotonic" and cert.operator["stored"]
    assert cert.blocks == (2, 2)
    path = cert.save(tmp_path / "qb.json")
    v = verify_certificate(path)
    assert v.ok, v.report()
    enc = json.loads(path.read_text())
    data = _decode(enc["operator"]["data"])
    data["taps"] = data["taps"].copy()
    data["taps"][0, 0, 1] += 0.01
    enc["operator"]["data"] = _encode(data)
    path.write_text(json.dumps(enc))
    assert not verify_certificate(path).ok


def test_a_rescaled_filter_realization_keeps_its_structured_bound():
    # The same Q in a realization whose second state is scaled by 1e-8: the edge range must
    # not lose a direction (before: the probe refused the bound, upper = inf above the
    # dense limit). Reference: the dense norm of the same map.
    from liftedilc.laws.q_filtered import q_filtered_map

    dt, w = 1e-4, 2 * np.pi * 300
    P = ct.c2d(ct.tf([w * w], [1, 2 * 0.05 * w, w * w]), dt)
    b, a = sig.butter(2, 100, fs=1 / dt)
    F0 = ct.ss(ct.tf(b, a, dt))
    lead, N = 3, 1200
    taps = np.zeros(lead + 2)
    taps[lead - 1], taps[-1] = 0.6, 0.05
    g = np.asarray(lift(P, N + lead).column, float)
    Tm = np.diag([1.0, 1e-8])
    F = ct.ss(np.linalg.solve(Tm, F0.A @ Tm), np.linalg.solve(Tm, F0.B), F0.C @ Tm, F0.D, dt)
    bounds = [section_bound(q_filtered_map(taps, lead, f, g, N)).upper for f in (F0, F)]
    dense = np.linalg.norm(q_filtered_map(taps, lead, F0, g, N).to_dense(), 2)
    assert np.all(np.isfinite(bounds)) and min(bounds) >= dense
    assert abs(bounds[1] - bounds[0]) <= 1e-6 * bounds[0]
