"""Defaults and tolerances of the synthesis (the timings behind them: the package docs)."""

from __future__ import annotations

#: The convex solver (always Clarabel, through cvxpy).
SOLVER = "CLARABEL"

#: Default number of design frequencies, uniform on [0, pi] rad/sample.
DEFAULT_GRID = 1024

#: Default density factor of the off-grid check (the check grid has this many times more
#: points than the design grid).
OFFGRID_FACTOR = 16

#: Relative excess of the off-grid check over the design-grid objective that makes the
#: single-channel frequency design add the violating check-grid maxima to its grid and
#: re-solve (the returned objective is then within this of the check-grid value).
OFFGRID_RTOL = 1e-3

#: Re-solves with the violating check-grid maxima added before the frequency design gives
#: up (DesignCheckError) instead of returning a design that fails its own off-grid check.
OFFGRID_REFINE_ROUNDS = 6

#: Lightly damped poles and zeros (``0.5 < |z|``, ``||z| - 1|`` below the design grid's
#: spacing) get design points at ``angle(z) + k ||z| - 1|`` for these ``k`` (the resonance's
#: half-power width is about ``||z| - 1|`` rad/sample).
RESONANCE_OFFSETS = (-3.0, -1.5, -1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0, 1.5, 3.0)

#: Default cap on the trial length of the lifted SDP (see the package docs for timings).
MAX_LIFTED_N = 60

#: Default relative optimality gap at which the exchange method stops.
EXCHANGE_TOL = 1e-6

#: Rounds after which the exchange method gives up and solves the full grid at once.
EXCHANGE_MAX_ROUNDS = 40

#: Largest N for which :func:`~liftedilc.synthesis.certify_design` hands a non-Toeplitz map
#: over as a dense matrix (dense SVD; beyond it a matrix-free operator with witnesses only).
DENSE_CERTIFY_MAX_N = 2000

#: A zero counts as outside the unit circle when ``|z| > 1 + ZERO_TOL``.
ZERO_TOL = 1e-9

#: A plant is stable for the frequency design when all poles have ``|p| < 1 - POLE_TOL``.
POLE_TOL = 1e-12

#: The objectives: frequency-sampled SOCP or lifted SDP.
METHODS = ("frequency", "lifted")

#: The trial windows of a filter with lead taps.
WINDOWS = ("pre-actuated", "truncated")

__all__ = ["SOLVER", "DEFAULT_GRID", "OFFGRID_FACTOR", "OFFGRID_RTOL", "OFFGRID_REFINE_ROUNDS",
           "RESONANCE_OFFSETS", "MAX_LIFTED_N", "EXCHANGE_TOL",
           "EXCHANGE_MAX_ROUNDS", "DENSE_CERTIFY_MAX_N", "ZERO_TOL", "POLE_TOL", "METHODS",
           "WINDOWS"]
