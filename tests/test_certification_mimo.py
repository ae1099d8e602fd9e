"""Certificates of block (MIMO) maps against independent references (issue 13, item 3).

References: ``numpy.linalg.svd`` and ``eigvals`` of ``to_dense()``, a brute-force maximum
of ``sigma_max`` of the matrix symbol on a 2^16-point grid (numpy FFT of the Markov
parameters), per-axis SISO certificates of the same loops.
"""

from pathlib import Path

import control as ct
import numpy as np
import pytest

from liftedilc import CausalToeplitz, lift
from liftedilc.certification import Certificate, certify, operator_from_record, verify_certificate
from liftedilc.certification.blocks import block_frequency_bound, leading_block_radius
from liftedilc.certification.certificate import SCHEMA, SCHEMA_1
from liftedilc.operators import CausalBlockToeplitz
from liftedilc.operators.base import DenseOperator
from liftedilc.operators.blockstatespace import BlockRealization

DATA = Path(__file__).parent / "data"
DT = 1e-3


def _coupled_lags(c=0.7, taus=(0.01, 0.02)):
    """``[[g1, c g2], [c g1, g2]] = [[1, c], [c, 1]] diag(g1, g2)``, first-order lags."""
    return ct.ss(np.diag([-1 / t for t in taus]), np.diag([1 / t for t in taus]),
                 np.array([[1.0, c], [c, 1.0]]), np.zeros((2, 2)))


def _random_discrete(seed=3, n=5, p=3, radius=0.9):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= radius / np.max(np.abs(np.linalg.eigvals(A)))
    return ct.ss(A, rng.standard_normal((n, p)), rng.standard_normal((p, n)),
                 np.zeros((p, p)), 0.1)


def _two_masses(k=4e4, kc=2e4, c=20.0, mass=1.0):
    """Two masses on springs, coupled by a spring: forces in, positions out (damped)."""
    K = np.array([[k + kc, -kc], [-kc, k + kc]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-K / mass, -c / mass * np.eye(2)]])
    B = np.vstack([np.zeros((2, 2)), np.eye(2) / mass])
    C = np.hstack([np.eye(2), np.zeros((2, 2))])
    return ct.ss(A, B, C, np.zeros((2, 2)))


PLANTS = {"coupled lags": (_coupled_lags, DT), "random 3x3": (_random_discrete, None),
          "two masses": (_two_masses, 2e-4)}


def _matrix_gain(G, gamma):
    """``L = gamma H_0^{-1}`` as a one-block causal operator (a matrix P-type gain)."""
    p = G.blocks[0]
    L0 = gamma * np.linalg.inv(G.markov[0])
    return CausalBlockToeplitz(np.concatenate([L0[None], np.zeros((G.N - 1, p, p))]))


def trial_map(name, N, gamma=0.5):
    make, dt = PLANTS[name]
    sys = make()
    G = lift(sys, N) if dt is None else lift(sys, N, dt=dt)
    return CausalBlockToeplitz.identity(N, G.blocks[0]) - G @ _matrix_gain(G, gamma)


def trial_map_with_realization(name, N, gamma=0.5):
    """As :func:`trial_map`, with the gain's (static) realization: ``T`` carries one."""
    make, dt = PLANTS[name]
    G = lift(make(), N) if dt is None else lift(make(), N, dt=dt)
    p = G.blocks[0]
    L0 = gamma * np.linalg.inv(G.markov[0])
    static = BlockRealization(np.zeros((0, 0)), np.zeros((0, p)), np.zeros((p, 0)), L0)
    L = CausalBlockToeplitz(np.concatenate([L0[None], np.zeros((N - 1, p, p))]),
                            realization=static)
    return CausalBlockToeplitz.identity(N, p) - G @ L


def _markov_by_hand(real, n):
    """``D, C B, C A B, ...`` by plain repeated multiplication (the reference)."""
    out = [np.asarray(real.D, float)]
    X = np.asarray(real.B, float)
    for _ in range(n - 1):
        out.append(np.asarray(real.C, float) @ X)
        X = np.asarray(real.A, float) @ X
    return np.array(out)


def _sigma(T):
    return float(np.linalg.svd(T.to_dense(), compute_uv=False)[0])


def _brute_sup(H, M=2**16, local=512):
    """``max sigma_max`` of ``sum_k H_k e^{-jkw}`` on M equispaced frequencies, and on
    ``local`` points by direct sums within two grid steps of the grid maximum (a peak
    between grid points, e.g. a resonance, is found too)."""
    s = np.linalg.svd(np.fft.rfft(H, M, axis=0), compute_uv=False)[:, 0]
    if not local:
        return float(np.max(s))
    w0 = 2 * np.pi * int(np.argmax(s)) / M
    w = w0 + np.linspace(-4 * np.pi / M, 4 * np.pi / M, local)
    E = np.exp(-1j * np.outer(w, np.arange(H.shape[0])))
    P = (E @ H.reshape(H.shape[0], -1)).reshape(local, *H.shape[1:])
    return max(float(np.max(s)), float(np.max(np.linalg.svd(P, compute_uv=False)[:, 0])))


@pytest.mark.parametrize("name", sorted(PLANTS))
def test_bracket_contains_the_dense_norm(name):
    T = trial_map(name, 150)
    s = _sigma(T)
    cert = certify(T, dense=False)          # bracket: matrix-symbol bound and witnesses
    assert cert.norm["upper_method"] == "block frequency bound (N-tap matrix symbol)"
    assert cert.lower <= s * (1 + 1e-13)
    assert s <= cert.upper * (1 + 1e-13)
    for w in cert.witnesses:
        assert w["lower"] <= s * (1 + 1e-13), w["method"]
    # Lanczos from the vector sinusoid reaches the dense norm at this size.
    assert (s - cert.lower) / s < 1e-9
    dense = certify(T)                       # N p <= 1000: the dense SVD path
    assert dense.norm["dense"] is not None
    assert dense.lower <= s * (1 + 1e-13) <= dense.upper * (1 + 2e-13)
    assert dense.blocks == T.blocks and dense.N == 150


@pytest.mark.parametrize("name", sorted(PLANTS))
def test_symbol_bound_is_above_a_brute_force_grid_and_tight(name):
    T = trial_map(name, 4000)
    H = np.asarray(T.markov)
    b = block_frequency_bound(H)
    brute = _brute_sup(H)
    assert b.upper >= brute
    assert b.upper <= brute * (1 + 1e-4)
    assert b.grid_max <= b.upper


@pytest.mark.parametrize(("name", "gap"), [("coupled lags", 2e-5), ("two masses", 5e-3)])
def test_witness_at_large_N_is_close_to_the_supremum(name, gap):
    # The sine window's spectral width pi/N against the peak's curvature (lags of 10-20
    # samples: ~ (pi / N)^2 400 = 1e-5); the two masses have a
    # resonance (zeta = 0.05) about 0.004 rad/sample wide, so N = 20000 loses ~(0.04)^2.
    T = trial_map(name, 20000)
    cert = certify(T, lanczos=False)
    assert cert.norm["lower_method"].startswith("sine-windowed vector sinusoid")
    brute = _brute_sup(np.asarray(T.markov), local=0)
    assert cert.lower <= brute * (1 + 1e-12) <= cert.upper * (1 + 1e-12)
    assert (cert.upper - cert.lower) / cert.upper < gap


@pytest.mark.parametrize("name", sorted(PLANTS))
def test_N_independent_bound_from_the_block_realization(name):
    T = trial_map_with_realization(name, 100)
    cert = certify(T, sup=True)        # (at this N the dense bound decides the verdict)
    sup = cert.sup_bound
    assert sup is not None and sup["all_N"]
    # Above sigma_max of the impulse response (20000 taps, by hand) on a fine grid, and
    # above ||T_N||_2 for several N (dense SVD), never far above the former.
    brute = _brute_sup(_markov_by_hand(T.realization, 20000), local=0)
    assert brute <= sup["upper"] <= brute * (1 + 1e-4)
    for N in (20, 100, 200):
        assert _sigma(trial_map_with_realization(name, N)) <= sup["upper"]
    assert verify_certificate(cert.to_json()).ok


@pytest.mark.parametrize("name", sorted(PLANTS))
def test_spectral_radius_is_that_of_the_leading_block(name):
    T = trial_map(name, 3)
    cert = certify(T)
    sr = cert.spectral_radius
    H0 = np.asarray(T.markov[0])
    rho0 = float(np.max(np.abs(np.linalg.eigvals(H0))))
    assert sr["lower"] <= rho0 <= sr["upper"]
    assert sr["value"] == pytest.approx(rho0, rel=1e-12)
    # Each eigenvalue of H_0 is an N-fold eigenvalue of the dense map (ill-conditioned:
    # the dense solver finds it to about eps^(1/N)).
    dense = float(np.max(np.abs(np.linalg.eigvals(T.to_dense()))))
    assert dense == pytest.approx(rho0, rel=1e-4)


def test_leading_block_enclosure_on_random_blocks():
    rng = np.random.default_rng(0)
    for _ in range(40):
        p = int(rng.integers(2, 6))
        A = rng.standard_normal((p, p)) * rng.choice([1e-3, 1.0, 1e3])
        r = leading_block_radius(A)
        rho = float(np.max(np.abs(np.linalg.eigvals(A))))
        assert r.lower <= rho * (1 + 1e-12) and rho <= r.upper * (1 + 1e-12)
        assert r.upper <= 1.1 * rho and r.lower >= rho / 1.1
    tri = leading_block_radius(np.array([[0.5, 0.0], [3.0, -0.9]]))
    assert (tri.lower, tri.upper, tri.exact) == (0.9, 0.9, True)


def test_per_axis_siso_certificates_mislead_under_coupling():
    # Per-axis design: L_i = (1 - a_i) / h_i on each axis's own channel G_ii (what a
    # decentralized SISO certificate checks), T_i = 1 - G_ii L_i: each one monotonic.
    N = 300
    G = lift(_coupled_lags(0.7), N, dt=DT)
    a = np.exp(-DT / np.array([0.01, 0.02]))
    gains = (1 - a) / np.diag(G.markov[0])
    for i in range(2):
        Ti = CausalToeplitz.identity(N) - G[i, i].as_causal() * float(gains[i])
        assert certify(Ti).verdict == "monotonic"
    L = CausalBlockToeplitz(np.concatenate([np.diag(gains)[None], np.zeros((N - 1, 2, 2))]))
    T = CausalBlockToeplitz.identity(N, 2) - G @ L
    cert = certify(T)
    # The coupled map is not monotonic (its spectral radius < 1 is proven too).
    assert cert.verdict == "asymptotic only"
    assert cert.lower > 1.0 and cert.spectral_radius["upper"] < 1.0
    assert _sigma(T) > 1.0
    assert verify_certificate(cert.to_json()).ok


def test_block_certificate_round_trip_and_verify():
    T = trial_map("random 3x3", 60)
    cert = certify(T, dense=False)
    doc = cert.to_dict()
    assert doc["schema"] == SCHEMA and doc["blocks"] == [3, 3] and doc["N"] == 60
    again = Certificate.from_json(cert.to_json())
    assert again.blocks == (3, 3)
    assert again.to_dict()["certificate_sha256"] == doc["certificate_sha256"]
    op = operator_from_record(again.operator)
    np.testing.assert_array_equal(op.markov, T.markov)
    res = verify_certificate(cert.to_json())
    assert res.ok, res.report()


def test_long_block_certificate_rebuilds_its_vector_sinusoid():
    T = trial_map("coupled lags", 5000)
    cert = certify(T, lanczos=False)
    assert cert.witness["generator"]["kind"] == "block_sinusoid"
    assert verify_certificate(cert.to_dict()).ok
    d = cert.to_dict()
    d["witness"]["generator"]["direction_real"][0] *= 0.5
    from liftedilc.certification import content_hash

    d["certificate_sha256"] = content_hash(d)
    assert not verify_certificate(d).ok


def test_dense_block_map_is_certified_by_the_dense_svd():
    rng = np.random.default_rng(5)
    A = 0.2 * rng.standard_normal((12, 12))
    cert = certify(DenseOperator(A, blocks=(3, 3)))
    s = float(np.linalg.svd(A, compute_uv=False)[0])
    assert cert.lower <= s * (1 + 1e-13) <= cert.upper * (1 + 1e-13)
    assert cert.blocks == (3, 3) and cert.N == 4
    assert verify_certificate(cert.to_json()).ok


@pytest.mark.parametrize("fixture", ["certificate_schema1_causal.json",
                                     "certificate_schema1_dense.json"])
def test_schema_1_certificates_still_verify(fixture):
    path = DATA / fixture
    old = Certificate.load(path)
    assert old.schema == SCHEMA_1
    import json

    enc = json.loads(path.read_text())
    # Read and written back in schema 1: the content hash is unchanged.
    assert old.to_dict()["certificate_sha256"] == enc["certificate_sha256"]
    res = verify_certificate(path)
    assert res.ok, res.report()
    from liftedilc.certification import content_hash

    enc["verdict"] = "monotonic" if enc["verdict"] != "monotonic" else "inconclusive"
    enc["certificate_sha256"] = content_hash(enc)
    assert not verify_certificate(enc).ok


def test_single_channel_block_operator_is_certified_as_siso():
    # A 1 x 1 block operator with its block realization: the SISO bounds, the block sup.
    sys1 = ct.ss(np.diag([0.9, 0.5]), np.array([[1.0], [1.0]]), np.array([[1.0, -0.5]]),
                 np.zeros((1, 1)), 1.0)
    G = lift(sys1, 3000)
    Gb = CausalBlockToeplitz.from_siso(G.as_causal())
    cert = certify(Gb)
    ref = certify(G.as_causal())
    # sup |G| = G(1) = 1/(1 - 0.9) - 0.5/(1 - 0.5) = 9 (shifted by one sample).
    assert cert.sup_bound["all_N"] and 9.0 <= cert.sup <= 9.0 * (1 + 1e-8)
    assert cert.lower == pytest.approx(ref.lower, rel=1e-9)
    assert cert.upper == pytest.approx(ref.upper, rel=1e-9)
    assert verify_certificate(cert.to_json()).ok


@pytest.mark.parametrize("seed", range(12))
def test_random_block_maps_bracket_the_dense_norm(seed):
    # Random decaying block taps, scaled over 400 orders of magnitude (the bounds rescale
    # by powers of two), some with a dominant leading block.
    rng = np.random.default_rng(seed)
    p = int(rng.integers(2, 4))
    N = int(rng.integers(8, 60))
    H = rng.standard_normal((N, p, p)) * (rng.uniform(0.3, 0.95) ** np.arange(N))[:, None, None]
    if seed % 3 == 0:
        H[0] += 3 * np.eye(p)
    H *= [1.0, 1e-200, 1e200][seed % 3]
    T = CausalBlockToeplitz(H)
    s = _sigma(T)
    cert = certify(T, dense=False)
    assert cert.lower <= s * (1 + 1e-12) and s <= cert.upper * (1 + 1e-12)
    assert cert.upper <= s * 2            # a bracket, not just a bound
    sr = cert.spectral_radius
    rho = float(np.max(np.abs(np.linalg.eigvals(H[0]))))
    assert sr["lower"] <= rho * (1 + 1e-12) and rho <= sr["upper"] * (1 + 1e-12)


def test_power_iterations_raise_the_vector_witness():
    T = trial_map("two masses", 2000)
    plain = certify(T, lanczos=False)
    more = certify(T, lanczos=False, power_iterations=3)
    assert more.witness["generator"]["power_iterations"] == 3
    assert plain.lower < more.lower <= more.upper
    assert verify_certificate(more.to_json()).ok


def test_plot_of_a_block_certificate_draws_sigma_max_against_numpy(tmp_path):
    import matplotlib.figure

    T = trial_map("coupled lags", 40)
    cert = certify(T)
    ax = matplotlib.figure.Figure().add_subplot()
    fig = cert.plot(ax=ax)
    assert fig is ax.figure and len(fig.axes) == 1
    y = ax.lines[0].get_ydata()
    w = np.linspace(0, np.pi, y.size)
    # Independent reference: the blocks h_k of the dense map's first block column (a causal
    # Toeplitz section) and sigma_max of sum_k h_k e^{-jwk} by numpy.
    D = T.to_dense()
    assert np.allclose(np.triu(D, 2), 0)
    h = D[:, :2].reshape(-1, 2, 2)
    H = np.einsum("wk,kij->wij", np.exp(-1j * np.outer(w, np.arange(h.shape[0]))), h)
    np.testing.assert_allclose(y, np.linalg.svd(H, compute_uv=False)[:, 0], rtol=1e-9)
