"""Markov parameters of ill-conditioned realizations (operators/statespace.py).

``block_markov_parameters`` advanced 256 samples per matrix power. For a non-normal ``A``
(a companion form whose poles crowd near ``z = 1``: a 4th-order Butterworth at 100 kHz)
the power's rounding is amplified: the taps were 5.4e-7 off in l1 while every allowance
claimed ~1e-11. Such models now take single steps; the allowance of a robust factor is
checked in long double on that route.

Reference: the impulse response of the same realization by its recursion in 60-digit
decimal arithmetic (Python's ``decimal``, exact to ~1e-50 for these lengths), i.e. the
exact response of the stored floating-point matrices.
"""

from __future__ import annotations

from decimal import Decimal, getcontext
from fractions import Fraction

import control as ct
import numpy as np
import pytest
import scipy.signal as sig
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from liftedilc.errors import ParameterError
from liftedilc.operators.statespace import (
    MARKOV_POLICIES,
    block_markov_parameters,
    markov_policy,
    markov_route,
    realization,
)
from liftedilc.robust_factors import EPS, ROBUST_MARKOV_ROUNDING_FACTOR, factor


def _decimal_markov(A, B, C, D, n: int, digits: int = 60) -> np.ndarray:
    """``[D, CB, CAB, ...]`` of the float matrices, in ``digits``-digit decimals."""
    getcontext().prec = digits
    A = [[Decimal(float(a)) for a in row] for row in np.atleast_2d(A)]
    x = [Decimal(float(b)) for b in np.ravel(B)]
    c = [Decimal(float(v)) for v in np.ravel(C)]
    out = [float(np.ravel(D)[0])]
    k = len(x)
    for _ in range(n - 1):
        out.append(float(sum(ci * xi for ci, xi in zip(c, x, strict=True))))
        x = [sum(A[i][j] * x[j] for j in range(k)) for i in range(k)]
    return np.array(out)


def _companion(num, den):
    A, B, C, D = sig.tf2ss(num, den)
    return A, B, C, D


def _resonance(zeta: float, hz: float = 1e3, dt: float = 1e-5) -> np.ndarray:
    s = 2 * np.pi * hz * (-zeta + 1j * np.sqrt(1 - zeta**2))
    return np.real(np.poly(np.exp(np.array([s, np.conj(s)]) * dt)))


# (system, expected route): companion forms of filters and plants at 100 kHz and 10 kHz.
# The lightly damped resonance (zeta = 0.001) and the triple pole are the "numerics"
# cases; an open-loop unstable plant appears through its stabilized loop below.
CASES = {
    "butterworth 4, 1 kHz at 100 kHz": (sig.butter(4, 1000.0, fs=1e5), "single steps"),
    "butterworth 4, 700 Hz at 100 kHz": (sig.butter(4, 700.0, fs=1e5), "single steps"),
    "butterworth 4, 1 kHz at 10 kHz": (sig.butter(4, 1000.0, fs=1e4), "blocks"),
    "butterworth 2, 1 kHz at 100 kHz": (sig.butter(2, 1000.0, fs=1e5), "blocks"),
    "triple pole at 0.995": (([0.0, 0.0, 0.0, 1.25e-7], np.poly([0.995] * 3)), None),
    "resonance zeta 0.001 at 1 kHz, 100 kHz": (([0.0, 1e-3, 0.0], _resonance(0.001)), None),
}


def _factor_error(A, B, C, D, max_taps: int, digits: int = 60) -> tuple[float, float]:
    """The robust factor's l1 error against the exact response, and its claimed tail."""
    f = factor(realization(A, B, C, float(np.ravel(D)[0])), max_taps=max_taps)
    ref = _decimal_markov(A, B, C, D, f.c.size, digits)
    return float(np.sum(np.abs(f.c - ref))), float(f.tail)


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_factor_s_tail_covers_its_taps_error_against_the_exact_response(name):
    """``Factor.tail`` bounds everything not kept exactly: the truncation and the rounding
    of the kept taps. Checked against the exact response of the same matrices."""
    (num, den), route = CASES[name]
    A, B, C, D = _companion(num, den)
    if route is not None:
        assert markov_route(A, B) == route
    err, tail = _factor_error(A, B, C, D, max_taps=2048)
    assert err <= tail, (name, err, tail)


def test_the_block_recursion_alone_was_far_outside_its_allowance():
    # What every result before the route's test was computed by: markov_policy("blocks")
    # reproduces it (verify of older folders), and it is the defect this file pins.
    A, B, C, D = _companion(*sig.butter(4, 1000.0, fs=1e5))
    n = 2048
    ref = _decimal_markov(A, B, C, D, n)
    with markov_policy("blocks"):
        old = block_markov_parameters(A, B, C, D, n)[:, 0, 0]
        assert markov_route(A, B) == "blocks"
    new = block_markov_parameters(A, B, C, D, n)[:, 0, 0]
    allow = ROBUST_MARKOV_ROUNDING_FACTOR * n * 4 * EPS * float(np.sum(np.abs(ref)))
    assert np.sum(np.abs(old - ref)) > 1e3 * allow      # 5.4e-7 against 1.9e-11
    assert np.sum(np.abs(new - ref)) < allow            # 2.8e-12
    # DC of the taps against the exact DC of the polynomials (1 - 4.2e-11): the known gap
    # of docs/tolerances.md (7e-7 at DC) is closed.
    num, den = sig.butter(4, 1000.0, fs=1e5)
    dc = float(sum(map(Fraction, num.tolist())) / sum(map(Fraction, den.tolist())))
    f = factor(realization(A, B, C, float(np.ravel(D)[0])))
    assert abs(float(np.sum(f.c)) - dc) <= f.tail < 1e-9


def test_a_stabilized_open_loop_unstable_plant_s_factor_covers_its_error():
    # An unstable pole at 1.002 (an AMB-like negative stiffness at 100 kHz) closed by a
    # PD-like controller: a general (not companion) realization from python-control. Its
    # taps by blocks are 4.3e-11 off, the n order eps formula allows 1.4e-12: the
    # long-double check covers it.
    G = ct.tf([0.0, 1e-6, 1e-6], np.poly([1.002, 0.998]), 1e-5)
    K = ct.tf([2000.0, -1990.0], [1.0, 0.0], 1e-5)
    loop = ct.ss(ct.feedback(G, K))
    assert np.max(np.abs(np.linalg.eigvals(loop.A))) < 1
    err, tail = _factor_error(loop.A, loop.B, loop.C, loop.D, max_taps=2048)
    assert err <= tail


@settings(max_examples=25, deadline=None)
@given(order=st.integers(2, 5), radius=st.floats(0.95, 0.995), spread=st.floats(0.0, 0.02),
       seed=st.integers(0, 2**16))
def test_clustered_poles_a_factor_s_tail_covers_its_error(order, radius, spread, seed):
    """Random real poles crowded at ``radius`` (companion form), whichever route is taken."""
    rng = np.random.default_rng(seed)
    poles = radius - spread * rng.random(order)
    assume(np.all(np.abs(poles) < 1))
    den = np.poly(poles)
    num = np.r_[0.0, rng.standard_normal(order)] * np.prod(1 - poles)
    A, B, C, D = _companion(num, den)
    err, tail = _factor_error(A, B, C, D, max_taps=1024, digits=50)
    assert err <= tail


def test_a_mimo_model_takes_the_same_route_as_its_columns():
    # Two inputs: the 100 kHz Butterworth's companion A with B = [b, 2 b]. The route is a
    # property of (A, B); each column meets the exact response to 1e-10 in l1 (by blocks:
    # 5.4e-7).
    A, B, C, D = _companion(*sig.butter(4, 1000.0, fs=1e5))
    B2 = np.hstack([B, 2 * B])
    H = block_markov_parameters(A, B2, C, np.zeros((1, 2)), 700)
    assert markov_route(A, B2) == "single steps"
    ref = _decimal_markov(A, B, C, np.zeros(1), 700)
    assert np.sum(np.abs(H[:, 0, 0] - ref)) < 1e-10
    assert np.sum(np.abs(H[:, 0, 1] - 2 * ref)) < 2e-10


def test_an_unknown_policy_is_one_clear_error():
    with pytest.raises(ParameterError, match="markov policy must be one of"):
        with markov_policy("fast"):
            pass
    assert MARKOV_POLICIES == ("checked", "blocks")


def _q_filtered_certificate():
    # The bearing's Q (4th-order 1 kHz Butterworth at 100 kHz, its F by single steps) on
    # a lightly damped plant: a Q-filtered map whose certificate stores its inputs.
    from liftedilc import certify, q_filter
    from liftedilc.operators import CausalToeplitz

    N = 300
    F = q_filter((4, 1000.0), N, dt=1e-5)
    G = CausalToeplitz(block_markov_parameters(*_companion([0.0, 1e-3, 0.0],
                                                            _resonance(0.001)), N)[:, 0, 0])
    T = F.to_dense() @ (np.eye(N) - 0.5 * G.to_dense())
    return certify(T, store_inputs=True)


def test_a_new_certificate_records_its_markov_policy_and_verify_checks_it():
    from liftedilc.certification.certificate import content_hash
    from liftedilc.certification.verify import verify_certificate
    from liftedilc.errors import CertificateError

    cert = _q_filtered_certificate()
    enc = cert.to_dict()
    assert enc["tolerances"]["markov_policy"] == "checked"
    assert verify_certificate(enc).ok
    for forged in ("fast", "blocks"):      # "blocks" is the field's absence, never written
        enc["tolerances"]["markov_policy"] = forged
        enc["certificate_sha256"] = content_hash(enc)       # a consistent forgery
        with pytest.raises(CertificateError, match=f"markov_policy = '{forged}'"):
            verify_certificate(enc)
    with markov_policy("blocks"):                        # as written before the field
        assert "markov_policy" not in _q_filtered_certificate().to_dict()["tolerances"]


def test_the_exported_sections_run_like_the_lifted_law_at_100_khz():
    # `liftedilc export` writes F as second-order sections (scipy's tf2sos) for a
    # controller; its procedure must be the certified lifted law. At the bearing's
    # 100 kHz with its Q (order 4, 1 kHz) they differed by 7.1e-7 (relative) while the
    # lifted F was expanded by matrix powers; now by 2e-10 (the sections' own rounding).
    import control as ct

    from liftedilc.laws.q_filtered import QFilteredLaw
    from liftedilc.scenario.export import apply_exported, law_sos

    b, a = sig.butter(4, 1000.0, fs=1e5)
    rng = np.random.default_rng(5)
    N, lead = 1000, 5
    taps = rng.standard_normal(45)
    u, e = rng.standard_normal(N + lead), rng.standard_normal(N)
    lifted = QFilteredLaw(taps, lead, N, Q=ct.tf(b, a, 1e-5), zero_phase=True)
    ref = np.asarray(lifted.update(u, e))
    got = apply_exported(taps, lead, law_sos({"q_num": list(b), "q_den": list(a)}), u, e)
    assert np.max(np.abs(got - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_a_long_expansion_by_blocks_is_covered_by_its_factor_s_tail():
    """A 2nd-order 15 Hz Butterworth at 100 kHz passes the block test (one block is good
    to 1e-11) but its 65536 taps by blocks are 3.0e-9 off in l1: the error grows along
    the blocks. A check of the first 1024 samples scaled to the rest claimed 1.8e-9
    (review H66); the check over every sample covers it."""
    A, B, C, D = _companion(*sig.butter(2, 15.0, fs=1e5))
    assert markov_route(A, B) == "blocks"
    err, tail = _factor_error(A, B, C, D, max_taps=2**20, digits=40)
    assert 1e-9 < err <= tail


def test_one_large_input_does_not_hide_an_ill_conditioned_one():
    # The 100 kHz Butterworth's companion form plus a second input driving a 0.999 state
    # at 1e7 times the scale (review H66): the block test was made on the largest entry
    # of all columns and took blocks, 5.4e-7 off on channel (1, 1).
    import scipy.linalg as sla

    Ac, Bc, Cc, _ = _companion(*sig.butter(4, 1000.0, fs=1e5))
    A = sla.block_diag(Ac, [[0.999]])
    B = np.zeros((5, 2))
    B[:4, 0], B[4, 1] = Bc[:, 0], 1e7
    C = np.zeros((2, 5))
    C[0, :4], C[1, 4] = Cc[0], 1e-3
    H = block_markov_parameters(A, B, C, np.zeros((2, 2)), 1024)
    ref = _decimal_markov(Ac, Bc, Cc, np.zeros(1), 1024)
    assert markov_route(A, B) == "single steps"
    assert np.sum(np.abs(H[:, 0, 0] - ref)) < 1e-10


# -- folders written before the policy field (review H66) ----------------------------------
def _bw_scenario(tmp_path, *, reset: bool = True) -> object:
    b, a = sig.butter(4, 1000.0, fs=1e5)     # its companion form takes single steps
    path = tmp_path / "bw.toml"
    path.write_text(f"""
[plant]
num = {b.tolist()}
den = {a.tolist()}
dt = 1e-5
[law]
type = "p"
kp = 0.5
[trial]
N = 600
dt = 1e-5
{"" if reset else "reset = false"}
""")
    return path


def test_a_run_made_before_the_field_is_verified_and_continued_by_its_policy(tmp_path):
    from liftedilc.scenario.data import write_signal
    from liftedilc.scenario.runcheck import verify_run
    from liftedilc.scenario.trials import init_run, learn, open_run, run_markov_policy

    path = _bw_scenario(tmp_path)
    e = np.sin(np.arange(600) * 0.01)
    (tmp_path / "e_0.csv").write_text(write_signal(1e-5, dt=1e-5, values=e.tolist(),
                                                   name="e", unit="1"))
    (tmp_path / "e_1.csv").write_text(write_signal(1e-5, dt=1e-5, values=(0.5 * e).tolist(),
                                                   name="e", unit="1"))
    with markov_policy("blocks"):             # how init wrote it before the field
        init_run(path, tmp_path / "old")
        learn(tmp_path / "old", tmp_path / "e_0.csv")
    assert run_markov_policy(tmp_path / "old") == "blocks"
    open_run(tmp_path / "old", repair=False)   # the public API too (review H68)
    # The regenerated law differs between the policies (the fingerprint check of open_run
    # failed on this folder before); under the folder's own policy it verifies and goes on.
    assert verify_run(tmp_path / "old").ok
    learn(tmp_path / "old", tmp_path / "e_1.csv", accept_mismatch=True)
    assert verify_run(tmp_path / "old").ok
    init_run(path, tmp_path / "new")
    assert run_markov_policy(tmp_path / "new") == "checked"
    assert verify_run(tmp_path / "new").ok


def test_a_noreset_claim_records_its_policy_and_an_older_one_still_verifies(tmp_path):
    import json

    from liftedilc.scenario.build import build_model
    from liftedilc.scenario.noreset import noreset_outputs, verify_noreset_claim
    from liftedilc.scenario.schema import load_generic

    sc = load_generic(_bw_scenario(tmp_path, reset=False))
    for policy in ("blocks", "checked"):
        with markov_policy(policy):
            _, files = noreset_outputs(build_model(sc))
        p = tmp_path / policy / "noreset-certificate.json"
        p.parent.mkdir()
        p.write_text(files["noreset-certificate.json"])
        recorded = json.loads(p.read_text())["reset"].get("markov_policy")
        assert recorded == (None if policy == "blocks" else "checked")
        assert verify_noreset_claim(p) == [], policy


def test_init_from_a_design_written_before_the_field_runs_the_certified_map(tmp_path):
    """``init --design`` of a folder whose certificate predates ``markov_policy`` rebuilds
    the law by the block recursion, as the certificate was computed, and records no
    policy (review H67: it rebuilt it by the new route, 1.8e-8 from the certified map,
    and nothing noticed)."""
    import json

    from liftedilc.certification.verify import verify_certificate
    from liftedilc.cli import main
    from liftedilc.scenario.build import _certified_map, build_model
    from liftedilc.scenario.runcheck import verify_run
    from liftedilc.scenario.schema import parse_generic
    from liftedilc.scenario.trials import run_markov_policy

    b, a = sig.butter(2, 5000.0, fs=1e5)
    (tmp_path / "g.toml").write_text(f"""
[plant]
num = {b.tolist()}
den = {a.tolist()}
dt = 1e-5
[law]
type = "q-filtered"
taps = [0.8]
lead = 0
q_order = 4
q_cutoff = 1000.0
zero_phase = true
[trial]
N = 600
dt = 1e-5
[synthesis]
causal_taps = 8
lead = 2
q_cutoffs_hz = [1000.0]
q_order = 4
""")
    with markov_policy("blocks"):
        assert main(["synthesize", str(tmp_path / "g.toml"), "--out", str(tmp_path / "d"),
                     "--quiet"]) == 0
    assert "markov_policy" not in json.loads(
        (tmp_path / "d" / "certificate.json").read_text())["tolerances"]
    assert main(["init", str(tmp_path / "g.toml"), "--design", str(tmp_path / "d"),
                 "--out", str(tmp_path / "run"), "--quiet"]) == 0
    assert run_markov_policy(tmp_path / "run") == "blocks"
    body = json.loads((tmp_path / "run" / "run.json").read_text())["body"]
    sc = parse_generic(body["scenario_data"], source="run.json", base=tmp_path / "run" / "data")
    with markov_policy("blocks"):
        model = build_model(sc)
        _, T, _ = _certified_map(model.law, model.G)
        assert verify_certificate(tmp_path / "run" / "certificate.json", operator=T).ok
    assert verify_run(tmp_path / "run").ok


def test_an_extended_single_step_expansion_equals_a_fresh_one_bit_for_bit():
    # A tail bound's search doubles its length; the single steps continue the last
    # expansion of the same model instead of repeating it.
    import liftedilc.operators.statespace as ss

    A, B, C, D = _companion(*sig.butter(4, 1000.0, fs=1e5))
    fresh = {}
    for n in (300, 1000, 5000):
        ss._STEPS.clear()
        fresh[n] = block_markov_parameters(A, B, C, D, n)
    ss._STEPS.clear()
    for n in (1000, 300, 5000, 1000):
        assert np.array_equal(block_markov_parameters(A, B, C, D, n), fresh[n]), n


def test_a_given_operator_s_mismatch_names_the_policy_only_when_it_can_explain_it():
    # Review H68: the hint also appeared for another law and for a dense matrix.
    import control as ct

    from liftedilc import lift
    from liftedilc.certification import certify
    from liftedilc.certification.verify import verify_certificate

    G = ct.ss(*sig.tf2ss(*sig.butter(4, 1000.0, fs=1e5)), 1e-5)
    with markov_policy("blocks"):                 # as written before the field
        old = certify(lift(G, 600)).to_dict()
    hints = lambda v: [m for m in v.mismatches if m[0] == "operator (given)"]  # noqa: E731
    assert len(hints(verify_certificate(old, operator=lift(G, 600)))) == 1
    assert hints(verify_certificate(old, operator=lift(0.5 * G, 600))) == []
    assert hints(verify_certificate(old, operator=lift(G, 600).to_dense())) == []
