r"""The bearing's continuous uncertainty box, proven as a whole (not sampled).

The box: mass x0.7 .. x1.8, coil resistance x0.8 .. x1.25 and sensor gain x0.9 .. x1.1
(continuous intervals), each point with and without a 5 kHz amplifier pole and with 0 or 1
sample of loop delay; an unmodelled first-order lag at 20 kHz on top. The mass and
resistance intervals are split geometrically into cells, the sensor interval linearly.
The grid's **vertices** are exact loops (members of the robust check); the interior of each
cell is covered by the error of multilinear interpolation between its vertices, bounded by
the cell's second partials (:func:`box_cells`, ``docs/theory/parameter-boxes.md``):

* the voltage-to-displacement plant ``P(s) = k_i w_a / (((m s^2 - k_x)(L_s s + R) + k_i
  k_e s)(s + w_a))`` has coefficients multilinear in ``(m, R)`` (:func:`bearing_family`),
  so :func:`~liftedilc.parameter_box.zoh_variation` and
  :func:`~liftedilc.parameter_box.zoh_partials` bound the sampled plant over a cell;
* :func:`~liftedilc.parameter_box.cell_bounds` adds the sensor cell, proves every member
  of the cell stable and bounds ``|S|``, ``|T|``, ``|V|`` over it; the lag adds its disk.

:func:`mode_scan` sweeps a flexible rotor mode over its band (sampled: the synthesis's
members) and names the members whose inner loop is unstable; :func:`mode_band_proof`
proves the whole band at one loop (:func:`liftedilc.flexible_mode.mode_condition`: the
mode is one complex scalar and the loop a Moebius function of it), and
:func:`scenario_mode_proof` runs it on a synthesized law. ``tests/test_parameter_box.py``
and ``tests/test_mode_band.py`` check both against dense sweeps finer than their cells.
"""

from __future__ import annotations

import functools
import itertools
import math
import time
from dataclasses import dataclass

import numpy as np

from liftedilc._forking import can_fork, forked
from liftedilc._validate import as_int
from liftedilc.errors import UnstableLoopError
from liftedilc.flexible_mode import MODE_CELL_HZ, MODE_GRID
from liftedilc.parameter_box import (
    BOX_GRID,
    RationalFamily,
    cell_bounds,
    pointwise,
    zoh_partials,
    zoh_variation,
)
from liftedilc.uncertainty import InputDelay, MultiplicativeWeight, ParametricSet

from .design import AMB_DT, amb_feedback
from .model import AMB_DEFAULT, AMBParameters
from .robust import (
    AMPLIFIER_HZ,
    ILC_DELAY,
    LOOP_DELAY,
    MASS_RANGE,
    RESISTANCE_RANGE,
    UNMODELLED_LAG_HZ,
    BearingLoop,
    bearing_loop,
    lag_weight,
)

#: The sensor-gain interval of the acceptance (eddy-current and inductive sensors drift
#: with temperature and target material; +-10 % is ordinary).
SENSOR_RANGE = (0.9, 1.1)

#: Cells of the box (mass, resistance, sensor gain): the grid that proves the shipped
#: filter (``6 x 2 x 2`` gives 2.29 for it: the interpolation disks shrink with the
#: square of the cell width; ``docs/theory/parameter-boxes.md``).
BOX_CELLS = (12, 3, 3)

#: Processes of the box proof: the second amplifier option's disks in a forked worker
#: (1: one after the other; the disks are the same either way).
BOX_PROCESSES = 2


@dataclass(frozen=True)
class BoxMember:
    """A vertex of the box grid: its exact loop and the additive disk of its cells.

    Parameters
    ----------
    label : str
        The vertex (mass and resistance factors, sensor gain, amplifier, loop delay).
    loop : BearingLoop
        Its exact loop.
    radius : MultiplicativeWeight
        A table on ``[0, pi]`` rad/sample of the additive disk ``|T - T_interp| <= r``
        (the largest over the vertex's cells).

    Examples
    --------
    >>> from liftedilc.apps.amb.box import box_cells
    >>> box = dict(mass=(0.95, 1.05), resistance=(0.95, 1.05), sensor=(1.0, 1.0),
    ...            cells=(1, 1, 1), amplifier_hz=None, loop_delay=0)
    >>> m = box_cells(lag_hz=None, **box)[0]
    >>> m.label, m.radius.is_table
    ('mass x0.95, R x0.95', True)
    """

    label: str
    loop: BearingLoop
    radius: MultiplicativeWeight


def bearing_family(params: AMBParameters = AMB_DEFAULT,
                   amplifier_hz: float | None = None) -> RationalFamily:
    """Voltage to displacement, ``theta = (mass factor, resistance factor)``.

    ``P = k_i / ((m s^2 - k_x)(L_s s + R) + k_i k_e s)``, times ``w_a / (s + w_a)`` with an
    amplifier pole.

    Parameters
    ----------
    params : AMBParameters, optional
        The nominal bearing (``m``, ``R`` are scaled by ``theta``).
    amplifier_hz : float, optional
        First-order amplifier pole [Hz] (``None``: none).

    Returns
    -------
    RationalFamily
        Coefficients in ``s`` [rad/s], multilinear in ``theta``.

    Examples
    --------
    The DC gain is ``-k_i / (k_x R)`` (the unstable static balance):

    >>> from liftedilc.apps.amb import AMB_DEFAULT as p
    >>> from liftedilc.apps.amb.box import bearing_family
    >>> num, den = bearing_family().at((1.0, 1.0))
    >>> bool(abs(num[-1] / den[-1] / (-p.ki / (p.kx * p.R)) - 1) < 1e-12)
    True
    """
    wa = None if amplifier_hz is None else 2 * math.pi * float(amplifier_hz)

    def coefficients(theta):
        m, R = params.mass * theta[0], params.resistance * theta[1]
        den = np.polyadd(np.polymul([m, 0.0, -params.kx], [params.Ls, R]),
                         [params.ki * params.ke, 0.0])
        num = np.array([params.ki])
        if wa is not None:
            den, num = np.polymul(den, [1.0, wa]), num * wa
        return num, den
    return RationalFamily(coefficients, ("mass", "resistance"))


def _edges(lo: float, hi: float, n: int, geometric: bool) -> np.ndarray:
    if lo == hi:
        return np.array([lo, hi])
    return np.geomspace(lo, hi, n + 1) if geometric else np.linspace(lo, hi, n + 1)


def box_cells(*, mass=MASS_RANGE, resistance=RESISTANCE_RANGE, sensor=SENSOR_RANGE,
              cells=BOX_CELLS, amplifier_hz: float | None = AMPLIFIER_HZ,
              loop_delay: int = LOOP_DELAY, lag_hz: float | None = UNMODELLED_LAG_HZ,
              params: AMBParameters = AMB_DEFAULT, dt: float = AMB_DT, feedback=None,
              grid: int = BOX_GRID) -> list:
    """The vertex members of the box grid, each with the disk of its adjacent cells.

    For every amplifier option and loop delay: the grid of (mass, R, sensor) vertices,
    each an exact loop; every cell adds to its 8 vertices the radius ``E2 + lag`` (module
    docs), and a vertex keeps the largest. Returns :class:`BoxMember` s.

    Parameters
    ----------
    mass, resistance, sensor : tuple of float
        Intervals of the mass and resistance factors and of the sensor gain (``lo == hi``:
        fixed).
    cells : tuple of int
        Cells of the mass, resistance and sensor intervals (geometric, geometric, linear).
    amplifier_hz : float, optional
        Amplifier pole [Hz]: every point with and without it (``None``: without only).
    loop_delay : int
        Loop delay [samples]: every point with 0 and with it (0: without only).
    lag_hz : float, optional
        Unmodelled first-order lag [Hz] added to every disk (``None``: none).
    params : AMBParameters
        The nominal bearing.
    dt : float
        Sample time [s].
    feedback : optional
        The controller (default: the nominal :func:`~liftedilc.apps.amb.amb_feedback`).
    grid : int
        FFT grid of the disks (cells of ``1/(grid dt)`` Hz).

    Returns
    -------
    list of BoxMember
        Every vertex of every amplifier and delay option.

    Raises
    ------
    UnstableLoopError
        When a vertex or centre loop is unstable, or a cell has no small-gain stability
        proof (the cell is named).
    ParameterError
        When a cell is too wide for the plant bound (split it: more ``cells``, or a finer
        ``grid``).

    Examples
    --------
    A mass x R cell of +-5 %: the centre loop is the bilinear interpolation of the four
    vertex loops to within their disks (python-control responses):

    >>> import control as ct, numpy as np
    >>> from liftedilc.apps.amb.box import box_cells
    >>> from liftedilc.apps.amb.robust import bearing_loop
    >>> box = dict(mass=(0.95, 1.05), resistance=(0.95, 1.05), sensor=(1.0, 1.0),
    ...            cells=(1, 1, 1), amplifier_hz=None, loop_delay=0)
    >>> members = box_cells(lag_hz=None, **box)
    >>> om, r = members[0].radius.weight
    >>> w = om[1::512] / 1e-5                     # rad/s at dt = 10 us
    >>> resp = lambda s: ct.frequency_response(s, w).complex.ravel()
    >>> mean = sum(resp(m.loop.setpoint_to_x) for m in members) / 4
    >>> centre = resp(bearing_loop(1.0, 1.0).setpoint_to_x)
    >>> len(members), bool(np.all(np.abs(centre - mean) <= r[1::512]))
    (4, True)
    """
    fb = amb_feedback(params, dt=dt) if feedback is None else feedback
    nm, nr, ns = (as_int(c, "cells", minimum=1) for c in cells)
    edges = (_edges(*mass, nm, True), _edges(*resistance, nr, True),
             _edges(*sensor, ns, False))
    M = int(grid)
    om = 2 * math.pi * np.arange(M // 2 + 1) / M
    lag = None if lag_hz is None else lag_weight(np.minimum(om + math.pi / M, math.pi),
                                                 lag_hz, dt=dt)
    kw = {"params": params, "dt": dt, "feedback": fb}
    amps = (None,) if amplifier_hz is None else (None, amplifier_hz)
    delays = (0,) if not loop_delay else (0, loop_delay)

    def radii(a) -> list:
        return _option_radii(edges, a, delays, lag, kw, M)
    # The last amplifier option in a forked worker while this process does the first (the
    # same code on the same inputs: the same disks bit for bit; a failed worker is redone
    # here, so its error keeps its type). The loops are rebuilt here: they do not pickle.
    late = forked(functools.partial(radii, amps[-1])) if len(amps) > 1 and can_fork(
        BOX_PROCESSES) else None
    out, t_first = [], time.perf_counter()
    try:
        for a in amps:
            # The same work as the first option: far longer means a stuck worker.
            per_delay = (late(timeout=3 * (time.perf_counter() - t_first) + 60)
                         if late is not None and a == amps[-1] else None)
            if a == amps[-1]:
                late = None
            for d, radius in zip(delays, per_delay or radii(a), strict=True):
                for v, r in radius.items():
                    lp = bearing_loop(v[0], v[1], a, d, sensor_gain=v[2], **kw)
                    out.append(BoxMember(lp.label, lp, MultiplicativeWeight(
                        (om, pointwise(r)), name=f"{lp.label}: box cells' disk")))
    finally:
        if late is not None:
            late(cancel=True)
    return out


def _option_radii(edges, a, delays, lag, kw, M: int) -> list:
    """Per loop delay, ``{vertex: disk radius}`` of one amplifier option (the largest of
    its adjacent cells' ``E2 + lag``)."""
    nm, nr, ns = (e.size - 1 for e in edges)
    plant = _plant_cells(bearing_family(kw["params"], a), edges, kw["dt"], M)
    out = []
    for d in delays:
        radius = {}
        for (i, j, l) in itertools.product(range(nm), range(nr), range(ns)):
            r_cell = _cell_radius(edges, (i, j, l), plant[i, j], a, d, lag, kw)
            for v in itertools.product((i, i + 1), (j, j + 1), (l, l + 1)):
                # Keyed by value: a degenerate interval (lo == hi) has one vertex.
                v = tuple(float(e[x]) for e, x in zip(edges, v, strict=True))
                radius[v] = r_cell if v not in radius else np.maximum(radius[v], r_cell)
        out.append(radius)
    return out


def _plant_cells(fam, edges, dt: float, M: int) -> dict:
    """Per (mass, R) cell: the plant's variation and partials (:mod:`~liftedilc.parameter_box`)."""
    out = {}
    me, re = edges[0], edges[1]
    for i, j in itertools.product(range(me.size - 1), range(re.size - 1)):
        lo, hi = (me[i], re[j]), (me[i + 1], re[j + 1])
        out[i, j] = (zoh_variation(fam, lo, hi, dt=dt, M=M),
                     zoh_partials(fam, lo, hi, 0, dt=dt, M=M),
                     zoh_partials(fam, lo, hi, 1, dt=dt, M=M))
    return out


def _cell_radius(edges, idx, plant, amp, delay: int, lag, kw) -> np.ndarray:
    """``E2 + lag radius`` of one cell, per FFT cell (see the module docs)."""
    (m0, m1), (r0, r1), (s0, s1) = ((e[k], e[k + 1]) for e, k in zip(edges, idx,
                                                                      strict=True))
    var, (dm1, dm2), (dr1, dr2) = plant
    kc = 0.5 * (s0 + s1)
    lp = bearing_loop(0.5 * (m0 + m1), 0.5 * (r0 + r1), amp, delay, sensor_gain=kc, **kw)
    label = (f"cell mass [{m0:.4g}, {m1:.4g}], R [{r0:.4g}, {r1:.4g}], sensor [{s0:.4g}, "
             f"{s1:.4g}]" + (f", amplifier {amp / 1e3:g} kHz" if amp else "")
             + (f", loop delay {delay}" if delay else ""))
    b = cell_bounds(lp.setpoint_to_x, lp.setpoint_to_voltage, var, k_c=kc,
                    delta_k=0.5 * (s1 - s0) / kc, label=label)
    S, T, V = b.S, b.T, b.V
    # Pure second partials of T (mass, R through the plant; the sensor gain through L).
    e2 = ((m1 - m0) ** 2 / 8 * (S * V * s1 * dm2 + 2 * S * V**2 * s1**2 * dm1**2)
          + (r1 - r0) ** 2 / 8 * (S * V * s1 * dr2 + 2 * S * V**2 * s1**2 * dr1**2)
          + (s1 - s0) ** 2 / 8 * (2 * S * T**2 / s0**2))
    if lag is None:
        return e2
    tw = T * lag
    if np.any(tw >= 1.0):
        raise UnstableLoopError(f"{label}: |T| w reaches {tw.max():.4g} >= 1: no small-gain "
                                "proof for the unmodelled lag")
    return e2 + T * S * lag / (1.0 - tw)


def box_uncertainty(cells, *, ilc_delay: int = ILC_DELAY) -> tuple:
    """``(InputDelay, ParametricSet of the grid vertices with their disks)``.

    Parameters
    ----------
    cells : sequence of BoxMember
        The members of :func:`box_cells`.
    ilc_delay : int, optional
        Unknown ILC input delay [samples].

    Returns
    -------
    tuple
        ``(InputDelay(ilc_delay), ParametricSet)``: each vertex's setpoint-to-measured
        map, labelled, with its disk as the member's radius.

    Examples
    --------
    >>> from liftedilc.apps.amb.box import box_cells, box_uncertainty
    >>> box = dict(mass=(0.95, 1.05), resistance=(0.95, 1.05), sensor=(1.0, 1.0),
    ...            cells=(1, 1, 1), amplifier_hz=None, loop_delay=0)
    >>> delay, members = box_uncertainty(box_cells(lag_hz=None, **box), ilc_delay=1)
    >>> delay.max_samples, len(members.plants), len(members.radii)
    (1, 4, 4)
    """
    return (InputDelay(ilc_delay),
            ParametricSet(tuple(c.loop.setpoint_to_x for c in cells),
                          labels=tuple(c.label for c in cells),
                          radii=tuple(c.radius for c in cells),
                          name="continuous box (grid vertices, interpolation disks)"))


def mode_scan(band_hz, zeta: float, participation: float, *, step_hz: float = 4.0,
              masses=(1.0,), amplifiers=(None,), loop_delays=(0,), resistances=(1.0,),
              sensors=(1.0,), params: AMBParameters = AMB_DEFAULT, dt: float = AMB_DT,
              feedback=None) -> tuple[list, list]:
    """A flexible rotor mode swept over its band (sampled): ``(stable loops, unstable)``.

    Every ``step_hz`` in ``band_hz``, damping ``zeta``, the given participation
    (:func:`~liftedilc.apps.amb.robust.flexible_plant`), on each mass x amplifier x loop
    delay option with the nominal controller. A member whose inner loop is unstable is not
    a member of any robust claim: its label is returned in ``unstable`` (learning is never
    certified on it; the feedback needs a notch there).

    Parameters
    ----------
    band_hz : tuple of float
        ``(f1, f2)`` of the mode [Hz].
    zeta : float
        Damping ratio of the mode.
    participation : float
        Its participation (``> 0``: collocated).
    step_hz : float, optional
        Sampling step over the band [Hz].
    masses, amplifiers, loop_delays : sequence, optional
        Mass factors, amplifier poles [Hz] (``None``: none) and loop delays [samples].
    resistances, sensors : sequence, optional
        Resistance factors and sensor gains (default: nominal only).
    params : AMBParameters, optional
        The nominal bearing.
    dt : float, optional
        Sample time [s].
    feedback : optional
        The controller (default: the nominal one).

    Returns
    -------
    stable : list of BearingLoop
        The members with a stable inner loop.
    unstable : list of str
        Labels of the members whose inner loop is unstable.

    Examples
    --------
    The non-collocated -10 % mode near 1.2 kHz destabilizes the light rotor only:

    >>> from liftedilc.apps.amb.box import mode_scan
    >>> stable, unstable = mode_scan((1196.0, 1200.0), 0.005, -0.1, masses=(0.7, 1.0))
    >>> len(stable), [u.split(", ")[0] for u in unstable]
    (2, ['mass x0.7', 'mass x0.7'])
    >>> unstable[0]
    'mass x0.7, R x1, mode 1196 Hz, zeta 0.005, participation -0.1'
    """
    fb = amb_feedback(params, dt=dt) if feedback is None else feedback
    stable, unstable = [], []
    for f in np.arange(band_hz[0], band_hz[1] + 0.5 * step_hz, step_hz):
        for m, r, k, a, d in itertools.product(masses, resistances, sensors, amplifiers,
                                               loop_delays):
            try:
                stable.append(bearing_loop(m, r, a, d, params=params, dt=dt, feedback=fb,
                                           sensor_gain=k, mode=(float(f), zeta,
                                                                participation)))
            except UnstableLoopError as exc:
                unstable.append(str(exc).split(": the inner loop")[0])
    return stable, unstable


def mode_plant(params: AMBParameters = AMB_DEFAULT, amplifier_hz: float | None = None,
               mass: float = 1.0, resistance: float = 1.0, sensor_gain: float = 1.0) -> tuple:
    """``(num, den)`` of the rigid bearing from the held voltage to the measured output.

    Parameters
    ----------
    params : AMBParameters, optional
        The nominal bearing.
    amplifier_hz : float, optional
        Amplifier pole [Hz] (``None``: none).
    mass, resistance : float, optional
        Factors on the mass and the resistance.
    sensor_gain : float, optional
        Sensor gain (scales the numerator).

    Returns
    -------
    num, den : ndarray
        Polynomial coefficients in ``s`` [rad/s], highest power first.

    Examples
    --------
    >>> from liftedilc.apps.amb.box import mode_plant
    >>> num, den = mode_plant(sensor_gain=1.1)
    >>> n0, d0 = mode_plant()
    >>> bool(abs(num[0] / n0[0] - 1.1) < 1e-12), len(den) - 1     # third order
    (True, 3)
    """
    num, den = bearing_family(params, amplifier_hz).at((mass, resistance))
    return float(sensor_gain) * num, den


@dataclass(frozen=True)
class ModeBandProof:
    """A flexible-mode band proven at one loop: ``upper`` bounds ``sup f`` over every mode
    of the band (``holds``: ``upper < 1`` and nothing refused); ``refused`` names a loop
    with no stability proof for every mode (never certified); ``check`` is the
    :class:`~liftedilc.flexible_mode.ModeCondition`.

    Parameters
    ----------
    upper : float
        The rigorous bound (``inf`` when refused).
    worst : str
        Where the bound is reached (loop, mode cell, frequency, ILC delay).
    refused : tuple of str
        Loops with no stability proof for every mode.
    seconds : float
        Wall time [s].
    check : ModeCondition or None
        The condition (``None`` when refused).

    Examples
    --------
    >>> from liftedilc.apps.amb.box import ModeBandProof
    >>> ModeBandProof(0.9, "nominal", (), 0.1, None).holds
    True
    >>> ModeBandProof(0.9, "", ("unstable loop",), 0.1, None).holds
    False
    """

    upper: float
    worst: str
    refused: tuple
    seconds: float
    check: object

    @property
    def holds(self) -> bool:
        return bool(self.upper < 1.0 and not self.refused)


def mode_band_proof(Q, L, band_hz, zeta, participation, *, mass: float = 1.0,
                    resistance: float = 1.0, amplifier_hz: float | None = None,
                    loop_delay: int = 0, sensor_gain: float = 1.0, ilc_delay: int = 0,
                    params: AMBParameters = AMB_DEFAULT, dt: float = AMB_DT, feedback=None,
                    grid: int = MODE_GRID, cell_hz: float = MODE_CELL_HZ) -> ModeBandProof:
    """Prove ``sup_w |Q| |1 - z^-d g L| < 1`` for every mode ``f_n`` in ``band_hz``, damping
    ``>= zeta`` (a number; or ``(zeta_min, zeta_max)``), participation in ``participation``
    (a number, or an interval of one sign, 0 allowed at an end), every ILC delay ``0 ..
    ilc_delay``.

    At one loop (mass, R, amplifier, loop delay, sensor gain) with the nominal controller,
    shifted as the nominal loop (a loop delay is an extra delay, as in the box's members):
    :func:`~liftedilc.flexible_mode.mode_condition` on the rigid plant (:func:`mode_plant`)
    and its exact loop, the set's centre mode checked exactly
    (:func:`~liftedilc.apps.amb.robust.bearing_loop` with ``mode``;
    ``docs/theory/parameter-boxes.md``).

    Parameters
    ----------
    Q : number, FIR ``(taps, lead)``, Factor or stable system
        The Q-filter (``1`` for none).
    L : FIR ``(taps, lead)``
        The learning filter.
    band_hz : tuple of float
        ``(f1, f2)`` of the mode's natural frequency [Hz].
    zeta : float or tuple of float
        Smallest damping, or ``(zeta_min, zeta_max)``.
    participation : float or tuple of float
        One participation, or an interval of one sign.
    mass, resistance : float, optional
        Factors on the mass and the resistance of the loop.
    amplifier_hz : float, optional
        Amplifier pole [Hz].
    loop_delay : int, optional
        Loop delay [samples].
    sensor_gain : float, optional
        Sensor gain.
    ilc_delay : int, optional
        Unknown ILC delay ``0 .. ilc_delay`` [samples].
    params : AMBParameters, optional
        The nominal bearing.
    dt : float, optional
        Sample time [s].
    feedback : optional
        The controller (default: the nominal one).
    grid, cell_hz : int, float, optional
        FFT grid and ``f_n`` cell width [Hz] of :func:`~liftedilc.flexible_mode.mode_condition`.

    Returns
    -------
    ModeBandProof
        The bound and where it is reached; a loop that some mode of the set may make
        unstable is refused by name (nothing is certified on it).

    Examples
    --------
    The non-collocated -10 % mode at the light rotor (mass x0.7): the inner loop is
    unstable, so nothing is certified and the loop is named.

    >>> from liftedilc.apps.amb.box import mode_band_proof
    >>> res = mode_band_proof(1.0, ([0.3], 0), (1196.0, 1200.0), 0.005, -0.1, mass=0.7,
    ...                       grid=2**14)
    >>> res.holds, "inner loop is unstable" in res.refused[0]
    (False, True)
    """
    from liftedilc.flexible_mode import FlexibleMode, mode_condition
    from liftedilc.robust_members import _shifted

    t0 = time.perf_counter()
    fb = amb_feedback(params, dt=dt) if feedback is None else feedback
    kw = {"params": params, "dt": dt, "feedback": fb, "sensor_gain": sensor_gain}
    z = (float(zeta), math.inf) if np.ndim(zeta) == 0 else tuple(zeta)
    p = (float(participation),) * 2 if np.ndim(participation) == 0 else tuple(participation)
    mode = FlexibleMode(tuple(band_hz), z[0], p, z[1])

    def loop_at(m):
        lp = bearing_loop(mass, resistance, amplifier_hz, loop_delay, mode=m, **kw)
        return lp.setpoint_to_x, lp.setpoint_to_voltage

    label = bearing_loop(mass, resistance, amplifier_hz, loop_delay, **kw).label
    # The nominal loop's shift, as robust_condition gives every member of the bearing's
    # model: a loop delay stays an extra delay the law does not know.
    shift = _shifted(bearing_loop(params=params, dt=dt, feedback=fb).setpoint_to_x, None,
                     dt)[1]
    try:
        chk = mode_condition(mode_plant(params, amplifier_hz, mass, resistance, sensor_gain),
                             loop_at, Q, L, mode, dt=dt, loop_delay=loop_delay,
                             ilc_delay=ilc_delay, grid=grid, cell_hz=cell_hz, shift=shift,
                             label=label)
    except UnstableLoopError as exc:
        return ModeBandProof(math.inf, "", (str(exc),), time.perf_counter() - t0, None)
    f0, f1 = chk.mode_cell
    worst = (f"{label}, mode {f0:.6g}..{f1:.6g} Hz, near "
             f"{chk.omega_peak / (2 * math.pi * dt):.6g} Hz, ILC delay {chk.delay}")
    return ModeBandProof(chk.upper, worst, (), time.perf_counter() - t0, chk)


def scenario_mode_proof(o, sc, design, progress) -> dict | None:
    """The ``[synthesis] mode_*`` band proven on the synthesized law (the acceptance step).

    The synthesis samples the mode every ``mode_step_hz`` (members of its SOCPs); the shipped
    ``Q``, ``L`` are then proven over the **whole** band, every damping ``>= mode_zeta`` and
    every ILC delay ``0 .. ilc_delay``, at the nominal loop (:func:`mode_band_proof`).
    Returns the record (``None`` without a mode band).

    Parameters
    ----------
    o : SynthesisOptions
        The scenario's ``[synthesis]`` options (``mode_band_hz``, ``mode_zeta``,
        ``mode_participation``, ``ilc_delay``).
    sc : BearingScenario
        The scenario (``params``, ``dt``, ``feedback``).
    design : RobustDesign
        The synthesized law.
    progress : callable
        ``progress(message)``: the verdict in words.

    Returns
    -------
    dict or None
        ``band_hz``, ``zeta_min``, ``participation``, ``loop``, ``holds``, ``upper``,
        ``worst``, ``refused``, ``seconds``.

    Examples
    --------
    Without a ``mode_*`` band there is nothing to prove:

    >>> from types import SimpleNamespace
    >>> from liftedilc.apps.amb.box import scenario_mode_proof
    >>> print(scenario_mode_proof(SimpleNamespace(mode_band_hz=None), None, None, print))
    None
    """
    if o.mode_band_hz is None:
        return None
    from liftedilc.synthesis.robust_design import zero_phase_butterworth

    # The law's own Q: with its notches, if it has any (the bearing's designs have none).
    _, qf = zero_phase_butterworth(design.q_order, design.q_cutoff_hz, dt=design.dt,
                                   notches=tuple(getattr(design, "q_notches", ())))
    # Every participation from 0 to the stated one (one cell: its region is exact).
    part = tuple(sorted((0.0, float(o.mode_participation))))
    res = mode_band_proof(qf, (design.taps, design.lead), o.mode_band_hz, o.mode_zeta,
                          part, ilc_delay=o.ilc_delay, params=sc.params, dt=sc.dt,
                          feedback=sc.feedback)
    rec = {"band_hz": list(o.mode_band_hz), "zeta_min": o.mode_zeta,
           "participation": list(part), "loop": "nominal", "ilc_delay": int(o.ilc_delay),
           "holds": res.holds, "upper": res.upper, "worst": res.worst,
           "refused": list(res.refused), "seconds": res.seconds}
    said = "proven" if res.holds else "NOT proven (bound >= 1)"
    progress(f"flexible mode {o.mode_band_hz[0]:g}-{o.mode_band_hz[1]:g} Hz, zeta >= "
             f"{o.mode_zeta:g}, participation {part[0]:+g}..{part[1]:+g}: {said} over the "
             f"whole band at the nominal loop (not with the box), sup f <= {res.upper:.6g} "
             f"({res.worst})"
             if not res.refused else f"flexible mode band refused: {res.refused[0]}")
    return rec


def scenario_box(o, sc, loops, progress) -> tuple:
    """``(uncertainty or None, loops, unstable)`` of a bearing file's ``[synthesis]``.

    With ``robust_sensor`` the covered box (and the ``mode_*`` band) of
    :func:`box_design_uncertainty`; without, ``(None, loops, [])``: the sampled grid.

    Parameters
    ----------
    o : SynthesisOptions
        The scenario's ``[synthesis]`` options (``robust_sensor``, ``robust_mass``,
        ``robust_resistance``, ``box_cells``, ``amplifier_hz``, ``loop_delay``, ``lag_hz``,
        ``ilc_delay``, the ``mode_*`` band).
    sc : BearingScenario
        The scenario (``params``, ``dt``, ``feedback``).
    loops : list of BearingLoop
        The sampled grid's loops, returned as they are without a box.
    progress : callable
        ``progress(message)``: what is being proven, and each refused member.

    Returns
    -------
    tuple
        ``(uncertainty or None, loops, unstable labels)``.

    Examples
    --------
    Without ``robust_sensor`` the sampled grid stays:

    >>> from types import SimpleNamespace
    >>> from liftedilc.apps.amb.box import scenario_box
    >>> scenario_box(SimpleNamespace(robust_sensor=None), None, ["a loop"], print)
    (None, ['a loop'], [])
    """
    if o.robust_sensor is None:
        return None, loops, []
    box = {"mass": o.robust_mass or (1.0, 1.0), "resistance": o.robust_resistance or (1.0, 1.0),
           "sensor": o.robust_sensor, "cells": o.box_cells, "amplifier_hz": o.amplifier_hz,
           "loop_delay": o.loop_delay, "params": sc.params, "feedback": sc.feedback}
    progress(f"uncertainty: the continuous box proven as a whole ({o.box_cells[0]} x "
             f"{o.box_cells[1]} x {o.box_cells[2]} cells of mass x R x sensor gain "
             f"{o.robust_sensor[0]:g}..{o.robust_sensor[1]:g}, grid vertices with "
             "interpolation disks)")
    unc, loops, unstable = box_design_uncertainty(
        box, o.mode_kwargs(sc.params, sc.feedback), lag_hz=o.lag_hz, dt=sc.dt,
        ilc_delay=o.ilc_delay)
    for lab in unstable:
        progress(f"refused (unstable inner loop, never certified): {lab}")
    return unc, loops, unstable


def box_design_uncertainty(box: dict, modes: dict | None = None, *,
                           lag_hz: float | None = UNMODELLED_LAG_HZ, dt: float = AMB_DT,
                           ilc_delay: int = ILC_DELAY) -> tuple[tuple, list, list]:
    """``(uncertainty, loops, unstable)``: the covered box and the sampled mode band.

    ``box``: keyword arguments of :func:`box_cells`; ``modes``: of :func:`mode_scan` (its
    stable members join the model, sampled; the labels of members whose inner loop is
    unstable are returned in ``unstable``, never certified).

    Parameters
    ----------
    box : dict
        Keyword arguments of :func:`box_cells`.
    modes : dict, optional
        Keyword arguments of :func:`mode_scan` (``None``: no mode band).
    lag_hz : float, optional
        Unmodelled lag [Hz] of the box's disks.
    dt : float, optional
        Sample time [s].
    ilc_delay : int, optional
        Unknown ILC delay [samples].

    Returns
    -------
    uncertainty : tuple
        :func:`box_uncertainty`, plus a ParametricSet of the stable mode members.
    loops : list of BearingLoop
        The box's vertex loops.
    unstable : list of str
        Mode members whose inner loop is unstable.

    Raises
    ------
    UnstableLoopError, ParameterError
        As :func:`box_cells`.

    Examples
    --------
    >>> from liftedilc.apps.amb.box import box_design_uncertainty
    >>> box = dict(mass=(0.95, 1.05), resistance=(0.95, 1.05), sensor=(1.0, 1.0),
    ...            cells=(1, 1, 1), amplifier_hz=None, loop_delay=0)
    >>> unc, loops, unstable = box_design_uncertainty(box, lag_hz=None)
    >>> [u.kind for u in unc], len(loops), unstable
    (['delay', 'parametric'], 4, [])
    """
    members = box_cells(lag_hz=lag_hz, dt=dt, **box)
    unc, loops, unstable = box_uncertainty(members, ilc_delay=ilc_delay), \
        [m.loop for m in members], []
    if modes is not None:
        mloops, unstable = mode_scan(dt=dt, **modes)
        if mloops:
            unc = (*unc, ParametricSet(tuple(lp.setpoint_to_x for lp in mloops),
                                       labels=tuple(lp.label for lp in mloops),
                                       name="flexible rotor mode (sampled over its band)"))
    return unc, loops, unstable


__all__ = ["SENSOR_RANGE", "BOX_CELLS", "ModeBandProof", "mode_band_proof", "mode_plant",
           "scenario_mode_proof",
           "BoxMember", "mode_scan", "bearing_family", "box_cells",
           "box_uncertainty", "box_design_uncertainty", "scenario_box"]
