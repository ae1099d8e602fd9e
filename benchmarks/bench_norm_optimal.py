"""Benchmark of the norm-optimal Riccati sweep with frozen gains (O(N log N) after the
transient) against the dense solve and against stepping every sample.

Plant: the closed-loop AMB of ``liftedilc.apps.amb`` (order 5, dt = 1e-5), weights
``we = 1, wdu = 1e-4, wu = 1e-5``, random ``e`` and ``u``. Printed in the same run:

* N = 2000 and 4000: the sweep against ``numpy.linalg.solve`` of the normal equations
  (time ratio, relative difference);
* N = 1e5: the sweep against the time-varying recursion stepped at every sample (the
  previous implementation, copied below as the naive reference): time ratio, difference;
* N = 1e6: the sweep's time (target <= 2 s).

Run: ``python benchmarks/bench_norm_optimal.py``.
"""

from __future__ import annotations

import time

import numpy as np

from liftedilc import inner_loop
from liftedilc.apps.amb import amb_feedback
from liftedilc.apps.amb.model import amb_linear_model
from liftedilc.laws import riccati_sweep
from liftedilc.laws.norm_optimal import _balanced

WE, WDU, WU = 1.0, 1e-4, 1e-5


def stepped_sweep(G, e, u, we=WE, wdu=WDU, wu=WU):
    """The same LQ sweep stepped at every sample (gains frozen, data recursions not)."""
    A, B, C, D = _balanced(G.realization)
    N, n = e.shape[0], A.shape[0]
    Qx, S, Rv, At = we * np.outer(C, C), we * C * D, we * D * D + wdu + wu, A.T.copy()
    P, p = np.zeros((n, n)), np.zeros(n)
    Ks, gs, Hs = np.empty((N, n)), np.empty(N), np.empty(N)
    converged, Kr, H = False, S.copy(), Rv
    for i in range(N - 1, -1, -1):
        if not converged:
            PB = P @ B
            H = Rv + B @ PB
            Kr = S + At @ PB
            Pn = Qx + At @ P @ A - np.outer(Kr, Kr) / H
            Pn = 0.5 * (Pn + Pn.T)
            converged = bool(np.max(np.abs(Pn - P)) <= 1e-15 * np.max(np.abs(Pn)))
            P = Pn
        g = -we * e[i] * D + wu * u[i] + B @ p
        Ks[i], gs[i], Hs[i] = Kr, g, H
        p = (-we * e[i]) * C + At @ p - Kr * (g / H)
    x, du = np.zeros(n), np.empty(N)
    for i in range(N):
        du[i] = -(Ks[i] @ x + gs[i]) / Hs[i]
        x = A @ x + B * du[i]
    return du


def _timed(fn, *args, **kwargs):
    t = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t


def main() -> None:
    loop = inner_loop(amb_linear_model(), amb_feedback(), dt=1e-5)
    print(f"{'N':>8} {'reference':>22} {'t_ref [s]':>10} {'t_sweep [s]':>11} {'ratio':>7} "
          f"{'rel. diff':>10}")
    for N in (2000, 4000, 100_000, 1_000_000):
        G = loop.maps(N).y_setpoint
        rng = np.random.default_rng(2)
        e, u = rng.standard_normal(N) * 1e-3, rng.standard_normal(N) * 1e-3
        du, t_s = _timed(riccati_sweep, G, e, u, we=WE, wdu=WDU, wu=WU)
        if N <= 4000:
            Gd = G.to_dense()
            ref, t_r = _timed(np.linalg.solve, WE * Gd.T @ Gd + (WDU + WU) * np.eye(N),
                              WE * Gd.T @ e - WU * u)
            name = "dense solve"
        elif N <= 100_000:
            ref, t_r = _timed(stepped_sweep, G, e, u)
            name = "stepped every sample"
        else:
            print(f"{N:>8} {'-':>22} {'-':>10} {t_s:>11.3f} {'-':>7} {'-':>10}")
            continue
        diff = float(np.max(np.abs(du - ref)) / np.max(np.abs(ref)))
        print(f"{N:>8} {name:>22} {t_r:>10.3f} {t_s:>11.3f} {t_r / t_s:>7.1f} {diff:>10.2e}")


if __name__ == "__main__":
    main()
