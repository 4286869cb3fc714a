"""From a located object to a checked pick: base-frame points, pick poses, the success rule.

- ``point_from_pixel_depth`` / ``point_from_pixel_plane``: a pixel (and its depth, or the
  plane of a fitted top face) through the calibrated camera and ``T_base_cam`` to a point in
  the robot base frame (JAX; jit / vmap).
- ``pick_pose``: the tool pose at that point (tool z against the surface normal, yaw);
  ``binjax.base.tool_pose`` is its numpy twin for the runtime.
- ``judge_pick`` / ``check_pick``: the pick success rule (18 mm cup on one top face, height
  within 2 mm), defined once in ``binjax.base`` and used by the experiments, the export
  self-test and the robot simulator.
"""

from .. import _jax  # noqa: F401
from ..base import CUP_RADIUS_M as CUP_RADIUS_M
from ..base import Z_TOL_M as Z_TOL_M
from ..base import check_pick as check_pick
from ..base import judge_pick as judge_pick
from ._point import pick_pose as pick_pose
from ._point import point_from_pixel_depth as point_from_pixel_depth
from ._point import point_from_pixel_plane as point_from_pixel_plane

__all__ = [
    "CUP_RADIUS_M",
    "Z_TOL_M",
    "check_pick",
    "judge_pick",
    "pick_pose",
    "point_from_pixel_depth",
    "point_from_pixel_plane",
]
