"""Learning-filter and compensation-gain synthesis: known optima, dense references,
time-domain simulation, solver paths and bad input."""

import json
import warnings

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from liftedilc import (
    CausalToeplitz,
    DimensionError,
    InverseGrowthWarning,
    ParameterError,
    Toeplitz,
    lift,
    sampling_zeros,
)
from liftedilc.apps.amb import amb_eso, amb_linear_model
from liftedilc.errors import (
    CausalLimitWarning,
    InaccurateSolutionWarning,
    InvalidChoiceError,
    NonFiniteError,
    NotSISOError,
    SampleTimeError,
    SolverFailedError,
    SystemTypeError,
    UnstableLoopError,
)
from liftedilc.operators.frequency import fir_frequency_response
from liftedilc.synthesis import (
    causal_limit,
    certify_design,
    design_trial_map,
    inverse_model_filter,
    learning_correction,
    synthesize_compensation_gain,
    synthesize_learning_filter,
)

DT = 0.1


def third_order(wn=1.0, zeta=0.1, tau=0.5):
    """Stable, lightly damped, relative degree 3: ZOH gives a sampling zero outside |z|=1."""
    return ct.tf([wn**2], [1, 2 * zeta * wn, wn**2]) * ct.tf([1], [tau, 1])


def first_order(a, b=2.0):
    """H(z) = b / (z - a): shift 1, G(z) = b / (1 - a z^-1)."""
    return ct.tf([b], [1, -a], 1.0)


def quiet(fn, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CausalLimitWarning)
        warnings.simplefilter("ignore", InaccurateSolutionWarning)
        return fn(*args, **kw)


def amb_closed_loop():
    """The AMB (open-loop unstable) under a stabilizing state feedback, voltage reference in."""
    sys = amb_linear_model()
    A, B, C = sys.A, sys.B[:, [0]], sys.C
    K = ct.place(A, B, [-1500.0, -2000.0, -2500.0])
    return ct.ss(A - B @ K, B, C, 0)


# ------------------------------------------------------------------ reference optima
def test_static_plant_reaches_zero_both_methods():
    g0 = 2.5
    plant = ct.tf([g0], [1], 1.0)
    taps, lead, obj = synthesize_learning_filter(plant, 1, grid=64)
    assert lead == 0
    assert_allclose(taps, [1 / g0], rtol=1e-6)
    assert obj < 1e-7
    d = synthesize_learning_filter(plant, 1, method="lifted", N=6)
    assert_allclose(d.taps, [1 / g0], rtol=1e-6)
    assert d.objective < 1e-7


@pytest.mark.parametrize("a", [0.5, -0.3, 0.8])
def test_first_order_one_tap_analytic_optimum(a):
    # |1 - c/(1 - a e^{-jw})| with c = l b is linear-fractional in cos w: extremes at
    # w = 0 and pi; equalizing them gives c = 1 - a^2 and the optimum |a|.
    b = 2.0
    d = synthesize_learning_filter(first_order(a, b), 1, grid=257)
    assert_allclose(d.taps, [(1 - a**2) / b], rtol=1e-5)
    assert_allclose(d.objective, abs(a), rtol=1e-6)
    assert_allclose(d.offgrid.worst, abs(a), rtol=1e-6)  # the extremes are grid points
    assert d.causal_limit is None
    assert d.exact_toeplitz


def test_relative_degree_3_causal_limit_and_lead_escape():
    plant = third_order()
    z = sampling_zeros(plant, dt=DT)
    z_out = z[np.abs(z) > 1]
    assert z_out.size == 1 and z_out[0].real < -3
    with pytest.warns(CausalLimitWarning, match=f"{z_out[0].real:.6g}"):
        causal = synthesize_learning_filter(plant, 16, 0, dt=DT, grid=512)
    assert causal.objective >= 1 - 1e-6
    assert causal.offgrid.worst >= 1 - 1e-6
    assert causal.objective <= 1 + 1e-4  # L = 0 attains 1: the optimum is exactly 1
    assert causal.causal_limit is not None
    assert_allclose(causal.causal_limit.zero, z_out[0], rtol=1e-9)
    assert causal.causal_limit.bound == 1.0
    assert "lead taps" in causal.messages[0]
    lim = causal_limit(plant, dt=DT)
    assert_allclose(lim.zero, z_out[0], rtol=1e-12)
    assert causal_limit(first_order(0.5)) is None

    with warnings.catch_warnings():
        warnings.simplefilter("error", CausalLimitWarning)
        pre = synthesize_learning_filter(plant, 16, 10, dt=DT, grid=512)
    assert pre.objective < 1e-3
    assert pre.offgrid.worst < 1e-3
    assert pre.causal_limit is None
    cert = certify_design(pre, 100)
    assert cert.verdict == "monotonic" and cert.upper < 1e-3 and cert.exact_toeplitz
    # The same filter, truncated at the trial start, loses the Toeplitz structure.
    trunc = certify_design(pre, 100, window="truncated")
    assert not trunc.exact_toeplitz
    assert trunc.lower > 1


# ------------------------------------------------------------------ trial maps
def _extended_dense(g, taps, lead, N):
    """Dense pre-actuated product built entry by entry: Gext (N x N+lead), Lext (N+lead x N)."""
    Lext = np.zeros((N + lead, N))
    for m in range(-lead, N):
        for j in range(N):
            k = m - j + lead
            if 0 <= k < len(taps):
                Lext[m + lead, j] = taps[k]
    Gext = np.zeros((N, N + lead))
    for i in range(N):
        for m in range(-lead, i + 1):
            Gext[i, m + lead] = g[i - m]
    return np.eye(N) - Gext @ Lext


def _simulate_trial(sysd, shift, u, lead, N, ref):
    """Error e(0..N-1) of one trial: input u(-lead..), y from rest at time -lead."""
    pad = np.concatenate([u, np.zeros(N + lead + shift - u.size)])
    y = ct.forced_response(sysd, U=pad).outputs
    return ref - y[lead + shift: lead + shift + N]


@pytest.mark.parametrize("plant,dt", [(third_order(), DT), (first_order(0.7), None),
                                      (first_order(1.05), None)])
def test_trial_map_dense_reference_and_simulation(plant, dt):
    N, lead = 24, 4
    # A lifted design works for unstable plants too (finite trial).
    d = quiet(synthesize_learning_filter, plant, 6, lead, dt=dt, method="lifted", N=12)
    G = lift(plant, N + lead, dt=dt)
    g = G.column
    T = design_trial_map(d, N)
    assert isinstance(T, Toeplitz)
    ref = _extended_dense(g, d.taps, lead, N)
    # Rounding is relative to the pieces (the map itself may be tiny: a good design).
    atol = 1e-12 * (1 + np.abs(g).sum() * np.abs(d.taps).sum())
    assert_allclose(T.to_dense(), ref, rtol=0, atol=atol)
    Tt = design_trial_map(d, N, window="truncated")
    Lt = Toeplitz(d.taps, lead, N).to_dense()
    ref_t = np.eye(N) - lift(plant, N, dt=dt).to_dense() @ Lt
    assert_allclose(Tt, ref_t, rtol=0, atol=atol)

    rng = np.random.default_rng(1)
    r = rng.standard_normal(N)
    sysd, shift = G.system, G.shift
    # Pre-actuated: input window -lead..N-1.
    u0 = rng.standard_normal(N + lead)
    e0 = _simulate_trial(sysd, shift, u0, lead, N, r)
    u1 = u0 + learning_correction(d, e0)
    e1 = _simulate_trial(sysd, shift, u1, lead, N, r)
    assert_allclose(e1, T.matvec(e0), rtol=0, atol=1e-9 * atol * np.abs(e0).max() / 1e-12)
    # Truncated: input window 0..N-1 only.
    v0 = rng.standard_normal(N)
    f0 = _simulate_trial(sysd, shift, v0, 0, N, r)
    v1 = v0 + learning_correction(d, f0, window="truncated")
    f1 = _simulate_trial(sysd, shift, v1, 0, N, r)
    assert_allclose(f1, Tt @ f0, rtol=0, atol=1e-9 * atol * np.abs(f0).max() / 1e-12)


def test_learning_correction_is_the_written_out_convolution():
    # learning_correction returns Delta u = L e, not u_{k+1}; the reference is the
    # convolution written out sample by sample.
    d = synthesize_learning_filter(third_order(), 4, 2, dt=DT, grid=64)
    e = np.random.default_rng(3).standard_normal(9)
    ref = np.array([sum(d.taps[k] * e[m + d.lead - k] for k in range(d.taps.size)
                        if 0 <= m + d.lead - k < e.size) for m in range(-d.lead, e.size)])
    assert_allclose(learning_correction(d, e), ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def _is_toeplitz(T, tol):
    # Constant diagonals, checked entry by entry against the first row and column.
    T = np.asarray(T)
    n = T.shape[0]
    return all(np.all(np.abs(np.diag(T, k) - np.diag(T, k)[0]) <= tol)
               for k in range(-n + 1, n))


@pytest.mark.parametrize("lead,window,Q", [
    (0, "pre-actuated", None), (3, "pre-actuated", None), (3, "truncated", None),
    (0, "truncated", None), (0, "pre-actuated", ct.tf([0.5, 0.5], [1, 0], DT)),
    (3, "pre-actuated", ct.tf([0.5, 0.5], [1, 0], DT)),
    (0, "pre-actuated", ([0.25, 0.5, 0.25], 1)),
])
def test_exact_toeplitz_flag_matches_the_dense_map(lead, window, Q):
    d = quiet(synthesize_learning_filter, third_order(), 5, lead, dt=DT, grid=64,
              window=window, Q=Q)
    T = design_trial_map(d, 20)
    dense = T.to_dense() if hasattr(T, "to_dense") else T
    assert d.exact_toeplitz == _is_toeplitz(dense, 1e-9 * np.abs(dense).max())
    assert certify_design(d, 20).exact_toeplitz == d.exact_toeplitz


def test_socp_vs_sdp_small_N():
    plant, N = third_order(), 16
    socp = synthesize_learning_filter(plant, 8, 4, dt=DT, grid=512)
    sdp = synthesize_learning_filter(plant, 8, 4, dt=DT, method="lifted", N=N)
    lifted_of_socp = np.linalg.norm(design_trial_map(socp, N).to_dense(), 2)
    # Pre-actuated: lifted norm <= frequency sup; the SDP minimizes the lifted norm.
    assert lifted_of_socp <= socp.offgrid.worst * (1 + 1e-9)
    assert sdp.objective <= lifted_of_socp * (1 + 1e-5)
    # The objective is recomputed by us: a dense SVD of the designed map.
    assert_allclose(sdp.objective, np.linalg.norm(design_trial_map(sdp, N).to_dense(), 2),
                    rtol=1e-10)
    assert_allclose(sdp.solver_objective, sdp.objective, rtol=1e-4)
    assert sdp.solver.solver == "CLARABEL" and sdp.solver.iterations > 0
    assert sdp.solver.solve_time > 0 and sdp.N == N and sdp.omega is None
    # The frequency sup of the SDP design bounds its lifted norm at every N.
    assert certify_design(sdp, 5000).upper <= sdp.offgrid.worst * (1 + 1e-3)


def test_lifted_sdp_hankel_form_matches_generic_lmi():
    # The Toeplitz path (two N x N LMIs on X J) and the generic 2N LMI give one optimum.
    from liftedilc.synthesis.fir import _shift_sections
    from liftedilc.synthesis.solve import _sdp, _StatsAccumulator

    N, lead, n = 12, 3, 7
    g = lift(third_order(), N + lead, dt=DT).column
    Ms = _shift_sections(g, n, lead, N, "pre-actuated") / np.abs(g).sum()
    blocks = [(np.eye(N), Ms)]
    xh, th = _sdp(blocks, None, None, None, {}, _StatsAccumulator(), toeplitz=True)
    xg, tg = _sdp(blocks, None, None, None, {}, _StatsAccumulator(), toeplitz=False)
    sh = np.linalg.norm(np.eye(N) - np.tensordot(xh, Ms, 1), 2)
    sg = np.linalg.norm(np.eye(N) - np.tensordot(xg, Ms, 1), 2)
    assert_allclose(sh, sg, rtol=1e-5)
    assert_allclose(th, sh, rtol=1e-5)


def test_lifted_sdp_truncated_window_is_designed_for_its_own_map():
    plant, N = third_order(), 14
    trunc = synthesize_learning_filter(plant, 6, 3, dt=DT, method="lifted", N=N,
                                       window="truncated")
    pre = synthesize_learning_filter(plant, 6, 3, dt=DT, method="lifted", N=N)
    assert not trunc.exact_toeplitz and pre.exact_toeplitz
    assert any("truncated" in m for m in trunc.messages)
    T = design_trial_map(trunc, N)
    assert isinstance(T, np.ndarray)
    assert_allclose(trunc.objective, np.linalg.norm(T, 2), rtol=1e-10)
    # Optimal for the truncated map: no worse there than the pre-actuated optimum's taps.
    other = np.linalg.norm(design_trial_map(pre, N, window="truncated"), 2)
    assert trunc.objective <= other * (1 + 1e-5)


def test_exchange_matches_full_socp():
    plant = third_order(zeta=0.05)
    full = synthesize_learning_filter(plant, 10, 4, dt=DT, grid=400, exchange=False)
    exch = synthesize_learning_filter(plant, 10, 4, dt=DT, grid=400)
    assert full.solver.rounds == 1
    assert exch.lower_bound <= full.objective * (1 + 1e-5)
    assert_allclose(exch.objective, full.objective, rtol=1e-4)
    assert exch.objective <= exch.lower_bound * (1 + 2e-6) + 1e-12


def _fine_sup(plant, dt, taps, lead, n=2**16):
    """``max |1 - G L|`` on ``n`` points by numpy: G from the ZOH (A, B, C, D), shifted."""
    P = ct.ss(ct.c2d(ct.ss(plant), dt, "zoh"))
    A, B, C, D = (np.asarray(M, float) for M in (P.A, P.B, P.C, P.D))
    w = np.linspace(0, np.pi, n)
    z = np.exp(1j * w)
    X = np.linalg.solve(z[:, None, None] * np.eye(A.shape[0]) - A, B.astype(complex)[None])
    G = (C @ X)[:, 0, 0] + D[0, 0]
    shift = lift(plant, 4, dt=dt).shift
    k = np.arange(taps.size) - lead
    L = np.exp(-1j * np.outer(w, k)) @ taps
    return float(np.max(np.abs(1 - z**shift * G * L)))


def test_offgrid_peaks_are_refined_into_the_design():
    # A 24-point grid hides the zeta = 0.005 resonance: the design adds points there and
    # at the check grid's violations, and re-solves until its own check agrees.
    plant = third_order(wn=1.0, zeta=0.005)
    d = quiet(synthesize_learning_filter, plant, 6, 3, dt=DT, grid=24)
    assert d.offgrid.factor == 16
    assert any("refined" in m for m in d.messages)
    assert d.offgrid.worst <= d.objective * (1 + 1e-3) + 1e-9
    assert _fine_sup(plant, DT, d.taps, d.lead) <= d.objective * (1 + 1e-2)


@pytest.mark.parametrize("grid", [64, 256])
def test_lightly_damped_resonance_design_passes_its_own_check(grid):
    # zeta = 0.01 at 50 Hz, dt = 1e-4: before, objective 0.999 was returned while the
    # off-grid check reached 11.1 (grid 64) or 8.7 (grid 256).
    wn = 2 * np.pi * 50
    plant = ct.tf([wn**2], [1, 2 * 0.01 * wn, wn**2])
    d = quiet(synthesize_learning_filter, plant, 8, 0, dt=1e-4, grid=grid)
    assert d.offgrid.worst <= d.objective * (1 + 1e-3) + 1e-9
    assert _fine_sup(plant, 1e-4, d.taps, d.lead) <= d.objective * (1 + 1e-2)


def test_design_failing_its_own_check_is_not_returned(monkeypatch):
    from liftedilc.errors import DesignCheckError
    from liftedilc.synthesis import fir

    monkeypatch.setattr(fir, "OFFGRID_REFINE_ROUNDS", 0)
    monkeypatch.setattr(fir, "RESONANCE_OFFSETS", ())
    wn = 2 * np.pi * 50
    plant = ct.tf([wn**2], [1, 2 * 0.01 * wn, wn**2])
    with pytest.raises(DesignCheckError, match="off the design grid"):
        quiet(synthesize_learning_filter, plant, 8, 0, dt=1e-4, grid=64)


# ------------------------------------------------------------------ robust, constraints
def test_robust_design_certified_per_plant_and_on_check_set():
    design_set = [third_order(wn) for wn in (0.9, 1.0, 1.1)]
    check_set = [third_order(wn, z) for wn in np.linspace(0.85, 1.15, 5) for z in (0.08, 0.12)]
    d = synthesize_learning_filter(design_set, 16, 8, dt=DT, grid=512, check_plants=check_set)
    assert d.per_plant.shape == (3,)
    assert_allclose(d.objective, d.per_plant.max())
    single = synthesize_learning_filter(design_set[0], 16, 8, dt=DT, grid=512)
    assert d.objective >= single.objective * (1 - 1e-6)
    cert = certify_design(d, 100)
    assert len(cert.per_plant) == 3
    assert all(c.verdict == "monotonic" for c in cert.per_plant)
    assert cert.upper <= d.offgrid.worst * (1 + 1e-6)
    assert d.plant_check.n_plants == 10
    # The check set is evaluated honestly: compare with our own frequency response on the
    # check grid's frequencies.
    w = d.offgrid.omega
    Lw = fir_frequency_response(d.taps, d.lead, w)
    for k, p in enumerate(check_set):
        # python-control takes rad/s for discrete systems: z = exp(j w dt).
        resp = ct.frequency_response(ct.sample_system(p, DT), w / DT).complex.ravel()
        assert d.plant_check.per_plant[k] >= np.max(np.abs(1 - np.exp(1j * w) * resp * Lw)) \
            * (1 - 1e-9)
    chk = certify_design(d, 100, plants=check_set)
    assert len(chk.per_plant) == 10
    assert chk.upper <= d.plant_check.worst * (1 + 1e-6)


def test_gain_and_tap_bounds_are_respected():
    plant = third_order()
    free = synthesize_learning_filter(plant, 12, 6, dt=DT, grid=256)
    gamma = 0.5 * free.offgrid.gain_max
    d = synthesize_learning_filter(plant, 12, 6, dt=DT, grid=256, gain_bound=gamma,
                                   tap_bounds=(-300.0, 300.0))
    assert np.max(np.abs(d.frequency_response(d.omega))) <= gamma * (1 + 1e-6)
    assert np.all(np.abs(d.taps) <= 300.0 * (1 + 1e-7))
    assert d.objective >= free.objective * (1 - 1e-6)
    assert d.gain_bound == gamma


def test_infeasible_constraints_raise_solver_failed():
    # taps >= 1 gives |L(1)| = sum(taps) >= 4, contradicting max |L| <= 0.5.
    with pytest.raises(SolverFailedError, match="infeasible"):
        synthesize_learning_filter(third_order(), 3, 1, dt=DT, grid=64,
                                   tap_bounds=(1.0, None), gain_bound=0.5)


def test_solver_status_paths_inaccurate_and_user_limit():
    plant = third_order()
    seen = set()
    for it in range(3, 16):
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                d = synthesize_learning_filter(plant, 10, 5, dt=DT, grid=128, exchange=False,
                                               solver_options={"max_iter": it})
        except SolverFailedError as exc:
            assert "user_limit" in str(exc)
            seen.add("failed")
            continue
        if d.solver.inaccurate:
            assert d.solver.status == "optimal_inaccurate"
            assert any(issubclass(w.category, InaccurateSolutionWarning) for w in caught)
            assert any("inaccurate" in m for m in d.messages)
            # Recomputed, not trusted: the objective is the max over the grid of our taps.
            Lw = d.frequency_response(d.omega)
            Gw = np.exp(1j * d.omega) * ct.frequency_response(
                ct.sample_system(plant, DT), d.omega / DT).complex.ravel()
            assert_allclose(d.objective, np.max(np.abs(1 - Gw * Lw)), rtol=1e-7)
            assert certify_design(d, 50).inaccurate_solution
            seen.add("inaccurate")
        else:
            seen.add("optimal")
    assert {"failed", "inaccurate"} <= seen


# ------------------------------------------------------------------ AMB
def test_amb_closed_loop_design_certified():
    cl, Ts = amb_closed_loop(), 1e-5
    with pytest.warns(CausalLimitWarning, match="-3.6"):
        causal = synthesize_learning_filter(cl, 10, 0, dt=Ts, grid=512)
    assert causal.objective >= 1 - 1e-6
    d = synthesize_learning_filter(cl, 20, 20, dt=Ts, grid=1024)
    assert d.objective < 1e-6 and d.offgrid.worst < 1e-6
    cert = certify_design(d, 100)
    assert cert.verdict == "monotonic" and cert.upper < 1e-6
    big = certify_design(d, 5000)
    assert big.verdict == "monotonic"
    # At 1e-8 the map taps c = delta - g * l are at the rounding floor of the cancellation
    # (|taps| ~ 1e12, |g| ~ 1e-7); only the bracket's consistency is asserted here.
    assert big.lower <= big.upper < 1e-7
    # A gain bound on a plant with |G| ~ 1e-6 (row scaling matters): solvable, respected,
    # and it shows the trade-off: |G(e^jpi)| ~ 1e-13, so |L| <= 1e12 leaves sup |1 - G L|
    # near 1 - 1e12 |G|, far above the unbounded design (max |L| ~ 6e12).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InaccurateSolutionWarning)
        g = synthesize_learning_filter(cl, 20, 20, dt=Ts, grid=512, gain_bound=1e12)
    assert np.max(np.abs(g.frequency_response(g.omega))) <= 1e12 * (1 + 1e-6)
    assert d.objective < g.objective < 0.99
    with pytest.raises(UnstableLoopError, match="pole"):
        raw = amb_linear_model()
        synthesize_learning_filter(ct.ss(raw.A, raw.B[:, [0]], raw.C, 0), 4, 2, dt=Ts)


# ------------------------------------------------------------------ outputs
def test_transfer_function_is_the_causal_part():
    d = synthesize_learning_filter(third_order(), 6, 3, dt=DT, grid=128)
    assert isinstance(d.filter, ct.TransferFunction) and d.filter.dt == DT
    w = np.linspace(0.01, 3.0, 7)
    causal_part = d.filter(np.exp(1j * w))
    assert_allclose(causal_part * np.exp(1j * w * d.lead), d.frequency_response(w),
                    rtol=1e-10)
    taps, lead, obj = d
    assert lead == 3 and taps.shape == (9,) and obj == d.objective
    assert d.causal_taps == 6
    rec = json.loads(json.dumps(d.to_dict()))
    assert_allclose(rec["taps"], d.taps, rtol=0, atol=0)
    assert rec["lead"] == 3 and rec["solver"]["solver"] == "CLARABEL"
    assert rec["offgrid"]["worst"] == d.offgrid.worst
    tf = ct.tf(rec["transfer_function"]["num"], rec["transfer_function"]["den"], DT)
    assert_allclose(tf(np.exp(1j * w)), causal_part, rtol=1e-12)
    cert = json.loads(json.dumps(certify_design(d, 60).to_dict()))
    assert cert["verdict"] == cert["per_plant"][0]["verdict"]


def test_certificates_small_and_large_N():
    d = synthesize_learning_filter(third_order(), 12, 6, dt=DT, grid=256)
    small = certify_design(d, 100)
    big = certify_design(d, 5000)
    # (the dense bound: the Gram eigenvalue, or the SVD where that does not decide)
    assert small.per_plant[0].norm["upper_method"].startswith("dense ")
    assert big.per_plant[0].norm["upper_method"].startswith("frequency bound")
    assert small.verdict == big.verdict == "monotonic"
    # T_100 is a compression of T_5000, and both are bounded by the symbol's sup.
    assert small.upper <= big.upper * (1 + 1e-9)
    assert big.lower <= big.upper <= d.offgrid.worst * (1 + 1e-3)
    # Truncated at N = 5000: matrix-free, refuted by a witness.
    trunc = certify_design(d, 5000, window="truncated")
    assert not trunc.exact_toeplitz
    assert trunc.verdict == "not monotonic" and trunc.lower > 1
    assert trunc.per_plant[0].kind == "linear_operator"
    # The certificates are data: JSON that the certificate module re-checks.
    assert '"verdict": "monotonic"' in small.per_plant[0].to_json()


def test_inverse_model_filter_warns_and_inverts():
    plant = third_order()
    with pytest.warns(InverseGrowthWarning, match="never invert G"):
        inv = inverse_model_filter(plant, 30, dt=DT)
    G = lift(plant, 30, dt=DT)
    assert isinstance(inv, CausalToeplitz)
    eye = (G @ inv).column
    # Exact up to rounding, which grows with the inverse (the point of the warning).
    rounding = 1e-13 * np.abs(inv.column).max() * np.abs(G.column).sum()
    assert_allclose(eye, np.eye(30)[:, 0], rtol=0, atol=rounding)
    assert np.max(np.abs(inv.column)) * G.t0 > 3.0**25  # grows like |z0|^k, |z0| ~ 3.5


# ------------------------------------------------------------------ compensation gain
def test_compensation_exact_cancellation_arrays():
    w = np.linspace(0, np.pi, 128)
    G = 1 / (1 - 0.5 * np.exp(-1j * w))
    F = 0.3 + 0.1 * np.exp(-1j * w)
    d = synthesize_compensation_gain(-G * F * np.exp(-1j * w), G, F, causal_taps=3, omega=w)
    assert_allclose(d.taps, [0, 1, 0], atol=1e-6)
    assert d.objective < 1e-6 and d.baseline > 0.1
    assert d.offgrid is None and d.filter is None


@pytest.mark.parametrize("a", [0.6, -0.4])
def test_compensation_one_tap_analytic_optimum_systems(a):
    # |1 + t/(1 - a z^-1)|: the first-order problem again, with c = -t: t* = a^2 - 1.
    Gd = ct.tf([1.0], [1], 1.0)
    G = ct.tf([1.0], [1], 1.0)
    F = ct.tf([1.0, 0], [1, -a], 1.0)
    d = synthesize_compensation_gain(Gd, G, F, causal_taps=1, omega=257, dt=1.0)
    assert_allclose(d.taps, [a**2 - 1], rtol=1e-5)
    assert_allclose(d.objective, abs(a), rtol=1e-6)
    assert d.offgrid is not None and d.offgrid.worst == pytest.approx(abs(a), rel=1e-6)
    assert isinstance(d.filter, ct.TransferFunction)
    rec = json.loads(json.dumps(d.to_dict()))
    assert rec["kind"] == "compensation_gain" and rec["baseline"] == d.baseline


def test_compensation_robust_and_lifted():
    w = np.linspace(0, np.pi, 200)
    Gs = np.array([k / (1 - 0.5 * np.exp(-1j * w)) for k in (0.8, 1.0, 1.2)])
    Gd = -1 / (1 - 0.5 * np.exp(-1j * w))
    d = synthesize_compensation_gain(Gd, Gs, np.ones(200), causal_taps=2, omega=w)
    assert d.per_plant.shape == (3,)
    # Symmetric gain spread: the minimax gain is 1/((0.8 + 1.2)/2 ... ) between the extremes.
    assert 0 < d.objective < d.baseline
    # Lifted: G_d = -G F exactly, T_f = one causal tap 1 gives zero.
    N = 10
    Gl = lift(first_order(0.5), N).to_dense()
    dl = synthesize_compensation_gain(-Gl, Gl, np.eye(N), causal_taps=2, method="lifted")
    assert_allclose(dl.taps, [1, 0], atol=1e-6)
    assert dl.objective < 1e-6
    with pytest.raises(ParameterError, match="max_lifted_N"):
        synthesize_compensation_gain(np.eye(70), np.eye(70), np.eye(70), method="lifted")


def test_compensation_total_n_taps_is_gone():
    # n_taps (lead + causal taps) was removed in 0.3 (CHANGELOG): Python's own error.
    w = np.linspace(0, np.pi, 128)
    G = 1 / (1 - 0.5 * np.exp(-1j * w))
    with pytest.raises(TypeError, match="n_taps"):
        synthesize_compensation_gain(-G, G, G, n_taps=4, lead=1, omega=w)


def test_compensation_lifted_takes_operators():
    # Any lifted operator is densified through the operator protocol; the result is
    # checked against numpy's spectral norm of the assembled residual map.
    from scipy.sparse.linalg import aslinearoperator

    N = 12
    G = lift(first_order(0.5), N)
    Gd = lift(first_order(0.8, 0.7), N)
    F = CausalToeplitz(0.5 ** np.arange(N))
    d = synthesize_compensation_gain(Gd, G.to_dense(), F, causal_taps=3, method="lifted")
    d2 = synthesize_compensation_gain(aslinearoperator(Gd.to_dense()), G.to_dense(),
                                      F.to_dense(), causal_taps=3, method="lifted")
    Tf = CausalToeplitz(np.concatenate([d.taps, np.zeros(N - 3)])).to_dense()
    resid = Gd.to_dense() + G.to_dense() @ Tf @ F.to_dense()
    assert_allclose(d.objective, np.linalg.norm(resid, 2), rtol=1e-9)
    assert_allclose(d2.taps, d.taps, rtol=1e-6, atol=1e-9)
    with pytest.raises(ParameterError, match="weight"):
        synthesize_compensation_gain(np.eye(4), np.eye(4), np.eye(4), method="lifted",
                                     weight=np.ones(4))
    with pytest.raises(DimensionError, match="disturbance must be an N x N"):
        synthesize_compensation_gain(np.ones(4), np.eye(4), np.eye(4), method="lifted")
    with pytest.raises(DimensionError, match="estimate is 5 x 5"):
        synthesize_compensation_gain(np.eye(4), np.eye(4), np.eye(5), method="lifted")


def test_compensation_is_scale_invariant():
    # Bearing disturbance maps are ~1e-12 m/N: the design must not depend on the units.
    w = np.linspace(0, np.pi, 128)
    G = 1 / (1 - 0.9 * np.exp(-1j * w))
    Gd = 0.5 / (1 - 0.7 * np.exp(-1j * w))
    F = 0.8 + 0.1 * np.exp(-1j * w)
    ref = synthesize_compensation_gain(Gd, G, F, causal_taps=4, omega=w)
    tiny = synthesize_compensation_gain(1e-12 * Gd, 1e-6 * G, F, causal_taps=4, omega=w)
    assert_allclose(tiny.taps, ref.taps * 1e-6, rtol=1e-4)
    assert_allclose(tiny.objective, ref.objective * 1e-12, rtol=1e-5)
    assert ref.objective < 0.5 * ref.baseline


def test_compensation_on_the_lifted_amb_composite_maps():
    # Composite scheme, exact observer: the disturbance reaches y through
    # (I + G T_f F_y) G_d, i.e. G_d + G T_f F with the estimate path F = F_y G_d.

    N, Ts = 40, 1e-5
    amb = amb_linear_model()
    G = lift(amb, N, dt=Ts, input_indices=0).to_dense()
    Gd = lift(amb, N, dt=Ts, input_indices=1, shift=1).to_dense()
    obs = amb_eso(dt=Ts).lifted(N)
    F = obs.F_y.to_dense() @ Gd
    d = synthesize_compensation_gain(Gd, G, F, causal_taps=3, method="lifted")
    Tf = CausalToeplitz(np.concatenate([d.taps, np.zeros(N - 3)])).to_dense()
    assert_allclose(d.objective, np.linalg.norm(Gd + G @ Tf @ F, 2), rtol=1e-9)
    assert_allclose(d.baseline, np.linalg.norm(Gd, 2), rtol=1e-12)
    assert d.objective < 0.5 * d.baseline  # measured: 2.4e-9 against 2.8e-8 m/N


# ------------------------------------------------------------------ bad input
def test_lifted_cap_explains_why():
    with pytest.raises(ParameterError, match="max_lifted_N=60.*Clarabel"):
        synthesize_learning_filter(third_order(), 4, 2, dt=DT, method="lifted", N=61)
    with pytest.raises(ParameterError, match="needs the trial length"):
        synthesize_learning_filter(third_order(), 4, 2, dt=DT, method="lifted")


@pytest.mark.parametrize("kwargs,err,match", [
    ({"causal_taps": 0}, ParameterError, "causal_taps"),
    ({"lead": -1}, ParameterError, "lead"),
    ({"lead": 1.5}, SystemTypeError, "lead"),
    ({"method": "bogus"}, InvalidChoiceError, "method"),
    ({"window": "both"}, InvalidChoiceError, "window"),
    ({"grid": [0.0, 4.0]}, ParameterError, "grid"),
    ({"grid": 1}, ParameterError, "grid"),
    ({"tap_bounds": (2.0, 1.0)}, ParameterError, "tap_bounds"),
    ({"tap_bounds": 3.0}, SystemTypeError, "tap_bounds"),
    ({"tap_bounds": (1.0, 2.0, 3.0)}, DimensionError, "tap_bounds"),
    ({"tap_bounds": (np.zeros(3), None)}, DimensionError, "length 5"),
    ({"tap_bounds": (np.nan, None)}, NonFiniteError, "NaN"),
    ({"gain_bound": -1.0}, ParameterError, "gain_bound"),
    ({"exchange_tol": 0.0}, ParameterError, "exchange_tol"),
    ({"offgrid_factor": 0}, ParameterError, "offgrid_factor"),
    ({"solver_options": {"solver": "SCS"}}, InvalidChoiceError, "CLARABEL"),
    ({"solver_options": "fast"}, SystemTypeError, "dict"),
])
def test_bad_arguments(kwargs, err, match):
    args = {"causal_taps": 4, "lead": 1, "dt": DT, "grid": 32}
    args.update(kwargs)
    with pytest.raises(err, match=match):
        synthesize_learning_filter(third_order(), **args)


def test_bad_plants():
    with pytest.raises(SystemTypeError, match="plant"):
        synthesize_learning_filter("G", 4)
    with pytest.raises(SampleTimeError, match="dt"):
        synthesize_learning_filter(third_order(), 4)
    with pytest.raises(NotSISOError, match="inputs"):
        synthesize_learning_filter(amb_linear_model(), 4, dt=1e-5)
    with pytest.raises(SampleTimeError, match=r"plants\[1\]"):
        synthesize_learning_filter([first_order(0.5), ct.tf([1], [1, -0.5], 0.5)], 2)
    with pytest.raises(ParameterError, match="empty"):
        synthesize_learning_filter([], 2)
    with pytest.raises(UnstableLoopError, match=r"plants\[0\]"):
        synthesize_learning_filter(first_order(1.05), 2, grid=16)
    with pytest.raises(ParameterError, match="omega"):
        synthesize_compensation_gain(np.ones(4), np.ones(4), np.ones(4))
    with pytest.raises(DimensionError, match="frequency points"):
        synthesize_compensation_gain(np.ones(4), np.ones(5), np.ones(4), omega=4)
