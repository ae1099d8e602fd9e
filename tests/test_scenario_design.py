"""From design to machine (issue 21): synthesize -> verify DIR -> init --design -> learn -> export.

References independent of the code under test: the law applied by hand with scipy
(``numpy.convolve`` for ``L``, ``scipy.signal.lfilter`` forward and on the reversed signal
for the zero-phase Q, from the numbers in ``filter.json``), and the exported filter run
with ``scipy.signal.sosfilt`` and compiled C. Tamperings edit a copy of an honest folder
the way a forger would (recomputing ``claim_sha256``).
"""

import copy
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import scipy.signal as sig

from liftedilc.cli import main
from liftedilc.scenario.claims import claim_hash

pytestmark = pytest.mark.slow

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
BEAM = EXAMPLES / "flexible_beam.toml"


@pytest.fixture(scope="module")
def design(tmp_path_factory):
    out = tmp_path_factory.mktemp("design") / "beam"
    assert main(["synthesize", str(BEAM), "--out", str(out), "--quiet"]) == 0
    return out


def _by_hand(filt: dict, u: np.ndarray, e: np.ndarray) -> np.ndarray:
    """``u_next = Q (u + L e)`` from filter.json's numbers, scipy only."""
    law = filt["law"]
    taps, b, a = np.asarray(law["taps"]), np.asarray(law["q_num"]), np.asarray(law["q_den"])
    x = u + np.convolve(taps, e)[:u.size]
    y = sig.lfilter(b, a, x)
    return sig.lfilter(b, a, y[::-1])[::-1]


def _error_csv(path: Path, e: np.ndarray, dt: float) -> Path:
    path.write_text("time [s], e [m]\n" + "".join(f"{(k + 1) * dt!r}, {float(v)!r}\n"
                                                  for k, v in enumerate(e)))
    return path


def _u(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", skiprows=1)[:, 1]


def test_init_design_then_learn_applies_exactly_the_certified_law(design, tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["init", str(BEAM), "--design", str(design), "--out", str(run),
                 "--quiet"]) == 0
    assert "verdict: monotonic" in capsys.readouterr().out
    filt = json.loads((design / "filter.json").read_text())
    stored = json.loads((run / "run.json").read_text())["body"]
    assert stored["origin"]["filter_sha256"] == filt["claim_sha256"]
    assert stored["law"]["taps"] == pytest.approx(filt["law"]["taps"], rel=0, abs=0)
    N, dt, lead = filt["law"]["N"], filt["law"]["dt"], filt["law"]["lead"]
    rng = np.random.default_rng(3)
    u = _u(run / "u_0.csv")
    assert u.size == N + lead and not np.any(u)
    for k in range(3):
        e = 1e-3 * np.sin(2 * np.pi * 2.0 * dt * np.arange(1, N + 1)) * 0.5 ** k \
            + 1e-6 * rng.standard_normal(N)
        # Errors made up here, not measured on a plant: the prediction may not hold, and
        # the input is released anyway (--accept-mismatch) -- the law is what is tested.
        code = main(["learn", str(run), "--error", str(_error_csv(tmp_path / f"e_{k}.csv", e,
                                                                  dt)), "--accept-mismatch"])
        assert code in (0, 1)
        u_next = _u(run / f"u_{k + 1}.csv")
        ref = _by_hand(filt, u, e)
        scale = np.max(np.abs(ref))
        assert scale > 0 and np.max(np.abs(u_next - ref)) <= 1e-12 * scale
        u = u_next


def test_init_design_refuses_another_scenario_and_a_forged_folder(design, tmp_path, capsys):
    other = tmp_path / "other.toml"
    other.write_text(BEAM.read_text().replace("gain = 7.592291881582", "gain = 7.6")
                     .replace('"data/flexible_beam_frf.csv"',
                              repr(str(EXAMPLES / "data" / "flexible_beam_frf.csv"))
                              .replace("'", '"')))
    assert main(["init", str(other), "--design", str(design), "--out",
                 str(tmp_path / "r1"), "--quiet"]) == 2
    assert "[plant]" in capsys.readouterr().err and not (tmp_path / "r1").exists()
    forged = tmp_path / "forged"
    shutil.copytree(design, forged)
    doc = json.loads((forged / "filter.json").read_text())
    doc["law"]["taps"][0] *= 1.5
    doc["claim_sha256"] = claim_hash(doc)
    (forged / "filter.json").write_text(json.dumps(doc))
    assert main(["init", str(BEAM), "--design", str(forged), "--out", str(tmp_path / "r2"),
                 "--quiet"]) == 1
    assert "does not verify" in capsys.readouterr().err and not (tmp_path / "r2").exists()


def _edit_json(name, fn, rehash=True):
    def edit(folder: Path):
        doc = json.loads((folder / name).read_text())
        fn(doc)
        if rehash and "claim_sha256" in doc:
            doc["claim_sha256"] = claim_hash(doc)
        if rehash and "certificate_sha256" in doc:
            from liftedilc.certification import content_hash
            doc["certificate_sha256"] = content_hash(doc)
        (folder / name).write_text(json.dumps(doc))
    return edit


def _set(path, value):
    def fn(doc):
        d = doc
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value(d[path[-1]])
    return fn


def _swap_certificate(folder: Path):
    from liftedilc.certification import certify
    (folder / "certificate.json").write_text(certify(np.diag([0.5, 0.25])).to_json())


def _swap_and_rebind(folder: Path):
    """The forger also re-binds filter.json to the swapped certificate (and rehashes)."""
    _swap_certificate(folder)
    from liftedilc.certification import Certificate
    h = Certificate.load(folder / "certificate.json").to_dict()["certificate_sha256"]
    _edit_json("filter.json", _set(["binds", "certificate.json"], lambda v: h))(folder)
    doc = json.loads((folder / "filter.json").read_text())
    _edit_json("robust-check.json", _set(["binds", "filter.json"],
                                         lambda v: doc["claim_sha256"]))(folder)


def _dup_key(folder: Path):
    text = (folder / "filter.json").read_text()
    (folder / "filter.json").write_text(text.replace('"lead": ', '"lead": 0, "lead": ', 1))


TAMPERINGS = {
    "filter taps (rehashed)": _edit_json("filter.json", _set(["law", "taps"],
                                                             lambda t: [t[0] * 1.01, *t[1:]])),
    "filter lead (rehashed)": _edit_json("filter.json", _set(["law", "lead"], lambda v: v + 1)),
    "filter Q cutoff (rehashed)": _edit_json("filter.json",
                                             _set(["law", "q_cutoff"], lambda v: v * 1.1)),
    "filter edited, hash kept": _edit_json("filter.json", _set(["law", "taps"],
                                                               lambda t: [0.0] * len(t)),
                                           rehash=False),
    "filter binds another certificate": _edit_json(
        "filter.json", _set(["binds", "certificate.json"], lambda v: "0" * 64)),
    "embedded FRF edited (rehashed)": _edit_json(
        "filter.json", lambda d: d["scenario"]["data"].__setitem__(
            next(iter(d["scenario"]["data"])),
            {**next(iter(d["scenario"]["data"].values())),
             "text": next(iter(d["scenario"]["data"].values()))["text"].replace("1", "2", 3)})),
    "plant gain in the stored scenario (rehashed)": _edit_json(
        "filter.json", _set(["scenario", "tables", "plant", "gain"], lambda g: g * 1.01)),
    "duplicate key in filter.json": _dup_key,
    "robust upper lowered (rehashed)": _edit_json("robust-check.json",
                                                  _set(["upper"], lambda v: v * 0.9)),
    "robust verdict flipped (rehashed)": _edit_json("robust-check.json",
                                                    _set(["holds"], lambda v: not v)),
    "robust binds another filter": _edit_json("robust-check.json",
                                              _set(["binds", "filter.json"], lambda v: "0" * 64)),
    "robust-check.json deleted": lambda f: (f / "robust-check.json").unlink(),
    "certificate swapped for another valid one": _swap_certificate,
    "certificate swapped, every binding re-hashed": _swap_and_rebind,
    "certificate upper edited (rehashed)": _edit_json(
        "certificate.json", _set(["norm", "upper"], lambda v: v * 0.5)),
}


def test_verify_folder_honest_and_tampered(design, tmp_path, capsys):
    assert main(["verify", str(design)]) == 0
    cap = capsys.readouterr()
    assert cap.out.startswith("folder verified")
    # Each file's recomputation is announced on stderr (a bearing folder's takes a minute).
    assert [x.split("] ", 1)[1].split(":")[0] for x in cap.err.splitlines()] == [
        "verifying certificate.json", "verifying robust-check.json"], cap.err
    assert main(["verify", str(design), "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    # A single claim file is verified with the files it is bound to.
    for name in ("filter.json", "robust-check.json"):
        assert main(["verify", str(design / name)]) == 0
        assert capsys.readouterr().out.startswith("folder verified")
    rejected = []
    for name, tamper in TAMPERINGS.items():
        folder = tmp_path / name.replace(" ", "_").replace("(", "").replace(")", "")
        shutil.copytree(design, folder)
        tamper(folder)
        code = main(["verify", str(folder)])
        text = capsys.readouterr().out
        if code == 1 and "does NOT verify" in text:
            rejected.append(name)
    assert rejected == list(TAMPERINGS), sorted(set(TAMPERINGS) - set(rejected))


def test_export_csv_runs_like_the_lifted_law(design, tmp_path):
    from liftedilc.scenario.build import build_model
    from liftedilc.scenario.claims import law_scenario
    from liftedilc.scenario.export import apply_exported

    assert main(["export", str(design), "--format", "csv", "--out", str(tmp_path / "x"),
                 "--quiet"]) == 0
    taps = np.loadtxt(tmp_path / "x" / "taps.csv", delimiter=",", skiprows=1)
    sos = np.loadtxt(tmp_path / "x" / "q_sos.csv", delimiter=",", skiprows=1, ndmin=2)
    filt = json.loads((design / "filter.json").read_text())
    lead = filt["law"]["lead"]
    assert np.array_equal(taps[:, 1], np.arange(taps.shape[0]) - lead)   # offsets
    law = build_model(law_scenario(filt, "filter.json")).law
    rng = np.random.default_rng(0)
    N = filt["law"]["N"]
    u, e = rng.standard_normal(N + lead), rng.standard_normal(N)
    want = np.asarray(law.update(u, e))
    got = apply_exported(taps[:, 2], lead, sos, u, e)
    assert np.max(np.abs(got - want)) <= 1e-10 * np.max(np.abs(want))
    # The same with scipy's own calls spelled out (sosfilt forward, then time-reversed).
    y = sig.sosfilt(sos, u + np.convolve(taps[:, 2], e)[:N + lead])
    again = sig.sosfilt(sos, y[::-1])[::-1]
    assert np.max(np.abs(again - want)) <= 1e-10 * np.max(np.abs(want))


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_export_c_header_compiles_and_matches(design, tmp_path):
    from liftedilc.scenario.build import build_model
    from liftedilc.scenario.claims import law_scenario

    assert main(["export", str(design), "--format", "c", "--out", str(tmp_path / "c"),
                 "--quiet"]) == 0
    filt = json.loads((design / "filter.json").read_text())
    N, lead = filt["law"]["N"], filt["law"]["lead"]
    rng = np.random.default_rng(1)
    u, e = rng.standard_normal(N + lead), rng.standard_normal(N)
    (tmp_path / "c" / "in.txt").write_text(" ".join(repr(float(v)) for v in [*u, *e]))
    (tmp_path / "c" / "main.c").write_text("""#include <stdio.h>
#include "liftedilc_law.h"
int main(void) {
    static double u[LIFTEDILC_NIN], e[LIFTEDILC_N], out[LIFTEDILC_NIN];
    FILE *f = fopen("in.txt", "r");
    for (int i = 0; i < LIFTEDILC_NIN; ++i) if (fscanf(f, "%lf", &u[i]) != 1) return 2;
    for (int i = 0; i < LIFTEDILC_N; ++i) if (fscanf(f, "%lf", &e[i]) != 1) return 2;
    liftedilc_update(u, e, out);
    for (int i = 0; i < LIFTEDILC_NIN; ++i) printf("%.17g\\n", out[i]);
    return 0;
}
""")
    subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Werror", "-o", "law", "main.c"],
                   cwd=tmp_path / "c", check=True)
    res = subprocess.run(["./law"], cwd=tmp_path / "c", check=True, capture_output=True,
                         text=True)
    got = np.array([float(x) for x in res.stdout.split()])
    want = np.asarray(build_model(law_scenario(filt, "filter.json")).law.update(u, e))
    assert got.shape == want.shape
    assert np.max(np.abs(got - want)) <= 1e-10 * np.max(np.abs(want))


def test_export_refuses_a_forged_folder(design, tmp_path, capsys):
    forged = tmp_path / "f"
    shutil.copytree(design, forged)
    doc = json.loads((forged / "robust-check.json").read_text())
    doc2 = copy.deepcopy(doc)
    doc2["upper"] = 0.1
    doc2["claim_sha256"] = claim_hash(doc2)
    (forged / "robust-check.json").write_text(json.dumps(doc2))
    assert main(["export", str(forged), "--format", "csv", "--out", str(tmp_path / "x"),
                 "--quiet"]) == 1
    assert not (tmp_path / "x").exists()


def test_verify_certify_folder_with_its_frequency_check(tmp_path, capsys):
    """certify's robust-check.json is a claim too: recomputed from its embedded scenario."""
    out = tmp_path / "c"
    main(["certify", str(BEAM), "--out", str(out), "--quiet"])
    capsys.readouterr()
    assert main(["verify", str(out)]) == 0, capsys.readouterr().out
    capsys.readouterr()
    tampered = {
        "upper lowered": _edit_json("robust-check.json", _set(["upper"], lambda v: v * 0.9)),
        "law kp in the stored scenario": _edit_json(
            "robust-check.json", _set(["scenario", "tables", "law", "taps"],
                                      lambda t: [t[0] * 1.1])),
        "binds another certificate": _edit_json(
            "robust-check.json", _set(["binds", "certificate.json"], lambda v: "0" * 64)),
    }
    for name, tamper in tampered.items():
        folder = tmp_path / name.replace(" ", "_")
        shutil.copytree(out, folder)
        tamper(folder)
        assert main(["verify", str(folder)]) == 1, name
        assert "does NOT verify" in capsys.readouterr().out


def test_verify_folder_names_a_result_file_it_cannot_recheck(design, tmp_path, capsys):
    """A JSON result without a claim schema (nothing regenerates it) is not verified."""
    folder = tmp_path / "d"
    shutil.copytree(design, folder)
    (folder / "robust.json").write_text(json.dumps({"holds": True, "upper": 0.5}))
    assert main(["verify", str(folder)]) == 1
    out = capsys.readouterr().out
    assert "robust.json" in out and "no claim schema" in out


def test_synthesize_prints_every_candidate(design):
    """The summary table lists every trade-off candidate of filter.json and the chosen one."""
    from liftedilc.cli import tradeoff_lines

    filt = json.loads((design / "filter.json").read_text())
    lines = tradeoff_lines([design / "filter.json"])
    rows = lines[2:]
    assert len(rows) == len(filt["tradeoff"]) >= 2
    chosen = [r for r in rows if r.endswith("<- chosen")]
    assert len(chosen) == 1 and chosen[0].split()[0] == f"{filt['Q']['cutoff_hz']:g}"
