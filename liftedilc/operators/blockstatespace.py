"""Discrete multi-input multi-output state-space realizations behind block operators.

A causal block Toeplitz operator with first block column ``H[0], H[1], ...`` (``p x m``
Markov parameters) is the impulse response of a proper discrete system
``S(z) = sum_k H[k] z^-k``. When ``S`` is known as a state-space model ``(A, B, C, D)``
with ``B`` of shape ``n x m`` and ``C`` of shape ``p x n``, its Markov parameters
(``H[0] = D``, ``H[k] = C A^(k-1) B``), its algebra and an O(N) recursion matvec come
from the model, as for the SISO :class:`~liftedilc.operators.statespace.Realization`.

Numerics:

* Markov parameters are computed after diagonal balancing of ``A`` (an exact similarity
  by powers of two), in blocks of 256 samples, as the SISO routine does.
* The recursion runs one verified second-order-section filter per channel pair
  (:func:`~liftedilc.operators.statespace.sos_filter`) and sums over the inputs; it is
  only offered for a Schur-stable ``A`` (a recursion on a growing mode amplifies its own
  rounding like the mode). Each channel filter is checked against the channel's Markov
  parameters; channels whose whole response is below ``1e-14`` times the largest Markov
  parameter of the operator are filtered as zero (far below the recursion's own ~1e-8
  accuracy, see :data:`~liftedilc.operators.statespace.SOS_RTOL`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.signal as sig

from liftedilc._validate import check_finite
from liftedilc.errors import DimensionError, SingularMarkovError, SystemTypeError

from .statespace import SOS_CHECK_SAMPLES, Realization, sos_filter

_MARKOV_BLOCK = 256

#: Channels whose response is below this fraction of the operator's largest Markov
#: parameter are filtered as exactly zero by the recursion (see the module docs).
ZERO_CHANNEL_RTOL = 1e-14


@dataclass(frozen=True)
class BlockRealization:
    """A discrete state-space model ``(A, B, C, D)`` with ``p`` outputs and ``m`` inputs.

    ``H[0] = D``, ``H[k] = C A^(k-1) B`` for ``k >= 1`` (each ``p x m``).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators.blockstatespace import block_realization
    >>> r = block_realization([[0.5]], [[1.0, 2.0]], [[1.0], [0.0]], np.zeros((2, 2)))
    >>> r.blocks, r.markov(3)[2].tolist()
    ((2, 2), [[0.5, 1.0], [0.0, 0.0]])
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @property
    def order(self) -> int:
        return int(self.A.shape[0])

    @property
    def blocks(self) -> tuple[int, int]:
        """``(p, m)``: outputs and inputs."""
        return (int(self.D.shape[0]), int(self.D.shape[1]))

    def markov(self, n: int) -> np.ndarray:
        """The first ``n`` Markov parameters, shape ``(n, p, m)``."""
        return block_markov_parameters(self.A, self.B, self.C, self.D, n)

    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A) if self.order else np.zeros(0)

    def is_schur_stable(self) -> bool:
        """All poles strictly inside the unit circle (True for a static gain)."""
        return self.order == 0 or float(np.max(np.abs(self.poles()))) < 1.0

    def channel(self, i: int, j: int) -> Realization:
        """The SISO realization from input ``j`` to output ``i`` (not reduced)."""
        return Realization(self.A, self.B[:, [j]], self.C[[i], :], float(self.D[i, j]))

    def select(self, rows, cols) -> BlockRealization:
        """The realization of the outputs ``rows`` and inputs ``cols`` (index arrays)."""
        return BlockRealization(self.A, self.B[:, cols], self.C[rows, :],
                                self.D[np.ix_(rows, cols)])

    def __add__(self, other: BlockRealization) -> BlockRealization:
        n1, n2 = self.order, other.order
        A = sla.block_diag(self.A, other.A) if n1 + n2 else np.zeros((0, 0))
        return BlockRealization(A, np.vstack([self.B, other.B]),
                                np.hstack([self.C, other.C]), self.D + other.D)

    def scaled(self, alpha: float) -> BlockRealization:
        return BlockRealization(self.A, self.B, alpha * self.C, alpha * self.D)

    def __matmul__(self, other: BlockRealization) -> BlockRealization:
        # self after other: other's output drives self's input.
        n1, n2 = self.order, other.order
        A = np.block([[other.A, np.zeros((n2, n1))], [self.B @ other.C, self.A]])
        B = np.vstack([other.B, self.B @ other.D])
        C = np.hstack([self.D @ other.C, self.C])
        return BlockRealization(A, B, C, self.D @ other.D)

    def inverse(self) -> BlockRealization:
        """``S(z)^-1`` for a square, invertible ``D``."""
        p, m = self.blocks
        if p != m:
            raise DimensionError(f"only a square realization has an inverse, got {p} x {m}")
        try:
            Di = np.linalg.inv(self.D)
        except np.linalg.LinAlgError as exc:
            raise SingularMarkovError("the realization's D is singular: no proper "
                                      "inverse") from exc
        return BlockRealization(self.A - self.B @ Di @ self.C, self.B @ Di, -Di @ self.C, Di)


def block_realization(A, B, C, D) -> BlockRealization:
    """A :class:`BlockRealization` from array-likes (``B`` is ``n x m``, ``C`` ``p x n``).

    Raises
    ------
    SystemTypeError
        For non-numeric matrices.
    DimensionError
        For inconsistent shapes.
    NonFiniteError
        For NaN or infinite entries.
    """
    try:
        A = np.atleast_2d(np.asarray(A, dtype=float))
        B = np.asarray(B, dtype=float)
        C = np.asarray(C, dtype=float)
        D = np.atleast_2d(np.asarray(D, dtype=float))
    except (TypeError, ValueError) as exc:
        raise SystemTypeError(f"realization matrices must be numeric: {exc}") from exc
    if A.size == 0:
        A = np.zeros((0, 0))
    n = A.shape[0]
    if A.ndim != 2 or A.shape != (n, n):
        raise DimensionError(f"A must be square, got shape {A.shape}")
    if D.ndim != 2:
        raise DimensionError(f"D must be p x m, got shape {D.shape}")
    p, m = D.shape
    B = B.reshape(n, m) if B.size == n * m else B
    C = C.reshape(p, n) if C.size == n * p else C
    if B.shape != (n, m) or C.shape != (p, n):
        raise DimensionError(
            f"with A {n} x {n} and D {p} x {m}, B must be {n} x {m} and C {p} x {n}; got B "
            f"{B.shape}, C {C.shape}")
    for name, mat in (("A", A), ("B", B), ("C", C), ("D", D)):
        check_finite(mat, name)
    return BlockRealization(A, B, C, D)


def block_markov_parameters(A, B, C, D, n: int) -> np.ndarray:
    """First ``n`` Markov parameters ``[D, CB, CAB, ...]``, shape ``(n, p, m)``."""
    A = np.asarray(A, dtype=float)
    D = np.atleast_2d(np.asarray(D, dtype=float))
    p, m = D.shape
    out = np.empty((n, p, m))
    if n == 0:
        return out
    out[0] = D
    order = A.shape[0] if A.ndim == 2 else 0
    if n == 1:
        return out
    if order == 0:
        out[1:] = 0.0
        return out
    # Balancing is a diagonal similarity: the Markov parameters are unchanged exactly.
    Ab, T = sla.matrix_balance(A, permute=False)
    t = np.diag(T)
    Bb = np.asarray(B, dtype=float).reshape(order, m) / t[:, None]
    Cb = np.asarray(C, dtype=float).reshape(p, order) * t[None, :]
    blk = min(_MARKOV_BLOCK, n - 1)
    X = np.empty((order, blk, m))
    x = Bb.copy()
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(blk):
            X[:, k, :] = x
            x = Ab @ x
        Am = np.linalg.matrix_power(Ab, blk)
        Xf = X.reshape(order, blk * m)
        row = Cb.copy()
        pos = 1
        while pos < n:
            take = min(blk, n - pos)
            out[pos:pos + take] = (row @ Xf).reshape(p, blk, m).transpose(1, 0, 2)[:take]
            row = row @ Am
            pos += take
    return out


def shifted_block(real: BlockRealization, r: int) -> BlockRealization:
    """Realization of ``z^r S(z)``: Markov parameters advanced by ``r`` samples.

    Valid when the first ``r`` Markov parameters of ``real`` are zero.
    """
    A, B, C, D = real.A, real.B, real.C, real.D
    for _ in range(int(r)):
        D = C @ B if real.order else np.zeros_like(D)
        C = C @ A
    return BlockRealization(A, B, C, D)


#: Relative tolerance of the check that a realization reproduces the Markov parameters it
#: is attached to (as :data:`~liftedilc.operators.toeplitz.REALIZATION_RTOL`).
BLOCK_REALIZATION_RTOL = 1e-8


def check_block_realization(markov: np.ndarray, real: BlockRealization) -> None:
    """Raise :class:`DimensionError` unless ``real`` reproduces ``markov`` (first 2n+2)."""
    if real.blocks != markov.shape[1:]:
        raise DimensionError(f"the realization has {real.blocks[0]} outputs and "
                             f"{real.blocks[1]} inputs, the Markov parameters are "
                             f"{markov.shape[1]} x {markov.shape[2]}")
    n = min(markov.shape[0], 2 * real.order + 2)
    ref = markov[:n]
    got = real.markov(n)
    scale = max(float(np.max(np.abs(ref))), float(np.max(np.abs(got))), 1e-300)
    err = float(np.max(np.abs(got - ref)))
    if not err <= BLOCK_REALIZATION_RTOL * scale:
        raise DimensionError(
            f"the realization does not reproduce the Markov parameters: they differ by "
            f"{err / scale:.3e} (relative) over the first {n} samples (tolerance "
            f"{BLOCK_REALIZATION_RTOL:g})")


def channel_filters(channels, scale: float) -> list[list[np.ndarray]] | None:
    """Verified second-order sections per channel pair, or ``None`` if one fails.

    ``channels[i][j]`` is the SISO :class:`Realization` from input ``j`` to output ``i``;
    ``scale`` the largest Markov parameter of the whole operator.
    """
    out = []
    for row in channels:
        out_row = []
        for real in row:
            h = real.markov(SOS_CHECK_SAMPLES)
            if float(np.max(np.abs(h))) <= ZERO_CHANNEL_RTOL * scale:
                out_row.append(np.array([[0.0, 0, 0, 1, 0, 0]]))
                continue
            sos = sos_filter(real)
            if sos is None:
                return None
            out_row.append(sos)
        out.append(out_row)
    return out


def run_filters(filters, X: np.ndarray) -> np.ndarray:
    """``Y[:, i] = sum_j filters[i][j] * X[:, j]`` along time (axis 0)."""
    p, m = len(filters), len(filters[0])
    Y = np.zeros((X.shape[0], p) + X.shape[2:])
    for i in range(p):
        for j in range(m):
            if np.any(filters[i][j][:, :3]):
                Y[:, i] += sig.sosfilt(filters[i][j], X[:, j], axis=0)
    return Y


__all__ = ["BlockRealization", "block_realization", "block_markov_parameters",
           "shifted_block", "check_block_realization", "BLOCK_REALIZATION_RTOL",
           "ZERO_CHANNEL_RTOL"]
