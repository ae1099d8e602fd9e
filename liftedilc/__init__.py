"""liftedilc: lifted-system iterative learning control.

A trial of N samples is one vector, every LTI block an N x N (Toeplitz) matrix, and an ILC
scheme a trial-to-trial matrix recursion whose convergence is certified and whose
learning filters are synthesized by convex optimization.

The generic core is exported here; applications live in :mod:`liftedilc.apps` (the
active magnetic bearing of Tang et al. 2019: ``from liftedilc.apps import amb``).
"""

# ruff: noqa: F405  (the exports below resolve lazily, through __getattr__)
from .errors import *  # noqa: F403
from .errors import __all__ as _errors_all

# Every export loads its module on first use (PEP 562): ``import liftedilc`` and
# ``liftedilc --help`` cost no numpy, scipy, control, cvxpy or matplotlib; the first
# ``liftedilc.lift`` imports what it needs. One entry per module: add new exports here.
_EXPORTS = {
    ".operators": (
        "INVERSE_GROWTH_THRESHOLD", "RECURSION_MIN_N", "BlockRealization",
        "CausalBlockToeplitz", "CausalToeplitz", "DenseOperator", "LiftedOperator",
        "MatrixFreeOperator", "Realization", "Toeplitz", "as_operator", "aslinearoperator",
        "frequency_response", "realization", "to_dense"
    ),
    ".lifting": (
        "DISCRETIZATION_METHODS", "MARKOV_RTOL", "LiftedBlockSystem", "LiftedSystem",
        "continuous_relative_degree", "discretize", "lift", "lift_siso", "markov",
        "relative_degree", "sampled_markov_parameters", "sampling_zeros", "siso_channel"
    ),
    ".laws": (
        "NORM_OPTIMAL_DENSE_MAX_N", "ArimotoLaw", "CurrentIterationLaw", "FIRLaw",
        "LawMaps", "LearningLaw", "NormOptimalILC", "QFilteredLaw", "current_iteration_law",
        "d_type", "delay_operator", "lti_filter", "p_type", "pd_type", "pi_filter",
        "pi_system", "q_filter", "riccati_sweep"
    ),
    ".uncertainty": (
        "FRFData", "InputDelay", "MultiplicativeWeight", "ParametricSet"
    ),
    ".loops": (
        "STABILITY_TOL", "ClosedLoopMaps", "FeedbackDesign", "InnerLoop", "check_stable",
        "inner_loop", "place_feedback"
    ),
    ".observers": (
        "ESO", "AugmentedPlant", "LiftedObserver", "augmented_plant", "check_observable",
        "design_eso", "eso_from_gain", "validate_gain"
    ),
    ".trialmap": (
        "Compensation", "EffectiveMaps", "ILCScheme", "TrialMap", "compensation_gain",
        "trial_map"
    ),
    ".simulate": (
        "PaperDisturbance", "PlantModel", "TrialHistory", "controller_system",
        "harmonic_reference", "realtime_loop", "simulate_lifted", "simulate_time_domain",
        "step_reference"
    ),
    ".noise": (
        "NoiseResult", "stationary_noise"
    ),
    ".noreset": (
        "NoResetModel", "noreset_model", "simulate_noreset"
    ),
    ".periodic": (
        "PeriodicDisturbance", "check_trial_periodic", "converged_error"
    ),
    ".repetitive": (
        "repetitive_model",
    ),
    ".certification.noreset": (
        "NoResetCertificate", "certify_noreset"
    ),
    ".certification": (
        "VERDICTS", "Certificate", "DenseNorm", "FrequencyBound", "LanczosNorm",
        "SpectralRadius", "UltimateBounds", "Verification", "Witness", "certify",
        "compare_ultimate_bounds", "forcing_bound", "frequency_bound", "norm_dense",
        "norm_lanczos", "spectral_radius", "sup_bound", "ultimate_bound",
        "verify_certificate"
    ),
    ".robust": (
        "RobustCheck", "compute_margins", "robust_condition"
    ),
}

# cvxpy (synthesis, constrained laws) and matplotlib (reporting) load on first use of
# one of their names: ``import liftedilc`` costs numpy + scipy + control only.
_LAZY = {name: mod for mod, names in _EXPORTS.items() for name in names}
_LAZY.update({
    **{name: ".laws" for name in ("ConstrainedLaw", "ConstrainedNormOptimalLaw",
                                  "ConstrainedUpdate", "project_input")},
    **{name: ".synthesis" for name in (
        "MAX_LIFTED_N", "CausalLimit", "CompensationDesign", "DesignCertificate",
        "LearningFilterDesign", "SolverStats", "causal_limit", "certify_design",
        "design_trial_map", "inverse_model_filter", "learning_correction",
        "learning_update", "synthesize_compensation_gain", "synthesize_learning_filter")},
    **{name: ".synthesis.robust_design" for name in (
        "RobustDesign", "TradeOffPoint", "synthesize_robust_filter")},
    **{name: ".reporting" for name in (
        "Report", "plot_bode", "plot_error_norms", "plot_frequency_response",
        "plot_singular_values")},
})


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


from ._version import __version__  # noqa: E402  (cheap: one string)

__all__ = [
    *_errors_all,
    "INVERSE_GROWTH_THRESHOLD", "RECURSION_MIN_N", "BlockRealization", "CausalBlockToeplitz",
    "LiftedBlockSystem", "lift_siso", "CausalToeplitz", "DenseOperator",
    "LiftedOperator", "MatrixFreeOperator", "Realization", "Toeplitz", "as_operator",
    "aslinearoperator", "frequency_response", "realization", "to_dense",
    "DISCRETIZATION_METHODS", "MARKOV_RTOL", "LiftedSystem", "continuous_relative_degree",
    "discretize", "lift", "markov", "relative_degree", "sampled_markov_parameters",
    "sampling_zeros", "siso_channel",
    "NORM_OPTIMAL_DENSE_MAX_N", "CurrentIterationLaw", "LawMaps", "LearningLaw",
    "NormOptimalILC", "ArimotoLaw", "FIRLaw", "QFilteredLaw", "current_iteration_law",
    "d_type", "delay_operator", "lti_filter",
    "p_type", "pd_type", "pi_filter", "pi_system", "q_filter", "riccati_sweep",
    "ConstrainedLaw", "ConstrainedNormOptimalLaw", "ConstrainedUpdate", "project_input",
    "FRFData", "InputDelay", "MultiplicativeWeight", "ParametricSet",
    "STABILITY_TOL", "ClosedLoopMaps", "FeedbackDesign", "InnerLoop", "check_stable",
    "inner_loop", "place_feedback",
    "ESO", "AugmentedPlant", "LiftedObserver", "augmented_plant", "check_observable",
    "design_eso", "eso_from_gain", "validate_gain",
    "Compensation", "EffectiveMaps", "ILCScheme", "TrialMap", "compensation_gain",
    "trial_map",
    "PaperDisturbance", "PlantModel", "TrialHistory", "controller_system",
    "harmonic_reference", "realtime_loop", "simulate_lifted", "simulate_time_domain",
    "step_reference", "NoiseResult", "stationary_noise",
    "NoResetModel", "noreset_model", "simulate_noreset", "PeriodicDisturbance",
    "check_trial_periodic", "converged_error", "repetitive_model", "NoResetCertificate",
    "certify_noreset",
    "VERDICTS", "Certificate", "DenseNorm", "FrequencyBound", "LanczosNorm",
    "SpectralRadius", "UltimateBounds", "Verification", "Witness", "certify",
    "compare_ultimate_bounds", "forcing_bound", "frequency_bound", "norm_dense",
    "norm_lanczos", "spectral_radius", "sup_bound", "ultimate_bound", "verify_certificate",
    "MAX_LIFTED_N", "CausalLimit", "CompensationDesign", "DesignCertificate",
    "LearningFilterDesign", "SolverStats", "causal_limit", "certify_design",
    "design_trial_map", "inverse_model_filter", "learning_correction", "learning_update",
    "synthesize_compensation_gain", "synthesize_learning_filter",
    "RobustCheck", "compute_margins", "robust_condition",
    "RobustDesign", "TradeOffPoint", "synthesize_robust_filter",
    "Report", "plot_bode", "plot_error_norms", "plot_frequency_response",
    "plot_singular_values",
    "__version__",
]
