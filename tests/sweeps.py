"""Independent references for the mode proofs' tests: exact loops' frequency responses.

Not the code under test: numpy's eigendecomposition of python-control state-space models
(checked against python-control in tests/test_mode_band.py) and FIR responses written out.
"""

import control as ct
import numpy as np


def freq(sys, w):
    """``C (zI - A)^-1 B + D`` on the unit circle by an eigendecomposition of ``A`` (numpy;
    python-control's Horner loop is 50x slower for these sweeps)."""
    s = ct.ss(sys)
    lam, V = np.linalg.eig(np.asarray(s.A))
    cv = np.asarray(s.C) @ V
    vb = np.linalg.solve(V, np.asarray(s.B))
    z = np.exp(1j * w)
    return ((cv[0] * vb[:, 0])[None, :] / (z[:, None] - lam[None, :])).sum(axis=1) \
        + float(np.asarray(s.D)[0, 0])


def fir(L, w):
    """``z^lead sum_k c_k z^-k`` at ``z = e^{jw}``."""
    taps, lead = L
    return np.exp(-1j * np.outer(w, np.arange(len(taps)) - lead)) @ np.asarray(taps)


def with_mode(P, m):
    """``P (1 + p w_n^2 / (s^2 + 2 zeta w_n s + w_n^2))`` for ``m = (f_n, zeta, p)``."""
    if m is None:
        return P
    wn = 2 * np.pi * m[0]
    return P * ct.tf([1, 2 * m[1] * wn, (1 + m[2]) * wn**2], [1, 2 * m[1] * wn, wn**2])
