"""Composite ESO-ILC against classical ILC on the AMB, like the paper's Figs. 2 and 3.

What a student should see:

1. The working ("physical") design: a pole-placement inner loop stabilizes the unstable
   bearing, ILC corrects the inner loop's setpoint with the learning filter
   ``Q = (Gc^T Gc + beta I)^-1 Gc^T``, and an ESO with a filtered compensation ``T_f``
   rejects the measured disturbance.
2. Composite and classical ILC have the *same* trial map ``T`` (to rounding): the observer
   changes only the forcing ``F_d (d_k - d_{k-1})``.
3. Trajectories at trials k = 2, 5, 10, 30 for the step and the harmonic reference: both
   schemes learn at the same rate; at the paper's disturbance amplitude their difference
   is nanometres.
4. The disturbance-induced error: the composite scheme shrinks it, most at the end of a
   trial once the observer has converged.
5. The lifted recursion agrees with a sample-by-sample time-domain simulation.

Run: ``python examples/composite_vs_classical.py [OUTPUT_DIR]`` (or set
``LIFTEDILC_EXAMPLES_OUT``; default ``./examples-out``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import liftedilc as li  # noqa: E402
from liftedilc.apps import amb  # noqa: E402

N, DT = 1000, 1e-5          # trial t in [0, 0.01] s
BETA = 1e-4                 # regularization of the learning filter
TRIALS = 30
SHOW = (2, 5, 10, 30)       # the paper's trials
DISTURBANCE_AMPLITUDE = 1.0  # 1.0 = the paper's d_k(t); try 1000 to see it in the plots


def output_dir() -> Path:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else
               os.environ.get("LIFTEDILC_EXAMPLES_OUT", "examples-out"))
    out.mkdir(parents=True, exist_ok=True)
    return out


def build_schemes():
    """The physical composite scheme and its classical twin."""
    feedback = amb.amb_feedback(dt=DT)  # all five closed-loop poles near -2000 1/s
    probe = amb.amb_scheme(li.current_iteration_law(None, None, N, dt=DT), dt=DT,
                          feedback=feedback, name="probe")
    Gc = probe.trial_map().maps.H.to_dense()  # setpoint -> displacement, loop closed
    Q = np.linalg.solve(Gc.T @ Gc + BETA * np.eye(N), Gc.T)  # never G^-1
    law = li.current_iteration_law(None, Q, N, dt=DT)  # P = 0: no current-trial term
    composite = amb.amb_scheme(law, dt=DT, feedback=feedback, observer=amb.amb_eso(dt=DT),
                              compensation=amb.amb_compensation_gain("filtered", dt=DT),
                              name="composite ESO-ILC")
    return feedback, composite, composite.classical()


def print_design(feedback, composite, tm_c, tm_k) -> None:
    """Items 1 and 2: the design, and the trial map both schemes share."""
    poles = feedback.discrete_poles_s
    print("1. physical design on the default AMB preset, Ts = 1e-5 s, N = 1000")
    print(f"   inner controller q = {np.array2string(feedback.q, precision=5)}, "
          f"p = {np.array2string(feedback.p, precision=5)}")
    print(f"   discrete closed-loop poles (1/s): real parts {poles.real.min():.0f} .. "
          f"{poles.real.max():.0f}")
    eso = composite.observer
    print(f"   ESO gain L = {np.array2string(eso.L, precision=5)}, "
          f"|eigenvalues| <= {np.max(np.abs(eso.eigenvalues)):.6f}")
    print(f"   compensation T_f(s) = -(R + Ls s/(tau s + 1))/ki, tau = "
          f"{composite.compensation.tau:g} s")
    T_c, T_k = np.asarray(tm_c.T), np.asarray(tm_k.T)
    norm_T = np.linalg.norm(T_c, 2)
    print(f"2. ||T||_2 = {norm_T:.12f} (dense); composite and classical T differ by "
          f"{np.max(np.abs(T_c - T_k)):.1e} (max entry)")


def run_trials(tm_c, tm_k, refs: dict, dist) -> dict:
    """Item 3: lifted trials of both schemes (and without disturbance) on each reference."""
    hist = {}
    for name, r in refs.items():
        hist[name] = {
            "classical": li.simulate_lifted(tm_k, r, dist, trials=TRIALS),
            "composite": li.simulate_lifted(tm_c, r, dist, trials=TRIALS),
            "no disturbance": li.simulate_lifted(tm_c, r, None, trials=TRIALS),
        }
        nc = hist[name]["classical"].norms()
        nm = hist[name]["composite"].norms()
        print(f"3. {name} reference: ||e_k||_2 [m] classical / composite")
        for k in SHOW:
            print(f"     k = {k:2d}: {nc[k]:.4e} / {nm[k]:.4e}")
    return hist


def draw_trajectories(out: Path, t: np.ndarray, refs: dict, hist: dict) -> None:
    for name, r in refs.items():
        fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
        for ax, k in zip(axes.ravel(), SHOW, strict=True):
            ax.plot(1e3 * t, 1e3 * r, "k:", lw=1, label="reference")
            for label, style in (("classical", "C0-"), ("composite", "C3--")):
                y = r[1:] - hist[name][label].errors[k]
                ax.plot(1e3 * t[1:], 1e3 * y, style, lw=1.2, label=f"{label} ILC")
            ax.set_title(f"k = {k}")
            ax.set_ylabel("x [mm]")
        for ax in axes[1]:
            ax.set_xlabel("t [ms]")
        axes[0, 0].legend(fontsize=8)
        fig.suptitle(f"{name} reference: rotor position at trials k = 2, 5, 10, 30")
        fig.tight_layout()
        fig.savefig(out / f"composite_vs_classical_{name}.png", dpi=110)
        plt.close(fig)


def draw_disturbance(out: Path, t: np.ndarray, h: dict, part_k, part_c) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for label, style in (("classical", "C0o-"), ("composite", "C3s--")):
        axes[0].semilogy(h[label].norms(), style, ms=3, label=f"{label} ILC")
    axes[0].set_xlabel("trial k")
    axes[0].set_ylabel(r"$\|e_k\|_2$ [m]")
    axes[0].set_title("harmonic reference: error norm per trial")
    axes[0].legend()
    axes[1].semilogy(1e3 * t[1:], np.abs(part_k) + 1e-18, "C0-", lw=1, label="classical ILC")
    axes[1].semilogy(1e3 * t[1:], np.abs(part_c) + 1e-18, "C3-", lw=1, label="composite ESO-ILC")
    axes[1].set_xlabel("t [ms]")
    axes[1].set_ylabel("|disturbance-induced error| [m]")
    axes[1].set_title(f"trial k = {TRIALS}")
    axes[1].legend()
    fig.tight_layout()
    fig.savefig(out / "composite_vs_classical_disturbance.png", dpi=110)
    plt.close(fig)


def main() -> None:
    out = output_dir()
    feedback, composite, classical = build_schemes()
    tm_c, tm_k = composite.trial_map(), classical.trial_map()
    print_design(feedback, composite, tm_c, tm_k)

    t = DT * np.arange(N + 1)
    refs = {"step": amb.paper_step_reference(N, dt=DT),
            "harmonic": amb.paper_harmonic_reference(N, dt=DT)}
    dist = amb.PaperDisturbance(amplitude=DISTURBANCE_AMPLITUDE)
    hist = run_trials(tm_c, tm_k, refs, dist)

    # Disturbance-induced part of the error: with minus without the disturbance.
    h = hist["harmonic"]
    part_k = h["classical"].errors[TRIALS] - h["no disturbance"].errors[TRIALS]
    part_c = h["composite"].errors[TRIALS] - h["no disturbance"].errors[TRIALS]
    print(f"4. disturbance-induced error at k = {TRIALS} (amplitude {DISTURBANCE_AMPLITUDE:g} x "
          "the paper's):")
    print(f"     2-norm over the trial: classical {np.linalg.norm(part_k):.3e} m, composite "
          f"{np.linalg.norm(part_c):.3e} m")
    print(f"     at the end of the trial: classical {abs(part_k[-1]):.3e} m, composite "
          f"{abs(part_c[-1]):.3e} m")

    # Cross-check: the lifted recursion against the sample-by-sample simulation.
    r = refs["harmonic"]
    td = li.simulate_time_domain(composite, r, dist, trials=3)
    lf = li.simulate_lifted(tm_c, r, dist, trials=3)
    rel = np.max(np.abs(td.errors - lf.errors)) / np.max(np.abs(lf.errors))
    print(f"5. lifted recursion vs time-domain simulation (composite, 3 trials): max "
          f"difference {rel:.1e} relative")
    step_frac = refs["step"][0] / amb.AMB_DEFAULT.x0
    print(f"   note: the 0.5 mm step is {100 * step_frac:.0f} % of the air gap, far outside "
          "the linear model's range (see docs/amb-model.md)")

    draw_trajectories(out, t, refs, hist)
    draw_disturbance(out, t, h, part_k, part_c)
    print(f"figures written to {out}: composite_vs_classical_step.png, "
          "composite_vs_classical_harmonic.png, composite_vs_classical_disturbance.png")


if __name__ == "__main__":
    main()
