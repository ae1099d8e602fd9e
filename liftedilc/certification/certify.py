"""Old import path ``liftedilc.certification.certify`` (the module before the split).

Everything here lives in the modules named in :mod:`liftedilc.certification`; import from
the package instead (``from liftedilc.certification import certify, norm_dense``). This
module only re-exports, so that code written against the old path keeps working.
"""

from .bounds import (
    FrequencyBound,
    bernstein_grid_bound,
    frequency_bound,
    polynomial_sup_bound,
    realization_tail_bound,
    sup_bound,
)
from .norms import DenseNorm, LanczosNorm, norm_dense, norm_lanczos, peak_start_vector
from .radius import SpectralRadius, spectral_radius
from .tolerances import *  # noqa: F403
from .tolerances import VERDICTS
from .tolerances import __all__ as _tolerance_names
from .ultimate import UltimateBounds, compare_ultimate_bounds, forcing_bound, ultimate_bound
from .verdict import certify, decide
from .witness import Witness, rebuild_witness, sinusoid, sinusoid_witness, witness_from_vector

__all__ = [
    "VERDICTS", "SpectralRadius", "FrequencyBound", "Witness", "DenseNorm", "LanczosNorm",
    "UltimateBounds", "spectral_radius", "norm_dense", "norm_lanczos", "bernstein_grid_bound",
    "polynomial_sup_bound", "frequency_bound", "realization_tail_bound", "sup_bound",
    "sinusoid", "peak_start_vector", "sinusoid_witness", "witness_from_vector", "rebuild_witness",
    "ultimate_bound", "forcing_bound", "compare_ultimate_bounds", "decide", "certify",
    *[n for n in _tolerance_names if n != "VERDICTS"],
]
