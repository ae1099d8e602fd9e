"""MIMO learning laws against dense numpy built from python-control pulse responses.

The reference of every map is the dense lifted plant assembled here from the Markov
parameters ``C A^(k-1) B`` (numpy matrix powers, not the library's lifting), the time-major
convention of ``docs/theory/mimo.md``; trial-by-trial runs simulate the plant with
``control.forced_response``.
"""

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from liftedilc import lift
from liftedilc.laws import ArimotoLaw, d_type, p_type, pd_type
from liftedilc.operators import CausalBlockToeplitz

DT = 0.05


def _plant(kind: str) -> ct.StateSpace:
    """Discrete strictly proper MIMO plants (ZOH), coupled; 'unstable' has a pole > 1."""
    if kind == "stable":
        A = np.array([[0.0, 1.0, 0.0, 0.0], [-4.0, -0.8, 1.0, 0.0],
                      [0.0, 0.0, 0.0, 1.0], [1.0, 0.0, -9.0, -1.2]])
        B = np.array([[0.0, 0.0], [1.0, 0.3], [0.0, 0.0], [0.2, 1.0]])
        C = np.array([[1.0, 0.0, 0.2, 0.0], [0.1, 0.0, 1.0, 0.0]])
    elif kind == "unstable":
        A = np.array([[0.0, 1.0, 0.0], [2.0, 0.0, 0.5], [0.0, 0.3, -1.0]])
        B = np.array([[0.0, 0.0], [1.0, 0.2], [0.1, 1.0]])
        C = np.array([[1.0, 0.0, 0.0], [0.0, 0.5, 1.0]])
    elif kind == "wide":  # 2 outputs, 3 inputs
        A = np.array([[-1.0, 0.5], [0.0, -2.0]])
        B = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.3]])
        C = np.array([[1.0, 0.2], [0.0, 1.0]])
    else:
        raise ValueError(kind)
    return ct.c2d(ct.ss(A, B, C, np.zeros((C.shape[0], B.shape[1]))), DT)


def _dense_plant(sysd: ct.StateSpace, N: int, shift: int = 1) -> np.ndarray:
    """Time-major N p x N m lifted matrix from numpy Markov parameters."""
    A, B, C, D = (np.asarray(M, float) for M in (sysd.A, sysd.B, sysd.C, sysd.D))
    p, m = D.shape
    h = [D]
    Ak = np.eye(A.shape[0])
    for _ in range(N + shift):
        h.append(C @ Ak @ B)
        Ak = Ak @ A
    G = np.zeros((N * p, N * m))
    for i in range(N):
        for j in range(i + 1):
            G[i * p:(i + 1) * p, j * m:(j + 1) * m] = h[shift + i - j]
    return G


def _simulate(sysd: ct.StateSpace, u: np.ndarray, N: int) -> np.ndarray:
    """Stacked outputs y(1..N) of the plant for stacked inputs u(0..N-1), from rest."""
    m = sysd.ninputs
    U = np.vstack([u.reshape(N, m), np.zeros((1, m))]).T
    T = DT * np.arange(N + 1)
    y = np.atleast_2d(ct.forced_response(sysd, T=T, U=U).outputs)
    return y[:, 1:].T.reshape(-1)


def _dense_lead(L0: np.ndarray, N: int, lead: int) -> np.ndarray:
    """Block rows lead.. of the (N + lead)-sample block matrix, first N block columns."""
    m, p = L0.shape[0] // N, L0.shape[1] // N
    n = N + lead
    big = np.zeros((n * m, n * p))
    for i in range(n):
        for j in range(n):
            k = i - j
            if 0 <= k < N:
                big[i * m:(i + 1) * m, j * p:(j + 1) * p] = L0[k * m:(k + 1) * m, :p]
    return big[lead * m:(lead + N) * m, :N * p]


KP = np.array([[0.8, -0.1], [0.05, 0.6]])
KD = np.array([[0.02, 0.0], [0.01, 0.03]])


@pytest.mark.parametrize("lead", [0, 2])
def test_matrix_pd_operators_against_explicit_blocks(lead):
    N = 7
    n = N + lead
    E, Z = np.eye(n), np.eye(n, k=-1)
    want = np.kron(E, KP) + np.kron(E - Z, KD) / DT       # kp e(t) + kd (e(t) - e(t-1))/dt
    want = want[lead * 2:(lead + N) * 2, :N * 2]
    got = pd_type(KP, KD, N, dt=DT, lead=lead)
    assert_allclose(got.to_dense(), want, rtol=0, atol=1e-13)
    assert got.blocks == (2, 2)
    assert isinstance(got, CausalBlockToeplitz) == (lead == 0)
    assert_allclose(p_type(KP, N, lead=lead).to_dense(),
                    np.kron(np.eye(n), KP)[lead * 2:(lead + N) * 2, :N * 2], atol=0)
    assert_allclose(d_type(KD, N, dt=DT, lead=lead).to_dense(),
                    (np.kron(E - Z, KD) / DT)[lead * 2:(lead + N) * 2, :N * 2], atol=1e-13)
    x, y = np.random.default_rng(1).standard_normal((2, 2 * N))
    assert_allclose(got.rmatvec(y), want.T @ y, atol=1e-12)
    assert_allclose(got.matvec(x), want @ x, atol=1e-12)


@pytest.mark.parametrize("kind", ["stable", "unstable", "wide"])
@pytest.mark.parametrize("lead", [0, 1])
def test_arimoto_matrix_gain_maps_against_dense(kind, lead):
    sysd = _plant(kind)
    p, m = sysd.noutputs, sysd.ninputs
    N = 12
    K = np.random.default_rng(2).standard_normal((m, p)) * 0.3
    L = p_type(K, N, lead=lead)
    G = lift(sysd, N)
    Gd = _dense_plant(sysd, N)
    assert_allclose(G.to_dense(), Gd, rtol=1e-10, atol=1e-12 * np.abs(Gd).max())
    Ld = _dense_lead(np.kron(np.eye(N), K), N, lead)
    law = ArimotoLaw(L)
    assert law.N == N
    maps = law.trial_maps(G)
    assert_allclose(maps.error.matmat(np.eye(N * p)) if lead else maps.error.to_dense(),
                    np.eye(N * p) - Gd @ Ld, atol=1e-10 * max(1, np.abs(Gd).max()))
    Tu = maps.input.matmat(np.eye(N * m)) if lead else maps.input.to_dense()
    assert_allclose(Tu, np.eye(N * m) - Ld @ Gd, atol=1e-10 * max(1, np.abs(Gd).max()))
    if lead == 0:
        assert isinstance(maps.error, CausalBlockToeplitz)
        assert maps.error.blocks == (p, p) and maps.input.blocks == (m, m)


@pytest.mark.parametrize("kind", ["stable", "unstable"])
def test_arimoto_update_trial_by_trial_matches_lifted_map(kind):
    sysd = _plant(kind)
    N, p, m = 15, sysd.noutputs, sysd.ninputs
    law = ArimotoLaw(pd_type(0.5 * np.eye(2), KD, N, dt=DT))
    r = np.sin(np.linspace(0, 3, N * p))
    u = np.zeros(N * m)
    e = r - _simulate(sysd, u, N)
    Te = np.eye(N * p) - _dense_plant(sysd, N) @ law.L.to_dense()
    e_pred = e.copy()
    for _ in range(4):
        u = law.update(u, e)
        e = r - _simulate(sysd, u, N)
        e_pred = Te @ e_pred
        assert_allclose(e, e_pred, rtol=1e-8, atol=1e-9 * np.abs(e_pred).max())


def test_one_by_one_block_law_is_the_siso_law():
    sysd = ct.c2d(ct.ss(ct.tf([1.0], [1.0, 0.7, 2.0])), DT)
    N = 30
    G = lift(sysd, N)
    siso = ArimotoLaw(pd_type(0.8, 0.02, N, dt=DT)).trial_maps(G)
    blk = ArimotoLaw(pd_type([[0.8]], [[0.02]], N, dt=DT)).trial_maps(
        CausalBlockToeplitz.from_siso(G.as_causal()))
    assert_allclose(blk.error.to_dense(), siso.error.to_dense(), rtol=0, atol=1e-15)
    assert_allclose(blk.input.to_dense(), siso.input.to_dense(), rtol=0, atol=1e-15)


def test_matrix_gain_shape_errors():
    from liftedilc import DimensionError

    with pytest.raises(DimensionError, match="kp and kd"):
        pd_type(np.ones((2, 3)), np.ones((2, 2)), 5, dt=DT)
    with pytest.raises(DimensionError, match="scalar next to"):
        pd_type(0.5, np.ones((2, 3)), 5, dt=DT)
    law = ArimotoLaw(p_type(np.ones((3, 2)), 4))
    with pytest.raises(DimensionError, match="8 x 12"):
        law.trial_maps(lift(_plant("stable"), 4))


def _dense_filter(sysd: ct.StateSpace, N: int) -> np.ndarray:
    return _dense_plant(sysd, N, shift=0)


def _run_current_iteration(sysd, Pd, Q, r, trials, N):
    """Sample-by-sample trials of u = ff + P e (real time), ff' = u + Q e (offline)."""
    A, B, C = (np.asarray(M, float) for M in (sysd.A, sysd.B, sysd.C))
    Ap, Bp, Cp, Dp = (np.asarray(M, float) for M in (Pd.A, Pd.B, Pd.C, Pd.D))
    p, m = C.shape[0], B.shape[1]
    R = np.vstack([np.zeros((1, p)), r.reshape(N, p)])      # r(0) = 0: e(0) = 0 from rest
    ff, errors = np.zeros((N, m)), []
    for _ in range(trials):
        x, xp = np.zeros(A.shape[0]), np.zeros(Ap.shape[0])
        U, E = np.zeros((N, m)), np.zeros((N + 1, p))
        for n in range(N + 1):
            E[n] = R[n] - C @ x
            if n == N:
                break
            U[n] = ff[n] + Cp @ xp + Dp @ E[n]
            xp = Ap @ xp + Bp @ E[n]
            x = A @ x + B @ U[n]
        e = E[1:].reshape(-1)
        errors.append(e)
        ff = (U.reshape(-1) + Q @ e).reshape(N, m)
    return errors


@pytest.mark.parametrize("kind", ["stable", "unstable"])
@pytest.mark.parametrize("P", ["gain", "dynamic"])
def test_current_iteration_matrix_gain_maps_and_trials(kind, P):
    from liftedilc.laws import current_iteration_law

    sysd = _plant(kind)
    N, p, m = 14, 2, 2
    Pgain = np.array([[0.4, 0.1], [0.0, 0.3]])
    # A discrete m x p PI-like filter: the gain plus a slow integrator on error 0.
    Psys = ct.ss([[1.0]], [[0.05, 0.0]], [[1.0], [0.5]], Pgain, DT)
    Qsys = ct.ss([[0.5]], [[1.0, 0.0]], [[0.2], [0.1]], KP, DT)   # an m x p filter
    law = current_iteration_law(Pgain if P == "gain" else Psys, Qsys, N, dt=DT)
    assert law.N == N and law.realtime.noutputs == m and law.realtime.ninputs == p
    G = lift(sysd, N)
    Gd, Qd = _dense_plant(sysd, N), _dense_filter(Qsys, N)
    # The real-time filter sees e one sample late: P Z.
    Pd = np.kron(np.eye(N), Pgain) if P == "gain" else _dense_filter(Psys, N)
    PZ = Pd @ np.kron(np.eye(N, k=-1), np.eye(p))
    Te = np.linalg.solve(np.eye(N * p) + Gd @ PZ, np.eye(N * p) - Gd @ Qd)
    Tu = np.linalg.solve(np.eye(N * m) + PZ @ Gd, np.eye(N * m) - Qd @ Gd)
    maps = law.trial_maps(G)
    assert isinstance(maps.error, CausalBlockToeplitz)
    scale = max(1.0, np.abs(Te).max())
    assert_allclose(maps.error.to_dense(), Te, rtol=0, atol=1e-10 * scale)
    assert_allclose(maps.input.to_dense(), Tu, rtol=0, atol=1e-10 * max(1, np.abs(Tu).max()))
    r = np.cos(np.linspace(0, 2, N * p))
    errors = _run_current_iteration(sysd, law.realtime, Qd, r, 4, N)
    for e0, e1 in zip(errors, errors[1:], strict=False):
        assert_allclose(e1, Te @ e0, rtol=0, atol=1e-9 * max(1, np.abs(e0).max()) * scale)
    # The dense-G path (G as a DenseOperator with blocks) gives the same maps.
    from liftedilc.operators.base import DenseOperator

    dmaps = law.trial_maps(DenseOperator(Gd, blocks=(p, m)))
    assert_allclose(np.asarray(dmaps.error.matmat(np.eye(N * p))), Te, atol=1e-9 * scale)


def _spd(k: int, seed: int, floor: float) -> np.ndarray:
    M = np.random.default_rng(seed).standard_normal((k, k))
    return M @ M.T / k + floor * np.eye(k)


def _dense_norm_optimal(Gd, p, m, N, We, Wdu, Wu):
    """``(M, rhs(u, e))`` of ``du = M^-1 (G' W_e e - W_u u)`` with kron weights (numpy)."""
    Web, Wdub, Wub = (np.kron(np.eye(N), W) for W in (We, Wdu, Wu))
    M = Gd.T @ Web @ Gd + Wdub + Wub
    return M, (lambda u, e: Gd.T @ Web @ e - Wub @ u), Web, Wdub, Wub


@pytest.mark.parametrize("kind, N", [("stable", 60), ("unstable", 30), ("wide", 40)])
def test_norm_optimal_weight_matrices_dense_riccati_and_reference(kind, N):
    from liftedilc.laws import NormOptimalLaw, riccati_sweep

    sysd = _plant(kind)
    p, m = sysd.noutputs, sysd.ninputs
    We, Wdu, Wu = _spd(p, 3, 0.5), _spd(m, 4, 1e-3) * 1e-2, _spd(m, 5, 0.0) * 1e-3
    G = lift(sysd, N)
    Gd = _dense_plant(sysd, N)
    M, rhs, *_ = _dense_norm_optimal(Gd, p, m, N, We, Wdu, Wu)
    rng = np.random.default_rng(6)
    e, u = rng.standard_normal(N * p), rng.standard_normal(N * m)
    want = u + np.linalg.solve(M, rhs(u, e))
    law = NormOptimalLaw(we=We, wdu=Wdu, wu=Wu).for_plant(G)
    assert law.matrix_weights and law.N == N
    for method in ("dense", "riccati"):
        got = law.update(u, e, method=method)
        assert np.linalg.norm(got - want) <= 1e-9 * np.linalg.norm(want), method
    du = riccati_sweep(G, e, u, we=We, wdu=Wdu, wu=Wu)
    assert np.linalg.norm(u + du - want) <= 1e-9 * np.linalg.norm(want)
    maps = law.trial_maps(G)
    Tu = np.linalg.solve(M, np.kron(np.eye(N), Wdu))
    assert_allclose(maps.input, Tu, rtol=0, atol=1e-10)
    if p == m:
        Te = Gd @ Tu @ np.linalg.inv(Gd)
        assert_allclose(maps.error, Te, rtol=0, atol=1e-8 * max(1, np.abs(Te).max()))
    else:
        assert maps.error is None


@pytest.mark.parametrize("kind", ["stable", "unstable"])
def test_norm_optimal_matrix_weights_trial_by_trial(kind):
    from liftedilc.laws import NormOptimalLaw

    sysd = _plant(kind)
    N, p, m = 25, 2, 2
    We, Wdu = np.array([[2.0, 0.3], [0.3, 1.0]]), np.array([[1e-2, 0.0], [0.0, 3e-2]])
    G = lift(sysd, N)
    law = NormOptimalLaw(we=We, wdu=Wdu).for_plant(G)
    Gd = _dense_plant(sysd, N)
    M, _, Web, *_ = _dense_norm_optimal(Gd, p, m, N, We, Wdu, np.zeros((m, m)))
    Te = np.eye(N * p) - Gd @ np.linalg.solve(M, Gd.T @ Web)
    maps = law.trial_maps(G)
    assert maps.incremental
    assert_allclose(maps.error, Te, rtol=0, atol=1e-10)
    r = np.sin(np.linspace(0, 4, N * p))
    u = np.zeros(N * m)
    e = r - _simulate(sysd, u, N)
    for method in ("dense", "riccati"):
        uk, ek = u, e
        for _ in range(3):
            uk = law.update(uk, ek, method=method)
            e_next = r - _simulate(sysd, uk, N)
            assert_allclose(e_next, Te @ ek, rtol=0, atol=1e-9 * np.abs(ek).max())
            ek = e_next


@pytest.mark.parametrize("kind", ["stable", "unstable"])
def test_norm_optimal_input_weight_trial_by_trial_in_input_space(kind):
    from liftedilc.laws import NormOptimalLaw

    sysd = _plant(kind)
    N, p, m = 20, 2, 2
    We, Wdu, Wu = np.array([[2.0, 0.3], [0.3, 1.0]]), 1e-2 * np.eye(2), _spd(2, 9, 1e-3) * 1e-2
    G = lift(sysd, N)
    Gd = _dense_plant(sysd, N)
    M, _, Web, Wdub, Wub = _dense_norm_optimal(Gd, p, m, N, We, Wdu, Wu)
    Le = np.linalg.solve(M, Gd.T @ Web)
    Tu = np.linalg.solve(M, Wdub)                    # = I - M^-1 (G' W_e G + W_u)
    law = NormOptimalLaw(we=We, wdu=Wdu, wu=Wu).for_plant(G)
    maps = law.trial_maps(G)
    assert not maps.incremental
    assert_allclose(maps.input, Tu, atol=1e-10)
    r = np.cos(np.linspace(0, 3, N * p))
    u = np.zeros(N * m)
    for _ in range(3):
        e = r - _simulate(sysd, u, N)
        u_next = law.update(u, e, method="riccati")
        assert_allclose(u_next, Tu @ u + Le @ r, rtol=0, atol=1e-9 * np.abs(u_next).max())
        u = u_next


def test_norm_optimal_one_by_one_block_is_siso_and_weight_errors():
    from liftedilc import DimensionError, ParameterError
    from liftedilc.laws import NormOptimalLaw

    sysd = ct.c2d(ct.ss(ct.tf([1.0], [1.0, 0.7, 2.0])), DT)
    N = 40
    G = lift(sysd, N)
    Gb = CausalBlockToeplitz(G.column)               # 1 x 1 blocks, no realization
    e, u = np.cos(np.arange(N)), np.linspace(0, 1, N)
    siso = NormOptimalLaw(G, we=2.0, wdu=1e-2, wu=1e-3).update(u, e, method="dense")
    mat = NormOptimalLaw(Gb, we=[[2.0]], wdu=[[1e-2]], wu=[[1e-3]]).update(u, e,
                                                                           method="dense")
    assert_allclose(mat, siso, rtol=1e-12, atol=0)
    Gr = CausalBlockToeplitz.from_siso(G.as_causal())
    rich = NormOptimalLaw(Gr, we=[[2.0]], wdu=[[1e-2]], wu=[[1e-3]]).update(u, e,
                                                                            method="riccati")
    assert_allclose(rich, siso, rtol=1e-9, atol=0)
    with pytest.raises(ParameterError, match="positive definite"):
        NormOptimalLaw(we=np.diag([1.0, 0.0]), wdu=1e-2)
    with pytest.raises(ParameterError, match="symmetric"):
        NormOptimalLaw(we=[[1.0, 0.5], [0.0, 1.0]], wdu=1e-2)
    with pytest.raises(ParameterError, match="wdu \\+ wu"):
        NormOptimalLaw(we=np.eye(2), wdu=np.diag([1.0, 0.0]))
    with pytest.raises(DimensionError, match="3 x 3 but the plant has 2 outputs"):
        NormOptimalLaw(lift(_plant("stable"), 5), we=np.eye(3), wdu=1e-2).update(
            np.zeros(10), np.zeros(10))


def dense(X, k: int) -> np.ndarray:
    """The dense matrix of a structured or lazy map (``k`` columns)."""
    return X.to_dense() if hasattr(X, "to_dense") else X.matmat(np.eye(k))


TAPS = np.array([[[0.05, 0.0], [0.01, 0.04]],      # l_{-1} (lead tap)
                 [[0.6, -0.1], [0.05, 0.5]],       # l_0
                 [[0.2, 0.0], [0.0, 0.1]]])        # l_1


def _dense_fir(taps, N, lead, pre_actuated):
    """``L[t, i] = taps[t - i]`` block-wise on u(-lead..N-1) x e(0..N-1) (numpy loops)."""
    n, (m, p) = N + lead, taps.shape[1:]
    L = np.zeros((n * m, N * p))
    for t in range(n):
        for i in range(N):
            if 0 <= t - i < taps.shape[0]:
                L[t * m:(t + 1) * m, i * p:(i + 1) * p] = taps[t - i]
    return L if pre_actuated else L[lead * m:(lead + N) * m]


@pytest.mark.parametrize("kind", ["stable", "unstable"])
@pytest.mark.parametrize("window, lead", [("pre-actuated", 1), ("truncated", 1),
                                          ("pre-actuated", 0)])
def test_block_fir_law_maps_and_trials(kind, window, lead):
    from liftedilc.laws import FIRLaw

    sysd = _plant(kind)
    N, p, m = 16, 2, 2
    taps = TAPS if lead else TAPS[1:]
    law = FIRLaw(taps, lead, N, window)
    pre = law.pre_actuated
    n_in = law.input_length
    assert law.channels == (m, p) and n_in == (N + lead if pre else N)
    Ld = _dense_fir(taps, N, lead if pre else lead, pre)
    assert_allclose(law.to_dense(), Ld, atol=1e-15)
    y = np.random.default_rng(7).standard_normal(n_in * m)
    assert_allclose(np.asarray(law.operator().rmatvec(y)).ravel(), Ld.T @ y, atol=1e-12)
    Gd = _dense_plant(sysd, n_in)
    Ge = Gd[(lead if pre else 0) * p:]
    maps = law.trial_maps(lift(sysd, n_in))
    Te = np.eye(N * p) - Ge @ Ld
    assert_allclose(dense(maps.error, N * p), Te, atol=1e-10 * max(1, np.abs(Te).max()))
    assert_allclose(dense(maps.input, n_in * m), np.eye(n_in * m) - Ld @ Ge,
                    atol=1e-10 * max(1, np.abs(Te).max()))
    if lead == 0:
        assert isinstance(maps.error, CausalBlockToeplitz)
    r = np.cos(np.linspace(0, 3, N * p))
    u = np.zeros(n_in * m)
    e = r - _simulate(sysd, u, n_in)[-N * p:]
    for _ in range(3):
        u = law.update(u, e)
        e_next = r - _simulate(sysd, u, n_in)[-N * p:]
        assert_allclose(e_next, Te @ e, rtol=0, atol=1e-9 * max(1, np.abs(e).max()))
        e = e_next


@pytest.mark.parametrize("kind", ["stable", "unstable"])
@pytest.mark.parametrize("q", ["full", "zero-phase-diagonal"])
def test_block_q_filtered_law_against_dense(q, kind):
    from liftedilc.laws import QFilteredLaw

    sysd = _plant(kind)
    N, lead, p, m = 14, 1, 2, 2
    n_in = N + lead
    if q == "full":    # a coupled low-pass, 2 x 2
        Qsys = ct.ss([[0.6, 0.0], [0.0, 0.3]], [[0.4, 0.1], [0.0, 0.7]],
                     [[1.0, 0.0], [0.2, 1.0]], np.zeros((2, 2)), DT)
        Qd = _dense_filter(Qsys, n_in)
        law = QFilteredLaw(TAPS, lead, N, Q=Qsys)
    else:              # zero-phase F^T F, F diagonal: a first-order low-pass per channel
        Fsys = ct.ss(np.diag([0.5, 0.7]), np.eye(2), np.diag([0.5, 0.3]), np.zeros((2, 2)),
                     DT)
        F = _dense_filter(Fsys, n_in)
        Qd = F.T @ F
        law = QFilteredLaw(TAPS, lead, N, Q=Fsys, zero_phase=True)
    Ld = _dense_fir(TAPS, N, lead, True)
    Ge = _dense_plant(sysd, n_in)[lead * p:]
    Tu = Qd @ (np.eye(n_in * m) - Ld @ Ge)
    maps = law.trial_maps(lift(sysd, n_in))
    assert maps.error is None and not maps.incremental
    assert_allclose(maps.input.matmat(np.eye(n_in * m)), Tu, atol=1e-12 * np.abs(Tu).max())
    r = np.sin(np.linspace(0, 3, N * p))
    u = np.random.default_rng(8).standard_normal(n_in * m) * 0.1
    for _ in range(3):
        e = r - _simulate(sysd, u, n_in)[-N * p:]
        u_next = law.update(u, e)
        assert_allclose(u_next, Qd @ (u + Ld @ e), rtol=0, atol=1e-12 * np.abs(u_next).max())
        # The input-space map: u_{k+1} = T_u u_k + Q L r with the simulated error.
        assert_allclose(u_next, Tu @ u + Qd @ Ld @ r, rtol=0,
                        atol=1e-9 * np.abs(u_next).max())
        u = u_next
    u_inf, e_inf = law.fixed_point(lift(sysd, n_in), r)
    scale = np.abs(u_inf).max()
    assert_allclose(u_inf, Tu @ u_inf + Qd @ Ld @ r, atol=1e-10 * scale)
    assert_allclose(e_inf, r - Ge @ u_inf, atol=1e-12 * max(1, np.abs(Ge).max() * scale))


def test_one_by_one_block_fir_law_is_the_siso_law_and_records_are_json():
    import json

    from liftedilc.laws import FIRLaw, NormOptimalLaw, QFilteredLaw, current_iteration_law

    sysd = ct.c2d(ct.ss(ct.tf([1.0], [1.0, 0.7, 2.0])), DT)
    N, lead, taps = 20, 1, np.array([0.1, 0.8, 0.2])
    G = lift(sysd, N + lead)
    siso = FIRLaw(taps, lead, N).trial_maps(G)
    blk = FIRLaw(taps[:, None, None], lead, N).trial_maps(
        CausalBlockToeplitz.from_siso(G.as_causal()))
    assert_allclose(dense(blk.error, N), dense(siso.error, N), rtol=0, atol=1e-14)
    assert_allclose(dense(blk.input, N + lead), dense(siso.input, N + lead), rtol=0,
                    atol=1e-14)
    Gm = lift(_plant("stable"), 6)
    laws = [ArimotoLaw(pd_type(KP, KD, 6, dt=DT, lead=1)), FIRLaw(TAPS, 1, 5),
            QFilteredLaw(TAPS, 1, 5, Q=ct.ss([[0.5]], [[1.0, 0.0]], [[0.2], [0.1]],
                                             np.eye(2), DT)),
            current_iteration_law(KP, ct.ss([[0.5]], [[1.0, 0.0]], [[0.2], [0.1]], KP, DT),
                                  6, dt=DT),
            NormOptimalLaw(we=np.eye(2), wdu=np.diag([1e-2, 2e-2])).for_plant(Gm)]
    for law in laws:
        json.dumps(law.record())
        assert law.name


def test_matrix_fir_error_rows_rmatvec_against_dense():
    """``FIRLaw.error_rows`` of matrix taps with lead: its rmatvec (a 1-d vector, as the
    certification's matrix-free paths call it) is the transpose of its dense rows (it
    passed a 1-d array to an rmatmat that needs 2-d: 'expected 2-d ndarray')."""
    from liftedilc.laws.fir import FIRLaw

    N, lead = 6, 1
    P = _plant("stable")
    taps = np.random.default_rng(3).standard_normal((lead + 3, 2, 2))
    law = FIRLaw(taps, lead, N)
    G = lift(P, N + lead)
    rows = law.error_rows(G)
    dense = rows.matmat(np.eye(rows.shape[1]))
    y = np.random.default_rng(4).standard_normal(rows.shape[0])
    assert_allclose(rows.rmatvec(y), dense.T @ y, atol=1e-12)
    assert rows.rmatvec(y).shape == (rows.shape[1],)
