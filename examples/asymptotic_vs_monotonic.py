"""Asymptotic versus monotonic convergence: spectral radius < 1 is not enough.

What a student should see:

1. P-type ILC ``u_k = u_{k-1} + gamma e_{k-1}`` on a sampled first-order plant gives the
   trial map ``T = I - gamma G``. Its only eigenvalue is ``t0 = 1 - gamma h1``: with
   ``gamma h1 = 0.5`` the spectral radius is 0.5 for *every* trial length N.
2. Yet ``||T||_2`` is far above 1, and the error norm per trial grows by orders of magnitude
   before it decays; the transient is worse for longer trials, although rho(T) is the same.
3. ``||T_N||_2`` approaches ``sup_w |T(e^jw)|`` from below as N grows (the N-independent
   bound); a small gain with ``sup_w |T(e^jw)| < 1`` converges monotonically, if slowly.
4. At a long trial the 2-norm is bracketed without a dense matrix: a windowed sinusoid at
   the peak frequency is a witness (lower bound), the truncated symbol on a grid with
   Bernstein's correction plus the l1 norm of the tail a rigorous upper bound.

Run: ``python examples/asymptotic_vs_monotonic.py [OUTPUT_DIR]`` (or set
``LIFTEDILC_EXAMPLES_OUT``; default ``./examples-out``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import control as ct  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import liftedilc as li  # noqa: E402


def output_dir() -> Path:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else
               os.environ.get("LIFTEDILC_EXAMPLES_OUT", "examples-out"))
    out.mkdir(parents=True, exist_ok=True)
    return out


def trial_map(plant, N: int, dt: float, gamma_h1: float) -> li.CausalToeplitz:
    """``T = I - gamma G`` with ``gamma = gamma_h1 / h1``."""
    G = li.lift(plant, N, dt=dt)
    return li.CausalToeplitz.identity(N) - G * (gamma_h1 / G.t0)


def symbol_sup(T: li.CausalToeplitz, n_grid: int = 4096) -> float:
    """``max |T(e^jw)|`` on a grid (an estimate of the supremum, not a certificate)."""
    w = np.linspace(0, np.pi, n_grid)
    z = np.exp(-1j * np.outer(w, np.arange(T.N)))
    return float(np.max(np.abs(z @ T.column)))


def bernstein_upper_bound(T: li.CausalToeplitz, n_taps: int, n_grid: int) -> float:
    """Rigorous upper bound on ``||T_N||_2`` from the symbol of a section ``T_N``.

    Split the column into its first ``n_taps`` taps and the tail. The tail's section has
    2-norm at most the tail's l1 norm. The head's symbol is a trigonometric polynomial of
    degree ``d = n_taps - 1``; Bernstein's inequality ``|p'| <= d sup|p|`` bounds the
    variation between grid points spaced ``2 pi / M``: ``sup|p| <= max_grid |p| / (1 - d pi
    / M)`` for ``M > d pi``. And ``||T_N^head||_2 <= sup|p|``.
    """
    d = n_taps - 1
    if n_grid <= d * np.pi:
        raise ValueError(f"n_grid={n_grid} must exceed (n_taps - 1) pi = {d * np.pi:.0f}")
    grid_max = np.max(np.abs(np.fft.fft(T.column[:n_taps], n_grid)))
    tail = float(np.sum(np.abs(T.column[n_taps:])))
    return float(grid_max / (1 - d * np.pi / n_grid)) + tail


def windowed_sine_witness(T: li.CausalToeplitz, omega: float) -> float:
    """``||T v|| / ||v||`` for a Hann-windowed sinusoid ``v`` at ``omega``: a lower bound."""
    n = np.arange(T.N)
    v = np.hanning(T.N) * np.cos(omega * n)
    return float(np.linalg.norm(T @ v) / np.linalg.norm(v))


def error_norms(T: li.CausalToeplitz, e0: np.ndarray, trials: int) -> np.ndarray:
    norms = [np.linalg.norm(e0)]
    e = e0
    for _ in range(trials):
        e = T @ e
        norms.append(np.linalg.norm(e))
    return np.array(norms)


def main() -> None:
    out = output_dir()
    plant = ct.tf([1.0], [1.0, 1.0])  # 1/(s + 1), stable, sampled at dt
    dt, trials = 0.05, 80
    print("P-type ILC, T = I - gamma G, plant 1/(s+1) sampled at dt = 0.05 s (ZOH)")

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for N, gh, style in ((30, 0.5, "C0-"), (50, 0.5, "C1-"), (50, 0.05, "C2-")):
        T = trial_map(plant, N, dt, gh)
        Td = T.to_dense()
        norm2 = np.linalg.norm(Td, 2)
        sup = symbol_sup(T)
        e0 = np.ones(N)  # error of trial 0 when u_0 = 0 and the reference is a unit step
        norms = error_norms(T, e0, trials) / np.linalg.norm(e0)
        k_peak = int(np.argmax(norms))
        print(f"  N = {N:3d}, gamma h1 = {gh:4.2f}: rho(T) = {T.spectral_radius():.3f}, "
              f"||T||_2 = {norm2:6.3f}, max_w |T(e^jw)| ~ {sup:6.3f};  "
              f"||e_k|| / ||e_0|| peaks at {norms[k_peak]:.2e} (trial {k_peak}), "
              f"is {norms[-1]:.1e} at trial {trials}")
        axes[0].semilogy(norms, style, label=f"N={N}, $\\gamma h_1$={gh}: "
                         f"$\\rho$={T.spectral_radius():.2f}, $\\|T\\|_2$={norm2:.2f}")
    axes[0].axhline(1.0, color="k", lw=0.8)
    axes[0].set_xlabel("trial k")
    axes[0].set_ylabel(r"$\|e_k\|_2 / \|e_0\|_2$")
    axes[0].set_title("same spectral radius, very different transients")
    axes[0].legend(fontsize=8)

    # ||T_N||_2 against N for the aggressive gain: it climbs towards the symbol's sup.
    Ns = np.array([2, 4, 8, 16, 32, 64, 128, 256])
    norms_N = [np.linalg.norm(trial_map(plant, int(n), dt, 0.5).to_dense(), 2) for n in Ns]
    sup_big = symbol_sup(trial_map(plant, 2048, dt, 0.5))
    print(f"  ||T_N||_2 for N = {Ns.tolist()}: "
          + ", ".join(f"{v:.3f}" for v in norms_N)
          + f"  -> max_w |T(e^jw)| ~ {sup_big:.3f}; rho(T) = 0.5 for every N")
    # A certified bracket at a long trial, without forming the matrix.
    N_long, n_taps, grid = 4000, 512, 2**18
    for gh in (0.5, 0.05):
        T = trial_map(plant, N_long, dt, gh)
        spectrum = np.abs(np.fft.fft(T.column, grid))
        w_peak = 2 * np.pi * int(np.argmax(spectrum[: grid // 2 + 1])) / grid
        low = windowed_sine_witness(T, w_peak)
        up = bernstein_upper_bound(T, n_taps, grid)
        verdict = ("monotonic (upper bound < 1)" if up < 1 else
                   "not monotonic (witness > 1)" if low > 1 else "inconclusive")
        print(f"  N = {N_long}, gamma h1 = {gh}: witness {low:.4f} <= ||T||_2 <= {up:.4f} "
              f"(Bernstein: {n_taps} taps + l1 tail, {grid} points; peak at w = "
              f"{w_peak:.4f}): {verdict}")
    axes[1].semilogx(Ns, norms_N, "o-", label=r"$\|T_N\|_2$ (dense SVD)")
    axes[1].axhline(sup_big, color="C3", ls="--", label=r"$\sup_\omega |T(e^{j\omega})|$ (grid)")
    axes[1].axhline(0.5, color="0.5", ls=":", label=r"$\rho(T) = |t_0|$")
    axes[1].set_xlabel("trial length N")
    axes[1].set_title(r"$\gamma h_1 = 0.5$: norm grows with N, $\rho$ does not")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    path = out / "asymptotic_vs_monotonic.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print("  -> a spectral radius below 1 promises convergence only after the transient;")
    print("     monotonic convergence needs ||T||_2 < 1, guaranteed for every N by "
          "sup_w |T(e^jw)| < 1.")
    print(f"figure written: {path}")


if __name__ == "__main__":
    main()
