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

__version__ = "0.1.0"
