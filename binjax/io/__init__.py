"""Camera files: mrcal ``.cameramodel``, OpenCV FileStorage YAML, ROS ``camera_info`` YAML and
ViSP camera XML (read only).

Every reader returns ``binjax.camera.CameraModel`` (intrinsics ``[fx, fy, cx, cy,
*distortion]`` in OpenCV order, ``imagersize`` (width, height) px, ``rt_cam_ref`` rad / m
mapping the reference frame into the camera) and raises ``binjax.errors.InputError`` for a
missing, unparsable or incomplete file. Every writer replaces its file atomically.

Robot poses: ``read_robot_poses`` (ViSP, 4x4 matrices, time-stamped CSV) returns
``T_base_flange`` (N, 4, 4) in metres; ``read_pose_csv`` keeps the time stamps.

Stereo benchmarks: ``read_middlebury_calib`` (Middlebury 2014 ``calib.txt``) and ``read_pfm``
(its ground-truth disparities).
"""

from ._cameramodel import read_cameramodel as read_cameramodel
from ._cameramodel import write_cameramodel as write_cameramodel
from ._common import atomic_write_text as atomic_write_text
from ._middlebury import read_middlebury_calib as read_middlebury_calib
from ._middlebury import read_pfm as read_pfm
from ._opencv_yaml import read_opencv_yaml as read_opencv_yaml
from ._opencv_yaml import write_opencv_yaml as write_opencv_yaml
from ._poses import POSE_FORMATS as POSE_FORMATS
from ._poses import read_pose_csv as read_pose_csv
from ._poses import read_robot_poses as read_robot_poses
from ._poses import write_robot_poses as write_robot_poses
from ._ros import read_ros_camera_info as read_ros_camera_info
from ._ros import write_ros_camera_info as write_ros_camera_info
from ._visp import read_visp_camera as read_visp_camera

__all__ = [
    "atomic_write_text",
    "read_middlebury_calib",
    "read_pfm",
    "read_cameramodel",
    "write_cameramodel",
    "read_opencv_yaml",
    "write_opencv_yaml",
    "read_ros_camera_info",
    "write_ros_camera_info",
    "read_visp_camera",
    "POSE_FORMATS",
    "read_pose_csv",
    "read_robot_poses",
    "write_robot_poses",
]
