r"""The bearing's limits that exist: amplifier voltage, coil current against the bias, slew.

A radial bearing axis has two opposing **unipolar** coils carrying ``i0 + i_c`` and ``i0 -
i_c`` (``i0`` the bias, ``i_c`` the control current of the model's state ``i``): both must
stay non-negative, so ``|i_c| <= i0``, and a coil or amplifier rating may state a smaller
``|i_c| <= i_max``. The amplifier limits the voltage ``|v| <= v_max`` and its slew ``|v(t) -
v(t - 1)| <= slew_max`` (V per sample). :func:`trial_limits` reports them per trial of a
sample-by-sample run (peak voltage, peak current, the margin ``i0 - max |i_c|`` to the bias,
peak slew); :class:`LimitSet` enforces voltage and current through the constrained update
(:func:`liftedilc.laws.constrained.project_input`): the model's lifted setpoint-to-voltage
and setpoint-to-current maps, stacked and scaled to one bound, define a convex set the same
in every trial, and a projection onto it is nonexpansive (the convergence argument of
``docs/theory/robust-ilc.md``).
"""

from __future__ import annotations

import control as ct
import numpy as np

from liftedilc._validate import as_positive
from liftedilc.lifting import lift


def setpoint_to_current(loop) -> ct.StateSpace:
    """The loop's map from the setpoint to the coil control current ``i_c``.

    The loop's closed-loop state starts with the plant's, whose third coordinate is the
    coil current of :func:`~liftedilc.apps.amb.amb_linear_model` (``[x, v, i]``); with an
    amplifier pole or a loop delay the plant has more states and the map is refused.
    """
    if loop.amplifier_hz or loop.loop_delay:
        raise ValueError("the current map is defined for the loop without amplifier pole "
                         "or loop delay")
    s = loop.loop.system
    C = np.zeros((1, s.nstates))
    C[0, 2] = 1.0
    return ct.ss(s.A, s.B[:, :1], C, 0.0, s.dt)


class LimitSet:
    """``|V (rho_r + u)| <= v_max`` and ``|I (rho_r + u)| <= i_max`` (either may be None)."""

    def __init__(self, loop, rho_r: np.ndarray, voltage_limit: float | None = None,
                 current_limit: float | None = None):
        rows, bounds = [], []
        n = rho_r.size
        if voltage_limit is not None:
            rows.append(lift(loop.setpoint_to_voltage, n, shift=0).to_dense())
            bounds.append(as_positive(voltage_limit, "voltage_limit"))
        if current_limit is not None:
            rows.append(lift(setpoint_to_current(loop), n, shift=0).to_dense())
            bounds.append(as_positive(current_limit, "current_limit"))
        # One bound of 1: each map scaled by its limit.
        self.M = np.vstack([R / b for R, b in zip(rows, bounds, strict=True)])
        self.offset = self.M @ rho_r

    def exceeded(self, u: np.ndarray) -> bool:
        return bool(np.max(np.abs(self.offset + self.M @ u)) > 1.0)

    def project(self, u: np.ndarray) -> np.ndarray:
        from liftedilc.laws.constrained import project_input

        res = project_input(u, output_map=self.M, output_offset=self.offset, output_max=1.0)
        return np.asarray(res.u, dtype=float)


def trial_limits(run, *, i0: float, current_limit: float | None = None,
                 voltage_limit: float | None = None, slew_limit: float | None = None) -> list:
    """Per trial of a :class:`~liftedilc.apps.amb.BearingRun`: peaks, bias margin, verdicts.

    ``current_limit`` defaults to the bias ``i0`` (unipolar coils). Each row: ``trial``,
    ``peak_voltage``, ``peak_slew`` (V/sample), ``peak_current`` (``max |i_c|``),
    ``bias_margin`` (``i0 - max |i_c|``: the smaller coil current's minimum), and
    ``within`` (every stated limit holds at the samples).
    """
    i_max = i0 if current_limit is None else current_limit
    rows = []
    for k in range(run.voltage.shape[0]):
        v = run.voltage[k]
        row = {"trial": k, "peak_voltage": float(np.max(np.abs(v))),
               "peak_slew": float(np.max(np.abs(np.diff(v)))) if v.size > 1 else 0.0}
        ok = voltage_limit is None or row["peak_voltage"] <= voltage_limit
        ok &= slew_limit is None or row["peak_slew"] <= slew_limit
        if run.current is not None:
            ic = float(np.max(np.abs(run.current[k])))
            row.update(peak_current=ic, bias_margin=float(i0 - ic))
            ok &= ic <= i_max and ic <= i0
        row["within"] = bool(ok)
        rows.append(row)
    return rows


__all__ = ["setpoint_to_current", "LimitSet", "trial_limits"]
