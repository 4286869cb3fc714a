"""The binjax command: calibrate, hand-eye, targets, synthetic worlds, papers, export, picks.

Every user error (bad option, bad file, unusable data) prints one ``binjax: error:`` line
and exits with status 2 before anything is written. ``pick``, ``serve`` and ``robot-sim``
load no JAX.
"""

import argparse
import sys

from ._calibrate import add_calibrate_parsers
from ._handeye import add_handeye_parser
from ._joint import add_joint_parser
from ._reproduce import add_reproduce_parser
from ._runtime import add_runtime_parsers
from ._stereo import add_stereo_parser
from ._sweep import add_sweep_parser
from ._synth import add_synth_parsers


def build_parser() -> argparse.ArgumentParser:
    """binjax's argparse parser: one subcommand per verb, each with ``func`` set."""
    p = argparse.ArgumentParser(prog="binjax", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    add_calibrate_parsers(sub)
    add_handeye_parser(sub)
    add_joint_parser(sub)
    add_reproduce_parser(sub)
    add_synth_parsers(sub)
    add_runtime_parsers(sub)
    add_stereo_parser(sub)
    add_sweep_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run ``binjax ARGV``; returns the exit status (2: a user error, printed in one line)."""
    from ..errors import BinjaxError

    args = build_parser().parse_args(argv)
    if getattr(args, "uses_jax", True):
        from .._jax import enable_compilation_cache

        enable_compilation_cache()
    try:
        return args.func(args)
    except BinjaxError as e:
        print(f"binjax: error: {e}", file=sys.stderr)
        return 2
