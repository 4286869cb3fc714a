"""A small synthetic eye-in-hand set-up for tests, benchmarks and ``binjax export --demo``.

The true ``stereo70`` rig (``binjax.synth.rig``) on the flange, camera 0 450 mm above the
bin floor looking straight down; objects are bright horizontal disks drawn with OpenCV into
both images through the true cameras (distortion included).
"""

import cv2
import numpy as np

from ..synth import BIN_ORIGIN_BASE, rig

BIN_HALF_M = np.array([0.13, 0.10])  # 260 x 200 mm effective area (000)
BIN_HEIGHT_M = 0.2


def demo_setup() -> dict:
    """The rig, transforms and safety envelope of the demo set-up.

    Returns:
        dict: ``cameras`` (2 CameraModel), ``T_flange_cam0``, ``T_base_flange`` (the view
        pose), ``T_base_cam0`` ((4, 4) float64, m), ``safety`` (envelope dict, base frame, m).
    """
    r = rig("stereo70")
    T_base_cam0 = np.eye(4)
    T_base_cam0[:3, :3] = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    T_base_cam0[:3, 3] = BIN_ORIGIN_BASE + [0.0, 0.0, 0.45]
    T_base_flange = T_base_cam0 @ np.linalg.inv(r.T_mount_cam0)
    T_base_flange[3] = [0, 0, 0, 1]
    lo = BIN_ORIGIN_BASE + [-BIN_HALF_M[0], -BIN_HALF_M[1], 0.0]
    hi = BIN_ORIGIN_BASE + [BIN_HALF_M[0], BIN_HALF_M[1], BIN_HEIGHT_M]
    return {
        "cameras": r.cameras,
        "T_flange_cam0": np.asarray(r.T_mount_cam0),
        "T_base_flange": T_base_flange,
        "T_base_cam0": T_base_flange @ np.asarray(r.T_mount_cam0),
        "safety": {
            "box_min_m": lo.tolist(),
            "box_max_m": hi.tolist(),
            "approach_height_m": 0.1,
            "max_age_s": 1.0,
        },
    }


def draw_pair(
    setup: dict,
    p_base: np.ndarray,
    *,
    radius_m: float = 0.02,
    level: int = 210,
    background: int = 40,
    noise_seed: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Draw one horizontal disk centred at ``p_base`` (m) into a 640 x 480 stereo pair.

    Args:
        setup: ``demo_setup()``.
        p_base: (3,) disk centre, base frame (m).
        radius_m: disk radius (m).
        level, background: gray levels.
        noise_seed: when given, the background is blocky uniform noise in [0, 2 * background]
            (a spread histogram, as the ATOT threshold expects), seeded per camera.

    Returns:
        (left, right): uint8 (480, 640) images.
    """
    a = np.linspace(0, 2 * np.pi, 180, endpoint=False)
    P = np.asarray(p_base, float) + radius_m * np.column_stack([np.cos(a), np.sin(a), 0 * a])
    T_cam0_base = np.linalg.inv(setup["T_base_cam0"])
    P0 = P @ T_cam0_base[:3, :3].T + T_cam0_base[:3, 3]
    out = []
    for cam in setup["cameras"]:
        rt = np.asarray(cam.rt_cam_ref, dtype=np.float64)
        intr = np.asarray(cam.intrinsics, dtype=np.float64)
        K = np.array([[intr[0], 0, intr[2]], [0, intr[1], intr[3]], [0, 0, 1.0]])
        q, _ = cv2.projectPoints(P0, rt[:3], rt[3:], K, intr[4:])
        w, h = cam.imagersize
        if noise_seed is None:
            img = np.full((h, w), background, np.uint8)
        else:
            rng = np.random.default_rng([noise_seed, len(out)])
            coarse = rng.integers(0, 2 * background + 1, (h // 20, w // 20)).astype(np.uint8)
            img = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_NEAREST)
        # pixel centres at integers: fillPoly with 8 fractional bits
        pts = np.round(q.reshape(-1, 2) * 256).astype(np.int32)
        cv2.fillPoly(img, [pts], int(level), lineType=cv2.LINE_AA, shift=8)
        out.append(img)
    return out[0], out[1]


def demo_truth_objects(p_base: np.ndarray, *, radius_m: float = 0.02) -> list[dict]:
    """Ground-truth objects for ``RobotSim``: one 40 mm-wide box whose top face is at p_base."""
    side = 2 * radius_m
    T = np.eye(4)
    T[:3, 3] = np.asarray(p_base, float) - [0.0, 0.0, 0.01]
    return [{"id": 1, "T_base_obj": T.tolist(), "size_m": [side, side, 0.02]}]


def blank_golden(camera) -> dict:
    """A golden pair that must give no pick: two black images of ``camera``'s size."""
    w, h = (int(v) for v in camera.imagersize)
    blank = np.zeros((h, w), np.uint8)
    return {"left": blank, "right": blank.copy(), "expected": {"T_base_tool": None}}
