"""Norm-optimal ILC: the model-based reference law, monotonic by construction.

What a student should see:

1. On a lightly damped plant, P-type learning with a plain gain has ``||I - gamma G||_2 > 1``
   and its error explodes; norm-optimal ILC (minimize ``we |e_{k+1}|^2 + wdu |u_{k+1} -
   u_k|^2``) has the trial map ``T = wdu (we G G^T + wdu I)^-1`` with ``||T||_2 <= 1`` for
   every plant, and its error decreases in every trial.
2. ``T`` acts on each left singular direction of ``G`` by ``wdu / (we s_i^2 + wdu)``: large
   singular values are learned in one trial, the smallest (high frequencies, the sampling
   zero) almost not at all. ``wdu`` trades speed for caution.
3. The closed form (dense Cholesky, small N) and the O(N) Riccati sweep give the same
   update; the sweep handles long trials.

Run: ``python examples/norm_optimal.py [OUTPUT_DIR]`` (or set ``LIFTEDILC_EXAMPLES_OUT``;
default ``./examples-out``).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import control as ct  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import liftedilc as li  # noqa: E402

DT, N, TRIALS = 0.01, 400, 30
WDU = (1e-2, 1e-4, 1e-6)


def output_dir() -> Path:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else
               os.environ.get("LIFTEDILC_EXAMPLES_OUT", "examples-out"))
    out.mkdir(parents=True, exist_ok=True)
    return out


def run(update, G, r, trials: int) -> np.ndarray:
    """Error norms of trials 0..trials for ``u_{k+1} = update(u_k, e_k)``."""
    u = np.zeros(G.N)
    norms = []
    for _ in range(trials + 1):
        e = r - G @ u
        norms.append(np.linalg.norm(e))
        u = update(u, e)
    return np.array(norms)


def main() -> None:
    out = output_dir()
    plant = ct.tf([100.0], [1.0, 2.0, 100.0])  # lightly damped, 10 rad/s
    G = li.lift(plant, N, dt=DT)
    Gd = G.to_dense()
    t = G.output_times()
    r = np.sin(np.pi * t / t[-1]) ** 2

    gamma = 1.0
    T_p = np.eye(N) - gamma * Gd
    p_norms = run(lambda u, e: u + gamma * e, G, r, TRIALS)
    print(f"1. P-type, gamma = {gamma}: rho(T) = {abs(1 - gamma * G.t0):.4f}, "
          f"||T||_2 = {np.linalg.norm(T_p, 2):.3f}; ||e_{TRIALS}|| / ||e_0|| = "
          f"{p_norms[-1] / p_norms[0]:.2e}")

    results = {}
    for wdu in WDU:
        law = li.NormOptimalLaw(G, we=1.0, wdu=wdu)
        L_u, L_e = law.operators()  # closed form, factorized once
        T = np.eye(N) - Gd @ L_e
        norms = run(lambda u, e, L_u=L_u, L_e=L_e: L_u @ u + L_e @ e, G, r, TRIALS)
        monotonic = bool(np.all(np.diff(norms) <= 0))
        results[wdu] = norms
        print(f"   norm-optimal, wdu = {wdu:.0e}: ||T||_2 = {np.linalg.norm(T, 2):.10f}, "
              f"||e_k|| / ||e_0|| at k = 1, 5, {TRIALS}: "
              + ", ".join(f"{norms[k] / norms[0]:.2e}" for k in (1, 5, TRIALS))
              + f"; decreasing in every trial: {monotonic}")

    s = np.linalg.svd(Gd, compute_uv=False)
    print(f"2. singular values of G: {s[0]:.3e} .. {s[-1]:.3e}; per-direction contraction "
          f"wdu/(s^2 + wdu) for wdu = 1e-4: {1e-4 / (s[0]**2 + 1e-4):.2e} .. "
          f"{1e-4 / (s[-1]**2 + 1e-4):.6f}")

    law = li.NormOptimalLaw(G, we=1.0, wdu=1e-4)
    e = r - G @ np.zeros(N)
    tic = time.perf_counter()
    du_dense = law.update(np.zeros(N), e, method="dense")
    t_dense = time.perf_counter() - tic
    tic = time.perf_counter()
    du_ricc = law.update(np.zeros(N), e, method="riccati")
    t_ricc = time.perf_counter() - tic
    rel = np.max(np.abs(du_dense - du_ricc)) / np.max(np.abs(du_dense))
    print(f"3. N = {N}: dense closed form {t_dense * 1e3:.0f} ms, Riccati sweep "
          f"{t_ricc * 1e3:.0f} ms, relative difference {rel:.1e}")
    N_long = 30_000
    G_long = li.lift(plant, N_long, dt=DT)
    e_long = np.sin(np.pi * G_long.output_times() / G_long.output_times()[-1]) ** 2
    tic = time.perf_counter()
    law.for_plant(G_long).update(np.zeros(N_long), e_long, method="riccati")
    print(f"   N = {N_long}: one Riccati update in {time.perf_counter() - tic:.1f} s "
          f"(a dense G^T G would need {8 * N_long**2 / 2**30:.0f} GiB)")

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    axes[0].semilogy(p_norms / p_norms[0], "k.-", label=r"P-type, $\gamma = 1$")
    for wdu, norms in results.items():
        axes[0].semilogy(norms / norms[0], "o-", ms=3, label=f"norm-optimal, wdu = {wdu:.0e}")
    axes[0].axhline(1.0, color="0.5", lw=0.8)
    axes[0].set_ylim(1e-10, 1e6)
    axes[0].set_xlabel("trial k")
    axes[0].set_ylabel(r"$\|e_k\|_2 / \|e_0\|_2$")
    axes[0].set_title("lightly damped plant: error per trial")
    axes[0].legend(fontsize=8)
    idx = np.arange(1, N + 1)
    for wdu in WDU:
        axes[1].semilogy(idx, wdu / (s**2 + wdu), label=f"wdu = {wdu:.0e}")
    axes[1].set_xlabel("singular direction i (largest first)")
    axes[1].set_ylabel(r"contraction $w_{du} / (s_i^2 + w_{du})$")
    axes[1].set_title("what one norm-optimal trial removes")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    path = out / "norm_optimal.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"figure written: {path}")


if __name__ == "__main__":
    main()
