"""binjax.pick and binjax.base's rigid maps: pixel + depth / plane -> base point, the pick pose,
and the numpy twins the runtime uses, each against an independent reference (OpenCV's
projection and Rodrigues, scipy's rotations, the JAX twins in binjax.lie)."""

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from binjax import base
from binjax.camera import CameraModel
from binjax.errors import InputError
from binjax.lie import T_from_rt
from binjax.pick import pick_pose, point_from_pixel_depth, point_from_pixel_plane

pytestmark = pytest.mark.usefixtures("strict_dtype_promotion")

K = np.array([[800.0, 0, 321.0], [0, 805.0, 239.0], [0, 0, 1]])
DIST = np.array([-0.2, 0.05, 1e-3, -5e-4, 0.01])
CAM = CameraModel("opencv5", np.r_[800.0, 805.0, 321.0, 239.0, DIST], (640, 480))


def _T_base_cam():
    R, _ = cv2.Rodrigues(np.array([0.1, -0.2, 3.0]))
    return base.T_from_Rt(R, [0.4, -0.1, 0.6])


def _points(n=6, seed=8):
    rng = np.random.default_rng(seed)
    return np.c_[rng.uniform(-0.1, 0.1, (n, 2)), rng.uniform(0.3, 0.6, n)]


def _opencv_ray(q):
    x = cv2.undistortPoints(np.asarray(q, np.float64).reshape(1, 1, 2), K, DIST).ravel()
    v = np.r_[x, 1.0]
    return v / np.linalg.norm(v)


def test_point_from_pixel_depth_inverts_opencv_projection():
    p_cam = _points()
    q_px, _ = cv2.projectPoints(p_cam, np.zeros(3), np.zeros(3), K, DIST)
    T = _T_base_cam()
    p_base = point_from_pixel_depth(q_px[:, 0], p_cam[:, 2], CAM, T)
    np.testing.assert_allclose(np.asarray(p_base), base.transform_points(T, p_cam), atol=1e-9)
    one = jax.jit(point_from_pixel_depth)(q_px[0, 0], p_cam[0, 2], CAM, T)
    np.testing.assert_allclose(np.asarray(one), np.asarray(p_base[0]), atol=1e-12)
    with pytest.raises(InputError, match="4x4"):
        point_from_pixel_depth(q_px[:, 0], p_cam[:, 2], CAM, np.eye(3))


def test_point_from_pixel_plane_meets_the_plane():
    p_cam = _points()
    n = np.array([0.1, -0.2, 1.0])
    # a plane through the first point; the other points are moved onto it along their rays
    d = -n @ p_cam[0]
    s = -d / (p_cam @ n)
    on_plane = p_cam * s[:, None]
    q_px, _ = cv2.projectPoints(on_plane, np.zeros(3), np.zeros(3), K, DIST)
    T = _T_base_cam()
    f = jax.vmap(point_from_pixel_plane, in_axes=(0, None, None, None))
    p_base, ok = f(jnp.asarray(q_px[:, 0]), jnp.r_[n, d], CAM, T)
    assert bool(ok.all())
    np.testing.assert_allclose(np.asarray(p_base), base.transform_points(T, on_plane), atol=1e-9)
    # parallel to the plane, and behind the camera: flagged, finite
    # a plane that contains no point of the ray: normal perpendicular to the ray, offset 1 m
    v = _opencv_ray(q_px[0, 0])
    n_par = np.cross(v, [0.0, 1.0, 0.0])
    p_par, ok_par = point_from_pixel_plane(q_px[0, 0], jnp.r_[n_par, 1.0], CAM, T)
    p_bad, ok_back = point_from_pixel_plane(q_px[0, 0], jnp.r_[n, -d], CAM, T)
    assert not bool(ok_back) and np.all(np.isfinite(np.asarray(p_bad)))
    assert not bool(ok_par) and np.all(np.isfinite(np.asarray(p_par)))


@pytest.mark.parametrize("seed", range(4))
def test_pick_pose_matches_its_numpy_twin(seed):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-1, 1, 3)
    yaw = float(rng.uniform(-np.pi, np.pi))
    n = rng.normal(size=3) + [0, 0, 2.0]
    T = np.asarray(jax.jit(pick_pose)(p, yaw, normal_base=n))
    np.testing.assert_allclose(T, base.tool_pose(p, yaw, normal_base=n), atol=1e-12)
    R = T[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R[:, 2], -n / np.linalg.norm(n), atol=1e-12)  # tool z into it


def test_pick_pose_straight_down_is_rz_yaw_flip():
    yaw = 0.7
    Rz = Rotation.from_euler("z", yaw).as_matrix()
    T = np.asarray(pick_pose(jnp.zeros(3), yaw))
    np.testing.assert_allclose(T[:3, :3], Rz @ np.diag([1.0, -1.0, -1.0]), atol=1e-15)
    # a normal along the yaw direction's degenerate case still gives a rotation
    T2 = base.tool_pose(np.zeros(3), 0.0, normal_base=[1.0, 0.0, 0.0])
    np.testing.assert_allclose(T2[:3, :3].T @ T2[:3, :3], np.eye(3), atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_numpy_rigid_maps_match_opencv_scipy_and_lie(seed):
    rng = np.random.default_rng(seed)
    r = rng.normal(size=3) * (1e-9 if seed == 0 else rng.uniform(0.1, 3.0))
    rt = np.r_[r, rng.normal(size=3)]
    T = base.T_from_rt(rt)
    np.testing.assert_allclose(T[:3, :3], cv2.Rodrigues(r)[0], atol=1e-12)
    np.testing.assert_allclose(T, np.asarray(T_from_rt(jnp.asarray(rt))), atol=1e-12)
    rt2 = base.rt_from_T(T)  # angle in [0, pi]: equal to rt up to 2 pi wraps
    assert np.linalg.norm(rt2[:3]) <= np.pi + 1e-12
    np.testing.assert_allclose(base.T_from_rt(rt2), T, atol=1e-12)
    if np.linalg.norm(r) < np.pi:
        np.testing.assert_allclose(rt2, rt, atol=1e-9)
    np.testing.assert_allclose(base.invert_T(T) @ T, np.eye(4), atol=1e-12)
    q = Rotation.from_rotvec(r).as_quat()  # xyzw
    q = q if q[3] >= 0 else -q
    np.testing.assert_allclose(base.quat_xyzw_from_R(T[:3, :3]), q, atol=1e-12)
    np.testing.assert_allclose(base.R_from_quat_wxyz(np.roll(q, 1)), T[:3, :3], atol=1e-12)
    pts = rng.normal(size=(4, 3))
    np.testing.assert_allclose(base.transform_points(T, pts), pts @ T[:3, :3].T + rt[3:])
