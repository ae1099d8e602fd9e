r"""Disturbances periodic in the machine, not necessarily in the trial.

A rotor's unbalance force ``m_u e Omega^2 sin(Omega t + phi)`` repeats every revolution,
``2 pi / Omega`` seconds. Trials of ``N_u`` samples back to back (:mod:`liftedilc.noreset`)
see it as the same signal every trial only when a trial lasts an integer number of
periods (``Omega N_u dt`` a multiple of ``2 pi``: the trial is *synchronized*). Otherwise
trial ``k`` sees ``d_k(m) = A sin(Omega m dt + phi + k theta)`` with the phase drift per
trial

.. math::

    \theta = \Omega N_u \, dt \pmod{2\pi},

and the forcing of the trial recursion rotates: ``z_{k+1} = M z_k + Im(c e^{j theta k})``.
Its steady state is ``z_k = Im(Z e^{j theta k})`` with ``Z = (e^{j theta} I - M)^{-1} c``:
the law learns a signal that has moved on by the time it is applied, and the converged
error can be larger than with feedback alone. :func:`converged_error` computes it (trials
back to back until the transient has died out) with and without learning, and
:func:`check_trial_periodic` warns (:class:`~liftedilc.errors.NotTrialPeriodicWarning`)
with the drift and the expected gain instead of letting a trial-invariant premise stand.
The derivation is in ``docs/theory/no-reset.md``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from liftedilc._validate import as_int, as_positive
from liftedilc.errors import (
    DimensionError,
    NonFiniteError,
    NotTrialPeriodicWarning,
    ParameterError,
)
from liftedilc.noreset import NoResetModel, simulate_noreset

#: A drift per trial below this (rad, after wrapping to (-pi, pi]) counts as synchronized:
#: over 1e4 trials it moves the disturbance by at most 1e-5 rad.
PERIODIC_PHASE_TOL = 1e-9


@dataclass(frozen=True)
class PeriodicDisturbance:
    """``d(t) = amplitude sin(omega t + phase)`` on exogenous input ``channel`` (machine time).

    Parameters
    ----------
    amplitude : float
        In the unit of the disturbance input (N for a force).
    omega : float
        rad/s.
    phase : float
        rad at ``t = 0`` (the start of trial 0).
    channel : int
        Index among the model's exogenous inputs (:attr:`NoResetModel.Bw` columns).

    Raises
    ------
    NonFiniteError
        If ``amplitude``, ``omega`` or ``phase`` is not a finite number.
    ParameterError
        If ``omega`` is not positive or ``channel`` is negative.

    Examples
    --------
    >>> import math
    >>> from liftedilc.periodic import PeriodicDisturbance
    >>> d = PeriodicDisturbance(1.0, 2 * math.pi * 50.0)
    >>> d.samples_per_period(dt=1e-5)
    2000.0
    >>> round(d.drift(2000, dt=1e-5), 12), round(d.drift(500, dt=1e-5), 6)
    (0.0, 1.570796)
    """

    amplitude: float
    omega: float
    phase: float = 0.0
    channel: int = 0

    def __post_init__(self):
        for name in ("amplitude", "omega", "phase"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise NonFiniteError(f"{name} must be a finite number, got {v!r}")
        as_positive(self.omega, "omega")
        as_int(self.channel, "channel", minimum=0)

    def samples_per_period(self, *, dt: float) -> float:
        """``2 pi / (omega dt)``."""
        return 2 * math.pi / (self.omega * as_positive(dt, "dt"))

    def drift(self, n_in: int, *, dt: float) -> float:
        """Phase drift per trial ``theta`` (rad, wrapped to ``(-pi, pi]``)."""
        theta = math.fmod(self.omega * as_int(n_in, "n_in", minimum=1) * dt, 2 * math.pi)
        if theta > math.pi:
            theta -= 2 * math.pi
        return theta

    def trial_periodic(self, n_in: int, *, dt: float) -> bool:
        """True when the drift per trial is below :data:`PERIODIC_PHASE_TOL`."""
        return abs(self.drift(n_in, dt=dt)) <= PERIODIC_PHASE_TOL

    def trial(self, k: int, n_in: int, *, dt: float, q: int) -> np.ndarray:
        """The ``(n_in, q)`` exogenous input of trial ``k`` (back to back from ``t = 0``)."""
        if self.channel >= q:
            raise DimensionError(f"channel {self.channel} out of range: the model has {q} "
                                 "exogenous inputs")
        t = (k * n_in + np.arange(n_in)) * dt
        w = np.zeros((n_in, q))
        w[:, self.channel] = self.amplitude * np.sin(self.omega * t + self.phase)
        return w


@dataclass(frozen=True)
class ConvergedError:
    """RMS errors per trial with and without learning, and what they mean.

    ``learning`` and ``feedback``: rms of ``e_k`` over the trials run; ``converged`` and
    ``feedback_only``: their mean over the last ``tail`` trials; ``gain = converged /
    feedback_only`` (below 1: learning helps); ``theta``: the drift per trial.

    Returned by :func:`converged_error`.

    Parameters
    ----------
    learning, feedback : ndarray
        RMS error per trial with and without learning.
    converged, feedback_only : float
        Their means over the last ``tail`` trials.
    gain : float
        ``converged / feedback_only`` (``inf`` when ``feedback_only`` is 0).
    theta : float
        Phase drift of the disturbance per trial (rad, in ``(-pi, pi]``).
    synchronized : bool
        Whether the drift is below :data:`PERIODIC_PHASE_TOL`.
    samples_per_period : float
        ``2 pi / (omega dt)``.

    Examples
    --------
    >>> import control as ct, math
    >>> from liftedilc import p_type
    >>> from liftedilc.laws import ArimotoLaw
    >>> from liftedilc.noreset import noreset_model
    >>> from liftedilc.periodic import PeriodicDisturbance, converged_error
    >>> loop = ct.ss([[0.5]], [[1.0, 0.5]], [[0.5]], [[0, 0]], 1.0)   # inputs [u, w]
    >>> m = noreset_model(loop, ArimotoLaw(p_type(1.0, 20)))
    >>> c = converged_error(m, PeriodicDisturbance(1.0, 2 * math.pi / 15), trials=60)
    >>> print(c.describe())
    not synchronized: the disturbance phase moves by 2.094 rad (0.3333 revolution) per
    trial; 15 samples per period; the disturbance alone (r = 0): converged rms error 0.5897
    with learning vs 0.3036 without learning (u = 0) (gain 1.942) (mean over the last 10
    of 60 trials back to back; both runs start from rest)
    """

    learning: np.ndarray
    feedback: np.ndarray
    converged: float
    feedback_only: float
    gain: float
    theta: float
    synchronized: bool
    samples_per_period: float
    #: Whether the run included a nonzero reference (else: the disturbance alone, r = 0).
    reference: bool = False
    #: ``"rest"`` (both runs from a zero state) or ``"feedback"`` (both from the feedback
    #: loop's periodic steady state under the disturbance: the run without learning is
    #: settled from its first trial, exactly).
    start: str = "rest"
    #: Trials run after trial 0, and the tail averaged.
    trials: int = 0
    tail: int = 0

    def signals(self) -> str:
        """What the rms values are of: the reference and the disturbance, or ``r = 0``."""
        return ("reference and disturbance" if self.reference
                else "the disturbance alone (r = 0)")

    def describe(self) -> str:
        state = "synchronized" if self.synchronized else (
            f"not synchronized: the disturbance phase moves by {self.theta:.4g} rad "
            f"({self.theta / (2 * math.pi):.4g} revolution) per trial")
        how = "" if not self.trials else (
            f" (mean over the last {self.tail} of {self.trials} trials back to back"
            # (That steady state is the disturbance's: with a reference the run without
            # learning still settles its trial-periodic part, at the loop's own rate.)
            + (("; both runs start in the feedback loop's periodic steady state under the "
                "disturbance" + ("" if self.reference else
                                 ", so the run without learning is settled"))
               if self.start == "feedback" else "; both runs start from rest") + ")")
        return (f"{state}; {self.samples_per_period:.6g} samples per period; {self.signals()}:"
                f" converged rms error {self.converged:.4g} with learning vs "
                f"{self.feedback_only:.4g} without learning (u = 0) (gain {self.gain:.4g})"
                + how)


def feedback_steady_state(model: NoResetModel, disturbance: PeriodicDisturbance
                          ) -> np.ndarray:
    """The loop state at the start of trial 0 in the periodic steady state without learning.

    With ``u = 0`` the state obeys ``x_{k+1} = Phi x_k + Gamma_w w_k`` and the disturbance
    of trial ``k`` is ``w_k = Im(W e^{j theta k})`` (``W`` the complex trial signal,
    ``theta = omega n_in dt``); its steady state is ``x_k = Im(X e^{j theta k})`` with
    ``X = (e^{j theta} I - Phi)^{-1} Gamma_w W`` (``Phi`` is stable: the loop is).

    Parameters
    ----------
    model : NoResetModel
        The back-to-back model.
    disturbance : PeriodicDisturbance
        The machine-periodic exogenous input.

    Returns
    -------
    numpy.ndarray, shape (n,)
        ``x_0 = Im(X)``.

    Examples
    --------
    >>> import control as ct, math, numpy as np
    >>> from liftedilc import p_type
    >>> from liftedilc.laws import ArimotoLaw
    >>> from liftedilc.noreset import noreset_model, simulate_noreset
    >>> from liftedilc.periodic import PeriodicDisturbance, feedback_steady_state
    >>> loop = ct.ss([[0.5]], [[1.0, 0.5]], [[0.5]], [[0, 0]], 1.0)   # inputs [u, w]
    >>> m = noreset_model(loop, ArimotoLaw(p_type(1.0, 20)))
    >>> d = PeriodicDisturbance(1.0, 2 * math.pi / 15)
    >>> x0 = feedback_steady_state(m, d)
    >>> h = simulate_noreset(m, None, lambda k: d.trial(k, 20, dt=1.0, q=1), 3, x0=x0,
    ...                      learn=False)
    >>> bool(np.allclose(h.states[3], feedback_steady_state(m, d.__class__(
    ...     1.0, d.omega, d.omega * 60.0))))         # trial 3 starts at phase 3 * 20 omega
    True
    """
    q = model.Bw.shape[1]
    if model.n == 0 or q == 0:
        return np.zeros(model.n)
    # Im(W): the trial as given; Re(W): the same with a quarter period of phase lead.
    w_im = disturbance.trial(0, model.n_in, dt=model.dt, q=q)
    w_re = type(disturbance)(disturbance.amplitude, disturbance.omega,
                             disturbance.phase + math.pi / 2, disturbance.channel).trial(
        0, model.n_in, dt=model.dt, q=q)
    g = model.Gamma_w @ (w_re.ravel() + 1j * w_im.ravel())
    z = np.exp(1j * disturbance.omega * model.n_in * model.dt)
    X = np.linalg.solve(z * np.eye(model.n) - model.Phi, g)
    return np.asarray(X.imag, float)


def converged_error(model: NoResetModel, disturbance: PeriodicDisturbance, *,
                    trials: int = 100, tail: int = 10, r=None,
                    start: str = "rest") -> ConvergedError:
    """Trials back to back under ``disturbance``, with and without learning (module docs).

    The steady state is reached when the transient ``M^k z_0`` has died out: for a map
    certified with bound ``b`` after about ``log(1e-6) / log(b)`` trials; ``trials`` must
    cover it (the last ``tail`` trials are averaged).

    Parameters
    ----------
    model : NoResetModel
        The back-to-back model (:func:`liftedilc.noreset.noreset_model`).
    disturbance : PeriodicDisturbance
        The machine-periodic exogenous input.
    trials : int
        Trials to run (at least 1).
    tail : int
        Trials averaged at the end (at most ``trials``).
    r : array_like (N,) or None
        Reference on the error window (zero by default).
    start : {"rest", "feedback"}
        Where both runs start: from a zero state, or in the feedback loop's periodic
        steady state under the disturbance (:func:`feedback_steady_state`; the run without
        learning is then settled from trial 0, and the learning transient is the map's).

    Returns
    -------
    ConvergedError
        RMS errors with and without learning and the gain of learning.

    Raises
    ------
    ParameterError
        If ``trials`` or ``tail`` is below 1.
    DimensionError
        If ``disturbance.channel`` is not an exogenous input of ``model``.

    Examples
    --------
    A synchronized disturbance (20 samples per period, trials of 20 samples) is learned
    away; one that drifts by a third of a period per trial is made worse:

    >>> import control as ct, math
    >>> from liftedilc import p_type
    >>> from liftedilc.laws import ArimotoLaw
    >>> from liftedilc.noreset import noreset_model
    >>> from liftedilc.periodic import PeriodicDisturbance, converged_error
    >>> loop = ct.ss([[0.5]], [[1.0, 0.5]], [[0.5]], [[0, 0]], 1.0)   # inputs [u, w]
    >>> m = noreset_model(loop, ArimotoLaw(p_type(1.0, 20)))
    >>> sync = converged_error(m, PeriodicDisturbance(1.0, 2 * math.pi / 20), trials=60)
    >>> sync.synchronized, bool(sync.gain < 1e-6)
    (True, True)
    >>> drift = converged_error(m, PeriodicDisturbance(1.0, 2 * math.pi / 15), trials=60)
    >>> drift.synchronized, round(drift.gain, 3)
    (False, 1.942)
    """
    K = as_int(trials, "trials", minimum=1)
    tail = min(as_int(tail, "tail", minimum=1), K)
    if start not in ("rest", "feedback"):
        raise ParameterError(f"start must be 'rest' or 'feedback', got {start!r}")
    q = model.Bw.shape[1]

    def w(k):
        return disturbance.trial(k, model.n_in, dt=model.dt, q=q)
    x0 = feedback_steady_state(model, disturbance) if start == "feedback" else None
    learn = simulate_noreset(model, r, w, K, x0=x0).rms()
    fb = simulate_noreset(model, r, w, K, x0=x0, learn=False).rms()
    conv, base = float(np.mean(learn[-tail:])), float(np.mean(fb[-tail:]))
    with_r = r is not None and bool(np.any(np.asarray(r, float) != 0))
    return ConvergedError(learn, fb, conv, base, conv / base if base > 0 else math.inf,
                          disturbance.drift(model.n_in, dt=model.dt),
                          disturbance.trial_periodic(model.n_in, dt=model.dt),
                          disturbance.samples_per_period(dt=model.dt), reference=with_r,
                          start=start, trials=K, tail=tail)


def check_trial_periodic(disturbance: PeriodicDisturbance, n_in: int, *, dt: float,
                         result: ConvergedError | None = None, stacklevel: int = 2) -> bool:
    """Warn (:class:`NotTrialPeriodicWarning`) when ``disturbance`` is not trial-periodic.

    Returns True when it is. ``result``: a :func:`converged_error` whose expected gain of
    learning the warning quotes.

    Parameters
    ----------
    disturbance : PeriodicDisturbance
        The machine-periodic disturbance.
    n_in : int
        Trial length in machine samples (the law's input window).
    dt : float
        Sample time (s).
    result : ConvergedError, optional
        Quoted in the warning.
    stacklevel : int
        Passed to :func:`warnings.warn`.

    Returns
    -------
    bool
        True when the disturbance repeats every trial (no warning).

    Warns
    -----
    NotTrialPeriodicWarning
        When the phase drifts by more than :data:`PERIODIC_PHASE_TOL` per trial.

    Examples
    --------
    >>> import math, warnings
    >>> from liftedilc.periodic import PeriodicDisturbance, check_trial_periodic
    >>> check_trial_periodic(PeriodicDisturbance(1.0, 2 * math.pi / 20), 20, dt=1.0)
    True
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     check_trial_periodic(PeriodicDisturbance(1.0, 2 * math.pi / 15), 20, dt=1.0)
    False
    >>> caught[0].category.__name__
    'NotTrialPeriodicWarning'
    """
    if disturbance.trial_periodic(n_in, dt=dt):
        return True
    theta = disturbance.drift(n_in, dt=dt)
    spp = disturbance.samples_per_period(dt=dt)
    msg = (f"the periodic disturbance ({spp:.6g} samples per period) is not periodic in the "
           f"trial of {n_in} samples: its phase moves by {theta:.4g} rad "
           f"({theta / (2 * math.pi):.4g} period) per trial, so the trial map's fixed point "
           "does not describe it; synchronize the trial: it must last an integer number of "
           f"periods and of samples (one period is {spp:.6g} samples)")
    if result is not None:
        msg += (f"; expected gain of learning on it: {result.gain:.4g} (converged rms "
                f"{result.converged:.4g} vs {result.feedback_only:.4g} without learning)")
    warnings.warn(msg, NotTrialPeriodicWarning, stacklevel=stacklevel)
    return False


__all__ = ["PERIODIC_PHASE_TOL", "PeriodicDisturbance", "ConvergedError", "converged_error",
           "feedback_steady_state", "check_trial_periodic"]
