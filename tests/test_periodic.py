"""Disturbances periodic in the machine: the steady state against the closed-form phasor
solution ``Z = (e^{j theta} I - M)^{-1} c`` on dense numpy, and the warning."""

from __future__ import annotations

import math
import warnings

import control as ct
import numpy as np
import pytest

from liftedilc.errors import NonFiniteError, NotTrialPeriodicWarning
from liftedilc.laws.q_filtered import QFilteredLaw
from liftedilc.noreset import noreset_model, simulate_noreset
from liftedilc.periodic import PeriodicDisturbance, check_trial_periodic, converged_error

DT = 0.01


def _model(N: int = 40):
    sys = ct.ss([[0, 1], [-64, -8.0]], [[0, 0], [64, 32]], [[1, 0]], [[0, 0]])
    loop = ct.c2d(sys, DT)
    h = np.array([float((loop.C @ np.linalg.matrix_power(loop.A, k) @ loop.B[:, :1])[0, 0])
                  for k in range(12)])
    taps = 0.5 * h[::-1] / float(np.sum(np.abs(h))) ** 2
    law = QFilteredLaw(taps, 11, N, Q=ct.tf([0.25 * math.sqrt(0.9)], [1, -0.75], DT),
                       zero_phase=True)
    return noreset_model(loop, law)


def _phasor_error(m, d: PeriodicDisturbance) -> np.ndarray:
    """Complex ``E`` with ``e_k = Im(E e^{j theta k})`` in the steady state (dense numpy)."""
    theta = d.omega * m.n_in * m.dt
    w_hat = d.amplitude * np.exp(1j * (d.omega * np.arange(m.n_in) * m.dt + d.phase))
    Gw = m.Gw[0].to_dense()[-m.N:]
    assert m.space == "input"
    Md = m.to_dense()
    BL = np.column_stack([m.law.update(np.zeros(m.n_in), e) for e in np.eye(m.N)])
    c = np.concatenate([m.Gamma_w @ w_hat, -BL @ (Gw @ w_hat)])
    Z = np.linalg.solve(np.exp(1j * theta) * np.eye(Md.shape[0]) - Md, c)
    x, u = Z[:m.n], Z[m.n:]
    G = m.G.to_dense()[-m.N:]
    return -(m.O @ x + G @ u + Gw @ w_hat)


@pytest.mark.parametrize("periods_per_trial", [1.0, 1.37])
def test_steady_state_matches_the_phasor_solution(periods_per_trial):
    m = _model()
    omega = 2 * math.pi * periods_per_trial / (m.n_in * DT)
    d = PeriodicDisturbance(2.0, omega, 0.3)
    K = 120
    h = simulate_noreset(m, None, lambda k: d.trial(k, m.n_in, dt=DT, q=1), K)
    E = _phasor_error(m, d)
    theta = omega * m.n_in * DT
    for k in (K - 2, K - 1, K):
        assert np.allclose(h.errors[k], np.imag(E * np.exp(1j * theta * k)), rtol=0,
                           atol=1e-9 * np.max(np.abs(E)))


def test_synchronized_learning_helps_and_drift_is_warned():
    m = _model()
    sync = PeriodicDisturbance(1.0, 2 * math.pi / (m.n_in * DT))
    res = converged_error(m, sync, trials=120)
    assert res.synchronized and abs(res.theta) < 1e-9
    assert res.gain < 0.6                          # learning removes half of it
    assert check_trial_periodic(sync, m.n_in, dt=DT)
    drift = PeriodicDisturbance(1.0, 2 * math.pi * 1.45 / (m.n_in * DT))
    res2 = converged_error(m, drift, trials=120)
    assert not res2.synchronized
    assert res2.theta == pytest.approx(0.45 * 2 * math.pi, abs=1e-9)
    assert res2.gain > 1.0                         # learning a drifting signal hurts
    with pytest.warns(NotTrialPeriodicWarning, match=r"moves by 2\.827 rad"):
        assert not check_trial_periodic(drift, m.n_in, dt=DT, result=res2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_trial_periodic(sync, m.n_in, dt=DT)     # no warning when synchronized


def test_bad_disturbances_are_refused():
    with pytest.raises(NonFiniteError, match="amplitude"):
        PeriodicDisturbance(float("nan"), 1.0)
    with pytest.raises(ValueError, match="omega"):
        PeriodicDisturbance(1.0, -2.0)
