r"""Certificates of the no-reset map ``M = [[Phi, X], [Y, T]]`` (``docs/theory/no-reset.md``).

The joint recursion ``z_{k+1} = M z_k`` of :mod:`liftedilc.noreset` couples the reset map
``T`` (``d x d``, certified by :func:`~liftedilc.certification.certify`) with the loop state
(``n`` entries) through the blocks ``X`` (``n x d``) and ``Y`` (``d x n``).

**The norm.** ``z = (x, v)`` is weighted by ``W = diag(w S, D)``: ``S`` an invertible ``n x n``
state weighting, ``w > 0``, and ``D = diag(beta^(j - d + 1))`` a time weighting of the
window (``beta >= 1``: the end of the window, which reaches the next trial through ``X``,
weighs more than its start, where the carried-over state enters through ``Y``; this is
the lambda-norm idea of the ILC literature applied across the trial boundary). In these
coordinates ``M_W = W M W^-1 = [[S Phi S^-1, w S X D^-1], [D Y S^-1 / w, D T D^-1]]``.

**The bounds.** ``tau >= ||D T D^-1||_2`` is the upper bound of a certificate of the
time-weighted reset map (a Toeplitz map stays Toeplitz, its taps scaled by
``beta^offset``; ``beta = 1`` is the reset certificate itself). Then either

* the *Gram bound* (2-norm, ``||z||_W^2 = w^2 ||S x||^2 + ||D v||^2``): ``M_W^T M_W`` is
  bounded in the Loewner order by replacing its ``T_D^T T_D`` by ``tau^2 I``; what is left
  differs from ``tau^2 I`` only on the state and on ``span(X_D^T, T_D^T Y_D)`` (``<= 2n``
  dimensions), an eigenvalue problem of size ``<= 3n``, solved exactly; or
* the *Perron bound* (max-norm, ``||z||_W = max(w ||S x||, ||D v||)``): the block norms
  ``phi, xi, eta, tau`` form ``P = [[phi, xi], [eta, tau]] >= 0``, and with its Perron
  vector ``w = p_2 / p_1`` the bound is its Perron root.

Every small dense norm gets the allowance :data:`BLOCK_ROUNDING_FACTOR`; ``S`` is chosen
among the identity, the Lyapunov weightings of ``A`` and ``Phi`` and the square-root
balancing of ``X X^T`` and ``Y^T Y`` (which makes ``||S X|| ||Y S^-1|| = ||Y X||``, the
least possible), ``w`` by a scalar minimization, ``beta`` from :data:`TIME_WEIGHT_RATES` by
a Lanczos estimate of ``||D T D^-1||`` (an estimate that only chooses; the chosen map is
certified). Any choice gives a valid bound; the smallest is kept. ``bound < 1`` proves
**monotonic convergence in ||.||_W**, ``||z_{k+1}||_W <= bound ||z_k||_W``, and
``rho(M) <= bound``.

Without a time weighting no such norm can contract when ``||Y X||_2 >= 1``:
``||M_W|| >= max(w ||S X||, ||Y S^-1|| / w) >= ||Y X||^(1/2)``. ``Y X`` maps the input at
the end of a trial through the carried-over state to the learned correction at the start
of the trial after next; for the bearing at N = 1000 it is 1.04.

**Refutation.** A witness ``v`` of the reset map (``||T v|| > ||v||``) gives ``z = (0, v)``
with ``||M z||_W >= ||T v||`` for ``D = I``: not monotonic in any weighting ``diag(w S, I)``.
**Divergence**: for real ``lambda > tau`` (``tau >= ||T||``) the eigenvalues of ``M`` are the
zeros of ``det F(lambda)``, ``F(lambda) = lambda I - Phi - X (lambda I - T)^-1 Y`` (a Schur
complement). ``det F > 0`` for large ``lambda``; a proven ``det F(lambda_0) < 0`` at
``lambda_0 >= 1`` therefore proves a real eigenvalue above ``lambda_0``: ``rho(M) > lambda_0``
(the solves are bounded by their residuals and ``||(lambda_0 - T)^-1|| <= 1 / (lambda_0 -
tau)``; the sign is proven when that error is below ``sigma_min(F)``). A complex (or
negative) eigenvalue estimate ``lambda_0`` with ``|lambda_0| > max(1, tau)`` is proven by the
argument principle: ``det F`` winds around 0 on a circle about ``lambda_0`` that stays
outside ``max(1, tau)``, with the step between the evaluation points controlled by a
Lipschitz bound of ``F`` (:func:`divergence_test_complex`).
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from dataclasses import asdict, dataclass, field

import numpy as np
import scipy.linalg as sla
from scipy.optimize import minimize_scalar
from scipy.sparse.linalg import LinearOperator, gmres

from liftedilc.errors import DimensionError, SystemTypeError
from liftedilc.laws._maps import apply, linop
from liftedilc.operators.base import as_operator
from liftedilc.operators.toeplitz import CausalToeplitz, Toeplitz

from .certificate import Certificate
from .norms import norm_lanczos
from .sections import TimeWeighted, has_sections
from .tolerances import EPS
from .verdict import certify

#: Allowance of the block norms: ``||B||_computed (1 + factor (n_in + n) eps)`` covers the
#: ``n_in``-step recursions that form ``Gamma``, ``O`` and ``Phi`` and the SVD.
BLOCK_ROUNDING_FACTOR = 10.0

#: Relative residual asked of the solves ``(lambda I - T) Z = Y`` of the divergence test.
SOLVE_RTOL = 1e-10

#: Regularization of the Gramians of the balancing weighting (relative to their norm).
GRAMIAN_REGULARIZATION = 1e-12

_NORM_TEXT = {"2": "||z||_W^2 = w^2 ||S x||_2^2 + ||D v||_2^2",
              "max": "||z||_W = max(w ||S x||_2, ||D v||_2)"}

#: The models a no-reset certificate can be about.
MODELS = ("reset", "no reset", "repetitive")


@dataclass(frozen=True)
class Weighting:
    """A weighted norm of ``z = (x, v)`` and the bound ``||M z||_W <= bound ||z||_W``.

    ``norm = "2"``: ``||z||_W^2 = w^2 ||S x||^2 + ||D v||^2`` (Gram bound); ``norm =
    "max"``: ``||z||_W = max(w ||S x||, ||D v||)`` (Perron bound), ``D`` the time weighting
    :func:`time_weights` of rate ``beta`` (``D = I`` for ``beta = 1``). ``phi, xi, eta,
    tau`` are the block-norm bounds ``||S Phi S^-1||``, ``||S X D^-1||``, ``||D Y
    S^-1||``, ``||D T D^-1||``.

    Parameters
    ----------
    kind : str
        Which state weighting ``S`` (``"identity"``, ``"Lyapunov of A"``, ``"balanced"``...).
    norm : str
        ``"2"`` or ``"max"``.
    S : numpy.ndarray, shape (n, n)
        The invertible state weighting.
    w : float
        Scale of the state part, ``w > 0``.
    beta : float
        Rate of the time weighting per sample, ``beta >= 1``.
    phi, xi, eta, tau : float
        The block-norm bounds above.
    bound : float
        ``||M z||_W <= bound ||z||_W`` for every ``z``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.noreset import Weighting
    >>> W = Weighting("identity", "max", np.eye(1), 1.0, 1.0, 0.5, 0.2, 0.3, 0.4, 0.6)
    >>> W.value([3.0, 4.0], 1)                     # max(1 * |3|, ||[4]||)
    4.0
    >>> Weighting("identity", "2", np.eye(1), 1.0, 1.0, 0.5, 0.2, 0.3, 0.4, 0.6).value(
    ...     [3.0, 4.0], 1)                         # hypot(3, 4)
    5.0
    """

    kind: str
    norm: str
    S: np.ndarray
    w: float
    beta: float
    phi: float
    xi: float
    eta: float
    tau: float
    bound: float

    def value(self, z, n: int) -> float:
        """``||z||_W`` of ``z = (x, v)`` with ``n`` state entries."""
        z = np.asarray(z, dtype=float)
        a = self.w * float(np.linalg.norm(self.S @ z[:n]))
        b = float(np.linalg.norm(time_weights(z.size - n, self.beta) * z[n:]))
        return math.hypot(a, b) if self.norm == "2" else max(a, b)

    def to_dict(self) -> dict:
        out = asdict(self)
        out["S"] = self.S.tolist()
        return out


@dataclass(frozen=True)
class NoResetCertificate:
    """Verdict on ``z_{k+1} = M z_k`` with every number that proves it (module docs).

    Returned by :func:`certify_noreset`; the constructor takes the attributes below as
    keywords.

    Parameters
    ----------
    verdict, reason, model, space : str
        See Attributes.
    bound : float
        See Attributes.
    rho_upper, rho_lower, rho_estimate : float or None
        See Attributes.
    witness_lower : float
        See Attributes.
    weighting : Weighting
        See Attributes.
    candidates : list of dict
        See Attributes.
    reset : Certificate
        See Attributes.
    scaled_reset : Certificate, optional
        See Attributes.
    timings : dict, optional
        See Attributes.
    notes : tuple of str, optional
        See Attributes.

    Attributes
    ----------
    verdict, reason : str
        One of :data:`~liftedilc.certification.tolerances.VERDICTS`, and why.
    model : str
        What the verdict is about: ``"no reset"`` or ``"repetitive"`` (``"reset"``: the
        reset certificate alone, the special case ``X = 0, Y = 0``).
    space : str
        ``"error"`` (``z = (x_{k+1} - x_k, e_k)``) or ``"input"`` (``z = (x_k, u_k)``).
    bound : float
        ``b``: ``||M z||_W <= b ||z||_W`` in the weighting :attr:`weighting`.
    rho_upper, rho_lower : float or None
        Proven enclosure of ``rho(M)`` (``rho_upper = b``).
    rho_estimate : float or None
        ``max |eig(M)|`` from a dense or Arnoldi computation (an estimate, never a proof).
    witness_lower : float
        The reset witness: ``||T v|| / ||v|| >= witness_lower`` for the reset map.
    weighting : Weighting
    candidates : list of dict
        Every weighting tried, with its bound.
    reset : Certificate
        The reset map's certificate (``tau`` is its upper bound).
    scaled_reset : Certificate or None
        The certificate of the time-weighted reset map ``D T D^-1`` when a time weighting
        ``beta > 1`` was chosen (its upper bound is ``tau`` then).
    timings : dict
        Seconds per stage (``"reset"``, ``"blocks"``, ``"rho_estimate"``, ...).
    notes : tuple of str
        The rho estimate, the chosen weighting and the divergence tests' outcomes.

    Examples
    --------
    >>> import control as ct
    >>> import numpy as np
    >>> from liftedilc import p_type
    >>> from liftedilc.certification.noreset import certify_noreset
    >>> from liftedilc.laws import ArimotoLaw
    >>> from liftedilc.noreset import noreset_model
    >>> model = noreset_model(ct.ss([[0.5]], [[1.0]], [[0.5]], 0, 1.0),
    ...                       ArimotoLaw(p_type(0.5, 8)))
    >>> cert = certify_noreset(model, time_weights_tried=(1.0,))
    >>> cert.monotonic, cert.model, cert.space
    (True, 'no reset', 'error')
    >>> rho = np.max(np.abs(np.linalg.eigvals(model.to_dense())))   # numpy's rho(M)
    >>> bool(rho <= cert.rho_upper < 1)
    True
    """

    verdict: str
    reason: str
    model: str
    space: str
    bound: float
    rho_upper: float | None
    rho_lower: float | None
    rho_estimate: float | None
    witness_lower: float
    weighting: Weighting
    candidates: list
    reset: Certificate
    scaled_reset: Certificate | None = None
    timings: dict = field(default_factory=dict)
    notes: tuple = ()

    @property
    def monotonic(self) -> bool:
        return self.verdict == "monotonic"

    def summary(self) -> str:
        """One line: the model, the verdict, the norm and its bound, the reset bound."""
        w = self.weighting
        rho = ("rho(M) <= " + f"{self.rho_upper:.6g}") if self.rho_upper is not None else ""
        if self.rho_lower is not None:
            rho = f"rho(M) > {self.rho_lower:.6g}"
        return (f"{self.model} ({self.space} space): {self.verdict}; ||M||_W <= {self.bound:.6g}"
                f" ({w.norm}-norm, S = {w.kind}, w = {w.w:.3g}, beta = {w.beta:g}); reset "
                f"||T||_2 <= {self.reset.upper:.6g}; {rho}")

    def to_dict(self) -> dict:
        return {"schema": "liftedilc.certification.noreset/1", "verdict": self.verdict,
                "reason": self.reason, "model": self.model, "space": self.space,
                "bound": self.bound, "rho_upper": self.rho_upper, "rho_lower": self.rho_lower,
                "rho_estimate": self.rho_estimate, "witness_lower": self.witness_lower,
                "weighting": self.weighting.to_dict(), "candidates": self.candidates,
                "reset": {"verdict": self.reset.verdict, "upper": self.reset.upper,
                          "lower": self.reset.lower,
                          "upper_method": self.reset.norm["upper_method"],
                          "certificate_sha256": self.reset.to_dict()["certificate_sha256"],
                          # How a composite reset map's bound was computed (absent: the
                          # route before the field; verification recomputes by it).
                          **({"composite_route": self.reset.tolerances["composite_route"]}
                             if "composite_route" in self.reset.tolerances else {}),
                          # Likewise the Markov parameters' policy (absent: the block
                          # recursion alone, operators.statespace.markov_policy).
                          **({"markov_policy": self.reset.tolerances["markov_policy"]}
                             if "markov_policy" in self.reset.tolerances else {})},
                "time_weighted_reset": None if self.scaled_reset is None else {
                    "label": self.scaled_reset.label, "upper": self.scaled_reset.upper,
                    "lower": self.scaled_reset.lower,
                    "upper_method": self.scaled_reset.norm["upper_method"]},
                "tolerances": {"block_rounding_factor": BLOCK_ROUNDING_FACTOR,
                               "solve_rtol": SOLVE_RTOL,
                               "gramian_regularization": GRAMIAN_REGULARIZATION},
                "timings": self.timings, "notes": list(self.notes)}


def _norm_upper(B: np.ndarray, rounds: int) -> float:
    """Rigorous-with-allowance upper bound of ``||B||_2`` for a small dense block."""
    if B.size == 0:
        return 0.0
    s = float(np.linalg.norm(B, 2))
    return s * (1.0 + BLOCK_ROUNDING_FACTOR * (rounds + max(B.shape)) * EPS)


def perron(P: np.ndarray) -> tuple[float, np.ndarray]:
    """Perron root and a positive vector ``p`` with ``P p <= root p`` of a 2 x 2 ``P >= 0``.

    Rounded upward: the returned root satisfies the row-sum inequality for the returned
    ``p`` as computed (checked), so it is the bound of the weighted max-norm.

    Parameters
    ----------
    P : numpy.ndarray, shape (2, 2)
        A nonnegative matrix (the block norms ``[[phi, xi], [eta, tau]]``).

    Returns
    -------
    root : float
        The Perron root, rounded upward (at least ``max_i (P p)_i / p_i``).
    p : numpy.ndarray, shape (2,)
        A positive vector with ``P p <= root p``; ``w = p[1] / p[0]`` weights the state.

    Examples
    --------
    >>> import numpy as np
    >>> r, p = perron(np.array([[0.0, 1.0], [0.25, 0.5]]))
    >>> round(r, 12)
    0.809016994375
    """
    a, b, c, d = (float(P[0, 0]), float(P[0, 1]), float(P[1, 0]), float(P[1, 1]))
    root = 0.5 * (a + d) + math.sqrt(0.25 * (a - d) ** 2 + b * c)
    if b > 0:
        p = np.array([b, root - a]) if root - a > 0 else np.array([1.0, 1e-300])
    elif c > 0:
        p = np.array([root - d, c]) if root - d > 0 else np.array([1e-300, 1.0])
    else:
        p = np.array([1.0, 1.0])
    p = np.maximum(p, 1e-300)
    rows = (P @ p) / p
    return max(root, float(np.max(rows))) * (1 + 4 * EPS), p


def _balancing(X: np.ndarray, Y: np.ndarray, n: int):
    """Square-root balancing of ``X X^T`` and ``Y^T Y`` from SVDs of ``X`` and ``Y``.

    ``S X X^T S^T = S^-T Y^T Y S^-1 = Sigma`` (Hankel-like singular values of the pair), so
    ``||S X|| ||Y S^-1|| = ||Y X||_2``, the smallest product over all ``S``. Singular
    values below ``GRAMIAN_REGULARIZATION`` times the largest are floored (``S`` stays
    invertible; its inverse is then computed, and its condition enters the allowance).
    """
    Ux, sx, _ = np.linalg.svd(X, full_matrices=False)
    _, sy, Vyt = np.linalg.svd(Y, full_matrices=False)
    sx = np.concatenate([sx, np.zeros(n - sx.size)])[:n]
    sy = np.concatenate([sy, np.zeros(n - sy.size)])[:n]
    floor_x = GRAMIAN_REGULARIZATION * max(float(sx.max(initial=0.0)), 1e-300)
    floor_y = GRAMIAN_REGULARIZATION * max(float(sy.max(initial=0.0)), 1e-300)
    R = Ux * np.maximum(sx, floor_x)                 # X X^T ~ R R^T
    Ly = Vyt.T * np.maximum(sy, floor_y)             # Y^T Y ~ Ly Ly^T
    U, sig, _ = np.linalg.svd(Ly.T @ R)
    sig = np.maximum(sig, GRAMIAN_REGULARIZATION * max(float(sig.max(initial=0.0)), 1e-300))
    S = (U / np.sqrt(sig)).T @ Ly.T
    return S, np.linalg.inv(S)


def _weightings(A: np.ndarray, Phi: np.ndarray, X: np.ndarray, Y: np.ndarray):
    """Candidate state weightings ``(kind, S, S^-1)`` (module docs)."""
    n = Phi.shape[0]
    out = [("identity", np.eye(n), np.eye(n))]
    if n == 0:
        return out
    lyap = []
    for kind, F in (("Lyapunov of A", A), ("Lyapunov of Phi", Phi)):
        if float(np.max(np.abs(np.linalg.eigvals(F)))) < 1.0:
            try:
                # An ill-conditioned solve is fine here: any invertible S gives a valid
                # bound (its condition number enters the allowance).
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", sla.LinAlgWarning)
                    P = sla.solve_discrete_lyapunov(F.T, np.eye(n))
                S = sla.cholesky((P + P.T) / 2, lower=False)
                lyap.append((kind, S, np.linalg.inv(S)))
            except (np.linalg.LinAlgError, ValueError):
                pass
    out += lyap
    for kind, S0, S0i in [("identity", np.eye(n), np.eye(n))] + lyap[:1]:
        try:
            Sb, Sbi = _balancing(S0 @ X, Y @ S0i, n)
            name = "balanced" if kind == "identity" else f"balanced after {kind}"
            out.append((name, Sb @ S0, S0i @ Sbi))
        except (np.linalg.LinAlgError, ValueError):
            pass
    return out


@dataclass(frozen=True)
class _Parts:
    """The small matrices every weighting needs, for one time weighting ``D`` (module docs)."""

    Phi: np.ndarray
    X: np.ndarray              # X D^-1
    Y: np.ndarray              # D Y
    YtY: np.ndarray            # Y^T Y (n x n)
    XQ: np.ndarray             # X Q (n x r)
    TtYQ: np.ndarray           # (T_D^T Y)^T Q (n x r)
    tau: float
    rounds: int


def time_weights(d: int, beta: float) -> np.ndarray:
    """``D = diag(beta^(j - d + 1))``, ``j = 0 .. d-1``: 1 at the end of the window.

    Parameters
    ----------
    d : int
        Window length (samples).
    beta : float
        Rate per sample (``1``: no weighting).

    Returns
    -------
    numpy.ndarray, shape (d,)
        The diagonal of ``D``.

    Examples
    --------
    >>> from liftedilc.certification.noreset import time_weights
    >>> time_weights(3, 2.0)
    array([0.25, 0.5 , 1.  ])
    """
    return np.power(float(beta), np.arange(d, dtype=float) - (d - 1))


def scaled_map(T, beta: float):
    """``D T D^-1`` for the time weighting :func:`time_weights` (entry ``(i, j)`` times
    ``beta^(i - j)``): Toeplitz maps stay Toeplitz (taps scaled), a structured Q-filtered
    map stays structured (:class:`~liftedilc.certification.sections.TimeWeighted`: its
    symbol taps scaled, its edge range weighted), others stay lazy.

    Parameters
    ----------
    T : numpy.ndarray or LiftedOperator
        The square reset map.
    beta : float
        Rate of the time weighting per sample (``1``: ``T`` itself is returned).

    Returns
    -------
    numpy.ndarray, CausalToeplitz, Toeplitz, TimeWeighted or LinearOperator
        ``D T D^-1``, of the same structure as ``T`` where one exists.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators import CausalToeplitz
    >>> from liftedilc.certification.noreset import scaled_map
    >>> scaled_map(CausalToeplitz([1.0, 0.5, 0.25]), 2.0).column    # c_k 2^k
    array([1., 1., 1.])
    >>> scaled_map(np.array([[1.0, 0.0], [0.5, 1.0]]), 2.0)
    array([[1., 0.],
           [1., 1.]])
    """
    if beta == 1.0:
        return T
    if isinstance(T, np.ndarray):
        Dv = time_weights(T.shape[0], beta)
        return Dv[:, None] * T / Dv[None, :]
    op = as_operator(T)
    d = op.shape[0]
    column = getattr(op, "column", None)
    if isinstance(op, CausalToeplitz) and column is not None:
        return CausalToeplitz(np.asarray(column) * np.power(beta, np.arange(column.size)))
    if isinstance(op, Toeplitz):
        taps, lead = op.toeplitz_taps()
        taps = np.asarray(taps, float)
        return Toeplitz(taps * np.power(beta, np.arange(taps.size) - lead), lead, d)
    if has_sections(op):
        # A Q-filtered map keeps its structure: the matrix-free section bound proves it.
        return TimeWeighted(op, beta)
    Dv = time_weights(d, beta)
    lin = linop(T)
    return LinearOperator((d, d), matvec=lambda v: Dv * lin.matvec(np.ravel(v) / Dv),
                          rmatvec=lambda v: lin.rmatvec(Dv * np.ravel(v)) / Dv, dtype=float)


def _parts(model, TD, Dv: np.ndarray, tau: float) -> _Parts:
    """``Q``: an orthonormal basis of ``span(X^T, T_D^T Y)``, where all coupling lives."""
    n = model.n
    X, Y = model.X / Dv[None, :], model.Y * Dv[:, None]
    lin = linop(TD)
    TtY = np.column_stack([lin.rmatvec(Y[:, j]) for j in range(n)]) if n \
        else np.zeros((model.d, 0))
    basis = np.hstack([X.T, TtY])
    Q = np.linalg.qr(basis)[0] if basis.size else np.zeros((model.d, 0))
    return _Parts(model.Phi, X, Y, Y.T @ Y, X @ Q, TtY.T @ Q, float(tau),
                  int(model.n_in + model.n))


def _gram_bound(p: _Parts, S, Si, w: float) -> float:
    """Upper bound of ``||M||_W`` for ``W = diag(w S, D)`` in the 2-norm.

    ``M_W^T M_W`` is bounded (Loewner order) by replacing its ``T_D^T T_D`` by ``tau^2 I``;
    the rest lives on the state and on ``range(Q)``: an eigenvalue problem of size ``n + r``.
    """
    A11 = S @ p.Phi @ Si
    XSQ = S @ p.XQ
    C11 = A11.T @ A11 + Si.T @ p.YtY @ Si / w**2
    C12 = w * A11.T @ XSQ + Si.T @ p.TtYQ / w
    D = p.tau**2 * np.eye(XSQ.shape[1]) + w**2 * XSQ.T @ XSQ
    R = np.block([[C11, C12], [C12.T, D]])
    lam = float(np.max(np.linalg.eigvalsh((R + R.T) / 2))) if R.size else 0.0
    lam = max(lam, p.tau**2) * (1 + BLOCK_ROUNDING_FACTOR * (p.rounds + R.shape[0]) * EPS)
    return math.sqrt(lam)


def _weightings_for(kind, S, Si, p: _Parts, beta: float) -> list[Weighting]:
    """The Perron (max-norm) and the Gram (2-norm, ``w`` optimized) bounds for ``S``."""
    cond = float(np.linalg.norm(S, 2) * np.linalg.norm(Si, 2)) if S.size else 1.0
    # S^-1 is a computed inverse: the norm is defined with inv(Si) exactly; using S in
    # its place costs a relative error of order cond(S) eps, added to the allowance.
    extra = 1.0 + BLOCK_ROUNDING_FACTOR * cond * max(S.shape[0], 1) * EPS
    phi = _norm_upper(S @ p.Phi @ Si, p.rounds) * extra
    xi = _norm_upper(S @ p.X, p.rounds) * extra
    eta = _norm_upper(p.Y @ Si, p.rounds) * extra
    b, pv = perron(np.array([[phi, xi], [eta, p.tau]]))
    w0 = float(pv[1] / pv[0])
    out = [Weighting(kind, "max", S, w0, beta, phi, xi, eta, p.tau, b)]
    if S.size:
        res = minimize_scalar(lambda t: _gram_bound(p, S, Si, math.exp(t)),
                              bounds=(math.log(w0) - 25, math.log(w0) + 25), method="bounded",
                              options={"xatol": 1e-6})
        w = math.exp(float(res.x))
        out.append(Weighting(kind, "2", S, w, beta, phi, xi, eta, p.tau,
                             _gram_bound(p, S, Si, w) * extra))
    return out


def _norm_estimate(T) -> float:
    """``||T||_2`` by Lanczos on ``T^T T`` (an estimate: it chooses ``beta`` only)."""
    return float(norm_lanczos(T, rtol=LANCZOS_CHOICE_RTOL, maxiter=LANCZOS_CHOICE_MAXITER).value)


def _best_for(model, TD, beta: float, tau: float):
    """Every weighting for the time weighting ``beta`` and the reset bound ``tau``."""
    parts = _parts(model, TD, time_weights(model.d, beta), tau)
    return [c for kind, S, Si in _weightings(model.A, model.Phi, parts.X, parts.Y)
            for c in _weightings_for(kind, S, Si, parts, beta)]


def _estimate_eigs(model, dense_max: int) -> tuple[np.ndarray | None, str]:
    """Largest eigenvalues of ``M``: dense up to ``dense_max`` rows, else Arnoldi (estimates)."""
    k = model.n + model.d
    if k <= dense_max:
        return np.linalg.eigvals(model.to_dense()), "dense eig"
    from scipy.sparse.linalg import ArpackNoConvergence, eigs
    try:
        vals = eigs(model.operator(), k=min(6, k - 2), which="LM", return_eigenvectors=False,
                    maxiter=300, tol=1e-6)
        return np.asarray(vals), "Arnoldi (ARPACK)"
    except ArpackNoConvergence:
        return None, "Arnoldi did not converge"


def _real_candidate(vals: np.ndarray | None, tau: float) -> float | None:
    """A point just below the largest real eigenvalue estimate ``>= 1`` (above ``tau``)."""
    if vals is None:
        return None
    real = vals[np.abs(vals.imag) <= 1e-9 * np.maximum(np.abs(vals), 1e-300)].real
    real = real[real >= 1.0]
    if not real.size:
        return None
    lam = max(1.0, 0.999 * float(np.max(real)))
    return lam if lam > tau else None


def divergence_test(model, lam: float, tau: float) -> tuple[bool, str]:
    """Prove ``rho(M) > lam`` by the sign of ``det F(lam)`` (module docs); ``lam > tau``.

    ``tau`` must bound ``||T||_2`` (the reset certificate's upper bound).

    Parameters
    ----------
    model : NoResetModel
        The joint recursion (attributes ``Phi, X, Y, T, n, d``).
    lam : float
        The real point, ``lam > tau`` (``>= 1`` for a divergence proof).
    tau : float
        A proven upper bound on ``||T||_2``.

    Returns
    -------
    proven : bool
        True when ``det F(lam) < 0`` is proven: a real eigenvalue of ``M`` above ``lam``.
    reason : str
        The numbers behind it (or why nothing is proven).

    Examples
    --------
    >>> import types
    >>> import numpy as np
    >>> from liftedilc.certification.noreset import divergence_test
    >>> # M = [[Phi, X], [Y, T]] with T = I/2: F(lam) = lam - 1/2 - 2 / (lam - 1/2)
    >>> model = types.SimpleNamespace(n=1, d=2, Phi=np.array([[0.5]]), X=np.ones((1, 2)),
    ...                               Y=np.ones((2, 1)), T=0.5 * np.eye(2))
    >>> divergence_test(model, 1.5, 0.5)[0]        # eigenvalue 1/2 + sqrt(2) > 1.5
    True
    >>> bool(np.max(np.linalg.eigvals(np.block([[model.Phi, model.X],
    ...                                        [model.Y, model.T]])).real) > 1.5)
    True
    """
    n, d = model.n, model.d
    if not lam > tau or n == 0:
        return False, f"lambda = {lam!r} not above the reset bound tau = {tau!r}"
    A = LinearOperator((d, d), matvec=lambda v: lam * np.ravel(v) - apply(model.T, np.ravel(v)),
                       dtype=float)
    Z = np.empty((d, n))
    res = 0.0
    for j in range(n):
        y = model.Y[:, j]
        z, _ = gmres(A, y, rtol=SOLVE_RTOL, atol=0.0, maxiter=200)
        Z[:, j] = z
        res = max(res, float(np.linalg.norm(A.matvec(z) - y)))
    F = lam * np.eye(n) - model.Phi - model.X @ Z
    # ||Z - Z_exact|| <= ||residual|| / (lam - tau) per column (||(lam - T)^-1|| bound).
    err = _norm_upper(model.X, d) * res * math.sqrt(n) / (lam - tau)
    err += BLOCK_ROUNDING_FACTOR * (d + n) * EPS * (abs(lam) + float(np.linalg.norm(
        model.Phi, 2)) + float(np.linalg.norm(model.X @ Z, 2)))
    s = np.linalg.svd(F, compute_uv=False)
    sign = np.linalg.slogdet(F)[0]
    if sign < 0 and s[-1] > err:
        return True, (f"det F({lam!r}) < 0 with sigma_min(F) = {s[-1]:.3e} > error "
                      f"{err:.3e}: a real eigenvalue of M above {lam!r}")
    return False, f"det F({lam!r}) sign {sign:+.0f}, sigma_min {s[-1]:.3e}, error {err:.3e}"


#: Points on the circle of the complex divergence test: first try, largest.
WINDING_POINTS = (64, 1024)

#: The complex test needs ``|lambda_0| > max(1, tau) (1 + margin)``: closer to 1 the circle
#: shrinks and the step control needs ever more points (rho = 1 to rounding: no claim).
WINDING_MIN_MARGIN = 1e-6


def _solve_shifted(model, lam: complex, R: np.ndarray) -> tuple[np.ndarray, float]:
    """``Z = (lam I - T)^-1 R`` and the largest column residual (dense or GMRES)."""
    d = model.d
    if isinstance(model.T, np.ndarray) or d <= 600:
        Td = model.T if isinstance(model.T, np.ndarray) else linop(model.T).matmat(np.eye(d))
        Amat = lam * np.eye(d) - Td
        Z = np.linalg.solve(Amat, R)
        res = np.linalg.norm(Amat @ Z - R, axis=0)
        return Z, float(res.max(initial=0.0))
    A = LinearOperator((d, d), matvec=lambda v: lam * np.ravel(v) - apply(model.T, np.ravel(v)),
                       dtype=complex)
    Z = np.empty(R.shape, dtype=complex)
    res = 0.0
    for j in range(R.shape[1]):
        Z[:, j], _ = gmres(A, R[:, j].astype(complex), rtol=SOLVE_RTOL, atol=0.0, maxiter=200)
        res = max(res, float(np.linalg.norm(A.matvec(Z[:, j]) - R[:, j])))
    return Z, res


def divergence_test_complex(model, lam0: complex, tau: float) -> tuple[bool, str]:
    """Prove an eigenvalue of ``M`` in the disk ``|lam - lam0| <= delta`` by the argument
    principle on ``det F`` (``docs/theory/no-reset.md``), ``|lam0| > max(1, tau)``.

    ``delta = (|lam0| - max(1, tau)) / 2``. On the circle, ``F_S = S F S^-1`` (a balancing
    ``S``) is evaluated at ``K`` points; between neighbours ``||F_S(a) - F_S(b)|| <= L |a -
    b|`` with ``L = 1 + ||S X|| ||Y S^-1|| / (|lam| - tau)^2``. When ``n asin(q) < pi / 2``
    with ``q = (L h + errors) / (sigma_min(F_S) - error)`` at every point, ``F`` is
    nonsingular on the circle and the computed winding number of ``det F`` is exact; a
    winding of at least 1 is a zero of ``det F`` in the disk, an eigenvalue of ``M`` (no
    eigenvalue of ``T``: ``|lam| > tau``) of modulus ``>= |lam0| - delta > 1``.

    Parameters
    ----------
    model : NoResetModel
        The joint recursion (attributes ``Phi, X, Y, T, n, d``).
    lam0 : complex
        An eigenvalue estimate, ``|lam0| > max(1, tau) (1 + WINDING_MIN_MARGIN)``.
    tau : float
        A proven upper bound on ``||T||_2``.

    Returns
    -------
    proven : bool
        True when the winding number of ``det F`` on the circle is proven ``>= 1``.
    reason : str
        The numbers behind it (or why nothing is proven).

    Examples
    --------
    >>> import types
    >>> import numpy as np
    >>> from liftedilc.certification.noreset import divergence_test_complex
    >>> # M = [[Phi, X], [Y, T]] with T = I/2: F(lam) = lam - 1/2 + 2 / (lam - 1/2)
    >>> model = types.SimpleNamespace(n=1, d=2, Phi=np.array([[0.5]]), X=np.ones((1, 2)),
    ...                               Y=-np.ones((2, 1)), T=0.5 * np.eye(2))
    >>> proven, why = divergence_test_complex(model, 0.5 + 1.4j, 0.5)  # eig 1/2 + j sqrt(2)
    >>> proven, why.startswith("det F winds 1 time")
    (True, True)
    """
    n = model.n
    floor = max(1.0, tau)
    r0 = abs(complex(lam0))
    if n == 0 or not r0 > floor * (1 + WINDING_MIN_MARGIN):
        return False, (f"|lambda_0| = {r0!r} not above max(1, tau) = {floor!r} by the "
                       f"relative margin {WINDING_MIN_MARGIN:g} (WINDING_MIN_MARGIN)")
    delta = 0.5 * (r0 - floor)
    S, Si = _balancing(model.X, model.Y, n)
    XS, YS, PhiS = S @ model.X, model.Y @ Si, S @ model.Phi @ Si
    xi, eta = _norm_upper(XS, model.d), _norm_upper(YS, model.d)
    rmin = r0 - delta
    L = 1.0 + xi * eta / (rmin - tau) ** 2
    for K in WINDING_POINTS:
        lams = complex(lam0) + delta * np.exp(2j * np.pi * np.arange(K) / K)
        h = 2 * np.pi * delta / K
        Fs, s_min, errs = [], [], []
        for lam in lams:
            Z, res = _solve_shifted(model, lam, YS)
            F = lam * np.eye(n) - PhiS - XS @ Z
            err = xi * res * math.sqrt(n) / (abs(lam) - tau) + BLOCK_ROUNDING_FACTOR * (
                model.d + n) * EPS * (abs(lam) + float(np.linalg.norm(F, 2)))
            Fs.append(F)
            errs.append(err)
            s_min.append(float(np.linalg.svd(F, compute_uv=False)[-1]))
        ok = True
        for j in range(K):
            k = (j + 1) % K
            margin = s_min[j] - errs[j]
            q = (L * h + errs[j] + errs[k]) / margin if margin > 0 else math.inf
            if not q < 1 or n * math.asin(q) >= math.pi / 2:
                ok = False
                break
        if not ok:
            continue
        dets = np.array([np.linalg.det(F) for F in Fs])
        winding = int(round(float(np.sum(np.angle(np.roll(dets, -1) / dets))) / (2 * np.pi)))
        if winding >= 1:
            return True, (f"det F winds {winding} time(s) around 0 on |lambda - {lam0:.6g}| = "
                          f"{delta:.3g} ({K} points, steps proven): an eigenvalue of M of "
                          f"modulus >= {rmin!r}")
        return False, f"det F winds {winding} times around 0 on the circle ({K} points)"
    return False, (f"the circle around {lam0:.6g} is too close to a zero of det F for "
                   f"{WINDING_POINTS[-1]} points (step control failed)")


#: Time weightings tried: ``beta`` per sample (``D_j = beta^(j - d + 1)``); those with
#: ``beta^(d-1) > MAX_TIME_WEIGHT_RATIO`` are skipped.
TIME_WEIGHT_RATES = (1.0, 1.001, 1.002, 1.003, 1.005, 1.0075, 1.01, 1.02)

#: Lanczos tolerance and steps of the estimate that chooses ``beta`` (a choice, no claim).
LANCZOS_CHOICE_RTOL = 1e-4
LANCZOS_CHOICE_MAXITER = 80

#: Largest ratio of the time weights (end of the window over its start).
MAX_TIME_WEIGHT_RATIO = 1e12


def _choose_beta(model, reset: Certificate, rates) -> tuple[float, float]:
    """``(beta, estimated bound)``: the time weighting with the smallest estimated bound.

    The estimate of ``||D T D^-1||`` (Lanczos, a lower bound) only chooses ``beta``; the
    chosen map is then certified.
    """
    best = (1.0, math.inf)
    for beta in rates:
        beta = float(beta)
        if beta < 1.0 or (model.d - 1) * math.log(beta) > math.log(MAX_TIME_WEIGHT_RATIO):
            continue
        TD = scaled_map(model.T, beta)
        tau = float(reset.upper) if beta == 1.0 else 1.001 * _norm_estimate(TD)
        if not math.isfinite(tau):
            continue
        b = min(c.bound for c in _best_for(model, TD, beta, tau))
        if b < best[1]:
            best = (beta, b)
    return best


def _verdict(model, best: Weighting, wit: float, tau: float, vals, timings, notes):
    """``(verdict, reason, rho_lower)`` from the bounds (module docs)."""
    if best.bound < 1.0:
        return "monotonic", (f"||M||_W <= {best.bound!r} < 1 in {_NORM_TEXT[best.norm]} "
                             f"(S = {best.kind}, time weighting beta = {best.beta!r})"), None
    t3 = time.perf_counter()
    lam = _real_candidate(vals, tau)
    proven, why = (False, "no real eigenvalue estimate >= 1 above the reset bound: no "
                   "Schur complement test")
    if lam is not None:
        proven, why = divergence_test(model, lam, tau)
    if not proven and vals is not None and tau < 1e300:
        top = complex(vals[int(np.argmax(np.abs(vals)))])
        if abs(top) > max(1.0, tau):
            ok, why_c = divergence_test_complex(model, top, tau)
            if ok:
                proven, lam = True, 0.5 * (abs(top) + max(1.0, tau))
            why = f"{why}; {why_c}"
    timings["divergence_test"] = time.perf_counter() - t3
    notes.append(why)
    if proven:
        return "divergent", f"rho(M) >= {lam!r} > 1 ({why})", lam
    if wit > 1.0:
        return "not monotonic", (f"reset witness ||T v|| / ||v|| >= {wit!r} > 1: z = (0, v) "
                                 "grows in every weighting diag(w S, I)"), None
    return "inconclusive", (f"||M||_W <= {best.bound!r} >= 1 and no witness above 1 (reset "
                            f"witness {wit!r})"), None


def _checked_dense(model, T_dense) -> np.ndarray:
    """``T_dense`` after a check against the model's own ``T`` (one random vector)."""
    Td = np.asarray(T_dense, dtype=float)
    if Td.shape != (model.d, model.d):
        raise DimensionError(f"T_dense must be {model.d} x {model.d}, got {Td.shape}")
    v = np.random.default_rng(0).standard_normal(model.d)
    ref = apply(model.T, v)
    if np.linalg.norm(Td @ v - ref) > 1e-9 * max(np.linalg.norm(ref), 1e-300):
        raise DimensionError("T_dense does not reproduce the model's reset map (relative "
                             "difference above 1e-9 on a random vector)")
    return Td


def certify_noreset(model, *, reset: Certificate | None = None, model_name: str = "no reset",
                    dense_max: int = 600, reset_options: dict | None = None,
                    time_weights_tried=TIME_WEIGHT_RATES, T_dense=None) -> NoResetCertificate:
    """Certify (or refute) convergence of the no-reset recursion ``z_{k+1} = M z_k``.

    Parameters
    ----------
    model : NoResetModel
        From :func:`liftedilc.noreset.noreset_model` (or the repetitive lifting).
    reset : Certificate, optional
        The reset map's certificate (computed with ``certify(model.T, **reset_options)``
        when not given).
    model_name : str
        ``"no reset"`` or ``"repetitive"`` (stored: the verdict names what it proves).
    dense_max : int
        Largest ``n + d`` for the dense eigenvalue estimate (else Arnoldi).
    reset_options : dict, optional
        Keywords of :func:`~liftedilc.certification.certify` for the reset map and the
        time-weighted one (for example ``dense=True`` for a matrix-free Q-filtered map
        above 1000 samples).
    time_weights_tried : sequence of float
        Rates ``beta`` (per sample) of the time weighting tried (``1``: none).
    T_dense : ndarray, optional
        ``T`` as a dense array (checked against ``T``'s matvec on a random vector), used
        for the reset and the time-weighted certificates: a matrix-free map whose dense
        form the caller can build faster than column by column.

    Returns
    -------
    NoResetCertificate
        The verdict, the weighting and bound that prove it, and the reset certificate.

    Raises
    ------
    SystemTypeError
        ``model`` lacks the attributes of a ``NoResetModel``, or ``model_name`` is not one
        of :data:`MODELS`.
    DimensionError
        ``T_dense`` has the wrong shape or does not reproduce the model's reset map.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc import p_type
    >>> from liftedilc.laws import ArimotoLaw
    >>> from liftedilc.noreset import noreset_model
    >>> loop = ct.ss([[0.5]], [[1.0]], [[0.5]], 0, 1.0)
    >>> cert = certify_noreset(noreset_model(loop, ArimotoLaw(p_type(0.5, 20))))
    >>> cert.verdict, cert.reset.verdict
    ('monotonic', 'monotonic')
    >>> bool(cert.bound >= cert.reset.upper)
    True
    """
    for a in ("Phi", "X", "Y", "T", "n", "d"):
        if not hasattr(model, a):
            raise SystemTypeError(f"model must be a NoResetModel, got {type(model).__name__}")
    if model_name not in MODELS:
        raise SystemTypeError(f"model_name must be one of {MODELS}, got {model_name!r}")
    t0 = time.perf_counter()
    timings, opts = {}, dict(reset_options or {})
    T = model.T if T_dense is None else _checked_dense(model, T_dense)
    if T_dense is not None:
        model = dataclasses.replace(model, T=T)
    if reset is None:
        reset = certify(T, **opts, label=f"reset map ({model.space})")
    timings["reset"] = time.perf_counter() - t0
    tau, wit = float(reset.upper), float(reset.lower)
    t1 = time.perf_counter()
    cands, beta, scaled = [], 1.0, None
    if math.isfinite(tau):
        cands = _best_for(model, model.T, 1.0, tau)
        beta, _ = _choose_beta(model, reset, time_weights_tried)
    if beta != 1.0:
        scaled = certify(scaled_map(model.T, beta), **opts,
                         label=f"time-weighted reset map (beta = {beta!r})")
        if math.isfinite(scaled.upper):
            cands += _best_for(model, scaled_map(model.T, beta), beta, float(scaled.upper))
    # Without a rigorous bound on the reset map there is no bound on M (nothing to weigh).
    best = min(cands, key=lambda c: c.bound) if cands else Weighting(
        "identity", "2", np.eye(model.n), 1.0, 1.0, math.inf, math.inf, math.inf, tau,
        math.inf)
    timings["blocks"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    vals, est_method = None, "not computed (the bound proves rho(M) < 1)"
    if best.bound >= 1.0 or model.n + model.d <= dense_max:
        vals, est_method = _estimate_eigs(model, dense_max)
    est = None if vals is None else float(np.max(np.abs(vals)))
    timings["rho_estimate"] = time.perf_counter() - t2
    notes = [f"rho(M) estimate {est!r} ({est_method}; not a proof)",
             f"weighting S = {best.kind}, {_NORM_TEXT[best.norm]}, w = {best.w!r}, time "
             f"weighting beta = {best.beta!r} (D_j = beta^(j - d + 1)); blocks phi = "
             f"{best.phi:.6g}, xi = {best.xi:.6g}, eta = {best.eta:.6g}, tau = {best.tau:.6g}"]
    verdict, reason, rho_lower = _verdict(model, best, wit, tau, vals, timings, notes)
    timings["total"] = time.perf_counter() - t0
    return NoResetCertificate(
        verdict=verdict, reason=reason, model=model_name, space=model.space,
        bound=float(best.bound), rho_upper=best.bound if math.isfinite(best.bound) else None,
        rho_lower=rho_lower, rho_estimate=est, witness_lower=wit, weighting=best, reset=reset,
        scaled_reset=scaled,
        candidates=[{"kind": c.kind, "norm": c.norm, "beta": c.beta, "bound": c.bound,
                     "w": c.w, "phi": c.phi, "xi": c.xi, "eta": c.eta, "tau": c.tau}
                    for c in cands],
        timings=timings, notes=tuple(notes))


__all__ = ["BLOCK_ROUNDING_FACTOR", "SOLVE_RTOL", "GRAMIAN_REGULARIZATION", "MODELS",
           "TIME_WEIGHT_RATES", "MAX_TIME_WEIGHT_RATIO", "Weighting", "NoResetCertificate",
           "perron", "time_weights", "scaled_map", "divergence_test",
           "divergence_test_complex", "WINDING_POINTS", "WINDING_MIN_MARGIN", "certify_noreset"]
