"""Paper 003, step 2 on the host (numpy + OpenCV): median filter, linear gamma and the
threshold level of a 256-bin histogram (Otsu's, or the first histogram minimum).

Faibish et al. filter the difference image with a median filter, "use linear gamma correction
to enhance the image" (it "does not increase the information content, but it does increase the
dynamic range"), threshold by Otsu's method, and name the first local minimum of the histogram
the best threshold (Fig. 5: detection threshold 24, best threshold 30). binjax's readings:

- Median filter: ``cv2.medianBlur`` (square ``ksize``, border replicated).
- Linear gamma: gamma = 1, a linear stretch of ``[lo, hi]`` onto ``[0, 255]``, clipped, with
  ``lo`` / ``hi`` the ``percentiles`` (default 0 and 99.5 %) of the pixels' levels. It keeps
  the order of levels, so ``object_masks`` finds its level on the unstretched histogram (the
  reason is in ``binjax.vision._belt_masks``) and the stretch serves the feature / display
  image.
- Otsu from counts: ``cv2.threshold(..., THRESH_OTSU)`` on the histogram's levels (OpenCV's
  own arithmetic; ``binjax.segment.otsu_from_counts`` is its JAX twin); the brighter class,
  ``x > T``, is object.
- First histogram minimum (``first_histogram_minimum_np``; ``binjax.recycle.
  first_histogram_minimum`` is the JAX twin, held equal by tests/test_recycle.py): smooth the
  histogram by a moving average of ``smooth`` bins (edges replicated); the first peak is the
  first level ``i >= start`` where the smoothed histogram falls (``s[i + 1] < s[i]``); the
  valley is the first flat-or-falling run after it that is followed by a rise; its middle
  level is the threshold.
"""

import cv2
import numpy as np

from ..base import LEVELS
from ..errors import InputError
from ._subframes import check_image

METHODS = ("otsu", "valley")


def _check_ksize(ksize) -> int:
    if not isinstance(ksize, int | np.integer) or ksize < 1 or ksize % 2 == 0:
        raise InputError(f"ksize must be an odd integer >= 1 (1: no filter), got {ksize!r}")
    return int(ksize)


def median_filter(image: np.ndarray, *, ksize: int = 5) -> np.ndarray:
    """Median filter of a uint8 image (paper 003, step 2: removes white noise).

    ``cv2.medianBlur`` with a ``ksize x ksize`` square, border replicated; ``ksize = 1``
    returns a copy.

    Args:
        image: (H, W) or (H, W, 3) uint8.
        ksize: odd integer >= 1 (px).

    Returns:
        uint8, the shape of ``image``.
    """
    check_image(image)
    k = _check_ksize(ksize)
    return image.copy() if k == 1 else cv2.medianBlur(image, k)


def _check_percentiles(percentiles) -> tuple[float, float]:
    try:
        lo, hi = (float(p) for p in percentiles)
    except (TypeError, ValueError):
        raise InputError(f"percentiles: expected (low, high) in %, got {percentiles!r}") from None
    if not 0.0 <= lo < hi <= 100.0:
        raise InputError(f"percentiles must satisfy 0 <= low < high <= 100, got {(lo, hi)}")
    return lo, hi


def stretch_limits(counts: np.ndarray, percentiles: tuple[float, float]) -> tuple[int, int]:
    """``(lo, hi)`` levels of a 256-bin histogram: the smallest levels whose cumulative count
    exceeds ``low %`` (so the darkest level present for 0) and reaches ``high %`` of all."""
    lo_p, hi_p = _check_percentiles(percentiles)
    cdf = np.cumsum(counts)
    total = cdf[-1]
    lo = int(np.searchsorted(cdf, lo_p / 100.0 * total, side="right"))
    hi = int(np.searchsorted(cdf, hi_p / 100.0 * total, side="left"))
    return min(lo, LEVELS - 1), min(hi, LEVELS - 1)


def stretch_lut(lo: int, hi: int) -> np.ndarray:
    """(256,) uint8 look-up table of the linear stretch ``[lo, hi] -> [0, 255]`` (clipped,
    rounded half up); the identity where ``hi <= lo``."""
    v = np.arange(LEVELS, dtype=np.float64)
    if hi <= lo:
        return v.astype(np.uint8)
    return np.clip(np.floor((v - lo) * 255.0 / (hi - lo) + 0.5), 0, 255).astype(np.uint8)


def linear_gamma(
    image: np.ndarray,
    *,
    percentiles: tuple[float, float] = (0.0, 99.5),
) -> np.ndarray:
    """Linear gamma correction (gamma = 1): stretch ``[lo, hi]`` onto ``[0, 255]``.

    Paper 003, step 2. ``lo`` / ``hi`` are the ``percentiles`` of the image's levels (all
    channels together); values outside are clipped; a constant image is returned unchanged.

    Args:
        image: (H, W) or (H, W, 3) uint8.
        percentiles: ``(low, high)`` in %, ``0 <= low < high <= 100``.

    Returns:
        uint8, the shape of ``image``.
    """
    check_image(image)
    counts = np.bincount(image.reshape(-1), minlength=LEVELS)
    lo, hi = stretch_limits(counts, percentiles)
    return cv2.LUT(image, stretch_lut(lo, hi))


def check_valley_options(smooth, start) -> None:
    """InputError unless ``smooth`` is an odd bin count >= 1 and ``start`` a level 0..255."""
    if not isinstance(smooth, int | np.integer) or smooth < 1 or smooth % 2 == 0:
        raise InputError(f"smooth must be an odd number of bins >= 1, got {smooth!r}")
    if not isinstance(start, int | np.integer) or not 0 <= start < LEVELS:
        raise InputError(f"start must be an integer level in [0, 255], got {start!r}")


def otsu_from_counts_np(counts: np.ndarray) -> float:
    """Otsu's level of a 256-bin histogram, as ``cv2.threshold(..., THRESH_OTSU)`` gives it
    on the pixels the histogram counts (it runs OpenCV on one pixel per count)."""
    counts = np.asarray(counts, np.int64)
    px = np.repeat(np.arange(LEVELS, dtype=np.uint8), counts).reshape(1, -1)
    return float(cv2.threshold(px, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)[0])


def first_histogram_minimum_np(
    hist: np.ndarray, *, smooth: int = 5, start: int = 0
) -> tuple[float, bool]:
    """The first local minimum after the first peak (module docstring), numpy float64.

    Args:
        hist: (n,) counts. smooth: odd moving-average width (bins). start: first level
            searched for the peak.

    Returns:
        ``(level, found)``; ``level`` is n - 1 where the histogram has no valley.
    """
    check_valley_options(smooth, start)
    h = np.asarray(hist, np.float64)
    n = h.shape[0]
    if smooth > 1:
        r = smooth // 2
        h = np.convolve(np.pad(h, r, mode="edge"), np.full(smooth, 1.0 / smooth), mode="valid")
    i = np.arange(n - 1)
    falls, rises = h[1:] < h[:-1], h[1:] > h[:-1]
    none = n - 1
    peak = int(np.min(np.where(falls & (i >= start), i, none)))
    j = int(np.min(np.where(rises & (i > peak), i, none)))
    if j >= none:
        return float(none), False
    k = int(np.max(np.where(falls & (i < j), i, -1)))
    return float((k + 1 + j) // 2), True


def histogram_level_np(
    counts: np.ndarray, method: str, *, smooth: int = 5, start: int = 0
) -> float:
    """A threshold level from a 256-bin histogram: ``"otsu"`` or ``"valley"`` (the first
    histogram minimum, Otsu's level where there is none); pixels ``> level`` are object."""
    if method not in METHODS:
        raise InputError(f"method must be one of {METHODS}, got {method!r}")
    if method == "valley":
        level, found = first_histogram_minimum_np(counts, smooth=smooth, start=start)
        if found:
            return level
    return otsu_from_counts_np(counts)
