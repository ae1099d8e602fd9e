r"""The Q-filtered input map ``T_u = Q (I - L P G)`` with its structure, any channel count.

The one implementation (``docs/theory/structured-maps.md``); the single-channel
:class:`~liftedilc.laws._qmap.QFilteredMap` is its ``1 x 1`` case (it keeps only the
single-channel record format). ``m`` inputs, ``p`` outputs, vectors time-major (entry
``t m + c``). ``G`` is the block
causal Toeplitz section of the plant (``p x m`` blocks ``g_k``), ``L`` the ``n x n`` block
section of the two-sided FIR with ``m x p`` taps ``taps[j] = l_{j - lead}``, ``P`` zeroes
the first ``lead`` output samples, ``Q = F`` or ``Q = F^T F`` with ``F`` the block causal
section of an ``m x m`` filter. The operator algebra of the scalar page carries over word
for word (projections and Laurent operators do not care about block sizes):

.. math::

    T_u = T_n(s) + E, \qquad s = q\,(I_m - l g), \quad q = f \text{ or } q_k =
    \sum_{u \ge 0} f_u^T f_{u+k}\ (q_{-k} = q_k^T),

with ``E`` on the block columns ``j >= lead`` in the span of the trial-end rows
``(A^{n-1-t} B)^T`` of the filter's realization (zero phase) and of ``Q`` applied to the
``lead p`` columns of ``L`` that reach past the window; its first ``lead`` block columns
carry the terms of the trial start. :func:`liftedilc.certification.sections.section_bound`
turns this into a rigorous bound.
"""

from __future__ import annotations

import numpy as np
import scipy.fft
import scipy.linalg as sla
import scipy.signal as sig
from scipy.sparse.linalg import LinearOperator

from liftedilc.errors import NumericalError
from liftedilc.operators.block import CausalBlockToeplitz
from liftedilc.operators.blockstatespace import BlockRealization
from liftedilc.operators.sections import ForwardBackward
from liftedilc.operators.statespace import block_markov_parameters

#: The plant's taps are extended beyond the window (by its realization, up to this many
#: times the window) for the symbol of the decomposition ``T_u = T_n(s) + E`` when its l1
#: tail at the window's end exceeds ``SYMBOL_EXTENSION_RTOL`` of its l1 norm: a choice that
#: lowers the truncation ripple of ``sup |s|`` (1 keeps the window's taps).
SYMBOL_EXTENSION_FACTOR = 2

#: See ``SYMBOL_EXTENSION_FACTOR``.
SYMBOL_EXTENSION_RTOL = 1e-13

#: Scalar bands up to this many taps are summed directly (``np.convolve``: exact order of
#: summation, faster than an FFT for short filters); longer ones by FFT.
DIRECT_BAND_TAPS = 64

#: Scalar bands with fewer taps than this (and than the window) are summed by one loop
#: over the taps, vectorized over the columns: the sums of ``np.convolve`` in its order
#: (the last tap first; bit for bit where its dot product runs sequentially, below
#: OpenBLAS's 16-term kernel), without a Python call per column.
LOOP_BAND_TAPS = 16

#: Output entries per block of that loop (a block, ``8 x`` this many bytes, stays in cache
#: while every tap adds into it: 0.82 ms against 2.1 ms per column at ``n = 503``).
BAND_BLOCK_ENTRIES = 32768


def block_band(taps: np.ndarray, lead: int, X: np.ndarray) -> np.ndarray:
    """``Y_t = sum_j taps[j] X_{t + lead - j}`` over ``n`` samples (zero outside).

    ``taps``: ``(K, a, b)``; ``X``: ``(n, b)`` or ``(n, b, r)``; returns ``(n, a[, r])``.
    """
    n = X.shape[0]
    Xr = X.reshape(n, X.shape[1], -1)
    K = taps.shape[0]
    if taps.shape[1:] == (1, 1):
        # One channel: a scalar convolution per column (direct for short filters).
        c, x = taps[:, 0, 0], Xr[:, 0, :]
        if K > DIRECT_BAND_TAPS:
            full = sig.fftconvolve(c[:, None], x, axes=0)
        elif K < min(LOOP_BAND_TAPS, n):
            full = _band_loop(c, x)
        else:
            full = np.apply_along_axis(lambda col: np.convolve(c, col), 0, x)
        full = full[:, None, :]
    else:
        Lf = scipy.fft.next_fast_len(n + K - 1, real=True)
        full = scipy.fft.irfft(scipy.fft.rfft(taps, Lf, axis=0)
                               @ scipy.fft.rfft(Xr, Lf, axis=0), Lf, axis=0)[:n + K - 1]
    if lead < 0:
        full = np.concatenate([np.zeros((-lead,) + full.shape[1:]), full])
        lead = 0
    out = full[lead:lead + n]
    if out.shape[0] < n:
        out = np.concatenate([out, np.zeros((n - out.shape[0],) + out.shape[1:])])
    return out.reshape((n, taps.shape[1]) + X.shape[2:])


def _band_loop(c: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The full convolution of ``c`` (``K`` taps) with every column of ``x`` (``(n, r)``):
    ``full[i] = sum_j c[j] x[i - j]``, each sum from ``j = K - 1`` down (``np.convolve``'s
    order: the same ``K``-term sums, so the same rounding bound). By blocks of
    ``BAND_BLOCK_ENTRIES`` output entries: a block stays in cache over the ``K`` taps."""
    K, n = c.shape[0], x.shape[0]
    full = np.zeros((n + K - 1,) + x.shape[1:])
    rows = max(8, BAND_BLOCK_ENTRIES // max(1, x[0].size))
    term = np.empty((rows,) + x.shape[1:])            # one buffer for every product
    for i0 in range(0, n + K - 1, rows):
        i1 = min(i0 + rows, n + K - 1)
        for j in range(K - 1, -1, -1):
            lo, hi = max(i0, j), min(i1, j + n)
            if lo < hi:
                t = term[:hi - lo]
                np.multiply(c[j], x[lo - j:hi - j], out=t)
                full[lo:hi] += t
    return full


def block_band_t(taps: np.ndarray, lead: int, Z: np.ndarray) -> np.ndarray:
    """The transpose of :func:`block_band`: the reversed, transposed taps."""
    return block_band(np.ascontiguousarray(np.swapaxes(taps[::-1], 1, 2)),
                      taps.shape[0] - 1 - lead, Z)


def block_from_record(rec, data) -> BlockQFilteredMap:
    """The :class:`BlockQFilteredMap` of an ``operator`` section (``markov`` fields)."""
    def causal(prefix):
        H = np.asarray(data[prefix + "markov"], float)
        real = None
        if prefix + "A" in data:
            p, m = H.shape[1:]
            B = np.asarray(data[prefix + "B"], float).reshape(-1, m)
            k = B.shape[0]
            real = BlockRealization(np.asarray(data[prefix + "A"], float).reshape(k, k), B,
                                    np.asarray(data[prefix + "C"], float).reshape(p, k),
                                    np.asarray(data[prefix + "D"], float).reshape(p, m))
        # The operator hash (checked on verification) binds these to what was certified.
        return CausalBlockToeplitz(H, realization=real, _trusted=True)

    G, F = causal(""), causal("filter_")
    n = int(rec["N"])
    if G.N != n or F.N != n:
        raise ValueError(f"the plant and filter must have N = {n} samples, got {G.N}, {F.N}")
    taps = np.asarray(data["taps"], float)
    if taps.ndim != 3:
        raise ValueError(f"data.taps must be (taps, m, p) blocks, got shape {taps.shape}")
    return BlockQFilteredMap(G, ForwardBackward(F) if data["zero_phase"] else F, taps,
                             data["lead"])


def _block_conv(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Full convolution of block sequences ``(Ka, i, j)`` and ``(Kb, j, k)``."""
    if a.shape[1:] == b.shape[1:] == (1, 1):
        return sig.fftconvolve(a[:, 0, 0], b[:, 0, 0])[:, None, None]
    Lf = scipy.fft.next_fast_len(a.shape[0] + b.shape[0] - 1, real=True)
    return scipy.fft.irfft(scipy.fft.rfft(a, Lf, axis=0) @ scipy.fft.rfft(b, Lf, axis=0), Lf,
                           axis=0)[:a.shape[0] + b.shape[0] - 1]


#: How the map applies its sections: their taps' convolution at every ``n`` (the rounding
#: that :meth:`BlockQFilteredMap.window_scale` and :meth:`BlockQFilteredMap.tap_scale`
#: bound). The operators' own ``"auto"`` runs a second-order-section recursion from
#: ``RECURSION_MIN_N`` samples, whose rounding grows as the poles approach the unit circle
#: and is not bounded by ``eps ||h||_1``: a slow plant at ``n = 4202`` rounded 4x (a 3 Hz
#: mode with ``zeta = 0.001``: 67x) above the allowance, against 1e-5 of it by convolution.
_SECTIONS = "convolution"


def _markov_of(op) -> np.ndarray:
    """``(n, p, m)`` Markov blocks of a causal operator (a single-channel one is ``1 x 1``)."""
    if hasattr(op, "markov"):
        return np.asarray(op.markov, float)
    return np.asarray(op.column, float)[:, None, None]


def _block_l1(H: np.ndarray) -> float:
    """``sum_k ||H_k||_F`` (``sum_k |h_k|`` for ``1 x 1`` blocks)."""
    if H.shape[1:] == (1, 1):
        return float(np.sum(np.abs(H)))
    return float(np.sum(np.sqrt(np.sum(H * H, axis=(1, 2)))))


def _left(M: np.ndarray, H: np.ndarray) -> np.ndarray:
    """``M H_k`` for every block (one product per block for ``1 x 1``: a stacked matmul
    of scalars costs more than the numbers)."""
    return M[0, 0] * H if M.shape == (1, 1) and H.shape[1:] == (1, 1) else M @ H


def _powers_reversed(A: np.ndarray, B: np.ndarray, n: int) -> np.ndarray:
    """Rows ``t m + c``, ``t = 0..n-1``: ``(A^{n-1-t} B)^T`` (``n m x order``), by blocks of
    powers (one matrix product per 256 samples, not one per sample)."""
    order, m = B.shape
    out = np.empty((n * m, order))
    blk = min(256, n)
    X = np.empty((order, blk, m))
    x = B.copy()
    for k in range(blk):
        X[:, k, :] = x
        x = A @ x
    X = X.reshape(order, blk * m)
    Am = np.linalg.matrix_power(A, blk)
    pos = 0
    while pos < n:
        take = min(blk, n - pos)
        out[pos * m:(pos + take) * m] = X[:, :take * m].T
        X = Am @ X
        pos += take
    return out.reshape(n, m, order)[::-1].reshape(n * m, order).copy()


class BlockQFilteredMap(LinearOperator):
    """``T_u = Q (I - L P G)`` of :class:`~liftedilc.laws.q_filtered.QFilteredLaw` for any
    channel count (module docs), with :meth:`symbol_taps` and :meth:`edge_range`.

    ``G`` a (block) causal Toeplitz section of the plant, ``Q`` the (block) causal filter
    ``F`` or its :class:`~liftedilc.operators.sections.ForwardBackward` ``F^T F``, ``taps``
    the ``(K, m, p)`` learning taps (``(K,)`` for one channel). The single-channel map
    :class:`~liftedilc.laws._qmap.QFilteredMap` is this class with ``1 x 1`` blocks.

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc import lift
    >>> from liftedilc.laws.q_filtered import QFilteredLaw
    >>> P = ct.ss([[0.5, 0.1], [0.0, 0.3]], np.eye(2), np.eye(2), 0, 1.0)
    >>> F = ct.ss(0.5 * np.eye(2), np.eye(2), 0.5 * np.eye(2), 0.5 * np.eye(2), 1.0)
    >>> law = QFilteredLaw(0.3 * np.eye(2)[None], 0, 20, Q=F, zero_phase=True)
    >>> T = law.trial_maps(lift(P, 20)).input
    >>> T.kind, T.shape
    ('q_filtered_map', (40, 40))
    """

    kind = "q_filtered_map"
    is_toeplitz = False
    is_lower_triangular = False
    realization = None

    def __init__(self, G, Q, taps: np.ndarray, lead: int):
        self.G, self.Q, self.lead = G, Q, int(lead)
        self.taps = np.asarray(taps, float)
        # The computation sees (K, m, p) blocks whatever the channel count.
        self._taps = self.taps[:, None, None] if self.taps.ndim == 1 else self.taps
        self.m, self.p = int(self._taps.shape[1]), int(self._taps.shape[2])
        self.n = int(G.N)
        super().__init__(dtype=np.dtype(float), shape=(self.n * self.m, self.n * self.m))
        self.blocks = (self.m, self.m)
        self.zero_phase = isinstance(Q, ForwardBackward)
        self.F = Q.forward if self.zero_phase else Q
        self.lead_entries = self.lead * self.m

    @property
    def N(self) -> int:
        return self.n

    # -- matvecs: the law's own computation, column by column ---------------------------
    def _apply(self, x: np.ndarray) -> np.ndarray:
        y = np.array(self.G.matvec(x, method=_SECTIONS), dtype=float)
        y[:self.lead * self.p] = 0.0
        Y = y.reshape((self.n, self.p) + x.shape[1:])
        z = x - block_band(self._taps, self.lead, Y).reshape(x.shape)
        return np.asarray(self.Q.matvec(z, method=_SECTIONS), float)

    def _apply_t(self, z: np.ndarray) -> np.ndarray:
        a = np.asarray(self.Q.rmatvec(z, method=_SECTIONS), dtype=float)
        A = a.reshape((self.n, self.m) + z.shape[1:])
        b = block_band_t(self._taps, self.lead, A).reshape((self.n * self.p,) + z.shape[1:])
        b[:self.lead * self.p] = 0.0
        return a - np.asarray(self.G.rmatvec(b, method=_SECTIONS), dtype=float)

    def _matvec(self, x):
        return self._apply(np.asarray(x, float).reshape(-1))

    def _rmatvec(self, x):
        return self._apply_t(np.asarray(x, float).reshape(-1))

    def _matmat(self, X):
        return self._apply(np.asarray(X, float))

    def _rmatmat(self, X):
        return self._apply_t(np.asarray(X, float))

    def matvec(self, x) -> np.ndarray:
        return self._apply(np.asarray(x, dtype=float))

    def rmatvec(self, x) -> np.ndarray:
        return self._apply_t(np.asarray(x, dtype=float))

    def to_dense(self) -> np.ndarray:
        """The ``n m x n m`` matrix: :meth:`matvec` of the identity, bit for bit (a
        certificate's dense bound is recomputed on verification to the last digits of
        ``upper - s_1``: another route to the same matrix, even an exact plant factor,
        moves them)."""
        return self._apply(np.eye(self.shape[0]))

    def to_dense_sections(self) -> np.ndarray:
        """The ``n m x n m`` matrix with the plant's section formed from its column
        (``G.to_dense()``: the taps exactly, where :meth:`to_dense`'s FFT matvec of the
        identity leaves ``~eps ||g||`` in every entry), then the learning band and ``Q`` as
        :meth:`matvec` applies them. The dense bound of new certificates (the ``"window"``
        route of ``certification._operator``): ~1.5 ms less than :meth:`to_dense` at ``n =
        203``, and within the same allowance of the exact map (its plant stage rounds not
        at all)."""
        y = np.array(self.G.to_dense(), dtype=float)
        y[:self.lead * self.p] = 0.0
        cols = y.shape[1]
        Y = y.reshape(self.n, self.p, cols)
        z = np.eye(cols) - block_band(self._taps, self.lead, Y).reshape(cols, cols)
        return np.asarray(self.Q.matvec(z, method=_SECTIONS), float)

    def record_data(self) -> dict:
        """What regenerates the map bit for bit (read by
        :func:`~liftedilc.laws._qmap.q_filtered_from_record`): the learning taps and lead,
        ``zero_phase``, the Markov parameters and realizations of the plant and of the
        forward filter (``O(n m p)`` numbers, not the dense matrix)."""
        data = {"taps": self.taps, "lead": int(self.lead), "zero_phase": bool(self.zero_phase)}
        for prefix, op in (("", self.G), ("filter_", self.F)):
            for key, val in op.record_data().items():
                data[prefix + key] = np.asarray(val, float)
        return data

    # -- the structure -------------------------------------------------------------------
    def causal_part(self) -> BlockQFilteredMap:
        """``F (I - L P G)``: the map with the forward filter only (zero phase: ``T = F^T``
        times it)."""
        return type(self)(self.G, self.F, self.taps, self.lead)

    def _forward_realization(self):
        """``(A, B, C, D)`` of the forward filter as ``k x k``, ``k x m``, ``m x k``,
        ``m x m`` arrays; refused when missing or unstable."""
        real = getattr(self.F, "realization", None)
        if real is None:
            raise NumericalError("the zero-phase Q-filter has no realization: no structured "
                                 "bound (its trial-end term is not of low rank)")
        A = np.asarray(real.A, float)
        if A.size and np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
            raise NumericalError("the Q-filter is not stable: no structured bound")
        k, m = A.shape[0], self.m
        return (A, np.asarray(real.B, float).reshape(k, m),
                np.asarray(real.C, float).reshape(m, k), np.asarray(real.D, float).reshape(m, m))

    def _filter_taps(self, count: int) -> np.ndarray:
        """``q_0 .. q_{count-1}`` (``m x m``): ``f`` on the window, or for zero phase the
        autocorrelation ``q_k = sum_u f_u^T f_{u+k}`` of the full (IIR) impulse response in
        closed form, ``q_k = D^T f_k + B^T W_o A^k B`` (``k >= 1``), ``q_0 = D^T D +
        B^T W_o B`` with the observability Gramian ``W_o``. Computed once per ``count``
        (the map is immutable): the returned array is shared, not to be written."""
        cache = self.__dict__.setdefault("_filter_taps_cache", {})
        if count not in cache:
            cache[count] = self._filter_taps_fresh(count)
            cache[count].flags.writeable = False
        return cache[count]

    def _filter_taps_fresh(self, count: int) -> np.ndarray:
        """:meth:`_filter_taps` computed anew."""
        if not self.zero_phase:
            out = np.zeros((count, self.m, self.m))
            H = _markov_of(self.F)[:count]
            out[:H.shape[0]] = H
            return out
        A, B, C, D = self._forward_realization()
        Wo = sla.solve_discrete_lyapunov(A.T, C.T @ C)
        f = block_markov_parameters(A, B, C, D, count)
        h = block_markov_parameters(A, B, B.T @ Wo, np.zeros((self.m, self.m)),
                                    count + 1)[1:]                   # B^T W_o A^k B
        q = _left(D.T, f) + h
        q[0] = D.T @ D + B.T @ Wo @ B
        return q

    def plant_taps(self) -> np.ndarray:
        """The plant's Laurent taps ``g_0 .. g_{M-1}``: the window's ``n`` exactly, then a
        choice (``T_u`` sees ``n`` taps only; every extension gives a valid decomposition
        ``T_u = T_n(s) + E`` with the same edge ranges): the realization's impulse response
        up to ``M = SYMBOL_EXTENSION_FACTOR n`` for a zero-phase ``Q`` when the plant
        still rings at ``n`` (its tail there above ``SYMBOL_EXTENSION_RTOL`` of its l1
        norm) and the realization describes the window's column; else ``M = n``. The
        extension lowers the truncation ripple of ``sup |s|``
        (``docs/theory/structured-maps.md``)."""
        cached = getattr(self, "_plant_taps_cache", None)
        if cached is None:
            cached = self._plant_taps_cache = self._extended_plant()
        return cached

    def _extended_plant(self) -> np.ndarray:
        g = _markov_of(self.G)
        real = getattr(self.G, "realization", None)
        # Zero phase only: q = |f|^2 damps a resonance twice, so the longer taps lower
        # the ripple at the peak; with a causal q = f the taller truncated resonance
        # (|f| once) can raise sup |s| instead (measured at N = 1000: 0.977 against 0.9685).
        if real is None or SYMBOL_EXTENSION_FACTOR <= 1 or not self.zero_phase:
            return g
        n, p, m = g.shape
        A = np.atleast_2d(np.asarray(real.A, float))
        k = A.shape[0]
        if k == 0 or not np.all(np.isfinite(A)) or np.max(np.abs(np.linalg.eigvals(A))) >= 1:
            return g
        H = block_markov_parameters(A, np.asarray(real.B, float).reshape(k, m),
                                    np.asarray(real.C, float).reshape(p, k),
                                    np.asarray(real.D, float).reshape(p, m),
                                    SYMBOL_EXTENSION_FACTOR * n)
        scale = float(np.max(np.abs(g))) if g.size else 0.0
        if not (np.all(np.isfinite(H)) and scale > 0
                and np.max(np.abs(H[:n] - g)) <= 1e-9 * scale
                and _block_l1(H[n:]) > SYMBOL_EXTENSION_RTOL * _block_l1(g)):
            return g
        H[:n] = g
        return H

    def _symbol_full(self) -> tuple[np.ndarray, int]:
        """All blocks of ``sigma = q (I - l g)`` (``g`` from :meth:`plant_taps`) and the
        index of ``k = 0``."""
        cached = getattr(self, "_symbol_cache", None)
        if cached is not None:
            return cached
        lead, m = self.lead, self.m
        g = self.plant_taps()                                # (M, p, m)
        one_lg = -_block_conv(self._taps, g)                 # offsets -lead ..
        one_lg[lead] += np.eye(m)
        J = self._q_count()
        qc = self._filter_taps(J)
        if self.zero_phase:
            q = np.concatenate([np.swapaxes(qc[:0:-1], 1, 2), qc])
            q_lead = J - 1
        else:
            q, q_lead = qc, 0
        self._symbol_cache = (_block_conv(q, one_lg), q_lead + lead)
        return self._symbol_cache

    def _q_count(self) -> int:
        """Taps of ``q`` that reach the offsets ``|k| < n`` of ``q (I - l g)``."""
        return self.n + self.plant_taps().shape[0] + self._taps.shape[0]

    def symbol_laurent(self) -> tuple[np.ndarray, int] | None:
        """The whole symbol ``sigma`` whose section is ``T_n(s)`` (blocks ``(L, m, m)``)
        and the index of ``k = 0`` (``||T_n(s)|| <= sup |sigma|``), when the plant's taps
        are extended (:meth:`plant_taps`); ``None`` otherwise (then the taps ``|k| < n``
        are the better symbol: the whole product of window-length factors can peak
        higher)."""
        if self.plant_taps().shape[0] <= self.n:
            return None
        s, k0 = self._symbol_full()
        return s.copy(), k0

    def symbol_taps(self) -> np.ndarray:
        """Blocks ``s_k``, ``k = -(n-1) .. n-1`` (index ``k + n - 1``), of ``q (I - l g)``."""
        n, m = self.n, self.m
        s, k0 = self._symbol_full()
        idx = np.arange(-(n - 1), n) + k0
        out = np.zeros((2 * n - 1, m, m))
        ok = (idx >= 0) & (idx < s.shape[0])
        out[ok] = s[idx[ok]]
        return out

    def tap_scale(self) -> float:
        """``||q||_1 (1 + ||l||_1 ||g||_1)`` with Frobenius block norms: bounds every
        intermediate operator norm (for the rounding allowances). Computed once."""
        cached = getattr(self, "_tap_scale_cache", None)
        if cached is None:
            cached = self._tap_scale_cache = self._tap_scale_of(
                self._filter_taps(self._q_count()))
        return cached

    def window_scale(self) -> float:
        """``c ||f_n||_1^k (1 + ||l||_1 ||g_n||_1)`` with the window's own taps (``n`` of the
        plant and of the forward filter ``F``; ``k = c = 2`` for zero phase, else ``k = c =
        1``; Frobenius block norms): the scale of the matvec's rounding on the window, as
        :meth:`tap_scale` is for the whole symbol.

        :meth:`matvec` forms ``G x``, ``L P G x``, ``z = x - L P G x``, ``F z`` and ``F^T F
        z`` from sections ``T_n(h)`` of exactly these taps, with ``||T_n(h)||_2 <=
        sum_{k<n} ||h_k||`` (Young). Each stage rounds relative to its taps' norm times its
        input, and the later stages carry that on with their norms: the ``G`` stage gives
        ``||l|| ||g|| ||f||^k``, the band ``||l|| ||g|| ||f||^k``, the subtraction ``(1 +
        ||l|| ||g||) ||f||^k``, each ``F`` stage ``||f||^k (1 + ||l|| ||g||)`` (two for zero
        phase: ``c``), all per unit ``||x||`` and inside this product (:meth:`rmatvec`: the
        same stages transposed, the same norms). ``O(n)`` from the taps the map holds: no
        filter recursion, Gramian or plant extension (what makes :meth:`tap_scale` cost
        more than the dense bound it serves at ``n = 200``). Computed once."""
        cached = getattr(self, "_window_scale_cache", None)
        if cached is None:
            f = _block_l1(_markov_of(self.F)[:self.n])
            g = _block_l1(_markov_of(self.G)[:self.n])
            k = 2 if self.zero_phase else 1
            cached = self._window_scale_cache = float(
                k * f ** k * (1 + _block_l1(self._taps) * g))
        return cached

    def _tap_scale_of(self, q: np.ndarray) -> float:
        """:meth:`tap_scale` from the filter's taps ``q``."""
        return _block_l1(q) * (2 if self.zero_phase else 1) * (
            1 + _block_l1(self._taps) * _block_l1(self.plant_taps()))

    def symbol_error(self) -> float:
        """An l1 estimate of the rounding in :meth:`symbol_taps`: twice the (Frobenius)
        discrepancy of the closed-form ``q`` to its recomputation by another path (FFT
        autocorrelation of the impulse response, long enough for the tail to vanish in
        float64), times the gain of the rest of the product. Zero for a causal ``Q`` (its
        taps are stored). Computed once."""
        cached = getattr(self, "_symbol_error_cache", None)
        if cached is None:
            cached = self._symbol_error_cache = self._symbol_error_fresh()
        return cached

    def _symbol_error_fresh(self) -> float:
        """:meth:`symbol_error` computed anew (but for the cached filter taps)."""
        if not self.zero_phase:
            return 0.0
        J = self._q_count()
        q = self._filter_taps(J)
        A, B, C, D = self._forward_realization()
        rho = max(float(np.max(np.abs(np.linalg.eigvals(A)))), 1e-3) if A.size else 0.0
        # Taps until rho^k < 1e-20 (float64 cannot see the rest next to the peak).
        Lc = int(min(max(J, 46.0 / max(-np.log10(max(rho, 1e-300)), 1e-12)), 8 * J))
        f = block_markov_parameters(A, B, C, D, Lc)
        ft = np.ascontiguousarray(np.swapaxes(f[::-1], 1, 2))
        ac = _block_conv(ft, f)[Lc - 1:Lc - 1 + J]
        return 2.0 * 2.0 * _block_l1(q - ac) * (
            1 + _block_l1(self._taps) * _block_l1(self.plant_taps()))

    def edge_range(self) -> np.ndarray:
        """An orthonormal basis (``n m x k``) of a space that contains the range of ``E``
        restricted to the block columns ``j >= lead`` (module docs): the zero-phase
        trial-end term ``R F^T P_+`` (rows ``(A^{n-1-t} B)^T``) and ``Q`` applied to the
        ``lead p`` columns of ``L`` that reach past the window."""
        n, m, p, lead, taps = self.n, self.m, self.p, self.lead, self._taps
        cols = []
        if self.zero_phase:
            A, B, _, _ = self._forward_realization()
            cols.append(_powers_reversed(A, B, n))
        if lead:
            ell = np.zeros((n, m, lead * p))
            for i, tau in enumerate(range(n, n + lead)):
                t = np.arange(max(0, tau - lead), n)
                j = t - tau + lead
                ok = j < taps.shape[0]
                for c in range(p):
                    ell[t[ok], :, i * p + c] = taps[j[ok], :, c]
            cols.append(np.asarray(self.Q.matvec(ell.reshape(n * m, lead * p),
                                                 method=_SECTIONS), float))
        if not cols:
            return np.zeros((n * m, 0))
        M = np.concatenate(cols, axis=1)
        M = M[:, np.any(M != 0, axis=0)]
        if M.shape[1] == 0:
            return M
        Qm, Rm = np.linalg.qr(M)
        # A direction is dropped only when it is negligible both against the largest and
        # against its own column: the first test alone depends on the scaling of the
        # filter's state (a rescaled realization lost a real direction; the probe then
        # refused the bound), extra directions only cost a little width.
        r = np.abs(np.diag(Rm))
        keep = (r > 1e-14 * np.max(r)) | (r > 1e-14 * np.linalg.norm(M, axis=0))
        return Qm[:, keep]


__all__ = ["BAND_BLOCK_ENTRIES", "DIRECT_BAND_TAPS", "LOOP_BAND_TAPS",
           "SYMBOL_EXTENSION_FACTOR", "SYMBOL_EXTENSION_RTOL", "BlockQFilteredMap", "block_band",
           "block_band_t", "block_from_record"]
