"""Operator algebra shared by the learning laws (private).

Laws receive operators of any kind that :func:`~liftedilc.operators.base.as_operator`
accepts and ask them for capabilities: causal Toeplitz operators (``is_toeplitz`` and
``is_lower_triangular``) stay in the exact causal algebra, raw arrays stay dense, and
everything else composes lazily as a scipy ``LinearOperator``.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse.linalg import LinearOperator

from liftedilc.errors import DimensionError
from liftedilc.operators.base import as_operator
from liftedilc.operators.toeplitz import CausalToeplitz


def shape_of(x) -> tuple[int, int]:
    """``(rows, columns)`` of an operator, array or ``LinearOperator``."""
    if isinstance(x, LinearOperator):
        return tuple(int(s) for s in x.shape)
    return as_operator(x).shape


def check_square(x, N: int, name: str, what: str = "") -> None:
    """Raise :class:`DimensionError` unless ``x`` is ``N x N``."""
    shape = shape_of(x)
    if shape != (N, N):
        raise DimensionError(f"{name} must be {N} x {N}{what}, got {shape[0]} x {shape[1]}")


def as_causal(x) -> CausalToeplitz | None:
    """``x`` as a :class:`CausalToeplitz` when it is a causal Toeplitz operator, else None.

    Asked by capability, so that any operator with ``is_toeplitz`` and
    ``is_lower_triangular`` (and its ``realization``) joins the exact causal algebra.
    """
    if isinstance(x, (np.ndarray, LinearOperator)):
        return None
    op = as_operator(x)
    if not (op.is_toeplitz and op.is_lower_triangular) or op.shape[0] != op.shape[1]:
        return None
    if op.blocks != (1, 1):
        return None
    if isinstance(op, CausalToeplitz):
        return op
    taps, lead = op.toeplitz_taps()
    col = np.zeros(op.N)
    c = np.asarray(taps, dtype=float)[lead: lead + op.N]
    col[: c.size] = c
    # The realization is the operator's own: it was checked (or built exactly by the
    # algebra, where columns may cancel to rounding level) when that operator was made.
    return CausalToeplitz(col, realization=op.realization, _trusted=True)


def linop(x) -> LinearOperator:
    """``x`` as a scipy ``LinearOperator`` (compositions of the results stay lazy)."""
    if isinstance(x, LinearOperator):
        return x
    if isinstance(x, np.ndarray):
        return _dense_linop(np.asarray(x, dtype=float))
    op = as_operator(x)
    return LinearOperator(op.shape, matvec=op.matvec, rmatvec=op.rmatvec, matmat=op.matvec,
                          rmatmat=op.rmatvec, dtype=float)


def _dense_linop(M: np.ndarray) -> LinearOperator:
    from scipy.sparse.linalg import aslinearoperator

    return aslinearoperator(M)


def dense(x) -> np.ndarray:
    """The dense matrix of an operator, array or ``LinearOperator``."""
    if isinstance(x, np.ndarray):
        return np.asarray(x, dtype=float)
    if isinstance(x, LinearOperator):
        return np.asarray(x.matmat(np.eye(x.shape[1])), dtype=float)
    return as_operator(x).to_dense()


def apply(x, v) -> np.ndarray:
    """``x v`` for any operator kind, as a 1-D array."""
    if isinstance(x, np.ndarray):
        return x @ v
    if isinstance(x, LinearOperator):
        return np.asarray(x.matvec(v)).ravel()
    return np.asarray(as_operator(x).matvec(v)).ravel()


def identity_minus_product(A, B):
    """``I - A B`` for square operators: causal Toeplitz, dense or lazy (see module docs)."""
    N = shape_of(A)[0]
    Ac, Bc = as_causal(A), as_causal(B)
    if Ac is not None and Bc is not None:
        return CausalToeplitz.identity(N) - Ac @ Bc
    if isinstance(A, np.ndarray) or isinstance(B, np.ndarray):
        return np.eye(N) - dense(A) @ dense(B)
    return linop(CausalToeplitz.identity(N)) - linop(A) @ linop(B)


def compose(S, T):
    """``S T`` where ``S`` is causal Toeplitz: causal, dense or lazy like ``T``."""
    Sc = as_causal(S)
    Tc = as_causal(T)
    if Sc is not None and Tc is not None:
        return Sc @ Tc
    if isinstance(T, np.ndarray):
        return dense(S) @ T
    return linop(S) @ linop(T)


def jsonable(obj):
    """Arrays and numpy scalars as lists and floats, recursively (for ``record()``)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return np.asarray(obj, dtype=float).tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def operator_record(x) -> dict:
    """``{"kind", "shape", "data"}`` of an operator (``data`` ``None`` when not storable)."""
    if isinstance(x, LinearOperator):
        return {"kind": "linear_operator", "shape": list(x.shape), "data": None}
    op = as_operator(x)
    return {"kind": op.kind, "shape": list(op.shape), "data": jsonable(op.record_data())}


def system_record(sys) -> dict | None:
    """A discrete python-control system as ``{"A", "B", "C", "D", "dt"}`` (or ``None``)."""
    if sys is None:
        return None
    return {"A": jsonable(np.asarray(sys.A, float)), "B": jsonable(np.asarray(sys.B, float)),
            "C": jsonable(np.asarray(sys.C, float)), "D": jsonable(np.asarray(sys.D, float)),
            "dt": float(sys.dt)}
