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

    Returned by :func:`simulate_lifted` and :func:`simulate_time_domain`.

    Parameters
    ----------
    errors : ndarray, shape (K+1, N) or (K+1, N p)
        Lifted errors ``e_k = r(1..N) - y_k(1..N)`` (``p`` channels: stacked time-major,
        ``[e(1) all outputs, e(2) all outputs, ...]``).
    method : str
        ``"lifted"``, ``"time-linear"`` or ``"time-nonlinear"``.
    voltage, ilc, d_hat : ndarray or None, shape (K+1, N)
        Applied voltage, ILC signal and disturbance estimate at samples ``0..N-1``
        (time domain only).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc import TrialHistory
    >>> h = TrialHistory(errors=np.array([[3.0, 4.0], [0.3, -0.4]]), method="lifted")
    >>> h.norms(), h.max_abs()
    (array([5. , 0.5]), array([4. , 0.4]))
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

    def plot(self, *, bound=None, title: str = "", ax=None):
        """``||e_k||_2`` per trial (log scale), optionally against a predicted bound.

        Parameters
        ----------
        bound : array_like, optional
            A bound per trial, e.g. :func:`liftedilc.ultimate_bound` of the certified norm.
        title : str
            Axes title.
        ax : matplotlib Axes, optional
            Draw into this axes; by default a new figure.

        Returns
        -------
        matplotlib.figure.Figure
            The figure drawn into (never shown; save it or embed it in a report).
        """
        from liftedilc.reporting.plots import plot_error_norms

        return plot_error_norms({f"||e_k||_2 ({self.method})": self.norms()},
                                bounds=None if bound is None else {"predicted bound": bound},
                                title=title, ax=ax)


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
        The scheme (its trial map is built) or a trial map already built.
    r : array_like, shape (N+1,)
        Reference sampled at ``0..N``; for a ``p x m`` block plant ``(N + 1) p`` entries
        stacked time-major, or shape ``(N + 1, p)`` (the errors are then ``p N`` long).
    disturbance : callable ``d(k, t)`` or None
        Disturbance of trial ``k`` at the times ``t = n dt``, ``n = 0..N-1`` (held over
        each sample); ``None``: no disturbance.
    trials : int
        Number of learning trials ``K`` (trials ``0..K`` are returned).

    Returns
    -------
    TrialHistory
        The errors ``e_0 .. e_K`` (``method="lifted"``; no time signals).

    Raises
    ------
    ParameterError
        If ``trials`` is negative.
    DimensionError
        If ``r`` has the wrong length, or a disturbance is given for a plant without
        disturbance input.
    SystemTypeError
        If ``disturbance`` is not callable.
    UnstableLoopError
        If a scheme is given and its real-time loop is unstable (from :func:`trial_map`).

    Examples
    --------
    >>> import control as ct
    >>> msd = ct.ss([[0, 1], [-4, -0.4]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    >>> from liftedilc import ILCScheme, current_iteration_law
    >>> law = current_iteration_law(None, 50.0, 100, dt=0.01)
    >>> scheme = ILCScheme(plant=msd, dt=0.01, N=100, law=law, ilc_input="voltage")
    >>> import numpy as np
    >>> from liftedilc import simulate_lifted
    >>> h = simulate_lifted(scheme, np.ones(101), trials=5)
    >>> h.errors.shape, float(h.norms()[0])    # no feedback: e_0 = r(1..N), norm sqrt(100)
    ((6, 100), 10.0)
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

    Parameters
    ----------
    scheme : ILCScheme
        A single-channel scheme.

    Returns
    -------
    control.StateSpace
        The discrete controller at ``scheme.dt``.

    Examples
    --------
    >>> import control as ct
    >>> msd = ct.ss([[0, 1], [-4, -0.4]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    >>> from liftedilc import ILCScheme, current_iteration_law
    >>> law = current_iteration_law(None, 50.0, 100, dt=0.01)
    >>> scheme = ILCScheme(plant=msd, dt=0.01, N=100, law=law, ilc_input="voltage")
    >>> from liftedilc.simulate import controller_system
    >>> ctrl = controller_system(scheme)
    >>> ctrl.input_labels, ctrl.output_labels
    (['r', 'ff', 'y'], ['v', 'u_ilc', 'd_hat'])
    """
    return realtime_controller(dt=scheme.dt, feedback=scheme.feedback,
                               learning_filter=realtime_filter(scheme.law),
                               observer=scheme.observer, compensation=scheme.compensation,
                               ilc_input=scheme.ilc_input)


def realtime_loop(scheme: ILCScheme) -> ct.StateSpace:
    """Controller and ZOH plant closed: inputs ``[r, ff, d]``, outputs ``[y, v, u_ilc, d_hat]``.

    Built by :func:`liftedilc.loops.realtime_loop` (the one place the loop is assembled).

    Parameters
    ----------
    scheme : ILCScheme
        A single-channel scheme.

    Returns
    -------
    control.StateSpace
        The discrete closed loop at ``scheme.dt``.

    Raises
    ------
    SystemTypeError
        If the scheme's plant is multichannel.

    Examples
    --------
    >>> import control as ct
    >>> msd = ct.ss([[0, 1], [-4, -0.4]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    >>> from liftedilc import ILCScheme, current_iteration_law
    >>> law = current_iteration_law(None, 50.0, 100, dt=0.01)
    >>> scheme = ILCScheme(plant=msd, dt=0.01, N=100, law=law, ilc_input="voltage")
    >>> from liftedilc.simulate import realtime_loop
    >>> realtime_loop(scheme).output_labels
    ['y', 'v', 'u_ilc', 'd_hat']
    """
    return scheme.realtime_loop()


class PlantModel(Protocol):
    """A sampled plant for :func:`simulate_time_domain` (e.g. a nonlinear model).

    ``step(x, v, d)`` advances the state over one sample under the held input ``v`` and
    disturbance ``d`` (raising :class:`~liftedilc.errors.PhysicalLimitError` when the
    model leaves its valid range); ``output(x)`` is the measured output; ``n_states`` the
    state dimension; ``name`` labels the run.

    Examples
    --------
    A first-order plant written by hand runs like the linear model:

    >>> import control as ct
    >>> msd = ct.ss([[0, 1], [-4, -0.4]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    >>> from liftedilc import ILCScheme, current_iteration_law
    >>> law = current_iteration_law(None, 50.0, 100, dt=0.01)
    >>> scheme = ILCScheme(plant=msd, dt=0.01, N=100, law=law, ilc_input="voltage")
    >>> import numpy as np
    >>> from liftedilc import simulate_time_domain
    >>> A, B = np.array([[0.9]]), np.array([[0.1, 0.0]])
    >>> class Lag:
    ...     name, n_states = "lag", 1
    ...     def step(self, x, v, d):
    ...         return A @ x + B[:, 0] * v + B[:, 1] * d
    ...     def output(self, x):
    ...         return float(x[0])
    >>> simulate_time_domain(scheme, np.ones(101), trials=1, plant_model=Lag()).method
    'time-lag'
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
    pd = discretize(scheme.plant, dt=scheme.dt)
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

    Parameters
    ----------
    scheme : ILCScheme
        The scheme to run.
    r : array_like, shape (N+1,)
        Reference sampled at ``0..N`` (block plant: ``(N + 1) p`` entries time-major, or
        shape ``(N + 1, p)``).
    disturbance : callable ``d(k, t)`` or None
        Disturbance of trial ``k`` at ``t = n dt``, held over each sample.
    trials : int
        Number of learning trials ``K`` (trials ``0..K`` are returned).
    plant_model : PlantModel or None
        A sampled plant to run instead of the linear ZOH model (single channel only).

    Returns
    -------
    TrialHistory
        Errors and the time signals ``voltage``, ``ilc`` (and ``d_hat`` for one channel);
        ``method`` is ``"time-linear"`` or ``"time-<plant_model.name>"``.

    Raises
    ------
    ParameterError
        If ``trials`` is negative, or a block plant has a direct feedthrough.
    DimensionError
        If ``r`` has the wrong length, or a disturbance is given for a plant without
        disturbance input.
    SystemTypeError
        If ``disturbance`` is not callable, or a ``plant_model`` is given for a block plant.
    InvalidChoiceError
        If a block scheme has ``ilc_input="setpoint"`` without feedback.
    PhysicalLimitError
        If ``plant_model`` leaves its valid range (the trial and time are named).

    Examples
    --------
    The time-domain run agrees with the lifted recursion to rounding:

    >>> import control as ct
    >>> msd = ct.ss([[0, 1], [-4, -0.4]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    >>> from liftedilc import ILCScheme, current_iteration_law
    >>> law = current_iteration_law(None, 50.0, 100, dt=0.01)
    >>> scheme = ILCScheme(plant=msd, dt=0.01, N=100, law=law, ilc_input="voltage")
    >>> import numpy as np
    >>> from liftedilc import simulate_lifted, simulate_time_domain
    >>> r = np.sin(0.05 * np.arange(101))
    >>> t = simulate_time_domain(scheme, r, trials=3)
    >>> l = simulate_lifted(scheme, r, trials=3)
    >>> t.method, bool(np.allclose(t.errors, l.errors, rtol=0, atol=1e-12))
    ('time-linear', True)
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
        Ap, Bp, Cp, _ = plant_matrices(scheme.plant, dt=dt)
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

