"""Frequency responses on the unit circle: the one routine every module uses.

Three representations of a discrete LTI block have a response ``H(e^{jw})`` (``w`` in
rad/sample, ``w = Omega * dt``):

* two-sided FIR taps ``f[-lead], ..., f[lag]`` (``taps[j] = f[j - lead]``): Horner in
  ``z^-1 = e^{-jw}`` times ``e^{jw lead}``, stable on the unit circle;
* a discrete :class:`~liftedilc.operators.statespace.Realization`
  ``D + C (zI - A)^-1 B`` by Laub's Hessenberg method (the balanced ``A`` reduced once, each
  frequency then an O(n^2) elimination with partial pivoting);
* a python-control system (discrete; continuous systems need ``dt`` and are evaluated at
  ``s = j w / dt``), through its state-space form.

Many frequencies of FIR taps on a uniform grid are faster by FFT; :func:`fir_response_grid`
does that for ``M`` points on ``[0, 2 pi)``, :func:`frequency_response_grid` for a Toeplitz
operator (any channel count) on ``[0, pi]``. Realizations and python-control systems may
have ``p`` outputs and ``m`` inputs (a SISO one is the ``1 x 1`` case, returned unboxed).
"""

from __future__ import annotations

import control as ct
import numpy as np
import scipy.linalg as sla

from liftedilc._validate import as_int, as_vector
from liftedilc.errors import SystemTypeError

from .statespace import BlockRealization, Realization, block_realization, realization

# Frequencies per vectorized Hessenberg solve (bounds the n x n x chunk work array).
_FREQ_CHUNK = 8192


def fir_frequency_response(taps, lead: int, omega) -> np.ndarray:
    """Frequency response ``sum_j taps[j] e^{-jw(j - lead)}`` of a two-sided FIR filter.

    Parameters
    ----------
    taps : array_like, shape (L,)
        The taps ``f[-lead], ..., f[L-1-lead]`` (``taps[j] = f[j - lead]``).
    lead : int
        Number of non-causal taps, ``lead >= 0``.
    omega : array_like
        Frequencies in rad/sample.

    Returns
    -------
    numpy.ndarray of complex
        ``H(e^{jw})``, shaped like ``omega``.

    Raises
    ------
    DimensionError, NonFiniteError
        ``taps`` is not a finite 1-D vector.
    ParameterError
        ``lead`` is negative.

    Examples
    --------
    >>> from liftedilc.operators.frequency import fir_frequency_response
    >>> H = fir_frequency_response([0.25, 0.5, 0.25], 1, [0.0, 3.141592653589793])
    >>> [round(float(abs(h)), 12) for h in H]  # zero-phase smoother: 1 at DC, 0 at Nyquist
    [1.0, 0.0]
    """
    taps = as_vector(taps, "taps")
    lead = as_int(lead, "lead", minimum=0)
    omega = np.asarray(omega, dtype=float)
    zinv = np.exp(-1j * omega)
    return np.polyval(taps[::-1], zinv) * np.exp(1j * omega * lead)


def fir_response_grid(taps, lead: int, M: int) -> tuple[np.ndarray, np.ndarray]:
    """``(w, H)`` of FIR taps on the ``M`` points ``w_i = 2 pi i / M`` by FFT.

    Exact up to FFT rounding when ``M >= len(taps)``; otherwise evaluated directly (no
    aliasing).

    Parameters
    ----------
    taps : array_like, shape (L,)
        The taps, ``taps[j] = f[j - lead]``.
    lead : int
        Number of non-causal taps.
    M : int
        Number of grid points on the whole circle, ``M >= 1``.

    Returns
    -------
    w : numpy.ndarray, shape (M,)
        ``2 pi i / M`` in rad/sample.
    H : numpy.ndarray of complex, shape (M,)
        The response at ``w``.

    Raises
    ------
    DimensionError, NonFiniteError, ParameterError
        ``taps`` is not a finite vector, or ``M < 1``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators.frequency import fir_response_grid
    >>> w, H = fir_response_grid([0.25, 0.5, 0.25], 1, 4)     # cos^2(w / 2), zero phase
    >>> w / np.pi, abs(H).round(12)
    (array([0. , 0.5, 1. , 1.5]), array([1. , 0.5, 0. , 0.5]))
    """
    taps = as_vector(taps, "taps")
    M = as_int(M, "M", minimum=1)
    w = 2 * np.pi * np.arange(M) / M
    if M >= taps.size:
        H = np.fft.fft(taps, M)
    else:
        H = np.exp(-1j * np.outer(w, np.arange(taps.size))) @ taps
    return w, H * np.exp(1j * w * int(lead))


def realization_frequency_response(real, omega) -> np.ndarray:
    """``D + C (zI - A)^-1 B`` at ``z = e^{jw}`` (Laub's Hessenberg method).

    ``real`` is a SISO :class:`~liftedilc.operators.statespace.Realization` (result shaped
    like ``omega``) or a ``p x m``
    :class:`~liftedilc.operators.statespace.BlockRealization` (result ``omega.shape + (p,
    m)``): one implementation, the ``m`` inputs are right-hand sides of the same
    elimination.

    Parameters
    ----------
    real : Realization or BlockRealization
        A discrete model.
    omega : array_like
        Frequencies in rad/sample.

    Returns
    -------
    numpy.ndarray of complex
        Shaped like ``omega`` (SISO) or ``omega.shape + (p, m)``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators.statespace import Realization
    >>> from liftedilc.operators.frequency import realization_frequency_response
    >>> r = Realization(np.array([[0.5]]), np.array([[1.0]]), np.array([[1.0]]), 0.0)
    >>> complex(realization_frequency_response(r, [0.0])[0])    # 1 / (1 - 0.5)
    (2+0j)
    """
    siso = isinstance(real, Realization)
    breal = real.as_block() if siso else real
    out = _block_response(breal, np.asarray(omega, dtype=float))
    return out[..., 0, 0] if siso else out


def _block_response(real: BlockRealization, omega: np.ndarray) -> np.ndarray:
    """``omega.shape + (p, m)`` response of a block realization (Laub's method)."""
    n = real.order
    D = np.asarray(real.D, dtype=float)
    p, m = D.shape
    if n == 0:
        return np.broadcast_to(D.astype(complex), omega.shape + (p, m)).copy()
    Ab, T = sla.matrix_balance(real.A, permute=False)
    d = np.diag(T)
    H, Qh = sla.hessenberg(Ab, calc_q=True)
    b = Qh.T @ (np.asarray(real.B, dtype=float) / d[:, None])        # (n, m)
    c = (np.asarray(real.C, dtype=float) * d[None, :]) @ Qh            # (p, n)
    flat = omega.ravel()
    out = np.empty((flat.size, p, m), dtype=complex)
    for start in range(0, flat.size, _FREQ_CHUNK):
        z = np.exp(1j * flat[start:start + _FREQ_CHUNK])
        # Layout (row, column, frequency): every operation is on contiguous vectors; the
        # right-hand sides are (row, input, frequency).
        W = np.repeat(-H.astype(complex)[:, :, None], z.size, axis=2)
        W[np.arange(n), np.arange(n)] += z
        r = np.repeat(b.astype(complex)[:, :, None], z.size, axis=2)
        for k in range(n - 1):
            swap = np.abs(W[k + 1, k]) > np.abs(W[k, k])
            if np.any(swap):
                top = np.where(swap, W[k + 1, k:], W[k, k:])
                W[k + 1, k:] = np.where(swap, W[k, k:], W[k + 1, k:])
                W[k, k:] = top
                rtop = np.where(swap, r[k + 1], r[k])
                r[k + 1] = np.where(swap, r[k], r[k + 1])
                r[k] = rtop
            f = W[k + 1, k] / W[k, k]
            W[k + 1, k:] -= f * W[k, k:]
            r[k + 1] -= f * r[k]
        x = np.empty_like(r)
        for k in range(n - 1, -1, -1):
            x[k] = (r[k] - np.sum(W[k, k + 1:, None, :] * x[k + 1:], axis=0)) / W[k, k]
        out[start:start + _FREQ_CHUNK] = np.einsum("in,njk->kij", c, x) + D
    return out.reshape(omega.shape + (p, m))


def realization_responses(reals, omega) -> np.ndarray:
    """``D + C (zI - A)^-1 B`` of many SISO realizations at ``z = e^{jw}`` (complex Schur).

    For many frequencies: the balanced ``A = Z T Z^H`` once per realization (complex
    Schur form, ``T`` upper triangular), then at each frequency one back substitution
    ``(zI - T) x = Z^H b``: a row of ``T`` times the solved part per state, with no
    pivoting or row swaps, about a fifth of the work of the pivoted Hessenberg
    elimination of :func:`realization_frequency_response` (Laub's method) per point. Both
    are backward stable; near a cluster of poles at ``z = 1`` (a stiff loop at a fast
    sample rate) neither is accurate to rounding: on the bearing's loops at low
    frequency this one was within 7e-10 of the exact (rational) solution and Laub's
    within 4e-9 (measured; the tests check both against exact rational arithmetic).
    Used where thousands of realizations are evaluated on a dense grid (the synthesis's
    dense screen).

    Parameters
    ----------
    reals : sequence of Realization
        Discrete SISO models.
    omega : array_like, 1-D
        Frequencies in rad/sample.

    Returns
    -------
    numpy.ndarray of complex, shape (len(reals), omega.size)
        One row per realization.

    Raises
    ------
    SystemTypeError
        An entry that is not a SISO :class:`~liftedilc.operators.statespace.Realization`.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators.statespace import Realization
    >>> from liftedilc.operators.frequency import realization_responses
    >>> r = Realization(np.array([[0.5]]), np.array([[1.0]]), np.array([[1.0]]), 0.0)
    >>> realization_responses([r], [0.0, np.pi]).real.round(12).tolist()  # 1/(z - 0.5)
    [[2.0, -0.666666666667]]
    """
    w = as_vector(omega, "omega", allow_empty=True)
    z = np.exp(1j * w)
    out = np.empty((len(reals), w.size), dtype=complex)
    for i, real in enumerate(reals):
        if not isinstance(real, Realization):
            raise SystemTypeError(f"realization_responses takes SISO Realizations, entry {i} "
                                  f"is {type(real).__name__}")
        n = real.order
        out[i] = float(real.D)
        if n == 0:
            continue
        Ab, Tb = sla.matrix_balance(np.asarray(real.A, dtype=float), permute=False)
        d = np.diag(Tb)
        T, Z = sla.schur(Ab, output="complex")
        b = Z.conj().T @ (np.asarray(real.B, dtype=float).reshape(-1) / d)
        c = (np.asarray(real.C, dtype=float).reshape(-1) * d) @ Z
        x = np.empty((n, w.size), dtype=complex)
        x[n - 1] = b[n - 1] / (z - T[n - 1, n - 1])
        for k in range(n - 2, -1, -1):
            x[k] = (b[k] + T[k, k + 1:] @ x[k + 1:]) / (z - T[k, k])
        out[i] += c @ x
    return out


def frequency_response_grid(T, n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """``(w, T(e^{jw}))`` of a Toeplitz operator or FIR taps on ``n_points`` of ``[0, pi]``.

    By FFT when there are at least as many grid points on the whole circle as taps,
    otherwise by direct evaluation (no aliasing). ``T`` is an operator with
    ``toeplitz_taps()`` (any channel count: the result is ``(n_points, p, m)`` for a block
    operator) or a 1-D array of causal taps.

    Parameters
    ----------
    T : operator or array_like
        An operator with ``is_toeplitz`` true (``CausalToeplitz``, ``Toeplitz``,
        ``CausalBlockToeplitz``), or causal FIR taps ``[c_0, c_1, ...]``.
    n_points : int
        Number of grid points on ``[0, pi]``, ``n_points >= 2``.

    Returns
    -------
    w : numpy.ndarray, shape (n_points,)
        ``linspace(0, pi, n_points)`` in rad/sample.
    H : numpy.ndarray of complex, shape (n_points,) or (n_points, p, m)
        The operator's symbol at ``w``.

    Raises
    ------
    SystemTypeError
        ``T`` is an operator that is not Toeplitz (e.g. a dense matrix), or not an array.
    ParameterError
        ``n_points < 2``.

    Examples
    --------
    >>> from liftedilc.operators.frequency import frequency_response_grid
    >>> w, H = frequency_response_grid([1.0, 0.5], 3)
    >>> abs(H).round(3).tolist()
    [1.5, 1.118, 0.5]
    """
    if getattr(T, "is_toeplitz", False):
        taps, lead = T.toeplitz_taps()
    elif hasattr(T, "toeplitz_taps") or not isinstance(T, (list, tuple, np.ndarray)):
        raise SystemTypeError(
            f"a frequency response needs a Toeplitz operator (is_toeplitz), got {T!r}")
    else:
        taps, lead = as_vector(T, "T"), 0
    c = np.asarray(taps, dtype=float)
    n_points = as_int(n_points, "n_points", minimum=2)
    w = np.linspace(0.0, np.pi, n_points)
    M = 2 * (n_points - 1)
    if M >= c.shape[0]:
        H = np.fft.rfft(c, M, axis=0)
    else:  # fewer points than taps: evaluate directly (no aliasing)
        H = np.tensordot(np.exp(-1j * np.outer(w, np.arange(c.shape[0]))), c, axes=1)
    phase = np.exp(1j * w * int(lead))
    return w, H * phase.reshape((-1,) + (1,) * (H.ndim - 1))


def frequency_response(system, omega, *, dt: float | None = None, lead: int = 0
                       ) -> np.ndarray:
    """``H(e^{jw})`` of FIR taps, a Realization, a lifted operator or a python-control system.

    Parameters
    ----------
    system : array_like, Realization, BlockRealization, operator or control system
        FIR taps (with ``lead`` non-causal taps), a discrete (block) realization, an
        operator with a ``symbol`` (its symbol is returned), or a python-control system
        (SISO: shaped like ``omega``; ``p x m``: ``omega.shape + (p, m)``).
    omega : array_like
        Frequencies in rad/sample.
    dt : float, optional
        Sample time in seconds (keyword-only) for a continuous python-control system,
        evaluated at ``s = j w/dt``; a discrete system uses its own.
    lead : int
        Number of non-causal FIR taps (keyword-only; FIR taps only).

    Returns
    -------
    numpy.ndarray of complex
        ``H(e^{jw})``, shaped like ``omega`` for SISO, ``omega.shape + (p, m)`` otherwise.

    Raises
    ------
    SystemTypeError
        A continuous system without ``dt``, or a ``system`` of an unsupported type.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.operators.frequency import frequency_response
    >>> abs(frequency_response(ct.tf([1], [1, -0.5], 1.0), [0.0])).round(6).tolist()
    [2.0]
    """
    omega = np.asarray(omega, dtype=float)
    if isinstance(system, (Realization, BlockRealization)):
        return realization_frequency_response(system, omega)
    if hasattr(system, "symbol") and callable(system.symbol):
        return system.symbol(omega)
    if isinstance(system, (ct.StateSpace, ct.TransferFunction)):
        siso = system.ninputs == 1 and system.noutputs == 1
        if ct.isctime(system, strict=True):
            if dt is None:
                raise SystemTypeError("a continuous system needs dt to be evaluated at w/dt")
            H = np.asarray(system(1j * omega.ravel() / dt), dtype=complex)
            if siso:
                return H.reshape(omega.shape)
            return np.moveaxis(H, -1, 0).reshape(omega.shape + H.shape[:2])
        ss = ct.ss(system)
        if siso:
            return realization_frequency_response(realization(ss.A, ss.B, ss.C, ss.D), omega)
        return realization_frequency_response(block_realization(ss.A, ss.B, ss.C, ss.D),
                                              omega)
    if isinstance(system, (list, tuple, np.ndarray)):
        return fir_frequency_response(system, lead, omega)
    raise SystemTypeError(
        "system must be FIR taps, a Realization, a lifted operator or a python-control "
        f"system, got {type(system).__name__}")


__all__ = ["fir_frequency_response", "fir_response_grid", "realization_frequency_response",
           "realization_responses", "frequency_response", "frequency_response_grid"]
