"""Command line interface: ``liftedilc reproduce | certify | synthesize | verify | report``."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from . import __version__
from .amb import AMB_DEFAULT, amb_linear_model
from .errors import LiftedILCError
from .lifting import continuous_relative_degree, lift, sampling_zeros


def amb_summary(N: int = 1000, dt: float = 1e-5) -> str:
    """Text summary of the lifted AMB default preset."""
    sys_ = amb_linear_model(AMB_DEFAULT)
    G = lift(sys_, N, dt=dt, input=0)
    lines = [
        "Lifted AMB, default preset (TU Darmstadt AMrotor parameters)",
        "  open-loop poles [1/s]: "
        + ", ".join(f"{p:.4g}" for p in np.sort_complex(sys_.poles())),
        f"  relative degree: voltage {continuous_relative_degree(sys_, input=0)}, "
        f"force {continuous_relative_degree(sys_, input=1)} (continuous)",
        f"  sampled at Ts = {dt:g} s (ZOH): shift r = {G.shift}, sampling zeros "
        + ", ".join(f"{z.real:.4f}" for z in sampling_zeros(sys_, dt, input=0)),
        "  first Markov parameters [m/V]: " + ", ".join(f"{h:.4e}" for h in G.column[:4]),
    ]
    n_small = min(N, 60)
    cond = np.linalg.cond(lift(sys_, n_small, dt=dt, input=0).to_dense())
    lines.append(f"  cond(G) at N = {n_small}: {cond:.3e} (grows like 3.73^N: never invert G)")
    return "\n".join(lines)


def _cmd_reproduce(args) -> int:
    print(amb_summary())
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="liftedilc", description=__doc__)
    p.add_argument("--version", action="version", version=f"liftedilc {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("reproduce", help="the paper scenario on the embedded AMB default")
    r.set_defaults(func=_cmd_reproduce)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except LiftedILCError as exc:
        print(f"liftedilc: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
