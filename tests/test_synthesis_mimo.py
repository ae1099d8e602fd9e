"""MIMO FIR learning-filter synthesis, checked against independent numpy computations.

References: the plant's frequency response and lifted matrix are built here from
``(A, B, C, D)`` with numpy (not the library's responses or lifting), the learning filter's
block matrix from its taps by explicit loops, the norm by a dense SVD.
"""

import ast
import warnings

import control as ct
import numpy as np
import pytest

from liftedilc.errors import (
    DesignCheckError,
    DimensionError,
    InaccurateSolutionWarning,
    UnstableLoopError,
)
from liftedilc.synthesis.mimo import synthesize_mimo_filter

DT = 0.1


def _coupled(k: float = 1.0) -> ct.StateSpace:
    """Two coupled lightly damped masses, both positions measured (2 x 2, ZOH)."""
    A = np.array([[0.0, 1.0, 0.0, 0.0], [-4.0 * k, -0.8, 1.0, 0.0],
                  [0.0, 0.0, 0.0, 1.0], [1.0, 0.0, -9.0, -1.2]])
    B = np.array([[0.0, 0.0], [1.0, 0.3], [0.0, 0.0], [0.2, 1.0]])
    C = np.array([[1.0, 0.0, 0.2, 0.0], [0.1, 0.0, 1.0, 0.0]])
    return ct.c2d(ct.ss(A, B, C, np.zeros((2, 2))), DT)


def _response(sysd, omega, shift=1):
    """``z^shift G(z)`` on the unit circle, by numpy solves (shape (K, p, m))."""
    A, B, C, D = (np.asarray(M, float) for M in (sysd.A, sysd.B, sysd.C, sysd.D))
    z = np.exp(1j * omega)
    X = np.linalg.solve(z[:, None, None] * np.eye(A.shape[0]) - A, B.astype(complex))
    return (z ** shift)[:, None, None] * (C @ X + D)


def _taps_response(taps, lead, omega):
    k = np.arange(taps.shape[0]) - lead
    return np.einsum("wj,jab->wab", np.exp(-1j * np.outer(omega, k)), taps)


def _dense_T(sysd, taps, lead, N):
    """``I - G_e L`` on the pre-actuated window from numpy Markov parameters and loops."""
    A, B, C = (np.asarray(M, float) for M in (sysd.A, sysd.B, sysd.C))
    p, m = C.shape[0], B.shape[1]
    n = N + lead
    h, Ak = [], np.eye(A.shape[0])
    for _ in range(n):
        h.append(C @ Ak @ B)            # h_{1+k}: shift 1
        Ak = Ak @ A
    G = np.zeros((n * p, n * m))
    for i in range(n):
        for j in range(i + 1):
            G[i * p:(i + 1) * p, j * m:(j + 1) * m] = h[i - j]
    L = np.zeros((n * m, N * p))
    for t in range(n):
        for i in range(N):
            if 0 <= t - i < taps.shape[0]:
                L[t * m:(t + 1) * m, i * p:(i + 1) * p] = taps[t - i]
    return np.eye(N * p) - G[lead * p:] @ L


@pytest.fixture(scope="module")
def design():
    return synthesize_mimo_filter(_coupled(), causal_taps=8, lead=2, N=60, grid=64,
                                  gain_bound=60.0)


def test_design_bound_holds_on_a_fine_grid(design):
    omega = np.linspace(0, np.pi, 2 ** 14)
    M = np.eye(2) - _response(_coupled(), omega) @ _taps_response(design.taps, design.lead,
                                                                   omega)
    sup = np.linalg.svd(M, compute_uv=False)[:, 0].max()
    assert design.objective < 1
    assert sup <= design.sup_bound                    # the rigorous bound, no tolerance
    assert design.sup_bound <= design.objective * (1 + 1e-3)   # and a tight one
    assert sup <= design.objective * (1 + 1e-3)   # 2^14 points against the 16x check grid
    assert sup >= design.objective * (1 - 1e-3)       # the reported number is the sup
    gain = np.linalg.svd(_taps_response(design.taps, design.lead, omega),
                         compute_uv=False)[:, 0].max()
    assert gain <= 60.0 * (1 + 1e-4)
    # Clarabel 0.11 stops this SOCP at 'optimal_inaccurate' (a recorded warning, not an
    # error); the rigorous bound above is what makes the design trustworthy either way.
    assert design.solver.status in ("optimal", "optimal_inaccurate")
    assert design.taps.shape == (10, 2, 2) and design.channels == (2, 2)


def test_certificate_matches_the_dense_lifted_norm(design):
    T = _dense_T(_coupled(), design.taps, design.lead, design.N)
    s = np.linalg.norm(T, 2)
    cert = design.certificates[0]
    assert cert.verdict == "monotonic"
    assert float(cert.lower) <= s <= float(cert.upper)
    assert float(cert.upper) - s <= 1e-9 * s
    # An exact block Toeplitz section: bounded by the symbol's sup for every N.
    assert s <= design.objective * (1 + 1e-9)
    # The law of the design runs the same map.
    from liftedilc import lift

    Te = design.law().trial_maps(lift(_coupled(), design.N + design.lead)).error
    assert np.allclose(Te.matmat(np.eye(2 * design.N)), T, atol=1e-10)


def test_robust_design_over_two_plants_with_a_weight():
    plants = [_coupled(1.0), _coupled(1.3)]
    Q = ct.ss(np.diag([0.3, 0.3]), np.eye(2), 0.7 * np.eye(2), np.zeros((2, 2)), DT)
    d = synthesize_mimo_filter(plants, causal_taps=6, lead=2, N=40, grid=48, Q=Q)
    assert d.per_plant.shape == (2,) and len(d.certificates) == 2
    omega = np.linspace(0, np.pi, 2 ** 12)
    Qw = _response(Q, omega, shift=0)
    Lw = _taps_response(d.taps, d.lead, omega)
    N, n = d.N, 2
    A, B, C, D = (np.asarray(M, float) for M in (Q.A, Q.B, Q.C, Q.D))
    q = [D] + [C @ np.linalg.matrix_power(A, k) @ B for k in range(N)]
    Qn = np.zeros((N * n, N * n))       # Q_N from the numpy pulse responses of Q (shift 0)
    for i in range(N):
        for j in range(i + 1):
            Qn[i * n:(i + 1) * n, j * n:(j + 1) * n] = q[i - j]
    for k, (P, c) in enumerate(zip(plants, d.certificates, strict=True)):
        sup = np.linalg.svd(Qw @ (np.eye(2) - _response(P, omega) @ Lw),
                            compute_uv=False)[:, 0].max()
        assert sup <= d.objective * (1 + 1e-3)        # a 2^12 grid against 16 x 48 points
        assert sup <= d.per_plant_sup[k] <= d.per_plant[k] * (1 + 1e-3)   # rigorous, tight
        s = np.linalg.norm(Qn @ _dense_T(P, d.taps, d.lead, N), 2)
        assert float(c.lower) <= s <= float(c.upper) <= s * (1 + 1e-9)


def test_causal_design_gets_the_block_certificate_with_the_every_n_bound():
    Q = ct.ss(np.diag([0.4, 0.2]), np.eye(2), np.diag([0.6, 0.8]), np.zeros((2, 2)), DT)
    d = synthesize_mimo_filter(_coupled(), causal_taps=6, lead=0, N=50, grid=48, Q=Q)
    cert = d.certificates[0]
    assert cert.kind == "causal_block_toeplitz" and cert.verdict == "monotonic"
    # The rigorous every-N bound is at least the check-grid value and close to it.
    assert d.objective <= cert.sup * (1 + 1e-9)
    assert cert.sup <= d.objective * (1 + 1e-2)
    assert d.sup_bound == cert.sup
    A, B, C, D = (np.asarray(M, float) for M in (Q.A, Q.B, Q.C, Q.D))
    q = [D] + [C @ np.linalg.matrix_power(A, k) @ B for k in range(d.N)]
    Qn = np.zeros((2 * d.N, 2 * d.N))
    for i in range(d.N):
        for j in range(i + 1):
            Qn[2 * i:2 * i + 2, 2 * j:2 * j + 2] = q[i - j]
    s = np.linalg.norm(Qn @ _dense_T(_coupled(), d.taps, 0, d.N), 2)
    assert cert.lower <= s <= cert.upper <= s * (1 + 1e-9)


def test_unreachable_target_is_a_clear_error():
    with pytest.raises(DesignCheckError, match=r"no 2 x 2 FIR filter .* reaches .* < 0\.05"):
        synthesize_mimo_filter(_coupled(), causal_taps=4, lead=1, N=20, grid=32,
                               gain_bound=2.0, target=0.05)


def test_refused_plants():
    unstable = ct.ss([[1.2]], [[1.0, 0.5]], [[1.0], [0.3]], np.zeros((2, 2)), DT)
    with pytest.raises(UnstableLoopError, match="1.2"):
        synthesize_mimo_filter(unstable, causal_taps=2, N=10)
    with pytest.raises(DimensionError, match="single-channel"):
        synthesize_mimo_filter(ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], DT),
                               causal_taps=2, N=10)
    with pytest.raises(DimensionError, match="outputs x"):
        synthesize_mimo_filter([_coupled(), ct.ss([[0.5]], [[1.0, 0.0]], [[1.0]],
                                                 [[0.0, 0.0]], DT)], causal_taps=2, N=10)


# ----------------------------------------------------------------------------------------
# robust synthesis: input delays as exact members, a scalar multiplicative weight
# ----------------------------------------------------------------------------------------
Q_LP = ct.ss(np.diag([0.3, 0.3]), np.eye(2), 0.7 * np.eye(2), np.zeros((2, 2)), DT)
W_TAPS = (0.2, -0.1)                      # W(z) = 0.2 - 0.1 z^-1


def _w_abs(omega):
    return np.abs(W_TAPS[0] + W_TAPS[1] * np.exp(-1j * omega))


@pytest.fixture(scope="module")
def robust_design():
    W = ct.tf(list(W_TAPS), [1.0, 0.0], DT)
    return synthesize_mimo_filter(_coupled(), causal_taps=6, lead=2, N=40, grid=32, Q=Q_LP,
                                  delay=1, weight=W)


def _sigma(M):
    return np.linalg.svd(M, compute_uv=False)[:, 0]


def test_delay_members_hold_their_bounds_on_a_fine_grid(robust_design):
    d = robust_design
    assert d.members == ("plants[0], input delays (0, 0)", "plants[0], input delays (1, 1)")
    omega = np.linspace(0, np.pi, 2 ** 14)
    Qw, Lw, G = _response(Q_LP, omega, 0), _taps_response(d.taps, d.lead, omega), \
        _response(_coupled(), omega)
    for k, lag in enumerate((0, 1)):
        Gd = np.exp(-1j * lag * omega)[:, None, None] * G        # numpy delayed member
        sup = _sigma(Qw @ (np.eye(2) - Gd @ Lw)).max()
        assert sup <= d.per_plant_sup[k] < 1                     # rigorous, no tolerance
        assert sup <= d.per_plant[k] * (1 + 1e-3)
        # and the certificate at N of the delayed member against its dense lifted map
        A, B, C = (np.asarray(M, float) for M in (_coupled().A, _coupled().B, _coupled().C))
        n = d.N + d.lead
        h = [np.zeros((2, 2))] * lag + [C @ np.linalg.matrix_power(A, i) @ B for i in range(n)]
        Gl = np.zeros((2 * n, 2 * n))
        for i in range(n):
            for j in range(i + 1):
                Gl[2 * i:2 * i + 2, 2 * j:2 * j + 2] = h[i - j]
        L = np.zeros((2 * n, 2 * d.N))
        for t in range(n):
            for i in range(d.N):
                if 0 <= t - i < d.taps.shape[0]:
                    L[2 * t:2 * t + 2, 2 * i:2 * i + 2] = d.taps[t - i]
        q = [np.asarray(Q_LP.D, float)] + [np.asarray(Q_LP.C, float) @ np.linalg.matrix_power(
            np.asarray(Q_LP.A, float), i) @ np.asarray(Q_LP.B, float) for i in range(d.N)]
        Qn = np.zeros((2 * d.N, 2 * d.N))
        for i in range(d.N):
            for j in range(i + 1):
                Qn[2 * i:2 * i + 2, 2 * j:2 * j + 2] = q[i - j]
        s = np.linalg.norm(Qn @ (np.eye(2 * d.N) - Gl[2 * d.lead:] @ L), 2)
        c = d.certificates[k]
        assert float(c.lower) <= s <= float(c.upper) <= s * (1 + 1e-9)


def test_nominal_design_fails_the_delayed_member():
    nominal = synthesize_mimo_filter(_coupled(), causal_taps=6, lead=2, N=40, grid=32, Q=Q_LP)
    omega = np.linspace(0, np.pi, 2 ** 12)
    Gd = np.exp(-1j * omega)[:, None, None] * _response(_coupled(), omega)
    M = _response(Q_LP, omega, 0) @ (np.eye(2) - Gd @ _taps_response(nominal.taps,
                                                                      nominal.lead, omega))
    assert nominal.objective < 1 and _sigma(M).max() > 1.2       # measured 1.54


def test_weighted_design_survives_sampled_and_worst_case_perturbations(robust_design):
    d = robust_design
    assert d.robust_proven and d.robust_sup_bound < 1
    omega = np.linspace(0, np.pi, 2 ** 12)
    Qw, Lw = _response(Q_LP, omega, 0), _taps_response(d.taps, d.lead, omega)
    w = _w_abs(omega)
    rng = np.random.default_rng(7)
    for lag in (0, 1):
        G = np.exp(-1j * lag * omega)[:, None, None] * _response(_coupled(), omega)
        GL = G @ Lw
        cond = _sigma(Qw @ (np.eye(2) - GL)) + w * _sigma(Qw) * _sigma(GL)
        assert cond.max() <= d.robust_sup_bound                  # rigorous
        assert cond.max() <= d.robust_objective * (1 + 1e-3)     # the reported number
        worst = []
        for _ in range(20):                  # random full complex blocks, ||Delta|| = |W|
            D = rng.standard_normal((omega.size, 2, 2)) + 1j * rng.standard_normal(
                (omega.size, 2, 2))
            D *= (w / _sigma(D))[:, None, None]
            worst.append(_sigma(Qw @ (np.eye(2) - (np.eye(2) + D) @ GL)).max())
        # the structured worst case of the perturbation term: Delta = |W| a b^H
        Uq, _, Vqh = np.linalg.svd(Qw)
        Ug, _, _ = np.linalg.svd(GL)
        a, b = Vqh[:, 0, :].conj(), Ug[:, :, 0]
        D = w[:, None, None] * a[:, :, None] * b.conj()[:, None, :]
        assert np.allclose(_sigma(D), w)
        assert np.allclose(_sigma(Qw @ D @ GL), w * _sigma(Qw) * _sigma(GL))
        worst.append(_sigma(Qw @ (np.eye(2) - (np.eye(2) + D) @ GL)).max())
        worst.append(_sigma(Qw @ (np.eye(2) - (np.eye(2) - D) @ GL)).max())
        assert max(worst) <= cond.max() <= d.robust_sup_bound < 1


def test_per_channel_delays_are_exact_members():
    from liftedilc.synthesis.mimo import _prepare, _with_delays
    from liftedilc.synthesis.mimo import _response as lib_response

    members, labels = _with_delays(_prepare(_coupled(), None), 1, True)
    assert len(members) == 4 and labels[1] == "plants[0], input delays (0, 1)"
    omega = np.linspace(0.1, 3.0, 7)
    G = _response(_coupled(), omega)
    for P, lab in zip(members, labels, strict=True):
        lags = np.array(ast.literal_eval(lab.split("delays ")[1]))
        ref = G * np.exp(-1j * np.outer(omega, lags))[:, None, :]      # columns delayed
        assert np.allclose(lib_response(P.lifted.realization, omega), ref, atol=1e-12)


def test_refused_weights_and_member_counts():
    from liftedilc.errors import ParameterError, SystemTypeError
    from liftedilc.uncertainty import MultiplicativeWeight

    table = MultiplicativeWeight((np.array([0.0, np.pi]), np.array([0.1, 0.5])))
    with pytest.raises(SystemTypeError, match="weight table is not supported"):
        synthesize_mimo_filter(_coupled(), causal_taps=2, N=10, weight=table)
    with pytest.raises(SystemTypeError, match="weight must be a SISO"):
        synthesize_mimo_filter(_coupled(), causal_taps=2, N=10, weight=0.3)
    with pytest.raises(ParameterError, match="exceed 32 members"):
        synthesize_mimo_filter(_coupled(), causal_taps=2, N=10, delay=5, delay_per_channel=True)


def _first_order_pair() -> ct.StateSpace:
    """A plain 2 x 2 plant: two first-order lags mixed by a full output matrix (ZOH)."""
    G = ct.ss(np.diag([-50.0, -80.0]), np.eye(2), [[1.0, 0.4], [0.2, 1.0]], np.zeros((2, 2)))
    return ct.c2d(G, 1e-3)


# The solver reports "inaccurate" at an objective of ~1e-15 (it cannot do better than 0).
@pytest.mark.filterwarnings("ignore::liftedilc.errors.InaccurateSolutionWarning")
@pytest.mark.parametrize("taps", [2, 4, 8])
def test_exact_inverse_design_is_returned_and_certified(taps):
    # Two causal taps invert this plant exactly (G^-1 = z (C B)^-1 ... is a 2-tap FIR), so
    # ||T||_2 ~ 1e-15: the realization-vs-column check must not refuse rounding-level maps.
    sysd = _first_order_pair()
    N = 60
    d = synthesize_mimo_filter(sysd, causal_taps=taps, N=N, grid=32)
    assert d.objective < 1e-10 and d.sup_bound < 1e-10
    assert d.certificates[0].verdict == "monotonic"
    # Independent reference: the lifted plant from numpy powers, the filter by loops.
    A, B, C = (np.asarray(M, float) for M in (sysd.A, sysd.B, sysd.C))
    h = [C @ np.linalg.matrix_power(A, k) @ B for k in range(N)]
    G = np.zeros((2 * N, 2 * N))
    L = np.zeros((2 * N, 2 * N))
    for i in range(N):
        for j in range(i + 1):
            G[2 * i:2 * i + 2, 2 * j:2 * j + 2] = h[i - j]
            if i - j < taps:
                L[2 * i:2 * i + 2, 2 * j:2 * j + 2] = d.taps[i - j]
    s = np.linalg.svd(np.eye(2 * N) - G @ L, compute_uv=False)[0]
    assert s <= float(d.certificates[0].upper) * (1 + 1e-9) + 1e-14 and s < 1e-10


def test_one_entry_point_for_any_channel_count():
    # synthesize_learning_filter on a 2 x 2 plant is the MIMO design (same numbers).
    from liftedilc.errors import NotSISOError, ParameterError
    from liftedilc.synthesis import synthesize_learning_filter

    sysd = _first_order_pair()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InaccurateSolutionWarning)
        a = synthesize_learning_filter(sysd, 2, N=40, grid=32)
        b = synthesize_mimo_filter(sysd, causal_taps=2, N=40, grid=32)
    assert np.array_equal(a.taps, b.taps) and a.taps.shape == (2, 2, 2)
    with pytest.raises(NotSISOError, match="give N="):
        synthesize_learning_filter(sysd, 2, grid=32)
    with pytest.raises(ParameterError, match="window"):
        synthesize_learning_filter(sysd, 2, N=40, window="truncated")
