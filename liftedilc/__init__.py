"""liftedilc: lifted-system iterative learning control.

A trial of N samples is one vector, every LTI block an N x N (Toeplitz) matrix, and an ILC
scheme a trial-to-trial matrix recursion whose convergence is certified and whose
learning filters are synthesized by convex optimization.
"""

from .amb import (
    AMB_DEFAULT,
    AMBParameters,
    amb_linear_model,
    amb_matrices,
    amb_nonlinear_rhs,
    amb_nonlinear_system,
    magnetic_force,
)
from .errors import *  # noqa: F403
from .lifting import (
    DISCRETIZATION_METHODS,
    MARKOV_RTOL,
    LiftedSystem,
    continuous_relative_degree,
    discretize,
    lift,
    markov,
    relative_degree,
    sampling_zeros,
    siso_channel,
)
from .statespace import Realization, realization
from .toeplitz import (
    INVERSE_GROWTH_THRESHOLD,
    RECURSION_MIN_N,
    CausalToeplitz,
    Toeplitz,
    aslinearoperator,
    to_dense,
)

# -- loops, learning laws, observer, trial maps, simulation (issue 3) --
from .laws import (
    NORM_OPTIMAL_DENSE_MAX_N,
    CurrentIterationLaw,
    NormOptimalILC,
    current_iteration_law,
    d_type,
    delay_operator,
    lti_filter,
    p_type,
    pd_type,
    pi_filter,
    pi_system,
    q_filter,
    riccati_sweep,
)
from .loops import (
    STABILITY_TOL,
    ClosedLoopMaps,
    FeedbackDesign,
    InnerLoop,
    amb_feedback,
    check_stable,
    inner_loop,
    place_feedback,
)
from .observers import (
    ESO,
    AugmentedPlant,
    LiftedObserver,
    amb_eso_poles,
    augmented_plant,
    check_observable,
    design_eso,
    eso_from_gain,
    validate_gain,
)
from .simulate import (
    PaperDisturbance,
    TrialHistory,
    controller_system,
    harmonic_reference,
    realtime_loop,
    simulate_lifted,
    simulate_time_domain,
    step_reference,
)
from .trialmap import (
    Compensation,
    EffectiveMaps,
    ILCScheme,
    TrialMap,
    amb_scheme,
    compensation_gain,
    trial_map,
)
from .scenarios import (
    PRESET_NAMES,
    PhysicalResults,
    PublishedAudit,
    Scenario,
    audit_published,
    load_preset,
    physical_results,
    reproduce_report_text,
)

# -- convergence certificates (issue 4) --
from .certificate import Certificate, Verification, verify_certificate
from .certify import (
    VERDICTS,
    certify,
    compare_ultimate_bounds,
    forcing_bound,
    frequency_bound,
    norm_dense,
    norm_lanczos,
    spectral_radius,
    sup_bound,
    ultimate_bound,
)

# -- convex synthesis of learning filters and compensation gains (issue 5) --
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
    fir_frequency_response,
    inverse_model_filter,
    learning_update,
    synthesize_compensation_gain,
    synthesize_learning_filter,
)

__version__ = "0.1.0"
