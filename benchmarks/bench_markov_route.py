"""Markov parameters by 256-sample matrix powers against single steps: time and accuracy.

For each model (companion forms of filters and plants at 10 and 100 kHz) the first ``n``
Markov parameters ``[D, CB, CAB, ...]`` are computed three ways in the same run:

* ``blocks``: one matrix product per 256 samples (``markov_policy("blocks")``, the only
  route before the block test);
* ``route``: what :func:`~liftedilc.operators.block_markov_parameters` does now (blocks,
  or single steps when :func:`~liftedilc.operators.markov_route` finds the power
  ill-conditioned);
* ``steps``: single steps ``x <- A x`` in a Python loop (the naive computation).

Printed: the route taken, each way's time (best of ``--repeat``) and its ratio to single
steps, and each way's l1 error against the exact response of the same float matrices
(the recursion in 60-digit ``decimal``; ``--n`` limits its cost).

Run: ``python benchmarks/bench_markov_route.py [--n 4096] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import time
from decimal import Decimal, getcontext

import numpy as np
import scipy.signal as sig

from liftedilc.operators.statespace import (
    _ROUTES,
    block_markov_parameters,
    markov_policy,
    markov_route,
)


def exact(A, B, C, n: int) -> np.ndarray:
    getcontext().prec = 60
    Ad = [[Decimal(float(a)) for a in row] for row in A]
    x = [Decimal(float(b)) for b in np.ravel(B)]
    c = [Decimal(float(v)) for v in np.ravel(C)]
    out = [0.0]
    k = len(x)
    for _ in range(n - 1):
        out.append(float(sum(ci * xi for ci, xi in zip(c, x, strict=True))))
        x = [sum(Ad[i][j] * x[j] for j in range(k)) for i in range(k)]
    return np.array(out)


def steps(A, B, C, n: int) -> np.ndarray:
    out = np.zeros(n)
    x = np.ravel(B).astype(float)
    c = np.ravel(C)
    for k in range(1, n):
        out[k] = c @ x
        x = A @ x
    return out


def best(fn, repeat: int) -> tuple[float, np.ndarray]:
    t, out = np.inf, None
    for _ in range(repeat):
        _ROUTES.clear()                 # the route's test is part of its cost
        t0 = time.perf_counter()
        out = fn()
        t = min(t, time.perf_counter() - t0)
    return t, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=4096)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    n = args.n
    models = {
        "Butterworth 4, 1 kHz @ 100 kHz": sig.butter(4, 1000.0, fs=1e5),
        "Butterworth 4, 700 Hz @ 100 kHz": sig.butter(4, 700.0, fs=1e5),
        "Butterworth 6, 1 kHz @ 100 kHz": sig.butter(6, 1000.0, fs=1e5),
        "Butterworth 4, 1 kHz @ 10 kHz": sig.butter(4, 1000.0, fs=1e4),
        "double pole 0.996": ([0.0, 0.0, 1.6e-5], np.poly([0.996, 0.996])),
        "resonance 1 kHz, zeta 0.001 @ 100 kHz": (
            [0.0, 1e-3, 0.0],
            np.real(np.poly(np.exp(2e-5 * np.pi * 1e3 * np.array(
                [-0.001 + 1j * np.sqrt(1 - 1e-6), -0.001 - 1j * np.sqrt(1 - 1e-6)]))))),
    }
    print(f"n = {n} Markov parameters, best of {args.repeat}; error = l1 against the exact "
          "response (60-digit decimal)")
    print(f"{'model':40s} {'route':>12s} {'blocks s':>9s} {'route s':>9s} {'steps s':>9s} "
          f"{'route/steps':>11s} {'err blocks':>10s} {'err route':>10s} {'err steps':>10s}")
    for name, (num, den) in models.items():
        print(row(name, num, den, n, args.repeat))


def row(name: str, num, den, n: int, repeat: int) -> str:
    A, B, C, _ = sig.tf2ss(num, den)
    D = np.zeros((1, 1))
    ref = exact(A, B, C, n)
    with markov_policy("blocks"):
        tb, hb = best(lambda: block_markov_parameters(A, B, C, D, n)[:, 0, 0], repeat)
    tr, hr = best(lambda: block_markov_parameters(A, B, C, D, n)[:, 0, 0], repeat)
    ts, hs = best(lambda: steps(A, B, C, n), repeat)
    route = markov_route(A, B)
    eb, er, es = (float(np.sum(np.abs(h - ref))) for h in (hb, hr, hs))
    return (f"{name:40s} {route:>12s} {tb:9.4f} {tr:9.4f} {ts:9.4f} {tr / ts:11.3f} "
            f"{eb:10.2e} {er:10.2e} {es:10.2e}")

if __name__ == "__main__":
    main()
