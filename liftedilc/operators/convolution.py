"""The one implementation of causal (block) Toeplitz arithmetic on first block columns.

A causal operator on a trial of ``N`` samples with ``m`` inputs and ``p`` outputs is fixed
by its first block column ``H[0], ..., H[N-1]`` (``p x m`` each; a SISO operator is the
``1 x 1`` case). Its products, matvecs and inverse are computed here, for both
:class:`~liftedilc.operators.toeplitz.CausalToeplitz` (SISO) and
:class:`~liftedilc.operators.block.CausalBlockToeplitz`:

* :func:`block_convolve`: ``Y[i] = sum_{j<=i} H[i-j] X[j]``; one signal through one
  channel pair by :func:`scipy.signal.convolve` (direct or FFT by its cost estimate),
  otherwise direct below :data:`DIRECT_MAX_N` samples and one real FFT per channel above
  (the FFT error is relative to ``||H|| ||x||``, not entrywise);
* :func:`inverse_markov`: Newton's iteration on the (matrix) power series ``S(z)^-1``
  with the singularity and growth checks;
* :func:`apply`: the matvec (or transposed matvec, ``T^T = J T' J``) by convolution or, with
  verified per-channel second-order sections (``channel_filters``), by the O(N) recursion.
"""

from __future__ import annotations

import numbers
import warnings

import numpy as np
import scipy.fft as sfft
import scipy.signal as sig
from scipy.sparse.linalg import LinearOperator

from liftedilc._validate import check_choice
from liftedilc.errors import (
    DimensionError,
    InverseGrowthWarning,
    ParameterError,
    SingularMarkovError,
)

from .blockstatespace import channel_filters, run_filters

#: Below this many samples products and matvecs use the direct block convolution.
DIRECT_MAX_N = 64

#: Growth factor ``max_k ||inv_k||_2 ||H[0]||_2`` past which an inverse warns.
INVERSE_GROWTH_THRESHOLD = 1e8

#: Trial length from which a realized operator uses its state-space recursion for matvecs.
RECURSION_MIN_N = 4096

MATVEC_METHODS = ("auto", "convolution", "recursion", "dense")

#: A leading block whose smallest singular value is below this times ``max(p, m)`` times
#: its largest counts as singular (the inverse would amplify by more than ~1/eps).
SINGULAR_RTOL = np.finfo(float).eps


def block_convolve(H: np.ndarray, X: np.ndarray, n: int) -> np.ndarray:
    """First ``n`` samples of ``Y[i] = sum_{j <= i} H[i - j] X[j]``.

    ``H`` has shape ``(>= n, p, m)``, ``X`` shape ``(>= n, m, ...)``; the result
    ``(n, p, ...)``. With ``X`` of shape ``(n, m, q)`` (the first block column of another
    operator) this is the product of two block Toeplitz operators.

    Parameters
    ----------
    H : numpy.ndarray, shape (>= n, p, m)
        First block column of the causal operator (its Markov parameters).
    X : numpy.ndarray, shape (>= n, m, ...)
        The signal(s), time along axis 0, channels along axis 1.
    n : int
        Number of output samples.

    Returns
    -------
    numpy.ndarray, shape (n, p, ...)
        The truncated convolution; exact zeros are kept where both factors have leading
        zeros, and the leading block is ``H[0] X[0]`` computed directly.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators.convolution import block_convolve
    >>> block_convolve(np.array([1.0, 0.5]).reshape(2, 1, 1), np.ones((2, 1)), 2).ravel()
    array([1. , 1.5])
    """
    H = H[:n]
    X = X[:n]
    p, m = H.shape[1:]
    rest = X.shape[2:]
    Xf = X.reshape(n, m, -1)
    if Xf.shape[2] == 1 and (p, m) == (1, 1):
        # One signal through one channel pair: scipy's convolve, direct (entrywise
        # accurate: a Newton inverse of a non-minimum-phase operator, whose coefficients
        # span 1e100, needs that) below its cost crossover and FFT above it. Several pairs
        # share the batched FFT below (cheaper than a convolution per pair).
        Y = sig.convolve(H[:, 0, 0], Xf[:, 0, 0], method="auto")[:n]
        return Y.reshape((n, p) + rest)
    if n <= DIRECT_MAX_N:
        Y = np.zeros((n, p, Xf.shape[2]))
        for k in range(n):
            # Y[k:] += H[k] X[:n-k]: one small matrix product per lag.
            Y[k:] += np.einsum("ab,tbc->tac", H[k], Xf[:n - k])
        return Y.reshape((n, p) + rest)
    L = sfft.next_fast_len(2 * n - 1, real=True)
    Hw = sfft.rfft(H, L, axis=0)
    Xw = sfft.rfft(Xf, L, axis=0)
    # One input channel: the coupling "matrix product" is a broadcast product.
    Yw = Hw * Xw if m == 1 else Hw @ Xw
    Y = sfft.irfft(Yw, L, axis=0)[:n]
    # What is exactly known stays exact (the FFT would leave ~eps ||H|| ||X|| there): the
    # leading zeros of a product of strictly causal factors (its relative degree) and the
    # leading block H[0] X[0] (the diagonal: the eigenvalues of a square product).
    lead = _leading_zeros(H) + _leading_zeros(Xf)
    Y[:lead] = 0.0
    if lead == 0:
        Y[0] = H[0] @ Xf[0]
    return Y.reshape((n, p) + rest)


def _leading_zeros(A: np.ndarray) -> int:
    """Number of leading all-zero samples (blocks) of ``A`` along axis 0."""
    nz = np.flatnonzero(np.any(A.reshape(A.shape[0], -1) != 0, axis=1))
    return int(nz[0]) if nz.size else A.shape[0]


def _newton(H: np.ndarray, inv: np.ndarray) -> np.ndarray:
    # Newton on (matrix) power series: X <- X - X (H X - I), doubling the number of
    # correct blocks per step; valid without commutativity since the series' left and
    # right inverses coincide.
    N, k = H.shape[0], 1
    eye = np.eye(H.shape[1])
    while k < N:
        if not np.all(np.isfinite(inv)) or np.max(np.abs(inv)) > 1e300:
            break
        k2 = min(2 * k, N)
        inv = np.concatenate([inv, np.zeros((k2 - k,) + inv.shape[1:])])
        e = block_convolve(H, inv, k2)
        e[0] -= eye
        inv = inv - block_convolve(inv, e, k2)
        k = k2
    # Two extra correction steps at full length restore accuracy lost to cancellation in
    # the doubling steps.
    for _ in range(2 if inv.shape[0] == N and np.all(np.isfinite(inv)) else 0):
        e = block_convolve(H, inv, N)
        e[0] -= eye
        inv = inv - block_convolve(inv, e, N)
    return inv


def inverse_markov(H: np.ndarray, growth_threshold: float = INVERSE_GROWTH_THRESHOLD, *,
                   stacklevel: int = 3) -> np.ndarray:
    """First block column of the inverse of the causal operator with first block column ``H``.

    The coefficients of the matrix power series ``S(z)^-1`` by Newton's iteration
    ``X <- X - X (H X - I)`` (the number of correct blocks doubles per step), with two
    correction steps at full length.

    Parameters
    ----------
    H : numpy.ndarray, shape (N, p, p)
        First block column; ``H[0]`` must be invertible.
    growth_threshold : float
        Growth ``max_k ||inv_k||_2 ||H_0||_2`` above which the warning below is given
        (default :data:`INVERSE_GROWTH_THRESHOLD`).
    stacklevel : int
        Stack level of the warning, keyword-only (points at the public caller).

    Returns
    -------
    numpy.ndarray, shape (N, p, p)
        First block column of the inverse operator.

    Raises
    ------
    DimensionError
        If ``H`` is not square in channels.
    SingularMarkovError
        If the leading block is (numerically) singular, or the inverse overflows.

    Warns
    -----
    InverseGrowthWarning
        If ``max_k ||inv_k||_2 ||H_0||_2`` exceeds ``growth_threshold`` (zeros outside the
        unit circle: the inverse grows like a geometric series).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators.convolution import inverse_markov
    >>> H = np.array([1.0, 0.5, 0.0, 0.0]).reshape(4, 1, 1)     # 1 + 0.5 z^-1
    >>> inverse_markov(H).ravel()                               # (-0.5)^k
    array([ 1.   , -0.5  ,  0.25 , -0.125])
    """
    N, p, m = H.shape
    siso = (p, m) == (1, 1)
    if p != m:
        raise DimensionError(f"only a square block operator has an inverse, got {p} "
                             f"outputs x {m} inputs per block")
    s = np.linalg.svd(H[0], compute_uv=False)
    if s[0] == 0.0 or s[-1] <= SINGULAR_RTOL * p * s[0]:
        if siso:
            raise SingularMarkovError(
                "cannot invert a lifted operator with zero diagonal (first Markov parameter "
                "column[0] = 0); lift with the relative-degree shift so that the first "
                "nonzero Markov parameter is on the diagonal")
        raise SingularMarkovError(
            f"cannot invert a block operator whose leading block H[0] is singular "
            f"(singular values {s[0]:.3e} .. {s[-1]:.3e}); with a common relative-degree "
            "shift this happens when channels have different relative degrees "
            "(docs/theory/mimo.md): the lifted map itself is then singular")
    first = (1.0 / H[0]) if siso else np.linalg.inv(H[0])
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        inv = _newton(H, first[None])
    if inv.shape[0] < N or not np.all(np.isfinite(inv)) or np.max(np.abs(inv)) > 1e300:
        what = (f"diagonal {H[0, 0, 0]:.3e}" if siso else
                f"leading block singular values {s[0]:.3e} .. {s[-1]:.3e}")
        raise SingularMarkovError(
            f"the inverse overflows ({what}); the operator is numerically singular, "
            "typically a non-minimum-phase system over a long trial")
    growth = float(np.max(np.abs(inv[:, 0, 0])) * abs(H[0, 0, 0])) if siso else \
        float(np.max(np.linalg.norm(inv, 2, axis=(1, 2))) * s[0])
    if growth > growth_threshold:
        why = ("the filter is non-minimum phase (zeros outside the unit circle, e.g. "
               "sampling zeros)" if siso else "the system is non-minimum phase "
               "(transmission zeros outside the unit circle)")
        warnings.warn(
            f"inverse lifted {'' if siso else 'block '}operator grows by {growth:.3e} over "
            f"N={N} samples (threshold {growth_threshold:.1e}): {why}; do not use plant "
            "inversion as a learning filter", InverseGrowthWarning, stacklevel=stacklevel)
    return inv


def recursion_filters(realization, channels, H: np.ndarray):
    """Verified second-order sections per channel pair, or ``None`` (no recursion).

    ``realization`` is the operator's block realization (``None``: no recursion; not
    Schur stable: none either, a recursion on a growing mode amplifies its own rounding),
    ``channels[i][j]`` the SISO realization of channel ``(i, j)``.

    Parameters
    ----------
    realization : BlockRealization or None
        The operator's block realization.
    channels : list of list of Realization
        ``channels[i][j]`` the realization from input ``j`` to output ``i``.
    H : numpy.ndarray, shape (N, p, m)
        The operator's Markov parameters (their largest entry sets which channels count
        as zero).

    Returns
    -------
    list of list of numpy.ndarray or None
        ``filters[i][j]`` an ``(n_sections, 6)`` array for :func:`scipy.signal.sosfilt`,
        each verified against the channel's Markov parameters; ``None`` when there is no
        realization, it is not Schur stable, a channel fails its check, or ``H`` is zero.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators import realization
    >>> from liftedilc.operators.convolution import recursion_filters
    >>> r = realization([[0.5]], [[1.0]], [[1.0]], 1.0)          # (z + 0.5) / (z - 0.5)
    >>> H = r.markov(4)[:, None, None]
    >>> recursion_filters(r.as_block(), [[r]], H)[0][0]          # [b0 b1 b2 1 a1 a2]
    array([[ 1. ,  0.5,  0. ,  1. , -0.5,  0. ]])
    >>> unstable = realization([[1.5]], [[1.0]], [[1.0]], 0.0)
    >>> recursion_filters(unstable.as_block(), [[unstable]], H) is None
    True
    """
    if realization is None or not realization.is_schur_stable():
        return None
    scale = float(np.max(np.abs(H)))
    return channel_filters(channels, scale) if scale > 0 else None


def why_no_recursion(realization) -> str:
    """Why :func:`recursion_filters` gave none (for the error message)."""
    if realization is None:
        return "none"
    if not realization.is_schur_stable():
        return (f"not Schur stable, max |pole| = "
                f"{float(np.max(np.abs(realization.poles()))):.6g}")
    return "a channel's second-order sections did not reproduce its Markov parameters"


def apply(H: np.ndarray, X: np.ndarray, method: str, filters, *, transpose: bool = False,
          dense=None, realization=None) -> np.ndarray:
    """``T X`` (or ``T^T X``) for ``X`` of shape ``(N, m, ...)`` (``(N, p, ...)`` transposed).

    ``filters`` is a callable giving :func:`recursion_filters` (called only when the
    recursion is wanted), ``dense`` one giving the dense matrix (``method="dense"``).
    ``"auto"`` takes the recursion from :data:`RECURSION_MIN_N` samples when there is one;
    the transposed recursion runs the same channel filters on the transposed channel
    pattern in reversed time (``T^T = J T' J``).

    Parameters
    ----------
    H : numpy.ndarray, shape (N, p, m)
        First block column of the operator.
    X : numpy.ndarray, shape (N, m, ...) or (N, p, ...)
        The signal(s) (``(N, p, ...)`` when ``transpose``).
    method : str
        One of :data:`MATVEC_METHODS`: ``"auto"``, ``"convolution"``, ``"recursion"``
        or ``"dense"``.
    filters : callable or None
        Returns the :func:`recursion_filters` result; called only for the recursion.
    transpose : bool
        Apply ``T^T`` instead of ``T`` (keyword-only).
    dense : callable, optional
        Returns the dense matrix; needed for ``method="dense"``.
    realization : BlockRealization, optional
        The operator's realization; ``"auto"`` takes the recursion only when there is one.

    Returns
    -------
    numpy.ndarray, shape (N, p, ...) or (N, m, ...)
        ``T X`` (``T^T X`` when ``transpose``).

    Raises
    ------
    InvalidChoiceError
        ``method`` is not one of :data:`MATVEC_METHODS`.
    DimensionError
        ``method="recursion"`` and there is no verified recursion (the message says why).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators.convolution import apply
    >>> H = np.array([1.0, 0.5, 0.0, 0.0]).reshape(4, 1, 1)     # T = I + 0.5 (shift)
    >>> apply(H, np.ones((4, 1)), "convolution", None).ravel()
    array([1. , 1.5, 1.5, 1.5])
    >>> apply(H, np.ones((4, 1)), "convolution", None, transpose=True).ravel()
    array([1.5, 1.5, 1.5, 1. ])
    """
    check_choice(method, "method", MATVEC_METHODS)
    N = H.shape[0]
    if method == "dense":
        D = dense()
        D = D.T if transpose else D
        Xf = X.reshape((X.shape[0] * X.shape[1],) + X.shape[2:])
        return (D @ Xf).reshape((N, D.shape[0] // N) + X.shape[2:])
    src = X[::-1] if transpose else X
    use_rec = method == "recursion" or (
        method == "auto" and N >= RECURSION_MIN_N and realization is not None)
    if use_rec:
        flt = filters()
        if flt is not None:
            if transpose:
                flt = [list(col) for col in zip(*flt, strict=True)]
            Y = run_filters(flt, src)
            return Y[::-1] if transpose else Y
        if method == "recursion":
            raise DimensionError(
                "no verified state-space recursion for this operator "
                f"(realization: {why_no_recursion(realization)}); use method='convolution'")
    Hs = np.swapaxes(H, 1, 2) if transpose else H
    Y = block_convolve(Hs, src, N)
    return Y[::-1] if transpose else Y


class CausalArithmetic:
    """Operator methods shared by the causal (block) Toeplitz classes (SISO is ``1 x 1``).

    A subclass has ``realization`` (``None`` or a model with ``scaled``), ``shape``,
    ``matvec``/``rmatvec``, and defines ``_data()`` (its first (block) column) and
    ``_rebuild(data, realization)`` (an operator of its class, trusted).

    Gives negation, scalar multiplication (the realization scaled with it), reflected
    addition/subtraction, ``ndarray @ op`` and :meth:`aslinearoperator`.

    Raises
    ------
    ParameterError
        Multiplication by a non-finite scalar.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators import CausalToeplitz
    >>> G = CausalToeplitz([1.0, 0.5, 0.25])
    >>> (-2 * G).column                               # CausalToeplitz inherits the methods
    array([-2. , -1. , -0.5])
    >>> np.ones(3) @ G                                # the row vector times T: T^T 1
    array([1.75, 1.5 , 1.  ])
    """

    __array_priority__ = 1000  # so that ndarray @ op defers to op.__rmatmul__

    def _data(self) -> np.ndarray:          # pragma: no cover - abstract
        raise NotImplementedError

    def _rebuild(self, data, realization):  # pragma: no cover - abstract
        raise NotImplementedError

    def __radd__(self, other):
        return self.__add__(other)

    def __neg__(self):
        return self * -1.0

    def __rsub__(self, other):
        return (-self) + other

    def __mul__(self, alpha):
        if isinstance(alpha, numbers.Real) and not isinstance(alpha, bool):
            alpha = float(alpha)
            if not np.isfinite(alpha):
                raise ParameterError(f"scalar factor must be finite, got {alpha}")
            real = self.realization.scaled(alpha) if self.realization is not None else None
            return self._rebuild(alpha * self._data(), real)
        return NotImplemented

    def __rmul__(self, alpha):
        return self.__mul__(alpha)

    def _rmatmul_array(self, other):
        """``other @ self`` for an ndarray: ``(self^T other^T)^T``."""
        other = np.asarray(other, dtype=float)
        if other.ndim == 1:
            return self.rmatvec(other)
        return self.rmatvec(other.T).T

    def aslinearoperator(self) -> LinearOperator:
        """A scipy ``LinearOperator`` running the structured matvecs."""
        return LinearOperator(self.shape, matvec=self.matvec, rmatvec=self.rmatvec,
                              matmat=self.matvec, rmatmat=self.rmatvec, dtype=float)


__all__ = ["CausalArithmetic", "block_convolve", "inverse_markov", "recursion_filters", "apply",
           "DIRECT_MAX_N", "INVERSE_GROWTH_THRESHOLD", "RECURSION_MIN_N", "MATVEC_METHODS",
           "SINGULAR_RTOL"]
