"""Hand-eye calibration from files: images + robot pose files -> ``HandEyeResult``.

Views pair an image with a robot pose by the number in both file names
(``franka_image-3.png`` <-> ``franka_pose_rPe_3.yaml``), or by order when every pose is in one
file; or, for a time-stamped robot stream (``csv-xyz-qxyzw``) and time-stamped images
(``read_image_times``), by time: the stream is interpolated (SLERP) at each image's time plus
the cameras' clock offset, given or estimated from the two streams' motion
(``estimate_time_offset``).
"""

import dataclasses
import glob
import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..targets import Target
from ._handeye import calibrate_handeye
from ._handeye_frames import MIN_HANDEYE_VIEWS
from ._handeye_options import HandeyeOptions
from ._handeye_result import HandEyeResult
from ._handeye_seed import _pnp
from ._time_offset import estimate_time_offset, interpolate_poses

_LAST_INT = re.compile(r"(\d+)(?!.*\d)")
#: ``--time-offset auto``: the fewest located views (10 relative-motion windows of 2.5 image
#: intervals each, as ``estimate_time_offset`` needs)
MIN_AUTO_OFFSET_VIEWS = 26


def _number(path: Path) -> int | None:
    m = _LAST_INT.search(path.stem)
    return int(m.group(1)) if m else None


def pair_images_poses(
    images: list[Path], numbers: list[int | None], T_base_flange: np.ndarray
) -> tuple[list[Path], np.ndarray, list[str]]:
    """Pair images with robot poses: by the number in the file names, or by order.

    Args:
        images: image files (sorted); numbers: per pose, the number in its file's name, or
            None for every pose of a single multi-pose file; T_base_flange: (N, 4, 4).

    Returns:
        (images, T_base_flange, pose labels) of the paired views, in image-number order.

    Raises:
        InputError: counts or numbers that do not match (every unmatched file is named).
    """
    T_base_flange = np.asarray(T_base_flange, dtype=np.float64)
    if all(n is None for n in numbers):  # one file, poses in image order
        if len(numbers) != len(images):
            raise InputError(
                f"{len(numbers)} poses in the pose file but {len(images)} images: the pose"
                " file must hold one pose per image, in the images' (sorted) order"
            )
        return list(images), T_base_flange, [f"pose line {i + 1}" for i in range(len(images))]
    if any(n is None for n in numbers):
        raise InputError("some pose file names carry no number; name them like pose_3.yaml")
    img_num = {}
    for p in images:
        n = _number(p)
        if n is None:
            raise InputError(f"image {p.name} has no number in its name to pair it with a pose")
        if n in img_num:
            raise InputError(f"images {img_num[n].name} and {p.name} carry the same number {n}")
        img_num[n] = p
    pose_num = {n: i for i, n in enumerate(numbers)}
    if len(pose_num) != len(numbers):
        raise InputError("two pose files carry the same number; one pose per view")
    only_img = sorted(set(img_num) - set(pose_num))
    only_pose = sorted(set(pose_num) - set(img_num))
    if only_img or only_pose:
        raise InputError(
            f"{len(numbers)} pose files do not match {len(images)} images: images without a"
            f" pose: {[img_num[n].name for n in only_img]}; pose numbers without an image:"
            f" {only_pose}. Give one pose file per image, numbered alike"
        )
    common = sorted(img_num)
    idx = [pose_num[n] for n in common]
    return [img_num[n] for n in common], T_base_flange[idx], [f"pose {n}" for n in common]


def read_image_times(path: str | Path) -> dict[str, float]:
    """Read an image time-stamp file: ``name,t`` per line (the image file's name, its capture
    time in s on the camera's clock); ``#`` lines, blank lines and a header line are skipped.

    Raises:
        InputError: a missing file, a line without two fields, a time that is not a number,
            a name given twice (named with its line).
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"--image-times {p}: no such file (lines 'name,t_s')")
    out: dict[str, float] = {}
    for n, line in enumerate(p.read_text().splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = [x.strip() for x in line.split(",")]
        if len(parts) != 2:
            raise InputError(f"{p}:{n}: expected 'name,t_s', got {line!r}")
        try:
            t = float(parts[1])
        except ValueError:
            if not out:  # a header line
                continue
            raise InputError(f"{p}:{n}: the time {parts[1]!r} is not a number (s)") from None
        if parts[0] in out:
            raise InputError(f"{p}:{n}: image {parts[0]} has two time stamps")
        out[parts[0]] = t
    if not out:
        raise InputError(f"--image-times {p} holds no time stamps")
    return out


def _read_intrinsics(path: str):
    from ..io import read_cameramodel, read_opencv_yaml, read_visp_camera

    p = Path(path)
    if p.suffix.lower() == ".xml" and p.is_file() and "<opencv_storage>" not in p.read_text():
        return read_visp_camera(p)
    if p.suffix.lower() in (".yml", ".yaml", ".xml"):
        cams = read_opencv_yaml(p)
        if len(cams) != 1:
            raise InputError(f"--intrinsics {p} holds {len(cams)} cameras; give one camera's file")
        return cams[0]
    return read_cameramodel(p)


def handeye_images(
    target: Target,
    images: str,
    poses: str,
    *,
    pose_format: str,
    mode: str,
    intrinsics: str | None = None,
    target_height_m: float | None = None,
    touch_off: tuple | None = None,
    free_intrinsics: bool = False,
    pose_sigma: tuple[float, float] | None = None,
    image_times: str | None = None,
    time_offset_s: float | str = 0.0,
    progress: bool = True,
    options: HandeyeOptions = HandeyeOptions(),  # noqa: B008 (frozen: safe to share)
) -> tuple[HandEyeResult, dict]:
    """Detect ``target`` in the images, read the poses, calibrate the hand-eye transform.

    Args:
        target: the calibration target; images: glob pattern of the images; poses: glob
            pattern of the pose files (or one file); pose_format: ``binjax.io.POSE_FORMATS``.
        mode: ``"eye-in-hand"`` or ``"eye-to-hand"``.
        intrinsics: a ``.cameramodel`` (or OpenCV YAML) of the camera; None: calibrate it
            (opencv5) from the same images first.
        target_height_m, touch_off: as ``calibrate_handeye``.
        free_intrinsics: refine the intrinsics with the prior from their own calibration
            (only when they are calibrated here, where their covariance is known).
        pose_sigma: the robot's pose accuracy (``HandeyeOptions.pose_sigma``); when given it
            replaces ``options.pose_sigma``.
        image_times: a ``name,t`` file (``read_image_times``): pair the images with a
            time-stamped robot stream (``poses`` one ``csv-xyz-qxyzw`` file) by time.
        time_offset_s: with ``image_times``, the cameras' clock offset (an image stamped t
            was taken when the robot's clock read t + offset), or ``"auto"`` to estimate it
            from the robot stream and the cameras' own target poses (``estimate_time_offset``:
            it needs a stream whose rotation speed varies).
        options: the other tuning knobs of ``calibrate_handeye``.

    Returns:
        (result, info): info carries the pairing, the failed images and the intrinsics'
        origin for the report.
    """
    from ..calib import calibrate
    from ..detect import detect_images
    from ..io import read_robot_poses

    image_files = sorted(Path(p) for p in glob.glob(images))
    if not image_files:
        raise InputError(f"no images match {images!r}; check the path and the quoting")
    pose_files = sorted(Path(p) for p in glob.glob(poses))
    if not pose_files:
        raise InputError(f"no pose files match {poses!r}; check the path and the quoting")
    stream = None
    if image_times is not None:
        if pose_format != "csv-xyz-qxyzw" or len(pose_files) != 1:
            raise InputError(
                "--image-times pairs images with a time-stamped robot stream: give --poses ONE"
                " csv file (t, x, y, z, qx, qy, qz, qw) and --pose-format csv-xyz-qxyzw"
            )
        from ..io import read_pose_csv

        stream = read_pose_csv(pose_files[0])
        times = read_image_times(image_times)
        missing = [p.name for p in image_files if p.name not in times]
        if missing:
            raise InputError(f"--image-times {image_times} has no time for {missing[:5]}")
        order = np.argsort([times[p.name] for p in image_files], kind="stable")
        image_files = [image_files[i] for i in order]
        t_img = np.array([times[p.name] for p in image_files])
        T = np.full((len(image_files), 4, 4), np.nan)  # interpolated once the offset is known
        pose_labels = [f"t = {t:.6f} s" for t in t_img]
    else:
        numbers, T = read_robot_poses(
            pose_files if len(pose_files) > 1 else pose_files[0], fmt=pose_format
        )
        image_files, T, pose_labels = pair_images_poses(image_files, numbers, T)
    if len(image_files) < MIN_HANDEYE_VIEWS:
        raise InputError(
            f"only {len(image_files)} views (image + robot pose); hand-eye calibration needs"
            f" at least {MIN_HANDEYE_VIEWS}, from rotations about different axes"
        )
    if free_intrinsics and intrinsics is not None:
        raise InputError(
            "--free-intrinsics needs the intrinsics' covariance, known only when binjax"
            " calibrates them from these images: drop --intrinsics or --free-intrinsics"
        )
    if target.kind == "circle_cube":
        raise InputError("hand-eye calibration from circle_cube images is not supported yet")
    detections = detect_images(image_files, target, progress=progress)
    failed = [
        {"name": str(p), "reason": d.reason}
        for p, d in zip(image_files, detections, strict=True)
        if not d.ok
    ]
    sizes = {d.imagersize for d in detections if d.imagersize != (0, 0)}
    if len(sizes) > 1:
        raise InputError(f"the images differ in size: {sorted(sizes)}; one camera, one size")
    n_points = len(target.points)
    q = np.zeros((len(image_files), n_points, 2))
    seen = np.zeros((len(image_files), n_points))
    for v, d in enumerate(detections):
        if d.ok:
            q[v, d.ids] = d.q
            seen[v, d.ids] = 1.0
    ok = seen.sum(axis=1) > 0
    if ok.sum() < MIN_HANDEYE_VIEWS:
        reasons = "; ".join(f"{f['name']}: {f['reason']}" for f in failed[:6])
        raise InputError(
            f"the target was found in only {int(ok.sum())} images (need {MIN_HANDEYE_VIEWS}):"
            f" {reasons}"
        )
    imagersize = sizes.pop()
    names = [p.name for p in image_files]
    cov = None
    if intrinsics is not None:
        cam = _read_intrinsics(intrinsics)
        if tuple(cam.imagersize) != tuple(imagersize):
            raise InputError(
                f"--intrinsics {intrinsics} is for {cam.imagersize[0]}x{cam.imagersize[1]}"
                f" images but the images are {imagersize[0]}x{imagersize[1]}"
            )
        origin = {"file": str(intrinsics)}
    else:
        if target.kind == "apriltag":
            raise InputError(
                f"{target.name} gives only 4 points per image, too few to calibrate the"
                " camera from the same images: pass --intrinsics camera-0.cameramodel"
            )
        cal = calibrate(
            q[None], seen[None], target.points, lensmodel="opencv5",
            imagersizes=[imagersize], view_names=names,
        )  # fmt: skip
        cam = cal.cameras[0]
        n = len(np.asarray(cam.intrinsics))
        cov = cal.covariance[:n, :n] if free_intrinsics else None
        origin = {
            "calibrated_from_the_same_images": True,
            "lensmodel": "opencv5",
            "rms_px": cal.rms_px(),
            "intrinsics_sigma": cal.intrinsics_sigma()[0].tolist(),
        }
    timing = None
    if stream is not None:
        offset = time_offset_s
        timing = {"image_times": str(image_times), "time_offset_estimated": offset == "auto"}
        if offset == "auto":
            ok = seen.sum(axis=1) >= 6
            if ok.sum() < MIN_AUTO_OFFSET_VIEWS:
                raise InputError(
                    f"--time-offset auto matches the two streams' rotation speed over time and"
                    f" needs a dense image stream (at least {MIN_AUTO_OFFSET_VIEWS} images with"
                    f" the target, evenly spaced, e.g. video frames); {int(ok.sum())} are too"
                    " few: give the offset in seconds (--time-offset S)"
                )
            T_ct = _pnp(q[ok], seen[ok], np.asarray(target.points), cam.intrinsics, cam.lensmodel)
            offset, toi = estimate_time_offset(
                stream[0], stream[1], t_img[ok], T_ct,
                window_s=max(0.5, 2.5 * float(np.median(np.diff(t_img[ok])))),
            )  # fmt: skip
            timing["time_offset_info"] = {
                k: float(getattr(toi, k)) for k in ("offset_correlation_s", "correlation",
                                                    "residual_rms_rad", "n_pairs", "n_inliers",
                                                    "window_s")
            }  # fmt: skip
        elif not isinstance(offset, int | float) or not np.isfinite(offset):
            raise InputError(f"--time-offset must be seconds or 'auto', got {offset!r}")
        timing["time_offset_s"] = float(offset)
        t_q = t_img + float(offset)
        t0, t1 = float(stream[0][0]), float(stream[0][-1])
        out = (t_q < t0 - 1e-6) | (t_q > t1 + 1e-6)  # a microsecond past the ends: rounding
        if out.any():
            k = int(np.flatnonzero(out)[0])
            raise InputError(
                f"image {image_files[k].name} was taken at robot time {t_q[k]:.6f} s (its stamp"
                f" {t_img[k]:.6f} s + offset {float(offset):.6f} s), outside the robot stream's"
                f" [{t0:.6f}, {t1:.6f}] s: record the stream over every image, or check"
                " --time-offset"
            )
        T = interpolate_poses(np.clip(t_q, t0, t1), stream[0], stream[1], outside="raise")
    if pose_sigma is not None:
        options = dataclasses.replace(options, pose_sigma=pose_sigma)
    res = calibrate_handeye(
        q,
        seen,
        target.points,
        T,
        mode=mode,
        intrinsics=np.asarray(cam.intrinsics),
        lensmodel=cam.lensmodel,
        imagersize=imagersize,
        intrinsics_covariance=cov,
        target_height_m=target_height_m,
        touch_off=touch_off,
        view_names=names,
        options=options,
    )
    info = {
        "target": target.name,
        "images": images,
        "poses": poses,
        "pose_format": pose_format,
        "pairs": [
            {"image": p.name, "pose": label}
            for p, label in zip(image_files, pose_labels, strict=True)
        ],
        "failed_images": failed,
        "intrinsics_source": origin,
    }
    if timing is not None:
        info["timing"] = timing
    return res, info
