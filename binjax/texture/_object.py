"""One segmented object's feature vector (paper 003): its four shape descriptors and seven
Table 1 texture features, from the gray image and the object's mask.

The object's bounding box is cut out and padded (pixels outside the mask do not count) to a
multiple of ``bucket`` px a side, so objects of similar size share one compiled program.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..errors import InputError
from ._glcm import PAPER_FEATURES, glcm, glcm_features
from ._shape import shape_features

SHAPE_FEATURES = ("area", "perimeter", "circularity", "area_perimeter")
FEATURE_NAMES = (*SHAPE_FEATURES, *PAPER_FEATURES)
"""The 11 columns of ``object_features``: shape (px, px, 1, px), then Table 1's texture."""
ANGLES = (0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4)


@functools.partial(jax.jit, static_argnames=("levels",))
def _features(q, mask, *, levels):
    s = shape_features(mask)
    P = glcm(q, distances=(1,), angles=ANGLES, levels=levels, symmetric=True, normed=True,
             mask=mask)  # fmt: skip
    f = glcm_features(P)
    tex = [jnp.mean(getattr(f, k)) for k in PAPER_FEATURES]
    return jnp.stack([s.area, s.perimeter, s.circularity, s.area_perimeter, *tex])


def object_features(
    gray: np.ndarray, mask: np.ndarray, *, levels: int = 16, bucket: int = 32
) -> Float[Array, " 11"]:
    """The feature vector (``FEATURE_NAMES``) of one object.

    Texture: the GLCM of the object's pixels (``glcm`` with ``mask``; pairs with both pixels
    on the object), gray levels quantised ``g * levels // 256``, distance 1 px, the four
    angles 0, 45, 90, 135 deg, symmetric and normalised, each feature the mean over the
    angles (the usual rotation-invariant reading; the paper gives no distance or angles).

    Args:
        gray: (H, W) uint8 gray image. mask: (H, W) bool, True on the object (one object).
        levels: gray levels of the GLCM (2..256). bucket: the crop is padded to multiples.

    Returns:
        (11,) float64 (shape in px, texture unitless). InputError on an empty mask, shapes
        that differ or a non-uint8 image.
    """
    gray, mask = np.asarray(gray), np.asarray(mask, dtype=bool)
    if gray.dtype != np.uint8 or gray.ndim != 2 or mask.shape != gray.shape:
        raise InputError(
            f"object_features: gray must be (H, W) uint8 and mask (H, W) bool of the same shape;"
            f" got {gray.dtype} {gray.shape} and {mask.shape}"
        )
    if not 2 <= levels <= 256:
        raise InputError(f"object_features: levels must be in 2..256, got {levels}")
    rows, cols = np.nonzero(mask)
    if rows.size == 0:
        raise InputError("object_features: the mask is empty; pass one object's pixels")
    y0, y1, x0, x1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    h, w = y1 - y0 + 2, x1 - x0 + 2  # a 1 px border of background keeps the perimeter
    H, W = (-(-h // bucket) * bucket), (-(-w // bucket) * bucket)
    q = np.zeros((H, W), np.int32)
    m = np.zeros((H, W), bool)
    q[1 : h - 1, 1 : w - 1] = gray[y0:y1, x0:x1].astype(np.int32) * levels // 256
    m[1 : h - 1, 1 : w - 1] = mask[y0:y1, x0:x1]
    return _features(jnp.asarray(q), jnp.asarray(m), levels=levels)
