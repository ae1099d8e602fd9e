"""Toeplitz operators on one trial of N samples.

Causal LTI operators on a trial are lower-triangular Toeplitz matrices
``T[i, j] = c[i - j]`` (``i >= j``), fixed by their first column ``c``. They form a
commutative algebra: sums, products (truncated convolution) and inverses (truncated power
series) are again lower-triangular Toeplitz, so :class:`CausalToeplitz` implements them
exactly on first columns in O(N log N), and its only eigenvalue is the diagonal ``c[0]``.

Non-causal filters (zero-phase Q-filters, lead taps, ``G^T``) leave that algebra. A
two-sided :class:`Toeplitz` operator holds a band of taps; compositions that are no longer
Toeplitz stay lazy as :class:`scipy.sparse.linalg.LinearOperator` objects (see
:func:`aslinearoperator`). Every operator has ``to_dense()``, the reference that every
structured path is tested against.

Numerics:

* :class:`CausalToeplitz` is the ``1 x 1`` case of the causal block arithmetic of
  :mod:`liftedilc.operators.convolution`: products and matvecs use direct convolution for
  short trials and FFT convolution otherwise; the FFT error is relative to ``||c|| ||x||``,
  not entrywise.
* When a causal operator carries a low-order state-space :class:`~liftedilc.operators.Realization`,
  matvecs for ``N >= RECURSION_MIN_N`` run a verified second-order-section recursion,
  O(N) and much faster than FFT at large N.
* Inverses of non-minimum-phase operators grow geometrically (a sampling zero at -3.73
  gives entries ~3.73^k); :meth:`CausalToeplitz.inverse` warns with
  :class:`~liftedilc.errors.InverseGrowthWarning` past ``INVERSE_GROWTH_THRESHOLD``.
"""

from __future__ import annotations

import numbers

import numpy as np
import scipy.signal as sig
from scipy.sparse.linalg import LinearOperator
from scipy.sparse.linalg import aslinearoperator as _sp_aslinearoperator

from liftedilc._validate import as_int, as_signal, as_vector, check_finite
from liftedilc.errors import (
    DimensionError,
    SystemTypeError,
)

from .convolution import (  # noqa: F401  (the constants are re-exported here)
    INVERSE_GROWTH_THRESHOLD,
    MATVEC_METHODS,
    RECURSION_MIN_N,
    CausalArithmetic,
    apply,
    block_convolve,
    inverse_markov,
    recursion_filters,
)
from .frequency import fir_frequency_response
from .statespace import (
    BLOCK_REALIZATION_RTOL,
    Realization,
    check_block_realization,
)


class CausalToeplitz(CausalArithmetic):
    """Lower-triangular Toeplitz operator ``T[i, j] = column[i - j]`` on N samples.

    Parameters
    ----------
    column : array_like, shape (N,)
        First column: the impulse response of the causal filter, ``column[0]`` on the
        diagonal.
    realization : Realization, optional
        A discrete state-space model whose impulse response equals ``column``; enables the
        O(N) recursion matvec and is carried through sums, products and inverses.

    Raises
    ------
    DimensionError, NonFiniteError
        ``column`` is not a finite non-empty vector, or ``realization`` does not
        reproduce it over its first ``2 n + 2`` samples (relative
        :data:`~liftedilc.operators.statespace.BLOCK_REALIZATION_RTOL`).
    SystemTypeError
        ``realization`` is not a :class:`~liftedilc.operators.statespace.Realization`.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc import CausalToeplitz
    >>> G = CausalToeplitz([1.0, 0.5, 0.25])
    >>> (G @ G.inverse()).column
    array([1., 0., 0.])
    >>> G.to_dense()
    array([[1.  , 0.  , 0.  ],
           [0.5 , 1.  , 0.  ],
           [0.25, 0.5 , 1.  ]])
    """

    # -- the LiftedOperator protocol (liftedilc.operators.base) --------------------------
    kind = "causal_toeplitz"
    blocks = (1, 1)
    is_toeplitz = True
    is_lower_triangular = True

    def __init__(self, column, *, realization: Realization | None = None,
                 _trusted: bool = False):
        self.column = as_vector(column, "column")
        self.column.setflags(write=False)
        if realization is not None and not isinstance(realization, Realization):
            raise SystemTypeError(
                f"realization must be a liftedilc Realization, got {type(realization).__name__}")
        # The algebra below builds realizations that are exact by construction (their
        # columns may cancel to rounding level, where a relative check means nothing);
        # a realization from outside must reproduce the column.
        if realization is not None and not _trusted:
            _check_realization(self.column, realization)
        self.realization = realization
        # The 1 x 1 block column and realization: the arithmetic is the block one
        # (liftedilc.operators.convolution), SISO is its p = m = 1 case.
        self._H = self.column[:, None, None]
        self._breal = None if realization is None else realization.as_block()
        self._filters: list | None | bool = False  # False: not yet built

    # -- basic properties --------------------------------------------------------------
    @property
    def N(self) -> int:
        return int(self.column.shape[0])

    @property
    def shape(self) -> tuple[int, int]:
        return (self.N, self.N)

    @property
    def dtype(self):
        return self.column.dtype

    def toeplitz_taps(self) -> tuple[np.ndarray, int]:
        """``(taps, lead)``: the first column, no non-causal taps."""
        return self.column, 0

    def symbol(self, omega) -> np.ndarray:
        """``sum_k c_k e^{-jkw}`` of the stored column at ``omega`` (rad/sample)."""
        return fir_frequency_response(self.column, 0, omega)

    def record_data(self) -> dict:
        """The column, and the realization when there is one."""
        data = {"column": np.asarray(self.column, dtype=float)}
        real = self.realization
        if real is not None:
            data.update({"A": np.asarray(real.A, float), "B": np.asarray(real.B, float),
                         "C": np.asarray(real.C, float), "D": np.asarray([float(real.D)])})
        return data

    @property
    def t0(self) -> float:
        """The diagonal entry, the only eigenvalue."""
        return float(self.column[0])

    def spectral_radius(self) -> float:
        """Spectral radius: ``|column[0]|`` exactly (triangular with constant diagonal)."""
        return abs(self.t0)

    @classmethod
    def identity(cls, N: int) -> CausalToeplitz:
        N = as_int(N, "N", minimum=1)
        col = np.zeros(N)
        col[0] = 1.0
        return cls(col, realization=Realization(np.zeros((0, 0)), np.zeros((0, 1)),
                                                np.zeros((1, 0)), 1.0))

    def __repr__(self) -> str:
        head = np.array2string(self.column[:4], precision=4)
        real = f", order-{self.realization.order} realization" if self.realization else ""
        return f"CausalToeplitz(N={self.N}, column={head}{'...' if self.N > 4 else ''}{real})"

    # -- algebra -----------------------------------------------------------------------
    def _check_same_N(self, other: CausalToeplitz, what: str) -> None:
        if other.N != self.N:
            raise DimensionError(f"cannot {what} operators of sizes N={self.N} and N={other.N}")

    def __add__(self, other):
        if isinstance(other, numbers.Real):
            return self + CausalToeplitz.identity(self.N) * float(other)
        if isinstance(other, CausalToeplitz):
            self._check_same_N(other, "add")
            real = None
            if self.realization is not None and other.realization is not None:
                real = self.realization + other.realization
            return CausalToeplitz(self.column + other.column, realization=real, _trusted=True)
        if isinstance(other, (Toeplitz, LinearOperator)):
            return aslinearoperator(self) + aslinearoperator(other)
        return NotImplemented

    def __sub__(self, other):
        if isinstance(other, numbers.Real):
            return self + (-float(other))
        if isinstance(other, CausalToeplitz):
            return self + (-other)
        if isinstance(other, (Toeplitz, LinearOperator)):
            return aslinearoperator(self) - aslinearoperator(other)
        return NotImplemented

    def _data(self) -> np.ndarray:
        return self.column

    def _rebuild(self, data, realization) -> CausalToeplitz:
        return CausalToeplitz(data, realization=realization, _trusted=True)

    def __matmul__(self, other):
        if isinstance(other, CausalToeplitz):
            self._check_same_N(other, "multiply")
            real = None
            if self.realization is not None and other.realization is not None:
                real = self.realization @ other.realization
            return CausalToeplitz(block_convolve(self._H, other._H, self.N)[:, 0, 0],
                                  realization=real, _trusted=True)
        if isinstance(other, (Toeplitz, LinearOperator)):
            return aslinearoperator(self) @ aslinearoperator(other)
        if isinstance(other, np.ndarray) or isinstance(other, (list, tuple)):
            return self.matvec(other)
        return NotImplemented

    def __rmatmul__(self, other):
        if isinstance(other, np.ndarray):
            return self._rmatmul_array(other)
        return NotImplemented

    def inverse(self, *, growth_threshold: float = INVERSE_GROWTH_THRESHOLD) -> CausalToeplitz:
        """Exact inverse, again causal Toeplitz (truncated power series of ``1/c(z)``).

        Raises
        ------
        SingularMarkovError
            If the diagonal ``column[0]`` is zero: the operator is singular.

        Warns
        -----
        InverseGrowthWarning
            If ``max|inverse column| * |column[0]|`` exceeds ``growth_threshold``: the
            filter has zeros outside the unit circle (non-minimum phase, e.g. sampling
            zeros) and its inverse amplifies like a geometric series.
        """
        inv = inverse_markov(self._H, growth_threshold, stacklevel=3)[:, 0, 0]
        real = None
        if self.realization is not None:
            real = self.realization.inverse()
        return CausalToeplitz(inv, realization=real, _trusted=True)

    # -- application -------------------------------------------------------------------
    def _recursion_filters(self):
        if self._filters is False:
            self._filters = recursion_filters(self._breal, [[self.realization]], self._H)
        return self._filters

    def matvec(self, x, *, method: str = "auto") -> np.ndarray:
        """``T @ x`` for ``x`` of shape ``(N,)`` or ``(N, k)``.

        ``method``: ``"auto"`` (recursion for operators with a Schur-stable realization and
        ``N >= RECURSION_MIN_N``, else convolution), ``"convolution"``, ``"recursion"``
        (raises if no verified recursion exists, e.g. for an unstable realization) or
        ``"dense"`` (the reference). The ``1 x 1`` case of
        :func:`~liftedilc.operators.convolution.apply`.
        """
        x = as_signal(x, "x", self.N)
        return apply(self._H, x[:, None], method, self._recursion_filters,
                     dense=self.to_dense, realization=self._breal)[:, 0]

    def rmatvec(self, x, *, method: str = "auto") -> np.ndarray:
        """``T.T @ x``: for Toeplitz ``T``, ``T^T = J T J`` with ``J`` the flip."""
        x = as_signal(x, "x", self.N)
        return apply(self._H, x[:, None], method, self._recursion_filters, transpose=True,
                     dense=self.to_dense, realization=self._breal)[:, 0]

    def transpose(self) -> Toeplitz:
        """``T^T``, an anti-causal (upper-triangular) two-sided Toeplitz operator."""
        return Toeplitz.from_taps(self.column[::-1], lead=self.N - 1, N=self.N)

    @property
    def T(self) -> Toeplitz:
        return self.transpose()

    def to_dense(self) -> np.ndarray:
        """The N x N lower-triangular matrix."""
        N = self.N
        idx = np.arange(N)
        diff = idx[:, None] - idx[None, :]
        out = np.where(diff >= 0, self.column[np.clip(diff, 0, N - 1)], 0.0)
        return out


#: Relative tolerance of the check that a realization reproduces the first column it is
#: attached to (over its first ``2 n + 2`` samples, relative to their maximum): the block
#: check's, :data:`~liftedilc.operators.statespace.BLOCK_REALIZATION_RTOL`.
REALIZATION_RTOL = BLOCK_REALIZATION_RTOL


def _check_realization(column: np.ndarray, real: Realization) -> None:
    check_block_realization(column[:, None, None], real.as_block(), what="the column")


class Toeplitz:
    """Two-sided banded Toeplitz operator ``T[i, j] = f[i - j]`` on N samples.

    The filter ``y[i] = sum_k f[k] u[i - k]`` has taps ``f[-lead], ..., f[lag]``;
    ``lead`` taps act on future samples (non-causal), so near the end of a trial they are
    truncated by the trial boundary exactly as the matrix shows.

    Parameters
    ----------
    taps : array_like
        ``taps[j] = f[j - lead]``, from the most anti-causal tap to the most causal one.
    lead : int
        Number of non-causal taps (offsets ``-lead .. -1``).
    N : int
        Trial length.

    Raises
    ------
    DimensionError, NonFiniteError
        ``taps`` is not a finite non-empty vector.
    ParameterError
        ``lead < 0`` or ``N < 1``.

    Examples
    --------
    >>> from liftedilc import Toeplitz
    >>> Q = Toeplitz.from_taps([0.25, 0.5, 0.25], lead=1, N=4)  # zero-phase smoother
    >>> Q.to_dense()
    array([[0.5 , 0.25, 0.  , 0.  ],
           [0.25, 0.5 , 0.25, 0.  ],
           [0.  , 0.25, 0.5 , 0.25],
           [0.  , 0.  , 0.25, 0.5 ]])
    """

    __array_priority__ = 1000

    # -- the LiftedOperator protocol (liftedilc.operators.base) --------------------------
    kind = "toeplitz"
    blocks = (1, 1)
    is_toeplitz = True
    realization = None

    def __init__(self, taps, lead: int, N: int):
        self.taps = as_vector(taps, "taps")
        self.taps.setflags(write=False)
        self.lead = as_int(lead, "lead", minimum=0)
        self._N = as_int(N, "N", minimum=1)

    @classmethod
    def from_taps(cls, taps, lead: int, N: int) -> Toeplitz:
        return cls(taps, lead, N)

    @classmethod
    def from_causal(cls, T: CausalToeplitz) -> Toeplitz:
        return cls(T.column, 0, T.N)

    @property
    def N(self) -> int:
        return self._N

    @property
    def shape(self) -> tuple[int, int]:
        return (self._N, self._N)

    @property
    def dtype(self):
        return self.taps.dtype

    @property
    def lag(self) -> int:
        return len(self.taps) - 1 - self.lead

    @property
    def is_lower_triangular(self) -> bool:
        return self.lead == 0 or not np.any(self.taps[:self.lead])

    def toeplitz_taps(self) -> tuple[np.ndarray, int]:
        """``(taps, lead)`` with ``taps[j] = f[j - lead]``."""
        return self.taps, self.lead

    def symbol(self, omega) -> np.ndarray:
        """``sum_k f_k e^{-jkw}`` of the band at ``omega`` (rad/sample)."""
        return fir_frequency_response(self.taps, self.lead, omega)

    def record_data(self) -> dict:
        return {"taps": np.asarray(self.taps, float), "lead": int(self.lead)}

    def tap(self, k: int) -> float:
        """Coefficient ``f[k]`` (zero outside the band)."""
        j = k + self.lead
        return float(self.taps[j]) if 0 <= j < len(self.taps) else 0.0

    def __repr__(self) -> str:
        return f"Toeplitz(N={self.N}, lead={self.lead}, lag={self.lag})"

    def matvec(self, x) -> np.ndarray:
        x = as_signal(x, "x", self.N)
        if x.ndim == 1:
            full = sig.convolve(self.taps, x, method="auto")
        else:
            full = sig.fftconvolve(self.taps[:, None], x, axes=0)
        # full[n] = sum_j taps[n - j] x[j] and taps index = (i - j) + lead.
        out = full[self.lead:self.lead + self.N]
        if out.shape[0] < self.N:  # band shorter than the trial on the causal side
            pad = np.zeros((self.N - out.shape[0],) + out.shape[1:])
            out = np.concatenate([out, pad])
        return out

    def rmatvec(self, x) -> np.ndarray:
        return self.transpose().matvec(x)

    def transpose(self) -> Toeplitz:
        return Toeplitz(self.taps[::-1], self.lag, self.N)

    @property
    def T(self) -> Toeplitz:
        return self.transpose()

    def __matmul__(self, other):
        if isinstance(other, (np.ndarray, list, tuple)):
            return self.matvec(other)
        if isinstance(other, (CausalToeplitz, Toeplitz, LinearOperator)):
            return aslinearoperator(self) @ aslinearoperator(other)
        return NotImplemented

    def __add__(self, other):
        if isinstance(other, (CausalToeplitz, Toeplitz, LinearOperator)):
            return aslinearoperator(self) + aslinearoperator(other)
        return NotImplemented

    def __sub__(self, other):
        if isinstance(other, (CausalToeplitz, Toeplitz, LinearOperator)):
            return aslinearoperator(self) - aslinearoperator(other)
        return NotImplemented

    def to_dense(self) -> np.ndarray:
        N = self.N
        idx = np.arange(N)
        diff = idx[:, None] - idx[None, :] + self.lead
        ok = (diff >= 0) & (diff < len(self.taps))
        return np.where(ok, self.taps[np.clip(diff, 0, len(self.taps) - 1)], 0.0)

    def aslinearoperator(self) -> LinearOperator:
        return aslinearoperator(self)


def aslinearoperator(T) -> LinearOperator:
    """Wrap a liftedilc operator, a dense array or a LinearOperator as a LinearOperator.

    Compositions (``@``, ``+``, scalar ``*``) of the results stay lazy: each matvec runs
    the structured matvecs of the pieces.

    Parameters
    ----------
    T : CausalToeplitz, Toeplitz, numpy.ndarray or scipy.sparse.linalg.LinearOperator
        The operator (a ``LinearOperator`` is returned unchanged).

    Returns
    -------
    scipy.sparse.linalg.LinearOperator
        Square for Toeplitz operators, with ``matvec``/``rmatvec`` the operator's own.

    Raises
    ------
    SystemTypeError
        ``T`` is of another type (e.g. a block operator).
    NonFiniteError
        An array with NaN or infinity.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators import CausalToeplitz, aslinearoperator
    >>> G = aslinearoperator(CausalToeplitz([1.0, 0.5]))
    >>> (G @ G).matvec(np.array([1.0, 0.0]))         # G^2 e_0 = [1, 2 * 0.5]
    array([1., 1.])
    """
    if isinstance(T, LinearOperator):
        return T
    if isinstance(T, (CausalToeplitz, Toeplitz)):
        N = T.N
        return LinearOperator((N, N), matvec=T.matvec, rmatvec=T.rmatvec,
                              matmat=T.matvec, rmatmat=T.rmatvec, dtype=float)
    if isinstance(T, np.ndarray):
        check_finite(T, "operator")
        return _sp_aslinearoperator(T)
    raise SystemTypeError(
        f"expected a CausalToeplitz, Toeplitz, ndarray or LinearOperator, got "
        f"{type(T).__name__}")


def to_dense(T) -> np.ndarray:
    """Dense matrix of any operator accepted by :func:`aslinearoperator`.

    Parameters
    ----------
    T : CausalToeplitz, Toeplitz, numpy.ndarray or scipy.sparse.linalg.LinearOperator
        The operator; a ``LinearOperator`` is densified by applying it to the identity.

    Returns
    -------
    numpy.ndarray of float
        The ``rows x columns`` matrix.

    Raises
    ------
    SystemTypeError
        ``T`` is of another type (a block operator has its own ``to_dense()`` method).

    Examples
    --------
    >>> from liftedilc.operators import Toeplitz, to_dense
    >>> to_dense(Toeplitz([0.25, 0.5, 0.25], lead=1, N=3))   # zero-phase 3-tap smoother
    array([[0.5 , 0.25, 0.  ],
           [0.25, 0.5 , 0.25],
           [0.  , 0.25, 0.5 ]])
    """
    if isinstance(T, np.ndarray):
        return np.asarray(T, dtype=float)
    if isinstance(T, (CausalToeplitz, Toeplitz)):
        return T.to_dense()
    lin = aslinearoperator(T)
    return np.asarray(lin.matmat(np.eye(lin.shape[1])), dtype=float)
