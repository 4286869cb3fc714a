"""Paper 003's vision pipeline (Faibish et al., "Eye-hand system for automated paper
recycling"): objects on a conveyor under two fixed colour cameras, located without matching.

1. Sub-frames (``subframe_grid``), the empty-belt reference (``reference_frames``), the colour
   difference (``difference_image``) and the occupied sub-frames (``occupied_subframes``).
2. Median filter, linear gamma, Otsu / first histogram minimum (``median_filter``,
   ``linear_gamma``, ``first_histogram_minimum``, ``histogram_level``) and the objects of a
   frame (``object_masks``: components merged across sub-frame bounds; the colour-dependent
   rule for dark objects), numpy + OpenCV: these host steps live in ``binjax.vision``
   (shared with the runtime's ``sorting`` pipeline) and are re-exported here.
3. Stereo without matching: sub-pixel centroids (``mask_centroid``, ``ObjectMasks.centroids``)
   solved for (X, Y, Z) by pseudo-inverse least squares (``centroid_stereo``, from
   ``projection_matrix``); ``triangulate_centroids`` is the same through ``binjax.stereo``.
   binjax's better position for flat objects: ``plane_centroid_stereo`` (the top face's
   centroid where both outlines, back-projected onto a horizontal plane, agree: free of the
   perspective bias of image centroids); ``pair_objects`` pairs a frame's left and right
   blobs by the epipolar line.
4. Orientation by a Hough transform (``hough_orientation``; ``moment_orientation`` beside it).
5. Belt motion during the latency (``predict_on_belt``, ``plan_pick``).

Images are uint8 ``(H, W)`` / ``(H, W, 3)`` numpy arrays, pixel (0, 0) the centre of the top-left
pixel (``docs/conventions.md``); the numeric parts are JAX, float64, one item per call (batch
with ``jax.vmap``). Features and classifiers are ``binjax.texture`` / ``binjax.classify``.
``docs/recycle.md`` has the readings and the measured figures.
"""

from .. import _jax  # noqa: F401
from ..vision import DETECTION_THRESHOLD as DETECTION_THRESHOLD
from ..vision import MIN_SUBFRAME_PX as MIN_SUBFRAME_PX
from ..vision import RULES as RULES
from ..vision import ObjectMasks as ObjectMasks
from ..vision import SegmentOptions as SegmentOptions
from ..vision import SubframeGrid as SubframeGrid
from ..vision import difference_image as difference_image
from ..vision import footprint_px as footprint_px
from ..vision import hough_orientation as hough_orientation
from ..vision import linear_gamma as linear_gamma
from ..vision import median_filter as median_filter
from ..vision import object_crop as object_crop
from ..vision import object_masks as object_masks
from ..vision import occupied_subframes as occupied_subframes
from ..vision import reference_frames as reference_frames
from ..vision import subframe_grid as subframe_grid
from ..vision import touches_border as touches_border
from ._belt import PickPlan as PickPlan
from ._belt import plan_pick as plan_pick
from ._belt import predict_on_belt as predict_on_belt
from ._moments import mask_centroid as mask_centroid
from ._moments import moment_orientation as moment_orientation
from ._plane import fundamental_matrix as fundamental_matrix
from ._plane import pair_objects as pair_objects
from ._plane import pinhole_pixels as pinhole_pixels
from ._plane import plane_centroid_stereo as plane_centroid_stereo
from ._plane import yaw_on_plane as yaw_on_plane
from ._position import centroid_stereo as centroid_stereo
from ._position import projection_matrix as projection_matrix
from ._position import triangulate_centroids as triangulate_centroids
from ._threshold import first_histogram_minimum as first_histogram_minimum
from ._threshold import histogram_level as histogram_level

__all__ = [
    "DETECTION_THRESHOLD",
    "MIN_SUBFRAME_PX",
    "SubframeGrid",
    "subframe_grid",
    "reference_frames",
    "difference_image",
    "occupied_subframes",
    "median_filter",
    "linear_gamma",
    "first_histogram_minimum",
    "histogram_level",
    "RULES",
    "SegmentOptions",
    "ObjectMasks",
    "object_masks",
    "object_crop",
    "footprint_px",
    "touches_border",
    "mask_centroid",
    "moment_orientation",
    "projection_matrix",
    "centroid_stereo",
    "triangulate_centroids",
    "pinhole_pixels",
    "fundamental_matrix",
    "pair_objects",
    "plane_centroid_stereo",
    "yaw_on_plane",
    "hough_orientation",
    "predict_on_belt",
    "PickPlan",
    "plan_pick",
]
