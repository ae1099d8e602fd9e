"""Block lower-triangular Toeplitz operators: lifted MIMO systems on one trial.

A causal LTI system with ``m`` inputs and ``p`` outputs maps a trial of ``N`` samples per
channel to ``N`` samples per channel. Stacked time-major (rows
``[y(1) all outputs, y(2) all outputs, ...]``, columns likewise), it is the ``N p x N m``
block lower-triangular Toeplitz matrix whose block ``(i, j)`` is the ``p x m`` Markov
parameter ``H[i - j]`` (``i >= j``), fixed by its first block column
``H[0], ..., H[N-1]`` (``docs/theory/mimo.md``).

These operators form an algebra, like the SISO ones of
:mod:`liftedilc.operators.toeplitz`, but a non-commutative one: sums, products
(``p x m`` times ``m x q``: a truncated block convolution) and inverses (square, with an
invertible leading block: a truncated matrix power series) are again block lower-triangular
Toeplitz. :class:`CausalBlockToeplitz` implements them on first block columns in
O(N log N) by FFT; its eigenvalues are those of the leading block ``H[0]``.

Numerics: the products, matvecs and the inverse are those of
:mod:`liftedilc.operators.convolution`, the one implementation for every channel count
(:class:`~liftedilc.operators.toeplitz.CausalToeplitz` is its ``1 x 1`` case): FFT block
convolution from ``DIRECT_MAX_N`` samples on (its error is relative to ``||H|| ||x||``),
the verified per-channel second-order-section recursion for ``N >= RECURSION_MIN_N`` with
a Schur-stable realization (also transposed, for ``rmatvec``), and Newton's iteration on
the matrix power series for the inverse (warning with
:class:`~liftedilc.errors.InverseGrowthWarning` when it grows).
"""

from __future__ import annotations

import numbers

import numpy as np
from scipy.sparse.linalg import LinearOperator

from liftedilc._validate import as_int, as_signal, check_finite
from liftedilc.errors import (
    DimensionError,
    SystemTypeError,
)

from .blockstatespace import (
    BlockRealization,
    check_block_realization,
)
from .convolution import (  # noqa: F401  (block_convolve and the constants re-exported)
    DIRECT_MAX_N,
    INVERSE_GROWTH_THRESHOLD,
    SINGULAR_RTOL,
    CausalArithmetic,
    apply,
    block_convolve,
    inverse_markov,
    recursion_filters,
)
from .frequency import fir_frequency_response
from .statespace import Realization
from .toeplitz import CausalToeplitz


def _index_list(idx, size: int, name: str) -> tuple[np.ndarray, bool]:
    """``(indices, scalar)`` of one channel index (int, slice or sequence of ints)."""
    if isinstance(idx, numbers.Integral) and not isinstance(idx, bool):
        i = int(idx)
        if not -size <= i < size:
            raise DimensionError(f"{name} index {i} out of range for {size} {name}s")
        return np.array([i % size]), True
    try:
        sel = np.arange(size)[idx]
    except (IndexError, TypeError) as exc:
        raise DimensionError(f"bad {name} index {idx!r} for {size} {name}s: {exc}") from exc
    sel = np.atleast_1d(sel)
    if sel.size == 0:
        raise DimensionError(f"{name} index {idx!r} selects no channel")
    return sel, False


class CausalBlockToeplitz(CausalArithmetic):
    """Block lower-triangular Toeplitz operator: block ``(i, j)`` is ``markov[i - j]``.

    Parameters
    ----------
    markov : array_like, shape (N, p, m)
        First block column: the ``p x m`` Markov parameters ``H[0], ..., H[N-1]`` (``H[0]``
        on the block diagonal). A 1-D array is one channel (``p = m = 1``).
    realization : BlockRealization, optional
        A discrete state-space model whose Markov parameters equal ``markov`` (checked over
        the first ``2 n + 2`` samples); enables the O(N) recursion matvec and is carried
        through sums, products and inverses.

    Raises
    ------
    DimensionError
        ``markov`` is not ``(N, p, m)`` (or 1-D), or ``realization`` does not reproduce it.
    NonFiniteError
        ``markov`` holds NaN or infinity.
    SystemTypeError
        ``markov`` is complex or not numeric, or ``realization`` is not a
        :class:`~liftedilc.operators.statespace.BlockRealization`.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators import CausalBlockToeplitz
    >>> H = np.array([[[1.0, 0.0], [0.5, 2.0]], [[0.1, 0.2], [0.0, 0.3]]])  # N=2, 2x2
    >>> G = CausalBlockToeplitz(H)
    >>> G.shape, G.blocks
    ((4, 4), (2, 2))
    >>> G.to_dense()
    array([[1. , 0. , 0. , 0. ],
           [0.5, 2. , 0. , 0. ],
           [0.1, 0.2, 1. , 0. ],
           [0. , 0.3, 0.5, 2. ]])
    >>> np.allclose((G @ G.inverse()).to_dense(), np.eye(4))
    True
    >>> G[1, 0].column  # channel (output 1, input 0), like python-control's sys[1, 0]
    array([0.5, 0. ])
    """

    # -- the LiftedOperator protocol (liftedilc.operators.base) --------------------------
    kind = "causal_block_toeplitz"
    is_toeplitz = True
    is_lower_triangular = True  # block lower triangular: eigenvalues are those of H[0]

    def __init__(self, markov, *, realization: BlockRealization | None = None,
                 _trusted: bool = False, _channels=None):
        H = self._as_markov(markov)
        H.setflags(write=False)
        self.markov = H
        if realization is not None and not isinstance(realization, BlockRealization):
            raise SystemTypeError("realization must be a liftedilc BlockRealization, got "
                                  f"{type(realization).__name__}")
        if realization is not None and not _trusted:
            check_block_realization(H, realization)
        self.realization = realization
        # SISO channel realizations for the recursion (lift() passes its exact shifted
        # channels); derived from the block realization otherwise.
        self._channels = _channels
        self._filters: list | None | bool = False  # False: not yet built

    @staticmethod
    def _as_markov(markov) -> np.ndarray:
        if np.iscomplexobj(markov):
            raise SystemTypeError("markov must be real, got complex values")
        try:
            H = np.array(markov, dtype=float)
        except (TypeError, ValueError) as exc:
            raise SystemTypeError(f"markov must be a real numeric array: {exc}") from exc
        if H.ndim == 1:
            H = H[:, None, None]
        if H.ndim != 3 or min(H.shape) < 1:
            raise DimensionError("markov must have shape (N, p, m) with N, p, m >= 1, got "
                                 f"{H.shape}")
        check_finite(H, "markov")
        return H

    # -- basic properties --------------------------------------------------------------
    @property
    def N(self) -> int:
        return int(self.markov.shape[0])

    @property
    def blocks(self) -> tuple[int, int]:
        return (int(self.markov.shape[1]), int(self.markov.shape[2]))

    @property
    def shape(self) -> tuple[int, int]:
        p, m = self.blocks
        return (self.N * p, self.N * m)

    @property
    def dtype(self):
        return self.markov.dtype

    def toeplitz_taps(self) -> tuple[np.ndarray, int]:
        """``(taps, lead)``: the ``(N, p, m)`` first block column, no non-causal taps."""
        return self.markov, 0

    def symbol(self, omega) -> np.ndarray:
        """``sum_k H[k] e^{-jkw}`` at ``omega`` (rad/sample): shape ``omega.shape + (p, m)``."""
        omega = np.asarray(omega, dtype=float)
        p, m = self.blocks
        out = np.empty(omega.shape + (p, m), dtype=complex)
        for i in range(p):
            for j in range(m):
                out[..., i, j] = fir_frequency_response(self.markov[:, i, j], 0, omega)
        return out

    def record_data(self) -> dict:
        """The Markov parameters, and the realization when there is one."""
        data = {"markov": np.asarray(self.markov, dtype=float)}
        real = self.realization
        if real is not None:
            data.update({"A": np.asarray(real.A, float), "B": np.asarray(real.B, float),
                         "C": np.asarray(real.C, float), "D": np.asarray(real.D, float)})
        return data

    @property
    def t0(self) -> np.ndarray:
        """The leading block ``H[0]``: its eigenvalues are the operator's."""
        return np.array(self.markov[0])

    def spectral_radius(self) -> float:
        """Spectral radius: that of the leading block (block triangular, constant diagonal)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.markov[0])))) \
            if self.blocks[0] == self.blocks[1] else float("nan")

    def __repr__(self) -> str:
        p, m = self.blocks
        real = f", order-{self.realization.order} realization" if self.realization else ""
        return f"CausalBlockToeplitz(N={self.N}, blocks=({p}, {m}){real})"

    # -- construction ------------------------------------------------------------------
    @classmethod
    def identity(cls, N: int, p: int) -> CausalBlockToeplitz:
        """The ``N p x N p`` identity (``p`` channels)."""
        N = as_int(N, "N", minimum=1)
        p = as_int(p, "p", minimum=1)
        H = np.zeros((N, p, p))
        H[0] = np.eye(p)
        real = BlockRealization(np.zeros((0, 0)), np.zeros((0, p)), np.zeros((p, 0)), np.eye(p))
        return cls(H, realization=real, _trusted=True)

    @classmethod
    def from_channels(cls, channels) -> CausalBlockToeplitz:
        """The block operator of a ``p x m`` nested list of SISO causal operators.

        Entries are :class:`~liftedilc.operators.toeplitz.CausalToeplitz` (or anything
        whose ``toeplitz_taps()`` is causal, such as a lifted channel), or ``None``/``0``
        for a zero channel. The result carries no realization.
        """
        rows = [list(r) for r in channels]
        if not rows or not rows[0] or any(len(r) != len(rows[0]) for r in rows):
            raise DimensionError("channels must be a non-empty p x m nested list")
        ops = [c for r in rows for c in r if c is not None and not _is_zero(c)]
        if not ops:
            raise DimensionError("channels must contain at least one operator")
        N = ops[0].N
        H = np.zeros((N, len(rows), len(rows[0])))
        for i, r in enumerate(rows):
            for j, c in enumerate(r):
                if c is None or _is_zero(c):
                    continue
                if tuple(c.blocks) != (1, 1) or not (c.is_toeplitz and c.is_lower_triangular):
                    raise SystemTypeError(f"channels[{i}][{j}] is not a causal SISO Toeplitz "
                                          "operator")
                if c.N != N:
                    raise DimensionError(f"channels[{i}][{j}] has N={c.N}, channels[0] N={N}")
                taps, lead = c.toeplitz_taps()
                col = np.asarray(taps, float)[lead:lead + N]
                H[: col.size, i, j] = col
        return cls(H)

    @classmethod
    def from_siso(cls, T: CausalToeplitz) -> CausalBlockToeplitz:
        """A SISO causal Toeplitz operator as a ``1 x 1`` block operator."""
        real = None
        if T.realization is not None:
            r = T.realization
            real = BlockRealization(r.A, r.B, r.C, np.array([[float(r.D)]]))
        return cls(np.asarray(T.column)[:, None, None], realization=real, _trusted=True,
                   _channels=None if T.realization is None else [[T.realization]])

    # -- channel indexing (python-control's sys[i, j]) ---------------------------------
    def __getitem__(self, key):
        if not (isinstance(key, tuple) and len(key) == 2):
            raise DimensionError("index a block operator by (output, input), like "
                                 f"python-control's sys[i, j]; got {key!r}")
        p, m = self.blocks
        rows, r_scalar = _index_list(key[0], p, "output")
        cols, c_scalar = _index_list(key[1], m, "input")
        if r_scalar and c_scalar:
            return self._channel(int(rows[0]), int(cols[0]))
        real = self.realization.select(rows, cols) if self.realization is not None else None
        chans = None
        if self._channels is not None:
            chans = [[self._channels[i][j] for j in cols] for i in rows]
        return CausalBlockToeplitz(self.markov[:, rows][:, :, cols], realization=real,
                                   _trusted=True, _channels=chans)

    def _channel(self, i: int, j: int) -> CausalToeplitz:
        real = self._channel_realization(i, j)
        # Trusted: the block realization was checked against the whole block column (a
        # per-channel relative check means nothing for a channel that is zero).
        return CausalToeplitz(self.markov[:, i, j], realization=real, _trusted=True)

    def _channel_realization(self, i: int, j: int) -> Realization | None:
        if self._channels is not None:
            return self._channels[i][j]
        if self.realization is not None:
            return self.realization.channel(i, j)
        return None

    # -- algebra -----------------------------------------------------------------------
    def _coerce(self, other):
        """``other`` as a block operator when it is one (or a SISO causal Toeplitz)."""
        if isinstance(other, CausalBlockToeplitz):
            return other
        if isinstance(other, CausalToeplitz):
            return CausalBlockToeplitz.from_siso(other)
        return None

    def _check_N(self, other: CausalBlockToeplitz, what: str) -> None:
        if other.N != self.N:
            raise DimensionError(f"cannot {what} block operators of N={self.N} and "
                                 f"N={other.N} samples")

    def __add__(self, other):
        if isinstance(other, numbers.Real) and not isinstance(other, bool):
            p, m = self.blocks
            if p != m:
                raise DimensionError(f"adding a scalar (times the identity) needs a square "
                                     f"block operator, got {p} x {m} blocks")
            return self + CausalBlockToeplitz.identity(self.N, p) * float(other)
        o = self._coerce(other)
        if o is None:
            if isinstance(other, LinearOperator):
                return self.aslinearoperator() + other
            return NotImplemented
        self._check_N(o, "add")
        if o.blocks != self.blocks:
            raise DimensionError(f"cannot add block operators of {self.blocks[0]} x "
                                 f"{self.blocks[1]} and {o.blocks[0]} x {o.blocks[1]} blocks")
        real = None
        if self.realization is not None and o.realization is not None:
            real = self.realization + o.realization
        return CausalBlockToeplitz(self.markov + o.markov, realization=real, _trusted=True)

    def __sub__(self, other):
        if isinstance(other, numbers.Real) and not isinstance(other, bool):
            return self + (-float(other))
        o = self._coerce(other)
        if o is None:
            if isinstance(other, LinearOperator):
                return self.aslinearoperator() - other
            return NotImplemented
        return self + (-o)

    def _data(self) -> np.ndarray:
        return self.markov

    def _rebuild(self, data, realization) -> CausalBlockToeplitz:
        return CausalBlockToeplitz(data, realization=realization, _trusted=True)

    def _product(self, o: CausalBlockToeplitz) -> CausalBlockToeplitz:
        self._check_N(o, "multiply")
        (p, m), (m2, q) = self.blocks, o.blocks
        if m != m2:
            raise DimensionError(f"cannot multiply a {p} x {m} block operator by a {m2} x {q} "
                                 f"one: the inner channel counts {m} and {m2} differ")
        real = None
        if self.realization is not None and o.realization is not None:
            real = self.realization @ o.realization
        return CausalBlockToeplitz(block_convolve(self.markov, o.markov, self.N),
                                   realization=real, _trusted=True)

    def __matmul__(self, other):
        o = self._coerce(other)
        if o is not None:
            return self._product(o)
        if isinstance(other, (np.ndarray, list, tuple)):
            return self.matvec(other)
        if isinstance(other, LinearOperator):
            return self.aslinearoperator() @ other
        return NotImplemented

    def __rmatmul__(self, other):
        o = self._coerce(other)
        if o is not None:
            return o._product(self)
        if isinstance(other, np.ndarray):
            return self._rmatmul_array(other)
        return NotImplemented

    def inverse(self, *, growth_threshold: float = INVERSE_GROWTH_THRESHOLD
                ) -> CausalBlockToeplitz:
        """Exact inverse, again block causal Toeplitz (truncated power series of ``S(z)^-1``).

        Raises
        ------
        DimensionError
            If the operator is not square in channels (``p != m``).
        SingularMarkovError
            If the leading block ``H[0]`` is (numerically) singular: then the operator is
            singular, typically because channels have different relative degrees
            (``docs/theory/mimo.md``).

        Warns
        -----
        InverseGrowthWarning
            If ``max_k ||inverse block k||_2 * ||H[0]||_2`` exceeds ``growth_threshold``:
            the system has transmission zeros outside the unit circle (non-minimum phase)
            and its inverse amplifies like a geometric series.
        """
        inv = inverse_markov(self.markov, growth_threshold, stacklevel=3)
        real = None
        if self.realization is not None:
            real = self.realization.inverse()
        return CausalBlockToeplitz(inv, realization=real, _trusted=True)

    # -- application -------------------------------------------------------------------
    def _recursion_filters(self):
        if self._filters is False:
            p, m = self.blocks
            chans = [[self._channel_realization(i, j) for j in range(m)] for i in range(p)]
            self._filters = recursion_filters(self.realization, chans, self.markov)
        return self._filters

    def _stacked(self, x, cols: int, name: str = "x") -> np.ndarray:
        """``x`` (``(N cols,)`` or ``(N cols, k)``) as ``(N, cols[, k])``, time-major."""
        x = as_signal(x, name, self.N * cols)
        return x.reshape((self.N, cols) + x.shape[1:])

    def matvec(self, x, *, method: str = "auto") -> np.ndarray:
        """``T @ x`` for a stacked input ``x`` of shape ``(N m,)`` or ``(N m, k)``.

        ``x`` is time-major: ``x[t m + j]`` is input ``j`` at sample ``t``. ``method``:
        ``"auto"`` (recursion for an operator with a Schur-stable realization and
        ``N >= RECURSION_MIN_N``, else convolution), ``"convolution"``, ``"recursion"``
        (raises if no verified recursion exists) or ``"dense"`` (the reference); see
        :func:`~liftedilc.operators.convolution.apply`.
        """
        p, m = self.blocks
        X = self._stacked(x, m)
        Y = apply(self.markov, X, method, self._recursion_filters, dense=self.to_dense,
                  realization=self.realization)
        return Y.reshape((self.N * p,) + X.shape[2:])

    def rmatvec(self, x, *, method: str = "auto") -> np.ndarray:
        """``T.T @ x`` for a stacked output-space ``x`` of shape ``(N p,)`` or ``(N p, k)``.

        ``T^T = J T' J`` with ``J`` the time flip and ``T'`` the block operator of the
        transposed Markov parameters; ``method`` as in :meth:`matvec` (the recursion runs
        the channel filters transposed).
        """
        p, m = self.blocks
        Y = self._stacked(x, p)
        X = apply(self.markov, Y, method, self._recursion_filters, transpose=True,
                  dense=self.to_dense, realization=self.realization)
        return np.ascontiguousarray(X).reshape((self.N * m,) + Y.shape[2:])

    def to_dense(self) -> np.ndarray:
        """The ``N p x N m`` block lower-triangular matrix (time-major)."""
        N = self.N
        p, m = self.blocks
        out = np.zeros((N, p, N, m))
        idx = np.arange(N)
        # One block diagonal per lag: no N x N x p x m temporary besides the result.
        for k in range(N):
            out[idx[k:], :, idx[:N - k], :] = self.markov[k]
        return out.reshape(N * p, N * m)


def _is_zero(c) -> bool:
    return isinstance(c, numbers.Number) and not isinstance(c, bool) and c == 0


__all__ = ["CausalBlockToeplitz", "block_convolve", "DIRECT_MAX_N", "SINGULAR_RTOL"]
