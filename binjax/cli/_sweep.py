"""``binjax sweep``: one experiment over many seeds and settings, on local workers or Ray.

    binjax sweep EXPERIMENT --seeds 0:1000 [--set KEY=VALUE ...] [--grid KEY=[V1,V2] ...]
        [--quick] [--executor local|ray] [--workers N] [--address ADDR] [--retries N]
        --out DIR [--force]

DIR gets one record per finished task (``tasks/``), the failed ones with their error
(``failed/``), ``merged.json`` and ``report.md`` (every metric per grid point with its 95 %
interval). The same command again resumes: only tasks without a record run
(``binjax.experiments.sweep``).
"""

import sys
from pathlib import Path

from ..errors import InputError


def _pairs(items, option: str) -> dict:
    from ..experiments.sweep import parse_value

    out = {}
    for item in items or ():
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise InputError(f"{option} {item!r}: give KEY=VALUE, e.g. {option} n_bins=20")
        if key in out:
            raise InputError(f"{option} {key} given twice")
        out[key] = parse_value(value)
    return out


def _sweep(args) -> int:
    from ..experiments.sweep import SweepSpec, parse_seeds, run_sweep

    spec = SweepSpec(args.experiment, parse_seeds(args.seeds), bool(args.quick),
                     _pairs(args.set, "--set"), _pairs(args.grid, "--grid"))  # fmt: skip
    if args.address and args.executor != "ray":
        raise InputError("--address is a Ray cluster's; pass --executor ray with it")
    merged = run_sweep(spec, Path(args.out), executor=args.executor, workers=args.workers,
                       address=args.address, retries=args.retries, force=args.force)  # fmt: skip
    print(f"binjax sweep: {merged['ran']} task(s) run, {merged['skipped']} found done,"
          f" {len(merged['failed'])} failed; wrote {Path(args.out) / 'report.md'}",
          file=sys.stderr)  # fmt: skip
    return 1 if merged["failed"] else 0


def add_sweep_parser(sub) -> None:
    """Add ``sweep`` to binjax's argparse subparsers."""
    p = sub.add_parser("sweep", help="run one experiment over many seeds / settings")
    p.add_argument(
        "experiment",
        metavar="EXPERIMENT",
        help="a registered experiment or a module path (mypkg.my_experiment)",
    )
    p.add_argument("--seeds", required=True, help="A:B (A to B-1), A:B:STEP or 1,5,9")
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="a config field for every task (JSON value), repeatable",
    )
    p.add_argument(
        "--grid",
        action="append",
        metavar="KEY=[V1,V2]",
        help="a config field swept over a JSON list, repeatable (product)",
    )
    p.add_argument("--quick", action="store_true", help="start from the QUICK config")
    p.add_argument(
        "--executor",
        default="local",
        choices=("local", "ray"),
        help="local worker processes (default) or Ray (the cluster extra)",
    )
    p.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    p.add_argument("--address", help="a Ray cluster's address (default: start Ray here)")
    p.add_argument(
        "--retries",
        type=int,
        default=1,
        help="reruns of a failed task before it is recorded as failed (default 1)",
    )
    p.add_argument("--out", required=True, help="the sweep's folder (the same one resumes)")
    p.add_argument(
        "--force", action="store_true", help="replace a binjax folder that holds another sweep"
    )
    p.set_defaults(func=_sweep)  # fmt: skip
