"""Shared machinery of the Hema et al. reproductions (papers 000 and 001).

Both experiments render bins of wooden blocks with the eye-in-hand 70 mm stereo rig
(``binjax.synth``), segment the topmost object (``binjax.segment``: ATOT, Otsu), train the
unified-stereo-imaging depth net (``binjax.depth``), compare its z with triangulation of the
same segmented blobs, and run segment -> locate -> pick loops on random bins.

Readings (stated once here; the reports repeat them):

- Depth target: the camera-0 z (m) of the topmost object's top face, the mean of the
  render's depth over the top face's visible pixels in the left image (so it belongs to the
  blob's centroid pixel). The flange height above the bin varies uniformly over
  ``flange_height_m`` (camera 0's height above the floor) and the piles vary, so z spans
  about ``z_scale_m``.
- Testing tolerance: a test sample is a success when ``|y - t| <= testing_tolerance`` in the
  net's scaled output (targets ``t`` in [-0.8, 0.8] over ``z_scale_m``), i.e. ``|z error| <=
  testing_tolerance / 1.6 * (z_max - z_min)`` (1.56 mm for 0.01 over 250 mm).
- Segmentation truth: the topmost object's visible pixels in the left image, block-averaged
  to 128 x 96 (a block is object when more than half its pixels are). The method "picks the
  right object" when its blob's centroid (full-size left pixel) lies on the topmost object.
- Depth features come from the paper's segmentation (ATOT with the paper's min / max) of
  each image; an image whose blob is not on the topmost object is re-taken (a new pile),
  as an operator collecting training data would; if too few images segment, the remainder
  use the true masks and the report says how many (``depth_masks="truth"`` forces that).
- Stereo comparison: the left and right blobs' centroids (the true masks' centroids for
  images that fell back to them), undistorted through the *true* rig (``rig("stereo70")``,
  no calibration step) and triangulated by the midpoint of the two rays, camera-0 z.
- Pick: the pick point is the left blob centroid unprojected to the net's z
  (``binjax.pick.point_from_pixel_depth``). It succeeds (``binjax.pick.judge_pick``) when
  every point of the 18 mm suction cup's footprint (a horizontal disc about the pick point's
  x, y; centre and 16 rim points) meets, first from above, the top face of one and the same
  object, and the pick point's height is within 2 mm of that face under its centre (bellows
  tolerance). The picked object is removed, the rest stay as they lay, the bin is
  re-rendered. A failed pick or no object above the
  threshold (NO_PICK) ends that bin's run. The same bins are run three times: z from the
  net (the paper), from triangulation, and the render's true depth at the centroid pixel
  (an oracle that isolates segmentation and x, y).
- The "binjax" row (``binjax_locator``; not the papers' method): the same bins picked by
  binjax's own locator, ``binjax.pick.locate_top_face`` on the full-size pair (the images
  the papers' method resizes to 128 x 96) rectified through the true rig
  (``binjax.stereo.rectify`` at ``locator_size``, 640 x 480: quick renders are upsampled by
  the remap), dense SGBM by default (the wooden blocks carry little SIFT texture) over the
  bin's rim-to-floor depths, ``T_base_cam0 = T_base_flange @ T_flange_cam0`` of the true
  rig. Its pick point (the located face's centre) is judged by the same rule and counted
  the same way; its pose may be tilted, the vertical drop rule judges the position only. A
  face not located is a NO_PICK with the locator's reason.
- Blocks: identical 60 x 40 x 25 mm wooden blocks by default (``block_size_m``).

Modules (private to ``binjax.experiments``): ``_settings`` (``HemaSettings``, constants,
``PaperFigures``, ``Claims``), ``_world`` (rig, rendering, the per-pair analysis through
``binjax.depth.hema_pipeline``, truth, geometry), ``_data`` (depth samples, segmentation
study), ``_net`` (training), ``_picks`` (pick loops, intervals), ``_figures``, ``_report``
(markdown) and ``_run`` (``run_hema``: statistics, metrics, results).
"""

from ._data import render_dataset as render_dataset
from ._data import segmentation_study as segmentation_study
from ._net import NetResult as NetResult
from ._net import tolerance_mm as tolerance_mm
from ._net import train_net as train_net
from ._picks import locate as locate
from ._picks import mean_ci as mean_ci
from ._picks import pick_runs as pick_runs
from ._picks import wilson as wilson
from ._run import run_hema as run_hema
from ._settings import LIGHTS as LIGHTS
from ._settings import METHODS as METHODS
from ._settings import PICK_OUTCOMES as PICK_OUTCOMES
from ._settings import Z_SOURCES as Z_SOURCES
from ._settings import Claims as Claims
from ._settings import HemaSettings as HemaSettings
from ._settings import PaperFigures as PaperFigures
from ._settings import check_claims as check_claims
from ._settings import check_settings as check_settings
from ._world import World as World
from ._world import frame_truth as frame_truth
from ._world import iou as iou
from ._world import judge_scene_pick as judge_scene_pick
from ._world import object_at as object_at
from ._world import pick_point as pick_point
from ._world import triangulate_z as triangulate_z
