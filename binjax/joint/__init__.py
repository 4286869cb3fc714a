"""The joint fit: a stereo rig, its hand-eye chain and the robot's touch-offs in one objective.

``fit_sequential`` runs today's tools in turn (``calibrate``, then ``calibrate_handeye`` with
the intrinsics frozen); ``fit_joint`` minimises one least-squares objective over every
camera, the camera-to-camera pose, the hand-eye, the target's anchor pose, the robot's pose
errors and the touched points, with its covariance carried into each pick
(``RigChain.pick``; ``RigChain.sigma_map`` tabulates it over a box for the runtime).
``read_joint_inputs`` reads the inputs from files (``binjax joint``); ``synthetic_joint``
draws such a problem with known truth.
"""

from .. import _jax  # noqa: F401
from ._files import TOUCH_COLUMNS as TOUCH_COLUMNS
from ._files import read_joint_inputs as read_joint_inputs
from ._files import read_stereo_views as read_stereo_views
from ._files import read_touch_offs as read_touch_offs
from ._fit import MAX_REACH_M as MAX_REACH_M
from ._fit import JointData as JointData
from ._fit import RigChain as RigChain
from ._fit import check_data as check_data
from ._fit import fit_joint as fit_joint
from ._fit import fit_sequential as fit_sequential
from ._model import BLOCKS as BLOCKS
from ._synth import JointTruth as JointTruth
from ._synth import Picks as Picks
from ._synth import synthetic_joint as synthetic_joint

__all__ = [
    "BLOCKS",
    "MAX_REACH_M",
    "TOUCH_COLUMNS",
    "JointData",
    "JointTruth",
    "Picks",
    "RigChain",
    "check_data",
    "fit_joint",
    "fit_sequential",
    "read_joint_inputs",
    "read_stereo_views",
    "read_touch_offs",
    "synthetic_joint",
]
