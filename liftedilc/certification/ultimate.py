"""Ultimate error bounds under iteration-varying forcing ``e_k = T e_{k-1} + w_k``."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from liftedilc._validate import as_int, as_positive, check_choice, check_finite
from liftedilc.errors import DimensionError

from . import _operator as ops
from .verdict import certify


def ultimate_bound(R: float, S: float, e0: float, trials: int) -> np.ndarray:
    """Error bound ``||e_k|| <= R^k ||e_0|| + S (1 - R^k) / (1 - R)``, ``k = 0..trials``.

    For ``e_k = T e_{k-1} + w_k`` with ``||T|| <= R`` and ``||w_k|| <= S`` (the paper's
    Eqs. 27 and 35, where ``S`` bounds the forcing from the iteration-varying disturbance).
    For ``R < 1`` the limit is ``S / (1 - R)``; for ``R = 1`` the bound is ``e0 + k S``.

    Parameters
    ----------
    R : float
        Norm bound of the trial map, ``||T|| <= R`` (``>= 0``; a certificate's ``upper``).
    S : float
        Bound of the forcing, ``||w_k|| <= S`` (``>= 0``, the error's unit).
    e0 : float
        ``||e_0||`` (``>= 0``, the error's unit).
    trials : int
        Last trial ``K`` (``>= 0``).

    Returns
    -------
    ndarray, shape (trials+1,)
        The bound on ``||e_k||`` for ``k = 0..trials``.

    Raises
    ------
    ParameterError
        If ``R``, ``S`` or ``e0`` is negative, or ``trials`` is negative.
    NonFiniteError
        If ``R``, ``S`` or ``e0`` is NaN or infinite.

    Examples
    --------
    >>> from liftedilc.certification import ultimate_bound
    >>> ultimate_bound(0.5, 1.0, 4.0, 3).tolist()
    [4.0, 3.0, 2.5, 2.25]
    """
    R = as_positive(R, "R", allow_zero=True)
    S = as_positive(S, "S", allow_zero=True)
    e0 = as_positive(e0, "e0", allow_zero=True)
    trials = as_int(trials, "trials", minimum=0)
    k = np.arange(trials + 1, dtype=float)
    if R == 1.0:
        return e0 + k * S
    Rk = R**k
    return Rk * e0 + S * (1.0 - Rk) / (1.0 - R)


def forcing_bound(F, disturbances, *, method: str = "exact",
                  norm_F: float | None = None) -> float:
    """Bound ``S >= max_k ||F (d_k - d_{k-1})||`` on the forcing of the error recursion.

    Parameters
    ----------
    F : operator
        Forcing map (e.g. ``(I + G P)^-1 G_d``; any operator accepted by :func:`certify`).
    disturbances : array_like, shape (K+1, N)
        Disturbance trajectories ``d_0 .. d_K`` (one trial per row).
    method : {"exact", "norm"}
        ``"exact"``: the largest norm of the actual forcing vectors (to rounding);
        ``"norm"``: ``norm_F * max_k ||d_k - d_{k-1}||`` with ``norm_F`` a norm bound of
        ``F`` (computed by :func:`certify` when not given).
    norm_F : float, optional
        A proven bound on ``||F||_2`` for ``method="norm"``.

    Returns
    -------
    float
        ``S``, in the unit of the error (``F`` times the disturbance's unit).

    Raises
    ------
    InvalidChoiceError
        If ``method`` is unknown.
    DimensionError
        If ``F`` is not square, or ``disturbances`` is not ``(K+1, N)`` with ``K >= 1``.
    NonFiniteError
        If ``disturbances`` contains NaN or infinity.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification import forcing_bound
    >>> d = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    >>> forcing_bound(2.0 * np.eye(2), d)
    4.0
    """
    op = ops.square_operator(F)
    N = op.shape[0]
    check_choice(method, "method", ("exact", "norm"))
    D = np.asarray(disturbances, dtype=float)
    if D.ndim != 2 or D.shape[1] != N or D.shape[0] < 2:
        raise DimensionError(
            f"disturbances must have shape (K+1, {N}) with K >= 1, got {D.shape}")
    check_finite(D, "disturbances")
    dD = np.diff(D, axis=0).T  # (N, K)
    if method == "norm":
        if norm_F is None:
            norm_F = certify(F).upper
        return float(norm_F) * float(np.max(np.linalg.norm(dD, axis=0)))
    W = np.column_stack([ops.matvec(op, dD[:, i]) for i in range(dD.shape[1])])
    return float(np.max(np.linalg.norm(W, axis=0)))


@dataclass(frozen=True)
class UltimateBounds:
    """Classical and composite ultimate bounds side by side (paper Eqs. 27 and 35).

    Returned by :func:`compare_ultimate_bounds`.

    Parameters
    ----------
    R : float
        The trial map's norm bound.
    e0 : float
        ``||e_0||``.
    trials : ndarray
        ``0..K``.
    bounds : dict
        ``name -> ultimate_bound(R, S, e0, K)``.
    forcing : dict
        ``name -> S``.
    limits : dict
        ``name -> S / (1 - R)`` (``inf`` when ``R >= 1``).

    Examples
    --------
    >>> from liftedilc.certification import compare_ultimate_bounds
    >>> u = compare_ultimate_bounds(0.5, {"classical": 1.0}, 1.0, 2)
    >>> u.to_dict()["bounds"]["classical"].tolist(), u.limits
    ([1.0, 1.5, 1.75], {'classical': 2.0})
    """

    R: float
    e0: float
    trials: np.ndarray
    bounds: dict[str, np.ndarray]
    forcing: dict[str, float]
    limits: dict[str, float]

    def to_dict(self) -> dict:
        return {"R": self.R, "e0": self.e0, "trials": self.trials,
                "bounds": self.bounds, "forcing": self.forcing, "limits": self.limits}


def compare_ultimate_bounds(R: float, forcing: dict[str, float], e0: float,
                            trials: int) -> UltimateBounds:
    """Ultimate bounds for several forcing levels ``S`` (e.g. classical and composite).

    Parameters
    ----------
    R : float
        Norm bound of the trial map (``>= 0``).
    forcing : dict
        ``name -> S``, the forcing bound of each scheme.
    e0 : float
        ``||e_0||``.
    trials : int
        Last trial ``K``.

    Returns
    -------
    UltimateBounds
        The bound sequences and their limits per name.

    Raises
    ------
    ParameterError, NonFiniteError
        As in :func:`ultimate_bound`.

    Examples
    --------
    >>> from liftedilc.certification import compare_ultimate_bounds
    >>> u = compare_ultimate_bounds(0.5, {"classical": 1.0, "composite": 0.01}, 1.0, 30)
    >>> round(u.limits["classical"], 6), round(u.limits["composite"], 6)
    (2.0, 0.02)
    """
    out, lim = {}, {}
    for name, S in forcing.items():
        out[name] = ultimate_bound(R, S, e0, trials)
        lim[name] = float(S) / (1.0 - R) if R < 1 else math.inf
    return UltimateBounds(float(R), float(e0), np.arange(trials + 1), out,
                          {k: float(v) for k, v in forcing.items()}, lim)


__all__ = ["UltimateBounds", "ultimate_bound", "forcing_bound", "compare_ultimate_bounds"]
