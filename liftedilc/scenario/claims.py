"""Claim files: every file of a result folder is a certificate, bound to the others by hashes.

``liftedilc synthesize`` on a generic scenario writes three claims:

``certificate.json``
    The certificate of the designed law's trial map (:mod:`liftedilc.certification`).
``filter.json`` (schema :data:`FILTER_SCHEMA`)
    The design's record (taps, lead, Q, robust check, trade-off, solver), and ``law``: the
    law as data (L taps, lead, the zero-phase Butterworth Q: order, cutoff, coefficients),
    the scenario that defines the map (``scenario``: the scenario's tables with its data
    files embedded, each with its SHA-256), the synthesis record, and ``binds``: the
    ``certificate_sha256`` of the certificate it claims. Verification rebuilds the law on
    the scenario's lifted plant and checks that its trial map *is* the certificate's
    operator (entry by entry, to :data:`MAP_RTOL`): a filter and a certificate of
    another law cannot be paired.
``robust-check.json`` (schema :data:`ROBUST_SCHEMA`)
    The robust frequency check of that law over the scenario's ``[uncertainty]`` (holds,
    upper, members, FRF values, margins), and
    ``binds``: the ``claim_sha256`` of ``filter.json``. Verification recomputes the check
    (:func:`liftedilc.robust.robust_condition`, the same settings) and compares the
    verdict and the bound; a ``mode`` section (``[uncertainty] mode``, proven over its
    band) is recomputed too (:func:`liftedilc.scenario.modeproof.mode_problems`).

Each claim carries ``claim_sha256``, the SHA-256 of its canonical JSON without that field
(an edit shows up; like a certificate's hash it has no key: verification rests on
recomputation). Claim files are read with duplicate keys refused.
:func:`verify_folder` (``liftedilc verify DIR``) checks a whole folder and names every
file that is missing, edited, forged or swapped.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from liftedilc.certification.certificate import Certificate
from liftedilc.errors import CertificateError, LiftedILCError
from liftedilc.operators.statespace import markov_policy
from liftedilc.scenario.claimfile import (  # noqa: F401  (re-exported: the claim primitives)
    claim_hash,
    file_sha256,
    portable_scenario,
    read_claim,
    read_claim_text,
    scenario_from_section,
    scenario_section,
    seal,
)

#: Schema of ``filter.json`` (a generic synthesis).
FILTER_SCHEMA = "liftedilc.claims.filter/1"
#: Schema of ``robust-check.json`` of a synthesis (bound to ``filter.json``).
ROBUST_SCHEMA = "liftedilc.claims.robust-check/1"
#: Schema of ``robust-check.json`` of ``certify`` (the scenario's own law; bound to
#: ``certificate.json``, the scenario embedded).
SCENARIO_CHECK_SCHEMA = "liftedilc.claims.scenario-check/1"

#: Relative agreement (of the largest entry) between the trial map rebuilt from
#: ``filter.json`` and the operator stored in the certificate (rounding of another BLAS;
#: a different law differs at 1e-3 or more).
MAP_RTOL = 1e-10

#: Relative agreement of a recomputed robust bound with the stored one.
ROBUST_RTOL = 1e-6

#: Largest map compared entry by entry with the certificate's operator; larger maps are
#: compared on :data:`PROBES` fixed random vectors.
DENSE_COMPARE_MAX = 4000
PROBES = 4


#: The scenario tables that define the lifted map a design is for (``[law]``, limits,
#: noise and the learn tolerance are the run's, not the design's).
MAP_TABLES = ("plant", "loop", "uncertainty")


def scenario_mismatch(design_section: dict, sc) -> list[str]:
    """What differs between the design's scenario and ``sc`` where the map is defined.

    Compared: the :data:`MAP_TABLES`, ``[trial] N`` and ``dt``, and the data files' hashes.

    Parameters
    ----------
    design_section : dict
        The design's ``scenario`` section (``filter.json``).
    sc : GenericScenario
        The scenario of the run.

    Returns
    -------
    list of str
        What differs (``"[plant]"``, ``"[trial] N (30 here, 20 in the design)"``, ``"data
        file NAME"``); empty when the design is for this map.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "fir", "taps": [0.5]}, "trial": {"N": 20, "dt": 0.01}})
    >>> from liftedilc.scenario.claims import scenario_mismatch, scenario_section
    >>> other = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.6], "dt": 0.01},
    ...                        "law": {"type": "p", "kp": 0.5}, "trial": {"N": 30, "dt": 0.01}})
    >>> scenario_mismatch(scenario_section(sc), sc)
    []
    >>> scenario_mismatch(scenario_section(sc), other)
    ['[plant]', '[trial] N (30 here, 20 in the design)']
    """
    mine = scenario_section(sc)
    theirs = design_section["tables"]
    out = []
    for table in MAP_TABLES:
        if (mine["tables"].get(table) or {}) != (theirs.get(table) or {}):
            out.append(f"[{table}]")
    for key in ("N", "dt"):
        a, b = mine["tables"].get("trial", {}).get(key), theirs.get("trial", {}).get(key)
        if a != b:
            out.append(f"[trial] {key} ({a!r} here, {b!r} in the design)")
    want = {k: v["sha256"] for k, v in design_section.get("data", {}).items()}
    have = {k: v["sha256"] for k, v in mine["data"].items()}
    for name in sorted(set(want) | set(have)):
        if want.get(name) != have.get(name):
            out.append(f"data file {name}")
    return out


# -- the generic synthesis ------------------------------------------------------------------
def law_section(design, N: int) -> dict:
    """The law of a :class:`~liftedilc.synthesis.robust_design.RobustDesign` as data."""
    import control as ct

    num, den = (np.ravel(v).tolist() for v in ct.tfdata(design.Q_forward)[:2])
    law = {"type": "q-filtered", "taps": [float(t) for t in design.taps],
           "lead": int(design.lead), "q_cutoff": float(design.q_cutoff_hz),
           "q_order": int(design.q_order), "zero_phase": True, "q_num": num, "q_den": den,
           "dt": float(design.dt), "N": int(N)}
    notches = getattr(design, "q_notches", ())
    if notches:
        # Only when there are notches: a claim without them reads as before.
        law["q_notches"] = [[float(f), float(w)] for f, w in notches]
    return law


def mimo_synthesis_claims(sc, design, record: dict, cert: Certificate) -> dict[str, str]:
    """``filter.json`` of a MIMO synthesis (an FIR law, no Q): the record, law and scenario.

    Parameters
    ----------
    sc : GenericScenario
        The scenario the design is for.
    design : object
        The design: its ``taps`` (matrices, or numbers for one channel) and ``lead``.
    record : dict
        The design's record (solver, objective ...), stored at the top level.
    cert : Certificate
        The certificate of the FIR law's trial map on ``sc`` (bound by its hash).

    Returns
    -------
    dict of str to str
        ``certificate.json`` and ``filter.json`` texts.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "fir", "taps": [0.5]}, "trial": {"N": 20, "dt": 0.01}})
    >>> import pathlib, tempfile
    >>> from types import SimpleNamespace
    >>> from liftedilc.scenario.build import build_model, certify_model
    >>> from liftedilc.scenario.claims import mimo_synthesis_claims
    >>> cert = certify_model(build_model(sc))      # the FIR law's trial map
    >>> files = mimo_synthesis_claims(sc, SimpleNamespace(taps=[0.5], lead=0), {}, cert)
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> for name, text in files.items():
    ...     _ = (folder / name).write_text(text)
    >>> sorted(files)
    ['certificate.json', 'filter.json']
    """
    law = {"type": "fir", "taps": np.asarray(design.taps, float).tolist(),
           "lead": int(design.lead), "window": "pre-actuated", "N": int(sc.N),
           "dt": float(sc.dt)}
    filt = seal(FILTER_SCHEMA, {
        **record, "law": law, "scenario": scenario_section(sc),
        "binds": {"certificate.json": cert.to_dict()["certificate_sha256"]}})
    return {"certificate.json": cert.to_json() + "\n", "filter.json": filt}


def synthesis_claims(sc, design, settings: dict, cert: Certificate,
                     mode: dict | None = None) -> dict[str, str]:
    """``filter.json`` and ``robust-check.json`` of a generic synthesis, bound by hashes.

    Parameters
    ----------
    sc : GenericScenario
        The scenario the design is for.
    design : RobustDesign
        The design (:func:`~liftedilc.synthesis.robust_design.synthesize_robust_filter`).
    settings : dict
        The synthesis settings used (defaults filled in).
    cert : Certificate
        The certificate of the designed law's trial map on ``sc``.
    mode : dict, optional
        The ``[uncertainty] mode`` proof of the design
        (:func:`liftedilc.scenario.modeproof.mode_summary`), stored as ``mode``.

    Returns
    -------
    dict of str to str
        ``certificate.json``, ``filter.json`` and ``robust-check.json`` texts.

    Examples
    --------
    >>> import json
    >>> import control as ct
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import build_model, certify_model
    >>> from liftedilc.scenario.claims import law_section, law_table, synthesis_claims
    >>> from liftedilc.synthesis.robust_design import synthesize_robust_filter
    >>> design = synthesize_robust_filter(ct.tf([0.5], [1.0, -0.5], 1.0), dt=1.0,
    ...                                   causal_taps=2, lead=0, q_cutoffs_hz=(0.2,),
    ...                                   band_hz=(0.01, 0.05), max_gain=5.0, window_N=20)
    >>> law = law_table(law_section(design, 20))      # the designed law as a [law] table
    >>> sc = parse_generic({"plant": {"num": [0.5], "den": [1.0, -0.5], "dt": 1.0},
    ...                     "law": law, "trial": {"N": 20, "dt": 1.0}})
    >>> cert = certify_model(build_model(sc))          # its trial map on the scenario
    >>> files = synthesis_claims(sc, design, {}, cert)
    >>> sorted(files)
    ['certificate.json', 'filter.json', 'robust-check.json']
    >>> robust, filt = json.loads(files["robust-check.json"]), json.loads(files["filter.json"])
    >>> robust["binds"]["filter.json"] == filt["claim_sha256"]
    True
    """
    cert_text = cert.to_json() + "\n"
    # The design's own record stays at the top level (taps, lead, Q, robust, tradeoff, ...:
    # docs/command-line.md); the claim adds what regenerates and binds it.
    filt = seal(FILTER_SCHEMA, {
        **design.to_dict(), "law": law_section(design, sc.N), "scenario": scenario_section(sc),
        "settings": settings,
        "binds": {"certificate.json": cert.to_dict()["certificate_sha256"]}})
    from liftedilc.scenario.parambox import box_summary

    box = box_summary(sc, design.check)
    robust = seal(ROBUST_SCHEMA, {
        **design.check.to_dict(), **({} if box is None else {"box": box}),
        **({} if mode is None else {"mode": mode}),
        "recompute": {"decide": True},
        "binds": {"filter.json": json.loads(filt)["claim_sha256"]}})
    return {"certificate.json": cert_text, "filter.json": filt, "robust-check.json": robust}


#: The ``[law]`` keys of each law type a claim stores.
LAW_KEYS = {"q-filtered": ("type", "taps", "lead", "q_cutoff", "q_order", "zero_phase"),
            "fir": ("type", "taps", "lead", "window")}


def law_table(law: dict) -> dict:
    """The scenario ``[law]`` table of a claim's ``law`` section.

    Parameters
    ----------
    law : dict
        A claim's ``law`` section (type ``q-filtered`` or ``fir``).

    Returns
    -------
    dict
        The keys of :data:`LAW_KEYS` for that type.

    Raises
    ------
    KeyError
        For another law type or a missing key.

    Examples
    --------
    >>> from liftedilc.scenario.claims import law_table
    >>> law_table({"type": "fir", "taps": [0.5], "lead": 0, "window": "pre-actuated",
    ...            "N": 20, "dt": 0.01})
    {'type': 'fir', 'taps': [0.5], 'lead': 0, 'window': 'pre-actuated'}
    """
    out = {k: law[k] for k in LAW_KEYS[law["type"]]}
    if law["type"] == "q-filtered" and law.get("q_notches"):
        out["q_notches"] = law["q_notches"]
    return out


def law_scenario(filt: dict, where: str):
    """The stored scenario with its ``[law]`` replaced by the filter's law.

    Parameters
    ----------
    filt : dict
        A ``filter.json`` claim.
    where : str
        The file, for messages.

    Returns
    -------
    GenericScenario
        The scenario that regenerates the design's trial map.

    Raises
    ------
    CertificateError
        When the law or scenario section is corrupted.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "fir", "taps": [0.5]}, "trial": {"N": 20, "dt": 0.01}})
    >>> import pathlib, tempfile
    >>> from types import SimpleNamespace
    >>> from liftedilc.scenario.build import build_model, certify_model
    >>> from liftedilc.scenario.claims import mimo_synthesis_claims
    >>> cert = certify_model(build_model(sc))      # the FIR law's trial map
    >>> files = mimo_synthesis_claims(sc, SimpleNamespace(taps=[0.5], lead=0), {}, cert)
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> for name, text in files.items():
    ...     _ = (folder / name).write_text(text)
    >>> import json
    >>> from liftedilc.scenario.claims import law_scenario
    >>> law_scenario(json.loads(files["filter.json"]), "filter.json").law["type"]
    'fir'
    """
    try:
        law = law_table(filt["law"])
    except KeyError as exc:
        raise CertificateError(f"{where}: corrupted law section: {exc}") from exc
    return scenario_from_section(filt["scenario"], where, law=law)


def _dense(op) -> np.ndarray:
    if hasattr(op, "to_dense"):
        return np.asarray(op.to_dense(), float)
    eye = np.eye(op.shape[1])
    return np.column_stack([np.asarray(op @ eye[:, j], float) for j in range(op.shape[1])])


def _check_law_map(filt: dict, cert: Certificate, where: str, sc=None) -> list[tuple]:
    """The filter's law (or ``sc``'s own) on the stored scenario: the certificate's map?"""
    from liftedilc.certification.certificate import operator_from_record
    from liftedilc.operators import as_operator
    from liftedilc.scenario.build import build_model

    try:
        model = build_model(law_scenario(filt, where) if sc is None else sc)
    except LiftedILCError as exc:
        return [(f"{where}: law", "stored", f"cannot be rebuilt: {exc}")]
    mine = as_operator(model.T)
    if cert.operator.get("data") is None:
        # Not stored (a large matrix-free map): the certificate was verified with this
        # very operator (operator=), which binds them through its recomputed numbers.
        return []
    try:
        theirs = as_operator(operator_from_record(cert.operator))
    except CertificateError as exc:
        return [(f"{where}: certificate operator", "stored", str(exc))]
    if mine.shape != theirs.shape:
        return [(f"{where}: trial map", f"shape {theirs.shape} in certificate.json",
                 f"{mine.shape} from the filter")]
    if mine.shape[1] <= DENSE_COMPARE_MAX:
        A, B = _dense(mine), _dense(theirs)
    else:
        # Entry by entry would be N^2; the maps are compared on fixed random probes.
        X = np.random.default_rng(0).standard_normal((mine.shape[1], PROBES))
        A = np.column_stack([np.asarray(mine @ x, float) for x in X.T])
        B = np.column_stack([np.asarray(theirs @ x, float) for x in X.T])
    err = float(np.max(np.abs(A - B)))
    scale = float(np.max(np.abs(B))) or 1.0
    if err > MAP_RTOL * scale:
        return [(f"{where}: trial map", "the certificate's operator",
                 f"the stored law gives another map (max difference {err / scale:.3e}, "
                 "relative): certificate.json is not about this filter")]
    return []


def law_filters(law: dict) -> tuple:
    """``(Q, L)`` of a claim's q-filtered ``law`` section, as the robust check takes them.

    Parameters
    ----------
    law : dict
        A ``filter.json`` ``law`` section (type ``q-filtered``, zero-phase Butterworth Q).

    Returns
    -------
    (Factor, tuple)
        The zero-phase ``Q = |F|^2`` and ``L = (taps, lead)``.

    Examples
    --------
    >>> from liftedilc.scenario.claims import law_filters
    >>> Q, L = law_filters({"q_order": 2, "q_cutoff": 10.0, "dt": 0.01, "taps": [0.5],
    ...                     "lead": 1})
    >>> round(float(Q.values(1024)[0].real), 9), L[1]
    (1.0, 1)
    """
    from liftedilc.synthesis.robust_design import zero_phase_butterworth

    _, qf = zero_phase_butterworth(law["q_order"], law["q_cutoff"], dt=law["dt"],
                                   notches=[tuple(n) for n in law.get("q_notches", ())])
    return qf, (np.asarray(law["taps"], float), int(law["lead"]))


def _check_robust(robust: dict, filt: dict, where: str) -> list[tuple]:
    """Recompute the robust check of the filter's law and compare."""
    from types import SimpleNamespace

    from liftedilc.robust import robust_condition
    from liftedilc.scenario.build import discrete_map, uncertainty_models

    law = filt["law"]
    sc = law_scenario(filt, where)
    disc = discrete_map(sc)
    unc = uncertainty_models(SimpleNamespace(scenario=sc))
    qf, L = law_filters(law)
    chk = robust_condition(disc, qf, L, unc, dt=law["dt"], margins=False,
                           decide=bool(robust.get("recompute", {}).get("decide", True)))
    from liftedilc.scenario.build import mode_systems
    from liftedilc.scenario.modeproof import mode_problems

    systems = mode_systems(sc) if "mode" in sc.uncertainty else None
    return _compare_check(robust, chk, where) + mode_problems(robust, sc, qf, L, systems,
                                                              where)


def scenario_check_claim(sc, check, cert: Certificate, mode: dict | None = None) -> str:
    """``robust-check.json`` of ``certify``: the check, the scenario, the certificate's hash.

    Parameters
    ----------
    sc : GenericScenario
        The scenario (embedded).
    check : RobustCheck
        Its frequency check (:func:`liftedilc.scenario.build.frequency_check`).
    cert : Certificate
        The certificate of the scenario's trial map (bound by its hash).
    mode : dict, optional
        The ``[uncertainty] mode`` proof of the law
        (:func:`liftedilc.scenario.modeproof.model_mode_section`), stored as ``mode``.

    Returns
    -------
    str
        The claim's text (schema :data:`SCENARIO_CHECK_SCHEMA`).

    Examples
    --------
    >>> import json
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import build_model, certify_model, frequency_check
    >>> from liftedilc.scenario.claims import scenario_check_claim
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 20, "dt": 0.01},
    ...                     "uncertainty": {"delay": 1}})
    >>> model = build_model(sc)
    >>> check, _ = frequency_check(model)
    >>> doc = json.loads(scenario_check_claim(sc, check, certify_model(model)))
    >>> doc["schema"], doc["holds"]
    ('liftedilc.claims.scenario-check/1', False)
    """
    from liftedilc.scenario.parambox import box_summary

    box = box_summary(sc, check)
    return seal(SCENARIO_CHECK_SCHEMA, {
        **check.to_dict(), **({} if box is None else {"box": box}),
        **({} if mode is None else {"mode": mode}),
        "scenario": scenario_section(sc),
        "binds": {"certificate.json": cert.to_dict()["certificate_sha256"]}})


def _compare_check(stored: dict, chk, where: str) -> list[tuple]:
    out = []
    if bool(stored["holds"]) != bool(chk.holds):
        out.append((f"{where}: holds", stored["holds"], chk.holds))
    up = float(stored["upper"])
    if not (abs(up - chk.upper) <= ROBUST_RTOL * max(abs(up), abs(chk.upper))
            and up >= chk.upper * (1 - 1e-12)):
        out.append((f"{where}: upper", up, chk.upper))
    if len(stored["members"]) != len(chk.members):
        out.append((f"{where}: members", len(stored["members"]), len(chk.members)))
    return out


def _verify_scenario_check(folder: Path, res: FolderVerification) -> None:
    from liftedilc.scenario.build import build_model, frequency_check

    doc = _load_claim(folder / "robust-check.json", SCENARIO_CHECK_SCHEMA, res)
    if doc is None:
        return
    cert_path = folder / "certificate.json"
    if not cert_path.exists():
        res.problems.append(("certificate.json", "bound by robust-check.json", "missing"))
        return
    cert = Certificate.load(cert_path)
    if doc.get("binds", {}).get("certificate.json") != cert.to_dict()["certificate_sha256"]:
        res.problems.append(("robust-check.json: binds certificate.json",
                             doc.get("binds", {}).get("certificate.json"),
                             cert.to_dict()["certificate_sha256"]))
    try:
        sc = scenario_from_section(doc["scenario"], "robust-check.json")
        res.problems.extend(_check_law_map({}, cert, "robust-check.json", sc))
        model = build_model(sc)
        chk, why = frequency_check(model)
    except (LiftedILCError, KeyError, TypeError, ValueError) as exc:
        res.problems.append(("robust-check.json", "recomputable", f"cannot recompute: {exc}"))
        return
    if chk is None:
        res.problems.append(("robust-check.json", "a frequency check", f"none: {why}"))
        return
    res.problems.extend(_compare_check(doc, chk, "robust-check.json"))
    from liftedilc.scenario.build import _fir_of, mode_systems
    from liftedilc.scenario.modeproof import mode_problems

    Q, L = _fir_of(model)
    systems = mode_systems(sc) if "mode" in sc.uncertainty else None
    res.problems.extend(mode_problems(doc, sc, Q, L, systems, "robust-check.json"))


@dataclass
class FolderVerification:
    """Outcome of :func:`verify_folder`: ``ok``, what was checked, what is wrong (named).

    Truthiness is ``ok`` (no problems); :meth:`report` prints it.

    Parameters
    ----------
    folder : Path
        The folder verified.
    checked : list of str
        The files checked.
    problems : list of tuple
        ``(what, stored, recomputed)`` for each problem.

    Examples
    --------
    >>> from pathlib import Path
    >>> from liftedilc.scenario.claims import FolderVerification
    >>> res = FolderVerification(Path("out"), ["certificate.json"])
    >>> bool(res), res.report()
    (True, 'folder verified: out: certificate.json -- every claim recomputed, the bindings hold')
    """

    folder: Path
    checked: list = field(default_factory=list)
    problems: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """Whether nothing is wrong (``problems`` is empty)."""
        return not self.problems

    def __bool__(self) -> bool:
        return self.ok

    def report(self) -> str:
        """One line when the folder verifies, else one line per problem.

        Returns
        -------
        str
            The report ``liftedilc verify DIR`` prints.
        """
        if self.ok:
            return (f"folder verified: {self.folder}: " + ", ".join(self.checked)
                    + " -- every claim recomputed, the bindings hold")
        lines = [f"folder does NOT verify: {self.folder}"]
        for name, stored, new in self.problems:
            lines.append(f"  {name}: stored {stored!r}, recomputed {new!r}")
        return "\n".join(lines)


#: Application extensions (the layering keeps ``scenario`` below ``apps``: an application
#: registers its checks here when it is imported). ``APPLICATIONS[name](filter, where)``:
#: the problems of a ``filter.json`` whose ``application`` is ``name`` (after the generic
#: checks); ``CHECKERS[schema] = (file name, check(doc, filter, where))``: a claim file of
#: that application, bound to ``filter.json``.
APPLICATIONS: dict = {}
CHECKERS: dict = {}


def register_application(name: str, check) -> None:
    """Register the ``filter.json`` check of an application's synthesis.

    Parameters
    ----------
    name : str
        The ``application`` field of the filter claims it checks (e.g. ``"amb"``).
    check : callable
        ``check(filter, where) -> list of (field, stored, recomputed)``, or a callable that
        returns that list: work the check left running in the background (``verify`` asks
        for it after the application's other claim files; its ``cancel()``, if it has one,
        is called when the verification stops early; ``background`` true: a line says that
        ``verify`` waits for it).

    Examples
    --------
    >>> from liftedilc.scenario.claims import APPLICATIONS, register_application
    >>> register_application("demo", lambda filt, where: [])
    >>> APPLICATIONS.pop("demo")("filter", "filter.json")
    []
    """
    APPLICATIONS[name] = check


def register_checker(filename: str, schema: str, check) -> None:
    """Register an application's claim file (``schema``), bound to ``filter.json``.

    Parameters
    ----------
    filename : str
        The file's name in the result folder (e.g. ``"robust.json"``).
    schema : str
        Its claim schema.
    check : callable
        ``check(doc, filter, where) -> list of (field, stored, recomputed)``.

    Examples
    --------
    >>> from liftedilc.scenario.claims import CHECKERS, register_checker
    >>> register_checker("demo.json", "demo/1", lambda doc, filt, where: [])
    >>> CHECKERS.pop("demo/1")[0]
    'demo.json'
    """
    CHECKERS[schema] = (filename, check)


def _verify_application(folder: Path, filt: dict, schemas: dict,
                        res: FolderVerification, say: Callable[[str], None]) -> None:
    """An application's folder: its filter check, then each of its claim files."""
    app = filt.get("application")
    if app not in APPLICATIONS:
        res.problems.append(("filter.json: application", app, "no checker registered for it"))
        return
    say(f"verifying filter.json: the {app} design's claims recomputed (its proofs too)")
    later = None
    try:
        got = APPLICATIONS[app](filt, "filter.json")
        if callable(got):
            later = got               # its long proofs run while the claim files are checked
        else:
            res.problems.extend(got)
    except (LiftedILCError, KeyError, TypeError, ValueError) as exc:
        res.problems.append(("filter.json", "recomputable", f"cannot recompute: {exc}"))
    at = len(res.problems)               # filter.json's problems stay listed before theirs
    try:
        _verify_claim_files(folder, filt, res, say)
    except BaseException:
        if later is not None and hasattr(later, "cancel"):
            later.cancel()
        raise
    if later is not None:
        if getattr(later, "background", False):
            say("verifying filter.json: waiting for its proofs (worker processes)")
        try:
            res.problems[at:at] = later()
        except (LiftedILCError, KeyError, TypeError, ValueError) as exc:
            res.problems.insert(at, ("filter.json", "recomputable", f"cannot recompute: {exc}"))


def _verify_claim_files(folder: Path, filt: dict, res: FolderVerification, say) -> None:
    """The application's claim files bound to ``filter.json`` (:func:`register_checker`)."""
    wrote = filt.get("claim_files", ["robust.json"])   # the claims synthesize wrote
    for schema, (name, check) in CHECKERS.items():
        if not (folder / name).exists():
            if name in wrote:
                res.problems.append((name, "written by synthesize", "missing"))
            continue
        doc = _load_claim(folder / name, schema, res)
        if doc is None:
            continue
        say(f"verifying {name}: recomputed from filter.json's law")
        if doc.get("binds", {}).get("filter.json") != filt["claim_sha256"]:
            res.problems.append((f"{name}: binds filter.json",
                                 doc.get("binds", {}).get("filter.json"), filt["claim_sha256"]))
        try:
            res.problems.extend(check(doc, filt, name))
        except (LiftedILCError, KeyError, TypeError, ValueError) as exc:
            res.problems.append((name, "recomputable", f"cannot recompute: {exc}"))


def _verify_certificate_file(path: Path, res: FolderVerification, operator=None):
    from liftedilc.certification.verify import verify_certificate

    try:
        ver = verify_certificate(path, operator=operator)
    except CertificateError as exc:
        res.problems.append((path.name, "a certificate", " ".join(str(exc).split())))
        return None
    res.checked.append(path.name)
    res.problems.extend((f"{path.name}: {n}", a, b) for n, a, b in ver.mismatches)
    return ver.recomputed if ver.ok else None


def _load_claim(path: Path, schema: str, res: FolderVerification):
    try:
        doc = read_claim(path, schema)
    except CertificateError as exc:
        res.problems.append((path.name, "a claim", " ".join(str(exc).split())))
        return None
    res.checked.append(path.name)
    return doc


def verify_folder(folder: str | os.PathLike, *,
                  progress: Callable[[str], None] | None = None) -> FolderVerification:
    """``liftedilc verify DIR``: every claim file recomputed, the bindings checked.

    Every ``certificate*.json`` is verified; a generic synthesis folder (``filter.json``)
    claim by claim (module docs); a ``certify`` folder's ``robust-check.json``
    (:data:`SCENARIO_CHECK_SCHEMA`) is recomputed from its embedded scenario, whose law's
    trial map must be ``certificate.json``'s. A missing, edited, forged or swapped file is
    named.

    Parameters
    ----------
    folder : path
        A result folder of ``certify`` or ``synthesize``.
    progress : callable, optional
        ``progress(message)`` before each file is recomputed (a bearing's ``filter.json``
        re-proves its flexible mode with the box: a minute; the command's heartbeat repeats
        the step while it runs).

    Returns
    -------
    FolderVerification
        Truthy when every claim recomputes and every binding holds.

    Raises
    ------
    CertificateError
        When ``folder`` is not a folder, or holds no claim file at all.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "fir", "taps": [0.5]}, "trial": {"N": 20, "dt": 0.01}})
    >>> import pathlib, tempfile
    >>> from types import SimpleNamespace
    >>> from liftedilc.scenario.build import build_model, certify_model
    >>> from liftedilc.scenario.claims import mimo_synthesis_claims
    >>> cert = certify_model(build_model(sc))      # the FIR law's trial map
    >>> files = mimo_synthesis_claims(sc, SimpleNamespace(taps=[0.5], lead=0), {}, cert)
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> for name, text in files.items():
    ...     _ = (folder / name).write_text(text)
    >>> from liftedilc.scenario.claims import verify_folder
    >>> res = verify_folder(folder)
    >>> bool(res), res.checked
    (True, ['certificate.json', 'filter.json'])
    >>> _ = (folder / "filter.json").write_text(files["filter.json"].replace("0.5", "0.6"))
    >>> [p[0] for p in verify_folder(folder).problems]
    ['filter.json']
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise CertificateError(f"{folder} is not a folder")
    say = progress or (lambda m: None)
    res = FolderVerification(folder)
    certs = sorted(folder.glob("certificate*.json"))
    if not certs and not (folder / "filter.json").exists():
        raise CertificateError(f"{folder} holds no certificate.json or filter.json: not a "
                               "liftedilc result folder")
    schemas = {p.name: _schema(p) for p in sorted(folder.glob("*.json"))
               if not p.name.startswith(("certificate", "."))}
    # The folder's claims are recomputed by the Markov-parameter route they were written
    # with: its certificates record it (none recorded: the block recursion of the folders
    # before the route's test, operators.statespace.markov_policy).
    with markov_policy(folder_markov_policy(certs)):
        return _verify_folder_files(folder, res, certs, schemas, say)


def folder_markov_policy(certs: list[Path]) -> str:
    """The Markov-parameter policy of a result folder's certificates ``certs``.

    ``"checked"`` when one records ``tolerances.markov_policy`` (only this version writes
    it), else ``"blocks"`` (:func:`~liftedilc.operators.statespace.markov_policy`).

    Parameters
    ----------
    certs : list of Path
        The folder's ``certificate*.json`` files.

    Returns
    -------
    str
        ``"checked"`` or ``"blocks"``.

    Examples
    --------
    >>> from liftedilc.scenario.claims import folder_markov_policy
    >>> folder_markov_policy([])
    'blocks'
    """
    for p in certs:
        try:
            tol = json.loads(p.read_text()).get("tolerances", {})
        except (OSError, ValueError, AttributeError):
            continue                      # the certificate's own check names the file
        if isinstance(tol, dict) and "markov_policy" in tol:
            # Only this version writes the field: a wrong value is the certificate's own
            # error, and the folder's claims still recompute as they were written.
            return "checked"
    return "blocks"


def _verify_folder_files(folder: Path, res: FolderVerification, certs: list[Path],
                         schemas: dict, say) -> FolderVerification:
    for p in certs:
        say(f"verifying {p.name}: the certified map recomputed from its stored inputs")
        _verify_certificate_file(p, res, _claimed_map(folder, p, schemas))
    if schemas.get("filter.json") == FILTER_SCHEMA:
        _verify_synthesis(folder, res, schemas, say)
    elif schemas.get("robust-check.json") == SCENARIO_CHECK_SCHEMA:
        _verify_scenario_check(folder, res)
    from liftedilc.scenario.noreset import NORESET_CLAIM_SCHEMA, verify_noreset_claim

    for name, schema in schemas.items():
        if schema == NORESET_CLAIM_SCHEMA:      # recomputed from its embedded scenario
            res.checked.append(name)
            res.problems.extend(verify_noreset_claim(folder / name))
    known = {FILTER_SCHEMA, ROBUST_SCHEMA, SCENARIO_CHECK_SCHEMA, NORESET_CLAIM_SCHEMA,
             *CHECKERS}
    for name, schema in schemas.items():
        if schema not in known:
            # A result file that states numbers but stores nothing that regenerates them
            # (written before claim files, or by a job that does not write them yet).
            res.problems.append((name, "a claim file", "no claim schema: its numbers cannot "
                                 "be re-checked (not verified)"))
    return res


def _claimed_map(folder: Path, cert_path: Path, schemas: dict):
    """The trial map a claim regenerates, for a certificate that does not store its own."""
    if cert_path.name != "certificate.json" or _schema(cert_path) is None:
        return None
    try:
        stored = json.loads(cert_path.read_text(encoding="utf-8"))["operator"]
        if stored.get("data") is not None:
            return None
        from liftedilc.scenario.build import build_model

        if schemas.get("filter.json") == FILTER_SCHEMA:
            sc = law_scenario(read_claim(folder / "filter.json", FILTER_SCHEMA), "filter.json")
        elif schemas.get("robust-check.json") == SCENARIO_CHECK_SCHEMA:
            doc = read_claim(folder / "robust-check.json", SCENARIO_CHECK_SCHEMA)
            sc = scenario_from_section(doc["scenario"], "robust-check.json")
        else:
            return None
        return build_model(sc).T
    except (LiftedILCError, KeyError, TypeError, ValueError, OSError):
        return None                       # the certificate's own check names the problem


def _schema(path: Path) -> str | None:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    return doc.get("schema") if isinstance(doc, dict) else None


def _verify_synthesis(folder: Path, res: FolderVerification, schemas: dict,
                      say: Callable[[str], None]) -> None:
    filt = _load_claim(folder / "filter.json", FILTER_SCHEMA, res)
    if filt is None:
        return
    cert_path = folder / "certificate.json"
    if not cert_path.exists():
        res.problems.append(("certificate.json", "bound by filter.json", "missing"))
        return
    cert = Certificate.load(cert_path)
    bound = filt.get("binds", {}).get("certificate.json")
    if bound != cert.to_dict()["certificate_sha256"]:
        res.problems.append(("filter.json: binds certificate.json", bound,
                             cert.to_dict()["certificate_sha256"]))
    res.problems.extend(_check_law_map(filt, cert, "filter.json"))
    if "application" in filt:
        _verify_application(folder, filt, schemas, res, say)
        return
    if filt.get("law", {}).get("type") != "q-filtered":
        return                                   # a MIMO FIR design has no robust check
    rpath = folder / "robust-check.json"
    if not rpath.exists():
        res.problems.append(("robust-check.json", "written by synthesize", "missing"))
        return
    say("verifying robust-check.json: the robust condition recomputed from filter.json's law")
    robust = _load_claim(rpath, ROBUST_SCHEMA, res)
    if robust is None:
        return
    if robust.get("binds", {}).get("filter.json") != filt["claim_sha256"]:
        res.problems.append(("robust-check.json: binds filter.json",
                             robust.get("binds", {}).get("filter.json"), filt["claim_sha256"]))
    try:
        res.problems.extend(_check_robust(robust, filt, "robust-check.json"))
    except (LiftedILCError, KeyError, TypeError, ValueError) as exc:
        res.problems.append(("robust-check.json", "recomputable", f"cannot recompute: {exc}"))


class DesignNotVerified(CertificateError):
    """A design folder whose claims do not verify (``init --design``, ``export``: exit 1).

    A :class:`~liftedilc.errors.CertificateError` raised by :func:`load_design`.

    Examples
    --------
    >>> from liftedilc.errors import CertificateError
    >>> from liftedilc.scenario.claims import DesignNotVerified
    >>> isinstance(DesignNotVerified("the design folder d does not verify"), CertificateError)
    True
    """


@dataclass(frozen=True)
class DesignFolder:
    """A verified ``synthesize`` folder: its filter claim, certificate and folder.

    Made by :func:`load_design`.

    Parameters
    ----------
    folder : Path
        The folder.
    filter : dict
        Its ``filter.json`` claim.
    certificate : Certificate
        Its ``certificate.json``.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "fir", "taps": [0.5]}, "trial": {"N": 20, "dt": 0.01}})
    >>> import pathlib, tempfile
    >>> from types import SimpleNamespace
    >>> from liftedilc.scenario.build import build_model, certify_model
    >>> from liftedilc.scenario.claims import mimo_synthesis_claims
    >>> cert = certify_model(build_model(sc))      # the FIR law's trial map
    >>> files = mimo_synthesis_claims(sc, SimpleNamespace(taps=[0.5], lead=0), {}, cert)
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> for name, text in files.items():
    ...     _ = (folder / name).write_text(text)
    >>> from liftedilc.scenario.claims import load_design
    >>> design = load_design(folder)
    >>> design.filter["law"]["taps"], design.certificate.verdict
    ([0.5], 'monotonic')
    """

    folder: Path
    filter: dict
    certificate: Certificate


def load_design(folder: str | os.PathLike, *, progress=None) -> DesignFolder:
    """Read and verify a ``synthesize`` folder (for ``liftedilc init --design``).

    Parameters
    ----------
    folder : path
        The ``synthesize`` folder.
    progress : callable, optional
        Called with one message per step.

    Returns
    -------
    DesignFolder
        The verified filter claim and certificate.

    Raises
    ------
    DesignNotVerified
        When the folder does not verify (every problem named).
    CertificateError
        When it is not a generic synthesis folder.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "fir", "taps": [0.5]}, "trial": {"N": 20, "dt": 0.01}})
    >>> import pathlib, tempfile
    >>> from types import SimpleNamespace
    >>> from liftedilc.scenario.build import build_model, certify_model
    >>> from liftedilc.scenario.claims import mimo_synthesis_claims
    >>> cert = certify_model(build_model(sc))      # the FIR law's trial map
    >>> files = mimo_synthesis_claims(sc, SimpleNamespace(taps=[0.5], lead=0), {}, cert)
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> for name, text in files.items():
    ...     _ = (folder / name).write_text(text)
    >>> from liftedilc.scenario.claims import load_design
    >>> load_design(folder).folder == folder
    True
    >>> load_design(tempfile.mkdtemp())
    Traceback (most recent call last):
    ...
    liftedilc.errors.CertificateError: ... has no filter.json: not a liftedilc synthesize folder
    """
    say = progress or (lambda m: None)
    folder = Path(folder)
    if not (folder / "filter.json").is_file():
        raise CertificateError(f"{folder} has no filter.json: not a liftedilc synthesize "
                               "folder")
    say(f"verifying the design folder {folder} (every claim recomputed)")
    res = verify_folder(folder, progress=progress)
    if not res.ok:
        raise DesignNotVerified(f"the design folder {folder} does not verify: "
                               + "; ".join(f"{n}: {b}" for n, _, b in res.problems[:4]))
    return DesignFolder(folder, read_claim(folder / "filter.json", FILTER_SCHEMA),
                        Certificate.load(folder / "certificate.json"))


__all__ = ["FILTER_SCHEMA", "ROBUST_SCHEMA", "SCENARIO_CHECK_SCHEMA", "scenario_check_claim",
           "MAP_RTOL", "ROBUST_RTOL", "claim_hash", "seal",
           "read_claim", "read_claim_text", "portable_scenario", "scenario_section",
           "scenario_from_section",
           "scenario_mismatch", "synthesis_claims", "mimo_synthesis_claims", "law_table",
           "verify_folder", "FolderVerification", "law_filters",
           "DesignFolder", "DesignNotVerified", "load_design", "law_scenario",
           "register_application", "register_checker"]
