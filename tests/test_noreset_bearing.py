"""Rotor unbalance on the bearing: the lifted no-reset model against the sample-by-sample
bearing run, the certificate at 2000 samples per revolution, and the acceptance figures."""

from __future__ import annotations

import json
import math
from pathlib import Path

import control as ct
import numpy as np
import pytest

from liftedilc import lift
from liftedilc.apps.amb import AMB_DEFAULT
from liftedilc.apps.amb import unbalance as ub
from liftedilc.apps.amb.robust import AMB_VOLTAGE_LIMIT
from liftedilc.certification.noreset import certify_noreset
from liftedilc.errors import NotTrialPeriodicWarning
from liftedilc.laws import FIRLaw
from liftedilc.noreset import simulate_noreset
from liftedilc.periodic import check_trial_periodic, converged_error

LAW = Path(__file__).resolve().parent.parent / "examples" / "data" / "unbalance_law.json"
DT = 1e-5


def test_unbalance_numbers():
    # m e Omega^2 with m = 1.637 kg, e = 1 um, Omega = 3000 rad/s: 14.733 N (the 14.7)
    assert ub.unbalance_force(3000.0) == pytest.approx(1.637e-6 * 9e6, rel=1e-12)
    d = ub.unbalance_disturbance(ub.rad_per_s(ub.UNBALANCE_RPM))
    assert d.samples_per_period(dt=DT) == pytest.approx(2000.0, rel=1e-12)
    assert d.trial_periodic(2000, dt=DT)
    assert not ub.unbalance_disturbance(3000.0).trial_periodic(2000, dt=DT)


def test_lifted_model_matches_the_bearing_run_back_to_back():
    law = ub.load_law(LAW, 2000)
    m = ub.unbalance_model(law)
    d = ub.unbalance_disturbance(3000.0)                       # 14.7 N, unsynchronized
    run = ub.run_back_to_back(law, d, 3, nonlinear=False)
    h = simulate_noreset(m, None, lambda k: d.trial(k, m.n_in, dt=DT, q=2), 3)
    assert np.max(np.abs(h.errors - run.errors)) <= 1e-8 * np.max(np.abs(run.errors))


def _dense_T(m, law):
    """``T_u = F^T F (I - L G_e)`` from dense factors (faster than column by column)."""
    data = json.loads(LAW.read_text())
    F = lift(ct.tf(data["Q"]["num"], data["Q"]["den"], data["dt"]), m.n_in, shift=0)
    F = F.to_dense()
    L = FIRLaw(data["taps"], law.lead, law.N).to_dense()
    return (F.T @ F) @ (np.eye(m.n_in) - L @ m.G.to_dense()[-law.N:])


@pytest.mark.slow
def test_the_designed_law_is_certified_for_the_no_reset_map():
    law = ub.load_law(LAW, 2000)
    m = ub.unbalance_model(law)
    cert = certify_noreset(m, T_dense=_dense_T(m, law))
    assert cert.reset.verdict == "monotonic"
    assert cert.verdict == "monotonic" and cert.model == "no reset"
    assert cert.bound < 1.0
    # The bound is proven for the dense map too: ||M z||_W <= bound ||z||_W on samples.
    rng = np.random.default_rng(0)
    for _ in range(5):
        z = rng.standard_normal(m.n + m.d)
        wt = cert.weighting
        assert wt.value(m.matvec(z), m.n) <= cert.bound * wt.value(z, m.n) * (1 + 1e-9)


@pytest.mark.slow
def test_acceptance_nonlinear_bearing_30_revolutions():
    law = ub.load_law(LAW, 2000)
    d = ub.unbalance_disturbance(ub.rad_per_s(ub.UNBALANCE_RPM))
    learn = ub.run_back_to_back(law, d, ub.UNBALANCE_REVOLUTIONS, nonlinear=True)
    fb = ub.run_back_to_back(law, d, ub.UNBALANCE_REVOLUTIONS, nonlinear=True, learn=False)
    assert fb.rms[-1] >= 10 * learn.rms[-1]
    assert learn.peak_voltage.max() <= AMB_VOLTAGE_LIMIT
    assert learn.peak_current.max() <= AMB_DEFAULT.i0


def test_unsynchronized_rotor_is_warned_and_learning_hurts():
    law = ub.load_law(LAW, 2000)
    m = ub.unbalance_model(law)
    d = ub.unbalance_disturbance(3000.0)       # 9.549 revolutions per trial
    res = converged_error(m, d, trials=30, tail=5)
    assert not res.synchronized
    assert res.theta == pytest.approx(math.remainder(3000.0 * 2000 * DT, 2 * math.pi))
    assert res.gain > 1.0
    with pytest.warns(NotTrialPeriodicWarning, match="expected gain of learning"):
        check_trial_periodic(d, m.n_in, dt=DT, result=res)
    # The lifted steady state agrees with the sample-by-sample bearing.
    run = ub.run_back_to_back(law, d, 30, nonlinear=False)
    assert np.mean(run.error_rms[-5:]) == pytest.approx(res.converged, rel=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("n_in", [2000, 10_000])
def test_the_no_reset_certificate_is_structured_at_the_machine_s_N(n_in):
    """No dense SVD: the reset and time-weighted maps by their section bounds. At 2000
    samples the structured reset bound is above the dense norm; at both N the certified
    weighted bound holds on random vectors and on the power-iteration vector of M."""
    law = ub.load_law(LAW, n_in)
    m = ub.unbalance_model(law)
    cert = certify_noreset(m)
    assert cert.verdict == "monotonic" and cert.bound < 1.0
    assert "structured bound" in cert.reset.norm["upper_method"]
    assert cert.reset.norm["dense"] is None
    if n_in == 2000:
        assert cert.reset.upper >= np.linalg.norm(_dense_T(m, law), 2)
    wt = cert.weighting
    rng = np.random.default_rng(2)
    z = rng.standard_normal(m.n + m.d)
    for k in range(30):
        y = m.matvec(z)
        assert wt.value(y, m.n) <= cert.bound * wt.value(z, m.n) * (1 + 1e-9)
        z = y / np.linalg.norm(y) if k % 3 else rng.standard_normal(m.n + m.d)
