"""Generate ``frf_mode.csv``: a measured-style FRF of a loop with a lightly damped mode.

The "true" map (``examples/frf-mode.toml`` acts on it) is a well-damped second-order
closed loop at 800 Hz (zeta 0.7), the model an engineer has, times a flexible mode at
1200 Hz with damping ratio zeta = 0.005 and 10 % participation:

    G(s) = G_r(s) (1 + 0.1 w_m^2 / (s^2 + 2 zeta w_m s + w_m^2)),
    G_r(s) = w_b^2 / (s^2 + 1.4 w_b s + w_b^2),   w_b = 2 pi 800, w_m = 2 pi 1200.

It is sampled by ZOH at dt = 0.1 ms (what a data-acquisition system measures, with the
sampled system's one-sample delay) and evaluated every 4 Hz from 4 Hz to 4996 Hz. The
"measurement" adds complex Gaussian noise (seed 29) of standard deviation 1 % of |G| plus
1e-5. The fourth column, the uncertainty radius, is 3 standard deviations plus the largest
deviation of the response when the mode frequency moves by up to +-3 % (61 sampled
shifts: the mode drifts with temperature), so that at each measured frequency the disk
holds the mode anywhere in 1164-1236 Hz. Nothing is stated between the measured
frequencies. Run ``python examples/data/make_frf_mode.py [OUT.csv]``; the shipped file
was made by this script with numpy's default generator.
"""

from __future__ import annotations

import sys
from pathlib import Path

import control as ct
import numpy as np

DT = 1e-4
F_LOOP, ZETA_LOOP = 800.0, 0.7
F_MODE, ZETA_MODE, PARTICIPATION = 1200.0, 0.005, 0.1
#: Relative drift of the mode frequency the radius covers (at the measured points).
MODE_DRIFT = 0.03


def rigid() -> ct.TransferFunction:
    """``G_r``: the model of ``examples/frf-mode.toml`` (no mode)."""
    s = ct.tf("s")
    wb = 2 * np.pi * F_LOOP
    return wb ** 2 / (s ** 2 + 2 * ZETA_LOOP * wb * s + wb ** 2)


def exact(f_mode: float = F_MODE) -> ct.TransferFunction:
    """The true map: ``G_r`` times ``1 + participation * mode``."""
    s = ct.tf("s")
    wm = 2 * np.pi * f_mode
    return rigid() * (1 + PARTICIPATION * wm ** 2 / (s ** 2 + 2 * ZETA_MODE * wm * s
                                                       + wm ** 2))


def sampled_response(system, f: np.ndarray) -> np.ndarray:
    """``G_d(e^{j 2 pi f dt})`` of the ZOH-sampled system (the FRF file convention)."""
    return np.asarray(ct.c2d(ct.ss(system), DT, "zoh")(np.exp(2j * np.pi * f * DT))).ravel()


def main(out: Path) -> None:
    rng = np.random.default_rng(29)
    f = np.arange(4.0, 5000.0, 4.0)
    resp = sampled_response(exact(), f)
    drift = np.zeros(f.size)
    for d in np.linspace(-MODE_DRIFT, MODE_DRIFT, 61):
        drift = np.maximum(drift, np.abs(sampled_response(exact(F_MODE * (1 + d)), f) - resp))
    sigma = 0.01 * np.abs(resp) + 1e-5
    meas = resp + sigma * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) / 2
    radius = 3 * sigma + drift
    lines = ["# loop with a 1200 Hz mode (zeta 0.005, 10 %); made by make_frf_mode.py",
             "frequency [Hz], real [1], imaginary [1], radius [1]"]
    lines += [f"{fi:.6g}, {m.real:.9e}, {m.imag:.9e}, {r:.4e}"
              for fi, m, r in zip(f, meas, radius, strict=True)]
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1
         else Path(__file__).resolve().parent / "frf_mode.csv")
