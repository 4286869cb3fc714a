"""A stereo rig and its hand-eye transform as binjax calibrates them from rendered captures.

``calibrate_rig`` is what an experiment does before it locates anything through its rig:
render a board capture (``binjax.synth.synth_calib_capture``: the true rig, the robot's
trajectory and its encoder noise), detect the board in every image (``binjax.detect``),
calibrate the pair (``binjax.calib.calibrate``) and join camera 0 to the robot
(``binjax.calib.calibrate_handeye``, from camera 0's detections and the poses the robot
reported), then rectify the calibrated pair (``binjax.stereo.rectify``). The true rig only
renders; every number the caller locates with comes out of the calibration. The summary
compares the calibration with the renderer's truth (the rig's cameras and ``T_mount_cam0``).

Frames (``docs/conventions.md``): ``T_a_b`` maps b coordinates into a (m); camera z forward,
x right, y down; the base frame has z up.
"""

import functools
import math
from typing import NamedTuple

import jax
import numpy as np

from ..calib import HandeyeOptions, calibrate, calibrate_handeye
from ..detect import detect
from ..errors import InputError
from ..stereo import RectifiedPair, rectification_maps, rectify
from ..synth import SCARA_LINKS_M, EncoderNoise, synth_calib_capture
from ..synth import rig as get_rig

# the hand-eye mode each mount gives (``Rig.mount``)
_MODES = {"flange": "eye-in-hand", "base": "eye-to-hand"}


class CalibratedRig(NamedTuple):
    """A rig as binjax calibrated it (numpy float64, m, rad, px).

    Fields:
        truth: the true ``binjax.synth.Rig`` (renders only; never used to locate).
        cameras: the two calibrated ``CameraModel`` (``binjax.calib.calibrate``, at the
            truth's image size; ``cameras[1].rt_cam_ref`` = ``rt_cam1_cam0``).
        rectified: ``binjax.stereo.rectify`` of the calibrated cameras.
        maps: their ``cv2.remap`` maps, ((map_x, map_y) of camera 0, of camera 1), each
            (H, W) float32 px of the calibrated cameras' images.
        T_hand_eye: (4, 4) ``binjax.calib.calibrate_handeye``'s estimate: ``T_flange_cam0``
            (eye-in-hand) or ``T_base_cam0`` (eye-to-hand).
        T_base_flange_reported: (n_views, 4, 4) the flange poses the robot reported during
            the hand-eye capture (encoder noise; what the hand-eye calibration used).
        summary: JSON-ready figures of the calibration against the truth: ``rms_px`` (the
            pair's reprojection RMS), ``baseline_m``, ``baseline_error_mm`` (|calibrated -
            true baseline|), ``handeye_chain_rms_px``, ``handeye_error_mm`` (|calibrated -
            true hand-eye translation|), ``handeye_error_deg`` (angle of ``R_est^T R_true``),
            ``focal_px`` ([[fx, fy] per camera]), ``views`` (per capture), ``lensmodel``,
            ``target``, ``mode``, ``robot``, ``pair_robot`` (the robot of the pair's capture),
            ``target_height_m`` (the measurement given the hand-eye solve, or None) and
            ``pose_sigma`` (the robot accuracy it assumed, [[deg], [mm]], or None).
    """

    truth: object
    cameras: list
    rectified: RectifiedPair
    maps: tuple
    T_hand_eye: np.ndarray
    T_base_flange_reported: np.ndarray
    summary: dict


def rot_deg(R: np.ndarray) -> float:
    """The angle (deg) of a (3, 3) rotation matrix."""
    return math.degrees(math.acos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))


def robot_pose_sigma(robot: str, noise: EncoderNoise = EncoderNoise()) -> tuple:  # noqa: B008
    """The robot's pose accuracy as ``calibrate_handeye`` takes it (``HandeyeOptions.
    pose_sigma``: ((deg about base x, y, z), (mm along base x, y, z)), 1 sigma) from its
    encoder noise (``binjax.synth.EncoderNoise``, the capture's default): what the robot's
    data sheet states.

    ``"arm6"``: ``(rot_deg, trans_mm)`` on every axis (pose-space noise, isotropic).
    ``"scara4"``: the reported flange stays exactly vertical (no error about x, y); about z
    the three revolute joints' errors add (``sqrt(3) joint_deg``); along x and y at most the
    arm's reach times a joint's error (``(a1 + a2) joint_rad``, 0.13 mm by default); along z
    the prismatic joint's ``d3_mm``.
    """
    if robot == "arm6":
        return (noise.rot_deg, noise.trans_mm)
    if robot == "scara4":
        xy_mm = 1e3 * sum(SCARA_LINKS_M) * math.radians(noise.joint_deg)
        return ((0.0, 0.0, math.sqrt(3.0) * noise.joint_deg), (xy_mm, xy_mm, noise.d3_mm))
    raise InputError(f"unknown robot {robot!r}; choose 'arm6' or 'scara4'")


def _detections(cap) -> tuple[np.ndarray, np.ndarray]:
    """(q (n_cams, n_views, N, 2) px, seen (n_cams, n_views, N)) of a capture's images."""
    n_views, n_cams = cap.images.shape[:2]
    n_pts = len(cap.target.points)
    q = np.zeros((n_cams, n_views, n_pts, 2))
    seen = np.zeros((n_cams, n_views, n_pts))
    for v in range(n_views):
        for c in range(n_cams):
            d = detect(cap.images[v, c], cap.target)
            if d.ok:
                q[c, v, d.ids], seen[c, v, d.ids] = d.q, 1.0
    return q, seen


def calibrate_rig(
    key,
    *,
    rig,
    robot: str,
    mode: str,
    target: str,
    n_views: int,
    supersample: int,
    lensmodel: str,
    target_height_m: float | None = None,
    pose_sigma: tuple | None = None,
    pair_robot: str | None = None,
) -> CalibratedRig:
    """Calibrate a stereo rig and its hand-eye transform from rendered board captures.

    Args:
        key: PRNG key of the capture (trajectory, encoder noise, sensor noise); with
            ``pair_robot`` the pair's capture takes ``jax.random.fold_in(key, 1)``.
        rig: the true rig, a ``binjax.synth.Rig`` or its name (``"stereo70"``: on the
            flange; ``"dualarm"``: fixed over the bin); two cameras.
        robot: ``"arm6"`` or ``"scara4"`` (``synth_calib_capture``): the robot of the
            hand-eye capture.
        mode: ``"eye-in-hand"`` or ``"eye-to-hand"``; must be the one the rig's mount gives
            (flange: eye-in-hand, board on the table; base: eye-to-hand, board on the flange).
        target: the board (a ``calib_targets`` name, e.g. ``"charuco_7x5_30mm"``).
        n_views: views of each capture (both cameras).
        supersample: sub-pixel rays per pixel side of the captures' renders (1 aliases the
            corners: 0.2-0.5 deg of hand-eye rotation error on stereo70; 2 or more).
        lensmodel: the lens model calibrated (``"opencv4"`` for the synth rigs: their
            ``k3`` is 0).
        target_height_m: the hand-eye solve's measured target height (m; eye-in-hand:
            z of the board's origin in the base frame, eye-to-hand: in the flange frame;
            ``calibrate_handeye``'s ``target_height_m``, the CLI's ``--target-height``).
            None: no such measurement, except on ``"scara4"``, whose planar motion leaves
            the hand-eye translation along the vertical unobservable: there the robot's
            touch-off of the board gives it (the capture's true height of the board's
            origin, as a touch-off measures it).
        pose_sigma: the robot's pose accuracy ((deg, mm), ``HandeyeOptions.pose_sigma``;
            ``robot_pose_sigma`` gives the synthetic robots'): the hand-eye solve treats the
            reported poses as uncertain (errors in variables); None: as exact.
        pair_robot: None: the pair (intrinsics, camera-to-camera pose) is calibrated from
            the hand-eye capture itself; a robot name: from a second capture on that robot
            (the bench calibration of the pair before it goes on the robot). A SCARA's own
            views (yaw only, one wedge tilt) leave the intrinsics weak: 4-6 px of focal
            length and principal point error, 3-5 mm of hand-eye (stereo70, 10 views,
            measured); ``"arm6"``'s tilted views give 0.5 px and 0.5 mm.

    Returns:
        A ``CalibratedRig``.

    Raises:
        InputError: a mode the rig's mount does not give, a rig without two cameras, too few
            views with the board detected (``calibrate`` / ``calibrate_handeye``).
    """
    truth = get_rig(rig) if isinstance(rig, str) else rig
    if len(truth.cameras) != 2:
        raise InputError(f"calibrate_rig needs a stereo pair; rig {truth.name!r} has"
                         f" {len(truth.cameras)} cameras")  # fmt: skip
    if _MODES[truth.mount] != mode:
        raise InputError(f"rig {truth.name!r} is mounted on the {truth.mount}: its hand-eye"
                         f" mode is {_MODES[truth.mount]!r}, not {mode!r}")  # fmt: skip
    cap = synth_calib_capture(key, target, rig=truth, robot=robot, n=n_views,
                              supersample=supersample)  # fmt: skip
    q, seen = _detections(cap)
    if pair_robot is None:
        q_pair, seen_pair = q, seen
    else:
        k_pair = jax.random.fold_in(key, 1)
        cap_pair = synth_calib_capture(k_pair, target, rig=truth, robot=pair_robot, n=n_views,
                                       supersample=supersample)  # fmt: skip
        q_pair, seen_pair = _detections(cap_pair)
    sizes = [cam.imagersize for cam in truth.cameras]
    cal = calibrate(q_pair, seen_pair, cap.target.points, lensmodel=lensmodel, imagersizes=sizes)
    cam0 = cal.cameras[0]
    if target_height_m is None and robot == "scara4":  # the robot's touch-off of the board
        target_height_m = float(cap.trajectory.T_anchor_target[2, 3])
    he = calibrate_handeye(q[0], seen[0], cap.target.points, cap.T_base_flange_reported,
                           mode=mode, intrinsics=np.asarray(cam0.intrinsics),
                           lensmodel=cam0.lensmodel, imagersize=cam0.imagersize,
                           target_height_m=target_height_m,
                           options=HandeyeOptions(pose_sigma=pose_sigma))  # fmt: skip
    rect = rectify(cal.cameras[0], cal.cameras[1])
    maps = tuple(tuple(np.asarray(a, np.float32) for a in m)
                 for m in rectification_maps(cal.cameras[0], cal.cameras[1], rect))  # fmt: skip
    T_true = np.asarray(truth.T_mount_cam0, np.float64)
    T_est = np.asarray(he.T_hand_eye, np.float64)
    baseline = float(cal.report()["baseline_m"])
    summary = {
        "target": cap.target.name,
        "views": int(n_views),
        "lensmodel": lensmodel,
        "mode": mode,
        "robot": robot,
        "pair_robot": robot if pair_robot is None else pair_robot,
        "rms_px": float(cal.rms_px()),
        "baseline_m": baseline,
        "baseline_error_mm": 1e3 * abs(baseline - truth.baseline_m),
        "handeye_chain_rms_px": float(he.chain_rms_px()),
        "handeye_error_mm": 1e3 * float(np.linalg.norm(T_est[:3, 3] - T_true[:3, 3])),
        "handeye_error_deg": rot_deg(T_est[:3, :3].T @ T_true[:3, :3]),
        "focal_px": [np.asarray(c.intrinsics[:2]).tolist() for c in cal.cameras],
        "target_height_m": target_height_m,
        "pose_sigma": None if pose_sigma is None else [np.ravel(x).tolist() for x in pose_sigma],
    }
    return CalibratedRig(truth, list(cal.cameras), rect, maps, T_est,
                         np.asarray(cap.T_base_flange_reported, np.float64), summary)  # fmt: skip


def calibrate_rig_cached(seed: int, **kw) -> CalibratedRig:
    """``calibrate_rig(jax.random.key(seed), **kw)``, computed once per process for each
    (seed, settings), in whatever order the keywords come: an experiment's Worlds (and
    tests) that share the calibration settings share one calibration. ``kw`` must be
    hashable (the rig by name; tuples, not lists). The result is shared: do not modify its
    arrays."""
    return _calibrate_rig_cached(int(seed), tuple(sorted(kw.items())))


@functools.lru_cache(maxsize=4)
def _calibrate_rig_cached(seed: int, kw: tuple) -> CalibratedRig:
    return calibrate_rig(jax.random.key(seed), **dict(kw))
