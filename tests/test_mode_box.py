"""The flexible mode together with a parameter box, against dense sweeps inside the cells.

References are independent of the proof (:mod:`sweeps`): exact loops built by
python-control at parameter points *between* the proof's vertices, with modes swept over
the band (``bearing_loop(..., mode=...)``: the flexible plant's state-space model, ZOH,
the nominal controller), their responses on fine frequency grids, and ``|Q| |1 - z^-d g
L|`` written out. Every swept value must lie below the proof's bound on its own frequency
cell, and the supremum must be close to the sweep's.
"""

import dataclasses
import itertools
import json
import math
import re
import time
from pathlib import Path

import control as ct
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from sweeps import fir, freq, with_mode

from liftedilc.apps.amb.mode_box import mode_box_proof
from liftedilc.apps.amb.robust import bearing_loop
from liftedilc.errors import UnstableLoopError
from liftedilc.flexible_mode import FlexibleMode, mode_loop_bounds
from liftedilc.parameter_box import deviation_variation
from liftedilc.robust_members import _shifted
from liftedilc.synthesis.robust_design import zero_phase_butterworth

DT = 1e-5
DESIGNS = Path(__file__).resolve().parents[1] / "examples" / "data" / "bearing_designs.json"


def _shipped():
    d = json.loads(DESIGNS.read_text())["v0.3"]
    F, qf = zero_phase_butterworth(d["q_order"], d["q_cutoff_hz"], dt=DT)
    return F, qf, (d["taps"], d["lead"])


def _sweep_grid(M, band_hz):
    """Grid points everywhere plus a fine grid around the band (rad/sample)."""
    coarse = 2 * np.pi * np.arange(0, M // 2 + 1, 8) / M
    f = np.linspace(band_hz[0] / 1.3, band_hz[1] * 1.3, 6000)
    return np.unique(np.concatenate([coarse, 2 * np.pi * f * DT]))


def _sweep(res, F, L, band, M, masses, sensors):
    """The largest swept factor; asserts every value below the bound on its own cell."""
    w = _sweep_grid(M, band)
    cell = np.rint(w * M / (2 * np.pi)).astype(int)
    q = np.abs(ct.frequency_response(F, w / DT).complex.ravel()) ** 2
    Lw = fir(L, w)
    shift = _shifted(bearing_loop(dt=DT).setpoint_to_x, None, DT)[1]
    worst = 0.0
    points = itertools.product(masses, sensors, (band[0], 1196.0, band[1]),
                               (0.005, 0.05, 0.5, 2.0), (0.02, 0.04))
    for m, k, fn, z, p in points:
        T = bearing_loop(m, 1.0, dt=DT, sensor_gain=k, mode=(fn, z, p)).setpoint_to_x
        g = np.exp(1j * w * shift) * freq(T, w)
        for d in (0, 1):
            f = q * np.abs(1 - np.exp(-1j * w * d) * g * Lw)
            over = f - res.cell_upper[cell] * (1 + 1e-9)
            assert np.all(over <= 0), (m, k, fn, z, p, d, w[np.argmax(over)])
            worst = max(worst, float(f.max()))
    return worst


def test_mode_box_against_sweep_inside_the_cells():
    """Mass x0.95..x1.05 and sensor x0.975..x1.025 (one cell each, about a box cell of
    the acceptance), the shipped law, every collocated mode up to 4 % in 1150-1250 Hz with
    zeta >= 0.005, ILC delay 0..1: 288 exact loops at interior points and the cell's
    corners, on 7 800 frequencies."""
    F, qf, L = _shipped()
    band, M = (1150.0, 1250.0), 2**15
    res = mode_box_proof(qf, L, band, 0.005, (0.0, 0.04), mass=(0.95, 1.05),
                         resistance=(1.0, 1.0), sensor=(0.975, 1.025), cells=(1, 1, 1),
                         amplifier_hz=None, loop_delay=0, lag_hz=None, ilc_delay=1, grid=M)
    assert res.refused == () and res.vertices == 4 and res.cells == 1
    worst = _sweep(res, F, L, band, M, (0.95, 0.98, 1.02, 1.05), (0.975, 1.01, 1.025))
    # Measured: proof 0.76480 (vertices 0.75866 + interpolation near 616 Hz), sweep
    # 0.75332; a cell twice as wide adds 0.132 instead of 0.011 (E_2 grows as h^2).
    print(f"mode x box: proof {res.upper:.5f}, sweep {worst:.5f}")
    assert worst <= res.upper < worst * 1.03, (worst, res.upper)


def test_mode_box_splits_the_cells_that_reach_the_level():
    """The cell twice as wide (mass x0.9..x1.1, sensor x0.95..x1.05): one cell gives 0.84876
    (vertices 0.7452 + interpolation 0.1036 near 473 Hz); asked to split what reaches 0.8,
    4 leaves on 9 vertices give 0.78849 (the vertices' own 0.78391 + 0.0046), and exact
    loops inside every leaf stay below it."""
    F, qf, L = _shipped()
    band, M = (1150.0, 1250.0), 2**15
    kw = dict(mass=(0.9, 1.1), resistance=(1.0, 1.0), sensor=(0.95, 1.05), cells=(1, 1, 1),
              amplifier_hz=None, loop_delay=0, lag_hz=None, ilc_delay=1, grid=M)
    one = mode_box_proof(qf, L, band, 0.005, (0.0, 0.04), depth=0, **kw)
    split = mode_box_proof(qf, L, band, 0.005, (0.0, 0.04), refine=0.8, depth=2, **kw)
    assert one.cells == 1 and split.cells > 1 and split.vertices > one.vertices
    assert split.upper < one.upper - 0.05, (split.upper, one.upper)
    worst = _sweep(split, F, L, band, M, (0.9, 0.96, 1.03, 1.1), (0.95, 1.01, 1.05))
    assert worst <= split.upper


def test_mode_box_refuses_an_unstable_vertex_by_name():
    """The non-collocated -10 % mode destabilizes the light rotor's inner loop (mass x0.7;
    tests/test_mode_band.py): never certified, the vertex is named."""
    _, qf, L = _shipped()
    res = mode_box_proof(qf, L, (1196.0, 1200.0), 0.005, -0.1, mass=(0.7, 0.75),
                         resistance=(1.0, 1.0), sensor=(1.0, 1.0), cells=(1, 1, 1),
                         amplifier_hz=None, loop_delay=0, lag_hz=None, grid=2**15)
    assert not res.holds and math.isinf(res.upper)
    assert "mass x0.7" in res.refused[0] and "unstable" in res.refused[0]


def _first_order_loops(k, m, w0=2 * np.pi * 300.0, K=2.0):
    """``K k w0 / (s + w0)`` (or, with ``w0 < 0``, the unstable ``K k |w0| / (s - |w0|)``
    under gain 2 with a lead) with a mode, unity feedback, ZOH at DT."""
    P = with_mode(ct.tf([k * abs(w0)], [1, w0]), m)
    Pd = ct.c2d(ct.ss(P), DT)
    return ct.feedback(K * Pd, 1), ct.feedback(K, Pd)


@pytest.mark.parametrize("w0", [2 * np.pi * 300.0, -2 * np.pi * 100.0])
def test_mode_loop_bounds_against_members(w0):
    """``|S_theta / S_c|`` and ``|eta|`` of members within the gain deviation, with modes
    over the band, below the bounds on their own cells; stable and open-loop-unstable
    first-order plants under a proportional loop."""
    M, mode = 2**14, FlexibleMode((2000.0, 2200.0), 0.05, (0.0, 0.1))
    plant = ct.tf([abs(w0)], [1, w0])          # the controller (gain 2) is in the loop
    b = mode_loop_bounds(plant, lambda m: _first_order_loops(1.0, m, w0), mode, dt=DT,
                         deviation=([0.1 * abs(w0)], [0.0, 0.0]), grid=M)
    w = np.linspace(1e-4, np.pi, 20000)
    cell = np.rint(w * M / (2 * np.pi)).astype(int)
    S_c = 1 - freq(_first_order_loops(1.0, None, w0)[0], w)
    ratio = 0.0
    for k, fn, z, p in itertools.product((0.9, 1.0, 1.1), (2000.0, 2090.0, 2200.0),
                                         (0.05, 0.3), (0.03, 0.1)):
        S = 1 - freq(_first_order_loops(k, (fn, z, p), w0)[0], w)
        r = np.abs(S / S_c)
        assert np.all(r <= b.w_upper[cell] * (1 + 1e-9)), (k, fn, z, p)
        assert np.all(np.abs(1 - S / S_c) <= b.one_minus_w_upper[cell] * (1 + 1e-9))
        ratio = max(ratio, float((r / b.w_upper[cell]).max()))
        wn = 2 * np.pi * fn
        eta = np.abs(p * wn**2 / (wn**2 - (w / DT) ** 2 + 2j * z * wn * w / DT))
        assert np.all(eta <= b.eta_upper[cell] * (1 + 1e-9))
    assert b.stability_margin > 0 and ratio > 0.5, ratio     # not vacuous


def test_mode_loop_bounds_refuses_a_cell_too_wide():
    """The unstable plant ``k |w0| / (s - |w0|)`` under gain 2 is unstable for ``k < 1/2``:
    a gain deviation of +-60 % holds such members, and the proof refuses the cell."""
    mode = FlexibleMode((2000.0, 2200.0), 0.05, (0.0, 0.1))
    w0 = -2 * np.pi * 100.0
    with pytest.raises(UnstableLoopError, match="no proof that every mode"):
        mode_loop_bounds(ct.tf([-w0], [1, w0]), lambda m: _first_order_loops(1.0, m, w0),
                         mode, dt=DT, deviation=([0.6 * -w0], [0.0, 0.0]), grid=2**14)


def test_deviation_variation_against_sampled_plants():
    """Plants with random coefficients inside the deviations of an open-loop-unstable
    second-order plant: ``|P_d - P_d^c|`` (python-control c2d) below the bound per cell."""
    num, den = np.array([3.0e4]), np.array([1.0, 40.0, -2.5e5])
    dn, dd = np.array([1.5e3]), np.array([0.05, 2.0, 1.0e4])
    M, dt = 2**12, 1e-4
    a = deviation_variation(num, den, (dn, dd), dt=dt, M=M)
    z = np.exp(2j * np.pi * np.arange(M // 2 + 1) / M)
    Pc = ct.c2d(ct.tf(num, den), dt)(z)
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(40):
        n = num + dn * rng.uniform(-1, 1, dn.size)
        d = den + dd * rng.choice([-1.0, 1.0], dd.size)       # the corners: the largest
        diff = np.abs(ct.c2d(ct.tf(n, d), dt)(z) - Pc)
        assert np.all(diff <= a), int(np.argmax(diff - a))
        worst = max(worst, float((diff / a).max()))
    assert worst > 0.3, worst                                  # the bound is not vacuous


@pytest.mark.slow
def test_scenario_mode_box_option_and_its_claim():
    """``[synthesis] mode_box_participation``: the synthesis step proves the mode with the
    (here small) box and the claim says so in words; without it, the claim says what is
    not claimed. Bad input: one error naming the key and the value."""
    from types import SimpleNamespace

    from liftedilc.apps.amb.design import amb_feedback
    from liftedilc.apps.amb.mode_box import scenario_mode_proofs
    from liftedilc.apps.amb.model import AMB_DEFAULT
    from liftedilc.apps.amb.scenariofile import ScenarioError, parse_scenario
    from liftedilc.apps.amb.synthesize import _mode_claim

    d = json.loads(DESIGNS.read_text())["v0.3"]
    design = SimpleNamespace(q_order=d["q_order"], q_cutoff_hz=d["q_cutoff_hz"], dt=DT,
                             taps=np.array(d["taps"]), lead=d["lead"], figures={})
    o = SimpleNamespace(mode_band_hz=(1150.0, 1250.0), mode_zeta=0.005,
                        mode_participation=0.1, ilc_delay=1, mode_box_participation=0.03,
                        robust_mass=(0.95, 1.05), robust_resistance=None,
                        robust_sensor=(1.0, 1.0), box_cells=(1, 1, 1), amplifier_hz=None,
                        loop_delay=0, lag_hz=None)
    sc = SimpleNamespace(params=AMB_DEFAULT, dt=DT, feedback=amb_feedback(AMB_DEFAULT, dt=DT))
    said = []
    rec = scenario_mode_proofs(o, sc, design, said.append)
    box = rec["with_box"]
    assert box["holds"] and box["participation"] == [0.0, 0.03] and box["vertices"] == 2
    from liftedilc.apps.amb.mode_box import start_scenario_mode_proofs

    bg = start_scenario_mode_proofs(o, sc, design, said.append)()["with_box"]   # a worker
    assert {**bg, "seconds": 0} == {**box, "seconds": 0}
    assert "waiting for its worker processes" in said[-2]
    assert box["vertex_upper"] <= box["upper"] < 1
    assert "together with the box: proven" in said[-1]
    design.figures["mode_band_proof"] = rec
    claim = _mode_claim(design)
    assert "mode_band_proof.with_box proves ROBUST" in claim[1]
    assert "+0..+0.03 together with every bearing of the box, ILC delay 0..1" in claim[1]
    assert "ILC delay 0..1, at the nominal loop, without an unmodelled-lag disk" in claim[0]
    del rec["with_box"]
    assert "not claimed: the mode together with" in _mode_claim(design)[1]
    with pytest.raises(ScenarioError, match=r"mode_box_participation = 0.04 needs mode_band"):
        parse_scenario({"preset": "tang2019-physical",
                        "synthesis": {"mode_box_participation": 0.04}})
    with pytest.raises(ScenarioError, match=r"mode_box_participation must be a number"):
        parse_scenario({"preset": "tang2019-physical", "synthesis": {
            "mode_box_participation": 1.5, "mode_band_hz": [1100, 1300],
            "robust_sensor": [0.9, 1.1]}})


@pytest.mark.slow
def test_verify_recomputes_the_mode_proof():
    """``liftedilc verify`` of a bearing design recomputes ``figures.mode_band_proof``: the
    stored record of the law passes, an edited bound or another law's record is named."""
    import tomllib

    from liftedilc.apps.amb.claims import check_mode_proof
    from liftedilc.apps.amb.mode_box import scenario_mode_proofs
    from liftedilc.apps.amb.scenariofile import parse_scenario

    root = Path(__file__).resolve().parents[1]
    sf = parse_scenario(tomllib.loads((root / "examples" / "scenario.toml").read_text()))
    # The nominal-loop proof only (the shipped file also asks for the box, minutes).
    sf = dataclasses.replace(sf, synthesis=dataclasses.replace(
        sf.synthesis, mode_box_participation=None))
    d = json.loads(DESIGNS.read_text())["v0.3"]
    law = {"q_order": d["q_order"], "q_cutoff": d["q_cutoff_hz"], "dt": DT,
           "taps": d["taps"], "lead": d["lead"]}
    from types import SimpleNamespace

    design = SimpleNamespace(q_order=d["q_order"], q_cutoff_hz=d["q_cutoff_hz"], dt=DT,
                             taps=np.array(d["taps"]), lead=d["lead"])
    rec = scenario_mode_proofs(sf.synthesis, sf.scenario, design, lambda m: None)
    filt = {"law": law, "figures": {"mode_band_proof": rec}}
    assert check_mode_proof(filt, sf, "filter.json") == []
    filt["figures"]["mode_band_proof"] = {**rec, "upper": rec["upper"] * 0.99}
    (where, mine, stored), = check_mode_proof(filt, sf, "filter.json")
    assert where == "filter.json: figures.mode_band_proof" and f"{rec['upper']:.9g}" in mine
    v02 = json.loads(DESIGNS.read_text())["v0.2"]      # another law, the v0.3 record
    filt = {"law": {**law, "q_order": v02["q_order"], "q_cutoff": v02["q_cutoff_hz"],
                    "taps": v02["taps"], "lead": v02["lead"]},
            "figures": {"mode_band_proof": rec}}
    assert len(check_mode_proof(filt, sf, "filter.json")) == 1


def test_robust_condition_takes_a_mode_set():
    """A :class:`ModeLoop` entry of ``robust_condition``: its member is the mode proof over
    the whole set (the bound ``mode_condition`` gives with the same shift and delays), its
    grid value an exact member's (the set's centre mode, python-control loop), and the
    verdict is the largest member's."""
    from liftedilc.flexible_mode import ModeLoop, mode_condition
    from liftedilc.robust import robust_condition
    from liftedilc.uncertainty import InputDelay

    w0 = 2 * np.pi * 300.0
    mode = FlexibleMode((2000.0, 2200.0), 0.05, (0.1, 0.1))
    plant = ct.tf([w0], [1, w0])
    loops = lambda m: _first_order_loops(1.0, m)      # noqa: E731
    T0 = loops(None)[0]
    chk = robust_condition(T0, 1.0, ([0.3], 0), [InputDelay(1), ModeLoop(
        mode, plant, loops, grid=2**14)], margins=False)
    direct = mode_condition(plant, loops, 1.0, ([0.3], 0), mode, dt=DT, ilc_delay=1,
                            grid=2**14, shift=_shifted(T0, None, DT)[1])
    member = chk.members[-1]
    assert member.upper == direct.upper and chk.worst is member and not chk.holds
    # The grid value: the centre mode's exact loop on the proof's grid, both delays.
    w = 2 * np.pi * np.arange(2**13 + 1) / 2**14
    g = np.exp(1j * w * _shifted(T0, None, DT)[1]) * freq(loops(mode.centre)[0], w)
    ref = max(float(np.max(np.abs(1 - np.exp(-1j * w * d) * g * 0.3))) for d in (0, 1))
    assert abs(member.grid_max - ref) <= 1e-9 * ref and member.grid_max <= member.upper


# -----------------------------------------------------------------------------------------
# the fast paths against the plain per-point computation
# -----------------------------------------------------------------------------------------
def test_the_proof_is_its_vertices_each_proven_alone():
    """The loop delays of an amplifier option run in step and share each point's plant
    parts (kept between loops); the vertex bound must be that of every vertex proven on its
    own (:func:`mode_band_proof`: one loop, nothing kept), and the delay-0 option the same
    with or without the loop delay beside it."""
    from liftedilc.apps.amb.box import mode_band_proof
    from liftedilc.flexible_mode import _LAW_MEMO, _PLANT_MEMO

    _, qf, L = _shipped()
    band, M = (1150.0, 1250.0), 2**14
    kw = dict(mass=(0.95, 1.05), resistance=(1.0, 1.0), sensor=(0.975, 1.025),
              cells=(1, 1, 1), amplifier_hz=None, lag_hz=None, ilc_delay=1, grid=M, depth=0)
    both = mode_box_proof(qf, L, band, 0.005, (0.0, 0.04), loop_delay=1, **kw)
    alone = mode_box_proof(qf, L, band, 0.005, (0.0, 0.04), loop_delay=0, **kw)
    assert both.vertices == 8 and alone.vertices == 4
    assert alone.options["no amplifier, loop delay 0"] == \
        both.options["no amplifier, loop delay 0"]
    each = []
    for m, k, d in itertools.product((0.95, 1.05), (0.975, 1.025), (0, 1)):
        _PLANT_MEMO.clear()
        _LAW_MEMO.clear()
        each.append(mode_band_proof(qf, L, band, 0.005, (0.0, 0.04), mass=m, sensor_gain=k,
                                    loop_delay=d, ilc_delay=1, grid=M).upper)
    assert abs(both.vertex_upper - max(each)) <= 1e-12 * max(each), (both.vertex_upper, each)


@settings(max_examples=60, deadline=None)
@given(st.floats(-2, 2), st.floats(0.01, 2), st.floats(0.05, 3), st.floats(0.01, 2),
       st.floats(0.05, 5), st.complex_numbers(max_magnitude=4),
       st.complex_numbers(max_magnitude=4), st.sampled_from([-600, -400, -8, 0, 8, 400, 600]))
def test_region_arithmetic_plain_careful_and_scaled(xl, yl, width, yr, pb, c, t, e):
    """The regions are evaluated in plain arithmetic (squares) where every magnitude is in
    range and with ``hypot`` elsewhere: both agree, and a region scaled by ``2^e`` (exact in
    floating point) gives ``max |1/(x - c) - t|`` scaled by ``2^-e`` whichever arithmetic
    the scale asks for (the scale is the reference: the dense-point tests of
    tests/test_mode_band.py check the unit scale)."""
    from liftedilc.mode_regions import _cone, _RegionAt

    xr = xl + width
    assume(xr * yl - xl * yr >= 0)
    a, b = (xl + 1j * yl) / pb, (xr + 1j * yr) / pb
    dl = 1j if xl >= 0 else a / abs(a)
    dr = b / abs(b) if xr >= 0 else 1j
    region = _cone(np.array([a]), np.array([b]), np.array([dl]), np.array([dr]))
    plain, careful = (_RegionAt(region, np.array([c]), careful=f) for f in (False, True))
    dist = float(careful.distance()[0])
    assume(dist > 0.05)
    up = float(careful.image_max(np.array([t]))[0])
    assert abs(float(plain.image_max(np.array([t]))[0]) - up) <= 1e-12 * up
    assert abs(float(plain.distance()[0]) - dist) <= 1e-12 * dist
    s = 2.0**e
    scaled = _cone(np.array([a * s]), np.array([b * s]), np.array([dl]), np.array([dr]))
    at = scaled.at(np.array([c * s]))
    assert at.careful or abs(e) < 400
    assert abs(float(at.image_max(np.array([t / s]))[0]) * s - up) <= 1e-12 * up
    assert abs(float(at.distance()[0]) / s - dist) <= 1e-12 * dist


def test_the_plant_part_kept_between_loops_is_the_plant_part():
    """Two loops around one plant (gains 2 and 3, with a gain deviation): the second call
    reuses the plant's part of the first (``_PLANT_MEMO``); its bounds must be those of a
    call with nothing kept."""
    from liftedilc.flexible_mode import _PLANT_MEMO

    M, mode, w0 = 2**14, FlexibleMode((2000.0, 2200.0), 0.05, (0.0, 0.1)), 2 * np.pi * 300.0
    plant, dev = ct.tf([w0], [1, w0]), ([0.1 * w0], [0.0, 0.0])
    loop = lambda K: lambda m: _first_order_loops(1.0, m, w0, K)       # noqa: E731
    _PLANT_MEMO.clear()
    mode_loop_bounds(plant, loop(2.0), mode, dt=DT, deviation=dev, grid=M)
    kept = mode_loop_bounds(plant, loop(3.0), mode, dt=DT, deviation=dev, grid=M)
    _PLANT_MEMO.clear()
    fresh = mode_loop_bounds(plant, loop(3.0), mode, dt=DT, deviation=dev, grid=M)
    for name in ("w_upper", "eta_upper", "one_minus_w_upper"):
        assert np.array_equal(getattr(kept, name), getattr(fresh, name)), name
    assert len(_PLANT_MEMO) == 1


def test_the_amplifier_options_in_two_processes_give_the_serial_proof(monkeypatch):
    # The forked run must be the same computation: every number bit for bit.
    import liftedilc.apps.amb.mode_box as mb

    _, qf = zero_phase_butterworth(4, 1000.0, dt=1e-5)
    kw = dict(mass=(0.95, 1.05), resistance=(1.0, 1.0), sensor=(1.0, 1.0), cells=(1, 1, 1),
              amplifier_hz=5000.0, loop_delay=0, lag_hz=None, grid=2**15, depth=0)
    args = (qf, ([0.3], 0), (1100.0, 1300.0), 0.005, (0.0, 0.02))
    assume_two = mb._parallel_options()
    parallel = mode_box_proof(*args, **kw)
    monkeypatch.setattr(mb, "MODE_BOX_PROCESSES", 1)
    assert not mb._parallel_options()
    serial = mode_box_proof(*args, **kw)
    assert assume_two, "this machine cannot fork two workers: the test proves nothing"
    assert parallel.upper == serial.upper and parallel.worst == serial.worst
    assert parallel.options == serial.options and len(parallel.options) == 2
    assert (parallel.vertices, parallel.cells) == (serial.vertices, serial.cells)
    assert np.array_equal(parallel.cell_upper, serial.cell_upper)


def test_the_proof_in_the_background_is_the_serial_proof(monkeypatch):
    # Both options in workers while the caller goes on: the same numbers bit for bit; a
    # worker that fails is proven by the caller (the serial proof, its progress printed).
    import liftedilc.apps.amb.mode_box as mb

    _, qf = zero_phase_butterworth(4, 1000.0, dt=1e-5)
    kw = dict(mass=(0.95, 1.05), resistance=(1.0, 1.0), sensor=(1.0, 1.0), cells=(1, 1, 1),
              amplifier_hz=5000.0, loop_delay=0, lag_hz=None, grid=2**15, depth=0)
    args = (qf, ([0.3], 0), (1100.0, 1300.0), 0.005, (0.0, 0.02))
    assert mb._parallel_options(), "this machine cannot fork two workers"
    pending = mb.start_mode_box_proof(*args, **kw)
    monkeypatch.setattr(mb, "MODE_BOX_PROCESSES", 1)
    serial = mode_box_proof(*args, **kw)
    import functools

    real_proof = mb.mode_box_proof

    def spy(*a, **k):                    # the same signature (start_ reads its options)
        if redos is None:
            pytest.fail("fell back to the caller's proof")
        redos.append(k)
        return real_proof(*a, **k)
    redos = None
    monkeypatch.setattr(mb, "mode_box_proof", functools.wraps(real_proof)(spy))
    background = pending()                             # the workers' results, not a redo
    for name in ("upper", "worst", "options", "vertices", "cells", "vertex_upper"):
        assert getattr(background, name) == getattr(serial, name), name
    assert np.array_equal(background.cell_upper, serial.cell_upper)
    monkeypatch.setattr(mb, "MODE_BOX_PROCESSES", 2)
    real = mb._forked
    monkeypatch.setattr(mb, "_forked", lambda fn: real(lambda: 1 / 0))   # workers fail
    redos = []
    t = time.monotonic()
    redone = mb.start_mode_box_proof(*args, **kw)()
    assert redone.options == serial.options and redone.upper == serial.upper
    assert len(redos) == 1                   # proven again here, once
    assert time.monotonic() - t < 60        # the first failure stops the wait at once
    with pytest.raises(TypeError, match="no_such_option"):
        mb.start_mode_box_proof(*args, no_such_option=1, **kw)


def test_a_background_proof_is_stopped_when_the_caller_fails(monkeypatch):
    import liftedilc.apps.amb.mode_box as mb

    started = []
    real = mb._forked

    def spy(fn):
        started.append(real(lambda: time.sleep(60)))
        return started[-1]
    monkeypatch.setattr(mb, "_forked", spy)
    _, qf = zero_phase_butterworth(4, 1000.0, dt=1e-5)
    pending = mb.start_mode_box_proof(qf, ([0.3], 0), (1100.0, 1300.0), 0.005, 0.01,
                                      amplifier_hz=5000.0, grid=2**15)
    import multiprocessing

    assert len(started) == 2 and len(multiprocessing.active_children()) >= 2
    t = time.monotonic()
    pending.cancel()
    assert time.monotonic() - t < 10
    assert multiprocessing.active_children() == []       # both workers stopped and joined


def test_a_forked_worker_returns_raises_a_regrid_or_gives_none():
    import liftedilc.apps.amb.mode_box as mb

    assert np.array_equal(mb._forked(lambda: np.arange(5.0))(), np.arange(5.0))
    assert mb._forked(lambda: 1 / 0)() is None          # the caller recomputes: its error

    def regrid():
        raise mb._Regrid(2**17)
    with pytest.raises(mb._Regrid) as exc:
        mb._forked(regrid)()
    assert exc.value.grid == 2**17
    assert mb._forked(lambda: time.sleep(60))(cancel=True) is None
    t = time.monotonic()
    assert mb._forked(lambda: time.sleep(60))(timeout=1.0) is None   # a stuck worker
    assert time.monotonic() - t < 10


def test_a_killed_worker_gives_none_not_an_error():
    import os
    import signal

    import liftedilc.apps.amb.mode_box as mb

    def die():
        os.kill(os.getpid(), signal.SIGKILL)
    assert mb._forked(die)() is None


def test_robust_claim_says_which_members_carry_the_lag_disk():
    """The lag disk is folded into the box's cover; a sampled mode member carries none (a
    stable perturbation inside the 20 kHz disk takes the +10 % mode member above 1), so the
    robust claim must not read as if every member had it."""
    from types import SimpleNamespace

    from liftedilc.apps.amb.synthesize import _claims

    member = SimpleNamespace(label="mass x1.8", omega_peak=0.01)
    design = SimpleNamespace(lead=5, dt=1e-5, window=[("nominal", SimpleNamespace(upper=0.7))],
                             check=SimpleNamespace(upper=0.978, worst=member), figures={})
    unc = [SimpleNamespace(name="input delay"),
           SimpleNamespace(name="continuous box (grid vertices, interpolation disks)"),
           SimpleNamespace(name="flexible rotor mode (sampled over its band)")]
    cert = SimpleNamespace(upper=0.72)
    robust = _claims(design, cert, 1000, unc, SimpleNamespace(lag_hz=20e3))[1]
    assert "the 20000 Hz unmodelled-lag disk is part of the box members' disks only" in robust
    assert "sampled flexible-mode members (nominal loop) carry no lag disk" in robust
    robust = _claims(design, cert, 1000, unc[:2], SimpleNamespace(lag_hz=20e3))[1]
    assert "part of the box members' disks;" in robust and "carry no lag disk" not in robust
    assert "lag disk" not in _claims(design, cert, 1000, unc, SimpleNamespace(lag_hz=None))[1]


def test_mode_box_tuning_keys_parse_and_bad_input_is_one_error():
    """``[synthesis] mode_box_cells / mode_box_refine / mode_box_depth`` reach the options
    (absent: the rigid box's cells, refine 1.0 and depth 3, what folders written before the
    keys were proven with); without ``mode_box_participation`` or out of range, one error
    naming the key and the value."""
    from liftedilc.apps.amb.mode_box import MODE_BOX_DEPTH, MODE_BOX_REFINE
    from liftedilc.apps.amb.scenariofile import ScenarioError, parse_scenario

    base = {"mode_box_participation": 0.015, "mode_band_hz": [1100, 1300],
            "robust_sensor": [0.9, 1.1]}

    def parse(**syn):
        return parse_scenario({"preset": "tang2019-physical",
                               "synthesis": {**base, **syn}}).synthesis

    o = parse()
    assert (o.mode_box_cells, o.mode_box_refine, o.mode_box_depth) == (
        None, MODE_BOX_REFINE, MODE_BOX_DEPTH) == (None, 1.0, 3)
    o = parse(mode_box_cells=[4, 1, 1], mode_box_refine=0.99, mode_box_depth=8)
    assert (o.mode_box_cells, o.mode_box_refine, o.mode_box_depth) == ((4, 1, 1), 0.99, 8)
    # Integer-valued numbers are integers, as for every other integer key.
    o = parse(mode_box_cells=[4.0, 1, 1], mode_box_depth=3.0)
    assert (o.mode_box_cells, o.mode_box_depth) == ((4, 1, 1), 3)
    with pytest.raises(ScenarioError, match=r"mode_box_cells, mode_box_depth tune the proof.*"
                                            r"need mode_box_participation"):
        parse_scenario({"preset": "tang2019-physical", "synthesis": {
            "mode_box_cells": [4, 1, 1], "mode_box_depth": 2}})
    for key, value, said in (("mode_box_cells", [4, 1.5, 1], "must be an integer, got 1.5"),
                             ("mode_box_cells", [4, 1], "must be a list of 3 numbers"),
                             ("mode_box_cells", [4, 0, 1], "must be > 0, got 0"),
                             ("mode_box_refine", 0, "must be > 0, got 0"),
                             ("mode_box_depth", 11, "must be an integer in 0..10, got 11"),
                             ("mode_box_depth", 2.5, "must be an integer, got 2.5"),
                             ("mode_box_cells", [10**9, 1, 1], "= [1000000000, 1, 1] asks for "
                              "1000000000 cells (each with its vertex proofs): at most 20000"),
                             ("box_cells", [200, 20, 20], "= [200, 20, 20] asks for 80000")):
        with pytest.raises(ScenarioError, match=re.escape(f"[synthesis] {key} {said}")):
            parse(**{key: value})
