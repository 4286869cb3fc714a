"""``binjax.experiments._rigcal.calibrate_rig``: a rig and its hand-eye as binjax calibrates
them from rendered captures, against the renderer's truth, and the Hema locator through it.

The truth is independent of the calibration: the renderer's rig (``rig("stereo70")``: its
cameras and ``T_mount_cam0`` = ``T_flange_cam0``) made the images; the calibration only sees
the detected board corners and the flange poses the robot reported (encoder noise).

Each calibration is the Hema QUICK configs' own (``calibrate_rig_cached`` with seed 0: the
Worlds below get the same objects back): 10 views, supersample 2, ``charuco_7x5_30mm``,
opencv4, the robot's pose accuracy (``robot_pose_sigma``).

(a) arm6 (eye-in-hand): baseline error <= 0.5 mm, hand-eye <= 2 mm and <= 0.2 deg. Measured
    with keys 0-7: baseline 0.005-0.05 mm, hand-eye 0.13-0.60 mm and 0.018-0.116 deg (key 0:
    0.039 mm, 0.551 mm, 0.023 deg).
(b) scara4 (eye-in-hand; the pair from a bench capture on an arm6, the hand-eye's vertical
    from the touch-off of the board, ``target_height_m``): hand-eye <= 1.5 mm and <= 0.3
    deg. Measured with keys 0-7: 0.07-0.64 mm and 0.025-0.097 deg (key 0: 0.069 mm, 0.067
    deg). The bound is about 2.5 times the worst measured translation and 3 times the
    rotation: the SCARA turns only about the vertical, +-25 deg (``VIEW_ROLL_DEG``), so the
    horizontal hand-eye translation rests on small rotations (its error grows as 1 / angle),
    and the vertical on the board's height and camera 0's depth of the board (0.5 px of
    focal length error in 520: about 0.4 mm at 0.4 m). Without the bench capture (the
    SCARA's own views for the intrinsics) keys 0-3 gave 0.4-4.9 mm: its yaw-only views
    leave focal length and principal point 4-6 px off.
(c) a Hema World (QUICK, 256 x 192 renders) locating one pile frame through the calibrated
    rig picks within 2 mm (base frame) of the same frame located through the true rig.
"""

import dataclasses
import time

import jax
import numpy as np
import pytest

from binjax.errors import InputError
from binjax.experiments import hema, hema_cobra, hema_scara
from binjax.experiments._rigcal import calibrate_rig, calibrate_rig_cached, robot_pose_sigma
from binjax.experiments.hema._settings import check_settings
from binjax.experiments.hema._world import locate_binjax
from binjax.synth import random_pile, rig

KW = dict(rig="stereo70", mode="eye-in-hand", target="charuco_7x5_30mm", n_views=10,
          supersample=2, lensmodel="opencv4")  # fmt: skip


def _cal(robot):
    t0 = time.perf_counter()
    c = calibrate_rig_cached(0, robot=robot, pose_sigma=robot_pose_sigma(robot),
                             pair_robot="arm6" if robot == "scara4" else None, **KW)  # fmt: skip
    print(f"\n{robot}: {time.perf_counter() - t0:.1f} s", c.summary)
    return c


@pytest.fixture(scope="module")
def arm6():
    return _cal("arm6")


@pytest.fixture(scope="module")
def scara4():
    return _cal("scara4")


def _handeye_error(c):
    """(mm, deg) of the calibrated T_flange_cam0 against the renderer's rig."""
    T_true = np.asarray(rig("stereo70").T_mount_cam0, np.float64)
    dt = 1e3 * float(np.linalg.norm(c.T_hand_eye[:3, 3] - T_true[:3, 3]))
    cosang = (np.trace(c.T_hand_eye[:3, :3].T @ T_true[:3, :3]) - 1.0) / 2.0
    return dt, float(np.degrees(np.arccos(np.clip(cosang, -1.0, 1.0))))


def test_arm6_eye_in_hand_against_the_truth(arm6):
    truth = rig("stereo70")
    s = arm6.summary
    assert (s["mode"], s["robot"], s["views"], s["target_height_m"]) == (
        "eye-in-hand", "arm6", 10, None,
    )  # fmt: skip
    baseline = float(np.linalg.norm(np.asarray(arm6.cameras[1].rt_cam_ref)[3:]))
    assert abs(baseline - truth.baseline_m) * 1e3 <= 0.5
    assert abs(s["baseline_error_mm"] - 1e3 * abs(s["baseline_m"] - truth.baseline_m)) < 1e-9
    mm, deg = _handeye_error(arm6)
    assert mm <= 2.0 and deg <= 0.2
    assert (s["handeye_error_mm"], s["handeye_error_deg"]) == pytest.approx((mm, deg))
    assert s["rms_px"] < 0.2 and s["handeye_chain_rms_px"] < 1.0
    # the calibrated cameras are the pair's, at the truth's size; maps float32 of that size
    assert [c.imagersize for c in arm6.cameras] == [c.imagersize for c in truth.cameras]
    for m in arm6.maps:
        assert all(a.dtype == np.float32 and a.shape == (480, 640) for a in m)
    assert arm6.T_hand_eye.shape == (4, 4) and arm6.T_base_flange_reported.shape == (10, 4, 4)


def test_scara4_eye_in_hand_with_the_touch_off(scara4):
    s = scara4.summary
    assert (s["robot"], s["pair_robot"]) == ("scara4", "arm6")
    assert s["target_height_m"] is not None  # the board's height: the SCARA's vertical
    mm, deg = _handeye_error(scara4)
    assert mm <= 1.5 and deg <= 0.3
    assert s["baseline_error_mm"] <= 0.5


@pytest.mark.parametrize("kw", [{"locator_rig": "ideal"}, {"calib_robot": "delta"},
                                {"n_calib_views": 4}, {"calib_lensmodel": "opencv3"}])  # fmt: skip
def test_settings_refuse_a_calibration_that_cannot_run(kw):
    with pytest.raises(InputError, match=next(iter(kw))):
        check_settings(dataclasses.replace(hema_cobra.QUICK, **kw))


def test_mode_must_match_the_mount():
    with pytest.raises(InputError, match="eye-in-hand"):
        calibrate_rig(jax.random.key(0), **{**KW, "mode": "eye-to-hand"}, robot="arm6")


@pytest.mark.parametrize("mod", [hema_cobra, hema_scara], ids=["cobra", "scara"])
def test_hema_locates_through_the_calibrated_rig(mod, arm6, scara4):
    cal = arm6 if mod is hema_cobra else scara4
    world = hema.World(mod.QUICK)
    true = hema.World(dataclasses.replace(mod.QUICK, locator_rig="true"))
    assert world.locator.calibration is cal  # the World calibrates as (a) / (b) did
    assert world.locator_calibration == cal.summary and true.locator_calibration == {}
    np.testing.assert_array_equal(world.locator.T_flange_cam0, cal.T_hand_eye)
    scene = random_pile(jax.random.key(0), n_objects=mod.QUICK.n_objects)
    frame = world.render(jax.random.key(1), scene, world.mount(mod.QUICK.pick_height_m))
    a, b = locate_binjax(world, frame), locate_binjax(true, frame)
    assert a.found and b.found, (a.reason, b.reason)
    d = 1e3 * np.linalg.norm(np.asarray(a.p_base) - np.asarray(b.p_base))
    print(f"\n{mod.__name__}: calibrated - true pick {d:.2f} mm")
    assert d <= 2.0
