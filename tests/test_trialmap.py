"""Tests of liftedilc.trialmap: effective maps, trial map T and forcing, compensation."""

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from liftedilc import (
    CausalToeplitz,
    DimensionError,
    ILCScheme,
    InvalidChoiceError,
    InverseGrowthWarning,
    SingularMarkovError,
    UnstableLoopError,
    compensation_gain,
    current_iteration_law,
    delay_operator,
    design_eso,
    lift,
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

DT = 1e-5
# Mass-spring-damper, force input, disturbance through 0.5 * B_u (matched: -0.5 is exact).
MSD = ct.ss([[0.0, 1.0], [-4.0, -0.4]], [[0.0, 0.0], [1.0, 0.5]], [[1.0, 0.0]], [[0.0, 0.0]])


def _amb_scheme(N, composite=True):
    law = current_iteration_law(ct.tf([0.2, 50.0], [1.0, 0.0]), ct.tf([0.3], [1e-4, 1.0]),
                                N, DT)
    return amb_scheme(law, feedback=amb_feedback(), observer=amb_eso() if composite else None,
                      compensation=amb_compensation_gain("filtered") if composite else None,
                      name="amb-test")


def _msd_scheme(N, composite=True):
    dt = 0.01
    law = current_iteration_law(ct.tf([5.0, 2.0], [1.0, 0.0]), 0.8, N, dt)
    eso = design_eso(MSD, dt, [0.6, 0.7, 0.8]) if composite else None
    comp = compensation_gain("custom", system=-0.5, dt=dt) if composite else None
    return ILCScheme(plant=MSD, dt=dt, N=N, law=law, observer=eso, compensation=comp,
                     ilc_input="voltage", name="msd")


def _dense_reference(scheme):
    """T and F_d from dense matrices, following the derivation in the module docs."""
    N = scheme.N
    pd = ct.c2d(scheme.plant, scheme.dt)
    G = lift(pd, N, input=0, shift=1).to_dense()
    Gd = lift(pd, N, input=1, shift=1).to_dense()
    I, Z = np.eye(N), delay_operator(N).to_dense()
    if scheme.composite:
        Fu, Fy = (op.to_dense() for op in scheme.observer.lifted(N))
        Tf = scheme.compensation.operator(N).to_dense()
        S = np.linalg.inv(I - Tf @ Fu)
        W = np.linalg.inv(I - G @ S @ Tf @ Fy)
        Ge, Gde = W @ G @ S, W @ Gd
    else:
        Ge, Gde = G, Gd
    if scheme.feedback is not None:
        K = lift(scheme.feedback, N, shift=0).to_dense()
        Den = np.linalg.inv(I + Ge @ K @ Z)
        H_rho, H_w, H_d = Den @ Ge @ K, Den @ Ge, Den @ Gde
    else:
        H_rho, H_w, H_d = np.zeros((N, N)), Ge, Gde
    H = H_rho if scheme.ilc_input == "setpoint" else H_w
    P = scheme.law.P_operator().to_dense()
    Q = scheme.law.Q.to_dense()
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
        return (lift(plant, N, dt=DT, input=0), lift(plant, N, dt=DT, input=1, shift=1))
    with pytest.warns(InverseGrowthWarning, match="improper"):
        op = comp.operator(40, *maps(40))
    assert np.abs(op.column).max() > 1e6 * abs(op.t0)   # 3.73^k growth
    with pytest.warns(InverseGrowthWarning), pytest.raises(SingularMarkovError, match="explodes"):
        comp.operator(1000, *maps(1000))


def test_filtered_compensation_is_the_spec_filter():
    from liftedilc.apps.amb import AMB_DEFAULT as p
    c = amb_compensation_gain("filtered", tau=1e-4)
    s = 1j * 300.0
    want = -(p.R + p.Ls * s / (1e-4 * s + 1)) / p.ki
    assert_allclose(complex(c.system(s)), want, rtol=1e-12)
    assert_allclose(float(amb_compensation_gain("static").discrete.D[0, 0]), -p.R / p.ki)


def test_published_gains_are_unstable_and_learn_nothing():
    N = 1000
    law = current_iteration_law(ct.tf([1.5, 2.5], [1, 0]), ct.tf([0.5, 1], [1, 0]), N, DT)
    scheme = amb_scheme(law, ilc_input="voltage")
    with pytest.raises(UnstableLoopError, match="201.6"):
        scheme.trial_map()
    tm = scheme.trial_map(check=False)
    h1, q0 = tm.maps.G.t0, law.Q.column[0]
    # 1 - t0 loses digits to cancellation (t0 = 1 - 3e-13): ~eps / 3e-13 relative.
    assert_allclose(1 - tm.T.t0, h1 * q0, rtol=1e-3)
    assert 0 < 1 - tm.T.spectral_radius() < 1e-12


def test_scheme_validation():
    law = current_iteration_law(None, 0.5, 10, DT)
    with pytest.raises(InvalidChoiceError):
        amb_scheme(law, ilc_input="reference")
    with pytest.raises(DimensionError, match="needs an inner feedback"):
        amb_scheme(law).trial_map(check=False)
    with pytest.raises(DimensionError, match="N=10"):
        ILCScheme(plant=MSD, dt=0.01, N=11, law=law)


def test_zero_phase_q_gives_lazy_T_matching_dense_and_time_domain():
    from liftedilc import CurrentIterationLaw, q_filter, to_dense
    N, dt = 150, 0.01
    Q = q_filter((2, 5.0), N, dt, zero_phase=True)
    law = CurrentIterationLaw(P=current_iteration_law(ct.tf([5.0, 2.0], [1.0, 0.0]), 0, N,
                                                      dt).P, Q=Q)
    scheme = ILCScheme(plant=MSD, dt=dt, N=N, law=law, ilc_input="voltage")
    tm = scheme.trial_map()
    pd = ct.c2d(MSD, dt)
    G = lift(pd, N, input=0, shift=1).to_dense()
    P = law.P_operator().to_dense()
    Z = delay_operator(N).to_dense()
    ref = np.linalg.solve(np.eye(N) + G @ P @ Z, np.eye(N) - G @ Q.to_dense())
    assert_allclose(to_dense(tm.T), ref, rtol=0, atol=1e-10 * np.abs(ref).max())
    r = np.cos(np.linspace(0, 2, N + 1))
    a = simulate_lifted(tm, r, None, 5)
    b = simulate_time_domain(scheme, r, None, 5)
    assert_allclose(a.errors, b.errors, rtol=0, atol=1e-9 * np.abs(b.errors).max())


def test_scheme_accepts_feedback_designs_and_continuous_controllers():
    N = 50
    law = current_iteration_law(None, 0.5, N, DT)
    fb = amb_feedback()
    a = amb_scheme(law, feedback=fb)
    b = amb_scheme(law, feedback=fb.controller)          # continuous: Tustin at dt
    assert a.feedback is fb.discrete
    assert_allclose(lift(b.feedback, N, shift=0).column, lift(a.feedback, N, shift=0).column,
                    rtol=1e-9)
    with pytest.raises(TypeError, match="feedback must be"):
        amb_scheme(law, feedback="pid")
