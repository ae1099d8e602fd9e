"""MIMO scenario files through the CLI, against dense numpy built from python-control.

The reference of the example's bound is a dense ``2N x 2N`` trial map assembled here: the
closed loop's Markov parameters come from a sample-by-sample numpy simulation of the ZOH
plant (``control.c2d``) with each PD channel discretized on its own (``control.tf`` and
Tustin per SISO channel, not the library's channel-by-channel realization), the law's
``L = I_N (x) kp`` by ``np.kron``, and ``||I - G L||_2`` by a dense SVD.
"""

import json
import tomllib
from pathlib import Path

import control as ct
import numpy as np
import pytest

from liftedilc.cli import main
from liftedilc.errors import DimensionError
from liftedilc.operators import as_operator
from liftedilc.scenario import build_model, parse_generic

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "two_axis_stage.toml"


def _closed_loop_markov(sc: dict, n: int) -> np.ndarray:
    """``h_1 .. h_n`` (p x p) of the loop setpoint -> position, by simulation in numpy."""
    dt = sc["trial"]["dt"]
    pl = sc["plant"]
    P = ct.c2d(ct.ss(pl["A"], pl["B"], pl["C"], np.zeros((2, 2))), dt, "zoh")
    A, B, C = (np.asarray(M, float) for M in (P.A, P.B, P.C))
    num, den = sc["loop"]["num"], sc["loop"]["den"]
    K = [[ct.ss(ct.c2d(ct.tf(num[i][j], den[i][j]), dt, "tustin")) if any(num[i][j])
          else ct.ss([], [], [], 0.0, dt) for j in range(2)] for i in range(2)]
    h = np.zeros((n + 1, 2, 2))
    for j in range(2):
        x = np.zeros(A.shape[0])
        xk = [[np.zeros(K[i][q].nstates) for q in range(2)] for i in range(2)]
        for t in range(n + 1):
            y = C @ x
            h[t, :, j] = y
            e = (np.eye(2)[j] if t == 0 else np.zeros(2)) - y
            v = np.zeros(2)
            for i in range(2):
                for q in range(2):
                    k = K[i][q]
                    v[i] += (np.asarray(k.C) @ xk[i][q]).item() + np.asarray(k.D).item() * e[q]
                    xk[i][q] = np.asarray(k.A) @ xk[i][q] + np.asarray(k.B).ravel() * e[q]
            x = A @ x + B @ v
    return h[1:]


def _dense(h: np.ndarray, N: int) -> np.ndarray:
    p, m = h.shape[1:]
    G = np.zeros((N * p, N * m))
    for i in range(N):
        for j in range(i + 1):
            G[i * p:(i + 1) * p, j * m:(j + 1) * m] = h[i - j]
    return G


def test_example_certify_matches_dense_reference(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["certify", str(EXAMPLE), "--out", str(out), "--quiet"])
    cert = json.loads((out / "certificate.json").read_text())
    assert rc == (0 if cert["verdict"] == "monotonic" else 1)
    assert cert["blocks"] == [2, 2]
    assert "verdict: MONOTONIC" in capsys.readouterr().out
    assert {"report.html", "channels.png", "frequency_response.png"} <= {
        p.name for p in out.iterdir()}
    sc = tomllib.loads(EXAMPLE.read_text())
    N = sc["trial"]["N"]
    G = _dense(_closed_loop_markov(sc, N), N)
    T = np.eye(2 * N) - G @ np.kron(np.eye(N), np.asarray(sc["law"]["kp"]))
    s = np.linalg.svd(T, compute_uv=False)[0]
    upper, lower = cert["norm"]["upper"], cert["norm"]["lower"]
    assert lower <= s * (1 + 1e-12) and s <= upper * (1 + 1e-12)
    assert abs(upper - s) <= 1e-9 * s


def _mimo(**over) -> dict:
    sc = tomllib.loads(EXAMPLE.read_text())
    sc["trial"]["N"] = 40
    for table, vals in over.items():
        sc[table] = vals
    return sc


def _build(sc: dict, tmp_path):
    return build_model(parse_generic(sc, source="m.toml", base=tmp_path))


@pytest.mark.parametrize("change, words", [
    ({"law": {"type": "p", "kp": [[0.5, 0.0], [0.0, 0.5], [0.1, 0.1]]}},
     ["kp is 3 x 2", "must be 2 x 2"]),
    ({"loop": {"num": [[[1.0], [0.0]]], "den": [[[1.0], [1.0]]]}},
     ["controller is 1 x 2", "needs a 2 x 2 controller"]),
    ({"reference": {"type": "step", "amplitude": [1e-3, 1e-3, 1e-3]}},
     ["3 values", "2 outputs"]),
])
def test_bad_shapes_are_one_dimension_error(tmp_path, change, words):
    with pytest.raises(DimensionError) as info:
        _build(_mimo(**change), tmp_path)
    assert all(w in str(info.value) for w in words), str(info.value)


def test_plant_law_mismatch_on_a_wide_plant(tmp_path, capsys):
    """A 2 x 3 plant (three inputs) with a 2 x 2 gain: the law must be 3 x 2."""
    sc = _mimo(plant={"A": [[-1.0, 0.0], [0.0, -2.0]], "B": [[1.0, 0.0, 0.5], [0.0, 1.0, 0.3]],
                      "C": [[1.0, 0.0], [0.0, 1.0]]})
    del sc["loop"]
    path = tmp_path / "wide.toml"
    path.write_text(_toml(sc))
    rc = main(["certify", str(path), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert "kp is 2 x 2" in err and "must be 3 x 2" in err


def _toml(sc: dict) -> str:
    """A small TOML writer for the tables used here (numbers, strings, nested lists)."""
    def val(v):
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return json.dumps(v) if isinstance(v, str) else repr(v)
    lines = [f"{k} = {val(v)}" for k, v in sc.items() if not isinstance(v, dict)]
    for name, t in sc.items():
        if isinstance(t, dict):
            lines.append(f"[{name}]")
            lines += [f"{k} = {val(v)}" for k, v in t.items()]
    return "\n".join(lines) + "\n"


def test_synthesize_mimo_refuses_siso_keys_in_one_line(tmp_path, capsys):
    sc = _mimo()
    sc["synthesis"] = {"q_cutoffs_hz": [10.0]}
    scen = tmp_path / "g.toml"
    scen.write_text(_toml(sc))
    rc = main(["synthesize", str(scen), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert "[synthesis] q_cutoffs_hz" in err and "MIMO" in err
    assert not (tmp_path / "o").exists()


def test_tf_matrix_plant_lifts_like_its_channels(tmp_path):
    """A 2 x 2 tf plant (python-control's MIMO form) against each channel lifted alone."""
    num = [[[1.0], [0.5]], [[0.0], [2.0, 1.0]]]
    den = [[[1.0, 1.0], [1.0, 3.0]], [[1.0], [1.0, 2.0, 2.0]]]
    sc = {"plant": {"num": num, "den": den}, "law": {"type": "p", "kp": [[0.3, 0.0],
                                                                          [0.0, 0.3]]},
          "reference": {"type": "harmonic", "amplitude": [1.0, 0.5], "frequency": [1.0, 2.0]},
          "trial": {"N": 30, "dt": 0.05}}
    model = _build(sc, tmp_path)
    N, dt = 30, 0.05
    h = np.zeros((N + 1, 2, 2))
    for i in range(2):
        for j in range(2):
            if not any(num[i][j]):
                continue
            d = ct.ss(ct.c2d(ct.tf(num[i][j], den[i][j]), dt, "zoh"))
            A, B, C = (np.asarray(M, float) for M in (d.A, d.B, d.C))
            Ak = np.eye(A.shape[0]) if A.size else np.zeros((0, 0))
            for k in range(1, N + 1):
                h[k, i, j] = (C @ Ak @ B).item() if A.size else 0.0
                Ak = Ak @ A if A.size else Ak
    G = _dense(h[1:], N)
    got = model.G.to_dense()
    np.testing.assert_allclose(got, G, rtol=1e-9, atol=1e-12 * np.abs(G).max())
    t = dt * (1 + np.arange(N))
    r = np.column_stack([np.sin(2 * np.pi * t), 0.5 * np.sin(4 * np.pi * t)]).ravel()
    np.testing.assert_allclose(model.reference, r, atol=1e-15)


def test_reference_csv_with_one_column_per_output(tmp_path):
    N = 40
    rows = ["time [s], x1 [m], x2 [m]"] + [f"{k * 1e-3!r}, {k * 1e-5!r}, {-k * 1e-5!r}"
                                          for k in range(N)]
    (tmp_path / "r.csv").write_text("\n".join(rows) + "\n")
    model = _build(_mimo(reference={"type": "csv", "file": "r.csv"}), tmp_path)
    k = np.arange(N) * 1e-5
    np.testing.assert_allclose(model.reference, np.column_stack([k, -k]).ravel(), atol=0)
    (tmp_path / "r1.csv").write_text("\n".join(r.rsplit(",", 1)[0] for r in rows) + "\n")
    with pytest.raises(Exception, match="2 columns, expected 3"):
        _build(_mimo(reference={"type": "csv", "file": "r1.csv"}), tmp_path)


def test_asymmetric_gain_trial_map_against_dense(tmp_path):
    """A non-symmetric kp (a transposed gain would show) on the example's loop, N = 60."""
    kp = [[0.9, 0.05], [0.02, 0.9]]
    sc = _mimo(law={"type": "p", "kp": kp})
    sc["trial"]["N"] = 60
    model = _build(sc, tmp_path)
    G = _dense(_closed_loop_markov(sc, 60), 60)
    T = np.eye(120) - G @ np.kron(np.eye(60), np.asarray(kp))
    np.testing.assert_allclose(model.T.to_dense(), T, rtol=0, atol=1e-9)
    from liftedilc.scenario import certify_model

    cert = certify_model(model)
    s = np.linalg.svd(T, compute_uv=False)[0]
    assert cert.lower <= s * (1 + 1e-12) and s <= cert.upper * (1 + 1e-12)


def test_norm_optimal_weight_matrices_against_closed_form(tmp_path):
    """J = e'We e + du'Wdu du per sample: e_k+1 = (I - G (G'We G + Wdu)^-1 G'We) e_k."""
    we, wdu = [[2.0, 0.5], [0.5, 1.0]], [[1e-2, 0.0], [0.0, 3e-2]]
    N = 30
    sc = _mimo(law={"type": "norm-optimal", "we": we, "wdu": wdu})
    sc["trial"]["N"] = N
    model = _build(sc, tmp_path)
    G = _dense(_closed_loop_markov(sc, N), N)
    We, Wdu = np.kron(np.eye(N), we), np.kron(np.eye(N), wdu)
    T = np.eye(2 * N) - G @ np.linalg.solve(G.T @ We @ G + Wdu, G.T @ We)
    got = as_operator(model.T).to_dense()
    np.testing.assert_allclose(got, T, rtol=0, atol=1e-8)
    assert model.space == "error"


def test_current_iteration_matrix_gains_against_dense(tmp_path):
    """u = ff + P e(n) in real time (e(0) = 0), ff' = u + Q e(n + 1) offline:
    e_k+1 = (I - (I + G Z_P)^-1 G (Z_P + Q_N)) e_k, Z_P = Z kron P (one sample late)."""
    P, Q = [[0.3, 0.05], [0.0, 0.2]], [[0.6, 0.0], [0.1, 0.5]]
    N = 30
    sc = _mimo(law={"type": "current-iteration", "P": P, "Q": Q})
    sc["trial"]["N"] = N
    model = _build(sc, tmp_path)
    G = _dense(_closed_loop_markov(sc, N), N)
    ZP, QN = np.kron(np.eye(N, k=-1), P), np.kron(np.eye(N), Q)
    T = np.eye(2 * N) - np.linalg.solve(np.eye(2 * N) + G @ ZP, G @ (ZP + QN))
    np.testing.assert_allclose(as_operator(model.T).to_dense(), T, rtol=0, atol=1e-9)


def _csv(path: Path, t0: float, dt: float, x: np.ndarray, cols: int, unit: str = "m") -> Path:
    X = x.reshape(-1, cols)
    rows = ["time [s], " + ", ".join(f"x{i} [{unit}]" for i in range(cols))]
    rows += [f"{t0 + k * dt!r}, " + ", ".join(repr(float(v)) for v in r) for k, r in enumerate(X)]
    path.write_text("\n".join(rows) + "\n")
    return path


def test_init_learn_loop_with_two_column_csv_files(tmp_path, capsys):
    """init + 6 learn steps through CSV files against the dense simulated loop."""
    N, dt = 60, 1e-3
    sc = _mimo()
    sc["trial"]["N"] = N
    scen = tmp_path / "gantry.toml"
    scen.write_text(_toml(sc))
    run = tmp_path / "RUN"
    assert main(["init", str(scen), "--out", str(run), "--quiet"]) == 0
    u0 = np.loadtxt(run / "u_0.csv", delimiter=",", skiprows=1)
    assert u0.shape == (N, 3) and not u0[:, 1:].any()
    G = _dense(_closed_loop_markov(sc, N), N)
    t = dt * (1 + np.arange(N))
    r = np.repeat((t >= 0.05) * 1e-3, 2)
    kp = np.kron(np.eye(N), np.asarray(sc["law"]["kp"]))
    u, norms = np.zeros(2 * N), []
    for k in range(6):
        e = r - G @ u
        norms.append(np.linalg.norm(e))
        rc = main(["learn", str(run), "--error", str(_csv(tmp_path / f"e{k}.csv", dt, dt, e,
                                                            2))])
        assert rc == 0
        got = np.loadtxt(run / f"u_{k + 1}.csv", delimiter=",", skiprows=1)
        u = u + kp @ e                                  # the P-type update by hand
        np.testing.assert_allclose(got[:, 1:].ravel(), u, rtol=1e-12, atol=1e-18)
    assert norms[-1] < norms[0]
    capsys.readouterr()
    bad = _csv(tmp_path / "bad.csv", dt, dt, np.zeros(N), 1)
    assert main(["learn", str(run), "--error", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "2 columns, expected 3" in err



def test_synthesize_mimo_certificate_against_dense(tmp_path, capsys):
    """synthesize on the gantry (N = 80, 4 causal taps): the written taps, applied by hand."""
    N = 80
    sc = _mimo()
    sc["trial"]["N"] = N
    sc["synthesis"] = {"causal_taps": 4}
    scen = tmp_path / "gantry.toml"
    scen.write_text(_toml(sc))
    out = tmp_path / "syn"
    rc = main(["synthesize", str(scen), "--out", str(out), "--quiet"])
    cert = json.loads((out / "certificate.json").read_text())
    assert rc == (0 if cert["verdict"] == "monotonic" else 1)
    assert "InaccurateSolutionWarning" not in capsys.readouterr().err
    flt = json.loads((out / "filter.json").read_text())
    taps = np.asarray(flt["taps"])
    assert taps.shape == (4, 2, 2) and flt["lead"] == 0
    L = _dense(taps[:N] if taps.shape[0] >= N else np.concatenate(
        [taps, np.zeros((N - taps.shape[0], 2, 2))]), N)
    G = _dense(_closed_loop_markov(sc, N), N)
    s = np.linalg.svd(np.eye(2 * N) - G @ L, compute_uv=False)[0]
    upper, lower = cert["norm"]["upper"], cert["norm"]["lower"]
    assert lower <= s * (1 + 1e-12) and s <= upper * (1 + 1e-12)
    assert s <= flt["sup_bound"] * (1 + 1e-12)
    # filter.json is a claim: its FIR law rebuilt on the embedded scenario is the
    # certificate's block map (liftedilc verify DIR).
    assert main(["verify", str(out)]) == 0, capsys.readouterr().out


def test_input_delay_certified_per_member_against_dense(tmp_path, capsys):
    """[uncertainty] delay = 2: certificate-delay-d.json is the law on G with d more delays."""
    N = 60
    sc = _mimo(uncertainty={"delay": 2})
    sc["trial"]["N"] = N
    scen = tmp_path / "g.toml"
    scen.write_text(_toml(sc))
    out = tmp_path / "o"
    rc = main(["certify", str(scen), "--out", str(out), "--quiet"])
    certs = {d: json.loads((out / f"certificate-delay-{d}.json").read_text()) for d in (1, 2)}
    certs[0] = json.loads((out / "certificate.json").read_text())
    assert rc == (0 if all(c["verdict"] == "monotonic" for c in certs.values()) else 1)
    verdicts = [ln for ln in capsys.readouterr().out.splitlines()
                if ln.startswith("  certificate")]
    assert len(verdicts) == 3
    h = _closed_loop_markov(sc, N)
    L = np.kron(np.eye(N), np.asarray(sc["law"]["kp"]))
    for d, c in certs.items():
        hd = np.concatenate([np.zeros((d, 2, 2)), h[:N - d]])
        s = np.linalg.svd(np.eye(2 * N) - _dense(hd, N) @ L, compute_uv=False)[0]
        assert c["norm"]["lower"] <= s * (1 + 1e-12) and s <= c["norm"]["upper"] * (1 + 1e-12)


def test_fir_matrix_taps_against_dense(tmp_path):
    """[law] type = 'fir', taps a list of 2 x 2 matrices (lead 0): I - G L, L block Toeplitz."""
    taps = [[[0.5, 0.1], [0.0, 0.4]], [[0.2, 0.0], [0.05, 0.3]], [[-0.1, 0.0], [0.0, -0.05]]]
    N = 40
    sc = _mimo(law={"type": "fir", "taps": taps})
    sc["trial"]["N"] = N
    model = _build(sc, tmp_path)
    Lt = np.concatenate([np.asarray(taps), np.zeros((N - 3, 2, 2))])
    T = np.eye(2 * N) - _dense(_closed_loop_markov(sc, N), N) @ _dense(Lt, N)
    np.testing.assert_allclose(as_operator(model.T).to_dense(), T, rtol=0, atol=1e-9)
    bad = [taps[0], [[0.1, 0.2, 0.3], [0.0, 0.0, 0.0]]]
    with pytest.raises(DimensionError, match=r"taps\[1\] is 2 x 3"):
        _build(_mimo(law={"type": "fir", "taps": bad}), tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("taps", [2, 4, 8])
def test_synthesize_exact_inverse_on_a_plain_mimo_plant(tmp_path, capsys, taps):
    """`liftedilc synthesize` on a 2 x 2 plant without a loop: the exact inverse is returned."""
    sc = _mimo(plant={"A": [[-50.0, 0.0], [0.0, -80.0]], "B": [[1.0, 0.0], [0.0, 1.0]],
                      "C": [[1.0, 0.4], [0.2, 1.0]]})
    del sc["loop"]
    sc["trial"]["N"] = 60
    sc["synthesis"] = {"causal_taps": taps}
    scen = tmp_path / "plain.toml"
    scen.write_text(_toml(sc))
    out = tmp_path / "syn"
    rc = main(["synthesize", str(scen), "--out", str(out), "--quiet"])
    assert rc == 0, capsys.readouterr().err
    cert = json.loads((out / "certificate.json").read_text())
    assert cert["verdict"] == "monotonic" and cert["norm"]["upper"] < 1e-10


def test_siso_is_the_1x1_case_of_the_one_builder(tmp_path):
    """A SISO file goes through the same builder with p = m = 1 and keeps scalar
    operators (numbers, not 1 x 1 matrices); its closed loop is the p x p loop's 1 x 1
    case, checked here against python-control's own feedback interconnection."""
    sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, 0.0, -100.0]},
                        "loop": {"num": [200.0, 8000.0], "den": [0.002, 1.0]},
                        "law": {"type": "p", "kp": 0.5, "lead": 1},
                        "trial": {"N": 40, "dt": 0.002}}, source="s.toml", base=tmp_path)
    model = build_model(sc)
    assert model.G.blocks == (1, 1) and model.law.L.blocks == (1, 1)
    # A scalar law: a 0.5 I_1 gain would give a matrix-free block operator instead.
    assert type(model.law.L).__name__ == "Toeplitz" and model.law.L.is_toeplitz
    assert model.law.name == "P-type" and model.reference.shape == (40,)
    P = ct.c2d(ct.ss(ct.tf([1.0], [1.0, 0.0, -100.0])), 0.002, "zoh")
    K = ct.c2d(ct.ss(ct.tf([200.0, 8000.0], [0.002, 1.0])), 0.002, "tustin")
    h = 0.002 * ct.impulse_response(ct.feedback(P * K), T=0.002 * np.arange(42)).outputs
    assert np.max(np.abs(model.G.to_dense()[:, 0] - h[1:41])) <= 1e-10 * np.abs(h).max()
    bad = dict(sc.raw, loop={"A": [[0.0]], "B": [[1.0]], "C": [[1.0], [2.0]],
                             "D": [[0.0], [0.0]]})
    with pytest.raises(DimensionError, match="controller is 2 x 1.*needs a 1 x 1"):
        _build(bad, tmp_path)


def test_mimo_synthesize_without_a_feasible_design_exits_3(tmp_path, capsys):
    """One sample of unknown delay on a 2 x 2 plant: at Nyquist G L is real-valued, and
    |1 - x| < 1 and |1 + x| < 1 cannot both hold, so no filter reaches sigma_max < 1 (the
    best is 1, at w = pi). That is 'no design' (exit 3, as SISO), not bad input; nothing is
    written, and the message names no Q (the MIMO design has none)."""
    scen = tmp_path / "m.toml"
    scen.write_text("\n".join([
        'schema = 1', 'name = "coupled 2x2"',
        '[plant]', 'A = [[-2.0, 1.0], [0.5, -3.0]]', 'B = [[1.0, 0.4], [0.3, 1.0]]',
        'C = [[1.0, 0.0], [0.0, 1.0]]',
        '[law]', 'type = "p"', 'kp = [[2.0, -2.0], [-1.0, 3.0]]',
        '[reference]', 'type = "step"', 'amplitude = [1.0, 0.5]', 'start = [0.5, 1.0]',
        '[trial]', 'N = 400', 'dt = 0.01',
        '[synthesis]', 'causal_taps = 6', 'lead = 1', 'max_gain = 30.0',
        '[uncertainty]', 'delay = 1', '']))
    rc = main(["synthesize", str(scen), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 3 and "liftedilc: no design:" in err
    assert "sigma_max(I - G L) < 1: the best is 1 at w = 3.14159" in err
    assert not (tmp_path / "o").exists()
