"""A blob's centroid as an ideal pinhole sees it: the mean of its pixels' rays, not pixels."""

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ._project import project, unproject


def ray_centroid(
    q: Float[ArrayLike, "n 2"],
    weights: Float[ArrayLike, " n"],
    intrinsics: Float[ArrayLike, " k"],
    *,
    lensmodel: str,
) -> Float[Array, " 2"]:
    """The pixel whose ray is the weighted mean of the pixels' rays on the z = 1 plane.

    Averaging distorted pixel coordinates biases a blob's centroid wherever the lens
    distortion is uneven across the blob (a face off the image centre comes out nearer or
    farther than its centre; a stereo pair triangulates the two biased centroids into a
    biased depth). The mean of the undistorted normalised coordinates ``(x / z, y / z)`` is
    the image of the centroid of a fronto-parallel face exactly (the pinhole map is affine
    on such a plane) and is what a ray through "the blob's centre" should use.

    Args:
        q: (n, 2) pixels ``(x, y)`` of the blob (pixel-centre convention, the camera's own,
            distorted pixels), float64.
        weights: (n,) non-negative weights (1 for a mask's pixels, 0 to drop a padded row);
            their sum must be > 0 (a zero sum gives NaN: mask it before use).
        intrinsics, lensmodel: the camera (``binjax.camera.project``'s).

    Returns:
        (2,) float64 pixel ``(x, y)`` in the same distorted pixels: ``project`` of the mean
        ray. Equal to the plain pixel mean for a pinhole camera. jit / vmap.
    """
    q = jnp.asarray(q, jnp.float64)
    w = jnp.asarray(weights, jnp.float64)
    v, _ = unproject(q, intrinsics, lensmodel=lensmodel)
    xy = v[:, :2] / v[:, 2:3]
    m = jnp.sum(w[:, None] * xy, axis=0) / jnp.sum(w)
    return project(jnp.concatenate([m, jnp.ones(1)]), intrinsics, lensmodel=lensmodel)
