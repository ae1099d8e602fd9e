"""End-to-end jobs behind the command line: certify a scenario, reproduce the paper,
synthesize a learning filter, verify a certificate.

Each job builds everything in memory first and writes its output folder last, through
:class:`~liftedilc.outputs.OutputFolder`: either all files are written (atomically, one by
one) or, when a file exists and ``force`` is not given, none is.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from liftedilc.apps.amb.presets import SCHEMES, Scenario, load_preset
from liftedilc.certification.certificate import Certificate, verify_certificate
from liftedilc.certification.certify import certify, forcing_bound, ultimate_bound
from liftedilc.errors import ObserverError, UnstableLoopError
from liftedilc.operators.toeplitz import CausalToeplitz, Toeplitz
from liftedilc.reporting.html import Report
from liftedilc.simulate import simulate_lifted


class Progress:
    """Step-by-step progress on stderr (``quiet=True`` silences it)."""

    def __init__(self, quiet: bool = False, stream=None):
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()

    def __call__(self, message: str) -> None:
        if not self.quiet:
            print(f"[{time.perf_counter() - self.t0:6.1f} s] {message}", file=self.stream,
                  flush=True)


def _silent(message: str) -> None:
    return None


@dataclass
class SchemeAnalysis:
    """A scheme's trial map, its certificate and simulated trials for each reference."""

    scheme: str
    trial_map: object
    certificate: Certificate
    histories: dict = field(default_factory=dict)   # reference -> TrialHistory
    bounds: dict = field(default_factory=dict)      # reference -> ultimate bound per trial
    forcing: dict = field(default_factory=dict)     # reference -> S


@dataclass
class ScenarioAnalysis:
    """Everything a scenario report shows."""

    scenario: Scenario
    schemes: dict[str, SchemeAnalysis]
    unavailable: dict[str, str]
    references: tuple[str, ...]
    report_trials: tuple[int, ...]
    shared_T: bool


def _same_operator(a, b) -> bool:
    if type(a) is not type(b):
        return False
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and bool(np.array_equal(a, b))
    if isinstance(a, CausalToeplitz):
        return a.N == b.N and bool(np.array_equal(a.column, b.column))
    return a is b


def analyze_scenario(scenario: Scenario, *, references=("step", "harmonic"),
                     report_trials=(2, 5, 10, 30),
                     progress: Callable[[str], None] = _silent) -> ScenarioAnalysis:
    """Trial maps, certificates, lifted trials and ultimate bounds of both schemes.

    The published preset's classical map is built without the stability check
    (``check=False``): its loop is unstable, and the certificate must show what that means
    for the trial map rather than refuse to look.
    """
    schemes: dict[str, SchemeAnalysis] = {}
    unavailable: dict[str, str] = {}
    certs: list[tuple[object, Certificate]] = []
    for kind in SCHEMES:
        progress(f"{scenario.name}: {kind} trial map")
        try:
            tm = scenario.trial_map(kind, check=not scenario.published)
        except (ObserverError, UnstableLoopError, ValueError) as exc:
            unavailable[kind] = str(exc)
            continue
        cert = next((c for T, c in certs if _same_operator(T, tm.T)), None)
        if cert is None:
            progress(f"{scenario.name}: certifying the {kind} trial map (N = {scenario.N})")
            cert = certify(tm.T, label=f"{scenario.name}: trial map T ({kind})")
            certs.append((tm.T, cert))
        sa = SchemeAnalysis(kind, tm, cert)
        for ref in references:
            progress(f"{scenario.name}: {kind}, {ref} reference, {scenario.trials} lifted trials")
            hist = simulate_lifted(tm, scenario.reference(ref), scenario.disturbance,
                                   scenario.trials)
            t = scenario.dt * np.arange(scenario.N)
            D = np.vstack([scenario.disturbance(k, t) for k in range(scenario.trials + 1)])
            S = forcing_bound(tm.F_d, D) + float(np.linalg.norm(tm.constant(
                scenario.reference(ref))))
            norms = hist.norms()
            sa.histories[ref] = hist
            sa.forcing[ref] = S
            if np.isfinite(cert.upper):
                sa.bounds[ref] = ultimate_bound(cert.upper, S, float(norms[0]), scenario.trials)
        schemes[kind] = sa
    shared = len(certs) == 1 and len(schemes) > 1
    return ScenarioAnalysis(scenario, schemes, unavailable, tuple(references),
                            tuple(report_trials), shared)


def _cert_rows(analysis: ScenarioAnalysis) -> list[list[object]]:
    rows = []
    for kind, sa in analysis.schemes.items():
        c = sa.certificate
        rho = (f"{c.rho:.15g}" if np.isfinite(c.rho)
               else f"<= {c.spectral_radius['upper']:.9g}")
        rows.append([kind, c.verdict, rho, f"{c.lower:.9g}", f"{c.upper:.9g}",
                     f"{c.norm['upper_method']}; {c.norm['lower_method']}"])
    for kind, why in analysis.unavailable.items():
        rows.append([kind, "not available", "", "", "", why[:160]])
    return rows


def add_scenario_to_report(report: Report, analysis: ScenarioAnalysis, *,
                           prefix: str = "") -> None:
    """Append the sections and figures of one analyzed scenario to ``report``."""
    from liftedilc.reporting import plots

    sc = analysis.scenario
    report.heading(f"{sc.name}")
    report.text(sc.description)
    for note in sc.notes:
        report.text(note, css_class="note")
    report.text(
        f"Trial: N = {sc.N} samples at Ts = {sc.dt:g} s; {sc.trials} learning trials; "
        f"disturbance amplitude {sc.disturbance.amplitude:g} x the paper's d_k(t).")
    report.heading(f"{sc.name}: certificates")
    if analysis.shared_T:
        report.text("Classical and composite ILC share the same trial map T (the observer "
                    "changes the forcing term, not T): one certificate covers both.")
    report.table(["scheme", "verdict", "rho(T)", "lower bound on ||T||_2",
                  "upper bound on ||T||_2", "methods (upper; lower)"],
                 _cert_rows(analysis))
    for kind, sa in analysis.schemes.items():
        c = sa.certificate
        report.preformatted(f"[{kind}] " + c.summary()
                            + "".join(f"\nnote: {n}" for n in c.notes))
    for kind, why in analysis.unavailable.items():
        report.text(f"{kind}: not available: {why}", css_class="verdict-bad")

    if not analysis.schemes:
        return
    first = next(iter(analysis.schemes.values()))
    T = first.trial_map.T
    if isinstance(T, (CausalToeplitz, Toeplitz)):
        report.figure(f"{prefix}frequency_response",
                      plots.plot_frequency_response(T, certificate=first.certificate),
                      "|T(e^jw)| of the trial map against 1, with the certified bounds.")
    if sc.N <= plots.SVD_PLOT_MAX_N:
        report.figure(f"{prefix}singular_values", plots.plot_singular_values(T),
                      "Singular values of the lifted trial map T: monotonic convergence in "
                      "the 2-norm needs all of them below 1.")
    rows = []
    for ref in analysis.references:
        norms = {f"{kind}": sa.histories[ref].norms() for kind, sa in analysis.schemes.items()}
        bounds = {f"{kind} bound": sa.bounds[ref] for kind, sa in analysis.schemes.items()
                  if ref in sa.bounds}
        report.figure(
            f"{prefix}error_norms_{ref}",
            plots.plot_error_norms(norms, bounds=bounds,
                                   title=f"{sc.name}: ||e_k||_2 per trial, {ref} reference"),
            "Error norm per trial (lifted simulation) against the predicted bound "
            "R^k ||e_0|| + S (1 - R^k)/(1 - R), R the certified upper bound on ||T||_2 and S "
            "the largest forcing norm (paper Eqs. 27 and 35).")
        for kind, sa in analysis.schemes.items():
            n = sa.histories[ref].norms()
            m = sa.histories[ref].max_abs()
            for k in analysis.report_trials:
                if k < len(n):
                    rows.append([ref, kind, k, f"{n[k]:.4e}", f"{m[k]:.3e}",
                                 f"{sa.bounds[ref][k]:.4e}" if ref in sa.bounds else "-"])
        report.figure(f"{prefix}trajectories_{ref}", plot_trajectories(analysis, ref),
                      f"Displacement against the {ref} reference at trials "
                      + ", ".join(str(k) for k in analysis.report_trials) + ".")
    report.table(["reference", "scheme", "k", "||e_k||_2 [m]", "max|e_k| [m]",
                  "predicted bound [m]"], rows)
    filters = scenario_filters(sc)
    if filters:
        report.figure(f"{prefix}bode", plots.plot_bode(filters, dt=sc.dt),
                      "Bode plots of the real-time filters of the scheme (discrete).")


def scenario_filters(sc: Scenario) -> dict:
    """Discrete filters of a scenario worth a Bode plot."""
    out = {}
    if sc.law.P is not None:
        out["P (current-trial learning filter)"] = sc.law.P
    if isinstance(sc.law.Q, CausalToeplitz) and sc.law.Q.realization is not None:
        out["Q (previous-trial learning filter)"] = sc.law.Q
    if sc.feedback is not None:
        out["K (inner feedback)"] = sc.feedback.discrete
    if sc.compensation.discrete is not None:
        out["T_f (compensation)"] = sc.compensation.discrete
    return out


def plot_trajectories(analysis: ScenarioAnalysis, reference: str):
    """Displacement ``y_k = r - e_k`` against the reference at the report trials."""
    from liftedilc.reporting.plots import _figure

    sc = analysis.scenario
    ks = [k for k in analysis.report_trials if k <= sc.trials]
    fig, axes = _figure(len(ks), 1, figsize=(7.0, 2.1 * len(ks)), sharex=True)
    r = sc.reference(reference)[1:]
    t = sc.dt * np.arange(1, sc.N + 1) * 1e3
    for ax, k in zip(axes[:, 0], ks, strict=True):
        ax.plot(t, r * 1e3, "k--", lw=1.0, label="reference")
        for i, (kind, sa) in enumerate(analysis.schemes.items()):
            y = r - sa.histories[reference].errors[k]
            ax.plot(t, y * 1e3, color=f"C{i}", lw=1.0, label=f"{kind} ILC")
        ax.set_ylabel("x [mm]")
        ax.set_title(f"trial k = {k}", fontsize="small")
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize="small")
    axes[-1, 0].set_xlabel("t [ms]")
    return fig


def _cert_files(analysis: ScenarioAnalysis, stem: str) -> dict[str, str]:
    files = {}
    seen: list[Certificate] = []
    for kind, sa in analysis.schemes.items():
        if any(sa.certificate is c for c in seen):
            continue
        seen.append(sa.certificate)
        name = f"{stem}.json" if len(seen) == 1 else f"{stem}-{kind}.json"
        files[name] = sa.certificate.to_json()
    return files


def _refuse_existing(out, names, force: bool) -> None:
    """Fail before any computation when planned outputs exist (nothing is written)."""
    from liftedilc.errors import OutputExistsError
    from liftedilc.outputs import OutputFolder

    folder = OutputFolder(out, force=force)
    clash = [n for n in names if (folder.folder / n).exists()]
    if clash and not force:
        raise OutputExistsError(
            f"{folder.folder} already holds {', '.join(clash)}; nothing was written. Use "
            "--out for another folder or --force to replace them")


def certify_scenario_file(path, out, *, force: bool = False,
                          progress: Callable[[str], None] = _silent) -> list[Path]:
    """``liftedilc certify SCENARIO.toml --out DIR``: report, certificate and figures."""
    from liftedilc.apps.amb.scenariofile import load_scenario

    progress(f"reading {path}")
    sf = load_scenario(path)
    _refuse_existing(out, ["report.html", "certificate.json"], force)
    analysis = analyze_scenario(sf.scenario, references=sf.references,
                                report_trials=sf.report_trials, progress=progress)
    report = Report(f"liftedilc certificate report: {sf.name}")
    report.text(f"Scenario file: {sf.source}")
    report.preformatted(json.dumps(sf.raw, indent=1, default=str))
    add_scenario_to_report(report, analysis)
    progress(f"writing {out}")
    return report.write(out, force=force, extra_files=_cert_files(analysis, "certificate"))


def reproduce(out="liftedilc-out", *, force: bool = False, time_domain: bool = True,
              progress: Callable[[str], None] = _silent) -> tuple[str, list[Path]]:
    """``liftedilc reproduce``: the paper audit text and the report of both presets."""
    from liftedilc.apps.amb.presets import reproduce_report_text

    _refuse_existing(out, ["report.html", "certificate-tang2019-published.json",
                           "certificate-tang2019-physical.json"], force)
    progress("paper audit: published preset, physical preset, time-domain cross-check")
    text = reproduce_report_text(time_domain=time_domain)
    report = Report("liftedilc reproduce: Tang, Yu, Li, Ding (2019), AMB with ESO-based ILC")
    report.text("The paper's numbers as published, what fails and why, and a working design "
                "on a physical bearing (SPEC section 2). The audit text:")
    report.preformatted(text)
    files = {}
    for name in ("tang2019-published", "tang2019-physical"):
        sc = load_preset(name)
        analysis = analyze_scenario(sc, progress=progress)
        add_scenario_to_report(report, analysis, prefix=f"{name}_")
        files.update(_cert_files(analysis, f"certificate-{name}"))
    progress(f"writing {out}")
    return text, report.write(out, force=force, extra_files=files)


def verify_file(path):
    """``liftedilc verify CERT.json``: recompute and compare (see :mod:`.certificate`)."""
    return verify_certificate(path)


def report_from_certificate(path, out, *, force: bool = False) -> list[Path]:
    """``liftedilc report CERT.json --out DIR``: an HTML report of a stored certificate."""
    from liftedilc.certification.certificate import operator_from_record
    from liftedilc.errors import CertificateError
    from liftedilc.reporting import plots

    cert = Certificate.load(path)
    rep = Report(f"liftedilc certificate: {Path(path).name}")
    try:
        check = verify_certificate(path)
    except CertificateError as exc:
        if "does not store" not in str(exc):
            raise
        rep.text(f"NOT RE-CHECKED: {exc}", css_class="verdict-bad")
    else:
        if not check:
            raise CertificateError(
                f"{path} does not verify, no report written: " + "; ".join(
                    f"{m[0]}: stored {m[1]!r}, recomputed {m[2]!r}" for m in check.mismatches))
        rep.text(f"Re-checked by liftedilc verify: {check.report()}", css_class="verdict-ok")
    rep.preformatted(cert.summary())
    rec = cert.operator
    if rec.get("data") is not None:
        T = operator_from_record(rec)
        if isinstance(T, (CausalToeplitz, Toeplitz)):
            rep.figure("frequency_response", plots.plot_frequency_response(T, certificate=cert),
                       "|T(e^jw)| against 1 with the certified bounds.")
        if rec.get("N", 0) <= plots.SVD_PLOT_MAX_N:
            rep.figure("singular_values", plots.plot_singular_values(T),
                       "Singular values of the trial map.")
    else:
        rep.text("The certificate does not store its operator; no figures.")
    return rep.write(out, force=force)


def _closed_loop_plants(sc: Scenario, opts) -> tuple[list, list, list[str]]:
    """Design and check plant sets: the nominal controller on perturbed bearings.

    Design: the nominal plant and the corners of the (mass, resistance) box; check: a 5 x 5
    grid of the box (corners are no guarantee for the interior, nor the reverse).
    """
    import dataclasses
    import itertools

    from liftedilc.apps.amb.model import amb_linear_model
    from liftedilc.loops import inner_loop

    def loop(mass_f: float, res_f: float):
        p = dataclasses.replace(sc.params, mass=sc.params.mass * mass_f,
                                resistance=sc.params.resistance * res_f)
        return inner_loop(amb_linear_model(p), sc.feedback, sc.dt).system[0, 0]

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


def compare_laws(sc: Scenario, design, *, reference: str = "harmonic",
                 progress: Callable[[str], None] = _silent) -> dict:
    """Synthesized FIR filter vs norm-optimal ILC vs the paper's PI law on the closed loop.

    Each law runs as ILC on the setpoint of the physical preset's inner loop, without
    disturbance (the comparison is about learning). Reported per law: the certificate of
    its trial map at the scenario's N, ``||e_k||_2`` per trial from the same initial error,
    and the noise gain ``||L_N||_2`` (how much an error vector, e.g. measurement noise, is
    amplified into the input update).
    """
    import control as ct

    from liftedilc.apps.amb.presets import PAPER_P, PAPER_Q
    from liftedilc.certification.certify import norm_dense
    from liftedilc.laws.core import current_iteration_law
    from liftedilc.operators.toeplitz import to_dense
    from liftedilc.synthesis.core import design_trial_map
    from liftedilc.trialmap import ILCScheme

    N, K = sc.N, sc.trials
    tm_no = sc.trial_map("classical")
    r = sc.reference(reference)
    e0 = tm_no.initial_error(r, np.zeros(N))
    laws = {}
    progress("comparison: norm-optimal ILC (the physical preset's law)")
    laws["norm-optimal ILC (Q_L, beta = 1e-4)"] = (tm_no.T, to_dense(sc.law.Q))
    progress("comparison: synthesized FIR filter")
    T_syn = design_trial_map(design, N)
    L_syn = Toeplitz(design.taps, design.lead, N)
    laws[f"synthesized FIR ({len(design.taps)} taps, lead {design.lead})"] = (T_syn, L_syn)
    progress("comparison: the paper's PI law on the closed loop")
    P = ct.tf([PAPER_P[0], PAPER_P[1]], [1.0, 0.0])
    Q = ct.tf([PAPER_Q[0], PAPER_Q[1]], [1.0, 0.0])
    law = current_iteration_law(P, Q, N, sc.dt, method="tustin")
    scheme = ILCScheme(plant=sc.plant(), dt=sc.dt, N=N, law=law, feedback=sc.feedback.discrete,
                       observer=None, compensation=None, ilc_input="setpoint",
                       name="paper PI law on the physical loop")
    tm_pi = scheme.trial_map()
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


def compensation_comparison(sc: Scenario, n_taps: int = 16, grid: int = 2048, *,
                            progress: Callable[[str], None] = _silent) -> dict:
    """Synthesize a causal FIR compensation gain and compare it with the filtered ``T_f``.

    The disturbance reaches ``y`` through ``Y_d + Y_w T_f F``: the closed loop's direct path
    ``Y_d`` (force to displacement), the compensation input path ``Y_w`` (voltage added after
    the controller) and the estimate ``d_hat = F d``. ``F`` does not depend on ``T_f``
    because the ESO is fed the applied voltage, so its estimation error sees the disturbance
    only. ``T_f`` must be causal (it acts within the trial). Both maps are scaled by
    ``1 / max|Y_d|`` before the SOCP (the taps do not change; the solver sees O(1) data).
    The result is checked by running 30 composite trials with each gain (lifted, r = 0).
    """
    import dataclasses

    import control as ct

    from liftedilc.apps.amb.model import amb_linear_model
    from liftedilc.loops import inner_loop
    from liftedilc.synthesis.core import synthesize_compensation_gain
    from liftedilc.trialmap import compensation_gain

    loop = inner_loop(amb_linear_model(sc.params), sc.feedback, sc.dt)
    s = loop.system
    w = np.linspace(np.pi / grid, np.pi, grid)

    def fr(sys):
        return np.asarray(ct.frequency_response(sys, w / sc.dt).complex).reshape(-1)

    Yd, Yw, Vd = fr(s[0, 2]), fr(s[0, 1]), fr(s[1, 2])
    eso = sc.observer.system()
    F = fr(eso[0, 0]) * Vd + fr(eso[0, 1]) * Yd
    scale = 1.0 / float(np.max(np.abs(Yd)))
    progress(f"compensation gain: {n_taps} causal taps on {grid} frequencies (SOCP)")
    design = synthesize_compensation_gain(scale * Yd, scale * Yw, F, n_taps=n_taps, omega=w,
                                          dt=sc.dt)
    tf = ct.tf(design.taps, np.r_[1.0, np.zeros(n_taps - 1)], sc.dt)
    gains = {"filtered T_f (analytic)": sc.compensation,
             f"synthesized FIR ({n_taps} taps)": compensation_gain(
                 "custom", sc.dt, system=tf)}
    out = {"design": design, "none": float(np.max(np.abs(Yd))), "rows": {}}
    r0 = np.zeros(sc.N + 1)
    for name, comp in gains.items():
        Tf = fr(comp.discrete)
        progress(f"compensation gain: 30 composite trials with the {name}")
        tm = dataclasses.replace(sc, compensation=comp).trial_map("composite")
        e = simulate_lifted(tm, r0, sc.disturbance, sc.trials).errors[-1]
        tail = max(1, sc.N // 10)
        out["rows"][name] = {
            "residual": float(np.max(np.abs(Yd + Yw * Tf * F))),
            "gain": float(np.max(np.abs(Tf))),
            "e_norm": float(np.linalg.norm(e)), "e_max": float(np.max(np.abs(e))),
            "e_tail": float(np.max(np.abs(e[-tail:])))}
    return out


def synthesize_scenario_file(path, out, *, force: bool = False,
                             progress: Callable[[str], None] = _silent) -> list[Path]:
    """``liftedilc synthesize SCENARIO.toml --out DIR``: filter, certificate and report."""
    import pickle

    from liftedilc.apps.amb.scenariofile import load_scenario
    from liftedilc.errors import ScenarioError
    from liftedilc.reporting import plots
    from liftedilc.synthesis.core import (
        certify_design,
        design_trial_map,
        synthesize_learning_filter,
    )

    progress(f"reading {path}")
    sf = load_scenario(path)
    sc, opts = sf.scenario, sf.synthesis
    if sc.feedback is None:
        raise ScenarioError(
            f"{sf.source}: synthesis needs a stabilized loop, and preset {sc.name!r} has no "
            "inner feedback (the paper's P does not stabilize the bearing); use "
            "preset = 'tang2019-physical'")
    _refuse_existing(out, ["report.html", "certificate.json", "filter.json"], force)
    progress("plant set: nominal controller on the perturbed bearings")
    design_plants, check_plants, labels = _closed_loop_plants(sc, opts)
    progress(f"synthesizing: {len(design_plants)} design plants, {opts.causal_taps} causal + "
             f"{opts.lead} lead taps, {opts.grid} grid points (SOCP, Clarabel)")
    design = synthesize_learning_filter(
        design_plants, opts.causal_taps, opts.lead, dt=sc.dt, grid=opts.grid,
        gain_bound=opts.gain_bound, check_plants=check_plants or None)
    if design.causal_limit is not None and design.objective >= 1.0:
        raise ScenarioError(
            f"{sf.source}: no causal learning filter converges monotonically here "
            f"(best found: max |1 - G L| = {design.objective:.10g}): "
            f"{design.causal_limit.message} Set [synthesis] lead > 0 (pre-actuation); "
            "nothing was written")
    _refuse_existing(out, ["report.html", "certificate.json", "filter.json"], force)
    progress(f"certifying the design at N = {opts.certify_N} on the design plants")
    dcert = certify_design(design, opts.certify_N)
    ccert = None
    if check_plants:
        progress(f"certifying the design at N = {opts.certify_N} on {len(check_plants)} "
                 "check plants")
        ccert = certify_design(design, opts.certify_N, plants=check_plants)
    comparison = compare_laws(sc, design, progress=progress)
    comp = (compensation_comparison(sc, opts.compensation_taps, opts.grid, progress=progress)
            if opts.compensation_taps else None)

    report = Report(f"liftedilc synthesis report: {sf.name}")
    report.text(f"Scenario file: {sf.source}. Learning filter for ILC on the setpoint of the "
                f"stabilized loop ({sc.description}).")
    report.heading("Design")
    s = design.solver
    report.table(["quantity", "value"], [
        ["taps (causal + lead)", f"{opts.causal_taps} + {design.lead}"],
        ["window", design.window + (" (exact Toeplitz section: the frequency bound holds for "
                                    "every N)" if design.exact_toeplitz else
                                    " (NOT an exact Toeplitz section)")],
        ["design plants", "; ".join(labels)],
        ["objective max_w,p |1 - G_p L| (recomputed)", f"{design.objective:.6g}"],
        ["solver claimed", f"{design.solver_objective:.6g}"],
        ["grid optimum lies in", f"[{design.lower_bound:.6g}, {design.objective:.6g}]"],
        [f"off-grid check ({design.offgrid.factor}x denser)", f"{design.offgrid.worst:.6g} at "
         f"w = {design.offgrid.worst_omega:.4g} rad/sample"],
        ["noise gain max_w |L(e^jw)|", f"{design.offgrid.gain_max:.4g}"],
        ["check plants (denser set)", "-" if design.plant_check is None else
         f"worst {design.plant_check.worst:.6g} over {design.plant_check.n_plants} plants"],
        ["solver", f"{s.solver}, status {s.status}, {s.rounds} solves, {s.iterations} "
         f"iterations, {s.solve_time:.2f} s solve, {s.wall_time:.2f} s total"],
    ])
    for msg in design.messages:
        report.text(msg, css_class="verdict-bad")
    report.heading(f"Certificates at N = {opts.certify_N}")
    rows = []
    for what, dc in (("design plants", dcert), ("check plants", ccert)):
        if dc is None:
            continue
        for i, c in enumerate(dc.per_plant):
            label = labels[i] if what == "design plants" else f"check plant {i}"
            rows.append([what, label, c.verdict, f"{c.lower:.9g}", f"{c.upper:.9g}"])
    report.table(["set", "plant", "verdict", "lower bound ||T||_2", "upper bound ||T||_2"],
                 rows)
    worst = max(dcert.per_plant, key=lambda c: c.upper)
    report.preformatted(worst.summary())
    T_nom = design_trial_map(design, min(opts.certify_N, 4096))
    report.figure("frequency_response", plots.plot_frequency_response(T_nom, certificate=worst),
                  "|1 - G L| of the synthesized filter on the nominal plant, against 1.")
    report.figure("bode", plots.plot_bode({"L (causal part z^-lead L)": design.taps},
                                          dt=sc.dt),
                  "The synthesized learning filter (its causal part; the lead is realized by "
                  "pre-actuation).")
    report.heading(f"Comparison on {sc.name} (N = {sc.N}, harmonic reference, no disturbance)")
    report.table(["law", "verdict", "||T||_2 upper", "||e_30||/||e_0||", "noise gain ||L||_2"],
                 [[n, v["certificate"].verdict, f"{v['certificate'].upper:.6g}",
                   f"{v['norms'][-1] / v['norms'][0]:.3e}", f"{v['noise_gain']:.4g}"]
                  for n, v in comparison.items()])
    report.figure("comparison_error_norms",
                  plots.plot_error_norms({n: v["norms"] for n, v in comparison.items()},
                                         title="||e_k||_2 per trial, three learning laws"),
                  "Error norm per trial of the three learning laws from the same initial "
                  "error.")
    if comp is not None:
        report.heading("Compensation gain T_f (second synthesis problem)")
        report.text(
            "Minimize max_w |Y_d + Y_w T_f F| over causal FIR T_f: Y_d is the closed loop's "
            "force-to-displacement map, Y_w the compensation-input map and F the ESO's "
            f"disturbance-to-estimate map. Without compensation the peak is "
            f"{comp['none']:.4g} m/N. Each gain is then run for {sc.trials} composite trials "
            "(lifted, r = 0, the paper's disturbance); the error of the last trial:")
        report.table(["gain", "max_w |residual| [m/N]", "max_w |T_f| [V/N]",
                      "||e||_2 [m]", "max|e| [m]", "max|e|, last 10% [m]"],
                     [[n, f"{v['residual']:.4g}", f"{v['gain']:.4g}", f"{v['e_norm']:.4g}",
                       f"{v['e_max']:.4g}", f"{v['e_tail']:.4g}"]
                      for n, v in comp["rows"].items()])
        cs = comp["design"].solver
        report.text(f"Solver: {cs.solver}, status {cs.status}, {cs.iterations} iterations, "
                    f"{cs.wall_time:.2f} s. The minimax gain trades the steady-state residual "
                    "for the transient and needs a large gain on the estimate: bound it "
                    "(gain_bound) where estimate noise matters.", css_class="note")
    filter_json = json.dumps({
        **design.to_dict(),
        "convention": "taps[j] = l_(j - lead); L(z) = z^lead * causal_part(z); with the "
                      "pre-actuated window the input starts lead samples before the error",
        "certificate": {"N": opts.certify_N, "verdict": dcert.verdict,
                        "upper": float(dcert.upper), "lower": float(dcert.lower)},
    }, indent=1)
    if comp is not None:
        files_comp = {"compensation.json": json.dumps(comp["design"].to_dict(), indent=1)}
    else:
        files_comp = {}
    notes = [f"synthesized FIR learning filter, {len(design.taps)} taps (lead {design.lead}, "
             f"{design.window} window): solver {s.solver} status {s.status}"
             + (" (INACCURATE: the bounds here are recomputed from the taps, not taken from "
                "the solver)" if s.inaccurate else ""),
             f"design objective max_w,p |1 - G_p L| = {design.objective:.9g} on "
             f"{opts.grid} points; off-grid ({design.offgrid.factor}x) "
             f"{design.offgrid.worst:.9g}"]
    if design.plant_check is not None:
        notes.append(f"check set: worst {design.plant_check.worst:.9g} over "
                     f"{design.plant_check.n_plants} plants")
    certs = {}
    for i, c in enumerate(dcert.per_plant):
        c.notes.extend(notes + [f"design plant {i}: {labels[i]}"])
        certs[f"certificate-design-{i}.json"] = c.to_json()
    for i, c in enumerate(ccert.per_plant if ccert is not None else ()):
        c.notes.extend(notes + [f"check plant {i} of the denser set"])
        certs[f"certificate-check-{i}.json"] = c.to_json()
    files = {**files_comp, **certs, "filter.json": filter_json,
             "filter.pkl": pickle.dumps(design.filter), "certificate.json": worst.to_json()}
    progress(f"writing {out}")
    return report.write(out, force=force, extra_files=files)
