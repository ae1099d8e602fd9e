"""The generic parts of a command-line job: progress, refusing outputs, certificate reports.

An application's jobs (e.g. :mod:`liftedilc.apps.amb.workflows`) build everything in
memory first and write their output folder last, through
:class:`~liftedilc.outputs.OutputFolder`: either all files are written (atomically, one by
one) or, when a file exists and ``force`` is not given, none is. This module holds what
does not depend on the application:

* :class:`Progress` -- step-by-step messages on stderr;
* :func:`refuse_existing` -- fail before any computation when planned outputs exist;
* :func:`certificate_files` -- certificates as named JSON files, each written once;
* :func:`add_certificate_figures` -- the figures of a certified operator in a report;
* :func:`verify_file` and :func:`report_from_certificate` -- ``liftedilc verify`` and
  ``liftedilc report``, which need nothing but the certificate file.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import TextIO

from liftedilc.certification import (
    Certificate,
    Verification,
    operator_from_record,
    verify_certificate,
)
from liftedilc.errors import CertificateError
from liftedilc.operators.base import as_operator
from liftedilc.outputs import check_output_folder
from liftedilc.reporting import plots
from liftedilc.reporting.html import Report

#: Signature of a progress callback: one message per step.
ProgressCallback = Callable[[str], None]


class Progress:
    """Step-by-step progress on stderr (``quiet=True`` silences it).

    Each message is prefixed with the seconds since the object was made.

    Examples
    --------
    >>> import io
    >>> from liftedilc.reporting.jobs import Progress
    >>> buf = io.StringIO()
    >>> Progress(stream=buf)("certifying")
    >>> buf.getvalue().endswith("] certifying\\n")
    True
    """

    def __init__(self, quiet: bool = False, stream: TextIO | None = None):
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()

    def __call__(self, message: str) -> None:
        if not self.quiet:
            print(f"[{time.perf_counter() - self.t0:6.1f} s] {message}", file=self.stream,
                  flush=True)


def silent(message: str) -> None:
    """The progress callback that reports nothing (the default of every job)."""
    return None


def refuse_existing(out: str | os.PathLike, names: Iterable[str], force: bool) -> None:
    """Fail before any computation when the outputs cannot be written (nothing is written).

    Raises
    ------
    OutputFolderError
        When ``out`` cannot be created or written (under a regular file, read-only).
    OutputExistsError
        When one of ``names`` exists in ``out`` and ``force`` is False.
    """
    check_output_folder(out, force=force, names=list(names))


def certificate_files(certificates: Mapping[str, Certificate], stem: str) -> dict[str, str]:
    """Certificates as JSON file contents, one file per distinct certificate.

    The first certificate is ``{stem}.json``; each further one ``{stem}-{key}.json``. A
    certificate that appears under several keys (one trial map shared by several schemes)
    is written once, under the first.

    Examples
    --------
    >>> from liftedilc.reporting.jobs import certificate_files
    >>> class C:
    ...     def to_json(self):
    ...         return "{}"
    >>> a, b = C(), C()
    >>> sorted(certificate_files({"classical": a, "composite": a, "other": b}, "cert"))
    ['cert-other.json', 'cert.json']
    """
    files: dict[str, str] = {}
    seen: list[Certificate] = []
    for key, cert in certificates.items():
        if any(cert is c for c in seen):
            continue
        seen.append(cert)
        name = f"{stem}.json" if len(seen) == 1 else f"{stem}-{key}.json"
        files[name] = cert.to_json()
    return files


def add_certificate_figures(report: Report, T, certificate: Certificate | None = None, *,
                            prefix: str = "",
                            frequency_caption: str = "|T(e^jw)| against 1 with the certified "
                                                     "bounds.",
                            svd_caption: str = "Singular values of the trial map.") -> None:
    """Add the figures of a (certified) trial map: frequency response and singular values.

    The frequency response needs a Toeplitz operator (``is_toeplitz``); the singular values
    a dense SVD, drawn up to :data:`~liftedilc.reporting.plots.SVD_PLOT_MAX_N`.
    """
    op = as_operator(T)
    if op.is_toeplitz:
        report.figure(f"{prefix}frequency_response",
                      plots.plot_frequency_response(op, certificate=certificate),
                      frequency_caption)
    if op.shape[0] <= plots.SVD_PLOT_MAX_N:
        report.figure(f"{prefix}singular_values", plots.plot_singular_values(T), svd_caption)


def verify_file(path: str | os.PathLike) -> Verification:
    """``liftedilc verify CERT.json``: recompute and compare (see :mod:`.certificate`)."""
    return verify_certificate(path)


def _recheck_text(path: str | os.PathLike, report: Report) -> None:
    """Re-check the certificate before rendering it; a forged one raises, nothing is written."""
    try:
        check = verify_certificate(path)
    except CertificateError as exc:
        if "does not store" not in str(exc):
            raise
        report.text(f"NOT RE-CHECKED: {exc}", css_class="verdict-bad")
        return
    if not check:
        raise CertificateError(
            f"{path} does not verify, no report written: " + "; ".join(
                f"{m[0]}: stored {m[1]!r}, recomputed {m[2]!r}" for m in check.mismatches))
    report.text(f"Re-checked by liftedilc verify: {check.report()}", css_class="verdict-ok")


def report_from_certificate(path: str | os.PathLike, out: str | os.PathLike, *,
                            force: bool = False) -> list[Path]:
    """``liftedilc report CERT.json --out DIR``: an HTML report of a stored certificate.

    Raises
    ------
    CertificateError
        When the certificate does not verify (no report is written).
    OutputExistsError
        When ``out`` holds a file of the report and ``force`` is False.
    """
    cert = Certificate.load(path)
    rep = Report(f"liftedilc certificate: {Path(path).name}")
    _recheck_text(path, rep)
    rep.preformatted(cert.summary())
    rec = cert.operator
    if rec.get("data") is not None:
        add_certificate_figures(rep, operator_from_record(rec), cert)
    else:
        rep.text("The certificate does not store its operator; no figures.")
    return rep.write(out, force=force)


__all__ = ["ProgressCallback", "Progress", "silent", "refuse_existing", "certificate_files",
           "add_certificate_figures", "verify_file", "report_from_certificate"]
