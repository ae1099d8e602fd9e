"""Tests of liftedilc.observers: augmented plant, ESO design, gain validation, lifted ESO."""

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from liftedilc import design_eso, lift
from liftedilc.apps.amb import amb_eso, amb_eso_from_gain, amb_eso_poles, amb_linear_model
from liftedilc.errors import ObserverError
from liftedilc.observers import augmented_plant, check_observable, eso_from_gain, validate_gain

PAPER_L = [-547.2, -340.0, -40.0, -60.0]
DT = 1e-5
# A stable mass-spring-damper with force input and force disturbance (other plant).
MSD = ct.ss([[0.0, 1.0], [-4.0, -0.4]], [[0.0, 0.0], [1.0, 0.5]], [[1.0, 0.0]], [[0.0, 0.0]])


def test_reference_gain_is_predictor_form():
    eso = amb_eso(dt=DT)
    assert_allclose(eso.L, [0.14622, 698.03, -464.97, 1.8230e6], rtol=5e-5)
    # place_poles lands the clustered poles (|z| ~ 0.95) to ~5e-9 absolute.
    assert_allclose(np.sort(eso.eigenvalues.real), np.sort(amb_eso_poles()), rtol=1e-7)
    # The current-estimator gain has the same error poles: eig(Ad - Ad M C) = eig(Ad - L C).
    M = eso.M.reshape(-1, 1)
    eig = np.linalg.eigvals(eso.Ad - eso.Ad @ M @ eso.C)
    assert_allclose(np.sort(eig.real), np.sort(amb_eso_poles()), rtol=1e-7)


def test_paper_gain_is_rejected_with_eigenvalues():
    aug = augmented_plant(amb_linear_model())
    with pytest.raises(ObserverError, match=r"687\.9") as info:
        validate_gain(aug.A, aug.C, PAPER_L)
    assert "-123.9" in str(info.value) and "310.1" in str(info.value)
    with pytest.raises(ObserverError, match="not Hurwitz"):
        amb_eso_from_gain(PAPER_L, domain="continuous")


def test_valid_user_gain_is_accepted_in_both_domains():
    eso = amb_eso()
    got = amb_eso_from_gain(eso.L, domain="discrete")
    assert_allclose(np.sort(np.abs(got.eigenvalues)), np.sort(amb_eso_poles()), rtol=1e-7)
    aug = augmented_plant(MSD)
    import scipy.signal as sig
    Lc = sig.place_poles(aug.A.T, aug.C.T, [-5.0, -6.0, -7.0]).gain_matrix.ravel()
    eig = validate_gain(aug.A, aug.C, Lc)
    assert_allclose(np.sort(eig.real), [-7.0, -6.0, -5.0], rtol=1e-9)
    obs = eso_from_gain(Lc, MSD, dt=0.01, domain="continuous")
    assert np.all(np.abs(obs.eigenvalues) < 1)


def test_repeated_poles_are_refused():
    with pytest.raises(ObserverError, match="distinct"):
        amb_eso(poles=[0.95, 0.95, 0.96, 0.97])
    with pytest.raises(ObserverError, match="inside the unit circle"):
        amb_eso(poles=[0.95, 1.01, 0.96, 0.97])


def test_unobservable_augmented_pair():
    # Disturbance that does not reach the output: its state is invisible.
    plant = ct.ss([[-1.0, 0.0], [0.0, -2.0]], [[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0]],
                  [[0.0, 0.0]])
    with pytest.raises(ObserverError, match="not observable"):
        design_eso(plant, dt=0.01, poles=[0.5, 0.6, 0.7])
    check_observable(augmented_plant(amb_linear_model()).A,
                     augmented_plant(amb_linear_model()).C)  # the AMB pair is fine


@pytest.mark.parametrize("plant, dt, poles, output", [
    (None, DT, None, "filtered"),
    (None, DT, None, "predicted"),
    (MSD, 0.01, [0.5, 0.6, 0.7], "filtered"),
])
def test_lifted_filter_matches_sample_by_sample_run(plant, dt, poles, output):
    eso = (amb_eso(dt=dt, output=output) if plant is None
           else design_eso(plant, dt=dt, poles=poles, output=output))
    N = 400
    rng = np.random.default_rng(3)
    v, y = rng.standard_normal(N), rng.standard_normal(N)
    y_time = np.concatenate([[0.0], y[:-1]])          # y(0) = 0, then y(1..N-1)
    ref = eso.run(v, y_time)
    Fu, Fy = eso.lifted(N)
    got = Fu @ v + Fy @ y
    assert_allclose(got, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    assert Fu.t0 == 0.0 and Fy.t0 == 0.0              # strictly causal
    # Without disturbance the estimate is exactly zero: F_u + F_y G = 0.
    G = lift(amb_linear_model() if plant is None else plant, N, dt=dt, input_indices=0, shift=1)
    assert np.abs((Fu + Fy @ G).column).max() <= 1e-9 * np.abs(Fu.column).max()


def test_estimate_converges_to_a_constant_disturbance():
    plant, dt = MSD, 0.01
    eso = design_eso(plant, dt=dt, poles=[0.5, 0.6, 0.7])
    N = 300
    t = dt * np.arange(N + 1)
    u = np.sin(3 * t)
    d = np.full(N + 1, 0.7)
    resp = ct.forced_response(ct.c2d(plant, dt), T=t, U=np.vstack([u, d]))
    est = eso.run(u[:N], np.ravel(resp.outputs)[:N])
    assert_allclose(est[-50:], 0.7, rtol=1e-8)
