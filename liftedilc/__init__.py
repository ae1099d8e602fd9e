"""liftedilc: lifted-system iterative learning control.

A trial of N samples is one vector, every LTI block an N x N (Toeplitz) matrix, and an ILC
scheme a trial-to-trial matrix recursion whose convergence is certified and whose
learning filters are synthesized by convex optimization.

The generic core is exported here; applications live in :mod:`liftedilc.apps` (the
active magnetic bearing of Tang et al. 2019: ``from liftedilc.apps import amb``).
"""

from .errors import *  # noqa: F403
from .errors import __all__ as _errors_all
from .operators import (
    INVERSE_GROWTH_THRESHOLD,
    RECURSION_MIN_N,
    BlockRealization,
    CausalBlockToeplitz,
    CausalToeplitz,
    DenseOperator,
    LiftedOperator,
    MatrixFreeOperator,
    Realization,
    Toeplitz,
    as_operator,
    aslinearoperator,
    frequency_response,
    realization,
    to_dense,
)
from .lifting import (
    DISCRETIZATION_METHODS,
    MARKOV_RTOL,
    LiftedBlockSystem,
    LiftedSystem,
    continuous_relative_degree,
    discretize,
    lift,
    lift_siso,
    markov,
    relative_degree,
    sampled_markov_parameters,
    sampling_zeros,
    siso_channel,
)
from .laws import (
    NORM_OPTIMAL_DENSE_MAX_N,
    ArimotoLaw,
    ConstrainedLaw,
    ConstrainedNormOptimalLaw,
    ConstrainedUpdate,
    CurrentIterationLaw,
    FIRLaw,
    LawMaps,
    LearningLaw,
    NormOptimalILC,
    QFilteredLaw,
    current_iteration_law,
    d_type,
    delay_operator,
    lti_filter,
    p_type,
    pd_type,
    pi_filter,
    pi_system,
    project_input,
    q_filter,
    riccati_sweep,
)
from .uncertainty import FRFData, InputDelay, MultiplicativeWeight, ParametricSet
from .loops import (
    STABILITY_TOL,
    ClosedLoopMaps,
    FeedbackDesign,
    InnerLoop,
    check_stable,
    inner_loop,
    place_feedback,
)
from .observers import (
    ESO,
    AugmentedPlant,
    LiftedObserver,
    augmented_plant,
    check_observable,
    design_eso,
    eso_from_gain,
    validate_gain,
)
from .trialmap import (
    Compensation,
    EffectiveMaps,
    ILCScheme,
    TrialMap,
    compensation_gain,
    trial_map,
)
from .simulate import (
    PaperDisturbance,
    PlantModel,
    TrialHistory,
    controller_system,
    harmonic_reference,
    realtime_loop,
    simulate_lifted,
    simulate_time_domain,
    step_reference,
)
from .noise import NoiseResult, stationary_noise
from .noreset import NoResetModel, noreset_model, simulate_noreset
from .periodic import PeriodicDisturbance, check_trial_periodic, converged_error
from .repetitive import repetitive_model
from .certification import (
    VERDICTS,
    Certificate,
    DenseNorm,
    FrequencyBound,
    LanczosNorm,
    SpectralRadius,
    UltimateBounds,
    Verification,
    Witness,
    certify,
    compare_ultimate_bounds,
    forcing_bound,
    frequency_bound,
    norm_dense,
    norm_lanczos,
    spectral_radius,
    sup_bound,
    ultimate_bound,
    verify_certificate,
)
from .robust import RobustCheck, compute_margins, robust_condition
from .synthesis import (
    MAX_LIFTED_N,
    CausalLimit,
    CompensationDesign,
    DesignCertificate,
    LearningFilterDesign,
    SolverStats,
    causal_limit,
    certify_design,
    design_trial_map,
    inverse_model_filter,
    learning_correction,
    learning_update,
    synthesize_compensation_gain,
    synthesize_learning_filter,
)
from .synthesis.robust_design import RobustDesign, TradeOffPoint, synthesize_robust_filter
from .reporting import (
    Report,
    plot_bode,
    plot_error_norms,
    plot_frequency_response,
    plot_singular_values,
)

from .certification.noreset import NoResetCertificate, certify_noreset  # noqa: E402
from ._version import __version__  # noqa: E402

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
