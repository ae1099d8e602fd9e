"""``liftedilc init SCENARIO.toml --design DIR --out RUN``: a run of a synthesized law.

The run folder is the one :mod:`liftedilc.scenario.trials` writes; the design folder is
verified first (:mod:`liftedilc.scenario.claims`).
"""

from __future__ import annotations

import os
from pathlib import Path

from liftedilc.operators.statespace import markov_policy
from liftedilc.scenario.build import build_model
from liftedilc.scenario.claims import (
    DesignNotVerified,
    folder_markov_policy,
    law_table,
    load_design,
    portable_scenario,
    scenario_mismatch,
)
from liftedilc.scenario.schema import load_generic, parse_generic
from liftedilc.scenario.trials import (
    RunDesign,
    RunError,
    _channels,
    _generic_channel,
    _write_run,
    noreset_summary,
    reference_start,
    refuse_existing_run,
)


def init_from_design(scenario: str | os.PathLike, design: str | os.PathLike,
                     out: str | os.PathLike, *, progress=None, start: str = "zero") -> dict:
    """``liftedilc init SCENARIO.toml --design DIR --out RUN``: run a synthesized law.

    ``DIR`` is a ``liftedilc synthesize`` folder. It is verified first (every claim file
    recomputed and the hashes that bind them checked: :func:`liftedilc.scenario.claims.
    verify_folder`); its scenario must define the same map as ``SCENARIO`` (``[plant]``,
    ``[loop]``, ``[uncertainty]``, ``[trial]`` N and dt, the data files' bytes). The run then
    applies exactly the certified law (``filter.json``'s ``law``, written into the run's
    stored scenario as its ``[law]``) and carries the folder's ``certificate.json``;
    ``SCENARIO`` supplies the run settings (``[limits]``, ``[noise]``, ``[learn]``).

    Parameters
    ----------
    scenario : path
        The generic scenario file of the run.
    design : path
        The ``liftedilc synthesize`` folder.
    out : path
        The run folder to create (must not exist).
    progress : callable, optional
        Called with one message per step.
    start : {"zero", "reference"}
        The first input (:func:`~liftedilc.scenario.trials.reference_start`).

    Returns
    -------
    dict
        The run description (``run.json``'s body), with ``origin``: the design folder and
        the hashes of its ``filter.json`` and certificate.

    Raises
    ------
    DesignNotVerified
        When the design folder does not verify (nothing is written).
    RunError
        When ``out`` exists, or the folder was designed for another scenario (the
        differing tables are named).
    ScenarioError
        For a malformed scenario.

    Examples
    --------
    A design folder with an FIR law (as a MIMO ``synthesize`` writes it) for the scenario:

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
    >>> from types import SimpleNamespace
    >>> from liftedilc.scenario.schema import load_generic, parse_generic
    >>> from liftedilc.scenario.build import build_model, certify_model
    >>> from liftedilc.scenario.claims import mimo_synthesis_claims
    >>> sc = load_generic(d / "lag.toml")
    >>> fir = parse_generic(dict(sc.raw, law={"type": "fir", "taps": [0.5]}))
    >>> files = mimo_synthesis_claims(fir, SimpleNamespace(taps=[0.5], lead=0), {},
    ...                               certify_model(build_model(fir)))
    >>> (d / "design").mkdir()
    >>> for name, text in files.items():
    ...     _ = (d / "design" / name).write_text(text)
    >>> from liftedilc.scenario.designrun import init_from_design
    >>> run = init_from_design(d / "lag.toml", d / "design", d / "run")
    >>> run["law"]["name"], run["verdict"]
    ('FIR L (1 taps, lead 0, pre-actuated)', 'monotonic')
    """
    from liftedilc.errors import CertificateError

    say = progress or (lambda m: None)
    refuse_existing_run(out)
    user = load_generic(scenario)
    try:
        folder = load_design(design, progress=say)
    except DesignNotVerified:
        raise
    except CertificateError as exc:
        raise RunError(" ".join(str(exc).split()) + "; nothing was written") from exc
    diff = scenario_mismatch(folder.filter["scenario"], user)
    if diff:
        raise RunError(f"{design} was designed for another scenario than {scenario}: "
                       f"{', '.join(diff)} differ; nothing was written")
    tables = dict(user.raw)
    tables["law"] = law_table(folder.filter["law"])
    sc = parse_generic(tables, source=user.source, base=Path(scenario).resolve().parent)
    return run_certified_law(sc, folder, design, out, scenario, progress=say, start=start)


def run_certified_law(sc, folder, design, out, scenario, *, progress=None,
                      start: str = "zero", sigma: float | None = None,
                      channel: str | None = None) -> dict:
    """Write the run of the verified design ``folder`` whose law ``sc`` carries.

    The common end of :func:`init_from_design` and the bearing's ``init --design``.

    Parameters
    ----------
    sc : GenericScenario
        A scenario whose ``[law]`` is the design's (an application passes the design's own
        stored scenario).
    folder : DesignFolder
        The verified design folder (:func:`~liftedilc.scenario.claims.load_design`).
    design, scenario : path
        The design folder and the user's scenario file (recorded in the run).
    out : path
        The run folder to create (it must not exist).
    progress : callable, optional
        Called with one message per step.
    start : {"zero", "reference"}
        ``u_0 = 0``, or the loop tracking ``r`` from trial 0.
    sigma : float, optional
        Overrides the scenario's ``[noise] sigma``.
    channel : str, optional
        The description of the signals (default: the generic one).

    Returns
    -------
    dict
        The run record (``run.json``).

    Examples
    --------
    See :func:`init_from_design`, which checks the folder against the scenario and then
    calls this function:

    >>> from liftedilc.scenario.designrun import init_from_design, run_certified_law
    >>> "run_certified_law" in init_from_design.__code__.co_names
    True
    """
    # The law is rebuilt by the Markov-parameter policy its certificate was computed by
    # (a folder written before the field: the block recursion), so that the run applies
    # the map the certificate certifies; the run records that policy.
    with markov_policy(folder_markov_policy(sorted(Path(design).glob("certificate*.json")))):
        return _run_certified_law(sc, folder, design, out, scenario, progress=progress,
                                  start=start, sigma=sigma, channel=channel)


def _run_certified_law(sc, folder, design, out, scenario, *, progress, start, sigma,
                       channel) -> dict:
    say = progress or (lambda m: None)
    say(f"building the certified law on the lifted plant (N = {sc.N})")
    model = build_model(sc)
    cert = folder.certificate
    p, m = _channels(sc, model)
    raw, copies = portable_scenario(sc)
    filt_hash = folder.filter["claim_sha256"]
    run_design = RunDesign(
        name=sc.name, N=sc.N, dt=sc.dt, G=model.G, law=model.law, certificate=cert,
        space=model.space, shift=model.shift, units=sc.units, scenario_data=raw,
        data_files={name: src.read_bytes() for name, src in copies.items()},
        source=str(Path(scenario).resolve()), tolerance=sc.tolerance,
        sigma=sc.sigma if sigma is None else sigma,
        u_max=sc.u_max, du_max=sc.du_max, outputs=p, inputs=m,
        channel=(channel or _generic_channel(sc))
        + f"; law from {design} (filter.json {filt_hash[:12]})",
        origin={"design": str(Path(design).resolve()), "filter_sha256": filt_hash,
                "certificate_sha256": cert.to_dict()["certificate_sha256"]},
        u0=reference_start(sc, model) if start == "reference" else None,
        noreset=noreset_summary(model, say))
    say("writing the run folder and checking that its stored scenario rebuilds the law")
    return _write_run(run_design, Path(out), check_rebuild=True)


__all__ = ["init_from_design", "run_certified_law"]
