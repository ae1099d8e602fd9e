"""Tests of liftedilc.trialmap: effective maps, trial map T and forcing, compensation."""

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from liftedilc import (
    CausalToeplitz,
    DimensionError,
    ILCScheme,
    InverseGrowthWarning,
    current_iteration_law,
    design_eso,
    lift,
    p_type,
    simulate_lifted,
    simulate_time_domain,
)
from liftedilc.apps.amb import (
    amb_compensation_gain,
    amb_eso,
    amb_feedback,
    amb_linear_model,
    amb_scheme,
)
from liftedilc.errors import InvalidChoiceError, SingularMarkovError, UnstableLoopError
from liftedilc.laws import pd_type
from liftedilc.trialmap import compensation_gain

DT = 1e-5
# Mass-spring-damper, force input, disturbance through 0.5 * B_u (matched: -0.5 is exact).
MSD = ct.ss([[0.0, 1.0], [-4.0, -0.4]], [[0.0, 0.0], [1.0, 0.5]], [[1.0, 0.0]], [[0.0, 0.0]])


def _amb_scheme(N, composite=True):
    law = current_iteration_law(ct.tf([0.2, 50.0], [1.0, 0.0]), ct.tf([0.3], [1e-4, 1.0]),
                                N, dt=DT)
    return amb_scheme(law, feedback=amb_feedback(), observer=amb_eso() if composite else None,
                      compensation=amb_compensation_gain("filtered") if composite else None,
                      name="amb-test")


def _msd_scheme(N, composite=True):
    dt = 0.01
    law = current_iteration_law(ct.tf([5.0, 2.0], [1.0, 0.0]), 0.8, N, dt=dt)
    eso = design_eso(MSD, dt=dt, poles=[0.6, 0.7, 0.8]) if composite else None
    comp = compensation_gain("custom", system=-0.5, dt=dt) if composite else None
    return ILCScheme(plant=MSD, dt=dt, N=N, law=law, observer=eso, compensation=comp,
                     ilc_input="voltage", name="msd")


def _markov(A, B, C, D, n):
    """``[D, C B, C A B, ...]`` by explicit state-space powers (``n`` terms)."""
    A, B, C = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C))
    B, C = B.reshape(-1, 1), C.reshape(1, -1)
    h = np.empty(n)
    h[0] = float(np.asarray(D, float).item())
    x = B
    for k in range(1, n):
        h[k] = float((C @ x).item())
        x = A @ x
    return h


def _lower_toeplitz(col):
    N = col.size
    i, j = np.indices((N, N))
    return np.where(i >= j, col[np.clip(i - j, 0, N - 1)], 0.0)


def _dense_reference(scheme):
    """T and F_d from dense matrices, following the derivation in the module docs.

    Every lifted block is built here from the discrete state-space model that runs in real
    time (python-control's ZOH of the plant, the observer's and filters' own matrices) by
    explicit powers ``C A^k B``: independent of ``lift`` and ``ESO.lifted``.
    """
    N = scheme.N
    pd = ct.c2d(scheme.plant, scheme.dt)                    # python-control's ZOH

    def shift1(b):                                          # u(0..N-1) -> y(1..N)
        return _lower_toeplitz(_markov(pd.A, pd.B[:, b], pd.C, 0.0, N + 1)[1:])

    def shift0(sys, b=0):                                   # feedthrough kept
        sys = ct.ss(sys)
        return _lower_toeplitz(_markov(sys.A, sys.B[:, b], sys.C, sys.D[0, b], N))
    G, Gd = shift1(0), shift1(1)
    I, Z = np.eye(N), np.eye(N, k=-1)                       # Z: one-sample delay
    if scheme.composite:
        obs = scheme.observer.system()                      # inputs [v, y], output d_hat
        Fu, Fy = shift0(obs, 0), shift0(obs, 1) @ Z         # y(n) is lifted index n - 1
        Tf = shift0(scheme.compensation.discrete)
        S = np.linalg.inv(I - Tf @ Fu)
        W = np.linalg.inv(I - G @ S @ Tf @ Fy)
        Ge, Gde = W @ G @ S, W @ Gd
    else:
        Ge, Gde = G, Gd
    if scheme.feedback is not None:
        K = shift0(scheme.feedback)
        Den = np.linalg.inv(I + Ge @ K @ Z)
        H_rho, H_w, H_d = Den @ Ge @ K, Den @ Ge, Den @ Gde
    else:
        H_rho, H_w, H_d = np.zeros((N, N)), Ge, Gde
    H = H_rho if scheme.ilc_input == "setpoint" else H_w
    P = shift0(scheme.law.P)
    Q = scheme.law.Q.to_dense()                             # the law's data, as given
    sens = np.linalg.inv(I + H @ P @ Z)
    return sens @ (I - H @ Q), -sens @ H_d, Ge, G


@pytest.mark.parametrize("make", [_amb_scheme, _msd_scheme])
@pytest.mark.parametrize("composite", [False, True])
def test_trial_map_against_dense_algebra(make, composite):
    scheme = make(120, composite)
    tm = scheme.trial_map()
    T, Fd, Ge, G = _dense_reference(scheme)
    assert isinstance(tm.T, CausalToeplitz)
    assert_allclose(tm.T.to_dense(), T, rtol=0, atol=1e-9 * np.abs(T).max())
    assert_allclose(tm.F_d.to_dense(), Fd, rtol=0, atol=1e-9 * np.abs(Fd).max())
    # The observer is exact without disturbance: the input map is unchanged.
    assert_allclose(Ge, G, rtol=0, atol=1e-9 * np.abs(G).max())


@pytest.mark.parametrize("make", [_amb_scheme, _msd_scheme])
def test_composite_changes_forcing_not_T(make):
    comp = make(150, True).trial_map()
    clas = make(150, False).trial_map()
    assert_allclose(comp.T.column, clas.T.column, rtol=0, atol=1e-9 * np.abs(clas.T.column).max())
    assert np.abs(comp.F_d.column - clas.F_d.column).max() > 1e-3 * np.abs(clas.F_d.column).max()


@pytest.mark.parametrize("composite", [False, True])
def test_lifted_recursion_matches_time_domain_msd(composite):
    scheme = _msd_scheme(200, composite)
    r = np.sin(np.linspace(0, 3, 201)) + 0.2           # r(0) != 0: exercises the constant c

    def dist(k, t):
        return 0.1 * k + 0.05 * np.sin(2 * t + k)
    a = simulate_lifted(scheme, r, dist, 8)
    b = simulate_time_domain(scheme, r, dist, 8)
    assert_allclose(a.errors, b.errors, rtol=0, atol=1e-9 * np.abs(b.errors).max())


def test_exact_compensation_warns_and_explodes():
    comp = amb_compensation_gain("exact")
    plant = amb_linear_model()

    def maps(N):
        return (lift(plant, N, dt=DT, input_indices=0),
                lift(plant, N, dt=DT, input_indices=1, shift=1))
    with pytest.warns(InverseGrowthWarning, match="improper"):
        op = comp.operator(40, *maps(40))
    assert np.abs(op.column).max() > 1e6 * abs(op.t0)   # 3.73^k growth
    with pytest.warns(InverseGrowthWarning), pytest.raises(SingularMarkovError, match="explodes"):
        comp.operator(1000, *maps(1000))


def test_filtered_compensation_is_the_documented_filter():
    from liftedilc.apps.amb import AMB_DEFAULT as p
    c = amb_compensation_gain("filtered", tau=1e-4)
    s = 1j * 300.0
    want = -(p.R + p.Ls * s / (1e-4 * s + 1)) / p.ki
    assert_allclose(complex(c.system(s)), want, rtol=1e-12)
    assert_allclose(float(amb_compensation_gain("static").discrete.D[0, 0]), -p.R / p.ki)


def test_published_gains_are_unstable_and_learn_nothing():
    N = 1000
    law = current_iteration_law(ct.tf([1.5, 2.5], [1, 0]), ct.tf([0.5, 1], [1, 0]), N, dt=DT)
    scheme = amb_scheme(law, ilc_input="voltage")
    with pytest.raises(UnstableLoopError, match="201.6"):
        scheme.trial_map()
    tm = scheme.trial_map(check=False)
    h1, q0 = tm.maps.G.t0, law.Q.column[0]
    # 1 - t0 loses digits to cancellation (t0 = 1 - 3e-13): ~eps / 3e-13 relative.
    assert_allclose(1 - tm.T.t0, h1 * q0, rtol=1e-3)
    assert 0 < 1 - tm.T.spectral_radius() < 1e-12


def test_scheme_validation():
    law = current_iteration_law(None, 0.5, 10, dt=DT)
    with pytest.raises(InvalidChoiceError):
        amb_scheme(law, ilc_input="reference")
    with pytest.raises(InvalidChoiceError, match="needs an inner feedback"):
        amb_scheme(law).trial_map(check=False)
    with pytest.raises(DimensionError, match="N=10"):
        ILCScheme(plant=MSD, dt=0.01, N=11, law=law)


def test_zero_phase_q_gives_lazy_T_matching_dense_and_time_domain():
    from liftedilc import CurrentIterationLaw, q_filter
    from liftedilc.operators import to_dense
    N, dt = 150, 0.01
    Q = q_filter((2, 5.0), N, dt=dt, zero_phase=True)
    law = CurrentIterationLaw(P=current_iteration_law(ct.tf([5.0, 2.0], [1.0, 0.0]), 0, N,
                                                      dt=dt).P, Q=Q)
    scheme = ILCScheme(plant=MSD, dt=dt, N=N, law=law, ilc_input="voltage")
    tm = scheme.trial_map()
    pd = ct.c2d(MSD, dt)
    G = _lower_toeplitz(_markov(pd.A, pd.B[:, 0], pd.C, 0.0, N + 1)[1:])
    P = _lower_toeplitz(_markov(law.P.A, law.P.B, law.P.C, law.P.D, N))
    Z = np.eye(N, k=-1)
    ref = np.linalg.solve(np.eye(N) + G @ P @ Z, np.eye(N) - G @ Q.to_dense())
    assert_allclose(to_dense(tm.T), ref, rtol=0, atol=1e-10 * np.abs(ref).max())
    r = np.cos(np.linspace(0, 2, N + 1))
    a = simulate_lifted(tm, r, None, 5)
    b = simulate_time_domain(scheme, r, None, 5)
    assert_allclose(a.errors, b.errors, rtol=0, atol=1e-9 * np.abs(b.errors).max())


def test_scheme_accepts_feedback_designs_and_continuous_controllers():
    N = 50
    law = current_iteration_law(None, 0.5, N, dt=DT)
    fb = amb_feedback()
    a = amb_scheme(law, feedback=fb)
    b = amb_scheme(law, feedback=fb.controller)          # continuous: Tustin at dt
    assert a.feedback is fb.discrete
    assert_allclose(lift(b.feedback, N, shift=0).column, lift(a.feedback, N, shift=0).column,
                    rtol=1e-9)
    with pytest.raises(TypeError, match="feedback must be"):
        amb_scheme(law, feedback="pid")


# -- any learning law, plain SISO plants ------------------------------------------------
SISO = ct.tf([2.0, 1.0], [1.0, 1.2, 4.0])       # one input: no disturbance channel


def _siso_trials(law, r, trials, dt, feedback=None):
    """Trials of a plain SISO plant by python-control's forced_response (independent).

    Without feedback the ILC signal is the plant input; with a discrete ``feedback`` it
    corrects the setpoint of the loop ``feedback(P K)``: ``y = T_cl (r_in + u_ilc)``.
    """
    N = law.N
    Pd = ct.c2d(ct.ss(SISO), dt)
    sys = Pd if feedback is None else ct.feedback(Pd * feedback)
    t = dt * np.arange(N + 1)
    ff = np.zeros(N)
    E = []
    for _ in range(trials + 1):
        drive = np.concatenate([ff, [0.0]]) + (0.0 if feedback is None else r)
        y = np.ravel(ct.forced_response(sys, timepts=t, inputs=drive).outputs)
        e = r[1:] - y[1:]
        E.append(e)
        ff = law.update(ff, e)
    return np.array(E)


@pytest.mark.parametrize("make_law", ["arimoto", "norm-optimal", "fir-truncated"])
def test_scheme_takes_any_law_on_a_plain_siso_plant(make_law):
    from liftedilc.laws import ArimotoLaw, FIRLaw, NormOptimalLaw
    N, dt = 80, 0.02
    G = lift(SISO, N, dt=dt)
    law = {"arimoto": lambda: ArimotoLaw(pd_type(0.6, 0.005, N, dt=dt, lead=1)),
           "norm-optimal": lambda: NormOptimalLaw(G, we=1.0, wdu=1e-2),
           "fir-truncated": lambda: FIRLaw([0.3, 0.8, -0.1], 1, N, window="truncated")}[
        make_law]()
    scheme = ILCScheme(plant=SISO, dt=dt, N=N, law=law, ilc_input="voltage")
    tm = scheme.trial_map()
    assert not np.any(tm.F_d.column)                # no disturbance channel
    r = np.concatenate([[0.0], np.sin(np.linspace(0.1, 3.0, N))])
    ref = _siso_trials(law, r, 6, dt)
    scale = np.abs(ref).max()
    assert_allclose(simulate_lifted(scheme, r, None, 6).errors, ref, rtol=0, atol=1e-9 * scale)
    assert_allclose(simulate_time_domain(scheme, r, None, 6).errors, ref, rtol=0,
                    atol=1e-9 * scale)


def test_scheme_with_inner_feedback_on_a_plain_siso_plant():
    from liftedilc.laws import ArimotoLaw
    N, dt = 80, 0.02
    K = ct.c2d(ct.ss(ct.tf([2.0, 3.0], [1.0, 0.0])), dt, "tustin")
    law = ArimotoLaw(p_type(0.5, N))
    scheme = ILCScheme(plant=SISO, dt=dt, N=N, law=law, feedback=K, ilc_input="setpoint")
    r = np.concatenate([[0.0], 1.0 - np.cos(np.linspace(0.1, 3.0, N))])
    ref = _siso_trials(law, r, 6, dt, feedback=K)
    assert_allclose(simulate_lifted(scheme, r, None, 6).errors, ref, rtol=0,
                    atol=1e-9 * np.abs(ref).max())
    with pytest.raises(DimensionError, match="no disturbance input"):
        simulate_lifted(scheme, r, lambda k, t: 0 * t, 2)


def test_scheme_refuses_laws_it_cannot_iterate():
    from liftedilc.laws import FIRLaw, NormOptimalLaw
    N, dt = 30, 0.02
    G = lift(SISO, N, dt=dt)
    with pytest.raises(DimensionError, match="input window has 32 samples"):
        ILCScheme(plant=SISO, dt=dt, N=N, law=FIRLaw([0.2, 0.3, 1.0], 2, N),
                  ilc_input="voltage")
    with pytest.raises(TypeError, match="for_plant"):
        ILCScheme(plant=SISO, dt=dt, N=N, law=NormOptimalLaw(we=1.0, wdu=1e-2), ilc_input="voltage")
    weighted = NormOptimalLaw(G, we=1.0, wdu=1e-2, wu=1e-3)
    with pytest.raises(InvalidChoiceError, match="not incremental"):
        ILCScheme(plant=SISO, dt=dt, N=N, law=weighted, ilc_input="voltage").trial_map()
    with pytest.raises(TypeError, match="learning law"):
        ILCScheme(plant=SISO, dt=dt, N=N, law=p_type(0.5, N), ilc_input="voltage")
