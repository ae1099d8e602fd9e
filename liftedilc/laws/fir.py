"""FIR learning law with lead taps: ``u_{k+1} = u_k + L e_k``, ``L`` two-sided FIR.

The learning filter ``L(z) = sum_{k=-lead}^{lag} l_k z^-k`` is given by its taps,
``taps[j] = l_{j - lead}`` (lead taps first, the convention of
:class:`~liftedilc.operators.toeplitz.Toeplitz` and of the learning filters that
:mod:`liftedilc.synthesis` designs). The correction of one trial is
``Delta u(m) = sum_{i=0}^{N-1} l_{m - i} e(i)`` on the lifted error ``e(0..N-1)`` (samples
``1..N`` of the trial, ``docs/theory/lifting.md``). Two input windows:

``window="pre-actuated"``
    The input starts ``lead`` samples before the error window: ``u(-lead .. N-1)``,
    ``N + lead`` samples. The lifted plant must cover that window: the ``(N + lead)``-sample
    lift of the plant (input ``u(-lead .. N-1)``, output samples ``1 - lead .. N``), whose
    last ``N`` rows ``G_e`` reach the error window. Then ``T_e = I - G_e L`` is an exact
    ``N x N`` section of the Toeplitz operator with symbol ``1 - G(z) L(z)`` (returned as a
    :class:`~liftedilc.operators.toeplitz.Toeplitz` when the plant is Toeplitz), and
    ``T_u = I - L G_e`` acts on the ``N + lead`` input samples.
``window="truncated"``
    Input and error share the window ``0 .. N-1``: the lead taps acting before the trial
    start are cut, ``L`` is the ``N x N`` Toeplitz section and ``T_e = I - G L`` is no longer
    Toeplitz. The plant is the usual ``N``-sample lift.

For ``lead = 0`` both windows coincide (``G L`` is causal Toeplitz). See Bristow, Tharayil
& Alleyne (2006), IEEE Control Systems Magazine 26(3), on non-causal learning filters.

**MIMO** (``docs/theory/mimo-laws.md``): ``taps`` of shape ``(n, m, p)`` are the ``m x p``
matrix taps of an FIR ``L`` for a ``p x m`` plant, stacked signals time-major. The windows
are the same (``lead`` samples of every input channel before the error window); with
``lead = 0`` ``L`` and the maps are block causal Toeplitz, with a lead they are lazy (the
operators layer has no non-causal block Toeplitz class).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal as sig
from scipy.sparse.linalg import LinearOperator

from liftedilc._validate import as_int, as_signal, as_vector, check_choice, check_finite
from liftedilc.errors import DimensionError
from liftedilc.operators.base import MatrixFreeOperator
from liftedilc.operators.block import CausalBlockToeplitz, block_convolve
from liftedilc.operators.blockstatespace import BlockRealization
from liftedilc.operators.toeplitz import CausalToeplitz, Toeplitz

from ._maps import as_causal, identity_minus_product, linop, shape_of
from .base import LawMaps

#: The input windows of an FIR law (see the module docs).
FIR_WINDOWS = ("pre-actuated", "truncated")


@dataclass(frozen=True)
class FIRLaw:
    """``u_{k+1} = u_k + L e_k`` with an FIR ``L`` of ``lead`` non-causal taps.

    Parameters
    ----------
    taps : ndarray
        ``taps[j] = l_{j - lead}``: lead taps first, then the causal ones; shape ``(n,)``,
        or ``(n, m, p)`` (matrix taps for a ``p x m`` plant).
    lead : int
        Number of non-causal taps (an advance of up to ``lead`` samples).
    N : int
        Samples of the lifted error window.
    window : str
        ``"pre-actuated"`` (input ``u(-lead .. N-1)``) or ``"truncated"`` (``u(0 .. N-1)``).
    label : str
        Name in tables and reports.

    Raises
    ------
    DimensionError
        If ``taps`` is empty, or matrix taps are not of shape ``(n, m, p)``.
    ParameterError
        If ``lead < 0`` or ``N < 1``.
    NonFiniteError
        If a tap is NaN or infinite.
    InvalidChoiceError
        If ``window`` is unknown.

    Examples
    --------
    A two-tap filter with one lead tap, pre-actuated: ``N + 1`` input samples.

    >>> import numpy as np
    >>> from liftedilc.laws import FIRLaw
    >>> law = FIRLaw([0.5, 1.0], lead=1, N=3)
    >>> law.input_length
    4
    >>> law.update(np.zeros(4), np.array([1.0, 0.0, 0.0])).tolist()
    [0.5, 1.0, 0.0, 0.0]
    """

    taps: np.ndarray
    lead: int
    N: int
    window: str = "pre-actuated"
    label: str = ""

    def __post_init__(self):
        taps = _block_taps(self.taps) if np.ndim(self.taps) == 3 else \
            as_vector(self.taps, "taps").copy()
        taps.setflags(write=False)
        object.__setattr__(self, "taps", taps)
        object.__setattr__(self, "lead", as_int(self.lead, "lead", minimum=0))
        object.__setattr__(self, "N", as_int(self.N, "N", minimum=1))
        check_choice(self.window, "window", FIR_WINDOWS)

    @classmethod
    def from_design(cls, design, N: int, *, window: str | None = None,
                    label: str = "") -> FIRLaw:
        """The law of a designed filter: anything with ``taps``, ``lead`` (and ``window``).

        Works with :class:`liftedilc.synthesis.LearningFilterDesign` without importing it.
        """
        win = window if window is not None else getattr(design, "window", "pre-actuated")
        return cls(np.asarray(design.taps, dtype=float), int(design.lead), N, win, label)

    @property
    def name(self) -> str:
        if self.taps.ndim == 3:
            m, p = self.channels
            return self.label or (f"FIR L ({self.taps.shape[0]} taps {m}x{p}, lead "
                                  f"{self.lead}, {self.window})")
        return self.label or f"FIR L ({self.taps.size} taps, lead {self.lead}, {self.window})"

    @property
    def channels(self) -> tuple[int, int]:
        """``(m, p)``: inputs and errors (``(1, 1)`` for scalar taps)."""
        return (1, 1) if self.taps.ndim == 1 else tuple(int(k) for k in self.taps.shape[1:])

    realtime = None

    @property
    def pre_actuated(self) -> bool:
        return self.window == "pre-actuated" and self.lead > 0

    @property
    def input_length(self) -> int:
        """Samples of the feedforward window: ``N + lead`` pre-actuated, else ``N``."""
        return self.N + self.lead if self.pre_actuated else self.N

    @property
    def input_size(self) -> int:
        """Entries of the stacked feedforward: ``input_length`` times the ``m`` inputs."""
        return self.input_length * self.channels[0]

    @property
    def error_size(self) -> int:
        """Entries of the stacked error: ``N`` times the ``p`` errors."""
        return self.N * self.channels[1]

    def error_rows(self, G) -> LinearOperator:
        """``G_e``: the error-window rows of a plant lifted over the input window (lazy)."""
        lead, p = self.lead if self.pre_actuated else 0, self.channels[1]
        Gl = linop(G)
        shape = (self.error_size, self.input_size)
        if self.taps.ndim == 1:
            return LinearOperator(shape, matvec=lambda x: Gl.matvec(np.ravel(x))[lead * p:],
                                  rmatvec=lambda y: Gl.rmatvec(
                                      np.concatenate([np.zeros(lead * p), np.ravel(y)])),
                                  dtype=float)

        def rmatmat(Y):
            Y = np.asarray(Y, dtype=float)
            return Gl.rmatmat(np.concatenate([np.zeros((lead * p,) + Y.shape[1:]), Y]))
        # Matrix taps: block products take whole blocks of columns at once.
        return LinearOperator(shape, matvec=lambda x: Gl.matvec(np.ravel(x))[lead * p:],
                              rmatvec=lambda y: rmatmat(np.reshape(y, (-1, 1)))[:, 0],
                              matmat=lambda X: Gl.matmat(X)[lead * p:], rmatmat=rmatmat,
                              dtype=float)

    # -- the learning operator -----------------------------------------------------------
    def correction(self, e) -> np.ndarray:
        """``Delta u = L e`` on the input window (``input_length`` samples)."""
        if self.taps.ndim == 3:
            return self._block_correction(e)
        e = as_vector(e, "e", length=self.N)
        full = sig.convolve(self.taps, e, method="auto")  # index n <-> offset n - lead
        out = np.zeros(self.N + self.lead)
        out[: min(full.size, out.size)] = full[: out.size]
        return out if self.pre_actuated else out[self.lead: self.lead + self.N]

    def _block_correction(self, e) -> np.ndarray:
        """``L e`` for matrix taps; ``e`` of shape ``(N p,)`` or ``(N p, k)``."""
        (m, p), N, lead = self.channels, self.N, self.lead
        e = as_signal(e, "e", N * p)
        rest = e.shape[1:]
        E = e.reshape((N, p) + rest)
        n = N + lead
        T = np.zeros((n, m, p))
        k = min(n, self.taps.shape[0])
        T[:k] = self.taps[:k]
        # Delta u at input sample index t (offset t - lead) = sum_i l_{t - lead - i} e(i).
        out = block_convolve(T, np.concatenate([E, np.zeros((lead, p) + rest)]), n)
        out = out if self.pre_actuated else out[lead: lead + N]
        return out.reshape((-1,) + rest)

    def _block_adjoint(self, y) -> np.ndarray:
        """``L^T y`` of the pre-actuated block ``L`` (``y`` on ``N + lead`` input samples)."""
        (m, p), N, lead = self.channels, self.N, self.lead
        n = N + lead
        y = np.asarray(y, dtype=float)
        rest = y.shape[1:]
        Y = y.reshape((n, m) + rest)
        Tt = np.zeros((n, p, m))
        k = min(n, self.taps.shape[0])
        Tt[:k] = np.swapaxes(self.taps[:k], 1, 2)
        # (L^T y)(i) = sum_t l_{t - lead - i}^T y(t): a convolution on the reversed signal.
        return block_convolve(Tt, Y[::-1], n)[::-1][:N].reshape((-1,) + rest)

    def _block_operator(self):
        (m, p), N, lead = self.channels, self.N, self.lead
        if lead == 0:
            H = np.zeros((N, m, p))
            k = min(N, self.taps.shape[0])
            H[:k] = self.taps[:k]
            # The shift-register realization is exact, so products with a realized plant
            # keep one and certificates get their N-independent bound.
            real = _fir_realization(self.taps) if self.taps.shape[0] <= N else None
            return CausalBlockToeplitz(H, realization=real)
        if self.pre_actuated:
            return LinearOperator(((N + lead) * m, N * p),
                                  matvec=lambda x: self._block_correction(np.ravel(x)),
                                  rmatvec=lambda y: self._block_adjoint(np.ravel(y)),
                                  matmat=self._block_correction, rmatmat=self._block_adjoint,
                                  dtype=float)

        def adjoint(y):
            y = np.asarray(y, dtype=float)
            return self._block_adjoint(np.concatenate([np.zeros((lead * m,) + y.shape[1:]), y]))
        lin = LinearOperator((N * m, N * p), matvec=lambda x: self._block_correction(
            np.ravel(x)), rmatvec=lambda y: adjoint(np.ravel(y)),
            matmat=self._block_correction, rmatmat=adjoint, dtype=float)
        return MatrixFreeOperator(lin, blocks=(m, p))

    def operator(self):
        """``L``: an ``N x N`` :class:`Toeplitz` section (truncated, or ``lead = 0``), else
        the ``(N + lead) x N`` operator of the pre-actuated window (lazy).

        Matrix taps: a :class:`~liftedilc.operators.block.CausalBlockToeplitz` for
        ``lead = 0``, else lazy (rows and columns time-major, ``m`` and ``p`` channels).
        """
        if self.taps.ndim == 3:
            return self._block_operator()
        if not self.pre_actuated:
            T = Toeplitz(self.taps, self.lead, self.N)
            return as_causal(T) if self.lead == 0 else T
        n_in, taps = self.input_length, self.taps

        def rmatvec(x):
            x = np.asarray(x, dtype=float).ravel()
            # (L^T x)[i] = sum_j taps[j] x[i + j] (x is zero past the window): a
            # correlation, O(N log N) by FFT instead of a Python loop over N.
            xp = np.concatenate([x, np.zeros(taps.size)])
            return sig.correlate(xp, taps, mode="valid", method="auto")[: self.N]
        return LinearOperator((n_in, self.N), matvec=lambda x: self.correction(np.ravel(x)),
                              rmatvec=rmatvec, dtype=float)

    def to_dense(self) -> np.ndarray:
        """The dense matrix of :meth:`operator`."""
        if self.taps.ndim == 3:
            return linop(self.operator()).matmat(np.eye(self.N * self.channels[1]))
        L = np.zeros((self.input_length, self.N))
        off = 0 if self.pre_actuated else self.lead
        for j, t in enumerate(self.taps):
            # L[m, i] = taps[m + off - i]: diagonal m - i = j - off.
            k = j - off
            rows = np.arange(max(0, k), min(self.input_length, self.N + k))
            L[rows, rows - k] = t
        return L

    # -- the LearningLaw protocol --------------------------------------------------------
    def update(self, u, e) -> np.ndarray:
        """``u_{k+1} = u_k + L e_k`` on the input window (``input_length`` samples)."""
        u = as_vector(u, "u", length=self.input_length * self.channels[0])
        return u + self.correction(e)

    def trial_maps(self, G) -> LawMaps:
        """``T_e`` and ``T_u`` on a lifted plant that covers the input window.

        ``G`` must be ``input_length x input_length``: with the pre-actuated window the
        plant lifted over ``N + lead`` samples (``lift(system, N + lead)``), whose input
        starts ``lead`` samples before the error window; otherwise the ``N``-sample lift.

        Raises
        ------
        DimensionError
            When ``G`` does not cover the input window.
        """
        n_in = self.input_length
        shape = shape_of(G)
        (m, p) = self.channels
        if shape != (n_in * p, n_in * m):
            need = (f"the plant lifted over N + lead = {self.N} + {self.lead} = {n_in} samples "
                    f"(input u(-{self.lead}..{self.N - 1}), output samples "
                    f"{1 - self.lead}..{self.N}), e.g. lift(system, {n_in})"
                    if self.pre_actuated else f"the plant lifted over N = {self.N} samples")
            if (m, p) != (1, 1):
                need += f" with {p} outputs and {m} inputs"
            raise DimensionError(f"{self.window} FIR law with N={self.N}, lead={self.lead} "
                                 f"needs {need}; got a {shape[0]} x {shape[1]} operator")
        if not self.pre_actuated:
            L = self.operator()
            return LawMaps(error=identity_minus_product(G, L),
                           input=identity_minus_product(L, G), exact=True, incremental=True)
        return self._pre_actuated_maps(G)

    def _pre_actuated_maps(self, G) -> LawMaps:
        N, lead, n_in = self.N, self.lead, self.input_length
        (m, p) = self.channels
        if (m, p) == (1, 1):
            Gl = linop(G)
            # G_e: the last N rows of the extended-window plant (the error window); built
            # here as before the block laws, so that single-channel maps keep their bits.
            Ge = LinearOperator((N, n_in), matvec=lambda x: Gl.matvec(x)[lead:],
                                rmatvec=lambda y: Gl.rmatvec(
                                    np.concatenate([np.zeros(lead), y])), dtype=float)
        else:
            Ge = self.error_rows(G)
        L = self.operator()
        Gc = as_causal(G) if self.taps.ndim == 1 else None
        if Gc is not None:
            # Exact Toeplitz section: taps of 1 - g * l from offset -lead to N - 1.
            c = -sig.convolve(self.taps, Gc.column[:n_in], method="auto")[:n_in]
            c = np.concatenate([c, np.zeros(n_in - c.size)])
            c[lead] += 1.0
            Te = Toeplitz(c, lead, N)
        else:
            Te = linop(CausalToeplitz.identity(N * p)) - Ge @ L
        Tu = linop(CausalToeplitz.identity(n_in * m)) - L @ Ge
        return LawMaps(error=Te, input=Tu, exact=True, incremental=True)

    def record(self) -> dict:
        return {"family": "fir", "name": self.name, "N": self.N, "lead": self.lead,
                "window": self.window, "taps": self.taps.tolist()}


def _fir_realization(taps: np.ndarray) -> BlockRealization:
    """``x(t) = [e(t-1); ...; e(t-n+1)]``, ``Delta u(t) = L_0 e(t) + sum_k L_k e(t-k)``."""
    n, m, p = taps.shape
    s = p * (n - 1)
    A = np.eye(s, k=-p) if s else np.zeros((0, 0))
    B = np.eye(s, p) if s else np.zeros((0, p))
    C = np.concatenate(list(taps[1:]), axis=1) if s else np.zeros((m, 0))
    return BlockRealization(A, B, C, np.array(taps[0]))


def _block_taps(taps) -> np.ndarray:
    """Matrix taps ``(n, m, p)`` as a finite float array (a copy)."""
    T = np.array(taps, dtype=float)
    if min(T.shape) < 1:
        raise DimensionError(f"matrix taps must have shape (n, m, p) with n, m, p >= 1, got "
                             f"{T.shape}")
    check_finite(T, "taps")
    return T


__all__ = ["FIR_WINDOWS", "FIRLaw"]
