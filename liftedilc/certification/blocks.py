"""Certificates of block (MIMO) maps: matrix symbols, matrix Bernstein, vector witnesses.

A square block lower-triangular Toeplitz map ``T`` (``p x p`` blocks ``H_0, ..., H_{N-1}``,
time-major, ``docs/theory/mimo.md``) is certified as a SISO one, with ``|p(w)|`` replaced
by ``sigma_max(P(w))``, ``P(w) = sum_k H_k e^{-jkw}``:

* **spectral radius**: ``T`` is block triangular with ``H_0`` on every diagonal block, so
  its eigenvalues are those of ``H_0``, each ``N`` times: ``rho(T) = rho(H_0)`` exactly.
  The ``p x p`` eigenproblem is enclosed rigorously: ``rho <= ||H_0^k||_2^{1/k}`` and
  ``rho >= (|tr H_0^k| / p)^{1/k}`` for ``k = 2^j``, with the rounding of the repeated
  squaring bounded entrywise (``|fl(XY) - XY| <= gamma_p |X||Y|``, Higham 2002, Sec. 3.5).
* **upper bound** on ``||T_N||_2``: ``T_N`` is a section of the block Laurent operator of
  ``P_N``, so ``||T_N||_2 <= sup_w sigma_max(P_N(w))``. Split ``P_N = P_n + tail`` with
  ``||tail(w)||_2 <= sum_{k>=n} ||H_k||_F`` (Frobenius norms of the dropped blocks: cheap
  and at least the spectral norms) and bound ``sup sigma_max(P_n)`` by the one
  sup-on-a-grid engine, :func:`~liftedilc.certification.symbol.symbol_sup_bound` (its
  module notes give the cell bounds, matrix Bernstein and the rounding).
* **witness**: the top right singular vector ``x`` of ``P_n(w*)`` at the peak, sent as a
  sine-windowed vector sinusoid ``v_t = w_t Re(x e^{j(w* t + phi)})`` (time-major);
  ``||T v|| / ||v||`` minus its rounding allowance and the dropped tail is a rigorous lower
  bound on ``||T_N||_2``.

Rounding: the symbol values as in :mod:`~liftedilc.certification.symbol`, and the block
convolutions of the witness by the SISO convolution allowance per channel pair.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from liftedilc._validate import as_int
from liftedilc.errors import NumericalError, UnstableLoopError
from liftedilc.operators.statespace import current_markov_policy, markov_parameters_extended

from . import _operator as ops
from .symbol import FrequencyBound, _direct_symbol, block_norms, symbol_sup_bound
from .symbol import infl as _infl
from .tolerances import (
    BLOCK_REFINE_BUDGET,
    BLOCK_SVD_FACTOR,
    EPS,
    GRID_RTOL,
    MARKOV_ROUNDING_FACTOR,
    MAX_GRID,
    MAX_TAPS,
    TAIL_RTOL,
    TAIL_SAFETY,
    UNIT_ROUNDOFF,
)

#: Most scalar multiply-adds (taps x order^2 x inputs) of the extended-precision Markov
#: check; longer impulse responses are checked on their first taps and the discrepancy
#: scaled.
MARKOV_CHECK_MAX_OPS = 2**27

#: Rows ``C A^r`` held at once by :func:`_row_norm_sum` (memory ``block x p x order``).
_ROW_BLOCK = 1024


# -----------------------------------------------------------------------------------------
# taps, norms, convolutions
# -----------------------------------------------------------------------------------------
def block_tail_sums(H: np.ndarray) -> np.ndarray:
    """``S[k] >= sum_{j>=k} ||H_j||_2`` (Frobenius norms, inflated), ``S[N] = 0``.

    Parameters
    ----------
    H : numpy.ndarray, shape (N, p, m)
        Block taps (a SISO column as ``(N, 1, 1)``).

    Returns
    -------
    numpy.ndarray, shape (N + 1,)
        The tail sums, inflated to cover the rounding of the norms and the sums.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.blocks import block_tail_sums
    >>> block_tail_sums(np.array([3.0, 4.0, 0.5]).reshape(3, 1, 1)).round(12)
    array([7.5, 4.5, 0.5, 0. ])
    """
    F = block_norms(H)
    S = np.concatenate([np.cumsum(F[::-1])[::-1], [0.0]])
    return S * _infl(H.shape[0])


def choose_block_taps(H: np.ndarray, tail_rtol: float, max_taps: int = MAX_TAPS
                      ) -> tuple[int, float]:
    """Taps kept ``n`` (tail below ``tail_rtol * ||H||_F``) and the tail bound.

    Parameters
    ----------
    H : numpy.ndarray, shape (N, p, m)
        Block taps.
    tail_rtol : float
        Relative size of the tail that may be dropped.
    max_taps : int
        Most taps kept.

    Returns
    -------
    n : int
        Taps kept, ``1 <= n <= min(N, max_taps)``.
    tail : float
        ``block_tail_sums(H)[n]``, the bound on what is dropped.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.blocks import choose_block_taps
    >>> n, tail = choose_block_taps(np.array([1.0, 0.5, 1e-12]).reshape(3, 1, 1), 1e-10)
    >>> n, bool(1e-12 <= tail < 1.001e-12)
    (2, True)
    """
    S = block_tail_sums(H)
    scale = ops.norm2(H)
    ok = np.flatnonzero(S <= tail_rtol * scale)
    n = int(ok[0]) if ok.size else H.shape[0]
    n = max(1, min(n, max_taps, H.shape[0]))
    return n, float(S[n])


# -----------------------------------------------------------------------------------------
# spectral radius of the leading block
# -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BlockRadius:
    """``rho(H_0)`` (the radius of the whole block triangular map) with its enclosure.

    Returned by :func:`leading_block_radius`.

    Parameters
    ----------
    value : float
        The computed spectral radius (largest ``|eigenvalue|`` of ``H_0``).
    lower, upper : float
        Rigorous enclosure ``lower <= rho(H_0) <= upper``.
    method : str
        How the enclosure was obtained.
    exact : bool
        True for a triangular ``H_0`` (the radius is a diagonal entry, exactly).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.blocks import leading_block_radius
    >>> r = leading_block_radius(np.array([[0.5, 0.0], [1.0, 0.2]]))
    >>> r.value, r.exact
    (0.5, True)
    """

    value: float
    lower: float
    upper: float
    method: str
    exact: bool


def leading_block_radius(H0: np.ndarray, *, max_squarings: int = 60) -> BlockRadius:
    """Spectral radius of a ``p x p`` block with a rigorous enclosure (module notes).

    Parameters
    ----------
    H0 : array_like, shape (p, p)
        The leading block.
    max_squarings : int
        Most repeated squarings ``H_0^(2^j)`` of the enclosure, keyword-only.

    Returns
    -------
    BlockRadius
        The radius and its enclosure (exact for a triangular block).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.blocks import leading_block_radius
    >>> r = leading_block_radius(np.array([[0.5, 2.0], [-1.0, 0.3]]))
    >>> bool(r.lower <= r.value <= r.upper), round(r.value, 6)
    (True, 1.466288)
    """
    A = np.asarray(H0, dtype=float)
    p = A.shape[0]
    value = float(np.max(np.abs(np.linalg.eigvals(A))))
    if np.array_equal(A, np.tril(A)) or np.array_equal(A, np.triu(A)):
        r = float(np.max(np.abs(np.diag(A))))
        return BlockRadius(r, r, r, "leading block H_0 triangular: max |diag(H_0)|", True)
    u = UNIT_ROUNDOFF
    gp = p * u / (1 - p * u)
    X, E = A.copy(), np.zeros_like(A)
    lo, hi = 0.0, math.inf
    k = 1
    for _ in range(max_squarings + 1):
        absX = np.abs(X)
        nX = float(np.linalg.norm(X, 2)) * (1 + BLOCK_SVD_FACTOR * p * EPS)
        nE = ops.norm2(E) * (1 + 4 * p * u)
        if nX + nE == 0.0:
            hi = 0.0                      # H_0^k = 0 exactly: nilpotent
            break
        if math.isfinite(nX + nE):
            hi = min(hi, (nX + nE) ** (1.0 / k) * (1 + 4 * u))
        # |tr Z| >= |fl(tr X)| - gamma_p sum |X_ii| - tr E (the sum may cancel).
        tr = abs(float(np.trace(X))) - (gp * float(np.sum(np.abs(np.diag(X))))
                                         + float(np.trace(E))) * (1 + (p + 2) * u)
        if tr > 0:
            lo = max(lo, (tr / p) ** (1.0 / k) * (1 - 4 * u))
        if not 1e-100 < nX < 1e100 or nE > nX:
            break                         # the next square would leave the float range
        E = (gp * absX @ absX + absX @ E + E @ absX + E @ E) * (1 + 4 * p * u)
        X = X @ X
        k *= 2
    return BlockRadius(value, lo, hi, (
        "eigenvalues of the leading block H_0 (each N-fold: block triangular Toeplitz); "
        f"enclosure from |tr H_0^k|/p and ||H_0^k||_2, k up to {k}, rounding bounded"), False)


def matrix_symbol_bound(H, *, grid_rtol: float = GRID_RTOL, max_grid: int = MAX_GRID,
                        budget: float = BLOCK_REFINE_BUDGET) -> FrequencyBound:
    """Rigorous upper bound on ``sup_w sigma_max(sum_k H_k e^{-jkw})``.

    The block name of :func:`~liftedilc.certification.symbol.symbol_sup_bound` (the one
    sup-on-a-grid engine).

    Parameters
    ----------
    H : array_like, shape (n, p, m)
        The taps.
    grid_rtol : float
        Target relative excess of the cell bounds over the grid maximum, keyword-only.
    max_grid : int
        Largest FFT grid, keyword-only.
    budget : float
        Most work (tap x entry evaluations) of the local refinement, keyword-only.

    Returns
    -------
    FrequencyBound
        ``upper`` the rigorous bound; ``grid_max``/``omega_peak`` the best evaluated point.

    Raises
    ------
    ParameterError
        ``max_grid`` below 16.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.blocks import matrix_symbol_bound
    >>> H = np.array([[[1.0, 0.0], [0.0, 0.5]], [[0.5, 0.0], [0.0, 0.0]]])
    >>> b = matrix_symbol_bound(H)          # sup = 1.5 at w = 0
    >>> bool(1.5 <= b.upper < 1.5 + 1e-8)
    True
    """
    return symbol_sup_bound(np.asarray(H, dtype=float), grid_rtol=grid_rtol,
                            max_grid=max_grid, budget=budget)


def block_frequency_bound(H: np.ndarray, *, tail_rtol: float = TAIL_RTOL,
                          grid_rtol: float = GRID_RTOL, max_grid: int = MAX_GRID,
                          max_taps: int = MAX_TAPS) -> FrequencyBound:
    """``||T_N||_2 <= sup sigma_max(P_n) + sum_{k>=n} ||H_k||_F`` for the block column ``H``.

    Parameters
    ----------
    H : numpy.ndarray, shape (N, p, m)
        First block column of the causal block Toeplitz map ``T_N``.
    tail_rtol : float
        Taps whose l1 norm (of the block norms) is below ``tail_rtol`` times the taps'
        2-norm are dropped and bounded instead (default :data:`TAIL_RTOL`).
    grid_rtol : float
        Target relative excess of the cell bounds over the grid maximum (default
        :data:`GRID_RTOL`).
    max_grid : int
        Largest FFT grid (default :data:`MAX_GRID`).
    max_taps : int
        Most taps kept (default :data:`MAX_TAPS`).

    Returns
    -------
    FrequencyBound
        ``upper >= ||T_N||_2`` for this ``N`` (``all_N`` False).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.blocks import block_frequency_bound
    >>> H = np.array([[[1.0, 0.0], [0.0, 0.5]], [[0.5, 0.0], [0.0, 0.0]]])
    >>> b = block_frequency_bound(H)       # channel (0, 0) is 1 + 0.5 z^-1: sup 1.5
    >>> b.n_taps, bool(1.5 <= b.upper < 1.5 + 1e-8)
    (2, True)
    """
    n, tail = choose_block_taps(H, tail_rtol, max_taps)
    b = matrix_symbol_bound(H[:n], grid_rtol=grid_rtol, max_grid=max_grid)
    return FrequencyBound(b.poly_upper + tail, b.poly_upper, b.grid_max, b.omega_peak,
                          b.n_taps, b.grid_size, tail, b.remainder, b.rounding, False,
                          f"N-tap block polynomial, {n} block taps kept, stored tail "
                          "sum ||H_k||_F added; " + b.method)


# -----------------------------------------------------------------------------------------
# the N-independent bound from a block realization
# -----------------------------------------------------------------------------------------
def block_realization_tail_bound(real, n: int, *, max_k0: int = 2**30) -> float:
    """Bound on ``sum_{k>=n} ||H_k||_2``, ``H_k = C A^{k-1} B`` (up to ``TAIL_SAFETY``).

    With ``q = ||A^k0||_2 < 1/2`` (repeated squaring of the diagonally balanced ``A``, an
    exact similarity) and ``k - n = i k0 + r``: ``||C A^{k-1} B|| <= ||C A^r|| q^i
    ||A^{n-1} B||``, so the tail is at most ``(sum_{r<k0} ||C A^r||_F) ||A^{n-1} B||_F / (1
    - q)`` (the scalar bound of :func:`~liftedilc.certification.realization_tail_bound`
    with matrix norms).

    Parameters
    ----------
    real : BlockRealization
        A discrete model.
    n : int
        First tap of the tail, ``n >= 1``.
    max_k0 : int
        Largest power ``k0`` tried for ``||A^k0||_2 <= 1/2``, keyword-only.

    Returns
    -------
    float
        ``TAIL_SAFETY`` times the analytic bound (0 for a static gain; ``inf`` when the
        powers of ``A`` overflow before they contract: no finite bound is computable).

    Raises
    ------
    UnstableLoopError
        If ``A`` is not Schur stable, or ``||A^k||_2`` stays above 1/2 up to ``max_k0``.
    ParameterError
        ``n < 1``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators import block_realization
    >>> from liftedilc.certification.blocks import block_realization_tail_bound
    >>> r = block_realization(np.diag([0.5, 0.2]), np.eye(2), np.eye(2), np.zeros((2, 2)))
    >>> exact = 0.5 ** 9 / (1 - 0.5)          # ||H_k||_2 = 0.5^(k-1), summed from k = 10
    >>> bool(exact <= block_realization_tail_bound(r, 10) <= 4 * exact)
    True
    """
    n = as_int(n, "n", minimum=1)
    if real.order == 0:
        return 0.0
    A = np.asarray(real.A, dtype=float)
    rho = float(np.max(np.abs(np.linalg.eigvals(A))))
    if not rho < 1.0:
        raise UnstableLoopError(
            f"the realization is not stable (spectral radius of A = {rho:.6g} >= 1): "
            "sup_w sigma_max(T(e^jw)) is not finite and no N-independent bound exists")
    Ab, S = sla.matrix_balance(A, permute=False)
    s = np.diag(S)
    Bb = np.asarray(real.B, dtype=float) / s[:, None]
    Cb = np.asarray(real.C, dtype=float) * s[None, :]
    Q, k0, powers = Ab.copy(), 1, [Ab]        # powers[j] = A^(2^j)
    while np.linalg.norm(Q, 2) > 0.5:
        if k0 >= max_k0:
            raise UnstableLoopError(
                f"||A^k||_2 stays above 1/2 up to k = {k0}: spectral radius {rho:.12g} too "
                "close to 1 for a tail bound")
        with np.errstate(over="ignore", invalid="ignore"):
            Q, k0 = Q @ Q, 2 * k0
        if not np.all(np.isfinite(Q)):
            # The powers' transient leaves the floating-point range before they contract
            # (an ill-conditioned realization: a 6th-order filter's companion form with its
            # poles near z = 1): no finite bound is computable, and inf is a true one.
            return math.inf
        powers.append(Q)
    q = float(np.linalg.norm(Q, 2))
    X = np.linalg.matrix_power(Ab, n - 1) @ Bb
    return TAIL_SAFETY * _row_norm_sum(Cb, powers, k0) * ops.norm2(X) / (1.0 - q)


def _row_norm_sum(C: np.ndarray, powers: list, k0: int) -> float:
    """``W = sum_{r<k0} ||C A^r||_F`` (``k0`` a power of two, ``powers[j] = A^(2^j)``).

    The row blocks double with the squared powers (``[R; R A^m]`` for the first ``m``
    blocks ``R``), then advance block by block with ``A^block``: a handful of matrix
    products instead of ``k0`` vector-matrix products. The powers are the ones the
    contraction test already formed; ``TAIL_SAFETY`` covers their rounding as it does
    ``||A^k0||``.
    """
    p = C.shape[0]
    rows = C
    j = 0
    while rows.shape[0] < p * min(k0, _ROW_BLOCK):
        rows = np.vstack([rows, rows @ powers[j]])
        j += 1

    def norms(R):
        return float(np.sum(np.sqrt(np.sum(R.reshape(-1, p * R.shape[1]) ** 2, axis=1))))

    W = norms(rows)
    if k0 * p > rows.shape[0]:
        step = powers[j]            # A^block
        for _ in range(k0 * p // rows.shape[0] - 1):
            rows = rows @ step
            W += norms(rows)
    return W


def markov_rounding_check(real, H: np.ndarray, allowance: float) -> float:
    """Twice the l1 (Frobenius) discrepancy of ``H`` to a long-double recomputation.

    By the route ``H`` was computed by (:func:`markov_route`: 256-sample blocks or single
    steps), in long double, over every sample
    (:func:`~liftedilc.operators.statespace.markov_parameters_extended`): the same
    amplification of the rounding, a unit roundoff 2048 times smaller, so the discrepancy
    is the float64 error to a few tenths of a percent (measured: the long-double error was
    1/500 to 1/740 of the float64 one; an estimate: the long-double error is taken to be at
    most the float64 one, not proven). A recomputation of a prefix scaled to the rest
    underestimated an error that grows along the blocks: 86 times for a double pole at
    0.9998 over 2**18 taps.

    Certificates written before the block test (``markov_policy("blocks")``) recompute
    it as they were written: by doubling ``[X, A^(2^j) X]`` on at most
    ``MARKOV_CHECK_MAX_OPS / (order^2 m)`` samples, scaled by ``n / kmax``."""
    n, p, m = H.shape
    order = real.order
    if order == 0 or n < 2:
        return 0.0
    extended = np.finfo(np.longdouble).eps < EPS
    if not np.all(np.isfinite(H)):
        raise NumericalError("the Markov parameters overflow in float64 (a fast-growing "
                             "transient of A): no rounding allowance can be formed")
    if current_markov_policy() == "checked":
        with np.errstate(all="ignore"):
            Hx = markov_parameters_extended(real.A, real.B, real.C, real.D, n)
            diff = np.asarray(H, float).astype(Hx.dtype) - Hx
            d = float(np.sum(np.sqrt(np.sum(diff * diff, axis=(1, 2))))) * (
                1 + 2 * (n + 1) * EPS)
        return _checked(d, allowance, extended)
    kmax = int(min(n, max(2, MARKOV_CHECK_MAX_OPS // (order * order * m))))
    dt = np.longdouble if extended else float
    with np.errstate(all="ignore"):
        A = np.asarray(real.A, float).astype(dt)
        X = np.asarray(real.B, float).astype(dt)[None]          # (1, order, m)
        P = A
        while X.shape[0] < kmax - 1:
            X = np.concatenate([X, np.einsum("ab,kbc->kac", P, X)])
            P = P @ P
        Hx = np.empty((kmax, p, m), dtype=dt)
        Hx[0] = np.asarray(real.D, float)
        Hx[1:] = np.einsum("ab,kbc->kac", np.asarray(real.C, float).astype(dt), X[:kmax - 1])
        diff = H[:kmax].astype(dt) - Hx
        d = float(np.sum(np.sqrt(np.sum(diff * diff, axis=(1, 2))))) * (1 + 2 * (kmax + 1) * EPS)
    if math.isfinite(d):
        d *= n / kmax
    return _checked(d, allowance, extended)


def _checked(d: float, allowance: float, extended: bool) -> float:
    if not math.isfinite(d):
        raise NumericalError("the Markov parameters overflow in the extended-precision check")
    if not extended and 2 * d > allowance:
        raise NumericalError(
            f"the block Markov parameters computed two ways differ by {d:.3e}, more than "
            f"their rounding allowance {allowance:.3e}, and no extended precision is available")
    return 2.0 * d


def block_sup_bound(real, *, tail_rtol: float = TAIL_RTOL, grid_rtol: float = GRID_RTOL,
                    max_grid: int = MAX_GRID, max_taps: int = MAX_TAPS) -> FrequencyBound:
    """N-independent ``sup_w sigma_max(T(e^{jw})) >= ||T_N||_2`` for every ``N``.

    ``real`` is a stable block realization (``A, B, C, D``, ``markov(n)``): its Markov
    parameters are truncated at ``n`` blocks (doubling ``n`` until
    :func:`block_realization_tail_bound` is below ``tail_rtol ||H_n||_F``), bounded by
    :func:`matrix_symbol_bound`, plus the tail and the Markov rounding allowance
    (``MARKOV_ROUNDING_FACTOR n order eps sum ||H_k||_F``, or twice the discrepancy to a
    long-double recomputation when larger).

    Parameters
    ----------
    real : BlockRealization
        A Schur-stable discrete model.
    tail_rtol : float
        Taps whose l1 norm (of the block norms) is below ``tail_rtol`` times the taps'
        2-norm are dropped and bounded instead (default :data:`TAIL_RTOL`).
    grid_rtol : float
        Target relative excess of the cell bounds over the grid maximum (default
        :data:`GRID_RTOL`).
    max_grid : int
        Largest FFT grid (default :data:`MAX_GRID`).
    max_taps : int
        Most taps kept (default :data:`MAX_TAPS`).

    Returns
    -------
    FrequencyBound
        ``upper >= ||T_N||_2`` for every ``N`` (``all_N`` True); ``tail`` includes the
        Markov rounding allowance.

    Raises
    ------
    UnstableLoopError
        If the realization is not Schur stable.
    NumericalError
        The Markov parameters computed two ways disagree beyond their rounding allowance
        and no extended precision is available to settle it.
    ParameterError
        ``max_taps < 2``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators import block_realization
    >>> from liftedilc.certification.blocks import block_sup_bound
    >>> r = block_realization(np.diag([0.5, 0.2]), np.eye(2), np.eye(2), np.zeros((2, 2)))
    >>> b = block_sup_bound(r)                # sup = 1 / (1 - 0.5) = 2 at w = 0
    >>> b.all_N, bool(2.0 <= b.upper < 2.0 + 1e-6)
    (True, True)
    """
    max_taps = as_int(max_taps, "max_taps", minimum=2)
    n = 256
    while True:
        H = np.asarray(real.markov(n), dtype=float)
        tail = block_realization_tail_bound(real, n) if real.order else 0.0
        if tail <= tail_rtol * ops.norm2(H) or n >= max_taps:
            break
        n = min(2 * n, max_taps)
    S = block_tail_sums(H)
    ok = np.flatnonzero(S <= tail_rtol * ops.norm2(H) / 4)
    m = max(1, int(ok[0])) if ok.size else n
    tail_total = tail + float(S[m])
    H = H[:m]
    b = matrix_symbol_bound(H, grid_rtol=grid_rtol, max_grid=max_grid)
    allow = MARKOV_ROUNDING_FACTOR * n * max(real.order, 1) * EPS * float(np.sum(block_norms(H)))
    allow = max(allow, markov_rounding_check(real, H, allow))
    upper = b.poly_upper + tail_total + allow
    return FrequencyBound(upper, b.poly_upper, b.grid_max, b.omega_peak, m, b.grid_size,
                          tail_total + allow, b.remainder, b.rounding, True,
                          f"block realization: {m} Markov parameters, tail bound from "
                          f"||A^k0|| < 1 (x{TAIL_SAFETY:g} safety), Markov rounding allowance "
                          "(checked in extended precision); " + b.method)



# -----------------------------------------------------------------------------------------
# the vector-sinusoid witness (its rounding allowance is in witness.py)
# -----------------------------------------------------------------------------------------
def peak_direction(H: np.ndarray, omega: float) -> np.ndarray:
    """Top right singular vector of ``P(omega)`` (largest entry real and positive).

    Parameters
    ----------
    H : numpy.ndarray, shape (n, p, m)
        The taps of ``P(w) = sum_k H_k e^{-jkw}``.
    omega : float
        Frequency in rad/sample (the peak of the bound).

    Returns
    -------
    numpy.ndarray of complex, shape (m,)
        Unit vector ``x`` with ``||P(omega) x|| = sigma_max(P(omega))``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.blocks import peak_direction
    >>> H = np.array([[[1.0, 0.0], [0.0, 0.5]], [[0.5, 0.0], [0.0, 0.0]]])
    >>> peak_direction(H, 0.0)                # P(0) = diag(1.5, 0.5): the first input
    array([1.+0.j, 0.+0.j])
    """
    (P0, _, _), _ = _direct_symbol(H, np.array([float(omega)]))
    _, _, vh = np.linalg.svd(P0[0])
    x = np.conj(vh[0])
    i = int(np.argmax(np.abs(x)))
    return x * (np.abs(x[i]) / x[i])


def vector_sinusoid(N: int, omega: float, direction, phase: float = 0.0) -> np.ndarray:
    """``v_t = w_t Re(x e^{j(omega t + phase)})`` stacked time-major, unit 2-norm.

    The window is ``w_t = sin(pi (t + 1) / (N + 1))``; a direction whose real part
    vanishes everywhere falls back to the window on every channel.

    Parameters
    ----------
    N : int
        Samples per channel.
    omega : float
        Frequency in rad/sample.
    direction : array_like of complex, shape (m,)
        The input direction ``x`` (e.g. from :func:`peak_direction`).
    phase : float
        Phase ``phi`` in rad.

    Returns
    -------
    numpy.ndarray, shape (N m,)
        The witness vector, ``[v_0 (all inputs), v_1, ...]``, of unit 2-norm.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.blocks import vector_sinusoid
    >>> v = vector_sinusoid(4, 0.0, [1.0, 0.0])  # the sine window on input 0
    >>> round(float(np.linalg.norm(v)), 12), v[1::2].tolist()
    (1.0, [0.0, 0.0, 0.0, 0.0])
    """
    x = np.asarray(direction, dtype=complex)
    t = np.arange(N, dtype=float)
    win = np.sin(math.pi * (t + 1) / (N + 1))
    V = win[:, None] * np.real(x[None, :] * np.exp(1j * (omega * t + phase))[:, None])
    v = V.ravel()
    nv = np.linalg.norm(v)
    if nv == 0.0:
        v = np.repeat(win, x.shape[0])
        nv = np.linalg.norm(v)
    return v / nv


__all__ = ["BlockRadius", "leading_block_radius", "matrix_symbol_bound", "block_frequency_bound",
           "block_realization_tail_bound", "block_sup_bound",
           "vector_sinusoid", "peak_direction", "block_tail_sums", "choose_block_taps",
           "block_norms"]
