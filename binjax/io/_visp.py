"""ViSP camera files (``vpXmlParserCamera`` XML), as the ViSP hand-eye samples ship them."""

import os
import xml.etree.ElementTree as ET

import numpy as np

from ..camera import CameraModel
from ..errors import InputError
from ._common import read_text, readable_path

_MODELS = ("perspectiveProjWithDistortion", "perspectiveProjWithoutDistortion")


def read_visp_camera(path: str | os.PathLike, *, model: str | None = None) -> CameraModel:
    """Read a ViSP camera XML (``<root><camera><model>...``) as an ``opencv5`` CameraModel.

    ViSP's perspective model with distortion maps a normalised point ``x`` to the pixel
    ``u = u0 + px x (1 + kud r^2)``, which is OpenCV's model with ``k1 = kud`` and the other
    coefficients zero; without distortion, all five are zero. ``kdu`` (ViSP's inverse model)
    is not used.

    Args:
        path: the XML file.
        model: ``"perspectiveProjWithDistortion"`` or ``"perspectiveProjWithoutDistortion"``;
            None: the first model in the file (ViSP writes the one it calibrated).

    Returns:
        CameraModel("opencv5", [px, py, u0, v0, kud, 0, 0, 0, 0], (image_width, image_height)),
        float64, ``rt_cam_ref`` zeros. InputError names the missing field.
    """
    p = readable_path(path, "ViSP camera file")
    try:
        root = ET.fromstring(read_text(p, "ViSP camera file"))
    except ET.ParseError as e:
        raise InputError(f"{p}: not valid XML ({e})") from None
    cam = root.find("camera")
    if cam is None:
        raise InputError(f"{p}: no <camera> element; is this a ViSP vpXmlParserCamera file?")

    def number(node, tag):
        el = node.find(tag)
        try:
            return float(el.text)
        except (AttributeError, TypeError, ValueError):
            raise InputError(f"{p}: <{tag}> is missing or not a number") from None

    models = cam.findall("model")
    if model is not None:
        models = [m for m in models if (m.findtext("type") or "").strip() == model]
    if not models:
        want = f" of type {model!r}" if model else ""
        raise InputError(f"{p}: no <model>{want}; ViSP writes one of {list(_MODELS)}")
    m = models[0]
    kind = (m.findtext("type") or "").strip()
    if kind not in _MODELS:
        raise InputError(f"{p}: projection model {kind!r} is not one of {list(_MODELS)}")
    k1 = number(m, "kud") if kind == "perspectiveProjWithDistortion" else 0.0
    size = (int(number(cam, "image_width")), int(number(cam, "image_height")))
    intr = [number(m, "px"), number(m, "py"), number(m, "u0"), number(m, "v0"), k1, 0, 0, 0, 0]
    return CameraModel("opencv5", np.array(intr, dtype=np.float64), size)
