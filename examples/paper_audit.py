"""Audit of Tang et al. (2019): the published preset against the physical one.

What a student should see:

1. The paper's sign convention makes the (physically unstable) bearing stable.
2. With the paper's gains: the current-iteration feedback P leaves the loop unstable, the
   condition ``|(1 + Theta1 P)^-1 (1 - Theta1 Q)| <= R < 1`` fails at every frequency, the
   lifted trial map has ``rho(T) = 1 - 3e-13`` and ``||T||_2 > 1``, and the observer gain
   L is not Hurwitz.
3. The exact compensation of Eq. 33 (with the sign corrected) explodes once lifted; the
   filtered compensation does not.
4. The physical preset's trial map has ``||T||_2 <= 1`` by construction, equal to 1 to
   rounding: the certificate brackets it around 1 and says so. The nonlinear force law shows
   that the paper's 0.5 mm step lies far outside the linear range.

Run: ``python examples/paper_audit.py [OUTPUT_DIR]`` (or set ``LIFTEDILC_EXAMPLES_OUT``;
default ``./examples-out``).
"""

from __future__ import annotations

import os
import sys
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import liftedilc as li  # noqa: E402
from liftedilc.apps import amb  # noqa: E402
from liftedilc.apps.amb import presets as scenarios  # noqa: E402
from liftedilc.errors import SingularMarkovError  # noqa: E402


def output_dir() -> Path:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else
               os.environ.get("LIFTEDILC_EXAMPLES_OUT", "examples-out"))
    out.mkdir(parents=True, exist_ok=True)
    return out


def paper_state_matrix(p: amb.AMBParameters) -> np.ndarray:
    """Eq. 6 as printed: ``k_s = -(K/2) i0^2/x0^3``, ``k_i = (K/2) i0/x0^2``."""
    ks = -(p.K / 2) * p.i0**2 / p.x0**3
    ki = (p.K / 2) * p.i0 / p.x0**2
    return np.array([[0.0, 1.0, 0.0],
                     [2 * ks / p.mass, 0.0, 2 * ki / p.mass],
                     [0.0, -ki / p.Ls, -p.R / p.Ls]])


def fmt(z) -> str:
    return ", ".join(f"{complex(v).real:+.4g}" + (f"{complex(v).imag:+.4g}j"
                                                  if abs(complex(v).imag) > 1e-9 else "")
                     for v in z)


def print_sign(p: amb.AMBParameters) -> None:
    """Item 1: the printed sign convention makes the unstable bearing stable."""
    A, *_ = amb.amb_matrices(p)
    print("1. sign of the stiffness (Eqs. 3-6), default AMB parameters:")
    print(f"   as printed: poles {fmt(np.sort_complex(np.linalg.eigvals(paper_state_matrix(p))))}"
          " 1/s -> stable, contradicting the text")
    print(f"   corrected:  poles {fmt(np.sort_complex(np.linalg.eigvals(A)))} 1/s -> unstable")


def print_published(audit) -> None:
    """Item 2: the published gains, measured."""
    print("2. the published preset (P = 1.5 + 2.5/s, Q = 0.5 + 1/s, L = "
          f"{list(scenarios.PAPER_L)}):")
    print(f"   loop with P only: poles {fmt(audit.loop_poles_s)} 1/s")
    print(f"   -> {audit.loop_error}")
    print(f"   max over the grid of |(1 + Theta1 P)^-1 (1 - Theta1 Q)| = {audit.R_sup:.6f} "
          f"(min - 1 = {audit.R_grid[:, 1].min() - 1:.1e}: it tends to 1 as w -> inf): "
          "R < 1 is impossible")
    print(f"   lifted T on the raw plant, N = 1000: h1 = {audit.h1:.4e} m/V, q0 = {audit.q0}, "
          f"1 - rho(T) = {1 - audit.rho_T:.3e}, ||T||_2 = {audit.norm_T:.6f}")
    print(f"   ESO with the paper's L: eig(A~ - L C~) = {fmt(audit.observer_eigenvalues)}")
    print(f"   -> {audit.observer_error[:90]}...")


def compensations(physical, tm, n_short: int):
    """Item 3: the exact compensation, lifted, explodes; the filtered one does not."""
    N = physical.N
    comp_exact = amb.amb_compensation_gain("exact", dt=physical.dt)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", li.InverseGrowthWarning)
            comp_exact.operator(N, tm.maps.G, tm.maps.Gd)
        overflow = "no overflow"
    except SingularMarkovError as exc:
        overflow = f"SingularMarkovError: {str(exc)[:70]}..."
    G = li.lift(physical.plant(), n_short, dt=physical.dt, input_indices=0)
    Gd = li.lift(physical.plant(), n_short, dt=physical.dt, input_indices=1, shift=G.shift)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", li.InverseGrowthWarning)
        exact = comp_exact.operator(n_short, G, Gd)
    grew = any(issubclass(w.category, li.InverseGrowthWarning) for w in caught)
    filtered = physical.compensation.operator(n_short)
    print(f"3. exact compensation -G^-1 G_d, lifted: at N = {N}: {overflow}")
    print(f"   at N = {n_short}: max |column| = {np.max(np.abs(exact.column)):.3e} V/N "
          f"(InverseGrowthWarning: {grew}); filtered T_f: "
          f"{np.max(np.abs(filtered.column)):.3e} V/N")
    return exact, filtered


def print_physical(tm, N: int, p: amb.AMBParameters, x: np.ndarray, F_nl: np.ndarray) -> None:
    """Item 4: the physical preset's certificate and the range of the linear model."""
    # The dense SVD (N = 1000) gives both bounds; Lanczos would only repeat its witness.
    cert = li.certify(tm.T, lanczos=False, witness=False, label="tang2019-physical, classical")
    print(f"4. physical preset, N = {N}: verdict {cert.verdict!r}, "
          f"{cert.lower:.12f} <= ||T||_2 <= {cert.upper:.12f}")
    print("   T = beta (Gc Gc^T + beta I)^-1 is symmetric with eigenvalues in (0, 1]: the error "
          "never grows, but its norm is 1 to rounding (the sampling-zero direction of Gc is "
          "not learned), so no bound can prove < 1: 'inconclusive' is the honest verdict")
    i_step = np.argmin(np.abs(x - 0.5e-3))
    print(f"   at x = 0.5 mm ({100 * 0.5e-3 / p.x0:.0f} % of the gap): nonlinear force "
          f"{F_nl[i_step]:.1f} N, linear model {p.kx * x[i_step]:.1f} N")


def draw(path: Path, audit, physical, exact, filtered, p, x, F_nl) -> None:
    """The four panels of the audit figure."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    ax = axes[0, 0]
    ax.semilogx(audit.R_grid[:, 0], audit.R_grid[:, 1] - 1, "C3")
    ax.set_xlabel(r"$\omega$ [rad/s]")
    ax.set_ylabel(r"$|(1+\Theta_1 P)^{-1}(1-\Theta_1 Q)| - 1$")
    ax.set_title("the paper's R < 1 condition: never below 1")
    ax.set_yscale("symlog", linthresh=1e-12)
    ax = axes[0, 1]
    eig_paper = audit.observer_eigenvalues
    eig_design = np.log(physical.observer.eigenvalues.astype(complex)) / physical.dt
    ax.plot(eig_paper.real, eig_paper.imag, "rx", ms=9, label="paper's L (continuous)")
    ax.plot(eig_design.real, eig_design.imag, "bo", label="designed ESO (log z / Ts)")
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xlabel("Re [1/s]")
    ax.set_ylabel("Im [1/s]")
    ax.set_title("observer error eigenvalues")
    ax.legend(fontsize=8)
    ax = axes[1, 0]
    k = np.arange(len(exact.column))
    ax.semilogy(k, np.abs(exact.column) + 1e-300, label=r"exact $-G^{-1}G_d$")
    ax.semilogy(k, np.abs(filtered.column) + 1e-300, label=r"filtered $T_f$")
    ax.set_xlabel("k (samples)")
    ax.set_title("lifted compensation: impulse response")
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    ax.plot(1e3 * x, F_nl, label="nonlinear force (Eq. 3, corrected)")
    ax.plot(1e3 * x, p.kx * x, "--", label=r"linear $k_x x$")
    ax.axvline(0.5, color="0.5", lw=0.8)
    ax.set_xlabel("x [mm] (i = 0)")
    ax.set_ylabel("F [N]")
    ax.set_title("the 0.5 mm step is outside the linear range")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    out = output_dir()
    p = amb.AMB_DEFAULT
    print_sign(p)
    audit = scenarios.audit_published()
    print_published(audit)
    physical = scenarios.load_preset("tang2019-physical")
    tm = physical.trial_map("classical")
    n_short = 200  # short enough for the exploding inverse to stay finite
    exact, filtered = compensations(physical, tm, n_short)
    x = np.linspace(0.0, 0.6e-3, 61)
    F_nl = amb.magnetic_force(x, 0.0 * x, p)
    print_physical(tm, physical.N, p, x, F_nl)
    path = out / "paper_audit.png"
    draw(path, audit, physical, exact, filtered, p, x, F_nl)
    print(f"figure written: {path}")


if __name__ == "__main__":
    main()
