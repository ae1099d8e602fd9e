r"""The Q-filtered law ``u_{k+1} = Q (u_k + L e_k)``, lifted exactly on its windows.

This is the law engineers run: the learning filter ``L`` (FIR, ``lead`` non-causal taps)
learns, and the Q-filter gives up learning where the model is not trusted (above its
bandwidth), at the price of a non-zero converged error (Bristow, Tharayil, Alleyne 2006,
IEEE Control Systems Magazine 26(3), "Q-filter"; Norrlöf and Gunnarsson 2002).

Windows (``docs/theory/lifting.md``): the lifted error ``e(0..N-1)`` holds samples
``1..N`` of the trial. The feedforward window starts ``lead`` samples earlier,
``u(-lead .. N-1)``, ``N_u = N + lead`` samples ("pre-actuated", the window on which the
lead taps act without truncation); ``Q`` acts on the **whole** input window (an
``N_u x N_u`` operator: a causal filter lifted over ``N_u`` samples, or the zero-phase
forward-backward filter ``F^T F`` with zero initial conditions, exactly what
``scipy.signal.filtfilt``-style code without padding computes). ``L`` maps the error
window into the input window (``N_u x N``), and the plant lifted over ``N_u`` samples has
the error window as its last ``N`` rows, ``G_e`` (``N x N_u``).

With ``e_k = r_e - G_e u_k`` (``r_e``: reference minus free response on the error window)

.. math::

    u_{k+1} = Q (I - L G_e) u_k + Q L r_e = T_u u_k + Q L r_e,

so the input-space map ``T_u = Q (I - L G_e)`` is the exact trial map. Its fixed point and
the converged error are

.. math::

    u_\infty = (I - T_u)^{-1} Q L r_e, \qquad
    e_\infty = \bigl(I - G_e (I - Q (I - L G_e))^{-1} Q L\bigr) r_e .

The error follows ``e_k - e_inf = -G_e T_u^k (u_0 - u_inf)``: with ``||T_u||_2 < 1`` the input
converges monotonically and the error to ``e_inf`` at the same rate (bounded by
``||G_e||``). For ``Q = I`` the error recursion closes, ``e_{k+1} = (I - G_e L) e_k`` (the
:class:`~liftedilc.laws.fir.FIRLaw`); for ``Q != I`` it does not (``G_e Q`` is not a function
of ``G_e``), so certify ``T_u``.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass

import control as ct
import numpy as np
from scipy.sparse.linalg import LinearOperator

from liftedilc._validate import as_int, as_vector
from liftedilc.errors import DimensionError, NumericalError, SystemTypeError
from liftedilc.lifting import discretize
from liftedilc.operators.base import as_operator
from liftedilc.operators.block import CausalBlockToeplitz
from liftedilc.operators.sections import ForwardBackward
from liftedilc.operators.toeplitz import CausalToeplitz

from ._maps import as_causal, as_causal_block, filter_record, lifted_filter, linop, shape_of
from ._qmap import QFilteredMap
from ._qmap_block import BlockQFilteredMap
from .base import LawMaps
from .fir import FIRLaw


def _lifted_filter(q) -> bool:
    """A Q given as an operator that is a lifted filter with what the structured map needs
    (:func:`~liftedilc.laws.filters.q_filter`'s): a causal Toeplitz ``F``, or ``F^T F``
    whose ``F`` has a realization (its trial-end term is then of low rank)."""
    if isinstance(q, ForwardBackward):
        return isinstance(q.forward, (CausalToeplitz, CausalBlockToeplitz)) and getattr(
            q.forward, "realization", None) is not None
    return isinstance(q, (CausalToeplitz, CausalBlockToeplitz))


def _q_operator(Q, n_in: int, dt: float | None, zero_phase: bool, m: int = 1):
    """``Q`` on the input window (``n_in`` samples, ``m`` channels), and its description."""
    if Q is None:
        return None, {"kind": "identity"}
    if isinstance(Q, (ct.StateSpace, ct.TransferFunction)):
        Qd = discretize(Q, dt=dt) if ct.isctime(Q, strict=True) else ct.ss(Q)
        F = lifted_filter(Qd, n_in)
        desc = {"kind": "zero-phase" if zero_phase else "causal", **filter_record(Qd)}
        # Zero phase: forward, then backward (time-reversed) filtering, zero initial
        # conditions: J F J F = F^T F, the operator q_filter(zero_phase=True) returns.
        return (ForwardBackward(F) if zero_phase else F), desc
    if zero_phase:
        raise SystemTypeError("zero_phase=True needs Q as a python-control system (the "
                              "forward filter F of Q = F^T F)")
    op = Q if isinstance(Q, LinearOperator) else as_operator(Q)
    if shape_of(op) != (n_in * m, n_in * m):
        raise DimensionError(f"Q must act on the whole input window ({n_in * m} x {n_in * m}: "
                             f"N + lead samples), got {shape_of(op)[0]} x {shape_of(op)[1]}")
    rec = getattr(op, "record_data", None)
    desc = {"kind": getattr(op, "kind", "linear_operator")}
    if callable(rec) and op.is_toeplitz:
        taps, lead = op.toeplitz_taps()
        desc.update({"taps": np.asarray(taps, float).tolist(), "lead": int(lead)})
    return op, desc


@dataclass(frozen=True)
class QFilteredLaw:
    """``u_{k+1} = Q (u_k + L e_k)`` on the pre-actuated input window (see module docs).

    Parameters
    ----------
    taps, lead :
        The learning filter ``L``: ``taps[j] = l_{j - lead}``.
    N : int
        Samples of the error window.
    Q : python-control system, operator, or None
        A discrete (or continuous, with ``dt``) filter lifted over the ``N + lead`` input
        samples; with ``zero_phase=True`` the forward-backward ``F^T F`` of that filter; or
        an ``(N + lead) x (N + lead)`` operator; ``None`` for no Q-filter.
    dt : float, optional
        Sample time for a continuous ``Q``.
    zero_phase : bool
    label : str

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc import lift
    >>> from liftedilc.laws.q_filtered import QFilteredLaw
    >>> G = lift(ct.tf([0.5], [1, -0.5], 1.0), 11)          # covers N + lead = 11 samples
    >>> law = QFilteredLaw([1.0, 0.0], lead=1, N=10, Q=ct.tf([0.5], [1, -0.5], 1.0))
    >>> maps = law.trial_maps(G)
    >>> bool(np.linalg.norm(maps.input.matmat(np.eye(11)), 2) < 1)
    True
    """

    taps: np.ndarray
    lead: int
    N: int
    Q: object = None
    _: KW_ONLY
    dt: float | None = None
    zero_phase: bool = False
    label: str = ""

    def __post_init__(self):
        fir = FIRLaw(self.taps, self.lead, self.N, "pre-actuated")
        object.__setattr__(self, "taps", fir.taps)
        object.__setattr__(self, "lead", fir.lead)
        object.__setattr__(self, "N", fir.N)
        q, desc = _q_operator(self.Q, self.N + fir.lead, self.dt, bool(self.zero_phase),
                              fir.channels[0])
        object.__setattr__(self, "_fir", fir)
        object.__setattr__(self, "_q", q)
        object.__setattr__(self, "_q_desc", desc)

    realtime = None

    @property
    def name(self) -> str:
        q = self._q_desc["kind"]
        return self.label or (f"Q-filtered FIR L ({self.taps.size} taps, lead {self.lead}), "
                              f"Q {q}")

    @property
    def input_length(self) -> int:
        return self.N + self.lead

    def q_operator(self):
        """``Q`` on the input window (``None`` for the identity)."""
        return self._q

    def _apply_q(self, x: np.ndarray) -> np.ndarray:
        return x if self._q is None else np.asarray(linop(self._q).matvec(x)).ravel()

    def update(self, u, e) -> np.ndarray:
        """``u_{k+1} = Q (u_k + L e_k)`` on the ``N + lead`` input samples."""
        u = as_vector(u, "u", length=self._fir.input_size)
        return self._apply_q(u + self._fir.correction(e))

    def _error_rows(self, G) -> LinearOperator:
        n_in, (m, p) = self.input_length, self._fir.channels
        if shape_of(G) != (n_in * p, n_in * m):
            raise DimensionError(
                f"the Q-filtered law with N={self.N}, lead={self.lead} needs the plant lifted "
                f"over N + lead = {n_in} samples (input u(-{self.lead}..{self.N - 1})), e.g. "
                f"lift(system, {n_in}); got {shape_of(G)[0]} x {shape_of(G)[1]}")
        return self._fir.error_rows(G)

    def trial_maps(self, G) -> LawMaps:
        """``T_u = Q (I - L G_e)`` (exact); the error map only when ``Q`` is the identity.

        With ``Q != I`` :attr:`LawMaps.error` is ``None``: the error recursion does not
        close (module docs), and ``incremental`` is False (the fixed point carries an
        offset, :meth:`fixed_point`).
        """
        if self._q is None:
            return self._fir.trial_maps(G)
        Ge = self._error_rows(G)
        structured = self._structured_map(G)
        if structured is not None:
            return LawMaps(error=None, input=structured, exact=True, incremental=False)
        L = linop(self._fir.operator())
        n_in = self._fir.input_size
        I_in = LinearOperator((n_in, n_in), matvec=lambda x: np.ravel(x),
                              rmatvec=lambda x: np.ravel(x), dtype=float)
        Tu = linop(self._q) @ (I_in - L @ Ge)
        return LawMaps(error=None, input=Tu, exact=True, incremental=False)

    def _structured_map(self, G):
        """The map as a :class:`~liftedilc.laws._qmap.QFilteredMap` (single channel) or a
        :class:`~liftedilc.laws._qmap_block.BlockQFilteredMap` (several channels): ``Q``
        a filter, ``G`` (block) causal Toeplitz; else None (lazy composition)."""
        if self._q_desc["kind"] not in ("causal", "zero-phase") and not _lifted_filter(
                self._q):
            return None
        if self._fir.channels == (1, 1):
            Gc = as_causal(G)
            return None if Gc is None else QFilteredMap(Gc, self._q, self.taps, self.lead)
        Gb = as_causal_block(G)
        F = self._q.forward if isinstance(self._q, ForwardBackward) else self._q
        if Gb is None or not isinstance(F, CausalBlockToeplitz):
            return None
        return BlockQFilteredMap(Gb, self._q, self.taps, self.lead)

    def fixed_point(self, G, r_e) -> tuple[np.ndarray, np.ndarray]:
        """``(u_inf, e_inf)`` for the error-window reference ``r_e`` (dense solve).

        Raises
        ------
        NumericalError
            When ``I - T_u`` is singular to working precision (``T_u`` has an eigenvalue
            at 1: no unique fixed point).
        """
        r_e = as_vector(r_e, "r_e", length=self._fir.error_size)
        Ge = self._error_rows(G)
        Tu = self.trial_maps(G).input
        n_in = self._fir.input_size
        A = np.eye(n_in) - linop(Tu).matmat(np.eye(n_in))
        b = self._apply_q(self._fir.correction(r_e))
        cond = np.linalg.cond(A)
        if not np.isfinite(cond) or cond > 1 / np.finfo(float).eps:
            raise NumericalError(f"I - T_u is singular to working precision (condition "
                                 f"number {cond:.3g}): the law has no unique fixed point")
        u_inf = np.linalg.solve(A, b)
        return u_inf, r_e - Ge.matvec(u_inf)

    def record(self) -> dict:
        return {"family": "q-filtered", "name": self.name, "N": self.N, "lead": self.lead,
                "taps": self.taps.tolist(), "Q": self._q_desc}


def q_filtered_map(taps, lead: int, F, g, N: int, *, zero_phase: bool = True,
                   delay: int = 0) -> QFilteredMap:
    """``T_u = Q (I - L G_e)`` of :class:`QFilteredLaw` from its numbers, as a structured
    operator (``certify`` proves it without a dense SVD at any ``N``).

    Parameters
    ----------
    taps : array_like
        The learning filter (``taps[j] = l_{j - lead}``).
    lead : int
        Its non-causal taps.
    F : python-control system
        The discrete forward filter (``Q = F^T F`` for ``zero_phase``, else ``Q = F``),
        lifted over ``N + lead`` samples as the law lifts it.
    g : array_like
        The plant's lifted impulse response (``g_k = h_{r+k}``), at least ``N + lead``
        samples.
    N : int
        Samples of the error window.
    zero_phase : bool
        ``Q = F^T F`` (default) or ``Q = F``.
    delay : int
        Samples of input delay (``g`` shifted by ``delay``).

    Returns
    -------
    QFilteredMap
        ``T_u`` on the ``N + lead`` input samples, with the structure ``certify`` uses.

    Raises
    ------
    DimensionError
        If ``g`` is shorter than ``N + lead - delay`` or ``taps`` is empty.
    ParameterError
        If ``lead``, ``delay`` is negative or ``N < 1``.
    SampleTimeError
        If ``F`` is continuous (it must be discrete).

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc import certify, lift
    >>> from liftedilc.laws.q_filtered import q_filtered_map
    >>> P = ct.tf([0.5], [1, -0.5], 1.0)
    >>> g = lift(P, 2001).column
    >>> T = q_filtered_map([0.2, 0.5], 1, ct.tf([0.5], [1, -0.5], 1.0), g, 2000)
    >>> certify(T).verdict
    'monotonic'
    """
    fir = FIRLaw(taps, lead, N, "pre-actuated")
    nu = N + fir.lead
    delay = as_int(delay, "delay", minimum=0)
    g = as_vector(g, "g")
    if g.size < nu - delay:
        raise DimensionError(f"g must hold at least N + lead - delay = {nu - delay} samples, "
                             f"got {g.size}")
    gd = np.concatenate([np.zeros(delay), g[:nu - delay]])
    Fd = discretize(F, dt=None) if ct.isctime(F, strict=True) else ct.ss(F)
    Fw = lifted_filter(Fd, nu)
    Q = ForwardBackward(Fw) if zero_phase else Fw
    return QFilteredMap(CausalToeplitz(gd), Q, fir.taps, fir.lead)


__all__ = ["QFilteredLaw", "q_filtered_map"]
