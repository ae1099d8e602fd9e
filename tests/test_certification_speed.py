"""Two-sided trial maps of pre-actuated FIR designs: no dense eigenvalue problem (issue 10).

The references are independent of the certifier: ``scipy.linalg.svdvals`` of the dense
matrix, and closed-form eigenvalues of tridiagonal Toeplitz matrices (``a + 2 b cos(k pi /
(N + 1))``, e.g. Smith, *Numerical Solution of PDEs*, or any text on Toeplitz matrices).
"""

import math

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla

from liftedilc import FIRLaw, Toeplitz, lift
from liftedilc.certification import certify, spectral_radius, verify_certificate
from liftedilc.certification.tolerances import RADIUS_EIG_MAX_N


def _pre_actuated_maps(N: int, lead: int = 20):
    """Error and input maps of a pre-actuated FIR law on a stable first-order plant."""
    G = lift(ct.tf([1.0], [0.01, 1.0]), N + lead, dt=1e-3).as_causal()
    k = np.arange(-lead, lead + 1)
    taps = np.exp(-((k - 2) ** 2) / 20.0)
    taps *= 1.5 / taps.sum()            # too much gain: ||T||_2 > 1 (a non-monotonic design)
    maps = FIRLaw(taps, lead=lead, N=N).trial_maps(G)
    return maps.error, maps.input


def _no_eigensolver(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a dense eigenvalue problem was solved")

    monkeypatch.setattr(np.linalg, "eig", refuse)
    monkeypatch.setattr(np.linalg, "eigvals", refuse)
    monkeypatch.setattr(np.linalg, "eigvalsh", refuse)


def test_two_sided_maps_are_certified_without_an_eigenvalue_solver(monkeypatch):
    N = 600
    Te, Tu = _pre_actuated_maps(N)
    assert Te.is_toeplitz and not Te.is_lower_triangular
    refs = [float(sla.svdvals(Te.to_dense())[0]),
            float(sla.svdvals(Tu.matmat(np.eye(Tu.shape[0])))[0])]
    _no_eigensolver(monkeypatch)
    for T, sigma in zip((Te, Tu), refs, strict=True):
        cert = certify(T, dense=False)
        assert cert.lower <= sigma <= cert.upper
        assert cert.verdict == "not monotonic" and sigma > 1
        sr = cert.spectral_radius
        assert math.isnan(sr["value"]) and sr["lower"] is None
        assert "not computed" in sr["method"] and "Reichel & Trefethen" in sr["method"]
    # Toeplitz: the frequency bound is finite, and rho <= ||T||_2 <= it is recorded.
    cert = certify(Te, dense=False)
    assert cert.spectral_radius["upper"] == cert.upper
    monkeypatch.undo()
    assert verify_certificate(cert.to_dict()).ok


def test_upper_triangular_toeplitz_has_its_diagonal_as_exact_rho(monkeypatch):
    # An anti-causal band (G^T): triangular, every eigenvalue is the diagonal f_0 = 0.5.
    T = Toeplitz([3.0, 1.0, -0.5], lead=2, N=5000)
    _no_eigensolver(monkeypatch)
    r = spectral_radius(T)
    assert r.exact and r.value == r.lower == r.upper == 0.5
    cert = certify(T, dense=False)
    assert cert.verdict == "asymptotic only" and cert.rho == 0.5


def test_symmetric_toeplitz_rho_is_its_norm(monkeypatch):
    # Tridiagonal (a, b, b) = (0.5, 0.4, 0.4): rho = ||T||_2 = 0.5 + 0.8 cos(pi / (N + 1)).
    N = 1000
    assert N > RADIUS_EIG_MAX_N
    rho = 0.5 + 0.8 * math.cos(math.pi / (N + 1))
    _no_eigensolver(monkeypatch)
    cert = certify(Toeplitz([0.4, 0.5, 0.4], lead=1, N=N), dense=False)
    sr = cert.spectral_radius
    assert sr["lower"] <= rho <= sr["upper"] and sr["lower"] > 1
    assert cert.verdict == "divergent"


def test_small_nonnormal_maps_keep_the_eigenvalue_estimate():
    # Below the size limit nothing changes: eigenvalues with their Bauer-Fike estimate,
    # never an enclosure. Tridiagonal (a, b, c): eigenvalues a + 2 sqrt(b c) cos(k pi /
    # (N + 1)). Mildly non-normal (b / c = 1.25) and short: eig is accurate here; at N =
    # 200 with b / c = 2.5 it is off by 7e-4 (measured), which is why no verdict uses it.
    N = 30
    r = spectral_radius(Toeplitz([0.25, 0.5, 0.2], lead=1, N=N))
    true = 0.5 + 2 * math.sqrt(0.25 * 0.2) * math.cos(math.pi / (N + 1))
    assert r.value == pytest.approx(true, rel=1e-10)
    assert r.lower is None and r.upper is None and "estimate" in r.method
