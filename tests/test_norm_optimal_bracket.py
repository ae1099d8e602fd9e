"""A norm-optimal certificate's bracket holds the norm of the *exact* map the law defines.

The error map of a ``wu = 0`` law is ``T_e = wdu (we G G^T + wdu I)^-1``, so ``||T_e||_2 =
f(s_min(G))`` with ``f(s) = wdu / (we s^2 + wdu)`` (``T_u`` the same over the columns; ``wu
> 0``: ``w = wdu + wu`` in the denominator). The formed matrix errs by its construction
(the solve, the cancellation of ``I - G L_e``, the SVD): a bracket of the matrix alone
missed the exact norm (cases below). ``certify_norm_optimal`` widens it by a proven
enclosure of ``f(s_min(G))``.

Independent reference: ``s_min(G)`` in long double (64-bit mantissa, ``eps_ld = 1.08e-19``,
2048 times finer than float64), by Householder bidiagonalization and bisection on the
bidiagonal's Golub-Kahan tridiagonal (Sturm counts), none of which the code under test
uses. Its error bound ``delta_ref``: the bidiagonalization is backward stable (the computed
``B`` is exactly ``U^T (G + dG) V`` with orthogonal ``U, V`` and ``||dG||_F <= c n^2
eps_ld ||G||_F`` for a small constant; Higham, Accuracy and Stability, Sec. 19.3-19.4:
``2n`` reflectors of ``gamma_cn`` each; ``c = 8`` taken), so Weyl puts ``s_min(G)`` within
``||dG||_2`` of ``s_min(B)``; bisection with Sturm counts determines the bidiagonal's
singular values to relative ``O(n eps_ld)`` (Demmel & Kahan 1990: relative perturbations of
a bidiagonal's entries move its singular values relatively by at most their sum). The
reference interval ``[f(s_ref + delta_ref), f(s_ref - delta_ref)]`` must lie inside the
certified bracket; a bracket that *excludes* it is wrong beyond doubt. For the integrator
(the slowest first-order plant: ``G`` all ones below the diagonal) the singular values
are known in closed form, ``1 / (2 sin((2k - 1) pi / (4N + 2)))``, which also checks the
reference.
"""

from __future__ import annotations

import functools

import control as ct
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from liftedilc import NormOptimalLaw, lift
from liftedilc.certification import (
    certify,
    certify_norm_optimal,
    operator_record,
    verify_certificate,
)
from liftedilc.errors import DimensionError
from liftedilc.operators.base import DenseOperator

LD = np.longdouble
EPS_LD = float(np.finfo(LD).eps)


# -- the long-double reference ------------------------------------------------------------
def _bidiagonal_ld(G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Diagonal and superdiagonal (moduli) of a Householder bidiagonalization, long double."""
    A = np.array(G, dtype=LD)
    n = A.shape[0]
    d = np.zeros(n, dtype=LD)
    e = np.zeros(max(n - 1, 0), dtype=LD)
    for k in range(n):
        for side in ("left", "right"):
            if side == "right" and k == n - 1:
                break
            x = A[k:, k].copy() if side == "left" else A[k, k + 1:].copy()
            alpha = np.sqrt(np.sum(x * x))
            if alpha == 0:
                continue
            v = x
            v[0] -= -alpha if x[0] > 0 else alpha
            vv = np.sum(v * v)
            if vv == 0:
                continue
            if side == "left":
                A[k:, k:] -= np.outer(v, (v @ A[k:, k:]) * (LD(2) / vv))
            else:
                A[k:, k + 1:] -= np.outer((A[k:, k + 1:] @ v) * (LD(2) / vv), v)
        d[k] = A[k, k]
        if k < n - 1:
            e[k] = A[k, k + 1]
    return np.abs(d), np.abs(e)


def _below(off2: np.ndarray, x) -> int:
    """Eigenvalues below ``x`` of the zero-diagonal tridiagonal with squared off-diagonals
    ``off2`` (LDL^T Sturm count)."""
    q, tiny = -x, LD("1e-4900")
    count = int(q < 0)
    for b2 in off2:
        q = -x - b2 / (q if q != 0 else -tiny)
        count += int(q < 0)
    return count


def _smin_ld(G: np.ndarray) -> tuple[float, float]:
    """``(s_min(G), delta_ref)`` in long double (module docstring)."""
    n = G.shape[0]
    d, e = _bidiagonal_ld(G)
    off = np.empty(2 * n - 1, dtype=LD)
    off[0::2], off[1::2] = d, e
    off2 = off * off
    # The 2n x 2n Golub-Kahan matrix has eigenvalues +-s_i: n of them below any x > 0,
    # plus the s_i below x. Geometric bisection: s_min may be 1e-30 (a sampling zero).
    lo, hi = LD("1e-4900"), np.sqrt(np.sum(off2)) * LD(1.01) + LD("1e-4000")
    if _below(off2, lo) > n:
        s = LD(0)
    else:
        while hi - lo > 4 * LD(EPS_LD) * hi:
            mid = np.sqrt(lo * hi)
            lo, hi = (lo, mid) if _below(off2, mid) > n else (mid, hi)
        s = hi
    delta = 8 * n * n * EPS_LD * float(np.linalg.norm(G)) + 16 * n * EPS_LD * float(s)
    return float(s), delta


def _integrator(N: int) -> tuple[np.ndarray, float, float]:
    """The lifted integrator ``1 / (z - 1)`` (ones below and on the diagonal) and its
    ``s_min`` in closed form (``k = N``), evaluated in long double."""
    s = 1 / (2 * np.sin(LD(2 * N - 1) * LD(np.pi) / LD(4 * N + 2)))
    return np.tril(np.ones((N, N))), float(s), 4 * EPS_LD * float(s)


def _exact_interval(s: float, delta: float, we: float, wdu: float, wu: float
                    ) -> tuple[float, float]:
    """``f`` over ``[s - delta, s + delta]`` in long double (``f`` decreasing)."""
    def f(x):
        return float(LD(wdu) / (LD(we) * LD(x) ** 2 + LD(wdu) + LD(wu)))
    return f(s + delta), f(max(s - delta, 0.0))


# -- the plants ---------------------------------------------------------------------------
def _slow(N: int):
    return lift(ct.tf([0.01], [1, -0.99], 1.0), N)


def _sampling_zero(N: int, z: float = -1.02):
    # A zero at z (outside the unit circle: s_min(G) falls like |z|^-N), poles 0.6 +- 0.37j.
    return lift(ct.tf([1, -z], [1, -1.2, 0.5], 1.0), N)


def _stabilized(N: int):
    # 1 / (z - 1.05) is open-loop unstable; a proportional loop k = 0.5 puts its pole at 0.55.
    return lift(ct.feedback(0.5 * ct.tf([1], [1, -1.05], 1.0), 1), N)


PLANTS = {"slow first order": (_slow, 150), "sampling zero near -1": (_sampling_zero, 60),
          "sampling zero -1.1": (lambda N: _sampling_zero(N, -1.1), 100),
          "stabilized unstable": (_stabilized, 120)}


@functools.cache
def _plant(name: str, N: int | None = None):
    make, n = PLANTS[name]
    G = make(n if N is None else N)
    Gd = G.to_dense()
    return G, Gd, _smin_ld(Gd)


def _contains(cert, lo: float, hi: float) -> bool:
    return cert.lower <= lo and hi <= cert.upper


def _excludes(cert, lo: float, hi: float) -> bool:
    return cert.upper < lo or cert.lower > hi


RATIOS = (1e-14, 1e-10, 1e-6, 1e-3, 1.0, 1e3, 1e5, 3e5, 1e6)


# -- tests --------------------------------------------------------------------------------
def test_reference_matches_the_closed_form():
    # The long-double route against the integrator's closed form, to its own bound.
    G, s, _ = _integrator(80)
    s_ref, delta = _smin_ld(G)
    assert abs(s_ref - s) <= delta
    assert delta < 1e-12 * s


@pytest.mark.parametrize("name", sorted(PLANTS))
@pytest.mark.parametrize("ratio", RATIOS)
def test_error_map_bracket_holds_the_exact_norm(name, ratio):
    G, Gd, (s, delta) = _plant(name)
    law = NormOptimalLaw(G, we=ratio, wdu=1.0)
    lo, hi = _exact_interval(s, delta, ratio, 1.0, 0.0)
    cert = certify_norm_optimal(law)
    assert _contains(cert, lo, hi), (cert.lower, cert.upper, lo, hi)
    # The matrix certified is the law's map bit for bit (the operator hash is of its data).
    assert cert.operator["sha256"] == operator_record(law.trial_maps(G).error)["sha256"]
    enc = cert.norm["exact_map"]
    assert enc["lower"] <= lo and hi <= enc["upper"]
    if cert.verdict == "monotonic":
        assert hi < 1.0


@pytest.mark.parametrize("name", ["slow first order", "sampling zero -1.1"])
@pytest.mark.parametrize("ratio,wu", [(1e-6, 0.0), (1e3, 0.0), (1e5, 0.0), (1e3, 0.3),
                                      (1e5, 1e-4), (1.0, 2.0)])
def test_input_map_and_wu_maps_hold_the_exact_norm(name, ratio, wu):
    G, _, (s, delta) = _plant(name)
    law = NormOptimalLaw(G, we=ratio, wdu=1.0, wu=wu)
    lo, hi = _exact_interval(s, delta, ratio, 1.0, wu)
    for space in ("error", "input"):
        cert = certify_norm_optimal(law, space=space)
        assert _contains(cert, lo, hi), (space, cert.lower, cert.upper, lo, hi)


# (plant, N, we ||G||^2 / wdu) where the matrix's own bracket (certify of
# trial_maps(G).error, the only certificate before certify_norm_optimal) excludes the
# exact norm: the solve route (we ||G||^2 / wdu < NORM_OPTIMAL_SVD_COND) errs by ~cond eps
# against an allowance of 10 N eps. The first claims ||T_e|| <= 0.694111741420599 while
# the exact norm is above 0.69411174142153: "upper < 1: monotonic" on an upper bound the
# exact norm exceeds.
EXCLUDED = [("sampling zero near -1", 30, 1e5), ("sampling zero near -1", 30, 3e5),
            ("sampling zero near -1", 30, 9e5), ("sampling zero -1.1", 30, 3e5),
            ("stabilized unstable", 60, 1.23e5), ("stabilized unstable", 60, 3.7e5)]


@pytest.mark.parametrize("name,N,cond", EXCLUDED)
def test_the_matrix_bracket_alone_excludes_the_exact_norm_and_the_new_one_holds_it(
        name, N, cond):
    G, Gd, (s, delta) = _plant(name, N)
    we = cond / np.linalg.norm(Gd, 2) ** 2
    law = NormOptimalLaw(G, we=we, wdu=1.0)
    lo, hi = _exact_interval(s, delta, we, 1.0, 0.0)
    old = certify(law.trial_maps(G).error)          # the certificate of before
    assert _excludes(old, lo, hi), (old.lower, old.upper, lo, hi)
    assert "exact_map" not in old.norm
    new = certify_norm_optimal(law)
    assert _contains(new, lo, hi)
    assert new.verdict == old.verdict == "monotonic"


@pytest.mark.parametrize("N", [60, 300])
@pytest.mark.parametrize("ratio", [1e-14, 1e-6, 1.0, 1e3, 1e6])
def test_integrator_over_a_long_trial_against_the_closed_form(N, ratio):
    Gd, s, delta = _integrator(N)
    law = NormOptimalLaw(DenseOperator(Gd), we=ratio, wdu=1.0)
    lo, hi = _exact_interval(s, delta, ratio, 1.0, 0.0)
    for space in ("error", "input"):
        assert _contains(certify_norm_optimal(law, space=space), lo, hi)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(pole=st.floats(-0.9, 0.995), zero=st.floats(-2.0, 2.0), N=st.integers(4, 50),
       log_ratio=st.floats(-14.0, 6.0), wu=st.sampled_from([0.0, 1e-3, 0.5]),
       space=st.sampled_from(["error", "input"]))
def test_random_plants_and_weights(pole, zero, N, log_ratio, wu, space):
    assume(abs(pole - zero) > 1e-3)            # no cancellation: a genuine second tap
    G = lift(ct.tf([1, -zero], [1, -pole], 1.0), N)
    Gd = G.to_dense()
    assume(np.all(np.isfinite(Gd)))
    s, delta = _smin_ld(Gd)
    ratio = 10.0**log_ratio
    lo, hi = _exact_interval(s, delta, ratio, 1.0, wu)
    cert = certify_norm_optimal(NormOptimalLaw(G, we=ratio, wdu=1.0, wu=wu), space=space)
    assert _contains(cert, lo, hi), (cert.lower, cert.upper, lo, hi)
    assert cert.spectral_radius["upper"] is None or cert.spectral_radius["upper"] >= lo


def test_exact_zero_singular_value_is_never_monotonic():
    # A wide block plant (1 output, 2 inputs): G^T G is singular, so ||T_u||_2 = 1 exactly
    # for wu = 0 and 1 / (1 + wu) for wdu = 1.
    rng = np.random.default_rng(1)
    N = 20
    Gd = np.zeros((N, 2 * N))
    for i in range(N):
        Gd[i, : 2 * (i + 1)] = rng.standard_normal(2 * (i + 1))
    G = DenseOperator(Gd, blocks=(1, 2))
    cert = certify_norm_optimal(NormOptimalLaw(G, we=1e4, wdu=1.0), space="input")
    assert cert.lower <= 1.0 <= cert.upper and cert.verdict != "monotonic"
    assert cert.norm["exact_map"]["lower"] == cert.norm["exact_map"]["upper"] == 1.0
    enc = NormOptimalLaw(G, we=1e4, wdu=1.0, wu=0.25).norm_enclosure(space="input")
    assert enc.lower <= 0.8 <= enc.upper and enc.upper - enc.lower < 1e-13
    # Its error map (N x N, s_min over the rows) is bounded by Weyl as a square one.
    s = np.linalg.svd(Gd, compute_uv=False).min()
    e = NormOptimalLaw(G, we=1e4, wdu=1.0).norm_enclosure()
    assert e.lower <= 1 / (1e4 * s**2 + 1) <= e.upper


def test_the_certificate_verifies_and_a_tampered_enclosure_does_not():
    G, _, _ = _plant("sampling zero near -1")
    cert = certify_norm_optimal(NormOptimalLaw(G, we=10.0, wdu=1.0))
    assert verify_certificate(cert.to_json())
    assert any("exact map" in n for n in cert.notes)
    d = cert.to_dict()
    d["norm"]["exact_map"]["upper"] = d["norm"]["exact_map"]["lower"]
    names = [m[0] for m in verify_certificate(d).mismatches]
    assert "norm.exact_map.upper" in names


def test_a_certificate_without_the_field_is_of_the_matrix_as_before():
    # What old certificates hold: no exact_map; they verify by the old computation.
    G, _, _ = _plant("slow first order")
    T = NormOptimalLaw(G, we=1e3, wdu=1.0).trial_maps(G).error
    cert = certify(T)
    assert "exact_map" not in cert.norm and verify_certificate(cert.to_json())


def test_an_enclosure_of_another_map_size_is_refused():
    G, _, _ = _plant("slow first order")
    enc = NormOptimalLaw(G, we=1.0, wdu=1.0).norm_enclosure()
    with pytest.raises(DimensionError):
        certify(np.eye(10) * 0.5, exact_norm=enc)


def test_unproven_maps_say_so():
    G, _, _ = _plant("slow first order")
    other = _slow(150) * 1.01
    cert = certify_norm_optimal(NormOptimalLaw(G, we=1.0, wdu=1.0), other)
    assert "exact_map" not in cert.norm
    assert any("no enclosure of the law's exact map is proven" in n for n in cert.notes)
    assert NormOptimalLaw(G, we=1.0, wdu=1.0).norm_enclosure(other) is None
    matrix = NormOptimalLaw(G, we=[[2.0]], wdu=[[1.0]])       # weight matrices
    cert = certify_norm_optimal(matrix)
    assert "exact_map" not in cert.norm and matrix.norm_enclosure() is None
    assert any("(matrix weights:" in n for n in cert.notes)
