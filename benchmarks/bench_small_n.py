"""Benchmark: certify at small N (200..1000) against the raw dense SVD, in the same run.

Maps (dt = 1e-4 s):

* ``causal SISO``: ``T = I - 0.5 G`` of a first-order lag (1 ms; ``CausalToeplitz`` with
  its realization), ``||T||_2`` about 0.975;
* ``causal 2x2``: ``T = I - 0.5 G W^-1`` on two first-order lags (1 and 2 ms) whose inputs
  are mixed by ``W = [[1, 0.3], [0.2, 1]]`` (``CausalBlockToeplitz`` with its realization;
  ``2 N`` rows, so N = 1000 is above the dense limit);
* ``Q-filtered g``: the input map ``T_u = Q (I - L G)`` of ``bench_structured_certify.py``
  (zero-phase 100 Hz Butterworth ``Q``, lead 3, a 300 Hz resonance with ``zeta = 0.05``;
  learning gain ``g = 0.6``: ``||T_u||_2 = 0.35``, ``g = 0.03``: ``0.97``), ``N + 3`` rows.

Printed per map and N: ``certify(T, store_inputs=False)`` with default options, the raw
dense SVD (``scipy.linalg.svdvals`` of ``T.to_dense()``), ``+dense``: the SVD with the
densification (what a user's own dense check costs), the ratios ``certify / SVD`` and
``certify / (densify + SVD)`` (below 1: certify is faster), the certificate's bracket and
verdict, the dense ``||T||_2`` and the certificate's largest parts. Each time is the best
of ``--repeat`` runs (milliseconds on a shared machine), the SVD and certify interleaved;
every certify gets a freshly built map (built untimed), so that what a map computes once
and keeps (its filter taps, ``tap_scale``) is charged to every run, as to a user's one
certify of a new map (``--reuse``: the same map for every run, as before).

Run: ``python benchmarks/bench_small_n.py [--repeat 7] [--maps Q-filtered] [--sizes 200 300]``
(``--maps``: the maps whose name starts with one of the given words; ``--cpu``: process CPU
time instead of wall time, steadier on a shared machine; with ``OPENBLAS_NUM_THREADS=1``
the two agree).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import control as ct
import numpy as np
import scipy.linalg as sla

from liftedilc import certify, lift

sys.path.insert(0, str(Path(__file__).parent))
from bench_structured_certify import DT, q_filtered_map  # noqa: E402

#: The sizes of the table (samples per channel).
SIZES = (200, 300, 500, 1000)

#: Input mixing of the two-channel plant.
MIX = np.array([[1.0, 0.3], [0.2, 1.0]])


def causal_map(N: int):
    """``I - 0.5 G`` of a first-order lag (1 ms): ``||T||_2`` about 0.975, monotonic."""
    from liftedilc.operators import CausalToeplitz

    P = ct.c2d(ct.tf([1.0], [1e-3, 1.0]), DT)
    return CausalToeplitz.identity(N) - 0.5 * lift(P, N)


def block_map(N: int):
    """``I - 0.5 G W^-1`` on two mixed first-order lags: a causal 2 x 2 block map with its
    realization (the static gain carries an empty one)."""
    from liftedilc.operators import CausalBlockToeplitz
    from liftedilc.operators.blockstatespace import BlockRealization

    S = ct.append(ct.ss(ct.tf([1.0], [1e-3, 1.0])), ct.ss(ct.tf([1.0], [2e-3, 1.0])))
    P = ct.c2d(ct.ss(S.A, S.B @ MIX, S.C, S.D @ MIX), DT)
    G = lift(P, N).as_block()
    L0 = 0.5 * np.linalg.inv(MIX)
    static = BlockRealization(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), L0)
    L = CausalBlockToeplitz(np.concatenate([L0[None], np.zeros((N - 1, 2, 2))]),
                            realization=static)
    return CausalBlockToeplitz.identity(N, 2) - G @ L


MAPS = (("causal SISO", causal_map), ("causal 2x2", block_map),
        ("Q-filtered 0.6", lambda N: q_filtered_map(N, 0.6)),
        ("Q-filtered 0.03", lambda N: q_filtered_map(N, 0.03)))


#: The clock of the table (``--cpu``: ``time.process_time``).
CLOCK = time.perf_counter


def _best(f, repeat: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t = CLOCK()
        out = f()
        best = min(best, CLOCK() - t)
    return best, out


def measure(make, repeat: int, reuse: bool = False) -> dict:
    """Best-of-``repeat`` times of densify, SVD and certify (interleaved; ``make()`` builds
    a fresh map for each, untimed), and the results."""
    t_den, t_svd, t_cert = np.inf, np.inf, np.inf
    cert = s = None
    T = make() if reuse else None
    for _ in range(repeat):
        td, D = _best((T if reuse else make()).to_dense, 1)
        ts, s = _best(lambda D=D: sla.svdvals(D)[0], 1)
        T = T if reuse else make()
        tc, cert = _best(lambda T=T: certify(T, store_inputs=False), 1)
        t_den, t_svd, t_cert = min(t_den, td), min(t_svd, ts), min(t_cert, tc)
    return {"densify": t_den, "svd": t_svd, "certify": t_cert, "cert": cert, "norm": s}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="best of this many runs")
    parser.add_argument("--maps", nargs="*", default=None,
                        help="only the maps whose name starts with one of these")
    parser.add_argument("--sizes", nargs="*", type=int, default=list(SIZES),
                        help="the sizes N (default: the table's)")
    parser.add_argument("--reuse", action="store_true",
                        help="certify the same map in every run (what it keeps is reused)")
    parser.add_argument("--cpu", action="store_true",
                        help="process CPU time instead of wall time (a shared machine)")
    args = parser.parse_args()
    global CLOCK
    CLOCK = time.process_time if args.cpu else time.perf_counter
    print(f"{'map':>16} {'N':>5} {'rows':>5} {'certify [ms]':>12} {'SVD [ms]':>9} "
          f"{'+dense [ms]':>11} {'/SVD':>5} {'/+dense':>7} {'lower':>9} {'upper':>9} "
          f"{'verdict':>10} {'dense ||T||':>11}  largest parts of certify [ms]")
    for name, make in MAPS:
        if args.maps and not any(name.startswith(w) for w in args.maps):
            continue
        for N in args.sizes:
            T = make(N)
            r = measure(lambda make=make, N=N: make(N),
                        args.repeat if N < 1000 else max(2, args.repeat // 2), args.reuse)
            cert = r["cert"]
            parts = sorted(((v, k) for k, v in cert.timings.items() if k != "total"),
                           reverse=True)[:2]
            dense = r["densify"] + r["svd"]
            print(f"{name:>16} {N:>5} {T.shape[0]:>5} {1e3 * r['certify']:>12.1f} "
                  f"{1e3 * r['svd']:>9.1f} {1e3 * dense:>11.1f} "
                  f"{r['certify'] / r['svd']:>5.2f} {r['certify'] / dense:>7.2f} "
                  f"{cert.lower:>9.6f} {cert.upper:>9.6f} {cert.verdict:>10} "
                  f"{r['norm']:>11.6f}  "
                  + ", ".join(f"{k} {1e3 * v:.1f}" for v, k in parts))


if __name__ == "__main__":
    main()
