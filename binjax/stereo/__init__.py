"""Stereo: two-view triangulation (midpoint, DLT, rectified f b / d) and rectification.

One item per call, jit / vmap safe, float64; frames and pixels as ``docs/conventions.md``.
Degenerate cases (parallel rays, a point behind a camera, non-finite input) come back as
data: ``status`` bit flags and ``ok``, with finite values, never a silent NaN (the rule is
in ``binjax.stereo._triangulate``'s docstring; ``binjax.runtime.triangulate_midpoint`` follows
it too).
"""

from .. import _jax  # noqa: F401
from ._rectify import RectifiedPair as RectifiedPair
from ._rectify import rectification_maps as rectification_maps
from ._rectify import rectify as rectify
from ._rectify import rectify_points as rectify_points
from ._rectify import unrectify_points as unrectify_points
from ._triangulate import MIN_ANGLE_RAD as MIN_ANGLE_RAD
from ._triangulate import MIN_DISPARITY_PX as MIN_DISPARITY_PX
from ._triangulate import STATUS_BEHIND as STATUS_BEHIND
from ._triangulate import STATUS_NONFINITE as STATUS_NONFINITE
from ._triangulate import STATUS_OK as STATUS_OK
from ._triangulate import STATUS_PARALLEL as STATUS_PARALLEL
from ._triangulate import RectifiedTriangulation as RectifiedTriangulation
from ._triangulate import Triangulation as Triangulation
from ._triangulate import depth_from_disparity as depth_from_disparity
from ._triangulate import disparity_from_depth as disparity_from_depth
from ._triangulate import dlt_from_rays as dlt_from_rays
from ._triangulate import midpoint_from_rays as midpoint_from_rays
from ._triangulate import triangulate_dlt as triangulate_dlt
from ._triangulate import triangulate_midpoint as triangulate_midpoint
from ._triangulate import triangulate_rectified as triangulate_rectified

__all__ = [
    "MIN_ANGLE_RAD",
    "MIN_DISPARITY_PX",
    "STATUS_OK",
    "STATUS_PARALLEL",
    "STATUS_BEHIND",
    "STATUS_NONFINITE",
    "Triangulation",
    "RectifiedTriangulation",
    "triangulate_midpoint",
    "triangulate_dlt",
    "midpoint_from_rays",
    "dlt_from_rays",
    "depth_from_disparity",
    "disparity_from_depth",
    "triangulate_rectified",
    "RectifiedPair",
    "rectify",
    "rectify_points",
    "unrectify_points",
    "rectification_maps",
]
