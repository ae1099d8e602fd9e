"""FIR compensation gains ``T_f`` of the composite ESO-ILC scheme.

The disturbance reaches the error through ``G_d + G T_f F``: the direct path ``G_d``, and
the compensation ``u = ... + T_f d_hat`` of the estimate ``d_hat = F d`` through the input
path ``G`` (``docs/theory/composite-eso-ilc.md``). The gain minimizes the worst case of
that residual map over a plant set, on a frequency grid (SOCP) or on a lifted trial (SDP).

The minimax alone is not a deployable gain. On the bearing (16 causal taps, 2048
frequencies; measured in this project) it is 1.6 % off at DC (``sum(taps) = -0.016435``
against the exact ``-R/k_i = -0.016707``), which leaves a constant disturbance partly
uncompensated (late-trial error 1.35e-11 m against 1.6e-12 m for the analytic filtered
gain), and it reaches ``max|T_f| = 9.8e4``, injecting 9.3e3 V rms from 1e-7 m rms sensor
noise. Hence the options of the frequency method: the DC gain as an exact equality
(``dc_gain``), the gain bound rigorous between grid points (``gain_bound_rigorous``), and
the exact noise rms of the gain's output as a constraint or a weight (``noise_limit``,
``noise_weight``). With ``dc_gain="match"`` and a 1 V rms noise limit the same bearing
design has DC ``-0.01670703256``, ``max|T_f| = 4.79`` and a late-trial error of 8.3e-13 m.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import control as ct
import cvxpy as cp
import numpy as np
import scipy.linalg as sla

from liftedilc._validate import as_int, as_positive, check_choice
from liftedilc.certification.symbol import grid_factor, symbol_sup_bound
from liftedilc.errors import (
    DimensionError,
    NonFiniteError,
    NumericalError,
    ParameterError,
    SystemTypeError,
)
from liftedilc.lifting import lift_siso
from liftedilc.operators.base import as_operator
from liftedilc.operators.frequency import fir_frequency_response, realization_frequency_response

from .defaults import DEFAULT_GRID, EXCHANGE_TOL, MAX_LIFTED_N, METHODS, OFFGRID_FACTOR
from .plants import (
    _causal_part,
    _count,
    _dense_grid,
    _fir_matrix,
    _grid,
    _positive,
    _scaled_bounds,
    _tap_bounds,
)
from .results import CompensationDesign, FrequencyCheck
from .solve import (
    _minimax_socp,
    _sdp,
    _soc_rows,
    _solve,
    _solver_options,
    _StatsAccumulator,
    _tap_constraints,
    _warn_inaccurate,
)

_SYSTEMS = (ct.StateSpace, ct.TransferFunction)

#: Causal taps of the compensation gain when ``causal_taps`` is not given.
DEFAULT_CAUSAL_TAPS = 16

#: Largest relative error of ``sum(taps)`` against the required DC gain after solving. The
#: DC equality is imposed by eliminating the last tap (``taps[-1] = target - sum(rest)``),
#: so only the rounding of that sum remains; more raises NumericalError.
DC_MATCH_RTOL = 1e-12

#: Plants of a set whose exact DC compensation ``-G_d(1) / (G(1) F(1))`` differs by more
#: than this (relative) have no common DC match: ``dc_gain="match"`` then asks for a number.
DC_TARGET_AGREE_RTOL = 1e-9

#: FFT points on the unit circle on which the design's max ``|T_f|`` (``gain_max``, an
#: estimate) is evaluated; the rigorous ``gain_sup_bound`` comes from the sup engine.
GAIN_CHECK_POINTS = 2**16

#: Largest relative residual of the noise path's discrete Lyapunov equation ``P = A P A^T +
#: B B^T`` accepted for the exact noise rms.
LYAPUNOV_RESIDUAL_RTOL = 1e-9

#: Relative margin below the requested ``gain_bound`` at which a rigorous gain bound is
#: designed, so that the solver's tolerance cannot push the certified bound above it.
GAIN_DESIGN_MARGIN = 1e-6


@dataclass(frozen=True)
class _GainProblem:
    """The validated options of one compensation-gain synthesis."""

    causal_taps: int
    lead: int
    dt: float | None
    gain_bound: float | None
    bounds: tuple | None
    options: dict
    exchange: bool
    exchange_tol: float
    offgrid_factor: int
    dc_gain: object = None
    gain_bound_rigorous: bool = False
    noise_sigma: float | None = None
    noise_weight: float = 0.0
    noise_limit: float | None = None

    @property
    def constrained(self) -> bool:
        """True when the problem needs the constrained SOCP (DC, noise, rigorous gain)."""
        return (self.dc_gain is not None or self.gain_bound_rigorous
                or self.noise_weight > 0 or self.noise_limit is not None)

    @property
    def n_taps(self) -> int:
        return self.lead + self.causal_taps

    @property
    def unit_gain(self) -> float | None:
        """The gain rows are normalized to this bound (``None``: no gain bound)."""
        return None if self.gain_bound is None else 1.0


def _tap_counts(causal_taps, lead) -> tuple[int, int]:
    """``(causal_taps, lead)``, validated (``causal_taps=None``: the default count)."""
    causal = DEFAULT_CAUSAL_TAPS if causal_taps is None else causal_taps
    return as_int(causal, "causal_taps", minimum=1), as_int(lead, "lead", minimum=0)


def _response_array(value, omega, dt, name: str) -> np.ndarray:
    """A frequency response on ``omega`` as a ``(P, M)`` complex array."""
    if isinstance(value, _SYSTEMS):
        if omega is None:
            raise ParameterError(f"{name} is a system: give the frequencies omega=")
        lifted = lift_siso(value, 1, dt=dt, shift=0)
        return realization_frequency_response(lifted.realization, omega)[None]
    arr = np.asarray(value, dtype=complex)
    if arr.ndim == 0:
        return np.full((1, 1), complex(arr))
    if arr.ndim == 1:
        arr = arr[None]
    if arr.ndim != 2:
        raise DimensionError(
            f"{name} must be a frequency response of shape (M,) or (P, M), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{name} contains non-finite values")
    return arr


def _frequency_data(disturbance, input, estimate, weight, omega, dt):
    """``G_d, G, F, W`` on ``omega``, broadcast to one plant-set size ``(P, M)``."""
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
        return np.broadcast_arrays(*resp, Wr)
    except ValueError as exc:
        raise DimensionError(
            "disturbance, input, estimate and weight have incompatible plant-set sizes "
            f"{[a.shape[0] for a in resp + [Wr]]}") from exc


def _gain_frequency(Gd, G, F, W, omega, prob: _GainProblem, stats: _StatsAccumulator):
    """The minimax SOCP: ``(taps, per-plant objective, baseline, solver's bound)``."""
    Phi = _fir_matrix(prob.n_taps, prob.lead, omega)
    b = W * Gd
    a = -(W * G * F)
    scale = float(np.max(np.abs(a)))
    if scale == 0.0:
        raise ParameterError("the compensation path W G F is zero on the whole grid")
    # Normalize the residual by the uncompensated one (disturbance maps of a bearing are
    # ~1e-12 m/N: the solver's absolute tolerances would swamp them) and the taps by the
    # compensation path; the gain rows by the bound.
    bscale = float(np.max(np.abs(b))) or 1.0
    A = (a[:, :, None] * Phi[None]).reshape(-1, prob.n_taps) / (scale * bscale)
    P, M = Gd.shape
    segments = [(k * M, (k + 1) * M) for k in range(P)]
    gain_rows = None if prob.gain_bound is None else Phi / (prob.gain_bound * scale)
    x, t_low = _minimax_socp(np.ascontiguousarray(b).reshape(-1) / bscale, A, gain_rows,
                             prob.unit_gain, _scaled_bounds(prob.bounds, scale), prob.options,
                             stats, segments=segments, exchange=prob.exchange,
                             exchange_tol=prob.exchange_tol, init_points=None)
    taps = x / scale
    per_plant = np.max(np.abs(W * (Gd + G * (Phi @ taps) * F)), axis=1)
    return taps, per_plant, float(np.max(np.abs(W * Gd))), t_low * bscale


@dataclass(frozen=True)
class CompensationGainDesign(CompensationDesign):
    """:class:`CompensationDesign` with the figures an engineer checks before deploying it.

    Its attributes are those of :class:`CompensationDesign` and the following. Built by
    :func:`synthesize_compensation_gain`.

    Parameters
    ----------
    taps, lead, filter, objective, per_plant, baseline
        The first attributes of :class:`CompensationDesign`, in that order.
    solver_objective, lower_bound, method, omega, offgrid, solver
        Its remaining attributes, in that order.
    dc_gain, dc_target, gain_max, gain_sup_bound, noise_sigma, noise_rms
        The attributes below (keywords, with defaults: not computed).

    Attributes
    ----------
    dc_gain : float
        ``T_f(e^{j0}) = sum(taps)``.
    dc_target : float or None
        The DC gain required by ``dc_gain=`` (``None``: DC not constrained).
    gain_max : float
        ``max |T_f|`` on :data:`GAIN_CHECK_POINTS` FFT points of the unit circle.
    gain_sup_bound : float
        A rigorous bound on ``sup_w |T_f(e^{jw})|``, from the package's sup-on-a-grid
        engine (:func:`~liftedilc.certification.symbol.symbol_sup_bound`).
    noise_sigma, noise_rms : float or None
        The white-noise standard deviation given, and the trial-stationary rms of the
        compensation's output ``T_f N n`` it causes (``N``: ``noise_path``), exact:
        ``sigma sqrt(taps^T R taps)`` with ``R`` the autocorrelation Toeplitz matrix of
        ``N``'s impulse response (``R = I`` without a path: ``sigma |taps|_2``).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.synthesis import synthesize_compensation_gain
    >>> w = np.linspace(0, np.pi, 64)
    >>> G = 1 / (1 - 0.5 * np.exp(-1j * w))
    >>> d = synthesize_compensation_gain(-0.5 * G, G, np.ones(64), causal_taps=3, omega=w,
    ...                                  dc_gain="match", noise_sigma=0.1)
    >>> bool(np.isclose(d.dc_gain, d.taps.sum())), d.dc_target    # -G_d(1) / (G(1) F(1))
    (True, 0.5)
    >>> bool(d.gain_max <= d.gain_sup_bound)
    True
    >>> bool(np.isclose(d.noise_rms, 0.1 * np.linalg.norm(d.taps)))   # no noise path: R = I
    True
    """

    dc_gain: float = float("nan")
    dc_target: float | None = None
    gain_max: float = float("nan")
    gain_sup_bound: float = float("inf")
    noise_sigma: float | None = None
    noise_rms: float | None = None

    def to_dict(self) -> dict:
        out = super().to_dict()
        out.update({"dc_gain": self.dc_gain, "dc_target": self.dc_target,
                    "gain_max": self.gain_max, "gain_sup_bound": self.gain_sup_bound,
                    "noise_sigma": self.noise_sigma, "noise_rms": self.noise_rms})
        return out


def _covering_radius(omega: np.ndarray) -> float:
    """Largest distance from a frequency in [0, pi] to the grid (|T| is even, 2 pi-periodic)."""
    return float(max(omega[0], np.pi - omega[-1],
                     np.max(np.diff(omega)) / 2 if omega.size > 1 else 0.0))


def _gain_figures(taps: np.ndarray, lead: int, omega=None) -> tuple[float, float]:
    """``(max |T_f| on the FFT check grid, rigorous bound on sup |T_f|)``.

    The bound is the one sup-on-a-grid engine's
    (:func:`~liftedilc.certification.symbol.symbol_sup_bound`; the lead does not change
    ``|T_f|``), or the first-order bound from the design grid ``omega`` (what a rigorous
    design was built with) when that is smaller.
    """
    gmax = float(np.max(np.abs(np.fft.rfft(taps, GAIN_CHECK_POINTS))))
    sup = symbol_sup_bound(taps).upper
    if omega is not None:
        on_grid = float(np.max(np.abs(_fir_matrix(taps.size, lead, omega) @ taps)))
        sup = min(sup, on_grid * grid_factor(taps.size - 1, _covering_radius(omega)))
    return gmax, sup


def _noise_gram(noise_path, n_taps: int, dt: float | None) -> np.ndarray:
    """``R`` with ``E[(T_f N n)^2] = sigma^2 taps^T R taps`` for white ``n`` (exact).

    ``R[i, j] = r(|i - j|)``, ``r(k) = sum_m h(m + k) h(m)`` the autocorrelation of ``N``'s
    impulse response ``h``: ``r(0) = D^2 + C P C^T``, ``r(k) = C A^(k-1) (A P C^T + B D)``
    with ``P = A P A^T + B B^T`` (the discrete Lyapunov equation).
    """
    if noise_path is None:
        return np.eye(n_taps)
    if not isinstance(noise_path, _SYSTEMS):
        raise SystemTypeError("noise_path must be a python-control system (the path from the "
                              f"white noise to the estimate), got {type(noise_path).__name__}")
    real = lift_siso(noise_path, 1, dt=dt, shift=0).realization
    A, B, C, D = real.A, real.B.reshape(-1, 1), real.C.reshape(1, -1), float(real.D)
    if A.size and np.max(np.abs(np.linalg.eigvals(A))) >= 1:
        raise ParameterError("noise_path must be stable (its spectral radius is "
                             f"{np.max(np.abs(np.linalg.eigvals(A))):.6g} >= 1): white noise "
                             "through it has no stationary rms")
    r = np.zeros(n_taps)
    if A.size:
        with warnings.catch_warnings():
            # scipy perturbs near-reciprocal eigenvalue pairs; the residual below decides.
            warnings.simplefilter("ignore", RuntimeWarning)
            P = sla.solve_discrete_lyapunov(A, B @ B.T)
        resid = np.linalg.norm(A @ P @ A.T + B @ B.T - P)
        if not resid <= LYAPUNOV_RESIDUAL_RTOL * max(np.linalg.norm(P), 1e-300):
            raise NumericalError(f"the noise path's Lyapunov equation was solved to a relative "
                                 f"residual {resid / np.linalg.norm(P):.3g} only (tolerance "
                                 f"{LYAPUNOV_RESIDUAL_RTOL:g}); reduce the path (minreal)")
        r[0] = D * D + (C @ P @ C.T).item()
        v = A @ P @ C.T + B * D
        for k in range(1, n_taps):
            r[k] = (C @ v).item()
            v = A @ v
    else:
        r[0] = D * D
    return sla.toeplitz(r)


def _noise_rms(taps: np.ndarray, R: np.ndarray, sigma: float | None) -> float | None:
    if sigma is None:
        return None
    return float(sigma * np.sqrt(max(float(taps @ R @ taps), 0.0)))


def _dc_target(dc_gain, Gd, G, F, omega, systems, dt) -> float | None:
    """The required ``T_f(1)``: a number, or the exact DC compensation ``-G_d / (G F)``."""
    if dc_gain is None:
        return None
    if not isinstance(dc_gain, str):
        try:
            value = float(dc_gain)
        except (TypeError, ValueError) as exc:
            raise SystemTypeError(f"dc_gain must be a number or 'match', got {dc_gain!r}") \
                from exc
        if not np.isfinite(value):
            raise NonFiniteError(f"dc_gain must be finite, got {value}")
        return value
    check_choice(dc_gain, "dc_gain", ("match",))
    if omega[0] == 0.0:
        d0, g0, f0 = Gd[:, 0], G[:, 0], F[:, 0]
    elif all(isinstance(v, _SYSTEMS) for v in systems):
        zero = np.zeros(1)
        d0, g0, f0 = (_response_array(v, zero, dt, n)[:, 0] for v, n in
                      zip(systems, ("disturbance", "input", "estimate"), strict=True))
    else:
        raise ParameterError("dc_gain='match' needs the responses at w = 0: include 0 in "
                             "omega (or give systems), or give dc_gain as a number")
    gf = g0 * f0
    if np.any(gf == 0):
        raise ParameterError("dc_gain='match': G F is zero at DC, no gain compensates there")
    targets = -d0 / gf
    if np.max(np.abs(targets.imag)) > DC_TARGET_AGREE_RTOL * np.max(np.abs(targets)):
        raise ParameterError(f"dc_gain='match': the DC compensation {targets[0]:.6g} is not "
                             "real (a real FIR has a real DC gain)")
    t = targets.real
    if np.ptp(t) > DC_TARGET_AGREE_RTOL * np.max(np.abs(t)):
        raise ParameterError(
            f"dc_gain='match': the plants need DC gains from {np.min(t):.10g} to "
            f"{np.max(t):.10g}; one FIR matches one of them: give dc_gain as a number")
    return float(t[0])


def _gain_frequency_constrained(Gd, G, F, W, omega, prob: _GainProblem, target, R,
                                stats: _StatsAccumulator):
    """The SOCP with the DC equality, the (rigorous) gain bound and the noise term.

    ``min t + mu rho`` s.t. ``|W (G_d + G T_f F)| <= t`` on the whole grid, ``sum(taps) =
    target`` (by eliminating the last tap), ``|T_f| <= B`` on the grid, ``noise rms <=
    rho <= noise_limit``. Returns ``(taps, per-plant objective, baseline, solver bound)``.
    """
    n, lead = prob.n_taps, prob.lead
    Phi = _fir_matrix(n, lead, omega)
    b, a = W * Gd, -(W * G * F)
    scale = float(np.max(np.abs(a)))
    if scale == 0.0:
        raise ParameterError("the compensation path W G F is zero on the whole grid")
    bscale = float(np.max(np.abs(b))) or 1.0
    A = (a[:, :, None] * Phi[None]).reshape(-1, n) / (scale * bscale)
    bound = None
    if prob.gain_bound is not None:
        bound = prob.gain_bound
        if prob.gain_bound_rigorous:
            f = grid_factor(n - 1, _covering_radius(omega))
            if not np.isfinite(f):
                raise ParameterError(
                    f"gain_bound_rigorous: the grid is too coarse for {n} taps (covering "
                    f"radius {_covering_radius(omega):.3g} rad >= 1/(n-1)); add frequencies")
            bound = prob.gain_bound / f * (1 - GAIN_DESIGN_MARGIN)
        if target is not None and abs(target) > bound:
            raise ParameterError(f"infeasible: dc_gain {target:.6g} exceeds the gain bound "
                                 f"{bound:.6g} at w = 0")
    if target is None:
        x = cp.Variable(n)
    elif n == 1:
        x = cp.Constant(np.array([target * scale]))
    else:
        y = cp.Variable(n - 1)
        x = cp.hstack([y, target * scale - cp.sum(y)])
    tvar = cp.Variable()
    cons = [_soc_rows(tvar, np.ascontiguousarray(b).reshape(-1) / bscale, A, x)]
    if bound is not None:
        cons.append(_soc_rows(1.0, np.zeros(omega.size), -Phi / (bound * scale), x))
    cons += _tap_constraints(x, _scaled_bounds(prob.bounds, scale))
    cost = tvar
    if prob.noise_sigma is not None and (prob.noise_weight > 0 or prob.noise_limit is not None):
        w, V = np.linalg.eigh(R)
        half = (np.sqrt(np.clip(w, 0, None))[:, None] * V.T) * (prob.noise_sigma / scale)
        rho = cp.Variable()
        cons.append(cp.SOC(rho, half @ x))
        if prob.noise_limit is not None:
            cons.append(rho <= prob.noise_limit)
        cost = tvar + prob.noise_weight * rho
    _solve(cp.Problem(cp.Minimize(cost), cons), stats, prob.options, tvar, *x.variables())
    taps = np.asarray(x.value, dtype=float).reshape(-1) / scale
    if target is not None:
        if n > 1:  # the eliminated tap, recomputed so the sum is exact up to rounding
            taps[-1] = target - float(np.sum(taps[:-1]))
        err = abs(float(np.sum(taps)) - target)
        if err > DC_MATCH_RTOL * max(abs(target), float(np.sum(np.abs(taps)))):
            raise NumericalError(f"sum(taps) = {np.sum(taps):.17g} misses the DC gain "
                                 f"{target:.17g} by {err:.3g} (tolerance {DC_MATCH_RTOL:g})")
    per_plant = np.max(np.abs(W * (Gd + G * (Phi @ taps) * F)), axis=1)
    return taps, per_plant, float(np.max(np.abs(W * Gd))), float(tvar.value) * bscale


def _check_limits(taps, prob: _GainProblem, noise_rms, omega):
    """The requested gain and noise limits hold for the returned taps (or raise)."""
    gmax, sup = _gain_figures(taps, prob.lead, omega)
    if prob.gain_bound is not None and prob.constrained:
        claimed = sup if prob.gain_bound_rigorous else float(
            np.max(np.abs(_fir_matrix(taps.size, prob.lead, omega) @ taps)))
        if claimed > prob.gain_bound * (1 + 1e-6):
            where = "between grid points" if prob.gain_bound_rigorous else "on the grid"
            raise NumericalError(f"max |T_f| = {claimed:.10g} {where} exceeds gain_bound "
                                 f"{prob.gain_bound:.10g} after solving")
    if prob.noise_limit is not None and noise_rms > prob.noise_limit * (1 + 1e-6):
        raise NumericalError(f"the noise rms {noise_rms:.6g} exceeds noise_limit "
                             f"{prob.noise_limit:.6g} after solving")
    return gmax, sup


def _gain_offgrid(disturbance, input, estimate, weight, omega, taps, prob: _GainProblem
                  ) -> FrequencyCheck | None:
    """The residual on a denser grid; only possible when every map is a system."""
    given = [v for v in (disturbance, input, estimate, weight) if v is not None]
    if not all(isinstance(v, _SYSTEMS) for v in given):
        return None
    dense = _dense_grid(omega, prob.offgrid_factor)
    r = [_response_array(v, dense, prob.dt, n) for v, n in
         ((disturbance, "disturbance"), (input, "input"), (estimate, "estimate"))]
    Wd = np.ones((1, dense.size)) if weight is None else _response_array(
        weight, dense, prob.dt, "weight")
    Td = fir_frequency_response(taps, prob.lead, dense)
    vals = np.abs(Wd * (r[0] + r[1] * Td * r[2]))
    per = vals.max(axis=1)
    k = int(np.argmax(per))
    return FrequencyCheck(omega=dense, per_plant=per, worst=float(per[k]),
                          worst_omega=float(dense[int(np.argmax(vals[k]))]),
                          factor=prob.offgrid_factor, gain_max=float(np.max(np.abs(Td))))


def _operator_stack(value, name: str) -> np.ndarray:
    """A lifted map (any operator, or a 2-D array) or a ``(P, N, N)`` stack, as dense."""
    try:
        stacked = np.ndim(value) == 3
    except ValueError:  # ragged nested sequences
        stacked = False
    if stacked:
        arr = np.asarray(value, dtype=float)
    else:
        try:
            arr = as_operator(value).to_dense()[None]
        except (DimensionError, SystemTypeError) as exc:
            raise type(exc)(f"{name} must be an N x N operator (or a (P, N, N) stack): "
                            f"{exc}") from exc
    if arr.shape[1] != arr.shape[2]:
        raise DimensionError(
            f"{name} must be an N x N operator (or a (P, N, N) stack), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{name} contains non-finite values")
    return arr


def _lifted_data(disturbance, input, estimate, max_N: int):
    """Dense ``G_d, G, F`` stacks of one trial length N, broadcast to one set size."""
    Gd = _operator_stack(disturbance, "disturbance")
    G = _operator_stack(input, "input")
    F = _operator_stack(estimate, "estimate")
    N = Gd.shape[1]
    for arr, name in ((G, "input"), (F, "estimate")):
        if arr.shape[1] != N:
            raise DimensionError(f"{name} is {arr.shape[1]} x {arr.shape[1]}, disturbance "
                                 f"{N} x {N}")
    if N > max_N:
        raise ParameterError(
            f"N={N} exceeds max_lifted_N={max_N} for the lifted SDP (an LMI of size 2N; "
            "measured 13 s at N = 50); use method='frequency' or raise max_lifted_N")
    try:
        return np.broadcast_arrays(Gd, G, F)
    except ValueError as exc:
        raise DimensionError("disturbance, input and estimate have incompatible plant-set "
                             "sizes") from exc


def _gain_lifted(Gd, G, F, prob: _GainProblem, stats: _StatsAccumulator):
    """The minimax SDP: ``(taps, per-plant objective, baseline, solver's bound)``."""
    N, n_taps, lead = Gd.shape[1], prob.n_taps, prob.lead
    idx = np.arange(N)
    S = np.array([(idx[:, None] - idx[None, :] == j - lead).astype(float)
                  for j in range(n_taps)])  # truncated shift sections
    scale = max(float(np.linalg.norm(G[p] @ F[p], 2)) for p in range(G.shape[0]))
    if scale == 0.0:
        raise ParameterError("the compensation path G F is zero")
    baseline = float(max(np.linalg.norm(Gd[p], 2) for p in range(Gd.shape[0])))
    bscale = baseline or 1.0  # residual relative to the uncompensated map (see frequency)
    blocks = []
    for p in range(Gd.shape[0]):
        As = -np.einsum("ik,jkl,lm->jim", G[p], S, F[p]) / (scale * bscale)
        blocks.append((Gd[p] / bscale, As))
    Phi = _fir_matrix(n_taps, lead, np.linspace(0.0, np.pi, DEFAULT_GRID))
    gain_rows = None if prob.gain_bound is None else Phi / (prob.gain_bound * scale)
    x, t_low = _sdp(blocks, gain_rows, prob.unit_gain, _scaled_bounds(prob.bounds, scale),
                    prob.options, stats)
    per_plant = bscale * np.array([np.linalg.norm(B - np.tensordot(x, As, axes=1), 2)
                                   for B, As in blocks])
    return x / scale, per_plant, baseline, t_low * bscale


def _problem(causal_taps, lead, dt, gain_bound, tap_bounds, solver_options, exchange,
             exchange_tol, offgrid_factor, dc_gain, gain_bound_rigorous, noise_sigma,
             noise_weight, noise_limit) -> _GainProblem:
    """The validated options (``dc_gain`` is checked where its target is computed)."""
    causal_taps, lead = _tap_counts(causal_taps, lead)
    noise_weight = as_positive(noise_weight, "noise_weight", allow_zero=True)
    if (noise_weight > 0 or noise_limit is not None) and noise_sigma is None:
        raise ParameterError("noise_weight=/noise_limit= need the noise level noise_sigma=")
    if gain_bound_rigorous and gain_bound is None:
        raise ParameterError("gain_bound_rigorous=True needs gain_bound=")
    return _GainProblem(
        causal_taps=causal_taps, lead=lead, dt=None if dt is None else _positive(dt, "dt"),
        gain_bound=None if gain_bound is None else _positive(gain_bound, "gain_bound"),
        bounds=_tap_bounds(tap_bounds, lead + causal_taps),
        options=_solver_options(solver_options), exchange=exchange,
        exchange_tol=_positive(exchange_tol, "exchange_tol"),
        offgrid_factor=_count(offgrid_factor, "offgrid_factor", minimum=1),
        dc_gain=dc_gain, gain_bound_rigorous=bool(gain_bound_rigorous),
        noise_sigma=None if noise_sigma is None else _positive(noise_sigma, "noise_sigma"),
        noise_weight=noise_weight,
        noise_limit=None if noise_limit is None else _positive(noise_limit, "noise_limit"))


def _frequency_design(disturbance, input, estimate, weight, omega, prob: _GainProblem, R,
                      stats: _StatsAccumulator):
    """``(taps, per_plant, baseline, solver bound, omega, dc target)`` of the SOCP."""
    if omega is None:
        raise ParameterError("method='frequency' needs the design frequencies omega=")
    omega = _grid(omega, "omega")
    maps = _frequency_data(disturbance, input, estimate, weight, omega, prob.dt)
    if not prob.constrained:
        return (*_gain_frequency(*maps, omega, prob, stats), omega, None)
    target = _dc_target(prob.dc_gain, *maps[:3], omega, (disturbance, input, estimate),
                        prob.dt)
    return (*_gain_frequency_constrained(*maps, omega, prob, target, R, stats), omega,
            target)


def _synthesize(disturbance, input, estimate, method, omega, weight, noise_path, max_lifted_N,
                prob: _GainProblem, t_start: float) -> CompensationGainDesign:
    """The body of :func:`synthesize_compensation_gain` after validating the options."""
    R = _noise_gram(noise_path, prob.n_taps, prob.dt) if prob.noise_sigma is not None \
        else None
    stats = _StatsAccumulator()
    target = offgrid = None
    if method == "lifted":
        if weight is not None:
            raise ParameterError("weight is a frequency weight: method='lifted' takes none")
        if prob.constrained:
            raise ParameterError("dc_gain, gain_bound_rigorous, noise_weight and noise_limit "
                                 "are frequency-method options: use method='frequency'")
        maps = _lifted_data(disturbance, input, estimate,
                            as_int(max_lifted_N, "max_lifted_N", minimum=1))
        taps, per_plant, baseline, t_low = _gain_lifted(*maps, prob, stats)
        omega = None
    else:
        taps, per_plant, baseline, t_low, omega, target = _frequency_design(
            disturbance, input, estimate, weight, omega, prob, R, stats)
    objective = float(np.max(per_plant))
    _warn_inaccurate(stats, objective, t_low, stacklevel=2)
    noise = None if R is None else _noise_rms(taps, R, prob.noise_sigma)
    gmax, sup = _check_limits(taps, prob, noise, omega)
    if method == "frequency":
        offgrid = _gain_offgrid(disturbance, input, estimate, weight, omega, taps, prob)
    return CompensationGainDesign(
        taps=taps, lead=prob.lead, filter=_causal_part(taps, prob.dt), objective=objective,
        per_plant=per_plant, baseline=baseline, solver_objective=t_low, lower_bound=t_low,
        method=method, omega=omega, offgrid=offgrid,
        solver=stats.finish(time.perf_counter() - t_start), dc_gain=float(np.sum(taps)),
        dc_target=target, gain_max=gmax, gain_sup_bound=sup, noise_sigma=prob.noise_sigma,
        noise_rms=noise)


def synthesize_compensation_gain(
    disturbance, input, estimate, causal_taps: int | None = None, lead: int = 0, *,
    method: str = "frequency", omega=None, dt: float | None = None, weight=None,
    gain_bound: float | None = None, tap_bounds=None, offgrid_factor: int = OFFGRID_FACTOR,
    max_lifted_N: int = MAX_LIFTED_N, exchange: bool = True,
    exchange_tol: float = EXCHANGE_TOL, solver_options: dict | None = None,
    dc_gain: float | str | None = None,
    gain_bound_rigorous: bool = False, noise_sigma: float | None = None, noise_path=None,
    noise_weight: float = 0.0, noise_limit: float | None = None,
) -> CompensationGainDesign:
    """Synthesize the FIR compensation gain ``T_f`` minimizing the residual disturbance map.

    Solves ``min_{taps} max_{p, w} |W(w) (G_d,p(w) + G_p(w) T_f(w) F_p(w))|`` (frequency
    method, an SOCP) or ``min sigma_max(G_d + G T_f F)`` over lifted N x N operators
    (lifted method, an SDP; ``T_f`` is then the truncated Toeplitz of the taps). With
    ``dc_gain``, ``gain_bound_rigorous``, ``noise_weight`` or ``noise_limit`` (frequency
    method) the SOCP also has ``sum(taps) = dc_gain`` exactly, the gain bound between grid
    points, and the noise term ``min t + noise_weight * rms`` / ``rms <= noise_limit``; it
    is then solved on the whole grid at once (no exchange).

    Parameters
    ----------
    disturbance, input, estimate : array_like or system
        Frequency method: complex responses on ``omega`` of shape ``(M,)`` (or ``(P, M)``
        for a plant set; shapes broadcast), or discrete python-control systems evaluated on
        ``omega``. Lifted method: N x N arrays (or liftedilc operators), or ``(P, N, N)``.
    causal_taps : int, optional
        Number of causal taps (offsets ``0, 1, ...``), default 16. ``T_f`` acts within the
        trial, so a compensation gain is normally causal (``lead = 0``).
    lead : int
        Number of non-causal taps, as in :func:`synthesize_learning_filter`.
    method : {"frequency", "lifted"}
        As in :func:`synthesize_learning_filter`.
    omega : array_like or int, optional
        Design frequencies in rad/sample (required for arrays; an int gives a uniform grid).
    dt : float, optional
        Sample time (for systems, and for the result's transfer function; keyword only).
    weight : array_like or system, optional
        Frequency weight ``W`` (frequency method only).
    gain_bound : float, optional
        ``max_w |T_f| <= gain_bound`` on the design grid (between grid points too with
        ``gain_bound_rigorous``).
    tap_bounds, offgrid_factor, max_lifted_N, exchange, exchange_tol, solver_options
        As in :func:`synthesize_learning_filter`.
    dc_gain : float or "match", optional
        Required ``T_f(e^{j0}) = sum(taps)``, imposed exactly (the last tap is eliminated;
        checked to :data:`DC_MATCH_RTOL`). ``"match"``: the exact DC compensation
        ``-G_d(1) / (G(1) F(1))`` (needs ``w = 0`` in ``omega`` or systems; one value for
        the whole plant set, to :data:`DC_TARGET_AGREE_RTOL`).
    gain_bound_rigorous : bool
        Design so that ``sup_w |T_f| <= gain_bound`` holds between grid points: the grid
        bound is tightened by the Bernstein factor ``1 - (n - 1) h`` (``h``: the grid's
        covering radius in rad/sample, ``n`` taps; |T_f| is Lipschitz with constant
        ``(n - 1) sup|T_f|``).
    noise_sigma : float, optional
        Standard deviation of white noise whose path to the estimate ``d_hat`` is
        ``noise_path``; the design then reports the compensation's noise rms.
    noise_path : system, optional
        Stable discrete system from the noise to ``d_hat`` (default: the noise is on
        ``d_hat`` itself; then the rms is ``noise_sigma |taps|_2``).
    noise_weight : float
        Weight of the noise rms in the objective (per unit of the rms, relative to the
        residual normalized by the uncompensated one): ``min t / baseline + weight * rms``.
    noise_limit : float, optional
        Constraint ``noise rms <= noise_limit``.

    Returns
    -------
    CompensationGainDesign
        Unpacks as ``taps, lead, objective``; with ``dc_gain``, ``gain_max``,
        ``gain_sup_bound`` and ``noise_rms``.

    Raises
    ------
    ParameterError
        Inconsistent options: systems without ``omega``, ``method="frequency"`` without
        ``omega``, a zero compensation path ``G F``, ``dc_gain="match"`` without ``w = 0``
        (or with plant-set targets that disagree), an infeasible ``dc_gain`` under
        ``gain_bound``, an unstable ``noise_path``, noise options without ``noise_sigma``,
        frequency-only options with ``method="lifted"``, a lifted ``N`` above
        ``max_lifted_N``.
    DimensionError, NonFiniteError
        Responses or operators of incompatible shapes, or with NaN or infinity.
    SystemTypeError
        ``dc_gain`` neither a number nor ``"match"``; ``noise_path`` not a system.
    SolverFailedError
        The solver returned no usable solution.
    NumericalError
        The solved taps miss the imposed DC gain, the gain bound or the noise limit when
        recomputed (the constraint is then not met, and nothing is returned), or the noise
        path's Lyapunov equation is solved too inaccurately.
    InvalidChoiceError
        An unknown ``method``.

    Examples
    --------
    If ``G_d = -G F`` then ``T_f = 1`` cancels the disturbance completely:

    >>> import numpy as np
    >>> from liftedilc.synthesis import synthesize_compensation_gain
    >>> w = np.linspace(0, np.pi, 64)
    >>> G = 1 / (1 - 0.5 * np.exp(-1j * w)); F = np.ones(64)
    >>> d = synthesize_compensation_gain(-G * F, G, F, causal_taps=2, omega=w)
    >>> np.round(d.taps, 6) + 0.0, d.objective < 1e-6
    (array([1., 0.]), True)
    >>> d = synthesize_compensation_gain(-0.5 * G * F, G, F, causal_taps=3, omega=w,
    ...                                  dc_gain="match", noise_sigma=0.1)
    >>> d.dc_gain, round(d.noise_rms, 6)                # 0.1 * |taps|_2
    (0.5, 0.05)
    """
    t_start = time.perf_counter()
    method = check_choice(method, "method", METHODS)
    prob = _problem(causal_taps, lead, dt, gain_bound, tap_bounds, solver_options,
                    exchange, exchange_tol, offgrid_factor, dc_gain, gain_bound_rigorous,
                    noise_sigma, noise_weight, noise_limit)
    return _synthesize(disturbance, input, estimate, method, omega, weight, noise_path,
                       max_lifted_N, prob, t_start)


__all__ = ["synthesize_compensation_gain", "CompensationGainDesign", "DC_MATCH_RTOL",
           "DC_TARGET_AGREE_RTOL", "GAIN_CHECK_POINTS", "GAIN_DESIGN_MARGIN",
           "LYAPUNOV_RESIDUAL_RTOL"]
