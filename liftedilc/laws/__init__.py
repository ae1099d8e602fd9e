"""Learning laws: one module per family behind the :class:`LearningLaw` protocol.

==========================  =============================================================
:mod:`.base`                the protocol, :class:`LawMaps`
:mod:`.filters`             lifted filters (delay, LTI, PI, Q-filters): operators, not laws
:mod:`.arimoto`             P/D/PD operators and :class:`ArimotoLaw` (``u + L e``)
:mod:`.current_iteration`   :class:`CurrentIterationLaw` (real-time ``P``, offline ``Q``)
:mod:`.norm_optimal`        :class:`NormOptimalLaw`, :func:`riccati_sweep`
:mod:`.fir`                 :class:`FIRLaw` (FIR ``L`` with lead taps, two input windows)
:mod:`.q_filtered`          :class:`QFilteredLaw` (``Q (u + L e)`` on the pre-actuated window)
:mod:`.constrained`         actuator limits: :func:`project_input`, :class:`ConstrainedLaw`;
                            :class:`ConstrainedNormOptimalLaw` in ``constrained_norm_optimal``
==========================  =============================================================

A new law is one new module here (a class with the protocol's members) and its test.
"""

from .arimoto import ArimotoLaw, d_type, p_type, pd_type
from .base import LawMaps, LearningLaw, input_length, is_learning_law, realtime_filter
from .current_iteration import CurrentIterationLaw, current_iteration_law
from .filters import (
    Q_FILTER_TAIL_RTOL,
    delay_operator,
    lti_filter,
    notch_section,
    pi_filter,
    pi_system,
    q_filter,
    q_forward_filter,
)
from .fir import FIR_WINDOWS, FIRLaw
from .norm_optimal import (
    NORM_OPTIMAL_DENSE_MAX_N,
    NORM_OPTIMAL_METHODS,
    RICCATI_CONVERGED_RTOL,
    NormOptimalLaw,
    riccati_sweep,
)
from .q_filtered import QFilteredLaw

__all__ = ["LawMaps", "LearningLaw", "is_learning_law", "realtime_filter", "input_length",
           "NORM_OPTIMAL_DENSE_MAX_N", "RICCATI_CONVERGED_RTOL", "Q_FILTER_TAIL_RTOL",
           "NORM_OPTIMAL_METHODS",
           "delay_operator", "p_type", "d_type", "pd_type", "lti_filter", "pi_system",
           "pi_filter", "q_filter", "q_forward_filter", "notch_section",
           "CurrentIterationLaw", "current_iteration_law",
           "NormOptimalLaw", "riccati_sweep", "ArimotoLaw", "FIRLaw", "FIR_WINDOWS",
           "QFilteredLaw",
           "PROJECTION_SOLVER_TOL", "PROJECTION_FEASIBILITY_RTOL", "ConstrainedUpdate",
           "FixedPointCheck", "ConstrainedLaw", "ConstrainedNormOptimalLaw",
           "project_input"]

# The constrained laws solve QPs with cvxpy: imported on first use, not with the package
# (``import liftedilc`` must not pay for cvxpy).
_LAZY = {name: ".constrained" for name in (
    "PROJECTION_FEASIBILITY_RTOL", "PROJECTION_SOLVER_TOL", "ConstrainedLaw",
    "ConstrainedUpdate", "FixedPointCheck", "project_input")}
_LAZY["ConstrainedNormOptimalLaw"] = ".constrained_norm_optimal"


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
