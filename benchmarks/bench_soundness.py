"""Random soundness campaign of liftedilc.certification.certify (issue 10).

Maps whose largest singular value ``sigma`` and spectral radius ``rho`` are known exactly
by construction, with ``|sigma - 1|`` down to one ulp:

* dense: a Sylvester-Hadamard block ``(s / 2^k) H_{4^k}`` (orthogonal up to an exact
  power-of-two scale: every singular value is ``|s|``, every eigenvalue ``+-|s|``) next to
  a diagonal of smaller entries, under a signed-permutation similarity (exact);
* the same matrix behind a scipy ``LinearOperator``;
* ``CausalToeplitz`` and two-sided ``Toeplitz``: ``s`` times a shift by ``k`` samples
  (``sigma = |s|``; ``rho = |s|`` for ``k = 0``, else 0);
* ``CausalToeplitz`` of a first-order realization: ``sup |H|`` in closed form (``|d + cb /
  (1 - a)|`` or ``|d - cb / (1 + a)|``), checked against the "every N" bound.

Counted: bound violations (``lower <= sigma <= upper``, ``rho`` inside its enclosure,
``sup`` above the model's) and wrong verdicts (``monotonic`` with ``sigma >= 1``, ``not
monotonic`` / ``asymptotic only`` with ``sigma <= 1``, ``asymptotic only`` with ``rho >= 1``,
``divergent`` with ``rho < 1``). Run: ``python benchmarks/bench_soundness.py --cases 100000``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from scipy.linalg import hadamard
from scipy.sparse.linalg import aslinearoperator

from liftedilc import CausalToeplitz, Toeplitz
from liftedilc.certification import certify
from liftedilc.operators.statespace import realization

EPS = float(np.finfo(float).eps)
KINDS = ("dense", "linear_operator", "causal", "toeplitz", "realization")


def near_one(rng) -> float:
    """``s`` with ``|s - 1|`` from one ulp to 0.5 (either side), or exactly 1."""
    r = rng.random()
    if r < 0.1:
        return 1.0
    sign = 1.0 if rng.random() < 0.5 else -1.0
    if r < 0.5:
        return 1.0 + sign * int(rng.integers(1, 9)) * EPS / (2.0 if sign < 0 else 1.0)
    return 1.0 + sign * 10.0 ** -rng.uniform(1, 15.5)


def build(kind: str, N: int, s: float, rng):
    """``(operator, sigma, rho, sup)`` with exact ``sigma`` and ``rho`` (``sup`` or None)."""
    if kind in ("dense", "linear_operator"):
        k = 1 if N < 16 or rng.random() < 0.5 else 2
        m = 4**k
        N = max(N, m)
        A = np.zeros((N, N))
        A[:m, :m] = (s / 2.0**k) * hadamard(m)
        d = np.round(rng.uniform(-0.9, 0.9, N - m) * abs(s), 6)
        A[m:, m:] = np.diag(d)
        p = rng.permutation(N)
        sg = rng.choice([-1.0, 1.0], N)
        A = (sg[:, None] * A[p][:, p]) * sg[None, :]        # S P A P^T S: similarity
        op = aslinearoperator(A) if kind == "linear_operator" else A
        return op, abs(s), abs(s), None
    if kind == "causal":
        k = int(rng.integers(0, N))
        col = np.zeros(N)
        col[k] = s
        return CausalToeplitz(col), abs(s), abs(s) if k == 0 else 0.0, None
    if kind == "toeplitz":
        o = int(rng.integers(-(N - 1), N))
        taps = np.zeros(abs(o) + 1)
        taps[0 if o < 0 else -1] = s
        return Toeplitz(taps, max(-o, 0), N), abs(s), abs(s) if o == 0 else 0.0, None
    a = float(np.round(rng.uniform(-0.95, 0.95), 3))
    b, c, d = 1.0, float(np.round(rng.uniform(-1, 1), 3)), float(np.round(rng.uniform(-1, 1),
                                                                           3))
    real = realization(a, b, c, d)
    sup = max(abs(d + c * b / (1 - a)), abs(d - c * b / (1 + a)))
    col = real.markov(N)
    T = CausalToeplitz(col, realization=real)
    sigma = float(np.linalg.svd(T.to_dense(), compute_uv=False)[0])
    return T, sigma, abs(d), sup


def problems(cert, sigma: float, rho: float, sup, exact: bool) -> tuple[list, list]:
    """(bound violations, wrong verdicts) of one certificate against the references."""
    tol = 0.0 if exact else 64 * EPS * max(sigma, 1.0) * len(str(cert.N))
    bounds, verdicts = [], []
    if not cert.lower <= sigma + tol:
        bounds.append(f"lower {cert.lower!r} > sigma {sigma!r}")
    if not sigma - tol <= cert.upper:
        bounds.append(f"upper {cert.upper!r} < sigma {sigma!r}")
    sr = cert.spectral_radius
    if sr["lower"] is not None and not sr["lower"] <= rho:
        bounds.append(f"rho lower {sr['lower']!r} > rho {rho!r}")
    if sr["upper"] is not None and not rho <= sr["upper"]:
        bounds.append(f"rho upper {sr['upper']!r} < rho {rho!r}")
    if sup is not None and cert.sup is not None and not cert.sup >= sup * (1 - 4 * EPS):
        bounds.append(f"sup {cert.sup!r} < model sup {sup!r}")
    v = cert.verdict
    decided = exact or abs(sigma - 1.0) > tol
    if decided and ((v == "monotonic" and sigma >= 1)
                    or (v in ("not monotonic", "asymptotic only") and sigma <= 1)):
        verdicts.append(f"{v} with sigma = {sigma!r}")
    if (v == "asymptotic only" and rho >= 1) or (v == "divergent" and rho < 1):
        verdicts.append(f"{v} with rho = {rho!r}")
    return bounds, verdicts


def run(cases: int, seed: int = 0, max_n: int = 16, report_every: int = 2000) -> dict:
    rng = np.random.default_rng(seed)
    counts = {"cases": 0, "bound_violations": 0, "wrong_verdicts": 0, "examples": []}
    per_kind = dict.fromkeys(KINDS, 0)
    t0 = time.perf_counter()
    for i in range(cases):
        kind = KINDS[i % len(KINDS)]
        N = int(rng.integers(2, max_n + 1))
        s = near_one(rng)
        op, sigma, rho, sup = build(kind, N, s, rng)
        cert = certify(op)
        b, v = problems(cert, sigma, rho, sup, exact=kind != "realization")
        counts["cases"] += 1
        per_kind[kind] += 1
        counts["bound_violations"] += len(b)
        counts["wrong_verdicts"] += len(v)
        if (b or v) and len(counts["examples"]) < 10:
            counts["examples"].append((kind, N, s, b, v))
        if report_every and (i + 1) % report_every == 0:
            print(f"  {i + 1} cases, {time.perf_counter() - t0:.0f} s: "
                  f"{counts['bound_violations']} bound violations, "
                  f"{counts['wrong_verdicts']} wrong verdicts", flush=True)
    counts["per_kind"] = per_kind
    counts["seconds"] = time.perf_counter() - t0
    return counts


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-n", type=int, default=16)
    args = ap.parse_args(argv)
    out = run(args.cases, args.seed, args.max_n)
    print(f"{out['cases']} cases in {out['seconds']:.0f} s ({out['per_kind']}): "
          f"{out['bound_violations']} bound violations, {out['wrong_verdicts']} wrong verdicts")
    for ex in out["examples"]:
        print("  ", ex)
    if not math.isfinite(out["seconds"]):
        raise SystemExit(1)
    return out


if __name__ == "__main__":
    main()
