"""The one interface of lifted operators: :class:`LiftedOperator` and :func:`as_operator`.

Every consumer (certificates, synthesis, plots, trial maps) talks to a trial map through
this protocol and asks it what it *can* do, never what class it is:

=====================  ===================================================================
``shape``              ``(rows, columns)``; ``N`` samples per channel; ``blocks = (p, m)``
                       output and input channels (``(1, 1)`` for SISO; a block operator
                       has ``shape = (N p, N m)``, time-major ordering
                       ``[y(1) all outputs, y(2) all outputs, ...]``).
``matvec``/``rmatvec`` ``T x`` and ``T^T x`` on stacked trial vectors.
``to_dense()``         the dense matrix, the reference every structured path is tested with.
``is_toeplitz``        True when ``T`` is a finite section of a (block) Laurent operator:
                       then ``toeplitz_taps()`` gives its taps ``f[-lead..lag]`` (``p x m``
                       blocks for MIMO) and ``symbol(w)`` its response on the unit circle.
``is_lower_triangular`` causal: every eigenvalue is a diagonal (block) entry.
``realization``        a discrete state-space model whose impulse response is the
                       operator's column (or ``None``): enables N-independent bounds.
``kind``               the record tag in certificates (``"causal_toeplitz"``,
                       ``"toeplitz"``, ``"dense"``, ``"linear_operator"``).
``record_data()``      the data that regenerates the operator (``None`` when it cannot be
                       stored, as for an opaque matrix-free operator).
=====================  ===================================================================

:class:`~liftedilc.operators.toeplitz.CausalToeplitz` and
:class:`~liftedilc.operators.toeplitz.Toeplitz` implement it directly; dense arrays are
wrapped as :class:`DenseOperator`, scipy ``LinearOperator`` objects as
:class:`MatrixFreeOperator` (whose matvec results are checked to be real and of the right
shape, because a densification silently drops an imaginary part).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np
from scipy.sparse.linalg import LinearOperator

from liftedilc._validate import as_matrix
from liftedilc.errors import DimensionError, NonFiniteError, SystemTypeError


@runtime_checkable
class LiftedOperator(Protocol):
    """Protocol of a lifted operator on one trial (see the module docs).

    A structural check (``isinstance(T, LiftedOperator)``): any object with these members
    is a lifted operator; nothing needs to subclass it.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators import CausalToeplitz, LiftedOperator
    >>> isinstance(CausalToeplitz([1.0, 0.5]), LiftedOperator)
    True
    >>> isinstance(np.eye(2), LiftedOperator)        # wrap arrays with as_operator
    False
    """

    kind: str

    @property
    def shape(self) -> tuple[int, int]: ...

    @property
    def N(self) -> int: ...

    @property
    def blocks(self) -> tuple[int, int]: ...

    @property
    def is_toeplitz(self) -> bool: ...

    @property
    def is_lower_triangular(self) -> bool: ...

    @property
    def realization(self) -> Any: ...

    def matvec(self, x) -> np.ndarray: ...

    def rmatvec(self, x) -> np.ndarray: ...

    def to_dense(self) -> np.ndarray: ...

    def record_data(self) -> dict | None: ...


class _Wrapper:
    """Shape, samples and channel counts of a wrapped matrix or LinearOperator."""

    _blocks: tuple[int, int]

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(int(s) for s in self._wrapped.shape)

    @property
    def N(self) -> int:
        return self.shape[0] // self._blocks[0]

    @property
    def blocks(self) -> tuple[int, int]:
        return self._blocks


class DenseOperator(_Wrapper):
    """A dense (square or rectangular) matrix behind the :class:`LiftedOperator` protocol.

    Parameters
    ----------
    matrix : array_like, shape (N p, N m)
        The operator's matrix (copied and frozen: the caller's array is not touched).
    blocks : tuple of int
        ``(p, m)`` output and input channels, keyword-only; ``(1, 1)`` for SISO.

    Raises
    ------
    DimensionError
        ``matrix`` is not 2-D, or ``blocks`` does not divide its shape into ``N x N``
        blocks.
    NonFiniteError
        ``matrix`` contains NaN or infinity.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators import as_operator
    >>> op = as_operator(np.array([[1.0, 0.0], [2.0, 3.0]]))
    >>> op.kind, op.N, op.is_lower_triangular, op.matvec(np.ones(2)).tolist()
    ('dense', 2, True, [1.0, 5.0])
    """

    kind = "dense"
    is_toeplitz = False
    realization = None
    __array_priority__ = 1000

    def __init__(self, matrix, *, blocks: tuple[int, int] = (1, 1)):
        # A copy, so that freezing it does not touch the caller's array.
        self.matrix = np.array(as_matrix(matrix, "T"))
        self.matrix.setflags(write=False)
        self._blocks = _check_blocks(blocks, self.matrix.shape)

    @property
    def _wrapped(self):
        return self.matrix

    @property
    def dtype(self):
        return self.matrix.dtype

    @property
    def is_lower_triangular(self) -> bool:
        return bool(self.shape[0] == self.shape[1] and not np.any(np.triu(self.matrix, 1)))

    def matvec(self, x) -> np.ndarray:
        return self.matrix @ np.asarray(x, dtype=float)

    def rmatvec(self, x) -> np.ndarray:
        return self.matrix.T @ np.asarray(x, dtype=float)

    def to_dense(self) -> np.ndarray:
        return np.array(self.matrix)

    def record_data(self) -> dict:
        return {"matrix": np.asarray(self.matrix, dtype=float)}

    def __matmul__(self, x):
        return self.matvec(x)

    def __repr__(self) -> str:
        return f"DenseOperator(shape={self.shape})"


class MatrixFreeOperator(_Wrapper):
    """A scipy ``LinearOperator`` behind the :class:`LiftedOperator` protocol.

    Every matvec result is checked: real, finite and of the right length. An operator
    without an adjoint raises :class:`~liftedilc.errors.SystemTypeError` from ``rmatvec``
    naming what is missing.

    Parameters
    ----------
    T : scipy.sparse.linalg.LinearOperator
        A real operator of shape ``(N p, N m)``.
    blocks : tuple of int
        ``(p, m)`` output and input channels, keyword-only; ``(1, 1)`` for SISO.

    Raises
    ------
    SystemTypeError
        ``T`` has a complex dtype; later, a matvec that returns complex values or an
        ``rmatvec`` on an operator without an adjoint.
    DimensionError
        ``blocks`` does not divide the shape; later, a matvec of the wrong length.
    NonFiniteError
        A matvec returns NaN or infinity.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.sparse.linalg import LinearOperator
    >>> from liftedilc.operators import MatrixFreeOperator
    >>> running_sum = LinearOperator((3, 3), matvec=np.cumsum,
    ...                              rmatvec=lambda x: np.cumsum(x[::-1])[::-1])
    >>> op = MatrixFreeOperator(running_sum)
    >>> op.kind, op.matvec(np.ones(3)).tolist()
    ('linear_operator', [1.0, 2.0, 3.0])
    >>> op.to_dense()                                # lower-triangular ones
    array([[1., 0., 0.],
           [1., 1., 0.],
           [1., 1., 1.]])
    """

    kind = "linear_operator"
    is_toeplitz = False
    is_lower_triangular = False
    realization = None
    __array_priority__ = 1000

    def __init__(self, T: LinearOperator, *, blocks: tuple[int, int] = (1, 1)):
        if np.issubdtype(np.dtype(T.dtype), np.complexfloating):
            raise SystemTypeError(f"T must be a real operator, got dtype {T.dtype}")
        self.op = T
        self._blocks = _check_blocks(blocks, T.shape)

    @property
    def _wrapped(self):
        return self.op

    @property
    def dtype(self):
        return np.dtype(float)

    def _checked(self, y, n: int, what: str) -> np.ndarray:
        y = np.asarray(y)
        if np.iscomplexobj(y):
            if np.any(np.imag(y) != 0):
                raise SystemTypeError(
                    f"the operator's {what} returned complex values (max |imag| = "
                    f"{float(np.max(np.abs(np.imag(y)))):.3g}): a real trial map is required")
            y = np.real(y)
        y = np.asarray(y, dtype=float)
        if y.shape[0] != n:
            raise DimensionError(f"the operator's {what} returned {y.shape[0]} rows, "
                                 f"expected {n}")
        if not np.all(np.isfinite(y)):
            raise NonFiniteError(f"the operator's {what} returned non-finite values")
        return y

    def _call(self, f, x, what: str):
        try:
            return f(x)
        except ValueError as exc:  # scipy reshapes a wrongly sized result and raises
            raise DimensionError(f"the operator's {what} failed on a vector of "
                                 f"{x.shape[0]} samples: {exc}") from exc

    def matvec(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        y = self._call(self.op.matmat if x.ndim == 2 else self.op.matvec, x, "matvec")
        y = self._checked(y, self.shape[0], "matvec")
        return y.reshape(-1) if x.ndim == 1 else y

    def rmatvec(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        try:
            y = self._call(self.op.rmatmat if x.ndim == 2 else self.op.rmatvec, x, "rmatvec")
        except NotImplementedError as exc:
            raise SystemTypeError(
                "the LinearOperator has no rmatvec (adjoint); give rmatvec=, or a dense "
                "or Toeplitz operator") from exc
        y = self._checked(y, self.shape[1], "rmatvec")
        return y.reshape(-1) if x.ndim == 1 else y

    def to_dense(self) -> np.ndarray:
        return self.matvec(np.eye(self.shape[1]))

    def record_data(self) -> None:
        return None

    def __matmul__(self, x):
        return self.matvec(x)

    def __repr__(self) -> str:
        return f"MatrixFreeOperator(shape={self.shape})"


def _check_blocks(blocks, shape) -> tuple[int, int]:
    try:
        p, m = (int(b) for b in blocks)
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"blocks must be a pair of channel counts, got {blocks!r}") from exc
    if p < 1 or m < 1 or shape[0] % p or shape[1] % m or shape[0] // p != shape[1] // m:
        raise DimensionError(f"blocks {blocks!r} do not divide the shape {tuple(shape)} into "
                             "N x N blocks")
    return (p, m)


def as_operator(T) -> LiftedOperator:
    """``T`` behind the :class:`LiftedOperator` protocol.

    Operators that implement it are returned unchanged; 2-D arrays (and nested lists)
    become :class:`DenseOperator`, scipy ``LinearOperator`` objects
    :class:`MatrixFreeOperator`.

    Parameters
    ----------
    T : LiftedOperator, array_like or scipy.sparse.linalg.LinearOperator
        The trial map.

    Returns
    -------
    LiftedOperator
        ``T`` itself, a :class:`DenseOperator` or a :class:`MatrixFreeOperator`.

    Raises
    ------
    SystemTypeError
        For anything else (the message names the type).
    DimensionError, NonFiniteError
        An array that is not 2-D or not finite.

    Examples
    --------
    >>> from liftedilc.operators import CausalToeplitz, as_operator
    >>> op = as_operator([[2.0, 0.0], [1.0, 2.0]])
    >>> op, float(op.to_dense().sum())
    (DenseOperator(shape=(2, 2)), 5.0)
    >>> G = CausalToeplitz([2.0, 1.0])
    >>> as_operator(G) is G                          # already a lifted operator
    True
    """
    if isinstance(T, LiftedOperator):
        return T
    if isinstance(T, LinearOperator):
        return MatrixFreeOperator(T)
    if isinstance(T, (np.ndarray, list, tuple)):
        return DenseOperator(np.asarray(T, dtype=float) if not isinstance(T, np.ndarray) else T)
    raise SystemTypeError(
        "T must be a lifted operator (CausalToeplitz, Toeplitz), a 2-D array or a scipy "
        f"LinearOperator, got {type(T).__name__}")


__all__ = ["LiftedOperator", "DenseOperator", "MatrixFreeOperator", "as_operator"]
