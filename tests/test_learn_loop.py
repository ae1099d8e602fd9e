"""The offline trial loop through CSV files: convergence, the mismatch alarm, kill -9.

The machine is simulated here with python-control (ZOH, ``forced_response``) on a plant
that is *not* the design model of the scenario; ``liftedilc learn`` only sees CSV files.
"""

from __future__ import annotations

import json
import os
import random
import signal
import time
from pathlib import Path

import control as ct
import numpy as np
import pytest

from liftedilc.cli import main
from liftedilc.scenario.trials import RunError, open_run

DT, N = 0.01, 100
SCENARIO = f"""
name = "first-order test stage"
[plant]
num = [1.0]
den = [0.1, 1.0]                  # design model: 1/(0.1 s + 1)
input_unit = "V"
output_unit = "m"
[law]
type = "p"
kp = 0.8
[reference]
type = "harmonic"
amplitude = 1.0
frequency = 1.0
[trial]
N = {N}
dt = {DT}
[learn]
tolerance = 0.05
"""


def machine(gain: float, tau: float):
    """The 'real' plant: ZOH-sampled K/(tau s + 1), run sample by sample by python-control."""
    sysd = ct.c2d(ct.tf([gain], [tau, 1.0]), DT, "zoh")

    def run(u: np.ndarray) -> np.ndarray:
        t = DT * np.arange(N + 1)
        y = ct.forced_response(sysd, T=t, U=np.r_[u, 0.0]).outputs
        return np.ravel(y)[1:N + 1]                     # the error window: samples 1..N
    return run


def _csv(path: Path, values, unit: str, t0: float = DT) -> Path:
    path.write_text("time [s], e [" + unit + "]\n" + "\n".join(
        f"{t0 + k * DT!r}, {float(v)!r}" for k, v in enumerate(values)) + "\n")
    return path


def _read_u(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", skiprows=1)[:, 1]


@pytest.fixture
def run_dir(tmp_path):
    scen = tmp_path / "stage.toml"
    scen.write_text(SCENARIO)
    run = tmp_path / "run"
    assert main(["init", str(scen), "--out", str(run), "--quiet"]) == 0
    return run


def _reference():
    return np.sin(2 * np.pi * 1.0 * DT * (1 + np.arange(N)))


def _trial(run: Path, plant, k: int, tmp: Path) -> tuple[int, Path]:
    u = _read_u(run / f"u_{k}.csv")
    e = _reference() - plant(u)
    return main(["learn", str(run), "--error", str(_csv(tmp / f"e_{k}.csv", e, "m"))]), \
        tmp / f"e_{k}.csv"


def test_thirty_trials_on_a_perturbed_plant_converge(run_dir, tmp_path, capsys):
    plant = machine(gain=1.15, tau=0.12)                 # +15 % gain, +20 % time constant
    for k in range(30):
        assert _trial(run_dir, plant, k, tmp_path)[0] == 0, capsys.readouterr()
    out = capsys.readouterr().out
    assert "certificate predicts <= ||T||_2 x previous" in out and "WARNING" not in out
    state = open_run(run_dir)
    norms = [t["e_norm"] for t in state.trials]
    assert len(norms) == 30 and not any(t["alarm"] for t in state.trials)
    # Converged: the last error is a small fraction of the first, and each trial's error is
    # at most the certified ||T||_2 times the previous one (the monotonic claim held).
    assert norms[-1] < 0.05 * norms[0]
    assert all(b <= state.run["upper"] * a * 1.05 for a, b in zip(norms, norms[1:], strict=False))
    # The recorded history is what was sent: trial k's error equals e_k.csv.
    e5 = np.loadtxt(tmp_path / "e_5.csv", delimiter=",", skiprows=1)[:, 1]
    assert np.array_equal(np.asarray(state.trials[5]["e"]), e5)


def test_grossly_wrong_plant_fires_the_alarm(run_dir, tmp_path, capsys):
    plant = machine(gain=3.0, tau=0.1)                   # kp K = 2.4 > 2: diverges at DC
    codes = []
    for k in range(4):
        code, e_file = _trial(run_dir, plant, k, tmp_path)
        codes.append(code)
        if code == 1:
            break
    captured = capsys.readouterr()
    assert codes[0] == 0 and codes[-1] == 1
    assert "WARNING: MODEL MISMATCH" in captured.err and "withheld" in captured.err
    k = len(codes) - 1
    # The next input is withheld: not written, and the next trial is refused.
    assert "next input WITHHELD" in captured.out
    assert not (run_dir / f"u_{k + 1}.csv").exists()
    other = _csv(tmp_path / "other.csv", _reference(), "m")
    assert main(["learn", str(run_dir), "--error", str(other)]) == 2
    assert "was withheld" in capsys.readouterr().err
    # The same error file again, without the release: the message names the release (there
    # is no next input to run first).
    assert main(["learn", str(run_dir), "--error", str(e_file)]) == 2
    err = capsys.readouterr().err
    assert "was withheld; release it with" in err and "--accept-mismatch" in err
    assert "run the next trial" not in err
    flagged = [t["alarm"] for t in open_run(run_dir).trials]
    assert flagged[0] is False and flagged[-1] is True
    # Released explicitly, with the same error file: the input the law computed appears.
    assert main(["learn", str(run_dir), "--error", str(e_file), "--accept-mismatch"]) == 0
    assert "released after the mismatch alarm" in capsys.readouterr().out
    u_next = _read_u(run_dir / f"u_{k + 1}.csv")
    assert np.array_equal(u_next, np.asarray(open_run(run_dir).trials[-1]["u_next"]))
    # With --accept-mismatch from the start the input is written at once (exit 1: alarm).
    code = main(["learn", str(run_dir), "--error",
                 str(_csv(tmp_path / "next.csv", _reference() - plant(u_next), "m")),
                 "--accept-mismatch"])
    assert code in (0, 1) and (run_dir / f"u_{k + 2}.csv").exists()


def test_bad_trial_files_are_refused(run_dir, tmp_path, capsys):
    e = _reference()
    assert main(["learn", str(run_dir), "--error",
                 str(_csv(tmp_path / "a.csv", e[:-1], "m"))]) == 2
    assert "99 samples, the trial has N = 100" in capsys.readouterr().err
    assert main(["learn", str(run_dir), "--error", str(_csv(tmp_path / "b.csv", e, "mm"))]) == 2
    assert "'mm', the scenario's unit is 'm'" in capsys.readouterr().err
    bad = e.copy()
    bad[3] = np.inf
    assert main(["learn", str(run_dir), "--error", str(_csv(tmp_path / "c.csv", bad, "m"))]) == 2
    assert "not finite" in capsys.readouterr().err
    assert open_run(run_dir).trials == []                # nothing was recorded
    good = _csv(tmp_path / "d.csv", e, "m")
    assert main(["learn", str(run_dir), "--error", str(good)]) == 0
    assert main(["learn", str(run_dir), "--error", str(good)]) == 2   # the same trial again
    assert "holds the same error as trial 0" in capsys.readouterr().err
    assert main(["init", str(tmp_path / "stage.toml"), "--out", str(run_dir)]) == 2
    assert "never replaced" in capsys.readouterr().err


def test_an_edited_history_is_refused(run_dir, tmp_path, capsys):
    plant = machine(1.0, 0.1)
    for k in range(2):
        assert _trial(run_dir, plant, k, tmp_path)[0] == 0
    p = run_dir / "trials" / "trial-0000.json"
    rec = json.loads(p.read_text())
    rec["body"]["e_norm"] = 0.0
    os.chmod(p, 0o644)
    p.write_text(json.dumps(rec))
    with pytest.raises(RunError, match="trial 0 .* missing or changed"):
        open_run(run_dir)
    assert _trial(run_dir, plant, 2, tmp_path)[0] == 2


def _consistent(run: Path) -> int:
    """Everything a reader can see is complete: returns the committed trial count."""
    state = open_run(run, repair=False)
    for k, t in enumerate(state.trials):
        assert t["k"] == k
        u_file = run / f"u_{k + 1}.csv"
        if u_file.exists():                              # absent only for a trial not
            assert np.array_equal(_read_u(u_file), np.asarray(t["u_next"]))  # committed
    return len(state.trials)


@pytest.mark.slow
def test_kill_9_at_any_moment_leaves_a_readable_consistent_run(run_dir, tmp_path):
    plant = machine(1.1, 0.11)
    rng = random.Random(12)
    real_fsync = os.fsync
    deadline = time.monotonic() + 12.0
    kills = 0
    outcomes = {"not recorded": 0, "recorded, not committed": 0, "committed": 0}
    k = 0
    while time.monotonic() < deadline and k < 40:
        u = _read_u(run_dir / f"u_{k}.csv") if (run_dir / f"u_{k}.csv").exists() else None
        if u is None:                    # the input file of trial k is written on recovery
            open_run(run_dir)
            continue
        e_file = _csv(tmp_path / f"e_{k}.csv", _reference() - plant(u), "m")
        pid = os.fork()
        if pid == 0:                     # the child: learn with slow writes, killed below
            def slow_fsync(fd):
                time.sleep(0.03)
                real_fsync(fd)
            os.fsync = slow_fsync
            try:
                main(["learn", str(run_dir), "--error", str(e_file)])
            finally:
                os._exit(0)
        time.sleep(rng.uniform(0.0, 0.45))
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        kills += 1
        before = _consistent(run_dir)
        journal = len(json.loads((run_dir / "journal.json").read_text())["body"]["trials"])
        outcomes["not recorded" if before == k else
                 "committed" if journal == k + 1 else "recorded, not committed"] += 1
        # The next learn resumes: it records this trial, or says it was recorded already
        # (rolled forward), or refuses it because it was committed before the kill.
        code = main(["learn", str(run_dir), "--error", str(e_file)])
        after = _consistent(run_dir)
        assert code in (0, 2)
        assert after == k + 1, (before, after, code)
        hashes = [t["error_sha256"] for t in open_run(run_dir).trials]
        assert len(set(hashes)) == len(hashes)           # no trial recorded twice
        k += 1
    assert kills >= 10
    # The kills landed before the trial file and between it and the journal (timing
    # decides how often; a kill after the commit is the easy case).
    assert outcomes["not recorded"] > 0 and outcomes["recorded, not committed"] > 0, outcomes
    assert not any(p.name.endswith(".json") and p.stat().st_size == 0
                   for p in (run_dir / "trials").iterdir())


def test_rate_limit_is_the_euclidean_projection(tmp_path, capsys):
    du_max = 0.02                                        # V per sample
    scen = tmp_path / "limited.toml"
    scen.write_text(SCENARIO + f"[limits]\ndu_max = {du_max}\n")
    run = tmp_path / "run"
    assert main(["init", str(scen), "--out", str(run), "--quiet"]) == 0
    e = _reference() - machine(1.0, 0.1)(np.zeros(N))
    assert main(["learn", str(run), "--error", str(_csv(tmp_path / "e_0.csv", e, "m"))]) == 0
    assert "projected onto [limits]" in capsys.readouterr().out
    u1 = _read_u(run / "u_1.csv")
    # Independent reference: in the steps d = [x(0) - 0, x(1) - x(0), ...] (the feedforward
    # is zero before the window) the projection min |x - kp e| is the bounded least-squares
    # problem min |C d - kp e|, |d| <= du_max, C the running sum: scipy's BVLS (exact).
    from scipy.optimize import lsq_linear

    prop = 0.8 * e
    C = np.tril(np.ones((N, N)))
    ref = lsq_linear(C, prop, bounds=(-du_max, du_max), method="bvls", tol=1e-14)
    assert ref.success
    x = C @ ref.x
    assert np.linalg.norm(x - prop) < 0.99 * np.linalg.norm(prop)   # the limit is active
    assert np.max(np.abs(np.diff(np.r_[0.0, u1]))) <= du_max * (1 + 1e-7)
    assert np.linalg.norm(u1 - x) <= 1e-6 * np.linalg.norm(prop)
    rec = open_run(run).trials[0]
    assert rec["clipped"] and rec["limits"]["status"] in ("optimal", "optimal_inaccurate")


@pytest.mark.parametrize("value, why", [(-0.1, "must be > 0"), ("fast", "must be a number")])
def test_bad_rate_limit_is_refused(tmp_path, capsys, value, why):
    scen = tmp_path / "bad.toml"
    scen.write_text(SCENARIO + f"[limits]\ndu_max = {json.dumps(value)}\n")
    assert main(["init", str(scen), "--out", str(tmp_path / "run"), "--quiet"]) == 2
    assert f"[limits] du_max = {value!r}: {why}" in capsys.readouterr().err


def test_run_files_follow_the_umask(run_dir):
    mask = os.umask(0o022)
    os.umask(mask)
    for p in [run_dir, *run_dir.rglob("*")]:
        want = (0o777 if p.is_dir() else 0o666) & ~mask
        assert p.stat().st_mode & 0o777 == want, p


def test_status_table_and_page(run_dir, tmp_path, capsys):
    plant = machine(gain=1.15, tau=0.12)
    for k in range(4):
        _trial(run_dir, plant, k, tmp_path)
    capsys.readouterr()
    before = sorted(p.name for p in run_dir.rglob("*") if p.is_file())
    assert main(["status", str(run_dir)]) == 0
    out = capsys.readouterr().out
    state = open_run(run_dir)
    lines = [ln for ln in out.splitlines() if ln.strip().split(" ")[0].isdigit()]
    assert len(lines) == 4
    # The printed norms are the recorded ones (4 significant digits).
    for ln, t in zip(lines, state.trials, strict=True):
        assert float(ln.split()[1]) == pytest.approx(t["e_norm"], rel=1e-3)
    page = (run_dir / "status.html").read_text()
    assert "<img" in page and "certified" in page
    after = sorted(p.name for p in run_dir.rglob("*") if p.is_file())
    assert set(after) - set(before) == {"status.html"}     # the history is not touched


def test_verify_run_recomputes_the_history(run_dir, tmp_path, capsys):
    """verify RUN: the certificate, the consistency check and every u_k+1 recomputed; a
    trial whose recorded input was forged (trial file re-sealed, journal re-hashed) is named."""
    import json as _json
    import shutil

    from liftedilc.scenario.trials import _sealed, _sha

    plant = machine(gain=1.15, tau=0.12)
    for k in range(3):
        _trial(run_dir, plant, k, tmp_path)
    capsys.readouterr()
    assert main(["verify", str(run_dir)]) == 0
    assert "the history (3 trial(s))" in capsys.readouterr().out
    forged = tmp_path / "forged"
    shutil.copytree(run_dir, forged)
    tfile = forged / "trials" / "trial-0001.json"
    body = _json.loads(tfile.read_text())["body"]
    body["u_next"] = [2.0 * v for v in body["u_next"]]
    tfile.unlink()
    tfile.write_bytes(_sealed(body))
    journal = _json.loads((forged / "journal.json").read_text())["body"]
    journal["trials"][1]["sha256"] = _sha(tfile.read_bytes())
    (forged / "journal.json").unlink()
    (forged / "journal.json").write_bytes(_sealed(journal))
    assert main(["verify", str(forged)]) == 1
    out = capsys.readouterr().out
    assert "trial-0001.json: u_next" in out


def test_start_from_the_reference(tmp_path, capsys):
    """--start reference: u_0 is the step reference on the input window (the loop tracks r
    in trial 0); the plant-input scenario without [loop] refuses it."""
    stage = Path(__file__).resolve().parent.parent / "examples" / "two_mass_stage.toml"
    run = tmp_path / "r"
    assert main(["init", str(stage), "--out", str(run), "--start", "reference",
                 "--quiet"]) == 0
    rows = np.loadtxt(run / "u_0.csv", delimiter=",", skiprows=1)
    dt, lead = 1e-3, 2
    t = dt * (np.arange(rows.shape[0]) - lead)
    np.testing.assert_allclose(rows[:, 0], t, rtol=0, atol=1e-12)
    assert np.array_equal(rows[:, 1], 1e-3 * (t >= 0.05))         # the step, by hand
    assert open_run(run).planned_input().tolist() == rows[:, 1].tolist()
    scen = tmp_path / "stage.toml"
    scen.write_text(SCENARIO)
    assert main(["init", str(scen), "--out", str(tmp_path / "x"), "--start", "reference",
                 "--quiet"]) == 2
    assert "needs a [loop]" in capsys.readouterr().err and not (tmp_path / "x").exists()
