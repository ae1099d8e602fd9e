r"""The input-space trial map of the Q-filtered law as an operator that knows its structure.

``T_u = Q (I - L P G)`` on the ``n = N + lead`` samples of the input window (window
coordinates: ``G`` the plant lifted over ``n`` samples, ``P`` zeroes the first ``lead``
samples of its output -- they lie before the error window --, ``L`` the ``n x n`` section of
the two-sided FIR ``l``, ``Q = F`` causal or ``Q = F^T F`` zero phase). Each factor is the
section ``R A R`` of a Laurent operator ``A`` (``R``: the window), and

.. math::

    T_u = T_n(s) + E, \qquad s = q (1 - l g), \quad q = f \text{ or } |f|^2,

where ``g`` and (for causal ``Q``) ``f`` are the ``n``-tap impulse responses on the window
and, for zero phase, ``f`` is the filter's full (IIR) impulse response. The edge term ``E``
(``docs/theory/structured-maps.md``) is, on the columns ``j >= lead``, in the span of at
most ``order(F) + lead`` vectors localized at the trial end (:meth:`QFilteredMap.edge_range`),
and its first ``lead`` columns carry the terms of the trial start. :class:`QFilteredMap`
gives the symbol taps and that range; :mod:`liftedilc.certification.sections` turns them
into a rigorous upper bound without a dense SVD.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.signal as sig
from scipy.sparse.linalg import LinearOperator

from liftedilc.errors import NumericalError
from liftedilc.operators.sections import ForwardBackward
from liftedilc.operators.statespace import Realization, markov_parameters
from liftedilc.operators.toeplitz import CausalToeplitz


def _band_apply(taps: np.ndarray, lead: int, x: np.ndarray) -> np.ndarray:
    """``L x`` for the ``n x n`` section with ``taps[j] = l_{j - lead}`` (row - column)."""
    n = x.shape[0]
    full = sig.fftconvolve(taps[:, None], x.reshape(n, -1), axes=0) if taps.size > 64 \
        else np.apply_along_axis(lambda c: np.convolve(taps, c), 0, x.reshape(n, -1))
    # Row m of the section is full[m + lead]; a negative lead (the transpose of a band
    # with fewer taps than its lead: a pure delay) reads before full[0], i.e. zeros.
    if lead < 0:
        full = np.concatenate([np.zeros((-lead, full.shape[1])), full])
        lead = 0
    out = full[lead:lead + n]
    if out.shape[0] < n:
        out = np.concatenate([out, np.zeros((n - out.shape[0], out.shape[1]))])
    return out.reshape(x.shape)


class QFilteredMap(LinearOperator):
    """``T_u = Q (I - L P G)`` of :class:`~liftedilc.laws.q_filtered.QFilteredLaw`.

    Single channel, ``Q`` a python-control filter (causal ``F`` or zero-phase ``F^T F``),
    ``G`` a causal Toeplitz operator over the input window. A scipy ``LinearOperator``
    (compositions and ``matmat`` work as before) that also implements the
    :class:`~liftedilc.operators.base.LiftedOperator` protocol, plus :meth:`symbol_taps`
    and :meth:`edge_range` (the structure the certificate uses).

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc import lift
    >>> from liftedilc.laws.q_filtered import QFilteredLaw
    >>> law = QFilteredLaw([0.2, 0.5], lead=1, N=20, Q=ct.tf([0.5], [1, -0.5], 1.0),
    ...                    zero_phase=True)
    >>> T = law.trial_maps(lift(ct.tf([0.5], [1, -0.5], 1.0), 21)).input
    >>> T.kind, T.shape
    ('q_filtered_map', (21, 21))
    """

    kind = "q_filtered_map"
    blocks = (1, 1)
    is_toeplitz = False
    is_lower_triangular = False
    realization = None

    def __init__(self, G, Q, taps: np.ndarray, lead: int):
        n = G.N
        super().__init__(dtype=np.dtype(float), shape=(n, n))
        self.G, self.Q, self.taps, self.lead = G, Q, np.asarray(taps, float), int(lead)
        self.zero_phase = isinstance(Q, ForwardBackward)
        self.F = Q.forward if self.zero_phase else Q

    @property
    def N(self) -> int:
        return int(self.shape[0])

    # -- matvecs: the law's own computation, column by column ---------------------------
    def _apply(self, x: np.ndarray) -> np.ndarray:
        y = np.array(self.G.matvec(x), dtype=float)
        y[:self.lead] = 0.0
        return np.asarray(self.Q.matvec(x - _band_apply(self.taps, self.lead, y)), float)

    def _apply_t(self, z: np.ndarray) -> np.ndarray:
        a = np.asarray(self.Q.rmatvec(z), dtype=float)
        # L^T: the flipped band (T_n(l)^T has taps l reversed, lead len - 1 - lead).
        b = _band_apply(self.taps[::-1], self.taps.size - 1 - self.lead, a)
        b[:self.lead] = 0.0
        return a - np.asarray(self.G.rmatvec(b), dtype=float)

    def _matvec(self, x):
        return self._apply(np.asarray(x, float).reshape(self.N))

    def _rmatvec(self, x):
        return self._apply_t(np.asarray(x, float).reshape(self.N))

    def _matmat(self, X):
        return self._apply(np.asarray(X, float))

    def _rmatmat(self, X):
        return self._apply_t(np.asarray(X, float))

    def matvec(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return self._apply(x)

    def rmatvec(self, x) -> np.ndarray:
        return self._apply_t(np.asarray(x, dtype=float))

    def to_dense(self) -> np.ndarray:
        return self._apply(np.eye(self.N))

    def record_data(self) -> dict:
        """What regenerates the map bit for bit (:func:`q_filtered_from_record`): the
        learning taps and lead, ``zero_phase``, the plant's and the forward filter's
        realizations, and their columns where these are not the realization's impulse
        response bit for bit (a measured impulse response, an input delay): at most
        ``O(n)`` numbers, not the dense ``n x n`` matrix."""
        data = {"taps": np.asarray(self.taps, float), "lead": int(self.lead),
                "zero_phase": bool(self.zero_phase)}
        for prefix, op in (("", self.G), ("filter_", self.F)):
            column = np.asarray(op.column, float)
            real = getattr(op, "realization", None)
            # A column that is its realization's impulse response bit for bit is not
            # stored (regenerated on reading): the record stays O(order^2) numbers.
            if real is None or not np.array_equal(_markov(real, column.size), column):
                data[prefix + "column"] = column
            if real is not None:
                for name in ("A", "B", "C"):
                    data[prefix + name] = np.asarray(getattr(real, name), float)
                data[prefix + "D"] = np.asarray([float(real.D)])
        return data

    # -- the structure -------------------------------------------------------------------
    def causal_part(self) -> QFilteredMap:
        """``F (I - L P G)``: the map with the forward filter only (zero phase: ``T = F^T``
        times it)."""
        return QFilteredMap(self.G, self.F, self.taps, self.lead)

    def _filter_taps(self, count: int) -> np.ndarray:
        """Taps ``q_0 .. q_{count-1}`` of ``q`` (causal: ``f`` on the window; zero phase:
        the autocorrelation ``q_k = sum_j f_j f_{j+k}`` of the full impulse response, in
        closed form ``q_k = D f_k + B' W_o A^k B`` with the observability Gramian
        ``W_o``)."""
        if not self.zero_phase:
            c = np.zeros(count)
            col = np.asarray(self.F.column, float)[:count]
            c[:col.size] = col
            return c
        A, B, C, D = self._forward_realization()
        Wo = sla.solve_discrete_lyapunov(A.T, np.outer(C, C))
        f = markov_parameters(A, B, C, D, count)
        h = markov_parameters(A, B, B @ Wo, 0.0, count + 1)[1:]    # B' W_o A^k B
        q = D * f + h
        q[0] = D * D + float(B @ Wo @ B)
        return q

    def symbol_error(self) -> float:
        """An l1 estimate of the rounding in :meth:`symbol_taps`: twice the discrepancy of
        the closed-form ``q`` to its recomputation by another path (FFT autocorrelation of
        the impulse response, long enough for the tail to vanish in float64), times the
        gain of the rest of the product. Zero for a causal ``Q`` (its taps are stored)."""
        if not self.zero_phase:
            return 0.0
        J = 2 * self.N + self.taps.size
        q = self._filter_taps(J)
        A, B, C, D = self._forward_realization()
        rho = max(float(np.max(np.abs(np.linalg.eigvals(A)))), 1e-3) if A.size else 0.0
        # Taps until rho^k < 1e-20 (float64 cannot see the rest next to the peak).
        L = int(min(max(J, 46.0 / max(-np.log10(max(rho, 1e-300)), 1e-12)), 8 * J))
        f = markov_parameters(A, B, C, D, L)
        ac = sig.fftconvolve(f, f[::-1])[L - 1:L - 1 + J]
        g1 = float(np.sum(np.abs(np.asarray(self.G.column, float))))
        return 2.0 * 2.0 * float(np.sum(np.abs(q - ac))) * (
            1 + float(np.sum(np.abs(self.taps))) * g1)

    def _forward_realization(self):
        real = getattr(self.F, "realization", None)
        if real is None:
            raise NumericalError("the zero-phase Q-filter has no realization: no structured "
                                 "bound (its trial-end term is not of low rank)")
        A = np.asarray(real.A, float)
        if A.size and np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
            raise NumericalError("the Q-filter is not stable: no structured bound")
        return A, np.asarray(real.B, float).ravel(), np.asarray(real.C, float).ravel(), \
            float(np.asarray(real.D).ravel()[0])

    def symbol_taps(self) -> np.ndarray:
        """Taps ``s_k``, ``k = -(n-1) .. n-1`` (index ``k + n - 1``), of ``s = q (1 - l g)``."""
        n, lead, taps = self.N, self.lead, self.taps
        g = np.asarray(self.G.column, float)
        one_lg = -sig.fftconvolve(taps, g)                 # offsets -lead .. n - 1 + len - 1
        one_lg[lead] += 1.0
        J = 2 * n + taps.size
        qc = self._filter_taps(J)
        if self.zero_phase:
            q, q_lead = np.concatenate([qc[:0:-1], qc]), J - 1      # symmetric
        else:
            q, q_lead = qc, 0
        s = sig.fftconvolve(q, one_lg)                     # offset of s[i]: i - q_lead - lead
        off0 = q_lead + lead
        idx = np.arange(-(n - 1), n) + off0
        out = np.zeros(2 * n - 1)
        ok = (idx >= 0) & (idx < s.size)
        out[ok] = s[idx[ok]]
        return out

    def tap_scale(self) -> float:
        """``||q||_1 (1 + ||l||_1 ||g||_1)``: bounds every intermediate operator norm (for
        the rounding allowances)."""
        q = self._filter_taps(2 * self.N + self.taps.size)
        ql1 = float(np.sum(np.abs(q)) * (2 if self.zero_phase else 1))
        g1 = float(np.sum(np.abs(np.asarray(self.G.column, float))))
        return ql1 * (1 + float(np.sum(np.abs(self.taps))) * g1)

    def edge_range(self) -> np.ndarray:
        """An orthonormal basis (``n x k``) of a space that contains the range of ``E``
        restricted to the columns ``j >= lead`` (module docs): the zero-phase trial-end
        term ``R F^T P_+`` (rows ``B' (A')^{n-1-t}``) and ``Q`` applied to the ``lead``
        columns of ``L`` that reach past the window."""
        n, lead, taps = self.N, self.lead, self.taps
        cols = []
        if self.zero_phase:
            A, B, _, _ = self._forward_realization()
            cols.append(_powers_reversed(A, B, n))
        if lead:
            ell = np.zeros((n, lead))
            for i, tau in enumerate(range(n, n + lead)):
                m = np.arange(max(0, tau - lead), n)
                k = m - tau + lead
                ok = k < taps.size
                ell[m[ok], i] = taps[k[ok]]
            cols.append(np.asarray(self.Q.matvec(ell), float))
        if not cols:
            return np.zeros((n, 0))
        M = np.concatenate(cols, axis=1)
        M = M[:, np.any(M != 0, axis=0)]
        if M.shape[1] == 0:
            return M
        Qm, Rm = np.linalg.qr(M)
        keep = np.abs(np.diag(Rm)) > 1e-14 * np.max(np.abs(np.diag(Rm)))
        return Qm[:, keep]


def _powers_reversed(A: np.ndarray, B: np.ndarray, n: int) -> np.ndarray:
    """Rows ``t = 0..n-1``: ``(A^{n-1-t} B)'`` (``n x order``), by blocks of powers."""
    order = A.shape[0]
    out = np.empty((n, order))
    m = min(256, n)
    X = np.empty((order, m))
    x = B.copy()
    for k in range(m):
        X[:, k] = x
        x = A @ x
    Am = np.linalg.matrix_power(A, m)
    pos = 0
    while pos < n:
        take = min(m, n - pos)
        out[pos:pos + take] = X[:, :take].T
        X = Am @ X
        pos += take
    return out[::-1].copy()


#: The array fields of :meth:`QFilteredMap.record_data`.
RECORD_ARRAYS = ("taps", "column", "A", "B", "C", "D", "filter_column", "filter_A",
                 "filter_B", "filter_C", "filter_D", "markov", "filter_markov")


def _markov(real, n: int) -> np.ndarray:
    return np.asarray(real.markov(n), float).reshape(-1)


def _causal_from(data, prefix: str, n: int) -> CausalToeplitz:
    real = None
    if prefix + "A" in data:
        B = np.asarray(data[prefix + "B"], float).reshape(-1, 1)
        k = B.shape[0]
        real = Realization(np.asarray(data[prefix + "A"], float).reshape(k, k), B,
                           np.asarray(data[prefix + "C"], float).reshape(1, k),
                           float(np.asarray(data[prefix + "D"]).reshape(-1)[0]))
    # Trusted: the certificate's operator hash (checked on verification) binds the column
    # and the realization to what was certified.
    if prefix + "column" in data:
        column = np.asarray(data[prefix + "column"], float)
    elif real is not None:
        column = _markov(real, n)
    else:
        raise ValueError(f"data.{prefix}column is missing and there is no realization")
    return CausalToeplitz(column, realization=real, _trusted=True)


def q_filtered_from_record(rec, data) -> QFilteredMap:
    """The :class:`QFilteredMap` of a certificate's ``operator`` section (the inverse of
    :meth:`QFilteredMap.record_data`).

    Raises
    ------
    ValueError
        For a field of the wrong type or length (the certificate reader reports it as a
        corrupted operator section).
    """
    for key in RECORD_ARRAYS:
        if key in data and not (isinstance(data[key], np.ndarray) and data[key].dtype == float):
            raise ValueError(f"data.{key} must be a float64 array, got "
                             f"{type(data[key]).__name__}")
    zp, lead = data["zero_phase"], data["lead"]
    if not isinstance(zp, bool):
        raise ValueError(f"data.zero_phase must be true or false, got {zp!r}")
    if isinstance(lead, bool) or not isinstance(lead, int) or lead < 0:
        raise ValueError(f"data.lead must be a non-negative integer, got {lead!r}")
    if "markov" in data:
        # Several channels: the block map (Markov parameters of plant and filter).
        from ._qmap_block import block_from_record
        return block_from_record(rec, data)
    n = int(rec["N"])
    G, F = _causal_from(data, "", n), _causal_from(data, "filter_", n)
    if G.N != n or F.N != n:
        raise ValueError(f"the plant and filter columns must have N = {n} samples, got "
                         f"{G.N} and {F.N}")
    return QFilteredMap(G, ForwardBackward(F) if zp else F, data["taps"], lead)


__all__ = ["QFilteredMap", "q_filtered_from_record", "RECORD_ARRAYS"]
