"""Arimoto-type laws ``u_{k+1} = u_k + L e_k`` with a lifted learning operator ``L``.

Lifted convention (``docs/theory/lifting.md``): the error ``e = r(1..N) - y(1..N)`` is one
sample ahead of the input ``u(0..N-1)``, so ``L`` acting on ``e`` already contains the
one-sample lead of the relative-degree shift.

* :func:`p_type` ``L = kp I``; :func:`d_type` ``L = kd/dt (I - Z)`` (backward difference of
  ``e`` on the lifted window, ``Z`` the one-sample delay; the sample before the window is
  taken as zero); :func:`pd_type` their sum. An optional extra ``lead`` of ``l`` samples
  multiplies ``L`` by the advance ``Z^-l``: a non-causal two-sided
  :class:`~liftedilc.operators.toeplitz.Toeplitz`, truncated at the end of the trial.
  These return the operator ``L``.
* :class:`ArimotoLaw` is the law for any lifted ``L``: with ``e_k = e* - G u_k``,
  ``T_e = I - G L`` and ``T_u = I - L G`` (Arimoto, Kawamura & Miyazaki 1984; Bristow,
  Tharayil & Alleyne 2006, IEEE Control Systems Magazine 26(3), Sec. "Lifted-system
  framework").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from liftedilc._validate import as_int, as_positive, as_signal
from liftedilc.operators.statespace import realization
from liftedilc.operators.toeplitz import CausalToeplitz, Toeplitz

from ._maps import apply, check_square, identity_minus_product, operator_record, shape_of
from .base import LawMaps
from .filters import real_number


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
    kp = real_number(kp, "kp")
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
    kp, kd = real_number(kp, "kp"), real_number(kd, "kd")
    dt = as_positive(dt, "dt")
    col = np.zeros(N)
    col[0] = kp + kd / dt
    if N > 1:
        col[1] = -kd / dt
    real = realization([[0.0]], [1.0], [-kd / dt], kp + kd / dt)
    return _with_lead(CausalToeplitz(col, realization=real), lead)


@dataclass(frozen=True)
class ArimotoLaw:
    """The law ``u_{k+1} = u_k + L e_k`` for any square lifted operator ``L``.

    Attributes
    ----------
    L : operator
        :class:`~liftedilc.operators.CausalToeplitz`, :class:`~liftedilc.operators.Toeplitz`,
        a dense ``ndarray`` or a ``LinearOperator``, ``N x N`` (error window to input window).
    label : str
        Name in tables and reports (default ``"Arimoto u + L e"``).

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc import lift, p_type
    >>> from liftedilc.laws import ArimotoLaw
    >>> G = lift(ct.tf([1], [1, 1]), 4, dt=0.1)
    >>> law = ArimotoLaw(p_type(2.0, 4))
    >>> law.update(np.zeros(4), np.ones(4)).tolist()
    [2.0, 2.0, 2.0, 2.0]
    >>> round(float(law.trial_maps(G).error.t0), 6)      # 1 - 2 h_1
    0.809675
    """

    L: object
    label: str = ""

    def __post_init__(self):
        check_square(self.L, shape_of(self.L)[0], "L")

    @property
    def N(self) -> int:
        return shape_of(self.L)[0]

    @property
    def name(self) -> str:
        return self.label or "Arimoto u + L e"

    realtime = None

    def trial_maps(self, G) -> LawMaps:
        """``T_e = I - G L`` and ``T_u = I - L G`` on the ``N x N`` lifted plant ``G``."""
        check_square(G, self.N, "the lifted plant G", " (the law's error window)")
        return LawMaps(error=identity_minus_product(G, self.L),
                       input=identity_minus_product(self.L, G), exact=True, incremental=True)

    def update(self, u, e) -> np.ndarray:
        """``u_{k+1} = u_k + L e_k``."""
        u = as_signal(u, "u", self.N)
        e = as_signal(e, "e", self.N)
        return u + apply(self.L, e)

    def record(self) -> dict:
        return {"family": "arimoto", "name": self.name, "N": self.N,
                "L": operator_record(self.L)}


__all__ = ["p_type", "d_type", "pd_type", "ArimotoLaw"]
