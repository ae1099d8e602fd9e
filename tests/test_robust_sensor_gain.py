"""Sensor-gain intervals: proven over the whole interval (cell centres + rigorous disks).

References are independent of the code under test: ``G_k = k T / (1 + (k - 1) T)``
evaluated by python-control's frequency response on a dense grid, for gains swept on a
grid much finer than the proof's cells (the proven bound must be >= every swept value),
and the closed loop built with ``control.feedback`` around the gain-scaled plant.
"""

import control as ct
import numpy as np
import pytest

from liftedilc.errors import ParameterError, UnstableLoopError
from liftedilc.robust import robust_condition
from liftedilc.uncertainty import (
    InputDelay,
    MultiplicativeWeight,
    SensorGain,
    uncertainty_from_record,
)

P = ct.tf([0.1, 0.05], [1, -1.5, 0.7], 1.0)
T = ct.feedback(2.0 * P, 1)                      # the loop the ILC acts on
W = np.linspace(0, np.pi, 2**14)
L, LEAD = np.array([0.5, 0.4]), 1


def _sweep(ks, Lt=L, lead=LEAD, delays=(0,), closed=True):
    Tw = ct.frequency_response(T, W).complex.ravel()
    Lw = np.exp(-1j * np.outer(W, np.arange(Lt.size) - lead)) @ Lt
    out = 0.0
    for k in ks:
        Gk = k * Tw / (1 + (k - 1) * Tw) if closed else k * Tw
        for d in delays:
            # Relative degree 1: the lifted plant is z G.
            out = max(out, float(np.max(np.abs(1 - np.exp(1j * W * (1 - d)) * Gk * Lw))))
    return out


@pytest.mark.parametrize("cells", [1, 4, 16])
def test_bound_covers_a_dense_gain_sweep(cells):
    chk = robust_condition(T, 1.0, (L, LEAD), [SensorGain(0.8, 1.25, cells=cells)],
                           margins=False)
    sweep = _sweep(np.linspace(0.8, 1.25, 451))
    assert chk.upper >= sweep
    # The cover is first order in the cell width: 16 cells are within 4 % of the sweep.
    if cells == 16:
        assert chk.upper <= 1.04 * sweep


def test_the_gain_enters_the_loop_not_only_the_learning_path():
    # A gain outside the loop (k G) gives a different, smaller set here: the closed-loop
    # formula is what is checked.
    closed = _sweep(np.linspace(0.8, 1.25, 91))
    open_ = _sweep(np.linspace(0.8, 1.25, 91), closed=False)
    assert abs(closed - open_) > 1e-3
    chk = robust_condition(T, 1.0, (L, LEAD), [SensorGain(0.8, 1.25, cells=16,
                                                          closed_loop=False)],
                           margins=False)
    assert open_ <= chk.upper <= 1.02 * open_


def test_with_delay_and_weight():
    wt = MultiplicativeWeight(ct.tf([0.05, 0], [1, -0.5], 1.0))
    chk = robust_condition(T, 1.0, (L, LEAD), [SensorGain(0.9, 1.1, cells=4), InputDelay(1),
                                               wt], margins=False)
    assert chk.upper >= _sweep(np.linspace(0.9, 1.1, 101), delays=(0, 1))
    assert len(chk.members) == (1 + 4) * 2


def test_a_member_with_an_unstable_loop_is_named():
    # 2 P is stable in unity feedback; the loop with gain k has k 2 P: find where it breaks.
    ks = np.linspace(1, 4, 301)
    unstable = [k for k in ks if np.max(np.abs(ct.poles(ct.feedback(2 * k * P, 1)))) >= 1]
    k_bad = unstable[0]
    with pytest.raises(UnstableLoopError, match="sensor x"):
        robust_condition(T, 1.0, (L, LEAD), [SensorGain(0.9, k_bad + 0.2, cells=8)],
                         margins=False)


def test_bad_input_and_record():
    with pytest.raises(ParameterError, match="empty"):
        SensorGain(1.1, 0.9)
    with pytest.raises(ParameterError, match="positive"):
        SensorGain(0.0, 1.1)
    s = SensorGain(0.9, 1.1, cells=3)
    assert uncertainty_from_record(s.record()) == s


def test_a_scenario_file_states_a_sensor_gain_interval(tmp_path):
    from pathlib import Path

    from liftedilc.errors import ScenarioError
    from liftedilc.scenario.build import build_model, frequency_check, uncertainty_models
    from liftedilc.scenario.schema import load_generic

    src = Path(__file__).resolve().parent.parent / "examples" / "two_mass_stage.toml"
    text = src.read_text().replace("delay = 1  ", "sensor_gain = [0.9, 1.1]\ndelay = 1  ")
    p = tmp_path / "s.toml"
    p.write_text(text)
    model = build_model(load_generic(p))
    unc = uncertainty_models(model)
    sg = [u for u in unc if isinstance(u, SensorGain)]
    assert sg and sg[0].closed_loop and (sg[0].low, sg[0].high) == (0.9, 1.1)
    chk, _ = frequency_check(model)
    # Every cell of the interval and every delay is a member (plus the nominal plant).
    assert len(chk.members) == (1 + sg[0].cells) * 2
    bad = tmp_path / "b.toml"
    bad.write_text(text.replace("sensor_gain = [0.9, 1.1]", "sensor_gain = [1.1, 0.9]"))
    with pytest.raises(ScenarioError, match="sensor_gain"):
        load_generic(bad)
