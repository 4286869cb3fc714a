"""Middlebury 2014 stereo files: ``calib.txt`` and the ground-truth disparity ``.pfm``."""

from pathlib import Path

import numpy as np

from ..errors import InputError


def read_middlebury_calib(path: str) -> dict:
    """Middlebury 2014 ``calib.txt`` -> ``f_px, c_left, c_right, doffs_px, baseline_m, size``.

    Lines ``key=value`` (spaces around ``=`` and ``;`` allowed); ``cam0`` / ``cam1`` are
    ``[f 0 cx; 0 f cy; 0 0 1]`` (px), ``doffs`` = ``cx1 - cx0`` (px), ``baseline`` mm.

    Raises:
        InputError: missing or unreadable file, a missing or malformed key.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(
            f"Middlebury calib {path}: cannot read it ({e.__class__.__name__})"
        ) from None
    kv = {}
    for line in text.splitlines():
        if "=" in line:
            k, v = line.split("=", 1)
            kv[k.strip()] = v.strip()
    try:
        cams = []
        for name in ("cam0", "cam1"):
            rows = kv[name].strip("[] ").split(";")
            K = np.array([[float(x) for x in r.split()] for r in rows])
            if K.shape != (3, 3):
                raise ValueError(f"{name} is not 3 x 3")
            cams.append(K)
        out = {
            "f_px": float(cams[0][0, 0]),
            "c_left": [float(cams[0][0, 2]), float(cams[0][1, 2])],
            "c_right": [float(cams[1][0, 2]), float(cams[1][1, 2])],
            "doffs_px": float(kv["doffs"]),
            "baseline_m": float(kv["baseline"]) / 1000.0,
            "size": (int(kv["width"]), int(kv["height"])),
        }
        if "ndisp" in kv:
            out["ndisp"] = int(float(kv["ndisp"]))
    except KeyError as e:
        raise InputError(
            f"Middlebury calib {path}: no {e.args[0]!r} line; not a calib.txt"
        ) from None
    except ValueError as e:
        raise InputError(f"Middlebury calib {path}: malformed ({e})") from None
    if out["baseline_m"] <= 0 or out["f_px"] <= 0:
        raise InputError(f"Middlebury calib {path}: baseline and focal length must be > 0")
    return out


def read_pfm(path) -> np.ndarray:
    """A PFM image (Middlebury's ``disp0GT.pfm``) as (H, W) float64, top row first.

    Header ``Pf`` (one channel), ``W H``, scale (< 0: little-endian); rows are stored bottom
    to top. ``inf`` marks unknown disparities.

    Raises:
        InputError: missing file or not a one-channel PFM.
    """
    try:
        with open(path, "rb") as f:
            if f.readline().strip() != b"Pf":
                raise InputError(f"{path}: not a one-channel PFM (header 'Pf')")
            w, h = (int(v) for v in f.readline().split())
            scale = float(f.readline())
            a = np.fromfile(f, dtype="<f4" if scale < 0 else ">f4", count=w * h)
    except (OSError, ValueError) as e:
        raise InputError(f"{path}: cannot read it as PFM ({e.__class__.__name__})") from None
    if a.size != w * h:
        raise InputError(f"{path}: truncated PFM ({a.size} of {w * h} values)")
    return np.flipud(a.reshape(h, w)).astype(np.float64)
