"""Per-image gray levels on the host (numpy + OpenCV): ATOT's and Otsu's.

The twins of ``binjax.segment.atot_level`` / ``otsu_level`` (tests/test_hema_np.py holds them
equal): the rectangle candidates (``find_candidates``) and the runtime's Hema pipeline use
these, so neither needs JAX.
"""

import cv2
import numpy as np

from ..base import LEVELS


def atot_level_np(img: np.ndarray) -> float:
    """ATOT's ``tm = (1/256) sum_g ln(counts(g)) g`` (0 where counts(g) = 0), left to right.

    Args:
        img: (H, W) uint8 gray image.

    Returns:
        float64 gray level (may exceed 255 for images that use many levels).
    """
    counts = np.bincount(np.asarray(img).reshape(-1), minlength=LEVELS).astype(np.float64)
    with np.errstate(divide="ignore"):
        logs = np.log(counts)
    t = np.where(counts != 0, logs, 0.0) * np.arange(LEVELS, dtype=np.float64)
    return float(np.cumsum(t)[-1] / LEVELS)


def otsu_level_np(img: np.ndarray) -> float:
    """Otsu's level: ``cv2.threshold(img, 0, 255, THRESH_BINARY + THRESH_OTSU)[0]``.

    Args:
        img: (H, W) uint8 gray image.

    Returns:
        float (an integer gray level); pixels ``> level`` are object.
    """
    return float(cv2.threshold(img, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)[0])
