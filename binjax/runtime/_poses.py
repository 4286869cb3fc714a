"""Pose conventions at the robot link: one 4x4 ``T_base_tool`` (m) <-> a wire vector.

Formats (``HELLO``'s ``pose_format``; see ``docs/protocol.md``):

- ``mm_zyz_deg``: ``[x, y, z, yaw, pitch, roll]``, mm and degrees, Adept V+ convention
  ``R = Rz(yaw) Ry(pitch) Rz(roll)`` (intrinsic Z-Y'-Z''). At pitch 0 or 180 degrees only
  yaw -/+ roll is defined: roll is written as 0 there.
- ``m_quat_xyzw``: ``[x, y, z, qx, qy, qz, qw]``, m, quaternion in ROS order, qw >= 0.
- ``mm_quat_wxyz``: ``[x, y, z, qw, qx, qy, qz]``, mm, quaternion in ABB order, qw >= 0.
- ``m_rotvec``: ``[x, y, z, rx, ry, rz]``, m, rotation vector (rad; UR's; angle in [0, pi]),
  read with OpenCV's Rodrigues.
"""

import math

import cv2
import numpy as np

from ..base import R_from_quat_wxyz, quat_wxyz_from_R
from ..errors import InputError

POSE_FORMATS = ("mm_zyz_deg", "m_quat_xyzw", "mm_quat_wxyz", "m_rotvec")
_LEN = {"mm_zyz_deg": 6, "m_quat_xyzw": 7, "mm_quat_wxyz": 7, "m_rotvec": 6}
_SINGULAR = 1e-12


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _zyz_from_R(R: np.ndarray) -> tuple[float, float, float]:
    sp = math.hypot(R[0, 2], R[1, 2])
    pitch = math.atan2(sp, R[2, 2])
    if sp > _SINGULAR:
        return math.atan2(R[1, 2], R[0, 2]), pitch, math.atan2(R[2, 1], -R[2, 0])
    # gimbal lock: R = Rz(yaw +- roll) Ry(0 or pi); write roll = 0
    if R[2, 2] > 0:
        return math.atan2(R[1, 0], R[0, 0]), 0.0, 0.0
    return math.atan2(-R[1, 0], -R[0, 0]), math.pi, 0.0


def check_pose_format(pose_format: str) -> str:
    """Return ``pose_format`` if it is one of ``POSE_FORMATS``, else raise InputError.

    Args:
        pose_format: a name from ``POSE_FORMATS``.

    Returns:
        The same string.
    """
    if pose_format not in POSE_FORMATS:
        raise InputError(
            f"unknown pose_format {pose_format!r}; use one of {', '.join(POSE_FORMATS)}"
        )
    return pose_format


def pose_to_wire(T_base_tool: np.ndarray, pose_format: str) -> list[float]:
    """A 4x4 pose (m) as the wire vector of ``pose_format`` (see the module docstring).

    Args:
        T_base_tool: (4, 4) float64 rigid transform, tool frame -> base frame, metres.
        pose_format: one of ``POSE_FORMATS``.

    Returns:
        list of 6 or 7 Python floats (mm or m; degrees, quaternion or rotation vector rad).
    """
    check_pose_format(pose_format)
    T = np.asarray(T_base_tool, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"T_base_tool must be a finite 4x4 matrix, got shape {T.shape}")
    R, t = T[:3, :3], T[:3, 3]
    if pose_format == "mm_zyz_deg":
        return [*(1000.0 * t).tolist(), *np.degrees(_zyz_from_R(R)).tolist()]
    q = quat_wxyz_from_R(R)
    if pose_format == "m_rotvec":
        # from the quaternion: accurate up to angle pi, where cv2.Rodrigues loses digits
        s = float(np.linalg.norm(q[1:]))
        r = q[1:] * (2.0 * math.atan2(s, q[0]) / s) if s > 1e-300 else 2.0 * q[1:]
        return [*t.tolist(), *r.tolist()]
    if pose_format == "m_quat_xyzw":
        return [*t.tolist(), *q[[1, 2, 3, 0]].tolist()]
    return [*(1000.0 * t).tolist(), *q.tolist()]


def pose_from_wire(values, pose_format: str) -> np.ndarray:
    """The 4x4 pose (m) of a wire vector in ``pose_format`` (inverse of ``pose_to_wire``).

    Args:
        values: 6 or 7 numbers as ``pose_format`` defines them.
        pose_format: one of ``POSE_FORMATS``.

    Returns:
        (4, 4) float64 ``T_base_tool`` in metres.
    """
    check_pose_format(pose_format)
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    if v.size != _LEN[pose_format] or not np.all(np.isfinite(v)):
        raise InputError(f"{pose_format} needs {_LEN[pose_format]} finite numbers, got {values!r}")
    T = np.eye(4)
    if pose_format == "mm_zyz_deg":
        y, p, r = np.radians(v[3:])
        T[:3, :3] = _rz(y) @ _ry(p) @ _rz(r)
        T[:3, 3] = v[:3] / 1000.0
    elif pose_format == "m_rotvec":
        T[:3, :3] = cv2.Rodrigues(v[3:].reshape(3, 1))[0]
        T[:3, 3] = v[:3]
    elif pose_format == "m_quat_xyzw":
        T[:3, :3] = R_from_quat_wxyz(v[[6, 3, 4, 5]])
        T[:3, 3] = v[:3]
    else:
        T[:3, :3] = R_from_quat_wxyz(v[3:])
        T[:3, 3] = v[:3] / 1000.0
    return T


def legacy_line(T_base_tool: np.ndarray) -> str:
    """The legacy text-mode pick line ``x,y,z,yaw,pitch,roll`` (mm, degrees ZYZ), no newline.

    Args:
        T_base_tool: (4, 4) float64 pose, metres.

    Returns:
        str with six comma-separated numbers, 6 decimals each.
    """
    return ",".join(f"{v:.6f}" for v in pose_to_wire(T_base_tool, "mm_zyz_deg"))
