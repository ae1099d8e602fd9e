"""``liftedilc certify`` on a generic scenario: certificate, frequency check, report.

The job builds everything in memory first and writes the output folder last through the
report (:class:`~liftedilc.reporting.html.Report`, :class:`~liftedilc.outputs.OutputFolder`):
``certificate.json`` (the trial map, re-checkable with ``liftedilc verify``),
``robust-check.json`` when an ``[uncertainty]`` table or a measured FRF is given,
``report.html`` and its figures.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from liftedilc.certification import Certificate
from liftedilc.operators import as_operator
from liftedilc.reporting import plots
from liftedilc.reporting.html import Report
from liftedilc.reporting.jobs import _bound, add_certificate_figures, refuse_existing, silent
from liftedilc.scenario.build import (
    ScenarioModel,
    build_model,
    certify_model,
    delay_certificates,
    frequency_check,
    mode_section,
)
from liftedilc.scenario.claims import scenario_check_claim
from liftedilc.scenario.modeproof import mode_report
from liftedilc.scenario.parambox import box_summary
from liftedilc.scenario.schema import load_generic
from liftedilc.scenario.tables import add_scenario_table

#: Files every generic certification writes (refused up front when they exist).
CERTIFY_OUTPUTS = ("report.html", "certificate.json")


def error_window(model: ScenarioModel, u: np.ndarray) -> np.ndarray:
    """The model's output on the error window for the input ``u`` (``input_length`` samples).

    A pre-actuated input window starts ``n_in - N`` samples before the error window, so the
    error window is the last ``N`` rows of the lifted plant.

    Parameters
    ----------
    model : ScenarioModel
        The built scenario.
    u : array_like
        The input over the law's input window (input unit; time-major for several
        channels).

    Returns
    -------
    ndarray
        The output on the error window (``N`` samples per output channel, output unit).

    Raises
    ------
    DimensionError
        When ``u`` does not have the input window's length.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import build_model
    >>> model = build_model(parse_generic({
    ...     "plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 50, "dt": 0.01}}))
    >>> from liftedilc.scenario.jobs import error_window
    >>> error_window(model, [1.0] * 50)[:3]             # step response 1, 1.5, 1.75
    array([1.  , 1.5 , 1.75])
    """
    y = np.asarray(model.G @ np.asarray(u, float)).ravel()
    # The reference has N samples per output channel (N p for a p-output plant).
    return y[y.size - model.reference.size:]


def nominal_trials(model: ScenarioModel, trials: int) -> tuple[np.ndarray, np.ndarray]:
    """``(||e_k||, ||u_k||)`` for ``k = 0..trials`` on the design model (``u_0 = 0``).

    Parameters
    ----------
    model : ScenarioModel
        The built scenario (its law learns on its lifted map, no noise).
    trials : int
        Learning trials after trial 0.

    Returns
    -------
    e_norms, u_norms : ndarray, shape (trials + 1,)
        2-norms of the error (output unit) and of the input (input unit) per trial.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import build_model
    >>> model = build_model(parse_generic({
    ...     "plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 50, "dt": 0.01}}))
    >>> from liftedilc.scenario.jobs import nominal_trials
    >>> en, un = nominal_trials(model, 3)
    >>> en.round(4).tolist()                           # ||e_0|| = sqrt(50) for a unit step
    [7.0711, 0.5774, 0.2722, 0.1571]
    """
    u = np.zeros(as_operator(model.G).shape[1])     # n_in samples x m input channels
    en, un = [], []
    for _ in range(trials + 1):
        e = model.reference - error_window(model, u)
        en.append(float(np.linalg.norm(e)))
        un.append(float(np.linalg.norm(u)))
        u = np.asarray(model.law.update(u, e), float)
    return np.asarray(en), np.asarray(un)


def _report(model: ScenarioModel, cert: Certificate, check, why: str,
            mode: dict | None = None) -> Report:
    sc = model.scenario
    out_u, in_u = sc.units[1], sc.units[0]
    rep = Report(f"liftedilc certificate report: {sc.name}")
    space = ("error space, e_k+1 = T e_k" if model.space == "error"
             else "input space, u_k+1 - u_inf = T (u_k - u_inf)")
    rep.text(f"Scenario file: {sc.source}. Law: {model.law.name}; trial map in the {space}; "
             f"N = {sc.N} samples at dt = {sc.dt:g} s; shift {model.shift} samples.")
    css = "verdict-ok" if cert.monotonic else "verdict-bad"
    rep.text(f"Verdict: {cert.verdict} ({cert.reason}).", css_class=css)
    rep.preformatted(cert.summary())
    if check is not None:
        rep.text(("Frequency check holds" if check.holds else "Frequency check FAILS")
                 + f": sup_w |Q|(|1 - G L| + ...) <= {_bound(check.upper)} over "
                 f"{len(check.members)} member(s)"
                 + ("" if check.frf is None else
                    f"; at the {check.frf['points']} measured FRF frequencies (no claim "
                    f"between them) max = {check.frf['max']:.6g}"),
                 css_class="verdict-ok" if check.holds else "verdict-bad")
        box = box_summary(sc, check)
        if box is not None:
            rep.text(f"The check is {box['claim']}; the limiting member is "
                     f"{box['limiting_member']} near w = {box['omega_peak']:.4g} rad/sample.",
                     css_class="verdict-ok" if check.holds else "verdict-bad")
    else:
        rep.text(f"No frequency check: {why}.")
    if mode is not None:
        mode_report(rep, mode)
    mimo = model.reference.size > sc.N
    # A MIMO report draws its frequency axis in Hz (the SISO report keeps rad/sample).
    add_certificate_figures(rep, model.T, cert, dt=sc.dt if mimo else None)
    from liftedilc.scenario.noreset import back_to_back_norms
    from liftedilc.scenario.noreset_keys import noreset_options

    opts = noreset_options(sc.raw, sc.source)
    if not opts.reset:
        # The declared machine does not reset: its trials are back to back (the state
        # carried over); trials from rest would show another machine. No ||T||^k envelope:
        # nothing proven bounds ||e_k|| by ||e_0|| there.
        en, start = back_to_back_norms(model, opts, sc.trials)
        rep.figure("error_norms", plots.plot_error_norms(
            {"design model, back to back": en}, title=f"{sc.name}: trials back to back",
            ylabel=f"||e_k||_2 [{out_u}]"),
            f"Error norm per trial on the design model, trials back to back (no reset: the "
            f"loop's state carried over; {start}; u_0 = 0, input in {in_u}). The reset "
            "map's ||T||_2^k envelope does not hold back to back and is not drawn.")
    else:
        en, un = nominal_trials(model, sc.trials)
        bound = None
        if model.space == "error" and np.isfinite(cert.upper):
            bound = {"||T||^k ||e_0||": en[0] * cert.upper ** np.arange(en.size)}
        rep.figure("error_norms", plots.plot_error_norms(
            {"design model": en}, bounds=bound, title=f"{sc.name}: nominal trials",
            ylabel=f"||e_k||_2 [{out_u}]"),
            f"Error norm per trial on the design model (u_0 = 0, input in {in_u}).")
    if mimo:
        _channel_figure(rep, model, sc.trials, model.reference.size // sc.N)
    add_scenario_table(rep, sc.raw, sc.units)
    return rep


def _channel_figure(rep: Report, model: ScenarioModel, trials: int, p: int) -> None:
    """Reference and first / last trial's error per output channel (a MIMO plant)."""
    sc = model.scenario
    u = np.zeros(as_operator(model.G).shape[1])
    e0 = e = model.reference - error_window(model, u)
    for _ in range(trials):
        u = np.asarray(model.law.update(u, e), float)
        e = model.reference - error_window(model, u)
    rep.figure("channels", plots.plot_channels(
        {"reference r": model.reference, "error e_0": e0, f"error e_{trials}": e},
        dt=sc.dt, channels=p, t0=model.shift * sc.dt, title=f"{sc.name}: per output channel",
        ylabel=f"[{sc.units[1]}]"),
        f"Reference and error per output channel on the design model (trial 0 and trial "
        f"{trials}; the error window starts {model.shift} sample(s) after the input).")


def open_loop_warning(model: ScenarioModel) -> str | None:
    """A warning when the map the ILC acts on is not stable and there is no ``[loop]``.

    ILC needs a stable map (a stabilized plant): on an unstable one the trial response
    grows like ``rho^N`` and any certificate is of a map that no machine can run.

    Parameters
    ----------
    model : ScenarioModel
        The built scenario.

    Returns
    -------
    str or None
        The warning naming the largest discrete pole, or ``None`` (stable, a ``[loop]``
        given, or a measured impulse response).

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import build_model
    >>> from liftedilc.scenario.jobs import open_loop_warning
    >>> model = build_model(parse_generic({
    ...     "plant": {"num": [1.0], "den": [1.0, -2.0], "dt": 0.01},
    ...     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 20, "dt": 0.01}}))
    >>> print(open_loop_warning(model))
    <dict>: the plant is not stable (discrete pole 2, |z| = 2: s = 69.31+0j 1/s) and ...
    """
    sc, disc = model.scenario, model.discrete
    if sc.loop is not None or disc is None or not getattr(disc, "nstates", 0):
        return None
    poles = np.linalg.eigvals(np.atleast_2d(np.asarray(disc.A, float)))
    worst = poles[int(np.argmax(np.abs(poles)))]
    if abs(worst) < 1.0:
        return None
    s = np.log(complex(worst)) / sc.dt if worst != 0 else complex("-inf")
    return (f"{sc.source}: the plant is not stable (discrete pole {worst:.6g}, |z| = "
            f"{abs(worst):.6g}: s = {s.real:.4g}{s.imag:+.4g}j 1/s) and the scenario has no "
            "[loop]: ILC needs a stabilized plant; add the feedback controller as [loop] "
            "(the certificate is of the open-loop map, which no machine runs)")


def certify_generic_file(path: str | os.PathLike, out: str | os.PathLike, *,
                         force: bool = False,
                         progress: Callable[[str], None] = silent) -> list[Path]:
    """``liftedilc certify SCENARIO.toml --out DIR`` for a generic scenario.

    Writes ``certificate.json``, ``certificate-delay-D.json`` (MIMO ``[uncertainty]
    delay``), ``robust-check.json`` (when there is something to check), the no-reset
    files, ``report.html`` and its figures, all at once. A plant that is not stable
    without a ``[loop]`` is certified with a warning on stderr and in the report.

    Parameters
    ----------
    path : path
        The generic scenario file (TOML).
    out : path
        The output folder.
    force : bool
        Replace the files of an earlier run.
    progress : callable
        Called with one message per step (default: silent).

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ScenarioError
        For a malformed scenario or data file (nothing is written).
    OutputExistsError
        When ``out`` holds ``report.html`` or ``certificate.json`` and ``force`` is False.
    OutputFolderError
        When ``out`` cannot be written.

    Examples
    --------
    A real run writes the folder (about a second: four figures); here the refusal that
    comes before any computation:

    >>> import pathlib, tempfile
    >>> from liftedilc.scenario.jobs import certify_generic_file
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "lag.toml").write_text('''
    ... [plant]
    ... num = [1.0]
    ... den = [1.0, -0.5]
    ... dt = 0.01
    ... [law]
    ... type = "p"
    ... kp = 0.5
    ... [trial]
    ... N = 50
    ... dt = 0.01
    ... ''')
    >>> (d / "out").mkdir(); _ = (d / "out" / "report.html").write_text("an earlier run")
    >>> certify_generic_file(d / "lag.toml", d / "out")
    Traceback (most recent call last):
    ...
    liftedilc.errors.OutputExistsError: ... already holds report.html; nothing was written...
    """
    progress(f"reading {path}")
    sc = load_generic(path)
    refuse_existing(out, list(CERTIFY_OUTPUTS), force)
    progress(f"lifting the plant and building the {sc.law['type']} law (N = {sc.N})")
    model = build_model(sc)
    warning = open_loop_warning(model)
    if warning:
        print(f"liftedilc: warning: {warning}", file=sys.stderr)
    progress("certifying the trial map")
    cert = certify_model(model)
    check, why = frequency_check(model)
    if "mode" in sc.uncertainty:
        progress("proving the flexible mode over its band ([uncertainty] mode)")
    mode = mode_section(model)
    files = {"certificate.json": cert.to_json() + "\n"}
    delays = delay_certificates(model)
    for d, c in delays.items():
        files[f"certificate-delay-{d}.json"] = c.to_json() + "\n"
    if check is not None:
        # A claim: the check, the scenario that regenerates it, the certificate's hash.
        files["robust-check.json"] = scenario_check_claim(sc, check, cert, mode)
    from liftedilc.scenario.noreset import noreset_outputs

    noreset_lines, noreset_files = noreset_outputs(model, progress)
    files.update(noreset_files)
    progress(f"writing {out}")
    rep = _report(model, cert, check, why, mode)
    if warning:
        rep.message(warning, "warning")
    for line in noreset_lines:
        rep.text(line)
    for d, c in delays.items():
        rep.text(f"With {d} extra sample(s) of input delay (certificate-delay-{d}.json): "
                 f"{c.verdict} ({c.reason}).",
                 css_class="verdict-ok" if c.monotonic else "verdict-bad")
    return rep.write(out, force=force, extra_files=files)


__all__ = ["CERTIFY_OUTPUTS", "certify_generic_file", "open_loop_warning", "error_window",
           "nominal_trials"]
