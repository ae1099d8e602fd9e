"""What no causal learning filter can do, and the plant inverse that should not be used.

For a stable plant whose sampled model has a zero ``z0`` outside the unit circle (ZOH of
relative degree >= 3 always has one, near -3.73 for small sample times; Astrom, Hagander
and Sternby, "Zeros of sampled systems", Automatica 20(1), 1984), every *causal* FIR
``L`` gives ``|1 - G(z0) L(z0)| = 1``; ``1 - G L`` is analytic on ``|z| >= 1`` including
infinity, so by maximum modulus ``sup_w |1 - G L| >= 1``: no causal filter converges
monotonically with an N-independent certificate (``docs/theory/sampling-zeros.md``).
"""

from __future__ import annotations

import warnings

import numpy as np

from liftedilc._validate import as_int
from liftedilc.errors import InverseGrowthWarning
from liftedilc.lifting import lift, sampling_zeros
from liftedilc.operators.toeplitz import CausalToeplitz

from .defaults import ZERO_TOL
from .plants import _is_stable, _optional_weight, _Plant, _prepare_plant, _prepare_plants, _Weight
from .results import CausalLimit


def causal_limit(plants, *, dt: float | None = None, Q=None) -> CausalLimit | None:
    """Detect the bound that pins every causal FIR learning filter at ``sup >= 1``.

    When a stable plant's sampled model has a zero ``z0`` with ``|z0| > 1`` (for a ZOH
    discretization of relative degree >= 3 always: the sampling zero near -3.73), then for
    every causal FIR ``L`` the function ``1 - G(z) L(z)`` is analytic on ``|z| >= 1`` and
    equals 1 at ``z0``; by the maximum-modulus principle ``sup_w |1 - G L| >= 1``. With a
    causal stable weight ``Q`` the bound is ``|Q(z0)|``.

    Parameters
    ----------
    plants : system, LiftedSystem or sequence of them
        One plant or a plant set; the zero of largest modulus over the set is reported.
    dt : float, optional
        Sample time for continuous plants.
    Q : optional
        Weight as in :func:`synthesize_learning_filter`; a non-causal ``Q`` voids the bound.

    Returns
    -------
    CausalLimit or None
        ``None`` when no stable plant has a zero outside the unit circle (or ``Q`` is not
        causal and stable).

    Raises
    ------
    SystemTypeError, SampleTimeError, ParameterError
        A plant that is not a system, a continuous plant without ``dt``, plants of
        different sample times, or an empty plant set.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.synthesis import causal_limit
    >>> lim = causal_limit(ct.tf([1], [1, 3, 3, 1]), dt=0.1)
    >>> round(lim.zero.real, 3), lim.bound
    (-3.463, 1.0)
    """
    prepared = _prepare_plants(plants, dt, "plant")
    return _causal_limit(prepared, _optional_weight(Q, prepared[0].dt))


def _causal_limit(plants: list[_Plant], weight: _Weight | None) -> CausalLimit | None:
    if weight is not None and not (weight.causal and weight.stable):
        return None
    best = None
    for i, p in enumerate(plants):
        if not _is_stable(p.real):
            continue  # the maximum-modulus argument needs a stable plant
        z = sampling_zeros(p.system)
        z = z[np.abs(z) > 1 + ZERO_TOL]
        if z.size == 0:
            continue
        z0 = complex(z[np.argmax(np.abs(z))])
        if best is None or abs(z0) > abs(best[1]):
            best = (i, z0)
    if best is None:
        return None
    i, z0 = best
    bound = 1.0 if weight is None else abs(weight.at(z0))
    zs = f"{z0.real:.6g}" if abs(z0.imag) < 1e-12 * abs(z0) else f"{z0:.6g}"
    msg = (
        f"plant {i} has a zero at z0 = {zs} (|z0| = {abs(z0):.6g}) outside the unit circle "
        "(for a ZOH-sampled plant of relative degree >= 3 this is the sampling zero near "
        "-3.73): for every causal learning filter L, 1 - G(z)L(z) is analytic on |z| >= 1 and "
        f"equals 1 at z0, so by maximum modulus sup_w |Q(1 - G L)| >= {bound:.6g}; no causal "
        "filter converges monotonically for every N. Use lead taps (lead > 0) with the "
        "pre-actuated window (the input starts lead samples before the error window).")
    return CausalLimit(zero=z0, plant_index=i, bound=float(bound), message=msg)


def inverse_model_filter(plant, N: int, *, dt: float | None = None) -> CausalToeplitz:
    """The lifted plant inverse ``G_N^-1`` as a learning filter, with the warning it deserves.

    Plant inversion is the textbook 'perfect' learning filter ``L = G^-1`` and the wrong
    one for sampled plants: a zero ``z0`` outside the unit circle (the ZOH sampling zero
    near -3.73 of a relative-degree-3 plant) makes the inverse's impulse response grow
    like ``|z0|^k`` and ``cond(G_N)`` grow like ``|z0|^N``. Never invert G; design lead
    taps with :func:`synthesize_learning_filter` instead.

    Parameters
    ----------
    plant : control system or LiftedSystem
        The SISO plant (continuous: ``dt`` is required).
    N : int
        Trial length in samples.
    dt : float, optional
        Sample time [s] for a continuous plant (keyword-only).

    Returns
    -------
    CausalToeplitz
        ``G_N^-1`` (first column the inverse's impulse response from the shifted plant).

    Raises
    ------
    SingularMarkovError
        The inverse overflows (a non-minimum-phase plant over a long trial).
    SampleTimeError, ParameterError
        A continuous plant without ``dt``, or ``N < 1``.

    Warns
    -----
    InverseGrowthWarning
        When the plant has a zero outside the unit circle (naming it and the growth over N
        samples), or the computed inverse grows past the Toeplitz threshold.

    Examples
    --------
    >>> import warnings, control as ct
    >>> from liftedilc.synthesis import inverse_model_filter
    >>> with warnings.catch_warnings(record=True) as w:
    ...     warnings.simplefilter("always")
    ...     Ginv = inverse_model_filter(ct.tf([1], [1, 3, 3, 1]), 20, dt=0.1)
    >>> "never invert" in str(w[-1].message)
    True

    A minimum-phase plant inverts without a warning: ``1 / (z - 0.5)`` (shift 1) has the
    inverse ``1 - 0.5 z^-1``:

    >>> inverse_model_filter(ct.tf([1], [1, -0.5], dt=1.0), 4).column
    array([ 1. , -0.5,  0. ,  0. ])
    """
    N = as_int(N, "N", minimum=1)
    p = _prepare_plant(plant, dt, "plant")
    G = lift(p.system, N, shift=p.shift)
    z = sampling_zeros(p.system)
    out = z[np.abs(z) > 1 + ZERO_TOL]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InverseGrowthWarning)
        inv = G.inverse()
    growth = float(np.max(np.abs(inv.column)) * abs(G.t0))
    if out.size or caught:
        zs = ", ".join(f"{complex(v):.4g}" for v in out) or "none found"
        zmax = float(np.max(np.abs(out))) if out.size else float("nan")
        warnings.warn(
            f"plant inversion requested: zeros outside the unit circle ({zs}) make the lifted "
            f"inverse grow like |z0|^k (|z0| = {zmax:.4g}; measured growth {growth:.3e} over "
            f"N={N}) and cond(G) grow like |z0|^N; never invert G: use lead taps with "
            "pre-actuation (synthesize_learning_filter(..., lead=...))",
            InverseGrowthWarning, stacklevel=2)
    return inv




__all__ = ["causal_limit", "inverse_model_filter"]
