"""What the certificates ask of a trial map, through the operator protocol only.

Every routine of :mod:`liftedilc.certification` takes its operator through
:func:`square_operator` and then asks capabilities (``is_toeplitz``, ``toeplitz_taps()``,
``is_lower_triangular``, ``realization``), never the class: a new operator that implements
:class:`~liftedilc.operators.base.LiftedOperator` is certified without changes here.
"""

from __future__ import annotations

import contextlib
import contextvars
import math

import numpy as np
import scipy.fft
import scipy.signal as sig

from liftedilc.errors import DimensionError, ParameterError
from liftedilc.laws._qmap import q_filtered_from_record as _q_filtered_from_record
from liftedilc.operators.base import DenseOperator, LiftedOperator, as_operator


def square_operator(T) -> LiftedOperator:
    """``T`` behind the protocol, checked to be square with at least one row.

    Raises
    ------
    SystemTypeError
        For an object that is no operator, or a complex one.
    DimensionError
        For a non-square or empty operator.
    """
    shape = getattr(T, "shape", None)
    if shape is not None and len(shape) == 2 and shape[0] != shape[1]:
        # Before wrapping: the wrapper would complain about channel blocks instead.
        raise DimensionError(f"T must be square, got shape {tuple(shape)}")
    op = as_operator(T)
    matrix = held_matrix(op)
    if matrix is not None and not matrix.flags.c_contiguous and isinstance(op, DenseOperator):
        # LAPACK and BLAS round differently on a Fortran-ordered copy (1 ulp in the dense
        # SVD, measured): one layout, so that verification recomputes the same numbers.
        op = DenseOperator(np.ascontiguousarray(matrix), blocks=tuple(op.blocks))
    rows, cols = op.shape
    if rows != cols:
        raise DimensionError(f"T must be square, got shape {op.shape}")
    if rows == 0:
        raise DimensionError("T must have at least one row (N >= 1), got shape (0, 0)")
    return op


#: How a composite map's (a Q-filtered law's ``Q (I - L P G)``) dense matrix and matvec
#: rounding allowance are computed. ``"window"``, for new certificates: the dense matrix
#: with the plant's section formed from its column (exact; ``to_dense_sections()``) and the
#: allowance's scale from the window's taps (``window_scale()``: their l1 norms).
#: ``"taps"``, for the certificates written before (they record no ``composite_route``):
#: the matvec of the identity (``to_dense()``) and ``tap_scale()`` (the whole symbol's: the
#: filter's closed-form taps and the extended plant). Both allowances bound every
#: intermediate norm of the window's matvec; verification recomputes with the recorded
#: route (:func:`composite_route`), because a dense tolerance ``upper - s_1`` is compared to
#: ``VERIFY_RTOL`` and one ulp of ``s_1`` can be 1e-6 of it.
COMPOSITE_ROUTES = ("window", "taps")

_COMPOSITE_ROUTE: contextvars.ContextVar[str] = contextvars.ContextVar(
    "composite_route", default="window")


@contextlib.contextmanager
def composite_route(route: str):
    """Compute a composite map's dense matrix and allowance by ``route`` (one of
    :data:`COMPOSITE_ROUTES`) inside the block (verification of a certificate written with
    it)."""
    if route not in COMPOSITE_ROUTES:
        raise ParameterError(f"composite_route must be one of {COMPOSITE_ROUTES}, got "
                             f"{route!r}")
    token = _COMPOSITE_ROUTE.set(route)
    try:
        yield
    finally:
        _COMPOSITE_ROUTE.reset(token)


def recorded_composite_route(op) -> str | None:
    """The route a new certificate of ``op`` records (``None``: ``op`` is no composite map
    with a window route, or the ``"taps"`` route of the certificates before the field is in
    force; those record nothing)."""
    inner = getattr(op, "op", op)
    if _COMPOSITE_ROUTE.get() == "window" and callable(getattr(inner, "window_scale", None)):
        return "window"
    return None


def dense_matrix(op) -> np.ndarray:
    """The dense matrix of ``op`` that the dense bound takes: ``to_dense_sections()`` for a
    composite map on the ``"window"`` route (:data:`COMPOSITE_ROUTES`), else
    ``to_dense()``."""
    inner = getattr(op, "op", op)
    if recorded_composite_route(inner) == "window" and callable(
            getattr(inner, "to_dense_sections", None)):
        return inner.to_dense_sections()
    return op.to_dense()


def structured_allowance(op) -> float:
    """Rounding of one computed matvec of a structured composite map, per unit ``||x||``.

    A map that composes filters (``Q (I - L G)``, with ``window_scale()`` or
    ``tap_scale()``) forms ``T x`` from intermediate vectors of size up to ``S ||x||``:
    where ``I - L G`` nearly cancels (an exact-inverse design, ``||T|| ~ 1e-10``), its
    rounding is relative to that scale, not to ``||T x||``. The allowance of
    ``docs/theory/structured-maps.md``: ``SECTION_ROUNDING_FACTOR (log2 n + taps + 2) eps
    S``, ``S`` by the route (:data:`COMPOSITE_ROUTES`: ``window_scale()`` unless a
    verification asks for the route of before). Zero for other operators (their matvec
    allowances are stated where they are used).
    """
    from .tolerances import SECTION_ROUNDING_FACTOR

    inner = getattr(op, "op", op)         # a MatrixFreeOperator holds the map as ``op``
    scale = getattr(inner, "tap_scale", None)
    if not callable(scale):
        return 0.0
    if recorded_composite_route(inner) == "window":
        scale = inner.window_scale
    n = int(inner.shape[0])
    taps = int(np.shape(getattr(inner, "taps", ()))[0]) if hasattr(inner, "taps") else 0
    return SECTION_ROUNDING_FACTOR * (math.log2(2 * n + 2) + taps + 2) * \
        float(np.finfo(float).eps) * float(scale())


def q_filtered_from_record(rec, data):
    """The structured Q-filtered map of a certificate's ``operator`` section (kind
    ``q_filtered_map``: learning taps, lead, the plant's and the forward filter's columns
    and realizations; :meth:`~liftedilc.laws._qmap.QFilteredMap.record_data`)."""
    return _q_filtered_from_record(rec, data)


def scalar_toeplitz(op) -> bool:
    """A single-channel Toeplitz operator (the frequency-domain bounds are scalar)."""
    return bool(op.is_toeplitz) and tuple(op.blocks) == (1, 1)


def band(op) -> tuple[np.ndarray, int]:
    """``(taps, lead)`` of a scalar Toeplitz operator as float arrays."""
    taps, lead = op.toeplitz_taps()
    taps = np.asarray(taps, dtype=float)
    if taps.ndim == 3 and taps.shape[1:] == (1, 1):
        taps = taps[:, 0, 0]            # a single-channel block operator's 1 x 1 blocks
    return taps, int(lead)


def causal_column(op) -> np.ndarray | None:
    """First column of a lower-triangular scalar Toeplitz operator (``None`` otherwise).

    The column is the offsets ``0 .. N-1`` of the band: the impulse response of the causal
    filter on the trial, all that a triangular Toeplitz section depends on.
    """
    if not (scalar_toeplitz(op) and op.is_lower_triangular):
        return None
    taps, lead = band(op)
    N = op.shape[0]
    col = taps[lead:lead + N]
    if col.shape[0] < N:
        col = np.concatenate([col, np.zeros(N - col.shape[0])])
    return col


def block_column(op) -> np.ndarray | None:
    """First block column ``(N, p, p)`` of a square-block lower-triangular block Toeplitz
    operator with ``p > 1`` channels (``None`` otherwise: SISO, rectangular blocks, or no
    block taps).

    Asked through the capabilities only (``is_toeplitz``, ``is_lower_triangular``,
    ``blocks``, ``toeplitz_taps()`` returning ``p x p`` blocks without non-causal taps).
    """
    p, m = (int(b) for b in op.blocks)
    if (p, m) == (1, 1) or p != m or not (op.is_toeplitz and op.is_lower_triangular):
        return None
    taps, lead = op.toeplitz_taps()
    taps = np.asarray(taps, dtype=float)
    if taps.ndim != 3 or int(lead) != 0 or taps.shape[1:] != (p, m):
        return None
    N = op.shape[0] // p
    if taps.shape[0] < N:
        taps = np.concatenate([taps, np.zeros((N - taps.shape[0], p, m))])
    return taps[:N]


def held_matrix(op) -> np.ndarray | None:
    """The matrix an operator stores (a wrapped dense array), else ``None``.

    Dense arrays are cheap to densify at any N; other operators are densified only up to
    a size limit.
    """
    matrix = getattr(op, "matrix", None)
    return matrix if isinstance(matrix, np.ndarray) else None


def _convolve_band(taps: np.ndarray, lead: int, N: int, x: np.ndarray) -> np.ndarray:
    # The rounding allowance of the witnesses (witness._conv_allowance) is derived for
    # this computation, direct or FFT convolution of the taps, so every Toeplitz matvec
    # of the certificates runs it (not, e.g., a state-space recursion of the operator).
    if x.ndim == 1:
        full = sig.convolve(taps, x, method="auto")
    else:
        full = sig.fftconvolve(taps[:, None], x, axes=0)
    out = full[lead:lead + N]
    if out.shape[0] < N:
        out = np.concatenate([out, np.zeros((N - out.shape[0],) + out.shape[1:])])
    return out


def matvec(op, x: np.ndarray) -> np.ndarray:
    """``T x`` (convolution of the taps for Toeplitz operators)."""
    x = np.asarray(x, dtype=float)
    if scalar_toeplitz(op):
        taps, lead = band(op)
        return _convolve_band(taps, lead, op.shape[0], x)
    H = block_column(op)
    if H is not None:
        # The convolution whose rounding witness.block_conv_allowance bounds.
        return block_matvec(H, x)
    return np.asarray(op.matvec(x), dtype=float)


def rmatvec(op, x: np.ndarray) -> np.ndarray:
    """``T^T x``; for Toeplitz ``T``, ``T^T = J T J`` with ``J`` the flip."""
    x = np.asarray(x, dtype=float)
    if scalar_toeplitz(op):
        return matvec(op, x[::-1])[::-1]
    H = block_column(op)
    if H is not None:
        return block_rmatvec(H, x)
    return np.asarray(op.rmatvec(x), dtype=float)


def block_fft_length(N: int, n: int) -> int:
    """FFT length of :func:`block_convolve_checked` (``N`` samples, ``n`` taps)."""
    return scipy.fft.next_fast_len(N + n - 1, real=True)


def block_convolve_checked(H: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``Y[t] = sum_{s<=t} H[t-s] X[s]`` for ``t < N``: ``irfft(sum_j rfft(h_ij) rfft(x_j))``.

    ``H``: ``(n, p, m)`` with ``n <= N``; ``X``: ``(N, m)`` or ``(N, m, k)``; returns
    ``(N, p[, k])``. The computation whose rounding
    :func:`~liftedilc.certification.witness.block_conv_allowance` bounds (one transform
    per channel, the coupling a ``p x m`` product per frequency).
    """
    N = X.shape[0]
    n, p, m = H.shape
    Xr = X.reshape(N, m, -1)
    if n == 1:
        Y = np.einsum("ab,tbc->tac", H[0], Xr)
    else:
        L = block_fft_length(N, n)
        Y = scipy.fft.irfft(scipy.fft.rfft(H, L, axis=0) @ scipy.fft.rfft(Xr, L, axis=0), L,
                            axis=0)[:N]
    return Y.reshape((N, p) + X.shape[2:])


def block_matvec(H: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``T x`` for block taps ``H`` (``(n, p, m)``, ``n <= N``) and ``x`` (``(N m[, k])``)."""
    _, p, m = H.shape
    N = x.shape[0] // m
    X = x.reshape((N, m) + x.shape[1:])
    return block_convolve_checked(H, X).reshape((N * p,) + x.shape[1:])


def block_rmatvec(H: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``T^T y``: the time-flipped convolution with the transposed blocks."""
    _, p, m = H.shape
    N = y.shape[0] // p
    Y = y.reshape((N, p) + y.shape[1:])[::-1]
    X = block_convolve_checked(np.swapaxes(H, 1, 2), np.ascontiguousarray(Y))[::-1]
    return np.ascontiguousarray(X).reshape((N * m,) + y.shape[1:])


# -- number checks by cause (a number out of range is a ParameterError) -------------------
def factor_at_least_one(value, name: str) -> float:
    """A safety factor: a finite number ``>= 1`` (below 1 a bound becomes an estimate)."""
    if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value)
                                       and value >= 1.0):
        raise ParameterError(f"{name} must be a finite number >= 1, got {value!r}")
    return float(value)


# -- scaling by powers of two (exact) before norms ---------------------------------------
#: Entries outside ``[2^-SAFE_EXPONENT, 2^SAFE_EXPONENT]`` (in magnitude) are scaled by a
#: power of two before a 2-norm: their squares would under- or overflow (|x| >~ 1e154).
SAFE_EXPONENT = 300


def pow2_exponent(x: np.ndarray) -> int:
    """``e`` with ``max |x| 2^-e`` in ``[1/2, 1)`` when ``x`` needs scaling, else 0."""
    return pow2_exponent_of_max(float(np.max(np.abs(x))) if np.size(x) else 0.0)


def pow2_exponent_of_max(m: float) -> int:
    """:func:`pow2_exponent` from ``m = max |x|`` (when the caller has ``|x|``)."""
    if m == 0.0 or not math.isfinite(m) or 2.0**-SAFE_EXPONENT < m < 2.0**SAFE_EXPONENT:
        return 0
    return math.frexp(m)[1]


def norm2(x) -> float:
    """2-norm (Frobenius norm for a matrix) without overflow or underflow of the squares."""
    x = np.asarray(x, dtype=float)
    e = pow2_exponent(x)
    if e == 0:
        return float(np.linalg.norm(x))
    return math.ldexp(float(np.linalg.norm(np.ldexp(x, -e))), e)
