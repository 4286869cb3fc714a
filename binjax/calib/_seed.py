"""Starting points for the LM solve, from OpenCV's closed forms (numpy, not traced)."""

import cv2
import numpy as np

from ..camera import num_intrinsics
from ..errors import InputError
from ._problem import RigParams
from ._tsai import MIN_TSAI_POINTS, calibrate_tsai, coplanar

MIN_POINTS_PER_VIEW = 6


def _compose(rt_ab: np.ndarray, rt_bc: np.ndarray) -> np.ndarray:
    Rab, Rbc = cv2.Rodrigues(rt_ab[:3])[0], cv2.Rodrigues(rt_bc[:3])[0]
    return np.r_[cv2.Rodrigues(Rab @ Rbc)[0].ravel(), Rab @ rt_bc[3:] + rt_ab[3:]]


def _invert(rt_ab: np.ndarray) -> np.ndarray:
    R = cv2.Rodrigues(rt_ab[:3])[0]
    return np.r_[-rt_ab[:3], -R.T @ rt_ab[3:]]


def _tsai_camera_seed(q, weight, p_target, imagersize, lensmodel, seen):
    """A non-coplanar (3-D) target: ``calibrate_tsai`` in every view with enough points off
    one plane, the element-wise median of their intrinsics, then each view's pose by
    ``cv2.solvePnP`` with those intrinsics (from Tsai's pose where there is one)."""
    tsai = {}
    for v in seen:
        m = weight[v] > 0
        if m.sum() >= MIN_TSAI_POINTS and not coplanar(p_target[m]):
            tsai[v] = calibrate_tsai(
                q[v][m], p_target[m], tuple(int(s) for s in imagersize), lensmodel=lensmodel
            )
    if not tsai:
        raise InputError(
            "no view shows enough of the 3-D target off one plane for Tsai's seed (need"
            f" {MIN_TSAI_POINTS} points, not all on one face); show the camera two or three"
            " faces of the target"
        )
    intrinsics = np.median(np.stack([np.asarray(c.intrinsics) for c, _ in tsai.values()]), axis=0)
    K = np.array([[intrinsics[0], 0, intrinsics[2]], [0, intrinsics[1], intrinsics[3]], [0, 0, 1]])
    dist = intrinsics[4:] if lensmodel.startswith("opencv") else None
    poses = {}
    for v in seen:
        m = weight[v] > 0
        o, i = p_target[m].astype(np.float64)[:, None], q[v][m].astype(np.float64)[:, None]
        if v in tsai:
            rt = tsai[v][1]
            ok, r, t = cv2.solvePnP(o, i, K, dist, rt[:3].copy(), rt[3:].copy(), True)
        else:
            ok, r, t = cv2.solvePnP(o, i, K, dist, flags=cv2.SOLVEPNP_ITERATIVE)
        poses[v] = np.r_[r.ravel(), t.ravel()]
    return intrinsics, poses


def _camera_seed(q, weight, p_target, imagersize, lensmodel):
    """Intrinsics and per-view target poses for one camera; None poses where not seen.

    Planar targets: Zhang's closed form (below); non-coplanar ones: ``_tsai_camera_seed``.
    """
    seen = [v for v in range(q.shape[0]) if weight[v].sum() >= MIN_POINTS_PER_VIEW]
    if not coplanar(p_target[weight.sum(axis=0) > 0]):
        return _tsai_camera_seed(q, weight, p_target, imagersize, lensmodel, seen)
    obj = [p_target[weight[v] > 0].astype(np.float32)[:, None] for v in seen]
    img = [q[v][weight[v] > 0].astype(np.float32)[:, None] for v in seen]
    n_dist = num_intrinsics(lensmodel) - 4
    if lensmodel == "fisheye":
        _, K, D, rvecs, tvecs = cv2.fisheye.calibrate(
            obj,
            img,
            imagersize,
            None,
            None,
            flags=cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW,
        )
        dist = D.ravel()
        poses = {v: np.r_[r.ravel(), t.ravel()] for v, r, t in zip(seen, rvecs, tvecs, strict=True)}
    else:
        K = cv2.initCameraMatrix2D(obj, img, imagersize, 1.0)
        dist = np.zeros(n_dist)
        poses = {}
        for v, o, i in zip(seen, obj, img, strict=True):
            ok, r, t = cv2.solvePnP(o, i, K, None, flags=cv2.SOLVEPNP_ITERATIVE)
            poses[v] = np.r_[r.ravel(), t.ravel()]
    intrinsics = np.r_[K[0, 0], K[1, 1], K[0, 2], K[1, 2], dist]
    return intrinsics, poses


def seed_rig(
    q: np.ndarray, weight: np.ndarray, p_target: np.ndarray, imagersizes, *, lensmodel: str
) -> RigParams:
    """Seed every parameter of an N-camera rig.

    Per camera, planar targets: ``cv2.initCameraMatrix2D`` (Zhang's homography closed form)
    and one ``cv2.solvePnP`` per view with zero distortion (fisheye:
    ``cv2.fisheye.calibrate``). Non-coplanar (3-D) targets such as the circle cube: Tsai's
    method (``calibrate_tsai``) in each view, the median of its intrinsics, and one
    ``cv2.solvePnP`` per view with them; one view suffices.
    ``rt_camk_cam0``: the element-wise median over views seen by both cameras of
    ``rt_camk_target * rt_cam0_target^-1``. Views camera 0 missed take their pose through
    another camera.

    Args:
        q: (n_cams, n_views, n_points, 2) pixels; weight: (n_cams, n_views, n_points) 0/1;
        p_target: (n_points, 3) m; imagersizes: (width, height) per camera.
    """
    n_cams, n_views = weight.shape[:2]
    seeds = [
        _camera_seed(q[k], weight[k], p_target, tuple(imagersizes[k]), lensmodel)
        for k in range(n_cams)
    ]
    rt_k0 = []
    for k in range(1, n_cams):
        both = [v for v in seeds[k][1] if v in seeds[0][1]]
        if not both:
            raise InputError(
                f"camera {k} never sees the target in the same view as camera 0, so their"
                " relative pose cannot be found; capture views that both cameras see"
            )
        rel = [_compose(seeds[k][1][v], _invert(seeds[0][1][v])) for v in both]
        rt_k0.append(np.median(np.stack(rel), axis=0))
    poses = np.zeros((n_views, 6))
    for v in range(n_views):
        for k in range(n_cams):
            if v in seeds[k][1]:
                pose_k = seeds[k][1][v]
                poses[v] = pose_k if k == 0 else _compose(_invert(rt_k0[k - 1]), pose_k)
                break
        else:
            raise InputError(
                f"view {v} has fewer than {MIN_POINTS_PER_VIEW} points in every camera"
            )
    return RigParams(
        intrinsics=np.stack([s[0] for s in seeds]),
        rt_cam_cam0=np.stack(rt_k0) if rt_k0 else np.zeros((0, 6)),
        rt_cam0_target=poses,
    )
