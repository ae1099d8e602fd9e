"""Norm-optimal ILC with actuator limits: the constrained optimum, one QP per trial.

The limits and their validation, the state-recursion rows and the active-set polish are
those of :mod:`liftedilc.laws.constrained` (``docs/theory/constrained-ilc.md``).
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from liftedilc._validate import as_vector
from liftedilc.errors import (
    DimensionError,
    NumericalError,
    ParameterError,
    SystemTypeError,
)
from liftedilc.operators.base import as_operator

from ._output_rows import _causal_realization, state_expr
from .base import LawMaps
from .constrained import (
    _LIMIT_KEYS,
    PROJECTION_FEASIBILITY_RTOL,
    ConstrainedUpdate,
    _all_rows,
    _check_reachable,
    _families,
    _polish_qp,
    _solve_checked,
)
from .norm_optimal import NormOptimalLaw, _is_number


class ConstrainedNormOptimalLaw:
    """Norm-optimal ILC with actuator limits: one QP per trial.

    ``u_{k+1} = argmin we |e_{k+1}|^2 + wdu |u_{k+1} - u_k|^2 + wu |u_{k+1}|^2`` over the
    limits of :func:`project_input`, with the model's prediction
    ``e_{k+1} = e_k - G (u_{k+1} - u_k)``. When the unconstrained optimum (the closed form
    of :class:`~liftedilc.laws.norm_optimal.NormOptimalLaw`) satisfies the limits it is the
    constrained optimum too and is returned without solving (status ``"inactive"``).

    Parameters
    ----------
    G : operator or ndarray
        The lifted plant model (N x N).
    we, wdu, wu : float
        The weights of :class:`~liftedilc.laws.norm_optimal.NormOptimalLaw`.
    **limits
        The keywords of :func:`project_input`.

    Raises
    ------
    ParameterError
        If a keyword is not a limit, a weight is not a real number (matrix weights are
        :class:`~liftedilc.laws.norm_optimal.NormOptimalLaw`'s) or the weights are invalid
        (as for :class:`~liftedilc.laws.norm_optimal.NormOptimalLaw`).
    DimensionError
        If ``G`` is not square.

    Notes
    -----
    Unlike the projection of :class:`ConstrainedLaw` this is the constrained optimum of the
    trial's cost; it has no trial matrices either (:meth:`trial_maps` refuses). Every trial
    descends the cost for the model: ``u_k`` is feasible after the first trial, so the
    optimum is no worse than keeping it (Amann, Owens and Rogers, "Iterative learning
    control for discrete-time systems with exponential rate of convergence", IEE Proc.
    Control Theory Appl. 143(2), 1996, for the unconstrained law; Mishra, Topcu and
    Tomizuka, IEEE Trans. Control Syst. Technol. 19(6), 2011, with constraints).

    Examples
    --------
    An active limit costs one QP; an inactive one returns the closed form:

    >>> import control as ct, numpy as np
    >>> from liftedilc import lift
    >>> from liftedilc.laws import ConstrainedNormOptimalLaw
    >>> G = lift(ct.tf([1], [1, 1]), 10, dt=0.1)
    >>> law = ConstrainedNormOptimalLaw(G, we=1.0, wdu=1e-2, upper=2.0)
    >>> s = law.step(np.zeros(10), np.ones(10))
    >>> s.status, s.active, bool(s.u.max() <= 2.0)
    ('optimal', True, True)
    >>> law.step(np.zeros(10), 0.01 * np.ones(10)).status
    'inactive'
    """

    realtime = None

    def __init__(self, G, *, we: float = 1.0, wdu: float = 0.0, wu: float = 0.0, **limits):
        unknown = sorted(set(limits) - set(_LIMIT_KEYS))
        if unknown:
            raise ParameterError(f"unknown limit(s) {unknown}; valid: {list(_LIMIT_KEYS)}")
        for name, w in (("we", we), ("wdu", wdu), ("wu", wu)):
            if not _is_number(w):
                # The QP below is written for scalar weights; a matrix would reach float().
                raise ParameterError(
                    f"ConstrainedNormOptimalLaw takes scalar weights, got {name} = "
                    f"{np.asarray(w).tolist()!r}; matrix weights are NormOptimalLaw's "
                    "(unconstrained)")
        self._unconstrained = NormOptimalLaw(we=we, wdu=wdu, wu=wu).for_plant(G)
        op = as_operator(G)
        self.G = op.to_dense()
        self._real = _causal_realization(op, self.G)  # the QP's G z as a state recursion
        if self.G.shape[0] != self.G.shape[1]:
            raise DimensionError(f"G must be square, got {self.G.shape}")
        self.we, self.wdu, self.wu = float(we), float(wdu), float(wu)
        self.limits = dict(limits)

    @property
    def N(self) -> int:
        return int(self.G.shape[0])

    @property
    def name(self) -> str:
        return f"constrained {self._unconstrained.name}"

    def step(self, u, e) -> ConstrainedUpdate:
        """The constrained optimum with its record (``distance``: from the unconstrained)."""
        u = as_vector(u, "u", length=self.N)
        e = as_vector(e, "e", length=self.N)
        free = self._unconstrained.update(u, e, method="dense")
        fams, s = _families(free, *(self.limits.get(k) for k in _LIMIT_KEYS))
        _check_reachable(fams, self.N)
        before = max((f.violation(free) for f in fams), default=0.0)
        if before == 0.0:
            return ConstrainedUpdate(u=free, active=False, status="inactive", distance=0.0,
                                     max_violation_before=0.0, max_violation_after=0.0)
        x, status = self._qp(fams, u, e, s)
        # The cost as x^T H x / 2 - g^T x (dense H: the polish is one KKT solve).
        H = self.we * self.G.T @ self.G + (self.wdu + self.wu) * np.eye(self.N)
        g = self.we * self.G.T @ (e + self.G @ u) + self.wdu * u
        x = _polish_qp(fams, H, g, x)
        box = [f for f in fams if f.name == "box"]
        if box:
            x = np.clip(x, box[0].lo, box[0].hi)
        after = max(f.violation(x) for f in fams)
        if after > PROJECTION_FEASIBILITY_RTOL:
            raise NumericalError(f"the constrained norm-optimal input violates a limit by "
                                 f"{after:.3g} (relative) after solving (status {status!r})")
        return ConstrainedUpdate(u=x, active=True, status=status,
                                 distance=float(np.linalg.norm(x - free)),
                                 max_violation_before=before, max_violation_after=after)

    def _qp(self, fams, u, e, s):
        z = cp.Variable(self.N)  # the scaled input change (u_{k+1} - u_k) / s
        c = max(self.we * float(e @ e), (self.wdu + self.wu) * s * s, 1e-300)
        if self._real is None:
            cons, Gz = [], self.G @ z
        else:
            cons, Gz = state_expr(self._real, z, self.N)
        cost = self.we * cp.sum_squares(e - s * Gz)
        if self.wdu:
            cost = cost + self.wdu * s * s * cp.sum_squares(z)
        if self.wu:
            cost = cost + self.wu * cp.sum_squares(u + s * z)
        cons += _all_rows(fams, z, u, s)
        prob = cp.Problem(cp.Minimize(cost / c), cons)
        status = _solve_checked(prob, z, "the constrained norm-optimal QP", fams, u, s)
        return u + s * np.asarray(z.value, dtype=float), status

    def update(self, u, e) -> np.ndarray:
        return self.step(u, e).u

    def trial_maps(self, G) -> LawMaps:
        raise SystemTypeError(
            "a constrained norm-optimal law has no trial matrices (one QP per trial); "
            "simulate it trial by trial")

    def record(self) -> dict:
        lim = {k: (v if v is None or np.isscalar(v) else "array") for k, v in
               self.limits.items()}
        return {"family": "constrained_norm_optimal", "name": self.name, "we": self.we,
                "wdu": self.wdu, "wu": self.wu, "limits": lim}


__all__ = ["ConstrainedNormOptimalLaw"]
