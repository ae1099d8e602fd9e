"""Lifted operators on one trial: the protocol, Toeplitz operators, realizations, responses.

See :mod:`liftedilc.operators.base` for the :class:`LiftedOperator` protocol that every
consumer uses.
"""

from .base import DenseOperator, LiftedOperator, MatrixFreeOperator, as_operator
from .block import CausalBlockToeplitz, block_convolve
from .blockstatespace import BlockRealization, block_markov_parameters, block_realization
from .frequency import (
    fir_frequency_response,
    fir_response_grid,
    frequency_response,
    realization_frequency_response,
)
from .statespace import Realization, markov_parameters, markov_route, realization, sos_filter
from .toeplitz import (
    INVERSE_GROWTH_THRESHOLD,
    RECURSION_MIN_N,
    CausalToeplitz,
    Toeplitz,
    aslinearoperator,
    to_dense,
)

__all__ = ["LiftedOperator", "DenseOperator", "MatrixFreeOperator", "as_operator",
           "fir_frequency_response", "fir_response_grid", "frequency_response",
           "realization_frequency_response", "Realization", "markov_parameters", "markov_route",
           "realization", "sos_filter", "INVERSE_GROWTH_THRESHOLD", "RECURSION_MIN_N",
           "CausalToeplitz", "Toeplitz", "aslinearoperator", "to_dense",
           "CausalBlockToeplitz", "block_convolve", "BlockRealization",
           "block_markov_parameters", "block_realization"]
