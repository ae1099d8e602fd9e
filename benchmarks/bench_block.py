"""Structured block (MIMO) matvec and product against dense numpy, in the same run.

Run: ``python benchmarks/bench_block.py [--sizes N ...] [--max-dense N]
[--max-dense-product N]``. Prints, for each N, the time of the structured operation on a
4 x 4 block map, of the dense one where the ``4N x 4N`` matrices fit in memory and time,
their ratio and the relative disagreement.

The operators are lifted from a damped four-mass chain (forces on every mass, positions
out, order 8, ZOH at 1 ms) and a 4 x 4 first-order filter bank with cross terms; the
matvec is timed by FFT block convolution and by the per-channel state-space recursion
(``method="recursion"``). Dense timings use numpy's BLAS on the same machine (set
``OPENBLAS_NUM_THREADS`` to pin the thread count for both).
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


def chain(n: int = 4, k: float = 50.0, c: float = 0.8) -> ct.StateSpace:
    """``n`` unit masses in a chain of springs ``k`` and dampers ``c``, fixed at both ends."""
    K = 2 * k * np.eye(n) - k * (np.eye(n, k=1) + np.eye(n, k=-1))
    Cd = 2 * c * np.eye(n) - c * (np.eye(n, k=1) + np.eye(n, k=-1))
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-K, -Cd]])
    B = np.vstack([np.zeros((n, n)), np.eye(n)])
    C = np.hstack([np.eye(n), np.zeros((n, n))])
    return ct.ss(A, B, C, np.zeros((n, n)))


def filter_bank(n: int = 4) -> ct.StateSpace:
    """A stable ``n x n`` first-order bank with cross terms and a feedthrough."""
    rng = np.random.default_rng(1)
    A = -np.diag(np.linspace(5.0, 20.0, n))
    return ct.ss(A, np.eye(n), rng.standard_normal((n, n)), np.eye(n))


def _rel(a, b) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000, 100_000])
    ap.add_argument("--max-dense", type=int, default=4000,
                    help="largest N for dense matrices (8 (4N)^2 bytes each)")
    ap.add_argument("--max-dense-product", type=int, default=1000,
                    help="largest N for the dense O((4N)^3) product")
    args = ap.parse_args()
    dt = 1e-3
    rng = np.random.default_rng(0)
    dense_product = None  # (N, seconds) of the largest dense product run
    print(f"{'N':>8} {'N p':>7} {'operation':<22} {'structured [s]':>14} {'dense [s]':>11} "
          f"{'ratio':>9} {'rel. diff':>10}")
    for N in args.sizes:
        t0 = time.perf_counter()
        G = lift(chain(), N, dt=dt)
        t_lift = time.perf_counter() - t0
        K = lift(filter_bank(), N, dt=dt)
        x = rng.standard_normal(N * 4)
        t_prod = _best(lambda G=G, K=K: G @ K)
        t_conv = _best(lambda G=G, x=x: G.matvec(x, method="convolution"))
        t_rec = _best(lambda G=G, x=x: G.matvec(x, method="recursion"))
        t_rmv = _best(lambda G=G, x=x: G.rmatvec(x))
        rows = {"lift (16 channels)": [t_lift, None, None],
                "product G@K": [t_prod, None, None],
                "matvec (FFT)": [t_conv, None, None],
                "matvec (recursion)": [t_rec, None, None],
                "rmatvec (FFT)": [t_rmv, None, None]}
        if N <= args.max_dense:
            Gd = G.to_dense()
            y_ref = Gd @ x
            t_dmv = _best(lambda Gd=Gd, x=x: Gd @ x)
            rows["matvec (FFT)"][1:] = [t_dmv, _rel(G.matvec(x, method="convolution"), y_ref)]
            rows["matvec (recursion)"][1:] = [t_dmv, _rel(G.matvec(x, method="recursion"),
                                                          y_ref)]
            rows["rmatvec (FFT)"][1:] = [t_dmv, _rel(G.rmatvec(x), Gd.T @ x)]
            if N <= args.max_dense_product:
                Kd = K.to_dense()
                t_dprod = _best(lambda Gd=Gd, Kd=Kd: Gd @ Kd, repeat=1)
                rows["product G@K"][1:] = [t_dprod, _rel((G @ K).to_dense(), Gd @ Kd)]
                dense_product = (N, t_dprod)
                del Kd
            del Gd
        for name, (ts, td, err) in rows.items():
            ratio = f"{td / ts:9.1f}" if td is not None else f"{'-':>9}"
            tds = f"{td:11.4f}" if td is not None else f"{'-':>11}"
            errs = f"{err:10.1e}" if err is not None else f"{'-':>10}"
            print(f"{N:>8} {4 * N:>7} {name:<22} {ts:14.4f} {tds} {ratio} {errs}")
        if dense_product is not None and dense_product[0] < N <= args.max_dense:
            n0, t0 = dense_product
            print(f"{'':>8} {'':>7} dense product not run at N={N} (estimate from the cubic "
                  f"cost: {t0 * (N / n0) ** 3:.0f} s, ratio ~{t0 * (N / n0) ** 3 / t_prod:.0f})")


if __name__ == "__main__":
    main()
