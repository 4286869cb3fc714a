"""The runtime's ``sorting`` pipeline: paper 003's recycling line in numpy + OpenCV.

One colour pair of the fixed cameras over the belt -> every object on it, classified, and a
pick for each one the line should take. The segmentation is ``binjax.vision.object_masks``
(the code the experiment runs); the arithmetic after it is written here in numpy, step for
step as the JAX functions of ``binjax.experiments.faibish``: the epipolar pairing
(``binjax.recycle.pair_objects``), binjax's plane-centroid stereo (``plane_centroid_stereo``,
in closed form), the yaw on the belt plane
(``hough_orientation`` then ``yaw_on_plane``), the 11 features (``binjax.texture.
object_features``) with the mean CIE Lab colour, Fisher's discriminant and the decision cost
(``binjax.classify.decide``) and the gripper's cells (``choose_cells``).
``tests/test_sorting_runtime.py`` holds the results to the JAX path's.

An object is picked when Fisher calls it a paper grade with a cost >= ``cost_threshold``
(the paper's 1.2) and at least one cell can hold it. Every other object is reported with its
reason and never picked: non-paper, a class the model does not know (non-finite features),
an uncertain object (cost below the threshold: the paper sends it to the ultrasonic probe,
which this runtime does not drive), an object no cell can hold, one whose left blob has no
right blob, or one that crosses an image border (its outline is cut, so its plane centroid
is not the face's). Picks come most-downstream first (the one leaving the camera's view first).

Bundle (``docs/bundle.md``): ``pipeline.config`` is ``{"segment": SegmentOptions fields,
"levels": 16, "colour_features": bool, "cost_threshold": 1.2, "paper_labels": [...],
"cell_mm": [a, b], "belt": {"velocity_m_s": [vx, vy, vz], "lead_s": s}}``; ``weights.npz``
holds ``reference_left`` / ``reference_right`` (the empty belt, (H, W, 3) uint8, BGR) and the
discriminant ``lda_classes`` (K,), ``lda_coef`` (K, d), ``lda_intercept`` (K,),
``lda_scalings`` (d, m), ``lda_means`` (K, d). The images are BGR as ``cv2.imread`` reads them.
"""

import math

import cv2
import numpy as np

from ..base import LEVELS, T_from_rt, invert_T, tool_pose
from ..errors import InputError
from ..vision import (
    SegmentOptions,
    footprint_px,
    fundamental_from_projections,
    hough_orientation,
    object_crop,
    object_masks,
    outline_px,
    pair_by_epipolar,
    plane_centroid_from_rays,
    touches_border,
)
from ._camera_np import CameraNP

UNKNOWN = -1
ANGLES_RC = ((0, 1), (1, 1), (1, 0), (1, -1))  # (dr, dc) of 0, 45, 90, 135 deg, skimage's
_STD_EPS = 1e-15  # binjax.texture._glcm._STD_EPS
WEIGHT_NAMES = ("lda_classes", "lda_coef", "lda_intercept", "lda_scalings", "lda_means")


# ------------------------------------------------------------------ cameras in the base frame
class BaseCamera:
    """A bundle camera placed in the robot base frame (numpy float64).

    Fields: ``cam`` (CameraNP), ``T_cam_base`` (4, 4), ``C`` (3,) centre and ``R_base_cam``
    (3, 3) in the base frame, ``P`` (3, 4) the pinhole projection of base points (px).
    """

    def __init__(self, cam: CameraNP, T_base_cam: np.ndarray):
        self.cam = cam
        self.T_cam_base = invert_T(T_base_cam)
        self.C = np.asarray(T_base_cam[:3, 3], np.float64)
        self.R_base_cam = np.asarray(T_base_cam[:3, :3], np.float64)
        self.P = cam.K @ self.T_cam_base[:3]

    def normalised(self, q) -> np.ndarray:
        """(n, 3) undistorted rays ``(x / z, y / z, 1)`` of (n, 2) pixels, camera frame."""
        q = np.asarray(q, np.float64).reshape(-1, 1, 2)
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)
        xy = cv2.undistortPoints(q, self.cam.K, self.cam.dist, criteria=crit).reshape(-1, 2)
        return np.concatenate([xy, np.ones((len(xy), 1))], axis=1)

    def pinhole(self, q) -> np.ndarray:
        """(n, 2) px: the pinhole image of the rays of (n, 2) distorted pixels."""
        m = self.normalised(q)
        K = self.cam.K
        return np.stack([K[0, 0] * m[:, 0] + K[0, 2], K[1, 1] * m[:, 1] + K[1, 2]], -1)


def base_cameras(cameras, T_base_cam0) -> list[BaseCamera]:
    """The bundle's two cameras in the base frame (camera k at ``T_base_cam0 T_cam0_camk``)."""
    T0 = np.asarray(T_base_cam0, np.float64)
    R0 = T_from_rt(cameras[0].rt_cam_ref)
    out = []
    for c in cameras[:2]:
        T_cam_cam0 = T_from_rt(c.rt_cam_ref) @ invert_T(R0)
        out.append(BaseCamera(c, T0 @ invert_T(T_cam_cam0)))
    return out


def pair_np(om_l, om_r, cams, F) -> list[tuple[int, int]]:
    """``binjax.recycle.pair_objects`` in numpy: (left label, right label) pairs."""
    cl = cams[0].pinhole(om_l.centroids) if om_l.n else np.zeros((0, 2))
    cr = cams[1].pinhole(om_r.centroids) if om_r.n else np.zeros((0, 2))
    return pair_by_epipolar(cl, cr, om_l.areas, om_r.areas, F)


# ------------------------------------------------------------------ position and yaw
def plane_centroid_np(cams, masks, *, offsets=((0, 0), (0, 0))) -> np.ndarray:
    """``binjax.recycle.plane_centroid_stereo``: the flat top face's centroid (base m), in
    closed form; ``offsets``: (x, y) px of each mask's (0, 0) in its image (a crop's corner)."""
    rays = [(cam.C, cam.normalised(outline_px(m, offset=o)) @ cam.R_base_cam.T)
            for cam, m, o in zip(cams, masks, offsets, strict=True)]  # fmt: skip
    return plane_centroid_from_rays(rays)


def moment_angle(mask: np.ndarray) -> float:
    """The mask's second-moment major axis (rad, image axes; ``binjax.recycle.
    moment_orientation``)."""
    m = cv2.moments(mask.astype(np.uint8), binaryImage=True)
    return float(0.5 * np.arctan2(2 * m["mu11"], m["mu20"] - m["mu02"]))


def yaw_np(cam: BaseCamera, c_px, theta: float, z_base: float) -> float:
    """``binjax.recycle.yaw_on_plane``: an image direction as a yaw on the plane z = z_base."""
    d = np.array([np.cos(theta), np.sin(theta)])
    c_px = np.asarray(c_px, np.float64)
    rays = cam.normalised(np.stack([c_px - 10.0 * d, c_px + 10.0 * d])) @ cam.R_base_cam.T
    p = cam.C + ((z_base - cam.C[2]) / rays[:, 2])[:, None] * rays
    return float(np.arctan2(*(p[1] - p[0])[[1, 0]]))


# ------------------------------------------------------------------ features
_PERIMETER_WEIGHTS = np.zeros(50, dtype=np.float64)
_PERIMETER_WEIGHTS[[5, 7, 15, 17, 25, 27]] = 1.0
_PERIMETER_WEIGHTS[[21, 33]] = math.sqrt(2.0)
_PERIMETER_WEIGHTS[[13, 23]] = (1.0 + math.sqrt(2.0)) / 2.0


_CODE_KERNEL = np.array([[10, 2, 10], [2, 1, 2], [10, 2, 10]], np.float32)
_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


def shape_np(mask: np.ndarray) -> list[float]:
    """``binjax.texture.shape_features``: area, perimeter (skimage's, 4-connectivity),
    circularity ``4 pi A / P^2`` and ``A / P`` (px, px, 1, px)."""
    m = np.ascontiguousarray(mask, dtype=np.uint8)
    eroded = cv2.erode(m, _CROSS, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    border = (m - eroded).astype(np.float32)
    code = cv2.filter2D(border, -1, _CODE_KERNEL, borderType=cv2.BORDER_CONSTANT)
    code = np.rint(code[border > 0]).astype(np.int64)  # the border pixels' codes (exact)
    perimeter = float(np.bincount(code, minlength=50)[:50] @ _PERIMETER_WEIGHTS)
    area = float(m.sum())
    if perimeter <= 0:
        return [area, perimeter, 0.0, 0.0]
    return [area, perimeter, 4.0 * math.pi * area / perimeter**2, area / perimeter]


def glcm_paper_np(q: np.ndarray, mask: np.ndarray, levels: int) -> list[float]:
    """Paper 003's seven texture features (``binjax.texture.glcm_features``' ``PAPER_FEATURES``,
    the default exponents), each the mean over the four angles of the symmetric, normalised
    GLCM at distance 1 of the masked pixels."""
    h, w = q.shape
    L = levels
    Ps = []
    for dr, dc in ANGLES_RC:
        r0, r1, c0, c1 = max(0, -dr), min(h, h - dr), max(0, -dc), min(w, w - dc)
        a, b = q[r0:r1, c0:c1], q[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        ok = mask[r0:r1, c0:c1] & mask[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        Ps.append(np.bincount(a[ok] * L + b[ok], minlength=L * L))
    P = np.asarray(Ps, np.float64).reshape(4, L, L)
    P = P + P.transpose(0, 2, 1)
    s = P.sum(axis=(1, 2), keepdims=True)
    p = P / np.where(s == 0, 1.0, s)
    g = np.arange(L, dtype=np.float64)
    I, J = g[:, None], g[None, :]  # noqa: E741
    absdiff = np.abs(I - J)
    off = absdiff > 0
    idm_w = np.where(off, 1.0 / np.where(off, absdiff, 1.0) ** 2, 0.0)
    pos = p > 0
    mu = np.sum(I * p, axis=(1, 2))
    di = I - mu[:, None, None]
    var = np.sum(p * di**2, axis=(1, 2))
    cov = np.sum(p * di * (J - mu[:, None, None]), axis=(1, 2))
    flat = np.sqrt(var) < _STD_EPS
    feats = np.stack([
        np.sum(p * p, axis=(1, 2)),
        -np.sum(np.where(pos, p * np.log(np.where(pos, p, 1.0)), 0.0), axis=(1, 2)),
        np.sum(absdiff**2 * p, axis=(1, 2)),
        np.sum(idm_w * p, axis=(1, 2)),
        np.where(flat, 1.0, cov / np.where(flat, 1.0, var)),
        np.sum(p / (1.0 + absdiff), axis=(1, 2)),
        np.sum((I + J - 2.0 * mu[:, None, None]) ** 2 * p, axis=(1, 2)),
    ], axis=1)  # fmt: skip
    return feats.mean(axis=0).tolist()


def features_np(gray: np.ndarray, mask: np.ndarray, *, levels: int) -> np.ndarray:
    """``binjax.texture.object_features``: (11,) float64, 4 shape then 7 texture features."""
    rows, cols = np.nonzero(mask)
    y0, y1, x0, x1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    q = np.zeros((y1 - y0 + 2, x1 - x0 + 2), np.int64)
    m = np.zeros(q.shape, bool)
    q[1:-1, 1:-1] = gray[y0:y1, x0:x1].astype(np.int64) * levels // LEVELS
    m[1:-1, 1:-1] = mask[y0:y1, x0:x1]
    return np.asarray(shape_np(m) + glcm_paper_np(q, m, levels))


# ------------------------------------------------------------------ decision and gripper
def decide_np(weights: dict, X: np.ndarray, threshold: float) -> tuple[int, float]:
    """Fisher's label and the distance-ratio cost (``binjax.classify.decide``,
    ``kind="distance"``); ``(UNKNOWN, nan)`` for a non-finite row."""
    X = np.asarray(X, np.float64)
    if not np.all(np.isfinite(X)):
        return UNKNOWN, float("nan")
    s = X @ weights["lda_coef"].T + weights["lda_intercept"]
    c = int(np.argmax(s))
    S = weights["lda_scalings"]
    D = np.linalg.norm(X @ S - weights["lda_means"] @ S, axis=-1)
    d_c = D[c]
    rival = float(np.min(np.delete(D, c))) if D.size > 1 else math.inf
    cost = rival / d_c if d_c > 0 else math.inf
    return int(weights["lda_classes"][c]), float(cost)


def cells_np(footprint_mm, cell_mm) -> tuple[list[bool], int]:
    """``binjax.classify.choose_cells``: which of the 4 cells are on, and how many."""
    f = np.asarray(footprint_mm, np.float64)
    if not np.all(np.isfinite(f)):
        return [False] * 4, 0
    a, b = (float(v) for v in cell_mm)
    L, W = float(np.max(f)), float(np.min(f))
    four = L >= 2 * a and W >= 2 * b
    row = not four and L >= 2 * a and W >= b
    col = not four and not row and W >= 2 * b and L >= a
    one = not (four or row or col) and L >= a and W >= b
    on = [four or row or col or one, four or row, four or col, four]
    return on, int(sum(on))


# ------------------------------------------------------------------ the pipeline
def check_sorting_bundle(config: dict, weights: dict, cameras, transforms) -> None:
    """InputError naming what a ``sorting`` bundle lacks (before any image is read)."""
    missing = [k for k in (*WEIGHT_NAMES, "reference_left", "reference_right") if k not in weights]
    if missing:
        raise InputError(f"pipeline kind 'sorting' needs weights {', '.join(missing)}")
    if len(cameras) < 2 or "T_base_cam0" not in (transforms or {}):
        raise InputError("pipeline kind 'sorting' needs two cameras and T_base_cam0 (fixed)")


def _result(found: bool, reason, objects, first=None) -> dict:
    out = {
        "found": found,
        "reason": reason,
        "centroid_px": None,
        "z_m": None,
        "blob_area_px": 0,
        "n_blobs": len(objects),
        "angle_rad": None,
        "features": [],
        "objects": objects,
        "objects_remaining": max(sum(o["pick"] for o in objects) - 1, 0),
    }
    if first is not None:
        out.update({k: first[k] for k in ("centroid_px", "z_m", "blob_area_px", "angle_rad")})
        out["T_base_tool"] = first["T_base_tool"]
    return out


def sorting_locate(left, right, *, config, weights, cameras, transforms) -> dict:
    """Every object of one belt frame, classified, and the picks (module docstring).

    Args:
        left, right: (H, W, 3) uint8 BGR images of camera 0 and camera 1.
        config, weights, cameras, transforms: the bundle's (module docstring).

    Returns:
        The Hema interface's dict for the first pick (``found``, ``reason``, ``centroid_px``,
        ``z_m``, ``T_base_tool`` at the capture time, ...) and ``objects``: one dict per left
        blob, most downstream first, with ``pick`` (bool), ``reason`` (None or why not),
        ``label``, ``cost``, ``p_base_m`` (3,), ``yaw_rad``, ``footprint_mm``, ``cells``
        (4 bools), ``T_base_tool`` ((4, 4) list at the capture time, or None).
    """
    check_sorting_bundle(config, weights, cameras, transforms)
    for name, img in (("left", left), ("right", right)):
        if img.ndim != 3 or img.shape[2] != 3:
            raise InputError(
                f"the {name} image must be a colour (H, W, 3) BGR image for the sorting pipeline"
            )
    seg = SegmentOptions(**{k: tuple(v) if isinstance(v, list) else v
                            for k, v in config.get("segment", {}).items()})  # fmt: skip
    om = [
        object_masks(img, weights[f"reference_{side}"], options=seg)
        for img, side in ((left, "left"), (right, "right"))
    ]
    cams = base_cameras(cameras, transforms["T_base_cam0"])
    pairs = dict(pair_np(om[0], om[1], cams, fundamental_from_projections(cams[0].P, cams[1].P)))
    levels = int(config.get("levels", 16))
    thr = float(config.get("cost_threshold", 1.2))
    paper = set(int(v) for v in config.get("paper_labels", (0, 1, 2, 3)))
    cell_mm = config.get("cell_mm", (60.0, 60.0))
    v = np.asarray(config.get("belt", {}).get("velocity_m_s", (0.0, 0.0, 0.0)), np.float64)
    colour = bool(config.get("colour_features", True))
    objects = []
    for a in range(1, om[0].n + 1):
        ml, (x0, y0) = object_crop(om[0], a)
        o = {"pick": False, "reason": None, "label": UNKNOWN, "cost": None, "p_base_m": None,
             "yaw_rad": None, "footprint_mm": None, "cells": [False] * 4, "T_base_tool": None,
             "centroid_px": om[0].centroids[a - 1].tolist(),
             "blob_area_px": int(om[0].areas[a - 1])}  # fmt: skip
        objects.append(o)
        b = pairs.get(a)
        if b is None:
            o["reason"] = "not_found: no right-image blob on this object's epipolar line"
            continue
        if touches_border(om[0], a) or touches_border(om[1], b):
            o["reason"] = "partial: the object crosses an image border (its outline is cut)"
            continue
        mr, off_r = object_crop(om[1], b)
        cl = om[0].centroids[a - 1]
        p = plane_centroid_np(cams, (ml, mr), offsets=((x0, y0), off_r))
        try:
            theta = hough_orientation(ml)
        except InputError:
            theta = moment_angle(ml)
        yaw = yaw_np(cams[0], cl, theta, float(p[2]))
        z_cam = (cams[0].T_cam_base[:3, :3] @ p + cams[0].T_cam_base[:3, 3])[2]
        px_m = z_cam / np.mean(cameras[0].intrinsics[:2])
        foot = footprint_px(ml) * 1e3 * px_m
        crop = np.ascontiguousarray(left[y0 : y0 + ml.shape[0], x0 : x0 + ml.shape[1]])
        gray = np.mean(crop, axis=2).round().astype(np.uint8)
        X = features_np(gray, ml, levels=levels)
        if colour:
            lab = cv2.cvtColor(crop, cv2.COLOR_BGR2Lab)[ml].astype(np.float64)
            X = np.concatenate([X, lab.mean(axis=0)])
        label, cost = decide_np(weights, X, thr)
        on, n_cells = cells_np(foot, cell_mm)
        T = tool_pose(p, (yaw + math.pi / 2) % math.pi - math.pi / 2)
        o.update(label=label, cost=cost, p_base_m=p.tolist(), yaw_rad=yaw, cells=on,
                 footprint_mm=foot.tolist(), T_base_tool=T.tolist(), z_m=float(z_cam),
                 angle_rad=float(theta))  # fmt: skip
        if label == UNKNOWN:
            o["reason"] = "unknown_class: a feature is not finite; left on the belt"
        elif label not in paper:
            o["reason"] = f"non_paper: class {label}; left on the belt"
        elif not cost >= thr:
            o["reason"] = (
                f"uncertain_class: cost {cost:.2f} < {thr:g} (the ultrasonic test decides;"
                " this runtime drives no probe)"
            )
        elif n_cells == 0:
            o["reason"] = f"too_small: footprint {foot[0]:.0f} x {foot[1]:.0f} mm fits no cell"
        else:
            o["pick"] = True
    vn = v / np.linalg.norm(v) if np.linalg.norm(v) > 0 else np.zeros(3)
    objects.sort(key=lambda o: -(np.asarray(o["p_base_m"]) @ vn) if o["p_base_m"] else math.inf)
    picks = [o for o in objects if o["pick"]]
    if not om[0].n:
        return _result(False, "empty belt: no object in the left image", objects)
    if not picks:
        return _result(False, f"no object to pick among {len(objects)}", objects)
    return _result(True, None, objects, picks[0])
