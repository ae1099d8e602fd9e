r"""Trial-stationary noise: what white measurement noise does to a learning law in the long run.

A law with input-space map ``T_u`` (``u_{k+1} = T_u u_k + (terms of the reference) - B n_k``)
driven by white measurement noise ``n_k`` of standard deviation ``sigma`` (independent
from trial to trial and sample to sample) has, once the transient has died out, a
trial-stationary input covariance ``X`` solving the discrete Lyapunov equation

.. math::  X = T_u X T_u^T + \sigma^2 B B^T ,

which is exact for the finite window (no approximation beyond rounding) and exists when
``rho(T_u) < 1``. For the Q-filtered law ``B = Q L S`` with ``S`` the map from the noise to
the *measured* error (``I`` without feedback; the loop's sensitivity with an inner loop).
Any signal ``s_k = M_u u_k + M_n n_k`` (the tracking error ``-G_e u_k``, the applied
actuator signal through the feedback loop, which also reacts to the noise of the current
trial) then has covariance ``M_u X M_u^T + sigma^2 M_n M_n^T``, because ``u_k`` depends only
on the noise of earlier trials.

The sum ``X = sum_k T_u^k (sigma^2 B B^T) T_u^kT`` is formed by doubling (``2^j`` terms
after ``j`` steps of three dense products) with a rigorous bound on the truncated tail,
which also proves ``rho(T_u) < 1``; scipy's solver is the fallback near the unit circle.

Cross-check for long trials: per frequency the stationary input spectrum is
``sigma^2 |Q L S|^2 / (1 - |T_u|^2)``; its mean over ``[0, pi]`` approaches ``trace(X)/N``
as the window grows (:func:`frequency_noise_rms`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from liftedilc._validate import as_positive
from liftedilc.errors import DimensionError, NumericalError
from liftedilc.operators.base import as_operator

#: Relative residual of the Lyapunov solution accepted as exact.
LYAPUNOV_RTOL = 1e-8

#: Relative truncation error at which the doubling sum ``X = sum_k T^k C T^kT`` stops
#: (bounded by ``a^2 / (1 - a^2)``, ``a = ||T^(2^j)||_F``: a rigorous tail bound).
DOUBLING_RTOL = 1e-14

#: Doublings tried before falling back to scipy's solver (``2^24`` trials summed: a map
#: whose powers have not decayed by then is within ~1e-6 of the unit circle).
MAX_DOUBLINGS = 24

#: Default limit of the trial-stationary rms of the applied actuator signal used as a
#: design constraint when a scenario gives none (V for the bearing's amplifier).
DEFAULT_NOISE_RMS_LIMIT = 10.0


def _dense(op, name: str) -> np.ndarray:
    if op is None:
        raise DimensionError(f"{name} is required")
    if isinstance(op, np.ndarray):
        return np.asarray(op, dtype=float)
    if hasattr(op, "matmat") and not hasattr(op, "to_dense"):
        return np.asarray(op.matmat(np.eye(op.shape[1])), dtype=float)
    return as_operator(op).to_dense()


@dataclass(frozen=True)
class NoiseResult:
    """Trial-stationary covariances under white measurement noise.

    ``covariance``: ``X``, of the feedforward input; ``rms``: per named signal, the rms over
    the window (``sqrt(trace(cov) / rows)``); ``peak_std``: the largest per-sample standard
    deviation of each signal.

    Returned by :func:`stationary_noise`; unpacks as ``rms, covariance``.

    Parameters
    ----------
    sigma : float
        Standard deviation of the measurement noise (unit of the measured output).
    covariance : ndarray, shape (n, n)
        ``X``, the trial-stationary covariance of the feedforward input.
    rms : dict
        ``name -> rms`` over the window, ``sqrt(trace(cov) / rows)`` (unit of the signal).
    peak_std : dict
        ``name -> largest per-sample standard deviation``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.noise import stationary_noise
    >>> rms, X = stationary_noise(np.diag([0.6, 0.0]), np.eye(2), 0.1)
    >>> np.round(np.diag(X), 12), round(rms["input"], 6)
    (array([0.015625, 0.01    ]), 0.113192)
    """

    sigma: float
    covariance: np.ndarray
    rms: dict = field(default_factory=dict)
    peak_std: dict = field(default_factory=dict)

    def __iter__(self):
        return iter((self.rms, self.covariance))

    def to_dict(self) -> dict:
        return {"sigma": self.sigma, "rms": dict(self.rms), "peak_std": dict(self.peak_std)}


def stationary_noise(Tu, B, sigma: float, *, outputs: dict | None = None) -> NoiseResult:
    """Solve ``X = T_u X T_u^T + sigma^2 B B^T`` and report signals ``M_u u + M_n n``.

    Parameters
    ----------
    Tu : operator
        Input-space trial map (``n x n``), with spectral radius below 1.
    B : operator
        Noise injection into the next input (``n x N``): ``u_{k+1} = T_u u_k - B n_k + ...``.
    sigma : float
        Standard deviation of the white measurement noise.
    outputs : dict, optional
        ``name -> (M_u, M_n)`` (``M_n`` may be ``None``): signals to report. The input itself
        is always reported as ``"input"``.

    Returns
    -------
    NoiseResult
        The covariance ``X`` and the rms and peak standard deviation of every signal.

    Raises
    ------
    ParameterError
        If ``sigma`` is negative.
    DimensionError
        If ``Tu`` or ``B`` is missing, ``Tu`` is not square or ``B`` has the wrong rows.
    NumericalError
        When ``T_u`` has an eigenvalue on or outside the unit circle (no stationary
        covariance: the noise accumulates without bound) or the solution's residual is
        above :data:`LYAPUNOV_RTOL`.

    Examples
    --------
    A scalar recursion ``u_{k+1} = a u_k - b n_k`` has ``var = b^2 sigma^2 / (1 - a^2)``:

    >>> import numpy as np
    >>> from liftedilc.noise import stationary_noise
    >>> r = stationary_noise(np.array([[0.6]]), np.array([[2.0]]), 0.1)
    >>> round(r.rms["input"], 12), round(float(2.0 * 0.1 / np.sqrt(1 - 0.36)), 12)
    (0.25, 0.25)
    """
    sigma = as_positive(sigma, "sigma", allow_zero=True)
    A = _dense(Tu, "Tu")
    Bm = _dense(B, "B")
    n = A.shape[0]
    if A.shape != (n, n) or Bm.shape[0] != n:
        raise DimensionError(f"Tu must be square and B must have {n} rows, got Tu {A.shape}, "
                             f"B {Bm.shape}")
    C = sigma**2 * (Bm @ Bm.T)
    X = _doubling(A, C) if n else C
    if X is None:
        # The powers of T_u did not decay: decide by the spectrum, then scipy's solver.
        rho = float(np.max(np.abs(np.linalg.eigvals(A))))
        if not rho < 1.0:
            raise NumericalError(f"the input-space map has spectral radius {rho:.6g} >= 1: "
                                 "measurement noise accumulates from trial to trial without "
                                 "bound (no stationary covariance)")
        X = sla.solve_discrete_lyapunov(A, C)
    X = 0.5 * (X + X.T)
    res = np.linalg.norm(A @ X @ A.T + C - X) / max(np.linalg.norm(X), 1e-300)
    if res > LYAPUNOV_RTOL:
        raise NumericalError(f"the Lyapunov solution has relative residual {res:.3g} "
                             f"(> {LYAPUNOV_RTOL:g}): T_u is too close to the unit circle")
    rms = {"input": float(np.sqrt(max(np.trace(X), 0.0) / n))}
    peak = {"input": float(np.sqrt(max(np.max(np.diag(X)), 0.0)))}
    for name, (Mu, Mn) in (outputs or {}).items():
        Mu = _dense(Mu, f"outputs[{name!r}] M_u")
        # only the diagonal of M_u X M_u^T (+ sigma^2 M_n M_n^T) is reported: row sums
        diag = np.sum((Mu @ X) * Mu, axis=1)
        if Mn is not None:
            Mn = _dense(Mn, f"outputs[{name!r}] M_n")
            diag = diag + sigma**2 * np.sum(Mn * Mn, axis=1)
        rms[name] = float(np.sqrt(max(np.sum(diag), 0.0) / diag.size))
        peak[name] = float(np.sqrt(max(np.max(diag), 0.0)))
    return NoiseResult(float(sigma), X, rms, peak)


def _doubling(A: np.ndarray, C: np.ndarray) -> np.ndarray | None:
    """``X = sum_k A^k C A^kT`` by doubling (Smith), or ``None`` when ``A^(2^j)`` stays large.

    ``X_(j+1) = X_j + A^(2^j) X_j A^(2^j)T`` sums the first ``2^(j+1)`` terms, and ``X =
    X_j + P X P^T`` with ``P = A^(2^j)``, so ``||X - X_j||_2 <= a^2 ||X||_2`` and ``||X||_2 <=
    ||X_j||_2 / (1 - a^2)`` with ``a = ||P||_F >= ||P||_2``: the sum stops when ``a^2 /
    (1 - a^2) <= DOUBLING_RTOL``. ``a < 1`` also proves ``rho(A) <= a^(2^-j) < 1``, so no
    eigenvalue computation is needed. ``3 j`` dense products instead of a dense Schur
    solve (scipy's ``solve_discrete_lyapunov`` maps to a continuous equation above size 10).
    """
    X, P = C.copy(), A.copy()
    with np.errstate(over="ignore", invalid="ignore"):   # a divergent map overflows: None
        for _ in range(MAX_DOUBLINGS):
            X = X + (P @ X) @ P.T
            P = P @ P
            a2 = float(np.sum(P * P))
            if not np.isfinite(a2):
                return None
            if a2 < 1.0 and a2 / (1.0 - a2) <= DOUBLING_RTOL:
                return X
    return None


def frequency_noise_rms(B_response, T_response, sigma: float) -> float:
    """``sqrt(mean_w sigma^2 |B|^2 / (1 - |T|^2))`` on a uniform grid of ``[0, pi]``.

    The long-trial limit of the stationary input rms (the module docs); ``inf`` when
    ``|T| >= 1`` somewhere on the grid.

    Parameters
    ----------
    B_response : array_like
        Frequency response of the noise injection ``Q L S`` on the grid (complex or
        magnitudes).
    T_response : array_like
        Frequency response of the input-space map ``T_u`` on the same grid.
    sigma : float
        Standard deviation of the measurement noise.

    Returns
    -------
    float
        The rms, or ``inf`` when ``|T| >= 1`` at a grid point.

    Examples
    --------
    Constant responses reproduce the scalar formula ``b sigma / sqrt(1 - t^2)``:

    >>> import numpy as np
    >>> from liftedilc.noise import frequency_noise_rms
    >>> round(frequency_noise_rms(np.full(64, 2.0), np.full(64, 0.6), 0.1), 12)
    0.25
    >>> frequency_noise_rms([1.0, 1.0], [0.5, 1.0], 0.1)
    inf
    """
    b = np.abs(np.asarray(B_response))
    t = np.abs(np.asarray(T_response))
    if np.any(t >= 1.0):
        return float("inf")
    return float(sigma * np.sqrt(np.mean(b**2 / (1.0 - t**2))))


__all__ = ["LYAPUNOV_RTOL", "DOUBLING_RTOL", "MAX_DOUBLINGS", "DEFAULT_NOISE_RMS_LIMIT",
           "NoiseResult", "stationary_noise", "frequency_noise_rms"]
