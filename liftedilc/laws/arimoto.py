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
* **Matrix gains** (MIMO, ``p`` errors and ``m`` inputs, ``docs/theory/mimo-laws.md``):
  ``kp`` and ``kd`` given as ``m x p`` matrices make ``L`` block lower-triangular Toeplitz
  (:class:`~liftedilc.operators.block.CausalBlockToeplitz`, blocks ``m x p``:
  ``L_0 = kp + kd/dt``, ``L_1 = -kd/dt``); with a ``lead`` it is the same block operator
  advanced by ``lead`` samples, lazy (there is no non-causal block Toeplitz class).
* :class:`ArimotoLaw` is the law for any lifted ``L``: with ``e_k = e* - G u_k``,
  ``T_e = I - G L`` and ``T_u = I - L G`` (Arimoto, Kawamura & Miyazaki 1984; Bristow,
  Tharayil & Alleyne 2006, IEEE Control Systems Magazine 26(3), Sec. "Lifted-system
  framework").
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from liftedilc._validate import as_int, as_matrix, as_positive, as_signal
from liftedilc.errors import DimensionError
from liftedilc.operators.block import CausalBlockToeplitz
from liftedilc.operators.blockstatespace import BlockRealization
from liftedilc.operators.statespace import realization
from liftedilc.operators.toeplitz import CausalToeplitz, Toeplitz

from ._maps import (
    advanced,
    apply,
    blocks_of,
    check_plant,
    check_square,
    identity_minus_product,
    operator_record,
    shape_of,
)
from .base import LawMaps
from .filters import real_number


def _with_lead(op, lead: int):
    if lead == 0:
        return op
    if isinstance(op, CausalBlockToeplitz):
        return advanced(op, lead)
    # Z^-lead op: taps shift to negative offsets; truncation at the trial end as the matrix.
    col = op.column
    return Toeplitz.from_taps(col, lead=lead, N=op.N)


def _is_scalar(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def _gain_matrices(kp, kd) -> tuple[np.ndarray, np.ndarray]:
    """``kp`` and ``kd`` as ``m x p`` matrices; a scalar next to a matrix is ``s I``."""
    mats = [None if _is_scalar(k) else as_matrix(k, name) for k, name in ((kp, "kp"),
                                                                        (kd, "kd"))]
    shape = next(M.shape for M in mats if M is not None)
    if mats[0] is not None and mats[1] is not None and mats[0].shape != mats[1].shape:
        raise DimensionError(f"kp and kd must have the same shape (m inputs x p errors), got "
                             f"{mats[0].shape} and {mats[1].shape}")
    out = []
    for M, k, name in zip(mats, (kp, kd), ("kp", "kd"), strict=True):
        if M is None:
            if k != 0 and shape[0] != shape[1]:
                raise DimensionError(f"{name} = {k!r} is a scalar next to a {shape[0]} x "
                                     f"{shape[1]} gain matrix: give it as a matrix")
            M = float(k) * np.eye(shape[0], shape[1])
        out.append(M)
    return out[0], out[1]


def _matrix_pd(kp, kd, N: int, dt: float, lead: int):
    # Block PD: the state is the previous error sample (p states), so the realization is
    # exact and certificates keep their N-independent bounds.
    Kp, Kd = _gain_matrices(kp, kd)
    m, p = Kp.shape
    H = np.zeros((N, m, p))
    H[0] = Kp + Kd / dt
    if N > 1 and np.any(Kd):
        H[1] = -Kd / dt
    if np.any(Kd):
        real = BlockRealization(np.zeros((p, p)), np.eye(p), -Kd / dt, Kp + Kd / dt)
    else:
        real = BlockRealization(np.zeros((0, 0)), np.zeros((0, p)), np.zeros((m, 0)), Kp)
    return _with_lead(CausalBlockToeplitz(H, realization=real), lead)


def p_type(kp, N: int, *, lead: int = 0):
    """Arimoto P-type law ``u_{k+1}(n) = u_k(n) + kp e_k(n + 1 + lead)``.

    ``kp`` a number (one channel) or an ``m x p`` gain matrix (``m`` inputs, ``p`` errors:
    a :class:`~liftedilc.operators.block.CausalBlockToeplitz` with ``m x p`` blocks, lazy
    with a ``lead``).

    Parameters
    ----------
    kp : float or array_like, shape (m, p)
        Proportional learning gain (input unit per error unit).
    N : int
        Trial length (samples).
    lead : int
        Extra advance ``l`` (samples): ``L`` becomes ``kp Z^-l``, truncated at the trial
        end.

    Returns
    -------
    CausalToeplitz, Toeplitz, CausalBlockToeplitz or LinearOperator
        The learning operator ``L`` (give it to :class:`ArimotoLaw`).

    Raises
    ------
    ParameterError
        If ``N < 1``, ``lead < 0`` or ``kp`` is not a finite number.
    DimensionError
        If ``kp`` is an array that is not two-dimensional.

    Examples
    --------
    >>> from liftedilc import p_type
    >>> p_type(0.5, 3).to_dense()
    array([[0.5, 0. , 0. ],
           [0. , 0.5, 0. ],
           [0. , 0. , 0.5]])
    >>> p_type([[1.0, 0.2], [0.0, 0.5]], 2).to_dense()      # a 2 x 2 gain matrix, N = 2
    array([[1. , 0.2, 0. , 0. ],
           [0. , 0.5, 0. , 0. ],
           [0. , 0. , 1. , 0.2],
           [0. , 0. , 0. , 0.5]])
    """
    N = as_int(N, "N", minimum=1)
    lead = as_int(lead, "lead", minimum=0)
    if not _is_scalar(kp):
        return _matrix_pd(kp, 0.0, N, 1.0, lead)
    kp = real_number(kp, "kp")
    return _with_lead(CausalToeplitz.identity(N) * kp, lead)


def d_type(kd, N: int, *, dt: float, lead: int = 0):
    """Arimoto D-type law: ``kd (e(n+1+lead) - e(n+lead)) / dt`` (``kd`` number or matrix).

    The same as ``pd_type(0.0, kd, N, dt=dt, lead=lead)``.

    Parameters
    ----------
    kd : float or array_like, shape (m, p)
        Derivative learning gain (input unit per error unit times s).
    N : int
        Trial length (samples).
    dt : float
        Sample time (s) of the backward difference.
    lead : int
        Extra advance (samples).

    Returns
    -------
    CausalToeplitz, Toeplitz, CausalBlockToeplitz or LinearOperator
        The learning operator ``L = kd/dt (I - Z)``.

    Raises
    ------
    ParameterError
        If ``N < 1``, ``lead < 0``, ``dt`` is not positive or ``kd`` is not finite.
    DimensionError
        If a gain matrix has the wrong shape.

    Examples
    --------
    >>> from liftedilc.laws import d_type
    >>> d_type(0.1, 3, dt=0.1).to_dense()
    array([[ 1.,  0.,  0.],
           [-1.,  1.,  0.],
           [ 0., -1.,  1.]])
    """
    return pd_type(0.0, kd, N, dt=dt, lead=lead)


def pd_type(kp, kd, N: int, *, dt: float, lead: int = 0):
    """PD-type law ``kp e(n+1+lead) + kd (e(n+1+lead) - e(n+lead)) / dt``.

    ``kp``, ``kd`` numbers, or ``m x p`` gain matrices (either may be a scalar ``s``,
    meaning ``s I``): then ``L`` is block Toeplitz with ``L_0 = kp + kd/dt``,
    ``L_1 = -kd/dt``.

    Parameters
    ----------
    kp : float or array_like, shape (m, p)
        Proportional learning gain.
    kd : float or array_like, shape (m, p)
        Derivative learning gain (times s).
    N : int
        Trial length (samples).
    dt : float
        Sample time (s).
    lead : int
        Extra advance (samples).

    Returns
    -------
    CausalToeplitz, Toeplitz, CausalBlockToeplitz or LinearOperator
        The learning operator ``L`` (a one-state realization is attached).

    Raises
    ------
    ParameterError
        If ``N < 1``, ``lead < 0``, ``dt`` is not positive or a gain is not finite.
    DimensionError
        If ``kp`` and ``kd`` are matrices of different shapes, or a scalar sits next to a
        non-square matrix.

    Examples
    --------
    >>> from liftedilc.laws import pd_type
    >>> pd_type(1.0, 0.1, 3, dt=0.1).to_dense()
    array([[ 2.,  0.,  0.],
           [-1.,  2.,  0.],
           [ 0., -1.,  2.]])
    """
    N = as_int(N, "N", minimum=1)
    lead = as_int(lead, "lead", minimum=0)
    if not (_is_scalar(kp) and _is_scalar(kd)):
        return _matrix_pd(kp, kd, N, as_positive(dt, "dt"), lead)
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

    Parameters
    ----------
    L : operator
        :class:`~liftedilc.operators.CausalToeplitz`, :class:`~liftedilc.operators.Toeplitz`,
        a dense ``ndarray`` or a ``LinearOperator``, ``N x N`` (error window to input window);
        or a block operator with ``m x p`` blocks (``m`` inputs, ``p`` errors, e.g.
        :func:`p_type` of a gain matrix), ``N m x N p``, for a ``p x m`` plant.
    label : str
        Name in tables and reports (default ``"Arimoto u + L e"``).

    Raises
    ------
    DimensionError
        If a single-channel ``L`` is not square.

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
        if blocks_of(self.L) == (1, 1):
            check_square(self.L, shape_of(self.L)[0], "L")

    @property
    def N(self) -> int:
        return shape_of(self.L)[0] // blocks_of(self.L)[0]

    @property
    def name(self) -> str:
        return self.label or "Arimoto u + L e"

    realtime = None

    def trial_maps(self, G) -> LawMaps:
        """``T_e = I - G L`` and ``T_u = I - L G`` on the ``N x N`` lifted plant ``G``.

        For a block ``L`` (``N m x N p``) ``G`` is the ``N p x N m`` lifted ``p x m`` plant;
        both maps are block causal Toeplitz when ``G`` and ``L`` are.
        """
        check_plant(G, self.L, self.N)
        return LawMaps(error=identity_minus_product(G, self.L),
                       input=identity_minus_product(self.L, G), exact=True, incremental=True)

    def update(self, u, e) -> np.ndarray:
        """``u_{k+1} = u_k + L e_k``."""
        u = as_signal(u, "u", shape_of(self.L)[0])
        e = as_signal(e, "e", shape_of(self.L)[1])
        return u + apply(self.L, e)

    def record(self) -> dict:
        return {"family": "arimoto", "name": self.name, "N": self.N,
                "L": operator_record(self.L)}


__all__ = ["p_type", "d_type", "pd_type", "ArimotoLaw"]
