"""rerun logging: scenes (bin, boxes), robot frames, camera frusta with images, depth point
clouds and picks, to ``.rrd`` recordings (open with ``rerun FILE``); ``log_located`` adds what
the stereo top-face locator saw (matches, faces, corner rays, the pick); ``show`` puts a
recording inline in a notebook."""

from ._locate import log_located as log_located
from ._scene import log_frame as log_frame
from ._scene import log_scene as log_scene
from ._scene import recording as recording
from ._scene import show as show

__all__ = ["log_frame", "log_located", "log_scene", "recording", "show"]
