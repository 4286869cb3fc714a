"""Shape descriptors of a binary object mask (paper 003: area, perimeter, circularity,
area-to-perimeter ratio), with ``skimage.measure.perimeter``'s 4-connectivity perimeter.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike

from ..errors import InputError

# skimage.measure.perimeter (Benkrid & Crookes): the border pixels' 3x3 code
# centre 1 + 2 per 4-neighbour + 10 per diagonal neighbour on the border -> its length.
_PERIMETER_WEIGHTS = np.zeros(50, dtype=np.float64)
_PERIMETER_WEIGHTS[[5, 7, 15, 17, 25, 27]] = 1.0
_PERIMETER_WEIGHTS[[21, 33]] = math.sqrt(2.0)
_PERIMETER_WEIGHTS[[13, 23]] = (1.0 + math.sqrt(2.0)) / 2.0


class ShapeFeatures(eqx.Module):
    """Paper 003's shape descriptors of one mask (fields batched under vmap).

    Fields (float64 scalars):
        area: number of True pixels (pixels).
        perimeter: ``skimage.measure.perimeter(mask, neighborhood=4)`` (pixels), the
            weighted length of the 4-connectivity border; summed over every object.
        circularity: ``4 pi area / perimeter^2`` (1 for an ideal disc, less for elongated
            shapes); 0 where the perimeter is 0 (empty mask, single pixel).
        area_perimeter: ``area / perimeter`` (pixels); 0 where the perimeter is 0.
    """

    area: Array
    perimeter: Array
    circularity: Array
    area_perimeter: Array


def _check_mask(mask):
    if not isinstance(mask, jax.Array | np.ndarray):
        mask = np.asarray(mask)
    shape = tuple(mask.shape)
    if len(shape) != 2:
        raise InputError(f"mask: expected one (H, W) mask, got shape {shape}; batch with vmap")
    if np.dtype(mask.dtype) != np.bool_:
        raise InputError(
            f"mask: expected a bool (H, W) array, got dtype {np.dtype(mask.dtype)};"
            " pass e.g. mask != 0 or labels == k"
        )
    return mask


def _shifted(x, dr: int, dc: int):
    # x[r + dr, c + dc], False outside the image.
    h, w = x.shape
    padded = jnp.pad(x, 1, constant_values=False)
    return padded[1 + dr : 1 + dr + h, 1 + dc : 1 + dc + w]


@jax.jit
def _shape_features(mask):
    m = mask
    eroded = m
    for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        eroded = eroded & _shifted(m, dr, dc)  # binary erosion, cross, border value 0
    border = (m & ~eroded).astype(jnp.int32)
    code = border
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if (dr, dc) != (0, 0):
                weight = 2 if dr == 0 or dc == 0 else 10
                code = code + weight * _shifted(border, dr, dc)
    histogram = jnp.zeros(_PERIMETER_WEIGHTS.size, jnp.float64).at[code.reshape(-1)].add(1.0)
    perimeter = histogram @ jnp.asarray(_PERIMETER_WEIGHTS)
    area = jnp.sum(m).astype(jnp.float64)
    has = perimeter > 0
    safe = jnp.where(has, perimeter, 1.0)
    return ShapeFeatures(
        area=area,
        perimeter=perimeter,
        circularity=jnp.where(has, 4.0 * jnp.pi * area / safe**2, 0.0),
        area_perimeter=jnp.where(has, area / safe, 0.0),
    )


def shape_features(
    mask: ArrayLike,  # (H, W) bool; checked, InputError
) -> ShapeFeatures:
    """Area, perimeter, circularity ``4 pi A / P^2`` and ``A / P`` of a binary mask.

    The perimeter is ``skimage.measure.perimeter(mask, neighborhood=4)`` (equal to
    ``regionprops(...).perimeter``): the mask's border (pixels whose 4-neighbourhood leaves
    the mask; outside the image counts as background) is coded by its 3x3 pattern and each
    code weighted 1 (straight), sqrt(2) (diagonal) or (1 + sqrt(2)) / 2 (corner). Paper 003
    names the four descriptors (no formula); the circularity is the usual ``4 pi A / P^2``.

    Args:
        mask: (H, W) bool, True on the object (all True pixels are one "object": pass one
            component, e.g. ``labels == k``, for per-object values).

    Returns:
        :class:`ShapeFeatures` of float64 scalars (pixels, pixels, 1, pixels). jit / vmap.
    """
    return _shape_features(jnp.asarray(_check_mask(mask)))
