"""A measured FRF with a lightly damped mode as a design model (``examples/frf-mode.toml``).

The design is made on the engineer's model (no mode) and the shipped FRF (with the mode
and a radius); the claims are then checked on the **exact** plant the FRF came from
(``examples/data/make_frf_mode.py``), independently of the synthesis: a dense frequency
sweep of ``|Q (1 - g L)|``, the dense SVD of the law's trial map at N, and the law run
trial by trial against a scipy time-domain simulation of that plant.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import control as ct
import numpy as np
import pytest
import scipy.signal as sig

from liftedilc.scenario.data import read_frf
from liftedilc.synthesis.robust_design import synthesize_robust_filter, window_map
from liftedilc.uncertainty import FRFData

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"


def _generator():
    spec = importlib.util.spec_from_file_location("make_frf_mode",
                                                  EXAMPLES / "data" / "make_frf_mode.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def design():
    # The one FRF design of the fast tier (about 3 s: two candidates, 1249 measured points,
    # the certificate at N = 500); every exact-plant check below reuses it.
    gen = _generator()
    om, resp, rad = read_frf(EXAMPLES / "data" / "frf_mode.csv", dt=gen.DT, unit="1")
    d = synthesize_robust_filter(gen.rigid(), dt=gen.DT, causal_taps=8, lead=1,
                                 q_cutoffs_hz=(1200.0, 2400.0), band_hz=(5.0, 200.0),
                                 uncertainty=[FRFData(om, resp, rad)], max_gain=10.0,
                                 window_N=500, auto_notch=True)
    return gen, d


def _f_exact(gen, d, f_mode, w):
    gd = ct.c2d(ct.tf(gen.exact(f_mode)), gen.DT, "zoh")
    gn, gden = (np.ravel(v) for v in ct.tfdata(gd)[:2])
    gn = np.r_[np.zeros(gden.size - gn.size), gn]          # positive powers of z, aligned
    g = sig.freqz(gn, gden, worN=w)[1] * np.exp(1j * w)                  # z G, as lifted
    num, den = (np.ravel(v) for v in ct.tfdata(d.Q_forward)[:2])
    q = np.abs(sig.freqz(num, den, worN=w)[1]) ** 2
    Lw = np.exp(-1j * np.outer(w, np.arange(d.taps.size) - d.lead)) @ d.taps
    return q * np.abs(1 - g * Lw)


def test_the_wide_candidate_gets_a_notch_at_the_mode(design):
    gen, d = design
    assert d.check.holds and d.check.frf["max"] < 1
    assert d.q_cutoff_hz == 2400.0
    assert len(d.q_notches) == 1 and abs(d.q_notches[0][0] - gen.F_MODE) < 60.0
    assert "measured FRF" in d.limiting and "Hz" in d.limiting
    # Without the notch the same cutoff is infeasible (the trade-off says so).
    plain = synthesize_robust_filter(
        gen.rigid(), dt=gen.DT, causal_taps=8, lead=1, q_cutoffs_hz=(1200.0, 2400.0),
        band_hz=(5.0, 200.0), uncertainty=[FRFData(*read_frf(
            EXAMPLES / "data" / "frf_mode.csv", dt=gen.DT, unit="1"))], max_gain=10.0)
    assert plain.q_cutoff_hz == 1200.0 and not plain.q_notches
    assert d.tradeoff[-1].converged_error < plain.tradeoff[0].converged_error


def test_robust_claim_holds_on_the_exact_plant_and_its_drifted_modes(design):
    """Dense sweep (2^17 points, finer than the 4 Hz measurement) on the exact plant, with
    the mode anywhere in the +-3 % the radius covers."""
    gen, d = design
    w = np.linspace(1e-5, np.pi, 2 ** 17)
    for drift in (-0.03, -0.015, 0.0, 0.015, 0.03):
        assert _f_exact(gen, d, gen.F_MODE * (1 + drift), w).max() < 0.99


def test_trial_map_on_the_exact_plant_dense_svd_and_time_domain(design):
    gen, d = design
    N, lead = 500, d.lead
    gd = ct.c2d(ct.ss(gen.exact()), gen.DT, "zoh")
    A, B, C, D = (np.asarray(m, float) for m in (gd.A, gd.B, gd.C, gd.D))
    markov = [(C @ np.linalg.matrix_power(A, k) @ B).item() for k in range(N + lead)]
    T = window_map(d.taps, lead, d.Q_forward, np.asarray(markov), N)
    norm = np.linalg.norm(T, 2)
    assert norm < 1
    # The law run trial by trial on a scipy simulation of the exact plant: input
    # u(-lead..N-1) from zero state, error e(1..N); the updates contract at <= ||T_u||.
    law = d.law(N)
    t = np.arange(-lead, N + 1) * gen.DT
    r = np.sin(2 * np.pi * 50.0 * t)
    u, steps = np.zeros(N + lead), []
    for _ in range(12):
        y = sig.dlsim((A, B, C, D, gen.DT), np.r_[u, 0.0])[1].ravel()
        e = (r - y)[lead + 1:lead + 1 + N]
        u_next = law.update(u, e)
        steps.append(np.linalg.norm(u_next - u))
        u = u_next
    ratios = np.array(steps[1:]) / np.array(steps[:-1])
    assert np.all(ratios <= norm + 1e-9)


@pytest.mark.slow
def test_cli_synthesize_frf_mode_writes_the_notch_and_verifies(tmp_path):
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "liftedilc", "synthesize",
                          str(EXAMPLES / "frf-mode.toml"), "--out", str(out)],
                         capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    assert "Q notches: " in run.stdout and "limited by" in run.stdout
    filt = json.loads((out / "filter.json").read_text())
    assert filt["law"]["q_notches"] and filt["Q"]["notches"] == filt["law"]["q_notches"]
    robust = json.loads((out / "robust-check.json").read_text())
    assert robust["holds"] and robust["frf"]["note"].startswith("evaluated at the measured")
    ver = subprocess.run([sys.executable, "-m", "liftedilc", "verify", str(out)],
                         capture_output=True, text=True, cwd=ROOT)
    assert ver.returncode == 0, ver.stdout + ver.stderr
    # The exported procedure (second-order sections of F, notch included) is the law.
    from liftedilc.laws.filters import q_forward_filter
    from liftedilc.laws.q_filtered import QFilteredLaw
    from liftedilc.scenario.export import apply_exported, law_sos

    law = filt["law"]
    F = q_forward_filter(law["q_order"], law["q_cutoff"],
                         [tuple(n) for n in law["q_notches"]], dt=law["dt"])
    lifted = QFilteredLaw(law["taps"], law["lead"], law["N"], Q=F, zero_phase=True)
    rng = np.random.default_rng(5)
    u, e = rng.standard_normal(law["N"] + law["lead"]), rng.standard_normal(law["N"])
    ref = lifted.update(u, e)
    got = apply_exported(law["taps"], law["lead"], law_sos(law), u, e)
    assert np.max(np.abs(got - ref)) <= 1e-9 * np.max(np.abs(ref))


@pytest.mark.slow
def test_cli_refuses_with_exit_3_naming_member_and_frequency(tmp_path):
    """An FRF whose radius is twice the response: nothing can be proven, exit 3."""
    f = np.linspace(10.0, 4990.0, 100)
    G = ct.c2d(ct.tf([2 * np.pi * 800.0], [1.0, 2 * np.pi * 800.0]), 1e-4)
    g = np.asarray(G(np.exp(2j * np.pi * f * 1e-4))).ravel()
    (tmp_path / "frf.csv").write_text("frequency [Hz], real [1], imaginary [1], radius [1]\n"
                                      + "\n".join(f"{a}, {b.real}, {b.imag}, {2 * abs(b)}"
                                                  for a, b in zip(f, g, strict=True)))
    (tmp_path / "s.toml").write_text(
        '[plant]\nnum = [5026.548245743669]\nden = [1.0, 5026.548245743669]\n'
        'frf = "frf.csv"\n[law]\ntype = "p"\nkp = 0.5\n[trial]\nN = 200\ndt = 1e-4\n'
        '[synthesis]\nq_cutoffs_hz = [500.0]\nband_hz = [5.0, 200.0]\nmax_gain = 10.0\n')
    run = subprocess.run([sys.executable, "-m", "liftedilc", "synthesize",
                          str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")],
                         capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 3, run.stderr
    assert "limited by the measured FRF near" in run.stderr and "Hz" in run.stderr
    assert not (tmp_path / "out" / "filter.json").exists()
