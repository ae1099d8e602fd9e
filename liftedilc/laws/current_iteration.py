"""The current-iteration law ``u_k = u_{k-1} + P e_k + Q e_{k-1}`` (paper Eq. 17).

``Q`` (previous trial) is any lifted operator on the lifted error. ``P`` (current trial)
is a *real-time* causal filter on the sampled error ``e(n) = r(n) - y(n)``; on the lifted
window it acts as ``P Z`` (the sample ``y(n+1)`` is not measured when ``u(n)`` is applied,
``Z`` the one-sample delay). With ``e_k = e* - G u_k`` for the lifted map ``G`` from the
ILC signal to the error window, subtracting consecutive trials gives
(``docs/theory/composite-eso-ilc.md``, "The ILC law and the trial recursion")::

    T_e = (I + G P Z)^-1 (I - G Q),     T_u = (I + P Z G)^-1 (I - Q G).

**MIMO** (``docs/theory/mimo-laws.md``): for a ``p x m`` plant ``Q`` has ``m x p`` blocks
and ``P`` is an ``m x p`` discrete system or gain matrix (the matrix feedback gain), ``Z``
the one-sample delay on the ``p`` error channels; the same formulas hold with ``I`` the
identity on ``p`` (error) or ``m`` (input) channels, the maps block causal Toeplitz when
``G`` and ``Q`` are.

The real-time part is :attr:`CurrentIterationLaw.realtime` (run by the real-time loop of
:mod:`liftedilc.loops`); :meth:`CurrentIterationLaw.update` returns the *offline*
feedforward ``u + Q e`` that is stored for the next trial, where ``u`` is the ILC signal
applied in the trial just run (the stored feedforward plus the ``P`` term).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import control as ct
import numpy as np

from liftedilc._validate import as_int, as_matrix, as_positive, as_signal
from liftedilc.errors import DimensionError, NumericalError
from liftedilc.lifting import discretize
from liftedilc.operators.block import CausalBlockToeplitz
from liftedilc.operators.toeplitz import CausalToeplitz

from ._maps import (
    apply,
    block_delay,
    blocks_of,
    causal,
    causal_identity,
    check_plant,
    check_samples,
    compose,
    dense,
    identity_minus_product,
    lifted_filter,
    operator_record,
    samples_of,
    shape_of,
    system_record,
)
from .base import LawMaps
from .filters import delay_operator, discrete_filter, lti_filter


@dataclass(frozen=True)
class CurrentIterationLaw:
    """``u_k = u_{k-1} + P e_k + Q e_{k-1}`` (paper Eq. 17; see the module docs).

    Build it from filters with :func:`current_iteration_law`.

    Parameters
    ----------
    P : control.StateSpace or None
        Discrete real-time filter on the sampled error ``e(n) = r(n) - y(n)`` of the
        current trial (``None``: no current-trial term); ``m x p`` for a ``p x m`` plant.
    Q : operator
        Lifted operator on the previous trial's lifted error ``e(1..N)``:
        :class:`~liftedilc.operators.CausalToeplitz`, :class:`~liftedilc.operators.Toeplitz`,
        dense ``ndarray`` or ``LinearOperator``; for a ``p x m`` plant a block operator
        with ``m x p`` blocks.
    label : str
        Name in tables and reports (default ``"current-iteration P, Q"``).

    Raises
    ------
    DimensionError
        If a block ``Q`` and ``P`` disagree on the channel counts.

    Examples
    --------
    Without ``P`` the error map is ``I - G Q``, checked against the dense product:

    >>> import control as ct, numpy as np
    >>> from liftedilc import lift, p_type
    >>> from liftedilc.laws import CurrentIterationLaw
    >>> G = lift(ct.tf([1], [1, 1]), 5, dt=0.1)
    >>> law = CurrentIterationLaw(P=None, Q=p_type(2.0, 5))
    >>> Te = law.trial_maps(G).error
    >>> bool(np.allclose(Te.to_dense(), np.eye(5) - G.to_dense() @ (2.0 * np.eye(5))))
    True
    >>> law.update(np.zeros(5), np.ones(5)).tolist()
    [2.0, 2.0, 2.0, 2.0, 2.0]
    """

    P: ct.StateSpace | None
    Q: object
    label: str = ""

    def __post_init__(self):
        if self.P is not None and blocks_of(self.Q) != (1, 1):
            want = blocks_of(self.Q)
            if (self.P.noutputs, self.P.ninputs) != want:
                raise DimensionError(
                    f"P must have {want[0]} outputs (plant inputs) and {want[1]} inputs "
                    f"(errors) like Q's blocks, got {self.P.noutputs} x {self.P.ninputs}")

    @property
    def N(self) -> int:
        return samples_of(self.Q)

    @property
    def name(self) -> str:
        return self.label or "current-iteration P, Q"

    @property
    def realtime(self) -> ct.StateSpace | None:
        """The real-time filter ``P`` (run inside the loop), or ``None``."""
        return self.P

    def P_operator(self) -> CausalToeplitz | None:
        """Lifted ``P`` on the sampled error (shift 0), or ``None``."""
        if self.P is None:
            return None
        return lifted_filter(self.P, self.N)

    def learn(self, e_prev) -> np.ndarray:
        """The previous-trial term ``Q e_{k-1}``."""
        e_prev = as_signal(e_prev, "e_prev", shape_of(self.Q)[1])
        return apply(self.Q, e_prev)

    def update(self, u, e) -> np.ndarray:
        """The stored feedforward of the next trial, ``u + Q e`` (offline part only).

        ``u`` is the ILC signal applied in the trial just run (feedforward plus the
        real-time ``P`` term), ``e`` its lifted error; the next trial adds ``P e`` in real
        time (:attr:`realtime`).
        """
        u = as_signal(u, "u", shape_of(self.Q)[0])
        return u + self.learn(e)

    def trial_maps(self, G) -> LawMaps:
        """``T_e = (I + G P Z)^-1 (I - G Q)``, ``T_u = (I + P Z G)^-1 (I - Q G)``.

        ``G`` is the ``N x N`` lifted map from the ILC signal (samples ``0..N-1``) to the
        output on the error window (samples ``1..N``). ``T_e`` is causal Toeplitz when ``G``
        and ``Q`` are, dense when ``Q`` is an array, lazy otherwise.
        """
        N = self.N
        check_plant(G, self.Q, N)
        m, p = blocks_of(self.Q)
        P = self.P_operator()
        # One identity object per side (the same one for a single channel, as before).
        I_e = causal_identity(N, p)
        I_u = I_e if m == p else causal_identity(N, m)
        if P is None:
            return LawMaps(error=_times(I_e, identity_minus_product(G, self.Q), True),
                           input=lambda: _times(I_u, identity_minus_product(self.Q, G), True),
                           exact=True, incremental=True)
        Z = delay_operator(N) if p == 1 else block_delay(N, p)
        Gc = causal(G)
        if Gc is not None:
            # Same operation order as the scheme's sensitivity (identical rounding).
            sens_e = (I_e + Gc @ P @ Z).inverse()

            def sens_u():
                return (I_u + P @ Z @ Gc).inverse()
        else:
            Gd, PZ = dense(G), (P @ Z).to_dense()
            sens_e = _inv(np.eye(Gd.shape[0]) + Gd @ PZ, "I + G P Z")

            def sens_u():
                return _inv(np.eye(PZ.shape[0]) + PZ @ Gd, "I + P Z G")
        return LawMaps(error=_times(sens_e, identity_minus_product(G, self.Q), False),
                       input=lambda: _times(sens_u(), identity_minus_product(self.Q, G), False),
                       exact=True, incremental=True)

    def record(self) -> dict:
        return {"family": "current_iteration", "name": self.name, "N": self.N,
                "P": system_record(self.P), "Q": operator_record(self.Q)}


def _inv(M: np.ndarray, what: str) -> np.ndarray:
    try:
        return np.linalg.inv(M)
    except np.linalg.LinAlgError as exc:
        raise NumericalError(f"{what} is singular to working precision ({exc}): the "
                             "real-time loop has no trial map") from exc


def _times(sens, base, no_P: bool):
    # Without P a dense map is returned as is; structured maps are composed with the
    # identity, exactly as before the laws were split (the recorded numbers depend on it).
    if no_P and isinstance(base, np.ndarray):
        return base
    return compose(sens, base)


def current_iteration_law(P, Q, N: int, *, dt: float, method: str = "tustin"
                          ) -> CurrentIterationLaw:
    """Build a :class:`CurrentIterationLaw` from LTI filters (continuous ones by ``method``).

    ``P`` and ``Q`` may be python-control systems, numbers, or ``None``/0 (absent); ``Q``
    may also be a lifted operator, an ``N x N`` array or a ``LinearOperator`` (used as
    given). MIMO: ``P`` and ``Q`` ``m x p`` python-control systems, ``P`` also an
    ``m x p`` gain matrix (a 2-D array-like: the matrix feedback gain), ``Q`` also a block
    operator (a static ``Q`` gain matrix: ``p_type(K, N)``; a 2-D array ``Q`` is a lifted
    ``N x N`` operator, as always).

    Parameters
    ----------
    P : control system, float, array_like or None
        Current-trial (real-time) filter on the sampled error; ``None`` or 0: none.
    Q : control system, float, lifted operator, ndarray, LinearOperator or None
        Previous-trial learning filter; ``None`` or 0: zero.
    N : int
        Trial length (samples).
    dt : float
        Sample time (s).
    method : str
        Discretization of continuous filters (Tustin by default).

    Returns
    -------
    CurrentIterationLaw
        The law, ``P`` discrete at ``dt`` and ``Q`` lifted (shift 0).

    Raises
    ------
    ParameterError
        If ``N < 1`` or ``dt`` is not positive.
    SystemTypeError
        If ``P`` or ``Q`` has an unsupported type.
    DimensionError
        If a given operator ``Q`` does not have ``N`` samples, or a MIMO ``Q = 0`` comes
        without ``P``.

    Examples
    --------
    The paper's PI gains:

    >>> import control as ct
    >>> from liftedilc import current_iteration_law
    >>> law = current_iteration_law(ct.tf([1.5, 2.5], [1, 0]), ct.tf([0.5, 1], [1, 0]),
    ...                             100, dt=1e-5)
    >>> round(float(law.P.D[0, 0]), 7), round(float(law.Q.column[0]), 7)
    (1.5000125, 0.5000050)
    """
    N = as_int(N, "N", minimum=1)
    dt = as_positive(dt, "dt")
    if _is_gain_matrix(P) or _is_mimo(P) or _is_mimo(Q):
        return _mimo_law(P, Q, N, dt, method)
    Pd = None if (P is None or (isinstance(P, numbers.Real) and P == 0)) else \
        discrete_filter(P, dt, method)
    if Q is None or (isinstance(Q, numbers.Real) and Q == 0):
        Qop = CausalToeplitz(np.zeros(N))
    elif isinstance(Q, (ct.StateSpace, ct.TransferFunction, numbers.Real)):
        Qop = lti_filter(discrete_filter(Q, dt, method), N)
    else:  # a lifted operator, array or LinearOperator, used as given
        Qop = Q
        check_samples(Q, N, "Q")
    return CurrentIterationLaw(P=Pd, Q=Qop)


def _is_absent(x) -> bool:
    return x is None or (isinstance(x, numbers.Real) and x == 0)


def _is_gain_matrix(x) -> bool:
    return isinstance(x, (list, tuple, np.ndarray)) and np.ndim(x) == 2


def _is_mimo(x) -> bool:
    """A system with several channels, or a block operator."""
    if isinstance(x, (ct.StateSpace, ct.TransferFunction)):
        return (x.ninputs, x.noutputs) != (1, 1)
    return x is not None and not isinstance(x, numbers.Real) \
        and not isinstance(x, np.ndarray) and hasattr(x, "blocks") and x.blocks != (1, 1)


def _mimo_system(x, dt: float, method: str) -> ct.StateSpace:
    if _is_gain_matrix(x):
        K = np.array(as_matrix(x, "gain"))
        m, p = K.shape
        return ct.ss(np.zeros((0, 0)), np.zeros((0, p)), np.zeros((m, 0)), K, dt)
    return discretize(x, dt=dt, method=method)


def _mimo_law(P, Q, N: int, dt: float, method: str) -> CurrentIterationLaw:
    Pd = None if _is_absent(P) else _mimo_system(P, dt, method)
    if _is_absent(Q):
        if Pd is None:
            raise DimensionError("Q = 0 without P gives no channel counts: give Q as a "
                                 "block operator or an m x p matrix")
        Qop = CausalBlockToeplitz(np.zeros((N, Pd.noutputs, Pd.ninputs)))
    elif isinstance(Q, (ct.StateSpace, ct.TransferFunction)):
        Qop = lifted_filter(_mimo_system(Q, dt, method), N)
    else:  # a block operator, used as given
        Qop = Q
        check_samples(Q, N, "Q")
    return CurrentIterationLaw(P=Pd, Q=Qop)


__all__ = ["CurrentIterationLaw", "current_iteration_law"]
