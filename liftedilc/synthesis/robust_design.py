r"""Joint Q/L synthesis: a learning filter an engineer can run, robust over an uncertainty model.

The law is ``u_{k+1} = Q (u_k + L e_k)`` with a zero-phase Butterworth Q-filter
``Q = |F|^2`` (forward-backward filtering; ``F`` of order ``q_order`` and cutoff ``f_c``) and
an FIR learning filter ``L`` with ``lead`` non-causal taps. For each candidate bandwidth
``f_c`` the taps of ``L`` solve one SOCP (cvxpy + Clarabel):

.. math::

    \min_{l,\,t}\ t \quad\text{s.t.}\quad
    |Q(1 - \hat G L)| \le t \ \text{on the task band (nominal)},\qquad
    |Q| \bigl(|1 - G_m L| + |G_m L|\,|W|\bigr) \le \rho_d \ \ \forall m,\ \omega,

with ``G_m`` every exactly checked member of the uncertainty model (delays, parametric
members), ``W`` its multiplicative weight, ``rho_d < 1`` the design margin, and optionally
``|L| <= max_gain`` (no plant inversion where ``|G|`` is tiny). The constraints are second
order cones on the stacked real and imaginary parts; the frequency grid is refined
automatically: it starts denser near the lightly damped poles and zeros of the members
(``zeta`` down to 1e-3: points at ``omega_n (1 +- k zeta)``) and, after each solve, the
design is checked by the **rigorous** bound of :func:`liftedilc.robust.robust_condition`;
every local maximum of the violation found on a dense evaluation is added and the SOCP is
solved again. A design that fails its own rigorous check after ``max_refinements`` rounds
is never returned: :class:`~liftedilc.errors.DesignCheckError` names the frequency and
value.

The outer loop over ``f_c`` is the convergence/performance trade-off: a wider Q learns more
of the reference (smaller converged error ``|1 - Q| / |1 - Q (1 - G L)|`` in the band), a
narrower one is more robust and passes less noise. By default every candidate is tried
and the smallest converged-error figure among those that pass is taken; with
``exhaustive=False`` they are tried from the widest down and the first that passes is
taken (the figure falls with the bandwidth, so it is usually the same choice, found with
one SOCP series instead of all). Each tried candidate is reported (:class:`TradeOffPoint`)
with why it was (not) chosen.

The finite window
-----------------
The frequency condition bounds the *symbol* ``Q (1 - G L)``; the law's exact trial map on a
window of ``N`` samples, ``T_u = Q_N (I - L G_e)`` (:class:`~liftedilc.laws.q_filtered.
QFilteredLaw`), is not a Toeplitz section: over the last ``lead`` input samples the lead
taps of ``L`` would need errors after the end of the trial, and those rows learn with a
truncated filter. (Measured on the bearing with 40 lead taps and a 1.4 kHz Q: the symbol
bound is 0.981 but ``||T_u||_2 = 1.039`` at N = 1000; the top right singular vector has 94 %
of its energy in the last 100 samples, near 290 Hz; the same rows and columns removed, or
the same map cut from a 2200-sample window, give 0.86.) So with ``window_N`` a candidate is
accepted only when :func:`liftedilc.certify` proves ``||T_u||_2 < 1`` at that ``N`` for the
nominal plant and for the ``window_members`` members with the largest robust bound, each
with every delay of the model (dense lifted maps, :func:`window_map`); otherwise the next
candidate is tried. These certificates are the finite-window claim for those members only;
the frequency condition is the robust claim.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import control as ct
import cvxpy as cp
import numpy as np
import scipy.signal as sig

from liftedilc._validate import as_int, as_positive
from liftedilc.certification import certify
from liftedilc.errors import DesignCheckError, ParameterError, SolverFailedError
from liftedilc.laws.q_filtered import QFilteredLaw
from liftedilc.lifting import lift
from liftedilc.operators.frequency import realization_frequency_response
from liftedilc.operators.statespace import invariant_zeros, realization
from liftedilc.robust import (
    Factor,
    RobustCheck,
    _members,
    compute_margins,
    factor,
    multiply,
    robust_condition,
)

from .results import SolverStats
from .solve import _solve, _solver_options, _StatsAccumulator

#: Default design margin ``rho_d`` on the robust condition (the rigorous check must give
#: an upper bound below 1; the margin leaves room for the grid).
DESIGN_MARGIN = 0.97

#: Rounds of grid refinement at off-grid violations before giving up.
MAX_REFINEMENTS = 8

#: Points of the dense evaluation that looks for off-grid violations.
DENSE_CHECK_POINTS = 2**14

#: Members added to the SOCP per exchange round (the worst violators first).
MEMBERS_PER_ROUND = 3

#: Damping ratio down to which lightly damped poles and zeros get extra grid points.
LIGHT_DAMPING_MIN = 1e-3

#: Members (besides the nominal plant) whose finite-window map is certified per candidate.
WINDOW_MEMBERS = 2


def zero_phase_butterworth(order: int, cutoff_hz: float, dt: float
                           ) -> tuple[ct.TransferFunction, Factor]:
    """The forward filter ``F`` (Butterworth) and the zero-phase ``Q = |F|^2`` as a Factor."""
    order = as_int(order, "q_order", minimum=1)
    dt = as_positive(dt, "dt")
    fc = as_positive(cutoff_hz, "cutoff_hz")
    if fc >= 0.5 / dt:
        raise ParameterError(f"cutoff_hz must be below the Nyquist frequency {0.5 / dt:g} Hz, "
                             f"got {fc:g}")
    b, a = sig.butter(order, fc, fs=1.0 / dt)
    F = ct.tf(b, a, dt)
    f = factor(F)
    rev = Factor(f.c[::-1].copy(), f.c.size - 1, f.tail)
    return F, multiply(f, rev)


@dataclass(frozen=True)
class TradeOffPoint:
    """One candidate bandwidth: what it achieves and why it was (not) chosen."""

    cutoff_hz: float
    feasible: bool
    robust_upper: float
    band_rate: float
    converged_error: float
    figures: dict = field(default_factory=dict)
    reason: str = ""


@dataclass(frozen=True)
class RobustDesign:
    """A Q-filtered learning filter, proven robust monotonic for its uncertainty model.

    ``taps``/``lead``: ``L``; ``q``: the Q-filter (``order``, ``cutoff_hz``, zero-phase);
    ``check``: the rigorous robust check (:class:`~liftedilc.robust.RobustCheck`, with
    margins); ``tradeoff``: every candidate bandwidth tried; ``stats``: the solver's
    record; ``window``: the finite-window certificates (module docs). Unpacks as
    ``(taps, lead, Q filter F)``.
    """

    taps: np.ndarray
    lead: int
    dt: float
    q_order: int
    q_cutoff_hz: float
    Q_forward: ct.TransferFunction
    check: RobustCheck
    tradeoff: tuple
    stats: SolverStats
    figures: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    #: ``((label, Certificate), ...)``: the finite-window certificates of ``T_u`` at
    #: ``window_N`` (nominal first), empty when no window was checked.
    window: tuple = ()
    window_N: int | None = None

    def __iter__(self):
        return iter((self.taps, self.lead, self.Q_forward))

    def law(self, N: int, *, label: str = "") -> QFilteredLaw:
        """The implementable law on a trial of ``N`` samples (``N + lead`` input samples)."""
        return QFilteredLaw(self.taps, self.lead, N, Q=self.Q_forward, zero_phase=True,
                            label=label or f"robust Q-filtered L (f_c = {self.q_cutoff_hz:g} Hz)")

    def to_dict(self) -> dict:
        num, den = (np.ravel(v).tolist() for v in ct.tfdata(self.Q_forward)[:2])
        return {"kind": "robust_q_filtered", "taps": self.taps.tolist(), "lead": self.lead,
                "dt": self.dt, "Q": {"order": self.q_order, "cutoff_hz": self.q_cutoff_hz,
                                     "zero_phase": True, "num": num, "den": den,
                                     "dt": self.dt},
                "robust": self.check.to_dict(), "figures": self.figures,
                "tradeoff": [p.__dict__ for p in self.tradeoff],
                "solver": {"status": self.stats.status, "solver": self.stats.solver,
                           "rounds": self.stats.rounds, "wall_time": self.stats.wall_time},
                "window": {"N": self.window_N, "certificates": [
                    {"member": lab, "verdict": c.verdict, "upper": float(c.upper),
                     "lower": float(c.lower)} for lab, c in self.window]},
                "timings": self.timings}

    def plot(self, ax=None):
        """The trade-off: converged error and convergence rate in the band vs bandwidth."""
        from liftedilc.reporting.plots import _axes  # reporting sits above synthesis

        fig, ax = _axes(ax)
        pts = [p for p in self.tradeoff if np.isfinite(p.converged_error)]
        fc = [p.cutoff_hz for p in pts]
        ax.loglog(fc, [p.converged_error for p in pts], "o-", label="converged error (band)")
        ax.loglog(fc, [p.band_rate for p in pts], "s--", label="convergence rate (band)")
        for p in pts:
            if not p.feasible:
                ax.plot(p.cutoff_hz, p.converged_error, "x", color="red", ms=10)
        ax.axvline(self.q_cutoff_hz, color="k", lw=0.8, label="chosen")
        ax.set_xlabel("Q-filter cutoff [Hz]")
        ax.set_ylabel("per-frequency factor (1 = nothing learned) [-]")
        ax.set_title("learning bandwidth vs converged error (x: not robust or rejected)")
        ax.legend(fontsize=8)
        return fig


# -----------------------------------------------------------------------------------------
# grids
# -----------------------------------------------------------------------------------------
def _resonance_points(reals, dt: float) -> np.ndarray:
    """Extra frequencies at lightly damped poles and zeros: ``w_n (1 +- k zeta)``."""
    pts = []
    for real in reals:
        roots = np.concatenate([real.poles(), _zeros(real)])
        for z in roots:
            if abs(z) < 1e-12 or abs(abs(z) - 1) > 0.5:
                continue
            s = np.log(z) / dt                       # continuous equivalent
            wn = abs(s)
            if wn == 0 or s.imag <= 0:
                continue
            zeta = max(-s.real / wn, LIGHT_DAMPING_MIN)
            if zeta >= 0.2:
                continue
            w = wn * dt * (1 + zeta * np.array([-3, -1.5, -0.5, 0, 0.5, 1.5, 3]))
            pts.append(w[(w > 0) & (w < np.pi)])
    return np.concatenate(pts) if pts else np.zeros(0)


def _zeros(real) -> np.ndarray:
    try:
        return np.asarray(invariant_zeros(real), dtype=complex)
    except (ValueError, np.linalg.LinAlgError):  # zeros are only a grid hint
        return np.zeros(0, dtype=complex)


def _q_abs(F: ct.TransferFunction, omega: np.ndarray) -> np.ndarray:
    """``|Q(e^{jw})| = |F(e^{jw})|^2`` of the zero-phase filter, exactly (not truncated)."""
    num, den = (np.ravel(v) for v in ct.tfdata(F)[:2])
    _, h = sig.freqz(num, den, worN=np.asarray(omega, dtype=float))
    return np.abs(h) ** 2


def _initial_grid(grid: int, reals, dt: float, band: tuple[float, float]) -> np.ndarray:
    w = np.linspace(0.0, np.pi, as_int(grid, "grid", minimum=16))
    # Logarithmic points resolve the low band where the bearing's loop lives.
    wlog = np.geomspace(max(band[0] * 2 * np.pi * dt, 1e-6), np.pi, grid // 2)
    return np.unique(np.concatenate([w, wlog, _resonance_points(reals, dt)]))


# -----------------------------------------------------------------------------------------
# one SOCP for a fixed Q
# -----------------------------------------------------------------------------------------
def _responses(members, omega: np.ndarray):
    """``g_m(w) e^{-jwd}`` for every exactly checked member, stacked (members x points).

    A plant's response is computed once for all its delays (members share realizations).
    """
    cache, out = {}, []
    for real, d in members:
        if id(real) not in cache:
            cache[id(real)] = realization_frequency_response(real, omega)
        out.append(cache[id(real)] * np.exp(-1j * omega * d))
    return np.array(out)


def _weight_on(weight, omega: np.ndarray) -> np.ndarray:
    if weight is None:
        return np.zeros(omega.size)
    if weight.is_table:
        return weight.envelope(omega, omega)
    s = weight.weight
    return np.abs(realization_frequency_response(realization(s.A, s.B, s.C, s.D), omega))


def _solve_taps(q_abs, Gm, Wabs, omega, band_mask, n_taps, lead, margin, max_gain,
                options, stats, Rabs=None) -> np.ndarray:
    E = np.exp(-1j * np.outer(omega, np.arange(n_taps) - lead))     # L(w) = E l
    l = cp.Variable(n_taps)
    t = cp.Variable()
    cons = []
    Wabs = np.broadcast_to(Wabs, (len(Gm), omega.size))
    Rabs = np.broadcast_to(0.0 if Rabs is None else Rabs, (len(Gm), omega.size))
    # |Q| (|1 - G_m L| + |W| |G_m L| + r |L|) <= margin. |G_m L| = |g_m| |L| at each point,
    # so both disk terms are (|W| |g_m| + r) |L|: one cone |L(w)| <= s(w) per frequency,
    # shared by every member, and per member and point one cone |Q| |1 - G_m L| <= margin -
    # |Q| c_m s (an affine radius, no slack; scaled by |Q| <= 1, which keeps Clarabel's
    # status "optimal" where margin / |Q| would not). The same feasible set of taps as a
    # cone per term and member with slacks (tests/test_robust_design.py), a third of the
    # cones and a thirtieth of the variables: on the bearing's last SOCP (26 members, 1176
    # frequencies) 8.6 s of Clarabel instead of 27.5 s, the same optimum to 1e-11 and taps
    # to 5e-7 (measured).
    disks, need = [], np.zeros(omega.size, dtype=bool)
    for g, Wm, Rm in zip(Gm, Wabs, Rabs, strict=True):
        keep = q_abs > 1e-12 * q_abs.max()
        if max_gain is not None:
            # Where |Q| (1 + |G_m| max_gain (1 + |W|)) <= margin the robust constraint is
            # implied by |L| <= max_gain (imposed at every grid point below): drop it.
            keep &= q_abs * (1 + np.abs(g) * max_gain * (1 + Wm) + Rm * max_gain) > margin
        if not keep.any():
            continue
        A = (g[:, None] * E)[keep]                                # G_m L = A l
        qa = q_abs[keep]
        coef = Wm[keep] * np.abs(g[keep]) + Rm[keep]
        if not np.any(coef):
            # No disk: |1 - A l| <= margin / |Q|, one cone per point and no slacks.
            cons.append(cp.SOC(margin / qa, cp.vstack([1 - A.real @ l, -A.imag @ l]),
                               axis=0))
            continue
        disks.append((np.flatnonzero(keep), qa, coef, A))
        need |= keep
    if disks:
        pos = np.cumsum(need) - 1                  # grid index -> entry of s
        En = E[need]
        s_l = cp.Variable(En.shape[0])
        cons.append(cp.SOC(s_l, cp.vstack([En.real @ l, En.imag @ l]), axis=0))
        for idx, qa, coef, A in disks:
            cons.append(cp.SOC(margin - cp.multiply(qa * coef, s_l[pos[idx]]),
                               cp.vstack([cp.multiply(qa, 1 - A.real @ l),
                                          cp.multiply(qa, -A.imag @ l)]), axis=0))
    g0 = Gm[0]
    Ab = (g0[:, None] * E)[band_mask]
    qb = q_abs[band_mask]
    cons.append(cp.SOC(t * np.ones(Ab.shape[0]),
                       cp.vstack([cp.multiply(qb, 1 - Ab.real @ l),
                                  cp.multiply(qb, -Ab.imag @ l)]), axis=0))
    if max_gain is not None:
        cons.append(cp.SOC(max_gain * np.ones(omega.size),
                           cp.vstack([E.real @ l, E.imag @ l]), axis=0))
    prob = cp.Problem(cp.Minimize(t), cons)
    _solve(prob, stats, options)
    return np.asarray(l.value, dtype=float)


def _dense_screen(F, dense, Wabs, taps, lead, level: float, Rabs=None):
    """Per member, the largest ``f_m`` on a dense uniform grid, and where it exceeds ``level``.

    ``dense = (w, responses)`` with the members' responses on the grid (computed once per
    synthesis). Returns ``(peaks, frequencies)``: the grid maximum of ``f_m`` for every
    member, and the frequencies of all local maxima above ``level`` (any member). A cheap
    screen only; the proof is :func:`~liftedilc.robust.robust_condition`.
    """
    w, resp = dense
    q = _q_abs(F, w)
    Lw = np.exp(-1j * np.outer(w, np.arange(taps.size) - lead)) @ taps
    peaks, found = [], []
    Rabs = np.broadcast_to(0.0 if Rabs is None else Rabs, resp.shape)
    for g, Wm, Rm in zip(resp, np.broadcast_to(Wabs, resp.shape), Rabs, strict=True):
        f = q * (np.abs(1 - g * Lw) + Wm * np.abs(g * Lw) + Rm * np.abs(Lw))
        loc = np.flatnonzero((f[1:-1] >= f[:-2]) & (f[1:-1] >= f[2:])) + 1
        loc = np.concatenate([loc, [0, w.size - 1]])
        peaks.append(float(f.max()))
        found.append(w[loc[f[loc] > level]])
    return np.array(peaks), (np.unique(np.concatenate(found)) if found else np.zeros(0))


# -----------------------------------------------------------------------------------------
# public API
# -----------------------------------------------------------------------------------------
def synthesize_robust_filter(plant, *, dt: float, causal_taps: int, lead: int,
                             q_cutoffs_hz: Sequence[float], band_hz: tuple[float, float],
                             uncertainty=(), q_order: int = 2,
                             design_margin: float = DESIGN_MARGIN,
                             max_gain: float | None = None, grid: int = 512,
                             max_refinements: int = MAX_REFINEMENTS,
                             accept: Callable | None = None,
                             window_N: int | None = None,
                             window_members: int = WINDOW_MEMBERS,
                             exhaustive: bool = True,
                             solver_options: dict | None = None,
                             members_per_round: int = MEMBERS_PER_ROUND,
                             progress: Callable[[str], None] | None = None) -> RobustDesign:
    """Choose Q (bandwidth) and L together, robust monotonic over ``uncertainty``.

    Parameters
    ----------
    plant : control system
        Nominal plant, discrete or continuous (ZOH at ``dt``), stable (a stabilized loop).
    dt : float
        Sample time (s).
    causal_taps, lead : int
        Taps of ``L`` (``lead`` non-causal ones, pre-actuated window).
    q_cutoffs_hz : sequence of float
        Candidate Q-filter cutoffs (Hz).
    band_hz : (float, float)
        Task band (Hz) where the reference has its energy: the objective.
    uncertainty : sequence
        Models from :mod:`liftedilc.uncertainty` (an FRF model is checked, not designed on).
    q_order : int
        Butterworth order of the forward filter ``F`` (``Q = |F|^2``).
    design_margin : float
        ``rho_d``: the robust condition is imposed as ``<= rho_d`` on the grid.
    max_gain : float, optional
        Bound on ``|L(e^{jw})|`` on the grid.
    accept : callable, optional
        ``accept(design) -> (ok, figures, reason)``: the caller's practical checks (noise,
        limits) on a candidate; rejected ones stay in the trade-off with the reason.
    window_N : int, optional
        Trial length at which the law's finite-window map ``T_u`` must be certified
        monotonic (nominal plant and ``window_members`` sampled members, every delay; module
        docs); ``None``: not checked.
    window_members : int
        Members (largest robust bound first) checked at ``window_N`` besides the nominal.
    exhaustive : bool
        Try every candidate (in the given order) and take the smallest converged-error
        figure; ``False``: try them from the widest down and stop at the first accepted.
    members_per_round : int
        Violating members added to the SOCP per exchange round (more for a covered box).
    progress : callable, optional
        ``progress(message)`` before each step of a candidate (SOCP round, rigorous check,
        finite-window certificates), naming the candidate.

    Raises
    ------
    DesignCheckError
        No candidate passes (each candidate's reason listed), or a design keeps failing its
        own rigorous check after ``max_refinements`` (frequency, value).
    """
    t0 = time.perf_counter()
    dt = as_positive(dt, "dt")
    n_taps = as_int(causal_taps, "causal_taps", minimum=1) + as_int(lead, "lead", minimum=0)
    if not (0 < design_margin < 1):
        raise ParameterError(f"design_margin must lie in (0, 1), got {design_margin!r}")
    band = (as_positive(band_hz[0], "band_hz[0]"), as_positive(band_hz[1], "band_hz[1]"))
    if not list(q_cutoffs_hz):
        raise ParameterError("q_cutoffs_hz must list at least one candidate cutoff")
    if window_N is not None:
        window_N = as_int(window_N, "window_N", minimum=1)
    window_members = as_int(window_members, "window_members", minimum=0)
    uncertainty = tuple(uncertainty) if isinstance(uncertainty, (list, tuple)) \
        else (uncertainty,)
    ms = _members(plant, uncertainty, dt)
    plants, delays = ms.plants, ms.delays
    members = [(real, d) for _, real in plants for d in delays]
    # The disk around each member (its own for sensor-gain cells, else the model's), and
    # an additive disk (covered parameter cells).
    weight = ([w for w in ms.weights for _ in delays], [r for r in ms.radii for _ in delays])
    options = _solver_options(solver_options)
    stats = _StatsAccumulator()
    points, best = [], None
    w_dense = np.linspace(0.0, np.pi, DENSE_CHECK_POINTS)
    if progress is not None:
        progress(f"dense screen: responses of {len(members)} members on "
                 f"{DENSE_CHECK_POINTS} frequencies")
    dense = (w_dense, _responses(members, w_dense))
    timings = {"socp_and_checks": 0.0, "window": 0.0}
    window = (window_N, window_members, plants, delays, as_int(
        members_per_round, "members_per_round", minimum=1))
    # Widest first: the converged-error figure falls with the bandwidth (exhaustive=True
    # tries all, in the given order, and keeps the smallest figure).
    order = [float(f) for f in q_cutoffs_hz]
    for fc in (order if exhaustive else sorted(order, reverse=True)):
        design, point = _candidate(plant, fc, members, plants, weight, uncertainty,
                                   dt, n_taps, lead, q_order, design_margin, max_gain, grid,
                                   band, max_refinements, options, stats, accept, dense,
                                   window, timings, progress or (lambda message: None))
        points.append(point)
        if design is not None and (best is None or point.converged_error
                                   < best[1].converged_error):
            best = (design, point)
        if best is not None and not exhaustive:
            break
    if best is None:
        raise DesignCheckError("no candidate bandwidth passes: " + "; ".join(
            f"{p.cutoff_hz:g} Hz: {p.reason}" for p in points))
    return _finish(best, members, lead, dt, q_order, points, stats, timings, window_N, t0)


def _finish(best, members, lead, dt, q_order, points, stats, timings, window_N, t0):
    """The accepted candidate with its margins, as a :class:`RobustDesign`."""
    design, point = best
    t_check = time.perf_counter()
    # The accepted candidate's rigorous check (every member, decide=True: the claim bound
    # < 1 is proven without refining each member's grid to the last digit) is the
    # returned one; only the margins are added. robust_condition(..., decide=False)
    # tightens the bound.
    check = design["check"]
    object.__setattr__(check, "margins", compute_margins(
        members[0][0], design["q_factor"], (design["taps"], lead)))
    timings.update({"robust_check": time.perf_counter() - t_check,
                    "total": time.perf_counter() - t0})
    return RobustDesign(design["taps"], int(lead), dt, int(q_order), point.cutoff_hz,
                        design["F"], check, tuple(points), stats.finish(timings["total"]),
                        dict(point.figures), timings, tuple(design.get("window", ())),
                        window_N)


def window_map(taps, lead: int, F, g: np.ndarray, N: int, delay: int = 0) -> np.ndarray:
    """Dense ``T_u = Q_N (I - L G_e)`` of :class:`~liftedilc.laws.q_filtered.QFilteredLaw`.

    ``g``: the plant's lifted impulse response (``g_k = h_{r+k}``, at least ``N + lead``
    samples), ``delay``: samples of input delay; ``F``: the forward filter of the zero-phase
    ``Q = F^T F`` (lifted over ``N + lead`` samples exactly as the law lifts it). Built from
    the Toeplitz factors with two dense products (the law's operator form applied to the
    identity is the same matrix, column by column).
    """
    import scipy.linalg as sla

    taps = np.asarray(taps, dtype=float)
    nu = N + int(lead)
    gd = np.concatenate([np.zeros(delay), np.asarray(g, float)[:nu - delay]])
    Ge = sla.toeplitz(gd, np.zeros(nu))[lead:]
    col = np.zeros(nu)
    col[:min(taps.size, nu)] = taps[:nu]
    Lm = sla.toeplitz(col, np.zeros(N))
    Fm = lift(F, nu, shift=0).to_dense()
    A = np.eye(nu) - Lm @ Ge
    return Fm.T @ (Fm @ A)


def _window_certificates(taps, lead, F, chk, window, fc) -> tuple[list, str]:
    """Certify ``T_u`` at ``window_N`` (nominal, then the worst members); stop at a failure."""
    N, n_members, plants, delays = window[:4]
    n_delay = len(delays)
    worst = [max(chk.members[i * n_delay + j].upper for j in range(n_delay))
             for i in range(1, len(plants))]
    order = [0] + [1 + int(i) for i in np.argsort(worst)[::-1][:n_members]]
    out = []
    for i in order:
        label, real = plants[i]
        g = real.markov(N + lead)
        for d in delays:
            lab = label if n_delay == 1 else f"{label}, delay {d}"
            T = window_map(taps, lead, F, g, N, d)
            cert = certify(T, label=f"robust Q-filtered ILC, T_u at N = {N} "
                                    f"(Q cutoff {fc:g} Hz): {lab}", store_inputs=False)
            out.append((lab, cert))
            if cert.verdict != "monotonic":
                return out, (f"finite-window map at N = {N} not proven monotonic for {lab}: "
                             f"||T_u||_2 in [{cert.lower:.6g}, {cert.upper:.6g}]")
    return out, ""


def _candidate(plant, fc, members, plants, weight, uncertainty, dt, n_taps, lead, q_order,
               margin, max_gain, grid, band, max_refinements, options, stats, accept, dense,
               window, timings, progress):
    t0 = time.perf_counter()
    F, qf = zero_phase_butterworth(q_order, fc, dt)
    omega = _initial_grid(grid, [r for _, r in plants], dt, band)

    weight, radius = weight

    def Wf(w, idx=None, of=weight):
        idx = range(len(members)) if idx is None else idx
        cache = {}
        for i in idx:
            # (not setdefault: its argument would be evaluated for every member)
            if id(of[i]) not in cache:
                cache[id(of[i])] = _weight_on(of[i], w)
        return np.array([cache[id(of[i])] for i in idx])
    dense_w = Wf(dense[0])
    dense_r = Wf(dense[0], of=radius) if any(r is not None for r in radius) else None
    # Exchange over members as over frequencies: the SOCP starts on the nominal plant (all
    # its delays) and gains the members that the dense screen or the rigorous check finds
    # violating; the proof always covers every member.
    n_delay = len(members) // len(plants)
    active = list(range(n_delay))
    screen = 0.5 * (1.0 + margin)
    taps, chk = None, None
    for rnd in range(max_refinements + 1):
        progress(f"candidate Q {fc:g} Hz: SOCP round {rnd + 1} ({len(active)} of "
                 f"{len(members)} members, {omega.size} frequencies)")
        q_abs = _q_abs(F, omega)
        band_mask = (omega >= 2 * np.pi * band[0] * dt) & (omega <= 2 * np.pi * band[1] * dt)
        if not band_mask.any():
            raise ParameterError(f"the task band {band} Hz contains no grid frequency")
        try:
            taps = _solve_taps(q_abs, _responses([members[i] for i in active], omega),
                               Wf(omega, active), omega, band_mask, n_taps, lead, margin, max_gain,
                               options, stats, None if dense_r is None
                               else Wf(omega, active, radius))
        except SolverFailedError as exc:
            return None, TradeOffPoint(fc, False, math.inf, math.inf, math.inf,
                                       reason=f"SOCP: {exc}" + _limiting(active, plants,
                                                                         n_delay))
        peaks, extra = _dense_screen(F, dense, dense_w, taps, lead, screen, dense_r)
        new = [i for i in np.argsort(-peaks) if peaks[i] > screen and i not in active]
        if not new and extra.size == 0:
            progress(f"candidate Q {fc:g} Hz: rigorous robust check over {len(members)} "
                     "members")
            chk = robust_condition(plant, qf, (taps, lead), uncertainty, dt=dt,
                                   margins=False, decide=True)
            if chk.upper < 1.0:
                break
            new = [i for i in np.argsort([-m.upper for m in chk.members])
                   if chk.members[i].upper >= 1.0 and i not in active]
            extra = np.array([chk.worst.omega_peak])
        active += [int(i) for i in new[:window[4]]]
        omega = np.union1d(omega, extra)
    else:
        worst = (f"{chk.worst.label} reaches {chk.worst.upper:.6g} >= 1 near w = "
                 f"{chk.worst.omega_peak:.6g} rad/sample "
                 f"({chk.worst.omega_peak / (2 * np.pi * dt):.6g} Hz)" if chk is not None
                 else f"the dense screen still finds f_m up to {peaks.max():.6g}")
        raise DesignCheckError(
            f"Q cutoff {fc:g} Hz: the design keeps failing its robust check after "
            f"{max_refinements} grid refinements: {worst}")
    figures = _band_figures(members[0], F, taps, lead, band, dt)
    design = {"taps": taps, "F": F, "q_factor": qf, "check": chk}
    point = TradeOffPoint(fc, True, chk.upper, figures["band_rate"],
                          figures["converged_error"], {"design_members": len(active)})
    timings["socp_and_checks"] += time.perf_counter() - t0
    if accept is not None:
        # The caller's practical checks are cheap; the finite-window certificates are not.
        rd = RobustDesign(taps, int(lead), dt, int(q_order), fc, F, chk, (), stats.finish(0.0))
        ok, figs, reason = accept(rd)
        point = TradeOffPoint(fc, bool(ok), chk.upper, figures["band_rate"],
                              figures["converged_error"],
                              {**point.figures, **dict(figs)}, "" if ok else reason)
        if not ok:
            return None, point
    if window[0] is None:
        return design, point
    return _accept_window(design, point, lead, chk, window, fc, timings, progress)


def _accept_window(design: dict, point, lead, chk, window, fc, timings, progress):
    """The candidate with its finite-window certificates, or ``None`` when one fails."""
    t1 = time.perf_counter()
    progress(f"candidate Q {fc:g} Hz: finite-window certificates at N = {window[0]}")
    certs, reason = _window_certificates(design["taps"], lead, design["F"], chk, window, fc)
    timings["window"] += time.perf_counter() - t1
    point = dataclasses.replace(point, figures={
        **point.figures, "window_upper": max(c.upper for _, c in certs)})
    if reason:
        return None, dataclasses.replace(point, feasible=False, reason=reason)
    design["window"] = certs
    return design, point


def _limiting(active, plants, n_delay: int) -> str:
    """Which members the infeasible SOCP held (the last ones added limit the design)."""
    if len(active) <= n_delay:
        return " (with the nominal plant alone)"
    labs = [plants[i // n_delay][0] + (f", delay {i % n_delay}" if n_delay > 1 else "")
            for i in active[n_delay:][-MEMBERS_PER_ROUND:]]
    return f"; limiting (last added of {len(active)} active members): " + "; ".join(labs)


def _band_figures(member, F, taps, lead, band, dt) -> dict:
    real, d = member
    w = np.geomspace(2 * np.pi * band[0] * dt, 2 * np.pi * band[1] * dt, 400)
    g = realization_frequency_response(real, w) * np.exp(-1j * w * d)
    q = _q_abs(F, w)
    Lw = np.exp(-1j * np.outer(w, np.arange(taps.size) - lead)) @ taps
    T = q * (1 - g * Lw)
    return {"band_rate": float(np.max(np.abs(T))),
            "converged_error": float(np.max(np.abs(1 - q) / np.abs(1 - T)))}


__all__ = ["DESIGN_MARGIN", "MAX_REFINEMENTS", "DENSE_CHECK_POINTS", "MEMBERS_PER_ROUND",
           "LIGHT_DAMPING_MIN", "WINDOW_MEMBERS", "window_map",
           "zero_phase_butterworth", "TradeOffPoint", "RobustDesign",
           "synthesize_robust_filter"]
