"""Convergence certificates for trial-to-trial maps ``e_k = T e_{k-1} (+ forcing)``.

Three questions, three kinds of evidence:

* **asymptotic** convergence, ``rho(T) < 1``. For a causal (lower-triangular) Toeplitz
  ``T`` every eigenvalue equals the diagonal ``t0``, so ``rho = |t0|`` *exactly*. That is
  also why it is nearly useless: for ``T = I - G L`` the diagonal is ``1 - h1 l0``, and a
  ZOH-sampled plant of relative degree 3 has ``h1 = ki Ts^3 / (6 m Ls)`` (6.5e-13 m/V for
  the AMB at Ts = 1e-5 s), so ``rho = 1 - 3e-13`` says nothing about the transient: the
  error can grow by orders of magnitude for thousands of trials before the ``rho``-rate
  takes over. The teaching case ``t0 = 0.5, t1 = 10`` has ``rho = 0.5`` and ``||T||_2``
  near 10.5: classified ``asymptotic only``.
* **monotonic** convergence in the 2-norm, ``||T||_2 < 1``. Proven by a rigorous *upper*
  bound below 1. Refuted by a *witness*: a vector ``v`` with ``||T v|| > ||v||``, whose
  recomputed ratio minus its rounding allowance is a rigorous *lower* bound.
* **N-independent** monotonicity: for a causal Toeplitz ``T`` from a stable filter,
  ``||T_N||_2 <= sup_w |T(e^{jw})|`` for every ``N``.

How the bounds are obtained
---------------------------
*Dense* (the reference): ``scipy.linalg.svd``. The computed largest singular value
``s`` of a backward-stable SVD is the exact one of ``T + E`` with ``||E||_2 <= p(N) eps
||T||_2`` (LAPACK Users' Guide, Sec. 4.9: ``p(N)`` a modestly growing function of N); by
Weyl's inequality ``|s - sigma_max| <= ||E||_2``. We take ``p(N) = DENSE_SVD_FACTOR * N``
(``dense_factor``), and since ``||T||_2 <= s + ||E||_2`` the allowance is ``p eps s / (1 -
p eps)``: ``s + allowance`` is an upper bound and the top right singular vector a witness.

*Frequency bound* (causal Toeplitz, O(N + M log M)): ``||T_N||_2 <= sup_w |p_N(w)|``,
``p_N(w) = sum_{k<N} c_k e^{-jkw}`` (``T_N`` is a finite section of the Laurent operator
of ``p_N``). Split ``p_N = p_n + tail`` with ``|tail| <= sum_{k>=n} |c_k|`` (the stored
column, summed exactly up to rounding), evaluate ``p_n, p_n', p_n''`` on ``M`` grid points
by FFT, and bound ``f = |p_n|^2`` on each grid cell ``[w_i - pi/M, w_i + pi/M]`` by the
maximum of its second-order Taylor polynomial plus the remainder ``(pi/M)^3 / 6 *
||f'''||_inf``. ``||f'''||`` is bounded through ``f''' = 2 Re(p''' conj(p) + 3 p''
conj(p'))`` with ``||p^(m)||_inf <= min(sum k^m |c_k|, d^m ||p||_inf)`` (the coefficient
moments, and Bernstein's inequality ``||p'|| <= d ||p||`` for trigonometric polynomials of
degree ``d = n - 1``; Bernstein 1912, see Zygmund, *Trigonometric Series*, Ch. X). The
cubic remainder makes the grid correction ``O((d/M)^3)`` instead of the first-order
``max_grid / (1 - d pi / M)`` of the plain Bernstein argument (kept as
:func:`bernstein_grid_bound`). FFT rounding is bounded by Higham, *Accuracy and Stability
of Numerical Algorithms* (2002), Thm. 24.2: ``||fl(F x) - F x||_2 <= log2(M) eta / (1 -
log2(M) eta) ||F x||_2``, ``eta = mu + gamma_4 (sqrt 2 + mu)``, with twiddle error
``mu = eps`` and a safety factor ``FFT_ROUNDING_FACTOR``; ``||F x||_2 = sqrt(M) ||x||_2``.

*N-independent bound* (causal Toeplitz with a stable realization ``(A, B, C, D)``): the same
polynomial bound on ``n`` Markov parameters plus a bound on the l1 norm of the impulse
response tail ``sum_{k>=n} |C A^{k-1} B|``. With ``q = ||A^k0||_2 < 1`` (found by repeated
squaring of the diagonally balanced ``A``, an exact similarity), writing ``k - n = m k0 +
r``: ``sum_{k>=n} |C A^{k-1} B| <= (sum_{r<k0} ||C A^r||_2) ||A^{n-1} B||_2 / (1 - q)``. A
safety factor ``TAIL_SAFETY`` covers the rounding of the matrix powers, and the rounding of
the ``n`` Markov parameters is covered by the allowance ``MARKOV_ROUNDING_FACTOR * n *
order * eps * sum |c_k|`` (an allowance, not a proof; the finite-N bound above does not
depend on it).

*Witness* (lower bound): the dense top singular vector (small ``N``), a Lanczos Ritz
vector of ``T^T T`` (moderate ``N``), or, for long trials, a sine-windowed sinusoid at the
peak frequency ``v_t = sin(pi (t+1)/(N+1)) cos(w t + phi)`` (optionally refined by power
iterations). Lanczos slows down as ``N`` grows (the top singular values cluster), so large
``N`` is certified by the bracket (rigorous upper bound, witness lower bound), not by
iterating to convergence. The lower bound is the recomputed ``||T v|| / ||v||`` minus a
rounding allowance; for causal Toeplitz operators the matvec uses the first ``n`` taps and
subtracts ``sum_{k>=n} |c_k|`` (``||T_N - T_n||_2`` is at most that).

Verdicts (:data:`VERDICTS`): ``monotonic`` (upper bound < 1), ``divergent`` (``rho >= 1``
proven), ``asymptotic only`` (``rho < 1`` proven and witness lower bound > 1), ``not
monotonic`` (witness lower bound > 1, ``rho`` not decided), ``inconclusive`` (the bounds
straddle 1). A verdict is never given on an estimate alone.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np
import scipy.fft
import scipy.linalg as sla
import scipy.signal as sig
from scipy.sparse.linalg import LinearOperator

from liftedilc._validate import as_int, as_positive, as_vector, check_choice
from liftedilc.errors import DimensionError, SystemTypeError, UnstableLoopError
from liftedilc.operators.statespace import Realization
from liftedilc.operators.toeplitz import CausalToeplitz, Toeplitz, to_dense

#: Machine epsilon of float64 and the unit roundoff ``u = eps / 2``.
EPS = float(np.finfo(float).eps)
UNIT_ROUNDOFF = EPS / 2

#: Verdict names.
VERDICTS = ("monotonic", "not monotonic", "asymptotic only", "divergent", "inconclusive")

#: Allowance factor of the dense SVD: ``|s_computed - sigma_max| <= factor * N * eps * ||T||_2``.
DENSE_SVD_FACTOR = 10.0

#: Safety factor on Higham's FFT error bound (pocketfft mixes radices; Thm. 24.2 is radix 2).
FFT_ROUNDING_FACTOR = 10.0

#: Safety factor on the realization tail bound (covers rounding in the matrix powers).
TAIL_SAFETY = 2.0

#: Rounding allowance of Markov parameters computed from a realization (per tap and state).
MARKOV_ROUNDING_FACTOR = 8.0

#: Truncation: taps beyond ``n`` are dropped once their l1 norm is below ``tail_rtol *
#: ||c||_2`` (``||c||_2 <= sup |p|``, so the tail adds at most this relative amount).
TAIL_RTOL = 1e-10

#: Target relative size of the grid remainder (relative to ``max |p|^2`` on the grid).
GRID_RTOL = 1e-9

#: Largest FFT grid of the frequency bound (the bound stays rigorous when capped, only looser).
MAX_GRID = 2**22

#: Largest number of taps kept by the frequency bound (longer columns: the tail is added).
MAX_TAPS = 2**20

#: Arrays with ``||A - A^T||_F <= NEAR_SYMMETRIC_RTOL ||A||_F`` get their spectral radius
#: from the symmetric part (see :func:`spectral_radius`).
NEAR_SYMMETRIC_RTOL = 1e-10

#: An inconclusive bracket narrower than this (relative) gets a note: ``||T||_2`` is 1 to
#: within rounding.
BORDERLINE_RTOL = 1e-9

#: ``dense="auto"`` computes the dense SVD up to this N.
DENSE_AUTO_MAX_N = 1000

#: ``lanczos="auto"`` runs Lanczos on ``T^T T`` up to this N.
LANCZOS_AUTO_MAX_N = 20000

#: Lanczos stops when the top Ritz value changes by less than this relative amount over
#: 10 steps (the error is then a few times smaller than ``rtol``, measured).
LANCZOS_RTOL = 1e-12

#: Maximum Lanczos steps.
LANCZOS_MAXITER = 600

#: Power iterations applied to the windowed-sinusoid witness. Default 0: each costs two
#: matvecs and gains little, because the top singular values of a long Toeplitz section
#: cluster (measured at N = 1e6: 1.1927372e-09 -> 1.1927329e-09 relative gap after 2).
POWER_ITERATIONS = 0

#: Relative accuracy assumed for the matvec of an opaque LinearOperator (its witness
#: lower bound is rigorous only if the operator is at least that accurate).
MATVEC_RTOL = 1e-12


# -----------------------------------------------------------------------------------------
# result objects
# -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SpectralRadius:
    """Spectral radius with an enclosure ``[lower, upper]`` (``None`` when unknown).

    ``exact`` is True for triangular operators (``rho = max |diagonal|``).
    """

    value: float
    lower: float | None
    upper: float | None
    method: str
    exact: bool

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class FrequencyBound:
    """Rigorous upper bound on ``sup_w |p(w)|`` for a (truncated) impulse response.

    Attributes
    ----------
    upper : float
        The bound: ``poly_upper + tail``.
    poly_upper : float
        Bound on ``sup |p_n|`` (grid maximum plus Taylor remainder plus FFT rounding).
    grid_max : float
        ``max |p_n|`` on the grid (an estimate, not a bound).
    omega_peak : float
        Frequency (rad/sample, in ``[0, pi]``) of the largest cell bound.
    n_taps, grid_size : int
        Taps kept and FFT grid size ``M``.
    tail : float
        Bound on the l1 norm of the dropped taps (zero when nothing was dropped).
    remainder, rounding : float
        Taylor remainder and FFT rounding terms (in ``|p|^2`` units).
    all_N : bool
        True when the bound holds for every trial length (from a realization).
    """

    upper: float
    poly_upper: float
    grid_max: float
    omega_peak: float
    n_taps: int
    grid_size: int
    tail: float
    remainder: float
    rounding: float
    all_N: bool
    method: str

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Witness:
    """A vector ``v`` with the rigorous lower bound ``||T|| >= ||T v|| / ||v|| - allowance``.

    ``generator`` rebuilds ``v`` (kind ``"sinusoid"``: frequency, phase, window, power
    iterations, taps; kinds ``"singular_vector"`` and ``"lanczos"``: the vector is stored).
    """

    lower: float
    ratio: float
    allowance: float
    method: str
    generator: dict
    vector: np.ndarray | None = field(default=None, repr=False, compare=False)

    def to_dict(self, *, include_vector: bool = True) -> dict:
        out = {"lower": self.lower, "ratio": self.ratio, "allowance": self.allowance,
               "method": self.method, "generator": dict(self.generator)}
        if include_vector and self.vector is not None:
            out["vector"] = self.vector
        return out


@dataclass(frozen=True)
class DenseNorm:
    """Dense SVD: computed ``value`` and the rigorous ``upper = value + tolerance``."""

    value: float
    upper: float
    tolerance: float
    vector: np.ndarray = field(repr=False, compare=False)
    singular_values: np.ndarray = field(repr=False, compare=False)


@dataclass(frozen=True)
class LanczosNorm:
    """Matrix-free estimate of ``||T||_2`` (top Ritz value of ``T^T T``), not a bound."""

    value: float
    iterations: int
    vector: np.ndarray = field(repr=False, compare=False)


# -----------------------------------------------------------------------------------------
# operator classification
# -----------------------------------------------------------------------------------------
def _kind(T) -> str:
    if isinstance(T, CausalToeplitz):
        return "causal_toeplitz"
    if isinstance(T, Toeplitz):
        return "toeplitz"
    if isinstance(T, np.ndarray):
        return "dense"
    if isinstance(T, LinearOperator):
        return "linear_operator"
    raise SystemTypeError(
        "T must be a CausalToeplitz, Toeplitz, 2-D ndarray or scipy LinearOperator, got "
        f"{type(T).__name__}")


def _as_operator(T):
    """Validate ``T`` and return ``(T, kind, N)``; array-likes become dense arrays."""
    if isinstance(T, (list, tuple)):
        T = np.asarray(T, dtype=float)
    kind = _kind(T)
    if kind == "dense":
        from liftedilc._validate import as_matrix
        T = as_matrix(T, "T", square=True)
    if kind == "linear_operator" and np.issubdtype(np.dtype(T.dtype), np.complexfloating):
        raise SystemTypeError(f"T must be a real operator, got dtype {T.dtype}")
    if T.shape[0] != T.shape[1]:
        raise DimensionError(f"T must be square, got shape {T.shape}")
    if T.shape[0] == 0:
        raise DimensionError("T must have at least one row (N >= 1), got shape (0, 0)")
    return T, kind, int(T.shape[0])


def _matvec(T, kind: str, x: np.ndarray) -> np.ndarray:
    if kind == "causal_toeplitz":
        return T.matvec(x, method="convolution")
    if kind == "dense":
        return T @ x
    return T.matvec(x) if kind == "toeplitz" else (T @ x)


def _rmatvec(T, kind: str, x: np.ndarray) -> np.ndarray:
    if kind == "causal_toeplitz":
        return T.rmatvec(x, method="convolution")
    if kind == "dense":
        return T.T @ x
    return T.rmatvec(x)


# -----------------------------------------------------------------------------------------
# spectral radius
# -----------------------------------------------------------------------------------------
def spectral_radius(T, *, dense_max_n: int = 4000,
                    dense_factor: float = DENSE_SVD_FACTOR) -> SpectralRadius:
    """Spectral radius of a trial map, with an enclosure when one can be proven.

    * causal Toeplitz: ``|t0|`` exactly (triangular, constant diagonal);
    * dense triangular arrays: ``max |diag|`` exactly (no eigenvalue solver: the computed
      eigenvalues of a non-normal triangular matrix can be wrong by orders of magnitude);
    * (nearly) symmetric arrays: ``eigvalsh`` of the symmetric part, Weyl radius
      ``dense_factor N eps rho`` plus ``||A - A^T||_F / 2``;
    * other dense arrays (and Toeplitz / LinearOperator up to ``dense_max_n``):
      ``numpy.linalg.eig`` with a first-order Bauer-Fike radius ``kappa(V) ||E||``,
      ``||E|| = dense_factor N eps ||T||_F``; ``lower``/``upper`` are ``None`` when the
      eigenvector matrix is too ill-conditioned for a useful radius (radius >= 1);
    * larger operators: ``value = nan``, unknown.

    Examples
    --------
    >>> from liftedilc import CausalToeplitz
    >>> from liftedilc.certification.certify import spectral_radius
    >>> spectral_radius(CausalToeplitz([0.5, 10.0])).value
    0.5
    """
    T, kind, N = _as_operator(T)
    if kind == "causal_toeplitz":
        r = T.spectral_radius()
        return SpectralRadius(r, r, r, "diagonal of a triangular Toeplitz operator", True)
    if kind == "linear_operator" and N > dense_max_n:
        return SpectralRadius(float("nan"), None, None, "not computed (N > dense_max_n)", False)
    if kind == "toeplitz" and N > dense_max_n:
        return SpectralRadius(float("nan"), None, None, "not computed (N > dense_max_n)", False)
    A = T if kind == "dense" else to_dense(T)
    if np.array_equal(A, np.tril(A)) or np.array_equal(A, np.triu(A)):
        r = float(np.max(np.abs(np.diag(A))))
        return SpectralRadius(r, r, r, "diagonal of a triangular matrix", True)
    K = (A - A.T) / 2
    nK = float(np.linalg.norm(K))
    if nK <= NEAR_SYMMETRIC_RTOL * float(np.linalg.norm(A)):
        # Symmetric part S: eigvalsh is backward stable and Weyl's inequality bounds its
        # error by dense_factor N eps ||S||_2. The skew part K moves every eigenvalue of
        # A = S + K by at most ||K||_2 <= ||K||_F (Bauer-Fike, S orthogonally
        # diagonalizable); the lower end is then not proven (None) unless K = 0.
        w = np.linalg.eigvalsh((A + A.T) / 2)
        r = float(np.max(np.abs(w)))
        err = dense_factor * N * EPS * r / (1 - dense_factor * N * EPS)
        if nK == 0.0:
            return SpectralRadius(r, max(r - err, 0.0), r + err,
                                  f"symmetric eigenvalues (eigvalsh), Weyl radius {err:.2e}",
                                  False)
        return SpectralRadius(r, None, r + err + nK,
                              f"nearly symmetric (||A - A^T||_F/2 = {nK:.2e}): eigenvalues of "
                              f"the symmetric part, radius {err + nK:.2e}", False)
    w, V = np.linalg.eig(A)
    r = float(np.max(np.abs(w)))
    with np.errstate(all="ignore"):
        kappa = float(np.linalg.cond(V))
    err = kappa * dense_factor * N * EPS * float(np.linalg.norm(A))
    if not np.isfinite(err) or err >= 1.0:
        return SpectralRadius(r, None, None,
                              f"eigenvalues (numpy.linalg.eig), Bauer-Fike radius {err:.2e} "
                              "too large: estimate only", False)
    # kappa(V) ||E|| is a first-order (Bauer-Fike) radius: computed V are not exact
    # eigenvectors of A, so it is no proof, and verdicts do not rest on it.
    return SpectralRadius(r, None, None,
                          f"eigenvalues (numpy.linalg.eig), first-order Bauer-Fike radius "
                          f"kappa(V)*||E|| = {err:.2e}: an estimate, not an enclosure", False)


# -----------------------------------------------------------------------------------------
# norms
# -----------------------------------------------------------------------------------------
def norm_dense(T, *, dense_factor: float = DENSE_SVD_FACTOR) -> DenseNorm:
    """``||T||_2`` by dense SVD (the reference) with its rounding allowance (module notes).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.certify import norm_dense
    >>> r = norm_dense(np.diag([3.0, 1.0]))
    >>> round(r.value, 12), r.upper > 3.0
    (3.0, True)
    """
    T, kind, N = _as_operator(T)
    A = T if kind == "dense" else to_dense(T)
    _, s, vt = sla.svd(A, lapack_driver="gesdd")
    # ||E||_2 <= p eps ||A||_2 and ||A||_2 <= s_1 + ||E||_2  =>  ||E||_2 <= p eps s_1/(1 - p eps)
    pe = dense_factor * N * EPS
    tol = pe * float(s[0]) / (1 - pe)
    return DenseNorm(float(s[0]), float(s[0]) + tol, tol, vt[0].copy(), s)


def _lanczos_extreme(apply, v0: np.ndarray, *, rtol: float, maxiter: int,
                     symmetric_indefinite: bool):
    """Extreme eigenpair of a symmetric operator by the plain three-term Lanczos recurrence.

    ``symmetric_indefinite``: the eigenvalue of largest modulus (either end of the
    spectrum), else the largest one. No reorthogonalization: the cost is O(N) per step
    besides the matvec. Loss of orthogonality only duplicates converged Ritz values
    ("ghosts"), and converged Ritz vectors stay accurate (Paige 1976); in any case the
    vector is used only through the recomputed ``||T v|| / ||v||``, which is a valid lower
    bound for every vector. The Ritz value is checked every 10 steps; the iteration stops
    when it changes by less than ``rtol`` (relative) over 10 steps.
    """
    N = v0.shape[0]
    m = min(maxiter, N)
    Q = np.zeros((m + 1, N))  # rows: contiguous basis vectors
    alpha = np.zeros(m)
    beta = np.zeros(m)
    Q[0] = v0 / np.linalg.norm(v0)
    old = None
    steps = 0

    def top(k):
        # Only the extreme eigenvalues, by bisection (O(k)); the full spectrum of the
        # tridiagonal matrix costs as much as the matvecs.
        a, b = alpha[:k], beta[: k - 1]
        hi = sla.eigvalsh_tridiagonal(a, b, select="i", select_range=(k - 1, k - 1))[0]
        if not symmetric_indefinite:
            return hi
        lo = sla.eigvalsh_tridiagonal(a, b, select="i", select_range=(0, 0))[0]
        return max(hi, -lo)

    for j in range(m):
        w = apply(Q[j])
        if j:
            w = w - beta[j - 1] * Q[j - 1]
        # einsum, not BLAS: threaded BLAS level-1 calls on short vectors are slow on a
        # busy machine (measured 3x on 2 cores) and these are the only vector products.
        alpha[j] = np.einsum("i,i->", Q[j], w)
        w = w - alpha[j] * Q[j]
        b = math.sqrt(float(np.einsum("i,i->", w, w)))
        steps = j + 1
        if j % 10 == 9 or b == 0.0 or j == m - 1:
            th = float(top(steps))
            if b == 0.0 or (old is not None and abs(th - old) <= rtol * abs(th)):
                break
            old = th
        beta[j] = b
        Q[j + 1] = w / b
    a, b = alpha[:steps], beta[: steps - 1]
    ev, evec = sla.eigh_tridiagonal(a, b, select="i", select_range=(steps - 1, steps - 1))
    if symmetric_indefinite:
        ev0, evec0 = sla.eigh_tridiagonal(a, b, select="i", select_range=(0, 0))
        if -ev0[0] > ev[0]:
            ev, evec = ev0, evec0
    return float(ev[0]), evec[:, 0] @ Q[:steps], steps


class _FFTToeplitz:
    """Cached-FFT matvecs of a (causal or two-sided) Toeplitz operator, for Lanczos."""

    def __init__(self, T, kind: str, tail_rtol: float = 0.0):
        N = T.shape[0]
        if kind == "causal_toeplitz":
            taps, lead = np.asarray(T.column, dtype=float), 0
            if tail_rtol > 0:
                # Drop a negligible tail: a shorter FFT. Only the search uses it; the
                # bound is recomputed with the exact operator.
                n, _ = _choose_taps(taps, tail_rtol, N)
                taps = taps[:n]
        else:
            taps, lead = np.asarray(T.taps, dtype=float), int(T.lead)
        self.N, self.lead = N, lead
        # Output samples lead .. lead + N - 1 of the full convolution: the FFT must hold
        # N + len(taps) - 1 samples and reach index lead + N - 1 (lead may exceed len(taps)).
        self.L = scipy.fft.next_fast_len(max(N + len(taps), lead + N), real=True)
        self.F = scipy.fft.rfft(taps, self.L)

    def matvec(self, x: np.ndarray) -> np.ndarray:
        y = scipy.fft.irfft(self.F * scipy.fft.rfft(x, self.L), self.L)
        return y[self.lead:self.lead + self.N]


def norm_lanczos(T, *, v0=None, rtol: float = LANCZOS_RTOL,
                 maxiter: int = LANCZOS_MAXITER, seed: int = 0) -> LanczosNorm:
    """Matrix-free ``||T||_2`` estimate by Lanczos (an estimate, not a bound).

    For Toeplitz operators ``J T`` (``J`` the flip) is symmetric (a Hankel matrix) and
    ``||T||_2 = max |eig(J T)|``: Lanczos runs on ``J T`` with one cached-FFT matvec per
    step. The two top singular values of a Toeplitz section come in a nearly degenerate
    pair (the two phases of the peak sinusoid; relative gap 1.3e-5 at N = 1000 and 2.2e-6
    at N = 2000 on the benchmark map, measured), which Lanczos on ``T^T T`` cannot separate
    cheaply; in ``J T`` they are eigenvalues of opposite sign, far apart. The default start
    for Toeplitz operators is :func:`peak_start_vector` at the peak of
    :func:`frequency_bound`. Other operators: Lanczos on ``T^T T`` from a random start
    (``seed``). :func:`certify` turns the Ritz vector into a rigorous lower bound by
    recomputing ``||T v||``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc import CausalToeplitz
    >>> from liftedilc.certification.certify import norm_lanczos, norm_dense
    >>> T = CausalToeplitz(0.8 ** np.arange(50))
    >>> abs(norm_lanczos(T).value - norm_dense(T).value) < 1e-10
    True
    """
    T, kind, N = _as_operator(T)
    rtol = as_positive(rtol, "rtol")
    maxiter = as_int(maxiter, "maxiter", minimum=1)
    if v0 is None and kind in ("causal_toeplitz", "toeplitz"):
        v0 = peak_start_vector(T, frequency_bound(T).omega_peak)
    elif v0 is None:
        v0 = np.random.default_rng(seed).standard_normal(N)
    v0 = as_vector(v0, "v0", length=N)
    if not np.any(v0):
        raise DimensionError("v0 must not be the zero vector")
    if kind in ("causal_toeplitz", "toeplitz"):
        op = _FFTToeplitz(T, kind, TAIL_RTOL)
        theta, vec, steps = _lanczos_extreme(lambda x: op.matvec(x)[::-1], v0, rtol=rtol,
                                             maxiter=maxiter, symmetric_indefinite=True)
        value = abs(theta)
    else:
        def ata(x):
            return _rmatvec(T, kind, _matvec(T, kind, x))

        theta, vec, steps = _lanczos_extreme(ata, v0, rtol=rtol, maxiter=maxiter,
                                             symmetric_indefinite=False)
        value = math.sqrt(max(theta, 0.0))
    return LanczosNorm(value, steps, vec / np.linalg.norm(vec))


def peak_start_vector(T, omega: float) -> np.ndarray:
    """Sine-windowed sinusoid at ``omega`` with the phase that maximizes ``|v^T J T v|``.

    A 2 x 2 Rayleigh-Ritz of ``J T`` on the two phases; a good Lanczos start for
    Toeplitz operators (about 3e-5 relative below ``||T||`` at N = 4000, measured).
    """
    T, kind, N = _as_operator(T)
    V = np.column_stack([sinusoid(N, omega, 0.0), sinusoid(N, omega, math.pi / 2)])
    Qb, _ = np.linalg.qr(V)
    if kind in ("causal_toeplitz", "toeplitz"):
        op = _FFTToeplitz(T, kind)
        W = np.column_stack([op.matvec(Qb[:, i]) for i in range(2)])[::-1]
    else:
        W = np.column_stack([_matvec(T, kind, Qb[:, i]) for i in range(2)])[::-1]
    H = Qb.T @ W
    ev, evec = np.linalg.eigh((H + H.T) / 2)
    i = 0 if -ev[0] > ev[-1] else -1
    return Qb @ evec[:, i]


# -----------------------------------------------------------------------------------------
# frequency-domain bounds
# -----------------------------------------------------------------------------------------
def bernstein_grid_bound(grid_max: float, degree: int, M: int) -> float:
    """First-order grid correction ``sup |p| <= grid_max / (1 - d pi / M)`` (for ``M > d pi``).

    For a trigonometric polynomial of degree ``d`` sampled at ``M`` equispaced points every
    ``w`` is within ``pi/M`` of a grid point, and ``| |p(w)| - |p(w_i)| | <= (pi/M)
    ||p'|| <= (pi/M) d ||p||`` (Bernstein's inequality). Kept as the simple reference
    bound; :func:`frequency_bound` uses a sharper cubic remainder.

    Examples
    --------
    >>> from liftedilc.certification.certify import bernstein_grid_bound
    >>> round(bernstein_grid_bound(1.0, 10, 1000), 6)
    1.032435
    """
    x = degree * math.pi / M
    if x >= 1.0:
        return math.inf
    return grid_max / (1.0 - x)


def _fft_error(x: np.ndarray, M: int) -> float:
    """Bound on ``max_i |fl(DFT_M x)_i - (DFT_M x)_i|`` (Higham 2002, Thm. 24.2)."""
    u = UNIT_ROUNDOFF
    gamma4 = 4 * u / (1 - 4 * u)
    mu = EPS
    eta = mu + gamma4 * (math.sqrt(2.0) + mu)
    L = math.log2(M)
    rel = FFT_ROUNDING_FACTOR * L * eta / (1 - FFT_ROUNDING_FACTOR * L * eta)
    return rel * math.sqrt(M) * float(np.linalg.norm(x))


def _next_pow2(x: float) -> int:
    return 1 << max(0, int(math.ceil(math.log2(max(x, 1.0)))))


def _cell_bounds(c: np.ndarray, M: int, B0: float):
    """Per-cell bounds on ``|p|^2`` over ``[w_i - pi/M, w_i + pi/M]``, ``w_i = 2 pi i / M``."""
    n = c.shape[0]
    d = n - 1
    u = UNIT_ROUNDOFF
    k = np.arange(n, dtype=float)
    ac = np.abs(c)
    infl = 1.0 + 2.0 * (n + 1) * u  # summation rounding of nonnegative terms
    mom = [float(np.sum(ac * k**m)) * infl for m in range(4)]
    B = [min(mom[m], float(d) ** m * B0) for m in range(4)]
    r = math.pi / M
    F3 = 2.0 * (B[3] * B[0] + 3.0 * B[2] * B[1])
    x1 = k * c
    x2 = k * k * c
    workers = 2
    P0 = scipy.fft.rfft(c, M, workers=workers)
    P1 = -1j * scipy.fft.rfft(x1, M, workers=workers)
    P2 = -scipy.fft.rfft(x2, M, workers=workers)
    e0, e1, e2 = _fft_error(c, M), _fft_error(x1, M), _fft_error(x2, M)
    f = P0.real**2 + P0.imag**2
    f1 = 2.0 * (P0.real * P1.real + P0.imag * P1.imag)
    f2 = 2.0 * (P1.real**2 + P1.imag**2 + P0.real * P2.real + P0.imag * P2.imag)
    # Errors of f, f', f'' from the FFT errors of p, p', p'' and the few flops above.
    ef = 2 * B[0] * e0 + e0 * e0 + 4 * u * B[0] ** 2
    ef1 = 2 * (B[0] * e1 + B[1] * e0 + e0 * e1) + 8 * u * B[0] * B[1]
    ef2 = 2 * (2 * B[1] * e1 + e1 * e1 + B[0] * e2 + B[2] * e0 + e0 * e2) \
        + 8 * u * (B[1] ** 2 + B[0] * B[2])
    q = f + np.abs(f1) * r + f2 * (r * r / 2)          # max over the two cell ends
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(f2 < 0, -f1 / f2, np.inf)
    inside = np.abs(delta) <= r
    qv = np.where(inside, f - f1 * f1 / np.where(f2 < 0, 2 * f2, -1.0), -np.inf)
    q = np.maximum(q, qv)
    remainder = r**3 / 6.0 * F3
    rounding = ef + ef1 * r + ef2 * r * r / 2
    qmax_i = int(np.argmax(q))
    # The cell maximum is computed with a few more flops: relative 8u.
    qmax = float(q[qmax_i]) * (1 + 8 * u) + remainder + rounding
    off = float(delta[qmax_i]) if inside[qmax_i] else 0.0
    omega = 2 * math.pi * qmax_i / M + off
    return {"qmax": qmax, "grid_max": math.sqrt(float(np.max(f))), "omega": abs(omega),
            "remainder": remainder, "rounding": rounding, "F3": F3, "r": r}


def polynomial_sup_bound(c, *, grid_rtol: float = GRID_RTOL, max_grid: int = MAX_GRID,
                         grid_size: int | None = None) -> FrequencyBound:
    """Rigorous upper bound on ``sup_w |sum_k c_k e^{-jkw}|`` for a finite sequence ``c``.

    Second-order Taylor model on each cell of an FFT grid plus a cubic remainder bound (see
    the module notes). ``grid_size`` forces ``M``; otherwise ``M`` is chosen (a power of two,
    at most ``max_grid``) so that the remainder is below ``grid_rtol`` times the grid
    maximum of ``|p|^2``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.certify import polynomial_sup_bound
    >>> b = polynomial_sup_bound([1.0, 0.5])   # sup = 1.5 at w = 0
    >>> bool(1.5 <= b.upper < 1.5 + 1e-8)
    True
    """
    c = as_vector(c, "c")
    cmax = float(np.max(np.abs(c)))
    if cmax > 0 and not 2.0**-300 < cmax < 2.0**300:
        # |p|^2 would under/overflow: scale by a power of two (exact) and scale back.
        e = math.frexp(cmax)[1]
        b = polynomial_sup_bound(np.ldexp(c, -e), grid_rtol=grid_rtol, max_grid=max_grid,
                                 grid_size=grid_size)
        sc = math.ldexp(1.0, e)
        return FrequencyBound(b.upper * sc, b.poly_upper * sc, b.grid_max * sc, b.omega_peak,
                              b.n_taps, b.grid_size, b.tail * sc, b.remainder * sc * sc,
                              b.rounding * sc * sc, b.all_N, b.method + " (power-of-2 scaled)")
    n = c.shape[0]
    max_grid = as_int(max_grid, "max_grid", minimum=16)
    l1 = float(np.sum(np.abs(c))) * (1 + 2 * (n + 1) * UNIT_ROUNDOFF)
    if n == 1 or l1 == 0.0:
        return FrequencyBound(l1, l1, abs(float(c[0])) if n == 1 else 0.0, 0.0, n, 1, 0.0, 0.0,
                              0.0, False, "single tap: |c_0|" if n == 1 else "zero")
    if grid_size is not None:
        M = as_int(grid_size, "grid_size", minimum=2 * n)
        res = _cell_bounds(c, M, l1)
        res = _cell_bounds(c, M, min(l1, math.sqrt(res["qmax"])))
    else:
        # A coarse grid first (M0 >= 2n: no aliasing) gives a valid bound on ||p||, then
        # M is chosen so that the cubic remainder is below grid_rtol * grid_max^2.
        M0 = min(max(64, _next_pow2(4 * n)), max(max_grid, _next_pow2(2 * n)))
        res = _cell_bounds(c, M0, l1)
        B0 = min(l1, math.sqrt(res["qmax"]))
        F3 = _cell_F3(c, B0)
        g2 = max(res["grid_max"] ** 2, 1e-300)
        r_needed = (6.0 * grid_rtol * g2 / max(F3, 1e-300)) ** (1.0 / 3.0)
        M = min(max(M0, _next_pow2(math.pi / r_needed)), max(max_grid, M0))
        res = _cell_bounds(c, M, B0)
    B0 = min(l1, math.sqrt(res["qmax"]))
    # One more pass of the remainder with the improved ||p|| bound (no new FFT needed).
    F3b = _cell_F3(c, B0)
    qmax = res["qmax"] - res["remainder"] + res["r"] ** 3 / 6.0 * F3b
    poly = min(l1, math.sqrt(qmax) * (1 + 2 * UNIT_ROUNDOFF))
    return FrequencyBound(poly, poly, res["grid_max"], res["omega"], n, M, 0.0,
                          res["r"] ** 3 / 6.0 * F3b, res["rounding"], False,
                          "FFT grid, second-order Taylor cells, cubic remainder")


def _cell_F3(c: np.ndarray, B0: float) -> float:
    n = c.shape[0]
    d = n - 1
    k = np.arange(n, dtype=float)
    ac = np.abs(c)
    infl = 1.0 + 2.0 * (n + 1) * UNIT_ROUNDOFF
    mom = [float(np.sum(ac * k**m)) * infl for m in range(4)]
    B = [min(mom[m], float(d) ** m * B0) for m in range(4)]
    return 2.0 * (B[3] * B[0] + 3.0 * B[2] * B[1])


def _tail_sums(c: np.ndarray) -> np.ndarray:
    """``S[k] = sum_{j>=k} |c_j|`` (inflated for summation rounding), ``S[N] = 0``."""
    ac = np.abs(c)
    S = np.concatenate([np.cumsum(ac[::-1])[::-1], [0.0]])
    return S * (1 + 2 * (len(c) + 1) * UNIT_ROUNDOFF)


def _choose_taps(c: np.ndarray, tail_rtol: float, max_taps: int) -> tuple[int, float]:
    S = _tail_sums(c)
    scale = float(np.linalg.norm(c))
    ok = np.flatnonzero(S <= tail_rtol * scale)
    n = int(ok[0]) if ok.size else len(c)
    n = max(1, min(n, max_taps, len(c)))
    return n, float(S[n])


def frequency_bound(T, *, tail_rtol: float = TAIL_RTOL, grid_rtol: float = GRID_RTOL,
                    max_grid: int = MAX_GRID, max_taps: int = MAX_TAPS) -> FrequencyBound:
    """Rigorous upper bound on ``||T_N||_2`` for a Toeplitz operator, from its taps.

    For a causal Toeplitz ``T`` (first column ``c``, N taps) the N-tap polynomial is exact:
    ``||T_N||_2 <= sup |p_n| + sum_{k>=n} |c_k|`` with ``n`` the taps kept (those beyond
    carry less than ``tail_rtol * ||c||_2`` in l1). For a two-sided :class:`Toeplitz` the
    symbol of its band (restricted to offsets ``|k| < N``) is used; ``|e^{j lead w}| = 1``
    so the lead does not change the magnitude.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc import CausalToeplitz
    >>> from liftedilc.certification.certify import frequency_bound, norm_dense
    >>> T = CausalToeplitz(0.5 ** np.arange(40))      # sup |1/(1 - z^-1/2)| = 2
    >>> b = frequency_bound(T)
    >>> bool(norm_dense(T).value <= b.upper <= 2 + 1e-8)
    True
    """
    T, kind, N = _as_operator(T)
    tail_rtol = as_positive(tail_rtol, "tail_rtol", allow_zero=True)
    if kind == "causal_toeplitz":
        c = np.asarray(T.column, dtype=float)
        n, tail = _choose_taps(c, tail_rtol, as_int(max_taps, "max_taps", minimum=1))
        b = polynomial_sup_bound(c[:n], grid_rtol=grid_rtol, max_grid=max_grid)
        method = f"N-tap polynomial, {n} taps kept, stored tail l1 added; " + b.method
    elif kind == "toeplitz":
        offsets = np.arange(len(T.taps)) - T.lead
        keep = np.abs(offsets) < N
        taps = np.asarray(T.taps, dtype=float)[keep]
        if taps.size == 0:
            taps = np.zeros(1)
        b = polynomial_sup_bound(taps, grid_rtol=grid_rtol, max_grid=max_grid)
        tail = 0.0
        method = "symbol of the two-sided band; " + b.method
    else:
        raise SystemTypeError(
            f"frequency_bound needs a CausalToeplitz or Toeplitz operator, got {kind}")
    return FrequencyBound(b.poly_upper + tail, b.poly_upper, b.grid_max, b.omega_peak,
                          b.n_taps, b.grid_size, tail, b.remainder, b.rounding, False, method)


def realization_tail_bound(real: Realization, n: int, *, max_k0: int = 2**30) -> float:
    """Rigorous (up to ``TAIL_SAFETY``) bound on ``sum_{k>=n} |c_k|``, ``c_k = C A^{k-1} B``.

    Raises
    ------
    UnstableLoopError
        If ``A`` is not Schur stable (no finite tail bound exists).
    """
    n = as_int(n, "n", minimum=1)
    if real.order == 0:
        return 0.0
    A = np.asarray(real.A, dtype=float)
    rho = float(np.max(np.abs(np.linalg.eigvals(A))))
    if not rho < 1.0:
        raise UnstableLoopError(
            f"the realization is not stable (spectral radius of A = {rho:.6g} >= 1): "
            "sup_w |T(e^jw)| is not finite and no N-independent bound exists")
    # Diagonal balancing by powers of two is an exact similarity.
    Ab, S = sla.matrix_balance(A, permute=False)
    s = np.diag(S)
    Bb = np.asarray(real.B, dtype=float).reshape(-1) / s
    Cb = np.asarray(real.C, dtype=float).reshape(-1) * s
    Q = Ab.copy()
    k0 = 1
    while np.linalg.norm(Q, 2) > 0.5:
        if k0 >= max_k0:
            raise UnstableLoopError(
                f"||A^k||_2 stays above 1/2 up to k = {k0}: spectral radius {rho:.12g} too "
                "close to 1 for a tail bound")
        Q = Q @ Q
        k0 *= 2
    q = float(np.linalg.norm(Q, 2))
    # W = sum_{r<k0} ||C A^r||_2, computed by propagating the row vector.
    W = 0.0
    row = Cb.copy()
    block = 1024
    r = 0
    while r < k0:
        m = min(block, k0 - r)
        rows = np.empty((m, len(row)))
        for i in range(m):
            rows[i] = row
            row = row @ Ab
        W += float(np.sum(np.linalg.norm(rows, axis=1)))
        r += m
    x = np.linalg.matrix_power(Ab, n - 1) @ Bb
    return TAIL_SAFETY * W * float(np.linalg.norm(x)) / (1.0 - q)


def sup_bound(T, *, tail_rtol: float = TAIL_RTOL, grid_rtol: float = GRID_RTOL,
              max_grid: int = MAX_GRID, max_taps: int = MAX_TAPS) -> FrequencyBound:
    """N-independent bound ``sup_w |T(e^{jw})| >= ||T_N||_2`` for every ``N``.

    ``T`` is a :class:`~liftedilc.operators.statespace.Realization` or a causal Toeplitz operator
    carrying one (``T.realization``); its impulse response is truncated at ``n`` taps
    (doubling ``n`` until the realization tail bound is below ``tail_rtol * ||c_n||_2``) and
    bounded by :func:`polynomial_sup_bound` plus the tail bound plus the Markov rounding
    allowance.

    Examples
    --------
    >>> from liftedilc.operators.statespace import realization
    >>> from liftedilc.certification.certify import sup_bound
    >>> b = sup_bound(realization(0.5, 1.0, 0.5, 1.0))   # 1 + 0.5 z^-1/(1 - 0.5 z^-1)
    >>> bool(2.0 <= b.upper < 2.0 + 1e-8), b.all_N
    (True, True)
    """
    real = T.realization if isinstance(T, CausalToeplitz) else T
    if not isinstance(real, Realization):
        raise SystemTypeError(
            "sup_bound needs a Realization or a CausalToeplitz with a realization, got "
            f"{type(T).__name__}" + (" without realization" if isinstance(T, CausalToeplitz)
                                     else ""))
    max_taps = as_int(max_taps, "max_taps", minimum=2)
    n = 256
    while True:
        c = real.markov(n)
        tail = realization_tail_bound(real, n) if real.order else 0.0
        if tail <= tail_rtol * float(np.linalg.norm(c)) or n >= max_taps:
            break
        n = min(2 * n, max_taps)
    # Drop trailing taps whose l1 mass is negligible (they only enlarge the degree).
    S = _tail_sums(c)
    ok = np.flatnonzero(S <= tail_rtol * float(np.linalg.norm(c)) / 4)
    m = max(1, int(ok[0])) if ok.size else n
    tail_total = tail + float(S[m])
    c = c[:m]
    b = polynomial_sup_bound(c, grid_rtol=grid_rtol, max_grid=max_grid)
    markov_allow = MARKOV_ROUNDING_FACTOR * n * max(real.order, 1) * EPS * float(
        np.sum(np.abs(c)))
    upper = b.poly_upper + tail_total + markov_allow
    return FrequencyBound(upper, b.poly_upper, b.grid_max, b.omega_peak, m, b.grid_size,
                          tail_total + markov_allow, b.remainder, b.rounding, True,
                          f"realization: {m} Markov parameters, l1 tail bound from "
                          f"||A^k0|| < 1 (x{TAIL_SAFETY:g} safety), Markov rounding "
                          "allowance; " + b.method)


# -----------------------------------------------------------------------------------------
# witnesses
# -----------------------------------------------------------------------------------------
def sinusoid(N: int, omega: float, phase: float = 0.0) -> np.ndarray:
    """Sine-windowed sinusoid ``sin(pi (t+1)/(N+1)) cos(omega t + phase)``, unit 2-norm.

    The sine window is the lowest Dirichlet mode of the trial: among windows vanishing at
    both ends it has the smallest spectral spread ``int w'^2 / int w^2 = (pi/N)^2``, so the
    Rayleigh quotient loses ``O((pi/N)^2)`` against ``sup |T|^2``.
    """
    t = np.arange(N, dtype=float)
    v = np.sin(math.pi * (t + 1) / (N + 1)) * np.cos(omega * t + phase)
    nv = np.linalg.norm(v)
    if nv == 0.0:
        v = np.sin(math.pi * (t + 1) / (N + 1))
        nv = np.linalg.norm(v)
    return v / nv


class _TruncatedCausal:
    """``T_n`` (first ``n`` taps) applied by overlap-add FFT convolution, plus its tail norm."""

    def __init__(self, c: np.ndarray, n: int):
        self.N = c.shape[0]
        self.c = np.asarray(c[:n], dtype=float)
        self.tail = float(_tail_sums(c)[n])
        self.l1 = float(np.sum(np.abs(self.c)))
        self.l2 = float(np.linalg.norm(self.c))

    def matvec(self, x: np.ndarray) -> np.ndarray:
        if x.ndim == 1:
            return sig.oaconvolve(self.c, x)[: self.N] if len(self.c) > 1 else self.c[0] * x
        return sig.oaconvolve(self.c[:, None], x, axes=0)[: self.N]

    def rmatvec(self, x: np.ndarray) -> np.ndarray:
        return self.matvec(x[::-1])[::-1]

    def allowance(self, ratio: float) -> float:
        # FFT convolution rounding (module notes) plus the dropped tail ||T_N - T_n||.
        return _conv_allowance(self.l1, self.l2, len(self.c), self.N) + self.tail


def _conv_allowance(l1: float, l2: float, n_taps: int, N: int) -> float:
    """Rounding allowance of ``||fl(c * v) - c * v||_2`` per unit ``||v||_2``.

    Covers both ways scipy convolves: direct sums (``|err| <= gamma_n |c| * |v|``, so
    ``||err||_2 <= n u ||c||_1 ||v||_2`` by Young's inequality, ``n`` the number of taps)
    and FFT convolution (Higham's FFT bound through the transforms of ``c`` and ``v``:
    ``~ log2(L) eps (||c||_1 + sqrt(N) ||c||_2) ||v||_2``, times ``FFT_ROUNDING_FACTOR``).
    """
    L = math.log2(2 * N + 2)
    fft = FFT_ROUNDING_FACTOR * L * EPS * (l1 + math.sqrt(N) * l2)
    direct = 1.01 * n_taps * UNIT_ROUNDOFF * l1
    return fft + direct


def _ratio_and_allowance(T, kind: str, v: np.ndarray) -> tuple[float, float]:
    """``||T v|| / ||v||`` and its rounding allowance (per unit ``||v||``)."""
    nv = float(np.linalg.norm(v))
    y = _matvec(T, kind, v)
    ratio = float(np.linalg.norm(y)) / nv
    N = v.shape[0]
    if kind in ("causal_toeplitz", "toeplitz"):
        c = T.column if kind == "causal_toeplitz" else T.taps
        allow = _conv_allowance(float(np.sum(np.abs(c))), float(np.linalg.norm(c)), len(c), N)
    elif kind == "dense":
        # |fl(Tv) - Tv| <= gamma_N |T||v|  =>  ||.||_2 <= gamma_N ||T||_F ||v||_2.
        gN = N * UNIT_ROUNDOFF / (1 - N * UNIT_ROUNDOFF)
        allow = gN * float(np.linalg.norm(T))
    else:
        allow = MATVEC_RTOL * ratio
    # Norm computations and the division: a few more roundings, relative.
    allow += 4 * N * UNIT_ROUNDOFF * ratio
    return ratio, allow


def witness_from_vector(T, v, *, method: str = "given vector",
                        generator: dict | None = None) -> Witness:
    """Rigorous lower bound ``||T|| >= ||T v|| / ||v|| - allowance`` for a given vector."""
    T, kind, N = _as_operator(T)
    v = as_vector(v, "v", length=N)
    if not np.any(v):
        raise DimensionError("witness vector v must not be zero")
    ratio, allow = _ratio_and_allowance(T, kind, v)
    gen = generator if generator is not None else {"kind": "vector"}
    return Witness(max(ratio - allow, 0.0), ratio, allow, method, gen, v / np.linalg.norm(v))


def sinusoid_witness(T, omega: float | None = None, *, power_iterations: int = POWER_ITERATIONS,
                     n_taps: int | None = None, tail_rtol: float = TAIL_RTOL) -> Witness:
    """Windowed-sinusoid witness at ``omega`` (default: the peak of :func:`frequency_bound`).

    For causal Toeplitz ``T`` the matvecs use the first ``n_taps`` taps by overlap-add FFT
    (O(N log n)) and the lower bound subtracts the dropped tail. Phases 0 and pi/2 are both
    tried (they differ near w = 0 and w = pi); then ``power_iterations`` steps ``v <- T^T T
    v`` raise the Rayleigh quotient. Deterministic: :func:`rebuild_witness` repeats it.
    """
    T, kind, N = _as_operator(T)
    power_iterations = as_int(power_iterations, "power_iterations", minimum=0)
    if omega is None:
        if kind not in ("causal_toeplitz", "toeplitz"):
            raise SystemTypeError("omega is required for operators without a frequency response")
        omega = frequency_bound(T, tail_rtol=tail_rtol).omega_peak
    omega = float(omega)
    if kind == "causal_toeplitz":
        if n_taps is None:
            n_taps, _ = _choose_taps(np.asarray(T.column), tail_rtol, MAX_TAPS)
        op = _TruncatedCausal(np.asarray(T.column), int(n_taps))
        mv, rmv = op.matvec, op.rmatvec
    else:
        op = None

        def mv(x):
            return _matvec(T, kind, x)

        def rmv(x):
            return _rmatvec(T, kind, x)
    V = np.column_stack([sinusoid(N, omega, 0.0), sinusoid(N, omega, math.pi / 2)])
    Y = mv(V)
    ratios = np.linalg.norm(Y, axis=0)
    j = int(np.argmax(ratios))
    phase = (0.0, math.pi / 2)[j]
    v = V[:, j]
    for _ in range(power_iterations):
        v = rmv(mv(v))
        v = v / np.linalg.norm(v)
    gen = {"kind": "sinusoid", "N": N, "omega": omega, "phase": phase, "window": "sine",
           "power_iterations": power_iterations,
           "n_taps": None if op is None else int(len(op.c))}
    if op is None:
        ratio, allow = _ratio_and_allowance(T, kind, v)
    else:
        y = op.matvec(v)
        ratio = float(np.linalg.norm(y)) / float(np.linalg.norm(v))
        allow = op.allowance(ratio) + 4 * N * UNIT_ROUNDOFF * ratio
    return Witness(max(ratio - allow, 0.0), ratio, allow,
                   f"sine-windowed sinusoid at w = {omega:.9g} rad/sample, "
                   f"{power_iterations} power iterations", gen, None)


def rebuild_witness(T, generator: dict, vector=None) -> Witness:
    """Recompute a witness from its stored generator (used by certificate verification)."""
    kind = generator.get("kind")
    if kind == "sinusoid":
        return sinusoid_witness(T, generator["omega"],
                                power_iterations=int(generator["power_iterations"]),
                                n_taps=generator.get("n_taps"))
    if vector is None:
        raise DimensionError(f"witness of kind {kind!r} needs its stored vector")
    return witness_from_vector(T, vector, method=f"{kind} (stored vector)",
                               generator=generator)


# -----------------------------------------------------------------------------------------
# ultimate bound under iteration-varying forcing
# -----------------------------------------------------------------------------------------
def ultimate_bound(R: float, S: float, e0: float, trials: int) -> np.ndarray:
    """Error bound ``||e_k|| <= R^k ||e_0|| + S (1 - R^k) / (1 - R)``, ``k = 0..trials``.

    For ``e_k = T e_{k-1} + w_k`` with ``||T|| <= R`` and ``||w_k|| <= S`` (the paper's
    Eqs. 27 and 35, where ``S`` bounds the forcing from the iteration-varying disturbance).
    For ``R < 1`` the limit is ``S / (1 - R)``; for ``R = 1`` the bound is ``e0 + k S``.

    Examples
    --------
    >>> from liftedilc.certification.certify import ultimate_bound
    >>> ultimate_bound(0.5, 1.0, 4.0, 3).tolist()
    [4.0, 3.0, 2.5, 2.25]
    """
    R = as_positive(R, "R", allow_zero=True)
    S = as_positive(S, "S", allow_zero=True)
    e0 = as_positive(e0, "e0", allow_zero=True)
    trials = as_int(trials, "trials", minimum=0)
    k = np.arange(trials + 1, dtype=float)
    if R == 1.0:
        return e0 + k * S
    Rk = R**k
    return Rk * e0 + S * (1.0 - Rk) / (1.0 - R)


def forcing_bound(F, disturbances, *, method: str = "exact",
                  norm_F: float | None = None) -> float:
    """Bound ``S >= max_k ||F (d_k - d_{k-1})||`` on the forcing of the error recursion.

    Parameters
    ----------
    F : operator
        Forcing map (e.g. ``(I + G P)^-1 G_d``; any operator accepted by :func:`certify`).
    disturbances : array_like, shape (K+1, N)
        Disturbance trajectories ``d_0 .. d_K`` (one trial per row).
    method : {"exact", "norm"}
        ``"exact"``: the largest norm of the actual forcing vectors (to rounding);
        ``"norm"``: ``norm_F * max_k ||d_k - d_{k-1}||`` with ``norm_F`` a norm bound of
        ``F`` (computed by :func:`certify` when not given).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.certify import forcing_bound
    >>> d = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    >>> forcing_bound(2.0 * np.eye(2), d)
    4.0
    """
    F, kind, N = _as_operator(F)
    check_choice(method, "method", ("exact", "norm"))
    D = np.asarray(disturbances, dtype=float)
    if D.ndim != 2 or D.shape[1] != N or D.shape[0] < 2:
        raise DimensionError(
            f"disturbances must have shape (K+1, {N}) with K >= 1, got {D.shape}")
    from liftedilc._validate import check_finite
    check_finite(D, "disturbances")
    dD = np.diff(D, axis=0).T  # (N, K)
    if method == "norm":
        if norm_F is None:
            norm_F = certify(F).upper
        return float(norm_F) * float(np.max(np.linalg.norm(dD, axis=0)))
    W = np.column_stack([_matvec(F, kind, dD[:, i]) for i in range(dD.shape[1])])
    return float(np.max(np.linalg.norm(W, axis=0)))


@dataclass(frozen=True)
class UltimateBounds:
    """Classical and composite ultimate bounds side by side (paper Eqs. 27 and 35)."""

    R: float
    e0: float
    trials: np.ndarray
    bounds: dict[str, np.ndarray]
    forcing: dict[str, float]
    limits: dict[str, float]

    def to_dict(self) -> dict:
        return {"R": self.R, "e0": self.e0, "trials": self.trials,
                "bounds": self.bounds, "forcing": self.forcing, "limits": self.limits}


def compare_ultimate_bounds(R: float, forcing: dict[str, float], e0: float,
                            trials: int) -> UltimateBounds:
    """Ultimate bounds for several forcing levels ``S`` (e.g. classical and composite).

    Examples
    --------
    >>> from liftedilc.certification.certify import compare_ultimate_bounds
    >>> u = compare_ultimate_bounds(0.5, {"classical": 1.0, "composite": 0.01}, 1.0, 30)
    >>> round(u.limits["classical"], 6), round(u.limits["composite"], 6)
    (2.0, 0.02)
    """
    out, lim = {}, {}
    for name, S in forcing.items():
        out[name] = ultimate_bound(R, S, e0, trials)
        lim[name] = float(S) / (1.0 - R) if R < 1 else math.inf
    return UltimateBounds(float(R), float(e0), np.arange(trials + 1), out,
                          {k: float(v) for k, v in forcing.items()}, lim)


# -----------------------------------------------------------------------------------------
# verdicts and the entry point
# -----------------------------------------------------------------------------------------
def _finite_from_sup(T: CausalToeplitz, real: Realization,
                     supb: FrequencyBound) -> FrequencyBound | None:
    """Finite-N bound reusing the polynomial of :func:`sup_bound` (no second FFT).

    Valid when the stored column starts with exactly the ``m`` Markov parameters the
    N-independent bound used: then ``||T_N|| <= sup |p_m| + sum_{k>=m} |c_k|`` with the
    stored tail. Returns ``None`` otherwise.
    """
    m = supb.n_taps
    c = np.asarray(T.column, dtype=float)
    if len(c) < m or not np.array_equal(c[:m], real.markov(m)):
        return None
    tail = float(_tail_sums(c)[m])
    return FrequencyBound(supb.poly_upper + tail, supb.poly_upper, supb.grid_max,
                          supb.omega_peak, m, supb.grid_size, tail, supb.remainder,
                          supb.rounding, False,
                          f"N-tap polynomial, {m} taps (shared with the N-independent bound), "
                          "stored tail l1 added; FFT grid, second-order Taylor cells, cubic "
                          "remainder")


def decide(rho_lower: float | None, rho_upper: float | None, lower: float,
           upper: float) -> tuple[str, str]:
    """Verdict from proven enclosures: returns ``(verdict, reason)``.

    Examples
    --------
    >>> from liftedilc.certification.certify import decide
    >>> decide(0.5, 0.5, 10.4, 10.6)[0]
    'asymptotic only'
    """
    if upper < 1.0:
        return "monotonic", f"upper bound {upper!r} < 1"
    if rho_lower is not None and rho_lower >= 1.0:
        return "divergent", f"spectral radius >= {rho_lower!r} >= 1"
    if lower > 1.0:
        if rho_upper is not None and rho_upper < 1.0:
            return "asymptotic only", (f"spectral radius <= {rho_upper!r} < 1 but witness "
                                       f"lower bound {lower!r} > 1")
        return "not monotonic", f"witness lower bound {lower!r} > 1"
    return "inconclusive", f"bounds [{lower!r}, {upper!r}] straddle 1"


def certify(T, *, dense: bool | str = "auto", lanczos: bool | str = "auto",
            witness: bool = True, sup: bool | str = "auto",
            dense_factor: float = DENSE_SVD_FACTOR, tail_rtol: float = TAIL_RTOL,
            grid_rtol: float = GRID_RTOL, max_grid: int = MAX_GRID,
            lanczos_rtol: float = LANCZOS_RTOL, lanczos_maxiter: int = LANCZOS_MAXITER,
            power_iterations: int = POWER_ITERATIONS, store_inputs: bool = True,
            label: str = ""):
    """Certify (or refute) monotonic convergence of ``e_k = T e_{k-1}``.

    Parameters
    ----------
    T : CausalToeplitz, Toeplitz, ndarray or LinearOperator
        The trial map on one trial of N samples.
    dense : bool or "auto"
        Dense SVD (reference, with rounding allowance ``dense_factor N eps s_1``);
        ``"auto"``: for dense arrays, and for other operators with ``N <=
        DENSE_AUTO_MAX_N``.
    lanczos : bool or "auto"
        Lanczos Ritz vector (of ``J T`` for Toeplitz operators, of ``T^T T`` otherwise) as a
        witness (``"auto"``: ``N <= LANCZOS_AUTO_MAX_N`` when no dense SVD is computed).
    witness : bool
        Windowed-sinusoid witness (Toeplitz operators).
    sup : bool or "auto"
        N-independent bound from ``T.realization`` when it exists and is stable.
    dense_factor, tail_rtol, grid_rtol, max_grid, lanczos_rtol, lanczos_maxiter,
    power_iterations :
        Named tolerances (module constants give the defaults); recorded in the certificate.
    store_inputs : bool
        Store the operator data in the certificate (required to re-check it stand-alone).
    label : str
        Free text stored with the certificate.

    Returns
    -------
    Certificate
        ``.verdict``, ``.upper``, ``.lower``, ``.rho``; ``.to_json()``, ``.save(path)``.

    Notes
    -----
    The rigorous upper bound is the smallest of those computed (dense SVD plus allowance;
    the N-tap symbol bound for Toeplitz operators), the lower bound the largest witness.
    For a causal Toeplitz map the spectral radius ``|t0|`` is exact but nearly useless:
    ``t0 = 1 - h1 l0`` with ``h1 ~ Ts^3`` for the relative-degree-3 AMB, so ``rho`` is
    ``1 - 3e-13`` while ``||T||_2`` decides what the error does for thousands of trials.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc import CausalToeplitz, certify
    >>> cert = certify(CausalToeplitz([0.5, 10.0] + [0.0] * 8))   # the teaching case
    >>> cert.verdict, cert.rho
    ('asymptotic only', 0.5)
    >>> bool(cert.lower > 10)
    True
    >>> certify(CausalToeplitz(0.5 * 0.5 ** np.arange(30))).verdict
    'monotonic'
    """
    from liftedilc.certification.certificate import Certificate, library_versions, operator_record

    t_start = time.perf_counter()
    T, kind, N = _as_operator(T)
    for name, val in (("dense", dense), ("lanczos", lanczos), ("sup", sup)):
        if val not in (True, False, "auto"):
            raise DimensionError(f"{name} must be True, False or 'auto', got {val!r}")
    # A rounding allowance below 1 would turn the dense SVD into an estimate, not a bound.
    if not (isinstance(dense_factor, (int, float)) and math.isfinite(dense_factor)
            and dense_factor >= 1.0):
        raise DimensionError(f"dense_factor must be a finite number >= 1, got {dense_factor!r}")
    for name, val in (("tail_rtol", tail_rtol), ("grid_rtol", grid_rtol),
                      ("lanczos_rtol", lanczos_rtol)):
        as_positive(val, name)
    as_int(max_grid, "max_grid", minimum=16)
    as_int(lanczos_maxiter, "lanczos_maxiter", minimum=1)
    as_int(power_iterations, "power_iterations", minimum=0)
    tol = {"dense_factor": float(dense_factor), "tail_rtol": float(tail_rtol),
           "grid_rtol": float(grid_rtol), "max_grid": int(max_grid),
           "lanczos_rtol": float(lanczos_rtol), "lanczos_maxiter": int(lanczos_maxiter),
           "power_iterations": int(power_iterations),
           "fft_rounding_factor": FFT_ROUNDING_FACTOR, "tail_safety": TAIL_SAFETY,
           "markov_rounding_factor": MARKOV_ROUNDING_FACTOR, "matvec_rtol": MATVEC_RTOL}
    timings: dict[str, float] = {}
    notes: list[str] = []

    use_dense = dense is True or (dense == "auto" and (kind == "dense" or N <= DENSE_AUTO_MAX_N))
    dense_res = None
    uppers: list[tuple[float, str]] = []
    witnesses: list[Witness] = []
    if use_dense:
        t = time.perf_counter()
        dense_res = norm_dense(T, dense_factor=dense_factor)
        timings["dense_svd"] = time.perf_counter() - t
        uppers.append((dense_res.upper, "dense SVD + rounding allowance"))
        witnesses.append(witness_from_vector(T, dense_res.vector,
                                             method="top right singular vector (dense SVD)",
                                             generator={"kind": "singular_vector"}))

    supb = None
    real = getattr(T, "realization", None) if kind == "causal_toeplitz" else None
    if sup is True and real is None:
        raise SystemTypeError("sup=True needs a CausalToeplitz with a realization")
    if sup in (True, "auto") and real is not None:
        t = time.perf_counter()
        try:
            supb = sup_bound(real, tail_rtol=tail_rtol, grid_rtol=grid_rtol, max_grid=max_grid)
        except UnstableLoopError as exc:
            if sup is True:
                raise
            notes.append(f"no N-independent bound: {exc}")
        timings["sup_bound"] = time.perf_counter() - t

    freq = None
    if kind in ("causal_toeplitz", "toeplitz"):
        t = time.perf_counter()
        freq = _finite_from_sup(T, real, supb) if supb is not None else None
        if freq is None:
            freq = frequency_bound(T, tail_rtol=tail_rtol, grid_rtol=grid_rtol,
                                   max_grid=max_grid)
        timings["frequency_bound"] = time.perf_counter() - t
        uppers.append((freq.upper, "frequency bound (N-tap symbol)"))

    lanczos_res = None
    use_lanczos = lanczos is True or (lanczos == "auto" and not use_dense
                                      and N <= LANCZOS_AUTO_MAX_N)
    if use_lanczos and N < 2:
        # A Krylov space of a 1 x 1 operator is the operator itself: the dense SVD decides.
        use_lanczos = False
        if dense_res is None:
            dense_res = norm_dense(T, dense_factor=dense_factor)
            uppers.append((dense_res.upper, "dense SVD + rounding allowance"))
            witnesses.append(witness_from_vector(T, dense_res.vector,
                                                 method="top right singular vector (dense SVD)",
                                                 generator={"kind": "singular_vector"}))
    if witness and kind in ("causal_toeplitz", "toeplitz") and freq is not None:
        t = time.perf_counter()
        witnesses.append(sinusoid_witness(T, freq.omega_peak, power_iterations=power_iterations,
                                          tail_rtol=tail_rtol))
        timings["sinusoid_witness"] = time.perf_counter() - t
    if use_lanczos:
        t = time.perf_counter()
        v0 = None
        if freq is not None:
            v0 = peak_start_vector(T, freq.omega_peak)
        lanczos_res = norm_lanczos(T, v0=v0, rtol=lanczos_rtol, maxiter=lanczos_maxiter)
        witnesses.append(witness_from_vector(T, lanczos_res.vector,
                                             method=f"Lanczos Ritz vector ({lanczos_res.iterations}"
                                             " steps)", generator={"kind": "lanczos"}))
        timings["lanczos"] = time.perf_counter() - t

    if uppers:
        upper, upper_method = min(uppers, key=lambda p: p[0])
    else:
        upper, upper_method = math.inf, "none (no rigorous upper bound for this operator)"
        notes.append("no rigorous upper bound: pass dense=True (or a Toeplitz operator)")
    best = max(witnesses, key=lambda w: w.lower) if witnesses else None
    lower = best.lower if best is not None else 0.0
    t = time.perf_counter()
    if upper < 1.0 and kind != "causal_toeplitz":
        # rho <= ||T||_2 < 1 is already proven; a dense eigenvalue problem (O(N^3), with
        # eigenvectors for the Bauer-Fike radius) would add nothing to the verdict.
        rho = SpectralRadius(float("nan"), None, upper,
                             "not computed: rho <= ||T||_2 <= upper bound < 1", False)
    else:
        rho = spectral_radius(T, dense_factor=dense_factor)
    timings["spectral_radius"] = time.perf_counter() - t
    verdict, reason = decide(rho.lower, rho.upper, lower, upper)
    if verdict == "inconclusive" and upper - lower <= BORDERLINE_RTOL * max(upper, 1.0):
        notes.append(
            f"||T||_2 is 1 to within the rounding allowances [{lower!r}, {upper!r}]: "
            "monotonic convergence can be neither proven nor refuted in floating point "
            "(e.g. T = beta (G G^T + beta I)^-1 when sigma_min(G)^2 is below eps * beta; "
            "such a T is non-expansive by construction, not by this certificate)")
    timings["total"] = time.perf_counter() - t_start
    if kind == "causal_toeplitz":
        notes.append(
            "rho = |t0| is exact for a causal Toeplitz map but says little: for T = I - G L, "
            "t0 = 1 - h1 l0 with h1 ~ Ts^r for relative degree r")
    return Certificate(
        verdict=verdict, reason=reason, N=N, kind=kind,
        operator=operator_record(T, store=store_inputs),
        spectral_radius=rho.to_dict(),
        norm={"upper": upper, "upper_method": upper_method, "lower": lower,
              "lower_method": best.method if best else "none",
              "dense": None if dense_res is None else {
                  "value": dense_res.value, "upper": dense_res.upper,
                  "tolerance": dense_res.tolerance,
                  "singular_values": dense_res.singular_values},
              "lanczos": None if lanczos_res is None else {
                  "value": lanczos_res.value, "iterations": lanczos_res.iterations}},
        frequency_bound=None if freq is None else freq.to_dict(),
        sup_bound=None if supb is None else supb.to_dict(),
        witness=None if best is None else best.to_dict(),
        witnesses=[w.to_dict(include_vector=False) for w in witnesses],
        tolerances=tol, versions=library_versions(), timings=timings, notes=notes,
        label=str(label), options={"dense": dense, "lanczos": lanczos, "witness": witness,
                                   "sup": sup})


__all__ = [
    "VERDICTS", "SpectralRadius", "FrequencyBound", "Witness", "DenseNorm", "LanczosNorm",
    "UltimateBounds", "spectral_radius", "norm_dense", "norm_lanczos", "bernstein_grid_bound",
    "polynomial_sup_bound", "frequency_bound", "realization_tail_bound", "sup_bound",
    "sinusoid", "peak_start_vector", "sinusoid_witness", "witness_from_vector", "rebuild_witness",
    "ultimate_bound", "forcing_bound", "compare_ultimate_bounds", "decide", "certify",
]
