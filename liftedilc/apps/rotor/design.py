"""Decentralized feedback of the rotor and the ILC plant (4 setpoints -> 4 displacements).

What industry runs on a magnetically levitated rotor: one identical SISO loop per bearing
axis, each designed as if its axis were a single bearing carrying its share of the mass.
Here each loop is the single bearing's controller
(:func:`liftedilc.apps.amb.amb_feedback`: ``K(s)`` of order 2 placing all five poles of
one axis of mass ``m b / (a + b)`` at ``-wc``; ``wc = 2000`` rad/s, Tustin), applied to
all four axes ``[x_A, y_A, x_B, y_B]``. The rotor's tilt mode has a different effective
mass (``J_t / (2 a^2)`` per bearing for ``a = b``) and, at speed, gyroscopic coupling, so
the loop's poles are *checked* on the discrete 4 x 4 loop actually lifted (ZOH plant,
Tustin controllers), never assumed.

The ILC plant is the discrete closed loop from the four setpoints ``rho`` to the four
bearing displacements (``u = K (rho - y)`` per axis), lifted by :func:`liftedilc.lift` to
a 4 x 4 block operator (time-major, shift 1: ``docs/theory/mimo.md``).
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass, replace

import control as ct
import numpy as np

from liftedilc._validate import as_int, as_positive
from liftedilc.apps.amb.design import AMB_DT, amb_feedback
from liftedilc.lifting import LiftedBlockSystem, lift
from liftedilc.loops import FeedbackDesign, check_stable, inner_loop

from .model import AXES, ROTOR_DEFAULT, RotorParameters, rotor_linear_model

#: Sample time (s), the single bearing's (Tang et al. 2019 use 10 us).
ROTOR_DT = AMB_DT

#: The stated speed of the "at speed" cases [rad/s] (28 648 rpm; disc rim 180 m/s).
ROTOR_SPEED = 3000.0

#: Closed-loop pole of the per-axis design [rad/s] (the single bearing's).
ROTOR_WC = 2000.0


def rotor_feedback(params: RotorParameters = ROTOR_DEFAULT, *, dt: float = ROTOR_DT,
                   wc: float = ROTOR_WC) -> FeedbackDesign:
    """The per-axis controller: the single bearing's design on one axis of mass ``m b/(a+b)``.

    Parameters
    ----------
    params : RotorParameters
        The rotor (its mass and bearing positions set the axis mass; its bearing the
        electromagnet).
    dt : float
        Sample time [s] of the Tustin controller (default :data:`ROTOR_DT`); pass it by
        keyword.
    wc : float
        Closed-loop pole of the per-axis design [rad/s] (keyword-only).

    Returns
    -------
    FeedbackDesign
        The single bearing's design (:func:`liftedilc.apps.amb.amb_feedback`) for that mass.

    Examples
    --------
    >>> from liftedilc.apps.rotor import rotor_feedback
    >>> fb = rotor_feedback()
    >>> [float(f"{c:.4e}") for c in fb.q]            # the single bearing's K(s), m = 1.637
    [19368000.0, 20461000000.0, 8296700000000.0]
    """
    share = params.mass * params.b / (params.a + params.b)
    return amb_feedback(replace(params.bearing, mass=share), dt=dt, wc=wc)


@dataclass(frozen=True)
class RotorLoop:
    """The decentralized discrete loop of the rotor at one speed.

    Parameters
    ----------
    setpoint_to_x, feedback, speed, params, dt
        The attributes below, in that order (built by :func:`rotor_loop`).

    Attributes
    ----------
    setpoint_to_x : control.StateSpace
        Discrete closed loop, inputs ``rho`` (4 setpoints), outputs the displacements.
    feedback : FeedbackDesign
        The per-axis controller (the same on all four axes).
    speed : float
        Spin speed [rad/s].
    params : RotorParameters
        The rotor.
    dt : float
        Sample time [s].

    Examples
    --------
    >>> from liftedilc.apps.rotor import rotor_loop
    >>> loop = rotor_loop(speed=0.0)
    >>> G = loop.lifted(5)                        # 4 setpoints -> 4 displacements, N = 5
    >>> G.shape, G.blocks, G.shift
    ((20, 20), (4, 4), 1)
    >>> bool(abs(loop.poles).max() < 1), bool(loop.poles_s.real.max() < 0)
    (True, True)
    """

    setpoint_to_x: ct.StateSpace
    feedback: FeedbackDesign
    speed: float
    params: RotorParameters
    _: KW_ONLY
    dt: float

    @property
    def poles(self) -> np.ndarray:
        """Discrete closed-loop poles ``z``."""
        return np.linalg.eigvals(self.setpoint_to_x.A)

    @property
    def poles_s(self) -> np.ndarray:
        """Closed-loop poles mapped to 1/s by ``log(z) / dt``."""
        return np.log(self.poles.astype(complex)) / self.dt

    def lifted(self, N: int) -> LiftedBlockSystem:
        """The lifted ILC plant: ``4 N x 4 N`` block operator, shift 1."""
        return lift(self.setpoint_to_x, as_int(N, "N", minimum=1))


def rotor_loop(params: RotorParameters = ROTOR_DEFAULT, speed: float = 0.0,
               *, dt: float = ROTOR_DT, feedback: FeedbackDesign | None = None,
               check: bool = True) -> RotorLoop:
    """The discrete decentralized loop: ZOH rotor, the same Tustin controller on each axis.

    ``check=False`` returns an unstable loop too (to plot where stability is lost); it
    must not be lifted for ILC then.

    Parameters
    ----------
    params : RotorParameters
        The rotor.
    speed : float
        Spin speed [rad/s].
    dt : float
        Sample time [s] (default :data:`ROTOR_DT`); pass it by keyword.
    feedback : FeedbackDesign, optional
        The per-axis controller (default :func:`rotor_feedback` of ``params``), keyword-only.
    check : bool
        Refuse an unstable loop (keyword-only).

    Returns
    -------
    RotorLoop
        The discrete 4 x 4 closed loop from the setpoints ``rho`` to the displacements.

    Raises
    ------
    UnstableLoopError
        If ``check`` and the discrete 4 x 4 loop is unstable at this speed (a pole with
        ``|z| >= 1``).

    Examples
    --------
    >>> from liftedilc.apps.rotor import rotor_loop, ROTOR_SPEED
    >>> loop = rotor_loop(speed=ROTOR_SPEED)
    >>> loop.setpoint_to_x.ninputs, loop.setpoint_to_x.nstates
    (4, 20)
    >>> bool(abs(loop.poles).max() < 1)
    True
    """
    dt = as_positive(dt, "dt")
    fb = feedback if feedback is not None else rotor_feedback(params, dt=dt)
    controllers = ct.append(*([fb.discrete] * len(AXES)))
    # The package's one loop builder, v = K (rho - y) (ZOH plant, 4 x 4): rho -> y.
    loop = inner_loop(rotor_linear_model(params, speed), controllers, dt=dt,
                      check=False).system[:len(AXES), :len(AXES)]
    if check:
        check_stable(np.linalg.eigvals(loop.A), dt=dt,
                     what=f"the decentralized rotor loop at {float(speed):g} rad/s")
    loop = ct.ss(loop.A, loop.B, loop.C, loop.D, dt, inputs=[f"rho_{s}" for s in AXES],
                 outputs=list(AXES), name="rotor_loop")
    return RotorLoop(loop, fb, float(speed), params, dt=dt)


def stability_limit(params: RotorParameters = ROTOR_DEFAULT, *, dt: float = ROTOR_DT,
                    hi: float = 20000.0, tol: float = 1.0) -> float:
    """The speed [rad/s] where the decentralized loop loses stability (bisection, ``tol``).

    The loop must be stable at standstill and unstable at ``hi``; ``inf`` if it is stable
    at ``hi``.

    Parameters
    ----------
    params : RotorParameters
        The rotor.
    dt : float
        Sample time [s] (default :data:`ROTOR_DT`); pass it by keyword.
    hi : float
        Upper end of the bisection [rad/s] (keyword-only).
    tol : float
        Width of the final bracket [rad/s] (keyword-only).

    Returns
    -------
    float
        The middle of the final bracket [rad/s], or ``inf``.

    Raises
    ------
    UnstableLoopError
        The loop is unstable already at standstill.
    ParameterError
        ``hi`` or ``tol`` is not positive.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.rotor import rotor_loop, stability_limit
    >>> limit = stability_limit(tol=100.0)
    >>> def radius(speed):
    ...     return float(np.max(np.abs(rotor_loop(speed=speed, check=False).poles)))
    >>> radius(limit - 100.0) < 1 < radius(limit + 100.0)     # stable below, not above
    True
    """
    def stable(speed):
        return float(np.max(np.abs(rotor_loop(params, speed, dt=dt, check=False).poles))) < 1

    lo, hi, tol = 0.0, as_positive(hi, "hi"), as_positive(tol, "tol")
    if not stable(lo):
        check_stable(rotor_loop(params, 0.0, dt=dt, check=False).poles, dt=dt,
                     what="the decentralized rotor loop at standstill")
    if stable(hi):
        return float("inf")
    while hi - lo > tol:
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return (lo + hi) / 2


__all__ = ["ROTOR_DT", "ROTOR_SPEED", "ROTOR_WC", "rotor_feedback", "RotorLoop", "rotor_loop",
           "stability_limit"]
