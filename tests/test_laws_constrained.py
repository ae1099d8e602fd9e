"""The projection onto actuator limits and the constrained law.

References: ``np.clip`` (box), scipy's SLSQP and a dense KKT check (multipliers by NNLS on
the active rows) for the general QP, and a trial loop whose plant output comes from
``control.forced_response`` (not from the lifted operator the law uses).
"""

from __future__ import annotations

import contextlib
import warnings

import control as ct
import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize, nnls

from liftedilc import lift
from liftedilc.errors import NumericalError, ParameterError, SystemTypeError
from liftedilc.laws import ArimotoLaw, ConstrainedLaw, p_type, project_input

SETTINGS = settings(max_examples=25, deadline=None)


def _problem(seed: int, n: int):
    """Random limits around a feasible point x0, and a proposal far outside them."""
    rng = np.random.default_rng(seed)
    x0 = rng.normal(size=n)
    lower = x0 - rng.uniform(0.05, 1.0, n)
    upper = x0 + rng.uniform(0.05, 1.0, n)
    rate = np.abs(np.diff(x0, prepend=0.0)) + rng.uniform(0.01, 0.5, n)
    M = rng.normal(size=(n + 1, n))
    off = rng.normal(size=n + 1)
    omax = np.abs(off + M @ x0) + rng.uniform(0.05, 1.0, n + 1)
    u = x0 + 3 * rng.normal(size=n)
    limits = dict(lower=lower, upper=upper, rate_max=rate, previous=0.0, output_map=M,
                  output_offset=off, output_max=omax)
    return u, limits, x0


def _rows(limits, n):
    """All limits as ``G x <= h`` (dense), independent of the module's own assembly."""
    eye = np.eye(n)
    D = eye - np.eye(n, k=-1)  # row 0: x(0) - previous
    d0 = np.zeros(n)
    d0[0] = limits["previous"]
    M, off, omax = limits["output_map"], limits["output_offset"], limits["output_max"]
    G = np.vstack([eye, -eye, D, -D, M, -M])
    h = np.concatenate([limits["upper"], -limits["lower"], limits["rate_max"] + d0,
                        limits["rate_max"] - d0, omax - off, omax + off])
    return G, h


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.integers(1, 12))
def test_box_only_is_clipping(seed, n):
    rng = np.random.default_rng(seed)
    u = 3 * rng.normal(size=n)
    lo = -rng.uniform(0, 1, n)
    hi = rng.uniform(0, 1, n)
    res = project_input(u, lower=lo, upper=hi)
    np.testing.assert_array_equal(res.u, np.clip(u, lo, hi))
    assert res.active == bool(np.any((u < lo) | (u > hi)))
    assert res.status == ("clipped" if res.active else "inactive")


@contextlib.contextmanager
def _route(route: str):
    """``"qp"``: the active-set iteration declines, so the QP and its polish solve."""
    g = project_input.__globals__
    saved = g["_active_set"]
    if route == "qp":
        g["_active_set"] = lambda fams, u: None
    try:
        yield
    finally:
        g["_active_set"] = saved


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.integers(2, 6), st.sampled_from(["active-set", "qp"]))
def test_general_projection_matches_slsqp_and_kkt(seed, n, route):
    u, limits, _ = _problem(seed, n)
    G, h = _rows(limits, n)
    assume(np.any(G @ u > h))
    with _route(route):
        res = project_input(u, **limits)
    x, active = res
    assert active
    assert route == "qp" or res.status in ("active-set", "optimal", "optimal_inaccurate")
    # Feasibility to the documented tolerance (absolute here: the limits are O(1)).
    assert np.max(G @ x - h) <= 1e-6
    # KKT: u - x = G_A^T lam with lam >= 0 on the active rows only.
    act = G @ x - h >= -1e-7
    lam, resid = nnls(G[act].T, u - x)
    assert resid <= 1e-9 * max(1.0, np.linalg.norm(u - x))
    # SLSQP from the (feasible) projection's neighbourhood and from the proposal.
    ref = minimize(lambda y: 0.5 * np.sum((y - u) ** 2), u, jac=lambda y: y - u,
                   constraints=[{"type": "ineq", "fun": lambda y: h - G @ y,
                                 "jac": lambda y: -G}], method="SLSQP",
                   options={"ftol": 1e-14, "maxiter": 500})
    assume(ref.success and np.max(G @ ref.x - h) <= 1e-8)
    np.testing.assert_allclose(x, ref.x, atol=1e-8)  # the active-set polish: exact


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.integers(2, 6))
def test_projection_is_nonexpansive(seed, n):
    u, limits, _ = _problem(seed, n)
    v = u + np.random.default_rng(seed + 1).normal(size=n)
    a, b = project_input(u, **limits).u, project_input(v, **limits).u
    assert np.linalg.norm(a - b) <= np.linalg.norm(u - v) * (1 + 1e-6) + 1e-8


def test_inactive_limits_return_the_input_unchanged_without_solving(monkeypatch):
    _, limits, feasible = _problem(3, 5)  # x0 is strictly inside every limit
    monkeypatch.setitem(project_input.__globals__, "_qp", lambda *a: pytest.fail("solved"))
    res = project_input(feasible, **limits)
    assert res.status == "inactive" and not res.active and res.distance == 0
    np.testing.assert_array_equal(res.u, feasible)


def test_rate_limit_first_sample_free_or_from_previous():
    free = project_input([5.0, 5.0], rate_max=1.0)
    assert free.status == "inactive"  # u(0) free
    fixed = project_input([5.0, 5.0], rate_max=1.0, previous=0.0)
    # Nearest point to (5, 5) with x0 <= 1, x1 - x0 <= 1: (1, 2) by KKT (hand-solved).
    np.testing.assert_allclose(fixed.u, [1.0, 2.0], atol=1e-7)


def test_infeasible_limits_name_the_limit_and_sample():
    with pytest.raises(ParameterError, match=r"lower\[1\] = 2 > upper\[1\] = 1"):
        project_input(np.zeros(3), lower=[0, 2, 0], upper=1)
    with pytest.raises(ParameterError, match=r"output_offset\[0\] = 3 alone exceeds "
                                             r"output_max\[0\] = 2"):
        project_input(np.zeros(3), output_map=np.eye(3, k=-1), output_offset=[3, 0, 0],
                      output_max=2)
    with pytest.raises(ParameterError, match="at sample 2 the rate limit"):
        project_input(np.zeros(3), rate_max=0.1, previous=0.0, lower=[-1, -1, 0.5],
                      upper=1)
    with pytest.raises(ParameterError, match="together with the box"):
        project_input(np.ones(3), output_map=np.tril(np.ones((3, 3))), output_max=1.5,
                      lower=1)
    with pytest.raises(ParameterError, match="output limit alone"):
        project_input(np.ones(2), output_map=np.array([[1.0, 0], [1.0, 0]]),
                      output_offset=[0, 3.0], output_max=1)


def test_solution_violating_the_limits_is_a_numerical_error(monkeypatch):
    # Whichever route returns the point, the limits are re-checked after it.
    monkeypatch.setitem(project_input.__globals__, "_active_set", lambda fams, u: u)
    with pytest.raises(NumericalError, match="violates the rate limit"):
        project_input([0.0, 3.0], rate_max=1.0)
    monkeypatch.setitem(project_input.__globals__, "_active_set", lambda fams, u: None)
    monkeypatch.setitem(project_input.__globals__, "_qp", lambda fams, u, s: (u, "optimal"))
    with pytest.raises(NumericalError, match="violates the rate limit"):
        project_input([0.0, 3.0], rate_max=1.0)


def _plant(N):
    sys = ct.tf([0.5], [1, -0.5], 1.0)  # one-sample delay: G maps u(0..N-1) to y(1..N)
    return sys, lift(sys, N)


def _trial(sys, u):
    """The plant output y(1..N) for the input u(0..N-1), simulated in the time domain."""
    y = ct.forced_response(sys, T=np.arange(u.size + 1), U=np.append(u, 0.0)).outputs
    return np.asarray(y).ravel()[1:]


def _run(law, sys, r, trials):
    u = np.zeros(r.size)
    us = [u]
    for _ in range(trials):
        u = law.update(u, r - _trial(sys, u))
        us.append(u)
    return np.array(us)


def test_constrained_law_converges_to_the_feasible_unconstrained_fixed_point():
    N = 20
    sys, G = _plant(N)
    base = ArimotoLaw(p_type(1.5, N))
    r = 0.5 * np.sin(np.linspace(0, np.pi, N))
    # u_inf peaks at 0.51 with steps <= 0.17; the first trial (1.5 r) reaches 0.75.
    law = ConstrainedLaw(base, lower=-2.0, upper=0.6, rate_max=0.3, previous=0.0)
    fp = law.fixed_point_check(G, r)
    # Independent: u_inf solves G u = r (dense numpy), and the limits hold there.
    u_ref = np.linalg.solve(G.to_dense(), r)
    np.testing.assert_allclose(fp.u_inf, u_ref, rtol=1e-9, atol=1e-12)
    assert fp.feasible and fp.contraction < 1
    U = _run(law, sys, r, 60)
    assert np.any([law.project(U[k], r - _trial(sys, U[k])).active for k in range(3)])
    dist = np.linalg.norm(U - u_ref, axis=1)
    assert np.all(dist[1:] <= fp.contraction * dist[:-1] * (1 + 1e-9) + 1e-12)
    assert dist[-1] <= 1e-6 * dist[0]


def test_constrained_law_stays_within_the_limits_when_the_fixed_point_is_not_feasible():
    N = 20
    sys, G = _plant(N)
    base = ArimotoLaw(p_type(1.5, N))
    r = np.ones(N)  # u_inf = G^-1 r starts at 2: above the limit
    # The limited signal: a first-order filter of u (lifted without shift, like a loop's
    # setpoint-to-voltage map), checked below with forced_response.
    vsys = ct.tf([1.0, -0.2], [1.0, 0.3], 1.0)
    V = lift(vsys, N, shift=0)
    limits = dict(upper=1.6, rate_max=0.4, previous=0.0, output_map=V, output_max=1.5)
    law = ConstrainedLaw(base, **limits)
    fp = law.fixed_point_check(G, r)
    assert not fp.feasible and fp.contraction < 1
    unconstrained = _run(base, sys, r, 30)
    assert np.max(unconstrained) > 1.6  # the unconstrained iteration exceeds the limits
    U = _run(law, sys, r, 30)
    for u in U[1:]:
        v = np.asarray(ct.forced_response(vsys, T=np.arange(N), U=u).outputs).ravel()
        assert np.max(u) <= 1.6 + 1e-7
        assert np.max(np.abs(np.diff(u, prepend=0.0))) <= 0.4 + 1e-7
        assert np.max(np.abs(v)) <= 1.5 * (1 + 1e-7)
    steps = np.linalg.norm(np.diff(U, axis=0), axis=1)
    assert np.all(steps[1:] <= fp.contraction * steps[:-1] * (1 + 1e-6) + 1e-9)
    # Its limit is the constrained fixed point u* = P(T u* + c), not u_inf.
    u_star = U[-1]
    again = law.update(u_star, r - _trial(sys, u_star))
    np.testing.assert_allclose(again, u_star, atol=1e-8)
    assert np.linalg.norm(u_star - fp.u_inf) > 0.1


def test_constrained_law_interface():
    N = 5
    base = ArimotoLaw(p_type(0.5, N))
    law = ConstrainedLaw(base, upper=1.0)
    assert law.N == N and law.name.startswith("constrained") and law.realtime is None
    assert law.record()["family"] == "constrained"
    with pytest.raises(SystemTypeError, match="no trial matrices"):
        law.trial_maps(lift(ct.tf([1], [1, -0.5], 1.0), N))
    with pytest.raises(ParameterError, match="unknown limit"):
        ConstrainedLaw(base, voltage=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.testing.assert_array_equal(law.update(np.zeros(N), 4 * np.ones(N)), np.ones(N))


def _lsq_reference(G, u, e, we, wdu, wu, lower, upper):
    """The box-constrained norm-optimal step by scipy's bounded least squares."""
    from scipy.optimize import lsq_linear

    n = u.size
    A = np.vstack([np.sqrt(we) * G, np.sqrt(wdu) * np.eye(n), np.sqrt(wu) * np.eye(n)])
    b = np.concatenate([np.sqrt(we) * (e + G @ u), np.sqrt(wdu) * u, np.zeros(n)])
    return lsq_linear(A, b, bounds=(lower, upper), method="bvls", tol=1e-14).x


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**32 - 1))
# A CI run: the polish held a row whose multiplier was -2.6e-5 (relative), 3.6e-5 off.
@example(12960372)
def test_constrained_norm_optimal_law_against_closed_form_and_lsq_linear(seed):
    from liftedilc.laws import ConstrainedNormOptimalLaw, NormOptimalLaw

    rng = np.random.default_rng(seed)
    N = 8
    Gop = lift(ct.tf([0.5], [1, -rng.uniform(0.2, 0.8)], 1.0), N)
    G = Gop.to_dense()
    u, e = rng.normal(size=N), rng.normal(size=N)
    we, wdu, wu = 1.0, rng.uniform(0.01, 1.0), rng.uniform(0.0, 0.1)
    free = NormOptimalLaw(G, we=we, wdu=wdu, wu=wu).update(u, e, method="dense")
    loose = ConstrainedNormOptimalLaw(G, we=we, wdu=wdu, wu=wu,
                                      upper=np.max(free) + 1.0).step(u, e)
    assert loose.status == "inactive"
    np.testing.assert_array_equal(loose.u, free)
    hi = np.max(free) - 0.3 * np.ptp(free)
    law = ConstrainedNormOptimalLaw(G, we=we, wdu=wdu, wu=wu, lower=-np.inf, upper=hi)
    res = law.step(u, e)
    assert res.active and np.max(res.u) <= hi
    ref = _lsq_reference(G, u, e, we, wdu, wu, -np.inf, hi)
    np.testing.assert_allclose(res.u, ref, atol=1e-9 * max(1.0, np.max(np.abs(ref))))
    # The lifted operator (G z by its state recursion in the QP) gives the same input.
    by_state = ConstrainedNormOptimalLaw(Gop, we=we, wdu=wdu, wu=wu, upper=hi).update(u, e)
    np.testing.assert_allclose(by_state, ref, atol=1e-9 * max(1.0, np.max(np.abs(ref))))


def test_constrained_norm_optimal_law_in_a_time_domain_run():
    from liftedilc.laws import ConstrainedNormOptimalLaw

    N = 20
    sys, G = _plant(N)
    r = np.ones(N)
    law = ConstrainedNormOptimalLaw(G, we=1.0, wdu=0.1, upper=1.6, rate_max=0.4,
                                    previous=0.0)
    assert law.N == N and law.record()["family"] == "constrained_norm_optimal"
    U = _run(law, sys, r, 15)
    errs = [np.linalg.norm(r - _trial(sys, u)) for u in U]
    for u in U[1:]:
        assert np.max(u) <= 1.6 + 1e-7
        assert np.max(np.abs(np.diff(u, prepend=0.0))) <= 0.4 + 1e-7
    # The model is exact here: every trial's optimum is no worse than keeping u_k
    # (feasible after the first trial), so the error norm never grows.
    assert np.all(np.diff(errs[1:]) <= 1e-9)
    with pytest.raises(SystemTypeError, match="no trial matrices"):
        law.trial_maps(G)


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**32 - 1))
@example(seed=261)
def test_output_limit_by_state_recursion_equals_the_dense_rows(seed):
    """A lifted operator with a realization is limited through its state recursion.

    Both paths solve the same strictly convex projection; where the active-set polish of
    one is not accepted it keeps Clarabel's point, so the two agree to the solver's
    accuracy (seed 261, found by a CI run: 8.8e-8 apart, distances equal to 6e-13, both
    feasible), and their distances to the same optimum agree far closer."""
    rng = np.random.default_rng(seed)
    N = 40
    V = lift(ct.tf([1.0, -rng.uniform(-0.9, 0.9)], [1.0, -rng.uniform(0.5, 0.99)], 1.0), N,
             shift=0)
    u = np.cumsum(rng.normal(size=N)) * 0.3
    vmax = 0.5 * np.max(np.abs(V.to_dense() @ u))
    a = project_input(u, upper=2.0, output_map=V, output_max=vmax)
    b = project_input(u, upper=2.0, output_map=V.to_dense(), output_max=vmax)
    np.testing.assert_allclose(a.u, b.u, atol=1e-6 * np.max(np.abs(b.u)))
    assert abs(a.distance - b.distance) <= 1e-9 * b.distance
    assert np.max(np.abs(V.to_dense() @ a.u)) <= vmax * (1 + 1e-9)


def test_constrained_law_runs_in_the_library_time_domain_simulator():
    from liftedilc.simulate import simulate_time_domain
    from liftedilc.trialmap import ILCScheme

    N, dt = 30, 0.1
    plant = ct.ss(ct.tf([1.0], [1.0, 1.0]))
    g0 = lift(plant, N, dt=dt).to_dense()[0, 0]
    law = ConstrainedLaw(ArimotoLaw(p_type(0.8 / g0, N)), upper=1.2, rate_max=0.3,
                         previous=0.0)
    hist = simulate_time_domain(ILCScheme(plant=plant, dt=dt, N=N, law=law), np.ones(N + 1),
                                trials=10)
    assert np.max(hist.ilc) <= 1.2 + 1e-9  # the applied feedforward, trial by trial
    assert np.max(np.abs(np.diff(hist.ilc, axis=1, prepend=0.0))) <= 0.3 * (1 + 1e-9)
    assert np.linalg.norm(hist.errors[-1]) < 0.5 * np.linalg.norm(hist.errors[0])


def _loop(rng, unstable: bool):
    """A plant 1/(z - a) (unstable for a > 1) under P feedback k, closed-loop pole
    a - k in (0.2, 0.8): the setpoint rho -> [y, v], v = k (rho - y), one realization."""
    a = rng.uniform(1.02, 1.2) if unstable else rng.uniform(0.3, 0.95)
    k = a - rng.uniform(0.2, 0.8)
    return ct.ss([[a - k]], [[k]], [[1.0], [-k]], [[0.0], [k]], 1.0)


def _impulse_matrix(sys, n):
    """Lower-triangular Toeplitz matrix from python-control's impulse response."""
    from scipy.linalg import toeplitz

    h = ct.impulse_response(sys, T=np.arange(n, dtype=float)).outputs.ravel()
    return toeplitz(h, np.zeros(n))


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans(), st.sampled_from(["active-set", "qp"]))
# Degenerate optima (found by CI runs): a row near its bound with a wrong-signed
# multiplier made the polish keep the solver's point, 1.8e-7 off the projection (1053), or
# hold the row with a multiplier of -4e-6, 1.3e-6 off (24388002).
@example(1053, False, "qp")
@example(24388002, False, "qp")
@example(1053, False, "active-set")
@example(24388002, False, "active-set")
def test_output_rate_and_shared_recursion_match_slsqp_and_kkt(seed, unstable, route):
    """outputs=: limits on y and on a second output v of the same loop (one shared state
    recursion), and on v's rate from v(-1) = previous (the recursion's rows differenced),
    against SLSQP and a KKT check on dense rows from python-control's impulse responses."""
    rng = np.random.default_rng(seed)
    n = 24
    cl = _loop(rng, unstable)
    Y, V = _impulse_matrix(cl[0, 0], n), _impulse_matrix(cl[1, 0], n)
    x0 = np.cumsum(rng.normal(size=n))             # feasible by construction
    yoff = 0.3 * rng.normal(size=n)
    y = yoff + Y @ x0
    rmax = np.max(np.abs(np.diff(V @ x0, prepend=0.0))) * rng.uniform(1.01, 1.3)
    # v's offset and the sample before the trial far from 0: a sign slip would be seen
    voff = np.full(n, 5 * rmax)
    prev = voff[0] + (V @ x0)[0] - 0.9 * rmax * np.sign(rng.normal())
    v = voff + V @ x0
    ymax, vmax = (np.max(np.abs(w)) * rng.uniform(1.01, 1.3) for w in (y, v))
    u = x0 + 2 * rng.normal(size=n)
    outputs = [{"map": lift(cl[0, 0], n, shift=0), "max": ymax, "offset": yoff},
               {"map": lift(cl[1, 0], n, shift=0), "max": vmax, "offset": voff,
                "rate_max": rmax, "previous": prev}]
    D = np.eye(n) - np.eye(n, k=-1)
    d0 = D @ voff - np.r_[prev, np.zeros(n - 1)]
    G = np.vstack([Y, -Y, V, -V, D @ V, -D @ V])
    h = np.concatenate([ymax - yoff, ymax + yoff, vmax - voff, vmax + voff, rmax - d0,
                        rmax + d0])
    assume(np.any(G @ u > h))
    with _route(route):
        res = project_input(u, outputs=outputs)
    assert res.status == "active-set" or route == "qp" or res.status.startswith("optimal")
    assert res.active and np.max(G @ res.u - h) <= 1e-7 * max(ymax, vmax)
    act = G @ res.u - h >= -1e-7 * max(ymax, vmax)
    lam, resid = nnls(G[act].T, u - res.u)
    assert resid <= 1e-8 * max(1.0, np.linalg.norm(u - res.u))
    ref = minimize(lambda x: 0.5 * np.sum((x - u) ** 2), res.u, jac=lambda x: x - u,
                   constraints=[{"type": "ineq", "fun": lambda x: h - G @ x,
                                 "jac": lambda x: -G}], method="SLSQP",
                   options={"ftol": 1e-15, "maxiter": 500})
    assume(ref.success and np.max(G @ ref.x - h) <= 1e-9 * max(ymax, vmax))
    np.testing.assert_allclose(res.u, ref.x, atol=1e-7 * max(1.0, np.abs(u).max()))


def test_output_rate_first_step_free_and_bad_entries():
    M = np.tril(np.ones((3, 3)))                   # y = cumsum(x): its rate is x itself
    free = project_input([5.0, 1.0, 1.0], outputs=[{"map": M, "rate_max": 1.0}])
    assert free.status == "inactive"               # y(0) free
    held = project_input([5.0, 1.0, 1.0], outputs=[{"map": M, "rate_max": 1.0,
                                                    "previous": 0.0}])
    np.testing.assert_allclose(held.u, [1.0, 1.0, 1.0], atol=1e-8)
    with pytest.raises(ParameterError, match="needs a limit"):
        project_input([1.0], outputs=[{"map": np.eye(1)}])
    with pytest.raises(ParameterError, match="must be a dict"):
        project_input([1.0], outputs=[{"map": np.eye(1), "rate": 1.0}])
    with pytest.raises(ParameterError, match="give rate_max too"):
        project_input([1.0], outputs=[{"map": np.eye(1), "max": 1.0, "previous": 0.0}])
    with pytest.raises(ParameterError, match=r"outputs\[0\] limit alone is infeasible"):
        project_input(np.zeros(2), outputs=[{"map": np.array([[1.0, 0], [1.0, 0]]),
                                             "offset": [0, 3.0], "max": 1.0}])


def _few_active(seed: int, unstable: bool):
    """The bearing's case: a proposal near the limits, which it exceeds at a few samples
    (output, output rate); the dense rows ``G x <= h`` from python-control's impulse
    responses."""
    rng = np.random.default_rng(seed)
    n = 60
    cl = _loop(rng, unstable)
    Y, V = _impulse_matrix(cl[0, 0], n), _impulse_matrix(cl[1, 0], n)
    x0 = np.sin(np.arange(n) * rng.uniform(0.05, 0.3)) + 0.1 * rng.normal(size=n)
    u = x0 + 0.05 * rng.normal(size=n)
    ymax = np.max(np.abs(Y @ u)) * rng.uniform(0.9, 0.99)
    rmax = np.max(np.abs(np.diff(V @ u, prepend=0.0))) * rng.uniform(0.9, 0.99)
    outputs = [{"map": lift(cl[0, 0], n, shift=0), "max": ymax},
               {"map": lift(cl[1, 0], n, shift=0), "rate_max": rmax, "previous": 0.0}]
    D = np.eye(n) - np.eye(n, k=-1)
    G = np.vstack([Y, -Y, D @ V, -D @ V])
    h = np.concatenate([np.full(2 * n, ymax), np.full(2 * n, rmax)])
    return u, outputs, G, h, max(ymax, rmax)


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans())
def test_a_few_active_limits_give_the_projection(seed, unstable):
    """Whichever route solves it: KKT by NNLS on the dense rows, and SLSQP."""
    u, outputs, G, h, scale = _few_active(seed, unstable)
    assume(np.any(G @ u > h))
    res = project_input(u, outputs=outputs)
    assert res.status in ("active-set", "optimal")
    assert np.max(G @ res.u - h) <= 1e-9 * scale
    act = G @ res.u - h >= -1e-9 * scale
    lam, resid = nnls(G[act].T, u - res.u)
    assert resid <= 1e-9 * max(1.0, np.linalg.norm(u - res.u))
    ref = minimize(lambda x: 0.5 * np.sum((x - u) ** 2), res.u, jac=lambda x: x - u,
                   constraints=[{"type": "ineq", "fun": lambda x: h - G @ x,
                                 "jac": lambda x: -G}], method="SLSQP",
                   options={"ftol": 1e-15, "maxiter": 500})
    assume(ref.success and np.max(G @ ref.x - h) <= 1e-9 * scale)
    np.testing.assert_allclose(res.u, ref.x, atol=1e-8 * max(1.0, np.abs(u).max()))


def test_a_few_active_limits_are_what_the_active_set_iteration_solves():
    """On 100 such problems with at most a quarter of the samples violated (the regime it is
    for), the iteration solves nearly all: 797 of 800 measured; the rest, an inconsistent
    active set, go to the QP."""
    counts = {"active-set": 0, "other": 0}
    for seed in range(50):
        for unstable in (False, True):
            u, outputs, G, h, _ = _few_active(seed, unstable)
            if not 0 < np.count_nonzero(G @ u > h) <= u.size // 4:
                continue
            st_ = project_input(u, outputs=outputs).status
            counts["active-set" if st_ == "active-set" else "other"] += 1
    total = sum(counts.values())
    assert total >= 80 and counts["active-set"] >= 0.95 * total, counts


def test_many_active_rows_go_to_the_qp_at_once(monkeypatch):
    """A slew-like limit active at most samples: the active-set iteration's cost grows as
    the cube of the active rows (26 s on the bearing's slew before this guard, against
    0.25 s for the QP), so it declines before factorizing anything; the QP still gives the
    projection (checked by the KKT conditions with NNLS)."""
    import liftedilc.laws.constrained as cmod

    rng = np.random.default_rng(5)
    n = 200                                            # above ACTIVE_SET_MIN_ROWS rows
    u = np.cumsum(rng.choice([-1.0, 1.0], n))          # steps of 1 at every sample
    calls = []
    real = cmod.sla.cho_factor
    monkeypatch.setattr(cmod.sla, "cho_factor", lambda *a, **k: calls.append(1) or real(*a, **k))
    fams, _ = cmod._families(u, None, None, 0.3, None, None, None, None)
    assert cmod._active_set(fams, u) is None and not calls
    res = project_input(u, rate_max=0.3)
    assert res.status.startswith("optimal")
    D = (np.eye(n) - np.eye(n, k=-1))[1:]
    G, h = np.vstack([D, -D]), np.full(2 * (n - 1), 0.3)
    assert np.max(G @ res.u - h) <= 1e-8
    act = G @ res.u - h >= -1e-8
    lam, resid = nnls(G[act].T, u - res.u)
    assert resid <= 1e-8 * max(1.0, np.linalg.norm(u - res.u))


@pytest.mark.parametrize("k", [1e-9, 1.0, 1e9])
def test_the_projection_does_not_depend_on_a_limit_s_units(k):
    """Found by a review: the multipliers' sign test compared with the largest multiplier,
    which scales as 1/k with a limit written in other units (map and max times k, the same
    set), so a row whose multiplier had the wrong sign was kept and a point that is not the
    projection accepted. By hand: the projection of (1.5, 5) onto x0 + x1 <= 1 is
    (1.5, 5) - 2.75 (1, 1) = (-1.25, 2.25), where x0 <= 1 holds, so that row is released."""
    n = 40
    u = np.zeros(n)
    u[:2] = 1.5, 5.0
    row = np.zeros((1, n))
    row[0, :2] = k
    res = project_input(u, upper=np.r_[1.0, np.full(n - 1, np.inf)],
                        output_map=row, output_offset=[0.0], output_max=k)
    np.testing.assert_allclose(res.u[:2], [-1.25, 2.25], rtol=1e-8)
    np.testing.assert_array_equal(res.u[2:], 0.0)


def test_a_violation_at_rounding_level_only_is_still_projected():
    """Found by a review: the stacked rows round otherwise than each limit's own value, so
    the active-set iteration saw no violated row and raised a bare ValueError; the QP
    returns the (already feasible to rounding) input."""
    res = project_input([0.749, 0.749], rate_max=0.034, previous=0.715)
    assert res.max_violation_after <= 1e-12
    np.testing.assert_allclose(res.u, [0.749, 0.749], atol=1e-12)


def test_a_one_sample_input_with_a_rate_limit():
    """Found by a review: cvxpy's diff refuses one sample, so a one-sample input with a
    rate limit raised cvxpy's "Must have k >= 0". By hand: from previous = 0 the sample can
    move 0.5; without previous there is no step to limit, only the box."""
    assert project_input([2.0], upper=1.0, rate_max=0.5, previous=0.0).u.tolist() == [0.5]
    assert project_input([2.0], upper=1.0, rate_max=0.5).u.tolist() == [1.0]
    one = lift(ct.ss([[0.5]], [[1.0]], [[1.0]], [[1.0]], 1.0), 1, shift=0)   # y(0) = u(0)
    res = project_input([2.0], outputs=[{"map": one, "rate_max": 0.5, "previous": 0.0}])
    np.testing.assert_allclose(res.u, [0.5], rtol=1e-9)
