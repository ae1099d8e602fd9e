"""Convex synthesis of learning filters and compensation gains (cvxpy + Clarabel).

The learning filter is an FIR filter with ``lead`` non-causal taps and ``causal_taps``
causal ones,

    L(z) = sum_{k=-lead}^{causal_taps-1} l_k z^{-k},     taps[j] = l_{j - lead},

the same tap convention as :class:`~liftedilc.operators.toeplitz.Toeplitz`. With the
shifted plant ``G(z) = sum_k g_k z^{-k}`` (``g_k = h_{r+k}``, the lifted convention of
:mod:`liftedilc.lifting`) the ILC update ``u_{k+1} = u_k + L e_k`` gives the error map
``e_{k+1} = (I - G L) e_k``.

Trial windows
-------------
``window="pre-actuated"``
    The input starts ``lead`` samples before the error window: ``u(-lead .. N-1)`` and
    ``Delta u(m) = sum_{i=0}^{N-1} l_{m-i} e(i)``. Then ``(G L)[i, j] = c_{i-j}`` with
    ``c = g * l`` for every entry, i.e. ``I - G L`` is an *exact* N x N section of the
    Toeplitz operator with symbol ``1 - G(z) L(z)``, and
    ``||I - G L||_2 <= sup_w |1 - G(e^jw) L(e^jw)|`` for every N.
``window="truncated"``
    Input and error share the window ``0 .. N-1``: the lead taps are cut at the trial
    start, the first ``lead`` columns of ``G L`` lose terms, ``I - G L`` is no longer
    Toeplitz and the frequency bound no longer holds (``docs/theory/sampling-zeros.md``:
    a design certified at ``||T||_2 <= 4.8e-5`` pre-actuated has ``||T||_2 >= 448`` in the
    truncated window, ``docs/outputs/convex_synthesis.txt``). The design result flags it
    (:attr:`LearningFilterDesign.exact_toeplitz` is ``False``).

For ``lead = 0`` both windows coincide (``G L`` is causal Toeplitz).

Objectives
----------
``method="frequency"`` (an SOCP)
    ``min_l max_{p, w in grid} |Q(e^jw) (1 - G_p(e^jw) L(e^jw))|``, complex-free: each
    grid point is a second-order cone on the stacked real and imaginary parts. A full
    4096-point, five-plant, 100-tap SOCP takes 36-58 s in Clarabel on this (loaded,
    2-core) machine (the KKT factorization cost grows with points x taps^2), so by default
    the grid is solved by an *exchange method* (9-17 s for the same problem, measured in
    ``benchmarks/bench_synthesis.py``): solve on a subset, add the grid points that violate
    the bound (local maxima of the residual), repeat until no design-grid point exceeds
    the subset optimum by more than ``exchange_tol`` (relative). The result is then
    optimal for the whole design grid within that gap, which is reported.
``method="lifted"`` (an SDP)
    ``min_l max_p sigma_max(Q_N (I - G_p L)_N)`` on a trial of N samples. For a Toeplitz
    map (pre-actuated window, or causal) ``X J`` is a symmetric Hankel matrix with the
    same singular values, so the bound is two N x N LMIs ``-t I <= X J <= t I``; otherwise
    ``cvxpy.sigma_max`` (one LMI of size 2N). Clarabel's cost grows fast with N (a PSD
    cone of N(N+1)/2 entries whose dense scaling block is factorized every iteration):
    measured on this machine for the AMB closed loop with 30 taps, 1.1 s at N = 30, 2.8 s
    at N = 40, 7-10 s at N = 50, 21 s and 430 MB at N = 60 (the 2N form: 13 s at N = 50);
    N = 100 takes minutes. Hence the default cap :data:`MAX_LIFTED_N`.

Both are approximations (a grid; a short trial). The numbers that count are recomputed
by us from the taps (never the solver's objective), checked off the design grid
(``offgrid_factor`` times denser: a coarse grid hides resonance peaks) and on an optional
denser plant set, and the trial map is certified at the user's N with
:func:`certify_design`.

Limits
------
For a stable plant whose sampled model has a zero ``z0`` outside the unit circle (ZOH of
relative degree >= 3 always has one, near -3.73 for small sample times), every *causal*
FIR ``L`` gives ``|1 - G(z0) L(z0)| = 1``; ``1 - G L`` is analytic on ``|z| >= 1``
including infinity, so by maximum modulus ``sup_w |1 - G L| >= 1``: no causal filter
converges monotonically with an N-independent certificate. :func:`causal_limit` detects
it and the synthesis warns with :class:`~liftedilc.errors.CausalLimitWarning`, naming the
zero. Lead taps with pre-actuation escape the bound (``L`` then has a pole at infinity).
Plant inversion (:func:`inverse_model_filter`) is the extreme non-answer: the lifted
inverse grows like ``|z0|^N``.

Modules
-------
:mod:`~liftedilc.synthesis.results` (design, check and certificate records),
:mod:`~liftedilc.synthesis.plants` (plants, weight, grids, tap bounds),
:mod:`~liftedilc.synthesis.solve` (the cvxpy problems, the exchange method),
:mod:`~liftedilc.synthesis.causal` (the causal limit, plant inversion),
:mod:`~liftedilc.synthesis.fir` (learning filters and their trial maps),
:mod:`~liftedilc.synthesis.compensation` (compensation gains),
:mod:`~liftedilc.synthesis.design_certificate` (certification at the user's N),
:mod:`~liftedilc.synthesis.defaults` (defaults and tolerances).
"""

from .causal import causal_limit, inverse_model_filter
from .compensation import CompensationGainDesign, synthesize_compensation_gain
from .defaults import DEFAULT_GRID, MAX_LIFTED_N, METHODS, SOLVER, WINDOWS
from .design_certificate import certify_design
from .fir import design_trial_map, learning_correction, synthesize_learning_filter
from .mimo import MIMOFilterDesign, synthesize_mimo_filter
from .results import (
    CausalLimit,
    CompensationDesign,
    DesignCertificate,
    FrequencyCheck,
    LearningFilterDesign,
    PlantSetCheck,
    SolverStats,
)

__all__ = ["DEFAULT_GRID", "MAX_LIFTED_N", "METHODS", "SOLVER", "WINDOWS", "CausalLimit",
           "CompensationDesign", "CompensationGainDesign", "DesignCertificate", "FrequencyCheck",
           "LearningFilterDesign", "MIMOFilterDesign", "synthesize_mimo_filter",
           "PlantSetCheck", "SolverStats", "causal_limit", "certify_design", "design_trial_map",
           "inverse_model_filter", "learning_correction",
           "synthesize_compensation_gain", "synthesize_learning_filter"]
