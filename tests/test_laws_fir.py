"""FIRLaw: trial maps against trials run sample by sample with scipy.signal.dlsim."""

import control as ct
import numpy as np
import pytest
import scipy.signal as sig
from numpy.testing import assert_allclose

from liftedilc import DimensionError, lift
from liftedilc.errors import InvalidChoiceError
from liftedilc.laws import FIRLaw, LearningLaw, is_learning_law
from liftedilc.operators import to_dense

N = 40
PLANTS = {
    "stable": ct.tf([1.0, 2.0], [1.0, 3.0, 2.0]),        # relative degree 1, with a zero
    "unstable": ct.tf([1.0], [1.0, -1.5]),               # pole at +1.5 1/s
    "third-order": ct.tf([30.0], [1.0, 6.0, 11.0, 6.0]),  # relative degree 3 (sampling zeros)
}
DT = 0.05


def _dlsim_trial(plant, u, lead):
    """Run one trial from rest: input samples at times -lead .. N-1, error at 1 .. N.

    The plant is sampled (ZOH) by scipy, independently of the library's lifting.
    """
    ss = ct.ss(plant)
    A, B, C, D, _ = sig.cont2discrete((ss.A, ss.B, ss.C, ss.D), DT, method="zoh")
    # One more input sample (its value does not reach y(N): the plant is strictly proper).
    _, y, _ = sig.dlsim((A, B, C, D, DT), np.concatenate([u, [0.0]]))
    return np.ravel(y)[lead + 1: lead + 1 + N]              # y(1 .. N)


def _run(plant, law, r, trials):
    u = np.zeros(law.input_length)
    E, U = [], []
    for _ in range(trials):
        e = r - _dlsim_trial(plant, u, law.lead if law.window == "pre-actuated" else 0)
        E.append(e)
        U.append(u)
        u = law.update(u, e)
    return np.array(E), np.array(U)


def _taps(lead):
    # A plausible inverse-like learning filter: lead taps first, then causal ones.
    return np.concatenate([np.linspace(0.6, 0.2, lead), [1.5, -0.4, 0.1]]) if lead else \
        np.array([1.5, -0.4, 0.1])


@pytest.mark.parametrize("name", list(PLANTS))
@pytest.mark.parametrize("window, lead", [("pre-actuated", 2), ("pre-actuated", 0),
                                          ("truncated", 2)])
def test_fir_trial_maps_against_time_domain_trials(name, window, lead):
    plant = PLANTS[name]
    law = FIRLaw(_taps(lead), lead, N, window=window)
    assert is_learning_law(law) and isinstance(law, LearningLaw)
    r = np.sin(np.linspace(0.0, 3.0, N)) + 0.3
    E, U = _run(plant, law, r, 5)
    G = lift(plant, law.input_length, dt=DT)                # covers the input window
    maps = law.trial_maps(G)
    Te, Tu = to_dense(maps.error), to_dense(maps.input)
    assert Te.shape == (N, N) and Tu.shape == (law.input_length, law.input_length)
    for k in range(len(E) - 1):
        assert_allclose(Te @ E[k], E[k + 1], rtol=0, atol=1e-9 * np.abs(E[k]).max())
    # Input space: u_{k+1} - u_k = T_u (u_k - u_{k-1}) (the fixed point drops out).
    dU = np.diff(U, axis=0)
    for k in range(len(dU) - 1):
        assert_allclose(Tu @ dU[k], dU[k + 1], rtol=0, atol=1e-9 * np.abs(dU[k]).max())


def test_pre_actuated_error_map_is_the_exact_toeplitz_section():
    # With the pre-actuated window the map is the N x N section of the symbol 1 - G L:
    # build it from the two-sided convolution directly.
    lead, taps = 2, _taps(2)
    law = FIRLaw(taps, lead, N)
    G = lift(PLANTS["stable"], N + lead, dt=DT)
    g = G.column
    c = -np.convolve(taps, g)                              # offsets -lead ..
    c[lead] += 1.0
    want = np.array([[c[i - j + lead] if 0 <= i - j + lead < c.size else 0.0
                      for j in range(N)] for i in range(N)])
    T = law.trial_maps(G).error
    assert T.is_toeplitz
    assert_allclose(T.to_dense(), want, rtol=0, atol=1e-14)


def test_fir_law_dense_operator_and_update_agree():
    for window in ("pre-actuated", "truncated"):
        law = FIRLaw(_taps(3), 3, 12, window=window)
        e = np.random.default_rng(0).standard_normal(12)
        L = law.to_dense()
        assert_allclose(law.update(np.zeros(law.input_length), e), L @ e, atol=1e-14)
        op = law.operator()
        x = np.random.default_rng(1).standard_normal(law.input_length)
        assert_allclose(to_dense(op), L, atol=1e-14)
        assert_allclose(op.rmatvec(x) if hasattr(op, "rmatvec") else L.T @ x, L.T @ x,
                        atol=1e-14)


def test_fir_law_refuses_a_plant_that_does_not_cover_the_window():
    law = FIRLaw(_taps(2), 2, N)
    with pytest.raises(DimensionError, match=r"N \+ lead = 40 \+ 2 = 42 samples"):
        law.trial_maps(lift(PLANTS["stable"], N, dt=DT))
    with pytest.raises(DimensionError, match="u must have length 42"):
        law.update(np.zeros(N), np.zeros(N))
    with pytest.raises(InvalidChoiceError):
        FIRLaw(_taps(2), 2, N, window="causal")


def test_fir_law_from_a_design_like_object_and_record():
    class Design:
        taps, lead, window = np.array([0.5, 1.0, 0.25]), 1, "truncated"
    law = FIRLaw.from_design(Design(), 10)
    assert (law.lead, law.window, law.input_length) == (1, "truncated", 10)
    rec = law.record()
    assert rec["family"] == "fir" and rec["taps"] == [0.5, 1.0, 0.25]
