"""A flexible mode proven over (f_n, zeta, p) cells, against dense sweeps finer than the grid.

References are independent of the cover: exact loops from python-control (``c2d`` of the
state-space models, ``feedback``) at swept mode parameters, their frequency responses on a
grid much finer than the proof's FFT grid, ``|Q| |1 - g L|`` evaluated directly.
"""

import control as ct
import numpy as np
import pytest

from liftedilc.apps.amb.box import mode_band_proof, mode_cells
from liftedilc.apps.amb.robust import bearing_loop
from liftedilc.parameter_box import RationalFamily, vertex_cover
from liftedilc.robust import robust_condition
from liftedilc.synthesis.robust_design import zero_phase_butterworth
from liftedilc.uncertainty import ParametricSet

DT = 1e-5


def _fir(L, w):
    taps, lead = L
    return np.exp(-1j * np.outer(w, np.arange(len(taps)) - lead)) @ np.asarray(taps)


def _freq(sys, w):
    """``C (zI - A)^-1 B + D`` on the unit circle by an eigendecomposition of ``A`` (numpy;
    python-control's Horner loop is 50x slower for these sweeps)."""
    s = ct.ss(sys)
    lam, V = np.linalg.eig(np.asarray(s.A))
    cv = np.asarray(s.C) @ V
    vb = np.linalg.solve(V, np.asarray(s.B))
    z = np.exp(1j * w)
    return ((cv[0] * vb[:, 0])[None, :] / (z[:, None] - lam[None, :])).sum(axis=1) \
        + float(np.asarray(s.D)[0, 0])


def _sweep(loops, F, L, w):
    q = np.abs(ct.frequency_response(F, w / DT).complex.ravel()) ** 2
    Lw = _fir(L, w)
    worst = 0.0
    for T in loops:
        g = np.exp(1j * w) * _freq(T, w)
        worst = max(worst, float(np.max(q * np.abs(1 - g * Lw))))
    return worst


def test_mode_cells_cover_the_physical_cells():
    boxes = mode_cells((1100.0, 1300.0), (0.005, 0.01), (0.1, 0.1), (4, 2, 1))
    assert len(boxes) == 8
    for f in np.linspace(1100.0, 1300.0, 17):
        for z in np.geomspace(0.005, 0.01, 5):
            a, b = (2 * np.pi * f) ** 2, 2 * z * 2 * np.pi * f
            assert any(lo[0] <= a * (1 + 1e-12) and a <= hi[0] * (1 + 1e-12)
                       and lo[1] <= b * (1 + 1e-12) and b <= hi[1] * (1 + 1e-12)
                       for lo, hi in boxes)


@pytest.mark.slow
def test_bearing_mode_band_proof_bounds_a_finer_sweep():
    # The shipped filter (v0.3), the collocated +10 % mode over 4 Hz at the band edge
    # (where the mode sets the sup: 0.958 at 1100 Hz; above 1.15 kHz the sup, 0.7136, is
    # set away from the mode).
    import json
    from pathlib import Path

    d = json.loads((Path(__file__).resolve().parents[1] / "examples" / "data"
                    / "bearing_designs.json").read_text())["v0.3"]
    F, qf = zero_phase_butterworth(d["q_order"], d["q_cutoff_hz"], DT)
    L = (np.array(d["taps"]), d["lead"])
    band, zeta, part = (1100.0, 1104.0), (0.005, 0.0055), (0.1, 0.1)
    res = mode_band_proof(qf, L, band, zeta, part, cells=(8, 2, 1), grid=2**14)
    assert not res.refused and res.members >= 8 * 2
    # Sweep finer in f_n (1/6 Hz against 1/2 Hz cells) and zeta than the proof's grid,
    # frequencies 0.012 Hz apart in 1.0-1.4 kHz (the proof's FFT cells: 6.1 Hz).
    w = np.unique(np.concatenate([np.linspace(0, np.pi, 2**13),
                                  2 * np.pi * DT * np.linspace(1000.0, 1400.0, 2**15)]))
    loops = [bearing_loop(mode=(f, z, 0.1)).setpoint_to_x
             for f in np.linspace(*band, 25) for z in np.geomspace(*zeta, 5)]
    sweep = _sweep(loops, F, L, w)
    print(f"mode band proof {res.upper:.5f} ({res.seconds:.1f} s), sweep {sweep:.5f}")
    assert res.upper >= sweep
    assert res.upper <= 1.5 * sweep        # and not vacuous


def _generic_family():
    # P = w0 / (s + w0) (s^2 + b s + (1 + p) a) / (s^2 + b s + a), theta = (a, b, p).
    w0 = 2 * np.pi * 300.0

    def coefficients(th):
        a, b, p = th
        return np.polymul([w0], [1.0, b, (1 + p) * a]), np.polymul([1.0, w0], [1.0, b, a])
    return RationalFamily(coefficients, ("a", "b", "p")), w0


def _generic_loop(th, w0, kp=2.0):
    a, b, p = th
    P = ct.tf(np.polymul([w0], [1.0, b, (1 + p) * a]), np.polymul([1.0, w0], [1.0, b, a]))
    Pd = ct.c2d(ct.ss(P), DT, "zoh")
    return ct.feedback(kp * Pd, 1), ct.feedback(kp, Pd)


def _generic_proof_and_sweep(cells, sweep_counts):
    fam, w0 = _generic_family()
    kp = 2.0
    band, zeta, part = (2000.0, 2020.0), (0.05, 0.06), (0.05, 0.15)
    boxes = mode_cells(band, zeta, part, cells)
    members, refused = vertex_cover(fam, boxes, lambda th: _generic_loop(th, w0, kp), DT,
                                    k=kp, M=2**13)
    assert not refused
    F, qf = zero_phase_butterworth(2, 3000.0, DT)
    L = (np.array([0.3]), 0)
    chk = robust_condition(members[0][2], qf, L, [ParametricSet(
        tuple(m[2] for m in members), labels=tuple(m[0] for m in members),
        radii=tuple(m[3] for m in members))], margins=False)
    w = np.unique(np.concatenate([np.linspace(0, np.pi, 2**12),
                                  2 * np.pi * DT * np.linspace(1900.0, 2100.0, 2**13)]))
    loops = []
    nf, nz, npp = sweep_counts
    for f in np.linspace(*band, nf):
        for z in np.geomspace(*zeta, nz):
            for p in np.linspace(*part, npp):
                wn = 2 * np.pi * f
                loops.append(_generic_loop((wn**2, 2 * z * wn, p), w0, kp)[0])
    return chk.upper, _sweep(loops, F, L, w)


def test_generic_plant_vertex_cover_bounds_a_finer_sweep():
    # 2 x 1 x 2 cells against 7 x 4 x 7 modes (measured: 1.864 against 0.934).
    upper, sweep = _generic_proof_and_sweep((2, 1, 2), (7, 4, 7))
    assert sweep <= upper <= 2.05 * sweep


@pytest.mark.slow
def test_generic_plant_vertex_cover_is_tight_on_finer_cells():
    # 4 x 2 x 4 cells against 9 x 5 x 9 modes (measured: 0.98364 against 0.93371).
    upper, sweep = _generic_proof_and_sweep((4, 2, 4), (9, 5, 9))
    print(f"generic proof {upper:.5f}, sweep {sweep:.5f}")
    assert sweep <= upper <= 1.1 * sweep


def test_an_unstable_member_is_refused_by_name():
    # p = -1.5: a zero in the right half plane; gain 5 closes an unstable loop (its
    # poles, from python-control, at |z| = 1.023).
    fam, w0 = _generic_family()
    boxes = mode_cells((2000.0, 2010.0), (0.002, 0.0025), (-1.5, -1.5), (1, 1, 1))

    def loop_at(th):
        T, V = _generic_loop(th, w0, 5.0)
        if np.max(np.abs(np.linalg.eigvals(ct.ss(T).A))) >= 1:
            from liftedilc.errors import UnstableLoopError
            raise UnstableLoopError(f"theta {th}: unstable")
        return T, V
    members, refused = vertex_cover(fam, boxes, loop_at, DT, k=5.0, M=2**12)
    assert members == [] and len(refused) == 1 and "unstable" in refused[0]


def test_bearing_non_collocated_mode_at_the_light_rotor_is_never_certified():
    # Measured (docs/theory/parameter-boxes.md): p = -0.1 at mass x0.7 makes the inner loop
    # unstable across the band.
    _, qf = zero_phase_butterworth(4, 1000.0, DT)
    res = mode_band_proof(qf, (np.array([0.3]), 0), (1196.0, 1200.0), (0.005, 0.0055),
                          (-0.1, -0.1), cells=(1, 1, 1), mass=0.7)
    assert not res.holds and res.members == 0
    assert "inner loop is unstable" in res.refused[0] and "mass x0.7" in res.refused[0]


def test_eigen_frequency_response_matches_python_control():
    T = bearing_loop(mode=(1200.0, 0.005, 0.1)).setpoint_to_x
    w = np.linspace(0.01, 3.0, 300)
    ref = ct.frequency_response(T, w / DT).complex.ravel()
    assert np.max(np.abs(_freq(T, w) - ref)) <= 1e-8 * np.max(np.abs(ref))
