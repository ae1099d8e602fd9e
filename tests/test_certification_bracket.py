"""Bracket tightness on a lightly damped plant (issue 10): refinement at the resonance.

The map is ``T = Q (I - G)`` with ``G`` the ZOH lift of a ``zeta = 0.01`` resonance at a
quarter of the sampling rate and ``Q`` a first-order low-pass. The bracket cannot be
narrower than ``sup |T(e^jw)| - ||T_N||_2``, about ``(pi / (N zeta w_n T_s))^2 / 2`` (the
sine-window loss): ``5e-7`` at ``N = 2e5``. Independent references: the symbol evaluated by
``scipy.signal.freqz`` on the column.
"""

import control as ct
import numpy as np
import scipy.signal as sig

from liftedilc import CausalToeplitz, lift
from liftedilc.certification import certify
from liftedilc.operators.statespace import realization


def _resonant_map(N: int) -> CausalToeplitz:
    wn, zeta = 2 * np.pi * 250, 0.01
    G = lift(ct.tf([wn**2], [1, 2 * zeta * wn, wn**2]), N, dt=1e-3).as_causal()
    b = 0.9
    Q = CausalToeplitz((1 - b) * b ** np.arange(N),
                       realization=realization(b, 1.0, (1 - b) * b, 1 - b))
    return Q @ (CausalToeplitz.identity(N) - G)


def test_resonance_bracket_is_within_1e6_even_on_a_capped_grid():
    N = 200_000
    T = _resonant_map(N)
    # |p_N| near the resonance (w = pi/2), by freqz on the column: a lower bound on the sup.
    w = np.linspace(np.pi / 2 - 0.05, np.pi / 2 + 0.05, 20001)
    _, h = sig.freqz(T.column[:5000], worN=w)
    peak = float(np.max(np.abs(h)))
    for max_grid in (2**22, 2**14):     # 2^14: the uniform grid cannot resolve the peak
        cert = certify(T, dense=False, lanczos=False, max_grid=max_grid)
        assert cert.upper >= peak * (1 - 1e-12)
        assert cert.lower <= peak
        assert (cert.upper - cert.lower) / cert.lower <= 1e-6


def test_locally_refined_bound_is_above_the_true_supremum():
    # Sharp peaks (poles at radius 0.999): the coarse grid is refined at the peak only.
    # Reference: |p| on a fine grid (5e-8 rad/sample) around the peak, by freqz.
    from liftedilc.certification import polynomial_sup_bound

    rng = np.random.default_rng(1)
    for _ in range(5):
        theta = rng.uniform(0.1, 3.0)
        k = np.arange(6000)
        c = 0.999**k * np.cos(theta * k + rng.uniform(0, np.pi)) + 0.01 * rng.standard_normal(
            6000) * 0.99**k
        b = polynomial_sup_bound(c, max_grid=2**14)
        assert "refined" in b.method
        w = np.linspace(b.omega_peak - 1e-4, b.omega_peak + 1e-4, 4001)
        _, h = sig.freqz(c, worN=w)
        true = float(np.max(np.abs(h)))
        assert true <= b.upper <= true * (1 + 1e-8)
