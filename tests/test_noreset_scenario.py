"""Scenario files of machines that do not reset: ``[trial] reset = false`` and ``[disturbance]``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from liftedilc import lift
from liftedilc.cli import main
from liftedilc.errors import NotTrialPeriodicWarning, ScenarioError
from liftedilc.scenario.build import build_model
from liftedilc.scenario.noreset import disturbance_loop, noreset_options, noreset_outputs
from liftedilc.scenario.schema import parse_generic

ROOT = Path(__file__).resolve().parent.parent


def _scenario(**extra):
    data = {"plant": {"num": [64.0], "den": [1.0, 8.0, 64.0]},
            "loop": {"num": [0.5], "den": [1.0]},
            "law": {"type": "q-filtered", "taps": [0.0, 0.1, 0.3, 0.3, 0.1], "lead": 2,
                    "q_cutoff": 5.0, "q_order": 1, "zero_phase": True},
            "trial": {"N": 48, "dt": 0.01, "reset": False},
            "reference": {"type": "step", "amplitude": 0.0}}
    for table, values in extra.items():
        data.setdefault(table, {}).update(values)
    return parse_generic(data, source="test.toml")


def test_the_loop_with_a_disturbance_input_is_the_law_s_plant():
    sc = _scenario(disturbance={"type": "periodic", "amplitude": 1.0, "frequency": 2.0})
    model = build_model(sc)
    loop = disturbance_loop(model, noreset_options(sc.raw, sc.source))
    a = lift(loop[0, 0], 60, shift=1).column
    b = lift(model.discrete, 60, shift=1).column
    assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b))


def test_no_reset_certificate_and_the_periodic_disturbance():
    # 50 input samples per trial (N 48 + lead 2) at dt 0.01: 2 Hz is one period per trial.
    sc = _scenario(disturbance={"type": "periodic", "amplitude": 1.0, "frequency": 2.0})
    lines, files = noreset_outputs(build_model(sc))
    assert lines[0].startswith("Model proven: no reset")
    rec = json.loads(files["noreset-certificate.json"])
    assert rec["model"] == "no reset" and rec["verdict"] in (
        "monotonic", "inconclusive", "not monotonic", "divergent")
    assert rec["disturbance"]["trial_periodic"] is True
    sc2 = _scenario(disturbance={"type": "periodic", "amplitude": 1.0, "frequency": 2.3})
    with pytest.warns(NotTrialPeriodicWarning, match="not periodic in the trial"):
        lines2, files2 = noreset_outputs(build_model(sc2))
    assert any(s.startswith("WARNING") for s in lines2)
    assert json.loads(files2["noreset-certificate.json"])["disturbance"]["trial_periodic"] \
        is False


def test_a_resetting_scenario_has_no_no_reset_part():
    sc = _scenario(trial={"reset": True})
    assert noreset_outputs(build_model(sc)) == ([], {})


@pytest.mark.parametrize("tables, pattern", [
    ({"trial": {"reset": "no"}}, r"\[trial\] reset = 'no'"),
    ({"disturbance": {"type": "periodic", "amplitude": 1.0}}, "exactly one of rpm"),
    ({"disturbance": {"type": "periodic", "amplitude": 1.0, "rpm": 1.0, "frequency": 2.0}},
     "exactly one of rpm"),
    ({"disturbance": {"type": "step", "amplitude": 1.0, "rpm": 1.0}}, "must be 'periodic'"),
    ({"disturbance": {"amplitude": 1.0, "rpm": -5.0}}, r"\[disturbance\] rpm = -5.0"),
    ({"disturbance": {"amplitude": 1.0, "rpm": 5.0, "B": [1.0, 2.0]}}, r"\[disturbance\] B"),
    ({"disturbance": {"amplitude": 1.0, "rpm": 5.0, "gain": 2}}, "unknown key 'gain'"),
])
def test_malformed_no_reset_keys_name_file_key_and_value(tables, pattern):
    with pytest.raises(ScenarioError, match=pattern):
        _scenario(**tables)


@pytest.mark.slow
def test_cli_certifies_the_bearing_for_the_no_reset_map(tmp_path):
    out = tmp_path / "unbalance"
    code = main(["certify", str(ROOT / "examples" / "unbalance.toml"), "--out", str(out),
                 "--quiet"])
    # The 2000-sample Q-filtered map is proven by its structured bound (no dense SVD),
    # its certificate re-checked stand-alone; the no-reset part uses the structured
    # reset and time-weighted bounds.
    assert code == 0
    from liftedilc.certification import verify_certificate
    cert = json.loads((out / "certificate.json").read_text())
    assert cert["verdict"] == "monotonic" and cert["operator"]["kind"] == "q_filtered_map"
    assert cert["norm"]["dense"] is None
    assert verify_certificate(out / "certificate.json").ok
    rec = json.loads((out / "noreset-certificate.json").read_text())
    assert rec["model"] == "no reset" and rec["verdict"] == "monotonic"
    assert rec["timings"]["total"] < 20.0             # two dense 2000 x 2000 SVDs before
    assert rec["bound"] < 1.0
    assert rec["disturbance"]["trial_periodic"] is True
    assert rec["disturbance"]["gain"] < 0.1
    assert "Model proven: no reset" in (out / "report.html").read_text()


@pytest.mark.slow
def test_synthesize_certifies_the_designed_law_for_the_no_reset_map(tmp_path):
    text = (ROOT / "examples" / "two_mass_stage.toml").read_text()
    scen = tmp_path / "stage.toml"
    scen.write_text(text.replace("[trial]\n", "[trial]\nreset = false\n", 1))
    out = tmp_path / "synth"
    main(["synthesize", str(scen), "--out", str(out), "--quiet"])
    rec = json.loads((out / "noreset-certificate.json").read_text())
    assert rec["model"] == "no reset"
    assert rec["verdict"] in ("monotonic", "not monotonic", "divergent", "inconclusive")
    assert rec["reset"]["upper"] > 0
    assert "Model proven: no reset" in (out / "report.html").read_text()


@pytest.mark.slow
def test_verify_folder_recomputes_the_no_reset_claim(tmp_path):
    """`liftedilc verify DIR` on a certify folder of a no-reset scenario: the no-reset
    certificate is recomputed from its embedded scenario; an edited bound is named."""
    import json as _json

    from liftedilc.cli import main

    out = tmp_path / "ub"
    assert main(["certify", str(ROOT / "examples" / "unbalance.toml"), "--out", str(out)]) == 0
    assert main(["verify", str(out)]) == 0
    path = out / "noreset-certificate.json"
    doc = _json.loads(path.read_text())
    doc["bound"] = doc["bound"] * 0.9            # a better bound than was proven
    from liftedilc.scenario.claims import claim_hash

    doc.pop("claim_sha256")
    doc["claim_sha256"] = claim_hash(doc)        # even with the hash recomputed
    path.write_text(_json.dumps(doc))
    assert main(["verify", str(out)]) == 1
