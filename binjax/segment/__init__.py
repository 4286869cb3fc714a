"""Segmentation of the topmost object (Hema et al., papers 000 / 001): ATOT and Otsu
thresholds, the 640 x 480 -> 128 x 96 resize, the Gaussian blur (its sigma a Python number,
OpenCV's taps, or a JAX value to fit by gradient: ``gaussian_taps``) and the masked Gaussian,
connected components, the largest blob's centroid and axis, and smooth thresholds for joint
fitting (``soft_atot_level_windowed``: the soft ATOT level with far fewer terms).

Images are uint8 ``(H, W)`` gray arrays; thresholds are gray levels (float64), object pixels
are ``gray > T``. Pixels follow ``docs/conventions.md`` (pixel (0, 0) is the centre of the
top-left pixel, x right, y down). Every function works on one image / pair; batch with
``jax.vmap``. The numpy + OpenCV twin for the runtime is ``binjax.runtime`` (``hema_locate_np``).
"""

from .. import _jax  # noqa: F401
from ._blobs import Blob as Blob
from ._blobs import connected_components as connected_components
from ._blobs import largest_blob as largest_blob
from ._blobs import to_full_resolution as to_full_resolution
from ._filters import above_mean_mask as above_mean_mask
from ._filters import gaussian_blur as gaussian_blur
from ._filters import gaussian_kernel as gaussian_kernel
from ._filters import gaussian_taps as gaussian_taps
from ._filters import masked_gaussian as masked_gaussian
from ._filters import resize_area as resize_area
from ._filters import to_gray_levels as to_gray_levels
from ._soft import soft_atot_level as soft_atot_level
from ._soft import soft_atot_level_windowed as soft_atot_level_windowed
from ._soft import soft_atot_threshold as soft_atot_threshold
from ._soft import soft_binarise as soft_binarise
from ._soft import soft_histogram as soft_histogram
from ._soft import soft_otsu_level as soft_otsu_level
from ._threshold import atot_level as atot_level
from ._threshold import atot_threshold as atot_threshold
from ._threshold import binarise as binarise
from ._threshold import check_pair as check_pair
from ._threshold import combine_levels as combine_levels
from ._threshold import histogram as histogram
from ._threshold import otsu_from_counts as otsu_from_counts
from ._threshold import otsu_level as otsu_level
from ._threshold import otsu_threshold as otsu_threshold

__all__ = [
    "Blob",
    "connected_components",
    "largest_blob",
    "to_full_resolution",
    "above_mean_mask",
    "gaussian_blur",
    "gaussian_kernel",
    "gaussian_taps",
    "masked_gaussian",
    "resize_area",
    "to_gray_levels",
    "soft_atot_level",
    "soft_atot_level_windowed",
    "soft_atot_threshold",
    "soft_binarise",
    "soft_histogram",
    "soft_otsu_level",
    "atot_level",
    "atot_threshold",
    "binarise",
    "check_pair",
    "combine_levels",
    "histogram",
    "otsu_from_counts",
    "otsu_level",
    "otsu_threshold",
]
