"""Tests of liftedilc.loops: feedback design, closed-loop maps, stability errors."""

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from liftedilc import CausalToeplitz, DimensionError, inner_loop, lift, place_feedback
from liftedilc.apps.amb import AMB_DEFAULT, amb_feedback, amb_linear_model
from liftedilc.errors import (
    InvalidChoiceError,
    NotSISOError,
    SampleTimeError,
    UnstableLoopError,
)
from liftedilc.laws import delay_operator

DT = 1e-5


def test_amb_feedback_matches_reference_values():
    fb = amb_feedback(AMB_DEFAULT, dt=DT, wc=2000.0)
    # Reference values of an independent prototype, rounded to 5 digits
    # (docs/paper-corrections.md, the inner-loop design).
    assert_allclose(fb.q, [1.9368e7, 2.0461e10, 8.2967e12], rtol=5e-5)
    assert_allclose(fb.p, [9.8929e3, 3.8941e7], rtol=5e-5)
    # A 5-fold pole is sensitive: computed poles are within 1 % of -2000.
    assert_allclose(fb.continuous_poles, -2000.0, rtol=1e-2)
    assert np.all(np.abs(fb.discrete_poles) < 1)


@pytest.mark.parametrize("plant, poles", [
    (ct.tf([1.0], [1.0, 0.0, 0.0]), [-1.0, -2.0, -3.0]),            # double integrator
    (ct.tf([2.0, 1.0], [1.0, -1.0, 4.0]), [-2.0, -3.0, -4.0]),        # unstable, with zero
    (ct.tf([1.0], [1.0, 3.0, 3.0, 1.0]), [-1, -2, -3, -4, -5.0]),     # stable third order
])
def test_place_feedback_places_distinct_poles(plant, poles):
    fb = place_feedback(plant, dt=1e-3, poles=poles)
    got = np.sort(ct.feedback(ct.ss(plant) * fb.controller).poles().real)
    assert_allclose(got, np.sort(poles), rtol=1e-7)


def _random_inputs(N, seed=0):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((3, N))


@pytest.mark.parametrize("case", ["amb", "stable"])
def test_closed_loop_maps_against_time_domain_and_dense(case):
    N = 200
    if case == "amb":
        plant, ctrl, dt = amb_linear_model(), amb_feedback(), DT
        scale = np.array([1e-4, 1.0, 1.0])
    else:
        plant = ct.ss([[-2.0, 1.0], [0.0, -1.0]], [[0.0, 1.0], [1.0, 0.0]], [[1.0, 0.0]],
                      [[0.0, 0.0]])
        ctrl, dt = ct.tf([3.0, 2.0], [1.0, 0.0]), 0.01
        scale = np.ones(3)
    loop = inner_loop(plant, ctrl, dt=dt)
    maps = loop.maps(N)
    U = _random_inputs(N + 1) * scale[:, None]
    t = dt * np.arange(N + 1)
    resp = ct.forced_response(loop.system, T=t, U=U)
    y, v = resp.outputs[0], resp.outputs[1]
    rho, w, d = U[:, :N]
    y_lift = maps.y_setpoint @ rho + maps.y_input @ w + maps.y_disturbance @ d
    v_lift = maps.u_setpoint @ rho + maps.u_input @ w + maps.u_disturbance @ d
    assert_allclose(y_lift, y[1:], rtol=0, atol=1e-10 * np.abs(y).max())
    assert_allclose(v_lift, v[:N], rtol=0, atol=1e-10 * np.abs(v).max())
    # Dense lifted algebra: y_input = (I + G K Z)^-1 G with K on the sampled error.
    G = lift(loop.plant, N, input_indices=0, shift=1).to_dense()
    K = lift(loop.controller, N, shift=0).to_dense()
    Z = delay_operator(N).to_dense()
    ref = np.linalg.solve(np.eye(N) + G @ K @ Z, G)
    assert_allclose(maps.y_input.to_dense(), ref, rtol=0, atol=1e-9 * np.abs(ref).max())


def test_paper_P_does_not_stabilize_the_amb():
    P = ct.tf([1.5, 2.5], [1.0, 0.0])
    with pytest.raises(UnstableLoopError, match=r"201\.6"):
        inner_loop(amb_linear_model(), P, dt=DT)
    loop = inner_loop(amb_linear_model(), P, dt=DT, check=False)
    assert np.max(np.abs(loop.poles)) > 1


def test_without_feedback_the_maps_are_the_plant():
    N = 50
    loop = inner_loop(amb_linear_model(), None, dt=DT, check=False)
    G = lift(amb_linear_model(), N, dt=DT, input_indices=0)
    assert_allclose(loop.maps(N).y_input.column, G.column, rtol=1e-12)
    assert isinstance(loop.maps(N).u_input, CausalToeplitz)


def test_bad_input():
    with pytest.raises(SampleTimeError):
        place_feedback(ct.tf([1.0], [1.0, 1.0], 0.1), dt=0.1, wc=1.0)
    with pytest.raises(NotSISOError):
        place_feedback(amb_linear_model(), dt=DT, wc=1.0)
    with pytest.raises(DimensionError, match="poles must have 5"):
        place_feedback(amb_linear_model()[0, 0], dt=DT, poles=[-1.0, -2.0])
    with pytest.raises(InvalidChoiceError, match="give poles= or wc="):
        place_feedback(amb_linear_model()[0, 0], dt=DT)
    with pytest.raises(SampleTimeError):
        inner_loop(amb_linear_model(), amb_feedback(dt=2e-5), dt=DT)
