"""A flexible mode proven over its whole band, against dense sweeps finer than the proof.

References are independent of the proof: exact loops from python-control (``c2d`` of the
state-space models with the mode, ``feedback``) at swept mode parameters, their frequency
responses (by an eigendecomposition, checked against python-control below) on grids much
finer than the proof's FFT cells, ``|Q| |1 - z^-d g L|`` evaluated directly. Every swept
value must lie below the proof's bound **on its own frequency cell** (not only below the
supremum), and the supremum must be close to the sweep's.
"""

import math

import control as ct
import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from sweeps import fir, freq, with_mode

from liftedilc.apps.amb.box import mode_band_proof
from liftedilc.apps.amb.robust import bearing_loop
from liftedilc.errors import ParameterError, UnstableLoopError
from liftedilc.flexible_mode import (
    FlexibleMode,
    mode_condition,
    region_distance,
    region_image_max,
)
from liftedilc.synthesis.robust_design import zero_phase_butterworth

_freq, _fir, _with_mode = freq, fir, with_mode


def _check_sweep(res, loops, F, L, w, dt, shift, delays):
    """Every swept value below the proof's bound on its own cell; returns the sweep's max."""
    M = res.grid
    cell = np.rint(w * M / (2 * np.pi)).astype(int)
    q = np.abs(ct.frequency_response(F, w / dt).complex.ravel()) ** 2 if F is not None \
        else np.ones(w.size)
    Lw = _fir(L, w)
    worst = 0.0
    for T in loops:
        g = np.exp(1j * w * shift) * _freq(T, w)
        for d in delays:
            f = q * np.abs(1 - np.exp(-1j * w * d) * g * Lw)
            over = f - res.cell_upper[cell] * (1 + 1e-9) - 1e-12
            assert np.all(over <= 0), f"above the cell bound at w = {w[np.argmax(over)]}"
            worst = max(worst, float(f.max()))
    return worst


# -----------------------------------------------------------------------------------------
# the geometry
# -----------------------------------------------------------------------------------------
def _region_points(xl, yl, xr, yr, yt, n=400):
    """Dense points of the region's boundary and interior (``yt = inf`` cut far up)."""
    top = max(yl, yr) + 1e4 if math.isinf(yt) else yt
    s = np.linspace(0, 1, n)
    bottom = xl + s * (xr - xl) + 1j * (yl + s * (yr - yl))
    y_up = np.concatenate([np.geomspace(1e-6, 1.0, n), np.linspace(0, 1, 20 * n)])
    span = np.minimum(top - np.array([yl, yr]), 10.0)
    left = np.concatenate([xl + 1j * (yl + y_up * (top - yl)), xl + 1j * (yl + y_up * span[0])])
    right = np.concatenate([xr + 1j * (yr + y_up * (top - yr)),
                            xr + 1j * (yr + y_up * span[1])])
    upper = xl + s * (xr - xl) + 1j * top
    rng = np.random.default_rng(0)
    a, b = rng.random(2000), rng.random(2000) ** 3
    xs = xl + a * (xr - xl)
    ys = yl + a * (yr - yl)
    inner = xs + 1j * (ys + b * (top - ys))
    return np.concatenate([bottom, left, right, upper, inner])


@settings(max_examples=60, deadline=None)
@given(st.floats(-2, 2), st.floats(0, 2), st.floats(0.01, 3), st.floats(0, 2),
       st.one_of(st.just(math.inf), st.floats(0.1, 5)), st.complex_numbers(max_magnitude=4),
       st.complex_numbers(max_magnitude=4))
def test_region_image_max_against_dense_points(xl, yl, width, yr, dy, c, t):
    xr = xl + width
    yt = math.inf if math.isinf(dy) else max(yl, yr) + dy
    pts = _region_points(xl, yl, xr, yr, yt)
    dist = float(region_distance(*(np.array([v]) for v in (xl, yl, xr, yr, yt)),
                                 np.array([c]))[0])
    ref_dist = float(np.min(np.abs(pts - c)))
    # The distance: never above the dense one, and the dense one close to it.
    assert dist <= ref_dist + 1e-12
    assume(dist > 0.05)
    assert ref_dist <= dist + 0.02 * max(1.0, width)
    up = float(region_image_max(*(np.array([v]) for v in (xl, yl, xr, yr, yt, c, t)))[0])
    vals = np.abs(1 / (pts - c) - t)
    assert vals.max() <= up * (1 + 1e-9)
    assert up <= vals.max() * 1.02 + 1e-6            # and attained (up to the sampling)


@settings(max_examples=40, deadline=None)
@given(st.floats(-2, 2), st.floats(0.01, 2), st.floats(0.01, 3), st.floats(0.01, 2),
       st.floats(0.05, 5), st.complex_numbers(max_magnitude=4),
       st.complex_numbers(max_magnitude=4))
@example(xl=-0.375, yl=0.03125, width=1.0, yr=1.0, pb=2.0, c=-1 + 0j, t=0j)
def test_cone_region_against_dense_points(xl, yl, width, yr, pb, c, t):
    # The region of a participation cell (0, pb]: every z/p, z in the trapezoid, p <= pb.
    from liftedilc.flexible_mode import cone_distance, cone_image_max

    xr = xl + width
    # The geometry of a mode cell: 0 below the chord's line (x_r y_l >= x_l y_r).
    assume(xr * yl - xl * yr >= 0)
    pts = _region_points(xl, yl, xr, yr, math.inf, 100)
    lam = np.concatenate([np.linspace(1, 4, 150), np.geomspace(4, 1e3, 50)]) / pb
    pts = (pts[None, :] * lam[:, None]).ravel()
    a, b = (xl + 1j * yl) / pb, (xr + 1j * yr) / pb
    dl = 1j if xl >= 0 else a / abs(a)
    dr = b / abs(b) if xr >= 0 else 1j
    # Its boundary too, densely (the chord and the two rays: points of the region, where an
    # analytic 1/(z - c) - t takes its largest modulus); the scaled trapezoids alone can
    # miss the closest point by 20 % (hypothesis found xl = -0.375, yl = 1/32, pb = 2).
    r = np.concatenate([np.linspace(0, 10, 20001), np.geomspace(10, 1e4, 200)])
    pts = np.concatenate([pts, a + np.linspace(0, 1, 4001) * (b - a), a + r * dl, b + r * dr])
    A = [np.array([v]) for v in (a, b, dl, dr)]
    dist = float(cone_distance(*A, np.array([c]))[0])
    assert dist <= float(np.min(np.abs(pts - c))) + 1e-12
    assume(dist > 0.05)
    up = float(cone_image_max(*A, np.array([c]), np.array([t]))[0])
    vals = np.abs(1 / (pts - c) - t)
    assert vals.max() <= up * (1 + 1e-9)
    assert up <= vals.max() * 1.05 + 1e-3          # and attained (up to the sampling)


# -----------------------------------------------------------------------------------------
# generic plants
# -----------------------------------------------------------------------------------------
W0, DT5 = 2 * np.pi * 300.0, 1e-5


def _first_order_loop(m, kp=2.0):
    Pd = ct.c2d(ct.ss(_with_mode(ct.tf([W0], [1, W0]), m)), DT5)
    return ct.feedback(kp * Pd, 1), ct.feedback(kp, Pd)


def test_stable_first_order_plant_bound_against_a_finer_sweep():
    # Q = 1, L = 0.3 on 2 x P with a mode anywhere in 2.0-2.1 kHz, zeta >= 0.05, p = 0.1
    # (measured: proof 1.0550 at 2^16 cells of 1.5 Hz, sweep 1.0547).
    mode = FlexibleMode((2000.0, 2100.0), 0.05, (0.1, 0.1))
    L = (np.array([0.3]), 0)
    res = mode_condition(ct.tf([W0], [1, W0]), _first_order_loop, 1.0, L, mode, dt=DT5,
                         grid=2**16)
    w = np.unique(np.concatenate([np.linspace(0, np.pi, 2**12),
                                  2 * np.pi * DT5 * np.linspace(100.0, 400.0, 2**12)]))
    loops = [_first_order_loop((f, z, 0.1))[0] for f in np.linspace(2000, 2100, 11)
             for z in (0.05, 0.07, 0.3)]
    sweep = _check_sweep(res, loops, None, L, w, DT5, 1, (0,))
    assert sweep <= res.upper <= 1.002 * sweep


DT4 = 1e-4
_A, _WC = 2 * np.pi * 10, 2 * np.pi * 60
_PU = ct.tf([1.0], [1, 0, -_A**2])          # open-loop unstable (a pole at +10 Hz)
_K = ct.tf([_WC**2 + _A**2 + 2 * _WC / DT4, -2 * _WC / DT4], [1, 0], DT4)   # digital PD


def _unstable_loop(m):
    Pd = ct.c2d(ct.ss(_with_mode(_PU, m)), DT4) * ct.tf([1], [1, 0], DT4)   # loop delay 1
    return ct.ss(ct.feedback(Pd * _K, 1)), ct.ss(ct.feedback(_K, Pd))


def test_open_loop_unstable_plant_under_digital_pd_against_a_finer_sweep():
    # A mode anywhere in 600-700 Hz (zeta >= 0.01, p = 0.1) near the loop's edge: the
    # condition fails and the sup is very sensitive to the damping (1.99 at zeta = 0.01,
    # 1.73 at 0.0101: a nearly unstable mode); measured 2.0029 (2^16 cells) against 1.9937.
    F, qf = zero_phase_butterworth(2, 400.0, dt=DT4)
    L = (np.array([0.5]), 0)
    mode = FlexibleMode((600.0, 700.0), 0.01, (0.1, 0.1))
    res = mode_condition(_PU, _unstable_loop, qf, L, mode, dt=DT4, loop_delay=1,
                         ilc_delay=1, grid=2**16)
    assert not res.holds
    w = np.unique(np.concatenate([np.linspace(0, np.pi, 2**12),
                                  2 * np.pi * DT4 * np.linspace(590.0, 600.0, 2**12)]))
    loops = [_unstable_loop((f, z, 0.1))[0] for f in (600.0, 600.5, 602.0, 650.0)
             for z in (0.01, 0.0105)]
    sweep = _check_sweep(res, loops, F, L, w, DT4, 2, (0, 1))
    assert sweep <= res.upper <= 1.01 * sweep


def test_participation_interval_reaching_zero_against_a_finer_sweep():
    # p in [0, 0.1] on the PD-stabilized unstable plant: one cell (its region is exact),
    # the bound close to the worst swept participation's.
    F, qf = zero_phase_butterworth(2, 400.0, dt=DT4)
    L = (np.array([0.5]), 0)
    mode = FlexibleMode((600.0, 620.0), 0.01, (0.0, 0.1))
    res = mode_condition(_PU, _unstable_loop, qf, L, mode, dt=DT4, loop_delay=1, grid=2**16)
    w = np.unique(np.concatenate([np.linspace(0, np.pi, 2**12),
                                  2 * np.pi * DT4 * np.linspace(590.0, 600.0, 2**12)]))
    loops = [_unstable_loop((f, z, p))[0] for f in (600.0, 610.0) for z in (0.01, 0.02)
             for p in (0.001, 0.03, 0.07, 0.1)]
    sweep = _check_sweep(res, loops, F, L, w, DT4, 2, (0,))
    assert sweep <= res.upper <= 1.01 * sweep


_WR = 2 * np.pi * 100.0
_PR = ct.tf([_WR**2], [1, 2 * 0.05 * _WR, _WR**2])   # stable, lightly damped


def _resonant_loop(m, kp=0.5):
    Pd = ct.c2d(ct.ss(_with_mode(_PR, m)), DT4)
    return ct.ss(ct.feedback(kp * Pd, 1)), ct.ss(ct.feedback(kp, Pd))


def test_lightly_damped_plant_non_collocated_interval_against_a_finer_sweep():
    # p in [-0.15, -0.05] (an interval: its bounding box), zeta in [0.02, 0.1] (a finite
    # top), 800-900 Hz; Q 2nd order at 300 Hz, L = 0.4 one sample ahead.
    F, qf = zero_phase_butterworth(2, 300.0, dt=DT4)
    L = (np.array([0.4, 0.0]), 1)
    mode = FlexibleMode((800.0, 900.0), 0.02, (-0.15, -0.05), zeta_max=0.1)
    res = mode_condition(_PR, _resonant_loop, qf, L, mode, dt=DT4, grid=2**15, p_ratio=1.25)
    w = np.unique(np.concatenate([np.linspace(0, np.pi, 2**12),
                                  2 * np.pi * DT4 * np.linspace(50.0, 1000.0, 2**12),
                                  2 * np.pi * DT4 * np.linspace(100.0, 200.0, 2**12)]))
    loops = [_resonant_loop((f, z, p))[0] for f in np.linspace(800, 900, 6)
             for z in (0.02, 0.05, 0.1) for p in (-0.15, -0.1, -0.05)]
    sweep = _check_sweep(res, loops, F, L, w, DT4, 1, (0,))
    print(f"lightly damped plant: proof {res.upper:.5f}, sweep {sweep:.5f}")
    assert sweep <= res.upper <= 1.05 * sweep


# -----------------------------------------------------------------------------------------
# the bearing
# -----------------------------------------------------------------------------------------
def _v03():
    import json
    from pathlib import Path

    d = json.loads((Path(__file__).resolve().parents[1] / "examples" / "data"
                    / "bearing_designs.json").read_text())["v0.3"]
    F, qf = zero_phase_butterworth(d["q_order"], d["q_cutoff_hz"], dt=DT5)
    return F, qf, (np.array(d["taps"]), d["lead"])


def test_bearing_mode_band_proof_bounds_a_finer_sweep():
    # The shipped filter (v0.3), the collocated +10 % mode over 1100-1110 Hz (where the
    # mode sets the sup), every damping >= 0.005; sweep 11 x 3 modes, 0.005 Hz apart near
    # the peak (the proof's cells: 0.38 Hz).
    F, qf, L = _v03()
    res = mode_band_proof(qf, L, (1100.0, 1110.0), 0.005, 0.1)
    assert res.holds and not res.refused
    w = np.unique(np.concatenate([np.linspace(0, np.pi, 2**12),
                                  2 * np.pi * DT5 * np.linspace(1080.0, 1100.0, 2**12)]))
    loops = [bearing_loop(mode=(f, z, 0.1)).setpoint_to_x
             for f in np.linspace(1100.0, 1110.0, 11) for z in (0.005, 0.0055, 0.02)]
    sweep = _check_sweep(res.check, loops, F, L, w, DT5, 1, (0,))
    print(f"bearing mode band {res.upper:.5f} ({res.seconds:.1f} s), sweep {sweep:.5f}")
    assert sweep <= res.upper <= 1.01 * sweep


def test_bearing_corner_with_loop_delay_and_heavily_damped_modes():
    # The heavy corner (mass x1.8, R x0.8, sensor x0.9, amplifier, one sample of loop delay,
    # shifted as the nominal loop) with +4 %: limited by a heavily damped mode off its
    # resonance (measured: proof 0.93978, sweep 0.93706 at zeta = 1, 403 Hz). "zeta >=
    # 0.005" includes zeta = 1 and 5: the proof's region is open upwards.
    F, qf, L = _v03()
    kw = {"mass": 1.8, "resistance": 0.8, "sensor_gain": 0.9, "amplifier_hz": 5000.0,
          "loop_delay": 1}
    res = mode_band_proof(qf, L, (1100.0, 1300.0), 0.005, 0.04, ilc_delay=1, grid=2**17,
                          **kw)
    assert res.holds
    w = np.unique(np.concatenate([np.linspace(0, np.pi, 2**12),
                                  2 * np.pi * DT5 * np.linspace(300.0, 500.0, 2**12)]))
    loops = [bearing_loop(1.8, 0.8, 5000.0, 1, sensor_gain=0.9, mode=(f, z, 0.04))
             .setpoint_to_x for f in (1100.0, 1200.0, 1300.0) for z in (0.005, 0.2, 1.0, 5.0)]
    sweep = _check_sweep(res.check, loops, F, L, w, DT5, 1, (0, 1))
    assert sweep <= res.upper <= 1.01 * sweep


def test_bearing_non_collocated_mode_at_the_light_rotor_is_never_certified():
    # Measured (docs/theory/parameter-boxes.md): p = -0.1 at mass x0.7 makes the inner loop
    # unstable across the band.
    _, qf = zero_phase_butterworth(4, 1000.0, dt=DT5)
    res = mode_band_proof(qf, (np.array([0.3]), 0), (1196.0, 1200.0), 0.005, -0.1,
                          mass=0.7, grid=2**14)
    assert not res.holds
    assert "inner loop is unstable" in res.refused[0] and "mass x0.7" in res.refused[0]


def test_an_unstable_anchor_is_refused():
    # p = -1.5: a zero in the right half plane; gain 5 closes an unstable loop.
    def loop_at(m):
        T, V = _first_order_loop(m, kp=5.0)
        return T, V
    mode = FlexibleMode((2000.0, 2010.0), 0.002, (-1.5, -1.5))
    with pytest.raises(UnstableLoopError, match="unstable"):
        mode_condition(ct.tf([W0], [1, W0]), loop_at, 1.0, ([0.3], 0), mode, dt=DT5,
                       grid=2**12)


def test_a_set_with_unstable_members_but_a_stable_anchor_is_refused():
    # PD-stabilized unstable plant, p = 0.11: the loop is unstable with a mode at f_n <= 600
    # Hz, stable above 625 Hz (python-control poles). The band 550-750 Hz has a stable
    # anchor (650 Hz) and unstable members: nothing may be certified.
    for f, stable in ((575.0, False), (650.0, True)):
        T, _ = _unstable_loop((f, 0.01, 0.11))
        assert (np.max(np.abs(np.linalg.eigvals(T.A))) < 1) == stable
    mode = FlexibleMode((550.0, 750.0), 0.01, (0.11, 0.11))
    with pytest.raises(UnstableLoopError, match="no proof that every mode"):
        mode_condition(_PU, _unstable_loop, 1.0, ([0.5], 0), mode, dt=DT4, loop_delay=1,
                       grid=2**14)


def test_a_loop_that_is_not_around_the_plant_is_refused():
    mode = FlexibleMode((2000.0, 2010.0), 0.05, (0.1, 0.1))
    with pytest.raises(ParameterError, match="unity feedback"):
        # The loop has no delay; one sample is claimed.
        mode_condition(ct.tf([W0], [1, W0]), _first_order_loop, 1.0, ([0.3], 0), mode,
                       dt=DT5, loop_delay=1, grid=2**12)


@pytest.mark.parametrize("kwargs", [
    {"band_hz": (1300.0, 1100.0), "zeta_min": 0.005, "participation": (0.1, 0.1)},
    {"band_hz": (1100.0, 1300.0), "zeta_min": 0.0, "participation": (0.1, 0.1)},
    {"band_hz": (1100.0, 1300.0), "zeta_min": 0.005, "participation": (-0.1, 0.1)},
    {"band_hz": (1100.0, 1300.0), "zeta_min": 0.005, "participation": (0.0, 0.0)},
    {"band_hz": (1100.0, 1300.0), "zeta_min": 0.005, "participation": (0.1, 0.1),
     "zeta_max": 0.001},
])
def test_flexible_mode_rejects_bad_sets(kwargs):
    with pytest.raises(ParameterError):
        FlexibleMode(**kwargs)


def test_eigen_frequency_response_matches_python_control():
    T = bearing_loop(mode=(1200.0, 0.005, 0.1)).setpoint_to_x
    w = np.linspace(0.01, 3.0, 300)
    ref = ct.frequency_response(T, w / DT5).complex.ravel()
    assert np.max(np.abs(_freq(T, w) - ref)) <= 1e-8 * np.max(np.abs(ref))


def test_scenario_mode_proof_record_and_claim():
    # The acceptance step of `liftedilc synthesize` on the shipped filter: the record in
    # filter.json and the claim line (every participation 0..+10 %: 0.976179; exactly
    # +10 %: 0.976158, as measured in the synthesis run).
    import json
    from pathlib import Path
    from types import SimpleNamespace

    from liftedilc.apps.amb.box import scenario_mode_proof
    from liftedilc.apps.amb.design import amb_feedback
    from liftedilc.apps.amb.model import AMB_DEFAULT
    from liftedilc.apps.amb.synthesize import _mode_claim

    d = json.loads((Path(__file__).resolve().parents[1] / "examples" / "data"
                    / "bearing_designs.json").read_text())["v0.3"]
    design = SimpleNamespace(q_order=d["q_order"], q_cutoff_hz=d["q_cutoff_hz"], dt=DT5,
                             taps=np.array(d["taps"]), lead=d["lead"], figures={})
    o = SimpleNamespace(mode_band_hz=(1100.0, 1300.0), mode_zeta=0.005,
                        mode_participation=0.1, ilc_delay=1)
    sc = SimpleNamespace(params=AMB_DEFAULT, dt=DT5, feedback=amb_feedback(AMB_DEFAULT, dt=DT5))
    said = []
    rec = scenario_mode_proof(o, sc, design, said.append)
    assert rec["holds"] and abs(rec["upper"] - 0.976179) < 1e-5 and not rec["refused"]
    assert rec["participation"] == [0.0, 0.1]
    assert "proven over the whole band" in said[0]
    design.figures["mode_band_proof"] = rec
    said = _mode_claim(design)
    assert "proves ROBUST monotonic convergence" in said[0]
    assert "ILC delay 0..1, at the nominal loop, without an unmodelled-lag disk" in said[0]
    # The combination with the box is not proven: the claim must say so, and that verify
    # does not recompute this record.
    assert "not claimed: the mode together with" in said[1]
    assert "liftedilc verify recomputes the mode proofs" in said[1]
    assert scenario_mode_proof(SimpleNamespace(mode_band_hz=None), sc, design, said.append) \
        is None
