r"""The factors of the robust condition: trigonometric polynomials with an l1 tail.

Every factor of ``Q (1 - G L)`` (FIR taps exactly; a stable realization by its first ``n``
Markov parameters plus the certified bound on the rest) is a :class:`Factor`; products are
convolutions, and :func:`cell_bounds` bounds ``|p|`` on every cell of an FFT grid (or at
given points) with the package's one sup-on-a-grid engine,
:func:`liftedilc.certification.symbol.symbol_cell_bounds` (the taps with their lead; the
tail added). The theory is in :mod:`liftedilc.robust` and ``docs/theory/robust-ilc.md``;
this module holds the pieces that :mod:`liftedilc.robust_members` needs as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.signal as sig

from liftedilc._validate import as_int, as_vector
from liftedilc.certification.symbol import fft_error, symbol_cell_bounds
from liftedilc.errors import ParameterError, SystemTypeError, UnstableLoopError
from liftedilc.lifting import discretize
from liftedilc.operators.statespace import (
    Realization,
    current_markov_policy,
    realization,
)

EPS = float(np.finfo(float).eps)

#: Impulse responses of stable factors are truncated once the l1 tail bound is below this
#: fraction of the l1 norm of the kept taps.
ROBUST_TAIL_RTOL = 1e-10

#: Safety factor on the FFT and convolution rounding allowances.
ROBUST_ROUNDING_FACTOR = 10.0

#: Rounding allowance of Markov parameters from a realization (per tap and state), as for
#: the certificates' N-independent bound.
ROBUST_MARKOV_ROUNDING_FACTOR = 8.0


# -----------------------------------------------------------------------------------------
# factors: trigonometric polynomials with an l1 tail
# -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Factor:
    """``sum_j c[j] e^{-jw (j - lead)}`` plus an unknown part of l1 norm ``<= tail``.

    Parameters
    ----------
    c : ndarray
        Coefficients; ``c[j]`` multiplies ``e^{-jw (j - lead)}`` (offset ``j - lead``
        samples).
    lead : int, optional
        Number of leading (non-causal) coefficients (default 0).
    tail : float, optional
        Upper bound on the l1 norm of the part not in ``c`` (truncation and rounding),
        default 0.

    Examples
    --------
    ``p(w) = e^{jw} - 0.5``: at ``w = 0, pi/2, pi`` (a grid of ``M = 4``) it is ``0.5``,
    ``-0.5 + j`` and ``-1.5``:

    >>> import numpy as np
    >>> from liftedilc.robust_factors import Factor
    >>> p = Factor(np.array([1.0, -0.5]), lead=1)
    >>> p.offsets.tolist(), p.l1
    ([-1.0, 0.0], 1.5)
    >>> p.values(4).tolist()
    [(0.5+0j), (-0.5+1j), (-1.5+0j)]
    >>> p.delayed(2).c.tolist(), p.delayed(2).lead
    ([0.0, 1.0, -0.5], 0)
    """

    c: np.ndarray
    lead: int = 0
    tail: float = 0.0

    @property
    def l1(self) -> float:
        return float(np.sum(np.abs(self.c)))

    @property
    def offsets(self) -> np.ndarray:
        return np.arange(self.c.size, dtype=float) - self.lead

    @property
    def moment1(self) -> float:
        return float(np.sum(np.abs(self.offsets) * np.abs(self.c)))

    @property
    def moment2(self) -> float:
        return float(np.sum(self.offsets**2 * np.abs(self.c)))

    def scaled(self, a: float) -> Factor:
        return Factor(a * self.c, self.lead, abs(a) * self.tail)

    def delayed(self, d: int) -> Factor:
        """``z^-d`` times the factor (exact)."""
        if d <= self.lead:
            return Factor(self.c, self.lead - d, self.tail)
        return Factor(np.concatenate([np.zeros(d - self.lead), self.c]), 0, self.tail)

    def values(self, M: int, *, derivative: bool = False) -> np.ndarray:
        """Values (or d/dw) at ``w_i = 2 pi i / M``, ``i = 0..M/2`` (FFT)."""
        v, d = self.spectra(M)
        return d if derivative else v

    def spectra(self, M: int) -> tuple[np.ndarray, np.ndarray]:
        """Values and d/dw at ``w_i = 2 pi i / M``, ``i = 0..M/2``: one real FFT of two rows.

        The coefficient of offset ``k = j - lead`` is placed at index ``k mod M``
        (``e^{-j w_i k}`` has period ``M`` in ``k``), so no phase factor is multiplied in;
        ``p'(w) = sum -j k c_k e^{-jwk}`` is ``-j`` times the real FFT of ``k c_k``.
        """
        n = self.c.size
        if n > M:
            raise ParameterError(f"grid of {M} points is shorter than {n} taps")
        rows = np.zeros((2, M))
        k = np.arange(n) - self.lead
        idx = np.mod(k, M)
        rows[0, idx] = self.c
        rows[1, idx] = k * self.c
        X = np.fft.rfft(rows, axis=1)
        return X[0], -1j * X[1]

    def rounding(self, M: int) -> float:
        """Bound on the FFT error of any value (Higham 2002, Thm. 24.2: the engine's
        :func:`~liftedilc.certification.symbol.fft_error`)."""
        return fft_error(self.c, max(M, 2))


def multiply(a: Factor, b: Factor) -> Factor:
    """The product of two factors (coefficients convolved, tails combined, rounding added).

    Parameters
    ----------
    a, b : Factor
        The factors.

    Returns
    -------
    Factor
        ``a b``: coefficients ``a.c * b.c`` (convolution), lead ``a.lead + b.lead``, tail
        ``a.tail (|b|_1 + b.tail) + b.tail |a|_1`` plus the convolution rounding bound.

    Examples
    --------
    ``(1 + z^-1)(1 - z^-1) = 1 - z^-2``:

    >>> from liftedilc.robust_factors import factor, multiply
    >>> p = multiply(factor(([1.0, 1.0], 0)), factor(([1.0, -1.0], 0)))
    >>> p.c.tolist(), p.lead, p.tail < 1e-12
    ([1.0, 0.0, -1.0], 0, True)
    """
    c = sig.convolve(a.c, b.c, method="auto")
    rnd = ROBUST_ROUNDING_FACTOR * (a.c.size + b.c.size) * EPS * a.l1 * b.l1
    tail = a.tail * (b.l1 + b.tail) + b.tail * a.l1 + rnd
    return Factor(c, a.lead + b.lead, tail)


def one_minus(a: Factor) -> Factor:
    """``1 - a`` (exact).

    Parameters
    ----------
    a : Factor
        The factor.

    Returns
    -------
    Factor
        ``1 - a`` with the same lead and tail (padded so that offset 0 exists).

    Examples
    --------
    >>> from liftedilc.robust_factors import factor, one_minus
    >>> one_minus(factor(([0.5, 0.25], 0))).c.tolist()
    [0.5, -0.25]
    """
    c = -np.array(a.c, dtype=float)
    if a.lead >= c.size:
        c = np.concatenate([c, np.zeros(a.lead - c.size + 1)])
    c[a.lead] += 1.0
    return Factor(c, a.lead, a.tail)


def factor(obj, *, dt: float | None = None, tail_rtol: float = ROBUST_TAIL_RTOL,
           max_taps: int = 2**20) -> Factor:
    """A :class:`Factor` from FIR ``(taps, lead)``, a number, a Realization or a system.

    A system or realization must be Schur stable (its frequency response must be bounded);
    its impulse response is truncated where the realization tail bound falls below
    ``tail_rtol`` times the kept l1 norm.

    Parameters
    ----------
    obj : Factor, float, tuple ``(taps, lead)``, Realization or control system
        A number (a constant), FIR taps with ``lead >= 0`` leading (non-causal) taps, or a
        SISO Schur-stable system (discrete, or continuous with ``dt``, ZOH). A Factor is
        returned as it is.
    dt : float, optional
        Sample time in seconds for a continuous system; keyword-only.
    tail_rtol : float, optional
        Truncate the impulse response when its tail bound is below this fraction of the
        kept l1 norm (default :data:`ROBUST_TAIL_RTOL`).
    max_taps : int, optional
        Most Markov parameters kept (the tail bound is then whatever remains).

    Returns
    -------
    Factor
        The coefficients and the l1 bound of everything not kept (truncation and the
        rounding allowance of the Markov parameters).

    Raises
    ------
    SystemTypeError
        ``obj`` of another type, or a system that is not SISO.
    ParameterError
        A negative FIR lead.
    UnstableLoopError
        A system or realization that is not Schur stable.
    SampleTimeError
        A continuous-time system without ``dt``.

    Examples
    --------
    ``0.5 / (1 - 0.5 z^-1)`` has the impulse response ``0.5^(k+1)``:

    >>> import control as ct
    >>> from liftedilc.robust_factors import factor
    >>> f = factor(ct.tf([0.5, 0], [1, -0.5], 1.0))
    >>> f.c[:4].tolist(), f.tail < 1e-10 * f.l1
    ([0.5, 0.25, 0.125, 0.0625], True)
    """
    if isinstance(obj, Factor):
        return obj
    if isinstance(obj, (int, float)) and not isinstance(obj, bool):
        return Factor(np.array([float(obj)]), 0, 0.0)
    if isinstance(obj, tuple) and len(obj) == 2:
        return Factor(as_vector(obj[0], "taps"), as_int(obj[1], "lead", minimum=0), 0.0)
    if isinstance(obj, (ct.StateSpace, ct.TransferFunction)):
        s = discretize(obj, dt=dt)
        if s.ninputs != 1 or s.noutputs != 1:
            raise SystemTypeError(f"a factor must be SISO, got {s.noutputs} x {s.ninputs}")
        obj = realization(s.A, s.B, s.C, s.D)
    if not isinstance(obj, Realization):
        raise SystemTypeError("a factor is FIR (taps, lead), a number, a Realization or a "
                              f"python-control system, got {type(obj).__name__}")
    return _realization_factor(obj, tail_rtol, max_taps)


def _realization_factor(real: Realization, tail_rtol: float, max_taps: int) -> Factor:
    if real.order == 0:
        return Factor(np.array([real.D]), 0, 0.0)
    key = (tuple(np.asarray(m, float).tobytes() for m in (real.A, real.B, real.C)),
           float(real.D), float(tail_rtol), int(max_taps), current_markov_policy())
    hit = _FACTOR_CACHE.get(key)
    if hit is None:
        hit = _compute_realization_factor(real, tail_rtol, max_taps)
        if len(_FACTOR_CACHE) >= _FACTOR_CACHE_SIZE:
            _FACTOR_CACHE.pop(next(iter(_FACTOR_CACHE)))
        _FACTOR_CACHE[key] = hit
    return hit


#: Factors of realizations already expanded (the same matrices give the same factor): a
#: synthesis checks the same members in every round.
_FACTOR_CACHE: dict = {}
_FACTOR_CACHE_SIZE = 256


def _start_taps(real: Realization, tail_rtol: float, max_taps: int) -> int:
    """A first guess of the taps needed, from the spectral radius (saves tail bounds)."""
    rho = float(np.max(np.abs(real.poles()))) if real.order else 0.0
    if not 0.0 < rho < 1.0:
        return 256
    # Non-normal transients: aim two decades below the tolerance.
    n = math.log(max(tail_rtol, 1e-300) * 1e-2) / math.log(rho)
    return int(min(max(256, 1 << int(math.ceil(math.log2(max(n, 1.0))))), max_taps))


def _compute_realization_factor(real: Realization, tail_rtol: float, max_taps: int) -> Factor:
    from liftedilc.certification import realization_tail_bound

    n = _start_taps(real, tail_rtol, max_taps)
    while True:
        c = real.markov(n)
        try:
            tail = realization_tail_bound(real, n)
        except UnstableLoopError as exc:
            raise UnstableLoopError(f"robust condition: {exc}") from exc
        # An infinite tail bound stays infinite at every n (its contraction test
        # overflowed): more taps would not make it finite.
        if (tail <= tail_rtol * max(float(np.sum(np.abs(c))), 1e-300) or n >= max_taps
                or math.isinf(tail)):
            break
        n = min(2 * n, max_taps)
    # Rounding of the Markov parameters themselves: the same allowance as the certificates'
    # N-independent bound (see docs/theory/convergence.md), and, as there, twice the
    # discrepancy to a long-double recomputation when that is larger. The formula's
    # n * order * eps does not hold for poles crowded near z = 1 (a double pole at 0.996:
    # 2.7e-11 against 1.1e-12; a 4th-order Butterworth at 100 kHz by matrix powers: 5.4e-7
    # against 1.9e-11). Claim files written before the check (markov_policy "blocks")
    # recompute without it.
    allow = ROBUST_MARKOV_ROUNDING_FACTOR * n * max(real.order, 1) * EPS * float(np.sum(np.abs(c)))
    if current_markov_policy() == "checked":
        from liftedilc.certification.blocks import markov_rounding_check
        allow = max(allow, markov_rounding_check(real.as_block(), c.reshape(n, 1, 1), allow))
    return Factor(c, 0, tail + allow)


def cell_bounds(p: Factor, M: int | None = None, *, centres=None, radius=None,
                samples=None, floor=None) -> tuple[np.ndarray, np.ndarray]:
    """Rigorous bounds on ``|p|`` over cells, and ``|p|`` at their centres (the kept taps).

    The package's one sup-on-a-grid engine
    (:func:`~liftedilc.certification.symbol.symbol_cell_bounds`) on the taps with their
    lead, plus the tail: either the cells ``|w - 2 pi i / M| <= pi / M`` of the FFT grid
    (``i = 0 .. M/2``) or ``|w - centres| <= radius``.

    Parameters
    ----------
    p : Factor
        The factor.
    M : int, optional
        FFT grid size (at least the number of taps); needed without ``centres``.
    centres : array_like, optional
        Cell centres in rad/sample (direct evaluation), keyword-only.
    radius : float or array_like, optional
        Cell radius with ``centres``, keyword-only.
    samples : tuple, optional
        The taps' symbol samples at the cells
        (:func:`~liftedilc.certification.symbol.symbol_samples` with ``lead=p.lead``),
        keyword-only: not evaluated again.
    floor : float or array_like, optional
        Cells whose linear-model bound (tail included) is at most this keep it; the second
        model is formed only above (keyword-only; see the engine).

    Returns
    -------
    upper, value : ndarray
        Per cell: the bound on ``|p|`` (tail included) and ``|p|`` of the kept taps at the
        centre (an estimate).

    Examples
    --------
    ``|e^{jw} - 0.5|`` peaks at ``1.5`` (``w = pi``):

    >>> import numpy as np
    >>> from liftedilc.robust_factors import Factor, cell_bounds
    >>> up, val = cell_bounds(Factor(np.array([1.0, -0.5]), lead=1), 64)
    >>> bool(np.all(up >= val)), round(float(up.max()), 6), round(float(val.max()), 6)
    (True, 1.5, 1.5)
    """
    up, val = symbol_cell_bounds(p.c, M, centres=centres, radius=radius, lead=p.lead,
                                 samples=samples,
                                 floor=None if floor is None else floor - p.tail)[2:]
    return up + p.tail, val


def _cell_upper(p: Factor, vals: np.ndarray | None, M: int, d: np.ndarray | None = None
                ) -> np.ndarray:
    """Bound on ``|p|`` over each cell ``|w - w_i| <= pi/M``: :func:`cell_bounds` on the
    FFT grid (``vals`` and ``d``, the values and derivatives of earlier callers, are not
    needed: the engine evaluates ``p, p', p''`` itself)."""
    return cell_bounds(p, M)[0]


__all__ = ["EPS", "ROBUST_TAIL_RTOL", "ROBUST_ROUNDING_FACTOR", "ROBUST_MARKOV_ROUNDING_FACTOR",
           "Factor", "factor", "multiply", "one_minus", "cell_bounds"]
