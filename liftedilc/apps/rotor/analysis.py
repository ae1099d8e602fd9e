"""Decentralized (per-axis SISO) against centralized (MIMO) ILC on the rotor, certified.

The law is gradient (adjoint) ILC with a forgetting factor ``q`` (Owens, Hatonen & Daley
2009, "Robust monotone gradient-based discrete-time iterative learning control", Int. J.
Robust Nonlinear Control 19; Bristow, Tharayil & Alleyne 2006, "Q-filter" for the
forgetting): ``u_{k+1} = q (u_k + L e_k)``.

* **Decentralized** (what industry runs): each axis ``i`` learns from its own error with
  its own diagonal channel, ``L_i = gamma_i G_ii^T``, ``gamma_i = beta / ||G_ii||_2^2``.
  Its SISO trial map ``T_ii = q (I - G_ii L_i)`` is symmetric with eigenvalues
  ``q (1 - beta s^2 / s_max^2)``: **every** ``0 < beta < 2`` is certified monotonic per
  axis, with the bound ``q``. The true trial map of the coupled rotor is
  ``T = q (I - G L_diag)`` with ``L_diag`` the block-diagonal of the ``L_i``.
* **Centralized**: the MIMO adjoint ``L = gamma G^T``, ``gamma = beta / ||G||_2^2``:
  ``T = q (I - gamma G G^T)``, monotonic for ``0 < beta < 2`` on the coupled plant.
* **Norm-optimal** (:func:`compare_norm_optimal`): the same comparison with
  ``L_i = (G_ii^T G_ii + w_i I)^-1 G_ii^T`` per axis (monotonic per axis for every weight)
  and its MIMO counterpart on the full ``G``.

With ``e_k = e* - G u_k`` the error obeys ``e_{k+1} - e_inf = T (e_k - e_inf)`` (the
forgetting makes the recursion affine, ``e_inf = (1 - q) (I - T)^-1 e*``), so ``T`` is the
map to certify (``I - G L`` scaled by ``q``). Without forgetting (``q = 1``) no such map has
``||T||_2 < 1`` beyond rounding: ``G`` has singular values down to ``~3.7^-N`` (the sampling
zero of the relative-degree-3 loop, ``docs/theory/sampling-zeros.md``), so no law short of
inverting them is strictly contractive; ``q < 1`` is the price of a certificate.

All maps here are dense ``4N x 4N`` arrays (the adjoint ``G^T`` is anti-causal, the products
are not Toeplitz) and are certified by :func:`liftedilc.certify` (dense SVD plus its
rounding allowance: the method is recorded in each certificate). ``critical_gain`` finds,
at one speed and ``N``, the per-axis gain ``beta`` beyond which the coupled map stops being
monotonic (a bracket, both ends certified).
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from liftedilc._validate import as_int, as_positive, as_vector
from liftedilc.certification import Certificate, certify, spectral_radius
from liftedilc.errors import DimensionError, NumericalError, ParameterError
from liftedilc.laws import NormOptimalLaw
from liftedilc.lifting import lift
from liftedilc.operators.block import CausalBlockToeplitz

from .design import ROTOR_DT, RotorLoop, rotor_loop
from .model import AXES, ROTOR_DEFAULT, RotorParameters

#: Trial length of the analysis (samples per axis): 1.5 ms at 10 us, so that the dense
#: 600 x 600 maps are certified in about a second each. Longer windows make the coupled
#: map worse (``docs/rotor.md``: the critical gain falls with N towards its symbol limit).
ROTOR_N = 150

#: Forgetting factor of the laws (the per-axis certificates' bound).
ROTOR_Q = 0.99


def _beta(beta) -> float:
    beta = as_positive(beta, "beta")
    if beta >= 2:
        raise ParameterError(f"beta must be in (0, 2) (the adjoint law's per-axis range), "
                             f"got {beta!r}")
    return beta


def _q(q) -> float:
    q = as_positive(q, "q")
    if q > 1:
        raise ParameterError(f"q must be in (0, 1], got {q!r}")
    return q


def diagonal_channels(G) -> list[np.ndarray]:
    """The dense ``N x N`` diagonal channels ``G_ii`` of a lifted ``p x p`` block plant.

    Parameters
    ----------
    G : LiftedBlockSystem
        The lifted ``p x p`` block plant (e.g. ``rotor_loop(...).lifted(N)``).

    Returns
    -------
    list of numpy.ndarray, shape (N, N)
        ``G_ii`` for ``i = 0 .. p-1`` (every ``p``-th row and column of the time-major
        matrix).

    Raises
    ------
    DimensionError
        The plant is not square (``p != m``).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.rotor import diagonal_channels, rotor_loop
    >>> G = rotor_loop(speed=6000.0).lifted(10)         # 4 x 4 blocks, N = 10
    >>> chans = diagonal_channels(G)
    >>> len(chans), bool(np.allclose(chans[2], G.to_dense()[2::4, 2::4]))
    (4, True)
    """
    p, m = G.blocks
    if p != m:
        raise DimensionError(f"the plant must be square (p = m), got {p} x {m} blocks")
    return [np.asarray(G[i, i].to_dense(), dtype=float) for i in range(p)]


def decentralized_learning(G, beta: float) -> tuple[np.ndarray, tuple[float, ...]]:
    """``(L_diag, gains)``: block-diagonal ``gamma_i G_ii^T`` in the time-major ordering.

    Each ``gamma_i = beta / ||G_ii||_2^2`` is designed on the axis' own channel alone.

    Parameters
    ----------
    G : LiftedBlockSystem
        The lifted ``p x p`` block plant (e.g. ``rotor_loop(...).lifted(N)``).
    beta : float
        Normalized gain in ``(0, 2)``.

    Returns
    -------
    L_diag : numpy.ndarray, shape (N p, N p)
        The learning matrix (zero between different axes).
    gains : tuple of float
        ``gamma_i`` per axis.

    Raises
    ------
    ParameterError
        ``beta`` is not in ``(0, 2)``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.rotor import decentralized_learning, rotor_loop
    >>> G = rotor_loop(speed=6000.0).lifted(10)         # 4 x 4 blocks, N = 10
    >>> L, gains = decentralized_learning(G, 1.0)
    >>> g0 = G[0, 0].to_dense()
    >>> bool(np.isclose(gains[0], 1 / np.linalg.norm(g0, 2) ** 2))
    True
    >>> bool(np.allclose(L[0::4, 0::4], gains[0] * g0.T)), bool(np.all(L[0::4, 1::4] == 0))
    (True, True)
    """
    beta = _beta(beta)
    chans = diagonal_channels(G)
    p, N = len(chans), G.N
    L = np.zeros((N * p, N * p))
    gains = []
    for i, g in enumerate(chans):
        gamma = beta / np.linalg.norm(g, 2) ** 2
        L[i::p, i::p] = gamma * g.T
        gains.append(float(gamma))
    return L, tuple(gains)


def centralized_learning(G, beta: float) -> tuple[np.ndarray, float]:
    """``(L, gamma)``: the MIMO adjoint ``gamma G^T``, ``gamma = beta / ||G||_2^2``.

    Parameters
    ----------
    G : LiftedBlockSystem
        The lifted ``p x p`` block plant (e.g. ``rotor_loop(...).lifted(N)``).
    beta : float
        Normalized gain in ``(0, 2)``.

    Returns
    -------
    L : numpy.ndarray, shape (N p, N p)
        The learning matrix.
    gamma : float
        The gain.

    Raises
    ------
    ParameterError
        ``beta`` is not in ``(0, 2)``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.rotor import centralized_learning, rotor_loop
    >>> G = rotor_loop(speed=6000.0).lifted(10)         # 4 x 4 blocks, N = 10
    >>> L, gamma = centralized_learning(G, 1.0)
    >>> Gd = G.to_dense()
    >>> bool(np.isclose(gamma, 1 / np.linalg.norm(Gd, 2) ** 2)), bool(np.allclose(L, gamma * Gd.T))
    (True, True)
    """
    beta = _beta(beta)
    Gd = np.asarray(G.to_dense(), dtype=float)
    gamma = beta / np.linalg.norm(Gd, 2) ** 2
    return gamma * Gd.T, float(gamma)


def _weight(rel_weight) -> float:
    return as_positive(rel_weight, "rel_weight")


def decentralized_norm_optimal(G, rel_weight: float) -> tuple[np.ndarray, tuple[float, ...]]:
    """``(L_diag, weights)``: per-axis norm-optimal ILC on the diagonal channels.

    Axis ``i`` minimizes ``|e_i|^2 + w_i |du_i|^2`` on its own channel with
    ``w_i = rel_weight ||G_ii||_2^2`` (:class:`liftedilc.laws.NormOptimalLaw`, its
    ``learning_matrix`` ``(G_ii^T G_ii + w_i I)^-1 G_ii^T``). Per axis,
    ``q (I - G_ii L_i) = q w_i (G_ii G_ii^T + w_i I)^-1``: monotonic with bound ``q`` for
    **every** weight (Amann, Owens & Rogers 1996, IEE Proc. Control Theory Appl. 143(2)).

    Parameters
    ----------
    G : LiftedBlockSystem
        The lifted ``p x p`` block plant (e.g. ``rotor_loop(...).lifted(N)``).
    rel_weight : float
        Input-change weight relative to ``||G_ii||_2^2``, positive.

    Returns
    -------
    L_diag : numpy.ndarray, shape (N p, N p)
        The learning matrix (zero between different axes).
    weights : tuple of float
        ``w_i`` per axis.

    Raises
    ------
    ParameterError
        ``rel_weight`` is not positive.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.rotor import decentralized_norm_optimal, rotor_loop
    >>> G = rotor_loop(speed=6000.0).lifted(10)         # 4 x 4 blocks, N = 10
    >>> L, w = decentralized_norm_optimal(G, 0.01)
    >>> g0 = G[0, 0].to_dense()
    >>> ref = np.linalg.solve(g0.T @ g0 + w[0] * np.eye(10), g0.T)
    >>> bool(np.allclose(L[0::4, 0::4], ref))
    True
    """
    rel = _weight(rel_weight)
    chans = diagonal_channels(G)
    p, N = len(chans), G.N
    L = np.zeros((N * p, N * p))
    weights = []
    for i, g in enumerate(chans):
        w = rel * np.linalg.norm(g, 2) ** 2
        L[i::p, i::p] = NormOptimalLaw(we=1.0, wdu=w).learning_matrix(g)
        weights.append(float(w))
    return L, tuple(weights)


def centralized_norm_optimal(G, rel_weight: float) -> tuple[np.ndarray, float]:
    """``(L, w)``: MIMO norm-optimal ILC on the full plant, ``w = rel_weight ||G||_2^2``.

    Parameters
    ----------
    G : LiftedBlockSystem
        The lifted ``p x p`` block plant (e.g. ``rotor_loop(...).lifted(N)``).
    rel_weight : float
        Input-change weight relative to ``||G||_2^2``, positive.

    Returns
    -------
    L : numpy.ndarray, shape (N p, N p)
        ``(G^T G + w I)^-1 G^T``.
    w : float
        The weight.

    Raises
    ------
    ParameterError
        ``rel_weight`` is not positive.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.rotor import centralized_norm_optimal, rotor_loop
    >>> G = rotor_loop(speed=6000.0).lifted(10)         # 4 x 4 blocks, N = 10
    >>> L, w = centralized_norm_optimal(G, 0.01)
    >>> Gd = G.to_dense()
    >>> bool(np.allclose(L, np.linalg.solve(Gd.T @ Gd + w * np.eye(40), Gd.T)))
    True
    """
    Gd = np.asarray(G.to_dense(), dtype=float)
    w = _weight(rel_weight) * np.linalg.norm(Gd, 2) ** 2
    return NormOptimalLaw(we=1.0, wdu=w).learning_matrix(Gd), float(w)


def compare_norm_optimal(speed: float = 0.0, *, params: RotorParameters = ROTOR_DEFAULT,
                         N: int = ROTOR_N, rel_weight: float = 0.01, q: float = ROTOR_Q,
                         dt: float = ROTOR_DT, loop: RotorLoop | None = None,
                         radius: bool = True) -> ILCComparison:
    """As :func:`compare_ilc` for norm-optimal ILC (``beta`` holds ``rel_weight``).

    Parameters
    ----------
    speed : float
        Spin speed [rad/s].
    params : RotorParameters
        The rotor (keyword-only, as all below).
    N : int
        Trial length in samples per axis.
    rel_weight : float
        Input-change weight relative to ``||G_ii||_2^2`` (per axis) or ``||G||_2^2``.
    q : float
        Forgetting factor in ``(0, 1]``.
    dt : float
        Sample time [s].
    loop : RotorLoop, optional
        A loop already built (then ``params``, ``speed`` and ``dt`` are not used for it).
    radius : bool
        Also estimate the coupled map's spectral radius (a dense eigensolve).

    Returns
    -------
    ILCComparison
        With ``law = "norm-optimal"``.

    Raises
    ------
    ParameterError
        ``rel_weight`` not positive, ``q`` outside ``(0, 1]``, or ``N < 1``.
    UnstableLoopError
        The rotor loop is unstable at this speed.

    Examples
    --------
    >>> from liftedilc.apps.rotor import compare_norm_optimal
    >>> c = compare_norm_optimal(6000.0, N=100, rel_weight=1e-4, radius=False)
    >>> c.misleading, c.centralized.verdict
    (True, 'monotonic')
    """
    N = as_int(N, "N", minimum=1)
    rel, q = _weight(rel_weight), _q(q)
    loop = loop if loop is not None else rotor_loop(params, speed, dt=dt)
    G = loop.lifted(N)
    L, weights = decentralized_norm_optimal(G, rel)
    Lc, wc = centralized_norm_optimal(G, rel)
    return _compare(loop, G, q, L, Lc, rel, weights, wc, radius, "norm-optimal")


def error_map(G, L: np.ndarray, q: float) -> np.ndarray:
    """``q (I - G L)``, dense.

    Parameters
    ----------
    G : LiftedBlockSystem
        The lifted ``p x p`` block plant (e.g. ``rotor_loop(...).lifted(N)``).
    L : numpy.ndarray, shape (N p, N p)
        A learning matrix.
    q : float
        Forgetting factor in ``(0, 1]``.

    Returns
    -------
    numpy.ndarray, shape (N p, N p)
        The trial map of the error (module docs).

    Raises
    ------
    ParameterError
        ``q`` outside ``(0, 1]``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.rotor import centralized_learning, error_map, rotor_loop
    >>> G = rotor_loop(speed=6000.0).lifted(10)         # 4 x 4 blocks, N = 10
    >>> L, _ = centralized_learning(G, 1.0)
    >>> T = error_map(G, L, 0.99)
    >>> bool(np.linalg.norm(T, 2) <= 0.99 + 1e-12)          # q (I - gamma G G^T)
    True
    """
    Gd = np.asarray(G.to_dense(), dtype=float)
    return _q(q) * (np.eye(Gd.shape[0]) - Gd @ L)


def _certify(T: np.ndarray, label: str) -> Certificate:
    return certify(T, dense=True, lanczos=False, store_inputs=False, label=label)


@dataclass(frozen=True)
class ILCComparison:
    """Certificates of the per-axis, coupled and centralized maps at one speed and gain.

    Attributes
    ----------
    speed, N, beta, q : float, int, float, float
    per_axis : tuple of Certificate
        SISO certificates of ``q (I - G_ii L_i)``, one per axis (:data:`AXES` order).
    coupled : Certificate
        The true map ``q (I - G L_diag)`` of the decentralized law on the coupled rotor.
    centralized : Certificate
        ``q (I - G L_c)`` of the centralized law (MIMO adjoint or norm-optimal).
    gains : tuple of float
        The per-axis ``gamma_i`` (adjoint) or weights ``w_i`` (norm-optimal).
    central_gain : float
        ``gamma`` or ``w`` of the centralized law.
    coupled_rho : float
        Spectral radius of the coupled map (``numpy.linalg.eig`` through
        :func:`~liftedilc.certification.spectral_radius`: an estimate, its method in
        :attr:`coupled_rho_method`); above 1 the decentralized law diverges. ``nan`` when
        not asked for.
    coupled_rho_method : str
    law : str
        ``"adjoint"`` (``beta`` is the normalized gain) or ``"norm-optimal"`` (``beta``
        holds the relative weight ``w / ||G_ii||^2``).

    Parameters
    ----------
    speed, N, beta, q, per_axis, coupled, centralized, gains, central_gain
        The attributes above, in that order (built by :func:`compare_ilc` and
        :func:`compare_norm_optimal`).
    coupled_rho, coupled_rho_method, law
        Optional, as above.

    Examples
    --------
    >>> from liftedilc.apps.rotor import compare_ilc
    >>> c = compare_ilc(6000.0, N=10, beta=1.5)
    >>> c.misleading, round(c.coupled.lower, 4), round(c.coupled_rho, 4)
    (True, 1.0344, 1.0338)
    >>> c.row()["per_axis_verdict"], c.row()["centralized_verdict"]
    ('monotonic', 'monotonic')
    """

    speed: float
    N: int
    beta: float
    q: float
    per_axis: tuple
    coupled: Certificate
    centralized: Certificate
    gains: tuple
    central_gain: float
    coupled_rho: float = float("nan")
    coupled_rho_method: str = "not computed"
    law: str = "adjoint"

    @property
    def misleading(self) -> bool:
        """Every per-axis certificate says monotonic; the coupled one proves it is not.

        (The coupled certificate's lower bound exceeds 1: a witness, not a failed proof.)
        """
        return all(c.monotonic for c in self.per_axis) and self.coupled.lower > 1

    def row(self) -> dict:
        """One line of the docs' table (bounds as certified)."""
        worst = max(self.per_axis, key=lambda c: c.upper)
        return {"law": self.law, "speed": self.speed, "N": self.N, "beta": self.beta,
                "q": self.q,
                "per_axis_verdict": worst.verdict, "per_axis_upper": worst.upper,
                "coupled_verdict": self.coupled.verdict, "coupled_lower": self.coupled.lower,
                "coupled_upper": self.coupled.upper, "coupled_rho": self.coupled_rho,
                "centralized_verdict": self.centralized.verdict,
                "centralized_upper": self.centralized.upper}

    def summary(self) -> str:
        r = self.row()
        name = "beta" if self.law == "adjoint" else "w/||G||^2"
        return (f"{self.law}, Omega = {self.speed:g} rad/s, N = {self.N}, {name} = "
                f"{self.beta:g}, q = {self.q:g}: per axis {r['per_axis_verdict']} (||T_ii|| <= "
                f"{r['per_axis_upper']:.6f}); coupled {r['coupled_verdict']} (||T|| in "
                f"[{r['coupled_lower']:.6f}, {r['coupled_upper']:.6f}], rho ~ "
                f"{r['coupled_rho']:.4f}); centralized "
                f"{r['centralized_verdict']} (||T|| <= {r['centralized_upper']:.6f})")


def compare_ilc(speed: float = 0.0, *, params: RotorParameters = ROTOR_DEFAULT,
                N: int = ROTOR_N, beta: float = 1.0, q: float = ROTOR_Q,
                dt: float = ROTOR_DT, loop: RotorLoop | None = None,
                radius: bool = True) -> ILCComparison:
    """Certify decentralized (per axis and coupled) and centralized adjoint ILC at one speed.

    ``radius=True`` also estimates the coupled map's spectral radius (a dense eigensolve:
    divergent or merely not monotonic).

    Parameters
    ----------
    speed : float
        Spin speed [rad/s].
    params : RotorParameters
        The rotor (keyword-only, as all below).
    N : int
        Trial length in samples per axis.
    beta : float
        Normalized gain in ``(0, 2)``, the same per axis and centralized.
    q : float
        Forgetting factor in ``(0, 1]``.
    dt : float
        Sample time [s].
    loop : RotorLoop, optional
        A loop already built (then ``params``, ``speed`` and ``dt`` are not used for it).
    radius : bool
        Also estimate the coupled map's spectral radius (a dense eigensolve).

    Returns
    -------
    ILCComparison
        The certificates (``law = "adjoint"``).

    Raises
    ------
    ParameterError
        ``beta`` outside ``(0, 2)``, ``q`` outside ``(0, 1]``, or ``N < 1``.
    UnstableLoopError
        The rotor loop is unstable at this speed.

    Examples
    --------
    >>> from liftedilc.apps.rotor import compare_ilc
    >>> c = compare_ilc(6000.0, N=100, beta=1.5)
    >>> [a.verdict for a in c.per_axis], c.coupled.verdict, c.centralized.verdict
    (['monotonic', 'monotonic', 'monotonic', 'monotonic'], 'not monotonic', 'monotonic')
    >>> c.misleading
    True
    """
    N = as_int(N, "N", minimum=1)
    beta, q = _beta(beta), _q(q)
    loop = loop if loop is not None else rotor_loop(params, speed, dt=dt)
    G = loop.lifted(N)
    L, gains = decentralized_learning(G, beta)
    Lc, gc = centralized_learning(G, beta)
    return _compare(loop, G, q, L, Lc, beta, gains, gc, radius, "adjoint")


def _compare(loop, G, q, L, Lc, param, gains, gc, radius, law) -> ILCComparison:
    """Certify the per-axis, coupled and centralized maps of one pair of laws."""
    N, p = G.N, G.blocks[0]
    name = "beta" if law == "adjoint" else "w/||G||^2"
    per_axis = tuple(
        _certify(q * (np.eye(N) - g @ L[i::p, i::p]), f"axis {AXES[i]}: q (I - G_ii L_i)")
        for i, g in enumerate(diagonal_channels(G)))
    tag = f"{law}, Omega = {loop.speed:g} rad/s, N = {N}, {name} = {param:g}, q = {q:g}"
    T = error_map(G, L, q)
    coupled = _certify(T, f"decentralized on the coupled rotor, {tag}")
    rho, how = float("nan"), "not computed"
    if radius:
        sr = spectral_radius(T, dense_max_n=T.shape[0])
        rho, how = sr.value, sr.method
    central = _certify(error_map(G, Lc, q), f"centralized, {tag}")
    return ILCComparison(loop.speed, N, param, q, per_axis, coupled, central, gains, gc,
                         rho, how, law)


def lifted_trials(T: np.ndarray, e_star, q: float, trials: int) -> np.ndarray:
    """``||e_k||_2`` for ``k = 0..trials`` of ``e_{k+1} = (1 - q) e* + T e_k``, ``e_0 = e*``.

    The lifted trial recursion of ``u_{k+1} = q (u_k + L e_k)`` from ``u_0 = 0`` with
    ``T = q (I - G L)`` and ``e*`` the reference minus the free response (time-major).

    Parameters
    ----------
    T : array_like, shape (n, n)
        The error trial map.
    e_star : array_like, shape (n,)
        The error of trial 0.
    q : float
        Forgetting factor in ``(0, 1]``.
    trials : int
        Number of trials after the first, ``>= 0``.

    Returns
    -------
    numpy.ndarray, shape (trials + 1,)
        ``||e_0||, ..., ||e_trials||``.

    Raises
    ------
    DimensionError
        ``e_star`` does not match ``T``.
    ParameterError
        ``q`` outside ``(0, 1]`` or ``trials < 0``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.rotor import lifted_trials
    >>> lifted_trials(0.5 * np.eye(2), [1.0, 0.0], 0.9, 3)   # e_k+1 = 0.1 + 0.5 e_k
    array([1. , 0.6, 0.4, 0.3])
    """
    T = np.asarray(T, dtype=float)
    e_star = as_vector(e_star, "e_star", length=T.shape[0])
    q = _q(q)
    trials = as_int(trials, "trials", minimum=0)
    e, out = e_star.copy(), [float(np.linalg.norm(e_star))]
    for _ in range(trials):
        e = (1 - q) * e_star + T @ e
        out.append(float(np.linalg.norm(e)))
    return np.array(out)


#: Q-filter cutoff of the causal P-type comparison [Hz] (first-order low-pass, unit DC gain).
ROTOR_Q_CUTOFF = 300.0

#: Trial length of the causal P-type comparison: its maps are block Toeplitz, certified
#: in O(N log N) with the N-independent bound, so a long window (10 ms) is cheap.
ROTOR_N_CAUSAL = 1000


def lowpass_q(cutoff: float, *, dt: float = ROTOR_DT) -> ct.StateSpace:
    """The Q-filter ``(1 - a) z / (z - a)``, ``a = exp(-2 pi cutoff dt)``: unit DC gain.

    Parameters
    ----------
    cutoff : float
        Cutoff frequency [Hz], positive.
    dt : float
        Sample time [s] (default :data:`ROTOR_DT`); pass it by keyword.

    Returns
    -------
    control.StateSpace
        The discrete first-order low-pass (sample time ``dt``).

    Raises
    ------
    ParameterError
        ``cutoff`` or ``dt`` is not positive.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.apps.rotor import lowpass_q
    >>> round(float(ct.dcgain(lowpass_q(300.0))), 12)
    1.0
    """
    a = np.exp(-2 * np.pi * as_positive(cutoff, "cutoff") * as_positive(dt, "dt"))
    return ct.ss(ct.tf([1 - a, 0.0], [1.0, -a], dt))


@dataclass(frozen=True)
class CausalComparison:
    """Q-filtered P-type ILC per axis against the same law on the coupled rotor.

    The law ``u_{k+1} = Q (u_k + kp e_k)`` on every axis (the industrial standard: Bristow,
    Tharayil & Alleyne 2006), certified in the input space, ``T_u = Q (I - kp G)``: causal
    (block) Toeplitz maps with realizations, so each certificate carries the bound
    ``sup_w`` of the symbol, valid for **every** ``N`` (``docs/theory/mimo.md``).

    Attributes
    ----------
    speed, N, kp, cutoff : float, int, float, float
    per_axis : tuple of Certificate
        SISO certificates of ``Q (I - kp G_ii)``.
    coupled : Certificate
        Block certificate of ``(I_4 (x) Q) (I - kp G)`` on the coupled rotor.

    Parameters
    ----------
    speed, N, kp, cutoff, per_axis, coupled
        The attributes above, in that order (built by :func:`compare_p_type`).

    Examples
    --------
    >>> from liftedilc.apps.rotor import compare_p_type
    >>> c = compare_p_type(6000.0, N=100)    # doctest: +SKIP
    >>> c.per_axis[0].monotonic, c.coupled.sup > 1    # doctest: +SKIP
    (True, True)

    (Skipped here: over a second, the N-independent bounds of five lightly damped loops;
    ``tests/test_apps_rotor.py`` runs these cases.)
    """

    speed: float
    N: int
    kp: float
    cutoff: float
    per_axis: tuple
    coupled: Certificate

    @property
    def misleading(self) -> bool:
        """Every per-axis certificate says monotonic; the coupled one proves it is not.

        (The coupled certificate's lower bound exceeds 1: a witness, not a failed proof.)
        """
        return all(c.monotonic for c in self.per_axis) and self.coupled.lower > 1

    def summary(self) -> str:
        worst = max(self.per_axis, key=lambda c: c.sup)
        c = self.coupled
        return (f"Q-filtered P-type, Omega = {self.speed:g} rad/s, N = {self.N}, kp = "
                f"{self.kp:g}, Q {self.cutoff:g} Hz: per axis {worst.verdict} (sup_w <= "
                f"{worst.sup:.4f}, every N); coupled {c.verdict} (||T_u|| in [{c.lower:.4f}, "
                f"{c.upper:.4f}], sup_w <= {c.sup:.4f})")


def compare_p_type(speed: float = 0.0, *, params: RotorParameters = ROTOR_DEFAULT,
                   N: int = ROTOR_N_CAUSAL, kp: float = 0.5, cutoff: float = ROTOR_Q_CUTOFF,
                   dt: float = ROTOR_DT, loop: RotorLoop | None = None) -> CausalComparison:
    """Certify Q-filtered P-type ILC per axis (SISO) and on the coupled rotor (block).

    Parameters
    ----------
    speed : float
        Spin speed [rad/s].
    params : RotorParameters
        The rotor (keyword-only, as all below).
    N : int
        Trial length in samples per axis.
    kp : float
        Proportional learning gain, positive.
    cutoff : float
        Q-filter cutoff [Hz] (:func:`lowpass_q`).
    dt : float
        Sample time [s].
    loop : RotorLoop, optional
        A loop already built.

    Returns
    -------
    CausalComparison
        The per-axis and the coupled certificates.

    Raises
    ------
    ParameterError
        ``kp`` or ``cutoff`` not positive, or ``N < 1``.
    UnstableLoopError
        The rotor loop is unstable at this speed.

    Examples
    --------
    >>> from liftedilc.apps.rotor import compare_p_type
    >>> c = compare_p_type(6000.0, N=600)    # doctest: +SKIP
    >>> [a.verdict for a in c.per_axis], c.misleading    # doctest: +SKIP
    (['monotonic', 'monotonic', 'monotonic', 'monotonic'], True)

    (Skipped here: a few seconds; ``tests/test_apps_rotor.py`` runs this case against
    numpy.)
    """
    N = as_int(N, "N", minimum=1)
    kp = as_positive(kp, "kp")
    loop = loop if loop is not None else rotor_loop(params, speed, dt=dt)
    G = loop.lifted(N)
    p = G.blocks[0]
    q1 = lowpass_q(cutoff, dt=loop.dt)
    Qs = lift(q1, N, shift=0)
    eye1 = CausalBlockToeplitz.identity(N, 1)[0, 0]
    tag = f"Omega = {loop.speed:g} rad/s, kp = {kp:g}, Q {cutoff:g} Hz"
    # evidence="all": the summary quotes the N-independent bounds (sup), also at an N
    # where the dense bound alone decides.
    per_axis = tuple(certify(Qs @ (eye1 - G[i, i] * kp), store_inputs=False,
                             label=f"axis {AXES[i]}: Q (I - kp G_ii), {tag}", evidence="all")
                     for i in range(p))
    Qb = lift(ct.append(*([q1] * p)), N, shift=0)
    Tb = Qb @ (CausalBlockToeplitz.identity(N, p) - G * kp)
    coupled = certify(Tb, store_inputs=False, evidence="all",
                      label=f"decentralized Q-filtered P-type on the coupled rotor, {tag}")
    return CausalComparison(loop.speed, N, kp, float(cutoff), per_axis, coupled)


@dataclass(frozen=True)
class EveryNGains:
    """Gains whose per-axis and centralized maps are monotonic for **every** trial length.

    The block certificate of the lifted loop bounds ``||G_N||_2 <= S`` and each channel's
    SISO certificate ``||G_ii,N||_2 <= S_ii`` for every ``N`` (the realization's symbol,
    rigorous between grid points, plus the tail: ``docs/theory/mimo.md``). With
    ``gamma = beta / S^2`` every singular value of ``gamma G G^T`` lies in ``[0, beta]``,
    so the symmetric ``q (I - gamma G G^T)`` has norm ``<= q`` for every ``N`` when
    ``beta < 2``; the same per axis with ``S_ii``. The coupled decentralized map has no
    such argument (it is not symmetric) and fails for long trials once ``beta`` exceeds
    :func:`asymptotic_critical_gain`.

    Attributes
    ----------
    beta : float
    per_axis_sup : tuple of float
        ``S_ii``, from :func:`liftedilc.certify` of each diagonal channel.
    block_sup : float
        ``S``, from :func:`liftedilc.certify` of the 4 x 4 block operator.
    per_axis : tuple of float
        ``gamma_i = beta / S_ii^2``.
    centralized : float
        ``gamma = beta / S^2``.

    Parameters
    ----------
    beta, per_axis_sup, block_sup, per_axis, centralized
        The attributes above, in that order (built by :func:`every_n_gains`).

    Examples
    --------
    >>> from liftedilc.apps.rotor.analysis import EveryNGains
    >>> g = EveryNGains(1.0, (2.0, 2.0), 4.0, (0.25, 0.25), 1.0 / 16)
    >>> g.per_axis[0] == g.beta / g.per_axis_sup[0] ** 2
    True
    """

    beta: float
    per_axis_sup: tuple
    block_sup: float
    per_axis: tuple
    centralized: float


def every_n_gains(G, beta: float) -> EveryNGains:
    """Per-axis and centralized adjoint gains certified for every ``N`` (see the class).

    Parameters
    ----------
    G : LiftedBlockSystem
        The lifted ``p x p`` block plant (e.g. ``rotor_loop(...).lifted(N)``).
    beta : float
        Normalized gain in ``(0, 2)``.

    Returns
    -------
    EveryNGains
        The sup bounds and the gains derived from them.

    Raises
    ------
    NumericalError
        When a certificate carries no N-independent bound (no stable realization).
    ParameterError
        ``beta`` is not in ``(0, 2)``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.rotor import every_n_gains, rotor_loop
    >>> G = rotor_loop(speed=0.0).lifted(10)
    >>> g = every_n_gains(G, 1.0)
    >>> bool(np.linalg.norm(G.to_dense(), 2) <= g.block_sup)      # S bounds ||G_N||
    True
    >>> bool(np.isclose(g.centralized, 1.0 / g.block_sup ** 2))
    True
    """
    beta = _beta(beta)
    p = G.blocks[0]
    sups = []
    for op in [G[i, i] for i in range(p)] + [G]:
        sup = certify(op, dense=False, lanczos=False, witness=False, store_inputs=False).sup
        if sup is None or not np.isfinite(sup):
            raise NumericalError("the lifted loop's certificate has no N-independent bound "
                                 "(it needs a stable realization)")
        sups.append(float(sup))
    return EveryNGains(beta, tuple(sups[:p]), sups[p], tuple(beta / s**2 for s in sups[:p]),
                       beta / sups[p] ** 2)


def coupled_norm(G, beta: float, q: float = ROTOR_Q) -> float:
    """``||q (I - G L_diag)||_2`` by a dense SVD (an estimate: no rounding allowance).

    Lanczos is no shortcut here: all but a few singular values cluster at ``q`` (the
    directions ``G`` barely moves), and ARPACK stalls near that cluster at small gains.

    Parameters
    ----------
    G : LiftedBlockSystem
        The lifted ``p x p`` block plant (e.g. ``rotor_loop(...).lifted(N)``).
    beta : float
        Normalized gain in ``(0, 2)``.
    q : float
        Forgetting factor in ``(0, 1]`` (default :data:`ROTOR_Q`).

    Returns
    -------
    float
        The largest singular value of the coupled decentralized map.

    Raises
    ------
    ParameterError
        ``beta`` outside ``(0, 2)`` or ``q`` outside ``(0, 1]``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.rotor import coupled_norm, rotor_loop
    >>> G = rotor_loop(speed=6000.0).lifted(10)         # 4 x 4 blocks, N = 10
    >>> round(coupled_norm(G, 1.5), 4)                  # above 1: not monotonic
    1.0344
    """
    L, _ = decentralized_learning(G, beta)
    return float(np.linalg.norm(error_map(G, L, q), 2))


def critical_gain(G, q: float = ROTOR_Q, *, tol: float = 0.01
                  ) -> tuple[float, float, Certificate, Certificate]:
    """The per-axis gain where the coupled decentralized map stops being monotonic.

    Bisection in ``beta`` on dense estimates of ``||q (I - G L_diag)||_2``, then both ends
    certified: ``(beta_lo, beta_hi, cert_lo, cert_hi)`` with ``cert_lo`` monotonic and
    ``cert_hi`` not. Every ``beta`` in ``(0, 2)`` is monotonic per axis.

    Parameters
    ----------
    G : LiftedBlockSystem
        The lifted ``p x p`` block plant (e.g. ``rotor_loop(...).lifted(N)``).
    q : float
        Forgetting factor in ``(0, 1]`` (default :data:`ROTOR_Q`).
    tol : float
        Width of the final bracket in ``beta`` (keyword-only).

    Returns
    -------
    beta_lo, beta_hi : float
        The bracket.
    cert_lo, cert_hi : Certificate
        Certificates of the coupled map at the two ends (monotonic, not monotonic).

    Raises
    ------
    NumericalError
        When the bracket's certificates do not confirm it (an estimate was off by more than
        the bracket; rerun with a larger ``tol``), or no gain below 2 fails.

    Examples
    --------
    >>> from liftedilc.apps.rotor import critical_gain, rotor_loop
    >>> G = rotor_loop(speed=6000.0).lifted(30)
    >>> lo, hi, cert_lo, cert_hi = critical_gain(G, tol=0.05)
    >>> bool(hi - lo <= 0.05), cert_lo.verdict, cert_hi.verdict
    (True, 'monotonic', 'not monotonic')
    """
    q, tol = _q(q), as_positive(tol, "tol")
    lo, hi = tol, 2 - tol
    if coupled_norm(G, hi, q) < 1:
        raise NumericalError(f"the coupled map is monotonic up to beta = {hi:g}: no critical "
                             "gain below 2 at this speed and N")
    if coupled_norm(G, lo, q) >= 1:
        raise NumericalError(f"the coupled map is not monotonic even at beta = {lo:g}")
    while hi - lo > tol:
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if coupled_norm(G, mid, q) < 1 else (lo, mid)
    certs = []
    for b in (lo, hi):
        L, _ = decentralized_learning(G, b)
        certs.append(_certify(error_map(G, L, q), f"coupled map at beta = {b:.4f}"))
    if not (certs[0].monotonic and not certs[1].monotonic):
        raise NumericalError(f"the bracket [{lo:.4f}, {hi:.4f}] is not confirmed by the "
                             f"certificates ({certs[0].verdict}, {certs[1].verdict})")
    return lo, hi, certs[0], certs[1]


def loop_symbol(loop: RotorLoop, w=None) -> tuple[np.ndarray, np.ndarray]:
    """``(w, H)``: ``z Ghat(z)`` at ``z = e^{jw}`` (the lifted shift 1), ``H`` ``(nw, 4, 4)``.

    The default grid is logarithmic, 2048 points from 1e-4 rad/sample (1.6 Hz at 10 us) to
    Nyquist: 0.5 % spacing resolves the loop's lightly damped whirl peaks.

    Parameters
    ----------
    loop : RotorLoop
        The discrete loop.
    w : array_like, optional
        Frequencies in rad/sample.

    Returns
    -------
    w : numpy.ndarray, shape (nw,)
        The frequencies.
    H : numpy.ndarray of complex, shape (nw, 4, 4)
        The symbol of the lifted plant at ``w``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.rotor import loop_symbol, rotor_loop
    >>> w, H = loop_symbol(rotor_loop(speed=0.0), [1e-4])
    >>> H.shape, bool(np.allclose(H[0], np.diag(np.diag(H[0])), atol=1e-3))  # decoupled near DC
    ((1, 4, 4), True)
    """
    w = np.geomspace(1e-4, np.pi, 2048) if w is None else as_vector(w, "w")
    H = np.asarray(ct.frequency_response(loop.setpoint_to_x, w / loop.dt).complex)
    return w, np.moveaxis(H, -1, 0) * np.exp(1j * w)[:, None, None]


def symbol_maps(loop: RotorLoop, beta: float, q: float = ROTOR_Q, w=None, *,
                H: np.ndarray | None = None) -> dict:
    """The ``N -> infinity`` picture: singular values of the maps' symbols on a grid.

    Gains normalized by the grid maxima (``sup |Ghat_ii|^2``, ``sup sigma_max(Ghat)^2``), the
    ``N -> infinity`` limits of the finite-window norms. A grid estimate, not a bound.
    Returns ``w`` and per frequency: ``per_axis`` (``|q (1 - gamma_i |Ghat_ii|^2)|``, shape
    ``(nw, 4)``), ``coupled`` and ``centralized`` (``sigma_max``). ``H`` (from
    :func:`loop_symbol` on the same ``w``) skips the frequency response.

    Parameters
    ----------
    loop : RotorLoop
        The discrete loop.
    beta : float
        Normalized gain in ``(0, 2)``.
    q : float
        Forgetting factor in ``(0, 1]`` (default :data:`ROTOR_Q`).
    w : array_like, optional
        Frequencies in rad/sample (default: :func:`loop_symbol`'s grid).
    H : numpy.ndarray, optional
        The symbol on ``w`` (keyword-only).

    Returns
    -------
    dict
        ``"w"``, ``"per_axis"`` ``(nw, 4)``, ``"coupled"`` ``(nw,)``, ``"centralized"``
        ``(nw,)``.

    Raises
    ------
    ParameterError
        ``beta`` outside ``(0, 2)`` or ``q`` outside ``(0, 1]``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.rotor import rotor_loop, symbol_maps
    >>> s = symbol_maps(rotor_loop(speed=6000.0), 1.0, w=np.geomspace(1e-3, np.pi, 64))
    >>> s["per_axis"].shape, bool(s["per_axis"].max() <= 0.99 + 1e-9)   # per axis <= q
    ((64, 4), True)
    """
    beta, q = _beta(beta), _q(q)
    if H is None:
        w, H = loop_symbol(loop, w)
    else:
        w = as_vector(w, "w")
    d = np.einsum("kii->ki", H)
    gam = beta / np.max(np.abs(d) ** 2, axis=0)
    per_axis = np.abs(q * (1 - gam * np.abs(d) ** 2))
    Ldiag = np.zeros_like(H)
    idx = np.arange(H.shape[1])
    Ldiag[:, idx, idx] = gam * np.conj(d)
    eye = np.eye(H.shape[1])
    coupled = np.linalg.svd(q * (eye - H @ Ldiag), compute_uv=False)[:, 0]
    sv = np.linalg.svd(H, compute_uv=False)
    gc = beta / np.max(sv[:, 0]) ** 2
    central = np.max(np.abs(q * (1 - gc * sv ** 2)), axis=1)
    return {"w": w, "per_axis": per_axis, "coupled": coupled, "centralized": central}


def asymptotic_critical_gain(loop: RotorLoop, q: float = ROTOR_Q, w=None, *,
                             tol: float = 1e-3, H: np.ndarray | None = None) -> float:
    """The smallest ``beta`` with ``max_w sigma_max`` of the coupled symbol ``>= 1`` (grid).

    ``inf`` when no ``beta`` below 2 fails on the grid. ``H`` (from :func:`loop_symbol`
    on the same ``w``) skips the frequency response.

    Parameters
    ----------
    loop : RotorLoop
        The discrete loop.
    q : float
        Forgetting factor in ``(0, 1]`` (default :data:`ROTOR_Q`).
    w : array_like, optional
        Frequencies in rad/sample (default: :func:`loop_symbol`'s grid).
    tol : float
        Width of the final bracket in ``beta`` (keyword-only).
    H : numpy.ndarray, optional
        The symbol on ``w`` (keyword-only).

    Returns
    -------
    float
        The upper end of the final bracket, or ``inf`` (a grid estimate, not a bound).

    Raises
    ------
    ParameterError
        ``q`` outside ``(0, 1]`` or ``tol`` not positive.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.rotor import asymptotic_critical_gain, rotor_loop, symbol_maps
    >>> loop = rotor_loop(speed=6000.0)
    >>> w = np.geomspace(1e-3, np.pi, 64)
    >>> b = asymptotic_critical_gain(loop, w=w, tol=0.01)
    >>> bool(symbol_maps(loop, b, w=w)["coupled"].max() >= 1)
    True
    >>> bool(symbol_maps(loop, b - 0.01, w=w)["coupled"].max() < 1)
    True
    """
    q, tol = _q(q), as_positive(tol, "tol")
    if H is None:
        w, H = loop_symbol(loop, w)
    else:
        w = as_vector(w, "w")

    def fails(beta):
        return symbol_maps(loop, beta, q, w, H=H)["coupled"].max() >= 1

    lo, hi = tol, 2 - tol
    if not fails(hi):
        return float("inf")
    while hi - lo > tol:
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if fails(mid) else (mid, hi)
    return hi


__all__ = ["ROTOR_N", "ROTOR_Q", "diagonal_channels", "decentralized_learning",
           "centralized_learning", "decentralized_norm_optimal", "centralized_norm_optimal",
           "error_map", "ILCComparison", "compare_ilc", "compare_norm_optimal",
           "EveryNGains", "every_n_gains", "coupled_norm", "critical_gain", "lifted_trials",
           "loop_symbol", "symbol_maps", "asymptotic_critical_gain", "ROTOR_Q_CUTOFF",
           "ROTOR_N_CAUSAL", "lowpass_q", "CausalComparison", "compare_p_type"]
