"""Generate ``flexible_beam_frf.csv``: a measured-style FRF of a lightly damped beam.

The "true" beam is a cantilever, tip force [N] to tip displacement [m], with its first two
bending modes at 8 Hz and 50 Hz, both with damping ratio zeta = 0.01 and static
compliances 1e-3 m/N and 5e-5 m/N. It is sampled by ZOH at dt = 1 ms (what a data
acquisition system measures) and evaluated at 300 log-spaced frequencies from 0.5 Hz to
450 Hz. The "measurement" adds complex Gaussian noise (seed 12) of standard deviation
2 % of |G| plus 1e-7 m/N; the fourth column, the uncertainty radius, is 3 standard
deviations. Run ``python examples/data/make_flexible_beam_frf.py [OUT.csv]``; the shipped
file was made by this script with numpy's default generator.
"""

from __future__ import annotations

import sys
from pathlib import Path

import control as ct
import numpy as np

DT = 1e-3
ZETA = 0.01
MODES = ((8.0, 1e-3), (50.0, 5e-5))   # (frequency [Hz], static compliance [m/N])


def beam(zeta: float = ZETA) -> ct.TransferFunction:
    """Sum of the modes ``c w^2 / (s^2 + 2 zeta w s + w^2)``."""
    s = ct.tf("s")
    return sum((c * (2 * np.pi * f) ** 2
                / (s ** 2 + 2 * zeta * 2 * np.pi * f * s + (2 * np.pi * f) ** 2)
                for f, c in MODES), 0 * s)


def main(out: Path) -> None:
    rng = np.random.default_rng(12)
    f = np.geomspace(0.5, 450.0, 300)
    g = ct.c2d(ct.ss(beam()), DT, "zoh")
    resp = np.asarray(g(np.exp(1j * 2 * np.pi * f * DT))).ravel()
    sigma = 0.02 * np.abs(resp) + 1e-7
    meas = resp + sigma * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) / 2
    lines = ["# flexible beam, tip force to tip displacement; made by "
             "make_flexible_beam_frf.py",
             "frequency [Hz], real [m/N], imaginary [m/N], radius [m/N]"]
    lines += [f"{fi:.6g}, {m.real:.9e}, {m.imag:.9e}, {3 * s:.3e}"
              for fi, m, s in zip(f, meas, sigma, strict=True)]
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1
         else Path(__file__).resolve().parent / "flexible_beam_frf.csv")
