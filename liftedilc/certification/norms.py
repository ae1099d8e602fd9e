"""``||T||_2`` by dense SVD or Gram eigenvalues (the reference, with a rounding allowance)
and by Lanczos.

*Dense SVD* (``engine="svd"``): ``scipy.linalg.svd`` (singular values only). The computed
largest singular value ``s`` of a backward-stable SVD is the exact one of ``T + E`` with
``||E||_2 <= p(N) eps ||T||_2`` (LAPACK Users' Guide, Sec. 4.9: ``p(N)`` a modestly growing
function of N); by Weyl's inequality ``|s - sigma_max| <= ||E||_2``. We take ``p(N) =
DENSE_SVD_FACTOR * N`` (``dense_factor``), and since ``||T||_2 <= s + ||E||_2`` the
allowance is ``p eps s / (1 - p eps)``: ``s + allowance`` is an upper bound, and a top right
singular vector (inverse iteration on ``T^T T`` shifted to ``s^2``) a witness.

*Dense Gram eigenvalues* (``engine="gram"``, about half the time of the SVD: one BLAS-3
product and a symmetric tridiagonalization instead of a bidiagonalization): ``G =
fl(T^T T)`` differs from ``T^T T`` entrywise by at most ``gamma_N |T|^T |T|`` (Higham 2002,
Sec. 3.5), so ``||G - T^T T||_2 <= gamma_N || |T| ||_2^2 <= gamma_N ||T||_1 ||T||_inf
=: e_G``; the computed top eigenvalue ``lam`` of the symmetric ``G`` is within ``p(N) eps
||G||_2`` of the exact one (LAPACK Users' Guide, Sec. 4.7, the same ``p(N)``), and
``||G||_2 <= max(lam / (1 - p eps), e_G)`` (``T^T T`` is positive semidefinite, so no
eigenvalue of ``G`` is below ``-e_G``). Hence ``||T||_2^2 <= lam + p eps ||G||_2 + e_G``,
and its square root (rounded up) is
the upper bound; the witness is the same inverse iteration on ``G``. Only ``s_1`` is
recorded: as square roots of Gram eigenvalues the other singular values would be accurate
only to ``N eps s_1^2 / s_i``. The relative allowance is ``p eps / 2 + gamma_N
||T||_1 ||T||_inf / (2 s_1^2)``: tighter than the SVD's ``p eps`` unless ``|T|`` is much
larger than ``T`` in norm.

*Lanczos*: an estimate, not a bound; its Ritz vector becomes a witness
(:mod:`liftedilc.certification.witness`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
import scipy.fft
import scipy.linalg as sla

from liftedilc._validate import as_int, as_positive, as_vector
from liftedilc.errors import InvalidChoiceError, ParameterError

from . import _operator as ops
from .bounds import _choose_taps, frequency_bound
from .tolerances import (
    DENSE_SVD_FACTOR,
    EPS,
    LANCZOS_MAXITER,
    LANCZOS_RTOL,
    TAIL_RTOL,
    UNIT_ROUNDOFF,
)
from .witness import sinusoid


@dataclass(frozen=True)
class DenseNorm:
    """Dense bound: computed ``value`` and the rigorous ``upper = value + tolerance``.

    Returned by :func:`norm_dense`.

    Parameters
    ----------
    value : float
        The computed largest singular value.
    upper : float
        ``value + tolerance``: a rigorous upper bound on ``||T||_2``.
    tolerance : float
        The rounding allowance (``p eps value / (1 - p eps)`` for the SVD; module notes).
    vector : ndarray
        A top right singular vector, to rounding (a witness).
    singular_values : ndarray
        All computed singular values, descending (``engine="gram"``: the top one only,
        module notes).
    engine : str
        ``"svd"`` or ``"gram"`` (:data:`DENSE_ENGINES`).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification import norm_dense
    >>> r = norm_dense(np.diag([3.0, 1.0]))
    >>> r.singular_values, bool(r.tolerance < 1e-12)
    (array([3., 1.]), True)
    """

    value: float
    upper: float
    tolerance: float
    vector: np.ndarray = field(repr=False, compare=False)
    singular_values: np.ndarray = field(repr=False, compare=False)
    engine: str = "svd"


@dataclass(frozen=True)
class LanczosNorm:
    """Matrix-free estimate of ``||T||_2`` (top Ritz value of ``T^T T``), not a bound.

    Returned by :func:`norm_lanczos`.

    Parameters
    ----------
    value : float
        The estimate.
    iterations : int
        Lanczos steps taken.
    vector : ndarray
        The unit Ritz vector (turned into a rigorous lower bound by
        :func:`~liftedilc.certification.witness.witness_from_vector`).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification import norm_lanczos
    >>> r = norm_lanczos(np.diag([3.0, 1.0, 2.0]))
    >>> round(r.value, 12), r.iterations
    (3.0, 3)
    """

    value: float
    iterations: int
    vector: np.ndarray = field(repr=False, compare=False)



#: The dense engines of :func:`norm_dense`: the SVD, and the top eigenvalue of the Gram
#: matrix ``T^T T`` (module notes).
DENSE_ENGINES = ("svd", "gram")


def norm_dense(T, *, dense_factor: float = DENSE_SVD_FACTOR, engine: str = "svd",
               structured: float | None = None) -> DenseNorm:
    """``||T||_2`` by a dense SVD or Gram eigenvalues (the reference) with its rounding
    allowance (module notes).

    Parameters
    ----------
    T : operator
        A square operator (formed densely: ``O(N^3)``).
    dense_factor : float
        ``p(N) = dense_factor N`` in the allowance (default ``DENSE_SVD_FACTOR``).
    engine : {"svd", "gram"}
        ``"svd"``: the singular values of ``T``; ``"gram"``: the eigenvalues of ``fl(T^T
        T)`` (about half the time, the allowance of the module notes).
    structured : float, optional
        The operator's structured rounding allowance (``_operator.structured_allowance``:
        a composite map's matvec rounding), when the caller has computed it; by default
        computed here.

    Returns
    -------
    DenseNorm
        The computed norm, its rigorous upper bound and the top singular vector.

    Raises
    ------
    SystemTypeError
        If ``T`` is not an operator (or is complex).
    DimensionError
        If ``T`` is not square or is empty.
    InvalidChoiceError
        If ``engine`` is not one of :data:`DENSE_ENGINES`.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification import norm_dense
    >>> r = norm_dense(np.diag([3.0, 1.0]))
    >>> round(r.value, 12), r.upper > 3.0
    (3.0, True)
    >>> g = norm_dense(np.diag([3.0, 1.0]), engine="gram")
    >>> bool(3.0 <= g.upper < 3.0 + 1e-13), g.engine
    (True, 'gram')
    """
    if engine not in DENSE_ENGINES:
        raise InvalidChoiceError(f"engine must be one of {DENSE_ENGINES}, got {engine!r}")
    op = ops.square_operator(T)
    if structured is None:
        structured = ops.structured_allowance(op)
    N = op.shape[0]
    A = ops.dense_matrix(op)
    # Power-of-two scaling is exact; it keeps ||A||^2 inside the float range. (The Gram
    # bound needs |A| too: one pass, its memory then the Gram matrix's.)
    absA = np.abs(A) if engine == "gram" else None
    e = ops.pow2_exponent(A) if absA is None else \
        ops.pow2_exponent_of_max(float(np.max(absA)) if absA.size else 0.0)
    As = np.ldexp(A, -e) if e else A
    if engine == "gram":
        s, upper, v = _gram_bound(As, dense_factor, np.abs(As) if e else absA)
        if e:
            s, upper = np.ldexp(s, e), math.ldexp(upper, e)
        # Exact when s_1 <= upper <= 2 s_1 (Sterbenz); otherwise rounded up until s_1 +
        # tol, the recorded bound, is at least upper again.
        tol = upper - float(s[0])
        while float(s[0]) + tol < upper:
            tol = float(np.nextafter(tol, math.inf))
    else:
        # Singular values only (no U, V: a third of the cost of the full SVD, measured);
        # the bound needs s_1 alone, the witness a vector with ||A v|| = s_1 (below).
        s = sla.svd(As, compute_uv=False, lapack_driver="gesdd")
        v = _top_right_vector(As, float(s[0]))
        if e:
            s = np.ldexp(s, e)
        # ||E||_2 <= p eps ||A||_2 and ||A||_2 <= s_1 + ||E||_2
        #   =>  ||E||_2 <= p eps s_1 / (1 - p eps)
        pe = dense_factor * N * EPS
        tol = pe * float(s[0]) / (1 - pe)
    # A composite map formed column by column carries its matvec rounding into A (absolute,
    # relative to its intermediate scale): ||A - T||_2 <= ||A - T||_F <= sqrt(N) per column.
    tol += math.sqrt(N) * structured * (1 + 4 * EPS)
    return DenseNorm(float(s[0]), float(s[0]) + tol, tol, v, s, engine)


def _gram_bound(As: np.ndarray, dense_factor: float, absA: np.ndarray | None = None
                ) -> tuple[np.ndarray, float, np.ndarray]:
    """``[s_1]`` from the top eigenvalue of ``G = fl(A^T A)``, the rigorous upper bound on
    ``||A||_2`` (module notes) and a top eigenvector of ``G`` (the witness). ``absA``:
    ``|A|`` when the caller has it (its memory then holds ``G``)."""
    N = As.shape[0]
    u = UNIT_ROUNDOFF
    if absA is None:
        absA = np.abs(As)
    pe = dense_factor * N * EPS
    gN = N * u / (1 - N * u)
    # ||A||_1 ||A||_inf >= || |A| ||_2^2, each column/row sum exact to gamma_N (relative).
    prod = float(np.max(absA.sum(axis=0))) * float(np.max(absA.sum(axis=1))) \
        * (1 + 5 * N * u)
    # Products below the normal range round to absolute 2^-1074 each (N per entry).
    gram_error = gN * prod + N * N * float(np.finfo(float).smallest_subnormal)
    # The product of before, into |A|'s memory (the same numbers: tested bit for bit).
    G = np.matmul(As.T, As, out=absA) if absA.flags.c_contiguous else As.T @ As
    # All eigenvalues (the standard route, as robust as the SVD's values): an index subset
    # (dsyevr, il = iu = N) returns no eigenvalue at all for a fully degenerate G. The
    # tridiagonal route computes them bit for bit as scipy.linalg.eigvalsh does (a stored
    # certificate's dense tolerance is re-checked to its last digits) and keeps the
    # reduction for the witness.
    top, v, intact = _gram_top(G, As)
    top = max(top, 0.0)
    # ||G||_2 = max(lam_max, -lam_min) with lam_min >= -gram_error (A^T A is PSD) and
    # lam_max <= top + pe ||G||_2.
    norm_G = max(top / (1 - pe), gram_error)
    bound2 = (top + pe * norm_G + gram_error) * (1 + 4 * u)
    upper = math.sqrt(bound2) * (1 + 2 * u)
    if v is None or top == 0.0:
        # Inverse iteration on G (formed again where the reduction overwrote it).
        v = _top_right_vector(As, math.sqrt(top), G if intact else None)
    return np.array([math.sqrt(top)]), upper, v


#: ``dsyevr`` scales a matrix whose largest entry lies outside ``[2^-485, 2^255.5]``
#: (LAPACK's ``RMIN``, ``RMAX``) before its reduction: :func:`_gram_top` takes the
#: tridiagonal route for matrices inside a narrower range only, where the eigenvalues are
#: those of the unscaled reduction.
_TRIDIAGONAL_RANGE = (2.0**-480, 2.0**250)


@functools.lru_cache(maxsize=64)
def _syevr_lwork(N: int) -> int | None:
    """``eigvalsh``'s own workspace query for ``N x N`` float matrices (scipy's helper:
    the same rounding of it); a function of ``N`` and the LAPACK library only."""
    try:
        return int(sla.lapack._compute_lwork(
            sla.get_lapack_funcs("syevr_lwork", (np.zeros((1, 1)),)), n=N, lower=1)[0])
    except (AttributeError, TypeError, ValueError, IndexError):
        return None


def _gram_top(G: np.ndarray, As: np.ndarray) -> tuple[float, np.ndarray | None, bool]:
    """``(lam, v, intact)``: the largest eigenvalue of ``G`` (its lower triangle) exactly as
    ``scipy.linalg.eigvalsh`` computes it, a unit eigenvector for it (``O(N^2)`` beyond
    the values; None where the tridiagonal route does not apply or its solvers fail), and
    whether ``G`` is unchanged (the route reduces it in place; ``G = fl(As^T As)`` is
    formed again if a LAPACK call refuses it after that).

    ``eigvalsh`` (LAPACK ``dsyevr``, all values, no vectors, lower triangle) reduces ``G``
    to tridiagonal form by ``dsytrd`` in the workspace it leaves (its own query less ``5
    N``: the block size of the reduction follows from it) and takes the values by
    ``dsterf``: the same calls here give the same numbers (tested bit for bit). The
    reduction ``G = Q T Q^T`` is then kept: the top eigenvector of ``T`` (``dstein``:
    inverse iteration on the tridiagonal) back-transformed by the reduction's reflectors
    (``dormqr``) instead of an ``O(N^3)`` LU of ``G``.
    """
    N = G.shape[0]
    # max |G_ij| is the largest diagonal entry (Cauchy-Schwarz, to rounding: the range
    # below keeps a factor 2^5 from LAPACK's).
    big = float(np.max(np.diagonal(G))) if N else 0.0
    lwork = _syevr_lwork(N)
    if N < 2 or lwork is None or not _TRIDIAGONAL_RANGE[0] < big < _TRIDIAGONAL_RANGE[1]:
        return float(sla.eigvalsh(G, check_finite=False)[-1]), None, True
    # The lower triangle in LAPACK's column-major layout, as eigvalsh passes it. For a
    # contiguous A numpy forms A^T A by a symmetric rank-k update and copies its triangle:
    # then G^T is that matrix bit for bit, reduced in place without a copy. Otherwise (a
    # general product, e.g. of a row-reversed A: not symmetric in the last bits, most
    # often seen on a row and a column already) a column-major copy.
    sym = G.flags.c_contiguous and np.array_equal(G[-1], G[:, -1]) and \
        np.array_equal(G[N // 2], G[:, N // 2]) and np.array_equal(G, G.T)
    Gf = G.T if sym else np.asfortranarray(G)
    c, d, e, tau, info = sla.lapack.dsytrd(Gf, lower=1, lwork=max(lwork - 5 * N, 1),
                                           overwrite_a=1)
    intact = not np.shares_memory(c, G)
    w, info2 = sla.lapack.dsterf(d, e) if info == 0 else (None, -1)
    if info2 != 0:
        # (Not seen: the standard route on the Gram matrix, formed again if overwritten.)
        return float(sla.eigvalsh(G if intact else As.T @ As, check_finite=False)[-1]), \
            None, intact
    top = float(w[-1])
    # Inverse iteration on T at the computed eigenvalue, T taken as one block (no split
    # points needed for one vector; the check below decides whether it is a top vector).
    z, info = sla.lapack.dstein(d, e, w[-1:], np.ones(N, dtype=np.int32),
                                np.full(N, N, dtype=np.int32))
    y = np.array(z[:, 0])
    ny = float(np.linalg.norm(y))
    # A top vector to rounding (y^T T y >= top (1 - 1e-12)): it carries over to G (the
    # reduction is orthogonal to rounding), else inverse iteration on G decides.
    if info != 0 or not ny > 0.0 or not float(
            y @ (d * y) + 2.0 * (y[1:] @ (e * y[:-1]))) >= top * (1 - 1e-12) * ny * ny:
        return top, None, intact
    # Q = diag(1, Q'), Q' in QR form: its reflectors start one row below the diagonal of
    # the reduced matrix. The columns from row 1 on, read with the leading dimension N, are
    # a contiguous N x (N - 1) column-major view (its last row, never read for N - 1 rows
    # of y, is the next column's first entry): no copy for dormqr (one column: the
    # unblocked dorm2r, lwork 1).
    flat = c.reshape(-1, order="F")
    refl = flat[1:1 + N * (N - 1)].reshape((N, N - 1), order="F")
    qy, _, info = sla.lapack.dormqr(b"L", b"N", refl, tau, y[1:, None], 1)
    if info != 0:
        return top, None, intact
    y[1:] = qy[:, 0]
    return top, y / np.linalg.norm(y), intact


#: Inverse-iteration steps for the dense witness vector (each converges by the ratio of
#: the shift's error, ``~ N eps``, to the relative gap below ``s_1^2``).
DENSE_WITNESS_STEPS = 3


def _top_right_vector(A: np.ndarray, s1: float, G: np.ndarray | None = None) -> np.ndarray:
    """A unit vector with ``||A v|| = s_1`` to rounding, without the SVD's vectors.

    Inverse iteration on ``A^T A - mu I`` with ``mu = s_1^2 (1 + 4 N eps)`` just above the
    top eigenvalue: one Gram product (``G``, when the caller has it: overwritten) and one
    LU (``O(N^3)`` in BLAS-3, a fraction of the singular vectors of the SVD), each step
    converging by ``~ N eps / gap``. Any vector of a cluster of top singular values is as
    good: it is only a witness, whose ``||A v||`` the caller recomputes with rounding
    bounds. Krylov methods stall on such clusters (the Toeplitz sections' top singular
    values crowd together as N grows).
    """
    N = A.shape[0]
    if s1 == 0.0 or N == 1:
        v = np.zeros(N)
        v[0] = 1.0
        return v
    # To s_1 ~ 1 by a power of two (exact, the vector is the same): the LU's pivots are
    # ~ N eps s_1^2, and at s_1 = 1e-70 two solves would overflow before converging.
    # (A product with 2^-k, not np.ldexp: the same numbers, a fraction of the time.)
    k = math.frexp(s1)[1] if not 0.25 <= s1 <= 4.0 else 0
    if k:
        A, s1 = A * 2.0**-k, math.ldexp(s1, -k)
        if G is not None:
            G *= 2.0**(-2 * k)
    v = A[int(np.argmax(np.einsum("ij,ij->i", A, A)))].copy()   # a large row of A
    v /= np.linalg.norm(v)
    if G is None:
        G = A.T @ A
    G[np.diag_indices(N)] -= s1 * s1 * (1 + 4 * N * EPS)
    with np.errstate(all="ignore"):
        lu = sla.lu_factor(G, overwrite_a=True, check_finite=False)
        for _ in range(DENSE_WITNESS_STEPS):
            w = sla.lu_solve(lu, v, check_finite=False)
            nw = np.linalg.norm(w)
            if not (np.isfinite(nw) and nw > 0):
                break
            v = w / nw
    return v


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

    def __init__(self, op, tail_rtol: float = 0.0):
        N = op.shape[0]
        column = ops.causal_column(op)
        if column is not None:
            taps, lead = column, 0
            if tail_rtol > 0:
                # Drop a negligible tail: a shorter FFT. Only the search uses it; the
                # bound is recomputed with the exact operator.
                n, _ = _choose_taps(taps, tail_rtol, N)
                taps = taps[:n]
        else:
            taps, lead = ops.band(op)
        self.N, self.lead = N, lead
        # Output samples lead .. lead + N - 1 of the full convolution: the FFT must hold
        # N + len(taps) - 1 samples and reach index lead + N - 1 (lead may exceed len(taps)).
        self.L = scipy.fft.next_fast_len(max(N + len(taps), lead + N), real=True)
        self.F = scipy.fft.rfft(taps, self.L)

    def matvec(self, x: np.ndarray) -> np.ndarray:
        y = scipy.fft.irfft(self.F * scipy.fft.rfft(x, self.L), self.L)
        return y[self.lead:self.lead + self.N]


class _FFTBlock:
    """Cached-FFT ``T^T T`` of a block causal Toeplitz operator, for the Lanczos search.

    Only the search uses it; the witness is recomputed by the checked convolution.
    """

    def __init__(self, H: np.ndarray):
        self.N, self.p, self.m = H.shape
        self.L = ops.block_fft_length(self.N, self.N)
        self.F = scipy.fft.rfft(H, self.L, axis=0)
        self.FT = np.conj(np.swapaxes(self.F, 1, 2))

    def ata(self, x: np.ndarray) -> np.ndarray:
        X = scipy.fft.rfft(x.reshape(self.N, self.m, 1), self.L, axis=0)
        Y = scipy.fft.irfft(self.F @ X, self.L, axis=0)[:self.N]
        # T^T y is the correlation: the adjoint symbol on the zero-padded output.
        Z = scipy.fft.irfft(self.FT @ scipy.fft.rfft(Y, self.L, axis=0), self.L, axis=0)
        return Z[:self.N].reshape(-1)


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

    Parameters
    ----------
    T : operator
        A square operator (only its matvec and rmatvec are used).
    v0 : array_like, optional
        Start vector (nonzero, length ``N``).
    rtol : float
        Stop when the Ritz value changes by less than ``rtol`` (relative) over 10 steps.
    maxiter : int
        Largest number of Lanczos steps.
    seed : int
        Seed of the random start for non-Toeplitz operators.

    Returns
    -------
    LanczosNorm
        The estimate, the steps taken and the Ritz vector.

    Raises
    ------
    SystemTypeError, DimensionError
        As in :func:`norm_dense`.
    ParameterError
        If ``rtol`` is not positive, ``maxiter < 1`` or ``v0`` is zero.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc import CausalToeplitz
    >>> from liftedilc.certification import norm_lanczos, norm_dense
    >>> T = CausalToeplitz(0.8 ** np.arange(50))
    >>> abs(norm_lanczos(T).value - norm_dense(T).value) < 1e-10
    True
    """
    lin = ops.square_operator(T)
    N = lin.shape[0]
    rtol = as_positive(rtol, "rtol")
    maxiter = as_int(maxiter, "maxiter", minimum=1)
    toeplitz = ops.scalar_toeplitz(lin)
    if v0 is None and toeplitz:
        v0 = peak_start_vector(lin, frequency_bound(lin).omega_peak)
    elif v0 is None:
        v0 = np.random.default_rng(seed).standard_normal(N)
    v0 = as_vector(v0, "v0", length=N)
    if not np.any(v0):
        raise ParameterError("v0 must not be the zero vector")
    # The recurrence runs on 2^-e T (exact scaling): its squared norms must not overflow.
    e = ops.pow2_exponent(ops.matvec(lin, v0 / ops.norm2(v0)))

    def scaled(y):
        return np.ldexp(y, -e) if e else y

    if toeplitz:
        op = _FFTToeplitz(lin, TAIL_RTOL)
        theta, vec, steps = _lanczos_extreme(lambda x: scaled(op.matvec(x)[::-1]), v0,
                                             rtol=rtol, maxiter=maxiter,
                                             symmetric_indefinite=True)
        value = math.ldexp(abs(theta), e)
    else:
        H = ops.block_column(lin)
        # 2^-e T: the same scaling as the other operators (exact).
        blk = None if H is None else _FFTBlock(np.ldexp(H, -e) if e else H)

        def ata(x):
            if blk is not None:
                return blk.ata(x)
            return scaled(ops.rmatvec(lin, scaled(ops.matvec(lin, x))))

        theta, vec, steps = _lanczos_extreme(ata, v0, rtol=rtol, maxiter=maxiter,
                                             symmetric_indefinite=False)
        value = math.ldexp(math.sqrt(max(theta, 0.0)), e)
    return LanczosNorm(value, steps, vec / np.linalg.norm(vec))


def peak_start_vector(T, omega: float) -> np.ndarray:
    """Sine-windowed sinusoid at ``omega`` with the phase that maximizes ``|v^T J T v|``.

    A 2 x 2 Rayleigh-Ritz of ``J T`` on the two phases; a good Lanczos start for
    Toeplitz operators (about 3e-5 relative below ``||T||`` at N = 4000, measured).

    Parameters
    ----------
    T : operator
        A square operator (Toeplitz ones use a cached-FFT matvec).
    omega : float
        Frequency (rad/sample), usually the peak of :func:`frequency_bound`.

    Returns
    -------
    ndarray, shape (N,)
        A unit vector in the span of the two phases of the windowed sinusoid.

    Raises
    ------
    SystemTypeError, DimensionError
        As in :func:`norm_dense`.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc import CausalToeplitz
    >>> T = CausalToeplitz(0.8 ** np.arange(200))   # ||T||_2 < sup |1/(1 - 0.8 z^-1)| = 5
    >>> from liftedilc.certification import norm_dense
    >>> from liftedilc.certification.norms import peak_start_vector
    >>> v = peak_start_vector(T, 0.0)
    >>> ratio = np.linalg.norm(T.matvec(v)) / np.linalg.norm(v)
    >>> bool(abs(ratio - norm_dense(T).value) < 1e-3 * ratio)
    True
    """
    lin = ops.square_operator(T)
    N = lin.shape[0]
    V = np.column_stack([sinusoid(N, omega, 0.0), sinusoid(N, omega, math.pi / 2)])
    Qb, _ = np.linalg.qr(V)
    if ops.scalar_toeplitz(lin):
        op = _FFTToeplitz(lin)
        W = np.column_stack([op.matvec(Qb[:, i]) for i in range(2)])[::-1]
    else:
        W = np.column_stack([ops.matvec(lin, Qb[:, i]) for i in range(2)])[::-1]
    H = Qb.T @ W
    ev, evec = np.linalg.eigh((H + H.T) / 2)
    i = 0 if -ev[0] > ev[-1] else -1
    return Qb @ evec[:, i]



__all__ = ["DENSE_ENGINES", "DENSE_WITNESS_STEPS", "DenseNorm", "LanczosNorm", "norm_dense",
           "norm_lanczos",
           "peak_start_vector"]
