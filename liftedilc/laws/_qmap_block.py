r"""The block (MIMO) Q-filtered input map ``T_u = Q (I - L P G)`` with its structure.

The block version of :mod:`liftedilc.laws._qmap` (``docs/theory/structured-maps.md``):
``m`` inputs, ``p`` outputs, vectors time-major (entry ``t m + c``). ``G`` is the block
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
from scipy.sparse.linalg import LinearOperator

from liftedilc.errors import NumericalError
from liftedilc.operators.block import CausalBlockToeplitz
from liftedilc.operators.blockstatespace import BlockRealization
from liftedilc.operators.sections import ForwardBackward


def block_band(taps: np.ndarray, lead: int, X: np.ndarray) -> np.ndarray:
    """``Y_t = sum_j taps[j] X_{t + lead - j}`` over ``n`` samples (zero outside).

    ``taps``: ``(K, a, b)``; ``X``: ``(n, b)`` or ``(n, b, r)``; returns ``(n, a[, r])``.
    """
    n = X.shape[0]
    Xr = X.reshape(n, X.shape[1], -1)
    K = taps.shape[0]
    Lf = scipy.fft.next_fast_len(n + K - 1, real=True)
    full = scipy.fft.irfft(scipy.fft.rfft(taps, Lf, axis=0) @ scipy.fft.rfft(Xr, Lf, axis=0),
                           Lf, axis=0)[:n + K - 1]
    if lead < 0:
        full = np.concatenate([np.zeros((-lead,) + full.shape[1:]), full])
        lead = 0
    out = full[lead:lead + n]
    if out.shape[0] < n:
        out = np.concatenate([out, np.zeros((n - out.shape[0],) + out.shape[1:])])
    return out.reshape((n, taps.shape[1]) + X.shape[2:])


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
    Lf = scipy.fft.next_fast_len(a.shape[0] + b.shape[0] - 1, real=True)
    return scipy.fft.irfft(scipy.fft.rfft(a, Lf, axis=0) @ scipy.fft.rfft(b, Lf, axis=0), Lf,
                           axis=0)[:a.shape[0] + b.shape[0] - 1]


class BlockQFilteredMap(LinearOperator):
    """``T_u = Q (I - L P G)`` of a multichannel :class:`~liftedilc.laws.q_filtered.
    QFilteredLaw` (module docs), with :meth:`symbol_taps` and :meth:`edge_range`.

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
        self.taps = np.asarray(taps, float)                       # (K, m, p)
        self.m, self.p = int(self.taps.shape[1]), int(self.taps.shape[2])
        self.n = int(G.N)
        super().__init__(dtype=np.dtype(float), shape=(self.n * self.m, self.n * self.m))
        self.blocks = (self.m, self.m)
        self.zero_phase = isinstance(Q, ForwardBackward)
        self.F = Q.forward if self.zero_phase else Q
        self.lead_entries = self.lead * self.m

    @property
    def N(self) -> int:
        return self.n

    def _apply(self, x: np.ndarray) -> np.ndarray:
        y = np.array(self.G.matvec(x), dtype=float)
        y[:self.lead * self.p] = 0.0
        Y = y.reshape((self.n, self.p) + x.shape[1:])
        z = x - block_band(self.taps, self.lead, Y).reshape(x.shape)
        return np.asarray(self.Q.matvec(z), float)

    def _apply_t(self, z: np.ndarray) -> np.ndarray:
        a = np.asarray(self.Q.rmatvec(z), dtype=float)
        A = a.reshape((self.n, self.m) + z.shape[1:])
        b = block_band_t(self.taps, self.lead, A).reshape((self.n * self.p,) + z.shape[1:])
        b[:self.lead * self.p] = 0.0
        return a - np.asarray(self.G.rmatvec(b), dtype=float)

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
        return self._apply(np.eye(self.shape[0]))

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
        return BlockQFilteredMap(self.G, self.F, self.taps, self.lead)

    def _forward_realization(self):
        real = getattr(self.F, "realization", None)
        if real is None:
            raise NumericalError("the zero-phase Q-filter has no realization: no structured "
                                 "bound (its trial-end term is not of low rank)")
        A = np.asarray(real.A, float)
        if A.size and np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
            raise NumericalError("the Q-filter is not stable: no structured bound")
        return A, np.asarray(real.B, float), np.asarray(real.C, float), np.asarray(real.D,
                                                                                   float)

    def _filter_taps(self, count: int) -> np.ndarray:
        """``q_0 .. q_{count-1}`` (``m x m``): ``f`` on the window, or for zero phase
        ``q_k = D' f_k + B' W_o A^k B`` (``k >= 1``), ``q_0 = D'D + B' W_o B``."""
        if not self.zero_phase:
            out = np.zeros((count, self.m, self.m))
            H = np.asarray(self.F.markov, float)[:count]
            out[:H.shape[0]] = H
            return out
        A, B, C, D = self._forward_realization()
        Wo = sla.solve_discrete_lyapunov(A.T, C.T @ C)
        q = np.empty((count, self.m, self.m))
        q[0] = D.T @ D + B.T @ Wo @ B
        X = B.copy()                                     # A^{k-1} B
        for k in range(1, count):
            q[k] = D.T @ (C @ X) + B.T @ Wo @ (A @ X)
            X = A @ X
        return q

    def _impulse(self, count: int) -> np.ndarray:
        A, B, C, D = self._forward_realization()
        f = np.empty((count, self.m, self.m))
        f[0] = D
        X = B.copy()
        for k in range(1, count):
            f[k] = C @ X
            X = A @ X
        return f

    def symbol_taps(self) -> np.ndarray:
        """Blocks ``s_k``, ``k = -(n-1) .. n-1`` (index ``k + n - 1``), of ``q (I - l g)``."""
        n, lead, m = self.n, self.lead, self.m
        g = np.asarray(self.G.markov, float)                 # (n, p, m)
        one_lg = -_block_conv(self.taps, g)                  # offsets -lead ..
        one_lg[lead] += np.eye(m)
        J = 2 * n + self.taps.shape[0]
        qc = self._filter_taps(J)
        if self.zero_phase:
            q = np.concatenate([np.swapaxes(qc[:0:-1], 1, 2), qc])
            q_lead = J - 1
        else:
            q, q_lead = qc, 0
        s = _block_conv(q, one_lg)
        idx = np.arange(-(n - 1), n) + q_lead + lead
        out = np.zeros((2 * n - 1, m, m))
        ok = (idx >= 0) & (idx < s.shape[0])
        out[ok] = s[idx[ok]]
        return out

    def tap_scale(self) -> float:
        """``||q||_1 (1 + ||l||_1 ||g||_1)`` with Frobenius block norms."""
        def l1(H):
            return float(np.sum(np.sqrt(np.sum(H * H, axis=(1, 2)))))
        q = self._filter_taps(2 * self.n + self.taps.shape[0])
        return l1(q) * (2 if self.zero_phase else 1) * (
            1 + l1(self.taps) * l1(np.asarray(self.G.markov, float)))

    def symbol_error(self) -> float:
        """Twice the l1 (Frobenius) discrepancy of the closed-form ``q`` to its FFT
        autocorrelation ``sum_u f_u' f_{u+k}``, times the gain of the rest."""
        if not self.zero_phase:
            return 0.0
        J = 2 * self.n + self.taps.shape[0]
        q = self._filter_taps(J)
        A = self._forward_realization()[0]
        rho = max(float(np.max(np.abs(np.linalg.eigvals(A)))), 1e-3) if A.size else 0.0
        Lc = int(min(max(J, 46.0 / max(-np.log10(max(rho, 1e-300)), 1e-12)), 8 * J))
        f = self._impulse(Lc)
        ft = np.ascontiguousarray(np.swapaxes(f[::-1], 1, 2))
        ac = _block_conv(ft, f)[Lc - 1:Lc - 1 + J]
        d = q - ac
        g1 = float(np.sum(np.sqrt(np.sum(np.asarray(self.G.markov, float) ** 2, axis=(1, 2)))))
        l1 = float(np.sum(np.sqrt(np.sum(self.taps ** 2, axis=(1, 2)))))
        return 4.0 * float(np.sum(np.sqrt(np.sum(d * d, axis=(1, 2))))) * (1 + l1 * g1)

    def edge_range(self) -> np.ndarray:
        """Orthonormal basis of a space containing the range of ``E`` on the block columns
        ``j >= lead`` (module docs)."""
        n, m, p, lead, taps = self.n, self.m, self.p, self.lead, self.taps
        cols = []
        if self.zero_phase:
            A, B, _, _ = self._forward_realization()
            k = A.shape[0]
            rows = np.empty((n, m, k))
            X = B.copy()                                 # A^{n-1-t} B for t = n-1, n-2, ...
            for t in range(n - 1, -1, -1):
                rows[t] = X.T
                X = A @ X
            cols.append(rows.reshape(n * m, k))
        if lead:
            ell = np.zeros((n, m, lead * p))
            for i, tau in enumerate(range(n, n + lead)):
                for t in range(max(0, tau - lead), n):
                    j = t - tau + lead
                    if j < taps.shape[0]:
                        ell[t, :, i * p:(i + 1) * p] = taps[j]
            cols.append(np.asarray(self.Q.matvec(ell.reshape(n * m, lead * p)), float))
        if not cols:
            return np.zeros((n * m, 0))
        M = np.concatenate(cols, axis=1)
        M = M[:, np.any(M != 0, axis=0)]
        if M.shape[1] == 0:
            return M
        Qm, Rm = np.linalg.qr(M)
        keep = np.abs(np.diag(Rm)) > 1e-14 * np.max(np.abs(np.diag(Rm)))
        return Qm[:, keep]


__all__ = ["BlockQFilteredMap", "block_band", "block_band_t", "block_from_record"]
