r"""Robust monotonic convergence: the frequency condition, bounded rigorously, and margins.

For the Q-filtered law ``u_{k+1} = Q (u_k + L e_k)`` on a plant ``G`` the trial map in input
space has the symbol ``Q (1 - L G)``. For every plant admitted by an uncertainty model
(:mod:`liftedilc.uncertainty`) -- each exactly checked member ``G_m`` (delays, parametric
members) with a multiplicative disk ``G_m (1 + Delta W)``, ``|Delta| <= 1`` -- the condition

.. math::  f_m(\omega) = |Q| \bigl(|1 - G_m L| + |G_m L W|\bigr) < 1 \quad \forall \omega

implies ``sup_w |Q (1 - L G)| < 1`` for every admitted ``G`` (triangle inequality), which
is the N-independent monotonic convergence condition of the Q-filtered law in the
frequency domain (Bristow, Tharayil, Alleyne 2006, IEEE CSM 26(3); Norrlöf and Gunnarsson
2002, Int. J. Control 75(14), Thm. 4 for the lifted input-space form). What it does *not*
prove: the finite-window map at a given N (check it with :func:`liftedilc.certify` on the
lifted map of sampled members), members between parametric samples, FRF data between its
measured frequencies.

How the supremum is bounded (not estimated)
-------------------------------------------
Every factor is a two-sided trigonometric polynomial plus an l1 tail: FIR taps exactly,
a stable realization by its first ``n`` Markov parameters plus the bound on
``sum_{k>=n} |C A^k B|`` of :func:`liftedilc.certification.realization_tail_bound`.
Products are convolutions of coefficients (tails combine as
``t_ab <= t_a (|b|_1 + t_b) + t_b |a|_1``). On ``M`` equispaced frequencies (FFT) each
polynomial ``p`` is bounded on every cell ``|w - w_i| <= pi/M`` by the package's one
sup-on-a-grid engine, :func:`liftedilc.certification.symbol.symbol_cell_bounds` (the
smaller of a linear model in ``p`` with the ``p''`` remainder and the second-order Taylor
model of ``|p|^2``; ``p, p', p''`` by one FFT, their rounding by Higham (2002), Thm. 24.2),
plus the tail. The product of these per-cell bounds bounds ``f_m`` on the whole cell, so
the maximum over cells and members bounds the supremum; the grid is doubled until the bound
exceeds the grid maximum by at most ``grid_rtol`` (relative), or ``max_grid`` is reached
(still a bound, only looser). A weight given as a table is taken as an envelope (the larger
neighbour between table points).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from liftedilc._forking import can_fork, forked
from liftedilc.certification.symbol import symbol_samples
from liftedilc.robust_factors import (  # noqa: F401  (re-exported: the public names)
    _FACTOR_CACHE,
    EPS,
    ROBUST_MARKOV_ROUNDING_FACTOR,
    ROBUST_ROUNDING_FACTOR,
    ROBUST_TAIL_RTOL,
    Factor,
    cell_bounds,
    factor,
    multiply,
    one_minus,
)
from liftedilc.robust_members import _shifted
from liftedilc.robust_members import member_set as _members
from liftedilc.uncertainty import FRFData, MultiplicativeWeight, shared_envelope

#: The grid is doubled until the bound exceeds the grid maximum by at most this fraction
#: (the reported bound is then within it of the supremum); pass/fail questions (margins,
#: synthesis checks) stop refining as soon as they are decided.
ROBUST_GRID_RTOL = 1e-5

#: Largest FFT grid of the robust bound (capped: still a bound, looser).
ROBUST_MAX_GRID = 2**21

#: Refine only the undecided cells (direct evaluation, ``3 n`` work per cell for ``n``
#: taps) instead of the whole grid (an FFT of ``M`` points) when that is at most this
#: many times ``M``.
LOCAL_REFINE_FACTOR = 8

#: Largest delay tried when computing the delay margin (samples).
DELAY_MARGIN_MAX = 64


# -----------------------------------------------------------------------------------------
# the condition on one member
# -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MemberBound:
    """Bound of ``f_m`` for one exactly checked member.

    Parameters
    ----------
    label : str
        The member (``"nominal"``, a parametric label, ``", delay d"`` appended for an
        extra input delay of ``d`` samples).
    upper : float
        Rigorous upper bound of ``sup_w f_m(w)``.
    grid_max : float
        Largest value of ``f_m`` on the FFT grid (a lower bound of the supremum).
    omega_peak : float
        Frequency in rad/sample where the bound is attained.
    grid_size : int
        Number of points of the finest full FFT grid used.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.robust import robust_condition
    >>> G = ct.tf([0.5], [1, -0.5], 1.0)
    >>> m = robust_condition(G, 1.0, ([0.5], 0), margins=False).worst
    >>> m.label, m.grid_max <= m.upper, round(m.upper, 4)
    ('nominal', True, 0.8333)
    """

    label: str
    upper: float
    grid_max: float
    omega_peak: float
    grid_size: int


class _Grid:
    """``Q`` and ``P = Q G L`` (and ``P W``) on one set of cells, shared by every gain and delay.

    ``Q (1 - k z^-d G L) = Q - k z^-d P``: with ``phi = e^{-jwd}`` its samples ``f, f',
    f''`` at the cells are ``v_Q - k phi v_P``, ``v_Q' - k phi (v_P' - j d v_P)`` and ``v_Q''
    - k phi (v_P'' - 2 j d v_P' - d^2 v_P)``, so one evaluation of each factor serves every
    delay ``d`` and plant gain ``k``; the combination's cell bounds are the package's one
    engine's (:func:`~liftedilc.certification.symbol.symbol_cell_bounds` with these samples
    and the combined taps' derivative bounds). The cells: the FFT grid of ``M`` points
    (``idx`` ``None``), or only the points ``2 pi idx / M`` of it (direct evaluation: a
    local refinement keeps the few cells whose bound is not yet decided).
    """

    def __init__(self, q: Factor, P: Factor, w, M: int, shared: dict | None = None,
                 radius=None, ql: Factor | None = None, *, idx: np.ndarray | None = None,
                 p2: Factor | None = None):
        self.M, self.q, self.P, self.w = M, q, P, w
        # What depends only on Q, the weight and M is the same for every member: ``shared``
        # (one dict per robust_condition call) keeps it (never for a local refinement).
        shared = {} if shared is None or idx is not None else shared
        self.shared, self.points = shared, idx is not None
        h = math.pi / M
        if idx is None:
            if ("om", M) not in shared:
                shared[("om", M)] = 2 * np.pi * np.arange(M // 2 + 1) / M
            self.om = shared[("om", M)]
            self.where = {"M": M}
        else:
            self.om = 2 * np.pi * idx / M
            # Rounded centres: the radius widened so that the cells cover their intervals.
            self.where = {"centres": self.om, "radius": h * (1 + 4 * EPS) + 4 * EPS * np.pi}
        if ("q", M) not in shared:
            shared[("q", M)] = self._samples(q)
        self.sq = shared[("q", M)]
        self.sp = self._samples(P)
        self.p_l1 = P.l1
        if ("|q|", M) not in shared:
            shared[("|q|", M)] = tuple(float(np.max(np.abs(x))) for x in self.sq[0])
        self.aq = shared[("|q|", M)]
        self.avp = np.abs(self.sp[0][0])
        self.ap = (float(self.avp.max()),) + tuple(float(np.max(np.abs(x)))
                                                   for x in self.sp[0][1:])
        self.u2, self.g2 = 0.0, 0.0
        if isinstance(w, Factor):
            self.u2, self.g2 = cell_bounds(multiply(P, w) if p2 is None else p2, **self.where)
        elif w is not None:  # a table envelope
            up, _ = cell_bounds(P, **self.where, samples=_shaped(self.sp))
            if self.points:
                env, env0 = w.envelope(self.om - h, self.om + h), w.envelope(self.om, self.om)
            else:
                # Keyed by the table: members may have their own disks (sensor-gain cells).
                key = ("w", M, id(w))
                if key not in shared:
                    shared[key] = (
                        shared_envelope(w, self.om - h, self.om + h, shared, ("cells", M)),
                        shared_envelope(w, self.om, self.om, shared, ("points", M)), w)
                env, env0 = shared[key][:2]
            self.u2, self.g2 = up * env, self.avp * env0
        self.u3, self.g3 = 0.0, 0.0
        if radius is not None:
            # An additive disk |g - g_m| <= r (a covered parameter cell): |Q L| r.
            if ("ql", M) not in shared:
                shared[("ql", M)] = cell_bounds(ql, **self.where)
            u3, g3 = shared[("ql", M)]
            if self.points:
                env, env0 = (radius.envelope(self.om - h, self.om + h),
                             radius.envelope(self.om, self.om))
            else:
                env = shared_envelope(radius, self.om - h, self.om + h, shared, ("cells", M))
                env0 = shared_envelope(radius, self.om, self.om, shared, ("points", M))
            self.u3, self.g3 = u3 * env, g3 * env0

    def _samples(self, f: Factor):
        """``(f, f', f'')`` (flat) and their error bounds at the cells' centres."""
        P, errs = symbol_samples(f.c, self.where.get("M"), centres=self.where.get("centres"),
                                 lead=f.lead)
        return tuple(X[:, 0, 0] for X in P), errs

    def _phase(self, d: int) -> np.ndarray:
        key = ("phase", self.M, d)
        if key not in self.shared:
            self.shared[key] = np.exp(-1j * self.om * d)
        return self.shared[key]

    def bound(self, gain: float, delay: int) -> tuple[float, float, float]:
        """``(upper, grid max, w at the upper)`` of ``f`` for plant gain and extra delay."""
        f_up, f_grid = self.arrays(gain, delay)
        i = int(np.argmax(f_up))
        return float(f_up[i]), float(f_grid.max()), float(self.om[i])

    def arrays(self, gain: float, delay: int) -> tuple[np.ndarray, np.ndarray]:
        """Per cell: the bound of ``f`` on the cell and ``f`` at its centre."""
        k, d = abs(gain), delay
        (q0, q1, q2), eq = self.sq
        (p0, p1, p2), ep = self.sp
        a0, a1, a2 = self.ap
        s = (a0, a1 + d * a0, a2 + 2 * d * a1 + d * d * a0)
        if d:
            a = gain * self._phase(d)
            r1, r2 = p1 - 1j * d * p0, p2 - 2j * d * p1 - (d * d) * p0
        else:
            a, r1, r2 = gain, p1, p2
        # Errors (one bound for every cell): of the samples (P's combined as its derivatives
        # combine), of the phase factor (argument w d and exp, within (4 pi d + 16) u) and of
        # the few flops, with the largest |Q^(m)|, |P^(m)| on the cells.
        c = (2 * math.pi * d + 8.0) * EPS + 16 * EPS
        e_p = (ep[0], ep[1] + d * ep[0], ep[2] + 2 * d * ep[1] + d * d * ep[0])
        vals = (q0 - a * p0, q1 - a * r1, q2 - a * r2)
        errs = tuple(eq[m] + k * e_p[m] + c * (self.aq[m] + k * s[m]) for m in range(3))
        # The combined taps give the derivative bounds; their rounding (l1 <= dc) is a tail.
        comb = _subtract(self.q, self.P.scaled(gain).delayed(d))
        sigma = float(max(comb.lead, comb.c.size - 1 - comb.lead, 1))
        dc = EPS * (comb.l1 + k * self.p_l1)
        errs = tuple(e + dc * sigma**m for m, e in enumerate(errs))
        # A cell whose bound is below the largest value of f on the grid is neither the
        # largest nor undecided: the engine's second model is formed only above that floor.
        f_grid = np.abs(vals[0])
        extra = k * (self.u2 + self.u3) if k else 0.0
        if k:
            f_grid += k * (self.g2 + self.g3)
        floor = float(f_grid.max()) - extra - (self.q.tail + k * self.P.tail)
        f_up = cell_bounds(Factor(comb.c, comb.lead, dc), **self.where,
                           samples=_shaped((vals, errs)), floor=floor)[0]
        f_up += self.q.tail + k * self.P.tail
        if k:
            f_up += extra
        return f_up, f_grid


def _shaped(samples):
    """Flat samples as the engine's ``(K, 1, 1)`` stacks."""
    vals, errs = samples
    return tuple(v[:, None, None] for v in vals), errs


def _subtract(a: Factor, b: Factor) -> Factor:
    """``a - b`` (exact): coefficients aligned on the larger lead."""
    lead = max(a.lead, b.lead)
    n = max(a.c.size - a.lead, b.c.size - b.lead) + lead
    c = np.zeros(n)
    c[lead - a.lead: lead - a.lead + a.c.size] += a.c
    c[lead - b.lead: lead - b.lead + b.c.size] -= b.c
    return Factor(c, lead, a.tail + b.tail)


def _grid_for(factors, max_grid: int) -> int:
    """The starting grid: a power of two, at least 2 points per tap (refined if needed)."""
    return _grid_of_taps(max(f.c.size for f in factors), max_grid)


def _grid_of_taps(n: int, max_grid: int) -> int:
    """:func:`_grid_for` of factors whose longest has ``n`` taps."""
    return min(1 << max(10, int(math.ceil(math.log2(2 * n)))), max_grid)


def _first_grid(q: Factor, P: Factor | int, w, max_grid: int, start: int) -> int:
    """A member's first FFT grid: enough for its taps, at least ``start`` (the grid the
    previous member began on: any grid gives a valid bound, and starting there skips the
    coarser ones that would only be refined). ``P``: the factor ``q g l``, or its number
    of taps (what the grid depends on)."""
    n = max(q.c.size, P if isinstance(P, int) else P.c.size,
            w.c.size if isinstance(w, Factor) else 0)
    return min(max(_grid_of_taps(n, max_grid), int(start)), max_grid)


class _Refiner:
    """Bounds of ``f`` for any (gain, delay) of one member, grids doubled on demand."""

    def __init__(self, q: Factor, g: Factor, lf: Factor, w, grid_rtol: float, max_grid: int,
                 *, start: int = 0, shared: dict | None = None, radius=None,
                 ql: Factor | None = None):
        self.q, self.w, self.rtol = q, w, grid_rtol
        self.radius, self.ql = radius, ql
        self.shared = shared
        self.P = multiply(q, multiply(g, lf))
        self.M0 = _first_grid(q, self.P, w, max_grid, start)
        for t in (w, radius):
            if isinstance(t, MultiplicativeWeight):
                # A table asserts nothing finer than its points (the envelope steps there):
                # beyond 16 cells per table point the bound cannot approach the grid max.
                max_grid = min(max_grid, max(self.M0, 1 << int(math.ceil(
                    math.log2(16 * t.weight[0].size)))))
        self.max_grid = max_grid
        self.grids: dict = {}
        self.full_grids: list = []
        self._p2 = multiply(self.P, w) if isinstance(w, Factor) else None

    def _grid(self, M: int, delay: int) -> _Grid:
        if M not in self.grids:
            self.grids[M] = _Grid(self.q, self.P, self.w, M, self.shared, self.radius,
                                  self.ql, p2=self._p2)
        return self.grids[M]

    def bound(self, label: str, gain: float = 1.0, delay: int = 0, *,
              decide: float | None = None) -> MemberBound:
        """Double the grid until the bound is within ``grid_rtol`` of the grid maximum.

        With ``decide`` (a level, 1 for monotonic convergence) refinement also stops as soon
        as the question "is the supremum below ``decide``?" is answered: the bound is below
        it (proven), or a grid value is at or above it (refuted up to rounding).
        """
        M = self.M0
        while True:
            grid = self._grid(M, delay)
            M = grid.M
            self.full_grids.append(M)
            f_up, f_grid = grid.arrays(gain, delay)
            up, gmax = float(f_up.max()), float(f_grid.max())
            if self._decided(up, gmax, decide) or M >= self.max_grid:
                i = int(np.argmax(f_up))
                return MemberBound(label, up, gmax, float(grid.om[i]), M)
            hot = self._hot(f_up, gmax, decide)
            if 3 * hot.size * self.P.c.size <= LOCAL_REFINE_FACTOR * M:
                return self._local(label, gain, delay, decide, grid, f_up, gmax, hot)
            M *= 2

    def _decided(self, up: float, gmax: float, decide: float | None) -> bool:
        return up - gmax <= self.rtol * max(up, 1e-300) or (
            decide is not None and (up < decide or gmax >= decide))

    def _hot(self, f_up: np.ndarray, gmax: float, decide: float | None) -> np.ndarray:
        """Cells still undecided: bound above ``gmax / (1 - rtol)`` (and not below ``decide``)."""
        hot = f_up > gmax / (1.0 - self.rtol)
        if decide is not None:
            hot &= f_up >= decide
        return np.flatnonzero(hot)

    def _local(self, label, gain, delay, decide, grid, f_up, gmax, hot) -> MemberBound:
        """Halve only the undecided cells (the bound of each cell is kept until refined).

        Cell ``i`` of the grid of size ``M`` is covered by cells ``2i - 1, 2i, 2i + 1`` of
        the grid of size ``2M`` (indices clipped to ``[0, M]``: ``f`` is even in ``w``).
        The bound is the maximum over the cells kept at every level and the last ones.
        """
        M, fu, om, sel = grid.M, f_up, grid.om, hot
        kept = _peak(fu, om, np.delete(np.arange(fu.size), sel))
        while M < self.max_grid and hot.size:
            idx = np.unique(np.clip(np.concatenate([2 * hot - 1, 2 * hot, 2 * hot + 1]),
                                    0, M))
            M *= 2
            pts = _Grid(self.q, self.P, self.w, M, None, self.radius, self.ql, idx=idx,
                        p2=self._p2)
            (fu, fg), om = pts.arrays(gain, delay), pts.om
            gmax = max(gmax, float(fg.max()))
            sel = self._hot(fu, gmax, decide)
            kept = max(kept, _peak(fu, om, np.delete(np.arange(fu.size), sel)))
            hot = idx[sel]
            if self._decided(max(kept[0], float(fu.max())), gmax, decide):
                break
        kept = max(kept, _peak(fu, om, sel))
        return MemberBound(label, kept[0], gmax, kept[1], M)


def _peak(f: np.ndarray, om: np.ndarray, sel: np.ndarray) -> tuple[float, float]:
    """``(max f[sel], w there)``; ``(-inf, 0)`` for an empty selection."""
    if sel.size == 0:
        return (-math.inf, 0.0)
    j = sel[int(np.argmax(f[sel]))]
    return (float(f[j]), float(om[j]))


# -----------------------------------------------------------------------------------------
# public API
# -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RobustCheck:
    """Result of :func:`robust_condition`.

    ``upper`` bounds ``sup_w max_m f_m(w)`` rigorously (see the module docs); ``holds`` is
    ``upper < 1`` (and the FRF maximum below 1 when FRF data is given). ``members`` lists
    each exactly checked member's bound; ``frf`` the values at measured frequencies (no
    claim between them); ``method`` says how it was obtained. Iterating gives
    ``(holds, upper, worst)``.

    Parameters
    ----------
    upper : float
        Rigorous upper bound of ``sup_w max_m f_m(w)`` over the members.
    worst : MemberBound
        The member with the largest bound.
    members : tuple of MemberBound
        Every exactly checked member (and delay).
    frf : dict or None
        ``{"max", "omega_peak", "points", "note"}`` at the measured frequencies of FRF
        data, ``None`` without FRF data.
    uncertainty : tuple
        The uncertainty models checked.
    method : str
        How the bound was obtained.
    margins : dict, optional
        :func:`compute_margins` of the nominal plant (empty when not computed).

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.robust import robust_condition
    >>> G = ct.tf([0.5], [1, -0.5], 1.0)
    >>> holds, upper, worst = robust_condition(G, 1.0, ([0.5], 0), margins=False)
    >>> holds, round(upper, 4), worst.label
    (True, 0.8333, 'nominal')
    """

    upper: float
    worst: MemberBound
    members: tuple
    frf: dict | None
    uncertainty: tuple
    method: str
    margins: dict = field(default_factory=dict)

    @property
    def holds(self) -> bool:
        frf_ok = self.frf is None or self.frf["max"] < 1.0
        return bool(self.upper < 1.0 and frf_ok)

    def __iter__(self):
        return iter((self.holds, self.upper, self.worst))

    def to_dict(self) -> dict:
        return {"holds": self.holds, "upper": self.upper,
                "worst": {"label": self.worst.label, "upper": self.worst.upper,
                          "grid_max": self.worst.grid_max,
                          "omega_peak": self.worst.omega_peak},
                "members": [{"label": m.label, "upper": m.upper, "grid_max": m.grid_max,
                             "omega_peak": m.omega_peak, "grid_size": m.grid_size}
                            for m in self.members],
                "frf": self.frf, "uncertainty": [u.record() for u in self.uncertainty],
                "margins": self.margins, "method": self.method}


def robust_condition(plant, Q, L, uncertainty=(), *, dt: float | None = None,
                     grid_rtol: float = ROBUST_GRID_RTOL, max_grid: int = ROBUST_MAX_GRID,
                     margins: bool = True, decide: bool = False,
                     members=None) -> RobustCheck:
    """Bound ``sup_w |Q| (|1 - G_m L| + |G_m L W|)`` over an uncertainty model.

    Parameters
    ----------
    plant : control system or Realization
        Nominal plant, discrete (or continuous with ``dt``, ZOH), **stable** (apply ILC to a
        stabilized loop). It is shifted by its relative degree ``r`` as :func:`~liftedilc.lift`
        does (``g_k = h_{r+k}``: the map from the input window to the error window); every
        parametric member and the FRF data get the same shift, so that a member's extra
        delay stays. A :class:`~liftedilc.operators.Realization` is taken as already shifted.
    Q : FIR ``(taps, lead)``, number or stable system
        The Q-filter (``1`` for none).
    L : FIR ``(taps, lead)``
        The learning filter.
    uncertainty : sequence
        :class:`~liftedilc.uncertainty.InputDelay`,
        :class:`~liftedilc.uncertainty.MultiplicativeWeight`,
        :class:`~liftedilc.uncertainty.ParametricSet`, :class:`~liftedilc.uncertainty.FRFData`,
        :class:`~liftedilc.uncertainty.SensorGain`, and
        :class:`~liftedilc.flexible_mode.ModeLoop` (a flexible mode anywhere in a band at a
        loop, proven over every mode of its set by
        :func:`~liftedilc.flexible_mode.mode_condition` with every input delay; its member's
        grid value is the set's centre mode's).
    margins : bool
        Also compute the delay margin (samples), the gain margin and the robust margin
        (nominal plant, no weight; see :func:`compute_margins`).
    decide : bool
        Stop refining each member's grid as soon as its bound is below 1 (or a grid value
        reaches 1): the verdict is the same, the bound less tight, the check faster.
    dt : float, optional
        Sample time in seconds for continuous systems (ZOH); keyword-only.
    grid_rtol : float, optional
        Stop doubling the grid when the bound is within this fraction of the grid maximum
        (default :data:`ROBUST_GRID_RTOL`).
    max_grid : int, optional
        Largest FFT grid (default :data:`ROBUST_MAX_GRID`; at the cap the bound is still a
        bound, only looser).
    members : MemberSet, optional
        :func:`liftedilc.robust_members.member_set` of ``plant`` and ``uncertainty`` (the
        flexible-mode sets left out) when the caller has it already (a synthesis builds it
        once for its SOCPs); built here otherwise.

    Returns
    -------
    RobustCheck
        The bound, the worst member, every member's bound, FRF values and margins.

    Raises
    ------
    UnstableLoopError
        The plant (or a member, ``Q`` or a weight system) is not stable.
    SampleTimeError
        A continuous-time system without ``dt``.
    SystemTypeError
        An uncertainty entry that is not one of the models above.

    Examples
    --------
    A P-type law ``L = 0.5`` on ``G(z) = 0.5/(z - 0.5)``, lifted ``g(z) = z G(z) =
    0.5/(1 - 0.5 z^-1)``: ``|1 - L g|`` stays below 0.834, but one sample of unknown delay
    makes it ``1 + 0.25/1.5 = 1.1667`` at Nyquist:

    >>> import control as ct
    >>> from liftedilc.robust import robust_condition
    >>> from liftedilc.uncertainty import InputDelay
    >>> G = ct.tf([0.5], [1, -0.5], 1.0)
    >>> chk = robust_condition(G, 1.0, ([0.5], 0), [InputDelay(1)], margins=False)
    >>> chk.holds, round(chk.upper, 4), chk.worst.label
    (False, 1.1667, 'nominal, delay 1')
    """
    if not isinstance(uncertainty, (list, tuple)):
        uncertainty = (uncertainty,)
    modes = [u for u in uncertainty if getattr(u, "kind", None) == "flexible_mode"]
    ms = members if members is not None else _members(
        plant, tuple(u for u in uncertainty if u not in modes), dt=dt)
    plants, delays, weight, frf, shift = ms
    qf = factor(Q, dt=dt)
    lf = factor(L, dt=dt)
    wf = _weight_factor(weight)
    ql = multiply(qf, lf) if any(r is not None for r in ms.radii) else None
    rows = _Rows(qf, lf, weight, wf, ql, delays, dt, grid_rtol, max_grid,
                 1.0 if decide else None, list(zip(plants, ms.weights, ms.radii, strict=True)))
    members = rows.bounds() + [u.member(Q, L, delays, shift, dt=dt) for u in modes]
    worst = max(members, key=lambda m: m.upper)
    frf_res = _frf_values(frf, qf, lf, weight, wf, shift) if frf is not None else None
    method = (f"rigorous bound on {len(members)} exactly checked member(s) (Taylor cell "
              "bound on FFT grids, l1 tails of truncated impulse responses, FFT rounding)")
    if weight is not None:
        method += ", multiplicative disk " + ("(table envelope)" if weight.is_table
                                              else "(weight system)")
    res = RobustCheck(worst.upper, worst, tuple(members), frf_res, tuple(uncertainty), method)
    if margins:
        object.__setattr__(res, "margins", compute_margins(plants[0][1], Q, L, dt=dt,
                                                           grid_rtol=grid_rtol,
                                                           max_grid=max_grid))
    return res


#: Processes that bound the members of a large set at once (the caller the first plants, a
#: forked worker the rest, :data:`ROBUST_SPLIT`; the numbers are the serial loop's bit for
#: bit). 1: one after the other.
ROBUST_PROCESSES = 2

#: Exactly checked members (plants x delays) from which the set is split between two
#: processes (below it the fork costs more than it saves).
ROBUST_FORK_MEMBERS = 200

#: Share of the plants the caller bounds (the first ones); the worker the rest. Not half:
#: later members start on the running maximum of the grids, so they cost more, and the
#: worker first rebuilds the first plants' factors to find its start grid. Measured on the
#: bearing's 884 plants (1768 members; serial 10.6 s): 0.5 gave 4.0 s here against 1.2 +
#: 6.5 s there; 0.75 gives 6.2 s against 1.1 + 4.3 s.
ROBUST_SPLIT = 0.75


@dataclass
class _Rows:
    """The plants of a member set and what bounds them (:func:`robust_condition`)."""

    q: Factor
    lf: Factor
    weight: object
    wf: object
    ql: Factor | None
    delays: tuple
    dt: float | None
    grid_rtol: float
    max_grid: int
    decide: float | None
    rows: list

    def _weight(self, w_m):
        return self.wf if w_m is self.weight else _weight_factor(w_m)

    def run(self, rows: list, start: int, shared: dict) -> tuple[list, int]:
        """Every member of ``rows`` (each plant with every delay) bounded in order; the
        grid the next plant starts on."""
        out = []
        for (label, p), w_m, r_m in rows:
            ref = _Refiner(self.q, factor(p, dt=self.dt), self.lf, self._weight(w_m),
                           self.grid_rtol, self.max_grid, start=start, shared=shared,
                           radius=r_m, ql=self.ql)
            for d in self.delays:
                lab = label if len(self.delays) == 1 else f"{label}, delay {d}"
                out.append(ref.bound(lab, 1.0, d, decide=self.decide))
            # Its first full FFT grid (a member's grids only double from there).
            start = min(ref.full_grids)
        return out, start

    def start_after(self, rows: list) -> int:
        """The grid :meth:`run` reaches after ``rows`` without bounding them: a running
        maximum of the members' first grids (:func:`_first_grid`)."""
        start = 0
        for (_, p), w_m, _ in rows:
            # The product's taps without the product: convolutions add lengths minus one.
            n = self.q.c.size + factor(p, dt=self.dt).c.size + self.lf.c.size - 2
            start = _first_grid(self.q, n, self._weight(w_m), self.max_grid, start)
        return start

    def bounds(self) -> list:
        """Every member's bound, in order. A large set is split (:data:`ROBUST_SPLIT`): the
        last plants in a forked worker, which first finds the grid the serial loop would
        start them on, so that its bounds are the serial loop's; a worker that fails is
        redone here (an error keeps its type)."""
        rows, shared = self.rows, {}
        half = min(max(int(ROBUST_SPLIT * len(rows)), 1), len(rows) - 1)
        if (len(rows) < 2 or len(rows) * len(self.delays) < ROBUST_FORK_MEMBERS
                or not can_fork(ROBUST_PROCESSES)):
            return self.run(rows, 0, shared)[0]
        late = forked(lambda: self.run(rows[half:], self.start_after(rows[:half]), {})[0])
        try:
            t0 = time.perf_counter()
            first, start = self.run(rows[:half], 0, shared)
            # About the work of this part (the split balances them): far longer means a
            # stuck worker.
            rest, late = late(timeout=3 * (time.perf_counter() - t0) + 60), None
        finally:
            if late is not None:
                late(cancel=True)
        if rest is None:
            rest = self.run(rows[half:], start, shared)[0]
        return first + rest


def _weight_factor(weight):
    """A table weight as it is, a weight system as its :class:`Factor`, ``None`` as ``None``."""
    if weight is None:
        return None
    return weight if weight.is_table else factor(weight.weight)


def _frf_values(frf: FRFData, qf: Factor, lf: Factor, weight, wf, shift: int) -> dict:
    om = frf.omega
    k_q = np.arange(qf.c.size) - qf.lead
    k_l = np.arange(lf.c.size) - lf.lead
    qv = np.exp(-1j * np.outer(om, k_q)) @ qf.c
    lv = np.exp(-1j * np.outer(om, k_l)) @ lf.c
    if weight is None:
        wv = np.zeros(om.size)
    elif weight.is_table:
        wv = weight.envelope(om, om)
    else:
        wv = np.abs(np.exp(-1j * np.outer(om, np.arange(wf.c.size))) @ wf.c) + wf.tail
    G, r = frf.response * np.exp(1j * om * shift), frf.radius   # z^r G, as lifted
    f = (np.abs(qv) + qf.tail) * (np.abs(1 - G * lv) + r * np.abs(lv)
                                  + (np.abs(G) + r) * np.abs(lv) * wv)
    i = int(np.argmax(f))
    return {"max": float(f[i]), "omega_peak": float(om[i]), "points": int(om.size),
            "note": "evaluated at the measured frequencies only"}


def compute_margins(plant, Q, L, *, dt: float | None = None,
                    grid_rtol: float = ROBUST_GRID_RTOL,
                    max_grid: int = ROBUST_MAX_GRID, max_delay: int = DELAY_MARGIN_MAX) -> dict:
    """Delay margin (samples), gain margin and robust margin of the nominal condition.

    * ``delay_margin``: the largest ``d`` such that ``sup |Q (1 - G z^-k L)| < 1`` is proven
      for every ``k = 0..d`` (``-1``: not even the nominal plant; capped at ``max_delay``);
    * ``gain_margin``: ``[k_lo, k_hi]``, an interval around 1 of plant gains ``k`` for which
      ``sup |Q (1 - k G L)| < 1`` is proven (bisection to 1e-4 relative; each test rigorous;
      the ends are proven gains, and so is every gain between them: the supremum is convex
      in ``k``). Where every gain passes, the end is the last one tried (``2^-20`` below,
      ``2^20`` above): ``k = 0`` itself never passes where ``|Q| = 1``;
    * ``robust_margin``: ``1 - sup |Q (1 - G L)|`` (upper bound), the distance to the
      boundary of monotonic convergence.

    Parameters
    ----------
    plant : control system or Realization
        Nominal plant, stable, shifted by its relative degree as in
        :func:`robust_condition`.
    Q : FIR ``(taps, lead)``, number or stable system
        The Q-filter (``1`` for none).
    L : FIR ``(taps, lead)``
        The learning filter.
    dt : float, optional
        Sample time in seconds for continuous systems (ZOH); keyword-only.
    grid_rtol, max_grid : float, int, optional
        Grid refinement as in :func:`robust_condition`.
    max_delay : int, optional
        Largest delay tried, in samples (default :data:`DELAY_MARGIN_MAX`).

    Returns
    -------
    dict
        ``robust_margin``, ``nominal_upper`` (the bound of ``sup |Q (1 - G L)|``),
        ``delay_margin`` (int) and ``gain_margin`` (``[k_lo, k_hi]``, proven gains; ``None``
        when the nominal plant fails).

    Raises
    ------
    UnstableLoopError
        The plant or ``Q`` is not stable.
    SampleTimeError
        A continuous-time system without ``dt``.

    Examples
    --------
    ``L = 0.5`` on the lifted ``g = 0.5/(1 - 0.5 z^-1)``, whose image is the circle of
    centre 2/3 and radius 1/3: ``|1 - 0.5 k g| < 1`` exactly for ``0 < k < 4``, the peak
    ``|1 - 0.5 g| = 5/6`` is at Nyquist, and one sample of delay fails:

    >>> import control as ct
    >>> from liftedilc.robust import compute_margins
    >>> m = compute_margins(ct.tf([0.5], [1, -0.5], 1.0), 1.0, ([0.5], 0))
    >>> round(m["robust_margin"], 4), m["delay_margin"]
    (0.1667, 0)
    >>> [float(f"{k:.4g}") for k in m["gain_margin"]]   # proven: 2^-20 .. 4 (1 - 1e-4)
    [9.537e-07, 4.0]
    """
    qf, lf = factor(Q, dt=dt), factor(L, dt=dt)
    g = factor(_shifted(plant, None, dt)[0])
    ref = _Refiner(qf, g, lf, None, grid_rtol, max_grid)

    def sup(gain: float = 1.0, delay: int = 0) -> float:
        return ref.bound("", gain, delay, decide=1.0).upper

    nominal = sup()
    out = {"robust_margin": 1.0 - nominal, "nominal_upper": nominal}
    d = -1
    while d < max_delay and sup(delay=d + 1) < 1.0:
        d += 1
    out["delay_margin"] = d
    if nominal >= 1.0:
        out["gain_margin"] = None
        return out

    def passes(gain: float) -> bool:
        return sup(gain=gain) < 1.0

    hi = 2.0
    while hi < 1e6 and passes(hi):
        hi *= 2
    lo = 0.5
    while lo > 1e-6 and passes(lo):
        lo /= 2
    out["gain_margin"] = [lo if passes(lo) else _bisect(passes, 1.0, lo),
                          hi if passes(hi) else _bisect(passes, 1.0, hi)]
    return out


def _bisect(passes, good: float, bad: float, rtol: float = 1e-4) -> float:
    """The passing end of a geometric bisection between ``good`` (passes) and ``bad``."""
    for _ in range(60):
        if max(good, bad) / min(good, bad) - 1 < rtol:
            break
        mid = math.sqrt(good * bad)
        if passes(mid):
            good = mid
        else:
            bad = mid
    return good


__all__ = ["ROBUST_TAIL_RTOL", "ROBUST_GRID_RTOL", "ROBUST_MAX_GRID", "ROBUST_ROUNDING_FACTOR",
           "ROBUST_MARKOV_ROUNDING_FACTOR", "DELAY_MARGIN_MAX", "Factor", "factor", "multiply",
           "one_minus", "MemberBound", "RobustCheck", "robust_condition", "compute_margins"]
