"""``[uncertainty] box``: a generic plant's coefficient box, proven over the whole box.

The proof (grid vertices with interpolation disks) is compared with references computed
independently of it: dense parameter sweeps finer than the cells (python-control's
``c2d`` and ``feedback``, plain numpy on 4097 frequencies: ``sup |Q| |1 - g L|``) and the
dense SVD of each swept member's lifted input-space trial map at ``N``, and a
time-domain run (``forced_response``) of a plant inside a cell. The bound must never be
below any of them, and (measured) stays within a few percent of the sweep.
"""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
from pathlib import Path

import control as ct
import numpy as np
import pytest

from liftedilc.errors import ParameterError, ScenarioError
from liftedilc.laws import input_length
from liftedilc.lifting import lift
from liftedilc.scenario.build import build_model, frequency_check, q_system, system
from liftedilc.scenario.parambox import coefficients
from liftedilc.scenario.schema import parse_generic
from liftedilc.uncertainty import uncertainty_from_record

LAW = {"type": "q-filtered", "taps": [0.5], "lead": 1, "q_cutoff": 40.0, "q_order": 2,
       "zero_phase": True}

#: A lightly damped stable plant in a PD-like loop; box over the mass and the gain.
STABLE = {"plant": {"num": [100.0], "den": [1.0, 4.0, 100.0]},
          "loop": {"num": [2.0, 20.0], "den": [0.01, 1.0]},
          "uncertainty": {"box": {"den[0]": [0.8, 1.25], "gain": [0.9, 1.1]}},
          "law": {**LAW, "taps": [0.3], "q_cutoff": 20.0},
          "trial": {"N": 200, "dt": 1e-3}}
#: An open-loop unstable plant (negative stiffness, as a levitated mass) with its loop;
#: box over the mass and the stiffness.
UNSTABLE = {"plant": {"num": [1.0], "den": [1.0, 0.0, -100.0]},
            "loop": {"num": [200.0, 8000.0], "den": [0.002, 1.0]},
            "uncertainty": {"box": {"den[0]": [0.8, 1.25], "den[2]": [-120.0, -80.0]}},
            "law": LAW, "trial": {"N": 200, "dt": 1e-3}}
#: No loop: a stable zpk plant, the ILC acting on it directly; box over a pole and gain.
OPEN = {"plant": {"zeros": [], "poles": [-30.0, -200.0], "gain": 6000.0},
        "uncertainty": {"box": {"poles[0]": [-40.0, -25.0], "gain": [5000.0, 7000.0]},
                        "box_cells": {"poles[0]": 4, "gain": 2}},
        "law": {**LAW, "taps": [0.5], "q_cutoff": 30.0}, "trial": {"N": 200, "dt": 1e-3}}


def _ilc_plant(sc, theta):
    """The ILC plant at ``theta``, by python-control alone (not the code under test)."""
    num, den = coefficients(sc.plant, sc.uncertainty["box"], theta)
    Pd = ct.c2d(ct.tf(num, den), sc.dt, "zoh")
    if sc.loop is None:
        return Pd
    return ct.feedback(Pd * ct.c2d(system(sc.loop), sc.dt, "tustin"), 1)


def _sweep(sc, shift, per_param: int, nfreq: int = 2**12) -> float:
    """``max_theta sup_w |Q| |1 - g_theta L|`` on a dense grid of the box (plain numpy)."""
    q = q_system(sc)
    w = np.linspace(0.0, np.pi, nfreq + 1)
    z = np.exp(1j * w)
    Q = np.abs(np.polyval(np.ravel(q.num[0][0]), z) / np.polyval(np.ravel(q.den[0][0]), z))
    Q = Q**2 if sc.law.get("zero_phase") else Q
    Lz = sum(t * z ** (sc.law.get("lead", 0) - j) for j, t in enumerate(sc.law["taps"]))
    grids = [np.linspace(lo, hi, per_param) for _, lo, hi in sc.uncertainty["box"].params]
    best = 0.0
    for th in itertools.product(*grids):
        g = ct.tf(_ilc_plant(sc, th))
        G = (np.polyval(np.ravel(g.num[0][0]), z) / np.polyval(np.ravel(g.den[0][0]), z)
             * z**shift)
        best = max(best, float(np.max(Q * np.abs(1 - G * Lz))))
    return best


def _svd_sweep(sc, model, per_param: int) -> float:
    """The largest ``||T_u||_2`` (dense SVD at N) over a grid of the box."""
    grids = [np.linspace(lo, hi, per_param) for _, lo, hi in sc.uncertainty["box"].params]
    best = 0.0
    for th in itertools.product(*grids):
        G = lift(ct.ss(_ilc_plant(sc, th)), input_length(model.law), shift=model.shift)
        T = model.law.trial_maps(G).input
        best = max(best, float(np.linalg.norm(T.to_dense(), 2)))
    return best


@pytest.mark.parametrize("case, cells_per_param, tight", [
    pytest.param(STABLE, 4, 1.01, marks=pytest.mark.slow), (UNSTABLE, 4, 1.02),
    (OPEN, 4, 1.05)])
def test_box_bound_is_above_dense_sweeps(case, cells_per_param, tight):
    sc = parse_generic(case)
    model = build_model(sc)
    check, why = frequency_check(model)
    assert why == ""
    # A sweep 3x finer than the cells (13 values per parameter): the proof holds at every
    # swept plant, and (measured: 1.0000, 1.0053, 1.0002 of a 17 x 17 sweep) is close to
    # the sweep's maximum.
    swept = _sweep(sc, model.shift, 3 * cells_per_param + 1)
    assert check.upper >= swept
    assert check.upper <= tight * swept
    assert check.upper >= _svd_sweep(sc, model, 4)
    assert "proven over the box" in check.uncertainty[-1].name
    assert check.worst.label.startswith(("box ", "nominal"))


def test_interior_plant_contracts_in_a_time_domain_run():
    """A plant strictly inside a cell (no grid point), open-loop unstable, in its loop:
    trials simulated with python-control's forced_response (not the lifted map) contract
    the input's trial-to-trial change by at most the proven bound every trial."""
    sc = parse_generic(UNSTABLE)
    model = build_model(sc)
    bound = frequency_check(model)[0].upper
    g = _ilc_plant(sc, (1.0937, -93.71))           # inside cell [0.9125, 1.025] x [-100, -90]
    n_in, N, shift = input_length(model.law), sc.N, model.shift
    t = sc.dt * np.arange(n_in + shift)
    r = np.sin(2 * np.pi * 5.0 * sc.dt * np.arange(N))

    def error(u):
        y = ct.forced_response(g, T=t, U=np.concatenate([u, np.zeros(shift)])).outputs
        return r - np.ravel(y)[shift:shift + n_in][-N:]
    u, steps = np.zeros(n_in), []
    for _ in range(12):
        nxt = np.asarray(model.law.update(u, error(u)), float)
        steps.append(np.linalg.norm(nxt - u))
        u = nxt
    ratios = np.array(steps[1:]) / np.array(steps[:-1])
    assert bound < 1 and np.all(ratios <= bound * (1 + 1e-9))


@pytest.mark.slow
def test_box_that_a_law_fails_is_refuted_at_a_box_member():
    """A law the sweep refutes somewhere in the box: the proof fails too, at a vertex."""
    sc = parse_generic({**STABLE, "law": {**LAW}})        # taps 0.5, 40 Hz: not robust
    model = build_model(sc)
    check, _ = frequency_check(model)
    swept = _sweep(sc, model.shift, 9)
    assert swept > 1.0 and check.upper >= swept and not check.holds
    assert check.worst.label.startswith("box ")


def test_box_with_unstable_member_is_refused_naming_it():
    bad = {**UNSTABLE, "uncertainty": {"box": {"den[0]": [0.8, 1.25],
                                               "den[2]": [-9000.0, -80.0]}}}
    with pytest.raises(ScenarioError, match=r"den\[2\] = -9000: inner loop is unstable"):
        frequency_check(build_model(parse_generic(bad)))


def test_box_disks_grow_with_a_weight():
    """The weight scales the interpolation disk by 1 + |W| (and adds its own disk)."""
    plain = {**UNSTABLE, "uncertainty": {**UNSTABLE["uncertainty"], "box_cells": 2}}
    weighted = {**plain, "uncertainty": {**plain["uncertainty"],
                                         "weight": {"num": [0.05], "den": [1.0]}}}
    a, _ = frequency_check(build_model(parse_generic(plain)))
    b, _ = frequency_check(build_model(parse_generic(weighted)))
    assert b.upper > a.upper


def test_box_record_names_the_box_not_the_disks():
    sc = parse_generic({**UNSTABLE, "uncertainty": {**UNSTABLE["uncertainty"],
                                                    "box_cells": {"den[0]": 2}}})
    check, _ = frequency_check(build_model(sc))
    rec = check.uncertainty[-1].record()
    assert rec["kind"] == "box" and rec["box"]["cells"] == {"den[0]": 2, "den[2]": 4}
    assert len(rec["labels"]) == 3 * 5
    json.dumps(rec)
    with pytest.raises(ParameterError, match="rebuild it from the scenario"):
        uncertainty_from_record(rec)


@pytest.mark.parametrize("change, match", [
    ({"box": {"den[7]": [1.0, 2.0]}}, r"unknown coefficient 'den\[7\]'"),
    ({"box": {"poles[0]": [1.0, 2.0]}}, r"unknown coefficient 'poles\[0\]'"),
    ({"box": {"den[0]": [1.2, 0.8]}}, "empty interval"),
    ({"box": {"den[0]": [-0.1, 0.8]}}, "contains 0"),
    ({"box": {"den[0]": [0.8]}}, r"must be \[low, high\]"),
    ({"box": {"den[0]": ["a", 1.0]}}, "must be a number"),
    ({"box": {}}, "must be a table"),
    ({"box": {"den[0]": [0.8, 1.2]}, "box_cells": 0}, "must be an integer >= 1"),
    ({"box": {"den[0]": [0.8, 1.2]}, "box_cells": {"gain": 2}}, "not in the box"),
    ({"box_cells": 3}, "needs a box"),
    ({"box": {"den[0]": [0.8, 1.2]}, "sensor_gain": [0.9, 1.1]}, "does not combine"),
])
def test_bad_box_input_is_one_clear_error(change, match):
    with pytest.raises(ScenarioError, match=match):
        parse_generic({**UNSTABLE, "uncertainty": change})


def test_box_refuses_discrete_ss_and_complex_roots():
    disc = {**UNSTABLE, "plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 1e-3}}
    with pytest.raises(ScenarioError, match="continuous-time"):
        parse_generic({**disc, "uncertainty": {"box": {"den[1]": [-0.6, -0.4]}}})
    ss = {**UNSTABLE, "plant": {"A": [[-1.0]], "B": [[1.0]], "C": [[1.0]]},
          "uncertainty": {"box": {"gain": [0.9, 1.1]}}}
    with pytest.raises(ScenarioError, match="tf .* or zpk"):
        parse_generic(ss)
    cplx = {**OPEN, "plant": {"zeros": [], "poles": [[-3.0, 4.0], [-3.0, -4.0]],
                              "gain": 25.0},
            "uncertainty": {"box": {"poles[0]": [-4.0, -2.0]}}}
    with pytest.raises(ScenarioError, match="complex root"):
        parse_generic(cplx)


def test_coefficients_are_the_plant_at_theta():
    """The family at theta is the plant written with those values (zpk and tf)."""
    sc = parse_generic(OPEN)
    num, den = coefficients(sc.plant, sc.uncertainty["box"], (-35.0, 6500.0))
    P = ct.zpk([], [-35.0, -200.0], 6500.0)
    w = 1j * np.array([1.0, 30.0, 500.0])
    assert np.allclose(np.polyval(num, w) / np.polyval(den, w), P(w), rtol=1e-12)
    sc = parse_generic(STABLE)
    num, den = coefficients(sc.plant, sc.uncertainty["box"], (1.1, 0.95))
    assert np.allclose(num, [95.0]) and np.allclose(den, [1.1, 4.0, 100.0])


EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "levitated_mass_box.toml"


@pytest.mark.slow
def test_cli_certify_box_verdict_and_refusal(tmp_path):
    """The shipped example: proven over the box (exit 0, the claim says so, verify DIR
    recomputes it); with a stiffness the loop cannot hold, exit 2 naming the vertex."""
    text = EXAMPLE.read_text()
    assert '"den[2]" = [-120.0, -80.0]' in text
    (tmp_path / "box.toml").write_text(text)
    (tmp_path / "bad.toml").write_text(text.replace("[-120.0, -80.0]", "[-9000.0, -80.0]"))

    def run(*args):
        return subprocess.run([sys.executable, "-m", "liftedilc", *args], cwd=tmp_path,
                              capture_output=True, text=True)
    ok = run("certify", "box.toml", "--out", "out")
    assert ok.returncode == 0, ok.stderr
    assert "proven over the box (4 x 4 cells, 25 vertices), limiting member box" in ok.stdout
    doc = json.loads((tmp_path / "out" / "robust-check.json").read_text())
    assert doc["holds"] and doc["box"]["vertices"] == 25
    assert "proven over the box" in doc["box"]["claim"]
    assert run("verify", "out").returncode == 0
    bad = run("certify", "bad.toml", "--out", "bad")
    assert bad.returncode == 2
    assert "den[2] = -9000: inner loop is unstable" in bad.stderr
    assert not (tmp_path / "bad" / "robust-check.json").exists()


@pytest.mark.slow
def test_synthesized_law_is_robust_over_the_whole_box():
    """synthesize designs over the vertices with their disks: its bound is above a dense
    sweep of the box with the designed law (measured: 0.97037 against 0.94132 on 33 x 33
    plants and 16385 frequencies; here 13 x 13 on 4097)."""
    import tomllib

    from liftedilc.scenario.claims import law_section, law_table
    from liftedilc.scenario.synthesize import _design

    data = tomllib.loads(EXAMPLE.read_text())
    _, _, design = _design(parse_generic(data), lambda msg: None)
    assert design.check.holds
    data.pop("synthesis")
    data["law"] = law_table(law_section(design, data["trial"]["N"]))
    sc = parse_generic(data)
    model = build_model(sc)
    swept = _sweep(sc, model.shift, 13)
    assert swept < design.check.upper < 1.0
    assert design.check.upper <= 1.05 * swept


def test_box_over_an_integrating_plant_is_refused_once_with_the_reason():
    """A motor position axis K / (T s^2 + s): every member has a pole at s = 0, so the
    absolute cover is unbounded at DC whatever the cells; one error says why (not 'split
    the cell' for every cell)."""
    integ = {**UNSTABLE, "plant": {"num": [40.0], "den": [0.01, 1.0, 0.0]},
             "loop": {"num": [0.1, 5.0], "den": [0.002, 1.0]},
             "uncertainty": {"box": {"num[0]": [32.0, 48.0]}}}
    with pytest.raises((ScenarioError, ParameterError), match="pole at s = 0") as exc:
        frequency_check(build_model(parse_generic(integ)))
    assert "more cell" not in str(exc.value)
