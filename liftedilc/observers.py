"""Extended state observer (ESO) for an unmatched disturbance, as a lifted filter.

Augmented plant (paper Eq. 13): the disturbance ``d`` becomes a state with ``d' = 0``
(driven by the unknown ``d'``)::

    A~ = [[A, B_d], [0, 0]],   B~_u = [B_u; 0],   C~ = [C, 0],   forcing [0, ..., 0, 1]^T d'

(the paper's Eq. 15 writes ``B~_u d'``; the forcing enters the last state:
``docs/paper-corrections.md``, section 4).
The pair ``(A~, C~)`` must be observable (:func:`check_observable`, PBH test on the
balanced pair, relative tolerance :data:`OBSERVABILITY_RTOL`).

Discrete observer (what runs): ``(A~, B~_u)`` sampled by ZOH at ``dt`` (exact for a
piecewise-constant input *and disturbance*), in **predictor form**::

    xh(n+1) = Ad xh(n) + Bd v(n) + L (y(n) - C~ xh(n))        error matrix Ad - L C~

This is the form of the working gain in ``docs/paper-corrections.md`` (section 3):
discrete poles ``exp(-dt {R/Ls, 4000, 5000, 6000})`` give
``L ~ [0.14622, 698.03, -464.97, 1.8230e6]``.
The estimate handed to the compensation is by default the *measurement-updated* one
(``output="filtered"``), ``xf(n) = xh(n) + M (y(n) - C~ xh(n))`` with ``M = Ad^-1 L``
(the current-estimator gain of the same observer: identical error eigenvalues, one sample
fresher); ``output="predicted"`` returns ``xh(n)``.

Pole choice: the poles must be **distinct**. A single-output pole placement with a repeated
pole is a Jordan block: its eigenvalues move by ``eps^(1/k)`` under rounding (a 4-fold pole
misplaced by ~1e-4 relative) and the error response overshoots (``t^k`` terms). Place one
pole at ``R/Ls`` (:func:`liftedilc.apps.amb.amb_eso_poles`): it cancels the slow zero of the
disturbance
channel seen by the observer, so the estimate does not carry a slow ``exp(-R/Ls t)`` tail.

Lifted form: with ``v`` (applied voltage) at samples ``0..N-1`` and ``y`` at ``1..N``
(``docs/theory/lifting.md``), ``dh = F_u v + F_y y`` where ``dh`` is at samples ``0..N-1`` and both
``F_u`` and ``F_y`` are strictly causal (``dh(n)`` uses ``v`` up to ``n-1`` and ``y`` up to
``y(n)``, which is lifted index ``n-1``). For the plant without disturbance and zero initial
states, the observer is exact: ``F_u + F_y G = 0``.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass

import control as ct
import numpy as np
import scipy.linalg as sla
import scipy.signal as sig

from liftedilc._validate import as_int, as_matrix, as_positive, as_signal, as_vector, check_choice
from liftedilc.errors import (
    DimensionError,
    NotSISOError,
    ObserverError,
    SampleTimeError,
    SystemTypeError,
)
from liftedilc.operators.statespace import realization
from liftedilc.operators.toeplitz import CausalToeplitz

#: Relative tolerance of the PBH observability test (smallest singular value of
#: ``[lambda I - A; C]`` on the balanced pair, relative to its largest).
OBSERVABILITY_RTOL = 1e-10

#: Minimum relative separation ``|p_i - p_j| / max(1, |p_i|)`` between observer poles.
DISTINCT_POLE_RTOL = 1e-6

#: Relative tolerance on the poles achieved by pole placement.
PLACEMENT_RTOL = 1e-6

OBSERVER_OUTPUTS = ("filtered", "predicted")


@dataclass(frozen=True)
class AugmentedPlant:
    """Continuous augmented plant of paper Eq. (13) (disturbance as the last state).

    Built by :func:`augmented_plant`.

    Parameters
    ----------
    A : ndarray, shape (n+1, n+1)
        ``A~ = [[A, B_d], [0, 0]]``.
    Bu : ndarray, shape (n+1, 1)
        Voltage input ``[B_u; 0]``.
    Bd : ndarray, shape (n+1, 1)
        Forcing of the disturbance state by ``d'``: ``[0, ..., 0, 1]^T``.
    C : ndarray, shape (1, n+1)
        ``C~ = [C, 0]``.

    Examples
    --------
    >>> import control as ct
    >>> msd = ct.ss([[0, 1], [-4, -0.4]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    >>> from liftedilc.observers import augmented_plant
    >>> aug = augmented_plant(msd)
    >>> aug.order, aug.Bd.ravel().tolist(), aug.C.ravel().tolist()
    (3, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    """

    A: np.ndarray
    Bu: np.ndarray
    Bd: np.ndarray
    C: np.ndarray

    @property
    def order(self) -> int:
        return int(self.A.shape[0])


def augmented_plant(plant) -> AugmentedPlant:
    """Augment a plant with inputs ``[u, d]`` by the disturbance state (Eq. 13).

    Parameters
    ----------
    plant : control.StateSpace
        Continuous, inputs ``[u, d]``, one output.

    Returns
    -------
    AugmentedPlant
        The augmented matrices, order ``n + 1``.

    Raises
    ------
    SystemTypeError
        If ``plant`` is not a ``control.StateSpace``.
    SampleTimeError
        If ``plant`` is discrete-time.
    NotSISOError
        If ``plant`` does not have inputs ``[u, d]`` and one output.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.observers import augmented_plant
    >>> msd = ct.ss([[0, 1], [-4, -0.4]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    >>> augmented_plant(msd).A.shape
    (3, 3)
    """
    if not isinstance(plant, ct.StateSpace):
        raise SystemTypeError(f"plant must be a control.StateSpace, got {type(plant).__name__}")
    if not ct.isctime(plant, strict=True):
        raise SampleTimeError(f"plant must be continuous-time (the ESO is designed on the "
                              f"continuous model, then sampled), got dt={plant.dt}")
    if plant.ninputs != 2 or plant.noutputs != 1:
        raise NotSISOError(f"plant must have inputs [u, d] and one output, got "
                           f"{plant.ninputs} inputs, {plant.noutputs} outputs")
    A = np.asarray(plant.A, float)
    n = A.shape[0]
    At = np.block([[A, np.asarray(plant.B, float)[:, 1:2]], [np.zeros((1, n + 1))]])
    Bu = np.vstack([np.asarray(plant.B, float)[:, :1], [[0.0]]])
    Bd = np.zeros((n + 1, 1))
    Bd[-1, 0] = 1.0
    C = np.hstack([np.asarray(plant.C, float), [[0.0]]])
    return AugmentedPlant(At, Bu, Bd, C)


def check_observable(A, C, *, rtol: float = OBSERVABILITY_RTOL) -> None:
    """Raise :class:`ObserverError` unless ``(A, C)`` is observable (PBH test).

    The pair is balanced first (:func:`scipy.linalg.matrix_balance` on ``[A; C]``-compatible
    diagonal scaling) so that physical units do not decide the rank.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix (continuous or discrete: the test is the same).
    C : array_like, shape (p, n)
        Output matrix.
    rtol : float
        A mode counts as unobservable when ``sigma_min / sigma_max <= rtol`` of
        ``[lambda I - A; C]`` (default :data:`OBSERVABILITY_RTOL`).

    Raises
    ------
    DimensionError
        If ``A`` is not square or ``C`` does not have ``n`` columns.
    ObserverError
        If a mode of ``A`` is invisible in ``C``.

    Examples
    --------
    >>> from liftedilc.observers import check_observable
    >>> check_observable([[0.0, 1.0], [-4.0, -0.4]], [[1.0, 0.0]])
    >>> check_observable([[1.0, 0.0], [0.0, 2.0]], [[1.0, 0.0]])
    Traceback (most recent call last):
    ...
    liftedilc.errors.ObserverError: (A~, C~) is not observable: the mode lambda = 2 ...
    """
    A = as_matrix(A, "A", square=True)
    C = as_matrix(C, "C")
    n = A.shape[0]
    if C.shape[1] != n:
        raise DimensionError(f"C must have {n} columns, got shape {C.shape}")
    _, T = sla.matrix_balance(A, permute=False)
    t = np.diag(T)
    Ab = A * (1 / t)[:, None] * t[None, :]
    Cb = C * t[None, :]
    Cb = Cb / max(np.linalg.norm(Cb), 1e-300) * max(np.linalg.norm(Ab), 1.0)
    for lam in np.linalg.eigvals(Ab):
        M = np.vstack([lam * np.eye(n) - Ab, Cb])
        s = np.linalg.svd(M, compute_uv=False)
        if s[-1] <= rtol * s[0]:
            raise ObserverError(
                f"(A~, C~) is not observable: the mode lambda = {lam:.6g} is invisible in the "
                f"output (PBH: sigma_min/sigma_max = {s[-1] / s[0]:.2e} <= rtol={rtol:g}); "
                "the disturbance cannot be estimated from this measurement")


def validate_gain(A, C, L, *, domain: str = "continuous") -> np.ndarray:
    """Eigenvalues of ``A - L C`` if the observer is stable, else :class:`ObserverError`.

    ``domain="continuous"``: all eigenvalues must have negative real part (Hurwitz);
    ``"discrete"``: modulus below one.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix of the (augmented) model.
    C : array_like, shape (1, n)
        Output matrix.
    L : array_like, shape (n,)
        Observer gain.
    domain : str
        ``"continuous"`` or ``"discrete"``.

    Returns
    -------
    ndarray of complex
        Eigenvalues of ``A - L C``, sorted by decreasing real part.

    Raises
    ------
    InvalidChoiceError
        If ``domain`` is unknown.
    DimensionError
        If the shapes of ``A``, ``C`` and ``L`` do not agree.
    ObserverError
        If the error dynamics are unstable (the message lists the eigenvalues).

    Examples
    --------
    The paper's gain is rejected on the bearing:

    >>> from liftedilc.errors import ObserverError
    >>> from liftedilc.observers import augmented_plant, validate_gain
    >>> from liftedilc.apps.amb import amb_linear_model
    >>> aug = augmented_plant(amb_linear_model())
    >>> try:
    ...     validate_gain(aug.A, aug.C, [-547.2, -340, -40, -60])
    ... except ObserverError as exc:
    ...     print(str(exc)[:44])
    observer gain L = [-547.2, -340, -40, -60] d
    """
    check_choice(domain, "domain", ("continuous", "discrete"))
    A = as_matrix(A, "A", square=True)
    C = as_matrix(C, "C")
    n = A.shape[0]
    L = as_vector(np.ravel(np.asarray(L, dtype=float)), "L", length=n).reshape(n, 1)
    eig = np.linalg.eigvals(A - L @ C)
    eig = eig[np.lexsort((eig.imag, -eig.real))]
    if domain == "continuous":
        bad = eig.real >= 0
        what = "is not Hurwitz (eigenvalues with Re >= 0)"
    else:
        bad = np.abs(eig) >= 1
        what = "is not Schur stable (eigenvalues with |z| >= 1)"
    if np.any(bad):
        Ls = ", ".join(f"{v:g}" for v in L.ravel())
        raise ObserverError(
            f"observer gain L = [{Ls}] does not stabilize the estimation error: "
            f"A~ - L C~ {what}; eigenvalues "
            + ", ".join(_fmt(v) for v in eig))
    return eig


def _fmt(v: complex) -> str:
    if abs(v.imag) <= 1e-12 * max(1.0, abs(v)):
        return f"{v.real:.6g}"
    return f"{v.real:.6g}{v.imag:+.6g}j"


def _check_distinct(poles: np.ndarray) -> None:
    for i in range(len(poles)):
        for j in range(i):
            if abs(poles[i] - poles[j]) <= DISTINCT_POLE_RTOL * max(1.0, abs(poles[i])):
                raise ObserverError(
                    f"observer poles must be distinct: poles {poles[j]:.8g} and {poles[i]:.8g} "
                    "coincide; a repeated pole is a Jordan block that overshoots and is "
                    "misplaced in floating point (error ~ eps^(1/multiplicity))")


@dataclass(frozen=True)
class ESO:
    """A discrete extended state observer ``dh = F_u v + F_y y``.

    Built by :func:`design_eso` or :func:`eso_from_gain`.

    Parameters
    ----------
    Ad, Bd, C : ndarray
        ZOH-sampled augmented model (``Bd`` is the voltage input column).
    L : ndarray, shape (n+1,)
        Predictor-form gain.
    dt : float
        Sample time (s).
    output : str
        ``"filtered"`` (measurement-updated estimate, default) or ``"predicted"``.
    eigenvalues : ndarray
        Eigenvalues of ``Ad - L C`` (the estimation-error poles).
    augmented : AugmentedPlant
        The continuous augmented model.

    Examples
    --------
    >>> import control as ct
    >>> msd = ct.ss([[0, 1], [-4, -0.4]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    >>> import numpy as np
    >>> from liftedilc import design_eso
    >>> eso = design_eso(msd, dt=0.01, poles=np.exp(-0.01 * np.array([20.0, 30.0, 40.0])))
    >>> eso.order, eso.output, eso.system().input_labels
    (3, 'filtered', ['v', 'y'])
    >>> F_u, F_y = eso.lifted(50)
    >>> F_u.shape
    (50, 50)
    """

    Ad: np.ndarray
    Bd: np.ndarray
    C: np.ndarray
    L: np.ndarray
    _: KW_ONLY
    dt: float
    output: str
    eigenvalues: np.ndarray
    augmented: AugmentedPlant

    @property
    def order(self) -> int:
        return int(self.Ad.shape[0])

    @property
    def M(self) -> np.ndarray:
        """Measurement-update gain ``Ad^-1 L`` of the filtered estimate."""
        return np.linalg.solve(self.Ad, self.L)

    def system(self) -> ct.StateSpace:
        """Observer as a discrete ``control.StateSpace``: inputs ``[v, y]``, output ``dh``.

        ``y`` here is the sampled measurement ``y(n)`` at the same instant as ``v(n)``.
        """
        n = self.order
        L = self.L.reshape(n, 1)
        A = self.Ad - L @ self.C
        B = np.hstack([self.Bd, L])
        sel = np.zeros((1, n))
        sel[0, -1] = 1.0
        if self.output == "filtered":
            M = self.M.reshape(n, 1)
            Cout = sel @ (np.eye(n) - M @ self.C)
            D = np.array([[0.0, float((sel @ M).item())]])
        else:
            Cout, D = sel, np.zeros((1, 2))
        return ct.ss(A, B, Cout, D, self.dt, inputs=["v", "y"], outputs=["d_hat"])

    def lifted(self, N: int) -> LiftedObserver:
        """The lifted filter ``(F_u, F_y)`` over ``N`` samples (windows of the module docs)."""
        N = as_int(N, "N", minimum=1)
        s = self.system()
        A, B, C, D = (np.asarray(M, float) for M in (s.A, s.B, s.C, s.D))
        ru = realization(A, B[:, 0], C, D[0, 0])
        # F_y acts on y(1..N): y(n) = lifted y[n-1], so F_y = F_y' Z (one-sample delay).
        ry = realization(A, B[:, 1], C, D[0, 1])
        Z = CausalToeplitz(np.eye(1, N, 1).ravel() if N > 1 else np.zeros(1),
                           realization=realization([[0.0]], [1.0], [1.0], 0.0))
        Fu = CausalToeplitz(ru.markov(N), realization=ru)
        Fy = CausalToeplitz(ry.markov(N), realization=ry) @ Z
        return LiftedObserver(Fu, Fy)

    def run(self, v, y_time) -> np.ndarray:
        """Sample-by-sample observer run: ``dh(n)`` from ``v(n)`` and ``y(n)``, zero start."""
        v = as_vector(v, "v")
        y_time = as_signal(y_time, "y_time", v.shape[0])
        n = self.order
        x = np.zeros(n)
        L, C, M = self.L, self.C.ravel(), self.M
        out = np.empty(v.shape[0])
        for k in range(v.shape[0]):
            innov = y_time[k] - C @ x
            out[k] = (x[-1] + M[-1] * innov) if self.output == "filtered" else x[-1]
            x = self.Ad @ x + self.Bd[:, 0] * v[k] + L * innov
        return out


@dataclass(frozen=True)
class LiftedObserver:
    """``dh = F_u v + F_y y`` with ``v`` at samples ``0..N-1`` and ``y`` at ``1..N``.

    Built by :meth:`ESO.lifted`; unpacks as ``F_u, F_y``.

    Parameters
    ----------
    F_u : CausalToeplitz
        Voltage ``v`` to estimate ``dh`` (strictly causal).
    F_y : CausalToeplitz
        Displacement ``y`` (samples ``1..N``) to estimate ``dh`` (strictly causal).

    Examples
    --------
    The lifted filter gives the sample-by-sample run of the observer (zero start):

    >>> import control as ct
    >>> msd = ct.ss([[0, 1], [-4, -0.4]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    >>> import numpy as np
    >>> from liftedilc import design_eso
    >>> eso = design_eso(msd, dt=0.01, poles=np.exp(-0.01 * np.array([20.0, 30.0, 40.0])))
    >>> v, y = np.sin(0.1 * np.arange(40)), np.cos(0.1 * np.arange(1, 41))
    >>> y_time = np.concatenate([[0.0], y[:-1]])  # y(n) at the instant of v(n)
    >>> bool(np.allclose(eso.lifted(40).estimate(v, y), eso.run(v, y_time)))
    True
    """

    F_u: CausalToeplitz
    F_y: CausalToeplitz

    def __iter__(self):
        return iter((self.F_u, self.F_y))

    def estimate(self, v, y) -> np.ndarray:
        return self.F_u.matvec(v) + self.F_y.matvec(y)


def _sampled(aug: AugmentedPlant, dt: float):
    n = aug.order
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = aug.A * dt
    M[:n, n:] = aug.Bu * dt
    E = sla.expm(M)
    return E[:n, :n], E[:n, n:]


def design_eso(plant, *, dt: float, poles, output: str = "filtered") -> ESO:
    """Discrete ESO by pole placement (distinct poles) on the ZOH-sampled augmented plant.

    Parameters
    ----------
    plant : control.StateSpace
        Continuous plant with inputs ``[u, d]``.
    dt : float
        Sample time.
    poles : array_like
        Discrete poles of ``Ad - L C~`` (distinct, inside the unit circle). There is no
        default: observer poles are a design decision (for the bearing,
        :func:`liftedilc.apps.amb.amb_eso_poles` places one at the coil pole ``R/Ls``).
    output : str
        ``"filtered"`` or ``"predicted"`` estimate (see module docs).

    Returns
    -------
    ESO
        The discrete observer with gain ``L`` and its error eigenvalues.

    Raises
    ------
    ParameterError
        If ``dt`` is not positive.
    InvalidChoiceError
        If ``output`` is unknown.
    SystemTypeError, SampleTimeError, NotSISOError
        As in :func:`augmented_plant`.
    DimensionError
        If ``poles`` does not have ``n + 1`` entries.
    ObserverError
        If the augmented pair is unobservable, or the poles are not finite, not inside
        the unit circle, not distinct, or not reached by the placement.

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from liftedilc import design_eso
    >>> msd = ct.ss([[0, 1], [-4, -0.4]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    >>> eso = design_eso(msd, dt=0.01, poles=np.exp(-0.01 * np.array([20.0, 30.0, 40.0])))
    >>> bool(np.abs(eso.eigenvalues).max() < 1)
    True
    """
    dt = as_positive(dt, "dt")
    check_choice(output, "output", OBSERVER_OUTPUTS)
    aug = augmented_plant(plant)
    check_observable(aug.A, aug.C)
    poles = np.asarray(poles, dtype=complex).ravel()
    if not np.all(np.isfinite(poles)):
        raise ObserverError(f"poles must be finite, got {poles}")
    if poles.size != aug.order:
        raise DimensionError(f"poles must have {aug.order} entries, got {poles.size}")
    if np.any(np.abs(poles) >= 1):
        raise ObserverError("discrete observer poles must lie inside the unit circle, got "
                            + ", ".join(_fmt(v) for v in poles))
    _check_distinct(poles)
    Ad, Bd = _sampled(aug, dt)
    check_observable(Ad, aug.C)
    res = sig.place_poles(Ad.T, aug.C.T, poles)
    L = np.asarray(res.gain_matrix, float).T.ravel()
    eig = np.linalg.eigvals(Ad - L[:, None] @ aug.C)
    err = max(np.min(np.abs(eig - q)) for q in poles)
    if err > PLACEMENT_RTOL:
        raise ObserverError(f"pole placement missed the requested poles by {err:.2e} "
                            f"(> {PLACEMENT_RTOL:g}); achieved " + ", ".join(map(_fmt, eig)))
    return ESO(Ad=Ad, Bd=Bd, C=aug.C, L=L, dt=dt, output=output,
               eigenvalues=np.sort_complex(eig), augmented=aug)


def eso_from_gain(L, plant, *, dt: float, domain: str = "discrete",
                  output: str = "filtered") -> ESO:
    """An ESO with a user-given gain, validated.

    ``domain="discrete"``: ``L`` is the predictor gain of the sampled observer.
    ``domain="continuous"``: ``L`` is the gain of the paper's continuous observer (Eq. 14);
    it is checked for Hurwitz ``A~ - L C~`` and then implemented in predictor form with the
    integrated gain ``int_0^dt expm(A~ s) ds L`` (checked again, discrete).

    Parameters
    ----------
    L : array_like, shape (n+1,)
        The observer gain (discrete predictor gain, or the continuous gain).
    plant : control.StateSpace
        Continuous plant with inputs ``[u, d]``, one output.
    dt : float
        Sample time (s).
    domain : str
        ``"discrete"`` or ``"continuous"`` (the domain of ``L``).
    output : str
        ``"filtered"`` or ``"predicted"`` estimate.

    Returns
    -------
    ESO
        The discrete observer.

    Raises
    ------
    ParameterError
        If ``dt`` is not positive.
    InvalidChoiceError
        If ``domain`` or ``output`` is unknown.
    DimensionError
        If ``L`` does not have ``n + 1`` entries.
    SystemTypeError, SampleTimeError, NotSISOError
        As in :func:`augmented_plant`.
    ObserverError
        If the error dynamics are unstable (message lists the eigenvalues) or the
        augmented pair is unobservable.

    Examples
    --------
    A gain designed elsewhere, handed back in:

    >>> import control as ct
    >>> msd = ct.ss([[0, 1], [-4, -0.4]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    >>> import numpy as np
    >>> from liftedilc.observers import design_eso, eso_from_gain
    >>> eso = design_eso(msd, dt=0.01, poles=np.exp(-0.01 * np.array([20.0, 30.0, 40.0])))
    >>> again = eso_from_gain(eso.L, msd, dt=0.01)
    >>> bool(np.allclose(again.eigenvalues, eso.eigenvalues))
    True
    """
    dt = as_positive(dt, "dt")
    check_choice(output, "output", OBSERVER_OUTPUTS)
    aug = augmented_plant(plant)
    check_observable(aug.A, aug.C)
    n = aug.order
    Lv = as_vector(np.ravel(np.asarray(L, dtype=float)), "L", length=n)
    Ad, Bd = _sampled(aug, dt)
    if domain == "continuous":
        validate_gain(aug.A, aug.C, Lv, domain="continuous")
        # Discrete implementation: the sampled model with the gain integrated over one
        # sample, Ld = int_0^dt expm(A~ s) ds L (the ZOH image of the injection L y).
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = aug.A * dt
        M[:n, n] = Lv * dt
        Lv = sla.expm(M)[:n, n]
    else:
        check_choice(domain, "domain", ("continuous", "discrete"))
    eig = validate_gain(Ad, aug.C, Lv, domain="discrete")
    return ESO(Ad=Ad, Bd=Bd, C=aug.C, L=Lv, dt=dt, output=output,
               eigenvalues=np.sort_complex(eig), augmented=aug)


__all__ = ["OBSERVABILITY_RTOL", "DISTINCT_POLE_RTOL", "PLACEMENT_RTOL", "OBSERVER_OUTPUTS",
           "AugmentedPlant", "augmented_plant", "check_observable", "validate_gain",
           "ESO", "LiftedObserver", "design_eso", "eso_from_gain"]
