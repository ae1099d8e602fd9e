"""Rotor unbalance: learning on a machine that never resets.

The bearing (``liftedilc.apps.amb``) in its inner loop, Ts = 10 us, the rotor at 3000 rpm
with its centre of mass 1 um off the axis: an unbalance force ``m e Omega^2 sin(Omega t)``
(0.16 N) that repeats every revolution of exactly 2000 samples. The robust Q-filtered law
(``examples/data/unbalance_law.json``, made by ``design_robust_bearing``) learns one
revolution from the previous one, with the rotor's state carried over (no reset). What a
student should see:

1. Synchronized (one trial = one revolution = 2000 input samples): the unbalance
   response falls more than 10x below feedback alone in a few revolutions, on the
   nonlinear bearing, at a fraction of a volt.
2. The reset model (every revolution from rest) is the map a reset certificate is about;
   back to back the start of each revolution carries the end of the previous one.
3. Not synchronized (the engineer's case: 3000 rad/s, 9.55 revolutions per trial, the
   phase moves by -2.83 rad per trial): learning makes the error *worse* than feedback
   alone, and the toolkit says so (``NotTrialPeriodicWarning``) instead of certifying a
   map whose premise does not hold.

``--certify`` also certifies the law for the no-reset map (about 20-40 s: two dense
2000 x 2000 SVDs); ``docs/theory/no-reset.md`` quotes its numbers.

Run: ``python examples/unbalance.py [OUTPUT_DIR] [--certify]`` (or set
``LIFTEDILC_EXAMPLES_OUT``; default ``./examples-out``).
"""

from __future__ import annotations

import os
import sys
import time
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from liftedilc.apps.amb import unbalance as ub  # noqa: E402
from liftedilc.errors import NotTrialPeriodicWarning  # noqa: E402
from liftedilc.noreset import simulate_noreset  # noqa: E402
from liftedilc.periodic import check_trial_periodic, converged_error  # noqa: E402

LAW = Path(__file__).resolve().parent / "data" / "unbalance_law.json"
DT, N_IN = 1e-5, 2000
REVS = ub.UNBALANCE_REVOLUTIONS


def output_dir() -> Path:
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    out = Path(args[0] if args else os.environ.get("LIFTEDILC_EXAMPLES_OUT", "examples-out"))
    out.mkdir(parents=True, exist_ok=True)
    return out


def main() -> None:
    t0 = time.perf_counter()
    out = output_dir()
    law = ub.load_law(LAW, N_IN)
    model = ub.unbalance_model(law)
    sync = ub.unbalance_disturbance(ub.rad_per_s(ub.UNBALANCE_RPM))
    print(f"rotor at {ub.UNBALANCE_RPM:g} rpm: {sync.samples_per_period(dt=DT):g} samples per "
          f"revolution, unbalance force {sync.amplitude:.4g} N (1 um)")

    # 1. Synchronized, no reset, on the nonlinear bearing (one RK4 step per sample).
    learn = ub.run_back_to_back(law, sync, REVS, nonlinear=True, substeps=1)
    fb = ub.run_back_to_back(law, sync, REVS, nonlinear=True, learn=False, substeps=1)
    print(f"synchronized, nonlinear bearing: rms displacement {fb.rms[-1]:.3e} m feedback "
          f"only, {learn.rms[-1]:.3e} m after {REVS} revolutions of learning "
          f"({fb.rms[-1] / learn.rms[-1]:.1f}x lower); peak voltage "
          f"{learn.peak_voltage.max():.3g} V, peak current deviation "
          f"{learn.peak_current.max() * 1e3:.3g} mA")

    # 2. The same law on the reset model (every revolution from rest; linear, lifted).
    w = [sync.trial(k, N_IN, dt=DT, q=2) for k in range(REVS + 1)]
    reset = simulate_noreset(model, None, lambda k: w[0], REVS, reset=True)
    noreset = simulate_noreset(model, None, lambda k: w[k], REVS)

    # 3. Not synchronized: the engineer's rotor at 3000 rad/s (14.7 N).
    fast = ub.unbalance_disturbance(3000.0)
    res = converged_error(model, fast, trials=REVS, tail=5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", NotTrialPeriodicWarning)
        check_trial_periodic(fast, N_IN, dt=DT, result=res)
    for c in caught:
        print(f"warning: {c.message}")
    print(f"unsynchronized: {res.describe()}")

    fig, ax = plt.subplots(figsize=(7, 4.2))
    k = np.arange(REVS + 1)
    ax.semilogy(k, learn.error_rms, "o-", ms=3, label="no reset, synchronized (nonlinear)")
    ax.semilogy(k, fb.error_rms, "k--", label="feedback only (synchronized)")
    ax.semilogy(k, reset.rms(), "s-", ms=3, label="reset model: every revolution from rest")
    ax.semilogy(k, noreset.rms(), ":", label="no reset, lifted model (linear)")
    ax.semilogy(k, res.learning / res.feedback_only * fb.error_rms[-1], "^-", ms=3,
                label="unsynchronized, 3000 rad/s (relative to its feedback only)")
    ax.set_xlabel("revolution k")
    ax.set_ylabel("rms error on the law's window [m]")
    ax.set_title("unbalance: error per revolution")
    ax.legend(fontsize=7, loc="center right", framealpha=0.9)
    fig.tight_layout()
    fig.savefig(out / "unbalance_error_per_revolution.png", dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 3.5))
    t = np.arange(1, law.N + 1) * DT * 1e3
    ax.plot(t, -fb.errors[-1] * 1e9, "k--", label="feedback only")
    ax.plot(t, -learn.errors[-1] * 1e9, label=f"after {REVS} revolutions of learning")
    ax.set_xlabel("time in the revolution [ms]")
    ax.set_ylabel("displacement [nm]")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "unbalance_last_revolution.png", dpi=120)
    plt.close(fig)

    if "--certify" in sys.argv[1:]:
        from liftedilc.certification.noreset import certify_noreset
        cert = certify_noreset(model, reset_options={"dense": True})
        print(cert.summary())
    print(f"figures in {out} ({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
