"""The bearing's robust Q-filtered ILC (liftedilc.apps.amb.robust), checked independently.

References: the perturbed loops rebuilt with python-control's own interconnection
(``feedback`` of the ZOH plant, the amplifier pole and the delay in series with the
controller); the closed-loop weight against a dense python-control evaluation and against
an actual perturbation in its class; the noise rms against a noisy run sample by sample;
the tracking acceptance on the nonlinear bearing (RK4 of the force law). The design is a
reduced one (three extreme loops, one cutoff) so that the module stays fast.
"""

import control as ct
import numpy as np
import pytest
import scipy.signal as sig

from liftedilc.apps.amb import AMB_DEFAULT, amb_feedback, amb_linear_model
from liftedilc.apps.amb import robust as ar
from liftedilc.loops import inner_loop

DT, N = 1e-5, 1000
W = np.linspace(1e-4, np.pi, 40001)
Z = np.exp(1j * W)


def _fr(sys, w=W):
    return np.asarray(ct.frequency_response(sys, w / DT).complex).ravel()


@pytest.fixture(scope="module")
def reduced():
    loops = [ar.bearing_loop(0.7, 0.8, ar.AMPLIFIER_HZ, 1),
             ar.bearing_loop(1.8, 0.8, ar.AMPLIFIER_HZ, 1),
             ar.bearing_loop(1.8, 1.25, ar.AMPLIFIER_HZ, 1)]
    design, unc, loops = ar.design_robust_bearing(loops=loops, q_cutoffs_hz=(1400.0,),
                                                  window_members=1)
    return design, unc, loops


def test_perturbed_loop_matches_an_independent_interconnection():
    lp = ar.bearing_loop(0.7, 1.25, 5000.0, 1)
    params = AMB_DEFAULT.__class__(**{**AMB_DEFAULT.to_dict(), "mass": 0.7 * AMB_DEFAULT.mass,
                                      "resistance": 1.25 * AMB_DEFAULT.resistance})
    wa = 2 * np.pi * 5000.0
    # State space throughout (a transfer function of this loop at Ts = 1e-5 loses digits).
    P = amb_linear_model(params)[0, 0] * ct.ss([[-wa]], [[wa]], [[1.0]], [[0.0]])
    Pd = ct.c2d(P, DT, "zoh") * ct.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]], DT)
    T = ct.feedback(Pd * amb_feedback().discrete, 1)
    w = np.geomspace(1e-4, 3.0, 50)
    np.testing.assert_allclose(_fr(lp.setpoint_to_x, w), _fr(T, w), rtol=1e-6)


def test_closed_loop_weight_bounds_dense_evaluation_and_a_perturbation_in_its_class():
    nominal = ar.bearing_loop()
    weight = ar.closed_loop_weight([nominal], grid=2**13)
    env = weight.envelope(W, W)
    wol = ar.lag_weight(W, ar.UNMODELLED_LAG_HZ, dt=DT)
    T = _fr(nominal.setpoint_to_x)
    dense = np.abs(1 - T) * wol / (1 - np.abs(T) * wol)
    assert np.all(env >= dense)
    # Delta = 0.45 (1 - z^-1): |Delta| = 0.9 |sin(w/2)| <= w (the class of the disk).
    delta = 0.45 * (1 - 1 / Z)
    assert np.all(np.abs(delta) <= wol + 1e-15)
    Pd = ct.c2d(amb_linear_model(), DT, "zoh")
    Dz = ct.append(ct.ss(ct.tf([1.45, -0.45], [1, 0], DT)), ct.ss([], [], [], [[1.0]], DT))
    Tp = _fr(inner_loop(Pd * Dz, amb_feedback().discrete, dt=DT).system[0, 0])
    assert np.all(np.abs(Tp / T - 1) <= env + 1e-12)


@pytest.mark.slow
def test_design_is_proven_and_dense_python_control_evaluation_agrees(reduced):
    design, unc, loops = reduced
    assert design.check.holds and design.check.upper < 1
    # The acceptance's finite-window certificates at N = 1000: nominal first, all monotonic.
    assert design.window_N == N and design.window[0][0] == "nominal, delay 0"
    assert all(c.verdict == "monotonic" and c.upper < 1 for _, c in design.window)
    num, den = (np.ravel(v) for v in ct.tfdata(design.Q_forward)[:2])
    q = np.abs(sig.freqz(num, den, worN=W)[1]) ** 2
    Lz = sum(t * Z ** (-(j - design.lead)) for j, t in enumerate(design.taps))
    Wt = unc[-1].envelope(W, W)
    worst = 0.0
    for lp in [ar.bearing_loop(), *loops]:
        g = Z * _fr(lp.setpoint_to_x)                   # lifted shift 1
        for d in (0, 1):
            gd = g * Z ** (-d)
            worst = max(worst, float(np.max(q * (np.abs(1 - gd * Lz) + np.abs(gd * Lz) * Wt))))
    assert worst <= design.check.upper
    assert design.check.upper - worst < 0.02


@pytest.mark.slow
def test_finite_window_certificates_match_an_independent_dense_map(reduced):
    """T_u = Q (I - L G_e) built from lfilter, convolution and dlsim columns (N = 200).

    At finite N the window's edges matter: the certificate is of this matrix, not of the
    symbol (docs/theory/robust-ilc.md records the N = 1000 values).
    """
    design = reduced[0]
    n, lead = 200, design.lead
    nu = n + lead
    (label, cert), (_, cert_d) = ar.certify_members(design, [ar.bearing_loop()], N=n)
    num, den = (np.ravel(v) for v in ct.tfdata(design.Q_forward)[:2])
    sysd = ar.bearing_loop().setpoint_to_x
    G = np.empty((nu, nu))
    for j in range(nu):
        x = np.zeros(nu + 1)
        x[j] = 1.0
        G[:, j] = np.ravel(ct.forced_response(sysd, U=x).outputs)[1:]
    Ge = G[lead:]
    Lm = np.column_stack([np.convolve(design.taps, c)[:nu] for c in np.eye(n)])

    def q_of(M):
        return np.column_stack([sig.lfilter(num, den, sig.lfilter(num, den, c)[::-1])[::-1]
                                for c in M.T])
    for c, Z1 in ((cert, np.eye(nu)), (cert_d, np.eye(nu, k=-1))):   # ILC delay 0, 1
        ref = np.linalg.norm(q_of(np.eye(nu) - Lm @ Ge @ Z1), 2)
        assert c.lower <= ref * (1 + 1e-9) and ref <= c.upper * (1 + 1e-9), (c, ref)
        assert (c.verdict == "monotonic") == (ref < 1)


@pytest.fixture(scope="module")
def noise(reduced):
    return ar.noise_validation(reduced[0], N=N, trials=50, skip=10)


@pytest.mark.slow
def test_stationary_noise_lifted_matches_a_noisy_simulation(noise):
    lifted, sim, freq = noise["lifted"], noise["simulated"], noise["frequency"]
    assert lifted["voltage"] <= ar.AMB_NOISE_RMS_LIMIT
    assert abs(sim["voltage"] / lifted["voltage"] - 1) < 0.1
    assert abs(sim["input"] / lifted["input"] - 1) < 0.1
    assert abs(freq["voltage"] / lifted["voltage"] - 1) < 0.1


@pytest.mark.slow
def test_nonlinear_tracking_with_noise(reduced, noise):
    design = reduced[0]
    tv = ar.tracking_validation(design, N=N, trials=30,
                                noise_floor=noise["lifted"]["error"])
    assert tv["improvement"] >= 10 or tv["final_error_rms"] <= 2 * tv["noise_floor_rms"]
    # Every trial stays within the (assumed) voltage limit, the learning transient too
    # (the 40-lead design of the previous version reached 175 V in trial 1). The
    # voltages are the ones applied in the sample-by-sample run.
    run = tv["runs"]["nonlinear"]
    assert np.max(np.abs(run.voltage)) <= ar.AMB_VOLTAGE_LIMIT
    assert tv["peak_voltage"] == np.max(np.abs(run.voltage))
    # The linear, noise-free run approaches the lifted fixed point.
    assert tv["e_inf_rms_linear_simulation"] == pytest.approx(tv["e_inf_rms_fixed_point"],
                                                              rel=0.2)
    # Trial 0 is the loop without ILC: its error is the lifted feedback-only error (the
    # nonlinear force law and the noise change it by well under a percent).
    assert tv["feedback_error_rms"] == pytest.approx(tv["feedback_error_rms_lifted"], rel=0.02)


def test_voltage_limit_projection_holds_in_the_sample_by_sample_run():
    """A law that overshoots (P-type, Q at 1 kHz) kept at 60 V by the projected update."""
    from liftedilc.apps.amb import paper_harmonic_reference

    b, a = sig.butter(2, 1000.0, fs=1 / DT)

    class Duck:
        taps, lead, Q_forward = np.array([0.0, 0.0, 0.5]), 2, ct.tf(b, a, DT)

    n, K, limit = 200, 4, 60.0
    r = paper_harmonic_reference(n, dt=DT, amplitude=1e-5)
    free = ar.simulate_bearing(Duck(), r, K)
    held = ar.simulate_bearing(Duck(), r, K, voltage_limit=limit)
    peaks = np.max(np.abs(free.voltage), axis=1)
    assert peaks[0] < limit < peaks[1]                       # trial 0 is feedback only
    assert held.projected == tuple(range(1, K + 1))
    # The voltages applied in the run (controller and plant stepped sample by sample).
    assert np.max(np.abs(held.voltage)) <= limit * (1 + 1e-6)
    assert free.projected == ()


def test_dense_law_matrices_are_the_laws_own_update():
    """noise_figures' dense Q and L (_dense_law) against the law's update applied to unit
    vectors and its trial map applied to unit vectors (filter passes, no matrices)."""
    from liftedilc.laws.q_filtered import QFilteredLaw
    from liftedilc.operators import to_dense
    from liftedilc.synthesis.robust_design import zero_phase_butterworth

    n, lead = 40, 3
    Qf, _ = zero_phase_butterworth(2, 2000.0, dt=1e-5)
    taps = np.random.default_rng(3).standard_normal(7)
    law = QFilteredLaw(taps, lead, n, Q=Qf, zero_phase=True)
    maps = ar.bearing_maps(ar.bearing_loop(), n, lead)
    Qd, Ld = ar._dense_law(law, n)
    QL = np.column_stack([law.update(np.zeros(n + lead), e) for e in np.eye(n)])
    assert np.allclose(Qd @ Ld, QL, rtol=0, atol=1e-13 * np.max(np.abs(QL)))
    Tu = to_dense(law.trial_maps(maps.G).input)
    assert np.allclose(Qd - Qd @ (Ld @ maps.Ge), Tu, rtol=0, atol=1e-13 * np.max(np.abs(Tu)))
    assert ar._dense_law(object(), n) is None


def test_dense_fixed_point_is_the_laws_fixed_point():
    """tracking_validation's dense fixed point (_fixed_point) against the law's own
    (QFilteredLaw.fixed_point: its operator applied column by column)."""
    from liftedilc.laws.q_filtered import QFilteredLaw
    from liftedilc.synthesis.robust_design import zero_phase_butterworth

    n, lead = 60, 4
    Qf, _ = zero_phase_butterworth(2, 1500.0, dt=1e-5)
    law = QFilteredLaw(0.2 * np.ones(6), lead, n, Q=Qf, zero_phase=True)
    maps = ar.bearing_maps(ar.bearing_loop(), n, lead)
    r_e = ar.feedback_error(maps, 1e-5 * np.sin(np.linspace(0.0, 6.0, n + 1)))
    u0, e0 = law.fixed_point(maps.G, r_e)
    u1, e1 = ar._fixed_point(law, maps, r_e)
    assert np.allclose(u1, u0, rtol=0, atol=1e-10 * np.max(np.abs(u0)))
    assert np.allclose(e1, e0, rtol=0, atol=1e-10 * np.max(np.abs(r_e)))
