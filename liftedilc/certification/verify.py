"""Verification of a certificate: recompute it from its stored inputs and compare."""

from __future__ import annotations

import dataclasses
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from liftedilc.errors import CertificateError
from liftedilc.operators.base import as_operator
from liftedilc.operators.statespace import MARKOV_POLICIES, markov_policy

from ._operator import COMPOSITE_ROUTES, composite_route
from .certificate import (
    SCHEMA_1,
    VERIFY_RTOL,
    Certificate,
    _check_structure,
    _decode,
    _operator_hash,
    _parse,
    _read,
    content_hash,
    operator_from_record,
)
from .tolerances import (
    BLOCK_SVD_FACTOR,
    DENSE_SVD_FACTOR,
    FFT_ROUNDING_FACTOR,
    GRID_RTOL,
    LANCZOS_MAXITER,
    LANCZOS_RTOL,
    MARKOV_ROUNDING_FACTOR,
    MAX_GRID,
    TAIL_RTOL,
    TAIL_SAFETY,
)
from .verdict import certify, decide
from .witness import rebuild_witness


@dataclass
class Verification:
    """Outcome of :func:`verify_certificate`: ``ok`` and what was checked or disagrees.

    ``mismatches`` lists ``(field, stored, recomputed)``; truthiness is ``ok``.
    :meth:`report` prints it.

    Parameters
    ----------
    ok : bool
        Whether every check agrees.
    checked : list of str
        The names of the checks made.
    mismatches : list of tuple
        ``(field, stored, recomputed)`` for each disagreement.
    recomputed : Certificate or None
        The certificate recomputed from the stored inputs (``None`` when the recomputation
        was not reached).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification import certify, verify_certificate
    >>> v = verify_certificate(certify(np.diag([0.5, 0.25])))
    >>> bool(v), v.mismatches
    (True, [])
    >>> v.report()
    'certificate verified: ... checks agree'
    """

    ok: bool
    checked: list = field(default_factory=list)
    mismatches: list = field(default_factory=list)
    recomputed: Certificate | None = field(default=None, repr=False)

    def __bool__(self) -> bool:
        return self.ok

    def report(self) -> str:
        """One line when everything agrees, else one line per mismatch (what ``verify`` prints).

        Returns
        -------
        str
            The report.
        """
        if self.ok:
            return f"certificate verified: {len(self.checked)} checks agree"
        lines = ["certificate does NOT verify:"]
        for name, stored, new in self.mismatches:
            lines.append(f"  {name}: stored {stored!r}, recomputed {new!r}")
        return "\n".join(lines)


def _close(a, b, rtol: float) -> bool:
    if a is None or b is None:
        return a is None and b is None
    a, b = float(a), float(b)
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= rtol * max(abs(a), abs(b)) + 1e-300


def verify_certificate(source, *, operator=None, rtol: float = VERIFY_RTOL) -> Verification:
    """Re-check a certificate from its stored inputs (or a given ``operator``).

    Checks the content hash, the operator hash, the verdict logic on the stored numbers,
    and recomputes the certificate (same options and tolerances, the library's safety
    factors) and the witness from its vector or generator. Every field that carries a
    meaning must match the recomputation (numbers to ``rtol``, relative; stored upper
    bounds must be at least, stored lower bounds at most, the recomputed ones); unknown
    fields are rejected. Only free text (``label``, notes after the certifier's own),
    timings, versions and the creation time are not checked.

    What it proves: the stored numbers and verdict follow from the stored (or given)
    operator with this library. What it cannot prove: who wrote the file (the hash has no
    key, anyone can recompute it), nor that the stored operator is the machine's.

    Parameters
    ----------
    source : path, JSON string, dict or Certificate
        The certificate: a file path, its JSON text, its encoded dict
        (:meth:`Certificate.to_dict`) or the object.
    operator : LiftedOperator or ndarray, optional
        The operator, when the certificate does not store it (its hash must match).
    rtol : float
        Relative tolerance of the comparison of recomputed numbers
        (:data:`~liftedilc.certification.certificate.VERIFY_RTOL`).

    Returns
    -------
    Verification
        Truthy when everything agrees; ``.mismatches`` names what does not.

    Raises
    ------
    CertificateError
        If the source cannot be read or parsed (corrupted file, wrong schema, missing
        fields, a field of the wrong type), is of an unsupported type, or stores
        tolerances that would make the recomputation unbounded.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification import certify, verify_certificate
    >>> from liftedilc.operators import CausalToeplitz
    >>> cert = certify(CausalToeplitz(0.5 * 0.5 ** np.arange(20)))
    >>> bool(verify_certificate(cert.to_json()))
    True
    >>> d = cert.to_dict(); d["norm"]["upper"] = 0.5
    >>> [m[0] for m in verify_certificate(d).mismatches]
    ['certificate_sha256', 'norm.lower <= norm.upper', 'norm.upper']
    """
    if isinstance(source, Certificate):
        enc = source.to_dict()
    elif isinstance(source, dict):
        enc = source
    elif isinstance(source, str) and source.lstrip().startswith("{"):
        enc = _parse(source, "<string>")
    elif isinstance(source, (str, os.PathLike)):
        enc = _read(source)
    else:
        raise CertificateError(f"cannot verify a {type(source).__name__}; give a path, a JSON "
                               "string, a dict or a Certificate")
    _check_structure(enc)
    try:
        return _verify(enc, operator, rtol)
    except CertificateError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
        # A field of the wrong type or a missing entry: the file is corrupted, not a
        # certificate that disagrees; say which.
        raise CertificateError(
            f"corrupted certificate: {type(exc).__name__}: {exc}") from exc


class _Checks:
    """What has been checked and what disagrees, in order."""

    def __init__(self):
        self.checked: list = []
        self.mismatches: list = []

    def check(self, name: str, ok: bool, stored=None, recomputed=None, *, label=None) -> None:
        self.checked.append(name)
        if not ok:
            self.mismatches.append((label or name, stored, recomputed))

    def close(self, name: str, stored, recomputed, rtol: float) -> None:
        self.check(name, _close(stored, recomputed, rtol), stored, recomputed)


def _check_hashes(enc: dict, cert: Certificate, op, acc: _Checks) -> None:
    stored_hash = enc.get("certificate_sha256")
    acc.check("certificate_sha256", content_hash(enc) == stored_hash, stored_hash,
              content_hash(enc))
    rec = cert.operator
    data = op.record_data()
    h = None if data is None else _operator_hash(op.kind, int(op.N), data)
    acc.check("operator.sha256", data is None or h == rec.get("sha256"), rec.get("sha256"), h)


def _check_stored_logic(cert: Certificate, acc: _Checks) -> None:
    """The verdict follows from the stored numbers, and they are ordered."""
    sr = cert.spectral_radius
    v_logic, _ = decide(sr.get("lower"), sr.get("upper"), cert.lower, cert.upper)
    acc.check("verdict logic", v_logic == cert.verdict, cert.verdict, v_logic,
              label="verdict (from the stored numbers)")
    acc.check("bounds ordered", cert.lower <= cert.upper, cert.lower, cert.upper,
              label="norm.lower <= norm.upper")


#: Safety factors that make the bounds rigorous: a certificate may not weaken them below
#: the library's, and the recomputation uses the library's at least.
SAFETY_FLOORS = {"dense_factor": DENSE_SVD_FACTOR, "fft_rounding_factor": FFT_ROUNDING_FACTOR,
                 "tail_safety": TAIL_SAFETY, "markov_rounding_factor": MARKOV_ROUNDING_FACTOR,
                 "block_svd_factor": BLOCK_SVD_FACTOR}


#: How much tighter than the library's defaults a stored tolerance may be, for verify to
#: run it. The stored tolerances set the recomputation's work; without a limit a file with
#: ``grid_rtol = 1e-300, max_grid = 2**26`` makes verify run for minutes.
TIGHTEN_LIMIT = 1e3

#: The work settings a certificate may ask verify to run: ``(key, kind, limit)``; a lower
#: limit for relative tolerances (tighter means more work), an upper one for grid sizes and
#: iteration counts. Within them, the recomputation costs at most
#: :data:`VERIFY_WORK_FACTOR` times a certification with the defaults (measured on
#: resonant maps, zeta = 0.01 and 0.001, N = 3000: 3.5x, 2.0x).
WORK_LIMITS = (("grid_rtol", "min", GRID_RTOL / TIGHTEN_LIMIT),
               ("tail_rtol", "min", TAIL_RTOL / TIGHTEN_LIMIT),
               ("lanczos_rtol", "min", LANCZOS_RTOL / TIGHTEN_LIMIT),
               ("max_grid", "max", MAX_GRID),
               ("lanczos_maxiter", "max", LANCZOS_MAXITER),
               ("power_iterations", "max", 16))

#: The stated bound on verify's work relative to a default certification (see
#: :data:`WORK_LIMITS`).
VERIFY_WORK_FACTOR = 4


def check_work_limits(tolerances) -> None:
    """Refuse stored tolerances that would make the recomputation unbounded.

    Parameters
    ----------
    tolerances : Mapping
        A certificate's ``tolerances`` section; keys without a limit are not checked.

    Raises
    ------
    CertificateError
        Naming the tolerance, its stored value and the limit.

    Examples
    --------
    >>> from liftedilc.certification.verify import check_work_limits
    >>> check_work_limits({"grid_rtol": 1e-9, "max_grid": 2**22})
    >>> try:
    ...     check_work_limits({"grid_rtol": 1e-300})
    ... except ValueError as exc:
    ...     print(str(exc)[:62])
    tolerances.grid_rtol = 1e-300 is below the verification limit
    """
    for key, kind, limit in WORK_LIMITS:
        if key not in tolerances:
            continue
        val = tolerances[key]
        if isinstance(val, bool) or not isinstance(val, (int, float)) or val != val:
            raise CertificateError(f"corrupted certificate: tolerances.{key} = {val!r} is "
                                   "not a number; the certificate is refused")
        if kind == "min" and not val >= limit:
            raise CertificateError(
                f"tolerances.{key} = {val:g} is below the verification limit {limit:g} (the "
                f"library's default / {TIGHTEN_LIMIT:g}): verify would run without bound; the "
                "certificate is refused")
        if kind == "max" and not val <= limit:
            raise CertificateError(
                f"tolerances.{key} = {val:g} is above the verification limit {limit:g}: "
                "verify would run without bound; the certificate is refused")


def _recompute(cert: Certificate, op, acc: _Checks) -> Certificate:
    tol, opts = cert.tolerances, cert.options
    check_work_limits(tol)
    acc.checked.append("safety factors")
    for key, floor in SAFETY_FLOORS.items():
        if key in tol and not float(tol[key]) >= floor:
            acc.mismatches.append((f"tolerances.{key} (below the library's {floor:g})",
                                   tol[key], floor))
    dense_factor = max(float(tol["dense_factor"]), SAFETY_FLOORS["dense_factor"])
    exact = cert.norm.get("exact_map")
    if exact is not None:
        # The exact map's enclosure is recomputed from its stored plant and weights.
        from .exact_map import enclosure_from_record

        exact = enclosure_from_record(exact)
    return certify(op, dense=opts.get("dense", "auto"), lanczos=opts.get("lanczos", "auto"),
                   witness=opts.get("witness", True), sup=opts.get("sup", "auto"),
                   dense_factor=dense_factor, tail_rtol=tol["tail_rtol"],
                   grid_rtol=tol["grid_rtol"], max_grid=int(tol["max_grid"]),
                   lanczos_rtol=tol["lanczos_rtol"],
                   lanczos_maxiter=int(tol["lanczos_maxiter"]),
                   power_iterations=int(tol["power_iterations"]),
                   store_inputs=bool(cert.operator.get("stored", False)), label=cert.label,
                   evidence=opts.get("evidence", "all"), exact_norm=exact)


def _compare(cert: Certificate, new: Certificate, acc: _Checks, rtol: float) -> None:
    acc.check("verdict", new.verdict == cert.verdict, cert.verdict, new.verdict)
    sr, nsr = cert.spectral_radius, new.spectral_radius
    pairs = [("norm.upper", cert.norm.get("upper"), new.norm.get("upper")),
             ("spectral_radius.value", sr.get("value"), nsr.get("value")),
             ("spectral_radius.lower", sr.get("lower"), nsr.get("lower")),
             ("spectral_radius.upper", sr.get("upper"), nsr.get("upper"))]
    for sec in ("frequency_bound", "sup_bound"):
        a, b = getattr(cert, sec), getattr(new, sec)
        if (a is None) != (b is None):
            acc.mismatches.append((sec, a is not None, b is not None))
        elif a is not None:
            pairs += [(f"{sec}.upper", a.get("upper"), b.get("upper")),
                      (f"{sec}.grid_max", a.get("grid_max"), b.get("grid_max"))]
    for name, key in (("dense", "value"), ("dense", "upper"), ("lanczos", "value")):
        a, b = cert.norm.get(name), new.norm.get(name)
        if (a is None) != (b is None):
            acc.mismatches.append((f"norm.{name}", a is not None, b is not None))
        elif a is not None:
            pairs.append((f"norm.{name}.{key}", a.get(key), b.get(key)))
    for name, a, b in pairs:
        acc.close(name, a, b, rtol)


#: Witness generators that are replayed from their parameters (no stored vector needed).
_REPLAYABLE = frozenset({"sinusoid", "block_sinusoid"})

#: Slack of the one-sided comparison of a stored lower bound with its re-evaluation:
#: the replay on another machine may round the last bits differently (the witness's own
#: allowance covers rounding of ``||T v||`` many times over).
_REPLAY_SLACK = 8 * np.finfo(float).eps


def _replay(name: str, w: Mapping, op, vector, acc: _Checks, rtol: float):
    """Re-evaluate one stored witness for what it proves; the rebuilt Witness, or None."""
    try:
        rw = rebuild_witness(op, dict(w["generator"]), vector)
    except (KeyError, ValueError, TypeError) as exc:
        acc.mismatches.append((name, "stored witness", f"cannot rebuild: {exc}"))
        return None
    lower = w.get("lower")
    ok = _close(lower, rw.lower, rtol) and float(lower) <= rw.lower * (1 + _REPLAY_SLACK)
    acc.check(f"{name}.lower", ok, lower, rw.lower)
    for key in ("ratio", "allowance"):
        same = _close(w.get(key), getattr(rw, key), rtol)
        if key == "ratio" and not same:
            same = _ratios_agree(w, {"ratio": rw.ratio, "allowance": rw.allowance})
        acc.check(f"{name}.{key}", same, w.get(key), getattr(rw, key))
    if vector is None:
        # A replayed generator must be the one the witness was built from: same fields.
        out: list = []
        _same(f"{name}.generator", _plain(w["generator"]), _plain(rw.generator), rtol, out)
        acc.mismatches.extend(out)
        acc.check(f"{name}.method", _same_text(str(w.get("method")), rw.method, rtol),
                  w.get("method"), rw.method)
    return rw


def _plain(obj):
    """A frozen section as plain dicts and lists (for :func:`_same`)."""
    if isinstance(obj, Mapping):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, tuple | list):
        return [_plain(v) for v in obj]
    return obj


def _check_witnesses(cert: Certificate, new: Certificate, op, acc: _Checks,
                     rtol: float) -> float:
    """Every stored witness re-checked for what it proves; returns the best proven lower.

    A witness is a unit vector ``v`` with ``||T|| >= ||T v|| - allowance``: it is re-checked
    by re-evaluating ``||T v||`` for the stored vector or generator, within ``rtol``, not by
    re-running the search that found it (a search lands on a frequency a few ulps away on
    another numpy/scipy). Witnesses with neither vector nor replayable generator (the
    Ritz vector in the list) are compared with the recomputation's witness of that kind.
    """
    acc.checked += ["witness", "witnesses"]
    best = -math.inf
    kinds = [w["generator"].get("kind") for w in cert.witnesses]
    new_kinds = [w["generator"].get("kind") for w in new.witnesses]
    acc.check("witnesses (kinds)", kinds == new_kinds, kinds, new_kinds)
    if cert.witness is not None:
        w = cert.witness
        vector = w.get("vector")
        replayable = w["generator"].get("kind") in _REPLAYABLE
        rw = _replay("witness", w, op, None if replayable else vector, acc, rtol)
        if rw is not None:
            best = rw.lower
        if not replayable:
            same = [x for x in new.witnesses if x["generator"].get("kind")
                    == w["generator"].get("kind")]
            out: list = []
            _same("witness", {k: v for k, v in _plain(w).items() if k in ("method", "generator")},
                  {k: v for k, v in _plain(same[0]).items() if k in ("method", "generator")}
                  if same else {}, rtol, out)
            acc.mismatches.extend(out)
    elif new.witness is not None:
        acc.mismatches.append(("witness", None, "a witness"))
    for i, w in enumerate(cert.witnesses):
        if w["generator"].get("kind") in _REPLAYABLE:
            rw = _replay(f"witnesses[{i}]", w, op, None, acc, rtol)
            if rw is not None:
                best = max(best, rw.lower)
        elif i < len(new.witnesses):
            out = []
            _same(f"witnesses[{i}]", _plain(w), _plain(new.witnesses[i]), rtol, out)
            acc.mismatches.extend(out)
    return best


def _check_lower(cert: Certificate, new: Certificate, best: float, acc: _Checks,
                 rtol: float) -> Certificate:
    """``norm.lower`` proven by the recomputation or by a re-checked stored witness.

    Returns the recomputation with that lower bound (and the verdict :func:`decide` gives
    on it): what the evidence in the file and the recomputation prove together.
    """
    stored, method = cert.norm.get("lower"), cert.norm.get("lower_method")
    exact = new.norm.get("exact_map")
    if exact is not None:
        # A witness bounds the formed matrix's norm only: not above the exact map's lower.
        best = min(best, float(exact["lower"]))
    candidates = [(new.lower, new.norm.get("lower_method"))]
    if cert.witness is not None and best >= new.lower:
        candidates.append((best, cert.witness.get("method")))
    ok = any(_close(stored, v, rtol) and float(stored) <= v * (1 + _REPLAY_SLACK)
             and _same_text(str(method), str(m), rtol) for v, m in candidates)
    acc.check("norm.lower", ok, stored, max(v for v, _ in candidates))
    if not best > new.lower:
        return new
    sr = new.spectral_radius
    verdict, reason = decide(sr.get("lower"), sr.get("upper"), best, new.upper)
    norm = dict(_plain(new.norm), lower=best, lower_method=cert.witness.get("method"))
    return dataclasses.replace(new, verdict=verdict, reason=reason, norm=norm)


#: Fields that carry no claim: free text, provenance, the hash itself (checked above).
_UNCHECKED = frozenset({"certificate_sha256", "timings", "versions", "created", "notes",
                        "label", "witness", "witnesses", "norm.lower", "norm.lower_method"})

#: How a frequency bound was obtained (grid size, remainder and rounding terms, method
#: text). Checked strictly when this version's engine describes its work in the same words;
#: a certificate written by another bound engine (another grid, another cell bound) states
#: other details, and then only its claim, ``upper``, is re-proven (one-sidedly).
_ENGINE_DETAIL = ("grid_size", "remainder", "rounding", "method")


def _other_engine_details(enc: Mapping, new: Certificate, out: list) -> list:
    """``out`` without the engine details when the bounds were written by another engine."""
    sections = ("frequency_bound", "sup_bound")
    other = False
    for sec in sections:
        a, b = enc.get(sec), getattr(new, sec)
        if isinstance(a, Mapping) and b is not None:
            # The same engine says the same words (its numbers may differ in the last bits).
            other |= _NUMBER.sub("#", str(a.get("method"))) != _NUMBER.sub(
                "#", str(b.get("method")))
    skip = {f"{sec}.{key}" for sec in sections for key in _ENGINE_DETAIL} if other else set()
    return [m for m in out if m[0] not in skip]

#: Stored bounds compared one-sidedly: an upper bound is accepted only if it is at least
#: the recomputed (proven) one, a lower bound only if it is at most the recomputed one.
_UPPER = frozenset({"norm.upper", "frequency_bound.upper", "frequency_bound.poly_upper",
                    "sup_bound.upper", "sup_bound.poly_upper", "spectral_radius.upper",
                    "norm.dense.upper", "norm.exact_map.upper",
                    "norm.exact_map.s_min_upper"})
_LOWER = frozenset({"norm.lower", "witness.lower", "spectral_radius.lower",
                    "norm.exact_map.lower", "norm.exact_map.s_min_lower"})


def _same(path: str, a, b, rtol: float, out: list) -> None:
    """Every field of the stored (encoded) ``a`` against the recomputed ``b``."""
    if isinstance(a, dict) and isinstance(b, dict) and "__ndarray__" not in a:
        for key in sorted(set(a) | set(b)):
            sub = f"{path}.{key}" if path else key
            if sub in _UNCHECKED:
                continue
            if key not in b:
                out.append((sub, a[key], "unknown field"))
            elif key not in a:
                out.append((sub, "missing", b[key]))
            else:
                _same(sub, a[key], b[key], rtol, out)
        return
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append((path, f"{len(a)} entries", f"{len(b)} entries"))
            return
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(f"{path}[{i}]", x, y, rtol, out)
        return
    ok = _field_ok(path, _decode(a), _decode(b), rtol)
    if not ok:
        out.append((path, _decode(a), _decode(b)))


def _field_ok(path: str, a, b, rtol: float) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        if a.shape != b.shape:
            return False
        scale = float(np.max(np.abs(b))) if b.size else 0.0
        return bool(np.all(np.abs(a - b) <= rtol * scale))
    if isinstance(a, str) and isinstance(b, str):
        return _same_text(a, b, rtol)
    if isinstance(a, bool) or isinstance(b, bool) or isinstance(a, str) or a is None \
            or b is None:
        return a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        if not _close(a, b, rtol):
            return False
        # One-sided: a bound is proven only as far as this recomputation proves it, up to
        # the recomputation's own last-bit rounding (another BLAS rounds the SVD or FFT a
        # few ulps apart; every bound carries a safety factor of at least 2 on a rounding
        # allowance of at least N eps, far above _REPLAY_SLACK).
        if path in _UPPER:
            return float(a) >= float(b) * (1 - _REPLAY_SLACK)
        if path in _LOWER:
            return float(a) <= float(b) * (1 + _REPLAY_SLACK)
        return True
    return a == b


_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _same_text(a: str, b: str, rtol: float) -> bool:
    """Method strings and reasons: the same words, their numbers equal to ``rtol``.

    The numbers quoted in a text are rounded copies of numeric fields, each compared on
    its own (bounds one-sidedly); a text differs only in what it says.
    """
    if a == b:
        return True
    na, nb = _NUMBER.findall(a), _NUMBER.findall(b)
    if _NUMBER.sub("#", a) != _NUMBER.sub("#", b) or len(na) != len(nb):
        return False
    return all(_close(float(x), float(y), rtol) for x, y in zip(na, nb, strict=True))


_WITNESS_RATIO = re.compile(r"^(witness|witnesses\[(\d+)\])\.ratio$")


def _ratio_within_allowance(mismatch: tuple, enc: dict, new: dict) -> bool:
    """A witness's ratio ``||T v|| / ||v||`` that differs from its recomputation by no more
    than the witness's own allowance is the same number: below the allowance it is rounding
    (an exact-inverse map, ``T = 0``: 4.2e-17 stored, 5.6e-17 recomputed, allowance 1.2e-12)
    and proves nothing either way (its lower bound is 0)."""
    hit = _WITNESS_RATIO.match(str(mismatch[0]))
    if hit is None:
        return False
    i = hit.group(2)
    try:
        a, b = ((d["witness"] if i is None else d["witnesses"][int(i)]) for d in (enc, new))
    except (KeyError, IndexError, TypeError):
        return False
    return _ratios_agree(a, b)


def _ratios_agree(a: Mapping, b: Mapping) -> bool:
    """Two witnesses' ratios within the larger of their allowances of each other."""
    try:
        allowance = max(float(a["allowance"]), float(b["allowance"]))
        return abs(float(a["ratio"]) - float(b["ratio"])) <= allowance
    except (KeyError, TypeError, ValueError):
        return False


def _check_every_field(enc: dict, new: Certificate, acc: _Checks, rtol: float) -> None:
    """Every field with a meaning is recomputed; unknown fields are rejected."""
    out: list = []
    new_dict = new.to_dict()
    _same("", enc, new_dict, rtol, out)
    out = _other_engine_details(enc, new, out)
    out = [m for m in out if not _ratio_within_allowance(m, enc, new_dict)]
    stored_notes = list(enc.get("notes") or [])
    own = list(new.notes)
    if len(stored_notes) < len(own) or not all(
            _same_text(x, y, rtol) for x, y in zip(stored_notes, own, strict=False)):
        out.append(("notes (the certifier's own)", stored_notes, own))
    acc.checked.append("every field")
    known = {m[0] for m in acc.mismatches}
    acc.mismatches.extend(m for m in out if m[0] not in known)


def _verify(enc: dict, operator, rtol: float) -> Verification:
    cert = Certificate.from_dict(enc)
    # A composite map's dense matrix and allowance are recomputed by the route they were
    # written with (none recorded: the "taps" route of the certificates before the field).
    route = cert.tolerances.get("composite_route", "taps")
    if "composite_route" in cert.tolerances and route != COMPOSITE_ROUTES[0]:
        # Only the window route is written; the route before it is the field's absence.
        raise CertificateError(f"corrupted certificate: tolerances.composite_route = "
                               f"{route!r}: certificates record {COMPOSITE_ROUTES[0]!r} "
                               "or nothing")
    policy = cert.tolerances.get("markov_policy", "blocks")
    if "markov_policy" in cert.tolerances and policy != MARKOV_POLICIES[0]:
        # Only the checked policy is written; the block recursion is the field's absence.
        raise CertificateError(f"corrupted certificate: tolerances.markov_policy = "
                               f"{policy!r}: certificates record 'checked' or nothing")
    with composite_route(route), markov_policy(policy):
        return _verify_by_route(enc, cert, operator, rtol)


def _verify_by_route(enc: dict, cert: Certificate, operator, rtol: float) -> Verification:
    op = as_operator(operator_from_record(cert.operator) if operator is None else operator)
    acc = _Checks()
    _check_hashes(enc, cert, op, acc)
    _check_stored_logic(cert, acc)
    new = _recompute(cert, op, acc)
    if cert.schema == SCHEMA_1:
        # Schema 1 had single-channel maps only and no "blocks" field: compare with the
        # recomputation written in that schema.
        acc.check("schema 1: single channel", tuple(new.blocks) == (1, 1), (1, 1),
                  tuple(new.blocks))
        new = dataclasses.replace(new, schema=SCHEMA_1)
    best = _check_witnesses(cert, new, op, acc, rtol)
    new = _check_lower(cert, new, best, acc, rtol)
    _compare(cert, new, acc, rtol)
    _check_every_field(enc, new, acc, rtol)
    _policy_hint(cert, operator, new, acc)
    return Verification(not acc.mismatches, acc.checked, acc.mismatches, new)


#: How close the recomputed upper bound must be to the stored one for a given operator's
#: hash mismatch to be explained by the Markov policy: the policies moved the bearing's
#: structured bound by 0.6 % (another route of the bound), another law moves it by more.
POLICY_HINT_RTOL = 0.05


def _policy_hint(cert: Certificate, operator, new: Certificate, acc: _Checks) -> None:
    """A line naming the Markov policy when a caller-given operator is the certified map
    but for its Markov parameters' route: the same kind, a bound that moved by rounding."""
    names = {m[0] for m in acc.mismatches}
    if (operator is None or "operator.sha256" not in names or "operator.kind" in names
            or not math.isfinite(cert.upper) or not math.isfinite(new.upper)
            or abs(new.upper - cert.upper) > POLICY_HINT_RTOL * abs(cert.upper)):
        return
    if "markov_policy" not in cert.tolerances:
        acc.mismatches.append((
            "operator (given)", "its Markov parameters by the block recursion (this "
            "certificate has no tolerances.markov_policy: written before the field)",
            "if it was built by the current default (markov_policy 'checked'), rebuild it "
            "inside liftedilc.operators.statespace.markov_policy('blocks')"))
    else:
        acc.mismatches.append((
            "operator (given)", "its Markov parameters by markov_policy 'checked' (the "
            "default)", "if it was built inside markov_policy('blocks'), rebuild it outside"))


__all__ = ["Verification", "verify_certificate"]
