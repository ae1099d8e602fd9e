"""Generic scenario files: schema errors, plants from tf/zpk/ss and data, certification."""

from __future__ import annotations

import json
from pathlib import Path

import control as ct
import numpy as np
import pytest
from scipy import signal

from liftedilc.cli import main
from liftedilc.errors import ScenarioError
from liftedilc.scenario import build_model, certify_model, frequency_check, parse_generic
from liftedilc.scenario.data import read_frf, read_signal
from liftedilc.scenario.schema import load_generic

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

BASE = {"plant": {"num": [2.0], "den": [1.0, 3.0, 2.0]}, "law": {"type": "p", "kp": 0.5},
        "trial": {"N": 60, "dt": 0.05}}


def _with(**tables):
    d = json.loads(json.dumps(BASE))
    for k, v in tables.items():
        d[k] = v
    return d


def _zoh_markov(num, den, dt, n):
    """Markov parameters h_0..h_{n-1} by scipy (independent of python-control's c2d)."""
    A, B, C, D = signal.tf2ss(num, den)
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((A, B, C, D), dt, method="zoh")
    _, (h,) = signal.dimpulse((Ad, Bd, Cd, Dd, dt), n=n)
    return np.ravel(h)


def test_tf_zpk_ss_lift_to_the_same_markov_parameters():
    h = _zoh_markov([2.0], [1.0, 3.0, 2.0], 0.05, 62)
    A = [[0.0, 1.0], [-2.0, -3.0]]
    forms = [{"num": [2.0], "den": [1.0, 3.0, 2.0]},
             {"zeros": [], "poles": [-1.0, -2.0], "gain": 2.0},
             {"A": A, "B": [[0.0], [1.0]], "C": [[2.0, 0.0]], "D": [[0.0]]}]
    for plant in forms:
        m = build_model(parse_generic(_with(plant=plant)))
        assert m.shift == 1
        np.testing.assert_allclose(m.G.column, h[1:61], rtol=1e-9, atol=1e-14)


def test_p_type_certificate_brackets_the_dense_norm():
    m = build_model(parse_generic(BASE))
    cert = certify_model(m)
    h = _zoh_markov([2.0], [1.0, 3.0, 2.0], 0.05, 62)[1:61]
    G = np.array([[h[i - j] if i >= j else 0.0 for j in range(60)] for i in range(60)])
    s = np.linalg.norm(np.eye(60) - 0.5 * G, 2)
    assert cert.lower <= s * (1 + 1e-12) and s <= cert.upper * (1 + 1e-12)
    assert cert.verdict == ("monotonic" if s < 1 else cert.verdict)


def test_discrete_plant_with_its_own_dt_and_a_mismatch():
    m = build_model(parse_generic(_with(plant={"num": [0.5], "den": [1.0, -0.5],
                                               "dt": 0.05})))
    np.testing.assert_allclose(m.G.column[:3], [0.5, 0.25, 0.125])
    with pytest.raises(ScenarioError, match=r"\[plant\] dt = 0.1 differs"):
        build_model(parse_generic(_with(plant={"num": [0.5], "den": [1.0, -0.5],
                                               "dt": 0.1})))


def test_impulse_response_is_lifted_directly(tmp_path):
    h = 0.3 * 0.8 ** np.arange(80)
    h[0] = 0.0                                               # relative degree 1
    (tmp_path / "h.csv").write_text("time [s], h [m/N]\n" + "\n".join(
        f"{0.01 * k!r}, {float(v)!r}" for k, v in enumerate(h)))
    d = {"plant": {"impulse": "h.csv", "input_unit": "N", "output_unit": "m"},
         "law": {"type": "p", "kp": 1.0}, "trial": {"N": 40, "dt": 0.01}}
    m = build_model(parse_generic(d, source=str(tmp_path / "s.toml"), base=tmp_path))
    assert m.shift == 1
    np.testing.assert_array_equal(m.G.column, h[1:41])
    cert = certify_model(m)
    T = np.eye(40) - np.array([[h[1 + i - j] if i >= j else 0 for j in range(40)]
                               for i in range(40)])
    s = np.linalg.norm(T, 2)
    assert cert.lower <= s * (1 + 1e-12) <= cert.upper * (1 + 1e-12)
    # Too short for the trial, and a loop around measured data: refused with the reason.
    d["trial"]["N"] = 100
    with pytest.raises(ScenarioError, match="80 samples, the trial needs"):
        build_model(parse_generic(d, source="s.toml", base=tmp_path))
    d["trial"]["N"] = 40
    d["loop"] = {"num": [1.0], "den": [1.0]}
    with pytest.raises(ScenarioError, match="a measured impulse response is already"):
        build_model(parse_generic(d, source="s.toml", base=tmp_path))


@pytest.mark.parametrize("tables, pattern", [
    ({"plant": {"num": [1.0], "den": [1.0, 1.0], "mass": 2}}, r"unknown key 'mass' in \[plant\]"),
    ({"trial": {"N": 10.5, "dt": 0.1}}, r"\[trial\] N = 10.5: must be an integer"),
    ({"trial": {"N": 10, "dt": -1}}, r"\[trial\] dt = -1: must be > 0"),
    ({"law": {"type": "pid"}}, r"\[law\] type = 'pid': must be one of"),
    ({"law": {"type": "p"}}, r"\[law\] type = 'p' needs kp"),
    ({"law": {"type": "p", "kp": 1.0, "we": 1.0}}, r"takes kp, lead; got also we"),
    ({"plant": {"num": [1.0], "den": [1.0], "poles": [-1.0]}}, "mixes the forms"),
    ({"plant": {"num": ["x"], "den": [1.0]}}, r"\[plant\] num = 'x': must be a number"),
    ({"plant": {"num": [1.0], "den": [0.0]}}, r"\[plant\] den = \[0.0\]: must not be all zero"),
    ({"reference": {"type": "harmonic"}}, "needs frequency"),
    ({"limits": {"u_max": 0}}, r"\[limits\] u_max = 0: must be > 0"),
    ({"loop": {"gain": 3.0}}, "zpk model is missing zeros, poles"),
    ({"lopo": {}}, "unknown key 'lopo'"),
])
def test_every_malformed_value_names_file_key_and_value(tables, pattern):
    with pytest.raises(ScenarioError, match=pattern) as info:
        parse_generic(_with(**tables), source="my.toml")
    assert str(info.value).startswith("my.toml")


def test_unstable_loop_is_one_scenario_error():
    d = _with(loop={"num": [-50.0], "den": [1.0]})
    with pytest.raises(ScenarioError, match="cannot be built: inner loop is unstable"):
        build_model(parse_generic(d, source="x.toml"))


def test_references_on_the_error_window(tmp_path):
    m = build_model(parse_generic(_with(reference={"type": "step", "amplitude": 2.0,
                                                   "start": 0.5})))
    t = 0.05 * (1 + np.arange(60))                           # shift 1
    np.testing.assert_array_equal(m.reference, 2.0 * (t >= 0.5))
    m = build_model(parse_generic(_with(reference={"type": "harmonic", "amplitude": 1.0,
                                                   "frequency": 2.0})))
    np.testing.assert_allclose(m.reference, np.sin(2 * np.pi * 2.0 * t), atol=1e-15)
    (tmp_path / "r.csv").write_text("t [s], r [1]\n" + "\n".join(
        f"{0.05 * k}, {k}" for k in range(60)))
    d = _with(reference={"type": "csv", "file": "r.csv"})
    m = build_model(parse_generic(d, base=tmp_path))
    np.testing.assert_array_equal(m.reference, np.arange(60.0))


def test_csv_signals_are_validated(tmp_path):
    p = tmp_path / "e.csv"
    p.write_text("time [s], e [mm]\n0, 1\n0.1, 2\n0.2, 3\n")
    with pytest.raises(ScenarioError, match="'mm', the scenario's unit is 'm'"):
        read_signal(p, N=3, dt=0.1, unit="m", what="error")
    with pytest.raises(ScenarioError, match="3 samples, the trial has N = 4"):
        read_signal(p, N=4, dt=0.1, unit="mm", what="error")
    with pytest.raises(ScenarioError, match="sample time 0.1 s, the scenario's is 0.2 s"):
        read_signal(p, N=3, dt=0.2, unit="mm", what="error")
    p.write_text("0, 1\n0.1, nan\n")
    with pytest.raises(ScenarioError, match="line 2.*not finite"):
        read_signal(p, N=2, dt=0.1, unit="m", what="error")
    p.write_text("0, 1\n0.1, 2\n0.3, 3\n")
    with pytest.raises(ScenarioError, match="not uniformly spaced"):
        read_signal(p, N=3, dt=0.1, unit="m", what="error")


def test_frf_file_and_measured_check(tmp_path):
    dt = 0.01
    f = np.linspace(1.0, 50.0, 40)
    g = ct.c2d(ct.tf([1.0], [1.0, 1.0]), dt)
    resp = np.asarray(g(np.exp(2j * np.pi * f * dt))).ravel()
    (tmp_path / "g.csv").write_text("f [Hz], re, im\n" + "\n".join(
        f"{float(a)!r}, {float(b.real)!r}, {float(b.imag)!r}"
        for a, b in zip(f, resp, strict=True)))
    om, r, rad = read_frf(tmp_path / "g.csv", dt=dt, unit="1")
    np.testing.assert_allclose(om, 2 * np.pi * f * dt)
    assert np.all(rad == 0) and np.allclose(r, resp)
    with pytest.raises(ScenarioError, match=r"line 41: frequency 50 Hz is outside \(0, 25\] Hz"):
        read_frf(tmp_path / "g.csv", dt=0.02, unit="1")
    # An unsorted file names the line that breaks the order (line 1 is the header).
    rows = (tmp_path / "g.csv").read_text().splitlines()
    rows[5], rows[6] = rows[6], rows[5]
    (tmp_path / "u.csv").write_text("\n".join(rows))
    with pytest.raises(ScenarioError, match=r"u.csv, line 7: frequency .* does not increase "
                                            r"\(line 6 has"):
        read_frf(tmp_path / "u.csv", dt=dt, unit="1")
    d = {"plant": {"num": [1.0], "den": [1.0, 1.0], "frf": "g.csv"},
         "law": {"type": "p", "kp": 20.0}, "trial": {"N": 50, "dt": dt}}
    m = build_model(parse_generic(d, base=tmp_path))
    check, _ = frequency_check(m)
    # |1 - z g(z) L| at the measured points, recomputed here from the shipped response.
    ref = np.abs(1 - np.exp(2j * np.pi * f * dt) * resp * 20.0).max()
    assert abs(check.frf["max"] - ref) <= 1e-9 * ref


@pytest.mark.slow
def test_cli_certifies_a_generic_scenario(tmp_path, capsys):
    scen = tmp_path / "g.toml"
    scen.write_text('name = "first order"\n[plant]\nnum = [1.0]\nden = [1.0, 1.0]\n'
                    '[law]\ntype = "p"\nkp = 0.5\n[trial]\nN = 60\ndt = 0.05\ntrials = 5\n')
    out = tmp_path / "out"
    assert main(["certify", str(scen), "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    cert = json.loads((out / "certificate.json").read_text())
    assert cert["verdict"] == "monotonic" and "verdict: MONOTONIC" in text
    assert f"||T||_2 <= {cert['norm']['upper']:.6g}" in text
    assert main(["verify", str(out / "certificate.json")]) == 0
    # Too much gain: the map is refuted, exit status 1, the verdict is printed.
    scen.write_text(scen.read_text().replace("kp = 0.5", "kp = 40.0"))
    assert main(["certify", str(scen), "--out", str(tmp_path / "o2"), "--quiet"]) == 1
    assert "NOT PROVEN MONOTONIC" in capsys.readouterr().out
    # synthesize designs a robust Q-filtered law for a generic scenario too; its exit status
    # is what the written certificate and robust check say.
    code = main(["synthesize", str(scen), "--out", str(tmp_path / "o3"), "--quiet"])
    written = json.loads((tmp_path / "o3" / "certificate.json").read_text())
    robust = json.loads((tmp_path / "o3" / "robust-check.json").read_text())
    assert code == (0 if written["verdict"] == "monotonic" and robust["holds"] else 1)


@pytest.mark.parametrize("name", ["two_mass_stage.toml", "flexible_beam.toml"])
def test_example_scenarios_build(name):
    sc = load_generic(EXAMPLES / name)
    m = build_model(sc)
    assert m.T.shape == (m.n_in, m.n_in) and m.reference.size == sc.N


def test_errors_name_the_table_and_key_and_unstable_plants_warn(tmp_path, capsys):
    """A non-proper tf names [plant] num/den; a plant with a pole at s = 0 and no [loop]
    gets a warning (on stderr and in the report), the certificate is still written."""
    from liftedilc.cli import main

    scen = tmp_path / "s.toml"
    base = 'schema = 1\nname = "x"\n[law]\ntype = "p"\nkp = 5\n[trial]\nN = 60\ndt = 0.01\n'
    scen.write_text(base + "[plant]\nnum = [1.0, 2.0, 3.0]\nden = [1.0, 1.0]\n")
    assert main(["certify", str(scen), "--out", str(tmp_path / "a"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "[plant] num = [1.0, 2.0, 3.0] has degree 2 > 1 of den" in err
    assert "not proper" in err and not (tmp_path / "a").exists()
    scen.write_text(base + "[plant]\nnum = [1.0]\nden = [1.0, 0.0]\n")
    main(["certify", str(scen), "--out", str(tmp_path / "b"), "--quiet"])
    err = capsys.readouterr().err
    assert "warning:" in err and "the plant is not stable" in err and "[loop]" in err
    assert "the plant is not stable" in (tmp_path / "b" / "report.html").read_text()
    scen.write_text(base + "[plant]\nnum = [1.0]\nden = [1.0, 1.0]\n")
    main(["certify", str(scen), "--out", str(tmp_path / "c"), "--quiet"])
    assert "warning" not in capsys.readouterr().err


def test_inconclusive_structured_bound_is_decided_densely_up_to_the_shared_limit():
    """A flexure stage (30 Hz mode, a slow closed-loop pole |z| = 0.99923) with a
    synthesized Q-filtered law: at N + lead = 1003 the structured bound (1.027) straddles 1,
    the dense norm (numpy, 0.96928) does not. certify_model decides it as synthesize's
    acceptance does (DENSE_DECIDE_MAX_N), so certify and synthesize agree."""
    from liftedilc.certification import certify
    from liftedilc.certification.tolerances import DENSE_DECIDE_MAX_N
    from liftedilc.scenario.build import build_model, certify_model
    from liftedilc.scenario.schema import parse_generic

    A = [[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0],
         [-13843.525281307227, 11843.525281307227, -1.7566370614359172, 1.2566370614359172],
         [23687.050562614455, -23687.050562614455, 2.5132741228718345, -2.5132741228718345]]
    taps = [1.475188707102887, -0.30028355267716966, -0.25000932732952585,
            -0.20768143778535608, -0.17538544504699058, -0.14950520761433697,
            -0.1273823913645496, -0.10634612577183265, -0.08337635631847791,
            -0.06147643714869532, 0.13890822907297598]
    model = build_model(parse_generic({
        "plant": {"A": A, "B": [[0.0], [0.0], [1.0], [0.0]], "C": [[0.0, 1.0, 0.0, 0.0]]},
        "loop": {"num": [2.5, 500.0], "den": [1e-3, 1.0]},
        "law": {"type": "q-filtered", "taps": taps, "lead": 3, "q_cutoff": 10.0,
                "q_order": 2, "zero_phase": True},
        "trial": {"N": 1000, "dt": 1e-3}}))
    dense = float(np.linalg.norm(np.asarray(model.T.to_dense()), 2))
    assert 0.9692 < dense < 0.9694 and model.T.shape[0] <= DENSE_DECIDE_MAX_N
    alone = certify(model.T, evidence="all")
    assert alone.verdict == "inconclusive" and alone.upper > 1
    cert = certify_model(model)
    assert cert.verdict == "monotonic" and cert.lower <= dense <= cert.upper < 1
    assert any("the dense SVD was computed" in n for n in cert.notes)


def test_harmonic_reference_above_nyquist_is_refused(tmp_path, capsys):
    from liftedilc.cli import main

    scen = tmp_path / "s.toml"
    scen.write_text("\n".join([
        "schema = 1", "[plant]", "num = [1.0]", "den = [0.01, 1.0]",
        "[law]", 'type = "p"', "kp = 0.5",
        "[reference]", 'type = "harmonic"', "amplitude = 1.0", "frequency = 1500.0",
        "[trial]", "N = 200", "dt = 5e-4", ""]))
    assert main(["certify", str(scen), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "[reference] frequency = 1500 Hz is at or above the Nyquist frequency" in err
    assert "1000 Hz" in err and not (tmp_path / "o").exists()
