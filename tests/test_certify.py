"""Tests of liftedilc.certification: bounds, witnesses, verdicts, ultimate bounds.

References are independent of the code under test: ``scipy.linalg.svdvals`` of the dense
matrix, brute-force evaluation of the symbol, closed-form eigenvalues, python-control time
responses.
"""

import math

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.sparse.linalg import aslinearoperator as sp_aslinop

import liftedilc
from liftedilc import CausalToeplitz, Toeplitz, lift
from liftedilc.certification import (
    bernstein_grid_bound,
    certify,
    compare_ultimate_bounds,
    decide,
    forcing_bound,
    frequency_bound,
    norm_dense,
    norm_lanczos,
    polynomial_sup_bound,
    realization_tail_bound,
    sinusoid_witness,
    spectral_radius,
    sup_bound,
    ultimate_bound,
    witness_from_vector,
)
from liftedilc.errors import (
    DimensionError,
    InvalidChoiceError,
    NonFiniteError,
    ParameterError,
    SystemTypeError,
    UnstableLoopError,
)
from liftedilc.operators.statespace import realization


def fine_sup(c, M=2**18, around=None):
    """Brute-force max of |sum c_k e^{-jkw}| on a fine FFT grid (a lower estimate of the
    sup), refined by direct evaluation on 401 points within one grid step of ``around``."""
    M = max(M, 1 << int(np.ceil(np.log2(8 * len(c)))))
    best = float(np.max(np.abs(np.fft.rfft(c, M))))
    if around is not None:
        w = around + np.linspace(-2 * np.pi / M, 2 * np.pi / M, 401)
        vals = np.abs(np.exp(-1j * np.outer(w, np.arange(len(c)))) @ c)
        best = max(best, float(vals.max()))
    return best


# -- plants ------------------------------------------------------------------------------
def _plants(N):
    dt = 1e-3
    stable = lift(ct.tf([1.0], [0.02, 1.0]), N, dt=dt)
    light = lift(ct.tf([4e4], [1.0, 2 * 0.05 * 200.0, 4e4]), N, dt=dt)   # zeta = 0.05
    # Unstable plant 1/(s^2 - 25) closed with a PD controller (discrete, stable loop).
    P = ct.tf([1.0], [1.0, 0.0, -25.0])
    K = ct.tf([30.0, 400.0], [0.001, 1.0])
    loop = ct.feedback(ct.ss(P * K), 1)
    assert np.all(np.real(ct.poles(loop)) < 0)
    closed = lift(loop, N, dt=dt)
    return {"stable": stable, "lightly damped": light, "unstable plant in a loop": closed}


@pytest.mark.parametrize("name", ["stable", "lightly damped", "unstable plant in a loop"])
def test_bounds_against_dense_on_lifted_plants(name):
    N = 300
    G = _plants(N)[name]
    gamma = 0.5 / float(np.sum(np.abs(G.column)))
    T = CausalToeplitz.identity(N) - G.as_causal() * (gamma * 3.0)
    d = norm_dense(T)
    sigma = sla.svdvals(T.to_dense())[0]
    assert_allclose(d.value, sigma, rtol=1e-13)
    fb = frequency_bound(T)
    sb = sup_bound(T)
    w = sinusoid_witness(T)
    assert d.upper >= sigma
    assert fb.upper >= sigma
    assert sb.upper >= sigma and sb.all_N
    assert w.lower <= sigma
    # The frequency bound is tight: against a brute-force sup of the full N-tap symbol.
    sup_fine = fine_sup(np.asarray(T.column), around=fb.omega_peak)
    assert sup_fine <= fb.upper <= sup_fine * (1 + 1e-8) + fb.tail
    # The N-independent bound is at least the sup of the (practically) infinite response.
    c_inf = T.realization.markov(sb.n_taps)
    sup_inf = fine_sup(c_inf, around=sb.omega_peak)
    assert sup_inf <= sb.upper <= sup_inf * (1 + 1e-7)
    # Lanczos agrees with the dense SVD.
    assert_allclose(norm_lanczos(T).value, sigma, rtol=1e-10)
    # And the certificate uses the best of them.
    cert = certify(T)
    assert cert.lower <= sigma <= cert.upper


def test_sup_bound_approached_as_N_grows():
    gaps = []
    for N in (100, 400, 1600):
        G = _plants(N)["lightly damped"]
        T = CausalToeplitz.identity(N) - G.as_causal() * (1.0 / float(np.sum(np.abs(G.column))))
        sb = sup_bound(T)
        w = sinusoid_witness(T)
        gaps.append((sb.upper - w.lower) / sb.upper)
    assert gaps[0] > gaps[1] > gaps[2] >= 0
    assert gaps[2] < gaps[0] / 10


# -- soundness over random stable filters (hypothesis) ---------------------------------
@st.composite
def stable_filters(draw):
    order = draw(st.integers(1, 3))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    radii = rng.uniform(0.0, 0.97, size=order)
    angles = rng.uniform(0.0, np.pi, size=order)
    A = np.diag(radii * np.cos(angles))
    if order >= 2:
        A[0, 1] = radii[0] * np.sin(angles[0])
        A[1, 0] = -radii[0] * np.sin(angles[0])
    B = rng.standard_normal(order)
    C = rng.standard_normal(order)
    D = float(rng.standard_normal())
    N = draw(st.integers(2, 500))
    return realization(A, B, C, D), N


@settings(max_examples=25, deadline=None)
@given(stable_filters())
def test_soundness_random_stable_filters(case):
    real, N = case
    assume(np.max(np.abs(np.linalg.eigvals(real.A))) < 1)
    T = CausalToeplitz(real.markov(N), realization=real)
    dense = float(sla.svdvals(T.to_dense())[0])
    fb = frequency_bound(T)
    sb = sup_bound(T)
    w = sinusoid_witness(T)
    assert fb.upper >= dense >= w.lower
    assert sb.upper >= dense
    cert = certify(T, dense=False, lanczos=N <= 200)
    assert cert.upper >= dense >= cert.lower
    if dense >= 1.0:
        assert cert.verdict != "monotonic"
    if cert.verdict == "monotonic":
        assert dense < 1.0


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=2, max_size=60), st.integers(0, 5))
def test_polynomial_bound_is_an_upper_bound(coeffs, lead):
    c = np.array(coeffs)
    assume(np.any(c))
    b = polynomial_sup_bound(c)
    s = fine_sup(c)
    assert b.upper >= s
    assert b.upper <= s * (1 + 1e-7) + 1e-12
    # The first-order Bernstein correction is also a valid (looser) bound.
    M = 64 * len(c)
    grid = float(np.max(np.abs(np.fft.fft(c, M))))
    assert bernstein_grid_bound(grid, len(c) - 1, M) >= s * (1 - 1e-12)
    # Two-sided Toeplitz: the lead does not change the symbol magnitude.
    T = Toeplitz(c, min(lead, len(c) - 1), 80)
    assert frequency_bound(T).upper >= sla.svdvals(T.to_dense())[0]


def test_never_monotonic_when_norm_at_least_one():
    # sup |T| slightly above 1 only near one frequency: the grid must not miss it.
    N = 400
    c = np.zeros(N)
    c[:3] = [0.5, 0.0, 0.5 + 1e-4]      # |T(e^jw)| = |0.5 + (0.5+1e-4) e^{-2jw}|, sup 1+1e-4
    T = CausalToeplitz(c)
    cert = certify(T, dense=False, lanczos=False)
    assert cert.upper >= 1.0
    assert cert.verdict != "monotonic"
    assert sla.svdvals(T.to_dense())[0] < 1 + 1e-4


# -- teaching case and verdicts ------------------------------------------------------------
def test_teaching_case_asymptotic_only():
    for N in (10, 200, 5000):
        c = np.zeros(N)
        c[:2] = [0.5, 10.0]
        cert = certify(CausalToeplitz(c))
        assert cert.rho == 0.5
        assert cert.verdict == "asymptotic only"
        assert cert.lower > 10.0
        assert cert.upper <= 10.5 * (1 + 1e-8)
    # Same matrix as a dense array: rho from the diagonal (triangular), exact.
    cert = certify(CausalToeplitz(c[:50]).to_dense())
    assert cert.spectral_radius["exact"] and cert.verdict == "asymptotic only"


def test_verdicts():
    N = 64
    assert certify(CausalToeplitz(0.3 * 0.5 ** np.arange(N))).verdict == "monotonic"
    div = certify(CausalToeplitz(np.r_[1.2, np.zeros(N - 1)]))
    assert div.verdict == "divergent"
    # Non-triangular dense with rho >= 1 proven by eigenvalues (symmetric: kappa(V) = 1).
    assert certify(np.diag([1.5, 0.2])).verdict == "divergent"
    # Opaque LinearOperator beyond the dense limit: no upper bound -> inconclusive unless
    # a witness proves ||T|| > 1.
    cert = certify(sp_aslinop(np.diag(np.full(30, 0.5))), dense=False)
    assert cert.verdict == "inconclusive" and math.isinf(cert.upper) and cert.rho == 0.5
    import scipy.sparse as sp
    big = sp_aslinop(sp.diags(np.r_[2.0, np.full(4999, 0.5)]))   # N > dense limit of rho
    cert = certify(big, dense=False)
    assert cert.verdict == "not monotonic" and cert.lower > 1.9
    assert math.isnan(cert.rho)
    assert decide(None, None, 0.9, 1.1)[0] == "inconclusive"
    assert decide(0.2, 0.3, 1.0, 1.2)[0] == "inconclusive"   # lower = 1 is not > 1


def test_borderline_norm_one_is_inconclusive_with_note():
    # T = beta (G G^T + beta I)^-1 with an ill-conditioned G: ||T||_2 = 1 to rounding.
    N = 120
    G = lift(ct.tf([1.0], [1.0, 2.0, 2.0, 1.0]), N, dt=0.01).to_dense()   # relative degree 3
    beta = 1e-4
    T = beta * np.linalg.inv(G @ G.T + beta * np.eye(N))
    cert = certify(T)
    assert cert.verdict == "inconclusive"
    assert cert.lower <= 1.0 <= cert.upper
    assert any("to within the rounding" in n for n in cert.notes)


def test_spectral_radius_methods():
    A = np.array([[0.5, 2.0], [0.0, 0.25]])
    r = spectral_radius(A)
    assert r.exact and r.value == 0.5
    r = spectral_radius(np.array([[0.0, 0.5], [0.5, 0.0]]))
    assert not r.exact and r.lower <= 0.5 <= r.upper and r.upper - r.lower < 1e-12
    # Nearly symmetric: from the symmetric part, the skew part added to the radius.
    rng = np.random.default_rng(0)
    S = rng.standard_normal((30, 30))
    S = S + S.T
    K = 1e-12 * rng.standard_normal((30, 30))
    r = spectral_radius(S + K - K.T)
    assert r.lower is None and r.upper >= max(abs(np.linalg.eigvals(S + K - K.T)))
    # Non-normal: eigenvalues with a first-order Bauer-Fike radius: an estimate, reported
    # but not an enclosure, so no verdict rests on it.
    A = np.array([[0.5, 3.0], [0.01, 0.2]])
    r = spectral_radius(A)
    # Characteristic polynomial z^2 - 0.7 z + (0.1 - 0.03): the larger root, by hand.
    true = (0.7 + np.sqrt(0.49 - 4 * 0.07)) / 2
    assert r.value == pytest.approx(true, rel=1e-12)
    assert r.lower is None and r.upper is None and "estimate" in r.method
    # Tridiagonal Toeplitz (a, b, b): eigenvalues a + 2 b cos(k pi / (N + 1)), k = 1..N.
    r = spectral_radius(Toeplitz([0.25, 0.5, 0.25], 1, 20))
    assert r.value == pytest.approx(0.5 + 0.5 * np.cos(np.pi / 21), rel=1e-13)


def test_certify_is_a_function_and_no_module_shadows_it():
    # v0.1 had a module and a function both called certify (the module was made callable);
    # now only the function exists, and no submodule import can rebind the name.
    import importlib.util
    import types

    import liftedilc.certification as pkg
    assert importlib.util.find_spec("liftedilc.certification.certify") is None
    assert isinstance(pkg.certify, types.FunctionType)
    assert pkg.certify is liftedilc.certify is certify
    T = CausalToeplitz([0.5, 0.1])
    assert pkg.certify(T).verdict == "monotonic"


# -- witnesses ----------------------------------------------------------------------------
def test_witness_is_recomputable_lower_bound():
    N = 256
    G = _plants(N)["lightly damped"]
    T = CausalToeplitz.identity(N) - G.as_causal() * 0.05
    w = sinusoid_witness(T)
    gen = w.generator
    from liftedilc.certification import rebuild_witness
    w2 = rebuild_witness(T, gen)
    assert w2.lower == w.lower and w2.vector is None   # stored as its generator only
    # The ratio is ||T v|| / ||v|| for the vector the generator describes, rebuilt here by
    # hand and applied with the dense matrix.
    t = np.arange(N)
    v = np.sin(np.pi * (t + 1) / (N + 1)) * np.cos(gen["omega"] * t + gen["phase"])
    A = T.to_dense()
    assert_allclose(w.ratio, np.linalg.norm(A @ v) / np.linalg.norm(v), rtol=1e-12)
    sigma = sla.svdvals(A)[0]
    assert 0 < w.lower <= sigma
    # A witness from the top singular vector (numpy's, not the certifier's) is tight.
    dense_top = np.linalg.svd(A)[2][0]
    wd = witness_from_vector(A, dense_top)
    assert wd.lower <= sigma <= wd.ratio * (1 + 1e-13)
    assert sigma - wd.lower < 1e-12 * sigma


def test_witness_ratio_against_time_domain_simulation():
    # The witness ratio ||T v|| / ||v|| equals the response of T's state-space model to v,
    # simulated sample by sample by python-control (a reference outside the Toeplitz code).
    N = 400
    G = _plants(N)["unstable plant in a loop"]
    T = CausalToeplitz.identity(N) - G.as_causal() * 0.5
    cert = certify(T, dense=False, lanczos=False)
    gen = cert.witness["generator"]
    from liftedilc.certification import sinusoid
    v = sinusoid(N, gen["omega"], gen["phase"])
    r = T.realization
    sys = ct.ss(r.A, r.B, r.C, r.D, G.dt)
    y = ct.forced_response(sys, T=G.dt * np.arange(N), U=v).outputs
    assert_allclose(np.linalg.norm(y), cert.witness["ratio"], rtol=1e-9)
    assert cert.lower <= cert.witness["ratio"]


def test_witness_at_large_N_is_tight():
    N = 200_000
    a = 0.9
    c = (1 - a) * a ** np.arange(N)         # low-pass, sup = 1 at w = 0
    T = CausalToeplitz(1.5 * c, realization=realization(a, 1.0, 1.5 * (1 - a) * a,
                                                        1.5 * (1 - a)))
    cert = certify(T)
    assert cert.verdict == "asymptotic only"       # t0 = 0.15, sup = 1.5
    assert (cert.upper - cert.lower) / cert.upper < 1e-6
    assert cert.upper >= 1.5 * (1 - 1e-12)


# -- ultimate bound -----------------------------------------------------------------------
def test_ultimate_bound_dominates_the_recursion():
    N, K = 120, 25
    rng = np.random.default_rng(3)
    G = _plants(N)["stable"]
    T = CausalToeplitz.identity(N) - G.as_causal() * (0.5 / float(np.sum(np.abs(G.column))))
    cert = certify(T)
    assert cert.verdict == "monotonic"
    F = G.as_causal()
    t = np.arange(N) * 1e-3
    d = np.array([0.01 * k + 0.001 * k * np.exp(-2 * t - 1.4 * k) * np.sin(2 * t - k)
                  for k in range(K + 1)])
    S = forcing_bound(F, d)
    S_norm = forcing_bound(F, d, method="norm")
    assert S_norm >= S
    e = rng.standard_normal(N)
    bound = ultimate_bound(cert.upper, S, float(np.linalg.norm(e)), K)
    norms = [np.linalg.norm(e)]
    Fd = F.to_dense()
    for k in range(1, K + 1):
        e = T.matvec(e) + Fd @ (d[k] - d[k - 1])
        norms.append(np.linalg.norm(e))
    assert np.all(np.array(norms) <= bound * (1 + 1e-12))
    side = compare_ultimate_bounds(cert.upper, {"classical": S, "composite": S / 100}, 1.0, K)
    assert side.limits["composite"] == pytest.approx(side.limits["classical"] / 100)
    assert_allclose(ultimate_bound(1.0, 0.5, 2.0, 3), [2.0, 2.5, 3.0, 3.5])


# -- bad input ----------------------------------------------------------------------------
def test_bad_input():
    with pytest.raises(SystemTypeError, match="T must be"):
        certify("not an operator")
    with pytest.raises(DimensionError, match="square"):
        certify(np.ones((2, 3)))
    with pytest.raises(InvalidChoiceError, match="dense must be"):
        certify(CausalToeplitz([0.5]), dense="yes")
    with pytest.raises(UnstableLoopError, match="not stable"):
        realization_tail_bound(realization(1.1, 1.0, 1.0, 0.0), 10)
    with pytest.raises(UnstableLoopError):
        certify(CausalToeplitz(1.1 ** np.arange(5), realization=realization(1.1, 1, 1.1, 1)),
                sup=True)
    with pytest.raises(DimensionError, match="disturbances"):
        forcing_bound(np.eye(3), np.ones((1, 3)))
    with pytest.raises(SystemTypeError, match="realization"):
        sup_bound(CausalToeplitz([1.0, 0.5]))
    with pytest.raises(NonFiniteError):
        certify(np.array([[np.nan]]))
    # Unstable realization: the certificate notes that no N-independent bound exists.
    # (evidence="all": at this N the dense bound decides, and the default skips the sup.)
    cert = certify(CausalToeplitz(0.5 * 1.1 ** np.arange(8),
                                  realization=realization(1.1, 1, 0.55, 0.5)), evidence="all")
    assert cert.sup is None and any("no N-independent bound" in n for n in cert.notes)


def test_proven_norm_bound_settles_rho_without_an_eigenvalue_solver():
    # A contractive two-sided (zero-phase) map: ||T||_2 < 1 proves rho < 1, so no O(N^3)
    # eigenvalue problem is solved; the enclosure is the norm bound itself.
    from liftedilc import certify
    from liftedilc.certification.certificate import verify_certificate

    T = Toeplitz([0.1, 0.3, 0.1], lead=1, N=1500)
    cert = certify(T)
    assert cert.verdict == "monotonic"
    assert cert.spectral_radius["upper"] == cert.upper < 1
    assert "not computed" in cert.spectral_radius["method"]
    # Tridiagonal Toeplitz (a, b, b): eigenvalues a + 2 b cos(k pi / (N + 1)), k = 1..N.
    rho = 0.3 + 0.2 * np.cos(np.pi / 1501)
    assert rho <= cert.spectral_radius["upper"]
    assert verify_certificate(cert.to_dict())


def test_operators_that_used_to_crash_the_certifier():
    # lead beyond the taps (a pure advance), Lanczos requested: FFT long enough for the lead.
    T = Toeplitz([0.5, 0.25, 0.1], lead=5, N=12)
    cert = certify(T, dense=False, lanczos=True)
    dense = np.linalg.norm(T.to_dense(), 2)
    assert cert.lower <= dense * (1 + 1e-12) and dense <= cert.upper
    one = certify(np.array([[0.5]]), lanczos=True)
    assert one.verdict == "monotonic" and one.lower <= 0.5 <= one.upper


def test_bad_operators_are_one_clear_error():
    from scipy.sparse.linalg import aslinearoperator

    from liftedilc.errors import DimensionError, SystemTypeError

    with pytest.raises(SystemTypeError, match="must be real, got complex"):
        certify(np.eye(3) * 1j)
    with pytest.raises(SystemTypeError, match="real operator"):
        certify(aslinearoperator(np.diag([2j, 0.1])))
    with pytest.raises(DimensionError, match="at least one row"):
        certify(np.ones((0, 0)))
    with pytest.raises(ParameterError, match="grid_rtol must be > 0"):
        certify(np.eye(2), grid_rtol=-1.0)


@pytest.mark.parametrize("case", ["random", "toeplitz cluster", "identity", "rank one",
                                  "zero", "scaled up"])
def test_dense_witness_vector_reaches_the_top_singular_value(case):
    """norm_dense computes the singular values only; its witness vector (inverse iteration)
    against numpy's full SVD: ||A v|| = s_1 to rounding, also for clustered tops."""
    from liftedilc.certification import norm_dense

    rng = np.random.default_rng(11)
    n = 300
    A = {"random": rng.standard_normal((n, n)),
         "toeplitz cluster": (np.eye(n) - 0.5 * sla.toeplitz(
             0.1 * 0.9 ** np.arange(n), np.zeros(n))),
         "identity": np.eye(n), "rank one": np.outer(rng.random(n), rng.random(n)),
         "zero": np.zeros((n, n)), "scaled up": 1e200 * rng.standard_normal((n, n))}[case]
    r = norm_dense(A)
    s = np.linalg.svd(A, compute_uv=False)
    assert r.value == pytest.approx(s[0], rel=1e-13, abs=0)
    assert r.upper >= s[0]
    assert np.linalg.norm(r.vector) == pytest.approx(1.0, rel=1e-12)
    assert np.linalg.norm((A / max(s[0], 1e-300)) @ r.vector) >= (1 - 1e-12) * (s[0] > 0)
    if case == "toeplitz cluster":
        assert s[0] - s[1] < 1e-6 * s[0]          # the case Krylov methods stall on
    cert = certify(A, store_inputs=False)
    assert cert.lower == pytest.approx(s[0], rel=1e-12, abs=1e-300)


def test_a_near_exact_inverse_design_is_bracketed_not_refused():
    """``Q (I - L G)`` with ``L`` within 1e-9 of ``G``'s inverse: ``||T_u|| ~ 1e-9`` formed by
    cancelling O(1) terms. The rounding of the formed map is relative to the filters' scale,
    not to the tiny norm; before the allowance for it, the dense upper bound fell 3e-17
    below the exact norm and certify refused its own certificate as self-contradictory."""
    import control as ct

    from liftedilc import lift
    from liftedilc.laws.q_filtered import QFilteredLaw

    N, d = 20, 1e-9
    law = QFilteredLaw([2.0, -1.0 + d], 0, N, Q=ct.tf([0.3, 0.0], [1.0, -0.7], 1.0))
    T = law.trial_maps(lift(ct.tf([0.5], [1.0, -0.5], 1.0), N)).input
    cert = certify(T)
    # Without cancellation: L G = I + d z^-1 G, so T_u = -d Q z^-1 G (lower-triangular
    # Toeplitz sections compose exactly), with q_k = 0.3 0.7^k and g_k = 0.5^(k+1).
    k = np.arange(N)
    lower_toeplitz = np.vectorize(lambda i, j, c: c[i - j] if i >= j else 0.0,
                                  excluded={2})
    Qm = lower_toeplitz(*np.meshgrid(k, k, indexing="ij"), 0.3 * 0.7 ** k)
    Gm = lower_toeplitz(*np.meshgrid(k, k, indexing="ij"), 0.5 ** (k + 1))
    exact = d * np.linalg.norm(Qm @ np.eye(N, k=-1) @ Gm, 2)
    assert cert.verdict == "monotonic"
    assert cert.lower <= exact <= cert.upper
    assert cert.upper - cert.lower < 1e-2 * exact
