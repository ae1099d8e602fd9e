"""`liftedilc certify` of a norm-optimal scenario: the certificate holds the exact map's norm.

The law's error map is a formed matrix; for scalar weights on its own plant its exact
norm is ``wdu / (we s_min(G)^2 + wdu)`` (liftedilc/laws/norm_optimal.py). Reference: the
smallest singular value of the lifted plant from python-control's impulse response and
numpy's SVD (a different construction of G than the code under test), and the verdict
and exit status the command must print.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import control as ct
import numpy as np
from scipy.linalg import toeplitz

SCENARIO = """
name = "slow first-order plant, norm-optimal"
[plant]
num = [0.02]
den = [1.0, -0.98]
dt = 0.01
[trial]
N = 120
dt = 0.01
[law]
type = "norm-optimal"
we = 1.0
wdu = {wdu}
"""


def _run(*args, cwd):
    return subprocess.run([sys.executable, "-m", "liftedilc", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_certify_records_and_verifies_the_exact_norm_enclosure(tmp_path: Path):
    wdu = 1e-3
    (tmp_path / "s.toml").write_text(SCENARIO.format(wdu=wdu))
    res = _run("certify", "s.toml", "--out", "out", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "monotonic" in res.stdout
    cert = json.loads((tmp_path / "out" / "certificate.json").read_text())
    exact = cert["norm"]["exact_map"]
    # The independent exact norm: G from python-control's impulse response (shift 1:
    # u(0..N-1) -> y(1..N); python-control's discrete impulse has area 1, height 1/dt, so
    # its response is scaled by dt back to the Markov parameters), s_min by numpy.
    sys_ = ct.tf([0.02], [1.0, -0.98], 0.01)
    h = 0.01 * ct.impulse_response(sys_, T=np.arange(121) * 0.01).outputs.ravel()[1:]
    s_min = np.linalg.svd(toeplitz(h, np.zeros(120)), compute_uv=False)[-1]
    norm = wdu / (s_min**2 + wdu)
    assert exact["lower"] <= norm * (1 + 1e-12) and norm * (1 - 1e-12) <= exact["upper"]
    assert cert["norm"]["lower"] <= exact["lower"] and exact["upper"] <= cert["norm"]["upper"]
    assert cert["norm"]["upper"] < 1
    # The report shows the exact map's enclosure next to the bracket.
    html = (tmp_path / "out" / "report.html").read_text()
    assert "exact map (norm_optimal): ||T||_2 in [" in html
    ver = _run("verify", "out/certificate.json", cwd=tmp_path)
    assert ver.returncode == 0, ver.stdout + ver.stderr


def test_a_norm_at_one_within_rounding_names_the_weights_that_decide(tmp_path: Path):
    # A relative-degree-2 plant at 1 kHz: s_min(G) ~ 5e-10, ||T_e|| = 1 - 2.5e-13, below
    # the dense SVD's rounding allowance: inconclusive, exit 1; what decides is the
    # weights' ratio (no learning gain or Q in this law).
    (tmp_path / "s.toml").write_text(
        'name = "lightly damped mass"\n[plant]\nnum = [1.0]\nden = [1.0, 0.4, 400.0]\n'
        '[trial]\nN = 400\ndt = 0.001\n[law]\ntype = "norm-optimal"\nwe = 1.0\nwdu = 1e-6\n')
    res = _run("certify", "s.toml", "--out", "out", cwd=tmp_path)
    assert res.returncode == 1 and "inconclusive" in res.stdout
    cert = json.loads((tmp_path / "out" / "certificate.json").read_text())
    assert "a larger we / wdu" in cert["notes"][-1]
    assert cert["norm"]["lower"] < 1 < cert["norm"]["upper"]
