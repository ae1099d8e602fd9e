"""The command line: certify, verify, report, reproduce, and bad input."""

import json
import shutil
from pathlib import Path

import pytest

from liftedilc.apps.amb.scenariofile import load_scenario, parse_scenario
from liftedilc.cli import main
from liftedilc.errors import ScenarioError

SMALL = """
schema = 1
preset = "tang2019-physical"
name = "small"
[trial]
N = 150
trials = 5
[report]
trials = [2, 5]
references = ["harmonic"]
"""


@pytest.fixture(scope="module")
def certified(tmp_path_factory):
    base = tmp_path_factory.mktemp("cli")
    scen = base / "small.toml"
    scen.write_text(SMALL)
    out = base / "out"
    assert main(["certify", str(scen), "--out", str(out), "--quiet"]) == 0
    return scen, out


def test_certify_writes_report_certificate_and_figures(certified):
    _, out = certified
    names = {p.name for p in out.iterdir()}
    assert {"report.html", "certificate.json"} <= names
    assert {"error_norms_harmonic.png", "singular_values.png", "trajectories_harmonic.png",
            "bode.png"} <= names
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 4
    cert = json.loads((out / "certificate.json").read_text())
    assert cert["verdict"] in ("monotonic", "inconclusive", "not monotonic",
                               "asymptotic only", "divergent")


def test_existing_results_are_not_overwritten(certified, capsys):
    scen, out = certified
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    assert main(["certify", str(scen), "--out", str(out), "--quiet"]) == 2
    assert "nothing was written" in capsys.readouterr().err
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before


def test_verify_confirms_and_rejects_tampering(certified, tmp_path, capsys):
    _, out = certified
    assert main(["verify", str(out / "certificate.json")]) == 0
    assert "verified" in capsys.readouterr().out.lower()
    cert = json.loads((out / "certificate.json").read_text())
    cert["norm"]["upper"] = 0.5 * float(cert["norm"]["upper"])
    bad = tmp_path / "tampered.json"
    bad.write_text(json.dumps(cert))
    assert main(["verify", str(bad)]) != 0
    captured = capsys.readouterr()
    assert "upper" in (captured.out + captured.err)


def test_report_from_certificate(certified, tmp_path):
    _, out = certified
    assert main(["report", str(out / "certificate.json"), "--out", str(tmp_path / "r"),
                 "--quiet"]) == 0
    assert (tmp_path / "r" / "report.html").exists()


def test_malformed_scenarios(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("preset = [unclosed")
    assert main(["certify", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    with pytest.raises(ScenarioError, match="unknown key 'masss' in \\[plant\\]"):
        parse_scenario({"preset": "tang2019-physical", "plant": {"masss": 1.0}})
    with pytest.raises(ScenarioError, match="preset must be one of"):
        parse_scenario({"preset": "tang2020"})
    with pytest.raises(ScenarioError, match=r"\[trial\] N must be an integer, got 10.5"):
        parse_scenario({"preset": "tang2019-physical", "trial": {"N": 10.5}})
    with pytest.raises(ScenarioError, match=r"\[plant\] mass must be > 0, got -1"):
        parse_scenario({"preset": "tang2019-physical", "plant": {"mass": -1}})
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "missing.toml")
    with pytest.raises(ScenarioError, match="exceeds"):
        parse_scenario({"preset": "tang2019-physical", "trial": {"trials": 3}})


def test_corrupted_certificate_is_one_clear_error(tmp_path, capsys):
    p = tmp_path / "c.json"
    p.write_text("{not json")
    assert main(["verify", str(p)]) == 2
    err = capsys.readouterr().err
    assert "liftedilc: error:" in err and "c.json" in err


def test_example_scenario_file_parses():
    sf = load_scenario(Path(__file__).resolve().parent.parent / "examples" / "scenario.toml")
    assert sf.scenario.N == 1000 and sf.synthesis.robust_mass == (0.9, 1.1)


def test_reproduce_writes_both_presets(tmp_path, capsys):
    out = tmp_path / "repro"
    assert main(["reproduce", "--out", str(out), "--fast", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "tang2019-published" in text and "tang2019-physical" in text
    names = {p.name for p in out.iterdir()}
    assert {"report.html", "certificate-tang2019-published.json",
            "certificate-tang2019-physical.json"} <= names
    assert main(["reproduce", "--out", str(out), "--fast", "--quiet"]) == 2
    shutil.rmtree(out)


SYNTH = """
preset = "tang2019-physical"
[trial]
N = 120
trials = 5
[report]
trials = [2, 5]
[synthesis]
causal_taps = 12
lead = 12
grid = 256
certify_N = 5000
robust_mass = [0.95, 1.05]
compensation_taps = 4
"""


def test_synthesize_writes_certified_filter(tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_text(SYNTH)
    out = tmp_path / "out"
    assert main(["synthesize", str(scen), "--out", str(out), "--quiet"]) == 0
    filt = json.loads((out / "filter.json").read_text())
    assert filt["lead"] == 12 and len(filt["taps"]) == 24
    cert = json.loads((out / "certificate.json").read_text())
    # The pre-actuated design on the stabilized AMB loop is certified monotonic at N = 5000.
    assert cert["verdict"] == "monotonic" and cert["N"] == 5000
    assert filt["certificate"]["upper"] < 1
    assert main(["verify", str(out / "certificate.json")]) == 0
    import pickle

    import control as ct

    tf = pickle.loads((out / "filter.pkl").read_bytes())
    assert isinstance(tf, ct.TransferFunction) and tf.dt == 1e-5
    page = (out / "report.html").read_text()
    assert "norm-optimal ILC" in page and "paper&#x27;s P, Q" in page


def test_synthesize_refuses_the_published_preset(tmp_path, capsys):
    scen = tmp_path / "p.toml"
    scen.write_text('preset = "tang2019-published"\n[trial]\nN = 100\ntrials = 30\n')
    assert main(["synthesize", str(scen), "--out", str(tmp_path / "o")]) == 2
    assert "needs a stabilized loop" in capsys.readouterr().err


def test_compensation_gain_synthesis_beats_no_compensation():
    from liftedilc.apps.amb import load_preset
    from liftedilc.apps.amb.workflows import compensation_comparison

    out = compensation_comparison(load_preset("tang2019-physical"), n_taps=8, grid=512)
    rows = out["rows"]
    synth = next(v for k, v in rows.items() if k.startswith("synthesized"))
    analytic = rows["filtered T_f (analytic)"]
    # The synthesized gain minimizes the residual peak: below no compensation and below the
    # analytic filtered gain on the same grid (recomputed from the taps, not the solver).
    assert synth["residual"] < analytic["residual"] < out["none"]
    # The design ran on maps scaled by 1/max|Y_d| = 1/out["none"]: undo it.
    assert abs(synth["residual"] - out["design"].objective * out["none"]) <= (
        2e-3 * synth["residual"])
    # The lifted 30-trial check: the 2-norm of the disturbance-induced error improves.
    assert synth["e_norm"] < analytic["e_norm"]


def test_degenerate_parameters_and_forged_reports(tmp_path, certified):
    with pytest.raises(ScenarioError, match="cannot be built"):
        parse_scenario({"preset": "tang2019-physical", "plant": {"x0": 1e-9},
                        "trial": {"N": 50, "trials": 30}})
    # A forged certificate is not turned into a report.
    _, out = certified
    cert = json.loads((out / "certificate.json").read_text())
    cert["verdict"] = "monotonic"
    forged = tmp_path / "forged.json"
    forged.write_text(json.dumps(cert))
    assert main(["report", str(forged), "--out", str(tmp_path / "r")]) == 2
    assert not (tmp_path / "r").exists()


def test_causal_only_synthesis_is_refused_with_the_reason(tmp_path, capsys):
    scen = tmp_path / "c.toml"
    scen.write_text(SYNTH.replace("lead = 12", "lead = 0"))
    assert main(["synthesize", str(scen), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no causal learning filter" in err and "lead > 0" in err
    assert not (tmp_path / "o").exists()
