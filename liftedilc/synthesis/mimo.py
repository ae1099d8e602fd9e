r"""MIMO FIR learning-filter synthesis: ``min sup_w sigma_max(Q (I - G L))``.

For a ``p x m`` plant (time-major lifting, ``docs/theory/mimo.md``) the learning filter is
an ``m x p`` FIR with ``lead`` non-causal and ``causal_taps`` causal matrix taps,

.. math::

    L(z) = \sum_{k=-\mathrm{lead}}^{\mathrm{causal\_taps}-1} L_k z^{-k}, \qquad
    \texttt{taps[j]} = L_{j - \mathrm{lead}} \in \mathbb{R}^{m \times p},

the same convention as :class:`~liftedilc.laws.fir.FIRLaw` with matrix taps. On the
pre-actuated window the error map ``I - G_e L`` is an exact section of the block Laurent
operator with symbol ``I - G(e^{jw}) L(e^{jw})``, so (``docs/theory/mimo-laws.md``)

.. math::

    \|I - G_e L\|_2 \le \sup_w \sigma_{\max}\bigl(I - \hat G(e^{jw}) \hat L(e^{jw})\bigr)
    \quad \text{for every } N .

The design minimizes ``t`` subject to ``sigma_max(M(w_k)) <= t`` on a frequency grid,
``M = Q (I - G L)`` affine in the taps; ``sigma_max(M) <= t`` is the LMI
``[[t I, M], [M^H, t I]] >= 0``, posed on the real embedding
``R = [[Re M, -Im M], [Im M, Re M]]`` (same singular values, each twice) as the real
symmetric ``4p x 4p`` LMI ``[[t I, R], [R^T, t I]] >= 0``, one PSD cone per grid point for
Clarabel. A bound ``sigma_max(L) <=
gain_bound`` is the same LMI on ``L``. Over a list of plants the design is robust over
those sampled members (the worst case is minimized).

What is returned is checked, not trusted: the objective is recomputed from the taps on a
grid ``offgrid_factor`` (default 16) times denser than the design grid (that check-grid
value is the reported ``objective``); when it exceeds the design-grid optimum by more than
:data:`MIMO_OFFGRID_RTOL`, or the gain bound is exceeded there, the violating local maxima
join the design grid and the problem is solved again (``refine_rounds``); if that does not
settle it, :class:`~liftedilc.errors.DesignCheckError`. The check grid is not a proof
between its points (measured on the 2 x 2 test plant: a 2^12-point grid exceeds the
768-point check value by 4e-4 relative). The rigorous bound on *all* frequencies is
``sup_bound``: with ``L(z) = z^lead L_c(z)`` (``L_c`` the causal FIR of the same taps),
``Q (I - G L) = z^lead Q (z^-lead I - G L_c)``, a unimodular factor, so the causal block
operator ``Q (Z^lead - G L_c)`` has a symbol with the same singular values at every
frequency, and its certificate (with its realization) bounds ``sup_w sigma_max``
rigorously, for every ``N`` (measured: 1e-9 relative above a 2^16-point grid).

Robust synthesis. Input delays (``delay=``) are exact members of the plant list. A scalar
output-multiplicative weight (``weight=``): with ``G = (I + Delta) G_m``, ``Q (I - G L) =
Q (I - G_m L) - Q Delta G_m L``, so by the triangle inequality and submultiplicativity
``sigma_max(Q (I - G L)) <= sigma_max(Q (I - G_m L)) + sigma_max(Q) |W| sigma_max(G_m
L)``, and the second term is attained by the rank-one ``Delta = |W| a b^H`` (``a`` the top
right singular vector of ``Q``, ``b`` the top left one of ``G_m L``): it is the exact
worst case of the perturbation term. For a scalar ``Q = q I`` (or none) it equals ``|W|
sigma_max(Q G_m L)``; for a general ``Q`` that smaller expression would *not* be
sufficient (``Q`` and ``Delta`` do not commute). Both terms are convex in the taps:
``sigma_max(.) <= t1`` and ``sigma_max(.) <= t - t1`` are two LMIs per grid point and
member, and ``t`` is minimized. The rigorous bound of the robust condition on all
frequencies is the sum of the two certified suprema (``robust_sup_bound``), the second
from the block realization of ``(W Q) kron (G L_c)``, whose symbol has ``sigma_max = |W|
sigma_max(Q) sigma_max(G L)``.

Then the lifted trial map ``Q_N (I - G_e L)`` of every plant is certified at the user's ``N`` with
:func:`liftedilc.certify`: as a block causal Toeplitz operator with its realization for
``lead = 0`` (the certificate then carries the ``N``-independent bound
``sup_w sigma_max(T(e^jw))`` as well), as its dense matrix with a lead (a two-sided block
section, for which the operators layer has no class), and a design whose certificate
does not prove ``||T||_2 < target`` raises :class:`~liftedilc.errors.DesignCheckError`
as well: a failing design is never returned.
"""

from __future__ import annotations

import time
from dataclasses import KW_ONLY, dataclass

import control as ct
import cvxpy as cp
import numpy as np
from scipy import sparse

from liftedilc._validate import as_int
from liftedilc.certification import certify
from liftedilc.certification.blocks import block_sup_bound
from liftedilc.errors import (
    DesignCheckError,
    DimensionError,
    ParameterError,
    SystemTypeError,
    UnstableLoopError,
)
from liftedilc.laws.fir import FIRLaw
from liftedilc.lifting import discretize, lift
from liftedilc.operators.block import CausalBlockToeplitz
from liftedilc.operators.blockstatespace import BlockRealization, block_realization
from liftedilc.operators.frequency import realization_frequency_response
from liftedilc.uncertainty import InputDelay, MultiplicativeWeight

from .defaults import OFFGRID_FACTOR, POLE_TOL
from .plants import _count, _dense_grid, _fir_matrix, _grid, _positive, _violators
from .results import SolverStats
from .solve import _solve, _solver_options, _StatsAccumulator, _warn_inaccurate

#: Default number of design frequencies of the MIMO synthesis (uniform on [0, pi]).
MIMO_DEFAULT_GRID = 128

#: Relative excess of the check-grid objective over the design-grid optimum that triggers
#: a refinement (the reported objective is always the check-grid value; this keeps the
#: design within 1 % of optimal on the check grid without a re-solve for every ripple).
MIMO_OFFGRID_RTOL = 1e-2

#: Largest ``N p`` (rows of the lifted error map) certified by dense SVD.
MIMO_CERTIFY_MAX_ROWS = 2000

#: Largest channel count and taps per entry (the problem is small on purpose).
MIMO_MAX_CHANNELS = 4
MIMO_MAX_TAPS = 24

#: Most plant members (plants x delay combinations) of one design.
MIMO_MAX_MEMBERS = 32


@dataclass(frozen=True)
class MIMOFilterDesign:
    """A synthesized ``m x p`` FIR learning filter and the checks it passed.

    Built by :func:`synthesize_mimo_filter`.

    Parameters
    ----------
    taps, lead, objective, design_objective, per_plant, worst_omega, gain_max, omega
        The first attributes below, in that order.
    check_points, N, certificates, sup_bound, per_plant_sup, solver, messages, dt
        The next ones, in that order.
    members, robust_objective, robust_sup_bound, robust_proven
        Optional, as below.

    Attributes
    ----------
    taps : ndarray, shape (lead + causal_taps, m, p)
        ``taps[j] = L_{j - lead}`` (use with :class:`~liftedilc.laws.fir.FIRLaw`).
    lead : int
    objective : float
        ``max_w sigma_max(Q (I - G L))`` over the plants on the check grid (recomputed from
        the taps; the design-grid optimum is ``design_objective``).
    design_objective : float
        The same on the final design grid.
    per_plant : ndarray
        ``objective`` per plant.
    worst_omega : float
        Frequency (rad/sample) of the largest value on the check grid.
    gain_max : float
        ``max_w sigma_max(L)`` on the check grid.
    omega : ndarray
        The final design grid (the initial grid plus refinement points).
    check_points : int
        Points of the check grid.
    N : int
        Trial length of the certificates.
    certificates : tuple
        One :class:`~liftedilc.certification.Certificate` per plant, of the lifted
        ``Q_N (I - G_e L)`` at ``N`` (pre-actuated window): the block operator for
        ``lead = 0``, its dense matrix with a lead.
    sup_bound : float
        Rigorous upper bound of ``sup_w sigma_max(Q (I - G L))`` over all frequencies and
        plants (not only grid points): the certified ``N``-independent bound of the causal
        map ``Q (Z^lead - G L_c)``, whose symbol has the same singular values.
    per_plant_sup : ndarray
        ``sup_bound`` per plant.
    solver : SolverStats
    messages : tuple of str
    dt : float
    members : tuple of str
        Label of each checked plant member (``plants[i]``, with its input delays when
        ``delay`` is given), in the order of ``per_plant`` and ``certificates``.
    robust_objective : float or None
        With a ``weight``: ``max`` over members and the check grid of the sufficient robust
        condition ``sigma_max(Q (I - G L)) + |W| sigma_max(Q) sigma_max(G L)`` (checked on
        the check grid, not proven between its points); ``None`` without a weight.
    robust_sup_bound : float or None
        With a ``weight``: a rigorous bound of the same condition on all frequencies, the
        member's ``sup_bound`` plus the certified ``sup_w |W| sigma_max(Q) sigma_max(G L)``
        (a sum of two suprema: at least the supremum of the sum, looser when the two peak
        apart).
    robust_proven : bool or None
        ``robust_sup_bound < target``: the robust claim holds on *all* frequencies (else it
        is checked on the check grid only; ``messages`` says so).

    Examples
    --------
    >>> import control as ct
    >>> import numpy as np
    >>> from liftedilc.synthesis.mimo import synthesize_mimo_filter
    >>> d = synthesize_mimo_filter(ct.ss([], [], [], [[2.0, 0.5], [0.0, 1.0]], 1.0),
    ...                            causal_taps=1, N=5, grid=8)
    >>> d.channels, d.members, d.certificates[0].verdict
    ((2, 2), ('plants[0]',), 'monotonic')
    >>> bool(d.objective <= d.sup_bound < 1e-12)            # L = G^-1: T = I - G L = 0
    True
    >>> d.law().N                                           # the FIRLaw to run it
    5
    """

    taps: np.ndarray
    lead: int
    objective: float
    design_objective: float
    per_plant: np.ndarray
    worst_omega: float
    gain_max: float
    omega: np.ndarray
    check_points: int
    N: int
    certificates: tuple
    sup_bound: float
    per_plant_sup: np.ndarray
    solver: SolverStats
    messages: tuple
    _: KW_ONLY
    dt: float
    members: tuple = ()
    robust_objective: float | None = None
    robust_sup_bound: float | None = None
    robust_proven: bool | None = None

    @property
    def channels(self) -> tuple[int, int]:
        """``(m, p)``: inputs and errors."""
        return (int(self.taps.shape[1]), int(self.taps.shape[2]))

    @property
    def certified_upper(self) -> float:
        """The largest certified ``||T||_2`` upper bound over the plants."""
        return max(float(c.upper) for c in self.certificates)

    def law(self, N: int | None = None, *, label: str = "") -> FIRLaw:
        """The pre-actuated :class:`~liftedilc.laws.fir.FIRLaw` of the design."""
        return FIRLaw(self.taps, self.lead, self.N if N is None else N, "pre-actuated", label)


# ----------------------------------------------------------------------------------------
# plants and responses
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _MimoPlant:
    system: ct.StateSpace
    lifted: CausalBlockToeplitz      # over a short window: its realization is shifted
    shift: int

    @property
    def blocks(self) -> tuple[int, int]:
        return self.lifted.blocks


def _prepare(plants, dt) -> list[_MimoPlant]:
    items = list(plants) if isinstance(plants, (list, tuple)) else [plants]
    if not items:
        raise DimensionError("plants must contain at least one system")
    out = []
    for k, P in enumerate(items):
        if not isinstance(P, (ct.StateSpace, ct.TransferFunction)):
            raise SystemTypeError(f"plants[{k}] must be a python-control system, got "
                                  f"{type(P).__name__}")
        sysd = discretize(P, dt=dt)
        poles = np.linalg.eigvals(np.asarray(sysd.A, float)) if sysd.nstates else []
        if len(poles) and float(np.max(np.abs(poles))) >= 1 - POLE_TOL:
            raise UnstableLoopError(
                f"plants[{k}] has a pole of modulus {float(np.max(np.abs(poles))):.6g} >= 1: "
                "the frequency design needs a stable plant (ILC acts on the stabilized loop)")
        G = lift(sysd, 2 * sysd.nstates + 2)
        if G.blocks == (1, 1) or not hasattr(G, "channel_shifts"):
            raise DimensionError(f"plants[{k}] is single-channel: use "
                                 "synthesize_learning_filter")
        out.append(_MimoPlant(system=sysd, lifted=G, shift=int(G.shift)))
    first = out[0]
    for k, P in enumerate(out[1:], start=1):
        if P.blocks != first.blocks:
            raise DimensionError(f"plants[{k}] has {P.blocks[0]} outputs x {P.blocks[1]} "
                                 f"inputs, plants[0] {first.blocks[0]} x {first.blocks[1]}")
        if not np.isclose(P.system.dt, first.system.dt, rtol=1e-12, atol=0):
            raise ParameterError(f"plants[{k}] has dt={P.system.dt}, plants[0] "
                                 f"dt={first.system.dt}")
        if P.shift != first.shift:
            raise ParameterError(
                f"plants[{k}] has relative-degree shift {P.shift}, plants[0] {first.shift}: "
                "one error window for all members needs one shift")
    p, m = first.blocks
    if max(p, m) > MIMO_MAX_CHANNELS:
        raise ParameterError(f"at most {MIMO_MAX_CHANNELS} channels per side, got {p} x {m}")
    return out


def _delay_system(delays, dt: float) -> ct.StateSpace:
    """``diag(z^-d_j)`` on the inputs: one shift register per channel."""
    blocks = []
    for d in delays:
        A, B = np.eye(d, k=-1), np.eye(d, 1)
        C = np.eye(1, d, d - 1) if d else np.zeros((1, 0))
        blocks.append(ct.ss(A, B, C, [[0.0 if d else 1.0]], dt))
    return ct.append(*blocks) if len(blocks) > 1 else blocks[0]


def _with_delays(plants: list[_MimoPlant], delay, per_channel: bool):
    """Every plant with every input delay of ``delay`` (exact members) and their labels.

    The same delay ``0..d`` on all inputs, or (``per_channel``) every combination of
    independent per-input delays, ``(d + 1)^m`` members per plant, each exact. Members
    keep the nominal relative-degree shift: a delay only adds leading zero Markov
    parameters, so the pre-actuated window stays an exact section of the member's map.
    """
    if delay is None:
        return plants, tuple(f"plants[{k}]" for k in range(len(plants)))
    d = delay.max_samples if isinstance(delay, InputDelay) else as_int(delay, "delay",
                                                                         minimum=0)
    m = plants[0].blocks[1]
    if per_channel:
        grids = np.stack(np.meshgrid(*[np.arange(d + 1)] * m, indexing="ij"), -1)
        combos = [tuple(int(v) for v in c) for c in grids.reshape(-1, m)]
    else:
        combos = [(k,) * m for k in range(d + 1)]
    if len(plants) * len(combos) > MIMO_MAX_MEMBERS:
        raise ParameterError(
            f"{len(plants)} plants x {len(combos)} delay combinations exceed "
            f"{MIMO_MAX_MEMBERS} members: use a smaller delay or per_channel=False")
    out, labels = [], []
    for k, P in enumerate(plants):
        for c in combos:
            if not any(c):
                out.append(P)
            else:
                sysd = ct.ss(P.system * _delay_system(c, P.system.dt))
                G = lift(sysd, 2 * sysd.nstates + 2, shift=P.shift)
                out.append(_MimoPlant(system=sysd, lifted=G, shift=P.shift))
            labels.append(f"plants[{k}], input delays {c}")
    return out, tuple(labels)


def _weight_model(weight, dt: float):
    """The scalar multiplicative weight ``W`` as a discrete SISO system (or ``None``)."""
    if weight is None:
        return None
    if isinstance(weight, MultiplicativeWeight):
        if weight.is_table:
            raise SystemTypeError(
                "a weight table is not supported by the MIMO synthesis (its rigorous bound "
                "needs a realization): give W as a python-control system")
        W = weight.weight
        if not np.isclose(float(W.dt), dt, rtol=1e-12, atol=0):
            raise ParameterError(f"the weight has dt={W.dt}, the plants dt={dt}")
        return W
    if not isinstance(weight, (ct.StateSpace, ct.TransferFunction)):
        raise SystemTypeError("weight must be a SISO python-control system or a "
                              f"MultiplicativeWeight, got {type(weight).__name__}")
    return MultiplicativeWeight(discretize(weight, dt=dt)).weight


def _response(system, omega: np.ndarray) -> np.ndarray:
    """``D + C (zI - A)^-1 B`` at ``z = e^{jw}``, shape ``(K, p, m)``, of a block realization
    or a discrete python-control system (the one routine,
    :func:`~liftedilc.operators.frequency.realization_frequency_response`)."""
    real = system
    if not isinstance(real, BlockRealization):
        ss = ct.ss(system)
        real = block_realization(ss.A, ss.B, ss.C, ss.D)
    return realization_frequency_response(real, omega)


def _weight(Q, p: int, dt: float):
    """The ``p x p`` error weight: ``None``, or a causal discrete system (diagonal or full)."""
    if Q is None:
        return None
    if not isinstance(Q, (ct.StateSpace, ct.TransferFunction)):
        raise SystemTypeError(f"Q must be a p x p python-control system or None, got "
                              f"{type(Q).__name__}")
    Qd = discretize(Q, dt=dt)
    if (Qd.noutputs, Qd.ninputs) != (p, p):
        raise DimensionError(f"Q must be {p} x {p} (it weighs the {p} errors), got "
                             f"{Qd.noutputs} x {Qd.ninputs}")
    return ct.ss(Qd)


def _q_response(Qd, omega: np.ndarray, p: int) -> np.ndarray:
    if Qd is None:
        return np.broadcast_to(np.eye(p, dtype=complex), (omega.size, p, p))
    return _response(Qd, omega)


def _objective_values(plants, Qd, taps, lead, omega, Wd=None):
    """``sigma_max(Q (I - G L))`` per plant and frequency, ``sigma_max(L)``, and the robust
    condition ``sigma_max(Q (I - G L)) + |W| sigma_max(Q) sigma_max(G L)`` (the first
    without a weight)."""
    n, m, p = taps.shape
    Phi = _fir_matrix(n, lead, omega)                      # (K, n)
    Lw = np.einsum("kj,jab->kab", Phi, taps)               # (K, m, p)
    Qw = _q_response(Qd, omega, p)
    GLs = [_response(P.lifted.realization, omega) @ Lw for P in plants]
    vals = np.array([np.linalg.svd(Qw - Qw @ GL, compute_uv=False)[:, 0] for GL in GLs])
    gains = np.linalg.svd(Lw, compute_uv=False)[:, 0]
    if Wd is None:
        return vals, gains, vals
    a = _robust_scale(Qd, Wd, omega, p)
    rob = vals + np.array([a * np.linalg.svd(GL, compute_uv=False)[:, 0] for GL in GLs])
    return vals, gains, rob


def _robust_scale(Qd, Wd, omega, p: int) -> np.ndarray:
    """``|W| sigma_max(Q)`` per frequency: the worst ``sigma_max(Q Delta)``, ``||Delta||
    <= |W|`` (a rank-one ``Delta`` from the top singular vectors attains it)."""
    W = np.abs(_response(Wd, omega)[:, 0, 0])
    return W if Qd is None else W * np.linalg.svd(_q_response(Qd, omega, p),
                                                  compute_uv=False)[:, 0]


# ----------------------------------------------------------------------------------------
# the convex problem
# ----------------------------------------------------------------------------------------
def _embedded(C: np.ndarray) -> np.ndarray:
    """Real embeddings ``[[Re C, -Im C], [Im C, Re C]]`` of ``C`` (``(K, a, b, ...)``)."""
    Re, Im = C.real, C.imag
    return np.concatenate([np.concatenate([Re, -Im], axis=2),
                           np.concatenate([Im, Re], axis=2)], axis=1)


def _lmi_rows(R0: np.ndarray, Rx: np.ndarray, nz: int, t_coef: float, const: float):
    """Coefficients of ``vec([[t I, R], [R^T, t I]])`` with ``R = R0 + Rx x``.

    ``R0``: ``(K, a, b)``, ``Rx``: ``(K, a, b, nx)``; the variable is ``z = [x, t]`` (``t``
    with coefficient ``t_coef``) plus the constant ``const`` on the diagonal; an array
    ``t_coef`` of shape ``(K, nz)`` gives the diagonal's coefficients on all of ``z``. Returns
    ``(c, E)`` with ``vec(S_k) = c_k + E_k z`` stacked, every ``S_k`` exactly symmetric.
    """
    K, a, b = R0.shape
    d = a + b
    c = np.zeros((K, d, d))
    E = np.zeros((K, d, d, nz))
    c[:, :a, a:], c[:, a:, :a] = R0, np.swapaxes(R0, 1, 2)
    nr = Rx.shape[-1]
    E[:, :a, a:, :nr], E[:, a:, :a, :nr] = Rx, np.swapaxes(Rx, 1, 2)
    idx = np.arange(d)
    c[:, idx, idx] = const
    if np.ndim(t_coef) == 0:
        E[:, idx, idx, -1] = t_coef
    else:                           # per point coefficients of the diagonal, (K, nz)
        E[:, idx, idx, :] = np.asarray(t_coef)[:, None, :]
    return c.reshape(K * d * d), E.reshape(K * d * d, nz), d


def _lmi_constraints(c: np.ndarray, E: np.ndarray, d: int, z) -> list:
    # One affine expression for all points, cut into d x d PSD cones: building one small
    # cvxpy expression per frequency was measured several times slower to compile.
    v = c + sparse.csr_matrix(E) @ z
    return [cp.reshape(v[k * d * d:(k + 1) * d * d], (d, d), order="C") >> 0
            for k in range(c.size // (d * d))]


def _solve_grid(plants, Qd, n, lead, omega, gain_bound, options, stats, Wd=None):
    """``min t`` s.t. ``sigma_max(Q (I - G L)) <= t`` per plant and grid point (LMIs); with
    a weight ``sigma_max(Q (I - G L)) <= t1``, ``|W| sigma_max(Q) sigma_max(G L) <= t - t1``
    (one slack ``t1`` per plant and point)."""
    p, m = plants[0].blocks
    nx = n * m * p
    K = omega.size
    Phi = _fir_matrix(n, lead, omega)
    Qw = _q_response(Qd, omega, p)
    Gs = [_response(P.lifted.realization, omega) for P in plants]           # (K, p, m)
    Ws = [Qw @ G for G in Gs]
    scale = max(float(np.max(np.abs(W))) for W in Ws)
    if scale == 0.0:
        raise ParameterError("the weighted plant response Q G is zero on the whole grid")
    # Taps scaled by the plant's size: |G| ~ 1e-6 (a bearing) would badly scale the LMIs.
    nz = nx + 1 + (0 if Wd is None else len(plants) * K)
    z = cp.Variable(nz)                 # scaled taps (C order: j, c, d), t, then slacks
    cons = []

    def product(W):
        # W L = sum_j Phi_j W X_j: entry (a, b) has coefficient Phi_j W_ac d_bd on x_jcd.
        return np.einsum("kj,kac,bd->kabjcd", Phi, W / scale, np.eye(p)).reshape(
            K, p, p, nx)

    for i, (W, G) in enumerate(zip(Ws, Gs, strict=True)):
        if Wd is None:
            c, E, d = _lmi_rows(_embedded(Qw), -_embedded(product(W)), nz, 1.0, 0.0)
            cons += _lmi_constraints(c, E, d, z)
            continue
        slack = np.zeros((K, nz))
        slack[np.arange(K), nx + 1 + i * K + np.arange(K)] = 1.0
        c, E, d = _lmi_rows(_embedded(Qw), -_embedded(product(W)), nz, slack, 0.0)
        cons += _lmi_constraints(c, E, d, z)
        rest = -slack
        rest[:, nx] = 1.0
        a = _robust_scale(Qd, Wd, omega, p)[:, None, None, None]
        c, E, d = _lmi_rows(np.zeros((K, 2 * p, 2 * p)), _embedded(a * product(G)), nz,
                            rest, 0.0)
        cons += _lmi_constraints(c, E, d, z)
    if gain_bound is not None:
        B = np.einsum("kj,ac,bd->kabjcd", Phi, np.eye(m), np.eye(p)).reshape(K, m, p, nx)
        diag = np.zeros((K, nz)) if Wd is not None else 0.0
        c, E, d = _lmi_rows(np.zeros((K, 2 * m, 2 * p)), _embedded(B), nz, diag,
                            gain_bound * scale)
        cons += _lmi_constraints(c, E, d, z)
    prob = cp.Problem(cp.Minimize(z[nx]), cons)
    _solve(prob, stats, options, z)
    x = np.asarray(z.value, dtype=float)
    return x[:nx].reshape(n, m, p) / scale, float(x[nx])


# ----------------------------------------------------------------------------------------
# certification at N
# ----------------------------------------------------------------------------------------
def _lifted_map(P: _MimoPlant, Qd, taps, lead: int, N: int):
    """``Q_N (I - G_e L)`` on the pre-actuated window (through the law's own maps).

    Block causal Toeplitz (with a realization) for ``lead = 0``; the dense matrix with a
    lead, where the map is a two-sided block Toeplitz section that the operators layer has
    no class for.
    """
    law = FIRLaw(taps, lead, N, "pre-actuated")
    T = law.trial_maps(lift(P.system, N + lead, shift=P.shift)).error
    if isinstance(T, CausalBlockToeplitz):
        return T if Qd is None else lift(Qd, N, shift=0).as_block() @ T
    Td = np.asarray(T.matmat(np.eye(T.shape[1])), dtype=float)
    if Qd is not None:
        Td = lift(Qd, N, shift=0).to_dense() @ Td
    return Td


def _delay(N: int, p: int, lag: int) -> CausalBlockToeplitz:
    """``Z^lag`` on ``p`` channels with its shift-register realization (``lag`` >= 1)."""
    H = np.zeros((N, p, p))
    if lag < N:
        H[lag] = np.eye(p)
    s = lag * p
    C = np.zeros((p, s))
    C[:, s - p:] = np.eye(p)
    return CausalBlockToeplitz(H, realization=BlockRealization(
        np.eye(s, k=-p), np.eye(s, p), C, np.zeros((p, p))))


def _shifted_symbol_map(P: _MimoPlant, Qd, taps, lead: int, N: int) -> CausalBlockToeplitz:
    """The causal block operator ``Q (Z^lead - G L_c)`` whose symbol has the singular
    values of ``Q (I - G L)`` at every frequency.

    ``L(z) = z^lead L_c(z)`` with ``L_c`` the causal FIR of the same taps, so
    ``Q (I - G L) = z^lead Q (z^-lead I - G L_c)``: a unimodular factor, the same
    ``sigma_max``. The certificate of this causal map with its realization gives the
    rigorous ``N``-independent ``sup_w sigma_max`` of the design's symbol.
    """
    p = P.blocks[0]
    Lc = FIRLaw(taps, 0, N).operator()
    G = lift(P.system, N, shift=P.shift).as_block()
    C = (_delay(N, p, lead) if lead else CausalBlockToeplitz.identity(N, p)) - G @ Lc
    return C if Qd is None else lift(Qd, N, shift=0).as_block() @ C


def _certify_all(plants, Qd, taps, lead, N, target):
    """Certificates of the trial maps at ``N`` and the rigorous symbol bounds."""
    certs, sups = [], []
    for k, P in enumerate(plants):
        label = f"MIMO FIR design, plant {k}, N={N}"
        C = _shifted_symbol_map(P, Qd, taps, lead, N)
        # evidence="all": the N-independent bound even where the dense bound decides.
        sym = certify(C, label=label if lead == 0 else label + ", Q (Z^lead - G L_c)",
                      evidence="all")
        cert = sym if lead == 0 else certify(_lifted_map(P, Qd, taps, lead, N), label=label)
        if not float(cert.upper) < target:
            raise DesignCheckError(
                f"the lifted error map at N={N} of plant {k} is certified only to "
                f"||T||_2 <= {float(cert.upper):.6g} (lower bound {float(cert.lower):.6g}), "
                f"not below target {target:g}: the design is not returned")
        if sym.sup is None or not sym.sup < target:
            raise DesignCheckError(
                f"plant {k}: the rigorous bound of sup_w sigma_max(Q (I - G L)) is "
                f"{'not available' if sym.sup is None else f'{sym.sup:.6g}'}, not below "
                f"target {target:g}: the design is not returned")
        certs.append(cert)
        sups.append(sym.sup)
    return tuple(certs), np.array(sups)


def _kron_left(real: BlockRealization, p: int) -> BlockRealization:
    """``S(z) kron I_p``."""
    I = np.eye(p)
    return BlockRealization(*(np.kron(np.asarray(M, float), I)
                              for M in (real.A, real.B, real.C, real.D)))


def _kron_right(real: BlockRealization, p: int) -> BlockRealization:
    """``I_p kron S(z)``."""
    I = np.eye(p)
    return BlockRealization(*(np.kron(I, np.asarray(M, float))
                              for M in (real.A, real.B, real.C, real.D)))


def _robust_sups(plants, Qd, Wd, taps, sups, N: int) -> np.ndarray:
    """Rigorous ``sup_w`` of the robust condition per member: ``sup_bound`` plus the
    certified ``sup_w sigma_max((W Q) kron (G L_c))``.

    ``sigma_max(A kron B) = sigma_max(A) sigma_max(B)`` and ``|e^{jw lead}| = 1``, so the
    block symbol of ``(W Q) kron (G L_c)`` has ``sigma_max = |W| sigma_max(Q)
    sigma_max(G L)`` at every frequency; its realization is the product of
    ``(W Q) kron I_p`` and ``I_p kron (G L_c)``.
    """
    p = plants[0].blocks[0]
    dt = float(plants[0].system.dt)
    WQ = ct.ss(Wd) * (ct.ss(np.zeros((0, 0)), np.zeros((0, p)), np.zeros((p, 0)),
                            np.eye(p), dt) if Qd is None else Qd)
    WQ = ct.ss(WQ)
    left = _kron_left(BlockRealization(*(np.asarray(M, float).reshape(s) for M, s in (
        (WQ.A, (WQ.nstates,) * 2), (WQ.B, (WQ.nstates, p)), (WQ.C, (p, WQ.nstates)),
        (WQ.D, (p, p))))), p)
    Lc = FIRLaw(taps, 0, N).operator()
    out = []
    for P, sup in zip(plants, sups, strict=True):
        GL = (lift(P.system, N, shift=P.shift).as_block() @ Lc).realization
        out.append(float(sup) + float(block_sup_bound(left @ _kron_right(GL, p)).upper))
    return np.array(out)


def _robust_fields(plants, Qd, Wd, taps, sups, N, target, checked, points, messages):
    """The robust result fields; a message when the rigorous bound does not prove it."""
    rsup = float(_robust_sups(plants, Qd, Wd, taps, sups, N).max())
    if not rsup < target:
        messages.append(
            f"robust condition checked on the {points}-point check grid only ({checked:.6g} "
            f"< {target:g}); the rigorous bound on all frequencies (a sum of two suprema) is "
            f"{rsup:.6g}: not proven")
    return dict(robust_objective=checked, robust_sup_bound=rsup, robust_proven=rsup < target)


def _check_target(rob, check, target, m, p, lead, causal_taps, gain_bound, nominal,
                  with_q: bool = True):
    if float(rob.max()) < target:
        return
    what = (("sigma_max(Q (I - G L))" if with_q else "sigma_max(I - G L)") if nominal
            else "of the robust condition")
    raise DesignCheckError(
        f"no {m} x {p} FIR filter with lead={lead}, causal_taps={causal_taps}"
        + ("" if gain_bound is None else f" and sigma_max(L) <= {gain_bound:g}")
        + f" reaches sup {what} < {target:g}: the best is {float(rob.max()):.6g} "
        f"at w = {float(check[int(np.argmax(rob.max(axis=0)))]):.6g} rad/sample")


# ----------------------------------------------------------------------------------------
# the entry point
# ----------------------------------------------------------------------------------------
def _refined_design(plants, Qd, causal_taps, lead, omega, check, gain_bound, rounds,
                    options, stats, Wd=None):
    """Solve, check on the dense grid, add its violating maxima, repeat (module docs).

    With a weight the checked quantity is the robust condition (``_objective_values``)."""
    messages: list[str] = []
    for round_ in range(rounds + 1):
        taps, claimed = _solve_grid(plants, Qd, lead + causal_taps, lead, omega, gain_bound,
                                    options, stats, Wd)
        design_obj = float(_objective_values(plants, Qd, taps, lead, omega, Wd)[2].max())
        vals, gains, rob = _objective_values(plants, Qd, taps, lead, check, Wd)
        level = design_obj * (1 + MIMO_OFFGRID_RTOL) + 1e-12
        gain_ok = gain_bound is None or gains.max() <= gain_bound * (1 + MIMO_OFFGRID_RTOL)
        if rob.max() <= level and gain_ok:
            break
        new = _violators(rob, level, check, omega)
        if not gain_ok:
            new = np.union1d(new, check[[int(np.argmax(gains))]])
        what = "sigma_max(Q (I - G L))" if Wd is None else "the robust condition"
        if round_ == rounds or new.size == 0:
            raise DesignCheckError(
                f"off the design grid {what} reaches {rob.max():.6g} "
                f"(design grid {design_obj:.6g}) or sigma_max(L) {gains.max():.6g} after "
                f"{round_} refinements: no checked design; use a denser grid")
        omega = np.union1d(omega, new)
        messages.append(f"refined: {new.size} check-grid maxima added to the design grid")
    inaccurate = _warn_inaccurate(stats, design_obj, claimed, stacklevel=3)
    messages += [] if inaccurate is None else [inaccurate]
    return taps, (vals, rob), gains, design_obj, omega, messages


def _options(target, gain_bound, offgrid_factor, refine_rounds, solver_options):
    target = _positive(target, "target")
    gain_bound = None if gain_bound is None else _positive(gain_bound, "gain_bound")
    offgrid_factor = _count(offgrid_factor, "offgrid_factor", minimum=1)
    refine_rounds = as_int(refine_rounds, "refine_rounds", minimum=0)
    # cvxpy's SciPy canonicalization backend compiles these stacked LMIs ~2x faster than
    # the default one (measured: 2.6 s against 4.2 s for 128 points and 14 taps of 2 x 2).
    options = {"canon_backend": cp.SCIPY_CANON_BACKEND, **_solver_options(solver_options)}
    return target, gain_bound, offgrid_factor, refine_rounds, options


def _check_sizes(causal_taps, lead, N, p: int):
    causal_taps = as_int(causal_taps, "causal_taps", minimum=1)
    lead = as_int(lead, "lead", minimum=0)
    if causal_taps + lead > MIMO_MAX_TAPS:
        raise ParameterError(f"lead + causal_taps = {causal_taps + lead} exceeds "
                             f"{MIMO_MAX_TAPS} taps per entry (the MIMO synthesis is kept small)")
    N = as_int(N, "N", minimum=1)
    if N * p > MIMO_CERTIFY_MAX_ROWS:
        raise ParameterError(
            f"N p = {N * p} exceeds {MIMO_CERTIFY_MAX_ROWS} rows for the dense certificate at "
            "N: certify a shorter trial, or certify the law's map at your N separately")
    return causal_taps, lead, N


def synthesize_mimo_filter(
    plants, causal_taps: int = 8, lead: int = 0, *, N: int, dt: float | None = None,
    Q=None, grid=MIMO_DEFAULT_GRID, gain_bound: float | None = None, target: float = 1.0,
    offgrid_factor: int = OFFGRID_FACTOR, refine_rounds: int = 4,
    solver_options: dict | None = None, delay: int | InputDelay | None = None,
    delay_per_channel: bool = False, weight=None,
) -> MIMOFilterDesign:
    """Synthesize an ``m x p`` FIR learning filter minimizing ``sup sigma_max(Q (I - G L))``.

    Parameters
    ----------
    plants : python-control system or sequence of them
        ``p x m`` stable plants (continuous ones ZOH-sampled with ``dt``); several plants
        give a design robust over those members. All must share channels, sample time and
        relative-degree shift.
    causal_taps, lead : int
        Causal and non-causal matrix taps (``lead + causal_taps <= MIMO_MAX_TAPS``).
    N : int
        Trial length at which the lifted map of every plant is certified.
    dt : float, optional
        Sample time for continuous plants.
    Q : python-control system, optional
        ``p x p`` causal error weight (diagonal or full), e.g. a low-pass per channel.
    grid : int or array_like
        Design frequencies (count, uniform on [0, pi], or the values in rad/sample).
    gain_bound : float, optional
        ``sigma_max(L(e^jw)) <= gain_bound`` on the design grid (noise amplification).
    target : float
        The design must reach ``objective < target`` and a certificate
        ``||T||_2 < target`` at ``N`` (default 1: monotonic convergence).
    offgrid_factor : int
        Density of the check grid relative to the design grid (default 16).
    refine_rounds : int
        Re-solves with the violating check-grid maxima added before giving up.
    solver_options : dict, optional
        Extra Clarabel options.
    delay, delay_per_channel : int or InputDelay, bool
        An unknown input delay of ``0 .. delay`` samples, the same on all inputs (or, per
        channel, all ``(delay + 1)^m`` combinations): each plant with each is an exact member.
    weight : SISO python-control system or MultiplicativeWeight, optional
        Output-multiplicative ``G = (I + Delta) G_m``, ``||Delta(e^jw)||_2 <= |W(e^jw)|``
        (a full ``p x p`` complex block), ``G_m`` any member: the sufficient condition of
        the module docs is minimized (``robust_objective``, ``robust_sup_bound``).

    Returns
    -------
    MIMOFilterDesign

    Raises
    ------
    DesignCheckError
        The best filter does not reach ``target`` (the message gives the best value), the
        check grid still exceeds the design optimum after ``refine_rounds``, or the
        certificate at ``N`` does not prove ``||T||_2 < target``.
    SolverFailedError
        The solver returned no solution.
    UnstableLoopError, DimensionError, ParameterError, SystemTypeError
        An unstable plant; mismatched channels; numbers out of range; wrong types (also a
        weight given as a table).

    Warns
    -----
    InaccurateSolutionWarning
        The solver reported ``optimal_inaccurate`` (recorded in ``solver.inaccurate``).

    Examples
    --------
    A static 2 x 2 plant: the optimum inverts it.

    >>> import control as ct, numpy as np
    >>> from liftedilc.synthesis.mimo import synthesize_mimo_filter
    >>> G = ct.ss([], [], [], [[2.0, 0.5], [0.0, 1.0]], 1.0)
    >>> d = synthesize_mimo_filter(G, causal_taps=1, N=5, grid=8)
    >>> bool(np.allclose(d.taps[0], np.linalg.inv([[2.0, 0.5], [0.0, 1.0]]), atol=1e-6))
    True
    """
    t_start = time.perf_counter()
    prepared, labels = _with_delays(_prepare(plants, dt), delay, bool(delay_per_channel))
    p, m = prepared[0].blocks
    causal_taps, lead, N = _check_sizes(causal_taps, lead, N, p)
    Qd, Wd = _weight(Q, p, prepared[0].system.dt), _weight_model(weight, prepared[0].system.dt)
    omega = _grid(grid)
    target, gain_bound, offgrid_factor, refine_rounds, options = _options(
        target, gain_bound, offgrid_factor, refine_rounds, solver_options)
    check, stats = _dense_grid(omega, offgrid_factor), _StatsAccumulator()
    taps, (vals, rob), gains, design_obj, omega, messages = _refined_design(
        prepared, Qd, causal_taps, lead, omega, check, gain_bound, refine_rounds, options,
        stats, Wd)
    _check_target(rob, check, target, m, p, lead, causal_taps, gain_bound, Wd is None,
                  Q is not None)
    certs, sups = _certify_all(prepared, Qd, taps, lead, N, target)
    robust = {} if Wd is None else _robust_fields(prepared, Qd, Wd, taps, sups, N, target,
                                                  float(rob.max()), check.size, messages)
    worst = vals.max(axis=0)
    return MIMOFilterDesign(
        taps=taps, lead=lead, objective=float(vals.max()), design_objective=design_obj,
        per_plant=vals.max(axis=1), worst_omega=float(check[int(np.argmax(worst))]),
        gain_max=float(gains.max()), omega=omega, check_points=int(check.size), N=N,
        certificates=certs, sup_bound=float(sups.max()), per_plant_sup=sups,
        solver=stats.finish(time.perf_counter() - t_start), messages=tuple(messages),
        dt=float(prepared[0].system.dt), members=labels, **robust)


__all__ = ["MIMOFilterDesign", "synthesize_mimo_filter", "MIMO_DEFAULT_GRID", "MIMO_MAX_MEMBERS",
           "MIMO_OFFGRID_RTOL", "MIMO_CERTIFY_MAX_ROWS", "MIMO_MAX_CHANNELS", "MIMO_MAX_TAPS"]
