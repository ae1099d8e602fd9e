"""The Q-filtered map's computed-once values and its dense matrix.

``tap_scale``, the filter taps, ``symbol_error`` and the record are computed once per map
(it is immutable): the kept values must equal a fresh computation. ``to_dense`` (the
matvec of the identity, with the short learning band summed by blocks) and
``to_dense_sections`` (the plant's section from its column) must equal an
independent dense assembly (``scipy.linalg.toeplitz`` pieces in extended precision) and a
time-domain run (``scipy.signal.lfilter``) within the matvec allowance per column that the
dense certificate adds (``_operator.structured_allowance``).
"""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as sig
from hypothesis import given, settings
from hypothesis import strategies as st

from liftedilc import lift
from liftedilc.certification._operator import structured_allowance
from liftedilc.laws._qmap_block import block_band
from liftedilc.laws.q_filtered import QFilteredLaw

DT = 1e-4
LEAD = 3


def _plant(stable: bool = True):
    """A 300 Hz resonance (stable) or, open-loop unstable, a pole at 1.002 (the map is the
    lifted operator of the trial; ILC acts on it whatever its stability)."""
    if stable:
        w = 2 * np.pi * 300.0
        return ct.c2d(ct.tf([w * w], [1, 2 * 0.05 * w, w * w]), DT)
    return ct.tf([0.02, 0.01], [1.0, -1.002], DT)


def _taps(gain: float = 0.6) -> np.ndarray:
    taps = np.zeros(LEAD + 2)
    taps[LEAD - 1], taps[-1] = gain, 0.05 * gain / 0.6
    return taps


def _qmap(N: int, zero_phase: bool = True, stable: bool = True):
    P = _plant(stable)
    b, a = sig.butter(2, 100.0, fs=1 / DT)
    law = QFilteredLaw(_taps(), LEAD, N, Q=ct.tf(b, a, DT), zero_phase=zero_phase)
    return law.trial_maps(lift(P, N + LEAD)).input, P, (b, a)


def _block_qmap(N: int, lead: int = 1):
    mix = np.array([[1.0, 0.3], [0.2, 1.0]])
    S = ct.append(ct.ss(ct.c2d(ct.tf([1.0], [1e-3, 1.0]), DT)),
                  ct.ss(ct.c2d(ct.tf([1.0], [2e-3, 1.0]), DT)))
    P = ct.ss(S.A, S.B @ mix, S.C, S.D @ mix, DT)
    b, a = sig.butter(2, 300.0, fs=1 / DT)
    Fq = ct.ss(ct.tf(b, a, DT))
    taps = np.zeros((lead + 3, 2, 2))
    taps[lead - 1], taps[-1] = 0.5 * np.linalg.inv(mix), 0.05 * np.eye(2)
    law = QFilteredLaw(taps, lead, N, Q=ct.append(Fq, Fq), zero_phase=True)
    return law.trial_maps(lift(P, N + lead)).input


def _maps():
    return [_qmap(30)[0], _qmap(30, zero_phase=False)[0], _qmap(30, stable=False)[0],
            _block_qmap(20)]


@pytest.mark.parametrize("k", range(4))
def test_kept_values_equal_fresh_computations(k):
    T = _maps()[k]
    J = T._q_count()
    q = T._filter_taps(J)
    assert q is T._filter_taps(J)                     # kept, not recomputed
    assert not q.flags.writeable
    np.testing.assert_array_equal(q, T._filter_taps_fresh(J))
    # tap_scale takes its l1 norms from Markov parameters by doubling: the sequential
    # recursion's taps to rounding.
    assert T.tap_scale() == pytest.approx(T._tap_scale_of(T._filter_taps_fresh(J)),
                                          rel=1e-12)
    assert T.symbol_error() == T._symbol_error_fresh()
    # A second, untouched map of the same law: the same record, the same scale.
    U = _maps()[k]
    first = T.record_data()
    second = U.record_data()
    assert first.keys() == second.keys()
    for key in first:
        np.testing.assert_array_equal(np.asarray(first[key]), np.asarray(second[key]))
    assert T.record_data().keys() == first.keys()
    assert U.tap_scale() == T.tap_scale()


def _impulse(num, den, n: int) -> np.ndarray:
    return sig.lfilter(num, den, np.r_[1.0, np.zeros(n - 1)])


@pytest.mark.parametrize("N,zero_phase,stable,cutoff", [
    (30, True, True, 100.0), (200, True, True, 100.0), (30, False, True, 100.0),
    (30, True, False, 100.0), (300, True, True, 5.0), (1000, True, True, 100.0)])
def test_tap_scale_equals_l1_norms_from_a_time_domain_run(N, zero_phase, stable, cutoff):
    """``tap_scale = ||q||_1 (1 + ||l||_1 ||g||_1)`` (times 2 for zero phase) against the
    filter's and the plant's impulse responses by ``scipy.signal.lfilter``: ``q`` the
    autocorrelation of a response long enough for its tail to vanish in float64 (zero
    phase) or the window's response (causal), ``g`` the plant's response over as many taps
    as the map extends it (a 5 Hz filter: slowly decaying taps over thousands of samples)."""
    P = _plant(stable)
    b, a = sig.butter(2, cutoff, fs=1 / DT)
    law = QFilteredLaw(_taps(), LEAD, N, Q=ct.tf(b, a, DT), zero_phase=zero_phase)
    T = law.trial_maps(lift(P, N + LEAD)).input
    J, M = T._q_count(), T.plant_taps().shape[0]
    if zero_phase:
        f = _impulse(b, a, 40 * J)
        q = np.correlate(f, f, mode="full")[f.size - 1:f.size - 1 + J]
    else:
        q = _impulse(b, a, T.n)
    num, den = np.asarray(P.num[0][0], float), np.asarray(P.den[0][0], float)
    g = _impulse(num, den, M)          # the lifted column: h_1 h_2 ... (as below)
    ref = np.sum(np.abs(q)) * (2 if zero_phase else 1) * (
        1 + np.sum(np.abs(_taps())) * np.sum(np.abs(g)))
    # A rounding-allowance scale (the allowances carry a factor 100): the l1 norms of the
    # map's truncated taps agree with the time-domain ones to 1.2e-10 on the slow 5 Hz
    # filter (the truncation), far below what the allowance needs.
    assert T.tap_scale() == pytest.approx(ref, rel=1e-9)


def test_record_check_matches_the_realization():
    T, _, _ = _qmap(30)
    data = T.record_data()
    for prefix, op in (("", T.G), ("filter_", T.F)):
        stored = not np.array_equal(np.asarray(op.realization.markov(op.N), float).ravel(),
                                    np.asarray(op.column, float))
        assert (prefix + "column" in data) == stored


def test_a_realization_keeps_its_markov_parameters_while_its_matrices_stay():
    """``Realization.markov`` keeps its result per length (the record check of a lifted
    column asks lift's numbers again): the same numbers as a time-domain run, a new array
    each call, recomputed when a matrix changes in place, not pickled."""
    import pickle

    T, P, (b, a) = _qmap(30)
    real, n = T.F.realization, T.F.N
    first = real.markov(n)
    np.testing.assert_allclose(first, _impulse(b, a, n), rtol=0, atol=1e-14)
    assert np.array_equal(first, T.F.column)             # lift's column, bit for bit
    first[:] = 0.0                                       # the caller's copy
    again = real.markov(n)
    assert np.array_equal(again, T.F.column) and again.flags.writeable
    assert "_markov_memo" not in pickle.loads(pickle.dumps(real)).__dict__
    A = real.A.copy()
    real.A[...] = 0.5 * A
    try:
        halved = real.markov(n)
        assert not np.array_equal(halved, T.F.column)
        np.testing.assert_allclose(halved[2], 0.5 * T.F.column[2], rtol=1e-12)
    finally:
        real.A[...] = A
    assert np.array_equal(real.markov(n), T.F.column)
    # A lifted map's record keeps no column (both are their realizations' responses).
    assert "column" not in T.record_data() and "filter_column" not in T.record_data()


def _toeplitz(col: np.ndarray, dtype=np.longdouble) -> np.ndarray:
    return sla.toeplitz(np.asarray(col, dtype), np.zeros(col.size, dtype))


def _band_dense(taps: np.ndarray, lead: int, n: int, dtype=np.longdouble) -> np.ndarray:
    """``L[t, s] = taps[t + lead - s]`` (zero outside the taps)."""
    d = np.arange(n)[:, None] + lead - np.arange(n)[None, :]
    ok = (d >= 0) & (d < taps.size)
    return np.where(ok, np.asarray(taps, dtype)[np.clip(d, 0, taps.size - 1)], 0)


@pytest.mark.parametrize("zero_phase,stable", [(True, True), (False, True), (True, False)])
def test_to_dense_equals_a_dense_assembly_and_a_time_domain_run(zero_phase, stable):
    T, P, (b, a) = _qmap(40, zero_phase, stable)
    n = T.n
    D = T.to_dense()
    allowance = structured_allowance(T)
    # Dense assembly in extended precision from the factors' columns.
    G = _toeplitz(T.G.column)
    G[:LEAD] = 0
    F = _toeplitz(T.F.column)
    Q = F.T @ F if zero_phase else F
    ref = Q @ (np.eye(n, dtype=np.longdouble) - _band_dense(_taps(), LEAD, n) @ G)
    err = np.sqrt(np.sum((D - ref).astype(float) ** 2, axis=0))
    assert np.max(err) <= allowance, (np.max(err), allowance)
    # The dense bound's matrix of new certificates (the plant's section from its column):
    # within the same allowance per column.
    S = T.to_dense_sections()
    err = np.sqrt(np.sum((S - ref).astype(float) ** 2, axis=0))
    assert np.max(err) <= allowance, (np.max(err), allowance)
    # Time domain: each column is a trial with an impulse input, simulated by lfilter.
    num, den = np.asarray(P.num[0][0], float), np.asarray(P.den[0][0], float)
    eye = np.eye(n)
    y = sig.lfilter(num, den, eye, axis=0)
    np.testing.assert_allclose(y[:, 0], T.G.column, rtol=0, atol=1e-12)
    y[:LEAD] = 0
    z = eye - _band_dense(_taps(), LEAD, n, float) @ y
    u = sig.lfilter(b, a, z, axis=0)
    if zero_phase:
        u = sig.lfilter(b, a, u[::-1], axis=0)[::-1]
    scale = np.max(np.abs(u))
    np.testing.assert_allclose(D, u, rtol=0, atol=1e-12 * scale)


def test_block_to_dense_equals_a_dense_assembly():
    T = _block_qmap(20)
    n, m = T.n, T.m
    D = T.to_dense()

    def blocks(H):
        """Block lower-triangular ``n m x n m`` from ``(n, p, m)`` Markov blocks."""
        p, q = H.shape[1:]
        out = np.zeros((n * p, n * q), np.longdouble)
        for t in range(n):
            for s in range(t + 1):
                out[t * p:(t + 1) * p, s * q:(s + 1) * q] = H[t - s]
        return out

    G = blocks(np.asarray(T.G.markov, float))
    G[:T.lead * T.p] = 0
    L = np.zeros((n * m, n * T.p), np.longdouble)
    for t in range(n):
        for s in range(n):
            j = t + T.lead - s
            if 0 <= j < T.taps.shape[0]:
                L[t * m:(t + 1) * m, s * T.p:(s + 1) * T.p] = T.taps[j]
    F = blocks(np.asarray(T.F.markov, float))
    ref = F.T @ F @ (np.eye(n * m, dtype=np.longdouble) - L @ G)
    err = np.sqrt(np.sum((D - ref).astype(float) ** 2, axis=0))
    assert np.max(err) <= structured_allowance(T)


def test_to_dense_is_the_identity_matvec_bit_for_bit():
    """A certificate's dense bound is recomputed on verification to the last digits of
    ``upper - s_1``: the dense matrix must be the matvec's, bit for bit."""
    for T in _maps():
        np.testing.assert_array_equal(T.to_dense(), T.matvec(np.eye(T.shape[0])))


@pytest.mark.parametrize("K,n,cols", [(1, 7, 6), (5, 40, 6), (15, 30, 6), (16, 40, 6),
                                      (5, 3, 6), (5, 300, 250), (7, 301, 1)])
def test_short_scalar_bands_equal_numpy_convolve(K, n, cols):
    """Also across the loop's blocks of rows (250 columns: blocks of 131 rows)."""
    rng = np.random.default_rng(K * 100 + n)
    taps = rng.standard_normal(K)
    X = rng.standard_normal((n, 1, cols))
    for lead in (0, 2, K + 1, -1):
        out = block_band(taps[:, None, None], lead, X)
        ref = np.zeros((n, cols))
        for c in range(cols):
            full = np.convolve(taps, X[:, 0, c])
            full = np.concatenate([np.zeros(max(-lead, 0)), full])[max(lead, 0):]
            ref[:full.size if full.size < n else n, c] = full[:n]
        # Both sum the same K products: within gamma_K of sum |taps| |x|.
        bound = 2 * K * np.finfo(float).eps * np.sum(np.abs(taps)) * np.max(np.abs(X))
        np.testing.assert_allclose(out[:, 0, :], ref, rtol=0, atol=bound)


def test_band_loop_is_the_convolve_route_bit_for_bit(monkeypatch):
    """Certificates made with the per-column ``np.convolve`` route re-verify: the blocked
    loop sums the same products in the same order (sequential dot products below 16
    terms)."""
    import liftedilc.laws._qmap_block as qb

    maps = _maps() + [_qmap(300)[0]]
    new = [T.to_dense() for T in maps]
    monkeypatch.setattr(qb, "LOOP_BAND_TAPS", 0)
    for T, D in zip(maps, new, strict=True):
        np.testing.assert_array_equal(D, T.to_dense())


# -- the window scale of the matvec allowance (certificates since the field) ---------------
def _section_norms(T) -> tuple[float, float, float]:
    """Spectral norms of the window's sections, dense: ``||F_n||``, ``||L||``, ``||P G_n||``
    (numpy, no library code)."""
    n = T.n
    F = sla.toeplitz(T.F.column, np.zeros(n))
    G = sla.toeplitz(T.G.column, np.zeros(n))
    G[:T.lead] = 0
    L = _band_dense(np.asarray(T.taps, float), T.lead, n, float)
    return tuple(float(np.linalg.norm(M, 2)) for M in (F, L, G))


@settings(max_examples=40, deadline=None)
@given(N=st.integers(8, 120), lead=st.integers(0, 4), zero_phase=st.booleans(),
       stable=st.booleans(), cutoff=st.sampled_from([5.0, 100.0, 1000.0]),
       gain=st.sampled_from([1e-3, 0.6, 5.0]), seed=st.integers(0, 2**16))
def test_window_scale_bounds_the_stages_and_the_matvec_rounding(N, lead, zero_phase, stable,
                                                                cutoff, gain, seed):
    """``window_scale`` is at least the product of the sections' spectral norms that the
    matvec's stages see (dense numpy), and one matvec and one transposed matvec of a random
    vector are within the allowance it gives of an extended-precision product of the dense
    sections (``scipy.linalg.toeplitz`` pieces in ``longdouble``), stable and open-loop
    unstable plants, both Q kinds, leads 0-4, learning gains from 1e-3 to 5."""
    rng = np.random.default_rng(seed)
    P = _plant(stable)
    b, a = sig.butter(2, cutoff, fs=1 / DT)
    taps = gain * rng.standard_normal(lead + 2)
    law = QFilteredLaw(taps, lead, N, Q=ct.tf(b, a, DT), zero_phase=zero_phase)
    T = law.trial_maps(lift(P, N + lead)).input
    f, ln, g = _section_norms(T)
    k = 2 if zero_phase else 1
    assert T.window_scale() >= f ** k * (1 + ln * g) * (1 - 1e-12)
    n = T.n
    G = _toeplitz(T.G.column)
    G[:lead] = 0
    F = _toeplitz(T.F.column)
    Q = F.T @ F if zero_phase else F
    ref = Q @ (np.eye(n, dtype=np.longdouble) - _band_dense(taps, lead, n) @ G)
    x = rng.standard_normal(n)
    allowance = structured_allowance(T) * np.linalg.norm(x)
    err = np.linalg.norm((T.matvec(x) - ref @ x.astype(np.longdouble)).astype(float))
    err_t = np.linalg.norm((T.rmatvec(x) - ref.T @ x.astype(np.longdouble)).astype(float))
    assert max(err, err_t) <= allowance, (err, err_t, allowance)
    # The dense matrix of the "window" route, column by column (unit columns).
    cols = np.sqrt(np.sum((T.to_dense_sections() - ref).astype(float) ** 2, axis=0))
    assert np.max(cols) <= structured_allowance(T), (np.max(cols), structured_allowance(T))


def test_window_scale_needs_no_filter_recursion_or_plant_extension(monkeypatch):
    """The window scale is read from the taps the map holds: the filter's closed-form taps,
    the extended plant and every Markov recursion stay untouched (they are what made the
    dense certificate of a fresh map at N = 200 cost 1.5 times the dense SVD)."""
    import liftedilc.laws._qmap_block as qb

    T, _, _ = _qmap(200)
    for name in ("plant_taps", "_filter_taps", "_forward_realization"):
        monkeypatch.setattr(qb.BlockQFilteredMap, name,
                            lambda *a, _n=name, **k: pytest.fail(f"{_n} called"))
    monkeypatch.setattr(qb, "block_markov_parameters",
                        lambda *a, **k: pytest.fail("block_markov_parameters called"))
    assert structured_allowance(T) > 0


def _conv_ld(h: np.ndarray, x: np.ndarray) -> np.ndarray:
    """First ``len(x)`` samples of ``h * x`` in extended precision (numpy's direct sums)."""
    return np.convolve(np.asarray(h, np.longdouble), np.asarray(x, np.longdouble))[:x.size]


@pytest.mark.parametrize("zero_phase", [False, True])
def test_matvec_above_the_recursion_length_stays_within_the_allowance(zero_phase):
    """From ``RECURSION_MIN_N`` samples the operators' own ``"auto"`` matvec runs a
    second-order-section recursion whose rounding is not bounded by ``eps ||h||_1``: on two
    real 1.6 Hz poles (dt = 1e-4) its plant stage alone is off by ~3e-10 against ~3e-16 by
    convolution. The map applies its sections by convolution at every n, so one matvec
    and one transposed matvec at n = 4201 stay within the allowance of an
    extended-precision run of the stages (``numpy.convolve`` on ``longdouble``; a reviewer
    measured 4x the allowance before)."""
    from liftedilc.operators.convolution import RECURSION_MIN_N

    P = ct.c2d(ct.tf([(2 * np.pi * 1.6) ** 2], np.polymul([1, 2 * np.pi * 1.6],
                                                          [1, 2 * np.pi * 1.6])), DT)
    b, a = sig.butter(2, 2.0, fs=1 / DT)
    taps, lead, N = np.array([0.5, 0.05]), 1, 4200
    T = QFilteredLaw(taps, lead, N, Q=ct.tf(b, a, DT), zero_phase=zero_phase).trial_maps(
        lift(P, N + lead)).input
    n = T.n
    assert n >= RECURSION_MIN_N and T.G.realization is not None
    g, f = np.asarray(T.G.column), np.asarray(T.F.column)
    x = np.random.default_rng(5).standard_normal(n)
    # The stages in extended precision: y = P G x, z = x - L y, u = F z (then F^T u).
    y = _conv_ld(g, x)
    y[:lead] = 0
    z = np.asarray(x, np.longdouble) - _band_dense(taps, lead, n) @ y
    u = _conv_ld(f, z)
    if zero_phase:
        u = _conv_ld(f, u[::-1])[::-1]
    allowance = structured_allowance(T) * np.linalg.norm(x)
    err = float(np.linalg.norm((T.matvec(x) - u).astype(float)))
    assert err <= allowance, (err, allowance)
    # The transposed map's stages: a = Q^T x, b = L^T a (rows before the window zeroed),
    # T^T x = a - G^T b.
    # (Q^T = F^T for a causal Q, Q^T = F^T F = Q for zero phase.)
    a_ = _conv_ld(f, x) if zero_phase else np.asarray(x, np.longdouble)
    a_ = _conv_ld(f, a_[::-1])[::-1]
    bb = _band_dense(taps, lead, n).T @ a_
    bb[:lead] = 0
    ref_t = a_ - _conv_ld(g, bb[::-1])[::-1]
    err_t = float(np.linalg.norm((T.rmatvec(x) - ref_t).astype(float)))
    assert err_t <= allowance, (err_t, allowance)
    # Not vacuous: the recursion route of the plant stage rounds far above its convolution.
    stage = float(np.linalg.norm((T.G.matvec(x) - _conv_ld(g, x)).astype(float)))
    assert stage > 1e3 * float(np.linalg.norm(
        (T.G.matvec(x, method="convolution") - _conv_ld(g, x)).astype(float)))
