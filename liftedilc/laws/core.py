"""Compatibility module: the laws now live in one module per family.

``liftedilc.laws.core`` re-exports what it held before the split (see
:mod:`liftedilc.laws`); import from :mod:`liftedilc.laws` instead.
"""

from .arimoto import d_type, p_type, pd_type
from .current_iteration import CurrentIterationLaw, current_iteration_law
from .filters import Q_FILTER_TAIL_RTOL, delay_operator, lti_filter, pi_filter, pi_system, q_filter
from .norm_optimal import (
    NORM_OPTIMAL_DENSE_MAX_N,
    NORM_OPTIMAL_METHODS,
    RICCATI_CONVERGED_RTOL,
    NormOptimalILC,
    riccati_sweep,
)

__all__ = ["NORM_OPTIMAL_DENSE_MAX_N", "RICCATI_CONVERGED_RTOL", "Q_FILTER_TAIL_RTOL",
           "NORM_OPTIMAL_METHODS",
           "delay_operator", "p_type", "d_type", "pd_type", "lti_filter", "pi_system",
           "pi_filter", "q_filter", "CurrentIterationLaw", "current_iteration_law",
           "NormOptimalILC", "riccati_sweep"]
