r"""How an uncertainty model becomes exactly checked members, each with its disk.

:func:`liftedilc.robust.robust_condition` checks ``f_m = |Q| (|1 - g_m L| + |g_m L| W_m)``
for a list of **members** ``g_m`` (realizations, checked exactly) with a multiplicative
disk ``W_m`` around each. This module builds that list (:func:`member_set`):

* the nominal plant, every :class:`~liftedilc.uncertainty.ParametricSet` member, each
  with the model's one :class:`~liftedilc.uncertainty.MultiplicativeWeight` (if any);
* a :class:`~liftedilc.uncertainty.SensorGain` interval replaces each of the parametric
  members (and adds, for the nominal plant) by the centres of its cells, each with a disk
  that covers **every** gain of the cell (below), combined with the model's weight.

The cover of a sensor-gain cell
-------------------------------
For ILC on the setpoint of a unity-feedback loop with complementary sensitivity ``G``, a
sensor gain ``k`` changes the loop (the controller sees ``k y``) and the error the law
sees (``r - k y``): the ILC plant is ``G_k = k G / (1 + (k - 1) G)``. With ``k = k_c (1 +
Delta)`` around a cell centre ``k_c`` (``|Delta| <= delta``, the cell's half-width over
``k_c``) the same algebra gives, exactly,

.. math::  G_k = G_c \frac{1 + \Delta}{1 + \Delta G_c}, \qquad
           \frac{G_k}{G_c} - 1 = \frac{\Delta (1 - G_c)}{1 + \Delta G_c},

so ``|G_k / G_c - 1| <= delta |1 - G_c| / (1 - delta |G_c|) =: W_c`` wherever ``delta |G_c| <
1``. ``|G_c|`` and ``|1 - G_c|`` are bounded rigorously on every cell of an FFT grid
(:func:`liftedilc.robust_factors.cell_bounds`, the package's one sup engine); the table
value at a grid point bounds ``W_c`` on both adjacent grid intervals. ``sup delta |G_c| <
1`` is also the small-gain proof that every gain of the cell keeps the loop stable
(``1 + (k - 1) G`` has no zero on the unit circle while ``k`` moves through the cell from
the centre, whose poles are checked), so an unstable member is found and named, never
certified. A model weight ``W`` (around each member) combines as ``(1 + W_c)(1 + W) - 1``.
Without a loop (``closed_loop=False``) ``G_k = k G`` and ``W_c = delta``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control as ct
import numpy as np

from liftedilc.errors import ParameterError, SystemTypeError, UnstableLoopError
from liftedilc.lifting import lift_siso
from liftedilc.operators.statespace import Realization
from liftedilc.robust_factors import cell_bounds, factor, one_minus
from liftedilc.uncertainty import (
    FRFData,
    InputDelay,
    MultiplicativeWeight,
    ParametricSet,
    SensorGain,
)

#: FFT grid of the sensor-gain cell disks (``2 pi / M`` rad/sample between table points).
SENSOR_GRID = 2**14


@dataclass
class MemberSet:
    """The exactly checked members of an uncertainty model.

    ``plants``: ``[(label, shifted Realization)]``, the nominal plant first; ``weights``:
    per plant, the disk around it (a :class:`MultiplicativeWeight` or ``None``);
    ``delays``: the unknown input delays checked for every plant; ``weight``: the model's
    own weight; ``frf``: measured data (checked at its frequencies); ``shift``: the
    nominal plant's relative degree. Iterating gives ``(plants, delays, weight, frf,
    shift)``.

    Parameters
    ----------
    plants : list of (str, Realization), the members as discrete state-space systems
        The members, labelled, shifted as the lifted map sees them; the nominal first.
    weights : list of MultiplicativeWeight or None
        Per member, the multiplicative disk around it.
    delays : tuple of int
        Unknown input delays (samples) checked for every member.
    weight : MultiplicativeWeight or None
        The model's own weight.
    frf : FRFData or None
        Measured data, checked at its frequencies only.
    shift : int
        The nominal plant's relative degree (samples).
    radii : list of MultiplicativeWeight or None, optional
        Per member, an additive disk ``|g - g_m| <= r`` (a table) or ``None``; default
        ``None`` for every member.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.robust_members import member_set
    >>> from liftedilc.uncertainty import InputDelay
    >>> plants, delays, weight, frf, shift = member_set(
    ...     ct.tf([0.5], [1, -0.5], 1.0), [InputDelay(1)], dt=None)
    >>> [label for label, _ in plants], delays, weight, frf, shift
    (['nominal'], (0, 1), None, None, 1)
    """

    plants: list
    weights: list
    delays: tuple
    weight: MultiplicativeWeight | None
    frf: FRFData | None
    shift: int
    #: Per plant: an additive disk ``|g - g_m| <= r`` (a table) or ``None``.
    radii: list = None

    def __post_init__(self):
        if self.radii is None:
            self.radii = [None] * len(self.plants)

    def __iter__(self):
        # The former 5-tuple of ``robust._members``.
        return iter((self.plants, self.delays, self.weight, self.frf, self.shift))


def _shifted(p, shift: int | None, dt):
    """The plant as the lifted map sees it, ``z^r G(z)`` (``g_k = h_{r+k}``)."""
    if isinstance(p, Realization):
        return p, shift
    lifted = lift_siso(p, 1, dt=dt, shift=shift)
    return lifted.realization, lifted.shift


def member_set(plant, uncertainty, *, dt) -> MemberSet:
    """The members of ``uncertainty`` around ``plant`` (see the module docs).

    Parameters
    ----------
    plant : control system or Realization
        Nominal plant, discrete (or continuous with ``dt``, ZOH); a
        :class:`~liftedilc.operators.Realization` is taken as already shifted.
    uncertainty : sequence
        :class:`~liftedilc.uncertainty.InputDelay`,
        :class:`~liftedilc.uncertainty.MultiplicativeWeight` (at most one),
        :class:`~liftedilc.uncertainty.ParametricSet`,
        :class:`~liftedilc.uncertainty.FRFData`,
        :class:`~liftedilc.uncertainty.SensorGain` (at most one).
    dt : float or None
        Sample time in seconds for continuous systems (``None``: discrete); keyword-only.

    Returns
    -------
    MemberSet
        The nominal plant and every member, each shifted by the nominal relative degree,
        with its disk.

    Raises
    ------
    ParameterError
        Two multiplicative weights or two sensor-gain intervals; a sensor-gain interval
        with covered members (ParametricSet radii) or with a Realization plant.
    SystemTypeError
        An entry that is not one of the models above.
    UnstableLoopError
        A sensor-gain cell that is not proven stable (see :func:`sensor_members`).

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.robust_members import member_set
    >>> from liftedilc.uncertainty import ParametricSet
    >>> G = ct.tf([0.5], [1, -0.5], 1.0)
    >>> ms = member_set(G, [ParametricSet([1.2 * G], labels=["gain 1.2"])], dt=None)
    >>> [label for label, _ in ms.plants], ms.shift
    (['nominal', 'gain 1.2'], 1)
    """
    delays, weight, frf, sensor = (0,), None, None, None
    nominal, shift = _shifted(plant, None, dt)
    base, radii = [], [None]
    for u in uncertainty:
        if isinstance(u, InputDelay):
            delays = u.delays
        elif isinstance(u, MultiplicativeWeight):
            if weight is not None:
                raise ParameterError("give one multiplicative weight (combine them into one)")
            weight = u
        elif isinstance(u, ParametricSet):
            base += list(zip(u.labels, u.plants, strict=True))
            radii += list(u.radii) if u.radii else [None] * len(u.plants)
        elif isinstance(u, FRFData):
            frf = u
        elif isinstance(u, SensorGain):
            if sensor is not None:
                raise ParameterError("give one sensor-gain interval")
            sensor = u
        else:
            raise SystemTypeError(f"unknown uncertainty model {type(u).__name__}")
    plants = [("nominal", nominal)]
    # Every member with the nominal shift: a member's own extra delay must stay.
    plants += [(lab, _shifted(p, shift, dt)[0]) for lab, p in base]
    weights = [weight] * len(plants)
    if sensor is not None:
        if any(r is not None for r in radii):
            raise ParameterError("a sensor-gain interval does not combine with covered "
                                 "members (ParametricSet radii): put the gain in the cover")
        if isinstance(plant, Realization):
            raise ParameterError("a sensor-gain interval needs the plant as a python-control "
                                 "system (the gain acts on the unshifted loop)")
        sys0 = ct.ss(plant) if dt is None else _discrete(plant, dt)
        extra, w_extra = sensor_members([("nominal", sys0)] + base, sensor, weight, shift,
                                        dt=dt)
        plants, weights = plants[:1] + extra, weights[:1] + w_extra
        radii = [None] * len(plants)
    return MemberSet(plants, weights, tuple(delays), weight, frf, int(shift or 0), radii)


def _discrete(plant, dt):
    from liftedilc.lifting import discretize

    return ct.ss(discretize(plant, dt=dt))


def _pointwise(values: np.ndarray) -> np.ndarray:
    """Max over each point and its neighbours: a per-cell bound (cell ``i`` = ``|w - w_i| <=
    pi/M``) becomes a bound on both grid intervals adjacent to point ``i``."""
    out = values.copy()
    out[1:] = np.maximum(out[1:], values[:-1])
    out[:-1] = np.maximum(out[:-1], values[1:])
    return out


def _cells_of(sys, M: int):
    """Rigorous per-cell upper bounds of ``|G|`` and ``|1 - G|`` on the FFT grid of size M."""

    T = factor(sys)
    S = one_minus(T)
    Mi = M
    while Mi < 2 * T.c.size:
        Mi *= 2
    Tu, Su = cell_bounds(T, Mi)[0], cell_bounds(S, Mi)[0]
    step = Mi // M
    if step > 1:
        # A coarse cell is covered by the fine cells around its point.
        Tu, Su = (_coarsen(x, step) for x in (Tu, Su))
    return Tu, Su


def _coarsen(fine: np.ndarray, step: int) -> np.ndarray:
    n = (fine.size - 1) // step + 1
    idx = np.clip(np.arange(n)[:, None] * step + np.arange(-(step // 2), step // 2 + 1),
                  0, fine.size - 1)
    return fine[idx].max(axis=1)


def _weight_values(weight, om: np.ndarray, M: int) -> np.ndarray:
    """The model weight as point values valid on both adjacent grid intervals."""
    if weight is None:
        return np.zeros(om.size)
    h = 2 * math.pi / M
    if weight.is_table:
        return weight.envelope(om - h, om + h)

    wf = factor(weight.weight)
    Mi = M
    while Mi < 2 * wf.c.size:
        Mi *= 2
    up = cell_bounds(wf, Mi)[0]
    return _pointwise(_coarsen(up, Mi // M) if Mi > M else up)


def sensor_members(base, sensor: SensorGain, weight, shift, *, dt, grid: int = SENSOR_GRID):
    """Centre members of every sensor-gain cell of every base plant, with their disks.

    Parameters
    ----------
    base : list of (str, control system)
        Labelled discrete, unshifted systems (the loop's complementary sensitivity when
        ``sensor.closed_loop``).
    sensor : SensorGain
        The gain interval and its cells.
    weight : MultiplicativeWeight or None
        The model's own weight, combined with each cell disk as ``(1 + W_c)(1 + W) - 1``.
    shift : int or None
        Relative degree the members are shifted by (the nominal plant's).
    dt : float or None
        Sample time in seconds for continuous systems; keyword-only.
    grid : int, optional
        FFT grid of the cell disks (default :data:`SENSOR_GRID`).

    Returns
    -------
    plants : list of (str, Realization)
        Every cell centre of every base plant, labelled with the gain and the cell.
    weights : list of MultiplicativeWeight
        Per member, the disk covering every gain of its cell (a table on ``[0, pi]``).

    Raises
    ------
    UnstableLoopError
        When a cell centre's loop is unstable, or the small-gain proof fails on a cell
        (``delta |G_c| >= 1`` somewhere): the member and the gain are named.

    Examples
    --------
    Without a loop ``G_k = k G`` and the disk of a cell is its half-width over its centre:
    ``0.05 / 0.95`` and ``0.05 / 1.05`` for the cells of ``[0.9, 1.1]``:

    >>> import control as ct
    >>> from liftedilc.robust_members import sensor_members
    >>> from liftedilc.uncertainty import SensorGain
    >>> G = ct.tf([0.5], [1, -0.5], 1.0)
    >>> plants, weights = sensor_members(
    ...     [("G", G)], SensorGain(0.9, 1.1, cells=2, closed_loop=False), None, 1,
    ...     dt=None, grid=2**6)
    >>> plants[0][0]
    'G, sensor x0.95 (cell [0.9, 1])'
    >>> [round(float(w.weight[1].max()), 6) for w in weights]
    [0.052632, 0.047619]
    """
    M = int(grid)
    om = 2 * math.pi * np.arange(M // 2 + 1) / M
    wg = _weight_values(weight, om, M)
    edges = sensor.cell_edges()
    plants, weights = [], []
    for label, sys in base:
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            kc = 0.5 * (a + b)
            delta = 0.5 * (b - a) / kc
            name = f"{label}, sensor x{kc:.6g} (cell [{a:.6g}, {b:.6g}])"
            if sensor.closed_loop:
                gc = sys if kc == 1.0 else ct.feedback(kc * sys, (kc - 1.0) / kc)
            else:
                gc = kc * sys
            gc = ct.ss(gc)
            poles = np.linalg.eigvals(np.asarray(gc.A, float)) if gc.nstates else []
            if len(poles) and np.max(np.abs(poles)) >= 1.0:
                raise UnstableLoopError(
                    f"{name}: the loop is unstable (pole at |z| = {np.max(np.abs(poles)):.6g}"
                    "): learning is not certified on an unstable loop")
            if sensor.closed_loop and delta > 0:
                Tu, Su = _cells_of(gc, M)
                tw = delta * Tu
                if np.any(tw >= 1.0):
                    i = int(np.argmax(tw))
                    raise UnstableLoopError(
                        f"{name}: no small-gain proof that every gain of the cell keeps the "
                        f"loop stable (delta |G_c| reaches {tw[i]:.4g} near w = {om[i]:.5g} "
                        "rad/sample); split the interval into more cells")
                wc = _pointwise(delta * Su / (1.0 - tw))
            else:
                wc = np.full(om.size, delta)
            plants.append((name, _shifted(gc, shift, dt)[0]))
            weights.append(MultiplicativeWeight((om, wc + wg + wc * wg),
                                                name=f"{sensor.name} cell disk"))
    return plants, weights


__all__ = ["SENSOR_GRID", "MemberSet", "member_set", "sensor_members"]
