"""Paper 003, steps 1-2 together: object masks from the occupied sub-frames (numpy + OpenCV;
shared by ``binjax.recycle`` and the runtime's ``sorting`` pipeline).

``object_masks`` runs the paper's segmentation on the sub-frames that ``occupied_subframes``
marks, and only on those: median filter (with a halo of real neighbouring pixels, so a
sub-frame's border is filtered as in the whole image), one histogram over all occupied
sub-frames' pixels, a threshold level (Otsu, or the first histogram minimum), the binary
mask, and 8-connected components labelled on the full-frame mask, which is zero outside the
occupied sub-frames. Labelling the whole frame, not each sub-frame, keeps an
object that crosses a sub-frame bound one object (the paper names "detection of the bounds of
the sub-frames" as a problem). The pixels of an object that fall in a sub-frame that is not
occupied (fewer than ``min_fraction`` changed pixels there) are not in its mask.

Rules (``SegmentOptions.rule``), the quantity ``q`` that is thresholded, object = ``q > T``:

- ``"colour"`` (default, binjax's reading of the paper's colour-dependent threshold):
  ``q = max_c |I_c - R_c|``, the largest per-channel change from the empty-belt reference;
  ``T`` is floored at ``diff_threshold``. It finds dark objects on a light belt and objects of
  the belt's brightness but another hue.
- ``"brightness"``: ``q`` = the gray level of the frame itself (``cv2.COLOR_BGR2GRAY``),
  Otsu's brighter class: white sheets on a darker belt. A dark object on a light belt gets the
  belt as its mask (the paper's "in cases of dark colored objects this method failed").
- ``"signed"``: ``q = gray(I) - gray(R)`` saturated at 0 (uint8 subtraction, as MATLAB's
  ``-`` on uint8 images), floored at ``diff_threshold``: only objects brighter than the belt.

One level ``T`` serves all occupied sub-frames of a frame (not one per sub-frame), so a mask is
continuous across sub-frame bounds.

Linear gamma (``linear_gamma``) is not applied before the threshold: a linear stretch keeps the
order of the levels, so it moves neither Otsu's class split (up to the 256-level quantisation)
nor a valley, while stretching a narrow histogram onto 256 levels leaves empty bins between
the occupied ones (a comb) whose dips read as false first minima. The level is found on the
unstretched histogram; ``ObjectMasks.limits`` gives the stretch for the image that features
(``binjax.texture``) or a display use.
"""

from dataclasses import dataclass

import cv2
import numpy as np

from ..base import LEVELS
from ..errors import InputError
from ._belt_levels import (
    METHODS,
    _check_ksize,
    _check_percentiles,
    check_valley_options,
    histogram_level_np,
    stretch_limits,
)
from ._subframes import (
    DETECTION_THRESHOLD,
    _check_occupancy_options,
    _occupied,
    check_same,
    difference_image,
    subframe_grid,
)

RULES = ("colour", "brightness", "signed")


@dataclass(frozen=True)
class SegmentOptions:
    """Options of ``object_masks`` (immutable; ``dataclasses.replace`` to change one).

    Fields:
        grid: ``(rows, cols)`` sub-frames (``subframe_grid``).
        diff_threshold: occupancy threshold on the colour difference (gray levels; the
            paper's detection threshold 24) and the floor of ``T`` for the ``"colour"`` and
            ``"signed"`` rules.
        min_fraction: share of a sub-frame's pixels above ``diff_threshold`` that occupies it.
        rule: ``"colour"``, ``"brightness"`` or ``"signed"`` (module docstring).
        method: ``"otsu"`` or ``"valley"`` (first histogram minimum, Otsu where none).
        median_ksize: median filter size (odd px; 1: none).
        percentiles: linear gamma's ``(low, high)`` percentiles (%) for ``ObjectMasks.limits``.
        smooth: the valley finder's moving-average width (levels, odd).
        min_area_px: components smaller than this (px) are dropped.
        close_px: radius (px) of a morphological closing (elliptic, ``2 r + 1`` across) of
            the thresholded mask before labelling; 0: none (the paper's pipeline). It joins
            the pieces of an object that dark print splits, and can join two objects closer
            than about ``2 r`` px.
        fill_holes: fill each component's interior holes (dark print, a dark photo inside a
            sheet) before labelling; False: the paper's pipeline.
    """

    grid: tuple[int, int] = (4, 4)
    diff_threshold: float = DETECTION_THRESHOLD
    min_fraction: float = 0.005
    rule: str = "colour"
    method: str = "otsu"
    median_ksize: int = 5
    percentiles: tuple[float, float] = (0.0, 99.5)
    smooth: int = 5
    min_area_px: int = 50
    close_px: int = 0
    fill_holes: bool = False


def _close_and_fill(mask, member_boxes, origin, o) -> np.ndarray:
    """``SegmentOptions.close_px`` / ``fill_holes`` on one group's mask (uint8 0 / 1), kept
    inside the group's own sub-frames."""
    X0, Y0 = origin
    inside = np.zeros_like(mask)
    for x0, y0, x1, y1 in member_boxes:
        inside[y0 - Y0 : y1 - Y0, x0 - X0 : x1 - X0] = 1
    if o.close_px > 0:
        r = int(o.close_px)
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        pad = cv2.copyMakeBorder(mask, r, r, r, r, cv2.BORDER_CONSTANT, value=0)
        mask = cv2.morphologyEx(pad, cv2.MORPH_CLOSE, k)[r:-r, r:-r]
    if o.fill_holes:
        outer, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        filled = np.zeros_like(mask)
        cv2.drawContours(filled, outer, -1, 1, thickness=cv2.FILLED)
        mask = filled
    return mask & inside


@dataclass(frozen=True)
class ObjectMasks:
    """The objects segmented in one frame (numpy, host side).

    Fields:
        labels: (H, W) int32, 0 background, ``1..n`` the objects (numbered group by group of
            8-adjacent occupied sub-frames, in the raster order of their first pixel within a
            group); ``labels == k`` is object k's mask.
        n: number of objects.
        areas: (n,) int64 pixels; object k is row ``k - 1``.
        centroids: (n, 2) float64 ``(x, y)`` px, the mean of the mask's pixel centres (pixel
            (0, 0) is the centre of the top-left pixel).
        boxes: (n, 4) int64 ``(x0, y0, x1, y1)``, end exclusive.
        occupied: (rows, cols) bool, ``occupied_subframes``'s answer.
        level: the threshold in the units of the rule's ``q`` (gray levels): object is
            ``q > level``; NaN when no sub-frame is occupied.
        limits: linear gamma's ``(lo, hi)``: the ``percentiles`` of ``q`` over the occupied
            sub-frames (``cv2.LUT(q, ...)`` of the stretch gives the enhanced image).
        rule: the rule used.
    """

    labels: np.ndarray
    n: int
    areas: np.ndarray
    centroids: np.ndarray
    boxes: np.ndarray
    occupied: np.ndarray
    level: float
    limits: tuple[int, int]
    rule: str


def _check_options(o: SegmentOptions) -> None:
    if not isinstance(o, SegmentOptions):
        raise InputError(f"options: expected a SegmentOptions, got {type(o).__name__}")
    if o.rule not in RULES:
        raise InputError(f"rule must be one of {RULES}, got {o.rule!r}")
    if o.method not in METHODS:
        raise InputError(f"method must be one of {METHODS}, got {o.method!r}")
    _check_occupancy_options(o.diff_threshold, o.min_fraction)
    _check_ksize(o.median_ksize)
    _check_percentiles(o.percentiles)
    check_valley_options(o.smooth, 0)
    if not isinstance(o.min_area_px, int | np.integer) or o.min_area_px < 1:
        raise InputError(f"min_area_px must be an integer >= 1, got {o.min_area_px!r}")
    if not isinstance(o.close_px, int | np.integer) or o.close_px < 0:
        raise InputError(f"close_px must be an integer >= 0 (0: no closing), got {o.close_px!r}")


def _gray(image: np.ndarray) -> np.ndarray:
    if image.ndim == 2:
        return image
    if image.shape[2] == 1:
        return image[:, :, 0]
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)


def _filtered(src: np.ndarray, box, ksize: int) -> np.ndarray:
    # median of one sub-frame with a halo of real pixels: equal to the whole frame's median there
    x0, y0, x1, y1 = box
    if ksize == 1:
        return src[y0:y1, x0:x1]
    r = ksize // 2
    h, w = src.shape
    ya, yb, xa, xb = max(0, y0 - r), min(h, y1 + r), max(0, x0 - r), min(w, x1 + r)
    out = cv2.medianBlur(np.ascontiguousarray(src[ya:yb, xa:xb]), ksize)
    return out[y0 - ya : y0 - ya + (y1 - y0), x0 - xa : x0 - xa + (x1 - x0)]


def object_masks(
    image: np.ndarray,
    reference: np.ndarray,
    *,
    options: SegmentOptions | None = None,
) -> ObjectMasks:
    """Segment the objects of one frame against its empty-belt reference (paper 003, 1-2).

    SYNOPSIS
        ref = reference_frames(empty_frames)
        obj = object_masks(frame, ref)                 # obj.n, obj.labels, obj.centroids
        obj = object_masks(frame, ref, options=SegmentOptions(method="valley"))

    The steps and the three rules are in the module docstring. Only occupied sub-frames are
    filtered and thresholded; components are labelled on the full frame (an object across a
    sub-frame bound stays one object). An empty belt gives ``n == 0``.

    Args:
        image: (H, W) or (H, W, 3) uint8 frame (BGR for the ``"brightness"`` rule).
        reference: the same shape (``reference_frames``).
        options: ``SegmentOptions`` (default ``SegmentOptions()``).

    Returns:
        ``ObjectMasks`` (numpy).
    """
    o = SegmentOptions() if options is None else options
    check_same(image, reference)
    _check_options(o)
    g = subframe_grid(image.shape, grid=o.grid)
    d = difference_image(image, reference)
    occupied = _occupied(d, g, o.diff_threshold, o.min_fraction)
    labels = np.zeros(g.image_shape, np.int32)
    boxes = g.boxes[occupied.reshape(-1)].tolist()  # [x0, y0, x1, y1] Python ints
    if not boxes:
        empty = np.zeros((0,), np.int64)
        return ObjectMasks(
            labels, 0, empty, np.zeros((0, 2)), np.zeros((0, 4), np.int64), occupied,
            float("nan"), (0, 0), o.rule,
        )  # fmt: skip
    if o.rule == "colour":
        src = d
    elif o.rule == "brightness":
        src = _gray(image)
    else:
        src = cv2.subtract(_gray(image), _gray(reference))
    q = [_filtered(src, b, o.median_ksize) for b in boxes]
    counts = sum(np.bincount(s.reshape(-1), minlength=LEVELS) for s in q)
    lo, hi = stretch_limits(counts, o.percentiles)
    level = histogram_level_np(counts, o.method, smooth=int(o.smooth))
    if o.rule != "brightness":
        level = max(level, float(o.diff_threshold))
    # Objects can only span 8-adjacent occupied sub-frames: label each group of them on its
    # bounding rectangle (zero outside the group's own sub-frames), so an object across a
    # sub-frame bound stays one component and the cost follows the occupied area.
    n_groups, groups = cv2.connectedComponents(occupied.view(np.uint8), connectivity=8)
    group_of = groups.reshape(-1)[occupied.reshape(-1)].tolist()
    areas, cents, obj_boxes, n = [], [], [], 0
    for grp in range(1, n_groups):
        members = [k for k, gk in enumerate(group_of) if gk == grp]
        X0, Y0 = min(boxes[k][0] for k in members), min(boxes[k][1] for k in members)
        X1, Y1 = max(boxes[k][2] for k in members), max(boxes[k][3] for k in members)
        mask = np.zeros((Y1 - Y0, X1 - X0), np.uint8)
        for k in members:
            x0, y0, x1, y1 = boxes[k]
            mask[y0 - Y0 : y1 - Y0, x0 - X0 : x1 - X0] = q[k] > level
        if o.close_px > 0 or o.fill_holes:
            mask = _close_and_fill(mask, [boxes[k] for k in members], (X0, Y0), o)
        n_all, lab, st, c = cv2.connectedComponentsWithStatsWithAlgorithm(
            mask, 8, cv2.CV_32S, cv2.CCL_WU
        )
        keep = np.nonzero(st[1:, cv2.CC_STAT_AREA] >= o.min_area_px)[0] + 1
        remap = np.zeros(n_all, np.int32)
        remap[keep] = np.arange(n + 1, n + 1 + keep.size, dtype=np.int32)
        view = labels[Y0:Y1, X0:X1]
        np.copyto(view, remap[lab], where=lab > 0)  # rectangles of two groups may overlap
        st = st[keep]
        areas.append(st[:, cv2.CC_STAT_AREA])
        cents.append(c[keep] + np.array([X0, Y0], np.float64))
        x, y, bw, bh = (st[:, j] for j in range(4))
        obj_boxes.append(np.stack([x + X0, y + Y0, x + X0 + bw, y + Y0 + bh], axis=1))
        n += int(keep.size)
    return ObjectMasks(
        labels=labels,
        n=n,
        areas=np.concatenate(areas).astype(np.int64),
        centroids=np.concatenate(cents).astype(np.float64),
        boxes=np.concatenate(obj_boxes).astype(np.int64),
        occupied=occupied,
        level=level,
        limits=(lo, hi),
        rule=o.rule,
    )


def object_crop(om: ObjectMasks, label: int, *, margin: int = 1) -> tuple[np.ndarray, tuple]:
    """Object ``label``'s mask on its box (``margin`` px of background around it, clipped to
    the image), and where the crop's (0, 0) lies in the image.

    Per-object steps on the crop cost what the object costs, not the frame; shape, outline,
    orientation and texture are unchanged by it (offset the outline's pixels by the corner).

    Args:
        om: a frame's ``ObjectMasks``. label: 1..n. margin: px.

    Returns:
        ``(mask (h, w) bool, (x0, y0) int px)``.
    """
    if not 1 <= label <= om.n:
        raise InputError(f"object_crop: label must be in 1..{om.n}, got {label}")
    x0, y0, x1, y1 = (int(v) for v in om.boxes[label - 1])
    h, w = om.labels.shape
    x0, y0, x1, y1 = (
        max(0, x0 - margin),
        max(0, y0 - margin),
        min(w, x1 + margin),
        min(h, y1 + margin),
    )
    return om.labels[y0:y1, x0:x1] == label, (x0, y0)


def touches_border(om: ObjectMasks, label: int) -> bool:
    """Whether object ``label``'s box touches the image border: its outline is then cut by
    the image, and a centroid of it is not the object's (the line leaves it unlocated)."""
    x0, y0, x1, y1 = (int(v) for v in om.boxes[label - 1])
    h, w = om.labels.shape
    return x0 <= 0 or y0 <= 0 or x1 >= w or y1 >= h


def footprint_px(mask: np.ndarray) -> np.ndarray:
    """(2,) float64 px: the sides (long first) of the mask's minimum-area rectangle of pixel
    centres (``cv2.minAreaRect``), from its outer outline (the hull of the outline's pixel
    centres is the hull of all of them: the same rectangle at a fraction of the points)."""
    cs, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    pts = np.concatenate([c[:, 0, :] for c in cs]).astype(np.float32)
    return np.sort(np.asarray(cv2.minAreaRect(pts)[1], np.float64))[::-1]


def _polygon_centroid(x, y) -> np.ndarray:
    """Area centroid of a closed polygon (shoelace); the vertices' mean if it has no area."""
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    c = x * y1 - x1 * y
    A = 0.5 * np.sum(c)
    if abs(A) < 1e-18:
        return np.array([np.mean(x), np.mean(y)])
    return np.array([np.sum((x + x1) * c), np.sum((y + y1) * c)]) / (6.0 * A)


def outline_px(mask: np.ndarray, *, offset=(0, 0)) -> np.ndarray:
    """(n, 2) float64 px: the pixel centres of the mask's largest outer outline
    (``cv2.findContours``, every boundary pixel), ``offset`` (x, y) added (a crop's corner)."""
    cs, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return max(cs, key=cv2.contourArea)[:, 0, :].astype(np.float64) + np.asarray(offset, float)


def plane_centroid_from_rays(rays) -> np.ndarray:
    """The flat face's centroid where two cameras' outline rays, cut by the horizontal plane
    z = Z, enclose regions with the same centroid (``binjax.recycle.plane_centroid_stereo``).

    Each ray meets the plane at ``C + (Z - C_z) k`` (``k = u / u_z``): the cut outline is the
    polygon ``k`` scaled by ``Z - C_z`` about the point under the camera centre, so its area
    centroid is ``C_xy + (Z - C_z) g`` (``g`` the centroid of ``k``) and the two centroids'
    gap along the baseline is linear in Z: Z is its root, in closed form.

    Args:
        rays: ``((C0, u0), (C1, u1))``: each camera's centre (3,) and outline rays (n, 3) in
            the frame whose z is up (m; rays any length, z != 0).

    Returns:
        (3,) float64: the mean of the two centroids at Z, and Z; NaN where the outlines have
        no parallax along the baseline.
    """
    (C0, u0), (C1, u1) = rays
    g0 = _polygon_centroid(u0[:, 0] / u0[:, 2], u0[:, 1] / u0[:, 2])
    g1 = _polygon_centroid(u1[:, 0] / u1[:, 2], u1[:, 1] / u1[:, 2])
    base = (C1 - C0)[:2] / np.linalg.norm((C1 - C0)[:2])
    # centroid_k(Z) = C_k,xy + (Z - C_k,z) g_k; (centroid_0 - centroid_1) . base = A + Z B
    A = (C0[:2] - C0[2] * g0 - C1[:2] + C1[2] * g1) @ base
    B = (g0 - g1) @ base
    Z = -A / B if abs(B) > 1e-15 else np.nan  # no parallax between the outlines: no height
    c0, c1 = C0[:2] + (Z - C0[2]) * g0, C1[:2] + (Z - C1[2]) * g1
    return np.array([*(0.5 * (c0 + c1)), Z])


def pair_by_epipolar(
    q_left, q_right, areas_left, areas_right, F, *, max_px: float = 15.0, area_ratio: float = 2.0
) -> list[tuple[int, int]]:
    """Pair a frame's left and right blobs by the epipolar line (``binjax.recycle.
    pair_objects``' rule): each left blob, in order, takes the nearest unused right blob
    within ``max_px`` of its epipolar line whose area is within a factor ``area_ratio``.

    Args:
        q_left, q_right: (n, 2), (m, 2) the blobs' centroids in the pinhole images (px).
        areas_left, areas_right: (n,), (m,) px. F: (3, 3), ``x_r^T F x_l = 0``.

    Returns:
        list of (left label, right label), labels from 1; a left blob without a match is left
        out.
    """
    q_right = np.asarray(q_right, np.float64).reshape(-1, 2)
    a_r = np.asarray(areas_right, np.float64)
    pairs, used = [], set()
    q_left = np.asarray(q_left, np.float64).reshape(-1, 2)
    for i, (q, a) in enumerate(zip(q_left, areas_left, strict=True)):
        line = F @ np.array([*q, 1.0])
        d = np.abs(q_right @ line[:2] + line[2]) / np.hypot(*line[:2])
        ratio = a_r / float(a)
        ok = (d < max_px) & (ratio > 1.0 / area_ratio) & (ratio < area_ratio)
        for j in np.argsort(d):
            if ok[j] and j not in used:
                pairs.append((i + 1, int(j) + 1))
                used.add(int(j))
                break
    return pairs


def fundamental_from_projections(P0, P1) -> np.ndarray:
    """F of two pinhole cameras from their (3, 4) projection matrices (one frame, any scale):
    ``x_1^T F x_0 = 0`` for the pixels of one point, ``F = [P1 C0]_x P1 P0^+`` (C0 camera
    0's centre, the null vector of P0)."""
    P0, P1 = np.asarray(P0, np.float64), np.asarray(P1, np.float64)
    C0 = np.linalg.svd(P0)[2][-1]
    e1 = P1 @ C0
    ex = np.array([[0, -e1[2], e1[1]], [e1[2], 0, -e1[0]], [-e1[1], e1[0], 0]])
    return ex @ P1 @ np.linalg.pinv(P0)
