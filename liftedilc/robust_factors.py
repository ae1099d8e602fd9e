r"""The factors of the robust condition: trigonometric polynomials with an l1 tail.

Every factor of ``Q (1 - G L)`` (FIR taps exactly; a stable realization by its first ``n``
Markov parameters plus the certified bound on the rest) is a :class:`Factor`; products are
convolutions, and :func:`_cell_upper` bounds ``|p|`` on every cell of an FFT grid (Taylor
with the second-order remainder, FFT rounding, the tail). The theory is in
:mod:`liftedilc.robust` and ``docs/theory/robust-ilc.md``; this module holds the pieces that
:mod:`liftedilc.robust_members` needs as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.signal as sig

from liftedilc._validate import as_int, as_vector
from liftedilc.errors import ParameterError, SystemTypeError, UnstableLoopError
from liftedilc.lifting import discretize
from liftedilc.operators.statespace import Realization, realization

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
#: ``e^{-j k 2 pi / M}`` per (M, lead, taps): the step of :meth:`Factor.direct`.
_STEP_CACHE: dict = {}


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

    def direct(self, m0: int, K: int, M: int) -> tuple[np.ndarray, np.ndarray, float, float]:
        """Values, d/dw and their rounding bounds at ``w_r = 2 pi (m0 + r) / M``, ``r < K``.

        ``e^{-j w_r k}`` is ``e^{-j w_0 k}`` times ``r`` factors ``e^{-j k 2 pi / M}`` (a
        cumulative product). Rounding, relative to ``sum |c_k|`` (values) and ``sum |k c_k|``
        (derivatives): base phase ``(3 pi kmax + 4) eps``, each factor ``(2 delta kmax + 8)
        eps``, the sum ``2 n eps``; times ``ROBUST_ROUNDING_FACTOR``.
        """
        k = self.offsets
        n = k.size
        Z = np.empty((K, n), dtype=complex)
        Z[0] = np.exp(-1j * (2 * np.pi * m0 / M) * k)
        if K > 1:
            key = (M, self.lead, n)
            if key not in _STEP_CACHE:
                if len(_STEP_CACHE) >= 64:
                    _STEP_CACHE.pop(next(iter(_STEP_CACHE)))
                _STEP_CACHE[key] = np.exp(-1j * (2 * np.pi / M) * k)
            Z[1:] = _STEP_CACHE[key]
            np.cumprod(Z, axis=0, out=Z)
        # One real product over the interleaved (re, im) parts instead of two complex ones.
        Cb = np.zeros((2 * n, 4))
        Cb[0::2, 0] = Cb[1::2, 1] = self.c
        Cb[0::2, 2] = Cb[1::2, 3] = k * self.c
        Rr = Z.view(float) @ Cb
        v, d = Rr[:, 0] + 1j * Rr[:, 1], Rr[:, 3] - 1j * Rr[:, 2]
        kmax = max(float(np.max(np.abs(k))), 1.0)
        rel = ROBUST_ROUNDING_FACTOR * EPS * (3 * np.pi * kmax + 4 + K * (
            4 * np.pi * kmax / M + 8) + 2 * n)
        return v, d, rel * self.l1, rel * self.moment1

    def rounding(self, M: int) -> float:
        """Bound on the FFT error of any value (Higham 2002, Thm. 24.2)."""
        u = EPS / 2
        gamma4 = 4 * u / (1 - 4 * u)
        eta = EPS + gamma4 * (math.sqrt(2.0) + EPS)
        r = ROBUST_ROUNDING_FACTOR * math.log2(max(M, 2)) * eta
        return r / (1 - r) * math.sqrt(M) * float(np.linalg.norm(self.c))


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
           float(real.D), float(tail_rtol), int(max_taps))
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
        if tail <= tail_rtol * max(float(np.sum(np.abs(c))), 1e-300) or n >= max_taps:
            break
        n = min(2 * n, max_taps)
    # Rounding of the Markov parameters themselves: the same allowance as the certificates'
    # N-independent bound (see docs/theory/convergence.md).
    allow = ROBUST_MARKOV_ROUNDING_FACTOR * n * max(real.order, 1) * EPS * float(np.sum(np.abs(c)))
    return Factor(c, 0, tail + allow)


def _cell_upper(p: Factor, vals: np.ndarray, M: int, d: np.ndarray | None = None
                ) -> np.ndarray:
    """Bound on ``|p|`` over each cell ``|w - w_i| <= h = pi/M``.

    ``p(w_i + t) = p_i + p'_i t + R`` with ``|R| <= t^2/2 max|p''| <= t^2/2 sum k^2 |c_k|``.
    ``|p_i + p'_i t|^2`` is a convex quadratic in ``t``, so its maximum on ``[-h, h]`` is at
    an end: ``max(|p_i + h p'_i|, |p_i - h p'_i|)``. At a peak of ``|p|`` (where
    ``Re(p conj p') = 0``) that exceeds ``|p_i|`` only to second order, even at a lightly
    damped resonance whose phase turns fast. ``p'_i`` comes from one more FFT, its rounding
    bounded like the values' (times the largest offset); pass ``d`` when it is at hand.
    """
    h = math.pi / M
    if d is None:
        d = p.values(M, derivative=True)
    drnd = p.rounding(M) * max(float(np.max(np.abs(p.offsets))), 1.0)
    return _cell_from(vals, d, h, p.rounding(M), drnd, p)


def _cell_from(vals, d, h: float, rnd: float, drnd: float, p: Factor) -> np.ndarray:
    """:func:`_cell_upper` from values, derivatives and their rounding bounds."""
    return _ends(vals, d, h)[0] + (h * drnd + 0.5 * h * h * p.moment2 + p.tail + rnd)


#: Relative allowance for the rounding of the real arithmetic in :func:`_ends`.
_ENDS_ROUNDING = 16 * EPS


def _ends(v: np.ndarray, d: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``max(|v + h d|, |v - h d|)`` (rounded up by ``_ENDS_ROUNDING``) and ``|v|``.

    ``|v +- h d|^2 = |v|^2 + h^2 |d|^2 +- 2 h Re(v conj d)``: the larger end takes ``+|.|``.
    """
    a, b, c, e = v.real, v.imag, d.real, d.imag
    s1 = a * a + b * b
    t = (c * c + e * e) * (h * h) + s1 + 2 * h * np.abs(a * c + b * e)
    np.sqrt(t, out=t)
    t *= 1.0 + _ENDS_ROUNDING
    return t, np.sqrt(s1)


__all__ = ["EPS", "ROBUST_TAIL_RTOL", "ROBUST_ROUNDING_FACTOR", "ROBUST_MARKOV_ROUNDING_FACTOR",
           "Factor", "factor", "multiply", "one_minus"]
