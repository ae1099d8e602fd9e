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
    """A rotor speed in rad/s.

    Parameters
    ----------
    rpm : float
        Revolutions per minute (> 0).

    Returns
    -------
    float
        ``2 pi rpm / 60`` [rad/s].

    Raises
    ------
    ParameterError
        When ``rpm`` is not positive.

    Examples
    --------
    >>> from liftedilc.apps.amb.unbalance import rad_per_s
    >>> round(rad_per_s(3000.0), 6)                # 50 revolutions per second
    314.159265
    >>> rad_per_s(0.0)
    Traceback (most recent call last):
    ...
    liftedilc.errors.ParameterError: rpm must be > 0, got 0.0
    """
    return 2 * math.pi * as_positive(rpm, "rpm") / 60.0


def unbalance_force(omega: float, eccentricity: float = UNBALANCE_ECCENTRICITY,
                    params: AMBParameters = AMB_DEFAULT) -> float:
    """Amplitude ``m e Omega^2`` (N) of the unbalance force on this bearing.

    Parameters
    ----------
    omega : float
        Rotor speed ``Omega`` [rad/s] (> 0).
    eccentricity : float
        Distance ``e`` [m] of the centre of mass from the bearing axis (> 0; default
        :data:`UNBALANCE_ECCENTRICITY`, 1 um).
    params : AMBParameters
        The bearing (its ``mass``, the rotor mass ``m`` this bearing carries).

    Returns
    -------
    float
        ``m e Omega^2`` [N].

    Raises
    ------
    ParameterError
        When ``omega`` or ``eccentricity`` is not positive.

    Examples
    --------
    >>> from liftedilc.apps.amb.unbalance import unbalance_force
    >>> round(unbalance_force(3000.0), 2)          # 1 um at 3000 rad/s
    14.73
    >>> unbalance_force(3000.0, eccentricity=-1e-6)
    Traceback (most recent call last):
    ...
    liftedilc.errors.ParameterError: eccentricity must be > 0, got -1e-06
    """
    return params.mass * as_positive(eccentricity, "eccentricity") * as_positive(omega,
                                                                                  "omega") ** 2


def unbalance_disturbance(omega: float, eccentricity: float = UNBALANCE_ECCENTRICITY, *,
                          phase: float = 0.0, params: AMBParameters = AMB_DEFAULT
                          ) -> PeriodicDisturbance:
    """The unbalance force as a :class:`~liftedilc.periodic.PeriodicDisturbance` on ``d``.

    ``F(t) = m e Omega^2 sin(Omega t + phase)`` on the force input (channel
    :data:`FORCE_CHANNEL` of the inner loop's exogenous inputs ``[w, d]``), in machine
    time: trial ``k`` continues where trial ``k - 1`` stopped.

    Parameters
    ----------
    omega : float
        Rotor speed ``Omega`` [rad/s] (> 0).
    eccentricity : float
        Eccentricity ``e`` [m] (> 0; default 1 um).
    phase : float
        Phase ``phi`` [rad] at machine time 0; keyword-only.
    params : AMBParameters
        The bearing (its rotor mass); keyword-only.

    Returns
    -------
    PeriodicDisturbance
        Amplitude ``m e Omega^2`` [N], frequency ``omega``, on the force channel.

    Raises
    ------
    ParameterError
        From :func:`unbalance_force`, for a speed or an eccentricity that is not positive.

    Examples
    --------
    >>> from liftedilc.apps.amb.unbalance import rad_per_s, unbalance_disturbance
    >>> d = unbalance_disturbance(rad_per_s(3000.0))
    >>> round(d.amplitude, 4), d.channel               # N, the force input
    (0.1616, 1)
    >>> f = d.trial(1, 2000, dt=1e-5, q=2)[:, 1]      # one revolution: 2000 samples
    >>> bool(abs(f[0]) < 1e-12 and abs(f.max() - d.amplitude) < 1e-6)
    True
    >>> unbalance_disturbance(-1.0)
    Traceback (most recent call last):
    ...
    liftedilc.errors.ParameterError: omega must be > 0, got -1.0
    """
    return PeriodicDisturbance(unbalance_force(omega, eccentricity, params), float(omega),
                               float(phase), FORCE_CHANNEL)


def save_design(design, path: str | os.PathLike) -> Path:
    """Write a robust design's ``L`` (taps, lead) and forward Q-filter ``F`` to JSON.

    The file is what :func:`load_law` reads (``examples/data/unbalance_law.json`` is one),
    so that an example need not re-run the SOCP of
    :func:`~liftedilc.apps.amb.robust.design_robust_bearing`.

    Parameters
    ----------
    design : RobustDesign
        A robust Q-filtered design (:func:`~liftedilc.synthesis.robust_design.
        synthesize_robust_filter` or ``design_robust_bearing``).
    path : path
        The JSON file to write (replaced if it exists).

    Returns
    -------
    Path
        ``path``.

    Examples
    --------
    A small design (as in :class:`~liftedilc.synthesis.robust_design.RobustDesign`),
    stored and read back:

    >>> import pathlib, tempfile
    >>> import control as ct
    >>> from liftedilc.synthesis.robust_design import synthesize_robust_filter
    >>> from liftedilc.uncertainty import InputDelay
    >>> from liftedilc.apps.amb.unbalance import load_law, save_design
    >>> d = synthesize_robust_filter(ct.tf([0.5], [1, -0.5], 1e-3), dt=1e-3, causal_taps=2,
    ...                              lead=0, q_cutoffs_hz=[150.0], band_hz=(1.0, 20.0),
    ...                              uncertainty=[InputDelay(1)], grid=64)
    >>> path = save_design(d, pathlib.Path(tempfile.mkdtemp()) / "law.json")
    >>> law = load_law(path, 20)
    >>> [round(float(t), 6) for t in law.taps], law.lead, law.N
    ([2.0, -1.0], 0, 20)
    """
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
    """The stored design as a Q-filtered law whose input window has ``n_in`` samples.

    Parameters
    ----------
    path : path
        A file written by :func:`save_design`.
    n_in : int
        Samples of the law's input window (``N + lead``: the error window is the last
        ``N = n_in - lead``).

    Returns
    -------
    QFilteredLaw
        ``u_{k+1} = Q (u_k + L e_k)`` with the stored taps, lead and zero-phase ``Q``.

    Raises
    ------
    ParameterError
        When ``n_in`` leaves no error sample (``n_in < lead + 1``).

    Examples
    --------
    The bearing's stored robust law (``examples/data/unbalance_law.json``):

    >>> from pathlib import Path
    >>> import liftedilc
    >>> from liftedilc.apps.amb.unbalance import load_law
    >>> stored = Path(liftedilc.__file__).parents[1] / "examples/data/unbalance_law.json"
    >>> law = load_law(stored, 2000)               # one revolution at 3000 rpm
    >>> law.N, law.lead, law.name
    (1995, 5, 'robust Q-filtered L (f_c = 1400 Hz)')
    >>> load_law(stored, 5)
    Traceback (most recent call last):
    ...
    liftedilc.errors.ParameterError: n_in must be >= 6, got 5
    """
    data = loads(Path(path).read_text(encoding="utf-8"))
    lead = int(data["lead"])
    n_in = as_int(n_in, "n_in", minimum=lead + 1)
    q = data["Q"]
    F = ct.tf(q["num"], q["den"], q["dt"])
    return QFilteredLaw(np.asarray(data["taps"], float), lead, n_in - lead, Q=F,
                        zero_phase=bool(q.get("zero_phase", True)),
                        label=f"robust Q-filtered L (f_c = {q['cutoff_hz']:g} Hz)")


def unbalance_model(law, loop: BearingLoop | None = None) -> NoResetModel:
    """The no-reset model of ``law`` on the inner loop (inputs ``[rho, w, d]``, output x).

    The law acts on the setpoint ``rho`` of the bearing's inner loop and sees the
    displacement ``x``; the state at the end of a trial starts the next
    (:func:`liftedilc.noreset.noreset_model`).

    Parameters
    ----------
    law : LearningLaw
        The law (e.g. :func:`load_law`), its input window a revolution or any length.
    loop : BearingLoop, optional
        The inner loop (default :func:`~liftedilc.apps.amb.robust.bearing_loop`, the
        nominal bearing).

    Returns
    -------
    NoResetModel
        The trial-to-trial model with the state carried over.

    Raises
    ------
    SystemTypeError
        When ``law`` is not a learning law (from :func:`~liftedilc.noreset.noreset_model`).

    Examples
    --------
    >>> from pathlib import Path
    >>> import liftedilc
    >>> from liftedilc.apps.amb.unbalance import load_law, unbalance_model
    >>> stored = Path(liftedilc.__file__).parents[1] / "examples/data/unbalance_law.json"
    >>> model = unbalance_model(load_law(stored, 80))
    >>> model.N, model.n_in, model.n                 # error and input samples, loop states
    (75, 80, 5)
    >>> unbalance_model(object())
    Traceback (most recent call last):
    ...
    liftedilc.errors.SystemTypeError: ...
    """
    loop = bearing_loop() if loop is None else loop
    return noreset_model(loop.loop.system, law, input_index=0, output_index=0)


@dataclass(frozen=True)
class UnbalanceRun:
    """Revolutions back to back: per revolution the rms displacement over the whole
    revolution (``rms``), the rms error on the law's window (``error_rms``), and the peak
    coil voltage and current deviation.

    Made by :func:`run_back_to_back`; one entry per revolution ``k = 0 .. trials``.

    Parameters
    ----------
    rms : ndarray
        rms displacement over each whole revolution [m].
    error_rms : ndarray
        rms error on the law's error window [m].
    peak_voltage : ndarray
        Largest ``|v|`` of the coil voltage [V].
    peak_current : ndarray
        Largest ``|i|`` of the coil current deviation from the bias current [A] (0 for
        the linear model, which has no current state).
    errors : ndarray, shape (trials + 1, N)
        The errors ``e_k = 0 - x`` on the law's window [m].
    model : str
        ``"linear"`` or ``"nonlinear"``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.amb.unbalance import UnbalanceRun
    >>> run = UnbalanceRun(np.ones(2), np.ones(2), np.zeros(2), np.zeros(2),
    ...                    np.zeros((2, 3)), "linear")
    >>> run.errors.shape, run.model
    ((2, 3), 'linear')
    """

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
    time. Run sample by sample, independently of every lifted map.

    Parameters
    ----------
    law : LearningLaw
        The law (``update(u, e)``, ``N``, ``input_length``).
    disturbance : PeriodicDisturbance
        The force (:func:`unbalance_disturbance`).
    trials : int
        Learning trials (``trials + 1`` revolutions are run).
    nonlinear : bool
        The nonlinear bearing (RK4 of the force law) instead of the linear model;
        keyword-only, as all that follow.
    learn : bool
        Update the law after each revolution (``False``: ``u = 0`` throughout).
    loop : BearingLoop, optional
        The inner loop (default: :func:`~liftedilc.apps.amb.robust.bearing_loop` of
        ``params`` at ``dt``).
    params : AMBParameters
        The bearing.
    dt : float
        Sample time [s].
    substeps : int
        RK4 steps per sample of the nonlinear bearing (one is accurate to about 1e-9
        relative here: the fastest pole times ``dt`` is 0.04).

    Returns
    -------
    UnbalanceRun
        Per revolution: rms displacement and error, peak voltage and current, the errors.

    Raises
    ------
    PhysicalLimitError
        When the rotor touches the magnet (the message names the revolution and sample).

    Examples
    --------
    Two revolutions of 80 samples (shorter than a revolution, to keep it quick) with the
    stored law, on the linear and the nonlinear bearing:

    >>> from pathlib import Path
    >>> import numpy as np, liftedilc
    >>> from liftedilc.apps.amb.unbalance import (load_law, rad_per_s, run_back_to_back,
    ...                                           unbalance_disturbance)
    >>> law = load_law(Path(liftedilc.__file__).parents[1]
    ...                / "examples/data/unbalance_law.json", 80)
    >>> d = unbalance_disturbance(rad_per_s(3000.0))
    >>> lin = run_back_to_back(law, d, 2, nonlinear=False)
    >>> nl = run_back_to_back(law, d, 2)
    >>> lin.errors.shape, nl.model, bool(np.allclose(nl.rms, lin.rms, rtol=1e-6))
    ((3, 75), 'nonlinear', True)
    >>> run_back_to_back(law, unbalance_disturbance(rad_per_s(3000.0), 0.1), 1)  # 10 cm
    Traceback (most recent call last):
    ...
    liftedilc.errors.PhysicalLimitError: revolution 1, sample 16: displacement |x| = ...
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
