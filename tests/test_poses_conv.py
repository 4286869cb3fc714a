"""Pose conventions of the robot link against scipy's Rotation and OpenCV's Rodrigues."""

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from binjax.errors import InputError
from binjax.runtime import POSE_FORMATS, legacy_line, pose_from_wire, pose_to_wire


def _poses(n=100, seed=0):
    rng = np.random.default_rng(seed)
    Rs = list(Rotation.random(n, random_state=seed).as_matrix())
    # the picks' own case: tool z straight down (ZYZ pitch = 180 deg, gimbal lock), and near it
    for yaw in rng.uniform(-np.pi, np.pi, 10):
        Rs.append(Rotation.from_euler("z", yaw).as_matrix() @ np.diag([1.0, -1.0, -1.0]))
    for tiny in (1e-7, 1e-10, 1e-13):
        Rs.append(Rotation.from_euler("ZYZ", [0.3, np.pi - tiny, -0.2]).as_matrix())
        Rs.append(Rotation.from_euler("ZYZ", [0.3, tiny, -0.2]).as_matrix())
    Rs.append(np.eye(3))
    Rs.append(Rotation.from_rotvec([0, 0, np.pi]).as_matrix())
    out = []
    for R in Rs:
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = rng.uniform(-1, 1, 3)
        out.append(T)
    return out


def _scipy_to_wire(T, fmt):
    r = Rotation.from_matrix(T[:3, :3])
    t = T[:3, 3]
    if fmt == "mm_zyz_deg":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # scipy's gimbal-lock notice
            return np.r_[1000 * t, r.as_euler("ZYZ", degrees=True)]
    if fmt == "m_quat_xyzw":
        return np.r_[t, r.as_quat()]
    if fmt == "mm_quat_wxyz":
        return np.r_[1000 * t, np.roll(r.as_quat(), 1)]
    return np.r_[t, r.as_rotvec()]


def _scipy_from_wire(v, fmt):
    v = np.asarray(v)
    T = np.eye(4)
    if fmt == "mm_zyz_deg":
        T[:3, :3] = Rotation.from_euler("ZYZ", v[3:], degrees=True).as_matrix()
        T[:3, 3] = v[:3] / 1000
    elif fmt == "m_quat_xyzw":
        T[:3, :3] = Rotation.from_quat(v[3:]).as_matrix()
        T[:3, 3] = v[:3]
    elif fmt == "mm_quat_wxyz":
        T[:3, :3] = Rotation.from_quat(np.roll(v[3:], -1)).as_matrix()
        T[:3, 3] = v[:3] / 1000
    else:
        T[:3, :3] = Rotation.from_rotvec(v[3:]).as_matrix()
        T[:3, 3] = v[:3]
    return T


@pytest.mark.parametrize("fmt", POSE_FORMATS)
def test_round_trip_against_scipy(fmt):
    for T in _poses():
        wire = pose_to_wire(T, fmt)
        # ours -> scipy's reading of the same numbers gives the same pose
        np.testing.assert_allclose(_scipy_from_wire(wire, fmt), T, atol=1e-9)
        # scipy's numbers -> our reading gives the same pose (scipy's own Euler extraction
        # calls pitch within ~1e-7 rad of 0 / pi gimbal lock and loses ~1e-7 there)
        np.testing.assert_allclose(pose_from_wire(_scipy_to_wire(T, fmt), fmt), T, atol=1e-6)
        np.testing.assert_allclose(pose_from_wire(wire, fmt), T, atol=1e-12)


def test_quaternions_match_scipy_up_to_sign_and_are_canonical():
    for T in _poses(seed=1):
        q = np.asarray(pose_to_wire(T, "m_quat_xyzw")[3:])
        ref = Rotation.from_matrix(T[:3, :3]).as_quat()
        assert q[3] >= 0
        np.testing.assert_allclose(q, ref * np.sign(ref[3] or 1.0), atol=1e-12)
        wxyz = pose_to_wire(T, "mm_quat_wxyz")[3:]
        np.testing.assert_allclose(wxyz, np.roll(q, 1), atol=1e-15)


def test_rotvec_is_opencv_rodrigues():
    import cv2

    for T in _poses(seed=2):
        r = np.asarray(pose_to_wire(T, "m_rotvec")[3:])
        assert np.linalg.norm(r) <= np.pi + 1e-12
        np.testing.assert_allclose(cv2.Rodrigues(r)[0], T[:3, :3], atol=1e-12)
        if np.linalg.norm(r) < 3.0:  # away from pi, where Rodrigues' own inverse is exact
            np.testing.assert_allclose(r, cv2.Rodrigues(T[:3, :3])[0].ravel(), atol=1e-10)


def test_zyz_hand_checked():
    # tool z down, x along base +y: R = Rz(90) Rx(180) = Rz(270) Ry(180): yaw 270 ~ -90
    T = np.eye(4)
    T[:3, :3] = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    T[:3, 3] = [0.4, 0.01, 0.05]
    x, y, z, yaw, pitch, roll = pose_to_wire(T, "mm_zyz_deg")
    np.testing.assert_allclose([x, y, z], [400, 10, 50], atol=1e-12)
    assert abs(pitch - 180) < 1e-9 and roll == 0.0 and abs(((yaw + 90) + 180) % 360 - 180) < 1e-9
    assert legacy_line(T).split(",")[:3] == ["400.000000", "10.000000", "50.000000"]


def test_bad_input():
    with pytest.raises(InputError, match="pose_format"):
        pose_to_wire(np.eye(4), "mm_xyz_rad")
    with pytest.raises(InputError, match="7 finite"):
        pose_from_wire([1, 2, 3, 4, 5, 6], "m_quat_xyzw")
    with pytest.raises(InputError, match="finite"):
        pose_to_wire(np.full((4, 4), np.nan), "m_rotvec")
