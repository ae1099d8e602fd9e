"""Convex synthesis of learning filters and compensation gains (cvxpy + Clarabel).

The learning filter is an FIR filter with ``lead`` non-causal taps and ``causal_taps``
causal ones,

    L(z) = sum_{k=-lead}^{causal_taps-1} l_k z^{-k},     taps[j] = l_{j - lead},

the same tap convention as :class:`~liftedilc.operators.toeplitz.Toeplitz`. With the shifted plant
``G(z) = sum_k g_k z^{-k}`` (``g_k = h_{r+k}``, the lifted convention of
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
    Toeplitz and the frequency bound no longer holds (measured in the SPEC: sigma_max
    about 8000 where the frequency design promised 3e-8). The design result flags it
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
"""

from __future__ import annotations

import numbers
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import control as ct
import cvxpy as cp
import numpy as np
import scipy.linalg as sla
import scipy.signal as sig
from scipy.sparse.linalg import LinearOperator

from liftedilc._validate import as_int, as_positive, as_vector, check_choice
from liftedilc.certification.certify import certify
from liftedilc.errors import (
    CausalLimitWarning,
    DimensionError,
    InaccurateSolutionWarning,
    InverseGrowthWarning,
    SampleTimeError,
    SolverFailedError,
    SystemTypeError,
    UnstableLoopError,
)
from liftedilc.lifting import LiftedSystem, lift, sampling_zeros
from liftedilc.operators.statespace import Realization, markov_parameters
from liftedilc.operators.toeplitz import CausalToeplitz, Toeplitz

#: The convex solver (always Clarabel, through cvxpy).
SOLVER = "CLARABEL"

#: Default number of design frequencies, uniform on [0, pi] rad/sample.
DEFAULT_GRID = 1024

#: Default density factor of the off-grid check (the check grid has this many times more
#: points than the design grid).
OFFGRID_FACTOR = 16

#: Default cap on the trial length of the lifted SDP (see the module docs for timings).
MAX_LIFTED_N = 60

#: Default relative optimality gap at which the exchange method stops.
EXCHANGE_TOL = 1e-6

#: Rounds after which the exchange method gives up and solves the full grid at once.
EXCHANGE_MAX_ROUNDS = 40

#: Largest N for which :func:`certify_design` hands a non-Toeplitz map over as a dense
#: matrix (dense SVD; beyond it a matrix-free operator with witnesses only).
DENSE_CERTIFY_MAX_N = 2000

#: A zero counts as outside the unit circle when ``|z| > 1 + ZERO_TOL``.
ZERO_TOL = 1e-9

#: A plant is stable for the frequency design when all poles have ``|p| < 1 - POLE_TOL``.
POLE_TOL = 1e-12

METHODS = ("frequency", "lifted")
WINDOWS = ("pre-actuated", "truncated")

_FREQ_CHUNK = 8192


# ----------------------------------------------------------------------------------------
# result objects
# ----------------------------------------------------------------------------------------
def _jsonable(value):
    """Numbers, arrays and nested containers as plain JSON types (complex as [re, im])."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (complex, np.complexfloating)):
        return [float(value.real), float(value.imag)]
    if isinstance(value, (np.floating, float)):
        return float(value)
    if isinstance(value, (np.integer, np.bool_)):
        return value.item()
    return value


def _summary(check) -> dict | None:
    if check is None:
        return None
    out = {k: getattr(check, k) for k in check.__dataclass_fields__ if k != "omega"}
    if hasattr(check, "omega"):
        out["n_points"] = int(check.omega.size)
    return _jsonable(out)


@dataclass(frozen=True)
class SolverStats:
    """What the solver reported, plus our own timings.

    Attributes
    ----------
    status : str
        cvxpy status of the final solve (``"optimal"`` or ``"optimal_inaccurate"``).
    solver : str
        Solver name as reported by cvxpy.
    iterations : int
        Interior-point iterations, summed over all solves.
    solve_time : float
        Solver time in seconds, summed over all solves.
    setup_time : float or None
        Solver setup time as reported (Clarabel reports none through cvxpy).
    compile_time : float
        cvxpy canonicalization time in seconds, summed.
    wall_time : float
        Wall-clock time of the whole synthesis call (solves, exchange rounds, checks).
    rounds : int
        Number of solves (exchange rounds; 1 for a direct solve).
    statuses : tuple of str
        Status of every solve.
    inaccurate : bool
        Whether the final solve was ``optimal_inaccurate``.
    """

    status: str
    solver: str
    iterations: int
    solve_time: float
    setup_time: float | None
    compile_time: float
    wall_time: float
    rounds: int
    statuses: tuple[str, ...]
    inaccurate: bool


@dataclass(frozen=True)
class CausalLimit:
    """A zero outside the unit circle that pins every causal filter's sup at ``bound``.

    Attributes
    ----------
    zero : complex
        The zero ``z0`` of the sampled plant, ``|z0| > 1``.
    plant_index : int
        Which plant (of the design set) has it.
    bound : float
        Lower bound on ``sup_w |Q (1 - G L)|`` for every causal FIR ``L`` (1 without
        ``Q``, ``|Q(z0)|`` with a causal stable ``Q``).
    message : str
        The explanation given to the user.
    """

    zero: complex
    plant_index: int
    bound: float
    message: str


@dataclass(frozen=True)
class FrequencyCheck:
    """The objective evaluated on a grid denser than the design grid.

    Attributes
    ----------
    omega : ndarray
        Check frequencies in rad/sample.
    per_plant : ndarray
        ``max_w |Q (1 - G_p L)|`` per plant on the check grid.
    worst : float
        Maximum over plants.
    worst_omega : float
        Frequency of the maximum (rad/sample).
    factor : int
        Density relative to the design grid.
    gain_max : float
        ``max_w |L|`` on the check grid (noise amplification).
    """

    omega: np.ndarray = field(repr=False)
    per_plant: np.ndarray
    worst: float
    worst_omega: float
    factor: int
    gain_max: float


@dataclass(frozen=True)
class PlantSetCheck:
    """The design evaluated on plants it was not designed for.

    Attributes
    ----------
    per_plant : ndarray
        Dense-grid ``max_w |Q (1 - G_p L)|`` for each check plant.
    worst : float
        Maximum over the check plants.
    worst_index : int
        Index of the worst check plant.
    """

    per_plant: np.ndarray
    worst: float
    worst_index: int

    @property
    def n_plants(self) -> int:
        return int(self.per_plant.shape[0])


@dataclass(frozen=True)
class LearningFilterDesign:
    """Result of :func:`synthesize_learning_filter`.

    Unpacks as ``taps, lead, objective = design``.

    Attributes
    ----------
    taps : ndarray
        ``taps[j] = l_{j - lead}``: lead taps first, then causal taps.
    lead : int
        Number of non-causal taps.
    filter : control.TransferFunction
        The *causal part* ``z^-lead L(z) = sum_j taps[j] z^-j`` with the plant's ``dt``.
        python-control cannot represent a non-causal filter as a proper transfer function;
        the learning filter is ``z^lead`` times this one, and with ``window="pre-actuated"``
        the lead is realized by starting the input ``lead`` samples early.
    objective : float
        The design objective *recomputed from the taps* (worst plant): the design-grid
        maximum of ``|Q (1 - G L)|`` (frequency method) or ``sigma_max`` of the lifted map
        (lifted method).
    per_plant : ndarray
        The recomputed objective per design plant.
    solver_objective : float
        What the solver claimed (for comparison only; never used).
    lower_bound : float
        For the exchange method, the optimum on the active subset: the design-grid optimum
        lies in ``[lower_bound, objective]``. Equal to ``solver_objective`` otherwise.
    method : str
        ``"frequency"`` or ``"lifted"``.
    window : str
        ``"pre-actuated"`` or ``"truncated"``.
    exact_toeplitz : bool
        Whether the lifted trial map is an exact Toeplitz section, so that the frequency
        sup bounds its norm for every N (pre-actuated with no Q, or causal).
    N : int or None
        Trial length of the lifted design.
    omega : ndarray or None
        Design grid (rad/sample) of the frequency method.
    offgrid : FrequencyCheck
        Off-grid check of the objective and the filter gain.
    plant_check : PlantSetCheck or None
        Check on ``check_plants``.
    solver : SolverStats
        Solver statistics.
    causal_limit : CausalLimit or None
        Set when ``lead = 0`` and a plant has a zero outside the unit circle.
    messages : tuple of str
        Warnings and explanations, also issued as Python warnings.
    dt : float
        Sample time.
    gain_bound : float or None
        The imposed ``max_w |L| <= gain_bound`` (on the design grid).
    tap_bounds : tuple or None
        The imposed ``(lower, upper)`` tap bounds.
    systems : tuple of control.StateSpace
        The discrete design plants (before the relative-degree shift).
    shifts : tuple of int
        Their relative-degree shifts.
    """

    taps: np.ndarray
    lead: int
    filter: ct.TransferFunction = field(repr=False)
    objective: float
    per_plant: np.ndarray
    solver_objective: float
    lower_bound: float
    method: str
    window: str
    exact_toeplitz: bool
    N: int | None
    omega: np.ndarray | None = field(repr=False)
    offgrid: FrequencyCheck
    plant_check: PlantSetCheck | None
    solver: SolverStats
    causal_limit: CausalLimit | None
    messages: tuple[str, ...]
    dt: float
    gain_bound: float | None
    tap_bounds: tuple | None
    systems: tuple = field(repr=False)
    shifts: tuple[int, ...] = field(repr=False)
    Q: object = field(default=None, repr=False)

    def __iter__(self):
        return iter((self.taps, self.lead, self.objective))

    @property
    def causal_taps(self) -> int:
        return int(self.taps.shape[0] - self.lead)

    def to_dict(self) -> dict:
        """JSON-ready record: taps, lead, the causal-part transfer function, every check."""
        lim = self.causal_limit
        return _jsonable({
            "kind": "learning_filter", "taps": self.taps, "lead": self.lead,
            "causal_taps": self.causal_taps, "dt": self.dt,
            "transfer_function": {
                "num": self.taps, "den": [1.0] + [0.0] * (self.taps.size - 1), "dt": self.dt,
                "note": "causal part z^-lead L(z); the filter is z^lead times this"},
            "method": self.method, "window": self.window,
            "exact_toeplitz": self.exact_toeplitz, "N": self.N,
            "objective": self.objective, "per_plant": self.per_plant,
            "solver_objective": self.solver_objective, "lower_bound": self.lower_bound,
            "design_grid_points": None if self.omega is None else int(self.omega.size),
            "offgrid": _summary(self.offgrid), "plant_check": _summary(self.plant_check),
            "solver": {k: getattr(self.solver, k) for k in self.solver.__dataclass_fields__},
            "causal_limit": None if lim is None else {
                "zero": lim.zero, "plant_index": lim.plant_index, "bound": lim.bound,
                "message": lim.message},
            "messages": list(self.messages), "gain_bound": self.gain_bound,
            "tap_bounds": None if self.tap_bounds is None else [
                [None if not np.isfinite(v) else float(v) for v in side]
                for side in self.tap_bounds],
            "n_plants": len(self.systems), "shifts": list(self.shifts),
        })

    def frequency_response(self, omega) -> np.ndarray:
        """``L(e^{jw})`` (including the lead) at ``omega`` in rad/sample."""
        return fir_frequency_response(self.taps, self.lead, omega)


@dataclass(frozen=True)
class CompensationDesign:
    """Result of :func:`synthesize_compensation_gain`.

    Unpacks as ``taps, lead, objective = design``.

    Attributes
    ----------
    taps, lead : ndarray, int
        FIR taps of ``T_f`` (same convention as :class:`LearningFilterDesign`).
    filter : control.TransferFunction or None
        Causal part ``z^-lead T_f(z)`` (needs ``dt``).
    objective : float
        Recomputed ``max |W (G_d + G T_f F)|`` (frequency) or ``sigma_max`` (lifted), worst
        case over the plant set.
    per_plant : ndarray
        Recomputed objective per plant.
    baseline : float
        The same norm with ``T_f = 0`` (no compensation), for comparison.
    solver_objective, lower_bound : float
        As in :class:`LearningFilterDesign`.
    method : str
        ``"frequency"`` or ``"lifted"``.
    omega : ndarray or None
        Design frequencies.
    offgrid : FrequencyCheck or None
        Off-grid check (only when all maps were given as systems).
    solver : SolverStats
        Solver statistics.
    """

    taps: np.ndarray
    lead: int
    filter: ct.TransferFunction | None = field(repr=False)
    objective: float
    per_plant: np.ndarray
    baseline: float
    solver_objective: float
    lower_bound: float
    method: str
    omega: np.ndarray | None = field(repr=False)
    offgrid: FrequencyCheck | None
    solver: SolverStats

    def __iter__(self):
        return iter((self.taps, self.lead, self.objective))

    def to_dict(self) -> dict:
        """JSON-ready record of the compensation design."""
        return _jsonable({
            "kind": "compensation_gain", "taps": self.taps, "lead": self.lead,
            "objective": self.objective, "per_plant": self.per_plant,
            "baseline": self.baseline, "solver_objective": self.solver_objective,
            "lower_bound": self.lower_bound, "method": self.method,
            "offgrid": _summary(self.offgrid),
            "solver": {k: getattr(self.solver, k) for k in self.solver.__dataclass_fields__},
        })


@dataclass(frozen=True)
class DesignCertificate:
    """Certificate of a synthesized learning filter at trial length N (all plants).

    Attributes
    ----------
    verdict : str
        Worst verdict over the plants (order: divergent, not monotonic, asymptotic only,
        inconclusive, monotonic).
    upper : float
        Largest proven upper bound on ``||T_p||_2`` over plants.
    lower : float
        Largest proven lower bound.
    per_plant : tuple
        One :class:`~liftedilc.certification.certificate.Certificate` per plant (JSON-serializable,
        re-checkable with :func:`~liftedilc.certification.certificate.verify_certificate`).
    N : int
        Trial length.
    window : str
        Trial window of the certified map.
    exact_toeplitz : bool
        ``False`` flags a truncated (same-window) non-causal filter.
    inaccurate_solution : bool
        The synthesis solver reported ``optimal_inaccurate``.
    offgrid : FrequencyCheck
        The design's off-grid check.
    plant_check : PlantSetCheck or None
        The design's check on a denser plant set.
    """

    verdict: str
    upper: float
    lower: float
    per_plant: tuple
    N: int
    window: str
    exact_toeplitz: bool
    inaccurate_solution: bool
    offgrid: FrequencyCheck
    plant_check: PlantSetCheck | None

    def to_dict(self) -> dict:
        """JSON-ready record; each plant's full certificate via its own ``to_dict()``."""
        return _jsonable({
            "verdict": self.verdict, "upper": self.upper, "lower": self.lower, "N": self.N,
            "window": self.window, "exact_toeplitz": self.exact_toeplitz,
            "inaccurate_solution": self.inaccurate_solution,
            "offgrid": _summary(self.offgrid), "plant_check": _summary(self.plant_check),
            "per_plant": [c.to_dict() for c in self.per_plant],
        })


# ----------------------------------------------------------------------------------------
# plants, filters and frequency responses
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Plant:
    system: ct.StateSpace
    shift: int
    real: Realization  # shifted: impulse response g_k = h_{shift+k}
    dt: float


def _prepare_plant(system, dt, name: str) -> _Plant:
    if isinstance(system, LiftedSystem):
        return _Plant(system.system, system.shift, system.realization, system.dt)
    if not isinstance(system, (ct.StateSpace, ct.TransferFunction)):
        raise SystemTypeError(
            f"{name} must be a control.StateSpace, control.TransferFunction or LiftedSystem, "
            f"got {type(system).__name__}")
    lifted = lift(system, 1, dt=dt)
    return _Plant(lifted.system, lifted.shift, lifted.realization, lifted.dt)


def _prepare_plants(plant, dt, name: str) -> list[_Plant]:
    if isinstance(plant, (ct.StateSpace, ct.TransferFunction, LiftedSystem)):
        plants = [_prepare_plant(plant, dt, name)]
    elif isinstance(plant, Sequence) and not isinstance(plant, (str, bytes)):
        if len(plant) == 0:
            raise DimensionError(f"{name} must not be an empty sequence")
        plants = [_prepare_plant(p, dt, f"{name}[{i}]") for i, p in enumerate(plant)]
    else:
        raise SystemTypeError(
            f"{name} must be a python-control system, a LiftedSystem or a sequence of them, "
            f"got {type(plant).__name__}")
    dt0 = plants[0].dt
    for i, p in enumerate(plants):
        if not np.isclose(p.dt, dt0, rtol=1e-12, atol=0):
            raise SampleTimeError(
                f"{name}[{i}] has sample time {p.dt}, but {name}[0] has {dt0}; all plants "
                "must share one sample time")
    return plants


def _check_stable(plants: list[_Plant], name: str) -> None:
    for i, p in enumerate(plants):
        poles = p.real.poles()
        if poles.size and np.max(np.abs(poles)) >= 1 - POLE_TOL:
            k = int(np.argmax(np.abs(poles)))
            raise UnstableLoopError(
                f"{name}[{i}] has a pole at z = {complex(poles[k]):.6g} (|z| = "
                f"{abs(poles[k]):.6g} >= 1): its frequency response does not describe the "
                "trial; close a stabilizing loop first (ILC acts on the closed loop) or use "
                "method='lifted'")


def _realization_response(real: Realization, omega: np.ndarray) -> np.ndarray:
    """``D + C (zI - A)^-1 B`` at ``z = e^{jw}`` (Laub's Hessenberg method).

    The balanced ``A`` is reduced once to upper Hessenberg form ``H = Q^T A Q``; each
    ``(zI - H) x = Q^T B`` is then solved by Gaussian elimination with partial pivoting,
    which on a Hessenberg matrix only compares two adjacent rows, vectorized over all
    frequencies: O(n^2) array operations instead of one n x n LU per frequency.
    """
    omega = np.asarray(omega, dtype=float)
    n = real.order
    if n == 0:
        return np.full(omega.shape, real.D, dtype=complex)
    Ab, T = sla.matrix_balance(real.A, permute=False)
    d = np.diag(T)
    H, Qh = sla.hessenberg(Ab, calc_q=True)
    b = Qh.T @ (real.B[:, 0] / d)
    c = (real.C[0] * d) @ Qh
    out = np.empty(omega.shape, dtype=complex)
    for start in range(0, omega.size, _FREQ_CHUNK):
        z = np.exp(1j * omega[start:start + _FREQ_CHUNK])
        # Layout (row, column, frequency): every operation is on contiguous vectors.
        W = np.repeat(-H.astype(complex)[:, :, None], z.size, axis=2)
        W[np.arange(n), np.arange(n)] += z
        r = np.repeat(b.astype(complex)[:, None], z.size, axis=1)
        for k in range(n - 1):
            swap = np.abs(W[k + 1, k]) > np.abs(W[k, k])
            if np.any(swap):
                top = np.where(swap, W[k + 1, k:], W[k, k:])
                W[k + 1, k:] = np.where(swap, W[k, k:], W[k + 1, k:])
                W[k, k:] = top
                rtop = np.where(swap, r[k + 1], r[k])
                r[k + 1] = np.where(swap, r[k], r[k + 1])
                r[k] = rtop
            f = W[k + 1, k] / W[k, k]
            W[k + 1, k:] -= f * W[k, k:]
            r[k + 1] -= f * r[k]
        x = np.empty_like(r)
        for k in range(n - 1, -1, -1):
            x[k] = (r[k] - np.sum(W[k, k + 1:] * x[k + 1:], axis=0)) / W[k, k]
        out[start:start + _FREQ_CHUNK] = c @ x + real.D
    return out


def fir_frequency_response(taps, lead: int, omega) -> np.ndarray:
    """Frequency response ``sum_j taps[j] e^{-jw(j - lead)}`` of a two-sided FIR filter.

    Parameters
    ----------
    taps : array_like
        ``taps[j] = f_{j - lead}``.
    lead : int
        Number of non-causal taps.
    omega : array_like
        Frequencies in rad/sample.

    Examples
    --------
    >>> from liftedilc.synthesis.core import fir_frequency_response
    >>> H = fir_frequency_response([0.25, 0.5, 0.25], 1, [0.0, 3.141592653589793])
    >>> [round(float(abs(h)), 12) for h in H]  # zero-phase smoother: 1 at DC, 0 at Nyquist
    [1.0, 0.0]
    """
    taps = as_vector(taps, "taps")
    lead = as_int(lead, "lead", minimum=0)
    omega = as_vector(omega, "omega")
    # Horner in z^-1 = e^{-jw} (stable on the unit circle), times the lead factor z^lead.
    zinv = np.exp(-1j * omega)
    return np.polyval(taps[::-1], zinv) * np.exp(1j * omega * lead)


class _Weight:
    """The optional Q filter: a discrete python-control system or FIR ``(taps, lead)``."""

    def __init__(self, Q, dt: float):
        self.source = Q
        if isinstance(Q, (ct.StateSpace, ct.TransferFunction)):
            lifted = lift(Q, 1, dt=dt, shift=0)
            self.real = lifted.realization
            self.taps = None
            self.lead = 0
            poles = self.real.poles()
            self.stable = not poles.size or bool(np.max(np.abs(poles)) < 1 - POLE_TOL)
            self.causal = True
        elif isinstance(Q, tuple) and len(Q) == 2:
            self.real = None
            self.taps = as_vector(Q[0], "Q taps")
            self.lead = as_int(Q[1], "Q lead", minimum=0)
            self.stable = True
            self.causal = self.lead == 0
        else:
            raise SystemTypeError(
                "Q must be None, a discrete python-control system or a tuple (taps, lead), "
                f"got {type(Q).__name__}")

    def response(self, omega: np.ndarray) -> np.ndarray:
        if self.real is not None:
            return _realization_response(self.real, omega)
        return fir_frequency_response(self.taps, self.lead, omega)

    def at(self, z: complex) -> complex:
        if self.real is not None:
            r = self.real
            if r.order == 0:
                return complex(r.D)
            return complex((r.C @ np.linalg.solve(z * np.eye(r.order) - r.A, r.B)).item() + r.D)
        k = np.arange(self.taps.size) - self.lead
        return complex(np.sum(self.taps * z ** (-k.astype(float))))

    def lifted(self, N: int) -> np.ndarray:
        if self.real is not None:
            return CausalToeplitz(self.real.markov(N)).to_dense()
        return Toeplitz(self.taps, self.lead, N).to_dense()


def _grid(grid, name: str = "grid") -> np.ndarray:
    if isinstance(grid, numbers.Integral) and not isinstance(grid, bool):
        M = as_int(grid, name, minimum=2)
        return np.linspace(0.0, np.pi, M)
    omega = as_vector(grid, name)
    if np.any(omega < 0) or np.any(omega > np.pi):
        bad = omega[(omega < 0) | (omega > np.pi)][0]
        raise DimensionError(
            f"{name} frequencies must lie in [0, pi] rad/sample (real filters are symmetric), "
            f"got {bad}")
    return np.sort(omega)


def _dense_grid(omega: np.ndarray, factor: int) -> np.ndarray:
    # Uniform and denser than the design grid, plus the design grid itself.
    n = max(factor * omega.size, 2)
    return np.union1d(np.linspace(0.0, np.pi, n), omega)


def _fir_matrix(n_taps: int, lead: int, omega: np.ndarray) -> np.ndarray:
    k = np.arange(n_taps) - lead
    return np.exp(-1j * np.outer(omega, k))


def _transfer_function(taps: np.ndarray, dt: float | None) -> ct.TransferFunction | None:
    if dt is None:
        return None
    den = np.zeros(taps.size)
    den[0] = 1.0
    return ct.tf(taps.copy(), den, dt)


def _tap_bounds(tap_bounds, n_taps: int):
    if tap_bounds is None:
        return None
    if not isinstance(tap_bounds, (tuple, list)) or len(tap_bounds) != 2:
        raise DimensionError(
            f"tap_bounds must be a pair (lower, upper) of scalars or arrays, got {tap_bounds!r}")
    out = []
    for side, val, default in (("lower", tap_bounds[0], -np.inf),
                               ("upper", tap_bounds[1], np.inf)):
        if val is None:
            out.append(np.full(n_taps, default))
            continue
        arr = np.asarray(val, dtype=float)
        if arr.ndim == 0:
            arr = np.full(n_taps, float(arr))
        if arr.shape != (n_taps,):
            raise DimensionError(
                f"tap_bounds {side} must be a scalar or have length {n_taps}, got shape "
                f"{arr.shape}")
        if np.any(np.isnan(arr)):
            raise DimensionError(f"tap_bounds {side} contains NaN")
        out.append(arr)
    lo, hi = out
    if np.any(lo > hi):
        j = int(np.flatnonzero(lo > hi)[0])
        raise DimensionError(
            f"tap_bounds: lower bound {lo[j]} exceeds upper bound {hi[j]} at tap {j}")
    return lo, hi


# ----------------------------------------------------------------------------------------
# the causal limit and plant inversion
# ----------------------------------------------------------------------------------------
def causal_limit(plant, *, dt: float | None = None, Q=None) -> CausalLimit | None:
    """Detect the bound that pins every causal FIR learning filter at ``sup >= 1``.

    When a stable plant's sampled model has a zero ``z0`` with ``|z0| > 1`` (for a ZOH
    discretization of relative degree >= 3 always: the sampling zero near -3.73), then for
    every causal FIR ``L`` the function ``1 - G(z) L(z)`` is analytic on ``|z| >= 1`` and
    equals 1 at ``z0``; by the maximum-modulus principle ``sup_w |1 - G L| >= 1``. With a
    causal stable weight ``Q`` the bound is ``|Q(z0)|``.

    Parameters
    ----------
    plant : system, LiftedSystem or sequence of them
        The plant (set); the zero of largest modulus over the set is reported.
    dt : float, optional
        Sample time for continuous plants.
    Q : optional
        Weight as in :func:`synthesize_learning_filter`; a non-causal ``Q`` voids the bound.

    Returns
    -------
    CausalLimit or None
        ``None`` when no stable plant has a zero outside the unit circle.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.synthesis.core import causal_limit
    >>> lim = causal_limit(ct.tf([1], [1, 3, 3, 1]), dt=0.1)
    >>> round(lim.zero.real, 3), lim.bound
    (-3.463, 1.0)
    """
    plants = _prepare_plants(plant, dt, "plant")
    weight = None if Q is None else _Weight(Q, plants[0].dt)
    return _causal_limit(plants, weight)


def _causal_limit(plants: list[_Plant], weight: _Weight | None) -> CausalLimit | None:
    if weight is not None and not (weight.causal and weight.stable):
        return None
    best = None
    for i, p in enumerate(plants):
        poles = p.real.poles()
        if poles.size and np.max(np.abs(poles)) >= 1 - POLE_TOL:
            continue  # the maximum-modulus argument needs a stable plant
        z = sampling_zeros(p.system)
        z = z[np.abs(z) > 1 + ZERO_TOL]
        if z.size == 0:
            continue
        z0 = complex(z[np.argmax(np.abs(z))])
        if best is None or abs(z0) > abs(best[1]):
            best = (i, z0)
    if best is None:
        return None
    i, z0 = best
    bound = 1.0 if weight is None else abs(weight.at(z0))
    zs = f"{z0.real:.6g}" if abs(z0.imag) < 1e-12 * abs(z0) else f"{z0:.6g}"
    msg = (
        f"plant {i} has a zero at z0 = {zs} (|z0| = {abs(z0):.6g}) outside the unit circle "
        "(for a ZOH-sampled plant of relative degree >= 3 this is the sampling zero near "
        "-3.73): for every causal learning filter L, 1 - G(z)L(z) is analytic on |z| >= 1 and "
        f"equals 1 at z0, so by maximum modulus sup_w |Q(1 - G L)| >= {bound:.6g}; no causal "
        "filter converges monotonically for every N. Use lead taps (lead > 0) with the "
        "pre-actuated window (the input starts lead samples before the error window).")
    return CausalLimit(zero=z0, plant_index=i, bound=float(bound), message=msg)


def inverse_model_filter(plant, N: int, *, dt: float | None = None) -> CausalToeplitz:
    """The lifted plant inverse ``G_N^-1`` as a learning filter, with the warning it deserves.

    Plant inversion is the textbook 'perfect' learning filter ``L = G^-1`` and the wrong
    one for sampled plants: a zero ``z0`` outside the unit circle (the ZOH sampling zero
    near -3.73 of a relative-degree-3 plant) makes the inverse's impulse response grow
    like ``|z0|^k`` and ``cond(G_N)`` grow like ``|z0|^N``. Never invert G; design lead
    taps with :func:`synthesize_learning_filter` instead.

    Warns
    -----
    InverseGrowthWarning
        When the plant has a zero outside the unit circle (naming it and the growth over N
        samples), or the computed inverse grows past the Toeplitz threshold.

    Examples
    --------
    >>> import warnings, control as ct
    >>> from liftedilc.synthesis.core import inverse_model_filter
    >>> with warnings.catch_warnings(record=True) as w:
    ...     warnings.simplefilter("always")
    ...     Ginv = inverse_model_filter(ct.tf([1], [1, 3, 3, 1]), 20, dt=0.1)
    >>> "never invert" in str(w[-1].message)
    True
    """
    N = as_int(N, "N", minimum=1)
    p = _prepare_plant(plant, dt, "plant")
    G = lift(p.system, N, shift=p.shift)
    z = sampling_zeros(p.system)
    out = z[np.abs(z) > 1 + ZERO_TOL]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InverseGrowthWarning)
        inv = G.inverse()
    growth = float(np.max(np.abs(inv.column)) * abs(G.t0))
    if out.size or caught:
        zs = ", ".join(f"{complex(v):.4g}" for v in out) or "none found"
        zmax = float(np.max(np.abs(out))) if out.size else float("nan")
        warnings.warn(
            f"plant inversion requested: zeros outside the unit circle ({zs}) make the lifted "
            f"inverse grow like |z0|^k (|z0| = {zmax:.4g}; measured growth {growth:.3e} over "
            f"N={N}) and cond(G) grow like |z0|^N; never invert G: use lead taps with "
            "pre-actuation (synthesize_learning_filter(..., lead=...))",
            InverseGrowthWarning, stacklevel=2)
    return inv


# ----------------------------------------------------------------------------------------
# solving
# ----------------------------------------------------------------------------------------
class _StatsAccumulator:
    def __init__(self):
        self.iterations = 0
        self.solve_time = 0.0
        self.setup_time = None
        self.compile_time = 0.0
        self.statuses: list[str] = []
        self.solver = SOLVER

    def finish(self, wall: float) -> SolverStats:
        status = self.statuses[-1]
        return SolverStats(status=status, solver=self.solver, iterations=self.iterations,
                           solve_time=self.solve_time, setup_time=self.setup_time,
                           compile_time=self.compile_time, wall_time=wall,
                           rounds=len(self.statuses), statuses=tuple(self.statuses),
                           inaccurate=status == cp.OPTIMAL_INACCURATE)


def _solve(prob: cp.Problem, stats: _StatsAccumulator, options: dict) -> None:
    """Solve with Clarabel; raise SolverFailedError on any status without a solution."""
    try:
        with warnings.catch_warnings():
            # cvxpy's own "may be inaccurate" warning is replaced by ours.
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            prob.solve(solver=cp.CLARABEL, **options)
    except cp.error.SolverError as exc:
        raise SolverFailedError(
            f"the solver {SOLVER} failed without a status ({exc}); the problem may be badly "
            "scaled or numerically infeasible") from exc
    status = prob.status
    s = prob.solver_stats
    stats.statuses.append(str(status))
    if s is not None:
        stats.solver = s.solver_name or SOLVER
        stats.iterations += int(s.num_iters or 0)
        stats.solve_time += float(s.solve_time or 0.0)
        if s.setup_time is not None:
            stats.setup_time = (stats.setup_time or 0.0) + float(s.setup_time)
    stats.compile_time += float(getattr(prob, "compilation_time", None) or 0.0)
    if status == cp.OPTIMAL or status == cp.OPTIMAL_INACCURATE:
        return
    hint = ""
    if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        hint = " (the constraints admit no filter: relax tap_bounds or gain_bound)"
    raise SolverFailedError(f"the solver {SOLVER} returned status {status!r}{hint}")


def _tap_constraints(x, bounds) -> list:
    if bounds is None:
        return []
    lo, hi = bounds
    cons = []
    if np.any(np.isfinite(lo)):
        k = np.isfinite(lo)
        cons.append(x[np.flatnonzero(k)] >= lo[k])
    if np.any(np.isfinite(hi)):
        k = np.isfinite(hi)
        cons.append(x[np.flatnonzero(k)] <= hi[k])
    return cons


def _soc_rows(t, b: np.ndarray, A: np.ndarray, x):
    """Cones ``|b_k - A_k x| <= t`` on stacked real and imaginary parts."""
    X = cp.vstack([b.real - A.real @ x, b.imag - A.imag @ x])
    bound = t * np.ones(b.size) if isinstance(t, cp.Expression) else np.full(b.size, t)
    return cp.SOC(bound, X, axis=0)


def _minimax_socp(b, A, gain, gain_bound, bounds, options, stats, *, segments,
                  exchange: bool, exchange_tol: float, init_points: int | None):
    """min t s.t. |b - A x| <= t (rows), |gain x| <= gain_bound (rows), tap bounds.

    ``segments``: row ranges of b (one per plant) on which local maxima are searched.
    Returns ``(x, t_lower)``.
    """
    n = A.shape[1]
    K = b.size
    Kg = 0 if gain is None else gain.shape[0]

    def solve(rows, grows):
        x = cp.Variable(n)
        t = cp.Variable()
        cons = [_soc_rows(t, b[rows], A[rows], x)]
        if gain is not None and grows.size:
            cons.append(_soc_rows(gain_bound, np.zeros(grows.size), -gain[grows], x))
        cons += _tap_constraints(x, bounds)
        prob = cp.Problem(cp.Minimize(t), cons)
        _solve(prob, stats, options)
        if x.value is None:
            raise SolverFailedError(
                f"the solver {SOLVER} returned status {prob.status!r} without a solution")
        return np.asarray(x.value, dtype=float), float(t.value)

    if not exchange:
        return solve(np.arange(K), np.arange(Kg))

    per = init_points if init_points is not None else max(2 * n, 64)
    rows = np.unique(np.concatenate([
        np.linspace(a, e - 1, min(per, e - a)).round().astype(int) for a, e in segments]))
    grows = (np.unique(np.linspace(0, Kg - 1, min(per, Kg)).round().astype(int))
             if Kg else np.zeros(0, dtype=int))
    for _ in range(EXCHANGE_MAX_ROUNDS):
        x, t = solve(rows, grows)
        r = np.abs(b - A @ x)
        lvl = max(t, 0.0)
        new = _violators(r, lvl * (1 + exchange_tol) + 1e-12, segments, rows)
        gnew = np.zeros(0, dtype=int)
        if Kg:
            gr = np.abs(gain @ x)
            gnew = _violators(gr, gain_bound * (1 + exchange_tol) + 1e-12, [(0, Kg)], grows)
        if new.size == 0 and gnew.size == 0:
            return x, t
        rows = np.union1d(rows, new)
        grows = np.union1d(grows, gnew)
    # No convergence within the round budget: the full grid is always correct.
    return solve(np.arange(K), np.arange(Kg))


def _violators(r, level, segments, have) -> np.ndarray:
    """Local maxima of ``r`` above ``level`` (per segment), not yet in ``have``."""
    out = []
    for a, e in segments:
        seg = r[a:e]
        if seg.size == 1:
            peaks = np.array([0]) if seg[0] > level else np.zeros(0, dtype=int)
        else:
            left = np.concatenate([[True], seg[1:] >= seg[:-1]])
            right = np.concatenate([seg[:-1] >= seg[1:], [True]])
            peaks = np.flatnonzero(left & right & (seg > level))
        out.append(a + peaks)
    new = np.setdiff1d(np.concatenate(out), have)
    if new.size == 0:
        # Plateaus of violators without a strict local maximum: take the worst ones.
        viol = np.setdiff1d(np.flatnonzero(r > level), have)
        new = viol[np.argsort(r[viol])[::-1][:64]]
    return new


def _sdp(blocks, gain, gain_bound, bounds, options, stats, *, toeplitz: bool = False):
    """min t s.t. sigma_max(B_p - sum_j x_j A_pj) <= t for every block p.

    ``toeplitz=True`` declares every ``X_p`` square Toeplitz (up to rounding). Then
    ``Y = X J`` (``J`` the exchange matrix) is a symmetric Hankel matrix with the same
    singular values, and ``sigma_max(X) <= t`` becomes ``-t I <= Y <= t I``: two N x N
    LMIs instead of one of size 2N, measured 2-4 times faster in Clarabel at N = 50.
    """
    n = blocks[0][1].shape[0]
    x = cp.Variable(n)
    t = cp.Variable()
    cons = []
    for B, As in blocks:
        Nr, Nc = B.shape
        if toeplitz:
            B, As = B[:, ::-1], As[:, :, ::-1]
        # Flattened in C order: entry (i, k) of the matrix is row i*Nc + k.
        lin = As.reshape(n, Nr * Nc).T @ x
        X = B - cp.reshape(lin, (Nr, Nc), order="C")
        if toeplitz:
            Y = (X + X.T) / 2  # exact symmetry for cvxpy; X is symmetric up to rounding
            eye = np.eye(Nr)
            cons += [t * eye - Y >> 0, t * eye + Y >> 0]
        else:
            cons.append(cp.sigma_max(X) <= t)
    if gain is not None:
        cons.append(_soc_rows(gain_bound, np.zeros(gain.shape[0]), -gain, x))
    cons += _tap_constraints(x, bounds)
    prob = cp.Problem(cp.Minimize(t), cons)
    _solve(prob, stats, options)
    if x.value is None:
        raise SolverFailedError(
            f"the solver {SOLVER} returned status {prob.status!r} without a solution")
    return np.asarray(x.value, dtype=float), float(t.value)


# ----------------------------------------------------------------------------------------
# lifted learning maps
# ----------------------------------------------------------------------------------------
def _shift_sections(g: np.ndarray, n_taps: int, lead: int, N: int, window: str) -> np.ndarray:
    """``M_j`` with ``(G L)_N = sum_j taps[j] M_j``: shape ``(n_taps, N, N)``.

    Pre-actuated: ``M_j[i, i'] = g_{i - i' - o_j}`` (``o_j = j - lead``), the exact
    Toeplitz section. Truncated: columns with ``i' + o_j < 0`` vanish (the lead tap
    would act before the trial starts).
    """
    idx = np.arange(N)
    D = idx[:, None] - idx[None, :]
    out = np.zeros((n_taps, N, N))
    for j in range(n_taps):
        o = j - lead
        d = D - o
        Mj = np.where(d >= 0, g[np.clip(d, 0, g.size - 1)], 0.0)
        Mj[d >= g.size] = 0.0
        if window == "truncated" and o < 0:
            Mj[:, : -o] = 0.0
        out[j] = Mj
    return out


def _markov(p: _Plant, n: int) -> np.ndarray:
    r = p.real
    return markov_parameters(r.A, r.B, r.C, r.D, n)


def _map_taps(g: np.ndarray, taps: np.ndarray, lead: int, N: int) -> np.ndarray:
    """Taps of ``1 - G L`` from offset ``-lead`` to ``N - 1``: ``c = delta - g * l``."""
    c = -sig.convolve(taps, g[: N + lead], method="auto")[: N + lead]
    c = np.concatenate([c, np.zeros(N + lead - c.size)])
    c[lead] += 1.0
    return c


def design_trial_map(design: LearningFilterDesign, N: int, *, plant=None, dt=None,
                     window: str | None = None):
    """The lifted error map ``T = Q_N (I - G L)_N`` of a design on a trial of N samples.

    Parameters
    ----------
    design : LearningFilterDesign
        The synthesized filter.
    N : int
        Trial length.
    plant : system, optional
        Another plant (default: the first design plant).
    dt : float, optional
        Sample time for a continuous ``plant``.
    window : str, optional
        Override the design's window.

    Returns
    -------
    Toeplitz or ndarray
        An exact two-sided :class:`~liftedilc.operators.toeplitz.Toeplitz` section (pre-actuated
        window without Q, or causal), else the dense N x N matrix.
    """
    N = as_int(N, "N", minimum=1)
    window = design.window if window is None else check_choice(window, "window", WINDOWS)
    if plant is None:
        p = _Plant(design.systems[0], design.shifts[0],
                   lift(design.systems[0], 1, shift=design.shifts[0]).realization, design.dt)
    else:
        p = _prepare_plant(plant, dt if dt is not None else design.dt, "plant")
        if not np.isclose(p.dt, design.dt, rtol=1e-12, atol=0):
            raise SampleTimeError(f"plant has sample time {p.dt}, the design {design.dt}")
    weight = None if design.Q is None else _Weight(design.Q, design.dt)
    return _trial_map(p, design.taps, design.lead, N, window, weight)


def _trial_map(p: _Plant, taps, lead, N, window, weight):
    g = _markov(p, N + lead)
    exact = window == "pre-actuated" or lead == 0
    section = Toeplitz(_map_taps(g, taps, lead, N), lead, N)
    if weight is None and exact:
        return section
    T = section.to_dense()
    if not exact:
        # Truncated window: the lead taps acting before the trial start are missing.
        T[:, :lead] += _boundary_correction(g, taps, lead, N)
    if weight is not None:
        T = weight.lifted(N) @ T
    return T


def learning_update(design: LearningFilterDesign, e, *, window: str | None = None) -> np.ndarray:
    """The input correction ``Delta u = L e`` of one trial.

    With the pre-actuated window the result has ``N + lead`` samples, ``Delta u(-lead ..
    N-1)``; with the truncated window ``N`` samples ``Delta u(0 .. N-1)``.

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc.synthesis.core import synthesize_learning_filter, learning_update
    >>> d = synthesize_learning_filter(ct.tf([2.0], [1], dt=1.0), causal_taps=1, grid=16)
    >>> learning_update(d, np.ones(3)).round(6)
    array([0.5, 0.5, 0.5])
    """
    window = design.window if window is None else check_choice(window, "window", WINDOWS)
    e = as_vector(e, "e")
    N, lead = e.size, design.lead
    full = sig.convolve(design.taps, e, method="auto")  # index n <-> offset n - lead
    if window == "pre-actuated":
        return full[: N + lead]
    return full[lead: lead + N]


# ----------------------------------------------------------------------------------------
# learning-filter synthesis
# ----------------------------------------------------------------------------------------
def synthesize_learning_filter(
    plant, causal_taps: int = 32, lead: int = 0, *, method: str = "frequency",
    dt: float | None = None, Q=None, grid=DEFAULT_GRID, N: int | None = None,
    window: str = "pre-actuated", gain_bound: float | None = None, tap_bounds=None,
    check_plants=None, offgrid_factor: int = OFFGRID_FACTOR,
    max_lifted_N: int = MAX_LIFTED_N, exchange: bool = True,
    exchange_tol: float = EXCHANGE_TOL, solver_options: dict | None = None,
) -> LearningFilterDesign:
    """Synthesize an FIR learning filter minimizing the worst-case ``||Q (I - G L)||``.

    Parameters
    ----------
    plant : system, LiftedSystem or sequence of them
        The plant, or a finite plant set for a robust design (minimize the worst case).
        Continuous systems are ZOH-sampled with ``dt``. For ``method="frequency"`` the
        plants must be stable (ILC acts on a stabilized closed loop).
    causal_taps : int
        Number of causal taps (offsets ``0 .. causal_taps-1``), at least 1.
    lead : int
        Number of non-causal taps (offsets ``-lead .. -1``).
    method : {"frequency", "lifted"}
        Frequency-sampled SOCP on ``grid``, or lifted SDP on a trial of ``N`` samples.
    dt : float, optional
        Sample time for continuous plants.
    Q : optional
        Weight: a discrete python-control system or an FIR ``(taps, lead)``.
    grid : int or array_like
        Number of design frequencies (uniform on [0, pi]) or the frequencies in rad/sample.
    N : int, optional
        Trial length of the lifted SDP (required for ``method="lifted"``).
    window : {"pre-actuated", "truncated"}
        Trial window (see the module docs). The lifted SDP designs for this window; the
        frequency design assumes the pre-actuated one and the result flags a truncated one.
    gain_bound : float, optional
        Noise-amplification bound ``max_w |L(e^jw)| <= gain_bound`` on the design grid.
    tap_bounds : (lower, upper), optional
        Scalar or per-tap bounds (``None`` for no bound on a side).
    check_plants : sequence of systems, optional
        A denser plant set to check the design on (a robust design on a few plants is no
        guarantee for the box they sample).
    offgrid_factor : int
        The off-grid check uses this many times more frequencies than the design grid.
    max_lifted_N : int
        Cap on ``N`` for the lifted SDP (Clarabel's SDP cost grows fast, see module docs).
    exchange : bool
        Solve the frequency SOCP by the exchange method (default) or at once.
    exchange_tol : float
        Relative optimality gap at which the exchange stops.
    solver_options : dict, optional
        Extra keyword arguments for Clarabel (through ``cvxpy.Problem.solve``).

    Returns
    -------
    LearningFilterDesign
        Unpacks as ``taps, lead, objective``.

    Raises
    ------
    SolverFailedError
        The solver returned no solution (infeasible constraints, numerical failure).
    UnstableLoopError
        An unstable plant with ``method="frequency"``.
    DimensionError
        ``N`` above ``max_lifted_N`` (with the reason), bad tap counts or bounds.

    Warns
    -----
    CausalLimitWarning
        ``lead = 0`` and a plant has a zero outside the unit circle (see module docs).
    InaccurateSolutionWarning
        The solver reported ``optimal_inaccurate`` (recorded in ``solver.inaccurate``).

    Examples
    --------
    A static plant ``G = 2``: the optimum ``L = 1/2`` reaches zero.

    >>> import control as ct
    >>> from liftedilc.synthesis.core import synthesize_learning_filter
    >>> taps, lead, objective = synthesize_learning_filter(ct.tf([2.0], [1], dt=1.0),
    ...                                                    causal_taps=1, grid=16)
    >>> round(float(taps[0]), 6), lead, objective < 1e-6
    (0.5, 0, True)
    """
    t_start = time.perf_counter()
    causal_taps = as_int(causal_taps, "causal_taps", minimum=1)
    lead = as_int(lead, "lead", minimum=0)
    method = check_choice(method, "method", METHODS)
    window = check_choice(window, "window", WINDOWS)
    offgrid_factor = as_int(offgrid_factor, "offgrid_factor", minimum=1)
    max_lifted_N = as_int(max_lifted_N, "max_lifted_N", minimum=1)
    exchange_tol = as_positive(exchange_tol, "exchange_tol")
    if gain_bound is not None:
        gain_bound = as_positive(gain_bound, "gain_bound")
    options = _solver_options(solver_options)
    n_taps = lead + causal_taps
    bounds = _tap_bounds(tap_bounds, n_taps)

    plants = _prepare_plants(plant, dt, "plant")
    dt_plant = plants[0].dt
    weight = None if Q is None else _Weight(Q, dt_plant)
    checks = None if check_plants is None else _prepare_plants(check_plants, dt, "check_plants")
    if checks is not None:
        for i, p in enumerate(checks):
            if not np.isclose(p.dt, dt_plant, rtol=1e-12, atol=0):
                raise SampleTimeError(
                    f"check_plants[{i}] has sample time {p.dt}, the design plants {dt_plant}")

    if method == "frequency":
        _check_stable(plants, "plant")
        if checks is not None:
            _check_stable(checks, "check_plants")
        omega = _grid(grid)
    else:
        if N is None:
            raise DimensionError("method='lifted' needs the trial length N=")
        N = as_int(N, "N", minimum=1)
        if N > max_lifted_N:
            raise DimensionError(
                f"N={N} exceeds max_lifted_N={max_lifted_N} for the lifted SDP: Clarabel's "
                "cost grows like N^5-N^6 (PSD cones of N(N+1)/2 entries; measured 7-10 s at "
                "N = 50, 21 s at N = 60, minutes at N = 100). Use method='frequency' and "
                "certify at your N with certify_design, or raise max_lifted_N deliberately")
        omega = _grid(grid)

    messages: list[str] = []
    limit = _causal_limit(plants, weight) if lead == 0 else None
    if limit is not None:
        messages.append(limit.message)
        warnings.warn(limit.message, CausalLimitWarning, stacklevel=2)
    if lead > 0 and window == "truncated":
        msg = (f"window='truncated' with lead={lead}: the lead taps are cut at the trial start, "
               "I - G L is not a Toeplitz section and the frequency bound does not hold for it; "
               "certify at your N (certify_design) or use window='pre-actuated'")
        messages.append(msg)

    # Frequency data shared by the design and the checks.
    Phi = _fir_matrix(n_taps, lead, omega)
    Gw = np.array([_realization_response(p.real, omega) for p in plants])
    Qw = np.ones(omega.size, dtype=complex) if weight is None else weight.response(omega)
    gain_rows = None
    stats = _StatsAccumulator()

    if method == "frequency":
        A = (Qw * Gw)[:, :, None] * Phi[None]          # (P, M, n)
        b = np.broadcast_to(Qw, Gw.shape)
        scale = float(np.max(np.abs(Qw * Gw)))
        if scale == 0.0:
            raise DimensionError("the weighted plant response Q G is zero on the whole grid")
        A = A.reshape(-1, n_taps) / scale
        b = np.ascontiguousarray(b).reshape(-1)
        if gain_bound is not None:
            # |L| = |Phi x| / scale <= gain_bound, normalized to a unit bound: the plant's
            # scale (|G| ~ 1e-6 for the AMB) would otherwise make the rows badly scaled.
            gain_rows = Phi / (gain_bound * scale)
        M = omega.size
        segments = [(k * M, (k + 1) * M) for k in range(len(plants))]
        sb = None if bounds is None else (bounds[0] * scale, bounds[1] * scale)
        x, t_low = _minimax_socp(b, A, gain_rows, None if gain_bound is None else 1.0, sb,
                                 options, stats,
                                 segments=segments, exchange=exchange,
                                 exchange_tol=exchange_tol, init_points=None)
        taps = x / scale
        per_plant = np.max(np.abs(Qw * (1 - Gw * (Phi @ taps))), axis=1)
        solver_obj = lower = t_low
    else:
        blocks = []
        gs = [_markov(p, N + lead) for p in plants]
        scale = max(float(np.sum(np.abs(g[:N]))) for g in gs)
        if scale == 0.0:
            raise DimensionError("the plant's lifted operator is zero")
        Qn = None if weight is None else weight.lifted(N)
        for g in gs:
            Ms = _shift_sections(g, n_taps, lead, N, window) / scale
            B = np.eye(N)
            if Qn is not None:
                Ms = np.einsum("ik,jkl->jil", Qn, Ms)
                B = Qn
            blocks.append((B, Ms))
        if gain_bound is not None:
            gain_rows = Phi / (gain_bound * scale)
        sb = None if bounds is None else (bounds[0] * scale, bounds[1] * scale)
        toeplitz = (weight is None and (window == "pre-actuated" or lead == 0)) or (
            lead == 0 and weight.causal)
        x, t_low = _sdp(blocks, gain_rows, None if gain_bound is None else 1.0, sb, options,
                        stats, toeplitz=toeplitz)
        taps = x / scale
        per_plant = np.array([np.linalg.norm(B - np.tensordot(x, Ms, axes=1), 2)
                              for B, Ms in blocks])
        solver_obj = lower = t_low

    objective = float(np.max(per_plant))
    if stats.statuses[-1] == cp.OPTIMAL_INACCURATE:
        msg = (f"{SOLVER} reported an inaccurate solution (status 'optimal_inaccurate'); the "
               f"recomputed objective is {objective:.6g} (solver claimed {solver_obj:.6g})")
        messages.append(msg)
        warnings.warn(msg, InaccurateSolutionWarning, stacklevel=2)

    # Off-grid check of the objective and the filter gain.
    dense = _dense_grid(omega, offgrid_factor)
    offgrid = _frequency_check(plants, taps, lead, weight, dense, offgrid_factor)
    if method == "frequency" and offgrid.worst > objective * (1 + 1e-3) + 1e-9:
        messages.append(
            f"off the design grid the objective reaches {offgrid.worst:.6g} at w = "
            f"{offgrid.worst_omega:.6g} rad/sample (design grid: {objective:.6g}); refine the "
            "grid near that frequency")
    plant_check = None
    if checks is not None:
        chk = _frequency_check(checks, taps, lead, weight, dense, offgrid_factor)
        k = int(np.argmax(chk.per_plant))
        plant_check = PlantSetCheck(per_plant=chk.per_plant, worst=float(chk.per_plant[k]),
                                    worst_index=k)
        if plant_check.worst >= 1:
            messages.append(
                f"check plant {k} reaches sup |Q(1 - G L)| = {plant_check.worst:.6g} >= 1 on "
                "the dense grid: the robust design does not cover the check set")
    elif len(plants) > 1:
        messages.append(
            f"robust design over {len(plants)} plants: pass check_plants= (a denser set, e.g. "
            "the box corners) to check plants the design did not see")

    exact = (lead == 0 and (weight is None or weight.causal)) or (
        window == "pre-actuated" and weight is None)
    return LearningFilterDesign(
        taps=taps, lead=lead, filter=_transfer_function(taps, dt_plant), objective=objective,
        per_plant=per_plant, solver_objective=float(solver_obj), lower_bound=float(lower),
        method=method, window=window, exact_toeplitz=bool(exact),
        N=N if method == "lifted" else None,
        omega=omega if method == "frequency" else None, offgrid=offgrid,
        plant_check=plant_check, solver=stats.finish(time.perf_counter() - t_start),
        causal_limit=limit, messages=tuple(messages), dt=dt_plant, gain_bound=gain_bound,
        tap_bounds=None if bounds is None else (bounds[0].copy(), bounds[1].copy()),
        systems=tuple(p.system for p in plants), shifts=tuple(p.shift for p in plants), Q=Q)


def _solver_options(solver_options) -> dict:
    if solver_options is None:
        return {}
    if not isinstance(solver_options, dict):
        raise SystemTypeError(
            f"solver_options must be a dict, got {type(solver_options).__name__}")
    if "solver" in solver_options:
        raise DimensionError("solver_options must not choose the solver: it is always Clarabel")
    return dict(solver_options)


def _frequency_check(plants, taps, lead, weight, omega, factor) -> FrequencyCheck:
    Lw = fir_frequency_response(taps, lead, omega)
    Qw = np.ones(omega.size, dtype=complex) if weight is None else weight.response(omega)
    vals = np.array([np.abs(Qw * (1 - _realization_response(p.real, omega) * Lw))
                     for p in plants])
    per = vals.max(axis=1)
    k = int(np.argmax(per))
    return FrequencyCheck(omega=omega, per_plant=per, worst=float(per[k]),
                          worst_omega=float(omega[int(np.argmax(vals[k]))]), factor=factor,
                          gain_max=float(np.max(np.abs(Lw))))


# ----------------------------------------------------------------------------------------
# compensation-gain synthesis
# ----------------------------------------------------------------------------------------
def _response_array(value, omega, dt, name: str) -> np.ndarray:
    if isinstance(value, (ct.StateSpace, ct.TransferFunction)):
        if omega is None:
            raise DimensionError(f"{name} is a system: give the frequencies omega=")
        lifted = lift(value, 1, dt=dt, shift=0)
        return _realization_response(lifted.realization, omega)[None]
    arr = np.asarray(value, dtype=complex)
    if arr.ndim == 0:
        return np.full((1, 1), complex(arr))
    if arr.ndim == 1:
        arr = arr[None]
    if arr.ndim != 2:
        raise DimensionError(
            f"{name} must be a frequency response of shape (M,) or (P, M), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise DimensionError(f"{name} contains non-finite values")
    return arr


def synthesize_compensation_gain(
    disturbance, input, estimate, n_taps: int = 16, lead: int = 0, *,
    method: str = "frequency", omega=None, dt: float | None = None, weight=None,
    gain_bound: float | None = None, tap_bounds=None, offgrid_factor: int = OFFGRID_FACTOR,
    max_lifted_N: int = MAX_LIFTED_N, exchange: bool = True,
    exchange_tol: float = EXCHANGE_TOL, solver_options: dict | None = None,
) -> CompensationDesign:
    """Synthesize the FIR compensation gain ``T_f`` minimizing the residual disturbance map.

    In the composite ESO-ILC scheme the disturbance reaches the error through
    ``G_d + G T_f F``: the direct path ``G_d``, and the compensation ``u = ... + T_f d_hat``
    of the disturbance estimate ``d_hat = F d`` through the input path ``G``. This solves

        min_{taps} max_{p, w} |W(w) (G_d,p(w) + G_p(w) T_f(w) F_p(w))|

    (frequency method, an SOCP) or ``min sigma_max(G_d + G T_f F)`` over lifted N x N
    operators (lifted method, an SDP; ``T_f`` is then the truncated Toeplitz of the taps).

    Parameters
    ----------
    disturbance, input, estimate : array_like or system
        Frequency method: complex responses on ``omega`` of shape ``(M,)`` (or ``(P, M)``
        for a plant set; shapes broadcast), or discrete python-control systems evaluated on
        ``omega``. Lifted method: N x N arrays (or liftedilc operators), or ``(P, N, N)``.
    n_taps : int
        Total number of taps (``lead`` of them non-causal).
    lead : int
        Number of non-causal taps.
    method : {"frequency", "lifted"}
        As in :func:`synthesize_learning_filter`.
    omega : array_like or int, optional
        Design frequencies in rad/sample (required for arrays; an int gives a uniform grid).
    dt : float, optional
        Sample time (for systems, and for the result's transfer function).
    weight : array_like or system, optional
        Frequency weight ``W``.
    gain_bound : float, optional
        ``max_w |T_f| <= gain_bound`` on the design grid.
    tap_bounds, offgrid_factor, max_lifted_N, exchange, exchange_tol, solver_options
        As in :func:`synthesize_learning_filter`.

    Returns
    -------
    CompensationDesign
        Unpacks as ``taps, lead, objective``.

    Examples
    --------
    If ``G_d = -G F`` then ``T_f = 1`` cancels the disturbance completely:

    >>> import numpy as np
    >>> from liftedilc.synthesis.core import synthesize_compensation_gain
    >>> w = np.linspace(0, np.pi, 64)
    >>> G = 1 / (1 - 0.5 * np.exp(-1j * w)); F = np.ones(64)
    >>> d = synthesize_compensation_gain(-G * F, G, F, n_taps=2, omega=w)
    >>> np.round(d.taps, 6) + 0.0, d.objective < 1e-6
    (array([1., 0.]), True)
    """
    t_start = time.perf_counter()
    n_taps = as_int(n_taps, "n_taps", minimum=1)
    lead = as_int(lead, "lead", minimum=0)
    if lead >= n_taps:
        raise DimensionError(f"lead={lead} must be smaller than n_taps={n_taps}")
    method = check_choice(method, "method", METHODS)
    offgrid_factor = as_int(offgrid_factor, "offgrid_factor", minimum=1)
    exchange_tol = as_positive(exchange_tol, "exchange_tol")
    if gain_bound is not None:
        gain_bound = as_positive(gain_bound, "gain_bound")
    if dt is not None:
        dt = as_positive(dt, "dt")
    options = _solver_options(solver_options)
    bounds = _tap_bounds(tap_bounds, n_taps)
    stats = _StatsAccumulator()

    if method == "lifted":
        return _compensation_lifted(disturbance, input, estimate, n_taps, lead, dt, bounds,
                                    as_int(max_lifted_N, "max_lifted_N", minimum=1),
                                    gain_bound, options, stats, t_start)

    if omega is None:
        raise DimensionError("method='frequency' needs the design frequencies omega=")
    omega = _grid(omega, "omega")
    systems = [v for v in (disturbance, input, estimate, weight)
               if isinstance(v, (ct.StateSpace, ct.TransferFunction))]
    all_systems = len(systems) == (3 + (weight is not None))
    resp = [_response_array(v, omega, dt, name) for v, name in
            ((disturbance, "disturbance"), (input, "input"), (estimate, "estimate"))]
    Wr = (np.ones((1, omega.size), dtype=complex) if weight is None
          else _response_array(weight, omega, dt, "weight"))
    for arr, name in zip(resp + [Wr], ("disturbance", "input", "estimate", "weight"),
                         strict=True):
        if arr.shape[1] != omega.size:
            raise DimensionError(
                f"{name} has {arr.shape[1]} frequency points, omega has {omega.size}")
    try:
        Gd, G, F, W = np.broadcast_arrays(*resp, Wr)
    except ValueError as exc:
        raise DimensionError(
            "disturbance, input, estimate and weight have incompatible plant-set sizes "
            f"{[a.shape[0] for a in resp + [Wr]]}") from exc
    Phi = _fir_matrix(n_taps, lead, omega)
    b = W * Gd
    a = -(W * G * F)
    scale = float(np.max(np.abs(a)))
    if scale == 0.0:
        raise DimensionError("the compensation path W G F is zero on the whole grid")
    # Normalize the residual by the uncompensated one (disturbance maps of a bearing are
    # ~1e-12 m/N: the solver's absolute tolerances would swamp them) and the taps by the
    # compensation path; the gain rows by the bound.
    bscale = float(np.max(np.abs(b))) or 1.0
    A = (a[:, :, None] * Phi[None]).reshape(-1, n_taps) / (scale * bscale)
    P, M = Gd.shape
    segments = [(k * M, (k + 1) * M) for k in range(P)]
    sb = None if bounds is None else (bounds[0] * scale, bounds[1] * scale)
    gain_rows = None if gain_bound is None else Phi / (gain_bound * scale)
    x, t_low = _minimax_socp(np.ascontiguousarray(b).reshape(-1) / bscale, A, gain_rows,
                             None if gain_bound is None else 1.0, sb, options, stats,
                             segments=segments, exchange=exchange, exchange_tol=exchange_tol,
                             init_points=None)
    t_low *= bscale
    taps = x / scale
    Tw = Phi @ taps
    per_plant = np.max(np.abs(W * (Gd + G * Tw * F)), axis=1)
    baseline = float(np.max(np.abs(W * Gd)))
    objective = float(np.max(per_plant))
    _warn_inaccurate(stats, objective, t_low)
    offgrid = None
    if all_systems:
        dense = _dense_grid(omega, offgrid_factor)
        r = [_response_array(v, dense, dt, n) for v, n in
             ((disturbance, "disturbance"), (input, "input"), (estimate, "estimate"))]
        Wd = np.ones((1, dense.size)) if weight is None else _response_array(
            weight, dense, dt, "weight")
        Td = fir_frequency_response(taps, lead, dense)
        vals = np.abs(Wd * (r[0] + r[1] * Td * r[2]))
        per = vals.max(axis=1)
        k = int(np.argmax(per))
        offgrid = FrequencyCheck(omega=dense, per_plant=per, worst=float(per[k]),
                                 worst_omega=float(dense[int(np.argmax(vals[k]))]),
                                 factor=offgrid_factor, gain_max=float(np.max(np.abs(Td))))
    return CompensationDesign(
        taps=taps, lead=lead, filter=_transfer_function(taps, dt), objective=objective,
        per_plant=per_plant, baseline=baseline, solver_objective=t_low, lower_bound=t_low,
        method="frequency", omega=omega, offgrid=offgrid,
        solver=stats.finish(time.perf_counter() - t_start))


def _warn_inaccurate(stats: _StatsAccumulator, objective: float, claimed: float) -> None:
    if stats.statuses[-1] == cp.OPTIMAL_INACCURATE:
        warnings.warn(
            f"{SOLVER} reported an inaccurate solution (status 'optimal_inaccurate'); the "
            f"recomputed objective is {objective:.6g} (solver claimed {claimed:.6g})",
            InaccurateSolutionWarning, stacklevel=3)


def _as_operator_stack(value, name: str) -> np.ndarray:
    if isinstance(value, (CausalToeplitz, Toeplitz)):
        arr = value.to_dense()[None]
    else:
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 2:
            arr = arr[None]
    if arr.ndim != 3 or arr.shape[1] != arr.shape[2]:
        raise DimensionError(
            f"{name} must be an N x N operator (or a (P, N, N) stack), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise DimensionError(f"{name} contains non-finite values")
    return arr


def _compensation_lifted(disturbance, input, estimate, n_taps, lead, dt, bounds, max_N,
                         gain_bound, options, stats, t_start) -> CompensationDesign:
    Gd = _as_operator_stack(disturbance, "disturbance")
    G = _as_operator_stack(input, "input")
    F = _as_operator_stack(estimate, "estimate")
    N = Gd.shape[1]
    for arr, name in ((G, "input"), (F, "estimate")):
        if arr.shape[1] != N:
            raise DimensionError(f"{name} is {arr.shape[1]} x {arr.shape[1]}, disturbance "
                                 f"{N} x {N}")
    if N > max_N:
        raise DimensionError(
            f"N={N} exceeds max_lifted_N={max_N} for the lifted SDP (an LMI of size 2N; "
            "measured 13 s at N = 50); use method='frequency' or raise max_lifted_N")
    try:
        Gd, G, F = np.broadcast_arrays(Gd, G, F)
    except ValueError as exc:
        raise DimensionError("disturbance, input and estimate have incompatible plant-set "
                             "sizes") from exc
    idx = np.arange(N)
    S = np.array([(idx[:, None] - idx[None, :] == j - lead).astype(float)
                  for j in range(n_taps)])  # truncated shift sections
    blocks = []
    scale = max(float(np.linalg.norm(G[p] @ F[p], 2)) for p in range(G.shape[0]))
    if scale == 0.0:
        raise DimensionError("the compensation path G F is zero")
    baseline = float(max(np.linalg.norm(Gd[p], 2) for p in range(Gd.shape[0])))
    bscale = baseline or 1.0  # residual relative to the uncompensated map (see frequency)
    for p in range(Gd.shape[0]):
        As = -np.einsum("ik,jkl,lm->jim", G[p], S, F[p]) / (scale * bscale)
        blocks.append((Gd[p] / bscale, As))
    omega = np.linspace(0.0, np.pi, DEFAULT_GRID)
    Phi = _fir_matrix(n_taps, lead, omega)
    gain_rows = None if gain_bound is None else Phi / (gain_bound * scale)
    sb = None if bounds is None else (bounds[0] * scale, bounds[1] * scale)
    x, t_low = _sdp(blocks, gain_rows, None if gain_bound is None else 1.0, sb, options, stats)
    t_low *= bscale
    taps = x / scale
    per_plant = bscale * np.array([np.linalg.norm(B - np.tensordot(x, As, axes=1), 2)
                                   for B, As in blocks])
    objective = float(np.max(per_plant))
    _warn_inaccurate(stats, objective, t_low)
    return CompensationDesign(
        taps=taps, lead=lead, filter=_transfer_function(taps, dt), objective=objective,
        per_plant=per_plant, baseline=baseline, solver_objective=t_low, lower_bound=t_low,
        method="lifted", omega=None, offgrid=None,
        solver=stats.finish(time.perf_counter() - t_start))


# ----------------------------------------------------------------------------------------
# certification at the user's N
# ----------------------------------------------------------------------------------------
_VERDICT_ORDER = ("divergent", "not monotonic", "asymptotic only", "inconclusive", "monotonic")


def certify_design(design: LearningFilterDesign, N: int, *, plants=None,
                   dt: float | None = None, window: str | None = None,
                   dense_max_n: int = DENSE_CERTIFY_MAX_N, store_inputs: bool = True,
                   **certify_options) -> DesignCertificate:
    """Certify a synthesized learning filter's trial map at trial length ``N``.

    The map ``T_p = Q_N (I - G_p L)_N`` of every design plant (or of the given
    ``plants``) is certified by :func:`liftedilc.certification.certify.certify`, which brackets
    ``||T_p||_2`` between a rigorous upper bound and a witness lower bound and gives the
    verdict. What it is handed:

    * pre-actuated window without ``Q`` (or a causal filter): the exact two-sided
      :class:`~liftedilc.operators.toeplitz.Toeplitz` section (frequency bound of its N-tap symbol,
      sinusoid witness, dense SVD for small N);
    * truncated window or a ``Q`` weight: the dense matrix for ``N <= dense_max_n``, else
      (truncated, no ``Q``) a matrix-free operator: then only a witness is available and a
      map that is in fact monotonic gets ``"inconclusive"``.

    Parameters
    ----------
    design : LearningFilterDesign
        The synthesized filter.
    N : int
        Trial length to certify.
    plants : system or sequence, optional
        Plants to certify instead of the design plants (e.g. a denser set).
    dt : float, optional
        Sample time for continuous ``plants``.
    window : str, optional
        Override the design's window (e.g. to show what truncation does).
    dense_max_n : int
        Largest N handed over as a dense matrix when the map is not Toeplitz.
    store_inputs : bool
        Store the operators in the certificates (needed to re-check them stand-alone).
    **certify_options
        Passed on to :func:`liftedilc.certification.certify.certify` (tolerances, ``dense=``, ...).

    Returns
    -------
    DesignCertificate
        The worst verdict over the plants, the bounds, one certificate per plant and the
        design's off-grid and plant-set checks; ``exact_toeplitz=False`` flags the
        truncated window.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.synthesis.core import certify_design, synthesize_learning_filter
    >>> d = synthesize_learning_filter(ct.tf([1.0], [1, -0.5], 1.0), 2, grid=64)
    >>> cert = certify_design(d, 50)
    >>> cert.verdict, bool(cert.upper <= d.offgrid.worst * (1 + 1e-9))
    ('monotonic', True)
    """
    N = as_int(N, "N", minimum=1)
    window = design.window if window is None else check_choice(window, "window", WINDOWS)
    dense_max_n = as_int(dense_max_n, "dense_max_n", minimum=0)
    if plants is None:
        pl = [_Plant(s, r, lift(s, 1, shift=r).realization, design.dt)
              for s, r in zip(design.systems, design.shifts, strict=True)]
    else:
        pl = _prepare_plants(plants, dt if dt is not None else design.dt, "plants")
        for i, p in enumerate(pl):
            if not np.isclose(p.dt, design.dt, rtol=1e-12, atol=0):
                raise SampleTimeError(f"plants[{i}] has sample time {p.dt}, the design "
                                      f"{design.dt}")
    weight = None if design.Q is None else _Weight(design.Q, design.dt)
    certs = []
    for i, p in enumerate(pl):
        T = _certify_operator(p, design.taps, design.lead, N, window, weight, dense_max_n)
        label = (f"{design.method} learning filter ({design.lead} lead, "
                 f"{design.causal_taps} causal taps), plant {i}, N={N}, window={window}")
        certs.append(certify(T, store_inputs=store_inputs, label=label, **certify_options))
    verdict = min((c.verdict for c in certs), key=_VERDICT_ORDER.index)
    exact = (design.lead == 0 and (weight is None or weight.causal)) or (
        window == "pre-actuated" and weight is None)
    return DesignCertificate(
        verdict=verdict, upper=float(max(c.upper for c in certs)),
        lower=float(max(c.lower for c in certs)), per_plant=tuple(certs), N=N, window=window,
        exact_toeplitz=bool(exact), inaccurate_solution=design.solver.inaccurate,
        offgrid=design.offgrid, plant_check=design.plant_check)


def _certify_operator(p: _Plant, taps, lead, N, window, weight, dense_max_n):
    """The trial map in the form :func:`certify` handles best (see :func:`certify_design`)."""
    exact = window == "pre-actuated" or lead == 0
    if (weight is None and exact) or N <= dense_max_n:
        return _trial_map(p, taps, lead, N, window, weight)
    if weight is not None:
        raise DimensionError(
            f"certify_design with a Q weight is dense-only: N={N} exceeds "
            f"dense_max_n={dense_max_n}")
    g = _markov(p, N + lead)
    G = CausalToeplitz(g[:N])
    Lt = Toeplitz(taps, lead, N)

    def mv(v):
        return v - G.matvec(Lt.matvec(v), method="convolution")

    def rmv(v):
        return v - Lt.rmatvec(G.rmatvec(v, method="convolution"))

    return LinearOperator((N, N), matvec=mv, rmatvec=rmv, matmat=mv, rmatmat=rmv,
                          dtype=float)


def _boundary_correction(g, taps, lead, N) -> np.ndarray:
    """Truncated minus exact: ``E[:, j] = sum_{m<0} g_{i-m} l_{m-j}`` for ``j < lead``."""
    E = np.zeros((N, lead))
    for j in range(lead):
        for m in range(j - lead, 0):
            tap = taps[m - j + lead]
            # g_{i-m} for i = 0..N-1: g[-m .. N-1-m]
            E[:, j] += tap * g[-m: N - m]
    return E
