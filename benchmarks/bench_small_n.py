"""Benchmark: certify at small N (200..1000) against the raw dense SVD, in the same run.

Maps (the plants of ``bench_structured_certify.py``: a 300 Hz resonance, ``zeta = 0.05``,
dt = 1e-4 s): the causal ``T = I - 0.5 G`` of a first-order lag (1 ms; ``CausalToeplitz`` with its
realization) and the Q-filtered input map ``T_u = Q (I - L
G)`` of a zero-phase 100 Hz Butterworth ``Q`` with lead 3 (gains 0.6 and 0.03: ``||T_u||_2 =
0.35`` and ``0.97``). Printed per map and N: ``certify(T)`` with default options, the raw
dense SVD (``scipy.linalg.svdvals`` of ``T.to_dense()``; ``+dense``: with the
densification), the ratio ``certify / (densify + SVD)`` (below 1: certify is faster), the
certificate's own timings of its largest parts, the bracket and the verdict.

Run: ``python benchmarks/bench_small_n.py``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import control as ct
import numpy as np
import scipy.linalg as sla

from liftedilc import certify, lift

sys.path.insert(0, str(Path(__file__).parent))
from bench_structured_certify import DT, q_filtered_map  # noqa: E402


def causal_map(N: int):
    """``I - 0.5 G`` of a first-order lag (1 ms): ``||T||_2`` about 0.5, monotonic."""
    from liftedilc.operators import CausalToeplitz

    P = ct.c2d(ct.tf([1.0], [1e-3, 1.0]), DT)
    return CausalToeplitz.identity(N) - 0.5 * lift(P, N)


def _best(f, repeat: int = 2) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t)
    return best, out


def main() -> None:
    print(f"{'map':>16} {'N':>6} {'certify [s]':>11} {'SVD [s]':>8} {'+dense':>7} {'ratio':>6} "
          f"{'lower':>9} {'upper':>9} {'verdict':>10}  largest parts of certify [s]")
    rows = [("causal I - G L", causal_map)] + [
        (f"Q-filtered {g:g}", (lambda N, g=g: q_filtered_map(N, g))) for g in (0.6, 0.03)]
    for name, make in rows:
        for N in (200, 500, 1000):
            T = make(N)
            t_den, D = _best(T.to_dense)
            t_svd, s = _best(lambda D=D: sla.svdvals(D)[0])
            t_cert, cert = _best(lambda T=T: certify(T, store_inputs=False))
            parts = sorted(((v, k) for k, v in cert.timings.items() if k != "total"),
                           reverse=True)[:3]
            print(f"{name:>16} {T.shape[0]:>6} {t_cert:>11.3f} {t_svd:>8.3f} "
                  f"{t_den + t_svd:>7.3f} {t_cert / (t_den + t_svd):>6.2f} "
                  f"{cert.lower:>9.6f} {cert.upper:>9.6f} "
                  f"{cert.verdict:>10}  " + ", ".join(f"{k} {v:.3f}" for v, k in parts)
                  + f"   (dense ||T||_2 = {s:.6f})")


if __name__ == "__main__":
    main()
