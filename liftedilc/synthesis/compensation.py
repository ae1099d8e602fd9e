"""FIR compensation gains ``T_f`` of the composite ESO-ILC scheme.

The disturbance reaches the error through ``G_d + G T_f F``: the direct path ``G_d``, and
the compensation ``u = ... + T_f d_hat`` of the estimate ``d_hat = F d`` through the input
path ``G`` (``docs/theory/composite-eso-ilc.md``). The gain minimizes the worst case of
that residual map over a plant set, on a frequency grid (SOCP) or on a lifted trial (SDP).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import control as ct
import numpy as np

from liftedilc._validate import as_int, check_choice
from liftedilc.errors import DimensionError, NonFiniteError, ParameterError, SystemTypeError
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
from .solve import _minimax_socp, _sdp, _solver_options, _StatsAccumulator, _warn_inaccurate

_SYSTEMS = (ct.StateSpace, ct.TransferFunction)

#: Causal taps of the compensation gain when neither ``causal_taps`` nor ``n_taps`` is given.
DEFAULT_CAUSAL_TAPS = 16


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

    @property
    def n_taps(self) -> int:
        return self.lead + self.causal_taps

    @property
    def unit_gain(self) -> float | None:
        """The gain rows are normalized to this bound (``None``: no gain bound)."""
        return None if self.gain_bound is None else 1.0


def _tap_counts(causal_taps, lead, n_taps) -> tuple[int, int]:
    """``(causal_taps, lead)``; the deprecated total ``n_taps`` included the lead."""
    lead = as_int(lead, "lead", minimum=0)
    if n_taps is None:
        causal = DEFAULT_CAUSAL_TAPS if causal_taps is None else causal_taps
        return as_int(causal, "causal_taps", minimum=1), lead
    warnings.warn(
        "synthesize_compensation_gain(n_taps=...) is deprecated: give causal_taps= (the "
        "taps at offsets 0, 1, ...) and lead= (the non-causal ones), as for "
        "synthesize_learning_filter; n_taps was their sum", DeprecationWarning, stacklevel=3)
    if causal_taps is not None:
        raise ParameterError("give causal_taps= or the deprecated n_taps=, not both")
    n_taps = as_int(n_taps, "n_taps", minimum=1)
    if lead >= n_taps:
        raise ParameterError(f"lead={lead} must be smaller than n_taps={n_taps}")
    return n_taps - lead, lead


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


def synthesize_compensation_gain(
    disturbance, input, estimate, causal_taps: int | None = None, lead: int = 0, *,
    method: str = "frequency", omega=None, dt: float | None = None, weight=None,
    gain_bound: float | None = None, tap_bounds=None, offgrid_factor: int = OFFGRID_FACTOR,
    max_lifted_N: int = MAX_LIFTED_N, exchange: bool = True,
    exchange_tol: float = EXCHANGE_TOL, solver_options: dict | None = None,
    n_taps: int | None = None,
) -> CompensationDesign:
    """Synthesize the FIR compensation gain ``T_f`` minimizing the residual disturbance map.

    Solves ``min_{taps} max_{p, w} |W(w) (G_d,p(w) + G_p(w) T_f(w) F_p(w))|`` (frequency
    method, an SOCP) or ``min sigma_max(G_d + G T_f F)`` over lifted N x N operators
    (lifted method, an SDP; ``T_f`` is then the truncated Toeplitz of the taps).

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
        ``max_w |T_f| <= gain_bound`` on the design grid.
    tap_bounds, offgrid_factor, max_lifted_N, exchange, exchange_tol, solver_options
        As in :func:`synthesize_learning_filter`.
    n_taps : int, optional
        Deprecated: the total ``lead + causal_taps`` (warns with ``DeprecationWarning``).

    Returns
    -------
    CompensationDesign
        Unpacks as ``taps, lead, objective``.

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
    """
    t_start = time.perf_counter()
    causal_taps, lead = _tap_counts(causal_taps, lead, n_taps)
    method = check_choice(method, "method", METHODS)
    prob = _GainProblem(
        causal_taps=causal_taps, lead=lead, dt=None if dt is None else _positive(dt, "dt"),
        gain_bound=None if gain_bound is None else _positive(gain_bound, "gain_bound"),
        bounds=_tap_bounds(tap_bounds, lead + causal_taps),
        options=_solver_options(solver_options), exchange=exchange,
        exchange_tol=_positive(exchange_tol, "exchange_tol"),
        offgrid_factor=_count(offgrid_factor, "offgrid_factor", minimum=1))
    stats = _StatsAccumulator()
    if method == "lifted":
        if weight is not None:
            raise ParameterError("weight is a frequency weight: method='lifted' takes none")
        maps = _lifted_data(disturbance, input, estimate,
                            as_int(max_lifted_N, "max_lifted_N", minimum=1))
        taps, per_plant, baseline, t_low = _gain_lifted(*maps, prob, stats)
        omega = offgrid = None
    else:
        if omega is None:
            raise ParameterError("method='frequency' needs the design frequencies omega=")
        omega = _grid(omega, "omega")
        maps = _frequency_data(disturbance, input, estimate, weight, omega, prob.dt)
        taps, per_plant, baseline, t_low = _gain_frequency(*maps, omega, prob, stats)
    objective = float(np.max(per_plant))
    _warn_inaccurate(stats, objective, t_low, stacklevel=2)
    if method == "frequency":
        offgrid = _gain_offgrid(disturbance, input, estimate, weight, omega, taps, prob)
    return CompensationDesign(
        taps=taps, lead=lead, filter=_causal_part(taps, prob.dt), objective=objective,
        per_plant=per_plant, baseline=baseline, solver_objective=t_low, lower_bound=t_low,
        method=method, omega=omega, offgrid=offgrid,
        solver=stats.finish(time.perf_counter() - t_start))


__all__ = ["synthesize_compensation_gain"]
