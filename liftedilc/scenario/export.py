"""``liftedilc export DIR --format csv|c --out OUT``: the certified law for a real-time target.

The law of a verified ``synthesize`` folder (:mod:`liftedilc.scenario.claims`) is written
as numbers a controller can run between trials, with the procedure that reproduces the
lifted law :class:`~liftedilc.laws.q_filtered.QFilteredLaw` exactly (to rounding):

1. After trial ``k``, with the error ``e(0..N-1)`` (samples ``1..N`` of the trial) and the
   input ``u(0..N+lead-1)`` that was applied (its sample ``j`` at trial time
   ``(j - lead) dt``: the input window starts ``lead`` samples before the error window),
   form ``x(j) = u(j) + sum_i l(j - i) e(i)`` for ``j = 0 .. N + lead - 1`` -- the full
   convolution of the taps ``l(0..n-1)`` with ``e``, its first ``N + lead`` samples (tap
   ``j`` acts at offset ``j - lead`` samples: the first ``lead`` taps look ahead).
2. Forward pass: ``y = F x``, the Butterworth filter ``F`` as cascaded second-order
   sections (direct form II transposed, ``a0 = 1``), **zero initial state**, over the
   ``N + lead`` samples.
3. Backward pass: reverse ``y``, filter it with the same sections from zero state, reverse
   the result: ``u_next = J F J F x`` (the zero-phase ``Q = F^T F``; no padding, no
   initial-condition matching -- unlike ``scipy.signal.filtfilt``'s default).
4. Apply ``u_next`` in trial ``k + 1`` from ``lead`` samples before the error window.

Files (``OUT`` is a folder, written atomically):

``csv``: ``taps.csv`` (``index, offset [samples], tap [input unit / error unit]``),
``q_sos.csv`` (``b0, b1, b2, a0, a1, a2`` per section), ``README.txt`` (the procedure,
N, lead, dt, the certified bound), ``export.json`` (the same numbers and the hashes of
the claim files they came from).
``c``: ``liftedilc_law.h``, a self-contained C99 header: the arrays, the constants and
``liftedilc_update(u, e, u_next)`` implementing steps 1-3, plus ``export.json``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import scipy.signal as sig

from liftedilc.jsonio import dumps
from liftedilc.outputs import OutputFolder

#: Export formats.
FORMATS = ("csv", "c")


def law_sos(law: dict) -> np.ndarray:
    """The forward filter ``F`` of the law's zero-phase Q as second-order sections.

    Parameters
    ----------
    law : dict
        A claim's ``law`` section with ``q_num`` and ``q_den`` (descending powers of
        ``z``).

    Returns
    -------
    ndarray, shape (sections, 6)
        Rows ``b0, b1, b2, a0, a1, a2`` with ``a0 = 1`` (:func:`scipy.signal.tf2sos`).

    Raises
    ------
    KeyError
        When ``q_num`` or ``q_den`` is missing.

    Examples
    --------
    >>> from liftedilc.scenario.export import law_sos
    >>> import scipy.signal as sig
    >>> b, a = sig.butter(2, 3.0, fs=1000.0)
    >>> law_sos({"q_num": list(b), "q_den": list(a)}).shape
    (1, 6)
    """
    b = np.asarray(law["q_num"], float)
    a = np.asarray(law["q_den"], float)
    return sig.tf2sos(b / a[0], a / a[0])


def apply_exported(taps, lead: int, sos: np.ndarray, u: np.ndarray, e: np.ndarray
                   ) -> np.ndarray:
    """The export's procedure (module docs, steps 1-3) with scipy: ``u_next``.

    What a controller running the exported files computes, for comparison with the lifted
    law :class:`~liftedilc.laws.q_filtered.QFilteredLaw`.

    Parameters
    ----------
    taps : array_like
        ``l(0..n-1)``, tap ``j`` at offset ``j - lead`` samples.
    lead : int
        Non-causal taps (the input window starts ``lead`` samples early).
    sos : ndarray
        The forward filter ``F`` (:func:`law_sos`).
    u : ndarray, shape (N + lead,)
        The input applied in trial ``k`` (input unit).
    e : ndarray, shape (N,)
        The error of trial ``k`` (error unit).

    Returns
    -------
    ndarray, shape (N + lead,)
        ``u_next = J F J F (u + L e)`` (forward and backward passes from zero state).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.scenario.export import apply_exported
    >>> sos = np.array([[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]])        # F = 1: Q = I
    >>> apply_exported([0.0, 2.0], 1, sos, np.zeros(4), np.array([1.0, 0.0, 0.0])).tolist()
    [0.0, 2.0, 0.0, 0.0]
    """
    u = np.asarray(u, float)
    x = u + np.convolve(np.asarray(taps, float), np.asarray(e, float))[:u.size]
    y = sig.sosfilt(sos, x)
    return sig.sosfilt(sos, y[::-1])[::-1]


def _procedure(law: dict, N: int, cert_upper: float) -> str:
    lead = int(law["lead"])
    return (f"liftedilc exported learning law (u_k+1 = Q (u_k + L e_k), zero-phase Q)\n"
            f"N = {N} error samples, lead = {lead}, input window N + lead = {N + lead} "
            f"samples, dt = {law['dt']!r} s\n"
            f"certified: ||T_u||_2 <= {cert_upper!r} (certificate.json of the design)\n\n"
            "1. x(j) = u(j) + sum_i l(j - i) e(i), j = 0 .. N+lead-1 (tap j acts at offset "
            "j - lead samples)\n"
            "2. y = F x: second-order sections of q_sos (direct form II transposed, a0 = 1), "
            "zero initial state\n"
            "3. u_next = reverse(F reverse(y)): the same sections on the reversed y, from "
            "zero state, reversed back\n"
            f"4. apply u_next from {lead} sample(s) before the error window of trial k+1\n")


def _csv_files(law: dict, sos: np.ndarray, N: int, upper: float) -> dict[str, str]:
    lead = int(law["lead"])
    taps = "index,offset [samples],tap\n" + "".join(
        f"{j},{j - lead},{t!r}\n" for j, t in enumerate(law["taps"]))
    q = "b0,b1,b2,a0,a1,a2\n" + "".join(",".join(repr(float(v)) for v in row) + "\n"
                                         for row in sos)
    return {"taps.csv": taps, "q_sos.csv": q, "README.txt": _procedure(law, N, upper)}


def _c_array(name: str, values) -> str:
    body = ",\n    ".join(repr(float(v)) for v in np.ravel(values))
    return f"static const double {name}[{np.size(values)}] = {{\n    {body}\n}};\n"


def _c_header(law: dict, sos: np.ndarray, N: int, upper: float) -> str:
    lead, n_taps, n_sec = int(law["lead"]), len(law["taps"]), sos.shape[0]
    doc = "\n".join(" * " + line if line else " *" for line in
                    _procedure(law, N, upper).splitlines())
    return f"""/* liftedilc_law.h: generated by liftedilc export (do not edit).
{doc}
 */
#ifndef LIFTEDILC_LAW_H
#define LIFTEDILC_LAW_H

#define LIFTEDILC_N {N}
#define LIFTEDILC_LEAD {lead}
#define LIFTEDILC_NIN ({N} + {lead})
#define LIFTEDILC_NTAPS {n_taps}
#define LIFTEDILC_NSOS {n_sec}

{_c_array("liftedilc_taps", law["taps"])}
/* rows: b0, b1, b2, a0, a1, a2 (a0 = 1) */
{_c_array("liftedilc_sos", sos)}
/* One pass of the sections over x[0..n-1] in place (direct form II transposed, zero
 * initial state); reverse != 0 runs from the last sample to the first. */
static void liftedilc_sos_pass(double *x, int n, int reverse)
{{
    for (int s = 0; s < LIFTEDILC_NSOS; ++s) {{
        const double *c = &liftedilc_sos[6 * s];
        double z1 = 0.0, z2 = 0.0;
        for (int t = 0; t < n; ++t) {{
            int i = reverse ? n - 1 - t : t;
            double in = x[i];
            double out = c[0] * in + z1;
            z1 = c[1] * in - c[4] * out + z2;
            z2 = c[2] * in - c[5] * out;
            x[i] = out;
        }}
    }}
}}

/* u_next = Q (u + L e): u and u_next hold LIFTEDILC_NIN samples, e LIFTEDILC_N. */
static void liftedilc_update(const double *u, const double *e, double *u_next)
{{
    for (int j = 0; j < LIFTEDILC_NIN; ++j) {{
        double acc = u[j];
        for (int k = 0; k < LIFTEDILC_NTAPS; ++k) {{
            int i = j - k;
            if (i >= 0 && i < LIFTEDILC_N)
                acc += liftedilc_taps[k] * e[i];
        }}
        u_next[j] = acc;
    }}
    liftedilc_sos_pass(u_next, LIFTEDILC_NIN, 0);
    liftedilc_sos_pass(u_next, LIFTEDILC_NIN, 1);
}}

#endif
"""


def export_design(design: str | os.PathLike, fmt: str, out: str | os.PathLike, *,
                  force: bool = False, progress=None) -> list[Path]:
    """Verify the ``synthesize`` folder ``design`` and write its law to ``out``.

    Parameters
    ----------
    design : path
        A ``liftedilc synthesize`` folder of a Q-filtered single-channel law.
    fmt : {"csv", "c"}
        The format (:data:`FORMATS`).
    out : path
        The output folder.
    force : bool
        Replace the files of an earlier export.
    progress : callable, optional
        Called with one message per step.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    CertificateError
        When the folder is not a design folder or does not verify
        (:class:`~liftedilc.scenario.claims.DesignNotVerified`).
    ParameterError
        For an unknown format, or a law that is not Q-filtered (a MIMO FIR design).
    OutputExistsError
        When ``out`` holds the files and ``force`` is False.

    Examples
    --------
    >>> import tempfile
    >>> from liftedilc.scenario.export import export_design
    >>> export_design(tempfile.mkdtemp(), "matlab", tempfile.mkdtemp())
    Traceback (most recent call last):
    ...
    liftedilc.errors.ParameterError: --format must be one of csv, c, got 'matlab'
    """
    from liftedilc.errors import ParameterError
    from liftedilc.scenario.claims import load_design

    if fmt not in FORMATS:
        raise ParameterError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    folder = load_design(design, progress=progress)
    law, N = folder.filter["law"], int(folder.filter["law"]["N"])
    if law.get("type") != "q-filtered":
        raise ParameterError(f"{design}: export writes a Q-filtered single-channel law; this "
                             f"design's law is {law.get('type')!r} (a MIMO FIR design: its "
                             "matrix taps are in filter.json, law.taps)")
    sos = law_sos(law)
    upper = folder.certificate.upper
    files = (_csv_files(law, sos, N, upper) if fmt == "csv"
             else {"liftedilc_law.h": _c_header(law, sos, N, upper)})
    files["export.json"] = dumps({
        "schema": "liftedilc.export/1", "format": fmt, "N": N, "lead": int(law["lead"]),
        "dt": law["dt"], "taps": law["taps"], "q_sos": sos.tolist(),
        "q": {"order": law["q_order"], "cutoff_hz": law["q_cutoff"], "zero_phase": True,
              "notches": law.get("q_notches", [])},
        "certified_upper": upper,
        "from": {"filter.json": folder.filter["claim_sha256"],
                 "certificate.json": folder.certificate.to_dict()["certificate_sha256"]},
        "procedure": _procedure(law, N, upper).splitlines()}, indent=1) + "\n"
    target = OutputFolder(out, force=force)
    for name, text in files.items():
        target.add(name, text)
    return target.write()


__all__ = ["FORMATS", "law_sos", "apply_exported", "export_design"]
