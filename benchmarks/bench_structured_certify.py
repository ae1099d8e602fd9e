"""Benchmark: certify of Q-filtered input maps by the structured bound against the dense
SVD, in the same run.

Map: ``T_u = Q (I - L P G)`` of :class:`~liftedilc.laws.q_filtered.QFilteredLaw` with a
zero-phase second-order Butterworth ``Q`` at 100 Hz (dt = 1e-4 s), lead 3, ``L`` two taps
(``gain`` at advance 1, ``gain / 12`` causal; gain 0.6: ``||T_u||_2 = 0.35``, gain 0.03:
``||T_u||_2 = 0.97``), and the resonant plant ``w^2 / (s^2 + 2 zeta w s + w^2)`` at 300 Hz,
``zeta = 0.05`` (ZOH). Printed per N: ``certify(T)`` time (default options: structured
bound, sinusoid witness; Lanczos only when the bound does not decide), the dense SVD time
(``scipy.linalg.svdvals`` of the densified map, N + lead <= 4003 only), their ratio, the
certified bracket ``[lower, upper]``, the looseness ``upper - ||T||_2`` (dense) and the
verdict. The physical floor is one FFT matvec of length N (printed too).

Then the lightly damped case (:func:`main_light`): the slow design (gain 0.03) on the
same resonance with ``zeta = 0.001`` (plant memory ``1 / (zeta w Ts)`` ~ 5300 samples) at
N = 1e4, 2e4, 1e5: ``certify(T)`` time, its bracket (the lower end is its windowed-sinusoid
witness), a power-iteration witness (``||T x||`` after 60 steps on ``T^T T``, matvecs
only; the dense SVD is not affordable there), the verdict,
and the bound of the previous construction (2 x 2 compression and factor bound only) for
comparison (``--light``: this part only).

Then the same for a two-channel map (:func:`block_q_filtered_map`). Run: ``python
benchmarks/bench_structured_certify.py`` (``--blocks``: the two-channel part only; ``--light``: the
lightly damped part only; ``--stress``: designs near 1, a causal ``Q``, an open-loop
unstable plant, ``zeta = 0.0002``, against a power-iteration witness).
"""

from __future__ import annotations

import time

import control as ct
import numpy as np
import scipy.linalg as sla
import scipy.signal as sig

from liftedilc import certify, lift
from liftedilc.laws.q_filtered import QFilteredLaw

DT = 1e-4


def q_filtered_map(N: int, gain: float, zeta: float = 0.05, lead: int = 3):
    w = 2 * np.pi * 300.0
    P = ct.c2d(ct.tf([w * w], [1, 2 * zeta * w, w * w]), DT)
    b, a = sig.butter(2, 100.0, fs=1 / DT)
    taps = np.zeros(lead + 2)
    taps[lead - 1], taps[-1] = gain, 0.05 * gain / 0.6
    law = QFilteredLaw(taps, lead, N, Q=ct.tf(b, a, DT), zero_phase=True)
    return law.trial_maps(lift(P, N + lead)).input


def block_q_filtered_map(N: int, lead: int = 1):
    """Two coupled first-order channels (time constants 1 and 2 ms, inputs mixed by
    ``[[1, 0.3], [0.2, 1]]``), a zero-phase 300 Hz ``Q`` per channel, ``L`` the inverse of
    the mixing at advance 1 (0.5 times) plus 0.05 causal: a ``2 (N + lead)``-square map."""
    mix = np.array([[1.0, 0.3], [0.2, 1.0]])
    S = ct.append(ct.ss(ct.c2d(ct.tf([1.0], [1e-3, 1.0]), DT)),
                  ct.ss(ct.c2d(ct.tf([1.0], [2e-3, 1.0]), DT)))
    P = ct.ss(S.A, S.B @ mix, S.C, S.D @ mix, DT)
    b, a = sig.butter(2, 300.0, fs=1 / DT)
    Fq = ct.ss(ct.tf(b, a, DT))
    taps = np.zeros((lead + 3, 2, 2))
    taps[lead - 1], taps[-1] = 0.5 * np.linalg.inv(mix), 0.05 * np.eye(2)
    law = QFilteredLaw(taps, lead, N, Q=ct.append(Fq, Fq), zero_phase=True)
    return law.trial_maps(lift(P, N + lead)).input


def main_blocks() -> None:
    """The two-channel map: certify against the dense SVD (up to 2 (N + lead) = 4002)."""
    print(f"\ntwo channels: {'N':>7} {'entries':>8} {'certify [s]':>11} {'dense SVD [s]':>13} "
          f"{'ratio':>7} {'lower':>10} {'upper':>10} {'upper - dense':>13} verdict")
    for N in (400, 1000, 2000, 4000, 10_000):
        T = block_q_filtered_map(N)
        t = time.perf_counter()
        cert = certify(T)
        t_cert = time.perf_counter() - t
        if T.shape[0] <= 4002:
            t = time.perf_counter()
            s = sla.svdvals(T.to_dense())[0]
            t_svd = time.perf_counter() - t
            dense, ratio, loose = f"{t_svd:13.2f}", f"{t_svd / t_cert:7.1f}", \
                f"{cert.upper - s:13.2e}"
        else:
            dense, ratio, loose = f"{'-':>13}", f"{'-':>7}", f"{'-':>13}"
        print(f"{'':>13}{N:>7} {T.shape[0]:>8} {t_cert:>11.2f} {dense} {ratio} "
              f"{cert.lower:>10.6f} {cert.upper:>10.6f} {loose} {cert.verdict}")


def power_witness(T, steps: int = 60) -> float:
    """``||T x|| / ||x||`` after ``steps`` power steps on ``T^T T`` (a lower bound)."""
    x = np.random.default_rng(7).standard_normal(T.shape[0])
    for _ in range(steps):
        x = T.rmatvec(T.matvec(x))
        x /= np.linalg.norm(x)
    return float(np.linalg.norm(T.matvec(x)))


def previous_bound(T) -> float:
    """The bound before the complement bound: ``min(symbol + ||E||, 2 x 2 compression)``
    and, for zero phase, the factor bound (the complement bound disabled)."""
    import liftedilc.certification.sections as sections

    saved = sections.complement_bound
    sections.complement_bound = lambda *a, **k: (float("inf"), float("inf"))
    saved_n = sections.FACTOR_DECIDED_MAX_N
    sections.FACTOR_DECIDED_MAX_N = 10**12
    try:
        return sections.section_bound(T).upper
    finally:
        sections.complement_bound = saved
        sections.FACTOR_DECIDED_MAX_N = saved_n


def main_light() -> None:
    """zeta = 0.001, the slow design: certify against a power-iteration witness."""
    print(f"\nzeta = 0.001, gain 0.03: {'N':>7} {'certify [s]':>11} {'lower':>10} "
          f"{'upper':>10} {'power':>10} {'upper - lower':>13} {'previous':>9} verdict")
    for N in (10_000, 20_000, 100_000):
        T = q_filtered_map(N, 0.03, zeta=0.001)
        t = time.perf_counter()
        cert = certify(T)
        t_cert = time.perf_counter() - t
        w = power_witness(T)
        prev = previous_bound(T)
        print(f"{'':>26}{N:>7} {t_cert:>11.2f} {cert.lower:>10.6f} {cert.upper:>10.6f} "
              f"{w:>10.6f} {cert.upper - max(w, cert.lower):>13.2e} {prev:>9.4f} "
              f"{cert.verdict}")


def stress_maps():
    """Designs near 1 and slower plants (``--stress``): name, map builder."""
    def resonant(zeta):
        w = 2 * np.pi * 300.0
        return ct.c2d(ct.tf([w * w], [1, 2 * zeta * w, w * w]), DT)

    def unstable():
        return ct.feedback(200.0 * ct.c2d(ct.tf([1.0], [1.0, -20.0]), DT), 1)

    def build(P, order, fc, gain, zero_phase, lead=3):
        b, a = sig.butter(order, fc, fs=1 / DT)
        taps = np.zeros(lead + 2)
        taps[lead - 1], taps[-1] = gain, 0.05 * gain / 0.6
        return lambda N: QFilteredLaw(taps, lead, N, Q=ct.tf(b, a, DT),
                                      zero_phase=zero_phase).trial_maps(
            lift(P, N + lead)).input

    return [("zeta 0.001, zero phase, gain 0.002", build(resonant(0.001), 2, 100.0, 0.002, True)),
            ("zeta 0.001, causal Q, gain 0.003", build(resonant(0.001), 2, 100.0, 0.003, False)),
            ("zeta 0.001, zero phase 30 Hz 1st order", build(resonant(0.001), 1, 30.0, 0.05, True)),
            ("open-loop unstable, stabilized, gain 0.01", build(unstable(), 2, 100.0, 0.01, True)),
            ("zeta 0.0002, zero phase, gain 0.03", build(resonant(0.0002), 2, 100.0, 0.03, True))]


def main_stress() -> None:
    """Bounds near 1 and slower plants: certify against a power-iteration witness."""
    print(f"\n{'design':>42} {'N':>7} {'certify [s]':>11} {'lower':>10} {'upper':>10} verdict")
    for name, make in stress_maps():
        for N in (10_000, 100_000):
            T = make(N)
            t = time.perf_counter()
            cert = certify(T)
            t_cert = time.perf_counter() - t
            lower = max(cert.lower, power_witness(T, 30))
            print(f"{name:>42} {N:>7} {t_cert:>11.2f} {lower:>10.6f} {cert.upper:>10.6f} "
                  f"{cert.verdict}")


def main() -> None:
    print(f"{'gain':>5} {'N':>7} {'certify [s]':>11} {'dense SVD [s]':>13} {'ratio':>7} "
          f"{'matvec [ms]':>11} {'lower':>10} {'upper':>10} {'upper - dense':>13} verdict")
    for gain, N in [(g, N) for g in (0.6, 0.03) for N in (1000, 2000, 4000, 10_000, 100_000)]:
        T = q_filtered_map(N, gain)
        t = time.perf_counter()
        cert = certify(T)
        t_cert = time.perf_counter() - t
        x = np.random.default_rng(0).standard_normal(T.shape[0])
        t = time.perf_counter()
        T.matvec(x)
        t_mv = 1e3 * (time.perf_counter() - t)
        if T.shape[0] <= 4003:
            t = time.perf_counter()
            s = sla.svdvals(T.to_dense())[0]
            t_svd = time.perf_counter() - t
            dense, ratio, loose = f"{t_svd:13.2f}", f"{t_svd / t_cert:7.1f}", \
                f"{cert.upper - s:13.2e}"
        else:
            dense, ratio, loose = f"{'-':>13}", f"{'-':>7}", f"{'-':>13}"
        print(f"{gain:>5} {N:>7} {t_cert:>11.2f} {dense} {ratio} {t_mv:>11.2f} {cert.lower:>10.6f} "
              f"{cert.upper:>10.6f} {loose} {cert.verdict}")


if __name__ == "__main__":
    import sys

    if "--stress" in sys.argv:
        main_stress()
    elif "--light" in sys.argv:
        main_light()
    else:
        if "--blocks" not in sys.argv:
            main()
            main_light()
        main_blocks()
