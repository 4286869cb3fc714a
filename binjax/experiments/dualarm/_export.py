"""The dual-arm run directory: what ``binjax export --from`` turns into a ``stereo_plane``
bundle, and stereo pairs with their truth for ``binjax serve`` + ``binjax robot-sim``.

``run_files`` returns the files (name -> writer) of ``OUT/dualarm/``: the calibrated cameras
(``camera-K.cameramodel``), ``export.json`` (pipeline kind ``stereo_plane``: the calibrated
rectification and binjax's locator options; the eye-to-hand ``T_base_cam0``; the bin's
envelope with a 45 deg tilt allowance), ``weights.npz`` (the rectification maps), a
golden pair with the JAX locator's pick on it, and ``frames/``: rendered pairs
(``NNNN-left.png`` / ``NNNN-right.png``) with ``truth.json`` (every object's pose and size).
"""

import jax
import numpy as np

from ...synth import bin_002, dualarm_pile
from .._hema_export import run_dir_files, safety_envelope, write_frames
from ._cell import Cell, locate, render
from ._settings import Config

MAP_NAMES = ("map0_x", "map0_y", "map1_x", "map1_y")
#: the arm's tilt allowance (a 6-axis arm approaches a tilted face along its normal; the
#: approach point must still clear the bin's walls, ``binjax.runtime.check_envelope``)
MAX_TILT_RAD = float(np.radians(45.0))


def pipeline_config(cell: Cell, options) -> dict:
    """The runtime's ``stereo_plane`` config: the calibrated rectification and the options."""
    r = cell.rectified
    return {
        "rectified": {
            "P0": np.asarray(r.P0, np.float64).tolist(),
            "P1": np.asarray(r.P1, np.float64).tolist(),
            "R_rect0_cam0": np.asarray(r.R_rect0_cam0, np.float64).tolist(),
            "baseline_m": float(r.baseline_m),
            "imagersize": [int(v) for v in r.camera0.imagersize],
        },
        "locate": options.to_json(),
    }


def _truth(scene) -> list[dict]:
    slots = np.flatnonzero(np.asarray(scene.valid))
    return [
        {"id": int(k), "T_base_obj": np.asarray(scene.T_base_obj[k], np.float64).tolist(),
         "size_m": np.asarray(scene.size_m[k], np.float64).tolist()}
        for k in slots
    ]  # fmt: skip


def run_files(key, cell: Cell, cfg: Config, options, *, n_frames: int = 3) -> dict:
    """The run directory's files (name -> writer(path)) for ``options`` (binjax's locator).

    Args:
        key: PRNG key of the piles and their renders (frame 0 is the golden pair).
        cell: the calibrated cell.
        cfg: the experiment's config (objects per bin, light).
        options: the ``LocateOptions`` the bundle carries.
        n_frames: rendered pairs in ``frames/``.
    """
    pairs, truth = [], []
    for i in range(n_frames):
        k_pile, k_img = jax.random.split(jax.random.fold_in(key, i))
        scene = dualarm_pile(k_pile, n_objects=cfg.n_objects)
        frame = render(k_img, scene, cell, light=cfg.light)
        pairs.append(tuple(np.asarray(frame.images[c], np.uint8) for c in (0, 1)))
        truth.append({"name": f"{i:04d}", "objects": _truth(scene)})
        if i == 0:
            top, _ = locate(cell, frame, options)
    golden = {
        "found": bool(top.found),
        "reason": top.reason,
        "T_base_tool": None if top.T_base_tool is None else np.asarray(top.T_base_tool).tolist(),
    }
    spec = {
        "pipeline": {"kind": "stereo_plane", "config": pipeline_config(cell, options)},
        "mount": "base",
        "cameras": [f"camera-{k}.cameramodel" for k in range(len(cell.cameras))],
        "transforms": {"T_base_cam0": np.asarray(cell.T_base_cam0, np.float64).tolist()},
        "safety": safety_envelope(bin_002(), max_tilt_rad=MAX_TILT_RAD),
        "weights": "weights.npz",
        "golden": {"left": "golden-left.png", "right": "golden-right.png",
                   "locate": "golden-locate.json"},
    }  # fmt: skip
    maps = dict(zip(MAP_NAMES, (np.asarray(a, np.float32) for m in cell.maps for a in m),
                    strict=True))  # fmt: skip

    files = run_dir_files(cell.cameras, spec, maps, lambda: (pairs[0][0], pairs[0][1], golden))
    files["frames"] = lambda path: write_frames(path, truth, pairs)
    return files
