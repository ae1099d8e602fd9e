r"""Rigorous upper bound on ``||T||_2`` for products of Toeplitz sections, without a dense SVD.

For an operator that gives its structure (``symbol_taps()`` and ``edge_range()``, as
:class:`~liftedilc.laws._qmap.QFilteredMap` does) write ``T = T_n(s) + E``. Then

.. math::

    ||T||_2 \le \sup_\omega |s_n(e^{j\omega})| + ||E||_2 ,

the first term by :func:`~liftedilc.certification.bounds.frequency_bound` on the taps of
``s`` (``|k| < n``; a negligible tail is cut and its l1 norm added), the second exactly
from the low-rank form of ``E`` (``docs/theory/structured-maps.md``): its first ``lead``
columns are computed (``T e_j - T_n(s) e_j``) and, on the other columns, ``E = V V^T E``
with ``V = edge_range()``, so ``E = [E_a, V] [I_a, (I - D_a) E^T V]^T`` and ``||E||_2``
is the norm of a ``(lead + k)``-square matrix (two thin QR factorizations).

Rounding: every computed matvec and tap is within ``SECTION_ROUNDING_FACTOR (log2 n +
taps + order) eps S`` (relative, per unit norm) of the exact one, with ``S = tap_scale()``
(``||q||_1 (1 + ||l||_1 ||g||_1)``, a bound on every intermediate operator norm): twice
that is added to the bound. The decomposition is checked a posteriori on a probe vector: a
residual ``||E x - V V^T E x||`` beyond the allowance means the operator's structure is
not what it claims, and no bound is given (:class:`~liftedilc.errors.NumericalError`).

On the complement of the row space ``W`` of ``E`` the map is ``T_n(s)`` exactly; the
complement bound (:mod:`~liftedilc.certification._complement`) proves ``||T||^2 <=
lambda`` by a ``k x k`` Schur check against ``K = T_n(s)^T T_n(s)`` there (any trial
matrix ``Z``, conjugate gradients for a good one), not against ``c^2 I`` as the ``2k x 2k``
compression does: it decides long windows of lightly damped plants (``zeta = 0.001`` at N
= 5000 .. 1e5: the symbol's sup, 0.968-0.974, where the compression gave 1.016-1.021).

For a zero-phase ``Q = F^T F`` the factor form ``||T|| <= ||F^T|| ||F (I - L P G)||`` is
a second bound (``sup |f|`` times the bound above for the causal-``F`` map, whose edge
terms have rank ``lead`` only); the smaller is used. It is the tight one when the peak of
``|s|`` lies in the pass band of ``Q`` (``|f| ~ 1`` there): measured 7.6e-4 above the
dense norm 0.96999 at N = 1500, against the compression's bound above 1.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np
from scipy.sparse.linalg import LinearOperator

from liftedilc.errors import NumericalError
from liftedilc.operators.toeplitz import Toeplitz

from ._complement import COMPLEMENT_GAPS, complement_bound
from .bounds import bernstein_grid_bound
from .symbol import symbol_sup_bound
from .tolerances import EPS, GRID_RTOL, MAX_GRID, SECTION_ROUNDING_FACTOR, TAIL_RTOL

#: Coarsest grid remainder (relative) of the symbol bounds here: the bound's width is the
#: symbol's (the complement bound passes just above it), and a 1e-9 grid (certify's
#: default) on the long taps of a lightly damped plant would only cost time.
SECTION_GRID_RTOL = 1e-5

#: Symbols with more taps than this get the coarser target ``SECTION_LONG_GRID_RTOL``
#: (measured at N = 1e4, zeta = 0.001: 0.4 s for a width of 4e-5 against 1.3 s for 5e-6).
SECTION_FINE_TAPS = 2**14

#: See ``SECTION_FINE_TAPS``.
SECTION_LONG_GRID_RTOL = 1e-4

#: Work budget of the first (capped) pass of the symbol sup engine (tap evaluations).
SECTION_REFINE_BUDGET = 2**24

#: A first pass whose bound exceeds its grid maximum by more than this (relative) is
#: starved (long taps: the global curvature moments are large everywhere); a second pass
#: targets a quarter of this width.
SECTION_STARVED_RTOL = 1e-4

#: The zero-phase factor bound is skipped when the first bound already decides (below 1)
#: and the window is longer than this (samples): it costs a second symbol sup and
#: complement bound and can only narrow a bracket that decides. It is not skipped
#: otherwise: on truncated taps ``sup |f| sup |f (1 - l g)|`` can lie below ``sup |s|``
#: (measured: 0.9689 against 0.9751 at N = 4200, zeta = 0.001).
FACTOR_DECIDED_MAX_N = 2048


@dataclass(frozen=True)
class SectionBound:
    """``||T||_2 <= upper <= symbol + edge + rounding`` (module docs).

    ``upper`` is the smallest of the proven bounds: the sum ``symbol + edge + rounding``,
    the 2 x 2 compression on the edge terms' row space, the complement bound (the Schur
    check against the exact section on the complement), and for a zero-phase ``Q`` the
    factor bound (then every field is the causal-``F`` map's times ``sup |f|``);
    ``method`` says which one it is.

    Parameters
    ----------
    upper : float
        The rigorous bound of ``||T||_2``.
    symbol : float
        Bound of ``sup_w |s_n(e^{jw})|``, the Toeplitz part.
    edge : float
        ``||E||_2`` of the low-rank edge terms.
    rounding : float
        Allowance added for the rounding of the computed matvecs and taps.
    omega_peak : float
        Frequency of the symbol's peak [rad/sample].
    edge_rank : int
        Rank bound of ``E`` (``lead`` plus the columns of ``edge_range()``).
    method : str
        Which bound ``upper`` is, in words.
    seconds : float
        Wall time of the bound.
    complement : float
        The complement bound alone (``inf`` when it was not computed or did not pass).

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc import lift
    >>> from liftedilc.laws.q_filtered import QFilteredLaw
    >>> from liftedilc.certification.sections import section_bound
    >>> G = ct.tf([0.5], [1, -0.5], 1.0)
    >>> law = QFilteredLaw([0.2, 0.5], lead=1, N=50, Q=G)
    >>> T = law.trial_maps(lift(G, 51)).input
    >>> b = section_bound(T)
    >>> dense = np.linalg.norm(T.to_dense(), 2)
    >>> bool(b.symbol <= dense <= b.upper <= b.symbol + b.edge + b.rounding)
    True
    """

    upper: float
    symbol: float
    edge: float
    rounding: float
    omega_peak: float
    edge_rank: int
    method: str
    seconds: float
    complement: float = math.inf

    def to_dict(self) -> dict:
        return asdict(self)


def has_sections(T) -> bool:
    """True when ``T`` gives the structure :func:`section_bound` needs.

    Parameters
    ----------
    T : operator (any object)
        Any operator.

    Returns
    -------
    bool
        Whether ``T`` has callable ``symbol_taps`` and ``edge_range``.

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc import lift
    >>> from liftedilc.laws.q_filtered import QFilteredLaw
    >>> from liftedilc.certification.sections import has_sections
    >>> G = ct.tf([0.5], [1, -0.5], 1.0)
    >>> T = QFilteredLaw([0.5], lead=0, N=20, Q=G).trial_maps(lift(G, 20)).input
    >>> has_sections(T), has_sections(np.eye(3))
    (True, False)
    """
    return callable(getattr(T, "symbol_taps", None)) and callable(
        getattr(T, "edge_range", None))


def _trimmed_symbol_bound(s: np.ndarray, n: int, tail_rtol: float, grid_rtol: float,
                          max_grid: int):
    """Frequency bound of ``T_n(s)`` on the taps that matter, the cut tail's l1 added."""
    k = np.arange(-(n - 1), n)
    a = np.abs(s)
    l2 = float(np.linalg.norm(s))
    # Tail by distance from the diagonal: drop |k| > K while its l1 <= tail_rtol ||s||_2.
    by_dist = np.zeros(n)
    np.add.at(by_dist, np.abs(k), a)
    tail_from = np.cumsum(by_dist[::-1])[::-1]          # sum over |k| >= K
    ok = np.flatnonzero(tail_from <= tail_rtol * l2)
    K = int(ok[0]) if ok.size else n
    K = max(K, 1)
    tail = float(tail_from[K]) if K < n else 0.0
    mid = n - 1
    taps = s[mid - (K - 1): mid + K]
    try:
        up, omega = _staged_sup(taps, grid_rtol, max_grid)
    except ValueError:
        # bounds.frequency_bound's local refinement fails when no cell is "hot"
        # (argmax of an empty array): the plain Bernstein grid bound instead.
        up, omega = _bernstein_bound(taps)
    return up + tail * (1 + 4 * EPS), omega


def _staged_sup(taps: np.ndarray, grid_rtol: float, max_grid: int) -> tuple[float, float]:
    """``sup |p|`` of two-sided taps (a unimodular factor makes them causal): the sup
    engine with a capped grid and budget first, then, when that bound is starved (its
    width above ``SECTION_STARVED_RTOL``), a coarser target, which lets the engine take a
    finer uniform grid instead of refining cells one by one; the smaller bound."""
    if taps.shape[0] > SECTION_FINE_TAPS:
        grid_rtol = max(grid_rtol, SECTION_LONG_GRID_RTOL)
    first = symbol_sup_bound(taps, grid_rtol=grid_rtol, max_grid=min(max_grid, 2**21),
                             budget=SECTION_REFINE_BUDGET)
    best = first
    if first.upper > first.grid_max * (1 + SECTION_STARVED_RTOL):
        second = symbol_sup_bound(taps, grid_rtol=SECTION_STARVED_RTOL / 4,
                                  max_grid=max_grid)
        if second.upper < best.upper:
            best = second
    return best.upper, best.omega_peak


def _bernstein_bound(c: np.ndarray) -> tuple[float, float]:
    """``sup |p| <= (max_grid + rounding) / (1 - d pi / M)`` on ``M >= 16 d`` points."""
    import scipy.fft

    d = max(c.shape[0] - 1, 1)
    M = 1 << max(int(math.ceil(math.log2(16 * d))), 4)
    P = np.abs(scipy.fft.rfft(c, M))
    i = int(np.argmax(P))
    rounding = 10 * math.log2(M) * EPS * math.sqrt(M) * float(np.linalg.norm(c))
    return bernstein_grid_bound(float(P[i]) + rounding, d, M) * (1 + 4 * EPS), \
        2 * math.pi * i / M


def _thin_norm(U: np.ndarray, W: np.ndarray) -> float:
    """``||U W^T||_2`` from thin QR factors (``n x r`` each)."""
    if U.shape[1] == 0:
        return 0.0
    _, Ru = np.linalg.qr(U)
    _, Rw = np.linalg.qr(W)
    s = np.linalg.svd(Ru @ Rw.T, compute_uv=False)
    r = U.shape[1]
    # QR and SVD backward errors, relative (LAPACK Users' Guide 4.9): generous factor.
    return float(s[0]) * (1 + 100 * (U.shape[0] + r) * EPS)


def section_bound(T, *, tail_rtol: float = TAIL_RTOL, grid_rtol: float = GRID_RTOL,
                  max_grid: int = MAX_GRID, seed: int = 0) -> SectionBound:
    """Rigorous ``||T||_2 <= sup |s| + ||E||_2`` for an operator with Toeplitz-section
    structure (module docs); the public certificate of Q-filtered maps at any N.

    Parameters
    ----------
    T : operator with ``symbol_taps()``, ``edge_range()``, ``tap_scale()``, ``lead``
        E.g. the input map of :class:`~liftedilc.laws.q_filtered.QFilteredLaw` (a
        :class:`~liftedilc.laws._qmap.QFilteredMap`).
    tail_rtol, grid_rtol, max_grid :
        As in :func:`~liftedilc.certification.bounds.frequency_bound`.

    Returns
    -------
    SectionBound

    Raises
    ------
    NumericalError
        When the a-posteriori check of the edge decomposition fails, or the filter has no
        stable realization.

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc import lift
    >>> from liftedilc.laws.q_filtered import QFilteredLaw
    >>> from liftedilc.certification.sections import section_bound
    >>> law = QFilteredLaw([0.2, 0.5], lead=1, N=200, Q=ct.tf([0.5], [1, -0.5], 1.0),
    ...                    zero_phase=True)
    >>> T = law.trial_maps(lift(ct.tf([0.5], [1, -0.5], 1.0), 201)).input
    >>> b = section_bound(T)
    >>> bool(np.linalg.norm(T.to_dense(), 2) <= b.upper)
    True
    """
    t0 = time.perf_counter()
    grid_rtol = max(float(grid_rtol), SECTION_GRID_RTOL)
    main = _one_bound(T, tail_rtol, grid_rtol, max_grid, seed)
    # The factor bound only narrows a bracket that already decides: skipped then on a
    # long window, where it would double the cost.
    skip = main.upper < 1.0 and T.shape[0] > FACTOR_DECIDED_MAX_N
    if not skip and getattr(T, "zero_phase", False) and callable(
            getattr(T, "causal_part", None)):
        f_sup = _symbol_bound(_causal_symbol(T), T.N, tail_rtol, grid_rtol, max_grid)[0]
        part = _one_bound(T.causal_part(), tail_rtol, grid_rtol, max_grid, seed)
        alt = f_sup * part.upper
        if alt < main.upper:
            main = SectionBound(alt, f_sup * part.symbol, f_sup * part.edge,
                                f_sup * part.rounding, part.omega_peak, part.edge_rank,
                                "||F^T|| ||F (I - L P G)||: sup|f| times (" + part.method
                                + ")", 0.0, min(main.complement, f_sup * part.complement))
    return SectionBound(**{**asdict(main), "seconds": time.perf_counter() - t0})


def _causal_symbol(T) -> np.ndarray:
    """Taps of ``f`` (``|k| < n``, two-sided layout) for ``sup |f| = ||F^T||`` bound
    (blocks ``(2n - 1, m, m)`` for a block filter)."""
    n = T.N
    F = T.F
    f = np.asarray(F.column if hasattr(F, "column") else F.markov, float)
    s = np.zeros((2 * n - 1,) + f.shape[1:])
    s[n - 1:] = f[:n]
    return s


class _ScalarSection:
    """``T_n(s)`` of scalar taps ``s_k``, ``|k| < n``; its transpose by the flip identity."""

    def __init__(self, s: np.ndarray, n: int):
        self._T = Toeplitz(s, n - 1, n)

    def matvec(self, X):
        return self._T.matvec(X)

    def rmatvec(self, X):
        return self._T.matvec(X[::-1])[::-1]


class _BlockSection:
    """``T_n(s)`` of ``m x m`` blocks ``s_k``, ``|k| < n`` (time-major vectors)."""

    def __init__(self, s: np.ndarray, n: int):
        self.s, self.n, self.m = s, n, s.shape[1]

    def _shaped(self, X):
        return X.reshape((self.n, self.m) + X.shape[1:])

    def matvec(self, X):
        from liftedilc.laws._qmap_block import block_band
        return block_band(self.s, self.n - 1, self._shaped(X)).reshape(X.shape)

    def rmatvec(self, X):
        from liftedilc.laws._qmap_block import block_band_t
        return block_band_t(self.s, self.n - 1, self._shaped(X)).reshape(X.shape)


def _symbol_bound(s: np.ndarray, n: int, tail_rtol, grid_rtol, max_grid):
    """``sup |s|`` (scalar taps) or ``sup sigma_max(s)`` (blocks) on the taps that matter."""
    if s.ndim == 1:
        return _trimmed_symbol_bound(s, n, tail_rtol, grid_rtol, max_grid)
    from .blocks import matrix_symbol_bound

    # By distance from the diagonal (Frobenius norms >= spectral): drop |k| >= K while
    # their sum is below tail_rtol times the l2 size of the taps; the sum is added.
    norms = np.sqrt(np.sum(s * s, axis=(1, 2)))
    by_dist = np.zeros(n)
    np.add.at(by_dist, np.abs(np.arange(-(n - 1), n)), norms)
    tail_from = np.cumsum(by_dist[::-1])[::-1]
    ok = np.flatnonzero(tail_from <= tail_rtol * float(np.linalg.norm(norms)))
    K = max(int(ok[0]) if ok.size else n, 1)
    tail = float(tail_from[K]) if K < n else 0.0
    # A unimodular factor e^{-j w (K-1)} shifts the two-sided taps to causal ones and
    # leaves sigma_max unchanged.
    b = matrix_symbol_bound(s[n - K: n - 1 + K], grid_rtol=grid_rtol, max_grid=max_grid)
    return b.upper + tail * (1 + 4 * EPS), b.omega_peak


def _section_symbol_bound(T, s, n: int, tail_rtol, grid_rtol, max_grid):
    """``c >= ||T_n(s)||``: ``sup |sigma|`` of the whole symbol whose section ``T_n(s)`` is
    (``T.symbol_laurent()``, when the plant's taps are extended: they decay smoothly,
    where the taps ``|k| < n`` end abruptly, which costs the sup engine many refined
    cells), else of the taps ``|k| < n``."""
    lau = getattr(T, "symbol_laurent", None)
    whole = lau() if callable(lau) else None
    if whole is None:
        return _symbol_bound(s, n, tail_rtol, grid_rtol, max_grid)
    sig = np.asarray(whole[0], float)
    if s.ndim == 1:
        sig = sig.reshape(-1)
    return _laurent_bound(sig, tail_rtol, grid_rtol, max_grid)


def _laurent_bound(sig: np.ndarray, tail_rtol, grid_rtol, max_grid):
    """``sup |sigma|`` (or ``sup sigma_max``) of all taps: each end trimmed while its l1
    (Frobenius block norms) stays below ``tail_rtol / 2`` of the taps' l2 size, the cut
    added; a unimodular factor makes the kept taps causal."""
    norms = np.abs(sig) if sig.ndim == 1 else np.sqrt(np.sum(sig * sig, axis=(1, 2)))
    cut = 0.5 * tail_rtol * float(np.linalg.norm(norms))
    head = np.cumsum(norms)
    tail = np.cumsum(norms[::-1])
    lo = int(np.searchsorted(head, cut, side="right"))
    hi = sig.shape[0] - int(np.searchsorted(tail, cut, side="right"))
    if hi <= lo:
        lo, hi = 0, sig.shape[0]
    dropped = (float(head[lo - 1]) if lo else 0.0) + (
        float(tail[sig.shape[0] - hi - 1]) if hi < sig.shape[0] else 0.0)
    taps = sig[lo:hi]
    if sig.ndim == 1:
        try:
            up, omega = _staged_sup(taps, grid_rtol, max_grid)
        except ValueError:
            up, omega = _bernstein_bound(taps)
    else:
        from .blocks import matrix_symbol_bound
        b = matrix_symbol_bound(taps, grid_rtol=grid_rtol, max_grid=max_grid)
        up, omega = b.upper, b.omega_peak
    return up + dropped * (1 + 4 * EPS), omega


def _one_bound(T, tail_rtol, grid_rtol, max_grid, seed) -> SectionBound:
    # Block maps: ``lead`` block columns are ``lead m`` entries; n counts time samples.
    n, lead = T.shape[0], int(getattr(T, "lead_entries", T.lead))
    s = np.asarray(T.symbol_taps(), float)
    samples = int(T.N)
    sym, omega = _section_symbol_bound(T, s, samples, tail_rtol, grid_rtol, max_grid)
    Ts = _ScalarSection(s, n) if s.ndim == 1 else _BlockSection(s, samples)
    V = np.asarray(T.edge_range(), float)
    scale = float(T.tap_scale()) * (1 if s.ndim == 1 else max(s.shape[1:]))
    allowance = SECTION_ROUNDING_FACTOR * (math.log2(2 * n + 2) + np.shape(T.taps)[0]
                                           + V.shape[1] + 2) * EPS * scale
    err = getattr(T, "symbol_error", None)
    if callable(err):
        # ||T_n(s_exact - s_computed)|| <= ||s_exact - s_computed||_1.
        allowance += float(err())
    Ia = np.zeros((n, lead))
    Ia[np.arange(lead), np.arange(lead)] = 1.0
    Ea = np.asarray(T.matvec(Ia), float) - Ts.matvec(Ia) if lead else np.zeros((n, 0))
    Y = np.asarray(T.rmatvec(V), float) - Ts.rmatvec(V) if V.shape[1] \
        else np.zeros((n, 0))
    Y[:lead] = 0.0
    _check_decomposition(T, Ts, V, Y, lead, allowance, seed)
    U = np.concatenate([Ea, V], axis=1)
    W = np.concatenate([Ia, Y], axis=1)
    edge = _thin_norm(U, W)
    rounding = 2 * allowance
    upper = (sym + edge + rounding) * (1 + 4 * EPS)
    method = (f"symbol sup of T_n(s) ({sym:.6g}) + ||E||_2 of the edge terms ({edge:.6g}, "
              f"rank <= {U.shape[1]}) + rounding ({rounding:.2g})")
    comp, dim, Wo, MV = _compressed_bound(T, Ts, sym + rounding, W, allowance)
    if comp < upper:
        upper = comp
        method = (f"2 x 2 compression: the edge terms' row space ({dim} directions) and its "
                  f"complement, where T = T_n(s) with symbol sup {sym:.6g}")
    complement = math.inf
    if dim and upper > (sym + rounding) * (1 + COMPLEMENT_GAPS[0]):
        # ||E x_c|| for x_c orthogonal to the computed basis: the rounding of Y and of W.
        k = Wo.shape[1]
        edge_error = 2 * math.sqrt(V.shape[1]) * allowance + 10 * k * n * EPS * (
            1 + float(np.linalg.norm(Ea))) * (1 + float(np.linalg.norm(Y)))
        m = 1 if s.ndim == 1 else s.shape[1]
        cb, gap = complement_bound(Ts, s, m, sym + rounding, Wo, MV, allowance, edge_error,
                                   upper)
        complement = cb
        if cb < upper:
            upper = cb
            method = (f"complement bound: the edge terms' row space ({dim} directions) "
                      f"against the exact section T_n(s) on its complement (Schur check "
                      f"at sqrt(lambda) = symbol sup {sym:.6g} (1 + {gap:.1e}))")
    return SectionBound(upper, sym, edge, rounding, omega, int(U.shape[1]), method, 0.0,
                        complement)


def _compressed_bound(T, Ts, c_up: float, rowspace: np.ndarray, allowance: float):
    """``||T||`` on ``V`` (an orthonormal basis of the row space of ``E``) and its
    complement, where ``T x = T_n(s) x`` and ``||T_n(s)|| <= c = c_up``.

    For ``x = V alpha + x_c``: ``||T x||^2 = alpha' G alpha + 2 <C alpha, x_c> +
    ||T_n(s) x_c||^2`` with ``G = (T V)' T V``, ``C = (I - V V') T_n(s)' T V = Q_C R_C``;
    the worst ``x_c`` lies in ``range(Q_C)``, so ``||T||^2 <= lambda_max [[G, R_C'], [R_C,
    c^2 I]]`` (a ``2k x 2k`` matrix; with scalars ``a = ||T V||``, ``b = ||C||`` it is at
    most the ``2 x 2`` ``[[a^2, b], [b, c^2]]``). Returns the bound, ``k``, the basis and ``T V``.
    """
    n = T.shape[0]
    if rowspace.shape[1] == 0:
        return c_up, 0, rowspace, rowspace
    V = _orth(rowspace)
    k = V.shape[1]
    MV = np.asarray(T.matvec(V), float)
    Z = Ts.rmatvec(MV)                                 # T_n(s)^T (T V)
    Z -= V @ (V.T @ Z)
    # ||T x||^2 <= [alpha; x_c]^T [[G, C^T], [C, c^2 I]] [alpha; x_c] with G = (TV)^T TV,
    # C = Z; the worst x_c lies in range(C) = range(Q_z): the 2k x 2k matrix with R_z.
    G = MV.T @ MV
    Rz = np.linalg.qr(Z, mode="r")
    H = np.block([[G, Rz.T], [Rz, (c_up * c_up) * np.eye(Rz.shape[0])]])
    lam = float(np.linalg.eigvalsh(0.5 * (H + H.T))[-1])
    # Rounding: matvecs within sqrt(k) allowance, the small products and eigenvalues
    # within a few n eps of their norms (generous factor 100).
    a = float(np.sqrt(max(np.linalg.eigvalsh(G)[-1], 0.0)))
    da = math.sqrt(k) * allowance
    db = 2 * math.sqrt(k) * allowance * (c_up + 1)
    lam += 2 * a * da + da * da + 2 * db + 100 * (n + k) * EPS * (a * a + c_up * c_up
                                                                   + float(np.abs(Rz).max()))
    # V is orthonormal to rounding: ||V^T V - I|| <~ 10 k n eps (Householder QR).
    return math.sqrt(lam) * (1 + 10 * k * n * EPS) * (1 + 4 * EPS), k, V, MV


def _orth(X: np.ndarray) -> np.ndarray:
    """Orthonormal basis of the span of the columns of ``X`` (all of it: the row space of
    ``E`` must be contained, so no direction is dropped unless it is exactly zero)."""
    X = X[:, np.any(X != 0, axis=0)]
    Qx, _ = np.linalg.qr(X)
    return Qx


def _check_decomposition(T, Ts, V, Y, lead, allowance, seed) -> None:
    """A probe ``x`` (zero on the first ``lead`` samples): ``E x`` must lie in span ``V``."""
    n = T.shape[0]
    x = np.random.default_rng(seed).standard_normal(n)
    x[:lead] = 0.0
    x /= np.linalg.norm(x)
    Ex = np.asarray(T.matvec(x), float) - Ts.matvec(x)
    r = Ex - V @ (Y.T @ x) if V.shape[1] else Ex
    res = float(np.linalg.norm(r))
    if not res <= allowance:
        raise NumericalError(
            f"the edge decomposition T = T_n(s) + E does not hold for this operator: a probe "
            f"leaves a residual {res:.3e} outside the edge range (allowance {allowance:.3e})")


class TimeWeighted(LinearOperator):
    r"""``D T D^-1`` of a structured map ``T``, ``D = diag(beta^(j - n + 1))``: the time
    weighting of the no-reset certificate (``docs/theory/no-reset.md``), with the structure
    :func:`section_bound` needs.

    Entry ``(i, j)`` of ``D T D^-1`` is ``beta^(i - j) T_ij``, so with ``T = T_n(s) + E``

    .. math::

        D T D^{-1} = T_n(s_\beta) + D E D^{-1}, \qquad (s_\beta)_k = \beta^k s_k ,

    and ``D E D^-1`` keeps the low-rank form of ``E`` with the factors scaled: its first
    ``lead`` columns are computed, on the others its range is ``span(D V)``. The rounding
    scale is ``beta^(n-1)`` times ``T``'s: a computed ``T y`` at ``y = D^-1 x`` is within
    the allowance of ``||y|| <= beta^(n-1) ||x||``, and ``D`` does not amplify. A zero-phase
    ``T = F^T (F (I - L P G))`` keeps its factor bound: ``D F^T D^-1`` has the taps
    ``beta^-k f_k``.

    Parameters
    ----------
    T : operator
        A single-channel structured map (``symbol_taps``, ``edge_range``, ``tap_scale``,
        ``lead``, ``taps``, matvec and rmatvec), e.g. a
        :class:`~liftedilc.laws._qmap.QFilteredMap`.
    beta : float
        The time weight, finite, ``>= 1`` (``1``: ``T`` itself).

    Raises
    ------
    ValueError
        A multi-channel ``T``, or ``beta`` not a finite number ``>= 1``.

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc import lift
    >>> from liftedilc.laws.q_filtered import QFilteredLaw
    >>> from liftedilc.certification.sections import TimeWeighted, section_bound
    >>> law = QFilteredLaw([0.2, 0.5], lead=1, N=200, Q=ct.tf([0.5], [1, -0.5], 1.0),
    ...                    zero_phase=True)
    >>> T = law.trial_maps(lift(ct.tf([0.5], [1, -0.5], 1.0), 201)).input
    >>> TD = TimeWeighted(T, 1.01)
    >>> bool(np.linalg.norm(TD.to_dense(), 2) <= section_bound(TD).upper)
    True
    """

    kind = "time_weighted_map"
    blocks = (1, 1)
    is_toeplitz = False
    is_lower_triangular = False
    realization = None

    def __init__(self, T, beta: float):
        if tuple(getattr(T, "blocks", (1, 1))) != (1, 1):
            raise ValueError("TimeWeighted is single-channel (D weights time samples)")
        n = int(T.shape[0])
        super().__init__(dtype=np.dtype(float), shape=(n, n))
        self.base, self.beta = T, float(beta)
        if not (math.isfinite(self.beta) and self.beta >= 1.0):
            raise ValueError(f"beta must be a finite number >= 1, got {beta!r}")
        self.Dv = np.power(self.beta, np.arange(n, dtype=float) - (n - 1))
        self.lead, self.taps = int(T.lead), T.taps
        self.zero_phase = bool(getattr(T, "zero_phase", False))
        self._growth = self.beta ** (n - 1)

    @property
    def N(self) -> int:
        return int(self.shape[0])

    def _scale(self, x, d):
        x = np.asarray(x, float)
        return (d if x.ndim == 1 else d[:, None]) * x

    def matvec(self, x) -> np.ndarray:
        return self._scale(self.base.matvec(self._scale(x, 1.0 / self.Dv)), self.Dv)

    def rmatvec(self, x) -> np.ndarray:
        return self._scale(self.base.rmatvec(self._scale(x, self.Dv)), 1.0 / self.Dv)

    def _matvec(self, x):
        return self.matvec(np.ravel(x))

    def _rmatvec(self, x):
        return self.rmatvec(np.ravel(x))

    def _matmat(self, X):
        return self.matvec(X)

    def _rmatmat(self, X):
        return self.rmatvec(X)

    def to_dense(self) -> np.ndarray:
        return self.matvec(np.eye(self.N))

    def record_data(self) -> None:
        return None

    def symbol_taps(self) -> np.ndarray:
        n = self.N
        return np.asarray(self.base.symbol_taps(), float) * np.power(
            self.beta, np.arange(-(n - 1), n, dtype=float))

    def edge_range(self) -> np.ndarray:
        V = np.asarray(self.base.edge_range(), float)
        return _orth(self.Dv[:, None] * V) if V.shape[1] else V

    def tap_scale(self) -> float:
        return float(self.base.tap_scale()) * self._growth

    def symbol_error(self) -> float:
        err = getattr(self.base, "symbol_error", None)
        return float(err()) * self._growth if callable(err) else 0.0

    @property
    def F(self):
        """The forward filter's column weighted as in ``D F^T D^-1`` (taps ``beta^-k f_k``)."""
        from types import SimpleNamespace

        f = np.asarray(self.base.F.column, float)
        return SimpleNamespace(column=f * np.power(self.beta, -np.arange(f.size, dtype=float)))

    def causal_part(self) -> TimeWeighted:
        return TimeWeighted(self.base.causal_part(), self.beta)


__all__ = ["SECTION_ROUNDING_FACTOR", "SECTION_GRID_RTOL",
           "SECTION_FINE_TAPS", "SECTION_LONG_GRID_RTOL", "SECTION_REFINE_BUDGET",
           "SECTION_STARVED_RTOL", "FACTOR_DECIDED_MAX_N", "SectionBound",
           "TimeWeighted",
           "has_sections", "section_bound"]
