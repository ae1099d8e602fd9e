r"""Repetitive control, lifted exactly over one period (``docs/theory/no-reset.md``).

The causal repetitive law runs in real time, without trials and without reset::

    u(t) = Q[s](t),   s(t) = u(t - N) + (L e)(t - N),   (L e)(t) = sum_j l_j e(t - j),

with ``L`` an FIR filter of ``lead`` non-causal taps (``taps[j] = l_{j - lead}``, the
convention of :class:`~liftedilc.laws.fir.FIRLaw`): its most advanced tap reads
``e(t - N + lead)``, an error of the *current* period when ``t`` is in the last ``lead``
samples of it. ``Q`` is a causal filter (its state runs on, never reset); ``e = r - y``.

**The lifting.** Period ``k`` is the samples ``kN .. kN + N - 1``; at its start the state is
``sigma = (x, q, h)`` (the loop, the Q-filter, the last ``lag`` errors) and the buffer
``P`` (``N`` values): ``P(m)`` is the part of ``s(kN + m)`` known before the period starts.
Within the period (local ``m``)::

    e = -O x - G0 u (+ the exogenous response),       G0: u -> y with y(m) = C x(m)
    s = P + A_f e                                      A_f: e(0..lead-1) -> s(N-lead..N-1)
    u = Q s + O_q q
    P' = u + (L e with the history h in front),  h' = e(N - lag .. N - 1)
    x' = A^N x + Gamma u,  q' = A_q^N q + Gamma_q s

``G0 Q A_f`` maps the first ``lead`` errors into rows after ``N - lead``, so with
``N >= 2 lead`` the implicit equation ``e = b - G0 Q A_f e`` is solved exactly by one
substitution. The period map ``(sigma, P) -> (sigma', P')`` is the joint map
``M = [[Phi, X], [Y, T]]`` of :mod:`liftedilc.noreset` with ``T`` the buffer-to-buffer map
(the "reset" part), certified by
:func:`~liftedilc.certification.noreset.certify_noreset` (``model_name="repetitive"``).
The blocks are formed densely (``N + n_sigma`` period evaluations, each ``O(N log N)``):
periods up to :data:`REPETITIVE_MAX_N` samples.

**N -> infinity.** For every ``N`` the law is stable when the loop is and
``sup_w |Q (1 - G L)| < 1`` (Hara, Yamamoto, Omata & Nakano 1988, IEEE TAC 33(7): the
small-gain condition of the internal-model loop ``Q z^-N``), the robust condition of the
Q-filtered ILC law with ``G`` the loop's frequency response; the finite-period
certificate is the exact statement for one ``N``.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass

import control as ct
import numpy as np
from scipy.sparse.linalg import LinearOperator

from liftedilc._validate import as_int, as_vector
from liftedilc.errors import DimensionError, NonFiniteError, ParameterError, SystemTypeError
from liftedilc.lifting import lift
from liftedilc.loops import check_stable
from liftedilc.noreset import _loop_matrices, _powers_rows, _reach_columns
from liftedilc.operators.frequency import fir_frequency_response, frequency_response

#: Longest period whose blocks are formed densely.
REPETITIVE_MAX_N = 4000


def _filter_matrices(Q, dt: float):
    if Q is None:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), 1.0
    if not isinstance(Q, (ct.StateSpace, ct.TransferFunction)):
        raise SystemTypeError(f"Q must be a discrete python-control system or None, got "
                              f"{type(Q).__name__}")
    Qs = ct.ss(Q)
    if ct.isctime(Qs, strict=True) or not np.isclose(float(Qs.dt), dt):
        raise SystemTypeError(f"Q must be discrete at the loop's dt = {dt} (a causal filter; "
                              "a zero-phase Q cannot run in repetitive control)")
    return (np.asarray(Qs.A, float), np.asarray(Qs.B, float), np.asarray(Qs.C, float),
            float(np.asarray(Qs.D, float)[0, 0]))


@dataclass(frozen=True)
class RepetitiveModel:
    """The period map of a repetitive law on a loop (module docs).

    ``n`` counts ``sigma = (x, q, h)``; ``d = N`` the buffer. ``Phi, X, Y`` and the dense
    ``T`` are the blocks of ``M``; :meth:`period` evaluates the map with exogenous input.

    Build it with :func:`repetitive_model`; the fields are that function's results.

    Parameters
    ----------
    A, B, Bw, C : ndarray
        The discrete loop (``Bw``: one column per exogenous input).
    taps : ndarray
        The FIR ``L`` (``taps[j] = l_{j - lead}``).
    lead : int
        Non-causal taps of ``L``.
    N : int
        Period (samples).
    Qm : tuple
        ``(A_q, B_q, C_q, D_q)`` of the Q-filter (empty state and ``D_q = 1`` without one).
    dt : float
        Sample time (s).
    Phi, X, Y, T : ndarray
        The blocks of ``M = [[Phi, X], [Y, T]]`` (``T``: buffer to buffer, ``N x N``).
    _ops : dict
        The lifted pieces :meth:`period` uses (internal).
    space : str
        ``"repetitive"`` (the name the no-reset certificate records).

    Examples
    --------
    The lifted period map and the sample-by-sample run agree:

    >>> import control as ct, numpy as np
    >>> loop = ct.ss([[0.5]], [[1.0, 1.0]], [[0.5]], [[0, 0]], 1.0)   # inputs [u, w]
    >>> from liftedilc.repetitive import repetitive_model, simulate_repetitive_time_domain
    >>> rc = repetitive_model(loop, [1.0, -0.5], lead=1, N=10)  # L = G^-1 / 2
    >>> E = rc.simulate(30, lambda k: np.ones((10, 1)))
    >>> e = simulate_repetitive_time_domain(loop, [1.0, -0.5], 1, 10, 310,
    ...                                     exogenous=np.ones((310, 1)))
    >>> bool(np.allclose(E.ravel(), e, rtol=0, atol=1e-12))
    True
    >>> round(float(max(abs(np.linalg.eigvals(rc.to_dense())))), 6)
    0.5
    """

    A: np.ndarray
    B: np.ndarray
    Bw: np.ndarray
    C: np.ndarray
    taps: np.ndarray
    lead: int
    N: int
    Qm: tuple
    _: KW_ONLY
    dt: float
    Phi: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    T: np.ndarray
    _ops: dict
    space: str = "repetitive"

    @property
    def n(self) -> int:
        return int(self.Phi.shape[0])

    @property
    def d(self) -> int:
        return int(self.N)

    @property
    def n_in(self) -> int:
        return int(self.N)

    @property
    def lag(self) -> int:
        return int(self.taps.size - 1 - self.lead)

    def period(self, sigma, P, w=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(sigma', P', e)``: one period from ``(sigma, P)`` with exogenous ``w``."""
        o = self._ops
        nx, nq = self.A.shape[0], self.Qm[0].shape[0]
        x, q, h = sigma[:nx], sigma[nx:nx + nq], sigma[nx + nq:]
        N, lead, lag = self.N, self.lead, self.lag
        Qop = o["Q"]
        free = o["Oq"] @ q if nq else np.zeros(N)
        b = -o["O0"] @ x - o["G0"].matvec(Qop.matvec(P) + free)
        if w is not None:
            b = b - o["Gw"](w)
        e = b.copy()
        if lead:
            corr = np.zeros(N)
            corr[N - lead:] = np.convolve(self.taps[:lead], b[:lead])[:lead]
            e = b - o["G0"].matvec(Qop.matvec(corr))
        s = P.copy()
        if lead:
            s[N - lead:] += np.convolve(self.taps[:lead], e[:lead])[:lead]
        u = Qop.matvec(s) + free
        full = np.convolve(self.taps, np.concatenate([h, e]))
        P_next = u + full[lag + lead: lag + lead + N]
        x_next = o["AN"] @ x + o["Gamma"] @ u
        if w is not None:
            x_next = x_next + o["Gamma_w"](w)
        q_next = o["AqN"] @ q + o["Gamma_q"] @ s if nq else np.zeros(0)
        h_next = e[N - lag:] if lag else np.zeros(0)
        return np.concatenate([x_next, q_next, h_next]), P_next, e

    def matvec(self, z) -> np.ndarray:
        z = as_vector(z, "z", length=self.n + self.d)
        return np.concatenate([self.Phi @ z[:self.n] + self.X @ z[self.n:],
                               self.Y @ z[:self.n] + self.T @ z[self.n:]])

    def rmatvec(self, z) -> np.ndarray:
        z = as_vector(z, "z", length=self.n + self.d)
        return np.concatenate([self.Phi.T @ z[:self.n] + self.Y.T @ z[self.n:],
                               self.X.T @ z[:self.n] + self.T.T @ z[self.n:]])

    def operator(self) -> LinearOperator:
        k = self.n + self.d
        return LinearOperator((k, k), matvec=lambda z: self.matvec(np.ravel(z)),
                              rmatvec=lambda z: self.rmatvec(np.ravel(z)), dtype=float)

    def to_dense(self) -> np.ndarray:
        return np.block([[self.Phi, self.X], [self.Y, self.T]])

    def simulate(self, periods: int, exogenous=None) -> np.ndarray:
        """Errors ``e(kN .. kN + N - 1)`` of periods ``0..periods`` from rest, shape
        ``(periods + 1, N)``; ``exogenous(k)``: the ``(N, q)`` inputs of period ``k``."""
        K = as_int(periods, "periods", minimum=0)
        sigma, P = np.zeros(self.n), np.zeros(self.N)
        E = np.empty((K + 1, self.N))
        for k in range(K + 1):
            w = None if exogenous is None else np.asarray(exogenous(k), float)
            sigma, P, E[k] = self.period(sigma, P, w)
        return E


def repetitive_model(loop, taps, lead: int, N: int, *, Q=None, input_index: int = 0,
                     output_index: int = 0, check: bool = True) -> RepetitiveModel:
    """Lift the repetitive law ``u(t) = Q[u(t - N) + (L e)(t - N)]`` exactly (module docs).

    Parameters
    ----------
    loop : control.StateSpace
        Discrete loop (as for :func:`liftedilc.noreset.noreset_model`).
    taps : array_like
        The FIR ``L`` (``taps[j] = l_{j - lead}``).
    lead : int
        Non-causal taps of ``L`` (``0 <= lead < len(taps)``).
    N : int
        Period in samples (``N >= 2 lead`` and ``N >= taps - lead``).
    Q : discrete python-control system or None
        Causal Q-filter at the loop's ``dt`` (``None``: none).
    input_index, output_index : int
        The learning input and the measured output of ``loop``; the other inputs are
        exogenous.
    check : bool
        Refuse an unstable loop.

    Returns
    -------
    RepetitiveModel
        The period map with its dense blocks.

    Raises
    ------
    SystemTypeError
        If ``loop`` is not a discrete python-control system, or ``Q`` is not a discrete
        system at the loop's ``dt``.
    ParameterError
        If ``lead`` is negative or not below the number of taps, ``N < 1``, or the loop
        has a direct feedthrough.
    DimensionError
        If ``N`` is below ``2 lead`` or ``lag + 1``, above :data:`REPETITIVE_MAX_N`, or
        the indices are out of range.
    UnstableLoopError
        If ``check`` and the loop is unstable.

    Examples
    --------
    >>> import control as ct
    >>> loop = ct.ss([[0.5]], [[1.0]], [[0.5]], 0, 1.0)
    >>> rc = repetitive_model(loop, [0.2, 0.8], lead=1, N=10)
    >>> rc.n, rc.d, rc.lag    # sigma = x (no Q state, no past error); the buffer
    (1, 10, 0)
    """
    A, B, Bw, C, dt = _loop_matrices(loop, input_index, output_index)
    taps = as_vector(taps, "taps")
    lead = as_int(lead, "lead", minimum=0)
    N = as_int(N, "N", minimum=1)
    if lead >= taps.size:
        raise ParameterError(f"lead = {lead} needs more than {lead} taps")
    lag = taps.size - 1 - lead
    if N < 2 * lead or N < lag + 1:
        raise DimensionError(f"the period N = {N} must be at least 2 lead = {2 * lead} and "
                             f"lag + 1 = {lag + 1} samples")
    if N > REPETITIVE_MAX_N:
        raise DimensionError(f"N = {N} > REPETITIVE_MAX_N = {REPETITIVE_MAX_N} (dense blocks)")
    if check and A.shape[0]:
        check_stable(np.linalg.eigvals(A), dt=dt, what="loop of the repetitive model")
    Qm = _filter_matrices(Q, dt)
    n = A.shape[0]
    Cr = C.reshape(1, n)
    G0 = lift(ct.ss(A, B, Cr, 0.0, dt), N, shift=0).as_causal()
    Aq, Bq, Cq, Dq = Qm
    nq = Aq.shape[0]
    Qop = lift(ct.ss(Aq, Bq, Cq, Dq, dt) if nq else ct.ss([], [], [], Dq, dt), N,
               shift=0).as_causal()
    Gw_ops = [lift(ct.ss(A, Bw[:, [j]], Cr, 0.0, dt), N, shift=0).as_causal()
              for j in range(Bw.shape[1])]
    Gw_cols = _reach_columns(A, Bw, N) if Bw.shape[1] else np.zeros((n, 0))
    ops = {"G0": G0, "Q": Qop, "O0": _powers_rows(A, C, 0, N) if n else np.zeros((N, 0)),
           "AN": np.linalg.matrix_power(A, N) if n else np.zeros((0, 0)),
           "Gamma": _reach_columns(A, B, N) if n else np.zeros((0, N)),
           "Oq": _powers_rows(Aq, Cq, 0, N) if nq else np.zeros((N, 0)),
           "AqN": np.linalg.matrix_power(Aq, N) if nq else np.zeros((0, 0)),
           "Gamma_q": _reach_columns(Aq, Bq, N) if nq else np.zeros((0, N)),
           "Gw": lambda w: sum(g.matvec(np.asarray(w)[:, j]) for j, g in enumerate(Gw_ops)),
           "Gamma_w": lambda w: Gw_cols @ np.asarray(w, float).ravel()}
    ns = n + nq + lag
    shell = RepetitiveModel(A, B, Bw, C, taps, lead, N, Qm, dt=dt, Phi=np.zeros((ns, ns)),
                            X=np.zeros((ns, N)), Y=np.zeros((N, ns)), T=np.zeros((N, N)), _ops=ops)
    cols_s = [shell.period(e, np.zeros(N)) for e in np.eye(ns)]
    cols_p = [shell.period(np.zeros(ns), e) for e in np.eye(N)]
    Phi = np.column_stack([c[0] for c in cols_s]) if ns else np.zeros((0, 0))
    Y = np.column_stack([c[1] for c in cols_s]) if ns else np.zeros((N, 0))
    X = np.column_stack([c[0] for c in cols_p]) if ns else np.zeros((0, N))
    T = np.column_stack([c[1] for c in cols_p])
    return RepetitiveModel(A, B, Bw, C, taps, lead, N, Qm, dt=dt, Phi=Phi, X=X, Y=Y, T=T, _ops=ops)


def simulate_repetitive_time_domain(loop, taps, lead: int, N: int, samples: int, *, Q=None,
                                    exogenous=None, input_index: int = 0,
                                    output_index: int = 0) -> np.ndarray:
    """The repetitive law sample by sample (the reference of the lifting's tests).

    Returns ``e(0 .. samples - 1)``; ``exogenous``: a ``(samples, q)`` array.

    Parameters
    ----------
    loop : control.StateSpace
        Discrete loop (as for :func:`repetitive_model`).
    taps : array_like
        The FIR ``L`` (``taps[j] = l_{j - lead}``).
    lead : int
        Non-causal taps of ``L``.
    N : int
        Period in samples.
    samples : int
        Samples to run from rest.
    Q : discrete python-control system or None
        Causal Q-filter at the loop's ``dt``.
    exogenous : array_like, shape (samples, q), optional
        The exogenous inputs (zero by default).
    input_index, output_index : int
        The learning input and the measured output of ``loop``.

    Returns
    -------
    ndarray, shape (samples,)
        The error ``e(t) = -y(t)`` (zero reference).

    Raises
    ------
    SystemTypeError, ParameterError, DimensionError
        As in :func:`repetitive_model` (the loop, ``Q``); ``samples`` or ``N`` below 1,
        ``lead`` negative or not below ``len(taps)``, ``N < lead``, or ``exogenous`` not of
        shape ``(samples, q)``.
    NonFiniteError
        For non-finite exogenous values.

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> loop = ct.ss([[0.5]], [[1.0, 1.0]], [[0.5]], [[0, 0]], 1.0)   # inputs [u, w]
    >>> from liftedilc.repetitive import simulate_repetitive_time_domain
    >>> e = simulate_repetitive_time_domain(loop, [1.0, -0.5], 1, 10, 300,
    ...                                     exogenous=np.ones((300, 1)))
    >>> e.shape, bool(abs(e[-10:]).max() < 1e-6)
    ((300,), True)
    """
    A, B, Bw, C, dt = _loop_matrices(loop, input_index, output_index)
    taps = as_vector(taps, "taps")
    Aq, Bq, Cq, Dq = _filter_matrices(Q, dt)
    n_t = as_int(samples, "samples", minimum=1)
    lead = as_int(lead, "lead", minimum=0)
    N = as_int(N, "N", minimum=1)
    if lead >= taps.size:
        raise ParameterError(f"lead = {lead} needs more than {lead} taps (got {taps.size}): "
                             "taps[lead] is the tap at the current sample")
    if N < lead:
        # A tap l_{-m} with m > N would need e(t - N + m), a sample after t: it cannot run.
        raise DimensionError(f"the period N = {N} must be at least lead = {lead}: the law "
                             "reads the error lead samples ahead in the previous period")
    q_w = Bw.shape[1]
    if exogenous is None:
        w = np.zeros((n_t, q_w))
    else:
        w = np.asarray(exogenous, float)
        if w.ndim == 1 and q_w == 1:
            w = w[:, None]
        if w.shape != (n_t, q_w):
            raise DimensionError(f"exogenous must have shape ({n_t}, {q_w}) (samples x "
                                 f"exogenous inputs of the loop), got {w.shape}")
        if not np.all(np.isfinite(w)):
            raise NonFiniteError("exogenous has non-finite values")
    x, q = np.zeros(A.shape[0]), np.zeros(Aq.shape[0])
    u, e = np.zeros(n_t), np.zeros(n_t)
    for t in range(n_t):
        e[t] = -float(C @ x)
        s = u[t - N] if t >= N else 0.0
        for j in range(taps.size):               # l_{j - lead} e(t - N - (j - lead))
            i = t - N - (j - lead)
            if 0 <= i <= t:
                s += taps[j] * e[i]
        u[t] = float((Cq @ q).item()) + Dq * s if Aq.size else Dq * s
        if Aq.size:
            q = Aq @ q + Bq[:, 0] * s
        x = A @ x + B[:, 0] * u[t] + Bw @ w[t]
    return e


def frequency_condition(loop, taps, lead: int, *, Q=None, points: int = 2**14,
                        input_index: int = 0, output_index: int = 0) -> tuple[float, float]:
    """``(max_w |Q (1 - G L)|, argmax)`` on a uniform grid of ``points`` (an estimate).

    The rigorous bound between grid points is :func:`liftedilc.robust.robust_condition`.

    Parameters
    ----------
    loop : control.StateSpace
        Discrete loop; ``G`` is its response from input ``input_index`` to output
        ``output_index``.
    taps : array_like
        The FIR ``L`` (``taps[j] = l_{j - lead}``).
    lead : int
        Non-causal taps of ``L``.
    Q : discrete python-control system or None
        Causal Q-filter (``None``: ``Q = 1``).
    points : int
        Grid points on ``[0, pi]`` (normalized frequency, rad/sample).
    input_index, output_index : int
        The learning input and the measured output.

    Returns
    -------
    peak : float
        The largest ``|Q (1 - G L)|`` on the grid (below 1: the law is stable for
        every period, by the small-gain condition of the module docs).
    omega : float
        Where it occurs, in rad/s (grid frequency divided by ``dt``).

    Raises
    ------
    SystemTypeError, ParameterError, DimensionError
        A continuous loop, a feedthrough, wrong indices or ``points < 2``.

    Examples
    --------
    With ``L = G^-1 / 2`` the loop is ``1 - G L = 1/2`` at every frequency:

    >>> import control as ct, numpy as np
    >>> loop = ct.ss([[0.5]], [[1.0, 1.0]], [[0.5]], [[0, 0]], 1.0)   # inputs [u, w]
    >>> from liftedilc.repetitive import frequency_condition
    >>> peak, omega = frequency_condition(loop, [1.0, -0.5], 1)
    >>> round(peak, 12)
    0.5
    """
    A, B, _, C, dt = _loop_matrices(loop, input_index, output_index)
    taps = as_vector(taps, "taps")
    om = np.linspace(0.0, np.pi, as_int(points, "points", minimum=2))
    # The one frequency-response module; Q is checked as repetitive_model checks it (a
    # continuous Q would otherwise be evaluated at z = e^jw as if it were discrete).
    Aq, Bq, Cq, Dq = _filter_matrices(Q, dt)
    G = (frequency_response(ct.ss(A, B, C, 0.0, dt), om) if A.shape[0]
         else np.zeros(om.shape, complex))
    Lz = fir_frequency_response(taps, lead, om)
    Qz = frequency_response(ct.ss(Aq, Bq, Cq, Dq, dt), om) if Q is not None else 1.0
    mag = np.abs(Qz * (1 - G * Lz))
    i = int(np.argmax(mag))
    return float(mag[i]), float(om[i] / dt)


__all__ = ["REPETITIVE_MAX_N", "RepetitiveModel", "repetitive_model",
           "simulate_repetitive_time_domain", "frequency_condition"]
