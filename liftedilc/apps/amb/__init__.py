"""The active magnetic bearing of Tang et al. (2019): model, design choices, presets, audit.

An application on the generic core: the core never imports it and never defaults to its
numbers.
"""

from .design import *  # noqa: F403
from .design import __all__ as _design_all
from .model import (
    AMB_DEFAULT,
    MU0,
    AMBParameters,
    amb_linear_model,
    amb_matrices,
    amb_nonlinear_rhs,
    amb_nonlinear_system,
    magnetic_force,
)
from .presets import *  # noqa: F403
from .presets import __all__ as _presets_all
from .robust import *  # noqa: F403
from .robust import __all__ as _robust_all
from .signals import *  # noqa: F403
from .signals import __all__ as _signals_all

__all__ = ["AMB_DEFAULT", "MU0", "AMBParameters", "amb_linear_model", "amb_matrices",
           "amb_nonlinear_rhs", "amb_nonlinear_system", "magnetic_force", *_design_all,
           *_presets_all, *_robust_all, *_signals_all]
