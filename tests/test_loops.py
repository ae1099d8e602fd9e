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


def _two_masses():
    """Two masses [m], one unstable (negative stiffness), coupled; forces u1, u2 and a
    disturbance d on mass 1; a decentralized lead-PD controller per mass (2 x 2, with a
    state)."""
    A = [[0, 1, 0, 0], [120.0, -0.5, -20.0, 0], [0, 0, 0, 1], [30.0, 0, -90.0, -0.4]]
    B = [[0, 0, 0], [1.0, 0, 0.7], [0, 0, 0], [0, 1.5, 0]]
    C = [[1.0, 0, 0, 0], [0, 0, 1.0, 0]]
    P = ct.ss(A, B, C, np.zeros((2, 3)))
    K = ct.ss(np.diag([-400.0, -300.0]), np.eye(2), np.diag([-2.0e5, -1.2e5]),
              np.diag([1500.0, 900.0]))
    return P, K


def _simulate_loop(P, K, dt, u, n_u):
    """Sample-by-sample numpy run of v = K(rho - y) + w on the ZOH plant (Tustin K):
    inputs u[t] = [rho, w, d], outputs [y(t), v(t)] (independent of the library)."""
    Pd, Kd = ct.c2d(P, dt, "zoh"), ct.c2d(K, dt, "tustin")
    p = Pd.noutputs
    x, xk = np.zeros(Pd.nstates), np.zeros(Kd.nstates)
    out = []
    for ut in u:
        rho, w, d = ut[:p], ut[p:p + n_u], ut[p + n_u:]
        y = Pd.C @ x
        v = Kd.C @ xk + Kd.D @ (rho - y) + w
        out.append(np.concatenate([y, v]))
        xk = Kd.A @ xk + Kd.B @ (rho - y)
        x = Pd.A @ x + Pd.B @ np.concatenate([v, d])
    return np.array(out)


def test_mimo_loop_against_a_numpy_run_and_python_control():
    P, K = _two_masses()
    dt, N = 1e-3, 60
    loop = inner_loop(P, K, dt=dt)                     # open-loop unstable, stabilized
    assert loop.channels == (2, 2, 1)
    assert np.linalg.eigvals(np.asarray(P.A)).real.max() > 0   # open-loop unstable
    rng = np.random.default_rng(3)
    u = rng.standard_normal((N, 5))
    ref = _simulate_loop(P, K, dt, u, 2)
    got = ct.forced_response(loop.system, U=u.T).outputs.T
    assert_allclose(got, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())
    # rho -> y against python-control's own feedback interconnection.
    cl = ct.feedback(ct.c2d(P[:, :2], dt, "zoh") * ct.c2d(K, dt, "tustin"), np.eye(2))
    # (python-control's discrete impulse is 1/dt high: its outputs times dt are h_k)
    h_ref = dt * ct.impulse_response(cl, T=np.arange(N + 1) * dt).outputs   # (2, 2, N + 1)
    maps = loop.maps(N)
    Gy = maps.y_setpoint.to_dense()                    # shift 1: h_1 .. h_N, time-major
    scale = np.abs(h_ref).max()
    for i in range(N):
        assert_allclose(Gy[2 * i:2 * i + 2, :2], h_ref[:, :, i + 1], rtol=0,
                        atol=1e-10 * scale)
    assert maps.y_disturbance.to_dense().shape == (2 * N, N)
    assert not np.any(inner_loop(P, None, dt=dt, check=False).maps(N).y_setpoint.to_dense())


def test_mimo_loop_bad_controller_shape_and_stability():
    P, K = _two_masses()
    with pytest.raises(DimensionError, match="2 outputs as inputs"):
        inner_loop(P, K[:, :1], dt=1e-3)               # 2 x 1: sees only one output
    # 1 x 2: one control input, the plant's other inputs are disturbances.
    assert inner_loop(P, K[:1, :], dt=1e-3, check=False).channels == (2, 1, 2)
    with pytest.raises(UnstableLoopError, match="inner loop is unstable"):
        inner_loop(P, None, dt=1e-3)                   # no feedback: the unstable mass
    loop = inner_loop(P, 2000.0, dt=1e-3, check=False)  # a number is k I (p = 2)
    assert_allclose(np.asarray(loop.controller.D), 2000.0 * np.eye(2))
