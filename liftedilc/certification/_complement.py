r"""The complement bound of a structured map: the edge terms' row space against the exact
Toeplitz section on its complement (``docs/theory/structured-maps.md``, "The complement
bound").

With ``T = T_n(s) + E``, ``W`` an orthonormal basis of (a space containing) the row space
of ``E`` and ``x = W alpha + x_c``, ``W^T x_c = 0``:

.. math::

    \|T x\|^2 = \alpha^T G \alpha + 2 x_c^T C \alpha + x_c^T K x_c, \qquad
    G = (TW)^T TW,\ C = (I - WW^T) T_n(s)^T T W,\ K = T_n(s)^T T_n(s).

``lambda`` bounds ``||T||^2`` when ``lambda ||x||^2 - ||T x||^2 >= 0`` for all such ``x``.
On ``x_c`` that form equals the one with ``B = P (lambda - K) P + lambda W W^T`` (``P = I -
WW^T``), and ``B >= mu I`` on all of ``R^n`` with ``mu = lambda - c^2``, ``c >=
||T_n(s)||``. For ANY ``n x k`` matrix ``Z``, with ``y = x_c - Z alpha``, ``R = B Z - C``:

.. math::

    \lambda\|x\|^2 - \|Tx\|^2 \ \ge\ \alpha^T \bigl(S - R^T R / \mu\bigr) \alpha, \qquad
    S = \lambda I - G - C^T Z - Z^T C + Z^T B Z,

(complete the square in ``y``: ``2 y^T R alpha + y^T B y >= -||R alpha||^2 / mu``). So
``S - R^T R / mu >= 0`` (a ``k x k`` check) proves ``||T|| <= sqrt(lambda)``, whatever
``Z`` is; ``Z ~ B^{-1} C`` (preconditioned conjugate gradients, the circulant of ``lambda -
|s|^2`` as preconditioner: a few FFTs per step) makes it pass as soon as ``lambda`` exceeds
the true ``||T||^2`` restricted this way. The complement is treated exactly (``K``, not
``c^2 I`` as in the ``2k x 2k`` compression), which is what decides long windows of lightly
damped plants, where the coupling ``C`` is large but lies where ``|s|`` is small.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.fft

from .tolerances import EPS

#: Relative residual at which the conjugate gradients stop (the check does not depend on
#: it: a larger residual only makes the ``R^T R / mu`` term larger).
COMPLEMENT_CG_RTOL = 1e-7

#: Most conjugate-gradient steps per trial ``lambda``.
COMPLEMENT_CG_MAXITER = 300

#: Trial gaps ``sqrt(lambda) - c`` relative to ``c``: the first that passes is refined by
#: bisection (in log scale) against the last that failed.
COMPLEMENT_GAPS = (1e-7, 1e-5, 1e-3, 1e-2, 3e-2, 1e-1)

#: Bisection steps between a failing and a passing gap.
COMPLEMENT_BISECTIONS = 3


class _Preconditioner:
    """``R F* diag(H_j^-1) F R`` with ``H_j = max(lambda - s_j^H s_j, mu)`` on an FFT grid
    of ``L >= 2n`` points: symmetric positive definite (a compression of one)."""

    def __init__(self, s: np.ndarray, n: int, m: int):
        self.n, self.m = n, m
        self.L = scipy.fft.next_fast_len(2 * n, real=True)
        taps = s.reshape(2 * n - 1, m, m)
        wrapped = np.zeros((self.L, m, m))
        wrapped[:n] = taps[n - 1:]
        wrapped[self.L - (n - 1):] = taps[:n - 1]
        S = scipy.fft.rfft(wrapped, axis=0)
        SH_S = np.conj(np.swapaxes(S, 1, 2)) @ S
        self.ev, self.U = np.linalg.eigh(SH_S)            # s^H s = U diag(ev) U^H

    def set(self, lam: float, mu: float) -> None:
        d = 1.0 / np.maximum(lam - self.ev, mu)
        if self.m == 1:
            self.Hinv = d                                   # (F, 1): a division
        else:
            self.Hinv = (self.U * d[:, None, :]) @ np.conj(np.swapaxes(self.U, 1, 2))

    def __call__(self, X: np.ndarray) -> np.ndarray:
        n, m, k = self.n, self.m, X.shape[1]
        if m == 1:
            Yf = scipy.fft.rfft(X, self.L, axis=0) * self.Hinv
            return scipy.fft.irfft(Yf, self.L, axis=0)[:n]
        Xf = scipy.fft.rfft(X.reshape(n, m, k), self.L, axis=0)
        Yf = self.Hinv @ Xf
        return scipy.fft.irfft(Yf, self.L, axis=0)[:n].reshape(n * m, k)


def _pcg(apply_B, precond, C: np.ndarray, Z0: np.ndarray) -> np.ndarray:
    """Columnwise preconditioned CG for ``B Z = C`` from ``Z0`` (the check accepts any Z)."""
    Z = Z0.copy()
    R = C - apply_B(Z)
    nc = np.maximum(np.linalg.norm(C, axis=0), 1e-300)
    Pz = precond(R)
    D = Pz.copy()
    rz = np.sum(R * Pz, axis=0)
    for _ in range(COMPLEMENT_CG_MAXITER):
        if np.all(np.linalg.norm(R, axis=0) <= COMPLEMENT_CG_RTOL * nc):
            break
        BD = apply_B(D)
        dBd = np.sum(D * BD, axis=0)
        alpha = np.where(dBd > 0, rz / np.where(dBd > 0, dBd, 1.0), 0.0)
        Z += alpha * D
        R -= alpha * BD
        Pz = precond(R)
        rz_new = np.sum(R * Pz, axis=0)
        beta = np.where(rz > 0, rz_new / np.where(rz > 0, rz, 1.0), 0.0)
        D = Pz + beta * D
        rz = rz_new
    return Z


def complement_bound(Ts, s: np.ndarray, m: int, c_up: float, W: np.ndarray,
                     MV: np.ndarray, allowance: float, edge_error: float,
                     ceiling: float) -> tuple[float, float]:
    """The smallest trial ``sqrt(lambda) + edge_error`` whose check passes (module docs).

    Parameters
    ----------
    Ts : section operator
        ``T_n(s)`` with ``matvec`` and ``rmatvec`` on ``(n m, r)`` arrays.
    s : numpy.ndarray
        Its taps, ``k = -(n-1) .. n-1`` (``(2n - 1,)`` or ``(2n - 1, m, m)``), for the
        preconditioner.
    m : int
        Block size (1 for one channel).
    c_up : float
        A proven bound ``>= ||T_n(s)||_2`` (rounding included).
    W : numpy.ndarray
        Orthonormal basis (``n m x k``) of a space containing the row space of ``E``.
    MV : numpy.ndarray
        The computed ``T W``.
    allowance : float
        Rounding of one computed matvec per unit input.
    edge_error : float
        Bound of ``||E x_c|| / ||x_c||`` left by the rounding of ``W``.
    ceiling : float
        A bound already proven: trials stop below it.

    Returns
    -------
    bound, gap : float
        The bound (``inf`` when no trial passed) and the relative gap ``sqrt(lambda) /
        c_up - 1`` it passed at.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.sections import _ScalarSection
    >>> from liftedilc.certification._complement import complement_bound
    >>> n = 64
    >>> s = np.zeros(2 * n - 1); s[n - 1], s[n] = 0.5, 0.25      # T_n(s), sup |s| = 0.75
    >>> Ts = _ScalarSection(s, n)
    >>> W = np.zeros((n, 1)); W[0, 0] = 1.0                     # E = 0: T = T_n(s)
    >>> b, gap = complement_bound(Ts, s, 1, 0.75, W, Ts.matvec(W), 1e-14, 0.0, 2.0)
    >>> bool(np.linalg.norm(Ts.matvec(np.eye(n)), 2) <= b < 0.7501)
    True
    """
    n_tot, k = W.shape
    n = n_tot // m
    if k == 0:
        return math.inf, math.inf

    def proj(X):
        return X - W @ (W.T @ X)

    Z0 = Ts.rmatvec(MV)
    C = proj(Z0)
    G = MV.T @ MV
    pre = _Preconditioner(np.asarray(s, float), n, m)
    # Rounding of the inputs of the check (Frobenius norms; generous factors).
    gam = 4 * (n_tot + k) * EPS
    nMV = float(np.linalg.norm(MV))
    dMV = math.sqrt(k) * allowance
    dG = 2 * nMV * dMV + dMV * dMV + gam * nMV * nMV
    dC = c_up * dMV + math.sqrt(k) * allowance * nMV + 30 * k * n_tot * EPS * float(
        np.linalg.norm(Z0))
    Z = np.zeros_like(C)
    gaps = [g for g in COMPLEMENT_GAPS if c_up * (1 + g) < ceiling]

    def passes(gap):
        nonlocal Z
        lam = (c_up * (1 + gap)) ** 2
        mu = lam - c_up * c_up
        pre.set(lam, mu)

        def apply_B(X):
            PX = proj(X)
            return proj(lam * PX - Ts.rmatvec(Ts.matvec(PX))) + lam * (W @ (W.T @ X))

        Z = _pcg(apply_B, pre, C, Z)
        return _check(lam, mu, G, C, Z, apply_B(Z), dG, dC, allowance, c_up, gam, k, n_tot)

    passed, last_fail = None, None
    for gap in gaps:
        if passes(gap):
            passed = gap
            break
        last_fail = gap
    if passed is not None and last_fail is not None:
        for _ in range(COMPLEMENT_BISECTIONS):
            mid = math.sqrt(last_fail * passed)
            if passes(mid):
                passed = mid
            else:
                last_fail = mid
    if passed is None:
        return math.inf, math.inf
    bound = (c_up * (1 + passed) + edge_error) * (1 + 10 * k * n_tot * EPS) * (1 + 4 * EPS)
    return bound, passed


def _check(lam, mu, G, C, Z, BZ, dG, dC, allowance, c_up, gam, k, n_tot) -> bool:
    """``lambda_min(S - R^T R / mu)`` above the rounding of its inputs (module docs)."""
    R = BZ - C
    ZC = Z.T @ C
    S = lam * np.eye(k) - G - ZC - ZC.T + Z.T @ BZ
    M = S - (R.T @ R) / mu
    nZ, nR, nC, nBZ = (float(np.linalg.norm(X)) for X in (Z, R, C, BZ))
    # B Z: two section matvecs and the projections, within (2 c allowance + rounding) |Z|.
    dBZ = (2 * c_up * allowance + 30 * k * n_tot * EPS * (lam + c_up * c_up)) * nZ
    dR = dBZ + dC
    err = (dG + 2 * nZ * dC + nZ * dBZ + (2 * nR + dR) * dR / mu
           + gam * (2 * nC * nZ + nZ * nBZ + nR * nR / mu))
    M = 0.5 * (M + M.T)
    lo = float(np.linalg.eigvalsh(M)[0])
    err += 10 * k * EPS * float(np.abs(M).max())
    return lo > err


__all__ = ["COMPLEMENT_CG_RTOL", "COMPLEMENT_CG_MAXITER", "COMPLEMENT_GAPS",
           "COMPLEMENT_BISECTIONS", "complement_bound"]
