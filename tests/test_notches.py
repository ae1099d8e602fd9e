"""Notches in the zero-phase Q-filter, and the synthesis that places them.

References, independent of the code under test: scipy's ``lfilter`` run forward and
backward (the zero-phase filter as engineers run it), dense numpy products and SVDs of
the lifted maps, a brute-force minimization over a polar grid of complex ``L`` (the
contraction floor), and ``freqz`` of the designed filter on dense grids.
"""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
import scipy.signal as sig

from liftedilc import certify, lift, q_filter
from liftedilc.certification.sections import section_bound
from liftedilc.errors import DesignCheckError, DimensionError, ParameterError
from liftedilc.laws.filters import notch_section, q_forward_filter
from liftedilc.laws.q_filtered import QFilteredLaw, q_filtered_map
from liftedilc.synthesis.notches import contraction_floor, fit_notch
from liftedilc.synthesis.robust_design import synthesize_robust_filter, window_map
from liftedilc.uncertainty import FRFData

DT = 1e-4


def _freqz(F, w):
    num, den = (np.ravel(v) for v in ct.tfdata(F)[:2])
    return sig.freqz(num, den, worN=w)[1]


def test_notch_section_is_bounded_by_one_zero_at_its_frequency_and_has_its_width():
    b, a = notch_section(1200.0, 60.0, dt=DT)
    w = np.linspace(0.0, np.pi, 200_001)
    h = np.abs(sig.freqz(b, a, worN=w)[1])
    assert h.max() <= 1.0 + 1e-12
    assert np.all(np.abs(np.roots(a)) < 1.0)
    f = w / (2 * np.pi * DT)
    assert h[np.argmin(np.abs(f - 1200.0))] < 1e-3
    # The 3 dB band (|H|^2 = 1/2) is 60 Hz wide (to the warping of the bilinear design).
    inside = f[h ** 2 < 0.5]
    assert inside.max() - inside.min() == pytest.approx(60.0, rel=0.02)


def test_bad_notches_are_refused_naming_the_value():
    with pytest.raises(ParameterError, match="Nyquist"):
        notch_section(6000.0, 10.0, dt=DT)
    with pytest.raises(DimensionError, match="notches"):
        q_forward_filter(2, 1000.0, [(600.0,)], dt=DT)


@pytest.mark.parametrize("lead", [0, 2])
def test_notched_zero_phase_q_is_forward_backward_lfilter(lead):
    """The lifted Q with a notch is filtfilt without padding (scipy, time domain), the
    operator the law runs, and its dense form F^T F."""
    n = 400
    Q = q_filter((2, 1500.0, [(1200.0, 60.0)]), n, dt=DT, zero_phase=True)
    F = q_forward_filter(2, 1500.0, [(1200.0, 60.0)], dt=DT)
    num, den = (np.ravel(v) for v in ct.tfdata(F)[:2])
    x = np.random.default_rng(3).standard_normal(n)
    ref = sig.lfilter(num, den, sig.lfilter(num, den, x)[::-1])[::-1]
    assert np.allclose(Q.matvec(x), ref, atol=1e-12)
    law = QFilteredLaw([0.3] * (lead + 2), lead, n - lead, Q=F, zero_phase=True)
    assert np.allclose(law.q_operator().to_dense(), Q.to_dense(), atol=1e-14)
    Fd = q_filter((2, 1500.0, [(1200.0, 60.0)]), n, dt=DT).to_dense()
    assert np.allclose(Q.to_dense(), Fd.T @ Fd, atol=1e-14)


def _loop(kind: str):
    s = ct.tf("s")
    if kind == "lag":
        return ct.c2d(ct.tf([2 * np.pi * 800.0], [1.0, 2 * np.pi * 800.0]), DT)
    if kind == "resonant":
        wn = 2 * np.pi * 600.0
        return ct.c2d(wn ** 2 / (s ** 2 + 2 * 0.05 * wn * s + wn ** 2), DT)
    # Open-loop unstable plant 1/(s - 300), stabilized by a proportional loop (K = 3000):
    # the ILC acts on the closed loop from setpoint to output.
    P = ct.c2d(ct.tf([1.0], [1.0, -300.0]), DT)
    return ct.feedback(3000.0 * P, 1)


@pytest.mark.parametrize("kind", ["lag", "resonant", "unstable, stabilized"])
def test_structured_bound_of_a_notched_q_filtered_map_against_the_dense_svd(kind):
    """certify's structured bound (trial-end term of rank order(F) + lead) with the extra
    notch sections: an upper bound of the dense norm. Looser than without notches (their
    long impulse responses widen the trial-end term: measured 0.711 against 0.669 on the
    lag at N = 1200)."""
    P = _loop(kind)
    assert np.max(np.abs(P.poles())) < 1
    F = q_forward_filter(2, 2000.0, [(1200.0, 80.0), (2500.0, 200.0)], dt=DT)
    N, lead = 600, 2
    g = lift(P, N + lead).column
    taps = np.array([0.05, 0.2, 0.5, 0.2, 0.05])
    T = q_filtered_map(taps, lead, F, g, N)
    Td = window_map(taps, lead, F, g, N)
    dense = np.linalg.norm(Td, 2)
    assert np.allclose(T.to_dense(), Td, atol=1e-12)
    b = section_bound(T)
    assert dense <= b.upper <= 1.1 * dense
    cert = certify(T)
    assert cert.lower <= dense <= cert.upper


@pytest.mark.parametrize("g, W, r, Lmax", [(0.8 - 0.3j, 0.1, 0.05, 10.0),
                                           (0.02j, 0.0, 0.0, 10.0),
                                           (1.0, 0.3, 0.9, 5.0),
                                           (0.5, 1.2, 0.0, 3.0)])
def test_contraction_floor_is_the_minimum_over_every_bounded_L(g, W, r, Lmax):
    rho = np.linspace(0.0, Lmax, 2001)
    th = np.linspace(-np.pi, np.pi, 721)
    L = (rho[:, None] * np.exp(1j * th[None, :])).ravel()
    brute = np.min(np.abs(1 - g * L) + W * np.abs(g * L) + r * np.abs(L))
    floor = float(contraction_floor([g], [W], [r], Lmax)[0])
    assert floor <= brute + 1e-12
    assert brute <= floor + 5e-3


def test_fit_notch_meets_its_level_on_the_band():
    f0, bw = fit_notch(2, 2400.0, (), (1150.0, 1250.0), 0.3, dt=DT)
    w = 2 * np.pi * np.linspace(1150.0, 1250.0, 501) * DT
    q = np.abs(_freqz(q_forward_filter(2, 2400.0, [(f0, bw)], dt=DT), w)) ** 2
    assert q.max() <= 0.3 + 1e-9
    assert fit_notch(2, 2400.0, (), (100.0, 4000.0), 0.3, dt=DT) is None   # too wide


def _lag():
    return ct.c2d(ct.tf([2 * np.pi * 800.0], [1.0, 2 * np.pi * 800.0]), DT)


def test_a_stated_band_gets_its_notch_and_the_design_stays_robust():
    G = _lag()
    d = synthesize_robust_filter(G, dt=DT, causal_taps=6, lead=1, q_cutoffs_hz=(1500.0,),
                                 band_hz=(5.0, 200.0), max_gain=10.0,
                                 notch_bands_hz=[(1100.0, 1300.0)], notch_depth=0.1)
    assert len(d.q_notches) == 1
    w = 2 * np.pi * np.linspace(1100.0, 1300.0, 801) * DT
    assert np.max(np.abs(_freqz(d.Q_forward, w)) ** 2) <= 0.1 + 1e-9
    # The robust claim on the nominal plant, against a dense sweep.
    w = np.linspace(1e-5, np.pi, 2 ** 17)
    gz = np.asarray(G(np.exp(1j * w))).ravel() * np.exp(1j * w)
    Lw = np.exp(-1j * np.outer(w, np.arange(d.taps.size) - d.lead)) @ d.taps
    sweep = np.max(np.abs(_freqz(d.Q_forward, w)) ** 2 * np.abs(1 - gz * Lw))
    assert sweep <= d.check.upper < 1
    assert "limited by nominal" in d.limiting


def test_no_candidate_is_refused_with_the_limiting_member_and_frequency():
    """An FRF whose radius exceeds the response everywhere: no Q with |Q(0)| = 1 passes."""
    G = _lag()
    om = np.linspace(0.01, np.pi, 200)
    resp = np.asarray(G(np.exp(1j * om))).ravel()
    frf = FRFData(om, resp, 2 * np.abs(resp))
    with pytest.raises(DesignCheckError, match=r"limited by the measured FRF near [0-9.]+ Hz"):
        synthesize_robust_filter(G, dt=DT, causal_taps=4, lead=1, q_cutoffs_hz=(500.0,),
                                 band_hz=(5.0, 200.0), uncertainty=[frf], max_gain=10.0,
                                 auto_notch=True)


def test_scenario_notch_keys_are_checked_and_build_the_notched_filter():
    from liftedilc.errors import ScenarioError
    from liftedilc.scenario.build import q_system
    from liftedilc.scenario.schema import parse_generic

    base = {"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": DT},
            "trial": {"N": 50, "dt": DT}}
    sc = parse_generic({**base, "law": {"type": "q-filtered", "taps": [0.5],
                                        "q_cutoff": 2000.0, "q_order": 2,
                                        "q_notches": [[1200.0, 60.0]]}})
    ref = q_forward_filter(2, 2000.0, [(1200.0, 60.0)], dt=DT)
    w = np.linspace(0.0, np.pi, 4001)
    assert np.allclose(_freqz(q_system(sc), w), _freqz(ref, w), atol=1e-13)
    ok = parse_generic({**base, "law": {"type": "p", "kp": 0.5},
                        "synthesis": {"notch_bands_hz": [[1100.0, 1300.0]],
                                      "notch_depth": 0.2, "auto_notch": False}})
    assert ok.synthesis["notch_bands_hz"] == [[1100.0, 1300.0]]
    for key, bad in (("notch_bands_hz", [[1300.0, 1100.0]]), ("notch_bands_hz", [1.0, 2.0]),
                     ("notch_bands_hz", [[100.0, 6000.0]]), ("notch_depth", 1.5),
                     ("auto_notch", "yes")):
        with pytest.raises(ScenarioError, match=f"\\[synthesis\\] {key}"):
            parse_generic({**base, "law": {"type": "p", "kp": 0.5},
                           "synthesis": {key: bad}})
