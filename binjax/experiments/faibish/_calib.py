"""The circle-cube calibration of paper 003's pair (Tsai's two steps, binjax's LM and
hand-eye) and the hand-measured ablation."""

import cv2
import jax
import numpy as np

from ...base import T_from_rt, invert_T, rt_from_T
from ...calib import calibrate, calibrate_handeye, calibrate_tsai
from ...camera import CameraModel
from ...detect import detect
from ...errors import InputError
from ...synth import (
    rig,
    synth_calib_capture,
)
from ...targets import load_target
from ._config import CUBE, SCARA_TARGET, Config


def _in_base(cam0: CameraModel, cam1: CameraModel, T_base_cam0: np.ndarray):
    """The two cameras with ``rt_cam_ref`` = rt_camk_base."""
    T0 = invert_T(T_base_cam0)
    T1 = T_from_rt(cam1.rt_cam_ref) @ T0
    return tuple(
        CameraModel(c.lensmodel, np.asarray(c.intrinsics), c.imagersize, rt_from_T(T))
        for c, T in ((cam0, T0), (cam1, T1))
    )


def _perturb(T: np.ndarray, mm: float, deg: float, rng) -> np.ndarray:
    u = rng.normal(size=3)
    w = rng.normal(size=3)
    out = T.copy()
    out[:3, :3] = cv2.Rodrigues(np.radians(deg) * w / np.linalg.norm(w))[0] @ T[:3, :3]
    out[:3, 3] += 1e-3 * mm * u / np.linalg.norm(u)
    return out


def scara_handeye(cfg: Config, key, camera: CameraModel, *, progress: bool = True) -> dict:
    """The fixed pair's eye-to-hand transform from the line's own SCARA: ``SCARA_TARGET`` on
    a wedge on its flange (``synth_calib_capture(robot="scara4")``), camera 0's views, and
    ``calibrate_handeye`` with binjax's intrinsics. SCARA motion rotates about z only, so the
    translation along z is unobservable from images and poses: the fit without a measurement
    is refused (``InputError``, recorded), and the target's height on the flange, measured
    ``scara_height_error_m`` off, resolves it (``target_height_m``).

    Returns:
        dict ``T_base_cam0`` (4, 4), ``T_true`` (4, 4), ``refused_without_height`` (the
        refusal's first words, or None if it was not refused), ``views_detected``.
    """
    k_cap, k_h = jax.random.split(key)
    cap = synth_calib_capture(k_cap, SCARA_TARGET, rig=rig("faibish"), robot="scara4",
                              n=cfg.scara_views, supersample=cfg.cube_supersample,
                              progress=progress)  # fmt: skip
    t = load_target(SCARA_TARGET)
    n_v = cap.images.shape[0]
    q, seen = np.zeros((n_v, len(t.points), 2)), np.zeros((n_v, len(t.points)))
    for v in range(n_v):
        d = detect(cap.images[v, 0], t, name=f"scara-view{v}")
        if d.ok:
            q[v, d.ids], seen[v, d.ids] = d.q, 1.0
    args = dict(mode="eye-to-hand", intrinsics=np.asarray(camera.intrinsics),
                lensmodel=camera.lensmodel, imagersize=camera.imagersize)  # fmt: skip
    refused = None
    try:
        calibrate_handeye(q, seen, t.points, cap.T_base_flange_reported, **args)
    except InputError as err:
        refused = str(err).split(";")[0]
    h_true = float(np.asarray(cap.trajectory.T_anchor_target)[2, 3])
    sign = float(np.sign(np.asarray(jax.random.normal(k_h, ())))) or 1.0
    h = h_true + sign * cfg.scara_height_error_m
    he = calibrate_handeye(q, seen, t.points, cap.T_base_flange_reported, target_height_m=h,
                           **args)  # fmt: skip
    T_true = np.asarray(cap.trajectory.T_mount_cam0)
    return {
        "T_base_cam0": np.asarray(he.T_hand_eye),
        "T_true": T_true,
        "refused_without_height": refused,
        "views_detected": int(np.sum(seen.sum(1) > 0)),
    }


def calibrate_cube(cfg: Config, key, *, progress: bool = True) -> dict:
    """Cube views -> Tsai per camera (paper), the binjax rig and hand-eye, the true rig and
    the hand-measured ablation; ``chains``: every camera pair with ``rt_cam_ref`` in the base
    frame; ``cameras`` / ``T_base_cam0``: binjax's rig (camera 0 the reference) and hand-eye."""
    true_rig = rig("faibish")
    k_cap, k_meas, k_scara = jax.random.split(key, 3)
    cap = synth_calib_capture(
        k_cap,
        CUBE,
        rig=true_rig,
        robot="arm6",
        n=cfg.n_cube_views,
        supersample=cfg.cube_supersample,
        progress=progress,
    )
    t = load_target(CUBE)
    n_v, n_c = cap.images.shape[:2]
    q = np.zeros((n_c, n_v, len(t.points), 2))
    seen = np.zeros((n_c, n_v, len(t.points)))
    for v in range(n_v):
        for c in range(n_c):
            d = detect(cap.images[v, c], t, name=f"view{v}-cam{c}")
            if d.ok:
                q[c, v, d.ids], seen[c, v, d.ids] = d.q, 1.0
    size = true_rig.cameras[0].imagersize
    cal = calibrate(q, seen, t.points, lensmodel="opencv5", imagersizes=[size] * n_c)
    he = calibrate_handeye(
        q[0],
        seen[0],
        t.points,
        cap.T_base_flange_reported,
        mode="eye-to-hand",
        intrinsics=np.asarray(cal.cameras[0].intrinsics),
        lensmodel="opencv5",
        imagersize=size,
    )
    T_true = np.asarray(cap.trajectory.T_base_cam0)
    T_true = T_true[0] if T_true.ndim == 3 else T_true
    T_meas = _perturb(
        T_true,
        *cfg.measured_error,
        np.random.default_rng([int(x) for x in np.asarray(jax.random.key_data(k_meas)).ravel()]),
    )
    # the paper's path: Tsai's two steps, one view per camera
    tsai_f_err = []
    for c in range(n_c):
        v = int(np.argmax(seen[c].sum(1)))
        m = seen[c, v] > 0
        cam, _ = calibrate_tsai(q[c, v, m], t.points[m], size, refine=False)
        f_true = np.asarray(true_rig.cameras[c].intrinsics[:2])
        tsai_f_err.append(float(np.max(np.abs(np.asarray(cam.intrinsics[:2]) / f_true - 1))))
    # cv2's reference RMS per camera (intrinsic guess from binjax's solve)
    rms_cv2, rms_bj = [], []
    for c in range(n_c):
        vs = [v for v in range(n_v) if seen[c, v].sum() >= 6]
        obj = [t.points[seen[c, v] > 0].astype(np.float32) for v in vs]
        img = [q[c, v, seen[c, v] > 0].astype(np.float32) for v in vs]
        K0 = np.asarray(cal.cameras[c].intrinsics)
        K = np.array([[K0[0], 0, K0[2]], [0, K0[1], K0[3]], [0, 0, 1.0]])
        r, *_ = cv2.calibrateCamera(
            obj, img, size, K, K0[4:9].copy(), flags=cv2.CALIB_USE_INTRINSIC_GUESS
        )
        rms_cv2.append(float(r))
        mono = calibrate(
            q[c : c + 1, vs],
            seen[c : c + 1, vs],
            t.points,
            lensmodel="opencv5",
            imagersizes=[size],
            outlier_sigma=np.inf,
        )
        e = mono.errors[0][mono.seen[0] > 0]
        rms_bj.append(float(np.sqrt(np.mean(np.sum(e**2, -1)))))
    truth = _in_base(true_rig.cameras[0], true_rig.cameras[1], T_true)
    sc = scara_handeye(cfg, k_scara, cal.cameras[0], progress=progress)
    chains = {
        "truth": truth,
        "binjax": _in_base(cal.cameras[0], cal.cameras[1], np.asarray(he.T_hand_eye)),
        "measured": _in_base(cal.cameras[0], cal.cameras[1], T_meas),
        "scara": _in_base(cal.cameras[0], cal.cameras[1], sc["T_base_cam0"]),
    }
    dRs = sc["T_base_cam0"][:3, :3] @ sc["T_true"][:3, :3].T
    T_bj = np.asarray(he.T_hand_eye)
    dR = T_bj[:3, :3] @ T_true[:3, :3].T
    f_err = [
        float(
            np.max(
                np.abs(
                    np.asarray(cal.cameras[c].intrinsics[:2])
                    / np.asarray(true_rig.cameras[c].intrinsics[:2])
                    - 1
                )
            )
        )
        for c in range(n_c)
    ]
    return {
        "chains": chains,
        "cameras": tuple(cal.cameras),  # the rig: camera 0 the reference
        "T_base_cam0": T_bj,
        "report": {
            "views": n_v,
            "points_seen": seen.sum(axis=(1, 2)).tolist(),
            "tsai_f_rel_error": tsai_f_err,
            "lm_f_rel_error": f_err,
            "rms_px_binjax": rms_bj,
            "rms_px_cv2": rms_cv2,
            "handeye_t_error_mm": float(1e3 * np.linalg.norm(T_bj[:3, 3] - T_true[:3, 3])),
            "handeye_R_error_deg": float(np.degrees(np.linalg.norm(cv2.Rodrigues(dR)[0]))),
            "measured_t_error_mm": float(1e3 * np.linalg.norm(T_meas[:3, 3] - T_true[:3, 3])),
            "baseline_m": float(np.linalg.norm(np.asarray(cal.cameras[1].rt_cam_ref[3:]))),
            "scara_handeye_t_error_mm": float(
                1e3 * np.linalg.norm(sc["T_base_cam0"][:3, 3] - sc["T_true"][:3, 3])
            ),
            "scara_handeye_R_error_deg": float(np.degrees(np.linalg.norm(cv2.Rodrigues(dRs)[0]))),
            "scara_refused_without_height": sc["refused_without_height"],
            "scara_views_detected": sc["views_detected"],
        },
    }
