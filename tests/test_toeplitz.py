"""Toeplitz operators against dense numpy (the reference)."""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.sparse.linalg import LinearOperator

from liftedilc import CausalToeplitz, DimensionError, InverseGrowthWarning, Toeplitz
from liftedilc.errors import (
    InvalidChoiceError,
    NonFiniteError,
    ParameterError,
    SingularMarkovError,
    SystemTypeError,
)
from liftedilc.operators import aslinearoperator, realization, to_dense

RTOL = 1e-12


def _rel(a, b):
    return np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300)


@st.composite
def columns(draw, min_n=1, max_n=300):
    n = draw(st.integers(min_n, max_n))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    decay = draw(st.floats(0.0, 0.3))
    col = rng.standard_normal(n) * np.exp(-decay * np.arange(n))
    return col


@st.composite
def invertible_columns(draw, max_n=300):
    """Columns whose inverse stays bounded: diagonal dominates the l1 norm of the rest."""
    col = draw(columns(max_n=max_n))
    rest = np.sum(np.abs(col[1:]))
    col[0] = np.sign(col[0] or 1.0) * (1.0 + rest) * draw(st.floats(1.0, 3.0))
    return col


@settings(max_examples=40, deadline=None)
@given(columns(), st.integers(0, 2**32 - 1))
def test_product_sum_matvec_against_dense(col, seed):
    rng = np.random.default_rng(seed)
    other = rng.standard_normal(col.size)
    A, B = CausalToeplitz(col), CausalToeplitz(other)
    Ad, Bd = A.to_dense(), B.to_dense()
    assert _rel((A @ B).to_dense(), Ad @ Bd) < RTOL
    assert _rel((A @ B).to_dense(), (B @ A).to_dense()) < RTOL  # commutative algebra
    assert _rel((A + B).to_dense(), Ad + Bd) < RTOL
    assert _rel((2.5 * A - B).to_dense(), 2.5 * Ad - Bd) < RTOL
    x = rng.standard_normal(col.size)
    assert _rel(A.matvec(x), Ad @ x) < RTOL
    assert _rel(A.rmatvec(x), Ad.T @ x) < RTOL
    X = rng.standard_normal((col.size, 3))
    assert _rel(A @ X, Ad @ X) < RTOL
    assert _rel(x @ A, x @ Ad) < RTOL


@settings(max_examples=40, deadline=None)
@given(invertible_columns())
def test_inverse_against_dense(col):
    A = CausalToeplitz(col)
    inv = A.inverse()
    assert _rel(inv.to_dense(), np.linalg.inv(A.to_dense())) < RTOL
    assert _rel((A @ inv).to_dense(), np.eye(col.size)) < RTOL


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 300), st.integers(0, 3), st.integers(0, 4), st.integers(0, 2**32 - 1))
def test_two_sided_against_dense(n, lead, lag, seed):
    rng = np.random.default_rng(seed)
    taps = rng.standard_normal(lead + lag + 1)
    T = Toeplitz(taps, lead, n)
    D = T.to_dense()
    i, j = np.indices((n, n))
    ref = np.zeros((n, n))
    for k in range(-lead, lag + 1):
        ref[i - j == k] = taps[k + lead]
    assert_allclose(D, ref, rtol=0, atol=0)
    x = rng.standard_normal(n)
    assert _rel(T.matvec(x), D @ x) < RTOL
    assert _rel(T.rmatvec(x), D.T @ x) < RTOL
    assert_allclose(T.transpose().to_dense(), D.T)


def test_transpose_of_causal_is_anticausal():
    A = CausalToeplitz([1.0, 2.0, 3.0, 4.0])
    assert_allclose(A.T.to_dense(), A.to_dense().T)
    assert A.T.lead == 3 and A.T.lag == 0


def test_lazy_compositions_are_linear_operators():
    rng = np.random.default_rng(0)
    A = CausalToeplitz(rng.standard_normal(50))
    Q = Toeplitz([0.25, 0.5, 0.25], 1, 50)
    M = rng.standard_normal((50, 50))
    comp = Q @ A - A.T @ aslinearoperator(M)
    assert isinstance(comp, LinearOperator)
    ref = Q.to_dense() @ A.to_dense() - A.to_dense().T @ M
    assert _rel(to_dense(comp), ref) < RTOL
    x = rng.standard_normal(50)
    assert _rel(comp.rmatvec(x), ref.T @ x) < RTOL


def test_spectral_radius_is_diagonal():
    A = CausalToeplitz([0.5, 10.0, -3.0])
    assert A.spectral_radius() == 0.5
    assert_allclose(np.abs(np.linalg.eigvals(A.to_dense())), 0.5, rtol=1e-4)


def test_realization_algebra_matches_columns():
    # Two stable first/second-order filters; the realization of sum, product and inverse
    # must reproduce the first columns computed by the Toeplitz algebra.
    r1 = realization([[0.9]], [[1.0]], [[0.5]], 1.0)
    r2 = realization([[1.6, -0.8], [1.0, 0.0]], [[1.0], [0.0]], [[0.2, 0.1]], 0.7)
    N = 200
    A = CausalToeplitz(r1.markov(N), realization=r1)
    B = CausalToeplitz(r2.markov(N), realization=r2)
    for op in (A + B, A @ B, A.inverse(), 3.0 * A - B, B.inverse() @ A):
        assert _rel(op.realization.markov(N), op.column) < 1e-11


@pytest.mark.parametrize("N", [10, 5000])
def test_recursion_matvec_against_dense_and_convolution(N):
    r = realization([[1.6, -0.8], [1.0, 0.0]], [[1.0], [0.0]], [[0.2, 0.1]], 0.0)
    A = CausalToeplitz(r.markov(N), realization=r)
    x = np.random.default_rng(1).standard_normal(N)
    ref = A.matvec(x, method="convolution")
    if N <= 1000:
        assert _rel(A.to_dense() @ x, ref) < RTOL
    assert _rel(A.matvec(x, method="recursion"), ref) < 1e-9
    assert _rel(A.rmatvec(x, method="recursion"), A.rmatvec(x, method="convolution")) < 1e-9


def test_inverse_growth_warns_for_non_minimum_phase():
    # c(z) = 1 + 3 z^-1 has its zero at -3: inverse entries grow like 3^k.
    col = np.zeros(40)
    col[:2] = [1.0, 3.0]
    with pytest.warns(InverseGrowthWarning, match="non-minimum phase"):
        inv = CausalToeplitz(col).inverse()
    assert_allclose(inv.column[:5], [1, -3, 9, -27, 81])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        CausalToeplitz(col[:10]).inverse()  # 3^9 < 1e8: no warning


def test_inverse_of_zero_diagonal_raises():
    with pytest.raises(SingularMarkovError, match="zero diagonal"):
        CausalToeplitz([0.0, 1.0, 2.0]).inverse()


def test_inverse_overflow_raises_clearly():
    col = np.zeros(2000)
    col[:2] = [1.0, 3.73]
    with pytest.raises(SingularMarkovError, match="overflows"):
        CausalToeplitz(col).inverse()


@pytest.mark.parametrize("bad, exc, match", [
    ([[1.0, 2.0]], DimensionError, "one-dimensional"),
    ([], DimensionError, "empty"),
    ([1.0, np.nan], NonFiniteError, "non-finite"),
    (["a", "b"], SystemTypeError, "numeric"),
])
def test_bad_columns(bad, exc, match):
    with pytest.raises(exc, match=match):
        CausalToeplitz(bad)


def test_bad_operands():
    A = CausalToeplitz([1.0, 2.0, 3.0])
    with pytest.raises(DimensionError, match="N=3 and N=4"):
        A @ CausalToeplitz([1.0, 0, 0, 0])
    with pytest.raises(DimensionError, match=r"shape \(3,\)"):
        A.matvec(np.ones(4))
    with pytest.raises(NonFiniteError, match="x contains non-finite"):
        A.matvec([1.0, np.inf, 0.0])
    with pytest.raises(InvalidChoiceError, match="'convolution'"):
        A.matvec(np.ones(3), method="magic")
    with pytest.raises(DimensionError, match="no verified state-space recursion"):
        A.matvec(np.ones(3), method="recursion")
    with pytest.raises(ParameterError, match="lead must be >= 0"):
        Toeplitz([1.0], -1, 3)
    with pytest.raises(SystemTypeError, match="CausalToeplitz, Toeplitz"):
        aslinearoperator("not an operator")


def test_bad_realizations():
    from liftedilc.errors import NotSISOError

    with pytest.raises(DimensionError, match="A must be square"):
        realization(np.ones((2, 3)), [1, 1], [1, 1], 0)
    with pytest.raises(NotSISOError, match="SISO realization"):
        realization(np.eye(2), np.ones((2, 2)), [1, 1], 0)
    with pytest.raises(NonFiniteError, match="C contains non-finite"):
        realization(np.eye(1), [1], [np.nan], 0)
    with pytest.raises(SystemTypeError, match="realization must be a liftedilc Realization"):
        CausalToeplitz([1.0, 2.0], realization="ss")


def test_realization_must_match_its_column():
    r = realization([[0.99]], [[1.0]], [[1.0]], 0.5)
    with pytest.raises(DimensionError, match="does not reproduce the column"):
        CausalToeplitz(0.5 * 0.5 ** np.arange(50), realization=r)
    CausalToeplitz(r.markov(50), realization=r)  # consistent: accepted


def test_complex_input_is_rejected():
    with pytest.raises(SystemTypeError, match="must be real, got complex"):
        CausalToeplitz(np.array([1.1j, 0.0]))
    with pytest.raises(SystemTypeError, match="must be real, got complex"):
        CausalToeplitz([1.0, 0.5]).matvec(np.array([1j, 0.0]))
