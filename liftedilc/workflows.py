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

from .certificate import Certificate, verify_certificate
from .certify import certify, forcing_bound, ultimate_bound
from .errors import ObserverError, UnstableLoopError
from .report import Report
from .scenarios import SCHEMES, Scenario, load_preset
from .simulate import simulate_lifted
from .toeplitz import CausalToeplitz, Toeplitz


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
        rows.append([kind, c.verdict, f"{c.rho:.15g}", f"{c.lower:.9g}", f"{c.upper:.9g}",
                     f"{c.norm['upper_method']}; {c.norm['lower_method']}"])
    for kind, why in analysis.unavailable.items():
        rows.append([kind, "not available", "", "", "", why[:160]])
    return rows


def add_scenario_to_report(report: Report, analysis: ScenarioAnalysis, *,
                           prefix: str = "") -> None:
    """Append the sections and figures of one analyzed scenario to ``report``."""
    from . import plots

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
        report.preformatted(f"[{kind}] " + sa.certificate.summary())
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
    from .plots import _figure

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


def certify_scenario_file(path, out, *, force: bool = False,
                          progress: Callable[[str], None] = _silent) -> list[Path]:
    """``liftedilc certify SCENARIO.toml --out DIR``: report, certificate and figures."""
    from .scenariofile import load_scenario

    progress(f"reading {path}")
    sf = load_scenario(path)
    from .outputs import OutputFolder

    OutputFolder(out, force=force)  # fail early on an unusable output folder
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
    from .outputs import OutputFolder
    from .scenarios import reproduce_report_text

    folder = OutputFolder(out, force=force)
    names = ["report.html", "certificate-tang2019-published.json",
             "certificate-tang2019-physical.json"]
    clash = [n for n in names if (folder.folder / n).exists()]
    if clash and not force:
        from .errors import OutputExistsError
        raise OutputExistsError(
            f"{folder.folder} already holds {', '.join(clash)}; nothing was written. Use "
            "--out for another folder or --force to replace them")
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
    from . import plots
    from .certificate import operator_from_record

    cert = Certificate.load(path)
    rep = Report(f"liftedilc certificate: {Path(path).name}")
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
