"""Verification of a certificate: recompute it from its stored inputs and compare."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

from liftedilc.errors import CertificateError
from liftedilc.operators.base import as_operator

from .certificate import (
    VERIFY_RTOL,
    Certificate,
    _check_structure,
    _operator_hash,
    _parse,
    _read,
    content_hash,
    operator_from_record,
)
from .tolerances import (
    DENSE_SVD_FACTOR,
    FFT_ROUNDING_FACTOR,
    MARKOV_ROUNDING_FACTOR,
    TAIL_SAFETY,
)
from .verdict import certify, decide
from .witness import rebuild_witness


@dataclass
class Verification:
    """Outcome of :func:`verify_certificate`: ``ok`` and what was checked or disagrees.

    ``mismatches`` lists ``(field, stored, recomputed)``; truthiness is ``ok``.
    """

    ok: bool
    checked: list = field(default_factory=list)
    mismatches: list = field(default_factory=list)
    recomputed: Certificate | None = field(default=None, repr=False)

    def __bool__(self) -> bool:
        return self.ok

    def report(self) -> str:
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
    and recomputes every bound (same options and tolerances) and the witness from its
    vector or generator; numbers must agree to ``rtol`` (relative).

    Parameters
    ----------
    source : path, JSON string, dict or Certificate
    operator : optional
        The operator, when the certificate does not store it (its hash must match).

    Returns
    -------
    Verification
        Truthy when everything agrees; ``.mismatches`` names what does not.

    Raises
    ------
    CertificateError
        If the source cannot be read or parsed (corrupted file, wrong schema, missing
        fields).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc import CausalToeplitz, certify, verify_certificate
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
                 "tail_safety": TAIL_SAFETY, "markov_rounding_factor": MARKOV_ROUNDING_FACTOR}


def _recompute(cert: Certificate, op, acc: _Checks) -> Certificate:
    tol, opts = cert.tolerances, cert.options
    acc.checked.append("safety factors")
    for key, floor in SAFETY_FLOORS.items():
        if key in tol and not float(tol[key]) >= floor:
            acc.mismatches.append((f"tolerances.{key} (below the library's {floor:g})",
                                   tol[key], floor))
    dense_factor = max(float(tol["dense_factor"]), SAFETY_FLOORS["dense_factor"])
    return certify(op, dense=opts.get("dense", "auto"), lanczos=opts.get("lanczos", "auto"),
                   witness=opts.get("witness", True), sup=opts.get("sup", "auto"),
                   dense_factor=dense_factor, tail_rtol=tol["tail_rtol"],
                   grid_rtol=tol["grid_rtol"], max_grid=int(tol["max_grid"]),
                   lanczos_rtol=tol["lanczos_rtol"],
                   lanczos_maxiter=int(tol["lanczos_maxiter"]),
                   power_iterations=int(tol["power_iterations"]), store_inputs=False,
                   label=cert.label)


def _compare(cert: Certificate, new: Certificate, acc: _Checks, rtol: float) -> None:
    acc.check("verdict", new.verdict == cert.verdict, cert.verdict, new.verdict)
    sr, nsr = cert.spectral_radius, new.spectral_radius
    pairs = [("norm.upper", cert.norm.get("upper"), new.norm.get("upper")),
             ("norm.lower", cert.norm.get("lower"), new.norm.get("lower")),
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


def _check_witness(cert: Certificate, op, acc: _Checks, rtol: float) -> None:
    w = cert.witness
    if w is None:
        return
    acc.checked.append("witness")
    try:
        rw = rebuild_witness(op, w["generator"], w.get("vector"))
    except (KeyError, ValueError, TypeError) as exc:
        acc.mismatches.append(("witness", "stored witness", f"cannot rebuild: {exc}"))
        return
    if not _close(w.get("lower"), rw.lower, rtol):
        acc.mismatches.append(("witness.lower", w.get("lower"), rw.lower))
    if not _close(w.get("ratio"), rw.ratio, rtol):
        acc.mismatches.append(("witness.ratio", w.get("ratio"), rw.ratio))


def _verify(enc: dict, operator, rtol: float) -> Verification:
    cert = Certificate.from_dict(enc)
    op = as_operator(operator_from_record(cert.operator) if operator is None else operator)
    acc = _Checks()
    _check_hashes(enc, cert, op, acc)
    _check_stored_logic(cert, acc)
    new = _recompute(cert, op, acc)
    _compare(cert, new, acc, rtol)
    _check_witness(cert, op, acc, rtol)
    return Verification(not acc.mismatches, acc.checked, acc.mismatches, new)


__all__ = ["Verification", "verify_certificate"]
