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
  :class:`~liftedilc.operators.sections.ForwardBackward`). The forward filter ``F`` is a
  Butterworth low-pass, optionally in series with second-order notches
  (:func:`q_forward_filter`, :func:`notch_section`): one filter, so the zero-phase
  operator, its lifting and its certificate are the same code with or without notches.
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


def notch_section(freq_hz: float, width_hz: float, *, dt: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """A second-order digital notch ``H`` at ``freq_hz`` with 3 dB width ``width_hz``.

    ``H = (1 + A) / 2`` with ``A`` a second-order all-pass (``scipy.signal.iirnotch``):
    ``|H| <= 1`` at every frequency, ``H = 1`` at DC and Nyquist, ``H = 0`` at the notch,
    both poles at radius ``< 1``. In ``F`` of a zero-phase ``Q = F^T F`` it gives
    ``|Q| = |F_b|^2 |H|^2``: ``sup |Q| <= 1`` is kept, so ``||Q_N||_2 <= 1``.

    Parameters
    ----------
    freq_hz, width_hz : float
        Centre and 3 dB width (Hz); ``0 < freq_hz < 0.5 / dt``, ``0 < width_hz``.
    dt : float
        Sample time (s).

    Returns
    -------
    (b, a) : ndarray
        Numerator and denominator in ``z^-1``.

    Raises
    ------
    ParameterError
        A centre outside ``(0, Nyquist)``, a non-positive width or ``dt``.

    Examples
    --------
    >>> import numpy as np, scipy.signal as sig
    >>> from liftedilc.laws.filters import notch_section
    >>> b, a = notch_section(600.0, 50.0, dt=1e-4)
    >>> _, h = sig.freqz(b, a, worN=[0.0, 2 * np.pi * 600.0 * 1e-4])
    >>> np.round(np.abs(h), 12)
    array([1., 0.])
    """
    dt = as_positive(dt, "dt")
    f0 = as_positive(freq_hz, "notch frequency")
    bw = as_positive(width_hz, "notch width")
    if f0 >= 0.5 / dt:
        raise ParameterError(f"notch frequency must be below the Nyquist frequency "
                             f"{0.5 / dt:g} Hz, got {f0:g}")
    b, a = sig.iirnotch(f0, f0 / bw, fs=1.0 / dt)
    return np.asarray(b, float), np.asarray(a, float)


def _notch_list(notches) -> tuple[tuple[float, float], ...]:
    out = []
    for i, n in enumerate(notches or ()):
        if not isinstance(n, (tuple, list)) or len(n) != 2:
            raise DimensionError(f"notches[{i}] must be (frequency_hz, width_hz), got {n!r}")
        out.append((as_positive(n[0], f"notches[{i}] frequency"),
                    as_positive(n[1], f"notches[{i}] width")))
    return tuple(out)


def q_forward_filter(order: int, cutoff_hz: float, notches=(), *, dt: float
                     ) -> ct.TransferFunction:
    """The forward filter ``F`` of a Q-filter: Butterworth low-pass times notches.

    ``F = F_b H_1 ... H_k`` with ``F_b`` the Butterworth low-pass of ``order`` at
    ``cutoff_hz`` and ``H_i`` the notches of :func:`notch_section`; ``sup |F| <= 1``.
    This is the one construction of the Q-filter used by :func:`q_filter`, the scenario's
    ``[law] q_notches`` and the synthesis.

    Parameters
    ----------
    order : int
        Butterworth order (``>= 1``).
    cutoff_hz : float
        Low-pass cutoff (Hz), below the Nyquist frequency.
    dt : float
        Sample time (s).
    notches : sequence of (float, float)
        ``(frequency_hz, width_hz)`` of each notch (default none).

    Returns
    -------
    control.TransferFunction
        ``F`` at ``dt`` (order ``order + 2 k``).

    Raises
    ------
    ParameterError
        A cutoff or notch at or above the Nyquist frequency, a non-positive value.
    DimensionError
        A notch that is not a pair.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.laws.filters import q_forward_filter
    >>> F = q_forward_filter(2, 1000.0, [(600.0, 50.0)], dt=1e-4)
    >>> F.dt, len(F.poles()), round(float(abs(F(np.exp(2j * np.pi * 600.0 * 1e-4)))), 12)
    (0.0001, 4, 0.0)
    """
    (b, a), *rest = _sections(order, cutoff_hz, notches, dt)
    for bn, an in rest:
        b, a = np.convolve(b, bn), np.convolve(a, an)
    return ct.tf(b, a, dt)


def q_forward_sections(order: int, cutoff_hz: float, notches=(), *, dt: float
                       ) -> list[ct.TransferFunction]:
    """The sections whose product is :func:`q_forward_filter`: the low-pass, then each notch.

    A realization of the product's one transfer function is ill-conditioned when the
    poles crowd near ``z = 1`` (a notch at 600 Hz sampled at 100 kHz: the 6th-order
    polynomial's realization overflowed in its tail bound); each section alone is not.

    Parameters
    ----------
    order, cutoff_hz, notches, dt :
        As :func:`q_forward_filter`.

    Returns
    -------
    list of control.TransferFunction
        The Butterworth low-pass, then one second-order notch per entry of ``notches``.

    Raises
    ------
    ParameterError, DimensionError
        As :func:`q_forward_filter`.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.laws.filters import q_forward_filter, q_forward_sections
    >>> parts = q_forward_sections(2, 1000.0, [(600.0, 50.0)], dt=1e-4)
    >>> z = np.exp(2j * np.pi * 300.0 * 1e-4)
    >>> len(parts), bool(np.isclose(parts[0](z) * parts[1](z),
    ...                             q_forward_filter(2, 1000.0, [(600.0, 50.0)], dt=1e-4)(z)))
    (2, True)
    """
    return [ct.tf(b, a, dt) for b, a in _sections(order, cutoff_hz, notches, dt)]


def _sections(order, cutoff_hz, notches, dt) -> list[tuple[np.ndarray, np.ndarray]]:
    order = as_int(order, "order", minimum=1)
    dt = as_positive(dt, "dt")
    fc = as_positive(cutoff_hz, "cutoff_hz")
    if fc >= 0.5 / dt:
        raise ParameterError(f"cutoff_hz must be below the Nyquist frequency {0.5 / dt:g}, "
                             f"got {fc:g}")
    return [sig.butter(order, fc, fs=1.0 / dt),
            *(notch_section(f0, bw, dt=dt) for f0, bw in _notch_list(notches))]


def q_filter(system, N: int, *, dt: float | None = None, zero_phase: bool = False,
             method: str = "tustin", tail_rtol: float = Q_FILTER_TAIL_RTOL):
    """Q-filter: causal (lifted impulse response) or zero-phase (forward-backward ``F^T F``).

    Parameters
    ----------
    system : control system or tuple
        The filter ``F``, or ``(order, cutoff_hz)`` for a Butterworth low-pass at ``dt``
        (cutoff in Hz), or ``(order, cutoff_hz, notches)`` with notches
        ``((frequency_hz, width_hz), ...)`` in series (:func:`q_forward_filter`).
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
        A tuple that is not ``(order, cutoff_hz[, notches])``.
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
        if len(system) not in (2, 3):
            raise DimensionError(f"system tuple must be (order, cutoff_hz[, notches]), got "
                                 f"{system!r}")
        if dt is None:
            raise SampleTimeError("a Butterworth Q-filter needs dt=")
        Ft = q_forward_filter(system[0], system[1],
                              system[2] if len(system) == 3 else (), dt=dt)
        num, den = (np.ravel(v) for v in ct.tfdata(Ft)[:2])
        A, B, C, D = sig.tf2ss(num, den)
        system = ct.ss(A, B, C, D, Ft.dt)
    F = lti_filter(system, N, dt=dt, method=method)
    return ForwardBackward(F) if zero_phase else F


__all__ = ["Q_FILTER_TAIL_RTOL", "delay_operator", "lti_filter", "pi_system", "pi_filter",
           "notch_section", "q_forward_filter", "q_filter"]
