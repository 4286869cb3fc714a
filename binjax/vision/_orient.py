"""Paper 003, step 4: an object's orientation by a Hough transform (numpy + OpenCV).

"At the end of this stage the orientation of the object is computed using Hough transform
techniques." binjax's reading: the orientation is the direction of the object's dominant
straight edge. The outline is the mask's inner boundary (mask minus its 3 x 3 erosion); the
strongest line of ``cv2.HoughLinesWithAccumulator`` on it (``rho = x cos(theta) + y
sin(theta)``, ``theta`` in [0, pi) the line's normal) gives the edge direction ``theta -
pi/2``; with ``refine`` the direction is then fitted by total least squares (the principal
axis) to the outline pixels within ``band_px`` of that line, which removes the accumulator's
``theta_step_rad`` quantisation. For a rectangle the dominant edge is a long side, the same
direction as the mask's second-moment major axis (``moment_orientation``).

Angles: from +x towards +y in image axes (y down), in [-pi/2, pi/2) (a line's direction is
defined modulo pi). The mask is cropped to its bounding box (plus a margin) first, so the cost
grows with the object, not the frame.
"""

import cv2
import numpy as np

from ..errors import InputError


def _wrap(a: float) -> float:
    return float((a + 0.5 * np.pi) % np.pi - 0.5 * np.pi)


def hough_orientation(
    mask: np.ndarray,
    *,
    theta_step_rad: float = np.pi / 360,
    min_votes: int = 10,
    refine: bool = True,
    band_px: float = 1.5,
) -> float:
    """Orientation of an object (rad) from the dominant line of its outline's Hough transform.

    SYNOPSIS
        angle = hough_orientation(obj.labels == 1)    # rad, [-pi/2, pi/2)

    Paper 003, step 4 (the reading is in the module docstring).

    Args:
        mask: (H, W) bool (or integer, nonzero = object) mask of one object.
        theta_step_rad: accumulator angle step (rad); rho step is 1 px.
        min_votes: fewest outline pixels on the strongest line; fewer raise InputError.
        refine: refit the direction to the outline pixels near the Hough line.
        band_px: half-width of that band (px).

    Returns:
        Python float, rad, in [-pi/2, pi/2).
    """
    m = np.asarray(mask)
    if m.ndim != 2 or m.size == 0:
        raise InputError(f"mask: expected one non-empty (H, W) mask, got shape {m.shape}")
    if not (0.0 < theta_step_rad <= np.pi / 8):
        raise InputError(f"theta_step_rad must be in (0, pi/8], got {theta_step_rad}")
    ys, xs = np.nonzero(m)
    if ys.size == 0:
        raise InputError("mask is empty: pass one object's mask, e.g. labels == k")
    pad = 2
    y0, x0 = ys.min(), xs.min()
    crop = np.zeros((ys.max() - y0 + 1 + 2 * pad, xs.max() - x0 + 1 + 2 * pad), np.uint8)
    crop[ys - y0 + pad, xs - x0 + pad] = 255
    edges = cv2.subtract(crop, cv2.erode(crop, np.ones((3, 3), np.uint8)))
    lines = cv2.HoughLinesWithAccumulator(edges, 1.0, float(theta_step_rad), int(min_votes))
    if lines is None or len(lines) == 0:
        raise InputError(
            f"mask has no straight edge of at least {min_votes} px: lower min_votes, or use"
            " moment_orientation for objects without straight sides"
        )
    lines = lines.reshape(-1, 3)
    rho, theta, _ = lines[np.argmax(lines[:, 2])]
    angle = float(theta) - 0.5 * np.pi
    if not refine:
        return _wrap(angle)
    ey, ex = np.nonzero(edges)
    near = np.abs(ex * np.cos(theta) + ey * np.sin(theta) - rho) <= band_px
    if np.count_nonzero(near) < 2:
        return _wrap(angle)
    pts = np.stack([ex[near], ey[near]], axis=1).astype(np.float64)
    pts -= pts.mean(axis=0)
    _, vecs = np.linalg.eigh(pts.T @ pts)
    vx, vy = vecs[:, -1]
    return _wrap(float(np.arctan2(vy, vx)))
