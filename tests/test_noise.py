"""Trial-stationary noise covariance (liftedilc.noise) against Monte Carlo and frequency."""

import control as ct
import numpy as np
import pytest
import scipy.signal as sig
from numpy.testing import assert_allclose

from liftedilc import DimensionError, lift
from liftedilc.errors import NumericalError
from liftedilc.laws.q_filtered import QFilteredLaw
from liftedilc.noise import frequency_noise_rms, stationary_noise
from liftedilc.operators import fir_frequency_response

P = ct.tf([0.4, 0.2], [1, -1.1, 0.3], 1.0)
QF = ct.tf([0.2, 0.2], [1, -0.6], 1.0)
TAPS, LEAD = 0.5 * np.array([0.1, 0.5, 0.3, 0.05]), 2


def _maps(N):
    law = QFilteredLaw(TAPS, LEAD, N, Q=QF)
    G = lift(P, N + LEAD)
    Tu = law.trial_maps(G).input.matmat(np.eye(N + LEAD))
    # Noise enters the measured error (e~ = e - n): u_{k+1} = T_u u_k + ... - Q L n_k.
    B = np.column_stack([law.update(np.zeros(N + LEAD), c) for c in np.eye(N)])
    return law, G, Tu, B


def test_scalar_recursion_textbook_value():
    # u_{k+1} = a u_k - b n_k: var = b^2 sigma^2 / (1 - a^2) (AR(1) process).
    r = stationary_noise(np.array([[0.9]]), np.array([[1.0]]), 0.5)
    assert_allclose(r.rms["input"] ** 2, 0.25 / (1 - 0.81), rtol=1e-12)


def test_lifted_covariance_matches_a_monte_carlo_run():
    N = 30
    law, G, Tu, B = _maps(N)
    sigma = 0.01
    Ge = G.to_dense()[LEAD:]
    res = stationary_noise(Tu, B, sigma, outputs={"error": (-Ge, None)})
    rng = np.random.default_rng(7)
    num, den = (np.ravel(v) for v in ct.tfdata(P)[:2])
    u = np.zeros(N + LEAD)
    samples_u, samples_e = [], []
    for k in range(3000):
        _, y = sig.dlsim((num, den, 1.0), np.concatenate([u, [0.0]]))
        e = -np.ravel(y)[1 + LEAD: 1 + N + LEAD]           # r = 0: noise only
        if k >= 200:
            samples_u.append(u.copy())
            samples_e.append(e)
        u = law.update(u, e - sigma * rng.standard_normal(N))
    mc_u = np.sqrt(np.mean(np.square(samples_u)))
    mc_e = np.sqrt(np.mean(np.square(samples_e)))
    # 2800 correlated trials: a few per cent of statistical scatter.
    assert_allclose(res.rms["input"], mc_u, rtol=0.05)
    assert_allclose(res.rms["error"], mc_e, rtol=0.05)


def test_long_window_approaches_the_frequency_formula():
    N = 200
    law, G, Tu, B = _maps(N)
    sigma = 1.0
    res = stationary_noise(Tu, B, sigma)
    w = np.linspace(0, np.pi, 4001)
    z = np.exp(1j * w)
    q, g = QF(z), z * P(z)          # the shifted plant: g_k = h_{k+1}
    ell = fir_frequency_response(TAPS, LEAD, w)
    ref = frequency_noise_rms(q * ell, q * (1 - ell * g), sigma)
    assert_allclose(res.rms["input"], ref, rtol=0.03)


def test_divergent_map_and_bad_shapes():
    with pytest.raises(NumericalError, match="without bound"):
        stationary_noise(np.array([[1.2]]), np.array([[1.0]]), 0.1)
    with pytest.raises(DimensionError, match="rows"):
        stationary_noise(np.eye(2) * 0.5, np.ones((3, 1)), 0.1)


@pytest.mark.parametrize("seed, radius, n", [(0, 0.6, 40), (1, 0.97, 80), (2, 0.995, 30)])
def test_doubling_sum_against_scipy_lyapunov(seed, radius, n):
    """The doubling sum against scipy's solver, non-normal maps near the unit circle."""
    import scipy.linalg as sla

    rng = np.random.default_rng(seed)
    # a non-normal map: a Jordan-like upper part scaled to spectral radius `radius`
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    T = Q @ (np.diag(radius * rng.uniform(0.3, 1.0, n)) + 0.3 * np.triu(
        rng.standard_normal((n, n)), 1) / np.sqrt(n)) @ Q.T
    assert np.max(np.abs(np.linalg.eigvals(T))) < 1
    B = rng.standard_normal((n, 3))
    M = rng.standard_normal((5, n))
    Mn = rng.standard_normal((5, 3))
    res = stationary_noise(T, B, 0.3, outputs={"y": (M, Mn)})
    X = sla.solve_discrete_lyapunov(T, 0.09 * B @ B.T)
    assert_allclose(res.covariance, X, rtol=0, atol=1e-9 * np.abs(X).max())
    cov = M @ X @ M.T + 0.09 * Mn @ Mn.T
    assert_allclose(res.rms["y"], np.sqrt(np.trace(cov) / 5), rtol=1e-9)
    assert_allclose(res.peak_std["y"], np.sqrt(np.max(np.diag(cov))), rtol=1e-9)


def test_map_on_the_unit_circle_falls_back_and_is_refused():
    # eigenvalue exactly 1 (a rotation block): powers never decay, the spectrum decides
    R = np.array([[0.0, -1.0], [1.0, 0.0]])
    with pytest.raises(NumericalError, match="without bound"):
        stationary_noise(R, np.eye(2), 0.1)
