"""The rewritten parameter-box kernels against the formulas they replace, bit for bit.

H49 evaluates the coefficient sums by an in-place Horner scheme (:func:`_horner`), ``|p(j
nu)|`` without complex products (:func:`_abs_at_j`), keeps the alias cells of a grid, and
computes every parameter's ZOH partials in one pass. The references are the previous
formulas written out here: ``np.polyval``, the complex ``E + 1j (nu O)``, and the alias loop
of :func:`zoh_partials` / :func:`zoh_variation` per parameter. The rewrite changes no
rounding: the numbers must be equal.
"""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from liftedilc.errors import ParameterError
from liftedilc.parameter_box import (
    BOX_ROUNDING,
    CRUDE_FRACTION,
    REFINE_SUBCELLS,
    RationalFamily,
    _abs_at_j,
    _horner,
    _partial_ranges,
    _partials_tail,
    _ranges,
    deviation_variation,
    zoh_partials,
)

_coef = st.floats(-1e3, 1e3, allow_nan=False).filter(lambda v: abs(v) > 1e-3 or v == 0)


def _ref_at_j(c, nu):
    pw = np.arange(c.size - 1, -1, -1)
    s = c * np.where(pw % 4 < 2, 1.0, -1.0)
    x = nu * nu
    return np.polyval(s[pw % 2 == 0], x) + 1j * (nu * np.polyval(s[pw % 2 == 1], x))


@settings(max_examples=200, deadline=None)
@given(st.lists(_coef, min_size=0, max_size=7),
       st.lists(st.floats(-1e4, 1e4, allow_nan=False), min_size=1, max_size=40))
def test_horner_and_abs_at_j_are_polyval_bit_for_bit(coef, nu):
    c, x = np.array(coef, float), np.array(nu)
    assert np.array_equal(_horner(c, x), np.polyval(c, x))
    if c.size:
        assert np.array_equal(_abs_at_j(c, x), np.abs(_ref_at_j(c, x)))


def _ref_partials_on(rng, parts, w_lo, w_hi, dt, aliases):
    """The previous alias loop of ``zoh_partials`` (one parameter)."""
    _, (nc, dc), (dn, dd), _, _ = rng
    an, ad, anj, adj = parts

    def dpoly(c, nu):
        return np.polyval(np.polyder(c), nu) if c.size > 1 else np.zeros_like(nu)
    out1, out2 = np.zeros(w_lo.size), np.zeros(w_lo.size)
    crude = np.zeros(w_lo.size, dtype=bool)
    for k in range(-aliases, aliases + 1):
        a_lo, a_hi = (w_lo + 2 * math.pi * k) / dt, (w_hi + 2 * math.pi * k) / dt
        numax = np.maximum(np.abs(a_lo), np.abs(a_hi))
        numin = np.where(a_lo * a_hi <= 0, 0.0, np.minimum(np.abs(a_lo), np.abs(a_hi)))
        mid, hw = 0.5 * (a_lo + a_hi), 0.5 * (a_hi - a_lo)
        rnd_d = BOX_ROUNDING * np.polyval(ad, numax)
        d_mid = np.abs(_ref_at_j(dc, mid))
        deriv = hw * dpoly(np.abs(dc), numax)
        if k == 0:
            crude |= deriv > CRUDE_FRACTION * d_mid
        d_low = d_mid - deriv - 2 * rnd_d - np.polyval(dd, numax)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.where(d_low > 0, 1.0 / d_low, np.inf)
        N, Nj, Dj = (np.polyval(c, numax) * (1 + BOX_ROUNDING) for c in (an, anj, adj))
        N = np.minimum(N, np.abs(_ref_at_j(nc, mid)) + hw * dpoly(np.abs(nc), numax)
                       + np.polyval(dn, numax) + 2 * BOX_ROUNDING * np.polyval(an, numax))
        z_up = np.minimum(1.0, 2.0 / np.maximum(numin * dt, 1e-300))
        out1 += z_up * (Nj * inv + N * Dj * inv**2)
        out2 += z_up * (2 * N * Dj**2 * inv**3 + 2 * Nj * Dj * inv**2)
    return out1, out2, crude


def _ref_zoh_partials(family, lo, hi, j, dt, M, aliases=4):
    rng = _ranges(family, lo, hi)
    parts = _partial_ranges(family, lo, hi, j)
    h = math.pi / M
    om = 2 * math.pi * np.arange(M // 2 + 1) / M
    out1, out2, crude = _ref_partials_on(rng, parts, om - h, om + h, dt, aliases)
    idx = np.flatnonzero(crude)
    if idx.size:
        sub = REFINE_SUBCELLS
        t = (np.arange(sub + 1) / sub)[None, :] * 2 * h + (om[idx] - h)[:, None]
        s1, s2, _ = _ref_partials_on(rng, parts, t[:, :-1].ravel(), t[:, 1:].ravel(), dt,
                                     aliases)
        out1[idx] = np.minimum(out1[idx], s1.reshape(idx.size, sub).max(axis=1))
        out2[idx] = np.minimum(out2[idx], s2.reshape(idx.size, sub).max(axis=1))
    if not (np.all(np.isfinite(out1)) and np.all(np.isfinite(out2))):
        raise ParameterError(f"parameter cell [{lo}, {hi}] too large for the derivative "
                             "bound (|D| not bounded away from 0): split it")
    t1, t2 = _partials_tail(*parts, rng[4], dt, aliases)
    return out1 * (1 + 1e-9) + t1, out2 * (1 + 1e-9) + t2


def _family(k, a, b, c):
    """``k th1 / ((a th0 s^2 + b th1 s + 1)(c s + 1))``: multilinear in ``(th0, th1)``."""
    return RationalFamily(lambda th: ([k * th[1]], [a * c * th[0], a * th[0] + b * c * th[1],
                                                     b * th[1] + c, 1.0]), ("m", "r"))


def _outcome(f):
    try:
        return f()
    except ParameterError as exc:
        return str(exc)


# Stable members: a resonance of 1-10 kHz (damping from 0.005) and a real pole.
_stable = dict(k=st.floats(0.5, 5), a=st.floats(1e-8, 1e-6), b=st.floats(1e-6, 1e-3),
               c=st.floats(1e-5, 1e-3))


@settings(max_examples=25, deadline=None)
@given(**_stable, lo0=st.floats(0.8, 1.0), hi0=st.floats(1.0, 1.3))
def test_zoh_partials_every_parameter_at_once_bit_for_bit(k, a, b, c, lo0, hi0):
    fam = _family(k, a, b, c)
    lo, hi, dt, M = (lo0, 0.9), (hi0, 1.1), 1e-4, 2**9
    for j in (0, 1):                          # j = 1 from the memo filled by j = 0
        got = _outcome(lambda j=j: zoh_partials(fam, lo, hi, j, dt=dt, M=M))
        ref = _outcome(lambda j=j: _ref_zoh_partials(fam, lo, hi, j, dt, M))
        if isinstance(ref, str) or isinstance(got, str):
            assert got == ref                 # the same refusal
            continue
        for x, y in zip(got, ref, strict=True):
            assert np.array_equal(x, y)


def _ref_variation(num, den, deviation, dt, M, aliases=4, refine=REFINE_SUBCELLS):
    """The previous ``deviation_variation`` (its alias loop written out)."""
    from liftedilc.parameter_box import _alias_tail

    nc, dc = np.asarray(num, float), np.asarray(den, float)
    dn, dd = (np.abs(np.asarray(x, float)) for x in deviation)
    an, ad = np.abs(nc) + dn, np.abs(dc) + dd

    def dpoly(c, nu):
        return np.polyval(np.polyder(c), nu) if c.size > 1 else np.zeros_like(nu)

    def on(w_lo, w_hi):
        total, crude = np.zeros(w_lo.size), np.zeros(w_lo.size, dtype=bool)
        for k in range(-aliases, aliases + 1):
            a_lo, a_hi = (w_lo + 2 * math.pi * k) / dt, (w_hi + 2 * math.pi * k) / dt
            numax = np.maximum(np.abs(a_lo), np.abs(a_hi))
            numin = np.where(a_lo * a_hi <= 0, 0.0, np.minimum(np.abs(a_lo), np.abs(a_hi)))
            mid, hw = 0.5 * (a_lo + a_hi), 0.5 * (a_hi - a_lo)
            rnd_d = BOX_ROUNDING * np.polyval(ad, numax)
            d_mid = np.abs(_ref_at_j(dc, mid))
            deriv = hw * dpoly(np.abs(dc), numax)
            d_low = d_mid - deriv - rnd_d
            if k == 0:
                crude |= deriv > CRUDE_FRACTION * d_mid
            n_up = (np.abs(_ref_at_j(nc, mid)) + hw * dpoly(np.abs(nc), numax)
                    + BOX_ROUNDING * np.polyval(an, numax))
            dD, dN = np.polyval(dd, numax) + rnd_d, np.polyval(dn, numax)
            gap = d_low - dD
            with np.errstate(divide="ignore", invalid="ignore"):
                term = np.where(gap > 0, dN / gap + n_up * dD / (d_low * gap), np.inf)
            z_up = np.minimum(1.0, 2.0 / np.maximum(numin * dt, 1e-300))
            total += term * z_up
        return total, crude
    h = math.pi / M
    om = 2 * math.pi * np.arange(M // 2 + 1) / M
    total, crude = on(om - h, om + h)
    idx = np.flatnonzero(crude)
    if idx.size and refine > 1:
        t = (np.arange(refine + 1) / refine)[None, :] * 2 * h + (om[idx] - h)[:, None]
        sub, _ = on(t[:, :-1].ravel(), t[:, 1:].ravel())
        total[idx] = np.minimum(total[idx], sub.reshape(idx.size, refine).max(axis=1))
    if not np.all(np.isfinite(total)):
        raise ParameterError("too large for the bound")
    return total * (1 + 1e-9) + _alias_tail(an, ad, abs(dc[0]) - dd[0], dt, aliases)


@settings(max_examples=25, deadline=None)
@given(**_stable, rel_n=st.floats(0.0, 0.1), rel_d=st.floats(0.0, 0.05))
def test_deviation_variation_bit_for_bit(k, a, b, c, rel_n, rel_d):
    num, den = [k], [a * c, a + b * c, b + c, 1.0]
    dev = ([rel_n * k], [rel_d * a * c, rel_d * a, 0.0, rel_d])
    got = _outcome(lambda: deviation_variation(num, den, dev, dt=1e-4, M=2**9))
    ref = _outcome(lambda: _ref_variation(num, den, dev, 1e-4, 2**9))
    assert isinstance(got, str) == isinstance(ref, str)
    if not isinstance(ref, str):
        assert np.array_equal(got, ref)
