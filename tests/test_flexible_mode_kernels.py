"""The plant's part of the mode proof against the formulas it replaces, bit for bit.

H49 keeps what depends on the grid alone (the alias intervals, their ``|Z|`` bounds, the
ZOH factor ``Z``) with the grid and sums the polynomials in place; the references are the
previous functions written out here (``np.polyval``, the complex ``p(j nu)``, every
interval formed per call). The numbers must be equal, not close.
"""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from liftedilc.errors import ParameterError
from liftedilc.flexible_mode import (
    MODE_BLOCK,
    MODE_NEAR,
    MODE_ROUNDING,
    FlexibleMode,
    _a0_cells,
    _alias_eps,
    _mode_grid,
    _relative_variation,
)
from liftedilc.parameter_box import _alias_tail

_DT = 1e-5


def _at_j(c, nu):
    c = np.asarray(c, float)
    pw = np.arange(c.size - 1, -1, -1)
    s = c * np.where(pw % 4 < 2, 1.0, -1.0)
    x = nu * nu
    return np.polyval(s[pw % 2 == 0], x) + 1j * (nu * np.polyval(s[pw % 2 == 1], x))


def _interval_bounds(num, den, nu_lo, nu_hi):
    mid, hw = 0.5 * (nu_lo + nu_hi), 0.5 * (nu_hi - nu_lo)
    numax = np.maximum(np.abs(nu_lo), np.abs(nu_hi))
    an, ad = np.abs(num), np.abs(den)
    dn1 = np.polyval(np.polyder(an), numax) if an.size > 1 else np.zeros_like(numax)
    dd1 = np.polyval(np.polyder(ad), numax)
    rn, rd = 1e-12 * np.polyval(an, numax), 1e-12 * np.polyval(ad, numax)
    n_up = np.abs(_at_j(num, mid)) + hw * dn1 + rn
    d_low = np.abs(_at_j(den, mid)) - hw * dd1 - rd
    return n_up, d_low, dn1, dd1


def _zoh_up(nu_lo, nu_hi, dt):
    numin = np.where(nu_lo * nu_hi <= 0, 0.0, np.minimum(np.abs(nu_lo), np.abs(nu_hi)))
    return np.minimum(1.0, 2.0 / np.maximum(numin * dt, 1e-300))


def _ref_a0(num, den, w_c, h, dt):
    om, hw = w_c / dt, h / dt
    n_up, d_low, dn1, dd1 = _interval_bounds(num, den, om - hw, om + hw)
    if np.any(d_low <= 0):
        raise ParameterError("the plant's denominator is not bounded away from 0")
    z = np.where(w_c == 0, 1.0, (1 - np.exp(-1j * w_c)) / np.where(w_c == 0, 1.0, 1j * w_c))
    a0 = _at_j(num, om) / _at_j(den, om) * z
    dP = dn1 / d_low + n_up * dd1 / d_low**2
    rho = hw * dP + (h / 2) * n_up / d_low
    return a0, rho * (1 + MODE_ROUNDING) + 1e-12 * np.abs(a0)


def _padded(num, den, deviation):
    if deviation is None:
        return np.zeros(num.size), np.zeros(den.size)
    dn, dd = (np.abs(np.asarray(x, float)) for x in deviation)
    return np.concatenate([np.zeros(num.size - dn.size), dn]), dd


def _ref_eps(num, den, w_lo, w_hi, dt, p_abs, w_max, K, deviation):
    dn, dd = _padded(num, den, deviation)
    out = np.zeros(w_lo.size)
    for k in [j for j in range(-K, K + 1) if j]:
        a_lo, a_hi = (w_lo + 2 * math.pi * k) / dt, (w_hi + 2 * math.pi * k) / dt
        numin = np.minimum(np.abs(a_lo), np.abs(a_hi))
        numax = np.maximum(np.abs(a_lo), np.abs(a_hi))
        n_up, d_low, *_ = _interval_bounds(num, den, a_lo, a_hi)
        n_up, d_low = n_up + np.polyval(dn, numax), d_low - np.polyval(dd, numax)
        if np.any(d_low <= 0) or np.any(numin <= w_max):
            raise ParameterError("alias bound")
        out += n_up / d_low * _zoh_up(a_lo, a_hi, dt) * p_abs * w_max**2 / (numin**2
                                                                            - w_max**2)
    nuK = (2 * K + 1) * math.pi / dt
    an, ad = np.abs(num) + dn, np.abs(den) + dd
    tail = _alias_tail(an, ad, float(abs(den[0]) - dd[0]), dt, K)
    return (out + tail * p_abs * w_max**2 / (nuK**2 - w_max**2)) * (1 + MODE_ROUNDING)


def _ref_kappa(num, den, deviation, Om_lo, Om_hi):
    dn, dd = _padded(num, den, deviation)
    n_up, d_low, dn1, _ = _interval_bounds(num, den, Om_lo, Om_hi)
    numax = np.maximum(np.abs(Om_lo), np.abs(Om_hi))
    mid, hw = 0.5 * (Om_lo + Om_hi), 0.5 * (Om_hi - Om_lo)
    n_low = np.abs(_at_j(num, mid)) - hw * dn1 - 1e-12 * np.polyval(np.abs(num), numax)
    d_up = (np.abs(_at_j(den, mid)) + hw * np.polyval(np.polyder(np.abs(den)), numax)
            + 1e-12 * np.polyval(np.abs(den), numax))
    dN, dD = np.polyval(dn, numax), np.polyval(dd, numax)
    dx_low = d_low - dD
    with np.errstate(divide="ignore", invalid="ignore"):
        kap = np.where((dx_low > 0) & (n_low > 0),
                       (np.where(dN > 0, dN * d_up / n_low, 0.0) + dD) / dx_low, np.inf)
    return kap * (1 + MODE_ROUNDING)


def _outcome(f):
    try:
        return f()
    except ParameterError:
        return "refused"


def _same(got, ref):
    if isinstance(ref, str) or isinstance(got, str):
        assert got == ref
        return
    for x, y in zip(got if isinstance(got, tuple) else (got,),
                    ref if isinstance(ref, tuple) else (ref,), strict=True):
        assert np.array_equal(x, y, equal_nan=True)


_MODE = FlexibleMode((1100.0, 1300.0), 0.005, (0.0, 0.015))


@settings(max_examples=80, deadline=None)
@given(st.floats(10.0, 1e3), st.floats(1e-3, 1e-1), st.floats(0.1, 10.0),
       st.floats(-1e6, -1e3), st.floats(1e-6, 1e-3), st.booleans(),
       st.floats(0.0, 0.05), st.floats(0.0, 0.05))
def test_plant_part_bit_for_bit(k, a3, a2, a0, amp_tau, with_amp, rel_n, rel_d):
    # A bearing-like plant k / (a3 s^3 + a2 s^2 + a0), unstable (a0 < 0), optionally with an
    # amplifier pole (amp_tau s + 1).
    den = np.array([a3, a2, 0.0, a0])
    if with_amp:
        den = np.convolve(den, [amp_tau, 1.0])
    num = np.array([k])
    dev = ([rel_n * k], rel_d * np.abs(den)) if rel_n or rel_d else None
    M = 2**12
    g = _mode_grid(_MODE, M, _DT, 2.0, 1.05, MODE_NEAR, MODE_BLOCK)
    h = math.pi / M
    _same(_outcome(lambda: _a0_cells(num, den, g, h, _DT)),
          _outcome(lambda: _ref_a0(num, den, g.om, h, _DT)))
    w_max = 2 * math.pi * _MODE.band_hz[1]
    _same(_outcome(lambda: _alias_eps(num, den, g, _DT, 0.015, w_max, 4, dev)),
          _outcome(lambda: _ref_eps(num, den, *g.w, _DT, 0.015, w_max, 4, dev)))
    _same(_relative_variation(num, den, dev, g), _ref_kappa(num, den, dev, *g.Om))
