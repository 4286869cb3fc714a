"""``binjax synth bin`` and ``binjax synth conveyor``: rendered frames with full ground truth.

OUTDIR gets ``camera-0.cameramodel``, ``camera-1.cameramodel`` (the true cameras),
``truth.json`` and ``NNNN-left.png`` / ``NNNN-right.png`` per frame (with ``--depth`` also
``NNNN-depth-{left,right}.npy`` (float32, m, z along the optical axis, inf where nothing is
hit) and ``NNNN-mask-{left,right}.png`` (uint8 instance ids: k + 1 for object slot k, 0 the
bin / belt)). Everything is written to a temporary sibling directory and moved into place;
a non-empty OUTDIR is refused unless ``--force``. Same seed, same bytes.
"""

import json
import sys
from pathlib import Path

import numpy as np

from ..errors import InputError
from ._outdir import write_outdir


def _png(path: Path, img: np.ndarray) -> None:
    import cv2

    if img.ndim == 3:
        img = img[..., ::-1]  # RGB -> OpenCV's BGR
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(img))
    if not ok:
        raise InputError(f"could not encode {path.name}")
    path.write_bytes(buf.tobytes())


def _T(T) -> list:
    return np.asarray(T, dtype=float).tolist()


def _light_json(name: str) -> dict:
    from ..synth import LIGHT_PRESETS

    return {"preset": name, **{k: list(v) if isinstance(v, tuple) else v
                               for k, v in LIGHT_PRESETS[name].items()}}  # fmt: skip


def _scene_objects(scene, mats=None) -> list[dict]:
    from ..synth import top_face

    tf = np.asarray(top_face(scene))
    T = np.asarray(scene.T_base_obj)
    size = np.asarray(scene.size_m)
    out = []
    for k in np.flatnonzero(np.asarray(scene.valid)):
        o = {
            "id": int(k) + 1,
            "size_m": size[k].tolist(),
            "T_base_obj": _T(T[k]),
            "top_face": int(tf[k]),
        }
        if mats is not None:
            o["material"] = mats[k]
        out.append(o)
    return out


class _Frames:
    """Renders frame i on first use and keeps only the latest (the writers ask in order)."""

    def __init__(self, render, n, desc):
        from tqdm import tqdm

        self.render, self.i, self.frame = render, None, None
        self.bar = tqdm(total=n, desc=desc, file=sys.stderr, unit="frame", leave=False)

    def __call__(self, i):
        if self.i != i:
            self.frame, self.i = self.render(i), i
            self.bar.update(1)
        return self.frame


def _frame_files(files: dict, frames: _Frames, n: int, depth: bool) -> None:
    sides = ("left", "right")
    for i in range(n):
        for c, side in enumerate(sides):
            files[f"{i:04d}-{side}.png"] = lambda p, i=i, c=c: _png(
                p, np.asarray(frames(i).images[c])
            )
            if depth:
                files[f"{i:04d}-depth-{side}.npy"] = lambda p, i=i, c=c: np.save(
                    p, np.asarray(frames(i).depth[c], dtype=np.float32)
                )
                files[f"{i:04d}-mask-{side}.png"] = lambda p, i=i, c=c: _png(
                    p, np.asarray(frames(i).mask[c]).astype(np.uint8)
                )


def _camera_files(files: dict, rig) -> None:
    from ..io import write_cameramodel

    for k, cam in enumerate(rig.cameras):
        files[f"camera-{k}.cameramodel"] = lambda p, cam=cam, k=k: write_cameramodel(
            p, cam, note=f"binjax synth: true camera {k} of rig {rig.name}"
        )


def _check_counts(args) -> None:
    if args.n < 1:
        raise InputError(f"--n must be >= 1 (got {args.n}): the number of frames to render")
    if getattr(args, "objects", 1) < 1:
        raise InputError(f"--objects must be >= 1 (got {args.objects})")


def _write_rrd(path: str, log) -> None:
    import os
    import tempfile

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.close(fd)
    try:
        log(Path(tmp))
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _outputs(render, args, rig, what: str):
    """The frame renderer wrapped for progress, and the camera + frame files it feeds."""
    frames = _Frames(render, args.n, what)
    files: dict = {}
    _camera_files(files, rig)
    _frame_files(files, frames, args.n, args.depth)
    return files, frames


def _finish(out, files, truth, frames, args, scene_of, render, rig) -> None:
    """Write truth.json with the frames (whole, or nothing), then the optional .rrd."""
    files["truth.json"] = lambda p: p.write_text(json.dumps(truth, indent=1) + "\n")
    write_outdir(out, files, force=args.force)
    frames.bar.close()
    if args.rrd:
        from ..viz import log_frame, recording

        def log(path):
            with recording(path) as rec:
                for i in range(args.n):
                    log_frame(rec, scene_of(i), render(i), rig, time=i)

        _write_rrd(args.rrd, log)


def _truth_head(kind: str, args, rig, light) -> dict:
    """truth.json's common keys; the rig's transform under its real name (T_flange_cam0 or
    T_base_cam0, docs/conventions.md)."""
    return {
        "kind": kind,
        "seed": args.seed,
        "rig": rig.name,
        "robot": {"mount": rig.mount, f"T_{rig.mount}_cam0": _T(rig.T_mount_cam0)},
        "light": _light_json(light),
    }


def _synth_bin(args) -> int:
    import jax

    from ..synth import bin_000, bin_frames, get_light, render_stereo, topmost
    from ..synth import rig as get_rig
    from ._outdir import prepare_outdir

    _check_counts(args)
    if args.rig not in ("stereo70", "fixed800"):
        raise InputError(f"--rig {args.rig}: bins are seen by stereo70 or fixed800")
    get_light(args.light)
    out = Path(args.out)
    prepare_outdir(out, force=args.force)
    if not 0.05 <= args.scale <= 1.0:
        raise InputError(f"--scale {args.scale}: the image scale must lie in [0.05, 1]")
    pile = {}
    if args.block_size is not None:
        if min(args.block_size) <= 0:
            raise InputError(f"--block-size {args.block_size}: side lengths must be > 0 mm")
        pile["block_size_m"] = tuple((1e-3 * v, 1e-3 * v) for v in args.block_size)
    rig = get_rig(args.rig)
    if args.scale != 1.0:
        from ..synth import scale_rig

        rig = scale_rig(rig, args.scale)
    key = jax.random.key(args.seed)
    frames_in = bin_frames(
        key, rig, n_frames=args.n, n_objects=args.objects, height_m=args.height, **pile
    )

    def render(i):
        scene, T, kn = frames_in[i]
        return render_stereo(kn, scene, rig, T_base_mount=T, light=args.light,
                             noise=not args.no_noise, blur_px=args.blur)  # fmt: skip

    files, frames = _outputs(render, args, rig, "binjax synth bin")
    b = bin_000()
    truth = {
        **_truth_head("bin", args, rig, args.light),
        "bin": {
            "T_base_bin": _T(b.T),
            "inner_m": list(b.inner_m),
            "effective_m": list(b.effective_m),
        },
        "ids": "mask value k + 1 = object slot k; 0 = bin, rim, table",
        "face_codes": "0..5 = +x -x +y -y +z -z of the object frame",
        "frames": [],
    }
    from ..synth import camera_poses

    for i, (scene, T, _) in enumerate(frames_in):
        truth["frames"].append(
            {
                "index": i,
                "left": f"{i:04d}-left.png",
                "right": f"{i:04d}-right.png",
                "T_base_flange" if rig.mount == "flange" else "T_base_mount": _T(T),
                "T_base_cam": [_T(Tc) for Tc in np.asarray(camera_poses(rig, T))],
                "topmost": int(topmost(scene)) + 1,
                "objects": _scene_objects(scene),
            }
        )
    _finish(out, files, truth, frames, args, lambda i: frames_in[i][0], render, rig)
    print(f"binjax synth bin: {args.n} frames of {args.objects} objects, rig {rig.name}")
    print(f"  wrote {out}/")
    return 0


def _synth_conveyor(args) -> int:
    import jax

    from ..synth import belt_003, camera_poses, conveyor_run, frame_scene, get_light, render_stereo
    from ..synth import rig as get_rig
    from ._outdir import prepare_outdir

    _check_counts(args)
    if not 0 <= args.reference < args.n:
        raise InputError(f"--reference must be in [0, --n); got {args.reference}")
    light = "conveyor" if args.light is None else args.light
    get_light(light)
    out = Path(args.out)
    prepare_outdir(out, force=args.force)
    rig = get_rig("conveyor")
    key = jax.random.key(args.seed)
    k_run, k_noise = jax.random.split(key)
    run = conveyor_run(k_run, n_frames=args.n, n_reference=args.reference)
    T_mount = np.eye(4)

    def render(i):
        return render_stereo(jax.random.fold_in(k_noise, i), frame_scene(run, i), rig,
                             light=light, noise=not args.no_noise, blur_px=args.blur)  # fmt: skip

    files, frames = _outputs(render, args, rig, "binjax synth conveyor")
    b = belt_003()
    truth = {
        **_truth_head("conveyor", args, rig, light),
        "belt": {"T_base_belt": _T(b.T), "size_m": list(b.inner_m[:2]), "direction": "+x"},
        "ids": "mask value k + 1 = sheet slot k; 0 = belt",
        "frames": [],
    }
    T_cams = [_T(Tc) for Tc in np.asarray(camera_poses(rig, T_mount))]
    for i in range(args.n):
        truth["frames"].append(
            {
                "index": i,
                "t_s": float(run.t_s[i]),
                "reference": bool(run.reference[i]),
                "left": f"{i:04d}-left.png",
                "right": f"{i:04d}-right.png",
                "T_base_cam": T_cams,
                "objects": _scene_objects(frame_scene(run, i), run.materials),
            }
        )
    _finish(out, files, truth, frames, args, lambda i: frame_scene(run, i), render, rig)
    print(f"binjax synth conveyor: {args.n} frames ({args.reference} empty-belt references)")
    print(f"  wrote {out}/")
    return 0


def _height(text: str) -> float:
    """argparse type: a finite camera height in (0, 5] m."""
    import argparse
    import math

    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected metres, got {text!r}") from None
    if not (math.isfinite(v) and 0 < v <= 5):
        raise argparse.ArgumentTypeError(f"the height must be in (0, 5] m, got {text}")
    return v


def add_synth_bin_parsers(synth_subparsers) -> None:
    """Add the ``bin`` and ``conveyor`` subcommands to ``binjax synth``'s subparsers."""
    from ..synth import LIGHT_PRESETS

    def common(p, n):
        p.add_argument("--n", type=int, default=n, help=f"number of frames (default {n})")
        p.add_argument("--seed", type=int, default=0, help="PRNG seed (same seed, same bytes)")
        p.add_argument("--out", required=True, help="output directory (must be new or empty)")
        p.add_argument("--force", action="store_true", help="replace an existing --out")
        p.add_argument("--depth", action="store_true", help="also write depth maps and masks")
        p.add_argument("--rrd", metavar="FILE", help="also write a rerun recording")
        p.add_argument("--no-noise", action="store_true", help="no sensor noise")
        p.add_argument("--blur", type=float, default=0.0, metavar="PX", help="blur sigma (px)")

    b = synth_subparsers.add_parser("bin", help="random piles of blocks in a bin (000 / 001)")
    b.add_argument("--objects", type=int, default=6, help="blocks per pile")
    common(b, 53)
    b.add_argument("--rig", default="stereo70", help="stereo70 (eye-in-hand) or fixed800")
    b.add_argument("--light", default="default", choices=sorted(LIGHT_PRESETS))
    b.add_argument(
        "--height", type=_height, default=0.45, metavar="M",
        help="camera 0 above the bin floor (m), eye-in-hand",
    )  # fmt: skip
    b.add_argument(
        "--scale", type=float, default=1.0,
        help="image size relative to the rig's 640x480 (e.g. 0.4: 256x192), cameras scaled too",
    )  # fmt: skip
    b.add_argument(
        "--block-size", type=float, nargs=3, metavar=("L", "W", "T"),
        help="identical blocks of these sides (mm); default: random 40-70 x 40-70 x 20-40 mm",
    )  # fmt: skip
    b.set_defaults(func=_synth_bin)

    c = synth_subparsers.add_parser("conveyor", help="sheets on a moving belt (003)")
    common(c, 50)
    c.add_argument("--reference", type=int, default=3, help="empty-belt frames first")
    c.add_argument("--light", default=None, choices=sorted(LIGHT_PRESETS))
    c.set_defaults(func=_synth_conveyor)
