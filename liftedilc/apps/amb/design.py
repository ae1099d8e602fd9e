"""The bearing's design choices on the generic core: inner loop, ESO poles, compensation.

Each function here is a generic core routine called with the bearing's numbers, so that
the core never defaults to them:

* :func:`amb_feedback`: :func:`liftedilc.loops.place_feedback` with all five closed-loop
  poles at ``-wc`` (``wc = 2000`` rad/s by default).
* :func:`amb_eso_poles` and :func:`amb_eso`: :func:`liftedilc.observers.design_eso` with
  distinct discrete poles ``exp(-dt {R/Ls, 4000, 5000, 6000})``; the pole at the coil pole
  ``R/Ls`` cancels the slow zero of the disturbance channel seen by the observer.
* :func:`amb_compensation_gain`: the causal filtered compensation
  ``T_f(s) = -(R + Ls s/(tau s + 1))/ki`` (the paper's Eq. 33 ``Theta1^-1 Theta2`` is
  improper and has the wrong sign; ``"static"`` is its DC value ``-R/ki``).
* :class:`AMBNonlinearPlant`: the force law of Eq. 3 (corrected sign) as a
  :class:`liftedilc.simulate.PlantModel`, integrated by RK4.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np

from liftedilc._validate import as_int, as_positive, as_vector, check_choice
from liftedilc.errors import PhysicalLimitError
from liftedilc.loops import FeedbackDesign, place_feedback
from liftedilc.observers import ESO, design_eso, eso_from_gain
from liftedilc.trialmap import COMPENSATION_KINDS, Compensation, ILCScheme, compensation_gain

from .model import AMB_DEFAULT, AMBParameters, amb_linear_model

#: Sample time of the bearing's presets (s).
AMB_DT = 1e-5

#: Default time constant of the filtered compensation (s): ``1/tau = 20000 rad/s`` lies
#: above the ESO poles (4000..6000 rad/s), so the filter does not slow the compensation.
DEFAULT_TAU = 5e-5

#: RK4 substeps per sample of the nonlinear bearing.
NONLINEAR_SUBSTEPS = 4

#: Continuous ESO rates (1/s) placed beside the coil pole ``R/Ls``.
AMB_ESO_RATES = (4000.0, 5000.0, 6000.0)


def amb_feedback(params: AMBParameters = AMB_DEFAULT, *, dt: float = AMB_DT,
                 wc: float = 2000.0, method: str = "tustin") -> FeedbackDesign:
    """Inner feedback for the AMB with all five closed-loop poles at ``-wc``.

    Parameters
    ----------
    params : AMBParameters, optional
        The bearing (default :data:`~liftedilc.apps.amb.model.AMB_DEFAULT`).
    dt : float, optional
        Sample time, s (default :data:`AMB_DT`); keyword-only.
    wc : float, optional
        Closed-loop pole location, rad/s (default 2000).
    method : str, optional
        Discretization of the controller (default ``"tustin"``).

    Returns
    -------
    FeedbackDesign
        :func:`~liftedilc.loops.place_feedback` on the bearing's linear model.

    Raises
    ------
    ParameterError
        For a non-positive ``wc`` or ``dt`` (from ``place_feedback``).

    Examples
    --------
    >>> from liftedilc.apps.amb import amb_feedback
    >>> fb = amb_feedback()
    >>> fb.target_poles.real.round(6).tolist()
    [-2000.0, -2000.0, -2000.0, -2000.0, -2000.0]
    >>> bool(abs(fb.discrete_poles).max() < 1)
    True
    """
    return place_feedback(amb_linear_model(params)[0, 0], dt=dt, wc=wc, method=method)


def amb_eso_poles(params: AMBParameters = AMB_DEFAULT, *, dt: float = AMB_DT,
                  rates=AMB_ESO_RATES) -> np.ndarray:
    """Discrete ESO poles ``exp(-dt {R/Ls, rates...})``: one at the coil pole ``R/Ls``.

    Parameters
    ----------
    params : AMBParameters, optional
        The bearing (default :data:`~liftedilc.apps.amb.model.AMB_DEFAULT`).
    dt : float, optional
        Sample time, s (default :data:`AMB_DT`); keyword-only.
    rates : sequence of float, optional
        The other continuous rates, 1/s (default :data:`AMB_ESO_RATES`).

    Returns
    -------
    ndarray
        ``exp(-dt R/Ls)`` followed by ``exp(-dt rate)`` per rate.

    Raises
    ------
    ParameterError
        For a non-positive ``dt``.

    Examples
    --------
    >>> from liftedilc.apps.amb import amb_eso_poles
    >>> amb_eso_poles().round(6)
    array([0.99893 , 0.960789, 0.951229, 0.941765])
    """
    dt = as_positive(dt, "dt")
    rates = as_vector(rates, "rates")
    return np.exp(-dt * np.concatenate([[params.R / params.Ls], rates]))


def amb_eso(params: AMBParameters = AMB_DEFAULT, *, dt: float = AMB_DT, poles=None,
            output: str = "filtered") -> ESO:
    """The bearing's ESO: :func:`~liftedilc.observers.design_eso` at :func:`amb_eso_poles`.

    Parameters
    ----------
    params : AMBParameters, optional
        The bearing (default :data:`~liftedilc.apps.amb.model.AMB_DEFAULT`).
    dt : float, optional
        Sample time, s (default :data:`AMB_DT`); keyword-only.
    poles : array_like, optional
        Distinct discrete observer poles (default :func:`amb_eso_poles`).
    output : str, optional
        ``"filtered"`` (default) or as :func:`~liftedilc.observers.design_eso`.

    Returns
    -------
    ESO
        The observer with its gain ``L``.

    Examples
    --------
    >>> from liftedilc.apps.amb import amb_eso
    >>> [float(f"{g:.5g}") for g in amb_eso().L]
    [0.14622, 698.03, -464.97, 1823000.0]
    """
    if poles is None:
        poles = amb_eso_poles(params, dt=dt)
    return design_eso(amb_linear_model(params), dt=dt, poles=poles, output=output)


def amb_eso_from_gain(L, params: AMBParameters = AMB_DEFAULT, *, dt: float = AMB_DT,
                      domain: str = "discrete", output: str = "filtered") -> ESO:
    """An ESO on the bearing with a given gain (e.g. the paper's continuous ``L``), validated.

    Parameters
    ----------
    L : array_like
        The observer gain (four entries).
    params : AMBParameters, optional
        The bearing (default :data:`~liftedilc.apps.amb.model.AMB_DEFAULT`).
    dt : float, optional
        Sample time, s (default :data:`AMB_DT`); keyword-only.
    domain : str, optional
        ``"discrete"`` (default): ``L`` is the discrete gain; ``"continuous"``: as
        :func:`~liftedilc.observers.eso_from_gain`.
    output : str, optional
        As :func:`~liftedilc.observers.eso_from_gain` (default ``"filtered"``).

    Returns
    -------
    ESO
        The observer with gain ``L`` (validated by ``eso_from_gain``).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.amb import amb_eso, amb_eso_from_gain
    >>> L = amb_eso().L
    >>> bool(np.allclose(amb_eso_from_gain(L).L, L))
    True
    """
    return eso_from_gain(L, amb_linear_model(params), dt=dt, domain=domain, output=output)


def amb_compensation_gain(kind: str = "filtered", params: AMBParameters = AMB_DEFAULT,
                          *, dt: float = AMB_DT, tau: float = DEFAULT_TAU,
                          system=None, method: str = "tustin") -> Compensation:
    """Compensation gain ``T_f`` of the bearing.

    ``"filtered"``: ``-(R + Ls s/(tau s + 1))/ki`` (Tustin); ``"static"``: ``-R/ki``;
    ``"exact"``, ``"none"`` and ``"custom"`` as in
    :func:`liftedilc.trialmap.compensation_gain`.

    Parameters
    ----------
    kind : str, optional
        One of ``"none"``, ``"static"``, ``"filtered"`` (default), ``"exact"``,
        ``"custom"``.
    params : AMBParameters, optional
        The bearing (default :data:`~liftedilc.apps.amb.model.AMB_DEFAULT`).
    dt : float, optional
        Sample time, s (default :data:`AMB_DT`); keyword-only.
    tau : float, optional
        Time constant of the filtered form, s (default :data:`DEFAULT_TAU`).
    system : control system, optional
        For ``"exact"`` and ``"custom"``: as :func:`~liftedilc.trialmap.compensation_gain`.
    method : str, optional
        Discretization of the filtered form (default ``"tustin"``).

    Returns
    -------
    Compensation
        The continuous ``T_f`` and its discrete realization at ``dt``.

    Raises
    ------
    InvalidChoiceError
        For an unknown ``kind``.
    ParameterError
        For a non-positive ``dt`` or ``tau``.

    Examples
    --------
    >>> from liftedilc.apps.amb import amb_compensation_gain
    >>> c = amb_compensation_gain("static")
    >>> round(float(c.discrete.D[0, 0]), 5)   # -R/ki
    -0.01671
    """
    check_choice(kind, "kind", COMPENSATION_KINDS)
    dt = as_positive(dt, "dt")
    R, Ls, ki = params.R, params.Ls, params.ki
    if kind == "static":
        tf = ct.tf([-R / ki], [1.0])
        return Compensation(kind, tf, ct.ss([], [], [], -R / ki, dt), None, dt=dt)
    if kind == "filtered":
        tau = as_positive(tau, "tau")
        # -(R + Ls s/(tau s + 1))/ki = -((R tau + Ls) s + R) / (ki (tau s + 1))
        tf = ct.tf([-(R * tau + Ls) / ki, -R / ki], [tau, 1.0])
        return Compensation(kind, tf, ct.c2d(ct.ss(tf), dt, method), tau, dt=dt)
    return compensation_gain(kind, dt=dt, system=system, method=method)


def amb_scheme(law, *, params: AMBParameters = AMB_DEFAULT, dt: float = AMB_DT,
               feedback=None, observer: ESO | None = None,
               compensation: Compensation | None = None, ilc_input: str = "setpoint",
               name: str = "") -> ILCScheme:
    """An :class:`~liftedilc.trialmap.ILCScheme` on the linear AMB of ``params``.

    Parameters
    ----------
    law : learning law
        The ILC law (its ``N`` is the scheme's).
    params : AMBParameters, optional
        The bearing (default :data:`~liftedilc.apps.amb.model.AMB_DEFAULT`).
    dt : float, optional
        Sample time, s (default :data:`AMB_DT`); keyword-only.
    feedback : FeedbackDesign, optional
        The inner loop (e.g. :func:`amb_feedback`); the bearing is open-loop unstable.
    observer : ESO, optional
        The disturbance observer of the composite scheme (e.g. :func:`amb_eso`).
    compensation : Compensation, optional
        Its compensation gain (e.g. :func:`amb_compensation_gain`).
    ilc_input : str, optional
        ``"setpoint"`` (default) or ``"voltage"``.
    name : str, optional
        Label in reports.

    Returns
    -------
    ILCScheme
        The scheme; :meth:`~liftedilc.trialmap.ILCScheme.trial_map` lifts it.

    Raises
    ------
    InvalidChoiceError
        For an unknown ``ilc_input``.
    SystemTypeError
        When ``law`` is not a learning law (e.g. a bare operator).

    Examples
    --------
    >>> from liftedilc import p_type
    >>> from liftedilc.laws import ArimotoLaw
    >>> from liftedilc.apps.amb import amb_feedback, amb_scheme
    >>> s = amb_scheme(ArimotoLaw(p_type(0.5, 20)), feedback=amb_feedback())
    >>> s.N, s.ilc_input, s.dt
    (20, 'setpoint', 1e-05)
    """
    return ILCScheme(plant=amb_linear_model(params), dt=as_positive(dt, "dt"), N=law.N,
                     law=law, feedback=feedback, observer=observer, compensation=compensation,
                     ilc_input=ilc_input, name=name)


class AMBNonlinearPlant:
    """The bearing with the force law of Eq. 3 (corrected sign), sampled at ``dt``.

    State ``[x, v, i]``; the held voltage and force act over one sample, integrated by RK4
    with ``substeps`` steps. Raises :class:`~liftedilc.errors.PhysicalLimitError` when the
    rotor reaches the magnet (``|x| >= x0``).

    Parameters
    ----------
    params : AMBParameters, optional
        The bearing (default :data:`~liftedilc.apps.amb.model.AMB_DEFAULT`).
    dt : float, optional
        Sample time, s (default :data:`AMB_DT`); keyword-only.
    substeps : int, optional
        RK4 steps per sample (default :data:`NONLINEAR_SUBSTEPS`).

    Raises
    ------
    ParameterError
        For a non-positive ``dt`` or ``substeps < 1``.
    PhysicalLimitError
        From :meth:`step` and :meth:`closed_loop_trial`: the rotor reaches the magnet, or
        the state is no longer finite.

    Examples
    --------
    A force of ``mass`` newtons for one sample from rest gives ``v = dt`` m/s:

    >>> import numpy as np
    >>> from liftedilc.apps.amb import AMBNonlinearPlant
    >>> from liftedilc.apps.amb.model import AMB_DEFAULT
    >>> plant = AMBNonlinearPlant()
    >>> x = plant.step(np.zeros(3), 0.0, AMB_DEFAULT.mass)
    >>> round(float(x[1]) / plant.dt, 6)
    1.0
    """

    name = "nonlinear"
    n_states = 3

    def __init__(self, params: AMBParameters = AMB_DEFAULT, *, dt: float = AMB_DT,
                 substeps: int = NONLINEAR_SUBSTEPS):
        self.params = params
        self.dt = as_positive(dt, "dt")
        self.substeps = as_int(substeps, "substeps", minimum=1)

    def output(self, x: np.ndarray) -> float:
        return float(x[0])

    def _rhs(self, x, v, i, u, f):
        p = self.params
        if abs(x) >= p.x0:
            raise PhysicalLimitError(f"displacement |x| = {abs(x):.4g} m reaches the air gap "
                                     f"x0 = {p.x0:.4g} m: the rotor touches the magnet")
        force = p.K / 4 * (((p.i0 + i) / (p.x0 - x)) ** 2 - ((p.i0 - i) / (p.x0 + x)) ** 2)
        return v, (force + f) / p.mass, (u - p.R * i - p.ke * v) / p.Ls

    def step(self, state: np.ndarray, u: float, f: float) -> np.ndarray:
        x, v, i = (float(s) for s in state)
        h = self.dt / self.substeps
        rhs = self._rhs
        for _ in range(self.substeps):
            a1 = rhs(x, v, i, u, f)
            a2 = rhs(x + h / 2 * a1[0], v + h / 2 * a1[1], i + h / 2 * a1[2], u, f)
            a3 = rhs(x + h / 2 * a2[0], v + h / 2 * a2[1], i + h / 2 * a2[2], u, f)
            a4 = rhs(x + h * a3[0], v + h * a3[1], i + h * a3[2], u, f)
            x += h / 6 * (a1[0] + 2 * a2[0] + 2 * a3[0] + a4[0])
            v += h / 6 * (a1[1] + 2 * a2[1] + 2 * a3[1] + a4[1])
            i += h / 6 * (a1[2] + 2 * a2[2] + 2 * a3[2] + a4[2])
        if not (math.isfinite(x) and math.isfinite(v) and math.isfinite(i)):
            raise PhysicalLimitError("nonlinear simulation diverged (non-finite state)")
        return np.array([x, v, i])

    def closed_loop_trial(self, rho: np.ndarray, noise: np.ndarray, controller, *,
                          first_sample: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One trial from rest under a discrete linear controller, in one call.

        The same scheme as :meth:`step` (RK4, ``substeps`` per sample, held voltage, no
        force) with the controller ``(Ak, Bk, Ck, dk)`` (single input and output) closing
        the loop on ``e_n = rho_n - x_n - noise_n``: ``v_n = Ck xc_n + dk e_n``, ``xc_(n+1) =
        Ak xc_n + Bk e_n``. Written on Python floats (the parameters read once, no array
        per sample): the states agree with :meth:`step` sample by sample to rounding
        (``tests/test_bearing_simulation.py``), at a tenth of its time.

        Returns ``(y, v, i)``: the displacement at samples ``0..n`` (``n = rho.size``), the
        applied voltage and the coil control current at ``0..n-1``. A
        :class:`~liftedilc.errors.PhysicalLimitError` names the sample (``first_sample``
        is the label of sample 0).
        """
        p = self.params
        K4, i0, x0, m, R, ke, Ls = p.K / 4, p.i0, p.x0, p.mass, p.R, p.ke, p.Ls
        h = self.dt / self.substeps
        h2, h6, sub = h / 2, h / 6, range(self.substeps)
        Ak, Bk, Ck, dk = controller
        Ak = [[float(a) for a in row] for row in np.asarray(Ak, float)]
        Bk = [float(b) for b in np.ravel(Bk)]
        Ck = [float(c) for c in np.ravel(Ck)]
        dk, nc = float(dk), len(Bk)
        rng = range(nc)
        n_s = int(np.asarray(rho).size)
        rho = np.asarray(rho, float).tolist()
        noise = np.asarray(noise, float).tolist()
        y, volt, cur = [0.0] * (n_s + 1), [0.0] * n_s, [0.0] * n_s
        x = vel = i = 0.0
        xc = [0.0] * nc
        n = 0

        def rhs(x, vel, i, u):
            # the expressions of _rhs, term for term (same rounding)
            if abs(x) >= x0:
                raise PhysicalLimitError(
                    f"sample {n + first_sample}: displacement |x| = {abs(x):.4g} m reaches "
                    f"the air gap x0 = {x0:.4g} m: the rotor touches the magnet")
            force = K4 * (((i0 + i) / (x0 - x)) ** 2 - ((i0 - i) / (x0 + x)) ** 2)
            return vel, (force + 0.0) / m, (u - R * i - ke * vel) / Ls

        for n in range(n_s):
            y[n] = x
            ek = rho[n] - x - noise[n]
            u = sum(Ck[j] * xc[j] for j in rng) + dk * ek
            xc = [sum(Ak[r][j] * xc[j] for j in rng) + Bk[r] * ek for r in rng]
            volt[n], cur[n] = u, i
            for _ in sub:
                a1 = rhs(x, vel, i, u)
                a2 = rhs(x + h2 * a1[0], vel + h2 * a1[1], i + h2 * a1[2], u)
                a3 = rhs(x + h2 * a2[0], vel + h2 * a2[1], i + h2 * a2[2], u)
                a4 = rhs(x + h * a3[0], vel + h * a3[1], i + h * a3[2], u)
                x += h6 * (a1[0] + 2 * a2[0] + 2 * a3[0] + a4[0])
                vel += h6 * (a1[1] + 2 * a2[1] + 2 * a3[1] + a4[1])
                i += h6 * (a1[2] + 2 * a2[2] + 2 * a3[2] + a4[2])
            if not (math.isfinite(x) and math.isfinite(vel) and math.isfinite(i)):
                raise PhysicalLimitError(f"sample {n + first_sample}: nonlinear simulation "
                                         "diverged (non-finite state)")
        y[n_s] = x
        return np.array(y), np.array(volt), np.array(cur)


__all__ = ["AMB_DT", "DEFAULT_TAU", "NONLINEAR_SUBSTEPS", "AMB_ESO_RATES", "amb_feedback",
           "amb_eso_poles", "amb_eso", "amb_eso_from_gain", "amb_compensation_gain",
           "amb_scheme", "AMBNonlinearPlant"]
