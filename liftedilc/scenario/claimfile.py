"""Claim files: sealed JSON (schema, content hash) and the scenario a claim embeds.

The primitives every claim file uses, below both the generic claims
(:mod:`liftedilc.scenario.claims`) and the no-reset certificate
(:mod:`liftedilc.scenario.noreset`): :func:`seal` writes a claim with its own SHA-256,
:func:`read_claim_text` checks it (strict JSON: no duplicate keys, no NaN/Infinity), and
:func:`scenario_section` / :func:`scenario_from_section` carry a scenario file and its data
files (text and hashes) inside a claim so that the claim can be recomputed anywhere.
"""

from __future__ import annotations

import atexit
import hashlib
import os
import shutil
import tempfile
from pathlib import Path

from liftedilc.errors import CertificateError
from liftedilc.jsonio import decode_floats, dumps, jsonable, roundtrip, strict_loads


def _canonical(body: dict) -> bytes:
    return dumps(body, canonical=True, default=float).encode()


def claim_hash(doc: dict) -> str:
    """SHA-256 of a claim's canonical JSON without its ``claim_sha256`` field.

    Parameters
    ----------
    doc : dict
        A claim (parsed JSON); its ``claim_sha256`` key, if any, is left out.

    Returns
    -------
    str
        64 hexadecimal digits (canonical JSON: sorted keys, no spaces).

    Raises
    ------
    ValueError
        For a non-finite float in ``doc``.

    Examples
    --------
    >>> from liftedilc.scenario.claims import claim_hash
    >>> claim_hash({"a": 1}) == claim_hash({"a": 1, "claim_sha256": "anything"})
    True
    """
    return hashlib.sha256(_canonical({k: v for k, v in doc.items()
                                      if k != "claim_sha256"})).hexdigest()


def seal(schema: str, body: dict) -> str:
    """The claim file's text: ``body`` with its ``schema`` and ``claim_sha256``.

    Parameters
    ----------
    schema : str
        The claim's schema (:data:`FILTER_SCHEMA`, :data:`ROBUST_SCHEMA`,
        :data:`SCENARIO_CHECK_SCHEMA`).
    body : dict
        The content (numpy numbers are written as floats).

    Returns
    -------
    str
        Indented JSON with sorted keys and a final newline.

    Raises
    ------
    ValueError
        For a non-finite float in ``body``.

    Examples
    --------
    >>> from liftedilc.scenario.claims import seal, read_claim_text
    >>> text = seal("liftedilc.claims.filter/1", {"law": {"taps": [1.0]}})
    >>> read_claim_text(text, "x")["law"]
    {'taps': [1.0]}
    """
    doc = jsonable({"schema": schema, **body}, default=float)
    doc["claim_sha256"] = claim_hash(doc)
    return dumps(doc, indent=1) + "\n"


def read_claim_text(text: str, where: str, schema: str | None = None) -> dict:
    """Parse and check a claim: strict JSON, its schema, its own hash.

    Parameters
    ----------
    text : str
        The file's text.
    where : str
        The file name, for messages.
    schema : str, optional
        The schema required (any when ``None``).

    Returns
    -------
    dict
        The parsed claim.

    Raises
    ------
    CertificateError
        Naming the file and what is wrong: invalid JSON or duplicate keys, no or another
        schema, a ``claim_sha256`` that does not match (an edit).

    Examples
    --------
    >>> from liftedilc.scenario.claims import read_claim_text, seal
    >>> text = seal("liftedilc.claims.filter/1", {"law": {"taps": [1.0]}})
    >>> read_claim_text(text.replace("1.0", "2.0"), "filter.json")
    Traceback (most recent call last):
    ...
    liftedilc.errors.CertificateError: filter.json: claim_sha256 does not match the content ...
    """
    try:
        doc = strict_loads(text)
    except ValueError as exc:
        raise CertificateError(f"{where}: {exc}") from exc
    if not isinstance(doc, dict) or "schema" not in doc:
        raise CertificateError(f"{where}: not a liftedilc claim file (no 'schema' field)")
    if schema is not None and doc["schema"] != schema:
        raise CertificateError(f"{where}: schema {doc['schema']!r}, expected {schema!r}")
    if doc.get("claim_sha256") != claim_hash(doc):
        raise CertificateError(f"{where}: claim_sha256 does not match the content (the file "
                               "was edited after it was written)")
    try:
        return decode_floats(doc)
    except ValueError as exc:
        raise CertificateError(f"{where}: {exc}") from exc


def read_claim(path: str | os.PathLike, schema: str | None = None) -> dict:
    """Read and check a claim file (:func:`read_claim_text`).

    Parameters
    ----------
    path : path
        The claim file.
    schema : str, optional
        The schema required.

    Returns
    -------
    dict
        The parsed claim.

    Raises
    ------
    CertificateError
        When the file does not exist, cannot be read, or does not check.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from liftedilc.scenario.claims import read_claim, seal
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "filter.json"
    >>> _ = path.write_text(seal("liftedilc.claims.filter/1", {"law": {"taps": [1.0]}}))
    >>> read_claim(path, "liftedilc.claims.filter/1")["law"]
    {'taps': [1.0]}
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise CertificateError(f"{p} does not exist") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise CertificateError(f"cannot read {p}: {exc}") from exc
    return read_claim_text(text, str(p), schema)


def file_sha256(data: bytes) -> str:
    """SHA-256 (hex) of a data file's bytes, as claims bind embedded data files.

    Parameters
    ----------
    data : bytes
        The file's content.

    Returns
    -------
    str
        64 hexadecimal digits.

    Examples
    --------
    >>> from liftedilc.scenario.claimfile import file_sha256
    >>> file_sha256(b"")[:12]
    'e3b0c44298fc'
    """
    return hashlib.sha256(data).hexdigest()


# -- the scenario a claim is about ------------------------------------------------------
def portable_scenario(sc) -> tuple[dict, dict[str, Path]]:
    """The scenario with its data files renamed (``table-key-name``) and the files named.

    The run folder keeps the copies in ``RUN/data``; a claim embeds them.

    Parameters
    ----------
    sc : GenericScenario
        The scenario.

    Returns
    -------
    tables : dict
        The scenario's TOML content with each data file key replaced by its new name.
    files : dict of str to Path
        New name to the original file.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "fir", "taps": [0.5]}, "trial": {"N": 20, "dt": 0.01}})
    >>> from liftedilc.scenario.claims import portable_scenario
    >>> tables, files = portable_scenario(sc)
    >>> tables["trial"], files                     # no data files
    ({'N': 20, 'dt': 0.01}, {})
    """
    raw = roundtrip(sc.raw, default=str)
    copies: dict[str, Path] = {}
    for table, key, path in (("plant", "impulse", sc.impulse), ("plant", "frf", sc.frf),
                             ("reference", "file", sc.reference.get("file"))):
        if path is not None:
            # A file that already carries the prefix (a scenario rebuilt from a claim or a
            # run folder) keeps its name: the prefix is added once.
            prefix, base = f"{table}-{key}-", Path(path).name
            name = base if base.startswith(prefix) else prefix + base
            raw[table][key] = name
            copies[name] = Path(path)
    return raw, copies


def scenario_section(sc) -> dict:
    """The scenario's tables (data files renamed) and the data files' text and hashes.

    Parameters
    ----------
    sc : GenericScenario
        The scenario.

    Returns
    -------
    dict
        ``tables`` (:func:`portable_scenario`), ``data`` (name to ``{"sha256", "text"}``)
        and ``source`` (the file name).

    Raises
    ------
    OSError
        When a data file cannot be read any more.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "fir", "taps": [0.5]}, "trial": {"N": 20, "dt": 0.01}})
    >>> from liftedilc.scenario.claims import scenario_section
    >>> sorted(scenario_section(sc))
    ['data', 'source', 'tables']
    """
    raw, copies = portable_scenario(sc)
    data = {}
    for name, src in copies.items():
        blob = Path(src).read_bytes()
        data[name] = {"sha256": file_sha256(blob), "text": blob.decode("utf-8")}
    return {"tables": raw, "data": data, "source": str(sc.source)}


def scenario_from_section(section: dict, where: str, *, law: dict | None = None):
    """The :class:`~liftedilc.scenario.schema.GenericScenario` a claim stores (data checked).

    ``law`` replaces its ``[law]`` table. The embedded data files are written to a
    temporary folder removed when the process exits (the build reads them lazily).

    Parameters
    ----------
    section : dict
        A claim's ``scenario`` section (:func:`scenario_section`).
    where : str
        The claim file, for messages.
    law : dict, optional
        A ``[law]`` table that replaces the stored one.

    Returns
    -------
    GenericScenario
        The checked scenario.

    Raises
    ------
    CertificateError
        When an embedded data file does not match its hash or the section is corrupted.
    ScenarioError
        When the stored tables are not a valid scenario.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "fir", "taps": [0.5]}, "trial": {"N": 20, "dt": 0.01}})
    >>> from liftedilc.scenario.claims import scenario_from_section, scenario_section
    >>> back = scenario_from_section(scenario_section(sc), "filter.json",
    ...                              law={"type": "p", "kp": 0.25})
    >>> back.N, back.law
    (20, {'type': 'p', 'kp': 0.25})
    """
    from liftedilc.scenario.schema import parse_generic

    tmp = Path(tempfile.mkdtemp(prefix="liftedilc-claim-"))
    _TEMPS.append(tmp)
    try:
        for name, rec in section.get("data", {}).items():
            blob = str(rec["text"]).encode("utf-8")
            if file_sha256(blob) != rec["sha256"] or Path(name).name != name:
                raise CertificateError(f"{where}: embedded data file {name!r} does not match "
                                       "its hash")
            (tmp / name).write_bytes(blob)
        tables = dict(section["tables"])
        if law is not None:
            tables["law"] = law
        return parse_generic(tables, source=where, base=tmp)
    except (KeyError, TypeError, AttributeError) as exc:
        raise CertificateError(f"{where}: corrupted scenario section: {exc}") from exc


_TEMPS: list[Path] = []


@atexit.register
def _cleanup() -> None:
    for p in _TEMPS:
        shutil.rmtree(p, ignore_errors=True)


__all__ = ["claim_hash", "seal", "read_claim_text", "read_claim", "file_sha256",
           "portable_scenario", "scenario_section", "scenario_from_section"]
