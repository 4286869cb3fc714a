"""``binjax synth calib``: render a synthetic calibration capture with its truth into DIR.

    binjax synth calib --target NAME --n 20 --seed 0 [--rig stereo70|fixed800]
        [--robot arm6|scara4] --out DIR [--force]

DIR gets ``camera-0.cameramodel``, ``camera-1.cameramodel`` (the true cameras),
``truth.json``, and per view ``NNNN-left.png``, ``NNNN-right.png``, ``NNNN-flange.txt``
(reported ``T_base_flange``, matrix4x4). Feed it to ``binjax calibrate --images
'DIR/*-left.png' --images 'DIR/*-right.png'`` or ``binjax handeye --images 'DIR/*-left.png'
--poses 'DIR/*-flange.txt' --pose-format matrix4x4``. Nothing is written unless the whole
capture renders; DIR is filled through a temporary sibling.
"""

import argparse
from pathlib import Path

from ..errors import InputError

RIG_CHOICES = ("stereo70", "fixed800")


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    return v


def run_synth_calib(args: argparse.Namespace) -> int:
    """Run ``binjax synth calib`` for parsed ``args``; return the exit code (0).

    Args:
        args: ``target``, ``n``, ``seed``, ``rig``, ``robot``, ``out``, ``force``,
            ``encoder_noise`` (None or (deg, mm)), ``noise`` (False: no sensor noise).

    Raises:
        InputError: unknown target / rig / robot, n < 1, a non-empty ``--out`` without
            ``--force``; nothing is written then.
    """
    import jax

    from ..synth import ROBOTS, EncoderNoise, Light, capture_files, synth_calib_capture
    from ..targets import load_target
    from ._outdir import prepare_outdir, write_outdir

    if args.n is None or args.n < 1:
        raise InputError(f"--n must be a positive number of views, got {args.n}")
    if args.rig not in RIG_CHOICES:
        raise InputError(f"unknown rig {args.rig!r}; choose one of {', '.join(RIG_CHOICES)}")
    if args.robot not in ROBOTS:
        raise InputError(f"unknown robot {args.robot!r}; choose one of {', '.join(ROBOTS)}")
    try:
        target = load_target(args.target)
    except Exception as e:
        raise InputError(
            f"--target {args.target!r}: {e}; give a name from calib_targets/ (binjax target"
            " list) or a YAML path"
        ) from None
    out = Path(args.out)
    prepare_outdir(out, force=args.force)
    noise = EncoderNoise()
    if args.encoder_noise is not None:
        deg, mm = args.encoder_noise
        if not (deg >= 0 and mm >= 0):
            raise InputError(f"--encoder-noise must be >= 0, got {deg} deg, {mm} mm")
        noise = EncoderNoise(rot_deg=deg, trans_mm=mm, joint_deg=deg, d3_mm=mm)
    light = Light(noise=not args.no_noise)
    cap = synth_calib_capture(
        jax.random.key(args.seed),
        target,
        rig=args.rig,
        robot=args.robot,
        n=args.n,
        light=light,
        encoder_noise=noise,
        progress=True,
        seed=args.seed,
    )
    write_outdir(out, capture_files(cap), force=args.force)
    print(
        f"binjax synth calib: {args.n} views of {target.name}, rig {args.rig}"
        f" ({cap.trajectory.mode}), robot {args.robot}; wrote {out}/"
    )
    return 0


def add_synth_calib_parser(synth_subparsers) -> argparse.ArgumentParser:
    """Add the ``calib`` subcommand to ``binjax synth``'s subparsers; return its parser.

    Args:
        synth_subparsers: the ``argparse`` subparsers action of ``binjax synth``.

    Returns:
        The ``calib`` parser; ``set_defaults(func=run_synth_calib)`` (returns an int exit code).
    """
    p = synth_subparsers.add_parser(
        "calib", help="render a synthetic calibration capture (rig, robot, target) with truth"
    )
    p.add_argument("--target", required=True, help="a name from calib_targets/ or a YAML path")
    p.add_argument("--n", type=_positive_int, default=20, help="number of views (default 20)")
    p.add_argument("--seed", type=int, default=0, help="PRNG seed (default 0)")
    p.add_argument("--rig", default="stereo70", help="stereo70 (eye-in-hand) or fixed800")
    p.add_argument("--robot", default="arm6", help="arm6 or scara4")
    p.add_argument(
        "--encoder-noise",
        type=float,
        nargs=2,
        metavar=("DEG", "MM"),
        help="robot pose noise, 1 sigma: arm6 per pose axis; scara4 per joint (default"
        " 0.02 deg 0.2 mm for arm6, 0.01 deg 0.05 mm for scara4)",
    )
    p.add_argument("--no-noise", action="store_true", help="no sensor noise (still 8-bit)")
    p.add_argument("--out", required=True, help="output directory (must be new or empty)")
    p.add_argument("--force", action="store_true", help="replace an existing --out directory")
    p.set_defaults(func=run_synth_calib)
    return p
