"""Paper 003, step 2: median filter, linear gamma, Otsu and the first histogram minimum.

Faibish et al. filter the difference image with a median filter, "use linear gamma correction
to enhance the image" (it "does not increase the information content, but it does increase the
dynamic range"), threshold by Otsu's method, and name the first local minimum of the histogram
the best threshold (Fig. 5: detection threshold 24, best threshold 30). binjax's readings:

- Median filter: ``cv2.medianBlur`` (square ``ksize``, border replicated).
- Linear gamma: gamma = 1, a linear stretch of ``[lo, hi]`` onto ``[0, 255]``, clipped, with
  ``lo`` / ``hi`` the ``percentiles`` (default 0 and 99.5 %) of the pixels' levels. It keeps
  the order of levels, so ``object_masks`` finds its level on the unstretched histogram (the
  reason is in ``binjax.recycle._masks``) and the stretch serves the feature / display image.
- Otsu: ``binjax.segment.otsu_from_counts`` (OpenCV's ``THRESH_OTSU`` step for step); the
  brighter class, ``x > T``, is object.
- First histogram minimum (``first_histogram_minimum``): smooth the histogram by a moving
  average of ``smooth`` bins (edges replicated); the first peak is the first level ``i >=
  start`` where the smoothed histogram falls (``s[i + 1] < s[i]``); the valley is the first
  flat-or-falling run after it that is followed by a rise; its middle level is the threshold.

Host functions (numpy / OpenCV) take uint8 images; the histogram functions are pure JAX
(float64, jit / vmap) on 256-bin counts.
"""

import cv2
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float, Real

from ..errors import InputError
from ..segment import otsu_from_counts
from ._subframes import check_image

LEVELS = 256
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


def _smoothed(hist: Array, smooth: int) -> Array:
    if smooth == 1:
        return hist
    r = smooth // 2
    padded = jnp.pad(hist, r, mode="edge")
    return jnp.convolve(padded, jnp.full(smooth, 1.0 / smooth), mode="valid")


def _check_smooth(smooth, start) -> None:
    if not isinstance(smooth, int | np.integer) or smooth < 1 or smooth % 2 == 0:
        raise InputError(f"smooth must be an odd number of bins >= 1, got {smooth!r}")
    if not isinstance(start, int | np.integer) or not 0 <= start < LEVELS:
        raise InputError(f"start must be an integer level in [0, 255], got {start!r}")


def first_histogram_minimum(
    hist: Real[ArrayLike, " n"],
    *,
    smooth: int = 5,
    start: int = 0,
) -> tuple[Float[Array, ""], Bool[Array, ""]]:
    """The paper's "best threshold": the first local minimum after the first peak.

    SYNOPSIS
        level, found = first_histogram_minimum(np.bincount(d.ravel(), minlength=256))

    Paper 003, step 2 and Fig. 5 (best threshold 30 = the first local minimum of the
    histogram). ``s`` is ``hist`` smoothed by a moving average of ``smooth`` bins (edges
    replicated). The first peak ``p`` is the first level ``>= start`` where ``s`` falls
    (``s[p + 1] < s[p]``); ``j`` is the first level after ``p`` where ``s`` rises
    (``s[j + 1] > s[j]``), ``k + 1`` the start of the flat run that ends at ``j`` (``k`` the
    last fall before ``j``); the threshold is ``floor((k + 1 + j) / 2)``, the middle of the
    valley's floor (an empty gap between two modes gives its middle). Pixels ``> level`` are
    the brighter class.

    Args:
        hist: (n,) counts (any real dtype), n levels (256 for uint8).
        smooth: odd moving-average width (bins, static); 1: no smoothing.
        start: first level searched for the peak (static).

    Returns:
        ``(level, found)``: () float64 level and () bool; where ``s`` never rises again after
        its first peak (a unimodal histogram) ``found`` is False and ``level`` is n - 1.
        jit / vmap.
    """
    _check_smooth(smooth, start)
    h = jnp.asarray(hist).astype(jnp.float64)
    n = h.shape[0]
    s = _smoothed(h, int(smooth))
    i = jnp.arange(n - 1)
    falls = s[1:] < s[:-1]
    rises = s[1:] > s[:-1]
    none = n - 1
    peak = jnp.min(jnp.where(falls & (i >= start), i, none))
    j = jnp.min(jnp.where(rises & (i > peak), i, none))
    found = j < none
    k = jnp.max(jnp.where(falls & (i < j), i, -1))
    level = jnp.where(found, (k + 1 + j) // 2, none)
    return level.astype(jnp.float64), found


def histogram_level(
    hist: Real[ArrayLike, " 256"],
    *,
    method: str = "otsu",
    smooth: int = 5,
    start: int = 0,
) -> Float[Array, ""]:
    """A threshold level from a 256-bin histogram: Otsu's, or the first histogram minimum.

    ``method="otsu"``: ``binjax.segment.otsu_from_counts`` (as ``cv2.THRESH_OTSU``).
    ``method="valley"``: ``first_histogram_minimum(hist, smooth=, start=)``, falling back to
    Otsu's level where the histogram has no valley. Pixels ``> level`` are the object.

    Args:
        hist: (256,) counts (integer valued).
        method: ``"otsu"`` or ``"valley"`` (static).
        smooth, start: as ``first_histogram_minimum`` (``"valley"`` only).

    Returns:
        () float64 gray level. jit / vmap.
    """
    if method not in METHODS:
        raise InputError(f"method must be one of {METHODS}, got {method!r}")
    counts = jnp.rint(jnp.asarray(hist)).astype(jnp.int64)
    otsu = otsu_from_counts(counts)
    if method == "otsu":
        return otsu
    valley, found = first_histogram_minimum(counts, smooth=smooth, start=start)
    return jnp.where(found, valley, otsu)


_histogram_level = jax.jit(histogram_level, static_argnames=("method", "smooth", "start"))


def histogram_level_np(counts: np.ndarray, method: str, smooth: int, start: int) -> float:
    """``histogram_level`` on host counts through one cached jit (the pipeline's call)."""
    return float(
        _histogram_level(counts.astype(np.int64), method=method, smooth=smooth, start=start)
    )
