"""The one rigorous sup-on-a-grid engine: ``sup_w sigma_max(P(w))``, ``P(w) = sum_k H_k e^{-jkw}``.

Every "sup of a symbol between grid points" in the package is this bound: the SISO
polynomial bound (``|p(w)|``: the ``1 x 1`` case), the matrix symbol of a block map, the
N-independent realization bounds built on them, and the gain bound of a compensation
filter. ``H`` holds the ``n`` taps, shape ``(n,)`` (scalar) or ``(n, p, m)``.

**Grid and cells.** ``P, P', P''`` are evaluated on an FFT grid of ``M`` points (cells
``|w - w_i| <= pi/M``) and, in the cells whose bound exceeds the grid maximum by more than
``grid_rtol``, by direct summation on ``8``-fold sub-cells, level by level, until no cell is
"hot" or the budget ends (then the bound stays rigorous, only looser).

**Cell bound.** Two rigorous bounds, the smaller kept per cell:

* *Gram model* (second order). ``F(w) = X(w)^H X(w)`` (``X = P`` or ``P^H``, whichever
  gives the smaller Gram matrix) has ``lambda_max(F) = sigma_max(P)^2`` and is a
  trigonometric polynomial. Taylor with the integral remainder in norm: ``F(w_i + d) = F_0
  + d F_1 + d^2/2 F_2 + R``, ``||R||_2 <= |d|^3/6 sup ||F'''||``, ``||F'''|| <= 2 (B_3 B_0 +
  3 B_2 B_1)`` (``B_m >= sup ||P^(m)||``). For ``1 x 1`` the quadratic is maximized over the
  cell exactly; for a matrix, Weyl's inequality and the convexity of ``d -> lambda_max(F_0 +
  d F_1)`` give ``max(lambda_max(F_0 +- r F_1)) + r^2/2 max(lambda_max(F_2), 0)``.
* *Linear model in P*: ``sigma_max(P(w_i + d)) <= sigma_max(P_i + d P'_i) + d^2/2 sup
  ||P''||`` (convex in ``d``: its maximum is at ``d = +-r``), with ``sup ||P''||`` the
  smaller of the global bound ``B_2`` and ``||P''(w_i)|| + r B_3 / 3``.

``B_m`` is the smaller of the moment ``sum k^m ||H_k||_F`` and Bernstein's inequality
``(n - 1)^m sup ||P||`` (valid for trigonometric polynomials with values in a normed space:
M. Riesz's interpolation formula is linear in ``P``; Zygmund, *Trigonometric Series*, Vol.
II, Ch. X); ``sup ||P||`` is itself improved by each pass of the cell bounds.

**Rounding.** FFT values by Higham, *Accuracy and Stability of Numerical Algorithms*
(2002), Thm. 24.2 (safety factor ``FFT_ROUNDING_FACTOR``), direct sums by the allowance of
:func:`_direct_symbol`, products by ``gamma_p`` (Higham 2002, Sec. 3.5), the batched
eigen/singular values by their backward error ``BLOCK_SVD_FACTOR d eps ||.||`` (LAPACK
Users' Guide, Sec. 4.9). The plain first-order grid correction ``max_grid / (1 - (n - 1)
pi/M)`` is :func:`bernstein_grid_bound`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import scipy.fft

from liftedilc._validate import as_int

from . import _operator as ops
from .tolerances import (
    BLOCK_GRID,
    BLOCK_REFINE_BUDGET,
    BLOCK_SVD_FACTOR,
    EPS,
    FFT_ROUNDING_FACTOR,
    GRID_RTOL,
    LOCAL_GRID,
    MAX_GRID,
    UNIT_ROUNDOFF,
)

#: Sub-cells per refined cell and the most refinement levels.
_SPLIT = 8
_MAX_LEVELS = 16

#: Cost of the small eigen/singular value problems of one refined point, in units of the
#: budget (tap x entry evaluations; measured: ~30 us against ~8 ns per unit). A 1 x 1
#: symbol needs none.
_SVD_COST = 4096

#: Direct evaluations per chunk (points x taps).
_CHUNK = 2**21


@dataclass(frozen=True)
class FrequencyBound:
    """Rigorous upper bound on ``sup_w sigma_max(P(w))`` (``|p(w)|`` for one channel).

    Returned by :func:`symbol_sup_bound` and the bounds built on it; the constructor takes
    the attributes below, in that order.

    Parameters
    ----------
    upper, poly_upper, grid_max, omega_peak : float
        See Attributes.
    n_taps, grid_size : int
        See Attributes.
    tail, remainder, rounding : float
        See Attributes.
    all_N : bool
        See Attributes.
    method : str
        See Attributes.

    Attributes
    ----------
    upper : float
        The bound: ``poly_upper + tail``.
    poly_upper : float
        Bound on the sup of the kept taps' symbol (cell bounds, remainder, rounding).
    grid_max : float
        Largest ``sigma_max`` evaluated on the (refined) grid: an estimate, not a bound.
    omega_peak : float
        Frequency (rad/sample, in ``[0, pi]``) of ``grid_max``.
    n_taps, grid_size : int
        Taps kept and the FFT grid size ``M``.
    tail : float
        Bound on the dropped taps (l1 of their norms; zero when nothing was dropped).
    remainder, rounding : float
        At the cell of the bound: its excess over the cell model's centre value, and the
        FFT rounding of the symbol values (both in ``sigma`` units).
    all_N : bool
        True when the bound holds for every trial length (from a realization).
    method : str
        How the bound was obtained.

    Examples
    --------
    >>> from liftedilc.certification.symbol import symbol_sup_bound
    >>> b = symbol_sup_bound([1.0, -0.5])             # |1 - 0.5 e^{-jw}|, peak 1.5 at pi
    >>> round(b.grid_max, 12), round(b.omega_peak, 6), b.n_taps
    (1.5, 3.141593, 2)
    >>> sorted(b.to_dict())[:3]
    ['all_N', 'grid_max', 'grid_size']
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


def bernstein_grid_bound(grid_max: float, degree: int, M: int) -> float:
    """First-order grid correction ``sup |p| <= grid_max / (1 - d pi / M)`` (for ``M > d pi``).

    Every ``w`` is within ``pi/M`` of one of ``M`` equispaced points, and ``| |p(w)| -
    |p(w_i)| | <= (pi/M) ||p'|| <= (pi/M) d ||p||`` (Bernstein's inequality, degree ``d``;
    it holds for matrix-valued ``p`` in the operator norm too). The simple reference bound;
    :func:`symbol_sup_bound` is sharper.

    Parameters
    ----------
    grid_max : float
        ``max_i |p(w_i)|`` over the grid.
    degree : int
        Degree ``d`` of the trigonometric polynomial (taps minus one).
    M : int
        Number of equispaced grid points on the circle.

    Returns
    -------
    float
        The bound, ``inf`` when ``d pi / M >= 1``.

    Examples
    --------
    >>> from liftedilc.certification import bernstein_grid_bound
    >>> round(bernstein_grid_bound(1.0, 10, 1000), 6)
    1.032435
    """
    return grid_factor(degree, math.pi / M) * grid_max


def grid_factor(degree: int, radius: float) -> float:
    """``1 / (1 - d r)``: ``sup |p| <= factor * max |p|`` on a grid of covering radius ``r``.

    ``inf`` when ``d r >= 1`` (the grid is too coarse for any such claim).

    Parameters
    ----------
    degree : int
        Degree ``d`` of the trigonometric polynomial.
    radius : float
        Covering radius ``r`` of the grid in rad (``pi / M`` for ``M`` equispaced points).

    Returns
    -------
    float
        ``1 / (1 - d r)``, or ``inf``.

    Examples
    --------
    >>> from liftedilc.certification.symbol import grid_factor
    >>> grid_factor(9, 0.01)
    1.0989010989010988
    """
    x = degree * radius
    return math.inf if x >= 1.0 else 1.0 / (1.0 - x)


def fft_error(x: np.ndarray, M: int) -> float:
    """Bound on ``max_i |fl(DFT_M x)_i - (DFT_M x)_i|`` (Higham 2002, Thm. 24.2).

    Higham's radix-2 bound ``||fl(y) - y||_2 <= (L eta / (1 - L eta)) ||y||_2``, ``L =
    log2 M``, with ``||y||_2 = sqrt(M) ||x||_2`` and the safety factor
    ``FFT_ROUNDING_FACTOR`` on ``L eta`` (pocketfft mixes radices).

    Parameters
    ----------
    x : numpy.ndarray
        The (zero-padded) input of the DFT.
    M : int
        DFT length.

    Returns
    -------
    float
        The absolute error bound, valid for every output entry.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.symbol import fft_error
    >>> x = np.ones(8)
    >>> err = fft_error(x, 8)
    >>> bool(abs(np.fft.fft(x)[0] - 8.0) <= err < 1e-12)
    True
    """
    u = UNIT_ROUNDOFF
    gamma4 = 4 * u / (1 - 4 * u)
    eta = EPS + gamma4 * (math.sqrt(2.0) + EPS)
    L = math.log2(M)
    rel = FFT_ROUNDING_FACTOR * L * eta / (1 - FFT_ROUNDING_FACTOR * L * eta)
    return rel * math.sqrt(M) * float(np.linalg.norm(x))


def next_pow2(x: float) -> int:
    """Smallest power of two ``>= x`` (at least 1).

    Parameters
    ----------
    x : float
        A size.

    Returns
    -------
    int
        ``2^k >= max(x, 1)``, ``k`` smallest.

    Examples
    --------
    >>> from liftedilc.certification.symbol import next_pow2
    >>> next_pow2(5), next_pow2(64), next_pow2(0.3)
    (8, 64, 1)
    """
    return 1 << max(0, int(math.ceil(math.log2(max(x, 1.0)))))


def infl(n: int) -> float:
    """Inflation covering the rounding of a sum of ``n`` nonnegative terms."""
    return 1.0 + 2.0 * (n + 1) * UNIT_ROUNDOFF


def block_norms(H: np.ndarray) -> np.ndarray:
    """``||H_k||_F`` for each block (inflated for rounding: upper bounds on ``||H_k||_2``).

    Parameters
    ----------
    H : numpy.ndarray, shape (n, p, m)
        Block taps.

    Returns
    -------
    numpy.ndarray, shape (n,)
        Frobenius norms, scaled by a power of two first so that no square over- or
        underflows.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.symbol import block_norms
    >>> block_norms(np.array([[[3.0, 4.0]], [[0.0, 1.0]]])).round(12)   # 1 x 2 blocks
    array([5., 1.])
    """
    p, m = H.shape[1:]
    # Scaled by a power of two (exact): squares beyond ~1e154 (or below 1e-154) would
    # overflow (underflow to a zero tail).
    e = ops.pow2_exponent(H)
    Hs = np.ldexp(H, -e) if e else H
    F = np.sqrt(np.sum(Hs * Hs, axis=(1, 2))) * (1 + (p * m + 2) * UNIT_ROUNDOFF)
    return np.ldexp(F, e) if e else F


def as_taps(H) -> np.ndarray:
    """Taps as a float array of shape ``(n, p, m)`` (a vector is ``(n, 1, 1)``)."""
    H = np.asarray(H, dtype=float)
    return H.reshape(-1, 1, 1) if H.ndim == 1 else H


# -----------------------------------------------------------------------------------------
# symbol values with error bounds
# -----------------------------------------------------------------------------------------
def _direct_symbol(H: np.ndarray, omega: np.ndarray, lead: int = 0):
    """``P, P', P''`` at ``omega`` by direct sums, with Frobenius error bounds.

    ``H_k`` multiplies ``e^{-j (k - lead) w}``. Per entry ``x``: ``|fl(k w) - k w| <= u |k|
    |w|``, cosines and sines within 4 ulp each, sums of ``n`` products within
    ``gamma_{n+1}``: ``|err| <= u (pi sum |k| |x_k| + (12 + 1.5 (n + 1)) sum |x_k|)``, times
    ``FFT_ROUNDING_FACTOR`` (libm accuracy is not proven here); the entries' bounds are
    combined in the Frobenius norm.
    """
    n, p, m = H.shape
    k = np.arange(n, dtype=float) - lead
    flat = H.reshape(n, p * m)
    xs = np.concatenate([flat, k[:, None] * flat, (k * k)[:, None] * flat], axis=1)
    out = np.empty((omega.shape[0], 3 * p * m), dtype=complex)
    step = max(1, _CHUNK // n)
    for i in range(0, omega.shape[0], step):
        th = np.outer(omega[i:i + step], k)
        out[i:i + step] = np.cos(th) @ xs - 1j * (np.sin(th) @ xs)
    ax = np.abs(xs)
    per = FFT_ROUNDING_FACTOR * UNIT_ROUNDOFF * infl(n) * (
        math.pi * (np.abs(k) @ ax) + (12 + 1.5 * (n + 1)) * np.sum(ax, axis=0))
    q = p * m
    errs = tuple(ops.norm2(per[i * q:(i + 1) * q]) for i in range(3))
    P0 = out[:, :q].reshape(-1, p, m)
    P1 = -1j * out[:, q:2 * q].reshape(-1, p, m)
    P2 = -out[:, 2 * q:].reshape(-1, p, m)
    return (P0, P1, P2), errs


def _fft_symbol(H: np.ndarray, M: int, lead: int = 0):
    """``P, P', P''`` on ``w_i = 2 pi i / M``, ``i = 0 .. M/2``, with Frobenius error bounds.

    With a ``lead`` the tap of offset ``k - lead`` is placed at index ``(k - lead) mod M``
    (``e^{-j w_i k}`` has period ``M`` in ``k``; no phase factor is multiplied in), which
    needs ``n <= M``.
    """
    n, p, m = H.shape
    k = np.arange(n, dtype=float) - lead
    if (p, m) == (1, 1):
        # One real FFT of the three rows h_k, k h_k, k^2 h_k (contiguous rows).
        # The tap of offset k - lead at index (k - lead) mod M: the causal ones first, the
        # leading ones at the end (n <= M: no two share an index).
        X = np.zeros((3, M))
        h = H[:, 0, 0]
        kk = np.zeros(M)
        if 0 <= lead <= n:
            X[0, :n - lead], kk[:n - lead] = h[lead:], k[lead:]
            if lead:
                X[0, M - lead:], kk[M - lead:] = h[:lead], k[:lead]
        else:
            idx = np.mod(np.arange(n) - lead, M)
            X[0, idx], kk[idx] = h, k
        np.multiply(kk, X[0], out=X[1])
        np.multiply(kk * kk, X[0], out=X[2])          # k^2 exact: one rounding, as k h
        Y = scipy.fft.rfft(X, axis=1, workers=2)
        errs = tuple(fft_error(X[i], M) for i in range(3))
        return (Y[0, :, None, None], -1j * Y[1, :, None, None], -Y[2, :, None, None]), errs
    P, errs = [], []
    for power, factor in ((0, 1.0), (1, -1j), (2, -1.0)):
        X = (k**power)[:, None, None] * H
        if lead:
            Xm = np.zeros((M, p, m))
            Xm[np.mod(np.arange(n) - lead, M)] = X
            P.append(factor * scipy.fft.rfft(Xm, axis=0, workers=2))
        else:
            P.append(factor * scipy.fft.rfft(X, M, axis=0, workers=2))
        errs.append(math.sqrt(sum(fft_error(X[:, i, j], M) ** 2
                                  for i in range(p) for j in range(m))))
    return tuple(P), tuple(errs)


def symbol_samples(H, M: int | None = None, *, centres=None, lead: int = 0):
    """``P, P', P''`` with error bounds: on the FFT grid of ``M`` points or at ``centres``.

    The evaluation step of :func:`symbol_cell_bounds`, exposed for consumers that combine
    several symbols' samples per cell (e.g. ``Q - k e^{-jwd} P`` for many gains ``k`` and
    delays ``d`` from one evaluation of ``Q`` and ``P``) and hand the combination back
    through ``symbol_cell_bounds(..., samples=...)``.

    Parameters
    ----------
    H : array_like, shape (n,) or (n, p, m)
        The taps; ``H_k`` multiplies ``e^{-j (k - lead) w}``.
    M : int, optional
        Size of the uniform FFT grid (points ``2 pi i / M``, ``i = 0 .. M/2``; at least
        ``max(n, 2)``); needed without ``centres``.
    centres : array_like, optional
        Frequencies in rad/sample (direct evaluation), keyword-only; then ``M`` is ignored.
    lead : int, optional
        Offset of the first tap (``H_0`` multiplies ``e^{j lead w}``), keyword-only.

    Returns
    -------
    values : tuple of 3 ndarray, shape (K, p, m)
        ``P, P', P''`` at the ``K`` points.
    errs : tuple of 3 float
        Bounds on the Frobenius norm of their rounding errors (valid at every point).

    Raises
    ------
    ParameterError
        ``M`` below ``max(n, 2)`` (without ``centres``).
    SystemTypeError
        ``M`` is missing (``None``) without ``centres``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.symbol import symbol_samples
    >>> (P0, P1, P2), errs = symbol_samples([1.0, 0.5], 4)      # 1 + 0.5 e^{-jw}
    >>> P0[:, 0, 0].round(12).tolist(), complex(P1[0, 0, 0]), max(errs) < 1e-13
    ([(1.5+0j), (1-0.5j), (0.5+0j)], -0.5j, True)
    """
    H = as_taps(H)
    lead = as_int(lead, "lead")
    if centres is not None:
        return _direct_symbol(H, np.asarray(centres, dtype=float).ravel(), lead)
    return _fft_symbol(H, as_int(M, "M", minimum=max(H.shape[0], 2)), lead)


def sigma_max(P: np.ndarray) -> np.ndarray:
    """``sigma_max`` of each ``p x m`` matrix in a stack (``|.|`` for ``1 x 1``).

    Parameters
    ----------
    P : numpy.ndarray, shape (..., p, m)
        Real or complex matrices.

    Returns
    -------
    numpy.ndarray, shape (...)
        The largest singular value of each.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.symbol import sigma_max
    >>> sigma_max(np.array([[[3.0, 0.0], [0.0, 4.0j]], [[1.0, 0.0], [0.0, 0.0]]]))
    array([4., 1.])
    """
    if P.shape[-2:] == (1, 1):
        return np.abs(P[..., 0, 0])
    return np.linalg.svd(P, compute_uv=False)[..., 0]


def _lam_max(F: np.ndarray) -> np.ndarray:
    return np.linalg.eigvalsh(F)[..., -1]


# -----------------------------------------------------------------------------------------
# cells
# -----------------------------------------------------------------------------------------
@dataclass
class _Cells:
    """Cells ``|w - centre| <= radius`` and the pieces of their two bounds."""

    centres: np.ndarray
    radius: np.ndarray
    gram: np.ndarray       # >= max over the cell of lambda_max of the Gram Taylor model
    lin: np.ndarray        # >= max over |d| <= r of sigma_max(P(c) + d P'(c))
    curv: np.ndarray       # >= ||P''(c)||_2


def _frob(X: np.ndarray) -> np.ndarray:
    p, m = X.shape[1:]
    return np.sqrt(np.sum(X.real**2 + X.imag**2, axis=(1, 2))) * (1 + (2 * p * m + 2)
                                                                   * UNIT_ROUNDOFF)


def _gram_scalar(f, f1, f2, b, errs, r, af1=None):
    """Cell maxima of the second-order Taylor model of ``|p|^2`` (exact quadratic max).

    ``f, f1, f2``: ``|p|^2`` and its first two derivatives at the centres (computed from
    the samples), ``b``: bounds on ``|p|, |p'|, |p''|`` there, ``af1``: ``|f1|`` if at hand.
    """
    u = UNIT_ROUNDOFF
    e0, e1, e2 = errs
    b0, b1, b2 = b
    # Errors of f, f', f'' from those of p, p', p'' and the few flops that formed them.
    ef = 2 * b0 * e0 + e0 * e0 + 4 * u * b0**2
    ef1 = 2 * (b0 * e1 + b1 * e0 + e0 * e1) + 8 * u * b0 * b1
    ef2 = 2 * (2 * b1 * e1 + e1 * e1 + b0 * e2 + b2 * e0 + e0 * e2) \
        + 8 * u * (b1**2 + b0 * b2)
    af1 = np.abs(f1) if af1 is None else af1
    q = f + af1 * r + f2 * (r * r / 2)                 # max over the two cell ends
    # A concave model with its vertex -f1/f2 in the cell (a peak: few cells) has its
    # maximum there; the test is widened, a vertex just outside only raises the bound.
    inside = np.flatnonzero(af1 + f2 * (r * (1 + 1e-8)) <= 0)
    inside = inside[f2[inside] < 0]
    if inside.size:
        fi, f1i, f2i = f[inside], f1[inside], f2[inside]
        q[inside] = np.maximum(q[inside], fi - f1i * f1i / (2 * f2i))
    return q * (1 + 8 * u) + (ef + ef1 * r + ef2 * r * r / 2)


def _gram_matrix(P, errs, r):
    """Weyl/convexity bound on the Gram Taylor model of ``sigma_max^2`` over each cell."""
    u = UNIT_ROUNDOFF
    X0, X1, X2 = P
    p, m = X0.shape[1:]
    if p < m:                                   # the smaller Gram matrix: X = P^H
        X0, X1, X2 = (np.conj(np.swapaxes(X, 1, 2)) for X in (X0, X1, X2))
    d = min(p, m)
    e0, e1, e2 = errs
    n0, n1, n2 = (_frob(X) + e for X, e in zip((X0, X1, X2), errs, strict=True))
    g = (max(p, m) + 2) * u / (1 - (max(p, m) + 2) * u)

    def gram(A, B):
        return np.conj(np.swapaxes(A, 1, 2)) @ B

    F0 = gram(X0, X0)
    F1 = gram(X1, X0) + gram(X0, X1)
    F2 = gram(X2, X0) + 2.0 * gram(X1, X1) + gram(X0, X2)
    # Errors (2-norm) of F0, F1, F2 from the errors of X0..X2 and the products (gamma).
    eF0 = 2 * n0 * e0 + e0 * e0 + g * n0**2
    eF1 = 2 * (n1 * e0 + n0 * e1 + e0 * e1) + 3 * g * n0 * n1
    eF2 = 2 * (n2 * e0 + n0 * e2 + e0 * e2) + 2 * (2 * n1 * e1 + e1 * e1) \
        + 4 * g * (n0 * n2 + n1**2)
    rr = r[:, None, None]
    ends = np.maximum(_lam_max(F0 + rr * F1), _lam_max(F0 - rr * F1))
    top2 = np.maximum(_lam_max(F2), 0.0)
    eig = BLOCK_SVD_FACTOR * d * EPS
    size = n0**2 + 2 * r * n0 * n1 + r * r * (n0 * n2 + n1**2)
    # eigvalsh reads one triangle: the Hermitian matrix it sees is within sqrt(2) (<= 1.5)
    # times the error bound of the computed one.
    rounding = 1.5 * (eF0 + r * eF1 + r * r / 2 * eF2) + (eig + 6 * u) * size
    return (ends + r * r / 2 * top2) * (1 + 4 * u) + rounding


def _cells(centres, radius, P, errs, floor=None, B=None) -> tuple[_Cells, np.ndarray]:
    """The cells at ``centres`` from ``P, P', P''`` there, and ``sigma_max(P)``.

    ``radius`` (and the ``errs``) may be one float for every cell: kept as it is. With
    ``floor`` and the derivative bounds ``B`` a ``1 x 1`` symbol's Gram model is formed only
    in the cells whose linear bound exceeds ``floor`` (elsewhere ``+inf``: the linear one).
    """
    u = UNIT_ROUNDOFF
    P0, P1, P2 = P
    e0, e1, e2 = errs
    p, m = P0.shape[1:]
    r = radius if np.ndim(radius) == 0 else np.asarray(radius, dtype=float).ravel()
    if (p, m) == (1, 1):
        return _cells_scalar(centres, float(r) if np.ndim(r) == 0 else r, P, errs, floor, B)
    svd = 1 + BLOCK_SVD_FACTOR * min(p, m) * EPS
    rr = np.broadcast_to(np.asarray(r, dtype=float), centres.shape)[:, None, None]
    s0 = sigma_max(P0)
    sp = np.maximum(sigma_max(P0 + rr * P1), sigma_max(P0 - rr * P1))
    # Forming P0 +- r P1 (2u per entry), the errors of P0 and P1, the SVD's backward error.
    lin = sp * svd + e0 + r * e1 + 3 * u * (_frob(P0) + r * _frob(P1))
    gram = _gram_matrix(P, errs, np.broadcast_to(np.asarray(r, dtype=float), centres.shape))
    return _Cells(centres, r, gram, lin, _frob(P2) + e2), s0


def _cells_scalar(centres, r, P, errs, floor=None, B=None) -> tuple[_Cells, np.ndarray]:
    """The ``1 x 1`` cells: ``|p|^2`` and its derivatives formed once, shared by both models."""
    u = UNIT_ROUNDOFF
    p0, p1, p2 = (X[:, 0, 0] for X in P)
    e0, e1, e2 = errs
    x0, y0, x1, y1, x2, y2 = p0.real, p0.imag, p1.real, p1.imag, p2.real, p2.imag
    f = x0 * x0 + y0 * y0                     # |p|^2
    g = x1 * x1 + y1 * y1                     # |p'|^2
    h1 = x0 * x1 + y0 * y1                    # Re(p conj p') = f'/2
    a0 = np.sqrt(f)
    # |p + d p'|^2 = f + d^2 g + 2 d h1 is convex in d: its maximum over |d| <= r is at the
    # end d = r sign(h1); all terms nonnegative (|fl(h1) - h1| <= 2u |p| |p'|, and 2 r |p|
    # |p'| <= f + r^2 g), so the sum is within 7u relative and its root within 8u.
    ah1 = np.abs(h1)
    lin = np.sqrt(f + (r * r) * g + (2 * r) * ah1) * (1 + 8 * u) + (e0 + r * e1)
    if floor is not None:
        # The remainder is at most r^2/2 B_2: a cell whose linear bound with it is at most
        # the floor keeps that bound (curv = inf makes _cell_bounds take it; no Gram model).
        sel = np.flatnonzero((lin + r * r / 2 * B[2]) * (1 + 2 * u) > floor)
        if sel.size == 0:
            none = np.full(lin.shape, np.inf)
            return _Cells(centres, r, none, lin, none), a0
        x0, y0, x2, y2, f, g, h1, ah1 = (z[sel] for z in (x0, y0, x2, y2, f, g, h1, ah1))
        rs = r if np.ndim(r) == 0 else r[sel]
        errs = tuple(e if np.ndim(e) == 0 else e[sel] for e in errs)
        e2 = errs[2]
    a2 = np.sqrt(x2 * x2 + y2 * y2)             # within 2u (curv: 4u)
    # The bounds on |p|, |p'|, |p''| enter only the rounding terms: their maxima serve.
    b = (float(np.max(a0)) + np.max(errs[0]),
         (math.sqrt(float(np.max(g))) * (1 + 2 * u) if g.size else 0.0) + np.max(errs[1]),
         (float(np.max(a2)) if a2.size else 0.0) + np.max(errs[2]))
    curv = a2 * (1 + 4 * u) + e2
    h2 = x0 * x2 + y0 * y2                      # Re(p conj p'')
    gram = _gram_scalar(f, 2.0 * h1, 2.0 * (g + h2), b, errs, r if floor is None else rs,
                        2.0 * ah1)
    if floor is None:
        return _Cells(centres, r, gram, lin, curv), a0
    full_g, full_c = np.full(lin.shape, np.inf), np.full(lin.shape, np.inf)
    full_g[sel], full_c[sel] = gram, curv
    return _Cells(centres, r, full_g, lin, full_c), a0


def _moments(H: np.ndarray, S_bar: float, lead: int = 0,
             F: np.ndarray | None = None) -> list[float]:
    """``B_m >= sup ||P^(m)||_2``, ``m = 0..3``: moments of the block norms or Bernstein.

    With offsets ``k - lead`` the symbol is a trigonometric polynomial of degree ``sigma =
    max |k - lead|`` (``n - 1`` without a lead), so Bernstein gives ``sigma^m sup ||P||``.
    """
    n = H.shape[0]
    k = np.abs(np.arange(n, dtype=float) - lead)
    F = block_norms(H) if F is None else F
    sigma = float(np.max(k))
    # Each term within three roundings, any summation order within gamma_n: infl(n) covers.
    kF = k * F
    k2F = k * kF
    mom = (float(np.sum(F)), float(np.sum(kF)), float(np.sum(k2F)), float(k @ k2F))
    return [min(mom[j] * infl(n), sigma ** j * S_bar) for j in range(4)]


def _cell_bounds(cells: _Cells, B: list[float]) -> np.ndarray:
    """``sigma_max`` over each cell: the smaller of the Gram and the linear bound."""
    r = cells.radius
    F3 = 2.0 * (B[3] * B[0] + 3.0 * B[2] * B[1])
    gram = np.sqrt(np.maximum(cells.gram + r**3 / 6 * F3, 0.0)) * (1 + 2 * UNIT_ROUNDOFF)
    rem = np.minimum(r * r / 2 * B[2], r * r / 2 * cells.curv + r**3 / 6 * B[3])
    return np.minimum(gram, (cells.lin + rem) * (1 + 2 * UNIT_ROUNDOFF))


def _refine(H: np.ndarray, cells: _Cells, hot: np.ndarray):
    """Split the hot cells ``_SPLIT``-fold; returns the new cells and the best grid value."""
    u = UNIT_ROUNDOFF
    c = cells.centres[hot]
    rad = np.broadcast_to(cells.radius, cells.centres.shape)[hot]
    rs = rad / _SPLIT
    q = (2 * np.arange(_SPLIT) + 1)[None, :]
    centres = (c[:, None] - rad[:, None] + q * rs[:, None]).ravel()
    # Rounded centres: widen each sub-cell so that together they cover the parent.
    radius = np.repeat(rs, _SPLIT) * (1 + 4 * u) + 8 * u * math.pi
    P, errs = _direct_symbol(H, centres)
    sub, s0 = _cells(centres, radius, P, errs)
    keep = np.ones(cells.centres.shape[0], dtype=bool)
    keep[hot] = False
    n = cells.centres.shape[0]
    new = _Cells(*(np.concatenate([np.broadcast_to(getattr(cells, f), (n,))[keep],
                                   np.broadcast_to(getattr(sub, f), (centres.size,))])
                   for f in ("centres", "radius", "gram", "lin", "curv")))
    j = int(np.argmax(s0))
    return new, float(s0[j]), float(centres[j])


def _uniform(H: np.ndarray, M: int):
    """The cells of the uniform FFT grid of ``M`` points."""
    P, errs = _fft_symbol(H, M)
    cells, s0 = _cells(2 * math.pi * np.arange(M // 2 + 1) / M,
                       math.pi / M * (1 + 4 * UNIT_ROUNDOFF), P, errs)
    return cells, s0, errs


def _grid_size(n: int, p: int, m: int, max_grid: int, grid_size: int | None) -> int:
    """``M >= 2n`` (rfft would truncate the taps below ``n``); a matrix symbol's grid is
    kept at ``BLOCK_GRID`` (a batched SVD costs ~10 us a point: the peak is refined
    locally instead), a scalar one at ``LOCAL_GRID``."""
    if grid_size is not None:
        return as_int(grid_size, "grid_size", minimum=2 * n)
    cap = LOCAL_GRID if (p, m) == (1, 1) else BLOCK_GRID
    return min(max(64, next_pow2(4 * n)), max(min(int(max_grid), cap), next_pow2(2 * n)))


def symbol_cell_bounds(H, M: int | None = None, *, centres=None, radius=None,
                       sup_bound: float | None = None, lead: int = 0, samples=None,
                       floor=None):
    """Per-cell rigorous bounds on ``sigma_max(P(w))`` over ``|w - centre| <= radius``.

    The cell model of :func:`symbol_sup_bound` exposed for consumers that combine several
    symbols per cell (a robust condition ``|Q| (|1 - G L| + |G L W|)`` is bounded cell by
    cell by the product and sum of its factors' cell bounds). Either the uniform FFT grid
    of ``M`` points (cells of radius ``pi/M`` at ``2 pi i / M``, ``i = 0 .. M/2``) or given
    ``centres`` and ``radius`` (direct evaluation). ``sup_bound`` (a proven bound on
    ``sup sigma_max``, e.g. an earlier ``symbol_sup_bound(H).upper``) sharpens the
    Bernstein terms.

    Parameters
    ----------
    H : array_like, shape (n,) or (n, p, m)
        The taps; ``H_k`` multiplies ``e^{-j (k - lead) w}``.
    M : int, optional
        Size of the uniform FFT grid (at least ``max(n, 2)``); needed without ``centres``.
    centres : array_like, optional
        Cell centres in rad/sample, keyword-only (then ``M`` is ignored).
    radius : float or array_like, optional
        Cell radius (one, or one per centre), keyword-only; needed with ``centres``.
    sup_bound : float, optional
        A proven bound on ``sup sigma_max(P)``, keyword-only.
    lead : int, optional
        Offset of the first tap (``H_0`` multiplies ``e^{j lead w}``; default 0),
        keyword-only. ``sigma_max`` does not depend on it; the cell models do (offsets
        centred on the taps' mass give smaller derivatives).
    samples : tuple, optional
        ``((P, P', P''), errs)`` of ``H``'s symbol at the cells, as
        :func:`symbol_samples` returns them (``errs``: three bounds, each a float or one
        per cell, on the Frobenius norm of the samples' errors), keyword-only; used instead
        of evaluating ``H`` (which then gives the derivative bounds only), e.g. samples
        combined from other symbols' samples.
    floor : float or array_like, optional
        A level (one, or one per cell), keyword-only: a ``1 x 1`` symbol's cells whose
        linear-model bound is at most ``floor`` keep that bound (still rigorous), the second
        model is formed only in the others. A consumer that needs the cells above a level
        only (the largest, the undecided) saves most of the work; the maximum over the cells
        is unchanged whenever some cell's bound exceeds ``floor``.

    Raises
    ------
    ParameterError
        ``M`` is below ``max(n, 2)`` (without ``centres``).
    SystemTypeError
        ``M`` is missing (``None``) without ``centres``.

    Returns
    -------
    centres, radius, upper, value : ndarray
        The cells, the bound over each cell and ``sigma_max`` at its centre (an estimate).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.symbol import symbol_cell_bounds
    >>> c, r, up, val = symbol_cell_bounds([1.0, 0.5], 64)
    >>> bool(np.all(up >= val)), round(float(up.max()), 6)
    (True, 1.5)

    ``e^{jw} (1 + 0.5 e^{-jw})`` has the same modulus (the cell models differ a little):

    >>> up1 = symbol_cell_bounds([1.0, 0.5], 64, lead=1)[2]
    >>> bool(1.5 <= up1.max() < 1.5 + 1e-4)
    True
    """
    H = as_taps(H)
    n = H.shape[0]
    lead = as_int(lead, "lead")
    F = block_norms(H)
    l1 = float(np.sum(F)) * infl(n)
    if centres is None:
        M = as_int(M, "M", minimum=max(n, 2))
        centres = 2 * math.pi * np.arange(M // 2 + 1) / M
        radius = math.pi / M * (1 + 4 * UNIT_ROUNDOFF)
        if samples is None:
            samples = _fft_symbol(H, M, lead)
    else:
        centres = np.asarray(centres, dtype=float).ravel()
        if samples is None:
            samples = _direct_symbol(H, centres, lead)
    S_bar = l1 if sup_bound is None else min(l1, float(sup_bound))
    B = _moments(H, S_bar, lead, F)
    cells, s0 = _cells(centres, radius, *samples, floor=floor, B=B)
    return (cells.centres, np.broadcast_to(cells.radius, cells.centres.shape).copy(),
            _cell_bounds(cells, B), s0)


def symbol_sup_bound(H, *, grid_rtol: float = GRID_RTOL, max_grid: int = MAX_GRID,
                     budget: float = BLOCK_REFINE_BUDGET,
                     grid_size: int | None = None) -> FrequencyBound:
    """Rigorous upper bound on ``sup_w sigma_max(sum_k H_k e^{-jkw})`` (module notes).

    Parameters
    ----------
    H : array_like, shape (n,) or (n, p, m)
        The taps ``H_0 .. H_{n-1}`` (scalars for one channel).
    grid_rtol : float
        Cells are refined until none exceeds the grid maximum by more than this (relative).
    max_grid : int
        Largest FFT grid (a matrix symbol uses at most ``BLOCK_GRID``).
    budget : float
        Most work (tap x entry evaluations) spent on the local refinement.
    grid_size : int, optional
        Forces the FFT grid size ``M`` (at least ``2 n``).

    Returns
    -------
    FrequencyBound
        ``upper`` is the bound; ``grid_max`` and ``omega_peak`` the best evaluated point.

    Raises
    ------
    ParameterError
        ``max_grid`` below 16, or ``grid_size`` below ``2 n``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.symbol import symbol_sup_bound
    >>> H = np.array([[[1.0, 0.0], [0.0, 0.5]], [[0.5, 0.0], [0.0, 0.0]]])
    >>> b = symbol_sup_bound(H)             # sup = 1.5 at w = 0
    >>> bool(1.5 <= b.upper < 1.5 + 1e-8)
    True
    >>> bool(1.5 <= symbol_sup_bound([1.0, 0.5]).upper < 1.5 + 1e-8)
    True
    """
    H = as_taps(H)
    e = ops.pow2_exponent(H)
    if e:
        b = symbol_sup_bound(np.ldexp(H, -e), grid_rtol=grid_rtol, max_grid=max_grid,
                             budget=budget, grid_size=grid_size)
        sc = math.ldexp(1.0, e)
        return FrequencyBound(b.upper * sc, b.poly_upper * sc, b.grid_max * sc, b.omega_peak,
                              b.n_taps, b.grid_size, b.tail * sc, b.remainder * sc,
                              b.rounding * sc, False, b.method + " (power-of-2 scaled)")
    n, p, m = H.shape
    max_grid = as_int(max_grid, "max_grid", minimum=16)
    l1 = float(np.sum(block_norms(H))) * infl(n)
    if n == 1 or l1 == 0.0:
        s = float(sigma_max(H[:1].astype(complex))[0]) * (1 + BLOCK_SVD_FACTOR * p * EPS)
        s = min(s, l1) if n == 1 else 0.0
        return FrequencyBound(s, s, s, 0.0, n, 1, 0.0, 0.0, 0.0, False,
                              "single tap: sigma_max(H_0)" if n == 1 else "zero")
    M = _grid_size(n, p, m, max_grid, grid_size)
    scalar = (p, m) == (1, 1)
    # A finer uniform grid replaces the direct refinement when most cells are hot (a flat
    # symbol: an all-pass, a delay) and the FFT is cheaper; up to max_grid (scalar) or
    # BLOCK_GRID (matrix: the per-point SVDs dominate).
    uniform_cap = M if grid_size is not None else (
        max(M, max_grid) if scalar else max(M, min(max_grid, BLOCK_GRID)))
    svd_cost = 0 if scalar else _SVD_COST
    per_cell = _SPLIT * (n * p * m + svd_cost)
    cells, s0, errs = _uniform(H, M)
    g, w_peak = float(np.max(s0)), 2 * math.pi * int(np.argmax(s0)) / M
    S_bar = l1
    spent, levels = 0.0, 0
    while True:
        # Each pass may lower S_bar (a proven bound), which lowers the Bernstein terms.
        B = _moments(H, S_bar)
        bound = _cell_bounds(cells, B)
        S_bar = min(S_bar, float(np.max(bound)))
        hot = np.flatnonzero(bound > g * (1 + grid_rtol))
        fit = int((budget - spent) // per_cell)
        if hot.size == 0 or levels >= _MAX_LEVELS:
            break
        finer = _finer_grid(B, g, M, uniform_cap, hot.size * per_cell, p * m, svd_cost,
                            grid_rtol)
        if finer is not None:
            M, cost = finer
            spent += cost
            cells, s0, errs = _uniform(H, M)
            if float(np.max(s0)) > g:
                g, w_peak = float(np.max(s0)), 2 * math.pi * int(np.argmax(s0)) / M
            continue
        if fit < 1:
            break
        if hot.size > fit:                      # best first: the highest cells
            hot = hot[np.argsort(bound[hot])[::-1][:fit]]
        spent += hot.size * per_cell
        levels += 1
        cells, g2, w2 = _refine(H, cells, hot)
        if g2 > g:
            g, w_peak = g2, w2
    bound = _cell_bounds(cells, _moments(H, S_bar))
    i = int(np.argmax(bound))
    poly = min(l1, float(bound[i]))
    kind = "|p|" if (p, m) == (1, 1) else "sigma_max"
    return FrequencyBound(
        poly, poly, g, abs(w_peak), n, M, 0.0, max(poly - g, 0.0), errs[0], False,
        f"{kind} of the symbol: FFT grid of {M}, peak cells refined {_SPLIT}-fold at {levels} "
        "levels by direct evaluation; per cell the smaller of the second-order Gram model "
        "(cubic remainder) and the linear model with the P'' remainder, moments / Bernstein")


def _finer_grid(B, g: float, M: int, cap: int, hot_work: float, pm: int, svd_cost: int,
                grid_rtol: float) -> tuple[int, float] | None:
    """``(M2, cost)`` of the uniform grid whose cubic remainder ``r^3/6 ||F^(3)||`` is below
    ``grid_rtol g^2`` (at least ``2 M``, at most ``cap``: max_grid, or BLOCK_GRID for a
    matrix), when it is cheaper than refining the hot cells directly; else ``None``."""
    F3 = max(2.0 * (B[3] * B[0] + 3.0 * B[2] * B[1]), 1e-300)
    M_want = next_pow2(math.pi / (6.0 * grid_rtol * max(g * g, 1e-300) / F3) ** (1 / 3))
    M2 = min(max(2 * M, M_want), max(cap, M))
    # In budget units (~8 ns, one direct tap evaluation): an FFT point costs about log2(M)
    # units per channel and its cell model a few more.
    cost = M2 * (math.log2(M2) + 8) * pm + M2 // 2 * svd_cost
    return (M2, cost) if M < M2 <= cap and hot_work > cost else None


__all__ = ["FrequencyBound", "symbol_sup_bound", "symbol_cell_bounds", "symbol_samples",
           "bernstein_grid_bound", "grid_factor", "block_norms", "sigma_max", "fft_error",
           "next_pow2"]
