"""The rigid rotor on two bearings: model limits, the decentralized loop, the ILC claim.

Every reference is independent of the code under test: closed forms of a rigid rotor
(Genta 2005, *Dynamics of Rotating Systems*, rigid rotors), the single bearing's own model
(``liftedilc.apps.amb``) for the decoupled modes, a centre-coordinate model built here,
a hand-built discrete loop, ``control.forced_response`` for the lifted plant, and dense
numpy for the trial maps.
"""

from __future__ import annotations

import math
from dataclasses import replace

import control as ct
import numpy as np
import pytest

from liftedilc.apps.amb import amb_linear_model
from liftedilc.apps.rotor import (
    AXES,
    ROTOR_DEFAULT,
    ROTOR_SPEED,
    RotorParameters,
    asymptotic_critical_gain,
    compare_ilc,
    critical_gain,
    every_n_gains,
    loop_symbol,
    rotor_feedback,
    rotor_force_model,
    rotor_linear_model,
    rotor_loop,
    rotor_mechanics,
    symbol_maps,
    whirl_frequencies,
)
from liftedilc.errors import ParameterError, SystemTypeError, UnstableLoopError

P = ROTOR_DEFAULT
KX, KI = P.bearing.kx, P.bearing.ki


def _match(a, b, rtol=1e-9):
    """Every value of ``a`` has a distinct partner in ``b`` (multisets equal)."""
    a, b = list(np.asarray(a, complex)), list(np.asarray(b, complex))
    assert len(a) == len(b)
    scale = max(abs(np.asarray(b)).max(), 1.0)
    for x in a:
        k = int(np.argmin([abs(x - y) for y in b]))
        assert abs(x - b[k]) <= rtol * scale, (x, b[k])
        b.pop(k)


# -- model -----------------------------------------------------------------------------
def test_standstill_symmetric_decouples_into_translation_and_tilt_bearings():
    """Omega = 0, a = b: the 12 poles are those of single bearings of mass m/2 (translation,
    x and y) and J_t / (2 a^2) (tilt, x and y): the bearing model with that mass."""
    poles = rotor_linear_model(P, 0.0).poles()
    trans = amb_linear_model(replace(P.bearing, mass=P.mass / 2)).poles()
    tilt = amb_linear_model(replace(P.bearing, mass=P.Jt / (2 * P.a**2))).poles()
    _match(poles, np.concatenate([trans, trans, tilt, tilt]), rtol=1e-9)
    assert np.sum(poles.real > 0) == 4


def test_current_driven_rotor_unstable_poles_closed_form():
    """+-sqrt(2 kx / m) (translation) and +-sqrt(2 a^2 kx / J_t) (tilt), each twice."""
    lt, lr = math.sqrt(2 * KX / P.mass), math.sqrt(2 * P.a**2 * KX / P.Jt)
    expected = [lt, -lt, lt, -lt, lr, -lr, lr, -lr]
    _match(rotor_force_model(P, 0.0).poles(), expected, rtol=1e-9)


@pytest.mark.parametrize("speed", [500.0, ROTOR_SPEED, 20000.0])
def test_gyroscopic_tilt_poles_closed_form(speed):
    """With w = phi + i psi: J_t w'' - i Omega J_p w' = k_r w, k_r = 2 a^2 kx, so
    lambda = (i Omega J_p +- sqrt(4 J_t k_r - Omega^2 J_p^2)) / (2 J_t) and conjugates;
    the translation poles do not move."""
    g, kr = speed * P.Jp, 2 * P.a**2 * KX
    root = np.sqrt(complex(4 * P.Jt * kr - g * g))
    lam = [(1j * g + root) / (2 * P.Jt), (1j * g - root) / (2 * P.Jt)]
    lt = math.sqrt(2 * KX / P.mass)
    expected = [lt, -lt, lt, -lt, *lam, *np.conj(lam)]
    _match(rotor_force_model(P, speed).poles(), expected, rtol=1e-9)


@pytest.mark.parametrize("speed", [0.0, 1000.0, ROTOR_SPEED])
def test_forward_and_backward_whirl_on_springs(speed):
    """On positive springs k: eigenfrequencies w_f, w_b of the closed form, w_f - w_b =
    Omega J_p / J_t, and the w_f mode whirls with the spin (psi = -i phi)."""
    k = 1e5
    M, G = rotor_mechanics(P, speed)
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((4, 4)), np.eye(4)], [-k * Mi, -Mi @ G]])
    lam, vec = np.linalg.eig(A)
    kr, g = 2 * P.a**2 * k, speed * P.Jp
    wf = (g + math.sqrt(g * g + 4 * P.Jt * kr)) / (2 * P.Jt)
    wb = (math.sqrt(g * g + 4 * P.Jt * kr) - g) / (2 * P.Jt)
    wt = math.sqrt(2 * k / P.mass)
    _match(lam, 1j * np.array([wt, -wt, wt, -wt, wf, -wf, wb, -wb]), rtol=1e-9)
    assert whirl_frequencies(P, speed, stiffness=k) == pytest.approx((wf, wb), rel=1e-12)
    assert wf - wb == pytest.approx(speed * P.Jp / P.Jt, rel=1e-9, abs=1e-9)
    if speed > 0:
        v = vec[:4, int(np.argmin(abs(lam - 1j * wf)))]
        phi, psi = v[0] - v[2], v[1] - v[3]        # x_A - x_B, y_A - y_B (a = b)
        assert psi / phi == pytest.approx(-1j, rel=1e-9)


def _centre_model(p: RotorParameters, speed: float) -> ct.StateSpace:
    """The voltage-driven rotor built in centre coordinates (x, phi, y, psi), here."""
    bp = p.bearing
    T = np.array([[1.0, p.a], [1.0, -p.b]])
    Tb = np.zeros((4, 4))           # (x, phi, y, psi) -> (x_A, y_A, x_B, y_B)
    Tb[np.ix_([0, 2], [0, 1])] = T
    Tb[np.ix_([1, 3], [2, 3])] = T
    M = np.diag([p.mass, p.Jt, p.mass, p.Jt])
    G = np.zeros((4, 4))
    G[1, 3], G[3, 1] = speed * p.Jp, -speed * p.Jp
    Mi = np.linalg.inv(M)
    Z, eye = np.zeros((4, 4)), np.eye(4)
    A = np.block([[Z, eye, Z],
                  [Mi @ Tb.T * bp.kx @ Tb, -Mi @ G, Mi @ Tb.T * bp.ki],
                  [Z, -bp.ke / bp.Ls * Tb, -bp.R / bp.Ls * eye]])
    B = np.vstack([Z, Z, eye / bp.Ls])
    C = np.hstack([Tb, Z, Z])
    return ct.ss(A, B, C, 0)


@pytest.mark.parametrize("speed", [0.0, ROTOR_SPEED])
def test_asymmetric_rotor_against_centre_coordinates(speed):
    p = replace(P, a=0.07, b=0.12, Jt=0.012)
    s = 1j * np.array([10.0, 300.0, 2000.0, 3e4])
    ours = np.asarray(rotor_linear_model(p, speed)(s))
    ref = np.asarray(_centre_model(p, speed)(s))
    assert np.max(abs(ours - ref)) <= 1e-9 * np.max(abs(ref))
    _match(rotor_linear_model(p, speed).poles(), _centre_model(p, speed).poles(), rtol=1e-8)


def test_parameters_are_checked():
    with pytest.raises(ParameterError, match="Jt"):
        RotorParameters(Jt=-1.0)
    with pytest.raises(ParameterError, match="Jp"):
        RotorParameters(Jp=float("nan"))
    with pytest.raises(SystemTypeError, match="bearing"):
        RotorParameters(bearing=None)
    with pytest.raises(ParameterError, match="speed"):
        rotor_linear_model(P, float("inf"))
    with pytest.raises(ParameterError, match="a = b"):
        whirl_frequencies(replace(P, a=0.2), 0.0, stiffness=1e5)
    assert set(P.provenance) >= {"mass", "Jt", "Jp", "a", "b", "bearing"}


# -- design ----------------------------------------------------------------------------
def _hand_loop(p, speed, dt=1e-5):
    """ZOH plant, the per-axis Tustin controller on each axis, u = K (rho - y): by hand."""
    plant = ct.c2d(rotor_linear_model(p, speed), dt, "zoh")
    K = rotor_feedback(p, dt=dt).discrete
    Ak = np.kron(np.eye(4), K.A)
    Bk = np.kron(np.eye(4), K.B)
    Ck = np.kron(np.eye(4), K.C)
    Dk = float(K.D[0, 0])
    Ap, Bp, Cp = plant.A, plant.B, plant.C
    A = np.block([[Ap - Dk * Bp @ Cp, Bp @ Ck], [-Bk @ Cp, Ak]])
    B = np.vstack([Dk * Bp, Bk])
    C = np.hstack([Cp, np.zeros((4, Ak.shape[0]))])
    return A, B, C


@pytest.mark.parametrize("speed", [0.0, ROTOR_SPEED])
def test_decentralized_loop_is_the_hand_built_loop_and_stable(speed):
    loop = rotor_loop(P, speed)
    A, B, C = _hand_loop(P, speed)
    _match(loop.poles, np.linalg.eigvals(A), rtol=1e-9)
    assert np.abs(np.linalg.eigvals(A)).max() < 1
    sys = loop.setpoint_to_x
    hk_ours = [sys.C @ np.linalg.matrix_power(sys.A, k) @ sys.B for k in (0, 3, 40)]
    hk_ref = [C @ np.linalg.matrix_power(A, k) @ B for k in (0, 3, 40)]
    for x, y in zip(hk_ours, hk_ref, strict=True):
        assert np.max(abs(x - y)) <= 1e-9 * np.max(abs(y))


@pytest.mark.parametrize("speed", [0.0, ROTOR_SPEED])
def test_decentralized_loop_is_control_feedback_of_the_zoh_rotor(speed):
    # The loop is built by loops.inner_loop (v = K (rho - y)); python-control's own
    # unity negative feedback of the ZOH rotor times the four controllers is the same map.
    loop = rotor_loop(P, speed)
    Kd = loop.feedback.discrete
    plant = ct.c2d(rotor_linear_model(P, speed), loop.dt, "zoh")
    ref = ct.feedback(plant * ct.append(*([Kd] * 4)), np.eye(4))
    ours = loop.setpoint_to_x
    for k in (0, 1, 5, 60, 400):
        hk = ours.C @ np.linalg.matrix_power(ours.A, k) @ ours.B
        hr = ref.C @ np.linalg.matrix_power(ref.A, k) @ ref.B
        assert np.max(abs(hk - hr)) <= 1e-11 * np.max(abs(hr)), k


def test_decentralized_loop_loses_the_forward_whirl_at_high_speed():
    with pytest.raises(UnstableLoopError, match="10000 rad/s"):
        rotor_loop(P, 10000.0)


def test_lifted_closed_loop_against_forced_response():
    N = 60
    loop = rotor_loop(P, ROTOR_SPEED)
    G = loop.lifted(N)
    assert G.blocks == (4, 4) and G.shift == 1
    rng = np.random.default_rng(3)
    r = rng.standard_normal((N + 1, 4))
    t = np.arange(N + 1) * loop.dt
    y = ct.forced_response(loop.setpoint_to_x, t, r.T).outputs     # (4, N + 1)
    lifted = G.matvec(r[:N].ravel()).reshape(N, 4)                 # y(1..N), time-major
    assert np.max(abs(lifted - y[:, 1:].T)) <= 1e-10 * np.max(abs(y))


# -- the ILC claim ---------------------------------------------------------------------
def _dense_claim(speed, N, beta, q):
    """Per-axis and coupled norms by numpy from the lifted plant's dense matrix."""
    Gd = rotor_loop(P, speed).lifted(N).to_dense()
    per_axis, L = [], np.zeros_like(Gd)
    for i in range(4):
        g = Gd[i::4, i::4]
        gamma = beta / np.linalg.svd(g, compute_uv=False)[0] ** 2
        per_axis.append(np.linalg.svd(q * (np.eye(N) - gamma * g @ g.T),
                                      compute_uv=False)[0])
        L[i::4, i::4] = gamma * g.T
    coupled = np.linalg.svd(q * (np.eye(4 * N) - Gd @ L), compute_uv=False)[0]
    gc = beta / np.linalg.svd(Gd, compute_uv=False)[0] ** 2
    central = np.linalg.svd(q * (np.eye(4 * N) - gc * Gd @ Gd.T), compute_uv=False)[0]
    return per_axis, coupled, central, Gd, L


def test_per_axis_certificates_mislead_at_speed():
    """N = 100, beta = 1.5, q = 0.99: each axis certified monotonic, the coupled map not
    (at 6000 rad/s), the centralized map monotonic; numbers re-checked by numpy."""
    N, beta, q = 100, 1.5, 0.99
    res = compare_ilc(6000.0, N=N, beta=beta, q=q)
    per_axis, coupled, central, _, _ = _dense_claim(6000.0, N, beta, q)
    assert res.misleading
    for cert, ref in zip(res.per_axis, per_axis, strict=True):
        assert cert.monotonic and cert.lower <= ref * (1 + 1e-9) and ref <= cert.upper
        assert ref <= q * (1 + 1e-12)
    assert coupled > 1.05
    assert res.coupled.verdict == "not monotonic"
    assert res.coupled.lower <= coupled * (1 + 1e-9) and coupled <= res.coupled.upper
    assert res.coupled.lower > 1
    assert res.centralized.monotonic and central <= res.centralized.upper < 1
    # At standstill the same gain is fine at this N: the coupling that misleads is the
    # gyroscopic one.
    still = compare_ilc(0.0, N=N, beta=beta, q=q)
    assert still.coupled.monotonic and not still.misleading


def test_library_arimoto_law_gives_the_same_coupled_map():
    """The MIMO ArimotoLaw of liftedilc.laws with the decentralized L: T_e = I - G L."""
    from liftedilc.laws import ArimotoLaw

    N = 40
    _, _, _, Gd, L = _dense_claim(ROTOR_SPEED, N, 1.0, 0.99)
    G = rotor_loop(P, ROTOR_SPEED).lifted(N)
    Te = ArimotoLaw(L).trial_maps(G).error
    Te = Te if isinstance(Te, np.ndarray) else Te.to_dense() if hasattr(Te, "to_dense") \
        else Te.matmat(np.eye(4 * N))
    assert np.max(abs(np.asarray(Te) - (np.eye(4 * N) - Gd @ L))) <= 1e-12


def test_critical_gain_bracket_by_numpy():
    N, q = 100, 0.99
    G = rotor_loop(P, 6000.0).lifted(N)
    lo, hi, c_lo, c_hi = critical_gain(G, q, tol=0.05)
    assert hi - lo <= 0.05 and 1.0 < lo < 1.5 and c_lo.monotonic and not c_hi.monotonic
    Gd = G.to_dense()

    def norm(beta):
        L = np.zeros_like(Gd)
        for i in range(4):
            g = Gd[i::4, i::4]
            L[i::4, i::4] = beta / np.linalg.svd(g, compute_uv=False)[0] ** 2 * g.T
        return np.linalg.svd(q * (np.eye(4 * N) - Gd @ L), compute_uv=False)[0]
    assert norm(lo) < 1 <= norm(hi)


def test_symbol_at_standstill_is_the_modal_formula():
    """Omega = 0, a = b: the coupled symbol's singular values are |q (1 - gamma conj(g)
    g_t)| and |q (1 - gamma conj(g) g_r)| with g_t = g_AA + g_AB (translation) and
    g_r = g_AA - g_AB (tilt): per axis a SISO design sees only their mean g_AA."""
    loop = rotor_loop(P, 0.0)
    w = np.linspace(0.001, np.pi, 300)
    out = symbol_maps(loop, 1.0, 0.99, w)
    H = np.moveaxis(np.asarray(ct.frequency_response(loop.setpoint_to_x, w / loop.dt).complex),
                    -1, 0) * np.exp(1j * w)[:, None, None]
    g, gab = H[:, 0, 0], H[:, 0, 2]
    gamma = 1.0 / np.max(abs(g) ** 2)
    modal = np.maximum(abs(0.99 * (1 - gamma * np.conj(g) * (g + gab))),
                       abs(0.99 * (1 - gamma * np.conj(g) * (g - gab))))
    assert np.max(abs(out["coupled"] - modal)) <= 1e-9
    assert np.max(out["per_axis"]) <= 0.99 * (1 + 1e-12)
    assert np.max(out["centralized"]) <= 0.99 * (1 + 1e-12)
    assert AXES == ("x_A", "y_A", "x_B", "y_B")


def test_asymptotic_critical_gain_from_the_modal_formula():
    """The symbol limit of the critical gain at standstill, by bisection on the modal
    formula over the same grid (docs/rotor.md quotes 1.147)."""
    loop = rotor_loop(P, 0.0)
    w = np.geomspace(1e-4, np.pi, 2048)
    H = np.moveaxis(np.asarray(ct.frequency_response(loop.setpoint_to_x, w / loop.dt).complex),
                    -1, 0) * np.exp(1j * w)[:, None, None]
    g, gab = H[:, 0, 0], H[:, 0, 2]

    def worst(beta):
        gamma = beta / np.max(abs(g) ** 2)
        return max(np.max(abs(0.99 * (1 - gamma * np.conj(g) * (g + gab)))),
                   np.max(abs(0.99 * (1 - gamma * np.conj(g) * (g - gab)))))
    lo, hi = 1e-3, 2 - 1e-3
    while hi - lo > 1e-4:
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if worst(mid) >= 1 else (mid, hi)
    assert asymptotic_critical_gain(loop, 0.99) == pytest.approx(hi, abs=2e-3)
    assert 1.1 < hi < 1.2


def test_every_n_gains_from_the_block_certificate():
    """The library's N-independent bounds enclose the symbol grid maxima from above and
    the dense finite-N norms; with those gains the centralized and per-axis maps are
    within q at two trial lengths (numpy)."""
    loop = rotor_loop(P, ROTOR_SPEED)
    G = loop.lifted(60)
    gains = every_n_gains(G, 1.9)
    _, H = loop_symbol(loop)
    grid = np.linalg.svd(H, compute_uv=False)[:, 0].max()
    assert grid <= gains.block_sup <= grid * 1.001
    for i in range(4):
        gi = abs(H[:, i, i]).max()
        assert gi <= gains.per_axis_sup[i] <= gi * 1.001
    for N in (60, 200):
        Gd = rotor_loop(P, ROTOR_SPEED).lifted(N).to_dense()
        assert np.linalg.svd(Gd, compute_uv=False)[0] <= gains.block_sup
        Tc = 0.99 * (np.eye(4 * N) - gains.centralized * Gd @ Gd.T)
        assert np.linalg.svd(Tc, compute_uv=False)[0] <= 0.99 * (1 + 1e-12)
        g = Gd[0::4, 0::4]
        Ti = 0.99 * (np.eye(N) - gains.per_axis[0] * g @ g.T)
        assert np.linalg.svd(Ti, compute_uv=False)[0] <= 0.99 * (1 + 1e-12)


def test_decentralized_trials_sample_by_sample_match_the_lifted_recursion():
    """The trial recursion e_{k+1} = (1 - q) e* + T e_k is what the loop does: each trial
    run by control.forced_response, the per-axis adjoint update applied to the measured
    errors (N = 100, 6000 rad/s, beta = 1.5: the diverging case)."""
    from liftedilc.apps.rotor import decentralized_learning, error_map, lifted_trials

    N, q, beta, trials = 100, 0.99, 1.5, 6
    loop = rotor_loop(P, 6000.0)
    G = loop.lifted(N)
    L, _ = decentralized_learning(G, beta)
    t = np.arange(N + 1) * loop.dt
    s = 10e-6 * np.sin(np.pi * t[1:] / t[-1]) ** 2
    r = np.column_stack([s, s, -s, -s])                  # r(1..N), time-major rows
    u = np.zeros((N, 4))
    norms = []
    for _ in range(trials + 1):
        rho = np.vstack([u, np.zeros((1, 4))])           # u(0..N-1); the last sample unused
        y = ct.forced_response(loop.setpoint_to_x, t, rho.T).outputs[:, 1:].T
        e = r - y
        norms.append(np.linalg.norm(e))
        u = q * (u + (L @ e.ravel()).reshape(N, 4))
    ref = lifted_trials(error_map(G, L, q), r.ravel(), q, trials)
    assert np.allclose(norms, ref, rtol=1e-8)


def test_per_axis_norm_optimal_misleads_too():
    """Norm-optimal ILC per axis is monotonic for every weight (q w (G G^T + w)^-1); on the
    coupled rotor at 6000 rad/s with w = 1e-4 ||G_ii||^2 it is not (N = 100; numpy
    closed forms as the reference, not the library's law)."""
    from liftedilc.apps.rotor import compare_norm_optimal

    N, rel, q = 100, 1e-4, 0.99
    res = compare_norm_optimal(6000.0, N=N, rel_weight=rel, q=q)
    Gd = rotor_loop(P, 6000.0).lifted(N).to_dense()
    L = np.zeros_like(Gd)
    for i in range(4):
        g = Gd[i::4, i::4]
        w = rel * np.linalg.svd(g, compute_uv=False)[0] ** 2
        Ti = q * w * np.linalg.inv(g @ g.T + w * np.eye(N))
        ref = np.linalg.svd(Ti, compute_uv=False)[0]
        assert ref <= q * (1 + 1e-12) and res.per_axis[i].monotonic
        assert res.per_axis[i].lower <= ref * (1 + 1e-9) and ref <= res.per_axis[i].upper
        L[i::4, i::4] = np.linalg.solve(g.T @ g + w * np.eye(N), g.T)
    coupled = np.linalg.svd(q * (np.eye(4 * N) - Gd @ L), compute_uv=False)[0]
    assert coupled > 1.05 and res.coupled.lower > 1 and not res.coupled.monotonic
    assert res.coupled.lower <= coupled * (1 + 1e-9) and coupled <= res.coupled.upper
    assert res.misleading and res.centralized.monotonic and res.law == "norm-optimal"


def test_analysis_refuses_bad_numbers():
    from liftedilc.apps.rotor import decentralized_learning, decentralized_norm_optimal, error_map
    from liftedilc.errors import DimensionError

    G = rotor_loop(P, 0.0).lifted(10)
    with pytest.raises(ParameterError, match="beta"):
        decentralized_learning(G, 2.0)
    with pytest.raises(ParameterError, match="q must be"):
        error_map(G, np.zeros((40, 40)), 1.5)
    with pytest.raises(DimensionError, match="square"):
        decentralized_learning(G[:, 0:2], 1.0)
    with pytest.raises(ParameterError, match="rel_weight"):
        decentralized_norm_optimal(G, -1.0)


@pytest.mark.slow
def test_q_filtered_p_type_block_certificate_against_numpy():
    """Causal Q-filtered P-type ILC, N = 600, 6000 rad/s: the per-axis SISO certificates'
    every-N bounds enclose the symbol grid maxima and the dense norms; the coupled block
    map's certificate brackets the norm that a numpy power iteration on the dense matrix
    finds, and that norm exceeds 1."""
    import scipy.linalg as sla

    from liftedilc.apps.rotor import compare_p_type

    N, kp, fc, sp = 600, 0.5, 300.0, 6000.0
    res = compare_p_type(sp, N=N, kp=kp, cutoff=fc)
    loop = rotor_loop(P, sp)
    a = math.exp(-2 * math.pi * fc * loop.dt)
    w, H = loop_symbol(loop)
    Qw = (1 - a) / (1 - a * np.exp(-1j * w))
    Gd = loop.lifted(N).to_dense()
    Qd = sla.toeplitz((1 - a) * a ** np.arange(N), np.zeros(N))
    for i, cert in enumerate(res.per_axis):
        grid = np.max(abs(Qw * (1 - kp * H[:, i, i])))
        assert grid <= cert.sup <= grid * 1.001 and cert.sup < 1 and cert.monotonic
        dense = np.linalg.svd(Qd @ (np.eye(N) - kp * Gd[i::4, i::4]), compute_uv=False)[0]
        assert cert.lower <= dense * (1 + 1e-9) and dense <= cert.upper
    grid = np.max(abs(Qw) * np.linalg.svd(np.eye(4) - kp * H, compute_uv=False)[:, 0])
    assert grid <= res.coupled.sup <= grid * 1.001
    def T(x):           # (I_4 (x) Q)(I - kp G), time-major: Q acts on each channel
        return (Qd @ (x - kp * Gd @ x).reshape(N, 4)).ravel()

    def Tt(y):
        z = (Qd.T @ y.reshape(N, 4)).ravel()
        return z - kp * Gd.T @ z

    v = np.random.default_rng(0).standard_normal(4 * N)
    for _ in range(200):
        v = Tt(T(v))
        v /= np.linalg.norm(v)
    ratio = np.linalg.norm(T(v))
    assert ratio > 1.05 and res.coupled.lower <= ratio * (1 + 1e-6) and ratio <= res.coupled.upper
    assert res.misleading
