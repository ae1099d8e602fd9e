"""The one interface of learning laws: :class:`LearningLaw` and its :class:`LawMaps`.

A learning law maps the data of trial ``k`` (applied feedforward ``u_k`` and measured
lifted error ``e_k``) to the feedforward of trial ``k + 1``. For a lifted plant ``G``
(feedforward window to error window) and a trial-invariant reference, every law here is
affine in ``(u_k, e_k)``, so it has two trial maps:

* error space: ``e_{k+1} - e_inf = T_e (e_k - e_inf)`` (plus forcing from trial-varying
  disturbances);
* input space: ``u_{k+1} - u_inf = T_u (u_k - u_inf)``.

For an *incremental* law (``u_{k+1} - u_k`` depends on ``e_k`` only, as in
``u_{k+1} = u_k + L e_k``) the offset drops out of the error recursion:
``e_{k+1} = T_e e_k`` exactly (``docs/theory/convergence.md``).

Both maps are :class:`~liftedilc.operators.base.LiftedOperator` objects (or arrays/operators
that :func:`~liftedilc.operators.base.as_operator` accepts) so that certificates and plots
can consume them without knowing which law made them.

A law implements:

``N``                  the length of the lifted error window (samples);
``name``               a short label for tables and reports;
``trial_maps(G)``      a :class:`LawMaps` for the lifted plant ``G``;
``update(u, e)``       ``u_{k+1}`` from ``u_k`` and ``e_k`` (never the increment);
``record()``           a JSON-ready dict that describes the law (its family and numbers).

and may have (refinements, read with ``getattr(law, name, default)``):

``realtime``           a discrete SISO python-control filter acting in real time on the
                       sampled error of the *current* trial, ``e(n) = r(n) - y(n)``, or
                       ``None`` (the default: a purely offline law). The real-time loop
                       (:mod:`liftedilc.loops`) runs it; :mod:`liftedilc.trialmap` lifts it
                       (it sees the lifted error delayed by one sample, ``P Z``).
``input_length``       the number of feedforward samples (default ``N``); larger when the
                       input window starts before the error window (a pre-actuated FIR law).

Laws with a real-time part (the current-iteration law's ``P e_k``) return from
``update`` the *offline* feedforward only; the real-time part runs inside the loop and is
part of the trial map (see :mod:`liftedilc.trialmap`).

Adding a law is one new module in :mod:`liftedilc.laws` (a class with the members above)
plus its test; :class:`~liftedilc.trialmap.ILCScheme` and the simulators use nothing else.
"""

from __future__ import annotations

import inspect
from typing import Any, Protocol, runtime_checkable

import numpy as np


class LawMaps:
    """Trial maps of a learning law on a lifted plant.

    Parameters
    ----------
    error : operator
        ``T_e`` with ``e_{k+1} - e_inf = T_e (e_k - e_inf)`` (no disturbance).
    input : operator, callable or None
        ``T_u`` with ``u_{k+1} - u_inf = T_u (u_k - u_inf)`` (``None`` when not defined).
        A zero-argument callable is evaluated on first access of :attr:`input` and kept:
        the error map is what trial maps and certificates need, and the input map of a
        current-iteration law costs another inverse.
    exact : bool
        True when ``error`` is the exact finite-window map (not an approximation).
    incremental : bool
        True when ``u_{k+1} - u_k`` is a function of ``e_k`` alone; then
        ``e_{k+1} = T_e e_k`` holds without an offset (what
        :class:`~liftedilc.trialmap.TrialMap` iterates). False for laws that also weigh
        ``u_k`` (norm-optimal ILC with ``wu > 0``).

    Examples
    --------
    The input map may be given lazily; it is evaluated once, on first access:

    >>> import numpy as np
    >>> from liftedilc.laws.base import LawMaps
    >>> maps = LawMaps(np.eye(2) * 0.5, input=lambda: np.eye(2) * 0.25)
    >>> maps.input
    array([[0.25, 0.  ],
           [0.  , 0.25]])
    >>> maps
    LawMaps(error=array([[0.5, 0. ],
           [0. , 0.5]]), exact=True, incremental=True)
    """

    __slots__ = ("error", "_input", "exact", "incremental")

    def __init__(self, error: Any, input: Any = None, exact: bool = True,  # noqa: A002
                 incremental: bool = True):
        self.error = error
        self._input = input
        self.exact = bool(exact)
        self.incremental = bool(incremental)

    @property
    def input(self) -> Any:
        """``T_u`` (evaluated now if it was given as a callable)."""
        if callable(self._input) and not hasattr(self._input, "matvec") \
                and not isinstance(self._input, np.ndarray):
            self._input = self._input()
        return self._input

    def __repr__(self) -> str:
        return (f"LawMaps(error={self.error!r}, exact={self.exact}, "
                f"incremental={self.incremental})")


@runtime_checkable
class LearningLaw(Protocol):
    """Protocol of a learning law (see the module docs).

    Members: ``N`` (error window, samples), ``name``, ``trial_maps(G) -> LawMaps``,
    ``update(u, e) -> u_next`` and ``record() -> dict``.

    Examples
    --------
    A minimal law, ``u_{k+1} = u_k + 0.5 e_k``:

    >>> import numpy as np
    >>> from liftedilc.laws.base import LawMaps, LearningLaw, is_learning_law
    >>> class Half:
    ...     N, name = 4, "half"
    ...     def trial_maps(self, G):
    ...         return LawMaps(np.eye(4) - 0.5 * G.to_dense())
    ...     def update(self, u, e):
    ...         return np.asarray(u) + 0.5 * np.asarray(e)
    ...     def record(self):
    ...         return {"family": "half"}
    >>> isinstance(Half(), LearningLaw), is_learning_law(Half())
    (True, True)
    """

    @property
    def N(self) -> int: ...

    @property
    def name(self) -> str: ...

    def trial_maps(self, G) -> LawMaps: ...

    def update(self, u, e) -> np.ndarray: ...

    def record(self) -> dict: ...


def is_learning_law(law) -> bool:
    """True when ``law``'s class has the members of :class:`LearningLaw`.

    Looks the members up statically: ``isinstance(law, LearningLaw)`` evaluates the ``N``
    property, which an unbound law (norm-optimal ILC without a plant) cannot answer.

    Parameters
    ----------
    law : object
        Any object.

    Returns
    -------
    bool
        Whether it has ``N``, ``name``, ``trial_maps``, ``update`` and ``record``.

    Examples
    --------
    >>> from liftedilc import p_type
    >>> from liftedilc.laws import ArimotoLaw
    >>> from liftedilc.laws.base import is_learning_law
    >>> is_learning_law(ArimotoLaw(p_type(0.5, 10))), is_learning_law(object())
    (True, False)
    """
    cls = type(law)
    missing = object()
    return all(callable(getattr(cls, m, None)) for m in ("trial_maps", "update", "record")) \
        and all(inspect.getattr_static(law, a, missing) is not missing for a in ("N", "name"))


def realtime_filter(law):
    """The law's real-time filter (``law.realtime``), ``None`` when it has none.

    Parameters
    ----------
    law : LearningLaw
        Any learning law.

    Returns
    -------
    control.StateSpace or None
        The discrete filter run on the sampled error of the current trial.

    Examples
    --------
    >>> from liftedilc import current_iteration_law, p_type
    >>> from liftedilc.laws import ArimotoLaw
    >>> from liftedilc.laws.base import realtime_filter
    >>> realtime_filter(ArimotoLaw(p_type(0.5, 10))) is None
    True
    >>> realtime_filter(current_iteration_law(1.5, 0.5, 10, dt=0.01)).dt
    0.01
    """
    return getattr(law, "realtime", None)


def input_length(law) -> int:
    """Samples of the law's feedforward window (``law.input_length``, default ``law.N``).

    Parameters
    ----------
    law : LearningLaw
        Any learning law.

    Returns
    -------
    int
        The input window length (samples); ``law.N`` unless the law is pre-actuated.

    Examples
    --------
    >>> from liftedilc import p_type
    >>> from liftedilc.laws import ArimotoLaw
    >>> from liftedilc.laws.base import input_length
    >>> input_length(ArimotoLaw(p_type(0.5, 10)))
    10
    """
    return int(getattr(law, "input_length", law.N))


__all__ = ["LawMaps", "LearningLaw", "is_learning_law", "realtime_filter", "input_length"]
