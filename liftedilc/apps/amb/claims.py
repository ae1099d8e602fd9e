"""The bearing's ``synthesize`` folder as claim files (:mod:`liftedilc.scenario.claims`).

``liftedilc synthesize BEARING.toml --out DIR`` writes the generic claim format, so
``liftedilc verify DIR`` and ``liftedilc init BEARING.toml --design DIR`` work on it:

``filter.json`` (:data:`~liftedilc.scenario.claims.FILTER_SCHEMA`, ``application =
"amb"``)
    The design's record, ``law`` (taps, lead, the zero-phase Butterworth Q as order,
    cutoff and ``q_num``/``q_den``), ``bearing`` (the scenario file's text, its SHA-256
    and its parsed tables) and ``scenario``: the generic scenario of the lifted map the law
    was certified on -- the nominal loop's setpoint-to-displacement Markov parameters
    (``N + lead + 1`` samples, 17 significant digits) as an impulse-response plant.
    Verification rebuilds the nominal loop from ``bearing`` and checks those Markov
    parameters (:data:`IMPULSE_RTOL`), then the generic checks: the law's trial map is the
    certificate's operator and ``binds`` holds.
``robust.json`` (:data:`ROBUST_SCHEMA`)
    The robust frequency check over the scenario's uncertainty, bound to ``filter.json``;
    verification rebuilds the uncertainty model from ``bearing`` (the same calls as the
    synthesis) and recomputes :func:`liftedilc.robust.robust_condition` (``decide=True``,
    as synthesized): the verdict, the bound (:data:`~liftedilc.scenario.claims.ROBUST_RTOL`)
    and the number of members.
``compensation.json`` (:data:`COMPENSATION_SCHEMA`)
    The compensation gain, bound to ``filter.json``; verification recomputes its DC gain
    ``sum(taps)`` against ``-R/k_i`` of the stored scenario, and ``max |T_f|`` on a 2^16
    FFT grid against the stated rigorous ``gain_sup_bound`` (which must not exceed
    ``gain_bound``). The SOCP and the noise figure are not re-solved.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math

import numpy as np

from liftedilc.jsonio import dumps, roundtrip
from liftedilc.scenario.claims import (
    FILTER_SCHEMA,
    law_section,
    register_application,
    register_checker,
    seal,
)

#: Schema of the bearing's ``robust.json``.
ROBUST_SCHEMA = "liftedilc.claims.amb-robust/1"
#: Schema of the bearing's ``compensation.json``.
COMPENSATION_SCHEMA = "liftedilc.claims.amb-compensation/1"
#: Largest relative difference (of the largest sample) between the stored nominal Markov
#: parameters and those rebuilt from the scenario (written with 17 digits: rounding only).
IMPULSE_RTOL = 1e-12
#: Relative agreement of ``sum(taps)`` with ``-R/k_i`` (the design matches it exactly, up
#: to the solver's equality tolerance).
DC_RTOL = 1e-6

_IMPULSE = "plant-impulse-nominal-loop.csv"


def _nominal_impulse(sf, N: int, lead: int) -> np.ndarray:
    """``h_0 = 0, h_1.. = g``: the nominal loop's setpoint-to-displacement Markov parameters."""
    from liftedilc.apps.amb.robust import bearing_loop
    from liftedilc.lifting import lift

    sc = sf.scenario
    loop = bearing_loop(params=sc.params, dt=sc.dt, feedback=sc.feedback)
    g = np.asarray(lift(loop.setpoint_to_x, N + lead, shift=1).column, float)
    return np.concatenate([[0.0], g])


def _generic_section(sf, N: int, lead: int) -> dict:
    from liftedilc.scenario.data import write_signal

    text = write_signal(0.0, dt=sf.scenario.dt, values=_nominal_impulse(sf, N, lead), name="h",
                        unit="m/m")
    tables = {"schema": 1, "name": f"{sf.name}: nominal loop (setpoint to displacement)",
              "plant": {"impulse": _IMPULSE, "shift": 1, "input_unit": "m",
                        "output_unit": "m"},
              "trial": {"N": int(N), "dt": float(sf.scenario.dt)}}
    return {"tables": tables, "source": str(sf.source),
            "data": {_IMPULSE: {"sha256": hashlib.sha256(text.encode()).hexdigest(),
                                "text": text}}}


def bearing_section(sf, text: str) -> dict:
    return {"text": text, "sha256": hashlib.sha256(text.encode()).hexdigest(),
            "tables": roundtrip(sf.raw, default=str), "source": str(sf.source)}


#: Fields of an uncertainty record larger than this (bytes of JSON) are stored as a digest:
#: the box's interpolation radii are ~290 MB of JSON at the shipped example's 12 x 3 x 3
#: cells, and verification rebuilds the uncertainty from the scenario anyway.
RECORD_LIMIT = 1_000_000


_FLOAT_ONLY = frozenset({float})


def _numbers(value, out: list) -> bool:
    """Append the numeric leaves of ``value`` (JSON order, ``None`` as NaN) to ``out``, as
    float64 arrays; False when ``value`` holds anything else (strings, booleans)."""
    if isinstance(value, dict):
        return all(_numbers(v, out) for v in value.values())
    if isinstance(value, (list, tuple)):
        # A list of floats in one piece, its type test in C (map, set): a Python-level
        # test and list of the box's ~1.4e7 numbers took seconds.
        if set(map(type, value)) <= _FLOAT_ONLY:
            out.append(np.array(value, dtype=float))
            return True
        return all(_numbers(v, out) for v in value)
    if value is None:
        out.append(np.array([math.nan]))
        return True
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        out.append(np.array([float(value)]))
        return True
    return False


def _digest(value):
    """``value`` itself, or its digest when its JSON would exceed :data:`RECORD_LIMIT`.

    A purely numeric field with more than ``RECORD_LIMIT / 2`` numbers (each takes at
    least two bytes of JSON) is digested without encoding it: the SHA-256 of its numbers
    as little-endian float64 in JSON order (``None`` as NaN), and their count. Encoding
    the box's radii to JSON for their size and hash took ~10 s of a synthesis (measured).
    Other fields are encoded, and digested as JSON (SHA-256 and bytes) when oversized.
    """
    parts: list = []
    if _numbers(value, parts):
        count = sum(p.size for p in parts)
        if 2 * count > RECORD_LIMIT:
            data = np.ascontiguousarray(np.concatenate(parts), dtype="<f8")
            return {"omitted": "rebuilt from the scenario by verify", "numbers": count,
                    "float64_sha256": hashlib.sha256(memoryview(data)).hexdigest()}
    blob = dumps(value, indent=None, default=float).encode()
    if len(blob) > RECORD_LIMIT:
        return {"omitted": "rebuilt from the scenario by verify", "bytes": len(blob),
                "sha256": hashlib.sha256(blob).hexdigest()}
    return value


def _compact(check: dict) -> dict:
    """The robust check's record with its oversized uncertainty fields digested."""
    out = dict(check)
    out["uncertainty"] = [{key: _digest(value) for key, value in rec.items()}
                          for rec in check.get("uncertainty", ())]
    return out


def bearing_claims(sf, text: str, design, N: int, cert, record: dict,
                   comp: dict | None, comp_body: dict | None) -> dict[str, str]:
    """``filter.json``, ``robust.json`` (and ``compensation.json``) of a bearing synthesis.

    Parameters
    ----------
    sf : ScenarioFile
        The parsed bearing scenario file (:func:`~liftedilc.apps.amb.scenariofile.parse_scenario`).
    text : str
        The scenario file's text, stored in ``filter.json`` with its SHA-256.
    design : RobustDesign
        The design: its ``taps``, ``lead``, ``q_order``, ``q_cutoff_hz``, ``dt`` and
        ``Q_forward`` (and ``check`` when ``record`` has no ``"robust"`` entry).
    N : int
        The trial length the law was certified at.
    cert : Certificate
        The nominal certificate (``filter.json`` binds its ``certificate_sha256``).
    record : dict
        The design's record; its ``"robust"`` entry is the robust check's record
        (oversized uncertainty fields are stored as digests, :data:`RECORD_LIMIT`).
    comp : dict or None
        The compensation design, or None when there is none.
    comp_body : dict or None
        The body of ``compensation.json``, or None (no such file).

    Returns
    -------
    dict of str to str
        File name to sealed JSON text; ``robust.json`` and ``compensation.json`` bind the
        ``claim_sha256`` of ``filter.json``.

    Examples
    --------
    >>> import json, tomllib
    >>> from types import SimpleNamespace
    >>> import numpy as np
    >>> from liftedilc import certify
    >>> from liftedilc.apps.amb.claims import bearing_claims
    >>> from liftedilc.apps.amb.scenariofile import parse_scenario
    >>> from liftedilc.synthesis.robust_design import zero_phase_butterworth
    >>> text = 'preset = "tang2019-physical"\\n[trial]\\nN = 200\\n'
    >>> sf = parse_scenario(tomllib.loads(text))
    >>> Qf, _ = zero_phase_butterworth(2, 1000.0, dt=1e-5)
    >>> design = SimpleNamespace(taps=[0.5], lead=0, q_cutoff_hz=1000.0, q_order=2,
    ...                          dt=1e-5, Q_forward=Qf)
    >>> cert = certify(0.5 * np.eye(200))
    >>> files = bearing_claims(sf, text, design, 200, cert,
    ...                        {"robust": {"holds": True, "upper": 0.5, "members": []}},
    ...                        None, None)
    >>> sorted(files)
    ['filter.json', 'robust.json']
    >>> filt, rob = json.loads(files["filter.json"]), json.loads(files["robust.json"])
    >>> rob["binds"]["filter.json"] == filt["claim_sha256"]
    True
    >>> filt["scenario"]["tables"]["trial"], filt["law"]["q_cutoff"]
    ({'N': 200, 'dt': 1e-05}, 1000.0)
    """
    # record["robust"] is design.check.to_dict() (RobustDesign.to_dict; not rebuilt: its
    # box radii are ~1.4e7 numbers): digest its oversized fields once for both files
    # (each digest encodes ~290 MB of JSON).
    robust = _compact(record["robust"] if "robust" in record else design.check.to_dict())
    record = {**record, "robust": robust} if "robust" in record else record
    names = ["robust.json"] + ([] if comp_body is None else ["compensation.json"])
    filt = seal(FILTER_SCHEMA, {
        **record, "application": "amb", "claim_files": names, "law": law_section(design, N),
        "bearing": bearing_section(sf, text), "scenario": _generic_section(sf, N, design.lead),
        "binds": {"certificate.json": cert.to_dict()["certificate_sha256"]}})
    fhash = json.loads(filt)["claim_sha256"]
    files = {"filter.json": filt,
             "robust.json": seal(ROBUST_SCHEMA, {
                 "claim": "robust monotonic (frequency condition)",
                 **robust,
                 "recompute": {"decide": True}, "binds": {"filter.json": fhash}})}
    if comp_body is not None:
        files["compensation.json"] = seal(COMPENSATION_SCHEMA, {
            **comp_body, "binds": {"filter.json": fhash}})
    return files


def _scenario(filt: dict, where: str):
    from liftedilc.apps.amb.scenariofile import parse_scenario
    from liftedilc.errors import CertificateError

    b = filt.get("bearing") or {}
    text = b.get("text")
    if not isinstance(text, str) or hashlib.sha256(text.encode()).hexdigest() != b.get(
            "sha256"):
        raise CertificateError(f"{where}: the bearing scenario's text does not match its hash")
    import tomllib

    if roundtrip(tomllib.loads(text), default=str) != b.get("tables"):
        raise CertificateError(f"{where}: the bearing tables are not those of its text")
    return parse_scenario(tomllib.loads(text), source=b.get("source", where))


def check_filter(filt: dict, where: str) -> list[tuple]:
    """The stored Markov parameters are the nominal loop of the stored bearing scenario.

    Rebuilds the nominal loop from ``filt["bearing"]``, compares its ``N + lead + 1``
    setpoint-to-displacement Markov parameters with the stored impulse
    (:data:`IMPULSE_RTOL`), then recomputes a stored mode proof (:func:`check_mode_proof`).

    Parameters
    ----------
    filt : dict
        The parsed ``filter.json`` (its ``bearing``, ``law`` and ``scenario`` sections).
    where : str
        The file's name, the first word of each problem's text.

    Returns
    -------
    list of tuple
        The problems found, each ``(what, expected, found)``; empty when the claim holds.

    Raises
    ------
    CertificateError
        When the bearing scenario's text does not match its hash or its tables.

    Examples
    --------
    >>> import tomllib
    >>> from liftedilc.apps.amb.claims import bearing_section, check_filter
    >>> from liftedilc.apps.amb.scenariofile import parse_scenario
    >>> text = 'preset = "tang2019-physical"\\n[trial]\\nN = 200\\n'
    >>> bearing = bearing_section(parse_scenario(tomllib.loads(text)), text)
    >>> impulse = {"text": "t,h\\n0,0\\n1,0\\n2,0\\n"}  # 3 samples; N + lead + 1 = 203
    >>> check_filter({"bearing": bearing, "law": {"N": 200, "lead": 2},
    ...               "scenario": {"data": {"plant-impulse-nominal-loop.csv": impulse}}},
    ...              "filter.json")
    [('filter.json: nominal impulse', '3 samples', '203')]
    >>> from liftedilc.errors import CertificateError
    >>> try:
    ...     check_filter({"bearing": {**bearing, "text": text + "# edited"}}, "filter.json")
    ... except CertificateError as exc:
    ...     print(exc)
    filter.json: the bearing scenario's text does not match its hash
    """
    return start_check_filter(filt, where, background=False)()


def start_check_filter(filt: dict, where: str, *, background: bool = True):
    """:func:`check_filter` with its mode proof started in the background.

    The impulse is compared at once; the mode proof with the box (a minute) runs in worker
    processes while ``liftedilc verify`` checks the other claim files (the registered check
    of the bearing's ``filter.json``).

    Parameters
    ----------
    filt, where :
        As :func:`check_filter`.
    background : bool, optional
        ``False``: the proof runs when the result is asked for.

    Returns
    -------
    Pending
        ``finish() -> list of tuple``: the problems of :func:`check_filter`;
        ``finish.cancel()`` stops the background work.

    Examples
    --------
    >>> import tomllib
    >>> from liftedilc.apps.amb.claims import bearing_section, start_check_filter
    >>> from liftedilc.apps.amb.scenariofile import parse_scenario
    >>> text = 'preset = "tang2019-physical"\\n[trial]\\nN = 200\\n'
    >>> bearing = bearing_section(parse_scenario(tomllib.loads(text)), text)
    >>> impulse = {"text": "t,h\\n0,0\\n"}
    >>> start_check_filter({"bearing": bearing, "law": {"N": 200, "lead": 0},
    ...                     "scenario": {"data": {"plant-impulse-nominal-loop.csv": impulse}}},
    ...                    "filter.json")()
    [('filter.json: nominal impulse', '1 samples', '201')]
    """
    from liftedilc._forking import Pending

    sf = _scenario(filt, where)
    law = filt["law"]
    mine = _nominal_impulse(sf, int(law["N"]), int(law["lead"]))
    rec = filt["scenario"]["data"][_IMPULSE]
    theirs = np.loadtxt(rec["text"].splitlines()[1:], delimiter=",", ndmin=2)[:, 1]
    if theirs.shape != mine.shape:
        out = [(f"{where}: nominal impulse", f"{theirs.size} samples", f"{mine.size}")]
        return Pending(lambda: out)
    err = float(np.max(np.abs(theirs - mine)) / np.max(np.abs(mine)))
    if err > IMPULSE_RTOL:
        out = [(f"{where}: nominal impulse", "the bearing scenario's nominal loop",
                f"another plant (max relative difference {err:.3e})")]
        return Pending(lambda: out)
    return start_check_mode_proof(filt, sf, where, background=background)


#: Relative tolerance of a recomputed mode proof's bound against the stored one (the same
#: arithmetic; FFT and BLAS builds move the last digits).
MODE_PROOF_RTOL = 1e-7


def check_mode_proof(filt: dict, sf, where: str) -> list[tuple]:
    """Recompute ``figures.mode_band_proof`` (and its ``with_box`` part) for the stored law.

    The proofs of :func:`~liftedilc.apps.amb.mode_box.scenario_mode_proofs` are
    deterministic:
    the same scenario and law give the same bound, so a stored record that another law,
    scenario or hand wrote is found. ``with_box`` takes minutes (as in the synthesis).

    Parameters
    ----------
    filt : dict
        The parsed ``filter.json``: its ``law`` and ``figures.mode_band_proof`` (a claim
        without that figure has nothing to check).
    sf : ScenarioFile
        The bearing scenario rebuilt from ``filt["bearing"]``.
    where : str
        The file's name, the first word of each problem's text.

    Returns
    -------
    list of tuple
        The problems found, each ``(what, expected, found)``: a verdict or an ``upper``
        bound that differs from the recomputed one by more than :data:`MODE_PROOF_RTOL`.

    Examples
    --------
    A claim without a mode proof has nothing to recompute:

    >>> from liftedilc.apps.amb.claims import check_mode_proof
    >>> from liftedilc.apps.amb.scenariofile import parse_scenario
    >>> sf = parse_scenario({"preset": "tang2019-physical", "trial": {"N": 200}})
    >>> check_mode_proof({"law": {}, "figures": {}}, sf, "filter.json")
    []
    """
    return start_check_mode_proof(filt, sf, where, background=False)()


def start_check_mode_proof(filt: dict, sf, where: str, *, background: bool = True):
    """:func:`check_mode_proof`, the proof with the box started in worker processes.

    Parameters
    ----------
    filt, sf, where :
        As :func:`check_mode_proof`.
    background : bool, optional
        ``False``: the proof runs when the result is asked for.

    Returns
    -------
    Pending
        ``finish() -> list of tuple``: the problems of :func:`check_mode_proof`.

    Examples
    --------
    >>> from liftedilc.apps.amb.claims import start_check_mode_proof
    >>> from liftedilc.apps.amb.scenariofile import parse_scenario
    >>> sf = parse_scenario({"preset": "tang2019-physical", "trial": {"N": 200}})
    >>> start_check_mode_proof({"law": {}, "figures": {}}, sf, "filter.json")()
    []
    """
    from types import SimpleNamespace

    from liftedilc._forking import Pending
    from liftedilc.apps.amb.mode_box import start_scenario_mode_proofs

    stored = (filt.get("figures") or {}).get("mode_band_proof")
    if stored is None:
        return Pending(lambda: [])
    law = filt["law"]
    design = SimpleNamespace(q_order=int(law["q_order"]), q_cutoff_hz=float(law["q_cutoff"]),
                             dt=float(law["dt"]), taps=np.asarray(law["taps"], float),
                             lead=int(law["lead"]))
    o = sf.synthesis
    if "with_box" not in stored:
        o = dataclasses.replace(o, mode_box_participation=None)
    pending = start_scenario_mode_proofs(o, sf.scenario, design, lambda m: None,
                                         background=background)
    return Pending(lambda: _mode_problems(stored, pending(), where),
                   pending.cancel if pending.background else None)


def _mode_problems(stored: dict, mine: dict | None, where: str) -> list[tuple]:
    out = []
    for key, a, b in (("", stored, mine), (".with_box", stored.get("with_box"),
                                           (mine or {}).get("with_box"))):
        if a is None and b is None:
            continue
        if a is None or b is None or bool(a["holds"]) != bool(b["holds"]) or not _close(
                a["upper"], b["upper"]):
            out.append((f"{where}: figures.mode_band_proof{key}",
                        "the proof recomputed for the stored law: "
                        + ("none" if b is None else f"holds {b['holds']}, upper "
                           f"{b['upper']:.9g}"),
                        "none" if a is None else f"holds {a['holds']}, upper "
                        f"{a['upper']:.9g}"))
    return out


def _close(a, b) -> bool:
    a, b = float(a), float(b)
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= MODE_PROOF_RTOL * max(abs(a), abs(b))


def synthesis_loops(sf):
    """The nominal loop and the members of the synthesis's uncertainty (scenario's controller).

    Shared by ``synthesize`` and the verification of its ``robust.json``.

    Parameters
    ----------
    sf : ScenarioFile
        The parsed bearing scenario: its ``[plant]``/``[design]`` (the loop) and
        ``[synthesis]`` (the mass, resistance, amplifier and loop-delay members).

    Returns
    -------
    nominal : BearingLoop
        The nominal loop (:func:`~liftedilc.apps.amb.robust.bearing_loop`).
    loops : list of BearingLoop
        The members (:func:`~liftedilc.apps.amb.robust.bearing_members`); the nominal
        mass and resistance are always among them.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.apps.amb.claims import synthesis_loops
    >>> from liftedilc.apps.amb.scenariofile import parse_scenario
    >>> sf = parse_scenario({"preset": "tang2019-physical", "trial": {"N": 200}})
    >>> nominal, loops = synthesis_loops(sf)
    >>> [m.label for m in loops]  # doctest: +NORMALIZE_WHITESPACE
    ['mass x1, R x1, loop delay 1', 'mass x1, R x1, amplifier 5 kHz',
     'mass x1, R x1, amplifier 5 kHz, loop delay 1']
    >>> round(float(ct.dcgain(nominal.setpoint_to_x)), 4)  # setpoint to displacement
    1.0153
    """
    from liftedilc.apps.amb.robust import bearing_loop, bearing_members

    sc, o = sf.scenario, sf.synthesis
    kw = {"params": sc.params, "dt": sc.dt, "feedback": sc.feedback}
    nominal = bearing_loop(**kw)
    masses = sorted({*(o.robust_mass or ()), 1.0})
    resistances = sorted({*(o.robust_resistance or ()), 1.0})
    loops = bearing_members(masses=masses, resistances=resistances,
                            amplifier_hz=o.amplifier_hz, loop_delay=o.loop_delay, **kw)
    return nominal, loops


def _uncertainty(sf):
    """The synthesis's uncertainty model, rebuilt by the same calls."""
    from liftedilc.apps.amb.box import scenario_box
    from liftedilc.apps.amb.robust import bearing_uncertainty
    sc, o = sf.scenario, sf.synthesis
    nominal, loops = synthesis_loops(sf)
    unc, loops, _ = scenario_box(o, sc, loops, lambda m: None)
    if unc is None:
        unc = bearing_uncertainty(loops, lag_hz=o.lag_hz, dt=sc.dt, nominal=nominal,
                                  ilc_delay=o.ilc_delay)
    return nominal, tuple(unc)


def check_robust(doc: dict, filt: dict, where: str) -> list[tuple]:
    """Recompute the robust condition of the filter's law over the rebuilt uncertainty.

    Parameters
    ----------
    doc : dict
        The parsed ``robust.json``: its ``holds``, ``upper``, ``members`` and
        ``recompute.decide``.
    filt : dict
        The parsed ``filter.json`` it binds (its ``bearing`` and ``law``).
    where : str
        The file's name, the first word of each problem's text.

    Returns
    -------
    list of tuple
        The problems found, each ``(what, stored, recomputed)``: the verdict, the bound
        (:data:`~liftedilc.scenario.claims.ROBUST_RTOL`) and the number of members.

    Examples
    --------
    A claim that states a bound of 0 for a law ``L = 0.5`` is refused with the
    recomputed bound:

    >>> import tomllib
    >>> from liftedilc.apps.amb.claims import bearing_section, check_robust
    >>> from liftedilc.apps.amb.scenariofile import parse_scenario
    >>> text = 'preset = "tang2019-physical"\\n[trial]\\nN = 200\\n'
    >>> filt = {"bearing": bearing_section(parse_scenario(tomllib.loads(text)), text),
    ...         "law": {"q_order": 2, "q_cutoff": 1000.0, "dt": 1e-5, "taps": [0.5],
    ...                 "lead": 0}}
    >>> rows = check_robust({"holds": True, "upper": 0.0, "members": []}, filt,
    ...                     "robust.json")
    >>> [(what, stored) for what, stored, _ in rows]
    [('robust.json: holds', True), ('robust.json: upper', 0.0), ('robust.json: members', 0)]
    >>> rows[0][2], round(rows[1][2], 3), rows[2][2]
    (False, 1.541, 8)
    """
    from liftedilc.robust import robust_condition
    from liftedilc.scenario.claims import _compare_check
    from liftedilc.synthesis.robust_design import zero_phase_butterworth

    sf = _scenario(filt, "filter.json")
    law = filt["law"]
    nominal, unc = _uncertainty(sf)
    _, qf = zero_phase_butterworth(law["q_order"], law["q_cutoff"], dt=law["dt"],
                                   notches=[tuple(n) for n in law.get("q_notches", ())])
    chk = robust_condition(nominal.setpoint_to_x, qf,
                           (np.asarray(law["taps"], float), int(law["lead"])), unc,
                           dt=law["dt"], margins=False,
                           decide=bool(doc.get("recompute", {}).get("decide", True)))
    return _compare_check(doc, chk, where)


def check_compensation(doc: dict, filt: dict, where: str) -> list[tuple]:
    """DC gain against ``-R/k_i`` and the FFT peak of ``|T_f|`` against the stated bound.

    Parameters
    ----------
    doc : dict
        The parsed ``compensation.json``: its ``taps``, ``gain_sup_bound`` and
        ``gain_bound``.
    filt : dict
        The parsed ``filter.json`` it binds (its ``bearing`` section gives ``R`` and
        ``k_i``).
    where : str
        The file's name, the first word of each problem's text.

    Returns
    -------
    list of tuple
        The problems found, each ``(what, expected, found)``: ``sum(taps)`` off
        ``-R/k_i`` by more than :data:`DC_RTOL`, or a 2^16-point FFT peak of the taps above
        ``gain_sup_bound`` (or that bound above ``gain_bound``).

    Examples
    --------
    >>> import tomllib
    >>> from liftedilc.apps.amb.claims import bearing_section, check_compensation
    >>> from liftedilc.apps.amb.scenariofile import parse_scenario
    >>> text = 'preset = "tang2019-physical"\\n[trial]\\nN = 200\\n'
    >>> sf = parse_scenario(tomllib.loads(text))
    >>> filt = {"bearing": bearing_section(sf, text)}
    >>> k = -sf.scenario.params.resistance / sf.scenario.params.ki
    >>> round(k, 6)
    -0.016707
    >>> check_compensation({"taps": [k / 2, k / 2], "gain_sup_bound": abs(k),
    ...                     "gain_bound": 10.0}, filt, "compensation.json")
    []
    >>> rows = check_compensation({"taps": [k, k], "gain_sup_bound": abs(k),
    ...                            "gain_bound": 10.0}, filt, "compensation.json")
    >>> [what for what, _, _ in rows]
    ['compensation.json: sum(taps)', 'compensation.json: sup |T_f|']
    """
    sf = _scenario(filt, "filter.json")
    p = sf.scenario.params
    taps = np.asarray(doc["taps"], float)
    out = []
    exact = -p.resistance / p.ki
    if abs(taps.sum() - exact) > DC_RTOL * abs(exact):
        out.append((f"{where}: sum(taps)", f"-R/k_i = {exact:.12g}", f"{taps.sum():.12g}"))
    peak = float(np.max(np.abs(np.fft.rfft(taps, 2**16))))
    sup = float(doc["gain_sup_bound"])
    if peak > sup or sup > float(doc["gain_bound"]) * (1 + 1e-12):
        out.append((f"{where}: sup |T_f|", f"<= {sup:.6g} <= {doc['gain_bound']}",
                    f"max on 2^16 points {peak:.6g}"))
    return out


register_application("amb", start_check_filter)
register_checker("robust.json", ROBUST_SCHEMA, check_robust)
register_checker("compensation.json", COMPENSATION_SCHEMA, check_compensation)

__all__ = ["ROBUST_SCHEMA", "COMPENSATION_SCHEMA", "IMPULSE_RTOL", "bearing_claims", "MAP_TABLES",
           "init_bearing_design", "synthesis_loops",
           "check_filter", "start_check_filter", "check_mode_proof", "start_check_mode_proof",
           "MODE_PROOF_RTOL", "check_robust", "check_compensation"]


#: The bearing tables that define the design's lifted map and uncertainty (``[report]``,
#: ``[limits]``, ``[noise]``, ``[reference]`` and the name are the run's, not the design's).
MAP_TABLES = ("preset", "plant", "design", "synthesis", "schema")


def _mismatch(stored: dict, mine: dict) -> list[str]:
    out = [f"[{t}]" if isinstance(mine.get(t, stored.get(t)), dict) else t
           for t in MAP_TABLES if stored.get(t) != mine.get(t)]
    for key in ("N", "dt"):
        a = mine.get("trial", {}).get(key)
        b = stored.get("trial", {}).get(key)
        if a != b:
            out.append(f"[trial] {key} ({a!r} here, {b!r} in the design)")
    return out


def init_bearing_design(scenario, design, out, *, progress=None) -> dict:
    """``liftedilc init BEARING.toml --design DIR --out RUN``: run the certified law.

    ``DIR`` (a bearing ``synthesize`` folder) is verified first (every claim recomputed,
    :func:`~liftedilc.scenario.claims.verify_folder`); ``BEARING.toml`` must define the same
    bearing, loop and uncertainty (:data:`MAP_TABLES`, ``[trial]`` N and dt). The run is the
    generic one on the design's stored lifted map (the nominal loop's Markov parameters),
    its ``[law]`` the certified Q-filtered law, its certificate the folder's; ``[noise]
    sigma`` of ``BEARING.toml`` sets the alarm level.

    Raises
    ------
    DesignNotVerified
        When the folder does not verify (nothing is written).
    RunError
        When ``out`` exists, the folder is not a bearing design, or it was designed for
        another scenario (the differing tables named).

    Parameters
    ----------
    scenario : path
        The bearing scenario file (``BEARING.toml``).
    design : path
        The bearing ``synthesize`` folder.
    out : path
        The run folder to create; it must not exist.
    progress : callable, optional
        Called with a message at each step (verification, trials).

    Returns
    -------
    dict
        The run record (``run.json``, :func:`~liftedilc.scenario.designrun.run_certified_law`).

    Examples
    --------
    An existing run folder is refused before anything is computed:

    >>> import pathlib, tempfile
    >>> from liftedilc.apps.amb.claims import init_bearing_design
    >>> from liftedilc.scenario.trials import RunError
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> try:
    ...     init_bearing_design("examples/scenario.toml", d / "design", d)
    ... except RunError:
    ...     print("refused")
    refused
    >>> sorted(p.name for p in d.iterdir())
    []
    >>> record = init_bearing_design("BEARING.toml", "DIR", d / "run")  # doctest: +SKIP
    """
    from liftedilc.apps.amb.scenariofile import load_scenario
    from liftedilc.errors import CertificateError
    from liftedilc.scenario.claims import DesignNotVerified, law_scenario, load_design
    from liftedilc.scenario.designrun import run_certified_law
    from liftedilc.scenario.trials import RunError, refuse_existing_run

    refuse_existing_run(out)
    sf = load_scenario(scenario)
    try:
        folder = load_design(design, progress=progress)
    except DesignNotVerified:
        raise
    except CertificateError as exc:
        raise RunError(" ".join(str(exc).split()) + "; nothing was written") from exc
    filt = folder.filter
    if filt.get("application") != "amb":
        raise RunError(f"{design} is not a bearing synthesize folder (a generic design runs "
                       "with a generic scenario file); nothing was written")
    diff = _mismatch(filt["bearing"]["tables"], roundtrip(sf.raw, default=str))
    if diff:
        raise RunError(f"{design} was designed for another scenario than {scenario}: "
                       f"{', '.join(diff)} differ; nothing was written")
    sc = law_scenario(filt, "filter.json")
    sigma = float(sf.raw.get("noise", {}).get("sigma", 0.0))
    lead = int(filt["law"]["lead"])
    channel = (f"ILC input u: correction added to the inner loop's setpoint [m], samples "
               f"{-lead}..{sc.N - 1} (pre-actuated: {lead} samples before the error window); "
               f"error e = r - y, rotor displacement [m], samples 1..{sc.N}")
    return run_certified_law(sc, folder, design, out, scenario, progress=progress,
                             sigma=sigma, channel=channel)
