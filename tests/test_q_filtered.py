"""The Q-filtered law u_{k+1} = Q(u_k + L e_k): lifted maps against trial-by-trial runs.

The reference runs each trial in the time domain with scipy.signal.dlsim (plant, causal Q,
forward-backward zero-phase Q) and applies L by numpy convolution, independently of the
lifted operators under test.
"""

import control as ct
import numpy as np
import pytest
import scipy.signal as sig
from numpy.testing import assert_allclose

from liftedilc import DimensionError, lift
from liftedilc.errors import SystemTypeError
from liftedilc.laws.q_filtered import QFilteredLaw

PLANTS = {
    "stable, relative degree 1": ct.tf([0.4, 0.2], [1, -1.1, 0.3], 1.0),
    "unstable pole 1.05": ct.tf([0.3], [1, -1.05], 1.0),
    "lightly damped pair": ct.tf([0.05, 0.05], [1, -1.9, 0.98], 1.0),
}
QF = ct.tf([0.2, 0.2], [1, -0.6], 1.0)          # low-pass, unit DC gain
TAPS, LEAD, N = np.array([0.1, 0.5, 0.3, 0.05]), 2, 30


def _dlsim(system, u):
    num, den = (np.ravel(v) for v in ct.tfdata(ct.tf(system))[:2])
    _, y = sig.dlsim((num, den, 1.0), u)
    return np.ravel(y)


def _reference_trials(P, zero_phase, trials, r_e, taps=TAPS):
    """Errors of trials 0..trials-1 from u_0 = 0, all in the time domain."""
    n_in = N + LEAD
    shift = 1                                     # these plants have D = 0, CB != 0
    u = np.zeros(n_in)
    errors = []
    for _ in range(trials):
        y = _dlsim(P, np.concatenate([u, np.zeros(shift)]))   # u at times 0..n_in-1
        e = r_e - y[shift + LEAD: shift + n_in]               # the error window
        errors.append(e)
        corr = np.convolve(taps, e)[: n_in]                   # index m <-> u(m - lead)
        v = u + np.concatenate([corr, np.zeros(n_in - corr.size)])
        if zero_phase:
            v = _dlsim(QF, _dlsim(QF, v)[::-1])[::-1]
        else:
            v = _dlsim(QF, v)
        u = v
    return np.array(errors), u


@pytest.mark.parametrize("zero_phase", [False, True])
@pytest.mark.parametrize("name", list(PLANTS))
def test_lifted_recursion_matches_trial_by_trial_simulation(name, zero_phase):
    P = PLANTS[name]
    r_e = np.sin(np.linspace(0, 3, N))
    ref, _ = _reference_trials(P, zero_phase, 8, r_e)
    G = lift(P, N + LEAD)
    assert G.shift == 1
    law = QFilteredLaw(TAPS, LEAD, N, Q=QF, zero_phase=zero_phase)
    u = np.zeros(N + LEAD)
    Ge = G.to_dense()[LEAD:]
    for k in range(8):
        e = r_e - Ge @ u
        assert_allclose(e, ref[k], rtol=0, atol=1e-10 * np.abs(ref).max())
        u = law.update(u, e)
    # The input-space map reproduces the same recursion: u_{k+1} = T_u u_k + Q L r_e.
    Tu = law.trial_maps(G).input.matmat(np.eye(N + LEAD))
    u0 = np.random.default_rng(1).standard_normal(N + LEAD)
    e0 = r_e - Ge @ u0
    assert_allclose(law.update(u0, e0), Tu @ u0 + law.update(np.zeros(N + LEAD), r_e),
                    rtol=1e-12, atol=1e-12)


def test_fixed_point_is_the_limit_of_the_iteration():
    P = PLANTS["stable, relative degree 1"]
    G = lift(P, N + LEAD)
    taps = 0.5 * TAPS                     # ||T_u|| = 0.44: a convergent design
    law = QFilteredLaw(taps, LEAD, N, Q=QF, zero_phase=True)
    Tu = law.trial_maps(G).input.matmat(np.eye(N + LEAD))
    rate = np.max(np.abs(np.linalg.eigvals(Tu)))
    assert rate < 0.9
    r_e = np.cos(np.linspace(0, 2, N))
    K = int(np.ceil(np.log(1e-13) / np.log(rate)))
    errors, _ = _reference_trials(P, True, K, r_e, taps)
    u_inf, e_inf = law.fixed_point(G, r_e)
    assert_allclose(errors[-1], e_inf, rtol=0, atol=1e-9 * np.abs(r_e).max())
    # The textbook closed form e_inf = (I - G_e (I - Q (I - L G_e))^-1 Q L) r_e, built from
    # dense matrices in the test.
    Ge = G.to_dense()[LEAD:]
    n_in = N + LEAD
    Lm = np.zeros((n_in, N))
    for i in range(N):
        Lm[i: i + taps.size, i] = taps[: max(0, min(taps.size, n_in - i))]
    F = lift(QF, n_in, shift=0).to_dense()
    Qm = F.T @ F
    closed = (np.eye(N) - Ge @ np.linalg.solve(np.eye(n_in) - Qm @ (np.eye(n_in) - Lm @ Ge),
                                               Qm @ Lm)) @ r_e
    assert_allclose(e_inf, closed, rtol=0, atol=1e-10)


def test_without_q_the_error_map_is_the_fir_map():
    G = lift(PLANTS["unstable pole 1.05"], N + LEAD)
    maps = QFilteredLaw(TAPS, LEAD, N).trial_maps(G)
    assert maps.error is not None and maps.incremental
    maps_q = QFilteredLaw(TAPS, LEAD, N, Q=QF).trial_maps(G)
    assert maps_q.error is None and not maps_q.incremental


def test_bad_input():
    G = lift(PLANTS["unstable pole 1.05"], N)
    with pytest.raises(DimensionError, match="N \\+ lead = 32"):
        QFilteredLaw(TAPS, LEAD, N, Q=QF).trial_maps(G)
    with pytest.raises(SystemTypeError, match="zero_phase"):
        QFilteredLaw(TAPS, LEAD, N, Q=np.eye(N + LEAD), zero_phase=True)
    with pytest.raises(DimensionError, match="whole input window"):
        QFilteredLaw(TAPS, LEAD, N, Q=np.eye(N))


def test_public_zero_phase_q_filter_is_the_operator_the_law_runs():
    """q_filter(zero_phase=True) and QFilteredLaw(..., zero_phase=True) build one operator:
    forward-backward filtering from zero state, checked against scipy.signal.lfilter run
    forward, then on the reversed signal (the map a user rebuilds from the public function
    is the certified map)."""
    from liftedilc import q_filter

    n_in = N + LEAD
    law = QFilteredLaw(TAPS, LEAD, N, Q=QF, zero_phase=True)
    Qpub = q_filter(QF, n_in, zero_phase=True)
    num, den = (np.ravel(v) for v in ct.tfdata(QF)[:2])
    X = np.random.default_rng(7).standard_normal((n_in, 3))
    ref = np.column_stack([sig.lfilter(num, den, sig.lfilter(num, den, x)[::-1])[::-1]
                           for x in X.T])
    assert_allclose(law.q_operator().to_dense(), Qpub.to_dense(), rtol=0, atol=1e-15)
    assert_allclose(Qpub.to_dense() @ X, ref, rtol=0, atol=1e-13)
    G = lift(PLANTS["stable, relative degree 1"], n_in)
    Tu = law.trial_maps(G).input.matmat(np.eye(n_in))
    Ge = G.to_dense()[LEAD:]
    rebuilt = Qpub.to_dense() @ (np.eye(n_in) - _fir_dense() @ Ge)
    assert_allclose(Tu, rebuilt, rtol=0, atol=1e-13)
    assert_allclose(np.linalg.norm(Tu, 2), np.linalg.norm(rebuilt, 2), rtol=1e-13)


def _fir_dense():
    from liftedilc.laws import FIRLaw
    return FIRLaw(TAPS, LEAD, N).to_dense()


@pytest.mark.parametrize("zero_phase", [True, False])
def test_q_given_as_q_filters_operator_is_certified_as_the_structured_map(zero_phase):
    """``QFilteredLaw(..., q_filter((2, fc), N + lead, dt=dt, zero_phase=...))`` (the
    documented operator form) is the same map as the filter given as a system, and is
    proven by the structured bound above the dense limit (it was a bare composition:
    upper = inf at N + lead = 2002). Reference: ``Q (I - L G_e)`` multiplied out in numpy
    from the law's dense pieces."""
    import scipy.signal as sig

    from liftedilc import QFilteredLaw, certify, lift, q_filter
    from liftedilc.laws._qmap import QFilteredMap

    dt, N, lead, fc = 5e-4, 2000, 2, 50.0
    P = ct.tf([1.0], [1, 0, -900.0])                  # unstable, in a PD loop
    K = ct.tf([188.15017717296786, 16525.0], [0.0007957747154594767, 1])
    cl = ct.feedback(ct.c2d(P * K, dt), 1)
    G = lift(cl, N + lead)
    Q = q_filter((2, fc), N + lead, dt=dt, zero_phase=zero_phase)
    law = QFilteredLaw([0.6], lead, N, Q)
    Tu = law.trial_maps(G).input
    assert isinstance(Tu, QFilteredMap)
    b, a = sig.butter(2, fc, fs=1 / dt)
    same = QFilteredLaw([0.6], lead, N, ct.tf(b, a, dt), zero_phase=zero_phase)
    n = N + lead
    Qd = Q.to_dense()
    Ge = law._error_rows(G).matmat(np.eye(n))
    Ld = law._fir.operator().matmat(np.eye(N))
    ref = Qd @ (np.eye(n) - Ld @ Ge)
    np.testing.assert_allclose(Tu.to_dense(), ref, atol=1e-12 * np.abs(ref).max())
    np.testing.assert_allclose(same.trial_maps(G).input.to_dense(), ref,
                               atol=1e-9 * np.abs(ref).max())
    cert = certify(Tu, store_inputs=False)
    s = float(np.linalg.norm(ref, 2))
    assert cert.upper < np.inf and cert.lower <= s * (1 + 1e-9) and s <= cert.upper
