"""Certificates as data: a versioned JSON schema that anyone can re-check.

A :class:`Certificate` (returned by :func:`liftedilc.certification`) holds the inputs (the
operator's first column, taps or dense data, and a SHA-256 hash of them), every number,
the method behind it, the tolerances, the library versions, the verdict and the witness
(its vector, or its generator: frequency, phase, window, N, power iterations).
:func:`verify_certificate` recomputes everything from the stored inputs and either
confirms or names each field that disagrees.

Schema ``liftedilc.certification.certificate/1`` (top-level keys)::

    schema, verdict, reason, N, kind, operator{kind, N, sha256, data{...}},
    spectral_radius{value, lower, upper, method, exact},
    norm{upper, upper_method, lower, lower_method, dense, lanczos},
    frequency_bound, sup_bound, witness{lower, ratio, allowance, method, generator, vector},
    witnesses[], tolerances{...}, options{...}, versions{...}, timings{...}, notes[], label,
    created, certificate_sha256

Encoding: arrays are ``{"__ndarray__": "base64", "dtype": "<f8", "shape": [...], "data":
...}`` (little-endian float64, exact), non-finite floats ``{"__float__": "inf"}``; Python's
``repr`` of a float round-trips exactly, so a parsed certificate hashes like the written
one. ``certificate_sha256`` is the SHA-256 of the canonical JSON (sorted keys, no spaces)
of everything else; ``operator.sha256`` hashes the operator data alone.
"""

from __future__ import annotations

import base64
import datetime as _dt
import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.sparse.linalg import LinearOperator

from liftedilc.errors import CertificateError
from liftedilc.operators.statespace import Realization
from liftedilc.operators.toeplitz import CausalToeplitz, Toeplitz

#: Schema identifier written into every certificate.
SCHEMA = "liftedilc.certification.certificate/1"

#: Relative tolerance of :func:`verify_certificate` when comparing recomputed numbers
#: (recomputation on another machine differs by rounding; a changed digit shows up in the
#: certificate hash anyway).
VERIFY_RTOL = 1e-9

#: Largest dense operator stored in a certificate (N x N float64, base64).
MAX_STORED_DENSE_N = 2000

_REQUIRED = ("schema", "verdict", "N", "kind", "operator", "spectral_radius", "norm",
             "tolerances", "options", "versions", "certificate_sha256")


def library_versions() -> dict[str, str]:
    """Versions of numpy, scipy, control, cvxpy, matplotlib and liftedilc."""
    import importlib.metadata as md

    out = {}
    for name in ("numpy", "scipy", "control", "cvxpy", "matplotlib", "liftedilc"):
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            out[name] = "not installed"
    return out


# -----------------------------------------------------------------------------------------
# encoding
# -----------------------------------------------------------------------------------------
def _encode(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        arr = np.ascontiguousarray(obj, dtype="<f8")
        return {"__ndarray__": "base64", "dtype": "<f8", "shape": list(arr.shape),
                "data": base64.b64encode(arr.tobytes()).decode("ascii")}
    if isinstance(obj, dict):
        return {str(k): _encode(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_encode(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        if math.isfinite(x):
            return x
        return {"__float__": "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")}
    if obj is None or isinstance(obj, str):
        return obj
    raise CertificateError(f"cannot encode a {type(obj).__name__} in a certificate")


def _decode(obj: Any, where: str = "") -> Any:
    if isinstance(obj, dict):
        if "__ndarray__" in obj:
            try:
                raw = base64.b64decode(obj["data"].encode("ascii"), validate=True)
                arr = np.frombuffer(raw, dtype=obj["dtype"]).astype(float)
                return arr.reshape(obj["shape"])
            except (KeyError, ValueError, TypeError, AttributeError) as exc:
                raise CertificateError(
                    f"corrupted array at {where or 'top level'}: {exc}") from exc
        if "__float__" in obj:
            val = obj["__float__"]
            if val not in ("nan", "inf", "-inf"):
                raise CertificateError(f"corrupted float at {where}: {val!r}")
            return float(val)
        return {k: _decode(v, f"{where}.{k}" if where else k) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_decode(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    return obj


def _canonical(body: dict) -> bytes:
    return json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def content_hash(encoded_body: dict) -> str:
    """SHA-256 of the canonical JSON of an encoded certificate body (without its hash)."""
    body = {k: v for k, v in encoded_body.items() if k != "certificate_sha256"}
    return hashlib.sha256(_canonical(body)).hexdigest()


# -----------------------------------------------------------------------------------------
# operators
# -----------------------------------------------------------------------------------------
def _operator_hash(kind: str, N: int, data: dict) -> str:
    h = hashlib.sha256()
    meta = {"kind": kind, "N": int(N)}
    for key in sorted(data):
        val = data[key]
        if isinstance(val, np.ndarray):
            meta[key] = {"shape": list(val.shape)}
        else:
            meta[key] = val
    h.update(json.dumps(meta, sort_keys=True).encode())
    for key in sorted(data):
        val = data[key]
        if isinstance(val, np.ndarray):
            h.update(np.ascontiguousarray(val, dtype="<f8").tobytes())
    return h.hexdigest()


def _operator_data(T) -> tuple[str, int, dict | None]:
    if isinstance(T, CausalToeplitz):
        data: dict[str, Any] = {"column": np.asarray(T.column, dtype=float)}
        real = T.realization
        if real is not None:
            data.update({"A": np.asarray(real.A, float), "B": np.asarray(real.B, float),
                         "C": np.asarray(real.C, float),
                         "D": np.asarray([float(real.D)])})
        return "causal_toeplitz", T.N, data
    if isinstance(T, Toeplitz):
        return "toeplitz", T.N, {"taps": np.asarray(T.taps, float), "lead": int(T.lead)}
    if isinstance(T, np.ndarray):
        return "dense", int(T.shape[0]), {"matrix": np.asarray(T, dtype=float)}
    if isinstance(T, LinearOperator):
        return "linear_operator", int(T.shape[0]), None
    raise CertificateError(f"cannot record an operator of type {type(T).__name__}")


def operator_record(T, *, store: bool = True) -> dict:
    """The ``operator`` section: kind, N, SHA-256 of the data, and the data when stored.

    Dense matrices larger than :data:`MAX_STORED_DENSE_N` and LinearOperators are not stored
    (verification then needs ``operator=``); LinearOperators have no hash.
    """
    kind, N, data = _operator_data(T)
    rec: dict[str, Any] = {"kind": kind, "N": N}
    if data is None:
        rec.update({"sha256": None, "data": None, "stored": False})
        return rec
    rec["sha256"] = _operator_hash(kind, N, data)
    keep = store and not (kind == "dense" and N > MAX_STORED_DENSE_N)
    rec["data"] = data if keep else None
    rec["stored"] = bool(keep)
    return rec


def operator_from_record(rec: dict):
    """Rebuild the operator of an ``operator`` section (the inverse of :func:`operator_record`)."""
    kind, data = rec.get("kind"), rec.get("data")
    if data is None:
        raise CertificateError(
            f"the certificate does not store its {kind} operator data; pass operator= to verify")
    try:
        if kind == "causal_toeplitz":
            real = None
            if "A" in data:
                B = np.asarray(data["B"], float).reshape(-1, 1)
                n = B.shape[0]
                real = Realization(np.asarray(data["A"], float).reshape(n, n), B,
                                   np.asarray(data["C"], float).reshape(1, n),
                                   float(np.asarray(data["D"]).reshape(-1)[0]))
            return CausalToeplitz(data["column"], realization=real)
        if kind == "toeplitz":
            return Toeplitz(data["taps"], int(data["lead"]), int(rec["N"]))
        if kind == "dense":
            return np.asarray(data["matrix"], dtype=float)
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise CertificateError(f"corrupted operator section ({kind}): {exc}") from exc
    raise CertificateError(f"unknown operator kind {kind!r} in certificate")


# -----------------------------------------------------------------------------------------
# the certificate object
# -----------------------------------------------------------------------------------------
@dataclass
class Certificate:
    """The result of :func:`liftedilc.certification`: verdict, bounds, evidence, inputs.

    Attributes
    ----------
    verdict : str
        One of ``liftedilc.VERDICTS``; ``reason`` names the bound that proves it.
    upper, lower, rho : float
        Rigorous upper and lower bounds on ``||T||_2`` and the spectral radius (properties).
    """

    verdict: str
    reason: str
    N: int
    kind: str
    operator: dict
    spectral_radius: dict
    norm: dict
    frequency_bound: dict | None
    sup_bound: dict | None
    witness: dict | None
    witnesses: list
    tolerances: dict
    versions: dict
    timings: dict
    notes: list
    label: str = ""
    options: dict = field(default_factory=dict)
    created: str = field(default_factory=lambda: _dt.datetime.now(_dt.UTC)
                         .isoformat(timespec="seconds"))
    schema: str = SCHEMA

    # -- convenience -------------------------------------------------------------------
    @property
    def upper(self) -> float:
        return float(self.norm["upper"])

    @property
    def lower(self) -> float:
        return float(self.norm["lower"])

    @property
    def rho(self) -> float:
        return float(self.spectral_radius["value"])

    @property
    def monotonic(self) -> bool:
        return self.verdict == "monotonic"

    @property
    def sup(self) -> float | None:
        """N-independent bound ``sup_w |T(e^jw)|`` (``None`` without a stable realization)."""
        return None if self.sup_bound is None else float(self.sup_bound["upper"])

    def __repr__(self) -> str:
        return (f"Certificate(verdict={self.verdict!r}, N={self.N}, kind={self.kind!r}, "
                f"||T||_2 in [{self.lower:.10g}, {self.upper:.10g}], rho={self.rho:.6g})")

    def plot(self, *, operator=None, dt: float | None = None):
        """``|T(e^{jw})|`` against 1 and the certified bounds (Toeplitz operators).

        Uses the stored operator unless ``operator`` is given; returns a Figure.
        """
        from liftedilc.reporting.plots import plot_frequency_response

        T = operator if operator is not None else operator_from_record(self.operator)
        return plot_frequency_response(T, certificate=self, dt=dt,
                                       title=f"{self.label or 'Trial map'}: {self.verdict}")

    def summary(self) -> str:
        """A few human-readable lines."""
        lines = [f"verdict: {self.verdict} ({self.reason})",
                 f"N = {self.N}, operator: {self.kind}",
                 f"||T||_2 <= {self.upper:.12g}  [{self.norm['upper_method']}]",
                 f"||T||_2 >= {self.lower:.12g}  [{self.norm['lower_method']}]",
                 f"spectral radius = {self.rho:.12g}  [{self.spectral_radius['method']}]"]
        if self.sup is not None:
            lines.append(f"sup_w |T(e^jw)| <= {self.sup:.12g} (every N)")
        return "\n".join(lines)

    # -- serialization -----------------------------------------------------------------
    def to_dict(self) -> dict:
        """The encoded (JSON-ready) certificate including ``certificate_sha256``."""
        body = {"schema": self.schema, "verdict": self.verdict, "reason": self.reason,
                "N": self.N, "kind": self.kind, "operator": self.operator,
                "spectral_radius": self.spectral_radius, "norm": self.norm,
                "frequency_bound": self.frequency_bound, "sup_bound": self.sup_bound,
                "witness": self.witness, "witnesses": self.witnesses,
                "tolerances": self.tolerances, "options": self.options,
                "versions": self.versions, "timings": self.timings, "notes": self.notes,
                "label": self.label, "created": self.created}
        enc = _encode(body)
        enc["certificate_sha256"] = content_hash(enc)
        return enc

    def to_json(self, *, indent: int | None = 1) -> str:
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False, sort_keys=True)

    def save(self, path: str | os.PathLike, *, force: bool = False) -> Path:
        """Write the JSON atomically (temporary file, then rename); refuse to overwrite.

        Raises
        ------
        OutputExistsError
            If ``path`` exists and ``force`` is False.
        """
        from liftedilc.outputs import atomic_write

        return atomic_write(path, self.to_json() + "\n", force=force)

    @classmethod
    def from_dict(cls, enc: dict) -> Certificate:
        """Parse an encoded certificate (checks the schema and required fields)."""
        _check_structure(enc)
        d = _decode(enc)
        try:
            return cls(verdict=d["verdict"], reason=d.get("reason", ""), N=int(d["N"]),
                       kind=d["kind"], operator=d["operator"],
                       spectral_radius=d["spectral_radius"], norm=d["norm"],
                       frequency_bound=d.get("frequency_bound"), sup_bound=d.get("sup_bound"),
                       witness=d.get("witness"), witnesses=d.get("witnesses", []),
                       tolerances=d["tolerances"], versions=d["versions"],
                       timings=d.get("timings", {}), notes=d.get("notes", []),
                       label=d.get("label", ""), options=d["options"],
                       created=d.get("created", ""), schema=d["schema"])
        except (TypeError, ValueError) as exc:
            raise CertificateError(f"malformed certificate: {exc}") from exc

    @classmethod
    def from_json(cls, text: str) -> Certificate:
        return cls.from_dict(_parse(text, "<string>"))

    @classmethod
    def load(cls, path: str | os.PathLike) -> Certificate:
        return cls.from_dict(_read(path))


def _parse(text: str, where: str) -> dict:
    try:
        enc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise CertificateError(
            f"{where} is not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg}); "
            "the certificate file is corrupted or truncated") from exc
    if not isinstance(enc, dict):
        raise CertificateError(f"{where}: a certificate is a JSON object, got "
                               f"{type(enc).__name__}")
    return enc


def _read(path: str | os.PathLike) -> dict:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise CertificateError(f"certificate file {p} does not exist") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise CertificateError(f"cannot read certificate file {p}: {exc}") from exc
    return _parse(text, str(p))


def _check_structure(enc: dict) -> None:
    schema = enc.get("schema")
    if schema is None:
        raise CertificateError("not a liftedilc certificate: no 'schema' field")
    if schema != SCHEMA:
        raise CertificateError(f"unsupported certificate schema {schema!r} (this version "
                               f"reads {SCHEMA!r})")
    missing = [k for k in _REQUIRED if k not in enc]
    if missing:
        raise CertificateError(f"certificate is missing field(s): {', '.join(missing)}")


# -----------------------------------------------------------------------------------------
# verification
# -----------------------------------------------------------------------------------------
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


def _verify(enc: dict, operator, rtol: float) -> Verification:
    from liftedilc.certification.certify import (
        DENSE_SVD_FACTOR,
        FFT_ROUNDING_FACTOR,
        MARKOV_ROUNDING_FACTOR,
        TAIL_SAFETY,
        certify,
        decide,
        rebuild_witness,
    )

    cert = Certificate.from_dict(enc)
    mism: list = []
    checked: list = []

    stored_hash = enc.get("certificate_sha256")
    checked.append("certificate_sha256")
    if content_hash(enc) != stored_hash:
        mism.append(("certificate_sha256", stored_hash, content_hash(enc)))

    rec = cert.operator
    if operator is None:
        T = operator_from_record(rec)
    else:
        T = operator
    kind, N, data = _operator_data(T)
    checked.append("operator.sha256")
    if data is not None:
        h = _operator_hash(kind, N, data)
        if h != rec.get("sha256"):
            mism.append(("operator.sha256", rec.get("sha256"), h))

    checked.append("verdict logic")
    sr = cert.spectral_radius
    v_logic, _ = decide(sr.get("lower"), sr.get("upper"), cert.lower, cert.upper)
    if v_logic != cert.verdict:
        mism.append(("verdict (from the stored numbers)", cert.verdict, v_logic))

    checked.append("bounds ordered")
    if not cert.lower <= cert.upper:
        mism.append(("norm.lower <= norm.upper", cert.lower, cert.upper))

    opts = dict(cert.options)
    tol = cert.tolerances
    # Safety factors are what make the bounds rigorous: a certificate may not weaken them
    # below the library's, and the recomputation uses the library's at least.
    checked.append("safety factors")
    floors = {"dense_factor": DENSE_SVD_FACTOR, "fft_rounding_factor": FFT_ROUNDING_FACTOR,
              "tail_safety": TAIL_SAFETY, "markov_rounding_factor": MARKOV_ROUNDING_FACTOR}
    for key, floor in floors.items():
        if key in tol and not float(tol[key]) >= floor:
            mism.append((f"tolerances.{key} (below the library's {floor:g})", tol[key], floor))
    dense_factor = max(float(tol["dense_factor"]), floors["dense_factor"])
    new = certify(T, dense=opts.get("dense", "auto"), lanczos=opts.get("lanczos", "auto"),
                  witness=opts.get("witness", True), sup=opts.get("sup", "auto"),
                  dense_factor=dense_factor, tail_rtol=tol["tail_rtol"],
                  grid_rtol=tol["grid_rtol"], max_grid=int(tol["max_grid"]),
                  lanczos_rtol=tol["lanczos_rtol"], lanczos_maxiter=int(tol["lanczos_maxiter"]),
                  power_iterations=int(tol["power_iterations"]), store_inputs=False,
                  label=cert.label)
    checked.append("verdict")
    if new.verdict != cert.verdict:
        mism.append(("verdict", cert.verdict, new.verdict))
    pairs = [("norm.upper", cert.norm.get("upper"), new.norm.get("upper")),
             ("norm.lower", cert.norm.get("lower"), new.norm.get("lower")),
             ("spectral_radius.value", sr.get("value"), new.spectral_radius.get("value")),
             ("spectral_radius.lower", sr.get("lower"), new.spectral_radius.get("lower")),
             ("spectral_radius.upper", sr.get("upper"), new.spectral_radius.get("upper"))]
    for sec in ("frequency_bound", "sup_bound"):
        a, b = getattr(cert, sec), getattr(new, sec)
        if (a is None) != (b is None):
            mism.append((sec, a is not None, b is not None))
        elif a is not None:
            pairs += [(f"{sec}.upper", a.get("upper"), b.get("upper")),
                      (f"{sec}.grid_max", a.get("grid_max"), b.get("grid_max"))]
    for name, key in (("dense", "value"), ("dense", "upper"), ("lanczos", "value")):
        a, b = cert.norm.get(name), new.norm.get(name)
        if (a is None) != (b is None):
            mism.append((f"norm.{name}", a is not None, b is not None))
        elif a is not None:
            pairs.append((f"norm.{name}.{key}", a.get(key), b.get(key)))
    for name, a, b in pairs:
        checked.append(name)
        if not _close(a, b, rtol):
            mism.append((name, a, b))

    if cert.witness is not None:
        checked.append("witness")
        w = cert.witness
        try:
            rw = rebuild_witness(T, w["generator"], w.get("vector"))
        except (KeyError, ValueError, TypeError) as exc:
            mism.append(("witness", "stored witness", f"cannot rebuild: {exc}"))
        else:
            if not _close(w.get("lower"), rw.lower, rtol):
                mism.append(("witness.lower", w.get("lower"), rw.lower))
            if not _close(w.get("ratio"), rw.ratio, rtol):
                mism.append(("witness.ratio", w.get("ratio"), rw.ratio))
    return Verification(not mism, checked, mism, new)


__all__ = ["SCHEMA", "VERIFY_RTOL", "Certificate", "Verification", "verify_certificate",
           "operator_record", "operator_from_record", "library_versions", "content_hash"]
