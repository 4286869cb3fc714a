"""Pipeline kinds of the runtime, keyed by the manifest's ``pipeline.kind``.

Every kind is a function ``locate(left, right, *, config, weights, cameras, transforms) ->
dict`` with uint8 (H, W) gray images (``(H, W, 3)`` BGR for the kinds in ``COLOUR_KINDS``;
``transforms``: the bundle's, name -> (4, 4) m) and the result keys of the Hema interface:
``found``, ``reason``, ``centroid_px`` ([x, y], full-size left image px), ``z_m`` (camera-0
depth of the object's top face, m), ``blob_area_px``, ``n_blobs``, ``angle_rad`` (blob major
axis in the image) and optionally ``objects_remaining``. A kind that locates a whole pose (a
tilted face) returns it as ``T_base_tool`` ((4, 4) list, base frame, m, tool z into the
face); the Picker then sends that pose (after the envelope and tilt checks) instead of
building a vertical one from ``centroid_px`` and ``z_m``. A kind that picks several objects
of one pair returns them as ``objects`` (dicts with ``pick``, ``T_base_tool``, ...;
``Picker.pick_all`` makes one pick of each). A new kind is a new entry here; the bundle
format does not change.

Kinds:
- ``hema``: ``binjax.runtime._hema_np.hema_locate_np`` (Hema et al., 000 / 001).
- ``stereo_plane``: ``binjax.runtime._stereo_plane.stereo_plane_locate``, paper 002's stereo
  top-face locator (binjax's picker; the twin of ``binjax.pick.locate_top_face``).
- ``sorting``: ``binjax.runtime._sorting.sorting_locate``, paper 003's recycling line: every
  object on the belt classified, a pick for each paper object (colour BGR images).
- ``blob_stereo``: Otsu (or a fixed threshold) on both images, the largest blob in each,
  its centroid triangulated through the rig (midpoint of the two rays). Config:
  ``{"threshold": "otsu" | 0..255, "min_area_px": int}``.
"""

from typing import NamedTuple

import cv2
import numpy as np

from ..errors import InputError
from ._camera_np import CameraNP, unproject_to_depth_np


def _hema(left, right, *, config, weights, cameras, transforms=None):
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


# The degenerate-case rule of binjax.stereo (its module docstring), repeated here because the
# runtime imports no JAX; tests/test_stereo.py checks that the two agree.
STATUS_PARALLEL = 1
STATUS_BEHIND = 2
STATUS_NONFINITE = 4
MIN_ANGLE_RAD = 1e-5


class MidpointNP(NamedTuple):
    """``triangulate_midpoint``'s result (numpy float64), as ``binjax.stereo.Triangulation``.

    Fields:
        p_cam0: (3,) point in camera 0's frame (m); finite even when ``ok`` is False.
        ok: True when ``status == 0``.
        status: bit flags ``STATUS_PARALLEL | STATUS_BEHIND | STATUS_NONFINITE``.
        gap_m: closest distance between the two rays (m).
        angle_rad: angle between the two rays, in [0, pi].
    """

    p_cam0: np.ndarray
    ok: bool
    status: int
    gap_m: float
    angle_rad: float


def triangulate_midpoint(
    cam0: CameraNP,
    cam1: CameraNP,
    q0: np.ndarray,
    q1: np.ndarray,
    *,
    min_angle_rad: float = MIN_ANGLE_RAD,
) -> MidpointNP:
    """Midpoint triangulation of one pixel pair through a rig, in camera 0's frame.

    The numpy twin of ``binjax.stereo.triangulate_midpoint``, with the same degenerate-case
    rule: rays within ``min_angle_rad`` of (anti-)parallel set ``STATUS_PARALLEL`` (the
    midpoint is then computed with ``sin(angle)^2`` clamped to ``sin(min_angle_rad)^2``); a
    point with z <= 0 in either camera, or a ray with z <= 0, sets ``STATUS_BEHIND``; a
    non-finite result sets ``STATUS_NONFINITE`` and is replaced by zeros. The point is
    always finite; check ``ok`` before using it.

    Args:
        cam0: camera 0 (the reference).
        cam1: camera 1; the pose is ``rt_cam1_cam0 = cam1.rt_cam_ref o cam0.rt_cam_ref^-1``
            (``cam1.rt_cam_ref`` itself for a rig, where camera 0 holds zeros).
        q0: (2,) pixel in camera 0; q1: (2,) pixel in camera 1.
        min_angle_rad: the parallel-ray threshold (rad).

    Returns:
        ``MidpointNP`` with ``p_cam0`` (3,) float64 (m).
    """
    q0 = np.asarray(q0, dtype=np.float64).reshape(2)
    q1 = np.asarray(q1, dtype=np.float64).reshape(2)
    if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(q1))):
        return MidpointNP(np.zeros(3), False, STATUS_NONFINITE, 0.0, 0.0)
    v0 = unproject_to_depth_np(cam0, q0, 1.0)[0]
    v1c = unproject_to_depth_np(cam1, q1, 1.0)[0]
    R0 = cv2.Rodrigues(np.asarray(cam0.rt_cam_ref[:3], np.float64).reshape(3, 1))[0]
    R1 = cv2.Rodrigues(np.asarray(cam1.rt_cam_ref[:3], np.float64).reshape(3, 1))[0]
    R10 = R1 @ R0.T
    t10 = cam1.rt_cam_ref[3:] - R10 @ cam0.rt_cam_ref[3:]
    c1 = -R10.T @ t10  # camera-1 centre in cam0
    with np.errstate(all="ignore"):
        u0 = v0 / np.linalg.norm(v0)
        u1 = R10.T @ v1c
        u1 = u1 / np.linalg.norm(u1)
        n = np.cross(u0, u1)
        nn = float(n @ n)
        angle = float(np.arctan2(np.sqrt(nn), u0 @ u1))
        floor = np.sin(min_angle_rad) ** 2
        parallel = nn < floor
        nn_safe = max(nn, floor)
        s = np.cross(c1, u1) @ n / nn_safe
        t = np.cross(c1, u0) @ n / nn_safe
        p = 0.5 * (s * u0 + c1 + t * u1)
        if parallel:
            gap = float(np.linalg.norm(c1 - (c1 @ u0) * u0))
        else:
            gap = float(abs(c1 @ n) / np.sqrt(nn))
        z1 = (R10 @ p + t10)[2]
    status = STATUS_PARALLEL if parallel else 0
    if p[2] <= 0 or z1 <= 0 or v0[2] <= 0 or v1c[2] <= 0:
        status |= STATUS_BEHIND
    if not (np.all(np.isfinite(p)) and np.isfinite(gap) and np.isfinite(angle)):
        status |= STATUS_NONFINITE
        p, gap, angle = np.zeros(3), 0.0, 0.0
    return MidpointNP(p, status == 0, status, gap, angle)


_WHY = {STATUS_PARALLEL: "rays parallel", STATUS_BEHIND: "point behind a camera"}


def _blob_stereo(left, right, *, config, weights, cameras, transforms=None):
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
    tri = triangulate_midpoint(cameras[0], cameras[1], a[0], b[0])
    if not tri.ok:
        why = ", ".join(w for bit, w in _WHY.items() if tri.status & bit) or "non-finite"
        return {
            "found": False,
            "reason": f"the two blob centroids do not triangulate ({why})",
            "centroid_px": a[0].tolist(),
            "z_m": None,
            "blob_area_px": a[1],
            "n_blobs": a[2],
            "angle_rad": a[3],
            "features": [],
        }
    return {
        "found": True,
        "reason": None,
        "centroid_px": a[0].tolist(),
        "z_m": float(tri.p_cam0[2]),
        "blob_area_px": a[1],
        "n_blobs": a[2],
        "angle_rad": a[3],
        "features": [],
        "objects_remaining": a[2] - 1,
    }


def _stereo_plane(left, right, *, config, weights, cameras, transforms=None):
    from ._stereo_plane import stereo_plane_locate

    return stereo_plane_locate(
        left, right, config=config, weights=weights, cameras=cameras, transforms=transforms
    )


def _sorting(left, right, *, config, weights, cameras, transforms=None):
    from ._sorting import sorting_locate

    return sorting_locate(
        left, right, config=config, weights=weights, cameras=cameras, transforms=transforms
    )


PIPELINES = {
    "hema": _hema,
    "blob_stereo": _blob_stereo,
    "stereo_plane": _stereo_plane,
    "sorting": _sorting,
}
#: the kinds that take colour (H, W, 3) BGR images (the others take (H, W) gray)
COLOUR_KINDS = {"sorting"}


def register_pipeline(kind: str, locate) -> None:
    """Add (or replace) a pipeline kind: ``locate(left, right, *, config, weights, cameras,
    transforms)``.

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
