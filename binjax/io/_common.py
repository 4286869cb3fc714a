"""Shared helpers for the camera-file readers and writers: paths, atomic writes, lens models."""

import os
import secrets
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..camera import NUM_DISTORTION, CameraModel, LensModelError, check_lensmodel
from ..errors import InputError

# number of OpenCV distortion coefficients -> binjax lens model (fisheye is never inferred:
# cv2.fisheye's 4 coefficients look like opencv4's, so it must be stored or given)
LENSMODEL_BY_COUNT = {
    0: "pinhole",
    4: "opencv4",
    5: "opencv5",
    8: "opencv8",
    12: "opencv12",
    14: "opencv14",
}


def readable_path(path: str | os.PathLike, what: str) -> Path:
    """``path`` as a Path if it is an existing file, else InputError naming ``what`` it is."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"{what} {str(p)!r} does not exist; check the path (it is read as given)")
    if not p.is_file():
        raise InputError(f"{what} {str(p)!r} is not a file; give the path of the file itself")
    return p


def read_text(p: Path, what: str) -> str:
    """The UTF-8 text of ``p``; InputError if it cannot be read or is not text."""
    try:
        return p.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise InputError(f"{what} {str(p)!r} is not UTF-8 text; is it the right file?") from err
    except OSError as err:
        raise InputError(f"cannot read {what} {str(p)!r}: {err.strerror}") from err


def atomic_write(path: str | os.PathLike, write: Callable[[Path], None]) -> Path:
    """Write ``path`` all-or-nothing: ``write(tmp)`` fills a new file beside it, then os.replace.

    On any error the temporary file is removed and ``path`` is left as it was (absent, or
    its old content). The new file gets the ordinary permissions (0666 less the umask).
    """
    p = Path(path)
    folder = p.parent
    if not folder.is_dir():
        raise InputError(
            f"cannot write {str(p)!r}: folder {str(folder)!r} does not exist; create it"
        )
    tmp = folder / f".{p.name}.{secrets.token_hex(6)}.tmp"
    try:
        fd = os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
    except OSError as err:
        raise InputError(f"cannot write in folder {str(folder)!r}: {err.strerror}") from err
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, p)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return p


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """``atomic_write`` of UTF-8 ``text``, flushed to disk before it replaces ``path``."""

    def write(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())

    return atomic_write(path, write)


def camera_arrays(camera: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """``(intrinsics, rt_cam_ref)`` of ``camera`` as float64 numpy; InputError if not finite."""
    if not isinstance(camera, CameraModel):
        raise InputError(f"expected a binjax.camera.CameraModel, got {type(camera).__name__}")
    intrinsics = np.asarray(camera.intrinsics, dtype=np.float64)
    rt = np.asarray(camera.rt_cam_ref, dtype=np.float64)
    if rt.shape != (6,):
        raise InputError(f"rt_cam_ref must have shape (6,), got {rt.shape}")
    if not (np.all(np.isfinite(intrinsics)) and np.all(np.isfinite(rt))):
        raise InputError(
            "the camera has non-finite intrinsics or rt_cam_ref (nan / inf); a file cannot"
            " carry them: fix the calibration first"
        )
    return intrinsics, rt


def check_imagersize(width: object, height: object, source: str) -> tuple[int, int]:
    """``(width, height)`` as positive ints; InputError naming ``source`` otherwise."""
    size = []
    for name, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
            raise InputError(f"{source}: image {name} must be a number, got {v!r}")
        if not (np.isfinite(v) and float(v).is_integer() and v > 0):
            raise InputError(f"{source}: image {name} must be a positive whole number, got {v!r}")
        size.append(int(v))
    return size[0], size[1]


def fit_distortion(
    distortion: np.ndarray, lensmodel: str | None, source: str
) -> tuple[str, np.ndarray]:
    """Choose the lens model for OpenCV-ordered ``distortion`` and size the vector to it.

    With ``lensmodel`` None the model follows the count (0 pinhole, 4 opencv4, 5 opencv5, 8,
    12, 14). With a model given, missing trailing OpenCV coefficients are zeros (as OpenCV
    reads them) and extra ones must be zero; fisheye takes exactly 4.

    Returns:
        (lensmodel, distortion) with ``len(distortion) == NUM_DISTORTION[lensmodel]``.
    """
    d = np.asarray(distortion, dtype=np.float64).ravel()
    if not np.all(np.isfinite(d)):
        raise InputError(f"{source}: the distortion coefficients are not all finite: {d}")
    if lensmodel is None:
        if d.size not in LENSMODEL_BY_COUNT:
            raise InputError(
                f"{source}: {d.size} distortion coefficients match no OpenCV lens model"
                " (4, 5, 8, 12 or 14, or 0 for none); pass lensmodel=... to choose one"
            )
        return LENSMODEL_BY_COUNT[d.size], d
    try:
        check_lensmodel(lensmodel)
    except LensModelError as err:
        raise InputError(f"{source}: {err}") from err
    n = NUM_DISTORTION[lensmodel]
    if lensmodel == "fisheye" and d.size != 4:
        raise InputError(
            f"{source}: fisheye (cv2.fisheye) takes 4 distortion coefficients k1..k4,"
            f" the file has {d.size}; is the lens model right?"
        )
    if d.size > n:
        if np.any(d[n:] != 0):
            raise InputError(
                f"{source}: {lensmodel} takes {n} distortion coefficients but the file has"
                f" {d.size} with non-zero ones beyond {n}; choose a larger lens model or leave"
                " lensmodel unset to infer it from the count"
            )
        d = d[:n]
    elif d.size < n:
        d = np.concatenate([d, np.zeros(n - d.size)])
    return lensmodel, d


def camera_from_parts(
    lensmodel: str,
    K: np.ndarray,
    distortion: np.ndarray,
    imagersize: tuple[int, int],
    rt_cam_ref: np.ndarray | None,
    source: str,
) -> CameraModel:
    """A CameraModel from a 3x3 camera matrix ``K`` (no skew) and sized ``distortion``."""
    K = np.asarray(K, dtype=np.float64)
    if K.size != 9:
        raise InputError(f"{source}: the camera matrix must be 3x3, got {K.size} numbers")
    K = K.reshape(3, 3)
    if not np.all(np.isfinite(K)):
        raise InputError(f"{source}: the camera matrix is not all finite:\n{K}")
    fx, fy = K[0, 0], K[1, 1]
    if not (fx > 0 and fy > 0):
        raise InputError(f"{source}: the camera matrix must have fx, fy > 0, got {fx}, {fy}")
    if abs(K[0, 1]) > 1e-9 * fx or K[1, 0] != 0 or np.any(K[2] != [0.0, 0.0, 1.0]):
        raise InputError(
            f"{source}: the camera matrix must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]"
            f" (binjax models have no skew), got:\n{K}"
        )
    intrinsics = np.concatenate([[fx, fy, K[0, 2], K[1, 2]], distortion])
    return CameraModel(lensmodel, intrinsics, imagersize, rt_cam_ref)
