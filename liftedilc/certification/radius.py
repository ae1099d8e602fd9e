"""Spectral radius of a trial map, with an enclosure when one can be proven."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _operator as ops
from .blocks import leading_block_radius
from .tolerances import DENSE_SVD_FACTOR, EPS, NEAR_SYMMETRIC_RTOL, RADIUS_EIG_MAX_N


@dataclass(frozen=True)
class SpectralRadius:
    """Spectral radius with an enclosure ``[lower, upper]`` (``None`` when unknown).

    ``exact`` is True for triangular operators (``rho = max |diagonal|``).

    Returned by :func:`spectral_radius`.

    Parameters
    ----------
    value : float
        The spectral radius (``nan`` when not computed).
    lower, upper : float or None
        A proven enclosure ``lower <= rho <= upper``; ``None`` for an end that is not
        proven.
    method : str
        How it was obtained (and why an end is missing).
    exact : bool
        True when ``value`` is exact (triangular operators).

    Examples
    --------
    >>> from liftedilc.certification.radius import SpectralRadius
    >>> SpectralRadius(0.5, 0.5, 0.5, "diagonal", True).to_dict()
    {'value': 0.5, 'lower': 0.5, 'upper': 0.5, 'method': 'diagonal', 'exact': True}
    """

    value: float
    lower: float | None
    upper: float | None
    method: str
    exact: bool

    def to_dict(self) -> dict:
        # The fields are numbers, strings and None: a literal, not dataclasses.asdict's
        # recursive deep copy (a tenth of a small certificate's own time, measured).
        return {"value": self.value, "lower": self.lower, "upper": self.upper,
                "method": self.method, "exact": self.exact}



def spectral_radius(T, *, dense_max_n: int = RADIUS_EIG_MAX_N,
                    dense_factor: float = DENSE_SVD_FACTOR,
                    norm_bounds: tuple[float, float] | None = None) -> SpectralRadius:
    """Spectral radius of a trial map, with an enclosure when one can be proven.

    * lower- or upper-triangular Toeplitz: ``|t0|`` exactly (triangular, constant diagonal);
    * block lower-triangular Toeplitz (``p x p`` blocks): ``rho(H_0)`` of the leading block,
      exactly the operator's radius, enclosed rigorously
      (:func:`~liftedilc.certification.blocks.leading_block_radius`);
    * dense triangular arrays: ``max |diag|`` exactly (no eigenvalue solver: the computed
      eigenvalues of a non-normal triangular matrix can be wrong by orders of magnitude);
    * (nearly) symmetric arrays: ``eigvalsh`` of the symmetric part, Weyl radius
      ``dense_factor N eps rho`` plus ``||A - A^T||_F / 2``;
    * other operators up to ``dense_max_n``: ``numpy.linalg.eig`` with a first-order
      Bauer-Fike radius ``kappa(V) ||E||``, ``||E|| = dense_factor N eps ||T||_F`` (an
      estimate: ``lower``/``upper`` are ``None``);
    * larger non-triangular operators: not computed (``value = nan``): the nonsymmetric
      eigenproblem costs several dense SVDs and, for banded non-normal Toeplitz matrices,
      its eigenvalues are exponentially ill-conditioned in N (Reichel & Trefethen 1992,
      Linear Algebra Appl. 162-164). With ``norm_bounds = (lower, upper)``, proven bounds
      on ``||T||_2``, the enclosure is ``rho <= upper`` (``rho = ||T||_2`` for a symmetric
      Toeplitz operator: then ``[lower, upper]``).

    Parameters
    ----------
    T : operator
        A square trial map: a lifted (block) Toeplitz operator, an ndarray or a
        ``LinearOperator``.
    dense_max_n : int
        Largest ``N`` for which a non-triangular operator is formed densely and its
        eigenvalues computed (default ``RADIUS_EIG_MAX_N``).
    dense_factor : float
        Factor of the rounding radius ``dense_factor N eps`` of the dense routes (default
        ``DENSE_SVD_FACTOR``).
    norm_bounds : tuple of float, optional
        Proven ``(lower, upper)`` bounds on ``||T||_2``, used when the radius is not
        computed.

    Returns
    -------
    SpectralRadius
        The value, the enclosure where proven, and the method.

    Raises
    ------
    SystemTypeError
        If ``T`` is not an operator (or is complex).
    DimensionError
        If ``T`` is not square or is empty.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc import CausalToeplitz
    >>> from liftedilc.certification import spectral_radius
    >>> spectral_radius(CausalToeplitz([0.5, 10.0])).value
    0.5
    >>> r = spectral_radius(np.array([[2.0, 1.0], [1.0, 2.0]]))   # symmetric: enclosed
    >>> r.value, bool(r.lower <= 3.0 <= r.upper), r.exact
    (3.0, True, False)
    """
    op = ops.square_operator(T)
    N = op.shape[0]
    H = ops.block_column(op)
    if H is not None:
        # Block triangular with H_0 on every diagonal block: the eigenvalues are those of
        # H_0, each N times.
        b = leading_block_radius(H[0])
        return SpectralRadius(b.value, b.lower, b.upper, b.method, b.exact)
    column = ops.causal_column(op)
    if column is not None:
        r = abs(float(column[0]))
        return SpectralRadius(r, r, r, "diagonal of a triangular Toeplitz operator", True)
    if ops.scalar_toeplitz(op):
        taps, lead = ops.band(op)
        if not np.any(taps[lead + 1:]):          # anti-causal: upper triangular
            r = abs(float(taps[lead])) if lead < len(taps) else 0.0
            return SpectralRadius(r, r, r, "diagonal of a triangular Toeplitz operator", True)
    A = ops.held_matrix(op)
    if A is None and N > dense_max_n:
        return _not_computed(op, N, dense_max_n, norm_bounds)
    if A is None:
        A = op.to_dense()
    if np.array_equal(A, np.tril(A)) or np.array_equal(A, np.triu(A)):
        r = float(np.max(np.abs(np.diag(A))))
        return SpectralRadius(r, r, r, "diagonal of a triangular matrix", True)
    # Scale by a power of two (exact): ||A||_F and ||A - A^T||_F of tiny or huge entries
    # would under- or overflow (a 1e-300 rotation would look symmetric, with rho 0).
    e = ops.pow2_exponent(A)
    out = _dense_radius(np.ldexp(A, -e) if e else A, N, dense_factor, math.ldexp(1.0, e),
                        eig=N <= dense_max_n)
    if out is None:
        return _not_computed(op, N, dense_max_n, norm_bounds)
    r, lo, hi, method = out
    return SpectralRadius(r, lo, hi, method, False)


def _symmetric_toeplitz(op) -> bool:
    """A scalar Toeplitz operator whose band is symmetric about the diagonal (exact test)."""
    if not ops.scalar_toeplitz(op):
        return False
    taps, lead = ops.band(op)
    N = op.shape[0]
    # Offsets -k and +k for |k| < N: f[-k] = taps[lead - k], f[k] = taps[lead + k].
    k = np.arange(N)
    f_minus = np.where(lead - k >= 0, taps[np.clip(lead - k, 0, len(taps) - 1)], 0.0)
    f_plus = np.where(lead + k < len(taps), taps[np.clip(lead + k, 0, len(taps) - 1)], 0.0)
    return bool(np.array_equal(f_minus, f_plus))


def _not_computed(op, N: int, limit: int, norm_bounds) -> SpectralRadius:
    lo, hi = (None, None) if norm_bounds is None else norm_bounds
    hi = None if hi is None or not math.isfinite(float(hi)) else float(hi)
    why = (f"not computed (N = {N} > {limit}, not triangular): nonsymmetric eigenvalues "
           "cost several dense SVDs and are ill-conditioned for non-normal matrices "
           "(exponentially in N for banded Toeplitz ones: Reichel & Trefethen 1992, Linear "
           "Algebra Appl. 162-164)")
    if hi is not None and lo is not None and _symmetric_toeplitz(op):
        # A symmetric matrix is normal: rho = ||T||_2, enclosed by the norm bounds.
        return SpectralRadius(float(lo), float(lo), hi,
                              f"symmetric Toeplitz: rho = ||T||_2 in [{float(lo)!r}, {hi!r}] "
                              "(the norm bounds)", False)
    if hi is not None:
        why += f"; rho <= ||T||_2 <= {hi!r}"
    return SpectralRadius(float("nan"), None, hi, why, False)


def _dense_radius(A: np.ndarray, N: int, dense_factor: float, sc: float, *, eig: bool = True):
    """``(value, lower, upper, method)`` of ``sc A`` from the scaled matrix ``A``.

    ``None`` when ``A`` is not (nearly) symmetric and ``eig`` is False (no eigensolver).
    """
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
    if not eig:
        return None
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
