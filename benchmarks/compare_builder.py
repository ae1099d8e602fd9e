"""Before/after record of the one scenario builder (issue 17, item 1): numbers only.

Runs ``liftedilc certify`` (the command, in a subprocess) on every *generic* example
scenario file ``examples/*.toml`` (``scenario.schema.scenario_kind``; the bearing's
``examples/scenario.toml`` family is left out) and keeps the printed verdict lines and
every number of the JSON files it writes (certificate brackets, singular values, witness
vectors, robust checks; timings, dates, hashes and versions dropped). It also builds a set
of small inline scenarios in-process (every law type, SISO and MIMO, with and without a
``[loop]``, an impulse response) and keeps each dense trial map (its SHA-256 and
``||T||_2``), the reference, the certificate's bracket and the frequency check's bound.

Run ``python benchmarks/compare_builder.py --save before.json`` before a change and
``python benchmarks/compare_builder.py --compare before.json`` after: prints, per case,
whether the dense trial map is the same to the bit and the largest relative difference
of its numbers, then the largest over all cases.
"""

from __future__ import annotations

import argparse
import base64
import glob
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
#: JSON keys whose values change from run to run (not results).
VOLATILE = {"created", "timings", "versions", "certificate_sha256", "claim_sha256",
            "binds", "sha256", "source", "scenario", "file", "path", "notes"}


def _numbers(obj, prefix="") -> dict:
    """Every number of a JSON document, by its path (ndarrays decoded)."""
    out = {}
    if isinstance(obj, dict):
        if obj.get("__ndarray__") == "base64":
            a = np.frombuffer(base64.b64decode(obj["data"]), dtype=obj["dtype"])
            return {prefix: a.astype(complex).tolist() if np.iscomplexobj(a)
                    else a.astype(float).tolist()}
        if "__float__" in obj:
            return {prefix: float(obj["__float__"])}
        for k, v in obj.items():
            if k not in VOLATILE:
                out.update(_numbers(v, f"{prefix}/{k}"))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out.update(_numbers(v, f"{prefix}[{i}]"))
    elif isinstance(obj, bool) or isinstance(obj, str):
        out[prefix] = obj
    elif isinstance(obj, (int, float)):
        out[prefix] = float(obj)
    return out


def _cli_case(path: str) -> dict:
    """``liftedilc certify PATH``: the printed verdict lines and the JSON files' numbers."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
        run = subprocess.run([sys.executable, "-m", "liftedilc", "certify", path, "--out",
                              tmp + "/out"], capture_output=True, text=True, cwd=ROOT,
                             env=env, check=False)
        lines = [ln for ln in run.stdout.splitlines()
                 if not ln.startswith(("wrote ", "  /")) and tmp not in ln]
        files = {}
        for f in sorted(Path(tmp, "out").glob("*.json")):
            files[f.name] = _numbers(json.loads(f.read_text()))
    return {"exit": run.returncode, "printed": lines, "files": files}


def _siso(law, **extra) -> dict:
    sc = {"plant": {"num": [0.2], "den": [1.0, -0.8], "dt": 0.01}, "law": law,
          "trial": {"N": 60, "dt": 0.01}}
    sc.update(extra)
    return sc


def _inline_cases() -> dict:
    """Small scenarios: every law type, SISO and MIMO, loops, an impulse response."""
    lag = {"num": [1.0], "den": [0.05, 1.0]}              # continuous: ZOH at dt
    mass = {"num": [1.0], "den": [1.0, 0.0, -100.0]}      # unstable: needs the loop
    pd_loop = {"num": [200.0, 8000.0], "den": [0.002, 1.0]}
    q = {"type": "q-filtered", "taps": [0.5, 0.1], "lead": 1, "q_cutoff": 8.0,
         "q_order": 2}
    I2 = [[1.0, 0.0], [0.0, 1.0]]
    A2 = [[0.8, 0.1], [0.0, 0.7]]
    mimo = {"A": A2, "B": I2, "C": [[1.0, 0.3], [0.2, 1.0]], "dt": 0.01}
    mimo_c = {"A": [[0.0, 1.0], [-400.0, -20.0]], "B": [[0.0, 0.0], [1.0, 0.5]],
              "C": [[1.0, 0.0], [0.0, 1.0]]}
    return {
        "siso-p": _siso({"type": "p", "kp": 0.5, "lead": 1},
                        uncertainty={"delay": 1}),
        "siso-pd": _siso({"type": "pd", "kp": 0.4, "kd": 0.002, "lead": 1},
                         reference={"type": "harmonic", "amplitude": 2.0, "frequency": 3.0}),
        "siso-fir": _siso({"type": "fir", "taps": [0.3, 0.6, 0.2], "lead": 1}),
        "siso-ci": _siso({"type": "current-iteration", "P": 0.5, "Q": 0.8}),
        "siso-no": _siso({"type": "norm-optimal", "we": 1.0, "wdu": 0.01}),
        "siso-no-wu": _siso({"type": "norm-optimal", "we": 1.0, "wdu": 0.01, "wu": 0.1}),
        "siso-q": _siso(dict(q, zero_phase=True), uncertainty={"delay": 1}),
        "siso-q-notch": _siso(dict(q, q_notches=[[20.0, 2.0]])),
        "siso-ct-lag": {"plant": lag, "law": {"type": "p", "kp": 2.0, "lead": 1},
                        "trial": {"N": 80, "dt": 0.005},
                        "reference": {"type": "step", "amplitude": 1.5, "start": 0.05}},
        "siso-loop-tf": {"plant": mass, "loop": pd_loop, "law": dict(q, zero_phase=True),
                         "trial": {"N": 120, "dt": 0.002}},
        "siso-loop-zpk": {"plant": {"zeros": [], "poles": [[10.0, 0.0], [-10.0, 0.0]],
                                    "gain": 1.0},
                          "loop": {"zeros": [[-40.0, 0.0]], "poles": [[-500.0, 0.0]],
                                   "gain": 100000.0},
                          "law": {"type": "p", "kp": 0.5, "lead": 1},
                          "trial": {"N": 100, "dt": 0.002}},
        "siso-loop-ss": {"plant": {"A": [[0.0, 1.0], [100.0, 0.0]], "B": [[0.0], [1.0]],
                                   "C": [[1.0, 0.0]]},
                         "loop": {"num": [200.0, 8000.0], "den": [0.002, 1.0]},
                         "law": {"type": "fir", "taps": [0.4, 0.3], "lead": 1},
                         "trial": {"N": 90, "dt": 0.002}},
        "mimo-p": {"plant": mimo, "law": {"type": "p", "kp": [[0.5, 0.0], [0.0, 0.4]],
                                          "lead": 1},
                   "trial": {"N": 30, "dt": 0.01}, "uncertainty": {"delay": 1},
                   "reference": {"type": "step", "amplitude": [1.0, 2.0]}},
        "mimo-pd": {"plant": mimo, "law": {"type": "pd", "kp": 0.4, "kd": 0.001, "lead": 1},
                    "trial": {"N": 30, "dt": 0.01}},
        "mimo-fir": {"plant": mimo, "law": {"type": "fir", "taps": [I2, [[0.2, 0.0],
                                                                         [0.0, 0.2]]],
                                            "lead": 1}, "trial": {"N": 30, "dt": 0.01}},
        "mimo-ci": {"plant": mimo, "law": {"type": "current-iteration", "Q": 0.3},
                    "trial": {"N": 30, "dt": 0.01}},
        "mimo-no": {"plant": mimo, "law": {"type": "norm-optimal", "wdu": 0.01, "wu": 0.05},
                    "trial": {"N": 30, "dt": 0.01},
                    "reference": {"type": "harmonic", "amplitude": [1.0, 0.5],
                                  "frequency": [2.0, 3.0]}},
        "mimo-loop": {"plant": mimo_c, "loop": {"A": [[-100.0]], "B": [[1.0, 1.0]],
                                                "C": [[50.0], [0.0]],
                                                "D": [[300.0, 0.0], [0.0, 300.0]]},
                      "law": {"type": "p", "kp": 0.5, "lead": 1},
                      "trial": {"N": 40, "dt": 0.005}},
        "mimo-tf": {"plant": {"num": [[[1.0], [0.2]], [[0.0], [2.0]]],
                              "den": [[[1.0, -0.5], [1.0, -0.3]], [[1.0], [1.0, -0.6]]],
                              "dt": 0.01},
                    "law": {"type": "p", "kp": [[0.5, -0.05], [0.0, 0.25]], "lead": 1},
                    "trial": {"N": 25, "dt": 0.01}},
    }


def _impulse_case(tmp: Path) -> dict:
    h = 0.2 * 0.8 ** np.arange(80)
    h = np.concatenate([[0.0], h])
    np.savetxt(tmp / "impulse.csv", np.column_stack([0.01 * np.arange(h.size), h]),
               delimiter=",", header="time [s], h", comments="")
    return {"plant": {"impulse": str(tmp / "impulse.csv")},
            "law": {"type": "p", "kp": 0.5, "lead": 1}, "trial": {"N": 60, "dt": 0.01}}


def _model_numbers(sc, keep_T: bool = True) -> dict:
    from liftedilc.operators import as_operator
    from liftedilc.scenario.build import (
        build_model,
        certify_model,
        delay_certificates,
        frequency_check,
    )

    model = build_model(sc)
    T = as_operator(model.T).to_dense()
    cert = certify_model(model)
    out = {"T_sha256": hashlib.sha256(np.ascontiguousarray(T).tobytes()).hexdigest(),
           "T": T.ravel().tolist() if keep_T else None, "norm2": float(np.linalg.norm(T, 2)),
           "reference": np.asarray(model.reference, float).tolist(),
           "shift": model.shift, "space": model.space, "law": model.law.name,
           "verdict": cert.verdict, "upper": cert.upper, "lower": cert.norm["lower"],
           "delays": {str(d): [c.verdict, c.upper] for d, c in
                      delay_certificates(model).items()}}
    check, why = frequency_check(model)
    out["frequency_check"] = why if check is None else float(check.upper)
    return out


def _inline_case(raw: dict) -> dict:
    from liftedilc.scenario.schema import parse_generic

    return _model_numbers(parse_generic(raw))


def _file_model(path: str) -> dict:
    from liftedilc.scenario.schema import load_generic

    return _model_numbers(load_generic(ROOT / path), keep_T=False)   # large: hash only


def record() -> dict:
    from liftedilc.scenario.schema import scenario_kind

    out = {}
    for path in sorted(glob.glob(str(ROOT / "examples" / "*.toml"))):
        rel = str(Path(path).relative_to(ROOT))
        if scenario_kind(path) != "generic":
            continue
        print(f"certify {rel}", flush=True)
        out[f"cli {rel}"] = _cli_case(rel)
        out[f"model {rel}"] = _file_model(rel)
    for name, raw in _inline_cases().items():
        print(f"inline {name}", flush=True)
        out[f"inline {name}"] = _inline_case(raw)
    with tempfile.TemporaryDirectory() as tmp:
        out["inline siso-impulse"] = _inline_case(_impulse_case(Path(tmp)))
    return out


def _flat(obj, prefix=""):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _flat(v, f"{prefix}/{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _flat(v, f"{prefix}[{i}]")
    else:
        yield prefix, obj


def _difference(a, b) -> tuple[float, list[str]]:
    """Largest relative difference of the numbers (scaled by each array's largest entry),
    where it is, and the non-numbers that differ (a certificate's stored realization is
    reported apart: its state basis is not a result)."""
    fa, fb = dict(_flat(a)), dict(_flat(b))
    other = sorted(set(fa) ^ set(fb))
    worst, where, representation = 0.0, "", 0.0
    scale: dict[str, float] = {}
    for k, v in fa.items():
        if isinstance(v, float):
            root = k.split("[")[0]
            scale[root] = max(scale.get(root, 0.0), abs(v))
    # A singular vector is defined up to its sign: the witness vectors are compared with
    # the sign that fits best.
    flip = {}
    for k in set(fa) & set(fb):
        root = k.split("[")[0]
        if root.endswith("/vector") and isinstance(fa[k], float):
            flip[root] = flip.get(root, 0.0) + fa[k] * fb[k]
    for k in set(fa) & set(fb):
        x, y = fa[k], fb[k]
        if flip.get(k.split("[")[0], 0.0) < 0:
            y = -y
        if isinstance(x, float) and isinstance(y, float):
            if np.isnan(x) and np.isnan(y):
                continue
            s = scale.get(k.split("[")[0], 0.0) or 1.0
            d = abs(x - y) / s if np.isfinite(x) and np.isfinite(y) else (
                0.0 if x == y else np.inf)
            if "/operator/" in k:
                # The stored realization of the map (state coordinates), not a result.
                representation = max(representation, d)
            elif d > worst:
                worst, where = d, k
        elif x != y:
            other.append(f"{k}: {x!r} -> {y!r}")
    if worst:
        other.insert(0, f"largest at {where}")
    if representation:
        other.insert(0, f"the stored realization differs (largest relative difference "
                        f"{representation:.3e}; another state basis, not a result)")
    return worst, other


def compare(before: dict, after: dict) -> float:
    worst = 0.0
    for name in sorted(set(before) | set(after)):
        if name not in before or name not in after:
            print(f"{name}: only {'before' if name in before else 'after'}")
            worst = np.inf
            continue
        d, other = _difference(before[name], after[name])
        same = ""
        if "T_sha256" in before[name]:
            same = (" dense T bit for bit" if before[name]["T_sha256"]
                    == after[name]["T_sha256"] else " dense T differs")
        print(f"{name}: largest relative difference {d:.3e}{same}")
        for line in other[:8]:
            print(f"    {line}")
        worst = max(worst, d)
    print(f"largest relative difference over all cases: {worst:.3e}")
    return worst


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--save", help="write the record to this JSON file")
    ap.add_argument("--compare", help="compare with a record written by --save")
    args = ap.parse_args(argv)
    rec = record()
    if args.save:
        Path(args.save).write_text(json.dumps(rec))
        print(f"saved {len(rec)} cases to {args.save}")
    if args.compare:
        compare(json.loads(Path(args.compare).read_text()), rec)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
