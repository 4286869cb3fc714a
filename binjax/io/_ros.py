"""ROS ``camera_info`` YAML (the ``camera_calibration_parsers`` format), via pyyaml."""

import os

import numpy as np
import yaml

from ..camera import CameraModel, LensModelError
from ..errors import InputError
from ._common import (
    atomic_write_text,
    camera_arrays,
    camera_from_parts,
    check_imagersize,
    fit_distortion,
    read_text,
    readable_path,
)

# binjax lens model -> (ROS distortion_model, number of coefficients written)
_TO_ROS = {
    "pinhole": ("plumb_bob", 5),
    "opencv4": ("plumb_bob", 5),
    "opencv5": ("plumb_bob", 5),
    "opencv8": ("rational_polynomial", 8),
    "fisheye": ("equidistant", 4),
}
# ROS distortion_model -> {coefficient count: binjax lens model}
_FROM_ROS = {
    "plumb_bob": {0: "pinhole", 4: "opencv4", 5: "opencv5"},
    "rational_polynomial": {8: "opencv8", 12: "opencv12", 14: "opencv14"},
    "equidistant": {4: "fisheye"},
    "fisheye": {4: "fisheye"},
}


def _matrix(rows: int, cols: int, values) -> dict:
    return {"rows": rows, "cols": cols, "data": [float(v) for v in np.ravel(values)]}


def write_ros_camera_info(
    path: str | os.PathLike, camera: CameraModel, *, camera_name: str = "camera"
) -> None:
    """Write one camera as a ROS ``camera_info`` YAML file (``camera_calibration_parsers``).

    SYNOPSIS
        write_ros_camera_info("left.yaml", left, camera_name="left")
        # ROS: camera_info_url:=file:///.../left.yaml

    Keys: ``image_width``, ``image_height`` (px), ``camera_name``, ``camera_matrix`` (3x3
    K, row-major ``{rows, cols, data}``), ``distortion_model`` and
    ``distortion_coefficients`` (1xN, OpenCV order), ``rectification_matrix`` (identity:
    an unrectified camera), ``projection_matrix`` (``[K | 0]``, 3x4). Numbers are written
    at full float64 precision. The pose (``rt_cam_ref``) is not part of camera_info and is
    not written.

    Lens models: opencv4 / opencv5 / pinhole -> ``plumb_bob`` with 5 coefficients (k3 or
    all zero: the same projection), opencv8 -> ``rational_polynomial`` (8), fisheye ->
    ``equidistant`` (k1..k4, as image_pipeline's fisheye support reads it).

    Raises:
        LensModelError: opencv12 / opencv14, which ROS distortion models cannot carry; use
            ``write_opencv_yaml`` instead.
    """
    if not isinstance(camera, CameraModel):
        raise InputError(f"expected a binjax.camera.CameraModel, got {type(camera).__name__}")
    if camera.lensmodel not in _TO_ROS:
        raise LensModelError(
            f"ROS camera_info (plumb_bob, rational_polynomial, equidistant) cannot carry"
            f" {camera.lensmodel!r}; save this camera as OpenCV YAML (write_opencv_yaml) instead"
        )
    intrinsics, _ = camera_arrays(camera)
    model, n = _TO_ROS[camera.lensmodel]
    d = np.zeros(n)
    d[: intrinsics.size - 4] = intrinsics[4:]
    K = np.asarray(camera.K, dtype=np.float64)
    doc = {
        "image_width": int(camera.imagersize[0]),
        "image_height": int(camera.imagersize[1]),
        "camera_name": str(camera_name),
        "camera_matrix": _matrix(3, 3, K),
        "distortion_model": model,
        "distortion_coefficients": _matrix(1, n, d),
        "rectification_matrix": _matrix(3, 3, np.eye(3)),
        "projection_matrix": _matrix(3, 4, np.concatenate([K, np.zeros((3, 1))], axis=1)),
    }
    # pyyaml writes floats with repr (full precision) and a '.0' where YAML 1.1 needs one
    text = yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=120)
    atomic_write_text(path, text)


def _ros_matrix(doc: dict, key: str, source: str) -> np.ndarray:
    value = doc[key]
    if isinstance(value, list):  # tolerate a bare list
        value = {"rows": 1, "cols": len(value), "data": value}
    if not isinstance(value, dict) or "data" not in value:
        raise InputError(f"{source}: {key!r} must be a mapping with rows, cols and data")
    data = value["data"]
    if data is None:
        data = []
    if not isinstance(data, list) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in data
    ):
        raise InputError(f"{source}: {key!r} data must be a list of numbers, got {data!r:.200}")
    rows, cols = value.get("rows"), value.get("cols")
    if rows is not None and cols is not None and rows * cols != len(data):
        raise InputError(
            f"{source}: {key!r} says {rows}x{cols} but has {len(data)} numbers; fix the file"
        )
    return np.asarray(data, dtype=np.float64)


def read_ros_camera_info(path: str | os.PathLike, *, lensmodel: str | None = None) -> CameraModel:
    """Read a ROS ``camera_info`` YAML file (``camera_calibration_parsers`` format).

    SYNOPSIS
        camera = read_ros_camera_info("left.yaml")

    Reads ``image_width``, ``image_height``, ``camera_matrix`` and
    ``distortion_coefficients``; ``distortion_model`` defaults to ``plumb_bob`` (as for old
    files without it). ``camera_name``, ``rectification_matrix`` and ``projection_matrix``
    are not used: camera_info carries no pose, so ``rt_cam_ref`` is zeros.

    Lens model: ``plumb_bob`` with 5 / 4 / 0 coefficients -> opencv5 / opencv4 / pinhole,
    ``rational_polynomial`` with 8 / 12 / 14 -> opencv8 / 12 / 14, ``equidistant`` (or
    ``fisheye``) with 4 -> fisheye; ``lensmodel=`` overrides (e.g. ``"pinhole"`` for a
    plumb_bob file whose coefficients are all zero).

    Returns:
        CameraModel with intrinsics ``[fx, fy, cx, cy, *distortion]`` (px, OpenCV order).

    Raises:
        InputError: missing / unparsable file, missing keys, malformed matrices, or an
            unknown distortion model / coefficient count.
    """
    p = readable_path(path, "ROS camera_info file")
    source = f"ROS camera_info file {str(p)!r}"
    text = read_text(p, "ROS camera_info file")
    if text.lstrip().startswith("%YAML:") or "!!opencv-matrix" in text:
        raise InputError(
            f"{source} is OpenCV FileStorage YAML, not ROS camera_info: use read_opencv_yaml"
        )
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise InputError(f"{source} is not valid YAML: {err}") from err
    if not isinstance(doc, dict):
        raise InputError(f"{source} must be a YAML mapping of camera_info keys")
    required = ("image_width", "image_height", "camera_matrix", "distortion_coefficients")
    missing = [k for k in required if k not in doc]
    if missing:
        raise InputError(
            f"{source} lacks {', '.join(map(repr, missing))}; camera_info needs"
            f" {', '.join(required)}. Keys found: {', '.join(map(str, doc)) or 'none'}"
        )
    size = check_imagersize(doc["image_width"], doc["image_height"], source)
    K = _ros_matrix(doc, "camera_matrix", source)
    d = _ros_matrix(doc, "distortion_coefficients", source)
    model = doc.get("distortion_model", "plumb_bob")
    if not isinstance(model, str):
        raise InputError(f"{source}: 'distortion_model' must be a string, got {model!r}")
    if lensmodel is None:
        counts = _FROM_ROS.get(model.strip().lower())
        if counts is None:
            raise InputError(
                f"{source}: unknown distortion_model {model!r}; binjax reads"
                f" {', '.join(_FROM_ROS)}, or pass lensmodel=..."
            )
        if d.size not in counts:
            raise InputError(
                f"{source}: distortion_model {model!r} with {d.size} coefficients; expected"
                f" {' or '.join(map(str, counts))}, or pass lensmodel=..."
            )
        lensmodel = counts[d.size]
    name, dist = fit_distortion(d, lensmodel, source)
    return camera_from_parts(name, K, dist, size, None, source)
