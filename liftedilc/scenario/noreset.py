"""Scenario files of machines that do not reset: ``[trial] reset`` and ``[disturbance]``.

Keys (``docs/command-line.md``; the theory in ``docs/theory/no-reset.md``)::

    [trial]
    reset = false            # default true: every trial from the same state

    [disturbance]
    type = "periodic"        # the one type
    amplitude = 0.1616       # in the disturbance input's unit (N for a force)
    rpm = 3000.0             # or frequency = 50.0 (Hz): the period of the machine
    phase = 0.0              # rad at the start of trial 0
    B = [[0.0], [0.611], [0.0]]   # optional, a state-space [plant]: the disturbance's
                                  # input column (default: it enters with the plant input)

With ``reset = false`` ``liftedilc certify`` also certifies the no-reset map (trials back
to back, the loop's state carried over: :func:`liftedilc.certification.noreset.
certify_noreset`) and writes ``noreset-certificate.json``; with a periodic disturbance it
computes the converged error with and without learning and warns
(:class:`~liftedilc.errors.NotTrialPeriodicWarning`) when the disturbance is not periodic
in the trial (a trial of ``input_length(law)`` samples). ``init``/``learn`` need nothing
more: the machine carries its own state from trial to trial, and the law's update is the
same; the run's prediction then rests on this certificate.
"""

from __future__ import annotations

import math
import warnings

import control as ct
import numpy as np

from liftedilc.certification.certificate import _decode, _encode
from liftedilc.certification.noreset import NoResetCertificate, certify_noreset
from liftedilc.certification.sections import has_sections
from liftedilc.errors import LiftedILCError, NotTrialPeriodicWarning, ScenarioError
from liftedilc.laws.base import input_length
from liftedilc.noreset import noreset_model, simulate_noreset
from liftedilc.periodic import check_trial_periodic, converged_error, feedback_steady_state
from liftedilc.scenario.noreset_keys import DISTURBANCE_KEYS, NoResetOptions, noreset_options

#: Largest trial whose matrix-free reset map is made dense for its certificates (maps
#: without structure: a structured Q-filtered map is certified matrix-free at any N).
NORESET_DENSE_MAX_N = 4000


def disturbance_loop(model, opts: NoResetOptions) -> ct.StateSpace:
    """The discrete loop with inputs ``[rho, d]`` and output ``y`` (``rho -> y`` is the map
    the law acts on; ``d`` enters with ``[disturbance] B`` or with the plant input).

    Parameters
    ----------
    model : ScenarioModel
        The built scenario (a SISO model plant, optionally a ``[loop]``).
    opts : NoResetOptions
        Its ``[trial] reset`` and ``[disturbance]`` (:func:`noreset_options`).

    Returns
    -------
    control.StateSpace
        Discrete, two inputs ``[rho, d]``, one output; the plant's and the controller's
        states (ZOH for a continuous plant, Tustin for a continuous controller).

    Raises
    ------
    ScenarioError
        For a measured impulse response (no state), a MIMO plant, or a ``B`` whose rows
        are not the plant's states.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import build_model
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5},
    ...                     "trial": {"N": 20, "dt": 0.01, "reset": False}})
    >>> model = build_model(sc)
    >>> from liftedilc.scenario.noreset import disturbance_loop, noreset_options
    >>> loop = disturbance_loop(model, noreset_options(sc.raw))
    >>> loop.ninputs, loop.noutputs, loop.nstates
    (2, 1, 1)
    """
    from liftedilc.loops import inner_loop
    from liftedilc.scenario.build import system

    sc = model.scenario
    if sc.plant is None:
        raise ScenarioError(f"{sc.source}: the no-reset model needs a model plant (not an "
                            "impulse response): its state is what the trials hand over")
    plant = ct.ss(system(sc.plant))
    if plant.ninputs != 1 or plant.noutputs != 1:
        raise ScenarioError(f"{sc.source}: the no-reset model is single-channel")
    Bd = np.asarray(plant.B, float) if opts.B is None else np.asarray(opts.B, float)
    if Bd.shape != (plant.nstates, 1):
        raise ScenarioError(f"{sc.source}: [disturbance] B has {Bd.shape[0]} rows, the plant "
                            f"has {plant.nstates} states")
    both = ct.ss(plant.A, np.hstack([np.asarray(plant.B, float), Bd]), plant.C,
                 np.zeros((1, 2)), plant.dt)
    pd = ct.c2d(both, sc.dt, "zoh") if both.dt == 0 else both
    pd = ct.ss(*(np.asarray(M, float) for M in (pd.A, pd.B, pd.C, pd.D)), sc.dt)
    if sc.loop is None:
        return pd
    # The loop certify lifts (inner_loop, inputs [rho, w, d]): rho and d to y.
    return inner_loop(pd, system(sc.loop), dt=sc.dt, check=False).system[0, [0, 2]]


def _dense_reset_map(m) -> np.ndarray | None:
    """The reset map as a dense array when it is matrix-free and small enough."""
    if isinstance(m.T, np.ndarray) or getattr(m.T, "is_toeplitz", False) \
            or has_sections(m.T) or m.d > NORESET_DENSE_MAX_N:
        # Toeplitz and structured Q-filtered maps are certified matrix-free (their
        # time-weighted versions too): no dense SVD.
        return None
    from liftedilc.laws._maps import linop
    return linop(m.T).matmat(np.eye(m.d))


def noreset_outputs(model, progress=lambda s: None) -> tuple[list[str], dict[str, str]]:
    """``(report lines, files)`` of the no-reset part of ``liftedilc certify`` (empty when
    the scenario resets and has no periodic disturbance).

    Parameters
    ----------
    model : ScenarioModel
        The built scenario.
    progress : callable
        Called with one message per step.

    Returns
    -------
    lines : list of str
        Report paragraphs: the no-reset verdict, the reset map's for comparison, and the
        converged error under the periodic disturbance.
    files : dict of str to str
        ``{"noreset-certificate.json": ...}``, or empty.

    Raises
    ------
    ScenarioError
        From :func:`disturbance_loop` or a malformed ``[disturbance]``.

    Warns
    -----
    NotTrialPeriodicWarning
        When the disturbance is not periodic in the trial.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import build_model
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5},
    ...                     "trial": {"N": 20, "dt": 0.01, "reset": False}})
    >>> model = build_model(sc)
    >>> from liftedilc.scenario.noreset import noreset_outputs
    >>> lines, files = noreset_outputs(model)
    >>> lines[0][:60], list(files)
    ('Model proven: no reset (trials of 20 samples back to back, t', ['noreset-certificate.json'])
    """
    sc = model.scenario
    opts = noreset_options(sc.raw, sc.source)
    if opts.reset and opts.disturbance is None:
        return [], {}
    from liftedilc.scenario.claimfile import scenario_section, seal

    lines, rec = _noreset_record(model, opts, progress)
    # A claim: the scenario that regenerates it travels with it (liftedilc verify DIR).
    # Non-finite bounds (an inconclusive certificate) as the certificates write them.
    body = _encode({k: v for k, v in rec.items() if k != "schema"})
    body["scenario"] = scenario_section(sc)
    return lines, {"noreset-certificate.json": seal(NORESET_CLAIM_SCHEMA, body)}


def noreset_certificate(model, opts: NoResetOptions):
    """``(no-reset model, its certificate)`` of a scenario (the loop with its disturbance).

    Parameters
    ----------
    model : ScenarioModel
        The built scenario.
    opts : NoResetOptions
        Its ``[trial] reset`` and ``[disturbance]``.

    Returns
    -------
    NoResetModel, NoResetCertificate
        The back-to-back model and the verdict on its joint map ``M``.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import build_model
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5},
    ...                     "trial": {"N": 20, "dt": 0.01, "reset": False}})
    >>> _, cert = noreset_certificate(build_model(sc), noreset_options(sc.raw))
    >>> cert.verdict, cert.model
    ('monotonic', 'no reset')
    """
    m = noreset_model(disturbance_loop(model, opts), model.law)
    return m, certify_noreset(m, T_dense=_dense_reset_map(m))


def back_to_back_norms(model, opts: NoResetOptions, trials: int) -> tuple[np.ndarray, str]:
    """``||e_k||_2`` for ``k = 0..trials`` back to back on the design model (``u_0 = 0``).

    The declared machine of a ``reset = false`` scenario: the loop's state is carried from
    trial to trial; trial 0 starts from rest, or, with a ``[disturbance]``, in the feedback
    loop's periodic steady state under it (the machine running before learning starts).

    Parameters
    ----------
    model : ScenarioModel
        The built scenario.
    opts : NoResetOptions
        Its ``[trial] reset`` and ``[disturbance]``.
    trials : int
        Learning trials after trial 0.

    Returns
    -------
    norms : ndarray, shape (trials + 1,)
        The error norm per trial (output unit).
    start : str
        Where trial 0 starts, in words (for the figure's caption).

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import build_model
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5},
    ...                     "reference": {"type": "step", "amplitude": 1.0, "start": 0.0},
    ...                     "trial": {"N": 20, "dt": 0.01, "reset": False}})
    >>> norms, start = back_to_back_norms(build_model(sc), noreset_options(sc.raw), 3)
    >>> norms.shape, start
    ((4,), 'trial 0 from rest')
    """
    m = noreset_model(disturbance_loop(model, opts), model.law)
    d = opts.disturbance
    q = m.Bw.shape[1]
    x0 = None if d is None else feedback_steady_state(m, d)
    w = None if d is None else (lambda k: d.trial(k, m.n_in, dt=m.dt, q=q))
    hist = simulate_noreset(m, np.asarray(model.reference, float), w, trials, x0=x0)
    return hist.norms(), ("trial 0 from rest" if d is None else "trial 0 in the feedback "
                          "loop's periodic steady state under the [disturbance]")


#: Trials of the converged-error runs: at least this many, more when the proven bound ``b``
#: needs them for the transient ``b^K`` to fall below :data:`CONVERGED_SETTLE`.
CONVERGED_TRIALS = 60
CONVERGED_TRIALS_MAX = 2000
CONVERGED_SETTLE = 1e-8
CONVERGED_TAIL = 5


def converged_trials(bound: float) -> int:
    """Trials for the converged error: ``b^K <= CONVERGED_SETTLE`` (at least 60, at most 2000).

    Parameters
    ----------
    bound : float
        The proven ``||M||_W`` (below 1), or anything else (then the minimum).

    Returns
    -------
    int
        The trials to run after trial 0.

    Examples
    --------
    >>> converged_trials(0.7), converged_trials(0.95), converged_trials(float("inf"))
    (60, 360, 60)
    """
    if not 0.0 < bound < 1.0:
        return CONVERGED_TRIALS
    need = math.ceil(math.log(CONVERGED_SETTLE) / math.log(bound))
    return int(min(max(CONVERGED_TRIALS, need), CONVERGED_TRIALS_MAX))


def _claim_text(cert: NoResetCertificate) -> str:
    """What the no-reset verdict proves, in words (never an upper bound above 1 as proof)."""
    if cert.verdict == "monotonic":
        return (f"{cert.reason}: a contraction of the weighted norm of the carried state and "
                f"the {cert.space}, not of ||e_k||_2 itself (the error may grow from one "
                "trial to the next before it converges); rho(M) <= "
                f"{cert.bound:.6g}")
    return cert.reason


#: How a no-reset claim written before the converged error included the reference and
#: started from the feedback loop's steady state computed it (its ``disturbance`` record has
#: no ``start`` field): 60 trials from rest, the disturbance alone, the last 5 averaged.
#: Verification recomputes such a file the same way, so that it still verifies.
LEGACY_CONVERGED = {"trials": 60, "tail": 5}


def _noreset_record(model, opts: NoResetOptions, progress, *, legacy: bool = False
                    ) -> tuple[list[str], dict]:
    """The report lines and the certificate record of the no-reset part (``legacy``: the
    disturbance's converged error as :data:`LEGACY_CONVERGED`, for verifying older
    files)."""
    progress("building the no-reset model (trials back to back)")
    progress("certifying the no-reset map")
    m, cert = noreset_certificate(model, opts)
    n_in = input_length(model.law)
    if opts.reset:
        head = ("Declared model: reset ([trial] reset = true): the verdict and the exit "
                "status follow the reset certificate (certificate.json). The [disturbance] "
                "is periodic in machine time, which only trials back to back describe: the "
                f"no-reset map below (trials of {n_in} samples back to back, the loop's "
                "state carried over) is for information and does not count; set [trial] "
                "reset = false if the machine runs back to back.")
    else:
        head = (f"Model proven: no reset (trials of {n_in} samples back to back, the loop's "
                "state carried over).")
    lines = [f"{head} No-reset map: {cert.verdict} ({_claim_text(cert)}); reset map for "
             f"comparison: {cert.reset.verdict}, ||T||_2 <= {cert.reset.upper:.6g}."]
    rec = cert.to_dict()
    rec["declared_model"] = "reset" if opts.reset else "no reset"
    if opts.disturbance is not None and legacy:
        res = converged_error(m, opts.disturbance, **LEGACY_CONVERGED)
        rec["disturbance"] = {
            "trial_periodic": check_trial_periodic(opts.disturbance, m.n_in, dt=m.dt,
                                                   result=res),
            "theta": res.theta, "samples_per_period": res.samples_per_period,
            "converged_rms": res.converged, "feedback_only_rms": res.feedback_only,
            "gain": res.gain}
    elif opts.disturbance is not None:
        K = converged_trials(cert.bound if cert.monotonic else math.inf)
        res = converged_error(m, opts.disturbance, trials=K, tail=CONVERGED_TAIL,
                              r=np.asarray(model.reference, float), start="feedback")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", NotTrialPeriodicWarning)
            periodic = check_trial_periodic(opts.disturbance, m.n_in, dt=m.dt, result=res)
        for c in caught:
            warnings.warn(str(c.message), NotTrialPeriodicWarning, stacklevel=3)
            lines.append(f"WARNING: {c.message}")
        conv, gain = res.converged, res.gain
        if cert.verdict == "divergent":
            # A proven divergent map has no converged error: whatever trial K reached is
            # not one, and printing it as "converged" would contradict the proof.
            conv = gain = None
            lines.append(f"Periodic disturbance ({res.signals()}): learning diverges "
                         f"({cert.reason.split(' (')[0]}, proven): no converged error; "
                         f"without learning (u = 0) the rms error is "
                         f"{res.feedback_only:.4g} (the feedback loop's periodic steady "
                         "state).")
        elif cert.monotonic:
            lines.append(f"Periodic disturbance: {res.describe()}.")
        else:
            lines.append(f"Periodic disturbance: {res.describe()}; convergence of the "
                         f"no-reset map is not proven ({cert.verdict}): the value with "
                         f"learning is the one after {K} trials, not a proven limit.")
        rec["disturbance"] = {"trial_periodic": periodic, "theta": res.theta,
                              "samples_per_period": res.samples_per_period,
                              "converged_rms": conv,
                              "feedback_only_rms": res.feedback_only, "gain": gain,
                              "reference": res.reference, "trials": K,
                              "start": res.start}
    return lines, rec


#: Schema of ``noreset-certificate.json`` (a claim: its scenario embedded, its own hash).
NORESET_CLAIM_SCHEMA = "liftedilc.certification.noreset/1"
#: Relative agreement of a re-computed no-reset bound with the stored one (the bound is
#: also compared one-sidedly: a stored bound below the recomputed one never verifies).
NORESET_VERIFY_RTOL = 1e-6


def verify_noreset_claim(path) -> list[tuple]:
    """Recompute ``noreset-certificate.json`` from its embedded scenario.

    Parameters
    ----------
    path : path
        The claim file.

    Returns
    -------
    list of tuple
        ``(field, stored, recomputed)`` for every disagreement (empty: it verifies).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import build_model
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5},
    ...                     "trial": {"N": 20, "dt": 0.01, "reset": False}})
    >>> _, files = noreset_outputs(build_model(sc))
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "noreset-certificate.json"
    >>> _ = path.write_text(files["noreset-certificate.json"])
    >>> verify_noreset_claim(path)
    []
    """
    from pathlib import Path

    from liftedilc.certification._operator import COMPOSITE_ROUTES, composite_route
    from liftedilc.operators.statespace import markov_policy
    from liftedilc.scenario.build import build_model
    from liftedilc.scenario.claimfile import read_claim_text, scenario_from_section

    path = Path(path)
    name = path.name
    try:
        raw = read_claim_text(path.read_text(encoding="utf-8"), name, NORESET_CLAIM_SCHEMA)
        sc = scenario_from_section(raw["scenario"], name)
        doc = _decode({k: v for k, v in raw.items() if k != "scenario"}, name)
        legacy = "start" not in (doc.get("disturbance") or {"start": None})
        # The reset map's bound by the route it was written with (a file without the field:
        # the route of the certificates before it).
        route = (doc.get("reset") or {}).get("composite_route", "taps")
        if route not in COMPOSITE_ROUTES:
            return [(f"{name}: reset.composite_route", route, f"one of {COMPOSITE_ROUTES}")]
        # And by the Markov parameters' policy it was written with (none: the blocks).
        policy = (doc.get("reset") or {}).get("markov_policy", "blocks")
        if "markov_policy" in (doc.get("reset") or {}) and policy != "checked":
            return [(f"{name}: reset.markov_policy", policy, "'checked' or absent")]
        with warnings.catch_warnings(), composite_route(route), markov_policy(policy):
            warnings.simplefilter("ignore", NotTrialPeriodicWarning)
            _, rec = _noreset_record(build_model(sc), noreset_options(sc.raw, sc.source),
                                     lambda s: None, legacy=legacy)
    except (LiftedILCError, KeyError, TypeError, ValueError, OSError) as exc:
        return [(name, "recomputable", f"cannot recompute: {exc}")]
    out = []
    for key in ("verdict", "model", "space"):
        if doc.get(key) != rec.get(key):
            out.append((f"{name}: {key}", doc.get(key), rec.get(key)))
    # Written since the declared model decides whether the verdict counts; a file without
    # it (older) counts, the stricter reading.
    if "declared_model" in doc and doc["declared_model"] != rec["declared_model"]:
        out.append((f"{name}: declared_model", doc["declared_model"], rec["declared_model"]))
    for where, a, b in (("bound", doc.get("bound"), rec.get("bound")),
                        ("reset.upper", doc.get("reset", {}).get("upper"),
                         rec["reset"]["upper"])):
        if not _bound_ok(a, b):
            out.append((f"{name}: {where}", a, b))
    if ("disturbance" in doc) != ("disturbance" in rec):
        out.append((f"{name}: disturbance", "disturbance" in doc, "disturbance" in rec))
    elif "disturbance" in rec:
        for key, b in rec["disturbance"].items():
            a = doc["disturbance"].get(key)
            same = a == b if isinstance(b, (bool, str)) or b is None else (
                isinstance(a, (int, float)) and abs(a - b) <= NORESET_VERIFY_RTOL * abs(b))
            if not same:
                out.append((f"{name}: disturbance.{key}", a, b))
    return out


def _bound_ok(stored, recomputed) -> bool:
    """A stored upper bound agrees with, and is not below, the recomputed (proven) one."""
    if not isinstance(stored, (int, float)) or isinstance(stored, bool):
        return False
    if not np.isfinite(recomputed):
        return stored == recomputed
    return (abs(stored - recomputed) <= NORESET_VERIFY_RTOL * abs(recomputed)
            and stored >= recomputed * (1 - 1e-12))


__all__ = ["DISTURBANCE_KEYS", "NORESET_DENSE_MAX_N", "noreset_certificate",
           "back_to_back_norms",
           "converged_trials", "NORESET_CLAIM_SCHEMA",
           "NORESET_VERIFY_RTOL", "NoResetOptions", "noreset_options", "disturbance_loop",
           "noreset_outputs", "verify_noreset_claim"]
