"""``[uncertainty] mode`` in generic scenario files: parsed, proven over the band, verified.

The proof (:func:`liftedilc.flexible_mode.mode_condition` on the scenario's loop) is compared
with an independent dense sweep of exact moded loops: python-control ZOH of ``P (1 + p H)``
for ``f_n`` every 1 Hz (a tenth of the proof's 10 Hz cells) x four dampings x the
participation's ends and centre, the loop closed by hand (``T = P_d K / (1 + P_d K)``, the
Tustin controller), ``Q = |F|^2`` from scipy's Butterworth, on a 0.25 Hz frequency grid.
Every swept value must lie below the bound, and the bound within 1 % of the sweep.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import control as ct
import numpy as np
import pytest
import scipy.signal as sig

from liftedilc.cli import main
from liftedilc.errors import ScenarioError
from liftedilc.scenario.build import build_model, mode_section
from liftedilc.scenario.claimfile import seal
from liftedilc.scenario.modeproof import mode_problems
from liftedilc.scenario.schema import load_generic, parse_generic, read_toml

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "first_order_mode.toml"
W0 = 2 * math.pi * 50.0           # the example's plant w0 / (s + w0)
KD, KP, TAU = 0.002, 5.0, 1e-4    # its loop (kd s + kp) / (tau s + 1)
DT = 1e-4


def _raw(**mode) -> dict:
    raw = copy.deepcopy(read_toml(EXAMPLE))
    raw["uncertainty"]["mode"].update({"grid": 2**14, **mode})
    return raw


def _scenario(**mode):
    return parse_generic(_raw(**mode), source="mode.toml")


# ---------------------------------------------------------------------------------------
# the independent reference: exact moded loops, swept densely
# ---------------------------------------------------------------------------------------
_F = np.arange(0.0, 0.5 / DT, 0.25)
_Z = np.exp(2j * np.pi * _F * DT)


def _response(tf) -> np.ndarray:
    num, den = ct.tfdata(tf)
    return np.polyval(np.ravel(num[0][0]), _Z) / np.polyval(np.ravel(den[0][0]), _Z)


def _condition(modes, q_cutoff=1000.0, taps=0.3, lead=1, shift=1, loop=True
               ) -> tuple[float, tuple]:
    """``max |Q| |1 - z^(shift + lead) taps T_theta|`` over ``modes`` and the grid
    (``loop=False``: ``T_theta`` the sampled plant itself)."""
    K = _response(ct.c2d(ct.tf([KD, KP], [TAU, 1.0]), DT, "tustin")) if loop else None
    b, a = sig.butter(2, q_cutoff / (0.5 / DT))
    Qm = np.abs(np.polyval(b, _Z) / np.polyval(a, _Z)) ** 2
    P = ct.tf([W0], [1.0, W0])
    best = (-1.0, None)
    for m in modes:
        Pm = P
        if m is not None:
            wn = 2 * math.pi * m[0]
            Pm = P * ct.tf([1, 2 * m[1] * wn, (1 + m[2]) * wn**2], [1, 2 * m[1] * wn, wn**2])
        Pd = _response(ct.tf(ct.c2d(ct.ss(Pm), DT, "zoh")))
        T = Pd if K is None else Pd * K / (1 + Pd * K)
        v = float(np.max(Qm * np.abs(1 - _Z ** (shift + lead) * taps * T)))
        if v > best[0]:
            best = (v, m)
    return best


def test_the_reference_sweep_agrees_with_the_robust_check_at_the_rigid_loop():
    # The sweep's conventions (Q, the shift, L's lead) are the robust check's: at the rigid
    # loop the nominal member's bound lies just above the swept supremum.
    from liftedilc.robust import robust_condition
    from liftedilc.scenario.build import discrete_map, q_system

    sc = _scenario()
    q = q_system(sc)
    chk = robust_condition(discrete_map(sc), q * q, ([0.3], 1), [], margins=False)
    swept, _ = _condition([None])
    assert swept <= chk.upper <= swept * (1 + 1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("participation, side", [([0.0, 0.1], "collocated"),
                                                 ([-0.1, 0.0], "non-collocated")])
def test_the_bound_covers_a_dense_sweep_of_exact_moded_loops(participation, side):
    sc = _scenario(participation=participation, cell_hz=10.0)
    res = mode_section(build_model(sc))
    p = [x for x in participation if x != 0] + [0.5 * sum(participation)]
    modes = [(f, z, pp) for f in np.arange(400.0, 500.01, 1.0)
             for z in (0.05, 0.07, 0.1, 0.3) for pp in p]
    swept, worst = _condition(modes)
    assert res["holds"] and side in res["claim"]
    assert swept <= res["upper"], (swept, worst, res["upper"])
    assert res["upper"] <= swept * 1.01, (swept, worst, res["upper"])
    # The bound's cell holds the worst swept mode (both at the band's low edge here).
    lo, hi = res["mode_cell_hz"]
    assert lo <= worst[0] <= hi


def test_a_bound_above_one_is_near_a_mode_that_really_fails():
    # zeta >= 0.02: NOT proven, and the sweep finds modes above 1 close to the bound.
    sc = _scenario(zeta_min=0.02, cell_hz=10.0)
    res = mode_section(build_model(sc))
    modes = [(f, 0.02, 0.1) for f in np.arange(400.0, 420.01, 1.0)]
    swept, _ = _condition(modes)
    assert not res["holds"] and res["claim"].startswith("NOT proven")
    assert 1.0 < swept <= res["upper"] <= swept * 1.01


def test_without_a_loop_the_bound_covers_the_sampled_moded_plants():
    # No [loop]: the ILC acts on the sampled plant (V = 1 in the proof).
    raw = _raw(band_hz=[400.0, 410.0], grid=2**15)
    del raw["loop"]
    raw["law"]["taps"] = [0.5]
    res = mode_section(build_model(parse_generic(raw, source="mode.toml")))
    modes = [(f, z, 0.1) for f in np.arange(400.0, 410.01, 0.2) for z in (0.05, 0.1)]
    swept, _ = _condition(modes, taps=0.5, loop=False)
    assert swept <= res["upper"] <= swept * 1.01, (swept, res["upper"])


def _moded_loop(m):
    """The exact closed loop setpoint -> output with the mode ``m`` (python-control)."""
    P = ct.tf([W0], [1.0, W0])
    wn = 2 * math.pi * m[0]
    P = P * ct.tf([1, 2 * m[1] * wn, (1 + m[2]) * wn**2], [1, 2 * m[1] * wn, wn**2])
    K = ct.c2d(ct.tf([KD, KP], [TAU, 1.0]), DT, "tustin")
    return ct.feedback(ct.c2d(ct.ss(P), DT, "zoh") * K, 1)


@pytest.mark.parametrize("mode", [(400.0, 0.05, 0.1), (400.0, 0.05, -0.1)])
def test_time_domain_trials_on_the_worst_moded_loop_contract(mode):
    # The law proven over the band, run trial after trial on the worst swept mode's exact
    # loop (forced_response, not the lifted model), a reference at 410 Hz near the bound's
    # frequency: the input correction contracts every trial and the error falls.
    from liftedilc.scenario.jobs import error_window

    raw = _raw(participation=[min(0.0, mode[2]), max(0.0, mode[2])])
    raw["reference"]["frequency"] = 410.0
    model = build_model(parse_generic(raw, source="mode.toml"))
    n_in, N, r = model.n_in, model.scenario.N, model.shift
    grid = np.arange(n_in + r) * DT

    def run(T, u):
        y = ct.forced_response(T, T=grid, U=np.concatenate([u, np.zeros(r)])).outputs
        return y[n_in - N + r:n_in + r]
    # The window convention checked on the rigid loop against the lifted model first.
    u = np.random.default_rng(0).standard_normal(n_in)
    rigid = ct.feedback(ct.c2d(ct.ss(ct.tf([W0], [1.0, W0])), DT, "zoh")
                        * ct.c2d(ct.tf([KD, KP], [TAU, 1.0]), DT, "tustin"), 1)
    assert np.allclose(run(rigid, u), error_window(model, u), atol=1e-12)
    T, u, steps, errors = _moded_loop(mode), np.zeros(n_in), [], []
    for _ in range(30):
        e = model.reference - run(T, u)
        new = np.asarray(model.law.update(u, e), float)
        steps.append(np.linalg.norm(new - u))
        errors.append(np.linalg.norm(e))
        u = new
    ratios = np.array(steps[1:]) / np.array(steps[:-1])
    assert ratios.max() < 0.9                 # measured 0.8444 / 0.8733
    assert errors[-1] < 0.2 * errors[0]


# ---------------------------------------------------------------------------------------
# fast: the proof's plumbing and the recompute
# ---------------------------------------------------------------------------------------
def test_the_claim_says_what_is_proven_and_where():
    res = mode_section(build_model(_scenario()))
    assert res["holds"] and res["upper"] < 1
    assert res["claim"].startswith("proven over every mode of f_n in [400, 500] Hz, zeta >= "
                                   "0.05, participation in [0, 0.1] (collocated)")
    assert "limiting mode cell f_n in" in res["claim"] and "stability margin" in res["claim"]
    assert res["stability_margin"] > 0 and res["ilc_delays"] == 0
    assert res["not_joint"] == []


def test_the_ilc_delay_and_what_is_not_joint_are_stated():
    raw = _raw()
    raw["uncertainty"].update(delay=1, sensor_gain=[0.95, 1.05])
    res = mode_section(build_model(parse_generic(raw, source="mode.toml")))
    assert res["ilc_delays"] == 1 and "ILC delays 0..1" in res["claim"]
    assert res["not_joint"] == ["sensor_gain"]
    assert "not proven together with the [uncertainty] sensor_gain" in res["claim"]


def test_mode_problems_names_a_bound_that_does_not_match():
    from liftedilc.scenario.build import _fir_of, mode_systems

    sc = _scenario()
    model = build_model(sc)
    stored = {"mode": mode_section(model)}
    Q, L = _fir_of(model)
    assert mode_problems(stored, sc, Q, L, mode_systems(sc), "robust-check.json") == []
    stored["mode"] = {**stored["mode"], "upper": stored["mode"]["upper"] * 0.9}
    probs = mode_problems(stored, sc, Q, L, mode_systems(sc), "robust-check.json")
    assert [p[0] for p in probs] == ["robust-check.json: mode upper"]
    assert mode_problems({}, sc, Q, L, mode_systems(sc), "r.json")[0][1] == "missing"


def test_a_mode_that_makes_the_inner_loop_unstable_is_refused_by_name():
    # +50 % participation makes the example's PD loop unstable at every f_n of the band.
    with pytest.raises(ScenarioError, match=r"\[uncertainty\] mode .*unstable") as exc:
        mode_section(build_model(_scenario(participation=[0.4, 0.5])))
    assert "mode" in str(exc.value) and "f_n in [400, 500] Hz" in str(exc.value)


# ---------------------------------------------------------------------------------------
# bad input: one error naming the key and the value
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("change, match", [
    ({"band_hz": [400.0, 3000.0]}, r"mode band_hz = \[400.0, 3000.0\]: must be 0 < f1 <= f2 "
                                   r"< 2500 Hz"),
    ({"band_hz": [500.0, 400.0]}, r"mode band_hz = \[500.0, 400.0\]"),
    ({"participation": [-0.1, 0.1]}, r"mode participation = \[-0.1, 0.1\]: must be an "
                                     "interval of one sign"),
    ({"participation": [0.0, 0.0]}, r"mode participation = \[0.0, 0.0\]"),
    ({"zeta_min": 0.0}, r"mode zeta_min = 0.0: must be > 0"),
    ({"zeta_min": -0.1}, r"mode zeta_min = -0.1: must be > 0"),
    ({"zeta_max": 0.01}, r"mode zeta_max = 0.01: must be >= zeta_min"),
    ({"grid": 1000}, r"mode grid = 1000: must be a power of two"),
    ({"f_n": 450.0}, r"mode f_n = 450.0: unknown key"),
])
def test_bad_mode_tables_are_refused(change, match):
    with pytest.raises(ScenarioError, match=r"mode.toml: \[uncertainty\] " + match):
        _scenario(**change)


def test_a_discrete_or_mimo_plant_or_an_impulse_response_is_refused():
    raw = _raw()
    raw["plant"]["dt"] = DT
    with pytest.raises(ScenarioError, match=r"\[uncertainty\] mode = .*makes it discrete"):
        parse_generic(raw, source="mode.toml")
    raw = _raw()
    raw["plant"] = {"A": [[-1.0]], "B": [[1.0, 1.0]], "C": [[1.0]], "D": [[0.0, 0.0]]}
    with pytest.raises(ScenarioError, match=r"\[uncertainty\] mode = .*SISO"):
        parse_generic(raw, source="mode.toml")


def test_an_integrating_controller_is_refused():
    raw = _raw()
    raw["loop"] = {"num": [0.002, 5.0, 100.0], "den": [1e-4, 1.0, 0.0]}     # a PID
    with pytest.raises(ScenarioError, match="pole on the unit circle"):
        mode_section(build_model(parse_generic(raw, source="mode.toml")))


def test_the_cli_exits_2_on_a_bad_mode_and_writes_nothing(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    text = EXAMPLE.read_text().replace("participation = [0.0, 0.1]",
                                       "participation = [-0.1, 0.1]")
    path.write_text(text)
    assert main(["certify", str(path), "--out", str(tmp_path / "out")]) == 2
    err = [x for x in capsys.readouterr().err.splitlines() if "liftedilc:" in x]
    assert len(err) == 1 and "[uncertainty] mode participation = [-0.1, 0.1]" in err[0]
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


# ---------------------------------------------------------------------------------------
# end to end: certify / synthesize, the words, verify, an edited or forged bound
# ---------------------------------------------------------------------------------------
def _write(tmp_path, **mode) -> Path:
    """The example with its ``mode = {...}`` line rewritten (a small grid, ``mode``)."""
    table = _raw(**mode)["uncertainty"]["mode"]
    line = "mode = { " + ", ".join(f"{k} = {json.dumps(v)}" for k, v in table.items()) + " }"
    text = [line if x.startswith("mode = ") else x for x in EXAMPLE.read_text().splitlines()]
    path = tmp_path / "mode.toml"
    path.write_text("\n".join(text) + "\n")
    assert load_generic(path).uncertainty["mode"].grid == table["grid"]
    return path


@pytest.mark.slow
def test_certify_proves_verify_recomputes_and_an_edit_fails(tmp_path, capsys):
    path = _write(tmp_path)
    out = tmp_path / "run"
    assert main(["certify", str(path), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "robust-check.json: flexible mode proven over every mode of f_n in [400, 500] Hz" in text
    assert "proven over every mode" in (out / "report.html").read_text()
    assert main(["verify", str(out)]) == 0
    capsys.readouterr()
    doc = json.loads((out / "robust-check.json").read_text())
    up = doc["mode"]["upper"]
    # Edited by hand: the claim's hash no longer matches.
    (out / "robust-check.json").write_text(
        (out / "robust-check.json").read_text().replace(repr(up), repr(up * 0.9)))
    assert main(["verify", str(out)]) == 1
    assert "robust-check.json" in capsys.readouterr().out
    # Forged (the bound changed and the claim re-sealed): the recompute names the bound.
    body = {k: v for k, v in doc.items() if k not in ("schema", "claim_sha256")}
    body["mode"] = {**body["mode"], "upper": up * 0.9}
    (out / "robust-check.json").write_text(seal(doc["schema"], body))
    assert main(["verify", str(out)]) == 1
    assert "mode upper" in capsys.readouterr().out


@pytest.mark.slow
def test_certify_says_not_proven_and_exits_1(tmp_path, capsys):
    path = _write(tmp_path, zeta_min=0.02)
    out = tmp_path / "run"
    assert main(["certify", str(path), "--out", str(out)]) == 1
    text = capsys.readouterr().out
    assert "flexible mode NOT proven over the modes of f_n in [400, 500] Hz, zeta >= 0.02" in text
    assert "NOT proven" in (out / "report.html").read_text()
    assert main(["verify", str(out)]) == 0          # the claim (not proven) is what it says


@pytest.mark.slow
def test_synthesize_ships_a_design_proven_over_the_band_and_verify_passes(tmp_path, capsys):
    out = tmp_path / "design"
    assert main(["synthesize", str(_write(tmp_path)), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "flexible mode proven over every mode" in text
    doc = json.loads((out / "robust-check.json").read_text())
    assert doc["mode"]["holds"] and doc["mode"]["upper"] < 1
    assert main(["verify", str(out)]) == 0


@pytest.mark.slow
def test_synthesize_refuses_with_exit_3_when_no_candidate_is_proven(tmp_path, capsys):
    # zeta >= 0.015: the sampled modes pass, the band does not (1.0095 at 1 kHz, 1.00701 at
    # 600 Hz, 1.00932 at 300 Hz measured): refused, the limiting cell named, nothing written.
    out = tmp_path / "design"
    assert main(["synthesize", str(_write(tmp_path, zeta_min=0.015)), "--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert "no design" in err and "NOT proven over the modes of f_n in [400, 500] Hz" in err
    assert "limiting mode cell f_n in [400, 402] Hz" in err and "1000 Hz" in err
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.slow
def test_synthesize_falls_back_to_a_lower_cutoff_the_proof_covers(tmp_path, monkeypatch,
                                                                   capsys):
    # The control flow: the chosen (1 kHz) design declared not proven, the 600 Hz candidate
    # synthesized again and proven for real, shipped with a note; verify recomputes it.
    import liftedilc.scenario.synthesize as syn

    real = syn._mode_proof

    def fake(sc, design, progress):
        res = real(sc, design, progress)
        if design.q_cutoff_hz == 1000.0:
            return {**res, "holds": False, "upper": 1.5, "claim": "NOT proven (test)"}
        return res
    monkeypatch.setattr(syn, "_mode_proof", fake)
    out = tmp_path / "design"
    assert main(["synthesize", str(_write(tmp_path)), "--out", str(out)]) == 0
    filt = json.loads((out / "filter.json").read_text())
    assert filt["Q"]["cutoff_hz"] == 600.0 and filt["settings"]["q_cutoffs_hz"] == [600.0]
    assert any("the 1000 Hz design was not proven" in n for n in filt["notes"])
    monkeypatch.undo()
    capsys.readouterr()
    assert main(["verify", str(out)]) == 0
