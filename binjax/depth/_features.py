"""Unified stereo imaging (papers 000 / 001): add the segmented pair, edges, singular values."""

import cv2
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float, UInt8

from ..errors import InputError


def unify(
    mask_left: Bool[ArrayLike, "H W"],
    mask_right: Bool[ArrayLike, "H W"],
    gray_left: UInt8[ArrayLike, "H W"],
    gray_right: UInt8[ArrayLike, "H W"],
    *,
    mode: str = "union",
) -> UInt8[Array, "H W"]:
    """The papers' "morphologically added" segmented pair, in one of two readings.

    ``mode="union"``: the binary union of the two object masks, 0 / 255. ``mode="sum"``: the
    sum of the masked gray images, saturating at 255 (``cv2.add``, MATLAB ``imadd``).

    Args:
        mask_left, mask_right: (H, W) bool object masks.
        gray_left, gray_right: (H, W) uint8 gray images the masks came from (used by "sum").
        mode: ``"union"`` or ``"sum"``.

    Returns:
        (H, W) uint8. jit / vmap.
    """
    if mode == "union":
        return jnp.where(mask_left | mask_right, 255, 0).astype(jnp.uint8)
    if mode == "sum":
        a = jnp.where(mask_left, gray_left, 0).astype(jnp.int32)
        b = jnp.where(mask_right, gray_right, 0).astype(jnp.int32)
        return jnp.minimum(a + b, 255).astype(jnp.uint8)
    raise InputError(f"unify mode must be 'union' or 'sum', got {mode!r}")


def _canny_host(img, low, high):
    img = np.asarray(img)
    flat = img.reshape((-1,) + img.shape[-2:])
    out = np.stack([cv2.Canny(np.ascontiguousarray(i), low, high) > 0 for i in flat])
    return out.reshape(img.shape).astype(np.float64)


def canny(
    img: UInt8[ArrayLike, "H W"], *, low: float | int = 100.0, high: float | int = 200.0
) -> Array:
    """Paper-path edges: ``cv2.Canny(img, low, high)`` (aperture 3, L1 gradient) as 0 / 1.

    Runs OpenCV on the host through ``jax.pure_callback``, so it works under jit and vmap
    (images processed one after another) but has no gradient; use ``soft_edges`` there.

    Args:
        img: (H, W) uint8.
        low, high: hysteresis thresholds (gradient units of a 3 x 3 Sobel on 0..255).

    Returns:
        (H, W) float64, 1.0 on edges (MATLAB's logical ``edge`` image).
    """
    if np.dtype(img.dtype) != np.uint8 or img.ndim != 2:
        raise InputError(f"canny: expected a uint8 (H, W) image, got {img.dtype} {img.shape}")
    shape = jax.ShapeDtypeStruct(img.shape, jnp.float64)
    return jax.pure_callback(
        lambda x: _canny_host(x, float(low), float(high)),
        shape,
        img,
        vmap_method="expand_dims",
    )


def sobel(img: Float[ArrayLike, "H W"]) -> tuple[Float[Array, "H W"], Float[Array, "H W"]]:
    """3 x 3 Sobel derivatives (d/dx, d/dy) as ``cv2.Sobel(img, CV_64F, 1, 0)`` / ``(0, 1)``
    (border ``BORDER_REFLECT_101``). float64, jit / vmap / grad."""
    x = jnp.pad(jnp.asarray(img, jnp.float64), 1, mode="reflect")
    h, w = img.shape

    def s(dy, dx):
        return x[dy : dy + h, dx : dx + w]

    gx = (s(0, 2) - s(0, 0)) + 2 * (s(1, 2) - s(1, 0)) + (s(2, 2) - s(2, 0))
    gy = (s(2, 0) - s(0, 0)) + 2 * (s(2, 1) - s(0, 1)) + (s(2, 2) - s(0, 2))
    return gx, gy


def soft_edges(
    img: Float[ArrayLike, "H W"], *, threshold: float = 200.0, temperature: float = 10.0
) -> Float[Array, "H W"]:
    """Differentiable edge surrogate: ``sigmoid((|gx| + |gy| - threshold) / temperature)``.

    The L1 Sobel magnitude is Canny's first stage (``cv2.Canny``'s default norm); non-maximum
    suppression and hysteresis are left out. Tends to ``|gx| + |gy| > threshold`` as
    temperature -> 0.

    Args:
        img: (H, W) gray values (0..255 scale).
        threshold: gradient magnitude (Sobel units) of an edge.
        temperature: softness in the same units, > 0.

    Returns:
        (H, W) float64 in (0, 1). jit / vmap / grad.
    """
    gx, gy = sobel(img)
    eps = 1e-12  # smooth |.| so the gradient is defined at 0
    mag = jnp.sqrt(gx * gx + eps) + jnp.sqrt(gy * gy + eps)
    return jax.nn.sigmoid((mag - threshold) / temperature)


def svd_features(
    edges: Float[ArrayLike, "H W"], *, n_features: int = 10, drop_below: float = 1.0
) -> Float[Array, " n"]:
    """The ``n_features`` largest singular values of the edge image (papers: 10), largest
    first; values below ``drop_below`` are set to 0 (001: below 1; 000: those "close to zero"),
    and missing ones (an image with fewer than n rows or columns) are 0.

    Args:
        edges: (H, W) edge image, 0 / 1 (or soft edges in [0, 1]).
        n_features: number of values kept.
        drop_below: threshold on the singular values.

    Returns:
        (n_features,) float64. jit / vmap / grad (where singular values are distinct).
    """
    s = jnp.linalg.svd(jnp.asarray(edges, jnp.float64), compute_uv=False)
    k = min(n_features, s.shape[0])
    out = jnp.zeros(n_features, jnp.float64).at[:k].set(s[:k])
    return jnp.where(out >= drop_below, out, 0.0)


def fit_feature_scale(features: Float[ArrayLike, "n_samples n"]) -> np.ndarray:
    """Per-feature [min, max] of a training set, for ``scale_features``.

    Args:
        features: (n_samples, n) training features.

    Returns:
        (2, n) numpy float64 ``[[min...], [max...]]`` (the config's ``feature_scale``).
    """
    x = np.asarray(features, np.float64)
    if x.ndim != 2 or x.shape[0] < 1:
        raise InputError(f"fit_feature_scale: expected (n_samples, n) features, got {x.shape}")
    return np.stack([x.min(0), x.max(0)])


def scale_features(x: Float[ArrayLike, "*b n"], feature_scale: Float[ArrayLike, "2 n"]) -> Array:
    """Map each feature linearly from ``[min, max]`` onto the bipolar range [-1, 1] (a
    constant feature, max == min, maps to 0).

    Args:
        x: (..., n) features.
        feature_scale: (2, n) ``[[min...], [max...]]`` (``fit_feature_scale``).

    Returns:
        (..., n) float64. jit / vmap / grad.
    """
    fs = jnp.asarray(feature_scale, jnp.float64)
    lo, hi = fs[0], fs[1]
    span = hi - lo
    ok = span > 0
    return jnp.where(ok, 2.0 * (jnp.asarray(x) - lo) / jnp.where(ok, span, 1.0) - 1.0, 0.0)


def z_to_target(z_m, *, z_scale: tuple[float, float], target_range: float = 0.8) -> Array:
    """Depth (m) on ``[z_min, z_max]`` -> bipolar training target in
    ``[-target_range, target_range]`` (0.8 keeps targets off the sigmoid's asymptotes)."""
    z0, z1 = z_scale
    return target_range * (2.0 * (jnp.asarray(z_m, jnp.float64) - z0) / (z1 - z0) - 1.0)


def target_to_z(y, *, z_scale: tuple[float, float], target_range: float = 0.8) -> Array:
    """Inverse of ``z_to_target``: net output -> depth (m)."""
    z0, z1 = z_scale
    return z0 + (jnp.asarray(y, jnp.float64) / target_range + 1.0) * 0.5 * (z1 - z0)
