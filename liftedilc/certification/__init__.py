"""Convergence certificates for trial-to-trial maps ``e_k = T e_{k-1} (+ forcing)``.

Three questions, three kinds of evidence:

* **asymptotic** convergence, ``rho(T) < 1``. For a causal (lower-triangular) Toeplitz
  ``T`` every eigenvalue equals the diagonal ``t0``, so ``rho = |t0|`` *exactly*. That is
  also why it is nearly useless: for ``T = I - G L`` the diagonal is ``1 - h1 l0``, and a
  ZOH-sampled plant of relative degree 3 has ``h1 = ki Ts^3 / (6 m Ls)`` (6.5e-13 m/V for
  the AMB at Ts = 1e-5 s), so ``rho = 1 - 3e-13`` says nothing about the transient: the
  error can grow by orders of magnitude for thousands of trials before the ``rho``-rate
  takes over. The teaching case ``t0 = 0.5, t1 = 10`` has ``rho = 0.5`` and ``||T||_2``
  near 10.5: classified ``asymptotic only``.
* **monotonic** convergence in the 2-norm, ``||T||_2 < 1``. Proven by a rigorous *upper*
  bound below 1 (:mod:`~liftedilc.certification.norms`,
  :mod:`~liftedilc.certification.bounds`). Refuted by a *witness*: a vector ``v`` with
  ``||T v|| > ||v||``, whose recomputed ratio minus its rounding allowance is a rigorous
  *lower* bound (:mod:`~liftedilc.certification.witness`).
* **N-independent** monotonicity: for a causal Toeplitz ``T`` from a stable filter,
  ``||T_N||_2 <= sup_w |T(e^{jw})|`` for every ``N``.

Block (MIMO) maps with ``p x p`` blocks are certified the same way with the matrix symbol
and ``sigma_max`` (:mod:`~liftedilc.certification.blocks`, ``docs/theory/mimo.md``).

Modules: :mod:`~liftedilc.certification.radius` (spectral radius),
:mod:`~liftedilc.certification.norms` (dense SVD, Lanczos),
:mod:`~liftedilc.certification.bounds` (frequency, polynomial, N-independent bounds),
:mod:`~liftedilc.certification.witness`, :mod:`~liftedilc.certification.ultimate`
(ultimate bounds under forcing), :mod:`~liftedilc.certification.verdict` (``decide`` and
``certify``), :mod:`~liftedilc.certification.certificate` (the record) and
:mod:`~liftedilc.certification.verify`. The theory is in ``docs/theory/convergence.md``.
"""

from .blocks import (
    BlockRadius,
    block_frequency_bound,
    block_sup_bound,
    leading_block_radius,
    matrix_symbol_bound,
)
from .bounds import (
    FrequencyBound,
    bernstein_grid_bound,
    frequency_bound,
    polynomial_sup_bound,
    realization_tail_bound,
    sup_bound,
)
from .certificate import (
    MAX_STORED_DENSE_N,
    SCHEMA,
    VERIFY_RTOL,
    Certificate,
    content_hash,
    library_versions,
    operator_from_record,
    operator_record,
)
from .norm_optimal import certify_norm_optimal
from .norms import DenseNorm, LanczosNorm, norm_dense, norm_lanczos, peak_start_vector
from .radius import SpectralRadius, spectral_radius
from .sections import SectionBound, section_bound
from .tolerances import VERDICTS
from .ultimate import UltimateBounds, compare_ultimate_bounds, forcing_bound, ultimate_bound
from .verdict import certify, check_consistency, consistency_problems, decide
from .verify import Verification, verify_certificate
from .witness import (
    Witness,
    block_sinusoid_witness,
    rebuild_witness,
    sinusoid,
    sinusoid_witness,
    witness_from_vector,
)

__all__ = [
    "certify_norm_optimal",
    "SectionBound", "section_bound",
    "VERDICTS", "SpectralRadius", "FrequencyBound", "Witness", "DenseNorm", "LanczosNorm",
    "UltimateBounds", "spectral_radius", "norm_dense", "norm_lanczos", "bernstein_grid_bound",
    "polynomial_sup_bound", "frequency_bound", "realization_tail_bound", "sup_bound",
    "sinusoid", "peak_start_vector", "sinusoid_witness", "witness_from_vector", "rebuild_witness",
    "ultimate_bound", "forcing_bound", "compare_ultimate_bounds", "decide", "certify",
    "SCHEMA", "VERIFY_RTOL", "Certificate", "Verification", "verify_certificate",
    "operator_record", "operator_from_record", "library_versions", "content_hash",
    "MAX_STORED_DENSE_N", "check_consistency", "consistency_problems",
    "BlockRadius", "leading_block_radius", "matrix_symbol_bound", "block_frequency_bound",
    "block_sup_bound", "block_sinusoid_witness",
]
