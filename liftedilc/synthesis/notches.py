r"""Where the model is not trusted: notches in the zero-phase Q-filter, placed and sized.

The robust condition of the Q-filtered law at one frequency, for a member ``g`` with a
multiplicative disk ``W`` and an additive radius ``r`` (a covered cell, a measured FRF), is
``|Q| (|1 - g L| + W |g L| + r |L|) <= rho_d``. With ``x = g L`` and ``c = W + r / |g|``
the bracket is at least ``|1 - x| + c |x| >= 1 - (1 - c) |x|`` for ``|x| <= 1`` and
``>= c`` beyond, so over every complex ``L`` with ``|L| <= max_gain`` its minimum is the
**contraction floor**

.. math::

    \phi = 1 - \min(1, |g|\,L_{\max})\,\max(0, 1 - c),

attained by ``L = t / g`` (:func:`contraction_floor`). Where ``|Q| \phi > \rho_d`` no
learning filter at all meets the condition: there ``|Q|`` must come down. Where the region
reaches the Nyquist frequency that is the Q-filter's roll-off (a lower cutoff); where it is
a band inside the pass band -- an FRF radius as large as the response around a mode, a
weight above 1 on a band, a plant gain too small to invert with ``|L| <= L_max`` -- a
**notch** in ``F`` does it without giving up the bandwidth below and above
(:func:`fit_notch`). A notch in ``L`` cannot: ``L = 0`` leaves the bracket at 1, and
``|Q| \approx 1`` in the pass band.

The Q-filter stays ``Q = F^T F`` with ``F = F_b H_1 \cdots H_k`` (Butterworth times the
second-order notches of :func:`liftedilc.laws.filters.notch_section`, ``|H_i| <= 1``):
one filter, lifted, run and certified as before
(:class:`~liftedilc.operators.sections.ForwardBackward`).
"""

from __future__ import annotations

import numpy as np
import scipy.signal as sig

from liftedilc.laws.filters import q_forward_filter

#: A notch placed where the floor forbids the pass band brings ``|Q| phi`` down to this
#: fraction of the design margin on its band (room for the learning filter there).
NOTCH_LEVEL = 0.5

#: Default largest ``|Q|`` on a stated band (``notch_bands_hz``).
NOTCH_DEPTH = 0.1

#: Notches the synthesis may add per candidate cutoff, beyond the stated ones.
MAX_AUTO_NOTCHES = 3

#: Narrowest notch, relative to its frequency (3 dB width / centre): a narrower one has an
#: impulse response too long for the window, and covers nothing between measured points.
NOTCH_MIN_RELATIVE_WIDTH = 0.05

#: Widest notch, relative to its frequency (a wider band is the roll-off's job).
NOTCH_MAX_RELATIVE_WIDTH = 1.0

#: Points per band at which a notch's attenuation is checked.
NOTCH_BAND_POINTS = 64


def contraction_floor(g, weight, radius, max_gain: float | None) -> np.ndarray:
    """Smallest ``|1 - g L| + W |g L| + r |L|`` over every ``L`` with ``|L| <= max_gain``.

    Parameters
    ----------
    g : array_like of complex
        The member's response at the points.
    weight, radius : array_like or float
        Its multiplicative disk ``W`` and additive radius ``r`` there.
    max_gain : float or None
        The bound on ``|L|`` (``None``: unbounded).

    Returns
    -------
    ndarray
        The floor ``phi`` per point (module docs): ``|Q| phi`` is a lower bound of the
        robust condition's ``f_m`` for every learning filter.

    Examples
    --------
    >>> from liftedilc.synthesis.notches import contraction_floor
    >>> contraction_floor([1.0, 1.0, 0.01], [0.0, 0.0, 0.0], [0.2, 1.5, 0.0], 10.0)
    array([0.2, 1. , 0.9])
    """
    g = np.asarray(g, dtype=complex)
    ag = np.abs(g)
    r = np.broadcast_to(np.asarray(radius, float), ag.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.asarray(weight, float) + np.where(ag > 0, r / np.where(ag > 0, ag, 1.0),
                                                 np.where(r > 0, np.inf, 0.0))
    tmax = np.ones_like(ag) if max_gain is None else np.minimum(1.0, max_gain * ag)
    return np.where(c >= 1.0, 1.0, 1.0 - tmax * (1.0 - c))


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[(first, last)]`` index ranges of the consecutive ``True`` entries of ``mask``.

    Parameters
    ----------
    mask : ndarray of bool, shape (n,)
        The points that qualify, in grid order.

    Returns
    -------
    list of (int, int)
        Inclusive ``(first, last)`` indices of each run, ascending (empty if none).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.synthesis.notches import runs
    >>> runs(np.array([0, 1, 1, 0, 1], bool))
    [(1, 2), (4, 4)]
    """
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    cut = np.flatnonzero(np.diff(idx) > 1)
    return [(int(a), int(b)) for a, b in zip(np.r_[idx[0], idx[cut + 1]],
                                             np.r_[idx[cut], idx[-1]], strict=True)]


def q_abs(order: int, cutoff_hz: float, notches, omega, *, dt: float) -> np.ndarray:
    """``|Q(e^{jw})| = |F|^2`` of the zero-phase filter with ``notches``, exactly.

    Parameters
    ----------
    order : int
        Order of the Butterworth forward section ``F_b``.
    cutoff_hz : float
        Its cutoff, Hz, below the Nyquist frequency ``0.5 / dt``.
    notches : sequence of (float, float)
        ``(frequency_hz, width_hz)`` of each notch in ``F`` (may be empty).
    omega : array_like
        Frequencies, rad/sample.
    dt : float
        Sample time, s (keyword-only).

    Returns
    -------
    ndarray
        ``|F(e^{jw})|^2`` at ``omega`` (``Q = F^T F`` is zero-phase, so this is ``Q``).

    Raises
    ------
    ParameterError
        If ``cutoff_hz`` or a notch lies outside ``(0, Nyquist)``, a width or ``dt`` is not
        positive, or ``order`` is not a positive integer (from
        :func:`~liftedilc.laws.filters.q_forward_filter`).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.synthesis.notches import q_abs
    >>> w = 2 * np.pi * np.array([0.0, 600.0]) * 1e-4
    >>> np.round(q_abs(2, 1000.0, [(600.0, 50.0)], w, dt=1e-4), 12)
    array([1., 0.])
    """
    F = q_forward_filter(order, cutoff_hz, notches, dt=dt)
    num, den = (np.ravel(v) for v in (F.num[0][0], F.den[0][0]))
    _, h = sig.freqz(num, den, worN=np.asarray(omega, dtype=float))
    return np.abs(h) ** 2


def fit_notch(order: int, cutoff_hz: float, notches, band_hz, limit: float, *, dt: float
              ) -> tuple[float, float] | None:
    """The narrowest notch centred on ``band_hz`` with ``|Q| <= limit`` on the band.

    ``|Q|`` is of the whole filter (Butterworth, the ``notches`` already placed and the
    new one); the width is bisected between :data:`NOTCH_MIN_RELATIVE_WIDTH` and
    :data:`NOTCH_MAX_RELATIVE_WIDTH` times the centre (never narrower than the band).

    Parameters
    ----------
    order : int
        Order of the Butterworth forward section.
    cutoff_hz : float
        Its cutoff, Hz.
    notches : sequence of (float, float)
        ``(frequency_hz, width_hz)`` of the notches already placed.
    band_hz : (float, float)
        ``(low, high)`` of the band, Hz; the new notch is centred at its midpoint.
    limit : float
        The largest ``|Q|`` allowed on the band.
    dt : float
        Sample time, s (keyword-only).

    Returns
    -------
    (frequency_hz, width_hz) or None
        ``None`` when even the widest notch does not reach ``limit`` (or the band reaches
        the Nyquist frequency).

    Raises
    ------
    ParameterError
        If ``cutoff_hz`` or a notch lies outside ``(0, Nyquist)``, a width or ``dt`` is not
        positive, or ``order`` is not a positive integer (from
        :func:`~liftedilc.laws.filters.q_forward_filter`).

    Examples
    --------
    >>> from liftedilc.synthesis.notches import fit_notch, q_abs
    >>> import numpy as np
    >>> f0, bw = fit_notch(2, 1000.0, (), (580.0, 620.0), 0.2, dt=1e-4)
    >>> w = 2 * np.pi * np.linspace(580.0, 620.0, 9) * 1e-4
    >>> bool(q_abs(2, 1000.0, [(f0, bw)], w, dt=1e-4).max() <= 0.2), round(f0, 6)
    (True, 600.0)
    """
    lo, hi = float(band_hz[0]), float(band_hz[1])
    nyq = 0.5 / dt
    f0 = 0.5 * (lo + hi)
    if not 0 < lo <= hi < nyq:
        return None
    om = 2 * np.pi * np.linspace(lo, hi, NOTCH_BAND_POINTS) * dt
    notches = list(notches)

    def ok(width: float) -> bool:
        return bool(q_abs(order, cutoff_hz, notches + [(f0, width)], om, dt=dt).max() <= limit)

    w_lo = max(hi - lo, NOTCH_MIN_RELATIVE_WIDTH * f0)
    w_hi = min(NOTCH_MAX_RELATIVE_WIDTH * f0, 1.9 * (nyq - f0))
    if w_hi < w_lo or not ok(w_hi):
        return None
    if ok(w_lo):
        return f0, w_lo
    for _ in range(40):
        mid = np.sqrt(w_lo * w_hi)
        if ok(mid):
            w_hi = mid
        else:
            w_lo = mid
        if w_hi / w_lo < 1.001:
            break
    return f0, float(w_hi)


def stated_notches(order: int, cutoff_hz: float, bands_hz, depth: float, *, dt: float
                   ) -> tuple[list, str]:
    """Notches for the stated bands (``|Q| <= depth`` on each); ``(notches, reason)``.

    A band where the Butterworth alone is already below ``depth`` gets no notch; the
    reason is non-empty when a band cannot be notched to ``depth`` by one notch.

    Parameters
    ----------
    order : int
        Order of the Butterworth forward section.
    cutoff_hz : float
        Its cutoff, Hz.
    bands_hz : sequence of (float, float)
        ``(low, high)`` of each stated band, Hz, notched in this order.
    depth : float
        The largest ``|Q|`` allowed on each band (e.g. :data:`NOTCH_DEPTH`).
    dt : float
        Sample time, s (keyword-only).

    Returns
    -------
    (notches, reason) : (list of (float, float), str)
        The notches ``(frequency_hz, width_hz)`` placed, and ``""`` or the sentence naming
        the first band one notch cannot bring to ``depth`` (the notches are then those of
        the bands before it).

    Raises
    ------
    ParameterError
        If ``cutoff_hz`` or a notch lies outside ``(0, Nyquist)``, a width or ``dt`` is not
        positive, or ``order`` is not a positive integer (from
        :func:`~liftedilc.laws.filters.q_forward_filter`).

    Examples
    --------
    >>> from liftedilc.synthesis.notches import stated_notches
    >>> notches, why = stated_notches(2, 2000.0, [(1100.0, 1300.0)], 0.1, dt=1e-4)
    >>> len(notches), why, round(notches[0][0], 6)
    (1, '', 1200.0)
    """
    out: list = []
    for lo, hi in bands_hz:
        om = 2 * np.pi * np.linspace(lo, hi, NOTCH_BAND_POINTS) * dt
        if q_abs(order, cutoff_hz, out, om, dt=dt).max() <= depth:
            continue
        n = fit_notch(order, cutoff_hz, out, (lo, hi), depth, dt=dt)
        if n is None:
            return out, (f"the stated band {lo:g}-{hi:g} Hz cannot be notched to |Q| <= "
                         f"{depth:g} by one notch (width at most "
                         f"{NOTCH_MAX_RELATIVE_WIDTH:g} x its frequency)")
        out.append(n)
    return out, ""


def planned_notches(order: int, cutoff_hz: float, notches, omega, floor, margin: float,
                    labels=None, *, dt: float) -> tuple[list, list[str]]:
    """Notches where ``|Q| phi > margin`` on a band inside the pass band.

    Parameters
    ----------
    order : int
        Order of the Butterworth forward section.
    cutoff_hz : float
        Its cutoff, Hz.
    notches : sequence of (float, float)
        ``(frequency_hz, width_hz)`` of the notches already in ``F``.
    omega : ndarray
        Ascending frequencies (rad/sample) where the floor is known (a dense grid, the
        measured FRF points).
    floor : ndarray
        :func:`contraction_floor` there (the largest over the members).
    margin : float
        The design margin ``rho_d``: a band where ``|Q| phi > margin`` gets a notch
        bringing ``|Q| phi`` to :data:`NOTCH_LEVEL` times ``margin`` (at most
        :data:`MAX_AUTO_NOTCHES`).
    labels : sequence of str, optional
        The member that sets the floor at each point (for the notes).
    dt : float
        Sample time, s (keyword-only).

    Returns
    -------
    (notches, notes)
        The new notches (``(frequency_hz, width_hz)``) and one sentence per band: where,
        which member, and what was done (a band reaching the Nyquist frequency is left to
        the roll-off).

    Raises
    ------
    ParameterError
        If ``cutoff_hz`` or a notch lies outside ``(0, Nyquist)``, a width or ``dt`` is not
        positive, or ``order`` is not a positive integer (from
        :func:`~liftedilc.laws.filters.q_forward_filter`).

    Examples
    --------
    A floor of 1 on 560-640 Hz, inside the pass band of a 1 kHz Butterworth:

    >>> import numpy as np
    >>> from liftedilc.synthesis.notches import planned_notches
    >>> w = 2 * np.pi * np.linspace(0.0, 5000.0, 101) * 1e-4
    >>> f_hz = w / (2 * np.pi * 1e-4)
    >>> floor = np.where((f_hz >= 560.0) & (f_hz <= 640.0), 1.0, 0.0)
    >>> new, notes = planned_notches(2, 1000.0, (), w, floor, 0.5, dt=1e-4)
    >>> len(new), round(new[0][0], 6)
    (1, 600.0)
    """
    omega, floor = np.asarray(omega, float), np.asarray(floor, float)
    new, notes = [], []
    qa = q_abs(order, cutoff_hz, notches, omega, dt=dt)
    for a, b in runs(qa * floor > margin):
        a0, b0 = max(a - 1, 0), min(b + 1, omega.size - 1)
        lo, hi = (omega[a0] / (2 * np.pi * dt), omega[b0] / (2 * np.pi * dt))
        j = a + int(np.argmax(floor[a:b + 1]))
        who = "" if labels is None else f", set by {labels[j]}"
        if b0 == omega.size - 1 and omega[b0] >= np.pi * (1 - 1e-9):
            notes.append(f"{lo:.6g} Hz up to Nyquist: |Q| phi > {margin:g} (contraction "
                         f"floor{who}); a notch cannot cover it (the roll-off must)")
            continue
        if len(new) >= MAX_AUTO_NOTCHES:
            notes.append(f"{lo:.6g}-{hi:.6g} Hz (contraction floor{who}): more than "
                         f"{MAX_AUTO_NOTCHES} bands")
            continue
        limit = NOTCH_LEVEL * margin / float(floor[a:b + 1].max())
        n = fit_notch(order, cutoff_hz, list(notches) + new, (lo, hi), limit, dt=dt)
        if n is None:
            notes.append(f"{lo:.6g}-{hi:.6g} Hz (contraction floor{who}): no single notch "
                         f"reaches |Q| <= {limit:.3g}")
            continue
        new.append(n)
        notes.append(f"notch at {n[0]:.6g} Hz (width {n[1]:.4g} Hz): the model is not "
                     f"trusted on {lo:.6g}-{hi:.6g} Hz (contraction floor {floor[j]:.3g}{who})")
    return new, notes


__all__ = ["NOTCH_LEVEL", "NOTCH_DEPTH", "MAX_AUTO_NOTCHES", "NOTCH_MIN_RELATIVE_WIDTH",
           "NOTCH_MAX_RELATIVE_WIDTH", "NOTCH_BAND_POINTS", "contraction_floor", "runs",
           "q_abs", "fit_notch", "stated_notches", "planned_notches"]
