"""From a located object to a checked pick: base-frame points, pick poses, the success rule.

- ``point_from_pixel_depth`` / ``point_from_pixel_plane``: a pixel (and its depth, or the
  plane of a fitted top face) through the calibrated camera and ``T_base_cam`` to a point in
  the robot base frame (JAX; jit / vmap).
- ``pick_pose``: the tool pose at that point (tool z against the surface normal, yaw);
  ``binjax.base.tool_pose`` is its numpy twin for the runtime.
- ``judge_pick`` / ``check_pick``: the pick success rule (18 mm cup on one top face, height
  within 2 mm), defined once in ``binjax.base`` and used by the experiments, the export
  self-test and the robot simulator; ``judge_suction`` generalises it to tilted faces and
  approaches (30 deg tilt allowance).
- Paper 002's pick selection: ``find_candidates`` (thresholds, morphology, contours, size
  and rectangularity filters, ``cv2.minAreaRect`` corners; numpy + OpenCV, host side),
  ``face_from_corners`` (corner rays meet the fitted plane: pick point, face axes, sides;
  JAX), ``cost_terms`` / ``pick_costs`` / ``select_pick`` (eq. 2-3) and
  ``fit_cost_weights`` / ``pick_success_fn`` (the weights from simulated picks).
- ``locate_top_face``: the stereo top-face locator that joins them: candidates, masked SIFT
  (or dense SGBM) matches in the rectified pair, Eq. 1 points, a robust plane per face, the
  corner rays, eq. 2-3's choice: one pick pose per pair, or a reason.
"""

from .. import _jax  # noqa: F401
from ..base import CUP_MAX_TILT_RAD as CUP_MAX_TILT_RAD
from ..base import CUP_RADIUS_M as CUP_RADIUS_M
from ..base import Z_TOL_M as Z_TOL_M
from ..base import check_pick as check_pick
from ..base import judge_pick as judge_pick
from ..base import judge_suction as judge_suction
from ..vision import Candidate as Candidate
from ..vision import CandidateOptions as CandidateOptions
from ..vision import LocateOptions as LocateOptions
from ..vision import find_candidates as find_candidates
from ..vision import find_candidates_depth as find_candidates_depth
from ..vision import order_corners as order_corners
from ._cost import COST_TERMS as COST_TERMS
from ._cost import PickChoice as PickChoice
from ._cost import WeightFit as WeightFit
from ._cost import cost_terms as cost_terms
from ._cost import fit_cost_weights as fit_cost_weights
from ._cost import pick_costs as pick_costs
from ._cost import pick_success_fn as pick_success_fn
from ._cost import select_pick as select_pick
from ._face import Face as Face
from ._face import face_from_corners as face_from_corners
from ._locate import TopFace as TopFace
from ._locate import locate_top_face as locate_top_face
from ._locate import rect0_to_base as rect0_to_base
from ._point import pick_pose as pick_pose
from ._point import point_from_pixel_depth as point_from_pixel_depth
from ._point import point_from_pixel_plane as point_from_pixel_plane

__all__ = [
    "LocateOptions",
    "TopFace",
    "locate_top_face",
    "rect0_to_base",
    "CUP_MAX_TILT_RAD",
    "CUP_RADIUS_M",
    "Z_TOL_M",
    "check_pick",
    "judge_pick",
    "judge_suction",
    "pick_pose",
    "point_from_pixel_depth",
    "point_from_pixel_plane",
    "Candidate",
    "CandidateOptions",
    "find_candidates",
    "find_candidates_depth",
    "order_corners",
    "Face",
    "face_from_corners",
    "COST_TERMS",
    "PickChoice",
    "WeightFit",
    "cost_terms",
    "pick_costs",
    "select_pick",
    "fit_cost_weights",
    "pick_success_fn",
]
