"""The bearing's end-to-end jobs behind the command line.

* :func:`certify_scenario_file` -- ``liftedilc certify SCENARIO.toml``: a bearing file
  (``preset = ...``) here, a generic scenario (no ``preset``) by
  :func:`liftedilc.scenario.jobs.certify_generic_file`;
* :func:`reproduce` -- ``liftedilc reproduce``: the paper audit and both presets;
* :func:`~liftedilc.apps.amb.synthesize.synthesize_scenario_file` -- ``liftedilc
  synthesize`` (in :mod:`liftedilc.apps.amb.synthesize`).

Each job builds everything in memory first and writes its output folder last, through
:class:`~liftedilc.outputs.OutputFolder`: either all files are written (atomically, one by
one) or, when a file exists and ``force`` is not given, none is. The generic parts
(progress, refusing outputs, ``verify``, ``report``) live in :mod:`liftedilc.reporting.jobs`
and are re-exported here under their former names.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from liftedilc.apps.amb.analysis import (
    ScenarioAnalysis,
    SchemeAnalysis,
    add_scenario_to_report,
    analyze_scenario,
    cert_files,
    plot_trajectories,
    scenario_filters,
)
from liftedilc.apps.amb.presets import load_preset, reproduce_report_text
from liftedilc.apps.amb.scenariofile import load_scenario
from liftedilc.apps.amb.synthesize import (
    closed_loop_plants,
    compare_laws,
    compensation_comparison,
    synthesize_scenario_file,
)
from liftedilc.jsonio import dumps
from liftedilc.reporting.html import Report
from liftedilc.reporting.jobs import (
    Progress,
    refuse_existing,
    report_from_certificate,
    silent,
    verify_file,
)
from liftedilc.scenario.jobs import certify_generic_file
from liftedilc.scenario.schema import scenario_kind

# Former private names of this module, kept for existing callers.
_silent = silent
_refuse_existing = refuse_existing
_cert_files = cert_files
_closed_loop_plants = closed_loop_plants

#: The presets ``liftedilc reproduce`` reports, in order.
REPRODUCE_PRESETS = ("tang2019-published", "tang2019-physical")


def certify_scenario_file(path, out, *, force: bool = False,
                          progress: Callable[[str], None] = silent) -> list[Path]:
    """``liftedilc certify SCENARIO.toml --out DIR``: report, certificate and figures.

    The file's content decides: ``preset = ...`` is a bearing scenario
    (:mod:`liftedilc.apps.amb.scenariofile`), anything else a generic one
    (:mod:`liftedilc.scenario`).

    Parameters
    ----------
    path : path
        The scenario file (TOML).
    out : path
        The output folder (created if needed).
    force : bool, optional
        Replace existing results (default False: refuse them, writing nothing).
    progress : callable, optional
        Receives one line per step (default: silent).

    Returns
    -------
    list of Path
        The files written (report, certificates, figures).

    Raises
    ------
    ScenarioError
        For a malformed scenario file (nothing is written).
    OutputExistsError
        When ``out`` already holds one of the job's outputs (for a bearing file
        ``report.html`` or ``certificate.json``) and ``force`` is False.

    Examples
    --------
    A malformed file is refused before anything is computed or written:

    >>> import pathlib, tempfile
    >>> from liftedilc.apps.amb.workflows import certify_scenario_file
    >>> from liftedilc.errors import ScenarioError
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> bad = d / "bad.toml"
    >>> _ = bad.write_text('preset = "no-such-preset"')
    >>> try:
    ...     certify_scenario_file(bad, d / "out")
    ... except ScenarioError as exc:
    ...     print("refused:", "preset must be one of" in str(exc))
    refused: True
    >>> (d / "out").exists()
    False

    The whole job (the analysis of a scenario and its figures) takes longer than a doctest
    should:

    >>> files = certify_scenario_file("examples/scenario.toml", d / "out")  # doctest: +SKIP
    """
    if scenario_kind(path) == "generic":
        return certify_generic_file(path, out, force=force, progress=progress)
    return certify_bearing_file(path, out, force=force, progress=progress)


def certify_bearing_file(path, out, *, force: bool = False,
                         progress: Callable[[str], None] = silent) -> list[Path]:
    """``liftedilc certify`` of a bearing scenario file (``preset = ...``).

    Parameters
    ----------
    path : path
        The bearing scenario file (:mod:`liftedilc.apps.amb.scenariofile`).
    out : path
        The output folder.
    force : bool
        Replace existing results.
    progress : callable
        Receives one line per step.

    Returns
    -------
    list of Path
        The files written (report, certificates, figures).

    Raises
    ------
    ScenarioError
        For a malformed scenario file (nothing is written).
    OutputExistsError
        When ``out`` holds ``report.html`` or ``certificate.json`` and ``force`` is False.
    """
    progress(f"reading {path}")
    sf = load_scenario(path)
    refuse_existing(out, ["report.html", "certificate.json"], force)
    analysis = analyze_scenario(sf.scenario, references=sf.references,
                                report_trials=sf.report_trials, progress=progress)
    report = Report(f"liftedilc certificate report: {sf.name}")
    report.text(f"Scenario file: {sf.source}")
    report.preformatted(dumps(sf.raw, indent=1, default=str, sort_keys=False))
    add_scenario_to_report(report, analysis)
    progress(f"writing {out}")
    return report.write(out, force=force, extra_files=cert_files(analysis, "certificate"))


def reproduce(out="liftedilc-out", *, force: bool = False, time_domain: bool = True,
              progress: Callable[[str], None] = silent) -> tuple[str, list[Path]]:
    """``liftedilc reproduce``: the paper audit text and the report of both presets.

    Parameters
    ----------
    out : path, optional
        The output folder (default ``liftedilc-out``).
    force : bool, optional
        Replace existing results (default False: refuse them, writing nothing).
    time_domain : bool, optional
        Include the time-domain cross-check of the physical preset in the audit text
        (:func:`~liftedilc.apps.amb.presets.reproduce_report_text`; default True).
    progress : callable, optional
        Receives one line per step (default: silent).

    Returns
    -------
    (text, files) : (str, list of Path)
        The audit text (printed by the command) and the files written.

    Raises
    ------
    OutputExistsError
        When ``out`` holds ``report.html`` or a ``certificate-<preset>.json`` and
        ``force`` is False (checked first: nothing is computed or written).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from liftedilc.apps.amb.workflows import reproduce
    >>> from liftedilc.errors import OutputExistsError
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "report.html").write_text("")
    >>> try:
    ...     reproduce(d)
    ... except OutputExistsError:
    ...     print("refused")
    refused

    The whole job (both presets analysed, the audit with its time-domain runs) takes
    longer than a doctest should:

    >>> text, files = reproduce(d / "new")  # doctest: +SKIP
    """
    refuse_existing(out, ["report.html"] + [f"certificate-{n}.json" for n in REPRODUCE_PRESETS],
                    force)
    progress("paper audit: published preset, physical preset, time-domain cross-check")
    text = reproduce_report_text(time_domain=time_domain)
    report = Report("liftedilc reproduce: Tang, Yu, Li, Ding (2019), AMB with ESO-based ILC")
    report.text("The paper's numbers as published, what fails and why, and a working design "
                "on a physical bearing (docs/paper-corrections.md). The audit text:")
    report.preformatted(text)
    files = {}
    for name in REPRODUCE_PRESETS:
        analysis = analyze_scenario(load_preset(name), progress=progress)
        add_scenario_to_report(report, analysis, prefix=f"{name}_")
        files.update(cert_files(analysis, f"certificate-{name}"))
    progress(f"writing {out}")
    return text, report.write(out, force=force, extra_files=files)


__all__ = ["Progress", "SchemeAnalysis", "ScenarioAnalysis", "REPRODUCE_PRESETS",
           "analyze_scenario", "add_scenario_to_report", "scenario_filters",
           "plot_trajectories", "certify_scenario_file", "reproduce", "verify_file",
           "report_from_certificate", "compare_laws", "compensation_comparison",
           "synthesize_scenario_file"]
