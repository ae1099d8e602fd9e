"""The ``liftedilc`` command.

Subcommands::

    liftedilc reproduce [--out DIR] [--force]        the paper scenario, embedded default
    liftedilc certify SCENARIO.toml --out DIR        certificate, report and figures
    liftedilc synthesize SCENARIO.toml --out DIR     learning filter, certificate, report
    liftedilc verify CERTIFICATE.json                recompute and confirm, or name the mismatch
    liftedilc report CERTIFICATE.json --out DIR      HTML report of a stored certificate
    liftedilc summary                                the lifted AMB default preset in numbers

Exit status: 0 on success (``verify``: the certificate is confirmed), 1 when ``verify``
finds a disagreement, 2 on bad input (the message names the problem and the value).
Nothing is overwritten without ``--force``; files are written atomically.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from liftedilc._version import __version__
from liftedilc.apps.amb.model import AMB_DEFAULT, amb_linear_model
from liftedilc.errors import LiftedILCError
from liftedilc.lifting import continuous_relative_degree, lift, sampling_zeros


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
    lines.append(f"  cond(G) at N = {n_small}: {cond:.3e} (grows like 3.73^N: never invert G)")
    return "\n".join(lines)


def _progress(args):
    from liftedilc.reporting.jobs import Progress

    return Progress(quiet=getattr(args, "quiet", False))


def _cmd_summary(args) -> int:
    print(amb_summary())
    return 0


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
    return 0


def _cmd_certify(args) -> int:
    from liftedilc.apps.amb.workflows import certify_scenario_file

    files = certify_scenario_file(args.scenario, args.out, force=args.force,
                                  progress=_progress(args))
    _print_written(files, args.out)
    return 0


def _cmd_synthesize(args) -> int:
    from liftedilc.apps.amb.synthesize import synthesize_scenario_file

    files = synthesize_scenario_file(args.scenario, args.out, force=args.force,
                                     progress=_progress(args))
    _print_written(files, args.out)
    return 0


def _cmd_verify(args) -> int:
    from liftedilc.reporting.jobs import verify_file

    result = verify_file(args.certificate)
    print(result.report())
    return 0 if result else 1


def _cmd_report(args) -> int:
    from liftedilc.reporting.jobs import report_from_certificate

    files = report_from_certificate(args.certificate, args.out, force=args.force)
    _print_written(files, args.out)
    return 0


def _print_written(files, out) -> None:
    print(f"wrote {len(files)} files to {out}:")
    for p in files:
        print(f"  {p}")


def build_parser() -> argparse.ArgumentParser:
    """The ``liftedilc`` argument parser with its subcommands."""
    p = argparse.ArgumentParser(prog="liftedilc", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"liftedilc {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    def outputs(sp, default=None):
        sp.add_argument("--out", default=default, required=default is None,
                        help="output folder" + (f" (default {default})" if default else ""))
        sp.add_argument("--force", action="store_true", help="replace existing results")
        sp.add_argument("--quiet", action="store_true", help="no progress messages")

    r = sub.add_parser("reproduce", help="the paper scenario on the embedded AMB default")
    outputs(r, "liftedilc-out")
    r.add_argument("--fast", action="store_true",
                   help="skip the time-domain cross-check and the nonlinear runs")
    r.set_defaults(func=_cmd_reproduce)
    c = sub.add_parser("certify", help="certify the trial maps of a scenario file")
    c.add_argument("scenario", help="scenario file (TOML)")
    outputs(c)
    c.set_defaults(func=_cmd_certify)
    s = sub.add_parser("synthesize", help="synthesize a learning filter for a scenario file")
    s.add_argument("scenario", help="scenario file (TOML)")
    outputs(s)
    s.set_defaults(func=_cmd_synthesize)
    v = sub.add_parser("verify", help="re-check a certificate without trusting its writer")
    v.add_argument("certificate", help="certificate file (JSON)")
    v.set_defaults(func=_cmd_verify)
    rp = sub.add_parser("report", help="HTML report of a stored certificate")
    rp.add_argument("certificate", help="certificate file (JSON)")
    outputs(rp)
    rp.set_defaults(func=_cmd_report)
    sm = sub.add_parser("summary", help="the lifted AMB default preset in numbers")
    sm.set_defaults(func=_cmd_summary)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the command; return the exit status (see the module docs)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (LiftedILCError, FileExistsError) as exc:
        print(f"liftedilc: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
