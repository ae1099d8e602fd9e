"""The output limits of :func:`~liftedilc.laws.constrained.project_input` as QP rows.

An output limit bounds ``y = offset + M x`` (``|y| <= max``) and its first difference
(``|y(t) - y(t - 1)| <= rate_max``, ``y(-1) = previous``). When ``M`` is a lifted causal
Toeplitz operator with a realization, ``M z`` enters the QP by its state recursion (O(n)
sparse rows, not n^2 dense ones), and every limit on a map with the same ``(A, B)`` shares
one state trajectory (the bearing's voltage and coil current are outputs of one loop).

The rate rows are the first difference of that recursion's output. Measured on the
bearing's 1005-sample window (``benchmarks/bench_slew_projection.py``), this solves the
slew projection (after the polish, the dense rows' solution to 3e-14 of the step), while
the realization of ``(1 - z^-1) M`` with one more state (the previous output) did not solve
(Clarabel: 'optimal_inaccurate', 0.7-1.06 relative violation): its balanced states span
~1e-6 to 1, with ``C ~ 1e8``, where the plain map's are balanced by its own ``A``.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from liftedilc._validate import check_finite
from liftedilc.errors import DimensionError, SystemTypeError
from liftedilc.operators.base import as_operator

from .norm_optimal import _balanced

#: ``id(operator) -> (operator, n, M, realization)`` of the last lifted output maps made
#: dense: a constrained run projects onto the same maps every trial (the operator is held,
#: so its id stays its own; ``M`` is read-only).
_DENSE_CACHE: dict = {}
_DENSE_CACHE_SIZE = 8


def _output_map(output_map, n: int) -> tuple[np.ndarray, tuple | None]:
    """The dense map, and a balanced realization when it is a causal Toeplitz section."""
    hit = _DENSE_CACHE.get(id(output_map))
    if hit is not None and hit[0] is output_map and hit[1] == n:
        return hit[2], hit[3]
    M, real = _output_map_uncached(output_map, n)
    if not isinstance(output_map, (np.ndarray, list, tuple)):
        M.setflags(write=False)
        if len(_DENSE_CACHE) >= _DENSE_CACHE_SIZE:
            _DENSE_CACHE.pop(next(iter(_DENSE_CACHE)))
        _DENSE_CACHE[id(output_map)] = (output_map, n, M, real)
    return M, real


def _output_map_uncached(output_map, n: int) -> tuple[np.ndarray, tuple | None]:
    real = None
    if isinstance(output_map, (list, tuple)):  # a rectangular map is an array
        try:
            output_map = np.asarray(output_map, dtype=float)
        except (TypeError, ValueError) as exc:
            raise SystemTypeError(f"output_map must be a real matrix: {exc}") from exc
    if isinstance(output_map, np.ndarray):
        M = np.asarray(output_map, dtype=float)
    else:
        try:
            op = as_operator(output_map)
            M = op.to_dense()
        except (DimensionError, SystemTypeError) as exc:
            raise SystemTypeError(f"output_map must be a matrix or lifted operator: {exc}") \
                from exc
        real = _causal_realization(op, M)
    if M.ndim != 2 or M.shape[1] != n:
        raise DimensionError(f"output_map must have shape (m, {n}) for an input of {n} "
                             f"samples, got {M.shape}")
    check_finite(M, "output_map")
    return M, real


def _causal_realization(op, M: np.ndarray) -> tuple | None:
    """``(A, B, C, D)`` reproducing ``M`` as a state recursion, or None (then dense rows).

    Asked of the operator's capabilities; used only when the realization's impulse
    response is ``M``'s first column and ``M`` is square causal Toeplitz. States are
    diagonally balanced, then scaled so that ``|B| = 1`` (the bearing's loop has
    ``B ~ 1e-5``, ``C ~ 1e11``).
    """
    rl = getattr(op, "realization", None)
    if rl is None or M.shape[0] != M.shape[1] or not getattr(op, "is_toeplitz", False) \
            or not getattr(op, "is_lower_triangular", False) \
            or tuple(getattr(op, "blocks", (1, 1))) != (1, 1) or not rl.A.size:
        return None
    col = rl.markov(M.shape[0])
    if not np.allclose(col, M[:, 0], rtol=1e-9, atol=1e-12 * np.max(np.abs(M[:, 0]))):
        return None
    A, B, C, D = _balanced(rl)
    b = float(np.linalg.norm(B)) or 1.0
    return A, B / b, C * b, D


def differenced(y, kind: str | None):
    """``y`` (``kind=None``), its first difference with ``y(-1)`` folded into the offset
    (``"diff0"``: all samples) or without the first sample (``"diff"``); numpy arrays
    (along axis 0) and cvxpy expressions alike."""
    if kind is None:
        return y
    if isinstance(y, np.ndarray):
        d = np.diff(y, axis=0)
        return np.concatenate([y[:1], d]) if kind == "diff0" else d
    if y.size == 1:
        # cvxpy's diff refuses a single sample: its first difference has no entries.
        return y[:1] if kind == "diff0" else None
    return cp.hstack([y[:1], cp.diff(y)]) if kind == "diff0" else cp.diff(y)


def state_expr(real: tuple, z, n: int, states: dict | None = None):
    """``(constraints, M z)`` by the state recursion ``xi(t+1) = A xi(t) + B z(t)``,
    ``xi(0) = 0``, ``(M z)(t) = C xi(t) + D z(t)``.

    ``states``: the trajectories already in the problem, by ``(A, B)``; one with the same
    ``(A, B)`` is reused (no constraints returned), a new one is added to it.
    """
    A, B, C, D = real
    key = (A.shape, A.tobytes(), B.tobytes())
    if states is not None and key in states:
        return [], states[key] @ C + D * z
    xi = cp.Variable((n, A.shape[0]))
    cons = [xi[0] == 0]
    if n > 1:
        cons.append(xi[1:] == xi[:-1] @ A.T + cp.reshape(z[:-1], (n - 1, 1), order="C")
                    @ B.reshape(1, -1))
    if states is not None:
        states[key] = xi
    return cons, xi @ C + D * z


__all__: list[str] = []
