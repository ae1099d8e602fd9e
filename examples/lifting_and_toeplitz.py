"""Lifting a plant and the algebra of causal Toeplitz operators.

What a student should see:

1. A lifted plant is an N x N lower-triangular Toeplitz matrix of Markov parameters,
   ``G[i, j] = h_{r+i-j}``: input samples ``u(0..N-1)`` map to output samples ``y(r..N-1+r)``.
2. Sums, products and inverses of causal Toeplitz operators stay causal Toeplitz: the
   first-column algebra agrees with dense matrix algebra to rounding.
3. The structured matvec ``G @ u`` is the same trial as a time-domain simulation with
   python-control's ``forced_response`` (shifted by r samples).
4. Every eigenvalue of a causal Toeplitz operator is its diagonal ``t0``.

Run: ``python examples/lifting_and_toeplitz.py [OUTPUT_DIR]`` (or set
``LIFTEDILC_EXAMPLES_OUT``; default ``./examples-out``).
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
from liftedilc.lifting import discretize  # noqa: E402


def output_dir() -> Path:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else
               os.environ.get("LIFTEDILC_EXAMPLES_OUT", "examples-out"))
    out.mkdir(parents=True, exist_ok=True)
    return out


def main() -> None:
    out = output_dir()
    dt, N = 0.01, 200

    # A lightly damped second-order plant and a first-order filter, both continuous.
    plant = ct.tf([100.0], [1.0, 2.0, 100.0])
    filt = ct.tf([5.0], [1.0, 5.0])
    G = li.lift(plant, N, dt=dt)
    F = li.lift(filt, N, dt=dt)
    print(f"1. lifted plant: {G!r}")
    print(f"   shift r = {G.shift}: u(0..{N - 1}) -> y({G.shift}..{N - 1 + G.shift})")
    print(f"   first Markov parameters h_1.. = {np.array2string(G.column[:4], precision=4)}")

    # 2. The algebra on first columns against dense matrices.
    Gd, Fd = G.to_dense(), F.to_dense()
    checks = {
        "G + F": ((G + F).to_dense(), Gd + Fd),
        "G @ F": ((G @ F).to_dense(), Gd @ Fd),
        "F @ G (commutes)": ((F @ G).to_dense(), Gd @ Fd),
        "(I + G F)^-1": ((li.CausalToeplitz.identity(N) + G @ F).inverse().to_dense(),
                         np.linalg.inv(np.eye(N) + Gd @ Fd)),
    }
    print("2. causal Toeplitz algebra vs dense (max |difference| / max |dense|):")
    for name, (structured, dense) in checks.items():
        rel = np.max(np.abs(structured - dense)) / np.max(np.abs(dense))
        print(f"   {name:18s} {rel:.1e}")

    # 3. Structured matvec against a time-domain simulation of the sampled plant.
    t = dt * np.arange(N + 1)
    u = np.sin(2 * np.pi * 1.5 * t[:N]) * (t[:N] < 1.2)
    y_lift = G @ u
    sysd = discretize(plant, dt=dt)
    resp = ct.forced_response(sysd, T=t, U=np.append(u, 0.0))
    y_sim = np.asarray(resp.outputs)[G.shift:G.shift + N]
    err = np.max(np.abs(y_lift - y_sim)) / np.max(np.abs(y_sim))
    print(f"3. G @ u vs control.forced_response (shifted by r={G.shift}): "
          f"max relative difference {err:.1e}")

    # 4. Eigenvalues equal the diagonal: a triangular matrix with constant diagonal.
    T = li.CausalToeplitz.identity(N) - G * (0.5 / G.t0)
    sec = T.to_dense()[:40, :40]
    eig = np.linalg.eigvals(sec)
    bumped = sec.copy()
    bumped[0, -1] += 1e-12  # one tiny entry breaks the triangular structure
    eig_bumped = np.linalg.eigvals(bumped)
    print(f"4. T = I - gamma G: diagonal t0 = {T.t0:.3f}, spectral radius "
          f"{T.spectral_radius():.3f}; dense eigenvalues of a 40x40 section: all within "
          f"{np.max(np.abs(eig - T.t0)):.1e} of t0")
    print(f"   perturb one corner entry by 1e-12: eigenvalues move up to "
          f"{np.max(np.abs(eig_bumped - T.t0)):.2f} away (the eigenvalue is 40-fold "
          "defective: the spectrum alone says little about the matrix)")

    # Timing: structured vs dense at a larger N, realized recursion vs FFT convolution.
    Nbig = 4096
    Gb = li.lift(plant, Nbig, dt=dt)
    x = np.random.default_rng(0).standard_normal(Nbig)
    tic = time.perf_counter()
    y_conv = Gb.matvec(x, method="convolution")
    t_conv = time.perf_counter() - tic
    tic = time.perf_counter()
    y_rec = Gb.matvec(x, method="recursion")
    t_rec = time.perf_counter() - tic
    dense = Gb.to_dense()
    tic = time.perf_counter()
    y_dense = dense @ x
    t_dense = time.perf_counter() - tic
    scale = np.linalg.norm(y_dense)
    print(f"   N = {Nbig}: convolution {t_conv * 1e3:.1f} ms (rel. error "
          f"{np.linalg.norm(y_conv - y_dense) / scale:.1e}), recursion {t_rec * 1e3:.1f} ms "
          f"(rel. error {np.linalg.norm(y_rec - y_dense) / scale:.1e}), dense matvec "
          f"{t_dense * 1e3:.1f} ms after forming {dense.nbytes / 2**20:.0f} MiB")
    del dense

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    im = axes[0].imshow(Gd[:60, :60], cmap="RdBu_r",
                        vmin=-np.abs(Gd).max(), vmax=np.abs(Gd).max())
    axes[0].set_title("lifted plant G (first 60 x 60 entries)")
    axes[0].set_xlabel("input sample j")
    axes[0].set_ylabel("output sample i (time (i + r) dt)")
    fig.colorbar(im, ax=axes[0], shrink=0.8)
    axes[1].plot(t[1:], y_sim, lw=3, alpha=0.5, label="control.forced_response")
    axes[1].plot(G.output_times(), y_lift, "k--", lw=1, label="lifted G @ u")
    axes[1].plot(G.input_times(), u, color="0.6", lw=1, label="input u")
    axes[1].set_xlabel("time [s]")
    axes[1].set_title("one trial: structured matvec = simulation")
    axes[1].legend()
    fig.tight_layout()
    path = out / "lifting_and_toeplitz.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"figure written: {path}")


if __name__ == "__main__":
    main()
