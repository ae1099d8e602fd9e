"""Norm-optimal ILC (Amann, Owens & Rogers 1996; Gunnarsson & Norrlof 2001).

:class:`NormOptimalILC` minimizes
``J = we |e_{k+1}|^2 + wdu |u_{k+1} - u_k|^2 + wu |u_{k+1}|^2`` with
``e_{k+1} = e_k - G (u_{k+1} - u_k)``. Closed form
``du = (we G^T G + (wdu + wu) I)^-1 (we G^T e_k - wu u_k)`` (dense, small N), or an O(N)
**Riccati sweep** (:func:`riccati_sweep`): the same problem as a time-varying LQ tracking
problem on the state-space model of ``G`` (backward Riccati recursion, forward rollout);
they agree to rounding. The closed form never inverts ``G`` (``cond(G)`` grows like
``3.7^N`` for the AMB because of the sampling zero near -3.73):
``we G^T G + (wdu + wu) I`` is positive definite with condition number at most
``1 + we |G|^2 / (wdu + wu)``. On an *open-loop unstable* plant the lifted ``G`` grows like
``exp(201.6 t)`` (AMB) over the trial: at N = 6000 (60 ms) both the closed form and the
sweep lose digits (optimality residual ~1e-2 measured); on a strongly unstable plant the
factorization fails outright (:class:`~liftedilc.errors.NumericalError`). Apply
norm-optimal ILC to the stabilized loop (``G_c``), where the sweep satisfies the
optimality condition to ~4e-11 at N = 6000 in 0.3 s.

Two call forms of the update:

* ``law.update(G, u, e, method=...)``: the plant given with every call (the original form);
* ``law.for_plant(G).update(u, e)`` (or ``NormOptimalILC(..., plant=G)``): the law bound
  to its plant, which is what the :class:`~liftedilc.laws.base.LearningLaw` protocol and
  the simulators call.

Trial maps (``u_{k+1} = L_u u_k + L_e e_k`` with the model ``G_m`` the law was bound to,
applied to the plant ``G``): ``T_u = L_u - L_e G``; for ``wu = 0`` (``L_u = I``, an
incremental law) ``T_e = I - G L_e``; for ``wu > 0`` the error map of deviations from the
fixed point is ``G T_u G^-1``, which equals ``wdu (we G G^T + (wdu + wu) I)^-1`` when
``G = G_m`` (no inverse of ``G`` needed).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg as sla

from liftedilc._validate import as_positive, as_signal, check_choice
from liftedilc.errors import DimensionError, NumericalError, ParameterError, SystemTypeError
from liftedilc.operators.base import as_operator

from ._maps import check_square, dense, operator_record, shape_of
from .base import LawMaps

#: Largest N for which :meth:`NormOptimalILC.update` uses the dense closed form with
#: ``method="auto"``; above it, the Riccati sweep.
NORM_OPTIMAL_DENSE_MAX_N = 1500

#: Relative change of the Riccati matrix below which the backward sweep freezes its gains.
RICCATI_CONVERGED_RTOL = 1e-15

NORM_OPTIMAL_METHODS = ("auto", "dense", "riccati")


@dataclass(frozen=True)
class NormOptimalILC:
    """Norm-optimal ILC weights: ``J = we|e|^2 + wdu|du|^2 + wu|u|^2`` (scalars).

    Attributes
    ----------
    we, wdu, wu : float
        Weights of the next error, the input change and the input.
    plant : operator or None
        The lifted plant the law is bound to (see :meth:`for_plant`); ``None``: give the
        plant with every :meth:`update` call.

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
    >>> bool(np.array_equal(law.for_plant(G).update(u, e, method="dense"), a))
    True
    """

    we: float = 1.0
    wdu: float = 0.0
    wu: float = 0.0
    plant: object = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        _weight(self.we, "we", allow_zero=False)
        _weight(self.wdu, "wdu")
        _weight(self.wu, "wu")
        if self.wdu + self.wu == 0:
            raise ParameterError("wdu + wu must be > 0: without input weights the optimum is "
                                 "plant inversion, which explodes (sampling zeros)")
        if self.plant is not None:
            n = shape_of(self.plant)[0]
            check_square(self.plant, n, "plant")

    # -- the LearningLaw protocol --------------------------------------------------------
    def for_plant(self, G) -> NormOptimalILC:
        """A copy bound to the lifted plant ``G`` (then ``update(u, e)`` needs no plant)."""
        return replace(self, plant=G)

    @property
    def N(self) -> int:
        if self.plant is None:
            raise SystemTypeError("this NormOptimalILC has no plant: bind it with "
                                  "for_plant(G) (or plant=G) to use it as a LearningLaw")
        return shape_of(self.plant)[0]

    @property
    def name(self) -> str:
        return f"norm-optimal (we={self.we:g}, wdu={self.wdu:g}, wu={self.wu:g})"

    realtime = None

    def record(self) -> dict:
        return {"family": "norm_optimal", "name": self.name, "we": float(self.we),
                "wdu": float(self.wdu), "wu": float(self.wu),
                "plant": None if self.plant is None else operator_record(self.plant)}

    def trial_maps(self, G) -> LawMaps:
        """Error and input maps of the law (its model: the bound plant, else ``G``) on ``G``.

        Raises
        ------
        NumericalError
            When the dense closed form cannot be factorized (see :meth:`operators`), or the
            error map ``G T_u G^-1`` of a ``wu > 0`` law on another plant overflows.
        """
        model = G if self.plant is None else self.plant
        N = shape_of(model)[0]
        check_square(G, N, "the lifted plant G", " (the law's plant)")
        Gd = _dense(G)
        L_u, L_e = self.operators(model)
        Tu = L_u - L_e @ Gd
        if self.wu == 0:
            return LawMaps(error=np.eye(N) - Gd @ L_e, input=Tu, exact=True, incremental=True)
        if model is G or np.array_equal(_dense(model), Gd):
            Te = self.wdu * _spd_solve(self.we * Gd @ Gd.T + (self.wdu + self.wu) * np.eye(N),
                                       np.eye(N), "we G G^T + (wdu + wu) I")
        else:
            Te = _similar(Gd, Tu)
        return LawMaps(error=Te, input=Tu, exact=True, incremental=False)

    # -- closed form ---------------------------------------------------------------------
    def _M(self, Gd: np.ndarray) -> np.ndarray:
        N = Gd.shape[0]
        return self.we * Gd.T @ Gd + (self.wdu + self.wu) * np.eye(N)

    def _factor(self, Gd: np.ndarray):
        return _cho_factor(self._M(Gd), "we G^T G + (wdu + wu) I")

    def operators(self, G=None):
        """Dense ``(L_u, L_e)`` with ``u_{k+1} = L_u u_k + L_e e_k`` (closed form).

        Raises
        ------
        NumericalError
            When ``we G^T G + (wdu + wu) I`` overflows or is not numerically positive
            definite (a strongly unstable plant over a long trial).
        """
        Gd = _dense(self._plant(G))
        cf = self._factor(Gd)
        L_e = sla.cho_solve(cf, self.we * Gd.T)
        L_u = np.eye(Gd.shape[0]) - self.wu * sla.cho_solve(cf, np.eye(Gd.shape[0]))
        return L_u, L_e

    def learning_matrix(self, G=None) -> np.ndarray:
        """``L_e = (we G^T G + (wdu + wu) I)^-1 we G^T`` (dense)."""
        return self.operators(G)[1]

    def update(self, *args, method: str = "auto") -> np.ndarray:
        """Next input ``u_{k+1}`` from ``u_k`` and ``e_k`` (dense or Riccati).

        Call as ``update(u, e)`` on a law bound to its plant, or ``update(G, u, e)``
        (see the module docs). ``method``: ``"dense"`` (closed form), ``"riccati"``
        (:func:`riccati_sweep`) or ``"auto"`` (dense up to
        :data:`NORM_OPTIMAL_DENSE_MAX_N` samples).
        """
        if len(args) == 3:
            G, u, e = args
        elif len(args) == 2:
            G, (u, e) = self._plant(None), args
        else:
            raise SystemTypeError(f"update takes (u, e) or (G, u, e), got {len(args)} "
                                  "positional arguments")
        check_choice(method, "method", NORM_OPTIMAL_METHODS)
        N = shape_of(G)[0]
        u = as_signal(u, "u", N)
        e = as_signal(e, "e", N)
        if method == "auto":
            method = "dense" if N <= NORM_OPTIMAL_DENSE_MAX_N else "riccati"
        if method == "dense":
            Gd = _dense(G)
            rhs = self.we * Gd.T @ e - self.wu * u
            return u + sla.cho_solve(self._factor(Gd), rhs)
        return u + riccati_sweep(G, e, u, we=self.we, wdu=self.wdu, wu=self.wu)

    def trial_operator_u(self, G=None) -> np.ndarray:
        """Input-space trial map ``u_{k+1} - u* = M^-1 wdu (u_k - u*)``, dense."""
        Gd = _dense(self._plant(G))
        return self.wdu * _spd_solve(self._M(Gd), np.eye(Gd.shape[0]),
                                     "we G^T G + (wdu + wu) I")

    def _plant(self, G):
        if G is not None:
            return G
        if self.plant is None:
            raise SystemTypeError("no plant: pass G, or bind the law with for_plant(G)")
        return self.plant


def _weight(value, name: str, *, allow_zero: bool = True) -> float:
    """A weight is a number: out of range is a :class:`ParameterError`."""
    try:
        return as_positive(value, name, allow_zero=allow_zero)
    except DimensionError as exc:
        raise ParameterError(str(exc)) from None


def _dense(G) -> np.ndarray:
    Gd = dense(G)
    if not np.all(np.isfinite(Gd)):
        raise NumericalError("the lifted plant G has non-finite entries (it overflows over "
                             "the trial: an unstable plant); stabilize it first")
    return Gd


def _cho_factor(M: np.ndarray, what: str):
    if not np.all(np.isfinite(M)):
        raise NumericalError(f"{what} overflows (max |G| = {_growth(M)}): the lifted plant "
                             "grows too fast over the trial (an unstable plant); apply "
                             "norm-optimal ILC to the stabilized loop")
    try:
        return sla.cho_factor(M)
    except np.linalg.LinAlgError as exc:
        raise NumericalError(
            f"{what} is not numerically positive definite ({exc}; its largest entry is "
            f"{float(np.max(np.abs(M))):.3e} against the input weight): the lifted plant grows "
            "too fast over the trial (an unstable plant). Apply norm-optimal ILC to the "
            "stabilized loop, or use method='riccati' on a realized plant") from exc


def _growth(M: np.ndarray) -> str:
    fin = np.abs(M[np.isfinite(M)])
    return f"{float(fin.max()):.3e} before overflow" if fin.size else "inf"


def _spd_solve(M: np.ndarray, B: np.ndarray, what: str) -> np.ndarray:
    try:
        return np.linalg.solve(M, B)
    except np.linalg.LinAlgError as exc:
        raise NumericalError(f"{what} is singular to working precision ({exc})") from exc


def _similar(Gd: np.ndarray, Tu: np.ndarray) -> np.ndarray:
    """``G Tu G^-1`` by a triangular solve (``G`` is causal: lower triangular)."""
    try:
        if not np.any(np.triu(Gd, 1)):
            # X = G Tu G^-1  <=>  G^T X^T = (G Tu)^T.
            Xt = sla.solve_triangular(Gd.T, (Gd @ Tu).T, lower=False)
        else:
            Xt = np.linalg.solve(Gd.T, (Gd @ Tu).T)
    except (np.linalg.LinAlgError, sla.LinAlgError) as exc:
        raise NumericalError(f"G is singular: no error-space map G T_u G^-1 ({exc})") from exc
    if not np.all(np.isfinite(Xt)):
        raise NumericalError("the error-space map G T_u G^-1 overflows (cond(G) too large); "
                             "use the input-space map")
    return Xt.T


def riccati_sweep(G, e, u, *, we: float = 1.0, wdu: float = 0.0,
                  wu: float = 0.0) -> np.ndarray:
    """Norm-optimal input change ``du`` by an O(N n^2) Riccati sweep.

    With the realization ``(A, B, C, D)`` of ``G`` (``y[i] = C x[i] + D du[i]``,
    ``x[i+1] = A x[i] + B du[i]``, ``x[0] = 0``), minimize
    ``sum_i we (e[i] - y[i])^2 + wdu du[i]^2 + wu (u[i] + du[i])^2``: a time-varying LQ
    tracking problem. Backward: ``V_i(x) = x'P_i x + 2 p_i'x``; forward: the optimal
    feedback ``du[i] = -(K_i x[i] + g_i) / H_i``. Once ``P_i`` has converged (relative change
    below :data:`RICCATI_CONVERGED_RTOL`) the gains are frozen. Measured: N = 1e5 on the
    closed-loop AMB (order 5) in 2.6 s on a loaded 2-core machine, optimality residual 4e-11.

    Raises
    ------
    SystemTypeError
        When ``G`` is not a causal Toeplitz operator with a state-space ``realization``.
    """
    op = None if isinstance(G, np.ndarray) else as_operator(G)
    if op is None or not (op.is_toeplitz and op.is_lower_triangular) \
            or op.realization is None or op.blocks != (1, 1):
        raise SystemTypeError("the Riccati sweep needs a single-channel causal operator with a "
                              "state-space realization (e.g. from lift())")
    N = op.N
    e = as_signal(e, "e", N)
    u = as_signal(u, "u", N)
    A, B, C, D = _balanced(op.realization)
    return _sweep(A, B, C, D, e, u, we, wdu, wu)


def _balanced(real):
    A, B, C, D = real.A, real.B.ravel(), real.C.ravel(), float(real.D)
    # Diagonal balancing keeps P well scaled (AMB: states in m, m/s, A; B ~ 1e-13).
    if real.order:
        _, Tb = sla.matrix_balance(A, permute=False)
        t = np.diag(Tb)
        A = A * (1 / t)[:, None] * t[None, :]
        B = B / t
        C = C * t
    return A, B, C, D


def _sweep(A, B, C, D, e, u, we, wdu, wu) -> np.ndarray:
    N = e.shape[0]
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


__all__ = ["NORM_OPTIMAL_DENSE_MAX_N", "RICCATI_CONVERGED_RTOL", "NORM_OPTIMAL_METHODS",
           "NormOptimalILC", "riccati_sweep"]
