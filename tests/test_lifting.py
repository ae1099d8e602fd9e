"""Lifting against time-domain simulation (python-control, scipy)."""

import control as ct
import numpy as np
import pytest
import scipy.signal as sig
from numpy.testing import assert_allclose

from liftedilc import DimensionError, ParameterError, lift
from liftedilc.apps.amb import amb_linear_model
from liftedilc.errors import (
    InvalidChoiceError,
    NotSISOError,
    SampleTimeError,
    SingularMarkovError,
    SystemTypeError,
)
from liftedilc.lifting import discretize, relative_degree, sampled_markov_parameters


def _rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


# name, system, dt, expected shift
PLANTS = [
    ("stable", ct.tf([2.0, 3.0], [1.0, 4.0, 5.0, 2.0]), 1e-2, 1),
    ("amb-unstable", amb_linear_model()[0, 0], 1e-5, 1),
    ("resonance", ct.tf([400.0], [1.0, 0.4, 400.0]), 1e-3, 1),
    # Discrete, relative degree 2: y(k) = 1.5 y(k-1) - 0.7 y(k-2) + u(k-2).
    ("discrete-rd2", ct.tf([1.0], [1.0, -1.5, 0.7], 0.1), None, 2),
]


@pytest.mark.parametrize("name, system, dt, shift", PLANTS, ids=[p[0] for p in PLANTS])
def test_lifted_product_equals_forced_response(name, system, dt, shift):
    N = 400
    G = lift(system, N, dt=dt)
    assert G.shift == shift
    u = np.random.default_rng(7).standard_normal(N)
    sysd = discretize(system, dt=dt)
    t = np.arange(N + shift) * sysd.dt
    resp = ct.forced_response(sysd, T=t, U=np.concatenate([u, np.zeros(shift)]))
    y_ref = np.squeeze(resp.outputs)[shift:]
    assert _rel(G @ u, y_ref) < 1e-10
    assert _rel(G.to_dense() @ u, y_ref) < 1e-10
    assert_allclose(G.output_times(), t[shift:])


@pytest.mark.parametrize("name, system, dt, shift", PLANTS[:3], ids=[p[0] for p in PLANTS[:3]])
def test_zoh_lifting_equals_continuous_simulation(name, system, dt, shift):
    # Independent of control.sample_system: scipy's lsim with a zero-order-hold input
    # (interp=False) on the continuous model, sampled at the trial instants.
    N = 300
    G = lift(system, N, dt=dt)
    u = np.random.default_rng(3).standard_normal(N)
    sysc = ct.ss(system)
    t = np.arange(N + 1) * dt
    _, y, _ = sig.lsim((sysc.A, sysc.B, sysc.C, sysc.D), np.concatenate([u, [0.0]]), t,
                       interp=False)
    assert _rel(G @ u, y[1:]) < 1e-8


def test_recursion_matvec_on_lifted_plants():
    for name, system, dt, _ in PLANTS:
        G = lift(system, 6000, dt=dt)
        u = np.random.default_rng(0).standard_normal(6000)
        if name == "amb-unstable":
            # The recursion would amplify its rounding like the growing mode: refused, and
            # the default (auto) matvec falls back to convolution.
            with pytest.raises(DimensionError, match="not Schur stable"):
                G.matvec(u, method="recursion")
            sysd = discretize(system, dt=dt)
            t = np.arange(6001) * dt
            y = np.squeeze(ct.forced_response(sysd, T=t, U=np.r_[u, 0.0]).outputs)[1:]
            assert _rel(G @ u, y) < 1e-10
            continue
        assert _rel(G.matvec(u, method="recursion"), G.matvec(u, method="convolution")) < 1e-7


def test_markov_parameters_match_closed_form():
    # ZOH of the AMB: h1 = ki Ts^3 / (6 m Ls) to leading order in Ts
    # (docs/theory/lifting.md, "How small h_r is").
    from liftedilc.apps.amb import AMB_DEFAULT as p

    h = sampled_markov_parameters(amb_linear_model(), 3, dt=1e-5, input_indices=0)
    assert h[0] == 0.0
    assert_allclose(h[1], p.ki * 1e-15 / (6 * p.mass * p.Ls), rtol=1e-3)


def test_transfer_function_and_state_space_agree():
    tf = ct.tf([1.0, 2.0], [1.0, 3.0, 2.0, 1.0])
    assert _rel(lift(tf, 200, dt=0.01).column, lift(ct.ss(tf), 200, dt=0.01).column) < 1e-12


def test_biproper_discrete_has_shift_zero_and_imposed_shift():
    sysd = ct.tf([1.0, 0.5], [1.0, -0.5], 1.0)
    assert relative_degree(sysd) == 0
    G = lift(sysd, 5)
    assert_allclose(G.column, [1.0, 1.0, 0.5, 0.25, 0.125])
    with pytest.raises(ParameterError, match="exceeds the detected relative degree 0"):
        lift(sysd, 5, shift=1)
    # A smaller shift than detected is allowed (zero diagonal, e.g. a disturbance channel
    # aligned with the input channel).
    Gd = lift(ct.tf([1.0], [1.0, -0.5, 0.0], 1.0), 4, shift=1)
    assert_allclose(Gd.column, [0.0, 1.0, 0.5, 0.25])


def test_markov_rtol_detection_is_relative():
    # h_1 = 1e-12 relative to h_2 = 1: below markov_rtol=1e-8 it counts as zero.
    A = np.array([[0.0, 0.0], [1.0, 0.0]])
    sysd = ct.ss(A, [[1.0], [0.0]], [[1e-12, 1.0]], 0.0, 1.0)
    from liftedilc.errors import MarkovTruncationWarning
    with pytest.warns(MarkovTruncationWarning, match="drops h_1"):
        assert relative_degree(sysd) == 2
    assert relative_degree(sysd, markov_rtol=1e-14) == 1


def test_bad_systems():
    with pytest.raises(SampleTimeError, match="continuous-time"):
        lift(ct.tf([1], [1, 1]), 10)
    with pytest.raises(SampleTimeError, match="disagrees"):
        lift(ct.tf([1], [1, 0.5], 0.1), 10, dt=0.2)
    with pytest.raises(SampleTimeError, match="unspecified sample time"):
        lift(ct.tf([1], [1, 0.5], True), 10)
    assert lift(ct.tf([1], [1, 0.5], True), 3, dt=0.5).dt == 0.5
    # A 1 x 2 system without a chosen channel lifts to a block operator (MIMO); the
    # single-channel entry point still refuses it.
    assert lift(amb_linear_model(), 10, dt=1e-5).blocks == (1, 2)
    from liftedilc.lifting import lift_siso
    with pytest.raises(NotSISOError, match="2 inputs"):
        lift_siso(amb_linear_model(), 10, dt=1e-5)
    with pytest.raises(DimensionError, match="input=2 out of range"):
        lift(amb_linear_model(), 10, dt=1e-5, input_indices=2)
    with pytest.raises(SystemTypeError, match="control.StateSpace or control.TransferFunction"):
        lift(np.eye(2), 10, dt=0.1)
    with pytest.raises(ParameterError, match="N must be >= 1, got 0"):
        lift(ct.tf([1], [1, 1]), 0, dt=0.1)
    with pytest.raises(SystemTypeError, match="N must be an integer"):
        lift(ct.tf([1], [1, 1]), 2.5, dt=0.1)
    with pytest.raises(ParameterError, match="dt must be > 0, got -1"):
        lift(ct.tf([1], [1, 1]), 10, dt=-1.0)
    with pytest.raises(InvalidChoiceError, match="'zoh'"):
        lift(ct.tf([1], [1, 1]), 10, dt=0.1, method="rk4")
    with pytest.raises(SingularMarkovError, match="identically zero"):
        lift(ct.ss([[0.5]], [[1.0]], [[0.0]], 0.0, 1.0), 10)


def test_improper_transfer_function_is_refused():
    with pytest.raises(SystemTypeError, match="improper"):
        lift(ct.tf([1.0, 0.0], [1.0]), 5, dt=0.1)


def test_overflowing_impulse_response_is_a_numerical_error():
    import control as ct

    from liftedilc.errors import NumericalError

    with pytest.raises(NumericalError, match="overflows at sample"):
        lift(ct.tf([1.0], [1.0, -200.0]), 400, dt=0.01)         # grows like exp(2 n)


def test_channel_keywords_follow_python_control():
    import control as ct

    sys = amb_linear_model()
    dt, N = 1e-5, 30
    new = lift(sys, N, dt=dt, input_indices=1, shift=1)
    # Independent reference: python-control's impulse response of the ZOH channel (its
    # discrete impulse is 1/dt at the first sample).
    resp = ct.impulse_response(ct.c2d(sys, dt), timepts=dt * np.arange(N + 1),
                               input_indices=1)
    assert_allclose(new.column, dt * np.ravel(resp.outputs)[1:], rtol=1e-9,
                    atol=1e-12 * np.abs(new.column).max())
    assert np.array_equal(sampled_markov_parameters(sys, 5, dt=dt, input_indices=0),
                          sampled_markov_parameters(sys, 5, dt=dt, input_indices=[0]))
    with pytest.raises(TypeError, match="inputs"):   # a misspelt keyword: Python's own error
        lift(sys, N, dt=dt, inputs=0)
    with pytest.raises(DimensionError, match="one channel"):
        lift(sys, N, dt=dt, input_indices=[0, 1])


def test_continuous_relative_degree_of_an_ill_scaled_companion_form():
    # 1/(s+100)^3: ||A|| ~ 1e6 in companion form, relative degree 3 (issue: it raised
    # "zero transfer function" when C A^k B was compared with ||A||^k).
    from liftedilc.lifting import continuous_relative_degree
    assert continuous_relative_degree(ct.tf([1.0], [1, 300, 3e4, 1e6])) == 3
    assert continuous_relative_degree(ct.tf([1.0, 5.0], [1, 300, 3e4, 1e6])) == 2
    assert continuous_relative_degree(ct.tf([2.0, 0, 0], [1, 300, 3e4, 1e6])) == 1


def test_a_dropped_tiny_markov_parameter_warns_and_the_shift_can_be_forced():
    import warnings as _w

    from liftedilc.errors import MarkovTruncationWarning
    sys_ = ct.tf([1e-9, 1], [1, 0, 0], 1)          # h1 = 1e-9, h2 = 1
    with pytest.warns(MarkovTruncationWarning, match="h_1 = 1.000e-09"):
        G = lift(sys_, 6)
    assert G.shift == 2
    with _w.catch_warnings():
        _w.simplefilter("error")
        G1 = lift(sys_, 6, shift=1)                   # forced: h1 is kept
    assert G1.shift == 1 and G1.column[0] == pytest.approx(1e-9)
