"""The one interface of learning laws: :class:`LearningLaw` and its :class:`LawMaps`.

A learning law maps the data of trial ``k`` (applied feedforward ``u_k`` and measured
lifted error ``e_k``) to the feedforward of trial ``k + 1``. For a lifted plant ``G``
(feedforward window to error window) and a trial-invariant reference, every law here is
affine in ``(u_k, e_k)``, so it has two trial maps:

* error space: ``e_{k+1} = T_e e_k`` (plus forcing from trial-varying disturbances);
* input space: ``u_{k+1} - u_inf = T_u (u_k - u_inf)``.

Both are :class:`~liftedilc.operators.base.LiftedOperator` objects (or arrays/operators that
:func:`~liftedilc.operators.base.as_operator` accepts) so that certificates and plots can
consume them without knowing which law made them.

A law implements:

``N``                  the length of the lifted error window (samples);
``name``               a short label for tables and reports;
``trial_maps(G)``      a :class:`LawMaps` for the lifted plant ``G``;
``update(u, e)``       ``u_{k+1}`` from ``u_k`` and ``e_k`` (never the increment);
``record()``           a JSON-ready dict that describes the law (its family and numbers).

Laws with a real-time part (the current-iteration law's ``P e_k``) return from
``update`` the *offline* feedforward only; the real-time part runs inside the loop and is
part of the trial map (see :mod:`liftedilc.trialmap`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class LawMaps:
    """Trial maps of a learning law on a lifted plant.

    Attributes
    ----------
    error : operator
        ``T_e`` with ``e_{k+1} = T_e e_k`` (no disturbance).
    input : operator or None
        ``T_u`` with ``u_{k+1} - u_inf = T_u (u_k - u_inf)`` (``None`` when the law's input
        window is not the plant's, e.g. it is not defined).
    exact : bool
        True when ``error`` is the exact finite-window map (not an approximation).
    """

    error: Any
    input: Any = None
    exact: bool = True


@runtime_checkable
class LearningLaw(Protocol):
    """Protocol of a learning law (see the module docs)."""

    @property
    def N(self) -> int: ...

    @property
    def name(self) -> str: ...

    def trial_maps(self, G) -> LawMaps: ...

    def update(self, u, e) -> np.ndarray: ...

    def record(self) -> dict: ...


__all__ = ["LawMaps", "LearningLaw"]
