"""``binjax handeye``: a camera and a robot, from images and robot poses.

Nothing is written unless the whole calibration succeeds.
"""

import json
import sys
from pathlib import Path

import numpy as np

from ..errors import InputError
from ._outdir import prepare_outdir, write_outdir


def _handeye(args) -> int:
    from ..calib import handeye_images
    from ..targets import load_target

    target = load_target(args.target)
    out = Path(args.out)
    inputs = [*args.images, args.poses, args.intrinsics, args.image_times]
    if len(args.images) > 2:
        raise InputError("--images: one pattern per camera, at most two (a stereo pair)")
    prepare_outdir(out, force=args.force, inputs=inputs)
    if len(args.images) == 2:
        return _handeye_stereo(args, target, out, inputs)
    args.images = args.images[0]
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
        image_times=args.image_times,
        time_offset_s=_time_offset(args.time_offset),
    )
    for f in info["failed_images"]:
        print(f"binjax: warning: {f['name']}: {f['reason']}", file=sys.stderr)
    write_outdir(out, handeye_files(res, info), force=args.force, inputs=inputs)
    print(handeye_summary(res, info))
    print(f"  wrote {out}/")
    return 0


def _time_offset(text: str) -> float | str:
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise InputError(f"--time-offset must be seconds or 'auto', got {text!r}") from None


def _handeye_stereo(args, target, out: Path, inputs: list) -> int:
    """Both cameras' views in one chain: ``binjax.joint.fit_joint`` without touch-offs (the
    intrinsics, ``rt_cam1_cam0``, the hand-eye and the robot's pose errors all free)."""
    from ..io import write_cameramodel
    from ..joint import JointData, fit_joint, read_stereo_views
    from ._joint import warn_chi2

    if args.image_times is not None:
        raise InputError("--image-times pairs one camera's images with a robot stream: give one"
                         " --images pattern")  # fmt: skip
    if args.intrinsics is not None or args.target_height is not None or args.touch_off:
        raise InputError(
            "two --images patterns fit both cameras and the hand-eye in one chain, from these"
            " images alone: drop --intrinsics / --target-height / --touch-off (a SCARA's"
            " height: binjax joint --touch)"
        )
    q, seen, sizes, names, T, failed = read_stereo_views(
        target, list(args.images), args.poses, pose_format=args.pose_format
    )
    n_cams = len(args.images)
    data = JointData(
        q=q, seen=seen, p_target=np.asarray(target.points, np.float64),
        T_base_flange=T, imagersizes=tuple(tuple(s) for s in sizes),
        touch_base=np.zeros((0, 3)), touch_q=np.zeros((n_cams, 0, 2)),
        touch_seen=np.zeros((n_cams, 0)), touch_bin=np.zeros(0, np.int32),
        sigma_px=args.sigma_px,
        pose_sigma=None if args.pose_sigma is None else tuple(args.pose_sigma),
    )  # fmt: skip
    chain = fit_joint(data, mode=args.mode, lensmodel="opencv5")
    warn_chi2(chain.chi2_dof, f"--sigma-px {args.sigma_px:g}")
    rep = {**chain.report(), "target": target.name, "views": names, "failed_images": failed}
    note = f"binjax handeye ({args.mode}, both cameras in one chain)"
    cams = chain.cameras(sizes)
    out_files = {f"camera-{k}.cameramodel": (lambda p, c=c: write_cameramodel(p, c, note=note))
                 for k, c in enumerate(cams)}  # fmt: skip
    out_files["report.json"] = lambda p: p.write_text(json.dumps(rep, indent=2) + "\n")
    write_outdir(out, out_files, force=args.force, inputs=inputs)
    nH = "T_flange_cam0" if args.mode == "eye-in-hand" else "T_base_cam0"
    H = np.asarray(rep[nH])
    sig = rep["sigma"]["hand_eye_translation_mm"]
    print(
        f"binjax handeye: {args.mode}, both cameras in one chain, {len(names)} views,"
        f" target {target.name}; chi2/dof {chain.chi2_dof:.3f}, {chain.n_outliers} outliers\n"
        f"  {nH}: t = {np.round(1e3 * H[:3, 3], 3).tolist()} mm"
        f" (+- {np.round(sig, 3).tolist()}); baseline {1e3 * rep['baseline_m']:.3f} mm\n"
        f"  wrote {out}/"
    )
    return 0


def handeye_files(res, info: dict) -> dict:
    """The OUTDIR contents of ``binjax handeye``, as name -> writer(path)."""
    from ..camera import LensModelError
    from ..io import write_cameramodel, write_opencv_yaml

    report = {**res.report(), **info}
    ref = res.names[0].split("_")[1]  # T_flange_cam0 -> flange, T_base_cam0 -> base
    note = (
        f"binjax handeye ({res.mode}): rt_cam_ref = rt_cam_{ref} (the reference frame is the"
        f" robot {ref}); chain RMS {res.chain_rms_px():.4f} px (OpenCV convention)"
    )
    files = {}
    try:
        from ..camera import mrcal_lensmodel

        mrcal_lensmodel(res.camera.lensmodel)
        files["camera-0.cameramodel"] = lambda p: write_cameramodel(p, res.camera, note=note)
    except LensModelError:
        report["note"] = f"mrcal cannot carry {res.camera.lensmodel}: see opencv.yml"
        files["opencv.yml"] = lambda p: write_opencv_yaml(p, [res.camera])
    files["report.json"] = lambda p: p.write_text(json.dumps(report, indent=2) + "\n")
    return files


def handeye_summary(res, info: dict) -> str:
    """A one-screen text summary of a hand-eye calibration."""
    rep = res.report()
    nH, nG = res.names
    H = res.T_hand_eye
    sig = rep["sigma"][nH]
    closed = ", ".join(
        f"{k} {v:.3f}" if v is not None else f"{k} failed" for k, v in res.closed_form.items()
    )
    angle = np.degrees(np.arccos(np.clip((np.trace(H[:3, :3]) - 1) / 2, -1, 1)))
    loo = rep["loo_rms_px"]
    lines = [
        f"binjax handeye: {res.mode}, {rep['n_views_used']} views, {rep['n_points_used']} points,"
        f" target {info['target']}",
        f"  closed forms, chain RMS px: {closed}",
        f"  seed {res.seed_method}; refined chain RMS {rep['chain_rms_px']:.4f} px,"
        f" leave-one-view-out {loo:.4f} px"
        if loo is not None
        else "",
        f"  {nH}: t = {np.round(1e3 * H[:3, 3], 3).tolist()} mm"
        f" (+- {np.round(sig['translation_mm'], 3).tolist()}), rotation {angle:.4f} deg"
        f" (+- {np.round(sig['rotation_deg'], 4).tolist()})",
        f"  {nG}: t = {np.round(1e3 * res.T_anchor_target[:3, 3], 3).tolist()} mm",
    ]
    for u in res.unobservable:
        lines.append(
            f"  unobservable from images and poses: {u['description']}; resolved by"
            f" {', '.join(u.get('resolved_by', [])) or 'nothing'}"
        )
    if info["failed_images"]:
        lines.append(f"  {len(info['failed_images'])} image(s) not used:")
        lines += [f"    {f['name']}: {f['reason']}" for f in info["failed_images"][:8]]
    return "\n".join(line for line in lines if line)


def add_handeye_parser(sub) -> None:
    """Add ``handeye`` to binjax's argparse subparsers."""
    h = sub.add_parser(
        "handeye", help="hand-eye calibration of a camera and a robot from images and poses"
    )
    h.add_argument("--target", required=True, help="a name from calib_targets/ or a YAML path")
    h.add_argument(
        "--images",
        required=True,
        action="append",
        help="glob pattern of the images (quote it); give it twice, camera 0 then camera 1,"
        " to fit a stereo pair's intrinsics, extrinsics and hand-eye in one chain",
    )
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
        "--image-times",
        metavar="FILE",
        help="the images' capture times ('name,t_s' lines): pair them by time with one"
        " time-stamped robot stream (--poses robot.csv --pose-format csv-xyz-qxyzw)",
    )
    h.add_argument(
        "--time-offset",
        default="0",
        metavar="S|auto",
        help="with --image-times: the cameras' clock offset (s; an image stamped t was taken"
        " at robot time t + S), or 'auto' to estimate it from the two streams (default 0)",
    )
    h.add_argument(
        "--sigma-px",
        type=float,
        default=0.3,
        help="two --images: the target corners' noise (px, 1 sigma; default 0.3)",
    )
    h.add_argument(
        "--free-intrinsics",
        action="store_true",
        help="refine the intrinsics too, with the prior from their own calibration",
    )
    h.add_argument("--out", required=True, help="output directory (must be new or empty)")
    h.add_argument("--force", action="store_true", help="replace an existing --out directory")
    h.set_defaults(func=_handeye)
