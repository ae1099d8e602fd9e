"""Robust monotonic condition of the shipped bearing design: fast check vs naive, same run.

The design is rebuilt from a ``filter.json`` of ``liftedilc synthesize
examples/scenario.toml`` (pass its path; without one the design is synthesized first with
``design_robust_bearing()``, which takes a while). The uncertainty is the bearing's 72
members (35 perturbed loops and the nominal one, ILC input delay 0 and 1) with the
closed-loop weight of the unmodelled 20 kHz lag, as the synthesis uses it.

Timed (best of ``--repeat``):

* ``robust_condition`` cold (the per-member factor cache emptied: every impulse response and
  realization tail bound recomputed) and warm (factors cached, as a re-check of another
  design reuses them), both the tight bound (default) and ``decide=True`` (the
  synthesis's verdict);
* the naive computation: each member separately, its factors recomputed, one dense FFT
  grid of the size the fast check's finest cells have, every cell bounded, nothing shared.

Checked: the fast bound is >= the naive fine-grid maximum (values on a grid twice as fine,
weight at its table value) and at most ``grid_rtol`` (relative) above the naive rigorous
bound (the plain linear cell model; the fast check uses the sup engine's cells, tighter).

Run: ``python benchmarks/bench_robust_check.py [path/to/filter.json] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from liftedilc import robust as R
from liftedilc.apps.amb import robust as ar
from liftedilc.synthesis.robust_design import zero_phase_butterworth

DT = ar.AMB_DT


def _design(path: str | None):
    if path is None:
        design, unc, loops = ar.design_robust_bearing()
        return (np.asarray(design.taps), design.lead, design.q_order, design.q_cutoff_hz,
                unc)
    rec = json.loads(open(path).read())
    unc = ar.bearing_uncertainty(ar.bearing_members(), nominal=ar.bearing_loop())
    return (np.asarray(rec["taps"], float), int(rec["lead"]), int(rec["Q"]["order"]),
            float(rec["Q"]["cutoff_hz"]), unc)


def _naive_member(qf, g, lf, weight, delay: int, M: int):
    """Rigorous Taylor cell bound of f on the full grid of M points, and the fine-grid max."""
    P = R.multiply(qf, R.multiply(g, lf)).delayed(delay)
    f = R._subtract(qf, P)                         # Q (1 - z^-d G L) as one polynomial
    h = math.pi / M
    om = 2 * np.pi * np.arange(M // 2 + 1) / M

    def cells(p):
        k = p.offsets
        c = np.zeros(M)
        c[np.mod(k.astype(int), M)] = p.c
        v = np.fft.rfft(c)
        c[np.mod(k.astype(int), M)] = k * p.c
        d = -1j * np.fft.rfft(c)
        r = p.rounding(M)
        ends = np.maximum(np.abs(v + h * d), np.abs(v - h * d))
        return ends + h * r * max(np.abs(k).max(), 1) + 0.5 * h * h * p.moment2 + p.tail + r

    up = cells(f) + cells(P) * weight.envelope(om - h, om + h)
    # The lower figure: the truncated polynomials on a grid twice as fine.
    M2 = 2 * M
    w2 = 2 * np.pi * np.arange(M2 // 2 + 1) / M2
    fv = np.abs(_values(f, M2)) + np.abs(_values(P, M2)) * weight.envelope(w2, w2)
    return float(up.max()), float(fv.max())


def _values(p, M):
    c = np.zeros(M)
    c[np.mod(p.offsets.astype(int), M)] = p.c
    return np.fft.rfft(c)


def naive(plant, qf, taps, lead, unc, M: int):
    R._FACTOR_CACHE.clear()
    plants, delays, weight, _, _ = R._members(plant, unc, dt=DT)
    lf = R.factor((taps, lead))
    ups, lows = [], []
    for _, p in plants:
        g = R.factor(p)
        for d in delays:
            u, lo = _naive_member(qf, g, lf, weight, d, M)
            ups.append(u)
            lows.append(lo)
    return max(ups), max(lows)


def _best(fn, repeat):
    best, out = math.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("filter_json", nargs="?")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    taps, lead, order, fc, unc = _design(a.filter_json)
    _, qf = zero_phase_butterworth(order, fc, dt=DT)
    plant = ar.bearing_loop().setpoint_to_x

    def check(decide, cold):
        if cold:
            R._FACTOR_CACHE.clear()
        return R.robust_condition(plant, qf, (taps, lead), unc, dt=DT, margins=False,
                                  decide=decide)

    res = {}
    for decide in (False, True):
        tc, c = _best(lambda d=decide: check(d, True), a.repeat)
        tw, _ = _best(lambda d=decide: check(d, False), a.repeat)
        res[decide] = (tc, tw, c)
    M = max(m.grid_size for m in res[False][2].members)
    tn, (nup, nlow) = _best(lambda: naive(plant, qf, taps, lead, unc, M), max(1, a.repeat - 2))
    print(f"members: {len(res[False][2].members)}, finest cells: grid {M}")
    print(f"naive (each member alone, full grid {M}):   {tn:7.3f} s   bound {nup:.9f}   "
          f"fine-grid max {nlow:.9f}")
    for decide, (tc, tw, c) in res.items():
        tag = "decide=True " if decide else "tight bound "
        print(f"fast {tag} cold {tc:7.3f} s  warm {tw:7.3f} s   bound {c.upper:.9f}   "
              f"ratio naive/cold {tn / tc:6.1f}x  naive/warm {tn / tw:6.1f}x")
    up = res[False][2].upper
    assert up >= nlow, (up, nlow)
    # The naive cells are the plain linear model; the fast check's are the sup engine's
    # (never looser on the same grid): at most grid_rtol above the naive bound.
    assert up <= nup * (1 + R.ROBUST_GRID_RTOL), (up, nup)
    assert res[True][2].upper >= nlow and (res[True][2].upper < 1) == (nup < 1)
    print(f"checks: fast >= naive fine-grid max; fast - naive = {up - nup:.3g} "
          f"<= {R.ROBUST_GRID_RTOL:g} x naive; verdicts agree ({'holds' if nup < 1 else 'fails'})")


if __name__ == "__main__":
    main()
