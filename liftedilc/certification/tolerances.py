"""Named tolerances and safety factors of the certificates (recorded in every certificate).

Each constant is the default of a keyword of :func:`~liftedilc.certification.certify` or a
safety factor that makes a bound rigorous; the theory behind them is in
``docs/theory/convergence.md``.
"""

from __future__ import annotations

import numpy as np

#: Machine epsilon of float64 and the unit roundoff ``u = eps / 2``.
EPS = float(np.finfo(float).eps)
UNIT_ROUNDOFF = EPS / 2

#: Verdict names.
VERDICTS = ("monotonic", "not monotonic", "asymptotic only", "divergent", "inconclusive")

#: Allowance factor of the dense SVD: ``|s_computed - sigma_max| <= factor * N * eps * ||T||_2``.
DENSE_SVD_FACTOR = 10.0

#: Safety factor on Higham's FFT error bound (pocketfft mixes radices; Thm. 24.2 is radix 2).
FFT_ROUNDING_FACTOR = 10.0

#: Safety factor on the realization tail bound (covers rounding in the matrix powers).
TAIL_SAFETY = 2.0

#: Rounding allowance of Markov parameters computed from a realization (per tap and state).
MARKOV_ROUNDING_FACTOR = 8.0

#: Truncation: taps beyond ``n`` are dropped once their l1 norm is below ``tail_rtol *
#: ||c||_2`` (``||c||_2 <= sup |p|``, so the tail adds at most this relative amount).
TAIL_RTOL = 1e-10

#: Target relative size of the grid remainder (relative to ``max |p|^2`` on the grid).
GRID_RTOL = 1e-9

#: Largest FFT grid of the frequency bound (the bound stays rigorous when capped, only looser).
MAX_GRID = 2**22

#: Coarse FFT grid of the local refinement: when the uniform grid would be larger, only
#: the cells at the peak are refined (lightly damped resonances: 2^21 points otherwise).
LOCAL_GRID = 2**16

#: Most direct evaluations (points x taps) of a local refinement when the uniform grid is
#: capped by ``max_grid`` (otherwise the uniform grid's cost is the limit).
LOCAL_BUDGET = 2**26

#: Largest number of taps kept by the frequency bound (longer columns: the tail is added).
MAX_TAPS = 2**20

#: Arrays with ``||A - A^T||_F <= NEAR_SYMMETRIC_RTOL ||A||_F`` get their spectral radius
#: from the symmetric part (see :func:`~liftedilc.certification.spectral_radius`).
NEAR_SYMMETRIC_RTOL = 1e-10

#: Non-triangular, non-symmetric operators get their spectral radius from an eigenvalue
#: solver only up to this N. Above it the eigenvalues are not computed: the dense
#: nonsymmetric eigenproblem costs several dense SVDs, and for banded non-normal Toeplitz
#: matrices its result is not trustworthy either (the eigenvalues are exponentially
#: ill-conditioned in N: Reichel & Trefethen 1992, Linear Algebra Appl. 162-164); the
#: verdicts rest on ``rho <= ||T||_2`` instead.
RADIUS_EIG_MAX_N = 200

#: An inconclusive bracket narrower than this (relative) gets a note: ``||T||_2`` is 1 to
#: within rounding.
BORDERLINE_RTOL = 1e-9

#: ``dense="auto"`` computes the dense SVD up to this N (rows: ``N p`` for a block map with
#: ``p`` channels, since the SVD's cost is that of the ``N p x N p`` matrix).
DENSE_AUTO_MAX_N = 1000

#: An inconclusive structured or frequency bound is decided by the dense SVD up to this N
#: (rows) where a command certifies a design (``synthesize``'s acceptance and the
#: certificate it writes, ``certify`` and ``init`` of a scenario): seconds at 4000, and a
#: structured bound can exceed 1 on a short window whose exact norm is below it (the
#: symbol's ripple). Longer maps keep the inconclusive verdict, with a note on what decides.
DENSE_DECIDE_MAX_N = 4000

#: ``lanczos="auto"`` runs Lanczos on ``T^T T`` up to this N (rows: ``N p`` for a block map).
LANCZOS_AUTO_MAX_N = 20000

#: Lanczos stops when the top Ritz value changes by less than this relative amount over
#: 10 steps (the error is then a few times smaller than ``rtol``, measured).
LANCZOS_RTOL = 1e-12

#: Maximum Lanczos steps.
LANCZOS_MAXITER = 600

#: Power iterations applied to the windowed-sinusoid witness. Default 0: each costs two
#: matvecs and gains little, because the top singular values of a long Toeplitz section
#: cluster (measured at N = 1e6: 1.1927372e-09 -> 1.1927329e-09 relative gap after 2).
POWER_ITERATIONS = 0

#: Relative accuracy assumed for the matvec of an opaque LinearOperator (its witness
#: lower bound is rigorous only if the operator is at least that accurate).
MATVEC_RTOL = 1e-12

#: Backward-error factor of the small SVDs and eigenproblems of block maps (``p x p``
#: symbol values, the leading block): ``|s_computed - sigma| <= factor * p * eps * sigma``
#: (LAPACK Users' Guide, Sec. 4.9, with ``p(n) = factor * n``).
BLOCK_SVD_FACTOR = 10.0

#: Largest FFT grid of the matrix-symbol bound of a block map (one batched ``p x p`` SVD
#: per point and cell end, ~10 us each): beyond it the peak cells are refined locally.
BLOCK_GRID = 2**14

#: Work budget of the local refinement of the matrix-symbol bound, in tap x entry
#: evaluations per refined point (plus a fixed charge for its SVDs): about 0.5 s. When it
#: runs out the bound stays rigorous, only looser.
BLOCK_REFINE_BUDGET = 2**26

#: Absolute floor (in the operator's units) of the check that a realization describes the
#: stored (block) column: it does when the two differ by at most ``REALIZATION_RTOL`` (or
#: ``BLOCK_REALIZATION_RTOL``) times the column's largest entry plus this. The whole l1
#: mismatch is added to the N-independent bound in any case, so the floor never weakens a
#: bound; it only lets a column of rounding-level entries (an exact-inverse design, ``||T||
#: ~ 1e-15``, whose realization rounds differently) keep its N-independent bound.
REALIZATION_ATOL = 1e-12

#: Safety factor of the rounding allowance of a composite (structured) map's matvec: the
#: structured bound (``certification/sections.py``) and the dense bound and witness of such
#: a map (``_operator.structured_allowance``).
SECTION_ROUNDING_FACTOR = 100.0


__all__ = [
    "EPS", "UNIT_ROUNDOFF", "VERDICTS", "DENSE_SVD_FACTOR", "FFT_ROUNDING_FACTOR",
    "TAIL_SAFETY", "MARKOV_ROUNDING_FACTOR", "TAIL_RTOL", "GRID_RTOL", "MAX_GRID", "LOCAL_GRID",
    "LOCAL_BUDGET", "MAX_TAPS",
    "NEAR_SYMMETRIC_RTOL", "RADIUS_EIG_MAX_N", "BORDERLINE_RTOL", "DENSE_AUTO_MAX_N",
    "LANCZOS_AUTO_MAX_N", "LANCZOS_RTOL", "LANCZOS_MAXITER", "POWER_ITERATIONS", "MATVEC_RTOL",
    "BLOCK_SVD_FACTOR", "BLOCK_GRID", "BLOCK_REFINE_BUDGET", "REALIZATION_ATOL",
    "SECTION_ROUNDING_FACTOR",
]
