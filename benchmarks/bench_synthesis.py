"""Benchmark: learning-filter synthesis on the AMB physical preset (issue 5 targets).

1. Robust design over five closed-loop AMB plants (mass +-10 %, coil resistance +-20 %
   around the default preset, one inner controller designed for the nominal plant), 100
   taps (40 lead, 60 causal), 4096-point grid: target <= 20 s. Compared with solving the
   full-grid SOCP at once (the naive formulation).
2. Certification at N = 1e4 for the five design plants and a denser 5 x 5 check set
   (box corners included), compared with a dense SVD at N = 2000 (the dense cost grows
   like N^3: N = 1e4 would take ~125 times longer).

Numbers depend on load: OpenBLAS threads on a busy 2-core machine slow small dense
eigen/SVD problems by 40x or more; ``OPENBLAS_NUM_THREADS=1`` avoids that.
3. Lifted SDP at N = 50: target <= 15 s, with the growth over N = 20 .. 50.

Run: ``python benchmarks/bench_synthesis.py`` (``--quick`` skips the naive full SOCP).
"""

from __future__ import annotations

import argparse
import time
import warnings
from dataclasses import replace

import control as ct
import numpy as np

from liftedilc import inner_loop
from liftedilc.apps.amb import AMB_DEFAULT, amb_feedback, amb_linear_model
from liftedilc.errors import InaccurateSolutionWarning
from liftedilc.synthesis import (
    certify_design,
    design_trial_map,
    synthesize_learning_filter,
)

TS = 1e-5


def closed_loop(params, controller) -> ct.StateSpace:
    """Voltage added after the controller (ILC input w) to displacement y."""
    loop = inner_loop(amb_linear_model(params), controller, dt=TS)
    return loop.system[0, 1]


def plant_set(controller, masses, resistances):
    return [closed_loop(replace(AMB_DEFAULT, mass=AMB_DEFAULT.mass * fm,
                                resistance=AMB_DEFAULT.resistance * fr), controller)
            for fm in masses for fr in resistances]


def timed(fn, *args, **kw):
    t = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InaccurateSolutionWarning)
        out = fn(*args, **kw)
    return out, time.perf_counter() - t, [str(w.message)[:90] for w in caught]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the naive full-grid SOCP")
    args = ap.parse_args()

    controller = amb_feedback(AMB_DEFAULT, dt=TS)
    nominal = closed_loop(AMB_DEFAULT, controller)
    design = [nominal] + plant_set(controller, [0.9, 1.1], [1.0]) + \
        plant_set(controller, [1.0], [0.8, 1.2])
    check = plant_set(controller, np.linspace(0.9, 1.1, 5), np.linspace(0.8, 1.2, 5))

    print("== 1. robust SOCP: 5 plants, 100 taps (40 lead), 4096-point grid ==")
    d, t_exch, notes = timed(synthesize_learning_filter, design, 60, 40, grid=4096,
                             check_plants=check)
    s = d.solver
    print(f"exchange method: {t_exch:.2f} s wall (target <= 20 s); {s.rounds} solves, "
          f"{s.iterations} IPM iterations, solver {s.solve_time:.2f} s, cvxpy compile "
          f"{s.compile_time:.2f} s, final status {s.status}")
    per = np.array2string(d.per_plant, precision=4)
    print(f"  objective (recomputed, design grid) {d.objective:.6g}; gap to subset optimum "
          f"{d.objective - d.lower_bound:.2e}; per plant {per}")
    print(f"  off-grid (x{d.offgrid.factor}) worst {d.offgrid.worst:.6g} at w = "
          f"{d.offgrid.worst_omega:.4g} rad/sample; max |L| = {d.offgrid.gain_max:.3e}")
    print(f"  check set {d.plant_check.n_plants} plants: worst {d.plant_check.worst:.6g} "
          f"(plant {d.plant_check.worst_index})")
    for n in notes:
        print("  warning:", n)
    if not args.quick:
        full, t_full, notes = timed(synthesize_learning_filter, design, 60, 40, grid=4096,
                                    exchange=False)
        print(f"naive full-grid SOCP (20480 cones at once): {t_full:.2f} s wall, status "
              f"{full.solver.status}, objective {full.objective:.6g}; ratio full/exchange "
              f"{t_full / t_exch:.1f}x")
        for n in notes:
            print("  warning:", n)

    print("\n== 2. certification at N = 1e4 ==")
    cert, t_cert, _ = timed(certify_design, d, 10_000)
    print(f"5 design plants: {t_cert:.2f} s; verdict {cert.verdict}; bracket "
          f"[{cert.lower:.6g}, {cert.upper:.6g}]")
    c0 = cert.per_plant[0]
    print(f"  upper: {c0.norm['upper_method']}; lower: {c0.norm['lower_method']}")
    cchk, t_chk, _ = timed(certify_design, d, 10_000, plants=check)
    verdicts = [c.verdict for c in cchk.per_plant]
    print(f"{len(check)} check plants: {t_chk:.2f} s; verdict {cchk.verdict}; "
          f"{verdicts.count('monotonic')} monotonic; worst upper {cchk.upper:.6g}")
    t = time.perf_counter()
    T = design_trial_map(d, 2000).to_dense()
    sigma = np.linalg.norm(T, 2)
    t_dense = time.perf_counter() - t
    per_plant = t_cert / len(design)
    print(f"naive dense SVD at N = 2000 (one plant): {t_dense:.2f} s, sigma = {sigma:.6g}; "
          f"certificate at N = 1e4: {per_plant:.2f} s per plant; dense SVD at N = 1e4 would "
          f"take ~125x the N = 2000 time (N^3): ratio ~{125 * t_dense / per_plant:.0f}x")

    print("\n== 3. lifted SDP (10 lead + 20 causal taps, nominal plant) ==")
    for N in (20, 30, 40, 50):
        sdp, t_sdp, notes = timed(synthesize_learning_filter, nominal, 20, 10,
                                  method="lifted", N=N)
        socp_map = np.linalg.norm(design_trial_map(d, N, plant=nominal).to_dense(), 2)
        print(f"N = {N}: {t_sdp:.2f} s wall (solver {sdp.solver.solve_time:.2f} s, "
              f"{sdp.solver.iterations} it, {sdp.solver.status}); sigma_max {sdp.objective:.4g} "
              f"(solver claimed {sdp.solver_objective:.4g}); the robust SOCP filter's lifted "
              f"norm at this N: {socp_map:.4g}" + (" (target <= 15 s)" if N == 50 else ""))
        for n in notes:
            print("  warning:", n)


if __name__ == "__main__":
    main()
