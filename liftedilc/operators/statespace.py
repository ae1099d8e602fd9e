"""Discrete state-space realizations behind causal lifted operators.

A causal Toeplitz operator with first column ``c`` is the impulse response of a proper
discrete system ``S(z) = sum_k c[k] z^-k``; when ``S`` is known as a low-order
state-space model, its Markov parameters, its algebra (sum, product, inverse) and a fast
matvec (a second-order-section recursion) all come from the model.

Numerics:

* Markov parameters are computed from the state-space model after diagonal balancing
  (:func:`scipy.linalg.matrix_balance`), never through a transfer-function conversion,
  which loses digits for poles clustered near ``z = 1`` (fast sampling).
* The second-order-section filter is built from poles and invariant zeros, and is
  *verified* against the Markov parameters before use (``sos_rtol``); when it disagrees
  (ill-conditioned pole/zero computation, repeated poles), callers fall back to FFT.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.signal as sig

from liftedilc._validate import check_finite
from liftedilc.errors import DimensionError, NotSISOError, SystemTypeError

#: Relative tolerance of the check that a second-order-section filter reproduces the
#: Markov parameters of its state-space model. A cascade recursion with poles clustered
#: near ``z = 1`` (fast sampling: the AMB at Ts = 1e-5 has poles 1 - 1.5e-3) loses about
#: ``eps / (1 - |p|)^2`` per step, measured 2e-9 relative on the AMB at N = 3000, so the
#: recursion is accurate to ~1e-8, FFT convolution to ~1e-13.
SOS_RTOL = 1e-8

#: Number of samples compared when verifying a second-order-section filter.
SOS_CHECK_SAMPLES = 256

# Markov parameters are produced in blocks of this many samples: one small matrix
# product per block keeps the cost O(N n) without an O(N) Python loop.
_MARKOV_BLOCK = 256


@dataclass(frozen=True)
class Realization:
    """A discrete SISO state-space model ``(A, B, C, D)`` with impulse response ``c``.

    ``c[0] = D``, ``c[k] = C A^(k-1) B`` for ``k >= 1``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float
    #: Zeros known more accurately than the pencil computes them (set by :func:`shifted`,
    #: which adds exact zeros at the origin); dropped by the algebra.
    zeros_hint: np.ndarray | None = None

    @property
    def order(self) -> int:
        return int(self.A.shape[0])

    def markov(self, n: int) -> np.ndarray:
        """The first ``n`` impulse-response samples ``[D, CB, CAB, ...]``."""
        return markov_parameters(self.A, self.B, self.C, self.D, n)

    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A) if self.order else np.zeros(0)

    def __add__(self, other: Realization) -> Realization:
        n1, n2 = self.order, other.order
        A = sla.block_diag(self.A, other.A) if n1 + n2 else np.zeros((0, 0))
        return Realization(A, np.vstack([self.B, other.B]), np.hstack([self.C, other.C]),
                           self.D + other.D)

    def scaled(self, alpha: float) -> Realization:
        return Realization(self.A, self.B, alpha * self.C, alpha * self.D)

    def __matmul__(self, other: Realization) -> Realization:
        # self after other: x2 drives self's input with other's output.
        n1, n2 = self.order, other.order
        A = np.block([[other.A, np.zeros((n2, n1))], [self.B @ other.C, self.A]])
        B = np.vstack([other.B, self.B * other.D])
        C = np.hstack([self.D * other.C, self.C])
        return Realization(A, B, C, self.D * other.D)

    def inverse(self) -> Realization:
        if self.D == 0:
            raise ZeroDivisionError("a realization with D = 0 has no proper inverse")
        Di = 1.0 / self.D
        return Realization(self.A - Di * self.B @ self.C, Di * self.B, -Di * self.C, Di)


def realization(A, B, C, D) -> Realization:
    """Build a :class:`Realization` from array-likes, as float matrices of SISO shape.

    Examples
    --------
    >>> from liftedilc import realization
    >>> realization([[0.5]], [[1.0]], [[2.0]], 0.0).markov(4)
    array([0. , 2. , 1. , 0.5])
    """
    try:
        A = np.atleast_2d(np.asarray(A, dtype=float))
        Bv = np.asarray(B, dtype=float)
        Cv = np.asarray(C, dtype=float)
        Dv = np.asarray(D, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SystemTypeError(f"realization matrices must be numeric: {exc}") from exc
    if A.size == 0:
        A = np.zeros((0, 0))
    n = A.shape[0]
    if A.ndim != 2 or A.shape != (n, n):
        raise DimensionError(f"A must be square, got shape {A.shape}")
    if Bv.size != n or Cv.size != n or Dv.size != 1:
        raise NotSISOError(
            f"a SISO realization needs B of {n} entries, C of {n} and scalar D; got B "
            f"{Bv.shape}, C {Cv.shape}, D {Dv.shape}")
    for name, mat in (("A", A), ("B", Bv), ("C", Cv), ("D", Dv)):
        check_finite(mat, name)
    return Realization(A, Bv.reshape(n, 1), Cv.reshape(1, n), float(Dv.reshape(-1)[0]))


def shifted(real: Realization, r: int) -> Realization:
    """Realization of ``z^r S(z)``: impulse response advanced by ``r`` samples.

    Valid when the first ``r`` samples of ``real``'s impulse response are zero (and for
    ``r = 1`` with ``D = 0``: ``(A, B, C A, C B)``).
    """
    if r == 0:
        return real
    # The shifted model has r extra zeros exactly at z = 0; the pencil of the shifted
    # model finds them only to ~sqrt(eps) when the poles cluster near z = 1.
    zeros = np.concatenate([invariant_zeros(real), np.zeros(r)])
    A, B, C = real.A, real.B, real.C
    D = real.D
    for _ in range(r):
        D = float((C @ B).item()) if real.order else 0.0
        C = C @ A
    return Realization(A, B, C, D, zeros_hint=zeros)


def markov_parameters(A, B, C, D, n: int) -> np.ndarray:
    """First ``n`` Markov parameters ``[D, CB, CAB, ...]`` of a discrete SISO model."""
    A = np.asarray(A, dtype=float)
    out = np.empty(n)
    if n == 0:
        return out
    out[0] = D
    order = A.shape[0] if A.ndim == 2 else 0
    if n == 1:
        return out
    if order == 0:
        out[1:] = 0.0
        return out
    # Balancing equalizes row and column norms of A without changing its eigenvalues;
    # it is a diagonal similarity, so the Markov parameters are unchanged exactly.
    Ab, T = sla.matrix_balance(A, permute=False)
    tdiag = np.diag(T)
    Bb = np.asarray(B, dtype=float).reshape(order) / tdiag
    Cb = np.asarray(C, dtype=float).reshape(order) * tdiag
    m = min(_MARKOV_BLOCK, n - 1)
    X = np.empty((order, m))
    x = Bb.copy()
    for k in range(m):
        X[:, k] = x
        x = Ab @ x
    Am = np.linalg.matrix_power(Ab, m)
    row = Cb.copy()
    pos = 1
    while pos < n:
        take = min(m, n - pos)
        out[pos:pos + take] = (row @ X)[:take]
        row = row @ Am
        pos += take
    return out


def invariant_zeros(real: Realization) -> np.ndarray:
    """Finite invariant zeros: generalized eigenvalues of the Rosenbrock pencil."""
    n = real.order
    if n == 0:
        return np.zeros(0)
    M = np.block([[real.A, real.B], [real.C, np.array([[real.D]])]])
    E = sla.block_diag(np.eye(n), np.zeros((1, 1)))
    w = sla.eigvals(M, E)
    w = w[np.isfinite(w)]
    # Infinite eigenvalues may come out as huge finite numbers; they are not zeros.
    scale = max(1.0, np.max(np.abs(np.linalg.eigvals(real.A))))
    return w[np.abs(w) < 1e8 * scale]


def sos_filter(real: Realization, *, rtol: float = SOS_RTOL,
               check_samples: int = SOS_CHECK_SAMPLES) -> np.ndarray | None:
    """Second-order sections whose impulse response equals ``real``'s, or ``None``.

    ``None`` means the pole/zero route did not reproduce the Markov parameters to
    ``rtol`` (relative to their maximum over ``check_samples`` samples); use FFT then.
    """
    if real.order == 0:
        return np.array([[real.D, 0, 0, 1, 0, 0]])
    ref = real.markov(check_samples)
    scale = np.max(np.abs(ref))
    if scale == 0:
        return np.array([[0.0, 0, 0, 1, 0, 0]])
    first = int(np.flatnonzero(np.abs(ref) > 1e-13 * scale)[0])
    p = real.poles()
    z = real.zeros_hint if real.zeros_hint is not None else invariant_zeros(real)
    if len(z) > len(p) or len(p) - len(z) != first:
        return None
    try:
        # zpk2sos pads missing zeros at the origin, which realizes z^first S(z):
        # the impulse response starting at its first nonzero sample.
        sos = sig.zpk2sos(z, p, ref[first])
    except ValueError:
        return None
    imp = np.zeros(check_samples)
    imp[0] = 1.0
    got = np.zeros(check_samples)
    got[first:] = sig.sosfilt(sos, imp)[: check_samples - first]
    if first:
        sos = np.vstack([np.array([[0.0, 1.0, 0.0, 1.0, 0.0, 0.0]])] * first + [sos])
    if not np.all(np.isfinite(got)) or np.max(np.abs(got - ref)) > rtol * scale:
        return None
    return sos
