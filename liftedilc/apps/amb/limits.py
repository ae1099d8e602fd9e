r"""The bearing's limits that exist: amplifier voltage, coil current against the bias, slew.

A radial bearing axis has two opposing **unipolar** coils carrying ``i0 + i_c`` and ``i0 -
i_c`` (``i0`` the bias, ``i_c`` the control current of the model's state ``i``): both must
stay non-negative, so ``|i_c| <= i0``, and a coil or amplifier rating may state a smaller
``|i_c| <= i_max``. The amplifier limits the voltage ``|v| <= v_max`` and its slew ``|v(t) -
v(t - 1)| <= slew_max`` (V per sample). :func:`trial_limits` reports them per trial of a
sample-by-sample run (peak voltage, peak current, the margin ``i0 - max |i_c|`` to the bias,
peak slew); :class:`LimitSet` enforces voltage, current and slew through the constrained
update (:func:`liftedilc.laws.constrained.project_input`): the model's lifted
setpoint-to-voltage and setpoint-to-current maps and the first difference of the voltage
(the slew) define a convex set the same in every trial, and the projection onto it is
nonexpansive (the convergence argument of ``docs/theory/robust-ilc.md``).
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

    Parameters
    ----------
    loop : BearingLoop
        The bearing loop (:func:`~liftedilc.apps.amb.robust.bearing_loop`), without an
        amplifier pole or loop delay when a current map is needed.

    Returns
    -------
    control.StateSpace
        Discrete SISO map from the setpoint [m] to ``i_c`` [A].

    Raises
    ------
    ValueError
        The loop has an amplifier pole or a loop delay.

    Examples
    --------
    At rest ``kx x + ki i_c = 0`` (the force balance of the linear model), so the DC gain
    is ``-kx/ki`` times that of the setpoint-to-displacement map:

    >>> import control as ct
    >>> from liftedilc.apps.amb import AMB_DEFAULT
    >>> from liftedilc.apps.amb.limits import setpoint_to_current
    >>> from liftedilc.apps.amb.robust import bearing_loop
    >>> loop = bearing_loop()
    >>> ratio = ct.dcgain(setpoint_to_current(loop)) / ct.dcgain(loop.setpoint_to_x)
    >>> round(float(ratio / (-AMB_DEFAULT.kx / AMB_DEFAULT.ki)), 6)
    1.0
    """
    if loop.amplifier_hz or loop.loop_delay:
        raise ValueError("the current map is defined for the loop without amplifier pole "
                         "or loop delay")
    s = loop.loop.system
    C = np.zeros((1, s.nstates))
    C[0, 2] = 1.0
    return ct.ss(s.A, s.B[:, :1], C, 0.0, s.dt)


def first_difference(system: ct.StateSpace) -> ct.StateSpace:
    """``y(t) - y(t - 1)`` of a discrete SISO system, in state space (exact: no polynomial
    form, which is ill-conditioned for the bearing's loop).

    The previous output is one more state: ``p(t + 1) = C x(t) + D u(t)``, output ``C x +
    D u - p``; from rest ``p(0) = 0``.

    Parameters
    ----------
    system : control.StateSpace
        Discrete SISO system.

    Returns
    -------
    control.StateSpace
        The first difference of its output, one state more, same ``dt``.

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc.apps.amb.limits import first_difference
    >>> d = first_difference(ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 1.0))
    >>> np.round(ct.impulse_response(d, T=np.arange(4.0)).outputs.ravel(), 6)
    array([ 0.  ,  1.  , -0.5 , -0.25])
    """
    A, B, C, D = (np.atleast_2d(np.asarray(M, float))
                  for M in (system.A, system.B, system.C, system.D))
    n = A.shape[0]
    Ad = np.block([[A, np.zeros((n, 1))], [C, np.zeros((1, 1))]])
    Bd = np.vstack([B, D])
    Cd = np.hstack([C, -np.ones((1, 1))])
    return ct.ss(Ad, Bd, Cd, D, system.dt)


class LimitSet:
    """``|V (rho_r + u)| <= v_max``, ``|I (rho_r + u)| <= i_max``, ``|S V (rho_r + u)| <=
    slew_max`` (any may be None).

    ``S`` is the first difference (``(S v)(t) = v(t) - v(t - 1)``, the step from rest into
    the first sample included, ``v(-1) = 0``: a trial starts at rest), so the slew is a
    linear map of the input too, the lifted ``(1 - z^-1) V``, and its set is convex and the
    same in every trial. :meth:`project` is the exact (nearest-point) projection onto the
    intersection of the given limits, one QP (:func:`~liftedilc.laws.project_input` with
    ``outputs=``): the voltage, its slew and the current are outputs of one state
    recursion of the loop (O(n) sparse rows; measured at the bearing's 1005-sample window
    by ``benchmarks/bench_slew_projection.py`` against the dense rows). A projection onto
    a convex set is nonexpansive: with the fixed point ``u_inf`` feasible, ``|P(u) -
    u_inf| <= |u - u_inf|``, what the convergence argument uses.

    Parameters
    ----------
    loop : BearingLoop
        The bearing loop (:func:`~liftedilc.apps.amb.robust.bearing_loop`), without an
        amplifier pole or loop delay when a current map is needed.
    rho_r : ndarray, shape (n,)
        The reference setpoint over the trial [m]; the input ``u`` is added to it.
    voltage_limit : float, optional
        ``v_max`` [V] on the amplifier voltage.
    current_limit : float, optional
        ``i_max`` [A] on the control current ``|i_c|``.
    slew_limit : float, optional
        ``slew_max`` [V per sample] on the voltage steps.

    Raises
    ------
    ParameterError
        A limit that is not positive.
    ValueError
        A current limit on a loop with an amplifier pole or a loop delay.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.amb.limits import LimitSet
    >>> from liftedilc.apps.amb.robust import bearing_loop
    >>> rho = 1e-5 * np.sin(2 * np.pi * 477 * 1e-5 * np.arange(60))
    >>> ls = LimitSet(bearing_loop(), rho, slew_limit=0.5)
    >>> u = ls.project(np.zeros(60))
    >>> bool(ls.exceeded(np.zeros(60))), bool(ls.exceeded(u))
    (True, False)
    """

    def __init__(self, loop, rho_r: np.ndarray, voltage_limit: float | None = None,
                 current_limit: float | None = None, slew_limit: float | None = None):
        n = rho_r.size
        self.outputs, self.dense = [], []
        if current_limit is not None:
            cur = lift(setpoint_to_current(loop), n, shift=0)
            i_max = as_positive(current_limit, "current_limit")
            self.outputs.append({"map": cur, "max": i_max, "offset": cur.to_dense() @ rho_r})
            self.dense.append((cur.to_dense(), i_max))
        if voltage_limit is not None or slew_limit is not None:
            volt = lift(loop.setpoint_to_voltage, n, shift=0)
            V = volt.to_dense()
            entry = {"map": volt, "offset": V @ rho_r}
            if voltage_limit is not None:
                entry["max"] = as_positive(voltage_limit, "voltage_limit")
                self.dense.append((V, entry["max"]))
            if slew_limit is not None:
                # The slew is the voltage's rate from rest (v(-1) = 0): rows of the same
                # state recursion, differenced (laws/_output_rows.py: exact and fast, where
                # a realization of (1 - z^-1) V failed in Clarabel).
                entry.update(rate_max=as_positive(slew_limit, "slew_limit"), previous=0.0)
                self.dense.append((V - np.vstack([np.zeros((1, n)), V[:-1]]),
                                   entry["rate_max"]))
            self.outputs.append(entry)
        self.offsets = [D @ rho_r for D, _ in self.dense]

    def exceeded(self, u: np.ndarray) -> bool:
        return any(np.max(np.abs(o + D @ u)) > lim * (1 + 1e-9)
                   for (D, lim), o in zip(self.dense, self.offsets, strict=True))

    def project(self, u: np.ndarray) -> np.ndarray:
        from liftedilc.laws.constrained import project_input

        return np.asarray(project_input(u, outputs=self.outputs).u, dtype=float)


def trial_limits(run, *, i0: float, current_limit: float | None = None,
                 voltage_limit: float | None = None, slew_limit: float | None = None) -> list:
    """Per trial of a :class:`~liftedilc.apps.amb.BearingRun`: peaks, bias margin, verdicts.

    ``current_limit`` defaults to the bias ``i0`` (unipolar coils). Each row: ``trial``,
    ``peak_voltage``, ``peak_slew`` (V/sample), ``peak_current`` (``max |i_c|``),
    ``bias_margin`` (``i0 - max |i_c|``: the smaller coil current's minimum), and
    ``within`` (every stated limit holds at the samples). The slew is over the trial's
    samples only (``np.diff``; the step from rest into the first sample, which
    :class:`LimitSet` counts, is not).

    Parameters
    ----------
    run : BearingRun
        A sample-by-sample run: ``voltage`` (trials x samples) [V] and ``current`` (the
        same, or ``None``) [A].
    i0 : float
        Bias current [A].
    current_limit, voltage_limit, slew_limit : float, optional
        Stated limits [A], [V], [V per sample]; ``None``: not checked (the current is
        always checked against ``i0``).

    Returns
    -------
    list of dict
        One row per trial (keys above; no current keys without ``run.current``).

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from liftedilc.apps.amb.limits import trial_limits
    >>> run = SimpleNamespace(voltage=np.array([[0.0, 1.0, -0.5], [0.0, 0.2, 0.1]]),
    ...                       current=np.array([[0.1, 0.3, -2.6], [0.0, 0.5, 0.2]]))
    >>> rows = trial_limits(run, i0=2.5, voltage_limit=0.8)
    >>> rows[0]["peak_slew"], round(rows[0]["bias_margin"], 6), rows[0]["within"]
    (1.5, -0.1, False)
    >>> rows[1]["within"]
    True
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


def add_limits_table(report, track: dict) -> None:
    """Per trial of :func:`~liftedilc.apps.amb.tracking_validation` (nonlinear bearing): peak
    voltage, slew, coil current and margin to the bias, as a report table.

    Shown: trials 0, 1, 2, 5, 10, the last and the one with the smallest bias margin;
    nothing is added when there are no rows.

    Parameters
    ----------
    report : Report
        Anything with ``table(header, rows)`` and ``text(text, css_class=...)``, e.g. an
        HTML report of :mod:`liftedilc.reporting.html`.
    track : dict
        ``limits`` (rows of :func:`trial_limits`), ``bias`` (``i0`` [A]) and
        ``current_limit`` [A].

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from liftedilc.apps.amb.limits import add_limits_table, trial_limits
    >>> class Report:
    ...     def table(self, header, rows):
    ...         self.rows = rows
    ...     def text(self, text, css_class=None):
    ...         self.note = text
    >>> run = SimpleNamespace(voltage=np.array([[0.0, 1.0], [0.0, 0.2]]),
    ...                       current=np.array([[0.1, 2.6], [0.0, 0.5]]))
    >>> rep = Report()
    >>> add_limits_table(rep, {"limits": trial_limits(run, i0=2.5), "bias": 2.5,
    ...                        "current_limit": 2.5})
    >>> [row[0] for row in rep.rows], rep.rows[0][-1]
    (['0', '1'], 'NO')
    """
    rows = track.get("limits") or []
    if not rows:
        return
    show = sorted({0, 1, 2, 5, 10, len(rows) - 1} | {min(
        rows[1:], key=lambda x: x.get("bias_margin", 0.0))["trial"] if len(rows) > 1 else 0})
    report.table(["trial", "peak voltage [V]", "peak slew [V/sample]",
                  "peak |i_c| [A]", f"margin to the bias i0 = {track['bias']:g} A [A]",
                  "within the limits"],
                 [[str(r["trial"]), f"{r['peak_voltage']:.4g}", f"{r['peak_slew']:.4g}",
                   _f(r.get("peak_current")), _f(r.get("bias_margin")),
                   "yes" if r["within"] else "NO"] for r in rows if r["trial"] in show])
    report.text("Unipolar coils carry i0 + i_c and i0 - i_c: both stay >= 0 only while "
                f"|i_c| <= i0; the stated limit is {track['current_limit']:g} A. Trial 0 is "
                "feedback only (no learning can change it); every learning update is "
                "projected onto the model's voltage and current limits (and the slew limit, "
                "when [limits] slew is given) when it would exceed them (the trials "
                "projected are listed above).", css_class="note")


def _f(x) -> str:
    return "-" if x is None else f"{x:.4g}"


__all__ = ["setpoint_to_current", "first_difference", "LimitSet", "trial_limits",
           "add_limits_table"]
