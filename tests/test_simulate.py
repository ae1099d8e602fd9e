"""Tests of liftedilc.simulate: lifted vs sample-by-sample trials, signals, nonlinear model."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from liftedilc import (
    DimensionError,
    harmonic_reference,
    simulate_lifted,
    simulate_time_domain,
    step_reference,
)
from liftedilc.apps.amb import (
    AMBNonlinearPlant,
    PaperDisturbance,
    load_preset,
    paper_harmonic_reference,
    paper_step_reference,
)
from liftedilc.errors import ParameterError, PhysicalLimitError, SystemTypeError


@pytest.fixture(scope="module")
def physical():
    return load_preset("tang2019-physical")


@pytest.mark.parametrize("reference", ["step", "harmonic"])
@pytest.mark.parametrize("kind", ["classical", "composite"])
def test_lifted_and_time_domain_agree_over_30_trials(physical, reference, kind):
    lifted = physical.simulate(kind, reference, method="lifted")
    timed = physical.simulate(kind, reference, method="time")
    assert lifted.errors.shape == (31, physical.N)
    scale = np.abs(lifted.errors).max()
    assert_allclose(timed.errors, lifted.errors, rtol=0, atol=1e-9 * scale)


def test_disturbance_estimate_in_time_domain(physical):
    h = physical.simulate("composite", "harmonic", method="time", trials=3)
    d = physical.disturbance(3, physical.dt * np.arange(physical.N))
    # After the observer transient the estimate follows the (iteration-varying) force.
    assert_allclose(h.d_hat[3, -100:], d[-100:], rtol=1e-3)


def test_signals():
    N, dt = 1000, 1e-5
    t = dt * np.arange(N + 1)
    # Generic: every number from the caller (closed forms as the reference).
    r = harmonic_reference(N, dt=dt, amplitude=2.0, omega=50.0, rate=10.0)
    assert_allclose(r, 2.0 * (1 - np.exp(-10.0 * t)) * np.sin(50.0 * t), rtol=1e-14)
    assert_allclose(harmonic_reference(N, dt=dt, amplitude=2.0, omega=50.0),
                    2.0 * np.sin(50.0 * t), rtol=1e-14)
    assert_allclose(step_reference(N, dt=dt, amplitude=0.3), 0.3)
    with pytest.raises(TypeError, match="omega"):
        harmonic_reference(N, dt=dt, amplitude=1.0)        # no bearing default
    with pytest.raises(TypeError, match="amplitude"):
        step_reference(N, dt=dt)
    with pytest.raises(ParameterError, match="rate must be > 0"):
        harmonic_reference(N, dt=dt, amplitude=1.0, omega=1.0, rate=-1.0)
    # The bearing paper's signals (Sec. 6) live in liftedilc.apps.amb.
    assert_allclose(paper_harmonic_reference(N, dt=dt),
                    0.5e-3 * (1 - np.exp(-1200 * t)) * np.sin(3000 * t))
    assert_allclose(paper_step_reference(N, dt=dt), 0.5e-3)
    d1, d2 = PaperDisturbance(1.0), PaperDisturbance(2.5)
    assert_allclose(d2(4, t), 2.5 * d1(4, t), rtol=1e-15)
    assert_allclose(d1(0, t), 0.0)
    assert_allclose(d1(2, t[:1]), 0.02 + 0.002 * np.exp(-2.8) * np.sin(-2.0))


def test_nonlinear_model_small_and_large_amplitude(physical):
    scheme = physical.scheme("classical")
    r = paper_harmonic_reference(physical.N, dt=physical.dt, amplitude=1e-6)
    lin = simulate_time_domain(scheme, r, None, 1)
    nl = simulate_time_domain(scheme, r, None, 1,
                              plant_model=AMBNonlinearPlant(physical.params, dt=physical.dt))
    # At 1 um (0.1 % of the gap) the linearization holds to about that order.
    rel = np.abs(nl.errors - lin.errors).max() / np.abs(lin.errors).max()
    assert 0 < rel < 2e-2
    with pytest.raises(PhysicalLimitError, match="touches the magnet"):
        simulate_time_domain(scheme, physical.reference("step"), None, 1,
                             plant_model=AMBNonlinearPlant(physical.params, dt=physical.dt))


def test_bad_input(physical):
    scheme = physical.scheme("classical")
    with pytest.raises(DimensionError):
        simulate_lifted(scheme, np.zeros(physical.N), None, 1)
    with pytest.raises(SystemTypeError):
        simulate_time_domain(scheme, np.zeros(physical.N + 1), 3.0, 1)
    with pytest.raises(DimensionError):
        simulate_time_domain(scheme, np.zeros(physical.N + 1), lambda k, t: t[:-1], 1)


def test_trial_history_plot_draws_norms_and_bound():
    from liftedilc.simulate import TrialHistory

    h = TrialHistory(errors=np.array([[1.0, 0.0], [0.5, 0.0], [0.25, 0.0]]), method="lifted")
    fig = h.plot(bound=[1.0, 0.6, 0.4])
    ys = [line.get_ydata() for line in fig.axes[0].lines]
    np.testing.assert_allclose(ys[0], [1.0, 0.5, 0.25])
    np.testing.assert_allclose(ys[1], [1.0, 0.6, 0.4])


def test_disturbance_amplitude_must_be_finite():
    import pytest

    from liftedilc.errors import NonFiniteError

    with pytest.raises(NonFiniteError, match="amplitude must be a finite number, got nan"):
        PaperDisturbance(float("nan"))
