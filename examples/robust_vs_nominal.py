"""What a real bearing has: the v0.2 learning filter against the v0.3 one.

The bearing (``liftedilc.apps.amb``) in its inner loop (all poles at -2000 1/s, Tustin),
ILC on the setpoint, Ts = 10 us, N = 1000. Both filters are the law ``u+ = Q (u + L e)``
with a zero-phase Butterworth Q; their taps are recorded in ``examples/data/
bearing_designs.json`` (v0.2: robust over a *sampled* 3 x 3 mass x R grid; v0.3: proven
over the *continuous* box mass x0.7..x1.8, R x0.8..x1.25, sensor gain x0.9..x1.1 by
``liftedilc synthesize examples/scenario.toml``). What a student should see:

1. **Sensor gain enters twice** (in the loop and in the error the law sees): at the box's
   corners the v0.2 filter's contraction ``sup |Q (1 - g L)|`` exceeds 1 (rigorous bound,
   exact members), the v0.3 filter's stays below 1 -- and the v0.3 bound over the whole box
   (vertices plus interpolation disks, ``docs/theory/parameter-boxes.md``) is recorded.
2. **A flexible rotor mode** at 1.1 kHz (damping 0.005) in the Q passband of v0.2 (1.4 kHz)
   breaks it by far; v0.3 (designed with the mode band among its members) survives it, and
   the largest participation with ``sup < 1`` (sampled) is printed for both.
3. **A non-collocated mode** makes the *inner loop* unstable at some members: named, and
   never certified.

Run: ``python examples/robust_vs_nominal.py [OUTPUT_DIR]`` (or set
``LIFTEDILC_EXAMPLES_OUT``; default ``./examples-out``).
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import control as ct  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from liftedilc.apps.amb import robust as ar  # noqa: E402
from liftedilc.apps.amb.box import mode_scan  # noqa: E402
from liftedilc.robust import robust_condition  # noqa: E402
from liftedilc.synthesis.robust_design import zero_phase_butterworth  # noqa: E402
from liftedilc.uncertainty import InputDelay, ParametricSet  # noqa: E402

DT = 1e-5
DATA = Path(__file__).resolve().parent / "data" / "bearing_designs.json"
CORNERS = [(m, r, k) for m in (0.7, 1.8) for r in (0.8, 1.25) for k in (0.9, 1.1)]
MODE_HZ = 1100.0            # the band's lower edge: the worst of 1.1-1.3 kHz for both designs
PARTICIPATIONS = (0.1, 0.05, 0.03, 0.02)


def output_dir() -> Path:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else
               os.environ.get("LIFTEDILC_EXAMPLES_OUT", "examples-out"))
    out.mkdir(parents=True, exist_ok=True)
    return out


def designs() -> dict:
    raw = json.loads(DATA.read_text())
    out = {}
    for name in ("v0.2", "v0.3"):
        d = raw[name]
        F, qf = zero_phase_butterworth(d["q_order"], d["q_cutoff_hz"], dt=DT)
        out[name] = {**d, "F": F, "qf": qf, "taps": np.asarray(d["taps"], float)}
    return out


def check(d: dict, loops) -> object:
    """Rigorous bound over the given exact loops, ILC delay 0..1 (the nominal included)."""
    unc = [InputDelay(1), ParametricSet(tuple(lp.setpoint_to_x for lp in loops),
                                        labels=tuple(lp.label for lp in loops))]
    return robust_condition(ar.bearing_loop().setpoint_to_x, d["qf"], (d["taps"], d["lead"]),
                            unc, margins=False, decide=True)


def f_curve(d: dict, loop, w: np.ndarray, delay: int = 0) -> np.ndarray:
    """``|Q(1 - g L)|`` on a dense grid (python-control frequency response; a picture)."""
    T = np.asarray(ct.frequency_response(loop.setpoint_to_x, w / DT).complex).ravel()
    g = np.exp(1j * w * (1 - delay)) * T
    q = np.abs(np.asarray(ct.frequency_response(d["F"], w / DT).complex).ravel()) ** 2
    Lw = np.exp(-1j * np.outer(w, np.arange(d["taps"].size) - d["lead"])) @ d["taps"]
    return q * np.abs(1 - g * Lw)


def main() -> None:
    t0 = time.perf_counter()
    out = output_dir()
    ds = designs()
    corners = [ar.bearing_loop(m, r, ar.AMPLIFIER_HZ, 1, sensor_gain=k)
               for m, r, k in CORNERS]
    print("bearing loop, ILC on the setpoint, Ts = 1e-05 s, N = 1000")
    for name, d in ds.items():
        print(f"{name}: Q zero-phase Butterworth order {d['q_order']}, cutoff "
              f"{d['q_cutoff_hz']:g} Hz; L {d['taps'].size} taps (lead {d['lead']})")
    print("1. sensor gain x0.9 / x1.1 at the 8 corners of mass x R (amplifier 5 kHz, loop "
          "delay 1, ILC delay 0..1), rigorous bound of sup_w |Q (1 - g L)|:")
    for name, d in ds.items():
        c = check(d, corners)
        print(f"   {name}: {c.upper:.4f} ({c.worst.label}, near "
              f"{c.worst.omega_peak / (2 * np.pi * DT):.4g} Hz) -> "
              f"{'holds' if c.holds else 'FAILS'}")
    v3 = ds["v0.3"]
    print(f"   v0.3 over the whole continuous box and the sampled +10 % mode band "
          f"({v3['box_members']} members: grid vertices with interpolation disks, mode "
          f"members; recorded by liftedilc synthesize): {v3['box_bound']:.4f} < 1, limiting "
          f"member {v3['box_worst']}")

    print(f"2. a flexible rotor mode at {MODE_HZ:g} Hz, zeta 0.005, nominal loop (sampled; "
          "rigorous bound per member):")
    frontier = {}
    for name, d in ds.items():
        row = []
        for p in PARTICIPATIONS:
            loops, _ = mode_scan((MODE_HZ, MODE_HZ), 0.005, p)
            c = check(d, loops)
            row.append(f"+{p:g}: {c.upper:.3g}")
            if c.holds and name not in frontier:
                frontier[name] = p
        print(f"   {name}: " + ", ".join(row) + f"  -> largest participation with sup < 1: "
              f"{frontier.get(name, 'none of these')}")

    print("3. a non-collocated mode (participation -0.1, zeta 0.005) swept over 1.0-1.5 kHz "
          "every 50 Hz: members whose inner loop is unstable (never certified):")
    _, bad = mode_scan((1000.0, 1500.0), 0.005, -0.1, step_hz=50.0, masses=(0.7, 1.0, 1.8),
                       amplifiers=(None, ar.AMPLIFIER_HZ))
    print(f"   {len(bad)} unstable, e.g. " + "; ".join(bad[:3]))

    w = np.geomspace(2 * np.pi * 20 * DT, 2 * np.pi * 5000 * DT, 1500)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    mode = mode_scan((MODE_HZ, MODE_HZ), 0.005, 0.1)[0][0]
    for ax, (name, d) in zip(axes, ds.items(), strict=True):
        for lp in corners:
            ax.loglog(w / (2 * np.pi * DT), f_curve(d, lp, w, 1), lw=0.8, color="tab:blue")
        ax.loglog(w / (2 * np.pi * DT), f_curve(d, mode, w), lw=1.2, color="tab:red",
                  label="flexible mode 1.1 kHz, +10 %")
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_ylim(0.05, 10)
        ax.set_title(f"{name}: |Q(1 - g L)| (blue: sensor x box corners)")
        ax.set_xlabel("frequency [Hz]")
        ax.legend(fontsize=8)
    axes[0].set_ylabel("per-frequency contraction [-]")
    fig.tight_layout()
    fig.savefig(out / "robust_vs_nominal_corners.png", dpi=110)
    print(f"figures written: <output folder>/robust_vs_nominal_corners.png "
          f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
