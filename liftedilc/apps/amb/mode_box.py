r"""A flexible rotor mode **together with** the bearing's continuous box, proven as a whole.

The question: ``sup_w |Q| |1 - z^-d g_{x,theta} L| < 1`` for every bearing ``x`` of the box
(mass, R, sensor gain; each amplifier option and loop delay) **and** every mode ``theta``
of a :class:`~liftedilc.flexible_mode.FlexibleMode` set at once. Two rigorous steps
(``docs/theory/parameter-boxes.md``, "The mode together with the box"):

1. **Vertices, exactly in the mode.** At every grid vertex ``v`` of the box,
   :func:`~liftedilc.flexible_mode.mode_condition` bounds the factor over every mode per FFT
   cell (``U_v``): the vertex loop is exact, the mode is the Moebius argument.
2. **Between the vertices, by convexity.** For a fixed mode, frequency and ILC delay the
   factor ``|Q| |1 - z^{r-d} L T|`` is a convex function of ``T``, so at a point ``x`` of a
   cell, with ``I(x) = sum_v lambda_v(x) T_v`` the multilinear interpolant of the vertex
   loops (``lambda_v >= 0``, summing to 1),

   .. math:: f(x) \le \max_v U_v + |Q L| \, E_2, \quad
             |T_{x,\theta} - I(x)| \le E_2 = \sum_j \frac{h_j^2}{8}
             \sup |\partial_j^2 T_{x,\theta}| ,

   the bound of multilinear interpolation. The second partials follow from ``L = k K
   z^-d P_d^theta`` (``|d^2 T| <= |S||V| k |d^2 P_d| + 2 |S||V|^2 k^2 |d P_d|^2``; the
   sensor gain ``2 |S||T|^2 / k^2``) with every factor bounded over the cell **and** the
   mode set: ``P_d^theta = P_d + A_0 eta + eps``, so ``|d_j P_d^theta| <= |d_j P_d| (1 +
   max|eta| + e_alias)`` (the alias sum of :func:`~liftedilc.parameter_box.zoh_partials`
   holds ``|d_j A_0|`` as its ``k = 0`` term, and ``|eta(nu_k)| <= e_alias = |p| w_max^2 /
   ((pi/T)^2 - w_max^2)`` for ``k != 0``), and ``|S_theta| <= |S_c| w``, ``|V_theta| <=
   |V_c| w`` from :func:`~liftedilc.flexible_mode.mode_loop_bounds` at the cell centre,
   which also proves every member of the cell, with every mode, stable. The unmodelled lag
   adds its disk ``|T||S| w_lag / (1 - |T| w_lag)`` as in the box without the mode.

Nothing is sampled: every bearing of the box with every mode of the set is covered.
``tests/test_mode_box.py`` checks the bound against exact moded loops at points inside the
cells (python-control), finer than the grid.
"""

from __future__ import annotations

import functools
import inspect
import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from liftedilc._forking import Pending, can_fork, forked
from liftedilc._validate import as_int
from liftedilc.errors import UnstableLoopError
from liftedilc.flexible_mode import (
    MODE_CELL_HZ,
    FlexibleMode,
    mode_condition,
    mode_loop_bounds,
)
from liftedilc.parameter_box import magnitude_cells, zoh_partials
from liftedilc.robust_factors import factor, multiply, one_minus
from liftedilc.robust_members import _shifted

from .box import BOX_CELLS, SENSOR_RANGE, _edges, bearing_family, mode_plant
from .design import AMB_DT, amb_feedback
from .model import AMB_DEFAULT, AMBParameters
from .robust import (
    AMPLIFIER_HZ,
    ILC_DELAY,
    LOOP_DELAY,
    MASS_RANGE,
    RESISTANCE_RANGE,
    UNMODELLED_LAG_HZ,
    bearing_loop,
    lag_weight,
)

#: FFT grid of the mode x box proof (cells of ``1/(grid dt)`` Hz: 1.5 Hz at 10 us, narrow
#: against ``zeta f_n`` = 5.5 Hz of the acceptance's mode; the vertex bounds move by < 0.5 %
#: from ``2**16`` to ``2**17`` on the bearing's corners).
MODE_BOX_GRID = 2**16


#: Processes that prove the amplifier options of the box at once (the options share no
#: work: each is its own plant family). 2 halves the wall time on two cores; 1 proves them
#: one after the other. Only with the ``fork`` start method and at least two CPUs; the
#: numbers are the same either way (the same code on the same inputs).
MODE_BOX_PROCESSES = 2


def _forked(fn: Callable) -> Callable:
    """:func:`~liftedilc._forking.forked` with ``_Regrid`` raised again in the caller."""
    return forked(fn, reraise=(_Regrid,))


def _parallel_options() -> bool:
    return can_fork(MODE_BOX_PROCESSES)


@dataclass(frozen=True)
class ModeBoxProof:
    """The mode set together with the box: ``upper`` bounds the factor over every bearing
    of the box, every mode, every frequency and ILC delay (``holds``: ``upper < 1`` and
    nothing refused).

    Parameters
    ----------
    upper : float
        The rigorous bound (``inf`` when refused).
    worst : str
        Where it is reached (the cell, the frequency, and the largest vertex bound there).
    refused : tuple of str
        Vertices or cells with no stability proof for every mode (nothing certified).
    vertices, cells : int
        Vertex loops proven in the mode, and the cells that cover the box (after the splits
        of the cells whose bound reached ``refine``).
    seconds : float
        Wall time [s].
    vertex_upper : float
        The largest vertex bound (step 1 alone: what the interpolation term adds to it is
        ``upper - vertex_upper`` at most).
    mode : FlexibleMode or None
        The mode set.
    options : dict
        Per amplifier option and loop delay (a label): its bound.
    cell_upper : ndarray, optional
        Per FFT cell ``|w - w_i| <= pi/grid`` (``i = 0 .. grid/2``): the bound over the
        cell, every bearing, mode and ILC delay.

    Examples
    --------
    >>> from liftedilc.apps.amb.mode_box import ModeBoxProof
    >>> ModeBoxProof(0.97, "cell ...", (), 16, 6, 12.0, 0.93).holds
    True
    """

    upper: float
    worst: str
    refused: tuple
    vertices: int
    cells: int
    seconds: float
    vertex_upper: float = math.nan
    mode: FlexibleMode | None = None
    options: dict = field(default_factory=dict)
    cell_upper: np.ndarray | None = None

    @property
    def holds(self) -> bool:
        return bool(self.upper < 1.0 and not self.refused)

    def to_dict(self) -> dict:
        return {"holds": self.holds, "upper": self.upper, "worst": self.worst,
                "refused": list(self.refused), "vertices": self.vertices,
                "cells": self.cells, "seconds": self.seconds,
                "vertex_upper": self.vertex_upper, "options": dict(self.options),
                "mode": None if self.mode is None else self.mode.record()}


def _deviation(params, amp, lo, hi, ks) -> tuple[np.ndarray, np.ndarray, tuple]:
    """Coefficient deviations of ``k N``, ``D`` over a cell's vertices from its centre
    (exact: the coefficients are multilinear in mass, R and the sensor gain) and the
    centre plant."""
    (m0, r0), (m1, r1) = lo, hi
    centre = mode_plant(params, amp, 0.5 * (m0 + m1), 0.5 * (r0 + r1), 0.5 * sum(ks))
    dn, dd = np.zeros(centre[0].size), np.zeros(centre[1].size)
    for m, r, k in itertools.product((m0, m1), (r0, r1), ks):
        n, d = mode_plant(params, amp, m, r, k)
        dn, dd = np.maximum(dn, np.abs(n - centre[0])), np.maximum(dd, np.abs(d - centre[1]))
    return dn, dd, centre


def _loop_at(params, dt, fb, amp, delay, m, r, k) -> Callable:
    @functools.lru_cache(maxsize=2)                  # the rigid loop is asked for twice
    def loop_at(mode):
        lp = bearing_loop(m, r, amp, delay, params=params, dt=dt, feedback=fb,
                          sensor_gain=k, mode=mode)
        return lp.setpoint_to_x, lp.setpoint_to_voltage
    return loop_at


def _cell_e2(box, parts, b, loop_c, mode, lag, dt, M) -> tuple:
    """``E_2``'s mass, R and sensor terms and the lag disk of one cell ``box = ((m0, m1),
    (r0, r1), (s0, s1))`` over every mode, per FFT cell (module docs, step 2); their sum
    is the cell's radius."""
    (m0, m1), (r0, r1), (s0, s1) = box
    (dm1, dm2), (dr1, dr2) = parts
    T_c, V_c = (factor(x) for x in loop_c)
    Tu, Su, Vu = (magnitude_cells(x, M) for x in (T_c, one_minus(T_c), V_c))
    S, V = Su * b.w_upper, Vu * b.w_upper
    T = Tu + Su * b.one_minus_w_upper                      # T_theta = T_c + S_c (1 - w)
    w_max = 2 * math.pi * mode.band_hz[1]
    e_alias = max(abs(p) for p in mode.participation) * w_max**2 / (
        (math.pi / dt) ** 2 - w_max**2)
    grow = 1 + b.eta_upper + e_alias                        # |d P_d^theta| / |d P_d|
    terms = [(m1 - m0) ** 2 / 8 * grow * (S * V * s1 * dm2 + 2 * S * V**2 * s1**2 * grow
                                          * dm1**2),
             (r1 - r0) ** 2 / 8 * grow * (S * V * s1 * dr2 + 2 * S * V**2 * s1**2 * grow
                                          * dr1**2),
             (s1 - s0) ** 2 / 8 * (2 * S * T**2 / s0**2)]
    if lag is None:
        return (*terms, np.zeros_like(S))
    tw = T * lag
    if np.any(tw >= 1.0):
        raise UnstableLoopError(f"{b.label}: |T| w reaches {tw.max():.4g} >= 1 with the mode: "
                                "no small-gain proof for the unmodelled lag")
    return (*terms, T * S * lag / (1.0 - tw))


class _Regrid(Exception):
    """The law's taps need a finer grid than asked (``mode_condition`` doubled it)."""

    def __init__(self, grid: int):
        super().__init__(grid)
        self.grid = grid


#: A cell whose bound reaches this is split (mass and sensor gain halved, R too when its
#: interpolation share is not small) up to :data:`MODE_BOX_DEPTH` times: the interpolation
#: term shrinks as the cell width squared and the cell's loop bounds approach the vertices'.
MODE_BOX_REFINE = 1.0
MODE_BOX_DEPTH = 3


#: (mass, R) cells whose ZOH partials are kept (every sensor cell and loop delay of one
#: amplifier option uses them; the cells are visited depth first, so few are live).
_PARTIALS_KEPT = 32


class _Option:
    """One amplifier option and loop delay: its vertex bounds and the leaves found so far."""

    def __init__(self, M: int, opt: str):
        self.opt, self.U, self.refused, self.leaves, self.at_vertex = opt, {}, [], 0, False
        self.total, self.best, self.worst = np.full(M // 2 + 1, -math.inf), -math.inf, ""

    def result(self) -> tuple:
        if self.at_vertex:                           # refused at a vertex: no cells
            return None, "", -math.inf, self.refused, (len(self.U), 0)
        vmax = max(float(u.max()) for u in self.U.values())
        return self.total, self.worst, vmax, self.refused, (len(self.U), self.leaves)


def _amplifier(Q, L, mode, edges, amp, delays, ctx, progress) -> list:
    """One amplifier option with every loop delay in ``delays`` (in step: a point of the box
    is the same plant for each, so its loop-independent parts are computed once):
    per delay ``(bound per FFT cell, worst, vertex max, refused, counts)``; cells above
    :data:`MODE_BOX_REFINE` are split."""
    params, dt, fb, M, ilc_delay, lag, shift, ql, refine, depth, cell_hz = ctx
    fam = bearing_family(params, amp)
    ops = {d: _Option(M, (f"amplifier {amp / 1e3:g} kHz" if amp else "no amplifier")
                      + f", loop delay {d}") for d in delays}
    t_last, parts = [time.perf_counter()], {}

    def tick(opt, msg):
        if progress and time.perf_counter() - t_last[0] > 5:
            progress(f"mode x box, {opt}: {msg}")
            t_last[0] = time.perf_counter()

    def vertex(d, v):
        o = ops[d]
        if v not in o.U:
            m, r, k = v
            chk = mode_condition(mode_plant(params, amp, m, r, k),
                                 _loop_at(params, dt, fb, amp, d, m, r, k), Q, L, mode,
                                 dt=dt, loop_delay=d, ilc_delay=ilc_delay, grid=M,
                                 cell_hz=cell_hz, shift=shift,
                                 label=f"vertex mass x{m:.4g}, R x{r:.4g}, "
                                 f"sensor x{k:.4g}, {o.opt}")
            if chk.grid != M:
                raise _Regrid(chk.grid)
            o.U[v] = chk.cell_upper
            tick(o.opt, f"{len(o.U)} vertices proven in the mode")
        return o.U[v]

    # Keyed by value: a fixed parameter (lo == hi) has one vertex.
    for v in sorted(set(itertools.product(*(tuple(float(x) for x in e) for e in edges)))):
        for d in delays:
            try:
                vertex(d, v)
            except UnstableLoopError as exc:
                ops[d].refused.append(str(exc))
    for o in ops.values():
        o.at_vertex = bool(o.refused)
    live = tuple(d for d in delays if not ops[d].refused)
    om = 2 * math.pi * np.arange(M // 2 + 1) / M
    lagw = None if lag is None else lag_weight(np.minimum(om + math.pi / M, math.pi),
                                               lag, dt=dt)
    todo = [(tuple((float(e[q]), float(e[q + 1])) for e, q in zip(edges, idx, strict=True)),
             0, live) for idx in itertools.product(*(range(e.size - 1) for e in edges))]
    while todo:
        box, level, ds = todo.pop()
        shared = _shared(box, fam, parts, ctx, amp)
        split = {}
        for d in ds:
            o = ops[d]
            label = (f"cell mass [{box[0][0]:.4g}, {box[0][1]:.4g}], R [{box[1][0]:.4g}, "
                     f"{box[1][1]:.4g}], sensor [{box[2][0]:.4g}, {box[2][1]:.4g}], {o.opt}")
            try:
                cell, vert, e2, share = _cell(box, shared, lambda c, d=d: vertex(d, c), mode,
                                              lagw, ctx, label, amp, d)
            except UnstableLoopError as exc:
                if level < depth:
                    split.setdefault((True, True, True), []).append(d)
                else:
                    o.refused.append(str(exc))
                continue
            # Split only where the interpolation term is what reaches the level (a vertex at
            # or above it stays there in every sub-cell).
            if level < depth and np.any((cell >= refine) & (vert < refine)):
                which = tuple(x >= 0.1 for x in share)
                split.setdefault(which if any(which) else (True, False, True), []).append(d)
                tick(o.opt, f"{label}: bound {cell.max():.4g}, split (level {level + 1})")
                continue
            o.leaves += 1
            o.total = np.maximum(o.total, cell)
            n = int(np.argmax(cell))
            if cell[n] > o.best:
                o.best = float(cell[n])
                o.worst = (f"{label}, near {om[n] / (2 * math.pi * dt):.6g} Hz (vertices "
                           f"{vert[n]:.6g} + interpolation {ql[n] * e2[n]:.4g})")
            tick(o.opt, f"{label}: so far sup <= {o.best:.6g}")
        for which, dw in split.items():
            todo += [(c, level + 1, tuple(dw)) for c in _split(box, which)]
    return [ops[d].result() for d in delays]


def _split(box, which) -> list:
    """The cell halved along the parameters ``which`` (a fixed parameter stays)."""
    halves = [((a, 0.5 * (a + b)), (0.5 * (a + b), b)) if w and b > a else ((a, b),)
              for (a, b), w in zip(box, which, strict=True)]
    return list(itertools.product(*halves))


def _shared(box, fam, parts, ctx, amp) -> tuple:
    """What one cell's bound needs that no loop changes: the ZOH partials of its (mass, R)
    cell (kept in ``parts`` for its other sensor cells), the coefficient deviations and the
    centre plant."""
    params, dt, M = ctx[0], ctx[1], ctx[3]
    (m0, m1), (r0, r1), ks = box
    key = ((m0, m1), (r0, r1))
    if key not in parts:
        if len(parts) >= _PARTIALS_KEPT:
            parts.pop(next(iter(parts)))
        parts[key] = tuple(zoh_partials(fam, (m0, r0), (m1, r1), j, dt=dt, M=M)
                           for j in (0, 1))
    return (parts[key], *_deviation(params, amp, (m0, r0), (m1, r1), ks))


def _cell(box, shared, vertex, mode, lagw, ctx, label, amp, delay) -> tuple:
    """One cell's bound per FFT cell (module docs, step 2), the vertices' part, ``E_2`` and
    each parameter's share of it (to decide how to split)."""
    params, dt, fb, M, _, _, _, ql, _, _, cell_hz = ctx
    (m0, m1), (r0, r1), ks = box
    part, dn, dd, centre = shared
    loop_at = _loop_at(params, dt, fb, amp, delay, 0.5 * (m0 + m1), 0.5 * (r0 + r1),
                       0.5 * sum(ks))
    b = mode_loop_bounds(centre, loop_at, mode, dt=dt, loop_delay=delay,
                         deviation=(dn, dd), grid=M, cell_hz=cell_hz, label=label)
    terms = _cell_e2(box, part, b, loop_at(None), mode, lagw, dt, M)
    e2 = sum(terms)
    vert = np.max([vertex(c) for c in itertools.product(*box)], axis=0)
    n = int(np.argmax(vert + ql * e2))            # each parameter's share where it matters
    share = [float(t[n] / max(e2[n], 1e-300)) for t in terms[:3]]
    return vert + ql * e2, vert, e2, share


def mode_box_proof(Q, L, band_hz, zeta, participation, *, mass=MASS_RANGE,
                   resistance=RESISTANCE_RANGE, sensor=SENSOR_RANGE, cells=BOX_CELLS,
                   amplifier_hz: float | None = AMPLIFIER_HZ, loop_delay: int = LOOP_DELAY,
                   lag_hz: float | None = UNMODELLED_LAG_HZ, ilc_delay: int = ILC_DELAY,
                   params: AMBParameters = AMB_DEFAULT, dt: float = AMB_DT, feedback=None,
                   grid: int = MODE_BOX_GRID, cell_hz: float = MODE_CELL_HZ,
                   refine: float = MODE_BOX_REFINE, depth: int = MODE_BOX_DEPTH,
                   progress: Callable | None = None) -> ModeBoxProof:
    """Prove the ILC condition for every bearing of the box **and** every mode of the band
    at once (module docs).

    Parameters
    ----------
    Q : number, FIR ``(taps, lead)``, Factor or stable system
        The Q-filter.
    L : FIR ``(taps, lead)``
        The learning filter.
    band_hz : tuple of float
        ``(f1, f2)`` of the mode's natural frequency [Hz].
    zeta : float or tuple of float
        Smallest damping, or ``(zeta_min, zeta_max)``.
    participation : float or tuple of float
        One participation, or an interval of one sign (0 allowed at an end).
    mass, resistance, sensor : tuple of float, optional
        The box (factors; ``lo == hi``: fixed).
    cells : tuple of int, optional
        Cells of the mass, resistance and sensor intervals (as
        :func:`~liftedilc.apps.amb.box.box_cells`).
    amplifier_hz : float, optional
        Amplifier pole [Hz]: every point with and without it (``None``: without only).
    loop_delay : int, optional
        Loop delay [samples]: every point with 0 and with it.
    lag_hz : float, optional
        Unmodelled first-order lag [Hz] (``None``: none).
    ilc_delay : int, optional
        Unknown ILC delay ``0 .. ilc_delay`` [samples].
    params : AMBParameters, optional
        The nominal bearing.
    dt : float, optional
        Sample time [s].
    feedback : optional
        The controller (default: the nominal one).
    grid : int, optional
        FFT grid (default :data:`MODE_BOX_GRID`).
    cell_hz : float, optional
        Width of the ``f_n`` cells [Hz].
    refine, depth : float, int, optional
        A cell whose bound reaches ``refine`` is halved (in the parameters whose share of
        its interpolation term is at least 10 %; mass and sensor gain when the lag disk
        dominates), at most ``depth`` times (defaults :data:`MODE_BOX_REFINE`,
        :data:`MODE_BOX_DEPTH`). The leaves partition the box: the bound is their maximum.
    progress : callable, optional
        ``progress(message)`` at least every 5 s of work.

    Returns
    -------
    ModeBoxProof
        The bound, where it is reached, and what was refused (an unstable vertex or cell
        with the mode: never certified).

    Raises
    ------
    ParameterError
        When a cell is too wide for the bounds (more ``cells``). A law whose taps do not fit
        ``grid`` is proven on the finer grid :func:`~liftedilc.flexible_mode.mode_condition`
        takes.

    Examples
    --------
    A small box (mass x0.95..x1.05, R and sensor fixed, no amplifier or loop delay) and
    a collocated mode anywhere in 1.1-1.3 kHz up to 2 %: P-type learning ``L = 0.3``
    under a 1 kHz zero-phase Q is not monotonic (the rigid loop's phase near 500 Hz; its
    vertices alone reach 1.249, so no split would help: ``depth=0``):

    >>> from liftedilc.apps.amb.mode_box import mode_box_proof
    >>> from liftedilc.synthesis.robust_design import zero_phase_butterworth
    >>> _, qf = zero_phase_butterworth(4, 1000.0, dt=1e-5)
    >>> res = mode_box_proof(qf, ([0.3], 0), (1100.0, 1300.0), 0.005, (0.0, 0.02),
    ...                      mass=(0.95, 1.05), resistance=(1.0, 1.0), sensor=(1.0, 1.0),
    ...                      cells=(1, 1, 1), amplifier_hz=None, loop_delay=0,
    ...                      lag_hz=None, grid=2**15, depth=0)
    >>> res.holds, res.vertices, res.cells, round(res.upper, 3), res.worst.split(", ")[-1]
    (False, 2, 1, 1.254, 'near 500.488 Hz (vertices 1.24883 + interpolation 0.005526)')
    """
    t0 = time.perf_counter()
    M, args = _prepared(Q, L, band_hz, zeta, participation, mass, resistance, sensor, cells,
                        amplifier_hz, loop_delay, lag_hz, ilc_delay, params, dt, feedback,
                        grid, cell_hz, refine, depth)
    while True:
        try:
            return _proof(*args(M), progress, t0)
        except _Regrid as exc:           # every array lives on one grid: start again on it
            M = exc.grid


#: Longest wait [s] for a background option process before the caller proves the option
#: itself (a worker that died is noticed at once; this bounds one that hangs).
MODE_BOX_WAIT_S = 1800.0


def start_mode_box_proof(Q, L, band_hz, zeta, participation, *,
                         progress: Callable | None = None, **options) -> Pending:
    """Start :func:`mode_box_proof` in the background; return the function that waits for it.

    Every amplifier option is proven in its own forked process while the caller goes on
    (``synthesize`` runs its validation meanwhile); ``finish()`` waits and returns the
    same :class:`ModeBoxProof` as :func:`mode_box_proof` with the same arguments, bit for
    bit (the same code on the same inputs). Without ``fork`` or a second CPU, or when a
    worker fails, hangs past :data:`MODE_BOX_WAIT_S` or needs a finer grid, ``finish()``
    proves it in the calling process (an error then surfaces with its own type).

    Parameters
    ----------
    Q, L, band_hz, zeta, participation :
        As :func:`mode_box_proof`.
    progress : callable, optional
        ``progress(message)`` of the proof when ``finish()`` runs it in this process (the
        workers print nothing).
    **options
        The keyword arguments of :func:`mode_box_proof`.

    Returns
    -------
    Pending
        ``finish() -> ModeBoxProof``; ``finish.cancel()`` stops the workers.

    Examples
    --------
    >>> from liftedilc.apps.amb.mode_box import mode_box_proof, start_mode_box_proof
    >>> from liftedilc.synthesis.robust_design import zero_phase_butterworth
    >>> _, qf = zero_phase_butterworth(4, 1000.0, dt=1e-5)
    >>> kw = dict(mass=(0.95, 1.05), resistance=(1.0, 1.0), sensor=(1.0, 1.0),
    ...           cells=(1, 1, 1), amplifier_hz=5000.0, loop_delay=0, lag_hz=None,
    ...           grid=2**15, depth=0)
    >>> finish = start_mode_box_proof(qf, ([0.3], 0), (1100.0, 1300.0), 0.005, (0.0, 0.02),
    ...                               **kw)
    >>> alone = mode_box_proof(qf, ([0.3], 0), (1100.0, 1300.0), 0.005, (0.0, 0.02), **kw)
    >>> finish().options == alone.options
    True
    """
    t0 = time.perf_counter()

    def alone(**finer) -> ModeBoxProof:
        return mode_box_proof(Q, L, band_hz, zeta, participation, progress=progress,
                              **{**options, **finer})
    kw = {k: v for k, v in inspect.signature(mode_box_proof).parameters.items()
          if v.kind is inspect.Parameter.KEYWORD_ONLY and k != "progress"}
    unknown = set(options) - set(kw)
    if unknown:
        raise TypeError(f"start_mode_box_proof() got unexpected keyword argument(s) "
                        f"{sorted(unknown)}")
    if not _parallel_options():
        return Pending(alone)
    kw = {k: options.get(k, v.default) for k, v in kw.items()}
    M, args = _prepared(Q, L, band_hz, zeta, participation, **kw)
    a = args(M)
    amps = _options(a[4])
    workers = {amp: _forked(functools.partial(_amplifier, *a[:3], a[3], amp, _delays(a[5]),
                                              a[6], None)) for amp in amps}

    def cancel() -> None:
        while workers:
            workers.popitem()[1](cancel=True)

    def finish() -> ModeBoxProof:
        runs, t_first, regrid = {}, None, None
        try:
            for amp in amps:
                if amp not in workers:                  # cancelled, or asked for twice
                    break
                wait = (MODE_BOX_WAIT_S if t_first is None
                        else 3 * (t_first - t0) + 60)     # the same work as the first
                runs[amp] = workers.pop(amp)(timeout=wait)
                if runs[amp] is None:
                    break                  # proven again in this process: stop waiting
                t_first = t_first or time.perf_counter()
        except _Regrid as exc:
            regrid = exc.grid              # on the grid the worker found it needs
        finally:
            # Before any redo: a worker left running would hold a CPU (and the redo's own
            # workers would not start).
            cancel()
        if regrid is not None:
            return alone(grid=regrid)
        if len(runs) < len(amps) or any(r is None for r in runs.values()):
            return alone()
        return _assembled(runs, amps, _delays(a[5]), a[2], t0)
    return Pending(finish, cancel)


def _options(amplifier_hz) -> tuple:
    return (None,) if amplifier_hz is None else (None, amplifier_hz)


def _delays(loop_delay) -> tuple:
    return (0,) if not loop_delay else (0, loop_delay)


def _prepared(Q, L, band_hz, zeta, participation, mass, resistance, sensor, cells,
              amplifier_hz, loop_delay, lag_hz, ilc_delay, params, dt, feedback, grid,
              cell_hz, refine, depth) -> tuple:
    """``(grid, args(M))``: the checked inputs of :func:`_proof` on the FFT grid ``M``."""
    z = (float(zeta), math.inf) if np.ndim(zeta) == 0 else tuple(zeta)
    p = (float(participation),) * 2 if np.ndim(participation) == 0 else tuple(participation)
    mode = FlexibleMode(tuple(band_hz), z[0], p, z[1])
    fb = amb_feedback(params, dt=dt) if feedback is None else feedback
    nm, nr, ns = (int(c) for c in cells)
    edges = (_edges(*mass, nm, True), _edges(*resistance, nr, True),
             _edges(*sensor, ns, False))
    shift = _shifted(bearing_loop(params=params, dt=dt, feedback=fb).setpoint_to_x, None,
                     dt)[1]
    refining = (float(refine), as_int(depth, "depth", minimum=0))

    def args(M: int) -> tuple:
        ql = magnitude_cells(multiply(factor(Q, dt=dt), factor(L, dt=dt)), M)
        ctx = (params, dt, fb, M, ilc_delay, lag_hz, shift, ql, *refining, float(cell_hz))
        return Q, L, mode, edges, amplifier_hz, loop_delay, ctx
    return int(grid), args


def _proof(Q, L, mode, edges, amplifier_hz, loop_delay, ctx, progress, t0) -> ModeBoxProof:
    delays, amps = _delays(loop_delay), _options(amplifier_hz)
    # The last option in a forked process while this one proves the first (with progress).
    late = (_forked(lambda: _amplifier(Q, L, mode, edges, amps[-1], delays, ctx, None))
            if len(amps) > 1 and _parallel_options() else None)
    runs, t_first = {}, time.perf_counter()
    try:
        for a in amps:
            if a == amps[-1] and late is not None:
                # The same work as the first option: far longer means a stuck worker.
                wait = 3 * (time.perf_counter() - t_first) + 60
                runs[a], late = late(timeout=wait), None
            if runs.get(a) is None:
                runs[a] = _amplifier(Q, L, mode, edges, a, delays, ctx, progress)
    finally:
        if late is not None:
            late(cancel=True)
    return _assembled(runs, amps, delays, mode, t0)


def _assembled(runs, amps, delays, mode, t0) -> ModeBoxProof:
    """The proof from each option's per-delay results (:func:`_amplifier`)."""
    best, worst, vmax, refused, nv, nc, opts = -math.inf, "", -math.inf, [], 0, 0, {}
    every = None
    for a in amps:
        for d, (total, w, vm, ref, (v, c)) in zip(delays, runs[a], strict=True):
            nv, nc, refused, vmax = nv + v, nc + c, refused + ref, max(vmax, vm)
            key = (f"amplifier {a / 1e3:g} kHz" if a else "no amplifier") + f", loop delay {d}"
            opts[key] = math.inf if total is None else float(total.max())
            if total is not None:
                every = total.copy() if every is None else np.maximum(every, total)
            if total is not None and total.max() > best:
                best, worst = float(total.max()), w
    upper = math.inf if refused else best
    return ModeBoxProof(upper, worst, tuple(refused), nv, nc, time.perf_counter() - t0,
                        vmax, mode, opts, None if refused else every)


def scenario_mode_proofs(o, sc, design, progress) -> dict | None:
    """The ``[synthesis] mode_*`` band proven on the synthesized law
    (:func:`~liftedilc.apps.amb.box.scenario_mode_proof`, at the nominal loop) and, with
    ``mode_box_participation``, together with the whole box (``with_box``:
    :func:`mode_box_proof` over every participation from 0 to it; minutes).

    Parameters
    ----------
    o : SynthesisOptions
        The scenario's ``[synthesis]`` options (the ``mode_*`` band, the box, the amplifier,
        loop delay, lag and ILC delay).
    sc : BearingScenario
        The scenario (``params``, ``dt``, ``feedback``).
    design : RobustDesign
        The synthesized law (``q_order``, ``q_cutoff_hz``, ``dt``, ``taps``, ``lead``).
    progress : callable
        ``progress(message)``: the verdicts in words.

    Returns
    -------
    dict or None
        The record of :func:`~liftedilc.apps.amb.box.scenario_mode_proof`, with ``with_box``
        (:meth:`ModeBoxProof.to_dict` and ``participation``) when asked; ``None`` without a
        mode band.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> from liftedilc.apps.amb.mode_box import scenario_mode_proofs
    >>> print(scenario_mode_proofs(SimpleNamespace(mode_band_hz=None), None, None, print))
    None
    """
    return start_scenario_mode_proofs(o, sc, design, progress, background=False)()


def start_scenario_mode_proofs(o, sc, design, progress, *,
                               background: bool = True) -> Pending:
    """:func:`scenario_mode_proofs`, its proof with the box in the background.

    The band at the nominal loop is proven at once (a fraction of a second); the proof
    together with the box starts in worker processes (:func:`start_mode_box_proof`) and
    the returned function waits for it: ``synthesize`` runs its validation meanwhile.

    Parameters
    ----------
    o, sc, design, progress :
        As :func:`scenario_mode_proofs`.
    background : bool, optional
        ``False``: nothing runs in the background (the proof runs when the returned
        function is called).

    Returns
    -------
    Pending
        ``finish() -> dict or None``: the record of :func:`scenario_mode_proofs`;
        ``finish.cancel()`` stops the background work.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> from liftedilc.apps.amb.mode_box import start_scenario_mode_proofs
    >>> finish = start_scenario_mode_proofs(SimpleNamespace(mode_band_hz=None), None, None,
    ...                                     print)
    >>> print(finish())
    None
    """
    from liftedilc.synthesis.robust_design import zero_phase_butterworth

    from .box import scenario_mode_proof

    rec = scenario_mode_proof(o, sc, design, progress)
    if rec is None or getattr(o, "mode_box_participation", None) is None:
        return Pending(lambda: rec)
    _, qf = zero_phase_butterworth(design.q_order, design.q_cutoff_hz, dt=design.dt,
                                   notches=tuple(getattr(design, "q_notches", ())))
    part = tuple(sorted((0.0, float(o.mode_box_participation))))
    # Scenarios without the tuning keys (and folders written before them) are proven on the
    # rigid box's cells with the refinement of before.
    cells = tuple(getattr(o, "mode_box_cells", None) or o.box_cells)
    refine = float(getattr(o, "mode_box_refine", MODE_BOX_REFINE))
    depth = int(getattr(o, "mode_box_depth", MODE_BOX_DEPTH))
    kw = dict(mass=o.robust_mass or (1.0, 1.0), resistance=o.robust_resistance or (1.0, 1.0),
              sensor=o.robust_sensor, cells=cells, amplifier_hz=o.amplifier_hz,
              loop_delay=o.loop_delay, lag_hz=o.lag_hz, ilc_delay=o.ilc_delay,
              params=sc.params, dt=sc.dt, feedback=sc.feedback, refine=refine, depth=depth,
              progress=progress)
    args = (qf, (design.taps, design.lead), o.mode_band_hz, o.mode_zeta, part)
    start = start_mode_box_proof if background else (
        lambda *a, **k: Pending(functools.partial(mode_box_proof, *a, **k)))
    where = ("; in worker processes while the validation runs" if background
             and _parallel_options() else "")
    progress(f"flexible mode together with the box: participation {part[0]:+g}.."
             f"{part[1]:+g}, from {cells[0]} x {cells[1]} x {cells[2]} cells, split where the "
             f"bound reaches {refine:g} (at most {depth} times; every vertex exactly in the "
             f"mode, the cells by convexity{where})")
    finish = start(*args, **kw)

    def done() -> dict:
        if where:
            progress("flexible mode together with the box: waiting for its worker processes")
        res = finish()
        rec["with_box"] = {**res.to_dict(), "participation": list(part),
                           "ilc_delay": int(o.ilc_delay), "lag_disk_hz": o.lag_hz,
                           "start_cells": list(cells), "refine": refine, "depth": depth}
        progress("flexible mode together with the box: "
                 f"{'proven' if res.holds else 'NOT proven'}, sup f <= {res.upper:.6g} "
                 f"({res.worst or res.refused[0]}; {res.vertices} vertices, {res.cells} "
                 f"cells, {res.seconds:.0f} s)")
        return rec
    return Pending(done, finish.cancel if finish.background else None)


__all__ = ["MODE_BOX_GRID", "MODE_BOX_REFINE", "MODE_BOX_DEPTH", "MODE_BOX_WAIT_S",
           "ModeBoxProof", "mode_box_proof", "start_mode_box_proof",
           "scenario_mode_proofs", "start_scenario_mode_proofs"]
