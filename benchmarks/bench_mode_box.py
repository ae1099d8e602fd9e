"""The bearing's flexible mode together with the whole continuous box: the proven frontier.

The shipped design (``examples/data/bearing_designs.json`` "v0.3", or a ``filter.json`` of
``liftedilc synthesize examples/scenario.toml`` as the second argument), a collocated mode
anywhere in 1.1-1.3 kHz with damping >= 0.005 and every participation ``0 .. p``, ILC delay
0..1, **every bearing of the box** (mass x0.7-x1.8, R x0.8-x1.25, sensor x0.9-x1.1 in the
acceptance's 12 x 3 x 3 cells; amplifier 5 kHz or none; loop delay 0 or 1; the 20 kHz
unmodelled lag), proven by :func:`liftedilc.apps.amb.mode_box.mode_box_proof` (vertices
exactly in the mode, cells by convexity plus the interpolation error;
``docs/theory/parameter-boxes.md``). Printed per participation: the bound, where, the
vertices' part, per option, and the time; the largest participation proven below 1 is the
frontier. For comparison the same run proves the nominal loop alone
(:func:`liftedilc.apps.amb.box.mode_band_proof`).

Run: ``python benchmarks/bench_mode_box.py 0.01,0.02 [filter.json] [--cells 24,3,6]
[--refine 0.99] [--depth 8] [--no-lag]`` (``--refine``, ``--depth``: split the cells whose
bound reaches ``refine``, at most ``depth`` times, as ``[synthesis] mode_box_refine`` and
``mode_box_depth``: the shipped scenario's ``--cells 4,1,1 --refine 0.99 --depth 8``;
``--no-lag``: without the 20 kHz unmodelled-lag disk, to show its share)
(about 110 s of CPU per participation with the acceptance's 12 x 3 x 3 cells -- 848
vertex proofs and 437 cells at +1.5 % -- measured at load 4-5 on the shared 2-core
machine, 4.7-6.5 min wall; docs/performance.md; finer cells shrink the interpolation term
as their width squared and cost in proportion to the vertices).
"""

from __future__ import annotations

import os
import sys
import time

# One BLAS thread, as `liftedilc synthesize` runs the proof: OpenBLAS's idle second thread
# triples the CPU time of these small products at identical bits (measured).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from bench_mode_frontier import _design  # noqa: E402  (the same design source)

from liftedilc.apps.amb.box import mode_band_proof  # noqa: E402
from liftedilc.apps.amb.mode_box import mode_box_proof  # noqa: E402
from liftedilc.synthesis.robust_design import zero_phase_butterworth  # noqa: E402

DT = 1e-5
BAND, ZETA = (1100.0, 1300.0), 0.005


def main() -> None:
    args = sys.argv[1:]
    cells = (12, 3, 3)
    lag = {"lag_hz": None} if "--no-lag" in args else {}
    args = [a for a in args if a != "--no-lag"]
    if "--cells" in args:
        i = args.index("--cells")
        cells = tuple(int(x) for x in args[i + 1].split(","))
        del args[i:i + 2]
    split = {}
    for flag, key, kind in (("--refine", "refine", float), ("--depth", "depth", int)):
        if flag in args:
            i = args.index(flag)
            split[key] = kind(args[i + 1])
            del args[i:i + 2]
    parts = [float(x) for x in (args[0] if args else "0.04").split(",")]
    d = _design(args[1] if len(args) > 1 else None)
    _, qf = zero_phase_butterworth(d["q_order"], d["q_cutoff_hz"], dt=DT)
    L = (d["taps"], d["lead"])
    frontier = None
    for p in parts:
        t0, c0 = time.perf_counter(), time.process_time()
        nominal = mode_band_proof(qf, L, BAND, ZETA, (0.0, p), ilc_delay=1, dt=DT,
                                  grid=2**16)
        res = mode_box_proof(qf, L, BAND, ZETA, (0.0, p), dt=DT, cells=cells, **lag, **split,
                             progress=lambda m: print("  ", m, flush=True))
        if res.holds:
            frontier = p
        said = "PROVEN" if res.holds else "NOT proven"
        what = f"cells {cells}" + (", no lag disk" if lag else "") + "".join(
            f", {k} {v:g}" for k, v in split.items())
        print(f"{what}, participation 0..{p:+.3f}: box x mode {said}"
              f", sup f <= {res.upper:.6g} (vertices {res.vertex_upper:.6g}); "
              f"{res.vertices} vertices, {res.cells} cells, {res.seconds:.0f} s; nominal loop "
              f"alone {nominal.upper:.6g}; worst: {res.worst}", flush=True)
        for k, v in res.options.items():
            print(f"    {k}: {v:.6g}", flush=True)
        for r in res.refused[:3]:
            print(f"    refused: {r}", flush=True)
        print(f"    wall {time.perf_counter() - t0:.0f} s, CPU {time.process_time() - c0:.0f} s "
              "(the CPU time is what this process used: on a shared machine the wall time "
              "also holds the other jobs' share)", flush=True)
    print("frontier: the box together with the mode proven up to participation "
          f"{'none of these' if frontier is None else f'{frontier:+.3f}'}")


if __name__ == "__main__":
    main()
