r"""Rotor unbalance on the bearing: a disturbance periodic in the machine, no reset.

A rotor of mass ``m`` whose centre of mass is ``e`` off the bearing axis, spinning at
``Omega``, pulls on the bearing with ``F(t) = m e Omega^2 sin(Omega t + phi)`` (one radial
axis; ``m`` the mass carried by this bearing). It repeats every revolution, and the rotor
never stops between revolutions: the trials of a learning law are revolutions run back to
back, the state carried over (:mod:`liftedilc.noreset`). With ``Ts = 1e-5`` s a speed of
3000 rpm is 2000 samples per revolution exactly, so a trial of ``N_u = N + lead = 2000``
input samples is synchronized; at 3000 rad/s (4.775 revolutions per 10 ms) it is not
(:mod:`liftedilc.periodic`).

The law is the bearing's robust Q-filtered design (:func:`liftedilc.apps.amb.robust.
design_robust_bearing`, stored by :func:`save_design` so that examples need not re-run
the SOCP), on the setpoint of the nominal inner loop, learning ``u_{k+1} = Q (u_k + L e_k)``
with ``e = 0 - x`` on the last ``N`` samples of each revolution. :func:`run_back_to_back`
runs revolutions sample by sample on the linear or the nonlinear bearing (RK4 of the force
law), independently of every lifted map, and records what the limits are about: the coil
voltage and the coil current (the bias-current deviation ``i``; the linear model holds for
``|i| < i0``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import control as ct
import numpy as np

from liftedilc._validate import as_int, as_positive
from liftedilc.errors import ParameterError, PhysicalLimitError
from liftedilc.jsonio import dumps, loads
from liftedilc.laws.q_filtered import QFilteredLaw
from liftedilc.noreset import NoResetModel, noreset_model
from liftedilc.periodic import PeriodicDisturbance

from .design import AMB_DT, NONLINEAR_SUBSTEPS, AMBNonlinearPlant
from .model import AMB_DEFAULT, AMBParameters
from .robust import AMB_VOLTAGE_LIMIT, BearingLoop, bearing_loop

#: The example's rotor speed (rpm): 2000 samples per revolution at Ts = 1e-5 s.
UNBALANCE_RPM = 3000.0

#: Eccentricity of the centre of mass (m): 1 um.
UNBALANCE_ECCENTRICITY = 1e-6

#: Revolutions run back to back in the acceptance test.
UNBALANCE_REVOLUTIONS = 30

#: Index of the force input among the exogenous inputs ``[w, d]`` of the inner loop.
FORCE_CHANNEL = 1


def rad_per_s(rpm: float) -> float:
    """``rpm`` in rad/s."""
    return 2 * math.pi * as_positive(rpm, "rpm") / 60.0


def unbalance_force(omega: float, eccentricity: float = UNBALANCE_ECCENTRICITY,
                    params: AMBParameters = AMB_DEFAULT) -> float:
    """Amplitude ``m e Omega^2`` (N) of the unbalance force on this bearing.

    Examples
    --------
    >>> round(unbalance_force(3000.0), 2)          # 1 um at 3000 rad/s
    14.73
    """
    return params.mass * as_positive(eccentricity, "eccentricity") * as_positive(omega,
                                                                                  "omega") ** 2


def unbalance_disturbance(omega: float, eccentricity: float = UNBALANCE_ECCENTRICITY, *,
                          phase: float = 0.0, params: AMBParameters = AMB_DEFAULT
                          ) -> PeriodicDisturbance:
    """The unbalance force as a :class:`~liftedilc.periodic.PeriodicDisturbance` on ``d``."""
    return PeriodicDisturbance(unbalance_force(omega, eccentricity, params), float(omega),
                               float(phase), FORCE_CHANNEL)


def save_design(design, path: str | os.PathLike) -> Path:
    """Write a robust design's ``L`` (taps, lead) and forward Q-filter ``F`` to JSON."""
    rec = design.to_dict()
    data = {"kind": "robust_q_filtered", "taps": rec["taps"], "lead": rec["lead"],
            "dt": rec["dt"], "Q": {k: rec["Q"][k] for k in ("order", "cutoff_hz", "num",
                                                             "den", "dt", "zero_phase")},
            "made_by": "liftedilc.apps.amb.robust.design_robust_bearing(q_cutoffs_hz="
                       f"({rec['Q']['cutoff_hz']!r},))"}
    path = Path(path)
    path.write_text(dumps(data, indent=1) + "\n", encoding="utf-8")
    return path


def load_law(path: str | os.PathLike, n_in: int) -> QFilteredLaw:
    """The stored design as a Q-filtered law whose input window has ``n_in`` samples."""
    data = loads(Path(path).read_text(encoding="utf-8"))
    lead = int(data["lead"])
    n_in = as_int(n_in, "n_in", minimum=lead + 1)
    q = data["Q"]
    F = ct.tf(q["num"], q["den"], q["dt"])
    return QFilteredLaw(np.asarray(data["taps"], float), lead, n_in - lead, Q=F,
                        zero_phase=bool(q.get("zero_phase", True)),
                        label=f"robust Q-filtered L (f_c = {q['cutoff_hz']:g} Hz)")


def unbalance_model(law, loop: BearingLoop | None = None) -> NoResetModel:
    """The no-reset model of ``law`` on the inner loop (inputs ``[rho, w, d]``, output x)."""
    loop = bearing_loop() if loop is None else loop
    return noreset_model(loop.loop.system, law, input_index=0, output_index=0)


@dataclass(frozen=True)
class UnbalanceRun:
    """Revolutions back to back: per revolution the rms displacement over the whole
    revolution (``rms``), the rms error on the law's window (``error_rms``), and the peak
    coil voltage and current deviation."""

    rms: np.ndarray
    error_rms: np.ndarray
    peak_voltage: np.ndarray
    peak_current: np.ndarray
    errors: np.ndarray
    model: str


def _plant(loop: BearingLoop, nonlinear: bool, params: AMBParameters, dt: float,
           substeps: int):
    if nonlinear:
        plant = AMBNonlinearPlant(params, dt=dt, substeps=substeps)
        return plant.step, plant.output
    pd = loop.loop.plant
    Ap, Bp, Cp = (np.asarray(M, float) for M in (pd.A, pd.B, pd.C))
    if Bp.shape[1] < 2:
        raise ParameterError("the loop's plant has no force input")
    bu, bd, cp = Bp[:, 0].copy(), Bp[:, 1].copy(), Cp[0].copy()
    return (lambda x, v, f: Ap @ x + bu * v + bd * f), (lambda x: float(cp @ x))


def run_back_to_back(law, disturbance: PeriodicDisturbance, trials: int, *,
                     nonlinear: bool = True, learn: bool = True,
                     loop: BearingLoop | None = None, params: AMBParameters = AMB_DEFAULT,
                     dt: float = AMB_DT, substeps: int = NONLINEAR_SUBSTEPS) -> UnbalanceRun:
    """``trials + 1`` trials of ``law.input_length`` samples, never reset (module docs).

    The setpoint is ``u_k`` (reference 0), the error the displacement on the law's window
    with the sign ``e = 0 - x``; the force ``disturbance`` acts at every sample of machine
    time. Raises :class:`~liftedilc.errors.PhysicalLimitError` (with the trial and sample)
    when the rotor touches the magnet. ``substeps``: RK4 steps per sample of the nonlinear
    bearing (one is accurate to about 1e-9 relative here: the fastest pole times ``dt`` is
    0.04).
    """
    loop = bearing_loop(params=params, dt=dt) if loop is None else loop
    K = as_int(trials, "trials", minimum=0)
    n_in, N = int(getattr(law, "input_length", law.N)), int(law.N)
    step, output = _plant(loop, nonlinear, params, dt, substeps)
    Kd = loop.loop.controller
    Ak, Bk, Ck, Dk = (np.asarray(M, float) for M in (Kd.A, Kd.B, Kd.C, Kd.D))
    Bk, Ck, dk = Bk[:, 0], Ck[0], float(Dk[0, 0])
    x = np.zeros(3 if nonlinear else loop.loop.plant.nstates)
    xc = np.zeros(Ak.shape[0])
    u = np.zeros(n_in)
    rms, erms, pv, pi = (np.empty(K + 1) for _ in range(4))
    E = np.empty((K + 1, N))
    for k in range(K + 1):
        f = disturbance.trial(k, n_in, dt=dt, q=FORCE_CHANNEL + 1)[:, FORCE_CHANNEL]
        y, v_peak, i_peak = np.empty(n_in), 0.0, 0.0
        for m in range(n_in):
            ek = u[m] - output(x)
            v = Ck @ xc + dk * ek
            xc = Ak @ xc + Bk * ek
            try:
                x = step(x, v, f[m])
            except PhysicalLimitError as exc:
                raise PhysicalLimitError(f"revolution {k}, sample {m}: {exc}") from exc
            y[m] = output(x)
            v_peak = max(v_peak, abs(float(v)))
            i_peak = max(i_peak, abs(float(x[2]))) if x.size >= 3 else i_peak
        E[k] = -y[-N:]
        rms[k], erms[k] = float(np.sqrt(np.mean(y**2))), float(np.sqrt(np.mean(E[k] ** 2)))
        pv[k], pi[k] = v_peak, i_peak
        if learn:
            u = np.asarray(law.update(u, E[k]), float)
    return UnbalanceRun(rms, erms, pv, pi, E, "nonlinear" if nonlinear else "linear")


__all__ = ["UNBALANCE_RPM", "UNBALANCE_ECCENTRICITY", "UNBALANCE_REVOLUTIONS",
           "FORCE_CHANNEL", "AMB_VOLTAGE_LIMIT", "rad_per_s", "unbalance_force",
           "unbalance_disturbance", "save_design", "load_law", "unbalance_model",
           "UnbalanceRun", "run_back_to_back"]
