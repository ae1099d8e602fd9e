"""``liftedilc synthesize`` on a generic scenario (``examples/two_mass_stage.toml``).

* the exit status matches the verdicts in the written JSON files;
* ``filter.json`` reloads and its robust condition is re-evaluated independently: the
  closed loop is rebuilt with python-control (ZOH plant, Tustin PD, unity feedback), the
  zero-phase Q = |F|^2 from the stored num/den with scipy, L from the stored taps, on 2e5
  frequencies for both delay members (0 and 1 extra sample, lifted shift z^1): the dense
  maximum must lie below 1 and below the stored rigorous bound; ``robust_condition`` is
  also re-run from the stored taps and Q;
* the stored certificate's matrix has a numpy spectral norm below its certified bound;
* the whole run takes under 60 s.
"""

import json
import time
from pathlib import Path

import control as ct
import numpy as np
import pytest
import scipy.signal as sig

from liftedilc.certification import Certificate
from liftedilc.certification.certificate import operator_from_record
from liftedilc.cli import main
from liftedilc.errors import ScenarioError
from liftedilc.robust import robust_condition
from liftedilc.scenario.schema import parse_generic
from liftedilc.uncertainty import InputDelay

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "two_mass_stage.toml"
DT = 1e-3


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth")
    t0 = time.perf_counter()
    code = main(["synthesize", str(EXAMPLE), "--out", str(out), "--quiet"])
    return code, out, time.perf_counter() - t0


def _closed_loop():
    plant = ct.c2d(ct.tf([0.5, 8.4, 21055.0], [0.5, 12.6, 31582.5, 0.0, 0.0]), DT, "zoh")
    pd = ct.c2d(ct.tf([67.4539, 1480.44], [1e-3, 1.0]), DT, "tustin")
    return ct.feedback(plant * pd, 1)


def test_exit_status_matches_the_written_verdicts_and_the_run_is_fast(run):
    code, out, seconds = run
    cert = Certificate.load(out / "certificate.json")
    check = json.loads((out / "robust-check.json").read_text())
    assert code == (0 if cert.monotonic and check["holds"] else 1)
    assert (out / "report.html").exists() and (out / "tradeoff.png").exists()
    assert seconds < 60


def test_stored_filter_passes_an_independent_dense_robust_check(run):
    _, out, _ = run
    rec = json.loads((out / "filter.json").read_text())
    taps, lead = np.asarray(rec["taps"]), rec["lead"]
    num, den = rec["Q"]["num"], rec["Q"]["den"]
    assert rec["Q"]["zero_phase"] and rec["dt"] == DT
    w = np.linspace(0.0, np.pi, 200001)
    z = np.exp(1j * w)
    q = np.abs(sig.freqz(num, den, worN=w)[1]) ** 2
    Lz = sum(t * z ** (-(j - lead)) for j, t in enumerate(taps))
    g = z * _closed_loop()(z)                              # lifted: shift of one sample
    worst = max(float(np.max(q * np.abs(1 - z ** (-d) * g * Lz))) for d in (0, 1))
    stored = json.loads((out / "robust-check.json").read_text())
    assert worst < 1.0
    assert worst <= stored["upper"] + 1e-9, (worst, stored["upper"])
    F = ct.tf(num, den, DT)                                # |F * F| = |F|^2 on |z| = 1
    again = robust_condition(_closed_loop(), F * F, (list(taps), lead), [InputDelay(1)],
                             dt=DT, margins=False)
    assert again.holds and again.upper < 1.0
    assert worst <= again.upper + 1e-9                     # a bound is above the samples


def test_certificate_matrix_norm_below_its_bound(run):
    _, out, _ = run
    cert = Certificate.load(out / "certificate.json")
    op = operator_from_record(cert.operator)               # the structured Q-filtered map
    assert op.kind == "q_filtered_map"
    T = op.to_dense()
    assert T.shape == (500 + 2, 500 + 2)                   # N + lead input samples
    assert np.linalg.norm(T, 2) <= cert.upper * (1 + 1e-12)


def test_bad_synthesis_values_are_refused():
    base = {"plant": {"num": [1.0], "den": [1.0, 1.0]}, "law": {"type": "p", "kp": 0.5},
            "trial": {"N": 100, "dt": 0.01}}
    for table in ({"band_hz": [5.0, 1.0]}, {"q_cutoffs_hz": [60.0]}, {"causal_taps": 0},
                  {"max_gain": -1.0}, {"bogus": 1}):
        with pytest.raises(ScenarioError):
            parse_generic({**base, "synthesis": table})


def test_unstable_map_is_bad_input(tmp_path, capsys):
    scen = tmp_path / "u.toml"
    scen.write_text('[plant]\nnum = [1.0]\nden = [1.0, -1.0]\n[law]\ntype = "p"\nkp = 0.5\n'
                    '[trial]\nN = 60\ndt = 0.05\n')
    assert main(["synthesize", str(scen), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert "needs a stable map" in capsys.readouterr().err
    assert not (tmp_path / "o" / "certificate.json").exists()
