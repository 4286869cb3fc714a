"""Rigid transforms in numpy (float64), for the runtime and for host-side library code.

The JAX twins (jit / vmap / grad-safe) are in ``binjax.lie``; these are the same maps on
numpy arrays so that the runtime never imports JAX. Conventions (``docs/conventions.md``):
``T_a_b`` (4, 4) maps frame b to frame a (``p_a = R_a_b p_b + t_a_b``); ``rt`` is a
6-vector (rotation vector rad, translation m); quaternions are unit, scalar-first ``wxyz``
with ``w >= 0`` unless a name says ``xyzw``.
"""

import math

import numpy as np


def T_from_Rt(R, t) -> np.ndarray:
    """(..., 4, 4) float64 transforms from (..., 3, 3) rotations and (..., 3) translations (m)."""
    R, t = np.asarray(R, np.float64), np.asarray(t, np.float64)
    T = np.zeros(np.broadcast_shapes(R.shape[:-2], t.shape[:-1]) + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def invert_T(T) -> np.ndarray:
    """``T_b_a`` from ``T_a_b``: (..., 4, 4) float64, the rigid inverse ``[R^T, -R^T t]``."""
    T = np.asarray(T, np.float64)
    R = np.swapaxes(T[..., :3, :3], -1, -2)
    return T_from_Rt(R, -np.einsum("...ij,...j->...i", R, T[..., :3, 3]))


def transform_points(T_a_b, p_b) -> np.ndarray:
    """``p_a = R_a_b p_b + t_a_b`` for points ``p_b`` (..., 3) m; returns (..., 3) float64."""
    T = np.asarray(T_a_b, np.float64)
    return np.asarray(p_b, np.float64) @ T[:3, :3].T + T[:3, 3]


def R_from_rotvec(r) -> np.ndarray:
    """(3, 3) rotation from a rotation vector (3,) rad (Rodrigues; exact at zero)."""
    r = np.asarray(r, np.float64).reshape(3)
    theta = math.sqrt(float(r @ r))
    K = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    if theta < 1e-12:
        return np.eye(3) + K
    K /= theta
    return np.eye(3) + math.sin(theta) * K + (1.0 - math.cos(theta)) * (K @ K)


def rotvec_from_R(R) -> np.ndarray:
    """(3,) rotation vector (rad, angle in [0, pi]) of a (3, 3) rotation, via its quaternion."""
    q = quat_wxyz_from_R(R)
    s = float(np.linalg.norm(q[1:]))
    if s < 1e-15:
        return 2.0 * q[1:]
    return (2.0 * math.atan2(s, q[0]) / s) * q[1:]


def T_from_rt(rt) -> np.ndarray:
    """(4, 4) float64 transform from ``rt`` (rotation vector rad, translation m)."""
    rt = np.asarray(rt, np.float64).reshape(6)
    return T_from_Rt(R_from_rotvec(rt[:3]), rt[3:])


def rt_from_T(T) -> np.ndarray:
    """(6,) ``rt`` (rotation vector rad, translation m) of a (4, 4) or (3, 4) transform."""
    T = np.asarray(T, np.float64)
    return np.concatenate([rotvec_from_R(T[:3, :3]), T[:3, 3]])


def quat_wxyz_from_R(R) -> np.ndarray:
    """(4,) unit quaternion ``[w, x, y, z]`` with ``w >= 0`` of a (3, 3) rotation (Shepperd)."""
    R = np.asarray(R, np.float64)
    tr = float(np.trace(R))
    i = int(np.argmax([tr, R[0, 0], R[1, 1], R[2, 2]]))
    if i == 0:
        w = 0.5 * math.sqrt(max(1.0 + tr, 0.0))
        q = [w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
             (R[1, 0] - R[0, 1]) / (4 * w)]  # fmt: skip
    elif i == 1:
        x = 0.5 * math.sqrt(max(1.0 + R[0, 0] - R[1, 1] - R[2, 2], 0.0))
        q = [(R[2, 1] - R[1, 2]) / (4 * x), x, (R[0, 1] + R[1, 0]) / (4 * x),
             (R[0, 2] + R[2, 0]) / (4 * x)]  # fmt: skip
    elif i == 2:
        y = 0.5 * math.sqrt(max(1.0 - R[0, 0] + R[1, 1] - R[2, 2], 0.0))
        q = [(R[0, 2] - R[2, 0]) / (4 * y), (R[0, 1] + R[1, 0]) / (4 * y), y,
             (R[1, 2] + R[2, 1]) / (4 * y)]  # fmt: skip
    else:
        z = 0.5 * math.sqrt(max(1.0 - R[0, 0] - R[1, 1] + R[2, 2], 0.0))
        q = [(R[1, 0] - R[0, 1]) / (4 * z), (R[0, 2] + R[2, 0]) / (4 * z),
             (R[1, 2] + R[2, 1]) / (4 * z), z]  # fmt: skip
    q = np.asarray(q)
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def R_from_quat_wxyz(q) -> np.ndarray:
    """(3, 3) rotation of a quaternion ``[w, x, y, z]`` (normalised first)."""
    q = np.asarray(q, np.float64)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_xyzw_from_R(R) -> np.ndarray:
    """(4,) unit quaternion in ROS / rerun order ``[x, y, z, w]``, ``w >= 0``."""
    return np.roll(quat_wxyz_from_R(R), -1)


def tool_pose(p_base, yaw_rad: float | int, *, normal_base=(0.0, 0.0, 1.0)) -> np.ndarray:
    """The pick pose ``T_base_tool`` (4, 4) float64: tool z into the surface, x at ``yaw``.

    The tool's z axis is ``-normal`` (it approaches against the outward surface normal,
    base frame); its x axis is the base-frame direction ``(cos yaw, sin yaw, 0)`` projected
    onto the surface's plane (when that direction is along the normal, base y at ``yaw`` is
    used instead); y completes a right-handed frame. With the normal straight up this is
    ``Rz(yaw) @ diag(1, -1, -1)``. The origin is ``p_base`` (m). ``binjax.pick.pick_pose``
    is the JAX twin.
    """
    n = np.asarray(normal_base, np.float64).reshape(3)
    z = -n / np.linalg.norm(n)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    x = np.array([c, s, 0.0])
    x = x - (x @ z) * z
    if np.linalg.norm(x) < 1e-9:
        x = np.array([-s, c, 0.0])
        x = x - (x @ z) * z
    x /= np.linalg.norm(x)
    return T_from_Rt(np.column_stack([x, np.cross(z, x), z]), p_base)
