"""Sub-pixel centroid and second-moment orientation of one object mask (JAX, float64).

Paper 003, step 3 ("the centroid algorithm has also facilitated to work with sub-pixel
accuracy") and the moment check of step 4's Hough orientation. Pixel ``(x, y)`` is the centre of
column x, row y (pixel (0, 0) the centre of the top-left pixel); angles are measured from +x
towards +y (image axes, y down: clockwise on screen), in [-pi/2, pi/2).
"""

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float

_ISOTROPIC = 1e-12  # relative size of (mu20 - mu02, 2 mu11) below which the axis is undefined


def _weights(mask, weights):
    m = jnp.asarray(mask).astype(jnp.float64)
    if weights is None:
        return m
    return m * jnp.asarray(weights).astype(jnp.float64)


def mask_centroid(
    mask: Bool[ArrayLike, "H W"],
    *,
    weights: Float[ArrayLike, "H W"] | None = None,
) -> tuple[Float[Array, " 2"], Float[Array, ""]]:
    """Sub-pixel centroid ``(x, y)`` of a mask, optionally intensity-weighted.

    ``q = sum w (x, y) / sum w`` with ``w = mask`` (or ``mask * weights``, e.g. the colour
    difference, so pixels that differ more from the belt count more).

    Args:
        mask: (H, W) bool.
        weights: optional (H, W) float, >= 0.

    Returns:
        ``(q, mass)``: (2,) float64 ``(x, y)`` px and () float64 ``sum w`` (the area in px
        when unweighted); an empty mask gives ``q = (0, 0)``, ``mass = 0``. jit / vmap.
    """
    w = _weights(mask, weights)
    h, wd = w.shape
    mass = jnp.sum(w)
    safe = jnp.where(mass > 0, mass, 1.0)
    x = jnp.sum(jnp.sum(w, axis=0) * jnp.arange(wd, dtype=jnp.float64)) / safe
    y = jnp.sum(jnp.sum(w, axis=1) * jnp.arange(h, dtype=jnp.float64)) / safe
    return jnp.stack([x, y]), mass


def moment_orientation(mask: Bool[ArrayLike, "H W"]) -> Float[Array, ""]:
    """Major-axis angle of a mask from its central second moments.

    ``0.5 atan2(2 mu11, mu20 - mu02)`` (as ``cv2.moments``), wrapped to [-pi/2, pi/2). An
    isotropic mask (a disc, a square: no major axis) or an empty one gives 0.

    Args:
        mask: (H, W) bool.

    Returns:
        () float64 rad. jit / vmap.
    """
    w = _weights(mask, None)
    h, wd = w.shape
    (cx, cy), mass = mask_centroid(mask)
    safe = jnp.where(mass > 0, mass, 1.0)
    dx = jnp.arange(wd, dtype=jnp.float64) - cx
    dy = jnp.arange(h, dtype=jnp.float64) - cy
    mu20 = jnp.sum(jnp.sum(w, axis=0) * dx * dx) / safe
    mu02 = jnp.sum(jnp.sum(w, axis=1) * dy * dy) / safe
    mu11 = jnp.sum(w * dy[:, None] * dx[None, :]) / safe
    a, b = mu20 - mu02, 2.0 * mu11
    iso = jnp.hypot(a, b) <= _ISOTROPIC * (mu20 + mu02 + 1e-300)
    angle = 0.5 * jnp.arctan2(b, a)
    angle = jnp.where(angle >= 0.5 * jnp.pi, angle - jnp.pi, angle)
    return jnp.where(iso | (mass <= 0), 0.0, angle)
