"""A notched zero-phase Q at the bearing's 100 kHz (synthesis/robust_design.py).

The product's one realization (a 6th-order companion form with its poles near z = 1)
overflowed in its tail bound's contraction test: 2**21 taps, a NaN tail and LAPACK's
"illegal value" messages. The factor is now formed from the sections when the direct
expansion fails. Reference: ``|F(e^jw)|^2`` by ``scipy.signal.freqz`` of the filter's
polynomials (no realization), and the filter's notch and DC values by their definition.
"""

from __future__ import annotations

import math
import warnings
from fractions import Fraction

import control as ct
import numpy as np
import scipy.signal as sig

from liftedilc.certification.blocks import block_realization_tail_bound
from liftedilc.operators.statespace import realization
from liftedilc.synthesis.robust_design import zero_phase_butterworth


def test_a_notched_q_at_100_khz_has_a_finite_tail_and_its_filter_s_magnitude():
    dt, M = 1e-5, 1 << 16
    with warnings.catch_warnings():
        warnings.simplefilter("error")             # no overflow warning on the way
        F, Q = zero_phase_butterworth(4, 1000.0, dt=dt, notches=((600.0, 300.0),))
    assert math.isfinite(Q.tail) and Q.tail < 1e-8 and Q.c.size < 2**15
    num, den = (np.ravel(a) for a in (F.num[0][0], F.den[0][0]))
    w = 2 * np.pi * np.arange(M // 2 + 1) / M
    ref = np.abs(sig.freqz(num, den, worN=w)[1]) ** 2
    got = Q.values(M)
    # Not to Q.tail: the factor is formed from the sections, whose product differs from
    # the convolved polynomial by 2.4e-7 at DC (what is left of the gap of
    # docs/tolerances.md; without a notch the factor meets its polynomial, below).
    assert np.max(np.abs(got - ref)) <= 2e-6
    # DC exactly (the polynomials at z = 1 in rational arithmetic: freqz's own cancellation
    # there is 2.3e-7). It is 1 - 2.4e-7, not 1: the rounding of convolving the sections'
    # coefficients into one polynomial moves this ill-conditioned filter that much.
    dc = (sum(map(Fraction, num.tolist())) / sum(map(Fraction, den.tolist()))) ** 2
    assert abs(float(dc) - 1) < 1e-6 and abs(got[0] - float(dc)) <= 2e-6
    f600 = int(round(600 * dt * M))
    assert abs(got[f600]) < 1e-3                   # the notch (grid point 1.5 Hz away)


def test_an_overflowing_contraction_test_gives_an_infinite_not_a_nan_tail():
    # The same filter as one transfer function: its balanced companion form's powers
    # overflow before they contract. inf is a true bound; NaN was no bound at all.
    F, _ = zero_phase_butterworth(4, 1000.0, dt=1e-5, notches=((600.0, 300.0),))
    s = ct.tf2ss(F)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        bound = block_realization_tail_bound(realization(s.A, s.B, s.C, s.D), 100)
    assert bound == math.inf


def test_the_low_pass_q_at_100_khz_meets_its_polynomials_within_its_tail():
    """The 4th-order 1 kHz Butterworth at 100 kHz, no notch (the bearing's Q): its factor
    was 7.0e-7 off at DC (the expansion by matrix powers, tests/test_markov_route.py) with
    a tail of 6.4e-11. Reference: the polynomials' DC in rational arithmetic, and freqz."""
    dt, M = 1e-5, 1 << 16
    F, Q = zero_phase_butterworth(4, 1000.0, dt=dt)
    num, den = (np.ravel(a) for a in (F.num[0][0], F.den[0][0]))
    dc = float((sum(map(Fraction, num.tolist())) / sum(map(Fraction, den.tolist()))) ** 2)
    got = Q.values(M)
    assert abs(got[0] - dc) <= Q.tail < 1e-10
    w = 2 * np.pi * np.arange(1, M // 2 + 1) / M
    ref = np.abs(sig.freqz(num, den, worN=w)[1]) ** 2
    # freqz's own cancellation near DC is ~1e-10 here: the tail plus that.
    assert np.max(np.abs(got[1:] - ref)) <= Q.tail + 1e-9
