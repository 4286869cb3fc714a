"""``binjax joint``: the stereo rig, its hand-eye and the robot's touch-offs in one fit.

    binjax joint --target NAME --captures DIR --touch FILE --mode eye-in-hand|eye-to-hand
        [--bins DIR] [--bench DIR] [--pose-sigma DEG MM] [--box X0 Y0 Z0 X1 Y1 Z1]
        --out OUTDIR [--force]

OUTDIR gets ``camera-0.cameramodel``, ``camera-1.cameramodel`` (the jointly fitted rig;
camera 1's ``rt_cam_ref`` = ``rt_cam1_cam0``), ``report.json`` (the estimate, its sigmas,
chi^2 / dof, the touch-offs' residuals and, with ``--box``, the pick sigma over the box),
``covariance.npz`` (the local parameters' covariance and its block layout) and, with
``--box``, ``uncertainty.npz`` (the pick sigma map ``binjax export --from`` puts in the
bundle). Nothing is written unless the whole fit succeeds.
"""

import json
import sys
from pathlib import Path

import numpy as np

from ..errors import InputError
from ._outdir import prepare_outdir, write_outdir

#: a touch-off farther than this from where the fit puts it means another frame or unit (m)
WRONG_FRAME_M = 0.01


def warn_chi2(chi2_dof: float, stated: str) -> None:
    """Warn on stderr when chi^2 / dof is outside 0.25-4: the stated noise is then off by
    more than 2x, and every reported sigma with it."""
    if not 0.25 <= chi2_dof <= 4.0:
        print(
            f"binjax: warning: chi^2/dof is {chi2_dof:.3g}: the stated noise ({stated}) is"
            f" about {chi2_dof**-0.5:.2g}x what the residuals show, and every reported sigma"
            " with it; pass the noise the detector really has",
            file=sys.stderr,
        )


def _joint(args) -> int:
    from ..io import write_cameramodel
    from ..joint import fit_joint, read_joint_inputs
    from ..targets import load_target

    target = load_target(args.target)
    out = Path(args.out)
    inputs = [p for p in (args.captures, args.touch, args.bins, args.bench) if p is not None]
    prepare_outdir(out, force=args.force, inputs=inputs)
    pose_sigma = None if args.pose_sigma is None else tuple(args.pose_sigma)
    data, info = read_joint_inputs(
        target, args.captures, args.touch, mode=args.mode, bins=args.bins, bench=args.bench,
        pose_sigma=pose_sigma, sigma_px=args.sigma_px, touch_sigma_px=args.touch_sigma_px,
        touch_sigma_m=1e-3 * args.touch_sigma_mm,
    )  # fmt: skip
    chain = fit_joint(data, mode=args.mode, lensmodel=args.lensmodel)
    moved = np.linalg.norm(chain.touch_points - data.touch_base, axis=1)
    if np.median(moved) > WRONG_FRAME_M:
        raise InputError(
            f"the touch-offs lie a median {1e3 * np.median(moved):.1f} mm from where both cameras"
            " see them: give them in the robot's base frame (not the flange's or a camera's),"
            " in metres, with the pixels of the same points; nothing was written"
        )
    warn_chi2(chain.chi2_dof, f"--sigma-px {args.sigma_px:g}, --touch-sigma-px"
              f" {args.touch_sigma_px:g}")  # fmt: skip
    cams = chain.cameras(data.imagersizes)
    r = chain.report()
    report = {**r, **info, "target": target.name,
              "touch_offs_moved_mm": (1e3 * moved).tolist()}  # fmt: skip
    files = {}
    note = f"binjax joint ({args.mode}): chi2/dof {chain.chi2_dof:.3f}"
    for k, cam in enumerate(cams):
        files[f"camera-{k}.cameramodel"] = lambda p, c=cam: write_cameramodel(p, c, note=note)
    lay = {k: list(v) for k, v in chain.layout.items()}
    files["covariance.npz"] = lambda p: np.savez(
        p, covariance=chain.covariance, **{f"block_{k}": np.asarray(v) for k, v in lay.items()}
    )
    if args.box is not None:
        m = chain.sigma_map(args.box[:3], args.box[3:], bin=args.box_bin)
        s = 1e3 * np.sqrt(np.linalg.eigvalsh(m["cov"].reshape(-1, 3, 3))[:, -1])
        report["pick_sigma_mm"] = {"box_m": list(args.box), "bin": args.box_bin,
                                   "min": float(s.min()), "median": float(np.median(s)),
                                   "max": float(s.max())}  # fmt: skip
        files["uncertainty.npz"] = lambda p: np.savez(p, **m)
    files["report.json"] = lambda p: p.write_text(json.dumps(report, indent=2) + "\n")
    write_outdir(out, files, force=args.force, inputs=inputs)
    H = r.get("T_flange_cam0", r.get("T_base_cam0"))
    sig = r["sigma"]
    print(
        f"binjax joint: {args.mode}, {len(info['views'])} views"
        f" (+{len(info['bench_views'])} bench), {data.touch_base.shape[0]} touch-offs;"
        f" chi2/dof {chain.chi2_dof:.3f}, {chain.n_outliers} outliers\n"
        f"  hand-eye t = {np.round(1e3 * np.asarray(H)[:3, 3], 3).tolist()} mm"
        f" (+- {np.round(sig['hand_eye_translation_mm'], 3).tolist()})\n"
        f"  baseline {1e3 * r['baseline_m']:.3f} mm"
        + (
            f"\n  pick sigma over the box: {report['pick_sigma_mm']['min']:.3f} -"
            f" {report['pick_sigma_mm']['max']:.3f} mm"
            if args.box is not None
            else ""
        )
        + f"\n  wrote {out}/"
    )
    return 0


def add_joint_parser(sub) -> None:
    """Add ``joint`` to binjax's argparse subparsers."""
    j = sub.add_parser(
        "joint",
        help="fit the stereo rig, its hand-eye and the robot's touch-offs in one objective",
    )
    j.add_argument("--target", required=True, help="a name from calib_targets/ or a YAML path")
    j.add_argument(
        "--captures",
        required=True,
        help="folder of NNNN-left.png, NNNN-right.png, NNNN-flange.txt (binjax synth calib)",
    )
    j.add_argument(
        "--touch",
        required=True,
        help="touch-off CSV: bin,x_base_m,y_base_m,z_base_m,u_cam0,v_cam0,u_cam1,v_cam1"
        " (docs/joint.md)",
    )
    j.add_argument("--mode", required=True, choices=("eye-in-hand", "eye-to-hand"))
    j.add_argument("--bins", help="eye-in-hand: folder of the bin images' NNNN-flange.txt poses")
    j.add_argument("--bench", help="folder of NNNN-left.png / NNNN-right.png off the robot")
    j.add_argument("--lensmodel", default="opencv5", help="every camera's (default opencv5)")
    j.add_argument(
        "--pose-sigma",
        type=float,
        nargs=2,
        metavar=("DEG", "MM"),
        help="the robot's pose accuracy per axis (1 sigma; default: exact poses)",
    )
    j.add_argument("--sigma-px", type=float, default=0.3, help="target corner noise (px)")
    j.add_argument("--touch-sigma-px", type=float, default=0.2, help="touch-off pixel noise (px)")
    j.add_argument(
        "--touch-sigma-mm", type=float, default=0.2, help="touch-off position noise (mm)"
    )
    j.add_argument(
        "--box",
        type=float,
        nargs=6,
        metavar=("X0", "Y0", "Z0", "X1", "Y1", "Z1"),
        help="map the pick sigma over this box of the base frame (m): uncertainty.npz",
    )
    j.add_argument(
        "--box-bin",
        type=int,
        default=0,
        help="eye-in-hand: the bin image (index) whose view the map is for",
    )
    j.add_argument("--out", required=True, help="output directory (must be new or empty)")
    j.add_argument("--force", action="store_true", help="replace an existing --out directory")
    j.set_defaults(func=_joint)
