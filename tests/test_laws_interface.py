"""Every learning law behind the LearningLaw protocol: trial maps against trials run
sample by sample (scipy), both call forms of norm-optimal ILC, records, errors."""

import json

import control as ct
import numpy as np
import pytest
import scipy.signal as sig
from numpy.testing import assert_allclose

from liftedilc import lift, q_filter
from liftedilc.errors import NumericalError, SystemTypeError
from liftedilc.laws import (
    ArimotoLaw,
    CurrentIterationLaw,
    FIRLaw,
    LearningLaw,
    NormOptimalLaw,
    current_iteration_law,
    is_learning_law,
    pd_type,
)
from liftedilc.operators import to_dense

N, DT = 60, 0.02
PLANT = ct.tf([2.0, 1.0], [1.0, 1.2, 4.0])        # lightly damped, relative degree 1
UNSTABLE = ct.tf([1.0], [1.0, -0.8])


def _zoh(plant):
    ss = ct.ss(plant)
    A, B, C, D, _ = sig.cont2discrete((ss.A, ss.B, ss.C, ss.D), DT, method="zoh")
    return A, B.ravel(), C.ravel(), float(D.item())


def _trial(plant, ff, r, P=None):
    """One trial from rest, sample by sample: ``u(n) = ff(n) + P (r(n) - y(n))``.

    ``P``: a discrete state-space filter (the real-time part) or None. Returns the applied
    ``u(0..N-1)`` and the lifted error ``r(1..N) - y(1..N)``.
    """
    A, B, C, _ = _zoh(plant)
    x = np.zeros(A.shape[0])
    if P is not None:
        Ap, Bp, Cp, Dp = (np.atleast_2d(np.asarray(M, float)) for M in (P.A, P.B, P.C, P.D))
        xp = np.zeros(Ap.shape[0])
    u = np.zeros(N)
    y = np.zeros(N + 1)
    for n in range(N + 1):
        y[n] = C @ x
        if n == N:
            break
        u[n] = ff[n]
        if P is not None:
            en = r[n] - y[n]
            u[n] += float((Cp @ xp).item() + Dp.item() * en) if Ap.size else Dp.item() * en
            xp = Ap @ xp + Bp.ravel() * en if Ap.size else xp
        x = A @ x + B * u[n]
    return u, r[1:] - y[1:]


def _run(law, plant, r, trials, P=None):
    ff = np.zeros(N)
    U, E = [], []
    for _ in range(trials):
        u, e = _trial(plant, ff, r, P)
        U.append(u)
        E.append(e)
        ff = law.update(u, e)
    return np.array(U), np.array(E)


def _check_maps(maps, U, E):
    Te, Tu = to_dense(maps.error), to_dense(maps.input)
    for k in range(len(E) - 1):
        assert_allclose(Te @ E[k], E[k + 1], rtol=0, atol=1e-9 * np.abs(E[k]).max())
    dU = np.diff(U, axis=0)
    for k in range(len(dU) - 1):
        assert_allclose(Tu @ dU[k], dU[k + 1], rtol=0, atol=1e-9 * np.abs(dU[k]).max())


R = np.concatenate([[0.0], np.sin(np.linspace(0.1, 4.0, N))])    # r(0) = 0


@pytest.mark.parametrize("plant", [PLANT, UNSTABLE])
@pytest.mark.parametrize("L", [pd_type(0.8, 0.01, N, dt=DT), pd_type(0.8, 0.01, N, dt=DT, lead=1),
                               np.tril(np.full((N, N), 0.02)) + 0.5 * np.eye(N)])
def test_arimoto_law_maps_match_trials(plant, L):
    law = ArimotoLaw(L)
    U, E = _run(law, plant, R, 5)
    _check_maps(law.trial_maps(lift(plant, N, dt=DT)), U, E)


@pytest.mark.parametrize("plant", [PLANT, UNSTABLE])
@pytest.mark.parametrize("Q", ["pi", "zero-phase", "dense"])
def test_current_iteration_law_maps_match_trials(plant, Q):
    Qop = {"pi": ct.tf([0.5, 0.3], [1.0, 0.0]),
           "zero-phase": q_filter((2, 3.0), N, dt=DT, zero_phase=True),
           "dense": 0.4 * np.eye(N)}[Q]
    law = current_iteration_law(ct.tf([0.3, 0.5], [1.0, 0.0]), Qop, N, dt=DT)
    U, E = _run(law, plant, R, 5, P=law.realtime)
    _check_maps(law.trial_maps(lift(plant, N, dt=DT)), U, E)
    assert law.realtime is law.P


def test_norm_optimal_bound_forms_and_maps():
    G = lift(PLANT, N, dt=DT)
    law = NormOptimalLaw(G, we=1.0, wdu=1e-3)
    bound = NormOptimalLaw(we=1.0, wdu=1e-3).for_plant(G)
    e, u = np.cos(np.arange(N)), np.zeros(N)
    for method in ("dense", "riccati"):
        assert np.array_equal(bound.update(u, e, method=method), law.update(u, e, method=method))
    assert bound == law and bound.N == N
    U, E = _run(bound, PLANT, R, 5)
    _check_maps(bound.trial_maps(G), U, E)
    # The model error case: the law designed on G, applied to another plant.
    G2 = lift(ct.tf([2.2, 1.0], [1.0, 1.0, 4.0]), N, dt=DT)
    U, E = _run(bound, ct.tf([2.2, 1.0], [1.0, 1.0, 4.0]), R, 5)
    _check_maps(bound.trial_maps(G2), U, E)


def test_norm_optimal_with_input_weight_is_not_incremental():
    G = lift(PLANT, N, dt=DT)
    law = NormOptimalLaw(G, we=1.0, wdu=1e-3, wu=1e-3)
    maps = law.trial_maps(G)
    assert not maps.incremental
    U, E = _run(law, PLANT, R, 40)
    # Deviations from the fixed point: u_inf solves u = L_u u + L_e (e* - G u).
    Gd = G.to_dense()
    L_u, L_e = law.operators()
    e_star = E[0] + Gd @ U[0]
    u_inf = np.linalg.solve(np.eye(N) - L_u + L_e @ Gd, L_e @ e_star)
    e_inf = e_star - Gd @ u_inf
    Te, Tu = to_dense(maps.error), to_dense(maps.input)
    for k in range(3):
        assert_allclose(Tu @ (U[k] - u_inf), U[k + 1] - u_inf, rtol=0,
                        atol=1e-9 * np.abs(U[k] - u_inf).max())
        assert_allclose(Te @ (E[k] - e_inf), E[k + 1] - e_inf, rtol=0,
                        atol=1e-8 * np.abs(E[k] - e_inf).max())


def test_norm_optimal_strongly_unstable_plant_is_a_numerical_error():
    G = lift(ct.tf([1.0], [1.0, -50.0]), 300, dt=0.01)      # grows like exp(0.5 n)
    with pytest.raises(NumericalError, match="not numerically positive definite"):
        NormOptimalLaw(G, we=1.0, wdu=1e-3).update(np.zeros(300), np.ones(300),
                                                   method="dense")


def test_norm_optimal_unbound_and_bad_calls():
    law = NormOptimalLaw(we=1.0, wdu=1e-2)
    assert is_learning_law(law)
    with pytest.raises(SystemTypeError, match="for_plant"):
        _ = law.N
    with pytest.raises(SystemTypeError, match="no plant"):
        law.update(np.zeros(3), np.zeros(3))
    G = lift(PLANT, 3, dt=DT)
    with pytest.raises(TypeError):              # update(u, e) only: the plant is bound
        NormOptimalLaw(G, we=1.0, wdu=1e-2).update(G, np.zeros(3), np.zeros(3))
    with pytest.raises(SystemTypeError, match="keyword-only"):
        NormOptimalLaw(1.0, wdu=1e-2)           # weights are keyword-only


def test_every_law_implements_the_protocol_and_records_json():
    G = lift(PLANT, N, dt=DT)
    laws = [ArimotoLaw(pd_type(0.8, 0.01, N, dt=DT), label="PD"),
            current_iteration_law(ct.tf([0.3, 0.5], [1.0, 0.0]), 0.5, N, dt=DT),
            CurrentIterationLaw(P=None, Q=q_filter((2, 3.0), N, dt=DT, zero_phase=True)),
            NormOptimalLaw(G, we=1.0, wdu=1e-3),
            FIRLaw([0.5, 1.0, 0.2], 1, N, window="truncated")]
    for law in laws:
        assert isinstance(law, LearningLaw) and is_learning_law(law)
        assert law.N == N and isinstance(law.name, str) and law.name
        rec = json.loads(json.dumps(law.record()))
        assert rec["family"] in {"arimoto", "current_iteration", "norm_optimal", "fir"}
        out = law.update(np.zeros(N), np.ones(N))
        assert out.shape == (N,)
