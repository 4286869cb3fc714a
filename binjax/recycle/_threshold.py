"""Paper 003, step 2 in JAX: the threshold level of a 256-bin histogram, Otsu's or the first
histogram minimum (float64, jit / vmap over many histograms).

The readings are those of ``binjax.vision._belt_levels`` (the host twins the segmentation
``object_masks`` runs): Otsu by ``binjax.segment.otsu_from_counts`` (OpenCV's ``THRESH_OTSU``
step for step), the brighter class ``x > T`` the object; the first histogram minimum: the
histogram smoothed by a moving average of ``smooth`` bins (edges replicated), the first peak
the first level ``i >= start`` where it falls, the valley the first flat-or-falling run after
it that is followed by a rise, its middle level the threshold.
"""

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float, Real

from ..errors import InputError
from ..segment import otsu_from_counts
from ..vision import HISTOGRAM_METHODS as METHODS
from ..vision import check_valley_options


def _smoothed(hist: Array, smooth: int) -> Array:
    if smooth == 1:
        return hist
    r = smooth // 2
    padded = jnp.pad(hist, r, mode="edge")
    return jnp.convolve(padded, jnp.full(smooth, 1.0 / smooth), mode="valid")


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
    check_valley_options(smooth, start)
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
