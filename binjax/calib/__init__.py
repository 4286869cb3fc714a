"""Camera calibration: N-camera rigs from target observations, one structured LM solve.

Parameters live in one pytree (``RigParams``); ``solve`` is pure JAX (jit / vmap over
problems); ``calibrate`` adds OpenCV seeds, outlier rejection, covariance and reports.
"""

from .. import _jax  # noqa: F401
from ._calibrate import MIN_VIEWS as MIN_VIEWS
from ._calibrate import Calibration as Calibration
from ._calibrate import calibrate as calibrate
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

__all__ = [
    "MIN_VIEWS",
    "Calibration",
    "calibrate",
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
    "TimeOffsetInfo",
    "estimate_time_offset",
    "interpolate_poses",
]
