"""Exceptions and warnings of liftedilc.

Every error subclasses :class:`LiftedILCError` and a builtin (``ValueError`` or
``TypeError``) so that callers can catch either. Messages name the offending
argument and its value.
"""

from __future__ import annotations


class LiftedILCError(Exception):
    """Base class of all liftedilc errors.

    Examples
    --------
    Catch any liftedilc error with this one class (here a missing sample time):

    >>> import control as ct
    >>> from liftedilc import lift
    >>> from liftedilc.errors import LiftedILCError
    >>> try:
    ...     lift(ct.tf([1], [1, 1]), 10)
    ... except LiftedILCError as err:
    ...     print(type(err).__name__)
    SampleTimeError
    """


class DimensionError(LiftedILCError, ValueError):
    """A signal, matrix or trial length has the wrong shape.

    Examples
    --------
    >>> from liftedilc.operators.toeplitz import CausalToeplitz
    >>> CausalToeplitz([1.0, 0.5]) @ [1.0, 2.0, 3.0]
    Traceback (most recent call last):
    ...
    liftedilc.errors.DimensionError: x must have shape (2,) or (2, k), got (3,)
    """


class NonFiniteError(LiftedILCError, ValueError):
    """A signal or parameter contains NaN or infinity.

    Examples
    --------
    >>> from liftedilc.operators.toeplitz import CausalToeplitz
    >>> CausalToeplitz([1.0, float("nan")])
    Traceback (most recent call last):
    ...
    liftedilc.errors.NonFiniteError: column contains non-finite values (first at flat index 1: nan)
    """


class DuplicateKeyError(LiftedILCError, ValueError):
    """A JSON object holds the same key twice (parsers disagree on which value counts).

    Examples
    --------
    >>> from liftedilc.errors import DuplicateKeyError
    >>> from liftedilc.jsonio import strict_loads
    >>> try:
    ...     strict_loads('{"bound": 0.5, "bound": 2.0}')
    ... except DuplicateKeyError as exc:
    ...     print(type(exc).__name__, isinstance(exc, ValueError))
    DuplicateKeyError True
    """


class SampleTimeError(LiftedILCError, ValueError):
    """A continuous system without a sample time, or inconsistent sample times.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.lifting import discretize
    >>> discretize(ct.tf([1], [1, 1]))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    liftedilc.errors.SampleTimeError: system is continuous-time (dt=0); pass a sample time dt=...
    """


class NotSISOError(LiftedILCError, ValueError):
    """A multi-input or multi-output system where a single channel is required.

    Examples
    --------
    >>> import control as ct
    >>> import numpy as np
    >>> from liftedilc.lifting import siso_channel
    >>> siso_channel(ct.ss(np.eye(2) * 0.5, np.eye(2), np.eye(2), 0, 1.0))
    Traceback (most recent call last):
    ...
    liftedilc.errors.NotSISOError: system has 2 inputs; choose one with input_indices= (0..1)
    """


class InvalidChoiceError(LiftedILCError, ValueError):
    """A method or option name that is not one of the valid choices.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.lifting import discretize
    >>> try:
    ...     discretize(ct.tf([1], [1, 1]), dt=0.1, method="exact")
    ... except ValueError as err:              # also a ValueError
    ...     print(type(err).__name__)
    InvalidChoiceError
    """


class ParameterError(LiftedILCError, ValueError):
    """A numeric parameter outside its valid range (a negative weight, an empty set).

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc import lift
    >>> lift(ct.tf([1], [1, 1]), 0, dt=0.1)
    Traceback (most recent call last):
    ...
    liftedilc.errors.ParameterError: N must be >= 1, got 0
    """


class PhysicalLimitError(LiftedILCError, ValueError):
    """A simulated machine left its physical range (the rotor touches the magnet).

    Examples
    --------
    >>> from liftedilc.errors import PhysicalLimitError
    >>> try:
    ...     raise PhysicalLimitError("rotor displacement 0.6 mm exceeds the 0.5 mm air gap")
    ... except ValueError as err:
    ...     print(err)
    rotor displacement 0.6 mm exceeds the 0.5 mm air gap
    """


class NumericalError(LiftedILCError, ArithmeticError):
    """A computation lost the accuracy it needs (an ill-conditioned factorization).

    Examples
    --------
    An impulse response of ``10^(k-1)`` overflows a float64 within a 400-sample trial:

    >>> import control as ct
    >>> from liftedilc import lift
    >>> from liftedilc.errors import NumericalError
    >>> try:
    ...     lift(ct.ss(10.0, 1.0, 1.0, 0.0, 1.0), 400)
    ... except NumericalError as err:
    ...     print(str(err)[:44])
    the impulse response overflows at sample 309
    """


class SystemTypeError(LiftedILCError, TypeError):
    """An object that is not a python-control system (or array) where one is expected.

    Examples
    --------
    >>> from liftedilc import lift
    >>> lift([1.0, 0.5], 4)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    liftedilc.errors.SystemTypeError: system must be a control.StateSpace...got list
    """


class SingularMarkovError(LiftedILCError, ValueError):
    """The first Markov parameter (diagonal of a lifted operator) is zero.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc import lift
    >>> lift(ct.ss(0.5, 1.0, 0.0, 0.0, 1.0), 3)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    liftedilc.errors.SingularMarkovError: the system's impulse response is identically zero...
    """


class UnstableLoopError(LiftedILCError, ValueError):
    """A feedback loop that must be stable is not.

    Examples
    --------
    >>> from liftedilc.errors import UnstableLoopError
    >>> try:
    ...     raise UnstableLoopError("the closed loop has a pole at |z| = 1.2")
    ... except ValueError as err:               # also a ValueError
    ...     print(type(err).__name__, "-", err)
    UnstableLoopError - the closed loop has a pole at |z| = 1.2
    """


class ObserverError(LiftedILCError, ValueError):
    """An observer gain that is not stabilizing, or an unobservable pair.

    Examples
    --------
    >>> from liftedilc.errors import ObserverError
    >>> try:
    ...     raise ObserverError("the pair (A, C) is not observable")
    ... except ValueError as err:               # also a ValueError
    ...     print(type(err).__name__, "-", err)
    ObserverError - the pair (A, C) is not observable
    """


class SolverFailedError(LiftedILCError, ValueError):
    """A convex solver returned no usable solution.

    Examples
    --------
    >>> from liftedilc.errors import SolverFailedError
    >>> try:
    ...     raise SolverFailedError("Clarabel returned status infeasible")
    ... except ValueError as err:               # also a ValueError
    ...     print(type(err).__name__, "-", err)
    SolverFailedError - Clarabel returned status infeasible
    """


class DesignCheckError(LiftedILCError, ValueError):
    """A synthesized design fails its own rigorous check (or no candidate passes).

    Examples
    --------
    >>> from liftedilc.errors import DesignCheckError
    >>> try:
    ...     raise DesignCheckError("no candidate design passes its rigorous check")
    ... except ValueError as err:               # also a ValueError
    ...     print(type(err).__name__, "-", err)
    DesignCheckError - no candidate design passes its rigorous check
    """


class ScenarioError(LiftedILCError, ValueError):
    """A malformed scenario file or scenario dictionary.

    Examples
    --------
    >>> from liftedilc.errors import ScenarioError
    >>> try:
    ...     raise ScenarioError("scenario: unknown key 'plantt'")
    ... except ValueError as err:               # also a ValueError
    ...     print(type(err).__name__, "-", err)
    ScenarioError - scenario: unknown key 'plantt'
    """


class CertificateError(LiftedILCError, ValueError):
    """A certificate file that is malformed, corrupted or does not verify.

    Examples
    --------
    >>> from liftedilc.errors import CertificateError
    >>> try:
    ...     raise CertificateError("certificate digest does not match its content")
    ... except ValueError as err:               # also a ValueError
    ...     print(type(err).__name__, "-", err)
    CertificateError - certificate digest does not match its content
    """


class OutputExistsError(LiftedILCError, FileExistsError):
    """An output file already exists and ``force`` was not given.

    Examples
    --------
    >>> from liftedilc.errors import OutputExistsError
    >>> try:
    ...     raise OutputExistsError("out.json exists; pass force=True")
    ... except FileExistsError as err:               # also a FileExistsError
    ...     print(type(err).__name__, "-", err)
    OutputExistsError - out.json exists; pass force=True
    """


class LiftedILCWarning(UserWarning):
    """Base class of every warning liftedilc emits (filter them all with this one class).

    Examples
    --------
    Silence (or turn into errors) every liftedilc warning with one filter:

    >>> import warnings
    >>> from liftedilc.errors import LiftedILCWarning, MarkovTruncationWarning
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("error", LiftedILCWarning)
    ...     try:
    ...         warnings.warn("tiny h_0 dropped", MarkovTruncationWarning)
    ...     except LiftedILCWarning as w:
    ...         print(type(w).__name__)
    MarkovTruncationWarning
    """


class InverseGrowthWarning(LiftedILCWarning):
    """An inverse lifted operator has entries that grow without bound (non-minimum phase).

    Examples
    --------
    >>> import warnings
    >>> from liftedilc.errors import LiftedILCWarning, InverseGrowthWarning
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     warnings.warn("example", InverseGrowthWarning)
    >>> issubclass(caught[0].category, LiftedILCWarning)
    True
    """


class InaccurateSolutionWarning(LiftedILCWarning):
    """The solver reported an inaccurate solution; it is recorded in the certificate.

    Examples
    --------
    >>> import warnings
    >>> from liftedilc.errors import LiftedILCWarning, InaccurateSolutionWarning
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     warnings.warn("example", InaccurateSolutionWarning)
    >>> issubclass(caught[0].category, LiftedILCWarning)
    True
    """


class MarkovTruncationWarning(LiftedILCWarning):
    """Relative-degree detection dropped a nonzero (but tiny) leading Markov parameter.

    Examples
    --------
    A feedthrough of ``1e-12`` is below the detection tolerance: it is dropped, with a warning:

    >>> import warnings
    >>> import control as ct
    >>> from liftedilc import lift
    >>> from liftedilc.errors import MarkovTruncationWarning
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     G = lift(ct.ss(0.5, 1.0, 1.0, 1e-12, 1.0), 3)
    >>> G.shift, caught[0].category is MarkovTruncationWarning
    (1, True)
    """


class CausalLimitWarning(LiftedILCWarning):
    """No causal learning filter can converge monotonically (a plant zero outside |z| = 1).

    Examples
    --------
    >>> import warnings
    >>> from liftedilc.errors import LiftedILCWarning, CausalLimitWarning
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     warnings.warn("example", CausalLimitWarning)
    >>> issubclass(caught[0].category, LiftedILCWarning)
    True
    """


class NotTrialPeriodicWarning(LiftedILCWarning):
    """A disturbance periodic in the machine is not periodic in the trial (its phase drifts
    from trial to trial): the trial map's fixed point, and what learning removes, do not
    apply to it.

    Examples
    --------
    >>> import warnings
    >>> from liftedilc.errors import LiftedILCWarning, NotTrialPeriodicWarning
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     warnings.warn("example", NotTrialPeriodicWarning)
    >>> issubclass(caught[0].category, LiftedILCWarning)
    True
    """


__all__ = [
    "LiftedILCError",
    "NotTrialPeriodicWarning",
    "DimensionError",
    "NonFiniteError",
    "DuplicateKeyError",
    "SampleTimeError",
    "NotSISOError",
    "SystemTypeError",
    "InvalidChoiceError",
    "ParameterError",
    "PhysicalLimitError",
    "NumericalError",
    "SingularMarkovError",
    "UnstableLoopError",
    "ObserverError",
    "SolverFailedError",
    "DesignCheckError",
    "ScenarioError",
    "CertificateError",
    "OutputExistsError",
    "LiftedILCWarning",
    "InverseGrowthWarning",
    "InaccurateSolutionWarning",
    "MarkovTruncationWarning",
    "CausalLimitWarning",
]
