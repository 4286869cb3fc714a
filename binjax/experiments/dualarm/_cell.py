"""The dual-arm cell as binjax calibrates it, and one located, judged pick attempt."""

import math
import time
from typing import NamedTuple

import cv2
import jax
import numpy as np

from ...base import invert_T, judge_suction, transform_points
from ...camera import project
from ...pick import LocateOptions, TopFace, locate_top_face
from ...stereo import RectifiedPair, rectification_maps, rectify
from ...synth import (
    remove_object,
    render_stereo,
    render_supersampled,
    rig,
    top_face,
    topmost,
    visible_top_face,
)
from .._rigcal import calibrate_rig
from ._settings import Config


class Cell(NamedTuple):
    """The fixed pair and the robot as binjax knows them (numpy float64, m).

    Fields:
        rig: the true rig (renders only; never used to locate).
        cameras: the two calibrated ``CameraModel`` (``binjax.calib.calibrate``).
        rectified: ``binjax.stereo.rectify`` of the calibrated cameras.
        maps: their ``cv2.remap`` maps (float32).
        T_base_cam0: (4, 4) camera 0 in the robot base frame, from the eye-to-hand
            calibration (``binjax.calib.calibrate_handeye``).
        calibration: a summary (rms, baseline and hand-eye errors against the truth).
    """

    rig: object
    cameras: list
    rectified: RectifiedPair
    maps: tuple
    T_base_cam0: np.ndarray
    calibration: dict


def calibrate_cell(key, cfg: Config) -> Cell:
    """Calibrate the cell (``binjax.experiments._rigcal.calibrate_rig``): render a board
    capture (``synth_calib_capture``: the board on the flange of an arm6, the fixed
    ``rig("dualarm")``, encoder noise), detect it, calibrate the pair (``cfg.lensmodel``) and
    the eye-to-hand transform from camera 0's detections and the reported flange poses;
    rectify the calibrated pair."""
    c = calibrate_rig(key, rig="dualarm", robot="arm6", mode="eye-to-hand",
                      target=cfg.calib_target, n_views=cfg.n_calib_views,
                      supersample=cfg.calib_supersample, lensmodel=cfg.lensmodel)  # fmt: skip
    return Cell(c.truth, c.cameras, c.rectified, c.maps, c.T_hand_eye, c.summary)


def true_cell() -> Cell:
    """The cell as the truth has it (no calibration): the true ``rig("dualarm")``, its
    rectification and maps, ``T_base_cam0`` of the rig. For tests and benchmarks that need
    the world's geometry without the calibration's error or cost."""
    truth = rig("dualarm")
    cams = list(truth.cameras)
    rect = rectify(cams[0], cams[1])
    maps = tuple(tuple(np.asarray(a, np.float32) for a in m)
                 for m in rectification_maps(cams[0], cams[1], rect))  # fmt: skip
    return Cell(truth, cams, rect, maps, np.asarray(truth.T_mount_cam0, np.float64), {})


def render(key, scene, cell: Cell, *, light: str, supersample: int = 1):
    """One stereo frame of ``scene`` by the true rig (``render_supersampled`` when
    ``supersample`` > 1), computed before it returns."""
    if supersample > 1:
        frame = render_supersampled(key, scene, cell.rig, supersample=supersample, light=light)
    else:
        frame = render_stereo(key, scene, cell.rig, light=light)
    return jax.block_until_ready(frame)  # so that the vision's timing excludes the render


def locate(cell: Cell, frame, options: LocateOptions) -> tuple[TopFace, float]:
    """The calibrated pipeline on one frame: ``cv2.remap`` through the calibrated
    rectification, ``binjax.pick.locate_top_face``; returns (TopFace, seconds of both)."""
    t0 = time.perf_counter()
    left, right = (cv2.remap(np.asarray(frame.images[c]), *cell.maps[c], cv2.INTER_LINEAR)
                   for c in (0, 1))  # fmt: skip
    top = locate_top_face(left, right, cell.rectified, cell.T_base_cam0, options=options)
    return top, time.perf_counter() - t0


def _top_corners_base(scene, k: int) -> np.ndarray:
    """(4, 3) base-frame corners of object ``k``'s top face (``top_face``)."""
    T = np.asarray(scene.T_base_obj[k], np.float64)
    size = np.asarray(scene.size_m[k], np.float64)
    f = int(np.asarray(top_face(scene))[k])
    axis, sign = f // 2, 1.0 if f % 2 == 0 else -1.0
    u, v = [a for a in range(3) if a != axis]
    p = np.zeros((4, 3))
    p[:, axis] = sign * size[axis] / 2
    for i, (su, sv) in enumerate(((-1, -1), (1, -1), (1, 1), (-1, 1))):
        p[i, u], p[i, v] = su * size[u] / 2, sv * size[v] / 2
    return transform_points(T, p)


def top_normal_base(scene, k: int) -> np.ndarray:
    """(3,) object ``k``'s top-face outward normal in the base frame."""
    T = np.asarray(scene.T_base_obj[k], np.float64)
    f = int(np.asarray(top_face(scene))[k])
    return T[:3, f // 2] * (1.0 if f % 2 == 0 else -1.0)


def uncovered_fraction(cell: Cell, scene, frame, k: int) -> float:
    """The share of object ``k``'s top face that camera 0 sees: visible top-face pixels of
    the render's truth over the area of the face's projected polygon (px^2). About 1 (edge
    pixels: +-3 %) when nothing lies on the object, less where another covers it."""
    cam = cell.rig.cameras[0]
    p_cam = transform_points(invert_T(np.asarray(frame.T_base_cam[0], np.float64)),
                             _top_corners_base(scene, k))  # fmt: skip
    q = np.asarray(project(p_cam, cam.intrinsics, lensmodel=cam.lensmodel), np.float32)
    area = abs(float(cv2.contourArea(q)))
    seen = int(np.asarray(visible_top_face(frame, scene, k)).sum())
    return seen / area if area > 0 else 0.0


def judge(cell: Cell, scene, frame, top: TopFace, laser=None) -> dict:
    """Judge one located pick against the scene's truth (``binjax.base.judge_suction``).

    Returns a JSON-ready record: ``outcome`` (``"picked"``, ``"off_face"``, ``"tilted"``,
    ``"z_error"`` or ``"no_pick"``), ``reason`` (the locator's, for no_pick), ``k`` (the
    object slot under the cup, -1 none), ``dz_mm`` (height error along the face normal),
    ``tilt_deg``, ``normal_error_deg`` (the located normal against the true top face's),
    ``z_meas_mm`` (the pick point's distance along camera 0's axis, calibrated frame),
    with ``laser``: ``z_true_mm`` / ``z_laser_mm`` (object k's top face along camera 0's
    axis through the measured point's x, y: the laser aimed at the measured point; true,
    and with the laser's noise draw for object k) and ``z_centre_true_mm`` /
    ``z_centre_laser_mm`` (the same at the top face's centre), ``uncovered``
    (``uncovered_fraction`` >= 0.9) and ``highest`` (k is the scene's topmost object),
    ``p_base`` (m).
    """
    rec = dict(outcome="no_pick", reason=top.reason, k=-1, dz_mm=None, tilt_deg=None,
               normal_error_deg=None, z_meas_mm=None, z_true_mm=None, z_laser_mm=None,
               uncovered=None, highest=None, p_base=None)  # fmt: skip
    if not top.found:
        return rec
    slots = np.flatnonzero(np.asarray(scene.valid))
    out, i, dz, tilt = judge_suction(np.asarray(scene.T_base_obj)[slots],
                                     np.asarray(scene.size_m)[slots], top.T_base_tool)  # fmt: skip
    p_cam0 = transform_points(invert_T(cell.T_base_cam0), top.p_base)
    rec.update(outcome=out, p_base=np.asarray(top.p_base).tolist(),
               z_meas_mm=1e3 * float(p_cam0[2]))  # fmt: skip
    if i < 0:
        return rec
    k = int(slots[i])
    n_true = top_normal_base(scene, k)
    cosang = float(np.clip(np.dot(n_true, top.normal_base), -1.0, 1.0))
    rec.update(k=k, dz_mm=1e3 * float(dz), tilt_deg=math.degrees(float(tilt)),
               normal_error_deg=math.degrees(math.acos(cosang)),
               uncovered=bool(uncovered_fraction(cell, scene, frame, k) >= 0.9),
               highest=bool(k == int(topmost(scene))))  # fmt: skip
    if laser is not None:  # the laser along camera 0's axis, aimed at the measured point
        T_cam0_base = invert_T(np.asarray(frame.T_base_cam[0], np.float64))
        n = T_cam0_base[:3, :3] @ n_true
        c = transform_points(T_cam0_base, laser.p_base[k])
        z_point = (n @ c - n[0] * p_cam0[0] - n[1] * p_cam0[1]) / n[2] if abs(n[2]) > 1e-9 else c[2]
        noise = float(laser.laser_m[k] - laser.true_m[k])
        rec.update(z_true_mm=1e3 * float(z_point), z_laser_mm=1e3 * float(z_point + noise),
                   z_centre_true_mm=1e3 * float(laser.true_m[k]),
                   z_centre_laser_mm=1e3 * float(laser.laser_m[k]))  # fmt: skip
    return rec


def pick_bin(key, scene, cell: Cell, options: LocateOptions, cfg: Config, *, on_frame=None):
    """Pick one bin until it is empty, nothing is located or ``cfg.max_failures``
    consecutive attempts fail (a failed pick leaves the pile as it lay; the bin is
    re-imaged with fresh sensor noise). Returns the attempts' records (``judge``, plus
    ``time_ms``); ``on_frame(scene, frame, top, rec)`` sees each attempt with the pile it
    was imaged from."""
    records, fails = [], 0
    for a in range(cfg.n_objects + cfg.max_failures * cfg.n_objects):
        if not np.asarray(scene.valid).any():
            break
        frame = render(jax.random.fold_in(key, a), scene, cell, light=cfg.light)
        top, dt = locate(cell, frame, options)
        rec = judge(cell, scene, frame, top)
        rec["time_ms"] = 1e3 * dt
        records.append(rec)
        if on_frame is not None:
            on_frame(scene, frame, top, rec)
        if rec["outcome"] == "picked":
            scene, fails = remove_object(scene, rec["k"]), 0
            continue
        fails += 1
        if rec["outcome"] == "no_pick" or fails >= cfg.max_failures:
            break
    return records
