"""The bearing's ``liftedilc synthesize examples/scenario.toml``: per-step times, before/after.

Runs ``synthesize_scenario_file`` on the example scenario in a fresh interpreter for each
source tree given (``--baseline DIR``: an older checkout's root, e.g. made with ``git archive
COMMIT | tar -x -C DIR``; the current tree always), ``--repeat`` times each, alternating the
trees so that a change of machine load hits both alike. A step's time is the wall time from
its progress line to the next one (the steps are the command's own progress lines, grouped
below), so the table adds up to the command's total. The CPU time of the process per
step is printed too: on a loaded machine it moves less than the wall time. The worker
processes' CPU (the proofs forked while the caller goes on) is counted once, in the total
("CPU with workers"), not per step. Both trees run with one BLAS thread per process, as
the ``liftedilc`` command does.

Printed per tree: the per-step times (median over the repeats), the total, and the design
(Q cutoff, taps, robust bound, nominal ||T_u||_2 bound) of the first run; then, per step,
the ratio baseline / current, and the largest relative difference of the taps and of the
two bounds between the trees (the design and claims must be the same).

Run: ``python benchmarks/bench_synthesize_bearing.py [--baseline DIR] [--repeat 2]``.
Numbers depend on the machine's load (a shared 2-core machine here): compare trees in the
same run only.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Progress-line prefixes -> step names (first match wins; the rest is "other").
STEPS = [("reading", "read scenario"),
         ("uncertainty: the continuous box", "box proof"),
         ("uncertainty:", "members"),
         ("synthesizing:", "setup"),
         ("dense screen", "dense screen"),
         ("candidate", None),              # split below: SOCP / rigorous / window
         ("flexible mode", "mode proof"),
         ("certifying T_u", "nominal certificate"),
         ("noise:", "noise"),
         ("tracking:", "tracking"),
         ("comparison:", "comparison"),
         ("compensation gain:", "compensation"),
         ("claim files", "claim files"),
         ("writing", "write")]


def _step(msg: str) -> str:
    for prefix, name in STEPS:
        if msg.startswith(prefix):
            if name is not None:
                return name
            if "SOCP round" in msg:
                return "SOCPs"
            if "rigorous robust check" in msg:
                return "rigorous check"
            if "finite-window" in msg:
                return "window certificates"
            return "candidate other"
    return "other"


def _inner(scenario: str) -> None:
    """One run in this interpreter: print a JSON line of step times and the design."""
    import time

    from liftedilc.apps.amb.synthesize import synthesize_scenario_file

    events = []

    def progress(msg: str) -> None:
        events.append((time.perf_counter(), time.process_time(), msg))

    import resource

    def children() -> float:
        r = resource.getrusage(resource.RUSAGE_CHILDREN)
        return r.ru_utime + r.ru_stime

    with tempfile.TemporaryDirectory() as out:
        t0, c0, k0 = time.perf_counter(), time.process_time(), children()
        synthesize_scenario_file(scenario, Path(out) / "o", progress=progress)
        t1, c1, k1 = time.perf_counter(), time.process_time(), children()
        rec = json.loads((Path(out) / "o" / "filter.json").read_text())
    steps: dict[str, float] = {}
    cpu: dict[str, float] = {}
    for (ta, ca, msg), (tb, cb, _) in zip(events, events[1:] + [(t1, c1, "")], strict=True):
        steps[_step(msg)] = steps.get(_step(msg), 0.0) + tb - ta
        cpu[_step(msg)] = cpu.get(_step(msg), 0.0) + cb - ca
    print(json.dumps({"steps": steps, "cpu": cpu, "total": t1 - t0, "cpu_total": c1 - c0,
                      "cpu_workers": c1 - c0 + k1 - k0,
                      "taps": rec["taps"],
                      "cutoff": rec["Q"]["cutoff_hz"],
                      "robust": rec["robust"]["upper"],
                      "nominal": rec["certificate"]["upper"]}))


def _run(tree: Path, scenario: str) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1",
           "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    res = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--inner", scenario],
                         env=env, cwd=tree, capture_output=True, text=True)
    if res.returncode:
        raise RuntimeError(f"the run in {tree} failed:\n{res.stderr[-3000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def _median(xs: list[float]) -> float:
    xs = sorted(xs)
    n = len(xs)
    return xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def _rel(a, b) -> float:
    import numpy as np
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def _table(title: str, runs: dict, names: list, field: str, total: str, repeat: int) -> None:
    keys = sorted({k for n in names for o in runs[n] for k in o[field]},
                  key=lambda k: -_median([o[field].get(k, 0.0) for o in runs[names[-1]]]))
    med = {n: {k: _median([o[field].get(k, 0.0) for o in runs[n]]) for k in keys}
           for n in names}
    tot = {n: _median([o[total] for o in runs[n]]) for n in names}
    print(f"\n{title} per step, median of {repeat} (s):")
    print(f"  {'step':<22}" + "".join(f"{n:>10}" for n in names)
          + ("     ratio" if len(names) == 2 else ""))
    for k in keys + ["TOTAL"]:
        vals = [tot[n] if k == "TOTAL" else med[n][k] for n in names]
        ratio = f"{vals[0] / vals[1]:>10.2f}" if len(names) == 2 and vals[1] > 0 else ""
        print(f"  {k:<22}" + "".join(f"{v:>10.2f}" for v in vals) + ratio)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", help="root of an older source tree to compare with")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--scenario", default=str(ROOT / "examples" / "scenario.toml"))
    ap.add_argument("--inner", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.inner:
        _inner(args.inner)
        return
    trees = ([("baseline", Path(args.baseline).resolve())] if args.baseline else []) \
        + [("current", ROOT)]
    runs: dict[str, list[dict]] = {name: [] for name, _ in trees}
    for r in range(args.repeat):
        for name, tree in trees:
            out = _run(tree, args.scenario)
            runs[name].append(out)
            print(f"run {r + 1} {name}: {out['total']:.1f} s", flush=True)
    names = [n for n, _ in trees]
    for title, field, total in (("wall time", "steps", "total"),
                                ("CPU time of the process", "cpu", "cpu_total")):
        _table(title, runs, names, field, total, args.repeat)
    print("  CPU with workers      " + "".join(
        f"{_median([o.get('cpu_workers', o['cpu_total']) for o in runs[n]]):>10.2f}"
        for n in names))
    for n in names:
        o = runs[n][0]
        print(f"{n}: {len(o['taps'])} taps, robust bound {o['robust']:.9g}, "
              f"nominal ||T_u||_2 <= {o['nominal']:.9g}")
    if len(names) == 2:
        a, b = runs[names[0]][0], runs[names[1]][0]
        print(f"current vs baseline: taps rel. diff {_rel(b['taps'], a['taps']):.3g}, "
              f"robust bound rel. diff {_rel(b['robust'], a['robust']):.3g}, "
              f"nominal bound rel. diff {_rel(b['nominal'], a['nominal']):.3g}")


if __name__ == "__main__":
    main()
