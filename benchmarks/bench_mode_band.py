"""A flexible mode over its whole band: the Möbius proof vs the naive sweep, same run.

The bearing's shipped design (``examples/data/bearing_designs.json`` "v0.3", or a
``filter.json`` of ``liftedilc synthesize examples/scenario.toml``), the nominal loop, the
collocated +10 % mode anywhere in 1.1-1.3 kHz with damping >= 0.005, ILC delay 0..1.

* the proof: :func:`liftedilc.apps.amb.box.mode_band_proof` (every mode, every frequency:
  a bound), on the FFT grids ``2^17 .. 2^19``;
* the naive computation: exact loops (python-control ``c2d`` of the model with the mode,
  ``feedback``) at ``f_n`` every 1 Hz x 6 dampings (0.005 .. 0.05), ``|Q| |1 - z^-d g L|``
  on 56 000 frequencies (0.01 Hz apart in 1.0-1.4 kHz): an estimate (samples), not a bound.

Printed: both times and their ratio, the proof's bound over the sweep's maximum.

Run: ``python benchmarks/bench_mode_band.py [path/to/filter.json]``.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import control as ct
import numpy as np

from liftedilc.apps.amb.box import mode_band_proof
from liftedilc.apps.amb.robust import bearing_loop
from liftedilc.synthesis.robust_design import zero_phase_butterworth

DT = 1e-5
BAND, ZETA, P = (1100.0, 1300.0), 0.005, 0.1


def _design(path: str | None):
    if path is None:
        path = Path(__file__).resolve().parents[1] / "examples" / "data" / "bearing_designs.json"
        d = json.loads(Path(path).read_text())["v0.3"]
    else:
        rec = json.loads(Path(path).read_text())
        d = {"q_order": rec["Q"]["order"], "q_cutoff_hz": rec["Q"]["cutoff_hz"],
             "taps": rec["taps"], "lead": rec["lead"]}
    F, qf = zero_phase_butterworth(d["q_order"], d["q_cutoff_hz"], dt=DT)
    return F, qf, (np.array(d["taps"]), d["lead"])


def _freq(sys_, w):
    s = ct.ss(sys_)
    lam, V = np.linalg.eig(np.asarray(s.A))
    cv = np.asarray(s.C) @ V
    vb = np.linalg.solve(V, np.asarray(s.B))
    z = np.exp(1j * w)
    return ((cv[0] * vb[:, 0])[None, :] / (z[:, None] - lam[None, :])).sum(axis=1) \
        + float(np.asarray(s.D)[0, 0])


def _sweep(F, L):
    w = np.unique(np.concatenate([np.linspace(0, np.pi, 2**14),
                                  2 * np.pi * DT * np.linspace(1000.0, 1400.0, 40001)]))
    q = np.abs(ct.frequency_response(F, w / DT).complex.ravel()) ** 2
    Lw = np.exp(-1j * np.outer(w, np.arange(len(L[0])) - L[1])) @ L[0]
    worst = 0.0
    for f in np.arange(BAND[0], BAND[1] + 0.5, 1.0):
        for z in (0.005, 0.0055, 0.007, 0.01, 0.02, 0.05):
            g = np.exp(1j * w) * _freq(bearing_loop(mode=(f, z, P)).setpoint_to_x, w)
            for d in (0, 1):
                worst = max(worst, float(np.max(q * np.abs(1 - np.exp(-1j * w * d) * g * Lw))))
    return worst


def main() -> None:
    F, qf, L = _design(sys.argv[1] if len(sys.argv) > 1 else None)
    proofs = []
    for grid in (2**17, 2**18, 2**19):
        t0 = time.perf_counter()
        res = mode_band_proof(qf, L, BAND, ZETA, P, ilc_delay=1, grid=grid)
        proofs.append((grid, res.upper, time.perf_counter() - t0))
    t0 = time.perf_counter()
    sweep = _sweep(F, L)
    t_sweep = time.perf_counter() - t0
    print(f"naive sweep (1206 exact loops, 2 delays): max {sweep:.5f} in {t_sweep:.1f} s")
    for grid, up, t in proofs:
        print(f"proof, grid 2^{int(np.log2(grid))}: {up:.5f} ({100 * (up / sweep - 1):.2f} % "
              f"above the sweep) in {t:.1f} s: {t_sweep / t:.0f}x faster than the sweep")


if __name__ == "__main__":
    main()
