"""Repetitive control: the exact period lifting against the causal law run sample by sample,
and the finite-period certificate against the N -> infinity frequency condition."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from liftedilc import inner_loop, lift
from liftedilc.certification.noreset import certify_noreset
from liftedilc.errors import DimensionError, SystemTypeError
from liftedilc.repetitive import (
    frequency_condition,
    repetitive_model,
    simulate_repetitive_time_domain,
)

DT = 0.01


def _msd() -> ct.StateSpace:
    return ct.c2d(ct.ss([[0, 1], [-64, -8.0]], [[0, 0], [64, 32]], [[1, 0]], [[0, 0]]), DT)


def _unstable_loop() -> ct.StateSpace:
    plant = ct.ss([[0, 1], [4, 0]], [[0, 0], [1, 1]], [[1, 0]], [[0, 0]])
    return inner_loop(plant, ct.tf([3.0, 30.0], [0.002, 1.0]), dt=DT).system[0, :]


def _law(loop):
    """A gradient-type L (12 taps, lead 11) and a causal Q with |Q| <= 0.95."""
    G = lift(loop[0, 0], 240, shift=1).to_dense()
    taps = lift(loop[0, 0], 12, shift=1).column[::-1] / np.linalg.norm(G, 2) ** 2
    return taps, 11, ct.tf([0.25 * np.sqrt(0.9)], [1, -0.75], DT)


@pytest.mark.parametrize("with_q", [True, False])
@pytest.mark.parametrize("make_loop", [_msd, _unstable_loop], ids=["stable", "unstable plant"])
def test_lifting_matches_the_causal_law_sample_by_sample(make_loop, with_q):
    loop = make_loop()
    taps, lead, Q = _law(loop)
    taps = np.concatenate([taps, [0.3 * taps[-1], -0.1 * taps[-1]]])    # a lag of 2 too
    N, K = 30, 5
    rc = repetitive_model(loop, taps, lead, N, Q=Q if with_q else None)
    w = np.random.default_rng(1).standard_normal((N * (K + 1), loop.ninputs - 1))
    E = rc.simulate(K, lambda k: w[k * N:(k + 1) * N])
    ref = simulate_repetitive_time_domain(loop, taps, lead, N, N * (K + 1),
                                          Q=Q if with_q else None, exogenous=w)
    assert np.max(np.abs(E.ravel() - ref)) <= 1e-12 * np.max(np.abs(ref))
    # The period map applied to (sigma, P) is the dense M of the blocks.
    z = np.random.default_rng(2).standard_normal(rc.n + rc.d)
    s1, P1, _ = rc.period(z[:rc.n], z[rc.n:])
    assert np.allclose(np.concatenate([s1, P1]), rc.to_dense() @ z, rtol=1e-12, atol=1e-12)


def test_finite_period_certificate_against_the_frequency_condition():
    loop = _msd()
    taps, lead, Q = _law(loop)
    sup, _ = frequency_condition(loop, taps, lead, Q=Q)
    assert sup < 1.0
    rho = {}
    for N in (60, 240):
        rc = repetitive_model(loop, taps, lead, N, Q=Q)
        rho[N] = float(np.max(np.abs(np.linalg.eigvals(rc.to_dense()))))
    # Period-map eigenvalues are z^N with z^N ~ Q (1 - G L)(z): rho -> sup as N grows.
    assert abs(rho[240] - sup) < 0.01
    cert = certify_noreset(rc, model_name="repetitive")
    assert cert.model == "repetitive"
    assert cert.verdict == "monotonic"
    assert rho[240] <= cert.bound < 1.0


def test_bad_repetitive_input():
    loop = _msd()
    with pytest.raises(DimensionError, match="2 lead"):
        repetitive_model(loop, np.ones(12), 11, 10)
    with pytest.raises(SystemTypeError, match="zero-phase|discrete"):
        repetitive_model(loop, np.ones(3), 1, 10, Q=ct.tf([1.0], [1.0, 1.0]))


def test_frequency_condition_refuses_a_continuous_q():
    import control as ct

    from liftedilc.errors import SystemTypeError
    from liftedilc.repetitive import frequency_condition

    loop = ct.ss([[0.5]], [[1.0, 1.0]], [[0.5]], [[0, 0]], 1.0)
    with pytest.raises(SystemTypeError, match="discrete"):
        frequency_condition(loop, [1.0], 0, Q=ct.tf([1], [0.1, 1]))
