"""The no-reset certificate's structured blocks against the dense computation on M.

The bearing's robust Q-filtered law on 2000 input samples (one revolution at 3000 rpm):
the whole certificate with the dense reset map (dense SVDs of T and D T D^-1, the naive
path) against the structured one (section bounds of T and of the time-weighted map, no
SVD), and the structured one at 10000 samples; the FIR part of the same law (error
space, a Toeplitz reset map) at 2000 and 10000 samples. Structured: the coupling blocks
(``n`` matvecs of the law, an ``N_u``-step recursion), the weightings and the
Gram/Perron bounds, given the reset certificates.
Dense: forming ``M`` and its eigenvalues and 2-norm with numpy, the naive reference, in
the same run. Prints the times and their ratio.

Run: ``python benchmarks/bench_noreset.py``
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from liftedilc.apps.amb import unbalance as ub
from liftedilc.certification import certify
from liftedilc.certification.noreset import certify_noreset
from liftedilc.laws import FIRLaw

LAW = Path(__file__).resolve().parent.parent / "examples" / "data" / "unbalance_law.json"


def _case(label: str, law, dense: bool) -> None:
    t = time.perf_counter()
    m = ub.unbalance_model(law)
    t_model = time.perf_counter() - t
    reset = certify(m.T, dense=dense) if dense else certify(m.T)
    t = time.perf_counter()
    cert = certify_noreset(m, reset=reset, time_weights_tried=(1.0,))
    t_blocks = time.perf_counter() - t
    tm = cert.timings
    print(f"{label}: n = {m.n}, d = {m.d}; model {t_model:.3f} s; blocks, weightings and "
          f"bounds (reset certificate given) {tm['blocks']:.3f} s, rho estimate (Arnoldi, "
          f"only when the bound is >= 1) {tm['rho_estimate']:.3f} s, total {t_blocks:.3f} s: "
          f"{cert.verdict}, ||M||_W <= {cert.bound:.6g} (reset {reset.upper:.6g})")
    if m.n + m.d <= 2100:
        t = time.perf_counter()
        Md = m.to_dense()
        rho = float(np.max(np.abs(np.linalg.eigvals(Md))))
        nrm = float(np.linalg.norm(Md, 2))
        t_dense = time.perf_counter() - t
        print(f"  dense M: rho = {rho:.6g}, ||M||_2 = {nrm:.4g}, {t_dense:.2f} s; "
              f"dense / structured = {t_dense / t_blocks:.0f}x")


def _dense_reset(m, law) -> np.ndarray:
    """The reset map T_u = F^T F (I - L G_e) assembled from dense numpy pieces."""
    import control as ct

    from liftedilc import lift

    data = json.loads(LAW.read_text())
    F = lift(ct.tf(data["Q"]["num"], data["Q"]["den"], data["dt"]), m.n_in, shift=0)
    F = F.to_dense()
    L = FIRLaw(data["taps"], law.lead, law.N).to_dense()
    return (F.T @ F) @ (np.eye(m.n_in) - L @ m.G.to_dense()[-law.N:])


def _full(law, dense: bool) -> float:
    """The whole bearing certificate (reset, time-weighted, blocks): with the dense reset
    map (two dense SVDs, the naive path) or structured (section bounds, no SVD)."""
    m = ub.unbalance_model(law)
    Td = _dense_reset(m, law) if dense else None
    t = time.perf_counter()
    cert = certify_noreset(m, T_dense=Td)
    took = time.perf_counter() - t
    what = "dense reset map (2 dense SVDs)" if dense else "structured (section bounds)"
    print(f"whole certificate, N_u = {m.n_in}, {what}: {cert.summary()}; {took:.2f} s "
          f"({', '.join(f'{k} {v:.2f} s' for k, v in cert.timings.items())})")
    if dense:
        w = cert.weighting.beta
        Dv = np.power(w, np.arange(m.d, dtype=float) - (m.d - 1))
        print(f"  dense ||T||_2 = {np.linalg.norm(Td, 2):.6g}, ||D T D^-1||_2 = "
              f"{np.linalg.norm(Dv[:, None] * Td / Dv[None, :], 2):.6g} (beta = {w:g})")
    return took


def main() -> None:
    data = json.loads(LAW.read_text())
    t_dense = _full(ub.load_law(LAW, 2000), True)
    t_struct = _full(ub.load_law(LAW, 2000), False)
    print(f"  N_u = 2000: dense / structured = {t_dense / t_struct:.1f}x")
    _full(ub.load_law(LAW, 10000), False)
    for n_in in (2000, 10000):
        law = FIRLaw(data["taps"], data["lead"], n_in - data["lead"])
        _case(f"FIR law (no Q), N_u = {n_in}", law, False)


if __name__ == "__main__":
    main()
