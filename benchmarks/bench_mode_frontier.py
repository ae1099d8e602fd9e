"""The bearing's mode band against the box's corners: the participation frontier.

The shipped design (``examples/data/bearing_designs.json`` "v0.3", or a ``filter.json`` of
``liftedilc synthesize examples/scenario.toml``), a collocated mode anywhere in 1.1-1.3 kHz
with damping >= 0.005 and participation ``0 .. p`` (one cell), ILC delay 0..1, proven by
:func:`liftedilc.apps.amb.box.mode_band_proof` at each of the box's 32 corner loops (mass
x{0.7, 1.8}, R x{0.8, 1.25}, sensor x{0.9, 1.1}, amplifier 5 kHz or none, loop delay 0 or
1) and at the nominal loop. Printed per participation: the worst corner's proven bound,
where, and the nominal loop's; the largest participation whose every corner is below 1 is
the frontier (``docs/theory/parameter-boxes.md``). Only the corners: the whole box together
with the mode is ``benchmarks/bench_mode_box.py`` (minutes, not seconds).

Run: ``python benchmarks/bench_mode_frontier.py [path/to/filter.json]`` (a few minutes:
every proof takes 1-4 s).
"""

from __future__ import annotations

import itertools
import json
import sys
import time
from pathlib import Path

from liftedilc.apps.amb.box import mode_band_proof
from liftedilc.apps.amb.robust import AMPLIFIER_HZ
from liftedilc.synthesis.robust_design import zero_phase_butterworth

DT = 1e-5
BAND, ZETA = (1100.0, 1300.0), 0.005
PARTICIPATIONS = (0.04, 0.05, 0.06, 0.10)
GRID = 2**17


def _design(path: str | None) -> dict:
    if path is None:
        path = Path(__file__).resolve().parents[1] / "examples" / "data" / "bearing_designs.json"
        return json.loads(Path(path).read_text())["v0.3"]
    rec = json.loads(Path(path).read_text())
    return {"q_order": rec["Q"]["order"], "q_cutoff_hz": rec["Q"]["cutoff_hz"],
            "taps": rec["taps"], "lead": rec["lead"]}


def main() -> None:
    d = _design(sys.argv[1] if len(sys.argv) > 1 else None)
    _, qf = zero_phase_butterworth(d["q_order"], d["q_cutoff_hz"], dt=DT)
    L = (d["taps"], d["lead"])
    corners = list(itertools.product((0.7, 1.8), (0.8, 1.25), (0.9, 1.1),
                                     (AMPLIFIER_HZ, None), (0, 1)))
    print(f"{'participation':>13} {'worst corner':>12} {'nominal':>9} {'time [s]':>9}  where")
    frontier = None
    for p in PARTICIPATIONS:
        t0 = time.perf_counter()
        kw = {"ilc_delay": 1, "dt": DT, "grid": GRID}
        nominal = mode_band_proof(qf, L, BAND, ZETA, (0.0, p), **kw)
        worst, where = 0.0, ""
        for m, r, k, a, ld in corners:
            res = mode_band_proof(qf, L, BAND, ZETA, (0.0, p), mass=m, resistance=r,
                                  sensor_gain=k, amplifier_hz=a, loop_delay=ld, **kw)
            up = res.upper if not res.refused else float("inf")
            if up > worst:
                worst = up
                where = (f"mass x{m:g}, R x{r:g}, sensor x{k:g}, "
                         f"{'amplifier' if a else 'no amplifier'}, loop delay {ld}: "
                         f"{res.worst or res.refused[0]}")
        if worst < 1.0:
            frontier = p
        print(f"{p:>+13.2f} {worst:>12.5f} {nominal.upper:>9.5f} "
              f"{time.perf_counter() - t0:>9.1f}  {where}")
    print(f"frontier: every corner proven below 1 up to participation "
          f"{'none of these' if frontier is None else f'{frontier:+.2f}'}")


if __name__ == "__main__":
    main()
