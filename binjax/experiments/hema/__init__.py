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
  to 128 x 96 (a block is object when more than half its pixels are). Blocks whose highest
  points lie within 1 mm of each other are all "the topmost object"
  (``binjax.synth.topmost_ids``; identical blocks lying flat are equally high). The method
  "picks the right object" when BOTH blobs' centroids (left in camera 0, right in camera 1)
  lie on one and the same such block (``blobs_on_top``).
- Depth features come from the paper's segmentation (ATOT with the paper's min / max) of
  each image; an image whose blobs are not both on a topmost block is re-taken (a new
  pile), as an operator collecting training data would; if too few images segment, the
  remainder use the true masks and the report says how many (``depth_masks="truth"``
  forces that).
- Test sets, both readings: in-sample (the training images plus new ones up to
  ``n_test``: 000's text, 43 + 10; 001 read the same way, 40 + 13) and new (``n_test``
  images none of which was trained on); ``test_includes_train`` names the headline one.
- Centroids: a blob's pixels are averaged as rays (``binjax.camera.ray_centroid``: the
  undistorted mean, through the true rig), not as distorted pixels; the true-mask fallback
  averages the top face's pixels only (not the side faces).
- Stereo comparison: the left and right blobs' ray centroids triangulated through the
  *true* rig (``rig("stereo70")``, no calibration step) by the midpoint of the two rays,
  camera-0 z.
- Pick: the pick point is the left blob's ray centroid unprojected to the net's z
  (``binjax.pick.point_from_pixel_depth``). It succeeds (``binjax.pick.judge_pick``) when
  every point of the 18 mm suction cup's footprint (a horizontal disc about the pick point's
  x, y; centre and 16 rim points) meets, first from above, the top face of one and the same
  object, and the pick point's height is within 2 mm of that face under its centre (bellows
  tolerance). Counted as the papers count: ``n_objects`` attempts per bin, one per object;
  a picked object is removed, the rest stay as they lay; after a failed attempt (or a
  NO_PICK) the run goes on, the failed block (or the topmost) nudged
  (``binjax.synth.redrop_object``) and the bin re-rendered. The stop-at-first-failure count
  (successes before a bin's first failure) comes from the same runs. The same bins are run
  with z from the net (the paper), from triangulation, the render's true depth at the
  centroid pixel (an oracle that isolates segmentation and x, y), and with perfect
  segmentation and z.
- Worlds: the settings as given ("binjax": a point light 260 mm above the floor, camera 0
  at 400-500 mm for the depth data, Gaussian piles), and beside it the papers' method in
  ``compare_worlds`` (``WORLDS``: "faithful", indirect light, a fixed camera height at which
  the bin fills the common view, blocks across the whole area; "faithful_flat", the same
  with every block flat).
- The "binjax" row (``binjax_locator``; not the papers' method): the same bins picked by
  binjax's own locator, ``binjax.pick.locate_top_face`` on the full-size pair (the images
  the papers' method resizes to 128 x 96) rectified through the rig binjax calibrated
  (``locator_rig="calibrated"``, the default: ``binjax.experiments._rigcal.calibrate_rig``
  on a rendered ChArUco capture, the pair's intrinsics and extrinsics by
  ``binjax.calib.calibrate``, the hand-eye by ``calibrate_handeye`` from the robot's noisy
  reported poses; on the SCARA the pair from a bench capture on an arm6 and the hand-eye's
  vertical from a touch-off of the board; ``"true"``: the true rig, an oracle), at
  ``locator_size`` (640 x 480: quick renders are upsampled by the remap), dense SGBM by
  default (the wooden blocks carry little SIFT texture) over the bin's rim-to-floor
  depths, ``T_base_cam0 = T_base_flange @ T_flange_cam0`` of that calibration (or of the true
  rig). Its pick point (the located face's centre) is judged by the same rule and counted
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
from ._settings import WORLDS as WORLDS
from ._settings import Z_SOURCES as Z_SOURCES
from ._settings import Claims as Claims
from ._settings import HemaSettings as HemaSettings
from ._settings import PaperFigures as PaperFigures
from ._settings import check_claims as check_claims
from ._settings import check_settings as check_settings
from ._settings import world_settings as world_settings
from ._world import World as World
from ._world import blobs_on_top as blobs_on_top
from ._world import frame_truth as frame_truth
from ._world import iou as iou
from ._world import judge_scene_pick as judge_scene_pick
from ._world import object_at as object_at
from ._world import pick_point as pick_point
from ._world import top_face_centroid as top_face_centroid
from ._world import triangulate_z as triangulate_z
from ._world import truth_features as truth_features
