"""Inner feedback loop and the real-time loop: design, stability, lifted maps.

The AMB is open-loop unstable (a pole at about +201.6 1/s for the default preset), so ILC
runs on a *stabilized* plant: an inner feedback ``v = K (rho - y) + w`` with ``rho`` the
setpoint (reference plus, in the physical preset, the ILC correction) and ``w`` an added
voltage (ILC or disturbance compensation).

Design (:func:`place_feedback`): for a strictly proper plant of order ``n`` a proper
controller of order ``n - 1``, ``K(s) = (q_{n-1} s^{n-1} + ... + q_0) / (s^{n-1} + p_{n-2}
s^{n-2} + ... + p_0)``, places all ``2n - 1`` closed-loop poles (a Diophantine/Sylvester
equation). For the AMB (n = 3) and all five poles at ``-wc``: ``q = [q2, q1, q0]``,
``p = [p1, p0]``. The equation is solved in frequency normalized by ``wc`` (coefficients
otherwise span 1e0 .. 1e19). The plant's numerator comes from its Markov parameters
``C A^k B`` (exact zeros stay zero), not from a transfer-function conversion.

A 5-fold pole is extremely sensitive: a relative perturbation ``eps`` of the coefficients
moves it by about ``eps^(1/5)``. Rounding the coefficients to 5 digits already moves the
continuous poles to between -1806 and -2147; the Tustin/ZOH discretization at Ts = 1e-5
(``wc Ts = 0.02``) moves the discrete closed-loop poles (mapped back by ``log(z)/Ts``) to
roughly -1250 ... -3700 1/s. The loop stays well damped; the poles are *reported*, and
stability is always checked on the discrete loop that is actually simulated.

Discrete loop (what runs and what is lifted): plant sampled by ZOH, controller by Tustin
(or another :data:`~liftedilc.lifting.DISCRETIZATION_METHODS`), the controller acting on
the sampled error ``e(n) = rho(n) - y(n)`` with direct feedthrough (well posed because the
plant has ``D = 0``). Lifted windows (``docs/theory/lifting.md``): inputs ``rho, w, d`` at
samples ``0..N-1``; displacement at ``1..N`` (shift 1); applied voltage at ``0..N-1``
(shift 0).

The real-time loop of an ILC scheme (:func:`realtime_controller`, :func:`realtime_loop`) is
built here and only here, from its pieces (plant, ``dt``, inner feedback, the learning
law's real-time filter, observer, compensation, where the ILC signal enters). The trial
map's stability check (:mod:`liftedilc.trialmap`) and the time-domain simulation
(:mod:`liftedilc.simulate`) both use it.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass

import control as ct
import numpy as np

from liftedilc._validate import as_int, as_positive, check_choice
from liftedilc.errors import (
    DimensionError,
    InvalidChoiceError,
    NonFiniteError,
    NotSISOError,
    ParameterError,
    SampleTimeError,
    SystemTypeError,
    UnstableLoopError,
)
from liftedilc.lifting import DISCRETIZATION_METHODS, LiftedSystem, discretize, lift
from liftedilc.operators.block import CausalBlockToeplitz
from liftedilc.operators.statespace import block_markov_parameters, markov_parameters
from liftedilc.operators.toeplitz import CausalToeplitz

#: A discrete loop counts as unstable when a closed-loop pole has ``|z| >= 1 - STABILITY_TOL``
#: (marginal poles are unstable for our purpose: a trial response must stay bounded in N).
STABILITY_TOL = 1e-12


def _poly_from_statespace(sys: ct.StateSpace, scale: float = 1.0):
    """Numerator and denominator of a continuous SISO system with ``s = scale * sigma``.

    Denominator: characteristic polynomial of ``A / scale``; numerator from the Markov
    parameters ``h_0 = D``, ``h_k = C (A/scale)^(k-1) B / scale``: ``num_j = sum_i a_i
    h_{j-i}``. Structural zeros (``C B = 0``) stay exactly zero.
    """
    A = np.asarray(sys.A, dtype=float) / scale
    B = np.asarray(sys.B, dtype=float) / scale
    C = np.asarray(sys.C, dtype=float)
    D = float(np.asarray(sys.D, dtype=float).item())
    n = A.shape[0]
    den = np.real(np.poly(A)) if n else np.ones(1)
    h = np.empty(n + 1)
    h[0] = D
    x = B
    for k in range(1, n + 1):
        h[k] = float((C @ x).item())
        x = A @ x
    num = np.array([sum(den[i] * h[j - i] for i in range(j + 1)) for j in range(n + 1)])
    return num, den


@dataclass(frozen=True)
class FeedbackDesign:
    """A pole-placement feedback controller and its discrete implementation.

    Built by :func:`place_feedback`; the fields are its results.

    Parameters
    ----------
    controller : control.TransferFunction
        Continuous ``K(s) = num(s) / den(s)``.
    discrete : control.StateSpace
        ``K`` discretized at ``dt`` with ``method`` (Tustin by default).
    q : ndarray
        Numerator coefficients, highest power first (``[q2, q1, q0]`` for the AMB).
    p : ndarray
        Denominator coefficients after the leading 1 (``[p1, p0]`` for the AMB).
    target_poles : ndarray
        The continuous closed-loop poles asked for.
    continuous_poles : ndarray
        Continuous closed-loop poles actually obtained (floating point).
    discrete_poles : ndarray
        Poles ``z`` of the discrete loop (ZOH plant, discretized controller).
    dt : float
        Sample time of ``discrete`` (s).
    method : str
        Discretization method of the controller (``"tustin"``, ...).

    Examples
    --------
    >>> from liftedilc import place_feedback
    >>> from liftedilc.apps.amb import amb_linear_model
    >>> fb = place_feedback(amb_linear_model()[0, 0], dt=1e-5, wc=2000.0)
    >>> fb.method, fb.discrete.dt, len(fb.target_poles)
    ('tustin', 1e-05, 5)
    >>> bool(fb.discrete_poles_s.real.max() < 0)
    True
    """

    controller: ct.TransferFunction
    discrete: ct.StateSpace
    q: np.ndarray
    p: np.ndarray
    target_poles: np.ndarray
    continuous_poles: np.ndarray
    discrete_poles: np.ndarray
    _: KW_ONLY
    dt: float
    method: str

    @property
    def discrete_poles_s(self) -> np.ndarray:
        """Discrete closed-loop poles mapped to 1/s by ``log(z) / dt``."""
        return np.log(self.discrete_poles.astype(complex)) / self.dt


def _continuous_siso(plant, name: str) -> ct.StateSpace:
    if isinstance(plant, ct.TransferFunction):
        plant = ct.ss(plant)
    if not isinstance(plant, ct.StateSpace):
        raise SystemTypeError(
            f"{name} must be a control.StateSpace or TransferFunction, got {type(plant).__name__}")
    if not ct.isctime(plant, strict=True):
        raise SampleTimeError(f"{name} must be continuous-time for pole placement, got "
                              f"dt={plant.dt}")
    if plant.ninputs != 1 or plant.noutputs != 1:
        raise NotSISOError(f"{name} must be SISO (voltage to displacement), got "
                           f"{plant.ninputs} inputs and {plant.noutputs} outputs")
    return plant


def place_feedback(plant, *, dt: float, poles=None, wc: float | None = None,
                   method: str = "tustin") -> FeedbackDesign:
    """Design ``K(s)`` of order ``n - 1`` placing all ``2n - 1`` closed-loop poles.

    Parameters
    ----------
    plant : control.StateSpace or control.TransferFunction
        Continuous, SISO, strictly proper, of order ``n`` (controllable and observable).
    dt : float
        Sample time of the discrete implementation.
    poles : array_like, optional
        The ``2n - 1`` continuous closed-loop poles (conjugate pairs complete).
    wc : float, optional
        Put all poles at ``-wc`` (used when ``poles`` is omitted).
    method : str
        Discretization of the controller (Tustin by default), one of
        :data:`~liftedilc.lifting.DISCRETIZATION_METHODS`.

    Returns
    -------
    FeedbackDesign
        The continuous controller, its discrete implementation and the poles obtained.

    Raises
    ------
    SystemTypeError
        If ``plant`` is not a python-control system.
    SampleTimeError
        If ``plant`` is not continuous-time.
    NotSISOError
        If ``plant`` is not single-input single-output.
    DimensionError
        If ``plant`` has no state, or ``poles`` does not have ``2n - 1`` entries.
    ParameterError
        If ``plant`` is not strictly proper or has a zero transfer function, if ``dt`` or
        ``wc`` is not positive, or if ``poles`` are not in conjugate pairs.
    InvalidChoiceError
        If neither ``poles`` nor ``wc`` is given, or ``method`` is unknown.
    NonFiniteError
        If ``poles`` contains NaN or infinity.
    UnstableLoopError
        If the *discrete* loop (ZOH plant, discretized controller) is unstable.

    Examples
    --------
    >>> from liftedilc import place_feedback
    >>> from liftedilc.apps.amb import amb_linear_model
    >>> fb = place_feedback(amb_linear_model()[0, 0], dt=1e-5, wc=2000.0)
    >>> [float(f"{c:.4e}") for c in fb.q], [float(f"{c:.4e}") for c in fb.p]
    ([19368000.0, 20461000000.0, 8296700000000.0], [9892.9, 38941000.0])
    """
    sys = _continuous_siso(plant, "plant")
    dt = as_positive(dt, "dt")
    method = check_choice(method, "method", DISCRETIZATION_METHODS)
    n = sys.nstates
    if n < 1:
        raise DimensionError("plant must have at least one state")
    if float(np.abs(sys.D).max()) != 0.0:
        raise ParameterError("plant must be strictly proper (D = 0) for this design")
    npoles = 2 * n - 1
    if poles is None:
        if wc is None:
            raise InvalidChoiceError("give poles= or wc=")
        wc = as_positive(wc, "wc")
        target = -wc * np.ones(npoles)
    else:
        target = np.asarray(poles, dtype=complex).ravel()
        if target.size != npoles:
            raise DimensionError(f"poles must have {npoles} entries for a plant of order {n}, "
                                 f"got {target.size}")
        if not np.all(np.isfinite(target)):
            raise NonFiniteError(f"poles must be finite, got {target}")
    scale = float(np.max(np.abs(target))) or 1.0
    num, den = _poly_from_statespace(sys, scale)
    if np.all(num == 0):
        raise ParameterError("plant has zero transfer function")
    want = np.real_if_close(np.poly(target / scale), tol=1e6)
    if np.iscomplexobj(want):
        raise ParameterError("poles must come in complex-conjugate pairs")
    m = n - 1  # controller order
    # Unknowns x = [p_{m-1}..p_0, q_m..q_0]; equation den*(s^m + p..) + num*(q..) = want.
    size = 2 * n  # polynomial length of degree 2n-1
    M = np.zeros((size, 2 * m + 1))
    for j in range(m):  # p_{m-1-j} multiplies s^(m-1-j)
        col = np.polymul(den, np.eye(m + 1)[j + 1])
        M[size - len(col):, j] = col
    for j in range(m + 1):  # q_{m-j}
        col = np.polymul(num, np.eye(m + 1)[j])
        M[size - len(col):, m + j] = col
    rhs = want - np.pad(np.polymul(den, np.eye(m + 1)[0]), (size - (n + m + 1), 0))
    x, *_ = np.linalg.lstsq(M[1:], rhs[1:], rcond=None)
    p_n = x[:m] * scale ** np.arange(1, m + 1)
    q_n = x[m:] * scale ** np.arange(0, m + 1)
    # Back from sigma = s / scale: the coefficient of s^j gains scale^(m - j).
    q, p = q_n, p_n
    K = ct.tf(q, np.concatenate([[1.0], p]))
    # Closed-loop continuous poles, on the state-space interconnection.
    Kss = ct.ss(K) if m > 0 else ct.ss([], [], [], q[-1])
    cont_poles = ct.feedback(sys * Kss).poles()
    Kd = ct.c2d(Kss, dt, method) if m > 0 else ct.ss([], [], [], q[-1], dt)
    disc_poles = _discrete_loop_poles(discretize(sys, dt=dt), Kd)
    design = FeedbackDesign(controller=K, discrete=Kd, q=q, p=p, target_poles=target,
                            continuous_poles=np.sort_complex(cont_poles),
                            discrete_poles=np.sort_complex(disc_poles), dt=dt, method=method)
    check_stable(disc_poles, dt=dt, what="discrete inner loop (ZOH plant, "
                 f"{method} controller)")
    return design


def _discrete_loop_poles(plant_d: ct.StateSpace, Kd: ct.StateSpace) -> np.ndarray:
    Acl, *_ = _closed_loop_matrices(plant_d.A, plant_d.B[:, :1], plant_d.B[:, :0], plant_d.C,
                                    Kd)
    return np.linalg.eigvals(Acl) if Acl.size else np.zeros(0)


def _markov(sub: ct.StateSpace, n: int) -> np.ndarray:
    return markov_parameters(sub.A, sub.B, sub.C, float(sub.D.item()), n)


def check_stable(poles, *, dt: float, what: str, tol: float = STABILITY_TOL) -> None:
    """Raise :class:`UnstableLoopError` if a discrete pole has ``|z| >= 1 - tol``.

    Parameters
    ----------
    poles : array_like
        Discrete poles ``z`` of the loop.
    dt : float
        Sample time (s), used only to report the poles as ``s = log(z) / dt`` (1/s).
    what : str
        Name of the loop in the error message.
    tol : float
        Margin: a pole with ``|z| >= 1 - tol`` counts as unstable (default
        :data:`STABILITY_TOL`).

    Raises
    ------
    UnstableLoopError
        If a pole lies on or outside the circle of radius ``1 - tol``; the message names
        the poles in ``z`` and in 1/s.

    Examples
    --------
    >>> from liftedilc.loops import check_stable
    >>> check_stable([0.5, 0.9 + 0.1j, 0.9 - 0.1j], dt=1e-3, what="demo loop")
    >>> check_stable([0.5, 1.01], dt=1e-3, what="demo loop")
    Traceback (most recent call last):
    ...
    liftedilc.errors.UnstableLoopError: demo loop is unstable: poles z = 1.01... (|z| >= 1), ...
    """
    poles = np.asarray(poles, dtype=complex)
    bad = poles[np.abs(poles) >= 1 - tol]
    if bad.size:
        s = np.log(bad) / dt
        raise UnstableLoopError(
            f"{what} is unstable: poles z = "
            + ", ".join(f"{z:.6g}" for z in np.sort_complex(bad))
            + " (|z| >= 1), i.e. s = log(z)/dt = "
            + ", ".join(f"{v:.4g}" for v in np.sort_complex(s)) + " 1/s")


def _closed_loop_matrices(Ap, Bu, Bd, Cp, Kd: ct.StateSpace | None):
    """Matrices of the discrete loop with inputs [rho, w, d] and outputs [y, v].

    ``v = w + K(rho - y)``; plant ``x+ = Ap x + Bu v + Bd d``, ``y = Cp x``; ``p`` outputs,
    ``m`` control inputs, ``K`` is ``m x p`` (a SISO loop is the ``1 x 1`` case).
    """
    n, m = Bu.shape
    p, nd = Cp.shape[0], Bd.shape[1]
    D = np.zeros((p + m, p + m + nd))
    D[p:, p:p + m] = np.eye(m)
    if Kd is None or (Kd.nstates == 0 and float(np.abs(Kd.D).max()) == 0.0):
        B = np.hstack([np.zeros((n, p)), Bu, Bd])
        return Ap, B, np.vstack([Cp, np.zeros((m, n))]), D
    Ak, Bk, Ck, Dk = (np.asarray(M, dtype=float) for M in (Kd.A, Kd.B, Kd.C, Kd.D))
    nk = Ak.shape[0]
    # A 1 x 1 feedthrough scales (a matrix product would add +0.0 to every -0.0): the SISO
    # loop's matrices stay those of the scalar formulas, signed zeros included.
    scalar = Dk.shape == (1, 1)
    BuDk = Dk.item() * Bu if scalar else Bu @ Dk
    DkCp = Dk.item() * Cp if scalar else Dk @ Cp
    A = np.block([[Ap - BuDk @ Cp, Bu @ Ck], [-Bk @ Cp, Ak]])
    B = np.block([[BuDk, Bu, Bd], [Bk, np.zeros((nk, m)), np.zeros((nk, nd))]])
    C = np.block([[Cp, np.zeros((p, nk))], [-DkCp, Ck]])
    D[p:, :p] = Dk
    return A, B, C, D


@dataclass(frozen=True)
class ClosedLoopMaps:
    """Lifted closed-loop maps of one trial (all :class:`~liftedilc.lifting.LiftedSystem`).

    ``y_*`` map samples ``0..N-1`` of the input to displacement samples ``1..N`` (shift 1);
    ``u_*`` map them to the applied voltage at samples ``0..N-1`` (shift 0); a channel that
    is identically zero (the setpoint without feedback) is a zero ``CausalToeplitz``. Inputs:
    ``setpoint`` (``rho``, what the feedback compares ``y`` with), ``input`` (voltage ``w``
    added after the controller: ILC or compensation), ``disturbance`` (force ``d``). For a
    ``p x m`` loop each map is the block operator of its channels (``LiftedBlockSystem``, a
    zero one a ``CausalBlockToeplitz``), time-major as :func:`~liftedilc.lifting.lift`.

    Built by :meth:`InnerLoop.maps`.

    Parameters
    ----------
    y_setpoint, y_input, y_disturbance : LiftedSystem or CausalToeplitz
        Setpoint, added voltage and disturbance force to displacement (shift 1).
    u_setpoint, u_input, u_disturbance : LiftedSystem or CausalToeplitz
        The same inputs to the applied voltage (shift 0).

    Examples
    --------
    >>> from liftedilc import inner_loop
    >>> from liftedilc.apps.amb import amb_feedback, amb_linear_model
    >>> maps = inner_loop(amb_linear_model(), amb_feedback(), dt=1e-5).maps(20)
    >>> maps.y_input.shape, maps.y_input.shift, maps.u_input.shift
    ((20, 20), 1, 0)
    """

    y_setpoint: LiftedSystem | CausalToeplitz
    y_input: LiftedSystem | CausalToeplitz
    y_disturbance: LiftedSystem | CausalToeplitz
    u_setpoint: LiftedSystem | CausalToeplitz
    u_input: LiftedSystem | CausalToeplitz
    u_disturbance: LiftedSystem | CausalToeplitz


@dataclass(frozen=True)
class InnerLoop:
    """A plant (inputs ``[u, d]``) in discrete feedback ``v = K(rho - y) + w``.

    Build with :func:`inner_loop`. ``system`` is the discrete closed loop, inputs
    ``[rho, w, d]``, outputs ``[y, v]``; for a plant with ``p`` outputs and ``m`` control
    inputs ``rho`` and ``y`` have ``p`` channels, ``w`` and ``v`` ``m`` (SISO: one each).

    Parameters
    ----------
    plant : control.StateSpace
        The discrete (ZOH) plant.
    controller : control.StateSpace or None
        The discrete controller ``K`` (``m x p``); ``None``: no feedback.
    system : control.StateSpace
        The discrete closed loop, inputs ``[rho, w, d]``, outputs ``[y, v]``.
    dt : float
        Sample time (s).

    Examples
    --------
    >>> from liftedilc import inner_loop
    >>> from liftedilc.apps.amb import amb_feedback, amb_linear_model
    >>> loop = inner_loop(amb_linear_model(), amb_feedback(), dt=1e-5)
    >>> loop.dt, loop.system.ninputs, loop.system.noutputs, len(loop.poles)
    (1e-05, 3, 2, 5)
    >>> loop.channels
    (1, 1, 1)
    """

    plant: ct.StateSpace
    controller: ct.StateSpace | None
    system: ct.StateSpace
    _: KW_ONLY
    dt: float

    @property
    def poles(self) -> np.ndarray:
        return np.sort_complex(self.system.poles())

    @property
    def channels(self) -> tuple[int, int, int]:
        """``(p, m, nd)``: outputs ``y``, control inputs ``u`` and disturbance inputs ``d``
        (``nd = 1`` with a zero column when the plant has none)."""
        p = self.plant.noutputs
        m = self.system.noutputs - p
        return p, m, self.system.ninputs - p - m

    def maps(self, N: int) -> ClosedLoopMaps:
        """The six lifted closed-loop maps over a trial of ``N`` samples."""
        N = as_int(N, "N", minimum=1)
        s = self.system
        p, m, nd = self.channels
        ins = {"rho": range(0, p), "w": range(p, p + m), "d": range(p + m, p + m + nd)}
        outs = {"y": range(0, p), "v": range(p, p + m)}

        def channel(i, o, shift):
            i, o = ins[i], outs[o]
            if len(i) == len(o) == 1:
                return _siso_channel(s, i[0], o[0], shift, N)
            sub = s[list(o), list(i)]
            H = block_markov_parameters(sub.A, sub.B, sub.C, sub.D, 2 * sub.nstates + 2)
            if not np.any(H):
                return CausalBlockToeplitz(np.zeros((N, len(o), len(i))))   # absent channel
            return lift(sub, N, shift=shift)
        return ClosedLoopMaps(
            y_setpoint=channel("rho", "y", 1), y_input=channel("w", "y", 1),
            y_disturbance=channel("d", "y", 1), u_setpoint=channel("rho", "v", 0),
            u_input=channel("w", "v", 0), u_disturbance=channel("d", "v", 0))


def _siso_channel(s: ct.StateSpace, i: int, o: int, shift: int, N: int):
    sub = s[o, i]
    if not np.any(sub.D) and not np.any(sub.C @ sub.B) and (
            sub.nstates == 0 or not np.any(np.abs(_markov(sub, 2 * sub.nstates + 2)))):
        return CausalToeplitz(np.zeros(N))  # structurally absent channel
    return lift(s, N, input_indices=i, output_indices=o, shift=shift)


def inner_loop(plant, controller=None, *, dt: float | None = None,
               check: bool = True) -> InnerLoop:
    """Close the discrete loop ``v = K(rho - y) + w`` around ``plant``.

    SISO is the ``1 x 1`` case: a plant with ``p`` outputs whose first ``m`` inputs are the
    control inputs ``u`` (the rest disturbances ``d``) takes an ``m x p`` controller; ``m``
    is the controller's output count (``1`` for a single-output plant without a
    controller system, else all of the plant's inputs; a number ``k`` is ``k I``).

    Parameters
    ----------
    plant : control.StateSpace
        Inputs ``[u, d]`` (voltage, disturbance force), outputs ``y``; continuous (then
        ``dt`` is required, ZOH) or discrete.
    controller : control.StateSpace, control.TransferFunction, FeedbackDesign or None
        Discrete controller (or continuous, then Tustin at ``dt``), ``m x p``; a number
        ``k``: the static ``k I``; ``None``: no feedback.
    dt : float, optional
        Sample time.
    check : bool
        Raise :class:`UnstableLoopError` (naming the poles) if the loop is unstable.

    Returns
    -------
    InnerLoop
        The discrete closed loop; :meth:`InnerLoop.maps` lifts it.

    Raises
    ------
    SystemTypeError
        If ``plant`` or ``controller`` is not a python-control system (or a number).
    DimensionError
        If the controller does not have ``p`` inputs or has more outputs than the plant
        has inputs.
    SampleTimeError
        If ``dt`` is missing for a continuous plant, or disagrees with the sample time of
        a discrete plant or of a :class:`FeedbackDesign`.
    ParameterError
        If the plant is not strictly proper.
    UnstableLoopError
        If ``check`` and the closed loop is unstable.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc import inner_loop
    >>> from liftedilc.apps.amb import amb_feedback, amb_linear_model
    >>> loop = inner_loop(amb_linear_model(), amb_feedback(), dt=1e-5)
    >>> bool(np.max(np.abs(loop.poles)) < 1)
    True

    Two coupled lags, one of them unstable, in a 2 x 2 loop (the number 100 is ``100 I``):

    >>> import control as ct
    >>> P = ct.ss([[1.0, 0.5], [0.0, -2.0]], np.eye(2), np.eye(2), np.zeros((2, 2)))
    >>> loop = inner_loop(P, 100.0, dt=1e-3)
    >>> loop.channels, loop.system.ninputs, loop.system.noutputs
    ((2, 2, 1), 5, 4)
    >>> inner_loop(P, ct.tf([1.0], [1.0]), dt=1e-3)
    Traceback (most recent call last):
    ...
    liftedilc.errors.DimensionError: controller must have the plant's 2 outputs as inputs ...
    """
    if isinstance(plant, ct.TransferFunction):
        plant = ct.ss(plant)
    if not isinstance(plant, ct.StateSpace):
        raise SystemTypeError(f"plant must be a control.StateSpace, got {type(plant).__name__}")
    pd = discretize(plant, dt=dt)
    dt = float(pd.dt)
    p = pd.noutputs
    Kd = _controller_discrete(controller, dt, p)
    m = Kd.noutputs if Kd is not None else (1 if p == 1 else pd.ninputs)
    if Kd is not None and (Kd.ninputs != p or m > pd.ninputs):
        raise DimensionError(
            f"controller must have the plant's {p} outputs as inputs and at most its "
            f"{pd.ninputs} inputs as outputs, got {Kd.noutputs} x {Kd.ninputs} (outputs x "
            "inputs)")
    Ap, Cp = np.asarray(pd.A, float), np.asarray(pd.C, float)
    Bu = np.asarray(pd.B, float)[:, :m]
    # A plant without disturbance inputs gets one zero column (the loop's inputs are
    # always [rho, w, d]).
    Bd = np.asarray(pd.B, float)[:, m:] if pd.ninputs > m else np.zeros((pd.nstates, 1))
    if float(np.abs(pd.D).max()) != 0.0:
        raise ParameterError("plant must be strictly proper (D = 0)")
    A, B, C, D = _closed_loop_matrices(Ap, Bu, Bd, Cp, Kd)
    names = (_names("rho", p) + _names("w", m) + _names("d", Bd.shape[1]),
             _names("y", p) + _names("v", m))
    sys = ct.ss(A, B, C, D, dt, inputs=names[0], outputs=names[1])
    if check:
        check_stable(np.linalg.eigvals(A), dt=dt, what="inner loop")
    return InnerLoop(plant=pd, controller=Kd, system=sys, dt=dt)


def _names(base: str, n: int) -> list[str]:
    return [base] if n == 1 else [f"{base}[{i}]" for i in range(n)]


def _controller_discrete(controller, dt: float, p: int = 1) -> ct.StateSpace | None:
    if controller is None:
        return None
    if isinstance(controller, FeedbackDesign):
        if not np.isclose(controller.dt, dt, rtol=1e-12, atol=0):
            raise SampleTimeError(f"controller was discretized at dt={controller.dt}, "
                                  f"the loop runs at dt={dt}")
        return controller.discrete
    if isinstance(controller, (int, float)) and not isinstance(controller, bool):
        if p == 1:
            return ct.ss([], [], [], float(controller), dt)
        return ct.ss(np.zeros((0, 0)), np.zeros((0, p)), np.zeros((p, 0)),
                     float(controller) * np.eye(p), dt)
    if isinstance(controller, ct.TransferFunction):
        controller = ct.ss(controller)
    if not isinstance(controller, ct.StateSpace):
        raise SystemTypeError("controller must be a control.StateSpace, TransferFunction, "
                              f"FeedbackDesign, a number or None; got {type(controller).__name__}")
    if ct.isctime(controller, strict=True):
        return ct.c2d(controller, dt, "tustin")
    return discretize(controller, dt=dt)


def closed_loop_poles_s(loop: InnerLoop) -> np.ndarray:
    """Closed-loop poles of the discrete loop mapped to 1/s.

    Parameters
    ----------
    loop : InnerLoop
        A closed loop from :func:`inner_loop`.

    Returns
    -------
    ndarray of complex
        ``log(z) / dt`` (1/s) for each discrete pole ``z``, sorted as
        :attr:`InnerLoop.poles`.

    Examples
    --------
    >>> from liftedilc import inner_loop
    >>> from liftedilc.loops import closed_loop_poles_s
    >>> from liftedilc.apps.amb import amb_feedback, amb_linear_model
    >>> s = closed_loop_poles_s(inner_loop(amb_linear_model(), amb_feedback(), dt=1e-5))
    >>> len(s), bool(s.real.max() < -1000)
    (5, True)
    """
    return np.log(loop.poles.astype(complex)) / loop.dt


ILC_INPUTS = ("setpoint", "voltage")


def _static(name_in: str, name_out: str, gain: float, dt: float) -> ct.StateSpace:
    return ct.ss([], [], [], [[gain]], dt, inputs=[name_in], outputs=[name_out])


def _named(sys: ct.StateSpace, inputs, outputs, dt: float) -> ct.StateSpace:
    return ct.ss(sys.A, sys.B, sys.C, sys.D, dt, inputs=inputs, outputs=outputs)


def is_composite(observer, compensation) -> bool:
    """True when an observer feeds a compensation other than ``"none"``.

    Parameters
    ----------
    observer : ESO or None
        The disturbance observer, if any.
    compensation : Compensation or None
        The disturbance compensation, if any (its ``kind`` is read).

    Returns
    -------
    bool
        Whether the real-time loop carries the observer and the compensation filter.

    Examples
    --------
    >>> from liftedilc.loops import is_composite
    >>> is_composite(None, None)
    False
    """
    return observer is not None and compensation is not None \
        and compensation.kind != "none"


def realtime_controller(*, dt: float, feedback=None, learning_filter=None, observer=None,
                        compensation=None, ilc_input: str = "setpoint") -> ct.StateSpace:
    """The discrete real-time controller: inputs ``[r, ff, y]``, outputs ``[v, u_ilc, d_hat]``.

    ``ff`` is the stored feedforward of the law (``law.update`` of the previous trial);
    ``u_ilc = ff + P (r - y)``.

    Parameters
    ----------
    dt : float
        Sample time (s); every block runs at it.
    feedback : control.StateSpace or None
        Discrete inner controller on ``rho - y`` (``None``: no inner loop).
    learning_filter : control.StateSpace or None
        The learning law's real-time filter ``P`` on ``e(n) = r(n) - y(n)``
        (``law.realtime``); ``None``: a purely offline law.
    observer : ESO or None
        An observer with ``system()``: inputs ``[v, y]``, output ``d_hat``.
    compensation : Compensation or None
        With ``kind`` and the discrete filter ``discrete`` (``d_hat`` to voltage).
    ilc_input : str
        ``"setpoint"`` (``rho = r + u_ilc``) or ``"voltage"`` (``v = K(r - y) + u_ilc``).

    Returns
    -------
    control.StateSpace
        The discrete controller at ``dt``, inputs ``[r, ff, y]``, outputs
        ``[v, u_ilc, d_hat]`` (``d_hat`` is zero without an observer and compensation).

    Raises
    ------
    ParameterError
        If ``dt`` is not positive.
    InvalidChoiceError
        If ``ilc_input`` is unknown, or the compensation has no causal implementation.

    Examples
    --------
    >>> from liftedilc.loops import realtime_controller
    >>> from liftedilc.apps.amb import amb_feedback
    >>> ctrl = realtime_controller(dt=1e-5, feedback=amb_feedback().discrete)
    >>> ctrl.input_labels, ctrl.output_labels, ctrl.nstates
    (['r', 'ff', 'y'], ['v', 'u_ilc', 'd_hat'], 2)
    """
    dt = as_positive(dt, "dt")
    check_choice(ilc_input, "ilc_input", ILC_INPUTS)
    blocks = [ct.summing_junction(["r", "-y"], "e", dt=dt),
              ct.summing_junction(["ff", "uP"], "u_ilc", dt=dt)]
    if learning_filter is not None:
        blocks.append(_named(learning_filter, ["e"], ["uP"], dt))
    else:
        blocks.append(_static("e", "uP", 0.0, dt))
    if feedback is not None:
        if ilc_input == "setpoint":
            blocks.append(ct.summing_junction(["r", "u_ilc", "-y"], "eK", dt=dt))
            blocks.append(ct.summing_junction(["uK", "ucomp"], "v", dt=dt))
        else:
            blocks.append(ct.summing_junction(["r", "-y"], "eK", dt=dt))
            blocks.append(ct.summing_junction(["uK", "u_ilc", "ucomp"], "v", dt=dt))
        blocks.append(_named(discretize(feedback, dt=dt), ["eK"], ["uK"], dt))
    else:
        blocks.append(ct.summing_junction(["u_ilc", "ucomp"], "v", dt=dt))
    if is_composite(observer, compensation):
        if compensation.discrete is None:
            raise InvalidChoiceError(
                f"compensation kind {compensation.kind!r} has no causal real-time "
                "implementation (the exact gain is improper)")
        blocks.append(_named(observer.system(), ["v", "y"], ["d_hat"], dt))
        blocks.append(_named(compensation.discrete, ["d_hat"], ["ucomp"], dt))
    else:
        blocks.append(_static("y", "d_hat", 0.0, dt))
        blocks.append(_static("d_hat", "ucomp", 0.0, dt))
    return ct.interconnect(blocks, inputs=["r", "ff", "y"], outputs=["v", "u_ilc", "d_hat"],
                           dt=dt, check_unused=False)


def plant_matrices(plant, *, dt: float):
    """ZOH matrices ``(A, B, C, D)`` of a plant with inputs ``[u]`` or ``[u, d]``.

    ``B`` and ``D`` always have two columns ``[u, d]``: a plant without a disturbance input
    gets a zero ``d`` column (the disturbance then has no effect).

    Parameters
    ----------
    plant : control.StateSpace
        Inputs ``[u]`` or ``[u, d]``, one output; continuous (sampled by ZOH at ``dt``) or
        discrete.
    dt : float
        Sample time (s).

    Returns
    -------
    A, B, C, D : ndarray
        The discrete matrices; ``B`` is ``n x 2`` and ``D`` is ``1 x 2``.

    Raises
    ------
    NotSISOError
        If the plant has more than one output or more than two inputs.

    Examples
    --------
    >>> from liftedilc.loops import plant_matrices
    >>> from liftedilc.apps.amb import amb_linear_model
    >>> A, B, C, D = plant_matrices(amb_linear_model()[0, 0], dt=1e-5)
    >>> A.shape, B.shape, C.shape, D.shape, float(abs(B[:, 1]).max())
    ((3, 3), (3, 2), (1, 3), (1, 2), 0.0)
    """
    pd = discretize(plant, dt=dt)
    if pd.noutputs != 1 or pd.ninputs not in (1, 2):
        raise NotSISOError(f"plant must have inputs [u] or [u, d] and one output, got "
                           f"{pd.ninputs} inputs and {pd.noutputs} outputs")
    A, B, C, D = (np.asarray(M, float) for M in (pd.A, pd.B, pd.C, pd.D))
    if pd.ninputs == 1:
        B = np.hstack([B, np.zeros((B.shape[0], 1))])
        D = np.hstack([D, np.zeros((1, 1))])
    return A, B, C, D


def realtime_loop(plant, *, dt: float, feedback=None, learning_filter=None, observer=None,
                  compensation=None, ilc_input: str = "setpoint") -> ct.StateSpace:
    """Controller and ZOH plant closed: inputs ``[r, ff, d]``, outputs ``[y, v, u_ilc, d_hat]``.

    The pieces are those of :func:`realtime_controller`; ``plant`` has inputs ``[u]`` or
    ``[u, d]`` (continuous: sampled by ZOH at ``dt``).

    Parameters
    ----------
    plant : control.StateSpace
        Inputs ``[u]`` or ``[u, d]``, one output.
    dt : float
        Sample time (s).
    feedback, learning_filter, observer, compensation, ilc_input
        As in :func:`realtime_controller`.

    Returns
    -------
    control.StateSpace
        The discrete closed loop, inputs ``[r, ff, d]``, outputs ``[y, v, u_ilc, d_hat]``.

    Raises
    ------
    NotSISOError
        If the plant has more than one output or more than two inputs.
    ParameterError, InvalidChoiceError
        As in :func:`realtime_controller`.

    Examples
    --------
    >>> from liftedilc.loops import realtime_loop
    >>> from liftedilc.apps.amb import amb_feedback, amb_linear_model
    >>> sys = realtime_loop(amb_linear_model(), dt=1e-5, feedback=amb_feedback().discrete)
    >>> sys.input_labels, sys.output_labels, sys.nstates
    (['r', 'ff', 'd'], ['y', 'v', 'u_ilc', 'd_hat'], 5)
    """
    ctrl = realtime_controller(dt=dt, feedback=feedback, learning_filter=learning_filter,
                               observer=observer, compensation=compensation,
                               ilc_input=ilc_input)
    A, B, C, D = plant_matrices(plant, dt=dt)
    sysp = ct.ss(A, B, C, D, float(ctrl.dt), inputs=["v", "d"], outputs=["y"])
    return ct.interconnect([ctrl, sysp], inputs=["r", "ff", "d"],
                           outputs=["y", "v", "u_ilc", "d_hat"], dt=float(ctrl.dt))


__all__ = ["STABILITY_TOL", "ILC_INPUTS", "FeedbackDesign", "place_feedback",
           "check_stable", "ClosedLoopMaps", "InnerLoop", "inner_loop",
           "closed_loop_poles_s", "is_composite", "realtime_controller", "plant_matrices",
           "realtime_loop"]
