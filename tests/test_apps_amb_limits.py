"""The bearing's coil-current, voltage and slew limits, per trial and enforced.

References: the sample-by-sample runs of ``simulate_bearing`` (state recursion of the
linear loop, RK4 of the nonlinear force law) -- not the lifted maps the projection uses --
and the independent rebuild's figure for the feedback-only trial (2.87 A of control current
on the 10 um, 477 Hz reference, above the 2.5 A bias).
"""

from types import SimpleNamespace

import numpy as np

from liftedilc.apps.amb import AMB_DEFAULT
from liftedilc.apps.amb.limits import LimitSet, trial_limits
from liftedilc.apps.amb.robust import bearing_loop, simulate_bearing
from liftedilc.apps.amb.signals import paper_harmonic_reference

N, LEAD = 400, 5


def _ref(n=N):
    return paper_harmonic_reference(n, dt=1e-5, amplitude=1e-5)


def test_feedback_only_current_exceeds_the_bias():
    d = SimpleNamespace(taps=np.zeros(LEAD + 1), lead=LEAD, Q_forward=None)
    run = simulate_bearing(d, _ref(1000), 0, nonlinear=True, learn=False)   # 10 ms
    (row,) = trial_limits(run, i0=AMB_DEFAULT.i0, voltage_limit=150.0)
    assert abs(row["peak_current"] - 2.87) < 0.05 and row["bias_margin"] < 0
    assert not row["within"]
    assert row["peak_voltage"] == float(np.max(np.abs(run.voltage[0])))


def test_projection_keeps_the_simulated_current_within_the_limit():
    loop = bearing_loop()
    r = _ref()
    rho = np.concatenate([np.zeros(LEAD), r])[:N + LEAD]
    ls = LimitSet(loop, rho, voltage_limit=150.0, current_limit=2.0)
    assert ls.exceeded(np.zeros(N + LEAD))
    u = ls.project(np.zeros(N + LEAD))
    assert not ls.exceeded(u)
    # Apply that setpoint correction in a sample-by-sample run of the linear loop.
    d = SimpleNamespace(taps=np.zeros(1), lead=LEAD, Q_forward=None)
    run = simulate_bearing(d, r, 0, loop=loop, learn=False)
    assert np.max(np.abs(run.current[0])) > 2.0          # without it: above the limit
    from liftedilc.apps.amb.robust import law_update

    d2 = SimpleNamespace(taps=np.zeros(1), lead=LEAD, Q_forward=None)
    run2 = _run_with_input(d2, r, loop, u, law_update)
    assert np.max(np.abs(run2.current[0])) <= 2.0 * (1 + 1e-6)


def _run_with_input(design, r, loop, u, law_update):
    """One trial with the fixed input ``u`` (a law whose update returns ``u``)."""
    import liftedilc.apps.amb.robust as ar

    orig = ar.law_update
    ar.law_update = lambda des, uu, e: u
    try:
        run = simulate_bearing(design, r, 1, loop=loop)
    finally:
        ar.law_update = orig
    return SimpleNamespace(current=run.current[1:])


def _overshooting_design():
    """A P-type law with Q at 1 kHz whose learned trials overshoot (voltage and slew)."""
    import control as ct
    import scipy.signal as sig

    b, a = sig.butter(2, 1000.0, fs=1e5)
    return SimpleNamespace(taps=np.array([0.0, 0.0, 0.5]), lead=2,
                           Q_forward=ct.tf(b, a, 1e-5))


def test_slew_enforced_in_the_sample_by_sample_runs():
    """Unenforced, the learned trials slew up to 4.4 V/sample; enforced (the model's limit
    shrunk by LIMIT_MODEL_MARGIN, as tracking_validation does), the runs stay within it:
    the linear run to rounding, the nonlinear bearing (RK4 of the force law, not the
    model the projection uses) within the limit itself (measured: 0.7 % above the model's
    limit without the margin)."""
    from liftedilc.apps.amb.robust import LIMIT_MODEL_MARGIN

    d, r, K, limit = _overshooting_design(), _ref(200), 2, 1.0
    free = simulate_bearing(d, r, K, nonlinear=True)
    slews = [row["peak_slew"] for row in trial_limits(free, i0=AMB_DEFAULT.i0)]
    assert min(slews[1:]) > 2.5 * limit and free.projected == ()
    shrunk = (1 - LIMIT_MODEL_MARGIN) * limit
    lin = simulate_bearing(d, r, K, slew_limit=shrunk)
    nl = simulate_bearing(d, r, K, nonlinear=True, slew_limit=shrunk)
    assert lin.projected == nl.projected == (1, 2)
    lin_rows = trial_limits(lin, i0=AMB_DEFAULT.i0, slew_limit=limit)
    nl_rows = trial_limits(nl, i0=AMB_DEFAULT.i0, slew_limit=limit)
    assert all(row["peak_slew"] <= shrunk * (1 + 1e-8) for row in lin_rows[1:])
    assert all(row["peak_slew"] <= limit for row in nl_rows[1:])
    assert slews[0] > limit          # trial 0 is feedback only: no learning changes it


def _voltage_matrix(loop, n):
    """Setpoint-to-voltage Toeplitz matrix from python-control's impulse response."""
    from scipy.linalg import toeplitz

    sys = loop.setpoint_to_voltage
    h = np.asarray(ct_impulse(sys, n), float)
    return toeplitz(h, np.zeros(n))


def ct_impulse(sys, n):
    import control as ct

    t = np.arange(n) * sys.dt
    return ct.impulse_response(sys, T=t).outputs.ravel() * sys.dt


def _cvxpy_projection(V, rho, u0, slew, v_max=None, current=None):
    """min |x - u0|_2 s.t. |v(t) - v(t-1)| <= slew (v(-1) = 0: from rest) and |v| <= v_max,
    v = V (rho + x); ``current``: ``(I, i_max)``, |I (rho + x)| <= i_max too."""
    import cvxpy as cp

    S = V - np.vstack([np.zeros((1, V.shape[1])), V[:-1]])
    scale = 1e-6                       # the variable in um: a well-scaled QP
    z = cp.Variable(rho.size)
    cons = [cp.abs(S @ rho + scale * (S @ z)) <= slew]
    if v_max is not None:
        cons.append(cp.abs(V @ rho + scale * (V @ z)) <= v_max)
    if current is not None:
        I, i_max = current
        cons.append(cp.abs(I @ rho + scale * (I @ z)) <= i_max)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(z - u0 / scale)), cons)
    prob.solve(solver=cp.CLARABEL)
    assert prob.status == "optimal"
    return scale * z.value


def test_slew_projection_matches_an_independent_cvxpy_solve():
    """The slew projection is the nearest input (cvxpy on the Toeplitz matrix of
    python-control's impulse response of the setpoint-to-voltage map)."""
    loop, n = bearing_loop(), 80
    rho = _ref(n)[:n]
    u0 = np.random.default_rng(1).standard_normal(n) * 2e-6
    ls = LimitSet(loop, rho, slew_limit=0.6)
    V = _voltage_matrix(loop, n)
    S = V - np.vstack([np.zeros((1, n)), V[:-1]])
    assert np.allclose(S, ls.dense[0][0], rtol=1e-8, atol=1e-8 * np.abs(S).max())
    assert ls.exceeded(u0)
    x, ref = ls.project(u0), _cvxpy_projection(V, rho, u0, 0.6)
    assert np.linalg.norm(x - ref) <= 1e-5 * np.linalg.norm(ref - u0)
    assert not ls.exceeded(x)


def test_voltage_and_slew_together_are_nonexpansive_towards_feasible_inputs():
    """With voltage and slew the update is the exact projection onto the intersection:
    feasible, the independent solve's point, and never farther from any feasible input
    than the proposal -- the property the convergence argument uses (u_inf feasible)."""
    loop, n = bearing_loop(), 80
    rho = _ref(n)[:n]
    u0 = np.random.default_rng(1).standard_normal(n) * 2e-6
    ls = LimitSet(loop, rho, voltage_limit=30.0, slew_limit=0.6)
    x = ls.project(u0)
    assert not ls.exceeded(x)
    V = _voltage_matrix(loop, n)
    p = _cvxpy_projection(V, rho, u0, 0.6, v_max=30.0)     # a feasible input: the nearest
    for q in (p, -rho, 0.5 * (p - rho)):                    # -rho: zero voltage
        assert np.linalg.norm(x - q) <= np.linalg.norm(u0 - q) * (1 + 1e-9)
    assert np.linalg.norm(x - u0) >= np.linalg.norm(p - u0) * (1 - 1e-6)
    assert np.linalg.norm(x - p) <= 1e-5 * np.linalg.norm(p - u0)


def _current_matrix(loop, n):
    """Setpoint-to-coil-current Toeplitz matrix: the closed loop's third state (the plant's
    [x, v, i]), by python-control's impulse response with that state as the output."""
    import control as ct
    from scipy.linalg import toeplitz

    s = loop.loop.system
    sys = ct.ss(s.A, s.B[:, :1], np.eye(s.nstates)[2:3], 0.0, s.dt)
    return toeplitz(ct_impulse(sys, n), np.zeros(n))


def test_voltage_current_and_slew_projection_matches_an_independent_cvxpy_solve():
    """All three limits in one QP (one state recursion of the loop) at a 160-sample window:
    the nearest input of the dense problem solved independently (cvxpy, Toeplitz matrices
    of python-control's impulse responses), every limit met to rounding."""
    loop, n = bearing_loop(), 160
    rho = _ref(n)[:n]
    u0 = np.random.default_rng(3).standard_normal(n) * 2e-6
    V, I = _voltage_matrix(loop, n), _current_matrix(loop, n)
    ls = LimitSet(loop, rho, voltage_limit=25.0, current_limit=0.3, slew_limit=0.6)
    S = V - np.vstack([np.zeros((1, n)), V[:-1]])
    peaks = [np.max(np.abs(M @ (rho + u0))) for M in (V, I, S)]
    assert all(p > lim for p, lim in zip(peaks, (25.0, 0.3, 0.6), strict=True))
    x = ls.project(u0)
    ref = _cvxpy_projection(V, rho, u0, 0.6, v_max=25.0, current=(I, 0.3))
    assert np.linalg.norm(x - ref) <= 1e-5 * np.linalg.norm(ref - u0)
    for M, lim in ((V, 25.0), (I, 0.3), (S, 0.6)):
        assert np.max(np.abs(M @ (rho + x))) <= lim * (1 + 1e-8)


def test_all_three_limits_enforced_on_the_nonlinear_bearing():
    """Voltage, current and slew enforced together (each shrunk by LIMIT_MODEL_MARGIN, as
    tracking_validation does): the learned trials of the nonlinear bearing stay within
    all three, where unenforced they exceed each."""
    from liftedilc.apps.amb.robust import LIMIT_MODEL_MARGIN

    d, r, K = _overshooting_design(), _ref(200), 2
    v_max, i_max, slew = 60.0, 1.5, 1.0
    free = trial_limits(simulate_bearing(d, r, K, nonlinear=True), i0=AMB_DEFAULT.i0)
    assert all(row["peak_voltage"] > v_max and row["peak_current"] > i_max
               and row["peak_slew"] > slew for row in free[1:])
    shrink = 1 - LIMIT_MODEL_MARGIN
    nl = simulate_bearing(d, r, K, nonlinear=True, voltage_limit=shrink * v_max,
                          current_limit=shrink * i_max, slew_limit=shrink * slew)
    assert nl.projected == (1, 2)
    rows = trial_limits(nl, i0=AMB_DEFAULT.i0, current_limit=i_max, voltage_limit=v_max,
                        slew_limit=slew)
    assert all(row["within"] for row in rows[1:])
