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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal as sig
from scipy.sparse.linalg import LinearOperator

from liftedilc._validate import as_int, as_vector, check_choice
from liftedilc.errors import DimensionError
from liftedilc.operators.toeplitz import CausalToeplitz, Toeplitz

from ._maps import as_causal, identity_minus_product, linop, shape_of
from .base import LawMaps

#: The input windows of an FIR law (see the module docs).
FIR_WINDOWS = ("pre-actuated", "truncated")


@dataclass(frozen=True)
class FIRLaw:
    """``u_{k+1} = u_k + L e_k`` with an FIR ``L`` of ``lead`` non-causal taps.

    Attributes
    ----------
    taps : ndarray
        ``taps[j] = l_{j - lead}``: lead taps first, then the causal ones.
    lead : int
        Number of non-causal taps (an advance of up to ``lead`` samples).
    N : int
        Samples of the lifted error window.
    window : str
        ``"pre-actuated"`` (input ``u(-lead .. N-1)``) or ``"truncated"`` (``u(0 .. N-1)``).
    label : str
        Name in tables and reports.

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
        taps = as_vector(self.taps, "taps").copy()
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
        return self.label or f"FIR L ({self.taps.size} taps, lead {self.lead}, {self.window})"

    realtime = None

    @property
    def pre_actuated(self) -> bool:
        return self.window == "pre-actuated" and self.lead > 0

    @property
    def input_length(self) -> int:
        """Samples of the feedforward window: ``N + lead`` pre-actuated, else ``N``."""
        return self.N + self.lead if self.pre_actuated else self.N

    # -- the learning operator -----------------------------------------------------------
    def correction(self, e) -> np.ndarray:
        """``Delta u = L e`` on the input window (``input_length`` samples)."""
        e = as_vector(e, "e", length=self.N)
        full = sig.convolve(self.taps, e, method="auto")  # index n <-> offset n - lead
        out = np.zeros(self.N + self.lead)
        out[: min(full.size, out.size)] = full[: out.size]
        return out if self.pre_actuated else out[self.lead: self.lead + self.N]

    def operator(self):
        """``L``: an ``N x N`` :class:`Toeplitz` section (truncated, or ``lead = 0``), else
        the ``(N + lead) x N`` operator of the pre-actuated window (lazy)."""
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
        u = as_vector(u, "u", length=self.input_length)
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
        if shape != (n_in, n_in):
            need = (f"the plant lifted over N + lead = {self.N} + {self.lead} = {n_in} samples "
                    f"(input u(-{self.lead}..{self.N - 1}), output samples "
                    f"{1 - self.lead}..{self.N}), e.g. lift(system, {n_in})"
                    if self.pre_actuated else f"the plant lifted over N = {self.N} samples")
            raise DimensionError(f"{self.window} FIR law with N={self.N}, lead={self.lead} "
                                 f"needs {need}; got a {shape[0]} x {shape[1]} operator")
        if not self.pre_actuated:
            L = self.operator()
            return LawMaps(error=identity_minus_product(G, L),
                           input=identity_minus_product(L, G), exact=True, incremental=True)
        return self._pre_actuated_maps(G)

    def _pre_actuated_maps(self, G) -> LawMaps:
        N, lead, n_in = self.N, self.lead, self.input_length
        Gl = linop(G)
        # G_e: the last N rows of the extended-window plant (the error window).
        Ge = LinearOperator((N, n_in), matvec=lambda x: Gl.matvec(x)[lead:],
                            rmatvec=lambda y: Gl.rmatvec(np.concatenate([np.zeros(lead), y])),
                            dtype=float)
        L = self.operator()
        Gc = as_causal(G)
        if Gc is not None:
            # Exact Toeplitz section: taps of 1 - g * l from offset -lead to N - 1.
            c = -sig.convolve(self.taps, Gc.column[:n_in], method="auto")[:n_in]
            c = np.concatenate([c, np.zeros(n_in - c.size)])
            c[lead] += 1.0
            Te = Toeplitz(c, lead, N)
        else:
            Te = linop(CausalToeplitz.identity(N)) - Ge @ L
        Tu = linop(CausalToeplitz.identity(n_in)) - L @ Ge
        return LawMaps(error=Te, input=Tu, exact=True, incremental=True)

    def record(self) -> dict:
        return {"family": "fir", "name": self.name, "N": self.N, "lead": self.lead,
                "window": self.window, "taps": self.taps.tolist()}


__all__ = ["FIR_WINDOWS", "FIRLaw"]
