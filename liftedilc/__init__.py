"""liftedilc: lifted-system iterative learning control.

A trial of N samples is one vector, every LTI block an N x N (Toeplitz) matrix, and an ILC
scheme a trial-to-trial matrix recursion whose convergence is certified and whose
learning filters are synthesized by convex optimization.

The top level holds what a user reads first, in the order the data walks: operators,
lifting, laws, uncertainty, loops and observers, trial maps and simulation, certification,
the robust condition, synthesis, reporting, and the base error classes. Everything else
lives in its subpackage (``liftedilc.certification.norm_dense``, ``liftedilc.laws.d_type``,
``liftedilc.errors.NotSISOError`` ...); applications live in :mod:`liftedilc.apps` (the
active magnetic bearing of Tang et al. 2019: ``from liftedilc.apps import amb``).
"""

# Every export loads its module on first use (PEP 562): ``import liftedilc`` and
# ``liftedilc --help`` cost no numpy, scipy, control, cvxpy or matplotlib; the first
# ``liftedilc.lift`` imports what it needs (cvxpy only with synthesis or a constrained law,
# matplotlib only with reporting). One entry per module, in data-walk order: the order of
# ``__all__`` (tests/test_public_api.py checks count, order and docstrings).
_EXPORTS = (
    (".operators", ("LiftedOperator", "CausalToeplitz", "CausalBlockToeplitz", "Toeplitz",
                    "as_operator", "frequency_response")),
    (".lifting", ("lift", "LiftedSystem", "LiftedBlockSystem", "sampling_zeros")),
    (".laws", ("LearningLaw", "LawMaps", "ArimotoLaw", "p_type",
               "CurrentIterationLaw", "current_iteration_law", "NormOptimalLaw", "FIRLaw",
               "QFilteredLaw", "q_filter", "ConstrainedLaw", "ConstrainedNormOptimalLaw")),
    (".uncertainty", ("MultiplicativeWeight", "InputDelay", "ParametricSet", "SensorGain",
                      "FRFData")),
    (".loops", ("InnerLoop", "inner_loop", "FeedbackDesign", "place_feedback")),
    (".observers", ("ESO", "design_eso")),
    (".trialmap", ("ILCScheme", "TrialMap", "trial_map")),
    (".simulate", ("TrialHistory", "simulate_lifted", "simulate_time_domain",
                   "step_reference", "harmonic_reference")),
    (".noise", ("NoiseResult", "stationary_noise")),
    (".noreset", ("NoResetModel", "noreset_model", "simulate_noreset")),
    (".periodic", ("PeriodicDisturbance",)),
    (".certification", ("Certificate", "certify", "Verification", "verify_certificate",
                        "UltimateBounds", "ultimate_bound")),
    (".certification.noreset", ("NoResetCertificate", "certify_noreset")),
    (".robust", ("RobustCheck", "robust_condition")),
    (".synthesis", ("LearningFilterDesign", "synthesize_learning_filter", "design_trial_map",
                    "learning_correction", "CausalLimit", "causal_limit",
                    "CompensationDesign", "synthesize_compensation_gain")),
    (".synthesis.robust_design", ("RobustDesign", "synthesize_robust_filter")),
    (".reporting", ("Report", "plot_error_norms", "plot_frequency_response",
                    "plot_singular_values")),
    # The base classes (one for errors, one for warnings) and the ones users catch most;
    # every class by cause is in liftedilc.errors.
    (".errors", ("LiftedILCError", "LiftedILCWarning", "DimensionError", "ParameterError",
                 "InverseGrowthWarning")),
)

_LAZY = {name: mod for mod, names in _EXPORTS for name in names}

__all__ = [name for _, names in _EXPORTS for name in names]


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
