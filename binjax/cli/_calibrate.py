"""``binjax calibrate`` and ``binjax target``: a rig from target images; printable targets."""

import json
import sys
from pathlib import Path

import numpy as np

from ._outdir import prepare_outdir, write_outdir


def _calibrate(args) -> int:
    from ..calib import calibrate_images
    from ..camera import check_lensmodel
    from ..targets import load_target

    lensmodel = check_lensmodel(args.model)
    target = load_target(args.target)
    out = Path(args.out)
    prepare_outdir(out, force=args.force, inputs=[args.images])
    cal, failed = calibrate_images(target, args.images, lensmodel=lensmodel)
    for f in failed:
        print(f"binjax: warning: {f['name']}: {f['reason']}", file=sys.stderr)
    write_outdir(
        out, calibration_files(cal, failed, target), force=args.force, inputs=[args.images]
    )
    print(summary(cal, failed))
    print(f"  wrote {out}/")
    return 0


def calibration_files(cal, failed: list[dict], target) -> dict:
    """The OUTDIR contents of ``binjax calibrate``, as name -> writer(path)."""
    from ..io import write_cameramodel, write_opencv_yaml

    report = cal.report()
    report["target"] = target.name
    report["failed_images"] = failed
    files = {}
    mrcal_ok = cal.lensmodel not in ("fisheye", "opencv14")
    if mrcal_ok:
        for k, cam in enumerate(cal.cameras):
            files[f"camera-{k}.cameramodel"] = lambda p, cam=cam, k=k: write_cameramodel(
                p, cam, note=f"binjax calibrate: camera {k}, rms {cal.rms_px(k):.4f} px (OpenCV)"
            )
    else:
        report["note"] = f"mrcal cannot carry {cal.lensmodel}: see opencv.yml"
    files["opencv.yml"] = lambda p: write_opencv_yaml(p, cal.cameras)
    files["report.json"] = lambda p: p.write_text(json.dumps(report, indent=2) + "\n")
    return files


def summary(cal, failed: list[dict]) -> str:
    """A one-screen text summary of a calibration."""
    rep = cal.report()
    lines = [
        f"binjax calibrate: {len(cal.cameras)} camera(s), model {cal.lensmodel},"
        f" {rep['n_views_used']} views, {rep['n_points_used']} points",
        f"  RMS {rep['rms_px']:.4f} px (OpenCV convention), per camera "
        + ", ".join(f"{r:.4f}" for r in rep["rms_px_per_camera"]),
        f"  outliers dropped: {rep['outliers']['count']};  LM steps {rep['solver']['steps']},"
        f" converged {rep['solver']['converged']}",
    ]
    sig = cal.intrinsics_sigma()
    for k, cam in enumerate(cal.cameras):
        fx, fy, cx, cy = np.asarray(cam.intrinsics[:4])
        s = sig[k]
        lines.append(
            f"  camera {k}: fx {fx:.2f}+-{s[0]:.2f}  fy {fy:.2f}+-{s[1]:.2f}"
            f"  cx {cx:.2f}+-{s[2]:.2f}  cy {cy:.2f}+-{s[3]:.2f}"
        )
    if "baseline_m" in rep:
        lines.append(f"  baseline {1000 * rep['baseline_m']:.2f} mm")
    worst = sorted(rep["per_view"], key=lambda v: -v["rms_px"])[:3]
    lines.append("  worst views: " + ", ".join(f"{v['name']} {v['rms_px']:.3f}" for v in worst))
    if failed:
        lines.append(f"  {len(failed)} image(s) not used:")
        lines += [f"    {f['name']}: {f['reason']}" for f in failed[:8]]
    return "\n".join(lines)


def _target_render(args) -> int:
    from ..targets import load_target, render_target

    render_target(load_target(args.name), args.out, dpi=args.dpi)
    print(f"wrote {args.out}")
    return 0


def _target_list(args) -> int:
    from ..targets import list_targets, load_target

    for name in list_targets():
        t = load_target(name)
        print(f"{name:32s} {t.kind:20s} {t.cols}x{t.rows}, {1000 * t.spacing_m:g} mm")
    return 0


def add_calibrate_parsers(sub) -> None:
    """Add ``calibrate`` and ``target`` to binjax's argparse subparsers."""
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

    t = sub.add_parser("target", help="calibration targets")
    tsub = t.add_subparsers(dest="target_command", required=True)
    r = tsub.add_parser("render", help="write a printable target at exact scale")
    r.add_argument("name", help="a name from calib_targets/ or a YAML path")
    r.add_argument("--dpi", type=int, default=300)
    r.add_argument("--out", required=True, help="FILE.png, FILE.svg or FILE.pdf")
    r.set_defaults(func=_target_render)
    ls = tsub.add_parser("list", help="list the shipped targets")
    ls.set_defaults(func=_target_list)
