"""Find a target's points in images with OpenCV."""

import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from ..targets import Target, load_target

# OpenCV's samples/cpp/stereo_calib.cpp refinement.
_SUBPIX_WIN = (11, 11)
_SUBPIX_ZERO = (-1, -1)
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 30, 0.01)
_CHESSBOARD_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
_CHESSBOARD_SB_FLAGS = (
    cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
)
MIN_CHARUCO_CORNERS = 6


@dataclass(frozen=True)
class Detection:
    """A target's points found (or not) in one image.

    Fields:
        name: the image's file name (``detect_images``) or the ``name`` given to ``detect``.
        imagersize: ``(width, height)`` in pixels; ``(0, 0)`` for an unreadable file.
        q: (N, 2) float64 pixel coordinates, (0, 0) the centre of the top-left pixel (as cv2).
        ids: (N,) int64 indices into ``target.points``, one per row of ``q``.
        reason: why nothing was found, or None when the target was detected.
    """

    name: str
    imagersize: tuple[int, int]
    q: np.ndarray
    ids: np.ndarray
    reason: str | None = None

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
    found, corners = cv2.findChessboardCorners(gray, size, flags=_CHESSBOARD_FLAGS)
    if found:
        corners = cv2.cornerSubPix(gray, corners, _SUBPIX_WIN, _SUBPIX_ZERO, _SUBPIX_CRITERIA)
    else:
        # The sector-based detector is already sub-pixel accurate: no cornerSubPix after it.
        found, corners = cv2.findChessboardCornersSB(gray, size, flags=_CHESSBOARD_SB_FLAGS)
    if not found or corners is None or len(corners) != t.cols * t.rows:
        return None, f"chessboard {t.cols}x{t.rows} not found"
    return (corners.reshape(-1, 2), np.arange(t.cols * t.rows)), None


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
    return (corners.reshape(-1, 2)[order], ids[order]), None


def _blob_detector(gray, t: Target):
    params = cv2.SimpleBlobDetector_Params()
    params.minArea = 8.0
    # OpenCV's default maxArea (5000 px) misses big circles in close-ups.
    params.maxArea = max(5000.0, 0.5 * gray.size / (t.cols * t.rows))
    return cv2.SimpleBlobDetector_create(params)


def _circles(gray, t: Target):
    symmetric = t.kind == "circles"
    flags = cv2.CALIB_CB_SYMMETRIC_GRID if symmetric else cv2.CALIB_CB_ASYMMETRIC_GRID
    blobs = _blob_detector(gray, t)
    for img in (gray, 255 - gray):  # dark circles on light, then light on dark
        found, centers = cv2.findCirclesGrid(img, (t.cols, t.rows), flags=flags, blobDetector=blobs)
        if found and centers is not None and len(centers) == t.cols * t.rows:
            return (centers.reshape(-1, 2), np.arange(t.cols * t.rows)), None
    what = "symmetric circle grid" if symmetric else "asymmetric circle grid"
    return None, f"{what} {t.cols}x{t.rows} not found (tried dark and light circles)"


def detect(image: np.ndarray, target: Target | str | Path, *, name: str = "") -> Detection:
    """Find ``target``'s points in one image.

    image: (H, W) grey or (H, W, 3) BGR uint8. target: a Target, or a name/path for
    ``load_target``. Chessboards: ``cv2.findChessboardCorners`` (adaptive threshold, normalised
    image) refined by ``cv2.cornerSubPix`` (11x11 window, 30 iterations / 0.01 px, as OpenCV's
    stereo_calib sample), else ``cv2.findChessboardCornersSB``; all corners or nothing.
    ChArUco: ``cv2.aruco.CharucoDetector``; partial boards count when at least
    ``MIN_CHARUCO_CORNERS`` corners are found, ids sorted. Circle grids: ``cv2.findCirclesGrid``
    on the image, then on its negative (light circles on dark). circle_cube is not supported
    yet (the Detection says so). findChessboardCorners and findCirclesGrid cannot tell a board
    from its 180-degree turn (or a square grid from its 90-degree turn): for a board seen
    upside down the ids follow OpenCV's choice. ChArUco ids are unambiguous.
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
    else:
        found, reason = None, f"{t.kind} detection not supported yet"
    if found is None:
        return _failed(name, size, reason)
    q, ids = found
    return Detection(name, size, q.astype(np.float64), ids, None)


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
