"""The lens-model registry: names, parameter counts and the mrcal / OpenCV spellings."""

from ..errors import BinjaxError

# name -> number of distortion coefficients after (fx, fy, cx, cy)
NUM_DISTORTION = {
    "pinhole": 0,
    "opencv4": 4,  # k1 k2 p1 p2
    "opencv5": 5,  # k1 k2 p1 p2 k3
    "opencv8": 8,  # ... k4 k5 k6 (rational)
    "opencv12": 12,  # ... s1 s2 s3 s4 (thin prism)
    "opencv14": 14,  # ... tau_x tau_y (tilted sensor); mrcal has no equivalent
    "fisheye": 4,  # k1 k2 k3 k4, Kannala-Brandt as cv2.fisheye
}
LENSMODELS = tuple(NUM_DISTORTION)

_MRCAL = {
    "pinhole": "LENSMODEL_PINHOLE",
    "opencv4": "LENSMODEL_OPENCV4",
    "opencv5": "LENSMODEL_OPENCV5",
    "opencv8": "LENSMODEL_OPENCV8",
    "opencv12": "LENSMODEL_OPENCV12",
}


class LensModelError(BinjaxError):
    """An unknown lens-model name, or one a file format cannot carry."""


def check_lensmodel(lensmodel: str) -> str:
    """Return ``lensmodel`` if binjax knows it, else raise LensModelError naming the choices."""
    if lensmodel not in NUM_DISTORTION:
        raise LensModelError(
            f"unknown lens model {lensmodel!r}; choose one of: {', '.join(LENSMODELS)}"
        )
    return lensmodel


def num_intrinsics(lensmodel: str) -> int:
    """Length of the intrinsics vector ``[fx, fy, cx, cy, *distortion]`` for ``lensmodel``."""
    return 4 + NUM_DISTORTION[check_lensmodel(lensmodel)]


def mrcal_lensmodel(lensmodel: str) -> str:
    """mrcal's name for ``lensmodel`` (``LENSMODEL_OPENCV5`` ...); fisheye / opencv14 raise."""
    check_lensmodel(lensmodel)
    if lensmodel not in _MRCAL:
        raise LensModelError(
            f"mrcal has no lens model equivalent to {lensmodel!r}; mrcal's .cameramodel can"
            f" carry {', '.join(_MRCAL)}; save this camera as OpenCV YAML instead"
        )
    return _MRCAL[lensmodel]


def lensmodel_from_mrcal(name: str) -> str:
    """binjax's name for mrcal's ``LENSMODEL_...``; raises for models binjax does not have."""
    for ours, theirs in _MRCAL.items():
        if theirs == name:
            return ours
    raise LensModelError(
        f"mrcal lens model {name!r} has no binjax equivalent;"
        f" binjax reads {', '.join(_MRCAL.values())}"
    )
