"""Benchmark of liftedilc.certification.certify against the dense SVD, and the bracket.

Trial map: ``T = Q (I - G L)`` with ``G`` the ZOH lift (dt = 1 ms) of the stable plant
``1/(0.01 s + 1)``, the learning gain ``L = 1`` (``T(1) = 0``) and the causal low-pass
``Q(z) = (1 - b)/(1 - b z^-1)``, ``b = 0.9``; ``||T||_2 < 1`` with an interior peak.

* N = 1000 and 4000: ``certify(T, dense=False)`` (frequency bound + sinusoid witness +
  Lanczos on ``J T``) against ``scipy.linalg.svdvals`` (time ratio; agreement of the
  certified lower bound and of the upper bound with the dense value).
* N = 1000, 2000 and 4000, two-sided: the error map ``T_e = I - G_e L`` (a banded
  non-normal :class:`~liftedilc.Toeplitz`) of a pre-actuated FIR law ``L`` with lead 20 on
  the same plant (lifted over ``N + 20`` samples), gain too high (``||T_e||_2 > 1``):
  ``certify(T_e, dense=False)`` against ``scipy.linalg.svdvals`` in the same run (the
  spectral radius is not computed above ``RADIUS_EIG_MAX_N``: issue 10).
* N = 1e6, lightly damped: the bracket of ``T = Q (I - 0.1 G_r)``, ``G_r`` a ``zeta =
  0.01`` resonance at 50 Hz (dt = 1 ms), width and time (target: <= 1e-6 in <= 2 s;
  the grid is refined at the resonance and the witness frequency at the peak).
* N = 1e5 and 1e6: the bracket ``certify(T, dense=False, lanczos=False)`` (time, relative
  width ``(upper - lower) / lower``).

Targets (issue 4): width <= 1e-6 at N = 1e6 in <= 2 s; at N = 4000 at least 100x faster
than the dense SVD, agreeing to 1e-9 relative. Run: ``python benchmarks/bench_certify.py``.
"""

from __future__ import annotations

import argparse
import time

import control as ct
import numpy as np
import scipy.linalg as sla

from liftedilc import CausalToeplitz, FIRLaw, lift
from liftedilc.certification import certify
from liftedilc.operators.statespace import realization


def benchmark_map(N: int) -> CausalToeplitz:
    G = lift(ct.tf([1.0], [0.01, 1.0]), N, dt=1e-3)
    b = 0.9
    Q = CausalToeplitz((1 - b) * b ** np.arange(N),
                       realization=realization(b, 1.0, (1 - b) * b, 1 - b))
    return Q @ (CausalToeplitz.identity(N) - G.as_causal())


def two_sided_map(N: int, lead: int = 20):
    """Error map of a pre-actuated FIR law with ``lead`` non-causal taps (not monotonic)."""
    G = lift(ct.tf([1.0], [0.01, 1.0]), N + lead, dt=1e-3).as_causal()
    k = np.arange(-lead, lead + 1)
    taps = np.exp(-((k - 2) ** 2) / 20.0)
    taps *= 1.5 / taps.sum()
    return FIRLaw(taps, lead=lead, N=N).trial_maps(G).error


def resonant_map(N: int) -> CausalToeplitz:
    """``Q (I - 0.1 G_r)`` with a zeta = 0.01 resonance at 50 Hz (peak at the resonance)."""
    wn, zeta = 2 * np.pi * 50, 0.01
    G = lift(ct.tf([wn**2], [1, 2 * zeta * wn, wn**2]), N, dt=1e-3).as_causal()
    b = 0.9
    Q = CausalToeplitz((1 - b) * b ** np.arange(N),
                       realization=realization(b, 1.0, (1 - b) * b, 1 - b))
    return Q @ (CausalToeplitz.identity(N) - 0.1 * G)


def _best_time(fn, repeat: int):
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dense-sizes", type=int, nargs="*", default=[1000, 4000])
    ap.add_argument("--two-sided-sizes", type=int, nargs="*", default=[1000, 2000, 4000])
    ap.add_argument("--resonance-sizes", type=int, nargs="*", default=[1_000_000])
    ap.add_argument("--bracket-sizes", type=int, nargs="*", default=[100_000, 1_000_000])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    results: dict = {"dense": [], "two_sided": [], "resonance": [], "bracket": []}
    print("certification vs dense SVD")
    print(f"{'N':>8} {'dense [s]':>10} {'certify [s]':>12} {'ratio':>8} {'lower-dense':>13} "
          f"{'upper-dense':>13} {'verdict':>10}")
    for N in args.dense_sizes:
        T = benchmark_map(N)
        A = T.to_dense()
        td, s = _best_time(lambda A=A: sla.svdvals(A), 1)
        tc, cert = _best_time(lambda T=T: certify(T, dense=False), args.repeat)
        sd = float(s[0])
        lo, up = (cert.lower - sd) / sd, (cert.upper - sd) / sd
        results["dense"].append({"N": N, "dense_s": td, "certify_s": tc, "ratio": td / tc,
                                 "lower_rel": lo, "upper_rel": up, "verdict": cert.verdict})
        print(f"{N:>8} {td:>10.3f} {tc:>12.4f} {td / tc:>8.1f} {lo:>13.2e} {up:>13.2e} "
              f"{cert.verdict:>10}")
    _two_sided(args.two_sided_sizes, args.repeat, results)
    _resonance(args.resonance_sizes, args.repeat, results)
    print("\nbracket (rigorous upper bound, witness lower bound)")
    print(f"{'N':>8} {'time [s]':>10} {'lower':>20} {'upper':>20} {'rel. width':>11} "
          f"{'sup (all N)':>20}")
    for N in args.bracket_sizes:
        T = benchmark_map(N)
        tc, cert = _best_time(lambda T=T: certify(T, dense=False, lanczos=False), args.repeat)
        width = (cert.upper - cert.lower) / cert.lower
        results["bracket"].append({"N": N, "time_s": tc, "lower": cert.lower,
                                   "upper": cert.upper, "rel_width": width, "sup": cert.sup,
                                   "verdict": cert.verdict, "timings": cert.timings})
        print(f"{N:>8} {tc:>10.3f} {cert.lower:>20.15f} {cert.upper:>20.15f} {width:>11.2e} "
              f"{cert.sup:>20.15f}")
    return results


def _two_sided(sizes, repeat: int, results: dict) -> None:
    print("\ntwo-sided map (pre-actuated FIR, lead 20): certify vs dense SVD")
    print(f"{'N':>8} {'dense [s]':>10} {'certify [s]':>12} {'ratio':>8} {'lower-dense':>13} "
          f"{'upper-dense':>13} {'verdict':>14}")
    for N in sizes:
        T = two_sided_map(N)
        A = T.to_dense()
        td, s = _best_time(lambda A=A: sla.svdvals(A), 1)
        tc, cert = _best_time(lambda T=T: certify(T, dense=False), repeat)
        sd = float(s[0])
        lo, up = (cert.lower - sd) / sd, (cert.upper - sd) / sd
        results["two_sided"].append({"N": N, "dense_s": td, "certify_s": tc,
                                     "ratio": td / tc, "lower_rel": lo, "upper_rel": up,
                                     "verdict": cert.verdict})
        print(f"{N:>8} {td:>10.3f} {tc:>12.4f} {td / tc:>8.1f} {lo:>13.2e} {up:>13.2e} "
              f"{cert.verdict:>14}")


def _resonance(sizes, repeat: int, results: dict) -> None:
    print("\nlightly damped plant (zeta = 0.01): bracket width and time")
    print(f"{'N':>8} {'time [s]':>10} {'lower':>20} {'upper':>20} {'rel. width':>11}")
    for N in sizes:
        T = resonant_map(N)
        tc, cert = _best_time(lambda T=T: certify(T, dense=False, lanczos=False), repeat)
        width = (cert.upper - cert.lower) / cert.lower
        results["resonance"].append({"N": N, "time_s": tc, "lower": cert.lower,
                                     "upper": cert.upper, "rel_width": width})
        print(f"{N:>8} {tc:>10.3f} {cert.lower:>20.15f} {cert.upper:>20.15f} {width:>11.2e}")


if __name__ == "__main__":
    main()
