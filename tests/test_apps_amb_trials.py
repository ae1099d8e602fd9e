"""``liftedilc init`` / ``learn`` on the bearing's preset file ``examples/scenario.toml``.

The machine is the bearing's linear model (:func:`~liftedilc.apps.amb.amb_linear_model`,
ZOH) in the inner loop of the physical design, closed and simulated sample by sample with
python-control (``feedback``, ``forced_response``): the ILC input is added to the setpoint,
the error is ``r(1..N) - y(1..N)`` in metres. Nothing of the run folder is used to make the
errors; ``learn`` only sees CSV files.
"""

from __future__ import annotations

import base64
import dataclasses
import json
import shutil
from pathlib import Path

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla

from liftedilc.apps.amb.design import amb_feedback
from liftedilc.apps.amb.model import AMB_DEFAULT, amb_linear_model
from liftedilc.cli import main
from liftedilc.scenario.trials import open_run

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "scenario.toml"
# The file's trial and design (examples/scenario.toml: dt, N, wc, beta; default bearing).
DT, N, WC, BETA = 1e-5, 1000, 2000.0, 1e-4


def closed_loop(mass: float = 1.0) -> ct.StateSpace:
    """Setpoint -> displacement of a bearing whose rotor mass is ``mass`` x the model's."""
    params = dataclasses.replace(AMB_DEFAULT, mass=AMB_DEFAULT.mass * mass)
    plant = ct.c2d(ct.ss(amb_linear_model(params))[0, 0], DT, "zoh")   # voltage -> x
    controller = amb_feedback(AMB_DEFAULT, dt=DT, wc=WC).discrete          # designed nominally
    return ct.feedback(plant * controller, 1)


def machine(mass: float = 1.0):
    cl = closed_loop(mass)
    t = DT * np.arange(N + 1)

    def run(r: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``e = r(1..N) - y(1..N)`` for the setpoint ``r(0..N-1) + u``."""
        y = np.ravel(ct.forced_response(cl, T=t, U=np.r_[r[:N] + u, 0.0]).outputs)
        return r[1:] - y[1:]
    return run


REF = 2e-5 * np.sin(2 * np.pi * 300.0 * DT * np.arange(N + 1))        # 20 um at 300 Hz


def _csv(path: Path, e: np.ndarray, unit: str = "m") -> Path:
    path.write_text(f"time [s], e [{unit}]\n" + "\n".join(
        f"{(k + 1) * DT!r}, {float(v)!r}" for k, v in enumerate(e)) + "\n")
    return path


def _read_u(path: Path) -> tuple[np.ndarray, str]:
    return np.loadtxt(path, delimiter=",", skiprows=1)[:, 1], path.read_text().split("\n")[0]


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    """A run folder made by ``liftedilc init`` (copied, never used itself: init takes s)."""
    run = tmp_path_factory.mktemp("amb") / "run"
    assert main(["init", str(EXAMPLE), "--out", str(run), "--quiet"]) == 0
    return run


@pytest.fixture(scope="module")
def bearing_run(pristine, tmp_path_factory):
    run = tmp_path_factory.mktemp("amb") / "run"
    shutil.copytree(pristine, run)
    return run


def test_init_writes_the_certified_setpoint_channel(bearing_run, capsys):
    cert = json.loads((bearing_run / "certificate.json").read_text())
    run = open_run(bearing_run).run
    assert run["verdict"] == cert["verdict"] and run["upper"] == cert["norm"]["upper"]
    assert (run["input_unit"], run["output_unit"], run["space"]) == ("m", "m", "error")
    assert run["origin"]["preset"] == "tang2019-physical"
    # The certified map is T = beta (Gc Gc^T + beta I)^-1 of the independent closed loop
    # (the certificate stores it dense, base64 little-endian float64): the same matrix to
    # rounding (a 10 % different beta is 2e-2 away), its norm (dense SVD) within the bounds.
    h = np.ravel(ct.forced_response(closed_loop(), T=DT * np.arange(N + 1),
                                    U=np.r_[1.0, np.zeros(N)]).outputs)[1:]
    Gc = sla.toeplitz(h, np.zeros(N))
    T = BETA * np.linalg.inv(Gc @ Gc.T + BETA * np.eye(N))
    m = cert["operator"]["data"]["matrix"]
    stored = np.frombuffer(base64.b64decode(m["data"]), dtype=m["dtype"]).reshape(m["shape"])
    assert np.linalg.norm(stored - T, 2) <= 1e-8
    assert cert["norm"]["lower"] - 1e-9 <= np.linalg.norm(T, 2) <= cert["norm"]["upper"] + 1e-9
    u0, header = _read_u(bearing_run / "u_0.csv")
    assert u0.shape == (N,) and not u0.any() and header == "time [s], u [m]"


def test_five_trials_follow_the_certified_map(bearing_run, tmp_path, capsys):
    plant = machine()
    h = np.ravel(ct.forced_response(closed_loop(), T=DT * np.arange(N + 1),
                                    U=np.r_[1.0, np.zeros(N)]).outputs)[1:]
    Gc = sla.toeplitz(h, np.zeros(N))
    T = BETA * np.linalg.inv(Gc @ Gc.T + BETA * np.eye(N))     # I - Gc Q_L, Q_L of the file
    errors = []
    for k in range(5):
        u, _ = _read_u(bearing_run / f"u_{k}.csv")
        errors.append(plant(REF, u))
        assert main(["learn", str(bearing_run), "--error",
                     str(_csv(tmp_path / f"e_{k}.csv", errors[-1]))]) == 0
    out = capsys.readouterr().out
    assert "certificate predicts <= ||T||_2 x previous" in out and "WARNING" not in out
    state = open_run(bearing_run)
    U = state.run["upper"]
    for a, b in zip(errors, errors[1:], strict=False):
        # The law is the file's: e_k+1 = T e_k on the true plant (simulation vs lifted).
        assert np.linalg.norm(b - T @ a) <= 1e-6 * np.linalg.norm(a)
        assert np.linalg.norm(b) <= U * np.linalg.norm(a)           # the predicted bound
    assert not any(t["alarm"] for t in state.trials)
    assert np.linalg.norm(errors[-1]) < 0.9 * np.linalg.norm(errors[0])


def test_wrong_units_are_refused(bearing_run, tmp_path, capsys):
    e = machine()(REF, np.zeros(N))
    assert main(["learn", str(bearing_run), "--error",
                 str(_csv(tmp_path / "e_V.csv", e, unit="V"))]) == 2
    assert "in 'V', the scenario's unit is 'm'" in capsys.readouterr().err


def test_a_grossly_wrong_bearing_fires_the_alarm(pristine, tmp_path, capsys):
    run = tmp_path / "wrong"
    shutil.copytree(pristine, run)
    plant = machine(mass=0.3)                 # the rotor weighs 30 % of the model's
    codes = []
    for k in range(2):
        u, _ = _read_u(run / f"u_{k}.csv")
        codes.append(main(["learn", str(run), "--error",
                           str(_csv(tmp_path / f"e_{k}.csv", plant(REF, u)))]))
    assert codes == [0, 1]
    assert "WARNING: MODEL MISMATCH at trial 1" in capsys.readouterr().err
    assert [t["alarm"] for t in open_run(run).trials] == [False, True]


def test_published_preset_is_refused_before_writing(tmp_path, capsys):
    scen = tmp_path / "published.toml"
    scen.write_text('preset = "tang2019-published"\n[trial]\nN = 200\n')
    assert main(["init", str(scen), "--out", str(tmp_path / "run"), "--quiet"]) == 2
    assert "real-time loop is unstable" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_noise_allowance_only_from_what_the_file_sets():
    from types import SimpleNamespace

    from liftedilc.apps.amb.trials import _sigma

    assert _sigma(SimpleNamespace(raw={"noise": {"sigma": 2e-7}})) == 2e-7
    assert _sigma(SimpleNamespace(raw={"preset": "tang2019-physical"})) == 0.0
