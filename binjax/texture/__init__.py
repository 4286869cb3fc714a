"""Texture and shape features of segmented objects (Faibish et al., paper 003): the gray-level
co-occurrence matrix (bit for bit ``skimage.feature.graycomatrix``, with an optional object
mask), the paper's seven Table 1 texture features beside scikit-image's ``graycoprops`` set,
and the shape descriptors area, perimeter, circularity and area / perimeter;
``object_features`` joins them into one object's 11-vector (``FEATURE_NAMES``).

Images are integer gray levels in ``[0, levels)``, ``(H, W)``, rows down; masks are bool
``(H, W)``. Results are float64. Every function works on one image / mask; batch with
``jax.vmap``. See ``docs/texture.md``.
"""

from .. import _jax  # noqa: F401
from ._glcm import PAPER_FEATURES as PAPER_FEATURES
from ._glcm import SKIMAGE_FEATURES as SKIMAGE_FEATURES
from ._glcm import GLCMFeatures as GLCMFeatures
from ._glcm import glcm as glcm
from ._glcm import glcm_features as glcm_features
from ._glcm import glcm_offsets as glcm_offsets
from ._object import FEATURE_NAMES as FEATURE_NAMES
from ._object import SHAPE_FEATURES as SHAPE_FEATURES
from ._object import object_features as object_features
from ._shape import ShapeFeatures as ShapeFeatures
from ._shape import shape_features as shape_features

__all__ = [
    "PAPER_FEATURES",
    "SKIMAGE_FEATURES",
    "GLCMFeatures",
    "glcm",
    "glcm_features",
    "glcm_offsets",
    "FEATURE_NAMES",
    "SHAPE_FEATURES",
    "object_features",
    "ShapeFeatures",
    "shape_features",
]
