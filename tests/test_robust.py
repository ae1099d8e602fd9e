"""Tests of the robust monotonic convergence condition and margins (liftedilc.robust).

References are independent: python-control evaluates each transfer function at 2e5
frequencies (``G(z)`` at ``z = e^{jw}``, times ``z`` for the lifted shift of these
relative-degree-1 plants), and the bound must lie above that dense maximum and close to it.
"""

import control as ct
import numpy as np
import pytest
import scipy.signal as sig
from numpy.testing import assert_allclose

from liftedilc import ParameterError
from liftedilc.errors import SystemTypeError, UnstableLoopError
from liftedilc.operators.statespace import realization
from liftedilc.robust import compute_margins, factor, robust_condition
from liftedilc.uncertainty import (
    FRFData,
    InputDelay,
    MultiplicativeWeight,
    ParametricSet,
    uncertainty_from_record,
)

W_DENSE = np.linspace(0.0, np.pi, 200001)
Z = np.exp(1j * W_DENSE)


def _fir(taps, lead, z):
    k = np.arange(len(taps)) - lead
    return sum(t * z ** (-float(kk)) for t, kk in zip(taps, k, strict=True))


def _resonant(zeta=0.01, wn=0.3):
    # A lightly damped pair sampled at dt = 1: the peak is far narrower than a coarse grid.
    s = ct.tf([wn**2], [1, 2 * zeta * wn, wn**2])
    return ct.sample_system(s, 1.0, "zoh")


PLANTS = {
    "first order": ct.tf([0.5], [1, -0.5], 1.0),
    "resonance zeta=0.01": _resonant(),
    "two poles, one zero": ct.tf([0.2, 0.1], [1, -1.2, 0.45], 1.0),
}


@pytest.mark.parametrize("name", list(PLANTS))
def test_bound_lies_above_the_dense_maximum_and_close_to_it(name):
    G = PLANTS[name]
    L = ([0.05, 0.3, 0.1], 1)
    Qtaps = ([0.25, 0.5, 0.25], 1)
    chk = robust_condition(G, Qtaps, L, margins=False)
    dense = np.max(np.abs(_fir(*Qtaps, Z)) * np.abs(1 - Z * G(Z) * _fir(*L, Z)))
    assert chk.upper >= dense
    assert chk.upper - dense <= 1e-4 * dense, (chk.upper, dense)


def test_multiplicative_weight_system_and_table():
    G = PLANTS["two poles, one zero"]
    L = ([0.3], 0)
    W = ct.tf([0.5, -0.4], [1, -0.2], 1.0)          # rises towards Nyquist
    dense = np.max(np.abs(1 - Z * G(Z) * 0.3) + np.abs(Z * G(Z) * 0.3 * W(Z)))
    chk = robust_condition(G, 1.0, L, [MultiplicativeWeight(W)], margins=False)
    assert dense <= chk.upper <= dense * (1 + 1e-4)
    # The same weight as a coarse table: an envelope, so the bound can only be larger.
    om = np.linspace(0, np.pi, 40)
    tab = MultiplicativeWeight((om, np.abs(W(np.exp(1j * om)))))
    chk_t = robust_condition(G, 1.0, L, [tab], margins=False)
    assert chk_t.upper >= dense


def test_delays_and_parametric_members_are_each_checked_exactly():
    G = PLANTS["first order"]
    members = ParametricSet((ct.tf([0.6], [1, -0.5], 1.0), ct.tf([0.4], [1, -0.45], 1.0)),
                            labels=("gain +20 %", "slower pole"))
    chk = robust_condition(G, 1.0, ([0.5], 0), [InputDelay(2), members], margins=False)
    assert len(chk.members) == 3 * 3
    ref = 0.0
    for P in (G, *members.plants):
        for d in range(3):
            ref = max(ref, np.max(np.abs(1 - 0.5 * Z * P(Z) * Z ** (-d))))
    assert ref <= chk.upper <= ref * (1 + 1e-4)
    assert "delay" in chk.worst.label


def test_margins_match_a_brute_force_search():
    G = PLANTS["first order"]
    L = ([0.5], 0)                       # lifted plant z G: |1 - 0.5 z G| <= 0.834
    m = compute_margins(G, 1.0, L)
    Lz = _fir(*L, Z)

    def sup(gain=1.0, d=0):
        return np.max(np.abs(1 - gain * Z * G(Z) * Z ** (-d) * Lz))

    d_ref = -1
    while sup(d=d_ref + 1) < 1:
        d_ref += 1
    assert m["delay_margin"] == d_ref
    lo, hi = m["gain_margin"]
    # Any positive gain below the upper edge converges here (1 - k G L is a contraction
    # for small k > 0 because Re(G L) > 0 everywhere), but k = 0 does not (|1 - 0| = 1):
    # the lower end is the smallest gain tried, 2^-20, and it passes.
    assert lo == 2.0**-20 and sup(lo) < 1 and sup(0.0) == 1
    assert sup(hi * 0.999) < 1          # inside: converges
    assert sup(hi * 1.01) >= 1          # just outside: does not
    assert_allclose(m["robust_margin"], 1 - sup(), atol=1e-4)


def test_frf_data_is_evaluated_only_at_its_points():
    G = PLANTS["first order"]
    om = np.linspace(0.05, np.pi, 30)
    frf = FRFData(om, G(np.exp(1j * om)), radius=0.01)
    chk = robust_condition(G, 1.0, ([0.5], 0), [frf], margins=False)
    zz = np.exp(1j * om)
    ref = np.max(np.abs(1 - 0.5 * zz * G(zz)) + 0.01 * 0.5)
    assert_allclose(chk.frf["max"], ref, rtol=1e-12)
    assert "measured frequencies only" in chk.frf["note"]


def test_records_round_trip():
    W = ct.tf([0.5, -0.4], [1, -0.2], 1.0)
    for u in (InputDelay(3), MultiplicativeWeight(W),
              MultiplicativeWeight((np.array([0, np.pi]), np.array([0.1, 1.0]))),
              ParametricSet((PLANTS["first order"],), labels=("p",)),
              FRFData(np.array([0.1, 1.0]), np.array([1 + 1j, 0.5]), 0.1)):
        back = uncertainty_from_record(u.record())
        assert back.record() == u.record()


def test_bad_input():
    with pytest.raises(UnstableLoopError, match="not stable"):
        factor(ct.tf([1], [1, -1.5], 1.0))
    with pytest.raises(SystemTypeError, match="factor"):
        factor("L")
    with pytest.raises(ParameterError, match="cover"):
        MultiplicativeWeight((np.array([0.1, 1.0]), np.array([1.0, 1.0])))
    with pytest.raises(ParameterError, match="stable"):
        MultiplicativeWeight(ct.tf([1], [1, -2.0], 1.0))
    with pytest.raises(ParameterError, match="at least one"):
        ParametricSet(())


def _naive_cell_bound(q, qlead, g, gtail, lt, llead, d, wtab, M):
    """The rigorous bound's definition, on one full grid of M points, with numpy only.

    ``f = |Q (1 - z^-d g L)| + |Q g L| W``: on each cell ``|w - w_i| <= pi/M`` a polynomial
    ``p`` obeys ``|p| <= max|p_i +- h p'_i| + h^2/2 sum k^2 |p_k|`` (plus its tail); the
    weight is the table's largest value over the cell (its two bracketing points and any
    inside). A generous 1e-9 covers the FFT rounding and tail allowances.
    """
    P = np.convolve(q, np.convolve(g, lt))          # offsets k - (qlead + llead)
    lead = qlead + llead
    kP = np.arange(P.size) - lead + d               # z^-d shifts the offsets by d
    kq = np.arange(q.size) - qlead
    lo, hi = min(kP.min(), kq.min()), max(kP.max(), kq.max())
    k = np.arange(lo, hi + 1)
    f = np.zeros(k.size)
    f[kq - lo] += q
    f[kP - lo] -= P
    h, om = np.pi / M, 2 * np.pi * np.arange(M // 2 + 1) / M

    def cells(c, kk, tail):
        def dft(x):                                  # sum_k x_k e^{-j w_i k}, k wrapped mod M
            buf = np.zeros(M, dtype=complex)
            np.add.at(buf, np.mod(kk, M), x)
            return np.fft.fft(buf)[: M // 2 + 1]
        v, dv = dft(c), dft(-1j * kk * c)
        return (np.maximum(np.abs(v + h * dv), np.abs(v - h * dv))
                + 0.5 * h * h * np.sum(kk**2 * np.abs(c)) + tail + 1e-9)

    tail = gtail * np.sum(np.abs(q)) * np.sum(np.abs(lt))
    wo, wm = wtab
    # Cells narrower than the table spacing hold at most one table point inside.
    assert 2 * h < np.min(np.diff(wo))
    i0 = np.clip(np.searchsorted(wo, om - h, side="right") - 1, 0, wo.size - 1)
    i1 = np.clip(np.searchsorted(wo, om + h, side="left"), 0, wo.size - 1)
    env = np.maximum.reduce([wm[i0], wm[i1], wm[np.minimum(i0 + 1, i1)]])
    return float(np.max(cells(f, k, tail) + cells(P, kP, tail) * env))


@pytest.mark.parametrize("local", [False, True])
def test_fast_bound_is_between_the_dense_maximum_and_the_naive_full_grid_bound(local, monkeypatch):
    # Lightly damped members and a delay: the bound needs fine cells near each peak;
    # local=True makes robust_condition refine only the undecided cells (direct evaluation)
    # from its first grid on, local=False leaves its choice (here: whole FFT grids).
    import liftedilc.robust as rb
    monkeypatch.setattr(rb, "LOCAL_REFINE_FACTOR", 1e12 if local else 0.0)
    G = _resonant(0.01, 0.3)
    members = ParametricSet((_resonant(0.02, 0.33), _resonant(0.015, 0.27)),
                            labels=("a", "b"))
    wo = np.linspace(0.0, np.pi, 8193)              # fine table: cells down to 2^-18
    wtab = (wo, 0.02 + 0.3 * (wo / np.pi) ** 2)
    Q, L = ([0.25, 0.5, 0.25], 1), ([0.05, 0.3, 0.1], 1)
    rtol = 1e-7                                     # tight: several refinements
    chk = robust_condition(G, Q, L, [InputDelay(1), members, MultiplicativeWeight(wtab)],
                           margins=False, grid_rtol=rtol)
    assert len(chk.members) == 6
    qz, lz = _fir(*Q, Z), _fir(*L, Z)
    W_at = np.interp(W_DENSE, *wtab)               # the table's own values (below its envelope)
    for m, (P, d) in zip(chk.members, [(p, d) for p in (G, *members.plants) for d in (0, 1)],
                         strict=True):
        num, den = (np.ravel(x) for x in ct.tfdata(ct.tf(P)))
        gz = Z * sig.freqz(num, den, worN=W_DENSE)[1]   # lifted: shift of one sample
        dense = np.max(np.abs(qz) * (np.abs(1 - Z ** (-d) * gz * lz) + np.abs(gz * lz) * W_at))
        assert m.upper >= dense, (m.label, m.upper, dense)
        # The naive bound on the full grid of the member's finest cells; the lifted
        # impulse response g_k = h_{k+1} and its tail bound from factor().
        S = ct.ss(P)                                 # z G(z) = C A (zI - A)^-1 B + C B
        gf = factor(realization(S.A, S.B, S.C @ S.A, S.C @ S.B))
        ref = _naive_cell_bound(np.array(Q[0]), Q[1], gf.c, gf.tail, np.array(L[0]), L[1], d,
                                wtab, m.grid_size)
        # The engine's cell model (the smaller of a Gram and a linear model, curvature at
        # the cell) is never looser than this linear one on the same finest grid; cells
        # kept at a coarser level were within rtol of the grid maximum (<= ref).
        assert m.upper <= ref * (1 + 2 * rtol), (m.label, m.upper, ref)
