"""Lifted filters used by learning laws (operators, not laws).

Lifted convention (:mod:`liftedilc.lifting`, ``docs/theory/lifting.md``): the error
vector ``e = r(1..N) - y(1..N)`` is one sample ahead of the input ``u(0..N-1)``, so a
learning operator acting on ``e`` already contains the one-sample lead of the
relative-degree shift.

* :func:`delay_operator`: the one-sample delay ``Z`` (how a real-time filter sees the
  lifted error: ``y(n+1)`` is not measured when ``u(n)`` is applied).
* **LTI filters** (:func:`lti_filter`, :func:`pi_filter`): any python-control system as
  a causal Toeplitz operator (shift 0, feedthrough kept). Continuous filters are discretized
  by **Tustin** by default (the usual choice for controllers; ``method=`` changes it). The
  paper's PI filters ``P(s) = 1.5 + 2.5/s``, ``Q(s) = 0.5 + 1/s`` become
  ``P(z) = 1.5 + 2.5 (dt/2)(z + 1)/(z - 1)`` etc.
* **Q-filters** (:func:`q_filter`): causal (Butterworth, lifted impulse response) or
  zero-phase (forward-backward ``F^T F`` from zero initial conditions, the operator that
  :class:`~liftedilc.laws.q_filtered.QFilteredLaw` runs and certifies:
  :class:`~liftedilc.operators.sections.ForwardBackward`).
"""

from __future__ import annotations

import numbers

import control as ct
import numpy as np
import scipy.signal as sig

from liftedilc._validate import as_int, as_positive
from liftedilc.errors import DimensionError, ParameterError, SampleTimeError, SystemTypeError
from liftedilc.lifting import discretize, lift, siso_channel
from liftedilc.operators.sections import ForwardBackward
from liftedilc.operators.statespace import realization
from liftedilc.operators.toeplitz import CausalToeplitz

#: Former cut-off of the zero-phase taps (``tail_rtol``); kept as the keyword's default.
#: The zero-phase operator is now the exact forward-backward ``F^T F``: nothing is cut.
Q_FILTER_TAIL_RTOL = 1e-12


def _delay(N: int) -> CausalToeplitz:
    col = np.zeros(N)
    if N > 1:
        col[1] = 1.0
    return CausalToeplitz(col, realization=realization([[0.0]], [1.0], [1.0], 0.0))


def delay_operator(N: int) -> CausalToeplitz:
    """The one-sample delay ``Z`` on a trial of ``N`` samples (``(Z x)[i] = x[i-1]``).

    Parameters
    ----------
    N : int
        Trial length (samples, at least 1).

    Returns
    -------
    CausalToeplitz
        ``Z`` (the zero operator for ``N = 1``), with its one-state realization.

    Raises
    ------
    ParameterError
        If ``N < 1``.

    Examples
    --------
    >>> from liftedilc.laws import delay_operator
    >>> delay_operator(3).to_dense()
    array([[0., 0., 0.],
           [1., 0., 0.],
           [0., 1., 0.]])
    """
    return _delay(as_int(N, "N", minimum=1))


def real_number(x, name: str) -> float:
    """``x`` as a finite float, else :class:`~liftedilc.errors.ParameterError` naming it."""
    if isinstance(x, bool) or not isinstance(x, numbers.Real) or not np.isfinite(x):
        raise ParameterError(f"{name} must be a finite real number, got {x!r}")
    return float(x)


def lti_filter(system, N: int, *, dt: float | None = None,
               method: str = "tustin") -> CausalToeplitz:
    """A causal LTI filter as a lifted operator (shift 0, direct feedthrough kept).

    Continuous systems are discretized with ``method`` (Tustin by default) at ``dt``.

    Parameters
    ----------
    system : float, control.StateSpace or control.TransferFunction
        A SISO filter, or a static gain (then ``dt`` is required).
    N : int
        Trial length (samples).
    dt : float, optional
        Sample time (s); required for a continuous system or a number.
    method : str
        Discretization of a continuous system.

    Returns
    -------
    CausalToeplitz
        The lifted impulse response (shift 0: ``column[0]`` is the feedthrough ``D``).

    Raises
    ------
    ParameterError
        If ``N < 1`` or ``dt`` is not positive.
    SampleTimeError
        If ``dt`` is missing where it is needed.
    SystemTypeError
        If ``system`` is not a number or a python-control system.
    NotSISOError
        If ``system`` is not SISO.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.laws.filters import lti_filter
    >>> lti_filter(ct.tf([1.0], [1.0, -0.5], 1.0), 4).column   # 1 / (z - 0.5)
    array([0.  , 1.  , 0.5 , 0.25])
    """
    N = as_int(N, "N", minimum=1)
    sysd = discrete_filter(system, dt, method)
    G = lift(sysd, N, shift=0)
    return G.as_causal()


def discrete_filter(system, dt: float | None, method: str) -> ct.StateSpace:
    """A number or a python-control system as a discrete SISO ``control.StateSpace``."""
    if isinstance(system, numbers.Real) and not isinstance(system, bool):
        if dt is None:
            raise SampleTimeError("a static gain needs dt= to build a discrete filter")
        return ct.ss([], [], [], float(system), as_positive(dt, "dt"))
    if not isinstance(system, (ct.StateSpace, ct.TransferFunction)):
        raise SystemTypeError(
            f"system must be a control.StateSpace or TransferFunction, got "
            f"{type(system).__name__}")
    return siso_channel(discretize(system, dt=dt, method=method))


def pi_system(kp: float, ki: float, *, dt: float, method: str = "tustin") -> ct.StateSpace:
    """Discrete PI filter ``kp + ki/s`` (Tustin by default) as a ``control.StateSpace``.

    Parameters
    ----------
    kp : float
        Proportional gain.
    ki : float
        Integral gain (1/s); ``0`` gives the static gain ``kp``.
    dt : float
        Sample time (s).
    method : str
        Discretization of ``kp + ki/s``.

    Returns
    -------
    control.StateSpace
        The discrete filter at ``dt`` (one state, or none when ``ki = 0``).

    Raises
    ------
    ParameterError
        If ``kp`` or ``ki`` is not a finite number, or ``dt`` is not positive.

    Examples
    --------
    >>> from liftedilc.laws import pi_system
    >>> P = pi_system(1.5, 2.5, dt=0.01)      # 1.5 + 2.5 (dt/2)(z + 1)/(z - 1)
    >>> P.nstates, float(P.D[0, 0])
    (1, 1.5125)
    """
    kp, ki = real_number(kp, "kp"), real_number(ki, "ki")
    dt = as_positive(dt, "dt")
    if ki == 0.0:
        return ct.ss([], [], [], kp, dt)
    return discretize(ct.tf([kp, ki], [1.0, 0.0]), dt=dt, method=method)


def pi_filter(kp: float, ki: float, N: int, *, dt: float,
              method: str = "tustin") -> CausalToeplitz:
    """The PI filter ``kp + ki/s`` discretized (Tustin by default) and lifted.

    Parameters
    ----------
    kp : float
        Proportional gain.
    ki : float
        Integral gain (1/s).
    N : int
        Trial length (samples).
    dt : float
        Sample time (s).
    method : str
        Discretization of ``kp + ki/s``.

    Returns
    -------
    CausalToeplitz
        The lifted filter (shift 0).

    Raises
    ------
    ParameterError
        If a gain is not finite, ``dt`` is not positive or ``N < 1``.

    Examples
    --------
    >>> from liftedilc.laws import pi_filter
    >>> pi_filter(0.5, 1.0, 3, dt=0.1).column.round(3)   # Q(s) = 0.5 + 1/s, Tustin
    array([0.55, 0.1 , 0.1 ])
    """
    return lti_filter(pi_system(kp, ki, dt=dt, method=method), N)


def q_filter(system, N: int, *, dt: float | None = None, zero_phase: bool = False,
             method: str = "tustin", tail_rtol: float = Q_FILTER_TAIL_RTOL):
    """Q-filter: causal (lifted impulse response) or zero-phase (forward-backward ``F^T F``).

    Parameters
    ----------
    system : control system or tuple
        The filter ``F``, or ``(order, cutoff_hz)`` for a Butterworth low-pass at ``dt``
        (cutoff in Hz).
    N : int
        Trial length (samples).
    dt : float, optional
        Sample time (s); required for a Butterworth tuple or a continuous ``F``.
    zero_phase : bool
        Return ``Q = F^T F`` (:class:`~liftedilc.operators.sections.ForwardBackward`): the
        trial filtered forward by ``F`` from zero initial conditions, then backward from zero
        initial conditions at the trial end, as ``QFilteredLaw(..., zero_phase=True)``
        runs it. Its symbol is ``|F|^2`` (no phase); it differs from the Toeplitz section
        of ``|F|^2`` by a positive semidefinite term at the trial end
        (``docs/theory/structured-maps.md``).
    method : str
        Discretization of a continuous ``F`` (Tustin by default).
    tail_rtol : float
        Unused (kept for compatibility): the forward-backward operator is exact.

    Returns
    -------
    CausalToeplitz or ForwardBackward
        ``F`` lifted (shift 0), or ``F^T F`` when ``zero_phase``.

    Raises
    ------
    ParameterError
        A cutoff at or above the Nyquist frequency, a non-positive cutoff, order or
        ``dt``.
    DimensionError
        A tuple that is not ``(order, cutoff_hz)``.
    SampleTimeError
        A Butterworth tuple without ``dt``.

    Examples
    --------
    >>> from liftedilc import q_filter
    >>> Q = q_filter((2, 1000.0), 64, dt=1e-5, zero_phase=True)
    >>> F = q_filter((2, 1000.0), 64, dt=1e-5).to_dense()
    >>> bool(abs(Q.to_dense() - F.T @ F).max() < 1e-15)
    True
    """
    N = as_int(N, "N", minimum=1)
    if isinstance(system, tuple):
        if len(system) != 2:
            raise DimensionError(f"system tuple must be (order, cutoff_hz), got {system!r}")
        order = as_int(system[0], "order", minimum=1)
        if dt is None:
            raise SampleTimeError("a Butterworth Q-filter needs dt=")
        dt = as_positive(dt, "dt")
        fc = as_positive(system[1], "cutoff_hz")
        if fc >= 0.5 / dt:
            raise ParameterError(f"cutoff_hz must be below the Nyquist frequency {0.5 / dt:g}, "
                                 f"got {fc:g}")
        b, a = sig.butter(order, fc, fs=1.0 / dt)
        A, B, C, D = sig.tf2ss(b, a)
        system = ct.ss(A, B, C, D, dt)
    F = lti_filter(system, N, dt=dt, method=method)
    return ForwardBackward(F) if zero_phase else F


__all__ = ["Q_FILTER_TAIL_RTOL", "delay_operator", "lti_filter", "pi_system", "pi_filter",
           "q_filter"]
