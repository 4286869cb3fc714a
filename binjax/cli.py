"""The binjax command: calibrate, hand-eye, targets, synthetic worlds, papers, export, picks.

Every user error (bad option, bad file, unusable data) prints one ``binjax: error:`` line
and exits with status 2 before anything is written.
"""

import argparse
import dataclasses
import sys
from pathlib import Path


def _calibrate(args) -> int:
    from .calib._from_images import (
        calibrate_images,
        calibration_files,
        prepare_outdir,
        summary,
        write_outdir,
    )
    from .camera import check_lensmodel
    from .targets import load_target

    lensmodel = check_lensmodel(args.model)
    target = load_target(args.target)
    out = Path(args.out)
    prepare_outdir(out, force=args.force)
    cal, failed = calibrate_images(target, args.images, lensmodel=lensmodel)
    for f in failed:
        print(f"binjax: warning: {f['name']}: {f['reason']}", file=sys.stderr)
    write_outdir(out, calibration_files(cal, failed, target), force=args.force)
    print(summary(cal, failed))
    print(f"  wrote {out}/")
    return 0


def _handeye(args) -> int:
    from .calib._from_images import prepare_outdir, write_outdir
    from .calib._handeye_cli import handeye_files, handeye_images, handeye_summary
    from .targets import load_target

    target = load_target(args.target)
    out = Path(args.out)
    prepare_outdir(out, force=args.force)
    touch_off = None
    if args.touch_off is not None:
        touch_off = (args.touch_off[:3], args.touch_off[3:])
    res, info = handeye_images(
        target,
        args.images,
        args.poses,
        pose_format=args.pose_format,
        mode=args.mode,
        intrinsics=args.intrinsics,
        target_height_m=args.target_height,
        touch_off=touch_off,
        free_intrinsics=args.free_intrinsics,
        pose_sigma=None if args.pose_sigma is None else tuple(args.pose_sigma),
    )
    for f in info["failed_images"]:
        print(f"binjax: warning: {f['name']}: {f['reason']}", file=sys.stderr)
    write_outdir(out, handeye_files(res, info), force=args.force)
    print(handeye_summary(res, info))
    print(f"  wrote {out}/")
    return 0


def _target_render(args) -> int:
    from .targets import load_target, render_target

    render_target(load_target(args.name), args.out, dpi=args.dpi)
    print(f"wrote {args.out}")
    return 0


def _target_list(args) -> int:
    from .targets import list_targets, load_target

    for name in list_targets():
        t = load_target(name)
        print(f"{name:32s} {t.kind:20s} {t.cols}x{t.rows}, {1000 * t.spacing_m:g} mm")
    return 0


def _reproduce(args) -> int:
    from .experiments import REGISTRY, write_report
    from .experiments._report import check_report_dir

    names = list(dict.fromkeys([*args.experiments, *(args.only or [])])) or list(REGISTRY)
    unknown = [n for n in names if n not in REGISTRY]
    if unknown:
        raise _usage(f"unknown experiment(s) {unknown}; registered: {', '.join(REGISTRY)}")
    out = Path(args.out)
    check_report_dir(out)
    if args.data is not None and not Path(args.data).is_dir():
        raise _usage(f"--data {args.data} is not a directory")
    if args.data is not None and len(names) != 1:
        raise _usage(
            f"--data is one experiment's input; name the experiment it is for (one of"
            f" {', '.join(REGISTRY)}), e.g. binjax reproduce {names[0]} --data {args.data}"
        )
    import jax

    results = []
    for name in names:
        mod = REGISTRY[name]
        cfg = mod.QUICK if args.quick else mod.Config()
        if args.data is not None and "data" not in {f.name for f in dataclasses.fields(cfg)}:
            raise _usage(f"experiment {name} takes no --data (it renders its own)")
        if args.data is not None:
            cfg = type(cfg)(**{**cfg.__dict__, "data": Path(args.data)})
        print(f"binjax reproduce: {name} ...", file=sys.stderr)
        results.append(mod.run(cfg, key=jax.random.key(args.seed)))
    report = write_report(out, results)
    print(f"wrote {report}")
    return 0


def _usage(msg: str):
    from .errors import InputError

    return InputError(msg)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="binjax", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    c = sub.add_parser("calibrate", help="calibrate one or more cameras from target images")
    c.add_argument("--target", required=True, help="a name from calib_targets/ or a YAML path")
    c.add_argument(
        "--images",
        action="append",
        required=True,
        help="glob pattern of one camera's images (quote it); repeat once per camera",
    )
    c.add_argument("--model", default="opencv5", help="pinhole, opencv4/5/8/12/14, fisheye")
    c.add_argument("--out", required=True, help="output directory (must be new or empty)")
    c.add_argument("--force", action="store_true", help="replace an existing --out directory")
    c.set_defaults(func=_calibrate)

    h = sub.add_parser(
        "handeye", help="hand-eye calibration of a camera and a robot from images and poses"
    )
    h.add_argument("--target", required=True, help="a name from calib_targets/ or a YAML path")
    h.add_argument("--images", required=True, help="glob pattern of the images (quote it)")
    h.add_argument(
        "--poses",
        required=True,
        help="glob pattern of the robot pose files (T_base_flange, m), or one file of all poses",
    )
    h.add_argument("--pose-format", required=True, choices=("visp", "matrix4x4", "csv-xyz-qxyzw"))
    h.add_argument("--mode", required=True, choices=("eye-in-hand", "eye-to-hand"))
    h.add_argument(
        "--intrinsics",
        help="the camera's .cameramodel (or OpenCV YAML, or ViSP camera XML); default:"
        " calibrate it (opencv5) from the same images first",
    )
    h.add_argument(
        "--target-height",
        type=float,
        metavar="M",
        help="planar / SCARA motion: z (m) of the target origin in the base frame"
        " (eye-to-hand: in the flange frame)",
    )
    h.add_argument(
        "--touch-off",
        type=float,
        nargs=6,
        metavar=("TX", "TY", "TZ", "BX", "BY", "BZ"),
        help="planar / SCARA motion: a target point (target frame, m) and its measured"
        " position in the base frame (eye-to-hand: flange frame), m",
    )
    h.add_argument(
        "--pose-sigma",
        type=float,
        nargs=2,
        metavar=("DEG", "MM"),
        help="the robot's pose accuracy per axis (1 sigma): weight the views by it",
    )
    h.add_argument(
        "--free-intrinsics",
        action="store_true",
        help="refine the intrinsics too, with the prior from their own calibration",
    )
    h.add_argument("--out", required=True, help="output directory (must be new or empty)")
    h.add_argument("--force", action="store_true", help="replace an existing --out directory")
    h.set_defaults(func=_handeye)

    t = sub.add_parser("target", help="calibration targets")
    tsub = t.add_subparsers(dest="target_command", required=True)
    r = tsub.add_parser("render", help="write a printable target at exact scale")
    r.add_argument("name", help="a name from calib_targets/ or a YAML path")
    r.add_argument("--dpi", type=int, default=300)
    r.add_argument("--out", required=True, help="FILE.png, FILE.svg or FILE.pdf")
    r.set_defaults(func=_target_render)
    ls = tsub.add_parser("list", help="list the shipped targets")
    ls.set_defaults(func=_target_list)

    rep = sub.add_parser("reproduce", help="run every registered experiment, write a report")
    rep.add_argument(
        "experiments", nargs="*", metavar="EXPERIMENT", help="experiments to run (default: all)"
    )
    rep.add_argument("--only", action="append", help="run only this experiment (repeatable)")
    rep.add_argument("--data", help="a folder of real data for experiments that take one")
    rep.add_argument("--out", default="reports", help="report directory (default reports/)")
    rep.add_argument("--quick", action="store_true", help="small configs (for smoke tests)")
    rep.add_argument("--seed", type=int, default=0, help="PRNG seed")
    rep.set_defaults(func=_reproduce)

    from .runtime._cli import add_runtime_parsers
    from .synth._calib_cli import add_synth_calib_parser
    from .synth._synth_cli import add_synth_bin_parsers

    syn = sub.add_parser("synth", help="render synthetic bins, conveyors and calibration captures")
    synsub = syn.add_subparsers(dest="synth_command", required=True)
    add_synth_bin_parsers(synsub)
    add_synth_calib_parser(synsub)
    add_runtime_parsers(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    from .errors import BinjaxError

    args = build_parser().parse_args(argv)
    from ._jax import enable_compilation_cache

    enable_compilation_cache()
    try:
        return args.func(args)
    except BinjaxError as e:
        print(f"binjax: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
