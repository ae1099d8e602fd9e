"""Tests of liftedilc.laws: Arimoto laws, LTI filters, Q-filters, norm-optimal ILC."""

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as sig
from numpy.testing import assert_allclose

from liftedilc import (
    CausalToeplitz,
    DimensionError,
    NormOptimalLaw,
    ParameterError,
    Toeplitz,
    current_iteration_law,
    lift,
    p_type,
    q_filter,
)
from liftedilc.apps.amb import amb_linear_model
from liftedilc.errors import SampleTimeError
from liftedilc.laws import d_type, lti_filter, pd_type, pi_filter, riccati_sweep


def _section(M_ext, N, lead):
    """Rows ``lead..lead+N-1`` of an extended-window matrix, columns of the trial."""
    return M_ext[lead:lead + N, :N]


@pytest.mark.parametrize("lead", [0, 2])
def test_arimoto_laws_against_explicit_matrices(lead):
    N, dt, kp, kd = 12, 0.01, 0.7, 0.03
    n = N + lead
    Dm = (np.eye(n) - np.eye(n, k=-1)) / dt         # backward difference, extended window
    assert_allclose(p_type(kp, N, lead=lead).to_dense(), _section(kp * np.eye(n), N, lead),
                    atol=1e-15)
    assert_allclose(d_type(kd, N, dt=dt, lead=lead).to_dense(), _section(kd * Dm, N, lead),
                    atol=1e-12)
    got = pd_type(kp, kd, N, dt=dt, lead=lead)
    assert_allclose(got.to_dense(), _section(kp * np.eye(n) + kd * Dm, N, lead), atol=1e-12)
    assert isinstance(got, CausalToeplitz if lead == 0 else Toeplitz)
    # Sample by sample: kp e(m) + kd (e(m) - e(m-1))/dt at m = n + lead, samples outside the
    # trial window (m >= N, m < 0) are not available and count as zero.
    x = np.random.default_rng(0).standard_normal(N)

    def at(m):
        return x[m] if 0 <= m < N else 0.0
    want = [kp * at(i + lead) + kd * (at(i + lead) - at(i + lead - 1)) / dt for i in range(N)]
    assert_allclose(got.matvec(x), want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("system, dt", [
    (ct.tf([0.5, 1.0], [1.0, 0.0]), 1e-3),             # the paper's Q(s), integrator
    (ct.tf([2.0], [1.0, -1.0]), 0.01),                  # unstable first order
    (ct.tf([1.0, 3.0], [1.0, 2.0, 5.0]), 0.05),         # lightly damped, with zero
])
def test_lti_filter_matches_time_domain(system, dt):
    N = 150
    F = lti_filter(system, N, dt=dt)
    x = np.random.default_rng(1).standard_normal(N)
    ref = ct.forced_response(ct.c2d(ct.ss(system), dt, "tustin"), T=dt * np.arange(N), U=x)
    y = np.ravel(ref.outputs)
    assert_allclose(F @ x, y, rtol=0, atol=1e-10 * np.abs(y).max())


def test_pi_filter_is_tustin_of_pi():
    dt = 1e-3
    F = pi_filter(0.5, 1.0, 4, dt=dt)
    assert_allclose(F.column, [0.5 + dt / 2, dt, dt, dt], rtol=1e-12)


def test_q_filters_causal_and_zero_phase():
    N, dt = 300, 1e-4
    b, a = sig.butter(2, 200.0, fs=1 / dt)
    x = np.random.default_rng(2).standard_normal(N)
    F = q_filter((2, 200.0), N, dt=dt)
    assert_allclose(F @ x, sig.lfilter(b, a, x), rtol=0, atol=1e-10)
    Q = q_filter((2, 200.0), N, dt=dt, zero_phase=True)
    Qd = Q.to_dense()
    assert_allclose(Qd, Qd.T, atol=1e-15)
    Fd = F.to_dense()
    # Zero phase is forward-backward filtering from zero state: F^T F on the whole window.
    assert_allclose(Qd, Fd.T @ Fd, rtol=0, atol=1e-13)
    by_hand = sig.lfilter(b, a, sig.lfilter(b, a, x)[::-1])[::-1]
    assert_allclose(Q @ x, by_hand, rtol=0, atol=1e-10)
    with pytest.raises(ParameterError, match="Nyquist"):
        q_filter((2, 6000.0), N, dt=dt)
    with pytest.raises(SampleTimeError):
        q_filter((2, 100.0), N)


PLANTS = [
    (ct.tf([1.0], [1.0, 1.0]), 0.1, (1.0, 1e-2, 0.0)),
    (ct.tf([1.0], [1.0, -2.0]), 0.01, (1.0, 1e-3, 1e-4)),       # unstable
    (amb_linear_model()[0, 0], 1e-5, (1e12, 1.0, 0.0)),          # AMB, relative degree 3
    (amb_linear_model()[0, 0], 1e-5, (1e12, 0.5, 0.5)),
]


@pytest.mark.parametrize("plant, dt, weights", PLANTS)
def test_norm_optimal_closed_form_and_riccati_agree(plant, dt, weights):
    N = 250
    G = lift(plant, N, dt=dt)
    we, wdu, wu = weights
    law = NormOptimalLaw(G, we=we, wdu=wdu, wu=wu)
    rng = np.random.default_rng(4)
    e = rng.standard_normal(N) * 1e-3
    u = rng.standard_normal(N)
    dense = law.update(u, e, method="dense")
    ricc = law.update(u, e, method="riccati")
    assert_allclose(ricc, dense, rtol=0, atol=1e-9 * np.abs(dense - u).max())
    # Independent dense reference: the stacked least-squares problem.
    Gd = G.to_dense()
    A = np.vstack([np.sqrt(we) * Gd, np.sqrt(wdu) * np.eye(N), np.sqrt(wu) * np.eye(N)])
    rhs = np.concatenate([np.sqrt(we) * e, np.zeros(N), -np.sqrt(wu) * u])
    du = np.linalg.lstsq(A, rhs, rcond=None)[0]
    assert_allclose(dense - u, du, rtol=0, atol=1e-9 * np.abs(du).max())


def test_norm_optimal_learning_matrix_and_trial_operator():
    N = 60
    G = lift(ct.tf([1.0], [1.0, 1.0]), N, dt=0.1)
    beta = 1e-2
    law = NormOptimalLaw(G, we=1.0, wdu=beta)
    Gd = G.to_dense()
    L = law.learning_matrix()
    assert_allclose(L, np.linalg.solve(Gd.T @ Gd + beta * np.eye(N), Gd.T), atol=1e-12)
    T = np.eye(N) - Gd @ L
    assert_allclose(T, beta * np.linalg.inv(Gd @ Gd.T + beta * np.eye(N)), atol=1e-10)
    assert np.linalg.norm(T, 2) <= 1.0
    Tu = law.trial_operator_u()
    assert_allclose(Tu, beta * np.linalg.inv(Gd.T @ Gd + beta * np.eye(N)), atol=1e-10)


def test_norm_optimal_bad_input():
    with pytest.raises(ParameterError, match="plant inversion"):
        NormOptimalLaw(we=1.0, wdu=0.0, wu=0.0)
    with pytest.raises(ParameterError, match="we must be > 0"):
        NormOptimalLaw(we=-1.0, wdu=1.0)
    G = CausalToeplitz([1.0, 0.5, 0.25])
    with pytest.raises(TypeError, match="realization"):
        riccati_sweep(G, np.ones(3), np.zeros(3), wdu=1.0)


def test_current_iteration_law_pieces():
    N, dt = 40, 1e-3
    law = current_iteration_law(ct.tf([1.5, 2.5], [1, 0]), ct.tf([0.5, 1], [1, 0]), N, dt=dt)
    assert law.N == N
    assert_allclose(law.P_operator().column, pi_filter(1.5, 2.5, N, dt=dt).column, rtol=1e-12)
    e = np.linspace(0, 1, N)
    assert_allclose(law.learn(e), pi_filter(0.5, 1.0, N, dt=dt) @ e, rtol=1e-12)
    none = current_iteration_law(None, np.eye(N), N, dt=dt)
    assert none.P is None and none.P_operator() is None
    with pytest.raises(DimensionError):
        current_iteration_law(None, np.eye(N + 1), N, dt=dt)


def test_riccati_sweep_is_optimal_at_large_N():
    # No dense reference at this N: check the optimality condition with FFT matvecs,
    # we G^T (e - G du) = (wdu + wu) du + wu u, on the stabilized AMB loop (an open-loop
    # unstable plant over 60 ms grows like exp(201.6 t) and is ill-posed for any method).
    from liftedilc import inner_loop
    from liftedilc.apps.amb import amb_feedback
    N = 6000
    G = inner_loop(amb_linear_model(), amb_feedback(), dt=1e-5).maps(N).y_setpoint
    we, wdu, wu = 1.0, 1e-4, 1e-5
    rng = np.random.default_rng(7)
    e, u = rng.standard_normal(N) * 1e-3, rng.standard_normal(N) * 1e-3
    du = NormOptimalLaw(G, we=we, wdu=wdu, wu=wu).update(u, e) - u   # auto: Riccati > 1500
    lhs = we * G.rmatvec(e - G.matvec(du, method="convolution"), method="convolution")
    rhs = (wdu + wu) * du + wu * u
    assert_allclose(lhs, rhs, rtol=0, atol=1e-9 * np.abs(rhs).max())


@pytest.mark.parametrize("plant, dt, weights", [
    (ct.tf([1.0], [1.0, 1.0]), 0.1, (1.0, 1e-2, 0.0)),
    (ct.tf([1.0], [1.0, 0.02, 1.0]), 0.05, (1.0, 1e-3, 1e-4)),      # lightly damped
    (ct.tf([1.0], [1.0, 2.0, 0.0]), 0.02, (1.0, 1e-4, 1e-5)),       # a pole at s = 0
])
def test_riccati_sweep_with_frozen_gains_matches_the_dense_solve(plant, dt, weights):
    """Once P_i has converged the sweep runs its LTI recursions as convolutions; the
    transient at the trial end stays exact. Reference: the normal equations solved densely
    by numpy, ``(we G^T G + (wdu + wu) I) du = we G^T e - wu u``."""
    N = 2000
    G = lift(plant, N, dt=dt)
    we, wdu, wu = weights
    rng = np.random.default_rng(11)
    e, u = rng.standard_normal(N), rng.standard_normal(N)
    Gd = G.to_dense()
    ref = np.linalg.solve(we * Gd.T @ Gd + (wdu + wu) * np.eye(N), we * Gd.T @ e - wu * u)
    du = riccati_sweep(G, e, u, we=we, wdu=wdu, wu=wu)
    assert_allclose(du, ref, rtol=0, atol=1e-10 * np.abs(ref).max())


@pytest.mark.parametrize("wu", [0.0, 1e-14])
def test_norm_optimal_error_map_of_an_ill_conditioned_plant(wu):
    """A small wdu against a lifted plant with a tiny singular value: ``we G G^T + wdu I``
    has condition ~1e14, and forming the error map by a solve (or as ``I - G L_e``) was 0.2 %
    off, outside the certificate's bracket. Reference: ``||T||_2 = wdu / (we s_min^2 + wdu +
    wu)`` (``T = wdu (we G G^T + (wdu + wu) I)^-1``), with ``s_min`` of ``G`` as
    ``1 / ||G^-1||_2``, ``G^-1`` (lower-triangular Toeplitz) by forward substitution in long
    double: independent of the law's construction."""
    from liftedilc import certify

    # 1/(s^2 - 900) (a levitated mass) in a filtered PD loop, N = 500, dt = 0.5 ms.
    P = ct.tf([1.0], [1, 0, -900.0])
    K = ct.tf([188.15017717296786, 16525.0], [0.0007957747154594767, 1])
    loop = ct.feedback(ct.c2d(P * K, 5e-4), 1)
    N, wdu = 500, 1e-14
    G = lift(loop, N)
    g = np.asarray(G.column, dtype=np.longdouble)
    c = np.zeros(N, dtype=np.longdouble)
    c[0] = 1 / g[0]
    for n in range(1, N):
        c[n] = -np.dot(g[1:n + 1], c[n - 1::-1]) / g[0]
    Ginv = sla.toeplitz(c.astype(float), np.zeros(N))
    s_min = 1 / np.linalg.norm(Ginv, 2)
    true = wdu / (s_min**2 + wdu + wu)
    law = NormOptimalLaw(G, we=1.0, wdu=wdu, wu=wu)
    cert = certify(law.trial_maps(G).error)
    assert cert.lower <= true * (1 + 1e-9) and true * (1 - 1e-9) <= cert.upper
    assert_allclose(cert.upper, true, rtol=1e-9)
