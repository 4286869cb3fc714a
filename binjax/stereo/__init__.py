"""Stereo: triangulation (midpoint, DLT, rectified f b / d), rectification, matching, planes.

One item per call, jit / vmap safe, float64; frames and pixels as ``docs/conventions.md``.
Paper 002's matching (masked SIFT, its matching rules and dense SGBM from
``binjax.vision``, OpenCV + numpy; the sub-pixel disparity in JAX) and plane fits
(``_plane``: SVD of [x y z 1], centred SVD, RANSAC + IRLS; JAX) build on them.
Degenerate cases (parallel rays, a point behind a camera, non-finite input) come back as
data: ``status`` bit flags and ``ok``, with finite values, never a silent NaN (the rule is
in ``binjax.stereo._triangulate``'s docstring; ``binjax.runtime.triangulate_midpoint`` follows
it too).
"""

from .. import _jax  # noqa: F401
from ..vision import REFINE_EDGE as REFINE_EDGE
from ..vision import REFINE_FLAT as REFINE_FLAT
from ..vision import REFINE_OK as REFINE_OK
from ..vision import REFINE_OUTSIDE as REFINE_OUTSIDE
from ..vision import SCALE_RULES as SCALE_RULES
from ..vision import Keypoints as Keypoints
from ..vision import StereoMatches as StereoMatches
from ..vision import SubpixelDisparity as SubpixelDisparity
from ..vision import match_sgbm as match_sgbm
from ..vision import sift_keypoints as sift_keypoints
from ..vision import unpack_octave as unpack_octave
from ._match import match_sift as match_sift
from ._match import refine_disparities as refine_disparities
from ._match import refine_disparity as refine_disparity
from ._plane import DEGENERATE_RTOL as DEGENERATE_RTOL
from ._plane import PLANE_DEGENERATE as PLANE_DEGENERATE
from ._plane import PLANE_FEW as PLANE_FEW
from ._plane import PLANE_NONFINITE as PLANE_NONFINITE
from ._plane import PLANE_OK as PLANE_OK
from ._plane import PlaneFit as PlaneFit
from ._plane import fit_plane_homogeneous as fit_plane_homogeneous
from ._plane import fit_plane_robust as fit_plane_robust
from ._plane import fit_plane_svd as fit_plane_svd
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
    "REFINE_OK",
    "REFINE_EDGE",
    "REFINE_OUTSIDE",
    "REFINE_FLAT",
    "SCALE_RULES",
    "Keypoints",
    "SubpixelDisparity",
    "StereoMatches",
    "unpack_octave",
    "sift_keypoints",
    "refine_disparity",
    "refine_disparities",
    "match_sift",
    "match_sgbm",
    "PLANE_OK",
    "PLANE_FEW",
    "PLANE_DEGENERATE",
    "PLANE_NONFINITE",
    "DEGENERATE_RTOL",
    "PlaneFit",
    "fit_plane_homogeneous",
    "fit_plane_svd",
    "fit_plane_robust",
]
