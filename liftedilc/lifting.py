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
each: the result is the SISO lifted channel).

MIMO: a system with ``p`` outputs and ``m`` inputs and no channel chosen is lifted to the
``N p x N m`` block lower-triangular Toeplitz operator :class:`LiftedBlockSystem`, block
``(i, j)`` the ``p x m`` Markov parameter ``h_{r+i-j}``, stacked time-major (rows
``[y(r) all outputs, y(r+1) all outputs, ...]``, columns ``[u(0) all inputs, ...]``). The
shift ``r`` is one for all channels and follows the SISO rule on the block sequence: the
first ``k`` at which some entry of ``h_k`` exceeds ``markov_rtol`` times the largest entry
of all ``h_j``, the smallest relative degree over the channels, so that no nonzero Markov
parameter is dropped. Channels of larger relative degree start with zeros, and ``h_r`` may
be singular (for a square system the lifted map is then singular: no inverse, no plant
inversion; per-output shifts would be needed). See ``docs/theory/mimo.md``.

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
    MarkovTruncationWarning,
    NotSISOError,
    NumericalError,
    ParameterError,
    SampleTimeError,
    SingularMarkovError,
    SystemTypeError,
)
from liftedilc.operators.block import CausalBlockToeplitz
from liftedilc.operators.blockstatespace import BlockRealization, block_realization, shifted_block
from liftedilc.operators.statespace import Realization, realization, shifted
from liftedilc.operators.toeplitz import CausalToeplitz

#: Relative tolerance below which a Markov parameter counts as zero (see module docs).
MARKOV_RTOL = 1e-8

DISCRETIZATION_METHODS = ("zoh", "foh", "bilinear", "tustin", "euler", "backward_diff")


def _as_statespace(system, name: str) -> ct.StateSpace:
    if isinstance(system, ct.TransferFunction) and (system.ninputs > 1 or system.noutputs > 1):
        return _mimo_tf_to_ss(system, name)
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


def _mimo_tf_to_ss(system: ct.TransferFunction, name: str) -> ct.StateSpace:
    """A MIMO transfer function in state space, by python-control when it can.

    Without slycot python-control cannot convert MIMO transfer functions; then each
    channel is realized on its own and the channels are stacked (block-diagonal ``A``): a
    non-minimal but exact realization, whose Markov parameters are the channels' own.
    """
    p, m = system.noutputs, system.ninputs
    chans = []
    for i in range(p):
        for j in range(m):
            sub = ct.tf(system.num[i][j], system.den[i][j], system.dt)
            chans.append((i, j, _as_statespace(sub, f"{name}[{i}, {j}]")))
    try:
        return ct.ss(system)
    except ct.ControlMIMONotImplemented:
        pass
    n = sum(s.nstates for _, _, s in chans)
    A, B, C, D = np.zeros((n, n)), np.zeros((n, m)), np.zeros((p, n)), np.zeros((p, m))
    pos = 0
    for i, j, s in chans:
        k = s.nstates
        A[pos:pos + k, pos:pos + k] = s.A
        B[pos:pos + k, j] = np.ravel(s.B)
        C[i, pos:pos + k] = np.ravel(s.C)
        D[i, j] = float(np.ravel(s.D)[0])
        pos += k
    return ct.ss(A, B, C, D, system.dt)


def discretize(system, *, dt: float | None = None, method: str = "zoh") -> ct.StateSpace:
    """Return a discrete-time ``control.StateSpace`` for ``system``.

    Continuous systems are sampled with :func:`control.sample_system` (``method``, ZOH by
    default) and need ``dt``. Discrete systems keep their own ``dt``; a given ``dt`` must
    match it (or sets it when the system's sample time is unspecified, ``dt=True``).

    Parameters
    ----------
    system : control.StateSpace or control.TransferFunction
        Continuous or discrete SISO/MIMO model. A transfer function is converted to state
        space before sampling (that keeps the Markov parameters accurate).
    dt : float, optional
        Sample time in seconds: required for a continuous system (or a discrete one with
        ``dt=True``), otherwise checked against the system's own (relative 1e-12).
    method : str
        Discretization method of :func:`control.sample_system`, one of
        :data:`DISCRETIZATION_METHODS`; ZOH by default.

    Returns
    -------
    control.StateSpace
        The discrete-time model with sample time ``dt`` (the system itself when it is
        already discrete with that sample time).

    Raises
    ------
    SampleTimeError
        ``dt`` is missing for a continuous system (or one with ``dt=True``), or disagrees
        with a discrete system's own sample time.
    SystemTypeError
        ``system`` is not a python-control ``StateSpace``/``TransferFunction``, or is an
        improper transfer function.
    ParameterError, InvalidChoiceError
        ``dt`` is zero or negative, or ``method`` is not one of the listed methods.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.lifting import discretize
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


def _channels(input_indices, output_indices) -> tuple[int | None, int | None]:
    """``(input index, output index)``, each ``None`` or one channel."""
    return (_one_index(input_indices, "input_indices"),
            _one_index(output_indices, "output_indices"))


def _one_index(value, name: str) -> int | None:
    if value is None:
        return None
    if isinstance(value, (list, tuple, np.ndarray)):
        if len(value) != 1:
            raise DimensionError(f"{name} must name one channel (a lifted operator is SISO), "
                                 f"got {list(value)!r}")
        value = value[0]
    return as_int(value, name, minimum=0)


def siso_channel(system: ct.StateSpace, input_indices: int | None = None,
                 output_indices: int | None = None) -> ct.StateSpace:
    """The SISO subsystem from input ``input_indices`` to output ``output_indices``.

    The indices are required for MIMO systems. The states are kept as they are (no
    minimal realization), so the subsystem's Markov parameters are exactly those of the
    chosen channel.

    Parameters
    ----------
    system : control.StateSpace
        The (discrete or continuous) state-space model.
    input_indices, output_indices : int or sequence of one int, optional
        The input and output channel (0-based); may be omitted when the system has one.

    Returns
    -------
    control.StateSpace
        ``(A, B[:, [j]], C[[i], :], D[i, j])`` with the system's sample time.

    Raises
    ------
    NotSISOError
        The system has several inputs (outputs) and ``input_indices`` (``output_indices``)
        is not given.
    DimensionError
        An index is out of range, or a sequence names more than one channel.

    Examples
    --------
    >>> import control as ct
    >>> import numpy as np
    >>> from liftedilc.lifting import siso_channel
    >>> sys = ct.ss([[0.5, 0.0], [0.0, 0.2]], np.eye(2), [[1.0, 1.0], [0.0, 1.0]],
    ...             np.zeros((2, 2)), 1.0)
    >>> sub = siso_channel(sys, input_indices=1, output_indices=0)
    >>> sub.B.ravel(), sub.C.ravel()
    (array([0., 1.]), array([1., 1.]))
    """
    i_in, i_out = _channels(input_indices, output_indices)
    if i_in is None:
        if system.ninputs != 1:
            raise NotSISOError(
                f"system has {system.ninputs} inputs; choose one with input_indices= "
                f"(0..{system.ninputs - 1})")
        i_in = 0
    if i_out is None:
        if system.noutputs != 1:
            raise NotSISOError(
                f"system has {system.noutputs} outputs; choose one with output_indices= "
                f"(0..{system.noutputs - 1})")
        i_out = 0
    if i_in >= system.ninputs:
        raise DimensionError(f"input={i_in} out of range: system has {system.ninputs} inputs")
    if i_out >= system.noutputs:
        raise DimensionError(f"output={i_out} out of range: system has {system.noutputs} outputs")
    return ct.ss(system.A, system.B[:, [i_in]], system.C[[i_out], :], system.D[i_out, i_in],
                 system.dt)


def _realization(sysd: ct.StateSpace) -> Realization:
    for name, mat in (("A", sysd.A), ("B", sysd.B), ("C", sysd.C), ("D", sysd.D)):
        if not np.all(np.isfinite(mat)):
            raise SystemTypeError(f"system matrix {name} contains non-finite values")
    return realization(sysd.A, sysd.B, sysd.C, sysd.D)


def sampled_markov_parameters(system, n: int, *, dt: float | None = None,
                              method: str = "zoh", input_indices: int | None = None,
                              output_indices: int | None = None) -> np.ndarray:
    """First ``n`` Markov parameters ``[h_0, h_1, ...]`` (``h_0 = D``) of the sampled system.

    The impulse response of one channel of ``system`` sampled at ``dt`` (continuous) or
    of the discrete system itself, computed from the balanced state-space model (see
    :mod:`liftedilc.operators.statespace`, whose ``markov_parameters(A, B, C, D, n)`` takes
    the matrices). Not :func:`control.markov`, which *estimates* Markov parameters from
    input/output data.

    Parameters
    ----------
    system : control.StateSpace or control.TransferFunction
        Continuous (then ``dt`` is required) or discrete model.
    n : int
        Number of Markov parameters, ``n >= 1``.
    dt : float, optional
        Sample time in seconds, keyword-only; required for a continuous system.
    method : str
        Discretization method (see :func:`discretize`).
    input_indices, output_indices : int, optional
        The channel of a MIMO system (required when it has several).

    Returns
    -------
    numpy.ndarray, shape (n,)
        ``[h_0, ..., h_{n-1}]`` with ``h_0 = D`` and ``h_k = C A^(k-1) B`` (no shift
        applied).

    Raises
    ------
    SampleTimeError
        A continuous system without ``dt`` (see :func:`discretize`).
    NotSISOError, DimensionError
        A MIMO system without a valid channel (see :func:`siso_channel`).
    SystemTypeError
        The system is not a python-control model, or has non-finite matrices.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.lifting import sampled_markov_parameters
    >>> sampled_markov_parameters(ct.ss(0.5, 1, 1, 0, 1.0), 4)
    array([0.   , 1.   , 0.5  , 0.25])
    """
    n = as_int(n, "n", minimum=1)
    sysd = siso_channel(discretize(system, dt=dt, method=method), input_indices, output_indices)
    return _realization(sysd).markov(n)



def relative_degree(system, *, dt: float | None = None, method: str = "zoh",
                    input_indices: int | None = None, output_indices: int | None = None,
                    markov_rtol: float = MARKOV_RTOL) -> int:
    """Discrete relative degree ``r``: index of the first nonzero Markov parameter.

    The shift :func:`lift` uses when none is given: ``h_k`` counts as zero when
    ``|h_k| <= markov_rtol * max_j |h_j|`` over ``h_0 .. h_{2n+1}`` (module docs).

    Parameters
    ----------
    system : control.StateSpace or control.TransferFunction
        Continuous (then ``dt`` is required) or discrete model.
    dt : float, optional
        Sample time in seconds, keyword-only; required for a continuous system.
    method : str
        Discretization method (see :func:`discretize`).
    input_indices, output_indices : int, optional
        The channel of a MIMO system (required when it has several).
    markov_rtol : float
        Relative tolerance below which a Markov parameter counts as zero
        (default :data:`MARKOV_RTOL`).

    Returns
    -------
    int
        ``r >= 0``, the index of the first Markov parameter above the tolerance.

    Raises
    ------
    SingularMarkovError
        The impulse response is zero (or below the tolerance) for every sample.
    SampleTimeError, NotSISOError, DimensionError, SystemTypeError
        As for :func:`sampled_markov_parameters`.

    Warns
    -----
    MarkovTruncationWarning
        A nonzero Markov parameter before ``h_r`` is below the tolerance and is dropped.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.lifting import relative_degree
    >>> relative_degree(ct.tf([1], [1, 2, 1]), dt=0.01)  # ZOH: r = 1 for any strictly proper plant
    1
    """
    sysd = siso_channel(discretize(system, dt=dt, method=method), input_indices, output_indices)
    real = _realization(sysd)
    h = real.markov(2 * real.order + 2)
    return _detect_block_shift(h[:, None, None], real.order,
                               as_positive(markov_rtol, "markov_rtol"), warn=True,
                               stacklevel=3)[0]


def continuous_relative_degree(system, *, input_indices: int | None = None,
                               output_indices: int | None = None, rtol: float = 1e-10
                               ) -> int:
    """Relative degree of a continuous system: the first ``k`` with ``C A^(k-1) B != 0``.

    ``0`` when ``D != 0``. A term counts as zero when ``|C A^(k-1) B| <= rtol
    ||C A^(k-1)|| ||B||`` after diagonal balancing of ``A`` (a scale-free angle test).

    Parameters
    ----------
    system : control.StateSpace or control.TransferFunction
        A continuous-time model.
    input_indices, output_indices : int, optional
        The channel of a MIMO system (required when it has several).
    rtol : float
        Cosine below which ``C A^(k-1) B`` counts as structurally zero.

    Returns
    -------
    int
        The continuous relative degree (pole excess of the channel's transfer function).

    Raises
    ------
    SampleTimeError
        The system is discrete-time.
    SingularMarkovError
        ``C A^k B = 0`` for every ``k < n``: the transfer function is zero.
    NotSISOError, DimensionError
        A MIMO system without a valid channel.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.lifting import continuous_relative_degree
    >>> continuous_relative_degree(ct.tf([1], [1, 2, 1]))       # 1 / (s + 1)^2
    2
    >>> continuous_relative_degree(ct.tf([1, 0], [1, 2, 1]))    # s / (s + 1)^2
    1
    """
    sys = _as_statespace(system, "system")
    if not ct.isctime(sys, strict=True):
        raise SampleTimeError(f"system must be continuous-time, got dt={sys.dt}")
    sys = siso_channel(sys, input_indices, output_indices)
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


def sampling_zeros(system, *, dt: float | None = None, method: str = "zoh",
                   input_indices: int | None = None, output_indices: int | None = None
                   ) -> np.ndarray:
    """Finite zeros of the sampled SISO system, sorted by real part (most negative first).

    For a ZOH-sampled plant of relative degree 3 they include the sampling zeros near
    ``-3.73`` and ``-0.27`` (the roots of ``z^2 + 4 z + 1``) as ``dt -> 0``.

    Parameters
    ----------
    system : control.StateSpace or control.TransferFunction
        Continuous (then ``dt`` is required) or discrete model.
    dt : float, optional
        Sample time in seconds; required for a continuous system. Pass it by keyword.
    method : str
        Discretization method (see :func:`discretize`).
    input_indices, output_indices : int, optional
        The channel of a MIMO system (required when it has several).

    Returns
    -------
    numpy.ndarray of complex
        The invariant zeros of the sampled channel, sorted by real part.

    Raises
    ------
    SampleTimeError, NotSISOError, DimensionError, SystemTypeError
        As for :func:`sampled_markov_parameters`.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.lifting import sampling_zeros
    >>> sampling_zeros(ct.tf([1], [1, 3, 3, 1]), dt=0.01).real.round(2)  # 1 / (s + 1)^3
    array([-3.7 , -0.27])
    """
    from liftedilc.operators.statespace import invariant_zeros

    sysd = siso_channel(discretize(system, dt=dt, method=method), input_indices, output_indices)
    z = invariant_zeros(_realization(sysd))
    return z[np.argsort(z.real)]


class _LiftedTimes:
    """The sample instants of a lifted system (any channel count): ``dt``, ``shift``, ``N``."""

    def input_times(self) -> np.ndarray:
        """Sample instants of ``u(0..N-1)`` (every input channel)."""
        return self.dt * np.arange(self.N)

    def output_times(self) -> np.ndarray:
        """Sample instants of ``y(r..N-1+r)`` (every output channel)."""
        return self.dt * (self.shift + np.arange(self.N))


class LiftedSystem(_LiftedTimes, CausalToeplitz):
    """A lifted SISO system: causal Toeplitz operator plus where it came from.

    Built by :func:`lift`; the constructor is for code that already has the column.

    Parameters
    ----------
    column : array_like, shape (N,)
        First column ``[h_r, h_{r+1}, ..., h_{r+N-1}]``.
    realization : Realization
        State-space realization of the shifted impulse response (``h_r`` its ``D``).
    system : control.StateSpace
        The discrete SISO model (before the shift).
    shift : int
        Relative-degree shift ``r``.

    Attributes
    ----------
    system : control.StateSpace
        The discrete SISO model (before the shift).
    dt : float
        Sample time.
    shift : int
        Relative-degree shift ``r``: the operator maps ``u(0..N-1)`` to ``y(r..N-1+r)``.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.lifting import lift
    >>> G = lift(ct.ss(0.5, 1, 1, 0, 1.0), 3)          # h_k = 0.5^(k-1), k >= 1
    >>> G
    LiftedSystem(N=3, dt=1, shift=1, h_r=1.0000e+00, order=1)
    >>> G.column, G.output_times()
    (array([1.  , 0.5 , 0.25]), array([1., 2., 3.]))
    """

    def __init__(self, column, *, realization: Realization, system: ct.StateSpace, shift: int):
        super().__init__(column, realization=realization)
        self.system = system
        self.dt = float(system.dt)
        self.shift = int(shift)

    def __repr__(self) -> str:
        return (f"LiftedSystem(N={self.N}, dt={self.dt:g}, shift={self.shift}, "
                f"h_r={self.t0:.4e}, order={self.realization.order})")

    def as_causal(self) -> CausalToeplitz:
        """The plain operator (drops the system metadata)."""
        return CausalToeplitz(self.column, realization=self.realization)


def lift(system, N: int, *, dt: float | None = None, method: str = "zoh",
         input_indices: int | None = None, output_indices: int | None = None,
         shift: int | None = None, markov_rtol: float = MARKOV_RTOL
         ) -> LiftedSystem | LiftedBlockSystem:
    """Lift a system (or one channel of it) to its causal (block) Toeplitz trial operator.

    A SISO system, or one channel chosen with ``input_indices=``/``output_indices=``, gives
    the N x N :class:`LiftedSystem`. A system with several inputs or outputs and no channel
    chosen gives the ``N p x N m`` :class:`LiftedBlockSystem` (time-major blocks, one
    common relative-degree shift for all channels: see the module docs).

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
        Channel of a MIMO system; omit both to lift all channels (the keywords of
        :func:`control.step_response`).
    shift : int, optional
        Relative-degree shift; detected (see module docs) when omitted. A shift larger
        than the detected one would drop nonzero Markov parameters and is refused.
    markov_rtol : float
        Tolerance of the shift detection.

    Returns
    -------
    LiftedSystem or LiftedBlockSystem
        ``G[i, j] = h_{shift+i-j}`` (a ``p x m`` block for MIMO); ``.to_dense()`` gives
        the N x N (``N p x N m``) array.

    Raises
    ------
    SampleTimeError
        A continuous system without ``dt``, or a ``dt`` that disagrees with a discrete
        system's own.
    ParameterError
        ``N`` or ``markov_rtol`` is not valid, or ``shift`` is negative or larger than the
        detected relative degree.
    SingularMarkovError
        The impulse response is zero (below ``markov_rtol``) in every channel.
    NumericalError
        The impulse response overflows within the trial (a fast-growing unstable system).
    NotSISOError, DimensionError
        Only one of the channel indices is given for a MIMO system, or one is out of range.
    SystemTypeError
        The system is not a python-control model, is improper, or has non-finite matrices.

    Warns
    -----
    MarkovTruncationWarning
        The shift detection drops a small nonzero Markov parameter.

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
    sysd = discretize(system, dt=dt, method=method)
    if (sysd.ninputs > 1 or sysd.noutputs > 1) and input_indices is None \
            and output_indices is None:
        return lift_block(sysd, N, shift=shift, markov_rtol=markov_rtol, _stacklevel=5)
    sysd = siso_channel(sysd, input_indices, output_indices)
    # The 1 x 1 case of the block lift (one implementation for every channel count).
    H, chans, shift, _ = _lift_channels(sysd, N, shift, markov_rtol)
    return LiftedSystem(H[:, 0, 0], realization=chans[0][0], system=sysd, shift=shift)


class LiftedBlockSystem(_LiftedTimes, CausalBlockToeplitz):
    """A lifted MIMO system: block causal Toeplitz operator plus where it came from.

    Block ``(i, j)`` is the ``p x m`` Markov parameter ``h_{shift+i-j}``; rows are
    ``[y(shift) all outputs, y(shift+1) all outputs, ...]``, columns
    ``[u(0) all inputs, u(1) all inputs, ...]``. ``G[i, j]`` is the :class:`LiftedSystem`
    of channel (output ``i``, input ``j``) with the same common shift, equal to
    ``lift(system, N, input_indices=j, output_indices=i, shift=G.shift)``.

    Built by :func:`lift`/:func:`lift_block`; the constructor is for code that already
    has the Markov parameters.

    Parameters
    ----------
    markov : array_like, shape (N, p, m)
        Block Markov parameters ``[h_shift, ..., h_{shift+N-1}]``.
    realization : BlockRealization
        State-space realization of the shifted block impulse response.
    channels : list of list of Realization
        ``channels[i][j]`` the shifted realization of channel (output ``i``, input ``j``).
    system : control.StateSpace
        The discrete MIMO model (before the shift).
    shift : int
        The common relative-degree shift.
    channel_shifts : array_like of int, shape (p, m)
        Each channel's own relative degree (``-1`` for a zero channel).

    Attributes
    ----------
    system : control.StateSpace
        The discrete MIMO model (before the shift).
    dt : float
        Sample time.
    shift : int
        The common relative-degree shift (the smallest over all channels).
    channel_shifts : numpy.ndarray of int, shape (p, m)
        Each channel's relative degree under the same rule as the common shift (the first
        ``k`` where the channel's ``|h_k|`` exceeds ``markov_rtol`` times the largest
        Markov parameter of the whole system); ``-1`` for a channel that is zero at that
        tolerance.

    Examples
    --------
    >>> import control as ct
    >>> import numpy as np
    >>> from liftedilc.lifting import lift
    >>> sys = ct.ss([[0.5, 0.0], [0.0, 0.2]], np.eye(2), [[1.0, 0.0], [0.0, 1.0]],
    ...             [[0.0, 0.0], [0.0, 0.0]], 1.0)
    >>> G = lift(sys, 3)
    >>> G.blocks, G.shift
    ((2, 2), 1)
    >>> G.channel_shifts                             # the off-diagonal channels are zero
    array([[ 1, -1],
           [-1,  1]])
    >>> G[0, 0].column                               # channel (0, 0): 0.5^(k-1)
    array([1.  , 0.5 , 0.25])
    """

    def __init__(self, markov, *, realization: BlockRealization, channels,
                 system: ct.StateSpace, shift: int, channel_shifts: np.ndarray):
        super().__init__(markov, realization=realization, _channels=channels)
        self.system = system
        self.dt = float(system.dt)
        self.shift = int(shift)
        self.channel_shifts = np.array(channel_shifts, dtype=int)
        self.channel_shifts.setflags(write=False)

    def __repr__(self) -> str:
        p, m = self.blocks
        return (f"LiftedBlockSystem(N={self.N}, blocks=({p}, {m}), dt={self.dt:g}, "
                f"shift={self.shift}, order={self.realization.order})")

    def _channel(self, i: int, j: int) -> LiftedSystem:
        return LiftedSystem(self.markov[:, i, j], realization=self._channels[i][j],
                            system=siso_channel(self.system, j, i), shift=self.shift)

    def as_block(self) -> CausalBlockToeplitz:
        """The plain block operator (drops the system metadata)."""
        return CausalBlockToeplitz(self.markov, realization=self.realization, _trusted=True,
                                   _channels=self._channels)


def _detect_block_shift(h: np.ndarray, order: int, markov_rtol: float,
                        warn: bool, stacklevel: int = 4) -> tuple[int, np.ndarray]:
    """Common shift and per-channel shifts of block Markov parameters ``h`` (k, p, m)."""
    scale = float(np.max(np.abs(h)))
    if scale == 0.0:
        raise SingularMarkovError("the system's impulse response is identically zero "
                                  "(every channel)")
    big = np.abs(h[: order + 1]) > markov_rtol * scale
    channel_shifts = np.where(big.any(axis=0), big.argmax(axis=0), -1)
    nz = np.flatnonzero(big.any(axis=(1, 2)))
    if nz.size == 0:
        raise SingularMarkovError(
            f"all Markov parameters h_0..h_{order} are below markov_rtol={markov_rtol:g} times "
            f"their maximum {scale:.3e}; the system is numerically zero")
    shift = int(nz[0])
    dropped = np.abs(h[:shift])
    if warn and np.any(dropped):
        k, i, j = np.unravel_index(int(np.argmax(dropped)), dropped.shape)
        where = "" if h.shape[1:] == (1, 1) else f"[{i}, {j}]"
        warnings.warn(
            f"relative-degree detection drops h_{k}{where} = {h[k, i, j]:.3e} (below "
            f"markov_rtol={markov_rtol:g} times the largest, {scale:.3e}) and uses shift="
            f"{shift}; pass shift={int(np.flatnonzero(dropped.any(axis=(1, 2)))[0])} to keep "
            "it, or a smaller markov_rtol", MarkovTruncationWarning, stacklevel=stacklevel)
    return shift, channel_shifts


def _lift_channels(sysd: ct.StateSpace, N: int, shift, markov_rtol: float,
                   stacklevel: int = 4):
    """``(H, channel realizations, shift, channel shifts)`` of a discrete p x m system.

    The one lifting routine (SISO is its ``1 x 1`` case): each channel's realization from
    its own subsystem, the common shift (detected, or checked when given), each channel's
    column from its shifted realization.
    """
    p, m = sysd.noutputs, sysd.ninputs
    base = [[_realization(siso_channel(sysd, j, i)) for j in range(m)] for i in range(p)]
    order = int(sysd.nstates)
    h = np.stack([np.stack([c.markov(2 * order + 2) for c in row], axis=-1) for row in base],
                 axis=1)
    if shift is None:
        shift, channel_shifts = _detect_block_shift(h, order, markov_rtol, warn=True,
                                                    stacklevel=stacklevel)
    else:
        if isinstance(shift, bool) or not isinstance(shift, numbers.Integral) or shift < 0:
            raise ParameterError(f"shift must be a non-negative integer, got {shift!r}")
        detected, channel_shifts = _detect_block_shift(h, order, markov_rtol, warn=False) \
            if np.any(h) else (0, np.zeros((p, m), dtype=int))
        if shift > detected:
            common = "" if (p, m) == (1, 1) else "common "
            raise ParameterError(
                f"shift={shift} exceeds the detected {common}relative degree {detected}"
                f"{'' if (p, m) == (1, 1) else ' (the smallest over the channels)'}: Markov "
                f"parameters h_{detected}..h_{shift - 1} would be dropped")
    shift = int(shift)
    chans = [[shifted(c, shift) for c in row] for row in base]
    with np.errstate(over="ignore", invalid="ignore"):
        # Realization.markov: the same numbers, kept by the realization (the record of a map
        # that holds the column checks them again).
        H = np.stack([np.stack([c.markov(N) for c in row], axis=-1) for row in chans],
                     axis=1)
    if not np.all(np.isfinite(H)):
        first = int(np.flatnonzero(~np.all(np.isfinite(H), axis=(1, 2)))[0])
        raise NumericalError(
            f"the impulse response overflows at sample {first} of N={N}: the system grows "
            "too fast over the trial (an unstable system); stabilize it or shorten the trial")
    return H, chans, shift, channel_shifts


def lift_block(system, N: int, *, dt: float | None = None, method: str = "zoh",
               shift: int | None = None, markov_rtol: float = MARKOV_RTOL,
               _stacklevel: int = 4) -> LiftedBlockSystem:
    """Lift a p x m system to its ``N p x N m`` block causal Toeplitz trial operator.

    What :func:`lift` does for a system with several inputs or outputs when no channel is
    chosen (and also accepts a SISO system, as a ``1 x 1`` block operator). The shift is
    one for all channels: the first ``k`` at which some channel's Markov parameter
    exceeds ``markov_rtol`` times the largest Markov parameter of the whole system, i.e.
    the smallest relative degree over the channels, so that no nonzero Markov parameter
    is dropped. Channels of larger relative degree then have zero leading entries, and the
    leading block ``h_shift`` may be singular (then the lifted map is singular and has no
    inverse; ``docs/theory/mimo.md``).

    Each channel's column is computed exactly as the SISO :func:`lift` computes it with
    the same shift, so ``G[i, j]`` equals ``lift(system, N, input_indices=j,
    output_indices=i, shift=G.shift)``.

    Parameters
    ----------
    system : control.StateSpace or control.TransferFunction
        Continuous (then ``dt`` is required) or discrete model with ``p`` outputs and
        ``m`` inputs.
    N : int
        Trial length in samples.
    dt : float, optional
        Sample time in seconds, keyword-only; required for a continuous system.
    method : str
        Discretization method (see :func:`discretize`).
    shift : int, optional
        The common shift; detected when omitted, refused when larger than the detected one.
    markov_rtol : float
        Tolerance of the shift detection (default :data:`MARKOV_RTOL`).

    Returns
    -------
    LiftedBlockSystem
        The ``N p x N m`` block operator, block ``(i, j)`` equal to ``h_{shift+i-j}``.

    Raises
    ------
    SampleTimeError, ParameterError, SingularMarkovError, NumericalError, SystemTypeError
        As for :func:`lift`.

    Warns
    -----
    MarkovTruncationWarning
        The shift detection drops a small nonzero Markov parameter.

    Examples
    --------
    >>> import control as ct
    >>> import numpy as np
    >>> from liftedilc.lifting import lift
    >>> sys = ct.ss([[0.5, 0.0], [0.0, 0.2]], np.eye(2), [[1.0, 1.0], [0.0, 1.0]],
    ...             np.zeros((2, 2)), 1.0)
    >>> G = lift(sys, 3)
    >>> G.shape, G.blocks, G.shift
    ((6, 6), (2, 2), 1)
    >>> G.markov[1]                                  # h_2 = C A B
    array([[0.5, 0.2],
           [0. , 0.2]])
    """
    N = as_int(N, "N", minimum=1)
    markov_rtol = as_positive(markov_rtol, "markov_rtol")
    sysd = discretize(system, dt=dt, method=method)
    H, chans, shift, channel_shifts = _lift_channels(sysd, N, shift, markov_rtol,
                                                     stacklevel=_stacklevel)
    real = shifted_block(block_realization(sysd.A, sysd.B, sysd.C, sysd.D), shift)
    return LiftedBlockSystem(H, realization=real, channels=chans, system=sysd, shift=shift,
                             channel_shifts=channel_shifts)


def lift_siso(system, N: int, *, dt: float | None = None, method: str = "zoh",
              input_indices: int | None = None, output_indices: int | None = None,
              **kwargs) -> LiftedSystem:
    """:func:`lift` for consumers that need one channel: never a block operator.

    A system with several inputs or outputs and no channel chosen raises
    :class:`~liftedilc.errors.NotSISOError` (what :func:`lift` did before MIMO lifting);
    everything else is :func:`lift` with the same arguments and numbers.

    Parameters
    ----------
    system : control.StateSpace or control.TransferFunction
        Continuous (then ``dt`` is required) or discrete model.
    N : int
        Trial length in samples.
    dt : float, optional
        Sample time in seconds, keyword-only; required for a continuous system.
    method : str
        Discretization method (see :func:`discretize`).
    input_indices, output_indices : int, optional
        The channel; required for a system with several inputs or outputs.
    **kwargs
        Passed to :func:`lift` (``shift=``, ``markov_rtol=``).

    Returns
    -------
    LiftedSystem
        The N x N lifted channel.

    Raises
    ------
    NotSISOError
        The system has several inputs or outputs and no channel is chosen.
    SampleTimeError, ParameterError, SingularMarkovError, NumericalError, SystemTypeError
        As for :func:`lift`.

    Examples
    --------
    >>> import control as ct
    >>> import numpy as np
    >>> from liftedilc.lifting import lift_siso
    >>> lift_siso(ct.ss(np.eye(2) * 0.5, np.eye(2), np.eye(2), 0, 1.0), 4)
    Traceback (most recent call last):
    ...
    liftedilc.errors.NotSISOError: system has 2 inputs; choose one with input_indices= (0..1)
    """
    if input_indices is None and output_indices is None \
            and not ({"input", "output"} & set(kwargs)):
        sysd = discretize(system, dt=dt, method=method)
        if sysd.ninputs > 1 or sysd.noutputs > 1:
            siso_channel(sysd)  # raises NotSISOError naming the missing channel
    return lift(system, N, dt=dt, method=method, input_indices=input_indices,
                output_indices=output_indices, **kwargs)
