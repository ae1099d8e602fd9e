"""MIMO lifting against independent time-domain references (scipy dlsim, python-control)."""

import warnings

import control as ct
import numpy as np
import pytest
import scipy.signal as sig

from liftedilc import CausalToeplitz, lift
from liftedilc.errors import (
    DimensionError,
    MarkovTruncationWarning,
    NotSISOError,
    NumericalError,
    ParameterError,
    SingularMarkovError,
)
from liftedilc.lifting import LiftedBlockSystem, LiftedSystem, lift_block, lift_siso
from liftedilc.operators import CausalBlockToeplitz, LiftedOperator

RTOL = 1e-12


def _rel(a, b):
    return np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300)


def _random_discrete(seed, n, p, m, radius, dt=0.1):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= radius / np.max(np.abs(np.linalg.eigvals(A)))
    return ct.ss(A, rng.standard_normal((n, m)), rng.standard_normal((p, n)),
                 np.zeros((p, m)), dt)


def _stable():
    return _random_discrete(1, 4, 2, 2, 0.9)


def _unstable():
    return _random_discrete(2, 5, 2, 3, 1.05)


def _delays():
    """Discrete 2 x 2 with channel delays of 1, 2, 3 and 2 samples (shift 1)."""
    z = ct.tf([1, 0], [1], 0.1)
    g = [[0.5 / (z - 0.5), 1.0 / (z * (z - 0.2))],
         [2.0 / (z * z * (z + 0.3)), (z + 0.4) / (z * (z - 0.1) * (z - 0.6))]]
    rows = [ct.ss(g[i][j]) for i in range(2) for j in range(2)]
    # Stack the channels into one state-space model (block-diagonal A) by hand.
    n = sum(r.nstates for r in rows)
    A, B, C = np.zeros((n, n)), np.zeros((n, 2)), np.zeros((2, n))
    pos = 0
    for k, r in enumerate(rows):
        i, j = divmod(k, 2)
        A[pos:pos + r.nstates, pos:pos + r.nstates] = r.A
        B[pos:pos + r.nstates, j] = r.B.ravel()
        C[i, pos:pos + r.nstates] = r.C.ravel()
        pos += r.nstates
    return ct.ss(A, B, C, np.zeros((2, 2)), 0.1)


def _continuous():
    """A two-mass chain, force inputs on both masses, positions and velocity of mass 1."""
    k, c, m1, m2 = 4.0, 0.3, 1.0, 2.0
    A = [[0, 1, 0, 0], [-k / m1, -c / m1, k / m1, c / m1], [0, 0, 0, 1],
         [k / m2, c / m2, -k / m2, -c / m2]]
    B = [[0, 0], [1 / m1, 0], [0, 0], [0, 1 / m2]]
    C = [[1, 0, 0, 0], [0, 0, 1, 0], [0, 1, 0, 0]]
    return ct.ss(A, B, C, np.zeros((3, 2)))


def _feedthrough():
    """Continuous 2 x 2 with a direct feedthrough in channel (0, 0) only: shift 0."""
    sys = ct.ss([[-1.0, 0.0], [0.5, -2.0]], [[1.0, 0.0], [0.0, 1.0]],
                [[1.0, 0.0], [0.0, 1.0]], [[0.7, 0.0], [0.0, 0.0]])
    return sys


PLANTS = {  # name: (system, dt for continuous, N)
    "stable": (_stable(), None, 40),
    "unstable": (_unstable(), None, 40),
    "delays": (_delays(), None, 30),
    "continuous": (_continuous(), 0.05, 50),
    "feedthrough": (_feedthrough(), 0.1, 25),
}


def _discrete_matrices(sys, dt):
    """(A, B, C, D) by scipy's ZOH (independent of python-control's sampling)."""
    if dt is None:
        return sys.A, sys.B, sys.C, sys.D, sys.dt
    A, B, C, D, _ = sig.cont2discrete((sys.A, sys.B, sys.C, sys.D), dt, method="zoh")
    return A, B, C, D, dt


def _pulse_dense(sys, dt, N, shift):
    """The time-major lifted matrix from simulated unit pulses, one input at a time."""
    A, B, C, D, h = _discrete_matrices(sys, dt)
    p, m = D.shape
    T = np.zeros((N * p, N * m))
    L = N + shift
    for j in range(m):
        u = np.zeros((L, m))
        u[0, j] = 1.0
        _, y, _ = sig.dlsim((A, B, C, D, h), u)
        y = y.reshape(L, p)
        for i in range(N):
            for jj in range(i + 1):
                T[i * p:(i + 1) * p, jj * m + j] = y[shift + i - jj]
    return T


@pytest.mark.parametrize("name", sorted(PLANTS))
def test_against_pulse_responses(name):
    sys, dt, N = PLANTS[name]
    G = lift(sys, N, dt=dt)
    p, m = sys.noutputs, sys.ninputs
    assert isinstance(G, LiftedBlockSystem) and isinstance(G, LiftedOperator)
    assert G.blocks == (p, m) and G.shape == (N * p, N * m)
    ref = _pulse_dense(sys, dt, N, G.shift)
    assert _rel(G.to_dense(), ref) < 1e-10
    # The samples before the shift are zero for every channel (nothing was dropped).
    A, B, C, D, h = _discrete_matrices(sys, dt)
    for j in range(m):
        u = np.zeros((G.shift + 1, m))
        u[0, j] = 1.0
        y = sig.dlsim((A, B, C, D, h), u)[1].reshape(-1, p)
        assert np.all(np.abs(y[:G.shift]) <= 1e-14 * np.abs(ref).max())


@pytest.mark.parametrize("name", sorted(PLANTS))
def test_against_forced_response(name):
    sys, dt, N = PLANTS[name]
    G = lift(sys, N, dt=dt)
    sysd = ct.sample_system(sys, dt) if dt is not None else sys
    p, m = sys.noutputs, sys.ninputs
    rng = np.random.default_rng(7)
    u = rng.standard_normal((m, N))
    L = N + G.shift
    t = np.arange(L) * sysd.dt
    y = ct.forced_response(sysd, t, np.hstack([u, np.zeros((m, G.shift))])).outputs
    y = np.atleast_2d(y)[:, G.shift:G.shift + N]  # (p, N): y(shift .. N-1+shift)
    got = G.matvec(u.T.reshape(-1)).reshape(N, p).T  # time-major stacking
    assert _rel(got, y) < 1e-10
    assert np.allclose(G.output_times(), t[G.shift:G.shift + N])


def test_shifts_with_different_channel_delays():
    G = lift(_delays(), 12)
    assert G.shift == 1
    assert G.channel_shifts.tolist() == [[1, 2], [3, 2]]
    # Channels of larger relative degree start with zero blocks: h_1 has one nonzero entry.
    assert np.count_nonzero(G.markov[0]) == 1
    with pytest.raises(SingularMarkovError, match="different relative degrees"):
        G.inverse()
    Gf = lift(_feedthrough(), 10, dt=0.1)
    assert Gf.shift == 0 and Gf.channel_shifts.tolist() == [[0, -1], [1, 1]]
    with pytest.raises(SingularMarkovError, match="leading block"):
        Gf.inverse()
    # Forcing the shift: smaller is allowed (leading zero blocks), larger drops data.
    G0 = lift(_delays(), 12, shift=0)
    assert not G0.markov[0].any() and _rel(G0.markov[1:], lift(_delays(), 11).markov) < RTOL
    with pytest.raises(ParameterError, match="exceeds the detected common relative degree 1"):
        lift(_delays(), 12, shift=2)


@pytest.mark.parametrize("name", sorted(PLANTS))
def test_channel_indexing_matches_siso_lift(name):
    sys, dt, N = PLANTS[name]
    G = lift(sys, N, dt=dt)
    for i in range(sys.noutputs):
        for j in range(sys.ninputs):
            ch = G[i, j]
            assert isinstance(ch, LiftedSystem) and ch.shift == G.shift
            same = lift(sys, N, dt=dt, input_indices=j, output_indices=i, shift=G.shift)
            assert np.array_equal(ch.column, same.column)
            assert np.array_equal(ch.to_dense(), G.to_dense()[i::sys.noutputs,
                                                               j::sys.ninputs])
            r = int(G.channel_shifts[i, j])
            if r < 0:
                assert not ch.column.any()
                continue
            # The channel's own SISO lift, delayed by its extra relative degree.
            own = lift(sys, N, dt=dt, input_indices=j, output_indices=i)
            assert own.shift == r
            extra = r - G.shift
            assert not ch.column[:extra].any()
            assert _rel(ch.column[extra:], own.column[:N - extra]) < RTOL


def test_recursion_matvec_at_large_N():
    sys = _stable()
    N = 6000
    G = lift(sys, N)
    x = np.random.default_rng(0).standard_normal(N * 2)
    ref = G.matvec(x, method="convolution")
    assert _rel(G.matvec(x, method="recursion"), ref) < 1e-8
    U = x.reshape(N, 2).T
    y = ct.forced_response(sys, np.arange(N + 1) * sys.dt,
                           np.hstack([U, np.zeros((2, 1))])).outputs[:, 1:]
    assert _rel(ref, y.T.reshape(-1)) < 1e-10
    with pytest.raises(DimensionError, match="not Schur stable"):
        lift(_unstable(), 10).matvec(np.ones(30), method="recursion")


def test_block_algebra_on_lifted_plants():
    G = lift(_stable(), 30)
    Gd = G.to_dense()
    K = lift(_random_discrete(5, 3, 2, 2, 0.5), 30)
    assert _rel((G @ K).to_dense(), Gd @ K.to_dense()) < RTOL
    assert _rel((G @ K).realization.markov(30), (G @ K).markov) < 1e-10
    M = G + 3.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        inv = M.inverse()
    assert _rel(inv.to_dense(), np.linalg.inv(M.to_dense())) < 1e-10
    assert isinstance(G.as_block(), CausalBlockToeplitz)
    assert not isinstance(G.as_block(), LiftedBlockSystem)


def test_siso_paths_unchanged():
    sys = _stable()
    siso = lift(sys, 10, input_indices=1, output_indices=0)
    assert isinstance(siso, LiftedSystem) and type(siso).__name__ == "LiftedSystem"
    with pytest.raises(TypeError, match="input"):   # the pre-0.3 keyword is gone
        lift(sys, 10, input=1, output=0)
    one = lift(ct.tf([1], [1, 1]), 5, dt=0.1)
    assert isinstance(one, CausalToeplitz) and not isinstance(one, CausalBlockToeplitz)
    # A partial channel choice on a MIMO system still asks for the other index.
    with pytest.raises(NotSISOError, match="2 outputs"):
        lift(sys, 10, input_indices=0)
    # lift_block of a SISO system: the 1 x 1 block operator of the same numbers.
    b = lift_block(ct.tf([1], [1, 1]), 5, dt=0.1)
    assert b.blocks == (1, 1) and np.array_equal(b.markov[:, 0, 0], one.column)


def test_mimo_transfer_function():
    z = ct.tf([1, 0], [1], 0.5)
    g = ct.tf([[[1.0], [1.0]], [[0.0], [2.0]]], [[[1.0, -0.5], [1.0, 0.0, 0.0]],
                                                   [[1.0], [1.0, 0.2]]], 0.5)
    G = lift(g, 8)
    assert G.blocks == (2, 2) and G.shift == 1
    assert G.channel_shifts.tolist() == [[1, 2], [-1, 1]]
    col00 = lift(1 / (z - 0.5), 8).column
    assert _rel(G[0, 0].column, col00) < RTOL
    assert not G[1, 0].column.any()


def test_bad_mimo_input():
    with pytest.raises(NumericalError, match="overflows"):
        lift(_random_discrete(3, 2, 2, 2, 1.5), 2000)
    zero = ct.ss(np.zeros((1, 1)), np.zeros((1, 2)), np.zeros((2, 1)), np.zeros((2, 2)), 1.0)
    with pytest.raises(SingularMarkovError, match="identically zero"):
        lift(zero, 5)
    with pytest.raises(ParameterError, match="non-negative integer"):
        lift(_stable(), 5, shift=-1)
    with pytest.raises(DimensionError, match="output index 5 out of range"):
        lift(_stable(), 5)[5, 0]


def test_dropped_leading_parameter_warns():
    # Channel (0, 1) has h_1 = 1e-12, far below markov_rtol times the largest: dropped
    # with a warning naming the channel; shift=1 keeps it silently.
    sys = ct.ss([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
                [[1.0, 0.0], [0.0, 1e-12], [0.0, 0.0]],
                [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], np.zeros((2, 2)), 1.0)
    with pytest.warns(MarkovTruncationWarning, match=r"drops h_1\[0, 1\]"):
        G = lift(sys, 5)
    assert G.shift == 2
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert lift(sys, 5, shift=1).markov[0, 0, 1] == 1e-12


def test_lift_siso_keeps_the_single_channel_contract():
    sys = _stable()
    with pytest.raises(NotSISOError, match="2 inputs"):
        lift_siso(sys, 10)
    with pytest.raises(NotSISOError, match="2 outputs"):
        lift_siso(sys, 10, input_indices=0)
    a = lift_siso(sys, 10, input_indices=1, output_indices=0)
    assert np.array_equal(a.column, lift(sys, 10, input_indices=1, output_indices=0).column)
    one = lift_siso(ct.tf([1], [1, 1]), 5, dt=0.1)
    assert np.array_equal(one.column, lift(ct.tf([1], [1, 1]), 5, dt=0.1).column)
