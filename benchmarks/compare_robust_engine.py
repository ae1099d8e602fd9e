"""The robust condition's bounds on two code trees, same run: largest difference, time ratio.

Runs the same cases (robust conditions of stable and stabilized open-loop unstable plants
with delays, a weight system, a weight table, parametric members, a sensor-gain interval,
margins; per-cell factor bounds; the shipped bearing design's 72-member check when a
``filter.json`` is given) in one subprocess per tree (``PYTHONPATH`` set to the tree; old
and new alternately, three rounds, the best time of each case), then prints, per case, both
bounds, their relative difference (``new - old``; negative: the new bound is tighter) and
the time ratio ``new / old``.

Run: ``python benchmarks/compare_robust_engine.py OLD_TREE NEW_TREE [filter.json]``, e.g.
``python benchmarks/compare_robust_engine.py /work/main . out/filter.json``.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time


def _cases(filter_json: str | None) -> dict:
    import control as ct
    import numpy as np

    from liftedilc.robust import compute_margins, robust_condition
    from liftedilc.robust_factors import _cell_upper, factor
    from liftedilc.uncertainty import (
        InputDelay,
        MultiplicativeWeight,
        ParametricSet,
        SensorGain,
    )

    out = {}

    def run(name, fn, repeat=3):
        best = float("inf")
        for _ in range(repeat):         # best of 3: the factors are cached after the first
            t = time.perf_counter()
            v = fn()
            best = min(best, time.perf_counter() - t)
        out[name] = (v, best)

    zeta = ct.sample_system(ct.tf([0.09], [1, 0.006, 0.09]), 1.0, "zoh")
    stable = {"first order": ct.tf([0.5], [1, -0.5], 1.0), "resonance": zeta,
              "two poles": ct.tf([0.2, 0.1], [1, -1.2, 0.45], 1.0)}
    # Open-loop unstable (pole at 1.2), stabilized by unity feedback with gain 0.5.
    unst = ct.tf([0.5], [1, -1.2], 1.0)
    stable["stabilized unstable"] = ct.feedback(0.5 * unst, 1)
    L, Q = ([0.05, 0.3, 0.1], 1), ([0.25, 0.5, 0.25], 1)
    W = ct.tf([0.5, -0.4], [1, -0.2], 1.0)
    om = np.linspace(0, np.pi, 40)
    tab = MultiplicativeWeight((om, np.abs(W(np.exp(1j * om)))))
    for name, G in stable.items():
        run(f"{name}: nominal", lambda G=G: robust_condition(G, Q, L, margins=False).upper)
        run(f"{name}: delay 2 + weight", lambda G=G: robust_condition(
            G, Q, L, [InputDelay(2), MultiplicativeWeight(W)], margins=False).upper)
        run(f"{name}: table weight", lambda G=G: robust_condition(
            G, 1.0, ([0.3], 0), [tab], margins=False).upper)
        run(f"{name}: decide", lambda G=G: robust_condition(
            G, Q, L, [InputDelay(1)], margins=False, decide=True).upper)
        run(f"{name}: margins", lambda G=G: _margins(compute_margins(G, Q, L)))
        f = factor(G)
        M = 1 << max(12, int(np.ceil(np.log2(2 * f.c.size))))
        run(f"{name}: _cell_upper max", lambda f=f, M=M: float(np.max(
            _cell_upper(f, f.values(M), M))))
    G = stable["first order"]
    mem = ParametricSet((ct.tf([0.6], [1, -0.5], 1.0), ct.tf([0.4], [1, -0.45], 1.0)))
    run("parametric", lambda: robust_condition(G, 1.0, ([0.5], 0), [InputDelay(2), mem],
                                               margins=False).upper)
    P = ct.tf([0.1, 0.05], [1, -1.5, 0.7], 1.0)
    T = ct.feedback(2.0 * P, 1)
    run("sensor gain", lambda: robust_condition(
        T, 1.0, ([0.5, 0.4], 1), [SensorGain(0.8, 1.2, cells=8)], margins=False).upper)
    if filter_json:
        from liftedilc.apps.amb import robust as ar
        from liftedilc.synthesis.robust_design import zero_phase_butterworth

        rec = json.loads(open(filter_json).read())
        unc = ar.bearing_uncertainty(ar.bearing_members(), nominal=ar.bearing_loop())
        _, qf = zero_phase_butterworth(int(rec["Q"]["order"]), float(rec["Q"]["cutoff_hz"]),
                                       dt=ar.AMB_DT)
        plant = ar.bearing_loop().setpoint_to_x
        lf = (np.asarray(rec["taps"], float), int(rec["lead"]))
        for decide in (False, True):
            run(f"bearing 72 members, decide={decide}", lambda d=decide: robust_condition(
                plant, qf, lf, unc, dt=ar.AMB_DT, margins=False, decide=d).upper)
    return out


def _margins(m: dict) -> float:
    # Larger is looser, as for a bound: the nominal bound, minus the delay margin, plus the
    # inverse of the gain margin's top (bisected to 1e-4 relative).
    hi = (m["gain_margin"] or [0.0, 1.0])[1]
    return m["nominal_upper"] - m["delay_margin"] + 1.0 / hi


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        print(json.dumps(_cases(sys.argv[2] if len(sys.argv) > 2 else None)))
        return
    old, new = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    fj = sys.argv[3] if len(sys.argv) > 3 else None
    res: dict = {"old": {}, "new": {}}
    # Old and new alternately, three rounds, the best time of each case: a shared machine's
    # load moves both alike.
    for _ in range(3):
        for tag, tree in (("old", old), ("new", new)):
            env = dict(os.environ, PYTHONPATH=tree)
            cmd = [sys.executable, os.path.abspath(__file__), "--child"] + ([fj] if fj else [])
            got = json.loads(subprocess.run(cmd, env=env, cwd=tree, check=True,
                                            capture_output=True, text=True).stdout)
            for name, (v, t) in got.items():
                res[tag][name] = (v, min(t, res[tag].get(name, (v, math.inf))[1]))
    worst_rel, t_old, t_new = -1e300, 0.0, 0.0
    print(f"{'case':44s} {'old bound':>18s} {'new bound':>18s} {'rel (new-old)':>14s} "
          f"{'t new/old':>9s}")
    for name, (v_old, to) in res["old"].items():
        v_new, tn = res["new"][name]
        rel = (v_new - v_old) / abs(v_old)
        worst_rel = max(worst_rel, rel)
        t_old, t_new = t_old + to, t_new + tn
        print(f"{name:44s} {v_old:18.12g} {v_new:18.12g} {rel:14.3e} {tn / to:9.2f}")
    print(f"largest relative difference new - old: {worst_rel:.3e} (<= 0: never looser)")
    print(f"total time old {t_old:.2f} s, new {t_new:.2f} s, ratio new/old {t_new / t_old:.2f}")


if __name__ == "__main__":
    main()
