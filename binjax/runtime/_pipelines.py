"""Pipeline kinds of the runtime, keyed by the manifest's ``pipeline.kind``.

Every kind is a function ``locate(left, right, *, config, weights, cameras) -> dict`` with
uint8 (H, W) gray images and the result keys of the Hema interface: ``found``, ``reason``,
``centroid_px`` ([x, y], full-size left image px), ``z_m`` (camera-0 depth of the object's top
face, m), ``blob_area_px``, ``n_blobs``, ``angle_rad`` (blob major axis in the image) and
optionally ``objects_remaining``. A new kind (e.g. 002/003's stereo triangulation) is a new
entry here; the bundle format does not change.

Kinds:
- ``hema``: ``binjax.runtime._hema_np.hema_locate_np`` (Hema et al., 000 / 001).
- ``blob_stereo``: Otsu (or a fixed threshold) on both images, the largest blob in each,
  its centroid triangulated through the rig (midpoint of the two rays). Config:
  ``{"threshold": "otsu" | 0..255, "min_area_px": int}``.
"""

import cv2
import numpy as np

from ..errors import InputError
from ._camera_np import CameraNP, unproject_to_depth_np


def _hema(left, right, *, config, weights, cameras):
    from ._hema_np import hema_locate_np

    return hema_locate_np(left, right, config=config, weights=weights)


def _largest_blob(img: np.ndarray, threshold, min_area: int):
    if threshold == "otsu":
        _, mask = cv2.threshold(img, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    else:
        _, mask = cv2.threshold(img, int(threshold), 255, cv2.THRESH_BINARY)
    n, labels, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
    areas = stats[1:, cv2.CC_STAT_AREA]
    keep = np.flatnonzero(areas >= min_area)
    if keep.size == 0:
        return None
    k = 1 + keep[np.argmax(areas[keep])]
    x, y, w, h = stats[k, :4]
    m = cv2.moments((labels[y : y + h, x : x + w] == k).astype(np.uint8), binaryImage=True)
    angle = 0.5 * np.arctan2(2 * m["mu11"], m["mu20"] - m["mu02"])
    return cents[k].astype(np.float64), int(areas[k - 1]), int(keep.size), float(angle)


def triangulate_midpoint(
    cam0: CameraNP, cam1: CameraNP, q0: np.ndarray, q1: np.ndarray
) -> np.ndarray:
    """Midpoint triangulation of one pixel pair through a rig, in camera 0's frame.

    Args:
        cam0: camera 0 (the reference).
        cam1: camera 1, ``rt_cam_ref`` = rt_cam1_cam0 (rad, m).
        q0: (2,) pixel in camera 0; q1: (2,) pixel in camera 1.

    Returns:
        (3,) float64 point ``p_cam0`` (m).
    """
    v0 = unproject_to_depth_np(cam0, q0, 1.0)[0]
    v1c = unproject_to_depth_np(cam1, q1, 1.0)[0]
    R10 = cv2.Rodrigues(cam1.rt_cam_ref[:3].reshape(3, 1))[0]
    t10 = cam1.rt_cam_ref[3:]
    c1 = -R10.T @ t10  # camera-1 centre in cam0
    v1 = R10.T @ v1c
    A = np.column_stack([v0, -v1])
    s, t = np.linalg.lstsq(A, c1, rcond=None)[0]
    return 0.5 * (s * v0 + c1 + t * v1)


def _blob_stereo(left, right, *, config, weights, cameras):
    thr = config.get("threshold", "otsu")
    min_area = int(config.get("min_area_px", 20))
    if len(cameras) < 2:
        raise InputError("pipeline kind 'blob_stereo' needs two cameras in the bundle")
    a = _largest_blob(left, thr, min_area)
    b = _largest_blob(right, thr, min_area)
    if a is None or b is None:
        side = "left" if a is None else "right"
        return {
            "found": False,
            "reason": f"no blob of >= {min_area} px in the {side} image",
            "centroid_px": None,
            "z_m": None,
            "blob_area_px": 0,
            "n_blobs": 0,
            "angle_rad": None,
            "features": [],
        }
    p = triangulate_midpoint(cameras[0], cameras[1], a[0], b[0])
    return {
        "found": True,
        "reason": None,
        "centroid_px": a[0].tolist(),
        "z_m": float(p[2]),
        "blob_area_px": a[1],
        "n_blobs": a[2],
        "angle_rad": a[3],
        "features": [],
        "objects_remaining": a[2] - 1,
    }


PIPELINES = {"hema": _hema, "blob_stereo": _blob_stereo}


def register_pipeline(kind: str, locate) -> None:
    """Add (or replace) a pipeline kind: ``locate(left, right, *, config, weights, cameras)``.

    Args:
        kind: the manifest's ``pipeline.kind`` it serves.
        locate: a function returning the Hema result dict (see the module docstring).
    """
    if not isinstance(kind, str) or not kind:
        raise InputError(f"a pipeline kind must be a non-empty string, got {kind!r}")
    PIPELINES[kind] = locate


def get_pipeline(kind: str):
    """The locate function of ``kind``; InputError naming the known kinds otherwise."""
    if kind not in PIPELINES:
        raise InputError(
            f"pipeline kind {kind!r} is not known to this runtime; known: {', '.join(PIPELINES)}"
        )
    return PIPELINES[kind]
