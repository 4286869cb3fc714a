"""``binjax stereo``: match a stereo pair (paper 002: masked SIFT, or dense SGBM), in 3-D.

    binjax stereo --left L --right R (--rig CALIB_DIR | --middlebury CALIB_TXT)
        [--mask MASK.png] [--mask-right MASK.png] [--method sift|sgbm] --out DIR [--force]

``--rig`` takes ``binjax calibrate``'s output folder (``camera-0.cameramodel``,
``camera-1.cameramodel``): both images (and masks, nearest-neighbour) are rectified with
``binjax.stereo.rectify`` / ``rectification_maps`` and ``cv2.remap``. ``--middlebury``
reads Middlebury 2014's ``calib.txt`` (``cam0``, ``cam1``, ``doffs``, ``baseline`` in mm,
``width``, ``height``): that pair is already rectified. Masks are in the original (not
rectified) image's pixels.

DIR gets ``matches.csv`` (``x_left,y_left,x_right,y_right,disparity,x,y,z``: pixels in the
rectified images, pixel (0, 0) the centre of the top-left pixel; ``disparity = x_left -
x_right`` in those images, Middlebury's ``doffs`` not added; ``x y z`` metres in the
rectified left camera's frame, ``z = f b / (disparity + doffs)``, paper 002's Eq. 1) and
``report.json`` (``n_matches``; ``time_s``: rectification + matching + triangulation,
without start-up: imports, file reading, building the rectification maps, compiling (or
loading) the jitted steps, which run once on dummy data first; settings and counts).
Bad input prints one ``binjax: error:`` line and writes nothing.
"""

import argparse
import functools
import json
import time
from pathlib import Path

import numpy as np

from ..errors import InputError

HEADER = "x_left,y_left,x_right,y_right,disparity,x,y,z"


def _read_image(path: str, what: str) -> np.ndarray:
    import cv2

    p = Path(path)
    if not p.is_file():
        raise InputError(f"{what} {path}: no such file")
    img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"{what} {path}: not an image OpenCV can read")
    return img


def _rig(args, left, right, masks):
    """Rectify with a calibrated rig; returns (images, masks, geometry, map-building time)."""
    import cv2

    from ..io import read_cameramodel
    from ..stereo import rectification_maps, rectify

    d = Path(args.rig)
    paths = [d / f"camera-{k}.cameramodel" for k in (0, 1)]
    if not d.is_dir() or not all(p.is_file() for p in paths):
        raise InputError(
            f"--rig {args.rig}: needs camera-0.cameramodel and camera-1.cameramodel"
            " (binjax calibrate's output folder)"
        )
    cam0, cam1 = (read_cameramodel(p) for p in paths)
    size = (left.shape[1], left.shape[0])
    for k, cam in enumerate((cam0, cam1)):
        if tuple(int(v) for v in cam.imagersize) != size:
            raise InputError(
                f"--rig {args.rig}: camera {k} is {tuple(cam.imagersize)} px but the images"
                f" are {size}"
            )
    import jax

    t0 = time.perf_counter()
    rect = jax.jit(rectify)(cam0, cam1)
    if bool(rect.vertical) or float(rect.baseline_m) <= 0:
        raise InputError(
            f"--rig {args.rig}: binjax stereo needs camera 1 to the right of camera 0 (a"
            " horizontal rig, d = x_left - x_right > 0)"
        )
    maps = jax.jit(rectification_maps)(cam0, cam1, rect)
    maps = [tuple(np.asarray(m) for m in mk) for mk in maps]
    t_maps = time.perf_counter() - t0
    t0 = time.perf_counter()
    imgs = [
        cv2.remap(im, *mp, cv2.INTER_LINEAR) for im, mp in zip((left, right), maps, strict=True)
    ]
    masks = [
        None if m is None else cv2.remap(m, *mp, cv2.INTER_NEAREST)
        for m, mp in zip(masks, maps, strict=True)
    ]
    t_remap = time.perf_counter() - t0
    i0, i1 = np.asarray(rect.camera0.intrinsics), np.asarray(rect.camera1.intrinsics)
    geo = {
        "source": "rig",
        "f_px": float(i0[0]),
        "c_left": [float(i0[2]), float(i0[3])],
        "c_right": [float(i1[2]), float(i1[3])],
        "doffs_px": float(i1[2] - i0[2]),
        "baseline_m": float(rect.baseline_m),
    }
    return imgs, masks, geo, t_maps, t_remap


_CHUNK = 256


@functools.cache
def _triangulate_fn():
    import jax

    from ..stereo import triangulate_rectified

    return jax.jit(jax.vmap(triangulate_rectified, in_axes=(0, 0, None, None, None, None)))


def _triangulate(q_left, q_right, geo):
    """Eq. 1 (``triangulate_rectified``) over N matches, in jitted chunks of 256 (one shape)."""
    import jax.numpy as jnp

    f, b = np.float64(geo["f_px"]), np.float64(geo["baseline_m"])
    cl, cr = np.asarray(geo["c_left"]), np.asarray(geo["c_right"])
    fn = _triangulate_fn()
    n = len(q_left)
    m = _CHUNK * max(1, -(-n // _CHUNK))
    ql, qr = np.zeros((m, 2)), np.ones((m, 2))
    ql[:n], qr[:n] = q_left, q_right
    p, ok = [], []
    for i in range(0, m, _CHUNK):
        r = fn(jnp.asarray(ql[i : i + _CHUNK]), jnp.asarray(qr[i : i + _CHUNK]), f, b, cl, cr)
        p.append(np.asarray(r.p_rect0))
        ok.append(np.asarray(r.ok))
    return np.concatenate(p)[:n], np.concatenate(ok)[:n]


def _warm_up(shape, geo, method) -> float:
    """Compile (or load from the persistent cache) the jitted steps: start-up, not timed."""
    from ..stereo import refine_disparities

    t0 = time.perf_counter()
    z = np.zeros(shape, np.uint8)
    if method == "sift":
        refine_disparities(z, z, np.zeros((1, 2)), np.zeros((1, 2)))
    _triangulate(np.zeros((1, 2)), np.ones((1, 2)), geo)
    return time.perf_counter() - t0


def _stereo(args) -> int:
    import cv2

    from ..stereo import match_sgbm, match_sift
    from ._outdir import prepare_outdir, write_outdir

    out = Path(args.out)
    inputs = [args.left, args.right, args.mask, args.mask_right, args.rig, args.middlebury]
    prepare_outdir(out, force=args.force, inputs=inputs)
    left = _read_image(args.left, "--left")
    right = _read_image(args.right, "--right")
    if left.shape != right.shape:
        raise InputError(
            f"--left is {left.shape[1]}x{left.shape[0]} px but --right is"
            f" {right.shape[1]}x{right.shape[0]}: a stereo pair has one image size"
        )
    masks = []
    for opt, path in (("--mask", args.mask), ("--mask-right", args.mask_right)):
        m = None if path is None else _read_image(path, opt)
        if m is not None and m.shape != left.shape:
            raise InputError(f"{opt} {path}: {m.shape[::-1]} px, the images are {left.shape[::-1]}")
        masks.append(m)
    t_maps = 0.0
    if args.middlebury is not None:
        from ..io import read_middlebury_calib

        geo = {"source": "middlebury", **read_middlebury_calib(args.middlebury)}
        size = tuple(geo.pop("size"))
        if size != (left.shape[1], left.shape[0]):
            raise InputError(
                f"--middlebury {args.middlebury}: calib.txt says {size[0]}x{size[1]} px, the"
                f" images are {left.shape[1]}x{left.shape[0]}"
            )
        imgs, t_remap = (left, right), 0.0
    else:
        imgs, masks, geo, t_maps, t_remap = _rig(args, left, right, masks)
    t_warm = _warm_up(imgs[0].shape, geo, args.method)
    settings = {"method": args.method}
    t0 = time.perf_counter()
    if args.method == "sift":
        settings |= {
            "ratio": args.ratio,
            "scale_rule": args.scale_rule,
            "band_px": args.band,
            "max_per_region": args.max_per_region or None,
            "search": args.search,
        }
        kw = {k: v for k, v in settings.items() if k != "method"}
        m = match_sift(*imgs, mask_left=masks[0], mask_right=masks[1], **kw)
    else:
        nd = args.num_disparities or geo.get("ndisp") or 64
        settings |= {"num_disparities": int(nd), "block_size": args.block_size}
        m = match_sgbm(*imgs, mask=masks[0], num_disparities=nd, block_size=args.block_size)
    t_match = time.perf_counter() - t0
    t0 = time.perf_counter()
    p, ok = _triangulate(m.q_left, m.q_right, geo)
    t_tri = time.perf_counter() - t0
    rows = np.column_stack([m.q_left, m.q_right, m.disparity, p])[ok]
    geo.pop("ndisp", None)
    report = {
        "n_matches": int(len(rows)),
        "time_s": t_remap + t_match + t_tri,
        "timings_s": {
            "rectify_remap": t_remap,
            "match": t_match,
            "triangulate": t_tri,
            "not in time_s: rectification_maps": t_maps,
            "not in time_s: jit warm-up": t_warm,
        },
        "settings": settings,
        "counts": {**m.counts, "triangulation_rejected": int((~ok).sum())},
        "geometry": geo,
        "z_median_m": float(np.median(rows[:, 7])) if len(rows) else None,
        "inputs": {"left": args.left, "right": args.right, "mask": args.mask},
        "opencv": cv2.__version__,
    }

    def write_csv(path):
        np.savetxt(
            path, rows, fmt="%.4f,%.4f,%.4f,%.4f,%.4f,%.6f,%.6f,%.6f", header=HEADER, comments=""
        )

    files = {
        "matches.csv": write_csv,
        "report.json": lambda path: path.write_text(json.dumps(report, indent=2) + "\n"),
    }
    write_outdir(out, files, force=args.force, inputs=inputs)
    print(
        f"binjax stereo: {report['n_matches']} matches ({args.method}), median z"
        f" {report['z_median_m'] or 0:.3f} m, {1e3 * report['time_s']:.0f} ms\n  wrote {out}/"
    )
    return 0


def _nonneg_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected >= 0, got {v}")
    return v


def add_stereo_parser(sub) -> None:
    """Add ``stereo`` to binjax's argparse subparsers."""
    s = sub.add_parser(
        "stereo", help="match a stereo pair (masked SIFT or SGBM, paper 002) and triangulate"
    )
    s.add_argument("--left", required=True, help="left image (camera 0)")
    s.add_argument("--right", required=True, help="right image (camera 1)")
    g = s.add_mutually_exclusive_group(required=True)
    g.add_argument("--rig", help="binjax calibrate's output folder (camera-0/1.cameramodel)")
    g.add_argument("--middlebury", help="Middlebury 2014 calib.txt (pair already rectified)")
    s.add_argument("--mask", help="left mask image, non-zero inside candidate regions")
    s.add_argument("--mask-right", help="right mask image (default: the whole right image)")
    s.add_argument("--method", choices=("sift", "sgbm"), default="sift")
    s.add_argument("--ratio", type=float, default=0.8, help="Lowe's ratio (sift)")
    s.add_argument("--scale-rule", choices=("layer", "scale", "octave", "none"), default="layer")
    s.add_argument("--band", type=float, default=1.0, help="epipolar band |y_l - y_r| (px)")
    s.add_argument("--search", choices=("global", "band"), default="global")
    s.add_argument(
        "--max-per-region", type=_nonneg_int, default=100, help="keypoints per mask region (0: all)"
    )
    s.add_argument("--num-disparities", type=_nonneg_int, default=0, help="sgbm (0: auto)")
    s.add_argument("--block-size", type=int, default=5, help="sgbm block (odd, px)")
    s.add_argument("--out", required=True, help="output directory (must be new or empty)")
    s.add_argument("--force", action="store_true", help="replace an existing --out directory")
    s.set_defaults(func=_stereo)
