"""Fast paths of the robust synthesis: Schur responses on a dense grid, shared envelopes.

``realization_responses`` is checked against the exact solution of ``(zI - A) x = B`` in
rational arithmetic (the data and ``z`` rounded to floats, then solved exactly), against
Laub's method and against scipy's ``freqz`` on stable, lightly damped, defective and
stabilized open-loop-unstable models. ``shared_envelope`` must return exactly what
``MultiplicativeWeight.envelope`` returns, for tables that share frequencies or not.
"""

from __future__ import annotations

from fractions import Fraction

import control as ct
import numpy as np
import pytest
import scipy.signal as sig
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from liftedilc.errors import ParameterError, SystemTypeError
from liftedilc.operators.frequency import realization_frequency_response, realization_responses
from liftedilc.operators.statespace import realization
from liftedilc.uncertainty import MultiplicativeWeight, shared_envelope

DT = 1e-3


def _exact(real, w: float) -> complex:
    """``D + C (zI - A)^-1 B`` at the float ``z = e^{jw}``, solved in exact rationals."""
    A, B, C = (np.asarray(m, float) for m in (real.A, real.B, real.C))
    n = A.shape[0]
    zr, zi = Fraction(float(np.cos(w))), Fraction(float(np.sin(w)))
    # Complex numbers as pairs of Fractions; Gaussian elimination with exact arithmetic.
    M = [[((zr if i == j else 0) - Fraction(float(A[i, j])), zi if i == j else Fraction(0))
          for j in range(n)] + [(Fraction(float(B[i, 0])), Fraction(0))] for i in range(n)]

    def mul(a, b):
        return (a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0])

    def div(a, b):
        d = b[0] * b[0] + b[1] * b[1]
        return ((a[0] * b[0] + a[1] * b[1]) / d, (a[1] * b[0] - a[0] * b[1]) / d)

    for k in range(n):
        p = next(i for i in range(k, n) if M[i][k] != (0, 0))
        M[k], M[p] = M[p], M[k]
        for i in range(k + 1, n):
            f = div(M[i][k], M[k][k])
            M[i] = [(M[i][j][0] - mul(f, M[k][j])[0], M[i][j][1] - mul(f, M[k][j])[1])
                    for j in range(n + 1)]
    x = [None] * n
    for k in range(n - 1, -1, -1):
        acc = M[k][n]
        for j in range(k + 1, n):
            t = mul(M[k][j], x[j])
            acc = (acc[0] - t[0], acc[1] - t[1])
        x[k] = div(acc, M[k][k])
    re = sum(Fraction(float(C[0, i])) * x[i][0] for i in range(n)) + Fraction(float(real.D))
    im = sum(Fraction(float(C[0, i])) * x[i][1] for i in range(n))
    return complex(float(re), float(im))


def _loop_of_unstable_plant():
    """``P = 1/(s^2 - 1)`` (open-loop unstable) in a PD loop, sampled: the loop is stable."""
    P = ct.c2d(ct.tf([1.0], [1.0, 0.0, -1.0]), DT)
    K = ct.c2d(ct.tf([20.0, 100.0], [0.001, 1.0]), DT)
    return ct.feedback(P * K, 1)


MODELS = {
    "stable": ct.ss(ct.tf([1.0, 0.3], [1.0, -1.2, 0.5], DT)),
    "light damping (zeta 0.001)": ct.ss(ct.c2d(ct.tf([1.0], [1.0, 2 * 0.001 * 300, 300.0**2]),
                                               DT)),
    "defective (pole 0.9 twice, delay states)": ct.ss(ct.tf([1.0], [1.0, -1.8, 0.81, 0, 0],
                                                            DT)),
    "stabilized unstable plant": ct.ss(_loop_of_unstable_plant()),
}


@pytest.mark.parametrize("name", list(MODELS))
def test_schur_responses_against_exact_rationals_laub_and_freqz(name):
    sys = MODELS[name]
    real = realization(sys.A, sys.B, sys.C, sys.D)
    assert np.max(np.abs(real.poles())) < 1
    w = np.linspace(0.0, np.pi, 257)
    got = realization_responses([real, real], w)
    assert got.shape == (2, w.size)
    laub = realization_frequency_response(real, w)
    num, den = (np.ravel(v) for v in ct.tfdata(ct.tf(sys))[:2])
    _, ref = sig.freqz(np.concatenate([np.zeros(den.size - num.size), num]), den, worN=w)
    scale = np.abs(laub).max()
    assert_allclose(got[0], laub, rtol=0, atol=1e-9 * scale)
    assert_allclose(got[0], ref, rtol=0, atol=1e-8 * scale)
    assert np.array_equal(got[0], got[1])
    for k in (0, 3, 64, 200, 256):
        ex = _exact(real, w[k])
        assert abs(got[0, k] - ex) <= 1e-10 * max(abs(ex), 1e-3 * scale)


def test_schur_responses_of_a_static_gain_and_bad_entries():
    g = realization(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), 2.5)
    assert_allclose(realization_responses([g], [0.0, 1.0]), [[2.5, 2.5]])
    with pytest.raises(SystemTypeError, match="entry 0"):
        realization_responses([MODELS["stable"]], [0.0])


@settings(max_examples=25, deadline=None)
@given(st.integers(3, 40), st.integers(1, 4), st.integers(0, 2**31 - 1))
def test_shared_envelope_is_the_envelope(n_table, n_weights, seed):
    rng = np.random.default_rng(seed)
    om = np.concatenate([[0.0], np.sort(rng.uniform(0.01, np.pi - 0.01, n_table - 2)),
                         [np.pi]])
    om = np.unique(om)
    other = np.linspace(0.0, np.pi, n_table)
    weights = [MultiplicativeWeight((om.copy() if i % 2 else om,
                                     rng.uniform(0, 2, om.size))) for i in range(n_weights)]
    weights.append(MultiplicativeWeight((other, rng.uniform(0, 2, other.size))))
    M = int(rng.integers(8, 200))
    grid = 2 * np.pi * np.arange(M // 2 + 1) / M
    h = np.pi / M
    cache: dict = {}
    for w in weights:
        assert np.array_equal(shared_envelope(w, grid - h, grid + h, cache, "cells"),
                              w.envelope(grid - h, grid + h))
        assert np.array_equal(shared_envelope(w, grid, grid, cache, "points"),
                              w.envelope(grid, grid))
    # One index per distinct table frequencies (om and its copies, and the other table).
    assert len(cache["cells"]) == 2 and len(cache["points"]) == 2


def test_envelope_index_of_another_table_is_refused():
    a = MultiplicativeWeight((np.array([0.0, 1.0, np.pi]), np.array([0.1, 0.2, 0.5])))
    b = MultiplicativeWeight((np.array([0.0, 2.0, np.pi]), np.array([0.1, 0.2, 0.5])))
    lo = np.array([0.5])
    with pytest.raises(ParameterError, match="another table"):
        b.envelope(lo, lo, index=a.envelope_index(lo, lo))
