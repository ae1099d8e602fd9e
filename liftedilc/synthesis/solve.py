"""Building and solving the convex problems (cvxpy + Clarabel), and the solver's record.

Two problem shapes cover every design:

* a minimax over frequency points, ``min t`` subject to ``|b_k - A_k x| <= t``: one
  second-order cone per point on the stacked real and imaginary parts (an SOCP), solved
  at once or by the exchange method (solve on a subset of points, add the local maxima
  of the residual that exceed the subset optimum, repeat; Hettich and Kortanek, "Semi-
  infinite programming", SIAM Review 35(3), 1993);
* a minimax of spectral norms of affine matrix functions, ``min t`` subject to
  ``sigma_max(B_p - sum_j x_j A_pj) <= t`` (an SDP).

Any status without a solution raises :class:`~liftedilc.errors.SolverFailedError`; an
``optimal_inaccurate`` one is recorded and warned about by the callers.
"""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np

from liftedilc._validate import check_choice
from liftedilc.errors import InaccurateSolutionWarning, SolverFailedError, SystemTypeError

from .defaults import EXCHANGE_MAX_ROUNDS, SOLVER
from .results import SolverStats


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


def _solve(prob: cp.Problem, stats: _StatsAccumulator, options: dict, *variables) -> None:
    """Solve with Clarabel; raise SolverFailedError on any status without a solution.

    The one solver-status check of the synthesis: ``optimal`` and ``optimal_inaccurate``
    pass (the caller recomputes the objective from the solution and warns on the latter),
    every other status raises, and so does an accepted status that left one of
    ``variables`` without a value.
    """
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
        if any(v.value is None for v in variables):
            raise SolverFailedError(
                f"the solver {SOLVER} returned status {status!r} without a solution")
        return
    hint = ""
    if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        hint = (" (the constraints admit no filter: relax tap_bounds or gain_bound; in a "
                "scenario file [synthesis] max_gain, causal_taps or lead)")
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
        _solve(prob, stats, options, x, t)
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
    _solve(prob, stats, options, x, t)
    return np.asarray(x.value, dtype=float), float(t.value)



def _solver_options(solver_options) -> dict:
    """Extra Clarabel options; a ``"solver"`` entry may only name Clarabel itself."""
    if solver_options is None:
        return {}
    if not isinstance(solver_options, dict):
        raise SystemTypeError(
            f"solver_options must be a dict, got {type(solver_options).__name__}")
    options = dict(solver_options)
    if "solver" in options:
        check_choice(options.pop("solver"), "solver_options['solver'] (always CLARABEL)",
                     (SOLVER,))
    return options


def _inaccurate_message(stats: _StatsAccumulator, objective: float, claimed: float
                        ) -> str | None:
    """The warning text when the final solve was ``optimal_inaccurate``, else ``None``."""
    if stats.statuses[-1] != cp.OPTIMAL_INACCURATE:
        return None
    return (f"{SOLVER} reported an inaccurate solution (status 'optimal_inaccurate'); the "
            f"recomputed objective is {objective:.6g} (solver claimed {claimed:.6g})")


def _warn_inaccurate(stats: _StatsAccumulator, objective: float, claimed: float, *,
                     stacklevel: int) -> str | None:
    msg = _inaccurate_message(stats, objective, claimed)
    if msg is not None:
        warnings.warn(msg, InaccurateSolutionWarning, stacklevel=stacklevel + 1)
    return msg
