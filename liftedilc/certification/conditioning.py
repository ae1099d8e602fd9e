"""The "every N" claim on an ill-conditioned realization: an allowance, or no claim.

:func:`~liftedilc.certification.bounds.sup_bound` proves ``sup_w |T(e^jw)|`` for the
realization ``(A, B, C, D)`` *as stored*: its Markov parameters are cross-checked in
extended precision, so their rounding is covered. What it cannot see is how the stored
realization was obtained. A derived realization (the shift ``C <- C A, D <- C B`` of a
relative degree, ``I - G L`` composed from its factors) is computed in float64 from the
model the user wrote, and when that model has large internal signals that cancel at the
output (two poles 1e-8 apart with residues 1e8 of opposite sign), each of those float
operations errs by ``eps`` times the *internal* magnitude, far above ``eps`` times the
output: the stored realization's symbol is the model's only to ``~ eps * kappa``
relative, and a bound that is rigorous for the stored numbers can lie below the exact
supremum of the model's symbol (measured: 1.6e-10 below on such a plant, where the
bound's own allowances were 1e-12;
``tests/test_certification_conditioning.py``).

The measure is the internal gain of the (diagonally balanced) realization against its
external gain over the ``n`` taps of the bound::

    internal = |D| + ||C||_2 sum_{k<n} ||A^k B||_2,   external = sum_{k<n} |h_k|,
    kappa = internal / external.

Well-conditioned models stay below :data:`KAPPA_THRESHOLD` (measured: 5 and 39 for
resonant second-order plants at two sample times, 1 for a first-order lag); cancelling
realizations reach 4e3 (poles near z = 0, where the cancelling modes decay at once; the
bound was 4.5e-12 below the model's supremum) to 1.5e7 (poles near 0.9). Above the
threshold the bound gets the
allowance ``CONSTRUCTION_FACTOR * order * eps * internal`` -- a perturbation of every
internal signal by a few units of roundoff per state, the size of the error of the float
operations that built the realization -- and when that allowance exceeds
:data:`WITHDRAW_RTOL` of the bound, the "every N" claim is withdrawn (the finite-N
bounds, which rest on the stored column, stay).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg as sla

from liftedilc.errors import NumericalError
from liftedilc.operators.statespace import Realization

from .tolerances import EPS

#: Internal/external gain above which a realization is treated as ill-conditioned.
KAPPA_THRESHOLD = 1e3

#: Roundoff units per state charged to each internal signal of an ill-conditioned
#: realization (the float operations that built it: a shift, a composition, a balancing).
CONSTRUCTION_FACTOR = 8.0

#: Relative size of the allowance beyond which the "every N" claim is withdrawn.
WITHDRAW_RTOL = 1e-6


def internal_gain(real: Realization, n: int) -> tuple[float, float]:
    """``(internal, external)`` gains of ``real`` over its first ``n`` taps (see above).

    Parameters
    ----------
    real : Realization
        A single-channel realization ``(A, B, C, D)``.
    n : int
        Number of Markov parameters (taps) the gains are summed over.

    Returns
    -------
    internal : float
        ``|D| + ||C||_2 sum_{k<n} ||A^k B||_2`` of the diagonally balanced realization.
    external : float
        ``sum_{k<n} |h_k|``, the l1 norm of the first ``n`` Markov parameters.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators.statespace import Realization
    >>> from liftedilc.certification.conditioning import internal_gain
    >>> good = Realization(np.array([[0.5]]), np.array([[1.0]]), np.array([[1.0]]), 0.0)
    >>> [round(g, 6) for g in internal_gain(good, 60)]
    [2.0, 2.0]
    >>> p, r = 0.5, 1e8                      # two poles 1e-8 apart, residues that cancel
    >>> bad = Realization(np.diag([p, p + 1e-8]), np.ones((2, 1)), np.array([[r, -r]]), 0.0)
    >>> inside, outside = internal_gain(bad, 60)
    >>> bool(inside / outside > 1e7)
    True
    """
    if real.order == 0:
        d = abs(float(real.D))
        return d, d
    # Balancing is a diagonal similarity: the same model, its internal signals equalized.
    A, T = sla.matrix_balance(np.asarray(real.A, float), permute=False)
    t = np.diag(T)
    x = np.asarray(real.B, float).reshape(-1) / t
    c_norm = float(np.linalg.norm(np.asarray(real.C, float).reshape(-1) * t))
    norms = np.empty(max(n - 1, 0))
    for k in range(norms.size):
        norms[k] = np.linalg.norm(x)
        x = A @ x
    internal = abs(float(real.D)) + c_norm * float(np.sum(norms))
    external = float(np.sum(np.abs(real.markov(n))))
    return internal, external


def with_conditioning(supb, real: Realization, notes: list):
    """``supb`` with the construction allowance of an ill-conditioned ``real``.

    Returns ``supb`` unchanged for a well-conditioned realization (``kappa <=``
    :data:`KAPPA_THRESHOLD`), else a copy with the allowance added (a note says so).

    Parameters
    ----------
    supb : FrequencyBound
        The N-independent bound computed from ``real``
        (:func:`~liftedilc.certification.sup_bound`).
    real : Realization
        The realization the bound was computed from.
    notes : list of str
        Appended to (in place) when an allowance is added.

    Returns
    -------
    FrequencyBound
        ``supb`` itself, or a copy with ``upper``, ``tail`` and ``method`` carrying the
        allowance ``CONSTRUCTION_FACTOR * order * eps * internal``.

    Raises
    ------
    NumericalError
        When the allowance exceeds :data:`WITHDRAW_RTOL` of the bound: no "every N" claim.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators.statespace import Realization, realization
    >>> from liftedilc.certification import sup_bound
    >>> from liftedilc.certification.conditioning import with_conditioning
    >>> good = realization(0.5, 1.0, 0.5, 1.0)
    >>> b = sup_bound(good)
    >>> with_conditioning(b, good, []) is b
    True
    >>> p, r = 0.5, 1e8                      # two poles 1e-8 apart, residues that cancel
    >>> bad = Realization(np.diag([p, p + 1e-8]), np.ones((2, 1)), np.array([[r, -r]]), 0.0)
    >>> notes = []
    >>> b = sup_bound(bad)
    >>> bool(with_conditioning(b, bad, notes).upper > b.upper)
    True
    >>> print(notes[0])
    ill-conditioned realization (kappa = 1.000e+08): construction allowance ... added to ...
    """
    internal, external = internal_gain(real, int(supb.n_taps))
    if not internal > KAPPA_THRESHOLD * max(external, np.finfo(float).tiny):
        return supb
    kappa = internal / max(external, np.finfo(float).tiny)
    allow = CONSTRUCTION_FACTOR * max(real.order, 1) * EPS * internal
    if not np.isfinite(allow) or allow > WITHDRAW_RTOL * supb.upper:
        raise NumericalError(
            f"the realization is ill-conditioned (internal gain {internal:.3e} against "
            f"{external:.3e} at the output, kappa = {kappa:.3e}): its float entries fix its "
            f"symbol only to about {allow:.3e}, more than {WITHDRAW_RTOL:g} of the bound; the "
            "'every N' claim is withdrawn (nearly repeated poles with large opposite "
            "residues? a better-conditioned realization, e.g. the modal form of the sum, "
            "restores it)")
    notes.append(f"ill-conditioned realization (kappa = {kappa:.3e}): construction allowance "
                 f"{allow:.3e} added to the N-independent bound")
    return dataclasses.replace(
        supb, upper=supb.upper + allow, tail=supb.tail + allow,
        method=supb.method + f"; construction allowance for kappa = {kappa:.3g} added")


__all__ = ["KAPPA_THRESHOLD", "CONSTRUCTION_FACTOR", "WITHDRAW_RTOL", "internal_gain",
           "with_conditioning"]
