"""Compare two output folders of ``liftedilc synthesize`` number by number (timings aside).

Prints the largest relative difference of the taps, the robust bound, the nominal
certificate's bounds and the finite-window bounds, then every number of ``filter.json``,
``robust.json`` and ``compensation.json`` that differs by more than ``--rtol`` (default
1e-12), skipping timings, solver records, hashes and bindings.

Run: ``python benchmarks/compare_synthesize_outputs.py BEFORE_DIR AFTER_DIR``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

SKIP = {"timings", "solver", "claim_sha256", "binds", "source", "wall_time", "seconds"}


def _diff(x, y, rtol: float, path: str = "") -> list[str]:
    if isinstance(x, dict) and isinstance(y, dict):
        out = []
        for k in sorted(set(x) | set(y)):
            if k in SKIP:
                continue
            if k not in x or k not in y:
                out.append(f"{path}/{k}: only in one file")
            else:
                out += _diff(x[k], y[k], rtol, f"{path}/{k}")
        return out
    if isinstance(x, list) and isinstance(y, list):
        if len(x) != len(y):
            return [f"{path}: lengths {len(x)} and {len(y)}"]
        return [d for i, (u, v) in enumerate(zip(x, y, strict=True))
                for d in _diff(u, v, rtol, f"{path}[{i}]")]
    if isinstance(x, float) and isinstance(y, float):
        if x != y and abs(x - y) > rtol * max(abs(x), abs(y)):
            return [f"{path}: {x!r} vs {y!r}"]
        return []
    return [] if x == y else [f"{path}: {str(x)[:60]} vs {str(y)[:60]}"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--rtol", type=float, default=1e-12)
    args = ap.parse_args()
    a = json.loads((Path(args.before) / "filter.json").read_text())
    b = json.loads((Path(args.after) / "filter.json").read_text())
    ta, tb = np.asarray(a["taps"]), np.asarray(b["taps"])
    print(f"taps: max relative difference {np.max(np.abs(ta - tb)) / np.max(np.abs(ta)):.3g}")
    print(f"robust bound: before {a['robust']['upper']!r}, after {b['robust']['upper']!r}")
    for key in ("upper", "lower"):
        print(f"nominal ||T_u||_2 {key}: before {a['certificate'][key]!r}, after "
              f"{b['certificate'][key]!r}")
    for ca, cb in zip(a["window"]["certificates"], b["window"]["certificates"], strict=True):
        print(f"window {ca['member']}: before {ca['upper']!r}, after {cb['upper']!r}")
    for name in ("filter.json", "robust.json", "compensation.json"):
        fa, fb = Path(args.before) / name, Path(args.after) / name
        if not (fa.exists() and fb.exists()):
            continue
        d = _diff(json.loads(fa.read_text()), json.loads(fb.read_text()), args.rtol)
        print(f"{name}: {len(d)} number(s) differ beyond {args.rtol:g} relative")
        for line in d[:20]:
            print("  " + line)


if __name__ == "__main__":
    main()
