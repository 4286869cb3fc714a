"""``binjax handeye``: a camera and a robot, from images and robot poses."""

import sys
from pathlib import Path

from ._outdir import prepare_outdir, write_outdir


def _handeye(args) -> int:
    from ..calib._handeye_cli import handeye_files, handeye_images, handeye_summary
    from ..targets import load_target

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


def add_handeye_parser(sub) -> None:
    """Add ``handeye`` to binjax's argparse subparsers."""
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
