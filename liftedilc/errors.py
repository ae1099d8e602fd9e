"""Exceptions and warnings of liftedilc.

Every error subclasses :class:`LiftedILCError` and a builtin (``ValueError`` or
``TypeError``) so that callers can catch either. Messages name the offending
argument and its value.
"""

from __future__ import annotations


class LiftedILCError(Exception):
    """Base class of all liftedilc errors."""


class DimensionError(LiftedILCError, ValueError):
    """A signal, matrix or trial length has the wrong shape."""


class NonFiniteError(LiftedILCError, ValueError):
    """A signal or parameter contains NaN or infinity."""


class DuplicateKeyError(LiftedILCError, ValueError):
    """A JSON object holds the same key twice (parsers disagree on which value counts)."""


class SampleTimeError(LiftedILCError, ValueError):
    """A continuous system without a sample time, or inconsistent sample times."""


class NotSISOError(LiftedILCError, ValueError):
    """A multi-input or multi-output system where a single channel is required."""


class InvalidChoiceError(LiftedILCError, ValueError):
    """A method or option name that is not one of the valid choices."""


class ParameterError(LiftedILCError, ValueError):
    """A numeric parameter outside its valid range (a negative weight, an empty set)."""


class PhysicalLimitError(LiftedILCError, ValueError):
    """A simulated machine left its physical range (the rotor touches the magnet)."""


class NumericalError(LiftedILCError, ArithmeticError):
    """A computation lost the accuracy it needs (an ill-conditioned factorization)."""


class SystemTypeError(LiftedILCError, TypeError):
    """An object that is not a python-control system (or array) where one is expected."""


class SingularMarkovError(LiftedILCError, ValueError):
    """The first Markov parameter (diagonal of a lifted operator) is zero."""


class UnstableLoopError(LiftedILCError, ValueError):
    """A feedback loop that must be stable is not."""


class ObserverError(LiftedILCError, ValueError):
    """An observer gain that is not stabilizing, or an unobservable pair."""


class SolverFailedError(LiftedILCError, ValueError):
    """A convex solver returned no usable solution."""


class DesignCheckError(LiftedILCError, ValueError):
    """A synthesized design fails its own rigorous check (or no candidate passes)."""


class ScenarioError(LiftedILCError, ValueError):
    """A malformed scenario file or scenario dictionary."""


class CertificateError(LiftedILCError, ValueError):
    """A certificate file that is malformed, corrupted or does not verify."""


class OutputExistsError(LiftedILCError, FileExistsError):
    """An output file already exists and ``force`` was not given."""


class LiftedILCWarning(UserWarning):
    """Base class of every warning liftedilc emits (filter them all with this one class)."""


class InverseGrowthWarning(LiftedILCWarning):
    """An inverse lifted operator has entries that grow without bound (non-minimum phase)."""


class InaccurateSolutionWarning(LiftedILCWarning):
    """The solver reported an inaccurate solution; it is recorded in the certificate."""


class MarkovTruncationWarning(LiftedILCWarning):
    """Relative-degree detection dropped a nonzero (but tiny) leading Markov parameter."""


class CausalLimitWarning(LiftedILCWarning):
    """No causal learning filter can converge monotonically (a plant zero outside |z| = 1)."""


class NotTrialPeriodicWarning(LiftedILCWarning):
    """A disturbance periodic in the machine is not periodic in the trial (its phase drifts
    from trial to trial): the trial map's fixed point, and what learning removes, do not
    apply to it."""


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
