"""Rigorous upper bounds on ``||T_N||_2`` from the frequency domain.

*Frequency bound* (Toeplitz operators): ``||T_N||_2 <= sup_w |p_N(w)|``, ``p_N(w) =
sum_{k<N} c_k e^{-jkw}`` (``T_N`` is a finite section of the Laurent operator of ``p_N``).
Split ``p_N = p_n + tail`` with ``|tail| <= sum_{k>=n} |c_k|`` (the stored column, summed
exactly up to rounding) and bound ``sup |p_n|`` by the one sup-on-a-grid engine,
:func:`~liftedilc.certification.symbol.symbol_sup_bound` (the ``1 x 1`` case of the matrix
symbol bound: FFT grid, second-order Taylor cells of ``|p|^2`` with a cubic remainder,
refined at the peak; FFT rounding by Higham 2002, Thm. 24.2).

*N-independent bound* (causal Toeplitz with a stable realization ``(A, B, C, D)``): the same
polynomial bound on ``n`` Markov parameters plus a bound on the l1 norm of the impulse
response tail ``sum_{k>=n} |C A^{k-1} B|``. With ``q = ||A^k0||_2 < 1`` (found by repeated
squaring of the diagonally balanced ``A``, an exact similarity), writing ``k - n = m k0 +
r``: ``sum_{k>=n} |C A^{k-1} B| <= (sum_{r<k0} ||C A^r||_2) ||A^{n-1} B||_2 / (1 - q)``. A
safety factor ``TAIL_SAFETY`` covers the rounding of the matrix powers, and the rounding of
the ``n`` Markov parameters is covered by the allowance ``MARKOV_ROUNDING_FACTOR * n *
order * eps * sum |c_k|`` or, when larger, by twice their l1 discrepancy to a recomputation
in long double by another rounding path (an ill-conditioned realization, e.g. nearly
repeated poles with large opposite residues, loses 1e-8 relative in float64); without
extended precision a disagreement of two float64 paths withdraws the claim (an a-posteriori
estimate, not a proof; the finite-N bound above does not depend on it). The column of a
causal operator may differ from its realization's impulse response (it is checked on its
first samples only): :func:`~liftedilc.certification.certify` adds that l1 difference.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from liftedilc._validate import as_int, as_positive, as_vector
from liftedilc.errors import SystemTypeError
from liftedilc.operators.statespace import Realization

from ._operator import (
    band,
    causal_column,
    scalar_toeplitz,
    square_operator,
)
from .blocks import (
    block_frequency_bound,
    block_realization_tail_bound,
    block_sup_bound,
    block_tail_sums,
    choose_block_taps,
)
from .symbol import FrequencyBound, bernstein_grid_bound, symbol_sup_bound
from .tolerances import (
    GRID_RTOL,
    MAX_GRID,
    MAX_TAPS,
    TAIL_RTOL,
)


def refine_peak(c, omega: float, radius: float) -> float:
    """The frequency of ``max |p(w)|`` near ``omega`` (bounded golden-section search).

    An estimate (it only places the witness): the grid peak is within a cell of the true
    one, and at a resonance a cell of frequency error costs ``(dw / (zeta w_n T_s))^2`` of
    the witness; 40 evaluations of ``|p|^2`` by direct summation remove it.
    """
    from scipy.optimize import minimize_scalar

    c = np.asarray(c, dtype=float)
    cmax = float(np.max(np.abs(c)))
    if not 0.0 < cmax < math.inf:
        return float(omega)
    c = c / cmax            # the peak's place does not depend on the scale; no overflow
    k = np.arange(c.shape[0], dtype=float)

    def neg(w):
        th = w * k
        return -(float(np.cos(th) @ c) ** 2 + float(np.sin(th) @ c) ** 2)

    lo, hi = max(omega - radius, 0.0), min(omega + radius, math.pi)
    if not hi > lo:
        return float(omega)
    best = minimize_scalar(neg, bounds=(lo, hi), method="bounded",
                           options={"xatol": radius * 1e-7, "maxiter": 60})
    return float(best.x) if best.fun <= neg(omega) else float(omega)


def polynomial_sup_bound(c, *, grid_rtol: float = GRID_RTOL, max_grid: int = MAX_GRID,
                         grid_size: int | None = None) -> FrequencyBound:
    """Rigorous upper bound on ``sup_w |sum_k c_k e^{-jkw}|`` for a finite sequence ``c``.

    The ``1 x 1`` case of :func:`~liftedilc.certification.symbol.symbol_sup_bound` (the one
    sup-on-a-grid engine; see its module notes). ``grid_size`` forces the FFT grid ``M``.

    Parameters
    ----------
    c : array_like, shape (n,)
        The coefficients ``c_0 .. c_{n-1}`` (a causal column).
    grid_rtol : float
        Target relative excess of the cell bounds over the grid maximum, keyword-only
        (default :data:`GRID_RTOL`).
    max_grid : int
        Largest FFT grid, keyword-only (default :data:`MAX_GRID`).
    grid_size : int, optional
        Forces the FFT grid size ``M`` (at least ``2 n``), keyword-only.

    Returns
    -------
    FrequencyBound
        ``upper`` the rigorous bound, ``grid_max`` the best evaluated ``|p(w)|`` (a lower
        estimate) at ``omega_peak`` rad/sample.

    Raises
    ------
    DimensionError, NonFiniteError
        ``c`` is not a finite non-empty vector.
    ParameterError
        ``grid_size`` below ``2 n``, or ``max_grid`` below 16.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification import polynomial_sup_bound
    >>> b = polynomial_sup_bound([1.0, 0.5])   # sup = 1.5 at w = 0
    >>> bool(1.5 <= b.upper < 1.5 + 1e-8)
    True
    """
    c = as_vector(c, "c")
    return symbol_sup_bound(c, grid_rtol=grid_rtol, max_grid=max_grid, grid_size=grid_size)


def _tail_sums(c: np.ndarray) -> np.ndarray:
    """``S[k] >= sum_{j>=k} |c_j|`` (inflated for rounding), ``S[N] = 0``: the ``1 x 1``
    case of :func:`~liftedilc.certification.blocks.block_tail_sums`."""
    return block_tail_sums(np.asarray(c, dtype=float)[:, None, None])


def _choose_taps(c: np.ndarray, tail_rtol: float, max_taps: int) -> tuple[int, float]:
    """Taps kept and the tail bound: the ``1 x 1`` case of ``choose_block_taps``."""
    return choose_block_taps(np.asarray(c, dtype=float)[:, None, None], tail_rtol, max_taps)


def frequency_bound(T, *, tail_rtol: float = TAIL_RTOL, grid_rtol: float = GRID_RTOL,
                    max_grid: int = MAX_GRID, max_taps: int = MAX_TAPS) -> FrequencyBound:
    """Rigorous upper bound on ``||T_N||_2`` for a Toeplitz operator, from its taps.

    For a causal Toeplitz ``T`` (first column ``c``, N taps) the N-tap polynomial is exact:
    ``||T_N||_2 <= sup |p_n| + sum_{k>=n} |c_k|`` with ``n`` the taps kept (those beyond
    carry less than ``tail_rtol * ||c||_2`` in l1). For a two-sided :class:`Toeplitz` the
    symbol of its band (restricted to offsets ``|k| < N``) is used; ``|e^{j lead w}| = 1``
    so the lead does not change the magnitude.

    Parameters
    ----------
    T : LiftedOperator
        A single-channel Toeplitz operator (``CausalToeplitz``, ``Toeplitz``, or one
        reporting ``is_toeplitz``), square.
    tail_rtol : float
        Taps whose l1 norm is below ``tail_rtol`` times the kept taps' 2-norm are dropped
        and bounded by their l1 norm instead (default :data:`TAIL_RTOL`).
    grid_rtol : float
        Target relative excess of the cell bounds over the grid maximum (default
        :data:`GRID_RTOL`); a tighter value refines more cells.
    max_grid : int
        Largest FFT grid (default :data:`MAX_GRID`); a capped grid keeps the bound
        rigorous, only looser.
    max_taps : int
        Most taps kept (default :data:`MAX_TAPS`); the rest go into the tail.

    Returns
    -------
    FrequencyBound
        ``upper >= ||T_N||_2`` for this ``N`` (``all_N`` is False); ``tail`` the l1 of
        the dropped taps.

    Raises
    ------
    SystemTypeError
        ``T`` is not a single-channel Toeplitz operator (a dense array, a block map).
    DimensionError
        ``T`` is not square.
    ParameterError
        A negative ``tail_rtol`` or a ``max_taps`` below 1.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc import CausalToeplitz
    >>> from liftedilc.certification import frequency_bound, norm_dense
    >>> T = CausalToeplitz(0.5 ** np.arange(40))      # sup |1/(1 - z^-1/2)| = 2
    >>> b = frequency_bound(T)
    >>> bool(norm_dense(T).value <= b.upper <= 2 + 1e-8)
    True
    """
    op = square_operator(T)
    N = op.shape[0]
    tail_rtol = as_positive(tail_rtol, "tail_rtol", allow_zero=True)
    if not scalar_toeplitz(op):
        raise SystemTypeError(
            "frequency_bound needs a (single-channel) Toeplitz operator, got "
            f"{type(T).__name__}")
    c = causal_column(op)
    if c is not None:
        b = block_frequency_bound(c[:, None, None], tail_rtol=tail_rtol, grid_rtol=grid_rtol,
                                  max_grid=max_grid,
                                  max_taps=as_int(max_taps, "max_taps", minimum=1))
        return dataclasses.replace(b, method=b.method.replace(
            "block polynomial", "polynomial").replace("block taps", "taps").replace(
            "sum ||H_k||_F", "l1"))
    else:
        full, lead = band(op)
        keep = np.abs(np.arange(len(full)) - lead) < N
        taps = full[keep]
        if taps.size == 0:
            taps = np.zeros(1)
        b = polynomial_sup_bound(taps, grid_rtol=grid_rtol, max_grid=max_grid)
        tail = 0.0
        method = "symbol of the two-sided band; " + b.method
    return FrequencyBound(b.poly_upper + tail, b.poly_upper, b.grid_max, b.omega_peak,
                          b.n_taps, b.grid_size, tail, b.remainder, b.rounding, False, method)


def realization_tail_bound(real: Realization, n: int, *, max_k0: int = 2**30) -> float:
    """Rigorous (up to ``TAIL_SAFETY``) bound on ``sum_{k>=n} |c_k|``, ``c_k = C A^{k-1} B``.

    The ``1 x 1`` case of :func:`~liftedilc.certification.blocks.block_realization_tail_bound`
    (see the module notes).

    Parameters
    ----------
    real : Realization
        A discrete SISO model.
    n : int
        First tap of the tail (taps ``c_n, c_{n+1}, ...``).
    max_k0 : int
        Largest power ``k0`` tried for the contraction ``||A^k0||_2 < 1`` (keyword-only).

    Returns
    -------
    float
        ``TAIL_SAFETY`` times the analytic bound (module notes).

    Raises
    ------
    UnstableLoopError
        If ``A`` is not Schur stable (no finite tail bound exists), or ``||A^k||_2`` stays
        above 1/2 up to ``k = max_k0`` (spectral radius too close to 1).
    ParameterError
        ``n < 1``.

    Examples
    --------
    >>> from liftedilc.operators.statespace import realization
    >>> from liftedilc.certification.bounds import realization_tail_bound
    >>> r = realization(0.5, 1.0, 1.0, 0.0)          # c_k = 0.5^(k-1)
    >>> exact = 0.5 ** 9 / (1 - 0.5)                  # sum_{k >= 10} c_k
    >>> bool(exact <= realization_tail_bound(r, 10) <= 2 * exact)
    True
    """
    return block_realization_tail_bound(real.as_block(), n, max_k0=max_k0)


def sup_bound(T, *, tail_rtol: float = TAIL_RTOL, grid_rtol: float = GRID_RTOL,
              max_grid: int = MAX_GRID, max_taps: int = MAX_TAPS) -> FrequencyBound:
    """N-independent bound ``sup_w |T(e^{jw})| >= ||T_N||_2`` for every ``N``.

    ``T`` is a :class:`~liftedilc.operators.statespace.Realization` or a causal Toeplitz operator
    carrying one (``T.realization``); its impulse response is truncated at ``n`` taps
    (doubling ``n`` until the realization tail bound is below ``tail_rtol * ||c_n||_2``) and
    bounded by :func:`polynomial_sup_bound` plus the tail bound plus the Markov rounding
    allowance.

    Parameters
    ----------
    T : Realization or CausalToeplitz
        The model, or a causal operator carrying one in ``T.realization``.
    tail_rtol : float
        Taps whose l1 norm is below ``tail_rtol`` times the kept taps' 2-norm are dropped
        and bounded by their l1 norm instead (default :data:`TAIL_RTOL`).
    grid_rtol : float
        Target relative excess of the cell bounds over the grid maximum (default
        :data:`GRID_RTOL`); a tighter value refines more cells.
    max_grid : int
        Largest FFT grid (default :data:`MAX_GRID`); a capped grid keeps the bound
        rigorous, only looser.
    max_taps : int
        Most taps kept (default :data:`MAX_TAPS`); the rest go into the tail.

    Returns
    -------
    FrequencyBound
        ``upper >= sup_w |T(e^{jw})|``, valid for every trial length (``all_N`` True).

    Raises
    ------
    SystemTypeError
        ``T`` is neither a Realization nor an operator with one.
    UnstableLoopError
        The realization is not Schur stable (the sup is infinite).

    Examples
    --------
    >>> from liftedilc.operators.statespace import realization
    >>> from liftedilc.certification import sup_bound
    >>> b = sup_bound(realization(0.5, 1.0, 0.5, 1.0))   # 1 + 0.5 z^-1/(1 - 0.5 z^-1)
    >>> bool(2.0 <= b.upper < 2.0 + 1e-8), b.all_N
    (True, True)
    """
    real = T if isinstance(T, Realization) else getattr(T, "realization", None)
    if not isinstance(real, Realization):
        raise SystemTypeError(
            "sup_bound needs a Realization or a causal Toeplitz operator with a realization, "
            f"got {type(T).__name__}" + (" without realization" if hasattr(T, "realization")
                                         else ""))
    return block_sup_bound(real.as_block(), tail_rtol=tail_rtol, grid_rtol=grid_rtol,
                           max_grid=max_grid, max_taps=max_taps)


def finite_from_sup(T, supb: FrequencyBound) -> FrequencyBound | None:
    """Finite-N bound reusing the polynomial of :func:`sup_bound` (no second FFT).

    Valid when the operator's column starts with exactly the ``m`` Markov parameters the
    N-independent bound used: then ``||T_N|| <= sup |p_m| + sum_{k>=m} |c_k|`` with the
    stored tail. Returns ``None`` otherwise (no realization, or another column).

    Parameters
    ----------
    T : CausalToeplitz
        The operator (square, with a realization).
    supb : FrequencyBound
        The result of :func:`sup_bound` for ``T``.

    Returns
    -------
    FrequencyBound or None
        ``upper >= ||T_N||_2`` for this ``N`` (``all_N`` False), or ``None``.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc import lift
    >>> from liftedilc.certification.bounds import finite_from_sup, sup_bound
    >>> G = lift(ct.ss(0.5, 1.0, 1.0, 0.0, 1.0), 50)  # sup |1 / (1 - 0.5 z^-1)| = 2
    >>> s = sup_bound(G)
    >>> f = finite_from_sup(G, s)
    >>> f.n_taps == s.n_taps, bool(f.upper <= 2 + 1e-8)
    (True, True)
    """
    op = square_operator(T)
    c = causal_column(op)
    real = getattr(op, "realization", None)
    m = supb.n_taps
    if c is None or not isinstance(real, Realization) or len(c) < m \
            or not np.array_equal(c[:m], real.markov(m)):
        return None
    tail = float(_tail_sums(c)[m])
    return FrequencyBound(supb.poly_upper + tail, supb.poly_upper, supb.grid_max,
                          supb.omega_peak, m, supb.grid_size, tail, supb.remainder,
                          supb.rounding, False,
                          f"N-tap polynomial, {m} taps (shared with the N-independent bound), "
                          "stored tail l1 added; FFT grid, second-order Taylor cells, cubic "
                          "remainder")


__all__ = ["FrequencyBound", "bernstein_grid_bound", "polynomial_sup_bound", "frequency_bound",
           "realization_tail_bound", "sup_bound", "finite_from_sup"]
