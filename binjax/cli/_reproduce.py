"""``binjax reproduce``: run the registered paper and toolkit experiments, write one report."""

import dataclasses
import sys
from pathlib import Path

from ..errors import InputError


def _reproduce(args) -> int:
    from ..experiments import (
        REGISTRY,
        check_report_dir,
        code_digest,
        fingerprint,
        git_commit,
        resumable,
        write_experiment,
        write_index,
    )

    names = list(dict.fromkeys([*args.experiments, *(args.only or [])])) or list(REGISTRY)
    unknown = [n for n in names if n not in REGISTRY]
    if unknown:
        raise InputError(f"unknown experiment(s) {unknown}; registered: {', '.join(REGISTRY)}")
    out = Path(args.out)
    check_report_dir(out)
    if args.data is not None and not Path(args.data).is_dir():
        raise InputError(f"--data {args.data} is not a directory")
    if args.data is not None and len(names) != 1:
        raise InputError(
            f"--data is one experiment's input; name the experiment it is for (one of"
            f" {', '.join(REGISTRY)}), e.g. binjax reproduce {names[0]} --data {args.data}"
        )
    configs = {}
    for name in names:
        mod = REGISTRY[name]
        cfg = mod.QUICK if args.quick else mod.Config()
        if args.data is not None and "data" not in {f.name for f in dataclasses.fields(cfg)}:
            raise InputError(f"experiment {name} takes no --data (it renders its own)")
        if args.data is not None:
            cfg = dataclasses.replace(cfg, data=Path(args.data))
        configs[name] = cfg
    import time

    import jax

    code, commit = code_digest(), git_commit()  # what runs: read before it runs
    entries, resumed = [], []
    for name, cfg in configs.items():
        fp = fingerprint(name, cfg, seed=args.seed, code=code)
        entry = resumable(out, name, fp) if args.resume else None
        if entry is not None:
            print(f"binjax reproduce: {name} is up to date (same config, seed and code);"
                  " not rerun", file=sys.stderr)  # fmt: skip
            entries.append(entry)
            resumed.append(name)
            continue
        print(f"binjax reproduce: {name} ...", file=sys.stderr)
        t0 = time.perf_counter()
        res = REGISTRY[name].run(cfg, key=jax.random.key(args.seed))
        entries.append(write_experiment(out, res, fingerprint=fp,
                                        wall_s=time.perf_counter() - t0))  # fmt: skip
    report = write_index(out, entries, seed=args.seed, resumed=tuple(resumed), commit=commit)
    print(f"wrote {report}")
    return 0


def add_reproduce_parser(sub) -> None:
    """Add ``reproduce`` to binjax's argparse subparsers."""
    rep = sub.add_parser("reproduce", help="run every registered experiment, write a report")
    rep.add_argument(
        "experiments", nargs="*", metavar="EXPERIMENT", help="experiments to run (default: all)"
    )
    rep.add_argument("--only", action="append", help="run only this experiment (repeatable)")
    rep.add_argument("--data", help="a folder of real data for experiments that take one")
    rep.add_argument("--out", default="reports", help="report directory (default reports/)")
    rep.add_argument("--quick", action="store_true", help="small configs (for smoke tests)")
    rep.add_argument("--seed", type=int, default=0, help="PRNG seed")
    rep.add_argument("--resume", action="store_true",
                     help="skip experiments whose config, seed and code are unchanged since"
                     " they last ran into --out (their figures and files still there)")  # fmt: skip
    rep.set_defaults(func=_reproduce)
