r"""A flexible mode anywhere in a band, proven: the robust condition over every mode at once.

The plant with one flexible mode is ``P(s) M(s)``, ``M = 1 + p H``, ``H(s) = w_n^2 / (s^2 +
2 zeta w_n s + w_n^2)``, for **every** ``f_n`` in a band, every damping ``zeta >= zeta_min``
(up to ``zeta_max``, default infinite) and every participation ``p`` in an interval of one
sign, 0 allowed at an end (:class:`FlexibleMode`). A digital unity-feedback loop closed
around it (the rigid loop's setpoint-to-measured-output map ``T_0`` and
setpoint-to-controller-output map ``V_0``, exact) carries ILC ``u+ = Q (u + L e)``; the
question is
``sup_w |Q| |1 - z^-d g_theta L| < 1`` for every mode ``theta`` of the set, with ``g = z^r
T`` the lifted plant (relative degree ``r``) and ``d`` the unknown ILC delay.

The argument (``docs/theory/parameter-boxes.md``, "A flexible mode over its band"), all of
it exact algebra plus rigorous cell enclosures -- no lightly damped loop is ever expanded:

1. **The mode is a scalar.** The ZOH sample is the alias sum ``P_d^theta(w) = sum_k
   P(j nu_k) Z(nu_k) M(j nu_k)``, ``nu_k = (w + 2 pi k)/T``, so ``P_d^theta = P_d^0 + A_0
   eta + eps`` with ``A_0 = P(j Omega) Z(Omega)`` (``Omega = w/T``), ``eta = p H(j Omega)``
   and the aliases ``|eps| <= sum_{k != 0} |P Z| |p| w_max^2 / (nu_k^2 - w_max^2)``.
2. **The loop is Moebius in it.** ``1 + L_o^theta = (1 + L_o^0)(1 + beta eta + gamma)``
   with ``beta = V' A_0``, ``gamma = V' eps`` (``V' = z^-delay V_0``: setpoint to plant
   input), so ``T_theta = 1 - S_0 w``, ``w = 1/(1 + beta eta + gamma)`` and

   .. math:: Q (1 - z^{r-d} L T_\theta) = A + B w, \quad A = Q (1 - z^{r-d} L),\
             B = Q z^{r-d} L S_0 .

3. **A frequency cell and a mode cell give a region.** ``1/H = z = 1 - r^2 + 2 j zeta r``
   (``r = Omega / w_n``): over a cell of ``f_n``, every ``zeta >= zeta_min`` and a
   frequency cell, ``z`` lies in a convex region above a chord of the curve ``zeta =
   zeta_min`` (:func:`_cell_region`), and ``1/eta = z/p`` in that region scaled (one ``p``),
   its bounding box (a cell of ``p``) or its cone (a cell ``(0, p_1]``): a region ``X``.
4. **The supremum over the region is on its boundary.** With the slow factors frozen at the
   cell's grid point (``A_c``, ``B_c``, ``beta_c``), ``w_c = 1 - beta_c / (x + beta_c)`` is
   analytic on ``X`` (``-beta_c`` outside ``X``), so ``max |A_c + B_c w_c|`` over ``X`` is
   attained on its edges, whose images under ``x -> 1/(x + beta_c)`` are circle arcs: the
   farthest point of an arc from a point is explicit (:func:`region_image_max`,
   :func:`cone_image_max`).
5. **The rest is first order.** The slow factors move over the cell by at most
   ``rho_A``, ``rho_B``, ``rho_beta`` (Taylor with the second-moment remainder and the l1
   tail, as :mod:`liftedilc.robust`), ``gamma`` by ``rho_gamma``: with ``Delta = rho_beta
   m + rho_gamma W`` (``m = 1 / dist(-beta_c, X)``, ``W = max |w_c|``),

   .. math:: |A + B w| \le \max_X |A_c + B_c w_c| + \rho_A
             + (\rho_B + |B_c| \Delta) W / (1 - \Delta) .

   ``Delta < 1`` everywhere is also the proof that no mode of the set puts a closed-loop
   pole on the unit circle (``1 + L_o^theta != 0``); with one member's loop checked
   exactly (the anchor) and no open-loop pole on the circle (the plant's continuous poles
   off the imaginary axis, checked; the controller's, the caller's statement), every mode
   of the set keeps the loop stable (the closed-loop poles move continuously with
   ``theta`` and cannot cross the circle).
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import control as ct
import numpy as np

from liftedilc._validate import as_int, as_positive
from liftedilc.errors import ParameterError, UnstableLoopError
from liftedilc.mode_regions import (
    _box_region,
    _cone,
    _Region,
    cone_distance,
    cone_image_max,
    region_distance,
    region_image_max,
)
from liftedilc.parameter_box import _abs_at_j, _at_j, _constant_abs, _horner
from liftedilc.robust import _subtract
from liftedilc.robust_factors import Factor, factor, multiply, one_minus
from liftedilc.robust_members import _shifted

#: FFT grid of the mode condition: cells of ``1/(M T)`` Hz; near a lightly damped mode the
#: cell must be narrow against ``zeta f_n`` (the box of ``z`` widens by ``2 dOmega/Omega``
#: in its real part): 0.38 Hz at ``T = 10 us``.
MODE_GRID = 2**18

#: Width of the ``f_n`` cells [Hz] (the box of ``z`` loses the correlation of its real and
#: imaginary parts across a cell: at the resonance about ``df/f_n`` of the damping).
MODE_CELL_HZ = 2.0

#: Frequencies within this factor of the band (``f_a / NEAR .. f_b NEAR``) use the
#: ``f_n`` cells; elsewhere one cell covers the band (the box is tight there: ``|Re z| >>
#: Im z``). Either partition is a cover; this only saves time (on the bearing the bounds at
#: 1.5, 1.2 and 1.05 agree to the printed digits; 1.2 is 35 % faster than 1.5).
MODE_NEAR = 1.2

#: Largest ratio ``p_j+1 / p_j`` of a participation cell (an interval of ``p`` is split
#: geometrically: its bounding box in ``z/p`` loses the correlation of ``p`` with ``z``).
MODE_P_RATIO = 1.05

#: Alias terms ``0 < |k| <= MODE_ALIASES`` bounded one by one (the rest by their decay).
MODE_ALIASES = 4

#: Relative allowance for the rounding of the cell arithmetic (polynomial evaluations, the
#: arc geometry): every bound is multiplied by ``1 + MODE_ROUNDING``.
MODE_ROUNDING = 1e-9

#: Relative tolerance of the check that the given loop is the unity-feedback loop around
#: the given plant (``T_0 = P_d z^-delay V_0`` at a few frequencies).
LOOP_CHECK_RTOL = 1e-6


@dataclass(frozen=True)
class FlexibleMode:
    """A flexible mode anywhere in ``band_hz``, damping in ``[zeta_min, zeta_max]``,
    participation in ``participation`` (an interval of one sign, 0 at most at an end:
    ``(0, 0.1)`` is every collocated mode up to 10 %; ``p > 0`` collocated).

    The plant is ``P (1 + p w_n^2 / (s^2 + 2 zeta w_n s + w_n^2))`` for every such mode.

    Parameters
    ----------
    band_hz : tuple of float
        ``(f1, f2)``, the band of the natural frequency ``f_n = w_n / (2 pi)`` [Hz],
        ``0 < f1 <= f2`` finite.
    zeta_min : float
        Smallest damping ratio (``> 0``).
    participation : tuple of float
        ``(p1, p2)``, ``p1 <= p2``, of one sign, 0 at most at an end, not ``(0, 0)``.
    zeta_max : float, optional
        Largest damping ratio (default ``inf``), ``>= zeta_min``.

    Raises
    ------
    ParameterError
        A band, participation or damping range that breaks the rules above.

    Examples
    --------
    >>> from liftedilc.flexible_mode import FlexibleMode
    >>> m = FlexibleMode((1100.0, 1300.0), 0.005, (0.0, 0.1))
    >>> m.zeta_max, m.centre
    (inf, (1200.0, 0.005, 0.05))
    """

    band_hz: tuple
    zeta_min: float
    participation: tuple
    zeta_max: float = math.inf

    def __post_init__(self):
        f = tuple(float(x) for x in self.band_hz)
        if len(f) != 2 or not 0 < f[0] <= f[1] or not math.isfinite(f[1]):
            raise ParameterError(f"band_hz must be 0 < f1 <= f2, got {self.band_hz!r}")
        p = tuple(float(x) for x in self.participation)
        if (len(p) != 2 or p[0] > p[1] or p[0] * p[1] < 0 or p == (0.0, 0.0)
                or not all(map(math.isfinite, p))):
            raise ParameterError("participation must be an interval [p1, p2] of one sign "
                                 f"(0 at most an end), got {self.participation!r}")
        z0 = as_positive(self.zeta_min, "zeta_min")
        z1 = float(self.zeta_max)
        if not z1 >= z0:
            raise ParameterError(f"zeta_max must be >= zeta_min {z0:g}, got {z1!r}")
        object.__setattr__(self, "band_hz", f)
        object.__setattr__(self, "participation", p)
        object.__setattr__(self, "zeta_min", z0)
        object.__setattr__(self, "zeta_max", z1)

    @property
    def centre(self) -> tuple:
        """``(f_n, zeta_min, p)`` at the band's and the participation's centres: the least
        damped mode there (the stability anchor of :func:`mode_condition`)."""
        return (0.5 * sum(self.band_hz), self.zeta_min, 0.5 * sum(self.participation))

    def record(self) -> dict:
        return {"type": "flexible_mode", "band_hz": list(self.band_hz),
                "zeta_min": self.zeta_min,
                "zeta_max": None if math.isinf(self.zeta_max) else self.zeta_max,
                "participation": list(self.participation)}



@dataclass(frozen=True)
class ModeLoop:
    """A :class:`FlexibleMode` set at a loop, as an uncertainty entry of
    :func:`~liftedilc.robust.robust_condition` (proven by :func:`mode_condition`).

    Parameters
    ----------
    mode : FlexibleMode
        The set of modes.
    plant : continuous SISO system or ``(num, den)``
        The rigid plant (held input to measured output), as :func:`mode_condition` takes it.
    loop_at : callable
        ``loop_at(None) -> (T_0, V_0)`` the rigid loop, ``loop_at(theta)`` the exact loop with
        the mode ``theta = (f_n, zeta, p)`` (as :func:`mode_condition`). ``T_0`` must be the
        nominal plant given to ``robust_condition``.
    loop_delay : int, optional
        Samples between the controller output and the plant input.
    grid : int, optional
        FFT grid of the proof (default :data:`MODE_GRID`).
    name : str, optional
        Label shown in reports.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.flexible_mode import FlexibleMode, ModeLoop
    >>> P = ct.tf([1.0], [1e-3, 1.0])
    >>> u = ModeLoop(FlexibleMode((2000.0, 2200.0), 0.05, (0.0, 0.1)), P, lambda m: None)
    >>> u.kind, u.record()["mode"]["participation"]
    ('flexible_mode', [0.0, 0.1])
    """

    mode: FlexibleMode
    plant: object
    loop_at: Callable
    loop_delay: int = 0
    grid: int = MODE_GRID
    name: str = "flexible mode"
    kind: str = field(default="flexible_mode", init=False)

    def __post_init__(self):
        if not isinstance(self.mode, FlexibleMode):
            raise ParameterError(f"mode must be a FlexibleMode, got {type(self.mode).__name__}")
        object.__setattr__(self, "loop_delay", as_int(self.loop_delay, "loop_delay",
                                                      minimum=0))

    def record(self) -> dict:
        return {"kind": self.kind, "name": self.name, "mode": self.mode.record(),
                "loop_delay": self.loop_delay, "grid": self.grid}

    def member(self, Q, L, delays, shift: int, *, dt: float | None = None):
        """The :class:`~liftedilc.robust.MemberBound` of :func:`~liftedilc.robust.robust_condition`:
        :func:`mode_condition`'s bound over every mode with the input delays ``0 .. d``
        (``shift``: the nominal plant's), and as the grid value one exact member's (the set's
        centre mode) largest value on the proof's grid."""
        from liftedilc.robust import MemberBound, _Refiner

        T0 = self.loop_at(None)[0]
        step = T0.dt if dt is None else dt
        if len(delays) != max(delays) + 1:
            raise ParameterError("a flexible-mode entry needs the input delays 0 .. d (an "
                                 f"InputDelay), got {delays}")
        chk = mode_condition(self.plant, self.loop_at, Q, L, self.mode, dt=step,
                             loop_delay=self.loop_delay, ilc_delay=max(delays),
                             grid=self.grid, shift=shift, label=self.name)
        c = factor(self.loop_at(self.mode.centre)[0])
        c = Factor(c.c, c.lead + shift, c.tail)            # z^r T_c: the nominal plant's shift
        ref = _Refiner(factor(Q, dt=dt), c, factor(L, dt=dt), None, 1.0, chk.grid,
                       start=chk.grid)
        gmax = max(ref.bound("", 1.0, d).grid_max for d in delays)
        f0, f1 = chk.mode_cell
        band = self.mode.band_hz
        return MemberBound(f"{self.name}: every mode of {band[0]:g}-{band[1]:g} Hz (worst "
                           f"f_n cell {f0:g}-{f1:g} Hz, ILC delay {chk.delay})",
                           chk.upper, min(gmax, chk.upper), chk.omega_peak, chk.grid)

# -----------------------------------------------------------------------------------------
# the continuous plant on frequency intervals
# -----------------------------------------------------------------------------------------
def _rational(plant) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(plant, tuple) and len(plant) == 2:
        num, den = (np.atleast_1d(np.asarray(x, float)) for x in plant)
    else:
        tf = ct.tf(plant)
        if tf.ninputs != 1 or tf.noutputs != 1 or not tf.isctime(strict=True):
            raise ParameterError("the plant must be a continuous SISO system (or (num, den))")
        num, den = (np.asarray(x, float) for x in (tf.num[0][0], tf.den[0][0]))
    num = np.trim_zeros(num, "f")
    den = np.trim_zeros(den, "f")
    if num.size == 0 or den.size <= num.size:
        raise ParameterError("the plant must be strictly proper (deg num < deg den)")
    if _imaginary_pole(den.tobytes()):
        raise ParameterError("the plant has a pole on the imaginary axis: the alias sum and "
                             "the stability argument need none")
    return num, den


@functools.lru_cache(maxsize=16)
def _imaginary_pole(den: bytes) -> bool:
    """Whether the denominator (its float64 bytes) has a root on the imaginary axis (kept:
    the plants of one (mass, R) point differ in the numerator only, and each is checked
    once per loop)."""
    poles = np.roots(np.frombuffer(den))
    return bool(poles.size and np.min(np.abs(poles.real))
                <= 1e-12 * max(1.0, np.max(np.abs(poles))))


#: Denominators whose part of the interval sums each :class:`_Span` keeps. The bearing's
#: sensor gain scales only the numerator (``k N / D``): the vertices of one (mass, R) point
#: (every sensor gain, each loop delay) and the centres of its sensor cells share ``D``,
#: and they are proven one after the other (a few live at a time). 0 keeps none.
_DEN_KEPT = 4


class _Span:
    """Frequency intervals ``[nu_lo, nu_hi]`` (rad/s) and what :func:`_interval_bounds` forms
    from them alone: the same for every plant, so kept with the grid (:func:`_grid_memo`);
    and per denominator (:meth:`den_part`) what it forms from the denominator alone."""

    def __init__(self, nu_lo: np.ndarray, nu_hi: np.ndarray):
        self.mid, self.hw = 0.5 * (nu_lo + nu_hi), 0.5 * (nu_hi - nu_lo)
        self.numax = np.maximum(np.abs(nu_lo), np.abs(nu_hi))
        self.x = self.mid * self.mid
        # The fast sums of :mod:`liftedilc.parameter_box` are np.polyval's at finite points.
        self.finite = bool(np.all(np.isfinite(self.numax)) and np.all(np.isfinite(self.x)))
        for v in (self.mid, self.hw, self.numax, self.x):  # shared by every plant: read only
            v.setflags(write=False)
        self._den: dict = {}

    def den_part(self, den: np.ndarray) -> dict:
        """The arrays kept for the denominator ``den`` (keyed by its exact bytes; the last
        :data:`_DEN_KEPT` denominators asked for), filled by the callers: each entry is the
        same function of the same inputs as it would compute, so the same numbers."""
        if _DEN_KEPT <= 0:                     # none kept: every caller computes its own
            return {}
        key = np.asarray(den, float).tobytes()
        hit = self._den.pop(key, None)
        if hit is None:
            hit = {}
            while len(self._den) >= _DEN_KEPT:
                self._den.pop(next(iter(self._den)))
        self._den[key] = hit                   # the most recent last
        return hit

    def sums(self, num, den) -> tuple:
        """``|N(j mid)|``, ``|D(j mid)|``, ``sum j |n_j| numax^(j-1)`` and ``d`` likewise,
        ``sum |n_j| numax^j`` and ``d`` likewise (``np.polyval``'s numbers; the
        denominator's read only, kept by :meth:`den_part`)."""
        an, numax = np.abs(num), self.numax
        if self.finite:
            poly, at_abs = _horner, (lambda c: _abs_at_j(c, self.mid, self.x))
        else:
            poly, at_abs = np.polyval, (lambda c: np.abs(_at_j(c, self.mid)))
        dn1 = poly(np.polyder(an), numax) if an.size > 1 else np.zeros_like(numax)
        if self.finite and an.size == 1:
            # A constant numerator (the bearing's): its sums are the constant, exactly.
            n_abs, pn = _constant_abs(an[0], numax), _constant_abs(an[0], numax)
        else:
            n_abs, pn = at_abs(num), poly(an, numax)
        kept = self.den_part(den)
        d = kept.get("sums")
        if d is None:
            ad = np.abs(den)
            d = kept["sums"] = _frozen(at_abs(den), poly(np.polyder(ad), numax),
                                       poly(ad, numax))
        return n_abs, d[0], dn1, d[1], pn, d[2]


def _frozen(*arrays) -> tuple:
    """The arrays, read only (kept and shared: a caller that wrote into one would change
    another's numbers)."""
    for v in arrays:
        v.setflags(write=False)
    return arrays


def _interval_bounds(num, den, span: _Span):
    """Over ``nu in [nu_lo, nu_hi]`` (the intervals of ``span``): ``|N(j nu)|`` up,
    ``|D(j nu)|`` low, ``|N'|``, ``|D'|`` up (coefficient sums times the interval's largest
    ``|nu|``); and the sums they are made of (:meth:`_Span.sums`)."""
    sums = span.sums(num, den)
    n_abs, d_abs, dn1, dd1, pn, pd = sums
    n_up = span.hw * dn1
    n_up += n_abs                                      # |N| + hw dn1 (a sum commutes)
    n_up += 1e-12 * pn
    kept = span.den_part(den)
    d_low = kept.get("d_low")
    if d_low is None:
        d_low = d_abs - span.hw * dd1
        d_low -= 1e-12 * pd
        kept["d_low"], = _frozen(d_low)
    return n_up, d_low.copy(), dn1, dd1, sums          # (a caller lowers its copy further)


def _zoh_up(nu_lo, nu_hi, dt):
    """``|Z(nu)| = |1 - e^{-j nu T}| / |nu T| <= min(1, 2 / (|nu|_min T))``."""
    numin = np.where(nu_lo * nu_hi <= 0, 0.0, np.minimum(np.abs(nu_lo), np.abs(nu_hi)))
    return np.minimum(1.0, 2.0 / np.maximum(numin * dt, 1e-300))


def _grid_memo(g, key, make: Callable):
    """``make()`` once per grid ``g`` and ``key`` (what of the bound depends on the grid
    alone: every plant of a run is bounded on it)."""
    hit = g.memo.get(key)
    if hit is None:
        hit = g.memo[key] = make()
    return hit


def _a0_span(w_c, h, dt) -> tuple:
    om = w_c / dt
    hw = h / dt
    z = np.where(w_c == 0, 1.0, (1 - np.exp(-1j * w_c)) / np.where(w_c == 0, 1.0, 1j * w_c))
    x = om * om
    for v in (om, z, x):                               # shared by every plant: read only
        v.setflags(write=False)
    return om, hw, _Span(om - hw, om + hw), z, x


def _a0_cells(num, den, g, h, dt):
    """``A_0 = P(j Omega) Z`` at the grid points and its largest change over each cell."""
    om, hw, span, z, x = _grid_memo(g, ("a0", h, dt), lambda: _a0_span(g.om, h, dt))
    n_up, d_low, dn1, dd1, _ = _interval_bounds(num, den, span)
    if np.any(d_low <= 0):
        raise ParameterError("the plant's denominator is not bounded away from 0 on a "
                             "frequency cell: raise the grid")
    kept = span.den_part(den)
    if "a0" not in kept:                               # the denominator's part, kept
        kept["a0"] = _frozen(_at_j(den, om, x), d_low**2)
    d_at, d_low2 = kept["a0"]
    a0 = _at_j(num, om, x) / d_at * z
    dP = dn1 / d_low + n_up * dd1 / d_low2
    # |dZ/dw| <= 1/2 (Z = int_0^1 e^{-j w t} dt), |Z| <= 1.
    rho = hw * dP + (h / 2) * n_up / d_low
    return a0, rho * (1 + MODE_ROUNDING) + 1e-12 * np.abs(a0)


def _alias_spans(w_lo, w_hi, dt, K: int, w_max: float) -> list:
    """Per alias ``0 < |k| <= K``: its :class:`_Span`, ``|Z|`` bound and ``nu_min^2 -
    w_max^2`` (``None`` where ``nu_min <= w_max``: the band reaches the alias)."""
    out = []
    for k in [j for j in range(-K, K + 1) if j]:
        a_lo, a_hi = (w_lo + 2 * math.pi * k) / dt, (w_hi + 2 * math.pi * k) / dt
        numin = np.minimum(np.abs(a_lo), np.abs(a_hi))
        gap = None if np.any(numin <= w_max) else numin**2 - w_max**2
        zoh = _zoh_up(a_lo, a_hi, dt)
        for v in (zoh, gap):                           # shared by every plant: read only
            if v is not None:
                v.setflags(write=False)
        out.append((_Span(a_lo, a_hi), zoh, gap))
    return out


def _alias_eps(num, den, g, dt, p_abs: float, w_max: float, K: int, deviation=None):
    """``|eps| <= sum_{k != 0} sup |P(j nu_k) Z| |p| w_max^2 / (nu_k^2 - w_max^2)`` on the
    cells ``g.w`` of the grid ``g``; with ``deviation = (dn, dd)`` (absolute coefficient
    deviations) over every plant within them."""
    from liftedilc.parameter_box import _alias_tail

    dn, dd = _deviation(num, den, deviation)
    spans = _grid_memo(g, ("alias", dt, K, w_max), lambda: _alias_spans(*g.w, dt, K, w_max))
    out = np.zeros(g.w[0].size)
    for span, zoh, gap in spans:
        n_up, d_low, *_ = _interval_bounds(num, den, span)
        # + / - np.polyval of zeros (no deviation) is + / - 0: the same numbers without it.
        if np.any(dn):
            n_up += _horner(dn, span.numax) if span.finite else np.polyval(dn, span.numax)
        if np.any(dd):
            d_low -= _horner(dd, span.numax) if span.finite else np.polyval(dd, span.numax)
        if np.any(d_low <= 0) or gap is None:
            raise ParameterError("alias bound: the mode band reaches the sampling frequency")
        n_up /= d_low
        n_up *= zoh
        n_up *= p_abs
        n_up *= w_max**2
        n_up /= gap
        out += n_up
    nuK = (2 * K + 1) * math.pi / dt
    an, ad = np.abs(num) + dn, np.abs(den) + dd
    tail = _alias_tail(an, ad, float(abs(den[0]) - dd[0]), dt, K)
    return (out + tail * p_abs * w_max**2 / (nuK**2 - w_max**2)) * (1 + MODE_ROUNDING)


def _deviation(num, den, deviation):
    """``(dn, dd)`` padded to the plant's coefficient lengths (zeros: the plant itself)."""
    if deviation is None:
        return np.zeros(num.size), np.zeros(den.size)
    dn, dd = (np.abs(np.atleast_1d(np.asarray(x, float))) for x in deviation)
    if dn.size > num.size or dd.size != den.size or not (np.all(np.isfinite(dn))
                                                         and np.all(np.isfinite(dd))):
        raise ParameterError("deviation must be finite (dn, dd) no longer than the plant's "
                             f"(num, den) ({num.size}, {den.size}), got ({dn.size}, "
                             f"{dd.size})")
    return np.concatenate([np.zeros(num.size - dn.size), dn]), dd


def _relative_variation(num, den, deviation, g) -> np.ndarray:
    """``kappa >= |P_x(j Omega) / P(j Omega) - 1|`` over each frequency cell ``g.Om`` of the
    grid ``g`` and every plant ``P_x = N_x / D_x`` within the coefficient deviations of ``P =
    N / D``: ``(|N_x - N| |D| / |N| + |D_x - D|) / |D_x|``."""
    dn, dd = _deviation(num, den, deviation)
    span = _grid_memo(g, ("Om",), lambda: _Span(*g.Om))
    n_up, d_low, dn1, dd1, (n_abs, d_abs, _, _, pn, pd) = _interval_bounds(num, den, span)
    numax, hw = span.numax, span.hw
    n_low = n_abs - hw * dn1 - 1e-12 * pn
    d_up = d_abs + hw * dd1 + 1e-12 * pd
    poly = _horner if span.finite else np.polyval
    dN, dD = poly(dn, numax), poly(dd, numax)
    dx_low = d_low - dD
    with np.errstate(divide="ignore", invalid="ignore"):
        kap = np.where((dx_low > 0) & (n_low > 0),
                       (np.where(dN > 0, dN * d_up / n_low, 0.0) + dD) / dx_low, np.inf)
    return kap * (1 + MODE_ROUNDING)


# -----------------------------------------------------------------------------------------
# slow factors on the grid: centre values and their change over a cell
# -----------------------------------------------------------------------------------------
def _centre_radius(f: Factor, M: int) -> tuple[np.ndarray, np.ndarray]:
    """Values at ``w_i`` (of the kept taps) and ``rho >= |f(w) - v_i|`` on ``|w - w_i| <= h``:
    ``h |p'| + h^2/2 sum k^2 |c_k| + tail + FFT rounding``."""
    h = math.pi / M
    v, d = f.spectra(M)
    rnd = f.rounding(M)
    drnd = rnd * max(float(np.max(np.abs(f.offsets))), 1.0)
    rho = h * np.abs(d) + 0.5 * h * h * f.moment2 + f.tail + rnd + h * drnd
    return v, rho


@dataclass(frozen=True)
class ModeCondition:
    """The condition over every mode of a :class:`FlexibleMode` set at one loop.

    ``upper`` bounds ``sup_w |Q| |1 - z^-d g_theta L|`` over every mode of the set, every
    frequency and every ILC delay ``d``; ``holds``: ``upper < 1``. ``omega_peak``
    (rad/sample), ``delay`` and ``mode_cell`` (``f_n`` interval [Hz]) locate it;
    ``stability_margin`` is ``1 - sup Delta`` (> 0: every mode keeps the loop stable).

    Parameters
    ----------
    upper : float
        The rigorous bound.
    omega_peak : float
        Frequency of the bound [rad/sample].
    delay : int
        ILC delay [samples] at the bound.
    mode_cell : tuple of float
        The ``f_n`` cell [Hz] at the bound.
    stability_margin : float
        ``1 - sup Delta``.
    grid : int
        FFT grid size used.
    cells : int
        Number of ``f_n`` cells.
    seconds : float
        Wall time of the check.
    label : str, optional
        Names the loop in reports.
    cell_upper : ndarray, optional
        Per FFT cell ``|w - w_i| <= pi/grid``: the bound over the cell, every mode and
        every ILC delay.

    Examples
    --------
    Normally returned by :func:`mode_condition`; the verdict is ``upper < 1``:

    >>> from liftedilc.flexible_mode import ModeCondition
    >>> r = ModeCondition(0.93, 0.4, 0, (2000.0, 2002.0), 0.6, 2**14, 100, 0.1)
    >>> r.holds, r.to_dict()["mode_cell_hz"]
    (True, [2000.0, 2002.0])
    """

    upper: float
    omega_peak: float
    delay: int
    mode_cell: tuple
    stability_margin: float
    grid: int
    cells: int
    seconds: float
    label: str = ""
    #: Per FFT cell ``|w - w_i| <= pi/grid`` (``i = 0 .. grid/2``): the bound over the cell,
    #: every mode and every ILC delay.
    cell_upper: np.ndarray | None = None

    @property
    def holds(self) -> bool:
        return bool(self.upper < 1.0)

    def to_dict(self) -> dict:
        return {"holds": self.holds, "upper": self.upper, "omega_peak": self.omega_peak,
                "delay": self.delay, "mode_cell_hz": list(self.mode_cell),
                "stability_margin": self.stability_margin, "grid": self.grid,
                "cells": self.cells, "seconds": self.seconds, "label": self.label}


def _check_loop(num, den, T0, V0, loop_delay: int, dt: float) -> None:
    """``T_0 = P_d z^-delay V_0`` (a unity-feedback loop around this plant) at a few
    frequencies: a wiring check (wrong delay placement, another plant), not the proof."""
    w = np.array([0.003, 0.03, 0.3, 1.0, 2.5])
    p = _sampled_response(num.tobytes(), den.tobytes(), float(dt))
    t, v = (ct.frequency_response(s, w / dt).complex.ravel() for s in (T0, V0))
    err = np.abs(t - p * np.exp(-1j * w * loop_delay) * v)
    if np.any(err > LOOP_CHECK_RTOL * np.maximum(np.abs(t), 1e-3 * np.max(np.abs(t)))):
        i = int(np.argmax(err))
        raise ParameterError(
            f"the loop is not unity feedback around this plant with {loop_delay} sample(s) "
            f"of loop delay: |T_0 - P_d z^-d V_0| = {err[i]:.3g} at w = {w[i]:g} rad/sample")


@functools.lru_cache(maxsize=8)
def _sampled_response(num: bytes, den: bytes, dt: float) -> np.ndarray:
    """The ZOH sample of ``num/den`` at the frequencies of :func:`_check_loop` (kept: a
    plant is checked in the loops of each of its loop delays)."""
    Pd = ct.c2d(ct.ss(ct.tf(np.frombuffer(num), np.frombuffer(den))), dt, "zoh")
    w = np.array([0.003, 0.03, 0.3, 1.0, 2.5])
    out = ct.frequency_response(Pd, w / dt).complex.ravel()
    out.setflags(write=False)
    return out


def _anchor(loop_at: Callable, mode: FlexibleMode) -> None:
    """One member of the set, checked exactly: its loop must be stable."""
    T, _ = loop_at(mode.centre)
    A = np.asarray(ct.ss(T).A)
    rho = float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0
    if not rho < 1.0:
        raise UnstableLoopError(f"the loop with the mode {mode.centre} is unstable (pole "
                                f"radius {rho:.6g}): nothing is certified")


def _mode_boxes(mode: FlexibleMode, cell_hz: float):
    """``(f_lo, f_hi, u_lo, u_hi, v_lo, v_hi)`` of the ``f_n`` cells: ``u = 1/w_n^2``,
    ``v = zeta/w_n`` over the cell and every damping of the set."""
    f0, f1 = mode.band_hz
    n = max(1, int(math.ceil((f1 - f0) / as_positive(cell_hz, "cell_hz") - 1e-9)))
    fe = np.linspace(f0, f1, n + 1)
    out = []
    for a, b in zip(fe[:-1], fe[1:], strict=True):
        wa, wb = 2 * math.pi * a, 2 * math.pi * b
        out.append((a, b, 1 / wb**2, 1 / wa**2, mode.zeta_min / wb, mode.zeta_max / wa))
    return out


def _p_cells(mode: FlexibleMode, ratio: float) -> list:
    """Geometric cells ``[p_j, p_j+1]`` of ``|p|`` with ``p_j+1 / p_j <= ratio``."""
    pa, pb = sorted(abs(x) for x in mode.participation)
    if pa == 0:
        return [(0.0, pb)]        # one cell: its region is exact (:func:`_cell_region`)
    n = max(1, int(math.ceil(math.log(pb / pa) / math.log(ratio) - 1e-9)))
    e = np.geomspace(pa, pb, n + 1)
    e[0], e[-1] = pa, pb
    return list(zip(e[:-1], e[1:], strict=True))


def _cell_region(box, pcell, mode: FlexibleMode, Om_lo, Om_hi) -> _Region:
    """The region of ``x' = sign/eta`` over one ``f_n`` cell, one participation cell and
    each frequency cell.

    ``z = 1 - r^2 + 2 j zeta r`` with ``r = Omega / w_n`` in ``[r_lo, r_hi]`` (the frequency
    cell over the ``f_n`` cell) and ``zeta >= zeta_min``: every such ``z`` lies above the
    chord from ``z(r_hi)`` to ``z(r_lo)`` at ``zeta_min`` (``Im z = 2 zeta_min sqrt(1 - Re
    z)`` is concave in ``Re z``), between the verticals through its ends and below ``2
    zeta_max r_hi``. ``1/eta = z/p``: for one ``p`` that region scaled by ``1/p``; for a
    cell of ``|p|`` (``pcell``) its bounding box; for a cell ``(0, p]`` its cone. ``box``
    entries may be columns (one row per ``f_n`` cell): the arrays broadcast.
    """
    _, _, u0, u1, v0, v1 = box
    w_a, w_b = 1 / np.sqrt(u1), 1 / np.sqrt(u0)
    r_lo, r_hi = Om_lo / w_b, Om_hi / w_a
    z0 = mode.zeta_min
    xl, xr = 1 - r_hi**2, 1 - r_lo**2
    yl, yr = 2 * z0 * r_hi, 2 * z0 * r_lo
    yt = np.full_like(r_hi, np.inf) if math.isinf(mode.zeta_max) else 2 * mode.zeta_max * r_hi
    pa, pb = pcell
    sign = 1.0 if max(mode.participation) > 0 else -1.0
    if pa == 0:
        return _cone_region(xl, yl, xr, yr, pb, sign)
    if pa == pb:
        xl, xr, yl, yr, yt = xl / pa, xr / pa, yl / pa, yr / pa, yt / pa
    else:
        # Interval division (y >= 0): the bounding box of z/|p| over the interval.
        ya = np.minimum(yl, yr) / pb
        xl, xr = np.where(xl >= 0, xl / pb, xl / pa), np.where(xr >= 0, xr / pa, xr / pb)
        yl = yr = ya
        yt = yt / pa
    return _box_region(xl, yl, xr, yr, yt, sign)


def _cone_region(xl, yl, xr, yr, pb, sign: float) -> _Region:
    """A participation cell ``(0, pb]``: ``z/p`` for every ``p`` of it is exactly the union
    of the region scaled by ``lambda >= 1/pb``, which lies above the scaled chord (0 is below
    the chord's line: ``x_r y_l - x_l y_r = 2 zeta (r_hi - r_lo)(1 + r_hi r_lo) >= 0``) and
    between the rays from its ends along the region's extreme directions (vertical, or
    through the chord's end when it lies on the far side of the imaginary axis)."""
    a, b = (xl + 1j * yl) / pb, (xr + 1j * yr) / pb
    with np.errstate(invalid="ignore", divide="ignore"):
        dl = np.where(xl >= 0, 1j, a / np.abs(a))
        dr = np.where(xr >= 0, b / np.abs(b), 1j)
    if np.any(xr * yl - xl * yr < 0):     # never for a mode cell (the identity above)
        raise ParameterError("participation cell reaching 0: the chord's line passes "
                             "above 0 (rounding?): split the participation interval")
    return _cone(a, b, dl, dr, sign)


def _loop_part(region: _Region, bc) -> tuple:
    """``(region seen from c, dist(c, X), W, m = 1/dist, |beta_c|)``, ``c = -sign beta_c``:
    the loop's part of the bound over a region of ``x' = sign/eta``, the same for every ILC
    delay."""
    # 1/eta = sign x' (x' in the region); 1/(1/eta + beta) = sign / (x' - c), c = -sign beta.
    sign = region.sign
    babs = np.abs(bc)
    at = region.at(-sign * bc, c_abs=babs)     # |c| = |beta_c|: c is beta_c or its negative
    small = babs < 1e-300
    # W = max |w_c| = |beta| max |tau - 1/beta|, tau = 1/(1/eta + beta) = sign/(x' - c).
    if small.any():
        W = np.where(small, 1.0, babs * at.image_max(sign / np.where(small, 1.0, bc)))
    else:                                      # (np.where would keep every element)
        W = at.image_max(sign / bc)
        W *= babs
    dist = at.distance()
    with np.errstate(divide="ignore"):
        m = np.where(dist > 0, 1.0 / dist, np.inf)
    return at, dist, W, m, babs


def _delta_base(loop_part, rho_beta, rho_gamma) -> tuple:
    """``Delta = rho_beta m + rho_gamma W`` of a region and what of it every ILC delay
    shares (``Delta`` depends on the law only through the finiteness of ``Phi``)."""
    W, m = loop_part[2], loop_part[3]
    with np.errstate(invalid="ignore"):
        delta = rho_beta * m
        delta += rho_gamma * W
    return delta, np.isfinite(delta)


def _finish(loop_part, base, Ac, Bc, bc, rho_A, rho_B) -> tuple:
    """The cell's bound and ``Delta`` over a region from its loop part (``Phi``, ``W``,
    ``m``: module docs, step 5) and :func:`_delta_base`."""
    at, _, W, _, _ = loop_part
    delta, fin = base
    sign = at.region.sign
    kb = Bc * bc
    kabs = np.abs(kb)
    ksmall = kabs < 1e-300
    if ksmall.any():
        phi = np.where(ksmall, np.abs(Ac) + np.abs(Bc) * W, kabs * at.image_max(
            sign * (Ac + Bc) / np.where(ksmall, 1.0, kb)))
    else:                                      # (np.where would keep every element)
        phi = at.image_max(sign * (Ac + Bc) / kb)
        phi *= kabs
    # Anything not finite (c on the region, an overflow) is no proof.
    fin = fin & np.isfinite(phi)
    if not fin.all():
        delta = np.where(fin, delta, np.inf)
    with np.errstate(invalid="ignore"):
        x = np.abs(Bc) * delta
        x += rho_B
        x *= W
        x /= 1 - delta
        up = phi + rho_A
        up += x                                # phi + rho_A + (rho_B + |B_c| Delta) W/(1 - Delta)
    up *= 1 + MODE_ROUNDING
    up[~(delta < 1)] = np.inf
    return up, delta


#: Elements per evaluation block (``f_n`` cells as rows x near frequency cells, or a run of
#: frequency cells of the whole band): small enough for the arrays of one block to stay in
#: the cache (speed only; every block is a part of the same cover).
MODE_BLOCK = 2**13


@dataclass(frozen=True)
class _ModeGrid:
    """The frequency cells and the regions of every ``f_n`` and participation cell on one
    grid: the same for every loop (kept by :func:`_mode_grid`)."""

    om: np.ndarray
    w: tuple                 # (w_lo, w_hi), rad/sample
    Om: tuple                # (Omega_lo, Omega_hi), rad/s
    idx: np.ndarray          # the near frequency cells (the f_n cells there)
    boxes: list
    pcells: list
    whole: tuple
    blocks: tuple            # (region, sel, first f_n row or -1 for the whole band)
    #: What of the plant's part depends on the grid alone (:func:`_grid_memo`).
    memo: dict = field(default_factory=dict, compare=False, repr=False)


@functools.lru_cache(maxsize=4)
def _mode_grid(mode: FlexibleMode, M: int, dt: float, cell_hz: float, p_ratio: float,
               near_factor: float, block: int) -> _ModeGrid:
    """The grid, the cells and their regions (module docs, step 3): frequencies within
    ``near_factor`` of the band use the ``f_n`` cells, elsewhere one cell covers the band
    (either partition is a cover)."""
    h = math.pi / M
    om = 2 * math.pi * np.arange(M // 2 + 1) / M
    w_lo, w_hi = np.maximum(om - h, 0.0), np.minimum(om + h, math.pi)
    Om_lo, Om_hi = w_lo / dt, w_hi / dt
    near = (Om_hi >= 2 * math.pi * mode.band_hz[0] / near_factor) & (
        Om_lo <= 2 * math.pi * mode.band_hz[1] * near_factor)
    idx = np.flatnonzero(near)
    boxes = _mode_boxes(mode, cell_hz)
    pcells = _p_cells(mode, as_positive(p_ratio, "p_ratio"))
    whole = (mode.band_hz[0], mode.band_hz[1], boxes[-1][2], boxes[0][3], boxes[-1][4],
             boxes[0][5])
    blocks = [(_cell_region(whole, pc, mode, Om_lo[s], Om_hi[s]), s, -1) for pc in pcells
              for s in (slice(i, i + block) for i in range(0, om.size, block))]
    rows = max(1, block // max(idx.size, 1))
    for j0 in range(0, len(boxes) if idx.size else 0, rows):
        stack = tuple(np.array([b[k] for b in boxes[j0:j0 + rows]])[:, None]
                      for k in range(6))
        blocks += [(_cell_region(stack, pc, mode, Om_lo[idx], Om_hi[idx]), idx, j0)
                   for pc in pcells]
    return _ModeGrid(om, (w_lo, w_hi), (Om_lo, Om_hi), idx, boxes, pcells, whole,
                     tuple(blocks))


def _over_cells(g: _ModeGrid, run, track=(0,)) -> tuple[list, list]:
    """Per frequency cell, the elementwise max over every mode of the arrays ``run(region,
    sel)`` returns for the frequency cells ``sel`` (the ``f_n`` cells where near, one cell
    for the whole band elsewhere: either is a cover), and for each array of ``track`` the
    index of the ``f_n`` cell that gives its max (-1: the whole band). The ``f_n`` cells are
    evaluated in blocks, one row each."""
    out, sub, best = None, None, None
    for region, sel, j0 in g.blocks:
        r = run(region, sel)
        if j0 < 0:
            if out is None:
                out = [np.full(g.om.size, -np.inf) for _ in r]
            for x, y in zip(out, r, strict=True):
                x[sel] = np.maximum(x[sel], y)
            continue
        j = [j0 + np.argmax(r[k], axis=0) for k in track]
        r = [x.max(axis=0) for x in r]
        if sub is None:
            sub, best = r, j
            continue
        best = [np.where(r[k] > sub[k], jk, b) for k, jk, b in zip(track, j, best,
                                                                    strict=True)]
        sub = [np.maximum(x, y) for x, y in zip(sub, r, strict=True)]
    cell_of = [np.full(g.om.size, -1) for _ in track]
    if sub is not None:
        for x, y in zip(out, sub, strict=True):
            x[g.idx] = y
        for x, y in zip(cell_of, best, strict=True):
            x[g.idx] = y
    return out, cell_of


def _checked(plant, loop_at, mode, dt, loop_delay, grid) -> tuple:
    """The arguments of :func:`mode_condition` and :func:`mode_loop_bounds`, checked: ``(dt,
    loop_delay, grid, (num, den), (T_0, V_0))`` with the loop's wiring and anchor verified."""
    dt = as_positive(dt, "dt")
    loop_delay = as_int(loop_delay, "loop_delay", minimum=0)
    M = as_int(grid, "grid", minimum=16)
    if M & (M - 1):
        raise ParameterError(f"grid must be a power of two, got {M}")
    if not isinstance(mode, FlexibleMode):
        raise ParameterError(f"mode must be a FlexibleMode, got {type(mode).__name__}")
    num, den = _rational(plant)
    if 2 * math.pi * mode.band_hz[1] * dt >= math.pi / 2:
        raise ParameterError(f"the mode band {mode.band_hz} Hz reaches a quarter of the "
                             "sampling frequency: the alias bound needs it well below")
    T0, V0 = loop_at(None)
    _check_loop(num, den, T0, V0, loop_delay, dt)
    _anchor(loop_at, mode)
    return dt, loop_delay, M, (num, den), (T0, V0)


#: Plants whose loop-independent parts were computed last (a bearing's point is proven with
#: and without its loop delay: the same plant, another loop).
_PLANT_MEMO: dict = {}
#: (A vertex's plant is proven at each loop delay with the loops of the cells' new vertices
#: and a cell's centre plant in between: 16 keep it, at about 1.3 MB each.)
_PLANT_MEMO_SIZE = 16


def _plant_part(num, den, mode: FlexibleMode, g: _ModeGrid, M: int, dt: float, aliases,
                deviation=None) -> dict:
    """The plant's part of the bound on the grid ``g`` (no loop in it): ``A_0`` and its
    radius, the aliases ``eps`` and, with a ``deviation``, ``kappa`` and the rigid
    members' variation (each computed once per plant, kept for the next loop around it)."""
    key = (num.tobytes(), den.tobytes(), None if deviation is None else tuple(
        np.asarray(x, float).tobytes() for x in deviation), M, dt, mode, int(aliases))
    hit = _PLANT_MEMO.get(key)
    if hit is not None:
        return hit
    a0, rho_a0 = _a0_cells(num, den, g, math.pi / M, dt)
    hit = {"a0": a0, "rho_a0": rho_a0,
           "eps": _alias_eps(num, den, g, dt, max(abs(x) for x in mode.participation),
                             2 * math.pi * mode.band_hz[1],
                             as_int(aliases, "aliases", minimum=1), deviation)}
    if deviation is not None:
        from liftedilc.parameter_box import deviation_variation

        hit["kappa"] = _relative_variation(num, den, deviation, g)
        hit["a"] = deviation_variation(num, den, deviation, dt=dt, M=M)
    if len(_PLANT_MEMO) >= _PLANT_MEMO_SIZE:
        _PLANT_MEMO.pop(next(iter(_PLANT_MEMO)))
    _PLANT_MEMO[key] = hit
    return hit


def _mode_setup(num, den, vf: Factor, mode: FlexibleMode, M: int, dt: float, cell_hz,
                p_ratio, aliases, deviation=None) -> tuple:
    """The grid with its cells (:func:`_mode_grid`), the plant's part (:func:`_plant_part`)
    and ``beta_c``, ``rho_beta``, ``rho_gamma`` (module docs, steps 1, 2 and 5) of the loop
    whose setpoint-to-plant-input map is ``vf``."""
    g = _mode_grid(mode, M, dt, float(as_positive(cell_hz, "cell_hz")), float(p_ratio),
                   MODE_NEAR, MODE_BLOCK)
    pp = _plant_part(num, den, mode, g, M, dt, aliases, deviation)
    a0, rho_a0 = pp["a0"], pp["rho_a0"]
    v_c, rho_v = _centre_radius(vf, M)
    beta_c = v_c * a0
    rho_beta = np.abs(v_c) * rho_a0 + rho_v * (np.abs(a0) + rho_a0)
    rho_gamma = (np.abs(v_c) + rho_v) * pp["eps"]
    return g, pp, beta_c, rho_beta, rho_gamma


#: The law's part of the bound, ``Q (1 - z^{r-d} L)`` on the grid with its radius, and ``Q
#: z^{r-d} L`` (no loop in them): kept for the next loop proven with the same law.
_LAW_MEMO: dict = {}


def _law_part(qf: Factor, lf: Factor, r: int, d: int, M: int) -> tuple:
    key = tuple((x.c.tobytes(), x.lead, x.tail) for x in (qf, lf)) + (r, d, M)
    if key not in _LAW_MEMO:
        if len(_LAW_MEMO) >= 8:
            _LAW_MEMO.pop(next(iter(_LAW_MEMO)))
        qc = multiply(qf, Factor(lf.c, lf.lead + r, lf.tail).delayed(d))   # Q z^(r - d) L
        _LAW_MEMO[key] = (qc, _centre_radius(_subtract(qf, qc), M))
    return _LAW_MEMO[key]


def mode_condition(plant, loop_at: Callable, Q, L, mode: FlexibleMode, *, dt: float,
                   loop_delay: int = 0, ilc_delay: int = 0, grid: int = MODE_GRID,
                   cell_hz: float = MODE_CELL_HZ, p_ratio: float = MODE_P_RATIO,
                   aliases: int = MODE_ALIASES, shift: int | None = None,
                   label: str = "") -> ModeCondition:
    r"""Bound ``sup_w |Q| |1 - z^-d g_theta L|`` over **every** mode of ``mode`` (module docs).

    Parameters
    ----------
    plant : continuous SISO system or ``(num, den)``
        The rigid plant from the held (ZOH) input to the measured output, strictly proper,
        no pole on the imaginary axis (open-loop unstable is fine).
    loop_at : callable
        ``loop_at(None)``: the rigid loop ``(T_0, V_0)`` (discrete, exact, stable): setpoint
        to measured output and setpoint to controller output of the unity-feedback loop
        ``v = K (rho - y)``, the plant input being ``z^-loop_delay v``. ``loop_at((f_n,
        zeta, p))``: the exact loop with that mode (only the set's centre is asked for: the
        stability anchor). The controller must have no pole on the unit circle.
    Q, L :
        As :func:`~liftedilc.robust.robust_condition` takes them (``Q`` a number, FIR or
        stable system; ``L`` FIR ``(taps, lead)``).
    mode : FlexibleMode
        The set of modes.
    dt : float
        Sample time [s]; keyword-only.
    loop_delay : int
        Samples between the controller output and the plant input.
    ilc_delay : int
        Unknown ILC input delay ``0 .. ilc_delay`` samples (every one checked).
    shift : int, optional
        The lifted plant's shift ``r`` (``g = z^r T``). Default: the rigid loop's relative
        degree, as :func:`~liftedilc.robust.robust_condition` shifts a nominal plant; a loop
        that is a *member* of a larger model keeps the nominal plant's shift (its extra
        delay stays), so pass that.
    grid, cell_hz, p_ratio, aliases
        FFT grid (doubled until it holds every factor's taps), ``f_n`` cell width [Hz],
        largest ratio of a participation cell's ends (an interval of ``p`` is split
        geometrically) and alias terms bounded one by one.

    Returns
    -------
    ModeCondition

    Raises
    ------
    UnstableLoopError
        When the anchor loop is unstable, or ``Delta >= 1`` somewhere: no proof that every
        mode keeps the loop stable (the frequency and ``f_n`` cell are named).
    ParameterError
        When the loop is not unity feedback around ``plant`` (checked at a few frequencies),
        the plant is not strictly proper or has an imaginary-axis pole, the band reaches a
        quarter of the sampling frequency, ``grid`` is not a power of two, or ``mode`` is
        not a FlexibleMode.

    Examples
    --------
    ``P = w_0/(s + w_0)`` under unity feedback with gain 2, a mode anywhere in 2.0-2.2 kHz
    (``zeta >= 0.05``, ``p = 0.1``), P-type ``L = 0.3``: the condition fails, and the bound
    is tight (exact loops swept over 21 x 6 modes on 49 000 frequencies reach 1.0547 at
    ``f_n = 2`` kHz, ``zeta = 0.05``, near 200 Hz):

    >>> import control as ct, numpy as np
    >>> from liftedilc.flexible_mode import FlexibleMode, mode_condition
    >>> w0, dt = 2 * np.pi * 300.0, 1e-5
    >>> def loop_at(m):
    ...     P = ct.tf([w0], [1, w0])
    ...     if m is not None:
    ...         wn = 2 * np.pi * m[0]
    ...         P = P * ct.tf([1, 2 * m[1] * wn, (1 + m[2]) * wn**2],
    ...                       [1, 2 * m[1] * wn, wn**2])
    ...     Pd = ct.c2d(ct.ss(P), dt)
    ...     return ct.feedback(2 * Pd, 1), ct.feedback(2, Pd)
    >>> res = mode_condition(ct.tf([w0], [1, w0]), loop_at, 1.0, ([0.3], 0),
    ...                      FlexibleMode((2000.0, 2200.0), 0.05, (0.1, 0.1)), dt=dt,
    ...                      grid=2**14)
    >>> res.holds, round(res.upper, 3), res.mode_cell
    (False, 1.055, (2002.0, 2004.0))
    """
    t0 = time.perf_counter()
    ilc_delay = as_int(ilc_delay, "ilc_delay", minimum=0)
    dt, loop_delay, M, (num, den), (T0, V0) = _checked(plant, loop_at, mode, dt, loop_delay,
                                                       grid)
    r = _shifted(T0, None, dt)[1] if shift is None else as_int(shift, "shift", minimum=0)
    tf, vf = factor(T0), factor(V0).delayed(loop_delay)
    S0 = one_minus(tf)
    qf, lf = factor(Q, dt=dt), factor(L, dt=dt)
    # The grid holds every factor's taps (a longer impulse response asks a finer grid).
    n = max(x.c.size for x in (tf, vf, qf, lf)) + qf.c.size + lf.c.size + r + ilc_delay
    while M < n:
        M *= 2
    g, _, beta_c, rho_beta, rho_gamma = _mode_setup(num, den, vf, mode, M, dt, cell_hz,
                                                    p_ratio, aliases)
    parts, products = [], {}
    for d in range(ilc_delay + 1):
        qc, a_part = _law_part(qf, lf, r, d, M)
        # Q z^(r-d) L S_0: a delay moves only the lead (the taps and the tail of a product
        # do not depend on the leads), so the convolution of one delay serves the others.
        key = (qc.c.tobytes(), qc.tail)
        if key not in products:
            products[key] = multiply(qc, S0)
        qs = products[key]
        parts.append((a_part, _centre_radius(Factor(qs.c, qc.lead + S0.lead, qs.tail), M)))

    def run(region, sel):
        # The loop's part once per region, then every ILC delay's (up, delta).
        bc = beta_c[sel]
        lp = _loop_part(region, bc)
        base = _delta_base(lp, rho_beta[sel], rho_gamma[sel])
        return [x for (A_c, rho_A), (B_c, rho_B) in parts for x in _finish(
            lp, base, A_c[sel], B_c[sel], bc, rho_A[sel], rho_B[sel])]
    out, cells = _over_cells(g, run, track=tuple(range(0, 2 * len(parts), 2)))
    best = (-math.inf, 0.0, 0, mode.band_hz)
    dmax, total = 0.0, np.full(g.om.size, -math.inf)
    for d in range(ilc_delay + 1):
        (up, delta), cell_of = out[2 * d:2 * d + 2], cells[d]
        if np.any(delta >= 1):
            i = int(np.argmax(delta))
            raise UnstableLoopError(
                f"{label or 'mode set'}: no proof that every mode of {mode.band_hz} Hz keeps "
                f"the loop stable (Delta reaches {delta[i]:.4g} near "
                f"{g.om[i] / (2 * math.pi * dt):.6g} Hz, ILC delay {d}): 1 + L_o may vanish")
        i = int(np.argmax(up))
        dmax, total = max(dmax, float(delta.max())), np.maximum(total, up)
        if up[i] > best[0]:
            cell = g.whole if cell_of[i] < 0 else g.boxes[cell_of[i]]
            best = (float(up[i]), float(g.om[i]), d, (float(cell[0]), float(cell[1])))
    return ModeCondition(best[0], best[1], best[2], best[3], 1.0 - dmax, M, len(g.boxes),
                         time.perf_counter() - t0, label, total)


def _gain(region: _Region, bc, rho_beta, rho_gamma):
    """``W/(1 - Delta)`` (bounds ``|w|``), ``Delta``, ``max |eta|`` and ``(|beta_c| m +
    Delta)/(1 - Delta)`` (bounds ``|1 - w|``: ``w = w_c/(1 + delta)``, ``|1 - w_c| =
    |beta_c| / |1/eta + beta_c|``) over a region."""
    _, dist, W, m, babs = _loop_part(region, bc)
    r = 1 + MODE_ROUNDING
    eta = region.memo.get("eta_upper")
    if eta is None:                            # the region's alone: kept with it
        d0 = region.distance_from_zero()
        with np.errstate(divide="ignore"):
            eta = region.memo["eta_upper"] = np.where(d0 > 0, 1.0 / d0, np.inf) * r
        eta.setflags(write=False)
    with np.errstate(invalid="ignore"):
        delta = rho_beta * m + rho_gamma * W
        delta = np.where(np.isfinite(delta), delta, np.inf)
        ok = delta < 1
        one = 1 - delta
        wbar = np.where(ok, W / one, np.inf)
        ubar = np.where(ok, (np.minimum(babs * m, 1 + W) + delta) / one, np.inf)
    return wbar * r, delta, eta, ubar * r


@dataclass(frozen=True)
class ModeLoopBounds:
    """Per FFT cell, over every mode of a set and every plant of a parameter cell:
    ``w_upper >= |S_theta / S_c|`` (also ``|V_theta / V_c|``: the moded members' sensitivity
    and setpoint-to-plant-input map against the rigid centre loop's), ``eta_upper >=
    |eta|`` (``eta = p H``) and ``one_minus_w_upper >= |1 - S_theta / S_c|`` (so ``|T_theta
    - T_c| <= |S_c|`` times it); ``stability_margin = 1 - sup Delta > 0`` proves every
    member stable (:func:`mode_loop_bounds`).

    Parameters
    ----------
    w_upper, eta_upper, one_minus_w_upper : ndarray, shape (grid/2 + 1,)
        The bounds per FFT cell ``|w - w_i| <= pi/grid``.
    stability_margin : float
        ``1 - sup Delta``.
    grid : int
        FFT grid size.
    seconds : float
        Wall time.
    label : str, optional
        Names the cell in reports.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.flexible_mode import ModeLoopBounds
    >>> b = ModeLoopBounds(np.ones(3), np.ones(3), np.ones(3), 0.4, 4, 0.01)
    >>> b.stability_margin > 0
    True
    """

    w_upper: np.ndarray
    eta_upper: np.ndarray
    one_minus_w_upper: np.ndarray
    stability_margin: float
    grid: int
    seconds: float
    label: str = ""


def mode_loop_bounds(plant, loop_at: Callable, mode: FlexibleMode, *, dt: float,
                     loop_delay: int = 0, deviation=None, grid: int = MODE_GRID,
                     cell_hz: float = MODE_CELL_HZ,
                     p_ratio: float = MODE_P_RATIO, aliases: int = MODE_ALIASES,
                     label: str = "") -> ModeLoopBounds:
    r"""Bound the moded loop's ``|S_theta|``, ``|V_theta|`` and ``|eta|`` over every mode of
    ``mode`` **and** every plant of a parameter cell around ``plant``.

    A member ``x`` of the cell is ``P_x`` (continuous, coefficients within ``deviation`` of
    ``plant``'s) in the loop of the centre's controller; with the mode, ``1 + L^{x,theta}
    = (1 + L_c)(1 + beta_c (1 + kappa) eta + gamma + nu)`` (module docs, step 2, with
    ``beta_c`` of the centre): ``|kappa| <= sup |P_x / P - 1|`` at the frequency,
    ``gamma`` the aliases over every member, and ``|nu| <= rigid = |V_c| a`` the rigid
    members' ``|(L_x - L_c) S_c|`` (``a`` of
    :func:`liftedilc.parameter_box.deviation_variation`). So
    ``w = S_theta / S_c = 1 / (1 + ...)`` obeys ``|w| <= W / (1 - Delta)`` with ``Delta =
    (rho_beta + (|beta_c| + rho_beta) kappa) m + (rho_gamma + rigid) W`` (``W``, ``m`` over
    the regions of step 3), and ``sup Delta < 1`` with the set's centre mode at the centre
    plant checked exactly (``loop_at(mode.centre)``) proves every member stable: the set is
    connected and no open-loop pole reaches the unit circle (``|D_x| > 0`` on every
    frequency cell is part of the bound).

    Parameters
    ----------
    plant : continuous SISO system or ``(num, den)``
        The cell's centre plant (held input to measured output, with the sensor gain).
    loop_at : callable
        As :func:`mode_condition`: the centre's rigid loop ``(T_c, V_c)`` for ``None``, the
        exact moded loop for ``mode.centre``.
    mode : FlexibleMode
        The set of modes.
    dt : float
        Sample time [s]; keyword-only.
    loop_delay : int, optional
        Samples between the controller output and the plant input.
    deviation : (dn, dd), optional
        Absolute deviations of the members' numerator and denominator coefficients from
        ``plant``'s (highest power first; default none: the centre plant only).
    grid, cell_hz, p_ratio, aliases
        As :func:`mode_condition` (here the grid is not enlarged: the arrays are on it).

    Returns
    -------
    ModeLoopBounds

    Raises
    ------
    UnstableLoopError
        When the centre's moded loop is unstable or ``Delta >= 1`` somewhere (no proof that
        every member is stable; the frequency is named).
    ParameterError
        As :func:`mode_condition`; also when the loop's taps do not fit the grid, or the
        deviation is too large for the bound (split the cell).

    Examples
    --------
    The loop of :func:`mode_condition`'s example, gains 1.9 .. 2.1 around 2 (a deviation
    of ``0.1 w_0`` in the numerator): ``|S_theta / S_c|`` of every member stays below the
    bound on a sweep of exact loops at the grid points:

    >>> import control as ct, numpy as np
    >>> from liftedilc.flexible_mode import FlexibleMode, mode_loop_bounds
    >>> w0, dt = 2 * np.pi * 300.0, 1e-5
    >>> def loop(k, m):
    ...     P = k * ct.tf([w0], [1, w0])
    ...     if m is not None:
    ...         wn = 2 * np.pi * m[0]
    ...         P = P * ct.tf([1, 2 * m[1] * wn, (1 + m[2]) * wn**2],
    ...                       [1, 2 * m[1] * wn, wn**2])
    ...     Pd = ct.c2d(ct.ss(P), dt)
    ...     return ct.feedback(Pd, 1), ct.feedback(1, Pd)
    >>> mode = FlexibleMode((2000.0, 2200.0), 0.05, (0.1, 0.1))
    >>> b = mode_loop_bounds(ct.tf([2 * w0], [1, w0]), lambda m: loop(2.0, m), mode,
    ...                      dt=dt, deviation=([0.1 * w0], [0.0, 0.0]), grid=2**14)
    >>> z = np.exp(2j * np.pi * np.arange(2**13 + 1) / 2**14)
    >>> S_c = 1 - loop(2.0, None)[0](z)
    >>> S = [1 - loop(k, (f, 0.05, 0.1))[0](z) for k in (1.9, 2.1) for f in (2000.0, 2100.0)]
    >>> bool(all(np.all(np.abs(x / S_c) <= b.w_upper) for x in S))
    True
    """
    t0 = time.perf_counter()
    dt, loop_delay, M, (num, den), (T0, V0) = _checked(plant, loop_at, mode, dt, loop_delay,
                                                       grid)
    vf = factor(V0).delayed(loop_delay)
    if vf.c.size > M // 2:
        raise ParameterError(f"the loop has {vf.c.size} taps: raise the grid above {M}")
    g, pp, beta_c, rho_beta, rho_gamma = _mode_setup(num, den, vf, mode, M, dt, cell_hz,
                                                     p_ratio, aliases, deviation)
    om = g.om
    if deviation is not None:
        from liftedilc.parameter_box import magnitude_cells

        rigid, kappa = magnitude_cells(vf, M) * pp["a"], pp["kappa"]
    else:
        rigid, kappa = np.zeros(om.size), _relative_variation(num, den, None, g)
    rb = rho_beta + (np.abs(beta_c) + rho_beta) * kappa
    rg = rho_gamma + rigid
    (wbar, delta, eta, ubar), _ = _over_cells(
        g, lambda region, sel: _gain(region, beta_c[sel], rb[sel], rg[sel]))
    if np.any(delta >= 1):
        i = int(np.argmax(delta))
        raise UnstableLoopError(
            f"{label or 'cell'}: no proof that every mode of {mode.band_hz} Hz keeps every "
            f"member's loop stable (Delta reaches {delta[i]:.4g} near "
            f"{om[i] / (2 * math.pi * dt):.6g} Hz): 1 + L may vanish; split the cell")
    return ModeLoopBounds(wbar, eta, ubar, 1.0 - float(delta.max()), M,
                          time.perf_counter() - t0, label)


__all__ = ["MODE_GRID", "MODE_CELL_HZ", "MODE_NEAR", "MODE_P_RATIO", "MODE_ALIASES",
           "MODE_ROUNDING", "MODE_BLOCK", "LOOP_CHECK_RTOL", "FlexibleMode", "ModeCondition",
           "region_image_max",
           "region_distance", "cone_image_max", "cone_distance", "mode_condition",
           "ModeLoopBounds", "mode_loop_bounds", "ModeLoop"]
