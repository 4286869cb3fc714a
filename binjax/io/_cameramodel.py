"""mrcal's ``.cameramodel`` text format (a Python dict literal), read and written without mrcal."""

import ast
import os

import numpy as np

from ..camera import CameraModel, LensModelError, lensmodel_from_mrcal, mrcal_lensmodel
from ..camera import num_intrinsics as _num_intrinsics
from ..errors import InputError
from ._common import atomic_write_text, camera_arrays, check_imagersize, read_text, readable_path


def _numbers(values: np.ndarray) -> str:
    # repr of a Python float is the shortest string that reads back to the same float64
    return "[ " + " ".join(f"{float(v)!r}," for v in values) + "]"


def write_cameramodel(
    path: str | os.PathLike, camera: CameraModel, *, note: str | None = None
) -> None:
    """Write one camera as an mrcal ``.cameramodel`` file (mrcal >= 2.0 reads it).

    SYNOPSIS
        write_cameramodel("left.cameramodel", camera, note="binjax stereo calibration")
        m = mrcal.cameramodel("left.cameramodel")

    The file is the Python-dict text mrcal writes: ``lensmodel`` (``LENSMODEL_OPENCV5``
    ...), ``intrinsics`` ``[fx, fy, cx, cy, *distortion]`` (px, unitless; OpenCV order),
    ``rt_cam_ref`` and its older name ``extrinsics`` (the same 6 numbers: rotation vector
    rad, translation m, mapping reference-frame points into this camera), ``imagersize``
    ``[width, height]`` px. Numbers are written at full float64 precision (``repr``), so a
    read returns exactly what was written (mrcal itself writes 10 significant digits).

    Args:
        path: the file to write; replaced atomically (no partial file on error).
        camera: pinhole or opencv4/5/8/12.
        note: optional text written as ``#`` comment lines at the top.

    Raises:
        LensModelError: fisheye or opencv14, which mrcal cannot represent; save those with
            ``write_opencv_yaml`` instead.
    """
    if not isinstance(camera, CameraModel):
        raise InputError(f"expected a binjax.camera.CameraModel, got {type(camera).__name__}")
    name = mrcal_lensmodel(camera.lensmodel)  # LensModelError for fisheye / opencv14
    intrinsics, rt = camera_arrays(camera)
    width, height = camera.imagersize
    lines = [f"# {line}" for line in (note or "").splitlines()]
    lines += [
        "{",
        f"    'lensmodel':  {name!r},",
        "",
        "    # intrinsics are fx,fy,cx,cy,distortion0,distortion1,....",
        f"    'intrinsics': {_numbers(intrinsics)},",
        "",
        f"    'rt_cam_ref': {_numbers(rt)},",
        f"    'extrinsics': {_numbers(rt)}, # for compatibility with mrcal < 2.5",
        "",
        f"    'imagersize': [ {int(width)}, {int(height)},],",
        "}",
        "",
    ]
    atomic_write_text(path, "\n".join(lines))


def _vector(model: dict, key: str, n: int, source: str) -> np.ndarray:
    value = model[key]
    if not isinstance(value, list | tuple) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    ):
        raise InputError(f"{source}: {key!r} must be a list of numbers, got {value!r:.200}")
    if len(value) != n:
        raise InputError(f"{source}: {key!r} must have {n} numbers, got {len(value)}")
    out = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(out)):
        raise InputError(f"{source}: {key!r} has non-finite numbers: {value}")
    return out


def read_cameramodel(path: str | os.PathLike) -> CameraModel:
    """Read an mrcal ``.cameramodel`` file (written by mrcal or by ``write_cameramodel``).

    SYNOPSIS
        camera = read_cameramodel("left.cameramodel")
        camera.lensmodel, camera.intrinsics, camera.imagersize, camera.rt_cam_ref

    The file is parsed with ``ast.literal_eval`` (no code runs; ``#`` comments are dropped
    by Python's tokenizer, which also keeps a ``#`` inside a string or bytes value intact).
    Keys used: ``lensmodel``, ``intrinsics``, ``imagersize`` and ``rt_cam_ref`` or its older
    name ``extrinsics``; the legacy names ``distortion_model`` / ``lens_model`` /
    ``DISTORTION_...`` are accepted as mrcal does. Other keys (``optimization_inputs``,
    ``valid_intrinsics_region``, ``icam_intrinsics`` ...) are ignored.

    Returns:
        CameraModel: lens model pinhole / opencv4 / 5 / 8 / 12; intrinsics
        ``[fx, fy, cx, cy, *distortion]`` (px, OpenCV order); ``imagersize`` (width, height)
        px; ``rt_cam_ref`` (rad, m; reference frame -> camera).

    Raises:
        InputError: missing or unreadable file, not a dict literal, missing or malformed
            keys, or an mrcal lens model binjax does not have (splined, CAHVOR ...).
    """
    p = readable_path(path, "mrcal camera model")
    source = f"mrcal camera model {str(p)!r}"
    text = read_text(p, "mrcal camera model")
    try:
        model = ast.literal_eval(text)
    except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError) as err:
        raise InputError(
            f"{source} could not be parsed: it must be one Python dict literal as mrcal writes"
            f" ({type(err).__name__}: {err}); is it a .cameramodel file?"
        ) from err
    if not isinstance(model, dict):
        raise InputError(f"{source} must hold a dict, got a {type(model).__name__}")
    for old in ("distortion_model", "lens_model"):
        if old in model and "lensmodel" not in model:
            model["lensmodel"] = model[old]
    if "rt_cam_ref" not in model and "extrinsics" in model:
        model["rt_cam_ref"] = model["extrinsics"]
    missing = [k for k in ("lensmodel", "intrinsics", "imagersize", "rt_cam_ref") if k not in model]
    if missing:
        raise InputError(
            f"{source} lacks {', '.join(map(repr, missing))}; a .cameramodel needs lensmodel,"
            f" intrinsics, imagersize and rt_cam_ref (or extrinsics). Keys found:"
            f" {', '.join(map(repr, model))}"
        )
    name = model["lensmodel"]
    if not isinstance(name, str):
        raise InputError(f"{source}: 'lensmodel' must be a string, got {name!r}")
    try:
        lensmodel = lensmodel_from_mrcal(name.replace("DISTORTION", "LENSMODEL"))
    except LensModelError as err:
        raise InputError(
            f"{source}: {err}; convert it to an OpenCV model with mrcal-convert-lensmodel first"
        ) from err
    intrinsics = _vector(model, "intrinsics", _num_intrinsics(lensmodel), source)
    rt = _vector(model, "rt_cam_ref", 6, source)
    if "extrinsics" in model:
        extrinsics = _vector(model, "extrinsics", 6, source)
        if np.any(np.abs(extrinsics - rt) > 1e-9):
            raise InputError(
                f"{source}: 'rt_cam_ref' and 'extrinsics' differ ({rt} vs {extrinsics}); they"
                " must be the same pose: fix or delete one"
            )
    size = model["imagersize"]
    if not isinstance(size, list | tuple) or len(size) != 2:
        raise InputError(f"{source}: 'imagersize' must be [width, height], got {size!r}")
    imagersize = check_imagersize(size[0], size[1], source)
    return CameraModel(lensmodel, intrinsics, imagersize, rt)
