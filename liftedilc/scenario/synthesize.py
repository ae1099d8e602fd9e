"""``liftedilc synthesize`` on a generic scenario: a robust Q-filtered law, certified.

The map the filter is designed for is the one ``liftedilc certify`` lifts
(:mod:`liftedilc.scenario.build`): the plant, or the closed loop from the setpoint to the
output when the scenario has a ``[loop]``. It must be stable (the synthesis works on its
frequency response). :func:`liftedilc.synthesis.robust_design.synthesize_robust_filter`
chooses Q and L together over the scenario's ``[uncertainty]`` and a measured FRF (every
measured point with its radius is a constraint, and its check holds at the measured points
only), with notches in Q where the model is not trusted (``[synthesis] auto_notch``,
``notch_bands_hz``); the designed law's lifted input map ``T_u`` at the scenario's ``N`` is
then certified by :func:`liftedilc.certify` -- on the model: an FRF gives no lifted map.
The ``[synthesis]`` keys and their defaults are
documented in ``docs/command-line.md``. Written: ``filter.json``, ``certificate.json``,
``robust-check.json`` (claim files bound by hashes: :mod:`liftedilc.scenario.claims`),
``report.html`` with the trade-off figure.

A MIMO scenario (:mod:`liftedilc.scenario.mimo`) goes to :func:`synthesize_mimo_file`
instead: the ``sigma_max`` FIR synthesis of :mod:`liftedilc.synthesis.mimo` (no Q-filter),
certified on the block trial map.
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from liftedilc.errors import (
    DesignCheckError,
    DimensionError,
    InaccurateSolutionWarning,
    LiftedILCError,
    ScenarioError,
)
from liftedilc.jsonio import roundtrip
from liftedilc.laws import input_length
from liftedilc.lifting import lift
from liftedilc.reporting import plots
from liftedilc.reporting.html import Report
from liftedilc.reporting.jobs import _bound, add_certificate_figures, refuse_existing, silent
from liftedilc.scenario.build import (
    ScenarioModel,
    certify_model,
    discrete_map,
    reference,
    system,
    uncertainty_models,
)
from liftedilc.scenario.claims import mimo_synthesis_claims, synthesis_claims
from liftedilc.scenario.mimo import is_mimo
from liftedilc.scenario.modeproof import mode_report
from liftedilc.scenario.schema import GenericScenario, load_generic
from liftedilc.scenario.tables import add_scenario_table

#: Files every generic synthesis writes (refused up front when they exist).
SYNTHESIZE_OUTPUTS = ("report.html", "certificate.json", "filter.json", "robust-check.json")

#: Default bound on ``|L|``: this many times the inverse of the map's largest gain in the
#: band (room to learn there, no inversion where the gain is tiny).
MAX_GAIN_FACTOR = 10.0


def synthesis_settings(sc: GenericScenario, discrete) -> dict:
    """The ``[synthesis]`` settings with the defaults filled in (``docs/command-line.md``).

    Defaults: ``causal_taps = 8``; ``lead`` and ``q_order`` from ``[law]`` (else 1 and 2);
    ``q_cutoffs_hz = (5, 10, 20) / (N dt)``; ``band_hz = [1, 5] / (N dt)``; ``max_gain``
    :data:`MAX_GAIN_FACTOR` over the largest ``|G|`` on the band. Cutoffs and band are
    kept below the Nyquist frequency.

    Parameters
    ----------
    sc : GenericScenario
        The scenario (its ``[synthesis]``, ``[law]``, ``N`` and ``dt``).
    discrete : control.LTI
        The discrete map the filter is designed for (for the default ``max_gain``).

    Returns
    -------
    dict
        ``causal_taps``, ``lead``, ``q_order``, ``q_cutoffs_hz`` [Hz], ``band_hz`` [Hz],
        ``max_gain`` (input unit / error unit) and the other settings of the synthesis.

    Raises
    ------
    ScenarioError
        When the trial is too short for any default Q cutoff below the Nyquist frequency
        (give ``[synthesis] q_cutoffs_hz``).

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.synthesize import synthesis_settings
    >>> import control as ct
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, 1.0]},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 100, "dt": 0.01}})
    >>> s = synthesis_settings(sc, ct.c2d(ct.tf([1.0], [1.0, 1.0]), 0.01))
    >>> s["q_cutoffs_hz"], s["band_hz"], s["lead"]
    ([5.0, 10.0, 20.0], [1.0, 5.0], 1)
    """
    given, law, T = sc.synthesis, sc.law, sc.N * sc.dt
    nyq = 0.5 / sc.dt
    out = {"causal_taps": given.get("causal_taps", 8),
           "lead": given.get("lead", law.get("lead", 1)),
           "q_order": given.get("q_order", law.get("q_order", 2)),
           "q_cutoffs_hz": given.get("q_cutoffs_hz",
                                     [f / T for f in (5.0, 10.0, 20.0) if f / T < nyq]),
           "band_hz": given.get("band_hz", [1.0 / T, min(5.0 / T, 0.5 * nyq)])}
    if not out["q_cutoffs_hz"]:
        raise ScenarioError(f"{sc.source}: the trial is too short for the default Q-filter "
                            "cutoffs; give [synthesis] q_cutoffs_hz")
    # Notches where the model is not trusted: on by default for a scenario (the library's
    # default is off, so that existing designs do not change under it).
    out["auto_notch"] = given.get("auto_notch", True)
    for key in ("notch_bands_hz", "notch_depth"):
        if key in given:
            out[key] = given[key]
    if "max_gain" in given:
        out["max_gain"] = given["max_gain"]
    else:
        f = np.linspace(out["band_hz"][0], out["band_hz"][1], 64)
        g = np.abs(np.asarray(discrete(np.exp(2j * np.pi * f * sc.dt))).ravel())
        out["max_gain"] = MAX_GAIN_FACTOR / float(g.max())
    return out


@contextmanager
def _scenario_errors(sc: GenericScenario, what: str):
    """Any library error inside as one :class:`ScenarioError` naming the file and ``what``."""
    try:
        yield
    except (ScenarioError, DimensionError):
        raise
    except (LiftedILCError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise ScenarioError(f"{sc.source}: {what}: {' '.join(str(exc).split())}") from exc


def _stable_map(sc: GenericScenario):
    """The discrete map of :func:`~liftedilc.scenario.build.discrete_map`, refused unless
    stable (the synthesis works on its frequency response)."""
    with _scenario_errors(sc, "the map cannot be built"):
        disc = discrete_map(sc)
    rho = float(np.abs(np.linalg.eigvals(np.atleast_2d(disc.A))).max()) if disc.nstates else 0
    if not rho < 1:
        raise ScenarioError(f"{sc.source}: synthesize needs a stable map (spectral radius "
                            f"{rho:.6g} >= 1); add a stabilizing [loop]")
    return disc


def _design(sc: GenericScenario, progress):
    """``(discrete map, settings, RobustDesign)``."""
    from liftedilc.synthesis.robust_design import synthesize_robust_filter

    if sc.impulse is not None:
        raise ScenarioError(f"{sc.source}: synthesize needs a model plant (num/den, zeros/"
                            "poles/gain or A/B/C/D), not a measured impulse response")
    disc = _stable_map(sc)
    with _scenario_errors(sc, "the map cannot be built"):
        # Only the scenario is read from the model here (the file's own [law] is replaced).
        unc = uncertainty_models(SimpleNamespace(scenario=sc))
    settings = synthesis_settings(sc, disc)
    progress(f"synthesizing Q and L over {len(settings['q_cutoffs_hz'])} candidate cutoffs")
    try:
        design = synthesize_robust_filter(disc, dt=sc.dt, uncertainty=unc,
                                          **settings)
    except DesignCheckError:
        raise                  # no design meets the stated set: its own exit status (3)
    except (LiftedILCError, ValueError, ArithmeticError) as exc:
        raise ScenarioError(f"{sc.source}: synthesis: {' '.join(str(exc).split())}") from exc
    return disc, settings, design


def _mode_proof(sc: GenericScenario, design, progress) -> dict:
    """The ``[uncertainty] mode`` proof of one design (the ``mode`` section)."""
    from liftedilc.scenario.build import mode_systems
    from liftedilc.scenario.claims import law_filters, law_section
    from liftedilc.scenario.modeproof import mode_proof, mode_summary

    progress(f"proving the {design.q_cutoff_hz:g} Hz design over the flexible mode's band "
             "([uncertainty] mode)")
    Q, L = law_filters(law_section(design, sc.N))
    return mode_summary(sc, mode_proof(sc, Q, L, *mode_systems(sc)))


def _mode_design(sc: GenericScenario, disc, settings: dict, design, progress):
    """``(settings, design, mode)``: the design proven over ``[uncertainty] mode``.

    The synthesis sees the band through sampled modes (exact members,
    :func:`~liftedilc.scenario.modeproof.mode_members`); the chosen design is then proven
    over every mode of it. When it is not, the lower feasible candidate cutoffs are
    synthesized again one by one (highest first) and the first proven one is shipped, with
    a note saying so; when none is, the design is refused (exit 3, the limiting mode cell
    and frequency of the chosen design named). Without a mode: ``mode`` is ``None``.
    """
    from liftedilc.synthesis.robust_design import synthesize_robust_filter

    if "mode" not in sc.uncertainty:
        return settings, design, None
    first = mode = _mode_proof(sc, design, progress)
    lower = sorted((p.cutoff_hz for p in design.tradeoff
                    if p.feasible and p.cutoff_hz < design.q_cutoff_hz), reverse=True)
    chosen, unc, tried = design, None, [(design.q_cutoff_hz, first["upper"])]
    while not mode["holds"] and lower:
        cutoff = lower.pop(0)
        unc = unc or uncertainty_models(SimpleNamespace(scenario=sc))
        trial = {**settings, "q_cutoffs_hz": [cutoff]}
        try:
            again = synthesize_robust_filter(disc, dt=sc.dt, uncertainty=unc, **trial)
        except DesignCheckError:
            continue
        mode = _mode_proof(sc, again, progress)
        tried.append((cutoff, mode["upper"]))
        if mode["holds"]:
            note = (f"the {chosen.q_cutoff_hz:g} Hz design was not proven over the flexible "
                    f"mode's band (bound {first['upper']:.6g}); the {cutoff:g} Hz candidate "
                    "was synthesized again alone and is proven")
            settings, design = trial, dataclasses.replace(again, notes=(*again.notes, note))
    if not mode["holds"]:
        raise DesignCheckError(f"{sc.source}: the chosen design (Q cutoff "
                               f"{chosen.q_cutoff_hz:g} Hz, {chosen.taps.size} taps) is "
                               f"{first['claim']}; no lower candidate cutoff is proven either "
                               "(mode bound per cutoff: " + ", ".join(
                                   f"{c:g} Hz {u:.6g}" for c, u in tried)
                               + "): no design meets the stated set")
    return settings, design, mode


def _model(sc: GenericScenario, disc, design) -> ScenarioModel:
    """The designed law on the scenario's trial, with its lifted trial map."""
    law = design.law(sc.N)
    G = lift(disc, input_length(law), shift=sc.shift)
    maps = law.trial_maps(G)
    space = "error" if maps.incremental and maps.error is not None else "input"
    shift = int(G.shift)
    notes = (f"synthesized law: Q cutoff {design.q_cutoff_hz:g} Hz, {design.taps.size} taps, "
             f"lead {design.lead}", f"plant lifted over {input_length(law)} samples, "
             f"shift {shift}", f"certified map: {space} space")
    return ScenarioModel(sc, G, disc, law, maps.error if space == "error" else maps.input,
                         space, shift, reference(sc, shift), notes)


def _report(model: ScenarioModel, design, settings: dict, cert) -> Report:
    from liftedilc.scenario.parambox import box_summary

    sc, check = model.scenario, design.check
    rep = Report(f"liftedilc synthesis report: {sc.name}")
    notches = "".join(f", notch at {f:.6g} Hz (width {w:.4g} Hz)"
                      for f, w in design.q_notches)
    rep.text(f"Scenario file: {sc.source}. Designed: zero-phase Butterworth Q (order "
             f"{design.q_order}, cutoff {design.q_cutoff_hz:g} Hz{notches}) and an FIR L of "
             f"{design.taps.size} taps (lead {design.lead}); N = {sc.N} samples at "
             f"dt = {sc.dt:g} s. The design is {design.limiting}.")
    for note in design.notes:
        rep.message(note, "note")
    if check.frf is not None:
        rep.message(f"The measured FRF is proven at its {check.frf['points']} measured "
                    f"frequencies only (largest value {check.frf['max']:.6g}): between them "
                    "nothing is known unless the radius is stated to cover it; the "
                    "certificate of T_u is on the model.", "note")
    rep.text(f"Certificate of T_u: {cert.verdict} ({cert.reason}).",
             css_class="verdict-ok" if cert.monotonic else "verdict-bad")
    rep.preformatted(cert.summary())
    rep.text(("Robust check holds" if check.holds else "Robust check FAILS")
             + f": sup_w |Q|(|1 - G L| + ...) <= {_bound(check.upper)}",
             css_class="verdict-ok" if check.holds else "verdict-bad")
    box = box_summary(sc, check)
    if box is not None:
        rep.text(f"The check is {box['claim']}; the limiting member is "
                 f"{box['limiting_member']} near w = {box['omega_peak']:.4g} rad/sample.")
    rep.table(["cutoff [Hz]", "robust", "upper bound", "band rate", "converged error",
               "reason"],
              [[p.cutoff_hz, "yes" if p.feasible else "no", p.robust_upper, p.band_rate,
                p.converged_error, p.reason] for p in design.tradeoff])
    rep.figure("tradeoff", design.plot(), "Learning bandwidth against converged error and "
               "convergence rate in the task band (per-frequency factors).")
    add_certificate_figures(rep, model.T, cert)
    add_scenario_table(rep, sc.raw, sc.units, settings)
    return rep


def synthesize_generic_file(path: str | os.PathLike, out: str | os.PathLike, *,
                            force: bool = False,
                            progress: Callable[[str], None] = silent) -> list[Path]:
    """``liftedilc synthesize SCENARIO.toml --out DIR`` for a generic scenario.

    A MIMO plant goes to :func:`synthesize_mimo_file`.

    Parameters
    ----------
    path : path
        The generic scenario file (TOML).
    out : path
        The output folder: ``filter.json``, ``certificate.json``, ``robust-check.json``,
        ``report.html`` and its figures.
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
        For a malformed scenario, an unstable map or a synthesis without a robust
        candidate (nothing is written).
    OutputExistsError
        When ``out`` holds one of :data:`SYNTHESIZE_OUTPUTS` and ``force`` is False.

    Examples
    --------
    A real run takes seconds (the convex synthesis, the certificate, the figures); here
    the refusal that comes before any computation:

    >>> import pathlib, tempfile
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
    ... N = 5
    ... dt = 0.01
    ... ''')
    >>> from liftedilc.scenario.synthesize import synthesize_generic_file
    >>> (d / "out").mkdir(); _ = (d / "out" / "filter.json").write_text("{}")
    >>> synthesize_generic_file(d / "lag.toml", d / "out")
    Traceback (most recent call last):
    ...
    liftedilc.errors.OutputExistsError: ... already holds filter.json; nothing was written...
    """
    progress(f"reading {path}")
    sc = load_generic(path)
    refuse_existing(out, list(SYNTHESIZE_OUTPUTS), force)
    if sc.plant is not None and is_mimo(system(sc.plant)):
        return synthesize_mimo_file(sc, out, force=force, progress=progress)
    disc, settings, design = _design(sc, progress)
    settings, design, mode = _mode_design(sc, disc, settings, design, progress)
    progress(f"certifying the designed law's trial map (N = {sc.N})")
    model = _model(sc, disc, design)
    cert = certify_model(model)
    # Each file a claim, bound to the others by hashes (liftedilc verify DIR).
    files = synthesis_claims(sc, design, settings, cert, mode)
    from liftedilc.scenario.noreset import noreset_outputs

    noreset_lines, noreset_files = noreset_outputs(model, progress)   # [trial] reset = false
    files.update(noreset_files)
    progress(f"writing {out}")
    rep = _report(model, design, settings, cert)
    if mode is not None:
        mode_report(rep, mode)
    for line in noreset_lines:
        rep.text(line)
    return rep.write(out, force=force, extra_files=files)


#: ``[synthesis]`` keys a MIMO scenario uses (the Q-filter keys are SISO only).
MIMO_SYNTHESIS_KEYS = ("causal_taps", "lead", "max_gain")


def _mimo_design(sc: GenericScenario, progress):
    """``(model map, settings, MIMOFilterDesign)`` for a MIMO scenario."""
    from liftedilc.synthesis.mimo import synthesize_mimo_filter

    extra = sorted(set(sc.synthesis) - set(MIMO_SYNTHESIS_KEYS))
    unc = sorted(set(sc.uncertainty) - {"delay"}) + (["frf"] if sc.frf is not None else [])
    if extra or unc:
        raise ScenarioError(f"{sc.source}: synthesize on a MIMO plant takes [synthesis] "
                            f"{', '.join(MIMO_SYNTHESIS_KEYS)} and [uncertainty] delay; got "
                            + ", ".join([f"[synthesis] {k}" for k in extra]
                                        + [f"[uncertainty] {k}" for k in unc]))
    disc = _stable_map(sc)
    settings = {"causal_taps": sc.synthesis.get("causal_taps", 8),
                "lead": sc.synthesis.get("lead", 0),
                "gain_bound": sc.synthesis.get("max_gain"),
                "delay": sc.uncertainty.get("delay") or None}
    progress(f"synthesizing a {disc.ninputs} x {disc.noutputs} FIR learning filter "
             f"({settings['causal_taps']} causal + {settings['lead']} lead matrix taps)")
    try:
        # An inaccurate solve whose objective was recomputed is a note of the report, not a
        # raw warning on the terminal.
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", InaccurateSolutionWarning)
            design = synthesize_mimo_filter(disc, settings["causal_taps"], settings["lead"],
                                            N=sc.N, gain_bound=settings["gain_bound"],
                                            delay=settings["delay"])
    except DesignCheckError as exc:
        # No design meets the stated set: its own exit status (3), as the SISO synthesis.
        raise DesignCheckError(f"{sc.source}: {' '.join(str(exc).split())}") from exc
    except (LiftedILCError, ValueError, ArithmeticError) as exc:
        raise ScenarioError(f"{sc.source}: synthesis: {' '.join(str(exc).split())}") from exc
    for w in caught:
        if not issubclass(w.category, InaccurateSolutionWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    settings["notes"] = sorted({str(w.message) for w in caught
                                if issubclass(w.category, InaccurateSolutionWarning)})
    return disc, settings, design


def synthesize_mimo_file(sc: GenericScenario, out, *, force: bool = False,
                         progress: Callable[[str], None] = silent) -> list[Path]:
    """``liftedilc synthesize`` on a MIMO scenario: the sigma_max synthesis, certified.

    :func:`liftedilc.synthesis.mimo.synthesize_mimo_filter` designs an ``m x p`` FIR
    learning filter minimizing ``sup_w sigma_max(I - G L)`` on the scenario's map (with
    ``[uncertainty] delay``: robust over those delays); the designed law's block trial map
    at ``N`` is certified by :func:`liftedilc.certify` like ``certify``'s. Written:
    ``filter.json``, ``certificate.json``, ``report.html``.

    Parameters
    ----------
    sc : GenericScenario
        A scenario with a MIMO plant (``[synthesis]`` keys: :data:`MIMO_SYNTHESIS_KEYS`).
    out : path
        The output folder.
    force : bool
        Replace the files of an earlier run.
    progress : callable
        Called with one message per step.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ScenarioError
        For a Q-filter ``[synthesis]`` key or an ``[uncertainty]`` other than ``delay``, a
        map that is not stable, or a synthesis that fails.
    OutputExistsError
        When ``out`` holds a file of the result and ``force`` is False.

    Examples
    --------
    >>> import tempfile
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.synthesize import synthesize_mimo_file
    >>> I2 = [[1.0, 0.0], [0.0, 1.0]]
    >>> sc = parse_generic({"plant": {"A": [[1.0, 0.0], [0.0, 0.5]], "B": I2, "C": I2,
    ...                               "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 5, "dt": 0.01}})
    >>> synthesize_mimo_file(sc, tempfile.mkdtemp())   # an integrator: not stable
    Traceback (most recent call last):
    ...
    liftedilc.errors.ScenarioError: <dict>: synthesize needs a stable map (spectral radius 1 >= ...
    """
    from liftedilc.scenario.jobs import _channel_figure, nominal_trials

    disc, settings, design = _mimo_design(sc, progress)
    law = design.law(sc.N, label="synthesized MIMO FIR")
    G = lift(disc, input_length(law), shift=sc.shift)
    maps = law.trial_maps(G)
    shift = int(G.shift)
    model = ScenarioModel(sc, G, disc, law, maps.error, "error", shift,
                          reference(sc, shift, disc.noutputs),
                          (f"synthesized {design.taps.shape[1]} x {design.taps.shape[2]} FIR "
                           f"law: {design.taps.shape[0]} matrix taps, lead {design.lead}",
                           f"plant lifted time-major over {input_length(law)} samples, "
                           f"shift {shift}", "certified map: error space (block)"))
    progress(f"certifying the designed law's block trial map (N = {sc.N})")
    cert = certify_model(model)
    record = {"taps": design.taps.tolist(), "lead": design.lead,
              "channels": list(design.channels), "objective_check_grid": design.objective,
              "objective_design_grid": design.design_objective,
              "sup_bound": design.sup_bound, "worst_omega": design.worst_omega,
              "gain_max": design.gain_max, "check_points": design.check_points,
              "members": list(design.members), "messages": list(design.messages),
              "solver": _jsonable(design.solver), "settings": settings}
    rep = Report(f"liftedilc synthesis report: {sc.name}")
    rep.text(f"Scenario file: {sc.source}. Designed: an FIR learning filter of "
             f"{design.taps.shape[0]} matrix taps ({design.taps.shape[1]} x "
             f"{design.taps.shape[2]}, lead {design.lead}) minimizing sup_w sigma_max(I - G L) "
             f"(check grid {design.objective:.6g}, rigorous bound {design.sup_bound:.6g}); "
             f"N = {sc.N} samples at dt = {sc.dt:g} s.")
    rep.text(f"Certificate of the block trial map: {cert.verdict} ({cert.reason}).",
             css_class="verdict-ok" if cert.monotonic else "verdict-bad")
    rep.preformatted(cert.summary())
    for msg in dict.fromkeys((*design.messages, *settings["notes"])):   # each note once
        rep.message(msg, "note")
    add_certificate_figures(rep, model.T, cert, dt=sc.dt)
    en, _ = nominal_trials(model, sc.trials)
    rep.figure("error_norms", plots.plot_error_norms(
        {"design model": en}, bounds={"||T||^k ||e_0||": en[0] * cert.upper ** np.arange(
            en.size)}, title=f"{sc.name}: nominal trials", ylabel=f"||e_k||_2 [{sc.units[1]}]"),
        "Error norm per trial on the design model with the synthesized filter (u_0 = 0).")
    _channel_figure(rep, model, sc.trials, disc.noutputs)
    add_scenario_table(rep, sc.raw, sc.units, settings)
    files = mimo_synthesis_claims(sc, design, record, cert)
    progress(f"writing {out}")
    return rep.write(out, force=force, extra_files=files)


def _jsonable(obj):
    """A solver record as JSON-ready data (its ``to_dict`` or its fields, else its text)."""
    if hasattr(obj, "to_dict"):
        return obj.to_dict()
    if dataclasses.is_dataclass(obj):
        return roundtrip(dataclasses.asdict(obj), default=str)
    return str(obj)


__all__ = ["SYNTHESIZE_OUTPUTS", "synthesis_settings", "synthesize_generic_file",
           "synthesize_mimo_file"]
