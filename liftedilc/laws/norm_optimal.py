"""Norm-optimal ILC (Amann, Owens & Rogers 1996; Gunnarsson & Norrlof 2001).

:class:`NormOptimalLaw` minimizes
``J = we |e_{k+1}|^2 + wdu |u_{k+1} - u_k|^2 + wu |u_{k+1}|^2`` with
``e_{k+1} = e_k - G (u_{k+1} - u_k)``. Closed form
``du = (we G^T G + (wdu + wu) I)^-1 (we G^T e_k - wu u_k)`` (dense, small N), or an O(N)
**Riccati sweep** (:func:`riccati_sweep`): the same problem as a time-varying LQ tracking
problem on the state-space model of ``G`` (backward Riccati recursion, forward rollout);
they agree to rounding. The closed form never inverts ``G`` (``cond(G)`` grows like
``3.7^N`` for the AMB because of the sampling zero near -3.73):
``we G^T G + (wdu + wu) I`` is positive definite with condition number at most
``1 + we |G|^2 / (wdu + wu)``. On an *open-loop unstable* plant the lifted ``G`` grows like
``exp(201.6 t)`` (AMB) over the trial: at N = 6000 (60 ms) both the closed form and the
sweep lose digits (optimality residual ~1e-2 measured); on a strongly unstable plant the
factorization fails outright (:class:`~liftedilc.errors.NumericalError`). Apply
norm-optimal ILC to the stabilized loop (``G_c``), where the sweep satisfies the
optimality condition to ~4e-11 at N = 6000 in 0.3 s.

The law is bound to its plant (``NormOptimalLaw(G, we=..., wdu=...)``, or
``NormOptimalLaw(we=..., wdu=...).for_plant(G)`` when the weights are known first) and
updates as every :class:`~liftedilc.laws.base.LearningLaw` does: ``law.update(u, e)``.

Trial maps (``u_{k+1} = L_u u_k + L_e e_k`` with the model ``G_m`` the law was bound to,
applied to the plant ``G``): ``T_u = L_u - L_e G``; for ``wu = 0`` (``L_u = I``, an
incremental law) ``T_e = I - G L_e``; for ``wu > 0`` the error map of deviations from the
fixed point is ``G T_u G^-1``, which equals ``wdu (we G G^T + (wdu + wu) I)^-1`` when
``G = G_m`` (no inverse of ``G`` needed).

**Weight matrices** (MIMO, ``docs/theory/mimo-laws.md``): for a ``p x m`` plant (a block
operator, time-major) ``we`` may be a ``p x p`` and ``wdu``, ``wu`` ``m x m`` symmetric
matrices, applied at every sample (``W_e = I_N (x) we`` etc.): ``we`` positive definite,
``wdu``, ``wu`` positive semidefinite with ``wdu + wu`` positive definite. The closed form
becomes ``du = (G^T W_e G + W_du + W_u)^-1 (G^T W_e e_k - W_u u_k)``, the sweep a
time-varying LQ problem with matrix weights on the block realization (the formulation of
Amann, Owens & Rogers 1996, "Iterative learning control for discrete-time systems with
exponential rate of convergence", IEE Proc. Control Theory Appl. 143(2), 217-224: the
optimal input change is a Riccati state feedback plus a feedforward from the previous
trial's error). A scalar weight is ``s I``; scalar weights on a block plant use the
scalar formulas. The error map of a ``wu != 0`` law is ``G T_u G^-1`` (a triangular solve;
``None`` when ``p != m``, where ``G`` has no inverse).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import KW_ONLY, dataclass, field, replace

import numpy as np
import scipy.linalg as sla
import scipy.signal as sig

from liftedilc._validate import as_matrix, as_positive, as_signal, check_choice
from liftedilc.errors import DimensionError, NumericalError, ParameterError, SystemTypeError
from liftedilc.operators.base import as_operator

from ._maps import blocks_of, check_square, dense, operator_record, samples_of, shape_of
from .base import LawMaps

#: Largest N for which :meth:`NormOptimalLaw.update` uses the dense closed form with
#: ``method="auto"``; above it, the Riccati sweep.
NORM_OPTIMAL_DENSE_MAX_N = 1500

#: Relative change of the Riccati matrix below which the backward sweep freezes its gains.
RICCATI_CONVERGED_RTOL = 1e-15

NORM_OPTIMAL_METHODS = ("auto", "dense", "riccati")


_NO_PLANT = ("this NormOptimalLaw has no plant: give it as NormOptimalLaw(G, we=..., "
             "wdu=...) or bind it with for_plant(G)")


@dataclass(frozen=True)
class NormOptimalLaw:
    """Norm-optimal ILC weights: ``J = we|e|^2 + wdu|du|^2 + wu|u|^2`` (scalars).

    Parameters
    ----------
    G : operator or None
        The lifted plant the law is bound to; ``None``: weights only, to be bound with
        :meth:`for_plant` before the law updates.
    we, wdu, wu : float or matrix
        Weights (keyword-only) of the next error, the input change and the input: numbers,
        or (for a ``p x m`` block plant) a ``p x p`` ``we`` and ``m x m`` ``wdu``, ``wu`` per
        sample (stored as nested tuples; see the module docs).

    Raises
    ------
    ParameterError
        If ``we`` is not positive (definite), ``wdu`` or ``wu`` is negative (not positive
        semidefinite), ``wdu + wu`` is zero (singular), or a weight matrix is not
        symmetric.
    NonFiniteError
        If a weight is NaN or infinite.
    DimensionError
        If ``wdu`` and ``wu`` matrices differ in size, or a bound single-channel plant is
        not square.

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc import NormOptimalLaw, lift
    >>> G = lift(ct.tf([1], [1, 1]), 50, dt=0.1)
    >>> law = NormOptimalLaw(G, we=1.0, wdu=1e-2)
    >>> e = np.ones(50); u = np.zeros(50)
    >>> a = law.update(u, e, method="dense"); b = law.update(u, e, method="riccati")
    >>> bool(np.allclose(a, b, rtol=1e-9, atol=0))
    True
    >>> bool(np.array_equal(NormOptimalLaw(we=1.0, wdu=1e-2).for_plant(G).update(
    ...     u, e, method="dense"), a))
    True

    Weight matrices on a 2 x 2 plant (stacked time-major signals):

    >>> P = ct.ss([[0.5, 0.1], [0.0, 0.7]], np.eye(2), [[1.0, 0.2], [0.0, 1.0]],
    ...           np.zeros((2, 2)), 0.1)
    >>> G2 = lift(P, 30)
    >>> law2 = NormOptimalLaw(G2, we=[[2.0, 0.5], [0.5, 1.0]], wdu=np.diag([1e-2, 1e-3]))
    >>> e2, u2 = np.ones(60), np.zeros(60)
    >>> a2 = law2.update(u2, e2, method="dense")
    >>> bool(np.allclose(a2, law2.update(u2, e2, method="riccati"), rtol=1e-9, atol=0))
    True
    """

    G: object = field(default=None, compare=False, repr=False)
    _: KW_ONLY
    we: float = 1.0
    wdu: float = 0.0
    wu: float = 0.0

    def __post_init__(self):
        if isinstance(self.G, (numbers.Number, list, tuple)):
            raise SystemTypeError(f"G must be a lifted operator (e.g. from lift()), got "
                                  f"{type(self.G).__name__}; the weights are keyword-only "
                                  "(we=, wdu=, wu=)")
        if any(not _is_number(w) for w in (self.we, self.wdu, self.wu)):
            _check_weight_matrices(self)
        else:
            _weight(self.we, "we", allow_zero=False)
            _weight(self.wdu, "wdu")
            _weight(self.wu, "wu")
            if self.wdu + self.wu == 0:
                raise ParameterError("wdu + wu must be > 0: without input weights the optimum "
                                     "is plant inversion, which explodes (sampling zeros)")
        if self.G is not None and blocks_of(self.G) == (1, 1):
            n = shape_of(self.G)[0]
            check_square(self.G, n, "G")

    @property
    def matrix_weights(self) -> bool:
        """True when a weight is a matrix (then the matrix formulas are used)."""
        return any(not _is_number(w) for w in (self.we, self.wdu, self.wu))

    def _wu_zero(self) -> bool:
        return not np.any(np.asarray(self.wu, dtype=float))

    # -- the LearningLaw protocol --------------------------------------------------------
    def for_plant(self, G) -> NormOptimalLaw:
        """A copy bound to the lifted plant ``G`` (then ``update(u, e)`` needs no plant)."""
        return replace(self, G=G)

    @property
    def N(self) -> int:
        if self.G is None:
            raise SystemTypeError(_NO_PLANT)
        return samples_of(self.G)

    @property
    def name(self) -> str:
        if self.matrix_weights:
            return "norm-optimal (weight matrices " + ", ".join(
                f"{n} {_size(w)}" for n, w in (("we", self.we), ("wdu", self.wdu),
                                               ("wu", self.wu))) + ")"
        return f"norm-optimal (we={self.we:g}, wdu={self.wdu:g}, wu={self.wu:g})"

    realtime = None

    def record(self) -> dict:
        def num(w):
            return float(w) if _is_number(w) else [list(map(float, r)) for r in w]
        return {"family": "norm_optimal", "name": self.name, "we": num(self.we),
                "wdu": num(self.wdu), "wu": num(self.wu),
                "plant": None if self.G is None else operator_record(self.G)}

    def trial_maps(self, G) -> LawMaps:
        """Error and input maps of the law (its model: the bound plant, else ``G``) on ``G``.

        Raises
        ------
        NumericalError
            When the dense closed form cannot be factorized (see :meth:`operators`), or the
            error map ``G T_u G^-1`` of a ``wu > 0`` law on another plant overflows.
        """
        return self._trial_maps(G)

    def _own(self, G, model, Gd: np.ndarray) -> bool:
        """Scalar weights and the law's model is ``G``: the maps have closed forms in the
        singular values of ``G`` (what :func:`norm_enclosure` bounds)."""
        return not self.matrix_weights and (model is G or np.array_equal(_dense(model), Gd))

    def _trial_maps(self, G, svd: tuple | None = None) -> LawMaps:
        """:meth:`trial_maps`, with the SVD of ``G`` when the caller has it."""
        model = G if self.G is None else self.G
        N = shape_of(model)[0]
        if blocks_of(model) == (1, 1):
            check_square(G, N, "the lifted plant G", " (the law's plant)")
        elif shape_of(G) != shape_of(model):
            raise DimensionError(f"the lifted plant G must have the law's plant's shape "
                                 f"{shape_of(model)}, got {shape_of(G)}")
        _check_weight_sizes(self, G)
        Gd = _dense(G)
        L_u, L_e = self.operators(model)
        Tu = L_u - L_e @ Gd
        own = self._own(G, model, Gd)
        if self._wu_zero():
            Te = _error_by_svd(Gd, self.we, self.wdu, self.wdu, svd) if own else None
            return LawMaps(error=np.eye(N) - Gd @ L_e if Te is None else Te, input=Tu,
                           exact=True, incremental=True)
        if Gd.shape[0] != Gd.shape[1]:
            return LawMaps(error=None, input=Tu, exact=True, incremental=False)
        if own:
            Te = _error_by_svd(Gd, self.we, self.wdu, self.wdu + self.wu, svd)
            if Te is None:
                Te = self.wdu * _spd_solve(self.we * Gd @ Gd.T + (self.wdu + self.wu)
                                           * np.eye(N), np.eye(N), "we G G^T + (wdu + wu) I")
        else:
            Te = _similar(Gd, Tu)
        return LawMaps(error=Te, input=Tu, exact=True, incremental=False)

    # -- certificates of the exact maps --------------------------------------------------
    def norm_enclosure(self, G=None, *, space: str = "error") -> NormEnclosure | None:
        """Rigorous enclosure of ``||T||_2`` of the law's exact map on ``G`` (or ``None``).

        :func:`norm_enclosure` of the plant with the law's weights, when the map has the
        closed form it bounds: scalar weights and the law's model is ``G`` (the bound
        plant, or ``G`` when unbound). ``None`` otherwise (matrix weights, or a model
        other than ``G``): no bound on the formed matrix's construction error is proven.

        Parameters
        ----------
        G : operator, optional
            The lifted plant (default: the bound plant).
        space : {"error", "input"}
            Which trial map: ``T_e`` (``LawMaps.error``) or ``T_u`` (``LawMaps.input``).

        Returns
        -------
        NormEnclosure or None

        Examples
        --------
        >>> import control as ct
        >>> from liftedilc import NormOptimalLaw, lift
        >>> G = lift(ct.tf([1], [1, -0.9], 1.0), 30)
        >>> enc = NormOptimalLaw(G, we=1.0, wdu=0.1).norm_enclosure()
        >>> bool(enc.upper - enc.lower < 1e-9)
        True
        >>> NormOptimalLaw(G, we=1.0, wdu=0.1).norm_enclosure(G * 2.0) is None
        True
        """
        check_choice(space, "space", NORM_SPACES)
        G = self._plant(G)
        model = G if self.G is None else self.G
        if not self._own(G, model, _dense(G)):
            return None
        return norm_enclosure(G, we=self.we, wdu=self.wdu, wu=self.wu, space=space)

    def map_with_enclosure(self, G=None, *, space: str = "error") -> tuple:
        """The trial map as :meth:`trial_maps` forms it and the enclosure of the exact one.

        One SVD of ``G`` serves both (when the map is formed from it).
        :func:`liftedilc.certification.certify_norm_optimal` certifies the pair.

        Parameters
        ----------
        G : operator, optional
            The lifted plant (default: the bound plant).
        space : {"error", "input"}
            ``T_e`` or ``T_u``.

        Returns
        -------
        T : ndarray
            The formed map, bit for bit ``trial_maps(G).error`` (or ``.input``).
        enclosure : NormEnclosure or None
            :func:`norm_enclosure` of the exact map; ``None`` where none is proven.
        why : str
            Why there is none (``""`` with an enclosure).

        Raises
        ------
        InvalidChoiceError
            For another ``space``.
        SystemTypeError
            When the error map is not defined (``wu > 0`` on a non-square block plant).

        Examples
        --------
        >>> import control as ct
        >>> from liftedilc import NormOptimalLaw, lift
        >>> G = lift(ct.tf([1], [1, -0.9], 1.0), 40)
        >>> T, enc, why = NormOptimalLaw(G, we=1.0, wdu=1e-2).map_with_enclosure()
        >>> T.shape, bool(enc.lower <= enc.upper < 1), why
        ((40, 40), True, '')
        """
        check_choice(space, "space", NORM_SPACES)
        G = self._plant(G)
        model = G if self.G is None else self.G
        Gd = _dense(G)
        own = self._own(G, model, Gd)
        svd = _svd(Gd) if own else None
        maps = self._trial_maps(G, svd)
        T = maps.error if space == "error" else maps.input
        if T is None:
            raise SystemTypeError("the error map of a wu > 0 law is not defined on a "
                                  "non-square plant: certify space='input'")
        if not own:
            return T, None, ("matrix weights" if self.matrix_weights
                             else "the law's model is not the plant G")
        return T, norm_enclosure(G, we=self.we, wdu=self.wdu, wu=self.wu, space=space,
                                 svd=svd), ""

    # -- closed form ---------------------------------------------------------------------
    def _M(self, Gd: np.ndarray) -> np.ndarray:
        N = Gd.shape[1]
        if self.matrix_weights:
            return Gd.T @ _per_sample(self.we, Gd) + _kron_eye(
                np.asarray(self.wdu, float) + np.asarray(self.wu, float), N)
        return self.we * Gd.T @ Gd + (self.wdu + self.wu) * np.eye(N)

    def _factor(self, Gd: np.ndarray):
        return _cho_factor(self._M(Gd), "we G^T G + (wdu + wu) I")

    def operators(self, G=None):
        """Dense ``(L_u, L_e)`` with ``u_{k+1} = L_u u_k + L_e e_k`` (closed form).

        Raises
        ------
        NumericalError
            When ``we G^T G + (wdu + wu) I`` overflows or is not numerically positive
            definite (a strongly unstable plant over a long trial).
        """
        _check_weight_sizes(self, self._plant(G))
        Gd = _dense(self._plant(G))
        cf = self._factor(Gd)
        if self.matrix_weights:
            n = Gd.shape[1]
            L_e = sla.cho_solve(cf, _per_sample(self.we, Gd).T)   # W_e symmetric
            L_u = np.eye(n) - sla.cho_solve(cf, _kron_eye(np.asarray(self.wu, float), n))
            return L_u, L_e
        L_e = sla.cho_solve(cf, self.we * Gd.T)
        n = Gd.shape[1]                # the input space: columns (a block plant N p x N m)
        L_u = np.eye(n) - self.wu * sla.cho_solve(cf, np.eye(n))
        return L_u, L_e

    def learning_matrix(self, G=None) -> np.ndarray:
        """``L_e = (we G^T G + (wdu + wu) I)^-1 we G^T`` (dense)."""
        return self.operators(G)[1]

    def update(self, u, e, *, method: str = "auto") -> np.ndarray:
        """Next input ``u_{k+1}`` from ``u_k`` and ``e_k`` (dense or Riccati) on the plant.

        ``method``: ``"dense"`` (closed form), ``"riccati"`` (:func:`riccati_sweep`) or
        ``"auto"`` (dense up to :data:`NORM_OPTIMAL_DENSE_MAX_N` samples).
        """
        G = self._plant(None)
        check_choice(method, "method", NORM_OPTIMAL_METHODS)
        _check_weight_sizes(self, G)
        N, n_u = shape_of(G)
        u = as_signal(u, "u", n_u)
        e = as_signal(e, "e", N)
        if method == "auto":
            method = "dense" if N <= NORM_OPTIMAL_DENSE_MAX_N else "riccati"
        if method == "dense":
            Gd = _dense(G)
            if self.matrix_weights:
                rhs = Gd.T @ _per_sample(self.we, e) - _per_sample(self.wu, u)
            else:
                rhs = self.we * Gd.T @ e - self.wu * u
            return u + sla.cho_solve(self._factor(Gd), rhs)
        return u + riccati_sweep(G, e, u, we=self.we, wdu=self.wdu, wu=self.wu)

    def trial_operator_u(self, G=None) -> np.ndarray:
        """Input-space trial map ``u_{k+1} - u* = M^-1 wdu (u_k - u*)``, dense."""
        Gd = _dense(self._plant(G))
        if self.matrix_weights:
            wdu = _kron_eye(np.asarray(self.wdu, float), Gd.shape[1])
            return _spd_solve(self._M(Gd), wdu, "we G^T G + (wdu + wu) I")
        return self.wdu * _spd_solve(self._M(Gd), np.eye(Gd.shape[0]),
                                     "we G^T G + (wdu + wu) I")

    def _plant(self, G):
        if G is not None:
            return G
        if self.G is None:
            raise SystemTypeError(_NO_PLANT)
        return self.G


def _is_number(w) -> bool:
    return isinstance(w, numbers.Real) and not isinstance(w, bool)


def _size(w) -> str:
    return "scalar" if _is_number(w) else f"{len(w)}x{len(w)}"


def _matrix_weight(value, name: str) -> np.ndarray:
    """A symmetric weight matrix (finite, square) as a float array."""
    if _is_number(value):
        return np.array([[_weight(value, name)]])
    W = as_matrix(value, name, square=True)
    if not np.allclose(W, W.T, rtol=1e-12, atol=0):
        raise ParameterError(f"{name} must be symmetric, got max |W - W^T| = "
                             f"{float(np.max(np.abs(W - W.T))):.3g}")
    return 0.5 * (W + W.T)


def _min_eig(W: np.ndarray) -> float:
    return float(np.linalg.eigvalsh(W)[0])


def _check_weight_matrices(law) -> None:
    """Validate matrix weights and store them as nested tuples (hashable, comparable)."""
    mats = {n: _matrix_weight(getattr(law, n), n) for n in ("we", "wdu", "wu")}
    scalar = {n: _is_number(getattr(law, n)) for n in mats}
    if not (scalar["wdu"] and scalar["wu"]):
        # A scalar next to a matrix partner stands for s I of the partner's size.
        m = next(mats[n].shape[0] for n in ("wdu", "wu") if not scalar[n])
        for n in ("wdu", "wu"):
            if scalar[n]:
                mats[n] = mats[n][0, 0] * np.eye(m)
            elif mats[n].shape[0] != m:
                raise DimensionError(f"wdu and wu must both be m x m (m inputs), got "
                                     f"{mats['wdu'].shape} and {mats['wu'].shape}")
    if _min_eig(mats["we"]) <= 0:
        raise ParameterError(f"we must be positive definite, got smallest eigenvalue "
                             f"{_min_eig(mats['we']):.3g}")
    for n in ("wdu", "wu"):
        if _min_eig(mats[n]) < -1e-14 * max(1.0, float(np.max(np.abs(mats[n])))):
            raise ParameterError(f"{n} must be positive semidefinite, got smallest "
                                 f"eigenvalue {_min_eig(mats[n]):.3g}")
    if _min_eig(mats["wdu"] + mats["wu"]) <= 0:
        raise ParameterError("wdu + wu must be positive definite: without input weights in "
                             "some input direction the optimum is plant inversion there")
    for n, W in mats.items():
        if W.shape != (1, 1) or not scalar[n]:
            object.__setattr__(law, n, tuple(tuple(float(x) for x in r) for r in W))


def _check_weight_sizes(law, G) -> None:
    """Matrix weights must match the plant's channels (``we`` p x p, ``wdu``/``wu`` m x m)."""
    if not law.matrix_weights:
        return
    p, m = blocks_of(G)
    for n, k in (("we", p), ("wdu", m), ("wu", m)):
        w = getattr(law, n)
        if not _is_number(w) and len(w) != k:
            raise DimensionError(
                f"{n} is {len(w)} x {len(w)} but the plant has {p} outputs and {m} inputs "
                "(a raw array counts as one channel: wrap it as DenseOperator(G, "
                "blocks=(p, m)))")


def _per_sample(W, X: np.ndarray) -> np.ndarray:
    """``(I_N (x) W) X`` for time-major stacked ``X`` (rows ``N k``), ``W`` ``k x k``."""
    if _is_number(W):
        return float(W) * X
    W = np.asarray(W, dtype=float)
    k = W.shape[0]
    Xr = X.reshape((X.shape[0] // k, k) + X.shape[1:])
    return np.einsum("ab,nb...->na...", W, Xr).reshape(X.shape)


def _kron_eye(W: np.ndarray, n: int) -> np.ndarray:
    """``I_{n/k} (x) W`` (block diagonal, ``n`` rows)."""
    W = np.atleast_2d(W)
    return np.kron(np.eye(n // W.shape[0]), W)


def _weight(value, name: str, *, allow_zero: bool = True) -> float:
    """A weight is a number: out of range is a :class:`ParameterError`."""
    try:
        return as_positive(value, name, allow_zero=allow_zero)
    except DimensionError as exc:
        raise ParameterError(str(exc)) from None


def _dense(G) -> np.ndarray:
    Gd = dense(G)
    if not np.all(np.isfinite(Gd)):
        raise NumericalError("the lifted plant G has non-finite entries (it overflows over "
                             "the trial: an unstable plant); stabilize it first")
    return Gd


def _cho_factor(M: np.ndarray, what: str):
    if not np.all(np.isfinite(M)):
        raise NumericalError(f"{what} overflows (max |G| = {_growth(M)}): the lifted plant "
                             "grows too fast over the trial (an unstable plant); apply "
                             "norm-optimal ILC to the stabilized loop")
    try:
        return sla.cho_factor(M)
    except np.linalg.LinAlgError as exc:
        raise NumericalError(
            f"{what} is not numerically positive definite ({exc}; its largest entry is "
            f"{float(np.max(np.abs(M))):.3e} against the input weight): the lifted plant grows "
            "too fast over the trial (an unstable plant). Apply norm-optimal ILC to the "
            "stabilized loop, or use method='riccati' on a realized plant") from exc


#: ``(we ||G||^2 + w) / w`` from which the error map is formed from the SVD of ``G``
#: instead of by a solve: the solve (and the cancellation in ``I - G L_e``) errs by about
#: that ratio times ``eps`` relative to ``||T||`` (``1e14`` gave 0.2 %, a certificate's
#: bracket missed the law's norm); the SVD's singular values enter unsquared.
NORM_OPTIMAL_SVD_COND = 1e6


def _svd(Gd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``U, s, V^T`` of ``G`` (full matrices, ``gesdd``): the one SVD of the error map and
    of its norm enclosure (:func:`norm_enclosure`), so that both see the same factors."""
    try:
        return sla.svd(Gd, full_matrices=True, lapack_driver="gesdd")
    except (np.linalg.LinAlgError, sla.LinAlgError):
        # gesdd fails to converge on rare matrices; the QR-iteration driver does not.
        return sla.svd(Gd, full_matrices=True, lapack_driver="gesvd")


def _error_by_svd(Gd: np.ndarray, we: float, wdu: float, w: float,
                  svd: tuple | None = None) -> np.ndarray | None:
    """``wdu (we G G^T + w I)^-1`` as ``U diag(wdu / (we s^2 + w)) U^T`` from the SVD of
    ``G`` when ``w`` is small against ``we ||G||^2`` (:data:`NORM_OPTIMAL_SVD_COND`), else
    ``None`` (the caller's solve is as accurate and cheaper). With ``w = wdu`` it is the
    error map ``I - G L_e`` of a ``wu = 0`` law (push-through identity), formed without
    the cancellation of ``I - G L_e``. ``svd``: :func:`_svd` of ``Gd`` when the caller
    has it (the same factors, so the same matrix bit for bit)."""
    # A cheap bound first (||G||_2^2 <= ||G||_1 ||G||_inf), the SVD's own s_max then.
    g1 = float(np.max(np.abs(Gd).sum(axis=0))) * float(np.max(np.abs(Gd).sum(axis=1)))
    if (we * g1 + w) / w < NORM_OPTIMAL_SVD_COND:
        return None
    U, sv, _ = _svd(Gd) if svd is None else svd
    s2 = np.zeros(U.shape[0])
    s2[:sv.size] = sv**2
    if (we * s2.max() + w) / w < NORM_OPTIMAL_SVD_COND:
        return None
    return (U * (wdu / (we * s2 + w))) @ U.T


#: The trial maps :func:`norm_enclosure` bounds: ``T_e`` and ``T_u``.
NORM_SPACES = ("error", "input")

_U = 2.0**-53                      # unit roundoff of float64
#: Relative slack on every scalar formula of the enclosure: covers the roundings of a
#: chain of up to ~60 floating-point operations (each errs by at most ``u`` relative).
_SLACK = 128 * _U


def _gamma(n: int) -> float:
    """``gamma_n = n u / (1 - n u)``: a sum of ``n`` products errs by at most ``gamma_n``
    times the sum of their moduli (Higham, Accuracy and Stability, Lemma 3.1, any order)."""
    return n * _U / (1 - n * _U)


def _fro_up(X: np.ndarray) -> float:
    """An upper bound on ``||X||_F`` from its computed value: the sum of ``n`` squares errs
    by ``gamma_n`` relative, the square root by ``u``; underflow of a square by at most the
    smallest subnormal each (``sqrt(n) 2^-537`` after the root)."""
    n = int(X.size)
    return float(np.linalg.norm(X)) * (1 + _gamma(n + 2)) + math.sqrt(n) * 2.0**-537


@dataclass(frozen=True)
class NormEnclosure:
    """A rigorous enclosure of ``||T||_2`` of a norm-optimal law's exact trial map.

    Returned by :func:`norm_enclosure`; :func:`~liftedilc.certification.certify` widens a
    certificate's bracket to contain it (``exact_norm=``) and stores its record
    (:func:`liftedilc.certification.exact_map.exact_map_record`).

    Parameters
    ----------
    lower, upper : float
        ``f(s_hi) <= ||T||_2 <= f(s_lo)``, ``f(s) = wdu / (we s^2 + wdu + wu)``.
    s_min : tuple of float
        ``(s_lo, s_hi)``: the proven enclosure of ``s_min(G)`` over the map's dimension.
    svd_min : float
        The computed smallest singular value (0 when ``G`` has fewer columns, resp. rows,
        than the map's dimension: then ``s_min = 0`` exactly).
    residual : float
        Proven bound on ``||G - U S V^T||_2`` (the SVD's backward error, with the rounding
        of computing it).
    orthogonality : tuple of float
        Proven bounds on ``||U^T U - I||_2`` and ``||V^T V - I||_2``.
    space : str
        ``"error"`` (``T_e``) or ``"input"`` (``T_u``).
    we, wdu, wu : float
        The law's weights.
    plant : object
        The lifted plant ``G`` (for the certificate's record and its verification).

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc import lift
    >>> from liftedilc.laws.norm_optimal import norm_enclosure
    >>> enc = norm_enclosure(lift(ct.tf([1], [1, -0.5], 1.0), 20), we=1.0, wdu=1.0)
    >>> bool(0 < enc.lower <= enc.upper < 1), enc.space
    (True, 'error')
    """

    lower: float
    upper: float
    s_min: tuple
    svd_min: float
    residual: float
    orthogonality: tuple
    space: str
    we: float
    wdu: float
    wu: float
    plant: object = field(repr=False, compare=False)

    @property
    def dimension(self) -> int:
        """Rows of the map bounded: ``G``'s rows for ``T_e``, its columns for ``T_u``."""
        return int(shape_of(self.plant)[0 if self.space == "error" else 1])

    @property
    def method(self) -> str:
        """What the enclosure rests on (stored and printed with the certificate)."""
        T = "T_e = wdu (we G G^T + w I)^-1" if self.space == "error" else \
            "T_u = wdu (we G^T G + w I)^-1"
        return (f"norm-optimal exact map {T}, w = wdu + wu: ||T||_2 = f(s_min(G)), "
                f"f(s) = wdu / (we s^2 + w), s_min(G) in [{self.s_min[0]:.12g}, "
                f"{self.s_min[1]:.12g}] by Weyl on the SVD of G (backward error <= "
                f"{self.residual:.3g}, orthogonality loss <= {max(self.orthogonality):.3g}, "
                "rounding of both bounded by gamma_n)")


def norm_enclosure(G, *, we: float, wdu: float, wu: float = 0.0, space: str = "error",
                   svd: tuple | None = None) -> NormEnclosure:
    """Proven ``[lower, upper]`` on ``||T||_2`` of a norm-optimal law's exact trial map.

    With scalar weights and the law's model ``G``, both trial maps are functions of the
    singular values of ``G``: ``T_e = wdu (we G G^T + w I)^-1`` (``w = wdu + wu``; for
    ``wu = 0`` this is ``I - G L_e``) and ``T_u = L_u - L_e G = wdu (we G^T G + w I)^-1``,
    so ``||T||_2 = f(s_min)``, ``f(s) = wdu / (we s^2 + w)`` (decreasing), ``s_min`` over
    the map's dimension (rows of ``G`` for ``T_e``, columns for ``T_u``; zero when ``G``
    has fewer columns, resp. rows). From the computed SVD ``G ~ U S V^T``:

    * Weyl: ``|s_i(G) - s_i(U S V^T)| <= r``, ``r`` a proven bound on ``||G - U S V^T||_2``
      (the computed residual's Frobenius norm plus ``gamma_k ||U S||_F ||V||_F`` for the
      rounding of forming it);
    * ``s_i(U S V^T)`` lies in ``s_i(S) [sqrt((1 - e_U)(1 - e_V)), sqrt((1 + e_U)(1 +
      e_V))]``, ``e_U >= ||U^T U - I||_2`` likewise proven (``s_min(U)^2 =
      lambda_min(U^T U)``);

    so ``s_min(G)`` is in ``[s_lo, s_hi]`` and ``||T||_2`` in ``[f(s_hi), f(s_lo)]``. The
    SVD's error enters ``s`` absolutely (``r ~ N^1.5 eps ||G||``), unsquared: near ``f =
    1`` (``we s_min^2 << wdu``) the width is about ``2 we s_min r / wdu``. Cost: the SVD of
    ``G`` (unless given) and three ``N x N`` matrix products.

    Parameters
    ----------
    G : operator or ndarray
        The lifted plant (a block plant ``N p x N m`` too).
    we, wdu, wu : float
        Scalar weights of :class:`NormOptimalLaw`.
    space : {"error", "input"}
        ``T_e`` or ``T_u``.
    svd : tuple, optional
        ``(U, s, V^T)`` of ``G`` (full matrices) when the caller has it; any factors are
        fine: the bound is a posteriori.

    Returns
    -------
    NormEnclosure

    Raises
    ------
    ParameterError
        For a weight out of range (``we > 0``, ``wdu, wu >= 0``, ``wdu + wu > 0``).
    InvalidChoiceError
        For another ``space``.
    NumericalError
        For a plant with non-finite entries.

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc import lift
    >>> from liftedilc.laws.norm_optimal import norm_enclosure
    >>> G = lift(ct.tf([1], [1, -0.9], 1.0), 30)
    >>> enc = norm_enclosure(G, we=1.0, wdu=0.1)
    >>> s = np.linalg.svd(G.to_dense(), compute_uv=False).min()
    >>> bool(enc.lower <= 0.1 / (s**2 + 0.1) <= enc.upper), bool(enc.upper - enc.lower < 1e-9)
    (True, True)
    """
    check_choice(space, "space", NORM_SPACES)
    if not all(_is_number(w) for w in (we, wdu, wu)):
        raise ParameterError("norm_enclosure takes scalar weights (matrix weights have no "
                             "closed form in the singular values of G)")
    we = _weight(we, "we", allow_zero=False)
    wdu = _weight(wdu, "wdu")
    wu = _weight(wu, "wu")
    if wdu + wu == 0:
        raise ParameterError("wdu + wu must be > 0 (the law's own condition)")
    Gd = _dense(G)
    rows, cols = Gd.shape
    dim = rows if space == "error" else cols
    w = wdu + wu
    # f(0) = wdu / w exactly: 1 for wu = 0 (wdu / wdu); else the rounded quotient, widened.
    cap = 1.0 if wu == 0 else (wdu / w) * (1 + _SLACK)
    k = min(rows, cols)
    U, sv, Vt = _svd(Gd) if svd is None else svd
    # Backward error: R = G - U S V^T formed as fl(G - fl(fl(U S) V^T)).
    P = U[:, :k] * sv[:k]
    Vk = Vt[:k]
    R = Gd - P @ Vk
    pv = _fro_up(P) * _fro_up(Vk)
    r = (_fro_up(R) / (1 - _U) + (_gamma(k) + _U / (1 - _U)) * pv) * (1 + _SLACK)
    # Orthogonality: ||U^T U - I||_2 <= ||fl(U^T U) - I||_F + gamma_n ||U||_F^2.
    e_u = _orth_loss(U, U.T @ U)
    e_v = _orth_loss(Vt.T, Vt @ Vt.T)
    if dim > k:
        # G G^T (resp. G^T G) is singular: s_min = 0 over the map's dimension, exactly.
        s_min_c, s_lo, s_hi = 0.0, 0.0, 0.0
    else:
        s_min_c = float(np.min(sv[:k]))
        shrink = math.sqrt(max(0.0, 1 - e_u) * max(0.0, 1 - e_v))
        grow = math.sqrt((1 + e_u) * (1 + e_v))
        s_lo = max(0.0, s_min_c * shrink * (1 - _SLACK) - r)
        s_hi = (s_min_c * grow + r) * (1 + _SLACK)
    with np.errstate(over="ignore"):
        lower = max(0.0, float(wdu / (we * s_hi * s_hi + w)) * (1 - _SLACK))
        upper = min(cap, float(wdu / (we * s_lo * s_lo + w)) * (1 + _SLACK))
    if dim > k and wu == 0:
        lower = upper = 1.0
    return NormEnclosure(lower=lower, upper=upper, s_min=(s_lo, s_hi), svd_min=s_min_c,
                         residual=r, orthogonality=(e_u, e_v), space=space, we=we, wdu=wdu,
                         wu=wu, plant=G)


def _orth_loss(Q: np.ndarray, QtQ: np.ndarray) -> float:
    """A proven bound on ``||Q^T Q - I||_2`` from the computed ``fl(Q^T Q)``: its entries
    err by ``gamma_n (|Q|^T |Q|)_ij`` and ``|| |Q|^T |Q| ||_F <= ||Q||_F^2``; the
    subtraction of ``I`` by ``u`` relative."""
    n = Q.shape[0]
    E = QtQ - np.eye(QtQ.shape[0])
    return (_fro_up(E) / (1 - _U) + _gamma(n) * _fro_up(Q) ** 2) * (1 + _SLACK)


def _growth(M: np.ndarray) -> str:
    fin = np.abs(M[np.isfinite(M)])
    return f"{float(fin.max()):.3e} before overflow" if fin.size else "inf"


def _spd_solve(M: np.ndarray, B: np.ndarray, what: str) -> np.ndarray:
    try:
        return np.linalg.solve(M, B)
    except np.linalg.LinAlgError as exc:
        raise NumericalError(f"{what} is singular to working precision ({exc})") from exc


def _similar(Gd: np.ndarray, Tu: np.ndarray) -> np.ndarray:
    """``G Tu G^-1`` by a triangular solve (``G`` is causal: lower triangular)."""
    try:
        if not np.any(np.triu(Gd, 1)):
            # X = G Tu G^-1  <=>  G^T X^T = (G Tu)^T.
            Xt = sla.solve_triangular(Gd.T, (Gd @ Tu).T, lower=False)
        else:
            Xt = np.linalg.solve(Gd.T, (Gd @ Tu).T)
    except (np.linalg.LinAlgError, sla.LinAlgError) as exc:
        raise NumericalError(f"G is singular: no error-space map G T_u G^-1 ({exc})") from exc
    if not np.all(np.isfinite(Xt)):
        raise NumericalError("the error-space map G T_u G^-1 overflows (cond(G) too large); "
                             "use the input-space map")
    return Xt.T


def riccati_sweep(G, e, u, *, we=1.0, wdu=0.0, wu=0.0) -> np.ndarray:
    """Norm-optimal input change ``du`` by an O(N n^2) Riccati sweep.

    With the realization ``(A, B, C, D)`` of ``G`` (``y[i] = C x[i] + D du[i]``,
    ``x[i+1] = A x[i] + B du[i]``, ``x[0] = 0``), minimize
    ``sum_i we (e[i] - y[i])^2 + wdu du[i]^2 + wu (u[i] + du[i])^2``: a time-varying LQ
    tracking problem. Backward: ``V_i(x) = x'P_i x + 2 p_i'x``; forward: the optimal
    feedback ``du[i] = -(K_i x[i] + g_i) / H_i``. Once ``P_i`` has converged (relative change
    below :data:`RICCATI_CONVERGED_RTOL`) the gains are frozen and, for a single-channel
    plant, the two data recursions of the frozen steps are LTI: they run as FFT convolutions
    with their impulse responses (cut at :data:`RICCATI_TAIL_RTOL`), while the transient at
    the trial end and the rollout through it are stepped exactly. Measured on the closed-loop
    AMB (order 5, a loaded 2-core machine, ``benchmarks/bench_norm_optimal.py``): N = 1e5 in
    0.17 s (1.05 s stepping every sample, agreement 3e-14 relative), N = 1e6 in 0.33 s; at
    N = 2000 it agrees with the dense solve to 1e-11 relative.

    A block operator (``p x m`` plant, time-major ``e``, ``u``) with its
    :class:`~liftedilc.operators.blockstatespace.BlockRealization` runs the same sweep with
    matrices: weights numbers (``s I``) or a ``p x p`` ``we`` and ``m x m`` ``wdu``, ``wu``
    (``(e[i] - y[i])' we (e[i] - y[i]) + du[i]' wdu du[i] + ...``), ``H_i`` an ``m x m``
    Cholesky factor (Amann, Owens & Rogers 1996, IEE Proc. D 143(2)).

    Parameters
    ----------
    G : CausalToeplitz or CausalBlockToeplitz
        The lifted plant with its state-space ``realization`` (as :func:`liftedilc.lift`
        gives it).
    e : array_like
        Error of the trial just run (``N`` or ``N p`` entries, time-major).
    u : array_like
        Its input (``N`` or ``N m`` entries).
    we, wdu, wu : float or array_like
        The weights of :class:`NormOptimalLaw`.

    Returns
    -------
    ndarray
        The optimal change ``du = u_{k+1} - u_k`` (``N`` or ``N m`` entries).

    Raises
    ------
    SystemTypeError
        When ``G`` is not a causal (block) Toeplitz operator with a state-space
        ``realization``.
    NumericalError
        When an ``H_i`` of the block sweep is not numerically positive definite.
    DimensionError
        When ``e``, ``u`` or a weight matrix has the wrong size.

    Examples
    --------
    The sweep solves the same least-squares problem as the dense normal equations:

    >>> import control as ct, numpy as np
    >>> from liftedilc import lift
    >>> from liftedilc.laws.norm_optimal import riccati_sweep
    >>> G = lift(ct.tf([1], [1, 1]), 40, dt=0.1)
    >>> e, u = np.ones(40), np.zeros(40)
    >>> du = riccati_sweep(G, e, u, we=1.0, wdu=1e-2)
    >>> Gd = G.to_dense()
    >>> ref = np.linalg.solve(Gd.T @ Gd + 1e-2 * np.eye(40), Gd.T @ e)
    >>> bool(np.allclose(du, ref, rtol=1e-9, atol=1e-12))
    True
    """
    op = None if isinstance(G, np.ndarray) else as_operator(G)
    if op is None or not (op.is_toeplitz and op.is_lower_triangular) \
            or op.realization is None:
        raise SystemTypeError("the Riccati sweep needs a causal (block) Toeplitz operator "
                              "with a state-space realization (e.g. from lift())")
    N = op.N
    scalar = all(_is_number(w) for w in (we, wdu, wu))
    if op.blocks == (1, 1) and np.ndim(op.realization.D) == 0 and scalar:
        e = as_signal(e, "e", N)
        u = as_signal(u, "u", N)
        A, B, C, D = _balanced(op.realization)
        return _sweep(A, B, C, D, e, u, we, wdu, wu)
    p, m = op.blocks
    e = as_signal(e, "e", N * p).reshape(N, p)
    u = as_signal(u, "u", N * m).reshape(N, m)
    W = [_full_weight(w, k, n) for w, k, n in ((we, p, "we"), (wdu, m, "wdu"), (wu, m, "wu"))]
    A, B, C, D = _balanced_block(op.realization)
    return _block_sweep(A, B, C, D, e, u, *W).reshape(-1)


def _full_weight(w, k: int, name: str) -> np.ndarray:
    if _is_number(w):
        return float(w) * np.eye(k)
    W = _matrix_weight(w, name)
    if W.shape != (k, k):
        raise DimensionError(f"{name} must be {k} x {k} for this plant, got {W.shape}")
    return W


def _balanced_block(real):
    A, B, C, D = (np.asarray(M, dtype=float) for M in (real.A, real.B, real.C, real.D))
    if A.shape[0]:
        _, Tb = sla.matrix_balance(A, permute=False)
        t = np.diag(Tb)
        A = A * (1 / t)[:, None] * t[None, :]
        B = B / t[:, None]
        C = C * t[None, :]
    return A, B, C, D


def _block_sweep(A, B, C, D, e, u, We, Wdu, Wu) -> np.ndarray:
    """The LQ sweep of :func:`_sweep` with ``m`` inputs, ``p`` outputs, matrix weights."""
    N, n, m = e.shape[0], A.shape[0], B.shape[1]
    Qx = C.T @ We @ C
    S = C.T @ We @ D                       # cross term of x and du, (n, m)
    Rv = D.T @ We @ D + Wdu + Wu
    At, Bt = np.ascontiguousarray(A.T), np.ascontiguousarray(B.T)
    # The data terms of every step at once: g_i = c_i + B' p_{i+1}, p_i = d_i + ...
    c_data = -e @ (D.T @ We).T + u @ Wu.T          # (N, m)
    d_data = -e @ (C.T @ We).T                     # (N, n)
    P = np.zeros((n, n))
    p = np.zeros(n)
    Fs = np.empty((N, m, n))
    fs = np.empty((N, m))
    converged = False
    for i in range(N - 1, -1, -1):
        if not converged:
            PB = P @ B
            H = Rv + Bt @ PB
            Kr = S + At @ PB               # (n, m)
            try:
                cf = sla.cho_factor(H)
            except np.linalg.LinAlgError as exc:
                raise NumericalError(f"the Riccati sweep's H_{i} is not numerically positive "
                                     f"definite ({exc}): the input weights are too small "
                                     "for this plant") from exc
            F = sla.cho_solve(cf, Kr.T)    # H^-1 K', (m, n)
            Hinv = sla.cho_solve(cf, np.eye(m))
            Pn = Qx + At @ P @ A - Kr @ F
            Pn = 0.5 * (Pn + Pn.T)
            scale = np.max(np.abs(Pn)) if n else 0.0
            converged = bool(scale > 0 and np.max(np.abs(Pn - P)) <= RICCATI_CONVERGED_RTOL
                             * scale)
            P = Pn
        # H^-1 g by the small explicit inverse: a Cholesky solve per sample costs ~20x more
        # in scipy's call overhead than the arithmetic (m <= 4 inputs).
        f = Hinv @ (c_data[i] + Bt @ p)
        Fs[i], fs[i] = F, f
        p = d_data[i] + At @ p - Kr @ f
    x = np.zeros(n)
    du = np.empty((N, m))
    for i in range(N):
        v = -(Fs[i] @ x + fs[i])
        du[i] = v
        x = A @ x + B @ v
    return du


def _balanced(real):
    A, B, C, D = real.A, real.B.ravel(), real.C.ravel(), float(real.D)
    # Diagonal balancing keeps P well scaled (AMB: states in m, m/s, A; B ~ 1e-13).
    if real.order:
        _, Tb = sla.matrix_balance(A, permute=False)
        t = np.diag(Tb)
        A = A * (1 / t)[:, None] * t[None, :]
        B = B / t
        C = C * t
    return A, B, C, D


def _sweep(A, B, C, D, e, u, we, wdu, wu) -> np.ndarray:
    """The scalar sweep: exact time-varying steps until ``P_i`` converges, then LTI.

    Backward, ``V_i(x) = x'P_i x + 2 p_i'x``: ``H_i = Rv + B'P_{i+1}B``, ``K_i = S +
    A'P_{i+1}B``, ``g_i = c_i + B'p_{i+1}``, ``p_i = d_i + A'p_{i+1} - K_i g_i / H_i`` with
    ``c_i = -we D e_i + wu u_i``, ``d_i = -we e_i C``; forward, ``du_i = -(K_i'x_i + g_i) /
    H_i``. ``P_i`` does not depend on the data and converges (backwards) to the stationary
    Riccati solution; from the step where its relative change falls below
    :data:`RICCATI_CONVERGED_RTOL` on, ``K`` and ``H`` are frozen and both data
    recursions are LTI: they run as FFT convolutions (:func:`_frozen_part`), and only the
    transient at the trial end (and the rollout through it) is stepped exactly.
    """
    N = e.shape[0]
    n = A.shape[0]
    Qx = we * np.outer(C, C)
    S = we * C * D
    Rv = we * D * D + wu + wdu
    At = np.ascontiguousarray(A.T)
    P = np.zeros((n, n))
    p = np.zeros(n)
    Ks = np.empty((N, n))
    gs = np.empty(N)
    Hs = np.empty(N)
    frozen = 0                      # steps 0 .. frozen - 1 use the frozen gains
    for i in range(N - 1, -1, -1):
        PB = P @ B
        H = Rv + B @ PB
        Kr = S + At @ PB          # cross term (n,)
        Pn = Qx + At @ P @ A - np.outer(Kr, Kr) / H
        Pn = 0.5 * (Pn + Pn.T)
        scale = np.max(np.abs(Pn))
        converged = bool(scale > 0 and np.max(np.abs(Pn - P)) <= RICCATI_CONVERGED_RTOL
                         * scale)
        P = Pn
        g = -we * e[i] * D + wu * u[i] + B @ p
        Ks[i], gs[i], Hs[i] = Kr, g, H
        p = (-we * e[i]) * C + At @ p - Kr * (g / H)
        if converged and i > 0:
            frozen = i
            break
    du = np.empty(N)
    x = np.zeros(n)
    if frozen:
        # p is p_frozen; steps < frozen use the gains of step `frozen`.
        du[:frozen], x = _frozen_part(A, B, C, D, e[:frozen], u[:frozen], we, wu, Kr, H, p)
    for i in range(frozen, N):
        v = -(Ks[i] @ x + gs[i]) / Hs[i]
        du[i] = v
        x = A @ x + B * v
    return du


#: The frozen-gain recursions of the Riccati sweep run as convolutions with their impulse
#: responses, cut where a tap falls below this fraction of the largest (the recursions are
#: the stable LQ closed loop, so the taps decay geometrically).
RICCATI_TAIL_RTOL = 1e-17


def _powers(M: np.ndarray, v: np.ndarray, row: bool, limit: int) -> np.ndarray:
    """``v M^k`` (``row``) or ``M^k v`` for ``k = 0, 1, ...`` until negligible (or ``limit``)."""
    out = [v]
    peak = float(np.max(np.abs(v))) if v.size else 0.0
    while len(out) < limit:
        w = out[-1] @ M if row else M @ out[-1]
        out.append(w)
        size = float(np.max(np.abs(w)))
        peak = max(peak, size)
        if size <= RICCATI_TAIL_RTOL * peak and len(out) > M.shape[0]:
            break
    return np.array(out)


def _frozen_part(A, B, C, D, e, u, we, wu, K, H, p_end):
    """``du`` on the first ``m`` steps (frozen gains ``K``, ``H``) and the state ``x_m``.

    Backward: ``p_i = Phi p_{i+1} + a_e e_i + a_u u_i`` with ``Phi = A' - K B'/H``, so
    ``g_i = c_i + sum_k r_k (a_e e_{i+1+k} + a_u u_{i+1+k}) + r_{m-1-i} p_m``, ``r_k =
    B' Phi^k`` (data beyond ``m`` is in ``p_m = p_end``). Forward: ``x_{i+1} = Psi x_i + b
    g_i``, ``Psi = A - B K'/H``, ``b = -B/H``, so ``du = f * g`` with ``f_0 = -1/H``,
    ``f_k = -K' Psi^{k-1} b / H``.
    """
    m = e.shape[0]
    Phi = A.T - np.outer(K, B) / H
    a_e = -we * C + K * (we * D / H)
    a_u = -K * (wu / H)
    r = _powers(Phi, B.copy(), row=True, limit=m)           # r_k = B' Phi^k
    data = _backward_drive(e, u, a_e, a_u, r)
    g = (-we * D) * e + wu * u + data
    free = r @ p_end                                        # r_k p_m
    k = m - 1 - np.arange(m)
    g += np.where(k < free.shape[0], free[np.minimum(k, free.shape[0] - 1)], 0.0)
    Psi = A - np.outer(B, K) / H
    c = _powers(Psi, -B / H, row=False, limit=m)           # Psi^k b
    f = np.concatenate([[-1.0 / H], -(c[:-1] @ K) / H])
    du = sig.fftconvolve(g, f)[:m]
    x = c.T @ g[::-1][: c.shape[0]]                         # x_m = sum_k Psi^k b g_{m-1-k}
    return du, x


def _backward_drive(e, u, a_e, a_u, r):
    """``sum_k r_k (a_e e_{i+1+k} + a_u u_{i+1+k})`` for ``i < m`` (zero past ``m``)."""
    he, hu = r @ a_e, r @ a_u                               # scalar impulse responses
    m = e.shape[0]
    # Correlation: reverse time, convolve, reverse back; index i uses samples i+1 ...
    ye = sig.fftconvolve(e[::-1], he)[:m][::-1]
    yu = sig.fftconvolve(u[::-1], hu)[:m][::-1]
    out = np.zeros(m)
    out[:-1] = (ye + yu)[1:]
    return out


__all__ = ["NORM_OPTIMAL_DENSE_MAX_N", "RICCATI_CONVERGED_RTOL", "RICCATI_TAIL_RTOL",
           "NORM_OPTIMAL_METHODS", "NORM_SPACES", "NormEnclosure", "norm_enclosure",
           "NormOptimalLaw", "riccati_sweep"]
