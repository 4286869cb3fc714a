"""Find a target's points in images with OpenCV."""

import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..targets import Target, load_target
from ._cube import cube_points

# OpenCV's samples/cpp/stereo_calib.cpp refinement.
_SUBPIX_WIN = (11, 11)
_SUBPIX_ZERO = (-1, -1)
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 30, 0.01)
_CHESSBOARD_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
_CHESSBOARD_SB_FLAGS = (
    cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
)
MIN_CHARUCO_CORNERS = 6
# AprilTag corners: cv2.aruco's cornerSubPix stage (window 2*5+1 px), then edge lines.
_TAG_SUBPIX_WIN = 5
_TAG_EDGE_STEP_PX = 0.25  # sampling step across an edge
# an edge-refined corner further than this from cornerSubPix's is dropped (cornerSubPix's kept)
_TAG_EDGE_MAX_SHIFT_PX = 2.0


@dataclass(frozen=True)
class Detection:
    """A target's points found (or not) in one image.

    Fields:
        name: the image's file name (``detect_images``) or the ``name`` given to ``detect``.
        imagersize: ``(width, height)`` in pixels; ``(0, 0)`` for an unreadable file.
        q: (N, 2) float64 pixel coordinates, (0, 0) the centre of the top-left pixel (as cv2).
        ids: (N,) int64 indices into ``target.points``, one per row of ``q``.
        reason: why nothing was found, or None when the target was detected.
        attempt: which of ``detect``'s attempts found the points (None when nothing was found,
            or for a Detection made by hand):
            circle grids ``"<blobs>[+clustering]/<dark|light>"``, ``<blobs>`` ``"default"``
            (OpenCV's default SimpleBlobDetector) or ``"wide"`` (minArea 8 px), e.g.
            ``"default/dark"``, ``"wide+clustering/light"``; chessboards
            ``"findChessboardCorners"`` or ``"findChessboardCornersSB"``; ChArUco
            ``"CharucoDetector"``; AprilTag ``"ArucoDetector"``; circle cube
            ``"blobs+lattice faces <found faces>"``, with ``" (<faces> not found)"`` when a
            face is missing (the view still counts with two faces or more), e.g.
            ``"blobs+lattice faces -z -x (-y not found)"``.
    """

    name: str
    imagersize: tuple[int, int]
    # given as any array-like; __post_init__ stores read-only np.ndarray (N, 2) float64 / (N,) int64
    q: npt.ArrayLike
    ids: npt.ArrayLike
    reason: str | None = None
    attempt: str | None = None

    def __post_init__(self):
        q = np.array(self.q, dtype=np.float64).reshape(-1, 2)
        ids = np.array(self.ids, dtype=np.int64).reshape(-1)
        if len(q) != len(ids):
            raise ValueError(f"Detection: {len(q)} points but {len(ids)} ids")
        q.setflags(write=False)
        ids.setflags(write=False)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "ids", ids)
        object.__setattr__(self, "imagersize", (int(self.imagersize[0]), int(self.imagersize[1])))

    @property
    def ok(self) -> bool:
        """True when the target was detected (``reason is None``)."""
        return self.reason is None

    def __len__(self) -> int:
        return len(self.ids)


def _failed(name: str, imagersize, reason: str) -> Detection:
    return Detection(name, imagersize, np.zeros((0, 2)), np.zeros(0, dtype=np.int64), reason)


def _gray(image) -> np.ndarray:
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise InputError(f"detect needs a uint8 image, got dtype {image.dtype}")
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
    if image.ndim != 2:
        raise InputError(
            f"detect needs a grey (H, W) or BGR (H, W, 3) image, got shape {image.shape}"
        )
    return np.ascontiguousarray(image)


def _chessboard(gray, t: Target):
    size = (t.cols, t.rows)
    attempt = "findChessboardCorners"
    found, corners = cv2.findChessboardCorners(gray, size, flags=_CHESSBOARD_FLAGS)
    if found:
        corners = cv2.cornerSubPix(gray, corners, _SUBPIX_WIN, _SUBPIX_ZERO, _SUBPIX_CRITERIA)
    else:
        # The sector-based detector is already sub-pixel accurate: no cornerSubPix after it.
        attempt = "findChessboardCornersSB"
        found, corners = cv2.findChessboardCornersSB(gray, size, flags=_CHESSBOARD_SB_FLAGS)
    if not found or corners is None or len(corners) != t.cols * t.rows:
        return None, f"chessboard {t.cols}x{t.rows} not found"
    return (corners.reshape(-1, 2), np.arange(t.cols * t.rows), attempt), None


def _charuco(gray, t: Target):
    detector = cv2.aruco.CharucoDetector(t.charuco_board())
    corners, ids, _, marker_ids = detector.detectBoard(gray)
    n_markers = 0 if marker_ids is None else len(marker_ids)
    if n_markers == 0:
        return None, f"no {t.dictionary} ArUco markers found"
    n = 0 if ids is None else len(ids)
    if n < MIN_CHARUCO_CORNERS:
        return None, (
            f"only {n} ChArUco corners (need {MIN_CHARUCO_CORNERS}) from {n_markers} markers"
        )
    ids = ids.reshape(-1).astype(np.int64)
    order = np.argsort(ids, kind="stable")
    return (corners.reshape(-1, 2)[order], ids[order], "CharucoDetector"), None


# Circle grids. A view is tried with OpenCV's default cv2.SimpleBlobDetector (minArea 25 px,
# maxArea 5000 px: what plain cv2.findCirclesGrid uses) first. The wide detector (minArea 8 px,
# maxArea up to half a grid cell) is only a fallback: for circles under ~6 px across or over
# ~80 px, its small-area floor also lets in specks of 2-4 px (dust, print texture) that break
# findCirclesGrid's grid search, or get merged into a circle's centre.
_WIDE_MIN_AREA_PX = 8.0
_DEFAULT_MAX_AREA_PX = 5000.0
# findCirclesGrid attempts in order: (name, wide blob detector?, extra flags).
_CIRCLE_ATTEMPTS = (("default", False, 0), ("wide", True, 0))
# Asymmetric grids only, after those: the blobs' hierarchical clustering into the grid, which
# survives some views (strong tilt, big circles) where the grid search fails. Not for symmetric
# grids: there it numbers the points in another order than the grid search (and target.points).
_ASYMMETRIC_EXTRA_ATTEMPTS = (
    ("default+clustering", False, cv2.CALIB_CB_CLUSTERING),
    ("wide+clustering", True, cv2.CALIB_CB_CLUSTERING),
)


def _wide_blob_detector(gray: np.ndarray, t: Target) -> cv2.SimpleBlobDetector:
    """A SimpleBlobDetector for a (H, W) image: OpenCV's defaults but minArea 8 px and maxArea
    max(5000 px, half a grid cell = H W / (2 cols rows) px): small and close-up circles."""
    params = cv2.SimpleBlobDetector_Params()
    params.minArea = _WIDE_MIN_AREA_PX
    params.maxArea = max(_DEFAULT_MAX_AREA_PX, 0.5 * gray.size / (t.cols * t.rows))
    return cv2.SimpleBlobDetector_create(params)


def _mirrored(q: np.ndarray, cols: int, rows: int) -> bool:
    """True when grid points q (rows * cols, 2) px, row by row, run the other way round from
    ``target.points`` (x right, y down): the signed area of the corner quadrilateral (first
    point, end of the first row, last point, start of the last row) is negative. A target seen
    from its front never is, through any perspective and lens distortion."""
    c = q[[0, cols - 1, rows * cols - 1, (rows - 1) * cols]]
    return float(np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1])) < 0


def _circles(gray, t: Target):
    symmetric = t.kind == "circles"
    grid = cv2.CALIB_CB_SYMMETRIC_GRID if symmetric else cv2.CALIB_CB_ASYMMETRIC_GRID
    attempts = _CIRCLE_ATTEMPTS + (() if symmetric else _ASYMMETRIC_EXTRA_ATTEMPTS)
    wide = _wide_blob_detector(gray, t)
    n = t.cols * t.rows
    for attempt, use_wide, extra in attempts:
        kwargs = {"blobDetector": wide} if use_wide else {}  # none: OpenCV's default detector
        for polarity, img in (("dark", gray), ("light", 255 - gray)):  # circles darker / lighter
            found, centers = cv2.findCirclesGrid(
                img, (t.cols, t.rows), flags=grid | extra, **kwargs
            )
            if found and centers is not None and len(centers) == n:
                q = centers.reshape(-1, 2)
                if symmetric and _mirrored(q, t.cols, t.rows):
                    # findCirclesGrid numbers a symmetric grid turned 50-130 degrees in the image
                    # mirror-wise (seen with OpenCV 5.1: opencv#25258 transposes a rotated grid);
                    # reversing the rows gives the target's own numbering (or its 180-degree turn).
                    q = q.reshape(t.rows, t.cols, 2)[::-1].reshape(-1, 2)
                return (q, np.arange(n), f"{attempt}/{polarity}"), None
    what = "symmetric circle grid" if symmetric else "asymmetric circle grid"
    tried = ", ".join(a[0] for a in attempts)
    return None, (
        f"{what} {t.cols}x{t.rows} not found (tried dark and light circles; blob detectors: "
        f"{tried})"
    )


def _bilinear(img: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear samples of float image ``img`` at pixel-centre coordinates (x, y), clamped."""
    h, w = img.shape
    x = np.clip(x, 0.0, w - 1.000001)
    y = np.clip(y, 0.0, h - 1.000001)
    x0, y0 = np.floor(x).astype(np.intp), np.floor(y).astype(np.intp)
    fx, fy = x - x0, y - y0
    top = img[y0, x0] * (1 - fx) + img[y0, x0 + 1] * fx
    bottom = img[y0 + 1, x0] * (1 - fx) + img[y0 + 1, x0 + 1] * fx
    return top * (1 - fy) + bottom * fy


def _tag_edge_refine(gray: np.ndarray, q: np.ndarray, nbits: int, *, iters: int = 3):
    """Refine a tag's 4 outer corners (4, 2) px by intersecting lines fitted to its edges.

    Each corner is the intersection of two lines, each fitted (total least squares) to the
    half of an adjacent outer edge nearest the corner: half edges keep the effect of lens
    distortion small. An edge point is the centroid of the intensity gradient (dark inside
    to bright outside) across the edge, within +-radius px of the current edge, with radius
    0.45 of a cell (the tag's black border is one cell wide) clipped to [2, 8] px; points
    within radius + 4 px of a corner are left out (the corner blurs them). Returns (4, 2), or
    None when an edge gives too few points.

    Why: cornerSubPix converges to where the image gradients are orthogonal to the offset,
    which for an L-shaped (not X-shaped) corner under blur lies inside the tag: 0.2-0.5 px off
    on blurred synthetic renders, where these edge lines are within about 0.05 px.
    """
    img = gray.astype(np.float64)
    c = q.astype(np.float64).copy()
    side = np.mean(np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1))
    radius = float(np.clip(0.45 * side / nbits, 2.0, 8.0))
    u = np.arange(-radius, radius + _TAG_EDGE_STEP_PX / 2, _TAG_EDGE_STEP_PX)
    u_mid = (u[1:] + u[:-1]) / 2
    for _ in range(iters):
        centre = c.mean(axis=0)
        halves = {}
        for k in range(4):
            a, b = c[k], c[(k + 1) % 4]
            length = float(np.linalg.norm(b - a))
            if length < 4 * (radius + 4):
                return None
            d = (b - a) / length
            n = np.array([d[1], -d[0]])
            n = n if n @ (a - centre) > 0 else -n  # outward
            s0 = (radius + 4) / length
            for half, (lo, hi) in enumerate([(s0, 0.5), (0.5, 1 - s0)]):
                p = a + np.arange(lo, hi, 1.0 / length)[:, None] * (b - a)
                prof = _bilinear(img, p[:, None, 0] + u * n[0], p[:, None, 1] + u * n[1])
                g = np.clip(np.diff(prof, axis=1), 0.0, None)
                w = g.sum(axis=1)
                ok = w > 0.25 * np.median(w)
                off = (g @ u_mid) / np.where(w > 0, w, 1.0)
                halves[k, half] = (p + off[:, None] * n)[ok]
        new = np.empty_like(c)
        for k in range(4):
            normals, offsets = [], []
            for P in (halves[(k - 1) % 4, 1], halves[k, 0]):
                if len(P) < 3:
                    return None
                m = P.mean(axis=0)
                normal = np.linalg.svd(P - m)[2][1]
                normals.append(normal)
                offsets.append(normal @ m)
            A = np.array(normals)
            if abs(np.linalg.det(A)) < 1e-3:
                return None
            new[k] = np.linalg.solve(A, np.array(offsets))
        c = new
    return c


def _apriltag(gray, t: Target):
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    params.cornerRefinementWinSize = _TAG_SUBPIX_WIN
    params.cornerRefinementMaxIterations = 100
    params.cornerRefinementMinAccuracy = 0.01
    dictionary = t.aruco_dictionary()
    detector = cv2.aruco.ArucoDetector(dictionary, params)
    corners, ids, _ = detector.detectMarkers(gray)
    found = [] if ids is None else [int(i) for i in np.asarray(ids).ravel()]
    hits = [k for k, i in enumerate(found) if i == t.tag_id]
    what = f"AprilTag {t.family} id {t.tag_id}"
    if not hits:
        return None, f"{what} not found (found ids {sorted(found)})"
    if len(hits) > 1:
        return None, f"{what} seen {len(hits)} times; show the camera one copy of the tag"
    q = np.asarray(corners[hits[0]], dtype=np.float64).reshape(4, 2)
    refined = _tag_edge_refine(gray, q, dictionary.markerSize + 2)
    if refined is not None and np.linalg.norm(refined - q, axis=1).max() <= _TAG_EDGE_MAX_SHIFT_PX:
        q = refined
    return (q, np.arange(4), "ArucoDetector"), None


def detect(image: np.ndarray, target: Target | str | Path, *, name: str = "") -> Detection:
    """Find ``target``'s points in one image.

    image: (H, W) grey or (H, W, 3) BGR uint8. target: a Target, or a name/path for
    ``load_target``. Chessboards: ``cv2.findChessboardCorners`` (adaptive threshold, normalised
    image) refined by ``cv2.cornerSubPix`` (11x11 window, 30 iterations / 0.01 px, as OpenCV's
    stereo_calib sample), else ``cv2.findChessboardCornersSB``; all corners or nothing.
    ChArUco: ``cv2.aruco.CharucoDetector``; partial boards count when at least
    ``MIN_CHARUCO_CORNERS`` corners are found, ids sorted. Circle grids: ``cv2.findCirclesGrid``
    with OpenCV's default ``SimpleBlobDetector`` (minArea 25 px, maxArea 5000 px: exactly plain
    ``cv2.findCirclesGrid``), then only if that fails with a wide one (minArea 8 px, maxArea
    max(5000 px, half a grid cell): circles under ~6 px or over ~80 px across, at the risk of
    letting in 2-4 px specks), then for asymmetric grids ``CALIB_CB_CLUSTERING`` with each;
    every attempt on the image, then on its negative (light circles on dark). The centres are
    the blob centres (no further refinement); ``Detection.attempt`` says which attempt found
    them. A symmetric grid that findCirclesGrid numbers mirror-wise (the grid turned about
    50-130 degrees in the image) gets its rows reversed. apriltag:
    ``cv2.aruco.ArucoDetector`` with the family's ``DICT_APRILTAG_*`` dictionary and
    ``CORNER_REFINE_SUBPIX`` (window 11 px, 0.01 px), the tag ``tag_id`` picked (ids 0..3 =
    ``target.points``: top-left, top-right, bottom-right, bottom-left of the upright tag, so a
    turned tag keeps its ids), then each corner refined as the intersection of lines fitted to
    the tag's outer edges (``_tag_edge_refine``; kept only if within 2 px of cornerSubPix's);
    the reason names the ids found when the tag is not among them. circle_cube: light blobs
    (``cv2.SimpleBlobDetector``, then grey-level moments against the local black and white
    levels), grouped into each face's ``cols x rows`` lattice by homography growth, faces told
    apart by the cube corners they share, and each centre corrected for the perspective bias
    of ellipse centroids (the pole of the face's vanishing line); at least two whole faces, or
    a reason (``binjax/detect/_cube.py`` states the assumptions). findChessboardCorners and
    findCirclesGrid cannot tell a board from its 180-degree turn (or a square grid from its
    90-degree turn): for a board seen upside down the ids follow OpenCV's choice. ChArUco ids
    are unambiguous.
    """
    t = load_target(target)
    gray = _gray(image)
    size = (gray.shape[1], gray.shape[0])
    if t.kind == "chessboard":
        found, reason = _chessboard(gray, t)
    elif t.kind == "charuco":
        found, reason = _charuco(gray, t)
    elif t.kind in ("circles", "asymmetric_circles"):
        found, reason = _circles(gray, t)
    elif t.kind == "apriltag":
        found, reason = _apriltag(gray, t)
    elif t.kind == "circle_cube":
        found, reason = cube_points(gray, t)
    else:
        found, reason = None, f"{t.kind} detection not supported yet"
    if found is None:
        return _failed(name, size, reason)
    q, ids, attempt = found
    return Detection(name, size, q.astype(np.float64), ids, None, attempt)


def _read_gray(path: Path) -> np.ndarray | None:
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except OSError:
        return None
    if data.size == 0:
        return None
    return cv2.imdecode(data, cv2.IMREAD_GRAYSCALE)


def detect_images(
    paths: Iterable[str | Path], target: Target | str | Path, *, progress: bool = True
) -> list[Detection]:
    """``detect`` in each image file (read as 8-bit grey), in order; one Detection per path.

    A missing or undecodable file gives a Detection with reason ``"unreadable image file"``
    and imagersize (0, 0). ``progress`` shows a tqdm bar on stderr.
    """
    from tqdm import tqdm

    t = load_target(target)
    paths = [Path(p) for p in paths]
    out = []
    for path in tqdm(
        paths, desc=f"detecting {t.name}", unit="image", file=sys.stderr, disable=not progress
    ):
        gray = _read_gray(path)
        if gray is None:
            out.append(_failed(path.name, (0, 0), "unreadable image file"))
        else:
            out.append(detect(gray, t, name=path.name))
    return out
