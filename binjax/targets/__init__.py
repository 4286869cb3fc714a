"""Calibration targets: load ``calib_targets/*.yaml``, object points, printable renders.

A target file holds ``name``, ``kind`` (chessboard | charuco | circles | asymmetric_circles |
circle_cube), ``cols``, ``rows``, ``spacing_m`` and kind-specific fields; see ``Target``.
Object points are metres in the target frame, ordered as ``binjax.detect`` reports ids.
"""

from ._render import render_image as render_image
from ._render import render_target as render_target
from ._target import CUBE_FACES as CUBE_FACES
from ._target import KINDS as KINDS
from ._target import Target as Target
from ._target import TargetError as TargetError
from ._target import list_targets as list_targets
from ._target import load_target as load_target

__all__ = [
    "CUBE_FACES",
    "KINDS",
    "Target",
    "TargetError",
    "list_targets",
    "load_target",
    "render_image",
    "render_target",
]
