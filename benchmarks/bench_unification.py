"""Before/after record of the SISO-as-1x1 unification (issue 17): numbers and timings.

Records, on fixed cases, the lifted columns / Markov parameters of a few plants (a lag, a
zeta = 0.01 resonance, the open-loop bearing's current-to-position channel, a 2 x 2
plant), ``certify`` brackets of causal and two-sided SISO maps and of a block map, the
rigorous sup bounds (SISO polynomial and matrix symbol), a learning-filter synthesis, and
matvec timings; each SISO matvec is timed against the dense product in the same run.

Run: ``python benchmarks/bench_unification.py --save before.npz`` before a change and
``python benchmarks/bench_unification.py --compare before.npz`` after: prints the largest
relative difference per case and the timing ratios.
"""

from __future__ import annotations

import argparse
import time

import control as ct
import numpy as np

from liftedilc import CausalToeplitz, FIRLaw, lift
from liftedilc.certification import certify, polynomial_sup_bound, sup_bound
from liftedilc.certification.blocks import matrix_symbol_bound
from liftedilc.operators.statespace import realization


def _plants():
    wn = 2 * np.pi * 50
    return {
        "lag": (ct.tf([1.0], [0.01, 1.0]), 1e-3),
        "resonance": (ct.tf([wn**2], [1, 2 * 0.01 * wn, wn**2]), 1e-3),
        "mimo2": (ct.ss(np.diag([-50.0, -80.0]), np.eye(2), [[1.0, 0.4], [0.2, 1.0]],
                        np.zeros((2, 2))), 1e-3),
    }


def _amb():
    from liftedilc.apps.amb import amb_linear_model
    return amb_linear_model()


def _timeit(f, reps=5):
    best = np.inf
    for _ in range(reps):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return best


def record() -> tuple[dict, dict]:
    vals, times = {}, {}
    for name, (sys, dt) in _plants().items():
        t = time.perf_counter()
        G = lift(sys, 2000, dt=dt)
        times[f"lift_{name}"] = time.perf_counter() - t
        vals[f"lift_{name}"] = np.asarray(G.to_dense()[:, :G.blocks[1]]).ravel() \
            if name == "mimo2" else np.asarray(G.column)
        vals[f"markov_{name}"] = np.asarray(G.realization.markov(300), dtype=float).ravel()
    G = lift(_amb(), 300, dt=1e-4, input_indices=0, output_indices=0)
    vals["lift_amb"] = np.asarray(G.column)
    vals["markov_amb"] = np.asarray(G.realization.markov(100)).ravel()
    # certify: causal SISO maps
    N = 1000
    Gl = lift(ct.tf([1.0], [0.01, 1.0]), N, dt=1e-3)
    b = 0.9
    Q = CausalToeplitz((1 - b) * b ** np.arange(N),
                       realization=realization(b, 1.0, (1 - b) * b, 1 - b))
    T1 = Q @ (CausalToeplitz.identity(N) - Gl.as_causal())
    wn = 2 * np.pi * 50
    Nr = 20000
    Gr = lift(ct.tf([wn**2], [1, 2 * 0.01 * wn, wn**2]), Nr, dt=1e-3).as_causal()
    Qr = CausalToeplitz((1 - b) * b ** np.arange(Nr),
                        realization=realization(b, 1.0, (1 - b) * b, 1 - b))
    T2 = Qr @ (CausalToeplitz.identity(Nr) - 0.1 * Gr)
    lead = 20
    Ge = lift(ct.tf([1.0], [0.01, 1.0]), N + lead, dt=1e-3).as_causal()
    k = np.arange(-lead, lead + 1)
    taps = np.exp(-((k - 2) ** 2) / 20.0)
    taps *= 1.5 / taps.sum()
    T3 = FIRLaw(taps, lead=lead, N=N).trial_maps(Ge).error
    for name, T, kw in (("causal_lag", T1, {}), ("causal_resonant", T2, {"dense": False}),
                        ("two_sided", T3, {"dense": False})):
        t = time.perf_counter()
        c = certify(T, **kw)
        times[f"certify_{name}"] = time.perf_counter() - t
        vals[f"certify_{name}"] = np.array([c.lower, c.upper])
    t = time.perf_counter()
    s = sup_bound(T2)
    times["sup_bound_resonant"] = time.perf_counter() - t
    vals["sup_bound_resonant"] = np.array([s.upper])
    col = np.asarray(T2.column[:4000])
    t = time.perf_counter()
    vals["poly_sup_resonant"] = np.array([polynomial_sup_bound(col).upper])
    times["poly_sup_resonant"] = time.perf_counter() - t
    # MIMO certify (block map with a realization)
    from liftedilc.operators import CausalBlockToeplitz
    from liftedilc.operators.blockstatespace import BlockRealization
    sys2, dt2 = _plants()["mimo2"]
    Gm = lift(sys2, 1000, dt=dt2)
    L0 = 0.5 * np.linalg.inv(Gm.markov[0])
    static = BlockRealization(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), L0)
    L = CausalBlockToeplitz(np.concatenate([L0[None], np.zeros((999, 2, 2))]),
                            realization=static)
    Tm = CausalBlockToeplitz.identity(1000, 2) - Gm @ L
    t = time.perf_counter()
    c = certify(Tm)
    times["certify_mimo"] = time.perf_counter() - t
    vals["certify_mimo"] = np.array([c.lower, c.upper])
    t = time.perf_counter()
    vals["matrix_sup_mimo"] = np.array([matrix_symbol_bound(np.asarray(Tm.markov)).upper])
    times["matrix_sup_mimo"] = time.perf_counter() - t
    # synthesis (SISO)
    from liftedilc.synthesis import synthesize_learning_filter
    t = time.perf_counter()
    d = synthesize_learning_filter(ct.tf([1.0], [0.01, 1.0]), 8, 2, dt=1e-3, grid=200)
    times["synthesize_siso"] = time.perf_counter() - t
    vals["synthesize_siso_taps"] = np.asarray(d.taps)
    vals["synthesize_siso_obj"] = np.array([d.objective])
    # matvec timings (SISO against dense)
    for n in (2000, 100000):
        x = np.random.default_rng(0).standard_normal(n)
        Gn = lift(ct.tf([1.0], [0.01, 1.0]), n, dt=1e-3)
        vals[f"matvec_{n}"] = Gn.matvec(x)[:50]
        times[f"matvec_siso_{n}"] = _timeit(lambda G=Gn, v=x: G.matvec(v))
        times[f"rmatvec_siso_{n}"] = _timeit(lambda G=Gn, v=x: G.rmatvec(v))
        if n <= 2000:
            D = Gn.to_dense()
            times[f"matvec_dense_{n}"] = _timeit(lambda A=D, v=x: A @ v)
    xm = np.random.default_rng(1).standard_normal(2000)
    vals["matvec_mimo"] = Gm.matvec(xm)[:50]
    times["matvec_mimo_1000x2"] = _timeit(lambda: Gm.matvec(xm))
    return vals, times


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--save")
    ap.add_argument("--compare")
    args = ap.parse_args()
    vals, times = record()
    if args.save:
        np.savez(args.save, **{f"v_{k}": v for k, v in vals.items()},
                 **{f"t_{k}": np.array(v) for k, v in times.items()})
    if args.compare:
        old = np.load(args.compare)
        worst = 0.0
        for k, v in vals.items():
            o = old[f"v_{k}"]
            if o.shape != v.shape:
                print(f"{k:28s} SHAPE {o.shape} -> {v.shape}")
                continue
            d = float(np.max(np.abs(o - v)) / max(np.max(np.abs(o)), 1e-300))
            worst = max(worst, d)
            print(f"{k:28s} max rel diff {d:.3e}")
        print(f"largest relative difference: {worst:.3e}")
        for k, t in times.items():
            o = float(old[f"t_{k}"]) if f"t_{k}" in old else float("nan")
            print(f"{k:28s} before {o * 1e3:10.3f} ms  after {t * 1e3:10.3f} ms  "
                  f"ratio {t / o:6.2f}")
    else:
        for k, t in times.items():
            print(f"{k:28s} {t * 1e3:10.3f} ms")
        n = 2000
        print(f"matvec SISO vs dense at N={n}: "
              f"{times[f'matvec_dense_{n}'] / times[f'matvec_siso_{n}']:.2f}x")


if __name__ == "__main__":
    main()
