"""Block lower-triangular Toeplitz operators against dense numpy (the reference)."""

import warnings

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.sparse.linalg import LinearOperator

from liftedilc import CausalToeplitz, DimensionError
from liftedilc.errors import (
    InvalidChoiceError,
    InverseGrowthWarning,
    ParameterError,
    SingularMarkovError,
    SystemTypeError,
)
from liftedilc.operators import (
    BlockRealization,
    CausalBlockToeplitz,
    LiftedOperator,
    as_operator,
    block_markov_parameters,
    block_realization,
)

RTOL = 1e-12


def _rel(a, b):
    return np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300)


def _dense_blocks(H):
    """The time-major block Toeplitz matrix, built entry by entry (independent of to_dense)."""
    N, p, m = H.shape
    T = np.zeros((N * p, N * m))
    for i in range(N):
        for j in range(i + 1):
            T[i * p:(i + 1) * p, j * m:(j + 1) * m] = H[i - j]
    return T


@st.composite
def markovs(draw, max_n=150, p=None, m=None):
    n = draw(st.integers(1, max_n))
    p = draw(st.integers(1, 3)) if p is None else p
    m = draw(st.integers(1, 3)) if m is None else m
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    decay = draw(st.floats(0.0, 0.3))
    return rng.standard_normal((n, p, m)) * np.exp(-decay * np.arange(n))[:, None, None]


@st.composite
def invertible_markovs(draw, max_n=150):
    """Square blocks whose inverse stays bounded: H[0] dominates the sum of the rest."""
    H = draw(markovs(max_n=max_n, p=draw(st.integers(1, 3)), m=None))
    assume(H.shape[1] == H.shape[2])
    rest = float(np.sum(np.linalg.norm(H[1:], 2, axis=(1, 2)))) if H.shape[0] > 1 else 0.0
    p = H.shape[1]
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    Q, _ = np.linalg.qr(rng.standard_normal((p, p)))
    H[0] = Q * (1.0 + rest) * draw(st.floats(1.0, 3.0))
    return H


@settings(max_examples=40, deadline=None)
@given(markovs(), st.integers(1, 3), st.integers(0, 2**32 - 1))
def test_product_sum_matvec_against_dense(H, q, seed):
    rng = np.random.default_rng(seed)
    N, p, m = H.shape
    A = CausalBlockToeplitz(H)
    B = CausalBlockToeplitz(rng.standard_normal((N, m, q)))
    C = CausalBlockToeplitz(rng.standard_normal((N, p, m)))
    Ad, Bd, Cd = _dense_blocks(H), _dense_blocks(B.markov), _dense_blocks(C.markov)
    assert np.array_equal(A.to_dense(), Ad)
    assert A.shape == (N * p, N * m) and A.blocks == (p, m)
    assert _rel((A @ B).to_dense(), Ad @ Bd) < RTOL
    assert (A @ B).blocks == (p, q)
    assert _rel((A + C).to_dense(), Ad + Cd) < RTOL
    assert _rel((2.5 * A - C).to_dense(), 2.5 * Ad - Cd) < RTOL
    x = rng.standard_normal(N * m)
    X = rng.standard_normal((N * m, 3))
    y = rng.standard_normal(N * p)
    assert _rel(A.matvec(x), Ad @ x) < RTOL
    assert _rel(A @ X, Ad @ X) < RTOL
    assert _rel(A.rmatvec(y), Ad.T @ y) < RTOL
    assert _rel(A.rmatvec(np.column_stack([y, 2 * y])), Ad.T @ np.column_stack([y, 2 * y])) \
        < RTOL
    assert _rel(y @ A, y @ Ad) < RTOL
    assert _rel(A.matvec(x, method="dense"), Ad @ x) < RTOL
    lin = A.aslinearoperator()
    assert _rel(lin.matvec(x), Ad @ x) < RTOL and _rel(lin.rmatvec(y), Ad.T @ y) < RTOL


@settings(max_examples=40, deadline=None)
@given(invertible_markovs())
def test_inverse_against_dense(H):
    A = CausalBlockToeplitz(H)
    inv = A.inverse()
    dense_inv = np.linalg.inv(_dense_blocks(H))
    assert _rel(inv.to_dense(), dense_inv) < RTOL
    eye = np.eye(A.shape[0])
    assert _rel((A @ inv).to_dense(), eye) < RTOL
    assert _rel((inv @ A).to_dense(), eye) < RTOL  # left and right inverses agree


@settings(max_examples=30, deadline=None)
@given(markovs(max_n=60), st.integers(0, 2**32 - 1))
def test_symbol_and_taps(H, seed):
    rng = np.random.default_rng(seed)
    A = CausalBlockToeplitz(H)
    w = rng.uniform(-np.pi, np.pi, 7)
    ref = np.einsum("kab,wk->wab", H, np.exp(-1j * np.outer(w, np.arange(H.shape[0]))))
    got = A.symbol(w)
    assert got.shape == (7,) + H.shape[1:]
    assert _rel(got, ref) < RTOL
    taps, lead = A.toeplitz_taps()
    assert lead == 0 and np.array_equal(taps, H)
    data = A.record_data()
    assert np.array_equal(CausalBlockToeplitz(data["markov"]).to_dense(), A.to_dense())


@settings(max_examples=30, deadline=None)
@given(markovs(max_n=40), st.integers(0, 2**32 - 1))
def test_channel_indexing(H, seed):
    A = CausalBlockToeplitz(H)
    N, p, m = H.shape
    rng = np.random.default_rng(seed)
    i, j = int(rng.integers(p)), int(rng.integers(m))
    ch = A[i, j]
    assert isinstance(ch, CausalToeplitz)
    # Channel (i, j) of the dense block matrix: rows i, i+p, ..., columns j, j+m, ...
    assert np.array_equal(ch.to_dense(), A.to_dense()[i::p, j::m])
    sub = A[:, [j]]
    assert sub.blocks == (p, 1)
    assert np.array_equal(sub.to_dense(), A.to_dense()[:, j::m])
    assert np.array_equal(A[-1, j].column, H[:, p - 1, j])


def _stable_realization(rng, n, p, m):
    A = rng.standard_normal((n, n))
    A *= 0.9 / max(np.max(np.abs(np.linalg.eigvals(A))), 1e-12)
    # A dominant D with small B, C keeps the inverse's poles eig(A - B D^-1 C) inside too.
    D = rng.standard_normal((p, m)) + (5.0 * np.eye(p, m) if p == m else 0.0)
    return block_realization(A, 0.2 * rng.standard_normal((n, m)),
                             0.2 * rng.standard_normal((p, n)), D)


def _markov_loop(real, N):
    """Markov parameters by the plain recursion (independent of block_markov_parameters)."""
    out = [real.D]
    x = real.B
    for _ in range(N - 1):
        out.append(real.C @ x)
        x = real.A @ x
    return np.array(out)


@pytest.mark.parametrize("p,m,q", [(2, 3, 2), (3, 3, 3), (1, 2, 1)])
def test_realization_algebra(p, m, q):
    rng = np.random.default_rng(p * 10 + m)
    N = 300  # > the 256-sample blocks of the Markov computation
    r1, r2, r3 = (_stable_realization(rng, 3, p, m), _stable_realization(rng, 2, m, q),
                  _stable_realization(rng, 4, p, m))
    assert _rel(block_markov_parameters(r1.A, r1.B, r1.C, r1.D, N), _markov_loop(r1, N)) < RTOL
    A, B, C = (CausalBlockToeplitz(r.markov(N), realization=r) for r in (r1, r2, r3))
    for op in (A @ B, A + C, 3.0 * A, A - C):
        assert _rel(op.realization.markov(N), op.markov) < 1e-10
    if p == m:
        inv = A.inverse()
        assert _rel(inv.realization.markov(N), inv.markov) < 1e-8


def test_recursion_matvec_matches_convolution():
    rng = np.random.default_rng(3)
    N = 5000
    r = _stable_realization(rng, 4, 2, 3)
    G = CausalBlockToeplitz(r.markov(N), realization=r)
    x = rng.standard_normal((N * 3, 2))
    ref = G.matvec(x, method="convolution")
    rec = G.matvec(x, method="recursion")
    assert _rel(rec, ref) < 1e-8  # the SISO recursion's accuracy (statespace.SOS_RTOL)
    assert _rel(G.matvec(x), rec) == 0.0  # auto picks the recursion at this N
    # One entry by hand: y(t) = sum_k H[k] u(t - k) for output 1 at t = 77.
    X = x[:, 0].reshape(N, 3)
    t = 77
    hand = sum(G.markov[k] @ X[t - k] for k in range(t + 1))[1]
    assert abs(rec[t * 2 + 1, 0] - hand) < 1e-8 * np.abs(hand).max()


def test_protocol_and_from_constructors():
    H = np.arange(12.0).reshape(3, 2, 2) + 1
    G = CausalBlockToeplitz(H)
    assert isinstance(G, LiftedOperator) and as_operator(G) is G
    assert G.kind == "causal_block_toeplitz" and G.is_toeplitz and G.is_lower_triangular
    assert G.N == 3 and G.realization is None
    assert np.allclose(np.sort(np.abs(np.linalg.eigvals(G.to_dense()))).max(),
                       G.spectral_radius())
    s = CausalToeplitz([1.0, 2.0, 3.0])
    B = CausalBlockToeplitz.from_siso(s)
    assert B.blocks == (1, 1) and np.array_equal(B.to_dense(), s.to_dense())
    grid = CausalBlockToeplitz.from_channels([[s, None], [0, 2 * s]])
    assert np.array_equal(grid.to_dense()[0::2, 0::2], s.to_dense())
    assert not grid.to_dense()[0::2, 1::2].any()
    assert np.array_equal(grid.to_dense()[1::2, 1::2], 2 * s.to_dense())
    assert np.array_equal((G + 1.0).to_dense(), G.to_dense() + np.eye(6))
    assert np.array_equal(CausalBlockToeplitz.identity(3, 2).to_dense(), np.eye(6))
    col = CausalBlockToeplitz(H[:, :, :1])  # p x 1 times a SISO operator
    assert _rel((col @ s).to_dense(), col.to_dense() @ s.to_dense()) < RTOL
    row = CausalBlockToeplitz(H[:, :1, :])  # a SISO operator times 1 x m
    assert _rel((s @ row).to_dense(), s.to_dense() @ row.to_dense()) < RTOL
    lin = G @ LinearOperator(G.shape, matvec=lambda v: 2 * v, dtype=float)
    x = np.ones(6)
    assert _rel(lin.matvec(x), 2 * G.to_dense() @ x) < RTOL


def test_growth_warning_non_minimum_phase():
    # S(z) = diag(1 - 2 z^-1, 1): a zero at z = 2, inverse grows like 2^k.
    N = 60
    H = np.zeros((N, 2, 2))
    H[0] = np.eye(2)
    H[1, 0, 0] = -2.0
    with pytest.warns(InverseGrowthWarning, match="grows"):
        inv = CausalBlockToeplitz(H).inverse()
    assert inv.markov[N - 1, 0, 0] == 2.0 ** (N - 1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        CausalBlockToeplitz(H).inverse(growth_threshold=1e300)


def test_bad_input():
    H = np.ones((4, 2, 3))
    G = CausalBlockToeplitz(H)
    with pytest.raises(DimensionError, match="only a square block operator"):
        G.inverse()
    sing = np.zeros((4, 2, 2))
    sing[0] = [[1.0, 2.0], [2.0, 4.0]]
    with pytest.raises(SingularMarkovError, match="leading block H\\[0\\] is singular"):
        CausalBlockToeplitz(sing).inverse()
    with pytest.raises(DimensionError, match="inner channel counts 3 and 2"):
        G @ CausalBlockToeplitz(np.ones((4, 2, 2)))
    with pytest.raises(DimensionError, match="cannot add block operators of 2 x 3 and 2 x 2"):
        G + CausalBlockToeplitz(np.ones((4, 2, 2)))
    with pytest.raises(DimensionError, match="N=4 and N=5"):
        G + CausalBlockToeplitz(np.ones((5, 2, 3)))
    with pytest.raises(DimensionError, match=r"x must have shape \(12,\)"):
        G.matvec(np.ones(8))
    with pytest.raises(DimensionError, match=r"x must have shape \(8,\)"):
        G.rmatvec(np.ones(12))
    with pytest.raises(DimensionError, match="square block operator"):
        G + 1.0
    with pytest.raises(DimensionError, match="shape \\(N, p, m\\)"):
        CausalBlockToeplitz(np.ones((2, 2)))
    with pytest.raises(SystemTypeError, match="real"):
        CausalBlockToeplitz(np.ones((2, 1, 1)) * 1j)
    with pytest.raises(InvalidChoiceError, match="method"):
        G.matvec(np.ones(12), method="fast")
    with pytest.raises(DimensionError, match="no verified state-space recursion"):
        G.matvec(np.ones(12), method="recursion")
    with pytest.raises(DimensionError, match="output index 2 out of range"):
        G[2, 0]
    with pytest.raises(DimensionError, match="by \\(output, input\\)"):
        G[0]
    with pytest.raises(ParameterError, match="finite"):
        G * np.inf
    real = BlockRealization(np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((2, 0)),
                            np.zeros((2, 3)))
    with pytest.raises(DimensionError, match="does not reproduce"):
        CausalBlockToeplitz(H, realization=real)
    with pytest.raises(SystemTypeError, match="BlockRealization"):
        CausalBlockToeplitz(H, realization="A")
    with pytest.raises(DimensionError, match="B must be 1 x 2"):
        block_realization([[0.5]], [[1.0, 2.0, 3.0]], [[1.0]], [[0.0, 0.0]])
    # An unstable realization has no recursion (it would amplify its own rounding).
    unst = block_realization([[1.5]], [[1.0, 0.0]], [[1.0], [1.0]], np.zeros((2, 2)))
    Gu = CausalBlockToeplitz(unst.markov(10), realization=unst)
    with pytest.raises(DimensionError, match="not Schur stable"):
        Gu.matvec(np.ones(20), method="recursion")
