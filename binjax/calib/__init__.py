"""Camera calibration: N-camera rigs from target observations, one structured LM solve.

Parameters live in one pytree (``RigParams``); ``solve`` is pure JAX (jit / vmap over
problems); ``calibrate`` adds OpenCV seeds, outlier rejection, covariance and reports.
``calibrate_tsai`` calibrates one camera from one view of a 3-D target (Tsai 1987; the seed
of ``calibrate`` for the circle cube). ``calibrate_handeye`` joins one camera to a robot
(eye-in-hand or eye-to-hand): OpenCV's closed forms as seeds, then an LM refinement of the
whole chain in image space.
"""

from .. import _jax  # noqa: F401
from ._calibrate import MIN_VIEWS as MIN_VIEWS
from ._calibrate import MIN_VIEWS_3D as MIN_VIEWS_3D
from ._calibrate import Calibration as Calibration
from ._calibrate import calibrate as calibrate
from ._from_images import calibrate_images as calibrate_images
from ._from_images import detect_views as detect_views
from ._from_images import pair_views as pair_views
from ._handeye import calibrate_handeye as calibrate_handeye
from ._handeye_frames import HANDEYE_MODES as HANDEYE_MODES
from ._handeye_frames import MIN_HANDEYE_VIEWS as MIN_HANDEYE_VIEWS
from ._handeye_images import handeye_images as handeye_images
from ._handeye_images import pair_images_poses as pair_images_poses
from ._handeye_images import read_image_times as read_image_times
from ._handeye_options import HandeyeOptions as HandeyeOptions
from ._handeye_result import HandEyeResult as HandEyeResult
from ._handeye_seed import HANDEYE_CLOSED_FORMS as HANDEYE_CLOSED_FORMS
from ._handeye_seed import consensus_pose as consensus_pose
from ._handeye_seed import handeye_closed_forms as handeye_closed_forms
from ._handeye_synth import HANDEYE_ROBOTS as HANDEYE_ROBOTS
from ._handeye_synth import HandEyeCapture as HandEyeCapture
from ._handeye_synth import synthetic_handeye as synthetic_handeye
from ._lm import FreeMask as FreeMask
from ._lm import LMInfo as LMInfo
from ._lm import all_free as all_free
from ._lm import shared_covariance as shared_covariance
from ._lm import solve as solve
from ._problem import Observations as Observations
from ._problem import RigParams as RigParams
from ._problem import predict_view as predict_view
from ._problem import reprojection_errors as reprojection_errors
from ._seed import seed_rig as seed_rig
from ._synthetic import DEFAULT_RIG as DEFAULT_RIG
from ._synthetic import chessboard_points as chessboard_points
from ._synthetic import synthetic_capture as synthetic_capture
from ._time_offset import TimeOffsetInfo as TimeOffsetInfo
from ._time_offset import estimate_time_offset as estimate_time_offset
from ._time_offset import interpolate_poses as interpolate_poses
from ._tsai import calibrate_tsai as calibrate_tsai

__all__ = [
    "handeye_images",
    "pair_images_poses",
    "read_image_times",
    "calibrate_images",
    "detect_views",
    "pair_views",
    "MIN_VIEWS",
    "MIN_VIEWS_3D",
    "Calibration",
    "calibrate",
    "HANDEYE_CLOSED_FORMS",
    "HANDEYE_MODES",
    "MIN_HANDEYE_VIEWS",
    "HandEyeResult",
    "HandeyeOptions",
    "calibrate_handeye",
    "consensus_pose",
    "handeye_closed_forms",
    "HANDEYE_ROBOTS",
    "HandEyeCapture",
    "synthetic_handeye",
    "FreeMask",
    "LMInfo",
    "all_free",
    "shared_covariance",
    "solve",
    "Observations",
    "RigParams",
    "predict_view",
    "reprojection_errors",
    "seed_rig",
    "DEFAULT_RIG",
    "chessboard_points",
    "synthetic_capture",
    "calibrate_tsai",
    "TimeOffsetInfo",
    "estimate_time_offset",
    "interpolate_poses",
]
