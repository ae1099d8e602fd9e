"""Analysis of a bearing scenario and its report sections (``liftedilc certify``/``reproduce``).

:func:`analyze_scenario` builds the trial maps of both schemes, certifies them, runs the
lifted trials and computes the predicted error bounds (paper Eqs. 27 and 35);
:func:`add_scenario_to_report` renders the result. Every figure and table is drawn from the
objects the analysis holds (trial maps, certificates, histories): nothing is re-derived
from the bearing's parameters here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from matplotlib.figure import Figure

from liftedilc.apps.amb.presets import SCHEMES, Scenario
from liftedilc.certification import Certificate, certify, forcing_bound, ultimate_bound
from liftedilc.errors import ObserverError, ParameterError, UnstableLoopError
from liftedilc.operators.base import as_operator
from liftedilc.reporting import plots
from liftedilc.reporting.html import Report
from liftedilc.reporting.jobs import (
    _bound,
    _note_grade,
    add_certificate_figures,
    certificate_files,
    proven_text,
    silent,
)
from liftedilc.simulate import simulate_lifted


@dataclass
class SchemeAnalysis:
    """A scheme's trial map, its certificate and simulated trials for each reference.

    Made by :func:`analyze_scenario`.

    Parameters
    ----------
    scheme : str
        ``"classical"`` or ``"composite"``.
    trial_map : TrialMap
        The scheme's trial map (``T``, the forcing operators).
    certificate : Certificate
        The certificate of ``trial_map.T``.
    histories : dict
        Reference name -> lifted :class:`~liftedilc.simulate.TrialHistory`.
    bounds : dict
        Reference name -> the predicted bound on ``||e_k||_2`` per trial (paper Eqs. 27
        and 35; absent when the certificate has no finite upper bound).
    forcing : dict
        Reference name -> the largest forcing norm ``S`` [m].

    Examples
    --------
    >>> from liftedilc.apps.amb import analysis, presets
    >>> a = analysis.analyze_scenario(presets.build_scenario("tang2019-physical", N=50))
    >>> sa = a.schemes["classical"]
    >>> sa.scheme, sorted(sa.histories), len(sa.bounds["step"])     # trials 0 .. 30
    ('classical', ['harmonic', 'step'], 31)
    """

    scheme: str
    trial_map: object
    certificate: Certificate
    histories: dict = field(default_factory=dict)   # reference -> TrialHistory
    bounds: dict = field(default_factory=dict)      # reference -> ultimate bound per trial
    forcing: dict = field(default_factory=dict)     # reference -> S


@dataclass
class ScenarioAnalysis:
    """Everything a scenario report shows.

    Made by :func:`analyze_scenario`.

    Parameters
    ----------
    scenario : Scenario
        The bearing scenario.
    schemes : dict of str to SchemeAnalysis
        The schemes that have a trial map.
    unavailable : dict of str to str
        The schemes that have none, with the reason (e.g. no working observer).
    references : tuple of str
        The references simulated.
    report_trials : tuple of int
        The trials the report's tables and trajectories show.
    shared_T : bool
        Whether both schemes have the same trial map (one certificate covers both).

    Examples
    --------
    >>> from liftedilc.apps.amb import analysis, presets
    >>> a = analysis.analyze_scenario(presets.build_scenario("tang2019-physical", N=50))
    >>> sorted(a.schemes), a.unavailable, a.references, a.shared_T
    (['classical', 'composite'], {}, ('step', 'harmonic'), False)
    """

    scenario: Scenario
    schemes: dict[str, SchemeAnalysis]
    unavailable: dict[str, str]
    references: tuple[str, ...]
    report_trials: tuple[int, ...]
    shared_T: bool


def _same_operator(a, b) -> bool:
    """Whether two trial maps are the same matrix exactly (then one certificate covers both)."""
    if a is b:
        return True
    if type(a) is not type(b):
        return False
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and bool(np.array_equal(a, b))
    A, B = as_operator(a), as_operator(b)
    if A.is_toeplitz and B.is_toeplitz and A.shape == B.shape:
        (ta, la), (tb, lb) = A.toeplitz_taps(), B.toeplitz_taps()
        return la == lb and bool(np.array_equal(ta, tb))
    return False


def _simulate_reference(sa: SchemeAnalysis, scenario: Scenario, ref: str) -> None:
    """Lifted trials on one reference, the forcing norm ``S`` and the predicted bound."""
    tm, cert = sa.trial_map, sa.certificate
    hist = simulate_lifted(tm, scenario.reference(ref), scenario.disturbance, scenario.trials)
    t = scenario.dt * np.arange(scenario.N)
    D = np.vstack([scenario.disturbance(k, t) for k in range(scenario.trials + 1)])
    S = forcing_bound(tm.F_d, D) + float(np.linalg.norm(tm.constant(scenario.reference(ref))))
    sa.histories[ref] = hist
    sa.forcing[ref] = S
    if np.isfinite(cert.upper):
        sa.bounds[ref] = ultimate_bound(cert.upper, S, float(hist.norms()[0]), scenario.trials)


def analyze_scenario(scenario: Scenario, *, references=("step", "harmonic"),
                     report_trials=(2, 5, 10, 30),
                     progress: Callable[[str], None] = silent) -> ScenarioAnalysis:
    """Trial maps, certificates, lifted trials and ultimate bounds of both schemes.

    The published preset's classical map is built without the stability check
    (``check=False``): its loop is unstable, and the certificate must show what that means
    for the trial map rather than refuse to look. A scheme without a trial map (no
    working observer, an unstable loop) is listed in ``unavailable`` with the reason.

    Parameters
    ----------
    scenario : Scenario
        The bearing scenario (:func:`~liftedilc.apps.amb.presets.build_scenario`).
    references : sequence of str
        The references to simulate (keys of ``scenario.references``); keyword-only, as
        all that follow.
    report_trials : sequence of int
        The trials the report shows.
    progress : callable
        Called with one message per step.

    Returns
    -------
    ScenarioAnalysis
        The schemes' trial maps, certificates, lifted trials and predicted bounds.

    Examples
    --------
    >>> from liftedilc.apps.amb import analysis, presets
    >>> a = analysis.analyze_scenario(presets.build_scenario("tang2019-physical", N=50))
    >>> c = a.schemes["classical"].certificate
    >>> c.verdict, bool(c.lower <= 1 <= c.upper)      # ||T||_2 = 1 to rounding at N = 50
    ('inconclusive', True)
    >>> p = analysis.analyze_scenario(presets.build_scenario("tang2019-published", N=50),
    ...                               references=("step",))
    >>> sorted(p.schemes), p.unavailable["composite"].split(":")[0]
    (['classical'], "preset 'tang2019-published' has no working observer")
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
            # Every bound (evidence="all"), as the generic scenario commands: the report
            # states the N-independent bound where the dense bound alone would decide.
            cert = certify(tm.T, label=f"{scenario.name}: trial map T ({kind})",
                           evidence="all")
            certs.append((tm.T, cert))
        sa = SchemeAnalysis(kind, tm, cert)
        for ref in references:
            progress(f"{scenario.name}: {kind}, {ref} reference, {scenario.trials} lifted trials")
            _simulate_reference(sa, scenario, ref)
        schemes[kind] = sa
    shared = len(certs) == 1 and len(schemes) > 1
    return ScenarioAnalysis(scenario, schemes, unavailable, tuple(references),
                            tuple(report_trials), shared)


def _rho(c: Certificate) -> str:
    sr = c.spectral_radius
    if sr.get("exact") and np.isfinite(c.rho):
        return f"{c.rho:.15g}"
    if sr.get("upper") is not None:
        return f"<= {_bound(sr['upper'])}"
    return "not computed (no spectral-radius bound)"


def _cert_rows(analysis: ScenarioAnalysis) -> list[list[object]]:
    rows = []
    for kind, sa in analysis.schemes.items():
        c = sa.certificate
        rows.append([kind, c.verdict, _rho(c), _bound(c.lower), _bound(c.upper),
                     f"{c.norm['upper_method']}; {c.norm['lower_method']}"])
    for kind in analysis.unavailable:
        rows.append([kind, "not available", "not computed", "not computed", "not computed",
                     "no trial map (see below)"])
    return rows


def scenario_summary(analysis: ScenarioAnalysis) -> str:
    """One paragraph: what the certificates of a scenario prove, and what they do not.

    Parameters
    ----------
    analysis : ScenarioAnalysis
        The analyzed scenario (:func:`analyze_scenario`).

    Returns
    -------
    str
        Per scheme the verdict and its bounds (schemes with the same ones in one
        sentence), the schemes without a trial map, and what the numbers do not cover.

    Examples
    --------
    >>> from liftedilc.apps.amb import analysis, presets
    >>> a = analysis.analyze_scenario(presets.build_scenario("tang2019-physical", N=50))
    >>> text = analysis.scenario_summary(a)
    >>> text.startswith("tang2019-physical: classical ILC: inconclusive."), "noise" in text
    (True, True)
    """
    sc = analysis.scenario
    texts: dict[str, list[str]] = {}      # same verdict and bounds: one sentence, all names
    for kind, sa in analysis.schemes.items():
        c = sa.certificate
        key = f"{c.verdict}. " + proven_text(c).split(" Not covered:")[0]
        texts.setdefault(key, []).append(kind)
    parts = [f"{' and '.join(kinds)} ILC: {key}" for key, kinds in texts.items()]
    for kind, why in analysis.unavailable.items():
        parts.append(f"{kind} ILC: not certified, no trial map ({why.rstrip('.')}).")
    return (f"{sc.name}: " + " ".join(parts) + " The error norms are lifted simulations of "
            "the linear model, not measurements; nothing here covers a machine that differs "
            "from the model, the nonlinear force law, noise or actuator limits.")


def cert_files(analysis: ScenarioAnalysis, stem: str) -> dict[str, str]:
    """The certificates of an analysis as files (a shared trial map's certificate once).

    Parameters
    ----------
    analysis : ScenarioAnalysis
        The analyzed scenario.
    stem : str
        File name stem: the first scheme's file is ``<stem>.json``, another's
        ``<stem>-<scheme>.json`` (:func:`~liftedilc.reporting.jobs.certificate_files`).

    Returns
    -------
    dict of str to str
        File name -> JSON text.

    Examples
    --------
    >>> from liftedilc.apps.amb import analysis, presets
    >>> a = analysis.analyze_scenario(presets.build_scenario("tang2019-physical", N=50))
    >>> sorted(analysis.cert_files(a, "certificate"))
    ['certificate-composite.json', 'certificate.json']
    """
    return certificate_files({k: sa.certificate for k, sa in analysis.schemes.items()}, stem)


def _add_header(report: Report, sc: Scenario) -> None:
    report.heading(f"{sc.name}")
    report.text(sc.description)
    for note in sc.notes:
        report.text(note, css_class="note")
    report.text(
        f"Trial: N = {sc.N} samples at Ts = {sc.dt:g} s; {sc.trials} learning trials; "
        f"disturbance amplitude {sc.disturbance.amplitude:g} x the paper's d_k(t).")


def _add_certificates(report: Report, analysis: ScenarioAnalysis) -> None:
    sc = analysis.scenario
    report.heading(f"{sc.name}: certificates")
    if analysis.shared_T:
        report.text("Classical and composite ILC share the same trial map T (the observer "
                    "changes the forcing term, not T): one certificate covers both.")
    report.table(["scheme", "verdict", "rho(T)", "lower bound on ||T||_2",
                  "upper bound on ||T||_2", "methods (upper; lower)"],
                 _cert_rows(analysis))
    done: list[Certificate] = []
    for kind, sa in analysis.schemes.items():
        c = sa.certificate
        if any(c is d for d in done):
            continue
        done.append(c)
        report.preformatted(f"[{kind}] " + c.summary())
        for n in c.notes:
            report.message(f"[{kind}] {n}", _note_grade(n))
    for kind, why in analysis.unavailable.items():
        report.message(f"{kind} ILC is not available: {why}", "warning")


def _add_reference(report: Report, analysis: ScenarioAnalysis, ref: str, prefix: str,
                   rows: list[list[object]]) -> None:
    """Error norms against the bound, the table rows and the trajectories of one reference."""
    sc = analysis.scenario
    norms = {f"{kind}": sa.histories[ref].norms() for kind, sa in analysis.schemes.items()}
    bounds = {f"{kind} bound": sa.bounds[ref] for kind, sa in analysis.schemes.items()
              if ref in sa.bounds}
    report.figure(
        f"{prefix}error_norms_{ref}",
        plots.plot_error_norms(norms, bounds=bounds, unit="m",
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


def add_scenario_to_report(report: Report, analysis: ScenarioAnalysis, *,
                           prefix: str = "") -> None:
    """Append the sections and figures of one analyzed scenario to ``report``.

    The summary, the header, the certificates table, the certificate figures of the
    first scheme's trial map, per reference the error norms against the predicted bound
    and the trajectories, a table of the report trials, and the Bode plots of the
    real-time filters.

    Parameters
    ----------
    report : Report
        The report to append to.
    analysis : ScenarioAnalysis
        The analyzed scenario.
    prefix : str
        Prefix of the figure names (several scenarios in one report); keyword-only.

    Examples
    --------
    >>> from liftedilc.apps.amb import analysis, presets
    >>> a = analysis.analyze_scenario(presets.build_scenario("tang2019-physical", N=50),
    ...                               references=("step",), report_trials=(2, 5))
    >>> from liftedilc.reporting.html import Report
    >>> rep = Report("bearing")
    >>> analysis.add_scenario_to_report(rep, a, prefix="phys_")
    >>> "<table" in rep.to_html(), len(rep.figure_files) >= 4
    (True, True)
    """
    sc = analysis.scenario
    report.summary(scenario_summary(analysis))
    _add_header(report, sc)
    _add_certificates(report, analysis)
    if not analysis.schemes:
        return
    first = next(iter(analysis.schemes.values()))
    add_certificate_figures(
        report, first.trial_map.T, first.certificate, prefix=prefix,
        frequency_caption="|T(e^jw)| of the trial map against 1, with the certified bounds.",
        svd_caption="Singular values of the lifted trial map T: monotonic convergence in "
                    "the 2-norm needs all of them below 1.", dt=sc.dt)
    rows: list[list[object]] = []
    for ref in analysis.references:
        _add_reference(report, analysis, ref, prefix, rows)
    report.table(["reference", "scheme", "k", "||e_k||_2 [m]", "max|e_k| [m]",
                  "predicted bound [m]"], rows)
    filters = scenario_filters(sc)
    if filters:
        units = scenario_filter_units(sc)
        report.figure(f"{prefix}bode",
                      plots.plot_bode(filters, dt=sc.dt, units=units,
                                      title=f"{sc.name}: real-time filters"),
                      "Bode plots of the real-time filters of the scheme (discrete); "
                      "magnitude in dB relative to 1 of each filter's unit: "
                      + "; ".join(f"{n}: {units[n]}" for n in filters) + ".")


def scenario_filters(sc: Scenario) -> dict:
    """Discrete filters of a scenario worth a Bode plot.

    The previous-trial filter ``Q`` is shown when it is a filter (it has a state-space
    realization), not a dense learning matrix.

    Parameters
    ----------
    sc : Scenario
        The bearing scenario.

    Returns
    -------
    dict of str to control.StateSpace
        Name -> discrete filter: the current-trial ``P``, the previous-trial ``Q``, the
        inner feedback ``K`` and the compensation ``T_f``, those the scheme has.

    Examples
    --------
    >>> from liftedilc.apps.amb.presets import build_scenario
    >>> from liftedilc.apps.amb.analysis import scenario_filters
    >>> sorted(scenario_filters(build_scenario("tang2019-physical", N=50)))
    ['K (inner feedback)', 'T_f (compensation)']
    """
    out = {}
    if sc.law.P is not None:
        out["P (current-trial learning filter)"] = sc.law.P
    if getattr(sc.law.Q, "realization", None) is not None:
        out["Q (previous-trial learning filter)"] = sc.law.Q
    if sc.feedback is not None:
        out["K (inner feedback)"] = sc.feedback.discrete
    if sc.compensation.discrete is not None:
        out["T_f (compensation)"] = sc.compensation.discrete
    return out


def scenario_filter_units(sc: Scenario) -> dict[str, str]:
    """The unit (output per input) of each filter of :func:`scenario_filters`.

    The learning filters take the error [m] to the ILC input: the inner loop's setpoint
    [m] or the coil voltage [V] (``sc.ilc_input``); the feedback takes displacement [m] to
    voltage [V]; the compensation the estimated force [N] to voltage [V].

    Parameters
    ----------
    sc : Scenario
        The bearing scenario (its ``ilc_input`` decides the learning filters' unit).

    Returns
    -------
    dict of str to str
        Filter name -> unit, for the filters of :func:`scenario_filters`.

    Examples
    --------
    >>> from liftedilc.apps.amb.presets import build_scenario
    >>> from liftedilc.apps.amb.analysis import scenario_filter_units
    >>> scenario_filter_units(build_scenario("tang2019-published", N=50))
    {'P (current-trial learning filter)': 'V/m', 'Q (previous-trial learning filter)': 'V/m'}
    """
    ilc = "m/m" if sc.ilc_input == "setpoint" else "V/m"
    units = {"P (current-trial learning filter)": ilc,
             "Q (previous-trial learning filter)": ilc,
             "K (inner feedback)": "V/m", "T_f (compensation)": "V/N"}
    return {n: units[n] for n in scenario_filters(sc)}


def plot_trajectories(analysis: ScenarioAnalysis, reference: str, *, ax=None) -> Figure:
    """Displacement ``y_k = r - e_k`` against the reference at the report trials.

    One panel per report trial (those not beyond the simulated trials).

    Parameters
    ----------
    analysis : ScenarioAnalysis
        The analyzed scenario.
    reference : str
        A simulated reference (``"step"`` or ``"harmonic"``).
    ax : sequence of matplotlib Axes, optional
        As many Axes as panels to draw into (keyword-only); default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    Raises
    ------
    ParameterError
        When no report trial is among the simulated trials.

    Examples
    --------
    >>> from liftedilc.apps.amb import analysis, presets
    >>> a = analysis.analyze_scenario(presets.build_scenario("tang2019-physical", N=50))
    >>> len(analysis.plot_trajectories(a, "step").axes)   # trials 2, 5, 10 and 30
    4
    >>> b = analysis.analyze_scenario(a.scenario, references=("step",), report_trials=(100,))
    >>> analysis.plot_trajectories(b, "step")
    Traceback (most recent call last):
    ...
    liftedilc.errors.ParameterError: no report trial of (100,) is among the 30 simulated trials
    """
    sc = analysis.scenario
    ks = [k for k in analysis.report_trials if k <= sc.trials]
    if not ks:
        raise ParameterError(f"no report trial of {analysis.report_trials} is among the "
                             f"{sc.trials} simulated trials")
    fig, axes = plots.axes_column(ax, len(ks), (7.0, 2.1 * len(ks)))
    r = sc.reference(reference)[1:]
    t = sc.dt * np.arange(1, sc.N + 1) * 1e3
    for a, k in zip(axes, ks, strict=True):
        a.plot(t, r * 1e3, "k--", lw=1.0, label="reference")
        for i, (kind, sa) in enumerate(analysis.schemes.items()):
            y = r - sa.histories[reference].errors[k]
            a.plot(t, y * 1e3, color=f"C{i}", lw=1.0, label=f"{kind} ILC")
        a.set_ylabel("x [mm]")
        a.set_title(f"trial k = {k}", fontsize="small")
        a.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("t [ms]")
    return fig


__all__ = ["SchemeAnalysis", "ScenarioAnalysis", "analyze_scenario", "add_scenario_to_report",
           "scenario_filters", "scenario_filter_units", "scenario_summary", "plot_trajectories",
           "cert_files"]
