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

import numpy as np
import scipy.signal as sig

# The realization, its Markov parameters, shift and check live in statespace (one
# implementation for every channel count; SISO is the 1 x 1 case); re-exported here.
from .statespace import (
    BLOCK_REALIZATION_RTOL,
    SOS_CHECK_SAMPLES,
    BlockRealization,
    block_markov_parameters,
    block_realization,
    check_block_realization,
    shifted_block,
    sos_filter,
)

#: Channels whose response is below this fraction of the operator's largest Markov
#: parameter are filtered as exactly zero by the recursion (see the module docs).
ZERO_CHANNEL_RTOL = 1e-14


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
