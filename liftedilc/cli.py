"""The ``liftedilc`` command.

Subcommands::

    liftedilc reproduce [--out DIR] [--force]        the paper scenario, embedded default
    liftedilc certify SCENARIO.toml --out DIR        certificate, report and figures
    liftedilc synthesize SCENARIO.toml --out DIR     learning filter, certificate, report
    liftedilc verify CERTIFICATE.json                recompute and confirm, or name the mismatch
    liftedilc report CERTIFICATE.json --out DIR      HTML report of a stored certificate
    liftedilc init SCENARIO.toml --out RUN           start an offline trial loop
    liftedilc learn RUN --error e_k.csv              record a trial, compute u_k+1
    liftedilc summary                                the lifted AMB default preset in numbers

Exit status (``docs/command-line.md``): 0 on success -- for ``certify`` and ``synthesize``
only when *every* certified trial map is proven monotonic, for ``verify`` when the
certificate is confirmed; 1 when a certified map is not proven monotonic (refuted or
inconclusive) or when ``verify`` finds a disagreement; 2 on bad input (the one-line message
names the problem and the value). Nothing is overwritten without ``--force``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from liftedilc._version import __version__
from liftedilc.apps.amb.model import AMB_DEFAULT, amb_linear_model
from liftedilc.errors import LiftedILCError
from liftedilc.lifting import continuous_relative_degree, lift, sampling_zeros

#: Exit status: success (every certified map monotonic; a certificate confirmed).
EXIT_OK = 0
#: Exit status: a certified map is not proven monotonic, or a certificate does not verify.
EXIT_NOT_PROVEN = 1
#: Exit status: bad input (scenario, data file, certificate, output folder).
EXIT_BAD_INPUT = 2

_EXIT_TEXT = """exit status:
  0  every certified trial map is proven monotonic (||T||_2 < 1)
  1  a certified map is not proven monotonic (refuted or inconclusive)
  2  bad input: the scenario, a data file or the output folder (one-line message)"""


def amb_summary(N: int = 1000, dt: float = 1e-5) -> str:
    """Text summary of the lifted AMB default preset."""
    sys_ = amb_linear_model(AMB_DEFAULT)
    G = lift(sys_, N, dt=dt, input_indices=0)
    lines = [
        "Lifted AMB, default preset (TU Darmstadt AMrotor parameters)",
        "  open-loop poles [1/s]: "
        + ", ".join(f"{p:.4g}" for p in np.sort_complex(sys_.poles())),
        f"  relative degree: voltage {continuous_relative_degree(sys_, input_indices=0)}, "
        f"force {continuous_relative_degree(sys_, input_indices=1)} (continuous)",
        f"  sampled at Ts = {dt:g} s (ZOH): shift r = {G.shift}, sampling zeros "
        + ", ".join(f"{z.real:.4f}" for z in sampling_zeros(sys_, dt, input_indices=0)),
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


def _progress(args):
    from liftedilc.reporting.jobs import Progress

    return Progress(quiet=getattr(args, "quiet", False))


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


def verdict_lines(files) -> tuple[list[str], bool]:
    """One line per written certificate (verdict and proving bound); all monotonic?

    The certificates are read back from the files just written, so that what is printed is
    what a colleague will find in the folder.
    """
    from liftedilc.certification import Certificate

    lines, ok, n = [], True, 0
    for p in files:
        p = Path(p)
        if p.name.startswith("robust") and p.suffix == ".json":   # robust-check, robust
            ok, line = _robust_line(p, ok)
            lines.append(line)
            continue
        if p.name == "noreset-certificate.json":          # [trial] reset = false
            ok, line = _noreset_line(p, ok)
            lines.append(line)
            continue
        if not (p.name.startswith("certificate") and p.suffix == ".json"):
            continue
        cert = Certificate.load(p)
        n += 1
        ok = ok and cert.monotonic
        lines.append(f"  {p.name}: {cert.verdict} -- ||T||_2 <= {_bound(cert.upper)} "
                     f"[{cert.norm['upper_method']}], >= {_bound(cert.lower)}; {cert.reason}")
    if n == 0:
        return ["  no certificate was written"], False
    head = ("verdict: MONOTONIC -- every certified trial map has ||T||_2 < 1"
            if ok else "verdict: NOT PROVEN MONOTONIC -- at least one certified trial map "
                       "is not proven to have ||T||_2 < 1")
    return [head, *lines], ok


def _noreset_line(path: Path, ok: bool) -> tuple[bool, str]:
    """The verdict line of a no-reset certificate (the model it proves named)."""
    import json

    rec = json.loads(path.read_text(encoding="utf-8"))
    return ok and rec["verdict"] == "monotonic", (
        f"  {path.name}: {rec['verdict']} ({rec['model']} model) -- ||M||_W <= "
        f"{_bound(rec['bound'])}; reset map ||T||_2 <= {_bound(rec['reset']['upper'])}")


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
    return ok and bool(rec["holds"]), text


def _print_verdicts(files, out) -> int:
    _print_written(files, out)
    lines, ok = verdict_lines(files)
    print("\n".join(lines))
    return EXIT_OK if ok else EXIT_NOT_PROVEN


def _cmd_certify(args) -> int:
    from liftedilc.apps.amb.workflows import certify_scenario_file

    files = certify_scenario_file(args.scenario, args.out, force=args.force,
                                  progress=_progress(args))
    return _print_verdicts(files, args.out)


def _cmd_synthesize(args) -> int:
    from liftedilc.apps.amb.synthesize import synthesize_scenario_file
    from liftedilc.scenario.schema import is_generic, read_toml

    if is_generic(read_toml(args.scenario)):
        from liftedilc.scenario.synthesize import synthesize_generic_file

        files = synthesize_generic_file(args.scenario, args.out, force=args.force,
                                        progress=_progress(args))
    else:
        files = synthesize_scenario_file(args.scenario, args.out, force=args.force,
                                         progress=_progress(args))
    return _print_verdicts(files, args.out)


def _cmd_init(args) -> int:
    from liftedilc.scenario.schema import is_generic, read_toml

    if is_generic(read_toml(args.scenario)):
        from liftedilc.scenario.trials import init_run
    else:
        from liftedilc.apps.amb.trials import init_bearing_run as init_run
    run = init_run(args.scenario, args.out, progress=_progress(args))
    space = "error" if run["space"] == "error" else "input"
    print(f"run {args.out}: {run['name']}, N = {run['N']}, dt = {run['dt']:g} s")
    if run.get("channel"):
        print(f"signals: {run['channel']}")
    upper = _bound(run["upper"])
    print(f"verdict: {run['verdict']} -- {space}-space trial map ||T||_2 <= {upper} "
          "(certificate.json)")
    print(f"first input: {Path(args.out) / 'u_0.csv'} ({run['n_in']} samples, "
          f"{run['input_unit']}); after the trial: liftedilc learn {args.out} --error e_0.csv")
    return EXIT_OK


def _cmd_learn(args) -> int:
    from liftedilc.scenario.trials import learn, print_trial

    rec = learn(args.run, args.error, args.input)
    return print_trial(rec, Path(args.run))


def _cmd_verify(args) -> int:
    from liftedilc.reporting.jobs import verify_file

    result = verify_file(args.certificate)
    print(result.report())
    return EXIT_OK if result else EXIT_NOT_PROVEN


def _cmd_report(args) -> int:
    from liftedilc.reporting.jobs import report_from_certificate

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


def _outputs(sp, default=None):
    sp.add_argument("--out", default=default, required=default is None,
                    help="output folder" + (f" (default {default})" if default else ""))
    sp.add_argument("--force", action="store_true", help="replace existing results")
    sp.add_argument("--quiet", action="store_true", help="no progress messages")


_SIMPLE_EXITS = """exit status:
  0  success
  2  bad input (one-line message)"""

_VERIFY_EXITS = """exit status:
  0  the certificate is confirmed: every stored number recomputed and agrees
  1  the certificate does not verify (each disagreeing field is named)
  2  bad input: not a certificate file (one-line message)"""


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
             "Design an FIR learning filter for the scenario's closed loop (convex, "
             "Clarabel),\ncertify it on every design and check plant, print the verdicts "
             "and write\nthe filter, certificates and report to --out. A generic scenario "
             "(no preset) gets\na robust Q-filtered law over its [uncertainty] "
             "([synthesis] table: docs/command-line.md).",
             "liftedilc synthesize examples/scenario.toml --out my-filter", _EXIT_TEXT)
    s.add_argument("scenario", help="scenario file (TOML)")
    _outputs(s)
    s.set_defaults(func=_cmd_synthesize)


_INIT_EXITS = """exit status:
  0  the run folder was written (the verdict is printed; see certificate.json)
  2  bad input: the scenario, or RUN exists (a history is never replaced)"""

_LEARN_EXITS = """exit status:
  0  trial recorded; the measured data agree with the certificate's prediction
  1  trial recorded, MODEL MISMATCH: the data contradict the prediction (stderr, and
     flagged in the history)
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
    i.add_argument("--out", required=True, help="run folder (must not exist)")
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
    ln.set_defaults(func=_cmd_learn)


def build_parser() -> argparse.ArgumentParser:
    """The ``liftedilc`` argument parser with its subcommands."""
    p = argparse.ArgumentParser(prog="liftedilc", description=__doc__.split("\n\n")[0],
                                epilog=_EXIT_TEXT.replace("exit status:", "exit status of "
                                                          "certify and synthesize:"),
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
    v = _sub(sub, "verify", "re-check a certificate without trusting its writer",
             "Recompute every number of a certificate from its stored inputs; confirm it "
             "or\nname each field that disagrees.",
             "liftedilc verify my-run/certificate.json", _VERIFY_EXITS)
    v.add_argument("certificate", help="certificate file (JSON)")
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
    """Run the command; return the exit status (see the module docs)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (LiftedILCError, OSError) as exc:
        # Bad input (a malformed scenario or data file, an unwritable or occupied output
        # folder) is the user's to fix: one line naming it, never a traceback.
        print(f"liftedilc: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    raise SystemExit(main())
