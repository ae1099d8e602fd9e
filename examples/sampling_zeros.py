"""Sampling zeros, the condition of the lifted plant, and why plant inversion explodes.

What a student should see:

1. Sampling a relative-degree-3 plant with a zero-order hold creates two zeros that tend to
   the roots of ``z^2 + 4 z + 1`` (-3.732 and -0.268) as ``dt -> 0``: the sampled plant is
   non-minimum phase, whatever the continuous plant's zeros (it has none here).
2. The smallest singular value of the lifted plant decays like ``3.73^-N``, so
   ``cond(G)`` grows like ``3.73^N``; dense SVD loses it at ``cond ~ 1e16``, the exact
   Toeplitz inverse keeps it.
3. ``G.inverse()`` warns with ``InverseGrowthWarning``: the inverse-model input for a smooth
   reference is a sign-alternating sequence growing like 3.73^k.
4. Maximum modulus: for *any* causal learning filter L, ``1 - G(z) L(z)`` equals 1 at the
   sampling zero ``z0 = -3.73`` outside the unit circle, so ``sup_w |1 - G L| >= 1`` and
   ``||I - G L||_2`` cannot drop below 1. A witness vector built from ``z0`` shows it.

Run: ``python examples/sampling_zeros.py [OUTPUT_DIR]`` (or set ``LIFTEDILC_EXAMPLES_OUT``;
default ``./examples-out``).
"""

from __future__ import annotations

import os
import sys
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import control as ct  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import liftedilc as li  # noqa: E402
from liftedilc.apps import amb  # noqa: E402


def output_dir() -> Path:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else
               os.environ.get("LIFTEDILC_EXAMPLES_OUT", "examples-out"))
    out.mkdir(parents=True, exist_ok=True)
    return out


def main() -> None:
    out = output_dir()
    plant = ct.tf([1.0], [1.0, 3.0, 3.0, 1.0])  # 1/(s+1)^3: relative degree 3, no zeros
    bearing = amb.amb_linear_model()  # voltage -> displacement: relative degree 3, unstable
    limit = np.sort(np.roots([1.0, 4.0, 1.0]))
    print(f"1. roots of z^2 + 4z + 1: {limit[0]:.4f}, {limit[1]:.4f}")
    dts = np.logspace(-4, 0, 9)
    zeros_plant = np.array([li.sampling_zeros(plant, dt=dt).real for dt in dts])
    for dt, z in zip(dts[::2], zeros_plant[::2], strict=True):
        print(f"   1/(s+1)^3, dt = {dt:7.1e} s: sampling zeros {z[0]:.4f}, {z[1]:.4f}")
    z_amb = li.sampling_zeros(bearing, dt=1e-5, input_indices=0).real
    print(f"   AMB voltage -> x, dt = 1e-5 s: sampling zeros {z_amb[0]:.4f}, {z_amb[1]:.4f}")

    # 2. sigma_min(G) and cond(G) against N: dense SVD against the exact Toeplitz inverse.
    dt = 0.01
    Ns = np.arange(4, 61, 4)
    cond_svd, cond_inv, inv_norm = [], [], []
    for N in Ns:
        G = li.lift(plant, int(N), dt=dt)
        Gd = G.to_dense()
        s = np.linalg.svd(Gd, compute_uv=False)
        cond_svd.append(s[0] / s[-1])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", li.InverseGrowthWarning)
            Ginv = G.inverse().to_dense()
        inv_norm.append(np.linalg.norm(Ginv, 2))
        cond_inv.append(s[0] * inv_norm[-1])
    cond_svd, cond_inv, inv_norm = np.array(cond_svd), np.array(cond_inv), np.array(inv_norm)
    # sigma_max grows only polynomially here; the geometric part is 1/sigma_min = ||G^-1||.
    rate = np.exp(np.polyfit(Ns[-6:], np.log(inv_norm[-6:]), 1)[0])
    print(f"2. cond(G) for 1/(s+1)^3 at dt = {dt}: N = {Ns[2]}: {cond_inv[2]:.2e}, "
          f"N = {Ns[-1]}: {cond_inv[-1]:.2e}; 1/sigma_min grows by {rate:.3f} per sample "
          f"(|z0| = {abs(li.sampling_zeros(plant, dt=dt)[0]):.3f})")
    print(f"   dense SVD says cond = {cond_svd[-1]:.1e} at N = {Ns[-1]}: it saturates near "
          "1/eps, the inverse does not")

    # 3. The exploding inverse: G^-1 r for a smooth reference.
    N = 60
    G = li.lift(plant, N, dt=dt)
    t = G.output_times()
    r = 1 - np.cos(np.pi * t / t[-1])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", li.InverseGrowthWarning)
        Ginv = G.inverse()
    grew = [w for w in caught if issubclass(w.category, li.InverseGrowthWarning)]
    print(f"3. G.inverse() warned: {bool(grew)}")
    if grew:
        print(f"   InverseGrowthWarning: {grew[0].message}")
    u_inv = Ginv @ r
    print(f"   inverse-model input for a smooth reference of size 2: max |u| = "
          f"{np.max(np.abs(u_inv)):.2e}, signs alternate: "
          f"{bool(np.all(np.diff(np.sign(u_inv[-10:])) != 0))}")

    # 4. Maximum modulus: the best causal FIR inverse still leaves ||I - G L||_2 >= 1.
    n_taps = 20
    h = G.column
    H = np.column_stack([np.concatenate([np.zeros(j), h[:N - j]]) for j in range(n_taps)])
    weight = np.sqrt(N - np.arange(N))  # ||T||_F^2 = sum_k (N - k) t_k^2
    delta = np.zeros(N)
    delta[0] = 1.0
    taps = np.linalg.lstsq(weight[:, None] * H, weight * delta, rcond=None)[0]
    L = li.CausalToeplitz(np.concatenate([taps, np.zeros(N - n_taps)]))
    T = li.CausalToeplitz.identity(N) - G @ L
    z0 = li.sampling_zeros(plant, dt=dt)[0].real
    w = (1.0 / z0) ** np.arange(N)  # the geometric sequence of the zero outside the circle
    ratio = np.linalg.norm(T.rmatvec(w)) / np.linalg.norm(w)
    norm2 = np.linalg.norm(T.to_dense(), 2)
    omega = np.linspace(0, np.pi, 4097)
    symbol = np.exp(-1j * np.outer(omega, np.arange(N))) @ T.column
    t_at_z0 = np.polyval(T.column[::-1], 1.0 / z0)
    print(f"4. least-squares causal L ({n_taps} taps): ||I - G L||_F / sqrt(N) = "
          f"{np.linalg.norm(T.to_dense()) / np.sqrt(N):.3f}, but ||I - G L||_2 = {norm2:.6f}")
    print(f"   (1 - G L)(z0) at z0 = {z0:.4f}: {t_at_z0:.6f};  max_w |1 - G L| = "
          f"{np.max(np.abs(symbol)):.4f};  witness ||T^T w|| / ||w|| = {ratio:.6f}")
    print("   -> no causal L makes I - G L a contraction; lead taps with a pre-actuated "
          "input window are needed")

    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    ax = axes[0, 0]
    ax.semilogx(dts, zeros_plant[:, 0], "o-", label="zero 1")
    ax.semilogx(dts, zeros_plant[:, 1], "s-", label="zero 2")
    for z in limit:
        ax.axhline(z, color="k", ls=":", lw=0.8)
    ax.set_xlabel("sample time dt [s]")
    ax.set_title(r"sampling zeros of $1/(s+1)^3$ (ZOH) $\to$ roots of $z^2+4z+1$")
    ax.legend()
    ax = axes[0, 1]
    ax.semilogy(Ns, cond_inv, "o-", label=r"$\sigma_{max}(G)\,\|G^{-1}\|_2$ (exact inverse)")
    ax.semilogy(Ns, cond_svd, "x--", label="dense SVD")
    ax.semilogy(Ns, cond_inv[0] * abs(limit[0]) ** (Ns - Ns[0]), "k:", label=r"$3.73^N$")
    ax.set_xlabel("trial length N")
    ax.set_title("cond(G)")
    ax.legend()
    ax = axes[1, 0]
    ax.semilogy(np.abs(Ginv.column) * G.t0, ".-")
    ax.set_xlabel("k")
    ax.set_title(r"$|h_1 \cdot (G^{-1})_{k,0}|$: the inverse's impulse response")
    ax = axes[1, 1]
    ax.plot(omega, np.abs(symbol), label=r"$|1 - G L|$ on $|z| = 1$")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlabel(r"$\omega$ [rad/sample]")
    ax.set_title("best causal FIR inverse: peak at least 1 (maximum modulus)")
    ax.legend()
    fig.tight_layout()
    path = out / "sampling_zeros.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"figure written: {path}")


if __name__ == "__main__":
    main()
