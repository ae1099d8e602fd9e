"""The review of machines that do not reset (trials back to back), checked against an
independent machine: a ZOH plant and a Tustin controller closed by hand in numpy, run sample
by sample, and the Q-filtered law written with scipy's filters (never the toolkit's lifting,
no-reset model or law)."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import control as ct
import numpy as np
import pytest
import scipy.signal as sg
from scipy.linalg import expm

from liftedilc.cli import main
from liftedilc.errors import LiftedILCError
from liftedilc.repetitive import simulate_repetitive_time_domain
from liftedilc.scenario.build import build_model
from liftedilc.scenario.data import write_signal
from liftedilc.scenario.noreset import back_to_back_norms, noreset_options, noreset_outputs
from liftedilc.scenario.schema import load_generic
from liftedilc.scenario.trials import init_run, learn, trial_text

# -- the independent machine -------------------------------------------------------------
P1 = {"num": [1.0], "den": [1.0, 0.628, 987.0], "loop": ([37.0, 2961.0], [0.002, 1.0]),
      "dt": 5e-4}
P2 = {"num": [1.0], "den": [1.0, 0.0, -100.0], "loop": ([20.0, 400.0], [0.002, 1.0]),
      "dt": 1e-3}


def closed_loop(p: dict):
    """``x+ = A x + B rho + Bd d``, ``y = C x``: ZOH plant, Tustin controller on ``rho - y``;
    the disturbance enters with the plant input."""
    Ac, Bc, Cc, _ = sg.tf2ss(p["num"], p["den"])
    n, dt = Ac.shape[0], p["dt"]
    Mx = np.zeros((n + 1, n + 1))
    Mx[:n, :n], Mx[:n, n:] = Ac, Bc
    E = expm(Mx * dt)
    Ap, Bp = E[:n, :n], E[:n, n:]
    b, a, _ = sg.cont2discrete(p["loop"], dt, method="bilinear")
    Ak, Bk, Ck, Dk = sg.tf2ss(np.ravel(b), np.ravel(a))
    A = np.block([[Ap - Bp @ Dk @ Cc, Bp @ Ck], [-Bk @ Cc, Ak]])
    B = np.vstack([Bp @ Dk, Bk])
    Bd = np.vstack([Bp, np.zeros((Ak.shape[0], 1))])
    return A, B[:, 0], Bd[:, 0], np.hstack([Cc, np.zeros((1, Ak.shape[0]))]).ravel()


class QLaw:
    """``u+ = Q(u + L e)``: FIR ``L`` (taps from the lead), ``Q`` a Butterworth (zero phase:
    forward and backward, zero initial state)."""

    def __init__(self, taps, lead, N, fc, order, dt, zero_phase):
        self.taps, self.lead, self.N, self.nu = np.asarray(taps, float), lead, N, N + lead
        self.b, self.a = sg.butter(order, fc, fs=1 / dt)
        self.zero_phase = zero_phase

    def update(self, u, e):
        full = np.convolve(self.taps, e)
        v = u.copy()
        v[:min(full.size, self.nu)] += full[:self.nu]
        y = sg.lfilter(self.b, self.a, v)
        return sg.lfilter(self.b, self.a, y[::-1])[::-1] if self.zero_phase else y


def machine(loop, nu, N, trials, *, r, law=None, inputs=None, w=None):
    """Trials back to back sample by sample from rest: errors per trial and start states."""
    A, B, Bd, C = loop
    x = np.zeros(A.shape[0])
    u = np.zeros(nu)
    errs, states = [], []
    for k in range(trials + 1):
        if inputs is not None:
            u = inputs(k)
        states.append(x.copy())
        wk = np.zeros(nu) if w is None else w(k)
        ys = np.empty(nu + 1)
        ys[0] = C @ x
        for t in range(nu):
            x = A @ x + B * u[t] + Bd * wk[t]
            ys[t + 1] = C @ x
        e = r - ys[nu - N + 1:]
        errs.append(e)
        if law is not None:
            u = law.update(u, e)
    return np.array(errs), np.array(states)


def p1_toml(N=300, lead=28, extra=""):
    return textwrap.dedent(f"""\
        schema = 1
        name = "p1"
        [plant]
        num = [1.0]
        den = [1.0, 0.628, 987.0]
        input_unit = "N"
        output_unit = "m"
        [loop]
        num = [37.0, 2961.0]
        den = [0.002, 1.0]
        [law]
        type = "q-filtered"
        taps = [0.7]
        lead = {lead}
        q_cutoff = 20.0
        q_order = 2
        zero_phase = true
        [reference]
        type = "harmonic"
        amplitude = 0.001
        frequency = 10.0
        [trial]
        N = {N}
        dt = 5e-4
        trials = 5
        """) + extra


def p2_toml(reset: bool) -> str:
    return textwrap.dedent(f"""\
        schema = 1
        name = "p2"
        [plant]
        num = [1.0]
        den = [1.0, 0.0, -100.0]
        [loop]
        num = [20.0, 400.0]
        den = [0.002, 1.0]
        [law]
        type = "q-filtered"
        taps = [2.5]
        lead = 0
        q_cutoff = 20.0
        q_order = 2
        zero_phase = false
        [reference]
        type = "step"
        amplitude = 0.01
        start = 0.0
        [trial]
        N = 40
        dt = 1e-3
        reset = {str(reset).lower()}
        [disturbance]
        type = "periodic"
        amplitude = 1.0
        frequency = 25.0
        """)


def p1_reference(N):
    return 0.001 * np.sin(2 * np.pi * 10.0 * 5e-4 * np.arange(1, N + 1))


# -- item 1: learn on a machine that does not reset ----------------------------------------
def test_learn_makes_no_reset_prediction_back_to_back(tmp_path):
    """The machine of the scenario, back to back, grows from trial 1 to trial 2 (the carried
    state): the reset map's ||T||_2 x previous is not a bound there, and learn must not raise
    MODEL MISMATCH from it (it did: trial 2, 0.0047 > 0.000775)."""
    (tmp_path / "s.toml").write_text(p1_toml(extra="reset = false\n"))
    run = init_run(tmp_path / "s.toml", tmp_path / "run")
    assert run["noreset"]["model"] == "no reset" and run["noreset"]["verdict"] == "monotonic"
    loop, N, nu = closed_loop(P1), 300, 328
    r = p1_reference(N)

    def planned(k):
        return np.loadtxt(tmp_path / "run" / f"u_{k}.csv", delimiter=",", skiprows=1)[:, 1]

    norms = []
    A, B, _, C = loop
    x = np.zeros(A.shape[0])
    for k in range(4):
        u = planned(k)
        ys = np.empty(nu + 1)
        ys[0] = C @ x
        for t in range(nu):
            x = A @ x + B * u[t]
            ys[t + 1] = C @ x
        e = r - ys[nu - N + 1:]
        norms.append(float(np.linalg.norm(e)))
        path = tmp_path / f"e_{k}.csv"
        path.write_text(write_signal(5e-4, dt=5e-4, values=e, name="e", unit="m"))
        rec = learn(tmp_path / "run", path)
        assert rec["alarm"] is False and rec["prediction"]["bound"] is None
        assert "no per-trial prediction" in trial_text(rec, run, tmp_path / "run")
    # The growth a reset-map prediction would have flagged (independent machine).
    assert norms[2] > 1.5 * norms[1]
    assert norms[2] > run["upper"] * norms[1] * (1 + run["tolerance"])
    assert main(["status", str(tmp_path / "run")]) == 0
    # verify RUN recomputes the recorded no-reset verdict; an edited one is named.
    from liftedilc.scenario.claims import FolderVerification
    from liftedilc.scenario.runcheck import _recompute_noreset, verify_run

    res = verify_run(tmp_path / "run")
    assert res.ok and "run.json's no-reset verdict" in res.checked, res.problems
    for key, value in (("bound", 0.5 * run["noreset"]["bound"]), ("verdict", "divergent")):
        edited = FolderVerification(tmp_path / "run")
        _recompute_noreset(tmp_path / "run", {**run, "noreset": {**run["noreset"],
                                                                 key: value}}, edited)
        assert [p[0] for p in edited.problems] == [f"run.json: noreset.{key}"]


# -- item 3: the report's figure is back to back -------------------------------------------
def test_report_trials_back_to_back_match_independent_machine():
    sc = load_generic_text(p1_toml(extra="reset = false\n"))
    norms, start = back_to_back_norms(build_model(sc), noreset_options(sc.raw), 5)
    law = QLaw([0.7], 28, 300, 20.0, 2, 5e-4, True)
    E, _ = machine(closed_loop(P1), 328, 300, 5, r=p1_reference(300), law=law)
    ref = np.linalg.norm(E, axis=1)
    assert start == "trial 0 from rest"
    np.testing.assert_allclose(norms, ref, rtol=1e-7)
    assert ref[2] > ref[1]                  # not the reset run (0.00266 -> 0.00133)


def load_generic_text(text: str, tmp=None):
    import tempfile

    d = Path(tempfile.mkdtemp()) if tmp is None else tmp
    (d / "s.toml").write_text(text)
    return load_generic(d / "s.toml")


# -- item 4: the converged error with the reference, settled --------------------------------
def test_converged_error_with_reference_settled():
    """A synchronized 15 Hz disturbance (3 periods per 400-sample trial): the converged rms
    with the scenario's reference and the rms without learning, against 500 trials of the
    independent machine from rest (settled there; the toolkit starts in the steady state)."""
    dist = ('[disturbance]\ntype = "periodic"\namplitude = 2.0\nfrequency = 15.0\n'
            'phase = 0.3\n')
    sc = load_generic_text(p1_toml(N=372, lead=28, extra="reset = false\n" + dist))
    lines, files = noreset_outputs(build_model(sc))
    rec = json.loads(files["noreset-certificate.json"])["disturbance"]
    assert rec["reference"] is True and rec["trial_periodic"] is True
    assert "reference and disturbance" in lines[-1]
    N, nu, dt = 372, 400, 5e-4
    r = p1_reference(N)

    def w(k):
        return 2.0 * np.sin(2 * np.pi * 15.0 * dt * (k * nu + np.arange(nu)) + 0.3)
    K = 500
    loop = closed_loop(P1)
    F, _ = machine(loop, nu, N, K, r=r, w=w)
    E, _ = machine(loop, nu, N, K, r=r, w=w, law=QLaw([0.7], 28, N, 20.0, 2, dt, True))
    fb = float(np.sqrt(np.mean(F[-1] ** 2)))
    conv = float(np.sqrt(np.mean(E[-1] ** 2)))
    assert rec["feedback_only_rms"] == pytest.approx(fb, rel=1e-6)
    assert rec["converged_rms"] == pytest.approx(conv, rel=1e-6)
    # Without the reference (the old report's number) it is another value altogether.
    F0, _ = machine(loop, nu, N, K, r=np.zeros(N), w=w)
    assert abs(float(np.sqrt(np.mean(F0[-1] ** 2))) - fb) > 0.1 * fb


def test_feedback_steady_state_unsynchronized():
    """The steady state the converged error starts from, against 500 trials from rest."""
    from liftedilc import p_type
    from liftedilc.laws import ArimotoLaw
    from liftedilc.noreset import noreset_model
    from liftedilc.periodic import PeriodicDisturbance, feedback_steady_state

    A, B, Bd, C = closed_loop(P1)
    nu, dt = 300, 5e-4
    loop = ct.ss(A, np.column_stack([B, Bd]), C.reshape(1, -1), np.zeros((1, 2)), dt)
    m = noreset_model(loop, ArimotoLaw(p_type(0.5, nu)))
    om = 2 * np.pi * 15.0
    K = 500

    def w(k):
        return 2.0 * np.sin(om * dt * (k * nu + np.arange(nu)) + 0.3)
    _, X = machine((A, B, Bd, C), nu, nu, K, r=np.zeros(nu), w=w)
    later = PeriodicDisturbance(2.0, om, 0.3 + om * dt * nu * K)
    np.testing.assert_allclose(feedback_steady_state(m, later), X[-1],
                               rtol=1e-6, atol=1e-9 * np.abs(X[-1]).max())


# -- item 2: divergent verdicts, the declared model ----------------------------------------
def test_divergent_map_has_no_converged_error(tmp_path, capsys):
    sc = load_generic_text(p2_toml(reset=False), tmp_path)
    lines, files = noreset_outputs(build_model(sc))
    body = json.loads(files["noreset-certificate.json"])
    assert body["verdict"] == "divergent" and body["disturbance"]["converged_rms"] is None
    assert "learning diverges" in lines[-1] and "converged rms" not in lines[-1]
    # Independent: the dense joint map on (x_k, u_k) from one-trial simulations.
    A, B, Bd, C = closed_loop(P2)
    law = QLaw([2.5], 0, 40, 20.0, 2, 1e-3, False)
    n, nu = A.shape[0], 40
    M = np.empty((n + nu, n + nu))
    for j in range(n + nu):
        z = np.zeros(n + nu)
        z[j] = 1.0
        x, u = z[:n].copy(), z[n:]
        ys = np.empty(nu + 1)
        ys[0] = C @ x
        for t in range(nu):
            x = A @ x + B * u[t]
            ys[t + 1] = C @ x
        M[:n, j], M[n:, j] = x, law.update(u, -ys[1:])
    rho = float(np.max(np.abs(np.linalg.eigvals(M))))
    assert 1.0 < body["rho_lower"] <= rho
    # The verdict line prints the proof, not an upper bound above 1.
    (tmp_path / "noreset-certificate.json").write_text(files["noreset-certificate.json"])
    assert main(["certify", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
                 "--quiet"]) == 1
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if "noreset-certificate.json:" in ln)
    assert f"rho(M) >= {body['rho_lower']:.6g} > 1" in line and "||M||_W <=" not in line


def test_reset_true_with_disturbance_follows_reset_certificate(tmp_path, capsys):
    (tmp_path / "s.toml").write_text(p2_toml(reset=True))
    assert main(["certify", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
                 "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "for information: the scenario declares reset = true" in out
    html = (tmp_path / "o" / "report.html").read_text()
    assert "Declared model: reset" in html and "Model proven: reset" not in html


def test_monotonic_noreset_headline_names_the_weighted_norm(tmp_path, capsys):
    (tmp_path / "s.toml").write_text(p1_toml(extra="reset = false\n"))
    assert main(["certify", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
                 "--quiet"]) == 0
    out = capsys.readouterr().out
    head = next(ln for ln in out.splitlines() if ln.startswith("verdict:"))
    assert "||M||_W < 1" in head and "not ||e_k||_2" in head
    # item 5: the single file verifies as the folder does; report says what to pass.
    claim = tmp_path / "o" / "noreset-certificate.json"
    assert main(["verify", str(claim)]) == 0
    assert main(["report", str(claim), "--out", str(tmp_path / "rep")]) == 2
    err = capsys.readouterr().err
    assert "no-reset claim" in err and "certificate.json" in err
    doc = json.loads(claim.read_text())
    doc["bound"] = 0.5
    forged = tmp_path / "forged" / "noreset-certificate.json"
    forged.parent.mkdir()
    forged.write_text(json.dumps(doc))
    assert main(["verify", str(forged)]) == 1


# -- item 6: bad input ----------------------------------------------------------------------
@pytest.mark.parametrize("extra, words", [
    ('[disturbance]\namplitude = 1.0\nfrequency = 15.0\nB = [[0.0], [1.0]]\n',
     "[disturbance] B needs a state-space [plant]"),
    ('[disturbance]\namplitude = 1.0\nfrequency = 1500.0\n', "Nyquist frequency 1000 Hz"),
])
def test_bad_disturbance_refused(tmp_path, capsys, extra, words):
    (tmp_path / "s.toml").write_text(p1_toml(extra="reset = false\n" + extra))
    assert main(["certify", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
                 "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


def test_not_trial_periodic_warning_is_one_line(tmp_path, capsys):
    dist = '[disturbance]\namplitude = 2.0\nfrequency = 15.0\n'
    (tmp_path / "s.toml").write_text(p1_toml(extra="reset = false\n" + dist))
    assert main(["certify", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
                 "--quiet"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("liftedilc: warning: the periodic disturbance")
    assert "NotTrialPeriodicWarning" not in err[0]


@pytest.mark.parametrize("kwargs, words", [
    ({"N": -5}, "N"),
    ({"N": 0}, "N"),
    ({"exogenous": np.ones((7, 1))}, "exogenous must have shape"),
    ({"lead": 2}, "lead = 2 needs more than 2 taps"),
    ({"lead": 1, "N": 0}, "N"),
])
def test_simulate_repetitive_time_domain_checks(kwargs, words):
    loop = ct.ss([[0.5]], [[1.0, 1.0]], [[0.5]], [[0, 0]], 1.0)
    args = {"taps": [1.0, -0.5], "lead": 1, "N": 10, **kwargs}
    with pytest.raises(LiftedILCError, match=words.replace("[", r"\[")):
        simulate_repetitive_time_domain(loop, args["taps"], args["lead"], args["N"], 30,
                                        exogenous=args.get("exogenous"))


def test_simulate_repetitive_time_domain_period_below_lead():
    loop = ct.ss([[0.5]], [[1.0, 1.0]], [[0.5]], [[0, 0]], 1.0)
    with pytest.raises(LiftedILCError, match="at least lead = 3"):
        simulate_repetitive_time_domain(loop, [0.1, 0.2, 0.3, 0.4], 3, 2, 30)
