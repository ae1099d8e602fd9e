"""The bearing's synthesized compensation gain, as ``liftedilc synthesize`` writes it.

References: the DC gain by a plain sum of the taps re-read from ``compensation.json``
against ``-R/k_i`` from the bearing's equations (``docs/amb-model.md``); the gain on a
2**16-point ``scipy.signal.freqz`` grid; the noise rms by a Monte-Carlo run of white sensor
noise through the loop and the ESO interconnected here with python-control, then the taps
(``scipy.signal.lfilter``).
"""

from __future__ import annotations

import json
import math

import control as ct
import numpy as np
import pytest
from scipy import signal

from liftedilc.apps.amb import AMB_DEFAULT, amb_feedback, amb_linear_model, load_preset
from liftedilc.apps.amb.scenariofile import SynthesisOptions, parse_scenario
from liftedilc.cli import main
from liftedilc.errors import ScenarioError

# A reduced bearing synthesis (as tests/test_cli.py's): N = 200, one Q cutoff, mass x0.9..1.1.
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
compensation_noise_limit = 0.8
compensation_gain_bound = 10.0
"""


@pytest.fixture(scope="module")
def synthesized(tmp_path_factory):
    import contextlib
    import io

    tmp = tmp_path_factory.mktemp("comp")
    (tmp / "s.toml").write_text(SYNTH)
    with contextlib.redirect_stdout(io.StringIO()):
        code = main(["synthesize", str(tmp / "s.toml"), "--out", str(tmp / "out"), "--quiet"])
    return code, tmp / "out"


def _exact_dc(p) -> float:
    """``-R/k_i`` with ``k_i = K i0 / x0^2``, ``K = mu0 N^2 A cos(theta)`` (the model's force)."""
    K = 4e-7 * math.pi * p.turns**2 * p.area * math.cos(math.radians(p.pole_angle_deg))
    return -p.resistance / (K * p.i0 / p.x0**2)


def _noise_path(dt: float):
    """Sensor noise n to d_hat, interconnected here: the controller sees y + n, so
    v = -K S n and y + n = S n with S = 1 / (1 + P K); the ESO is fed (v, y + n)."""
    P = ct.c2d(amb_linear_model(AMB_DEFAULT)[0, 0], dt, "zoh")
    K = amb_feedback(AMB_DEFAULT, dt=dt).discrete
    S = ct.feedback(ct.ss([], [], [], 1.0, dt), P * K)
    eso = load_preset("tang2019-physical").observer.system()
    return ct.series(ct.append(-K * S, S) * ct.ss([], [], [], [[1.0], [1.0]], dt), eso)


@pytest.mark.slow
def test_written_gain_is_dc_exact_bounded_and_quiet(synthesized):
    code, out = synthesized
    assert code == 0
    comp = json.loads((out / "compensation.json").read_text())
    taps = np.asarray(comp["taps"], dtype=float)
    assert taps.size == 4 and comp["lead"] == 0
    exact = _exact_dc(AMB_DEFAULT)
    assert exact == pytest.approx(-0.016707, abs=1e-6)  # the issue's -R/ki
    assert abs(math.fsum(taps) - exact) <= 1e-12 * abs(exact)
    assert comp["dc_exact"] == pytest.approx(exact, rel=1e-12)
    assert comp["dc_relative_error"] <= 1e-12
    # Gain: dense freqz, under the reported rigorous bound, under the scenario's bound.
    _, h = signal.freqz(taps, [1.0], worN=2**16, whole=True)
    assert float(np.max(np.abs(h))) <= comp["gain_sup_bound"] <= comp["gain_bound"] == 10.0
    # Noise: Monte Carlo through the loop and the ESO built here, then the taps.
    # 10 independent copies side by side; the slowest pole 0.99893 decays to 1e-8 in 17200.
    chains = ct.append(*[_noise_path(1e-5)] * 10)
    n = np.random.default_rng(11).normal(0.0, 1e-7, (10, 26_000))
    dh = np.asarray(ct.forced_response(chains, U=n).outputs)
    y = signal.lfilter(taps, [1.0], dh, axis=1)[:, 18_000:]
    assert np.sqrt(np.mean(y**2)) == pytest.approx(comp["noise_rms"], rel=0.03)
    assert comp["noise_rms"] <= 0.8 * (1 + 1e-6) and comp["noise_limit"] == 0.8
    mc = comp["noise_monte_carlo"]
    assert abs(mc["rms"] - comp["noise_rms"]) <= 5 * mc["std_error"] * mc["rms"]


def test_comparison_shows_why_the_v01_gain_is_not_deployed(synthesized):
    _, out = synthesized
    comp = json.loads((out / "compensation.json").read_text())
    rows = comp["comparison"]
    new = next(v for k, v in rows.items() if k.startswith("synthesized"))
    old = next(v for k, v in rows.items() if k.startswith("v0.1"))
    analytic = rows["filtered T_f (analytic)"]
    v01 = np.asarray(comp["v01_design"]["taps"])
    assert abs(v01.sum() - comp["dc_exact"]) > 0.1 * abs(comp["dc_exact"])  # DC missed
    assert old["dc_residual"] > 1e3 * new["dc_residual"]
    assert old["noise_rms"] > 1e3 * new["noise_rms"]
    assert new["noise_rms"] == pytest.approx(comp["noise_rms"], rel=1e-6)
    assert analytic["dc"] == pytest.approx(comp["dc_exact"], rel=1e-9)
    page = (out / "report.html").read_text()
    for text in ("-R/k_i", "Monte Carlo", "v0.1-style minimax FIR", "(rigorous)"):
        assert text in page, text


def test_compensation_keys_are_validated():
    base = {"preset": "tang2019-physical", "trial": {"N": 100}}
    assert parse_scenario(base).synthesis.compensation_noise_limit == 1.0
    assert SynthesisOptions().compensation_gain_bound == 10.0
    sf = parse_scenario({**base, "synthesis": {"compensation_noise_limit": 2}})
    assert sf.synthesis.compensation_noise_limit == 2.0
    for key, bad in (("compensation_noise_limit", 0), ("compensation_noise_limit", "1 V"),
                     ("compensation_gain_bound", -1.0)):
        with pytest.raises(ScenarioError, match=f"{key} must be"):
            parse_scenario({**base, "synthesis": {key: bad}})
    with pytest.raises(ScenarioError, match="unknown key 'compensation_noise'"):
        parse_scenario({**base, "synthesis": {"compensation_noise": 1.0}})
