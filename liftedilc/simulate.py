"""Trial simulation: lifted (trial map) and time domain (sample by sample).

Two independent computations of the same K trials:

* :func:`simulate_lifted` iterates the lifted recursion of :mod:`liftedilc.trialmap`
  (``e_k = T e_{k-1} + F_d (d_k - d_{k-1}) + c``), built from Toeplitz algebra.
* :func:`simulate_time_domain` runs the real-time loop sample by sample: the plant (ZOH
  state-space update, or any :class:`PlantModel` such as the bearing's nonlinear force
  law), and the discrete "controller" (inner feedback, the law's real-time filter
  ``law.realtime``, ESO, compensation) assembled by
  :func:`liftedilc.loops.realtime_controller`. Between trials the stored feedforward is
  ``law.update(u_{k-1}, e_{k-1})`` (for the current-iteration law ``u_{k-1} + Q e_{k-1}``).

Both use the learning law only through its interface (:mod:`liftedilc.laws.base`).

For the linear model both agree to rounding (tested to 1e-9 relative over 30 trials).
The disturbance is sampled at ``t_n = n dt`` and held over each sample (ZOH), which is
the assumption under which the ESO's sampled model is exact.

References: :func:`step_reference` and :func:`harmonic_reference` take every number from
the caller (the bearing paper's signals and its trial-varying disturbance are in
:mod:`liftedilc.apps.amb.signals`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import control as ct
import numpy as np

from liftedilc._validate import as_int, as_positive, as_vector
from liftedilc.errors import (
    DimensionError,
    InvalidChoiceError,
    ParameterError,
    PhysicalLimitError,
    SystemTypeError,
)
from liftedilc.laws.base import realtime_filter
from liftedilc.lifting import discretize
from liftedilc.loops import plant_matrices, realtime_controller
from liftedilc.trialmap import ILCScheme, TrialMap, trial_map


def step_reference(N: int, *, dt: float, amplitude: float) -> np.ndarray:
    """Step reference of height ``amplitude`` sampled at ``0..N`` (``N + 1`` samples).

    Parameters
    ----------
    N : int
        Trial length (samples); the reference has ``N + 1`` samples.
    dt : float
        Sample time (s); only checked (a step does not depend on it).
    amplitude : float
        Step height, in the unit of the plant output.

    Returns
    -------
    ndarray, shape (N+1,)
        ``amplitude`` at every sample (the step is already up at sample 0).

    Raises
    ------
    ParameterError
        If ``N < 1`` or ``dt`` is not positive.

    Examples
    --------
    >>> from liftedilc import step_reference
    >>> step_reference(3, dt=0.1, amplitude=2.0)
    array([2., 2., 2., 2.])
    """
    N = as_int(N, "N", minimum=1)
    as_positive(dt, "dt")
    return np.full(N + 1, float(amplitude))


def harmonic_reference(N: int, *, dt: float, amplitude: float, omega: float,
                       rate: float | None = None) -> np.ndarray:
    """``amplitude (1 - exp(-rate t)) sin(omega t)`` sampled at ``0..N``.

    Parameters
    ----------
    N : int
        Trial length (samples); the reference has ``N + 1`` samples, ``t = n dt``.
    dt : float
        Sample time (s).
    amplitude : float
        Amplitude, in the unit of the plant output.
    omega : float
        Angular frequency (rad/s).
    rate : float, optional
        Rate of the envelope ``1 - exp(-rate t)`` (1/s); ``None``: no envelope, a plain
        ``amplitude sin(omega t)``.

    Returns
    -------
    ndarray, shape (N+1,)
        The reference at ``t = 0, dt, ..., N dt`` (zero at ``t = 0``).

    Raises
    ------
    ParameterError
        If ``N < 1``, or ``dt`` or ``rate`` is not positive.

    Examples
    --------
    >>> from liftedilc import harmonic_reference
    >>> harmonic_reference(1000, dt=1e-5, amplitude=1e-5, omega=3000.0, rate=1200.0).shape
    (1001,)
    """
    N = as_int(N, "N", minimum=1)
    dt = as_positive(dt, "dt")
    t = dt * np.arange(N + 1)
    ramp = 1.0 if rate is None else 1 - np.exp(-as_positive(rate, "rate") * t)
    return amplitude * ramp * np.sin(omega * t)


@dataclass(frozen=True)
class TrialHistory:
    """Errors (and, in the time domain, signals) of trials ``0..K``.

    Attributes
    ----------
    errors : ndarray, shape (K+1, N) or (K+1, N p)
        Lifted errors ``e_k = r(1..N) - y_k(1..N)`` (``p`` channels: stacked time-major,
        ``[e(1) all outputs, e(2) all outputs, ...]``).
    method : str
        ``"lifted"``, ``"time-linear"`` or ``"time-nonlinear"``.
    voltage, ilc, d_hat : ndarray or None, shape (K+1, N)
        Applied voltage, ILC signal and disturbance estimate at samples ``0..N-1``
        (time domain only).
    """

    errors: np.ndarray
    method: str
    voltage: np.ndarray | None = None
    ilc: np.ndarray | None = None
    d_hat: np.ndarray | None = None

    def norms(self) -> np.ndarray:
        """``||e_k||_2`` per trial."""
        return np.linalg.norm(self.errors, axis=1)

    def max_abs(self) -> np.ndarray:
        """``max |e_k|`` per trial."""
        return np.max(np.abs(self.errors), axis=1)

    def plot(self, *, bound=None, title: str = ""):
        """``||e_k||_2`` per trial (log scale), optionally against a predicted bound.

        ``bound``: e.g. :func:`liftedilc.ultimate_bound` of the certified norm.
        Returns a matplotlib Figure (never shown; save it or embed it in a report).
        """
        from liftedilc.reporting.plots import plot_error_norms

        return plot_error_norms({f"||e_k||_2 ({self.method})": self.norms()},
                                bounds=None if bound is None else {"predicted bound": bound},
                                title=title)


def _disturbance(disturbance, N: int, dt: float, scheme: ILCScheme):
    t = dt * np.arange(N)
    if disturbance is None:
        return lambda k: np.zeros(N)
    if not callable(disturbance):
        raise SystemTypeError("disturbance must be a callable d(k, t) or None, got "
                              f"{type(disturbance).__name__}")
    if not scheme.has_disturbance_input:
        raise DimensionError("the scheme's plant has no disturbance input (inputs [u]); "
                             "give disturbance=None or a plant with inputs [u, d]")

    def d(k):
        return as_vector(disturbance(k, t), f"disturbance({k}, t)", length=N)
    return d


def simulate_lifted(scheme: ILCScheme | TrialMap, r, disturbance=None, trials: int = 30
                    ) -> TrialHistory:
    """Trials ``0..trials`` by the lifted recursion.

    Parameters
    ----------
    scheme : ILCScheme or TrialMap
    r : array_like, shape (N+1,)
        Reference sampled at ``0..N``; for a ``p x m`` block plant ``(N + 1) p`` entries
        stacked time-major, or shape ``(N + 1, p)`` (the errors are then ``p N`` long).
    disturbance : callable ``d(k, t)`` or None
    trials : int
        Number of learning trials ``K`` (trials ``0..K`` are returned).
    """
    tm = scheme if isinstance(scheme, TrialMap) else trial_map(scheme)
    N, dt = tm.N, tm.scheme.dt
    K = as_int(trials, "trials", minimum=0)
    r = tm.reference(r)
    d = _disturbance(disturbance, N, dt, tm.scheme)
    c = tm.constant(r)
    E = np.empty((K + 1, N * tm.outputs))
    d_prev = d(0)
    E[0] = tm.initial_error(r, d_prev)
    for k in range(1, K + 1):
        dk = d(k)
        E[k] = tm.step(E[k - 1], dk, d_prev) + c
        d_prev = dk
    return TrialHistory(errors=E, method="lifted")


def controller_system(scheme: ILCScheme) -> ct.StateSpace:
    """The discrete real-time controller: inputs ``[r, ff, y]``, outputs ``[v, u_ilc, d_hat]``.

    ``ff`` is the stored feedforward ``law.update(u_{k-1}, e_{k-1})``;
    ``u_ilc = ff + P (r - y)`` with ``P = law.realtime`` (zero without a real-time part).
    Built by :func:`liftedilc.loops.realtime_controller`.
    """
    return realtime_controller(scheme.dt, feedback=scheme.feedback,
                               learning_filter=realtime_filter(scheme.law),
                               observer=scheme.observer, compensation=scheme.compensation,
                               ilc_input=scheme.ilc_input)


def realtime_loop(scheme: ILCScheme) -> ct.StateSpace:
    """Controller and ZOH plant closed: inputs ``[r, ff, d]``, outputs ``[y, v, u_ilc, d_hat]``.

    Built by :func:`liftedilc.loops.realtime_loop` (the one place the loop is assembled).
    """
    return scheme.realtime_loop()


class PlantModel(Protocol):
    """A sampled plant for :func:`simulate_time_domain` (e.g. a nonlinear model).

    ``step(x, v, d)`` advances the state over one sample under the held input ``v`` and
    disturbance ``d`` (raising :class:`~liftedilc.errors.PhysicalLimitError` when the
    model leaves its valid range); ``output(x)`` is the measured output; ``n_states`` the
    state dimension; ``name`` labels the run.
    """

    name: str
    n_states: int

    def step(self, x: np.ndarray, v: float, d: float) -> np.ndarray: ...

    def output(self, x: np.ndarray) -> float: ...


def _simulate_block(scheme: ILCScheme, r, disturbance, K: int) -> TrialHistory:
    """A ``p x m`` block plant sample by sample: the ZOH state update, the inner controller
    ``v = K (rho - y)`` when there is one, and the stored feedforward ``law.update(u_{k-1},
    e_{k-1})`` (time-major) as setpoint correction or added input (``ilc_input``)."""
    N, (p, m) = scheme.N, scheme.channels
    if disturbance is not None:
        _disturbance(disturbance, N, scheme.dt, scheme)     # raises: no disturbance input
    r = np.asarray(r, dtype=float)
    r = as_vector(r.ravel() if r.shape == (N + 1, p) else r, "r", length=(N + 1) * p)
    pd = discretize(scheme.plant, scheme.dt)
    A, B, C = (np.asarray(M, float) for M in (pd.A, pd.B, pd.C))
    if np.any(np.asarray(pd.D, float) != 0):
        raise ParameterError("the block plant has a direct feedthrough (D != 0): the trial "
                             "window y(1..N) against u(0..N-1) needs a strictly proper plant")
    fb = None if scheme.feedback is None else ct.ss(scheme.feedback)
    Ak, Bk, Ck, Dk = (np.zeros((0, 0)), np.zeros((0, p)), np.zeros((m, 0)), np.zeros((m, p))) \
        if fb is None else (np.asarray(M, float) for M in (fb.A, fb.B, fb.C, fb.D))
    setpoint = scheme.ilc_input == "setpoint"
    if setpoint and fb is None:
        raise InvalidChoiceError("ilc_input='setpoint' needs an inner feedback (feedback=None)")
    q = p if setpoint else m                                # channels of the ILC signal
    E, V, U = np.empty((K + 1, N * p)), np.empty((K + 1, N * m)), np.empty((K + 1, N * q))
    ff = np.zeros(N * q)
    for k in range(K + 1):
        x, xk = np.zeros(A.shape[0]), np.zeros(Ak.shape[0])
        y = np.empty((N + 1, p))
        for n in range(N + 1):
            y[n] = C @ x
            if n == N:
                break
            f = ff[n * q:(n + 1) * q]
            eps = r[n * p:(n + 1) * p] - y[n] + (f if setpoint else 0.0)
            v = Ck @ xk + Dk @ eps + (0.0 if setpoint else f)
            xk = Ak @ xk + Bk @ eps
            V[k, n * m:(n + 1) * m] = v
            x = A @ x + B @ v
        E[k] = r[p:] - y[1:].ravel()
        U[k] = ff
        ff = np.asarray(scheme.law.update(U[k], E[k]), dtype=float)
    return TrialHistory(errors=E, method="time-linear", voltage=V, ilc=U)


def simulate_time_domain(scheme: ILCScheme, r, disturbance=None, trials: int = 30, *,
                         plant_model: PlantModel | None = None) -> TrialHistory:
    """Trials ``0..trials`` sample by sample in the time domain.

    ``plant_model=None``: the ZOH-sampled linear plant of ``scheme``. Otherwise any
    :class:`PlantModel` (for example the bearing's nonlinear force law,
    :class:`liftedilc.apps.amb.AMBNonlinearPlant`), sampled at ``scheme.dt``; a
    :class:`~liftedilc.errors.PhysicalLimitError` it raises is re-raised with the trial and
    sample where it happened. A ``p x m`` block plant runs its ZOH state-space update with
    the ``m x p`` inner controller (if any) and the stored feedforward; signals are stacked
    time-major (``errors`` ``(K + 1, N p)``, ``voltage`` ``(K + 1, N m)``, ``ilc`` ``N p`` or
    ``N m`` per trial for ``ilc_input="setpoint"`` or ``"voltage"``).
    """
    N, dt = scheme.N, scheme.dt
    K = as_int(trials, "trials", minimum=0)
    if scheme.channels != (1, 1):
        if plant_model is not None:
            raise SystemTypeError("a PlantModel is single-channel; the scheme's plant is "
                                  f"{scheme.channels[0]} x {scheme.channels[1]}: give "
                                  "plant_model=None (the ZOH-sampled linear plant)")
        return _simulate_block(scheme, r, disturbance, K)
    r = as_vector(r, "r", length=N + 1)
    d = _disturbance(disturbance, N, dt, scheme)
    ctrl = controller_system(scheme)
    Ac, Bc, Cc, Dc = (np.asarray(M, float) for M in (ctrl.A, ctrl.B, ctrl.C, ctrl.D))
    if plant_model is None:
        Ap, Bp, Cp, _ = plant_matrices(scheme.plant, dt)
        Cp = Cp.ravel()

        def plant_step(x, v, dn):
            return Ap @ x + Bp[:, 0] * v + Bp[:, 1] * dn

        def plant_output(x):
            return Cp @ x
        nx, model = Ap.shape[0], "linear"
    else:
        plant_step, plant_output = plant_model.step, plant_model.output
        nx, model = int(plant_model.n_states), str(plant_model.name)
    E = np.empty((K + 1, N))
    V = np.empty((K + 1, N))
    U = np.empty((K + 1, N))
    DH = np.empty((K + 1, N))
    ff = np.zeros(N + 1)
    for k in range(K + 1):
        dk = np.concatenate([d(k), [0.0]])
        xp = np.zeros(nx)
        xc = np.zeros(Ac.shape[0])
        y = np.empty(N + 1)
        u_ilc = np.empty(N + 1)
        for n in range(N + 1):
            y[n] = plant_output(xp)
            inp = np.array([r[n], ff[n], y[n]])
            out = Cc @ xc + Dc @ inp
            xc = Ac @ xc + Bc @ inp
            u_ilc[n] = out[1]
            if n < N:
                V[k, n], DH[k, n] = out[0], out[2]
                try:
                    xp = plant_step(xp, out[0], dk[n])
                except PhysicalLimitError as exc:
                    raise PhysicalLimitError(
                        f"trial {k}, t = {n * dt:.6g} s (sample {n}): {exc}") from exc
        E[k] = r[1:] - y[1:]
        U[k] = u_ilc[:N]
        ff = np.concatenate([scheme.law.update(U[k], E[k]), [0.0]])
    return TrialHistory(errors=E, method=f"time-{model}", voltage=V, ilc=U, d_hat=DH)


__all__ = ["PlantModel", "step_reference", "harmonic_reference", "TrialHistory",
           "simulate_lifted", "controller_system", "realtime_loop", "simulate_time_domain"]

