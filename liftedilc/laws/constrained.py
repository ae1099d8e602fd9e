"""Actuator limits on a learning law: the Euclidean projection of an update onto its limits.

A law proposes ``u_{k+1}``; the hardware accepts only inputs in the convex set

    C = {u : lower <= u <= upper,
             |u(t) - u(t-1)| <= rate_max(t),
             |output_offset + output_map u| <= output_max (elementwise),
             and for each further output y = offset + map u: |y| <= max,
             |y(t) - y(t-1)| <= rate_max(t)}

where ``output_map`` is any lifted map from the feedforward to a signal that must stay
limited (the setpoint-to-voltage map of a stabilized loop, so the *applied* voltage is
limited) and ``output_offset`` that signal's part not caused by the feedforward (the
reference's contribution); further outputs (``outputs=``: an amplifier's voltage with its
slew, a coil's current) the same way. :func:`project_input` returns the point of ``C``
nearest to the proposal, ``P(u) = argmin_{x in C} |x - u|_2``; :class:`ConstrainedLaw`
wraps any law as ``u_{k+1} = P(law.update(u_k, e_k))``.

Why a projection (``docs/theory/constrained-ilc.md``): ``P`` onto a closed convex set is
nonexpansive, ``|P(a) - P(b)| <= |a - b|``. If the unconstrained input map
``u -> T_u u + c`` is a contraction (``|T_u|_2 <= gamma < 1``), then so is ``P(T_u . + c)``
with the same ``gamma``; its unique fixed point is the unconstrained ``u_inf`` when that
point is feasible (``P(u_inf) = u_inf``), and a different, constrained fixed point when it
is not. Nothing else about the unconstrained certificates carries over: the constrained law
is not linear, so it has no trial matrices (:meth:`ConstrainedLaw.trial_maps` refuses).

Rate limit at the first sample: with ``previous=None`` the first sample is free (no
``u(-1)``); with ``previous=v`` the constraint ``|u(0) - v| <= rate_max(0)`` is added (the
last sample applied before the trial, e.g. 0 for a machine at rest).

Solving: a feasible proposal is returned unchanged without solving (status
``"inactive"``); box limits alone are solved exactly by clipping (status ``"clipped"``);
otherwise first a primal-dual active-set iteration on the limits' rows (status
``"active-set"``: accepted only when its point satisfies the KKT conditions, which makes it
the projection; the bearing's few active samples of ~2000 rows take 7-11 iterations), and
when that declines (many rows active, no convergence, a wrong final point) a QP in the input
only (cvxpy + Clarabel, status ``"optimal"`` or ``"optimal_inaccurate"``, which warns).
Infeasible limits raise :class:`~liftedilc.errors.ParameterError` naming the limit (and the
sample where an exact reachability argument finds one).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
import scipy.linalg as sla

from liftedilc._validate import as_positive, as_vector
from liftedilc.errors import (
    DimensionError,
    InaccurateSolutionWarning,
    NonFiniteError,
    NumericalError,
    ParameterError,
    SolverFailedError,
    SystemTypeError,
)
from liftedilc.operators.base import as_operator

from ._output_rows import _output_map, differenced, state_expr
from .base import LawMaps, input_length, realtime_filter

#: Clarabel's feasibility and duality-gap tolerances on the scaled QP (every limit is
#: divided by its own magnitude, the input by its scale, so these are relative): how
#: feasible the solver's "feasible" is.
PROJECTION_SOLVER_TOL = 1e-10

#: Rows within this (relative to the limit's magnitude) of their bound at the solver's
#: point are held as equalities in the active-set polish of the projection (see
#: ``_polish``): above the solver's ~sqrt(PROJECTION_SOLVER_TOL) offset from a
#: degenerate optimum, far below any limit's own scale.
POLISH_ACTIVE_RTOL = 1e-4

#: Largest violation (relative to each limit's magnitude, see :func:`project_input`)
#: accepted after solving; above it the projection raises NumericalError. Four orders
#: above the solver tolerance: Clarabel's interior point stops ~1e-10 inside or outside.
PROJECTION_FEASIBILITY_RTOL = 1e-7

_LIMIT_KEYS = ("lower", "upper", "rate_max", "previous", "output_map", "output_offset",
               "output_max", "outputs")

#: The keys of one entry of ``project_input(outputs=...)``.
OUTPUT_KEYS = ("map", "max", "offset", "rate_max", "previous")


@dataclass(frozen=True)
class ConstrainedUpdate:
    """The projected input and what the projection did.

    Returned by :func:`project_input` (and ``ConstrainedLaw.project``).

    Parameters
    ----------
    u : ndarray
        The projected input (the proposal itself when no limit was violated).
    active : bool
        True when the proposal violated a limit (and was moved).
    status : str
        ``"inactive"`` (unchanged, no solve), ``"clipped"`` (box limits only: exact
        clipping), ``"active-set"`` (the active-set iteration's point, KKT-checked), or
        the QP's solver status (``"optimal"``, ``"optimal_inaccurate"``).
    distance : float
        ``|u - proposal|_2``.
    max_violation_before, max_violation_after : float
        The largest limit violation of the proposal and of ``u``, each divided by the
        magnitude of the limit it violates (its largest finite bound at that sample; the
        input scale for a zero limit): dimensionless, 0 when every limit holds.

    Notes
    -----
    Unpacks as ``u, active = project_input(...)``.

    Examples
    --------
    >>> from liftedilc.laws import project_input
    >>> r = project_input([0.5, 2.0], upper=1.0)
    >>> r.status, r.distance, r.max_violation_before, r.max_violation_after
    ('clipped', 1.0, 1.0, 0.0)
    """

    u: np.ndarray
    active: bool
    status: str
    distance: float
    max_violation_before: float
    max_violation_after: float

    def __iter__(self):
        return iter((self.u, self.active))


@dataclass(frozen=True)
class _Family:
    """Rows ``lo <= a0 + A u <= hi`` of one limit (``A=None``: identity, ``"diff"``:
    first differences; ``diff``: the rows are the first difference of ``A u``), with the
    magnitude each row's violation is measured against."""

    name: str
    A: object
    a0: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    scale: np.ndarray
    #: ``(A, B, C, D)`` of a causal Toeplitz ``A`` (its column is the impulse response):
    #: the QP then uses the state recursion, O(n) sparse rows instead of n^2 dense ones.
    real: tuple | None = None
    #: ``"diff0"``/``"diff"``: rows of ``differenced(A u)`` (an output's rate limit).
    diff: str | None = None

    def value(self, u: np.ndarray) -> np.ndarray:
        if self.A is None:
            return u + self.a0
        if isinstance(self.A, str):  # "diff" or "diff0" (with the sample before the trial)
            d = np.diff(u)
            return (np.concatenate([[u[0]], d]) if self.A == "diff0" else d) + self.a0
        return differenced(self.A @ u, self.diff) + self.a0

    def dense(self, n: int) -> np.ndarray:
        """The rows ``A`` as a dense matrix (for the active-set polish)."""
        if self.A is None:
            return np.eye(n)
        if isinstance(self.A, str):
            D = np.eye(n) - np.eye(n, k=-1)
            return D if self.A == "diff0" else D[1:]
        return differenced(self.A, self.diff)

    def violation(self, u: np.ndarray) -> float:
        v = self.value(u)
        excess = np.maximum(self.lo - v, v - self.hi)
        return float(max(0.0, np.max(excess / self.scale))) if excess.size else 0.0


def _limit(value, name: str, n: int, *, nonnegative: bool = False) -> np.ndarray:
    """A scalar or length-n limit (``+-inf`` allowed: no limit at that sample)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SystemTypeError(f"{name} must be a real number or array, got {value!r}") from exc
    if np.iscomplexobj(value):
        raise SystemTypeError(f"{name} must be real")
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise DimensionError(f"{name} must be a scalar or have length {n}, got shape "
                             f"{arr.shape}")
    if np.any(np.isnan(arr)):
        raise NonFiniteError(f"{name} contains NaN (first at sample "
                             f"{int(np.flatnonzero(np.isnan(arr))[0])})")
    if nonnegative and np.any(arr < 0):
        t = int(np.flatnonzero(arr < 0)[0])
        raise ParameterError(f"{name} must be >= 0, got {arr[t]:.6g} at sample {t}")
    return arr


def _magnitude(lo: np.ndarray, hi: np.ndarray, fallback: float) -> np.ndarray:
    mag = np.maximum(np.where(np.isfinite(lo), np.abs(lo), 0.0),
                     np.where(np.isfinite(hi), np.abs(hi), 0.0))
    return np.where(mag > 0, mag, fallback)


def _families(u, lower, upper, rate_max, previous, output_map, output_offset, output_max,
              outputs=None):
    """The validated limits as constraint families, and the input scale."""
    n = u.size
    lo = _limit(-np.inf if lower is None else lower, "lower", n)
    hi = _limit(np.inf if upper is None else upper, "upper", n)
    finite = np.concatenate([np.abs(u), np.abs(lo[np.isfinite(lo)]),
                             np.abs(hi[np.isfinite(hi)])])
    s = float(np.max(finite)) if finite.size and np.max(finite) > 0 else 1.0
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        t = int(bad[0])
        raise ParameterError(f"infeasible limits: lower[{t}] = {lo[t]:.6g} > upper[{t}] = "
                             f"{hi[t]:.6g}")
    fams = []
    if np.any(np.isfinite(lo)) or np.any(np.isfinite(hi)):
        fams.append(_Family("box", None, np.zeros(n), lo, hi, _magnitude(lo, hi, s)))
    if previous is not None and rate_max is None:
        raise ParameterError("previous= is the sample before the trial for the rate limit: "
                             "give rate_max= too")
    if rate_max is not None:
        r = _limit(rate_max, "rate_max", n, nonnegative=True)
        if previous is None:
            r = r[1:]
            a0, kind = np.zeros(n - 1), "diff"
        else:
            try:
                p = float(previous)
            except (TypeError, ValueError) as exc:
                raise SystemTypeError(f"previous must be a real number (u(-1)), got "
                                      f"{previous!r}") from exc
            if not np.isfinite(p):
                raise NonFiniteError(f"previous must be finite, got {p}")
            a0, kind = np.concatenate([[-p], np.zeros(n - 1)]), "diff0"
        fams.append(_Family("rate", kind, a0, -r, r, _magnitude(-r, r, s)))
    if output_map is None:
        if output_max is not None or output_offset is not None:
            raise ParameterError("output_max=/output_offset= limit output_map @ u: give "
                                 "output_map= too")
    else:
        if output_max is None:
            raise ParameterError("output_map= needs output_max= (the limit of "
                                 "|output_offset + output_map @ u|)")
        fams += _output_families("output", output_map, output_max, output_offset, None,
                                 None, n, s)
    for k, entry in enumerate(() if outputs is None else outputs):
        if not isinstance(entry, dict) or "map" not in entry or set(entry) - set(OUTPUT_KEYS):
            raise ParameterError(f"outputs[{k}] must be a dict with 'map' and keys of "
                                 f"{list(OUTPUT_KEYS)}, got {entry!r:.80}")
        fams += _output_families(f"outputs[{k}]", *(entry.get(key) for key in OUTPUT_KEYS),
                                 n, s)
    return fams, s


def _output_families(name, omap, omax, offset, rate, previous, n: int, s: float) -> list:
    """The families of one output limit: ``|y| <= max`` and ``|y(t) - y(t-1)| <= rate``
    (``y = offset + map @ u``, ``y(-1) = previous``; None: the first step is free)."""
    if omax is None and rate is None:
        raise ParameterError(f"{name} needs a limit: max (|offset + map @ u| <= max) and/or "
                             "rate_max (its first difference)")
    if previous is not None and rate is None:
        raise ParameterError(f"{name}: previous is the output before the trial for "
                             "rate_max: give rate_max too")
    M, real = _output_map(omap, n)
    m = M.shape[0]
    off = np.zeros(m) if offset is None else as_vector(offset, "output_offset", length=m)
    big = s * max(float(np.max(np.abs(M))), 1e-300)
    fams = []
    if omax is not None:
        hi = _limit(omax, "output_max", m, nonnegative=True)
        fams.append(_Family(name, M, off, -hi, hi, _magnitude(-hi, hi, big), real))
    if rate is not None:
        r = _limit(rate, "output_rate_max", m, nonnegative=True)
        if previous is None:
            kind, a0, r = "diff", np.diff(off), r[1:]
        else:
            try:
                p = float(previous)
            except (TypeError, ValueError) as exc:
                raise SystemTypeError(f"{name}: previous must be a real number, got "
                                      f"{previous!r}") from exc
            if not np.isfinite(p):
                raise NonFiniteError(f"{name}: previous must be finite, got {p}")
            kind, a0 = "diff0", np.concatenate([[off[0] - p], np.diff(off)])
        fams.append(_Family(f"{name} rate", M, a0, -r, r, _magnitude(-r, r, big), real,
                            kind))
    return fams


def _check_reachable(fams: list[_Family], n: int) -> None:
    """Exact feasibility of box + rate (interval reachability), and of zero output rows.

    The inputs satisfying the box and the rate limit up to sample t reach exactly an
    interval at t (an interval widened by the rate limit, intersected with the box): the
    first empty one names the sample where the limits cannot be met.
    """
    by = {f.name: f for f in fams}
    for out in fams:
        if not isinstance(out.A, np.ndarray) or out.diff is not None:
            continue
        zero = ~np.any(out.A != 0, axis=1)
        bad = np.flatnonzero(zero & (np.abs(out.a0) > out.hi))
        if bad.size:
            i = int(bad[0])
            which = "" if out.name == "output" else f"{out.name}: "
            raise ParameterError(
                f"infeasible limits: {which}output_offset[{i}] = {out.a0[i]:.6g} alone "
                f"exceeds output_max[{i}] = {out.hi[i]:.6g} (row {i} of output_map is zero: "
                "no input changes it)")
    rate = by.get("rate")
    if rate is None:
        return
    box = by.get("box")
    lo = box.lo if box is not None else np.full(n, -np.inf)
    hi = box.hi if box is not None else np.full(n, np.inf)
    r = rate.hi if rate.A == "diff0" else np.concatenate([[np.inf], rate.hi])
    a, b = ((-rate.a0[0], -rate.a0[0]) if rate.A == "diff0" else (-np.inf, np.inf))
    for t in range(n):
        a, b = max(a - r[t], lo[t]), min(b + r[t], hi[t])
        if a > b:
            where = ("from previous" if t == 0 else f"from the interval reachable at sample "
                     f"{t - 1}")
            raise ParameterError(
                f"infeasible limits: at sample {t} the rate limit rate_max = {r[t]:.6g} "
                f"{where} cannot reach the box [{lo[t]:.6g}, {hi[t]:.6g}]")


def _rows(fam: _Family, z, u: np.ndarray, s: float, states: dict | None = None) -> list:
    """cvxpy constraints of one family on the scaled step ``z = (x - u) / s``.

    ``states``: the state trajectories already in the problem (:func:`state_expr`), shared
    by every family whose map has the same realization (one loop's voltage, current and
    slew: one recursion); each family gets its own without it.
    """
    v0 = fam.value(u)
    lo = (fam.lo - v0) / fam.scale
    hi = (fam.hi - v0) / fam.scale
    cons = []
    if fam.A is None:
        expr = cp.multiply(s / fam.scale, z)
    elif isinstance(fam.A, str):
        d = differenced(z, fam.A)
        if d is None:                      # one sample and no previous: no rate rows
            return []
        expr = cp.multiply(s / fam.scale, d)
    elif fam.real is not None:
        # The rate rows are the difference of the recursion's output (measured exact on
        # the bearing, where a realization of the differenced map failed: _output_rows).
        cons, Mz = state_expr(fam.real, z, z.size, states)
        d = differenced(Mz, fam.diff)
        if d is None:
            return cons
        expr = cp.multiply(s / fam.scale, d)
    else:
        expr = ((s / fam.scale)[:, None] * fam.dense(z.size)) @ z
    return cons + _bounded(expr, lo, hi)


def _all_rows(fams: list[_Family], z, u: np.ndarray, s: float) -> list:
    """The constraints of every family, realizations sharing their state trajectories."""
    states: dict = {}
    return [c for f in fams for c in _rows(f, z, u, s, states)]


def _bounded(expr, lo: np.ndarray, hi: np.ndarray) -> list:
    cons = []
    kl, kh = np.isfinite(lo), np.isfinite(hi)
    if np.all(kl):
        cons.append(expr >= lo)
    elif np.any(kl):
        cons.append(expr[np.flatnonzero(kl)] >= lo[kl])
    if np.all(kh):
        cons.append(expr <= hi)
    elif np.any(kh):
        cons.append(expr[np.flatnonzero(kh)] <= hi[kh])
    return cons


def _solve_checked(prob: cp.Problem, z: cp.Variable, what: str, fams: list[_Family],
                   u: np.ndarray, s: float) -> str:
    """Solve with Clarabel; infeasible -> the limit named, other failures raised, inaccurate
    warned (the limits are re-checked after every solve)."""
    tol = PROJECTION_SOLVER_TOL
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            prob.solve(solver=cp.CLARABEL, tol_feas=tol, tol_gap_abs=tol, tol_gap_rel=tol)
    except cp.error.SolverError as exc:
        raise SolverFailedError(f"{what} failed in Clarabel without a status ({exc})") from exc
    status = str(prob.status)
    if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        _diagnose_infeasible(fams, u, s)
    if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or z.value is None:
        raise SolverFailedError(f"{what} returned status {status!r} (Clarabel)")
    if status == cp.OPTIMAL_INACCURATE:
        warnings.warn(f"Clarabel reported an inaccurate solution of {what} (status "
                      "'optimal_inaccurate'); the limits were re-checked to "
                      f"{PROJECTION_FEASIBILITY_RTOL:g}", InaccurateSolutionWarning,
                      stacklevel=4)
    return status


def _qp(fams: list[_Family], u: np.ndarray, s: float) -> tuple[np.ndarray, str]:
    z = cp.Variable(u.size)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(z)), _all_rows(fams, z, u, s))
    status = _solve_checked(prob, z, "the projection QP", fams, u, s)
    return u + s * np.asarray(z.value, dtype=float), status


#: Iterations of the primal-dual active-set method before the projection falls back to
#: the QP (:func:`_active_set`). The bearing's slew and current projections take 7-11.
ACTIVE_SET_ITERATIONS = 25

#: The active-set iteration declines (to the QP) as soon as more rows than this fraction
#: of the input's samples are active, or the active rows are dependent: its cost grows as
#: the cube of the active rows, the QP's does not. Measured on the bearing's window (1005
#: samples): 24-126 rows active under voltage and current limits (0.13 s against 0.17 s
#: for the QP); ~1000 under a slew limit, where iterating to the decline took 26 s
#: against the QP's 0.25 s.
ACTIVE_SET_MAX_FRACTION = 0.25

#: ... but never fewer than this many rows (a small problem's rows cost nothing, and an
#: iterate may violate more rows than the solution holds active: 16 of 60 samples, 8 at
#: the solution, in a case that settles in three iterations).
ACTIVE_SET_MIN_ROWS = 64


def _active_set(fams: list[_Family], u: np.ndarray) -> np.ndarray | None:
    """The projection by a primal-dual active-set iteration, or ``None`` (then the QP).

    Start from the rows ``u`` violates, each held at the bound it violates; solve the
    projection with those rows as equalities (``x = u - A^T lam``, ``A A^T lam = A u -
    b``); keep the rows whose multiplier has the KKT sign, add the rows ``x`` violates,
    and repeat (Hintermueller, Ito and Kunisch, SIAM J. Optim. 13(3), 2002, for bound
    constraints; here on the limits' rows, each scaled to unit norm). When an active set
    comes back (the full exchange cycles), one row changes per iteration from there: the
    most wrong-signed one out, else the most violated one in. The iterates use
    the normal equations (Cholesky of ``A A^T``, ``m x m`` with ``m`` the active rows: 100
    of 2010 on the bearing; nearly dependent rows by the QR of :func:`_min_norm_step`);
    with more than :data:`ACTIVE_SET_MAX_FRACTION` of the samples active it declines at
    once. The last active set is solved again by the QR, and ``x`` is accepted only when
    it passes the polish's test: every limit within ``1e-3 PROJECTION_FEASIBILITY_RTOL`` of
    holding, and every multiplier of the KKT sign to :data:`POLISH_LAMBDA_RTOL` of the step
    ``|u - x|``. Those are the KKT conditions of the convex problem ``min |x - u|^2``,
    which makes ``x`` the projection to rounding, as the polished QP point is. Measured on
    the bearing's 30 projections of a synthesis: 5x less time than the QP, the same point
    to 1.2e-13 of the step.
    """
    n = u.size
    A = np.vstack([f.dense(n) for f in fams])
    # Unit rows: a multiplier is then a length along its row's normal, comparable with
    # the step |u - x| whatever the limit's units (a row scaled by 1e-9 made a multiplier
    # of the wrong sign look like rounding against the others, and a point that was not
    # the projection pass).
    w = np.linalg.norm(A, axis=1)
    w = np.where(w > 0, 1.0 / np.where(w > 0, w, 1.0), 1.0)
    A *= w[:, None]
    lo = np.concatenate([f.lo - f.a0 for f in fams]) * w
    hi = np.concatenate([f.hi - f.a0 for f in fams]) * w
    slack = 1e-3 * PROJECTION_FEASIBILITY_RTOL * np.concatenate([f.scale for f in fams]) * w
    v = A @ u
    side = np.where(v > hi, 1, np.where(v < lo, -1, 0))
    if not np.any(side):
        # u violates a limit only at rounding level (the stacked rows round otherwise
        # than each family's own value): the QP's case.
        return None

    def wrong_sign(sg, lam, x):
        return sg * lam < -POLISH_LAMBDA_RTOL * max(float(np.linalg.norm(u - x)), 1e-300)

    def solve(side, accurate: bool):
        idx = np.flatnonzero(side)
        sg = side[idx].astype(float)
        Aa = A[idx]
        r = Aa @ u - np.where(sg > 0, hi[idx], lo[idx])
        if accurate:
            step, lam = _min_norm_step(Aa, r)
            return u - step, lam, idx, sg
        try:
            lam = sla.cho_solve(sla.cho_factor(Aa @ Aa.T), r)
            x = u - Aa.T @ lam
            # The normal equations square the rows' condition: where their point misses
            # its own rows, the QR below (a row held active and reported violated at
            # every iteration kept the iteration from ending).
            if np.all(np.abs(Aa @ (u - x) - r) <= slack[idx]):
                return x, lam, idx, sg
        except (np.linalg.LinAlgError, sla.LinAlgError):
            pass
        # Nearly dependent rows (a limit and its rate at one sample): the QR, or least
        # squares, of _min_norm_step; the final test decides whether the point is right.
        step, lam = _min_norm_step(Aa, r)
        return u - step, lam, idx, sg

    most = max(ACTIVE_SET_MAX_FRACTION * n, ACTIVE_SET_MIN_ROWS)
    seen, single = set(), False
    for _ in range(ACTIVE_SET_ITERATIONS):
        if np.count_nonzero(side) > most:
            return None
        x, lam, idx, sg = solve(side, accurate=False)
        vx = A @ x
        wrong = wrong_sign(sg, lam, x)
        over, under = vx - hi > slack, lo - vx > slack
        if not (np.any(wrong) or np.any(over) or np.any(under)):
            break
        if np.any(over[idx] | under[idx]):
            return None       # the rows held active are inconsistent: the QP's case
        if side.tobytes() in seen:
            single = True     # the full exchange cycles: one row per iteration from here
        seen.add(side.tobytes())
        side = side.copy()
        if single and np.any(wrong):
            side[idx[int(np.argmin(sg * lam))]] = 0        # the most wrong-signed row out
        elif single:
            excess = np.maximum(vx - hi, lo - vx) / np.maximum(slack, 1e-300)
            k = int(np.argmax(excess))                     # the most violated row in
            side[k] = 1 if vx[k] > hi[k] else -1
        else:
            side[idx[wrong]] = 0
            side = np.where(over, 1, np.where(under, -1, side))
        if not np.any(side):
            return None
    else:
        return None
    x, lam, idx, sg = solve(side, accurate=True)
    if np.any(wrong_sign(sg, lam, x)):
        return None
    if max(f.violation(x) for f in fams) > 1e-3 * PROJECTION_FEASIBILITY_RTOL:
        return None
    return x


def _polish(fams: list[_Family], u: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The exact projection on the active set of the solver's point, if it is optimal.

    An interior-point solution sits ~sqrt(tolerance) off a degenerate optimum. With the
    rows active at ``x`` (within :data:`POLISH_ACTIVE_RTOL` of their bound) held as
    equalities, ``min |y - u|`` has the closed form ``y = u - A^T lam``; ``y`` replaces ``x``
    when it is feasible and ``lam`` has the KKT signs (>= 0 on upper, <= 0 on lower bounds),
    which makes ``y`` the projection to rounding. A row near its bound whose multiplier has
    the wrong sign is not active at the optimum (degenerate: the solver's point lies within
    the tolerance of it): it is released, the most wrong first, up to
    :data:`POLISH_RELEASES` times, and ``y`` recomputed; the KKT conditions are checked on
    the rows kept and feasibility on all of them, so a ``y`` accepted is the projection.
    Otherwise ``x`` is kept.
    """
    act = _active_rows(fams, x)
    if act is None:
        return x
    A, b, sg = act
    for _ in range(POLISH_RELEASES + 1):
        y, lam = _min_norm_step(A, A @ u - b)
        y = u - y
        if np.linalg.norm(A @ y - b) > POLISH_ACTIVE_RTOL * max(np.linalg.norm(b), 1.0):
            return x  # the active rows are inconsistent as equalities: the solver's point
        wrong = sg * lam < -POLISH_LAMBDA_RTOL * max(np.max(np.abs(lam)), 1e-300)
        if not np.any(wrong):
            break
        keep = np.arange(b.size) != int(np.argmin(sg * lam))
        if not np.any(keep):
            return x
        A, b, sg = A[keep], b[keep], sg[keep]
    else:
        return x
    if max(f.violation(y) for f in fams) > 1e-3 * PROJECTION_FEASIBILITY_RTOL:
        return x  # rounding only is accepted: a real violation means a wrong active set
    return y


#: Rows with a wrong-signed multiplier that the polish releases before it gives up
#: (:func:`_polish`).
POLISH_RELEASES = 8

#: A multiplier below ``-POLISH_LAMBDA_RTOL max |lam|`` has the wrong sign (rounding
#: only above it): a row held at its bound with a multiplier of -4e-6 (relative) put the
#: polished point 1.3e-6 off the projection.
POLISH_LAMBDA_RTOL = 1e-9


def _min_norm_step(A: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(A^T lam, lam)`` with ``A A^T lam = r``: by a QR of ``A^T`` when it has full rank
    (the condition of ``A``, not its square: the bearing's slew polish has ~1000 active rows,
    ``cond(A A^T) ~ 3e5``, and the normal equations' rounding, 2e-10 relative, failed the
    feasibility check), else by least squares on the normal equations."""
    if A.shape[0] <= A.shape[1]:
        Q, R = sla.qr(A.T, mode="economic")
        d = np.abs(np.diag(R))
        if d.size and d.min() > 1e-10 * d.max():
            w = sla.solve_triangular(R, r, trans="T")
            return Q @ w, sla.solve_triangular(R, w)
    lam, *_ = np.linalg.lstsq(A @ A.T, r, rcond=None)
    return A.T @ lam, lam


def _active_rows(fams: list[_Family], x: np.ndarray):
    """``(A, b, sign)`` of the rows within :data:`POLISH_ACTIVE_RTOL` of a bound at ``x``."""
    n = x.size
    rows, rhs, sign = [], [], []
    for f in fams:
        v = f.value(x)
        A = f.dense(n)
        for bound, side in ((f.hi, 1.0), (f.lo, -1.0)):
            act = np.isfinite(bound) & (np.abs(bound - v) <= POLISH_ACTIVE_RTOL * f.scale)
            if np.any(act):
                rows.append(A[act])
                rhs.append(bound[act] - f.a0[act])
                sign.append(np.full(int(act.sum()), side))
    if not rows:
        return None
    return np.vstack(rows), np.concatenate(rhs), np.concatenate(sign)


def _polish_qp(fams: list[_Family], H: np.ndarray, g: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``min x^T H x / 2 - g^T x`` on the active set of ``x`` (KKT system), if optimal.

    As :func:`_polish` for a general convex quadratic: the equality-constrained optimum
    replaces the solver's point when it is feasible and its multipliers have the KKT signs
    (a row with a wrong-signed multiplier released first, up to :data:`POLISH_RELEASES`).
    """
    act = _active_rows(fams, x)
    if act is None:
        return x
    A, b, sg = act
    n = x.size
    # As _polish: a row near its bound whose multiplier has the wrong sign (beyond
    # POLISH_LAMBDA_RTOL) is released, the most wrong first. The test was at
    # POLISH_ACTIVE_RTOL: a multiplier of -2.6e-5 (relative) passed and held a row that is
    # not active at the optimum, 3.6e-5 off it (found by a CI run, seed 12960372).
    for _ in range(POLISH_RELEASES + 1):
        m = b.size
        K = np.block([[H, A.T], [A, np.zeros((m, m))]])
        rhs = np.concatenate([g, b])
        try:
            sol = np.linalg.solve(K, rhs)
        except np.linalg.LinAlgError:  # dependent active rows: keep the solver's point
            return x
        y, lam = sol[:n], sol[n:]
        if np.linalg.norm(K @ sol - rhs) > POLISH_ACTIVE_RTOL * max(
                np.linalg.norm(g) + np.linalg.norm(b), 1e-300):
            return x
        wrong = sg * lam < -POLISH_LAMBDA_RTOL * max(float(np.max(np.abs(lam), initial=0.0)),
                                                     1e-300)
        if not np.any(wrong):
            break
        keep = np.arange(m) != int(np.argmin(sg * lam))
        A, b, sg = A[keep], b[keep], sg[keep]
    else:
        return x
    if max(f.violation(y) for f in fams) > 1e-3 * PROJECTION_FEASIBILITY_RTOL:
        return x
    return y


def _diagnose_infeasible(fams: list[_Family], u: np.ndarray, s: float):
    """Raise ParameterError naming the limit that makes the set empty."""
    names = [f.name for f in fams]
    outs = [f for f in fams if f.name.startswith("output")]
    for out in outs:
        z = cp.Variable(u.size)
        alone = cp.Problem(cp.Minimize(0), _rows(out, z, u, s))
        try:
            alone.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:  # pragma: no cover - the joint problem already solved
            pass
        if alone.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            what = ("no input keeps |output_offset + output_map @ u| <= output_max at every "
                    "sample (the output limit alone is infeasible)" if out.name == "output"
                    else f"the {out.name} limit alone is infeasible")
            raise ParameterError(f"infeasible limits: {what}")
    if outs:
        others = [n for n in names if not n.startswith("output")]
        what = ("the output limit (|output_offset + output_map @ u| <= output_max)"
                if [f.name for f in outs] == ["output"] else
                f"the output limits ({', '.join(f.name for f in outs)})")
        raise ParameterError(f"infeasible limits: {what} cannot be met together"
                             + (f" with the {' and '.join(others)} limit(s)" if others
                                else ""))
    raise ParameterError(f"infeasible limits ({', '.join(names)})")  # pragma: no cover


def project_input(u, *, lower=None, upper=None, rate_max=None, previous=None,
                  output_map=None, output_offset=None, output_max=None, outputs=None,
                  tol: float = PROJECTION_FEASIBILITY_RTOL) -> ConstrainedUpdate:
    """Project a proposed input onto its actuator limits (the nearest feasible input).

    Solves ``min |x - u|_2`` subject to ``lower <= x <= upper``,
    ``|x(t) - x(t-1)| <= rate_max(t)`` and
    ``|output_offset + output_map @ x| <= output_max`` (elementwise).

    Parameters
    ----------
    u : array_like
        The proposed input (length n), e.g. an unconstrained ``u_{k+1}``.
    lower, upper : float or array_like, optional
        Box limits (scalars or length n; ``-inf``/``inf`` for none at a sample).
    rate_max : float or array_like, optional
        Limit of ``|x(t) - x(t-1)|`` (>= 0; scalar or length n, entry ``t`` for the step
        into sample ``t``; entry 0 is used only with ``previous``).
    previous : float, optional
        ``x(-1)``, the last input before the trial; ``None``: the first sample is free.
    output_map : ndarray or lifted operator, optional
        An ``m x n`` map whose output is limited (e.g. the setpoint-to-voltage map).
    output_offset : array_like, optional
        Length-m offset of that output (the part not caused by ``x``); default zeros.
    output_max : float or array_like, optional
        Limit of ``|output_offset + output_map @ x|`` (>= 0; scalar or length m).
    outputs : sequence of dict, optional
        Further output limits, each a dict with ``"map"`` (as ``output_map``) and any of
        ``"max"``, ``"offset"`` (as ``output_max``, ``output_offset``), ``"rate_max"``
        (limit of ``|y(t) - y(t-1)|`` of ``y = offset + map @ x``, scalar or length m)
        and ``"previous"`` (``y(-1)``; ``None``: the first step is free). Maps with one
        realization (lifted causal Toeplitz operators with the same ``A``, ``B``) share
        one state recursion in the QP.
    tol : float
        Largest relative violation (see :class:`ConstrainedUpdate`) accepted after solving.

    Returns
    -------
    ConstrainedUpdate
        Unpacks as ``x, active``.

    Raises
    ------
    ParameterError
        Infeasible limits, naming the limit (and sample, where an exact argument finds
        one: ``lower > upper``, the rate limit unable to reach the box, an output row the
        input cannot change).
    NumericalError
        The solver's point violates a limit by more than ``tol``.
    SolverFailedError
        The QP returned no solution.

    Examples
    --------
    Box limits alone are clipping; an inactive limit returns the input itself:

    >>> import numpy as np
    >>> from liftedilc.laws import project_input
    >>> project_input([0.5, 2.0, -3.0], lower=-1, upper=1).u
    array([ 0.5,  1. , -1. ])
    >>> r = project_input([0.5, 0.6], upper=1, rate_max=0.5); r.status, r.active
    ('inactive', False)
    >>> x, active = project_input([0.0, 1.0, 0.0], rate_max=0.5)
    >>> bool(active and np.all(np.abs(np.diff(x)) <= 0.5 + 1e-9))
    True

    An output and its rate (from rest), here of a running sum:

    >>> r = project_input([1.0, 1.0, 1.0], outputs=[{"map": np.tril(np.ones((3, 3))),
    ...                   "max": 2.5, "rate_max": 0.9, "previous": 0.0}])
    >>> np.round(r.u, 6)
    array([0.833333, 0.833333, 0.833333])
    """
    u = as_vector(u, "u")
    tol = as_positive(tol, "tol")
    fams, s = _families(u, lower, upper, rate_max, previous, output_map, output_offset,
                        output_max, outputs)
    _check_reachable(fams, u.size)
    before = max((f.violation(u) for f in fams), default=0.0)
    if before == 0.0:
        return ConstrainedUpdate(u=u.copy(), active=False, status="inactive", distance=0.0,
                                 max_violation_before=0.0, max_violation_after=0.0)
    if len(fams) == 1 and fams[0].name == "box":
        x, status = np.clip(u, fams[0].lo, fams[0].hi), "clipped"
    else:
        x, status = _active_set(fams, u), "active-set"
        if x is None:
            x, status = _qp(fams, u, s)
            x = _polish(fams, u, x)
        box = [f for f in fams if f.name == "box"]
        if box:  # removes the solver's last ~1e-10 outside the box; never moves x further
            x = np.clip(x, box[0].lo, box[0].hi)
    after = max(f.violation(x) for f in fams)
    if after > tol:
        worst = max(fams, key=lambda f: f.violation(x))
        raise NumericalError(
            f"the projected input violates the {worst.name} limit by {after:.3g} (relative; "
            f"tolerance {tol:g}) after solving (status {status!r})")
    return ConstrainedUpdate(u=x, active=True, status=status,
                             distance=float(np.linalg.norm(x - u)),
                             max_violation_before=before, max_violation_after=after)


@dataclass(frozen=True)
class FixedPointCheck:
    """The unconstrained fixed point ``u_inf`` against the limits.

    ``feasible`` (``violation <= tol``) decides whether the constrained iteration converges
    to ``u_inf`` itself; ``contraction`` is ``|T_u|_2`` (the rate of both iterations when
    < 1, by nonexpansiveness of the projection).

    Returned by :meth:`ConstrainedLaw.fixed_point_check`.

    Parameters
    ----------
    u_inf : ndarray
        The unconstrained fixed point.
    feasible : bool
        Whether ``u_inf`` satisfies the limits (relative violation at most ``tol``).
    violation : float
        Its largest relative limit violation (as in :class:`ConstrainedUpdate`).
    contraction : float
        ``|T_u|_2`` of the unconstrained law (dense spectral norm).

    Examples
    --------
    The P-type law's fixed point is plant inversion, ``u_inf = G^-1 r``; its first sample
    (10.5) is above a limit of 0.5:

    >>> import control as ct, numpy as np
    >>> from liftedilc import lift, p_type
    >>> from liftedilc.laws import ArimotoLaw, ConstrainedLaw
    >>> G = lift(ct.tf([1], [1, 1]), 10, dt=0.1)
    >>> law = ConstrainedLaw(ArimotoLaw(p_type(2.0, 10)), upper=0.5)
    >>> fp = law.fixed_point_check(G, np.ones(10))
    >>> fp.feasible, round(float(fp.u_inf[0]), 4), round(fp.contraction, 4)
    (False, 10.5083, 0.9098)
    """

    u_inf: np.ndarray
    feasible: bool
    violation: float
    contraction: float


@dataclass(frozen=True, init=False, eq=False)
class ConstrainedLaw:
    """A learning law whose every update is projected onto actuator limits.

    ``update(u, e) = project_input(law.update(u, e), **limits).u``.

    Parameters
    ----------
    law : LearningLaw
        The unconstrained law (its ``realtime`` part, if any, runs unlimited in the loop:
        the limits act on the offline feedforward, or on whatever ``output_map`` maps it
        to).
    **limits
        The keywords of :func:`project_input` (``lower``, ``upper``, ``rate_max``,
        ``previous``, ``output_map``, ``output_offset``, ``output_max``, ``outputs``).

    Raises
    ------
    ParameterError
        If a keyword is not a limit of :func:`project_input`.

    Notes
    -----
    What stays proven (``docs/theory/constrained-ilc.md``): the projection ``P`` is
    nonexpansive, so with ``u_{k+1} = P(T_u u_k + c)`` and ``|T_u|_2 <= gamma < 1``,
    ``|u_{k+1} - u*| <= gamma |u_k - u*|`` for the unique fixed point ``u*`` of
    ``P(T_u . + c)``; ``u* = u_inf`` (the unconstrained one) exactly when ``u_inf`` is
    feasible (:meth:`fixed_point_check`). The error-space certificates of ``law`` do not
    carry over (the law is not linear): :meth:`trial_maps` refuses, and
    :meth:`unconstrained_maps` gives the maps of ``law`` for the input-space argument.

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc import lift, p_type
    >>> from liftedilc.laws import ArimotoLaw, ConstrainedLaw
    >>> G = lift(ct.tf([1], [1, 1]), 10, dt=0.1)
    >>> law = ConstrainedLaw(ArimotoLaw(p_type(2.0, 10)), upper=0.5)
    >>> step = law.project(np.zeros(10), np.ones(10))      # the proposal is 2 everywhere
    >>> step.status, step.u.tolist() == [0.5] * 10
    ('clipped', True)
    >>> law.trial_maps(G)
    Traceback (most recent call last):
    ...
    liftedilc.errors.SystemTypeError: a constrained law has no trial matrices ...
    """

    law: object
    limits: dict = field(default_factory=dict)

    def __init__(self, law, **limits):
        unknown = sorted(set(limits) - set(_LIMIT_KEYS))
        if unknown:
            raise ParameterError(f"unknown limit(s) {unknown}; valid: {list(_LIMIT_KEYS)}")
        object.__setattr__(self, "law", law)
        object.__setattr__(self, "limits", dict(limits))

    @property
    def N(self) -> int:
        return self.law.N

    @property
    def name(self) -> str:
        return f"constrained {self.law.name}"

    @property
    def realtime(self):
        return realtime_filter(self.law)

    @property
    def input_length(self) -> int:
        return input_length(self.law)

    def project(self, u, e) -> ConstrainedUpdate:
        """The projection of ``law.update(u, e)`` with its record (active, distance, ...)."""
        return project_input(self.law.update(u, e), **self.limits)

    def update(self, u, e) -> np.ndarray:
        return self.project(u, e).u

    def trial_maps(self, G) -> LawMaps:
        raise SystemTypeError(
            "a constrained law has no trial matrices (the projection onto the limits is not "
            "linear); use unconstrained_maps(G) for the input-space contraction argument "
            "(docs/theory/constrained-ilc.md) and simulate trial by trial")

    def unconstrained_maps(self, G) -> LawMaps:
        """``law.trial_maps(G)``: ``|T_u|_2 < 1`` there bounds the constrained rate too."""
        return self.law.trial_maps(G)

    def fixed_point_check(self, G, r, *, tol: float = PROJECTION_FEASIBILITY_RTOL
                          ) -> FixedPointCheck:
        """The unconstrained fixed point ``u_inf`` on the lifted plant ``G``, and the limits.

        With ``e = r - G u`` (``r``: the reference minus any trial-invariant disturbance's
        output) the law is ``u -> T_u u + c`` with ``c = law.update(0, r)``, so
        ``u_inf = (I - T_u)^-1 c``. Dense: for the trial lengths a projection QP takes.
        """
        if realtime_filter(self.law) is not None:
            raise SystemTypeError("fixed_point_check needs an offline law (e = r - G u); "
                                  f"{self.law.name} has a real-time part")
        Tu = self.unconstrained_maps(G).input
        if Tu is None:
            raise SystemTypeError(f"{self.law.name} has no input-space trial map")
        Tu = as_operator(Tu).to_dense()
        n = Tu.shape[0]
        c = np.asarray(self.law.update(np.zeros(n), as_vector(r, "r")), dtype=float)
        A = np.eye(n) - Tu
        cond = np.linalg.cond(A)
        if cond > 1e12:
            raise NumericalError(f"I - T_u is singular to working precision (cond {cond:.3g}): "
                                 "the law has no unique fixed point")
        u_inf = np.linalg.solve(A, c)
        fams, _ = _families(u_inf, *(self.limits.get(k) for k in _LIMIT_KEYS))
        viol = max((f.violation(u_inf) for f in fams), default=0.0)
        return FixedPointCheck(u_inf=u_inf, feasible=viol <= tol, violation=viol,
                               contraction=float(np.linalg.norm(Tu, 2)))

    def record(self) -> dict:
        lim = {k: (v if v is None or np.isscalar(v) else "array") for k, v in
               self.limits.items()}
        return {"family": "constrained", "name": self.name, "law": self.law.record(),
                "limits": lim}


__all__ = ["PROJECTION_SOLVER_TOL", "PROJECTION_FEASIBILITY_RTOL", "ConstrainedUpdate",
           "FixedPointCheck", "ConstrainedLaw", "project_input"]
