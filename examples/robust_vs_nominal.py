"""A learning filter an engineer can run: robust Q-filtered ILC against the v0.1 design.

The bearing (``liftedilc.apps.amb``) in its inner loop (all poles at -2000 1/s, Tustin),
ILC on the setpoint, Ts = 10 us, N = 1000. What a student should see:

1. The v0.1-style design (``synthesize_learning_filter``: contraction ``|1 - G L| < 1`` at
   every frequency on the nominal plant set, 40 lead + 40 causal taps, no Q-filter) inverts
   the loop up to Nyquist. One sample of unmodelled delay makes ``sup |1 - G L| > 1``
   (divergent), and white sensor noise of 0.1 um rms turns into an absurd voltage.
2. The robust design (``synthesize_robust_filter`` through ``design_robust_bearing``: a
   zero-phase Butterworth Q-filter and an L proven robust monotonic for mass x0.7..x1.8,
   R -20..+25 %, an amplifier pole at 5 kHz, one sample of delay in the loop and one of
   the ILC signal, plus an unmodelled lag at 20 kHz) gives up learning above its cutoff:
   it survives the delay and the noise, at the price of a converged error that is not
   zero (``|1 - Q| / |1 - Q (1 - G L)|``). Its finite-window map ``T_u`` at N = 1000 is
   certified too (the frequency condition alone does not imply it: see
   ``docs/theory/robust-ilc.md``, the window's truncated edge).
3. The trade-off: a wider Q learns more of the reference but is harder to make robust.

Run: ``python examples/robust_vs_nominal.py [OUTPUT_DIR]`` (or set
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
import scipy.signal as sig  # noqa: E402

from liftedilc.apps.amb import paper_harmonic_reference  # noqa: E402
from liftedilc.apps.amb import robust as ar  # noqa: E402
from liftedilc.errors import NumericalError  # noqa: E402
from liftedilc.laws import FIRLaw  # noqa: E402
from liftedilc.robust import robust_condition  # noqa: E402
from liftedilc.synthesis import synthesize_learning_filter  # noqa: E402
from liftedilc.uncertainty import InputDelay  # noqa: E402

DT, N = 1e-5, 1000
SIGMA = ar.AMB_NOISE_SIGMA
CUTOFFS = (1400.0,)     # the shipped design sweeps 700, 1000, 1400 Hz and picks 1400 (docs)
TRIALS = 30
NOISE_TRIALS = 50


def output_dir() -> Path:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else
               os.environ.get("LIFTEDILC_EXAMPLES_OUT", "examples-out"))
    out.mkdir(parents=True, exist_ok=True)
    return out


def v01_design():
    """40 lead + 40 causal taps, contraction on the nominal loop and the corners of the
    v0.1 set (mass x0.9..x1.1, R x0.8..x1.25), as ``liftedilc synthesize`` did (grid 512
    here instead of 2048 to keep the script short: the objective moves by 4e-4)."""
    plants = [ar.bearing_loop(m, r).setpoint_to_x
              for m, r in [(1.0, 1.0), (0.9, 0.8), (0.9, 1.25), (1.1, 0.8), (1.1, 1.25)]]
    return synthesize_learning_filter(plants, 40, 40, dt=DT, grid=512)


def f_values(Qabs, taps, lead, g, w):
    """``|Q| |1 - g L|`` for one lifted member response ``g`` at ``w``."""
    Lw = np.exp(-1j * np.outer(w, np.arange(len(taps)) - lead)) @ taps
    return Qabs * np.abs(1 - g * Lw)


def lifted_response(loop, w, delay=0):
    """``z^r T(z)`` (the lifted shift r = 1) with ``delay`` extra samples."""
    T = np.asarray(ct.frequency_response(loop.setpoint_to_x, w / DT).complex).ravel()
    return np.exp(1j * w * (1 - delay)) * T


def main() -> None:
    out = output_dir()
    r = paper_harmonic_reference(N, dt=DT, amplitude=ar.AMB_REFERENCE_AMPLITUDE)
    nominal = ar.bearing_loop()
    t0 = time.perf_counter()
    old = v01_design()
    t_old = time.perf_counter() - t0
    t0 = time.perf_counter()
    new, unc, loops = ar.design_robust_bearing(q_cutoffs_hz=CUTOFFS)
    t_new = time.perf_counter() - t0
    print(f"bearing loop, ILC on the setpoint, Ts = {DT:g} s, N = {N}; reference 10 um "
          f"harmonic (1.3 % of the air gap); sensor noise {SIGMA:g} m rms")
    print(f"v0.1 design: {old.taps.size} taps (lead {old.lead}), max|1 - G L| = "
          f"{old.objective:.4f} on its 5 plants, max|L| = {old.offgrid.gain_max:.3g} "
          f"({t_old:.1f} s)")
    print(f"robust design: Q zero-phase Butterworth |F|^2, order {new.q_order}, cutoff "
          f"{new.q_cutoff_hz:g} Hz; L {new.taps.size} taps (lead {new.lead}), max|L| "
          f"{np.abs(np.fft.rfft(new.taps, 8192)).max():.3g} ({t_new:.1f} s: "
          f"{len(loops) + 1} loops x 2 ILC delays checked)")

    # 1. robust condition
    old_delay = robust_condition(nominal.setpoint_to_x, 1.0, (old.taps, old.lead),
                                 [InputDelay(1)], dt=DT, margins=False)
    old_full = robust_condition(nominal.setpoint_to_x, 1.0, (old.taps, old.lead), unc, dt=DT,
                                margins=False, decide=True)
    chk = new.check
    print("1. robust monotonic convergence, sup_w |Q| (|1 - G_m L| + |G_m L| W) < 1:")
    print(f"   v0.1, one sample of ILC delay: {old_delay.upper:.4f} "
          f"({old_delay.worst.label}) -> {'holds' if old_delay.holds else 'FAILS'}")
    print(f"   v0.1, the robust design's uncertainty: >= {old_full.worst.grid_max:.4g} "
          f"({old_full.worst.label}) -> {'holds' if old_full.holds else 'FAILS'}")
    print(f"   robust design: {chk.upper:.4f} < 1 (worst: {chk.worst.label}) -> "
          f"{'PROVEN' if chk.holds else 'fails'}; delay margin {chk.margins['delay_margin']} "
          f"samples, gain margin [{chk.margins['gain_margin'][0]:.3g}, "
          f"{chk.margins['gain_margin'][1]:.4g}], robust margin "
          f"{chk.margins['robust_margin']:.4f}")

    print(f"   robust design, finite window N = {N}: " + "; ".join(
        f"{lab}: ||T_u||_2 <= {c.upper:.4f}" for lab, c in new.window[:2])
        + f"; worst of {len(new.window)} certified maps {max(c.upper for _, c in new.window):.4f}")

    # 2. noise, lifted (Lyapunov) over the pre-actuated window, and a noisy run
    maps = ar.bearing_maps(nominal, N, old.lead)
    noise_new = ar.noise_figures(new.law(N), ar.bearing_maps(nominal, N, new.lead), SIGMA)
    print("2. white sensor noise: trial-stationary rms (lifted, exact for the window):")
    print(f"   robust  applied voltage {noise_new.rms['voltage']:.4g} V (feedback alone "
          f"{noise_new.rms['voltage (feedback only)']:.3g} V), setpoint correction "
          f"{noise_new.rms['input']:.3g} m, tracking error {noise_new.rms['error']:.3g} m")
    try:
        ar.noise_figures(FIRLaw(old.taps, old.lead, N), maps, SIGMA)
    except NumericalError as exc:
        print(f"   v0.1    no stationary covariance: {str(exc)[:60]}... (I - L G_e has the "
              f"eigenvalue 1 on the {old.lead}-dimensional null space of G_e: without Q "
              "the input random-walks there)")
    for name, design in (("v0.1", old), ("robust", new)):
        run = ar.simulate_bearing(design, np.zeros(N + 1), NOISE_TRIALS, loop=nominal,
                                  sigma=SIGMA, seed=4)
        v = np.sqrt(np.mean(run.voltage**2, axis=1))
        print(f"   {name:7s} simulated, noise only: voltage rms trial 1 {v[1]:.3g} V, trial "
              f"{NOISE_TRIALS} {v[-1]:.3g} V (mean of trials 10..{NOISE_TRIALS}: "
              f"{np.sqrt(np.mean(run.voltage[10:] ** 2)):.4g} V)")

    # 3. trials in the time domain: nominal, one sample of ILC delay, sensor noise
    cases = {"nominal": {}, "ILC delay 1": {"ilc_delay": 1}, "sensor noise": {"sigma": SIGMA}}
    norms = {}
    for name, design in (("v0.1", old), ("robust", new)):
        for case, kw in cases.items():
            run = ar.simulate_bearing(design, r, TRIALS, loop=nominal, seed=3, **kw)
            norms[(name, case)] = (run.rms("error"), float(np.max(np.abs(run.voltage))))
    print(f"3. rms tracking error (true r - x) after {TRIALS} trials, sample by sample; "
          "peak voltage over all trials:")
    for (name, case), (e, vpk) in norms.items():
        print(f"   {name:7s} {case:13s} {e[0]:.3e} m -> {e[-1]:.3e} m, peak {vpk:.3g} V")
    dec = list(new.tradeoff)
    print("4. trade-off (robust design): " + "; ".join(
        f"{p.cutoff_hz:g} Hz: robust bound {p.robust_upper:.4f}, converged-error factor "
        f"(max over {ar.ROBUST_BAND_HZ[0]:g}-{ar.ROBUST_BAND_HZ[1]:g} Hz) "
        f"{p.converged_error:.3g}" for p in dec))

    _figures(out, new, old, nominal, loops, norms)


def _figures(out: Path, new, old, nominal, loops, norms) -> None:
    fig = new.plot()
    fig.savefig(out / "robust_vs_nominal_tradeoff.png", dpi=110)
    plt.close(fig)

    w = np.geomspace(2 * np.pi * 20 * DT, np.pi, 1500)
    f_hz = w / (2 * np.pi * DT)
    num, den = (np.ravel(v) for v in ct.tfdata(new.Q_forward)[:2])
    q = np.abs(sig.freqz(num, den, worN=w)[1]) ** 2
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.2))
    for delay, ls in ((0, "-"), (1, "--")):
        g = lifted_response(nominal, w, delay)
        axes[0].loglog(f_hz, f_values(1.0, old.taps, old.lead, g, w), ls, color="C3",
                       label=f"v0.1, |1 - G L|, ILC delay {delay}")
        axes[0].loglog(f_hz, f_values(q, new.taps, new.lead, g, w), ls, color="C0",
                       label=f"robust, |Q (1 - G L)|, ILC delay {delay}")
    axes[0].axhline(1.0, color="k", lw=0.8)
    axes[0].set_ylim(1e-4, 5)          # Q = |F|^2 has its zero at Nyquist
    axes[0].set_xlabel("frequency [Hz]")
    axes[0].set_title("nominal loop: the trial map's symbol")
    axes[0].legend(fontsize=7)
    worst_old, worst_new = np.zeros(w.size), np.zeros(w.size)
    for lp in [nominal, *loops]:
        for delay in (0, 1):
            g = lifted_response(lp, w, delay)
            worst_old = np.maximum(worst_old, f_values(1.0, old.taps, old.lead, g, w))
            worst_new = np.maximum(worst_new, f_values(q, new.taps, new.lead, g, w))
    axes[1].loglog(f_hz, worst_old, color="C3", label="v0.1 (no Q)")
    axes[1].loglog(f_hz, worst_new, color="C0", label=f"robust (Q at {new.q_cutoff_hz:g} Hz)")
    axes[1].axhline(1.0, color="k", lw=0.8)
    axes[1].set_ylim(1e-4, 5)
    axes[1].set_xlabel("frequency [Hz]")
    axes[1].set_title(f"max over {2 * (len(loops) + 1)} members of |Q (1 - G_m L)|")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "robust_vs_nominal_condition.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for (name, case), (e, _) in norms.items():
        ax.semilogy(e, "-" if name == "robust" else "--", label=f"{name}, {case}")
    ax.set_xlabel("trial")
    ax.set_ylabel("rms tracking error [m]")
    ax.set_title("10 um harmonic reference, linear bearing, sample by sample")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "robust_vs_nominal_trials.png", dpi=110)
    plt.close(fig)
    print(f"figures written: {out}/robust_vs_nominal_*.png")


if __name__ == "__main__":
    main()
