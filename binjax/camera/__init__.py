"""Camera models: pinhole, OpenCV's distortion family (4, 5, 8, 12, 14), fisheye (Kannala-Brandt).

Intrinsics are one vector ``[fx, fy, cx, cy, *distortion]`` with OpenCV's coefficient order
``k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tau_x tau_y]]]]`` (fisheye: ``k1 k2 k3 k4``), as
mrcal stores ``LENSMODEL_OPENCV*``. Pixel (0, 0) is the centre of the top-left pixel.
"""

from .. import _jax  # noqa: F401
from ..base import LENSMODELS as LENSMODELS
from ..base import NUM_DISTORTION as NUM_DISTORTION
from ..base import LensModelError as LensModelError
from ..base import check_lensmodel as check_lensmodel
from ..base import lensmodel_from_mrcal as lensmodel_from_mrcal
from ..base import mrcal_lensmodel as mrcal_lensmodel
from ..base import num_intrinsics as num_intrinsics
from ._centroid import ray_centroid as ray_centroid
from ._model import CameraModel as CameraModel
from ._project import project as project
from ._project import unproject as unproject
from ._rays import camera_rays as camera_rays

__all__ = [
    "LENSMODELS",
    "NUM_DISTORTION",
    "LensModelError",
    "check_lensmodel",
    "lensmodel_from_mrcal",
    "mrcal_lensmodel",
    "num_intrinsics",
    "CameraModel",
    "project",
    "unproject",
    "camera_rays",
    "ray_centroid",
]
