"""The ``liftedilc`` command.

Subcommands::

    liftedilc reproduce [--out DIR] [--force]        the paper scenario, embedded default
    liftedilc certify SCENARIO.toml --out DIR        certificate, report and figures
    liftedilc synthesize SCENARIO.toml --out DIR     learning filter, certificate, report
    liftedilc verify CERTIFICATE.json                recompute and confirm, or name the mismatch
    liftedilc report CERTIFICATE.json --out DIR      HTML report of a stored certificate
    liftedilc init SCENARIO.toml --out RUN           start an offline trial loop
                 [--design DIR]                      ... running a synthesized law
    liftedilc learn RUN --error e_k.csv              record a trial, compute u_k+1
    liftedilc status RUN                             the history against the certified bound
    liftedilc export DIR --format csv|c --out OUT    a synthesized law for a real-time target
    liftedilc summary                                the lifted AMB default preset in numbers

Exit status (``docs/command-line.md``): 0 on success -- for ``certify`` and ``synthesize``
only when *every* certified trial map is proven monotonic, for ``verify`` when the
certificate is confirmed; 1 when a certified map is not proven monotonic (refuted or
inconclusive) or when ``verify`` finds a disagreement; 2 on bad input (the one-line message
names the problem and the value); 3 when ``synthesize`` finds no design that meets the
stated uncertainty set and limits (the limiting member and frequency are named). Nothing is
overwritten without ``--force``.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from pathlib import Path

from liftedilc._version import __version__
from liftedilc.errors import DesignCheckError, LiftedILCError

#: Exit status: success (every certified map monotonic; a certificate confirmed).
EXIT_OK = 0
#: Exit status: a certified map is not proven monotonic, or a certificate does not verify.
EXIT_NOT_PROVEN = 1
#: Exit status: bad input (scenario, data file, certificate, output folder).
EXIT_BAD_INPUT = 2
#: Exit status: the input is fine, but no design meets the stated uncertainty set and
#: limits (``synthesize``: the limiting member and frequency are named; nothing written).
EXIT_NO_DESIGN = 3

_EXIT_TEXT = """exit status:
  0  every certified trial map is proven monotonic (||T||_2 < 1)
  1  a certified map is not proven monotonic (refuted or inconclusive)
  2  bad input: the scenario, a data file or the output folder (one-line message)
  3  synthesize: no design meets the stated uncertainty set and limits (the limiting
     member and frequency are named; nothing is written)"""


#: Thread variables of the BLAS builds numpy may load (OpenBLAS, MKL, BLIS, OpenMP).
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
                         "OMP_NUM_THREADS")


def _one_blas_thread() -> None:
    """One BLAS thread per process unless the user set a thread count, before numpy loads.

    The commands' work is many small matrices (a few dozen states, FFTs, 2x2 blocks), where
    a threaded BLAS spends more on waking and joining its threads than on the arithmetic,
    and the long proofs already use the cores with processes (``mode_box``): on the 2-core
    machine of ``docs/performance.md`` two threads per process made a mode x box proof take
    2.6x the CPU of one. Only before numpy is imported does the variable take effect, so a
    process that already holds numpy (a test calling :func:`main`) is left as it is.
    """
    # Any of them set is the user's choice (OpenBLAS reads its own before OMP's).
    if "numpy" in sys.modules or any(v in os.environ for v in BLAS_THREAD_VARIABLES):
        return
    for var in BLAS_THREAD_VARIABLES:
        os.environ[var] = "1"


def amb_summary(N: int = 1000, *, dt: float = 1e-5) -> str:
    """Text summary of the lifted AMB default preset (what ``liftedilc summary`` prints).

    Poles, continuous relative degrees, the ZOH shift and sampling zeros, the first Markov
    parameters and the (rounding-limited) condition number of the lifted plant.

    Parameters
    ----------
    N : int
        Trial length in samples (the condition number uses at most 60).
    dt : float
        Sample time in seconds.

    Returns
    -------
    str
        Six lines of text.

    Examples
    --------
    >>> from liftedilc.cli import amb_summary
    >>> print(amb_summary(N=20).splitlines()[3])   # the roots of z^2 + 4 z + 1 as dt -> 0
      sampled at Ts = 1e-05 s (ZOH): shift r = 1, sampling zeros -3.7311, -0.2679
    """
    # Imported here, not at the top: ``liftedilc --help`` must not load numpy or control.
    import numpy as np

    from liftedilc.apps.amb.model import AMB_DEFAULT, amb_linear_model
    from liftedilc.lifting import continuous_relative_degree, lift, sampling_zeros

    sys_ = amb_linear_model(AMB_DEFAULT)
    G = lift(sys_, N, dt=dt, input_indices=0)
    lines = [
        "Lifted AMB, default preset (TU Darmstadt AMrotor parameters)",
        "  open-loop poles [1/s]: "
        + ", ".join(f"{p:.4g}" for p in np.sort_complex(sys_.poles())),
        f"  relative degree: voltage {continuous_relative_degree(sys_, input_indices=0)}, "
        f"force {continuous_relative_degree(sys_, input_indices=1)} (continuous)",
        f"  sampled at Ts = {dt:g} s (ZOH): shift r = {G.shift}, sampling zeros "
        + ", ".join(f"{z.real:.4f}" for z in sampling_zeros(sys_, dt=dt, input_indices=0)),
        "  first Markov parameters [m/V]: " + ", ".join(f"{h:.4e}" for h in G.column[:4]),
    ]
    n_small = min(N, 60)
    cond = np.linalg.cond(lift(sys_, n_small, dt=dt, input_indices=0).to_dense())
    # The smallest singular value lies below eps * sigma_max: the computed number is
    # rounding-limited, far below the exact growth 3.73^N.
    lines.append(f"  cond(G) at N = {n_small}: {cond:.3e} as computed (rounding-limited: the "
                 f"exact value grows like 3.73^N, 3.73^{n_small} = {3.7321 ** n_small:.1e}): "
                 "never invert G")
    return "\n".join(lines)


#: The progress printers of this command (their heartbeats are stopped when it ends).
_PROGRESS: list = []


def _progress(args):
    from liftedilc.reporting.jobs import HEARTBEAT_S, Progress

    p = Progress(quiet=getattr(args, "quiet", False), heartbeat=HEARTBEAT_S)
    _PROGRESS.append(p)
    return p


def _cmd_summary(args) -> int:
    print(amb_summary())
    return EXIT_OK


def _cmd_reproduce(args) -> int:
    from liftedilc.apps.amb.workflows import reproduce

    print(amb_summary())
    print()
    text, files = reproduce(args.out, force=args.force, time_domain=not args.fast,
                            progress=_progress(args))
    print(text)
    print(f"\nwrote {len(files)} files to {args.out}: "
          + ", ".join(p.name for p in files if not p.name.endswith(".png"))
          + f" and {sum(p.name.endswith('.png') for p in files)} PNG figures")
    return EXIT_OK


def _bound(x: float) -> str:
    """6 significant digits, or 17 when 6 would put the number on the other side of 1.

    A bound of 1.0000000000022 printed as "1" would read as a proof of ``||T||_2 <= 1``.
    """
    short = f"{x:.6g}"
    y = float(short)
    return f"{x:.17g}" if (y < 1) != (x < 1) or (y <= 1) != (x <= 1) else short


def _rounded_text(text: str) -> str:
    """The numbers of a certificate's reason at 6 digits (more only where 6 would cross 1);
    the certificate file keeps every digit."""
    import re

    from liftedilc.reporting.html import rounded

    return re.sub(r"(?<![\w.])\d+\.\d{7,}(?:[eE][-+]?\d+)?",
                  lambda m: rounded(float(m.group(0))), text)


def verdict_lines(files) -> tuple[list[str], bool]:
    """One line per written certificate (verdict and proving bound); all monotonic?

    The certificates are read back from the files just written, so that what is printed is
    what a colleague will find in the folder.

    Parameters
    ----------
    files : iterable of str or os.PathLike
        The files a command wrote; ``certificate*.json``, ``robust*.json`` and
        ``noreset-certificate.json`` are read, the rest ignored.

    Returns
    -------
    lines : list of str
        A head line (``verdict: MONOTONIC ...`` or ``verdict: NOT PROVEN MONOTONIC ...``)
        and one line per certificate, or one line saying none was written.
    ok : bool
        True when at least one certificate was written and every one is monotonic (the
        command's exit status 0).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from liftedilc import CausalToeplitz
    >>> from liftedilc.certification import certify
    >>> from liftedilc.cli import verdict_lines
    >>> T = CausalToeplitz([0.5, 0.2])                 # [[0.5, 0], [0.2, 0.5]]
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = certify(T).save(Path(tmp) / "certificate.json")
    ...     lines, ok = verdict_lines([path])
    >>> ok, lines[0]
    (True, 'verdict: MONOTONIC -- every certified trial map has ||T||_2 < 1')
    >>> round(float(np.linalg.norm(T.to_dense(), 2)), 6), "0.609902" in lines[1]
    (0.609902, True)
    """
    from liftedilc.certification import Certificate

    lines, ok, n, noreset = [], True, 0, False
    for p in files:
        p = Path(p)
        if p.name.startswith("robust") and p.suffix == ".json":   # robust-check, robust
            ok, line = _robust_line(p, ok)
            lines.append(line)
            continue
        if p.name == "noreset-certificate.json":          # [trial] reset = false
            ok, line, counted = _noreset_line(p, ok)
            noreset = noreset or counted
            lines.append(line)
            continue
        if not (p.name.startswith("certificate") and p.suffix == ".json"):
            continue
        cert = Certificate.load(p)
        n += 1
        ok = ok and cert.monotonic
        lines.append(f"  {p.name}: {cert.verdict} -- ||T||_2 <= {_bound(cert.upper)} "
                     f"[{cert.norm['upper_method']}], >= {_bound(cert.lower)}; "
                     + _rounded_text(cert.reason))
    if n == 0:
        return ["  no certificate was written"], False
    if noreset:
        # What a no-reset certificate proves is a contraction of a weighted norm of the
        # carried state and the error (or input), not ||T||_2 < 1 nor ||e_k|| decreasing.
        head = ("verdict: MONOTONIC -- every certified reset trial map has ||T||_2 < 1 and "
                "the no-reset map (trials back to back) contracts in its weighted norm, "
                "||M||_W < 1 (a norm of the carried state and the signal, not ||e_k||_2 "
                "trial by trial)" if ok else
                "verdict: NOT PROVEN MONOTONIC -- at least one certified map is not proven "
                "to contract (||T||_2 < 1 for a reset map, ||M||_W < 1 for the no-reset map)")
    else:
        head = ("verdict: MONOTONIC -- every certified trial map has ||T||_2 < 1"
                if ok else "verdict: NOT PROVEN MONOTONIC -- at least one certified trial "
                           "map is not proven to have ||T||_2 < 1")
    return [head, *lines], ok


def _noreset_line(path: Path, ok: bool) -> tuple[bool, str, bool]:
    """The verdict line of a no-reset certificate (the model it proves named, and its proof:
    ``||M||_W <= b < 1`` for a contraction, ``rho(M) >= ...`` for divergence; an upper bound
    at or above 1 is printed as what it is, no proof). Counts for the exit status unless the
    scenario declares a machine that resets (then it is for information)."""
    import json

    from liftedilc.certification.certificate import _decode

    rec = _decode(json.loads(path.read_text(encoding="utf-8")), path.name)
    counted = rec.get("declared_model", rec["model"]) != "reset"
    verdict = rec["verdict"]
    if verdict == "monotonic":
        proof = (f"||M||_W <= {_bound(rec['bound'])} < 1 (a contraction in the weighted "
                 "norm of the carried state and the signal)")
    elif verdict == "divergent" and rec.get("rho_lower") is not None:
        proof = f"rho(M) >= {_bound(rec['rho_lower'])} > 1 (proven)"
    else:
        proof = (f"not proven: ||M||_W <= {_bound(rec['bound'])} is not below 1"
                 + ("" if verdict == "inconclusive" else f"; {_rounded_text(rec['reason'])}"))
    note = "" if counted else (" [for information: the scenario declares reset = true; the "
                               "exit status follows the reset certificate]")
    line = (f"  {path.name}: {verdict} ({rec['model']} model) -- {proof}; reset map "
            f"||T||_2 <= {_bound(rec['reset']['upper'])}{note}")
    return (ok and verdict == "monotonic") if counted else ok, line, counted


def _robust_line(path: Path, ok: bool) -> tuple[bool, str]:
    """The verdict line of a frequency (robust / measured-FRF) check file."""
    import json

    rec = json.loads(path.read_text(encoding="utf-8"))
    frf = rec.get("frf")
    text = (f"  {path.name}: {'holds' if rec['holds'] else 'FAILS'} -- sup_w |Q|(|1 - G L| "
            f"+ ...) <= {_bound(rec['upper'])} over {len(rec['members'])} member(s)")
    if frf:
        text += (f"; measured FRF max {frf['max']:.6g} at {frf['points']} frequencies "
                 "(no claim between them)")
    box = rec.get("box")
    if box:
        text += (f"; proven over the box ({' x '.join(str(c) for c in box['cells'].values())}"
                 f" cells, {box['vertices']} vertices), limiting member "
                 f"{box['limiting_member']}")
    mode = rec.get("mode")
    if mode:
        # The flexible mode's own verdict, in words (its claim names the band and where).
        text += f"\n  {path.name}: flexible mode {mode['claim']}"
        ok = ok and bool(mode["holds"])
    return ok and bool(rec["holds"]), text


def tradeoff_lines(files) -> list[str]:
    """The candidates a generic synthesis tried, as a table (from the written filter.json).

    Parameters
    ----------
    files : iterable of str or os.PathLike
        The files ``synthesize`` wrote; only ``filter.json`` is read.

    Returns
    -------
    list of str
        A title line and one row per candidate Q cutoff (the chosen one marked), or an
        empty list when there is no ``filter.json`` or it records no trade-off.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from liftedilc.jsonio import dumps
    >>> from liftedilc.cli import tradeoff_lines
    >>> rec = {"Q": {"cutoff_hz": 200.0}, "tradeoff": [
    ...     {"cutoff_hz": 200.0, "feasible": True, "robust_upper": 0.93, "band_rate": 0.41,
    ...      "converged_error": 0.012},
    ...     {"cutoff_hz": 400.0, "feasible": False, "robust_upper": 1.07, "band_rate": 0.2,
    ...      "converged_error": 0.008, "reason": "robust bound above 1"}]}
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = Path(tmp) / "filter.json"
    ...     _ = path.write_text(dumps(rec))
    ...     table = tradeoff_lines([path])
    >>> for row in table[1:]:
    ...     print(row)
      cutoff [Hz]  robust  bound  band rate  converged error
              200     yes   0.93       0.41            0.012  <- chosen
              400      no   1.07        0.2            0.008  robust bound above 1
    """
    import json

    path = next((Path(p) for p in files if Path(p).name == "filter.json"), None)
    if path is None:
        return []
    rec = json.loads(path.read_text(encoding="utf-8"))
    points = rec.get("tradeoff") or []
    if not points:
        return []
    chosen = rec.get("Q", {}).get("cutoff_hz")
    rows = [["cutoff [Hz]", "robust", "bound", "band rate", "converged error", ""]]
    def num(x, fmt):
        return "-" if x is None else fmt(x)      # a refused candidate has no figures

    for t in points:
        rows.append([f"{t['cutoff_hz']:g}", "yes" if t["feasible"] else "no",
                     num(t["robust_upper"], _bound), num(t["band_rate"], "{:.4g}".format),
                     num(t["converged_error"], "{:.4g}".format),
                     "<- chosen" if t["cutoff_hz"] == chosen else _short(t.get("reason", ""))])
    widths = [max(len(r[i]) for r in rows) for i in range(5)]
    worse = [t for t in points if t["cutoff_hz"] == chosen and t.get("feasible")
             and (t.get("converged_error") or 0) > 1]
    return ["candidates (Q cutoff; robust bound sup_w |Q|(|1 - G L| + ...), per-frequency "
            "rate and converged error in the band):"] + [
        "  " + "  ".join(c.rjust(w) for c, w in zip(r[:5], widths, strict=True))
        + (f"  {r[5]}" if r[5] else "") for r in rows] + [
        f"warning: the chosen design's converged error reaches {t['converged_error']:.4g}x "
        "the reference somewhere in the task band (max |1 - Q| / |1 - Q (1 - G L)| > 1): "
        "there the learned input makes the error larger than no learning; a wider Q, "
        "more taps or a narrower band_hz may help" for t in worse]


def _short(text: str, width: int = 72) -> str:
    """``text`` cut at a word before ``width`` characters, marked (the whole reason is in
    filter.json and the report)."""
    if len(text) <= width:
        return text
    cut = text.rfind(" ", 0, width - 4)
    return text[:cut if cut > 0 else width - 4].rstrip(" ,;:") + " ..."


def design_lines(files) -> list[str]:
    """The chosen design's notches and what limits it, in words (from ``filter.json``).

    Parameters
    ----------
    files : sequence of path
        The files a command wrote; only ``filter.json`` is read.

    Returns
    -------
    list of str
        A line listing Q's notches (when it has any) and one naming what limits the design
        (when ``filter.json`` says); empty without ``filter.json``.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from liftedilc.jsonio import dumps
    >>> from liftedilc.cli import design_lines
    >>> rec = {"Q": {"notches": [[1170.0, 58.5]]},
    ...        "limiting": "limited by the measured FRF near 1200 Hz"}
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = Path(tmp) / "filter.json"
    ...     _ = path.write_text(dumps(rec))
    ...     print("\\n".join(design_lines([path])))
    Q notches: 1170 Hz (width 58.5 Hz)
    the design is limited by the measured FRF near 1200 Hz
    """
    from liftedilc.jsonio import loads

    path = next((Path(p) for p in files if Path(p).name == "filter.json"), None)
    if path is None:
        return []
    rec = loads(path.read_text(encoding="utf-8"))
    notches = (rec.get("Q") or {}).get("notches") or []
    out = (["Q notches: " + ", ".join(f"{f:.6g} Hz (width {w:.4g} Hz)" for f, w in notches)]
           if notches else [])
    return out + ([f"the design is {rec['limiting']}"] if rec.get("limiting") else [])


def _print_verdicts(files, out) -> int:
    _print_written(files, out)
    table = tradeoff_lines(files) + design_lines(files)
    if table:
        print("\n".join(table))
    lines, ok = verdict_lines(files)
    print("\n".join(lines))
    return EXIT_OK if ok else EXIT_NOT_PROVEN


#: The one generic-vs-bearing dispatch of the scenario commands: ``(module, function)`` of
#: the generic loader and of the bearing's (``preset = ...``), imported when used. The
#: file is parsed once (:func:`~liftedilc.scenario.schema.scenario_kind` keeps it for the
#: loader).
_BY_KIND = {
    "certify": {"generic": ("liftedilc.scenario.jobs", "certify_generic_file"),
                "bearing": ("liftedilc.apps.amb.workflows", "certify_bearing_file")},
    "synthesize": {"generic": ("liftedilc.scenario.synthesize", "synthesize_generic_file"),
                   "bearing": ("liftedilc.apps.amb.synthesize", "synthesize_scenario_file")},
    "init": {"generic": ("liftedilc.scenario.trials", "init_run"),
             "bearing": ("liftedilc.apps.amb.trials", "init_bearing_run")},
    "init --design": {"generic": ("liftedilc.scenario.designrun", "init_from_design"),
                      "bearing": ("liftedilc.apps.amb.claims", "init_bearing_design")},
}


def _handler(command: str, scenario) -> tuple[str, Callable]:
    """``(kind, function)`` that runs ``command`` on this scenario file."""
    import importlib

    from liftedilc.scenario.schema import scenario_kind

    kind = scenario_kind(scenario)
    module, name = _BY_KIND[command][kind]
    return kind, getattr(importlib.import_module(module), name)


def _cmd_certify(args) -> int:
    _, run = _handler("certify", args.scenario)
    files = run(args.scenario, args.out, force=args.force, progress=_progress(args))
    return _print_verdicts(files, args.out)


def _cmd_synthesize(args) -> int:
    _, run = _handler("synthesize", args.scenario)
    files = run(args.scenario, args.out, force=args.force, progress=_progress(args))
    return _print_verdicts(files, args.out)


def _init_run(args) -> dict:
    """The run of ``init``: from the scenario's own law, or (``--design``) a synthesized one."""
    design = getattr(args, "design", None)
    kind, run = _handler("init" if design is None else "init --design", args.scenario)
    if kind == "bearing" and args.start != "zero":
        from liftedilc.scenario.trials import RunError

        raise RunError("--start reference is for a generic scenario with a [loop]")
    first = (args.scenario, design, args.out) if design is not None else (args.scenario,
                                                                           args.out)
    extra = {"start": args.start} if kind == "generic" else {}
    return run(*first, progress=_progress(args), **extra)


def _cmd_init(args) -> int:
    run = _init_run(args)
    space = "error" if run["space"] == "error" else "input"
    print(f"run {args.out}: {run['name']}, N = {run['N']}, dt = {run['dt']:g} s")
    if run.get("channel"):
        print(f"signals: {run['channel']}")
    upper = _bound(run["upper"])
    nr = run.get("noreset")
    if nr is None:
        print(f"verdict: {run['verdict']} -- {space}-space trial map ||T||_2 <= {upper} "
              "(certificate.json)")
    else:
        # The declared machine does not reset: its verdict is the no-reset map's, and the
        # reset map's ||T||_2 is only for comparison (it says nothing back to back).
        proof = (f"rho(M) >= {_bound(nr['rho_lower'])} > 1" if nr.get("rho_lower") is not
                 None else f"||M||_W <= {_bound(nr['bound'])}"
                 + (" < 1 (a contraction in the weighted norm of the carried state and the "
                    f"{space})" if nr["verdict"] == "monotonic" else ", not below 1"))
        print(f"verdict: {nr['verdict']} ({nr['model']} model, trials back to back) -- "
              f"{proof}; reset map for comparison: ||T||_2 <= {upper} (certificate.json)")
        print("learn: no per-trial prediction and no mismatch alarm for a machine that "
              "does not reset (the carried state is not measured: nothing proven bounds "
              "||e_k|| by ||e_k-1||)")
    print(f"first input: {Path(args.out) / 'u_0.csv'} ({run['n_in']} samples, "
          f"{run['input_unit']}); after the trial: liftedilc learn {args.out} --error e_0.csv")
    return EXIT_OK


def _cmd_learn(args) -> int:
    from liftedilc.scenario.trials import learn, print_trial

    rec = learn(args.run, args.error, args.input, accept_mismatch=args.accept_mismatch)
    return print_trial(rec, Path(args.run))


def _schema_of(path) -> str | None:
    """The ``schema`` of a JSON object file, ``None`` when it is not one."""
    import json

    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    return str(doc["schema"]) if isinstance(doc, dict) and "schema" in doc else None


def _claimed_certificate(path) -> bool:
    """Whether ``path`` claims to be a certificate (a JSON object with a ``schema``): its
    refusal is a failed verification (exit 1); anything else is bad input."""
    return _schema_of(path) is not None


def _cmd_verify(args) -> int:
    from liftedilc.errors import CertificateError
    from liftedilc.reporting.jobs import verify_file

    if Path(args.certificate).is_dir():
        return _cmd_verify_folder(args)
    from liftedilc.scenario.noreset import NORESET_CLAIM_SCHEMA

    if _schema_of(args.certificate) == NORESET_CLAIM_SCHEMA:
        return _verify_noreset_file(Path(args.certificate))
    if (_schema_of(args.certificate) or "").startswith("liftedilc.claims."):
        # A claim is checked with the files it is bound to: its folder.
        args.certificate = str(Path(args.certificate).resolve().parent)
        return _cmd_verify_folder(args)
    try:
        result = verify_file(args.certificate)
    except CertificateError as exc:
        if not _claimed_certificate(args.certificate):
            raise
        # Every way a claimed certificate fails (a field that disagrees, an edited
        # operator, a forged dtype, a duplicate key, tolerances beyond the limits) is
        # the same outcome: it does not verify.
        print(f"certificate does NOT verify:\n  {_one_line(exc)}")
        return EXIT_NOT_PROVEN
    print(result.report())
    return EXIT_OK if result else EXIT_NOT_PROVEN


def _verify_noreset_file(path: Path) -> int:
    """``liftedilc verify noreset-certificate.json``: recomputed from its embedded scenario
    (the same check as the folder form; the claim carries everything it needs)."""
    from liftedilc.scenario.noreset import verify_noreset_claim

    problems = verify_noreset_claim(path)
    if problems:
        print(f"certificate does NOT verify: {path}")
        for name, stored, new in problems:
            print(f"  {name}: stored {stored!r}, recomputed {new!r}")
        return EXIT_NOT_PROVEN
    print(f"certificate verified: {path}: the no-reset claim recomputed from its embedded "
          "scenario (verdict, bounds and converged error agree)")
    return EXIT_OK


def _cmd_verify_folder(args) -> int:
    import liftedilc.apps.amb.claims  # noqa: F401  (registers the bearing's claim files)
    from liftedilc.scenario.claims import verify_folder
    from liftedilc.scenario.runcheck import verify_run

    folder = Path(args.certificate)
    # A run folder (liftedilc init) is checked with its recorded history.
    result = (verify_run(folder) if (folder / "run.json").is_file()
              else verify_folder(folder, progress=_progress(args)))
    print(result.report())
    return EXIT_OK if result.ok else EXIT_NOT_PROVEN


def _cmd_status(args) -> int:
    from liftedilc.scenario.status import run_status

    text, page, alarm = run_status(args.run)
    print(text)
    print(f"page: {page}")
    return EXIT_NOT_PROVEN if alarm else EXIT_OK


_STATUS_EXITS = """exit status:
  0  no recorded trial fired the mismatch alarm
  1  a recorded trial fired the MODEL MISMATCH alarm
  2  bad input: not a run folder, or an inconsistent one (named)"""


def _add_status_command(sub) -> None:
    st = _sub(sub, "status", "a run's error history against the certified bound",
              "Print the recorded trials of a run folder (error norm, the certified\n"
              "quantity, its prediction and alarm level) and write RUN/status.html with the\n"
              "plot against the certified bound. The history is not changed.",
              "liftedilc status RUN", _STATUS_EXITS)
    st.add_argument("run", help="run folder (made by liftedilc init)")
    st.set_defaults(func=_cmd_status)


def _cmd_export(args) -> int:
    import liftedilc.apps.amb.claims  # noqa: F401  (registers the bearing's claim files)
    from liftedilc.scenario.export import export_design

    files = export_design(args.design, args.format, args.out, force=args.force,
                          progress=_progress(args))
    _print_written(files, args.out)
    print("procedure: " + ("README.txt" if args.format == "csv" else "liftedilc_law.h")
          + " (forward and backward second-order sections, zero initial state)")
    return EXIT_OK


_EXPORT_EXITS = """exit status:
  0  the law was written
  1  the design folder does not verify (each problem named; nothing written)
  2  bad input: not a synthesize folder, unknown format, or OUT holds the files"""


def _add_export_command(sub) -> None:
    x = _sub(sub, "export", "write a synthesized law for a real-time target",
             "Verify a synthesize folder and write its certified law for a controller: the\n"
             "learning-filter taps with their time alignment and the zero-phase Q as\n"
             "second-order sections, with the procedure that reproduces the lifted law\n"
             "(csv: taps.csv, q_sos.csv, README.txt; c: a C99 header liftedilc_law.h).",
             "liftedilc export my-filter --format c --out my-export", _EXPORT_EXITS)
    x.add_argument("design", help="a liftedilc synthesize output folder (generic scenario)")
    x.add_argument("--format", required=True, choices=("csv", "c"), help="output format")
    _outputs(x)
    x.set_defaults(func=_cmd_export)


def _cmd_report(args) -> int:
    from liftedilc.errors import CertificateError
    from liftedilc.reporting.jobs import report_from_certificate
    from liftedilc.scenario.noreset import NORESET_CLAIM_SCHEMA

    if _schema_of(args.certificate) == NORESET_CLAIM_SCHEMA:
        raise CertificateError(
            f"{args.certificate} is a no-reset claim ({NORESET_CLAIM_SCHEMA}), not a trial-map "
            "certificate: its report is the report.html that liftedilc certify wrote next to "
            "it; liftedilc verify FILE re-checks it; liftedilc report takes a "
            "certificate.json")
    files = report_from_certificate(args.certificate, args.out, force=args.force)
    _print_written(files, args.out)
    return EXIT_OK


def _print_written(files, out) -> None:
    print(f"wrote {len(files)} files to {out}:")
    for p in files:
        print(f"  {p}")


def _sub(sub, name: str, help_: str, description: str, example: str, exits: str):
    """A subcommand whose ``--help`` has a description, an example and the exit codes."""
    return sub.add_parser(name, help=help_, description=description,
                          epilog=f"example:\n  {example}\n\n{exits}",
                          formatter_class=argparse.RawDescriptionHelpFormatter)


def _folder(value: str) -> str:
    """An output folder argument: not empty (``--out ""`` would write into the current
    folder without saying so)."""
    if not value.strip():
        raise argparse.ArgumentTypeError("an empty folder name: give the folder to write")
    return value


def _outputs(sp, default=None):
    sp.add_argument("--out", default=default, required=default is None, type=_folder,
                    help="output folder" + (f" (default {default})" if default else ""))
    sp.add_argument("--force", action="store_true", help="replace existing results")
    sp.add_argument("--quiet", action="store_true", help="no progress messages")


_SIMPLE_EXITS = """exit status:
  0  success
  2  bad input (one-line message)"""

_VERIFY_EXITS = """exit status:
  0  confirmed: every stored number recomputed and agrees (a folder: every claim file,
     and the hashes that bind them)
  1  does not verify: a field disagrees, the file is forged or corrupted (wrong dtype,
     duplicate key, edited operator, tolerances beyond verify's limits), or in a folder a
     file is missing, edited or swapped (each is named)
  2  bad input: the path does not exist, or is not a JSON certificate file"""


def _add_scenario_commands(sub) -> None:
    c = _sub(sub, "certify", "certify the trial maps of a scenario file",
             "Certify (or refute) monotonic convergence of the trial maps of a scenario "
             "file;\nprint each verdict with its proving bound and write the certificates, "
             "report\nand figures to --out.",
             "liftedilc certify examples/scenario.toml --out my-run", _EXIT_TEXT)
    c.add_argument("scenario", help="scenario file (TOML)")
    _outputs(c)
    c.set_defaults(func=_cmd_certify)
    s = _sub(sub, "synthesize", "synthesize a learning filter for a scenario file",
             "Design a robust Q-filtered learning law u_k+1 = Q (u_k + L e_k) for the "
             "scenario's\nmap (the plant, or the closed loop with [loop]): Q and the FIR L "
             "chosen together\nby convex optimization (Clarabel) over the [uncertainty] "
             "members; certify the\ndesigned trial map at the scenario's N, print the "
             "verdicts and write the claim\nfiles (certificate.json, filter.json, the "
             "robust check) and the report to --out.\nThe [synthesis] keys: "
             "docs/command-line.md. Then: liftedilc verify DIR,\nliftedilc init SCENARIO "
             "--design DIR, liftedilc export DIR.",
             "liftedilc synthesize examples/scenario.toml --out my-filter", _EXIT_TEXT)
    s.add_argument("scenario", help="scenario file (TOML)")
    _outputs(s)
    s.set_defaults(func=_cmd_synthesize)


_INIT_EXITS = """exit status:
  0  the run folder was written (the verdict is printed; see certificate.json)
  1  the --design folder does not verify (each problem named; nothing written)
  2  bad input: the scenario, RUN exists (a history is never replaced), or the --design
     folder was made for another scenario (the differing tables are named)"""

_LEARN_EXITS = """exit status:
  0  trial recorded; the measured data agree with the certificate's prediction
  1  trial recorded, MODEL MISMATCH: the data contradict the prediction (stderr, and
     flagged in the history); the next input is withheld unless --accept-mismatch
  2  bad input: the error/input file (length, sample time, unit, finite values), or a
     run folder that is inconsistent (the reason is named; nothing is changed)"""


def _add_trial_commands(sub) -> None:
    i = _sub(sub, "init", "start an offline trial loop from a scenario file",
             "Build and certify the scenario's learning law and write the run folder: its "
             "state,\nthe certificate, the first input u_0.csv and an empty history. A "
             "bearing file\n(preset = ...) runs the law liftedilc certify certifies for it: "
             "the ILC input is\nthe setpoint correction [m], the error the displacement "
             "error [m].",
             "liftedilc init examples/two_mass_stage.toml --out RUN", _INIT_EXITS)
    i.add_argument("scenario", help="scenario file (TOML): generic, or a bearing preset file")
    i.add_argument("--out", required=True, type=_folder, help="run folder (must not exist)")
    i.add_argument("--start", choices=("zero", "reference"), default="zero",
                   help="u_0: zeros (default; with a [loop] trial 0 runs with a zero "
                        "setpoint, e_0 = r) or the reference (trial 0 is the loop tracking r)")
    i.add_argument("--design", default=None, metavar="DIR",
                   help="a liftedilc synthesize folder: run exactly its certified law (the "
                        "folder is verified and must match the scenario)")
    i.add_argument("--quiet", action="store_true", help="no progress messages")
    i.set_defaults(func=_cmd_init)
    ln = _sub(sub, "learn", "record a trial's measured error and compute the next input",
              "Validate the measured error of trial k, compute u_k+1 with the law (projected "
              "onto\nthe scenario's [limits]: u_max clips, du_max limits the rate), append the "
              "trial to\nthe run's history (append-only, safe under kill -9) and compare the "
              "error with the\ncertificate's prediction.",
              "liftedilc learn RUN --error e_0.csv", _LEARN_EXITS)
    ln.add_argument("run", help="run folder (made by liftedilc init)")
    ln.add_argument("--error", required=True,
                    help="measured error e_k on the error window: CSV 'time [s], e [unit]'")
    ln.add_argument("--input", default=None,
                    help="the input u_k actually applied (default: the run's u_k.csv)")
    ln.add_argument("--accept-mismatch", action="store_true",
                    help="write the next input even after a MODEL MISMATCH alarm (or release "
                         "a withheld one: the same --error file again)")
    ln.set_defaults(func=_cmd_learn)


def build_parser() -> argparse.ArgumentParser:
    """The ``liftedilc`` argument parser with its subcommands.

    Returns
    -------
    argparse.ArgumentParser
        Parsing sets ``command`` and ``func`` (the subcommand's handler) with the
        subcommand's options.

    Examples
    --------
    >>> from liftedilc.cli import build_parser
    >>> args = build_parser().parse_args(["certify", "scenario.toml", "--out", "run"])
    >>> args.command, args.scenario, args.out, args.force
    ('certify', 'scenario.toml', 'run', False)
    """
    p = argparse.ArgumentParser(prog="liftedilc", description=(
        "liftedilc: lifted-system ILC with certified convergence -- certify and synthesize "
        "a\nscenario, verify the results, run the offline trial loop, export the law."),
                                epilog=_EXIT_TEXT.replace("exit status:", "exit status of "
                                                          "certify and synthesize:")
                                + "\nverify, init --design and export exit 1 when a "
                                  "verification fails; every command exits 2 on bad input",
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"liftedilc {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    r = _sub(sub, "reproduce", "the paper scenario on the embedded AMB default",
             "The paper audit (Tang et al. 2019) on the embedded AMB default: both presets,"
             "\nboth references, both schemes; report, certificates and figures in --out.",
             "liftedilc reproduce --out liftedilc-out", _SIMPLE_EXITS)
    _outputs(r, "liftedilc-out")
    r.add_argument("--fast", action="store_true",
                   help="skip the time-domain cross-check and the nonlinear runs")
    r.set_defaults(func=_cmd_reproduce)
    _add_scenario_commands(sub)
    _add_trial_commands(sub)
    _add_export_command(sub)
    _add_status_command(sub)
    v = _sub(sub, "verify", "re-check a certificate without trusting its writer",
             "Recompute every number of a certificate from its stored inputs; confirm it "
             "or\nname each field that disagrees.",
             "liftedilc verify my-run/certificate.json", _VERIFY_EXITS)
    v.add_argument("certificate", help="certificate file (JSON), or a result folder (every "
                   "claim file in it and the hashes that bind them)")
    v.add_argument("--quiet", action="store_true",
                   help="no progress messages (a folder prints one per file on stderr)")
    v.set_defaults(func=_cmd_verify)
    rp = _sub(sub, "report", "HTML report of a stored certificate",
              "Re-check a stored certificate and write its HTML report and figures.",
              "liftedilc report my-run/certificate.json --out my-report", _SIMPLE_EXITS)
    rp.add_argument("certificate", help="certificate file (JSON)")
    _outputs(rp)
    rp.set_defaults(func=_cmd_report)
    sm = _sub(sub, "summary", "the lifted AMB default preset in numbers",
              "The lifted AMB default preset in numbers (poles, relative degree, sampling "
              "zeros).", "liftedilc summary", _SIMPLE_EXITS)
    sm.set_defaults(func=_cmd_summary)
    return p


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def main(argv: list[str] | None = None) -> int:
    """Run the command; return the exit status (see the module docs).

    Errors never escape as tracebacks: bad input prints one line to stderr and returns
    :data:`EXIT_BAD_INPUT`, a design that fails its check :data:`EXIT_NO_DESIGN`, a failed
    verification :data:`EXIT_NOT_PROVEN`.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``liftedilc`` (``sys.argv[1:]`` when omitted).

    Returns
    -------
    int
        The exit status: 0, 1, 2 or 3 (module docs).

    Examples
    --------
    >>> from liftedilc.cli import EXIT_BAD_INPUT, main
    >>> main(["verify", "no-such-file.json"]) == EXIT_BAD_INPUT   # message on stderr
    True
    """
    _one_blas_thread()
    parser = build_parser()
    args = parser.parse_args(argv)
    import warnings

    from liftedilc.errors import LiftedILCWarning
    from liftedilc.scenario.claims import DesignNotVerified

    default_show = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        # A toolkit warning is the user's to read: one line, as the other warnings the
        # commands print, not Python's file name, line number and source line.
        if isinstance(category, type) and issubclass(category, LiftedILCWarning):
            print(f"liftedilc: warning: {_one_line(Exception(str(message)))}",
                  file=sys.stderr)
        else:
            default_show(message, category, filename, lineno, file, line)

    try:
        warnings.showwarning = show
        return int(args.func(args) or 0)
    except DesignCheckError as exc:
        # Not bad input: the stated set admits no design (a separate status, documented).
        print(f"liftedilc: no design: {_one_line(exc)}", file=sys.stderr)
        return EXIT_NO_DESIGN
    except DesignNotVerified as exc:
        # A failed verification exits 1 wherever it happens (verify, init --design, export).
        print(f"liftedilc: {_one_line(exc)}; nothing was written", file=sys.stderr)
        return EXIT_NOT_PROVEN
    except (LiftedILCError, OSError) as exc:
        # Bad input (a malformed scenario or data file, an unwritable or occupied output
        # folder) is the user's to fix: one line naming it, never a traceback.
        print(f"liftedilc: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        warnings.showwarning = default_show
        while _PROGRESS:
            _PROGRESS.pop().close()


if __name__ == "__main__":
    raise SystemExit(main())
