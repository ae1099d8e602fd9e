r"""Products of Toeplitz sections that are not Toeplitz: the zero-phase Q-filter ``F^T F``.

A zero-phase Q-filter as engineers run it filters the trial forward with ``F`` from zero
initial conditions, then backward (time-reversed) with ``F`` from zero initial conditions
at the trial end (``scipy.signal.filtfilt`` without padding): ``Q = J F J F = F^T F`` for
the lower-triangular Toeplitz section ``F`` of the filter on the window (``J`` the flip,
``J F J = F^T``). ``F^T F`` is *not* a Toeplitz section: with the finite sections of the
symbols ``f`` and ``f~`` (``f~(z) = f(1/z)``)

.. math::

    F^T F = T_n(|f|^2) - K^T W_o K,

where ``K`` (``n_f x n``, column ``j`` is ``A^{n-1-j} B``) maps the input to the filter
state at the trial end and ``W_o`` is the filter's observability Gramian: the trial-end
term is positive semidefinite of rank at most the filter order (Widom's identity
``T(a) T(b) = T(ab) - H(a) H(b~)`` for ``a = f~``, ``b = f``;
``docs/theory/structured-maps.md``). So ``0 <= F^T F <= T_n(|f|^2)`` and
``||F^T F||_2 <= sup |f|^2``.

:class:`ForwardBackward` is that operator, with the forward section ``F`` it is built
from; :func:`liftedilc.q_filter` (``zero_phase=True``) and
:class:`~liftedilc.laws.q_filtered.QFilteredLaw` both return it, so a map rebuilt from
the public function is the map the law runs.
"""

from __future__ import annotations

import numpy as np

from liftedilc.errors import DimensionError


class ForwardBackward:
    """``Q = F^T F``: forward filtering with ``F``, then backward, both from zero state.

    Parameters
    ----------
    forward : LiftedOperator
        The lower-triangular (block) Toeplitz section ``F`` of the forward filter on the
        window (e.g. a :class:`~liftedilc.operators.toeplitz.CausalToeplitz`).

    Raises
    ------
    DimensionError
        If ``forward`` is not square or not lower triangular (e.g. the transpose of a
        causal filter).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc import CausalToeplitz
    >>> from liftedilc.operators.sections import ForwardBackward
    >>> F = CausalToeplitz([0.5, 0.25, 0.125])
    >>> Q = ForwardBackward(F)
    >>> bool(np.allclose(Q.to_dense(), F.to_dense().T @ F.to_dense()))
    True
    """

    kind = "forward_backward"
    is_toeplitz = False
    is_lower_triangular = False
    realization = None
    __array_priority__ = 1000

    def __init__(self, forward):
        shape = tuple(int(s) for s in forward.shape)
        if shape[0] != shape[1] or not getattr(forward, "is_lower_triangular", False):
            raise DimensionError(f"the forward filter must be a square lower-triangular "
                                 f"section, got a {shape[0]} x {shape[1]} "
                                 f"{type(forward).__name__}")
        self.forward = forward

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(int(s) for s in self.forward.shape)

    @property
    def N(self) -> int:
        return int(self.forward.N)

    @property
    def blocks(self) -> tuple[int, int]:
        return tuple(int(b) for b in self.forward.blocks)

    @property
    def dtype(self):
        return np.dtype(float)

    def matvec(self, x, *, method: str = "auto") -> np.ndarray:
        """``F^T (F x)`` for ``x`` of shape ``(n,)`` or ``(n, k)`` (``method``: as ``F``'s
        matvec takes it)."""
        f = self.forward
        return np.asarray(f.rmatvec(f.matvec(x, method=method), method=method), dtype=float)

    def rmatvec(self, x, *, method: str = "auto") -> np.ndarray:
        """``Q^T x = Q x`` (``F^T F`` is symmetric)."""
        return self.matvec(x, method=method)

    def to_dense(self) -> np.ndarray:
        F = np.asarray(self.forward.to_dense(), dtype=float)
        return F.T @ F

    def record_data(self) -> None:
        # Not a kind the certificate decoder knows: verification takes operator=.
        return None

    def __matmul__(self, x):
        return self.matvec(x)

    def __repr__(self) -> str:
        return f"ForwardBackward(N={self.N}, forward={type(self.forward).__name__})"


__all__ = ["ForwardBackward"]
