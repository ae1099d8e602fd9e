"""FIR learning filters: their trial maps, their input correction and their synthesis.

The filter has ``lead`` non-causal taps and ``causal_taps`` causal ones,
``L(z) = sum_{k=-lead}^{causal_taps-1} l_k z^{-k}``, ``taps[j] = l_{j - lead}``; the ILC
update ``u_{k+1} = u_k + L e_k`` gives the error map ``e_{k+1} = (I - G L) e_k`` (the
package docs, :mod:`liftedilc.synthesis`, describe the windows and objectives).
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.signal as sig

from liftedilc._validate import as_int, as_vector, check_choice
from liftedilc.errors import (
    CausalLimitWarning,
    DesignCheckError,
    NotSISOError,
    ParameterError,
)
from liftedilc.operators.frequency import fir_frequency_response, realization_frequency_response
from liftedilc.operators.toeplitz import Toeplitz

from .causal import _causal_limit
from .defaults import (
    DEFAULT_GRID,
    EXCHANGE_TOL,
    MAX_LIFTED_N,
    METHODS,
    OFFGRID_FACTOR,
    OFFGRID_REFINE_ROUNDS,
    OFFGRID_RTOL,
    RESONANCE_OFFSETS,
    WINDOWS,
)
from .mimo import MIMO_DEFAULT_GRID, synthesize_mimo_filter
from .plants import (
    _causal_part,
    _check_same_dt,
    _check_stable,
    _count,
    _dense_grid,
    _design_plants,
    _fir_matrix,
    _grid,
    _markov,
    _optional_weight,
    _Plant,
    _positive,
    _prepare_plant,
    _prepare_plants,
    _resonance_points,
    _scaled_bounds,
    _tap_bounds,
    _violators,
    _Weight,
)
from .results import FrequencyCheck, LearningFilterDesign, PlantSetCheck
from .solve import _minimax_socp, _sdp, _solver_options, _StatsAccumulator, _warn_inaccurate


# ----------------------------------------------------------------------------------------
# lifted learning maps
# ----------------------------------------------------------------------------------------
def _exact_toeplitz(lead: int, window: str, weight: _Weight | None = None) -> bool:
    """Whether ``Q_N (I - G L)_N`` is an exact N x N section of a Toeplitz operator.

    Without a weight it is one for the pre-actuated window, or without lead taps (both
    windows coincide); a weight keeps it one only when filter and weight are causal (a
    product of lower-triangular Toeplitz matrices). Only then does the frequency sup bound
    its norm for every N (``docs/theory/toeplitz.md``).
    """
    if weight is None:
        return window == "pre-actuated" or lead == 0
    return lead == 0 and weight.causal


def _shift_sections(g: np.ndarray, n_taps: int, lead: int, N: int, window: str) -> np.ndarray:
    """``M_j`` with ``(G L)_N = sum_j taps[j] M_j``: shape ``(n_taps, N, N)``.

    ``n_taps = lead + causal_taps``. Pre-actuated: ``M_j[i, i'] = g_{i - i' - o_j}``
    (``o_j = j - lead``), the exact Toeplitz section. Truncated: columns with
    ``i' + o_j < 0`` vanish (the lead tap would act before the trial starts).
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


def _map_taps(g: np.ndarray, taps: np.ndarray, lead: int, N: int) -> np.ndarray:
    """Taps of ``1 - G L`` from offset ``-lead`` to ``N - 1``: ``c = delta - g * l``."""
    c = -sig.convolve(taps, g[: N + lead], method="auto")[: N + lead]
    c = np.concatenate([c, np.zeros(N + lead - c.size)])
    c[lead] += 1.0
    return c


def _boundary_correction(g, taps, lead, N) -> np.ndarray:
    """Truncated minus exact: ``E[:, j] = sum_{m<0} g_{i-m} l_{m-j}`` for ``j < lead``."""
    E = np.zeros((N, lead))
    for j in range(lead):
        for m in range(j - lead, 0):
            tap = taps[m - j + lead]
            # g_{i-m} for i = 0..N-1: g[-m .. N-1-m]
            E[:, j] += tap * g[-m: N - m]
    return E


def _trial_map(p: _Plant, taps, lead, N, window, weight):
    """``Q_N (I - G L)_N``: the exact Toeplitz section when there is one, else dense."""
    g = _markov(p, N + lead)
    section = Toeplitz(_map_taps(g, taps, lead, N), lead, N)
    if weight is None and _exact_toeplitz(lead, window):
        return section
    T = section.to_dense()
    if not _exact_toeplitz(lead, window):
        # Truncated window: the lead taps acting before the trial start are missing.
        T[:, :lead] += _boundary_correction(g, taps, lead, N)
    if weight is not None:
        T = weight.lifted(N) @ T
    return T


def design_trial_map(design: LearningFilterDesign, N: int, *, plant=None,
                     dt: float | None = None, window: str | None = None):
    """The lifted error map ``T = Q_N (I - G L)_N`` of a design on a trial of N samples.

    Parameters
    ----------
    design : LearningFilterDesign
        The synthesized filter.
    N : int
        Trial length.
    plant : system or LiftedSystem, optional
        Another plant (default: the first design plant).
    dt : float, optional
        Sample time for a continuous ``plant`` (default: the design's).
    window : str, optional
        Override the design's window.

    Returns
    -------
    Toeplitz or ndarray
        An exact two-sided :class:`~liftedilc.operators.toeplitz.Toeplitz` section
        (pre-actuated window without Q, or causal), else the dense N x N matrix.

    Raises
    ------
    SampleTimeError
        ``plant``'s sample time differs from the design's.
    InvalidChoiceError, ParameterError
        An unknown ``window``, or ``N < 1``.

    Examples
    --------
    >>> import control as ct
    >>> import numpy as np
    >>> from liftedilc.synthesis import design_trial_map, synthesize_learning_filter
    >>> d = synthesize_learning_filter(ct.tf([2.0], [1], dt=1.0), causal_taps=1, grid=16)
    >>> d.taps                                              # L = 1 / G
    array([0.5])
    >>> T = design_trial_map(d, 3, plant=ct.tf([2.5], [1], dt=1.0))   # a 25 % gain error
    >>> bool(np.allclose(T.to_dense(), (1 - 2.5 * 0.5) * np.eye(3)))
    True
    """
    N = as_int(N, "N", minimum=1)
    window = design.window if window is None else check_choice(window, "window", WINDOWS)
    if plant is None:
        p = _design_plants(design.systems[:1], design.shifts[:1], design.dt)[0]
    else:
        p = _prepare_plant(plant, dt if dt is not None else design.dt, "plant")
        _check_same_dt([p], design.dt, "plant", "the design")
    return _trial_map(p, design.taps, design.lead, N, window, _optional_weight(design.Q, design.dt))


def learning_correction(design: LearningFilterDesign, e, *, window: str | None = None
                        ) -> np.ndarray:
    """The input correction ``Delta u = L e`` of one trial (``u_{k+1} = u_k + Delta u``).

    With the pre-actuated window the result has ``N + lead`` samples, ``Delta u(-lead ..
    N-1)``; with the truncated window ``N`` samples ``Delta u(0 .. N-1)``.

    Parameters
    ----------
    design : LearningFilterDesign
        The synthesized filter (taps ``f[-lead .. lag]``).
    e : array_like, shape (N,)
        The error of the trial.
    window : str, optional
        ``"pre-actuated"`` or ``"truncated"`` (keyword-only; default the design's window).

    Returns
    -------
    numpy.ndarray, shape (N + lead,) or (N,)
        The correction ``Delta u``.

    Raises
    ------
    InvalidChoiceError
        An unknown ``window``.
    DimensionError, NonFiniteError
        ``e`` is not a finite non-empty vector.

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc.synthesis import synthesize_learning_filter, learning_correction
    >>> d = synthesize_learning_filter(ct.tf([2.0], [1], dt=1.0), causal_taps=1, grid=16)
    >>> learning_correction(d, np.ones(3)).round(6)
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
@dataclass(frozen=True)
class _FilterProblem:
    """The validated inputs of one learning-filter synthesis."""

    plants: list[_Plant]
    checks: list[_Plant] | None
    weight: _Weight | None
    Q: object
    causal_taps: int
    lead: int
    method: str
    window: str
    omega: np.ndarray
    N: int | None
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
    def dt(self) -> float:
        return self.plants[0].dt


def _filter_problem(plants, causal_taps, lead, *, method, dt, Q, grid, N, window, gain_bound,
                    tap_bounds, check_plants, offgrid_factor, max_lifted_N, exchange,
                    exchange_tol, solver_options) -> _FilterProblem:
    causal_taps = as_int(causal_taps, "causal_taps", minimum=1)
    lead = as_int(lead, "lead", minimum=0)
    method = check_choice(method, "method", METHODS)
    window = check_choice(window, "window", WINDOWS)
    offgrid_factor = _count(offgrid_factor, "offgrid_factor", minimum=1)
    max_lifted_N = as_int(max_lifted_N, "max_lifted_N", minimum=1)
    exchange_tol = _positive(exchange_tol, "exchange_tol")
    if gain_bound is not None:
        gain_bound = _positive(gain_bound, "gain_bound")
    options = _solver_options(solver_options)
    bounds = _tap_bounds(tap_bounds, lead + causal_taps)

    prepared = _prepare_plants(plants, dt, "plants")
    weight = _optional_weight(Q, prepared[0].dt)
    checks = None if check_plants is None else _prepare_plants(check_plants, dt, "check_plants")
    if checks is not None:
        _check_same_dt(checks, prepared[0].dt, "check_plants", "the design plants")
    if method == "frequency":
        _check_stable(prepared, "plants")
        if checks is not None:
            _check_stable(checks, "check_plants")
    else:
        N = _lifted_N(N, max_lifted_N)
    return _FilterProblem(
        plants=prepared, checks=checks, weight=weight, Q=Q, causal_taps=causal_taps, lead=lead,
        method=method, window=window, omega=_grid(grid), N=N if method == "lifted" else None,
        gain_bound=gain_bound, bounds=bounds, options=options, exchange=exchange,
        exchange_tol=exchange_tol, offgrid_factor=offgrid_factor)


def _lifted_N(N, max_lifted_N: int) -> int:
    if N is None:
        raise ParameterError("method='lifted' needs the trial length N=")
    N = as_int(N, "N", minimum=1)
    if N > max_lifted_N:
        raise ParameterError(
            f"N={N} exceeds max_lifted_N={max_lifted_N} for the lifted SDP: Clarabel's "
            "cost grows like N^5-N^6 (PSD cones of N(N+1)/2 entries; measured 7-10 s at "
            "N = 50, 21 s at N = 60, minutes at N = 100). Use method='frequency' and "
            "certify at your N with certify_design, or raise max_lifted_N deliberately")
    return N


def _window_messages(prob: _FilterProblem, *, stacklevel: int):
    """The causal limit (warned about) and the truncated-window note."""
    messages: list[str] = []
    limit = _causal_limit(prob.plants, prob.weight) if prob.lead == 0 else None
    if limit is not None:
        messages.append(limit.message)
        warnings.warn(limit.message, CausalLimitWarning, stacklevel=stacklevel + 1)
    if prob.lead > 0 and prob.window == "truncated":
        messages.append(
            f"window='truncated' with lead={prob.lead}: the lead taps are cut at the trial "
            "start, I - G L is not a Toeplitz section and the frequency bound does not hold "
            "for it; certify at your N (certify_design) or use window='pre-actuated'")
    return limit, messages


def _design_frequency(prob: _FilterProblem, stats: _StatsAccumulator):
    """The minimax SOCP on the design grid: ``(taps, per-plant objective, solver's bound)``."""
    omega, n_taps = prob.omega, prob.n_taps
    Phi = _fir_matrix(n_taps, prob.lead, omega)
    Gw = np.array([realization_frequency_response(p.real, omega) for p in prob.plants])
    Qw = (np.ones(omega.size, dtype=complex) if prob.weight is None
          else prob.weight.response(omega))
    A = (Qw * Gw)[:, :, None] * Phi[None]          # (P, M, n)
    b = np.broadcast_to(Qw, Gw.shape)
    scale = float(np.max(np.abs(Qw * Gw)))
    if scale == 0.0:
        raise ParameterError("the weighted plant response Q G is zero on the whole grid")
    A = A.reshape(-1, n_taps) / scale
    b = np.ascontiguousarray(b).reshape(-1)
    # |L| = |Phi x| / scale <= gain_bound, normalized to a unit bound: the plant's scale
    # (|G| ~ 1e-6 for the AMB) would otherwise make the rows badly scaled.
    gain_rows = None if prob.gain_bound is None else Phi / (prob.gain_bound * scale)
    M = omega.size
    segments = [(k * M, (k + 1) * M) for k in range(len(prob.plants))]
    x, t_low = _minimax_socp(b, A, gain_rows, None if prob.gain_bound is None else 1.0,
                             _scaled_bounds(prob.bounds, scale), prob.options, stats,
                             segments=segments, exchange=prob.exchange,
                             exchange_tol=prob.exchange_tol, init_points=None)
    taps = x / scale
    per_plant = np.max(np.abs(Qw * (1 - Gw * (Phi @ taps))), axis=1)
    return taps, per_plant, t_low


def _design_lifted(prob: _FilterProblem, stats: _StatsAccumulator):
    """The minimax SDP at trial length N: ``(taps, per-plant objective, solver's bound)``."""
    N, lead, n_taps = prob.N, prob.lead, prob.n_taps
    gs = [_markov(p, N + lead) for p in prob.plants]
    scale = max(float(np.sum(np.abs(g[:N]))) for g in gs)
    if scale == 0.0:
        raise ParameterError("the plant's lifted operator is zero")
    Qn = None if prob.weight is None else prob.weight.lifted(N)
    blocks = []
    for g in gs:
        Ms = _shift_sections(g, n_taps, lead, N, prob.window) / scale
        B = np.eye(N)
        if Qn is not None:
            Ms = np.einsum("ik,jkl->jil", Qn, Ms)
            B = Qn
        blocks.append((B, Ms))
    gain_rows = (None if prob.gain_bound is None
                 else _fir_matrix(n_taps, lead, prob.omega) / (prob.gain_bound * scale))
    x, t_low = _sdp(blocks, gain_rows, None if prob.gain_bound is None else 1.0,
                    _scaled_bounds(prob.bounds, scale), prob.options, stats,
                    toeplitz=_exact_toeplitz(lead, prob.window, prob.weight))
    taps = x / scale
    per_plant = np.array([np.linalg.norm(B - np.tensordot(x, Ms, axes=1), 2)
                          for B, Ms in blocks])
    return taps, per_plant, t_low


def _solve_design(prob: _FilterProblem, stats: _StatsAccumulator, messages: list[str]):
    """``(problem on the final grid, check grid or None, (taps, per_plant, solver_obj))``."""
    if prob.method == "frequency":
        return _refined_frequency_design(prob, stats, messages)
    return prob, None, _design_lifted(prob, stats)


def _check_values(plants, taps, lead, weight, omega) -> tuple[np.ndarray, np.ndarray]:
    """``|Q (1 - G_p L)|`` per plant and frequency (shape ``(P, M)``), and ``L`` there."""
    Lw = fir_frequency_response(taps, lead, omega)
    Qw = np.ones(omega.size, dtype=complex) if weight is None else weight.response(omega)
    vals = np.array([np.abs(Qw * (1 - realization_frequency_response(p.real, omega) * Lw))
                     for p in plants])
    return vals, Lw


def _frequency_check(plants, taps, lead, weight, omega, factor) -> FrequencyCheck:
    vals, Lw = _check_values(plants, taps, lead, weight, omega)
    per = vals.max(axis=1)
    k = int(np.argmax(per))
    return FrequencyCheck(omega=omega, per_plant=per, worst=float(per[k]),
                          worst_omega=float(omega[int(np.argmax(vals[k]))]), factor=factor,
                          gain_max=float(np.max(np.abs(Lw))))


def _refined_frequency_design(prob: _FilterProblem, stats: _StatsAccumulator,
                              messages: list[str]):
    """The frequency design whose objective its own off-grid check confirms.

    The design grid first gets points at the plants' lightly damped poles and zeros; after
    each solve the check grid (``offgrid_factor`` times denser, plus the design grid) is
    evaluated and its local maxima above ``objective (1 + OFFGRID_RTOL)`` (or a gain above
    ``gain_bound``) are added and the SOCP re-solved, at most ``OFFGRID_REFINE_ROUNDS``
    times. Returns the problem on the final grid, the check grid and the design.

    Raises
    ------
    DesignCheckError
        The check grid still exceeds the design objective after the last round.
    """
    base = _dense_grid(prob.omega, prob.offgrid_factor)
    extra = np.setdiff1d(_resonance_points([p.real for p in prob.plants], prob.omega,
                                           RESONANCE_OFFSETS), prob.omega)
    omega = np.union1d(prob.omega, extra)
    if extra.size:
        messages.append(f"refined: {extra.size} points added at lightly damped poles/zeros")
    for round_ in range(OFFGRID_REFINE_ROUNDS + 1):
        cur = dataclasses.replace(prob, omega=omega)
        taps, per_plant, solver_obj = _design_frequency(cur, stats)
        objective = float(np.max(per_plant))
        check = np.union1d(base, omega)
        vals, Lw = _check_values(prob.plants, taps, prob.lead, prob.weight, check)
        level = objective * (1 + OFFGRID_RTOL) + 1e-9
        gains = np.abs(Lw)
        gain_ok = prob.gain_bound is None or gains.max() <= prob.gain_bound * (1 + OFFGRID_RTOL)
        if vals.max() <= level and gain_ok:
            return cur, check, (taps, per_plant, solver_obj)
        new = _violators(vals, level, check, omega)
        if not gain_ok:
            new = np.union1d(new, check[[int(np.argmax(gains))]])
        if round_ == OFFGRID_REFINE_ROUNDS or new.size == 0:
            raise DesignCheckError(
                f"off the design grid |Q (1 - G L)| reaches {vals.max():.6g} at w = "
                f"{check[int(np.argmax(vals.max(axis=0)))]:.6g} rad/sample (design grid "
                f"{objective:.6g}) or |L| {gains.max():.6g} after {round_} refinements: no "
                "checked design; give a denser grid (or more points near that frequency)")
        omega = np.union1d(omega, new)
        messages.append(f"refined: {new.size} check-grid maxima added to the design grid")
    raise AssertionError("unreachable")  # pragma: no cover


def _design_checks(prob: _FilterProblem, taps, objective: float, messages: list[str],
                   dense: np.ndarray | None = None):
    """Off-grid check of objective and gain, and the check on ``check_plants``."""
    if dense is None:
        dense = _dense_grid(prob.omega, prob.offgrid_factor)
    offgrid = _frequency_check(prob.plants, taps, prob.lead, prob.weight, dense,
                               prob.offgrid_factor)
    plant_check = None
    if prob.checks is not None:
        chk = _frequency_check(prob.checks, taps, prob.lead, prob.weight, dense,
                               prob.offgrid_factor)
        k = int(np.argmax(chk.per_plant))
        plant_check = PlantSetCheck(per_plant=chk.per_plant, worst=float(chk.per_plant[k]),
                                    worst_index=k)
        if plant_check.worst >= 1:
            messages.append(
                f"check plant {k} reaches sup |Q(1 - G L)| = {plant_check.worst:.6g} >= 1 on "
                "the dense grid: the robust design does not cover the check set")
    elif len(prob.plants) > 1:
        messages.append(
            f"robust design over {len(prob.plants)} plants: pass check_plants= (a denser set, "
            "e.g. the box corners) to check plants the design did not see")
    return offgrid, plant_check


def _filter_design(prob: _FilterProblem, taps, per_plant, solver_obj, offgrid, plant_check,
                   limit, messages, stats) -> LearningFilterDesign:
    bounds = prob.bounds
    return LearningFilterDesign(
        taps=taps, lead=prob.lead, filter=_causal_part(taps, prob.dt),
        objective=float(np.max(per_plant)), per_plant=per_plant,
        solver_objective=float(solver_obj), lower_bound=float(solver_obj),
        method=prob.method, window=prob.window,
        exact_toeplitz=_exact_toeplitz(prob.lead, prob.window, prob.weight), N=prob.N,
        omega=prob.omega if prob.method == "frequency" else None, offgrid=offgrid,
        plant_check=plant_check, solver=stats, causal_limit=limit, messages=tuple(messages),
        dt=prob.dt, gain_bound=prob.gain_bound,
        tap_bounds=None if bounds is None else (bounds[0].copy(), bounds[1].copy()),
        systems=tuple(p.system for p in prob.plants),
        shifts=tuple(p.shift for p in prob.plants), Q=prob.Q)


def _is_mimo(plants) -> bool:
    """Whether the (first) plant has several inputs or outputs."""
    first = plants[0] if isinstance(plants, (list, tuple)) and plants else plants
    if isinstance(first, (ct.StateSpace, ct.TransferFunction)):
        return first.ninputs > 1 or first.noutputs > 1
    return tuple(getattr(first, "blocks", (1, 1))) != (1, 1)


def _mimo_design(plants, causal_taps, lead, *, method, dt, Q, grid, N, window, gain_bound,
                 tap_bounds, check_plants, offgrid_factor, solver_options):
    """:func:`synthesize_learning_filter` for a ``p x m`` plant: the MIMO design."""
    unsupported = {"method": method != "frequency", "window": window != "pre-actuated",
                   "tap_bounds": tap_bounds is not None,
                   "check_plants": check_plants is not None}
    bad = [k for k, v in unsupported.items() if v]
    if bad:
        raise ParameterError(f"a MIMO learning-filter design supports {', '.join(bad)} only "
                             "at the default (frequency method, pre-actuated window, no tap "
                             "bounds, no check plants)")
    if N is None:
        first = plants[0] if isinstance(plants, (list, tuple)) else plants
        p, m = (first.noutputs, first.ninputs) if hasattr(first, "ninputs") else first.blocks
        raise NotSISOError(
            f"the plant has {m} inputs and {p} outputs: choose one channel for a SISO design, "
            "or give N= (the trial length at which every plant's lifted map is certified) "
            "for the MIMO design")
    return synthesize_mimo_filter(plants, causal_taps, lead, N=N, dt=dt, Q=Q,
                                  grid=MIMO_DEFAULT_GRID if grid is None else grid,
                                  gain_bound=gain_bound, offgrid_factor=offgrid_factor,
                                  solver_options=solver_options)


def synthesize_learning_filter(
    plants, causal_taps: int = 32, lead: int = 0, *, method: str = "frequency",
    dt: float | None = None, Q=None, grid=None, N: int | None = None,
    window: str = "pre-actuated", gain_bound: float | None = None, tap_bounds=None,
    check_plants=None, offgrid_factor: int = OFFGRID_FACTOR,
    max_lifted_N: int = MAX_LIFTED_N, exchange: bool = True,
    exchange_tol: float = EXCHANGE_TOL, solver_options: dict | None = None,
) -> LearningFilterDesign:
    """Synthesize an FIR learning filter minimizing the worst-case ``||Q (I - G L)||``.

    Parameters
    ----------
    plants : system, LiftedSystem or sequence of them
        One plant, or a finite plant set for a robust design (minimize the worst case).
        Continuous systems are ZOH-sampled with ``dt``. For ``method="frequency"`` the
        plants must be stable. A ``p x m`` system gets the ``m x p`` filter of
        :func:`~liftedilc.synthesis.mimo.synthesize_mimo_filter` (``N`` required).
    causal_taps : int
        Number of causal taps (offsets ``0 .. causal_taps-1``), at least 1.
    lead : int
        Number of non-causal taps (offsets ``-lead .. -1``); ``lead + causal_taps`` in all.
    method : {"frequency", "lifted"}
        Frequency-sampled SOCP on ``grid``, or lifted SDP on a trial of ``N`` samples.
    dt : float, optional
        Sample time for continuous plants (keyword only; no default).
    Q : optional
        Weight: a discrete python-control system or an FIR ``(taps, lead)``.
    grid : int or array_like, optional
        Design frequencies (count, uniform on [0, pi], or values in rad/sample); default
        ``DEFAULT_GRID``, ``MIMO_DEFAULT_GRID`` for a MIMO plant.
    N : int, optional
        Trial length of the lifted SDP (``method="lifted"``) or of the MIMO certificate.
    window : {"pre-actuated", "truncated"}
        Trial window (package docs): the lifted SDP designs for it, the frequency design
        assumes the pre-actuated one (the result flags a truncated one).
    gain_bound : float, optional
        Noise-amplification bound ``max_w |L(e^jw)| <= gain_bound`` on the design grid.
    tap_bounds : (lower, upper), optional
        Scalar or per-tap bounds (``None`` for no bound on a side).
    check_plants : sequence of systems, optional
        A denser plant set to check the design on (a few plants do not cover their box).
    offgrid_factor : int
        The off-grid check uses this many times more frequencies than the design grid.
    max_lifted_N : int
        Cap on ``N`` for the lifted SDP (its cost grows fast, see package docs).
    exchange, exchange_tol : bool, float
        Solve the SOCP by the exchange method (default) or at once; its relative gap.
    solver_options : dict, optional
        Extra keyword arguments for Clarabel (through ``cvxpy.Problem.solve``).

    Returns
    -------
    LearningFilterDesign or MIMOFilterDesign
        Unpacks as ``taps, lead, objective``.

    Raises
    ------
    SolverFailedError
        The solver returned no solution (infeasible constraints, numerical failure).
    DesignCheckError
        The design's own off-grid check still exceeds its objective after refining.
    UnstableLoopError, InvalidChoiceError, ParameterError, DimensionError
        An unstable plant (frequency method); a bad method, window or solver; a number out
        of range (``N`` above ``max_lifted_N``; crossed tap bounds); bad tap counts/shapes.

    Warns
    -----
    CausalLimitWarning
        ``lead = 0`` and a plant has a zero outside the unit circle (package docs).
    InaccurateSolutionWarning
        The solver reported ``optimal_inaccurate`` (recorded in ``solver.inaccurate``).

    Examples
    --------
    A static plant ``G = 2``: the optimum ``L = 1/2`` reaches zero.

    >>> import control as ct
    >>> from liftedilc.synthesis import synthesize_learning_filter
    >>> taps, lead, obj = synthesize_learning_filter(ct.tf([2.0], [1], dt=1.0), 1, grid=16)
    >>> round(float(taps[0]), 6), lead, obj < 1e-6
    (0.5, 0, True)
    """
    kw = {"method": method, "dt": dt, "Q": Q, "N": N, "window": window, "gain_bound":
          gain_bound, "tap_bounds": tap_bounds, "check_plants": check_plants,
          "offgrid_factor": offgrid_factor, "solver_options": solver_options}
    if _is_mimo(plants):
        return _mimo_design(plants, causal_taps, lead, grid=grid, **kw)
    t_start = time.perf_counter()
    prob = _filter_problem(plants, causal_taps, lead, grid=DEFAULT_GRID if grid is None else
                           grid, max_lifted_N=max_lifted_N, exchange=exchange,
                           exchange_tol=exchange_tol, **kw)
    limit, messages = _window_messages(prob, stacklevel=2)
    stats = _StatsAccumulator()
    prob, dense, (taps, per_plant, solver_obj) = _solve_design(prob, stats, messages)
    objective = float(np.max(per_plant))
    inaccurate = _warn_inaccurate(stats, objective, solver_obj, stacklevel=2)
    messages += [] if inaccurate is None else [inaccurate]
    offgrid, plant_check = _design_checks(prob, taps, objective, messages, dense)
    return _filter_design(prob, taps, per_plant, solver_obj, offgrid, plant_check, limit,
                          messages, stats.finish(time.perf_counter() - t_start))

__all__ = ["synthesize_learning_filter", "design_trial_map", "learning_correction"]
