"""binjax.calib time offsets: SLERP pose interpolation and the offset between pose streams."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from binjax.calib import TimeOffsetInfo, estimate_time_offset, interpolate_poses
from binjax.errors import InputError

ETHZ = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
ETHZ = ETHZ / "ethz_handeye_robot_arm_poses"
HAND_CSV = "robot_arm_complete_bag_color_and_ir_base_link_sr300_hinge.csv"
CAM_CSV = "robot_arm_complete_bag_color_and_ir_target_ir.csv"


def _T(rotvec, p):
    rotvec, p = np.atleast_2d(rotvec), np.atleast_2d(p)
    T = np.tile(np.eye(4), (len(rotvec), 1, 1))
    T[:, :3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    T[:, :3, 3] = p
    return T


def _hand(t, seed):
    """T_base_hand(t): a smooth motion, sums of sines in the rotation vector and position."""
    rng = np.random.default_rng(seed)
    f = rng.uniform(0.05, 0.4, (3, 3))
    a = rng.uniform(0.2, 0.6, (3, 3))
    phase = rng.uniform(0, 2 * np.pi, (3, 3))
    rv = sum(a[i] * np.sin(2 * np.pi * f[i] * t[:, None] + phase[i]) for i in range(3))
    p = 0.1 * np.sin(2 * np.pi * 0.1 * t[:, None] + [0.0, 1.0, 2.0]) + [0.5, 0.1, 0.6]
    return _T(rv + [0.1, 2.5, 0.3], p)


def _streams(offset_s, *, seed=0, duration_s=40.0, noise_rad=0.0, noise_m=0.0):
    """Hand in base at 50 Hz; camera in target at ~30 Hz (jittered), stamped offset_s early."""
    rng = np.random.default_rng(seed + 100)
    t_a = np.arange(0.0, duration_s, 1 / 50)
    t_true = np.arange(0.37, duration_s - 0.4, 1 / 30)
    t_true = t_true + rng.normal(0, 1e-3, t_true.shape)
    X = _T([0.3, -0.2, 1.0], [0.05, 0.02, 0.1])[0]  # T_hand_cam
    T_target_base = _T([2.0, 0.1, -0.5], [0.3, -0.5, 0.2])[0]
    T_target_cam = T_target_base @ _hand(t_true, seed) @ X
    if noise_rad:
        n = len(t_true)
        T_target_cam = T_target_cam @ _T(
            rng.normal(0, noise_rad, (n, 3)), rng.normal(0, noise_m, (n, 3))
        )
    # t_b + offset_s = the true time, on a's clock
    return t_a, _hand(t_a, seed), t_true - offset_s, T_target_cam


# ---------------------------------------------------------------- interpolation


def test_slerp_matches_scipy():
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.01, 0.05, 30))
    T = _T(Rotation.random(30, random_state=1).as_rotvec(), rng.normal(size=(30, 3)))
    tq = np.sort(rng.uniform(t[0], t[-1], 500))
    tq[:2] = t[0], t[-1]  # both ends are inside
    got = interpolate_poses(tq, t, T)
    ref = Slerp(t, Rotation.from_matrix(T[:, :3, :3]))(tq).as_matrix()
    np.testing.assert_allclose(got[:, :3, :3], ref, rtol=0, atol=1e-12)
    for k in range(3):
        np.testing.assert_allclose(got[:, k, 3], np.interp(tq, t, T[:, k, 3]), atol=1e-12)
    np.testing.assert_array_equal(got[:, 3], np.tile([0, 0, 0, 1], (500, 1)))
    # at the samples, the samples
    np.testing.assert_allclose(interpolate_poses(t, t, T), T, rtol=0, atol=1e-12)


def test_slerp_takes_the_short_arc_and_constant_speed():
    t = np.array([0.0, 1.0])
    T = _T([[0, 0, 0], [0, 0, 3.0]], [[0, 0, 0], [1, 2, 3]])  # 3 rad about z
    got = interpolate_poses(np.linspace(0, 1, 11), t, T)
    angles = Rotation.from_matrix(got[:, :3, :3]).as_rotvec()[:, 2]
    np.testing.assert_allclose(angles, np.linspace(0, 3.0, 11), atol=1e-12)
    T2 = _T([[0, 0, 0], [0, 0, 4.0]], [[0, 0, 0], [0, 0, 0]])  # 4 rad = -2.28 rad the short way
    mid = interpolate_poses(0.5, t, T2)[0]
    assert Rotation.from_matrix(mid[:3, :3]).as_rotvec()[2] == pytest.approx((4 - 2 * np.pi) / 2)


def test_outside_the_range():
    t = np.array([0.0, 1.0, 2.0])
    T = _T(np.zeros((3, 3)), np.zeros((3, 3)))
    got = interpolate_poses([-0.1, 0.5, 2.1], t, T)
    assert np.isnan(got[0]).all() and np.isnan(got[2]).all() and np.isfinite(got[1]).all()
    with pytest.raises(InputError, match=r"time 2\.1 s is outside the poses' range"):
        interpolate_poses([0.5, 2.1], t, T, outside="raise")
    with pytest.raises(InputError, match="strictly increasing"):
        interpolate_poses([0.5], t[::-1], T)
    with pytest.raises(InputError, match="outside must be"):
        interpolate_poses([0.5], t, T, outside="clamp")


# ---------------------------------------------------------------- time offset


@pytest.mark.parametrize("offset_s", [0.0123, -0.4567, 0.25])
def test_recovers_a_known_offset_50hz_30hz(offset_s):
    t_a, T_a, t_b, T_b = _streams(offset_s, noise_rad=1e-3, noise_m=1e-3)
    est, info = estimate_time_offset(t_a, T_a, t_b, T_b)
    assert isinstance(info, TimeOffsetInfo)
    assert abs(est - offset_s) < 1e-3, f"error {1e3 * (est - offset_s):.3f} ms"
    assert abs(info.offset_correlation_s - offset_s) < 5e-3
    assert info.correlation > 0.99 and info.interpolated == "a"
    assert info.applies_to == "t_b + offset_s aligns with t_a"
    # swapping the streams negates the offset (and interpolates the other one)
    est_ba, info_ba = estimate_time_offset(t_b, T_b, t_a, T_a)
    assert abs(est_ba + offset_s) < 1e-3 and info_ba.interpolated == "b"
    # inverting a stream does not change the angles used
    est_inv, _ = estimate_time_offset(t_a, T_a, t_b, np.linalg.inv(T_b))
    assert est_inv == pytest.approx(est, abs=1e-6)


def test_noise_free_offset_is_exact():
    t_a, T_a, t_b, T_b = _streams(0.1)
    est, info = estimate_time_offset(t_a, T_a, t_b, T_b)
    assert abs(est - 0.1) < 1e-4
    assert info.residual_rms_rad < 1e-4


def test_bad_streams_raise():
    t_a, T_a, t_b, T_b = _streams(0.8)
    with pytest.raises(InputError, match="edge of the range searched"):
        estimate_time_offset(t_a, T_a, t_b, T_b, max_offset_s=0.3)
    still = np.tile(np.eye(4), (len(t_b), 1, 1))
    with pytest.raises(InputError, match="unobservable"):
        estimate_time_offset(t_a, T_a, t_b, still)
    with pytest.raises(InputError, match="overlap"):
        estimate_time_offset(t_a[:100], T_a[:100], t_b[-100:], T_b[-100:])
    with pytest.raises(InputError, match=r"\(N,\) and poses \(N, 4, 4\)"):
        estimate_time_offset(t_a, T_a[:-1], t_b, T_b)
    with pytest.raises(InputError, match="window_s"):
        estimate_time_offset(t_a, T_a, t_b, T_b, window_s=0.01)
    with pytest.raises(InputError, match="max_offset_s"):
        estimate_time_offset(t_a, T_a, t_b, T_b, max_offset_s=-1.0)


def test_ethz_offset_is_stable_between_halves():
    if not ETHZ.is_dir():
        pytest.skip(f"real data not found at {ETHZ}")
    from binjax.io import read_pose_csv

    t_a, T_base_hand = read_pose_csv(ETHZ / HAND_CSV)  # 50 Hz
    t_b, T_target_cam = read_pose_csv(ETHZ / CAM_CSV)  # ~30 Hz, camera in target
    T_cam_target = np.linalg.inv(T_target_cam)  # the README: invert to get target -> camera
    max_offset_s = 1.0
    est, info = estimate_time_offset(t_a, T_base_hand, t_b, T_cam_target, max_offset_s=max_offset_s)
    mid = 0.5 * (max(t_a[0], t_b[0]) + min(t_a[-1], t_b[-1]))
    halves = []
    for keep_a, keep_b in (
        (t_a < mid + max_offset_s, t_b < mid),
        (t_a > mid - max_offset_s, t_b >= mid),
    ):
        e, _ = estimate_time_offset(
            t_a[keep_a],
            T_base_hand[keep_a],
            t_b[keep_b],
            T_cam_target[keep_b],
            max_offset_s=max_offset_s,
        )
        halves.append(e)
    print(
        f"ETHZ time offset: t_cam + {1e3 * est:.2f} ms aligns with t_hand (halves"
        f" {1e3 * halves[0]:.2f} / {1e3 * halves[1]:.2f} ms; correlation {info.correlation:.3f},"
        f" angle residual {np.degrees(info.residual_rms_rad):.3f} deg RMS,"
        f" {info.n_inliers}/{info.n_pairs} pairs)"
    )
    assert abs(est) < max_offset_s
    assert abs(halves[0] - halves[1]) < 0.010
    assert abs(est - np.mean(halves)) < 0.010
    assert info.correlation > 0.9
