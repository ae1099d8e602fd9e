"""Discrete state-space realizations behind causal lifted operators (any channel count).

A causal (block) Toeplitz operator with first (block) column ``H[0], H[1], ...`` is the
impulse response of a proper discrete system ``S(z) = sum_k H[k] z^-k``; when ``S`` is
known as a low-order state-space model, its Markov parameters, its algebra (sum, product,
inverse) and a fast matvec (a second-order-section recursion) all come from the model.
:class:`BlockRealization` (``p`` outputs, ``m`` inputs) and :func:`block_markov_parameters`
are the one implementation; the SISO :class:`Realization` (scalar ``D``) and
:func:`markov_parameters` are their ``1 x 1`` case.

Numerics:

* Markov parameters are computed from the state-space model after diagonal balancing
  (:func:`scipy.linalg.matrix_balance`), never through a transfer-function conversion,
  which loses digits for poles clustered near ``z = 1`` (fast sampling).
* The second-order-section filter is built from poles and invariant zeros, and is
  *verified* against the Markov parameters before use (``sos_rtol``); when it disagrees
  (ill-conditioned pole/zero computation, repeated poles), callers fall back to FFT.
"""

from __future__ import annotations

import contextlib
import contextvars
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.signal as sig

from liftedilc._validate import check_finite
from liftedilc.errors import (
    DimensionError,
    NotSISOError,
    ParameterError,
    SingularMarkovError,
    SystemTypeError,
)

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

#: Relative tolerance of the test that decides whether the block recursion of
#: :func:`block_markov_parameters` may be used: the state after one block, ``A^b B`` by the
#: block's matrix power, against the same state by ``b`` single steps. A non-normal ``A``
#: (a companion form with its poles crowded near ``z = 1``: a 4th-order 1 kHz Butterworth
#: at 100 kHz) loses ``eps |A|^b / |A^b|`` in the power; there the two differ by 1e-4
#: relative and the blocks were 5.4e-7 off in l1 (the single steps: 2.8e-12), while a
#: well-conditioned model agrees to 1e-12.
MARKOV_BLOCK_RTOL = 1e-10

#: Models whose block test has been made (:func:`markov_route`), newest last.
_ROUTES: dict = {}
_ROUTES_SIZE = 512

#: The last single-step expansions (their Markov parameters and final state), newest last.
_STEPS: dict = {}
_STEPS_SIZE = 4
_STEPS_MAX_BYTES = 32 * 2**20

#: How :func:`block_markov_parameters` chooses its route: ``"checked"`` (the block test
#: above decides; what new results are computed by) or ``"blocks"`` (always the block
#: recursion: how every result before the test was computed, so that ``verify`` can
#: recompute a certificate or claim file written then, :func:`markov_policy`).
MARKOV_POLICIES = ("checked", "blocks")
_MARKOV_POLICY: contextvars.ContextVar[str] = contextvars.ContextVar("markov_policy",
                                                                    default="checked")

#: Lengths whose Markov parameters a :class:`Realization` keeps (:meth:`Realization.markov`).
MARKOV_MEMO_SIZE = 4

#: Relative tolerance of the check that a realization reproduces the Markov parameters (or
#: SISO column) it is attached to, over the first ``2 n + 2`` samples.
BLOCK_REALIZATION_RTOL = 1e-8


@dataclass(frozen=True)
class Realization:
    """A discrete SISO state-space model ``(A, B, C, D)`` with impulse response ``c``.

    ``c[0] = D``, ``c[k] = C A^(k-1) B`` for ``k >= 1``. Build one with
    :func:`realization` (which checks shapes and finiteness); the algebra (``+``, ``@``,
    :meth:`scaled`, :meth:`inverse`) is the ``1 x 1`` case of :class:`BlockRealization`.

    Parameters
    ----------
    A : numpy.ndarray, shape (n, n)
        State matrix.
    B : numpy.ndarray, shape (n, 1)
        Input matrix.
    C : numpy.ndarray, shape (1, n)
        Output matrix.
    D : float
        Feedthrough, the first impulse-response sample ``c[0]``.
    zeros_hint : numpy.ndarray, optional
        Zeros known more accurately than the pencil computes them (set by :func:`shifted`).

    Raises
    ------
    ZeroDivisionError
        :meth:`inverse` of a model with ``D = 0`` (no proper inverse).
    NotSISOError
        :meth:`from_block` of a block realization that is not ``1 x 1``.

    Examples
    --------
    >>> from liftedilc.operators import realization
    >>> r = realization([[0.5]], [[1.0]], [[1.0]], 0.0)        # 1 / (z - 0.5)
    >>> (r @ r).markov(4)                                     # the product's response
    array([0., 0., 1., 1.])
    >>> r.order, r.poles()
    (1, array([0.5]))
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
        """The first ``n`` impulse-response samples ``[D, CB, CAB, ...]`` (a new array).

        Kept per length for this model (the last :data:`MARKOV_MEMO_SIZE` lengths, while
        its matrices are unchanged): a lifted operator's column is its realization's
        ``markov(N)``, and the record of a map that holds it asks the same numbers again
        to check that its column is that impulse response bit for bit (an ``O(N)``
        sequential recursion, most of a small certificate's own time otherwise).
        """
        key = tuple(np.asarray(x, dtype=float).tobytes() for x in (self.A, self.B, self.C,
                                                                    self.D)) + (
            _MARKOV_POLICY.get(),)
        memo = self.__dict__.get("_markov_memo")
        if memo is None or memo[0] != key:
            memo = (key, {})
            object.__setattr__(self, "_markov_memo", memo)
        out = memo[1].get(n)
        if out is None:
            out = markov_parameters(self.A, self.B, self.C, self.D, n)
            out.setflags(write=False)
            memo[1][n] = out
            while len(memo[1]) > MARKOV_MEMO_SIZE:
                del memo[1][next(iter(memo[1]))]
        return out.copy()

    def __getstate__(self) -> dict:
        # Pickles and deep copies carry the model, not the kept Markov parameters.
        return {k: v for k, v in self.__dict__.items() if k != "_markov_memo"}

    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A) if self.order else np.zeros(0)

    def as_block(self) -> BlockRealization:
        """The same model as a ``1 x 1`` :class:`BlockRealization`."""
        return BlockRealization(self.A, self.B, self.C, np.array([[self.D]]))

    @classmethod
    def from_block(cls, real: BlockRealization) -> Realization:
        """The SISO view of a ``1 x 1`` :class:`BlockRealization`."""
        if real.blocks != (1, 1):
            raise NotSISOError(f"a {real.blocks[0]} x {real.blocks[1]} realization is not SISO")
        return cls(real.A, real.B, real.C, float(real.D[0, 0]))

    # The algebra is the block algebra on 1 x 1 blocks (the same products, bit for bit).
    def __add__(self, other: Realization) -> Realization:
        return Realization.from_block(self.as_block() + other.as_block())

    def scaled(self, alpha: float) -> Realization:
        return Realization.from_block(self.as_block().scaled(alpha))

    def __matmul__(self, other: Realization) -> Realization:
        # self after other: x2 drives self's input with other's output.
        return Realization.from_block(self.as_block() @ other.as_block())

    def inverse(self) -> Realization:
        if self.D == 0:
            raise ZeroDivisionError("a realization with D = 0 has no proper inverse")
        return Realization.from_block(self.as_block().inverse())


def realization(A, B, C, D) -> Realization:
    """Build a :class:`Realization` from array-likes, as float matrices of SISO shape.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix (may be ``0 x 0`` for a static gain).
    B, C : array_like with n entries
        Input and output vectors (any shape holding ``n`` entries).
    D : float or array_like with one entry
        Feedthrough.

    Returns
    -------
    Realization
        The model as float arrays ``B`` ``(n, 1)``, ``C`` ``(1, n)`` and scalar ``D``.

    Raises
    ------
    NotSISOError
        ``B`` or ``C`` does not hold ``n`` entries, or ``D`` is not scalar.
    DimensionError
        ``A`` is not square.
    SystemTypeError
        A matrix is not numeric.
    NonFiniteError
        A matrix holds NaN or infinity.

    Examples
    --------
    >>> from liftedilc.operators import realization
    >>> realization([[0.5]], [[1.0]], [[2.0]], 0.0).markov(4)
    array([0. , 2. , 1. , 0.5])
    """
    A, Bv, Cv, Dv = _numeric(A, B, C, D)
    n = A.shape[0]
    if Bv.size != n or Cv.size != n or Dv.size != 1:
        raise NotSISOError(
            f"a SISO realization needs B of {n} entries, C of {n} and scalar D; got B "
            f"{Bv.shape}, C {Cv.shape}, D {Dv.shape}")
    # The 1 x 1 case of the block constructor (its shape and finiteness checks).
    return Realization.from_block(block_realization(A, Bv.reshape(n, 1), Cv.reshape(1, n),
                                                    Dv.reshape(1, 1)))


def _numeric(A, B, C, D):
    """The four matrices as float arrays (``A`` square, possibly ``0 x 0``)."""
    try:
        A = np.atleast_2d(np.asarray(A, dtype=float))
        B = np.asarray(B, dtype=float)
        C = np.asarray(C, dtype=float)
        D = np.asarray(D, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SystemTypeError(f"realization matrices must be numeric: {exc}") from exc
    if A.size == 0:
        A = np.zeros((0, 0))
    n = A.shape[0]
    if A.ndim != 2 or A.shape != (n, n):
        raise DimensionError(f"A must be square, got shape {A.shape}")
    return A, B, C, D


def shifted(real: Realization, r: int) -> Realization:
    """Realization of ``z^r S(z)``: impulse response advanced by ``r`` samples.

    Valid when the first ``r`` samples of ``real``'s impulse response are zero (and for
    ``r = 1`` with ``D = 0``: ``(A, B, C A, C B)``).

    Parameters
    ----------
    real : Realization
        The model whose first ``r`` impulse-response samples are zero.
    r : int
        Number of samples to advance (the relative-degree shift), ``r >= 0``.

    Returns
    -------
    Realization
        ``(A, B, C A^r, C A^(r-1) B)``, with ``r`` extra exact zeros at the origin in
        ``zeros_hint`` (``real`` itself for ``r = 0``).

    Examples
    --------
    >>> from liftedilc.operators import realization
    >>> from liftedilc.operators.statespace import shifted
    >>> r = realization([[0.5]], [[1.0]], [[1.0]], 0.0)        # [0, 1, 0.5, 0.25, ...]
    >>> shifted(r, 1).markov(3)
    array([1.  , 0.5 , 0.25])
    """
    if r == 0:
        return real
    # The shifted model has r extra zeros exactly at z = 0; the pencil of the shifted
    # model finds them only to ~sqrt(eps) when the poles cluster near z = 1.
    zeros = np.concatenate([invariant_zeros(real), np.zeros(r)])
    b = shifted_block(real.as_block(), r)
    return Realization(b.A, b.B, b.C, float(b.D[0, 0]), zeros_hint=zeros)


def markov_parameters(A, B, C, D, n: int) -> np.ndarray:
    """First ``n`` Markov parameters ``[D, CB, CAB, ...]`` of a discrete SISO model.

    The ``1 x 1`` case of :func:`block_markov_parameters`.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B, C : array_like with n entries
        Input and output vectors.
    D : float
        Feedthrough.
    n : int
        Number of samples.

    Returns
    -------
    numpy.ndarray, shape (n,)
        ``[D, C B, C A B, ..., C A^(n-2) B]``.

    Examples
    --------
    >>> from liftedilc.operators import markov_parameters
    >>> markov_parameters([[0.9]], [1.0], [0.1], 0.0, 4)      # 0.1 * 0.9^(k-1)
    array([0.   , 0.1  , 0.09 , 0.081])
    """
    A = np.asarray(A, dtype=float)
    order = A.shape[0] if A.ndim == 2 else 0
    B = np.asarray(B, dtype=float).reshape(order, 1)
    C = np.asarray(C, dtype=float).reshape(1, order)
    return block_markov_parameters(A, B, C, np.reshape(np.asarray(D, dtype=float), (1, 1)),
                                   n)[:, 0, 0]


@dataclass(frozen=True)
class BlockRealization:
    """A discrete state-space model ``(A, B, C, D)`` with ``p`` outputs and ``m`` inputs.

    ``H[0] = D``, ``H[k] = C A^(k-1) B`` for ``k >= 1`` (each ``p x m``). Build one with
    :func:`block_realization` (which checks shapes and finiteness).

    Parameters
    ----------
    A : numpy.ndarray, shape (n, n)
        State matrix.
    B : numpy.ndarray, shape (n, m)
        Input matrix.
    C : numpy.ndarray, shape (p, n)
        Output matrix.
    D : numpy.ndarray, shape (p, m)
        Feedthrough, the first Markov parameter.

    Raises
    ------
    DimensionError
        :meth:`inverse` of a non-square model.
    SingularMarkovError
        :meth:`inverse` of a model with singular ``D``.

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

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B : array_like, shape (n, m)
        Input matrix (any shape with ``n m`` entries is reshaped).
    C : array_like, shape (p, n)
        Output matrix (any shape with ``p n`` entries is reshaped).
    D : array_like, shape (p, m)
        Feedthrough; it fixes the channel counts ``p`` and ``m``.

    Returns
    -------
    BlockRealization
        The model as float arrays.

    Raises
    ------
    SystemTypeError
        For non-numeric matrices.
    DimensionError
        For inconsistent shapes.
    NonFiniteError
        For NaN or infinite entries.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators import block_realization
    >>> r = block_realization([[0.5]], [[1.0, 2.0]], [[1.0], [3.0]], np.zeros((2, 2)))
    >>> r.blocks, r.order
    ((2, 2), 1)
    >>> r.markov(2)[1]                                        # C B, an outer product
    array([[1., 2.],
           [3., 6.]])
    """
    A, B, C, D = _numeric(A, B, C, D)
    D = np.atleast_2d(D)
    n = A.shape[0]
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
    """First ``n`` Markov parameters ``[D, CB, CAB, ...]``, shape ``(n, p, m)``.

    Computed after diagonal balancing of ``A`` (an exact similarity), ``256`` samples per
    matrix product, unless that block's matrix power disagrees with ``256`` single steps
    by more than :data:`MARKOV_BLOCK_RTOL` (a non-normal ``A``, e.g. a companion form whose
    poles crowd near ``z = 1``): then every sample is a single step ``x <- A x``, whose
    rounding is propagated by the model itself rather than amplified by the power
    (:func:`markov_route` says which was taken).

    Parameters
    ----------
    A : array_like, shape (k, k)
        State matrix.
    B : array_like, shape (k, m)
        Input matrix.
    C : array_like, shape (p, k)
        Output matrix.
    D : array_like, shape (p, m)
        Feedthrough.
    n : int
        Number of samples.

    Returns
    -------
    numpy.ndarray, shape (n, p, m)
        ``[D, C B, C A B, ...]`` (entries overflow to ``inf`` for a fast-growing ``A``;
        callers check).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators import block_markov_parameters
    >>> H = block_markov_parameters([[0.5]], [[1.0, 2.0]], [[1.0], [3.0]], np.zeros((2, 2)), 3)
    >>> H.shape, H[2]                                         # C A B = 0.5 C B
    ((3, 2, 2), array([[0.5, 1. ],
           [1.5, 3. ]]))
    """
    return _markov_parameters(A, B, C, D, n, dtype=float, route=None)


def _markov_parameters(A, B, C, D, n: int, *, dtype, route: str | None) -> np.ndarray:
    """:func:`block_markov_parameters` in ``dtype`` (float, or long double for a check),
    by ``route`` (``None``: the block test decides, as for new results)."""
    A = np.asarray(A, dtype=float)
    D = np.atleast_2d(np.asarray(D, dtype=float))
    p, m = D.shape
    out = np.empty((n, p, m), dtype=dtype)
    if n == 0:
        return out
    out[0] = D
    order = A.shape[0] if A.ndim == 2 else 0
    if n == 1:
        return out
    if order == 0:
        out[1:] = 0.0
        return out
    # Balancing is a diagonal similarity by powers of two: the Markov parameters are
    # unchanged exactly, in either precision, unless a scaled entry of B or C under- or
    # overflows in float64 (scalings beyond 2**900).
    Ab, T = sla.matrix_balance(A, permute=False)
    t = np.diag(T)
    Bb = (np.asarray(B, dtype=float).reshape(order, m) / t[:, None]).astype(dtype)
    Cb = (np.asarray(C, dtype=float).reshape(p, order) * t[None, :]).astype(dtype)
    Ab = Ab.astype(dtype)
    blk = min(_MARKOV_BLOCK, n - 1)
    X = np.empty((order, blk, m), dtype=dtype)
    x = Bb.copy()
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(blk):
            X[:, k, :] = x
            x = Ab @ x
        Am = np.linalg.matrix_power(Ab, blk)
        if route is None:
            key = _route_key(A, B)
            route = "blocks" if _MARKOV_POLICY.get() == "blocks" else _ROUTES.get(key)
            if route is None and blk == _MARKOV_BLOCK:
                route = "blocks" if _block_agrees(Am @ Bb, x, X) else "single steps"
                _remember_route(key, route)
        if route == "single steps" and n - 1 > blk:
            # Kept per model: a caller doubling its length (a tail bound's search) extends
            # the last expansion instead of repeating it, the same numbers bit for bit.
            skey = (_route_key(A, B), np.asarray(C, float).tobytes(), D.tobytes(), p, m,
                    np.dtype(dtype).str)
            hit = _STEPS.pop(skey, None)
            if hit is not None and hit[0].shape[0] >= n:
                _STEPS[skey] = hit
                return hit[0][:n].copy()
            if hit is not None:
                k0, x = hit[0].shape[0], hit[1].copy()
                out[:k0] = hit[0]
            else:
                k0 = blk + 1
                out[1:blk + 1] = np.einsum("pk,kbm->bpm", Cb, X)
            for k in range(k0, n):
                out[k] = Cb @ x
                x = Ab @ x
            if out.nbytes <= _STEPS_MAX_BYTES:
                _STEPS[skey] = (out.copy(), x)
            while len(_STEPS) > _STEPS_SIZE:
                _STEPS.pop(next(iter(_STEPS)))
            return out
        Xf = X.reshape(order, blk * m)
        row = Cb.copy()
        pos = 1
        while pos < n:
            take = min(blk, n - pos)
            out[pos:pos + take] = (row @ Xf).reshape(p, blk, m).transpose(1, 0, 2)[:take]
            row = row @ Am
            pos += take
    return out


def markov_parameters_extended(A, B, C, D, n: int) -> np.ndarray:
    """The Markov parameters of :func:`block_markov_parameters`, by its route, in long double.

    The same operations in a 64-bit mantissa: their difference to the float64 result
    estimates its rounding (the amplification of either route is the same, the unit
    roundoff 2048 times smaller). Float64 where the platform has no extended precision.

    Parameters
    ----------
    A, B, C, D, n :
        As :func:`block_markov_parameters`.

    Returns
    -------
    numpy.ndarray of numpy.longdouble, shape (n, p, m)
        ``[D, C B, C A B, ...]``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators.statespace import markov_parameters_extended
    >>> H = markov_parameters_extended([[0.5]], [[1.0]], [[1.0]], [[0.0]], 3)
    >>> H.dtype == np.longdouble, H[:, 0, 0].astype(float).tolist()
    (True, [0.0, 1.0, 0.5])
    """
    return _markov_parameters(A, B, C, D, n, dtype=np.longdouble, route=markov_route(A, B))


def _route_key(A, B) -> tuple:
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    return A.shape, B.shape, A.tobytes(), B.tobytes()


def _remember_route(key: tuple, route: str) -> None:
    if len(_ROUTES) >= _ROUTES_SIZE:
        _ROUTES.pop(next(iter(_ROUTES)))
    _ROUTES[key] = route


def _block_agrees(by_power: np.ndarray, by_steps: np.ndarray, first: np.ndarray) -> bool:
    # Each state of each input column on its own scale (its largest value over the first
    # block, ``first``): one large input, or one large subsystem, must not hide an
    # ill-conditioned one.
    if not (np.all(np.isfinite(by_power)) and np.all(np.isfinite(by_steps))):
        return False
    scale = np.maximum(np.max(np.abs(first), axis=1), np.abs(by_steps))
    return bool(np.all(np.abs(by_power - by_steps) <= MARKOV_BLOCK_RTOL * scale))


def markov_route(A, B) -> str:
    """How :func:`block_markov_parameters` computes the model ``(A, B)``'s Markov parameters.

    ``"blocks"`` (one matrix product per 256 samples) when the block's matrix power agrees
    with 256 single steps to :data:`MARKOV_BLOCK_RTOL`, else ``"single steps"`` (the
    power is ill-conditioned: a non-normal ``A``). The test is made once per model and
    remembered.

    Parameters
    ----------
    A : array_like, shape (k, k)
        State matrix.
    B : array_like, shape (k, m)
        Input matrix.

    Returns
    -------
    str
        ``"blocks"`` or ``"single steps"``.

    Examples
    --------
    A 4th-order 1 kHz Butterworth at 100 kHz, as a companion form, is ill-conditioned; at
    10 kHz it is not:

    >>> import scipy.signal as sig
    >>> from liftedilc.operators.statespace import markov_route
    >>> [markov_route(*sig.tf2ss(*sig.butter(4, 1000.0, fs=fs))[:2]) for fs in (1e5, 1e4)]
    ['single steps', 'blocks']
    """
    A = np.asarray(A, dtype=float)
    order = A.shape[0] if A.ndim == 2 else 0
    if order == 0 or _MARKOV_POLICY.get() == "blocks":
        return "blocks"
    key = _route_key(A, B)
    route = _ROUTES.get(key)
    if route is None:
        m = int(np.size(B)) // order
        block_markov_parameters(A, np.reshape(B, (order, m)), np.zeros((1, order)),
                                np.zeros((1, m)), _MARKOV_BLOCK + 1)
        route = _ROUTES.get(key, "blocks")
    return route


@contextlib.contextmanager
def markov_policy(policy: str):
    """Compute Markov parameters inside the block by ``policy`` (one of
    :data:`MARKOV_POLICIES`): ``"blocks"`` recomputes what was written before the block
    test existed (``verify`` of an older certificate or claim file).

    Parameters
    ----------
    policy : str
        ``"checked"`` (the block test decides, the default outside any block) or
        ``"blocks"`` (always the block recursion).

    Returns
    -------
    contextlib.AbstractContextManager
        Restores the previous policy on exit.

    Raises
    ------
    ParameterError
        ``policy`` not in :data:`MARKOV_POLICIES`.

    Examples
    --------
    >>> import scipy.signal as sig
    >>> from liftedilc.operators.statespace import markov_policy, markov_route
    >>> A, B = sig.tf2ss(*sig.butter(4, 1000.0, fs=1e5))[:2]
    >>> with markov_policy("blocks"):
    ...     markov_route(A, B)
    'blocks'
    """
    if policy not in MARKOV_POLICIES:
        raise ParameterError(f"markov policy must be one of {MARKOV_POLICIES}, got {policy!r}")
    token = _MARKOV_POLICY.set(policy)
    try:
        yield
    finally:
        _MARKOV_POLICY.reset(token)


def current_markov_policy() -> str:
    """The policy in force (:func:`markov_policy`; ``"checked"`` outside any block).

    Returns
    -------
    str
        One of :data:`MARKOV_POLICIES`.

    Examples
    --------
    >>> from liftedilc.operators.statespace import current_markov_policy, markov_policy
    >>> with markov_policy("blocks"):
    ...     inside = current_markov_policy()
    >>> inside, current_markov_policy()
    ('blocks', 'checked')
    """
    return _MARKOV_POLICY.get()


def shifted_block(real: BlockRealization, r: int) -> BlockRealization:
    """Realization of ``z^r S(z)``: Markov parameters advanced by ``r`` samples.

    Valid when the first ``r`` Markov parameters of ``real`` are zero.

    Parameters
    ----------
    real : BlockRealization
        The model.
    r : int
        Number of samples to advance, ``r >= 0``.

    Returns
    -------
    BlockRealization
        ``(A, B, C A^r, C A^(r-1) B)`` (``real``'s matrices for ``r = 0``).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators import block_realization
    >>> from liftedilc.operators.statespace import shifted_block
    >>> r = block_realization([[0.5]], [[1.0, 2.0]], [[1.0], [3.0]], np.zeros((2, 2)))
    >>> shifted_block(r, 1).D                                 # the old H[1] = C B
    array([[1., 2.],
           [3., 6.]])
    """
    A, B, C, D = real.A, real.B, real.C, real.D
    for _ in range(int(r)):
        D = C @ B if real.order else np.zeros_like(D)
        C = C @ A
    return BlockRealization(A, B, C, D)


#: Relative tolerance of the check that a realization reproduces the Markov parameters it
#: is attached to (as :data:`~liftedilc.operators.toeplitz.REALIZATION_RTOL`).
BLOCK_REALIZATION_RTOL = 1e-8


def check_block_realization(markov: np.ndarray, real: BlockRealization, *,
                            what: str = "the Markov parameters") -> None:
    """Raise :class:`DimensionError` unless ``real`` reproduces ``markov`` (first 2n+2).

    One check for every channel count (``what`` names the data in the message: a SISO
    operator's ``"the column"``).

    Parameters
    ----------
    markov : numpy.ndarray, shape (N, p, m)
        The Markov parameters the realization is attached to.
    real : BlockRealization
        The realization to check.
    what : str
        Names the data in the error message, keyword-only.

    Raises
    ------
    DimensionError
        The channel counts differ, or the largest difference over the first
        ``min(N, 2 n + 2)`` samples exceeds :data:`BLOCK_REALIZATION_RTOL` times the
        largest entry.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators import block_realization
    >>> from liftedilc.operators.statespace import check_block_realization
    >>> r = block_realization([[0.5]], [[1.0]], [[1.0]], [[0.0]])
    >>> check_block_realization(r.markov(8), r)               # passes: returns None
    >>> check_block_realization(2 * r.markov(8), r)           # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    liftedilc.errors.DimensionError: the realization does not reproduce the Markov parameters...
    """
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
            f"the realization does not reproduce {what}: they differ by "
            f"{err / scale:.3e} (relative) over the first {n} samples (tolerance "
            f"{BLOCK_REALIZATION_RTOL:g})")


def invariant_zeros(real: Realization) -> np.ndarray:
    """Finite invariant zeros: generalized eigenvalues of the Rosenbrock pencil.

    Parameters
    ----------
    real : Realization
        A SISO model.

    Returns
    -------
    numpy.ndarray of complex
        The finite zeros (eigenvalues of magnitude above ``1e8`` times the largest pole,
        the pencil's rendering of infinite ones, are dropped).

    Examples
    --------
    >>> from liftedilc.operators import realization
    >>> from liftedilc.operators.statespace import invariant_zeros
    >>> invariant_zeros(realization([[0.2]], [[1.0]], [[1.0]], 1.0))   # (z + 0.8) / (z - 0.2)
    array([-0.8+0.j])
    """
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

    Parameters
    ----------
    real : Realization
        A SISO model.
    rtol : float
        Relative tolerance of the check against the Markov parameters, keyword-only
        (default :data:`SOS_RTOL`).
    check_samples : int
        Number of impulse-response samples compared, keyword-only
        (default :data:`SOS_CHECK_SAMPLES`).

    Returns
    -------
    numpy.ndarray, shape (n_sections, 6) or None
        Sections for :func:`scipy.signal.sosfilt` (a leading pure delay is a section of its
        own), or ``None`` when they fail the check.

    Examples
    --------
    >>> import numpy as np
    >>> import scipy.signal as sig
    >>> from liftedilc.operators import realization, sos_filter
    >>> r = realization([[0.5]], [[1.0]], [[1.0]], 0.0)
    >>> sos = sos_filter(r)
    >>> np.allclose(sig.sosfilt(sos, [1.0, 0, 0, 0]), r.markov(4))
    True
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
