"""OpenCV ``cv2.FileStorage`` YAML: OpenCV's calibration keys, one camera or a rig."""

import os
import re
import warnings
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from ..camera import CameraModel, check_lensmodel
from ..errors import InputError
from ..lie import R_from_r, compose_rt, invert_rt, r_from_R
from ._common import (
    atomic_write,
    camera_arrays,
    camera_from_parts,
    check_imagersize,
    fit_distortion,
    readable_path,
)

# OpenCV / ROS distortion-model hints written for other tools; binjax reads ``lensmodel``
_HINT = {
    "pinhole": "plumb_bob",
    "opencv4": "plumb_bob",
    "opencv5": "plumb_bob",
    "opencv8": "rational_polynomial",
    "opencv12": "rational_polynomial",
    "opencv14": "rational_polynomial",
    "fisheye": "fisheye",
}
_SINGLE_K = ("camera_matrix", "cameraMatrix", "K")
_SINGLE_D = ("distortion_coefficients", "dist_coeffs", "distCoeffs", "D")


def _opencv_distortion(camera: CameraModel, intrinsics: np.ndarray) -> np.ndarray:
    # pinhole is written as 5 zeros: every OpenCV reader takes that as "no distortion"
    d = intrinsics[4:] if camera.lensmodel != "pinhole" else np.zeros(5)
    return d.reshape(1, -1)


def write_opencv_yaml(path: str | os.PathLike, cameras: Sequence[CameraModel]) -> None:
    """Write one camera or a rig as OpenCV FileStorage YAML (written by ``cv2.FileStorage``).

    SYNOPSIS
        write_opencv_yaml("left.yml", [left])            # calibrateCamera-style keys
        write_opencv_yaml("rig.yml", [left, right])      # stereoCalibrate-style keys
        fs = cv2.FileStorage("rig.yml", cv2.FILE_STORAGE_READ); fs.getNode("M1").mat()

    Layout, one camera: ``image_width``, ``image_height`` (px), ``camera_matrix`` (3x3 K),
    ``distortion_coefficients`` (1xN, OpenCV order ``k1 k2 p1 p2 [k3 [k4 k5 k6 [s1..s4
    [tau_x tau_y]]]]``, fisheye ``k1..k4``), ``distortion_model`` (hint for other tools:
    ``plumb_bob``, ``rational_polynomial`` or ``fisheye``), ``lensmodel`` (binjax's name)
    and ``rt_cam_ref`` (1x6: rotation vector rad, translation m; reference -> camera).

    Several cameras: ``image_width``, ``image_height`` (camera 0; a camera of another size
    also gets ``image_width{k+1}`` / ``image_height{k+1}``), ``M1, D1, M2, D2, ...``
    (1-based, as ``cv2.stereoCalibrate``'s sample writes), ``R`` (3x3), ``T`` (3x1, m):
    camera 1 relative to camera 0 (``p_cam1 = R p_cam0 + T``, OpenCV's stereo convention),
    ``R_k`` / ``T_k`` the same for 0-based camera k >= 2 (stored as ``M{k+1}``),
    ``rt_cam0_ref`` (1x6, camera 0's pose) and ``lensmodel``: one name, or one per camera
    separated by spaces when they differ. Pinhole cameras are written with 5 zero
    coefficients.

    Args:
        path: the file to write (YAML whatever its suffix); replaced atomically.
        cameras: one CameraModel or more, any lens model. For a rig the poses are made
            relative to camera 0: ``rt_camk_cam0 = rt_camk_ref o rt_ref_cam0``.
    """
    if isinstance(cameras, CameraModel):
        cameras = [cameras]
    cameras = list(cameras)
    if not cameras:
        raise InputError("write_opencv_yaml needs at least one camera, got an empty list")
    arrays = [camera_arrays(c) for c in cameras]

    def write(tmp: Path) -> None:
        fs = cv2.FileStorage(str(tmp), cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_FORMAT_YAML)
        if not fs.isOpened():
            raise InputError(f"OpenCV could not open {str(tmp)!r} for writing")
        try:
            width, height = cameras[0].imagersize
            fs.write("image_width", int(width))
            fs.write("image_height", int(height))
            if len(cameras) == 1:
                (camera,) = cameras
                intrinsics, rt = arrays[0]
                fs.write("camera_matrix", np.asarray(camera.K, dtype=np.float64))
                fs.write("distortion_coefficients", _opencv_distortion(camera, intrinsics))
                fs.write("distortion_model", _HINT[camera.lensmodel])
                fs.write("lensmodel", camera.lensmodel)
                fs.write("rt_cam_ref", rt.reshape(1, 6))
                return
            for k, (camera, (intrinsics, _)) in enumerate(zip(cameras, arrays, strict=True)):
                fs.write(f"M{k + 1}", np.asarray(camera.K, dtype=np.float64))
                fs.write(f"D{k + 1}", _opencv_distortion(camera, intrinsics))
                if k > 0 and camera.imagersize != cameras[0].imagersize:
                    fs.write(f"image_width{k + 1}", int(camera.imagersize[0]))
                    fs.write(f"image_height{k + 1}", int(camera.imagersize[1]))
            rt0 = arrays[0][1]
            rt_ref_cam0 = invert_rt(rt0)
            for k in range(1, len(cameras)):
                rt_k0 = np.asarray(compose_rt(arrays[k][1], rt_ref_cam0))
                suffix = "" if k == 1 else f"_{k}"
                fs.write(f"R{suffix}", np.asarray(R_from_r(rt_k0[:3]), dtype=np.float64))
                fs.write(f"T{suffix}", rt_k0[3:].reshape(3, 1))
            fs.write("rt_cam0_ref", rt0.reshape(1, 6))
            names = [c.lensmodel for c in cameras]
            fs.write("lensmodel", names[0] if len(set(names)) == 1 else " ".join(names))
        finally:
            fs.release()

    atomic_write(path, write)


def _ros_hint(p: Path) -> str:
    try:
        head = p.read_bytes()[:65536].decode("utf-8", errors="replace")
    except OSError:
        return ""
    if "!!opencv-matrix" not in head and ("camera_name" in head or "projection_matrix" in head):
        return " It looks like a ROS camera_info file: use read_ros_camera_info."
    return ""


class _File:
    """A FileStorage opened for reading, with error messages that name the file."""

    def __init__(self, p: Path, what: str):
        self.source = f"{what} {str(p)!r}"
        try:
            self.fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
            ok = self.fs.isOpened()
        except (cv2.error, SystemError) as err:
            raise InputError(
                f"{self.source} could not be parsed by cv2.FileStorage; it must be OpenCV"
                f" YAML / XML as cv2.FileStorage writes.{_ros_hint(p)}"
            ) from err
        if not ok:
            raise InputError(f"{self.source} could not be opened by cv2.FileStorage")
        self.keys = tuple(self.fs.root().keys()) if self.fs.root().isMap() else ()

    def has(self, key: str) -> bool:
        return key in self.keys

    def first(self, keys: Sequence[str]) -> str | None:
        return next((k for k in keys if self.has(k)), None)

    def number(self, key: str) -> float | None:
        if not self.has(key):
            return None
        node = self.fs.getNode(key)
        if not (node.isInt() or node.isReal()):
            raise InputError(f"{self.source}: {key!r} must be a number")
        return node.real()

    def string(self, key: str) -> str | None:
        if not self.has(key):
            return None
        node = self.fs.getNode(key)
        if not node.isString():
            raise InputError(f"{self.source}: {key!r} must be a string")
        return node.string()

    def matrix(self, key: str) -> np.ndarray | None:
        """An ``!!opencv-matrix`` (or an untagged ``{rows, cols, data}`` map) as float64 2-D."""
        if not self.has(key):
            return None
        node = self.fs.getNode(key)
        bad = InputError(
            f"{self.source}: {key!r} must be a matrix (rows, cols, data), as"
            " cv2.FileStorage writes numpy arrays"
        )
        if node.isSeq():  # a plain [a, b, c] list
            return np.array([[node.at(i).real() for i in range(node.size())]])
        if not node.isMap():
            raise bad
        rows, cols, data = node.getNode("rows"), node.getNode("cols"), node.getNode("data")
        if rows.empty() or cols.empty():
            raise bad
        shape = (int(rows.real()), int(cols.real()))
        if shape[0] * shape[1] == 0:
            return np.zeros(shape)
        if not node.getNode("dt").empty():
            try:
                m = node.mat()
            except cv2.error as err:
                raise bad from err
            if m is None:
                raise bad
            return np.asarray(m, dtype=np.float64).reshape(shape)
        if not data.isSeq() or data.size() != shape[0] * shape[1]:
            raise bad
        return np.array([data.at(i).real() for i in range(data.size())]).reshape(shape)


def _lensmodel_names(
    lensmodel: str | Sequence[str] | None, stored: str | None, n: int, f: _File
) -> list[str | None]:
    if lensmodel is not None:
        names = [lensmodel] * n if isinstance(lensmodel, str) else list(lensmodel)
        if len(names) != n:
            raise InputError(f"{f.source} holds {n} cameras but {len(names)} lensmodels were given")
        for name in names:
            check_lensmodel(name)
        return names
    if stored is not None:
        names = re.split(r"[\s,]+", stored.strip())
        names = names * n if len(names) == 1 else names
        if len(names) != n:
            raise InputError(
                f"{f.source}: 'lensmodel' names {len(names)} models for {n} cameras; fix the"
                " file or pass lensmodel=..."
            )
        for name in names:
            try:
                check_lensmodel(name)
            except Exception as err:
                raise InputError(f"{f.source}: 'lensmodel': {err}") from err
        return names
    return [None] * n


def _rotation(R: np.ndarray, key: str, source: str) -> np.ndarray:
    if R.size == 3:  # a rotation vector, as cv2.Rodrigues gives
        return R.ravel()
    if R.shape != (3, 3):
        raise InputError(f"{source}: {key!r} must be a 3x3 rotation matrix, got {R.shape}")
    if not (np.allclose(R.T @ R, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0):
        raise InputError(f"{source}: {key!r} is not a rotation matrix (R^T R != I or det < 0)")
    return np.asarray(r_from_R(R))


def read_opencv_yaml(
    path: str | os.PathLike,
    *,
    lensmodel: str | Sequence[str] | None = None,
    imagersize: tuple[int, int] | None = None,
    extrinsics_path: str | os.PathLike | None = None,
) -> list[CameraModel]:
    """Read cameras from OpenCV FileStorage YAML/XML: binjax's files and OpenCV's own output.

    SYNOPSIS
        [left] = read_opencv_yaml("out_camera_data.yml")            # calibrateCamera sample
        left, right = read_opencv_yaml("intrinsics.yml", imagersize=(640, 480),
                                       extrinsics_path="extrinsics.yml")  # stereo_calib sample

    Layouts (see ``write_opencv_yaml``):
      - one camera: ``camera_matrix`` (or ``cameraMatrix`` / ``K``) and
        ``distortion_coefficients`` (or ``dist_coeffs`` / ``distCoeffs`` / ``D``);
        ``rt_cam_ref`` if present, else zeros.
      - a rig: ``M1, D1, M2, D2, ...`` (or ``K1, D1, ...``); camera 1's pose from ``R``,
        ``T`` (``p_cam1 = R p_cam0 + T``), camera k >= 2 from ``R_k``, ``T_k``; camera 0 at
        ``rt_cam0_ref`` if present, else the reference (zeros). When R / T are not in
        ``path`` they are looked up in ``extrinsics_path`` (OpenCV's ``extrinsics.yml``);
        a camera without any gets zeros and a UserWarning.

    OpenCV's T has the unit of the object points given to the calibration (binjax: m).

    Args:
        path: the file (any format cv2.FileStorage reads: YAML, XML, JSON).
        lensmodel: one binjax name for all cameras, or one per camera; overrides the file.
            Otherwise the file's ``lensmodel``, then ``distortion_model: fisheye`` (or
            ``equidistant``), then the count of coefficients (0 pinhole, 4 opencv4, 5, 8,
            12, 14) decides. cv2.fisheye output without a hint needs ``lensmodel="fisheye"``.
        imagersize: (width, height) px, for files without ``image_width`` /
            ``image_height`` (OpenCV's stereo sample); must agree with the file if both.
        extrinsics_path: optional file with ``R``, ``T`` (``R_k``, ``T_k``) for a rig.

    Returns:
        One CameraModel per camera, in file order; ``rt_cam_ref`` maps the reference frame
        (camera 0 unless ``rt_cam0_ref`` says otherwise) into each camera.

    Raises:
        InputError: missing / unparsable file, unknown layout, missing image size,
            malformed matrices, skew, or a coefficient count no lens model has.
    """
    p = readable_path(path, "OpenCV YAML file")
    f = _File(p, "OpenCV YAML file")
    single = f.first(_SINGLE_K)
    if f.has("M1") or f.has("K1"):
        k_prefix = "M" if f.has("M1") else "K"
        n = 1
        while f.has(f"{k_prefix}{n + 1}"):
            n += 1
        k_keys = [f"{k_prefix}{k + 1}" for k in range(n)]
        d_keys = [f"D{k + 1}" for k in range(n)]
    elif single is not None:
        n, k_keys = 1, [single]
        d_key = f.first(_SINGLE_D)
        d_keys = [d_key]
    else:
        hint = ""
        if f.has("camera_name") or f.has("projection_matrix"):
            hint = " It looks like a ROS camera_info file: use read_ros_camera_info."
        raise InputError(
            f"{f.source} has no camera matrix: expected 'camera_matrix' +"
            " 'distortion_coefficients' (one camera) or 'M1', 'D1', 'M2', 'D2', ... (a rig)."
            f" Keys found: {', '.join(f.keys) or 'none'}.{hint}"
        )
    for dk, kk in zip(d_keys, k_keys, strict=True):
        if dk is None or not f.has(dk):
            raise InputError(
                f"{f.source} has {kk!r} but no distortion coefficients"
                f" ({dk or 'distortion_coefficients'!r}); add them (all zeros for none)"
            )

    names = _lensmodel_names(lensmodel, f.string("lensmodel"), n, f)
    hint = (f.string("distortion_model") or "").strip().lower()
    if hint in ("fisheye", "equidistant"):
        names = [name or "fisheye" for name in names]

    width, height = f.number("image_width"), f.number("image_height")
    if width is None and f.has("cameraResolution"):
        width, height = f.matrix("cameraResolution").ravel()[:2]
    if width is None or height is None:
        if imagersize is None:
            raise InputError(
                f"{f.source} has no image size ('image_width', 'image_height'); pass"
                " imagersize=(width, height) in pixels"
            )
        size0 = check_imagersize(imagersize[0], imagersize[1], "imagersize")
    else:
        size0 = check_imagersize(width, height, f.source)
        if imagersize is not None and tuple(imagersize) != size0:
            raise InputError(
                f"{f.source} says the image size is {size0}, but imagersize={tuple(imagersize)}"
                " was given; leave imagersize out or fix the file"
            )

    extra = None
    if extrinsics_path is not None:
        extra = _File(readable_path(extrinsics_path, "OpenCV extrinsics file"), "extrinsics file")

    rt0 = np.zeros(6)
    if f.has("rt_cam0_ref") or (n == 1 and f.has("rt_cam_ref")):
        key = "rt_cam0_ref" if f.has("rt_cam0_ref") else "rt_cam_ref"
        rt0 = f.matrix(key).ravel()
        if rt0.size != 6 or not np.all(np.isfinite(rt0)):
            raise InputError(f"{f.source}: {key!r} must hold 6 finite numbers (r rad, t m)")

    cameras = []
    for k in range(n):
        kk, dk = k_keys[k], d_keys[k]
        source = f"{f.source}, camera {k} ({kk!r})"
        name, dist = fit_distortion(f.matrix(dk), names[k], source)
        size = size0
        if f.has(f"image_width{k + 1}") and k > 0:
            size = check_imagersize(
                f.number(f"image_width{k + 1}"), f.number(f"image_height{k + 1}"), source
            )
        rt = rt0
        if k > 0:
            rt_k0 = _relative_pose(f, extra, k, source)
            rt = np.asarray(compose_rt(rt_k0, rt0)) if np.any(rt0 != 0) else rt_k0
        cameras.append(camera_from_parts(name, f.matrix(kk), dist, size, rt, source))
    return cameras


def _relative_pose(f: _File, extra: _File | None, k: int, source: str) -> np.ndarray:
    """``rt_camk_cam0`` (rad, m) from R / T (k == 1) or R_k / T_k, in ``f`` then ``extra``."""
    names = [("R", "T"), ("R_1", "T_1")] if k == 1 else [(f"R_{k}", f"T_{k}")]
    for file in (f, extra):
        if file is None:
            continue
        for r_key, t_key in names:
            if file.has(r_key) and file.has(t_key):
                r = _rotation(file.matrix(r_key), r_key, file.source)
                t = file.matrix(t_key).ravel()
                if t.size != 3 or not np.all(np.isfinite(t)):
                    raise InputError(f"{file.source}: {t_key!r} must hold 3 finite numbers")
                return np.concatenate([r, t])
            if file.has(r_key) != file.has(t_key):
                raise InputError(f"{file.source} has only one of {r_key!r}, {t_key!r}; add both")
    r_key, t_key = names[0]
    warnings.warn(
        f"{source}: no {r_key!r} / {t_key!r} pose relative to camera 0 was found, so this camera"
        " is placed at camera 0 (rt_cam_ref = 0); pass extrinsics_path= with OpenCV's"
        " extrinsics.yml to read it",
        UserWarning,
        stacklevel=3,
    )
    return np.zeros(6)
