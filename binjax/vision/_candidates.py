"""Candidate objects of paper 002 (step 1): thresholds, morphology, contours, size and shape.

Paper 002 binarises the (noise-reduced) image "with different thresholds", cleans the
binary images with morphological filters, extracts contours, keeps candidates by contour
size and makes each one's binary mask from its contour. ``find_candidates`` does that with
numpy and OpenCV on the host (no JAX tracing: contours are variable-length lists), and adds
what the later steps need: each candidate's minimum-area rectangle (``cv2.minAreaRect``),
its four corners in a fixed order, and a rectangularity filter that drops blobs that are
not box faces.

Corner order (``Candidate.corners_px``): clockwise as seen on the screen (x right, y down),
i.e. the positive shoelace orientation in pixel coordinates; corner 0 -> corner 1 is a long
edge (of the pair of opposite sides with the larger total length), the one pointing to image
+x (for an upright long edge: pointing up, -y); for a landscape rectangle that is top-left,
top-right, bottom-right, bottom-left, ArUco's order. For a square (pairs within 1e-4) the
four edges tie and the edge closest to +x starts.

Corner accuracy. Pixels follow ``docs/conventions.md`` (pixel (0, 0) is the centre of the
top-left pixel). A contour runs through the centres of the region's boundary pixels, so
``cv2.minAreaRect`` of it lies 0 to 1 px inside the true edge, and a global threshold far
from an object's own gray levels moves it further (by the blur). With ``refine`` (default)
each region is therefore binarised again at its own mid-level (between the median gray
inside it and in a ring around it), and its corners come from four sub-pixel edge lines:
gray profiles across each side of the coarse rectangle, their mid-level crossings
interpolated, a line fitted per side, adjacent lines intersected (about 0.2 px on
area-averaged drawings with noise, ``tests/test_pick_candidates.py``); where a side cannot
be fitted the ``minAreaRect`` corners are kept. (A polygon drawn by ``cv2.fillPoly`` at 1x
includes the pixels its edges cross: it is about 0.5 px larger per side than its vertices.)
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ._levels import atot_level_np, otsu_level_np


@dataclass(frozen=True)
class CandidateOptions:
    """Options of ``find_candidates`` (immutable; defaults for a 640 x 480 bin image).

    Fields:
        levels: base thresholds: ``"otsu"`` (``binjax.segment.otsu_level``), ``"atot"``
            (``binjax.segment.atot_level``, ATOT's per-image value of paper 000) or a gray
            level (float).
        offsets: gray-level offsets added to every base level; each ``level + offset``
            (clipped to [0, 255], duplicates removed) binarises the image once.
        polarity: ``"bright"`` (objects are ``gray > T``, OpenCV's THRESH_BINARY) or
            ``"dark"`` (objects are ``gray <= T``).
        blur_sigma_px: Gaussian noise reduction before thresholding (px; 0: none).
        morph_px: side of the square structuring element of the opening then closing
            (px; 0 or 1: none).
        area_px: ``(min, max)`` contour area (px^2); max ``None`` is half the image.
        min_rectangularity: keep contours with ``contour area / minAreaRect area >=`` this
            (a digitised rectangle is near 1, a disc pi/4 = 0.785, a triangle 0.5).
        max_iou: candidates from different thresholds overlapping by more than this
            intersection-over-union are one object: the more rectangular is kept.
        drop_border: drop contours touching the image border (objects cut by the frame).
        refine: re-threshold each region at its own mid-level (between the median gray
            inside and in a ring around it) before the rectangle fit, so that the corners
            do not move with the global threshold.
    """

    levels: Sequence[str | float] = ("otsu", "atot")
    offsets: Sequence[float] = (-20.0, 0.0, 20.0)
    polarity: str = "bright"
    blur_sigma_px: float = 1.0
    morph_px: int = 3
    area_px: tuple[float, float | None] = (100.0, None)
    min_rectangularity: float = 0.85
    max_iou: float = 0.5
    drop_border: bool = True
    refine: bool = True


@dataclass(frozen=True)
class Candidate:
    """One candidate object (a box face seen as a near-rectangular region). numpy, host side.

    Fields:
        mask: (H, W) bool, the region filled from its outer contour (the re-thresholded one
            with ``refine``).
        rect: ``cv2.minAreaRect`` of that contour, ``((cx, cy), (w, h), angle_deg)`` as
            OpenCV returns it (the coarse rectangle).
        center_px: (2,) float64 centre: the mean of ``corners_px``, pixel-centre convention.
        size_px: (2,) float64 ``(long, short)`` side lengths (px), each the mean of two
            opposite sides of ``corners_px``.
        angle_rad: float, direction of the long edge corner 0 -> corner 1, measured from
            image +x towards +y (clockwise on screen), in [-pi/2, pi/2) (-pi/2: pointing up).
        corners_px: (4, 2) float64 corners in the module's order (clockwise on screen,
            corner 0 -> 1 the long edge pointing to +x): the sub-pixel ones with
            ``refine``, else ``rect``'s.
        area_px: float, contour area (px^2, ``cv2.contourArea``).
        rectangularity: float, ``area_px`` over ``rect``'s area, in (0, 1].
        threshold: float, the global gray level whose binary image found this candidate.
    """

    mask: np.ndarray = field(repr=False)
    rect: tuple
    center_px: np.ndarray
    size_px: np.ndarray
    angle_rad: float
    corners_px: np.ndarray
    area_px: float
    rectangularity: float
    threshold: float


def order_corners(corners_px: np.ndarray) -> np.ndarray:
    """Put a rectangle's 4 corners (any cyclic order) in ``find_candidates``' order.

    Args:
        corners_px: (4, 2) corners in cyclic order (either orientation), px.

    Returns:
        (4, 2) float64: clockwise on screen (positive shoelace sum in x-right, y-down pixel
        coordinates), corner 0 -> corner 1 a long edge (the pair of opposite sides with the
        larger sum) pointing to +x (pointing up when the long edge is upright); for squares
        (pairs within 1e-4), the edge closest to +x.
    """
    c = np.asarray(corners_px, np.float64)
    if c.shape != (4, 2) or not np.all(np.isfinite(c)):
        raise InputError(f"corners must be 4 finite (x, y) pixels, got shape {c.shape}")
    x, y = c[:, 0], c[:, 1]
    if np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) < 0:
        c = c[::-1]
    e = np.roll(c, -1, axis=0) - c
    lengths = np.linalg.norm(e, axis=1)
    pair = np.array([lengths[0] + lengths[2], lengths[1] + lengths[3]])  # opposite sides
    long_ = np.tile(pair >= pair.max() * (1.0 - 1e-4), 2)
    dirx = e[:, 0] / np.maximum(lengths, 1e-300)
    diry = e[:, 1] / np.maximum(lengths, 1e-300)
    score = [
        (round(float(dirx[i]), 9), -float(diry[i])) if long_[i] else (-9.0, 0.0) for i in range(4)
    ]
    start = max(range(4), key=lambda i: score[i])
    return np.roll(c, -start, axis=0)


def _levels(gray: np.ndarray, options: CandidateOptions) -> list[float]:
    base = []
    for lv in options.levels:
        if lv == "otsu":  # == binjax.segment.otsu_level(gray) (OpenCV's THRESH_OTSU)
            base.append(otsu_level_np(gray))
        elif lv == "atot":  # == binjax.segment.atot_level(gray)
            base.append(atot_level_np(gray))
        elif isinstance(lv, int | float) and not isinstance(lv, bool) and math.isfinite(lv):
            base.append(float(lv))
        else:
            raise InputError(f"levels: expected 'otsu', 'atot' or a gray level, got {lv!r}")
    out = set()
    for b in base:
        for o in options.offsets:
            if not math.isfinite(float(o)):
                raise InputError(f"offsets must be finite gray levels, got {o!r}")
            out.add(min(max(b + float(o), 0.0), 255.0))
    return sorted(out)


def _iou(a: Candidate, b: Candidate, boxes: dict) -> float:
    (ax0, ay0, ax1, ay1), (bx0, by0, bx1, by1) = boxes[id(a)], boxes[id(b)]
    x0, y0, x1, y1 = max(ax0, bx0), max(ay0, by0), min(ax1, bx1), min(ay1, by1)
    if x0 >= x1 or y0 >= y1:
        return 0.0
    inter = np.count_nonzero(a.mask[y0:y1, x0:x1] & b.mask[y0:y1, x0:x1])
    union = np.count_nonzero(a.mask) + np.count_nonzero(b.mask) - inter
    return inter / max(union, 1)


def _clean(binary: np.ndarray, kernel) -> np.ndarray:
    if kernel is not None:
        binary = cv2.morphologyEx(binary, cv2.MORPH_OPEN, kernel)
        binary = cv2.morphologyEx(binary, cv2.MORPH_CLOSE, kernel)
    return binary


def _contrast(img: np.ndarray, cnt: np.ndarray):
    """The crop around a contour, its offset, the region within 4 px (neighbours excluded)
    and the median gray inside (eroded 2 px) and in a ring 4-6 px outside; None without
    contrast (4 gray levels)."""
    H, W = img.shape
    x, y, w, h = cv2.boundingRect(cnt)
    pad = 8
    x0, y0, x1, y1 = max(x - pad, 0), max(y - pad, 0), min(x + w + pad, W), min(y + h + pad, H)
    crop = img[y0:y1, x0:x1]
    region = np.zeros(crop.shape, np.uint8)
    cv2.drawContours(region, [cnt], -1, 1, thickness=cv2.FILLED, offset=(-x0, -y0))
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
    inner = cv2.erode(region, disc, iterations=1).astype(bool)
    near = cv2.dilate(region, disc, iterations=1).astype(bool)
    allowed = cv2.dilate(region, disc, iterations=2).astype(bool)
    ring = cv2.dilate(region, disc, iterations=3).astype(bool) & ~near
    if not inner.any() or not ring.any():
        return None
    inside, outside = float(np.median(crop[inner])), float(np.median(crop[ring]))
    if abs(inside - outside) < 4.0:
        return None
    return crop, (x0, y0), allowed, inside, outside


def _rethreshold(crop, offset, allowed, inside, outside, kernel):
    """The region binarised again at its own mid-level, within ``allowed``; its largest
    outer contour in image pixels (None if nothing is left)."""
    mid = 0.5 * (inside + outside)
    binary = ((crop > mid) if inside > outside else (crop < mid)) & allowed
    binary = _clean(binary.astype(np.uint8), kernel)
    contours, _ = cv2.findContours(binary, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    return max(contours, key=cv2.contourArea) + np.array(offset, np.int32)


def _subpixel_corners(img: np.ndarray, corners: np.ndarray, inside: float, outside: float):
    """Corners from four sub-pixel edge lines (None when an edge cannot be fitted).

    Along the middle 60 % of each side of the coarse rectangle, one gray profile per px is
    sampled across the side (bilinear, pixel-centre convention, offsets -4..4 px by 0.25);
    its mid-level crossing nearest the coarse side, linearly interpolated, is an edge point.
    A line ``offset = a + b s`` is fitted to each side's points (least squares, one round
    dropping points over 0.5 px off), and adjacent lines meet in the corners.
    """
    img32 = img.astype(np.float32)
    centre = corners.mean(axis=0)
    offsets = np.arange(-4.0, 4.0 + 1e-9, 0.25)
    lines = []
    for i in range(4):
        c0, c1 = corners[i], corners[(i + 1) % 4]
        L = float(np.linalg.norm(c1 - c0))
        t = (c1 - c0) / L
        n = np.array([-t[1], t[0]])
        if n @ (0.5 * (c0 + c1) - centre) < 0:
            n = -n  # outward
        s = np.arange(0.2 * L, 0.8 * L, 1.0)
        if len(s) < 4:
            return None
        pts = c0 + s[:, None, None] * t + offsets[None, :, None] * n  # (ns, no, 2)
        mapx = np.ascontiguousarray(pts[..., 0], np.float32)
        mapy = np.ascontiguousarray(pts[..., 1], np.float32)
        prof = cv2.remap(img32, mapx, mapy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        g = (prof.astype(np.float64) - outside) / (inside - outside) - 0.5
        clean = (g[:, 0] > 0.25) & (g[:, -1] < -0.25)
        cross = (g[:, :-1] >= 0) & (g[:, 1:] < 0)
        dist = np.where(cross, np.abs(offsets[:-1] + 0.125), np.inf)
        rows = np.arange(len(s))
        j = np.argmin(dist, axis=1)
        good = clean & np.isfinite(dist[rows, j])
        if good.sum() < 4:
            return None
        g0, g1 = g[rows, j], g[rows, j + 1]
        o = offsets[j] + 0.25 * g0 / np.where(good, g0 - g1, 1.0)
        s_ok, o_ok = s[good], o[good]
        A = np.column_stack([np.ones_like(s_ok), s_ok])
        coef = np.linalg.lstsq(A, o_ok, rcond=None)[0]
        keep = np.abs(A @ coef - o_ok) <= 0.5
        if keep.sum() < 4:
            return None
        a, b = np.linalg.lstsq(A[keep], o_ok[keep], rcond=None)[0]
        lines.append((c0 + a * n, t + b * n))
    out = np.empty((4, 2))
    for i in range(4):
        (p, d), (q, e) = lines[i - 1], lines[i]  # corner i joins side i-1 and side i
        M = np.column_stack([d, -e])
        if abs(np.linalg.det(M)) < 1e-9:
            return None
        u = np.linalg.solve(M, q - p)
        out[i] = p + u[0] * d
    if np.max(np.linalg.norm(out - corners, axis=1)) > 3.0:
        return None
    return out


def _candidate(cnt, T, shape, opt, a_min, a_max, img, levels) -> Candidate | None:
    H, W = shape
    area = float(cv2.contourArea(cnt))
    if not (a_min <= area <= a_max) or area <= 0.0:
        return None
    pts = cnt.reshape(-1, 2)
    if opt.drop_border and (
        pts[:, 0].min() <= 0 or pts[:, 1].min() <= 0
        or pts[:, 0].max() >= W - 1 or pts[:, 1].max() >= H - 1
    ):  # fmt: skip
        return None
    rect = cv2.minAreaRect(cnt)
    w, h = float(rect[1][0]), float(rect[1][1])
    if w * h <= 0.0:
        return None
    rectangularity = area / (w * h)
    if rectangularity < opt.min_rectangularity:
        return None
    corners = order_corners(cv2.boxPoints(rect).astype(np.float64))
    if levels is not None:
        fine = _subpixel_corners(img, corners, *levels)
        corners = corners if fine is None else order_corners(fine)
    e = np.roll(corners, -1, axis=0) - corners
    sides = np.linalg.norm(e, axis=1)
    a, b = 0.5 * (sides[0] + sides[2]), 0.5 * (sides[1] + sides[3])
    mask = np.zeros((H, W), np.uint8)
    cv2.drawContours(mask, [cnt], -1, 1, thickness=cv2.FILLED)
    return Candidate(
        mask=mask.astype(bool),
        rect=rect,
        center_px=corners.mean(axis=0),
        size_px=np.array([max(a, b), min(a, b)]),
        angle_rad=math.atan2(e[0, 1], e[0, 0]),
        corners_px=corners,
        area_px=area,
        rectangularity=rectangularity,
        threshold=float(T),
    )


def find_candidates(
    gray: npt.ArrayLike, *, options: CandidateOptions | None = None
) -> list[Candidate]:
    """Near-rectangular candidate regions of one gray image (paper 002, step 1).

    SYNOPSIS
        cands = find_candidates(left_gray)            # list of Candidate, largest first
        corners = np.stack([c.corners_px for c in cands])

    For each threshold (``CandidateOptions.levels`` + ``offsets``): the object mask of the
    blurred image (``gray > T``, or ``<= T`` for dark objects), an opening then a closing
    (``cv2.morphologyEx``, square element), outer contours (``cv2.findContours``,
    ``RETR_EXTERNAL``); a contour is kept when its area is in ``area_px``, its rectangularity
    (contour area over its ``cv2.minAreaRect`` area) reaches ``min_rectangularity`` and
    (``drop_border``) it does not touch the image border; with ``refine`` the region is first
    re-thresholded at its own mid-level and its corners fitted to sub-pixel edge lines (the
    module docstring). Candidates of different thresholds that overlap by more than
    ``max_iou`` are merged greedily, keeping the more rectangular (then the larger, then the
    lower threshold). numpy + OpenCV on the host (the Otsu and ATOT levels equal
    ``binjax.segment``'s, tests/test_pick_candidates.py); not traceable, not batched.

    Args:
        gray: (H, W) uint8 gray image (the left image of the pair).
        options: ``CandidateOptions`` (default: its defaults).

    Returns:
        list of ``Candidate`` (float64 pixels, pixel-centre convention), sorted by area,
        largest first (ties by centre y then x); empty when nothing qualifies.

    Raises:
        InputError: not a non-empty uint8 (H, W) array, or bad options.
    """
    opt = CandidateOptions() if options is None else options
    if (
        not isinstance(gray, np.ndarray)
        or gray.ndim != 2
        or gray.dtype != np.uint8
        or gray.size == 0
    ):
        shape = getattr(gray, "shape", None)
        dtype = getattr(gray, "dtype", type(gray).__name__)
        raise InputError(f"gray must be a non-empty uint8 (H, W) image, got {dtype} {shape}")
    if opt.polarity not in ("bright", "dark"):
        raise InputError(f"polarity must be 'bright' or 'dark', got {opt.polarity!r}")
    H, W = gray.shape
    a_min = float(opt.area_px[0])
    a_max = 0.5 * H * W if opt.area_px[1] is None else float(opt.area_px[1])
    if not (0.0 <= a_min <= a_max) or not (0.0 < opt.min_rectangularity <= 1.0):
        raise InputError(
            f"need 0 <= area_px min <= max and 0 < min_rectangularity <= 1, got"
            f" area_px={opt.area_px}, min_rectangularity={opt.min_rectangularity}"
        )
    img = np.ascontiguousarray(gray)
    if opt.blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), float(opt.blur_sigma_px))
    kernel = np.ones((opt.morph_px, opt.morph_px), np.uint8) if opt.morph_px > 1 else None

    found: list[Candidate] = []
    for T in _levels(gray, opt):
        binary = (img > T) if opt.polarity == "bright" else (img <= T)
        binary = _clean(binary.astype(np.uint8), kernel)
        contours, _ = cv2.findContours(binary, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        for cnt in contours:
            area = float(cv2.contourArea(cnt))
            if not (a_min <= area <= a_max) or area <= 0.0:
                continue
            levels = None
            if opt.refine:
                around = _contrast(img, cnt)
                if around is None:
                    continue
                cnt = _rethreshold(*around, kernel)
                if cnt is None:
                    continue
                levels = around[3:]
            cand = _candidate(cnt, T, (H, W), opt, a_min, a_max, img, levels)
            if cand is not None:
                found.append(cand)

    return _merge(found, opt.max_iou)


def _merge(found: list[Candidate], max_iou: float) -> list[Candidate]:
    """Greedy merge of overlapping candidates (the more rectangular, then the larger, then the
    lower level kept), sorted by area, largest first (ties by centre y then x)."""
    boxes = {}
    for c in found:
        ys, xs = np.nonzero(c.mask)
        boxes[id(c)] = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
    kept: list[Candidate] = []
    for c in sorted(found, key=lambda c: (-c.rectangularity, -c.area_px, c.threshold)):
        if all(_iou(c, k, boxes) <= max_iou for k in kept):
            kept.append(c)
    return sorted(kept, key=lambda c: (-c.area_px, c.center_px[1], c.center_px[0]))


def find_candidates_depth(
    disparity: np.ndarray,
    *,
    layer_px: float | None = None,
    n_layers: int = 3,
    levels_px: Sequence[float] | None = None,
    options: CandidateOptions | None = None,
) -> list[Candidate]:
    """Near-rectangular regions of the highest height layers of a dense disparity map.

    binjax's fallback for what no gray level separates (not paper 002's step 1): touching
    faces of one brightness, or printed faces that every threshold breaks apart. Objects
    lying on others are nearer the camera, so their faces stand out in disparity. With
    ``d_top`` the 99.5th percentile of the valid disparities, each level ``d_top - k
    layer_px`` (k = 1 .. ``n_layers``), or each of ``levels_px``, gives the binary image
    ``disparity > level``,
    cleaned, contoured and filtered exactly as ``find_candidates``' binary images
    (``options``' area, rectangularity, border and morphology rules; no gray-level
    refinement: the corners are the contour's ``cv2.minAreaRect``, so they carry the dense
    matcher's edge fattening, about one block radius); then merged the same way.

    Args:
        disparity: (H, W) float disparities (px); NaN or inf where invalid.
        layer_px: the disparity step between levels (px, > 0): about half an object's
            height in disparity at the top's distance (``d_top^2 h / (f b)``).
        n_layers: levels tried (>= 1).
        levels_px: instead of ``layer_px`` / ``n_layers``, the disparity levels themselves
            (px; e.g. steps of constant height: ``binjax.vision``'s depth fallback).
        options: ``CandidateOptions`` (its ``levels``, ``offsets``, ``polarity``,
            ``blur_sigma_px`` and ``refine`` do not apply).

    Returns:
        list of ``Candidate`` (``threshold``: the disparity level, px), largest first; empty
        when no disparity is valid or nothing qualifies.

    Raises:
        InputError: not an (H, W) array, bad ``layer_px`` / ``n_layers``, or both or
            neither of ``layer_px`` and ``levels_px``.
    """
    opt = CandidateOptions() if options is None else options
    d = np.asarray(disparity, np.float64)
    if d.ndim != 2 or d.size == 0:
        raise InputError(f"disparity must be a non-empty (H, W) array, got shape {d.shape}")
    if (layer_px is None) == (levels_px is None):
        raise InputError("give layer_px (steps below the top) or levels_px (the levels), one")
    if levels_px is not None:
        levels = [float(v) for v in levels_px]
        if not all(math.isfinite(v) for v in levels):
            raise InputError(f"levels_px must be finite disparities, got {levels}")
    elif not (math.isfinite(layer_px) and layer_px > 0) or int(n_layers) < 1:
        raise InputError(f"need layer_px > 0 and n_layers >= 1, got {layer_px}, {n_layers}")
    valid = np.isfinite(d)
    if not valid.any():
        return []
    H, W = d.shape
    a_min = float(opt.area_px[0])
    a_max = 0.5 * H * W if opt.area_px[1] is None else float(opt.area_px[1])
    kernel = np.ones((opt.morph_px, opt.morph_px), np.uint8) if opt.morph_px > 1 else None
    if levels_px is None:
        top = float(np.percentile(d[valid], 99.5))
        levels = [top - k * float(layer_px) for k in range(1, int(n_layers) + 1)]
    found: list[Candidate] = []
    for level in levels:
        binary = _clean((valid & (d > level)).astype(np.uint8), kernel)
        contours, _ = cv2.findContours(binary, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        for cnt in contours:
            cand = _candidate(cnt, level, (H, W), opt, a_min, a_max, None, None)
            if cand is not None:
                found.append(cand)
    return _merge(found, opt.max_iou)
