"""``liftedilc synthesize``: a certified FIR learning filter for the bearing's closed loop.

:func:`synthesize_scenario_file` designs the filter on a plant set (the nominal controller
on perturbed bearings, from :meth:`~liftedilc.apps.amb.presets.Scenario.plant_variant`),
certifies it at the scenario's ``certify_N``, compares it with norm-optimal ILC and the
paper's PI law (:func:`compare_laws`), optionally synthesizes a compensation gain
(:func:`compensation_comparison`) and writes the filter, its certificates and a report.
Issued certificates are never changed: the synthesis notes go into new certificates.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import pickle
from collections.abc import Callable
from pathlib import Path

import numpy as np

from liftedilc.apps.amb.presets import PAPER_P, PAPER_Q, Scenario
from liftedilc.apps.amb.scenariofile import ScenarioFile, SynthesisOptions, load_scenario
from liftedilc.certification import certify, norm_dense
from liftedilc.errors import InvalidChoiceError, LiftedILCError, ScenarioError
from liftedilc.operators import Toeplitz, to_dense
from liftedilc.reporting import plots
from liftedilc.reporting.html import Report
from liftedilc.reporting.jobs import proven_text, refuse_existing, silent
from liftedilc.simulate import simulate_lifted

#: Files every synthesis writes (refused up front when they exist).
SYNTHESIS_OUTPUTS = ("report.html", "certificate.json", "filter.json")


def closed_loop_plants(sc: Scenario, opts: SynthesisOptions) -> tuple[list, list, list[str]]:
    """Design and check plant sets: the nominal controller on perturbed bearings.

    Design: the nominal plant and the corners of the (mass, resistance) box; check: a 5 x 5
    grid of the box (corners are no guarantee for the interior, nor the reverse).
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
    law = current_iteration_law(P, Q, sc.N, sc.dt, method="tustin")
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


def compensation_comparison(sc: Scenario, n_taps: int = 16, grid: int = 2048, *,
                            progress: Callable[[str], None] = silent) -> dict:
    """Synthesize a causal FIR compensation gain and compare it with the filtered ``T_f``.

    The disturbance reaches ``y`` through ``Y_d + Y_w T_f F``: the closed loop's direct path
    ``Y_d`` (force to displacement), the compensation input path ``Y_w`` (voltage added after
    the controller) and the estimate ``d_hat = F d``. ``F`` does not depend on ``T_f``
    because the ESO is fed the applied voltage, so its estimation error sees the disturbance
    only. ``T_f`` must be causal (it acts within the trial). Both maps are scaled by
    ``1 / max|Y_d|`` before the SOCP (the taps do not change; the solver sees O(1) data).
    The result is checked by running 30 composite trials with each gain (lifted, r = 0).
    """
    import control as ct

    from liftedilc.synthesis import synthesize_compensation_gain
    from liftedilc.trialmap import compensation_gain

    _require_loop(sc, "compensation_comparison", observer=True)
    s = sc.inner_loop().system
    w = np.linspace(np.pi / grid, np.pi, grid)

    def fr(sys):
        return np.asarray(ct.frequency_response(sys, w / sc.dt).complex).reshape(-1)

    Yd, Yw, Vd = fr(s[0, 2]), fr(s[0, 1]), fr(s[1, 2])
    eso = sc.observer.system()
    F = fr(eso[0, 0]) * Vd + fr(eso[0, 1]) * Yd
    scale = 1.0 / float(np.max(np.abs(Yd)))
    progress(f"compensation gain: {n_taps} causal taps on {grid} frequencies (SOCP)")
    design = synthesize_compensation_gain(scale * Yd, scale * Yw, F, causal_taps=n_taps, omega=w,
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


# -- the job, step by step -------------------------------------------------------------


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


def _design(sf: ScenarioFile, progress):
    """The SOCP design on the plant set; refuses a causal-only design that cannot converge."""
    from liftedilc.synthesis import synthesize_learning_filter

    sc, opts = sf.scenario, sf.synthesis
    progress("plant set: nominal controller on the perturbed bearings")
    design_plants, check_plants, labels = closed_loop_plants(sc, opts)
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
    return design, check_plants, labels


def _certify(design, check_plants: list, opts: SynthesisOptions, progress):
    from liftedilc.synthesis import certify_design

    progress(f"certifying the design at N = {opts.certify_N} on the design plants")
    dcert = certify_design(design, opts.certify_N)
    ccert = None
    if check_plants:
        progress(f"certifying the design at N = {opts.certify_N} on {len(check_plants)} "
                 "check plants")
        ccert = certify_design(design, opts.certify_N, plants=check_plants)
    return dcert, ccert


def _add_design(report: Report, design, opts: SynthesisOptions, labels: list[str]) -> None:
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
        # An inaccurate solve whose numbers were recomputed from the taps is a note: the
        # figures above are ours, not the solver's.
        checked = "optimal_inaccurate" in msg and "recomputed" in msg
        report.message(msg, "note" if checked else "warning")
    _add_fragility(report, design)


def _add_fragility(report: Report, design) -> None:
    """Margins of the design on its nominal plant, and a warning in words when it is fragile.

    A contraction at every frequency of a nominal plant set proves nothing about a machine
    with one sample more delay or an amplifier pole (docs/theory/robust-ilc.md).
    """
    from liftedilc.robust import compute_margins

    try:
        m = compute_margins(design.systems[0], 1.0, (design.taps, design.lead),
                            max_delay=4)
    except LiftedILCError as exc:
        report.message(f"margins not computed: {exc}", "note")
        return
    gm = m.get("gain_margin")
    gm_text = "none" if gm is None else f"[{gm[0]:.3g}, {gm[1]:.4g}]"
    report.table(["margin (nominal plant, rigorous)", "value"], [
        ["delay margin [samples]", str(m["delay_margin"])],
        ["gain margin (plant gain interval)", gm_text],
        ["robust margin 1 - sup|1 - G L|", f"{m['robust_margin']:.4g}"]])
    if m["delay_margin"] < 1:
        report.message(
            "Fragile design: one sample of unmodelled delay (or any lag of that size) "
            "already breaks monotonic convergence, and max|L| = "
            f"{float(np.max(np.abs(design.taps))):.3g} inverts the plant where it has almost "
            "no gain (sensor noise is amplified accordingly). Use a robust Q-filtered design "
            "(liftedilc.apps.amb.design_robust_bearing, docs/theory/robust-ilc.md).",
            "warning")


def _worst_index(dcert) -> int:
    """Index of the design plant with the largest certified upper bound (the first of ties)."""
    uppers = [c.upper for c in dcert.per_plant]
    return uppers.index(max(uppers))


def _add_certificates(report: Report, sc: Scenario, design, dcert, ccert,
                      opts: SynthesisOptions, labels: list[str]) -> None:
    from liftedilc.synthesis import design_trial_map

    report.heading(f"Certificates at N = {opts.certify_N}")
    rows = []
    for what, dc in (("design plants", dcert), ("check plants", ccert)):
        if dc is None:
            continue
        for i, c in enumerate(dc.per_plant):
            label = labels[i] if what == "design plants" else check_labels(opts)[i]
            rows.append([what, label, c.verdict, f"{c.lower:.9g}", f"{c.upper:.9g}"])
    report.table(["set", "plant", "verdict", "lower bound ||T||_2", "upper bound ||T||_2"],
                 rows)
    worst = dcert.per_plant[_worst_index(dcert)]
    report.summary(proven_text(worst))
    report.preformatted(worst.summary())
    T_nom = design_trial_map(design, min(opts.certify_N, 4096))
    report.figure("frequency_response", plots.plot_frequency_response(T_nom, certificate=worst,
                                                                      dt=sc.dt),
                  "|1 - G L| of the synthesized filter on the nominal plant, against 1.")
    report.figure("bode", plots.plot_bode({"L (causal part z^-lead L)": design.taps},
                                          dt=sc.dt, units="m/m"),
                  "The synthesized learning filter (its causal part; the lead is realized by "
                  "pre-actuation).")


def _add_comparison(report: Report, sc: Scenario, comparison: dict) -> None:
    report.heading(f"Comparison on {sc.name} (N = {sc.N}, harmonic reference, no disturbance)")
    report.table(["law", "verdict", "||T||_2 upper", "||e_30||/||e_0||", "noise gain ||L||_2"],
                 [[n, v["certificate"].verdict, f"{v['certificate'].upper:.6g}",
                   f"{v['norms'][-1] / v['norms'][0]:.3e}", f"{v['noise_gain']:.4g}"]
                  for n, v in comparison.items()])
    report.figure("comparison_error_norms",
                  plots.plot_error_norms({n: v["norms"] for n, v in comparison.items()},
                                         title="||e_k||_2 per trial, three learning laws",
                                         unit="m"),
                  "Error norm per trial of the three learning laws from the same initial "
                  "error.")


def _add_compensation(report: Report, sc: Scenario, comp: dict) -> None:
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


def _synthesis_notes(design, opts: SynthesisOptions) -> list[str]:
    s = design.solver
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
    return notes


def _synthesis_files(design, dcert, ccert, opts: SynthesisOptions, labels: list[str],
                     comp: dict | None) -> dict:
    """The filter (JSON, pickle), per-plant certificates with notes, the worst as
    ``certificate.json``."""
    filter_json = json.dumps({
        **design.to_dict(),
        "convention": "taps[j] = l_(j - lead); L(z) = z^lead * causal_part(z); with the "
                      "pre-actuated window the input starts lead samples before the error",
        "certificate": {"N": opts.certify_N, "verdict": dcert.verdict,
                        "upper": float(dcert.upper), "lower": float(dcert.lower)},
    }, indent=1)
    files = {}
    if comp is not None:
        files["compensation.json"] = json.dumps(comp["design"].to_dict(), indent=1)
    notes = _synthesis_notes(design, opts)
    # Issued certificates are immutable: the notes go into new ones (Certificate.with_notes).
    noted = [c.with_notes(*notes, f"design plant {i}: {labels[i]}")
             for i, c in enumerate(dcert.per_plant)]
    for i, c in enumerate(noted):
        files[f"certificate-design-{i}.json"] = c.to_json()
    for i, c in enumerate(ccert.per_plant if ccert is not None else ()):
        c = c.with_notes(*notes, f"check plant {check_labels(opts)[i]} of the denser set")
        files[f"certificate-check-{i}.json"] = c.to_json()
    files.update({"filter.json": filter_json, "filter.pkl": pickle.dumps(design.filter),
                  "certificate.json": noted[_worst_index(dcert)].to_json()})
    return files


def synthesize_scenario_file(path, out, *, force: bool = False,
                             progress: Callable[[str], None] = silent) -> list[Path]:
    """``liftedilc synthesize SCENARIO.toml --out DIR``: filter, certificate and report.

    Raises
    ------
    ScenarioError
        For a scenario without inner feedback, or when no causal filter can converge
        monotonically (``lead = 0``); nothing is written.
    OutputExistsError
        When ``out`` holds a planned output and ``force`` is False (checked before the
        design and again before writing).
    """
    sf = _read(path, out, force, progress)
    sc, opts = sf.scenario, sf.synthesis
    design, check_plants, labels = _design(sf, progress)
    refuse_existing(out, SYNTHESIS_OUTPUTS, force)
    dcert, ccert = _certify(design, check_plants, opts, progress)
    comparison = compare_laws(sc, design, progress=progress)
    comp = (compensation_comparison(sc, opts.compensation_taps, opts.grid, progress=progress)
            if opts.compensation_taps else None)

    report = Report(f"liftedilc synthesis report: {sf.name}")
    report.text(f"Scenario file: {sf.source}. Learning filter for ILC on the setpoint of the "
                f"stabilized loop ({sc.description}).")
    _add_design(report, design, opts, labels)
    _add_certificates(report, sc, design, dcert, ccert, opts, labels)
    _add_comparison(report, sc, comparison)
    if comp is not None:
        _add_compensation(report, sc, comp)
    files = _synthesis_files(design, dcert, ccert, opts, labels, comp)
    progress(f"writing {out}")
    return report.write(out, force=force, extra_files=files)


__all__ = ["SYNTHESIS_OUTPUTS", "closed_loop_plants", "compare_laws", "compensation_comparison",
           "synthesize_scenario_file"]
