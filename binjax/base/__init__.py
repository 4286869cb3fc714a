"""binjax's JAX-free base: what the deployable runtime and the JAX library share. numpy only.

- lens-model tables (names, parameter counts, mrcal spellings);
- the Hema pipeline's JSON config schema, defaults, presets and weight checks;
- rigid transforms, Rodrigues and quaternions on numpy arrays (``binjax.lie`` has the JAX
  twins);
- the pick success rules (``judge_pick``; ``judge_suction`` for tilted faces);
- the rule that a command's output never is, holds or lies inside one of its inputs.

Importing it never loads JAX, OpenCV or the robot link (``tests/test_architecture.py``).
"""

from ._hema_config import DEFAULT_CONFIG as DEFAULT_CONFIG
from ._hema_config import LEVELS as LEVELS
from ._hema_config import PRESETS as PRESETS
from ._hema_config import check_weights_np as check_weights_np
from ._hema_config import normalize_config as normalize_config
from ._lensmodels import LENSMODELS as LENSMODELS
from ._lensmodels import NUM_DISTORTION as NUM_DISTORTION
from ._lensmodels import LensModelError as LensModelError
from ._lensmodels import check_lensmodel as check_lensmodel
from ._lensmodels import lensmodel_from_mrcal as lensmodel_from_mrcal
from ._lensmodels import mrcal_lensmodel as mrcal_lensmodel
from ._lensmodels import num_intrinsics as num_intrinsics
from ._paths import check_not_input as check_not_input
from ._paths import input_paths as input_paths
from ._rigid import R_from_quat_wxyz as R_from_quat_wxyz
from ._rigid import R_from_rotvec as R_from_rotvec
from ._rigid import T_from_Rt as T_from_Rt
from ._rigid import T_from_rt as T_from_rt
from ._rigid import invert_T as invert_T
from ._rigid import quat_wxyz_from_R as quat_wxyz_from_R
from ._rigid import quat_xyzw_from_R as quat_xyzw_from_R
from ._rigid import rotvec_from_R as rotvec_from_R
from ._rigid import rt_from_T as rt_from_T
from ._rigid import tool_pose as tool_pose
from ._rigid import transform_points as transform_points
from ._success import CUP_MAX_TILT_RAD as CUP_MAX_TILT_RAD
from ._success import CUP_RADIUS_M as CUP_RADIUS_M
from ._success import Z_TOL_M as Z_TOL_M
from ._success import check_pick as check_pick
from ._success import judge_pick as judge_pick
from ._success import judge_suction as judge_suction

__all__ = [
    "DEFAULT_CONFIG",
    "LEVELS",
    "PRESETS",
    "check_weights_np",
    "normalize_config",
    "LENSMODELS",
    "NUM_DISTORTION",
    "LensModelError",
    "check_lensmodel",
    "lensmodel_from_mrcal",
    "mrcal_lensmodel",
    "num_intrinsics",
    "check_not_input",
    "input_paths",
    "R_from_quat_wxyz",
    "R_from_rotvec",
    "T_from_Rt",
    "T_from_rt",
    "invert_T",
    "quat_wxyz_from_R",
    "quat_xyzw_from_R",
    "rotvec_from_R",
    "rt_from_T",
    "tool_pose",
    "transform_points",
    "CUP_MAX_TILT_RAD",
    "CUP_RADIUS_M",
    "Z_TOL_M",
    "check_pick",
    "judge_pick",
    "judge_suction",
]
