"""Convex synthesis of FIR learning filters, certified, nominal and robust.

What a student should see:

1. On a ZOH-sampled plant of relative degree 3 a *causal* learning filter cannot beat
   ``sup_w |1 - G L| = 1`` (the sampling zero outside the unit circle; maximum modulus):
   the synthesis warns with ``CausalLimitWarning`` and ends at 1.0000.
2. Lead (non-causal) taps with a pre-actuated input window escape that limit, and the
   certificate at the user's N confirms the design; the *same* taps applied in a truncated
   window (input and error share the window) are not monotonic at all.
3. Without a gain bound the best filter amplifies noise enormously; bounding
   ``max_w |L(e^jw)|`` trades convergence speed for noise amplification.
4. A design for one plant can fail on a nearby plant; a robust design over a small plant
   set holds on a denser check set.

Run: ``python examples/convex_synthesis.py [OUTPUT_DIR]`` (or set
``LIFTEDILC_EXAMPLES_OUT``; default ``./examples-out``).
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
from liftedilc import synthesis as sy  # noqa: E402
from liftedilc.errors import CausalLimitWarning  # noqa: E402

DT = 0.1          # sample time [s]
N_CERT = 200      # trial length at which designs are certified
CAUSAL, LEAD = 24, 8


def output_dir() -> Path:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else
               os.environ.get("LIFTEDILC_EXAMPLES_OUT", "examples-out"))
    out.mkdir(parents=True, exist_ok=True)
    return out


def plant(tau: float = 1.0) -> ct.TransferFunction:
    """``1/(tau s + 1)^3``: relative degree 3, stable."""
    return ct.tf([1.0], [tau**3, 3 * tau**2, 3 * tau, 1.0])


def residual(design, system, omega):
    """``|1 - G(e^jw) L(e^jw)|`` of a design on one plant."""
    G = li.lift(system, 1, dt=DT)
    Gw = np.array([complex(ct.evalfr(G.system, np.exp(1j * w))) for w in omega])
    Gw = Gw * np.exp(1j * omega * G.shift)  # the lifted (shifted) plant z^r G(z)
    Lw = li.operators.fir_frequency_response(design.taps, design.lead, omega)
    return np.abs(1 - Gw * Lw)


def main() -> None:
    out = output_dir()
    print(f"plant 1/(s+1)^3, ZOH at dt = {DT} s; sampling zeros "
          + ", ".join(f"{z.real:.4f}" for z in li.sampling_zeros(plant(), dt=DT)))

    # 1. causal only
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        causal = sy.synthesize_learning_filter(plant(), causal_taps=CAUSAL, lead=0, dt=DT)
    limit = [w for w in caught if issubclass(w.category, CausalLimitWarning)]
    print(f"1. causal, {CAUSAL} taps: objective max_w |1 - G L| = {causal.objective:.7f}; "
          f"CausalLimitWarning: {bool(limit)}")
    if limit:
        print(f"   {str(limit[0].message)[:150]}...")
    cert = sy.certify_design(causal, N_CERT)
    print(f"   certificate at N = {N_CERT}: {cert.verdict}, "
          f"{cert.lower:.10f} <= ||T||_2 <= {cert.upper:.10f}")

    # 2. lead taps, pre-actuated vs truncated window
    lead = sy.synthesize_learning_filter(plant(), causal_taps=CAUSAL, lead=LEAD, dt=DT)
    cert = sy.certify_design(lead, N_CERT)
    trunc = sy.certify_design(lead, N_CERT, window="truncated")
    print(f"2. {LEAD} lead + {CAUSAL} causal taps: objective {lead.objective:.3e} "
          f"(off-grid check {lead.offgrid.worst:.3e}), max |L| = {lead.offgrid.gain_max:.0f}")
    print(f"   pre-actuated window, N = {N_CERT}: {cert.verdict}, ||T||_2 <= {cert.upper:.3e} "
          f"(exact Toeplitz section: {cert.exact_toeplitz})")
    print(f"   truncated window, same taps:  {trunc.verdict}, ||T||_2 >= {trunc.lower:.1f}")

    # 3. noise amplification vs convergence
    bounds = (1000.0, 100.0, 30.0, 10.0)
    tradeoff = []
    for gb in bounds:
        d = sy.synthesize_learning_filter(plant(), causal_taps=CAUSAL, lead=LEAD, dt=DT,
                                          gain_bound=gb)
        tradeoff.append(d)
    print("3. gain bound max|L| -> objective: " + ", ".join(
        f"{gb:g} -> {d.objective:.4f}" for gb, d in zip(bounds, tradeoff, strict=True)))
    print("   the worst frequency is then near Nyquist, where the plant has almost no gain: "
          "a Q-filter (weight Q=) stops learning there")

    # 4. nominal vs robust
    taus_design = (0.8, 1.0, 1.25)
    taus_check = np.linspace(0.7, 1.35, 14)
    check = [plant(x) for x in taus_check]
    nominal = sy.synthesize_learning_filter(plant(), causal_taps=CAUSAL, lead=LEAD, dt=DT,
                                            gain_bound=100.0, check_plants=check)
    robust = sy.synthesize_learning_filter([plant(x) for x in taus_design], causal_taps=CAUSAL,
                                           lead=LEAD, dt=DT, gain_bound=100.0,
                                           check_plants=check)
    worst_n = int(nominal.plant_check.worst_index)
    print(f"4. gain bound 100, checked on tau = {taus_check[0]:.2f} .. {taus_check[-1]:.2f} "
          f"({len(check)} plants):")
    print(f"   nominal design (tau = 1): worst {nominal.plant_check.worst:.4f} "
          f"at tau = {taus_check[worst_n]:.2f}")
    print(f"   robust design (tau = {taus_design}): worst "
          f"{robust.plant_check.worst:.4f}")
    worst_r = int(robust.plant_check.worst_index)
    cert = sy.certify_design(robust, N_CERT, plants=[check[worst_r], check[0]])
    print(f"   robust design certified at N = {N_CERT} on its worst check plant and on "
          f"tau = {taus_check[0]:.2f}: {cert.verdict}, ||T||_2 <= {cert.upper:.4f}")

    omega = np.linspace(1e-3, np.pi, 800)
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    axes[0].semilogy(omega, residual(causal, plant(), omega), label="causal (24 taps)")
    axes[0].semilogy(omega, residual(lead, plant(), omega), label="8 lead + 24 causal")
    for gb, d in zip(bounds[::3], tradeoff[::3], strict=True):
        axes[0].semilogy(omega, residual(d, plant(), omega), label=f"lead, max|L| <= {gb:g}")
    axes[0].axhline(1.0, color="k", lw=0.8)
    axes[0].set_xlabel(r"$\omega$ [rad/sample]")
    axes[0].set_title(r"$|1 - G L|$: the causal limit and lead taps")
    axes[0].legend(fontsize=8)
    axes[1].semilogx(bounds, [d.objective for d in tradeoff], "o-")
    axes[1].set_xlabel(r"gain bound on $\max_\omega |L|$")
    axes[1].set_ylabel(r"$\max_\omega |1 - G L|$")
    axes[1].set_title("noise amplification vs convergence")
    axes[2].plot(taus_check, nominal.plant_check.per_plant, "o-", label="nominal design")
    axes[2].plot(taus_check, robust.plant_check.per_plant, "s-", label="robust design")
    for x in taus_design:
        axes[2].axvline(x, color="0.8", lw=0.8)
    axes[2].axhline(1.0, color="k", lw=0.8)
    axes[2].set_xlabel(r"plant time constant $\tau$")
    axes[2].set_title(r"$\max_\omega |1 - G_\tau L|$ on the check set")
    axes[2].legend(fontsize=8)
    fig.tight_layout()
    path = out / "convex_synthesis.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"figure written: {path}")


if __name__ == "__main__":
    main()
