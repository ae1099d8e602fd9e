"""The mode x box proof's kept intermediate results give the numbers computed afresh, bit
for bit.

The proof keeps what its plants share (:mod:`liftedilc.flexible_mode`,
:mod:`liftedilc.parameter_box`: the denominator's part of the interval sums, of ``A_0`` and
of the deviation bound, kept per denominator, since the sensor gain scales only the
numerator; the imaginary-pole check per denominator; one convolution for every ILC delay;
:mod:`liftedilc.apps.amb.robust`: the sampled bearing across loop delays, the loop-delay
block) and evaluates a constant numerator's sums as the constant. The references here
compute every such part afresh (nothing kept: ``_DEN_KEPT = 0``, the uncached functions)
or by the general code path (the Horner sums), so a kept entry found under a wrong key
(another mass's denominator, another sensor gain's plant, a numerator in a denominator's
entry) or a shortcut that rounds differently makes them fail.
"""

import math

import numpy as np
import pytest

import liftedilc.apps.amb.robust as robust
import liftedilc.flexible_mode as fm
import liftedilc.parameter_box as pb
from liftedilc.apps.amb.mode_box import mode_box_proof
from liftedilc.flexible_mode import _LAW_MEMO, _PLANT_MEMO
from liftedilc.robust_factors import Factor, multiply
from liftedilc.synthesis.robust_design import zero_phase_butterworth

DT = 1e-5

# A small box with every sharing in it: three masses (three denominators), three sensor gains
# per mass and two sensor cells per (mass, R) cell (one denominator, three or two
# numerators), both amplifier options and loop delays, ILC delay 0..1, a split level.
BOX = dict(mass=(0.9, 1.1), resistance=(1.0, 1.0), sensor=(0.95, 1.05), cells=(2, 1, 2),
           amplifier_hz=5000.0, loop_delay=1, ilc_delay=1, grid=2**14, depth=1)


def _law():
    _, qf = zero_phase_butterworth(4, 1000.0, dt=DT)
    taps = 0.3 * 0.8 ** np.arange(12)          # a short causal law with a lead tap
    return qf, (np.concatenate([[0.05], taps]), 1)


def _fields(res) -> dict:
    return {k: getattr(res, k) for k in ("upper", "worst", "refused", "vertices", "cells",
                                          "vertex_upper", "mode", "options", "cell_upper")}


def _fresh():
    for memo in (_PLANT_MEMO, _LAW_MEMO, pb._REFINED):
        memo.clear()
    for kept in (fm._imaginary_pole, robust._sampled_bearing, robust._delay_block):
        kept.cache_clear()


def _assert_same(a: dict, b: dict) -> None:
    for k, x in a.items():
        y = b[k]
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            assert x is not None and y is not None and np.array_equal(x, y), k
        elif isinstance(x, float) and math.isnan(x):
            assert isinstance(y, float) and math.isnan(y), k
        else:
            assert x == y, (k, x, y)


def test_the_kept_parts_give_the_proof_computed_afresh(monkeypatch):
    """The proof with every part kept is the proof with every part computed afresh."""
    qf, L = _law()
    args = (qf, L, (1100.0, 1300.0), 0.005, (0.0, 0.02))
    monkeypatch.setattr("liftedilc.apps.amb.mode_box._parallel_options", lambda: False)
    _fresh()
    kept = _fields(mode_box_proof(*args, **BOX))
    assert kept["vertices"] >= 24 and kept["cells"] >= 8 and math.isfinite(kept["upper"])
    _fresh()
    monkeypatch.setattr(fm, "_DEN_KEPT", 0)
    monkeypatch.setattr(pb, "_DEN_KEPT", 0)
    monkeypatch.setattr(fm, "_imaginary_pole", fm._imaginary_pole.__wrapped__)
    for name in ("_sampled_bearing", "_delay_block"):           # every loop built afresh
        monkeypatch.setattr(robust, name, getattr(robust, name).__wrapped__)
    afresh = _fields(mode_box_proof(*args, **BOX))
    assert not pb._REFINED
    _assert_same(kept, afresh)


@pytest.mark.parametrize("c", [3.7e4, -3.7e4, 1.0, -2.5e-300, 5e-324, 7.3e250, 0.0])
def test_a_constant_numerator_sums_are_the_general_sums(c):
    """``_constant_abs`` is the Horner sums' value of a constant polynomial at finite
    points, bit for bit (the alias intervals of a grid: every sign of ``nu``, ``nu = 0``)."""
    M = 2**10
    om = 2 * np.pi * np.arange(M // 2 + 1) / M
    for k in (-2, 0, 3):
        span = fm._Span((om - np.pi / M + 2 * np.pi * k) / DT, (om + np.pi / M + 2 * np.pi * k)
                        / DT)
        num, an = np.array([c]), np.array([abs(c)])
        assert np.array_equal(pb._constant_abs(c, span.numax), pb._horner(an, span.numax))
        assert np.array_equal(pb._constant_abs(c, span.x), pb._abs_at_j(num, span.mid, span.x))
        den = np.array([1e-3, 2.0, -5e4])
        n_abs, _, dn1, _, pn, _ = span.sums(num, den)
        assert np.array_equal(n_abs, pb._abs_at_j(num, span.mid, span.x))
        assert np.array_equal(pn, pb._horner(an, span.numax))
        assert np.array_equal(dn1, np.zeros_like(span.numax))


def test_the_denominator_part_is_kept_per_denominator():
    """Two plants with one denominator share its entry, another denominator has its own,
    and the kept sums are those of a span that keeps nothing."""
    M = 2**10
    om = 2 * np.pi * np.arange(M // 2 + 1) / M
    lo, hi = (om - np.pi / M) / DT, (om + np.pi / M) / DT
    span = fm._Span(lo, hi)
    d1, d2 = np.array([1e-3, 2.0, -5e4]), np.array([1.1e-3, 2.0, -5e4])
    a, b, c = (span.sums(np.array([g]), d) for g, d in ((1.0, d1), (1.1, d1), (1.0, d2)))
    assert a[1] is b[1] and a[1] is not c[1]
    for got, den in ((a, d1), (c, d2)):
        ad = np.abs(den)
        want = (pb._abs_at_j(den, span.mid, span.x), pb._horner(np.polyder(ad), span.numax),
                pb._horner(ad, span.numax))
        for x, y in zip((got[1], got[3], got[5]), want, strict=True):
            assert np.array_equal(x, y)
    with pytest.raises(ValueError):
        a[1][0] = 0.0                              # kept arrays are read only


@pytest.mark.parametrize("leads", [(0, 0), (3, 0), (0, 5), (7, 2)])
def test_a_product_s_taps_and_tail_do_not_depend_on_the_leads(leads):
    """The one convolution the ILC delays share: ``multiply`` of the same taps with other
    leads gives the same taps and tail."""
    rng = np.random.default_rng(7)
    a, b = rng.standard_normal(40), rng.standard_normal(300)
    ref = multiply(Factor(a, 0, 1e-9), Factor(b, 0, 2e-9))
    got = multiply(Factor(a, leads[0], 1e-9), Factor(b, leads[1], 2e-9))
    assert np.array_equal(got.c, ref.c) and got.tail == ref.tail
    assert got.lead == sum(leads)
