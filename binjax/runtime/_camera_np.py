"""Camera models in numpy + OpenCV for the runtime: mrcal ``.cameramodel`` text, OpenCV YAML.

No JAX: ``binjax.camera`` / ``binjax.io`` import it, so the runtime has its own small reader.
The intrinsics vector is binjax's (``docs/conventions.md``): ``[fx, fy, cx, cy, *distortion]``
with OpenCV's coefficient order, which is what ``cv2.projectPoints`` takes.
"""

import ast
import dataclasses

import cv2
import numpy as np

from ..errors import InputError

# mrcal lens model name -> (binjax name, number of distortion coefficients)
_MRCAL = {
    "LENSMODEL_PINHOLE": ("pinhole", 0),
    "LENSMODEL_OPENCV4": ("opencv4", 4),
    "LENSMODEL_OPENCV5": ("opencv5", 5),
    "LENSMODEL_OPENCV8": ("opencv8", 8),
    "LENSMODEL_OPENCV12": ("opencv12", 12),
}
_NDIST = {"pinhole": 0, "opencv4": 4, "opencv5": 5, "opencv8": 8, "opencv12": 12, "opencv14": 14}
_NDIST["fisheye"] = 4


@dataclasses.dataclass(frozen=True)
class CameraNP:
    """One camera for the runtime (numpy float64).

    Fields:
        lensmodel: ``pinhole``, ``opencv4/5/8/12/14`` or ``fisheye``.
        intrinsics: (4 + n,) float64 ``[fx, fy, cx, cy, *distortion]`` (px, then unitless).
        imagersize: (width, height) px.
        rt_cam_ref: (6,) float64, rotation vector (rad) and translation (m) mapping
            reference-frame (camera-0) points into this camera.
    """

    lensmodel: str
    intrinsics: np.ndarray
    imagersize: tuple[int, int]
    rt_cam_ref: np.ndarray

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 camera matrix."""
        fx, fy, cx, cy = self.intrinsics[:4]
        return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])

    @property
    def dist(self) -> np.ndarray:
        """(n,) float64 distortion coefficients in OpenCV order (5 zeros for pinhole)."""
        d = self.intrinsics[4:]
        return np.zeros(5) if d.size == 0 else d.copy()


def _numbers(model: dict, key: str, n: int, source: str) -> np.ndarray:
    value = model.get(key)
    ok = isinstance(value, list | tuple) and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    )
    if not ok or len(value) != n:
        raise InputError(f"{source}: {key!r} must be a list of {n} numbers, got {value!r:.200}")
    out = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(out)):
        raise InputError(f"{source}: {key!r} has non-finite numbers")
    return out


def parse_cameramodel(text: str, *, source: str = "camera model") -> CameraNP:
    """Parse mrcal ``.cameramodel`` text (a Python dict literal) without running anything.

    The text is read with ``ast.literal_eval`` (never ``eval``). Keys used: ``lensmodel``,
    ``intrinsics``, ``imagersize``, ``rt_cam_ref`` (or its older name ``extrinsics``).

    Args:
        text: the file's contents.
        source: a name for error messages (the file's path).

    Returns:
        CameraNP: intrinsics (4 + n,) float64 px / unitless; rt_cam_ref (6,) rad, m.

    Raises:
        InputError: not a dict literal, missing or malformed keys, an unknown lens model.
    """
    try:
        model = ast.literal_eval(text)
    except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError) as err:
        raise InputError(
            f"{source} is not an mrcal .cameramodel (one Python dict literal): {err}"
        ) from err
    if not isinstance(model, dict):
        raise InputError(f"{source} must hold a dict, got a {type(model).__name__}")
    name = model.get("lensmodel")
    if name not in _MRCAL:
        raise InputError(
            f"{source}: 'lensmodel' {name!r} is not one of {', '.join(_MRCAL)}; convert it"
            " with mrcal-convert-lensmodel"
        )
    lensmodel, n = _MRCAL[name]
    intrinsics = _numbers(model, "intrinsics", 4 + n, source)
    key = "rt_cam_ref" if "rt_cam_ref" in model else "extrinsics"
    rt = _numbers(model, key, 6, source)
    size = model.get("imagersize")
    if (
        not isinstance(size, list | tuple)
        or len(size) != 2
        or not all(isinstance(s, int) and not isinstance(s, bool) and s > 0 for s in size)
    ):
        raise InputError(f"{source}: 'imagersize' must be [width, height] > 0, got {size!r}")
    return CameraNP(lensmodel, intrinsics, (int(size[0]), int(size[1])), rt)


def parse_opencv_yaml(text: str, *, source: str = "OpenCV YAML") -> CameraNP:
    """Parse one camera's OpenCV FileStorage YAML as ``binjax.io.write_opencv_yaml`` writes it.

    Keys: ``image_width``, ``image_height``, ``camera_matrix``, ``distortion_coefficients``,
    ``lensmodel`` and optional ``rt_cam_ref`` (1x6, rad, m).

    Args:
        text: the file's contents.
        source: a name for error messages.

    Returns:
        CameraNP with intrinsics (4 + n,) float64.

    Raises:
        InputError: unreadable YAML or missing keys.
    """
    try:
        fs = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    except cv2.error as err:
        raise InputError(f"{source} is not OpenCV FileStorage YAML: {err}") from err
    try:
        K = fs.getNode("camera_matrix").mat()
        D = fs.getNode("distortion_coefficients").mat()
        lensmodel = fs.getNode("lensmodel").string() or "opencv5"
        w = int(fs.getNode("image_width").real())
        h = int(fs.getNode("image_height").real())
        rtn = fs.getNode("rt_cam_ref")
        rt = np.zeros(6) if rtn.empty() else rtn.mat().reshape(6).astype(np.float64)
    finally:
        fs.release()
    if K is None or D is None or K.shape != (3, 3) or lensmodel not in _NDIST or w <= 0 or h <= 0:
        raise InputError(
            f"{source} lacks camera_matrix (3x3), distortion_coefficients, image_width,"
            f" image_height or a known lensmodel (got {lensmodel!r})"
        )
    d = D.reshape(-1).astype(np.float64)[: _NDIST[lensmodel]]
    if d.size != _NDIST[lensmodel]:
        raise InputError(f"{source}: {lensmodel} needs {_NDIST[lensmodel]} coefficients")
    intr = np.concatenate([[K[0, 0], K[1, 1], K[0, 2], K[1, 2]], d])
    return CameraNP(lensmodel, intr, (w, h), rt)


def project_np(camera: CameraNP, p_cam: np.ndarray) -> np.ndarray:
    """Project points in the camera's frame to pixels with OpenCV (``cv2.projectPoints``).

    Args:
        camera: the camera.
        p_cam: (N, 3) float64 points in the camera frame (m), z > 0.

    Returns:
        (N, 2) float64 pixels q (x right, y down; (0, 0) = centre of the top-left pixel).
    """
    p = np.asarray(p_cam, dtype=np.float64).reshape(-1, 1, 3)
    z = np.zeros(3)
    if camera.lensmodel == "fisheye":
        q, _ = cv2.fisheye.projectPoints(p, z, z, camera.K, camera.dist)
    else:
        q, _ = cv2.projectPoints(p, z, z, camera.K, camera.dist)
    return q.reshape(-1, 2)


def unproject_to_depth_np(camera: CameraNP, q: np.ndarray, z_m: np.ndarray) -> np.ndarray:
    """Points in the camera frame at depth ``z_m`` (along the optical axis) seen at pixels q.

    Undistorts with ``cv2.undistortPoints`` (tight criteria), then polishes with two
    Gauss-Newton steps on ``cv2.projectPoints`` (its Jacobian with respect to the translation
    is the Jacobian with respect to the point when the rotation is zero), so that the result
    re-projects to q within ~1e-9 px wherever the model is invertible.

    Args:
        camera: the camera (not fisheye-specific tricks: fisheye uses cv2.fisheye).
        q: (N, 2) float64 pixels.
        z_m: (N,) or scalar depth in metres along the camera z axis.

    Returns:
        (N, 3) float64 points ``p_cam`` (m), camera frame.
    """
    q = np.asarray(q, dtype=np.float64).reshape(-1, 2)
    z = np.broadcast_to(np.asarray(z_m, dtype=np.float64), (q.shape[0],))
    K, D = camera.K, camera.dist
    if camera.lensmodel == "fisheye":
        xy = cv2.fisheye.undistortPoints(q.reshape(-1, 1, 2), K, D).reshape(-1, 2)
    else:
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)
        xy = cv2.undistortPoints(q.reshape(-1, 1, 2), K, D, criteria=crit).reshape(-1, 2)
        zero = np.zeros(3)
        for _ in range(2):
            for i in range(xy.shape[0]):
                X = np.array([[xy[i, 0], xy[i, 1], 1.0]])
                qi, J = cv2.projectPoints(X, zero, zero, K, D)
                A = J[:, 3:5]  # d q / d (x, y) of the point (z fixed at 1)
                step = np.linalg.lstsq(A, q[i] - qi.reshape(2), rcond=None)[0]
                xy[i] += step
    return np.column_stack([xy[:, 0] * z, xy[:, 1] * z, z])
