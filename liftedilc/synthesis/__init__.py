"""Convex synthesis of learning filters and compensation gains (cvxpy + Clarabel)."""

from .core import (
    DEFAULT_GRID,
    MAX_LIFTED_N,
    METHODS,
    SOLVER,
    WINDOWS,
    CausalLimit,
    CompensationDesign,
    DesignCertificate,
    FrequencyCheck,
    LearningFilterDesign,
    PlantSetCheck,
    SolverStats,
    causal_limit,
    certify_design,
    design_trial_map,
    inverse_model_filter,
    learning_update,
    synthesize_compensation_gain,
    synthesize_learning_filter,
)

__all__ = ["DEFAULT_GRID", "MAX_LIFTED_N", "METHODS", "SOLVER", "WINDOWS", "CausalLimit",
           "CompensationDesign", "DesignCertificate", "FrequencyCheck", "LearningFilterDesign",
           "PlantSetCheck", "SolverStats", "causal_limit", "certify_design", "design_trial_map",
           "inverse_model_filter", "learning_update", "synthesize_compensation_gain",
           "synthesize_learning_filter"]
