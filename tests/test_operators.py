"""Tests of the operator protocol (liftedilc.operators.base) and the frequency responses."""

import control as ct
import numpy as np
import pytest
import scipy.signal as sig
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.sparse.linalg import LinearOperator

from liftedilc import (
    CausalToeplitz,
    DimensionError,
    LiftedOperator,
    Toeplitz,
    as_operator,
    frequency_response,
    lift,
)
from liftedilc.errors import SystemTypeError
from liftedilc.operators import (
    DenseOperator,
    MatrixFreeOperator,
    fir_frequency_response,
    fir_response_grid,
    realization_frequency_response,
)

finite = st.floats(-10, 10, allow_nan=False, allow_infinity=False)


@pytest.mark.parametrize("make", [
    lambda: CausalToeplitz([1.0, 0.5, 0.25, 0.0]),
    lambda: Toeplitz([0.25, 1.0, -0.5], lead=1, N=4),
    lambda: as_operator(np.arange(16.0).reshape(4, 4)),
    lambda: as_operator(LinearOperator((4, 4), matvec=lambda x: 2 * x, rmatvec=lambda x: 2 * x,
                                       dtype=float)),
])
def test_every_operator_satisfies_the_protocol_and_matches_its_dense_form(make):
    op = make()
    assert isinstance(op, LiftedOperator)
    assert op.shape == (4, 4) and op.N == 4 and op.blocks == (1, 1)
    D = op.to_dense()
    x = np.array([1.0, -2.0, 3.0, 0.5])
    # The dense reference is built column by column with unit vectors, independently of
    # the structured matvec paths being compared.
    E = np.column_stack([op.matvec(e) for e in np.eye(4)])
    assert_allclose(D, E, rtol=1e-14, atol=1e-14)
    assert_allclose(op.matvec(x), D @ x, rtol=1e-13)
    assert_allclose(op.rmatvec(x), D.T @ x, rtol=1e-13)
    # A claim of triangularity must be true; an opaque operator claims nothing.
    if op.is_lower_triangular:
        assert not np.any(np.triu(D, 1))
    if op.kind != "linear_operator":
        assert op.is_lower_triangular == (not np.any(np.triu(D, 1)))


@settings(max_examples=40, deadline=None)
@given(st.lists(finite, min_size=1, max_size=12), st.integers(0, 4), st.integers(1, 15))
def test_toeplitz_symbol_is_the_dtft_of_its_band(taps, lead, N):
    lead = min(lead, len(taps) - 1)
    op = Toeplitz(taps, lead=lead, N=N)
    w = np.linspace(0, np.pi, 7)
    k = np.arange(len(taps)) - lead        # offsets f[-lead .. lag]
    ref = np.array([np.sum(np.asarray(taps) * np.exp(-1j * wi * k)) for wi in w])
    assert_allclose(op.symbol(w), ref, rtol=1e-12, atol=1e-12 * (1 + np.abs(taps).sum()))
    got_taps, got_lead = op.toeplitz_taps()
    assert got_lead == lead and list(got_taps) == list(taps)


def test_dense_operator_copies_instead_of_freezing_the_callers_array():
    A = np.eye(3)
    op = as_operator(A)
    A[0, 0] = 5.0                           # the caller's array stays writable ...
    assert op.to_dense()[0, 0] == 1.0       # ... and the operator does not see the change
    assert isinstance(op, DenseOperator)


def test_complex_matvec_is_refused_with_the_size_of_the_imaginary_part():
    # A LinearOperator that declares float but returns complex values: a densification
    # would drop the imaginary part silently and certify the wrong operator.
    lin = LinearOperator((3, 3), matvec=lambda x: 2j * x, rmatvec=lambda x: -2j * x,
                         dtype=float)
    op = as_operator(lin)
    assert isinstance(op, MatrixFreeOperator)
    with pytest.raises(SystemTypeError, match="complex values"):
        op.matvec(np.ones(3))
    with pytest.raises(SystemTypeError, match="complex"):
        as_operator(LinearOperator((2, 2), matvec=lambda x: x, dtype=complex))


def test_missing_adjoint_gets_a_clear_error():
    op = as_operator(LinearOperator((3, 3), matvec=lambda x: x, dtype=float))
    with pytest.raises(SystemTypeError, match="no rmatvec"):
        op.rmatvec(np.ones(3))


def test_wrong_length_result_and_bad_inputs():
    op = as_operator(LinearOperator((3, 3), matvec=lambda x: np.ones(2), dtype=float))
    with pytest.raises(DimensionError, match="matvec"):
        op.matvec(np.ones(3))
    with pytest.raises(SystemTypeError, match="got str"):
        as_operator("T")
    with pytest.raises(DimensionError, match="blocks"):
        DenseOperator(np.eye(4), blocks=(3, 1))


@pytest.mark.parametrize("system", [
    ct.tf([1.0, 0.3], [1.0, -1.2, 0.5], 0.1),            # stable, lightly damped pair
    ct.tf([0.5], [1.0, -1.5], 0.1),                      # unstable: still a response on |z|=1
    ct.tf([1.0, 2.0, 1.0], [1.0, -1.8, 0.81], 0.1),      # repeated pole at 0.9
])
def test_realization_response_matches_scipy_freqz(system):
    w = np.linspace(0.01, np.pi, 50)
    num, den = (np.ravel(v) for v in ct.tfdata(system)[:2])
    # freqz takes coefficients of powers of z^-1: pad the numerator to the denominator's
    # degree, so that (z + 0.3)/(z^2 ...) reads z^-1 (1 + 0.3 z^-1)/(1 ...).
    num = np.concatenate([np.zeros(den.size - num.size), num])
    _, ref = sig.freqz(num, den, worN=w)
    got = frequency_response(system, w)
    tol = dict(rtol=1e-10, atol=1e-12 * np.abs(ref).max())   # atol: the zero at z = -1
    assert_allclose(got, ref, **tol)
    G = lift(system, 4, shift=0)
    assert_allclose(realization_frequency_response(G.realization, w), ref, **tol)


def test_continuous_system_needs_dt_and_is_evaluated_at_jw_over_dt():
    P = ct.tf([1.0], [1.0, 1.0])
    with pytest.raises(SystemTypeError, match="needs dt"):
        frequency_response(P, [0.1])
    assert_allclose(frequency_response(P, [0.1], dt=0.01), 1 / (1 + 10j), rtol=1e-14)


def test_fir_grid_by_fft_equals_the_direct_sum():
    taps, lead = np.array([0.2, -1.0, 3.0, 0.5]), 2
    w, H = fir_response_grid(taps, lead, 16)
    assert_allclose(H, fir_frequency_response(taps, lead, w), rtol=1e-13, atol=1e-13)
    w2, H2 = fir_response_grid(taps, lead, 3)     # fewer points than taps: no aliasing
    assert_allclose(H2, fir_frequency_response(taps, lead, w2), rtol=1e-13, atol=1e-13)
