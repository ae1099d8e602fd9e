"""Block (p x m) plants through ILCScheme, trial_map and the simulations.

References: the lifted recursion is compared with a dense numpy recursion built from
Markov parameters of scipy's ZOH discretization (not the library's lifting), and with
``control.forced_response`` run trial by trial on python-control's own ZOH model.
"""

import control as ct
import numpy as np
import pytest
import scipy.signal as sig

# From the package (as tests/test_trialmap.py): the doctest collection imports the module
# files again, and classes from two imports of one file would not match.
from liftedilc import (
    ArimotoLaw,
    ILCScheme,
    p_type,
    simulate_lifted,
    simulate_time_domain,
    trial_map,
)
from liftedilc.errors import DimensionError, SystemTypeError
from liftedilc.operators import DenseOperator
from liftedilc.trialmap import compensation_gain

DT, N, TRIALS = 0.1, 30, 10


def _plant() -> ct.StateSpace:
    """Two coupled masses with springs and dampers, both positions measured (2 x 2)."""
    A = np.array([[0.0, 1.0, 0.0, 0.0], [-4.0, -0.8, 1.0, 0.0],
                  [0.0, 0.0, 0.0, 1.0], [1.0, 0.0, -9.0, -1.2]])
    B = np.array([[0.0, 0.0], [1.0, 0.3], [0.0, 0.0], [0.2, 1.0]])
    C = np.array([[1.0, 0.0, 0.2, 0.0], [0.1, 0.0, 1.0, 0.0]])
    return ct.ss(A, B, C, np.zeros((2, 2)))


def _dense_plant(N: int) -> np.ndarray:
    """``N p x N m`` time-major lifted plant from scipy's ZOH matrices (shift 1)."""
    P = _plant()
    Ad, Bd, Cd, _, _ = sig.cont2discrete((P.A, P.B, P.C, P.D), DT, method="zoh")
    h = [Cd @ np.linalg.matrix_power(Ad, k) @ Bd for k in range(N)]      # h_1 .. h_N
    G = np.zeros((2 * N, 2 * N))
    for i in range(N):
        for j in range(i + 1):
            G[2 * i:2 * i + 2, 2 * j:2 * j + 2] = h[i - j]
    return G, h[0]


def _reference() -> np.ndarray:
    t = DT * np.arange(N + 1)
    return np.column_stack([np.sin(0.8 * t) * (1 - np.exp(-t)), 0.5 * (1 - np.cos(0.5 * t))])


@pytest.fixture(scope="module")
def setup():
    """Gradient ILC ``L = gamma G^T`` (monotone for ``gamma < 2 / ||G||^2``, Owens 2016,
    *Iterative Learning Control*, Ch. 7) as a dense ``2 x 2``-block law: a P-type gain
    grows by 1e9 over 10 trials on this lightly damped plant."""
    Gd, _ = _dense_plant(N)
    L = np.linalg.norm(Gd, 2) ** -2 * Gd.T
    scheme = ILCScheme(plant=_plant(), dt=DT, N=N, law=ArimotoLaw(DenseOperator(
        L, blocks=(2, 2))), ilc_input="voltage", name="2x2 gradient")
    return scheme, Gd, L


def test_lifted_trials_match_a_dense_numpy_recursion(setup):
    scheme, Gd, L = setup
    r = _reference()
    hist = simulate_lifted(scheme, r, trials=TRIALS)
    assert hist.errors.shape == (TRIALS + 1, 2 * N)
    r_out = r[1:].ravel()                            # time-major: [r(1) both, r(2) both, ...]
    u = np.zeros(2 * N)
    ref = []
    for _ in range(TRIALS + 1):
        e = r_out - Gd @ u
        ref.append(e)
        u = u + L @ e
    ref = np.array(ref)
    assert np.max(np.abs(hist.errors - ref)) <= 1e-10 * np.abs(ref).max()
    assert np.all(np.diff(hist.norms()) < 0)                 # monotone, as the law promises
    assert hist.norms()[-1] < 0.5 * hist.norms()[0]
    flat = simulate_lifted(trial_map(scheme), r.ravel(), trials=2)    # stacked reference
    assert np.array_equal(flat.errors, hist.errors[:3])


def test_block_p_type_trial_map_is_block_toeplitz_i_minus_gl():
    Gd, h1 = _dense_plant(N)
    K = 0.6 * np.linalg.inv(h1)
    tm = ILCScheme(plant=_plant(), dt=DT, N=N, law=ArimotoLaw(p_type(K, N)),
                   ilc_input="voltage").trial_map()
    assert tm.T.blocks == (2, 2) and tm.T.is_toeplitz
    assert np.allclose(tm.T.to_dense(), np.eye(2 * N) - Gd @ np.kron(np.eye(N), K),
                       atol=1e-12)
    assert np.array_equal(tm.F_d.to_dense(), np.zeros((2 * N, N)))     # no disturbance


def test_lifted_trials_match_forced_response_trial_by_trial(setup):
    scheme, _, L = setup
    r = _reference()
    hist = simulate_lifted(scheme, r, trials=TRIALS)
    sysd = ct.c2d(_plant(), DT, "zoh")
    t = DT * np.arange(N + 1)
    u = np.zeros((N + 1, 2))                         # u(0..N-1); u(N) does not act in the window
    for k in range(TRIALS + 1):
        y = ct.forced_response(sysd, T=t, U=u.T).outputs.T          # (N + 1, 2)
        e = r[1:] - y[1:]
        assert np.allclose(hist.errors[k], e.ravel(), rtol=0, atol=1e-10 * np.abs(r).max())
        u[:N] = u[:N] + (L @ e.ravel()).reshape(N, 2)         # u_(k+1) = u_k + L e_k
    td = simulate_time_domain(scheme, r, trials=TRIALS)
    assert td.errors.shape == hist.errors.shape and td.ilc.shape == (TRIALS + 1, 2 * N)
    assert np.max(np.abs(td.errors - hist.errors)) <= 1e-10 * np.abs(r).max()


def test_single_channel_parts_are_refused_by_name(setup):
    scheme, _, L = setup
    law = scheme.law
    with pytest.raises(DimensionError, match="inner feedback of the 2 x 2 plant must be 2 x 2"):
        ILCScheme(plant=_plant(), dt=DT, N=N, law=law, feedback=ct.ss([], [], [], np.eye(3), DT),
                  ilc_input="voltage")
    with pytest.raises(SystemTypeError, match="disturbance compensation"):
        ILCScheme(plant=_plant(), dt=DT, N=N, law=law, ilc_input="voltage",
                  compensation=compensation_gain("static", dt=DT, system=-1.0))
    with pytest.raises(SystemTypeError, match="PlantModel is single-channel"):
        simulate_time_domain(scheme, _reference(), trials=1, plant_model=object())
    with pytest.raises(DimensionError, match="no disturbance input"):
        simulate_lifted(scheme, _reference(), disturbance=lambda k, t: 0 * t, trials=1)
    with pytest.raises(SystemTypeError, match="assembled for one channel"):
        scheme.realtime_loop()
    with pytest.raises(DimensionError):              # a 1 x 1 law on the 2 x 2 plant
        trial_map(ILCScheme(plant=_plant(), dt=DT, N=N, law=ArimotoLaw(p_type(1.0, N)),
                            ilc_input="voltage"))


def _lifted(sysd, N: int, shift: int) -> np.ndarray:
    """Dense time-major lifting from numpy Markov parameters (``shift`` 0 or 1)."""
    A, B, C, D = (np.asarray(M, float) for M in (sysd.A, sysd.B, sysd.C, sysd.D))
    p, m = D.shape
    h = [D] + [C @ np.linalg.matrix_power(A, k) @ B for k in range(N)]
    H = np.zeros((N * p, N * m))
    for i in range(N):
        for j in range(i + 1):
            H[i * p:(i + 1) * p, j * m:(j + 1) * m] = h[i - j + shift]
    return H


@pytest.mark.parametrize("ilc_input", ["setpoint", "voltage"])
def test_inner_feedback_block_loop_matches_numpy_and_forced_response(ilc_input):
    Kfb = ct.ss(0.5 * np.eye(2), np.eye(2), [[0.3, 0.1], [0.0, 0.4]], [[2.0, 0.5], [0.2, 3.0]],
                DT)
    Gd, _ = _dense_plant(N)
    Kd = _lifted(Kfb, N, 0)
    Z = np.kron(np.eye(N, k=-1), np.eye(2))
    Den = np.linalg.inv(np.eye(2 * N) + Gd @ Kd @ Z)
    H_rho, H_w = Den @ Gd @ Kd, Den @ Gd
    H = H_rho if ilc_input == "setpoint" else H_w
    L = np.linalg.norm(H, 2) ** -2 * H.T                # gradient ILC on the closed loop
    scheme = ILCScheme(plant=_plant(), dt=DT, N=N, law=ArimotoLaw(DenseOperator(
        L, blocks=(2, 2))), feedback=Kfb, ilc_input=ilc_input)
    r = _reference()
    hist = simulate_lifted(scheme, r, trials=TRIALS)
    r_in, r_out = r[:-1].ravel(), r[1:].ravel()
    u, ref = np.zeros(2 * N), []
    for _ in range(TRIALS + 1):
        e = r_out - H_rho @ r_in - H @ u
        ref.append(e)
        u = u + L @ e
    ref = np.array(ref)
    assert np.max(np.abs(hist.errors - ref)) <= 1e-10 * np.abs(ref).max()
    assert np.all(np.diff(hist.norms()) < 0)
    # python-control's closed loop, trial by trial: rho = r (+ ff), v = K (rho - y) (+ ff)
    sysd = ct.c2d(_plant(), DT, "zoh")
    if ilc_input == "setpoint":
        loop = ct.feedback(ct.series(Kfb, sysd), np.eye(2))          # input rho = r + ff
    else:                                   # inputs [r, w]: v = K r + w - K y
        pre = ct.ss(Kfb.A, np.hstack([Kfb.B, np.zeros((2, 2))]), Kfb.C,
                    np.hstack([Kfb.D, np.eye(2)]), DT)
        loop = ct.feedback(sysd, Kfb) * pre
    t = DT * np.arange(N + 1)
    ff = np.zeros((N + 1, 2))
    for k in range(TRIALS + 1):
        U = r + ff if ilc_input == "setpoint" else np.hstack([r, ff])
        y = ct.forced_response(loop, T=t, U=U.T).outputs.T
        e = r[1:] - y[1:]
        assert np.allclose(hist.errors[k], e.ravel(), rtol=0, atol=1e-10 * np.abs(r).max())
        ff[:N] += (L @ e.ravel()).reshape(N, 2)
    td = simulate_time_domain(scheme, r, trials=TRIALS)
    assert np.max(np.abs(td.errors - hist.errors)) <= 1e-10 * np.abs(r).max()


def test_unstable_block_loop_is_refused_with_its_poles(setup):
    """A positive-feedback 2 x 2 gain destabilizes the masses: trial_map refuses it, and
    the real-time loop's poles are python-control's own feedback interconnection's."""
    from liftedilc.errors import UnstableLoopError
    from liftedilc.lifting import discretize
    from liftedilc.loops import inner_loop

    scheme, _, _ = setup
    K = ct.ss([], [], [], -8.0 * np.eye(2), DT)
    bad = ILCScheme(plant=_plant(), dt=DT, N=N, law=scheme.law, feedback=K)
    with pytest.raises(UnstableLoopError, match="real-time loop"):
        trial_map(bad)
    Pd = discretize(_plant(), dt=DT)
    ref = np.sort_complex(ct.feedback(ct.series(K, Pd), np.eye(2)).poles())
    got = inner_loop(Pd, K, dt=DT, check=False).poles
    assert np.max(np.abs(got - ref)) <= 1e-12 * np.abs(ref).max()
    assert np.abs(ref).max() > 1
