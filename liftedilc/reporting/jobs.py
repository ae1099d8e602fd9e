"""The generic parts of a command-line job: progress, refusing outputs, certificate reports.

An application's jobs (e.g. :mod:`liftedilc.apps.amb.workflows`) build everything in
memory first and write their output folder last, through
:class:`~liftedilc.outputs.OutputFolder`: the folder appears complete or not at all, and
when a file exists and ``force`` is not given, nothing is written. This module holds what
does not depend on the application:

* :class:`Progress` -- step-by-step messages on stderr;
* :func:`refuse_existing` -- fail before any computation when the output folder cannot be
  written or planned outputs exist;
* :func:`certificate_files` -- certificates as named JSON files, each written once;
* :func:`add_certificate_figures` -- the figures of a certified operator in a report;
* :func:`verify_file` and :func:`report_from_certificate` -- ``liftedilc verify`` and
  ``liftedilc report``, which need nothing but the certificate file;
* :func:`report` -- the same report from Python, for a :class:`Certificate` in memory;
* :func:`proven_text` -- one paragraph: what a certificate proves and what it does not.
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
from liftedilc.errors import CertificateError, ParameterError
from liftedilc.operators.base import as_operator
from liftedilc.outputs import check_output_folder
from liftedilc.reporting import plots
from liftedilc.reporting.html import Report

#: Signature of a progress callback: one message per step.
ProgressCallback = Callable[[str], None]


#: Longest silence of a :class:`Progress` with a heartbeat [s]: a step still running
#: after this long is reported again (step and elapsed time).
HEARTBEAT_S = 5.0


class Progress:
    """Step-by-step progress on stderr (``quiet=True`` silences it).

    Each message is prefixed with the seconds since the object was made. With
    ``heartbeat`` (seconds) a background thread repeats the current step with its elapsed
    time whenever nothing was printed for that long (``... still <step> (12 s in this
    step)``), so that long work is never silent; :meth:`close` stops it.

    Parameters
    ----------
    quiet : bool
        Print nothing.
    stream : text stream, optional
        Where to print (default: ``sys.stderr``).
    heartbeat : float, optional
        Longest silence [s] before the current step is repeated (e.g.
        :data:`HEARTBEAT_S`); ``None``: no heartbeat thread.

    Examples
    --------
    >>> import io
    >>> from liftedilc.reporting.jobs import Progress
    >>> buf = io.StringIO()
    >>> Progress(stream=buf)("certifying")
    >>> buf.getvalue().endswith("] certifying\\n")
    True
    """

    def __init__(self, quiet: bool = False, stream: TextIO | None = None, *,
                 heartbeat: float | None = None):
        import threading

        self.quiet = quiet
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.heartbeat = heartbeat
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._step: str | None = None
        self._step_t = self._last = self.t0
        self._thread = None
        if heartbeat is not None and not quiet:
            self._thread = threading.Thread(target=self._beat, daemon=True,
                                            name="liftedilc-progress")
            self._thread.start()

    def _print(self, text: str) -> None:
        now = time.perf_counter()
        print(f"[{now - self.t0:6.1f} s] {text}", file=self.stream, flush=True)
        self._last = now

    def __call__(self, message: str) -> None:
        if self.quiet:
            return
        with self._lock:
            self._step, self._step_t = message, time.perf_counter()
            self._print(message)

    def _beat(self) -> None:
        poll = min(1.0, self.heartbeat / 5)
        wait = poll
        while not self._stop.wait(wait):
            with self._lock:
                now = time.perf_counter()
                # A few ms early rather than late: the wake-up itself takes time.
                if self._step is not None and now - self._last >= self.heartbeat - 0.02:
                    self._print(f"... still {self._step} ({now - self._step_t:.0f} s in "
                                "this step)")
                # Wake at the deadline, not on the next poll after it (no step yet: poll).
                wait = poll if self._step is None else min(poll, max(
                    0.005, self._last + self.heartbeat - 0.02 - time.perf_counter()))

    def close(self) -> None:
        """Stop the heartbeat (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None


def silent(message: str) -> None:
    """The progress callback that reports nothing (the default of every job).

    Parameters
    ----------
    message : str
        The step's message (ignored).

    Examples
    --------
    >>> from liftedilc.reporting.jobs import silent
    >>> silent("certifying")
    """
    return None


def refuse_existing(out: str | os.PathLike, names: Iterable[str], force: bool) -> None:
    """Fail before any computation when the outputs cannot be written (nothing is written).

    Parameters
    ----------
    out : path
        The output folder (need not exist).
    names : iterable of str
        The file names the job will write there.
    force : bool
        Whether existing files of those names may be replaced.

    Raises
    ------
    OutputFolderError
        When ``out`` cannot be created or written (under a regular file, read-only).
    OutputExistsError
        When one of ``names`` exists in ``out`` and ``force`` is False.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from liftedilc.reporting.jobs import refuse_existing
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> refuse_existing(d, ["report.html"], force=False)       # nothing there yet
    >>> _ = (d / "report.html").write_text("old")
    >>> refuse_existing(d, ["report.html"], force=False)
    Traceback (most recent call last):
    ...
    liftedilc.errors.OutputExistsError: ... already holds report.html; nothing was written...
    """
    check_output_folder(out, force=force, names=list(names))


def certificate_files(certificates: Mapping[str, Certificate], stem: str) -> dict[str, str]:
    """Certificates as JSON file contents, one file per distinct certificate.

    The first certificate is ``{stem}.json``; each further one ``{stem}-{key}.json``. A
    certificate that appears under several keys (one trial map shared by several schemes)
    is written once, under the first.

    Parameters
    ----------
    certificates : Mapping of str to Certificate
        Certificates by key (e.g. the scheme they certify), in the order to write.
    stem : str
        File name stem (``certificate``).

    Returns
    -------
    dict of str to str
        File name to JSON text (:meth:`Certificate.to_json`).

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
                            svd_caption: str = "Singular values of the trial map.",
                            dt: float | None = None) -> None:
    """Add the figures of a (certified) trial map: frequency response and singular values.

    The frequency response needs a Toeplitz operator (``is_toeplitz``); its axis is in Hz
    when the sample time ``dt`` [s] is given. The singular values need a dense SVD, drawn
    up to :data:`~liftedilc.reporting.plots.SVD_PLOT_MAX_N` and only when the certificate
    computed one (its ``norm["dense"]``).

    Parameters
    ----------
    report : Report
        The report to add the figures to.
    T : LiftedOperator or ndarray
        The trial map.
    certificate : Certificate, optional
        Its certificate: the bounds drawn on the frequency response.
    prefix : str
        Prefix of the figure names (several trial maps in one report).
    frequency_caption, svd_caption : str
        Captions of the two figures.
    dt : float, optional
        Sample time [s].

    Raises
    ------
    SystemTypeError, DimensionError
        From :func:`~liftedilc.operators.as_operator` when ``T`` is not an operator.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification import certify
    >>> from liftedilc.reporting.html import Report
    >>> from liftedilc.reporting.jobs import add_certificate_figures
    >>> T = np.diag([0.5, 0.25])
    >>> r = Report("demo")
    >>> add_certificate_figures(r, T, certify(T))
    >>> sorted(r.figure_files)
    ['singular_values.png']
    """
    op = as_operator(T)
    if op.is_toeplitz and tuple(op.blocks) != (1, 1):
        # A block (MIMO) trial map: the largest singular value of its matrix symbol.
        report.figure(f"{prefix}frequency_response",
                      plots.plot_sigma_max_response(op, certificate=certificate, dt=dt),
                      "sigma_max(T(e^jw)) against 1 with the certified bounds.")
    elif op.is_toeplitz:
        report.figure(f"{prefix}frequency_response",
                      plots.plot_frequency_response(op, certificate=certificate, dt=dt),
                      frequency_caption)
    # Only the singular values the certificate used: a report does not plot a dense SVD
    # that the certificate it shows did not compute.
    used_dense = certificate is None or certificate.norm.get("dense") is not None
    if op.shape[0] <= plots.SVD_PLOT_MAX_N and used_dense:
        report.figure(f"{prefix}singular_values", plots.plot_singular_values(T), svd_caption)


def verify_file(path: str | os.PathLike) -> Verification:
    """``liftedilc verify CERT.json``: recompute and compare (see :mod:`.certificate`).

    Parameters
    ----------
    path : path
        The certificate file.

    Returns
    -------
    Verification
        Truthy when every recomputed field agrees.

    Raises
    ------
    CertificateError
        When the file is missing, unreadable or not a certificate.

    Examples
    --------
    >>> import numpy as np, pathlib, tempfile
    >>> from liftedilc.certification import certify
    >>> from liftedilc.reporting.jobs import verify_file
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "cert.json"
    >>> _ = certify(np.diag([0.5, 0.25])).save(path)
    >>> bool(verify_file(path))
    True
    """
    return verify_certificate(path)


def _bound(x: float | None) -> str:
    """A bound to 9 digits, or to all 17 when 9 would round it onto 1 (1 is the threshold)."""
    if x is None:
        return "not computed"
    text = f"{x:.9g}"
    return f"{x:.17g}" if float(text) == 1.0 and x != 1.0 else text


#: Operator kinds whose map is the input recursion ``u_(k+1) - u_inf = T_u (u_k - u_inf)``
#: (a Q-filtered law: its error recursion does not close).
_INPUT_MAPS = frozenset({"q_filtered_map"})


def proven_text(certificate: Certificate, signal: str | None = None) -> str:
    """One paragraph: what the certificate proves about the trial map, and what it does not.

    Parameters
    ----------
    certificate : Certificate
        The certificate.
    signal : {"error", "input"}, optional
        What the map propagates from trial to trial: the error (``e_(k+1) = T e_k``) or,
        for a Q-filtered law, the input's distance to its converged value (``u_(k+1) -
        u_inf = T_u (u_k - u_inf)``; the error then converges to ``e_inf`` but need not
        shrink at every trial). Default: ``"input"`` for a stored Q-filtered map, else
        ``"error"``.

    Returns
    -------
    str
        The paragraph: the verdict with its bound, whether it holds for every N, and what
        the model does not cover.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification import certify
    >>> from liftedilc.reporting.jobs import proven_text
    >>> proven_text(certify(np.diag([0.5, 0.25]))).split(":")[0]
    'Proven (N = 2)'
    """
    c = certificate
    if signal is None:
        signal = "input" if (c.operator or {}).get("kind") in _INPUT_MAPS else "error"
    if signal not in ("error", "input"):
        raise ParameterError(f"signal must be 'error' or 'input', got {signal!r}")
    lo, up, N = _bound(c.lower), _bound(c.upper), c.N
    rho_up = c.spectral_radius.get("upper")
    sup = c.sup
    shrinks = ("the error's 2-norm shrinks by at least that factor from every trial to the "
               "next (monotonic convergence)." if signal == "error" else
               "the input's distance to its converged value shrinks by at least that factor "
               "from every trial to the next (monotonic convergence of the input; the error "
               "converges to its converged value e_inf = r - G u_inf, not necessarily "
               "monotonically; with Q not 1, e_inf is not zero in general).")
    # What the map propagates: the error itself, or the input's distance to u_inf.
    what = "error" if signal == "error" else "input's distance to its converged value"
    if signal == "input":
        N = f"{N} input samples"
    text = {
        "monotonic": f"Proven (N = {N}): ||T||_2 <= {up} < 1, so {shrinks}",
        "not monotonic": f"Proven (N = {N}): ||T||_2 >= {lo} > 1, so some {what} grows from "
                         "one trial to the next: the convergence is not monotonic.",
        "asymptotic only": f"Proven (N = {N}): the spectral radius is at most "
                           f"{_bound(rho_up)} < 1, so the {what} converges as the trials go "
                           f"on, but ||T||_2 >= {lo} > 1: not monotonically (it can grow "
                           "first, possibly by a large factor).",
        "divergent": f"Proven (N = {N}): the spectral radius exceeds 1 (||T||_2 >= {lo}): "
                     f"the {what} grows without bound from trial to trial.",
        "inconclusive": f"Not proven either way (N = {N}): {lo} <= ||T||_2 <= {up} straddle "
                        "1, so monotonic convergence can be neither proven nor refuted in "
                        "floating point.",
    }.get(c.verdict, f"Verdict {c.verdict!r}: {c.reason}.")
    if sup is not None and sup < 1:
        text += f" sup_w |T(e^jw)| <= {_bound(sup)} < 1 holds for every trial length N."
    elif c.verdict == "monotonic":
        text += " Not proven: other trial lengths (no N-independent bound below 1)."
    return (text + " Not covered: a machine that differs from the model this trial map was "
            "built from, nonlinearity, noise and actuator limits.")


def _recheck(source, report: Report, operator=None) -> None:
    """Re-check the certificate before rendering it; a forged one raises, nothing is written."""
    try:
        check = verify_certificate(source, operator=operator)
    except CertificateError as exc:
        if "does not store" not in str(exc):
            raise
        report.message(f"NOT RE-CHECKED: {exc}", "warning")
        return
    if not check:
        where = source if isinstance(source, (str, os.PathLike)) else "the certificate"
        raise CertificateError(
            f"{where} does not verify, no report written: " + "; ".join(
                f"{m[0]}: stored {m[1]!r}, recomputed {m[2]!r}" for m in check.mismatches))
    report.message(f"Re-checked by liftedilc verify: {check.report()}", "ok")


def _note_grade(note: str) -> str:
    """Certificate notes are explanations, except those that say a bound is missing."""
    return "warning" if note.startswith(("no N-independent bound", "NOT", "WARNING")) else "note"


def certificate_rows(certificate: Certificate) -> list[list[str]]:
    """The certificate's numbers as ``[quantity, value, method]`` rows (nothing as nan).

    Parameters
    ----------
    certificate : Certificate
        The certificate.

    Returns
    -------
    list of list of str
        Seven rows: verdict, N, upper and lower bound on ``||T||_2``, spectral radius,
        N-independent bound, frequency bound (``not computed`` where missing).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification import certify
    >>> from liftedilc.reporting.jobs import certificate_rows
    >>> rows = certificate_rows(certify(np.diag([0.5, 0.25])))
    >>> [r[0] for r in rows[:3]], rows[0][1]
    (['verdict', 'trial length N', 'upper bound on ||T||_2'], 'monotonic')
    """
    c = certificate
    sr = c.spectral_radius
    rho = (_bound(c.rho) if sr.get("exact") else
           f"<= {_bound(sr.get('upper'))}" + (f", >= {_bound(sr['lower'])}"
                                              if sr.get("lower") is not None else ""))
    fb = c.frequency_bound
    return [
        ["verdict", c.verdict, c.reason],
        ["trial length N", str(c.N), f"operator: {c.kind}"],
        ["upper bound on ||T||_2", _bound(c.upper), c.norm.get("upper_method", "")],
        ["lower bound on ||T||_2", _bound(c.lower), c.norm.get("lower_method", "")],
        ["spectral radius rho(T)", rho, sr.get("method", "")],
        ["sup_w |T(e^jw)| (every N)",
         _bound(c.sup) if c.sup is not None else "not computed",
         "" if c.sup is not None else "no stable realization of T, or not needed for the "
         "verdict (see the notes)"],
        ["frequency bound on ||T||_2", _bound(fb["upper"]) if fb else "not computed",
         fb.get("method", "") if fb else "not a Toeplitz operator, or not needed"],
    ]


def report(certificate, out: str | os.PathLike, *, force: bool = False,
           title: str | None = None, operator=None, dt: float | None = None,
           recheck: bool = True) -> list[Path]:
    """An HTML report of a certificate, from Python (``liftedilc report`` on the CLI).

    Parameters
    ----------
    certificate : Certificate or path
        The certificate, or its JSON file.
    out : path
        Output folder: ``report.html`` and the figures (appears complete or not at all).
    force : bool
        Replace the files of an earlier report.
    title : str, optional
        Default: the certificate's label (the user's name for the trial map).
    operator : optional
        The trial map, when the certificate does not store it (its hash must match).
    dt : float, optional
        Sample time [s]: the frequency axis in Hz.
    recheck : bool
        Re-check the certificate (:func:`~liftedilc.certification.verify_certificate`)
        first; one that does not verify is refused.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    CertificateError
        When the certificate does not verify (no report is written).
    OutputFolderError, OutputExistsError
        When ``out`` cannot be written, or holds a file of the report and not ``force``
        (checked before anything is computed).

    Examples
    --------
    >>> import numpy as np, tempfile
    >>> from liftedilc.certification import certify
    >>> from liftedilc.reporting import report
    >>> files = report(certify(np.diag([0.5, 0.25]), label="my map"), tempfile.mkdtemp())
    >>> [p.name for p in files]
    ['singular_values.png', 'report.html']
    """
    check_output_folder(out, force=force, names=["report.html"])
    source = certificate
    cert = (certificate if isinstance(certificate, Certificate)
            else Certificate.load(certificate))
    name = cert.label or (Path(certificate).name if not isinstance(certificate, Certificate)
                          else "trial map")
    rep = Report(title or f"{name}: certificate report ({cert.verdict})")
    rep.summary(proven_text(cert))
    if recheck:
        _recheck(source, rep, operator)
    rep.heading("Certificate")
    rep.table(["quantity", "value", "method / why"], certificate_rows(cert))
    for note in cert.notes:
        rep.message(note, _note_grade(note))
    rep.preformatted(cert.summary())
    T = operator
    if T is None and cert.operator.get("data") is not None:
        T = operator_from_record(cert.operator)
    if T is not None:
        add_certificate_figures(rep, T, cert, dt=dt)
    else:
        rep.message("The certificate does not store its operator: no figures (pass "
                    "operator= to draw them).", "note")
    return rep.write(out, force=force)


def report_from_certificate(path: str | os.PathLike, out: str | os.PathLike, *,
                            force: bool = False) -> list[Path]:
    """``liftedilc report CERT.json --out DIR``: :func:`report` of a stored certificate.

    Parameters
    ----------
    path : path
        The certificate file (re-checked first).
    out : path
        The output folder.
    force : bool
        Replace the files of an earlier report.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    CertificateError
        When the certificate does not verify (no report is written).
    OutputExistsError
        When ``out`` holds a file of the report and ``force`` is False.

    Examples
    --------
    >>> import numpy as np, pathlib, tempfile
    >>> from liftedilc.certification import certify
    >>> from liftedilc.reporting.jobs import report_from_certificate
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = certify(np.diag([0.5, 0.25])).save(d / "cert.json")
    >>> [p.name for p in report_from_certificate(d / "cert.json", d / "report")]
    ['singular_values.png', 'report.html']
    """
    return report(path, out, force=force)


__all__ = ["HEARTBEAT_S", "ProgressCallback",
           "Progress", "silent", "refuse_existing", "certificate_files",
           "add_certificate_figures", "verify_file", "proven_text", "certificate_rows",
           "report", "report_from_certificate"]
