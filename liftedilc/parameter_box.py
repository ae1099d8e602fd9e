r"""Continuous parameter boxes, proven as a whole: a rigorous cover of every cell.

A physical parameter (a mass, a resistance, a sensor gain) is an interval, not a sample. A
box of such parameters is split into cells; each cell is covered by its **centre loop**
(checked exactly by :func:`liftedilc.robust.robust_condition`) and an **additive disk**
``|g_theta - g_c| <= r(w)`` that holds for *every* parameter value of the cell and every
frequency of each FFT cell. Two steps, both rigorous (``docs/theory/parameter-boxes.md``):

1. **The sampled plant over a cell** (:func:`zoh_variation`). The continuous plant is
   ``P(s; theta) = N(s; theta) / D(s; theta)`` with coefficients *multilinear* in the
   parameters (affine in each one: true of masses, resistances, inductances, stiffnesses
   entering a rational model, and of their products), so each coefficient's range over a
   box is attained at its vertices. Its ZOH sample is the alias sum (Poisson summation;
   valid for unstable ``P`` too, by analytic continuation, since the terms decay like
   ``|nu|^-2`` or faster)

   .. math:: P_d(e^{j\omega}) = \sum_{k \in \mathbb Z} P(j\nu_k)\,
             \frac{1 - e^{-j\omega}}{j \nu_k T}, \qquad \nu_k = \frac{\omega + 2\pi k}{T},

   and every term is bounded on the (frequency cell) x (parameter cell) by interval
   evaluation of ``N`` and ``D`` (coefficient ranges, derivative bounds across the
   frequency cell); the aliases beyond ``K`` by an integral of their ``|nu|^-(n - m + 1)``
   decay. Result: ``a(w) >= |P_d(theta) - P_d(theta_c)|`` on each FFT cell.
2. **The loop over a cell** (:func:`loop_cover`). With open loop ``L = k P_d K`` (sensor
   gain ``k``), centre ``L_c``, ``S_c = 1/(1 + L_c)``, ``T_c = L_c S_c`` (the ILC plant:
   setpoint to measured output) and ``V_c = K S_c`` (setpoint to plant input), every
   member of the cell has ``L = L_c + dL`` with ``|dL S_c| <= beta = delta_k |T_c| + k_c
   (1 + delta_k) |V_c| a`` (``delta_k``: the sensor cell's half-width over ``k_c``), and an
   unmodelled lag ``|Delta| <= w`` adds ``(|T_c| + beta) w``. Exactly ``T - T_c = dL S_c^2
   / (1 + dL S_c)``, so ``|T - T_c| <= |S_c| beta / (1 - beta)`` wherever ``beta < 1``. And
   ``sup beta < 1`` proves that every member of the cell is stable: ``1 + L = (1 + L_c)(1 +
   dL S_c)`` cannot vanish on the unit circle while the parameters move from the centre
   (whose poles are checked), and no open-loop pole reaches the circle (``D(j nu) != 0``
   is part of step 1's bound).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import control as ct
import numpy as np

from liftedilc.errors import ParameterError, UnstableLoopError
from liftedilc.robust_factors import cell_bounds as _factor_cells
from liftedilc.robust_factors import factor, one_minus
from liftedilc.uncertainty import MultiplicativeWeight

#: Alias terms ``|k| <= ALIAS_TERMS`` bounded one by one (the rest by their decay).
ALIAS_TERMS = 4

#: Relative allowance for the rounding of the polynomial evaluations (times the sum of
#: the terms' magnitudes).
BOX_ROUNDING = 1e-12

#: FFT grid of the cell covers (cells of ``1/(M dt)`` Hz).
BOX_GRID = 2**14

#: A frequency cell whose derivative term exceeds this fraction of ``|D_c|`` is split
#: into ``REFINE_SUBCELLS`` sub-cells (the low band, where a cell is wide relative to its
#: frequency); the bound is the largest over the sub-cells.
CRUDE_FRACTION = 0.01
REFINE_SUBCELLS = 32


@dataclass(frozen=True)
class RationalFamily:
    """``P(s; theta) = N(s; theta) / D(s; theta)``, coefficients multilinear in ``theta``.

    ``coefficients(theta) -> (num, den)``: polynomial coefficients in ``s``, highest power
    first, ``deg num < deg den``. Multilinearity (affine in each parameter separately) is
    the caller's statement: the coefficient ranges over a box are taken at its vertices.

    Parameters
    ----------
    coefficients : callable
        ``coefficients(theta) -> (num, den)``, ``theta`` a float array of the parameters;
        polynomial coefficients in ``s`` (``s`` in rad/s), highest power first.
    names : tuple of str
        The parameters' names, in the order of ``theta``.

    Examples
    --------
    ``P = 1/(tau s + 1)`` with ``tau`` in ``[0.9, 1.1]`` ms, sampled at 0.1 ms: the
    largest distance ``|P_d(tau) - P_d(tau_c)|`` from the centre ``tau_c = 1`` ms over the
    interval is about 0.053 (near ``w tau = 1``); the bound over every frequency cell stays
    close to it.

    >>> import numpy as np
    >>> from liftedilc.parameter_box import RationalFamily, zoh_variation
    >>> fam = RationalFamily(lambda th: ([1.0], [1e-3 * th[0], 1.0]), ("tau",))
    >>> a = zoh_variation(fam, (0.9,), (1.1,), dt=1e-4, M=2**10)
    >>> round(float(a.max()), 3)
    0.062
    """

    coefficients: Callable
    names: tuple

    def at(self, theta) -> tuple[np.ndarray, np.ndarray]:
        num, den = self.coefficients(np.asarray(theta, dtype=float))
        return np.atleast_1d(np.asarray(num, float)), np.atleast_1d(np.asarray(den, float))


def _ranges(family: RationalFamily, lo, hi):
    """Centre coefficients, max deviation from them, max |coefficient| (all vertices)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c = 0.5 * (lo + hi)
    nc, dc = family.at(c)
    dn, dd = np.zeros(nc.size), np.zeros(dc.size)
    an, ad, lead = np.abs(nc), np.abs(dc), []
    for v in itertools.product(*zip(lo, hi, strict=True)):
        n, d = family.at(v)
        if n.size != nc.size or d.size != dc.size:
            raise ParameterError("the family's polynomial degrees change over the box")
        dn, dd = np.maximum(dn, np.abs(n - nc)), np.maximum(dd, np.abs(d - dc))
        an, ad = np.maximum(an, np.abs(n)), np.maximum(ad, np.abs(d))
        lead.append(d[0])
    if min(lead) * max(lead) <= 0:
        raise ParameterError("the leading denominator coefficient changes sign over the box")
    if ad[-1] == 0.0:
        # D(0) = 0 at every vertex: the cover bounds the absolute variation |P_d(theta) -
        # P_d(theta_c)|, which grows like 1/w at DC for a plant with an integrator (no
        # splitting of the box helps); a relative cover would be needed there.
        raise ParameterError(
            "every plant of the box has a pole at s = 0 (the denominator's constant "
            "coefficient is 0): the box cover bounds the plant's absolute variation, which "
            "is unbounded at DC for an integrating plant; not supported (state the "
            "integrator's plants as sampled [uncertainty] members, which are not a proof "
            "between them)")
    return c, (nc, dc), (dn, dd), (an, ad), min(abs(x) for x in lead)


def _at_j(coef: np.ndarray, nu: np.ndarray, x: np.ndarray | None = None) -> np.ndarray:
    """``p(j nu)`` (coefficients highest power first) as two real Horner sums in ``nu^2``
    (``x``, if given), the even and the odd powers (a third of a complex Horner sum's work;
    its rounding is within the ``BOX_ROUNDING`` allowance of ``sum |c_j| nu^j`` as well)."""
    c = np.asarray(coef, float)
    pw = np.arange(c.size - 1, -1, -1)
    s = c * np.where(pw % 4 < 2, 1.0, -1.0)                # j^p = 1, j, -1, -j
    x = nu * nu if x is None else x
    return np.polyval(s[pw % 2 == 0], x) + 1j * (nu * np.polyval(s[pw % 2 == 1], x))


def _horner(coef: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``np.polyval(coef, x)`` bit for bit at a finite ``x``, with fewer passes.

    ``np.polyval`` starts from ``y = 0`` and forms ``y * x + c_j`` for every coefficient: its
    first step gives ``c_0`` exactly (a finite ``x``), so starting at ``c_0 x + c_1`` and
    updating in place is the same sequence of roundings. A leading zero (whose sign the
    first step may change) and the constants take ``np.polyval`` itself.
    """
    c = np.asarray(coef, float)
    if c.size < 2 or c[0] == 0:
        return np.polyval(c, x)
    y = c[0] * x
    y += c[1]
    for v in c[2:]:
        y *= x
        y += v
    return y


def _abs_at_j(coef: np.ndarray, nu: np.ndarray, x: np.ndarray | None = None) -> np.ndarray:
    """``np.abs(_at_j(coef, nu))`` bit for bit (``x = nu * nu`` if given), at a finite
    ``nu``: the same even and odd Horner sums written into one complex array (no complex
    products: ``E + 1j (nu O)`` is ``E + j (nu O)`` exactly, up to the sign of a zero part,
    which ``abs`` ignores), and numpy's complex ``abs`` of it."""
    c = np.asarray(coef, float)
    pw = np.arange(c.size - 1, -1, -1)
    s = c * np.where(pw % 4 < 2, 1.0, -1.0)                # j^p = 1, j, -1, -j
    x = nu * nu if x is None else x
    even, odd = s[pw % 2 == 0], s[pw % 2 == 1]
    z = np.empty(np.shape(x), complex)
    z.real = _horner(even, x) if even.size else 0.0
    z.imag = nu * _horner(odd, x) if odd.size else 0.0
    return np.abs(z)


def _constant_abs(c: float, x: np.ndarray) -> np.ndarray:
    """``|c|`` at every point of ``x``: what :func:`_abs_at_j` and :func:`_horner` give for
    the constant polynomial ``[c]`` at finite points, bit for bit (``np.polyval``'s ``0 x +
    c`` is ``c`` at a finite ``x >= 0``, and ``|c + 0j| = hypot(c, 0) = |c|`` exactly;
    the ``+0`` of ``c = 0`` is ``|c|``'s too), without their passes over the array."""
    return np.full(np.shape(x), abs(float(c)))


def _poly_abs_sum(coef_abs: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """``sum_j |c_j| nu^j`` (coefficients highest power first) at ``nu >= 0`` (finite)."""
    return _horner(coef_abs, nu)


def _dpoly_abs_sum(coef_abs: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """``sum_j j |c_j| nu^(j-1)``: bounds ``|d/dnu p(j nu)|``."""
    return _horner(np.polyder(coef_abs), nu) if coef_abs.size > 1 else np.zeros_like(nu)


class _AliasCells:
    """The frequency intervals ``nu = (w + 2 pi k) / dt`` of cells ``[w_lo, w_hi]`` for every
    alias ``|k| <= aliases`` and what of the bounds depends on them alone (no plant):
    ``(k, numax, numin, mid, hw, mid^2, |Z| bound)`` per ``k``, each formed as the bound's
    loop formed it. Kept per grid (:func:`_grid_cells`): every plant of a box is bounded on
    the same cells."""

    def __init__(self, w_lo: np.ndarray, w_hi: np.ndarray, dt: float, aliases: int):
        self.terms = []
        for k in range(-aliases, aliases + 1):
            a_lo, a_hi = (w_lo + 2 * math.pi * k) / dt, (w_hi + 2 * math.pi * k) / dt
            numax = np.maximum(np.abs(a_lo), np.abs(a_hi))
            numin = np.where(a_lo * a_hi <= 0, 0.0, np.minimum(np.abs(a_lo), np.abs(a_hi)))
            mid, hw = 0.5 * (a_lo + a_hi), 0.5 * (a_hi - a_lo)
            z_up = np.minimum(1.0, 2.0 / np.maximum(numin * dt, 1e-300))
            term = (numax, numin, mid, hw, mid * mid, z_up)
            for x in term:                               # shared by every plant: read only
                x.setflags(write=False)
            self.terms.append((k, *term))
        # The fast Horner sums are np.polyval's at finite points only.
        self.finite = all(bool(np.all(np.isfinite(t[1])) and np.all(np.isfinite(t[5])))
                          for t in self.terms)
        #: Per denominator range, what :func:`_variation_on` forms from it alone.
        self.den: dict = {}


@functools.lru_cache(maxsize=2)
def _grid_cells(M: int, dt: float, aliases: int) -> _AliasCells:
    """The :class:`_AliasCells` of the FFT cells ``|w - w_i| <= pi/M`` (a few MB: two grids
    kept)."""
    h = math.pi / M
    om = 2 * math.pi * np.arange(M // 2 + 1) / M
    return _AliasCells(om - h, om + h, dt, aliases)


def zoh_variation(family: RationalFamily, lo, hi, *, dt: float, M: int = BOX_GRID,
                  aliases: int = ALIAS_TERMS, refine: int = REFINE_SUBCELLS) -> np.ndarray:
    """``a_i >= sup |P_d(theta) - P_d(theta_c)|`` over FFT cell ``i`` and the box.

    Cells ``|w - w_i| <= pi/M``, ``w_i = 2 pi i / M``, ``i = 0..M/2``; ``theta_c`` is the
    box centre. See the module docs (step 1). Cells where the frequency derivative term is
    not small against ``|D_c|`` (the low band, where a cell is wide relative to its
    frequency) are split into ``refine`` sub-cells and the largest sub-cell bound kept.

    Parameters
    ----------
    family : RationalFamily
        The continuous plant family.
    lo, hi : sequence of float
        The box's lower and upper corners (one value per parameter).
    dt : float
        Sample time in seconds (ZOH); keyword-only.
    M : int, optional
        FFT grid size (default :data:`BOX_GRID`); ``M/2 + 1`` cells on ``[0, pi]``.
    aliases : int, optional
        Alias terms ``|k| <= aliases`` bounded one by one (default :data:`ALIAS_TERMS`).
    refine : int, optional
        Sub-cells of a crude cell (default :data:`REFINE_SUBCELLS`; ``1``: none).

    Returns
    -------
    ndarray, shape (M/2 + 1,)
        ``a_i``, the bound on FFT cell ``i``.

    Raises
    ------
    ParameterError
        When the box is too large for the bound (``|D_c| <= |D_theta - D_c|`` somewhere):
        split it; or when the alias tail needs more terms; or when every plant of the box
        has a pole at ``s = 0`` (an integrator: its absolute variation is unbounded at DC,
        whatever the cells); or when the family's polynomial degrees change over the box,
        or the leading denominator coefficient changes sign over it.

    Examples
    --------
    For ``P = 1/(tau s + 1)``, ``tau`` in ``[0.9, 1.1]`` ms at 0.1 ms, the bound is above
    the distance of the two end members from the centre, computed with python-control:

    >>> import control as ct, numpy as np
    >>> from liftedilc.parameter_box import RationalFamily, zoh_variation
    >>> fam = RationalFamily(lambda th: ([1.0], [1e-3 * th[0], 1.0]), ("tau",))
    >>> a = zoh_variation(fam, (0.9,), (1.1,), dt=1e-4, M=2**10)
    >>> z = np.exp(2j * np.pi * np.arange(a.size) / 2**10)
    >>> Pd = lambda tau: ct.c2d(ct.tf([1.0], [1e-3 * tau, 1.0]), 1e-4)(z)
    >>> bool(np.all(a >= np.abs(Pd(1.1) - Pd(1.0)))), a.shape
    (True, (513,))
    """
    return _variation_from(_ranges(family, lo, hi), dt, M, aliases, refine,
                           f"parameter cell [{lo}, {hi}]")


def deviation_variation(num, den, deviation, *, dt: float, M: int = BOX_GRID,
                        aliases: int = ALIAS_TERMS, refine: int = REFINE_SUBCELLS
                        ) -> np.ndarray:
    """``a_i >= sup |P_d - P_d^c|`` over FFT cell ``i`` and every plant whose coefficients
    lie within ``deviation = (dn, dd)`` of ``P^c = num / den``'s (any such plant, not only a
    family's: the bound of :func:`zoh_variation` with the coefficient ranges given).

    Parameters
    ----------
    num, den : array_like of float
        The centre plant's coefficients in ``s`` (highest power first, ``deg num < deg den``).
    deviation : (dn, dd)
        Absolute coefficient deviations (``dn`` no longer than ``num``, ``dd`` as ``den``).
    dt : float
        Sample time in seconds (ZOH); keyword-only.
    M, aliases, refine : int, optional
        As :func:`zoh_variation`.

    Returns
    -------
    ndarray, shape (M/2 + 1,)

    Raises
    ------
    ParameterError
        As :func:`zoh_variation` (a deviation too large for the bound, the leading
        coefficient reaching 0, a plant with an integrator).

    Examples
    --------
    ``k / (1e-3 s + 1)`` with ``k`` in ``1 +- 0.1`` is :func:`zoh_variation`'s family:

    >>> import numpy as np
    >>> from liftedilc.parameter_box import RationalFamily, deviation_variation, zoh_variation
    >>> a = deviation_variation([1.0], [1e-3, 1.0], ([0.1], [0.0, 0.0]), dt=1e-4, M=2**10)
    >>> fam = RationalFamily(lambda th: ([th[0]], [1e-3, 1.0]), ("k",))
    >>> bool(np.allclose(a, zoh_variation(fam, (0.9,), (1.1,), dt=1e-4, M=2**10)))
    True
    """
    nc, dc = (np.trim_zeros(np.atleast_1d(np.asarray(x, float)), "f") for x in (num, den))
    dn, dd = (np.abs(np.atleast_1d(np.asarray(x, float))) for x in deviation)
    if dn.size > nc.size or dd.size != dc.size:
        raise ParameterError(f"deviation ({dn.size}, {dd.size} coefficients) does not match "
                             f"the plant ({nc.size}, {dc.size})")
    dn = np.concatenate([np.zeros(nc.size - dn.size), dn])
    lead = abs(dc[0]) - dd[0]
    if lead <= 0:
        raise ParameterError("the deviation reaches the leading denominator coefficient")
    if abs(dc[-1]) <= dd[-1]:
        raise ParameterError("the deviation reaches the denominator's constant coefficient "
                             "(an integrating member: its absolute variation is unbounded "
                             "at DC)")
    rng = (None, (nc, dc), (dn, dd), (np.abs(nc) + dn, np.abs(dc) + dd), lead)
    return _variation_from(rng, dt, M, aliases, refine, "coefficient deviation")


def _variation_from(rng, dt: float, M: int, aliases: int, refine: int, what: str):
    om = 2 * math.pi * np.arange(M // 2 + 1) / M
    total, crude = _variation_on(rng, _grid_cells(M, float(dt), int(aliases)), dt)
    idx = np.flatnonzero(crude)
    if idx.size and refine > 1:
        sub, _ = _variation_on(rng, _refined_cells(idx, M, float(dt), int(aliases),
                                                   int(refine)), dt)
        total[idx] = np.minimum(total[idx], sub.reshape(idx.size, refine).max(axis=1))
    if not np.all(np.isfinite(total)):
        i = int(np.argmax(~np.isfinite(total)))
        raise ParameterError(
            f"{what} too large for the bound near "
            f"{om[i] / (2 * math.pi * dt):.6g} Hz (|D_c| <= |D - D_c|): split it")
    return total * (1 + 1e-9) + _alias_tail(rng[3][0], rng[3][1], rng[4], dt, aliases)


#: The sub-cells of :func:`_variation_from` kept (the crude cells are the denominator's
#: alone: the plants of one (mass, R) cell, every sensor cell, share them).
_REFINED: dict = {}


def _refined_cells(idx: np.ndarray, M: int, dt: float, aliases: int, refine: int
                   ) -> _AliasCells:
    """The :class:`_AliasCells` of ``refine`` sub-cells of each FFT cell ``idx`` (kept by
    the exact cells: the same object, so its denominator parts are found again)."""
    key = (idx.tobytes(), M, dt, aliases, refine)
    hit = _REFINED.pop(key, None)
    if hit is None:
        h = math.pi / M
        om = 2 * math.pi * np.arange(M // 2 + 1) / M
        t = (np.arange(refine + 1) / refine)[None, :] * 2 * h + (om[idx] - h)[:, None]
        hit = _AliasCells(t[:, :-1].ravel(), t[:, 1:].ravel(), dt, aliases)
        while _REFINED and len(_REFINED) >= _DEN_KEPT:
            _REFINED.pop(next(iter(_REFINED)))
    if _DEN_KEPT > 0:
        _REFINED[key] = hit                            # the most recent last
    return hit


#: Denominator ranges whose part of :func:`_variation_on` each cell set keeps (the sensor
#: gain scales only the numerator: the centres of one (mass, R) cell's sensor cells share
#: the denominator and its deviation, and they are bounded one after the other; 0 keeps
#: none).
_DEN_KEPT = 4


def _den_terms(cells: _AliasCells, dc, dd, ad) -> tuple:
    """Per alias term of ``cells``, what of :func:`_variation_on`'s bound the denominator
    range forms alone, ``(dD, gap, d_low gap, gap > 0)``, and the crude cells; kept with
    the cells for the last :data:`_DEN_KEPT` ranges (each the same operations on the same
    inputs as the bound's loop forms them: the same numbers)."""
    key = tuple(np.asarray(v, float).tobytes() for v in (dc, dd, ad))
    hit = cells.den.pop(key, None)
    if hit is None:
        poly, dpoly, at_abs = _sums(cells)
        acd = np.abs(dc)
        crude = np.zeros(cells.terms[0][1].size, dtype=bool)
        terms = []
        for k, numax, _, mid, hw, x, _ in cells.terms:
            rnd_d = BOX_ROUNDING * poly(ad, numax)
            d_mid = at_abs(dc, mid, x)
            deriv = hw * dpoly(acd, numax)
            d_low = d_mid - deriv
            d_low -= rnd_d
            if k == 0:
                crude |= deriv > CRUDE_FRACTION * d_mid
            dD = poly(dd, numax) + rnd_d
            gap = d_low - dD
            with np.errstate(divide="ignore", invalid="ignore"):
                dlg = d_low * gap
            terms.append((dD, gap, dlg, gap > 0))
        for v in (crude, *(x for t in terms for x in t)):    # shared: read only
            v.setflags(write=False)
        hit = (tuple(terms), crude)
        while cells.den and len(cells.den) >= _DEN_KEPT:
            cells.den.pop(next(iter(cells.den)))
    if _DEN_KEPT > 0:
        cells.den[key] = hit                           # the most recent last
    return hit


def _variation_on(rng, cells: _AliasCells, dt: float):
    """Per cell of ``cells`` (intervals of ``w``, rad/sample, with their alias terms): the
    alias terms ``|k| <= aliases`` of the bound (``inf`` where ``|D_c|`` is not bounded away
    from the variation), and where the frequency derivative term exceeds
    ``CRUDE_FRACTION`` of ``|D_c|`` (worth refining)."""
    _, (nc, dc), (dn, dd), (an, ad), _ = rng
    poly, dpoly, at_abs = _sums(cells)
    acn = np.abs(nc)
    den_terms, crude = _den_terms(cells, dc, dd, ad)
    total = np.zeros(cells.terms[0][1].size)
    # A constant numerator (the bearing's): its sums are constants (:func:`_constant_abs`;
    # ``an``, ``dn`` are magnitudes, ``numax >= 0``).
    const = cells.finite and nc.size == 1
    for (_, numax, _, mid, hw, x, z_up), (dD, gap, dlg, pos) in zip(cells.terms, den_terms,
                                                                    strict=True):
        n_up = _constant_abs(nc[0], x) if const else at_abs(nc, mid, x)
        n_up += hw * dpoly(acn, numax)
        n_up += BOX_ROUNDING * (_constant_abs(an[0], numax) if const else poly(an, numax))
        dN = _constant_abs(dn[0], numax) if const else poly(dn, numax)
        with np.errstate(divide="ignore", invalid="ignore"):
            term = np.where(pos, dN / gap + n_up * dD / dlg, np.inf)
        term *= z_up
        total += term
    return total, crude.copy()


def _sums(cells: _AliasCells) -> tuple:
    """``(sum |c| nu^j, its derivative, |p(j nu)|)`` for the cells: the fast in-place forms
    at finite frequencies, ``np.polyval`` and the complex ``p(j nu)`` otherwise (the same
    numbers wherever both are defined: :func:`_horner`)."""
    if cells.finite:
        return _poly_abs_sum, _dpoly_abs_sum, _abs_at_j

    def dpoly(c, nu):
        return np.polyval(np.polyder(c), nu) if c.size > 1 else np.zeros_like(nu)
    return np.polyval, dpoly, lambda c, nu, x: np.abs(_at_j(c, nu))


def _alias_tail(an, ad, lead_min: float, dt: float, K: int) -> float:
    """Both members' aliases ``|k| > K``: ``2 sum 2 sup|N/D| 2/(nu T)`` by their decay."""
    n, m = ad.size - 1, an.size - 1
    nuK = (2 * K + 1) * math.pi / dt
    # For nu >= nuK: sum_j |n_j| nu^j <= c_N nu^m and |D| >= c_D nu^n.
    pw = np.arange(m, -1, -1)
    c_N = float(np.sum(an * nuK ** (pw - m)))
    pd_ = np.arange(n, -1, -1)
    c_D = lead_min - float(np.sum(ad[1:] * nuK ** (pd_[1:] - n)))
    if c_D <= 0:
        raise ParameterError("alias tail: raise ALIAS_TERMS (the denominator's leading term "
                             "does not dominate at the first omitted alias)")
    p = n - m + 1
    s = (2 * K - 1) ** (1 - p) / (2 * (p - 1))      # sum_{k>K} (2k-1)^-p <= int_K^inf
    # 2 signs of k x 2 members x |Z| <= 2/(nu T).
    return 8 * c_N / (dt * c_D) * (math.pi / dt) ** (m - n - 1) * s


def magnitude_cells(system, M: int) -> np.ndarray:
    """Rigorous upper bound of ``|system(e^{jw})|`` on each FFT cell ``|w - w_i| <= pi/M``.

    Parameters
    ----------
    system : control system or Factor
        A discrete Schur-stable SISO system, or a :class:`~liftedilc.robust.Factor`.
    M : int
        FFT grid size (a power of two); cells ``w_i = 2 pi i / M``, ``i = 0..M/2``.

    Returns
    -------
    ndarray, shape (M/2 + 1,)
        The bound per cell (a finer grid is used when the system has more than ``M/2``
        taps, and its cells are merged).

    Raises
    ------
    UnstableLoopError
        A system that is not Schur stable.

    Examples
    --------
    ``0.5 / (1 - 0.5 z^-1)`` has ``|.| = 1`` at ``w = 0`` and ``1/3`` at Nyquist; each
    cell's bound is at least the value at its point:

    >>> import control as ct
    >>> from liftedilc.parameter_box import magnitude_cells
    >>> up = magnitude_cells(ct.tf([0.5, 0], [1, -0.5], 1.0), 8)
    >>> up.size, bool(up[0] >= 1.0), bool(up[-1] >= 1 / 3), round(float(up[0]), 3)
    (5, True, True, 1.0)
    """
    f = system if not isinstance(system, (ct.StateSpace, ct.TransferFunction)) \
        else factor(system)
    key = (np.asarray(f.c).tobytes(), f.lead, float(f.tail), int(M))
    hit = _MAGNITUDE_MEMO.get(key)
    if hit is None:
        hit = np.array(_magnitude_cells(f, M))        # a copy: kept read-only
        hit.setflags(write=False)
        if len(_MAGNITUDE_MEMO) >= 4:
            _MAGNITUDE_MEMO.pop(next(iter(_MAGNITUDE_MEMO)))
        _MAGNITUDE_MEMO[key] = hit
    return hit.copy()


#: The last factors' cell bounds (a cell's loop is bounded by :func:`magnitude_cells` in
#: the mode proof and again for its interpolation terms, with the same taps at loop delay 0).
_MAGNITUDE_MEMO: dict = {}


def _magnitude_cells(f, M: int) -> np.ndarray:
    Mi = M
    while Mi < 2 * f.c.size:
        Mi *= 2
    up = _factor_cells(f, Mi)[0]
    if Mi == M:
        return up
    step = Mi // M
    n = M // 2 + 1
    idx = np.clip(np.arange(n)[:, None] * step + np.arange(-(step // 2), step // 2 + 1),
                  0, up.size - 1)
    return up[idx].max(axis=1)


def pointwise(values: np.ndarray) -> np.ndarray:
    """Max over each point and its neighbours: per-cell bounds (``|w - w_i| <= pi/M``)
    become point values that bound both grid intervals adjacent to each point.

    Parameters
    ----------
    values : ndarray, shape (n,)
        Per-cell bounds.

    Returns
    -------
    ndarray, shape (n,)
        ``max(values[i-1], values[i], values[i+1])`` (the ends with their one neighbour).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.parameter_box import pointwise
    >>> pointwise(np.array([1.0, 3.0, 2.0, 0.0])).tolist()
    [3.0, 3.0, 3.0, 2.0]
    """
    out = values.copy()
    out[1:] = np.maximum(out[1:], values[:-1])
    out[:-1] = np.maximum(out[:-1], values[1:])
    return out


def _partial_ranges(family: RationalFamily, lo, hi, j: int):
    """Max |coefficient| over the box of ``N``, ``D`` and of their partials in ``theta_j``
    (exact for multilinear coefficients: ``d/dtheta_j`` is the slope between the ends)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    an = ad = anj = adj = None
    for v in itertools.product(*zip(lo, hi, strict=True)):
        v_lo, v_hi = np.array(v), np.array(v)
        v_lo[j], v_hi[j] = lo[j], hi[j]
        (n0, d0), (n1, d1) = family.at(v_lo), family.at(v_hi)
        w = max(hi[j] - lo[j], 1e-300)
        n, d = family.at(v)
        vals = (np.abs(n), np.abs(d), np.abs(n1 - n0) / w, np.abs(d1 - d0) / w)
        an, ad, anj, adj = vals if an is None else (
            np.maximum(x, y) for x, y in zip((an, ad, anj, adj), vals, strict=True))
    return an, ad, anj, adj


def zoh_partials(family: RationalFamily, lo, hi, j: int, *, dt: float, M: int = BOX_GRID,
                 aliases: int = ALIAS_TERMS) -> tuple[np.ndarray, np.ndarray]:
    """Upper bounds of ``|d P_d / d theta_j|`` and ``|d^2 P_d / d theta_j^2|`` per FFT cell.

    Over the cell and the whole box; termwise on the alias sum with (multilinear: ``N_jj =
    D_jj = 0``) ``P_j = N_j/D - N D_j/D^2`` and ``P_jj = 2 N D_j^2/D^3 - 2 N_j D_j/D^2``,
    ``|D|`` bounded below as in :func:`zoh_variation`.

    Parameters
    ----------
    family : RationalFamily
        The continuous plant family.
    lo, hi : sequence of float
        The box's corners.
    j : int
        Index of the parameter differentiated by.
    dt : float
        Sample time in seconds (ZOH); keyword-only.
    M : int, optional
        FFT grid size (default :data:`BOX_GRID`).
    aliases : int, optional
        Alias terms bounded one by one (default :data:`ALIAS_TERMS`).

    Returns
    -------
    d1, d2 : ndarray, shape (M/2 + 1,)
        Per FFT cell, the bounds of the first and second partial in ``theta_j`` (units of
        ``P`` per unit of ``theta_j``, and per its square).

    Raises
    ------
    ParameterError
        When ``|D|`` is not bounded away from 0 over the box (split it), or the alias tail
        needs more terms.
    ParameterError
        The family's polynomial degrees change over the box, or the leading denominator
        coefficient changes sign over it.

    Examples
    --------
    The first partial bounds a central difference of ``P_d`` in ``tau`` at the centre:

    >>> import control as ct, numpy as np
    >>> from liftedilc.parameter_box import RationalFamily, zoh_partials
    >>> fam = RationalFamily(lambda th: ([1.0], [1e-3 * th[0], 1.0]), ("tau",))
    >>> d1, d2 = zoh_partials(fam, (0.9,), (1.1,), 0, dt=1e-4, M=2**10)
    >>> z = np.exp(2j * np.pi * np.arange(d1.size) / 2**10)
    >>> Pd = lambda tau: ct.c2d(ct.tf([1.0], [1e-3 * tau, 1.0]), 1e-4)(z)
    >>> bool(np.all(d1 >= np.abs(Pd(1.0001) - Pd(0.9999)) / 2e-4))
    True
    """
    lo_t, hi_t = tuple(float(x) for x in lo), tuple(float(x) for x in hi)
    # Every partial of the box at once: they share all of the bound but N_j and D_j (a
    # caller asks for each parameter of the same cell in turn). The bound reads the family
    # at the box's centre and vertices only: their coefficients are the key.
    js = tuple(sorted({int(j)} | {i for i in range(len(lo_t)) if hi_t[i] > lo_t[i]}))
    pts = [tuple(0.5 * (a + b) for a, b in zip(lo_t, hi_t, strict=True)),
           *itertools.product(*zip(lo_t, hi_t, strict=True))]
    key = (tuple(x.tobytes() for v in pts for x in family.at(v)), lo_t, hi_t, float(dt),
           int(M), int(aliases))
    hit = _PARTIALS_MEMO.get(key)
    if hit is None or j not in hit:
        hit = _partials_all(family, lo, hi, js, dt, M, aliases)
        if len(_PARTIALS_MEMO) >= _PARTIALS_MEMO_SIZE:
            _PARTIALS_MEMO.pop(next(iter(_PARTIALS_MEMO)))
        _PARTIALS_MEMO[key] = hit
    out1, out2, parts, lead_min = hit[j]
    if not (np.all(np.isfinite(out1)) and np.all(np.isfinite(out2))):
        raise ParameterError(f"parameter cell [{lo}, {hi}] too large for the derivative "
                             "bound (|D| not bounded away from 0): split it")
    t1, t2 = _partials_tail(*parts, lead_min, dt, aliases)
    return out1 * (1 + 1e-9) + t1, out2 * (1 + 1e-9) + t2


#: The partials of the last boxes (every parameter's, :func:`zoh_partials`).
_PARTIALS_MEMO: dict = {}
_PARTIALS_MEMO_SIZE = 2


def _partials_all(family: RationalFamily, lo, hi, js: tuple, dt: float, M: int,
                  aliases: int) -> dict:
    """Per parameter ``j`` of ``js``: the alias terms ``|k| <= aliases`` of both partials on
    the FFT cells (crude cells refined), the coefficient ranges and the smallest leading
    coefficient (for the tail)."""
    rng = _ranges(family, lo, hi)
    parts = [_partial_ranges(family, lo, hi, j) for j in js]
    an, ad = parts[0][:2]
    if not all(np.array_equal(p[0], an) and np.array_equal(p[1], ad) for p in parts):
        raise AssertionError("the coefficient ranges of N and D depend on the parameter")
    jparts = [p[2:] for p in parts]
    h = math.pi / M
    om = 2 * math.pi * np.arange(M // 2 + 1) / M
    outs, crude = _partials_on(rng, an, ad, jparts, _grid_cells(M, float(dt), int(aliases)))
    idx = np.flatnonzero(crude)
    if idx.size:
        sub = REFINE_SUBCELLS
        t = (np.arange(sub + 1) / sub)[None, :] * 2 * h + (om[idx] - h)[:, None]
        subs, _ = _partials_on(rng, an, ad, jparts, _AliasCells(
            t[:, :-1].ravel(), t[:, 1:].ravel(), dt, aliases))
        for (out1, out2), (s1, s2) in zip(outs, subs, strict=True):
            out1[idx] = np.minimum(out1[idx], s1.reshape(idx.size, sub).max(axis=1))
            out2[idx] = np.minimum(out2[idx], s2.reshape(idx.size, sub).max(axis=1))
    return {j: (o1, o2, p, rng[4]) for j, (o1, o2), p in zip(js, outs, parts, strict=True)}


def _partials_on(rng, an, ad, jparts, cells: _AliasCells):
    """The alias terms of :func:`zoh_partials` on the cells (intervals of ``w``, rad/sample)
    for every ``(N_j, D_j)`` coefficient range of ``jparts``: ``[(out1, out2), ...]`` and the
    crude cells."""
    _, (nc, dc), (dn, dd), _, _ = rng
    poly, dpoly, at_abs = _sums(cells)
    n = cells.terms[0][1].size
    outs = [(np.zeros(n), np.zeros(n)) for _ in jparts]
    crude = np.zeros(n, dtype=bool)
    acn, acd = np.abs(nc), np.abs(dc)
    for k, numax, _, mid, hw, x, z_up in cells.terms:
        rnd_d = BOX_ROUNDING * poly(ad, numax)
        d_mid = at_abs(dc, mid, x)
        deriv = hw * dpoly(acd, numax)
        if k == 0:
            crude |= deriv > CRUDE_FRACTION * d_mid
        d_low = d_mid - deriv
        d_low -= 2 * rnd_d
        d_low -= poly(dd, numax)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.where(d_low > 0, 1.0 / d_low, np.inf)
        pa = poly(an, numax)
        N = pa * (1 + BOX_ROUNDING)
        # |N| also from the centre's value (keeps a resonant factor's cancellation; the
        # coefficient sum alone loses a factor ~1/zeta at a lightly damped pair).
        n_c = at_abs(nc, mid, x)
        n_c += hw * dpoly(acn, numax)
        n_c += poly(dn, numax)
        n_c += 2 * BOX_ROUNDING * pa
        N = np.minimum(N, n_c, out=N)
        inv2, inv3, N2 = inv**2, inv**3, 2 * N
        for (anj, adj), (out1, out2) in zip(jparts, outs, strict=True):
            Nj, Dj = (poly(c, numax) * (1 + BOX_ROUNDING) for c in (anj, adj))
            out1 += z_up * (Nj * inv + N * Dj * inv2)
            out2 += z_up * (N2 * Dj**2 * inv3 + 2 * Nj * Dj * inv2)
    return outs, crude


def _partials_tail(an, ad, anj, adj, lead_min, dt, K):
    """Aliases ``|k| > K`` of the two partials (decay ``nu^(m - n - 1)``, as the plant)."""
    n, m = ad.size - 1, an.size - 1
    nuK = (2 * K + 1) * math.pi / dt

    def c_of(c, deg):   # sum |c_i| nu^i <= c_of nu^deg for nu >= nuK
        pw = np.arange(c.size - 1, -1, -1)
        return float(np.sum(c * nuK ** (pw - deg)))
    c_N, c_Nj, c_Dj = c_of(an, m), c_of(anj, m), c_of(adj, n)
    c_D = lead_min - float(np.sum(ad[1:] * nuK ** (np.arange(n - 1, -1, -1) - n)))
    if c_D <= 0 or anj.size - 1 > m or adj.size - 1 > n:
        raise ParameterError("alias tail of the partials: raise ALIAS_TERMS")
    p = n - m + 1
    s = 2 * 2 * (math.pi / dt) ** (m - n - 1) / dt * (2 * K - 1) ** (1 - p) / (2 * (p - 1))
    return ((c_Nj / c_D + c_N * c_Dj / c_D**2) * s,
            (2 * c_N * c_Dj**2 / c_D**3 + 2 * c_Nj * c_Dj / c_D**2) * s)


@dataclass(frozen=True)
class CellBounds:
    """Per FFT cell, over every member of a loop cell: ``|S|``, ``|T|``, ``|V|`` upper bounds
    and ``beta`` (``|dL S_c|``), from the centre loop (module docs, step 2).

    Parameters
    ----------
    S, T, V : ndarray
        Upper bounds of ``|S|``, ``|T|`` and ``|V|`` over every member of the cell.
    beta : ndarray
        Upper bound of ``|dL S_c|`` (below 1 everywhere: every member is stable).
    radius : ndarray
        ``|T - T_c| <= |S_c| beta / (1 - beta)``, the additive disk of the cell.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.parameter_box import RationalFamily, cell_bounds, zoh_variation
    >>> fam = RationalFamily(lambda th: ([1.0], [1e-3 * th[0], 1.0]), ("tau",))
    >>> a = zoh_variation(fam, (0.9,), (1.1,), dt=1e-4, M=2**10)
    >>> Pd = ct.c2d(ct.tf([1.0], [1e-3, 1.0]), 1e-4)
    >>> b = cell_bounds(ct.feedback(Pd, 1), ct.feedback(1, Pd), a)
    >>> bool(b.beta.max() < 1), bool((b.T >= b.radius).all()), b.S.shape
    (True, True, (513,))
    """

    S: np.ndarray
    T: np.ndarray
    V: np.ndarray
    beta: np.ndarray
    radius: np.ndarray


def cell_bounds(T_c, V_c, a: np.ndarray, *, k_c: float = 1.0, delta_k: float = 0.0,
                lag: np.ndarray | None = None, label: str = "cell") -> CellBounds:
    """The first-order cover of a loop cell and the sup bounds it implies.

    Parameters
    ----------
    T_c : control system
        The centre loop's setpoint-to-measured-output map (discrete, stable; with the
        sensor gain ``k_c``).
    V_c : control system
        The centre loop's setpoint-to-plant-input map ``K S_c``.
    a : ndarray, shape (M/2 + 1,)
        The plant's variation over the cell per FFT cell (:func:`zoh_variation`).
    k_c : float, optional
        Centre sensor gain (default 1).
    delta_k : float, optional
        The sensor cell's half-width over ``k_c`` (default 0: a fixed gain).
    lag : ndarray, optional
        Unmodelled multiplicative open-loop perturbation bound per FFT cell.
    label : str, optional
        Names the cell in the error message.

    Returns
    -------
    CellBounds
        ``|S|``, ``|T|``, ``|V|``, ``beta`` and the additive radius per FFT cell.

    Raises
    ------
    UnstableLoopError
        When ``beta >= 1`` somewhere: no proof that every member of the cell is stable.

    Examples
    --------
    A plant variation 100 times too large leaves no stability proof:

    >>> import control as ct, numpy as np
    >>> from liftedilc.parameter_box import cell_bounds
    >>> Pd = ct.c2d(ct.tf([1.0], [1e-3, 1.0]), 1e-4)
    >>> T, V = ct.feedback(Pd, 1), ct.feedback(1, Pd)
    >>> float(cell_bounds(T, V, np.full(33, 0.01)).beta.max()) < 1
    True
    >>> cell_bounds(T, V, np.full(33, 2.0))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    liftedilc.errors.UnstableLoopError: cell: no small-gain proof ...
    """
    M = 2 * (a.size - 1)
    om = 2 * math.pi * np.arange(a.size) / M
    Tc = factor(T_c)
    Tu, Su, Vu = (magnitude_cells(x, M) for x in (Tc, one_minus(Tc), factor(V_c)))
    beta = delta_k * Tu + k_c * (1 + delta_k) * Vu * a
    if lag is not None:
        beta = beta + (Tu + beta) * lag
    if np.any(beta >= 1.0):
        i = int(np.argmax(beta))
        raise UnstableLoopError(
            f"{label}: no small-gain proof that every member of the cell keeps the loop "
            f"stable (|dL S_c| may reach {beta[i]:.4g} near w = {om[i]:.5g} rad/sample); "
            "split the cell, or the loop may be unstable there")
    r = Su * beta / (1 - beta)
    return CellBounds(Su / (1 - beta), Tu + r, Vu / (1 - beta), beta, r)


def loop_cover(T_c, V_c, a: np.ndarray, *, k_c: float = 1.0, delta_k: float = 0.0,
               lag: np.ndarray | None = None, label: str = "cell") -> MultiplicativeWeight:
    """The additive disk ``|g - g_c| <= r`` of a loop cell, as a table (module docs, step 2).

    ``T_c``: the centre loop's setpoint-to-measured-output map (the ILC plant, with the
    sensor gain ``k_c``); ``V_c``: its setpoint-to-plant-input map; ``a``: the plant's
    variation (:func:`zoh_variation`, on the same grid); ``lag``: an unmodelled
    multiplicative open-loop perturbation bound per cell (or ``None``). The table value at
    each grid point bounds ``r`` on both adjacent grid intervals (as a table weight's
    envelope asks). Returned as a :class:`~liftedilc.uncertainty.MultiplicativeWeight`
    table holding the **additive** radius (a :class:`~liftedilc.uncertainty.ParametricSet`
    member's ``radii`` entry).

    Parameters
    ----------
    T_c : control system
        The centre loop's setpoint-to-measured-output map (discrete, stable; with the
        sensor gain ``k_c``).
    V_c : control system
        The centre loop's setpoint-to-plant-input map ``K S_c``.
    a : ndarray, shape (M/2 + 1,)
        The plant's variation over the cell per FFT cell (:func:`zoh_variation`).
    k_c : float, optional
        Centre sensor gain (default 1).
    delta_k : float, optional
        The sensor cell's half-width over ``k_c`` (default 0: a fixed gain).
    lag : ndarray, optional
        Unmodelled multiplicative open-loop perturbation bound per FFT cell.
    label : str, optional
        Names the cell in the error message.

    Returns
    -------
    MultiplicativeWeight
        A table on ``w_i = 2 pi i / M`` holding the additive radius.

    Raises
    ------
    UnstableLoopError
        When ``beta >= 1`` somewhere: no proof that every member of the cell is stable.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.parameter_box import RationalFamily, loop_cover, zoh_variation
    >>> fam = RationalFamily(lambda th: ([1.0], [1e-3 * th[0], 1.0]), ("tau",))
    >>> a = zoh_variation(fam, (0.9,), (1.1,), dt=1e-4, M=2**10)
    >>> Pd = ct.c2d(ct.tf([1.0], [1e-3, 1.0]), 1e-4)
    >>> w = loop_cover(ct.feedback(Pd, 1), ct.feedback(1, Pd), a)
    >>> w.is_table, w.weight[0].size, round(float(w.weight[1].max()), 3)
    (True, 513, 0.037)
    """
    b = cell_bounds(T_c, V_c, a, k_c=k_c, delta_k=delta_k, lag=lag, label=label)
    om = 2 * math.pi * np.arange(a.size) / (2 * (a.size - 1))
    return MultiplicativeWeight((om, pointwise(b.radius)), name=f"{label}: additive cover")


def _plant_disk(family: RationalFamily, lo, hi, dt: float, M: int, lag) -> np.ndarray:
    """The interpolation disk of a cell without a loop: the member is ``P_d`` itself.

    Its partials bound the error directly, and their finite bound is the proof that ``D(j
    nu) != 0`` over the cell (no pole crosses the axis: every member keeps the vertices'
    stability, which the caller checks).
    """
    if lag is not None:
        raise ParameterError("an unmodelled lag needs a loop (loop_at returned V = None)")
    e2 = np.zeros(M // 2 + 1)
    for j in range(len(lo)):
        if hi[j] > lo[j]:
            e2 += (hi[j] - lo[j]) ** 2 / 8 * zoh_partials(family, lo, hi, j, dt=dt, M=M)[1]
    return e2


def vertex_cover(family: RationalFamily, cells, loop_at: Callable, *, dt: float,
                 k: float = 1.0, M: int = BOX_GRID, lag: np.ndarray | None = None,
                 label: Callable = str) -> tuple[list, list]:
    r"""Grid vertices with interpolation-error disks over a list of parameter cells.

    The second-order cover of ``docs/theory/parameter-boxes.md`` (step 3) for any family:
    ``cells`` are boxes ``(lo, hi)`` in the family's (multilinear) coordinates ``theta``;
    ``loop_at(theta)`` returns the exact loop ``(T, V)`` at ``theta`` (setpoint to measured
    output, setpoint to plant input; ``(P_d, None)`` when the ILC acts on the sampled plant
    itself, without a loop: then the disk is ``sum_j h_j^2/8 sup|d_j^2 P_d|``) and raises
    :class:`~liftedilc.errors.UnstableLoopError` when its loop is unstable; ``k``: the
    (fixed) sensor gain of ``L_o = k P_d K``; ``lag``: an unmodelled multiplicative
    open-loop perturbation bound per FFT cell. Every cell adds to its vertices the radius
    ``sum_j h_j^2/8 sup|d_j^2 T| (+ the lag disk)``, with
    ``|d_j^2 T| <= |S||V| k |d_j^2 P_d| + 2 |S||V|^2 k^2 |d_j P_d|^2`` bounded over the cell
    (:func:`cell_bounds`, which also proves every member of the cell stable); a vertex keeps
    the largest radius of its cells.

    Parameters
    ----------
    family : RationalFamily
        The continuous plant family.
    cells : iterable of (lo, hi)
        Parameter boxes (corners, one value per parameter).
    loop_at : callable
        ``loop_at(theta) -> (T, V)`` as above.
    dt : float
        Sample time in seconds (ZOH); keyword-only.
    k : float, optional
        Sensor gain of the open loop (default 1).
    M : int, optional
        FFT grid size (default :data:`BOX_GRID`).
    lag : ndarray, optional
        Unmodelled multiplicative open-loop perturbation bound per FFT cell.
    label : callable, optional
        ``label(theta) -> str`` names a vertex (default ``str``).

    Returns
    -------
    members : list of ``(label, theta, T, radius)``
        The vertices (exact loops) with their additive disks (a table
        :class:`~liftedilc.uncertainty.MultiplicativeWeight`), ``label(theta)`` naming them.
    refused : list of str
        Cells (and vertices) with no stability proof: an unstable vertex or centre loop, or
        ``beta >= 1`` (named; their vertices are not members: nothing is certified there).

    A cell that fails (an unstable loop, ``beta >= 1``, a box too large for the bound, an
    unmodelled ``lag`` without a loop) raises nothing: it is listed in ``refused``.

    Examples
    --------
    ``P = 1/(tau s + 1)`` under unity feedback, ``tau`` in ``[0.9, 1.1]`` ms, one cell:

    >>> import control as ct, numpy as np
    >>> from liftedilc.parameter_box import RationalFamily, vertex_cover
    >>> fam = RationalFamily(lambda th: ([1.0], [1e-3 * th[0], 1.0]), ("tau",))
    >>> def loop_at(th):
    ...     Pd = ct.c2d(ct.tf([1.0], [1e-3 * th[0], 1.0]), 1e-4)
    ...     return ct.feedback(Pd, 1), ct.feedback(1, Pd)
    >>> members, refused = vertex_cover(fam, [((0.9,), (1.1,))], loop_at, dt=1e-4, M=2**10)
    >>> len(members), refused
    (2, [])
    """
    om = 2 * math.pi * np.arange(M // 2 + 1) / M
    radius, loops, refused = {}, {}, []
    for lo, hi in cells:
        lo, hi = tuple(float(x) for x in lo), tuple(float(x) for x in hi)
        verts = list(dict.fromkeys(itertools.product(*zip(lo, hi, strict=True))))
        name = f"cell [{label(lo)}] .. [{label(hi)}]"
        try:
            for v in verts:
                if v not in loops:
                    loops[v] = loop_at(v)
            if loops[verts[0]][1] is None:
                e2 = _plant_disk(family, lo, hi, dt, M, lag)
                for v in verts:
                    radius[v] = e2 if v not in radius else np.maximum(radius[v], e2)
                continue
            var = zoh_variation(family, lo, hi, dt=dt, M=M)
            T_c, V_c = loop_at(tuple(0.5 * (a + b) for a, b in zip(lo, hi, strict=True)))
            b = cell_bounds(T_c, V_c, var, k_c=k, label=name)
            e2 = np.zeros(om.size)
            for j in range(len(lo)):
                if hi[j] > lo[j]:
                    d1, d2 = zoh_partials(family, lo, hi, j, dt=dt, M=M)
                    e2 += (hi[j] - lo[j]) ** 2 / 8 * (b.S * b.V * k * d2
                                                      + 2 * b.S * b.V**2 * k**2 * d1**2)
            if lag is not None:
                tw = b.T * lag
                if np.any(tw >= 1.0):
                    raise UnstableLoopError(f"{name}: |T| w reaches {tw.max():.4g} >= 1: no "
                                            "small-gain proof for the unmodelled lag")
                e2 = e2 + b.T * b.S * lag / (1.0 - tw)
        except (UnstableLoopError, ParameterError) as exc:
            refused.append(str(exc))
            continue
        for v in verts:
            radius[v] = e2 if v not in radius else np.maximum(radius[v], e2)
    members = [(label(v), v, loops[v][0], MultiplicativeWeight(
        (om, pointwise(r)), name=f"{label(v)}: interpolation disk")) for v, r in radius.items()]
    return members, refused


__all__ = ["ALIAS_TERMS", "BOX_ROUNDING", "BOX_GRID", "CRUDE_FRACTION", "REFINE_SUBCELLS",
           "RationalFamily", "zoh_variation", "deviation_variation", "zoh_partials",
           "magnitude_cells", "pointwise",
           "CellBounds", "cell_bounds", "loop_cover", "vertex_cover"]
