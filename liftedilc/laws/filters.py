"""Learning laws as lifted operators.

Lifted convention (SPEC section 1): the error vector ``e = r(1..N) - y(1..N)`` is one
sample ahead of the input ``u(0..N-1)``, so a learning operator ``L`` acting on ``e``
already contains the one-sample lead of the relative-degree shift.

* **Arimoto P, D, PD laws** ``u_{k+1} = u_k + L e_k``: ``L = kp I`` (P-type), ``L = kd/dt
  (I - Z)`` (D-type: backward difference of ``e`` on the lifted window, ``Z`` the one-sample
  delay; the sample before the window is taken as zero), with an optional extra ``lead``
  of ``l`` samples (``L`` multiplied by the advance ``Z^-l``: a non-causal two-sided
  :class:`~liftedilc.operators.toeplitz.Toeplitz`, truncated at the end of the trial).
* **LTI filters** (:func:`lti_filter`, :func:`pi_filter`): any python-control system as
  a causal Toeplitz operator (shift 0, feedthrough kept). Continuous filters are discretized
  by **Tustin** by default (the usual choice for controllers; ``method=`` changes it). The
  paper's PI filters ``P(s) = 1.5 + 2.5/s``, ``Q(s) = 0.5 + 1/s`` become
  ``P(z) = 1.5 + 2.5 (dt/2)(z + 1)/(z - 1)`` etc.
* **Current-iteration law** (paper Eq. 17) :class:`CurrentIterationLaw`:
  ``u_k = u_{k-1} + P e_k + Q e_{k-1}``. ``Q`` (previous trial) is any lifted operator on
  the lifted error. ``P`` (current trial) is a *real-time* causal filter on the sampled
  error ``e(n) = r(n) - y(n)``; on the lifted window it acts as ``P Z`` (the sample
  ``y(n+1)`` is not measured when ``u(n)`` is applied). Hence the trial map
  ``T = (I + G P Z)^-1 (I - G Q)`` (see :mod:`liftedilc.trialmap`).
* **Q-filters** (:func:`q_filter`): causal (Butterworth, lifted impulse response) or
  zero-phase (forward-backward ``F F^T``, a symmetric two-sided Toeplitz of the filter's
  autocorrelation).
* **Norm-optimal ILC** (:class:`NormOptimalILC`): minimizes
  ``J = we |e_{k+1}|^2 + wdu |u_{k+1} - u_k|^2 + wu |u_{k+1}|^2`` with
  ``e_{k+1} = e_k - G (u_{k+1} - u_k)``. Closed form
  ``du = (we G^T G + (wdu + wu) I)^-1 (we G^T e_k - wu u_k)`` (dense, small N), or an O(N)
  **Riccati sweep**: the same problem as a time-varying LQ tracking problem on the
  state-space model of ``G`` (backward Riccati recursion, forward rollout); they agree to
  rounding. The closed form never inverts ``G`` (``cond(G)`` grows like ``3.7^N`` for the
  AMB because of the sampling zero near -3.73): ``we G^T G + (wdu + wu) I`` is positive
  definite with condition number at most ``1 + we |G|^2 / (wdu + wu)``. On an *open-loop
  unstable* plant the lifted ``G`` grows like ``exp(201.6 t)`` (AMB) over the trial: at
  N = 6000 (60 ms) both the closed form and the sweep lose digits (optimality residual
  ~1e-2 measured). Apply norm-optimal ILC to the stabilized loop (``G_c``), where the sweep
  satisfies the optimality condition to ~4e-11 at N = 6000 in 0.3 s.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.linalg as sla
import scipy.signal as sig

from liftedilc._validate import as_int, as_positive, as_signal, check_choice
from liftedilc.errors import DimensionError, SampleTimeError, SystemTypeError
from liftedilc.lifting import discretize, lift, siso_channel
from liftedilc.operators.statespace import realization
from liftedilc.operators.toeplitz import CausalToeplitz, Toeplitz, aslinearoperator

#: Largest N for which :meth:`NormOptimalILC.update` uses the dense closed form with
#: ``method="auto"``; above it, the Riccati sweep.
NORM_OPTIMAL_DENSE_MAX_N = 1500

#: Relative change of the Riccati matrix below which the backward sweep freezes its gains.
RICCATI_CONVERGED_RTOL = 1e-15

#: Relative size below which impulse-response taps of a Q-filter are cut (zero-phase taps).
Q_FILTER_TAIL_RTOL = 1e-12

NORM_OPTIMAL_METHODS = ("auto", "dense", "riccati")


def _delay(N: int) -> CausalToeplitz:
    col = np.zeros(N)
    if N > 1:
        col[1] = 1.0
    return CausalToeplitz(col, realization=realization([[0.0]], [1.0], [1.0], 0.0))


def delay_operator(N: int) -> CausalToeplitz:
    """The one-sample delay ``Z`` on a trial of ``N`` samples (``(Z x)[i] = x[i-1]``)."""
    return _delay(as_int(N, "N", minimum=1))


def _with_lead(op: CausalToeplitz, lead: int):
    if lead == 0:
        return op
    # Z^-lead op: taps shift to negative offsets; truncation at the trial end as the matrix.
    col = op.column
    return Toeplitz.from_taps(col, lead=lead, N=op.N)


def p_type(kp: float, N: int, *, lead: int = 0):
    """Arimoto P-type law ``u_{k+1}(n) = u_k(n) + kp e_k(n + 1 + lead)``.

    Examples
    --------
    >>> from liftedilc import p_type
    >>> p_type(0.5, 3).to_dense()
    array([[0.5, 0. , 0. ],
           [0. , 0.5, 0. ],
           [0. , 0. , 0.5]])
    """
    N = as_int(N, "N", minimum=1)
    lead = as_int(lead, "lead", minimum=0)
    kp = _real(kp, "kp")
    return _with_lead(CausalToeplitz.identity(N) * kp, lead)


def d_type(kd: float, N: int, dt: float, *, lead: int = 0):
    """Arimoto D-type law: ``kd (e(n+1+lead) - e(n+lead)) / dt``."""
    return pd_type(0.0, kd, N, dt, lead=lead)


def pd_type(kp: float, kd: float, N: int, dt: float, *, lead: int = 0):
    """PD-type law ``kp e(n+1+lead) + kd (e(n+1+lead) - e(n+lead)) / dt``.

    Examples
    --------
    >>> from liftedilc import pd_type
    >>> pd_type(1.0, 0.1, 3, 0.1).to_dense()
    array([[ 2.,  0.,  0.],
           [-1.,  2.,  0.],
           [ 0., -1.,  2.]])
    """
    N = as_int(N, "N", minimum=1)
    lead = as_int(lead, "lead", minimum=0)
    kp, kd = _real(kp, "kp"), _real(kd, "kd")
    dt = as_positive(dt, "dt")
    col = np.zeros(N)
    col[0] = kp + kd / dt
    if N > 1:
        col[1] = -kd / dt
    real = realization([[0.0]], [1.0], [-kd / dt], kp + kd / dt)
    return _with_lead(CausalToeplitz(col, realization=real), lead)


def _real(x, name: str) -> float:
    if isinstance(x, bool) or not isinstance(x, numbers.Real) or not np.isfinite(x):
        raise DimensionError(f"{name} must be a finite real number, got {x!r}")
    return float(x)


def lti_filter(system, N: int, dt: float | None = None, *,
               method: str = "tustin") -> CausalToeplitz:
    """A causal LTI filter as a lifted operator (shift 0, direct feedthrough kept).

    Continuous systems are discretized with ``method`` (Tustin by default) at ``dt``.
    """
    N = as_int(N, "N", minimum=1)
    sysd = _discrete_filter(system, dt, method)
    G = lift(sysd, N, shift=0)
    return G.as_causal()


def _discrete_filter(system, dt, method) -> ct.StateSpace:
    if isinstance(system, numbers.Real) and not isinstance(system, bool):
        if dt is None:
            raise SampleTimeError("a static gain needs dt= to build a discrete filter")
        return ct.ss([], [], [], float(system), as_positive(dt, "dt"))
    if not isinstance(system, (ct.StateSpace, ct.TransferFunction)):
        raise SystemTypeError(
            f"system must be a control.StateSpace or TransferFunction, got "
            f"{type(system).__name__}")
    return siso_channel(discretize(system, dt, method))


def pi_system(kp: float, ki: float, dt: float, *, method: str = "tustin") -> ct.StateSpace:
    """Discrete PI filter ``kp + ki/s`` (Tustin by default) as a ``control.StateSpace``."""
    kp, ki = _real(kp, "kp"), _real(ki, "ki")
    dt = as_positive(dt, "dt")
    if ki == 0.0:
        return ct.ss([], [], [], kp, dt)
    return discretize(ct.tf([kp, ki], [1.0, 0.0]), dt, method)


def pi_filter(kp: float, ki: float, N: int, dt: float, *,
              method: str = "tustin") -> CausalToeplitz:
    """The PI filter ``kp + ki/s`` discretized (Tustin by default) and lifted.

    Examples
    --------
    >>> from liftedilc import pi_filter
    >>> pi_filter(0.5, 1.0, 3, 0.1).column.round(3)   # Q(s) = 0.5 + 1/s, Tustin
    array([0.55, 0.1 , 0.1 ])
    """
    return lti_filter(pi_system(kp, ki, dt, method=method), N)


def q_filter(system, N: int, dt: float | None = None, *, zero_phase: bool = False,
             method: str = "tustin", tail_rtol: float = Q_FILTER_TAIL_RTOL):
    """Q-filter: causal (lifted impulse response) or zero-phase (``F F^T``, Toeplitz).

    Parameters
    ----------
    system : control system or tuple
        The filter ``F``, or ``(order, cutoff_hz)`` for a Butterworth low-pass at ``dt``.
    zero_phase : bool
        Return the symmetric two-sided Toeplitz operator with taps
        ``f[k] = sum_j c[j] c[j + |k|]`` (the autocorrelation of the impulse response ``c``):
        the frequency response is ``|F|^2``, no phase; the taps are cut where they fall below
        ``tail_rtol`` times the largest.

    Examples
    --------
    >>> from liftedilc import q_filter
    >>> Q = q_filter((2, 1000.0), 64, 1e-5, zero_phase=True)
    >>> bool(abs(Q.to_dense() - Q.to_dense().T).max() < 1e-15)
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
            raise DimensionError(f"cutoff_hz must be below the Nyquist frequency {0.5 / dt:g}, "
                                 f"got {fc:g}")
        b, a = sig.butter(order, fc, fs=1.0 / dt)
        A, B, C, D = sig.tf2ss(b, a)
        system = ct.ss(A, B, C, D, dt)
    F = lti_filter(system, N, dt, method=method)
    if not zero_phase:
        return F
    c = F.column
    keep = np.flatnonzero(np.abs(c) > tail_rtol * np.max(np.abs(c)))
    c = c[: keep[-1] + 1]
    ac = np.correlate(c, c, mode="full")  # lags -(n-1)..(n-1)
    n = len(c)
    return Toeplitz.from_taps(ac, lead=n - 1, N=N)


@dataclass(frozen=True)
class CurrentIterationLaw:
    """``u_k = u_{k-1} + P e_k + Q e_{k-1}`` (paper Eq. 17).

    Attributes
    ----------
    P : control.StateSpace or None
        Discrete real-time filter on the sampled error ``e(n) = r(n) - y(n)`` of the
        current trial (``None``: no current-trial term).
    Q : operator
        Lifted operator on the previous trial's lifted error ``e(1..N)``:
        :class:`~liftedilc.operators.CausalToeplitz`, :class:`~liftedilc.operators.Toeplitz`,
        dense ``ndarray`` or ``LinearOperator``.
    """

    P: ct.StateSpace | None
    Q: object

    @property
    def N(self) -> int:
        return int(aslinearoperator(self.Q).shape[0])

    def P_operator(self) -> CausalToeplitz | None:
        """Lifted ``P`` on the sampled error (shift 0), or ``None``."""
        if self.P is None:
            return None
        return lift(self.P, self.N, shift=0).as_causal()

    def learn(self, e_prev) -> np.ndarray:
        """The previous-trial term ``Q e_{k-1}``."""
        e_prev = as_signal(e_prev, "e_prev", self.N)
        return np.asarray(aslinearoperator(self.Q).matvec(e_prev)).ravel()


def current_iteration_law(P, Q, N: int, dt: float, *, method: str = "tustin"
                          ) -> CurrentIterationLaw:
    """Build a :class:`CurrentIterationLaw` from LTI filters (continuous ones by ``method``).

    ``P`` and ``Q`` may be python-control systems, numbers, or ``None``/0 (absent); ``Q``
    may also be a lifted operator (used as given).

    Examples
    --------
    The paper's PI gains:

    >>> import control as ct
    >>> from liftedilc import current_iteration_law
    >>> law = current_iteration_law(ct.tf([1.5, 2.5], [1, 0]), ct.tf([0.5, 1], [1, 0]),
    ...                             100, 1e-5)
    >>> round(float(law.P.D[0, 0]), 7), round(float(law.Q.column[0]), 7)
    (1.5000125, 0.5000050)
    """
    N = as_int(N, "N", minimum=1)
    dt = as_positive(dt, "dt")
    Pd = None if (P is None or (isinstance(P, numbers.Real) and P == 0)) else \
        _discrete_filter(P, dt, method)
    if Q is None or (isinstance(Q, numbers.Real) and Q == 0):
        Qop = CausalToeplitz(np.zeros(N))
    elif isinstance(Q, (CausalToeplitz, Toeplitz, np.ndarray)):
        Qop = Q
        if aslinearoperator(Q).shape != (N, N):
            raise DimensionError(f"Q must be {N} x {N}, got {aslinearoperator(Q).shape}")
    else:
        Qop = lti_filter(_discrete_filter(Q, dt, method), N)
    return CurrentIterationLaw(P=Pd, Q=Qop)


@dataclass(frozen=True)
class NormOptimalILC:
    """Norm-optimal ILC weights: ``J = we|e|^2 + wdu|du|^2 + wu|u|^2`` (scalars).

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc import NormOptimalILC, lift
    >>> G = lift(ct.tf([1], [1, 1]), 50, dt=0.1)
    >>> law = NormOptimalILC(we=1.0, wdu=1e-2)
    >>> e = np.ones(50); u = np.zeros(50)
    >>> a = law.update(G, u, e, method="dense"); b = law.update(G, u, e, method="riccati")
    >>> bool(np.allclose(a, b, rtol=1e-9, atol=0))
    True
    """

    we: float = 1.0
    wdu: float = 0.0
    wu: float = 0.0

    def __post_init__(self):
        as_positive(self.we, "we")
        as_positive(self.wdu, "wdu", allow_zero=True)
        as_positive(self.wu, "wu", allow_zero=True)
        if self.wdu + self.wu == 0:
            raise DimensionError("wdu + wu must be > 0: without input weights the optimum is "
                                 "plant inversion, which explodes (sampling zeros)")

    def _M(self, Gd: np.ndarray) -> np.ndarray:
        N = Gd.shape[0]
        return self.we * Gd.T @ Gd + (self.wdu + self.wu) * np.eye(N)

    def operators(self, G):
        """Dense ``(L_u, L_e)`` with ``u_{k+1} = L_u u_k + L_e e_k`` (closed form)."""
        Gd = _dense(G)
        M = self._M(Gd)
        cf = sla.cho_factor(M)
        L_e = sla.cho_solve(cf, self.we * Gd.T)
        L_u = np.eye(Gd.shape[0]) - self.wu * sla.cho_solve(cf, np.eye(Gd.shape[0]))
        return L_u, L_e

    def learning_matrix(self, G) -> np.ndarray:
        """``L_e = (we G^T G + (wdu + wu) I)^-1 we G^T`` (dense)."""
        return self.operators(G)[1]

    def update(self, G, u, e, *, method: str = "auto") -> np.ndarray:
        """Next input ``u_{k+1}`` from ``u_k`` and ``e_k`` (dense or Riccati)."""
        check_choice(method, "method", NORM_OPTIMAL_METHODS)
        N = int(aslinearoperator(G).shape[0])
        u = as_signal(u, "u", N)
        e = as_signal(e, "e", N)
        if method == "auto":
            method = "dense" if N <= NORM_OPTIMAL_DENSE_MAX_N else "riccati"
        if method == "dense":
            Gd = _dense(G)
            rhs = self.we * Gd.T @ e - self.wu * u
            return u + sla.cho_solve(sla.cho_factor(self._M(Gd)), rhs)
        return u + riccati_sweep(G, e, u, we=self.we, wdu=self.wdu, wu=self.wu)

    def trial_operator_u(self, G) -> np.ndarray:
        """Input-space trial map ``u_{k+1} - u* = M^-1 wdu (u_k - u*)``, dense."""
        Gd = _dense(G)
        return self.wdu * np.linalg.solve(self._M(Gd), np.eye(Gd.shape[0]))


def _dense(G) -> np.ndarray:
    if isinstance(G, (CausalToeplitz, Toeplitz)):
        return G.to_dense()
    if isinstance(G, np.ndarray):
        return np.asarray(G, float)
    raise SystemTypeError(f"G must be a lifted operator or array, got {type(G).__name__}")


def riccati_sweep(G: CausalToeplitz, e, u, *, we: float = 1.0, wdu: float = 0.0,
                  wu: float = 0.0) -> np.ndarray:
    """Norm-optimal input change ``du`` by an O(N n^2) Riccati sweep.

    With the realization ``(A, B, C, D)`` of ``G`` (``y[i] = C x[i] + D du[i]``,
    ``x[i+1] = A x[i] + B du[i]``, ``x[0] = 0``), minimize
    ``sum_i we (e[i] - y[i])^2 + wdu du[i]^2 + wu (u[i] + du[i])^2``: a time-varying LQ
    tracking problem. Backward: ``V_i(x) = x'P_i x + 2 p_i'x``; forward: the optimal
    feedback ``du[i] = -(K_i x[i] + g_i) / H_i``. Once ``P_i`` has converged (relative change
    below :data:`RICCATI_CONVERGED_RTOL`) the gains are frozen. Measured: N = 1e5 on the
    closed-loop AMB (order 5) in 2.6 s on a loaded 2-core machine, optimality residual 4e-11.
    """
    if not isinstance(G, CausalToeplitz) or G.realization is None:
        raise SystemTypeError("the Riccati sweep needs a causal operator with a state-space "
                              "realization (e.g. from lift())")
    N = G.N
    e = as_signal(e, "e", N)
    u = as_signal(u, "u", N)
    real = G.realization
    A, B, C, D = real.A, real.B.ravel(), real.C.ravel(), float(real.D)
    # Diagonal balancing keeps P well scaled (AMB: states in m, m/s, A; B ~ 1e-13).
    if real.order:
        _, Tb = sla.matrix_balance(A, permute=False)
        t = np.diag(Tb)
        A = A * (1 / t)[:, None] * t[None, :]
        B = B / t
        C = C * t
    n = A.shape[0]
    Qx = we * np.outer(C, C)
    S = we * C * D
    Rv = we * D * D + wdu + wu
    At = np.ascontiguousarray(A.T)
    P = np.zeros((n, n))
    p = np.zeros(n)
    Ks = np.empty((N, n))
    gs = np.empty(N)
    Hs = np.empty(N)
    # The Riccati matrix P_i does not depend on the data and converges (backwards) to the
    # stationary solution; from then on the gains are frozen, which leaves only the O(n)
    # data recursion per step. Converged means a relative change at rounding level.
    converged = False
    Kr = S.copy()
    H = Rv
    for i in range(N - 1, -1, -1):
        if not converged:
            PB = P @ B
            H = Rv + B @ PB
            Kr = S + At @ PB          # cross term (n,)
            Pn = Qx + At @ P @ A - np.outer(Kr, Kr) / H
            Pn = 0.5 * (Pn + Pn.T)
            scale = np.max(np.abs(Pn))
            converged = bool(scale > 0 and np.max(np.abs(Pn - P)) <= RICCATI_CONVERGED_RTOL
                             * scale)
            P = Pn
        g = -we * e[i] * D + wu * u[i] + B @ p
        Ks[i], gs[i], Hs[i] = Kr, g, H
        p = (-we * e[i]) * C + At @ p - Kr * (g / H)
    x = np.zeros(n)
    du = np.empty(N)
    for i in range(N):
        v = -(Ks[i] @ x + gs[i]) / Hs[i]
        du[i] = v
        x = A @ x + B * v
    return du


__all__ = ["NORM_OPTIMAL_DENSE_MAX_N", "RICCATI_CONVERGED_RTOL", "Q_FILTER_TAIL_RTOL",
           "NORM_OPTIMAL_METHODS",
           "delay_operator", "p_type", "d_type", "pd_type", "lti_filter", "pi_system",
           "pi_filter", "q_filter", "CurrentIterationLaw", "current_iteration_law",
           "NormOptimalILC", "riccati_sweep"]
