"""The robust condition's cell bounds are the one sup engine's: checked against dense sweeps.

References are independent of the code under test: python-control's frequency response of
the system on a dense grid (``2^17`` points), and numpy sums of the FIR taps. Every dense
frequency lies in one cell of the engine's (coarse) grid, whose bound must be above the
value there; the grid values alone are not (so the comparison can fail).
"""

import control as ct
import numpy as np
import pytest

from liftedilc.certification.symbol import symbol_cell_bounds
from liftedilc.robust import _Grid
from liftedilc.robust_factors import cell_bounds, factor, multiply

W = np.linspace(0.0, np.pi, 2**17 + 1)


def _resonant():
    # zeta = 0.01 at 0.3 rad/sample: the peak is far narrower than the coarse grid.
    return ct.sample_system(ct.tf([0.09], [1, 0.006, 0.09]), 1.0, "zoh")


def _stabilized_unstable():
    # Open-loop pole at z = 1.2, unity feedback with gain 0.5: closed-loop pole at 0.95.
    return ct.feedback(0.5 * ct.tf([0.5], [1, -1.2], 1.0), 1)


PLANTS = {"stable resonance": _resonant, "stabilized unstable": _stabilized_unstable}


def _cell_of(M: int) -> np.ndarray:
    """Index of the cell ``|w - 2 pi i / M| <= pi / M`` holding each dense frequency."""
    return np.rint(W * M / (2 * np.pi)).astype(int)


@pytest.mark.parametrize("name", list(PLANTS))
def test_cell_bounds_lie_above_the_dense_frequency_response(name):
    T = PLANTS[name]()
    assert np.max(np.abs(ct.poles(T))) < 1
    f = factor(T)
    M = 1 << int(np.ceil(np.log2(max(2 * f.c.size, 256))))
    up, val = cell_bounds(f, M)
    dense = np.abs(ct.frequency_response(T, W).complex.ravel())
    cell = _cell_of(M)
    assert np.all(up[cell] >= dense), float(np.max(dense - up[cell]))
    # Close to the supremum (the engine's cell model is second order)...
    assert up.max() <= dense.max() * (1 + 1e-3)
    # ... and the values at the cells' centres are not a bound on the cells: the check
    # above can fail.
    assert np.any(val[cell] < dense)


def test_a_lead_is_a_two_sided_fir_symbol():
    rng = np.random.default_rng(3)
    c, lead = rng.standard_normal(9), 4
    k = np.arange(c.size) - lead
    dense = np.abs(np.exp(-1j * np.outer(W, k)) @ c)
    M = 32
    up = symbol_cell_bounds(c, M, lead=lead)[2]
    assert np.all(up[_cell_of(M)] >= dense)
    assert up.max() <= dense.max() * (1 + 0.2)          # a coarse grid of 32 points
    # The modulus does not depend on the lead: the same sup, up to the cell models.
    assert abs(symbol_cell_bounds(c, 1024, lead=lead)[2].max()
               - symbol_cell_bounds(c, 1024)[2].max()) <= 1e-3 * dense.max()


@pytest.mark.parametrize("name", list(PLANTS))
@pytest.mark.parametrize("gain, delay", [(1.0, 0), (0.7, 3)])
def test_combined_samples_bound_q_minus_gain_delay_p(name, gain, delay):
    # Q - k z^-d P (P = Q G L), every cell, from one evaluation of Q and P: the engine's
    # samples= path, as the robust condition and its margins use it.
    T = PLANTS[name]()
    q, lf = factor(([0.25, 0.5, 0.25], 1)), factor(([0.05, 0.3, 0.1], 1))
    P = multiply(q, multiply(factor(T), lf))
    M = 1 << int(np.ceil(np.log2(max(2 * P.c.size, 512))))
    f_up, f_grid = _Grid(q, P, None, M).arrays(gain, delay)
    z = np.exp(1j * W)
    Qw = 0.25 * z + 0.5 + 0.25 / z
    Lw = 0.05 * z + 0.3 + 0.1 / z
    Gw = ct.frequency_response(T, W).complex.ravel()
    dense = np.abs(Qw - gain * z ** (-delay) * Qw * Gw * Lw)
    cell = _cell_of(M)
    assert np.all(f_up[cell] >= dense), float(np.max(dense - f_up[cell]))
    assert f_up.max() <= dense.max() * (1 + 1e-3)
    assert f_grid.max() <= dense.max() * (1 + 1e-9)      # grid values: below the sup
    assert np.any(f_grid[cell] < dense)                  # and not a bound on their cells


def test_a_floor_keeps_the_maximum_and_every_bound():
    # floor=: the second model only where the linear bound exceeds it. The cells' bounds
    # stay above the dense values, the maximum is the same, the cells at or below the
    # floor are bounded by it.
    f = factor(_resonant())
    M = 1 << int(np.ceil(np.log2(2 * f.c.size)))
    full = symbol_cell_bounds(f.c, M)[2]
    level = 0.5 * float(full.max())
    up = symbol_cell_bounds(f.c, M, floor=level)[2]
    assert abs(up.max() - full.max()) <= 1e-14 * full.max()
    assert np.all(up >= full * (1 - 1e-14))
    assert np.all(up[up <= level] <= level) and np.any(up > full)
    dense = np.abs(ct.frequency_response(_resonant(), W).complex.ravel())
    assert np.all(up[_cell_of(M)] + f.tail >= dense)
