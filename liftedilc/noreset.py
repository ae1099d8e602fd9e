r"""Machines that do not reset: trials back to back, the state carried from trial to trial.

Every other trial map of the package assumes that each trial starts from the same state.
A spinning rotor does not: trial ``k + 1`` starts where trial ``k`` ended. The derivation is
in ``docs/theory/no-reset.md``; the notation is that of ``docs/theory/lifting.md``.

**The loop.** A discrete state-space system ``x(t+1) = A x(t) + B u(t) + B_w w(t)``,
``y(t) = C x(t)`` (no feedthrough from ``u``: the window convention ``u(0..) -> y(1..)``)
with everything that runs in real time closed (plant, inner feedback, observer): its state
``x`` is the whole real-time state. ``u`` is the learning input, ``w`` the exogenous inputs
(reference, disturbance) that the law does not choose.

**The trial.** A trial lasts the law's input window, ``N_u = input_length(law)`` samples of
machine time (``N_u = N + lead`` for a pre-actuated law: the first ``lead`` outputs are not
in the error window). With ``x_k`` the state at the start of trial ``k`` and the lifted
error window the last ``N`` outputs::

    y_k     = O x_k + G u_k + G_w w_k          (O: rows C A^i, i = N_u - N + 1 .. N_u)
    x_{k+1} = Phi x_k + Gamma u_k + Gamma_w w_k  (Phi = A^{N_u}, Gamma = [A^{N_u-1} B .. B])

``G`` is the law's lifted plant (the error rows of the ``N_u``-sample lift).

**The joint map.** The law ``u_{k+1} = Q u_k + B_L e_k`` (``B_L e = law.update(0, e)``, ``Q u
= law.update(u, 0)``; ``B_L = Q L`` for the Q-filtered law) with ``e_k = r - y_k`` gives, on
``z_k = (x_k, u_k)`` (input space)::

    z_{k+1} = M z_k + c_k,   M = [[Phi, Gamma], [-B_L O, T_u]],   T_u = law.trial_maps(G).input

and for an incremental law (``Q = I``: ``u_{k+1} - u_k = B_L e_k``) on ``z_k = (x_{k+1} - x_k,
e_k)`` (error space, no offset when ``r`` and ``w`` repeat every trial)::

    z_{k+1} = M z_k,   M = [[Phi, Gamma B_L], [-O, T_e]],   T_e = law.trial_maps(G).error

Both are ``[[Phi, X], [Y, T]]``: ``T`` is the reset map (the one :func:`liftedilc.certify`
certifies), ``X`` (``n x d``) and ``Y`` (``d x n``) have rank ``<= n`` (the state dimension).
They are formed once (``n`` matvecs of the law and ``N_u`` steps of an ``n x n``
recursion); ``M`` is applied with the reset map's own matvec. With the state fixed
(``x_k = x_0``: a reset) the recursion is ``T`` alone.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass, field

import control as ct
import numpy as np
from scipy.sparse.linalg import LinearOperator

from liftedilc._validate import as_int, as_vector
from liftedilc.errors import (
    DimensionError,
    InvalidChoiceError,
    NotSISOError,
    ParameterError,
    SystemTypeError,
)
from liftedilc.laws._maps import apply, linop
from liftedilc.laws.base import input_length, is_learning_law, realtime_filter
from liftedilc.lifting import lift
from liftedilc.loops import check_stable

#: Largest error window for which a law without an exposed learning operator has its
#: error-to-input map ``B_L`` formed column by column from ``law.update`` (error space).
DENSE_LAW_MAX_N = 5000

#: The two spaces of the joint recursion (module docs).
SPACES = ("error", "input")


def _powers_rows(A: np.ndarray, C: np.ndarray, first: int, count: int) -> np.ndarray:
    """Rows ``C A^i`` for ``i = first .. first + count - 1`` (``count x n``)."""
    n = A.shape[0]
    row = C.reshape(1, n).copy()
    for _ in range(first):
        row = row @ A
    out = np.empty((count, n))
    for i in range(count):
        out[i] = row
        row = row @ A
    return out


def _reach_columns(A: np.ndarray, B: np.ndarray, count: int) -> np.ndarray:
    """``Gamma = [A^{count-1} B, ..., A B, B]`` (``n x (count q)``, time-major columns)."""
    n, q = B.shape
    out = np.empty((n, count, q))
    col = B.copy()
    for j in range(count - 1, -1, -1):
        out[:, j, :] = col
        col = A @ col
    return out.reshape(n, count * q)


def _learning_operator(law, n_err: int, n_in: int) -> LinearOperator:
    """``B_L`` (error window to input window) with an adjoint (module docs)."""
    for name in ("operator", "L"):
        obj = getattr(law, name, None)
        obj = obj() if callable(obj) and name == "operator" else obj
        if obj is not None and hasattr(obj, "shape") and tuple(obj.shape) == (n_in, n_err):
            return linop(obj)
    if n_err > DENSE_LAW_MAX_N:
        raise InvalidChoiceError(
            f"law {law.name!r} exposes no learning operator (operator() or L) and its error "
            f"window N={n_err} exceeds DENSE_LAW_MAX_N={DENSE_LAW_MAX_N}: the error-space "
            "map needs B_L^T")
    zeros = np.zeros(n_in)
    cols = np.column_stack([np.asarray(law.update(zeros, e), float)
                            for e in np.eye(n_err)])
    return linop(cols)


@dataclass(frozen=True)
class NoResetModel:
    """The lifted back-to-back model of a law on a loop (module docs).

    Build it with :func:`noreset_model`. ``space`` says which joint state ``z`` is used:
    ``"error"`` (``z = (x_{k+1} - x_k, e_k)``) or ``"input"`` (``z = (x_k, u_k)``).

    Parameters
    ----------
    A, B, Bw, C : ndarray
        The discrete loop (``n`` states; ``Bw`` has one column per exogenous input).
    law : LearningLaw
        The single-channel law.
    N, n_in : int
        Error window and input window (the trial's machine length) in samples.
    G : LiftedOperator
        The law's plant: the ``n_in``-sample lift (its last ``N`` rows are the error window).
    T : operator
        The reset map (``law.trial_maps(G).error`` or ``.input``).
    space : str
        ``"error"`` or ``"input"``.
    Phi, X, Y, O, Gamma, Gamma_w : ndarray
        ``A^{n_in}``, the coupling blocks of ``M = [[Phi, X], [Y, T]]``, the free response on
        the error window, the input-to-final-state map and the exogenous one.
    dt : float
        Sample time of the loop (s).
    Gw : tuple of LiftedSystem
        ``n_in``-sample lifts of each exogenous input to the output.

    Examples
    --------
    ``M`` applied by the structured matvec agrees with the dense ``M``:

    >>> import control as ct, numpy as np
    >>> from liftedilc import p_type
    >>> from liftedilc.laws import ArimotoLaw
    >>> from liftedilc.noreset import noreset_model
    >>> loop = ct.ss([[0.5]], [[1.0, 0.5]], [[0.5]], [[0, 0]], 1.0)   # inputs [u, w]
    >>> m = noreset_model(loop, ArimotoLaw(p_type(1.0, 20)))
    >>> m.n, m.d, m.lead
    (1, 20, 0)
    >>> z = np.arange(21.0)
    >>> bool(np.allclose(m.matvec(z), m.to_dense() @ z))
    True
    >>> round(float(max(abs(np.linalg.eigvals(m.to_dense())))), 4)
    0.6689
    """

    A: np.ndarray
    B: np.ndarray
    Bw: np.ndarray
    C: np.ndarray
    law: object
    N: int
    n_in: int
    G: object
    T: object
    space: str
    Phi: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    O: np.ndarray  # noqa: E741 - the observability block of the docs
    Gamma: np.ndarray
    Gamma_w: np.ndarray
    _: KW_ONLY
    dt: float
    Gw: tuple = field(default=())

    @property
    def n(self) -> int:
        """State dimension of the loop."""
        return int(self.A.shape[0])

    @property
    def d(self) -> int:
        """Length of the reset part of ``z`` (``N`` in error space, ``n_in`` in input space)."""
        return int(self.X.shape[1])

    @property
    def lead(self) -> int:
        """Samples of the input window before the error window."""
        return self.n_in - self.N

    def matvec(self, z) -> np.ndarray:
        """``M z`` with the reset map's own matvec and the small blocks."""
        z = as_vector(z, "z", length=self.n + self.d)
        x, v = z[:self.n], z[self.n:]
        return np.concatenate([self.Phi @ x + self.X @ v, self.Y @ x + apply(self.T, v)])

    def rmatvec(self, z) -> np.ndarray:
        """``M^T z``."""
        z = as_vector(z, "z", length=self.n + self.d)
        x, v = z[:self.n], z[self.n:]
        return np.concatenate([self.Phi.T @ x + self.Y.T @ v,
                               self.X.T @ x + linop(self.T).rmatvec(v)])

    def operator(self) -> LinearOperator:
        """``M`` as a scipy ``LinearOperator``."""
        k = self.n + self.d
        return LinearOperator((k, k), matvec=lambda z: self.matvec(np.ravel(z)),
                              rmatvec=lambda z: self.rmatvec(np.ravel(z)), dtype=float)

    def to_dense(self) -> np.ndarray:
        """``M`` as a dense array (the reference for small N)."""
        Td = linop(self.T).matmat(np.eye(self.d))
        return np.block([[self.Phi, self.X], [self.Y, Td]])

    # -- signals --------------------------------------------------------------------------
    def exogenous(self, w) -> np.ndarray:
        """``w`` of one trial as an ``(n_in, q)`` array (``q`` exogenous inputs)."""
        q = self.Bw.shape[1]
        w = np.zeros((self.n_in, q)) if w is None else np.asarray(w, dtype=float)
        if w.ndim == 1 and q == 1:
            w = w[:, None]
        if w.shape != (self.n_in, q):
            raise DimensionError(f"the exogenous input of a trial must have shape "
                                 f"({self.n_in}, {q}) (input window x inputs), got {w.shape}")
        return w

    def trial(self, x0, u, w=None) -> tuple[np.ndarray, np.ndarray]:
        """``(y_k, x_{k+1})``: the error-window output and the state after the trial."""
        x0 = as_vector(x0, "x0", length=self.n)
        u = as_vector(u, "u", length=self.n_in)
        w = self.exogenous(w)
        y = self.O @ x0 + apply(self.G, u)[-self.N:] + self._free_w(w)
        x1 = self.Phi @ x0 + self.Gamma @ u + self.Gamma_w @ w.ravel()
        return y, x1

    def _free_w(self, w: np.ndarray) -> np.ndarray:
        """Error-window response to the exogenous input from a zero state."""
        out = np.zeros(self.N)
        for j, Gj in enumerate(self.Gw):
            if np.any(w[:, j]):
                out += Gj.matvec(w[:, j])[-self.N:]
        return out


def _loop_matrices(loop, input_index: int, output_index: int):
    if not isinstance(loop, (ct.StateSpace, ct.TransferFunction)):
        raise SystemTypeError(f"loop must be a python-control system, got {type(loop).__name__}")
    sys = ct.ss(loop)
    if ct.isctime(sys, strict=True):
        raise SystemTypeError("loop must be discrete (the real-time loop as it runs); "
                              "discretize it first (liftedilc.lifting.discretize)")
    if not 0 <= output_index < sys.noutputs or not 0 <= input_index < sys.ninputs:
        raise DimensionError(f"input {input_index} / output {output_index} out of range for a "
                             f"loop with {sys.ninputs} inputs and {sys.noutputs} outputs")
    A = np.asarray(sys.A, float)
    B_all = np.asarray(sys.B, float)
    C = np.asarray(sys.C, float)[output_index]
    D = np.asarray(sys.D, float)[output_index]
    if np.any(D != 0):
        raise ParameterError(f"the loop has a direct feedthrough to output {output_index} "
                             f"(D = {D.tolist()}): the window u(0..) -> y(1..) needs D = 0")
    others = [j for j in range(sys.ninputs) if j != input_index]
    return A, B_all[:, [input_index]], B_all[:, others], C, float(sys.dt)


def noreset_model(loop, law, *, input_index: int = 0, output_index: int = 0,
                  space: str | None = None, check: bool = True) -> NoResetModel:
    """The lifted no-reset model of ``law`` on the discrete ``loop`` (module docs).

    Parameters
    ----------
    loop : control.StateSpace
        Discrete, everything that runs in real time closed; input ``input_index`` is the
        learning input, the other inputs are exogenous (``w``), output ``output_index`` the
        measured one.
    law : LearningLaw
        Single-channel, no real-time part (its state would be part of the loop).
    space : {"error", "input"} or None
        ``None``: error space for an incremental law with an error map, else input space
        (the choice the scenario certificates make).
    check : bool
        Refuse an unstable loop (:class:`~liftedilc.errors.UnstableLoopError`).

    input_index, output_index : int
        The learning input and the measured output of ``loop``.

    Returns
    -------
    NoResetModel
        The joint recursion ``z_{k+1} = M z_k + c_k``.

    Raises
    ------
    SystemTypeError, DimensionError, ParameterError, InvalidChoiceError
        A continuous loop, wrong indices, feedthrough, a law with a real-time part or the
        wrong space.
    NotSISOError
        If the law has more than one channel.
    UnstableLoopError
        If ``check`` and the loop is unstable.

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc import p_type
    >>> from liftedilc.laws import ArimotoLaw
    >>> loop = ct.ss([[0.9]], [[1.0]], [[0.5]], 0, 1.0)
    >>> m = noreset_model(loop, ArimotoLaw(p_type(1.0, 20)))
    >>> m.space, m.Phi.shape, m.X.shape, m.Y.shape
    ('error', (1, 1), (1, 20), (20, 1))
    >>> round(float(m.Phi[0, 0]), 6)          # 0.9^20
    0.121577
    """
    if not is_learning_law(law):
        raise SystemTypeError(f"law must be a learning law, got {type(law).__name__}")
    if realtime_filter(law) is not None:
        raise InvalidChoiceError(f"law {law.name!r} has a real-time part: close it into the "
                                 "loop (its state is part of x) and give the offline law")
    A, B, Bw, C, dt = _loop_matrices(loop, input_index, output_index)
    n = A.shape[0]
    if check and n:
        check_stable(np.linalg.eigvals(A), dt=dt, what="loop of the no-reset model")
    N, n_in = as_int(law.N, "law.N", minimum=1), input_length(law)
    sys_u = ct.ss(A, B, C.reshape(1, n), 0.0, dt)
    G = lift(sys_u, n_in, shift=1)
    if tuple(getattr(law, "channels", (1, 1))) != (1, 1):
        raise NotSISOError(f"the no-reset model is single-channel; law {law.name!r} has "
                           f"channels {law.channels}")
    maps = law.trial_maps(G)
    if space is None:
        space = "error" if maps.incremental and maps.error is not None else "input"
    if space not in SPACES:
        raise InvalidChoiceError(f"space must be one of {SPACES}, got {space!r}")
    O = _powers_rows(A, C, n_in - N + 1, N)  # noqa: E741
    Gamma = _reach_columns(A, B, n_in)
    Gamma_w = _reach_columns(A, Bw, n_in) if Bw.shape[1] else np.zeros((n, 0))
    Phi = np.linalg.matrix_power(A, n_in) if n else np.zeros((0, 0))
    if space == "error":
        if not maps.incremental or maps.error is None:
            raise InvalidChoiceError(f"law {law.name!r} is not incremental: its no-reset map "
                                     "is in input space (space='input')")
        BL = _learning_operator(law, N, n_in)
        X = np.vstack([BL.rmatvec(g) for g in Gamma]) if n else np.zeros((0, N))
        Y, T = -O, maps.error
    else:
        if maps.input is None:
            raise InvalidChoiceError(f"law {law.name!r} has no input-space trial map")
        zeros = np.zeros(n_in)
        Y = -np.column_stack([np.asarray(law.update(zeros, o), float) for o in O.T]) \
            if n else np.zeros((n_in, 0))
        X, T = Gamma, maps.input
    Gw = tuple(lift(ct.ss(A, Bw[:, [j]], C.reshape(1, n), 0.0, dt), n_in, shift=1)
               for j in range(Bw.shape[1]))
    return NoResetModel(A=A, B=B, Bw=Bw, C=C, law=law, N=N, n_in=n_in, G=G, T=T,
                        space=space, Phi=Phi, X=X, Y=Y, O=O, Gamma=Gamma, Gamma_w=Gamma_w,
                        dt=dt, Gw=Gw)


@dataclass(frozen=True)
class NoResetHistory:
    """Trials back to back: errors ``e_k`` (``(K+1, N)``), inputs ``u_k`` and start states.

    Returned by :func:`simulate_noreset`.

    Parameters
    ----------
    errors : ndarray, shape (K+1, N)
        ``e_k = r - y_k`` on the error window.
    inputs : ndarray, shape (K+1, n_in)
        The learning input applied in trial ``k``.
    states : ndarray, shape (K+1, n)
        The loop state at the start of trial ``k``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.noreset import NoResetHistory
    >>> h = NoResetHistory(np.array([[3.0, 4.0]]), np.zeros((1, 2)), np.zeros((1, 1)))
    >>> h.norms(), np.round(h.rms(), 6)
    (array([5.]), array([3.535534]))
    """

    errors: np.ndarray
    inputs: np.ndarray
    states: np.ndarray

    def norms(self) -> np.ndarray:
        """``||e_k||_2`` per trial."""
        return np.linalg.norm(self.errors, axis=1)

    def rms(self) -> np.ndarray:
        """RMS error per trial."""
        return self.norms() / np.sqrt(self.errors.shape[1])


def simulate_noreset(model: NoResetModel, r=None, exogenous=None, trials: int = 30, *,
                     x0=None, u0=None, reset: bool = False, learn: bool = True
                     ) -> NoResetHistory:
    """Trials ``0..trials`` back to back by the lifted model (or reset, for comparison).

    Parameters
    ----------
    model : NoResetModel
        From :func:`noreset_model`.
    r : array_like (N,) or None
        Reference on the error window (zero by default); ``e_k = r - y_k``.
    exogenous : callable ``w(k)`` -> ``(n_in, q)`` array, array, or None
        The exogenous inputs of trial ``k`` (the same every trial when an array).
    x0, u0 : array_like, optional
        State at the start of trial 0 and its input (zeros).
    reset : bool
        Start every trial from ``x0`` (the reset model) instead of the previous end state.
    learn : bool
        ``False``: keep ``u = u0`` (feedback only).

    Returns
    -------
    NoResetHistory
        Errors, inputs and start states of trials ``0..trials``.

    Raises
    ------
    ParameterError
        If ``trials`` is negative.
    DimensionError
        If ``r``, ``x0``, ``u0`` or an exogenous input has the wrong shape.

    Examples
    --------
    Back to back the error still converges here, but not as with a reset:

    >>> import control as ct, numpy as np
    >>> from liftedilc import p_type
    >>> from liftedilc.laws import ArimotoLaw
    >>> from liftedilc.noreset import noreset_model
    >>> loop = ct.ss([[0.5]], [[1.0, 0.5]], [[0.5]], [[0, 0]], 1.0)   # inputs [u, w]
    >>> m = noreset_model(loop, ArimotoLaw(p_type(1.0, 20)))
    >>> from liftedilc.noreset import simulate_noreset
    >>> back = simulate_noreset(m, np.ones(20), None, 40)
    >>> reset = simulate_noreset(m, np.ones(20), None, 40, reset=True)
    >>> bool(back.norms()[-1] < 1e-6), bool(np.allclose(back.norms(), reset.norms()))
    (True, False)
    """
    K = as_int(trials, "trials", minimum=0)
    r = np.zeros(model.N) if r is None else as_vector(r, "r", length=model.N)
    x = np.zeros(model.n) if x0 is None else as_vector(x0, "x0", length=model.n)
    start = x.copy()
    u = np.zeros(model.n_in) if u0 is None else as_vector(u0, "u0", length=model.n_in)
    E, U, X = np.empty((K + 1, model.N)), np.empty((K + 1, model.n_in)), np.empty((K + 1, model.n))
    for k in range(K + 1):
        w = exogenous(k) if callable(exogenous) else exogenous
        y, x_next = model.trial(x, u, w)
        E[k], U[k], X[k] = r - y, u, x
        if learn:
            u = np.asarray(model.law.update(u, E[k]), float)
        x = start if reset else x_next
    return NoResetHistory(errors=E, inputs=U, states=X)


__all__ = ["DENSE_LAW_MAX_N", "SPACES", "NoResetModel", "noreset_model", "NoResetHistory",
           "simulate_noreset"]
