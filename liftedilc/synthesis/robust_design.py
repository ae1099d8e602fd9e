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

Notches and measured data
-------------------------
``F`` may carry second-order notches (:mod:`liftedilc.synthesis.notches`): on stated bands
(``notch_bands_hz``), and with ``auto_notch`` where the contraction floor of a member or of
a measured FRF forbids the pass band, or where the min-max diagnostic of a failed candidate
(:func:`~liftedilc.synthesis.robust_socp.diagnose`) finds it limited. A measured FRF
(:class:`~liftedilc.uncertainty.FRFData`) joins the SOCP with all its points once the
design violates the screen at one, and its check must pass; it is a claim at the measured
frequencies only.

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
with every delay of the model (structured maps, :func:`~liftedilc.laws.q_filtered.
q_filtered_map`, which ``certify`` proves without a dense SVD at any ``N``; an
inconclusive one up to ``WINDOW_DENSE_MAX_N`` input samples is decided by the dense SVD;
the dense :func:`window_map` is the reference the tests compare them with); otherwise the next
candidate is tried. These certificates are the finite-window claim for those members only;
the frequency condition is the robust claim.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import KW_ONLY, dataclass, field

import control as ct
import numpy as np

from liftedilc._validate import as_int, as_positive
from liftedilc.certification import certify
from liftedilc.certification.tolerances import DENSE_DECIDE_MAX_N
from liftedilc.errors import DesignCheckError, ParameterError, SolverFailedError
from liftedilc.laws.filters import q_forward_filter, q_forward_sections
from liftedilc.laws.q_filtered import QFilteredLaw, q_filtered_map
from liftedilc.lifting import lift
from liftedilc.operators.frequency import realization_frequency_response
from liftedilc.robust import (
    Factor,
    RobustCheck,
    _members,
    compute_margins,
    factor,
    multiply,
    robust_condition,
)

from .notches import (
    MAX_AUTO_NOTCHES,
    NOTCH_DEPTH,
    NOTCH_LEVEL,
    contraction_floor,
    fit_notch,
    planned_notches,
    runs,
    stated_notches,
)
from .results import SolverStats
from .robust_socp import (
    DIAGNOSE_MEMBERS,
    LIGHT_DAMPING_MIN,
    _dense_responses,
    _dense_screen,
    _initial_grid,
    _q_abs,
    _responses,
    _solve_taps,
    _weight_on,
    diagnose,
)
from .solve import _solver_options, _StatsAccumulator

#: Default design margin ``rho_d`` on the robust condition (the rigorous check must give
#: an upper bound below 1; the margin leaves room for the grid).
DESIGN_MARGIN = 0.97

#: Rounds of grid refinement at off-grid violations before giving up.
MAX_REFINEMENTS = 8

#: Points of the dense evaluation that looks for off-grid violations.
DENSE_CHECK_POINTS = 2**14

#: Members added to the SOCP per exchange round (the worst violators first).
MEMBERS_PER_ROUND = 3

#: Members (besides the nominal plant) whose finite-window map is certified per candidate.
WINDOW_MEMBERS = 2

#: Input windows (``N + lead``) up to which an inconclusive finite-window certificate is
#: decided by the dense SVD (``certify(T, dense=True)``): the package's one limit,
#: :data:`~liftedilc.certification.tolerances.DENSE_DECIDE_MAX_N` (measured: a 1.4 kHz
#: bearing candidate at N = 1000, structured [0.908668, 1.00565], dense 0.908668).
WINDOW_DENSE_MAX_N = DENSE_DECIDE_MAX_N


def zero_phase_butterworth(order: int, cutoff_hz: float, *, dt: float, notches=()
                           ) -> tuple[ct.TransferFunction, Factor]:
    """The forward filter ``F`` and the zero-phase ``Q = |F|^2`` as a Factor.

    ``F`` is the Butterworth low-pass times the ``notches`` ``((frequency_hz, width_hz),
    ...)`` (:func:`liftedilc.laws.filters.q_forward_filter`, the one construction).

    Parameters
    ----------
    order : int
        Butterworth order of ``F`` (``>= 1``).
    cutoff_hz : float
        Cutoff of ``F`` [Hz] (``|F| = 1/sqrt(2)``, so ``Q = 1/2`` there), below Nyquist.
    dt : float
        Sample time [s]; keyword-only.
    notches : sequence of (float, float), optional
        ``(frequency_hz, width_hz)`` of second-order notches in ``F``.

    Returns
    -------
    F : control.TransferFunction
        The causal forward filter (discrete, ``dt``).
    Q : Factor
        ``F(z) F(1/z)``: the zero-phase filter's coefficients (``lead = taps - 1``) with
        the l1 tail of the truncated impulse response.

    Raises
    ------
    ParameterError
        ``order < 1``, or ``cutoff_hz`` not below the Nyquist frequency.

    Examples
    --------
    ``Q = |F|^2`` is 1 at DC and 1/2 at the cutoff, 100 Hz at 1 kHz (``w = 2 pi / 10``):

    >>> import numpy as np
    >>> from liftedilc.synthesis.robust_design import zero_phase_butterworth
    >>> F, Q = zero_phase_butterworth(2, 100.0, dt=1e-3)
    >>> v = Q.values(1000)
    >>> round(float(v[0].real), 9), round(float(abs(v[100])), 9)
    (1.0, 0.5)
    """
    # q_forward_filter checks the cutoff against the Nyquist frequency (one check).
    F = q_forward_filter(as_int(order, "q_order", minimum=1), cutoff_hz, notches, dt=dt)
    f = factor(F) if not notches else _sectioned_factor(F, order, cutoff_hz, notches, dt)
    rev = Factor(f.c[::-1].copy(), f.c.size - 1, f.tail)
    return F, multiply(f, rev)


def _sectioned_factor(F, order, cutoff_hz, notches, dt) -> Factor:
    """``F``'s factor; from its sections when the one realization's expansion fails.

    The product's realization crowds its poles near ``z = 1`` at high sampling rates (a
    notch at 100 kHz: 2**21 taps and a tail bound that overflowed to NaN), while each
    section's is well-conditioned; their factors' product (:func:`multiply`: coefficients
    convolved, tails and rounding combined) bounds the same filter. Where the direct
    expansion works it is kept, bit for bit as before.
    """
    f = factor(F)
    if math.isfinite(f.tail) and f.c.size < 2**20:
        return f
    parts = [factor(s) for s in q_forward_sections(order, cutoff_hz, notches, dt=dt)]
    out = parts[0]
    for p in parts[1:]:
        out = multiply(out, p)
    return out


@dataclass(frozen=True)
class TradeOffPoint:
    """One candidate bandwidth: what it achieves and why it was (not) chosen.

    Parameters
    ----------
    cutoff_hz : float
        The candidate Q-filter cutoff [Hz].
    feasible : bool
        Whether the candidate passed (robust check, the caller's ``accept``, the window).
    robust_upper : float
        The rigorous robust bound (``inf`` when the SOCP had no solution).
    band_rate : float
        ``max |Q (1 - G L)|`` over the task band, nominal plant: the convergence rate.
    converged_error : float
        ``max |1 - Q| / |1 - Q (1 - G L)|`` over the task band: the converged error
        relative to the reference (0: all learned, 1: nothing).
    figures : dict, optional
        Further figures (design members, notches, the caller's figures, window bound).
    reason : str, optional
        Why the candidate was refused (empty when feasible).

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc.synthesis.robust_design import synthesize_robust_filter
    >>> from liftedilc.uncertainty import InputDelay
    >>> G = ct.tf([0.5], [1, -0.5], 1e-3)
    >>> d = synthesize_robust_filter(G, dt=1e-3, causal_taps=2, lead=0,
    ...                              q_cutoffs_hz=[50.0, 150.0], band_hz=(1.0, 20.0),
    ...                              uncertainty=[InputDelay(1)], grid=64)
    >>> [(p.cutoff_hz, p.feasible) for p in d.tradeoff]
    [(50.0, True), (150.0, True)]
    >>> d.tradeoff[1].converged_error < d.tradeoff[0].converged_error   # wider Q: less error
    True
    """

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
    ``Q_forward``: its forward filter ``F`` (Butterworth times the notches
    ``q_notches``); ``check``: the rigorous robust check
    (:class:`~liftedilc.robust.RobustCheck`, with margins); ``limiting``: in words, the
    member (or measured FRF point) and frequency with the largest bound; ``notes``: why
    each notch was placed; ``tradeoff``: every candidate bandwidth tried; ``stats``: the
    solver's record; ``window``: the finite-window certificates (module docs). Unpacks as
    ``(taps, lead, Q filter F)``.

    Parameters
    ----------
    taps : ndarray
        ``taps[j] = l_{j - lead}``: the FIR learning filter ``L``.
    lead : int
        Non-causal taps of ``L``.
    dt : float
        Sample time [s]; keyword-only (as every field after it).
    q_order : int
        Butterworth order of ``F``.
    q_cutoff_hz : float
        Cutoff of ``F`` [Hz].
    Q_forward : control.TransferFunction
        ``F``; the law filters forward and backward (``Q = |F|^2``).
    check : RobustCheck
        The rigorous robust check, with margins.
    tradeoff : tuple of TradeOffPoint
        Every candidate bandwidth tried.
    stats : SolverStats
        The solver's record.
    figures : dict, optional
        The chosen candidate's figures.
    timings : dict, optional
        Wall times [s] of the steps.
    window : tuple, optional
        ``((label, Certificate), ...)`` at ``window_N``.
    window_N : int, optional
        Trial length of the finite-window certificates (``None``: none).
    q_notches : tuple, optional
        ``((frequency_hz, width_hz), ...)``: the notches of ``F``.
    limiting : str, optional
        The member (or FRF point) and frequency that limit the design.
    notes : tuple of str, optional
        Why each notch was placed.

    Examples
    --------
    ``G = 0.5/(z - 0.5)``, lifted ``g = 0.5/(1 - 0.5 z^-1)``: two causal taps invert it
    exactly (``L = 2 - z^-1``), and one sample of unknown delay leaves ``f = |Q| |1 -
    z^-1|``, whose peak over a dense grid the rigorous bound matches:

    >>> import control as ct, numpy as np
    >>> from liftedilc.synthesis.robust_design import synthesize_robust_filter
    >>> from liftedilc.uncertainty import InputDelay
    >>> G = ct.tf([0.5], [1, -0.5], 1e-3)
    >>> d = synthesize_robust_filter(G, dt=1e-3, causal_taps=2, lead=0,
    ...                              q_cutoffs_hz=[50.0, 150.0], band_hz=(1.0, 20.0),
    ...                              uncertainty=[InputDelay(1)], grid=64)
    >>> taps, lead, F = d
    >>> np.round(taps, 6).tolist(), d.q_cutoff_hz, d.check.holds
    ([2.0, -1.0], 150.0, True)
    >>> w = np.linspace(0, np.pi, 2**14 + 1)
    >>> peak = np.max(np.abs(F(np.exp(1j * w))) ** 2 * np.abs(1 - np.exp(-1j * w)))
    >>> bool(peak <= d.check.upper < 1.001 * peak), d.law(20).N
    (True, 20)
    """

    taps: np.ndarray
    lead: int
    _: KW_ONLY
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
    #: ``((frequency_hz, width_hz), ...)``: the notches of ``F`` (stated or placed).
    q_notches: tuple = ()
    #: In words: the member (or measured FRF point) and frequency that limit the design.
    limiting: str = ""
    #: One sentence per notch placed or band found (why, where, which member).
    notes: tuple = ()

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
                                     "notches": [list(n) for n in self.q_notches],
                                     "zero_phase": True, "num": num, "den": den,
                                     "dt": self.dt},
                "limiting": self.limiting, "notes": list(self.notes),
                "robust": self.check.to_dict(), "figures": self.figures,
                # A refused candidate has no bound (inf): null in JSON, not an invalid number.
                "tradeoff": [{k: (None if isinstance(v, float) and not math.isfinite(v)
                                  else v) for k, v in p.__dict__.items()}
                             for p in self.tradeoff],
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
                             notch_bands_hz: Sequence = (),
                             notch_depth: float = NOTCH_DEPTH,
                             auto_notch: bool = False,
                             progress: Callable[[str], None] | None = None) -> RobustDesign:
    """Choose Q (bandwidth) and L together, robust monotonic over ``uncertainty``.

    Parameters
    ----------
    plant : control system
        Nominal plant, discrete or continuous (ZOH at ``dt``), stable (a stabilized loop).
    dt : float
        Sample time (s); keyword-only (as every parameter after ``plant``).
    causal_taps, lead : int
        Taps of ``L`` (``lead`` non-causal ones, pre-actuated window).
    q_cutoffs_hz : sequence of float
        Candidate Q-filter cutoffs (Hz).
    band_hz : (float, float)
        Task band (Hz) where the reference has its energy: the objective.
    uncertainty : sequence
        Models from :mod:`liftedilc.uncertainty`. A measured FRF
        (:class:`~liftedilc.uncertainty.FRFData`) is designed on: every measured point with
        its radius is a constraint of the SOCP, and its check (at the measured points only)
        must pass.
    q_order : int
        Butterworth order of the forward filter ``F`` (``Q = |F|^2``).
    design_margin : float
        ``rho_d``: the robust condition is imposed as ``<= rho_d`` on the grid.
    max_gain : float, optional
        Bound on ``|L(e^{jw})|`` on the grid.
    grid : int, optional
        Points of the initial design grid (refined at the resonances and at violations).
    max_refinements : int, optional
        Exchange rounds before a design that fails its rigorous check is given up.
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
    solver_options : dict, optional
        Options passed to the cvxpy solve.
    members_per_round : int
        Violating members added to the SOCP per exchange round (more for a covered box).
    notch_bands_hz : sequence of (float, float)
        Bands (Hz) where the model is not trusted: ``F`` gets a notch on each so that
        ``|Q| <= notch_depth`` there (:mod:`liftedilc.synthesis.notches`).
    notch_depth : float
        Largest ``|Q|`` on a stated band.
    auto_notch : bool
        Place notches where the contraction floor of a member or of the measured FRF
        forbids the pass band, and, when a candidate fails, where the diagnostic
        (smallest achievable ``max f_m``) says it is limited (module docs of
        :mod:`~liftedilc.synthesis.notches`).
    progress : callable, optional
        ``progress(message)`` before each step of a candidate (SOCP round, rigorous check,
        finite-window certificates), naming the candidate.

    Returns
    -------
    RobustDesign
        The chosen ``L`` and ``Q``, the rigorous check with margins, every candidate.

    Raises
    ------
    DesignCheckError
        No candidate passes (each candidate's reason listed, with the limiting member and
        frequency when ``auto_notch``), or a design keeps failing its own rigorous check
        after ``max_refinements`` (frequency, value).
    ParameterError
        ``design_margin`` outside ``(0, 1)``, no candidate cutoff, a cutoff at or above
        Nyquist, or a count or band edge that is not positive.

    Examples
    --------
    With L the exact inverse of the lifted plant, the wider of the two Q-filters learns
    more of the band and is still robust to one sample of delay:

    >>> import control as ct, numpy as np
    >>> from liftedilc.synthesis.robust_design import synthesize_robust_filter
    >>> from liftedilc.uncertainty import InputDelay
    >>> G = ct.tf([0.5], [1, -0.5], 1e-3)
    >>> d = synthesize_robust_filter(G, dt=1e-3, causal_taps=2, lead=0,
    ...                              q_cutoffs_hz=[50.0, 150.0], band_hz=(1.0, 20.0),
    ...                              uncertainty=[InputDelay(1)], grid=64)
    >>> np.round(d.taps, 6).tolist(), d.q_cutoff_hz, round(d.check.upper, 3)
    ([2.0, -1.0], 150.0, 0.543)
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
    ms = _members(plant, uncertainty, dt=dt)
    plants, delays = ms.plants, ms.delays
    members = [(real, d) for _, real in plants for d in delays]
    # The disk around each member (its own for sensor-gain cells, else the model's), and
    # an additive disk (covered parameter cells).
    weight = ([w for w in ms.weights for _ in delays], [r for r in ms.radii for _ in delays])
    options = _solver_options(solver_options)
    stats = _StatsAccumulator()
    points, best = [], None
    w_dense = np.linspace(0.0, np.pi, DENSE_CHECK_POINTS)
    say = progress or (lambda message: None)
    say(f"dense screen: responses of {len(members)} members on {DENSE_CHECK_POINTS} "
        "frequencies")
    dense = (w_dense, _dense_responses(members, w_dense))
    timings = {"socp_and_checks": 0.0, "window": 0.0}
    window = (window_N, window_members, plants, delays, as_int(
        members_per_round, "members_per_round", minimum=1))
    # Widest first: the converged-error figure falls with the bandwidth (exhaustive=True
    # tries all, in the given order, and keeps the smallest figure).
    order = [float(f) for f in q_cutoffs_hz]
    ctx = _Context(plant, members, plants, weight, uncertainty, dt, n_taps, lead, q_order,
                   design_margin, max_gain, grid, band, max_refinements, options, stats,
                   accept, dense, window, timings, _frf_block(ms),
                   _notch_bands(notch_bands_hz, dt), as_positive(notch_depth, "notch_depth"),
                   bool(auto_notch), say, ms)
    for fc in (order if exhaustive else sorted(order, reverse=True)):
        design, point = _notched_candidate(ctx, fc)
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


def _limiting(chk, dt: float) -> str:
    """The member or FRF point with the largest bound, and where, as a sentence."""
    w = chk.worst
    text = (f"limited by {w.label} near {w.omega_peak / (2 * np.pi * dt):.6g} Hz "
            f"(bound {w.upper:.6g})")
    if chk.frf is not None and chk.frf["max"] > w.upper:
        text = (f"limited by the measured FRF near "
                f"{chk.frf['omega_peak'] / (2 * np.pi * dt):.6g} Hz (value {chk.frf['max']:.6g}"
                f" at a measured point; the members reach {w.upper:.6g})")
    return text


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
    return RobustDesign(design["taps"], int(lead), dt=dt, q_order=int(q_order),
                        q_cutoff_hz=point.cutoff_hz, Q_forward=design["F"], check=check,
                        tradeoff=tuple(points), stats=stats.finish(timings["total"]),
                        figures=dict(point.figures), timings=timings,
                        window=tuple(design.get("window", ())), window_N=window_N,
                        q_notches=tuple(tuple(n) for n in design.get("notches", ())),
                        limiting=_limiting(check, dt), notes=tuple(design.get("notes", ())))


def window_map(taps, lead: int, F, g: np.ndarray, N: int, delay: int = 0) -> np.ndarray:
    """Dense ``T_u = Q_N (I - L G_e)`` of :class:`~liftedilc.laws.q_filtered.QFilteredLaw`.

    ``g``: the plant's lifted impulse response (``g_k = h_{r+k}``, at least ``N + lead``
    samples), ``delay``: samples of input delay; ``F``: the forward filter of the zero-phase
    ``Q = F^T F`` (lifted over ``N + lead`` samples exactly as the law lifts it). Built from
    the Toeplitz factors with two dense products (the law's operator form applied to the
    identity is the same matrix, column by column).

    Parameters
    ----------
    taps : array_like
        ``taps[j] = l_{j - lead}`` of ``L``.
    lead : int
        Non-causal taps of ``L``.
    F : control.TransferFunction
        Discrete forward filter of ``Q = F^T F``.
    g : ndarray
        Lifted impulse response, at least ``N + lead`` samples.
    N : int
        Trial length (error window) in samples.
    delay : int, optional
        Samples of extra input delay (default 0).

    Returns
    -------
    ndarray, shape (N + lead, N + lead)
        The input-space trial map.

    Examples
    --------
    The same matrix as the law's own trial map:

    >>> import control as ct, numpy as np
    >>> from liftedilc import lift
    >>> from liftedilc.laws.q_filtered import QFilteredLaw, q_filtered_map
    >>> from liftedilc.synthesis.robust_design import window_map, zero_phase_butterworth
    >>> G = ct.tf([0.5], [1, -0.5], 1e-3)
    >>> F, _ = zero_phase_butterworth(2, 100.0, dt=1e-3)
    >>> g = lift(G, 31).to_dense()[:, 0]
    >>> T = window_map([0.3, 0.6], 1, F, g, 30)
    >>> law = QFilteredLaw([0.3, 0.6], 1, 30, Q=F, zero_phase=True)
    >>> T.shape, bool(np.allclose(T, law.trial_maps(lift(G, 31)).input.to_dense()))
    ((31, 31), True)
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
            T = q_filtered_map(taps, lead, F, g, N, delay=d)
            text = f"robust Q-filtered ILC, T_u at N = {N} (Q cutoff {fc:g} Hz): {lab}"
            cert = certify(T, label=text, store_inputs=False)
            if cert.verdict == "inconclusive" and T.shape[0] <= WINDOW_DENSE_MAX_N:
                cert = certify(T, label=text, store_inputs=False, dense=True)
            out.append((lab, cert))
            if cert.verdict != "monotonic":
                return out, (f"finite-window map at N = {N} not proven monotonic for {lab}: "
                             f"||T_u||_2 in [{cert.lower:.6g}, {cert.upper:.6g}]")
    return out, ""


@dataclass
class _Context:
    """What every candidate of one synthesis shares (see :func:`synthesize_robust_filter`)."""

    plant: object
    members: list
    plants: list
    weight: tuple
    uncertainty: tuple
    dt: float
    n_taps: int
    lead: int
    q_order: int
    margin: float
    max_gain: float | None
    grid: int
    band: tuple
    max_refinements: int
    options: dict
    stats: object
    accept: Callable | None
    dense: tuple
    window: tuple
    timings: dict
    #: ``(omega, g shifted, W, radius)`` of a measured FRF, or ``None``.
    frf: tuple | None
    notch_bands: tuple
    notch_depth: float
    auto_notch: bool
    #: ``progress(message)`` before each step of a candidate.
    progress: Callable
    #: The :func:`~liftedilc.robust_members.member_set` the rigorous check reuses (``None``
    #: with flexible-mode sets, which it handles itself).
    member_set: object = None

    def weights_on(self, w, idx=None, of=None) -> np.ndarray:
        """Per member (``idx``, default all) the disk ``W`` (or ``of``: the radii) on ``w``."""
        of = self.weight[0] if of is None else of
        idx = range(len(self.members)) if idx is None else idx
        cache, shared = {}, {}
        for i in idx:
            # (not setdefault: its argument would be evaluated for every member)
            if id(of[i]) not in cache:
                cache[id(of[i])] = _weight_on(of[i], w, shared)
        return np.array([cache[id(of[i])] for i in idx])

    def frf_on(self, F):
        """The FRF block of :func:`_solve_taps` for the forward filter ``F``."""
        if self.frf is None:
            return None
        om, g, W, r = self.frf
        return om, _q_abs(F, om), g, W, r


def _frf_block(ms):
    """A measured FRF as the SOCP sees it (``z^r G`` at its points, the model's weight)."""
    frf = ms.frf
    if frf is None:
        return None
    om = frf.omega
    return om, frf.response * np.exp(1j * om * ms.shift), _weight_on(ms.weight, om), \
        frf.radius


def _notch_bands(bands, dt: float) -> tuple:
    out = []
    for i, b in enumerate(bands):
        if len(b) != 2 or not 0 < float(b[0]) < float(b[1]) < 0.5 / dt:
            raise ParameterError(f"notch_bands_hz[{i}] must be [lo, hi] with 0 < lo < hi < "
                                 f"{0.5 / dt:g} Hz (Nyquist), got {b!r}")
        out.append((float(b[0]), float(b[1])))
    return tuple(out)


def _candidate(ctx: _Context, fc: float, notches=()):
    t0 = time.perf_counter()
    F, qf = zero_phase_butterworth(ctx.q_order, fc, dt=ctx.dt, notches=notches)
    res = _exchange(ctx, fc, F, qf)
    if isinstance(res, TradeOffPoint):
        return None, res
    taps, chk, n_active = res
    figures = _band_figures(ctx.members[0], F, taps, ctx.lead, ctx.band, ctx.dt)
    design = {"taps": taps, "F": F, "q_factor": qf, "check": chk, "notches": tuple(notches)}
    point = TradeOffPoint(fc, True, chk.upper, figures["band_rate"],
                          figures["converged_error"], {"design_members": n_active,
                                                       "notches": [list(n) for n in notches]})
    ctx.timings["socp_and_checks"] += time.perf_counter() - t0
    if ctx.accept is not None:
        # The caller's practical checks are cheap; the finite-window certificates are not.
        rd = RobustDesign(taps, int(ctx.lead), dt=ctx.dt, q_order=int(ctx.q_order),
                          q_cutoff_hz=fc, Q_forward=F, check=chk, tradeoff=(),
                          stats=ctx.stats.finish(0.0), q_notches=tuple(notches))
        ok, figs, reason = ctx.accept(rd)
        point = TradeOffPoint(fc, bool(ok), chk.upper, figures["band_rate"],
                              figures["converged_error"],
                              {**point.figures, **dict(figs)}, "" if ok else reason)
        if not ok:
            return None, point
    if ctx.window[0] is not None:
        t1 = time.perf_counter()
        ctx.progress(f"candidate Q {fc:g} Hz: finite-window certificates at N = "
                     f"{ctx.window[0]}")
        certs, reason = _window_certificates(taps, ctx.lead, F, chk, ctx.window, fc)
        ctx.timings["window"] += time.perf_counter() - t1
        point = dataclasses.replace(point, figures={
            **point.figures, "window_upper": max(c.upper for _, c in certs)})
        if reason:
            return None, dataclasses.replace(point, feasible=False, reason=reason)
        design["window"] = certs
    return design, point


def _exchange(ctx: _Context, fc: float, F, qf):
    """The SOCP and its exchange rounds for one Q: ``(taps, check, active members)``, or
    the :class:`TradeOffPoint` of an infeasible SOCP."""
    members, plants, dt, band = ctx.members, ctx.plants, ctx.dt, ctx.band
    omega = _initial_grid(ctx.grid, [r for _, r in plants], dt, band)
    radius = ctx.weight[1]
    dense = ctx.dense
    dense_w = ctx.weights_on(dense[0])
    has_r = any(r is not None for r in radius)
    dense_r = ctx.weights_on(dense[0], of=radius) if has_r else None
    frf, frf_active = ctx.frf_on(F), False
    # Exchange over members as over frequencies: the SOCP starts on the nominal plant (all
    # its delays) and gains the members that the dense screen or the rigorous check finds
    # violating; the proof always covers every member.
    n_delay = len(members) // len(plants)
    active = list(range(n_delay))
    screen = 0.5 * (1.0 + ctx.margin)
    taps, chk = None, None
    for rnd in range(ctx.max_refinements + 1):
        ctx.progress(f"candidate Q {fc:g} Hz: SOCP round {rnd + 1} ({len(active)} of "
                     f"{len(members)} members, {omega.size} frequencies)")
        q_abs = _q_abs(F, omega)
        band_mask = (omega >= 2 * np.pi * band[0] * dt) & (omega <= 2 * np.pi * band[1] * dt)
        if not band_mask.any():
            raise ParameterError(f"the task band {band} Hz contains no grid frequency")
        try:
            taps = _solve_taps(q_abs, _responses([members[i] for i in active], omega),
                               ctx.weights_on(omega, active), omega, band_mask, ctx.n_taps,
                               ctx.lead, ctx.margin, ctx.max_gain, ctx.options, ctx.stats,
                               ctx.weights_on(omega, active, radius) if has_r else None,
                               frf if frf_active else None, start=taps)
        except SolverFailedError as exc:
            return TradeOffPoint(fc, False, math.inf, math.inf, math.inf,
                                 reason=f"SOCP: {exc}" + _last_added(active, plants, n_delay))
        peaks, extra = _dense_screen(F, dense, dense_w, taps, ctx.lead, screen, dense_r)
        new = [i for i in np.argsort(-peaks) if peaks[i] > screen and i not in active]
        if frf is not None and not frf_active and _frf_peak(frf, taps, ctx.lead) > screen:
            # The measured points join the SOCP (all of them) once one exceeds the screen.
            frf_active = True
            continue
        if not new and extra.size == 0:
            ctx.progress(f"candidate Q {fc:g} Hz: rigorous robust check over "
                         f"{len(members)} members")
            chk = robust_condition(ctx.plant, qf, (taps, ctx.lead), ctx.uncertainty, dt=dt,
                                   margins=False, decide=True, members=ctx.member_set)
            if chk.frf is not None and chk.frf["max"] >= 1.0:
                # Every measured point is a constraint of the SOCP: only rounding is left.
                raise DesignCheckError(
                    f"Q cutoff {fc:g} Hz: the measured FRF reaches {chk.frf['max']:.6g} >= 1 "
                    f"at {chk.frf['omega_peak'] / (2 * np.pi * dt):.6g} Hz although every "
                    "measured point was a constraint (solver accuracy)")
            if chk.upper < 1.0:
                break
            new = [i for i in np.argsort([-m.upper for m in chk.members])
                   if chk.members[i].upper >= 1.0 and i not in active]
            extra = np.array([chk.worst.omega_peak])
        active += [int(i) for i in new[:ctx.window[4]]]
        omega = np.union1d(omega, extra)
    else:
        worst = (f"{chk.worst.label} reaches {chk.worst.upper:.6g} >= 1 near w = "
                 f"{chk.worst.omega_peak:.6g} rad/sample "
                 f"({chk.worst.omega_peak / (2 * np.pi * dt):.6g} Hz)" if chk is not None
                 else f"the dense screen still finds f_m up to {peaks.max():.6g}")
        raise DesignCheckError(
            f"Q cutoff {fc:g} Hz: the design keeps failing its robust check after "
            f"{ctx.max_refinements} grid refinements: {worst}")
    return taps, chk, len(active)


def _member_labels(ctx: _Context) -> list[str]:
    n_delay = len(ctx.members) // len(ctx.plants)
    return [ctx.plants[i // n_delay][0] + (f", delay {ctx.members[i][1]}" if n_delay > 1
                                          else "") for i in range(len(ctx.members))]


def _planned(ctx: _Context, fc: float, notches: list) -> tuple[list, list]:
    """Notches where a member's or the FRF's contraction floor forbids the pass band."""
    w, resp = ctx.dense
    Wd = ctx.weights_on(w)
    radius = ctx.weight[1]
    Rd = ctx.weights_on(w, of=radius) if any(r is not None for r in radius) else None
    floor, who = np.zeros(w.size), np.zeros(w.size, dtype=int)
    for i, g in enumerate(resp):
        fl = contraction_floor(g, Wd[i], 0.0 if Rd is None else Rd[i], ctx.max_gain)
        who = np.where(fl > floor, i, who)
        floor = np.maximum(floor, fl)
    labels = _member_labels(ctx)
    new, notes = planned_notches(ctx.q_order, fc, notches, w, floor, ctx.margin,
                                 [labels[i] for i in who], dt=ctx.dt)
    if ctx.frf is not None:
        om, g, W, r = ctx.frf
        more, notes_f = planned_notches(ctx.q_order, fc, notches + new, om,
                                        contraction_floor(g, W, r, ctx.max_gain),
                                        ctx.margin, ["the measured FRF"] * om.size,
                                        dt=ctx.dt)
        new, notes = new + more, notes + notes_f
    return new, notes


def _diagnosis(ctx: _Context, fc: float, notches: list) -> tuple[str, tuple | None]:
    """Why the candidate fails, in words, and a notch that may cure it (or ``None``)."""
    F, _ = zero_phase_butterworth(ctx.q_order, fc, dt=ctx.dt, notches=notches)
    omega = _initial_grid(ctx.grid, [r for _, r in ctx.plants], ctx.dt, ctx.band)
    n_delay = len(ctx.members) // len(ctx.plants)
    idx = list(range(len(ctx.members) if len(ctx.members) <= DIAGNOSE_MEMBERS else n_delay))
    radius = ctx.weight[1]
    R = ctx.weights_on(omega, idx, radius) if any(r is not None for r in radius) else None
    labels = _member_labels(ctx)
    q_abs = _q_abs(F, omega)
    try:
        d = diagnose(q_abs, omega, [ctx.members[i] for i in idx], ctx.weights_on(omega, idx),
                     R, ctx.frf_on(F), ctx.n_taps, ctx.lead, ctx.margin, ctx.max_gain,
                     ctx.options,
                     ctx.stats, [labels[i] for i in idx])
    except SolverFailedError as exc:
        return f"the diagnostic problem failed too ({exc})", None
    hz = 1.0 / (2 * np.pi * ctx.dt)
    text = (f"limited by {d['label']} near {d['omega'] * hz:.6g} Hz: no L of {ctx.n_taps} "
            f"taps brings max f_m below {d['value']:.4g} there with this Q")
    grid, f = d["grid"], d["f"]
    k = int(np.argmin(np.abs(grid - d["omega"])))
    run = next(((a, b) for a, b in runs(f > ctx.margin) if a <= k <= b), (k, k))
    a0, b0 = max(run[0] - 1, 0), min(run[1] + 1, grid.size - 1)
    lo, hi = grid[a0] * hz, grid[b0] * hz
    if b0 == grid.size - 1 or hi >= ctx.band[0] and lo <= ctx.band[1]:
        return text + (f" (above the margin on {lo:.6g}-{hi:.6g} Hz, which meets the task "
                       "band: no notch)" if b0 < grid.size - 1 else
                       " (up to Nyquist: a lower cutoff must roll Q off)"), None
    q_run = _q_abs(F, grid[run[0]:run[1] + 1])
    limit = float(np.min(NOTCH_LEVEL * ctx.margin * q_run / f[run[0]:run[1] + 1]))
    return text, fit_notch(ctx.q_order, fc, notches, (lo, hi), limit, dt=ctx.dt)


def _notched_candidate(ctx: _Context, fc: float):
    """One cutoff with its notches: the stated ones, the planned ones and (``auto_notch``)
    one more per failure, where the diagnostic finds the candidate limited."""
    notches, why = stated_notches(ctx.q_order, fc, ctx.notch_bands, ctx.notch_depth,
                                  dt=ctx.dt)
    if why:
        return None, TradeOffPoint(fc, False, math.inf, math.inf, math.inf, reason=why)
    notes = []
    if ctx.auto_notch:
        new, notes = _planned(ctx, fc, notches)
        notches = notches + new
    for attempt in range(MAX_AUTO_NOTCHES + 1):
        try:
            design, point = _candidate(ctx, fc, notches)
        except DesignCheckError as exc:
            if not ctx.auto_notch:
                raise
            design, point = None, TradeOffPoint(fc, False, math.inf, math.inf, math.inf,
                                                reason=str(exc))
        if design is not None:
            design["notes"] = tuple(notes)
            return design, point
        # Rejections by the caller or the window are not the frequency condition's.
        if not ctx.auto_notch or not math.isinf(point.robust_upper):
            return None, point
        text, notch = _diagnosis(ctx, fc, notches)
        if notch is None or attempt == MAX_AUTO_NOTCHES:
            return None, dataclasses.replace(point, reason=f"{point.reason}; {text}")
        notes.append(f"notch at {notch[0]:.6g} Hz (width {notch[1]:.4g} Hz): {text}")
        notches = notches + [notch]
    raise AssertionError("unreachable")


def _frf_peak(frf, taps, lead: int) -> float:
    """The largest ``f`` of the design at the measured FRF points."""
    om, q, g, W, r = frf
    Lw = np.exp(-1j * np.outer(om, np.arange(taps.size) - lead)) @ taps
    return float(np.max(q * (np.abs(1 - g * Lw) + W * np.abs(g * Lw) + r * np.abs(Lw))))


def _last_added(active, plants, n_delay: int) -> str:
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
           "LIGHT_DAMPING_MIN", "WINDOW_MEMBERS", "WINDOW_DENSE_MAX_N", "window_map",
           "zero_phase_butterworth", "TradeOffPoint", "RobustDesign",
           "synthesize_robust_filter"]
