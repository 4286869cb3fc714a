"""Histogram thresholds: ATOT (Hema et al., papers 000 / 001) and Otsu, exact in JAX.

Reading of the papers' ``(i - 1)``: they number the 256 gray levels ``i = 1..256`` with
``counts(i)`` the number of pixels of gray value ``i - 1``; so ``(i - 1)`` is the gray value
``g = 0..255`` itself, and ``t(g) = ln(counts(g)) * g`` where ``counts(g) != 0``, else 0. The
sum runs over all 256 levels (eq. 3 / 4; the ``i = 1..255`` under eq. 1 / 2 is read as a typo:
level 255 is included) and is divided by 256. ``log`` is the natural logarithm (MATLAB's
``log``). binjax uses this one reading everywhere (also in ``binjax.runtime._hema_np``).
"""

import jax.numpy as jnp
import numpy as np
from jax import lax
from jaxtyping import Array, ArrayLike, Bool, Float, Int, Real, UInt8

from ..errors import InputError

LEVELS = 256
_FLT_EPSILON = float(np.finfo(np.float32).eps)


def check_gray(img, name: str = "image") -> None:
    """Raise InputError unless ``img`` is a non-empty 2-D uint8 array (static checks only)."""
    shape = getattr(img, "shape", None)
    dtype = getattr(img, "dtype", None)
    if shape is None or dtype is None:
        raise InputError(f"{name}: expected a uint8 (H, W) array, got {type(img).__name__}")
    if len(shape) != 2:
        raise InputError(f"{name}: expected one gray image (H, W), got shape {tuple(shape)}")
    if shape[0] == 0 or shape[1] == 0:
        raise InputError(f"{name}: the image is empty (shape {tuple(shape)}); pass a real image")
    if np.dtype(dtype) != np.uint8:
        raise InputError(
            f"{name}: expected uint8 gray levels 0..255, got {np.dtype(dtype)};"
            " convert with np.clip(x, 0, 255).astype(np.uint8)"
        )


def check_pair(left, right) -> None:
    """Raise InputError unless left and right are uint8 gray images of the same size."""
    check_gray(left, "left")
    check_gray(right, "right")
    if tuple(left.shape) != tuple(right.shape):
        raise InputError(
            f"left and right images differ in size: {tuple(left.shape)} vs"
            f" {tuple(right.shape)}; the stereo pair must come from cameras of the same size"
        )


def histogram(img: UInt8[ArrayLike, "H W"]) -> Int[Array, " 256"]:
    """Counts of the 256 gray levels of one uint8 image.

    Args:
        img: (H, W) uint8.

    Returns:
        (256,) int32: ``counts[g]`` = number of pixels of gray value ``g``. jit / vmap.
    """
    check_gray(img)
    return jnp.zeros(LEVELS, jnp.int32).at[img.reshape(-1).astype(jnp.int32)].add(1)


def _log_table(n_pixels: int) -> np.ndarray:
    # ln(0..n) in float64, built by numpy while tracing (the image size is static). XLA's own
    # log differs from numpy's by one ulp for about a quarter of the arguments; reading ln of
    # the (integer) counts from this table makes the threshold equal numpy's bit for bit.
    with np.errstate(divide="ignore"):
        table = np.log(np.arange(n_pixels + 1, dtype=np.float64))
    table[0] = 0.0
    return table


def _sequential_sum(t: Float[Array, " n"]) -> Float[Array, ""]:
    # Left-to-right float64 sum (the order of a plain loop and of np.cumsum).
    total, _ = lax.scan(lambda s, v: (s + v, None), jnp.zeros((), t.dtype), t, unroll=True)
    return total


def atot_level(img: UInt8[ArrayLike, "H W"]) -> Float[Array, ""]:
    """ATOT's per-image value ``tm = (1/256) sum_g t(g)``, ``t(g) = ln(counts(g)) * g``.

    Papers 000 eq. 1-4 and 001 eq. 1-4 (see the module docstring for the reading of
    ``i - 1``). Levels with no pixel contribute 0. The sum is taken left to right over
    g = 0..255 in float64.

    Args:
        img: (H, W) uint8 gray image.

    Returns:
        () float64 gray level (may exceed 255 for images that use many levels). jit / vmap.
    """
    check_gray(img)
    counts = histogram(img)
    log_counts = jnp.asarray(_log_table(img.shape[0] * img.shape[1]))[counts]
    t = log_counts * jnp.arange(LEVELS, dtype=jnp.float64)
    return _sequential_sum(t) / LEVELS


def combine_levels(a, b, *, combine: str = "min"):
    """min (paper 000) or max (paper 001) of two per-image levels; InputError otherwise."""
    if combine == "min":
        return jnp.minimum(a, b)
    if combine == "max":
        return jnp.maximum(a, b)
    raise InputError(f"combine must be 'min' (paper 000) or 'max' (paper 001), got {combine!r}")


def atot_threshold(
    left: ArrayLike,  # check_pair: uint8 (H, W), right the same size, else InputError
    right: ArrayLike,
    *,
    combine: str = "min",
) -> Float[Array, ""]:
    """ATOT (Acclimatized Top Object Threshold) of a stereo pair: T = min/max(tm_left, tm_right).

    Paper 000 takes the minimum, paper 001 (``combine="max"``) the maximum. The same T
    binarises both images: a pixel is object where ``gray > T``. Images of any size (left
    and right the same size).

    Args:
        left, right: (H, W) uint8 gray images.
        combine: ``"min"`` (000) or ``"max"`` (001).

    Returns:
        () float64 threshold in gray levels. jit / vmap (over stacked pairs).
    """
    check_pair(left, right)
    return combine_levels(atot_level(left), atot_level(right), combine=combine)


def otsu_from_counts(counts: Int[ArrayLike, " 256"]) -> Float[Array, ""]:
    """Otsu's threshold from a 256-bin histogram, step for step as OpenCV's ``THRESH_OTSU``.

    Between-class variance ``q1 q2 (mu1 - mu2)^2`` swept over g = 0..255 in float64 (the
    running sums of OpenCV's ``getThreshVal_Otsu``, including its FLT_EPSILON guards); the
    first maximum wins. Pixels ``> T`` are object.

    Args:
        counts: (256,) integer histogram with at least one pixel.

    Returns:
        () float64 threshold (an integer gray level). jit / vmap.
    """
    h = counts.astype(jnp.float64)
    g = jnp.arange(LEVELS, dtype=jnp.float64)
    scale = 1.0 / jnp.sum(h)
    mu = _sequential_sum(g * h) * scale

    def step(carry, inp):
        mu1, q1, max_sigma, max_val = carry
        i, hi = inp
        p_i = hi * scale
        mu1 = mu1 * q1
        q1 = q1 + p_i
        q2 = 1.0 - q1
        skip = (jnp.minimum(q1, q2) < _FLT_EPSILON) | (jnp.maximum(q1, q2) > 1.0 - _FLT_EPSILON)
        mu1_new = (mu1 + i * p_i) / jnp.where(skip, 1.0, q1)
        mu2 = (mu - q1 * mu1_new) / jnp.where(skip, 1.0, q2)
        sigma = q1 * q2 * (mu1_new - mu2) * (mu1_new - mu2)
        better = (~skip) & (sigma > max_sigma)
        mu1 = jnp.where(skip, mu1, mu1_new)
        max_sigma = jnp.where(better, sigma, max_sigma)
        max_val = jnp.where(better, i, max_val)
        return (mu1, q1, max_sigma, max_val), None

    zero = jnp.zeros((), jnp.float64)
    (_, _, _, level), _ = lax.scan(step, (zero, zero, zero, zero), (g, h), unroll=8)
    return level


def otsu_level(img: UInt8[ArrayLike, "H W"]) -> Float[Array, ""]:
    """Otsu's threshold of one uint8 image, equal to ``cv2.threshold(img, 0, 255,
    cv2.THRESH_BINARY + cv2.THRESH_OTSU)[0]``.

    Args:
        img: (H, W) uint8.

    Returns:
        () float64 gray level; ``img > T`` is the brighter class. jit / vmap.
    """
    check_gray(img)
    return otsu_from_counts(histogram(img))


def otsu_threshold(
    left: UInt8[ArrayLike, "H W"], right: UInt8[ArrayLike, "H W"], *, combine: str = "min"
) -> Float[Array, ""]:
    """Otsu's level of each image combined as ATOT's (min or max), for the papers' comparison.

    Args:
        left, right: (H, W) uint8 gray images of the same size.
        combine: ``"min"`` or ``"max"``.

    Returns:
        () float64 threshold. jit / vmap.
    """
    check_pair(left, right)
    return combine_levels(otsu_level(left), otsu_level(right), combine=combine)


def binarise(
    img: Real[ArrayLike, "H W"], threshold: Real[ArrayLike, ""]
) -> Bool[Array | np.ndarray, "H W"]:  # numpy image and Python / numpy threshold: numpy
    """Object mask ``img > threshold`` (the papers' and OpenCV's THRESH_BINARY convention).

    Args:
        img: (H, W) gray image (any real dtype).
        threshold: () gray level.

    Returns:
        (H, W) bool. jit / vmap.
    """
    return img > threshold
