r"""The input-space trial map of the Q-filtered law as an operator that knows its structure.

``T_u = Q (I - L P G)`` on the ``n = N + lead`` samples of the input window (window
coordinates: ``G`` the plant lifted over ``n`` samples, ``P`` zeroes the first ``lead``
samples of its output -- they lie before the error window --, ``L`` the ``n x n`` section of
the two-sided FIR ``l``, ``Q = F`` causal or ``Q = F^T F`` zero phase). Each factor is the
section ``R A R`` of a Laurent operator ``A`` (``R``: the window), and

.. math::

    T_u = T_n(s) + E, \qquad s = q (1 - l g), \quad q = f \text{ or } |f|^2,

where ``g`` and (for causal ``Q``) ``f`` are the ``n``-tap impulse responses on the window
and, for zero phase, ``f`` is the filter's full (IIR) impulse response. The edge term ``E``
(``docs/theory/structured-maps.md``) is, on the columns ``j >= lead``, in the span of at
most ``order(F) + lead`` vectors localized at the trial end (:meth:`QFilteredMap.edge_range`),
and its first ``lead`` columns carry the terms of the trial start. :class:`QFilteredMap`
gives the symbol taps and that range; :mod:`liftedilc.certification.sections` turns them
into a rigorous upper bound without a dense SVD. Every computation is that of
:class:`~liftedilc.laws._qmap_block.BlockQFilteredMap` (this map is its ``1 x 1`` case); this
module keeps the single-channel record format and its reader.
"""

from __future__ import annotations

import numpy as np

from liftedilc.operators.sections import ForwardBackward
from liftedilc.operators.statespace import Realization
from liftedilc.operators.toeplitz import CausalToeplitz

from ._qmap_block import BlockQFilteredMap, block_from_record


class QFilteredMap(BlockQFilteredMap):
    """``T_u = Q (I - L P G)`` of :class:`~liftedilc.laws.q_filtered.QFilteredLaw`, one channel.

    The ``1 x 1`` case of :class:`~liftedilc.laws._qmap_block.BlockQFilteredMap` (every
    computation is that class's); what is its own is the single-channel record format
    (:meth:`record_data`, read by :func:`q_filtered_from_record`) and the scalar layout of
    :meth:`symbol_taps`. ``Q`` a python-control filter lifted causal (``F``) or zero phase
    (``F^T F``), ``G`` a causal Toeplitz operator over the input window. A scipy
    ``LinearOperator`` that also implements the
    :class:`~liftedilc.operators.base.LiftedOperator` protocol, plus :meth:`symbol_taps`
    and :meth:`edge_range` (the structure the certificate uses).

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc import lift
    >>> from liftedilc.laws.q_filtered import QFilteredLaw
    >>> law = QFilteredLaw([0.2, 0.5], lead=1, N=20, Q=ct.tf([0.5], [1, -0.5], 1.0),
    ...                    zero_phase=True)
    >>> T = law.trial_maps(lift(ct.tf([0.5], [1, -0.5], 1.0), 21)).input
    >>> T.kind, T.shape, T.blocks
    ('q_filtered_map', (21, 21), (1, 1))
    """

    def __init__(self, G, Q, taps: np.ndarray, lead: int):
        super().__init__(G, Q, np.asarray(taps, float).reshape(-1), lead)

    def record_data(self) -> dict:
        """What regenerates the map bit for bit (:func:`q_filtered_from_record`): the
        learning taps and lead, ``zero_phase``, the plant's and the forward filter's
        realizations, and their columns where these are not the realization's impulse
        response bit for bit (a measured impulse response, an input delay): at most
        ``O(n)`` numbers, not the dense ``n x n`` matrix."""
        data = {"taps": np.asarray(self.taps, float), "lead": int(self.lead),
                "zero_phase": bool(self.zero_phase)}
        for prefix, op in (("", self.G), ("filter_", self.F)):
            column = np.asarray(op.column, float)
            real = getattr(op, "realization", None)
            # A column that is its realization's impulse response bit for bit is not
            # stored (regenerated on reading): the record stays O(order^2) numbers.
            if real is None or not self._is_impulse_response(prefix, real, column):
                data[prefix + "column"] = column
            if real is not None:
                for name in ("A", "B", "C"):
                    data[prefix + name] = np.asarray(getattr(real, name), float)
                data[prefix + "D"] = np.asarray([float(real.D)])
        return data

    def _is_impulse_response(self, prefix: str, real, column: np.ndarray) -> bool:
        """``column`` is ``real``'s impulse response bit for bit (checked once per factor:
        the map is immutable)."""
        cache = self.__dict__.setdefault("_impulse_cache", {})
        if prefix not in cache:
            cache[prefix] = bool(np.array_equal(_markov(real, column.size), column))
        return cache[prefix]

    def symbol_taps(self) -> np.ndarray:
        """Taps ``s_k``, ``k = -(n-1) .. n-1`` (index ``k + n - 1``), of ``s = q (1 - l g)``."""
        return super().symbol_taps()[:, 0, 0]


#: The array fields of :meth:`QFilteredMap.record_data`.
RECORD_ARRAYS = ("taps", "column", "A", "B", "C", "D", "filter_column", "filter_A",
                 "filter_B", "filter_C", "filter_D", "markov", "filter_markov")


def _markov(real, n: int) -> np.ndarray:
    return np.asarray(real.markov(n), float).reshape(-1)


def _causal_from(data, prefix: str, n: int) -> CausalToeplitz:
    real = None
    if prefix + "A" in data:
        B = np.asarray(data[prefix + "B"], float).reshape(-1, 1)
        k = B.shape[0]
        real = Realization(np.asarray(data[prefix + "A"], float).reshape(k, k), B,
                           np.asarray(data[prefix + "C"], float).reshape(1, k),
                           float(np.asarray(data[prefix + "D"]).reshape(-1)[0]))
    # Trusted: the certificate's operator hash (checked on verification) binds the column
    # and the realization to what was certified.
    if prefix + "column" in data:
        column = np.asarray(data[prefix + "column"], float)
    elif real is not None:
        column = _markov(real, n)
    else:
        raise ValueError(f"data.{prefix}column is missing and there is no realization")
    return CausalToeplitz(column, realization=real, _trusted=True)


def q_filtered_from_record(rec, data) -> QFilteredMap:
    """The :class:`QFilteredMap` of a certificate's ``operator`` section (the inverse of
    :meth:`QFilteredMap.record_data`).

    Raises
    ------
    ValueError
        For a field of the wrong type or length (the certificate reader reports it as a
        corrupted operator section).
    """
    for key in RECORD_ARRAYS:
        if key in data and not (isinstance(data[key], np.ndarray) and data[key].dtype == float):
            raise ValueError(f"data.{key} must be a float64 array, got "
                             f"{type(data[key]).__name__}")
    zp, lead = data["zero_phase"], data["lead"]
    if not isinstance(zp, bool):
        raise ValueError(f"data.zero_phase must be true or false, got {zp!r}")
    if isinstance(lead, bool) or not isinstance(lead, int) or lead < 0:
        raise ValueError(f"data.lead must be a non-negative integer, got {lead!r}")
    if "markov" in data:
        # Several channels: the block map (Markov parameters of plant and filter).
        return block_from_record(rec, data)
    n = int(rec["N"])
    G, F = _causal_from(data, "", n), _causal_from(data, "filter_", n)
    if G.N != n or F.N != n:
        raise ValueError(f"the plant and filter columns must have N = {n} samples, got "
                         f"{G.N} and {F.N}")
    return QFilteredMap(G, ForwardBackward(F) if zp else F, data["taps"], lead)


__all__ = ["QFilteredMap", "q_filtered_from_record", "RECORD_ARRAYS"]
