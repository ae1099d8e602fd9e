"""Certificates as data: a versioned JSON schema that anyone can re-check.

A :class:`Certificate` (returned by :func:`liftedilc.certification.certify`) holds the inputs (the
operator's first column, taps or dense data, and a SHA-256 hash of them), every number,
the method behind it, the tolerances, the library versions, the verdict and the witness
(its vector, or its generator: frequency, phase, window, N, power iterations).
:func:`~liftedilc.certification.verify.verify_certificate` recomputes everything from the
stored inputs and either confirms or names each field that disagrees. A certificate is
immutable once issued: its sections are read-only, and :meth:`Certificate.with_notes`
returns a new certificate.

Schema ``liftedilc.certification.certificate/2`` (top-level keys)::

    schema, verdict, reason, N, blocks, kind, operator{kind, N, [blocks,] sha256, data{...}},
    spectral_radius{value, lower, upper, method, exact},
    norm{upper, upper_method, lower, lower_method, dense, lanczos},
    frequency_bound, sup_bound, witness{lower, ratio, allowance, method, generator, vector},
    witnesses[], tolerances{...}, options{...}, versions{...}, timings{...}, notes[], label,
    created, certificate_sha256

``N`` is the number of samples per channel and ``blocks = [p, m]`` the output and input
channels (``[1, 1]`` for a single-channel map; the map is ``N p x N m``). A block map
(``causal_block_toeplitz``) stores its ``(N, p, m)`` Markov parameters and, when it has
one, its state-space realization; its witness generator (kind ``block_sinusoid``) stores
the frequency, phase, the complex direction and the taps used. Schema 2 added ``blocks``
and those kinds; a schema-1 certificate (single-channel, no ``blocks``) still reads and
verifies (:data:`READABLE_SCHEMAS`).

Encoding: arrays are ``{"__ndarray__": "base64", "dtype": "<f8", "shape": [...], "data":
...}`` (little-endian float64, exact), non-finite floats ``{"__float__": "inf"}``; Python's
``repr`` of a float round-trips exactly, so a parsed certificate hashes like the written
one. ``certificate_sha256`` is the SHA-256 of the canonical JSON (sorted keys, no spaces)
of everything else; ``operator.sha256`` hashes the operator data alone.
"""

from __future__ import annotations

import base64
import dataclasses
import datetime as _dt
import functools
import hashlib
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from liftedilc.errors import CertificateError, SystemTypeError
from liftedilc.jsonio import NONFINITE_KEY, decode_floats, dumps, encode_float, strict_loads
from liftedilc.operators.base import DenseOperator, as_operator
from liftedilc.operators.block import CausalBlockToeplitz
from liftedilc.operators.blockstatespace import BlockRealization
from liftedilc.operators.statespace import Realization
from liftedilc.operators.toeplitz import CausalToeplitz, Toeplitz

from ._operator import q_filtered_from_record

#: Schema identifier written into every certificate.
SCHEMA = "liftedilc.certification.certificate/2"

#: The schema before block maps (no ``blocks`` field); read and verified unchanged.
SCHEMA_1 = "liftedilc.certification.certificate/1"

#: Schemas this version reads.
READABLE_SCHEMAS = (SCHEMA, SCHEMA_1)

#: Relative tolerance of :func:`verify_certificate` when comparing recomputed numbers
#: (recomputation on another machine differs by rounding; a changed digit shows up in the
#: certificate hash anyway).
VERIFY_RTOL = 1e-9

#: Largest dense operator stored in a certificate (N x N float64, base64).
MAX_STORED_DENSE_N = 2000

_REQUIRED = ("schema", "verdict", "N", "kind", "operator", "spectral_radius", "norm",
             "tolerances", "options", "versions", "certificate_sha256")


def library_versions() -> dict[str, str]:
    """Versions of numpy, scipy, control, cvxpy, matplotlib and liftedilc.

    Recorded in every certificate (``versions``) so that a re-check on another machine can
    say what differed.

    Returns
    -------
    dict of str to str
        Package name to installed version (``"not installed"`` for a missing one); a fresh
        copy, safe to modify.

    Examples
    --------
    >>> from liftedilc.certification import library_versions
    >>> sorted(library_versions())
    ['control', 'cvxpy', 'liftedilc', 'matplotlib', 'numpy', 'scipy']
    """
    return dict(_versions())


@functools.lru_cache(maxsize=1)
def _versions() -> dict[str, str]:
    # importlib.metadata scans the installed distributions; the versions cannot change
    # within a process. The Version header is read from the metadata's header block
    # directly: importlib's own parse (the email package) made the first certificate of a
    # process 45 ms slower (measured), several dense SVDs at N = 200.
    import importlib.metadata as md

    out = {}
    for name in ("numpy", "scipy", "control", "cvxpy", "matplotlib", "liftedilc"):
        try:
            out[name] = _header_version(md.distribution(name)) or md.version(name)
        except md.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _header_version(dist) -> str | None:
    """The ``Version:`` header of a distribution's core metadata (``None`` if absent)."""
    text = dist.read_text("METADATA") or dist.read_text("PKG-INFO") or ""
    for line in text.splitlines():
        if not line.strip():
            break                          # the end of the headers
        if line.startswith("Version:"):
            return line.split(":", 1)[1].strip()
    return None


# -----------------------------------------------------------------------------------------
# encoding
# -----------------------------------------------------------------------------------------
def _encode(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        arr = np.ascontiguousarray(obj, dtype="<f8")
        return {"__ndarray__": "base64", "dtype": "<f8", "shape": list(arr.shape),
                "data": base64.b64encode(arr.tobytes()).decode("ascii")}
    if isinstance(obj, Mapping):
        return {str(k): _encode(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_encode(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return encode_float(obj)
    if obj is None or isinstance(obj, str):
        return obj
    raise CertificateError(f"cannot encode a {type(obj).__name__} in a certificate")


#: The one array dtype a certificate holds: every stored array is real float64 (operator
#: data, witness vectors). Any other dtype is refused, never converted: a complex array
#: cast to float would silently drop its imaginary part (another operator than the one
#: hashed and certified).
ARRAY_DTYPE = "<f8"


def _decode_array(obj: dict, where: str) -> np.ndarray:
    """An encoded array, checked: dtype, shape and byte count exactly as :func:`_encode`."""
    at = where or "top level"
    if set(obj) != {"__ndarray__", "dtype", "shape", "data"} or obj["__ndarray__"] != "base64":
        raise CertificateError(f"corrupted array at {at}: the fields must be __ndarray__ = "
                               f"'base64', dtype, shape, data; got {sorted(obj)}")
    if obj["dtype"] != ARRAY_DTYPE:
        raise CertificateError(
            f"corrupted array at {at}: dtype {obj['dtype']!r} is not {ARRAY_DTYPE!r} "
            "(little-endian float64, the only dtype a certificate stores; a complex or "
            "integer array is refused, not converted)")
    shape = obj["shape"]
    if not isinstance(shape, list) or not all(
            isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape):
        raise CertificateError(f"corrupted array at {at}: shape {shape!r} is not a list of "
                               "non-negative integers")
    try:
        raw = base64.b64decode(obj["data"].encode("ascii"), validate=True)
        return np.frombuffer(raw, dtype=ARRAY_DTYPE).astype(float).reshape(shape)
    except (ValueError, TypeError, AttributeError) as exc:
        raise CertificateError(f"corrupted array at {at}: {exc}") from exc


def _decode(obj: Any, where: str = "") -> Any:
    if isinstance(obj, dict):
        if "__ndarray__" in obj:
            return _decode_array(obj, where)
        if NONFINITE_KEY in obj:
            try:
                return decode_floats(obj)
            except ValueError as exc:
                raise CertificateError(f"corrupted float at {where}: {exc}") from exc
        return {k: _decode(v, f"{where}.{k}" if where else k) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_decode(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    return obj


def _canonical(body: dict) -> bytes:
    return dumps(body, canonical=True).encode()


def content_hash(encoded_body: dict) -> str:
    """SHA-256 of the canonical JSON of an encoded certificate body (without its hash).

    Parameters
    ----------
    encoded_body : dict
        An encoded certificate (:meth:`Certificate.to_dict`); a ``certificate_sha256`` key
        in it is ignored.

    Returns
    -------
    str
        64 hexadecimal digits: the SHA-256 of the JSON with sorted keys and no spaces.

    Raises
    ------
    ValueError
        If the body holds a non-finite float (encoded bodies store them as
        ``{"__float__": ...}``).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification import certify, content_hash
    >>> enc = certify(np.diag([0.5, 0.25])).to_dict()
    >>> content_hash(enc) == enc["certificate_sha256"]
    True
    """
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
    h.update(dumps(meta, indent=None).encode())
    for key in sorted(data):
        val = data[key]
        if isinstance(val, np.ndarray):
            h.update(np.ascontiguousarray(val, dtype="<f8").tobytes())
    return h.hexdigest()


def operator_record(T, *, store: bool = True) -> dict:
    """The ``operator`` section: kind, N, SHA-256 of the data, and the data when stored.

    The data is the operator's ``record_data()``; a dense matrix with constant diagonals
    is stored by its taps (``toeplitz_taps``, ``lead``: 16 kB instead of 8 MB at N = 1000;
    the hash stays that of the dense data), other dense matrices larger than
    :data:`MAX_STORED_DENSE_N` are hashed but not stored, and operators without record
    data (matrix-free ones) have neither (verification then needs ``operator=``).

    Parameters
    ----------
    T : LiftedOperator or ndarray
        The operator (anything :func:`~liftedilc.operators.as_operator` accepts).
    store : bool
        Store the data (else only its hash).

    Returns
    -------
    dict
        ``kind``, ``N``, ``sha256``, ``data`` (or ``None``), ``stored``, and ``blocks`` for
        a block map.

    Raises
    ------
    SystemTypeError, DimensionError
        From :func:`~liftedilc.operators.as_operator` for something that is not an operator.

    Examples
    --------
    >>> from liftedilc.certification import operator_record
    >>> from liftedilc.operators import CausalToeplitz
    >>> rec = operator_record(CausalToeplitz([1.0, 0.5, 0.25]))
    >>> rec["kind"], rec["N"], rec["stored"], len(rec["sha256"])
    ('causal_toeplitz', 3, True, 64)
    """
    op = as_operator(T)
    kind, N, data = op.kind, int(op.N), op.record_data()
    rec: dict[str, Any] = {"kind": kind, "N": N}
    if tuple(op.blocks) != (1, 1):
        # Schema 2; a single-channel section keeps its schema-1 fields.
        rec["blocks"] = [int(b) for b in op.blocks]
    if data is None:
        rec.update({"sha256": None, "data": None, "stored": False})
        return rec
    rec["sha256"] = _operator_hash(kind, N, data)
    if store and "matrix" in data:
        generator = _toeplitz_generator(data["matrix"])
        if generator is not None:
            # What regenerates the matrix bit for bit (the hash is of the dense data).
            rec.update({"data": generator, "stored": True})
            return rec
    keep = store and not ("matrix" in data and N > MAX_STORED_DENSE_N)
    rec["data"] = data if keep else None
    rec["stored"] = bool(keep)
    return rec


def _toeplitz_generator(A: np.ndarray) -> dict | None:
    """``{"toeplitz_taps", "lead"}`` of a square matrix with constant diagonals, else None.

    Exact comparison: the taps regenerate every entry bit for bit (the operator hash,
    taken of the dense data, checks it on verification).
    """
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] < 2 \
            or not np.array_equal(A[1:, 1:], A[:-1, :-1]):
        return None
    row, col = A[0, 1:], A[:, 0]           # offsets -1, -2, ... and 0, 1, ...
    nz = np.flatnonzero(row)
    lead = int(nz[-1]) + 1 if nz.size else 0
    nzc = np.flatnonzero(col)
    m = int(nzc[-1]) + 1 if nzc.size else 1
    return {"toeplitz_taps": np.concatenate([row[:lead][::-1], col[:m]]), "lead": lead}


def _causal_from_record(rec: Mapping, data: Mapping):
    real = None
    if "A" in data:
        B = np.asarray(data["B"], float).reshape(-1, 1)
        n = B.shape[0]
        real = Realization(np.asarray(data["A"], float).reshape(n, n), B,
                           np.asarray(data["C"], float).reshape(1, n),
                           float(np.asarray(data["D"]).reshape(-1)[0]))
    return CausalToeplitz(data["column"], realization=real)


def _block_from_record(rec: Mapping, data: Mapping):
    H = np.asarray(data["markov"], dtype=float)
    real = None
    if "A" in data:
        p, m = H.shape[1:]
        B = np.asarray(data["B"], float).reshape(-1, m)
        n = B.shape[0]
        real = BlockRealization(np.asarray(data["A"], float).reshape(n, n), B,
                                np.asarray(data["C"], float).reshape(p, n),
                                np.asarray(data["D"], float).reshape(p, m))
    return CausalBlockToeplitz(H, realization=real)


def _toeplitz_from_record(rec: Mapping, data: Mapping):
    return Toeplitz(data["taps"], int(data["lead"]), int(rec["N"]))


def _dense_from_record(rec: Mapping, data: Mapping):
    blocks = tuple(int(b) for b in rec.get("blocks", (1, 1)))
    if "toeplitz_taps" in data:
        rows = int(rec["N"]) * blocks[0]
        A = Toeplitz(data["toeplitz_taps"], int(data["lead"]), rows).to_dense()
    else:
        A = np.asarray(data["matrix"], dtype=float)
    return A if blocks == (1, 1) else DenseOperator(A, blocks=blocks)


#: Deserialization: the record tag ``kind`` names the constructor (the one place where an
#: operator kind is looked up; every other consumer asks the operator's capabilities).
OPERATOR_BUILDERS = {"causal_toeplitz": _causal_from_record,
                     "toeplitz": _toeplitz_from_record,
                     "dense": _dense_from_record,
                     "causal_block_toeplitz": _block_from_record,
                     "q_filtered_map": q_filtered_from_record}


#: Operator data fields that are arrays (``record_data`` of every operator kind).
ARRAY_FIELDS = frozenset({"column", "A", "B", "C", "D", "markov", "taps", "toeplitz_taps",
                          "matrix"})


def operator_from_record(rec: Mapping):
    """Rebuild the operator of an ``operator`` section (the inverse of :func:`operator_record`).

    Parameters
    ----------
    rec : Mapping
        An ``operator`` section with its data stored (:func:`operator_record`, or
        ``Certificate.operator``).

    Returns
    -------
    LiftedOperator or ndarray
        The operator of the record's ``kind`` (a single-channel dense record gives the
        ndarray).

    Raises
    ------
    CertificateError
        If the data is not stored, the kind is unknown, or a field has the wrong type.

    Examples
    --------
    >>> from liftedilc.certification import operator_from_record, operator_record
    >>> from liftedilc.operators import CausalToeplitz
    >>> T = operator_from_record(operator_record(CausalToeplitz([1.0, 0.5, 0.25])))
    >>> T.to_dense()[:, 0]
    array([1.  , 0.5 , 0.25])
    >>> operator_from_record({"kind": "dense", "data": None})
    Traceback (most recent call last):
    ...
    liftedilc.errors.CertificateError: the certificate does not store its dense operator ...
    """
    kind, data = rec.get("kind"), rec.get("data")
    if data is None:
        raise CertificateError(
            f"the certificate does not store its {kind} operator data; pass operator= to verify")
    build = OPERATOR_BUILDERS.get(kind)
    if build is None:
        raise CertificateError(f"unknown operator kind {kind!r} in certificate")
    for key, val in data.items():
        # What each field may hold: the arrays are float64 arrays (encoded exactly), the
        # alignment an integer; a list, a string or a bool in their place is refused.
        if key in ARRAY_FIELDS and not (isinstance(val, np.ndarray) and val.dtype == float):
            raise CertificateError(f"corrupted operator section ({kind}): data.{key} must be "
                                   f"a float64 array, got a {type(val).__name__}")
        if key == "lead" and (isinstance(val, bool) or not isinstance(val, int) or val < 0):
            raise CertificateError(f"corrupted operator section ({kind}): data.lead must be a "
                                   f"non-negative integer, got {val!r}")
    try:
        return build(rec, data)
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise CertificateError(f"corrupted operator section ({kind}): {exc}") from exc


# -----------------------------------------------------------------------------------------
# the certificate object
# -----------------------------------------------------------------------------------------
class _FrozenDict(dict):
    """A read-only dict (a certificate section): every mutator raises ``TypeError``."""

    def _refuse(self, *args, **kwargs):
        raise TypeError("a certificate is immutable once issued; use Certificate.with_notes "
                        "or certify(..., notes=...) to add notes")

    __setitem__ = __delitem__ = clear = pop = popitem = setdefault = update = _refuse
    __ior__ = _refuse

    def __reduce__(self):
        return (_FrozenDict, (dict(self),))

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self


def _freeze(obj: Any) -> Any:
    """Deep read-only copy of a certificate section (dicts, lists, arrays)."""
    if isinstance(obj, Mapping):
        return _FrozenDict({k: _freeze(v) for k, v in obj.items()})
    if isinstance(obj, (list, tuple)):
        return tuple(_freeze(v) for v in obj)
    if isinstance(obj, np.ndarray):
        view = obj.view()
        view.setflags(write=False)
        return view
    return obj


def _digits(x) -> str:
    """12 significant digits, or 17 when 12 would print a number that is not 1 as 1."""
    if x is None or x != x:                    # None or NaN
        return "not computed"
    short = f"{x:.12g}"
    return f"{x:.17g}" if float(short) == 1.0 and x != 1.0 else short


@dataclass(frozen=True, eq=False)
class Certificate:
    """The result of :func:`~liftedilc.certification.certify`: verdict, bounds, evidence.

    Immutable once issued: the sections are read-only mappings, ``notes`` a tuple;
    :meth:`with_notes` returns a new certificate. Built by
    :func:`~liftedilc.certification.certify` or :meth:`from_dict` / :meth:`load`, not by
    hand.

    Parameters
    ----------
    verdict : str
        One of :data:`~liftedilc.certification.tolerances.VERDICTS`.
    reason : str
        The bound that proves the verdict.
    N : int
        Samples per channel (the map is ``N p x N m`` with ``blocks = (p, m)``).
    kind : str
        Operator kind (``causal_toeplitz``, ``toeplitz``, ``dense``,
        ``causal_block_toeplitz``).
    operator, spectral_radius, norm : Mapping
        The sections of the schema (module docstring).
    frequency_bound, sup_bound, witness : Mapping or None
        Sections computed only for some operators.
    witnesses : tuple
        Every witness tried.
    tolerances, versions, timings, options : Mapping
        Tolerances used, library versions, wall times in s, the certifier's options.
    notes : tuple of str
        Free-text notes (the certifier's, then the caller's).
    label : str
        Free text.
    created : str
        ISO 8601 UTC time of issue.
    schema : str
        :data:`SCHEMA` (or :data:`SCHEMA_1` for an old certificate read back).
    blocks : tuple of int
        ``(p, m)`` output and input channels.

    Attributes
    ----------
    N : int
        Samples per channel (the map is ``N p x N m`` with ``blocks = (p, m)``).
    verdict : str
        One of ``liftedilc.certification.VERDICTS``; ``reason`` names the bound that proves it.
    upper, lower, rho : float
        Rigorous upper and lower bounds on ``||T||_2`` and the spectral radius (properties).
    sup : float or None
        N-independent bound on ``sup_w |T(e^jw)|``.

    Raises
    ------
    CertificateError
        If ``notes`` holds something that is not a string.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification import Certificate, certify
    >>> cert = certify(np.diag([0.5, 0.25]), label="diagonal")
    >>> cert.verdict, cert.upper >= 0.5 >= cert.lower
    ('monotonic', True)
    >>> back = Certificate.from_json(cert.to_json())
    >>> back.to_dict()["certificate_sha256"] == cert.to_dict()["certificate_sha256"]
    True
    """

    verdict: str
    reason: str
    N: int
    kind: str
    operator: Mapping
    spectral_radius: Mapping
    norm: Mapping
    frequency_bound: Mapping | None
    sup_bound: Mapping | None
    witness: Mapping | None
    witnesses: tuple
    tolerances: Mapping
    versions: Mapping
    timings: Mapping
    notes: tuple[str, ...] = ()
    label: str = ""
    options: Mapping = field(default_factory=dict)
    created: str = field(default_factory=lambda: _dt.datetime.now(_dt.UTC)
                         .isoformat(timespec="seconds"))
    schema: str = SCHEMA
    blocks: tuple = (1, 1)

    def __post_init__(self):
        for f in dataclasses.fields(self):
            val = getattr(self, f.name)
            if isinstance(val, (Mapping, list, tuple, np.ndarray)):
                object.__setattr__(self, f.name, _freeze(val))
        if not all(isinstance(n, str) for n in self.notes):
            raise CertificateError(f"certificate notes must be strings, got {self.notes!r}")

    def __eq__(self, other) -> bool:
        # The content hash covers every field bit for bit; the generated field-wise
        # comparison would ask numpy arrays in the sections for a truth value.
        if not isinstance(other, Certificate):
            return NotImplemented
        return self._sha256 == other._sha256

    def __hash__(self) -> int:
        return hash(self._sha256)

    @functools.cached_property
    def _sha256(self) -> str:
        return self.to_dict()["certificate_sha256"]

    def with_notes(self, *notes: str) -> Certificate:
        """A new certificate: the same content with ``notes`` appended (hash recomputed).

        Examples
        --------
        >>> import numpy as np
        >>> from liftedilc.certification import certify
        >>> c = certify(np.diag([0.5, 0.25]))
        >>> c.with_notes("checked by the report stage").notes[-1]
        'checked by the report stage'
        >>> len(c.notes) < len(c.with_notes("x").notes)
        True
        """
        return dataclasses.replace(self, notes=(*self.notes, *notes))

    # -- convenience -------------------------------------------------------------------
    @property
    def upper(self) -> float:
        """Rigorous upper bound on ``||T||_2`` (``norm["upper"]``)."""
        return float(self.norm["upper"])

    @property
    def lower(self) -> float:
        """Rigorous lower bound on ``||T||_2`` (the best witness, ``norm["lower"]``)."""
        return float(self.norm["lower"])

    @property
    def rho(self) -> float:
        """The spectral radius (``spectral_radius["value"]``; see ``["exact"]``)."""
        return float(self.spectral_radius["value"])

    @property
    def monotonic(self) -> bool:
        """Whether the verdict is ``monotonic`` (``||T||_2 < 1`` proven)."""
        return self.verdict == "monotonic"

    @property
    def sup(self) -> float | None:
        """N-independent bound ``sup_w |T(e^jw)|`` (``None`` without a stable realization)."""
        return None if self.sup_bound is None else float(self.sup_bound["upper"])

    def __repr__(self) -> str:
        return (f"Certificate(verdict={self.verdict!r}, N={self.N}, kind={self.kind!r}, "
                f"||T||_2 in [{self.lower:.10g}, {self.upper:.10g}], rho={self.rho:.6g})")

    def plot(self, *, operator=None, dt: float | None = None, ax=None):
        """The trial map's frequency response against 1 and the certified bounds.

        ``|T(e^{jw})|`` for a single-channel map, ``sigma_max(T(e^{jw}))`` for a block
        map (the bound every N of a block Toeplitz section is the sup of that curve).

        Parameters
        ----------
        operator : LiftedOperator, optional
            The certified operator; by default the one rebuilt from the stored record.
        dt : float, optional
            Sample time [s]: frequency axis in Hz instead of rad/sample.
        ax : matplotlib Axes, optional
            Draw into this axes; by default a new figure.

        Returns
        -------
        matplotlib.figure.Figure
            The figure drawn into (never shown).

        Raises
        ------
        SystemTypeError
            When the operator has no symbol (a dense or matrix-free map: plot its singular
            values with :func:`liftedilc.reporting.plots.plot_singular_values`).

        Examples
        --------
        >>> import control as ct
        >>> from liftedilc import certify, lift
        >>> cert = certify(lift(ct.tf([0.5], [1, -0.5], 1.0), 50) * -1.0 + 1.0)
        >>> fig = cert.plot()
        >>> fig.axes[0].get_title()
        'Trial map: monotonic'
        """
        from liftedilc.reporting.plots import plot_frequency_response, plot_sigma_max_response

        T = operator if operator is not None else operator_from_record(self.operator)
        if not getattr(T, "is_toeplitz", False):
            raise SystemTypeError(
                f"this certificate's operator ({self.kind}) has no symbol to plot; plot its "
                "singular values instead (liftedilc.reporting.plots.plot_singular_values)")
        plot = plot_frequency_response if tuple(self.blocks) == (1, 1) \
            else plot_sigma_max_response
        return plot(T, certificate=self, dt=dt, ax=ax,
                    title=f"{self.label or 'Trial map'}: {self.verdict}")

    def summary(self) -> str:
        """A few human-readable lines."""
        lines = [f"verdict: {self.verdict} ({self.reason})",
                 f"N = {self.N}, operator: {self.kind}" + (
                     "" if tuple(self.blocks) == (1, 1)
                     else f", {self.blocks[0]} x {self.blocks[1]} blocks"),
                 f"||T||_2 <= {_digits(self.upper)}  [{self.norm['upper_method']}]",
                 f"||T||_2 >= {_digits(self.lower)}  [{self.norm['lower_method']}]",
                 f"spectral radius = {_digits(self.rho)}  [{self.spectral_radius['method']}]"]
        exact = self.norm.get("exact_map")
        if exact is not None:
            # The bracket above is the hull of the formed matrix's and the exact map's.
            lines.append(f"exact map ({exact.get('kind', '?')}): ||T||_2 in "
                         f"[{_digits(exact['lower'])}, {_digits(exact['upper'])}]  "
                         "[closed form in the singular values of G, norm.exact_map]")
        if self.sup is not None:
            what = ("|T(e^jw)|" if tuple(self.blocks) == (1, 1)
                    else "sigma_max(T(e^jw))")
            lines.append(f"sup_w {what} <= {_digits(self.sup)} (every N)")
        return "\n".join(lines)

    # -- serialization -----------------------------------------------------------------
    def to_dict(self) -> dict:
        """The encoded (JSON-ready) certificate including ``certificate_sha256``."""
        body = {"schema": self.schema, "verdict": self.verdict, "reason": self.reason,
                "N": self.N, "kind": self.kind, "operator": self.operator,
                **({} if self.schema == SCHEMA_1 else {"blocks": list(self.blocks)}),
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
        """The certificate as JSON text (:meth:`to_dict`, sorted keys, no NaN literals).

        Parameters
        ----------
        indent : int or None
            JSON indentation (``None``: one line).

        Returns
        -------
        str
            The text :meth:`from_json` and ``liftedilc verify`` read.

        Examples
        --------
        >>> import numpy as np
        >>> from liftedilc.certification import certify
        >>> '"verdict": "monotonic"' in certify(np.diag([0.5, 0.25])).to_json()
        True
        """
        return dumps(self.to_dict(), indent=indent)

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
                       created=d.get("created", ""), schema=d["schema"],
                       blocks=tuple(int(b) for b in d.get("blocks", (1, 1))))
        except (TypeError, ValueError) as exc:
            raise CertificateError(f"malformed certificate: {exc}") from exc

    @classmethod
    def from_json(cls, text: str) -> Certificate:
        """Parse a certificate's JSON text (duplicate keys and NaN literals refused).

        Parameters
        ----------
        text : str
            The JSON (:meth:`to_json`).

        Returns
        -------
        Certificate
            The certificate, not re-checked
            (:func:`~liftedilc.certification.verify_certificate` does that).

        Raises
        ------
        CertificateError
            For invalid JSON, an unsupported schema or a missing or malformed field.

        Examples
        --------
        >>> import numpy as np
        >>> from liftedilc.certification import Certificate, certify
        >>> Certificate.from_json(certify(np.diag([0.5, 0.25])).to_json()).verdict
        'monotonic'
        """
        return cls.from_dict(_parse(text, "<string>"))

    @classmethod
    def load(cls, path: str | os.PathLike) -> Certificate:
        """Read a certificate file (:meth:`save`).

        Parameters
        ----------
        path : path
            The JSON file.

        Returns
        -------
        Certificate
            The certificate, not re-checked.

        Raises
        ------
        CertificateError
            When the file does not exist, cannot be read, or is not a certificate.

        Examples
        --------
        >>> import numpy as np, pathlib, tempfile
        >>> from liftedilc.certification import Certificate, certify
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "cert.json"
        >>> _ = certify(np.diag([0.5, 0.25])).save(path)
        >>> Certificate.load(path).N
        2
        """
        return cls.from_dict(_read(path))


def _parse(text: str, where: str) -> dict:
    try:
        enc = strict_loads(text)
    except json.JSONDecodeError as exc:
        raise CertificateError(
            f"{where} is not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg}); "
            "the certificate file is corrupted or truncated") from exc
    except ValueError as exc:
        raise CertificateError(f"{where}: {exc}; the certificate is refused") from exc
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
    if schema not in READABLE_SCHEMAS:
        raise CertificateError(f"unsupported certificate schema {schema!r} (this version "
                               f"reads {', '.join(map(repr, READABLE_SCHEMAS))})")
    required = _REQUIRED if schema == SCHEMA_1 else (*_REQUIRED, "blocks")
    missing = [k for k in required if k not in enc]
    if missing:
        raise CertificateError(f"certificate is missing field(s): {', '.join(missing)}")



def __getattr__(name: str):
    # Verification moved to liftedilc.certification.verify; the old import path keeps
    # working (verify imports this module, so the name is resolved on first use).
    if name in ("verify_certificate", "Verification"):
        from . import verify

        return getattr(verify, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["SCHEMA", "SCHEMA_1", "READABLE_SCHEMAS", "VERIFY_RTOL", "MAX_STORED_DENSE_N",
           "Certificate", "operator_record", "operator_from_record", "library_versions",
           "content_hash"]
