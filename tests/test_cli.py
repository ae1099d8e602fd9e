"""The command line: certify, verify, report, reproduce, and bad input."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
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
    # Both maps are "inconclusive" (see below): not proven monotonic, exit status 1.
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["certify", str(scen), "--out", str(out), "--quiet"]) == 1
    (base / "stdout.txt").write_text(buf.getvalue())
    return scen, out


def _cert(path: Path) -> dict:
    return json.loads(path.read_text())


@pytest.mark.slow
def test_certify_writes_report_certificate_and_figures(certified):
    _, out = certified
    names = {p.name for p in out.iterdir()}
    assert {"report.html", "certificate.json", "certificate-composite.json"} <= names
    assert {"error_norms_harmonic.png", "singular_values.png", "trajectories_harmonic.png",
            "bode.png"} <= names
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 4
    # T = beta (Gc Gc^T + beta I)^-1 has ||T||_2 <= 1 with sigma_min(Gc)^2 far below
    # eps * beta (docs/paper-corrections.md, section 9): 1 to rounding, which no
    # floating-point bound can separate from 1. The honest verdict is "inconclusive".
    for name in ("certificate.json", "certificate-composite.json"):
        cert = _cert(out / name)
        assert cert["verdict"] == "inconclusive", name
        assert cert["norm"]["lower"] <= 1.0 <= cert["norm"]["upper"]
        assert cert["norm"]["upper"] - cert["norm"]["lower"] < 1e-9
    assert "<td>classical</td><td>inconclusive</td>" in page
    assert "<td>composite</td><td>inconclusive</td>" in page


def test_certify_prints_the_verdicts_and_bounds(certified):
    _, out = certified
    text = (out.parent / "stdout.txt").read_text()
    assert "verdict: NOT PROVEN MONOTONIC" in text
    for name in ("certificate.json", "certificate-composite.json"):
        cert = _cert(out / name)
        line = next(ln for ln in text.splitlines() if ln.strip().startswith(name + ":"))
        assert "inconclusive" in line and f"||T||_2 <= {cert['norm']['upper']:.6g}" in line


def test_certified_bounds_bracket_an_independent_norm(certified):
    from liftedilc.apps.amb.presets import build_scenario

    sc = build_scenario("tang2019-physical", N=150, trials=5)
    T = np.asarray(sc.trial_map("classical").T)
    cert = _cert(certified[1] / "certificate.json")
    s = np.linalg.svd(T, compute_uv=False)                 # LAPACK, not the certifier
    assert cert["norm"]["lower"] <= s[0] * (1 + 1e-12)
    assert s[0] <= cert["norm"]["upper"] * (1 + 1e-12)


def test_existing_results_are_not_overwritten(certified, capsys):
    scen, out = certified
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    assert main(["certify", str(scen), "--out", str(out), "--quiet"]) == 2
    assert "nothing was written" in capsys.readouterr().err
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before


def test_verify_confirms_and_rejects_tampering(certified, tmp_path, capsys):
    _, out = certified
    assert main(["verify", str(out / "certificate.json")]) == 0
    assert capsys.readouterr().out.startswith("certificate verified")
    cert = _cert(out / "certificate.json")
    cert["norm"]["upper"] = 0.5 * float(cert["norm"]["upper"])
    bad = tmp_path / "tampered.json"
    bad.write_text(json.dumps(cert))
    assert main(["verify", str(bad)]) == 1
    text = capsys.readouterr().out
    assert text.startswith("certificate does NOT verify")
    # Halving the upper bound would make it "monotonic": verify recomputes and says so.
    assert "verdict (from the stored numbers): stored 'inconclusive', recomputed " \
           "'monotonic'" in text
    assert "norm.upper: stored" in text


def test_report_from_certificate(certified, tmp_path):
    _, out = certified
    assert main(["report", str(out / "certificate.json"), "--out", str(tmp_path / "r"),
                 "--quiet"]) == 0
    page = (tmp_path / "r" / "report.html").read_text()
    assert "verdict: inconclusive" in page and "Re-checked by liftedilc verify" in page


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


def test_every_failed_verification_exits_1(tmp_path, capsys):
    """An edited operator, a forged dtype, a duplicate key, work limits, an edited number:
    all are "does not verify" (exit 1); only a file that is no certificate is bad input."""
    from liftedilc import CausalToeplitz
    from liftedilc.certification import certify, content_hash

    good = certify(CausalToeplitz(0.5 * 0.5 ** np.arange(30))).to_dict()

    def write(name, d):
        d["certificate_sha256"] = content_hash(d)
        (tmp_path / name).write_text(json.dumps(d))
        return str(tmp_path / name)

    edits = {}
    d = json.loads(json.dumps(good))
    d["operator"]["data"]["column"]["data"] = "%%% not base64 %%%"
    edits["operator"] = write("op.json", d)
    d = json.loads(json.dumps(good))
    d["operator"]["data"]["column"]["dtype"] = "<c16"
    edits["dtype"] = write("dtype.json", d)
    d = json.loads(json.dumps(good))
    d["tolerances"]["max_grid"] = 2 ** 26
    edits["work"] = write("work.json", d)
    d = json.loads(json.dumps(good))
    d["norm"]["upper"] *= 0.5
    edits["number"] = write("number.json", d)
    text = json.dumps(good).replace('"verdict": ', '"verdict": "divergent", "verdict": ', 1)
    (tmp_path / "dup.json").write_text(text)
    edits["duplicate"] = str(tmp_path / "dup.json")
    for what, path in edits.items():
        assert main(["verify", path]) == 1, what
        assert "does NOT verify" in capsys.readouterr().out, what
    (tmp_path / "list.json").write_text("[1, 2]")
    for path in (tmp_path / "list.json", tmp_path / "missing.json"):
        assert main(["verify", str(path)]) == 2
        assert "liftedilc: error:" in capsys.readouterr().err


def test_example_scenario_file_parses():
    import tomllib

    path = Path(__file__).resolve().parent.parent / "examples" / "scenario.toml"
    sf = load_scenario(path)
    raw = tomllib.loads(path.read_text())            # the file itself, read independently
    o = sf.synthesis
    assert sf.scenario.N == 1000 and o.robust_mass == (0.7, 1.8) == tuple(
        raw["synthesis"]["robust_mass"])
    assert o.robust_resistance == (0.8, 1.25) and o.amplifier_hz == 5000.0
    assert o.ilc_delay == 1 and o.lead == raw["synthesis"]["lead"] == 5
    assert o.certify_N == 1000 and o.q_cutoffs_hz == (700.0, 800.0, 900.0, 1000.0)
    assert o.robust_sensor == (0.9, 1.1) == tuple(raw["synthesis"]["robust_sensor"])
    assert o.box_cells == (12, 3, 3) and o.mode_band_hz == (1100.0, 1300.0)
    assert o.current_limit == raw["limits"]["current"] == 2.5
    assert o.voltage_limit == raw["limits"]["voltage"] == 150.0
    assert o.noise_sigma == 1e-7 and o.reference_amplitude == 1e-5
    # An old file's certify_N = 10000 still parses (certify ignores it) ...
    assert parse_scenario({**raw, "synthesis": {**raw["synthesis"], "certify_N": 10_000}}
                          ).synthesis.certify_N == 10_000
    with pytest.raises(ScenarioError, match="unknown key 'peak'"):
        parse_scenario({**raw, "limits": {"peak": 1.0}})


@pytest.mark.slow
def test_reproduce_writes_both_presets(tmp_path, capsys):
    out = tmp_path / "repro"
    assert main(["reproduce", "--out", str(out), "--fast", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "tang2019-published" in text and "tang2019-physical" in text
    names = {p.name for p in out.iterdir()}
    assert {"report.html", "certificate-tang2019-published.json",
            "certificate-tang2019-physical.json"} <= names
    # The paper's map: rho(T) = 1 - 3.3e-13 < 1 but ||T||_2 = 1.00028 > 1
    # (docs/paper-corrections.md, section 3): it converges, but not monotonically.
    pub = _cert(out / "certificate-tang2019-published.json")
    assert pub["verdict"] == "asymptotic only"
    assert pub["spectral_radius"]["upper"] < 1 < pub["norm"]["lower"]
    assert abs(pub["norm"]["lower"] - 1.0002787) < 1e-6
    # The working design's T is non-expansive by construction and 1 to rounding.
    for name in ("certificate-tang2019-physical.json",
                 "certificate-tang2019-physical-composite.json"):
        phy = _cert(out / name)
        assert phy["verdict"] == "inconclusive", name
        assert phy["norm"]["lower"] <= 1.0 <= phy["norm"]["upper"]
    page = (out / "report.html").read_text()
    assert "SPEC" not in page and "docs/paper-corrections.md" in page
    assert main(["reproduce", "--out", str(out), "--fast", "--quiet"]) == 2
    shutil.rmtree(out)


SYNTH = """
preset = "tang2019-physical"
[trial]
N = 200
trials = 5
[report]
trials = [2, 5]
[synthesis]
q_cutoffs_hz = [1400]
robust_mass = [0.9, 1.1]
window_members = 1
grid = 256
compensation_taps = 4
"""


@pytest.fixture(scope="module")
def synthesized(tmp_path_factory):
    """One bearing synthesis (reduced uncertainty: mass x0.9..x1.1, one cutoff, N = 200)."""
    import contextlib
    import io

    tmp = tmp_path_factory.mktemp("synth")
    scen = tmp / "s.toml"
    scen.write_text(SYNTH)
    out = tmp / "out"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["synthesize", str(scen), "--out", str(out), "--quiet"])
    return code, buf.getvalue(), out


def _dense_tu_from_filter(filt: dict, N: int) -> np.ndarray:
    """T_u rebuilt from filter.json alone: python-control columns of the nominal closed loop,
    numpy convolution for L, forward-backward lfilter for Q (independent of the library)."""
    import control as ct
    import scipy.signal as sig

    from liftedilc.apps.amb import AMB_DEFAULT, amb_feedback, amb_linear_model

    dt, lead, taps = filt["dt"], filt["lead"], np.asarray(filt["taps"])
    nu = N + lead
    Pd = ct.c2d(amb_linear_model(AMB_DEFAULT)[0, 0], dt, "zoh")
    T = ct.feedback(Pd * amb_feedback().discrete, 1)
    G = np.empty((nu, nu))
    for j in range(nu):
        x = np.zeros(nu + 1)
        x[j] = 1.0
        G[:, j] = np.ravel(ct.forced_response(T, U=x).outputs)[1:]
    num, den = filt["Q"]["num"], filt["Q"]["den"]
    assert filt["Q"]["zero_phase"] is True and filt["Q"]["dt"] == dt
    cols = []
    for u in np.eye(nu):
        v = u - np.convolve(taps, G[lead:] @ u)[:nu]
        cols.append(sig.lfilter(num, den, sig.lfilter(num, den, v)[::-1])[::-1])
    return np.column_stack(cols)


@pytest.mark.slow
def test_synthesize_ships_the_robust_q_filtered_design(synthesized):
    code, printed, out = synthesized
    assert code == 0 and "verdict: MONOTONIC" in printed
    filt = json.loads((out / "filter.json").read_text())
    assert filt["kind"] == "robust_q_filtered" and filt["lead"] == 5
    assert len(filt["taps"]) == 45 and filt["Q"]["cutoff_hz"] == 1400
    cert = _cert(out / "certificate.json")
    # certificate.json: the nominal finite-window map at N = 200 (input window N + lead).
    assert cert["verdict"] == "monotonic" and cert["N"] == 205
    ref = np.linalg.norm(_dense_tu_from_filter(filt, 200), 2)
    assert cert["norm"]["lower"] <= ref * (1 + 1e-7) and ref <= cert["norm"]["upper"] * (
        1 + 1e-7), (ref, cert["norm"])
    assert filt["certificate"]["upper"] == cert["norm"]["upper"] < 1
    assert any("proves NOMINAL monotonic" in n for n in cert["notes"])
    assert main(["verify", str(out / "certificate.json")]) == 0
    # robust.json: the frequency condition over the uncertainty, each member's bound < 1.
    rob = json.loads((out / "robust.json").read_text())
    assert rob["claim"].startswith("robust monotonic") and rob["upper"] < 1
    assert all(c["verdict"] == "monotonic" for c in filt["window"]["certificates"])
    page = (out / "report.html").read_text()
    for text in ("What is proven", "delay margin", "applied voltage rms", "peak voltage",
                 "norm-optimal ILC", "paper&#x27;s P, Q", "Compensation gain"):
        assert text in page, text


def _bearing_law_by_hand(filt: dict, u: np.ndarray, e: np.ndarray) -> np.ndarray:
    """``u_next = Q (u + L e)`` from filter.json's numbers: numpy convolution for L, scipy
    forward-backward filtering (zero initial state) for the zero-phase Q."""
    import scipy.signal as sig

    law = filt["law"]
    taps, b, a = np.asarray(law["taps"]), np.asarray(law["q_num"]), np.asarray(law["q_den"])
    assert law["zero_phase"] is True and law["lead"] == filt["lead"]
    x = u + np.convolve(taps, e)[:u.size]
    return sig.lfilter(b, a, sig.lfilter(b, a, x)[::-1])[::-1]


@pytest.mark.slow
def test_bearing_folder_verifies_and_init_design_runs_the_certified_law(synthesized, tmp_path,
                                                                         capsys):
    _, _, out = synthesized
    capsys.readouterr()
    assert main(["verify", str(out)]) == 0
    cap = capsys.readouterr()
    printed = cap.out
    assert "folder verified" in printed
    # The minute of re-proving is never silent: a line per file on stderr.
    for name in ("certificate.json", "filter.json", "robust.json", "compensation.json"):
        assert f"verifying {name}" in cap.err, (name, cap.err)
    for name in ("certificate.json", "filter.json", "robust.json", "compensation.json"):
        assert name in printed, name
    assert main(["verify", str(out / "robust.json")]) == 0       # a claim: its folder
    run = tmp_path / "run"
    assert main(["init", str(out.parent / "s.toml"), "--design", str(out), "--out", str(run),
                 "--quiet"]) == 0
    filt = json.loads((out / "filter.json").read_text())
    body = json.loads((run / "run.json").read_text())["body"]
    assert body["origin"]["filter_sha256"] == filt["claim_sha256"]
    N, dt, lead = 200, filt["law"]["dt"], filt["law"]["lead"]
    u = np.loadtxt(run / "u_0.csv", delimiter=",", skiprows=1)[:, 1]
    assert u.size == N + lead and not np.any(u)
    rng = np.random.default_rng(4)
    for k in range(2):
        e = 1e-6 * np.sin(2 * np.pi * 477.0 * dt * np.arange(1, N + 1)) + \
            1e-8 * rng.standard_normal(N)
        ef = tmp_path / f"e_{k}.csv"
        ef.write_text("time [s], e [m]\n" + "".join(f"{(j + 1) * dt!r}, {v!r}\n"
                                                    for j, v in enumerate(e.tolist())))
        # Made-up errors: the prediction need not hold; the law is what is tested.
        assert main(["learn", str(run), "--error", str(ef), "--accept-mismatch"]) in (0, 1)
        u_next = np.loadtxt(run / f"u_{k + 1}.csv", delimiter=",", skiprows=1)[:, 1]
        ref = _bearing_law_by_hand(filt, u, e)
        assert np.max(np.abs(u_next - ref)) <= 1e-12 * np.max(np.abs(ref))
        u = u_next


def _tampered(out: Path, tmp: Path, name: str, edit, rehash: bool = True) -> Path:
    from liftedilc.scenario.claims import claim_hash

    forged = tmp / f"forged-{len(list(tmp.iterdir()))}"
    shutil.copytree(out, forged)
    doc = json.loads((forged / name).read_text())
    edit(doc)
    if rehash:
        doc["claim_sha256"] = claim_hash(doc)
    (forged / name).write_text(json.dumps(doc))
    return forged


@pytest.mark.slow
def test_bearing_folder_tamperings_are_named(synthesized, tmp_path, capsys):
    from liftedilc.scenario.claims import verify_folder

    _, _, out = synthesized

    def tap(d):
        d["law"]["taps"][3] *= 1.01

    def lower(d):
        d["upper"] *= 0.9

    def dc(d):
        d["taps"][0] += 1e-4

    def plant(d):
        # Another bearing, consistently forged: text, its hash and its tables.
        import hashlib
        import tomllib

        text = d["bearing"]["text"] + "\n[plant]\nmass = 1.7\n"
        d["bearing"].update(text=text, sha256=hashlib.sha256(text.encode()).hexdigest(),
                            tables=tomllib.loads(text))

    cases = [("filter.json", tap, True), ("filter.json", tap, False),
             ("robust.json", lower, True), ("compensation.json", dc, True),
             ("filter.json", plant, True)]
    for name, edit, rehash in cases:
        forged = _tampered(out, tmp_path, name, edit, rehash)
        res = verify_folder(forged)
        assert not res.ok and any(p[0].startswith(name) for p in res.problems), (
            name, res.problems)
        capsys.readouterr()
        assert main(["verify", str(forged)]) == 1
        assert name in capsys.readouterr().out
    for name in ("robust.json", "compensation.json"):      # a deleted claim is named
        forged = _tampered(out, tmp_path, "filter.json", lambda d: None, False)
        (forged / name).unlink()
        res = verify_folder(forged)
        assert not res.ok and any(p[0] == name for p in res.problems), res.problems
    # init --design refuses a forged folder and writes nothing.
    forged = _tampered(out, tmp_path, "filter.json", tap, True)
    run = tmp_path / "r"
    assert main(["init", str(out.parent / "s.toml"), "--design", str(forged), "--out",
                 str(run), "--quiet"]) == 1
    assert not run.exists()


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
    # The lifted 30-trial check. DC exact and <= 1 V rms noise: better where the DC match
    # shows (the late trial); the transient 2-norm is the price of the noise limit.
    assert synth["e_tail"] < analytic["e_tail"]
    assert synth["noise_rms"] <= 1.0 * (1 + 1e-6)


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


def test_synthesize_refuses_a_window_beyond_the_measured_range(tmp_path, capsys):
    scen = tmp_path / "w.toml"
    scen.write_text(SYNTH + "certify_N = 200000\n")
    assert main(["synthesize", str(scen), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "certify_N = 200000 exceeds 100000" in err and not (tmp_path / "o").exists()


def test_synthesis_without_an_accepted_candidate_writes_nothing(tmp_path, capsys):
    # |L| <= 1e-6 cannot learn: the robust SOCP has no solution below the design margin.
    scen = tmp_path / "c.toml"
    scen.write_text(SYNTH.replace("window_members = 1", "window_members = 1\nmax_gain = 1e-6")
                    .replace("robust_mass = [0.9, 1.1]\n", ""))
    # Exit 3, not 2: the input is valid, the stated set admits no design.
    assert main(["synthesize", str(scen), "--out", str(tmp_path / "o"), "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "no design" in err and "no candidate bandwidth passes" in err and "1400 Hz" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_python_m_liftedilc_help():
    proc = subprocess.run([sys.executable, "-m", "liftedilc", "--help"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: liftedilc")
    for command in ("reproduce", "certify", "synthesize", "verify", "report", "summary"):
        assert command in proc.stdout
    proc = subprocess.run([sys.executable, "-m", "liftedilc", "nonsense"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2 and "invalid choice" in proc.stderr


@pytest.mark.parametrize("command", ["reproduce", "certify", "synthesize", "verify", "report",
                                     "summary"])
def test_every_help_has_a_description_an_example_and_exit_codes(command, capsys):
    with pytest.raises(SystemExit) as stop:
        main([command, "--help"])
    assert stop.value.code == 0
    text = capsys.readouterr().out
    assert f"liftedilc {command}" in text.split("example:")[1]
    assert "exit status:" in text and "  2  bad input" in text
    if command in ("certify", "synthesize"):
        assert "  0  every certified trial map is proven monotonic" in text
        assert "  1  a certified map is not proven monotonic" in text


def test_bad_input_is_exit_2_with_one_line(tmp_path, capsys):
    # An output "folder" under a regular file: refused, one line, no traceback.
    blocker = tmp_path / "file"
    blocker.write_text("x")
    scen = tmp_path / "s.toml"
    scen.write_text(SMALL)
    assert main(["certify", str(scen), "--out", str(blocker / "sub"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("liftedilc: error:") and err.count("\n") == 1
    assert "Traceback" not in err
    # A scenario error with a multi-line message is printed on one line.
    bad = tmp_path / "bad.toml"
    bad.write_text('preset = "tang2019-physical"\n[trial]\nN = "many"\n')
    assert main(["certify", str(bad), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "[trial] N" in err and "'many'" in err
    assert str(bad) in err                                   # the file is named too


def test_verdict_lines_read_the_written_certificates(tmp_path):
    from liftedilc import CausalToeplitz, certify
    from liftedilc.cli import verdict_lines

    good = certify(CausalToeplitz(0.5 * 0.5 ** np.arange(30))).save(tmp_path / "certificate.json")
    bad = certify(CausalToeplitz([0.5, 10.0] + [0.0] * 8)).save(tmp_path / "certificate-b.json")
    lines, ok = verdict_lines([good])
    assert ok and lines[0].startswith("verdict: MONOTONIC")
    lines, ok = verdict_lines([good, bad, tmp_path / "report.html"])
    assert not ok and lines[0].startswith("verdict: NOT PROVEN MONOTONIC")
    assert "asymptotic only" in lines[2] and len(lines) == 3
    # The bearing's robust.json and the generic robust-check.json both count: a robust
    # condition that fails makes the run not proven, whatever the nominal certificate says.
    import json
    for name in ("robust.json", "robust-check.json"):
        (tmp_path / name).write_text(json.dumps({"holds": False, "upper": 1.02,
                                                  "members": [{}], "frf": None}))
        lines, ok = verdict_lines([good, tmp_path / name])
        assert not ok and any("FAILS" in x and "1.02" in x for x in lines), lines
    assert verdict_lines([tmp_path / "report.html"])[1] is False


def test_a_bound_is_never_printed_on_the_other_side_of_one():
    from liftedilc.cli import _bound

    # 1 + 2.2e-12 at 6 digits is "1", which would read as ||T||_2 <= 1.
    assert float(_bound(1.0000000000022204)) > 1.0
    assert float(_bound(0.9999999)) < 1.0
    assert _bound(1.0) == "1" and _bound(0.5) == "0.5"


def test_a_scenario_command_parses_its_file_once_and_never_stale(tmp_path, monkeypatch,
                                                                  capsys):
    """One dispatch (``scenario_kind``) and one parse per command; an edit is re-read."""
    import tomllib

    import liftedilc.scenario.schema as schema

    calls = []
    real = tomllib.loads
    monkeypatch.setattr(schema.tomllib, "loads", lambda text: calls.append(text) or real(text))
    scen = tmp_path / "g.toml"
    body = ('[plant]\nnum = [1.0]\nden = [1.0, 1.0]\n[law]\ntype = "p"\nkp = 0.5\n'
            '[trial]\nN = 40\ndt = 0.05\ntrials = 3\n')
    scen.write_text(body)
    assert main(["certify", str(scen), "--out", str(tmp_path / "a"), "--quiet"]) == 0
    assert len(calls) == 1
    # Same size, written at once: a stat-based cache could serve the old table; this
    # one compares the text, so the refuted gain is seen (exit 1, not the old verdict).
    scen.write_text(body.replace("kp = 0.5", "kp = 9.9"))
    assert main(["certify", str(scen), "--out", str(tmp_path / "b"), "--quiet"]) == 1
    assert len(calls) == 2 and "kp = 9.9" in calls[-1]
    assert "NOT PROVEN MONOTONIC" in capsys.readouterr().out


_BLAS_PROBE = (
    "import os, sys\n"
    "from liftedilc.cli import BLAS_THREAD_VARIABLES, main\n"
    "main(['summary'])\n"
    "print('PROBE', [os.environ.get(v) for v in BLAS_THREAD_VARIABLES])\n")


@pytest.mark.parametrize("preset, expected", [
    ({}, ["1", "1", "1", "1"]),
    # A user's own setting wins, OpenMP's too (OpenBLAS would read a 1 of its own first).
    ({"OPENBLAS_NUM_THREADS": "2"}, ["2", None, None, None]),
    ({"OMP_NUM_THREADS": "2"}, [None, None, None, "2"]),
])
def test_command_runs_blas_on_one_thread_unless_the_user_says(preset, expected):
    import os

    from liftedilc.cli import BLAS_THREAD_VARIABLES

    env = {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_VARIABLES}
    proc = subprocess.run([sys.executable, "-c", _BLAS_PROBE], capture_output=True,
                          text=True, env={**env, **preset}, timeout=120)
    assert proc.returncode == 0, proc.stderr
    line = next(x for x in proc.stdout.splitlines() if x.startswith("PROBE"))
    assert line == f"PROBE {expected}"


def test_candidate_reasons_are_cut_at_a_word():
    from liftedilc.cli import _short

    reason = "SOCP: the solver CLARABEL returned status 'infeasible' (the constraints clash)"
    short = _short(reason)
    assert short.endswith(" ...") and len(short) <= 72
    assert reason.startswith(short[:-4]) and reason[len(short) - 4] == " "
    assert "'infeasible'" in short and _short("fine") == "fine"


def test_chosen_design_worse_than_no_learning_is_warned(tmp_path):
    """A chosen candidate whose converged error exceeds the reference in the band (1.024)
    gets a warning line; one below 1 does not."""
    from liftedilc.cli import tradeoff_lines

    def lines(conv):
        rec = {"Q": {"cutoff_hz": 10.0}, "tradeoff": [
            {"cutoff_hz": 10.0, "feasible": True, "robust_upper": 0.97, "band_rate": 0.97,
             "converged_error": conv}]}
        (tmp_path / "filter.json").write_text(json.dumps(rec))
        return tradeoff_lines([tmp_path / "filter.json"])
    assert any(ln.startswith("warning: the chosen design's converged error reaches 1.024x")
               for ln in lines(1.024))
    assert not any("warning" in ln for ln in lines(0.5))


def test_empty_out_folder_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(["certify", "examples/scenario.toml", "--out", ""])
    assert exc.value.code == 2
    assert "--out: an empty folder name" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
