"""Lifting python-control systems to trial operators.

Convention (one, everywhere): a trial has input samples ``u(0..N-1)`` and output samples
``y(r..N-1+r)``, where ``r`` is the relative-degree shift, the index of the first nonzero
Markov parameter ``h_r``. The lifted operator is lower-triangular Toeplitz,
``G[i, j] = h_{r+i-j}``. A zero-order-hold discretization of a strictly proper plant has
``h_0 = D = 0`` and ``h_1 = C B != 0``, so ``r = 1``: ``u(0..N-1) -> y(1..N)``.

How ``r`` is detected: the Markov parameters ``h_0 .. h_{2n+1}`` (``n`` the state
dimension) are computed from the balanced state-space model; ``h_k`` counts as zero when
``|h_k| <= markov_rtol * max_j |h_j|`` (default :data:`MARKOV_RTOL` = 1e-8). Because
``h_1 = ... = h_n = 0`` implies ``h_k = 0`` for all ``k`` (Cayley-Hamilton), the first
``n + 1`` samples decide. Pass ``shift=`` to impose a shift (e.g. the same ``r`` for a
disturbance channel as for the input channel, so that both predict the same samples).
The derivation and the tolerance are in ``docs/theory/lifting.md``.

Channels of a MIMO system are chosen with ``input_indices=`` and ``output_indices=``, the
keywords of :func:`control.step_response` and :func:`control.impulse_response` (one index
each here: a lifted operator is one channel). The older ``input=``/``output=`` keywords
are still accepted.

Sample times are always explicit: a continuous system needs ``dt=``, a discrete one
carries its own.
"""

from __future__ import annotations

import numbers
import warnings

import control as ct
import numpy as np
import scipy.linalg as sla

from liftedilc._validate import as_int, as_positive, check_choice
from liftedilc.errors import (
    DimensionError,
    InvalidChoiceError,
    MarkovTruncationWarning,
    NotSISOError,
    NumericalError,
    ParameterError,
    SampleTimeError,
    SingularMarkovError,
    SystemTypeError,
)
from liftedilc.operators.statespace import Realization, markov_parameters, realization, shifted
from liftedilc.operators.toeplitz import CausalToeplitz

#: Relative tolerance below which a Markov parameter counts as zero (see module docs).
MARKOV_RTOL = 1e-8

DISCRETIZATION_METHODS = ("zoh", "foh", "bilinear", "tustin", "euler", "backward_diff")


def _as_statespace(system, name: str) -> ct.StateSpace:
    if isinstance(system, ct.TransferFunction):
        # Convert before sampling: discretizing in state space keeps the Markov parameters
        # accurate (a transfer-function round trip loses digits for fast sampling).
        num = np.trim_zeros(np.ravel(system.num[0][0]), "f") if system.ninputs == 1 \
            and system.noutputs == 1 else None
        if num is not None and len(num) > len(np.trim_zeros(np.ravel(system.den[0][0]), "f")):
            raise SystemTypeError(
                f"{name} is improper (numerator degree {len(num) - 1} > denominator degree "
                f"{len(np.trim_zeros(np.ravel(system.den[0][0]), 'f')) - 1}): it has no "
                "causal lifted operator")
        return ct.ss(system)
    if isinstance(system, ct.StateSpace):
        return system
    raise SystemTypeError(
        f"{name} must be a control.StateSpace or control.TransferFunction, got "
        f"{type(system).__name__}")


def discretize(system, dt: float | None = None, method: str = "zoh") -> ct.StateSpace:
    """Return a discrete-time ``control.StateSpace`` for ``system``.

    Continuous systems are sampled with :func:`control.sample_system` (``method``, ZOH by
    default) and need ``dt``. Discrete systems keep their own ``dt``; a given ``dt`` must
    match it (or sets it when the system's sample time is unspecified, ``dt=True``).

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc import discretize
    >>> discretize(ct.tf([1], [1, 1]), dt=0.1).dt
    0.1
    """
    sys = _as_statespace(system, "system")
    method = check_choice(method, "method", DISCRETIZATION_METHODS)
    if dt is not None:
        dt = as_positive(dt, "dt")
    if ct.isctime(sys, strict=True) or sys.dt is None:
        if dt is None:
            raise SampleTimeError(
                "system is continuous-time (dt=0); pass a sample time dt= to discretize it")
        return ct.sample_system(sys, dt, method=method)
    if sys.dt is True:
        if dt is None:
            raise SampleTimeError(
                "system is discrete with unspecified sample time (dt=True); pass dt=")
        return ct.ss(sys.A, sys.B, sys.C, sys.D, dt)
    if dt is not None and not np.isclose(dt, sys.dt, rtol=1e-12, atol=0):
        raise SampleTimeError(
            f"dt={dt} disagrees with the discrete system's own sample time {sys.dt}")
    return sys


def _channels(input_indices, output_indices, legacy: dict) -> tuple[int | None, int | None]:
    """Resolve ``input_indices``/``output_indices`` and the legacy ``input``/``output``."""
    unknown = set(legacy) - {"input", "output"}
    if unknown:
        raise InvalidChoiceError(
            f"unexpected keyword argument(s) {', '.join(sorted(unknown))}; channels are "
            "chosen with input_indices= and output_indices=")
    picked = []
    for new, old in ((input_indices, "input"), (output_indices, "output")):
        if old in legacy:
            if new is not None:
                raise InvalidChoiceError(f"give {old}_indices= or the older {old}=, not both")
            new = legacy[old]
        picked.append(_one_index(new, f"{old}_indices"))
    return picked[0], picked[1]


def _one_index(value, name: str) -> int | None:
    if value is None:
        return None
    if isinstance(value, (list, tuple, np.ndarray)):
        if len(value) != 1:
            raise DimensionError(f"{name} must name one channel (a lifted operator is SISO), "
                                 f"got {list(value)!r}")
        value = value[0]
    return as_int(value, name, minimum=0)


def siso_channel(sys: ct.StateSpace, input_indices: int | None = None,
                 output_indices: int | None = None, **legacy) -> ct.StateSpace:
    """The SISO subsystem from input ``input_indices`` to output ``output_indices``.

    The indices are required for MIMO systems (``input=``/``output=``: older names).
    """
    i_in, i_out = _channels(input_indices, output_indices, legacy)
    if i_in is None:
        if sys.ninputs != 1:
            raise NotSISOError(
                f"system has {sys.ninputs} inputs; choose one with input_indices= "
                f"(0..{sys.ninputs - 1})")
        i_in = 0
    if i_out is None:
        if sys.noutputs != 1:
            raise NotSISOError(
                f"system has {sys.noutputs} outputs; choose one with output_indices= "
                f"(0..{sys.noutputs - 1})")
        i_out = 0
    if i_in >= sys.ninputs:
        raise DimensionError(f"input={i_in} out of range: system has {sys.ninputs} inputs")
    if i_out >= sys.noutputs:
        raise DimensionError(f"output={i_out} out of range: system has {sys.noutputs} outputs")
    return ct.ss(sys.A, sys.B[:, [i_in]], sys.C[[i_out], :], sys.D[i_out, i_in], sys.dt)


def _realization(sysd: ct.StateSpace) -> Realization:
    for name, mat in (("A", sysd.A), ("B", sysd.B), ("C", sysd.C), ("D", sysd.D)):
        if not np.all(np.isfinite(mat)):
            raise SystemTypeError(f"system matrix {name} contains non-finite values")
    return realization(sysd.A, sysd.B, sysd.C, sysd.D)


def sampled_markov_parameters(system, n: int, *, dt: float | None = None,
                              method: str = "zoh", input_indices: int | None = None,
                              output_indices: int | None = None, **legacy) -> np.ndarray:
    """First ``n`` Markov parameters ``[h_0, h_1, ...]`` (``h_0 = D``) of the sampled system.

    The impulse response of one channel of ``system`` sampled at ``dt`` (continuous) or
    of the discrete system itself, computed from the balanced state-space model (see
    :mod:`liftedilc.operators.statespace`, whose ``markov_parameters(A, B, C, D, n)`` takes
    the matrices). Not :func:`control.markov`, which *estimates* Markov parameters from
    input/output data. Also available as ``markov`` (the older name).

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.lifting import sampled_markov_parameters
    >>> sampled_markov_parameters(ct.ss(0.5, 1, 1, 0, 1.0), 4)
    array([0.   , 1.   , 0.5  , 0.25])
    """
    n = as_int(n, "n", minimum=1)
    sysd = siso_channel(discretize(system, dt, method), input_indices, output_indices,
                        **legacy)
    return _realization(sysd).markov(n)


#: The older name of :func:`sampled_markov_parameters`.
markov = sampled_markov_parameters


def _detect_shift(h: np.ndarray, order: int, markov_rtol: float) -> int:
    scale = float(np.max(np.abs(h)))
    if scale == 0.0:
        raise SingularMarkovError("the system's impulse response is identically zero")
    nz = np.flatnonzero(np.abs(h[: order + 1]) > markov_rtol * scale)
    if nz.size == 0:
        raise SingularMarkovError(
            f"all Markov parameters h_0..h_{order} are below markov_rtol={markov_rtol:g} times "
            f"their maximum {scale:.3e}; the system is numerically zero")
    shift = int(nz[0])
    dropped = np.flatnonzero(h[:shift] != 0.0)
    if dropped.size:
        k = int(dropped[0])
        warnings.warn(
            f"relative-degree detection drops h_{k} = {h[k]:.3e} (below markov_rtol="
            f"{markov_rtol:g} times the largest, {scale:.3e}) and uses shift={shift}; pass "
            f"shift={k} to keep it, or a smaller markov_rtol", MarkovTruncationWarning,
            stacklevel=3)
    return shift


def relative_degree(system, *, dt: float | None = None, method: str = "zoh",
                    input_indices: int | None = None, output_indices: int | None = None,
                    markov_rtol: float = MARKOV_RTOL, **legacy) -> int:
    """Discrete relative degree ``r``: index of the first nonzero Markov parameter.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc import relative_degree
    >>> relative_degree(ct.tf([1], [1, 2, 1]), dt=0.01)  # ZOH: r = 1 for any strictly proper plant
    1
    """
    sysd = siso_channel(discretize(system, dt, method), input_indices, output_indices,
                        **legacy)
    real = _realization(sysd)
    h = real.markov(2 * real.order + 2)
    return _detect_shift(h, real.order, as_positive(markov_rtol, "markov_rtol"))


def continuous_relative_degree(system, *, input_indices: int | None = None,
                               output_indices: int | None = None, rtol: float = 1e-10,
                               **legacy) -> int:
    """Relative degree of a continuous system: the first ``k`` with ``C A^(k-1) B != 0``."""
    sys = _as_statespace(system, "system")
    if not ct.isctime(sys, strict=True):
        raise SampleTimeError(f"system must be continuous-time, got dt={sys.dt}")
    sys = siso_channel(sys, input_indices, output_indices, **legacy)
    if float(np.abs(sys.D).max()) > 0:
        return 0
    # Diagonal balancing (an exact similarity by powers of two) keeps the powers of A
    # well scaled (1/(s+100)^3 in companion form has ||A|| ~ 1e6).
    A, T = sla.matrix_balance(np.asarray(sys.A, float), permute=False)
    t = np.diag(T)
    B = np.asarray(sys.B, float).ravel() / t
    row = np.asarray(sys.C, float).ravel() * t
    nb = float(np.linalg.norm(B))
    # C A^k B is structurally zero when the row C A^k is orthogonal to B: compare it with
    # ||C A^k|| ||B|| (the cosine of their angle), which no scaling of A, B or C can fool.
    for k in range(A.shape[0]):
        v = float(row @ B)
        if abs(v) > rtol * float(np.linalg.norm(row)) * nb:
            return k + 1
        row = row @ A
    raise SingularMarkovError("the continuous system has zero transfer function "
                              f"(C A^k B = 0 for k = 0..{A.shape[0] - 1})")


def sampling_zeros(system, dt: float | None = None, method: str = "zoh",
                   input_indices: int | None = None, output_indices: int | None = None,
                   **legacy) -> np.ndarray:
    """Finite zeros of the sampled SISO system, sorted by real part (most negative first).

    For a ZOH-sampled plant of relative degree 3 they include the sampling zeros near
    ``-3.73`` and ``-0.27`` (the roots of ``z^2 + 4 z + 1``) as ``dt -> 0``.
    """
    from liftedilc.operators.statespace import invariant_zeros

    sysd = siso_channel(discretize(system, dt, method), input_indices, output_indices,
                        **legacy)
    z = invariant_zeros(_realization(sysd))
    return z[np.argsort(z.real)]


class LiftedSystem(CausalToeplitz):
    """A lifted SISO system: causal Toeplitz operator plus where it came from.

    Attributes
    ----------
    system : control.StateSpace
        The discrete SISO model (before the shift).
    dt : float
        Sample time.
    shift : int
        Relative-degree shift ``r``: the operator maps ``u(0..N-1)`` to ``y(r..N-1+r)``.
    """

    def __init__(self, column, *, realization: Realization, system: ct.StateSpace, shift: int):
        super().__init__(column, realization=realization)
        self.system = system
        self.dt = float(system.dt)
        self.shift = int(shift)

    def __repr__(self) -> str:
        return (f"LiftedSystem(N={self.N}, dt={self.dt:g}, shift={self.shift}, "
                f"h_r={self.t0:.4e}, order={self.realization.order})")

    def input_times(self) -> np.ndarray:
        """Sample instants of ``u(0..N-1)``."""
        return self.dt * np.arange(self.N)

    def output_times(self) -> np.ndarray:
        """Sample instants of ``y(r..N-1+r)``."""
        return self.dt * (self.shift + np.arange(self.N))

    def as_causal(self) -> CausalToeplitz:
        """The plain operator (drops the system metadata)."""
        return CausalToeplitz(self.column, realization=self.realization)


def lift(system, N: int, *, dt: float | None = None, method: str = "zoh",
         input_indices: int | None = None, output_indices: int | None = None,
         shift: int | None = None, markov_rtol: float = MARKOV_RTOL,
         **legacy) -> LiftedSystem:
    """Lift one channel of a system to the N x N causal Toeplitz trial operator.

    Parameters
    ----------
    system : control.StateSpace or control.TransferFunction
        Continuous (then ``dt`` is required) or discrete (its own ``dt`` is used).
    N : int
        Trial length in samples.
    dt : float, optional
        Sample time for continuous systems.
    method : str
        Discretization method, one of :data:`DISCRETIZATION_METHODS` (ZOH by default).
    input_indices, output_indices : int, optional
        Channel of a MIMO system; required when the system has several (the keywords of
        :func:`control.step_response`; ``input=``/``output=`` are accepted as older names).
    shift : int, optional
        Relative-degree shift; detected (see module docs) when omitted. A shift larger
        than the detected one would drop nonzero Markov parameters and is refused.
    markov_rtol : float
        Tolerance of the shift detection.

    Returns
    -------
    LiftedSystem
        ``G[i, j] = h_{shift+i-j}``; ``.to_dense()`` gives the N x N array.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc import lift
    >>> G = lift(ct.tf([1], [1, 1]), 3, dt=0.1)
    >>> G.shift, G.N
    (1, 3)
    >>> G.to_dense().round(5)
    array([[0.09516, 0.     , 0.     ],
           [0.08611, 0.09516, 0.     ],
           [0.07791, 0.08611, 0.09516]])
    """
    N = as_int(N, "N", minimum=1)
    markov_rtol = as_positive(markov_rtol, "markov_rtol")
    sysd = siso_channel(discretize(system, dt, method), input_indices, output_indices,
                        **legacy)
    base = _realization(sysd)
    h = base.markov(2 * base.order + 2)
    if shift is None:
        shift = _detect_shift(h, base.order, markov_rtol)
    else:
        if isinstance(shift, bool) or not isinstance(shift, numbers.Integral) or shift < 0:
            raise ParameterError(f"shift must be a non-negative integer, got {shift!r}")
        with warnings.catch_warnings():
            # The user chose the shift: a tiny leading parameter is kept, not dropped.
            warnings.simplefilter("ignore", MarkovTruncationWarning)
            detected = _detect_shift(h, base.order, markov_rtol) if np.any(h) else 0
        if shift > detected:
            raise ParameterError(
                f"shift={shift} exceeds the detected relative degree {detected}: Markov "
                f"parameters h_{detected}..h_{shift - 1} (h_{detected}={h[detected]:.3e}) "
                "would be dropped")
    real = shifted(base, int(shift))
    with np.errstate(over="ignore", invalid="ignore"):
        column = markov_parameters(real.A, real.B, real.C, real.D, N)
    if not np.all(np.isfinite(column)):
        first = int(np.flatnonzero(~np.isfinite(column))[0])
        raise NumericalError(
            f"the impulse response overflows at sample {first} of N={N}: the system grows "
            "too fast over the trial (an unstable system); stabilize it or shorten the trial")
    return LiftedSystem(column, realization=real, system=sysd, shift=int(shift))
