"""Structured Toeplitz product and matvec against dense numpy, in the same run.

Run: ``python benchmarks/bench_toeplitz.py [--max-dense-product N]``. Prints, for each N,
the time of the structured operation, of the dense one (where the N x N matrices fit in
memory and time), their ratio, and the relative disagreement.

The operators are lifted from a stable third-order plant (and a first-order filter); the
matvec is timed both by FFT convolution and by the state-space recursion
(``method="recursion"``). Dense timings use numpy's BLAS on the same machine.
"""

from __future__ import annotations

import argparse
import time

import control as ct
import numpy as np

from liftedilc import lift


def _best(fn, repeat: int = 3) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10_000, 100_000])
    ap.add_argument("--max-dense", type=int, default=10_000,
                    help="largest N for dense matrices (8 N^2 bytes each)")
    ap.add_argument("--max-dense-product", type=int, default=4000,
                    help="largest N for the dense O(N^3) product")
    args = ap.parse_args()
    plant = ct.tf([2.0, 3.0], [1.0, 4.0, 5.0, 2.0])
    rng = np.random.default_rng(0)
    print(f"{'N':>8} {'operation':<22} {'structured [s]':>14} {'dense [s]':>11} "
          f"{'ratio':>9} {'rel. diff':>10}")
    for N in args.sizes:
        G = lift(plant, N, dt=1e-3)
        L = lift(ct.tf([1.0, 0.5], [1.0, 2.0]), N, dt=1e-3)
        x = rng.standard_normal(N)
        t_prod = _best(lambda G=G, L=L: G @ L)
        t_conv = _best(lambda G=G, x=x: G.matvec(x, method="convolution"))
        t_rec = _best(lambda G=G, x=x: G.matvec(x, method="recursion"))
        rows = [("product G@L", t_prod, None, None),
                ("matvec (FFT)", t_conv, None, None),
                ("matvec (recursion)", t_rec, None, None)]
        if N <= args.max_dense:
            Gd = G.to_dense()
            y_ref = Gd @ x
            t_dmv = _best(lambda Gd=Gd, x=x: Gd @ x)
            rows[1] = rows[1][:2] + (t_dmv, np.linalg.norm(G.matvec(x, method="convolution")
                                                          - y_ref) / np.linalg.norm(y_ref))
            rows[2] = rows[2][:2] + (t_dmv, np.linalg.norm(G.matvec(x, method="recursion")
                                                          - y_ref) / np.linalg.norm(y_ref))
            if N <= args.max_dense_product:
                Ld = L.to_dense()
                t_dp = _best(lambda Gd=Gd, Ld=Ld: Gd @ Ld, repeat=1)
                P = Gd @ Ld
                rows[0] = rows[0][:2] + (t_dp, np.linalg.norm((G @ L).to_dense() - P)
                                         / np.linalg.norm(P))
            del Gd
        for name, ts, td, diff in rows:
            dense = f"{td:11.4g}" if td is not None else f"{'-':>11}"
            ratio = f"{td / ts:9.1f}" if td is not None else f"{'-':>9}"
            rel = f"{diff:10.1e}" if diff is not None else f"{'-':>10}"
            print(f"{N:>8} {name:<22} {ts:14.4g} {dense} {ratio} {rel}")


if __name__ == "__main__":
    main()
