"""Spectral radius of a trial map, with an enclosure when one can be proven."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from . import _operator as ops
from .tolerances import DENSE_SVD_FACTOR, EPS, NEAR_SYMMETRIC_RTOL


@dataclass(frozen=True)
class SpectralRadius:
    """Spectral radius with an enclosure ``[lower, upper]`` (``None`` when unknown).

    ``exact`` is True for triangular operators (``rho = max |diagonal|``).
    """

    value: float
    lower: float | None
    upper: float | None
    method: str
    exact: bool

    def to_dict(self) -> dict:
        return asdict(self)



def spectral_radius(T, *, dense_max_n: int = 4000,
                    dense_factor: float = DENSE_SVD_FACTOR) -> SpectralRadius:
    """Spectral radius of a trial map, with an enclosure when one can be proven.

    * lower-triangular Toeplitz: ``|t0|`` exactly (triangular, constant diagonal);
    * dense triangular arrays: ``max |diag|`` exactly (no eigenvalue solver: the computed
      eigenvalues of a non-normal triangular matrix can be wrong by orders of magnitude);
    * (nearly) symmetric arrays: ``eigvalsh`` of the symmetric part, Weyl radius
      ``dense_factor N eps rho`` plus ``||A - A^T||_F / 2``;
    * other dense arrays (and Toeplitz / LinearOperator up to ``dense_max_n``):
      ``numpy.linalg.eig`` with a first-order Bauer-Fike radius ``kappa(V) ||E||``,
      ``||E|| = dense_factor N eps ||T||_F``; ``lower``/``upper`` are ``None`` when the
      eigenvector matrix is too ill-conditioned for a useful radius (radius >= 1);
    * larger operators: ``value = nan``, unknown.

    Examples
    --------
    >>> from liftedilc import CausalToeplitz
    >>> from liftedilc.certification import spectral_radius
    >>> spectral_radius(CausalToeplitz([0.5, 10.0])).value
    0.5
    """
    op = ops.square_operator(T)
    N = op.shape[0]
    column = ops.causal_column(op)
    if column is not None:
        r = abs(float(column[0]))
        return SpectralRadius(r, r, r, "diagonal of a triangular Toeplitz operator", True)
    A = ops.held_matrix(op)
    if A is None and N > dense_max_n:
        return SpectralRadius(float("nan"), None, None, "not computed (N > dense_max_n)", False)
    if A is None:
        A = op.to_dense()
    if np.array_equal(A, np.tril(A)) or np.array_equal(A, np.triu(A)):
        r = float(np.max(np.abs(np.diag(A))))
        return SpectralRadius(r, r, r, "diagonal of a triangular matrix", True)
    # Scale by a power of two (exact): ||A||_F and ||A - A^T||_F of tiny or huge entries
    # would under- or overflow (a 1e-300 rotation would look symmetric, with rho 0).
    e = ops.pow2_exponent(A)
    r, lo, hi, method = _dense_radius(np.ldexp(A, -e) if e else A, N, dense_factor,
                                      math.ldexp(1.0, e))
    return SpectralRadius(r, lo, hi, method, False)


def _dense_radius(A: np.ndarray, N: int, dense_factor: float, sc: float):
    """``(value, lower, upper, method)`` of ``sc A`` from the scaled matrix ``A``."""
    K = (A - A.T) / 2
    nK = float(np.linalg.norm(K))
    if nK <= NEAR_SYMMETRIC_RTOL * float(np.linalg.norm(A)):
        # Symmetric part S: eigvalsh is backward stable and Weyl's inequality bounds its
        # error by dense_factor N eps ||S||_2. The skew part K moves every eigenvalue of
        # A = S + K by at most ||K||_2 <= ||K||_F (Bauer-Fike, S orthogonally
        # diagonalizable); the lower end is then not proven (None) unless K = 0.
        w = np.linalg.eigvalsh((A + A.T) / 2)
        r = float(np.max(np.abs(w)))
        err = dense_factor * N * EPS * r / (1 - dense_factor * N * EPS)
        if nK == 0.0:
            return (r * sc, max(r - err, 0.0) * sc, (r + err) * sc,
                    f"symmetric eigenvalues (eigvalsh), Weyl radius {err * sc:.2e}")
        return (r * sc, None, (r + err + nK) * sc,
                f"nearly symmetric (||A - A^T||_F/2 = {nK * sc:.2e}): eigenvalues of "
                f"the symmetric part, radius {(err + nK) * sc:.2e}")
    w, V = np.linalg.eig(A)
    r = float(np.max(np.abs(w)))
    with np.errstate(all="ignore"):
        kappa = float(np.linalg.cond(V))
    err = kappa * dense_factor * N * EPS * float(np.linalg.norm(A)) * sc
    if not np.isfinite(err) or err >= 1.0:
        return (r * sc, None, None,
                f"eigenvalues (numpy.linalg.eig), Bauer-Fike radius {err:.2e} "
                "too large: estimate only")
    # kappa(V) ||E|| is a first-order (Bauer-Fike) radius: computed V are not exact
    # eigenvectors of A, so it is no proof, and verdicts do not rest on it.
    return (r * sc, None, None,
            f"eigenvalues (numpy.linalg.eig), first-order Bauer-Fike radius "
            f"kappa(V)*||E|| = {err:.2e}: an estimate, not an enclosure")


__all__ = ["SpectralRadius", "spectral_radius"]
