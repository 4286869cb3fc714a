"""Target detection in images: chessboard, ChArUco, circle-grid, AprilTag and circle-cube points.

``detect`` returns a ``Detection``: pixel coordinates ``q`` (N, 2) (pixel-centre convention)
and ``ids`` (N,) indexing ``target.points``, or a ``reason`` when the target was not found;
``attempt`` names the detector attempt that found it (circle grids: OpenCV's default blob
detector first, then wider fallbacks).
"""

from ._detect import MIN_CHARUCO_CORNERS as MIN_CHARUCO_CORNERS
from ._detect import Detection as Detection
from ._detect import detect as detect
from ._detect import detect_images as detect_images

__all__ = ["MIN_CHARUCO_CORNERS", "Detection", "detect", "detect_images"]
