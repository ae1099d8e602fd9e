"""The one sup-on-a-grid engine against a brute-force dense-grid numpy evaluation.

Symbols of lightly damped (zeta = 0.001) SISO and 2 x 2 systems: the reference is
``sigma_max`` on a 2^18-point FFT grid, then by direct numpy summation on grids zoomed in
three times around the best grid points (final spacing ~5e-10 rad/sample; closed-form 2 x 2
singular values). The reference is a value of the symbol, so it is below the supremum: the engine's
bound must be above it (soundness) and within 1e-8 of it (tightness).
"""

from __future__ import annotations

import numpy as np
import pytest

from liftedilc.certification import polynomial_sup_bound
from liftedilc.certification.blocks import matrix_symbol_bound
from liftedilc.certification.symbol import symbol_sup_bound


def _sigma_max(P: np.ndarray) -> np.ndarray:
    """Largest singular value of each 1 x 1 or 2 x 2 matrix (closed form, not the SVD)."""
    if P.shape[-2:] == (1, 1):
        return np.abs(P[..., 0, 0])
    f2 = np.sum(np.abs(P) ** 2, axis=(-2, -1))
    det = P[..., 0, 0] * P[..., 1, 1] - P[..., 0, 1] * P[..., 1, 0]
    return np.sqrt((f2 + np.sqrt(np.maximum(f2 * f2 - 4 * np.abs(det) ** 2, 0.0))) / 2)


def _brute_force_sup(H: np.ndarray) -> float:
    """``sigma_max`` on a 2^18-point FFT grid, then zoomed (201 points, 3 times, each over
    two spacings of the last grid) around the best 3 grid points, by numpy sums."""
    n, p, m = H.shape
    M = 2**18
    s = _sigma_max(np.fft.rfft(H, M, axis=0))
    best = float(np.max(s))
    k = np.arange(n)
    flat = H.reshape(n, p * m)
    for i in np.argsort(s)[-3:]:
        centre, half = 2 * np.pi * i / M, 2 * np.pi / M
        for _ in range(3):
            w = np.linspace(centre - half, centre + half, 201)
            vals = _sigma_max((np.exp(-1j * np.outer(w, k)) @ flat).reshape(-1, p, m))
            j = int(np.argmax(vals))
            best = max(best, float(vals[j]))
            centre, half = w[j], 2 * (w[1] - w[0])
    return best


def _modal_taps(n: int, zeta: float, wn_dt: float, C, B) -> np.ndarray:
    """Markov parameters ``C A^(k-1) B`` of a discrete lightly damped oscillator (x2 modes)."""
    out = np.zeros((n,) + (C.shape[0], B.shape[1]))
    r = np.exp(-zeta * wn_dt)
    blocks = []
    for scale in (1.0, 1.37):
        th = wn_dt * scale * np.sqrt(1 - zeta**2)
        rr = r ** scale
        blocks.append(rr * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]]))
    A = np.zeros((4, 4))
    A[:2, :2], A[2:, 2:] = blocks
    X = B.copy()
    out[0] = 0.05 * np.eye(C.shape[0], B.shape[1])
    for k in range(1, n):
        out[k] = C @ X
        X = A @ X
    return out


@pytest.mark.parametrize("wn_dt", [0.3, 2.0])
def test_siso_lightly_damped_against_brute_force(wn_dt):
    k = np.arange(4000)
    r = np.exp(-0.001 * wn_dt)
    c = r**k * np.sin(wn_dt * k) + 0.02 * 0.9**k
    ref = _brute_force_sup(c.reshape(-1, 1, 1))
    b = polynomial_sup_bound(c)
    assert ref <= b.upper <= ref * (1 + 1e-8)
    assert abs(b.omega_peak - wn_dt) < 0.01          # the resonance is where the peak is
    # The same engine through the block name, on the 1 x 1 taps.
    assert matrix_symbol_bound(c.reshape(-1, 1, 1)).upper == b.upper


@pytest.mark.parametrize("wn_dt", [0.5, 2.0])
def test_two_by_two_lightly_damped_against_brute_force(wn_dt):
    rng = np.random.default_rng(3)
    C = rng.standard_normal((2, 4))
    B = rng.standard_normal((4, 2))
    H = _modal_taps(5000, 0.001, wn_dt, C, B)
    ref = _brute_force_sup(H)
    b = symbol_sup_bound(H)
    assert ref <= b.upper <= ref * (1 + 1e-8)


def test_flat_all_pass_symbol_is_tight():
    # A delay: |p| = 1 everywhere with a fast phase. The second-order Gram model is exact
    # here (the first-order model in p would need ~1e7 cells).
    c = np.zeros(64)
    c[-1] = 1.0
    b = polynomial_sup_bound(c)
    assert 1.0 <= b.upper <= 1 + 1e-9
    H = np.zeros((64, 2, 2))
    H[-1] = [[0.6, -0.8], [0.8, 0.6]]           # orthogonal: sigma_max = 1 at every w
    # Every cell is "hot" on a flat symbol and the refinement budget (SVD cost per point)
    # ends first: rigorous, looser.
    assert 1.0 <= symbol_sup_bound(H).upper <= 1 + 1e-3


def test_cell_bounds_cover_a_dense_evaluation_of_every_cell():
    # Per-cell bounds (uniform grid and given cells) against numpy at 17 points per cell.
    from liftedilc.certification.symbol import symbol_cell_bounds

    k = np.arange(300)
    c = 0.98**k * np.cos(0.9 * k)
    for cells in (symbol_cell_bounds(c, 1024),
                  symbol_cell_bounds(c, centres=np.linspace(0.5, 1.3, 200), radius=2e-3)):
        centres, radius, upper, _ = cells
        w = centres[:, None] + radius[:, None] * np.linspace(-1, 1, 17)[None, :]
        vals = np.abs(np.exp(-1j * w[..., None] * k) @ c)
        assert np.all(vals.max(axis=1) <= upper)
