"""Joint Q/L synthesis (synthesize_robust_filter) on a small plant, checked independently.

* the robust condition of the returned design is re-evaluated with python-control on
  2e5 frequencies for every member (delays x parametric members, lifted shift z^r) with
  the zero-phase Q = |F|^2 evaluated from the Butterworth filter: the dense maximum must
  lie below 1 and below the design's rigorous bound;
* the law is run trial by trial in the time domain (scipy.signal.dlsim for the plant with
  one sample of delay, forward-backward lfilter for Q, numpy convolution for L), and its
  error must converge to the fixed point of the lifted law;
* the finite-window certificates (``window_N``) against the spectral norm of ``T_u`` rebuilt
  column by column from lfilter, convolution and dlsim.
"""

import control as ct
import numpy as np
import pytest
import scipy.signal as sig

from liftedilc import lift
from liftedilc.errors import DesignCheckError
from liftedilc.synthesis.robust_design import synthesize_robust_filter
from liftedilc.uncertainty import InputDelay, ParametricSet

DT = 1.0
PLANT = ct.tf([0.1, 0.08], [1, -1.5, 0.6], DT)               # stable, relative degree 1
MEMBERS = (ct.tf([0.07, 0.056], [1, -1.5, 0.6], DT),           # gain x0.7
           ct.tf([0.13, 0.104], [1, -1.5, 0.6], DT))           # gain x1.3
UNC = (InputDelay(1), ParametricSet(MEMBERS, labels=("x0.7", "x1.3")))
W = np.linspace(0.0, np.pi, 200001)
Z = np.exp(1j * W)


WINDOW_N = 60


@pytest.fixture(scope="module")
def design():
    return synthesize_robust_filter(PLANT, dt=DT, causal_taps=8, lead=3,
                                    q_cutoffs_hz=(0.03, 0.08, 0.2), band_hz=(0.002, 0.02),
                                    uncertainty=UNC, max_gain=20.0, window_N=WINDOW_N,
                                    exhaustive=True)


def _fir(taps, lead, z):
    return sum(t * z ** (-(j - lead)) for j, t in enumerate(taps))


def test_dense_python_control_evaluation_stays_below_the_rigorous_bound(design):
    num, den = (np.ravel(v) for v in ct.tfdata(design.Q_forward)[:2])
    q = np.abs(sig.freqz(num, den, worN=W)[1]) ** 2
    Lz = _fir(design.taps, design.lead, Z)
    worst = 0.0
    for G in (PLANT, *MEMBERS):
        g = Z * G(Z)                                  # lifted: shift by the relative degree
        for d in (0, 1):
            f = q * np.abs(1 - Z ** (-d) * g * Lz)
            worst = max(worst, float(f.max()))
    assert design.check.holds
    assert worst < 1.0
    assert worst <= design.check.upper + 1e-12, (worst, design.check.upper)
    # The bound is a bound, not a wild overestimate.
    assert design.check.upper - worst < 0.05


def test_tradeoff_records_every_candidate_and_the_chosen_one_is_best(design):
    fcs = [p.cutoff_hz for p in design.tradeoff]
    assert fcs == [0.03, 0.08, 0.2]                  # exhaustive: in the given order
    ok = [p for p in design.tradeoff if p.feasible]
    assert design.q_cutoff_hz == min(ok, key=lambda p: p.converged_error).cutoff_hz
    # Without exhaustive=True the search stops at the first accepted (widest) candidate.
    first = synthesize_robust_filter(PLANT, dt=DT, causal_taps=8, lead=3,
                                     q_cutoffs_hz=(0.03, 0.08, 0.2), band_hz=(0.002, 0.02),
                                     uncertainty=UNC, max_gain=20.0, window_N=WINDOW_N,
                                     exhaustive=False)
    widest = sorted(fcs, reverse=True)
    best = max(p.cutoff_hz for p in ok)
    assert [p.cutoff_hz for p in first.tradeoff] == widest[:widest.index(best) + 1]
    assert first.q_cutoff_hz == best
    assert design.check.margins["delay_margin"] >= 1
    assert design.to_dict()["Q"]["zero_phase"] is True


def test_law_run_trial_by_trial_converges_to_the_lifted_fixed_point(design):
    N, lead = 80, design.lead
    nu = N + lead
    r_e = np.sin(np.linspace(0, 2 * np.pi, N)) * np.hanning(N)
    plant = ct.tf(MEMBERS[1]) * ct.tf([1], [1, 0], DT)           # x1.3 and one delay
    num, den = (np.ravel(v) for v in ct.tfdata(plant)[:2])
    qn, qd = (np.ravel(v) for v in ct.tfdata(design.Q_forward)[:2])
    u = np.zeros(nu)
    for _ in range(150):
        y = np.ravel(sig.dlsim((num, den, DT), np.concatenate([u, [0.0]]))[1])
        e = r_e - y[1 + lead: 1 + nu]
        v = u + np.convolve(design.taps, e)[:nu]
        u = sig.lfilter(qn, qd, sig.lfilter(qn, qd, v)[::-1])[::-1]
    G = lift(plant, nu, shift=1)
    _, e_inf = design.law(N).fixed_point(G, r_e)
    assert np.linalg.norm(e - e_inf) <= 1e-8 * np.linalg.norm(r_e)


def test_rejecting_every_candidate_raises_with_the_reasons():
    with pytest.raises(DesignCheckError, match="too noisy"):
        synthesize_robust_filter(PLANT, dt=DT, causal_taps=4, lead=1, q_cutoffs_hz=(0.05,),
                                 band_hz=(0.002, 0.02), max_gain=20.0,
                                 accept=lambda d: (False, {}, "too noisy"))


def _dense_Tu(design, plant, N, delay):
    """``T_u`` column by column: dlsim for the plant, convolution for L, filtfilt-style Q."""
    lead = design.lead
    nu = N + lead
    num, den = (np.ravel(v) for v in ct.tfdata(ct.tf(plant) * ct.tf([1], [1] + [0] * delay,
                                                                        DT))[:2])
    qn, qd = (np.ravel(v) for v in ct.tfdata(design.Q_forward)[:2])
    cols = []
    for u in np.eye(nu):
        y = np.ravel(sig.dlsim((num, den, DT), np.concatenate([u, [0.0]]))[1])
        e = -y[1 + lead: 1 + nu]
        v = u + np.convolve(design.taps, e)[:nu]
        cols.append(sig.lfilter(qn, qd, sig.lfilter(qn, qd, v)[::-1])[::-1])
    return np.column_stack(cols)


def test_window_certificates_bound_the_dense_finite_window_map(design):
    assert design.window_N == WINDOW_N
    labels = [lab for lab, _ in design.window]
    assert labels[:2] == ["nominal, delay 0", "nominal, delay 1"]
    assert len(labels) == 2 * 3                       # nominal + both members, both delays
    plants = {"nominal": PLANT, "x0.7": MEMBERS[0], "x1.3": MEMBERS[1]}
    for lab, cert in design.window:
        name, d = lab.rsplit(", delay ", 1)
        ref = np.linalg.norm(_dense_Tu(design, plants[name], WINDOW_N, int(d)), 2)
        assert cert.verdict == "monotonic" and ref < 1
        assert cert.lower <= ref * (1 + 1e-9) and ref <= cert.upper * (1 + 1e-9), (lab, ref)


def test_a_candidate_failing_its_window_certificate_is_never_returned(design):
    """The widest Q passes the frequency condition but not the window at N = 60."""
    rejected = design.tradeoff[-1]
    assert rejected.cutoff_hz == 0.2 and not rejected.feasible
    assert rejected.robust_upper < 1 and "finite-window map at N = 60" in rejected.reason
    assert design.q_cutoff_hz != 0.2
    # The same candidate without the window acceptance: its T_u on x1.3 is not monotonic.
    unchecked = synthesize_robust_filter(PLANT, dt=DT, causal_taps=8, lead=3,
                                         q_cutoffs_hz=(0.2,), band_hz=(0.002, 0.02),
                                         uncertainty=UNC, max_gain=20.0)
    assert unchecked.check.upper < 1
    assert np.linalg.norm(_dense_Tu(unchecked, MEMBERS[1], WINDOW_N, 0), 2) > 1
    with pytest.raises(DesignCheckError, match="finite-window"):
        synthesize_robust_filter(PLANT, dt=DT, causal_taps=8, lead=3, q_cutoffs_hz=(0.2,),
                                 band_hz=(0.002, 0.02), uncertainty=UNC, max_gain=20.0,
                                 window_N=WINDOW_N)


def test_shared_gain_cone_gives_the_optimum_of_one_cone_per_term():
    """The SOCP with one |L| cone per frequency (shared by the members) against the
    formulation with a cone per term and member (written out here with cvxpy)."""
    import cvxpy as cp

    from liftedilc.synthesis.robust_design import _solve_taps
    from liftedilc.synthesis.solve import _solver_options, _StatsAccumulator

    rng = np.random.default_rng(5)
    w = np.linspace(0.0, np.pi, 160)
    n_taps, lead, margin, max_gain = 8, 2, 0.97, 4.0
    z = np.exp(1j * w)
    members = [0.2 * k / (z - p) for k, p in ((1.0, 0.8), (1.2, 0.75), (0.8, 0.85))]
    Gm = np.array(members)
    Wabs = np.vstack([np.zeros(w.size), 0.9 + 0.05 * rng.random(w.size), np.zeros(w.size)])
    Rabs = np.vstack([np.zeros(w.size), np.zeros(w.size), 0.1 * (1 + w)])
    F = ct.tf(*sig.butter(2, 0.3), 1.0)
    q = np.abs(F(z)) ** 2
    band = w < 0.5
    taps = _solve_taps(q, Gm, Wabs, w, band, n_taps, lead, margin, max_gain,
                       _solver_options(None), _StatsAccumulator(), Rabs)
    E = np.exp(-1j * np.outer(w, np.arange(n_taps) - lead))
    l, t = cp.Variable(n_taps), cp.Variable()
    cons = [cp.SOC(max_gain * np.ones(w.size), cp.vstack([E.real @ l, E.imag @ l]), axis=0)]
    for g, Wm, Rm in zip(Gm, Wabs, Rabs, strict=True):
        A = g[:, None] * E
        s1, s2, s3 = (cp.Variable(w.size) for _ in range(3))
        cons += [cp.SOC(s1, cp.vstack([1 - A.real @ l, -A.imag @ l]), axis=0),
                 cp.SOC(s2, cp.vstack([A.real @ l, A.imag @ l]), axis=0),
                 cp.SOC(s3, cp.vstack([E.real @ l, E.imag @ l]), axis=0),
                 cp.multiply(q, s1 + cp.multiply(Wm, s2) + cp.multiply(Rm, s3)) <= margin]
    Ab = (Gm[0][:, None] * E)[band]
    cons.append(cp.SOC(t * np.ones(Ab.shape[0]), cp.vstack([
        cp.multiply(q[band], 1 - Ab.real @ l), cp.multiply(q[band], -Ab.imag @ l)]), axis=0))
    cp.Problem(cp.Minimize(t), cons).solve(solver="CLARABEL")

    def objective(x):
        return np.max(np.abs(q[band] * (1 - Gm[0][band] * (E[band] @ x))))

    def robust(x):
        Lw = E @ x
        return np.max(q * (np.abs(1 - Gm * Lw) + Wabs * np.abs(Gm * Lw) + Rabs * np.abs(Lw)))

    assert objective(taps) == pytest.approx(t.value, rel=1e-6, abs=1e-9)
    assert robust(taps) <= margin * (1 + 1e-7)
    assert robust(l.value) <= margin * (1 + 1e-7)
    # the robust constraint is active (the test would see a dropped term)
    assert robust(taps) > margin * (1 - 1e-4)


def test_working_set_socp_reaches_the_full_socps_optimum(monkeypatch):
    """The SOCP on a growing working set of member points (robust_socp._solve_taps) against
    the same SOCP with every point built (robust_socp._solve_on on all points): the same
    objective, every dropped point feasible, and the robust constraint active."""
    from liftedilc.synthesis import robust_socp as rs
    from liftedilc.synthesis.solve import _StatsAccumulator

    w = np.linspace(0.0, np.pi, 240)
    z = np.exp(1j * w)
    n_taps, lead, margin, max_gain = 10, 2, 0.97, 5.0
    Gm = np.array([0.2 * k / (z - p) * z ** -d for k, p, d in
                   ((1.0, 0.8, 0), (1.8, 0.75, 0), (0.5, 0.85, 0), (1.0, 0.8, 1))])
    Wabs = np.zeros(Gm.shape)
    Rabs = np.vstack([np.zeros(w.size), 0.05 * (1 + w), np.zeros(w.size), np.zeros(w.size)])
    F = ct.tf(*sig.butter(2, 0.8), 1.0)
    q = np.abs(F(z)) ** 2
    band = w < 0.4
    stats = _StatsAccumulator()
    monkeypatch.setattr(rs, "WORKING_SET_MIN_POINTS", 0)
    taps = rs._solve_taps(q, Gm, Wabs, w, band, n_taps, lead, margin, max_gain, {}, stats,
                          Rabs)
    E = np.exp(-1j * np.outer(w, np.arange(n_taps) - lead))
    free = rs._implied_free(q, Gm, Wabs, Rabs, margin, max_gain)
    full = rs._solve_on(q, Gm, Wabs, w, band, E, lead, margin, max_gain, {},
                        _StatsAccumulator(), Rabs, None, False, free)

    def objective(x):
        return np.max(np.abs(q[band] * (1 - Gm[0][band] * (E[band] @ x))))

    f = q * (np.abs(1 - Gm * (E @ taps)) + Rabs * np.abs(E @ taps))
    assert len(stats.statuses) >= 2          # the working set grew at least once
    assert objective(taps) == pytest.approx(objective(full), rel=1e-6)
    assert f.max() <= margin * (1 + 1e-7) and f.max() > margin * (1 - 1e-4)
    assert np.max(np.abs(E @ taps)) <= max_gain * (1 + 1e-7)
    assert np.max(np.abs(taps - full)) <= 1e-4 * np.max(np.abs(full))
