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
