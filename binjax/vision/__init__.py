"""Image steps on the host, numpy + OpenCV only (no JAX): shared by the JAX library and the
deployable runtime, so the two run one implementation instead of two copies.

- ``find_candidates`` / ``find_candidates_depth``: paper 002's near-rectangular candidate
  regions (gray levels, morphology, contours, size and rectangularity) and binjax's
  depth-layer fallback; ``atot_level_np`` / ``otsu_level_np``: the per-image levels.
- ``sift_keypoints`` / ``match_sift`` / ``match_sgbm``: masked SIFT with paper 002's
  matching rules (one-to-one, the scale step, ratio test, epipolar band) and dense SGBM in
  a rectified pair; ``refine_disparities_np``: the numpy twin of
  ``binjax.stereo.refine_disparity`` (the JAX sub-pixel step ``binjax.stereo.match_sift``
  uses).
- ``LocateOptions`` and the locator's host stage (``candidates_and_matches``,
  ``match_regions``, ``plane_input``, ``plane_draws``) behind
  ``binjax.pick.locate_top_face`` and the runtime's ``stereo_plane`` pipeline.

- Paper 003's belt vision: sub-frames, the empty-belt reference and occupancy
  (``subframe_grid``, ``reference_frames``, ``difference_image``, ``occupied_subframes``),
  median filter, linear gamma and the histogram levels (``median_filter``, ``linear_gamma``,
  ``histogram_level_np``), the objects of a frame (``object_masks``) and their orientation
  (``hough_orientation``), re-exported by ``binjax.recycle``.

Importing it never loads JAX (``tests/test_architecture.py``).
"""

from ._belt_levels import METHODS as HISTOGRAM_METHODS
from ._belt_levels import check_valley_options as check_valley_options
from ._belt_levels import first_histogram_minimum_np as first_histogram_minimum_np
from ._belt_levels import histogram_level_np as histogram_level_np
from ._belt_levels import linear_gamma as linear_gamma
from ._belt_levels import median_filter as median_filter
from ._belt_levels import otsu_from_counts_np as otsu_from_counts_np
from ._belt_levels import stretch_limits as stretch_limits
from ._belt_levels import stretch_lut as stretch_lut
from ._belt_masks import RULES as RULES
from ._belt_masks import ObjectMasks as ObjectMasks
from ._belt_masks import SegmentOptions as SegmentOptions
from ._belt_masks import footprint_px as footprint_px
from ._belt_masks import fundamental_from_projections as fundamental_from_projections
from ._belt_masks import object_crop as object_crop
from ._belt_masks import object_masks as object_masks
from ._belt_masks import outline_px as outline_px
from ._belt_masks import pair_by_epipolar as pair_by_epipolar
from ._belt_masks import plane_centroid_from_rays as plane_centroid_from_rays
from ._belt_masks import touches_border as touches_border
from ._candidates import Candidate as Candidate
from ._candidates import CandidateOptions as CandidateOptions
from ._candidates import find_candidates as find_candidates
from ._candidates import find_candidates_depth as find_candidates_depth
from ._candidates import order_corners as order_corners
from ._levels import atot_level_np as atot_level_np
from ._levels import otsu_level_np as otsu_level_np
from ._locate import N_HYPOTHESES as N_HYPOTHESES
from ._locate import HostStage as HostStage
from ._locate import LocateOptions as LocateOptions
from ._locate import candidates_and_matches as candidates_and_matches
from ._locate import check_locate_input as check_locate_input
from ._locate import depth_candidates as depth_candidates
from ._locate import match_pair as match_pair
from ._locate import match_regions as match_regions
from ._locate import plane_draws as plane_draws
from ._locate import plane_input as plane_input
from ._orient import hough_orientation as hough_orientation
from ._refine import FLAT_STD as FLAT_STD
from ._refine import REFINE_EDGE as REFINE_EDGE
from ._refine import REFINE_FLAT as REFINE_FLAT
from ._refine import REFINE_OK as REFINE_OK
from ._refine import REFINE_OUTSIDE as REFINE_OUTSIDE
from ._refine import SubpixelDisparity as SubpixelDisparity
from ._refine import refine_disparities_np as refine_disparities_np
from ._sift import SCALE_RULES as SCALE_RULES
from ._sift import Keypoints as Keypoints
from ._sift import StereoMatches as StereoMatches
from ._sift import match_sgbm as match_sgbm
from ._sift import match_sift as match_sift
from ._sift import sift_keypoints as sift_keypoints
from ._sift import unpack_octave as unpack_octave
from ._subframes import DETECTION_THRESHOLD as DETECTION_THRESHOLD
from ._subframes import MIN_SUBFRAME_PX as MIN_SUBFRAME_PX
from ._subframes import SubframeGrid as SubframeGrid
from ._subframes import difference_image as difference_image
from ._subframes import occupied_subframes as occupied_subframes
from ._subframes import reference_frames as reference_frames
from ._subframes import subframe_grid as subframe_grid

__all__ = [
    "HISTOGRAM_METHODS",
    "check_valley_options",
    "first_histogram_minimum_np",
    "histogram_level_np",
    "linear_gamma",
    "median_filter",
    "otsu_from_counts_np",
    "stretch_limits",
    "stretch_lut",
    "RULES",
    "ObjectMasks",
    "SegmentOptions",
    "object_masks",
    "object_crop",
    "outline_px",
    "pair_by_epipolar",
    "plane_centroid_from_rays",
    "footprint_px",
    "fundamental_from_projections",
    "touches_border",
    "hough_orientation",
    "DETECTION_THRESHOLD",
    "MIN_SUBFRAME_PX",
    "SubframeGrid",
    "difference_image",
    "occupied_subframes",
    "reference_frames",
    "subframe_grid",
    "Candidate",
    "CandidateOptions",
    "find_candidates",
    "find_candidates_depth",
    "order_corners",
    "atot_level_np",
    "otsu_level_np",
    "N_HYPOTHESES",
    "HostStage",
    "LocateOptions",
    "candidates_and_matches",
    "check_locate_input",
    "depth_candidates",
    "match_pair",
    "match_regions",
    "plane_draws",
    "plane_input",
    "FLAT_STD",
    "REFINE_EDGE",
    "REFINE_FLAT",
    "REFINE_OK",
    "REFINE_OUTSIDE",
    "SubpixelDisparity",
    "refine_disparities_np",
    "SCALE_RULES",
    "Keypoints",
    "StereoMatches",
    "match_sgbm",
    "match_sift",
    "sift_keypoints",
    "unpack_octave",
]
