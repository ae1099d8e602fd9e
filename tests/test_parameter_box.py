"""Continuous parameter boxes: the rigorous cover against dense sweeps finer than its cells.

References are independent of the code under test: the ZOH plant from python-control's
``c2d`` of the bearing's *physical* state-space model (not the alias sum), closed loops from
``bearing_loop`` at swept parameter values, their frequency responses from python-control,
and finite differences for the partials.
"""

import dataclasses

import control as ct
import numpy as np
import pytest

from liftedilc.apps.amb import AMB_DEFAULT, amb_linear_model
from liftedilc.apps.amb.box import bearing_family, box_cells, box_uncertainty
from liftedilc.apps.amb.robust import bearing_loop
from liftedilc.errors import UnstableLoopError
from liftedilc.parameter_box import cell_bounds, loop_cover, zoh_partials, zoh_variation
from liftedilc.robust import robust_condition
from liftedilc.synthesis.robust_design import zero_phase_butterworth

DT = 1e-5
M = 2**13
W = np.linspace(1e-5, np.pi, 1200)
IDX = np.round(W / (2 * np.pi / M)).astype(int)        # the FFT cell of each frequency


def _pd(mass, res, w=W):
    p = dataclasses.replace(AMB_DEFAULT, mass=AMB_DEFAULT.mass * mass,
                            resistance=AMB_DEFAULT.resistance * res)
    sd = ct.c2d(amb_linear_model(p)[0, 0], DT, "zoh")
    return ct.frequency_response(sd, w / DT).complex.ravel()


def test_variation_bounds_a_dense_sweep_of_the_cell():
    lo, hi = (0.9, 0.95), (1.1, 1.05)
    a = zoh_variation(bearing_family(), lo, hi, dt=DT, M=M)
    centre = _pd(1.0, 1.0)
    sweep = np.zeros(W.size)
    for m in np.linspace(lo[0], hi[0], 7):
        for r in np.linspace(lo[1], hi[1], 3):
            sweep = np.maximum(sweep, np.abs(_pd(m, r) - centre))
    ratio = a[IDX] / sweep
    assert ratio.min() >= 1.0
    assert np.median(ratio) < 1.2          # tight where it matters (not only valid)


def test_partials_bound_finite_differences():
    lo, hi = (0.9, 0.9), (1.1, 1.1)
    d1, d2 = zoh_partials(bearing_family(), lo, hi, 0, dt=DT, M=M)
    e = 2e-3
    f1, f2 = np.zeros(W.size), np.zeros(W.size)
    for m in np.linspace(lo[0] + e, hi[0] - e, 4):
        for r in (0.9, 1.1):
            a, b, c = _pd(m - e, r), _pd(m, r), _pd(m + e, r)
            f1 = np.maximum(f1, np.abs(c - a) / (2 * e))
            f2 = np.maximum(f2, np.abs(c - 2 * b + a) / e**2)
    assert (d1[IDX] / f1).min() >= 1.0 and (d2[IDX] / f2).min() >= 1.0


def _loop_resp(lp, w=W):
    return ct.frequency_response(lp.setpoint_to_x, w / DT).complex.ravel()


def test_loop_cover_bounds_the_closed_loops_of_the_cell():
    lo, hi, ks = (1.3, 0.9), (1.5, 1.0), (0.95, 1.05)
    a = zoh_variation(bearing_family(), lo, hi, dt=DT, M=M)
    lc = bearing_loop(1.4, 0.95, sensor_gain=1.0)
    rad = loop_cover(lc.setpoint_to_x, lc.setpoint_to_voltage, a, delta_k=0.05)
    tc = _loop_resp(lc)
    sweep = np.zeros(W.size)
    for m in np.linspace(lo[0], hi[0], 4):
        for r in (lo[1], hi[1]):
            for k in np.linspace(*ks, 3):
                sweep = np.maximum(sweep, np.abs(_loop_resp(bearing_loop(
                    m, r, sensor_gain=k)) - tc))
    assert (rad.weight[1][IDX] / np.maximum(sweep, 1e-300)).min() >= 1.0


def test_a_cell_whose_loop_may_be_unstable_is_named():
    # The nominal controller does not hold a bearing 4x lighter with a 40 % sensor error.
    a = zoh_variation(bearing_family(), (0.2, 1.0), (0.5, 1.0), dt=DT, M=M)
    lc = bearing_loop(0.35, 1.0)
    with pytest.raises(UnstableLoopError, match="cell"):
        cell_bounds(lc.setpoint_to_x, lc.setpoint_to_voltage, a, delta_k=0.4, label="cell x")


def test_box_proof_options_in_two_processes_are_the_serial_proof(monkeypatch):
    # The amplifier option in a forked worker: the same members, disks bit for bit; a
    # worker that fails is redone by the caller.
    import liftedilc.apps.amb.box as bx
    from liftedilc._forking import can_fork, forked

    kw = dict(mass=(1.0, 1.1), resistance=(1.0, 1.0), sensor=(1.0, 1.0), cells=(1, 1, 1),
              amplifier_hz=5000.0, loop_delay=1, lag_hz=20000.0, grid=M)
    assert can_fork(bx.BOX_PROCESSES), "this machine cannot fork a worker"
    calls, here, real = [], [], bx._option_radii
    monkeypatch.setattr(bx, "forked", lambda fn: calls.append(fn) or forked(fn))
    monkeypatch.setattr(bx, "_option_radii", lambda *a: here.append(a[1]) or real(*a))
    two = box_cells(**kw)
    assert here == [None]              # the amplifier option's disks came from the worker
    monkeypatch.setattr(bx, "BOX_PROCESSES", 1)
    one = box_cells(**kw)
    monkeypatch.setattr(bx, "BOX_PROCESSES", 2)
    monkeypatch.setattr(bx, "forked", lambda fn: calls.append(fn) or forked(lambda: 1 / 0))
    redone = box_cells(**kw)
    assert here == [None, None, 5000.0, None, 5000.0]
    assert len(calls) == 2 and len(one) == 2 * 2 * 2
    for other in (two, redone):
        assert [m.label for m in other] == [m.label for m in one]
        for a, b in zip(other, one, strict=True):
            assert np.array_equal(a.radius.weight[1], b.radius.weight[1]), a.label


@pytest.mark.slow
def test_box_proof_bounds_a_sweep_finer_than_its_grid():
    # A small box: mass x1 .. x1.3 in 2 cells, sensor x1 .. x1.06 in 1 cell (R fixed).
    members = box_cells(mass=(1.0, 1.3), resistance=(1.0, 1.0), sensor=(1.0, 1.06),
                        cells=(2, 1, 1), amplifier_hz=None, loop_delay=0, lag_hz=None,
                        grid=M)
    assert len(members) == 3 * 2 * 1
    _, qf = zero_phase_butterworth(2, 1400.0, dt=DT)
    F, _ = zero_phase_butterworth(2, 1400.0, dt=DT)
    L = (np.array([0.2, 0.5, 0.2]), 1)
    chk = robust_condition(bearing_loop().setpoint_to_x, qf, L, box_uncertainty(
        members, ilc_delay=0), margins=False)
    w = np.linspace(0, np.pi, 2**12)
    q = np.abs(ct.frequency_response(F, w / DT).complex.ravel()) ** 2
    Lw = np.exp(-1j * np.outer(w, np.arange(3) - 1)) @ L[0]
    sweep = 0.0
    for m in np.geomspace(1.0, 1.3, 7):
        for k in np.linspace(1.0, 1.06, 4):
            g = np.exp(1j * w) * _loop_resp(bearing_loop(m, 1.0, sensor_gain=k), w)
            sweep = max(sweep, float(np.max(q * np.abs(1 - g * Lw))))
    assert chk.upper >= sweep
    assert chk.upper <= sweep + 0.1


@pytest.mark.slow
def test_synthesize_proves_a_small_box_end_to_end(tmp_path):
    import json

    from liftedilc.cli import main

    scen = tmp_path / "b.toml"
    scen.write_text("""
preset = "tang2019-physical"
[trial]
N = 200
trials = 5
[report]
trials = [2, 5]
[synthesis]
q_cutoffs_hz = [1000]
q_order = 4
robust_mass = [0.95, 1.05]
robust_sensor = [0.98, 1.02]
box_cells = [2, 1, 1]
amplifier_hz = 0
loop_delay = 0
window_members = 1
compensation_taps = 0
[limits]
current = 2.5
""")
    assert main(["synthesize", str(scen), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    rob = json.loads((tmp_path / "o" / "robust.json").read_text())
    assert rob["holds"] and any("continuous box" in u.get("name", "")
                                for u in rob["uncertainty"])
    # 3 x 1 x 2 vertices (mass x R fixed x sensor), each with both ILC delays, and nominal.
    assert len(rob["members"]) == (1 + 6) * 2
    page = (tmp_path / "o" / "report.html").read_text()
    assert "margin to the bias" in page and "proven over the continuous box" in page


def test_an_integrating_plant_box_is_refused_with_the_reason():
    """A pole at s = 0 in every member: the absolute cover is unbounded at DC (1/w), so the
    refusal names the integrator instead of asking to split a box that splitting cannot
    help."""
    from liftedilc.errors import ParameterError
    from liftedilc.parameter_box import RationalFamily, zoh_variation

    fam = RationalFamily(lambda th: ([th[0]], [0.01, 1.0, 0.0]), ("gain",))
    with pytest.raises(ParameterError, match="pole at s = 0"):
        zoh_variation(fam, (32.0,), (48.0,), dt=1e-3, M=2**8)
    # Without the integrator the same gain interval is covered (finite at every cell).
    lag = RationalFamily(lambda th: ([th[0]], [0.01, 1.0]), ("gain",))
    assert np.all(np.isfinite(zoh_variation(lag, (32.0,), (48.0,), dt=1e-3, M=2**8)))
