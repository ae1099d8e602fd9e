"""``liftedilc synthesize``: the bearing's robust Q-filtered learning filter, certified.

:func:`synthesize_scenario_file` runs the joint Q/L synthesis of
:func:`liftedilc.apps.amb.robust.design_robust_bearing` over the scenario's uncertainty
(the nominal controller on perturbed bearings: mass x R grid, amplifier pole, loop delay;
an unknown ILC delay; an unmodelled-lag disk), certifies the shipped law on the nominal
loop at the trial's N, validates noise and nonlinear tracking, compares it with
norm-optimal ILC and the paper's PI law (:func:`robust_comparison`), optionally
synthesizes a compensation gain (:func:`compensation_comparison`) and writes the filter,
its certificate, the robust check and a report that says which claim each file proves.
:func:`compare_laws` and :func:`closed_loop_plants` (the v0.1 FIR design's comparison and
plant set) stay for library use. Issued certificates are never changed: the synthesis
notes go into new certificates.
"""

from __future__ import annotations

import dataclasses
import itertools
import pickle
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from liftedilc.apps.amb.claims import bearing_claims, synthesis_loops
from liftedilc.apps.amb.limits import add_limits_table
from liftedilc.apps.amb.presets import PAPER_P, PAPER_Q, Scenario
from liftedilc.apps.amb.scenariofile import (
    MAX_CERTIFY_N,
    ScenarioFile,
    SynthesisOptions,
    load_scenario,
)
from liftedilc.certification import certify, norm_dense
from liftedilc.errors import InvalidChoiceError, ScenarioError
from liftedilc.jsonio import roundtrip
from liftedilc.operators import Toeplitz, to_dense
from liftedilc.reporting import plots
from liftedilc.reporting.html import Report
from liftedilc.reporting.jobs import proven_text, refuse_existing, silent
from liftedilc.simulate import simulate_lifted

#: Files every synthesis writes (refused up front when they exist).
SYNTHESIS_OUTPUTS = ("report.html", "certificate.json", "robust.json", "filter.json")


def closed_loop_plants(sc: Scenario, opts: SynthesisOptions) -> tuple[list, list, list[str]]:
    """Design and check plant sets: the nominal controller on perturbed bearings.

    Design: the nominal plant and the corners of the (mass, resistance) box; check: a 5 x 5
    grid of the box (corners are no guarantee for the interior, nor the reverse).

    Parameters
    ----------
    sc : Scenario
        The bearing scenario (its inner loop and plant variants).
    opts : SynthesisOptions
        Its ``robust_mass`` and ``robust_resistance`` ranges (None: nominal only).

    Returns
    -------
    design : list of control.StateSpace
        Setpoint-to-displacement closed loops: the nominal one first, then the corners.
    check : list of control.StateSpace
        The 5 x 5 grid's loops (empty without a range).
    labels : list of str
        The design plants' names.

    Examples
    --------
    >>> from liftedilc.apps.amb.scenariofile import parse_scenario
    >>> sc = parse_scenario({"preset": "tang2019-physical",
    ...                      "trial": {"N": 50, "trials": 3},
    ...                      "report": {"trials": [1, 3]}}).scenario
    >>> from liftedilc.apps.amb.scenariofile import SynthesisOptions
    >>> from liftedilc.apps.amb.synthesize import closed_loop_plants
    >>> design, check, labels = closed_loop_plants(sc, SynthesisOptions(robust_mass=(0.9, 1.1)))
    >>> labels, len(check)
    (['mass x1, R x1', 'mass x0.9, R x1', 'mass x1.1, R x1'], 25)
    """
    def loop(mass_f: float, res_f: float):
        return sc.inner_loop(sc.plant_variant(mass=mass_f, resistance=res_f)).system[0, 0]

    mr = opts.robust_mass or (1.0, 1.0)
    rr = opts.robust_resistance or (1.0, 1.0)
    corners = sorted({(m, r) for m in mr for r in rr} - {(1.0, 1.0)})
    design_pts = [(1.0, 1.0)] + corners
    design = [loop(m, r) for m, r in design_pts]
    labels = [f"mass x{m:g}, R x{r:g}" for m, r in design_pts]
    check = []
    if opts.robust_mass or opts.robust_resistance:
        grid = itertools.product(np.linspace(*mr, 5), np.linspace(*rr, 5))
        check = [loop(m, r) for m, r in grid]
    return design, check, labels


def check_labels(opts: SynthesisOptions) -> list[str]:
    """Names of the check plants of :func:`closed_loop_plants`, by their parameters."""
    mr = opts.robust_mass or (1.0, 1.0)
    rr = opts.robust_resistance or (1.0, 1.0)
    return [f"mass x{m:.4g}, R x{r:.4g}"
            for m, r in itertools.product(np.linspace(*mr, 5), np.linspace(*rr, 5))]


#: Old private name, kept for callers of the former ``workflows`` module.
_closed_loop_plants = closed_loop_plants


def _require_loop(sc: Scenario, what: str, *, observer: bool = False) -> None:
    """The comparisons run on the stabilized loop (and the ESO): refuse a scenario without."""
    if sc.feedback is None or (observer and sc.observer is None):
        needs = "an inner feedback and a working observer" if observer else "an inner feedback"
        raise InvalidChoiceError(f"{what} needs {needs}; preset {sc.name!r} has none (use "
                                 "'tang2019-physical')")


def _paper_pi_trial_map(sc: Scenario):
    """The paper's P, Q (PI, Tustin) as ILC on the setpoint of the scenario's inner loop."""
    import control as ct

    from liftedilc.laws import current_iteration_law
    from liftedilc.trialmap import ILCScheme

    P = ct.tf([PAPER_P[0], PAPER_P[1]], [1.0, 0.0])
    Q = ct.tf([PAPER_Q[0], PAPER_Q[1]], [1.0, 0.0])
    law = current_iteration_law(P, Q, sc.N, dt=sc.dt, method="tustin")
    scheme = ILCScheme(plant=sc.plant(), dt=sc.dt, N=sc.N, law=law,
                       feedback=sc.feedback.discrete, observer=None, compensation=None,
                       ilc_input="setpoint", name="paper PI law on the physical loop")
    return scheme.trial_map(), law


def compare_laws(sc: Scenario, design, *, reference: str = "harmonic",
                 progress: Callable[[str], None] = silent) -> dict:
    """Synthesized FIR filter vs norm-optimal ILC vs the paper's PI law on the closed loop.

    Each law runs as ILC on the setpoint of the physical preset's inner loop, without
    disturbance (the comparison is about learning). Reported per law: the certificate of
    its trial map at the scenario's N, ``||e_k||_2`` per trial from the same initial error,
    and the noise gain ``||L_N||_2`` (how much an error vector, e.g. measurement noise, is
    amplified into the input update).

    Parameters
    ----------
    sc : Scenario
        The bearing scenario (``N``, ``trials``, its inner loop and norm-optimal law).
    design : LearningFilterDesign
        The synthesized FIR filter (:func:`~liftedilc.synthesis.synthesize_learning_filter`).
    reference : str, optional
        The scenario's reference that sets the initial error (default ``"harmonic"``).
    progress : callable, optional
        Called with a message per step.

    Returns
    -------
    dict
        Per law's name: ``"certificate"``, ``"norms"`` (``||e_k||_2``, trials ``0..K``)
        and ``"noise_gain"``.

    Raises
    ------
    InvalidChoiceError
        For a scenario without inner feedback.

    Examples
    --------
    >>> from liftedilc.apps.amb.scenariofile import parse_scenario
    >>> sc = parse_scenario({"preset": "tang2019-physical",
    ...                      "trial": {"N": 50, "trials": 3},
    ...                      "report": {"trials": [1, 3]}}).scenario
    >>> from liftedilc.apps.amb.synthesize import closed_loop_plants, compare_laws
    >>> from liftedilc.apps.amb.scenariofile import SynthesisOptions
    >>> from liftedilc.synthesis import synthesize_learning_filter
    >>> plants, _, _ = closed_loop_plants(sc, SynthesisOptions())
    >>> fir = synthesize_learning_filter(plants[0], causal_taps=4, lead=2, grid=64, dt=sc.dt)
    >>> out = compare_laws(sc, fir)
    >>> for name, row in out.items():
    ...     print(f"{name}: {row['certificate'].verdict}")
    norm-optimal ILC (Q_L, beta = 1e-4): inconclusive
    synthesized FIR (6 taps, lead 2): monotonic
    paper's P, Q (PI, Tustin) on the closed loop: asymptotic only
    >>> from liftedilc.errors import InvalidChoiceError
    >>> published = parse_scenario({"preset": "tang2019-published"}).scenario
    >>> try:
    ...     compare_laws(published, fir)
    ... except InvalidChoiceError as exc:
    ...     print(str(exc).split(";")[0])
    compare_laws needs an inner feedback
    """
    from liftedilc.synthesis import design_trial_map

    _require_loop(sc, "compare_laws")
    N, K = sc.N, sc.trials
    tm_no = sc.trial_map("classical")
    e0 = tm_no.initial_error(sc.reference(reference), np.zeros(N))
    laws = {}
    progress("comparison: norm-optimal ILC (the physical preset's law)")
    laws["norm-optimal ILC (Q_L, beta = 1e-4)"] = (tm_no.T, to_dense(sc.law.Q))
    progress("comparison: synthesized FIR filter")
    T_syn = design_trial_map(design, N)
    L_syn = Toeplitz(design.taps, design.lead, N)
    laws[f"synthesized FIR ({len(design.taps)} taps, lead {design.lead})"] = (T_syn, L_syn)
    progress("comparison: the paper's PI law on the closed loop")
    tm_pi, law = _paper_pi_trial_map(sc)
    laws["paper's P, Q (PI, Tustin) on the closed loop"] = (tm_pi.T, law.Q)
    out = {}
    for name, (T, L) in laws.items():
        progress(f"comparison: certifying {name}")
        cert = certify(T, label=f"comparison: {name}")
        norms = [float(np.linalg.norm(e0))]
        e = e0
        for _ in range(K):
            e = np.asarray(T @ e).ravel()
            norms.append(float(np.linalg.norm(e)))
        out[name] = {"certificate": cert, "norms": np.array(norms),
                     "noise_gain": norm_dense(L).upper}
    return out


#: Default noise limit of the synthesized compensation gain: rms of its output ``T_f d_hat``
#: under the scenario's sensor noise [V] (``[synthesis] compensation_noise_limit``).
COMPENSATION_NOISE_LIMIT = 1.0

#: Default rigorous bound on ``sup_w |T_f|`` [V/N] (``[synthesis] compensation_gain_bound``).
COMPENSATION_GAIN_BOUND = 10.0


def _compensation_maps(sc: Scenario, w: np.ndarray):
    """``Y_d, Y_w, F`` on ``w`` and the noise path from the sensor noise to ``d_hat``.

    Sensor noise ``n`` enters as the controller sees ``y + n``, i.e. as ``-rho``; the ESO is
    fed ``(v, y + n)``: the applied voltage and the noisy measurement.
    """
    import control as ct

    s = sc.inner_loop().system
    eso = sc.observer.system()

    def fr(sys):
        return np.asarray(ct.frequency_response(sys, w / sc.dt).complex).reshape(-1)

    Yd, Yw, Vd = fr(s[0, 2]), fr(s[0, 1]), fr(s[1, 2])
    F = fr(eso[0, 0]) * Vd + fr(eso[0, 1]) * Yd
    T = s[:, 0]
    A, B, C, D = (np.asarray(M, float) for M in (T.A, T.B, T.C, T.D))
    to_eso = ct.ss(A, -B, C[[1, 0]], np.array([[-D[1, 0]], [1.0 - D[0, 0]]]), sc.dt)
    return Yd, Yw, F, ct.series(to_eso, eso)


def _spectral_rms(sys, sigma: float, points: int = 2**15) -> float:
    """Stationary rms of ``sys`` under white noise of std ``sigma``: ``sigma`` times the rms of
    ``|H|`` over ``points`` uniform frequencies of the unit circle (the periodic trapezoid
    rule, exponentially accurate for a stable rational ``H``). Used instead of a Lyapunov
    solve because the bearing's noise path has states scaled from 1e-11 to 1e14."""
    from liftedilc.lifting import lift_siso
    from liftedilc.operators.frequency import realization_frequency_response

    w = 2 * np.pi * np.arange(points // 2 + 1) / points
    real = lift_siso(sys, 1, dt=sys.dt, shift=0).realization
    h2 = np.abs(realization_frequency_response(real, w))**2
    total = h2[0] + h2[-1] + 2 * np.sum(h2[1:-1])
    return float(sigma * np.sqrt(total / points))


def _noise_monte_carlo(path, taps: np.ndarray, sigma: float, samples: int, seed: int,
                       chains: int = 20) -> dict:
    """The gain's noise rms by simulation: white noise through the path (its state
    recursion, ``chains`` independent runs side by side) and the FIR (``lfilter``), after a
    transient of the path's slowest pole decaying to 1e-8; standard error across chains."""
    import scipy.signal as sig

    A, B, C, D = (np.asarray(M, float) for M in (path.A, path.B, path.C, path.D))
    skip = int(np.ceil(np.log(1e-8) / np.log(max(np.abs(np.linalg.eigvals(A))))))
    steps = -(-samples // chains) + skip
    n = sigma * np.random.default_rng(seed).standard_normal((steps, chains))
    x, dh = np.zeros((A.shape[0], chains)), np.empty((steps, chains))
    for k in range(steps):
        dh[k] = C[0] @ x + D[0, 0] * n[k]
        x = A @ x + B @ n[k][None]
    sq = np.mean(np.square(sig.lfilter(taps, [1.0], dh, axis=0)[skip:]), axis=0)
    rms = float(np.sqrt(np.mean(sq)))
    return {"rms": rms, "samples": (steps - skip) * chains, "chains": chains,
            "transient_skipped": skip, "seed": seed,
            "std_error": float(np.std(sq, ddof=1) / np.sqrt(chains) / (2 * rms))}


def _compensation_designs(sc: Scenario, n_taps: int, grid: int, sigma: float,
                          noise_limit: float, gain_bound: float, progress) -> dict:
    """The deployable gain (DC exact, rigorous gain bound, noise limit) and the v0.1 one."""
    from liftedilc.synthesis import synthesize_compensation_gain

    w = np.linspace(0.0, np.pi, grid + 1)
    Yd, Yw, F, path = _compensation_maps(sc, w)
    # Maps scaled by 1/max|Y_d| (the taps do not change; the solver sees O(1) data).
    scale = 1.0 / float(np.max(np.abs(Yd)))
    kw = {"causal_taps": n_taps, "dt": sc.dt, "noise_sigma": sigma, "noise_path": path}
    progress(f"compensation gain: {n_taps} causal taps on {grid + 1} frequencies, DC matched, "
             f"|T_f| <= {gain_bound:g} V/N (rigorous), noise <= {noise_limit:g} V rms (SOCP)")
    design = synthesize_compensation_gain(
        scale * Yd, scale * Yw, F, omega=w, dc_gain="match", gain_bound=gain_bound,
        gain_bound_rigorous=True, noise_limit=noise_limit, **kw)
    progress("compensation gain: the v0.1-style minimax design (no DC, gain or noise term)")
    v01 = synthesize_compensation_gain(scale * Yd[1:], scale * Yw[1:], F[1:], omega=w[1:],
                                       **kw)
    return {"design": design, "v01": v01, "maps": (w, Yd, Yw, F), "path": path}


def compensation_comparison(sc: Scenario, n_taps: int = 16, grid: int = 2048, *,
                            sigma: float = 1e-7,
                            noise_limit: float = COMPENSATION_NOISE_LIMIT,
                            gain_bound: float = COMPENSATION_GAIN_BOUND,
                            mc_samples: int = 200_000, seed: int = 5,
                            progress: Callable[[str], None] = silent) -> dict:
    """Synthesize a deployable causal FIR compensation gain and compare it with the others.

    The disturbance reaches ``y`` through ``Y_d + Y_w T_f F``: the closed loop's direct path
    ``Y_d`` (force to displacement), the compensation input path ``Y_w`` (voltage added after
    the controller) and the estimate ``d_hat = F d``. ``F`` does not depend on ``T_f``
    because the ESO is fed the applied voltage, so its estimation error sees the disturbance
    (and the sensor noise) only. The gain (``n_taps`` causal taps, ``grid + 1`` frequencies
    from 0 to Nyquist) has its DC gain equal to ``-Y_d(1) / (Y_w(1) F(1)) = -R/k_i`` exactly
    (a constant disturbance is compensated completely), ``sup_w |T_f| <= gain_bound``
    between grid points, and the rms of ``T_f d_hat`` under white sensor noise of std
    ``sigma`` at most ``noise_limit`` (exact, by the noise path's Lyapunov equation; checked
    by a ``mc_samples`` Monte-Carlo run). It is compared with the analytic filtered ``T_f``
    and the v0.1-style minimax gain (no DC, gain or noise term) by running the scenario's
    trials with each (composite, lifted, r = 0, the scenario's disturbance).

    Returns
    -------
    dict
        ``design`` and ``v01_design`` (:class:`~liftedilc.synthesis.CompensationGainDesign`),
        ``dc_exact`` (``-R/k_i``), ``dc_relative_error``, ``noise_monte_carlo``, ``none``
        (peak of ``|Y_d|``) and ``rows`` (per gain: residual, gain, DC, noise rms and the
        last trial's error).

    Parameters
    ----------
    sc : Scenario
        The bearing scenario (its loop, ESO, disturbance and trials).
    n_taps : int, optional
        Causal taps of the gain.
    grid : int, optional
        Frequency intervals from 0 to Nyquist (``grid + 1`` points).
    sigma : float, optional
        Sensor noise rms [m].
    noise_limit : float, optional
        Limit on the rms of ``T_f d_hat`` [V].
    gain_bound : float, optional
        Rigorous bound on ``sup |T_f|`` [V/N].
    mc_samples : int, optional
        Monte-Carlo samples of the noise check.
    seed : int, optional
        Seed of the Monte-Carlo run.
    progress : callable, optional
        Called with a message per step.

    Examples
    --------
    The DC gain is ``-R/k_i`` to the solver's tolerance:

    >>> from liftedilc.apps.amb.scenariofile import parse_scenario
    >>> sc = parse_scenario({"preset": "tang2019-physical",
    ...                      "trial": {"N": 50, "trials": 3},
    ...                      "report": {"trials": [1, 3]}}).scenario
    >>> from liftedilc.apps.amb.synthesize import compensation_comparison
    >>> c = compensation_comparison(sc, 4, 64, mc_samples=2000)
    >>> round(c["dc_exact"], 6), bool(c["dc_relative_error"] < 1e-6)
    (-0.016707, True)
    >>> bool(c["noise_monte_carlo"]["rms"] < 1.1 * c["noise_limit"])
    True
    """
    import control as ct

    from liftedilc.trialmap import compensation_gain

    _require_loop(sc, "compensation_comparison", observer=True)

    d = _compensation_designs(sc, n_taps, grid, sigma, noise_limit, gain_bound, progress)
    design, v01, path = d["design"], d["v01"], d["path"]
    w, Yd, Yw, F = d["maps"]
    exact = -sc.params.resistance / sc.params.ki
    progress(f"compensation gain: noise rms by {mc_samples} Monte-Carlo samples")
    mc = _noise_monte_carlo(path, design.taps, sigma, mc_samples, seed)

    def fir(taps):
        return compensation_gain("custom", dt=sc.dt, system=ct.tf(
            taps, np.r_[1.0, np.zeros(taps.size - 1)], sc.dt))

    gains = {"filtered T_f (analytic)": sc.compensation,
             f"synthesized FIR ({n_taps} taps, DC matched, noise-limited)": fir(design.taps),
             f"v0.1-style minimax FIR ({n_taps} taps)": fir(v01.taps)}
    out = {"design": design, "v01_design": v01, "none": float(np.max(np.abs(Yd))),
           "dc_exact": exact, "dc_relative_error": abs(design.dc_gain - exact) / abs(exact),
           "noise_monte_carlo": mc, "sigma": sigma, "noise_limit": noise_limit,
           "gain_bound": gain_bound, "rows": {}}
    r0 = np.zeros(sc.N + 1)
    for name, comp in gains.items():
        Tf = np.asarray(ct.frequency_response(comp.discrete, w / sc.dt).complex).reshape(-1)
        progress(f"compensation gain: {sc.trials} composite trials with the {name}")
        tm = dataclasses.replace(sc, compensation=comp).trial_map("composite")
        e = simulate_lifted(tm, r0, sc.disturbance, sc.trials).errors[-1]
        tail = max(1, sc.N // 10)
        out["rows"][name] = {
            "residual": float(np.max(np.abs(Yd + Yw * Tf * F))),
            # w[0] = 0: what a constant force leaves uncompensated.
            "dc_residual": float(abs(Yd[0] + Yw[0] * Tf[0] * F[0])),
            "gain": float(np.max(np.abs(Tf))), "dc": float(Tf[0].real),
            "noise_rms": _spectral_rms(ct.series(path, comp.discrete), sigma),
            "e_norm": float(np.linalg.norm(e)), "e_max": float(np.max(np.abs(e))),
            "e_tail": float(np.max(np.abs(e[-tail:])))}
    return out


def _compensation_body(comp: dict) -> dict:
    """``compensation.json``: the design's own fields, then the checks and the comparison."""
    d = comp["design"]
    return roundtrip({
        **d.to_dict(),
        "dc_exact": comp["dc_exact"], "dc_exact_formula": "-R/k_i",
        "dc_relative_error": comp["dc_relative_error"],
        "gain_bound": comp["gain_bound"], "gain_bound_rigorous": True,
        "noise_limit": comp["noise_limit"],
        "noise_path": "white sensor noise n (controller sees y + n, ESO sees (v, y + n)) to "
                      "d_hat; noise_rms = rms of T_f d_hat (exact, discrete Lyapunov)",
        "noise_monte_carlo": comp["noise_monte_carlo"],
        "v01_design": comp["v01_design"].to_dict(),
        "comparison": comp["rows"]}, default=float)


# -- the job, step by step -------------------------------------------------------------

#: Old private name (tests and callers of the synthesis's loops).
_loops = synthesis_loops


def _read(path, out, force: bool, progress) -> ScenarioFile:
    progress(f"reading {path}")
    sf = load_scenario(path)
    if sf.scenario.feedback is None:
        raise ScenarioError(
            f"{sf.source}: synthesis needs a stabilized loop, and preset {sf.scenario.name!r} "
            "has no inner feedback (the paper's P does not stabilize the bearing); use "
            "preset = 'tang2019-physical'")
    refuse_existing(out, SYNTHESIS_OUTPUTS, force)
    return sf


def _robust_design(sf: ScenarioFile, progress):
    """Joint Q/L synthesis over the scenario's uncertainty, accepted at the window ``N``;
    the flexible-mode proofs started (``finish_modes()`` waits for them and stores them in
    the design's figures)."""
    from liftedilc.apps.amb.robust import design_robust_bearing

    sc, o = sf.scenario, sf.synthesis
    N = o.certify_N or sc.N
    if N > MAX_CERTIFY_N:
        raise ScenarioError(
            f"{sf.source}: [synthesis] certify_N = {N} exceeds {MAX_CERTIFY_N}, the "
            "longest window the structured finite-window certificate is measured on")
    progress("uncertainty: nominal controller on the perturbed bearings (mass x R grid"
             + (f", amplifier {o.amplifier_hz:g} Hz" if o.amplifier_hz else "")
             + (f", loop delay {o.loop_delay}" if o.loop_delay else "")
             + f"), ILC delay 0..{o.ilc_delay}"
             + (f", lag disk {o.lag_hz:g} Hz" if o.lag_hz else ""))
    nominal, loops = synthesis_loops(sf)
    from liftedilc.apps.amb.box import scenario_box

    t_box = time.perf_counter()
    unc, loops, unstable = scenario_box(o, sc, loops, progress)
    t_box = time.perf_counter() - t_box
    progress(f"synthesizing: Q cutoffs {', '.join(f'{f:g}' for f in o.q_cutoffs_hz)} Hz "
             f"(widest first), L {o.causal_taps} + {o.lead} lead taps, "
             + (f"{len(loops) + 1} loops" if unc is None else "the box's vertex loops")
             + f" x {o.ilc_delay + 1} delays; accepted at N = {N}")
    design, unc, loops = design_robust_bearing(
        loops=loops, causal_taps=o.causal_taps, lead=o.lead, q_cutoffs_hz=o.q_cutoffs_hz,
        band_hz=o.band_hz, max_gain=o.max_gain, q_order=o.q_order, sigma=o.noise_sigma,
        noise_limit=o.noise_voltage_limit, lag_hz=o.lag_hz, grid=o.design_grid,
        window_N=N, window_members=o.window_members, ilc_delay=o.ilc_delay,
        nominal=nominal, dt=sc.dt, uncertainty=unc, progress=progress)
    design.figures["unstable_mode_loops"] = unstable
    from liftedilc.apps.amb.mode_box import start_scenario_mode_proofs

    # The proof with the box runs in worker processes while the caller validates the design
    # (noise, tracking, comparisons: none of them needs the proof).
    pending = start_scenario_mode_proofs(o, sc, design, progress)
    if unc is not None:
        design.timings["uncertainty"] = t_box
    return design, unc, nominal, N, pending


def _nominal_certificate(design, nominal, N: int, claims: list[str]):
    """``certificate.json``: ``||T_u||_2 < 1`` of the law on the nominal loop at ``N``."""
    from liftedilc.laws.q_filtered import q_filtered_map
    from liftedilc.lifting import lift

    g = np.asarray(lift(nominal.setpoint_to_x, N + design.lead, shift=1).column, float)
    T = q_filtered_map(design.taps, design.lead, design.Q_forward, g, N)
    return certify(T, label=f"nominal monotonic: T_u = Q (I - L G_e) of the robust "
                            f"Q-filtered law on the nominal loop at N = {N}", notes=claims)


def _lifted_figures(update, maps, r: np.ndarray, *, sigma: float, trials: int,
                    noise_trials: int = 50, skip: int = 10, seed: int = 3) -> dict:
    """A law run lifted on the nominal loop: tracking (noise-free) and noise only (r = 0).

    ``update(u, e)``: the law's update on the input window of ``maps``. Tracking: ``trials``
    trials from ``u_0 = 0``, the setpoint ``r + u``; noise: ``noise_trials`` trials of white
    sensor noise, rms pooled over trials ``skip..noise_trials`` (input and voltage
    ``V (u - n)``).
    """
    from liftedilc.apps.amb.robust import feedback_error

    lead, N = maps.lead, maps.N
    nu = N + lead
    r_e = feedback_error(maps, r)
    rho0 = np.concatenate([np.zeros(lead), r[:-1]])
    u, peak, e = np.zeros(nu), 0.0, r_e
    for _ in range(trials + 1):
        e = r_e - maps.Ge @ u
        peak = max(peak, float(np.max(np.abs(maps.V @ (rho0 + u)))))
        u = update(u, e)
    rng = np.random.default_rng(seed)
    u, us, vs = np.zeros(nu), [], []
    for k in range(noise_trials + 1):
        n = sigma * rng.standard_normal(nu + 1)
        if k >= skip:
            us.append(u)
            vs.append(maps.V @ (u - n[:nu]))
        u = update(u, -maps.Ge @ u + maps.Se @ n)
    return {"peak_voltage": peak, "error_rms": float(np.sqrt(np.mean(e**2))),
            "feedback_error_rms": float(np.sqrt(np.mean(r_e**2))),
            "noise_input_rms": float(np.sqrt(np.mean(np.square(us)))),
            "noise_voltage_rms": float(np.sqrt(np.mean(np.square(vs))))}


def robust_comparison(sc: Scenario, design, nominal, *, amplitude: float, sigma: float,
                      certificate=None, progress: Callable[[str], None] = silent) -> dict:
    """Robust Q-filtered design vs norm-optimal ILC vs the paper's PI law, same conditions.

    Each law runs as ILC on the setpoint of the nominal loop, lifted and linear: the
    certificate of its trial map at the scenario's N (input space ``T_u`` for the
    Q-filtered law, error space for the others), ``||e_k||_2`` per trial, and for the
    trial-to-trial laws the peak voltage and converged error on the harmonic reference of
    ``amplitude`` and the noise rms of the ILC input and of the applied voltage after 50
    noisy trials. The paper's law is a current-iteration law (feedback on the running
    trial): its noise figures are not those of a trial-to-trial update and are not given.
    ``certificate``: the Q-filtered law's certificate of ``T_u`` at N when already issued
    (the synthesize job's ``certificate.json``); computed otherwise.

    Parameters
    ----------
    sc : Scenario
        The bearing scenario (``N``, ``trials``, its norm-optimal law).
    design : RobustDesign
        The robust design (its ``law(N)``, ``taps``, ``lead``, ``q_cutoff_hz`` and
        ``check.margins``).
    nominal : BearingLoop
        The nominal loop.
    amplitude : float
        Amplitude of the harmonic reference [m].
    sigma : float
        Sensor noise rms [m].
    certificate : Certificate, optional
        The Q-filtered law's certificate at N.
    progress : callable, optional
        Called with a message per step.

    Returns
    -------
    dict
        Per law's name: ``"certificate"``, ``"norms"`` and, for the trial-to-trial laws,
        the peak voltage, error and noise figures (the Q-filtered law also its margins).

    Examples
    --------
    >>> from liftedilc.apps.amb.scenariofile import parse_scenario
    >>> sc = parse_scenario({"preset": "tang2019-physical",
    ...                      "trial": {"N": 50, "trials": 3},
    ...                      "report": {"trials": [1, 3]}}).scenario
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from liftedilc.apps.amb.robust import bearing_loop
    >>> from liftedilc.apps.amb.synthesize import robust_comparison
    >>> from liftedilc.laws.q_filtered import QFilteredLaw
    >>> from liftedilc.synthesis.robust_design import zero_phase_butterworth
    >>> Qf, _ = zero_phase_butterworth(2, 300.0, dt=1e-5)
    >>> margins = {"delay_margin": 1, "gain_margin": 2.0, "robust_margin": 0.5}
    >>> design = SimpleNamespace(
    ...     taps=np.array([0.2]), lead=0, Q_forward=Qf, q_cutoff_hz=300.0,
    ...     check=SimpleNamespace(margins=margins),
    ...     law=lambda N: QFilteredLaw(design.taps, 0, N, Q=Qf, zero_phase=True))
    >>> out = robust_comparison(sc, design, bearing_loop(), amplitude=1e-5, sigma=1e-7)
    >>> for name, row in out.items():
    ...     print(f"{name}: {row['certificate'].verdict}")
    robust Q-filtered (Q 300 Hz, L 1 taps, lead 0): monotonic
    norm-optimal ILC (Q_L, beta = 1e-4): inconclusive
    paper's P, Q (PI, Tustin) on the closed loop: asymptotic only
    """
    from liftedilc.apps.amb.robust import bearing_maps
    from liftedilc.apps.amb.signals import paper_harmonic_reference

    _require_loop(sc, "robust_comparison")
    N, K = sc.N, sc.trials
    r = paper_harmonic_reference(N, dt=sc.dt, amplitude=amplitude)
    out = {}
    progress("comparison: robust Q-filtered law (lifted, nominal loop)")
    maps = bearing_maps(nominal, N, design.lead)
    law = design.law(N)
    if certificate is None:
        certificate = _nominal_certificate(design, nominal, N, [])
    figs = _lifted_figures(law.update, maps, r, sigma=sigma, trials=K)
    errs = _error_norms(lambda u, e: law.update(u, e), maps, r, K)
    m = design.check.margins
    out[f"robust Q-filtered (Q {design.q_cutoff_hz:g} Hz, L {design.taps.size} taps, "
        f"lead {design.lead})"] = {
        "certificate": certificate,
        "norms": errs, "delay_margin": m["delay_margin"], "gain_margin": m["gain_margin"],
        "robust_margin": m["robust_margin"], **figs}
    progress("comparison: norm-optimal ILC (the physical preset's law)")
    tm_no = sc.trial_map("classical")
    QL = to_dense(sc.law.Q)
    maps0 = bearing_maps(nominal, N, 0)
    figs = _lifted_figures(lambda u, e: u + QL @ e, maps0, r, sigma=sigma, trials=K)
    out["norm-optimal ILC (Q_L, beta = 1e-4)"] = {
        "certificate": certify(tm_no.T, label="comparison: norm-optimal ILC"),
        "norms": _error_norms(lambda u, e: u + QL @ e, maps0, r, K), **figs}
    progress("comparison: the paper's PI law on the closed loop")
    tm_pi, _ = _paper_pi_trial_map(sc)
    e0 = tm_pi.initial_error(r, np.zeros(N))
    norms, e = [float(np.linalg.norm(e0))], e0
    for _ in range(K):
        e = np.asarray(tm_pi.T @ e).ravel()
        norms.append(float(np.linalg.norm(e)))
    out["paper's P, Q (PI, Tustin) on the closed loop"] = {
        "certificate": certify(tm_pi.T, label="comparison: paper's PI law"),
        "norms": np.array(norms), "error_rms": float(np.sqrt(np.mean(e**2)))}
    return out


def _error_norms(update, maps, r, K: int) -> np.ndarray:
    from liftedilc.apps.amb.robust import feedback_error

    r_e = feedback_error(maps, r)
    u, norms = np.zeros(maps.N + maps.lead), []
    for _ in range(K + 1):
        e = r_e - maps.Ge @ u
        norms.append(float(np.linalg.norm(e)))
        u = update(u, e)
    return np.array(norms)


# -- the report -------------------------------------------------------------------------


def _fmt(x, spec: str = ".4g") -> str:
    if x is None:
        return "-"
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_fmt(v, spec) for v in x) + "]"
    return format(x, spec)


def _claims(design, cert, N: int, unc, o: SynthesisOptions | None = None) -> list[str]:
    """Which claim each certificate proves, in words (also the certificates' notes)."""
    names = "; ".join(getattr(u, "name", "") or type(u).__name__ for u in unc)
    boxed = any("continuous box" in getattr(u, "name", "") for u in unc)
    between = ("proven over the continuous box: every parameter value of every cell, by the "
               "grid vertices and their interpolation disks (docs/theory/parameter-boxes.md)"
               if boxed else "between parametric grid points nothing is proven")
    lag = getattr(o, "lag_hz", None)
    if boxed and lag:
        # The lag disk is folded into the box's cover; a sampled mode member has no disk.
        between += f"; the {lag:g} Hz unmodelled-lag disk is part of the box members' disks"
        if any("flexible rotor mode" in getattr(u, "name", "") for u in unc):
            between += (" only: the sampled flexible-mode members (nominal loop) carry no "
                        "lag disk (the mode with the lag disk: mode_band_proof.with_box "
                        "below, where claimed)")
    return [f"certificate.json proves NOMINAL monotonic convergence at N = {N}: ||T_u||_2 <= "
            f"{cert.upper:.6g} for the input-space trial map of u_(k+1) = Q (u_k + L e_k) on "
            f"the nominal loop (finite window, exact; the certificate's N = {N + design.lead} "
            "is the input window, N + lead samples)",
            f"robust.json proves ROBUST monotonic convergence of the symbol: sup_w |Q| (|1 - "
            f"G_m L| + |G_m L W|) <= {design.check.upper:.6g} < 1 for every member of the "
            f"uncertainty model ({names}); {between}; the bound peaks at "
            f"{design.check.worst.label} near "
            f"{design.check.worst.omega_peak / (2 * np.pi * design.dt):.5g} Hz (the "
            "proof's peak, disks included: the member's exact factor there may be lower)",
            f"filter.json lists the finite-window certificates at N = {N} of the sampled "
            f"members ({len(design.window)} maps, worst "
            f"{max(c.upper for _, c in design.window):.6g})"] + _mode_claim(design)


def _mode_claim(design) -> list[str]:
    """The flexible-mode band's proofs (``mode_box.scenario_mode_proofs``), in words."""
    m = design.figures.get("mode_band_proof")
    if m is None:
        return []
    band = f"{m['band_hz'][0]:g}-{m['band_hz'][1]:g} Hz"
    if m["refused"]:
        return [f"the flexible mode band {band} is NOT proven: {m['refused'][0]}"]
    what = (f"a flexible mode anywhere in {band}, every damping >= {m['zeta_min']:g}, "
            f"every participation {m['participation'][0]:+g}..{m['participation'][1]:+g}, "
            f"{_ilc_delays(m)}, at the nominal loop, without an unmodelled-lag disk")
    if not m["holds"]:
        return [f"filter.json's mode_band_proof does NOT prove {what}: its bound is "
                f"{m['upper']:.6g} >= 1 ({m['worst']})"]
    return [f"filter.json's mode_band_proof proves ROBUST monotonic convergence for {what}: "
            f"sup_w |Q| |1 - G L| <= {m['upper']:.6g} (limiting: {m['worst']}; "
            "docs/theory/parameter-boxes.md)"] + _mode_box_claim(m.get("with_box"))


def _ilc_delays(rec: dict) -> str:
    """The ILC delays a mode proof covers, in words (a record written before they were
    recorded: the scenario's)."""
    d = rec.get("ilc_delay")
    return "the scenario's ILC delays" if d is None else f"ILC delay 0..{int(d)}"


def _mode_box_claim(b) -> list[str]:
    """The mode together with the box (``[synthesis] mode_box_participation``), in words."""
    tail = "liftedilc verify recomputes the mode proofs from filter.json"
    if b is None:
        return ["  not claimed: the mode together with the mass x R x sensor box (the box "
                "is proven without the mode, the mode at the nominal loop; set [synthesis] "
                "mode_box_participation to prove both at once, minutes; the frontier: "
                "docs/theory/parameter-boxes.md); " + tail]
    lag = b.get("lag_disk_hz")
    what = (f"the mode with every participation {b['participation'][0]:+g}.."
            f"{b['participation'][1]:+g} together with every bearing of the box"
            + (f" and the {lag:g} Hz unmodelled-lag disk" if lag else "")
            + f", {_ilc_delays(b)}")
    if not b["holds"]:
        why = b["refused"][0] if b["refused"] else f"bound {b['upper']:.6g} >= 1, {b['worst']}"
        return [f"  NOT proven: {what} ({why}); {tail}"]
    return [f"filter.json's mode_band_proof.with_box proves ROBUST monotonic convergence for "
            f"{what}: sup_w |Q| |1 - G L| <= {b['upper']:.6g} (limiting: {b['worst']}; "
            f"{b['vertices']} vertices exactly in the mode, {b['cells']} cells); {tail}"]


def _add_robust_design(report: Report, design, N: int, max_gain: float | None = None
                       ) -> None:
    report.heading("Design: robust Q-filtered ILC u_(k+1) = Q (u_k + L e_k)")
    s, t = design.stats, design.timings
    report.table(["quantity", "value"], [
        ["L", f"{design.taps.size} taps, lead {design.lead} (pre-actuated window: the input "
              f"starts {design.lead} samples before the error); max_w |L(e^jw)| = "
              f"{_max_gain(design):.4g}"
              + (f" (max_gain = {max_gain:g} is a constraint on the SOCP's frequencies, "
                 "not between them)" if max_gain else "")],
        ["Q", f"zero-phase Butterworth |F|^2, order {design.q_order}, cutoff "
              f"{design.q_cutoff_hz:g} Hz (forward-backward filtering, zero initial state)"],
        ["solver", f"{s.solver}, status {s.status}, {s.rounds} solves"],
        ["time: synthesis (SOCPs, rigorous checks, margins)",
         f"{t.get('socp_and_checks', 0) + t.get('robust_check', 0):.1f} s"],
        [f"time: finite-window certificates at N = {N}", f"{t.get('window', 0):.1f} s"],
        ["time: uncertainty model (loops, lag disk)", f"{t.get('uncertainty', 0):.1f} s"]])
    if any(st == "optimal_inaccurate" for st in s.statuses):
        # The taps are only a candidate: every bound above is recomputed from them.
        report.message(f"The SOCP solver reported optimal_inaccurate ({', '.join(s.statuses)})"
                       ": the taps are used as the solver returned them, and every bound and "
                       "certificate on this page is computed from those taps, not taken from "
                       "the solver.", "note")
    report.text("Candidates tried (widest Q first; the first accepted one is shipped):")
    report.table(["Q cutoff [Hz]", "robust bound", "max ||T_u||_2 at N (sampled)",
                  "converged-error figure", "noise V rms (estimate)", "accepted / why not"],
                 [[f"{p.cutoff_hz:g}", _fmt(p.robust_upper, ".6g"),
                   _fmt(p.figures.get("window_upper"), ".6g"), _fmt(p.converged_error),
                   _fmt(p.figures.get("noise_voltage_rms_estimate")),
                   "accepted" if p.feasible else p.reason] for p in design.tradeoff])


def _max_gain(design, points: int = 2**14) -> float:
    """``max |L(e^jw)|`` on a dense grid (FFT of the taps)."""
    return float(np.max(np.abs(np.fft.rfft(design.taps, 2 * points))))


def _add_claims(report: Report, design, cert, N: int, claims: list[str]) -> None:
    report.heading("What is proven")
    for c in claims:
        report.text(c)
    report.summary(proven_text(cert))
    report.preformatted(cert.summary())
    report.table(["finite-window map at N = " + str(N), "verdict", "lower ||T_u||_2",
                  "upper ||T_u||_2"],
                 [[lab, c.verdict, f"{c.lower:.9g}", f"{c.upper:.9g}"]
                  for lab, c in design.window])
    w = design.check.worst
    m = design.check.margins
    report.table(["robust check / margin (rigorous)", "value"], [
        ["robust bound (all members)", f"{design.check.upper:.6g}"],
        ["worst member", f"{w.label} near {w.omega_peak / (2 * np.pi * design.dt):.5g} Hz"],
        ["members checked", str(len(design.check.members))],
        ["delay margin [samples] (nominal)", str(m["delay_margin"])],
        ["gain margin (plant gains proven, nominal: the ends and every gain between)",
         _fmt(m["gain_margin"])],
        ["robust margin 1 - sup|Q (1 - G L)| (nominal)", f"{m['robust_margin']:.4g}"],
        ["distance of the robust bound to 1 (all members)", f"{1 - design.check.upper:.4g}"]])
    if m["delay_margin"] < 1 or design.check.upper > 0.995:
        report.message("Fragile design: one sample of unmodelled delay, or a 0.5 % change of "
                       "the robust bound, breaks the proof.", "warning")


def _add_validation(report: Report, noise: dict, track: dict, o: SynthesisOptions) -> None:
    report.heading("Noise and tracking (the design on the nominal loop)")
    lf, sim, fr = noise["lifted"], noise["simulated"], noise["frequency"]
    report.table(["under white sensor noise " + f"{noise['sigma']:g} m rms", "lifted (exact, "
                  "trial-stationary)", f"{noise['trials']} noisy trials (sample by sample)",
                  "frequency formula"],
                 [["ILC input rms [m]", f"{lf['input']:.4g}", f"{sim['input']:.4g}",
                   f"{fr['input']:.4g}"],
                  ["applied voltage rms [V]", f"{lf['voltage']:.4g}", f"{sim['voltage']:.4g}",
                   f"{fr['voltage']:.4g}"],
                  ["  (feedback only) [V]", f"{lf['voltage (feedback only)']:.4g}", "-", "-"],
                  ["true error rms [m]", f"{lf['error']:.4g}", f"{sim['error']:.4g}", "-"]])
    ok_v = track["peak_voltage"] <= o.voltage_limit
    ok_e = (track["improvement"] >= 10
            or track["final_error_rms"] <= 2 * track["noise_floor_rms"])
    report.table([f"nonlinear bearing, {len(track['error_rms']) - 1} trials, "
                  f"{track['amplitude']:g} m harmonic reference, noise", "value"], [
        ["feedback-only error rms [m] (trial 0)", f"{track['feedback_error_rms']:.4g}"],
        ["converged error rms [m] (last trial)", f"{track['final_error_rms']:.4g}"],
        ["improvement", f"{track['improvement']:.3g}x"],
        ["noise floor rms [m] (lifted)", f"{track['noise_floor_rms']:.4g}"],
        ["lifted fixed point e_inf rms [m] (noise-free)",
         f"{track['e_inf_rms_fixed_point']:.4g}"],
        ["peak voltage [V] (all trials; trial)",
         f"{track['peak_voltage']:.4g} (trial {track['peak_voltage_trial']})"],
        ["peak voltage, feedback only [V]", f"{track['peak_voltage_feedback']:.4g}"],
        ["voltage limit [V]", f"{o.voltage_limit:g}"],
        ["trials whose update was projected onto the limit",
         ", ".join(map(str, track["projected_trials"])) or "none (never needed)"]])
    if track["projected_trials"]:
        report.text("A projected update is the nearest input (2-norm) whose voltage, as the "
                    "nominal linear loop predicts it, stays within the limit. The set is "
                    "convex and fixed and a projection is nonexpansive: when the unconstrained "
                    "fixed point is feasible the input still converges monotonically, at the "
                    "rate ||T_u||_2.", css_class="note")
    add_limits_table(report, track)
    noise_ok = lf["voltage"] <= o.noise_voltage_limit
    ok_i = track.get("within_limits_learned", True)
    verdict = ("meets" if ok_v and ok_e and noise_ok and ok_i else "FAILS")
    report.summary(f"Acceptance: the design {verdict} the tracking (>= 10x or within 2x of "
                   f"the noise floor: {'yes' if ok_e else 'NO'}), voltage limit "
                   f"({'yes' if ok_v else 'NO'}), coil current of the learning trials "
                   f"(|i_c| <= {track.get('current_limit', 0):g} A: "
                   f"{'yes' if ok_i else 'NO'}) and noise limit "
                   f"({o.noise_voltage_limit:g} V rms: {'yes' if noise_ok else 'NO'}).")


def _add_robust_comparison(report: Report, sc: Scenario, comparison: dict,
                           amplitude: float) -> None:
    report.heading(f"Comparison on {sc.name} (N = {sc.N}, lifted, linear, nominal loop, "
                   f"{amplitude:g} m harmonic reference)")
    rows = []
    for n, v in comparison.items():
        c = v["certificate"]
        rows.append([n, c.verdict, f"{c.upper:.6g}", f"{v['norms'][-1] / v['norms'][0]:.3e}",
                     _fmt(v.get("delay_margin")), _fmt(v.get("gain_margin")),
                     _fmt(v.get("robust_margin")), _fmt(v.get("noise_input_rms")),
                     _fmt(v.get("noise_voltage_rms")), _fmt(v.get("peak_voltage")),
                     _fmt(v.get("error_rms"))])
    report.table(["law", "verdict", "||T||_2 upper", f"||e_{sc.trials}||/||e_0||",
                  "delay margin [samples]", "gain margin", "robust margin",
                  "noise: ILC input rms [m]", "noise: voltage rms [V]", "peak voltage [V]",
                  f"error rms after {sc.trials} trials [m]"], rows)
    report.text("Margins are those of the frequency condition (defined for the Q-filtered "
                "FIR law; '-' where a law is not of that form). Noise: 50 trials of white "
                "sensor noise, rms over trials 10..50, r = 0. The paper's law acts within the "
                "trial (current iteration): its noise figures are not computed here.",
                css_class="note")
    report.figure("comparison_error_norms",
                  plots.plot_error_norms({n: v["norms"] for n, v in comparison.items()},
                                         title="||e_k||_2 per trial, three learning laws",
                                         unit="m"),
                  "Error norm per trial of the three learning laws (lifted, linear).")


def _add_compensation(report: Report, sc: Scenario, comp: dict) -> None:
    d, mc = comp["design"], comp["noise_monte_carlo"]
    report.heading("Compensation gain T_f (second synthesis problem)")
    report.text(
        "Minimize max_w |Y_d + Y_w T_f F| over causal FIR T_f (Y_d: the closed loop's "
        "force-to-displacement map, Y_w: the compensation-input map, F: the ESO's "
        "disturbance-to-estimate map) subject to T_f(1) = -R/k_i exactly (a constant "
        "disturbance is compensated completely), sup_w |T_f| <= "
        f"{comp['gain_bound']:g} V/N between grid points, and at most "
        f"{comp['noise_limit']:g} V rms of T_f d_hat under {comp['sigma']:g} m rms white "
        f"sensor noise. Without compensation the peak is {comp['none']:.4g} m/N.")
    report.table(["synthesized gain", "value", "check"], [
        ["DC gain T_f(1) = sum(taps) [V/N]", f"{d.dc_gain:.12g}",
         f"-R/k_i = {comp['dc_exact']:.12g}; relative error "
         f"{comp['dc_relative_error']:.2g}"],
        ["max_w |T_f| [V/N]", f"{d.gain_max:.6g} (2^16 FFT points)",
         f"sup_w |T_f| <= {d.gain_sup_bound:.6g} (rigorous) <= {comp['gain_bound']:g}"],
        ["noise rms of T_f d_hat [V]", f"{d.noise_rms:.9g} (exact, discrete Lyapunov)",
         f"Monte Carlo {mc['rms']:.6g} +- {mc['std_error'] * mc['rms']:.2g} "
         f"({mc['samples']} samples); limit {comp['noise_limit']:g}"]])
    report.text(f"Each gain run for {sc.trials} composite trials (lifted, r = 0, the "
                "scenario's disturbance); the error of the last trial:")
    report.table(["gain", "T_f(1) [V/N]", "|residual| at DC [m/N]", "max_w |residual| [m/N]",
                  "max_w |T_f| [V/N]", "noise rms [V]", "||e||_2 [m]", "max|e| [m]",
                  "max|e|, last 10% [m]"],
                 [[n, f"{v['dc']:.6g}", f"{v['dc_residual']:.3g}", f"{v['residual']:.4g}",
                   f"{v['gain']:.4g}", f"{v['noise_rms']:.4g}", f"{v['e_norm']:.4g}",
                   f"{v['e_max']:.4g}", f"{v['e_tail']:.4g}"] for n, v in comp["rows"].items()])
    cs = d.solver
    report.text(f"Solver: {cs.solver}, status {cs.status}, {cs.iterations} iterations, "
                f"{cs.wall_time:.2f} s. The v0.1-style minimax gain (no DC, gain or noise "
                "term) has the smallest residual peak, but it misses the DC gain, so a "
                "constant force is left partly uncompensated (the residual at DC: it is what "
                "remains at the end of a long trial, once the transient has decayed), and it "
                "buys its peak with a huge gain on the estimate, which turns sensor noise "
                "into kilovolts. Noise rms per gain: the same noise path, integrated over "
                "2^15 frequencies.", css_class="note")


def _robust_files(sf: ScenarioFile, design, cert, N: int, comp: dict | None,
                  claims: list[str]) -> dict:
    """The folder's claim files (:mod:`liftedilc.apps.amb.claims`), the certificate, the pickle."""
    import control as ct

    L_causal = ct.tf(design.taps, np.r_[1.0, np.zeros(design.taps.size - 1)], design.dt)
    record = {
        **design.to_dict(),
        "convention": "taps[j] = l_(j - lead); L(z) = z^lead * causal_part(z); the input "
                      "window starts lead samples before the error window. Q = F(z) F(1/z): "
                      "filter forward with Q.num/Q.den from zero state, then the reversed "
                      "signal again (zero-phase), over the whole input window",
        "claims": claims,
        "certificate": {"N": N, "claim": "nominal monotonic (T_u at N)", "verdict": cert.verdict,
                        "upper": float(cert.upper), "lower": float(cert.lower)}}
    text = Path(sf.source).read_text(encoding="utf-8")
    files = bearing_claims(sf, text, design, N, cert, record, comp,
                           None if comp is None else _compensation_body(comp))
    files["filter.pkl"] = pickle.dumps({"L_causal": L_causal, "lead": design.lead,
                                        "Q_forward": design.Q_forward, "zero_phase": True})
    files["certificate.json"] = cert.to_json()
    return files


def _validation(sf: ScenarioFile, out, force: bool, design, nominal, N: int,
                progress) -> tuple:
    """What ``synthesize`` checks of the design while its mode proof runs: the nominal
    certificate, noise, nonlinear tracking, the comparison of laws and the compensation
    gain (``(certificate, noise, tracking, comparison, compensation or None)``)."""
    from liftedilc.apps.amb.robust import noise_validation, tracking_validation

    sc, o = sf.scenario, sf.synthesis
    refuse_existing(out, SYNTHESIS_OUTPUTS, force)
    progress(f"certifying T_u on the nominal loop at N = {N}")
    cert0 = _nominal_certificate(design, nominal, N, [])
    progress(f"noise: lifted stationary covariance and {50} noisy trials")
    noise = noise_validation(design, N=N, sigma=o.noise_sigma, loop=nominal)
    progress(f"tracking: {sc.trials} trials on the nonlinear bearing with noise")
    track = tracking_validation(design, N=N, amplitude=o.reference_amplitude,
                                sigma=o.noise_sigma, trials=sc.trials,
                                noise_floor=noise["lifted"]["error"], loop=nominal,
                                params=sc.params, voltage_limit=o.voltage_limit,
                                current_limit=o.current_limit, slew_limit=o.slew_limit)
    # The comparison reads the certificate's verdict and bound, not its notes (the claims,
    # which wait for the mode proofs).
    comparison = robust_comparison(sc, design, nominal, amplitude=o.reference_amplitude,
                                   sigma=o.noise_sigma, certificate=cert0, progress=progress)
    comp = (compensation_comparison(
        sc, o.compensation_taps, o.grid, sigma=o.noise_sigma,
        noise_limit=o.compensation_noise_limit, gain_bound=o.compensation_gain_bound,
        progress=progress) if o.compensation_taps else None)
    return cert0, noise, track, comparison, comp


def synthesize_scenario_file(path, out, *, force: bool = False,
                             progress: Callable[[str], None] = silent) -> list[Path]:
    """``liftedilc synthesize SCENARIO.toml --out DIR``: the robust Q-filtered design.

    Joint Q/L synthesis over the scenario's uncertainty (``[synthesis]``), accepted only
    when the robust condition is proven, the noise estimate is within ``[limits]`` and the
    finite-window maps at the trial's N are certified for the nominal and the sampled
    members; then the nominal certificate (``certificate.json``), the robust check
    (``robust.json``), noise and nonlinear tracking validation, the comparison with
    norm-optimal ILC and the paper's law, and (``compensation_taps > 0``) the compensation
    gain. The v0.1 FIR design (contraction on a nominal plant set) is no longer shipped
    by this command (:func:`liftedilc.synthesis.synthesize_learning_filter` and
    ``examples/robust_vs_nominal.py`` show why). ``filter.json``, ``robust.json`` and
    ``compensation.json`` are claim files bound by hashes (:mod:`liftedilc.apps.amb.claims`):
    ``liftedilc verify DIR`` recomputes them and ``liftedilc init SCENARIO.toml --design DIR``
    runs the certified law.

    Raises
    ------
    ScenarioError
        For a scenario without inner feedback; nothing is written.
    DesignCheckError
        When no candidate passes (each candidate's reason in the message); nothing written.
    OutputExistsError
        When ``out`` holds a planned output and ``force`` is False (checked before the
        design and again before writing).

    Parameters
    ----------
    path : path
        The bearing scenario file.
    out : path
        The output folder.
    force : bool, optional
        Overwrite the planned outputs in ``out``.
    progress : callable, optional
        Called with a message per step.

    Returns
    -------
    list of Path
        The files written.

    Examples
    --------
    A folder that holds a planned output is refused before any design work:

    >>> import pathlib, tempfile
    >>> from liftedilc.apps.amb.synthesize import synthesize_scenario_file
    >>> from liftedilc.errors import OutputExistsError
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "report.html").write_text("")
    >>> try:
    ...     synthesize_scenario_file("examples/scenario.toml", d)
    ... except OutputExistsError:
    ...     print("refused")
    refused
    >>> sorted(p.name for p in d.iterdir())
    ['report.html']
    >>> files = synthesize_scenario_file("examples/scenario.toml", d / "new")  # doctest: +SKIP
    """
    sf = _read(path, out, force, progress)
    sc, o = sf.scenario, sf.synthesis
    design, unc, nominal, N, modes = _robust_design(sf, progress)
    try:
        cert0, noise, track, comparison, comp = _validation(sf, out, force, design, nominal, N,
                                                            progress)
        mode = modes()
    except BaseException:
        modes.cancel()                   # no result wanted: stop the background proof
        raise
    if mode is not None:
        design.figures["mode_band_proof"] = mode
    claims = _claims(design, cert0, N, unc, sf.synthesis)
    cert = cert0.with_notes(*claims)
    for row in comparison.values():
        if row["certificate"] is cert0:
            row["certificate"] = cert

    report = Report(f"liftedilc synthesis report: {sf.name}")
    report.text(f"Scenario file: {sf.source}. Learning filter for ILC on the setpoint of the "
                f"stabilized loop ({sc.description}).")
    _add_claims(report, design, cert, N, claims)
    _add_robust_design(report, design, N, sf.synthesis.max_gain)
    report.figure("tradeoff", design.plot(), "Learning bandwidth vs converged error of the "
                  "candidates tried (x: rejected).")
    _add_validation(report, noise, track, o)
    _add_robust_comparison(report, sc, comparison, o.reference_amplitude)
    if comp is not None:
        _add_compensation(report, sc, comp)
    progress("claim files: filter.json, robust.json"
             + ("" if comp is None else ", compensation.json") + ", certificate.json")
    files = _robust_files(sf, design, cert, N, comp, claims)
    progress(f"writing {out}")
    return report.write(out, force=force, extra_files=files)


__all__ = ["SYNTHESIS_OUTPUTS", "closed_loop_plants", "compare_laws", "compensation_comparison",
           "robust_comparison", "synthesize_scenario_file"]
