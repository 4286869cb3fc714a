"""The synthetic bin-picking world: scenes, piles, conveyor sheets and a pure-JAX ray caster.

Frames and units follow ``docs/conventions.md`` (base z up; ``bin`` frame at the bin floor
centre; each box's ``obj`` frame at its centre; metres, radians). Rendering goes through
binjax's own camera models (distortion included) and returns ground truth with each image:
depth (z along the optical axis, m), instance masks (k + 1 for object slot k, 0 bin / belt),
face codes, camera and mount poses. Host-side generators (``random_pile``,
``conveyor_run``) are deterministic per PRNG key; the renderer (``render_view``,
``render_stereo``, ``render_batch``) is jit-compiled and vmaps over scenes.

Calibration captures (``synth_calib_capture``): a target of any ``calib_targets`` kind (or
the 3-D circle cube) seen by a rig from robot poses (``calibration_trajectory``: ``arm6`` or
``scara4``, with encoder noise), rendered with 4x4 supersampling through the same camera
models, with the exact feature pixels as truth.

Both renderers take the same ``Light`` (or a ``LIGHT_PRESETS`` name) and the same sensor model
(``Sensor``: shot + read noise, black level, blur, 8-bit rounding); their rays are
``binjax.camera.camera_rays``.

Paper 002 (dual-arm bin picking): the fixed rectified pair ``rig("dualarm")`` 861 mm above the
floor of ``bin_002``; ``dualarm_pile`` of charging cradles (printed tops, texture ``print``)
and wrapped travel adapters (``film``: a label under a wrinkled, glossy wrap) from
``DUALARM_OBJECTS``; the ring light with diffuser (``LIGHT_PRESETS["ring"]``,
``"ring_polarised"``); ``render_supersampled`` (s x s rays per pixel); ``laser_distances``
(the reference distances, 1 mm laser noise); two ``arm6`` arms (``dual_arms``, ``Arm``) and
``schedule_picks``.

Paper 003 (paper recycling): ``rig("faibish")`` (the paper's 640 x 480 colour pair with 4.8 mm
lenses, 1.10 m over ``belt_003``), ``sort_objects`` / ``sort_frames`` (classes
``SORT_CLASSES``: office paper, newsprint, magazine, cardboard, non-paper, from
``SORT_MATERIALS``; textures ``newsprint`` / ``magazine`` beside ``paper``, ``cardboard``...)
and the contact ultrasonic probe (``probe_reads``, ``pads_on_object``).
"""

from .. import _jax  # noqa: F401
from ._arms import Arm as Arm
from ._arms import PickSchedule as PickSchedule
from ._arms import dual_arms as dual_arms
from ._arms import schedule_picks as schedule_picks
from ._bin import bin_frames as bin_frames
from ._capture import CalibCapture as CalibCapture
from ._capture import capture_files as capture_files
from ._capture import capture_truth as capture_truth
from ._capture import feature_pixels as feature_pixels
from ._capture import synth_calib_capture as synth_calib_capture
from ._conveyor import MATERIALS as MATERIALS
from ._conveyor import ConveyorRun as ConveyorRun
from ._conveyor import conveyor_run as conveyor_run
from ._conveyor import frame_scene as frame_scene
from ._dualarm import DUALARM_OBJECTS as DUALARM_OBJECTS
from ._dualarm import LaserReading as LaserReading
from ._dualarm import dualarm_pile as dualarm_pile
from ._dualarm import laser_distances as laser_distances
from ._pile import random_pile as random_pile
from ._pile import redrop_object as redrop_object
from ._render import Frame as Frame
from ._render import camera_poses as camera_poses
from ._render import camera_rays as camera_rays
from ._render import render_batch as render_batch
from ._render import render_stereo as render_stereo
from ._render import render_view as render_view
from ._render import scale_camera as scale_camera
from ._render import scale_rig as scale_rig
from ._render import view_pose as view_pose
from ._render import visible_top_face as visible_top_face
from ._rigs import BIN_ORIGIN_BASE as BIN_ORIGIN_BASE
from ._rigs import RIGS as RIGS
from ._rigs import Rig as Rig
from ._rigs import rig as rig
from ._robots import ROBOTS as ROBOTS
from ._robots import SCARA_LINKS_M as SCARA_LINKS_M
from ._robots import EncoderNoise as EncoderNoise
from ._robots import Trajectory as Trajectory
from ._robots import add_encoder_noise as add_encoder_noise
from ._robots import calibration_trajectory as calibration_trajectory
from ._robots import scara_fk as scara_fk
from ._robots import scara_ik as scara_ik
from ._scene import LIGHT_PRESETS as LIGHT_PRESETS
from ._scene import TEXTURES as TEXTURES
from ._scene import BinScene as BinScene
from ._scene import BinSpec as BinSpec
from ._scene import Light as Light
from ._scene import Scene as Scene
from ._scene import belt_003 as belt_003
from ._scene import bin_000 as bin_000
from ._scene import bin_002 as bin_002
from ._scene import box_corners as box_corners
from ._scene import check_cameras as check_cameras
from ._scene import get_light as get_light
from ._scene import make_light as make_light
from ._scene import make_scene as make_scene
from ._scene import object_heights as object_heights
from ._scene import pad_scene as pad_scene
from ._scene import remove_object as remove_object
from ._scene import stack_scenes as stack_scenes
from ._scene import top_face as top_face
from ._scene import topmost as topmost
from ._scene import topmost_ids as topmost_ids
from ._shading import TARGET_SENSOR as TARGET_SENSOR
from ._shading import Sensor as Sensor
from ._sorting import PAPER_LABELS as PAPER_LABELS
from ._sorting import PROBE_PAD_SPACING_M as PROBE_PAD_SPACING_M
from ._sorting import SORT_CLASSES as SORT_CLASSES
from ._sorting import SORT_MATERIALS as SORT_MATERIALS
from ._sorting import Material as Material
from ._sorting import SortFrame as SortFrame
from ._sorting import SortObjects as SortObjects
from ._sorting import pads_on_object as pads_on_object
from ._sorting import probe_reads as probe_reads
from ._sorting import sort_frames as sort_frames
from ._sorting import sort_objects as sort_objects
from ._supersample import render_supersampled as render_supersampled
from ._targets3d import TargetSurface as TargetSurface
from ._targets3d import target_surface as target_surface

__all__ = [
    "PAPER_LABELS",
    "PROBE_PAD_SPACING_M",
    "SORT_CLASSES",
    "SORT_MATERIALS",
    "Material",
    "SortFrame",
    "SortObjects",
    "pads_on_object",
    "probe_reads",
    "sort_frames",
    "sort_objects",
    "Arm",
    "BIN_ORIGIN_BASE",
    "DUALARM_OBJECTS",
    "LaserReading",
    "PickSchedule",
    "dual_arms",
    "dualarm_pile",
    "laser_distances",
    "render_supersampled",
    "schedule_picks",
    "LIGHT_PRESETS",
    "MATERIALS",
    "RIGS",
    "TARGET_SENSOR",
    "TEXTURES",
    "BinScene",
    "BinSpec",
    "CalibCapture",
    "EncoderNoise",
    "ROBOTS",
    "SCARA_LINKS_M",
    "TargetSurface",
    "Trajectory",
    "add_encoder_noise",
    "calibration_trajectory",
    "capture_files",
    "capture_truth",
    "feature_pixels",
    "scara_fk",
    "scara_ik",
    "synth_calib_capture",
    "target_surface",
    "ConveyorRun",
    "Frame",
    "Light",
    "Rig",
    "Scene",
    "Sensor",
    "belt_003",
    "bin_000",
    "bin_002",
    "bin_frames",
    "box_corners",
    "camera_poses",
    "camera_rays",
    "check_cameras",
    "conveyor_run",
    "frame_scene",
    "get_light",
    "make_light",
    "make_scene",
    "object_heights",
    "pad_scene",
    "random_pile",
    "redrop_object",
    "remove_object",
    "render_batch",
    "render_stereo",
    "render_view",
    "rig",
    "scale_camera",
    "scale_rig",
    "stack_scenes",
    "top_face",
    "topmost",
    "topmost_ids",
    "view_pose",
    "visible_top_face",
]
