r"""The bearing's continuous uncertainty box, proven as a whole (not sampled).

The box: mass x0.7 .. x1.8, coil resistance x0.8 .. x1.25 and sensor gain x0.9 .. x1.1
(continuous intervals), each point with and without a 5 kHz amplifier pole and with 0 or 1
sample of loop delay; an unmodelled first-order lag at 20 kHz on top. The mass and
resistance intervals are split geometrically into cells, the sensor interval linearly;
every (mass cell, R cell, sensor cell, amplifier, loop delay) is covered by its centre loop
and an additive disk valid for every parameter value of the cell
(:mod:`liftedilc.parameter_box`):

* the voltage-to-displacement plant ``P(s) = k_i w_a / (((m s^2 - k_x)(L_s s + R) + k_i
  k_e s)(s + w_a))`` has coefficients multilinear in ``(m, R)`` (a product ``m R`` and
  affine terms): :func:`bearing_family`;
* the loop cover (:func:`liftedilc.parameter_box.loop_cover`) adds the sensor cell and the
  lag, and proves that every member of the cell is stable.

``docs/theory/parameter-boxes.md`` derives it; ``tests/test_apps_amb_box.py`` checks the
cover against dense sweeps of the box finer than its cells.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from liftedilc._validate import as_int
from liftedilc.parameter_box import BOX_GRID, RationalFamily, loop_cover, zoh_variation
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

#: Cells of the box (mass, resistance, sensor gain). Each cell's disk is first order in
#: its width (``docs/theory/parameter-boxes.md``: the bound against a dense sweep).
BOX_CELLS = (6, 2, 2)


@dataclass(frozen=True)
class BoxCell:
    """One covered cell: its parameter ranges, centre loop and additive disk."""

    mass: tuple
    resistance: tuple
    sensor: tuple
    amplifier_hz: float | None
    loop_delay: int
    loop: BearingLoop
    radius: MultiplicativeWeight

    @property
    def label(self) -> str:
        parts = [f"mass [{self.mass[0]:.4g}, {self.mass[1]:.4g}]",
                 f"R [{self.resistance[0]:.4g}, {self.resistance[1]:.4g}]",
                 f"sensor [{self.sensor[0]:.4g}, {self.sensor[1]:.4g}]"]
        if self.amplifier_hz:
            parts.append(f"amplifier {self.amplifier_hz / 1e3:g} kHz")
        if self.loop_delay:
            parts.append(f"loop delay {self.loop_delay}")
        return ", ".join(parts)


def bearing_family(params: AMBParameters = AMB_DEFAULT,
                   amplifier_hz: float | None = None) -> RationalFamily:
    """Voltage to displacement, ``theta = (mass factor, resistance factor)``."""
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
    """Every covered cell of the box (module docs), in a fixed order.

    Raises
    ------
    UnstableLoopError
        When a centre loop is unstable or a cell has no small-gain stability proof (named).
    ParameterError
        When a cell is too wide for the plant bound (split it: more ``cells``).
    """
    fb = amb_feedback(params, dt) if feedback is None else feedback
    nm, nr, ns = (as_int(c, "cells", minimum=1) for c in cells)
    me, re, se = (_edges(*mass, nm, True), _edges(*resistance, nr, True),
                  _edges(*sensor, ns, False))
    amps = (None,) if amplifier_hz is None else (None, amplifier_hz)
    delays = (0,) if not loop_delay else (0, loop_delay)
    M = int(grid)
    om = 2 * math.pi * np.arange(M // 2 + 1) / M
    lag = None if lag_hz is None else lag_weight(np.minimum(om + math.pi / M, math.pi),
                                                 lag_hz, dt)
    out = []
    for a in amps:
        fam = bearing_family(params, a)
        for m0, m1 in zip(me[:-1], me[1:], strict=True):
            for r0, r1 in zip(re[:-1], re[1:], strict=True):
                var = zoh_variation(fam, (m0, r0), (m1, r1), dt, M)
                mc, rc = 0.5 * (m0 + m1), 0.5 * (r0 + r1)
                for s0, s1 in zip(se[:-1], se[1:], strict=True):
                    kc = 0.5 * (s0 + s1)
                    for d in delays:
                        lp = bearing_loop(mc, rc, a, d, params=params, dt=dt, feedback=fb,
                                          sensor_gain=kc)
                        cell = BoxCell((m0, m1), (r0, r1), (s0, s1), a, d, lp, None)
                        rad = loop_cover(lp.setpoint_to_x, lp.setpoint_to_voltage, var,
                                         k_c=kc, delta_k=0.5 * (s1 - s0) / kc, lag=lag,
                                         label=cell.label)
                        out.append(BoxCell((m0, m1), (r0, r1), (s0, s1), a, d, lp, rad))
    return out


def box_uncertainty(cells, *, ilc_delay: int = ILC_DELAY) -> tuple:
    """``(InputDelay, ParametricSet of the cell centres with their disks)``."""
    return (InputDelay(ilc_delay),
            ParametricSet(tuple(c.loop.setpoint_to_x for c in cells),
                          labels=tuple(c.label for c in cells),
                          radii=tuple(c.radius for c in cells),
                          name="continuous box (covered cells)"))


def timed_box(**kw) -> tuple[list, float]:
    """:func:`box_cells` and its wall time (s)."""
    t0 = time.perf_counter()
    cells = box_cells(**kw)
    return cells, time.perf_counter() - t0


__all__ = ["SENSOR_RANGE", "BOX_CELLS", "BoxCell", "bearing_family", "box_cells",
           "box_uncertainty", "timed_box"]
