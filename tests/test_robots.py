"""Synthetic robots (binjax.synth._robots): SCARA kinematics and constraint, arm tilts,
encoder-noise statistics, and capture trajectories that keep the target in view."""

import math

import cv2
import jax
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from binjax.errors import InputError
from binjax.synth._rigs import rig
from binjax.synth._robots import (
    SCARA_LINKS_M,
    EncoderNoise,
    add_encoder_noise,
    calibration_trajectory,
    outline_points,
    scara_fk,
    scara_ik,
)
from binjax.targets import load_target

CHESS = "chessboard_9x6_25mm"


def _random_scara_joints(key, n):
    k = jax.random.split(key, 4)
    t1 = jax.random.uniform(k[0], (n,), minval=-1.5, maxval=1.5)
    t2 = jax.random.uniform(k[1], (n,), minval=0.3, maxval=2.5)
    d3 = jax.random.uniform(k[2], (n,), minval=0.1, maxval=0.8)
    t4 = jax.random.uniform(k[3], (n,), minval=-3.0, maxval=3.0)
    return np.stack([t1, t2, d3, t4], axis=1)


def test_scara_fk_matches_planar_geometry_and_ik_inverts_it():
    j = _random_scara_joints(jax.random.key(0), 200)
    T = np.asarray(scara_fk(j))
    a1, a2 = SCARA_LINKS_M
    # Independent reference: the elbow and wrist positions by complex numbers.
    wrist = a1 * np.exp(1j * j[:, 0]) + a2 * np.exp(1j * (j[:, 0] + j[:, 1]))
    np.testing.assert_allclose(T[:, 0, 3], wrist.real, atol=1e-12)
    np.testing.assert_allclose(T[:, 1, 3], wrist.imag, atol=1e-12)
    R_ref = Rotation.from_euler(
        "ZX", np.stack([j[:, 0] + j[:, 1] + j[:, 3], np.full(200, np.pi)], 1)
    )
    np.testing.assert_allclose(T[:, :3, :3], R_ref.as_matrix(), atol=1e-12)
    back = np.asarray(scara_ik(T))
    np.testing.assert_allclose(back[:, :3], j[:, :3], atol=1e-9)
    dt4 = np.angle(np.exp(1j * (back[:, 3] - j[:, 3])))
    np.testing.assert_allclose(dt4, 0, atol=1e-9)


@pytest.mark.parametrize("rig_name", ["stereo70", "fixed800"])
def test_scara_trajectory_is_vertical_yaw_only_and_in_view(rig_name):
    r = rig(rig_name)
    traj = calibration_trajectory(jax.random.key(1), r, CHESS, robot="scara4", n=12)
    noisy = np.asarray(add_encoder_noise(jax.random.key(2), traj.T_base_flange, robot="scara4"))
    for T in (traj.T_base_flange, noisy):
        # Flange z exactly vertical (pointing down), x and y horizontal: rotation is a yaw.
        np.testing.assert_allclose(T[:, :3, 2], np.tile([0.0, 0.0, -1.0], (12, 1)), atol=1e-12)
        np.testing.assert_allclose(T[:, 2, :3], np.tile([0.0, 0.0, -1.0], (12, 1)), atol=1e-12)
        euler = Rotation.from_matrix(T[:, :3, :3] @ np.diag([1.0, -1.0, -1.0])).as_euler("ZYX")
        np.testing.assert_allclose(euler[:, 1:], 0.0, atol=1e-9)
    # Motion uses x, y, z and yaw: all four vary.
    xyz = traj.T_base_flange[:, :3, 3]
    yaw = np.arctan2(traj.T_base_flange[:, 1, 0], traj.T_base_flange[:, 0, 0])
    assert (xyz.std(axis=0) > 0.005).all() and yaw.std() > math.radians(5)
    _assert_in_view(r, traj)


def _assert_in_view(r, traj, target=CHESS):
    """Every target point and outline corner inside both images (cv2.projectPoints)."""
    t = load_target(target)
    pts = np.concatenate([t.points, outline_points(t)])
    for cam in r.cameras:
        rt = np.asarray(cam.rt_cam_ref)
        T_c0 = np.eye(4)
        T_c0[:3, :3] = cv2.Rodrigues(rt[:3])[0]
        T_c0[:3, 3] = rt[3:]
        W, H = cam.imagersize
        for T in traj.T_cam0_target:
            Tk = T_c0 @ T
            q, _ = cv2.projectPoints(pts, cv2.Rodrigues(Tk[:3, :3])[0], Tk[:3, 3], cam.K,
                                     cam.distortion)  # fmt: skip
            q = q.reshape(-1, 2)
            assert (q >= 0).all() and (q[:, 0] < W).all() and (q[:, 1] < H).all()
            assert ((pts @ Tk[:3, :3].T + Tk[:3, 3])[:, 2] > 0).all()


def test_arm6_trajectory_covers_tilts_distances_and_stays_in_view():
    r = rig("stereo70")
    traj = calibration_trajectory(jax.random.key(3), r, CHESS, robot="arm6", n=40)
    n_cam = traj.T_cam0_target[:, :3, 2]  # board normal (into the board) in camera 0
    tilt = np.degrees(np.arccos(np.clip(n_cam[:, 2], -1, 1)))
    assert tilt.max() > 25 and tilt.max() <= 35.5
    assert (tilt > 15).mean() >= 0.4  # most views are tilted, as a good capture
    # Tilted both ways about both image axes.
    assert (n_cam[:, 0] > 0.2).any() and (n_cam[:, 0] < -0.2).any()
    assert (n_cam[:, 1] > 0.2).any() and (n_cam[:, 1] < -0.2).any()
    d = traj.T_cam0_target[:, 2, 3]
    assert d.max() - d.min() > 0.08
    _assert_in_view(r, traj)
    # The chain closes: base <- flange <- cam0 <- target equals the fixed target pose.
    chain = traj.T_base_flange @ traj.T_mount_cam0 @ traj.T_cam0_target
    np.testing.assert_allclose(
        chain, np.broadcast_to(traj.T_anchor_target, chain.shape), atol=1e-12
    )


def test_eye_to_hand_trajectory_closes_the_chain():
    r = rig("fixed800")
    traj = calibration_trajectory(jax.random.key(4), r, CHESS, robot="arm6", n=10)
    assert traj.mode == "eye-to-hand"
    np.testing.assert_allclose(traj.T_base_cam0, np.broadcast_to(r.T_mount_cam0, (10, 4, 4)))
    lhs = r.T_mount_cam0 @ traj.T_cam0_target
    rhs = traj.T_base_flange @ traj.T_anchor_target
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)
    _assert_in_view(r, traj)


def _rate_within(x, sigma):
    return float(np.mean(np.abs(x) <= sigma))


def test_arm6_encoder_noise_matches_its_model():
    """Pose-space noise: each flange-frame rotation-vector and translation component is
    N(0, sigma^2). Checked on 3000 poses: std within 5 %, mean within 4 standard errors,
    the 1-sigma rate 68.3 % +- 2.5 %."""
    n, noise = 3000, EncoderNoise(rot_deg=0.05, trans_mm=0.3)
    j = _random_scara_joints(jax.random.key(5), n)  # any poses will do
    T = np.array(scara_fk(j))
    T[:, :3, :3] = Rotation.random(n, random_state=0).as_matrix()
    Tn = np.asarray(add_encoder_noise(jax.random.key(6), T, robot="arm6", noise=noise))
    dT = np.linalg.inv(T) @ Tn
    dr = Rotation.from_matrix(dT[:, :3, :3]).as_rotvec()
    dt = dT[:, :3, 3]
    for x, sig in ((dr, math.radians(noise.rot_deg)), (dt, 1e-3 * noise.trans_mm)):
        x = x.ravel()
        assert abs(x.std() / sig - 1) < 0.05
        assert abs(x.mean()) < 4 * sig / math.sqrt(x.size)
        assert abs(_rate_within(x, sig) - 0.6827) < 0.025


def test_scara_encoder_noise_matches_its_model():
    """Joint-space noise: IK of the reported poses differs from the true joints by
    N(0, joint_deg^2) (theta1, theta2, theta4) and N(0, d3_mm^2) (d3)."""
    n, noise = 3000, EncoderNoise(joint_deg=0.02, d3_mm=0.1)
    j = _random_scara_joints(jax.random.key(7), n)
    Tn = np.asarray(add_encoder_noise(jax.random.key(8), scara_fk(j), robot="scara4", noise=noise))
    dj = np.asarray(scara_ik(Tn)) - j
    dj[:, 3] = np.angle(np.exp(1j * dj[:, 3]))
    sig = np.array([math.radians(noise.joint_deg)] * 2 + [1e-3 * noise.d3_mm])
    sig = np.append(sig, math.radians(noise.joint_deg))
    for c in range(4):
        assert abs(dj[:, c].std() / sig[c] - 1) < 0.06, c
        assert abs(dj[:, c].mean()) < 4 * sig[c] / math.sqrt(n), c
        assert abs(_rate_within(dj[:, c], sig[c]) - 0.6827) < 0.03, c


def test_bad_robot_and_counts_raise_input_error():
    r = rig("stereo70")
    with pytest.raises(InputError, match="unknown robot"):
        calibration_trajectory(jax.random.key(0), r, CHESS, robot="puma", n=3)
    with pytest.raises(InputError, match="positive integer"):
        calibration_trajectory(jax.random.key(0), r, CHESS, robot="arm6", n=0)
    with pytest.raises(InputError, match="unknown robot"):
        add_encoder_noise(jax.random.key(0), np.eye(4)[None], robot="delta")
