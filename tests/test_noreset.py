"""The lifted no-reset model and its certificate, against time-domain runs and dense numpy.

References: python-control ``forced_response`` run trial after trial with the final state
carried over (``X0``), dense ``M`` (eigenvalues, weighted norms), and the package's reset
simulator for the reset special case.
"""

from __future__ import annotations

import dataclasses

import control as ct
import numpy as np
import pytest

from liftedilc import ILCScheme, inner_loop, lift, p_type, simulate_lifted
from liftedilc.certification.noreset import certify_noreset, time_weights
from liftedilc.errors import InvalidChoiceError, ParameterError, SystemTypeError
from liftedilc.laws import ArimotoLaw, FIRLaw, current_iteration_law
from liftedilc.laws._maps import linop
from liftedilc.laws.q_filtered import QFilteredLaw
from liftedilc.noreset import noreset_model, simulate_noreset

DT = 0.01


def _msd_c(zeta: float, wn: float = 8.0) -> ct.StateSpace:
    """Mass-spring-damper with inputs [u, d] (continuous)."""
    return ct.ss([[0, 1], [-wn**2, -2 * zeta * wn]], [[0, 0], [wn**2, 0.5 * wn**2]],
                 [[1, 0]], [[0, 0]])


def _msd(zeta: float, wn: float = 8.0) -> ct.StateSpace:
    """The mass-spring-damper sampled by ZOH at DT."""
    return ct.c2d(_msd_c(zeta, wn), DT)


def _unstable_loop() -> ct.StateSpace:
    """An open-loop unstable plant 1/(s^2 - 4) in a stabilizing PD loop: inputs [rho, w, d]."""
    plant = ct.ss([[0, 1], [4, 0]], [[0, 0], [1, 1]], [[1, 0]], [[0, 0]])
    K = ct.tf([3.0, 30.0], [0.002, 1.0])            # PD with a roll-off
    return inner_loop(plant, K, dt=DT).system[0, :]


LOOPS = {"well damped": lambda: _msd(0.7), "lightly damped": lambda: _msd(0.02),
         "unstable plant, stabilizing loop": _unstable_loop}


def _laws(loop, N: int):
    """Gradient-type laws: ``L`` a truncated adjoint ``G^T / ||G||^2`` (12 taps, lead 11)."""
    G = lift(loop[0, 0], N, shift=1).to_dense()
    h = lift(loop[0, 0], 12, shift=1).column
    taps = h[::-1] / np.linalg.norm(G, 2) ** 2
    Q = ct.tf([0.25 * np.sqrt(0.9)], [1, -0.75], DT)     # zero-phase |F|^2: 0.9 at DC
    return {"FIR pre-actuated": FIRLaw(taps, lead=taps.size - 1, N=N),
            "Q-filtered": QFilteredLaw(taps, taps.size - 1, N, Q=Q, zero_phase=True),
            "Arimoto gradient": ArimotoLaw(0.5 / np.linalg.norm(G, 2) ** 2 * G.T)}


def _back_to_back(loop, law, r, w, trials: int):
    """Trials sample by sample with python-control, the final state carried over."""
    n_in, N = getattr(law, "input_length", law.N), law.N
    x, u, E, X, Us = np.zeros(loop.nstates), np.zeros(n_in), [], [], []
    for _ in range(trials + 1):
        Us.append(u)
        U = np.vstack([np.append(u, 0.0)] + [np.append(w[:, j], 0.0) for j in range(w.shape[1])])
        res = ct.forced_response(loop, U=U, X0=x, return_x=True)
        y = np.ravel(res.outputs)[1:][-N:]
        E.append(r - y)
        X.append(x)
        x = res.states[:, -1]
        u = law.update(u, E[-1])
    X.append(x)
    Us.append(u)
    return np.array(E), np.array(X), np.array(Us)


CASES = [(lo, la) for lo in LOOPS for la in ("FIR pre-actuated", "Q-filtered",
                                               "Arimoto gradient")]


@pytest.fixture(scope="module", params=CASES, ids=[f"{a}-{b}" for a, b in CASES])
def case(request):
    lo, la = request.param
    loop = LOOPS[lo]()
    law = _laws(loop, 40)[la]
    return loop, law, noreset_model(loop, law)


def test_lifted_model_matches_back_to_back_time_domain(case):
    loop, law, m = case
    rng = np.random.default_rng(3)
    r = np.sin(0.2 * np.arange(1, law.N + 1))
    w = rng.standard_normal((m.n_in, loop.ninputs - 1))
    E_td, _, _ = _back_to_back(loop, law, r, w, 8)
    h = simulate_noreset(m, r, w, 8)
    assert np.max(np.abs(h.errors - E_td)) <= 1e-9 * np.max(np.abs(E_td))


def test_structured_M_matches_dense_and_the_recursion(case):
    loop, law, m = case
    Md = m.to_dense()
    rng = np.random.default_rng(0)
    z = rng.standard_normal(Md.shape[0])
    assert np.allclose(m.matvec(z), Md @ z, rtol=1e-12, atol=1e-12 * np.abs(Md).max())
    assert np.allclose(m.rmatvec(z), Md.T @ z, rtol=1e-12, atol=1e-12 * np.abs(Md).max())
    # z_k from the python-control run obeys z_{k+1} = M z_k (differences in input space).
    r = np.cos(0.1 * np.arange(1, law.N + 1))
    w = np.ones((m.n_in, loop.ninputs - 1))
    E, X, U = _back_to_back(loop, law, r, w, 6)
    Z = _joint_states(m, E, X, U, 6)
    for k in range(5):
        assert np.linalg.norm(Z[k + 1] - Md @ Z[k]) <= 1e-8 * max(np.linalg.norm(Z[k]), 1e-300)


def test_certificate_bounds_hold_on_dense_M(case):
    loop, law, m = case
    cert = certify_noreset(m, reset_options={"dense": True})
    Md = m.to_dense()
    rho = float(np.max(np.abs(np.linalg.eigvals(Md))))
    assert cert.rho_upper is None or rho <= cert.rho_upper * (1 + 1e-9)
    assert cert.bound >= cert.reset.upper * (1 - 1e-12)
    wt = cert.weighting
    S = wt.S
    Dv = time_weights(m.d, wt.beta)
    W = np.block([[wt.w * S, np.zeros((m.n, m.d))], [np.zeros((m.d, m.n)), np.diag(Dv)]])
    MW = W @ Md @ np.linalg.inv(W)
    n = m.n
    # Block norms of the weighted dense M never exceed the certified ones.
    assert np.linalg.norm(MW[:n, :n], 2) <= wt.phi * (1 + 1e-8) + 1e-14
    assert np.linalg.norm(MW[n:, n:], 2) <= wt.tau * (1 + 1e-8)
    assert np.linalg.norm(MW[:n, n:], 2) <= wt.w * wt.xi * (1 + 1e-6)
    assert np.linalg.norm(MW[n:, :n], 2) <= wt.eta / wt.w * (1 + 1e-6)
    if wt.norm == "2":
        assert np.linalg.norm(MW, 2) <= cert.bound * (1 + 1e-9)
    rng = np.random.default_rng(1)
    for _ in range(50):
        z = rng.standard_normal(Md.shape[0])
        assert wt.value(Md @ z, n) <= cert.bound * wt.value(z, n) * (1 + 1e-9)


def _joint_states(m, E, X, U, K):
    """``z_k``: ``(x_{k+1} - x_k, e_k)`` (error space) or the increments of ``(x_k, u_k)``."""
    if m.space == "error":
        return [np.concatenate([X[k + 1] - X[k], E[k]]) for k in range(K)]
    return [np.concatenate([X[k + 1] - X[k], U[k + 1] - U[k]]) for k in range(K)]


@pytest.mark.parametrize("dense", [True, False])
@pytest.mark.parametrize("loop_name", ["well damped", "unstable plant, stabilizing loop"])
def test_monotonic_verdict_holds_along_the_time_domain_run(loop_name, dense):
    """Also with the structured (section) bounds only (``dense=False``; on 160 samples:
    on 40, 11 lead taps make the edge terms loose and the bound inconclusive)."""
    loop = LOOPS[loop_name]()
    law = _laws(loop, 40 if dense else 160)["Q-filtered"]
    m = noreset_model(loop, law)
    cert = certify_noreset(m, reset_options={} if dense else {"dense": False})
    assert cert.verdict == "monotonic"
    if not dense:
        assert "structured bound" in cert.reset.norm["upper_method"]
    r = np.sin(0.2 * np.arange(1, law.N + 1))
    w = np.zeros((m.n_in, loop.ninputs - 1))
    E, X, U = _back_to_back(loop, law, r, w, 15)
    Z = _joint_states(m, E, X, U, 15)
    norms = [cert.weighting.value(z, m.n) for z in Z]
    for a, b in zip(norms, norms[1:], strict=False):
        assert b <= cert.bound * a * (1 + 1e-9)


def test_reset_is_the_special_case():
    loop = _msd(0.3)
    N = 40
    G = lift(loop[0, 0], N, shift=1).to_dense()
    law = ArimotoLaw(0.5 / np.linalg.norm(G, 2) ** 2 * G.T)
    m = noreset_model(loop, law)
    # Trials from rest every time: the package's reset simulator (its own lifted maps).
    r = np.concatenate([[0.0], np.sin(0.2 * np.arange(1, N + 1))])
    scheme = ILCScheme(plant=_msd_c(0.3), dt=DT, N=N, law=law, ilc_input="voltage")
    ref = simulate_lifted(scheme, r, trials=6)
    h = simulate_noreset(m, r[1:], None, 6, reset=True)
    assert np.max(np.abs(h.errors - ref.errors)) <= 1e-8 * np.max(np.abs(ref.errors))
    # No coupling (X = 0, Y = 0, Phi = 0): the certificate is the reset certificate.
    z = dataclasses.replace(m, X=0 * m.X, Y=0 * m.Y, Phi=0 * m.Phi)
    cert = certify_noreset(z, time_weights_tried=(1.0,))
    assert cert.bound == pytest.approx(cert.reset.upper, rel=1e-12)
    assert cert.verdict == cert.reset.verdict == "monotonic"


def test_error_and_input_space_share_the_spectrum():
    loop = _msd(0.2)
    law = _laws(loop, 30)["FIR pre-actuated"]
    ev = [np.linalg.eigvals(noreset_model(loop, law, space=s).to_dense()) for s in
          ("error", "input")]
    big = [np.sort_complex(e[np.abs(e) > 1e-6]) for e in ev]
    # The input space adds eigenvalues 1 and 0 (pre-actuated samples the error never sees).
    one = [b[np.abs(b - 1) > 1e-6] for b in big]
    assert one[0].size == one[1].size
    assert np.allclose(one[0], one[1], atol=1e-8)


def test_divergence_is_proven_when_the_state_feeds_back():
    loop = ct.ss(np.diag([-0.29821897, 0.50533872]), [[0.78208452], [0.13462194]],
                 [[0.26290112, -0.78299892]], 0, 1.0)
    G = lift(loop, 5, shift=1).to_dense()
    law = ArimotoLaw(1.1475950961545471 / np.linalg.norm(G, 2) ** 2 * G.T)
    m = noreset_model(loop, law)
    cert = certify_noreset(m)
    rho = float(np.max(np.abs(np.linalg.eigvals(m.to_dense()))))
    assert cert.reset.verdict == "monotonic"             # every trial from rest converges
    assert cert.verdict == "divergent"
    assert 1.0 <= cert.rho_lower < rho
    h = simulate_noreset(m, np.ones(5), None, 400)
    assert h.norms()[-1] > 10 * h.norms()[0]            # and back to back it diverges


def test_complex_divergence_is_proven_by_the_argument_principle():
    # Every reset trial converges (reset bound < 1 + 1e-12), back to back the lightly damped
    # loop's carried state drives an eigenvalue near -1.2: proven by the winding of det F.
    loop = _msd(0.02)
    m = noreset_model(loop, _laws(loop, 40)["Arimoto gradient"])
    cert = certify_noreset(m, reset_options={"dense": True})
    rho = float(np.max(np.abs(np.linalg.eigvals(m.to_dense()))))
    assert cert.verdict == "divergent"
    assert 1.0 < cert.rho_lower <= rho
    E, _, _ = _back_to_back(loop, m.law, np.ones(40), np.zeros((m.n_in, 1)), 60)
    assert np.linalg.norm(E[-1]) > 10 * np.linalg.norm(E[0])


def test_a_growing_reset_map_is_not_monotonic_in_any_weighting():
    loop = _msd(0.1)
    h1 = float(lift(loop[0, 0], 2, shift=1).column[0])
    m = noreset_model(loop, ArimotoLaw(p_type(0.9 / h1, 40)))
    cert = certify_noreset(m)
    assert cert.verdict in ("not monotonic", "divergent")
    assert cert.witness_lower > 1.0
    T = linop(m.T).matmat(np.eye(m.d))
    assert cert.witness_lower <= np.linalg.norm(T, 2) * (1 + 1e-9)


def test_a_reset_map_without_an_upper_bound_leaves_the_map_unproven():
    loop = _msd(0.7)
    m = noreset_model(loop, _laws(loop, 40)["Q-filtered"])
    from scipy.sparse.linalg import LinearOperator

    from liftedilc import certify
    # The Q-filtered map knows its structure (and gets a section bound); a bare matrix-free
    # view of it has none, so with dense=False nothing bounds it from above.
    bare = LinearOperator(m.T.shape, matvec=m.T.matvec, rmatvec=m.T.rmatvec, dtype=float)
    reset = certify(bare, dense=False, lanczos=False, witness=False)
    assert reset.upper == float("inf")
    cert = certify_noreset(m, reset=reset)
    assert cert.verdict == "inconclusive" and cert.bound == float("inf")


def test_bad_input_is_refused():
    loop = _msd(0.5)
    law = ArimotoLaw(p_type(1.0, 10))
    with pytest.raises(SystemTypeError, match="discrete"):
        noreset_model(_msd_c(0.5), law)
    with pytest.raises(ParameterError, match="feedthrough"):
        noreset_model(ct.ss(loop.A, loop.B, loop.C, [[1.0, 0.0]], DT), law)
    with pytest.raises(InvalidChoiceError, match="real-time"):
        noreset_model(loop, current_iteration_law(1.0, 1.0, 10, dt=DT))
    with pytest.raises(SystemTypeError, match="learning law"):
        noreset_model(loop, object())
    with pytest.raises(SystemTypeError, match="NoResetModel"):
        certify_noreset(object())


@pytest.mark.parametrize("loop_name", list(LOOPS))
def test_structured_reset_bounds_hold_on_the_dense_maps(loop_name):
    """A Q-filtered law without dense SVDs (``dense=False``): the reset map and the
    time-weighted one ``D T D^-1`` are bounded by the structured (section) bound, and the
    bounds are above the dense norms; the no-reset bound above the dense weighted norm."""
    loop = LOOPS[loop_name]()
    m = noreset_model(loop, _laws(loop, 60)["Q-filtered"])
    cert = certify_noreset(m, reset_options={"dense": False}, time_weights_tried=(1.02,))
    Td = linop(m.T).matmat(np.eye(m.d))
    assert "structured bound" in cert.reset.norm["upper_method"]
    assert cert.reset.upper >= np.linalg.norm(Td, 2) * (1 - 1e-12)
    scaled = cert.scaled_reset
    assert scaled is not None and "structured bound" in scaled.norm["upper_method"]
    Dv = time_weights(m.d, 1.02)
    TDd = Dv[:, None] * Td / Dv[None, :]
    assert scaled.upper >= np.linalg.norm(TDd, 2) * (1 - 1e-12)
    wt = cert.weighting
    W = np.block([[wt.w * wt.S, np.zeros((m.n, m.d))],
                  [np.zeros((m.d, m.n)), np.diag(time_weights(m.d, wt.beta))]])
    MW = W @ m.to_dense() @ np.linalg.inv(W)
    if wt.norm == "2":
        assert np.linalg.norm(MW, 2) <= cert.bound * (1 + 1e-9)
